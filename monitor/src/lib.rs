//! The monitor's library: what the `monitor` binary records and checks, and the recording
//! session that is the binary's body. The session ([`session`]) drains the State, Torque and
//! Estimate queues (never waking per sample), appends every sample to the run log, keeps the
//! live bookkeeping (status line, torque bounds, faults), publishes its progress (lockstep flow
//! control), hands its fault record to a monitor that continues the run and, at the end, runs
//! `adrc-log export`, which writes `ticks.csv`, `timing.csv`, the histograms, `summary.json` and
//! the figures from the log (the log's format is `adrc-runlog`'s). Only [`session`] touches
//! IPC; everything else, the session's own decisions included, is tested without it.
//!
//! * [`session`]: the drain loop and its end (IPC, files, clocks), with its pure decisions in
//!   [`session::decide`] and [`session::resume`];
//! * [`capture`]: the hot path, every drained sample raw into the run log (`run.log`);
//! * [`recorder`]: [`recorder::Recorder`], the tick gates, one row per tick, the summary;
//! * [`record`]: [`record::TickRecord`], a tick's signals, one row of `ticks.csv`;
//! * [`timing`]: [`timing::TimingRow`], a tick's time stamps, one row of `timing.csv`;
//! * [`histograms`]: the latency histograms of a run, one `.hgrm` file each;
//! * [`intervals`]: per-second histograms of the loop latency and tick lateness, the `.hlog`
//!   interval logs;
//! * [`latency`]: one latency histogram (HdrHistogram) and its text format;
//! * [`ise`]: the ISE indices (19)–(21);
//! * [`summary`]: the run summary (`summary.json`), with the torque-bound checks;
//! * [`status`]: the live status line and the end-of-run report;
//! * [`faults`]: fault detection, losses and recoveries of the processes;
//! * [`noise`]: what the machine did to the run (steal, interrupts, involuntary context
//!   switches, run-queue wait, from `/proc`), sampled beside the drain loop;
//! * [`handover`]: what a monitor leaves for the one continuing its run (`monitor-state.json`);
//! * [`output`]: `config.toml` and `summary.json`, written whole.
//!
//! ```
//! use adrc_monitor::ise::Ise;
//! let mut ise = Ise::new(1e-3);
//! ise.add(0.1, &[0.0, 0.0, 0.0]);
//! assert!((ise.beta() - 1e-5).abs() < 1e-18);
//! ```
#![deny(missing_docs)]

pub mod capture;
pub mod end_to_end;
pub mod faults;
pub mod handover;
pub mod histograms;
pub mod intervals;
pub mod ise;
pub mod latency;
pub mod noise;
pub mod output;
pub mod record;
pub mod recorder;
pub mod session;
pub mod status;
pub mod summary;
pub mod timing;
