//! The plant's silence and the liveness readings: losses and recoveries decided from wall
//! time and from which nodes are alive, not from the data (the module documentation's
//! `PLANT_SILENCE_NS` and liveness rules).

use adrc_common::config::Law;
use adrc_ipc::service::{Liveness, NodeId};
use adrc_ipc::Role;

use super::detector::FaultDetector;
use super::track::Point;
use super::{FaultEvent, How, Process, ReplicaId, Subject};

impl FaultDetector {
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

    /// Whether the data can tell this role's (or replica's) recovery (else liveness does).
    pub(super) fn data_covered(&self, who: Subject) -> bool {
        match who {
            Subject::Role(Process::Plant | Process::Controller) | Subject::Replica(_) => true,
            Subject::Role(Process::Observer) => self.law == Law::Adrc,
            Subject::Role(Process::Monitor) => false,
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
}
