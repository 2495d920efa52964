//! Loss and recovery of the loop's processes, as the monitor sees them (DESIGN §5): the
//! `faults` object of `summary.json`, and the live events and status.
//!
//! Pure logic, no IPC and no clock: [`FaultDetector`] is fed the accepted `State`s as they
//! arrive, the rows of `ticks.csv` as they are written (in tick order), the wall time now
//! (CLOCK_MONOTONIC, ns) and, every ~100 ms, which roles have a live iceoryx2 node.
//!
//! What it decides, per role:
//! * **controller**: lost at the first tick of a run of at least [`LOSS_RUN_TICKS`]
//!   consecutive ticks the controller missed — no `Torque(k)` reached the monitor, or the plant
//!   flagged `State(k+1)` `DEADLINE_MISSED`/`TORQUE_HELD`/`FAILSAFE` (it did not get
//!   `Torque(k)` in time); recovered at the first tick answered again;
//! * **observer** (law `adrc` only, the law taken from `Torque.law`): lost at the first tick of a
//!   run of at least [`LOSS_RUN_TICKS`] `DEGRADED` torques (ticks without a torque neither extend
//!   nor break the run, nor do ticks on which the plant woke more than [`CATCH_UP_TICKS`]
//!   periods late), recovered at the first torque that is not degraded. A
//!   degraded run that starts within [`rejoin_ticks`] of ticks without a torque (the controller
//!   came back, the plant restarted: the observer must warm up) counts only once it is longer
//!   than that. A late plant is no such reason: it replays at most `catch_up_ticks`
//!   ticks back to back and re-anchors after a longer stall, which ages no estimate by
//!   `max_estimate_age_ticks`; an observer frozen while the plant runs late is lost like any
//!   other;
//! * **plant**: lost when no new `State` was published for more than [`PLANT_SILENCE_NS`] of wall
//!   time (realtime only: in lockstep the slowest process paces the loop), at tick
//!   last + 1; recovered at the first `State` after that (of a new epoch, or of the same epoch
//!   after a freeze); a new epoch that comes without a detected loss is a loss and recovery at
//!   once;
//! * **every role, by liveness**: a role seen alive before whose node is not alive any more is
//!   lost with how = `dead-node` at the newest tick (plant: newest + 1), unless already lost; an
//!   episode that was `silent` becomes `dead-node` when the node is then found dead (so
//!   `silent` means "alive but quiet", e.g. SIGSTOP). Where the data can tell (plant,
//!   controller, observer under `adrc`) recovery waits for the data: a node that is alive again
//!   but not yet answering (a restarted observer is not warm for 40 ticks) is still lost;
//!   otherwise (observer under `quaternion-pd`) a node alive again is a recovery at the newest
//!   tick. Once the `END_OF_RUN` State has come, nodes ending is expected and not a loss;
//! * **monitor**: a monitor that continues an existing `ticks.csv` records one episode, lost at
//!   the file's last tick + 1, recovered at the first tick it records.
//!
//! `restarts` counts the recoveries (for the plant this includes every new epoch).

use std::fmt;

use adrc_common::config::{Config, Law, Mode};
use adrc_common::flags;
use adrc_common::sample::State;
use adrc_ipc::service::{Liveness, NodeId};
use serde::{Deserialize, Serialize};

/// Consecutive missed (controller) or degraded (observer) ticks that make a loss.
pub const LOSS_RUN_TICKS: u64 = 3;
/// A plant that woke this many periods late on a tick is catching up: after a delay of up to
/// `runtime.catch_up_ticks` it runs the ticks it owes back to back, after a longer one (a
/// freeze) it restarts its schedule at the late tick; either way the observer's estimate for
/// that tick may come late, which says nothing about the observer.
pub const CATCH_UP_TICKS: u64 = 5;
/// Wall time without a new State after which the plant is lost, ns.
pub const PLANT_SILENCE_NS: u64 = 50_000_000;
/// State flags that say the plant did not get the previous tick's torque in time.
const MISSED_FLAGS: u32 = flags::DEADLINE_MISSED | flags::TORQUE_HELD | flags::FAILSAFE;

/// Degraded ticks after torques resume that are still the observer rejoining, not a loss:
/// twice what a restarted observer needs to be warm (8 time constants 1/ω_o, or
/// `observer.warmup_ticks`), plus the oldest estimate the controller uses.
#[must_use]
pub fn rejoin_ticks(config: &Config) -> u64 {
    let tau_ticks = 1.0 / (config.observer.bandwidth_rad_s * config.scenario.period_s);
    let warm = ((8.0 * tau_ticks).ceil() as u64).max(config.observer.warmup_ticks);
    (2 * warm + config.controller.max_estimate_age_ticks).max(LOSS_RUN_TICKS)
}

/// A process of the loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Process {
    /// The plant.
    Plant,
    /// The controller.
    Controller,
    /// The observer.
    Observer,
    /// The monitor.
    Monitor,
}

impl Process {
    /// Every process, in the order of `summary.json`.
    pub const ALL: [Process; 4] = [
        Process::Plant,
        Process::Controller,
        Process::Observer,
        Process::Monitor,
    ];

    /// The role's name.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Process::Plant => "plant",
            Process::Controller => "controller",
            Process::Observer => "observer",
            Process::Monitor => "monitor",
        }
    }

    const fn index(self) -> usize {
        self as usize
    }
}

impl fmt::Display for Process {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// How a loss was seen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum How {
    /// The role's iceoryx2 node was found dead (or the plant came back with a new epoch).
    DeadNode,
    /// The node is alive but the data stopped (frozen, too slow).
    Silent,
}

impl How {
    /// The name written to `summary.json`.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            How::DeadNode => "dead-node",
            How::Silent => "silent",
        }
    }
}

/// One loss of a role and, once seen, its recovery. Ticks are the plant's ticks of the epoch
/// they belong to (a restarted plant starts again at 0).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Episode {
    /// First tick the role failed.
    pub lost_tick: u64,
    /// t of `lost_tick`, s.
    pub lost_t_s: f64,
    /// First tick it worked again (`null`: still lost when the recording ended).
    pub recovered_tick: Option<u64>,
    /// t of `recovered_tick`, s.
    pub recovered_t_s: Option<f64>,
    /// `dead-node` or `silent`.
    pub how: How,
    /// Wall time between the publication of the State of `lost_tick` (plant: of the last
    /// State before the loss) and that of `recovered_tick`, s; `null` when unknown.
    pub outage_s: Option<f64>,
    #[serde(skip)]
    lost_epoch: u64,
    #[serde(skip)]
    lost_ns: Option<u64>,
}

/// The episodes of one role.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RoleFaults {
    /// Losses in the order they were seen.
    pub episodes: Vec<Episode>,
    /// Episodes that ended with the role working again (a restarted process, or a frozen one
    /// resumed).
    pub recoveries: u64,
    /// New processes of the role seen during the recording: a node found alive again after it
    /// was found dead, or with another node id than at the last liveness reading (a restart
    /// faster than the readings); the plant also counts new epochs; a monitor counts itself
    /// when it continues the run's logs. A frozen process that resumes is not a restart.
    pub restarts: u64,
}

/// The `faults` object of `summary.json`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Faults {
    /// The plant.
    pub plant: RoleFaults,
    /// The controller.
    pub controller: RoleFaults,
    /// The observer.
    pub observer: RoleFaults,
    /// The monitor (a restarted monitor).
    pub monitor: RoleFaults,
    /// Ticks on which the plant missed the torque deadline (as the top-level field).
    pub deadline_misses: u64,
    /// Ticks run in failsafe (as the top-level field).
    pub failsafe_ticks: u64,
    /// Ticks the controller ran without feedforward (as the top-level field).
    pub degraded_ticks: u64,
    /// Rows without a torque (as the top-level field).
    pub ticks_without_torque: u64,
}

impl Faults {
    /// The episodes of `role`.
    #[must_use]
    pub fn role(&self, role: Process) -> &RoleFaults {
        match role {
            Process::Plant => &self.plant,
            Process::Controller => &self.controller,
            Process::Observer => &self.observer,
            Process::Monitor => &self.monitor,
        }
    }
}

/// The run-level counters copied into [`Faults`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RunCounters {
    /// See [`Faults::deadline_misses`].
    pub deadline_misses: u64,
    /// See [`Faults::failsafe_ticks`].
    pub failsafe_ticks: u64,
    /// See [`Faults::degraded_ticks`].
    pub degraded_ticks: u64,
    /// See [`Faults::ticks_without_torque`].
    pub ticks_without_torque: u64,
}

/// What a monitor knows of the run's faults, for the monitor that continues the run after it
/// (`monitor-state.json`): every role's episodes and counts so far, the loss still open, what
/// liveness last saw, and the plant's epoch, so that a process restarted while no monitor
/// watched is still a restart. Only fault events, rejections and restarts change it.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct FaultRecord {
    /// The plant.
    pub plant: RoleRecord,
    /// The controller.
    pub controller: RoleRecord,
    /// The observer.
    pub observer: RoleRecord,
    /// The monitor.
    pub monitor: RoleRecord,
    /// Epoch of the newest State seen.
    pub newest_epoch: Option<u64>,
}

/// One role of a [`FaultRecord`].
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RoleRecord {
    /// Episodes and counts; `restarts` without `new_nodes` and `new_epochs` (a restart may
    /// show as both, one in each monitor's lifetime: they are combined once, at the end).
    pub faults: RoleFaults,
    /// The last episode is still open: the plant epoch of its loss and, when known, the
    /// CLOCK_MONOTONIC publication time there (ns; the clock is the machine's, so a later
    /// process can still measure the outage from it).
    pub open: Option<(u64, Option<u64>)>,
    /// The iceoryx2 node id of the last liveness reading that saw the role alive: another id
    /// at the next monitor's first reading is a process restarted while no monitor watched.
    pub node_id: Option<NodeId>,
    /// New processes seen by liveness so far.
    pub new_nodes: u64,
    /// New plant epochs so far (plant only).
    pub new_epochs: u64,
}

/// What the monitor prints on stderr when it happens.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FaultEvent {
    /// A role was lost.
    Lost {
        /// The role.
        role: Process,
        /// First tick it failed.
        tick: u64,
        /// t of that tick, s.
        t_s: f64,
        /// How it was seen.
        how: How,
    },
    /// A lost role's node was found dead after it had gone silent.
    NodeGone {
        /// The role.
        role: Process,
        /// The tick it was lost at.
        since_tick: u64,
    },
    /// A lost role works again.
    Recovered {
        /// The role.
        role: Process,
        /// First tick it worked again.
        tick: u64,
        /// t of that tick, s.
        t_s: f64,
        /// Ticks since the loss (`None` across a plant restart).
        after_ticks: Option<u64>,
        /// Wall time of the outage, s, when known.
        outage_s: Option<f64>,
    },
}

impl fmt::Display for FaultEvent {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            FaultEvent::Lost {
                role,
                tick,
                t_s,
                how,
            } => write!(
                f,
                "{role} lost at tick {tick} (t={t_s:.3}s, {})",
                how.name()
            ),
            FaultEvent::NodeGone { role, since_tick } => {
                write!(f, "{role} node is gone (lost since tick {since_tick})")
            }
            FaultEvent::Recovered {
                role,
                tick,
                t_s,
                after_ticks,
                outage_s,
            } => {
                write!(f, "{role} recovered at tick {tick} (t={t_s:.3}s)")?;
                match (after_ticks, outage_s) {
                    (Some(n), Some(s)) if role == Process::Plant => {
                        write!(f, " after {n} ticks, {s:.3} s without a State")
                    }
                    (Some(n), _) => write!(f, " after {n} ticks"),
                    (None, Some(s)) => write!(f, " on a new plant epoch, after {s:.3} s"),
                    (None, None) => write!(f, " on a new plant epoch"),
                }
            }
        }
    }
}

/// One tick as written, what the fault rules need of it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RowObs {
    /// Plant epoch.
    pub epoch: u64,
    /// k.
    pub tick: u64,
    /// t_k, s.
    pub t_s: f64,
    /// When the plant published `State(k)`, ns.
    pub publish_ns: u64,
    /// `Torque(k)` reached the monitor.
    pub has_torque: bool,
    /// `State(k).flags | Torque(k).flags`.
    pub flags: u32,
    /// The law of `Torque(k)` (`None` without torque or for an unknown id).
    pub law: Option<Law>,
    /// How late the plant woke for tick k, ns.
    pub tick_lateness_ns: u64,
}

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

/// Detects losses and recoveries of the loop's processes; see the module documentation.
#[derive(Debug, Clone)]
pub struct FaultDetector {
    period_s: f64,
    silence_ns: Option<u64>,
    law: Law,
    tracks: [Track; 4],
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
            Process::Monitor,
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
                    self.open(Process::Plant, self.after(&old), How::DeadNode);
                }
                self.recover(Process::Plant, p);
            }
            _ if track.open => {
                let published_after_death = !track.node_dead || h.publish_ns > track.dead_seen_ns;
                if track.after_loss(&p, true) && published_after_death {
                    self.recover(Process::Plant, p);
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
            self.recover(Process::Monitor, Point::of_row(&row));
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
            self.evidence(Process::Observer, Point::of_row(&row), !degraded, threshold);
        }
        self.last_row = Some(row);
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
            self.open(Process::Plant, self.after(&seen), How::Silent);
        }
    }

    /// Takes a liveness reading taken at wall time `now_ns` (the monitor's own node is
    /// ignored).
    pub fn on_liveness(&mut self, alive: Liveness, now_ns: u64) {
        for (role, up) in [
            (Process::Plant, alive.plant),
            (Process::Controller, alive.controller),
            (Process::Observer, alive.observer),
        ] {
            let id = alive.node_ids[role.index()].filter(|_| up);
            let t = &mut self.tracks[role.index()];
            let other_node = matches!((t.node_id, id), (Some(a), Some(b)) if a != b);
            if up && (other_node || t.node_dead) {
                t.new_nodes += 1;
            }
            if id.is_some() {
                t.node_id = id;
            }
            if up {
                self.node_alive(role);
            } else {
                self.node_dead(role, now_ns);
            }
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
        let role = |r: Process| {
            let t = &self.tracks[r.index()];
            let mut f = t.faults.clone();
            // A plant restart shows as a new epoch and as a new node; either may be missed
            // (two restarts between liveness readings; a restart before the first State).
            f.restarts += t.new_nodes.max(t.new_epochs);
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
        }
    }

    /// What this detector knows, for a monitor that continues the run ([`FaultRecord`]).
    #[must_use]
    pub fn record(&self) -> FaultRecord {
        let role = |r: Process| {
            let t = &self.tracks[r.index()];
            RoleRecord {
                faults: t.faults.clone(),
                open: t
                    .open
                    .then(|| t.faults.episodes.last())
                    .flatten()
                    .map(|e| (e.lost_epoch, e.lost_ns)),
                node_id: t.node_id,
                new_nodes: t.new_nodes,
                new_epochs: t.new_epochs,
            }
        };
        FaultRecord {
            plant: role(Process::Plant),
            controller: role(Process::Controller),
            observer: role(Process::Observer),
            monitor: role(Process::Monitor),
            newest_epoch: self.newest.or(self.restored_newest).map(|s| s.epoch),
        }
    }

    /// Continues from the record of the monitor before this one (call first, before
    /// [`FaultDetector::monitor_restarted`] and any sample), whose logs end at `last_row`
    /// (tick, t): its episodes and counts come first; a loss it left open is closed by this
    /// monitor's data (or liveness) as if it had seen it; a first State of another epoch than
    /// its newest is a plant restart, lost after `last_row`; and for any role a node id other
    /// than the last one it saw alive is a restart.
    pub fn restore(&mut self, record: &FaultRecord, last_row: Option<(u64, f64)>) {
        for (role, r) in [
            (Process::Plant, &record.plant),
            (Process::Controller, &record.controller),
            (Process::Observer, &record.observer),
            (Process::Monitor, &record.monitor),
        ] {
            let t = &mut self.tracks[role.index()];
            t.faults = r.faults.clone();
            t.node_id = r.node_id;
            t.new_nodes = r.new_nodes;
            t.new_epochs = r.new_epochs;
            // Seen alive once: its node going now is a loss.
            t.seen_alive = r.node_id.is_some();
            t.open = false;
            if let (Some((epoch, lost_ns)), Some(e)) = (r.open, t.faults.episodes.last_mut()) {
                e.lost_epoch = epoch;
                e.lost_ns = lost_ns;
                t.open = e.recovered_tick.is_none();
                // Found dead, and not seen alive since: the next reading that sees it alive
                // ends the death (dead_seen_ns 0: any State after it counts).
                t.node_dead = t.open && e.how == How::DeadNode;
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

    /// Whether the data can tell this role's recovery (else liveness does).
    fn data_covered(&self, role: Process) -> bool {
        match role {
            Process::Plant | Process::Controller => true,
            Process::Observer => self.law == Law::Adrc,
            Process::Monitor => false,
        }
    }

    fn controller_tick(&mut self, row: &RowObs, missed: bool) {
        self.evidence(
            Process::Controller,
            Point::of_row(row),
            !missed,
            LOSS_RUN_TICKS,
        );
    }

    /// One tick of data evidence for `role`: good (answered) or bad; `threshold` bad ticks in
    /// a row are a loss.
    fn evidence(&mut self, role: Process, p: Point, good: bool, threshold: u64) {
        let t = &mut self.tracks[role.index()];
        if good {
            t.seen_alive = true;
            t.bad_run = 0;
            t.bad_since = None;
            t.good_since.get_or_insert(p);
            if t.open && !t.node_dead && t.after_loss(&p, false) {
                self.recover(role, p);
            }
            return;
        }
        t.good_since = None;
        t.bad_run += 1;
        let start = *t.bad_since.get_or_insert(p);
        if t.bad_run < threshold {
            return;
        }
        if !t.open {
            self.open(role, start, How::Silent);
        } else if let Some(e) = t.faults.episodes.last_mut() {
            // Lost by liveness first: the data knows the first tick that went wrong.
            if start.epoch == e.lost_epoch && start.tick < e.lost_tick {
                e.lost_tick = start.tick;
                e.lost_t_s = start.t_s;
                e.lost_ns = start.publish_ns;
            }
        }
    }

    fn node_alive(&mut self, role: Process) {
        let covered = self.data_covered(role);
        let t = &mut self.tracks[role.index()];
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
                self.recover(role, g);
            }
        } else if let Some(seen) = self.newest {
            let p = Point {
                epoch: seen.epoch,
                tick: seen.tick,
                t_s: seen.t_s,
                publish_ns: Some(seen.publish_ns),
            };
            self.recover(role, p);
        }
    }

    fn node_dead(&mut self, role: Process, now_ns: u64) {
        let Some(seen) = self.newest else {
            return;
        };
        let t = &mut self.tracks[role.index()];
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
                    self.events.push(FaultEvent::NodeGone { role, since_tick });
                }
            }
            return;
        }
        let p = if role == Process::Plant {
            self.after(&seen)
        } else {
            Point {
                epoch: seen.epoch,
                tick: seen.tick,
                t_s: seen.t_s,
                publish_ns: Some(seen.publish_ns),
            }
        };
        self.open(role, p, How::DeadNode);
    }

    fn open(&mut self, role: Process, p: Point, how: How) {
        let t = &mut self.tracks[role.index()];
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
        self.events.push(FaultEvent::Lost {
            role,
            tick: p.tick,
            t_s: p.t_s,
            how,
        });
    }

    fn recover(&mut self, role: Process, p: Point) {
        let t = &mut self.tracks[role.index()];
        if !t.open {
            return;
        }
        t.open = false;
        t.node_dead = false;
        t.faults.recoveries += 1;
        if role == Process::Monitor {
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
        let same_epoch = role == Process::Monitor || p.epoch == e.lost_epoch;
        self.events.push(FaultEvent::Recovered {
            role,
            tick: p.tick,
            t_s: p.t_s,
            after_ticks: same_epoch.then(|| p.tick.saturating_sub(e.lost_tick)),
            outage_s: e.outage_s,
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use adrc_common::sample::Header;

    const EPOCH: u64 = 1_000;
    const MS: u64 = 1_000_000;

    fn detector() -> FaultDetector {
        FaultDetector::new(&Config::default())
    }

    /// Row k of `epoch`, its State published at k ms.
    fn row(epoch: u64, k: u64, has_torque: bool, flags: u32) -> RowObs {
        RowObs {
            epoch,
            tick: k,
            t_s: k as f64 * 1e-3,
            publish_ns: epoch + k * MS,
            has_torque,
            flags,
            law: has_torque.then_some(Law::Adrc),
            tick_lateness_ns: 0,
        }
    }

    fn good(epoch: u64, k: u64) -> RowObs {
        row(epoch, k, true, 0)
    }

    /// State(k) of `epoch`, published at `epoch` + k ms.
    fn state(epoch: u64, k: u64) -> State {
        State {
            header: Header {
                tick: k,
                epoch,
                publish_ns: epoch + k * MS,
                ..Header::default()
            },
            t_s: k as f64 * 1e-3,
            ..State::default()
        }
    }

    fn all_alive() -> Liveness {
        Liveness {
            plant: true,
            controller: true,
            observer: true,
            monitor: true,
            node_ids: [Some(1), Some(2), Some(3), Some(4)],
        }
    }

    /// Every role alive, `role` as a new node `id`.
    fn restarted(role: Process, id: NodeId) -> Liveness {
        let mut l = all_alive();
        l.node_ids[role.index()] = Some(id);
        l
    }

    fn episodes(d: &FaultDetector, role: Process) -> Vec<Episode> {
        d.faults(RunCounters::default()).role(role).episodes.clone()
    }

    fn ticks(e: &Episode) -> (u64, Option<u64>) {
        (e.lost_tick, e.recovered_tick)
    }

    /// The plant's side of a controller outage over `gap` (State(k+1) flags the miss).
    fn feed_controller_gap(d: &mut FaultDetector, ticks: std::ops::Range<u64>, gap: &[u64]) {
        for k in ticks {
            let missed_prev = k > 0 && gap.contains(&(k - 1));
            let f = if missed_prev {
                flags::DEADLINE_MISSED | flags::TORQUE_HELD
            } else {
                0
            };
            d.on_row(row(EPOCH, k, !gap.contains(&k), f));
        }
    }

    #[test]
    fn a_new_node_id_is_a_restart_even_between_readings() {
        let mut d = detector();
        d.on_state(&state(EPOCH, 0));
        d.on_liveness(all_alive(), 0);
        // The controller was killed and restarted within one reading: never seen dead.
        let mut l = all_alive();
        l.node_ids[Process::Controller.index()] = Some(99);
        d.on_liveness(l, 100 * MS);
        d.on_liveness(l, 200 * MS);
        // The observer was found dead, then alive again (the same id cannot come back).
        let mut dead = l;
        dead.observer = false;
        dead.node_ids[Process::Observer.index()] = None;
        d.on_liveness(dead, 300 * MS);
        let mut back = l;
        back.node_ids[Process::Observer.index()] = Some(100);
        d.on_liveness(back, 400 * MS);
        let f = d.faults(RunCounters::default());
        assert_eq!(f.controller.restarts, 1);
        assert_eq!(f.observer.restarts, 1);
        assert_eq!(f.plant.restarts, 0);
    }

    #[test]
    fn a_controller_gap_is_one_episode_with_the_right_ticks() {
        let mut d = detector();
        let gap: Vec<u64> = (3000..3412).collect();
        feed_controller_gap(&mut d, 0..4000, &gap);
        d.finish();
        let e = episodes(&d, Process::Controller);
        assert_eq!(e.len(), 1, "{e:?}");
        assert_eq!(ticks(&e[0]), (3000, Some(3412)));
        assert_eq!(e[0].how, How::Silent);
        assert_eq!(e[0].lost_t_s, 3.0);
        assert_eq!(e[0].recovered_t_s, Some(3.412));
        assert!((e[0].outage_s.unwrap() - 0.412).abs() < 1e-9);
        let f = d.faults(RunCounters::default());
        // Seen in the data only: a recovery; whether the process was restarted, only liveness
        // can tell.
        assert_eq!((f.controller.recoveries, f.controller.restarts), (1, 0));
        assert!(f.plant.episodes.is_empty() && f.observer.episodes.is_empty());
        let events: Vec<String> = d.take_events().iter().map(ToString::to_string).collect();
        assert_eq!(
            events,
            vec![
                "controller lost at tick 3000 (t=3.000s, silent)",
                "controller recovered at tick 3412 (t=3.412s) after 412 ticks",
            ]
        );
        assert!(d.lost().is_empty());
    }

    #[test]
    fn one_or_two_missed_ticks_are_no_episode() {
        let mut d = detector();
        // One and two ticks without torque, then two late torques (the plant flagged them).
        feed_controller_gap(&mut d, 0..100, &[10, 20, 21]);
        d.on_row(good(EPOCH, 100));
        d.on_row(row(EPOCH, 101, true, flags::DEADLINE_MISSED));
        d.on_row(row(EPOCH, 102, true, flags::DEADLINE_MISSED));
        for k in 103..110 {
            d.on_row(good(EPOCH, k));
        }
        d.finish();
        assert!(episodes(&d, Process::Controller).is_empty());
        assert!(d.take_events().is_empty());
    }

    #[test]
    fn torques_the_plant_got_too_late_are_a_loss() {
        let mut d = detector();
        // Torques 50..60 reach the monitor but not the plant in time: States 51..61 say so.
        for k in 0..100 {
            let f = if (51..61).contains(&k) {
                flags::DEADLINE_MISSED | flags::TORQUE_HELD
            } else {
                0
            };
            d.on_row(row(EPOCH, k, true, f));
        }
        d.finish();
        let e = episodes(&d, Process::Controller);
        assert_eq!(e.len(), 1);
        assert_eq!(ticks(&e[0]), (50, Some(60)));
    }

    #[test]
    fn a_controller_gap_still_open_at_the_end_is_not_recovered() {
        let mut d = detector();
        feed_controller_gap(&mut d, 0..50, &(40..50).collect::<Vec<_>>());
        d.finish();
        let e = episodes(&d, Process::Controller);
        assert_eq!(ticks(&e[0]), (40, None));
        assert_eq!(d.lost(), vec![(Process::Controller, 40)]);
        assert_eq!(d.faults(RunCounters::default()).controller.restarts, 0);
    }

    #[test]
    fn a_degraded_run_is_an_observer_loss() {
        let mut d = detector();
        for k in 0..6000 {
            let f = if (5000..5060).contains(&k) {
                flags::DEGRADED
            } else {
                0
            };
            // A tick without torque in the middle neither breaks nor extends the run.
            d.on_row(row(EPOCH, k, k != 5030, f));
        }
        // Short degraded runs (a late estimate) are not.
        d.on_row(row(EPOCH, 6000, true, flags::DEGRADED));
        d.on_row(row(EPOCH, 6001, true, flags::DEGRADED));
        d.on_row(good(EPOCH, 6002));
        d.finish();
        let e = episodes(&d, Process::Observer);
        assert_eq!(e.len(), 1, "{e:?}");
        assert_eq!(ticks(&e[0]), (5000, Some(5060)));
        assert_eq!(e[0].how, How::Silent);
        let f = d.faults(RunCounters::default());
        assert_eq!((f.observer.recoveries, f.observer.restarts), (1, 0));
        assert!(episodes(&d, Process::Controller).len() <= 1);
    }

    #[test]
    fn degraded_torques_of_the_other_law_or_after_a_controller_gap_are_no_observer_loss() {
        let mut d = detector();
        for k in 0..100 {
            let mut r = row(EPOCH, k, true, flags::DEGRADED);
            r.law = Some(Law::QuaternionPd);
            d.on_row(r);
        }
        assert!(episodes(&d, Process::Observer).is_empty());
        // Law (16): the controller was gone for ticks 200..300; the observer it feeds needs
        // ~40 ticks to be warm again once torques resume.
        let mut d = detector();
        for k in 0..400 {
            let has_torque = !(200..300).contains(&k);
            let f = if (300..341).contains(&k) || k == 0 {
                flags::DEGRADED
            } else {
                0
            };
            d.on_row(row(EPOCH, k, has_torque, f));
        }
        d.finish();
        assert!(episodes(&d, Process::Observer).is_empty());
        assert_eq!(
            ticks(&episodes(&d, Process::Controller)[0]),
            (200, Some(300))
        );
        // The same when the first torques back still carry a fresh enough old estimate and the
        // feedforward drops only a few ticks later (seen beside a CPU hog: 3 ticks later).
        let mut d = detector();
        for k in 0..400 {
            let has_torque = !(200..300).contains(&k);
            let f = if (303..341).contains(&k) {
                flags::DEGRADED
            } else {
                0
            };
            d.on_row(row(EPOCH, k, has_torque, f));
        }
        d.finish();
        assert!(episodes(&d, Process::Observer).is_empty());
        // ... unless it stays degraded for longer than a rejoining observer needs.
        let mut d = detector();
        let limit = rejoin_ticks(&Config::default());
        assert_eq!(limit, 2 * 40 + 20);
        for k in 0..600 {
            let has_torque = !(200..300).contains(&k);
            let f = if (300..500).contains(&k) {
                flags::DEGRADED
            } else {
                0
            };
            d.on_row(row(EPOCH, k, has_torque, f));
        }
        assert_eq!(ticks(&episodes(&d, Process::Observer)[0]), (300, Some(500)));
    }

    #[test]
    fn late_plant_ticks_are_left_unjudged_but_excuse_no_frozen_observer() {
        // A catch-up burst: five ticks 10–6 ms late, degraded while late, fresh from the first
        // tick on time: the late ticks are not judged, so no loss.
        let mut d = detector();
        for k in 0..3000 {
            let mut r = row(EPOCH, k, true, 0);
            if (2000..2005).contains(&k) {
                r.tick_lateness_ns = (2010 - k) * MS;
                r.flags = flags::DEGRADED;
            }
            d.on_row(r);
        }
        d.finish();
        assert!(episodes(&d, Process::Observer).is_empty());
        // An observer frozen from tick 1600 to 1830 while a CPU hog keeps the plant late on
        // most ticks: runs of late ticks between short degraded runs (as measured). A loss,
        // from the first degraded tick judged, to the first fresh one.
        let mut d = detector();
        for k in 0..3000 {
            let mut r = row(EPOCH, k, true, 0);
            let late = (k / 10) % 2 == 0 && (1590..1830).contains(&k);
            if late {
                r.tick_lateness_ns = 8 * MS;
            }
            if (1600..1830).contains(&k) {
                r.flags = flags::DEGRADED;
            }
            d.on_row(r);
        }
        d.finish();
        let e = episodes(&d, Process::Observer);
        assert_eq!(e.len(), 1, "{e:?}");
        assert_eq!(ticks(&e[0]), (1610, Some(1830)));
    }

    #[test]
    fn plant_silence_is_measured_from_the_state_publication() {
        let mut d = detector();
        for k in 0..=100 {
            d.on_state(&state(EPOCH, k));
            d.check_silence(EPOCH + k * MS + 2 * MS);
        }
        let last = EPOCH + 100 * MS;
        d.check_silence(last + PLANT_SILENCE_NS);
        assert!(episodes(&d, Process::Plant).is_empty());
        d.check_silence(last + PLANT_SILENCE_NS + 1);
        d.check_silence(last + 2 * PLANT_SILENCE_NS); // still the same loss
        let e = episodes(&d, Process::Plant);
        assert_eq!(e.len(), 1);
        assert_eq!(ticks(&e[0]), (101, None));
        assert_eq!((e[0].how, e[0].lost_t_s), (How::Silent, 0.101));
        assert_eq!(d.lost(), vec![(Process::Plant, 101)]);
        // SIGCONT after 300 ms: the same epoch goes on.
        let mut s = state(EPOCH, 101);
        s.header.publish_ns = last + 300 * MS;
        d.on_state(&s);
        let f = d.faults(RunCounters::default());
        assert_eq!(ticks(&f.plant.episodes[0]), (101, Some(101)));
        assert!((f.plant.episodes[0].outage_s.unwrap() - 0.3).abs() < 1e-9);
        assert_eq!(
            (f.plant.recoveries, f.plant.restarts),
            (1, 0),
            "a resumed plant is not a restarted one"
        );
        let events: Vec<String> = d.take_events().iter().map(ToString::to_string).collect();
        assert_eq!(
            events,
            vec![
                "plant lost at tick 101 (t=0.101s, silent)",
                "plant recovered at tick 101 (t=0.101s) after 0 ticks, 0.300 s without a State",
            ]
        );
    }

    #[test]
    fn no_plant_silence_after_the_end_of_the_run_or_in_lockstep() {
        let mut d = detector();
        let mut s = state(EPOCH, 10);
        s.header.flags = flags::END_OF_RUN;
        d.on_state(&s);
        d.check_silence(EPOCH + 10 * MS + 10 * PLANT_SILENCE_NS);
        assert!(episodes(&d, Process::Plant).is_empty());
        let mut c = Config::default();
        c.runtime.mode = Mode::Lockstep;
        let mut d = FaultDetector::new(&c);
        d.on_state(&state(EPOCH, 0));
        d.check_silence(EPOCH + 10 * PLANT_SILENCE_NS);
        assert!(episodes(&d, Process::Plant).is_empty());
        // Nothing seen yet: nothing lost.
        let mut d = detector();
        d.check_silence(u64::MAX);
        assert!(episodes(&d, Process::Plant).is_empty());
    }

    #[test]
    fn a_new_epoch_recovers_the_plant_and_counts_a_restart() {
        let mut d = detector();
        d.on_liveness(all_alive(), 0);
        for k in 0..50 {
            d.on_state(&state(EPOCH, k));
        }
        let last = EPOCH + 49 * MS;
        d.check_silence(last + 60 * MS);
        // Killed: liveness finds the node dead, the loss becomes dead-node.
        d.on_liveness(
            Liveness {
                plant: false,
                ..all_alive()
            },
            last + 100 * MS,
        );
        let new = EPOCH + 10_000 * MS;
        d.on_liveness(all_alive(), new - MS);
        assert_eq!(d.lost(), vec![(Process::Plant, 50)]);
        d.on_state(&state(new, 0));
        let f = d.faults(RunCounters::default());
        assert_eq!(f.plant.episodes.len(), 1);
        let e = f.plant.episodes[0];
        assert_eq!(ticks(&e), (50, Some(0)));
        assert_eq!((e.how, e.recovered_t_s), (How::DeadNode, Some(0.0)));
        assert_eq!(f.plant.restarts, 1);
        let events: Vec<String> = d.take_events().iter().map(ToString::to_string).collect();
        assert_eq!(events.len(), 3, "{events:?}");
        assert_eq!(events[1], "plant node is gone (lost since tick 50)");
        assert!(events[2].starts_with("plant recovered at tick 0 (t=0.000s) on a new plant epoch"));
        // A restart faster than the silence threshold: a loss and a recovery at once.
        let newer = new + 10_000 * MS;
        d.on_state(&state(new, 1));
        d.on_state(&state(newer, 0));
        let f = d.faults(RunCounters::default());
        assert_eq!(f.plant.episodes.len(), 2);
        assert_eq!(ticks(&f.plant.episodes[1]), (2, Some(0)));
        assert_eq!(f.plant.restarts, 2);
        assert!(d.lost().is_empty());
    }

    #[test]
    fn liveness_dead_then_alive() {
        let mut d = detector();
        d.on_liveness(all_alive(), 0);
        for k in 0..=1000 {
            d.on_state(&state(EPOCH, k));
        }
        for k in 0..990 {
            d.on_row(good(EPOCH, k));
        }
        let dead = Liveness {
            controller: false,
            ..all_alive()
        };
        d.on_liveness(dead, EPOCH + 1000 * MS);
        assert_eq!(d.lost(), vec![(Process::Controller, 1000)]);
        // Rows of ticks answered before the kill prove nothing.
        for k in 990..1001 {
            d.on_row(good(EPOCH, k));
        }
        assert_eq!(d.lost(), vec![(Process::Controller, 1000)]);
        d.on_liveness(dead, EPOCH + 1100 * MS); // still dead: nothing new
                                                // The restarted node is alive before it answers: still lost.
        d.on_liveness(all_alive(), EPOCH + 1400 * MS);
        feed_controller_gap(&mut d, 1001..1600, &(1001..1500).collect::<Vec<_>>());
        d.finish();
        let e = episodes(&d, Process::Controller);
        assert_eq!(e.len(), 1, "{e:?}");
        assert_eq!(ticks(&e[0]), (1000, Some(1500)));
        assert_eq!(e[0].how, How::DeadNode);
        assert_eq!(d.faults(RunCounters::default()).controller.restarts, 1);

        // Answering already when liveness sees the node again: recovered where it answered.
        let mut d = detector();
        d.on_liveness(all_alive(), 0);
        d.on_state(&state(EPOCH, 100));
        d.on_liveness(dead, EPOCH + 100 * MS);
        feed_controller_gap(&mut d, 100..200, &(100..150).collect::<Vec<_>>());
        assert_eq!(d.lost(), vec![(Process::Controller, 100)]);
        d.on_liveness(all_alive(), EPOCH + 200 * MS);
        assert_eq!(
            ticks(&episodes(&d, Process::Controller)[0]),
            (100, Some(150))
        );

        // The data knew earlier: the loss moves back to the first tick without torque.
        let mut d = detector();
        d.on_liveness(all_alive(), 0);
        d.on_state(&state(EPOCH, 103));
        feed_controller_gap(&mut d, 0..101, &[100]);
        d.on_liveness(dead, EPOCH + 103 * MS);
        feed_controller_gap(&mut d, 101..110, &(100..110).collect::<Vec<_>>());
        assert_eq!(d.lost(), vec![(Process::Controller, 100)]);
    }

    #[test]
    fn liveness_alone_tells_an_observer_the_data_cannot() {
        let mut d = detector();
        d.on_liveness(all_alive(), 0);
        let mut r = good(EPOCH, 0);
        r.law = Some(Law::QuaternionPd);
        d.on_row(r);
        d.on_state(&state(EPOCH, 10));
        let dead = Liveness {
            observer: false,
            ..all_alive()
        };
        d.on_liveness(dead, EPOCH + 10 * MS);
        d.on_state(&state(EPOCH, 500));
        d.on_liveness(all_alive(), EPOCH + 500 * MS);
        let e = episodes(&d, Process::Observer);
        assert_eq!(e.len(), 1);
        assert_eq!(ticks(&e[0]), (10, Some(500)));
        assert_eq!(e[0].how, How::DeadNode);
        assert!((e[0].outage_s.unwrap() - 0.49).abs() < 1e-9);
    }

    #[test]
    fn a_silent_role_found_dead_becomes_dead_node() {
        let mut d = detector();
        d.on_liveness(all_alive(), 0);
        d.on_state(&state(EPOCH, 20));
        feed_controller_gap(&mut d, 0..20, &(10..20).collect::<Vec<_>>());
        assert_eq!(episodes(&d, Process::Controller)[0].how, How::Silent);
        d.on_liveness(
            Liveness {
                controller: false,
                ..all_alive()
            },
            EPOCH + 20 * MS,
        );
        let e = episodes(&d, Process::Controller);
        assert_eq!((e.len(), e[0].how, e[0].lost_tick), (1, How::DeadNode, 10));
        let events = d.take_events();
        assert_eq!(
            events.last().unwrap().to_string(),
            "controller node is gone (lost since tick 10)"
        );
        // A frozen process keeps its node: it stays silent.
        let mut d = detector();
        feed_controller_gap(&mut d, 0..20, &(10..20).collect::<Vec<_>>());
        d.on_liveness(all_alive(), EPOCH + 20 * MS);
        assert_eq!(episodes(&d, Process::Controller)[0].how, How::Silent);
    }

    #[test]
    fn nodes_never_seen_or_ending_with_the_run_are_not_lost() {
        let mut d = detector();
        let none = Liveness::default();
        d.on_liveness(none, 0); // before anything started
        d.on_state(&state(EPOCH, 0));
        // The observer of a quaternion-pd run never starts.
        let no_observer = Liveness {
            observer: false,
            ..all_alive()
        };
        d.on_liveness(no_observer, EPOCH);
        assert!(d.lost().is_empty());
        d.on_liveness(all_alive(), EPOCH + MS);
        let mut s = state(EPOCH, 10_000);
        s.header.flags = flags::END_OF_RUN;
        d.on_state(&s);
        d.on_liveness(none, EPOCH + 10_001 * MS);
        d.check_silence(EPOCH + 20_000 * MS);
        let f = d.faults(RunCounters::default());
        assert!(Process::ALL.iter().all(|&r| f.role(r).episodes.is_empty()));
    }

    #[test]
    fn a_restarted_monitor_records_its_own_gap() {
        let mut d = detector();
        d.monitor_restarted(4999, 4.999);
        assert_eq!(d.lost(), vec![(Process::Monitor, 5000)]);
        for k in 5300..5310 {
            d.on_row(good(EPOCH, k));
        }
        let f = d.faults(RunCounters::default());
        assert_eq!(f.monitor.episodes.len(), 1);
        let e = f.monitor.episodes[0];
        assert_eq!(ticks(&e), (5000, Some(5300)));
        assert!((e.lost_t_s - 5.0).abs() < 1e-12);
        assert_eq!(
            (e.how, e.outage_s, e.recovered_t_s),
            (How::DeadNode, None, Some(5.3))
        );
        assert_eq!(f.monitor.restarts, 1);
        let events: Vec<String> = d.take_events().iter().map(ToString::to_string).collect();
        assert_eq!(
            events[1],
            "monitor recovered at tick 5300 (t=5.300s) after 300 ticks"
        );
    }

    /// The record a monitor leaves, through the JSON file, into the monitor after it; the
    /// logs end at tick `last`.
    fn continued(d: &FaultDetector, last: u64) -> FaultDetector {
        let json = serde_json::to_string(&d.record()).unwrap();
        let mut next = detector();
        next.restore(
            &serde_json::from_str(&json).unwrap(),
            Some((last, last as f64 * 1e-3)),
        );
        next
    }

    #[test]
    fn a_continuing_monitor_keeps_the_earlier_episodes_and_adds_its_own() {
        let mut d = detector();
        feed_controller_gap(&mut d, 0..40, &(10..20).collect::<Vec<_>>());
        d.on_liveness(all_alive(), 0);
        d.on_liveness(restarted(Process::Controller, 9), 0);
        let before = d.faults(RunCounters::default());
        assert_eq!(before.controller.restarts, 1);
        // As summary.json shows them.
        let json = |f: &RoleFaults| serde_json::to_value(f).unwrap();

        let mut next = continued(&d, 39);
        let same = next.faults(RunCounters::default());
        for r in Process::ALL {
            assert_eq!(json(same.role(r)), json(before.role(r)), "{r}");
        }
        next.monitor_restarted(39, 0.039);
        for k in 300..310 {
            next.on_row(good(EPOCH, k));
        }
        let f = next.faults(RunCounters::default());
        assert_eq!(
            json(&f.controller),
            json(&before.controller),
            "the earlier episode, as it was"
        );
        assert_eq!(ticks(&f.monitor.episodes[0]), (40, Some(300)));
        // A third monitor continues both.
        let mut third = continued(&next, 309);
        third.monitor_restarted(309, 0.309);
        third.on_row(good(EPOCH, 500));
        let f = third.faults(RunCounters::default());
        let gaps: Vec<_> = f.monitor.episodes.iter().map(ticks).collect();
        assert_eq!(gaps, vec![(40, Some(300)), (310, Some(500))]);
        assert_eq!((f.monitor.restarts, f.controller.restarts), (2, 1));
    }

    #[test]
    fn a_loss_left_open_is_closed_by_the_next_monitors_data() {
        let mut d = detector();
        // The controller stops answering at tick 10; the monitor dies at 20.
        feed_controller_gap(&mut d, 0..20, &(10..20).collect::<Vec<_>>());
        assert_eq!(d.lost(), vec![(Process::Controller, 10)]);
        let mut next = continued(&d, 19);
        assert_eq!(next.lost(), vec![(Process::Controller, 10)]);
        next.monitor_restarted(19, 0.019);
        feed_controller_gap(&mut next, 200..205, &[]);
        let f = next.faults(RunCounters::default());
        assert_eq!(ticks(&f.controller.episodes[0]), (10, Some(200)));
        assert_eq!(f.controller.recoveries, 1);
        // The outage is measured from the loss the earlier monitor saw.
        let outage = f.controller.episodes[0].outage_s.unwrap();
        assert!((outage - 0.19).abs() < 1e-9, "{outage}");
        assert!(next.lost().is_empty());
    }

    #[test]
    fn a_process_restarted_while_no_monitor_watched_is_a_restart() {
        let mut d = detector();
        d.on_state(&state(EPOCH, 0));
        d.on_liveness(all_alive(), 0);
        // The controller came back as another node while no monitor ran; the rest did not.
        let mut next = continued(&d, 0);
        next.on_liveness(restarted(Process::Controller, 9), 0);
        let f = next.faults(RunCounters::default());
        let restarts: Vec<u64> = Process::ALL.iter().map(|&r| f.role(r).restarts).collect();
        assert_eq!(restarts, vec![0, 1, 0, 0]);
    }

    #[test]
    fn a_restart_seen_half_by_each_monitor_counts_once() {
        // The first monitor sees the plant's new node, the next one its new epoch.
        let mut d = detector();
        d.on_state(&state(EPOCH, 0));
        d.on_liveness(all_alive(), 0);
        d.on_liveness(restarted(Process::Plant, 7), 0);
        let mut next = continued(&d, 0);
        next.on_state(&state(EPOCH + 5, 0));
        assert_eq!(next.faults(RunCounters::default()).plant.restarts, 1);
    }

    #[test]
    fn a_monitor_restarted_twice_without_recording_is_one_gap_and_two_restarts() {
        let mut d = detector();
        d.monitor_restarted(99, 0.099);
        let mut next = continued(&d, 99);
        next.monitor_restarted(99, 0.099);
        next.on_row(good(EPOCH, 400));
        let f = next.faults(RunCounters::default());
        let gaps: Vec<_> = f.monitor.episodes.iter().map(ticks).collect();
        assert_eq!(gaps, vec![(100, Some(400))]);
        assert_eq!((f.monitor.restarts, f.monitor.recoveries), (2, 1));
    }

    #[test]
    fn a_dead_node_left_open_closes_when_the_next_monitor_sees_it_alive() {
        // Under law (17) only liveness tells the observer's state.
        let pd = |k| RowObs {
            law: Some(Law::QuaternionPd),
            ..good(EPOCH, k)
        };
        let mut d = detector();
        d.on_liveness(all_alive(), 0);
        d.on_row(pd(0));
        d.on_state(&state(EPOCH, 10));
        d.on_liveness(
            Liveness {
                observer: false,
                ..all_alive()
            },
            EPOCH + 10 * MS,
        );
        let mut next = continued(&d, 10);
        assert_eq!(next.lost(), vec![(Process::Observer, 10)]);
        next.on_row(pd(200));
        next.on_state(&state(EPOCH, 200));
        next.on_liveness(restarted(Process::Observer, 8), EPOCH + 200 * MS);
        let f = next.faults(RunCounters::default());
        assert_eq!(ticks(&f.observer.episodes[0]), (10, Some(200)));
        assert_eq!((f.observer.recoveries, f.observer.restarts), (1, 1));
        assert!(next.lost().is_empty());
    }

    #[test]
    fn a_role_the_monitor_before_saw_alive_is_lost_when_its_node_goes() {
        let mut d = detector();
        d.on_state(&state(EPOCH, 10));
        d.on_liveness(all_alive(), 0);
        let mut next = continued(&d, 10);
        next.on_state(&state(EPOCH, 11));
        next.on_liveness(
            Liveness {
                controller: false,
                ..all_alive()
            },
            EPOCH + 11 * MS,
        );
        assert_eq!(next.lost(), vec![(Process::Controller, 11)]);
    }

    #[test]
    fn a_plant_restarted_while_no_monitor_watched_is_a_restart() {
        let mut d = detector();
        for k in 0..5 {
            d.on_state(&state(EPOCH, k));
        }
        let mut next = continued(&d, 4);
        next.on_state(&state(EPOCH + 7, 0));
        let f = next.faults(RunCounters::default());
        assert_eq!(f.plant.restarts, 1);
        let e = f.plant.episodes[0];
        assert_eq!((ticks(&e), e.outage_s), ((5, Some(0)), None));
        // The same epoch going on is no restart.
        let mut same = continued(&d, 4);
        same.on_state(&state(EPOCH, 300));
        assert!(same
            .faults(RunCounters::default())
            .plant
            .episodes
            .is_empty());
    }

    #[test]
    fn faults_json_has_the_documented_shape() {
        let mut d = detector();
        feed_controller_gap(&mut d, 0..20, &(10..20).collect::<Vec<_>>());
        let f = d.faults(RunCounters {
            deadline_misses: 9,
            failsafe_ticks: 1,
            degraded_ticks: 2,
            ticks_without_torque: 10,
        });
        let v = serde_json::to_value(&f).unwrap();
        for role in ["plant", "controller", "observer", "monitor"] {
            assert!(v[role]["episodes"].is_array(), "{role}");
            assert!(v[role]["restarts"].is_u64(), "{role}");
        }
        let e = &v["controller"]["episodes"][0];
        assert_eq!(e["lost_tick"], 10);
        assert_eq!(e["lost_t_s"], 0.01);
        assert!(e["recovered_tick"].is_null() && e["recovered_t_s"].is_null());
        assert_eq!(e["how"], "silent");
        assert_eq!(e.as_object().unwrap().len(), 6, "{e}");
        assert_eq!(v["deadline_misses"], 9);
        assert_eq!(v["ticks_without_torque"], 10);
        let back: Faults = serde_json::from_value(v).unwrap();
        assert_eq!(back.controller.episodes[0].how, How::Silent);
        assert_eq!(serde_json::to_value(How::DeadNode).unwrap(), "dead-node");
    }
}
