//! Hot standby: each replica's own episodes, and the roles' episodes as the service.

use super::*;
use adrc_common::replica::Replica;

const CTL_A: ReplicaId = ReplicaId::new(Process::Controller, Replica::A);
const CTL_B: ReplicaId = ReplicaId::new(Process::Controller, Replica::B);
const OBS_A: ReplicaId = ReplicaId::new(Process::Observer, Replica::A);
const OBS_B: ReplicaId = ReplicaId::new(Process::Observer, Replica::B);

fn standby_detector() -> FaultDetector {
    let mut d = detector();
    d.standby_seen();
    d
}

/// Rows `ticks` (each with its torque), every replica's sample of each tick first as
/// `sample(replica, k)` says: `Some(true)` valid, `Some(false)` rejected as non-finite, `None`
/// none. An observer replica's Estimate(k) answers Torque(k − 1): none is for tick 0.
fn feed(
    d: &mut FaultDetector,
    ticks: std::ops::Range<u64>,
    sample: impl Fn(ReplicaId, u64) -> Option<bool>,
) {
    for k in ticks {
        d.on_state(&state(EPOCH, k));
        for id in ReplicaId::ALL {
            if id.role == Process::Observer && k == 0 {
                continue;
            }
            if let Some(valid) = sample(id, k) {
                d.on_replica_sample(id, EPOCH, k, valid);
            }
        }
        d.on_row(good(EPOCH, k));
    }
}

fn replica_episodes(d: &FaultDetector, id: ReplicaId) -> Vec<Episode> {
    d.faults(RunCounters::default())
        .replicas
        .expect("a standby run has replicas")
        .replica(id)
        .episodes
        .clone()
}

fn events(d: &mut FaultDetector) -> Vec<String> {
    d.take_events().iter().map(ToString::to_string).collect()
}

fn standby_alive() -> Liveness {
    Liveness {
        standby: [true, true],
        standby_node_ids: [Some(5), Some(6)],
        ..all_alive()
    }
}

#[test]
fn a_corrupt_replica_is_lost_at_its_first_rejected_tick_and_the_role_is_not() {
    let mut d = standby_detector();
    feed(&mut d, 0..200, |id, k| Some(id != CTL_A || k < 50));
    d.finish();
    let e = replica_episodes(&d, CTL_A);
    assert_eq!(e.len(), 1, "{e:?}");
    assert_eq!((ticks(&e[0]), e[0].how), ((50, None), How::Corrupt));
    assert_eq!(e[0].lost_t_s, 0.05);
    for id in [CTL_B, OBS_A, OBS_B] {
        assert!(replica_episodes(&d, id).is_empty(), "{id}");
    }
    let f = d.faults(RunCounters::default());
    assert!(
        f.controller.episodes.is_empty(),
        "B served: the loop had its torque"
    );
    assert_eq!(
        events(&mut d),
        vec!["controller-a lost at tick 50 (t=0.050s, corrupt)"]
    );
    assert_eq!(d.lost_replicas(), vec![(CTL_A, 50)]);
    assert!(d.lost().is_empty());
    let v = serde_json::to_value(&f).unwrap();
    assert_eq!(
        v["replicas"]["controller-a"]["episodes"][0]["how"],
        "corrupt"
    );
    assert_eq!(v["replicas"]["observer-b"]["restarts"], 0);
}

#[test]
fn corrupt_only_when_every_tick_of_the_run_was_rejected() {
    let mut d = standby_detector();
    // One rejected sample, then none: the replica went quiet, not corrupt.
    feed(&mut d, 0..100, |id, k| match (id, k) {
        (CTL_B, 40) => Some(false),
        (CTL_B, 41..=60) => None,
        _ => Some(true),
    });
    let e = replica_episodes(&d, CTL_B);
    assert_eq!(e.len(), 1, "{e:?}");
    assert_eq!((ticks(&e[0]), e[0].how), ((40, Some(61)), How::Silent));
    // A corrupt run of two is no loss.
    let mut d = standby_detector();
    feed(&mut d, 0..100, |id, k| {
        Some(id != OBS_A || !(20..22).contains(&k))
    });
    assert!(replica_episodes(&d, OBS_A).is_empty());
}

#[test]
fn a_silent_replica_is_judged_when_it_speaks_again_or_a_lag_later() {
    let mut d = standby_detector();
    // B says nothing for ticks 100..150: its sample of 150 settles them at once.
    feed(&mut d, 0..300, |id, k| {
        Some(true).filter(|_| id != CTL_B || !(100..150).contains(&k))
    });
    assert_eq!(
        replica_episodes(&d, CTL_B)
            .iter()
            .map(|e| (ticks(e), e.how))
            .collect::<Vec<_>>(),
        vec![((100, Some(150)), How::Silent)]
    );
    assert_eq!(
        events(&mut d),
        vec![
            "controller-b lost at tick 100 (t=0.100s, silent)",
            "controller-b recovered at tick 150 (t=0.150s) after 50 ticks",
        ]
    );
    // From tick 300 on it says nothing at all: lost once the rows are REPLICA_LAG_TICKS past
    // the third missing tick, at the first.
    let quiet_from = 300;
    let third_judged = quiet_from + 2 + REPLICA_LAG_TICKS;
    feed(&mut d, 300..third_judged, |id, k| {
        Some(true).filter(|_| id != CTL_B || k < quiet_from)
    });
    assert!(d.lost_replicas().is_empty(), "not settled yet");
    feed(&mut d, third_judged..third_judged + 1, |id, _| {
        Some(true).filter(|_| id != CTL_B)
    });
    assert_eq!(d.lost_replicas(), vec![(CTL_B, quiet_from)]);
}

#[test]
fn a_replica_behind_within_the_lag_or_at_the_end_is_not_lost() {
    let mut d = standby_detector();
    // B's samples come 10 ticks late throughout, and the recording ends before its last 10.
    for k in 0..500 {
        d.on_state(&state(EPOCH, k));
        for id in [CTL_A, OBS_A] {
            if id == CTL_A || k > 0 {
                d.on_replica_sample(id, EPOCH, k, true);
            }
        }
        if let Some(late) = k.checked_sub(10) {
            d.on_replica_sample(CTL_B, EPOCH, late, true);
            if late > 0 {
                d.on_replica_sample(OBS_B, EPOCH, late, true);
            }
        }
        d.on_row(good(EPOCH, k));
    }
    d.finish();
    for id in ReplicaId::ALL {
        assert!(replica_episodes(&d, id).is_empty(), "{id}");
    }
}

#[test]
fn a_replica_behind_when_the_plant_restarts_is_not_lost() {
    let mut d = standby_detector();
    // b's samples come 10 ticks late; the plant's run ends at tick 99 (b never sends its
    // last 10) and a new one starts, where b keeps up.
    for k in 0..100 {
        d.on_state(&state(EPOCH, k));
        d.on_replica_sample(CTL_A, EPOCH, k, true);
        if let Some(late) = k.checked_sub(10) {
            d.on_replica_sample(CTL_B, EPOCH, late, true);
        }
        d.on_row(good(EPOCH, k));
    }
    let next = EPOCH + 1_000 * MS;
    for k in 0..100 {
        d.on_state(&state(next, k));
        for id in [CTL_A, CTL_B] {
            d.on_replica_sample(id, next, k, true);
        }
        d.on_row(good(next, k));
    }
    assert!(replica_episodes(&d, CTL_B).is_empty());
    // One that went quiet more than REPLICA_LAG_TICKS before the plant's run ended is lost,
    // and recovered at its first sample of the new run.
    let mut d = standby_detector();
    feed(&mut d, 0..100, |id, k| Some(id != CTL_B || k < 20));
    for k in 0..10 {
        d.on_state(&state(next, k));
        for id in [CTL_A, CTL_B] {
            d.on_replica_sample(id, next, k, true);
        }
        d.on_row(good(next, k));
    }
    let e = replica_episodes(&d, CTL_B);
    assert_eq!(e.iter().map(ticks).collect::<Vec<_>>(), vec![(20, Some(0))]);
}

#[test]
fn an_observer_replica_is_not_judged_where_no_torque_came_before() {
    let mut d = standby_detector();
    // No torque at ticks 10..20, so no estimate for 11..=20; the controllers were gone.
    for k in 0..100 {
        d.on_state(&state(EPOCH, k));
        let torque = !(10..20).contains(&k);
        for id in ReplicaId::ALL {
            let answered = match id.role {
                Process::Observer => k > 0 && !(11..=20).contains(&k),
                _ => torque,
            };
            if answered {
                d.on_replica_sample(id, EPOCH, k, true);
            }
        }
        d.on_row(row(EPOCH, k, torque, 0));
    }
    for id in [OBS_A, OBS_B] {
        assert!(replica_episodes(&d, id).is_empty(), "{id}");
    }
    for id in [CTL_A, CTL_B] {
        let e = replica_episodes(&d, id);
        assert_eq!(
            e.iter().map(ticks).collect::<Vec<_>>(),
            vec![(10, Some(20))]
        );
    }
    assert_eq!(
        episodes(&d, Process::Controller).len(),
        1,
        "the service too"
    );
}

#[test]
fn a_dead_replica_is_lost_alone_and_the_role_only_with_all_its_replicas() {
    let mut d = standby_detector();
    d.on_liveness(standby_alive(), 0);
    feed(&mut d, 0..100, |_, _| Some(true));
    // Observer a is killed: its node is gone, b serves.
    let a_dead = Liveness {
        observer: false,
        node_ids: [Some(1), Some(2), None, Some(4)],
        ..standby_alive()
    };
    d.on_liveness(a_dead, EPOCH + 100 * MS);
    assert_eq!(d.lost_replicas(), vec![(OBS_A, 99)]);
    assert!(d.lost().is_empty(), "b is alive: the observer is not lost");
    feed(&mut d, 100..200, |id, _| Some(id != OBS_A));
    // Restarted (a new node), answering from tick 250 on.
    let a_back = Liveness {
        node_ids: [Some(1), Some(2), Some(30), Some(4)],
        ..standby_alive()
    };
    d.on_liveness(a_back, EPOCH + 200 * MS);
    feed(&mut d, 200..300, |id, k| Some(id != OBS_A || k >= 250));
    let e = replica_episodes(&d, OBS_A);
    assert_eq!(e.len(), 1, "{e:?}");
    // Lost at the newest tick when its node was found gone (the data's first missing tick,
    // 100, is later), recovered at its first answer after the restart.
    assert_eq!((ticks(&e[0]), e[0].how), ((99, Some(250)), How::DeadNode));
    let f = d.faults(RunCounters::default());
    let replicas = f.replicas.as_ref().unwrap();
    assert_eq!(
        (replicas.observer_a.restarts, replicas.observer_a.recoveries),
        (1, 1)
    );
    assert!(f.observer.episodes.is_empty());
    assert_eq!(
        f.observer.restarts, 1,
        "the role's new processes are its replicas'"
    );
    assert_eq!(
        events(&mut d),
        vec![
            "observer-a lost at tick 99 (t=0.099s, dead-node)",
            "observer-a recovered at tick 250 (t=0.250s) after 151 ticks",
        ]
    );

    // Both controllers gone: the role is lost by liveness too.
    let both_dead = Liveness {
        controller: false,
        standby: [false, true],
        node_ids: [Some(1), None, Some(30), Some(4)],
        standby_node_ids: [None, Some(6)],
        ..standby_alive()
    };
    d.on_liveness(both_dead, EPOCH + 300 * MS);
    assert_eq!(d.lost(), vec![(Process::Controller, 299)]);
    assert_eq!(d.lost_replicas(), vec![(CTL_A, 299), (CTL_B, 299)]);
    assert_eq!(episodes(&d, Process::Controller)[0].how, How::DeadNode);
}

#[test]
fn without_a_standby_there_are_no_replicas() {
    let mut d = detector();
    d.on_liveness(all_alive(), 0);
    // Replica a alone, rejected as non-finite (an injector's NaN): the gates count it.
    feed(&mut d, 0..100, |id, k| match id.replica {
        Replica::A => Some(!(10..20).contains(&k)),
        Replica::B => None,
    });
    let f = d.faults(RunCounters::default());
    assert!(f.replicas.is_none());
    assert!(serde_json::to_value(&f).unwrap().get("replicas").is_none());
    assert!(d.record().replicas.is_none());
    assert!(events(&mut d).is_empty());
    assert!(d.lost_replicas().is_empty());
    // A standby node seen by liveness is a standby.
    d.on_liveness(standby_alive(), MS);
    assert!(d.has_standby());
}

#[test]
fn a_continuing_monitor_keeps_the_replicas_episodes_and_closes_an_open_one() {
    let mut d = standby_detector();
    d.on_liveness(standby_alive(), 0);
    feed(&mut d, 0..100, |id, k| Some(id != CTL_B || k < 50));
    assert_eq!(d.lost_replicas(), vec![(CTL_B, 50)]);
    let before = d.faults(RunCounters::default()).replicas.unwrap();
    let json = serde_json::to_string(&d.record()).unwrap();
    assert!(json.contains("\"controller-b\""), "{json}");

    let mut next = detector();
    next.restore(&serde_json::from_str(&json).unwrap(), Some((99, 0.099)));
    assert!(next.has_standby());
    assert_eq!(next.faults(RunCounters::default()).replicas, Some(before));
    assert_eq!(next.lost_replicas(), vec![(CTL_B, 50)]);
    next.monitor_restarted(99, 0.099);
    feed(&mut next, 200..300, |id, k| Some(id != CTL_B || k >= 220));
    let e = replica_episodes(&next, CTL_B);
    assert_eq!(
        e.iter().map(ticks).collect::<Vec<_>>(),
        vec![(50, Some(220))]
    );
    assert!(next.lost_replicas().is_empty());
}
