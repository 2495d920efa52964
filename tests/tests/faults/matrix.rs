//! The fault matrix's one test, run for every fault kind and role: inject the fault, then
//! judge the run (bounds, ticking, restarts, recovery, the machine's evidence for anything
//! else, the monitor's record) as the doc of faults.rs lays out.

use crate::bounds::{
    FAULT_EPISODE_MAX_TICKS, ONSET_EARLY_TICKS, ONSET_LATE_TICKS, RECOVERY_BOUND_TICKS,
};
use crate::checks::{
    assert_monitor_fault_unnoticed, assert_plant_kept_ticking, assert_plant_reanchored,
    assert_plant_resynced,
};
use crate::judge::{
    self, clusters_split_at, recovery, stalls, Cluster, Machine, Verdict, BLIP_TICKS,
    EPISODE_JOIN_TICKS, MAX_BLIP_ROWS, QV_LIMIT,
};
use crate::launch::{assert_pid_file_follows, assert_restarts_logged, launch, quiet_run};
use crate::outputs::{
    lateness, logged_fault_ticks, role_count, timing_column, u64_of, worst_lateness,
};
use crate::plan::{fault_config, fault_time, freeze_s, role_cpus, Action, FREEZE_S};
use crate::record::{check_episodes, Evidence};
use crate::report::{describe_episodes, describe_verdicts};
use crate::support::noise::Withheld;
use crate::support::{read_json, read_ticks, suite_seed, TickRow};

/// One fault test: `action` on every role of `roles` at the test's T.
pub fn fault_test(action: Action, roles: &[&str]) {
    let name = format!("{}-{}", action.name(), roles.join("-"));
    let seed = suite_seed();
    let t = fault_time(&name);
    eprintln!("fault seed {seed} (ADRC_FAULT_SEED={seed} repeats it): {name} at T = {t:.3} s");
    let config = fault_config();
    let (_serial, mut run, config_path) = quiet_run(&name, &config);
    let specs: Vec<String> = roles
        .iter()
        .map(|r| match action {
            Action::Kill => format!("kill:{r}@{t:.3}"),
            // The tick form of the same time, so that the suite exercises both.
            Action::Freeze => format!("freeze:{r}@k{}+{}", (t * 1000.0).round(), freeze_s(roles)),
        })
        .collect();
    let (out, noise) = launch(&mut run, &config_path, &specs);

    let limit = config.vehicle.torque_limit_nm;
    let n = config.scenario.horizon_ticks();
    let estimated_tick = (t * 1000.0).round() as u64;
    let logged = logged_fault_ticks(&out, config.scenario.period_s);
    let fault_tick = logged
        .iter()
        .find(|(a, r, _)| a == action.name() && roles.contains(&r.as_str()))
        .map(|&(_, _, k)| k)
        .unwrap_or_else(|| {
            panic!(
                "faults.log has no {} of {roles:?}: {logged:?}",
                action.name()
            )
        });
    let fault_tick = u64::try_from(fault_tick).unwrap_or_else(|_| {
        panic!("the launcher injected the {name} before the plant's first tick ({fault_tick})")
    });
    if fault_tick.abs_diff(estimated_tick) > 100 {
        eprintln!(
            "note: the launcher's T = {t:.3} s fell on tick {fault_tick}, not ≈{estimated_tick}: \
             the launcher's timer was {} ms late",
            fault_tick as i64 - estimated_tick as i64
        );
    }
    let plant_killed = action == Action::Kill && roles.contains(&"plant");
    let plant_frozen = action == Action::Freeze && roles.contains(&"plant");
    let monitor_fault = roles.contains(&"monitor");
    let monitor_killed = monitor_fault && action == Action::Kill;

    // The launcher logged the fault, and restarted exactly the killed processes, once each.
    let log = std::fs::read_to_string(out.join("faults.log")).unwrap_or_default();
    let injected =
        |role: &str| -> u64 { u64::from(action == Action::Kill && roles.contains(&role)) };
    for r in roles {
        assert!(
            log.contains(&format!("{} {r} pid=", action.name())),
            "faults.log does not record the {} of {r}:\n{log}",
            action.name()
        );
        if action == Action::Kill {
            assert_pid_file_follows(&out, "kill", r, &log);
        }
    }
    assert_restarts_logged(&log, &injected);

    // Bounds: summary and every row.
    let s_file = out.join("summary.json");
    let summary = read_json(&s_file);
    assert_eq!(
        u64_of(&summary, "torque_bound_violations"),
        0,
        "law (16) commanded more than Γ̄: {summary:#}"
    );
    assert_eq!(
        u64_of(&summary, "applied_torque_violations"),
        0,
        "the plant applied more than Γ̄: {summary:#}"
    );
    let rows = read_ticks(&out.join("ticks.csv"));
    for r in rows.iter().filter(|r| r.has_torque()) {
        for i in 0..3 {
            assert!(
                r.torque[i].abs() <= limit[i],
                "ticks.csv line {}: commanded torque {:?} beyond ±{limit:?}",
                r.line,
                r.torque
            );
        }
    }

    // The plant kept ticking.
    let (segments, monitor_gap) =
        assert_plant_kept_ticking(&rows, &summary, n, plant_killed, monitor_killed);
    assert_eq!(
        u64_of(&summary, "plant_restarts"),
        injected("plant"),
        "plant_restarts against the injected kills of the plant: {summary:#}"
    );

    // Where the recovery is judged: the restarted plant's run, or the only one.
    let judged: Vec<TickRow> = rows
        .iter()
        .filter(|r| r.segment + 1 == segments)
        .copied()
        .collect();
    // (A killed plant's fault tick is one of its first run; the new run is judged.)
    let split = (!plant_killed).then(|| fault_tick.saturating_sub(ONSET_EARLY_TICKS));
    let found = clusters_split_at(&judged, split);
    let late = lateness(&out);
    let published = timing_column(&out, "state_publish_ns");
    let machine = Machine {
        noise: &noise,
        published: &published,
        late: &late,
        period_ns: (config.scenario.period_s * 1e9).round() as u64,
        cpus: role_cpus(&config),
    };
    let mut resumed_at: Option<u64> = None;
    let (fresh, fault_cluster): (u64, Option<Cluster>) = if plant_killed || monitor_fault {
        (0, None)
    } else {
        let window = fault_tick.saturating_sub(ONSET_EARLY_TICKS)..=fault_tick + ONSET_LATE_TICKS;
        let c = found.iter().find(|c| window.contains(&c.first)).copied();
        if plant_frozen {
            // A frozen plant publishes nothing; it shows as one wake-up FREEZE_S late, at which
            // it re-anchors its schedule (`catch_up_ticks`) rather than replaying the ticks.
            let (resume, ms) = worst_lateness(
                &late,
                fault_tick.saturating_sub(ONSET_EARLY_TICKS),
                fault_tick + ONSET_LATE_TICKS,
            )
            .unwrap_or((0, 0.0));
            assert!(
                ms >= 0.5 * FREEZE_S * 1e3,
                "no plant wake-up near tick {fault_tick} was late by the {FREEZE_S} s freeze \
                 (worst {ms:.1} ms at tick {resume})"
            );
            resumed_at = Some(resume);
            let c = c.filter(|c| c.first + EPISODE_JOIN_TICKS >= resume);
            (c.map_or(resume, |c| c.last + 1).max(resume), c)
        } else {
            let Some(c) = c else {
                panic!(
                    "the {name} at tick ≈{fault_tick} left no trace in ticks.csv (no row without \
                     torque, missed, held, failsafe or degraded within {window:?}); clusters \
                     found: {found:?}"
                );
            };
            (c.last + 1, Some(c))
        }
    };
    let unrelated: Vec<Cluster> = found
        .iter()
        .filter(|c| Some(**c) != fault_cluster)
        .copied()
        .collect();
    // The machine's verdict on every cluster nobody injected.
    let verdicts: Vec<(Cluster, Vec<Verdict>)> = unrelated
        .iter()
        .map(|c| (*c, machine.judge_cluster(&judged, c)))
        .collect();
    let explained: Vec<Cluster> = verdicts
        .iter()
        .filter(|(_, v)| v.iter().all(|v| v.machine))
        .map(|(c, _)| *c)
        .collect();
    let unexplained: Vec<&(Cluster, Vec<Verdict>)> = verdicts
        .iter()
        .filter(|(c, _)| !explained.contains(c))
        .collect();
    // Blips (one or two bad rows) are judged by the same evidence, one by one: at their scale
    // the record is coarse (5 ms samples), so the unexplained ones are counted, not failed.
    let blips: Vec<Verdict> = found
        .iter()
        .filter(|c| Some(**c) != fault_cluster)
        .flat_map(|c| stalls(&judged, c.first, c.last))
        .filter(|s| s.ticks() < BLIP_TICKS)
        .map(|s| machine.judge(s))
        .collect();
    let blip_rows: u64 = blips.iter().map(|v| v.stall.ticks()).sum();
    let unexplained_blips: Vec<u64> = blips
        .iter()
        .filter(|v| !v.machine)
        .map(|v| v.stall.first)
        .collect();
    let unexplained_blip_rows: u64 = blips
        .iter()
        .filter(|v| !v.machine)
        .map(|v| v.stall.ticks())
        .sum();
    // Estimates the controller used stale (no bad row, but a lagging feedforward), and
    // whether the machine kept the observer off its CPU for them.
    let stale: Vec<(Cluster, (u64, u64), bool, Withheld)> =
        judge::stale_estimates(&timing_column(&out, "estimate_age_ns"))
            .into_iter()
            .map(|(c, (k, age))| {
                let (ok, w) = machine.explains_stale_estimate(k, age);
                (c, (k, age), ok, w)
            })
            .collect();
    // An excursion after the recovery is the machine's when a machine-explained cluster may
    // have caused it, or when stale estimates may have and every stale run from 150 ticks
    // before it to its end is the machine's.
    let excuse = |settle: u64, first: u64, last: u64| -> Option<Cluster> {
        if let Some(c) = explained
            .iter()
            .find(|c| judge::may_cause(c, settle, first))
        {
            return Some(*c);
        }
        let near: Vec<&(Cluster, (u64, u64), bool, Withheld)> = stale
            .iter()
            .filter(|(c, ..)| c.last + 150 >= first && c.first <= last)
            .collect();
        let causes = near
            .iter()
            .any(|(c, ..)| judge::may_cause(c, settle, first));
        let all_machine = near.iter().all(|(_, _, ok, _)| *ok);
        (causes && all_machine).then(|| Cluster {
            first: near.iter().map(|(c, ..)| c.first).min().unwrap_or(first),
            last: near.iter().map(|(c, ..)| c.last).max().unwrap_or(last),
            bad_rows: near.iter().map(|(c, ..)| c.bad_rows).sum(),
        })
    };
    let (settle, excused) = recovery(&judged, fresh, &excuse, RECOVERY_BOUND_TICKS);
    let stale_unexplained: Vec<String> = stale
        .iter()
        .filter(|(.., ok, _)| !ok)
        .map(|(c, (k, age), _, w)| {
            format!(
                "{}..={} ({:.1} ms at {k}; observer {w})",
                c.first,
                c.last,
                *age as f64 * 1e-6
            )
        })
        .collect();
    let recovery = settle.map(|s| s.saturating_sub(fresh));

    // The measurements, before the assertions that use them.
    let faults = summary.get("faults");
    let eps = describe_episodes(faults);
    let steal: Vec<String> = noise
        .steal_total_ns()
        .iter()
        .enumerate()
        .map(|(c, ns)| format!("cpu{c} {:.0} ms", *ns as f64 * 1e-6))
        .collect();
    eprintln!(
        "measured: {name} T={t:.3}s fault_tick={fault_tick} disturbed={} fresh_tick={fresh} \
         settle_tick={} recovery_ticks={} (bound {RECOVERY_BOUND_TICKS}) deadline_misses={} \
         failsafe_ticks={} degraded_ticks={} ticks_without_torque={} lost_ticks={} \
         plant_restarts={} schedule_slips={} rows={} monitor_gap={monitor_gap:?} \
         blip_rows={blip_rows} (not the machine's: {unexplained_blip_rows} at \
         {unexplained_blips:?}) stale_estimate_runs={} (not the machine's: {stale_unexplained:?}) \
         steal: {} | episodes: {}{}{}",
        fault_cluster.map_or("none".to_string(), |c| format!(
            "{}..={} ({} bad rows)",
            c.first, c.last, c.bad_rows
        )),
        settle.map_or("never".to_string(), |s| s.to_string()),
        match recovery {
            // The loop is not disturbed by a monitor fault: the settle tick is its start-up.
            Some(_) if monitor_fault => "n/a".to_string(),
            Some(r) => r.to_string(),
            None => "-".to_string(),
        },
        u64_of(&summary, "deadline_misses"),
        u64_of(&summary, "failsafe_ticks"),
        u64_of(&summary, "degraded_ticks"),
        u64_of(&summary, "ticks_without_torque"),
        u64_of(&summary, "lost_ticks"),
        u64_of(&summary, "plant_restarts"),
        u64_of(&summary, "schedule_slips"),
        rows.len(),
        stale.len(),
        steal.join(", "),
        if faults.is_none() {
            "(no faults section)".to_string()
        } else if eps.is_empty() {
            "none".to_string()
        } else {
            eps.join(" ")
        },
        describe_verdicts(&verdicts, &late, &machine),
        if excused.is_empty() {
            String::new()
        } else {
            let list: Vec<String> = excused
                .iter()
                .map(|x| {
                    format!(
                        "{}..={} (peak {:.3e}) after the machine's stall at {}..={}",
                        x.first, x.last, x.peak, x.cause.first, x.cause.last
                    )
                })
                .collect();
            format!(
                " | |q̃_v| > {QV_LIMIT} again after the recovery, excused: {}",
                list.join("; ")
            )
        }
    );

    // The fault's own episode is one episode, not a process that keeps failing: its stalls
    // longer than a blip end within FAULT_EPISODE_MAX_TICKS of its start (blips the machine
    // scatters every 100–200 ticks beside a CPU hog may join the cluster and are no sign).
    if let Some(c) = fault_cluster {
        let long_end = stalls(&judged, c.first, c.last)
            .iter()
            .filter(|s| s.ticks() >= BLIP_TICKS)
            .map(|s| s.last)
            .max()
            .unwrap_or(c.first);
        assert!(
            long_end - c.first < FAULT_EPISODE_MAX_TICKS,
            "the {name}'s episode has stalls from tick {} to {long_end} ({} ticks, more than \
             {FAULT_EPISODE_MAX_TICKS}): the loop did not come back to health after it",
            c.first,
            long_end - c.first + 1
        );
    }
    // No excuse without evidence.
    assert!(
        unexplained.is_empty(),
        "the loop was disturbed where nothing was injected and the machine does not explain it \
         (it did not withhold the CPU from the stalled process for {:.0} % of the stall): {}",
        judge::EVIDENCE_SHARE * 100.0,
        describe_verdicts(&verdicts, &late, &machine)
    );
    assert!(
        unexplained_blip_rows <= MAX_BLIP_ROWS,
        "{unexplained_blip_rows} rows of one- or two-tick blips the machine does not explain, at \
         ticks {unexplained_blips:?} (at most {MAX_BLIP_ROWS}): a \
         process that misses ticks regularly"
    );

    // "Nothing else notices" a monitor fault: from just before the fault until
    // ONSET_LATE_TICKS after the monitor is back — its first row after a kill (so the
    // restarted monitor's start-up, its cleanup of the dead one and the start of its read-back
    // are inside), the SIGCONT after a freeze (and its drain of the queued samples) — no
    // cluster that the machine does not explain, and the plant keeps its schedule: no schedule
    // slip and no wake-up later than PLANT_LATE_MAX_NS unless the machine withheld the plant.
    // (A killed monitor's successor records from the tick after its predecessor's last,
    // which says nothing about when it started: a second covers the restart delay and the
    // start-up, its read of the log and its catch-up on the history.)
    let monitor_back = match action {
        Action::Freeze => fault_tick + (freeze_s(roles) * 1e3).round() as u64,
        _ => fault_tick + 1000,
    };
    let monitor_window =
        fault_tick.saturating_sub(ONSET_EARLY_TICKS)..=monitor_back + ONSET_LATE_TICKS;
    if monitor_fault {
        assert_monitor_fault_unnoticed(
            &name,
            &monitor_window,
            &found,
            &explained,
            &judged,
            &late,
            &machine,
        );
    }
    let Some(settle) = settle else {
        panic!(
            "after the {name}, |q̃_v| does not stay below {QV_LIMIT} until the end of the run \
             (fresh tick {fresh}; other clusters: {unrelated:?})"
        );
    };
    let recovery = settle.saturating_sub(fresh);
    assert!(
        recovery <= RECOVERY_BOUND_TICKS,
        "after the {name}, |q̃_v| fell below {QV_LIMIT} for good only at tick {settle}, \
         {recovery} ticks after fresh torque at tick {fresh} (bound {RECOVERY_BOUND_TICKS}); \
         other clusters: {unrelated:?}"
    );
    assert!(
        n.saturating_sub(settle) >= 500,
        "settled at tick {settle}: too close to the end ({n}) for 'stays below' to mean much"
    );
    if plant_killed {
        assert_plant_resynced(&judged);
    }

    if let Some(resume) = resumed_at {
        assert_plant_reanchored(&judged, resume, &summary);
    }

    // The monitor recorded the loss and the recovery, the injected restarts and no others, and
    // no episode that the data does not show.
    let faults =
        faults.unwrap_or_else(|| panic!("summary.json has no `faults` section: {summary:#}"));
    let data = Evidence {
        rows: &rows,
        judged: &judged,
        found: &found,
        explained: &explained,
        cluster: fault_cluster,
        fresh,
        monitor_gap,
        machine: &machine,
    };
    check_episodes(faults, &name, action, roles, &data);
    for role in ["plant", "controller", "observer", "monitor"] {
        assert_eq!(
            role_count(faults, role, "restarts"),
            injected(role),
            "faults.{role}.restarts against the injected kills of the {role}: {faults:#}"
        );
    }
    run.finish();
}
