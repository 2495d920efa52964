//! [`FaultDetector`]: the rules of the module documentation, applied to the States, rows,
//! replica samples, wall time and liveness readings it is fed. This file holds its state and
//! the rules decided from the States and the rows (plant, controller, observer, monitor); the
//! episode bookkeeping they share is in `track.rs`, the replicas' rules in `replicas.rs`, the
//! silence and liveness judgement in `liveness.rs` and the handover in `restore.rs`.

use adrc_common::config::{Config, Law, Mode};
use adrc_common::flags;
use adrc_common::sample::State;

use super::replicas::ReplicaData;
use super::track::{Point, Track};
use super::{
    rejoin_ticks, FaultEvent, Faults, How, Process, ReplicaFaults, ReplicaId, RowObs, RunCounters,
    Subject, CATCH_UP_TICKS, LOSS_RUN_TICKS, MISSED_FLAGS, PLANT_SILENCE_NS,
};

/// The newest accepted State.
#[derive(Debug, Clone, Copy)]
pub(super) struct Seen {
    pub(super) epoch: u64,
    pub(super) tick: u64,
    pub(super) t_s: f64,
    pub(super) publish_ns: u64,
    pub(super) end_of_run: bool,
}

/// Detects losses and recoveries of the loop's processes; see the module documentation.
#[derive(Debug, Clone)]
pub struct FaultDetector {
    pub(super) period_s: f64,
    pub(super) silence_ns: Option<u64>,
    pub(super) law: Law,
    pub(super) tracks: [Track; 4],
    /// The replicas' tracks, in the order of [`ReplicaId::ALL`] (kept in every run, reported
    /// and announced only with a standby).
    pub(super) replicas: [Track; 4],
    pub(super) replica_data: [ReplicaData; 4],
    /// The run has a standby: a replica B was seen, in the samples or by liveness.
    pub(super) standby: bool,
    pub(super) newest: Option<Seen>,
    /// The newest State of the monitor this one continues ([`FaultDetector::restore`]): a
    /// first State of another epoch is a plant restart.
    pub(super) restored_newest: Option<Seen>,
    /// The last row, waiting for its successor's flags (controller rule).
    pub(super) prev_row: Option<RowObs>,
    /// The last row (observer rule).
    pub(super) last_row: Option<RowObs>,
    /// The current degraded run started when torques resumed.
    pub(super) observer_rejoining: bool,
    /// (epoch, tick) of the newest row without a torque, or of a new plant run's first row:
    /// where the observer last had to start over.
    pub(super) torque_gap: Option<(u64, u64)>,
    /// Degraded ticks a rejoining observer may take before it counts as lost.
    pub(super) rejoin_ticks: u64,
    /// A plant later than this on a tick is catching up (after a freeze), ns.
    pub(super) catch_up_ns: u64,
    pub(super) events: Vec<FaultEvent>,
}

impl FaultDetector {
    /// A detector for a run of `config` (the observer rule follows the law of the torques,
    /// `config.controller.law` until the first one).
    #[must_use]
    pub fn new(config: &Config) -> FaultDetector {
        FaultDetector {
            period_s: config.scenario.period_s,
            silence_ns: (config.runtime.mode == Mode::Realtime).then_some(PLANT_SILENCE_NS),
            law: config.controller.law,
            tracks: Default::default(),
            replicas: Default::default(),
            replica_data: Default::default(),
            standby: false,
            newest: None,
            restored_newest: None,
            prev_row: None,
            last_row: None,
            observer_rejoining: false,
            torque_gap: None,
            rejoin_ticks: rejoin_ticks(config),
            catch_up_ns: (CATCH_UP_TICKS as f64 * config.scenario.period_s * 1e9) as u64,
            events: Vec::new(),
        }
    }

    /// Sets the plant's silence threshold (`None`: never by silence).
    #[must_use]
    pub fn with_plant_silence_ns(mut self, ns: Option<u64>) -> FaultDetector {
        self.silence_ns = ns;
        self
    }

    /// A restarted monitor: the run directory already held ticks up to `last_tick` (at
    /// `last_t_s`). Opens the monitor's episode; the first row recorded closes it.
    pub fn monitor_restarted(&mut self, last_tick: u64, last_t_s: f64) {
        let t = &mut self.tracks[Process::Monitor.index()];
        if t.open && t.faults.episodes.last().map(|e| e.lost_tick) == Some(last_tick + 1) {
            // The monitor before was itself a restart that recorded nothing: the same gap, one
            // more process.
            t.faults.restarts += 1;
            return;
        }
        // (Open at another tick: the one before recorded rows but was killed before its
        // handover said so. Its episode keeps an unknown recovery; this gap is a new one.)
        let (tick, t_s) = (last_tick + 1, last_t_s + self.period_s);
        self.open(
            Subject::Role(Process::Monitor),
            Point {
                epoch: 0,
                tick,
                t_s,
                publish_ns: None,
            },
            How::DeadNode,
        );
    }

    /// Takes an accepted `State`, as it arrives (plant rule).
    pub fn on_state(&mut self, s: &State) {
        let h = s.header;
        let p = Point {
            epoch: h.epoch,
            tick: h.tick,
            t_s: s.t_s,
            publish_ns: Some(h.publish_ns),
        };
        let track = &mut self.tracks[Process::Plant.index()];
        track.seen_alive = true;
        match self.newest.or_else(|| self.restored_newest.take()) {
            Some(old) if h.epoch != old.epoch => {
                track.new_epochs += 1;
                if !track.open {
                    // Restarted faster than its silence was noticed: a loss and a recovery.
                    self.open(
                        Subject::Role(Process::Plant),
                        self.after(&old),
                        How::DeadNode,
                    );
                }
                self.recover(Subject::Role(Process::Plant), p);
            }
            _ if track.open => {
                let published_after_death = !track.node_dead || h.publish_ns > track.dead_seen_ns;
                if track.after_loss(&p, true) && published_after_death {
                    self.recover(Subject::Role(Process::Plant), p);
                }
            }
            _ => {}
        }
        self.newest = Some(Seen {
            epoch: h.epoch,
            tick: h.tick,
            t_s: s.t_s,
            publish_ns: h.publish_ns,
            end_of_run: h.flags & flags::END_OF_RUN != 0,
        });
    }

    /// Takes a row as it is written, in tick order (controller and observer rules, and the
    /// restarted monitor's recovery).
    pub fn on_row(&mut self, row: RowObs) {
        if self.tracks[Process::Monitor.index()].open {
            self.recover(Subject::Role(Process::Monitor), Point::of_row(&row));
        }
        if let Some(law) = row.law {
            self.law = law;
        }
        // Controller: tick k is missed when Torque(k) did not come or State(k+1) says the
        // plant did not get it in time; decided once row k+1 is known.
        if let Some(prev) = self.prev_row.take() {
            let next = prev.epoch == row.epoch && row.tick == prev.tick + 1;
            let late = next && row.flags & MISSED_FLAGS != 0;
            self.controller_tick(&prev, !prev.has_torque || late);
        }
        self.prev_row = Some(row);
        // Observer: only torques of law (16) on a plant that keeps its rate say whether the
        // feedforward was there. A degraded run that starts within rejoin_ticks of ticks
        // without a torque (the controller came back, the plant restarted: the observer had
        // nothing to propagate and starts over) is the observer rejoining, not a loss, unless
        // it lasts longer than a rejoining observer needs. Late-plant ticks are left unjudged
        // but excuse nothing: the plant replays at most catch_up_ticks ticks and re-anchors
        // after a longer stall, so no estimate ages past the limit by it (a CPU hog beside
        // the plant once hid a 300 ms observer freeze behind such ticks).
        let new_run = self.last_row.is_none_or(|p| p.epoch != row.epoch);
        if !row.has_torque || new_run {
            self.torque_gap = Some((row.epoch, row.tick));
        }
        if self.observer_judges(&row) {
            let degraded = row.flags & flags::DEGRADED != 0;
            if degraded && self.tracks[Process::Observer.index()].bad_run == 0 {
                self.observer_rejoining = self.torque_gap.is_some_and(|(epoch, tick)| {
                    epoch == row.epoch && row.tick.saturating_sub(tick) <= self.rejoin_ticks
                });
            }
            let threshold = if self.observer_rejoining {
                self.rejoin_ticks
            } else {
                LOSS_RUN_TICKS
            };
            self.evidence(
                Subject::Role(Process::Observer),
                Point::of_row(&row),
                !degraded,
                threshold,
                false,
            );
        }
        // Replicas: an observer replica's Estimate(k) answers Torque(k − 1).
        let torque_before = self
            .last_row
            .is_some_and(|p| p.epoch == row.epoch && p.tick + 1 == row.tick && p.has_torque);
        self.last_row = Some(row);
        let p = Point::of_row(&row);
        for id in ReplicaId::ALL {
            if id.role == Process::Controller || torque_before {
                self.replica_data[id.index()].pending.push_back(p);
            }
            self.judge_replica(id, (row.epoch, row.tick));
        }
    }

    /// The recording ends: decides the last row.
    pub fn finish(&mut self) {
        if let Some(prev) = self.prev_row.take() {
            self.controller_tick(&prev, !prev.has_torque);
        }
    }

    /// Events since the last call, in order.
    pub fn take_events(&mut self) -> Vec<FaultEvent> {
        std::mem::take(&mut self.events)
    }

    /// The roles lost now, with the tick each was lost at.
    #[must_use]
    pub fn lost(&self) -> Vec<(Process, u64)> {
        Process::ALL
            .iter()
            .filter_map(|&r| self.tracks[r.index()].lost_point().map(|(_, k)| (r, k)))
            .collect()
    }

    /// The `faults` object, with the run-level counters.
    #[must_use]
    pub fn faults(&self, counters: RunCounters) -> Faults {
        let of = |t: &Track| {
            let mut f = t.faults.clone();
            // A plant restart shows as a new epoch and as a new node; either may be missed
            // (two restarts between liveness readings; a restart before the first State).
            f.restarts += t.new_nodes.max(t.new_epochs);
            f
        };
        let replicas = ReplicaId::ALL.map(|r| of(&self.replicas[r.index()]));
        let role = |r: Process| {
            let t = &self.tracks[r.index()];
            if !self.standby || !matches!(r, Process::Controller | Process::Observer) {
                return of(t);
            }
            // With a standby, the role's new processes are its replicas'.
            let mut f = t.faults.clone();
            f.restarts += ReplicaId::ALL
                .iter()
                .filter(|id| id.role == r)
                .map(|id| replicas[id.index()].restarts)
                .sum::<u64>();
            f
        };
        Faults {
            plant: role(Process::Plant),
            controller: role(Process::Controller),
            observer: role(Process::Observer),
            monitor: role(Process::Monitor),
            deadline_misses: counters.deadline_misses,
            failsafe_ticks: counters.failsafe_ticks,
            degraded_ticks: counters.degraded_ticks,
            ticks_without_torque: counters.ticks_without_torque,
            replicas: self
                .standby
                .then(|| ReplicaFaults::from_array(replicas.clone())),
        }
    }

    /// The tick after the newest State, where a plant that stopped was lost.
    pub(super) fn after(&self, seen: &Seen) -> Point {
        Point {
            epoch: seen.epoch,
            tick: seen.tick + 1,
            t_s: seen.t_s + self.period_s,
            // 0: a restored State, whose publication time is not known.
            publish_ns: (seen.publish_ns > 0).then_some(seen.publish_ns),
        }
    }

    /// Row `r` tells whether the observer's feedforward was there.
    pub(super) fn observer_judges(&self, r: &RowObs) -> bool {
        r.has_torque && r.law == Some(Law::Adrc) && r.tick_lateness_ns <= self.catch_up_ns
    }

    fn controller_tick(&mut self, row: &RowObs, missed: bool) {
        self.evidence(
            Subject::Role(Process::Controller),
            Point::of_row(row),
            !missed,
            LOSS_RUN_TICKS,
            false,
        );
    }
}
