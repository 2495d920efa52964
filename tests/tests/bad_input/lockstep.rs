//! Never applied, shown by the trajectory: one lockstep test per stream and kind, each run
//! byte-identical to `sim`'s and its `rejected_by` exact. Apart from the realtime tests because
//! a lockstep run has a reference trajectory to compare with.

use adrc_common::config::Mode;

use super::harness::{
    check_report, injected_run, readers, rejected_by, u64_at, LOCKSTEP_COUNT, LOCKSTEP_EVERY,
    LOCKSTEP_HORIZON_S, PROCESSES, TRAJECTORY_FIELDS,
};
use crate::support::{assert_same_bytes, machine_serial, read_json, Run};

/// A lockstep run with [`LOCKSTEP_COUNT`] samples of `kind` injected on `stream`: `ticks.csv`
/// byte-identical to `sim`'s, `rejected_by` exactly the injected count for each reader and 0
/// for the other processes.
fn lockstep_injection(stream: &str, kind: &str) {
    let _serial = machine_serial();
    let started = std::time::Instant::now();
    let mut run = Run::new(&format!("ls-{stream}"));
    let (count, every) = (LOCKSTEP_COUNT, LOCKSTEP_EVERY);
    let (report, out) = injected_run(
        &mut run,
        Mode::Lockstep,
        LOCKSTEP_HORIZON_S,
        (stream, kind),
        (count, every),
    );
    let ticks = check_report(&report, stream, count, every, LOCKSTEP_HORIZON_S);

    // Never applied: the trajectory is the one without any bad sample.
    let reference = run.path("sim");
    assert_same_bytes(&out.join("ticks.csv"), &reference.join("ticks.csv"));
    let (s_file, r_file) = (out.join("summary.json"), reference.join("summary.json"));
    let (summary, sim_summary) = (read_json(&s_file), read_json(&r_file));
    for key in TRAJECTORY_FIELDS {
        assert_eq!(
            summary.get(key),
            sim_summary.get(key),
            "`{key}` of the injected lockstep run differs from sim's"
        );
    }
    for key in [
        "lost_ticks",
        "ticks_without_torque",
        "unmatched_torques",
        "applied_torque_violations",
    ] {
        assert_eq!(u64_at(&summary, &[key], &s_file), 0, "`{key}`: {summary:#}");
    }

    // Counted exactly once, by every reader and by no one else.
    let (by, total) = rejected_by(&summary, &s_file);
    eprintln!(
        "measured: lockstep stream={stream} kind={kind} injected={count} at ticks {ticks:?}: \
         rejected_by={by:?} rejected_samples={total} ({:.1} s)",
        started.elapsed().as_secs_f64()
    );
    let expected: Vec<(&str, u64)> = PROCESSES
        .iter()
        .map(|p| {
            (
                *p,
                if readers(stream).contains(p) {
                    count
                } else {
                    0
                },
            )
        })
        .collect();
    assert_eq!(
        by,
        expected,
        "rejected_by after {count} {kind} samples on {stream} (readers {:?})",
        readers(stream)
    );
    assert_eq!(
        total,
        count * readers(stream).len() as u64,
        "rejected_samples is not the sum of rejected_by: {summary:#}"
    );
    run.finish();
}

#[test]
fn lockstep_nan_states_are_never_applied() {
    lockstep_injection("state", "nan");
}

#[test]
fn lockstep_out_of_order_states_are_never_applied() {
    lockstep_injection("state", "out-of-order");
}

#[test]
fn lockstep_wrong_epoch_states_are_never_applied() {
    lockstep_injection("state", "wrong-epoch");
}

/// A State of an epoch *after* the current one, not from a restarted plant (the epoch is the
/// plant's start time: only a plant restart may begin a newer one, at tick 0).
#[test]
fn lockstep_future_epoch_states_are_never_applied() {
    lockstep_injection("state", "future-epoch");
}

#[test]
fn lockstep_duplicate_states_are_never_applied() {
    lockstep_injection("state", "duplicate");
}

#[test]
fn lockstep_nan_torques_are_never_applied() {
    lockstep_injection("torque", "nan");
}

#[test]
fn lockstep_out_of_order_torques_are_never_applied() {
    lockstep_injection("torque", "out-of-order");
}

#[test]
fn lockstep_wrong_epoch_torques_are_never_applied() {
    lockstep_injection("torque", "wrong-epoch");
}

#[test]
fn lockstep_future_epoch_torques_are_never_applied() {
    lockstep_injection("torque", "future-epoch");
}

#[test]
fn lockstep_duplicate_torques_are_never_applied() {
    lockstep_injection("torque", "duplicate");
}

#[test]
fn lockstep_nan_estimates_are_never_applied() {
    lockstep_injection("estimate", "nan");
}

#[test]
fn lockstep_out_of_order_estimates_are_never_applied() {
    lockstep_injection("estimate", "out-of-order");
}

#[test]
fn lockstep_wrong_epoch_estimates_are_never_applied() {
    lockstep_injection("estimate", "wrong-epoch");
}

#[test]
fn lockstep_future_epoch_estimates_are_never_applied() {
    lockstep_injection("estimate", "future-epoch");
}

#[test]
fn lockstep_duplicate_estimates_are_never_applied() {
    lockstep_injection("estimate", "duplicate");
}
