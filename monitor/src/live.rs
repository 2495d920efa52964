//! The paths the monitor binary and `adrc-log` import the monitor's bookkeeping from:
//! re-exports of [`crate::recorder`], [`crate::timing`], [`crate::histograms`],
//! [`crate::status`] and [`crate::record`], which hold it.

pub use crate::histograms::Histograms;
pub use crate::record::record_without_torque;
pub use crate::recorder::{Drain, LiveRow, Recorder, DEFAULT_JOIN_WINDOW_TICKS};
pub use crate::status::{report, status_line};
pub use crate::timing::{TimingRow, TIMING_FILE, TIMING_HEADER};
