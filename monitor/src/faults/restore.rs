//! The handover between monitors: what a detector hands the monitor continuing its run
//! ([`FaultRecord`]) and how that one takes it over. Apart from the rules because it only
//! copies their state across a monitor restart.

use super::detector::{FaultDetector, Seen};
use super::track::Track;
use super::{FaultRecord, How, Process, ReplicaId, ReplicaRecords, RoleRecord};

impl Track {
    /// Takes over a [`RoleRecord`] of the monitor before ([`FaultDetector::restore`]).
    pub(super) fn restore(&mut self, r: &RoleRecord) {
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
    pub(super) fn record(&self) -> RoleRecord {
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
}

impl FaultDetector {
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
}
