//! Bad input everywhere (issue 4, docs/design.md, Faults): malformed samples injected into a running loop are
//! rejected, counted and never applied; a sample layout of another version is refused at
//! connect; unreadable, malformed and out-of-range config files give one clear error each and
//! leave nothing behind; a second process of a role already running on the prefix is refused.
//!
//! The malformed samples come from `adrc-inject` (tests/src/bin/adrc-inject.rs), a test-only
//! node that joins the run without a role lock and publishes corrupted copies of the newest
//! real sample of one stream. Kinds (see the injector for what each means to a reader): `nan`
//! (NaN, +Inf, −Inf in every float field in turn), `out-of-order` (5 ticks back, a tick every
//! reader has already accepted), `wrong-epoch` (the epoch before the current one),
//! `future-epoch` (an epoch after the current one that no plant restart started), `duplicate`
//! (an exact copy).
//!
//! Readers per stream: `State` → controller, monitor; `Torque` → plant, observer, monitor;
//! `Estimate` → controller, monitor.
//!
//! **Never applied, shown by the trajectory** (lockstep, one test per stream and kind): the
//! injector stops the lockstep plant at [`LOCKSTEP_COUNT`] ticks of the run, waits until the
//! loop has answered the newest State, publishes one bad sample and lets the plant go on. A
//! lockstep run is bit-identical to `sim`, so `ticks.csv` must equal `sim`'s byte for byte
//! (as must the trajectory fields of `summary.json`): a bad sample that any reader applied
//! (or that made it lose a real one) changes some row. And `rejected_by` is exact:
//! [`LOCKSTEP_COUNT`] for every reader of the stream, 0 for every other process — a reader
//! that applied a sample but counted it, that counted one twice, or a bad sample that slipped
//! through one process and was then counted by another (a State answered by a Torque the plant
//! refuses) shows as a wrong number.
//!
//! **Realtime smoke** (one test per stream, the five kinds in turn): the realtime paths of the
//! readers, with the injector publishing mid-tick, [`REALTIME_COUNT`] samples 2 ticks apart.
//! `rejected_by` is exact for the controller, the observer and the monitor; the plant also
//! refuses (and counts) every real torque that came after its deadline, so its count is
//! bounded by the deadline misses (see [`realtime_injection`]). Realtime has no reference
//! trajectory: the run must complete normally and keep control, with no NaN and no torque
//! beyond Γ̄ anywhere.

mod support;

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::time::Duration;

use adrc_common::config::{Law, Mode};
use serde_json::Value;
use support::{
    assert_same_bytes, attitude_errors, bin, describe, files_below, finish_loop, leftover_files,
    machine_serial, read_json, read_ticks, scenario, start_peers, start_plant,
    wait_for_other_loops, Run,
};

/// Bad samples per lockstep test: every float field of a Torque (20 floats, the most of the
/// three samples) gets a NaN/Inf once.
const LOCKSTEP_COUNT: u64 = 20;
/// Ticks between two lockstep injections, at least (the injector stops the plant at the first
/// State at or after the due tick).
const LOCKSTEP_EVERY: u64 = 10;
/// Horizon of the lockstep runs, s. The plant runs on 0–60 ticks (measured here) between the
/// due State and SIGSTOP taking hold, so 20 injections from tick 200, 10 + 60 ticks apart at
/// worst, end by tick 1600; the injector refuses one later than 40 ticks before the end. A
/// whole test takes ~0.5 s here; beside a one-core CPU hog ~6 s (measured: the loop's
/// yielding processes then wait out the hog's time slices, and the plant overshoots ≤ 1 tick).
const LOCKSTEP_HORIZON_S: f64 = 2.0;
/// Bad samples per realtime test: 20 of each of the five kinds.
const REALTIME_COUNT: u64 = 100;
/// Horizon of the realtime runs, s: 100 samples 2 ticks apart from tick 200 end near tick
/// 400; the rest is room for a start-up slowed by other work on this machine (once the
/// injector could send its first sample only at tick 1101 of 1500) and for the last sample's
/// reports (the injector refuses a sample later than 400 ticks before the end).
const REALTIME_HORIZON_S: f64 = 2.0;
/// First tick of the injections: past the start-up (every reader connected) and past the
/// ticks where a reader believes a new epoch (a restarted plant starts at tick 0, and
/// admission believes a new epoch up to tick 100: common/src/gate.rs).
const START_TICK: u64 = 200;
/// Watchdog of one loop run (a process that loses the run, e.g. a monitor that never sees the
/// END_OF_RUN State, fails the test after this).
const RUN_TIMEOUT: Duration = Duration::from_secs(30);
/// Watchdog of a process that must fail fast.
const QUICK_TIMEOUT: Duration = Duration::from_secs(15);

/// The processes of the loop, in `rejected_by`'s order.
const PROCESSES: [&str; 4] = ["plant", "controller", "observer", "monitor"];

/// The `summary.json` fields `sim` writes that depend only on the trajectory.
const TRAJECTORY_FIELDS: &[&str] = &[
    "law",
    "ticks",
    "period_s",
    "ise_beta",
    "ise_omega_e",
    "qv_norm_final",
    "qv_norm_at_0_5s",
    "max_abs_torque_nm",
    "torque_limit_nm",
    "torque_bound_violations",
    "deadline_misses",
    "failsafe_ticks",
    "degraded_ticks",
];

fn injector() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_adrc-inject"))
}

fn u64_at(v: &Value, path: &[&str], file: &Path) -> u64 {
    let mut cur = v;
    for p in path {
        cur = cur
            .get(p)
            .unwrap_or_else(|| panic!("{} has no `{}`: {v:#}", file.display(), path.join(".")));
    }
    cur.as_u64().unwrap_or_else(|| {
        panic!(
            "`{}` of {} is not an integer",
            path.join("."),
            file.display()
        )
    })
}

/// The processes that subscribe to `stream`.
fn readers(stream: &str) -> &'static [&'static str] {
    match stream {
        "state" => &["controller", "monitor"],
        "torque" => &["plant", "observer", "monitor"],
        "estimate" => &["controller", "monitor"],
        other => panic!("unknown stream {other}"),
    }
}

/// `key=value` of the injector's report line.
fn report_field<'a>(report: &'a str, key: &str) -> &'a str {
    let pat = format!("{key}=");
    report
        .split_whitespace()
        .find_map(|w| w.strip_prefix(&pat))
        .unwrap_or_else(|| panic!("the injector's report has no {key}: {report:?}"))
}

fn report_u64(report: &str, key: &str) -> u64 {
    let v = report_field(report, key);
    v.parse()
        .unwrap_or_else(|_| panic!("{key}={v} of the injector's report is not an integer"))
}

/// Starts the loop's peers, then the injector of `count` samples of `kind` on `stream`, then,
/// once the injector listens, the plant; waits for the injector's report and the end of the
/// run. Returns the report line and the monitor's output directory.
fn injected_run(
    run: &mut Run,
    mode: Mode,
    horizon_s: f64,
    (stream, kind): (&str, &str),
    (count, every): (u64, u64),
) -> (String, PathBuf) {
    let config = run.write_config("config.toml", &scenario(horizon_s, mode));
    let out = run.path("loop");
    if mode == Mode::Lockstep {
        run.sim_reference("sim", &config, Law::Adrc, &run.path("sim"));
    }
    start_peers(run, &config, mode, Law::Adrc, &out);
    let args: Vec<OsString> = vec![
        "--prefix".into(),
        run.prefix.clone().into(),
        "--stream".into(),
        stream.into(),
        "--kind".into(),
        kind.into(),
        "--count".into(),
        count.to_string().into(),
        "--every".into(),
        every.to_string().into(),
        "--start-tick".into(),
        START_TICK.to_string().into(),
        "--config".into(),
        config.clone().into(),
    ];
    run.spawn("inject", &injector(), args);
    // A lockstep loop is past tick 200 within ms: the injector must listen first.
    run.wait_stdout("inject", "adrc-inject: subscribed", QUICK_TIMEOUT);
    start_plant(run, &config, mode);
    let status = run.wait("inject", RUN_TIMEOUT);
    if !status.success() {
        let err = run.stderr("inject");
        run.fail(&format!("adrc-inject failed ({}): {err}", describe(status)));
    }
    let report = run.stdout("inject");
    let report = report
        .lines()
        .find(|l| l.starts_with("adrc-inject: stream="))
        .unwrap_or_else(|| panic!("no report line in the injector's output:\n{report}"))
        .to_string();
    eprintln!("{report}");
    finish_loop(run, RUN_TIMEOUT);
    (report, out)
}

/// The injector's report says it sent `count` samples, each to every reader of `stream`, at
/// ticks from [`START_TICK`] on, at least `every` apart, inside the run's `horizon_s`; returns
/// those ticks.
fn check_report(report: &str, stream: &str, count: u64, every: u64, horizon_s: f64) -> Vec<u64> {
    assert_eq!(report_u64(report, "injected"), count, "{report}");
    let reached = report_u64(report, "min_subscribers");
    assert!(
        reached >= readers(stream).len() as u64,
        "some injected sample reached only {reached} of the readers {:?}: {report}",
        readers(stream)
    );
    let ticks: Vec<u64> = report_field(report, "ticks")
        .split(',')
        .map(|t| t.parse().unwrap_or_else(|_| panic!("ticks: {t}: {report}")))
        .collect();
    assert_eq!(ticks.len() as u64, count, "{report}");
    let horizon = (horizon_s * 1000.0).round() as u64;
    assert!(ticks[0] >= START_TICK, "{report}");
    assert!(
        ticks.windows(2).all(|w| w[1] >= w[0] + every),
        "injections less than {every} ticks apart: {report}"
    );
    // Each reader had ticks left to read it (and its report to reach the monitor).
    assert!(
        *ticks.last().unwrap_or(&horizon) + 10 < horizon,
        "an injection at the end of the run: {report}"
    );
    ticks
}

/// `rejected_by.<process>` for every process, and `rejected_samples`.
fn rejected_by(summary: &Value, file: &Path) -> (Vec<(&'static str, u64)>, u64) {
    let by = PROCESSES
        .iter()
        .map(|p| (*p, u64_at(summary, &["rejected_by", p], file)))
        .collect();
    (by, u64_at(summary, &["rejected_samples"], file))
}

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

/// `--config FILE --prefix P --mode realtime` (+ the monitor's `--out DIR --no-figures`).
fn process_args(binary: &str, config: &Path, prefix: &str, out: &Path) -> Vec<OsString> {
    let mut v: Vec<OsString> = vec![
        "--config".into(),
        config.into(),
        "--prefix".into(),
        prefix.into(),
        "--mode".into(),
        "realtime".into(),
    ];
    if binary == "monitor" {
        v.extend(["--out".into(), out.into(), "--no-figures".into()]);
    }
    v
}

/// The injector holds `<prefix>/state` with `adrc_loop::State.v3`; the real controller, plant
/// and monitor must each refuse to connect: exit 2, naming the service and "another sample
/// layout".
#[test]
fn a_sample_layout_of_another_version_is_refused_at_connect() {
    let _serial = machine_serial();
    let mut run = Run::new("other-layout");
    let config = run.write_config("config.toml", &scenario(1.0, Mode::Realtime));
    let args: Vec<OsString> = vec![
        "--prefix".into(),
        run.prefix.clone().into(),
        "--other-layout".into(),
        "--config".into(),
        config.clone().into(),
    ];
    run.spawn("inject", &injector(), args);
    let held = run.wait_stdout("inject", "adrc-inject: holding", QUICK_TIMEOUT);
    eprintln!("{}", held.trim());
    let service = format!("\"{}/state\"", run.prefix);
    let prefix = run.prefix.clone();
    for binary in ["controller", "plant", "monitor"] {
        let out = run.path(&format!("out-{binary}"));
        let args = process_args(binary, &config, &prefix, &out);
        let status = run.run_tool(binary, &bin(binary), args, QUICK_TIMEOUT);
        let stderr = run.stderr(binary);
        eprintln!("{binary}: {}", describe(status));
        eprintln!("{}", stderr.trim());
        assert_eq!(
            status.code(),
            Some(2),
            "{binary} on a prefix whose State service has another layout: expected exit 2, \
             got {}; stderr:\n{stderr}",
            describe(status)
        );
        let line = format!("{binary}: error: ");
        assert!(
            stderr.contains(&line) && stderr.contains(&service),
            "{binary}: the error does not name the service {service}:\n{stderr}"
        );
        assert!(
            stderr.contains("another sample layout"),
            "{binary}: the error does not say \"another sample layout\":\n{stderr}"
        );
    }
    run.terminate("inject");
    run.expect_success("inject", QUICK_TIMEOUT);
    run.finish();
}

/// A config the processes must refuse: the case, the file, what the message must contain.
struct BadConfig {
    case: &'static str,
    path: PathBuf,
    needles: Vec<String>,
}

impl BadConfig {
    /// `who` refused the file: exit 2, and its stderr names what is wrong (every needle).
    fn assert_refused(&self, who: &str, status: std::process::ExitStatus, stderr: &str) {
        assert_eq!(
            status.code(),
            Some(2),
            "{who} with {} config: expected exit 2, got {}; stderr:\n{stderr}",
            self.case,
            describe(status)
        );
        for n in &self.needles {
            assert!(
                stderr.contains(n.as_str()),
                "{who} with {} config: the error does not contain {n:?}:\n{stderr}",
                self.case
            );
        }
    }

    /// `who`, refusing the file, left no iceoryx2 file of `prefix` and did not create `out`.
    fn assert_left_nothing(&self, who: &str, prefix: &str, out: &Path) {
        let left = leftover_files(prefix);
        assert!(
            left.is_empty(),
            "{who} refused a {} config but left iceoryx2 files: {left:#?}",
            self.case
        );
        assert!(
            !out.exists(),
            "{who} refused a {} config but created {}",
            self.case,
            out.display()
        );
    }
}

/// Each of plant, controller, observer, monitor refuses `bad`: exit 2, exactly one
/// `<binary>: error:` naming the problem, no iceoryx2 file of the prefix, no new file in the
/// run directory, no monitor output directory.
fn refused_leaving_nothing_behind(run: &mut Run, bad: &BadConfig) {
    let prefix = run.prefix.clone();
    for binary in ["plant", "controller", "observer", "monitor"] {
        let before = files_below(&run.dir);
        let out = run.path(&format!("out-{}-{binary}", bad.case));
        let args = process_args(binary, &bad.path, &prefix, &out);
        let name = format!("{}-{binary}", bad.case);
        let status = run.run_tool(&name, &bin(binary), args, QUICK_TIMEOUT);
        let stderr = run.stderr(&name);
        bad.assert_refused(binary, status, &stderr);
        let head = format!("{binary}: error: ");
        assert!(
            stderr.starts_with(&head) && stderr.matches(&head).count() == 1,
            "{binary} with {} config: expected exactly one `{head}...`, got:\n{stderr}",
            bad.case
        );
        assert!(
            !stderr.contains("warning"),
            "{binary} with {} config: warnings besides the error:\n{stderr}",
            bad.case
        );
        if binary == "plant" {
            eprintln!("{} config -> {}", bad.case, stderr.trim_end());
        }
        bad.assert_left_nothing(binary, &prefix, &out);
        let after = files_below(&run.dir);
        assert_eq!(
            after, before,
            "{binary} refused a {} config but changed the run directory",
            bad.case
        );
    }
}

#[test]
fn bad_config_files_give_one_clear_error_and_leave_nothing_behind() {
    let _serial = machine_serial();
    let mut run = Run::new("bad-config");
    // Unreadable: the tests run as root, so a chmod 000 file would still be readable; a
    // directory is not.
    let dir = run.path("config-is-a-directory.toml");
    std::fs::create_dir_all(&dir).expect("create the directory");
    let malformed = run.write_file(
        "malformed.toml",
        "[vehicle]\ninertia_kg_m2 = [1.09e-5, 1.10e-5, 2.11e-5]\n\
         torque_limit_nm = [9.6e-3, 9.6e-3 4.9e-3]\n",
    );
    let fraction = run.write_file(
        "deadline-fraction.toml",
        "[runtime]\ndeadline_fraction = 2\n",
    );
    let priority = run.write_file(
        "fifo-priority.toml",
        "[runtime.controller]\nfifo_priority = 100\n",
    );
    let cases = [
        BadConfig {
            case: "unreadable",
            needles: vec![
                format!("cannot read config file {}", dir.display()),
                "Is a directory".to_string(),
            ],
            path: dir,
        },
        BadConfig {
            case: "malformed",
            needles: vec![
                format!("invalid config file {}", malformed.display()),
                "line 3".to_string(),
            ],
            path: malformed,
        },
        BadConfig {
            case: "out-of-range",
            needles: vec!["`runtime.deadline_fraction` must be in (0, 1) (got 2)".to_string()],
            path: fraction,
        },
        BadConfig {
            case: "bad-priority",
            needles: vec![
                "`runtime.controller.fifo_priority` must be in 1..=99 (got 100)".to_string(),
            ],
            path: priority,
        },
    ];
    for bad in &cases {
        refused_leaving_nothing_behind(&mut run, bad);
        launcher_refuses_leaving_nothing_behind(&mut run, bad);
    }
    run.finish();
}

/// A new run is never appended to an old one: `scripts/launch.sh --out DIR` where DIR holds a
/// `ticks.csv` is refused (exit 2) before anything starts, and the old run is untouched. (A
/// monitor does continue a `ticks.csv`: that is how a restarted monitor resumes its run.)
#[test]
fn the_launcher_refuses_to_append_a_new_run_to_an_old_one() {
    let _serial = machine_serial();
    let mut run = Run::new("old-run");
    let out = run.path("old");
    std::fs::create_dir_all(&out).expect("create the old run directory");
    let old = format!("{}\n0,0.0\n", adrc_common::ticks_csv::header());
    std::fs::write(out.join("ticks.csv"), &old).expect("write the old ticks.csv");
    let args: Vec<OsString> = vec![
        "--out".into(),
        out.clone().into(),
        "--prefix".into(),
        run.prefix.clone().into(),
        "--bin-dir".into(),
        support::bin_dir().into(),
        "--no-figures".into(),
    ];
    let script = support::workspace_dir().join("scripts/launch.sh");
    let status = run.run_tool("launch", &script, args, QUICK_TIMEOUT);
    let stderr = run.stderr("launch");
    assert_eq!(status.code(), Some(2), "{}: {stderr}", describe(status));
    assert!(
        stderr.contains("already holds a run (ticks.csv); choose another --out or remove it"),
        "{stderr}"
    );
    assert_eq!(
        std::fs::read_to_string(out.join("ticks.csv")).unwrap_or_default(),
        old,
        "the old run's ticks.csv changed"
    );
    let left = leftover_files(&run.prefix);
    assert!(left.is_empty(), "iceoryx2 files left: {left:#?}");
    run.finish();
}

/// `scripts/launch.sh` with `bad` validates it once, before starting anything: exit 2, one
/// error line naming the field, no run directory, no iceoryx2 file.
fn launcher_refuses_leaving_nothing_behind(run: &mut Run, bad: &BadConfig) {
    let prefix = run.prefix.clone();
    let out = run.path(&format!("launch-{}", bad.case));
    let args: Vec<OsString> = vec![
        "--config".into(),
        bad.path.clone().into(),
        "--out".into(),
        out.clone().into(),
        "--prefix".into(),
        prefix.clone().into(),
        "--bin-dir".into(),
        support::bin_dir().into(),
        "--no-figures".into(),
    ];
    let name = format!("launch-{}", bad.case);
    let script = support::workspace_dir().join("scripts/launch.sh");
    let status = run.run_tool(&name, &script, args, QUICK_TIMEOUT);
    let stderr = run.stderr(&name);
    bad.assert_refused("launch.sh", status, &stderr);
    let errors: Vec<&str> = stderr.lines().filter(|l| l.contains("error")).collect();
    assert!(
        errors.len() == 1
            && errors[0].starts_with("launch: error: invalid configuration, nothing was started: "),
        "launch.sh with {} config: expected one line naming the field, got:\n{stderr}",
        bad.case
    );
    bad.assert_left_nothing("launch.sh", &prefix, &out);
}

/// A second plant, controller, observer or monitor on a prefix where one runs is refused
/// (exit 2, "another <role> is already running") without disturbing the first, which then
/// stops cleanly on SIGTERM.
#[test]
fn a_second_process_of_a_role_is_refused() {
    let _serial = machine_serial();
    let mut run = Run::new("second");
    // Long enough that the lone plant is still running when the second one is tried.
    let config = run.write_config("config.toml", &scenario(60.0, Mode::Realtime));
    let prefix = run.prefix.clone();
    for binary in ["controller", "observer", "monitor", "plant"] {
        let out = run.path(&format!("out-{binary}"));
        let first = format!("first-{binary}");
        run.spawn(
            &first,
            &bin(binary),
            process_args(binary, &config, &prefix, &out),
        );
        run.wait_alive(&first, binary, Duration::from_secs(20));
        let out2 = run.path(&format!("out2-{binary}"));
        let second = format!("second-{binary}");
        let status = run.run_tool(
            &second,
            &bin(binary),
            process_args(binary, &config, &prefix, &out2),
            QUICK_TIMEOUT,
        );
        let stderr = run.stderr(&second);
        eprintln!("second {binary}: {} {}", describe(status), stderr.trim());
        assert_eq!(
            status.code(),
            Some(2),
            "a second {binary}: expected exit 2, got {}; stderr:\n{stderr}",
            describe(status)
        );
        let needle = format!("another {binary} is already running");
        assert!(
            stderr.contains(&needle) && stderr.contains(&prefix),
            "a second {binary}: the error does not say {needle:?} with the prefix:\n{stderr}"
        );
        if binary == "monitor" {
            assert!(
                !out2.exists(),
                "the refused monitor created its output directory {}",
                out2.display()
            );
        }
        assert!(run.running(&first), "the first {binary} stopped");
        run.terminate(&first);
        run.expect_success(&first, QUICK_TIMEOUT);
    }
    run.finish();
}
