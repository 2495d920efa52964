//! A monitor continuing a run: its own gap, and what it takes over from the one before.

use super::*;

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
