//! Fault injection with the real binaries (what each failure must do): `scripts/launch.sh`
//! runs the four processes in realtime under `--restart on-failure --restart-delay 0.1` and
//! injects, at a random time T ∈ [1.5, 3.0) s after the plant's tick 0 (≈ tick 1000·T; the test
//! places the fault on the plant's ticks exactly from the launcher's `faults.log` and the State
//! time stamps),
//! * a SIGKILL of each process (plant, controller, observer, monitor), which the launcher
//!   restarts;
//! * a SIGSTOP of each for 300 ms, then SIGCONT;
//! * a SIGKILL of the controller and the observer at once.
//!
//! T comes from a seeded xorshift generator: the suite seed is printed by every test and is
//! taken from `ADRC_FAULT_SEED` when set (decimal or 0x-hex), so a failing draw can be
//! repeated; each test derives its own T from the seed and its name.
//!
//! Every test asserts, from `summary.json`, `ticks.csv`, `timing.csv`, `faults.log` and the
//! run's noise record (what the machine withheld from each process, sampled from `/proc`
//! while the run ran: [`support::noise`]):
//! * **bounds**: the launcher exited 0 (it exits 1 on any commanded or applied torque beyond Γ̄
//!   of law (16), or a failed process); `torque_bound_violations == 0`,
//!   `applied_torque_violations == 0`, and every commanded torque in `ticks.csv` is within Γ̄;
//! * **the plant kept ticking**: `ticks.csv` is well formed and holds every tick 0..=N in
//!   order — except that a killed monitor loses the rows of its down time (one gap), and a
//!   killed plant starts a new run of the horizon at tick 0 (two runs, the second complete);
//! * **exactly the injected restarts**: `faults.log` records a restart of each killed role, once,
//!   and of no other; `summary.json`'s `faults.<role>.restarts` and `plant_restarts` equal the
//!   injected kills per role (a crash loop, or a process that dies again, fails);
//! * **recovery**: the rows the fault disturbed (no torque, or flagged deadline-missed, held,
//!   failsafe or degraded) form one episode starting at the fault's tick, no longer than
//!   [`FAULT_EPISODE_MAX_TICKS`]; from its end (fresh, warm torque again: the "fresh tick")
//!   |q̃_v| returns below 1e-2 within [`RECOVERY_BOUND_TICKS`] and stays below it until the end;
//! * **no excuse without evidence** ([`judge`]): every other disturbance of the loop — a
//!   cluster of bad rows nobody injected — must be the machine's: for every stall in it longer
//!   than a blip, the noise record shows the machine withholding the CPU from the stalled
//!   process for most of the stall. Only such a stall may take |q̃_v| above 1e-2 again after the
//!   recovery, by at most [`judge::EXCUSED_PEAK_MAX`], and only briefly. Blips (one or two late
//!   samples) are counted and bounded. A monitor fault must not disturb the loop at all: no
//!   cluster, no schedule slip and no late plant wake-up around it that the machine does not
//!   explain;
//! * **the monitor recorded the loss and the recovery**: `summary.json`'s `faults` section
//!   (required) holds an episode of the faulted role with the loss and recovery ticks matching
//!   the data, and no episode that the data does not show;
//! * afterwards nothing of the run's prefix is left in `/dev/shm` (`Run::finish`).
//!
//! The scenario is the paper's with its disturbance pulses at half amplitude (3.5e-3 N·m): at
//! full amplitude the 2.5 s and 5.0 s pulses alone take the nominal |q̃_v| to 9.3e-3 and 9.2e-3,
//! within 8 % of the 1e-2 threshold, and a single late estimate during a pulse would fail a
//! recovery check for a reason that has nothing to do with the fault. At half amplitude the
//! nominal peaks are about 4.6e-3.
//!
//! Each test prints a `measured:` line (fault tick, disturbed ticks, recovery ticks, misses,
//! failsafe and degraded ticks, the monitor's episodes, the verdict on every other cluster) for
//! the report.

#[path = "faults/judge.rs"]
mod judge;
mod support;

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::time::Duration;

use adrc_common::config::{Config, Mode};
use judge::{
    clusters_split_at, explains, recovery, resynced, stalls, Cluster, Episode, Machine, Verdict,
    BLIP_TICKS, EPISODE_JOIN_TICKS, MAX_BLIP_ROWS, QV_LIMIT, STARTUP_TICKS,
};
use serde_json::Value;
use support::noise::{NoiseRecord, NoiseSampler, Withheld};
use support::{
    attitude_errors, csv_rows, flag, fnv1a, machine_serial, read_json, read_ticks, scenario,
    suite_seed, wait_for_other_loops, MachineGuard, Run, TickRow, XorShift,
};

/// Horizon of every run, s.
const HORIZON_S: f64 = 6.0;
/// The faults happen at T ∈ [FAULT_FROM_S, FAULT_TO_S).
const FAULT_FROM_S: f64 = 1.5;
const FAULT_TO_S: f64 = 3.0;
/// SIGSTOP duration of a loop process, s.
const FREEZE_S: f64 = 0.3;
/// SIGSTOP duration of the monitor, s: a second, which its queues (4096 samples) hold and the
/// plant must not notice (issue 9).
const MONITOR_FREEZE_S: f64 = 1.0;

/// How long `roles` are frozen for.
fn freeze_s(roles: &[&str]) -> f64 {
    if roles == ["monitor"] {
        MONITOR_FREEZE_S
    } else {
        FREEZE_S
    }
}
/// The launcher's restart delay, s.
const RESTART_DELAY_S: &str = "0.1";
/// Watchdog of one launcher run (a killed plant runs the horizon twice).
const RUN_TIMEOUT: Duration = Duration::from_secs(90);
/// How long a test waits for the loops of other runs on this machine to end before it starts
/// its own (then it proceeds and says so).
const OTHERS_WAIT: Duration = Duration::from_secs(60);

/// Ticks from the fresh tick (the first tick after the fault's episode: torque back, warm
/// estimate, no hold or failsafe) until |q̃_v| < 1e-2 for good.
///
/// Justification. Once fresh torque and a warm estimate are back, the loop is the nominal
/// closed loop again, started from wherever the vehicle tumbled to. Its worst case is the
/// unwinding of law (16) from q̃₀ ≈ −1 (a 360° error: |q̃_v| is small there, but the equilibrium
/// is unstable and the law turns the long way): in-process (`sim`, this scenario) from
/// q̃ = (−0.99999, 0.003, 0.002, 0.002) at rest it takes 1123 ticks, from −0.9999999 1172;
/// a 222.7° error (the paper's start) takes 447, 90°–120° with 15–20 rad/s of spin 325–477
/// (braking 20 rad/s at Γ̄/J ≥ 232 rad/s² takes < 90 ticks). 1500 = 1172 plus ~30 % for the
/// realtime jitter. Measured on this 2-vCPU VM with nothing else running (kill or freeze of the
/// controller or the observer, or both, at 1.5–3 s; a frozen plant): 235–524
/// ticks; a restarted plant's new run settles like the scenario's start, at tick 448.
const RECOVERY_BOUND_TICKS: u64 = 1500;

/// The longest the fault's own episode may last: from its first bad row to the end of its last
/// stall longer than a blip.
/// The longest measured: a 300 ms SIGSTOP of the controller, 302–304 ticks without torque and
/// 42–43 degraded after (the observer re-warms on fresh torque); a kill is ~115 ticks (0.1 s
/// restart delay and the restarted process's start-up). 600 leaves a slow machine's start-up
/// twice the room, and fails a restarted process that keeps falling behind (each stall closer
/// than [`EPISODE_JOIN_TICKS`] joins the episode).
const FAULT_EPISODE_MAX_TICKS: u64 = 600;

/// Where the fault's episode may start, relative to the tick at which the launcher injected the
/// fault (from `faults.log`): the controller's last answer is at most a tick before; a killed
/// observer shows once its last estimate is older than `max_estimate_age_ticks` (20), later on
/// a loaded machine.
const ONSET_EARLY_TICKS: u64 = 30;
const ONSET_LATE_TICKS: u64 = 250;

/// A plant wake-up later than this needs the machine's evidence while a monitor fault is on:
/// the plant sleeps to 100 µs before its tick and spins the rest, and its wake-ups here are
/// ~40 µs late at p50 and rarely past 1 ms; 5 ms is five periods, where the plant would start
/// replaying missed ticks. A monitor that blocked the plant shows as hundreds of ms.
const PLANT_LATE_MAX_NS: u64 = 5_000_000;

/// The monitor's plant-silence rule records a plant episode after this long without a State,
/// ns (the design's figure, 50 ms; the test's own copy, so that loosening the monitor's does
/// not loosen the test).
const PLANT_SILENCE_NS: u64 = 50_000_000;

/// T of the test `name`, s (ms resolution).
fn fault_time(name: &str) -> f64 {
    let mut rng = XorShift::new(suite_seed() ^ fnv1a(name));
    (rng.uniform(FAULT_FROM_S, FAULT_TO_S) * 1000.0).floor() / 1000.0
}

/// The paper scenario, realtime, [`HORIZON_S`], pulses at half amplitude (see the module doc).
fn fault_config() -> Config {
    let mut c = scenario(HORIZON_S, Mode::Realtime);
    c.disturbance.pulse_amplitude_nm *= 0.5;
    c
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Action {
    Kill,
    Freeze,
}

impl Action {
    fn name(self) -> &'static str {
        match self {
            Action::Kill => "kill",
            Action::Freeze => "freeze",
        }
    }
}

/// `tick_lateness_ns` of `timing.csv` per tick (of the last plant run in the file).
fn lateness(out: &Path) -> Vec<(u64, u64)> {
    timing_column(out, "tick_lateness_ns")
}

/// (tick, value) of one column of `timing.csv`, for the last plant run; rows where it is empty
/// (no estimate used, say) are left out.
fn timing_column(out: &Path, name: &str) -> Vec<(u64, u64)> {
    let file = out.join("timing.csv");
    let (header, rows) = csv_rows(&file);
    let col = header
        .split(',')
        .position(|c| c == name)
        .unwrap_or_else(|| panic!("{} has no {name}: {header}", file.display()));
    let mut v: Vec<(u64, u64)> = Vec::new();
    let mut last_tick: Option<u64> = None;
    for r in rows {
        let Some(Ok(t)) = r.first().map(|t| t.parse::<u64>()) else {
            continue;
        };
        if last_tick.is_some_and(|p| t <= p) {
            v.clear(); // a new plant run: keep the last one
        }
        last_tick = Some(t);
        if let Some(Ok(x)) = r.get(col).map(|x| x.parse::<u64>()) {
            v.push((t, x));
        }
    }
    v
}

/// The largest value (a plant wake-up lateness, an estimate age) within ticks [from, to],
/// (tick, ms).
fn worst_lateness(late: &[(u64, u64)], from: u64, to: u64) -> Option<(u64, f64)> {
    late.iter()
        .filter(|(t, _)| (from..=to).contains(t))
        .max_by_key(|(_, l)| *l)
        .map(|&(t, l)| (t, l as f64 * 1e-6))
}

/// CLOCK_REALTIME − CLOCK_MONOTONIC now, ns (to place `faults.log`'s wall-clock stamps on the
/// plant's CLOCK_MONOTONIC time line).
fn realtime_minus_monotonic_ns() -> i128 {
    let mono = adrc_ipc::clock::monotonic_ns() as i128;
    let real = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as i128);
    real - mono
}

/// The plant's tick at which the launcher injected each fault: `(action, role, tick)` for the
/// `kill`, `freeze` and `restart` lines of `faults.log` (`<date +%s.%N> <action> <role> …`):
/// the tick whose State the plant published last before the stamp, plus the periods since
/// (for a stamp in a gap of the rows, or outside them).
///
/// The launcher sleeps T s from the plant's announcement of tick 0, so 1000·T is only an
/// estimate of the fault's tick; the log and the States' time stamps place it exactly. Not
/// k = (stamp − tick 0)/h: a plant that slipped its schedule (`catch_up_ticks`; dozens of
/// times on a loaded machine) is behind that by every slip.
fn logged_fault_ticks(out: &Path, period_s: f64) -> Vec<(String, String, i64)> {
    let (header, rows) = csv_rows(&out.join("timing.csv"));
    let col = header
        .split(',')
        .position(|c| c == "state_publish_ns")
        .expect("timing.csv has state_publish_ns");
    // (publish, tick) in the order written, which is the order published.
    let published: Vec<(i128, i128)> = rows
        .iter()
        .filter_map(|r| {
            let tick = r.first()?.parse::<i128>().ok()?;
            let publish = r.get(col)?.parse::<i128>().ok()?;
            Some((publish, tick))
        })
        .collect();
    let Some(&first) = published.first() else {
        return Vec::new();
    };
    let period_ns = (period_s * 1e9).round() as i128;
    let offset = realtime_minus_monotonic_ns();
    let log = std::fs::read_to_string(out.join("faults.log")).unwrap_or_default();
    log.lines()
        .filter_map(|l| {
            let mut f = l.split_whitespace();
            let stamp = f.next()?;
            let (action, role) = (f.next()?.to_string(), f.next()?.to_string());
            let (secs, frac) = stamp.split_once('.')?;
            let frac = format!("{frac:0<9}");
            let wall =
                secs.parse::<i128>().ok()? * 1_000_000_000 + frac[..9].parse::<i128>().ok()?;
            let mono = wall - offset;
            let n = published.partition_point(|&(p, _)| p <= mono);
            let (p, k) = if n == 0 { first } else { published[n - 1] };
            let tick = k + (mono - p).div_euclid(period_ns);
            Some((action, role, i64::try_from(tick).ok()?))
        })
        .collect()
}

/// The tick of the launcher's `action` on `role` ([`logged_fault_ticks`]), for a run of
/// [`fault_config`].
fn logged_fault_tick(out: &Path, action: &str, role: &str) -> u64 {
    let logged = logged_fault_ticks(out, fault_config().scenario.period_s);
    logged
        .iter()
        .find(|(a, r, _)| a == action && r == role)
        .map(|&(_, _, k)| u64::try_from(k).unwrap_or(0))
        .unwrap_or_else(|| panic!("faults.log has no {action} of {role}: {logged:?}"))
}

/// The episodes of `summary.json`'s `faults.<role>.episodes`, in order (none when the role
/// has no record).
fn episodes(faults: &Value, role: &str) -> Vec<Episode> {
    faults
        .get(role)
        .and_then(|r| r.get("episodes"))
        .and_then(Value::as_array)
        .map(|eps| {
            eps.iter()
                .filter_map(|e| {
                    Some(Episode {
                        lost: e.get("lost_tick")?.as_u64()?,
                        recovered: e.get("recovered_tick").and_then(Value::as_u64),
                    })
                })
                .collect()
        })
        .unwrap_or_default()
}

/// `faults.<role>.<key>`, which must be there: a record without its counts fails, it does not
/// read as zero.
fn role_count(faults: &Value, role: &str, key: &str) -> u64 {
    faults
        .get(role)
        .and_then(|r| r.get(key))
        .and_then(Value::as_u64)
        .unwrap_or_else(|| panic!("summary.json has no integer faults.{role}.{key}: {faults:#}"))
}

fn u64_of(summary: &Value, key: &str) -> u64 {
    summary
        .get(key)
        .and_then(Value::as_u64)
        .unwrap_or_else(|| panic!("summary.json has no integer `{key}`: {summary:#}"))
}

/// `pids/<role>.pid` names a live successor, not the process the launcher's `faults.log`
/// says it hit with `action` (`kill` or `restart`).
fn assert_pid_file_follows(out: &Path, action: &str, role: &str, log: &str) {
    let hit = log
        .lines()
        .find(|l| l.contains(&format!(" {action} {role} pid=")))
        .and_then(|l| l.rsplit("pid=").next())
        .map(|p| p.trim().to_string())
        .unwrap_or_else(|| panic!("faults.log does not record the {action} of {role}:\n{log}"));
    let current = std::fs::read_to_string(out.join(format!("pids/{role}.pid")))
        .unwrap_or_default()
        .trim()
        .to_string();
    assert!(
        !current.is_empty() && current != hit,
        "pids/{role}.pid holds {current:?}, the {action} hit {hit}"
    );
}

/// Waits (up to [`OTHERS_WAIT`]) until no other loop runs on this machine; notes any left.
fn wait_for_quiet_machine(run: &Run) {
    let others = wait_for_other_loops(&run.prefix, OTHERS_WAIT);
    if !others.is_empty() {
        eprintln!("note: other loops share this machine's 2 vCPUs during the run: {others:?}");
    }
}

/// Runs `scripts/launch.sh` with `faults` to completion (exit 0 required) into `<run>/launch`,
/// with the machine's noise record of the run beside it.
fn launch(run: &mut Run, config: &Path, faults: &[String]) -> (PathBuf, NoiseRecord) {
    let mut extra: Vec<OsString> = vec![
        "--restart".into(),
        "on-failure".into(),
        "--restart-delay".into(),
        RESTART_DELAY_S.into(),
    ];
    for f in faults {
        extra.extend(["--fault".into(), f.into()]);
    }
    let what = format!("launch.sh {faults:?} (1: a process failed or a torque bound was violated)");
    let sampler = NoiseSampler::start(run.path("launch").join("pids"));
    let out = run.launch(config, extra, RUN_TIMEOUT, &what);
    let noise = sampler.stop();
    // Kept with the run directory when the test fails.
    if let Err(e) = noise.write_csv(&out.join("noise.csv")) {
        eprintln!("note: cannot write noise.csv: {e}");
    }
    (out, noise)
}

/// The start of every test that runs a loop: the machine to itself (no other test of this kind,
/// no other loop left running), a run of its own prefix, and `config` written into it.
fn quiet_run(name: &str, config: &Config) -> (MachineGuard, Run, PathBuf) {
    let serial = machine_serial();
    let run = Run::new(name);
    wait_for_quiet_machine(&run);
    let config_path = run.write_config("config.toml", config);
    (serial, run, config_path)
}

/// One fault test: `action` on every role of `roles` at the test's T.
fn fault_test(action: Action, roles: &[&str]) {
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
    let segments = rows.last().map_or(0, |r| r.segment + 1);
    let ticks_of = |seg: usize| -> Vec<u64> {
        rows.iter()
            .filter(|r| r.segment == seg)
            .map(|r| r.tick)
            .collect()
    };
    let all: Vec<u64> = (0..=n).collect();
    let mut monitor_gap: Option<(u64, u64)> = None;
    if plant_killed {
        assert_eq!(
            segments, 2,
            "a killed plant restarts once with a new run from tick 0: {segments} runs in \
             ticks.csv"
        );
        let first = ticks_of(0);
        let k = *first.last().expect("rows before the kill");
        assert_eq!(
            first,
            (0..=k).collect::<Vec<_>>(),
            "the first plant run has gaps"
        );
        assert_eq!(
            ticks_of(1),
            all,
            "the restarted plant's run must have every tick"
        );
    } else {
        assert_eq!(
            segments, 1,
            "the plant restarted although it was not killed"
        );
        let ticks = ticks_of(0);
        if monitor_killed {
            // The publishers' history covers a monitor's down time (issue 9): the restarted
            // monitor appends what its predecessor had not recorded, so nothing is lost.
            assert_eq!(
                ticks, all,
                "a killed and restarted monitor must lose no tick: ticks.csv must hold every \
                 tick 0..={n} once, in order"
            );
            assert_eq!(
                u64_of(&summary, "lost_ticks"),
                0,
                "lost_ticks of a killed and restarted monitor"
            );
            // Its episode runs from the first tick after the log's last to the first the
            // restarted one recorded: the same tick, as nothing was missed.
            let eps = summary
                .get("faults")
                .map(|f| episodes(f, "monitor"))
                .unwrap_or_default();
            let e = eps
                .first()
                .unwrap_or_else(|| panic!("no monitor episode in summary.json: {summary:#}"));
            assert_eq!(
                e.recovered,
                Some(e.lost),
                "the restarted monitor's first recorded tick must follow its predecessor's \
                 last: {eps:?}"
            );
            monitor_gap = Some((e.lost - 1, e.lost));
        } else {
            assert_eq!(
                ticks, all,
                "ticks.csv must hold every tick 0..={n} in order"
            );
            assert_eq!(u64_of(&summary, "lost_ticks"), 0, "lost_ticks");
        }
    }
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
    let eps: Vec<String> = ["plant", "controller", "observer", "monitor"]
        .iter()
        .filter_map(|r| {
            let e = faults.map(|f| episodes(f, r)).unwrap_or_default();
            (!e.is_empty()).then(|| {
                let list: Vec<String> = e
                    .iter()
                    .map(|e| {
                        format!(
                            "{}-{}",
                            e.lost,
                            e.recovered.map_or("none".to_string(), |k| k.to_string())
                        )
                    })
                    .collect();
                format!("{r}[{}]", list.join(","))
            })
        })
        .collect();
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
        let window = &monitor_window;
        let noticed: Vec<Cluster> = found
            .iter()
            .filter(|c| window.contains(&c.first) || window.contains(&c.last))
            .filter(|c| !explained.contains(c))
            .copied()
            .collect();
        assert!(
            noticed.is_empty(),
            "a {name} must change nothing for the loop, yet it shows clusters {noticed:?} \
             within ticks {window:?} that the machine does not explain"
        );
        let slipped: Vec<u64> = judged
            .iter()
            .filter(|r| window.contains(&r.tick) && r.flags & flag::SCHEDULE_SLIPPED != 0)
            .map(|r| r.tick)
            .collect();
        let late_wakeups: Vec<(u64, u64)> = late
            .iter()
            .filter(|(k, ns)| {
                window.contains(k) && (*ns > PLANT_LATE_MAX_NS || slipped.contains(k))
            })
            .copied()
            .collect();
        for &(k, ns) in &late_wakeups {
            let (ok, w) = machine.explains_plant_lateness(k, ns);
            assert!(
                ok,
                "during the {name} the plant woke {:.1} ms late at tick {k} (schedule slips in \
                 the window: {slipped:?}), and the machine withheld it only {w}: a monitor \
                 fault must not hold the plant up",
                ns as f64 * 1e-6
            );
        }
        for &k in &slipped {
            assert!(
                late_wakeups.iter().any(|&(t, _)| t == k),
                "the plant slipped its schedule at tick {k} during the {name} and timing.csv has \
                 no lateness for it"
            );
        }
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
        // Controller and observer resynced on the new epoch: a torque on every row and the
        // feedforward from the first ticks on. (Later, a stall of this VM may lose a torque or
        // an estimate; the evidence rule above judges those.)
        let start = |r: &&TickRow| r.tick < STARTUP_TICKS;
        let without: Vec<u64> = judged
            .iter()
            .filter(start)
            .filter(|r| !r.has_torque())
            .map(|r| r.tick)
            .collect();
        let degraded: Vec<u64> = judged
            .iter()
            .filter(start)
            .filter(|r| r.flags & flag::DEGRADED != 0)
            .map(|r| r.tick)
            .collect();
        assert!(
            resynced(&without),
            "the restarted plant's first {STARTUP_TICKS} ticks have rows without torque \
             {without:?} (the controller did not resync)"
        );
        // The ESO's first estimates may be a few ticks behind the plant's first States.
        let late: Vec<u64> = degraded.iter().copied().filter(|&k| k >= 5).collect();
        assert!(
            resynced(&late),
            "the restarted plant's run has degraded ticks {degraded:?} (the observer did not \
             resync)"
        );
    }

    if let Some(resume) = resumed_at {
        // Back from the freeze, FREEZE_S behind (≫ catch_up_ticks periods): the plant started
        // the late tick at once and kept the period from there, flagging that tick. Stopped
        // while it slept for tick k, it wakes into k already late (its slot was computed before
        // the sleep) and re-anchors at k + 1; stopped anywhere else, at k.
        let slipped: Vec<u64> = judged
            .iter()
            .filter(|r| r.flags & flag::SCHEDULE_SLIPPED != 0)
            .map(|r| r.tick)
            .collect();
        assert!(
            slipped.contains(&resume) || slipped.contains(&(resume + 1)),
            "the plant resumed {:.0} ms late at tick {resume} but did not re-anchor its schedule \
             there or at the next tick (SCHEDULE_SLIPPED at {slipped:?})",
            FREEZE_S * 1e3
        );
        assert_eq!(
            u64_of(&summary, "schedule_slips"),
            slipped.len() as u64,
            "schedule_slips of summary.json against the flags of ticks.csv"
        );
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

/// The pinned CPU of each role of the noise record (`runtime.<role>.core`).
fn role_cpus(config: &Config) -> [Option<usize>; 4] {
    let r = &config.runtime;
    [
        r.plant.core,
        r.controller.core,
        r.observer.core,
        r.monitor.core,
    ]
}

/// `faults.log` restarted each role exactly `expected(role)` times, each for a SIGKILL (status
/// 137): a process that died again, or a crash loop the launcher papered over, fails.
fn assert_restarts_logged(log: &str, expected: &dyn Fn(&str) -> u64) {
    for role in ["plant", "controller", "observer", "monitor"] {
        let restarts: Vec<&str> = log
            .lines()
            .filter(|l| l.contains(&format!(" restart {role} status=")))
            .collect();
        assert_eq!(
            restarts.len() as u64,
            expected(role),
            "faults.log restarted the {role} {} times, {} injected:\n{log}",
            restarts.len(),
            expected(role)
        );
        for l in restarts {
            assert!(
                l.ends_with("status=137"),
                "the {role} was restarted after exiting on its own, not after the injected \
                 SIGKILL: {l}"
            );
        }
    }
}

/// The verdicts on the clusters nobody injected, for a message.
fn describe_verdicts(
    verdicts: &[(Cluster, Vec<Verdict>)],
    late: &[(u64, u64)],
    machine: &Machine,
) -> String {
    if verdicts.is_empty() {
        return String::new();
    }
    let list: Vec<String> = verdicts
        .iter()
        .map(|(c, v)| {
            let why: Vec<String> = v.iter().map(ToString::to_string).collect();
            let worst = worst_lateness(late, c.first.saturating_sub(60), c.last)
                .map_or("?".to_string(), |(k, ms)| format!("{ms:.1} ms at tick {k}"));
            let plant = machine
                .time_of(c.first.saturating_sub(60))
                .zip(machine.time_of(c.last))
                .map_or(Withheld::Unknown, |(a, b)| machine.withheld("plant", a, b));
            format!(
                "{}..={} ({} bad rows; {}; plant wake-up worst {worst}, plant {plant})",
                c.first,
                c.last,
                c.bad_rows,
                if why.is_empty() {
                    "blips only".to_string()
                } else {
                    why.join(", ")
                }
            )
        })
        .collect();
    format!(" | other clusters (not injected): {}", list.join("; "))
}

/// What the data of a run shows, for judging the monitor's record of it.
struct Evidence<'a> {
    /// Every row of `ticks.csv`.
    rows: &'a [TickRow],
    /// The rows of the judged plant run.
    judged: &'a [TickRow],
    /// Clusters of bad rows in the judged plant run.
    found: &'a [Cluster],
    /// The clusters of `found` nobody injected that the machine explains.
    explained: &'a [Cluster],
    /// The fault's own cluster, where the data shows one.
    cluster: Option<Cluster>,
    /// The first row with fresh torque after the fault.
    fresh: u64,
    /// A killed monitor's last tick in the log and its successor's first (consecutive: the
    /// history fills the down time).
    monitor_gap: Option<(u64, u64)>,
    machine: &'a Machine<'a>,
}

/// The `faults` section agrees with the data: each faulted role has an episode matching the
/// fault, and every other episode of every role is one the data shows and the machine
/// explains (a stall it withheld the CPU for, or a plant it left unscheduled past the
/// monitor's silence threshold).
fn check_episodes(faults: &Value, name: &str, action: Action, roles: &[&str], data: &Evidence) {
    let (cluster, fresh, monitor_gap) = (data.cluster, data.fresh, data.monitor_gap);
    let last_tick = data.judged.last().map_or(0, |r| r.tick);
    let matching = |role: &str, e: &Episode| -> bool {
        if !roles.contains(&role) || (action == Action::Freeze && role == "monitor") {
            // A frozen monitor cannot see its own freeze.
            return false;
        }
        match (role, action) {
            ("plant", Action::Kill) => {
                let last_old = data
                    .rows
                    .iter()
                    .filter(|r| r.segment == 0)
                    .map(|r| r.tick)
                    .max()
                    .unwrap_or(0);
                e.lost.abs_diff(last_old + 1) <= 5 && e.recovered == Some(0)
            }
            ("monitor", Action::Kill) => {
                let (a, b) = monitor_gap.unwrap_or((0, 0));
                e.lost == a + 1 && e.recovered == Some(b)
            }
            ("plant", Action::Freeze) => {
                e.lost.abs_diff(fresh) <= 400 && e.recovered.is_some_and(|k| k <= fresh + 5)
            }
            _ => {
                let c = cluster.expect("the fault's episode in the data");
                explains(&c, e) && e.recovered.is_some()
            }
        }
    };
    // A plant the machine left unscheduled for the monitor's silence threshold: one late
    // wake-up (seen in CI: 70.9 ms at tick 465 of a monitor freeze), no bad row.
    let plant_unscheduled = |e: &Episode| -> bool {
        e.recovered.is_some()
            && data
                .machine
                .late
                .iter()
                .filter(|(k, ns)| {
                    (e.lost.saturating_sub(2)..=e.lost + 2).contains(k)
                        && 2 * *ns >= PLANT_SILENCE_NS
                })
                .any(|&(k, ns)| data.machine.explains_plant_lateness(k, ns).0)
    };
    for role in ["plant", "controller", "observer", "monitor"] {
        let eps = episodes(faults, role);
        for e in &eps {
            if matching(role, e) {
                continue;
            }
            if role == "plant" && plant_unscheduled(e) {
                continue;
            }
            let by_machine = data.explained.iter().find(|c| explains(c, e));
            let Some(c) = by_machine else {
                panic!(
                    "after the {name}, summary.json records a {role} episode {e:?} that is \
                     neither the injected fault nor a stall the data shows and the machine \
                     explains (clusters {:?}, the machine's {:?}):\n{faults:#}",
                    data.found, data.explained
                );
            };
            assert!(
                e.recovered.is_some() || c.last + EPISODE_JOIN_TICKS >= last_tick,
                "the {role} episode {e:?} was left open, but its bad rows end at {} of \
                 {last_tick}",
                c.last
            );
        }
        let recovered = eps.iter().filter(|e| e.recovered.is_some()).count() as u64;
        assert_eq!(
            role_count(faults, role, "recoveries"),
            recovered,
            "faults.{role}.recoveries against its recovered episodes {eps:?}"
        );
        if matching_expected(role, action, roles) {
            assert!(
                eps.iter().any(|e| matching(role, e)),
                "summary.json's faults.{role} does not record the {name} (loss and recovery) \
                 matching the data (episode in ticks.csv: {cluster:?}, fresh tick {fresh}, \
                 monitor gap {monitor_gap:?}): {eps:?}\n{faults:#}"
            );
        }
        if action == Action::Freeze && roles == ["monitor"] && role == "monitor" {
            assert!(
                eps.is_empty(),
                "a frozen monitor recorded episodes of itself {eps:?}"
            );
        }
    }
}

/// Whether the monitor must record an episode of `role` for this fault.
fn matching_expected(role: &str, action: Action, roles: &[&str]) -> bool {
    roles.contains(&role) && !(action == Action::Freeze && role == "monitor")
}

#[test]
fn sigkill_of_the_controller_then_restart() {
    fault_test(Action::Kill, &["controller"]);
}

#[test]
fn sigkill_of_the_observer_then_restart() {
    fault_test(Action::Kill, &["observer"]);
}

#[test]
fn sigkill_of_the_plant_then_restart() {
    fault_test(Action::Kill, &["plant"]);
}

#[test]
fn sigkill_of_the_monitor_then_restart() {
    fault_test(Action::Kill, &["monitor"]);
}

#[test]
fn sigstop_of_the_controller_for_300_ms() {
    fault_test(Action::Freeze, &["controller"]);
}

#[test]
fn sigstop_of_the_observer_for_300_ms() {
    fault_test(Action::Freeze, &["observer"]);
}

#[test]
fn sigstop_of_the_plant_for_300_ms() {
    fault_test(Action::Freeze, &["plant"]);
}

#[test]
fn sigstop_of_the_monitor_for_1_s() {
    fault_test(Action::Freeze, &["monitor"]);
}

#[test]
fn sigkill_of_controller_and_observer_at_once() {
    fault_test(Action::Kill, &["controller", "observer"]);
}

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
