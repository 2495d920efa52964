//! Fault injection with the real binaries (issue 4, DESIGN §5): `scripts/launch.sh` runs the
//! four processes in realtime under `--restart on-failure --restart-delay 0.1` and injects, at a
//! random time T ∈ [1.5, 3.0) s after the plant's tick 0 (≈ tick 1000·T; the test places the
//! fault on the plant's ticks exactly from the launcher's `faults.log` and the State time
//! stamps),
//! * a SIGKILL of each process (plant, controller, observer, monitor), which the launcher
//!   restarts;
//! * a SIGSTOP of each for 300 ms, then SIGCONT;
//! * a SIGKILL of the controller and the observer at once.
//!
//! T comes from a seeded xorshift generator: the suite seed is printed by every test and is
//! taken from `ADRC_FAULT_SEED` when set (decimal or 0x-hex), so a failing draw can be
//! repeated; each test derives its own T from the seed and its name.
//!
//! Every test asserts, from `summary.json` and `ticks.csv`:
//! * **bounds**: the launcher exited 0 (it exits 1 on any commanded or applied torque beyond Γ̄
//!   of law (16), or a failed process); `torque_bound_violations == 0`,
//!   `applied_torque_violations == 0`, and every commanded torque in `ticks.csv` is within Γ̄;
//! * **the plant kept ticking**: `ticks.csv` is well formed (one header, every line complete,
//!   ticks strictly increasing) and holds every tick 0..=N in order — except that a killed
//!   monitor loses the rows it had not flushed plus its down time (one gap, then the restarted
//!   monitor records to the end), and a killed plant starts a new run of the horizon at tick 0
//!   (two runs, the second complete, `plant_restarts ≥ 1`, controller and observer answering
//!   every tick of it);
//! * **recovery**: the rows the fault disturbed (no torque, or flagged deadline-missed, held,
//!   failsafe or degraded) form one episode starting at the fault's tick; from its end (fresh, warm torque
//!   again: the "fresh tick") |q̃_v| returns below 1e-2 within [`RECOVERY_BOUND_TICKS`] and
//!   stays below it until the end of the run (on rows without a torque q̃ is computed from q and
//!   the interpolated q_d: an isolated deadline miss is no excursion). An excursion caused by a
//!   later, separate loss episode that nobody injected (this VM stalls the plant for ms now and
//!   then, see [`recovery`]) is printed and not counted, unless `ADRC_FAULT_STRICT=1`. A monitor
//!   fault must not disturb the loop: no episode of 3 or more bad rows around it;
//! * **the monitor recorded the loss and the recovery**: `summary.json`'s `faults` section
//!   holds an episode of the faulted role with the loss and recovery ticks matching the data
//!   (without a `faults` section, the flags and `timing.csv` are the evidence);
//! * afterwards nothing of the run's prefix is left in `/dev/shm` (`Run::finish`).
//!
//! The scenario is the paper's with its disturbance pulses at half amplitude (3.5e-3 N·m): at
//! full amplitude the 2.5 s and 5.0 s pulses alone take the nominal |q̃_v| to 9.3e-3 and 9.2e-3,
//! within 8 % of the 1e-2 threshold, and a single late estimate during a pulse (seen in a run
//! with no fault active at that time: 1.03e-2 at t = 5.2 s) would fail a recovery check for a
//! reason that has nothing to do with the fault. At half amplitude the nominal peaks are about
//! 4.6e-3.
//!
//! Each test prints a `measured:` line (fault tick, disturbed ticks, recovery ticks, misses,
//! failsafe and degraded ticks, the monitor's episodes) for the report.

mod support;

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::time::Duration;

use adrc_common::config::{Config, Law, Mode};
use serde_json::Value;
use support::{
    attitude_errors, csv_rows, flag, fnv1a, machine_serial, read_json, read_ticks, scenario,
    start_loop, wait_for_other_loops, MachineGuard, Run, TickRow, XorShift,
};

/// Horizon of every run, s.
const HORIZON_S: f64 = 6.0;
/// The faults happen at T ∈ [FAULT_FROM_S, FAULT_TO_S).
const FAULT_FROM_S: f64 = 1.5;
const FAULT_TO_S: f64 = 3.0;
/// SIGSTOP duration, s.
const FREEZE_S: f64 = 0.3;
/// The launcher's restart delay, s.
const RESTART_DELAY_S: &str = "0.1";
/// Watchdog of one launcher run (a killed plant runs the horizon twice).
const RUN_TIMEOUT: Duration = Duration::from_secs(90);
/// How long a test waits for the loops of other runs on this machine to end before it starts
/// its own (then it proceeds and says so).
const OTHERS_WAIT: Duration = Duration::from_secs(60);
/// |q̃_v| the attitude error must return below and stay below.
const QV_LIMIT: f64 = 1e-2;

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

/// Rows a killed and restarted monitor may lose (about a second, issue 4).
const MAX_MONITOR_GAP_TICKS: u64 = 1000;
/// Bad rows closer than this belong to one episode.
const EPISODE_JOIN_TICKS: u64 = 200;
/// Rows before this tick are the start-up transient (tick 0 has no estimate yet).
const STARTUP_TICKS: u64 = 100;
/// Where the fault's episode may start, relative to the tick at which the launcher injected the
/// fault (from `faults.log`): the controller's last answer is at most a tick before; a killed
/// observer shows once its last estimate is older than `max_estimate_age_ticks` (20), later on
/// a loaded machine.
const ONSET_EARLY_TICKS: u64 = 30;
const ONSET_LATE_TICKS: u64 = 250;

/// The suite seed: `ADRC_FAULT_SEED`, or the clock.
fn suite_seed() -> u64 {
    static SEED: OnceLock<u64> = OnceLock::new();
    *SEED.get_or_init(|| match std::env::var("ADRC_FAULT_SEED") {
        Ok(s) => {
            let s = s.trim();
            let parsed = match s.strip_prefix("0x") {
                Some(hex) => u64::from_str_radix(hex, 16),
                None => s.parse(),
            };
            parsed.unwrap_or_else(|_| panic!("ADRC_FAULT_SEED={s:?} is not a number"))
        }
        Err(_) => std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(1, |d| d.as_nanos() as u64),
    })
}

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

/// A bad row: the fault shows in it.
fn is_bad(r: &TickRow) -> bool {
    let f = flag::DEADLINE_MISSED | flag::TORQUE_HELD | flag::FAILSAFE | flag::DEGRADED;
    !r.has_torque() || r.flags & f != 0
}

/// Consecutive bad rows (closer than [`EPISODE_JOIN_TICKS`]) after the start-up transient.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Cluster {
    first: u64,
    last: u64,
    bad_rows: u64,
}

fn clusters(rows: &[TickRow]) -> Vec<Cluster> {
    clusters_split_at(rows, None)
}

/// The monitor's plant-silence threshold, ms.
const PLANT_SILENCE_MS: f64 = adrc_monitor::faults::PLANT_SILENCE_NS as f64 * 1e-6;

/// A plant wake-up this late (ms) is the plant catching up, as the monitor judges it
/// (`adrc_monitor::faults::CATCH_UP_TICKS` periods of the 1 kHz loop).
const CATCH_UP_MS: f64 = adrc_monitor::faults::CATCH_UP_TICKS as f64;

/// Bad rows in a row that the monitor calls a loss (`adrc_monitor::faults::LOSS_RUN_TICKS`):
/// fewer are this VM's jitter (a single late torque), not a process that failed to resync.
const LOSS_RUN_TICKS: u64 = adrc_monitor::faults::LOSS_RUN_TICKS;

/// The bad ticks (ascending) at the start of a new plant run are jitter, not a process that
/// failed to resync: no run the monitor would call a loss, at most LOSS_RUN_TICKS of them in
/// all (a single late sample now and then), and not tick 0 itself.
fn resynced(bad: &[u64]) -> bool {
    longest_run(bad) < LOSS_RUN_TICKS
        && bad.len() as u64 <= LOSS_RUN_TICKS
        && bad.first() != Some(&0)
}

/// The longest run of consecutive ticks in `ticks` (ascending).
fn longest_run(ticks: &[u64]) -> u64 {
    let (mut best, mut run) = (0, 0);
    for (i, &k) in ticks.iter().enumerate() {
        run = if i > 0 && ticks[i - 1] + 1 == k {
            run + 1
        } else {
            1
        };
        best = best.max(run);
    }
    best
}

/// [`clusters`], but bad rows from tick `split` on never join a cluster that ended before it
/// (a run of bad rows through the split stays one): a fault's own episode starts where the
/// fault could start it, not at bad rows this VM's jitter left shortly before (on a loaded
/// machine those come every few hundred ticks).
fn clusters_split_at(rows: &[TickRow], split: Option<u64>) -> Vec<Cluster> {
    let mut out: Vec<Cluster> = Vec::new();
    for r in rows.iter().filter(|r| r.tick >= STARTUP_TICKS && is_bad(r)) {
        // The cluster ended before the split, this row is past it, and good rows lie between.
        let crosses =
            |c: &Cluster| split.is_some_and(|s| c.last < s && s <= r.tick && c.last + 1 < r.tick);
        match out.last_mut() {
            Some(c) if r.tick <= c.last + EPISODE_JOIN_TICKS && !crosses(c) => {
                c.last = r.tick;
                c.bad_rows += 1;
            }
            _ => out.push(Cluster {
                first: r.tick,
                last: r.tick,
                bad_rows: 1,
            }),
        }
    }
    out
}

/// An excursion of |q̃_v| above 1e-2 after the recovery, with the separate loss episode that
/// caused it.
#[derive(Debug, Clone, Copy)]
struct Excursion {
    first: u64,
    last: u64,
    peak: f64,
    cause: Cluster,
}

/// Whether excursions caused by a later, separate episode fail the test
/// (`ADRC_FAULT_STRICT=1`).
fn strict() -> bool {
    std::env::var("ADRC_FAULT_STRICT").is_ok_and(|v| v == "1")
}

/// The recovery: the first tick s ≥ `fresh` with |q̃_v| < 1e-2 (rows without a torque
/// included, their q̃ from the interpolated q_d: [`attitude_errors`]) from which it stays below
/// until the end of the run — except for excursions that a *separate* loss episode of `others`
/// explains (it began after s, at the latest 5 ticks after the excursion did, and the
/// excursion began during it or within 50 ticks of its end): those are returned, to be
/// printed, and do not count against the recovery unless `strict`. On this VM such episodes
/// happen without any injected fault: a vCPU is descheduled for several ms, the controller
/// misses ticks or the observer falls behind and is not warm again for 40 ticks; without the
/// feedforward |q̃_v| leaves 1e-2 for ~300 ticks.
fn recovery(
    rows: &[TickRow],
    fresh: u64,
    others: &[Cluster],
    strict: bool,
) -> (Option<u64>, Vec<Excursion>) {
    let qv = attitude_errors(rows);
    let below = |e: f64| e < QV_LIMIT;
    let mut settle: Option<u64> = None;
    let mut excused: Vec<Excursion> = Vec::new();
    let mut i = rows
        .iter()
        .position(|r| r.tick >= fresh)
        .unwrap_or(rows.len());
    while i < rows.len() {
        if below(qv[i]) {
            settle.get_or_insert(rows[i].tick);
            i += 1;
            continue;
        }
        let start = i;
        let mut peak = 0.0_f64;
        while i < rows.len() && !below(qv[i]) {
            peak = peak.max(if qv[i].is_nan() { f64::INFINITY } else { qv[i] });
            i += 1;
        }
        let (first, last) = (rows[start].tick, rows[i - 1].tick);
        let cause = settle.filter(|_| !strict).and_then(|s| {
            others
                .iter()
                .find(|c| c.first >= s && c.first <= first + 5 && first <= c.last + 50)
                .copied()
        });
        match cause {
            Some(cause) => excused.push(Excursion {
                first,
                last,
                peak,
                cause,
            }),
            None => {
                settle = None;
                excused.clear();
            }
        }
    }
    (settle, excused)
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

/// One episode of `summary.json`'s `faults.<role>.episodes`.
#[derive(Debug, Clone, Copy)]
struct Episode {
    lost: u64,
    recovered: Option<u64>,
}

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

/// `faults.<role>.<key>` (0 when absent).
fn role_count(faults: &Value, role: &str, key: &str) -> u64 {
    faults
        .get(role)
        .and_then(|r| r.get(key))
        .and_then(Value::as_u64)
        .unwrap_or(0)
}

fn u64_of(summary: &Value, key: &str) -> u64 {
    summary
        .get(key)
        .and_then(Value::as_u64)
        .unwrap_or_else(|| panic!("summary.json has no integer `{key}`: {summary:#}"))
}

/// Runs `scripts/launch.sh` with `faults` to completion (exit 0 required) into `<run>/launch`.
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

fn launch(run: &mut Run, config: &Path, faults: &[String]) -> PathBuf {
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
    run.launch(config, extra, RUN_TIMEOUT, &what)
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
            Action::Freeze => format!("freeze:{r}@k{}+{FREEZE_S}", (t * 1000.0).round()),
        })
        .collect();
    let out = launch(&mut run, &config_path, &specs);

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

    // The launcher logged the fault (and, for a kill, the restart).
    let log = std::fs::read_to_string(out.join("faults.log")).unwrap_or_default();
    for r in roles {
        assert!(
            log.contains(&format!("{} {r} pid=", action.name())),
            "faults.log does not record the {} of {r}:\n{log}",
            action.name()
        );
        if action == Action::Kill {
            assert!(
                log.contains(&format!("restart {r} status=137")),
                "faults.log does not record the restart of the killed {r}:\n{log}"
            );
            assert_pid_file_follows(&out, "kill", r, &log);
        }
    }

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
        assert!(
            u64_of(&summary, "plant_restarts") >= 1,
            "plant_restarts: {summary:#}"
        );
    } else {
        assert_eq!(
            segments, 1,
            "the plant restarted although it was not killed"
        );
        assert_eq!(
            u64_of(&summary, "plant_restarts"),
            0,
            "plant_restarts: {summary:#}"
        );
        let ticks = ticks_of(0);
        if monitor_killed {
            assert_eq!(
                ticks.first(),
                Some(&0),
                "ticks.csv does not start at tick 0"
            );
            assert_eq!(
                ticks.last(),
                Some(&n),
                "the restarted monitor did not record to the end"
            );
            let gaps: Vec<(u64, u64)> = ticks
                .windows(2)
                .filter(|w| w[1] != w[0] + 1)
                .map(|w| (w[0], w[1]))
                .collect();
            assert!(
                gaps.len() <= 1,
                "a killed monitor loses one stretch of rows, not several: gaps {gaps:?}"
            );
            monitor_gap = gaps.first().copied();
            // The restarted monitor read the earlier rows back: its summary covers the file,
            // and the rows nobody recorded are lost ticks.
            assert_eq!(
                u64_of(&summary, "ticks"),
                rows.len() as u64,
                "summary.json of the restarted monitor does not cover all of ticks.csv"
            );
            assert_eq!(
                u64_of(&summary, "lost_ticks"),
                monitor_gap.map_or(0, |(a, b)| b - a - 1),
                "lost_ticks against the gap in ticks.csv {monitor_gap:?}"
            );
            // What a killed monitor loses: the rows it had not flushed (it flushes at least
            // every 0.25 s) and those of its down time (the 0.1 s restart delay and its
            // start-up); the issue allows about a second.
            if let Some((a, b)) = monitor_gap {
                assert!(
                    b - a - 1 <= MAX_MONITOR_GAP_TICKS,
                    "the killed monitor lost ticks {}..={} ({} rows, more than \
                     {MAX_MONITOR_GAP_TICKS})",
                    a + 1,
                    b - 1,
                    b - a - 1
                );
            }
        } else {
            assert_eq!(
                ticks, all,
                "ticks.csv must hold every tick 0..={n} in order"
            );
        }
    }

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
    let estimate_age = timing_column(&out, "estimate_age_ns");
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
                     torque, missed, held, failsafe or degraded within {window:?}); episodes \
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
    let (settle, excused) = recovery(&judged, fresh, &unrelated, strict());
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
    eprintln!(
        "measured: {name} T={t:.3}s fault_tick={fault_tick} disturbed={} fresh_tick={fresh} \
         settle_tick={} recovery_ticks={} (bound {RECOVERY_BOUND_TICKS}) deadline_misses={} \
         failsafe_ticks={} degraded_ticks={} ticks_without_torque={} lost_ticks={} \
         plant_restarts={} schedule_slips={} rows={} monitor_gap={monitor_gap:?} episodes: {} {}{}",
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
        if faults.is_none() {
            "(no faults section)".to_string()
        } else if eps.is_empty() {
            "none".to_string()
        } else {
            eps.join(" ")
        },
        if unrelated.is_empty() {
            String::new()
        } else {
            let why: Vec<String> = unrelated
                .iter()
                .map(|c| {
                    let from = c.first.saturating_sub(60);
                    let at = |w: Option<(u64, f64)>, what: &str| {
                        w.map_or(format!("? {what}"), |(k, ms)| {
                            format!("{ms:.1} ms {what} (tick {k})")
                        })
                    };
                    // A late plant points at core 0, an old estimate at the observer.
                    format!(
                        "{}..={} ({} bad rows; before/in it the worst plant wake-up {}, the \
                         oldest estimate used {})",
                        c.first,
                        c.last,
                        c.bad_rows,
                        at(worst_lateness(&late, from, c.last), "late"),
                        at(worst_lateness(&estimate_age, from, c.last), "old"),
                    )
                })
                .collect();
            format!("| other episodes (not injected): {}", why.join("; "))
        },
        if excused.is_empty() {
            String::new()
        } else {
            let list: Vec<String> = excused
                .iter()
                .map(|x| {
                    format!(
                        "{}..={} (peak {:.3e}) after the episode at {}..={}",
                        x.first, x.last, x.peak, x.cause.first, x.cause.last
                    )
                })
                .collect();
            format!(
                " | |q̃_v| > {QV_LIMIT} again after the recovery, caused by a later episode \
                 (not counted; ADRC_FAULT_STRICT=1 counts it): {}",
                list.join("; ")
            )
        }
    );

    // Recovery.
    // "Nothing else notices" a monitor fault: no episode of the loop (3 bad rows in a row are
    // what the monitor itself calls a loss) from just before the fault until ONSET_LATE_TICKS
    // after the monitor is back: its first row after a kill (so the restarted monitor's
    // start-up, its cleanup of the dead one and the start of its read-back are inside), the
    // SIGCONT after a freeze (and its drain of the queued samples). Outside that the monitor
    // can act on nothing, and this shared VM does leave a process unscheduled for ~100 ms now
    // and then (once in CI, the observer, a second before a monitor freeze): those episodes
    // are printed above and judged by the recovery rule like any other. Isolated single misses
    // happen without any fault and are only printed.
    let monitor_back = match monitor_gap {
        Some((_, first_after)) => first_after,
        None if action == Action::Freeze => fault_tick + (FREEZE_S * 1e3).round() as u64,
        None => fault_tick + 2000,
    };
    let monitor_window =
        fault_tick.saturating_sub(ONSET_EARLY_TICKS)..=monitor_back + ONSET_LATE_TICKS;
    // Bad rows while the plant itself woke more than CATCH_UP_TICKS periods late are the
    // machine's: the plant was not run, on core 0, and a monitor process (pinned to core 1,
    // and frozen or dead here) cannot take that from it. On a loaded machine those come
    // every few hundred ticks, window or not.
    let machine_stalls: Vec<Cluster> = found
        .iter()
        .filter(|c| {
            worst_lateness(&late, c.first.saturating_sub(60), c.last)
                .is_some_and(|(_, ms)| ms > CATCH_UP_MS)
        })
        .copied()
        .collect();
    if monitor_fault {
        let window = &monitor_window;
        let noticed: Vec<Cluster> = found
            .iter()
            .filter(|c| c.bad_rows >= 3 && (window.contains(&c.first) || window.contains(&c.last)))
            .filter(|c| !machine_stalls.contains(c))
            .copied()
            .collect();
        assert!(
            noticed.is_empty(),
            "a {name} must change nothing for the loop, yet it shows episodes {noticed:?} \
             within ticks {window:?} (worst plant wake-ups in them: {:?})",
            noticed
                .iter()
                .map(|c| worst_lateness(&late, c.first.saturating_sub(60), c.last))
                .collect::<Vec<_>>()
        );
    }
    let Some(settle) = settle else {
        panic!(
            "after the {name}, |q̃_v| does not stay below {QV_LIMIT} until the end of the run \
             (fresh tick {fresh}; other episodes: {unrelated:?})"
        );
    };
    let recovery = settle.saturating_sub(fresh);
    assert!(
        recovery <= RECOVERY_BOUND_TICKS,
        "after the {name}, |q̃_v| fell below {QV_LIMIT} for good only at tick {settle}, \
         {recovery} ticks after fresh torque at tick {fresh} (bound {RECOVERY_BOUND_TICKS}); \
         other episodes: {unrelated:?}"
    );
    assert!(
        n.saturating_sub(settle) >= 500,
        "settled at tick {settle}: too close to the end ({n}) for 'stays below' to mean much"
    );
    if plant_killed {
        // Controller and observer resynced on the new epoch: a torque on every row and the
        // feedforward from the first ticks on. (Later, a tick of this VM's jitter may lose a
        // torque or an estimate (seen once here, at tick 1886 of the new run); the recovery rule above
        // judges those.)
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

    // The monitor recorded the loss and the recovery.
    match faults {
        Some(f) => check_episodes(
            f,
            &name,
            action,
            roles,
            &Evidence {
                rows: &rows,
                found: &found,
                cluster: fault_cluster,
                fresh,
                monitor_gap,
                monitor_window,
                machine_stalls: &machine_stalls,
                late: &late,
            },
        ),
        None => eprintln!(
            "summary.json has no `faults` section: the loss and recovery were checked from the \
             flags of ticks.csv and timing.csv only"
        ),
    }
    run.finish();
}

/// Whether the bad rows of `c` are the monitor's episode `e`: lost at the first bad row or,
/// when the data cannot tell (the observer while the controller is gone too: no torque says
/// whether the feedforward is there), when the monitor's liveness reading (every 100 ms) finds
/// the node dead, up to ~150 ticks later; recovered, if at all, by the row after the last.
fn explains(c: &Cluster, e: &Episode) -> bool {
    e.lost + 50 >= c.first
        && e.lost <= c.first + 150
        && e.recovered.is_none_or(|k| k > e.lost && k <= c.last + 51)
}

/// What the data of a run shows, for judging the monitor's record of it.
struct Evidence<'a> {
    rows: &'a [TickRow],
    /// Clusters of bad rows in the judged plant run.
    found: &'a [Cluster],
    /// The fault's own cluster, where the data shows one.
    cluster: Option<Cluster>,
    /// The first row with fresh torque after the fault.
    fresh: u64,
    /// The rows a killed monitor did not record (last before, first after).
    monitor_gap: Option<(u64, u64)>,
    /// Ticks in which a monitor fault must not disturb the loop.
    monitor_window: std::ops::RangeInclusive<u64>,
    /// Clusters of `found` during which the plant itself was not run (the machine's).
    machine_stalls: &'a [Cluster],
    /// (tick, ns) of the plant's wake-up lateness.
    late: &'a [(u64, u64)],
}

/// The `faults` section agrees with the data.
fn check_episodes(faults: &Value, name: &str, action: Action, roles: &[&str], data: &Evidence) {
    let Evidence {
        rows,
        found,
        cluster,
        fresh,
        monitor_gap,
        monitor_window,
        machine_stalls,
        late,
    } = data;
    let (cluster, fresh, monitor_gap) = (*cluster, *fresh, *monitor_gap);
    if action == Action::Freeze && roles == ["monitor"] {
        // A frozen monitor cannot see its own freeze; it must lose nothing and invent nothing.
        // An episode of the loop that the data shows away from the freeze (this shared VM
        // once left the observer unscheduled for ~100 ms, 1.1 s before it) is recorded
        // truthfully, and is no business of this test: the window check above keeps the
        // freeze itself honest.
        let monitor = episodes(faults, "monitor");
        assert!(
            monitor.is_empty(),
            "a frozen monitor recorded episodes of itself {monitor:?}"
        );
        let last_tick = rows.last().map_or(0, |r| r.tick);
        for r in ["plant", "controller", "observer"] {
            for e in episodes(faults, r) {
                // A plant silent for PLANT_SILENCE_NS leaves no bad row, only its own late
                // wake-up (seen in CI: 465→465, one schedule slip): the machine did not run it.
                let plant_unscheduled = r == "plant"
                    && e.recovered.is_some()
                    && worst_lateness(late, e.lost.saturating_sub(2), e.lost + 2)
                        .is_some_and(|(_, ms)| ms >= 0.5 * PLANT_SILENCE_MS);
                if plant_unscheduled {
                    continue;
                }
                let Some(c) = found.iter().find(|c| explains(c, &e)) else {
                    panic!(
                        "a frozen monitor recorded a {r} episode {e:?} that ticks.csv does not \
                         show (bad-row clusters: {found:?})"
                    );
                };
                assert!(
                    e.recovered.is_some() || c.last + EPISODE_JOIN_TICKS >= last_tick,
                    "a frozen monitor left the {r} episode {e:?} open, but its bad rows end at \
                     {} of {last_tick}",
                    c.last
                );
                assert!(
                    !monitor_window.contains(&e.lost) || machine_stalls.contains(c),
                    "a frozen monitor recorded a {r} episode {e:?} around its freeze \
                     {monitor_window:?}, and the plant kept its schedule then"
                );
            }
        }
        return;
    }
    for role in roles {
        let eps = episodes(faults, role);
        let restarts = role_count(faults, role, "restarts");
        let recoveries = role_count(faults, role, "recoveries");
        let matching = |e: &Episode| -> bool {
            match (*role, action) {
                ("plant", Action::Kill) => {
                    let last_old = rows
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
        assert!(
            eps.iter().any(matching),
            "summary.json's faults.{role} does not record the {name} (loss and recovery) \
             matching the data (episode in ticks.csv: {cluster:?}, fresh tick {fresh}, monitor \
             gap {monitor_gap:?}): {eps:?}\n{faults:#}"
        );
        assert!(
            recoveries >= 1,
            "faults.{role}.recoveries = {recoveries}: {faults:#}"
        );
        // A killed process comes back as a new node (the monitor: a new monitor continuing
        // the logs); a frozen one resumes as the same process.
        match action {
            Action::Kill => assert!(
                restarts >= 1,
                "the killed {role} was restarted, but faults.{role}.restarts = {restarts}: \
                 {faults:#}"
            ),
            Action::Freeze => assert_eq!(
                restarts, 0,
                "the frozen {role} was not restarted, but faults.{role}.restarts = {restarts}: \
                 {faults:#}"
            ),
        }
    }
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
fn sigstop_of_the_monitor_for_300_ms() {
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
    assert_eq!(restarts, 1, "{faults:#}");
    assert!(recoveries >= 1, "{faults:#}");
    assert_eq!(u64_of(&summary, "torque_bound_violations"), 0);
    let rows = read_ticks(&out.join("ticks.csv"));
    let qv_end = attitude_errors(&rows).last().copied().unwrap_or(f64::NAN);
    assert!(qv_end < QV_LIMIT, "|q̃_v| at the end is {qv_end:.3e}");
    run.finish();
}

/// DESIGN §5: while the plant is gone, controller and observer wait with bounded CPU, and they
/// resync on the restarted plant's epoch. Both wait with `yield` by default (a polling loop
/// that owns its core while samples come, ≈ 95 % of a core, printed as the baseline); 100 ms
/// after the last sample they fall back to sleeping polls 100 µs apart (adrc-ipc's
/// `idle_aware`, measured 11–17 % of a core: each poll is a timer wake-up), a second later to polls
/// 400 µs apart (measured 5–8 %, see the printed line). The bounds, 50 % and 25 %, leave a
/// slower machine's timer wake-ups three times the cost and still fail a process that polls
/// (or spins) on; a busy machine gives a process less CPU time, not more.
#[test]
fn controller_and_observer_idle_with_bounded_cpu_while_the_plant_is_gone() {
    let (_serial, mut run, config) = quiet_run("idle-cpu", &scenario(3.0, Mode::Realtime));
    let out = run.path("loop");
    start_loop(&mut run, &config, Mode::Realtime, Law::Adrc, &out);
    let window = Duration::from_secs(2);
    let cpu = |run: &Run, f: &dyn Fn()| -> [f64; 2] {
        let before = [run.cpu_seconds("controller"), run.cpu_seconds("observer")];
        f();
        let after = [run.cpu_seconds("controller"), run.cpu_seconds("observer")];
        [0, 1].map(|i| (after[i] - before[i]) / window.as_secs_f64())
    };
    std::thread::sleep(Duration::from_millis(300));
    let running = cpu(&run, &|| std::thread::sleep(window));
    run.kill("plant");
    // The first second: polls 100 µs apart (a returning plant is answered at once).
    let shallow_window = Duration::from_millis(800);
    std::thread::sleep(Duration::from_millis(150));
    let shallow = cpu(&run, &|| std::thread::sleep(shallow_window))
        .map(|c| c * window.as_secs_f64() / shallow_window.as_secs_f64());
    // Then, a second after the first sleeping poll, 400 µs apart.
    std::thread::sleep(Duration::from_millis(300));
    let idle = cpu(&run, &|| std::thread::sleep(window));
    eprintln!(
        "measured: CPU share of a core, controller / observer: {:.1} % / {:.1} % while the plant \
         ran, {:.1} % / {:.1} % in the first second it was gone, {:.1} % / {:.1} % after",
        running[0] * 100.0,
        running[1] * 100.0,
        shallow[0] * 100.0,
        shallow[1] * 100.0,
        idle[0] * 100.0,
        idle[1] * 100.0
    );
    for (who, first, after) in [
        ("controller", shallow[0], idle[0]),
        ("observer", shallow[1], idle[1]),
    ] {
        assert!(
            first < 0.50 && after < 0.25,
            "the {who} used {:.0} % of a core in the first second the plant was gone and {:.0} % \
             after (bounds 50 % and 25 %)",
            first * 100.0,
            after * 100.0
        );
    }
    // A new plant: a new epoch, which both follow from its first ticks.
    run.spawn(
        "plant-2",
        &support::bin("plant"),
        [
            OsString::from("--config"),
            config.clone().into(),
            "--prefix".into(),
            run.prefix.clone().into(),
            "--mode".into(),
            "realtime".into(),
        ],
    );
    run.expect_success("plant-2", Duration::from_secs(30));
    run.expect_success("monitor", Duration::from_secs(30));
    for p in ["controller", "observer"] {
        run.terminate(p);
        run.expect_success(p, Duration::from_secs(10));
    }
    let rows = read_ticks(&out.join("ticks.csv"));
    let second: Vec<&TickRow> = rows.iter().filter(|r| r.segment == 1).collect();
    assert_eq!(
        second.iter().map(|r| r.tick).collect::<Vec<_>>(),
        (0..=3000).collect::<Vec<_>>(),
        "the new plant's run is in ticks.csv, every tick"
    );
    let without: Vec<u64> = second
        .iter()
        .filter(|r| r.tick < STARTUP_TICKS && !r.has_torque())
        .map(|r| r.tick)
        .collect();
    assert!(
        resynced(&without),
        "no torque for the new epoch's ticks {without:?}: the controller did not resync"
    );
    let summary = read_json(&out.join("summary.json"));
    assert_eq!(u64_of(&summary, "plant_restarts"), 1, "{summary:#}");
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
    let out = launch(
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

/// Which recorded episodes the data explains, on the numbers of the CI run that failed a
/// monitor freeze for an episode the VM caused: the observer unscheduled from ≈1062, 81 bad
/// rows 1082..=1162, recorded as lost 1082, recovered 1163.
#[test]
fn an_episode_is_explained_only_by_bad_rows_where_it_was_recorded() {
    let c = Cluster {
        first: 1082,
        last: 1162,
        bad_rows: 81,
    };
    let at = |lost, recovered| Episode { lost, recovered };
    assert!(explains(&c, &at(1082, Some(1163))));
    // Found dead by the 100 ms liveness reading, after the first bad row.
    assert!(explains(&c, &at(1200, Some(1210))));
    // Still lost when the run ended.
    assert!(explains(&c, &at(1082, None)));
    // Invented: before the rows went bad, long after, or recovered after they were good again.
    assert!(!explains(&c, &at(1000, Some(1163))));
    assert!(!explains(&c, &at(1300, Some(1310))));
    assert!(!explains(&c, &at(1082, Some(1300))));
    assert!(!explains(&c, &at(1100, Some(1090))));
}

/// Row `tick` of a synthetic run: attitude error |q̃_v| = `qv` on axis 1, flagged degraded
/// (a bad row) or not.
fn synthetic_row(tick: u64, qv: f64, bad: bool) -> TickRow {
    TickRow {
        line: tick as usize + 2,
        tick,
        segment: 0,
        q: [1.0, 0.0, 0.0, 0.0],
        w: [0.0; 3],
        qd: [1.0, 0.0, 0.0, 0.0],
        qe: [(1.0 - qv * qv).sqrt(), qv, 0.0, 0.0],
        torque: [0.0; 3],
        flags: if bad { flag::DEGRADED } else { 0 },
    }
}

/// A fault's episode starts at the split (fault tick − ONSET_EARLY_TICKS), not at jitter's bad
/// rows shortly before it, which would otherwise join it (closer than EPISODE_JOIN_TICKS).
#[test]
fn bad_rows_before_the_fault_do_not_join_its_episode() {
    let rows: Vec<TickRow> = (0..1000)
        .map(|k| synthetic_row(k, 0.0, k == 500 || (610..=650).contains(&k)))
        .collect();
    let span = |c: &[Cluster]| -> Vec<(u64, u64, u64)> {
        c.iter().map(|c| (c.first, c.last, c.bad_rows)).collect()
    };
    assert_eq!(span(&clusters(&rows)), vec![(500, 650, 42)]);
    assert_eq!(
        span(&clusters_split_at(&rows, Some(600))),
        vec![(500, 500, 1), (610, 650, 41)]
    );
    // A split inside an episode does not cut it.
    assert_eq!(
        span(&clusters_split_at(&rows, Some(620))),
        vec![(500, 650, 42)]
    );
    // A cluster that ends right before the split is still apart from bad rows after good ones.
    assert_eq!(
        span(&clusters_split_at(&rows, Some(501))),
        vec![(500, 500, 1), (610, 650, 41)]
    );
}

/// The recovery rule on synthetic rows: an excursion that a later, separate episode explains is
/// excused (unless strict); an unexplained one moves the recovery past it.
#[test]
fn recovery_rule_excuses_only_excursions_a_later_episode_explains() {
    let row = synthetic_row;
    // Fault episode 100..=199 (error 0.5), recovered below 1e-2 from 300; a separate episode
    // 600..=640 drives the error to 0.05 over 610..=800.
    let rows: Vec<TickRow> = (0..1200)
        .map(|k| match k {
            100..=199 => row(k, 0.5, true),
            200..=299 => row(k, 0.05, false),
            600..=640 => row(k, if k >= 610 { 0.05 } else { 1e-3 }, true),
            641..=800 => row(k, 0.05, false),
            _ => row(k, 1e-3, false),
        })
        .collect();
    let found = clusters(&rows);
    assert_eq!(found.len(), 2, "{found:?}");
    let others = [found[1]];
    let (settle, excused) = recovery(&rows, 200, &others, false);
    assert_eq!(settle, Some(300));
    assert_eq!(excused.len(), 1);
    assert_eq!((excused[0].first, excused[0].last), (610, 800));
    let (settle, excused) = recovery(&rows, 200, &others, true);
    assert_eq!(settle, Some(801));
    assert!(excused.is_empty());
    // Without the explaining episode the excursion counts.
    let (settle, _) = recovery(&rows, 200, &[], false);
    assert_eq!(settle, Some(801));
}
