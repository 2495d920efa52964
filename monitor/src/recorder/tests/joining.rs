//! Joining each State with its Torque and Estimate into a row: the order of arrival, a
//! second publisher, a missing or late torque. The recorder's first job, tested apart from
//! what it counts.

use super::*;

#[test]
fn joins_in_order_and_waits_for_the_next_state() {
    let c = Config::default();
    let mut r = Recorder::new(&c);
    let mut rows = Vec::new();
    for k in 0..5 {
        r.on_state(state(EPOCH, k));
        r.on_torque(torque(EPOCH, k));
        r.on_estimate(estimate(EPOCH, k + 1));
        rows.extend(r.poll());
    }
    // Row 4 waits for State(5), which carries its loop latency.
    assert_eq!(ticks(&rows), vec![0, 1, 2, 3]);
    let t = &rows[1];
    assert!(t.has_torque);
    assert_eq!(t.record, {
        let mut e = TickRecord::new(&c, &state(EPOCH, 1), &torque(EPOCH, 1));
        e.flags = 0;
        e
    });
    assert_eq!(t.timing.loop_latency_ns, Some(10_001));
    assert_eq!(t.timing.plant_receive_ns, Some(1_010_001));
    assert_eq!(t.timing.state_hop_ns, Some(2_000));
    assert_eq!(t.timing.torque_hop_ns, Some(10_001 - 7_000));
    assert_eq!(t.timing.estimate_age_ns, Some(102_000));
    assert_eq!(t.timing.compute_ns, Some(3_000));
    assert_eq!(t.timing.tick_lateness_ns, 500);
    // Estimate(0) never came: its age is unknown.
    assert_eq!(rows[0].timing.estimate_age_ns, None);
    rows.extend(r.finish());
    assert_eq!(ticks(&rows), vec![0, 1, 2, 3, 4]);
    assert_eq!(rows[4].timing.loop_latency_ns, None);
    let s = r.summary();
    assert_eq!(s.ticks, 5);
    assert_eq!(s.law, "quaternion-pd");
    assert_eq!(s.ticks_without_torque, Some(0));
    assert_eq!(s.torque_bound_violations, 0);
    assert_eq!(s.rejected_samples, 0);
    assert!(close(s.latency_ns.unwrap().max, 10_003));
    assert_eq!(r.histograms().loop_latency.count(), 4);
    assert_eq!(r.histograms().state_hop.count(), 5);
    assert_eq!(r.histograms().torque_hop.count(), 4);
    assert_eq!(r.histograms().estimate_age.count(), 4);
    assert_eq!(r.histograms().observer_compute.count(), 5);
}

#[test]
fn interleaved_arrivals_give_the_same_rows() {
    let c = Config::default();
    let n = 20;
    let mut a = Recorder::new(&c);
    for k in 0..n {
        a.on_estimate(estimate(EPOCH, k));
        a.on_state(state(EPOCH, k));
        a.on_torque(torque(EPOCH, k));
    }
    let mut rows_a = a.poll();
    rows_a.extend(a.finish());
    // Torques ahead of their States, States in bursts, Estimates after the Torques using
    // them; polled after every drain.
    let mut b = Recorder::new(&c);
    let mut rows_b = Vec::new();
    for chunk in (0..n).collect::<Vec<_>>().chunks(3) {
        for &k in chunk {
            b.on_torque(torque(EPOCH, k));
        }
        for &k in chunk {
            b.on_estimate(estimate(EPOCH, k));
        }
        for &k in chunk {
            b.on_state(state(EPOCH, k));
        }
        rows_b.extend(b.poll());
    }
    rows_b.extend(b.finish());
    assert_eq!(ticks(&rows_b), (0..n).collect::<Vec<_>>());
    assert_eq!(rows_a, rows_b);
    assert!(rows_b.iter().all(|r| r.timing.estimate_age_ns.is_some()));
    let s = b.summary();
    assert_eq!(s.unmatched_torques, Some(0));
    assert_eq!(s.rejected_samples, 0);
    assert_eq!(s, a.summary());
}

#[test]
fn a_second_publisher_read_first_does_not_cost_real_samples() {
    // A drain as iceoryx2 may deliver it: another publisher's copies of ticks 3 and 5
    // ahead of the real publisher's queued 2..=5.
    let c = Config::default();
    let mut r = Recorder::new(&c);
    let mut d = Drain::default();
    let mut rows = Vec::new();
    for k in 0..2 {
        d.states.push(state(EPOCH, k));
        d.torques.push(torque(EPOCH, k));
    }
    r.on_drain(&mut d);
    rows.extend(r.poll());
    d.states.extend([state(EPOCH, 3), state(EPOCH, 5)]);
    d.torques.extend([torque(EPOCH, 3), torque(EPOCH, 5)]);
    for k in 2..6 {
        d.states.push(state(EPOCH, k));
        d.torques.push(torque(EPOCH, k));
    }
    r.on_drain(&mut d);
    assert!(d.states.is_empty() && d.torques.is_empty() && d.estimates.is_empty());
    rows.extend(r.poll());
    rows.extend(r.finish());
    assert_eq!(ticks(&rows), (0..6).collect::<Vec<_>>());
    assert!(rows.iter().all(|row| row.has_torque));
    let s = r.summary();
    assert_eq!(s.rejected_samples, 4, "the two copies on each stream");
    assert_eq!(s.lost_ticks, Some(0));
    assert_eq!(s.ticks_without_torque, Some(0));
}

#[test]
fn missing_torque_gives_a_nan_row_counted_apart() {
    let c = Config::default();
    let mut r = Recorder::new(&c).with_join_window(1);
    let mut rows = Vec::new();
    r.on_state(state(EPOCH, 0));
    r.on_torque(torque(EPOCH, 0));
    r.on_state(state(EPOCH, 1));
    rows.extend(r.poll()); // row 0; row 1 waits for its torque
    assert_eq!(ticks(&rows), vec![0]);
    let mut s2 = state(EPOCH, 2);
    s2.prev_loop_latency_ns = 0; // the plant missed Torque(1)
    s2.header.flags = flags::DEADLINE_MISSED | flags::TORQUE_HELD;
    r.on_state(s2);
    rows.extend(r.poll());
    assert_eq!(ticks(&rows), vec![0, 1]);
    // A late Torque(1) is no longer joined, but its bound is still checked.
    let mut late = torque(EPOCH, 1);
    late.torque_nm[2] = 1.0;
    r.on_torque(late);
    r.on_torque(torque(EPOCH, 2));
    let row = rows[1];
    assert!(!row.has_torque);
    for v in row
        .record
        .q_d
        .iter()
        .chain(&row.record.q_err)
        .chain(&row.record.omega_e_rad_s)
        .chain(&row.record.torque_nm)
        .chain(&row.record.zeta_hat_nm)
        .chain(&row.record.zeta_nm)
    {
        assert!(v.is_nan());
    }
    assert_eq!(row.record.q, state(EPOCH, 1).q);
    assert_eq!(row.record.omega_d_rad_s, c.reference.omega_d(1e-3));
    assert_eq!(row.timing.loop_latency_ns, None);
    assert_eq!(row.timing.controller_receive_ns, None);
    rows.extend(r.finish());
    let s = r.summary();
    assert_eq!(s.ticks, 3);
    assert_eq!(s.ticks_without_torque, Some(1));
    assert!(s.ise_beta.is_finite() && s.ise_omega_e.iter().all(|v| v.is_finite()));
    assert_eq!(s.deadline_misses, 1);
    assert_eq!(s.unmatched_torques, Some(1));
    // Only the late torque's 1 N·m counts, not the missing one's NaN.
    assert_eq!(s.torque_bound_violations, 1);
    assert_eq!(s.max_abs_torque_nm[2], 1.0);
    // The CSV row has NaN in it and one value per column.
    let mut buf = Vec::new();
    row.record.write_csv(&mut buf).unwrap();
    let line = String::from_utf8(buf).unwrap();
    assert_eq!(line.split(',').count(), 36);
    assert!(line.contains("NaN"));
}

#[test]
fn a_late_torque_within_the_window_is_still_joined() {
    let c = Config::default();
    let mut r = Recorder::new(&c); // window 3
    let mut rows = Vec::new();
    for k in 0..3 {
        r.on_state(state(EPOCH, k));
    }
    rows.extend(r.poll());
    assert!(rows.is_empty());
    r.on_torque(torque(EPOCH, 0));
    r.on_state(state(EPOCH, 3));
    rows.extend(r.poll());
    // Row 0 joined; row 1 may still get its torque until State(1 + 3) arrives.
    assert_eq!(ticks(&rows), vec![0]);
    assert!(rows[0].has_torque);
    r.on_state(state(EPOCH, 4));
    rows.extend(r.poll());
    assert_eq!(ticks(&rows), vec![0, 1]);
    assert!(!rows[1].has_torque);
}
