//! The launcher's supervision beyond a single kill or freeze: a restart injected under the
//! default policy, and a restarted monitor that continues its predecessor's fault record.

use crate::judge::{Episode, QV_LIMIT};
use crate::launch::{assert_pid_file_follows, assert_restarts_logged, launch, quiet_run};
use crate::outputs::{episodes, logged_fault_tick, role_count, timing_column, u64_of};
use crate::plan::{fault_config, RUN_TIMEOUT};
use crate::support::{attitude_errors, read_json, read_ticks};

/// `--fault restart:NAME@T` restarts a process whatever the restart policy says: under the
/// launcher's default `--restart never` the controller is stopped (SIGTERM) at tick ≈2000 and
/// started again at once; the launcher exits 0, `pids/controller.pid` names the new process,
/// and the monitor records one loss, one recovery and one restart of the controller.
#[test]
fn an_injected_restart_restarts_under_the_default_policy() {
    let (_serial, mut run, config_path) = quiet_run("restart-controller", &fault_config());
    let out = run.launch(
        &config_path,
        vec!["--fault".into(), "restart:controller@k2000".into()],
        RUN_TIMEOUT,
        "launch.sh --fault restart:controller@k2000",
    );
    let log = std::fs::read_to_string(out.join("faults.log")).unwrap_or_default();
    assert_pid_file_follows(&out, "restart", "controller", &log);
    let summary = read_json(&out.join("summary.json"));
    let faults = summary.get("faults").expect("summary.json has faults");
    let eps = episodes(faults, "controller");
    let recoveries = role_count(faults, "controller", "recoveries");
    let restarts = role_count(faults, "controller", "restarts");
    eprintln!(
        "measured: restart-controller episodes={eps:?} recoveries={recoveries} \
         restarts={restarts} deadline_misses={} failsafe_ticks={}",
        u64_of(&summary, "deadline_misses"),
        u64_of(&summary, "failsafe_ticks")
    );
    // Where the launcher's restart landed: tick 2000 of a plant that kept its schedule, earlier
    // if the plant slipped (the launcher times kN as N periods of wall time).
    let at = logged_fault_tick(&out, "restart", "controller");
    // (Another, short episode elsewhere can be this VM's jitter; the restart is one.)
    let near: Vec<&Episode> = eps.iter().filter(|e| e.lost.abs_diff(at) <= 50).collect();
    assert!(
        near.len() == 1 && near[0].recovered.is_some(),
        "one controller episode near tick {at} (the restart), recovered: {eps:?}"
    );
    // Exactly the injected restart: the launcher restarted nothing on its own, and the monitor
    // counts one restart of the controller and none of anything else.
    assert_restarts_logged(&log, &|_| 0);
    assert_eq!(restarts, 1, "{faults:#}");
    for role in ["plant", "observer", "monitor"] {
        assert_eq!(
            role_count(faults, role, "restarts"),
            0,
            "{role}: {faults:#}"
        );
    }
    assert_eq!(u64_of(&summary, "plant_restarts"), 0, "{summary:#}");
    let recovered = eps.iter().filter(|e| e.recovered.is_some()).count() as u64;
    assert_eq!(recoveries, recovered, "{faults:#}");
    assert_eq!(u64_of(&summary, "torque_bound_violations"), 0);
    let rows = read_ticks(&out.join("ticks.csv"));
    let qv_end = attitude_errors(&rows).last().copied().unwrap_or(f64::NAN);
    assert!(qv_end < QV_LIMIT, "|q̃_v| at the end is {qv_end:.3e}");
    run.finish();
}

/// A restarted monitor continues its predecessor's fault record (`monitor-state.json`): the
/// controller frozen for 1 s from tick 1500 and the monitor killed at tick 2000, in the
/// middle of it. The summary the second monitor writes has the controller's episode, once,
/// lost where the first monitor saw it and recovered where the data shows it (the SIGCONT,
/// tick ≈2500, long after the second monitor was up at ≈2140), with the outage measured from
/// the first monitor's loss; the monitor's own gap; and no restart of anything but the
/// monitor (a restored State must not look like a new plant, a restored node id not like a
/// new process).
#[test]
fn a_restarted_monitor_continues_the_fault_record() {
    let (_serial, mut run, config_path) = quiet_run("handover", &fault_config());
    let (out, _noise) = launch(
        &mut run,
        &config_path,
        &[
            "freeze:controller@k1500+1.0".into(),
            "kill:monitor@k2000".into(),
        ],
    );
    let summary = read_json(&out.join("summary.json"));
    let faults = summary.get("faults").expect("summary.json has faults");
    let controller = faults["controller"]["episodes"]
        .as_array()
        .cloned()
        .unwrap_or_default();
    let monitor = episodes(faults, "monitor");
    let rows = read_ticks(&out.join("ticks.csv"));
    let frozen_at = logged_fault_tick(&out, "freeze", "controller");
    let first_torque_after = rows
        .iter()
        .filter(|r| r.tick > frozen_at + 100 && r.has_torque())
        .map(|r| r.tick)
        .next();
    eprintln!(
        "measured: handover controller={controller:?} monitor={monitor:?} first torque after \
         the freeze at {first_torque_after:?}"
    );
    let freeze = controller
        .iter()
        .find(|e| {
            e["lost_tick"]
                .as_u64()
                .is_some_and(|k| k.abs_diff(frozen_at) <= 20)
        })
        .unwrap_or_else(|| panic!("no controller episode near tick {frozen_at}: {faults:#}"));
    let (lost, recovered) = (
        freeze["lost_tick"].as_u64().unwrap(),
        freeze["recovered_tick"].as_u64(),
    );
    let (gap_from, gap_to) = match monitor.as_slice() {
        [m] => (m.lost, m.recovered.expect("the monitor's gap closed")),
        _ => panic!("one monitor episode: {monitor:?}"),
    };
    assert!(
        lost < gap_from,
        "the controller was lost at {lost}, before the monitor's gap {gap_from}..{gap_to}: only \
         the first monitor saw it"
    );
    let first = first_torque_after.expect("torque after the freeze");
    assert!(
        first > gap_to,
        "the controller's torque came back at {first}, before the second monitor's first row \
         {gap_to}: the freeze did not outlast the gap"
    );
    // The first torque after the SIGCONT may still reach the plant after its deadline (the
    // rule counts that tick missed): recovered there or within a few ticks.
    assert!(
        recovered.is_some_and(|k| (first..=first + 3).contains(&k)),
        "the second monitor closes the loss at the first tick answered again (torque from \
         {first} on), not at {recovered:?}"
    );
    // Wall time between the two States' publications (not ticks: a loaded plant slips).
    let published = timing_column(&out, "state_publish_ns");
    let at = |k: u64| {
        published
            .iter()
            .find(|&&(t, _)| t == k)
            .map(|&(_, ns)| ns as f64 * 1e-9)
            .unwrap_or_else(|| panic!("timing.csv has no tick {k}"))
    };
    let expected = at(recovered.unwrap()) - at(lost);
    let outage = freeze["outage_s"].as_f64().expect("outage_s");
    assert!(
        (outage - expected).abs() < 1e-6,
        "outage {outage} s, but State({lost}) and State({recovered:?}) were published \
         {expected} s apart"
    );
    let at_freeze = controller
        .iter()
        .filter(|e| e["lost_tick"].as_u64() == Some(lost))
        .count();
    assert_eq!(
        at_freeze, 1,
        "the frozen controller's episode, once: {faults:#}"
    );
    for role in ["plant", "controller", "observer"] {
        assert_eq!(
            role_count(faults, role, "restarts"),
            0,
            "{role}: {faults:#}"
        );
    }
    assert_eq!(u64_of(&summary, "plant_restarts"), 0, "{summary:#}");
    assert_eq!(role_count(faults, "monitor", "restarts"), 1, "{faults:#}");
    let state = read_json(&out.join("monitor-state.json"));
    assert_eq!(state["version"], 1, "{state:#}");
    run.finish();
}
