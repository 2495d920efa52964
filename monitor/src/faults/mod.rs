//! Loss and recovery of the loop's processes, as the monitor sees them (docs/design.md, Faults): the
//! `faults` object of `summary.json`, and the live events and status.
//!
//! Pure logic, no IPC and no clock: [`FaultDetector`] is fed the accepted `State`s as they
//! arrive, the rows as the recorder decides them (in tick order), the wall time now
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
//! * **monitor**: a monitor that continues an existing run log records one episode, lost at
//!   the log's last tick + 1, recovered at the first tick it records.
//!
//! `restarts` counts the recoveries (for the plant this includes every new epoch).
//!
//! **Hot standby** (a run whose samples show a replica B, or whose liveness readings a standby
//! node): each replica of the controller and the observer ([`ReplicaId`]: `controller-a`,
//! `controller-b`, `observer-a`, `observer-b`) has episodes of its own, decided from its own
//! samples ([`FaultDetector::on_replica_sample`]: the recorder says which were valid, i.e.
//! finite and accepted or the other replica's copy of a tick recorded, and which were
//! rejected as non-finite):
//! * a replica is lost at the first tick of a run of at least [`LOSS_RUN_TICKS`] ticks without
//!   a valid sample of its own, `how` = `corrupt` when every tick of that run had a sample of
//!   it rejected as non-finite, `dead-node` when liveness found its node gone, else `silent`;
//!   recovered at its first tick with a valid sample again (after its node is seen alive
//!   again, if it was found dead);
//! * the ticks are the rows' ticks; a tick is judged once it is settled: the replica's sample
//!   for it came, or one for a later tick (a publisher's samples arrive in order), or the
//!   recording is [`REPLICA_LAG_TICKS`] rows past it (a replica that far behind is out of sync
//!   for its consumer anyway); what is unsettled when the recording or the plant's run ends
//!   stays unjudged, so a standby a few ticks behind then is not lost;
//! * an observer replica is not judged on a tick whose predecessor has no torque (it had
//!   nothing to turn into that tick's estimate), nor on a plant run's tick 0 (no estimate is
//!   for it); a replica is judged only from its first valid sample on;
//! * its node found dead is a loss at the newest tick (`dead-node`), as for a role.
//!
//! With a standby the role-level episodes mean the loop lost the service: the data rules above
//! are unchanged (the rows show whichever replica served), and liveness loses the controller
//! or the observer only when the nodes of all its replicas are dead; its `restarts` are its
//! replicas'.
//!
//! The parts: the detector applying these rules ([`FaultDetector`]: its state and the rules
//! of the States and rows in `detector.rs`, the episodes they open and close in `track.rs`, the
//! replicas in `replicas.rs`, silence and liveness in `liveness.rs`, the handover in
//! `restore.rs`); what it reports, the `faults` object of `summary.json` ([`Faults`],
//! [`Episode`], `episodes.rs`); the lines printed as it happens ([`FaultEvent`], `events.rs`);
//! and what a monitor hands the one continuing its run ([`FaultRecord`], `record.rs`).

use std::fmt;

use adrc_common::config::{Config, Law};
use adrc_common::flags;
use adrc_common::replica::{Replica, LATE_COPY_TICKS};

mod detector;
mod episodes;
mod events;
mod liveness;
mod record;
mod replicas;
mod restore;
#[cfg(test)]
mod tests;
mod track;

pub use detector::FaultDetector;
pub use episodes::{Episode, Faults, How, ReplicaFaults, RoleFaults, RunCounters};
pub use events::FaultEvent;
pub use record::{FaultRecord, ReplicaRecords, RoleRecord};

/// Consecutive missed (controller) or degraded (observer) ticks that make a loss.
pub const LOSS_RUN_TICKS: u64 = 3;
/// A plant that woke this many periods late on a tick is catching up: after a delay of up to
/// `runtime.catch_up_ticks` it runs the ticks it owes back to back, after a longer one (a
/// freeze) it restarts its schedule at the late tick; either way the observer's estimate for
/// that tick may come late, which says nothing about the observer.
pub const CATCH_UP_TICKS: u64 = 5;
/// Rows after which a tick a replica has sent nothing for is judged missing (see the module
/// documentation): the window in which its consumers still compare a late copy
/// ([`LATE_COPY_TICKS`]).
pub const REPLICA_LAG_TICKS: u64 = LATE_COPY_TICKS as u64;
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

/// One replica of the controller or the observer (hot standby).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct ReplicaId {
    /// [`Process::Controller`] or [`Process::Observer`].
    pub role: Process,
    /// Which of its replicas.
    pub replica: Replica,
}

impl ReplicaId {
    /// Every replica, in the order of `summary.json`.
    pub const ALL: [ReplicaId; 4] = [
        ReplicaId::new(Process::Controller, Replica::A),
        ReplicaId::new(Process::Controller, Replica::B),
        ReplicaId::new(Process::Observer, Replica::A),
        ReplicaId::new(Process::Observer, Replica::B),
    ];

    /// Replica `replica` of `role` (the controller or the observer).
    #[must_use]
    pub const fn new(role: Process, replica: Replica) -> ReplicaId {
        ReplicaId { role, replica }
    }

    /// Its name, e.g. `controller-a`.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match (self.role, self.replica) {
            (Process::Observer, Replica::A) => "observer-a",
            (Process::Observer, Replica::B) => "observer-b",
            (_, Replica::A) => "controller-a",
            (_, Replica::B) => "controller-b",
        }
    }

    const fn index(self) -> usize {
        let role = match self.role {
            Process::Observer => 2,
            _ => 0,
        };
        role + self.replica.index()
    }
}

impl fmt::Display for ReplicaId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// What a fault episode is about: a role, or one replica of a role with a standby.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Subject {
    /// A role: the loop lost (or regained) its service.
    Role(Process),
    /// One replica of the controller or the observer.
    Replica(ReplicaId),
}

impl fmt::Display for Subject {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Subject::Role(r) => r.fmt(f),
            Subject::Replica(r) => r.fmt(f),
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
