//! Rows and summary with a hot standby: which replica's copy a row takes, and the replica
//! episodes the recorder hands the fault detector.

use super::*;

/// `t` as replica B's copy.
fn of_b(mut t: Torque) -> Torque {
    t.header.flags |= Replica::B.flag();
    t
}

#[test]
fn with_a_standby_the_row_takes_the_copy_the_plant_applied() {
    let c = Config::default();
    let mut r = Recorder::new(&c);
    let mut rows = Vec::new();
    for k in 0..10 {
        let mut s = state(EPOCH, k);
        // The plant applied b's Torque(k) from tick 5 on (State(k+1) says so).
        if k > 5 {
            s.header.flags |= flags::SERVED_BY_B;
        }
        r.on_state(s);
        let mut a = torque(EPOCH, k);
        // Observer b's estimate from tick 7 on.
        if k >= 7 {
            a.header.flags |= flags::ESTIMATE_FROM_B;
        }
        // b is out of sync: another torque, and its copy comes first from tick 3 on.
        let mut b = of_b(a);
        b.torque_nm[0] = 2e-3;
        if k < 3 {
            r.on_torque(a);
            r.on_torque(b);
        } else {
            r.on_torque(b);
            r.on_torque(a);
        }
        rows.extend(r.poll());
    }
    rows.extend(r.finish());
    assert_eq!(ticks(&rows), (0..10).collect::<Vec<_>>());
    let torque1: Vec<f64> = rows.iter().map(|row| row.record.torque_nm[0]).collect();
    assert_eq!(
        torque1,
        [1e-3, 1e-3, 1e-3, 1e-3, 1e-3, 2e-3, 2e-3, 2e-3, 2e-3, 2e-3],
        "the applied copy, whichever came first; the last (no State(10)) b's, serving"
    );
    let from: Vec<_> = rows.iter().map(|row| row.torque_from).collect();
    let (a, b) = (Some(Replica::A), Some(Replica::B));
    assert_eq!(from, [a, a, a, a, a, b, b, b, b, None]);
    let est: Vec<_> = rows.iter().map(|row| row.estimate_from).collect();
    assert_eq!(est, [a, a, a, a, a, a, a, b, b, None]);
    assert!(rows
        .iter()
        .all(|row| row.record.flags & flags::REPLICA_BITS == 0));
    let s = r.summary();
    assert!(r.has_standby());
    assert_eq!((s.rejected_samples, s.unmatched_torques), (0, Some(0)));
    let sb = s.standby.unwrap();
    assert_eq!(
        sb.controller,
        ServedBy {
            ticks_a: 5,
            ticks_b: 4,
            failovers: 1,
            serving: b
        }
    );
    assert_eq!((sb.observer.ticks_a, sb.observer.ticks_b), (7, 2));
    assert_eq!((sb.observer.failovers, sb.observer.serving), (1, b));
    let v = serde_json::to_value(&s).unwrap();
    assert_eq!(v["standby"]["controller"]["serving"], "b");
    assert_eq!(r.serving(), (b, b));
}

#[test]
fn a_missed_tick_or_an_unused_estimate_serves_nobody() {
    let c = Config::default();
    let mut r = Recorder::new(&c);
    let mut rows = Vec::new();
    for k in 0..4 {
        let mut s = state(EPOCH, k);
        if k == 2 {
            // The plant missed Torque(1) (it came late).
            s.header.flags |= flags::DEADLINE_MISSED | flags::TORQUE_HELD;
        }
        r.on_state(s);
        let mut t = torque(EPOCH, k);
        if k == 0 {
            t.estimate_tick = u64::MAX; // no estimate used (degraded)
        }
        r.on_torque(t);
        r.on_torque(of_b(t));
        rows.extend(r.poll());
    }
    let from: Vec<_> = rows
        .iter()
        .map(|row| (row.torque_from, row.estimate_from))
        .collect();
    let a = Some(Replica::A);
    assert_eq!(from, [(a, None), (None, None), (a, a)]);
    assert!(rows.iter().all(|row| row.has_torque));
}

#[test]
fn without_a_standby_the_summary_has_none() {
    let c = Config::default();
    let mut r = Recorder::new(&c);
    for k in 0..5 {
        r.on_state(state(EPOCH, k));
        r.on_torque(torque(EPOCH, k));
        r.poll();
    }
    r.finish();
    assert!(!r.has_standby());
    let s = r.summary();
    assert_eq!(s.standby, None);
    let v = serde_json::to_value(&s).unwrap();
    assert!(v.get("standby").is_none());
    assert!(v["faults"].get("replicas").is_none());
    // A State saying b served makes it a standby run.
    let mut r = Recorder::new(&c);
    let mut s = state(EPOCH, 0);
    s.header.flags |= flags::SERVED_BY_B;
    r.on_state(s);
    assert!(r.has_standby());
}

#[test]
fn a_corrupt_controller_a_is_a_replica_episode_and_b_fills_every_row() {
    let c = Config::default();
    let mut r = Recorder::new(&c);
    let mut rows = Vec::new();
    for k in 0..100 {
        let mut s = state(EPOCH, k);
        if k > 40 {
            s.header.flags |= flags::SERVED_BY_B;
        }
        r.on_state(s);
        let mut a = torque(EPOCH, k);
        if k >= 40 {
            a.torque_nm[1] = f64::NAN;
        }
        r.on_torque(a);
        r.on_torque(of_b(torque(EPOCH, k)));
        if k > 0 {
            r.on_estimate(estimate(EPOCH, k));
        }
        rows.extend(r.poll());
    }
    rows.extend(r.finish());
    assert!(rows
        .iter()
        .all(|row| row.has_torque && row.record.torque_nm[1] == -1e-3));
    assert_eq!(rows[40].torque_from, Some(Replica::B));
    let s = r.summary();
    assert_eq!(
        s.rejected_by.unwrap().monitor,
        60,
        "a's NaN torques, rejected"
    );
    let f = s.faults.unwrap();
    assert!(f.controller.episodes.is_empty());
    let replicas = f.replicas.unwrap();
    let e = &replicas.controller_a.episodes;
    assert_eq!(e.len(), 1, "{e:?}");
    assert_eq!((e[0].lost_tick, e[0].recovered_tick), (40, None));
    assert_eq!(e[0].how, crate::faults::How::Corrupt);
    assert!(replicas.controller_b.episodes.is_empty());
    // The observer b never published: never seen, never lost.
    assert!(replicas.observer_b.episodes.is_empty());
    let events: Vec<String> = r
        .take_fault_events()
        .iter()
        .map(|e| e.to_string())
        .collect();
    assert_eq!(
        events,
        vec!["controller-a lost at tick 40 (t=0.040s, corrupt)"]
    );
}
