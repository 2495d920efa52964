//! The robustness sweep (`sim sweep`, docs/robustness.md): named variations of the run
//! configuration ([`spec`]), each case run with both laws in parallel, in this process or
//! through the process set in lockstep ([`run`]), one row of indices per run ([`metrics`]),
//! written as `sweep.csv`, `sweep.md` and figures ([`report`]).
//!
//! ```
//! use adrc_common::config::Config;
//! use adrc_sim::sweep::{run::{run_sweep, Via}, spec::Sweep};
//! let mut base = Config::default();
//! base.scenario.horizon_s = 0.05;
//! let sweep = Sweep::from_toml_str(
//!     "laws = [\"adrc\"]\n[[parameter]]\nname = \"d\"\n\
//!      key = \"robustness.measurement_delay_ticks\"\nvalues = [0, 2]\n",
//!     &base,
//! )
//! .unwrap();
//! let rows = run_sweep(&sweep, &Via::InProcess, 2, |_| {}).unwrap();
//! assert_eq!(rows.len(), 2);
//! assert_eq!((rows[0].case.as_str(), rows[1].case.as_str()), ("nominal", "d=2"));
//! ```

pub mod metrics;
pub mod report;
pub mod run;
pub mod spec;

use std::path::{Path, PathBuf};

pub use metrics::Row;
pub use spec::Sweep;

/// Why a sweep's files could not be written.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// A file or the directory could not be written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The path.
        path: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// A figure could not be drawn.
    #[error(transparent)]
    Figure(#[from] adrc_figures::FigureError),
}

/// Writes `sweep.csv`, `sweep.md` and (unless `figures` is false) the figures into `dir`;
/// returns the files written. `sweep_file` and `config_file` are how `sweep.md` names the
/// sweep file and the base configuration.
///
/// # Errors
/// [`OutputError`].
pub fn write_outputs(
    dir: &Path,
    sweep: &Sweep,
    rows: &[Row],
    sweep_file: &str,
    config_file: &str,
    figures: bool,
) -> Result<Vec<PathBuf>, OutputError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source: std::io::Error| OutputError::Io { path, source }
    };
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let csv = dir.join("sweep.csv");
    std::fs::write(&csv, report::csv(rows)).map_err(io(&csv))?;
    let md = dir.join("sweep.md");
    std::fs::write(&md, report::markdown(sweep, sweep_file, config_file, rows)).map_err(io(&md))?;
    let mut files = vec![csv, md];
    if figures {
        files.extend(report::figures(sweep, rows, dir)?);
    }
    Ok(files)
}
