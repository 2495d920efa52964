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
