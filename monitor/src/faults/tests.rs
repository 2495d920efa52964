//! The fault rules' tests; those of a monitor continuing a run are in `continuing`.

use super::*;
use adrc_common::config::Mode;
use adrc_common::sample::{Header, State};
use adrc_ipc::service::{Liveness, NodeId};

mod continuing;
mod replicas;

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
        ..Liveness::default()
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
    // Still dead: nothing new.
    d.on_liveness(dead, EPOCH + 1100 * MS);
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
