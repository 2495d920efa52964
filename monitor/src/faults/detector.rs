//! [`FaultDetector`]: the rules of the module documentation, applied to the States, rows,
//! replica samples, wall time and liveness readings it is fed.

use std::collections::{BTreeMap, VecDeque};

use adrc_common::config::{Config, Law, Mode};
use adrc_common::flags;
use adrc_common::sample::State;
use adrc_ipc::service::{Liveness, NodeId};
use adrc_ipc::Role;

use super::{
    rejoin_ticks, Episode, FaultEvent, FaultRecord, Faults, How, Process, ReplicaFaults, ReplicaId,
    ReplicaRecords, RoleFaults, RoleRecord, RowObs, RunCounters, Subject, CATCH_UP_TICKS,
    LOSS_RUN_TICKS, MISSED_FLAGS, PLANT_SILENCE_NS, REPLICA_LAG_TICKS,
};

/// Ticks of a replica's samples kept ahead of the rows judged, at most (a bound on memory if
/// the States stop while a replica goes on).
const MAX_REPLICA_SAMPLES: usize = 4096;

/// The newest accepted State.
#[derive(Debug, Clone, Copy)]
struct Seen {
    epoch: u64,
    tick: u64,
    t_s: f64,
    publish_ns: u64,
    end_of_run: bool,
}

/// A tick of the data evidence of one role: where, and its time.
#[derive(Debug, Clone, Copy)]
struct Point {
    epoch: u64,
    tick: u64,
    t_s: f64,
    publish_ns: Option<u64>,
}

impl Point {
    fn of_row(r: &RowObs) -> Point {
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
struct Track {
    faults: RoleFaults,
    /// The open episode is `faults.episodes.last()`.
    open: bool,
    /// Liveness found the node dead and has not seen it alive since.
    node_dead: bool,
    /// When liveness found it dead, ns.
    dead_seen_ns: u64,
    seen_alive: bool,
    /// Consecutive bad ticks and the first of them.
    bad_run: u64,
    bad_since: Option<Point>,
    /// Every bad tick of the current run had a sample rejected as non-finite (replicas).
    bad_corrupt: bool,
    /// The first tick of the current run of good ticks.
    good_since: Option<Point>,
    /// The node id of the last liveness reading that saw the role alive.
    node_id: Option<NodeId>,
    /// New processes seen by liveness (see [`RoleFaults::restarts`]).
    new_nodes: u64,
    /// New epochs (plant only).
    new_epochs: u64,
}

impl Track {
    /// Takes over a [`RoleRecord`] of the monitor before ([`FaultDetector::restore`]).
    fn restore(&mut self, r: &RoleRecord) {
        self.faults = r.faults.clone();
        self.node_id = r.node_id;
        self.new_nodes = r.new_nodes;
        self.new_epochs = r.new_epochs;
        // Seen alive once: its node going now is a loss.
        self.seen_alive = r.node_id.is_some();
        self.open = false;
        if let (Some((epoch, lost_ns)), Some(e)) = (r.open, self.faults.episodes.last_mut()) {
            e.lost_epoch = epoch;
            e.lost_ns = lost_ns;
            self.open = e.recovered_tick.is_none();
            // Found dead, and not seen alive since: the next reading that sees it alive
            // ends the death (dead_seen_ns 0: any State after it counts).
            self.node_dead = self.open && e.how == How::DeadNode;
        }
    }

    /// What it hands over ([`FaultDetector::record`]).
    fn record(&self) -> RoleRecord {
        RoleRecord {
            faults: self.faults.clone(),
            open: self
                .open
                .then(|| self.faults.episodes.last())
                .flatten()
                .map(|e| (e.lost_epoch, e.lost_ns)),
            node_id: self.node_id,
            new_nodes: self.new_nodes,
            new_epochs: self.new_epochs,
        }
    }

    fn lost_point(&self) -> Option<(u64, u64)> {
        self.open
            .then(|| self.faults.episodes.last())
            .flatten()
            .map(|e| (e.lost_epoch, e.lost_tick))
    }

    /// `p` is later than the loss (same epoch and a later tick, or a newer epoch).
    fn after_loss(&self, p: &Point, or_at: bool) -> bool {
        self.lost_point().is_some_and(|(e, k)| {
            p.epoch > e || (p.epoch == e && (p.tick > k || (or_at && p.tick == k)))
        })
    }
}

/// What one replica's samples said, and the rows not judged for it yet.
#[derive(Debug, Clone, Default)]
struct ReplicaData {
    /// (epoch, tick) → a valid sample came (true), or only samples rejected as non-finite.
    samples: BTreeMap<(u64, u64), bool>,
    /// Its first valid sample: earlier ticks are not judged.
    first_valid: Option<(u64, u64)>,
    /// Rows to judge for it, in tick order.
    pending: VecDeque<Point>,
}

/// What a settled tick of a replica was.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum ReplicaTick {
    Valid,
    Corrupt,
    Missing,
}

/// Detects losses and recoveries of the loop's processes; see the module documentation.
#[derive(Debug, Clone)]
pub struct FaultDetector {
    period_s: f64,
    silence_ns: Option<u64>,
    law: Law,
    tracks: [Track; 4],
    /// The replicas' tracks, in the order of [`ReplicaId::ALL`] (kept in every run, reported
    /// and announced only with a standby).
    replicas: [Track; 4],
    replica_data: [ReplicaData; 4],
    /// The run has a standby: a replica B was seen, in the samples or by liveness.
    standby: bool,
    newest: Option<Seen>,
    /// The newest State of the monitor this one continues ([`FaultDetector::restore`]): a
    /// first State of another epoch is a plant restart.
    restored_newest: Option<Seen>,
    /// The last row, waiting for its successor's flags (controller rule).
    prev_row: Option<RowObs>,
    /// The last row (observer rule).
    last_row: Option<RowObs>,
    /// The current degraded run started when torques resumed.
    observer_rejoining: bool,
    /// (epoch, tick) of the newest row without a torque, or of a new plant run's first row:
    /// where the observer last had to start over.
    torque_gap: Option<(u64, u64)>,
    /// Degraded ticks a rejoining observer may take before it counts as lost.
    rejoin_ticks: u64,
    /// A plant later than this on a tick is catching up (after a freeze), ns.
    catch_up_ns: u64,
    events: Vec<FaultEvent>,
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
    fn judge_replica(&mut self, who: ReplicaId, now: (u64, u64)) {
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

    /// The recording ends: decides the last row.
    pub fn finish(&mut self) {
        if let Some(prev) = self.prev_row.take() {
            self.controller_tick(&prev, !prev.has_torque);
        }
    }

    /// Checks the plant's silence at wall time `now_ns` (CLOCK_MONOTONIC; call right after
    /// draining the State queue).
    pub fn check_silence(&mut self, now_ns: u64) {
        let (Some(limit), Some(seen)) = (self.silence_ns, self.newest) else {
            return;
        };
        if seen.end_of_run || self.tracks[Process::Plant.index()].open {
            return;
        }
        if now_ns.saturating_sub(seen.publish_ns) > limit {
            self.open(
                Subject::Role(Process::Plant),
                self.after(&seen),
                How::Silent,
            );
        }
    }

    /// Takes a liveness reading taken at wall time `now_ns` (the monitor's own node is
    /// ignored).
    pub fn on_liveness(&mut self, alive: Liveness, now_ns: u64) {
        if alive.standby.iter().any(|&b| b) {
            self.standby = true;
        }
        // A role is up while any of its replicas is (without a standby: replica A alone).
        for (role, up) in [
            (Process::Plant, alive.plant),
            (Process::Controller, alive.controller || alive.standby[0]),
            (Process::Observer, alive.observer || alive.standby[1]),
        ] {
            let id = alive.node_ids[role.index()].filter(|_| up);
            self.liveness_of(Subject::Role(role), up, id, now_ns);
        }
        for r in ReplicaId::ALL {
            let role = match r.role {
                Process::Observer => Role::Observer,
                _ => Role::Controller,
            };
            let up = alive.is_alive(role, r.replica);
            let id = match r.replica {
                adrc_common::replica::Replica::A => alive.node_ids[r.role.index()],
                adrc_common::replica::Replica::B => {
                    alive.standby_node_ids[r.role.index() - Process::Controller.index()]
                }
            };
            self.liveness_of(Subject::Replica(r), up, id.filter(|_| up), now_ns);
        }
    }

    /// One liveness reading of `who`: `up`, with node `id` when known.
    fn liveness_of(&mut self, who: Subject, up: bool, id: Option<NodeId>, now_ns: u64) {
        let t = self.track_mut(who);
        let other_node = matches!((t.node_id, id), (Some(a), Some(b)) if a != b);
        if up && (other_node || t.node_dead) {
            t.new_nodes += 1;
        }
        if id.is_some() {
            t.node_id = id;
        }
        if up {
            self.node_alive(who);
        } else {
            self.node_dead(who, now_ns);
        }
    }

    fn track_mut(&mut self, who: Subject) -> &mut Track {
        match who {
            Subject::Role(r) => &mut self.tracks[r.index()],
            Subject::Replica(r) => &mut self.replicas[r.index()],
        }
    }

    /// Whether `who`'s events are printed: a role's always, a replica's with a standby.
    fn announced(&self, who: Subject) -> bool {
        matches!(who, Subject::Role(_)) || self.standby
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

    /// What this detector knows, for a monitor that continues the run ([`FaultRecord`]).
    #[must_use]
    pub fn record(&self) -> FaultRecord {
        let role = |r: Process| self.tracks[r.index()].record();
        let replica = |r: ReplicaId| self.replicas[r.index()].record();
        let [controller_a, controller_b, observer_a, observer_b] = ReplicaId::ALL;
        FaultRecord {
            plant: role(Process::Plant),
            controller: role(Process::Controller),
            observer: role(Process::Observer),
            monitor: role(Process::Monitor),
            newest_epoch: self.newest.or(self.restored_newest).map(|s| s.epoch),
            replicas: self.standby.then(|| ReplicaRecords {
                controller_a: replica(controller_a),
                controller_b: replica(controller_b),
                observer_a: replica(observer_a),
                observer_b: replica(observer_b),
            }),
        }
    }

    /// Continues from the record of the monitor before this one (call first, before
    /// [`FaultDetector::monitor_restarted`] and any sample), whose logs end at `last_row`
    /// (tick, t): its episodes and counts come first; a loss it left open is closed by this
    /// monitor's data (or liveness) as if it had seen it; a first State of another epoch than
    /// its newest is a plant restart, lost after `last_row`; and for any role a node id other
    /// than the last one it saw alive is a restart. The same for each replica, with a standby.
    pub fn restore(&mut self, record: &FaultRecord, last_row: Option<(u64, f64)>) {
        for (role, r) in [
            (Process::Plant, &record.plant),
            (Process::Controller, &record.controller),
            (Process::Observer, &record.observer),
            (Process::Monitor, &record.monitor),
        ] {
            self.tracks[role.index()].restore(r);
        }
        if let Some(replicas) = &record.replicas {
            self.standby = true;
            for (id, r) in ReplicaId::ALL.into_iter().zip(replicas.to_array()) {
                self.replicas[id.index()].restore(r);
                // Judged from the first tick on: it sent samples before.
                let d = &mut self.replica_data[id.index()];
                if r.node_id.is_some() || !r.faults.episodes.is_empty() {
                    d.first_valid = Some((0, 0));
                }
            }
        }
        self.restored_newest = record
            .newest_epoch
            .zip(last_row)
            .map(|(epoch, (tick, t_s))| Seen {
                epoch,
                tick,
                t_s,
                // Unknown: no silence is measured from it, and a loss at it has no outage time.
                publish_ns: 0,
                end_of_run: false,
            });
    }

    /// The tick after the newest State, where a plant that stopped was lost.
    fn after(&self, seen: &Seen) -> Point {
        Point {
            epoch: seen.epoch,
            tick: seen.tick + 1,
            t_s: seen.t_s + self.period_s,
            // 0: a restored State, whose publication time is not known.
            publish_ns: (seen.publish_ns > 0).then_some(seen.publish_ns),
        }
    }

    /// Row `r` tells whether the observer's feedforward was there.
    fn observer_judges(&self, r: &RowObs) -> bool {
        r.has_torque && r.law == Some(Law::Adrc) && r.tick_lateness_ns <= self.catch_up_ns
    }

    /// Whether the data can tell this role's (or replica's) recovery (else liveness does).
    fn data_covered(&self, who: Subject) -> bool {
        match who {
            Subject::Role(Process::Plant | Process::Controller) | Subject::Replica(_) => true,
            Subject::Role(Process::Observer) => self.law == Law::Adrc,
            Subject::Role(Process::Monitor) => false,
        }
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

    /// One tick of data evidence for `who`: good (answered) or bad (`corrupt`: a replica's
    /// sample came but was rejected as non-finite); `threshold` bad ticks in a row are a loss,
    /// `corrupt` when all of them were.
    fn evidence(&mut self, who: Subject, p: Point, good: bool, threshold: u64, corrupt: bool) {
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

    fn node_alive(&mut self, who: Subject) {
        let covered = self.data_covered(who);
        let newest = self.newest;
        let t = self.track_mut(who);
        t.seen_alive = true;
        if !t.node_dead {
            return;
        }
        t.node_dead = false;
        if !t.open {
            return;
        }
        if covered {
            // Answering already while the node was still thought dead.
            if let Some(g) = t.good_since.filter(|g| t.after_loss(g, false)) {
                self.recover(who, g);
            }
        } else if let Some(seen) = newest {
            let p = Point {
                epoch: seen.epoch,
                tick: seen.tick,
                t_s: seen.t_s,
                publish_ns: Some(seen.publish_ns),
            };
            self.recover(who, p);
        }
    }

    fn node_dead(&mut self, who: Subject, now_ns: u64) {
        let Some(seen) = self.newest else {
            return;
        };
        let announced = self.announced(who);
        let t = self.track_mut(who);
        if !t.seen_alive || t.node_dead {
            return;
        }
        if seen.end_of_run && !t.open {
            // The run is over: processes ending now are not lost.
            return;
        }
        t.node_dead = true;
        t.dead_seen_ns = now_ns;
        t.good_since = None;
        if t.open {
            if let Some(e) = t.faults.episodes.last_mut() {
                if e.how == How::Silent {
                    e.how = How::DeadNode;
                    let since_tick = e.lost_tick;
                    if announced {
                        self.events.push(FaultEvent::NodeGone { who, since_tick });
                    }
                }
            }
            return;
        }
        let p = if who == Subject::Role(Process::Plant) {
            self.after(&seen)
        } else {
            Point {
                epoch: seen.epoch,
                tick: seen.tick,
                t_s: seen.t_s,
                publish_ns: Some(seen.publish_ns),
            }
        };
        self.open(who, p, How::DeadNode);
    }

    fn open(&mut self, who: Subject, p: Point, how: How) {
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

    fn recover(&mut self, who: Subject, p: Point) {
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
