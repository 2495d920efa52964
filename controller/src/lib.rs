//! The attitude controller: reference generator (18), errors (6), and the control laws
//! (16) (bounded ADRC) and (17) (comparison, corrected per docs/design.md, The paper and its errata).
//!
//! * [`reference`](mod@reference): q_d(t) integrated from ω_d(t) by RK4, with ω̇_d analytic;
//! * [`law`]: the saturation σ_M (15), [`law::bounded_law`] (16), [`law::comparison_law`] (17);
//! * [`node`]: [`Controller`], the component that turns `State(k)` and the newest `Estimate`
//!   into `Torque(k)`, shared by the controller process and the in-process simulation;
//! * [`protocol`]: the controller process's tick protocol (which States it answers, what
//!   lockstep waits for, what the published Torque carries), pure and unit-tested;
//! * [`process`]: the controller process's loop (I/O and waiting) around any answer function,
//!   shared by the `controller` binary and the benchmark's loop-shaped floor.
//!
//! ```
//! use adrc_common::config::Config;
//! use adrc_controller::law::{bounded_law, BoundedLawGains};
//! use nalgebra::Vector3;
//!
//! let gains = BoundedLawGains::from_config(&Config::default().controller);
//! // However large ζ̂ and the errors, |Γ_i| ≤ M_i2.
//! let out = bounded_law(&gains, &Vector3::repeat(1e9), &Vector3::repeat(1.0), &Vector3::repeat(-1e9));
//! assert!(out.torque_nm.iter().zip(gains.m2_nm.iter()).all(|(t, m)| t.abs() <= *m));
//! ```
#![deny(missing_docs)]

pub mod law;
pub mod node;
pub mod process;
pub mod protocol;
pub mod reference;

pub use node::Controller;
pub use reference::Reference;
