//! What a monitor hands the one that continues its run, of the faults: the record in
//! `monitor-state.json` ([`crate::handover`]), written by
//! [`FaultDetector::record`](super::FaultDetector::record) and read by
//! [`FaultDetector::restore`](super::FaultDetector::restore).

use adrc_ipc::service::NodeId;
use serde::{Deserialize, Serialize};

use super::RoleFaults;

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
    /// Runs with a hot standby: each replica's record (absent in files of runs without one,
    /// and in those written before replicas had episodes).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub replicas: Option<ReplicaRecords>,
}

/// Each replica's [`RoleRecord`] (hot standby), in the names of `summary.json`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ReplicaRecords {
    /// `controller-a`.
    #[serde(rename = "controller-a")]
    pub controller_a: RoleRecord,
    /// `controller-b`.
    #[serde(rename = "controller-b")]
    pub controller_b: RoleRecord,
    /// `observer-a`.
    #[serde(rename = "observer-a")]
    pub observer_a: RoleRecord,
    /// `observer-b`.
    #[serde(rename = "observer-b")]
    pub observer_b: RoleRecord,
}

impl ReplicaRecords {
    /// The four, in the order of [`super::ReplicaId::ALL`].
    #[must_use]
    pub fn to_array(&self) -> [&RoleRecord; 4] {
        [
            &self.controller_a,
            &self.controller_b,
            &self.observer_a,
            &self.observer_b,
        ]
    }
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
