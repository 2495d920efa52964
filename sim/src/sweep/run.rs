//! Running a sweep's cases: in this process (one simulation per worker thread), or each case
//! through the process set in lockstep (`adrc-launch --mode lockstep`, its own prefix per
//! run). Either way a run's row comes from its tick records ([`super::metrics::row`]), and the
//! rows come back in the sweep's order whatever the order the workers finish in.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use adrc_common::config::{ConfigError, Law};

use super::metrics::{row, Row};
use super::spec::{Case, Sweep};

/// Where each case runs.
#[derive(Debug, Clone)]
pub enum Via {
    /// In this process ([`crate::simulate`]).
    InProcess,
    /// Through the process set in lockstep.
    Processes(ProcessOptions),
}

/// How the process set of each case is launched.
#[derive(Debug, Clone)]
pub struct ProcessOptions {
    /// Where `adrc-launch` and the four binaries are.
    pub bin_dir: PathBuf,
    /// The run `c<case>-<law>` of the sweep runs on the iceoryx2 prefix `<prefix>-c<case>-<law>`.
    pub prefix: String,
    /// Each run's directory is `<work_dir>/c<case>-<law>` (its config, the launcher's log and
    /// the run directory `run/`).
    pub work_dir: PathBuf,
    /// Keep each run's directory (by default it is removed once its row is read).
    pub keep_runs: bool,
}

/// Why a run of the sweep failed.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The case's configuration was refused.
    #[error("case `{case}`: {source}")]
    Config {
        /// The case.
        case: String,
        /// The refusal.
        #[source]
        source: ConfigError,
    },
    /// A file or directory of the run could not be written, read or removed.
    #[error("{}: {source}", path.display())]
    Io {
        /// The path.
        path: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// The process set's run failed.
    #[error("case `{case}` with {law} through the processes: {what} (see {})", log.display())]
    Launch {
        /// The case.
        case: String,
        /// The law.
        law: Law,
        /// What went wrong.
        what: String,
        /// The launcher's output.
        log: PathBuf,
    },
    /// The run's `ticks.csv` could not be read.
    #[error(transparent)]
    Ticks(#[from] adrc_log::ticks_csv::ReadError),
}

/// A run that has just finished, as the progress callback sees it.
#[derive(Debug, Clone)]
pub struct Finished<'a> {
    /// Runs finished so far, this one included.
    pub done: usize,
    /// Runs in all.
    pub total: usize,
    /// Its row.
    pub row: &'a Row,
    /// Its wall time.
    pub elapsed: Duration,
}

/// The prefix, run directory name and law tag of run (`case`, `law`): `c<case>-<adrc|pd>`.
#[must_use]
pub fn run_tag(case: usize, law: Law) -> String {
    let law = match law {
        Law::Adrc => "adrc",
        Law::QuaternionPd => "pd",
    };
    format!("c{case}-{law}")
}

/// Runs every case of `sweep` with every law on `jobs` worker threads, calling `progress` as
/// each run finishes; returns the rows in case order, the laws in the sweep's order within a
/// case. The first failure stops the workers from starting new runs and is returned.
///
/// # Errors
/// [`RunError`] of the first run that failed.
pub fn run_sweep(
    sweep: &Sweep,
    via: &Via,
    jobs: usize,
    mut progress: impl FnMut(&Finished<'_>),
) -> Result<Vec<Row>, RunError> {
    let total = sweep.runs();
    let laws = sweep.laws.len();
    let next = AtomicUsize::new(0);
    let stop = AtomicBool::new(false);
    let mut rows: Vec<Option<Row>> = vec![None; total];
    let mut first_error = None;
    std::thread::scope(|scope| {
        let (tx, rx) = mpsc::channel();
        for _ in 0..jobs.clamp(1, total.max(1)) {
            let tx = tx.clone();
            let (next, stop) = (&next, &stop);
            scope.spawn(move || loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                if i >= total || stop.load(Ordering::Relaxed) {
                    return;
                }
                let (c, law) = (i / laws, sweep.laws[i % laws]);
                let started = Instant::now();
                let result = run_one(c, &sweep.cases[c], law, via);
                if tx.send((i, result, started.elapsed())).is_err() {
                    return;
                }
            });
        }
        drop(tx);
        let mut done = 0;
        for (i, result, elapsed) in rx {
            match result {
                Ok(r) => {
                    done += 1;
                    progress(&Finished {
                        done,
                        total,
                        row: &r,
                        elapsed,
                    });
                    rows[i] = Some(r);
                }
                Err(e) => {
                    stop.store(true, Ordering::Relaxed);
                    first_error.get_or_insert(e);
                }
            }
        }
    });
    match first_error {
        Some(e) => Err(e),
        None => Ok(rows
            .into_iter()
            .map(|r| r.expect("every run reported"))
            .collect()),
    }
}

fn run_one(index: usize, case: &Case, law: Law, via: &Via) -> Result<Row, RunError> {
    match via {
        Via::InProcess => {
            let run = crate::simulate(&case.config, law).map_err(|source| RunError::Config {
                case: case.name.clone(),
                source,
            })?;
            Ok(row(&case.name, &case.config, law, &run.records))
        }
        Via::Processes(opts) => through_processes(index, case, law, opts),
    }
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> RunError + '_ {
    move |source| RunError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// One lockstep run of the process set: `adrc-launch --mode lockstep` on the case's config,
/// then its `ticks.csv` read back.
fn through_processes(
    index: usize,
    case: &Case,
    law: Law,
    opts: &ProcessOptions,
) -> Result<Row, RunError> {
    let tag = run_tag(index, law);
    let dir = opts.work_dir.join(&tag);
    // A directory of an earlier sweep into the same --out: ours to replace (the launcher
    // refuses a directory that holds a run).
    if dir.exists() {
        std::fs::remove_dir_all(&dir).map_err(io(&dir))?;
    }
    std::fs::create_dir_all(&dir).map_err(io(&dir))?;
    let config_path = dir.join("config.toml");
    std::fs::write(&config_path, case.config.to_toml_string()).map_err(io(&config_path))?;
    let log = dir.join("launch.log");
    let log_file = std::fs::File::create(&log).map_err(io(&log))?;
    let log_err = log_file.try_clone().map_err(io(&log))?;
    let out = dir.join("run");
    let launcher = opts.bin_dir.join("adrc-launch");
    let failed = |what: String| RunError::Launch {
        case: case.name.clone(),
        law,
        what,
        log: log.clone(),
    };
    let status = Command::new(&launcher)
        .arg("--config")
        .arg(&config_path)
        .args(["--mode", "lockstep", "--law", law.name(), "--no-figures"])
        .arg("--out")
        .arg(&out)
        .arg("--prefix")
        .arg(format!("{}-{tag}", opts.prefix))
        .arg("--bin-dir")
        .arg(&opts.bin_dir)
        .stdin(Stdio::null())
        .stdout(log_file)
        .stderr(log_err)
        .status()
        .map_err(|e| failed(format!("cannot start {}: {e}", launcher.display())))?;
    if !status.success() {
        return Err(failed(format!("adrc-launch exited with {status}")));
    }
    let records = adrc_log::ticks_csv::read_ticks(&out.join("ticks.csv"))?;
    let expected = case.config.scenario.horizon_ticks() + 1;
    if records.len() as u64 != expected {
        return Err(failed(format!(
            "ticks.csv has {} rows, the run {expected} ticks",
            records.len()
        )));
    }
    let r = row(&case.name, &case.config, law, &records);
    if !opts.keep_runs {
        std::fs::remove_dir_all(&dir).map_err(io(&dir))?;
    }
    Ok(r)
}
