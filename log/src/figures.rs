//! The figures' data of a run ([`adrc_figures::Run`]), from its ticks in memory — as the export
//! holds them after a replay — or from a run directory on disk, read with this crate's
//! `ticks.csv` reader (`sim figures`, `sim compare`). The figures crate parses no `ticks.csv`
//! itself, so that the workspace has one reader of it.

use std::path::Path;

use adrc_figures::{FigureError, Run, RunInfo, Sample};
use adrc_monitor::record::TickRecord;
use adrc_monitor::summary::Summary;

use crate::ticks_csv::{read_ticks, ReadError, TICKS_FILE};

/// Why a run directory's figures data could not be read.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// `ticks.csv` could not be read.
    #[error(transparent)]
    Ticks(#[from] ReadError),
    /// `summary.json` could not be read.
    #[error(transparent)]
    Summary(#[from] FigureError),
}

/// The values of one row that the figures draw.
#[must_use]
pub fn sample_of(r: &TickRecord) -> Sample {
    Sample {
        tick: r.tick,
        t_s: r.t_s,
        q: r.q,
        w_rad_s: r.omega_rad_s,
        qd: r.q_d,
        wd_rad_s: r.omega_d_rad_s,
        qe: r.q_err,
        we_rad_s: r.omega_e_rad_s,
        torque_nm: r.torque_nm,
        zeta_hat_nm: r.zeta_hat_nm,
        dist_nm: r.disturbance_nm,
        zeta_nm: r.zeta_nm,
        flags: r.flags,
    }
}

/// The run-level values of `summary` that the figures show.
#[must_use]
pub fn info_of(summary: &Summary) -> RunInfo {
    RunInfo {
        law: summary.law.clone(),
        ticks: summary.ticks,
        period_s: summary.period_s,
        ise_beta: summary.ise_beta,
        ise_omega_e: summary.ise_omega_e,
        torque_limit_nm: summary.torque_limit_nm,
    }
}

/// The figures' run of `records` with `summary`.
#[must_use]
pub fn figure_run<'a>(records: impl IntoIterator<Item = &'a TickRecord>, summary: &Summary) -> Run {
    Run::from_samples(info_of(summary), records.into_iter().map(sample_of))
}

/// Reads the figures' run of the run directory `dir`: its `ticks.csv` and `summary.json`.
///
/// # Errors
/// [`LoadError`] naming the file (and the line or field).
pub fn load_run(dir: &Path) -> Result<Run, LoadError> {
    let info = adrc_figures::read_summary(dir)?;
    let records = read_ticks(&dir.join(TICKS_FILE))?;
    Ok(Run::from_samples(info, records.iter().map(sample_of)))
}
