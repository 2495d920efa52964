//! The hot standby's replicas: their samples, which ticks of theirs are settled, and the
//! judgement of those ticks (the module documentation's replica rules). Kept apart from the
//! role rules because a replica is judged from its own samples, not from the rows.

use std::collections::{BTreeMap, VecDeque};

use super::detector::FaultDetector;
use super::track::Point;
use super::{ReplicaId, Subject, LOSS_RUN_TICKS, REPLICA_LAG_TICKS};

/// Ticks of a replica's samples kept ahead of the rows judged, at most (a bound on memory if
/// the States stop while a replica goes on).
const MAX_REPLICA_SAMPLES: usize = 4096;

/// What one replica's samples said, and the rows not judged for it yet.
#[derive(Debug, Clone, Default)]
pub(super) struct ReplicaData {
    /// (epoch, tick) → a valid sample came (true), or only samples rejected as non-finite.
    pub(super) samples: BTreeMap<(u64, u64), bool>,
    /// Its first valid sample: earlier ticks are not judged.
    pub(super) first_valid: Option<(u64, u64)>,
    /// Rows to judge for it, in tick order.
    pub(super) pending: VecDeque<Point>,
}

/// What a settled tick of a replica was.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum ReplicaTick {
    Valid,
    Corrupt,
    Missing,
}

impl FaultDetector {
    /// The run has a standby (a sample of a replica B, or a State saying B served): the
    /// replicas' episodes are reported and announced from now on.
    pub fn standby_seen(&mut self) {
        self.standby = true;
    }

    /// Whether the run has a standby, as far as seen.
    #[must_use]
    pub fn has_standby(&self) -> bool {
        self.standby
    }

    /// A sample of replica `who` for tick `tick` of `epoch` reached the monitor: `valid`
    /// (finite, and accepted or the other replica's copy of a tick recorded) or rejected as
    /// non-finite. Other rejections (a duplicate, a stale epoch) say nothing about the
    /// replica: leave them out.
    pub fn on_replica_sample(&mut self, who: ReplicaId, epoch: u64, tick: u64, valid: bool) {
        let d = &mut self.replica_data[who.index()];
        let key = (epoch, tick);
        *d.samples.entry(key).or_insert(valid) |= valid;
        if d.samples.len() > MAX_REPLICA_SAMPLES {
            d.samples.pop_first();
        }
        if valid && d.first_valid.is_none() {
            d.first_valid = Some(key);
        }
    }

    /// Judges replica `who`'s rows that are settled now that the newest row is `now`
    /// ((epoch, tick)): its sample for the tick came, or one for a later tick of that plant
    /// run, or the rows of that run are [`REPLICA_LAG_TICKS`] past it. A row of an earlier
    /// plant run that was not settled when the run ended is left unjudged, as at the end of
    /// the recording.
    pub(super) fn judge_replica(&mut self, who: ReplicaId, now: (u64, u64)) {
        loop {
            let d = &mut self.replica_data[who.index()];
            let Some(&p) = d.pending.front() else {
                return;
            };
            let key = (p.epoch, p.tick);
            let sample = d.samples.get(&key).copied();
            let later = d
                .samples
                .range((p.epoch, p.tick.saturating_add(1))..=(p.epoch, u64::MAX))
                .next()
                .is_some();
            let settled = sample.is_some()
                || later
                || (now.0 == p.epoch && now.1 >= p.tick.saturating_add(REPLICA_LAG_TICKS));
            if !settled && now.0 == p.epoch {
                return;
            }
            d.pending.pop_front();
            if !settled {
                continue;
            }
            while d.samples.first_key_value().is_some_and(|(k, _)| *k <= key) {
                d.samples.pop_first();
            }
            if d.first_valid.is_none_or(|f| key < f) {
                continue;
            }
            let tick = match sample {
                Some(true) => ReplicaTick::Valid,
                Some(false) => ReplicaTick::Corrupt,
                None => ReplicaTick::Missing,
            };
            self.evidence(
                Subject::Replica(who),
                p,
                tick == ReplicaTick::Valid,
                LOSS_RUN_TICKS,
                tick == ReplicaTick::Corrupt,
            );
        }
    }

    /// The replicas lost now, with the tick each was lost at (none without a standby).
    #[must_use]
    pub fn lost_replicas(&self) -> Vec<(ReplicaId, u64)> {
        if !self.standby {
            return Vec::new();
        }
        ReplicaId::ALL
            .iter()
            .filter_map(|&r| self.replicas[r.index()].lost_point().map(|(_, k)| (r, k)))
            .collect()
    }
}
