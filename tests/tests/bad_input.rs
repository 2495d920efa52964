//! Bad input everywhere (issue 4, DESIGN §5): malformed samples injected into a running loop are
//! rejected, counted and never applied; a sample layout of another version is refused at
//! connect; unreadable, malformed and out-of-range config files give one clear error each and
//! leave nothing behind; a second process of a role already running on the prefix is refused.
//!
//! The malformed samples come from `adrc-inject` (tests/src/bin/adrc-inject.rs), a test-only
//! node that joins the run without a role lock and, every 2 ticks, mid-tick, publishes a
//! corrupted copy of the newest real sample of one stream. Each injection test runs the four
//! real binaries in realtime for 3 s (the paper scenario), injects [`COUNT`] samples of one kind
//! on one stream, and asserts from `summary.json` and `ticks.csv`:
//! * the injector reached every reader of the stream with every sample (iceoryx2's delivery
//!   count), and each reader's `rejected_by.<process>` counts at least [`COUNT`]; the total
//!   `rejected_samples` is the sum of `rejected_by`;
//! * nothing was applied: no commanded torque beyond Γ̄ (`torque_bound_violations == 0`, and
//!   every torque of `ticks.csv` within Γ̄), no applied torque beyond Γ̄ or NaN
//!   (`applied_torque_violations == 0`: the monitor counts a NaN as a violation), no NaN/Inf in
//!   the plant's q and ω columns;
//! * the run completed normally: all four processes exit 0, every tick 0..=3000 has its row,
//!   nothing lost, no more rows without a torque than deadline misses (else the monitor threw
//!   real torques away), and |q̃_v| at the end below 1e-2 (the loop kept control).
//!
//! Kinds (see the injector): `nan` (NaN, +Inf, −Inf in turn), `out-of-order` (5 ticks back),
//! `wrong-epoch` (the epoch before the current one), `future-epoch` (an epoch after the current
//! one that no plant restart started), `duplicate` (an exact copy).
//!
//! Readers per stream: `State` → controller, monitor; `Torque` → plant, observer, monitor;
//! `Estimate` → controller, monitor.

mod support;

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::time::Duration;

use adrc_common::config::{Law, Mode};
use serde_json::Value;
use support::{
    attitude_errors, bin, describe, files_below, finish_loop, leftover_files, machine_serial,
    read_json, read_ticks, scenario, start_peers, start_plant, wait_for_other_loops, Run,
};

/// Malformed samples per injection test (one every 2 ticks: 0.2 s of the 3 s run).
const COUNT: u64 = 100;
/// Horizon of the injection runs, s.
const HORIZON_S: f64 = 3.0;
/// Watchdog of one loop run (3 s of horizon; a process that loses the run, e.g. a monitor that
/// never sees the END_OF_RUN State, fails the test after this).
const RUN_TIMEOUT: Duration = Duration::from_secs(30);
/// Watchdog of a process that must fail fast.
const QUICK_TIMEOUT: Duration = Duration::from_secs(15);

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
fn report_field(report: &str, key: &str) -> u64 {
    let pat = format!("{key}=");
    report
        .split_whitespace()
        .find_map(|w| w.strip_prefix(&pat))
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("the injector's report has no {key}: {report:?}"))
}

/// A 3 s realtime loop with [`COUNT`] samples of `kind` injected on `stream`.
fn injected_samples_are_rejected_and_counted(stream: &str, kind: &str) {
    let _serial = machine_serial();
    let mut run = Run::new(&format!("bad-{stream}"));
    let others = wait_for_other_loops(&run.prefix, Duration::from_secs(60));
    if !others.is_empty() {
        eprintln!("note: other loops run on this machine, timings are shared: {others:?}");
    }
    let config = run.write_config("config.toml", &scenario(HORIZON_S, Mode::Realtime));
    let out = run.path("loop");
    start_peers(&mut run, &config, Mode::Realtime, Law::Adrc, &out);
    // The plant waits for the controller's and the monitor's own State subscriptions (by
    // role: the injector's does not count), so the three may start in any order.
    start_plant(&mut run, &config, Mode::Realtime);
    let args: Vec<OsString> = vec![
        "--prefix".into(),
        run.prefix.clone().into(),
        "--stream".into(),
        stream.into(),
        "--kind".into(),
        kind.into(),
        "--count".into(),
        COUNT.to_string().into(),
        "--config".into(),
        config.clone().into(),
    ];
    run.spawn("inject", &injector(), args);
    let status = run.wait("inject", RUN_TIMEOUT);
    if !status.success() {
        let err = run.stderr("inject");
        run.fail(&format!("adrc-inject failed ({}): {err}", describe(status)));
    }
    let report = run.stdout("inject");
    eprintln!("{}", report.trim());
    finish_loop(&mut run, RUN_TIMEOUT);

    let s_file = out.join("summary.json");
    let summary = read_json(&s_file);
    let lost = u64_at(&summary, &["lost_ticks"], &s_file);
    let by: Vec<(&str, u64)> = ["plant", "controller", "observer", "monitor"]
        .iter()
        .map(|p| (*p, u64_at(&summary, &["rejected_by", p], &s_file)))
        .collect();
    let total = u64_at(&summary, &["rejected_samples"], &s_file);
    let misses = u64_at(&summary, &["deadline_misses"], &s_file);
    let degraded = u64_at(&summary, &["degraded_ticks"], &s_file);
    let without = u64_at(&summary, &["ticks_without_torque"], &s_file);
    let unmatched = u64_at(&summary, &["unmatched_torques"], &s_file);
    eprintln!(
        "measured: stream={stream} kind={kind} injected={COUNT} rejected_samples={total} \
         rejected_by={by:?} deadline_misses={misses} degraded_ticks={degraded} \
         lost_ticks={lost} ticks_without_torque={without} unmatched_torques={unmatched}"
    );
    // Every sample went out and reached every reader of the stream.
    assert_eq!(report_field(&report, "injected"), COUNT, "{report}");
    let reached = report_field(&report, "min_subscribers");
    assert!(
        reached >= readers(stream).len() as u64,
        "some injected sample reached only {reached} of the readers {:?}: {report}",
        readers(stream)
    );

    assert_eq!(
        total,
        by.iter().map(|b| b.1).sum::<u64>(),
        "rejected_samples is not the sum of rejected_by: {summary:#}"
    );
    for reader in readers(stream) {
        let n = by.iter().find(|b| b.0 == *reader).map_or(0, |b| b.1);
        // The controller keeps only the newest State of each publisher (a buffer of 1,
        // controller/src/main.rs: a controller that fell behind answers the current tick): an
        // injected State it has not polled before the injector's next one (2 ms later: a stall
        // of the controller, seen here with another loop sharing the 2 vCPUs) is overwritten
        // in its queue and never reaches it. Allow 2 % of them; every other reader queues
        // deeply.
        let need = if stream == "state" && *reader == "controller" {
            COUNT - COUNT / 50
        } else {
            COUNT
        };
        assert!(
            n >= need,
            "{reader} rejected {n} samples, but {COUNT} {kind} samples on {stream} reached it \
             (at least {need} must be counted; rejected_by: {by:?})"
        );
    }

    // Nothing was applied and the run completed normally.
    let horizon_ticks = (HORIZON_S * 1000.0).round() as u64;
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
    // The loop kept control: the attitude error at the end is the nominal one (≈ 2e-4 at 3 s;
    // the scenario settles below 1e-2 by tick 447).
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
fn nan_states_are_rejected() {
    injected_samples_are_rejected_and_counted("state", "nan");
}

#[test]
fn out_of_order_states_are_rejected() {
    injected_samples_are_rejected_and_counted("state", "out-of-order");
}

#[test]
fn wrong_epoch_states_are_rejected() {
    injected_samples_are_rejected_and_counted("state", "wrong-epoch");
}

/// A State of an epoch *after* the current one, not from a restarted plant (the epoch is the
/// plant's start time: only a plant restart may begin a newer one, at tick 0).
#[test]
fn future_epoch_states_are_rejected() {
    injected_samples_are_rejected_and_counted("state", "future-epoch");
}

#[test]
fn duplicate_states_are_rejected() {
    injected_samples_are_rejected_and_counted("state", "duplicate");
}

#[test]
fn nan_torques_are_rejected() {
    injected_samples_are_rejected_and_counted("torque", "nan");
}

#[test]
fn out_of_order_torques_are_rejected() {
    injected_samples_are_rejected_and_counted("torque", "out-of-order");
}

#[test]
fn wrong_epoch_torques_are_rejected() {
    injected_samples_are_rejected_and_counted("torque", "wrong-epoch");
}

#[test]
fn future_epoch_torques_are_rejected() {
    injected_samples_are_rejected_and_counted("torque", "future-epoch");
}

#[test]
fn duplicate_torques_are_rejected() {
    injected_samples_are_rejected_and_counted("torque", "duplicate");
}

#[test]
fn nan_estimates_are_rejected() {
    injected_samples_are_rejected_and_counted("estimate", "nan");
}

#[test]
fn out_of_order_estimates_are_rejected() {
    injected_samples_are_rejected_and_counted("estimate", "out-of-order");
}

#[test]
fn wrong_epoch_estimates_are_rejected() {
    injected_samples_are_rejected_and_counted("estimate", "wrong-epoch");
}

#[test]
fn future_epoch_estimates_are_rejected() {
    injected_samples_are_rejected_and_counted("estimate", "future-epoch");
}

#[test]
fn duplicate_estimates_are_rejected() {
    injected_samples_are_rejected_and_counted("estimate", "duplicate");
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

/// The injector holds `<prefix>/state` with `adrc_loop::State.v2`; the real controller, plant
/// and monitor must each refuse to connect: exit 2, naming the service and "another sample
/// layout".
#[test]
fn a_sample_layout_of_another_version_is_refused_at_connect() {
    let _serial = machine_serial();
    let mut run = Run::new("layout-v2");
    let config = run.write_config("config.toml", &scenario(1.0, Mode::Realtime));
    let args: Vec<OsString> = vec![
        "--prefix".into(),
        run.prefix.clone().into(),
        "--layout-v2".into(),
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

/// `scripts/launch.sh` with `bad` validates it once, before starting anything: exit 2, the
/// plant's one error line and the launcher's, no run directory, no iceoryx2 file.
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
    assert_eq!(
        errors.len(),
        2,
        "launch.sh with {} config: expected the plant's error and the launcher's, got:\n{stderr}",
        bad.case
    );
    assert!(
        stderr.starts_with("plant: error: ")
            && stderr.contains("launch: error: invalid configuration, nothing was started"),
        "launch.sh with {} config:\n{stderr}",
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
