//! What the fault detector reports: the `faults` object of `summary.json`, each role's
//! episodes (loss and recovery) and counts.

use serde::{Deserialize, Serialize};

use super::{Process, ReplicaId};

/// How a loss was seen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum How {
    /// The role's iceoryx2 node was found dead (or the plant came back with a new epoch).
    DeadNode,
    /// The node is alive but the data stopped (frozen, too slow).
    Silent,
    /// A replica's samples came but were rejected as non-finite (NaN/Inf: a replica that
    /// computes garbage); hot standby only.
    Corrupt,
}

impl How {
    /// The name written to `summary.json`.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            How::DeadNode => "dead-node",
            How::Silent => "silent",
            How::Corrupt => "corrupt",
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
    /// `dead-node`, `silent` or (a replica) `corrupt`.
    pub how: How,
    /// Wall time between the publication of the State of `lost_tick` (plant: of the last
    /// State before the loss) and that of `recovered_tick`, s; `null` when unknown.
    pub outage_s: Option<f64>,
    #[serde(skip)]
    pub(super) lost_epoch: u64,
    #[serde(skip)]
    pub(super) lost_ns: Option<u64>,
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
    /// Runs with a hot standby: the episodes of each replica of the controller and the
    /// observer (the roles' episodes above are then the loop losing the service).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub replicas: Option<ReplicaFaults>,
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

/// The episodes of each replica, `faults.replicas` of `summary.json` (hot standby).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ReplicaFaults {
    /// Controller replica A (`controller`).
    #[serde(rename = "controller-a")]
    pub controller_a: RoleFaults,
    /// Controller replica B (`controller-b`, the standby).
    #[serde(rename = "controller-b")]
    pub controller_b: RoleFaults,
    /// Observer replica A (`observer`).
    #[serde(rename = "observer-a")]
    pub observer_a: RoleFaults,
    /// Observer replica B (`observer-b`, the standby).
    #[serde(rename = "observer-b")]
    pub observer_b: RoleFaults,
}

impl ReplicaFaults {
    /// The episodes of `replica`.
    #[must_use]
    pub fn replica(&self, replica: ReplicaId) -> &RoleFaults {
        match replica.index() {
            0 => &self.controller_a,
            1 => &self.controller_b,
            2 => &self.observer_a,
            _ => &self.observer_b,
        }
    }

    /// From the four, in the order of [`ReplicaId::ALL`].
    #[must_use]
    pub fn from_array(
        [controller_a, controller_b, observer_a, observer_b]: [RoleFaults; 4],
    ) -> Self {
        ReplicaFaults {
            controller_a,
            controller_b,
            observer_a,
            observer_b,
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
