//! Hot standby (docs/design.md, Hot standby): with `--standby controller,observer` a second
//! controller and a second observer run beside the first, fed the same samples. In lockstep
//! the loop is deterministic, so the SIGKILL of the serving controller (or observer) must
//! change nothing in `ticks.csv`: the plant (the controller) fails over to the standby, whose
//! samples carry the same bits, and the run stays byte-identical to `sim`'s.
//!
//! Each test takes [`support::machine_serial`]: six processes on two CPUs.

mod support;

use std::fs;
use std::path::PathBuf;

use adrc_common::config::Mode;
use adrc_common::flags;
use support::{
    assert_same_bytes, attitude_errors, machine_serial, read_json, read_ticks,
    realtime_standby_config, run_with_standby, scenario, signal_columns, Run,
};

/// Realtime with a standby: how far |q̃_v| may stray from `sim`'s on any tick (the issue's
/// bound; fault-free realtime runs stay within ~3e-4 of it, the tick-to-tick jitter of
/// which estimate a controller had in hand).
const REALTIME_QV_TOLERANCE: f64 = 1e-3;

/// Runs the paper scenario in lockstep with both standbys and `faults`, and `sim` beside it.
fn lockstep_with_standby(tag: &str, faults: &[&str]) -> (Run, PathBuf, PathBuf) {
    run_with_standby(tag, &scenario(10.0, Mode::Lockstep), faults)
}

/// Runs the paper scenario in realtime with `config/standby.toml`, both standbys and `faults`.
fn realtime_with_standby(tag: &str, faults: &[&str]) -> (Run, PathBuf, PathBuf) {
    run_with_standby(tag, &realtime_standby_config(), faults)
}

/// Realtime runs with a fault at 3 s: the ticks from just before it to well after the
/// restarted replica (0.1 s later) is back, where the loss must be invisible.
const FAULT_WINDOW: std::ops::RangeInclusive<u64> = 2_990..=3_500;
/// Outside the fault's window the machine's noise is allowed what a fault-free realtime run
/// is allowed (`system_loop`'s budget: this 2-vCPU VM stalls both vCPUs for ~1 ms now and
/// then, which no configuration avoids).
const NOISE_BUDGET_TICKS: u64 = 30;

/// The loss was invisible: over [`FAULT_WINDOW`] no tick without a fresh torque, no failsafe
/// and no degraded tick, at most one deadline miss; over the run no failsafe, the bounds held,
/// at most [`NOISE_BUDGET_TICKS`] misses, ticks without torque and extra degraded ticks, and
/// |q̃_v| within [`REALTIME_QV_TOLERANCE`] of `sim`'s on every tick.
fn assert_invisible(out: &std::path::Path, sim: &std::path::Path, what: &str) {
    let summary = read_json(&out.join("summary.json"));
    let reference = read_json(&sim.join("summary.json"));
    let count = |v: &serde_json::Value, key: &str| v[key].as_u64().unwrap_or(u64::MAX);
    assert_eq!(count(&summary, "failsafe_ticks"), 0, "{what}: {summary:#}");
    assert_eq!(
        count(&summary, "torque_bound_violations"),
        0,
        "{what}: {summary:#}"
    );
    assert_eq!(
        count(&summary, "applied_torque_violations"),
        0,
        "{what}: {summary:#}"
    );
    for key in ["deadline_misses", "ticks_without_torque"] {
        assert!(
            count(&summary, key) <= NOISE_BUDGET_TICKS,
            "{what}: {key}: {summary:#}"
        );
    }
    assert!(
        count(&summary, "degraded_ticks")
            <= count(&reference, "degraded_ticks") + NOISE_BUDGET_TICKS,
        "{what}: degraded ticks: {summary:#}"
    );
    let rows = read_ticks(&out.join("ticks.csv"));
    let sim_rows = read_ticks(&sim.join("ticks.csv"));
    assert_eq!(rows.len(), sim_rows.len(), "{what}: every tick recorded");

    let window: Vec<_> = rows
        .iter()
        .filter(|r| FAULT_WINDOW.contains(&r.tick))
        .collect();
    let flagged = |bit: u32| window.iter().filter(|r| r.flags & bit != 0).count();
    let without: Vec<u64> = window
        .iter()
        .filter(|r| !r.has_torque())
        .map(|r| r.tick)
        .collect();
    assert!(
        without.is_empty(),
        "{what}: ticks without a torque at the fault: {without:?}"
    );
    assert_eq!(
        flagged(flags::FAILSAFE),
        0,
        "{what}: failsafe ticks at the fault"
    );
    assert_eq!(
        flagged(flags::DEGRADED),
        0,
        "{what}: degraded ticks at the fault"
    );
    assert!(
        flagged(flags::DEADLINE_MISSED) <= 1,
        "{what}: {} deadline misses at the fault (at most 1)",
        flagged(flags::DEADLINE_MISSED)
    );

    let (got, want) = (attitude_errors(&rows), attitude_errors(&sim_rows));
    let (worst_tick, worst) = got
        .iter()
        .zip(&want)
        .map(|(g, w)| (g - w).abs())
        .enumerate()
        .fold((0, 0.0f64), |best, (k, d)| {
            // NaN (a tick without q_d) fails too: it is never below the tolerance.
            if d.is_nan() || d > best.1 {
                (k, if d.is_nan() { f64::INFINITY } else { d })
            } else {
                best
            }
        });
    eprintln!("{what}: max | |q̃_v| − sim's | = {worst:.3e} at tick {worst_tick}");
    assert!(
        worst <= REALTIME_QV_TOLERANCE,
        "{what}: |q̃_v| strays {worst:.3e} from sim's at tick {worst_tick} (at most \
         {REALTIME_QV_TOLERANCE:e})"
    );
}

fn log(out: &std::path::Path, name: &str) -> String {
    let path = out.join("logs").join(format!("{name}.log"));
    fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// `ticks.csv` of `out`, cut to its signal columns, is `sim`'s byte for byte.
fn assert_signals_are_sims(out: &std::path::Path, sim: &std::path::Path) {
    assert_same_bytes(
        &signal_columns(&out.join("ticks.csv")),
        &sim.join("ticks.csv"),
    );
}

/// Every reader of `role` failed over once, to its replica b, and b served to the end: the
/// plant for the controller, both controllers for the observer.
fn assert_one_failover_to_b(out: &std::path::Path, role: &str) {
    let readers: &[&str] = match role {
        "controller" => &["plant"],
        "observer" => &["controller", "controller-b"],
        other => panic!("no replicas of {other}"),
    };
    for reader in readers {
        let text = log(out, reader);
        assert!(
            text.contains(&format!("1 failover(s), {role} b serving at the end")),
            "{reader} failed over once, to {role} b:\n{text}"
        );
    }
}

#[test]
fn lockstep_with_standby_and_no_fault_equals_sim() {
    let _serial = machine_serial();
    let (run, out, sim) = lockstep_with_standby("sb-none", &[]);
    assert_signals_are_sims(&out, &sim);
    let summary = read_json(&out.join("summary.json"));
    assert_eq!(
        summary["rejected_samples"], 0,
        "copies are not rejections: {summary:#}"
    );
    assert!(
        !log(&out, "plant").contains("failover"),
        "no failover without a fault:\n{}",
        log(&out, "plant")
    );
    run.finish();
}

#[test]
fn lockstep_sigkill_of_the_serving_controller_changes_nothing_in_ticks_csv() {
    let _serial = machine_serial();
    let (run, out, sim) = lockstep_with_standby("sb-ctl", &["kill:controller@0.02"]);
    assert_signals_are_sims(&out, &sim);
    assert_one_failover_to_b(&out, "controller");
    run.finish();
}

#[test]
fn lockstep_sigkill_of_the_serving_observer_changes_nothing_in_ticks_csv() {
    let _serial = machine_serial();
    let (run, out, sim) = lockstep_with_standby("sb-obs", &["kill:observer@0.02"]);
    assert_signals_are_sims(&out, &sim);
    assert_one_failover_to_b(&out, "observer");
    run.finish();
}

#[test]
fn lockstep_corrupt_serving_controller_is_rejected_and_the_standby_serves() {
    let _serial = machine_serial();
    let (run, out, sim) = lockstep_with_standby("sb-cor", &["corrupt:controller@0.02"]);
    assert_signals_are_sims(&out, &sim);
    assert_one_failover_to_b(&out, "controller");
    // Every NaN Torque of a is rejected and counted, by the plant among others.
    let summary = read_json(&out.join("summary.json"));
    let by_plant = summary["rejected_by"]["plant"].as_u64().unwrap_or(0);
    assert!(
        by_plant > 0,
        "the plant rejected a's NaN torques: {summary:#}"
    );
    assert_eq!(summary["applied_torque_violations"], 0, "{summary:#}");
    run.finish();
}

#[test]
fn lockstep_corrupt_serving_observer_is_rejected_and_the_standby_serves() {
    let _serial = machine_serial();
    let (run, out, sim) = lockstep_with_standby("sb-coro", &["corrupt:observer@0.02"]);
    assert_signals_are_sims(&out, &sim);
    assert_one_failover_to_b(&out, "observer");
    // Both controllers reject each NaN Estimate of a.
    let summary = read_json(&out.join("summary.json"));
    let by_controller = summary["rejected_by"]["controller"].as_u64().unwrap_or(0);
    assert!(
        by_controller > 0,
        "the controllers rejected a's NaN estimates: {summary:#}"
    );
    run.finish();
}

#[test]
fn realtime_sigkill_of_the_serving_controller_is_invisible() {
    let _serial = machine_serial();
    let (run, out, sim) = realtime_with_standby("sb-rt-ctl", &["kill:controller@3"]);
    assert_invisible(&out, &sim, "SIGKILL of controller a at 3 s");
    // b took over at the kill (a restarted a, in sync again, may serve later: a miss of b's
    // is a failure like any other).
    let plant = log(&out, "plant");
    assert!(
        plant.contains("failover(s)"),
        "the plant failed over:\n{plant}"
    );
    run.finish();
}

#[test]
fn realtime_sigkill_of_the_serving_observer_is_invisible() {
    let _serial = machine_serial();
    let (run, out, sim) = realtime_with_standby("sb-rt-obs", &["kill:observer@3"]);
    assert_invisible(&out, &sim, "SIGKILL of observer a at 3 s");
    run.finish();
}

#[test]
fn realtime_300_ms_freeze_of_the_serving_observer_is_invisible() {
    let _serial = machine_serial();
    let (run, out, sim) = realtime_with_standby("sb-rt-frz", &["freeze:observer@3+0.3"]);
    assert_invisible(&out, &sim, "SIGSTOP of observer a for 300 ms at 3 s");
    run.finish();
}
