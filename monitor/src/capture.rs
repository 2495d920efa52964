//! The hot-path recorder: every sample the monitor drains goes, as it arrived, into the run
//! log (`run.log`, [`adrc_runlog`]), and a drain mark after each drain that brought any, so
//! that the export (`adrc-log export`) replays the monitor's decisions exactly. Per sample: a
//! copy into the file's memory map and a CRC32, no text, no allocation, no system call.
//!
//! A monitor that continues a run (its predecessor was killed or crashed) appends to the same
//! log. The publishers' history hands it the last `runtime.monitor_buffer_ticks` samples of
//! each stream, most of which the log already holds: a sample whose (epoch, tick) is not
//! newer than the newest of its stream in the log is dropped here, so that every sample is in
//! the log once ([`Capture::already_recorded`] counts them).

use std::path::{Path, PathBuf};

use adrc_common::config::Config;
use adrc_common::sample::{Estimate, State, Torque};
use adrc_runlog::{End, LogSample, Record, RunLog, RunLogError, RunLogWriter};

/// The run log's file in a run directory.
pub const RUN_LOG_FILE: &str = "run.log";

/// Bytes one tick adds to the log: a record of each sample and a drain mark.
const TICK_BYTES: u64 =
    (16 + size_of::<State>() + 16 + size_of::<Torque>() + 16 + size_of::<Estimate>() + 16) as u64;

/// Where an earlier monitor's log ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Resumed {
    /// The newest State in the log: (epoch, tick, t_s).
    pub last_state: Option<(u64, u64, f64)>,
    /// How the earlier records ended (a torn tail: the predecessor died mid-record).
    pub end: End,
    /// Records in the log.
    pub records: u64,
}

impl Resumed {
    /// What became of the ticks between the log's last State and `first`, the first State this
    /// monitor received (from the publishers' history, which holds `history_ticks` samples):
    /// a warning naming those lost, a note that none was, or `None` (another epoch: a
    /// restarted plant, whose ticks the recorder counts).
    #[must_use]
    pub fn gap(&self, first: &State, history_ticks: u64) -> Option<String> {
        let (epoch, tick, _) = self.last_state?;
        let (e, k) = (first.header.epoch, first.header.tick);
        if e != epoch {
            return None;
        }
        if k > tick.saturating_add(1) {
            Some(format!(
                "warning: ticks {}..={} of epoch {e} were lost: no monitor ran and the \
                 publishers' history ({history_ticks} samples) no longer held them",
                tick + 1,
                k - 1
            ))
        } else {
            Some("no tick lost while no monitor ran (the history covered the gap)".to_string())
        }
    }
}

/// (epoch, tick) of the last sample of each stream in the log: a sample of that epoch and no
/// later tick is already there.
#[derive(Debug, Clone, Copy, Default)]
struct Watermarks {
    state: Option<(u64, u64)>,
    torque: Option<(u64, u64)>,
    estimate: Option<(u64, u64)>,
}

/// Whether a sample of `key` is not yet in the log whose last sample of the stream was
/// `mark`. Only samples of the mark's epoch are compared: the history replays the epoch being
/// recorded, and a sample of any other epoch (a restarted plant's, or a bad one a sender
/// injected before the restart) is left to the replay's gate, so that one bad sample cannot
/// make the log refuse the real ones.
fn newer(mark: &mut Option<(u64, u64)>, key: (u64, u64)) -> bool {
    match *mark {
        Some((epoch, tick)) if key.0 == epoch && key.1 <= tick => false,
        Some((epoch, _)) if key.0 == epoch => {
            *mark = Some(key);
            true
        }
        _ => true,
    }
}

/// The run log being written, with the de-duplication of a continued run.
#[derive(Debug)]
pub struct Capture {
    log: RunLogWriter,
    /// `Some` only in a continued run: before that, every sample is new.
    marks: Option<Watermarks>,
    /// The last State appended.
    last_state: Option<(u64, u64)>,
    appended_since_mark: bool,
    already_recorded: u64,
}

impl Capture {
    /// Creates `dir/run.log`, or continues it when it exists (then returns where it ended).
    /// The new log is preallocated for the scenario's ticks (it grows past that if needed).
    ///
    /// # Errors
    /// From [`RunLogWriter::create`], [`RunLog::open`] and [`RunLogWriter::open_append`]: a log
    /// of another layout, a damaged one that cannot be continued without hiding data, a log
    /// locked by another writer, file errors.
    pub fn open(
        dir: &Path,
        config: &Config,
        now_ns: u64,
    ) -> Result<(Capture, Option<Resumed>), RunLogError> {
        let path = dir.join(RUN_LOG_FILE);
        if !path.exists() {
            let ticks = config.scenario.horizon_ticks() + 1;
            let log = RunLogWriter::create(
                &path,
                &config.to_toml_string(),
                ticks.saturating_mul(TICK_BYTES) + (1 << 16),
            )?;
            return Ok((Capture::new(log, None), None));
        }
        let (marks, resumed) = scan(&path)?;
        let (mut log, end) = RunLogWriter::open_append(&path)?;
        // The predecessor may have died inside a drain: close it, so that its samples are
        // decided on by themselves, as they would have been.
        log.append_drain(now_ns)?;
        let resumed = Resumed { end, ..resumed };
        Ok((Capture::new(log, Some(marks)), Some(resumed)))
    }

    fn new(log: RunLogWriter, marks: Option<Watermarks>) -> Capture {
        Capture {
            log,
            last_state: marks.and_then(|m| m.state),
            marks,
            appended_since_mark: false,
            already_recorded: 0,
        }
    }

    /// Appends a State received at `receive_ns`, unless the log already has it; true if
    /// appended.
    ///
    /// # Errors
    /// Only when the log must grow and cannot ([`RunLogWriter::append`]).
    #[inline]
    pub fn state(&mut self, s: &State, receive_ns: u64) -> Result<bool, RunLogError> {
        let key = (s.header.epoch, s.header.tick);
        let appended = self.append(s, key, |m| &mut m.state, receive_ns)?;
        if appended {
            self.last_state = Some(key);
        }
        Ok(appended)
    }

    /// Appends a Torque, as [`Capture::state`].
    ///
    /// # Errors
    /// As [`Capture::state`].
    #[inline]
    pub fn torque(&mut self, t: &Torque, receive_ns: u64) -> Result<bool, RunLogError> {
        let key = (t.header.epoch, t.header.tick);
        self.append(t, key, |m| &mut m.torque, receive_ns)
    }

    /// Appends an Estimate, as [`Capture::state`].
    ///
    /// # Errors
    /// As [`Capture::state`].
    #[inline]
    pub fn estimate(&mut self, e: &Estimate, receive_ns: u64) -> Result<bool, RunLogError> {
        let key = (e.header.epoch, e.header.tick);
        self.append(e, key, |m| &mut m.estimate, receive_ns)
    }

    #[inline]
    fn append<S: LogSample>(
        &mut self,
        sample: &S,
        key: (u64, u64),
        mark: fn(&mut Watermarks) -> &mut Option<(u64, u64)>,
        receive_ns: u64,
    ) -> Result<bool, RunLogError> {
        if let Some(m) = self.marks.as_mut() {
            if !newer(mark(m), key) {
                self.already_recorded += 1;
                return Ok(false);
            }
        }
        self.log.append(sample, receive_ns)?;
        self.appended_since_mark = true;
        Ok(true)
    }

    /// Ends a drain: a drain mark, if any sample was appended since the last one.
    ///
    /// # Errors
    /// As [`Capture::state`].
    #[inline]
    pub fn end_drain(&mut self, now_ns: u64) -> Result<(), RunLogError> {
        if self.appended_since_mark {
            self.log.append_drain(now_ns)?;
            self.appended_since_mark = false;
        }
        Ok(())
    }

    /// (epoch, tick) of the last State appended to the log.
    #[must_use]
    pub fn last_state(&self) -> Option<(u64, u64)> {
        self.last_state
    }

    /// Samples dropped because the log already had them (the history a continuing monitor
    /// receives).
    #[must_use]
    pub fn already_recorded(&self) -> u64 {
        self.already_recorded
    }

    /// Faults in the next `bytes` of the log's preallocated space before the recording
    /// starts ([`RunLogWriter::prefault`]); returns the bytes faulted in.
    ///
    /// # Errors
    /// As [`RunLogWriter::prefault`]: recording works anyway.
    pub fn prefault(&self, bytes: u64) -> Result<u64, RunLogError> {
        self.log.prefault(bytes)
    }

    /// Makes the records durable every `interval` from a background thread of its own (the
    /// hot path makes no system call: a process killed loses nothing anyway, the page cache
    /// has every record; this bounds what a crash of the machine loses). The thread ends
    /// with the process; a failure to sync is reported once on stderr.
    ///
    /// # Errors
    /// When the file handle cannot be duplicated or the thread not started.
    pub fn sync_every(&self, interval: std::time::Duration) -> Result<(), RunLogError> {
        let file = self.log.sync_handle()?;
        let path = self.path();
        std::thread::Builder::new()
            .name("run-log-sync".into())
            .spawn(move || {
                let _ = adrc_ipc::sched::background_thread();
                loop {
                    std::thread::sleep(interval);
                    if let Err(e) = file.sync_data() {
                        eprintln!(
                            "monitor: warning: cannot sync {} to the disk ({e}); the records \
                             are safe from a killed monitor, not from a machine crash",
                            path.display()
                        );
                        return;
                    }
                }
            })
            .map_err(|source| RunLogError::Io {
                path: self.path(),
                step: "spawn the sync thread",
                source,
            })?;
        Ok(())
    }

    /// Bytes of the log in use.
    #[must_use]
    pub fn used_bytes(&self) -> u64 {
        self.log.used_bytes()
    }

    /// The log's file.
    #[must_use]
    pub fn path(&self) -> PathBuf {
        self.log.path().to_path_buf()
    }

    /// Writes the log to the disk and waits for it (the end of a recording).
    ///
    /// # Errors
    /// [`RunLogError::Io`] when `msync` fails.
    pub fn sync(&mut self) -> Result<(), RunLogError> {
        self.log.flush()
    }
}

/// The newest (epoch, tick) of each stream in an existing log and its newest State.
fn scan(path: &Path) -> Result<(Watermarks, Resumed), RunLogError> {
    let log = RunLog::open(path)?;
    let mut marks = Watermarks::default();
    let mut last_state = None;
    let mut n = 0;
    let mut records = log.records();
    for r in records.by_ref() {
        n += 1;
        let Some(h) = r.sample_header() else { continue };
        let key = (h.epoch, h.tick);
        let mark = match r {
            Record::State { sample, .. } => {
                last_state = Some((h.epoch, h.tick, sample.t_s));
                &mut marks.state
            }
            Record::Torque { .. } => &mut marks.torque,
            Record::Estimate { .. } => &mut marks.estimate,
            Record::Drain { .. } => continue,
        };
        // The last of the stream in the log, not the largest: the history continues from it.
        *mark = Some(key);
    }
    let end = records.end().unwrap_or(End::Clean { offset: 0 });
    Ok((
        marks,
        Resumed {
            last_state,
            end,
            records: n,
        },
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(epoch: u64, tick: u64) -> State {
        let mut s = State::default();
        s.header.epoch = epoch;
        s.header.tick = tick;
        s.t_s = tick as f64 * 1e-3;
        s
    }

    fn torque(epoch: u64, tick: u64) -> Torque {
        let mut t = Torque::default();
        t.header.epoch = epoch;
        t.header.tick = tick;
        t
    }

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("capture-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn kinds_and_ticks(path: &Path) -> Vec<(Option<adrc_runlog::Kind>, Option<u64>)> {
        let log = RunLog::open(path).unwrap();
        log.records()
            .map(|r| (r.kind(), r.sample_header().map(|h| h.tick)))
            .collect()
    }

    #[test]
    fn a_continued_log_drops_what_it_has_and_keeps_what_is_new() {
        let d = dir("continue");
        let config = Config::default();
        let (mut c, resumed) = Capture::open(&d, &config, 1).unwrap();
        assert!(resumed.is_none());
        for k in 0..5 {
            assert!(c.state(&state(0, k), 10).unwrap());
        }
        for k in 0..3 {
            assert!(c.torque(&torque(0, k), 10).unwrap());
        }
        c.end_drain(11).unwrap();
        c.end_drain(12).unwrap(); // nothing since the last mark: no second one
        assert_eq!(c.last_state(), Some((0, 4)));
        drop(c);

        let (mut c, resumed) = Capture::open(&d, &config, 20).unwrap();
        let r = resumed.unwrap();
        assert_eq!(r.last_state, Some((0, 4, 4e-3)));
        assert_eq!(r.records, 9);
        assert_eq!(c.last_state(), Some((0, 4)));
        // The history: States 2..=6 and Torques 1..=5 of which the log has 0..=4 and 0..=2.
        let fresh: Vec<bool> = (2..7).map(|k| c.state(&state(0, k), 30).unwrap()).collect();
        assert_eq!(fresh, [false, false, false, true, true]);
        let fresh: Vec<bool> = (1..6)
            .map(|k| c.torque(&torque(0, k), 30).unwrap())
            .collect();
        assert_eq!(fresh, [false, false, true, true, true]);
        // A new epoch starts over at tick 0 and is new.
        assert!(c.state(&state(1, 0), 31).unwrap());
        assert_eq!(c.already_recorded(), 5);
        assert_eq!(c.last_state(), Some((1, 0)));
        c.end_drain(32).unwrap();
        drop(c);

        use adrc_runlog::Kind::{State as S, Torque as T};
        let want: Vec<(Option<adrc_runlog::Kind>, Option<u64>)> = [
            (0..5).map(|k| (Some(S), Some(k))).collect::<Vec<_>>(),
            (0..3).map(|k| (Some(T), Some(k))).collect(),
            vec![(None, None), (None, None)], // the first monitor's mark, the closing one
            (5..7).map(|k| (Some(S), Some(k))).collect(),
            (3..6).map(|k| (Some(T), Some(k))).collect(),
            vec![(Some(S), Some(0)), (None, None)],
        ]
        .concat();
        assert_eq!(kinds_and_ticks(&d.join(RUN_LOG_FILE)), want);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_bad_sample_of_another_epoch_last_in_the_log_does_not_block_the_real_ones() {
        let d = dir("poison");
        let config = Config::default();
        let (mut c, _) = Capture::open(&d, &config, 1).unwrap();
        for k in 0..3 {
            c.state(&state(0, k), 10).unwrap();
        }
        c.state(&state(u64::MAX, u64::MAX), 10).unwrap(); // injected, for the gate to reject
        c.end_drain(11).unwrap();
        drop(c);
        let (mut c, _) = Capture::open(&d, &config, 20).unwrap();
        // The history of the real plant: ticks the log has and new ones, all kept, as the
        // watermark is of another epoch; the replay's gate judges the repeats.
        assert!(c.state(&state(0, 3), 30).unwrap());
        assert!(!c.state(&state(u64::MAX, u64::MAX), 30).unwrap());
        drop(c);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn the_gap_after_a_restart_names_the_lost_ticks_or_says_none_was() {
        let r = Resumed {
            last_state: Some((7, 100, 0.1)),
            end: End::Clean { offset: 0 },
            records: 1,
        };
        let lost = r.gap(&state(7, 150), 4096).unwrap();
        assert!(
            lost.contains("ticks 101..=149 of epoch 7 were lost"),
            "{lost}"
        );
        assert!(r
            .gap(&state(7, 101), 4096)
            .unwrap()
            .contains("no tick lost"));
        assert_eq!(r.gap(&state(8, 0), 4096), None);
    }

    #[test]
    fn a_fresh_log_keeps_duplicates_for_the_gate_to_reject() {
        // Outside a continued run a repeated tick is the sender's fault, which the replay's
        // gate must see and count: the capture does not hide it.
        let d = dir("fresh");
        let (mut c, _) = Capture::open(&d, &Config::default(), 1).unwrap();
        assert!(c.state(&state(0, 3), 1).unwrap());
        assert!(c.state(&state(0, 3), 1).unwrap());
        assert!(c.state(&state(0, 2), 1).unwrap());
        assert_eq!(c.already_recorded(), 0);
        assert_eq!(c.last_state(), Some((0, 2)));
        drop(c);
        std::fs::remove_dir_all(&d).unwrap();
    }
}
