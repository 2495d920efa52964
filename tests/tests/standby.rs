//! Hot standby (docs/design.md, Hot standby): with `--standby controller,observer` a second
//! controller and a second observer run beside the first, fed the same samples. In lockstep
//! the loop is deterministic, so the SIGKILL of the serving controller (or observer) must
//! change nothing in `ticks.csv`: the plant (the controller) fails over to the standby, whose
//! samples carry the same bits, and the run stays byte-identical to `sim`'s.
//!
//! Each test takes [`support::machine_serial`]: six processes on two CPUs.

mod support;

use std::ffi::OsString;
use std::fs;
use std::path::PathBuf;
use std::time::Duration;

use adrc_common::config::{Law, Mode};
use support::{assert_same_bytes, machine_serial, read_json, scenario, signal_columns, Run};

/// Watchdog of one lockstep launcher run (10 s of simulated time take ~1 s here).
const RUN_TIMEOUT: Duration = Duration::from_secs(120);

/// Runs the paper scenario in lockstep with both standbys and `faults`, and `sim` beside it;
/// returns the run and the two run directories (launch, sim).
fn lockstep_with_standby(tag: &str, faults: &[&str]) -> (Run, PathBuf, PathBuf) {
    let mut run = Run::new(tag);
    let config = run.write_config("config.toml", &scenario(10.0, Mode::Lockstep));
    let sim = run.path("sim");
    run.sim_reference("sim", &config, Law::Adrc, &sim);
    // A killed replica is restarted (and rejoins as the standby): without a restart the
    // launcher judges the run by the dead process's status.
    let mut extra: Vec<OsString> = vec![
        "--standby".into(),
        "controller,observer".into(),
        "--restart".into(),
        "on-failure".into(),
    ];
    for f in faults {
        extra.extend(["--fault".into(), (*f).into()]);
    }
    let out = run.launch(&config, extra, RUN_TIMEOUT, "the standby run");
    (run, out, sim)
}

fn log(out: &std::path::Path, name: &str) -> String {
    let path = out.join("logs").join(format!("{name}.log"));
    fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn lockstep_with_standby_and_no_fault_equals_sim() {
    let _serial = machine_serial();
    let (run, out, sim) = lockstep_with_standby("sb-none", &[]);
    assert_same_bytes(
        &signal_columns(&out.join("ticks.csv")),
        &sim.join("ticks.csv"),
    );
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
    assert_same_bytes(
        &signal_columns(&out.join("ticks.csv")),
        &sim.join("ticks.csv"),
    );
    let plant = log(&out, "plant");
    assert!(
        plant.contains("1 failover(s), controller b serving at the end"),
        "the plant failed over once, to b:\n{plant}"
    );
    run.finish();
}

#[test]
fn lockstep_sigkill_of_the_serving_observer_changes_nothing_in_ticks_csv() {
    let _serial = machine_serial();
    let (run, out, sim) = lockstep_with_standby("sb-obs", &["kill:observer@0.02"]);
    assert_same_bytes(
        &signal_columns(&out.join("ticks.csv")),
        &sim.join("ticks.csv"),
    );
    for controller in ["controller", "controller-b"] {
        let text = log(&out, controller);
        assert!(
            text.contains("1 failover(s), observer b serving at the end"),
            "{controller} failed over once, to observer b:\n{text}"
        );
    }
    run.finish();
}

#[test]
fn lockstep_corrupt_serving_controller_is_rejected_and_the_standby_serves() {
    let _serial = machine_serial();
    let (run, out, sim) = lockstep_with_standby("sb-cor", &["corrupt:controller@0.02"]);
    assert_same_bytes(
        &signal_columns(&out.join("ticks.csv")),
        &sim.join("ticks.csv"),
    );
    let plant = log(&out, "plant");
    assert!(
        plant.contains("1 failover(s), controller b serving at the end"),
        "the plant failed over once, to b:\n{plant}"
    );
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
    assert_same_bytes(
        &signal_columns(&out.join("ticks.csv")),
        &sim.join("ticks.csv"),
    );
    for controller in ["controller", "controller-b"] {
        let text = log(&out, controller);
        assert!(
            text.contains("1 failover(s), observer b serving at the end"),
            "{controller} failed over once, to observer b:\n{text}"
        );
    }
    // Both controllers reject each NaN Estimate of a.
    let summary = read_json(&out.join("summary.json"));
    let by_controller = summary["rejected_by"]["controller"].as_u64().unwrap_or(0);
    assert!(
        by_controller > 0,
        "the controllers rejected a's NaN estimates: {summary:#}"
    );
    run.finish();
}
