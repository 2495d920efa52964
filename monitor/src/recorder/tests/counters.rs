//! What the summary counts from the rows: loop latency, torque-bound violations, tick rate
//! and mode, and the end-to-end figure's misses and slips.

use super::*;

#[test]
fn loop_latency_is_attributed_to_the_previous_tick() {
    let c = Config::default();
    let mut r = Recorder::new(&c);
    let mut s0 = state(EPOCH, 0);
    s0.prev_loop_latency_ns = 999_999; // tick −1 does not exist: ignored
    r.on_state(s0);
    r.on_torque(torque(EPOCH, 0));
    let mut s1 = state(EPOCH, 1);
    s1.prev_loop_latency_ns = 42_000;
    r.on_state(s1);
    let rows = r.poll();
    assert_eq!(ticks(&rows), vec![0]);
    assert_eq!(rows[0].timing.loop_latency_ns, Some(42_000));
    assert_eq!(rows[0].timing.plant_receive_ns, Some(42_000));
    assert_eq!(r.histograms().loop_latency.count(), 1);
    assert!(close(r.summary().latency_ns.unwrap().max, 42_000));
}

#[test]
fn applied_torque_beyond_the_limit_is_counted() {
    let c = Config::default();
    let mut r = Recorder::new(&c);
    let mut s = state(EPOCH, 0);
    s.applied_torque_nm = [0.0, 0.0, c.vehicle.torque_limit_nm[2]];
    r.on_state(s);
    let mut s = state(EPOCH, 1);
    s.applied_torque_nm = [0.0, -1.01 * c.vehicle.torque_limit_nm[1], 0.0];
    r.on_state(s);
    r.finish();
    assert_eq!(r.summary().applied_torque_violations, Some(1));
}

#[test]
fn commanded_torque_beyond_the_limit_is_a_violation() {
    let c = Config::default();
    let mut r = Recorder::new(&c);
    r.on_state(state(EPOCH, 0));
    let mut t = torque(EPOCH, 0);
    t.torque_nm[0] = 2.0 * c.vehicle.torque_limit_nm[0];
    r.on_torque(t);
    r.finish();
    let s = r.summary();
    assert_eq!(s.torque_bound_violations, 1);
    assert_eq!(s.applied_torque_violations, Some(0));
}

#[test]
fn tick_rate_and_mode_are_reported() {
    let mut c = Config::default();
    c.runtime.mode = Mode::Lockstep;
    let mut r = Recorder::new(&c);
    assert_eq!(r.summary().tick_rate_hz, None);
    for k in 0..=10 {
        r.on_state(state(EPOCH, k)); // 1 ms apart
    }
    let s = r.summary();
    assert!((s.tick_rate_hz.unwrap() - 1000.0).abs() < 1e-6);
    assert_eq!(s.mode.as_deref(), Some("lockstep"));
    let v = serde_json::to_value(&s).unwrap();
    for key in [
        "mode",
        "ticks_without_torque",
        "lost_ticks",
        "applied_torque_violations",
        "plant_restarts",
        "tick_rate_hz",
        "rejected_by",
        "timing_ns",
    ] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
}

/// Issue 11: every tick counts. A missed tick (State(k+1) reports latency 0) counts at its
/// Torque's late publication or at least the deadline, and a slipped tick back-fills the periods
/// it swallowed; the loop latency leaves both out.
#[test]
fn the_end_to_end_figure_counts_misses_and_slips() {
    let c = Config::default(); // 1 kHz, deadline 0.5 h = 500 µs
    let mut r = Recorder::new(&c);
    for k in 0..6 {
        let mut s = state(EPOCH, k);
        match k {
            // Tick 1's Torque missed: State(2) reports 0; Torque(1) came 700 µs late.
            2 => s.prev_loop_latency_ns = 0,
            // Tick 3's Torque never came at all: State(4) reports 0.
            4 => s.prev_loop_latency_ns = 0,
            _ => {}
        }
        if k == 5 {
            // Tick 5 started 2.3 ms late on a schedule slip.
            s.header.flags |= flags::SCHEDULE_SLIPPED;
            s.tick_lateness_ns = 2_300_000;
        }
        r.on_state(s);
        if k != 3 {
            let mut t = torque(EPOCH, k);
            if k == 1 {
                t.header.publish_ns = s.header.publish_ns + 700_000;
            }
            r.on_torque(t);
        }
        r.poll();
    }
    let mut last = state(EPOCH, 6);
    last.header.flags |= flags::END_OF_RUN;
    r.on_state(last);
    r.on_torque(torque(EPOCH, 6));
    r.poll();
    r.finish();
    let e = r.summary().end_to_end_ns.expect("a realtime figure");
    // Ticks 0-5 have a successor reporting them; tick 6 has none.
    assert_eq!((e.ticks, e.misses), (6, 2));
    // Tick 5: 2.3 ms + 10.005 µs; back-filled: 1.31 ms (v − h); 0.31 ms < h ends it.
    assert_eq!(e.backfilled, 1);
    assert_eq!(r.histograms().end_to_end.histogram().count(), 7);
    // By hand, sorted: ticks 0, 2, 4 at 500 ns lateness + ~10 µs (10.5 µs), tick 3 at 500 ns +
    // the 500 µs deadline (never came), tick 1 at 500 ns + 700 µs, 1.31 ms and 2.31 ms: the
    // median (rank 4 of 7) is tick 3's 500.5 µs.
    assert!(close(e.latency.max, 2_310_005), "{e:?}");
    assert!(close(e.latency.p50, 500_500), "{e:?}");
    // The loop latency of the successful ticks never sees more than ~10 µs.
    let loop_max = r.summary().latency_ns.unwrap().max;
    assert!(loop_max < 20_000, "{loop_max}");
}
