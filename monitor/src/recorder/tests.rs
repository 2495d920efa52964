//! The recorder's tests; the sample builders are shared with the status line's.

use super::*;
use adrc_common::sample::Header;

pub(crate) const EPOCH: u64 = 1_000;

fn header(epoch: u64, tick: u64, publish_ns: u64) -> Header {
    Header {
        tick,
        epoch,
        publish_ns,
        ..Header::default()
    }
}

/// State(k) published at k ms, with tick k−1's loop latency of 10 µs + k ns.
pub(crate) fn state(epoch: u64, k: u64) -> State {
    State {
        header: header(epoch, k, k * 1_000_000),
        t_s: k as f64 * 1e-3,
        q: [1.0, 0.0, 0.0, 0.0],
        true_q: [1.0, 0.0, 0.0, 0.0],
        prev_loop_latency_ns: if k > 0 { 10_000 + k - 1 } else { 0 },
        tick_lateness_ns: 500,
        ..State::default()
    }
}

/// Torque(k): received the State 2 µs after its publication, published at 7 µs, used
/// Estimate(k).
pub(crate) fn torque(epoch: u64, k: u64) -> Torque {
    let sp = k * 1_000_000;
    Torque {
        header: header(epoch, k, sp + 7_000),
        torque_nm: [1e-3, -1e-3, 5e-4],
        q_err: [1.0, 0.0, 0.0, 0.0],
        q_d: [1.0, 0.0, 0.0, 0.0],
        state_publish_ns: sp,
        state_receive_ns: sp + 2_000,
        compute_ns: 3_000,
        estimate_tick: k,
        law: Law::QuaternionPd.id(),
        ..Torque::default()
    }
}

/// Estimate(k), published 100 µs before State(k).
fn estimate(epoch: u64, k: u64) -> Estimate {
    Estimate {
        header: header(epoch, k, (k * 1_000_000).saturating_sub(100_000)),
        compute_ns: 1_500,
        ..Estimate::default()
    }
}

/// Within the histograms' 3 significant digits.
fn close(a: u64, b: u64) -> bool {
    (a as f64 - b as f64).abs() <= 1e-3 * b as f64
}

fn ticks(rows: &[LiveRow]) -> Vec<u64> {
    rows.iter().map(|r| r.record.tick).collect()
}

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

#[test]
fn a_monitor_taking_over_keeps_the_earlier_rejections_and_adds_its_own() {
    let c = Config::default();
    let mut first = Recorder::new(&c);
    first.on_state(state(EPOCH, 0));
    let mut nan = state(EPOCH, 1);
    nan.q[0] = f64::NAN;
    first.on_state(nan);
    first.on_state(state(EPOCH, 0));
    assert_eq!(first.rejected().monitor, 2);
    let handed = first.handover();
    assert_eq!(handed.monitor_rejected, 2);

    let mut second = Recorder::new(&c);
    second.take_over(&handed, Some((0, 0.0)));
    assert_eq!(second.rejected().monitor, 2);
    second.on_state(state(EPOCH, 300));
    second.on_state(state(EPOCH, 299));
    assert_eq!(second.rejected().monitor, 3);
    // Handed on again, the total, not the total plus the earlier part once more.
    assert_eq!(second.handover().monitor_rejected, 3);
}

#[test]
fn bad_samples_are_rejected_counted_and_never_recorded() {
    let c = Config::default();
    let mut r = Recorder::new(&c);
    let mut rows = Vec::new();
    r.on_state(state(EPOCH, 0));
    let mut nan = state(EPOCH, 1);
    nan.q[0] = f64::NAN;
    assert_eq!(r.on_state(nan), Verdict::Reject(Rejection::NonFinite));
    r.on_state(state(EPOCH, 1));
    assert_eq!(
        r.on_state(state(EPOCH, 1)),
        Verdict::Reject(Rejection::OutOfOrder)
    );
    assert_eq!(
        r.on_state(state(EPOCH, 0)),
        Verdict::Reject(Rejection::OutOfOrder)
    );
    r.on_torque(torque(EPOCH, 0));
    let mut bad = torque(EPOCH, 1);
    bad.torque_nm[0] = f64::INFINITY;
    assert_eq!(r.on_torque(bad), Verdict::Reject(Rejection::NonFinite));
    assert_eq!(
        r.on_torque(torque(EPOCH, 0)),
        Verdict::Reject(Rejection::OutOfOrder)
    );
    let mut e = estimate(EPOCH, 1);
    e.eta2[1] = f64::NAN;
    assert_eq!(r.on_estimate(e), Verdict::Reject(Rejection::NonFinite));
    // Samples of an older epoch.
    assert_eq!(
        r.on_state(state(EPOCH - 1, 7)),
        Verdict::Reject(Rejection::StaleEpoch)
    );
    r.on_torque(torque(EPOCH, 1));
    rows.extend(r.poll());
    rows.extend(r.finish());
    assert_eq!(ticks(&rows), vec![0, 1]);
    assert!(rows
        .iter()
        .all(|row| row.record.q[0] == 1.0 && row.has_torque));
    assert_eq!(rows[1].record.torque_nm, torque(EPOCH, 1).torque_nm);
    let s = r.summary();
    assert_eq!(s.rejected_samples, 7);
    assert_eq!(s.rejected_by.unwrap().monitor, 7);
    assert_eq!(s.lost_ticks, Some(0));
}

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
fn rejected_totals_are_summed_from_the_headers() {
    let c = Config::default();
    let mut r = Recorder::new(&c);
    for k in 0..4u64 {
        let mut s = state(EPOCH, k);
        s.header.rejected_samples = k as u32; // the plant's count rises to 3
        r.on_state(s);
        let mut t = torque(EPOCH, k);
        t.header.rejected_samples = 5;
        r.on_torque(t);
        let mut e = estimate(EPOCH, k);
        // The observer restarted after tick 1: its count went 4, 4, then 1, 2.
        e.header.rejected_samples = if k < 2 { 4 } else { k as u32 - 1 };
        r.on_estimate(e);
    }
    let mut dup = state(EPOCH, 3);
    dup.header.rejected_samples = 1000; // rejected: its header is not believed
    r.on_state(dup);
    r.poll();
    r.finish();
    let by = r.rejected();
    assert_eq!(
        by,
        RejectedBy {
            plant: 3,
            controller: 5,
            observer: 4 + 2,
            monitor: 1
        }
    );
    assert_eq!(r.summary().rejected_samples, 3 + 5 + 6 + 1);
}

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
