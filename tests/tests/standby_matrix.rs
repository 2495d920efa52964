//! The hot-standby fault matrix (docs/faults.md, Hot standby): {controller, observer} ×
//! {SIGKILL, SIGSTOP 300 ms, corrupt} × {the serving replica, the standby}, each at a seeded
//! time, in lockstep with both standbys and `--restart on-failure`; and both controllers (both
//! observers) killed one after the other, in lockstep and in realtime, where the loop falls
//! back to what it does without a standby.
//!
//! In lockstep a standby in sync carries the very bits of the replica it replaces, so every
//! case of the matrix must leave `ticks.csv`'s signal columns byte-identical to `sim`'s: that
//! one assertion covers the bounds (sim's hold), the recovery (every tick has its torque) and
//! |q̃_v| (equal, not close). Each case also checks that the fault happened and that the
//! monitor counted no violation. The fault times are drawn from the suite seed
//! (`ADRC_FAULT_SEED` repeats a draw; each case prints its time).
//!
//! Each test takes [`support::machine_serial`]: six processes on two CPUs.

mod support;

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::time::Duration;

use adrc_common::config::{Law, Mode};
use adrc_common::flags;
use support::{
    assert_same_bytes, fnv1a, machine_serial, read_json, read_ticks, realtime_standby_config,
    scenario, signal_columns, standby_args, suite_seed, Run, XorShift,
};

/// Watchdog of one launcher run.
const RUN_TIMEOUT: Duration = Duration::from_secs(120);
/// Simulated seconds of a lockstep case: ~1.5–4 s of wall clock here with six processes, so
/// that a fault drawn in [`LOCKSTEP_FAULT_S`] lands inside the run with room to recover.
const LOCKSTEP_HORIZON_S: f64 = 30.0;
/// Wall-clock seconds after tick 0 a lockstep fault is drawn from (lockstep does not follow the
/// wall clock: 0.05 s is tick ~300, 0.5 s tick ~3000 here).
const LOCKSTEP_FAULT_S: (f64, f64) = (0.05, 0.5);

/// A fault of the matrix: `kind:process@T` with its duration for a freeze.
fn fault(kind: &str, process: &str, at_s: f64) -> String {
    match kind {
        "freeze" => format!("freeze:{process}@{at_s:.3}+0.3"),
        _ => format!("{kind}:{process}@{at_s:.3}"),
    }
}

fn launch_with_standby(run: &mut Run, config: &Path, faults: &[String]) -> PathBuf {
    run.launch(config, standby_args(faults), RUN_TIMEOUT, "the standby run")
}

/// The faults the launcher injected, from `faults.log`.
fn injected(out: &Path) -> String {
    std::fs::read_to_string(out.join("faults.log")).unwrap_or_default()
}

#[test]
fn lockstep_every_single_fault_of_either_replica_leaves_ticks_csv_unchanged() {
    let _serial = machine_serial();
    let mut reference = Run::new("sbm-sim");
    let config =
        reference.write_config("config.toml", &scenario(LOCKSTEP_HORIZON_S, Mode::Lockstep));
    let sim = reference.path("sim");
    reference.sim_reference("sim", &config, Law::Adrc, &sim);
    let expected = sim.join("ticks.csv");

    let seed = suite_seed();
    let mut rng = XorShift::new(seed ^ fnv1a("standby_matrix"));
    let mut table = Vec::new();
    for role in ["controller", "observer"] {
        for kind in ["kill", "freeze", "corrupt"] {
            for (which, process) in [
                ("serving", role.to_string()),
                ("standby", format!("{role}-b")),
            ] {
                let at_s = rng.uniform(LOCKSTEP_FAULT_S.0, LOCKSTEP_FAULT_S.1);
                let f = fault(kind, &process, at_s);
                eprintln!("fault seed {seed} (ADRC_FAULT_SEED={seed} repeats it): {f} ({which})");
                let mut run = Run::new(&format!("sbm-{}-{kind}-{which}", &role[..3]));
                let case_config =
                    run.write_config("config.toml", &scenario(LOCKSTEP_HORIZON_S, Mode::Lockstep));
                let out = launch_with_standby(&mut run, &case_config, std::slice::from_ref(&f));
                let log = injected(&out);
                let verb = if kind == "freeze" { "freeze" } else { kind };
                assert!(
                    log.contains(verb) && log.contains(&process),
                    "{f}: the fault happened (faults.log):\n{log}"
                );
                assert_same_bytes(&signal_columns(&out.join("ticks.csv")), &expected);
                let summary = read_json(&out.join("summary.json"));
                for key in [
                    "torque_bound_violations",
                    "applied_torque_violations",
                    "ticks_without_torque",
                    "failsafe_ticks",
                ] {
                    assert_eq!(summary[key], 0, "{f}: `{key}`: {summary:#}");
                }
                table.push(format!(
                    "{role} {kind} {which} at {at_s:.3} s: ticks.csv == sim's, rejected {}",
                    summary["rejected_samples"]
                ));
                run.finish();
            }
        }
    }
    eprintln!("{}", table.join("\n"));
    reference.finish();
}

/// After both replicas were lost and came back, how far |q̃_v| may stay from `sim`'s (the
/// issue's realtime bound).
const RECOVERED_QV_TOLERANCE: f64 = 1e-3;
/// From which tick the loop must be back on `sim`'s trajectory after the kills at 3 s: the
/// outage lasts 80–300 ms (the restart delay, then the new process's start), its failsafe can
/// tumble the vehicle (|q̃_v| 1.0 at 3.5 s, measured), and the law brings it back by ~4.2 s
/// (then within 1e-7 of sim's).
const RECOVERED_FROM_TICK: u64 = 5_000;

/// Both replicas of `role` killed 20 ms apart at 3 s, before the first one is restarted
/// (`--restart-delay 0.1`): the loop falls back to what it does without a standby — held
/// torques then failsafe for a controller, degraded torques for an observer — keeps every
/// bound, and recovers once the restarted replicas answer.
fn both_replicas_killed(role: &str) {
    let _serial = machine_serial();
    let mut run = Run::new(&format!("sbm-both-{}", &role[..3]));
    let config = run.write_config("config.toml", &realtime_standby_config());
    let sim = run.path("sim");
    run.sim_reference("sim", &config, Law::Adrc, &sim);
    let faults = [format!("kill:{role}@3"), format!("kill:{role}-b@3.02")];
    let out = launch_with_standby(&mut run, &config, &faults);
    let summary = read_json(&out.join("summary.json"));
    for key in [
        "torque_bound_violations",
        "applied_torque_violations",
        "lost_ticks",
    ] {
        assert_eq!(summary[key], 0, "both {role}s killed: `{key}`: {summary:#}");
    }
    let rows = read_ticks(&out.join("ticks.csv"));
    assert_eq!(rows.len(), 10_001, "every tick recorded");
    // The fallback happened: without a controller the plant holds, then goes failsafe; without
    // an observer law (16) runs degraded (ζ̂ = 0).
    let bit = if role == "controller" {
        flags::FAILSAFE
    } else {
        flags::DEGRADED
    };
    let fallback = rows
        .iter()
        .filter(|r| (3_000..3_400).contains(&r.tick) && r.flags & bit != 0)
        .count();
    assert!(
        fallback > 0,
        "both {role}s dead for ~80 ms: the loop fell back (flag {bit})"
    );
    // Recovered: from RECOVERED_FROM_TICK every tick has a fresh torque, none failsafe (an
    // observer restarted cold is warm after 40 ticks), and |q̃_v| is back on sim's within
    // RECOVERED_QV_TOLERANCE (the pulses at 5 s and 7.5 s take sim's own to 9e-3 and 0.46).
    let sim_rows = read_ticks(&sim.join("ticks.csv"));
    let mut worst = 0.0f64;
    for (r, s) in rows
        .iter()
        .zip(&sim_rows)
        .filter(|(r, _)| r.tick >= RECOVERED_FROM_TICK)
    {
        assert!(
            r.has_torque(),
            "tick {}: no torque after the recovery",
            r.tick
        );
        assert_eq!(r.flags & flags::FAILSAFE, 0, "tick {}: failsafe", r.tick);
        let d = (r.qv_norm() - s.qv_norm()).abs();
        assert!(
            d <= RECOVERED_QV_TOLERANCE,
            "tick {}: |q̃_v| = {} against sim's {}",
            r.tick,
            r.qv_norm(),
            s.qv_norm()
        );
        worst = worst.max(d);
    }
    eprintln!(
        "both {role}s killed: from tick {RECOVERED_FROM_TICK}, max | |q̃_v| − sim's | = {worst:.3e}"
    );
    let role_faults = &summary["faults"][role];
    let episodes = role_faults["episodes"]
        .as_array()
        .cloned()
        .unwrap_or_default();
    assert!(
        !episodes.is_empty(),
        "the monitor recorded the loss of the {role} service: {role_faults:#}"
    );
    run.finish();
}

#[test]
fn realtime_both_controllers_killed_fall_back_and_recover() {
    both_replicas_killed("controller");
}

#[test]
fn realtime_both_observers_killed_fall_back_and_recover() {
    both_replicas_killed("observer");
}

/// Both replicas of `role` killed 10 ms apart in lockstep, before either is restarted: the
/// plant (the controller) waits, as lockstep always does, and the restarted replica answers the
/// very tick it waits on (the State, or the Torque, it missed comes from its publisher's
/// history). Returns the run's directories (launch, sim).
fn lockstep_both_killed(role: &str) -> (Run, PathBuf, PathBuf) {
    let mut run = Run::new(&format!("sbm-lboth-{}", &role[..3]));
    let config = run.write_config("config.toml", &scenario(LOCKSTEP_HORIZON_S, Mode::Lockstep));
    let sim = run.path("sim");
    run.sim_reference("sim", &config, Law::Adrc, &sim);
    let faults = [format!("kill:{role}@0.1"), format!("kill:{role}-b@0.11")];
    let out = launch_with_standby(&mut run, &config, &faults);
    let log = injected(&out);
    assert!(
        log.matches("restart").count() >= 2,
        "both {role}s were restarted (faults.log):\n{log}"
    );
    (run, out, sim)
}

#[test]
fn lockstep_both_controllers_killed_wait_and_change_nothing() {
    let _serial = machine_serial();
    // The laws keep no state: the restarted controller's Torque(k) is the one sim computed.
    let (run, out, sim) = lockstep_both_killed("controller");
    assert_same_bytes(
        &signal_columns(&out.join("ticks.csv")),
        &sim.join("ticks.csv"),
    );
    run.finish();
}

#[test]
fn lockstep_both_observers_killed_warm_up_again_within_the_bounds() {
    let _serial = machine_serial();
    // A restarted ESO starts cold: law (16) runs degraded while it warms up (8 time constants,
    // 40 ticks), as without a standby, and every bound holds.
    let (run, out, _sim) = lockstep_both_killed("observer");
    let summary = read_json(&out.join("summary.json"));
    for key in [
        "torque_bound_violations",
        "applied_torque_violations",
        "ticks_without_torque",
        "failsafe_ticks",
        "lost_ticks",
    ] {
        assert_eq!(summary[key], 0, "`{key}`: {summary:#}");
    }
    let degraded = summary["degraded_ticks"].as_u64().unwrap_or(0);
    assert!(
        (41..=81).contains(&degraded),
        "tick 0 and one warm-up of 40 ticks (two if the replicas warmed up apart): {degraded}"
    );
    let rows = read_ticks(&out.join("ticks.csv"));
    assert_eq!(
        rows.len() as f64,
        LOCKSTEP_HORIZON_S / 1e-3 + 1.0,
        "every tick recorded"
    );
    run.finish();
}

#[test]
fn lockstep_without_a_standby_a_restarted_controller_answers_the_tick_the_plant_waits_on() {
    let _serial = machine_serial();
    // Before the histories, the restarted controller never saw the State the plant waited on
    // and the run stalled for good.
    let mut run = Run::new("sbm-lone-ctl");
    let config = run.write_config("config.toml", &scenario(LOCKSTEP_HORIZON_S, Mode::Lockstep));
    let sim = run.path("sim");
    run.sim_reference("sim", &config, Law::Adrc, &sim);
    let extra: Vec<OsString> = ["--restart", "on-failure", "--fault", "kill:controller@0.1"]
        .iter()
        .map(OsString::from)
        .collect();
    let out = run.launch(&config, extra, RUN_TIMEOUT, "the lockstep run");
    assert!(
        injected(&out).contains("restart"),
        "the controller was restarted"
    );
    assert_same_bytes(&out.join("ticks.csv"), &sim.join("ticks.csv"));
    run.finish();
}
