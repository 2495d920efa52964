//! The drain loop's decisions, apart from its I/O: how much a drain takes and how long the
//! monitor pauses after it, when liveness, `monitor-state.json` and the status line are due,
//! when the END_OF_RUN row stops waiting for its Torque, when progress is published and what
//! the end of a recording does. None of them reads a clock or touches a stream (the caller
//! passes the time in), so each is unit-tested here without IPC; the loop in
//! [`super`] only asks them.

use std::process::ExitStatus;
use std::time::{Duration, Instant};

use adrc_common::config::{Mode, RuntimeConfig};
use adrc_ipc::service::Progress;

/// How long the END_OF_RUN State's row may wait for its Torque before it is written without
/// one (time, not polls: a lockstep monitor polls every few microseconds).
pub const END_OF_RUN_GRACE: Duration = Duration::from_millis(100);
/// Longest time the fault counts in `monitor-state.json` lag the live ones.
pub const MAX_HANDOVER_INTERVAL_S: f64 = 0.25;
/// Lockstep: the most States one drain takes before the monitor yields its CPU (~20 µs of
/// work).
pub const LOCKSTEP_CHUNK_TICKS: usize = 16;
/// Lockstep: the pause once the monitor has caught up.
pub const LOCKSTEP_POLL: Duration = Duration::from_micros(200);
/// How long a continuing monitor waits for the publishers' histories before its first drain.
pub const HISTORY_WAIT: Duration = Duration::from_millis(250);
/// How often the nodes' liveness is read (it costs ~0.2 ms).
pub const LIVENESS_INTERVAL: Duration = Duration::from_millis(100);

/// How much one drain takes and what the monitor does after it.
///
/// A lockstep loop runs flat out: its States arrive faster than a timer could drain them in
/// one short go, and a long drain holds up the observer beside the monitor (the CPU is not
/// taken from a running task before its slice ends). So in lockstep the monitor drains at most
/// [`LOCKSTEP_CHUNK_TICKS`] States at a time and yields between chunks, and polls again soon
/// ([`LOCKSTEP_POLL`]) when it has caught up; realtime drains everything every
/// `runtime.monitor_poll_ms`.
///
/// Torques and Estimates are not limited: each drain takes all that are queued. A Torque is
/// published after its State, so the chunk's States need them all; with a standby each tick
/// brings two copies, one of which may be rejected (NaN), and a drain that took a fixed
/// number would let the serving replica's copies fall more than the join window behind their
/// States (their rows would be written without them). What is queued is bounded by the
/// plant's flow control, so a drain still ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Cadence {
    /// The pause after a drain that emptied the State queue.
    pub poll: Duration,
    /// The most States one drain takes (realtime: no limit).
    pub states: usize,
}

/// What the monitor does between two drains.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pause {
    /// More States are waiting: give the CPU away for a moment, then drain again.
    Yield,
    /// Caught up: sleep this long.
    Sleep(Duration),
}

impl Cadence {
    /// The cadence of `rt.mode`.
    #[must_use]
    pub fn new(rt: &RuntimeConfig) -> Cadence {
        match rt.mode {
            Mode::Lockstep => Cadence {
                poll: LOCKSTEP_POLL,
                states: LOCKSTEP_CHUNK_TICKS,
            },
            Mode::Realtime => Cadence {
                poll: Duration::from_millis(rt.monitor_poll_ms),
                states: usize::MAX,
            },
        }
    }

    /// Whether a drain that took `states` States stopped at the limit (more may be queued).
    #[must_use]
    pub fn full(&self, states: usize) -> bool {
        states == self.states
    }

    /// What to do after a drain that was [`Cadence::full`] or not.
    #[must_use]
    pub fn pause(&self, full: bool) -> Pause {
        if full {
            Pause::Yield
        } else {
            Pause::Sleep(self.poll)
        }
    }
}

/// A periodic action of the loop, due once `interval` has passed since it last ran.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Every {
    interval: Duration,
    last: Option<Instant>,
}

impl Every {
    /// Due at the first check, then every `interval` (the liveness: the first drain already
    /// knows who is alive).
    #[must_use]
    pub fn at_once(interval: Duration) -> Every {
        Every {
            interval,
            last: None,
        }
    }

    /// First due `interval` after `start`.
    #[must_use]
    pub fn after(start: Instant, interval: Duration) -> Every {
        Every {
            interval,
            last: Some(start),
        }
    }

    /// Whether the action runs now; if so, the interval starts again from `now`.
    pub fn due(&mut self, now: Instant) -> bool {
        self.due_or(false, now)
    }

    /// [`Every::due`], or at once when `forced` (`monitor-state.json` at a fault event); a
    /// forced run starts the interval again too.
    pub fn due_or(&mut self, forced: bool, now: Instant) -> bool {
        let due = forced
            || self
                .last
                .is_none_or(|t| now.saturating_duration_since(t) >= self.interval);
        if due {
            self.last = Some(now);
        }
        due
    }
}

/// How often `monitor-state.json` is rewritten when no event forces it: every status
/// interval, but at least every [`MAX_HANDOVER_INTERVAL_S`] (the fault record must not lag the
/// log, which has every sample at once).
#[must_use]
pub fn handover_interval(rt: &RuntimeConfig) -> Duration {
    Duration::from_secs_f64(rt.status_interval_s.min(MAX_HANDOVER_INTERVAL_S))
}

/// The status line's clock: due every `runtime.status_interval_s`, with the rate of rows
/// decided since the last line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StatusClock {
    interval: Duration,
    last: Instant,
    rows_at_last: u64,
}

impl StatusClock {
    /// First due one interval after `start`, when `rows` rows were already decided (a
    /// continuing monitor's rate counts only its own).
    #[must_use]
    pub fn new(rt: &RuntimeConfig, start: Instant, rows: u64) -> StatusClock {
        StatusClock {
            interval: Duration::from_secs_f64(rt.status_interval_s),
            last: start,
            rows_at_last: rows,
        }
    }

    /// The rows per second since the last line when a line is due at `now` with `rows` rows
    /// decided, else `None`.
    pub fn due(&mut self, now: Instant, rows: u64) -> Option<f64> {
        let dt = now.saturating_duration_since(self.last);
        if dt < self.interval {
            return None;
        }
        let rate = rows.saturating_sub(self.rows_at_last) as f64 / dt.as_secs_f64();
        self.last = now;
        self.rows_at_last = rows;
        Some(rate)
    }
}

/// How long the END_OF_RUN row may wait for its Torque: [`END_OF_RUN_GRACE`] from the first
/// drain that found it pending. Time, not drains: a lockstep monitor drains every few µs.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct EndOfRunGrace {
    seen: Option<Instant>,
}

impl EndOfRunGrace {
    /// Whether the row must be written now without its Torque, given whether it is `pending`
    /// at `now`. The grace starts at the first pending check and is never restarted.
    pub fn expired(&mut self, pending: bool, now: Instant) -> bool {
        pending && now.saturating_duration_since(*self.seen.get_or_insert(now)) > END_OF_RUN_GRACE
    }
}

/// Which progress to publish: the last row decided, each once. Its samples are in the log, and
/// it moves only on samples the gates admitted (an injected State of a future epoch must not
/// advance it), so the plant's flow control never counts on a tick the monitor may yet lose.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ProgressGate {
    sent: Option<(u64, u64)>,
}

impl ProgressGate {
    /// The progress to send for `last_written` (epoch, tick), unless it was the last sent.
    #[must_use]
    pub fn next(&self, last_written: Option<(u64, u64)>) -> Option<Progress> {
        last_written
            .filter(|&p| Some(p) != self.sent)
            .map(|(epoch, tick)| Progress { epoch, tick })
    }

    /// `p` was published.
    pub fn sent(&mut self, p: Progress) {
        self.sent = Some((p.epoch, p.tick));
    }
}

/// What the end of a recording does with the run log.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Finale {
    /// No State was received (a wrong prefix, a loop that never started): nothing to export.
    NothingRecorded,
    /// `--no-export`: the log is left for `adrc-log export` (a benchmark exports it after its
    /// measurement).
    Unexported,
    /// `adrc-log export` writes the run's files from the log.
    Export,
}

impl Finale {
    /// The finale of a recording that received `states_received` States.
    #[must_use]
    pub fn new(states_received: u64, no_export: bool) -> Finale {
        if states_received == 0 {
            Finale::NothingRecorded
        } else if no_export {
            Finale::Unexported
        } else {
            Finale::Export
        }
    }
}

/// How `adrc-log export` ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Exported {
    /// Every file written from an intact log.
    Clean,
    /// Exit 1: the log was damaged and its valid part exported (adrc-log said what it
    /// dropped); the run is still usable, so the monitor only warns.
    Damaged,
    /// Any other failure: the run's files are missing, the log is kept.
    Failed,
}

impl Exported {
    /// Reads `adrc-log export`'s exit status.
    #[must_use]
    pub fn from_status(status: ExitStatus) -> Exported {
        if status.code() == Some(1) {
            Exported::Damaged
        } else if status.success() {
            Exported::Clean
        } else {
            Exported::Failed
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use adrc_common::config::Config;
    use std::os::unix::process::ExitStatusExt;

    fn runtime(mode: Mode) -> RuntimeConfig {
        let mut rt = Config::default().runtime;
        rt.mode = mode;
        rt
    }

    const MS: Duration = Duration::from_millis(1);

    #[test]
    fn lockstep_drains_in_short_chunks_and_yields_while_behind() {
        let c = Cadence::new(&runtime(Mode::Lockstep));
        assert_eq!(c.states, 16);
        assert!(c.full(16) && !c.full(15) && !c.full(0));
        assert_eq!(c.pause(true), Pause::Yield);
        assert_eq!(c.pause(false), Pause::Sleep(LOCKSTEP_POLL));
    }

    #[test]
    fn realtime_drains_everything_on_the_timer() {
        let mut rt = runtime(Mode::Realtime);
        rt.monitor_poll_ms = 7;
        let c = Cadence::new(&rt);
        assert_eq!(c.states, usize::MAX);
        // A real drain never reaches the limit: the monitor always sleeps the poll.
        assert!(!c.full(4096));
        assert_eq!(c.pause(c.full(4096)), Pause::Sleep(7 * MS));
    }

    #[test]
    fn liveness_is_read_at_the_first_drain_then_every_interval() {
        let t0 = Instant::now();
        let mut e = Every::at_once(LIVENESS_INTERVAL);
        assert!(e.due(t0));
        assert!(!e.due(t0 + 99 * MS));
        assert!(e.due(t0 + 100 * MS));
        // The interval starts again from the reading, not from the schedule.
        assert!(!e.due(t0 + 150 * MS));
        assert!(e.due(t0 + 200 * MS));
    }

    #[test]
    fn an_event_forces_the_handover_and_restarts_its_interval() {
        let t0 = Instant::now();
        let mut rt = runtime(Mode::Realtime);
        rt.status_interval_s = 1.0;
        let interval = handover_interval(&rt);
        assert_eq!(interval, 250 * MS, "at most 0.25 s behind");
        rt.status_interval_s = 0.1;
        assert_eq!(handover_interval(&rt), 100 * MS, "or the status interval");

        let mut e = Every::after(t0, interval);
        assert!(!e.due(t0), "written at the start already");
        assert!(!e.due_or(false, t0 + 200 * MS));
        assert!(e.due_or(true, t0 + 200 * MS));
        assert!(!e.due(t0 + 400 * MS), "the event restarted the interval");
        assert!(e.due(t0 + 450 * MS));
    }

    #[test]
    fn the_status_rate_counts_the_rows_since_the_last_line() {
        let t0 = Instant::now();
        let mut rt = runtime(Mode::Realtime);
        rt.status_interval_s = 1.0;
        // A continuing monitor starts with 5000 rows of its predecessor's.
        let mut s = StatusClock::new(&rt, t0, 5000);
        assert_eq!(s.due(t0 + 999 * MS, 5999), None);
        assert_eq!(s.due(t0 + 1000 * MS, 6000), Some(1000.0));
        // Measured over the time that really passed (a late drain), from the last line.
        assert_eq!(s.due(t0 + 1500 * MS, 6500), None);
        assert_eq!(s.due(t0 + 3000 * MS, 7000), Some(500.0));
    }

    #[test]
    fn the_end_of_run_row_waits_its_grace_from_the_first_pending_drain() {
        let t0 = Instant::now();
        let mut g = EndOfRunGrace::default();
        assert!(!g.expired(false, t0), "nothing pending: no grace starts");
        assert!(!g.expired(true, t0 + 10 * MS));
        assert!(
            !g.expired(true, t0 + 110 * MS),
            "exactly the grace: still waiting"
        );
        assert!(g.expired(true, t0 + 111 * MS));
        assert!(
            !g.expired(false, t0 + 200 * MS),
            "its Torque came: nothing to force"
        );
        // Never restarted: a row pending again is forced at once.
        assert!(g.expired(true, t0 + 201 * MS));
    }

    #[test]
    fn progress_is_published_once_per_row_decided() {
        let mut p = ProgressGate::default();
        assert_eq!(p.next(None), None, "no row decided yet");
        let first = p.next(Some((7, 3))).expect("a first row");
        assert_eq!((first.epoch, first.tick), (7, 3));
        assert_eq!(p.next(Some((7, 3))), Some(first), "not sent yet: still due");
        p.sent(first);
        assert_eq!(p.next(Some((7, 3))), None);
        assert_eq!(p.next(Some((7, 4))), Some(Progress { epoch: 7, tick: 4 }));
        // A restarted plant's epoch starts at tick 0 again: another row, another progress.
        assert_eq!(p.next(Some((8, 0))), Some(Progress { epoch: 8, tick: 0 }));
    }

    #[test]
    fn the_finale_exports_only_what_was_recorded() {
        assert_eq!(Finale::new(0, false), Finale::NothingRecorded);
        assert_eq!(Finale::new(0, true), Finale::NothingRecorded);
        assert_eq!(Finale::new(1, true), Finale::Unexported);
        assert_eq!(Finale::new(1, false), Finale::Export);
    }

    #[test]
    fn a_damaged_log_exported_is_a_warning_not_a_failure() {
        // Wait statuses: exit code << 8, or the signal number.
        assert_eq!(
            Exported::from_status(ExitStatus::from_raw(0)),
            Exported::Clean
        );
        assert_eq!(
            Exported::from_status(ExitStatus::from_raw(1 << 8)),
            Exported::Damaged
        );
        assert_eq!(
            Exported::from_status(ExitStatus::from_raw(2 << 8)),
            Exported::Failed
        );
        assert_eq!(
            Exported::from_status(ExitStatus::from_raw(9)),
            Exported::Failed
        );
    }
}
