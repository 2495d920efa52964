//! The monitor's library: what is recorded and checked on every tick, independent of IPC.
//!
//! * [`capture`]: the hot path, every sample into the run log (`run.log`), de-duplicated when
//!   a monitor continues a run;
//! * [`record`]: one [`record::TickRecord`] per tick, built from `State(k)` and `Torque(k)`,
//!   and the `ticks.csv` writer (deterministic signals only: in-process and lockstep runs
//!   produce the same bytes);
//! * [`ise`]: the ISE indices (19)–(21);
//! * [`summary`]: the run summary written as `summary.json`, including the per-tick torque
//!   bound check;
//! * [`faults`]: losses and recoveries of the processes (`faults` in `summary.json`);
//! * [`handover`]: what a monitor leaves for the one that continues its run.
//!
//! ```
//! use adrc_monitor::ise::Ise;
//! let mut ise = Ise::new(1e-3);
//! ise.add(0.1, &[0.0, 0.0, 0.0]);
//! assert!((ise.beta() - 1e-5).abs() < 1e-18);
//! ```
#![deny(missing_docs)]

pub mod capture;
pub mod faults;
pub mod handover;
pub mod histograms;
pub mod ise;
pub mod latency;
pub mod live;
pub mod output;
pub mod record;
pub mod recorder;
pub mod status;
pub mod summary;
pub mod timing;
