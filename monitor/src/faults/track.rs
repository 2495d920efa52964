//! The episodes of one role or replica ([`Track`]) and the detector's bookkeeping of them:
//! data evidence counted into runs, and the opening and closing of episodes with their events.
//! Every rule ends here, so the episodes and events come out the same whichever rule decided.

use super::detector::FaultDetector;
use super::{Episode, FaultEvent, How, Process, RoleFaults, RowObs, Subject};
use adrc_ipc::service::NodeId;

/// A tick of the data evidence of one role: where, and its time.
#[derive(Debug, Clone, Copy)]
pub(super) struct Point {
    pub(super) epoch: u64,
    pub(super) tick: u64,
    pub(super) t_s: f64,
    pub(super) publish_ns: Option<u64>,
}

impl Point {
    pub(super) fn of_row(r: &RowObs) -> Point {
        Point {
            epoch: r.epoch,
            tick: r.tick,
            t_s: r.t_s,
            publish_ns: Some(r.publish_ns),
        }
    }
}

/// A role's state between events.
#[derive(Debug, Clone, Default)]
pub(super) struct Track {
    pub(super) faults: RoleFaults,
    /// The open episode is `faults.episodes.last()`.
    pub(super) open: bool,
    /// Liveness found the node dead and has not seen it alive since.
    pub(super) node_dead: bool,
    /// When liveness found it dead, ns.
    pub(super) dead_seen_ns: u64,
    pub(super) seen_alive: bool,
    /// Consecutive bad ticks and the first of them.
    pub(super) bad_run: u64,
    pub(super) bad_since: Option<Point>,
    /// Every bad tick of the current run had a sample rejected as non-finite (replicas).
    pub(super) bad_corrupt: bool,
    /// The first tick of the current run of good ticks.
    pub(super) good_since: Option<Point>,
    /// The node id of the last liveness reading that saw the role alive.
    pub(super) node_id: Option<NodeId>,
    /// New processes seen by liveness (see [`RoleFaults::restarts`]).
    pub(super) new_nodes: u64,
    /// New epochs (plant only).
    pub(super) new_epochs: u64,
}

impl Track {
    pub(super) fn lost_point(&self) -> Option<(u64, u64)> {
        self.open
            .then(|| self.faults.episodes.last())
            .flatten()
            .map(|e| (e.lost_epoch, e.lost_tick))
    }

    /// `p` is later than the loss (same epoch and a later tick, or a newer epoch).
    pub(super) fn after_loss(&self, p: &Point, or_at: bool) -> bool {
        self.lost_point().is_some_and(|(e, k)| {
            p.epoch > e || (p.epoch == e && (p.tick > k || (or_at && p.tick == k)))
        })
    }
}

impl FaultDetector {
    pub(super) fn track_mut(&mut self, who: Subject) -> &mut Track {
        match who {
            Subject::Role(r) => &mut self.tracks[r.index()],
            Subject::Replica(r) => &mut self.replicas[r.index()],
        }
    }

    /// Whether `who`'s events are printed: a role's always, a replica's with a standby.
    pub(super) fn announced(&self, who: Subject) -> bool {
        matches!(who, Subject::Role(_)) || self.standby
    }

    /// One tick of data evidence for `who`: good (answered) or bad (`corrupt`: a replica's
    /// sample came but was rejected as non-finite); `threshold` bad ticks in a row are a loss,
    /// `corrupt` when all of them were.
    pub(super) fn evidence(
        &mut self,
        who: Subject,
        p: Point,
        good: bool,
        threshold: u64,
        corrupt: bool,
    ) {
        let t = self.track_mut(who);
        if good {
            t.seen_alive = true;
            t.bad_run = 0;
            t.bad_since = None;
            t.good_since.get_or_insert(p);
            if t.open && !t.node_dead && t.after_loss(&p, false) {
                self.recover(who, p);
            }
            return;
        }
        t.good_since = None;
        t.bad_corrupt = corrupt && (t.bad_run == 0 || t.bad_corrupt);
        t.bad_run += 1;
        let start = *t.bad_since.get_or_insert(p);
        if t.bad_run < threshold {
            return;
        }
        if !t.open {
            let how = if t.bad_corrupt {
                How::Corrupt
            } else {
                How::Silent
            };
            self.open(who, start, how);
        } else if let Some(e) = t.faults.episodes.last_mut() {
            // Lost by liveness first: the data knows the first tick that went wrong.
            if start.epoch == e.lost_epoch && start.tick < e.lost_tick {
                e.lost_tick = start.tick;
                e.lost_t_s = start.t_s;
                e.lost_ns = start.publish_ns;
            }
        }
    }

    pub(super) fn open(&mut self, who: Subject, p: Point, how: How) {
        let announced = self.announced(who);
        let t = self.track_mut(who);
        t.open = true;
        t.good_since = None;
        t.faults.episodes.push(Episode {
            lost_tick: p.tick,
            lost_t_s: p.t_s,
            recovered_tick: None,
            recovered_t_s: None,
            how,
            outage_s: None,
            lost_epoch: p.epoch,
            lost_ns: p.publish_ns,
        });
        if announced {
            self.events.push(FaultEvent::Lost {
                who,
                tick: p.tick,
                t_s: p.t_s,
                how,
            });
        }
    }

    pub(super) fn recover(&mut self, who: Subject, p: Point) {
        let announced = self.announced(who);
        let monitor = who == Subject::Role(Process::Monitor);
        let t = self.track_mut(who);
        if !t.open {
            return;
        }
        t.open = false;
        t.node_dead = false;
        t.faults.recoveries += 1;
        if monitor {
            t.faults.restarts += 1;
        }
        let Some(e) = t.faults.episodes.last_mut() else {
            return;
        };
        e.recovered_tick = Some(p.tick);
        e.recovered_t_s = Some(p.t_s);
        e.outage_s = match (e.lost_ns, p.publish_ns) {
            (Some(a), Some(b)) if b >= a => Some((b - a) as f64 * 1e-9),
            _ => None,
        };
        let same_epoch = monitor || p.epoch == e.lost_epoch;
        let event = FaultEvent::Recovered {
            who,
            tick: p.tick,
            t_s: p.t_s,
            after_ticks: same_epoch.then(|| p.tick.saturating_sub(e.lost_tick)),
            outage_s: e.outage_s,
        };
        if announced {
            self.events.push(event);
        }
    }
}
