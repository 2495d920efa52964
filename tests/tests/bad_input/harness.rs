//! What the bad-input tests share: the budgets and watchdogs of their runs, the injected run
//! and the injector's report, the summary's rejection counts and the loop processes' command
//! lines. One place, so that the lockstep and realtime tests judge a run by the same rules.

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::time::Duration;

use adrc_common::config::{Law, Mode};
use serde_json::Value;

use crate::support::{describe, finish_loop, scenario, start_peers, start_plant, Run};

/// Bad samples per lockstep test: every float field of a Torque (20 floats, the most of the
/// three samples) gets a NaN/Inf once.
pub(crate) const LOCKSTEP_COUNT: u64 = 20;
/// Ticks between two lockstep injections, at least (the injector stops the plant at the first
/// State at or after the due tick).
pub(crate) const LOCKSTEP_EVERY: u64 = 10;
/// Horizon of the lockstep runs, s. The plant runs on 0–60 ticks (measured here) between the
/// due State and SIGSTOP taking hold, so 20 injections from tick 200, 10 + 60 ticks apart at
/// worst, end by tick 1600; the injector refuses one later than 40 ticks before the end. A
/// whole test takes ~0.5 s here; beside a one-core CPU hog ~6 s (measured: the loop's
/// yielding processes then wait out the hog's time slices, and the plant overshoots ≤ 1 tick).
pub(crate) const LOCKSTEP_HORIZON_S: f64 = 2.0;
/// Bad samples per realtime test: 20 of each of the five kinds.
pub(crate) const REALTIME_COUNT: u64 = 100;
/// Horizon of the realtime runs, s: 100 samples 2 ticks apart from tick 200 end near tick
/// 400; the rest is room for a start-up slowed by other work on this machine (once the
/// injector could send its first sample only at tick 1101 of 1500) and for the last sample's
/// reports (the injector refuses a sample later than 400 ticks before the end).
pub(crate) const REALTIME_HORIZON_S: f64 = 2.0;
/// First tick of the injections: past the start-up (every reader connected) and past the
/// ticks where a reader believes a new epoch (a restarted plant starts at tick 0, and
/// admission believes a new epoch up to tick 100: common/src/gate.rs).
const START_TICK: u64 = 200;
/// Watchdog of one loop run (a process that loses the run, e.g. a monitor that never sees the
/// END_OF_RUN State, fails the test after this).
const RUN_TIMEOUT: Duration = Duration::from_secs(30);
/// Watchdog of a process that must fail fast.
pub(crate) const QUICK_TIMEOUT: Duration = Duration::from_secs(15);

/// The processes of the loop, in `rejected_by`'s order.
pub(crate) const PROCESSES: [&str; 4] = ["plant", "controller", "observer", "monitor"];

pub(crate) use crate::support::TRAJECTORY_FIELDS;

pub(crate) fn injector() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_adrc-inject"))
}

pub(crate) fn u64_at(v: &Value, path: &[&str], file: &Path) -> u64 {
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
pub(crate) fn readers(stream: &str) -> &'static [&'static str] {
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
pub(crate) fn injected_run(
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
pub(crate) fn check_report(
    report: &str,
    stream: &str,
    count: u64,
    every: u64,
    horizon_s: f64,
) -> Vec<u64> {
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
pub(crate) fn rejected_by(summary: &Value, file: &Path) -> (Vec<(&'static str, u64)>, u64) {
    let by = PROCESSES
        .iter()
        .map(|p| (*p, u64_at(summary, &["rejected_by", p], file)))
        .collect();
    (by, u64_at(summary, &["rejected_samples"], file))
}

/// `--config FILE --prefix P --mode realtime` (+ the monitor's `--out DIR --no-figures`).
pub(crate) fn process_args(binary: &str, config: &Path, prefix: &str, out: &Path) -> Vec<OsString> {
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
