//! Realtime smoke: one test per stream, the five kinds in turn, injected mid-tick. Apart from
//! the lockstep tests because realtime has no reference trajectory: the run is judged by its
//! counts, its completion and the bounds of every row.

use std::time::Duration;

use adrc_common::config::Mode;

use super::harness::{
    check_report, injected_run, readers, rejected_by, u64_at, REALTIME_COUNT, REALTIME_HORIZON_S,
};
use crate::support::{
    attitude_errors, machine_serial, read_json, read_ticks, wait_for_other_loops, Run,
};

/// A realtime run with [`REALTIME_COUNT`] samples on `stream`, the five kinds in turn, 2 ticks
/// apart, mid-tick.
///
/// Exact counts: the controller (it keeps one State per publisher, and the injector sends the
/// next bad State only once the controller reported the last one), the observer and the
/// monitor count exactly the injected samples of the streams they read and nothing else. The
/// plant refuses every Torque that is not for its current tick, which includes a real one that
/// came after the deadline: its count is the injected ones plus at most one per deadline miss.
fn realtime_injection(stream: &str) {
    let _serial = machine_serial();
    let started = std::time::Instant::now();
    let mut run = Run::new(&format!("rt-{stream}"));
    let others = wait_for_other_loops(&run.prefix, Duration::from_secs(60));
    if !others.is_empty() {
        eprintln!("note: other loops run on this machine, timings are shared: {others:?}");
    }
    let (count, every) = (REALTIME_COUNT, 2);
    let (report, out) = injected_run(
        &mut run,
        Mode::Realtime,
        REALTIME_HORIZON_S,
        (stream, "all"),
        (count, every),
    );
    check_report(&report, stream, count, every, REALTIME_HORIZON_S);

    let s_file = out.join("summary.json");
    let summary = read_json(&s_file);
    let (by, total) = rejected_by(&summary, &s_file);
    let misses = u64_at(&summary, &["deadline_misses"], &s_file);
    let without = u64_at(&summary, &["ticks_without_torque"], &s_file);
    eprintln!(
        "measured: realtime stream={stream} kinds=all injected={count} rejected_by={by:?} \
         rejected_samples={total} deadline_misses={misses} \
         degraded_ticks={} lost_ticks={} ticks_without_torque={without} unmatched_torques={} \
         ({:.1} s)",
        u64_at(&summary, &["degraded_ticks"], &s_file),
        u64_at(&summary, &["lost_ticks"], &s_file),
        u64_at(&summary, &["unmatched_torques"], &s_file),
        started.elapsed().as_secs_f64()
    );
    assert_eq!(
        total,
        by.iter().map(|b| b.1).sum::<u64>(),
        "rejected_samples is not the sum of rejected_by: {summary:#}"
    );
    for (process, n) in &by {
        let reads = readers(stream).contains(process);
        if *process == "plant" {
            let least = if reads { count } else { 0 };
            assert!(
                (least..=least + misses).contains(n),
                "the plant rejected {n} samples: {least} injected ones it reads plus at most \
                 one late torque per deadline miss ({misses}) (rejected_by: {by:?})"
            );
        } else {
            let want = if reads { count } else { 0 };
            assert_eq!(
                *n,
                want,
                "{process} rejected {n} samples, {want} expected ({count} on {stream}, read \
                 by {:?}; rejected_by: {by:?})",
                readers(stream)
            );
        }
    }

    // The run completed normally and nothing bad was applied.
    let horizon_ticks = (REALTIME_HORIZON_S * 1000.0).round() as u64;
    assert_eq!(
        u64_at(&summary, &["ticks"], &s_file),
        horizon_ticks + 1,
        "{summary:#}"
    );
    for key in [
        "torque_bound_violations",
        "applied_torque_violations",
        "lost_ticks",
    ] {
        assert_eq!(u64_at(&summary, &[key], &s_file), 0, "`{key}`: {summary:#}");
    }
    // A row without a torque is a tick whose torque never came: the plant missed it too. More
    // such rows than misses mean the monitor threw real torques away.
    assert!(
        without <= misses,
        "{without} rows without torque but only {misses} deadline misses: the monitor dropped \
         real torques ({summary:#})"
    );
    let rows = read_ticks(&out.join("ticks.csv"));
    // The loop kept control: the attitude error at the end is the nominal one (sim: 2.4e-5 at
    // 2 s; the scenario settles below 1e-2 by tick 447).
    let qv_end = attitude_errors(&rows).last().copied().unwrap_or(f64::NAN);
    assert!(
        qv_end < 1e-2,
        "|q̃_v| at the end of the run is {qv_end:.3e}: the loop lost control"
    );
    let ticks: Vec<u64> = rows.iter().map(|r| r.tick).collect();
    assert_eq!(
        ticks,
        (0..=horizon_ticks).collect::<Vec<_>>(),
        "ticks.csv must hold every tick once, in order"
    );
    let limit = adrc_common::config::Config::default()
        .vehicle
        .torque_limit_nm;
    for r in &rows {
        assert!(
            r.q.iter().chain(&r.w).all(|v| v.is_finite()),
            "ticks.csv line {}: non-finite state {:?} {:?}",
            r.line,
            r.q,
            r.w
        );
        if r.has_torque() {
            for i in 0..3 {
                assert!(
                    r.torque[i].is_finite() && r.torque[i].abs() <= limit[i],
                    "ticks.csv line {}: commanded torque {:?} outside ±{limit:?}",
                    r.line,
                    r.torque
                );
            }
        }
    }
    run.finish();
}

#[test]
fn realtime_bad_states_are_rejected_and_counted() {
    realtime_injection("state");
}

#[test]
fn realtime_bad_torques_are_rejected_and_counted() {
    realtime_injection("torque");
}

#[test]
fn realtime_bad_estimates_are_rejected_and_counted() {
    realtime_injection("estimate");
}
