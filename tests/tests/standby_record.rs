//! The monitor's record of a run with a hot standby (docs/faults.md, Hot standby): who served
//! each tick (`ticks.csv`'s `torque_from` and `estimate_from`, `summary.json`'s `standby`) and
//! each replica's own fault episodes (`faults.replicas`), while the role-level episodes stay
//! those of the service, which the standby kept. In lockstep, with both standbys and
//! `--restart on-failure`: no fault, a controller that publishes NaN, a killed observer.
//!
//! Each test takes [`support::machine_serial`]: six processes on two CPUs.

mod support;

use std::fs;
use std::path::{Path, PathBuf};

use adrc_common::config::Mode;
use adrc_common::flags;
use serde_json::Value;
use support::{
    assert_same_bytes, csv_rows, machine_serial, read_json, run_with_standby, scenario,
    signal_columns, Run,
};

/// `ticks.csv`'s columns without a standby; a standby adds two after them.
const SIGNAL_COLUMNS: usize = 36;

/// Runs the paper scenario in lockstep with both standbys and `faults`, and `sim` beside it.
fn lockstep_with_standby(tag: &str, faults: &[&str]) -> (Run, PathBuf, PathBuf) {
    run_with_standby(tag, &scenario(10.0, Mode::Lockstep), faults)
}

/// The rows' `torque_from` and `estimate_from`, and their flags.
struct Served {
    torque_from: Vec<String>,
    estimate_from: Vec<String>,
    flags: Vec<u32>,
}

/// Reads `ticks.csv` of `out`: its last two columns must be the standby's, and the file cut to
/// the other columns must be `sim`'s, byte for byte.
fn served_and_same_as_sim(out: &Path, sim: &Path) -> Served {
    let (header, rows) = csv_rows(&out.join("ticks.csv"));
    assert!(
        header.ends_with(",zeta3,torque_from,estimate_from"),
        "the standby columns, last: {header}"
    );
    assert_same_bytes(
        &signal_columns(&out.join("ticks.csv")),
        &sim.join("ticks.csv"),
    );
    Served {
        torque_from: rows.iter().map(|r| r[SIGNAL_COLUMNS].clone()).collect(),
        estimate_from: rows.iter().map(|r| r[SIGNAL_COLUMNS + 1].clone()).collect(),
        flags: rows
            .iter()
            .map(|r| r[SIGNAL_COLUMNS - 4].parse().unwrap())
            .collect(),
    }
}

fn episodes<'a>(faults: &'a Value, who: &str) -> &'a Vec<Value> {
    let e = if who.contains('-') {
        &faults["replicas"][who]["episodes"]
    } else {
        &faults[who]["episodes"]
    };
    e.as_array()
        .unwrap_or_else(|| panic!("no episodes of {who}: {faults:#}"))
}

/// The tick at which `column` turns from `a` to `b` for good (every value before is `a` or
/// empty, every one after `b` or empty); panics otherwise.
fn single_switch(column: &[String]) -> usize {
    let first_b = column
        .iter()
        .position(|v| v == "b")
        .unwrap_or_else(|| panic!("b never served"));
    assert!(column[..first_b].iter().all(|v| v == "a" || v.is_empty()));
    assert!(
        column[first_b..].iter().all(|v| v == "b" || v.is_empty()),
        "no switch back"
    );
    first_b
}

fn monitor_log(out: &Path) -> String {
    fs::read_to_string(out.join("logs/monitor.log")).unwrap_or_default()
}

#[test]
fn lockstep_standby_without_a_fault_is_served_by_a_and_loses_no_replica() {
    let _serial = machine_serial();
    let (run, out, sim) = lockstep_with_standby("sbr-none", &[]);
    let served = served_and_same_as_sim(&out, &sim);
    let last = served.torque_from.len() - 1;
    // The last tick's torque is never applied (the run ends).
    assert!(served.torque_from[..last].iter().all(|v| v == "a"));
    assert_eq!(served.torque_from[last], "");
    // Estimates: a wherever the torque used one (not degraded), none on the last tick.
    for (k, (e, f)) in served.estimate_from.iter().zip(&served.flags).enumerate() {
        let used = k < last && f & flags::DEGRADED == 0;
        assert_eq!(e, if used { "a" } else { "" }, "tick {k}");
    }
    let summary = read_json(&out.join("summary.json"));
    let sb = &summary["standby"];
    assert_eq!(sb["controller"]["ticks_a"], 10_000, "{sb:#}");
    assert_eq!(sb["controller"]["ticks_b"], 0, "{sb:#}");
    assert_eq!(sb["controller"]["failovers"], 0, "{sb:#}");
    assert_eq!(sb["controller"]["serving"], "a", "{sb:#}");
    assert_eq!(sb["observer"]["ticks_b"], 0, "{sb:#}");
    assert_eq!(sb["observer"]["serving"], "a", "{sb:#}");
    let faults = &summary["faults"];
    for who in [
        "controller",
        "observer",
        "controller-a",
        "controller-b",
        "observer-a",
        "observer-b",
    ] {
        assert!(episodes(faults, who).is_empty(), "{who}: {faults:#}");
    }
    assert_eq!(summary["rejected_samples"], 0, "{summary:#}");
    run.finish();
}

#[test]
fn lockstep_corrupt_controller_a_is_its_own_episode_and_b_serves_from_then_on() {
    let _serial = machine_serial();
    let (run, out, sim) = lockstep_with_standby("sbr-cor", &["corrupt:controller@0.02"]);
    let served = served_and_same_as_sim(&out, &sim);
    let failover = single_switch(&served.torque_from);
    let summary = read_json(&out.join("summary.json"));
    let faults = &summary["faults"];
    let a = episodes(faults, "controller-a");
    assert_eq!(a.len(), 1, "{faults:#}");
    assert_eq!(a[0]["how"], "corrupt", "{faults:#}");
    assert!(a[0]["recovered_tick"].is_null(), "still NaN: {faults:#}");
    assert_eq!(
        a[0]["lost_tick"].as_u64(),
        Some(failover as u64),
        "a is lost where b took over: {faults:#}"
    );
    for who in [
        "controller",
        "observer",
        "controller-b",
        "observer-a",
        "observer-b",
    ] {
        assert!(episodes(faults, who).is_empty(), "{who}: {faults:#}");
    }
    let c = &summary["standby"]["controller"];
    assert_eq!(c["failovers"], 1, "{c:#}");
    assert_eq!(c["serving"], "b", "{c:#}");
    assert_eq!(c["ticks_a"].as_u64(), Some(failover as u64), "{c:#}");
    assert_eq!(
        c["ticks_a"].as_u64().unwrap() + c["ticks_b"].as_u64().unwrap(),
        10_000
    );
    let log = monitor_log(&out);
    assert!(
        log.contains(&format!(
            "monitor: controller-a lost at tick {failover} (t="
        )) && log.contains("corrupt)"),
        "the live event:\n{log}"
    );
    run.finish();
}

#[test]
fn lockstep_sigkill_of_observer_a_is_its_own_episode_until_its_restart() {
    let _serial = machine_serial();
    let (run, out, sim) = lockstep_with_standby("sbr-kobs", &["kill:observer@0.02"]);
    let served = served_and_same_as_sim(&out, &sim);
    let failover = single_switch(&served.estimate_from);
    assert!(served.torque_from[..served.torque_from.len() - 1]
        .iter()
        .all(|v| v == "a"));
    let summary = read_json(&out.join("summary.json"));
    let faults = &summary["faults"];
    let a = episodes(faults, "observer-a");
    assert_eq!(a.len(), 1, "{faults:#}");
    assert_eq!(a[0]["how"], "dead-node", "{faults:#}");
    assert_eq!(
        a[0]["lost_tick"].as_u64(),
        Some(failover as u64),
        "lost at its first missing estimate, where b took over: {faults:#}"
    );
    let recovered = a[0]["recovered_tick"].as_u64();
    assert!(
        recovered.is_some_and(|k| k > failover as u64),
        "recovered once restarted: {faults:#}"
    );
    assert_eq!(
        faults["replicas"]["observer-a"]["restarts"], 1,
        "{faults:#}"
    );
    for who in [
        "controller",
        "observer",
        "controller-a",
        "controller-b",
        "observer-b",
    ] {
        assert!(episodes(faults, who).is_empty(), "{who}: {faults:#}");
    }
    let o = &summary["standby"]["observer"];
    assert_eq!(
        (o["failovers"].as_u64(), o["serving"].as_str()),
        (Some(1), Some("b")),
        "{o:#}"
    );
    let log = monitor_log(&out);
    assert!(
        log.contains("monitor: observer-a lost at tick")
            && log.contains("monitor: observer-a recovered at tick"),
        "the live events:\n{log}"
    );
    run.finish();
}
