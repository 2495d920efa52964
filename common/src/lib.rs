//! Shared vocabulary of adrc-loop.
//!
//! Every other crate of the workspace speaks through the types defined here:
//!
//! * [`attitude`]: the quaternion conventions of the paper (scalar first, Hamilton product,
//!   R(q) of eq. (4), kinematics (5), quaternion error (6)) and the error dynamics (10)/(12);
//! * [`config`]: the one TOML configuration of a run, typed and validated;
//! * [`proposition2`]: the paper's sufficient conditions of Proposition 2, checked against a
//!   configuration's gains;
//! * [`sample`]: the fixed-layout samples the processes exchange (docs/design.md, Samples);
//! * [`flags`]: the bits carried in every sample's `flags`;
//! * [`gate`]: the admission of a sample (finite, of the current epoch, in tick order);
//! * [`replica`]: hot standby, the choice between two replicas' samples of a tick;
//! * [`ticks_csv`]: the columns of the per-tick log `ticks.csv`.
//!
//! ```
//! use adrc_common::attitude::{quaternion_error, Quat};
//! let q = Quat::new(0.5, 0.5, 0.5, 0.5);
//! let q_err = quaternion_error(&q, &q);
//! assert!((q_err.w - 1.0).abs() < 1e-15);
//! ```
#![deny(missing_docs)]

pub mod attitude;
pub mod config;
pub mod flags;
pub mod gate;
pub mod proposition2;
pub mod replica;
pub mod sample;
pub mod ticks_csv;
