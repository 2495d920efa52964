//! `adrc-log`: the one place where a run's files come from — its run log (`run.log`, the raw
//! samples the monitor or `sim` received, [`adrc_runlog`]) replayed through the monitor's own
//! bookkeeping, and written out as `ticks.csv`, `timing.csv`, the latency histograms,
//! `summary.json` and the figures. The monitor's hot path writes no text; at the end of a run
//! it runs `adrc-log export RUN_DIR`, and `sim` calls [`export::export`] in-process, so that
//! every run directory's files are made by the same code.
//!
//! * [`replay`]: the log through [`adrc_monitor::recorder::Recorder`], deciding at the drain marks
//!   as the monitor did, and where and why the log ended;
//! * [`ticks_csv`]: the workspace's `ticks.csv` writer and reader;
//! * [`timing_csv`]: the `timing.csv` writer;
//! * [`export`]: the run directory's files from a replay;
//! * [`figures`]: the figures' data ([`adrc_figures::Run`]) from ticks in memory or on disk;
//! * [`mcap`]: `run.mcap`, the run for Foxglove, with its schemas in [`mcap_schema`];
//! * [`wall_clock`]: a multi-process run's CLOCK_MONOTONIC stamps on CLOCK_REALTIME;
//! * [`files`]: atomic writes (temporary file + rename).
//!
//! ```no_run
//! use std::path::Path;
//! let done = adrc_log::export::export(Path::new("runs/x"), Default::default())?;
//! if let Some(dropped) = done.log.dropped() {
//!     eprintln!("warning: {dropped}");
//! }
//! # Ok::<(), adrc_log::export::ExportError>(())
//! ```
#![deny(missing_docs)]

pub mod export;
pub mod figures;
pub mod files;
pub mod mcap;
pub mod mcap_schema;
pub mod replay;
pub mod ticks_csv;
pub mod timing_csv;
pub mod wall_clock;

pub use replay::RUN_LOG_FILE;
