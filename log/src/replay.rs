//! Replaying a run log through the monitor's own bookkeeping, so that every file of a run is
//! decided by the code that decides it live, once.
//!
//! The monitor appends every sample it drains to `run.log` in arrival order and a drain mark
//! after each drain that brought something ([`adrc_runlog::Record::Drain`]); it decides rows
//! after each drain ([`Recorder::on_drain`], then [`Recorder::poll`]). The replay does the
//! same at the same marks: the samples between two marks form one [`Drain`] (pushed in log
//! order), then `on_drain` and `poll`; after the last record, the samples after the last mark
//! (a monitor killed mid-drain: received, never decided) form a last drain, and
//! [`Recorder::finish`] writes what is still pending, as a monitor ending its recording does.
//! The rows are those the monitor decided, in its order.
//!
//! What the log cannot tell — the wall clock between drains (the plant's silence) and which
//! processes were alive — is not replayed: the fault record of the live monitor
//! (`monitor-state.json`) is the authority there (see [`crate::export`]).
//!
//! A log is read up to its first invalid record ([`adrc_runlog::End`]); what follows is
//! reported in [`LogEnd`], never read. Nothing here panics on a damaged or foreign file: every
//! problem is a [`ReplayError`] or a [`LogEnd`] that says what was dropped. Valid records of
//! absurd content (ticks or time stamps near `u64::MAX`) can overflow the recorder's unchecked
//! arithmetic in a debug build; that panic is caught and reported as
//! [`ReplayError::Recorder`], naming the record.

use std::fs::File;
use std::io::{self, Read, Seek, SeekFrom};
use std::panic::AssertUnwindSafe;
use std::path::{Path, PathBuf};

use adrc_common::config::{Config, ConfigError};
use adrc_monitor::recorder::{Drain, LiveRow, Recorder};
use adrc_runlog::{Defect, End, Record, RunLog, RunLogError};

/// The run log's file in a run directory (`run.log`): the monitor's name for it, which it
/// writes and this crate reads, defined once.
pub use adrc_monitor::capture::RUN_LOG_FILE;

/// Where a log came from, told by its receive stamps.
///
/// The monitor stamps every sample with CLOCK_MONOTONIC when it received it, which is never 0
/// on a running machine; the in-process `sim` has no reception and stamps every record 0. So a
/// log whose every record is stamped 0 is an in-process one: its samples carry no timing
/// (publish times, latencies and hops are all 0), and it has no `timing.csv`, no histograms
/// and the in-process summary.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Origin {
    /// Written by `sim`: every receive stamp is 0.
    InProcess,
    /// Written by the monitor of the process set.
    MultiProcess,
}

/// How far a log was read, and what was not.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LogEnd {
    /// Valid records read (samples and drain marks).
    pub records: u64,
    /// Of those, samples (`State`, `Torque`, `Estimate`).
    pub samples: u64,
    /// Where and why the records ended.
    pub end: End,
    /// The file's length, bytes.
    pub file_bytes: u64,
    /// Bytes not read after the end: from its offset to the last non-zero byte of the file
    /// (the preallocated zeros after that are no data); 0 for a clean end.
    pub unread_bytes: u64,
}

impl LogEnd {
    /// The log is damaged: records were dropped (a torn tail or a corrupt record).
    #[must_use]
    pub fn is_damaged(&self) -> bool {
        !matches!(self.end, End::Clean { .. })
    }

    /// What was dropped, e.g. `kept 4004 records; dropped the last 200 bytes at offset 123456:
    /// torn last record: cut short, 32 bytes missing`; `None` for a clean end.
    #[must_use]
    pub fn dropped(&self) -> Option<String> {
        let (offset, what, defect) = match self.end {
            End::Clean { .. } => return None,
            End::TornTail { offset, defect } => (offset, "torn last record", defect),
            End::Corrupt { offset, defect } => (offset, "damaged record", defect),
        };
        Some(format!(
            "kept {} records; dropped the last {} bytes at offset {offset}: {what}: {}",
            self.records,
            self.unread_bytes,
            describe_defect(defect)
        ))
    }
}

/// A [`Defect`] in words.
#[must_use]
pub fn describe_defect(defect: Defect) -> String {
    match defect {
        Defect::Truncated { missing_bytes } => {
            format!("cut short, {missing_bytes} bytes missing")
        }
        Defect::UnknownKind { code } => format!("unknown record kind {code}"),
        Defect::Checksum { stored, computed } => {
            format!("checksum mismatch (stored {stored:#010x}, computed {computed:#010x})")
        }
    }
}

/// Why a log could not be replayed at all.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The file is empty.
    #[error("{} is empty (0 bytes): not a run log", path.display())]
    EmptyFile {
        /// The file.
        path: PathBuf,
    },
    /// The file could not be opened as a run log: missing, not a run log, another format
    /// version or sample layout, a truncated or damaged header.
    #[error(transparent)]
    Open(#[from] RunLogError),
    /// The configuration in the header is not a valid one.
    #[error("{}: the config in its header is not valid: {source}", path.display())]
    Config {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: ConfigError,
    },
    /// No sample could be read: nothing to export.
    #[error("{}: no valid sample in the log ({})", path.display(), describe_end(*end))]
    NoSamples {
        /// The file.
        path: PathBuf,
        /// Where the records ended.
        end: End,
    },
    /// The monitor's recorder failed on a record (a defect of `adrc_monitor::live` that such a
    /// record exposes; the live monitor would have failed on it too).
    #[error(
        "{}: the monitor's recorder failed at record {record}: {message}",
        path.display()
    )]
    Recorder {
        /// The file.
        path: PathBuf,
        /// Records read when it failed (the one it failed on is the last of them).
        record: u64,
        /// The panic's message.
        message: String,
    },
    /// The bytes after the end could not be read (to say how many were dropped).
    #[error("cannot read {}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        #[source]
        source: io::Error,
    },
}

fn describe_end(end: End) -> String {
    match end {
        End::Clean { offset } => format!("it ends cleanly at byte {offset}"),
        End::TornTail { offset, defect } => {
            format!("torn record at byte {offset}: {}", describe_defect(defect))
        }
        End::Corrupt { offset, defect } => {
            format!(
                "damaged record at byte {offset}: {}",
                describe_defect(defect)
            )
        }
    }
}

/// A log replayed: the rows the monitor decided and its bookkeeping at the end.
#[derive(Debug)]
pub struct Replay {
    /// The log.
    pub path: PathBuf,
    /// The resolved configuration, from the log's header.
    pub config: Config,
    /// Who wrote the log.
    pub origin: Origin,
    /// Every row, in the order decided (`ticks.csv` and `timing.csv`).
    pub rows: Vec<LiveRow>,
    /// The recorder after [`Recorder::finish`]: its summary, histograms, rejections.
    pub recorder: Recorder,
    /// How far the log was read.
    pub log: LogEnd,
}

/// Replays the run log at `path` (see the module documentation).
///
/// # Errors
/// [`ReplayError`] when nothing can be replayed: the file is empty, missing or not a run log
/// of this format and layout, its config is invalid, or it holds no valid sample. A log that
/// ends in a torn or damaged record is replayed up to it, with [`LogEnd`] saying so.
pub fn replay(path: &Path) -> Result<Replay, ReplayError> {
    let io = |source| ReplayError::Io {
        path: path.to_path_buf(),
        source,
    };
    if std::fs::metadata(path).is_ok_and(|m| m.is_file() && m.len() == 0) {
        return Err(ReplayError::EmptyFile {
            path: path.to_path_buf(),
        });
    }
    let log = RunLog::open(path)?;
    let config =
        Config::from_toml_str(log.config_toml()).map_err(|source| ReplayError::Config {
            path: path.to_path_buf(),
            source,
        })?;
    let mut read = Progress::default();
    // The recorder is the monitor's code, fed data from other processes: should a record it
    // was not written for make it panic (an arithmetic overflow on an absurd tick, say), the
    // replay reports that record instead of dying.
    let decided =
        std::panic::catch_unwind(AssertUnwindSafe(|| decide_all(&log, &config, &mut read)));
    let (rec, rows, end) = decided.map_err(|panic| ReplayError::Recorder {
        path: path.to_path_buf(),
        record: read.records,
        message: panic_message(panic.as_ref()),
    })?;
    let Progress {
        records,
        samples,
        stamped,
    } = read;
    if samples == 0 {
        return Err(ReplayError::NoSamples {
            path: path.to_path_buf(),
            end,
        });
    }
    let unread_bytes = match end {
        End::Clean { .. } => 0,
        _ => unread_after(path, end.offset()).map_err(io)?,
    };
    Ok(Replay {
        path: path.to_path_buf(),
        config,
        origin: if stamped {
            Origin::MultiProcess
        } else {
            Origin::InProcess
        },
        rows,
        recorder: rec,
        log: LogEnd {
            records,
            samples,
            end,
            file_bytes: log.file_bytes(),
            unread_bytes,
        },
    })
}

/// How far the records have been read.
#[derive(Debug, Default)]
struct Progress {
    records: u64,
    samples: u64,
    /// Some record has a receive stamp.
    stamped: bool,
}

/// Every record of `log` through a recorder of `config`, drain by drain: the recorder after
/// `finish`, the rows, where the records ended.
fn decide_all(log: &RunLog, config: &Config, read: &mut Progress) -> (Recorder, Vec<LiveRow>, End) {
    // The replay, unlike the live monitor, keeps the per-second intervals (the `.hlog` files).
    let mut rec = Recorder::new(config).with_intervals();
    let mut drain = Drain::default();
    let mut rows = Vec::new();
    let mut iter = log.records();
    for record in iter.by_ref() {
        read.records += 1;
        read.stamped |= record.receive_ns() != 0;
        match record {
            Record::State { sample, .. } => drain.states.push(sample),
            Record::Torque { sample, .. } => drain.torques.push(sample),
            Record::Estimate { sample, .. } => drain.estimates.push(sample),
            Record::Drain { .. } => {
                decide(&mut rec, &mut drain, &mut rows);
                continue;
            }
        }
        read.samples += 1;
    }
    // Received after the last mark: the monitor never decided on them; they are data all the
    // same.
    decide(&mut rec, &mut drain, &mut rows);
    rows.extend(rec.finish());
    let end = iter.end().unwrap_or(End::Clean {
        offset: log.file_bytes(),
    });
    (rec, rows, end)
}

/// The text of a panic's payload.
fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| (*s).to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "(no message)".to_string())
}

/// One drain decided, as the monitor does after each.
fn decide(rec: &mut Recorder, drain: &mut Drain, rows: &mut Vec<LiveRow>) {
    rec.on_drain(drain);
    rows.extend(rec.poll());
}

/// Bytes from `offset` to the last non-zero byte of the file at `path` (0 if none).
fn unread_after(path: &Path, offset: u64) -> io::Result<u64> {
    let mut f = File::open(path)?;
    f.seek(SeekFrom::Start(offset))?;
    let mut buf = vec![0u8; 1 << 16];
    let (mut at, mut last_non_zero) = (0u64, 0u64);
    loop {
        let n = f.read(&mut buf)?;
        if n == 0 {
            return Ok(last_non_zero);
        }
        if let Some(i) = buf[..n].iter().rposition(|&b| b != 0) {
            last_non_zero = at + i as u64 + 1;
        }
        at += n as u64;
    }
}
