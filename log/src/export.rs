//! The files of a run directory, from its run log: the one place they are produced, for the
//! monitor's runs (it runs `adrc-log export` at the end) and for `sim` (in-process) alike.
//!
//! From the replay ([`crate::replay`]) it writes, each atomically (temporary file + rename):
//! * `ticks.csv`: every row ([`crate::ticks_csv`]), with the columns that say which replica
//!   served when the log shows a hot standby;
//! * `timing.csv` and the `.hgrm` latency histograms — multi-process logs only: an in-process
//!   log ([`Origin::InProcess`], every receive stamp 0) has no timing to show; beside them
//!   `loop_latency.hlog` and `tick_lateness.hlog`, the same values one interval per second
//!   (HdrHistogram interval logs, [`adrc_monitor::intervals`]);
//! * `run.mcap` when asked ([`Options::mcap`]): the rows, the timing and the faults as MCAP,
//!   for Foxglove ([`crate::mcap`]);
//! * `summary.json`: [`Recorder::summary`](adrc_monitor::recorder::Recorder::summary), except
//!   - its `faults`, taken from the live monitor's fault record (`monitor-state.json`) when
//!     the run directory has one: losses by silence or by a dead node, and restarts, were seen
//!     on the wall clock and on the nodes' liveness, which the log does not hold; only the
//!     run counters in it come from the replay. Without the file (or when it cannot be read)
//!     the replay's own fault detector, fed by the data alone, gives them, with a warning;
//!   - its `noise`, the monitor's noise record (`noise-samples.csv`, [`adrc_monitor::noise`])
//!     over the replayed ticks, when the run directory has one: the samples of the machine are
//!     not in the log; without the file `noise` is left out;
//!   - for an in-process log, the fields `sim` has always written (those of
//!     [`SummaryBuilder`](adrc_monitor::summary::SummaryBuilder)) and none of the monitor's
//!     (`latency_ns`, `mode`, timing, faults, ...), so nothing downstream of `sim` changes;
//! * the figures (Figures 3–6 of the run), unless asked not to, and only when there are rows.
//!
//! `summary.json` is written after the CSV files and the histograms: its presence says the
//! others are complete.

use std::path::{Path, PathBuf};

use adrc_figures::FigureError;
use adrc_monitor::faults::{FaultDetector, Faults, RunCounters};
use adrc_monitor::handover::{Handover, STATE_FILE};
use adrc_monitor::noise::analysis::{analyse, NoiseSummary, TickSpan};
use adrc_monitor::noise::file::{self as noise_file, NOISE_FILE};
use adrc_monitor::output::{write_summary, SUMMARY_FILE};
use adrc_monitor::summary::Summary;

use adrc_common::config::Mode;
use adrc_monitor::intervals::{write_interval_log, IntervalSeries};

use crate::figures::figure_run;
use crate::files::{write_atomically, WriteError};
use crate::mcap::{write_mcap, Input, TimeBase, MCAP_FILE};
use crate::replay::{replay, LogEnd, Origin, Replay, ReplayError, RUN_LOG_FILE};
use crate::ticks_csv::{write_rows, TICKS_FILE};
use crate::timing_csv::{write_timing, TIMING_FILE};
use crate::wall_clock::{Source, WallClock};

/// What to write besides the data files.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Options {
    /// Draw the figures.
    pub figures: bool,
    /// Write `run.mcap`.
    pub mcap: bool,
}

impl Default for Options {
    fn default() -> Options {
        Options {
            figures: true,
            mcap: false,
        }
    }
}

/// The interval logs beside the `.hgrm` files: their names and what they hold.
pub const HLOG_FILES: [&str; 2] = ["loop_latency.hlog", "tick_lateness.hlog"];

/// What an export did.
#[derive(Debug, Clone)]
pub struct Export {
    /// The run directory.
    pub dir: PathBuf,
    /// The summary written as `summary.json`.
    pub summary: Summary,
    /// Who wrote the log.
    pub origin: Origin,
    /// How far the log was read (damage: [`LogEnd::dropped`]).
    pub log: LogEnd,
    /// The files written, in the order written.
    pub files: Vec<PathBuf>,
    /// What the caller should tell the user (a missing fault record, no figures drawn).
    pub warnings: Vec<String>,
}

/// Why an export failed.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// The log could not be replayed.
    #[error(transparent)]
    Replay(#[from] ReplayError),
    /// A file could not be written.
    #[error(transparent)]
    Write(#[from] WriteError),
    /// The figures could not be drawn (the other files are written).
    #[error("cannot draw the figures into {}: {source}", dir.display())]
    Figures {
        /// The run directory.
        dir: PathBuf,
        /// Why.
        #[source]
        source: FigureError,
    },
}

/// Exports the run log of the run directory `dir` (`dir/run.log`) into `dir` (see the module
/// documentation).
///
/// # Errors
/// [`ExportError`]; a damaged log is no error as long as a sample could be read (see
/// [`Export::log`]).
pub fn export(dir: &Path, options: Options) -> Result<Export, ExportError> {
    let replay = replay(&dir.join(RUN_LOG_FILE))?;
    let (summary, mut warnings) = summarise(dir, &replay);
    // The wall clock of a realtime run, read once for the interval logs and the MCAP file.
    let wall = (replay.origin == Origin::MultiProcess).then(|| WallClock::of_run(dir));
    if options.mcap {
        let realtime = replay.config.runtime.mode == Mode::Realtime;
        if realtime && wall.as_ref().is_some_and(|w| w.source() == Source::Now) {
            warnings.push(format!(
                "no plant announcement of tick 0 in {}: run.mcap's log times are the State \
                 publications moved to the wall clock by the clocks' offset now",
                dir.join("logs").display()
            ));
        }
    }
    // run.mcap on a thread of its own, beside the other data files: the two read the rows and
    // nothing else, and on two CPUs the export takes about the time of the larger (a 60 s run,
    // docs/outputs.md: ~0.45 s of MCAP against ~0.35 s of ticks.csv).
    let (data, mcap) = std::thread::scope(|s| {
        let mcap = options
            .mcap
            .then(|| s.spawn(|| write_run_mcap(dir, &replay, &summary, wall.as_ref())));
        let data = write_data_files(dir, &replay, wall.as_ref());
        let mcap = mcap.map(|h| {
            h.join()
                .unwrap_or_else(|panic| std::panic::resume_unwind(panic))
        });
        (data, mcap)
    });
    let mut files = data?;
    if let Some(mcap) = mcap {
        files.push(mcap?);
    }
    files.push(write_summary_file(dir, &summary)?);
    if options.figures {
        if replay.rows.is_empty() {
            warnings.push("no rows: no figures drawn".to_string());
        } else {
            let run = figure_run(replay.rows.iter().map(|r| &r.record), &summary);
            let drawn =
                adrc_figures::render_run(&run, dir).map_err(|source| ExportError::Figures {
                    dir: dir.to_path_buf(),
                    source,
                })?;
            files.extend(drawn);
        }
    }
    Ok(Export {
        dir: dir.to_path_buf(),
        summary,
        origin: replay.origin,
        log: replay.log,
        files,
        warnings,
    })
}

/// `ticks.csv` and, for a multi-process log, `timing.csv`, the `.hgrm` histograms and the
/// `.hlog` interval logs (on the wall clock `wall`): the files written, in order.
fn write_data_files(
    dir: &Path,
    replay: &Replay,
    wall: Option<&WallClock>,
) -> Result<Vec<PathBuf>, WriteError> {
    let mut files = Vec::new();
    let ticks = dir.join(TICKS_FILE);
    // The standby columns for the whole file or not at all, as the whole log says.
    write_rows(&ticks, &replay.rows, replay.recorder.has_standby())?;
    files.push(ticks);
    if replay.origin == Origin::MultiProcess {
        let timing = dir.join(TIMING_FILE);
        write_timing(&timing, replay.rows.iter().map(|r| &r.timing))?;
        files.push(timing);
        for (name, hist) in replay.recorder.histograms().files() {
            let path = dir.join(name);
            write_atomically(&path, |w| hist.write_percentile_distribution(w, 1000.0))?;
            files.push(path);
        }
    }
    if let Some(w) = wall {
        files.extend(write_interval_logs(dir, replay, w)?);
    }
    Ok(files)
}

/// Replays the run log of `dir` and writes only `dir/summary.json` (a summary redone, e.g.
/// after the fault record changed).
///
/// # Errors
/// As [`export`].
pub fn export_summary(dir: &Path) -> Result<Export, ExportError> {
    let replay = replay(&dir.join(RUN_LOG_FILE))?;
    let (summary, warnings) = summarise(dir, &replay);
    let files = vec![write_summary_file(dir, &summary)?];
    Ok(Export {
        dir: dir.to_path_buf(),
        summary,
        origin: replay.origin,
        log: replay.log,
        files,
        warnings,
    })
}

/// Writes `loop_latency.hlog` and `tick_lateness.hlog` from the replay's intervals, interval 0
/// at the first State's publication on the wall clock `wall`.
fn write_interval_logs(
    dir: &Path,
    replay: &Replay,
    wall: &WallClock,
) -> Result<Vec<PathBuf>, WriteError> {
    let Some(iv) = replay.recorder.histograms().intervals() else {
        return Ok(Vec::new());
    };
    let first_epoch = replay.rows.first().map_or(0, |r| r.epoch);
    let start = wall.system_time(first_epoch, iv.origin_ns().unwrap_or(0));
    let series: [(&str, &IntervalSeries, &str); 2] = [
        (HLOG_FILES[0], &iv.loop_latency, "loop latency"),
        (HLOG_FILES[1], &iv.tick_lateness, "tick lateness"),
    ];
    let mut files = Vec::new();
    for (name, s, what) in series {
        let path = dir.join(name);
        write_atomically(&path, |w| write_interval_log(w, s, what, start))?;
        files.push(path);
    }
    Ok(files)
}

/// Writes `run.mcap`: times simulated for an in-process or lockstep run, on the wall clock
/// for a realtime one.
fn write_run_mcap(
    dir: &Path,
    replay: &Replay,
    summary: &Summary,
    wall: Option<&WallClock>,
) -> Result<PathBuf, WriteError> {
    let multi = replay.origin == Origin::MultiProcess;
    let realtime = multi && replay.config.runtime.mode == Mode::Realtime;
    let time_base = match wall {
        Some(w) if realtime => TimeBase::Realtime(w.clone()),
        _ => TimeBase::Simulated,
    };
    let mode = match (multi, replay.config.runtime.mode) {
        (false, _) => "in-process",
        (true, Mode::Lockstep) => "lockstep",
        (true, Mode::Realtime) => "realtime",
    };
    let input = Input {
        rows: &replay.rows,
        summary,
        mode,
        timing: multi,
        time_base: &time_base,
    };
    let path = dir.join(MCAP_FILE);
    write_atomically(&path, |w| write_mcap(w, &input))?;
    Ok(path)
}

fn write_summary_file(dir: &Path, summary: &Summary) -> Result<PathBuf, WriteError> {
    let path = dir.join(SUMMARY_FILE);
    write_summary(dir, summary).map_err(|source| WriteError {
        path: path.clone(),
        source,
    })?;
    Ok(path)
}

/// The summary of `replay`, with the fault record of `dir` for a multi-process log, and the
/// warnings about it.
fn summarise(dir: &Path, replay: &Replay) -> (Summary, Vec<String>) {
    if replay.origin == Origin::InProcess {
        return (replay.recorder.signal_summary(), Vec::new());
    }
    let summary = replay.recorder.summary();
    let (handover, warning) = match Handover::read(dir) {
        Ok(Some(h)) => (Some(h), None),
        Ok(None) => (
            None,
            Some(format!(
                "no {STATE_FILE} in {}: the summary's faults are what the samples alone show \
                 (no losses by silence or by a dead node, no restarts seen by liveness)",
                dir.display()
            )),
        ),
        Err(e) => (
            None,
            Some(format!(
                "{e}; the summary's faults are what the samples alone show"
            )),
        ),
    };
    let mut summary = summary_with_faults(replay, summary, handover.as_ref());
    let mut warnings: Vec<String> = warning.into_iter().collect();
    summary.noise = noise_of(dir, replay, &mut warnings);
    (summary, warnings)
}

/// The noise record of `dir` over the ticks of `replay`; None (left out of the summary) when
/// there is no record or too little of it, with a warning when it could not be read or had
/// damaged lines.
fn noise_of(dir: &Path, replay: &Replay, warnings: &mut Vec<String>) -> Option<NoiseSummary> {
    let parsed = match noise_file::read(dir) {
        Ok(Some(p)) => p,
        Ok(None) => return None,
        Err(e) => {
            warnings.push(format!(
                "cannot read {}: {e}; the summary has no noise record",
                dir.join(NOISE_FILE).display()
            ));
            return None;
        }
    };
    if parsed.bad_lines > 0 {
        warnings.push(format!(
            "{}: {} damaged line(s) skipped",
            dir.join(NOISE_FILE).display(),
            parsed.bad_lines
        ));
    }
    let (ticks, deadline_ns) = tick_spans(replay);
    analyse(&parsed.samples, Some(&ticks), deadline_ns)
}

/// Every tick whose arrival is known, as the noise record's coincidence count sees it (the
/// end-to-end figure of [`adrc_monitor::end_to_end`]), and the plant's deadline, ns.
fn tick_spans(replay: &Replay) -> (Vec<TickSpan>, u64) {
    let c = &replay.config;
    let deadline_ns = (c.scenario.period_s * c.runtime.deadline_fraction * 1e9).round() as u64;
    let rows = &replay.rows;
    let spans = rows
        .iter()
        .enumerate()
        .filter_map(|(i, r)| {
            let t = &r.timing;
            let after_publish_ns = match t.loop_latency_ns {
                Some(l) => l,
                None => {
                    // A miss only when the next State reported on it (else: unknown, the
                    // last tick or a gap).
                    rows.get(i + 1)
                        .filter(|n| n.epoch == r.epoch && n.timing.tick == t.tick + 1)?;
                    t.torque_publish_ns
                        .map_or(deadline_ns, |p| p.saturating_sub(t.state_publish_ns))
                        .max(deadline_ns)
                }
            };
            Some(TickSpan {
                start_ns: t.state_publish_ns.saturating_sub(t.tick_lateness_ns),
                end_ns: t.state_publish_ns.saturating_add(after_publish_ns),
                value_ns: t.tick_lateness_ns.saturating_add(after_publish_ns),
                missed: t.loop_latency_ns.is_none(),
            })
        })
        .collect();
    (spans, deadline_ns)
}

/// `summary` with its faults from `handover` (the live monitor's record) when there is one.
fn summary_with_faults(
    replay: &Replay,
    mut summary: Summary,
    handover: Option<&Handover>,
) -> Summary {
    if let Some(h) = handover {
        summary.faults = Some(faults_of(replay, &summary, h));
    }
    summary
}

/// The `faults` of a run whose live monitor left `handover`: its episodes and restarts, the
/// counters of `summary`. Through the monitor's own [`FaultDetector`] (restored from the
/// record, fed nothing), so that the record becomes `faults` exactly as it would have live.
fn faults_of(replay: &Replay, summary: &Summary, handover: &Handover) -> Faults {
    let mut detector = FaultDetector::new(&replay.config);
    detector.restore(&handover.faults, None);
    detector.faults(RunCounters {
        deadline_misses: summary.deadline_misses,
        failsafe_ticks: summary.failsafe_ticks,
        degraded_ticks: summary.degraded_ticks,
        ticks_without_torque: summary.ticks_without_torque.unwrap_or(0),
    })
}
