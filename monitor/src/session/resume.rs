//! A monitor continuing a run: what it takes over from the monitor before it and what it says
//! about it. Pure (the handover file is read by the caller), so the messages and the takeover
//! are unit-tested without a run.

use std::path::Path;

use adrc_common::sample::State;
use adrc_runlog::End;

use crate::capture::Resumed;
use crate::handover::{Handover, HandoverError, STATE_FILE};
use crate::recorder::Recorder;

/// Prepares `rec` for a run whose log (at `log`, in the run directory `out`) an earlier
/// monitor left as `resumed`, with that monitor's handover as read (`earlier`), and returns
/// the lines to print (without the `monitor: ` prefix). Call before any sample reaches `rec`:
/// the earlier fault episodes must come first, then the gap from the log's last tick on, which
/// is this monitor's own restart.
pub fn continue_run(
    rec: &mut Recorder,
    resumed: &Resumed,
    earlier: Result<Option<Handover>, HandoverError>,
    out: &Path,
    log: &Path,
) -> Vec<String> {
    let mut lines = Vec::new();
    let last = resumed.last_state.map(|(_, tick, t_s)| (tick, t_s));
    match earlier {
        Ok(Some(h)) => rec.take_over(&h, last),
        Ok(None) => lines.push(format!(
            "warning: no {STATE_FILE} in {}: the earlier monitor's fault episodes are not in \
             this summary",
            out.display()
        )),
        // History is worth less than recording on: say so, and record.
        Err(e) => lines.push(format!(
            "warning: {e}; the earlier monitor's fault episodes are not in this summary"
        )),
    }
    // It was gone from the log's last tick on.
    if let Some((tick, t_s)) = last {
        rec.resume_after(tick);
        rec.faults_mut().monitor_restarted(tick, t_s);
    }
    let torn = match resumed.end {
        End::TornTail { offset, .. } => {
            format!(" (its last record, at byte {offset}, was torn: overwritten)")
        }
        _ => String::new(),
    };
    lines.push(format!(
        "continuing {} after {} records{torn}, last State {}; the samples it already has are \
         dropped from the publishers' history",
        log.display(),
        resumed.records,
        resumed
            .last_state
            .map_or("none".to_string(), |(e, k, _)| format!(
                "epoch {e} tick {k}"
            )),
    ));
    lines
}

/// The one line a continuing monitor prints about the ticks no monitor ran for, at its first
/// drain that holds a State (the first State tells where the history began).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PendingGap(Option<Resumed>);

impl PendingGap {
    /// A gap to report for a continuing monitor (`Some`), none for a fresh one.
    #[must_use]
    pub fn new(resumed: Option<Resumed>) -> PendingGap {
        PendingGap(resumed)
    }

    /// The line to print for a drain whose first State (in arrival order) is `first`, the
    /// first time there is one; `None` afterwards, before the first State, and when the
    /// history starts in another epoch (a restarted plant, whose ticks the recorder counts).
    pub fn on_drain(&mut self, first: Option<&State>, history_ticks: u64) -> Option<String> {
        let first = first?;
        self.0.take()?.gap(first, history_ticks)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::recorder::tests::{state, EPOCH};
    use adrc_common::config::Config;
    use adrc_runlog::Defect;

    fn resumed(last_tick: Option<u64>, end: End) -> Resumed {
        Resumed {
            last_state: last_tick.map(|k| (EPOCH, k, k as f64 * 1e-3)),
            end,
            records: 1234,
        }
    }

    const CLEAN: End = End::Clean { offset: 4096 };

    fn continued(
        r: &Resumed,
        earlier: Result<Option<Handover>, HandoverError>,
    ) -> (Recorder, Vec<String>) {
        let mut rec = Recorder::new(&Config::default());
        let lines = continue_run(
            &mut rec,
            r,
            earlier,
            Path::new("/runs/x"),
            Path::new("/runs/x/run.log"),
        );
        (rec, lines)
    }

    #[test]
    fn a_continuing_monitor_takes_over_and_opens_its_own_gap() {
        let mut earlier = Handover::default();
        earlier.faults.controller.faults.restarts = 2;
        let (rec, lines) = continued(&resumed(Some(499), CLEAN), Ok(Some(earlier)));
        let record = rec.handover().faults;
        assert_eq!(
            record.controller.faults.restarts, 2,
            "the earlier episodes kept"
        );
        let gap = &record.monitor.faults.episodes;
        assert_eq!(gap.len(), 1, "{gap:?}");
        assert_eq!(
            gap[0].lost_tick, 500,
            "lost from the tick after the log's last"
        );
        assert_eq!(
            lines,
            [
                "continuing /runs/x/run.log after 1234 records, last State epoch 1000 tick 499; \
              the samples it already has are dropped from the publishers' history"
            ]
        );
    }

    #[test]
    fn a_missing_or_unreadable_handover_is_a_warning_and_the_recording_goes_on() {
        let (rec, lines) = continued(&resumed(Some(9), CLEAN), Ok(None));
        assert_eq!(lines.len(), 2);
        assert_eq!(
            lines[0],
            "warning: no monitor-state.json in /runs/x: the earlier monitor's fault episodes \
             are not in this summary"
        );
        assert_eq!(
            rec.handover().faults.monitor.faults.episodes.len(),
            1,
            "own gap still"
        );

        let bad = HandoverError::Malformed {
            path: "/runs/x/monitor-state.json".into(),
            reason: "eof".into(),
        };
        let (_, lines) = continued(&resumed(Some(9), CLEAN), Err(bad));
        assert!(
            lines[0].starts_with("warning: /runs/x/monitor-state.json is not a monitor state")
                && lines[0]
                    .ends_with("; the earlier monitor's fault episodes are not in this summary"),
            "{}",
            lines[0]
        );
    }

    #[test]
    fn a_log_without_a_state_opens_no_gap_and_a_torn_tail_is_named() {
        let torn = End::TornTail {
            offset: 8192,
            defect: Defect::Truncated { missing_bytes: 40 },
        };
        let (rec, lines) = continued(&resumed(None, torn), Ok(Some(Handover::default())));
        assert!(rec.handover().faults.monitor.faults.episodes.is_empty());
        assert_eq!(
            lines,
            [
                "continuing /runs/x/run.log after 1234 records (its last record, at byte 8192, \
              was torn: overwritten), last State none; the samples it already has are dropped \
              from the publishers' history"
            ]
        );
    }

    #[test]
    fn the_gap_is_reported_once_at_the_first_drain_with_a_state() {
        let history = 4096;
        let mut fresh = PendingGap::new(None);
        assert_eq!(fresh.on_drain(Some(&state(EPOCH, 0)), history), None);

        let mut gap = PendingGap::new(Some(resumed(Some(99), CLEAN)));
        assert_eq!(
            gap.on_drain(None, history),
            None,
            "no State yet: still pending"
        );
        let line = gap.on_drain(Some(&state(EPOCH, 150)), history);
        assert_eq!(
            line.as_deref(),
            Some(
                "warning: ticks 100..=149 of epoch 1000 were lost: no monitor ran and the \
                 publishers' history (4096 samples) no longer held them"
            )
        );
        assert_eq!(
            gap.on_drain(Some(&state(EPOCH, 151)), history),
            None,
            "once"
        );

        let mut covered = PendingGap::new(Some(resumed(Some(99), CLEAN)));
        let line = covered.on_drain(Some(&state(EPOCH, 100)), history);
        assert!(line.is_some_and(|l| l.starts_with("no tick lost")));

        // A restarted plant's epoch: nothing to say, and nothing said later either.
        let mut other = PendingGap::new(Some(resumed(Some(99), CLEAN)));
        assert_eq!(other.on_drain(Some(&state(EPOCH + 1, 0)), history), None);
        assert_eq!(other.on_drain(Some(&state(EPOCH, 150)), history), None);
    }
}
