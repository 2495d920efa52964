//! Lost ticks, plant restarts (new epochs), the end of the run and a monitor resuming one:
//! where the rows' sequence breaks and the summary must still account for every tick.

use super::*;

#[test]
fn gaps_in_the_states_are_lost_ticks() {
    let c = Config::default();
    let mut r = Recorder::new(&c);
    let mut rows = Vec::new();
    for k in [0u64, 1, 2, 6, 7, 10] {
        r.on_state(state(EPOCH, k));
        r.on_torque(torque(EPOCH, k));
    }
    // A torque whose State was lost cannot join a row.
    r.on_torque(torque(EPOCH, 11));
    r.on_torque(torque(EPOCH, 12));
    r.on_state(state(EPOCH, 12));
    rows.extend(r.poll());
    rows.extend(r.finish());
    assert_eq!(ticks(&rows), vec![0, 1, 2, 6, 7, 10, 12]);
    assert!(rows.iter().all(|row| row.has_torque));
    // Tick 2's loop latency was in the lost State(3); tick 6's is in State(7).
    assert_eq!(rows[2].timing.loop_latency_ns, None);
    assert_eq!(rows[3].timing.loop_latency_ns, Some(10_006));
    let s = r.summary();
    assert_eq!(s.lost_ticks, Some(3 + 2 + 1));
    assert_eq!(s.unmatched_torques, Some(1));
    assert_eq!(s.ticks_without_torque, Some(0));
}

#[test]
fn a_plant_restart_finishes_the_old_epoch_and_continues() {
    let c = Config::default();
    let mut r = Recorder::new(&c).with_join_window(1);
    let mut rows = Vec::new();
    let new = EPOCH + 5_000;
    for k in 0..4 {
        r.on_state(state(EPOCH, k));
        if k < 3 {
            r.on_torque(torque(EPOCH, k));
        }
    }
    rows.extend(r.poll());
    assert_eq!(ticks(&rows), vec![0, 1, 2]);
    // The new plant's first Torque overtakes its first State.
    let mut t0 = torque(new, 0);
    t0.header.rejected_samples = 2;
    r.on_torque(t0);
    r.on_state(state(new, 0));
    // A late Torque of the old run is stale now.
    assert_eq!(
        r.on_torque(torque(EPOCH, 3)),
        Verdict::Reject(Rejection::StaleEpoch)
    );
    r.on_state(state(new, 1));
    let mut t1 = torque(new, 1);
    t1.header.rejected_samples = 2;
    r.on_torque(t1);
    rows.extend(r.poll());
    rows.extend(r.finish());
    assert_eq!(ticks(&rows), vec![0, 1, 2, 3, 0, 1]);
    let epochs: Vec<u64> = rows.iter().map(|row| row.epoch).collect();
    assert_eq!(epochs, vec![EPOCH, EPOCH, EPOCH, EPOCH, new, new]);
    assert!(rows[2].has_torque && !rows[3].has_torque);
    assert!(rows[4].has_torque && rows[5].has_torque);
    assert_eq!(r.last_written(), Some((new, 1)));
    let s = r.summary();
    assert_eq!(s.plant_restarts, Some(1));
    assert_eq!(s.ticks, 6);
    assert_eq!(s.ticks_without_torque, Some(1));
    assert_eq!(s.lost_ticks, Some(0));
    assert_eq!(s.rejected_by.unwrap().monitor, 1);
    assert_eq!(s.rejected_by.unwrap().controller, 2);
}

#[test]
fn end_of_run_needs_no_successor_and_is_masked_in_the_flags() {
    let c = Config::default();
    let mut r = Recorder::new(&c);
    r.on_state(state(EPOCH, 0));
    r.on_torque(torque(EPOCH, 0));
    let mut last = state(EPOCH, 1);
    last.header.flags = flags::END_OF_RUN | flags::ACTUATOR_CLIPPED;
    r.on_state(last);
    assert!(r.end_of_run_pending());
    let rows = r.poll();
    assert_eq!(ticks(&rows), vec![0]);
    assert!(r.end_of_run_pending() && !r.end_of_run_written());
    r.on_torque(torque(EPOCH, 1));
    let rows = r.poll();
    assert_eq!(ticks(&rows), vec![1]);
    assert_eq!(rows[0].record.flags, flags::ACTUATOR_CLIPPED);
    assert!(r.end_of_run_written() && !r.end_of_run_pending());
    // Without its torque, finish() writes it torque-less.
    let mut r = Recorder::new(&c);
    r.on_state(last);
    let rows = r.finish();
    assert_eq!(ticks(&rows), vec![1]);
    assert!(!rows[0].has_torque && r.end_of_run_written());
    assert_eq!(rows[0].record.flags, flags::ACTUATOR_CLIPPED);
}

#[test]
fn a_monitor_resuming_after_a_tick_counts_what_no_monitor_saw() {
    // The log ends at tick 9; the first State this monitor gets is tick 15.
    let c = Config::default();
    let mut r = Recorder::new(&c).with_join_window(1);
    r.resume_after(9);
    for k in 15..=20 {
        r.on_state(state(EPOCH, k));
        r.on_torque(torque(EPOCH, k));
    }
    r.finish();
    let s = r.summary();
    assert_eq!(s.ticks, 6);
    assert_eq!(s.lost_ticks, Some(5), "ticks 10..=14, while no monitor ran");
    assert_eq!(s.plant_restarts, Some(0));
    // A lower first tick: the plant restarted while no monitor ran.
    let mut r = Recorder::new(&c);
    r.resume_after(5);
    r.on_state(state(EPOCH + 1, 3));
    let s = r.summary();
    assert_eq!(s.plant_restarts, Some(1));
    assert_eq!(s.lost_ticks, Some(3), "ticks 0..=2 of the new run");
}

#[test]
fn a_plant_restart_is_a_plant_episode() {
    let c = Config::default();
    let mut r = Recorder::new(&c);
    let new = EPOCH + 5_000_000_000;
    for k in 0..10 {
        r.on_state(state(EPOCH, k));
        r.on_torque(torque(EPOCH, k));
    }
    r.poll();
    r.faults_mut().check_silence(9_000_000 + 60_000_000);
    for k in 0..5 {
        r.on_state(state(new, k));
        r.on_torque(torque(new, k));
    }
    r.finish();
    let s = r.summary();
    let f = s.faults.unwrap();
    assert_eq!(s.plant_restarts, Some(1));
    assert_eq!(f.plant.restarts, 1);
    let e = f.plant.episodes[0];
    assert_eq!((e.lost_tick, e.recovered_tick), (10, Some(0)));
    assert!(f.controller.episodes.is_empty() && f.observer.episodes.is_empty());
}
