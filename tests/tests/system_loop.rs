//! Multi-process system tests: the four release binaries (plant, controller, observer, monitor)
//! over iceoryx2, started directly or through `scripts/launch.sh`.
//!
//! They assert correctness only, never wall-clock speed: the machine is a noisy shared 2-core
//! VM. Each test takes [`support::serial`] (the processes busy-wait; two loops at once would only
//! measure each other), except that `two_runs_at_once_with_different_prefixes_stay_apart` runs
//! its two loops concurrently by design. Every wait has a watchdog, and the [`support::Run`]
//! guard kills and cleans up whatever a failing test leaves; every test ends by checking that
//! no iceoryx2 file of its prefix is left in `/dev/shm` or `/tmp/iceoryx2`.
//!
//! The binaries come from `target/release` (or `ADRC_BIN_DIR`): run `scripts/test.sh`, which
//! builds them before `cargo test --release --workspace`.

mod support;

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::time::Duration;

use adrc_common::config::{Law, Mode};
use serde_json::Value;
use support::{
    assert_same_bytes, bin, csv_rows, describe, finish_loop, leftover_files, read_json, scenario,
    serial, start_loop, start_peers, start_plant, Run,
};

/// Watchdog of one loop run (lockstep: ~1 s; realtime: the horizon plus startup).
const RUN_TIMEOUT: Duration = Duration::from_secs(90);
/// Watchdog of a process that must fail fast or print its help.
const QUICK_TIMEOUT: Duration = Duration::from_secs(15);

/// The summary fields `sim` writes that depend only on the trajectory: a lockstep run's monitor
/// must report the same values as the in-process reference.
const DETERMINISTIC_SUMMARY_FIELDS: &[&str] = &[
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

fn field<'a>(summary: &'a Value, key: &str, file: &Path) -> &'a Value {
    summary
        .get(key)
        .unwrap_or_else(|| panic!("{} has no `{key}`: {summary:#}", file.display()))
}

fn u64_field(summary: &Value, key: &str, file: &Path) -> u64 {
    field(summary, key, file)
        .as_u64()
        .unwrap_or_else(|| panic!("`{key}` of {} is not an integer", file.display()))
}

/// A four-process lockstep run of `config_horizon_s` seconds of the paper scenario with `law`;
/// its `ticks.csv` must be byte-identical to `sim`'s on the same config file.
fn lockstep_matches_sim(tag: &str, law: Law, horizon_s: f64) {
    let _serial = serial();
    let mut run = Run::new(tag);
    let config = run.write_config("config.toml", &scenario(horizon_s, Mode::Lockstep));
    let (out, reference) = (run.path("loop"), run.path("sim"));
    run.sim_reference("sim", &config, law, &reference);

    start_loop(&mut run, &config, Mode::Lockstep, law, &out);
    finish_loop(&mut run, RUN_TIMEOUT);

    assert_same_bytes(&out.join("ticks.csv"), &reference.join("ticks.csv"));

    let (s_file, r_file) = (out.join("summary.json"), reference.join("summary.json"));
    let (summary, sim_summary) = (read_json(&s_file), read_json(&r_file));
    let ticks = (horizon_s * 1000.0).round() as u64 + 1;
    assert_eq!(u64_field(&summary, "ticks", &s_file), ticks);
    assert_eq!(
        field(&summary, "mode", &s_file),
        "lockstep",
        "{}",
        s_file.display()
    );
    for key in [
        "lost_ticks",
        "ticks_without_torque",
        "applied_torque_violations",
    ] {
        assert_eq!(
            u64_field(&summary, key, &s_file),
            0,
            "`{key}` of a lockstep run"
        );
    }
    for key in DETERMINISTIC_SUMMARY_FIELDS {
        assert_eq!(
            field(&summary, key, &s_file),
            field(&sim_summary, key, &r_file),
            "`{key}` of the lockstep monitor's summary differs from sim's"
        );
    }
    run.finish();
}

#[test]
fn lockstep_adrc_is_byte_identical_to_sim() {
    lockstep_matches_sim("ls-adrc", Law::Adrc, 10.0);
}

#[test]
fn lockstep_quaternion_pd_is_byte_identical_to_sim() {
    lockstep_matches_sim("ls-pd", Law::QuaternionPd, 10.0);
}

#[test]
fn realtime_two_seconds_records_every_tick_within_bounds() {
    let _serial = serial();
    let mut run = Run::new("rt");
    let config = run.write_config("config.toml", &scenario(2.0, Mode::Realtime));
    let out = run.path("loop");
    start_loop(&mut run, &config, Mode::Realtime, Law::Adrc, &out);
    finish_loop(&mut run, RUN_TIMEOUT);

    let s_file = out.join("summary.json");
    let summary = read_json(&s_file);
    assert_eq!(field(&summary, "mode", &s_file), "realtime", "{summary:#}");
    assert_eq!(u64_field(&summary, "ticks", &s_file), 2001, "{summary:#}");
    assert_eq!(u64_field(&summary, "lost_ticks", &s_file), 0, "{summary:#}");
    // Law (16) is bounded by M_i2 ≤ Γ̄ by construction, and the plant never applies more than
    // Γ̄: neither count depends on timing.
    assert_eq!(
        u64_field(&summary, "torque_bound_violations", &s_file),
        0,
        "{summary:#}"
    );
    assert_eq!(
        u64_field(&summary, "applied_torque_violations", &s_file),
        0,
        "{summary:#}"
    );

    let latency = field(&summary, "latency_ns", &s_file);
    let p: Vec<u64> = ["p50", "p99", "p999", "max"]
        .iter()
        .map(|k| {
            latency
                .get(k)
                .and_then(Value::as_u64)
                .unwrap_or_else(|| panic!("latency_ns.{k} missing: {summary:#}"))
        })
        .collect();
    assert!(p[0] > 0, "latency_ns.p50 = 0: {latency}");
    assert!(
        p.windows(2).all(|w| w[0] <= w[1]),
        "latency percentiles not ordered p50 ≤ p99 ≤ p999 ≤ max: {latency}"
    );

    let (_, rows) = csv_rows(&out.join("ticks.csv"));
    assert_eq!(rows.len(), 2001, "data rows of ticks.csv");
    for (k, row) in rows.iter().enumerate() {
        assert_eq!(
            row[0],
            k.to_string(),
            "row {k} of ticks.csv has tick {}",
            row[0]
        );
    }
    run.finish();
}

#[test]
fn two_runs_at_once_with_different_prefixes_stay_apart() {
    let _serial = serial();
    // Two different loops (law and initial attitude both differ), so that a sample crossing
    // from one run to the other would show in its log.
    let mut a = Run::new("pair-a");
    let mut b = Run::new("pair-b");
    // The full 10 s horizon: a lockstep run takes a fraction of a second, and the two must
    // overlap for the test to mean anything.
    let config_a = a.write_config("config.toml", &scenario(10.0, Mode::Lockstep));
    let mut cb = scenario(10.0, Mode::Lockstep);
    cb.scenario.q0 = [0.9, 0.1, -0.3, 0.2];
    let config_b = b.write_config("config.toml", &cb);
    let (law_a, law_b) = (Law::Adrc, Law::QuaternionPd);
    let (ref_a, ref_b) = (a.path("sim"), b.path("sim"));
    a.sim_reference("sim", &config_a, law_a, &ref_a);
    b.sim_reference("sim", &config_b, law_b, &ref_b);
    assert_ne!(
        std::fs::read(ref_a.join("ticks.csv")).unwrap(),
        std::fs::read(ref_b.join("ticks.csv")).unwrap(),
        "the two references must differ for the test to mean anything"
    );

    let (out_a, out_b) = (a.path("loop"), b.path("loop"));
    start_peers(&mut a, &config_a, Mode::Lockstep, law_a, &out_a);
    start_peers(&mut b, &config_b, Mode::Lockstep, law_b, &out_b);
    start_plant(&mut a, &config_a, Mode::Lockstep);
    start_plant(&mut b, &config_b, Mode::Lockstep);
    finish_loop(&mut a, RUN_TIMEOUT);
    finish_loop(&mut b, RUN_TIMEOUT);

    assert_same_bytes(&out_a.join("ticks.csv"), &ref_a.join("ticks.csv"));
    assert_same_bytes(&out_b.join("ticks.csv"), &ref_b.join("ticks.csv"));
    // The premise: the two loops really ran at the same time (CLOCK_MONOTONIC is shared by
    // all processes of the host).
    let (span_a, span_b) = (publish_span(&out_a), publish_span(&out_b));
    assert!(
        span_a.0 < span_b.1 && span_b.0 < span_a.1,
        "the two runs did not overlap in time: State publish times {span_a:?} and {span_b:?}"
    );
    a.finish();
    b.finish();
}

/// The first and last `state_publish_ns` of a run's `timing.csv`.
fn publish_span(out: &Path) -> (u64, u64) {
    let file = out.join("timing.csv");
    let (header, rows) = csv_rows(&file);
    let col = header
        .split(',')
        .position(|c| c == "state_publish_ns")
        .unwrap_or_else(|| {
            panic!(
                "{} has no state_publish_ns column: {header}",
                file.display()
            )
        });
    let stamps: Vec<u64> = rows
        .iter()
        .filter_map(|r| r.get(col)?.parse().ok())
        .collect();
    match (stamps.iter().min(), stamps.iter().max()) {
        (Some(&lo), Some(&hi)) => (lo, hi),
        _ => panic!("{} has no State publish times", file.display()),
    }
}

/// `binary` refuses a bad config (exit 2, the message names the problem), an unknown key, a
/// missing file and a bad prefix, and prints a help naming --config and --prefix.
fn refuses_bad_input(binary: &str) {
    let _serial = serial();
    let exe = bin(binary);
    let mut run = Run::new(&format!("cfg-{binary}"));
    let out = run.path("out");
    let extra: Vec<OsString> = if binary == "monitor" {
        vec!["--out".into(), out.clone().into(), "--no-figures".into()]
    } else {
        Vec::new()
    };
    let with = |config: &Path, prefix: &str| -> Vec<OsString> {
        let mut v: Vec<OsString> = vec![
            "--config".into(),
            config.into(),
            "--prefix".into(),
            prefix.into(),
        ];
        v.extend(extra.iter().cloned());
        v
    };
    let prefix = run.prefix.clone();

    let expect_refusal = |run: &mut Run, case: &str, args: Vec<OsString>, needle: &str| {
        let status = run.run_tool(case, &exe, args, QUICK_TIMEOUT);
        let stderr = run.stderr(case);
        assert_eq!(
            status.code(),
            Some(2),
            "{binary} {case}: expected exit 2, got {}; stderr:\n{stderr}",
            describe(status)
        );
        assert!(
            stderr.contains(needle),
            "{binary} {case}: stderr does not contain {needle:?}:\n{stderr}"
        );
    };

    let bad = run.write_file(
        "bad-inertia.toml",
        "[vehicle]\ninertia_kg_m2 = [1e-5, 0.0, 2e-5]\n",
    );
    expect_refusal(
        &mut run,
        "bad-value",
        with(&bad, &prefix),
        "`vehicle.inertia_kg_m2[1]` must be > 0",
    );

    let unknown = run.write_file(
        "unknown-key.toml",
        "[vehicle]\ninertia_kg_m2 = [1e-5, 1e-5, 2e-5]\ninertia_typo = 1.0\n",
    );
    expect_refusal(
        &mut run,
        "unknown-key",
        with(&unknown, &prefix),
        "inertia_typo",
    );

    let missing = run.path("no-such-config.toml");
    let missing_str = missing.display().to_string();
    expect_refusal(
        &mut run,
        "missing-file",
        with(&missing, &prefix),
        &missing_str,
    );

    let good = run.write_config("good.toml", &scenario(0.1, Mode::Lockstep));
    expect_refusal(
        &mut run,
        "bad-prefix",
        with(&good, "bad/prefix"),
        "bad/prefix",
    );

    let status = run.run_tool("help", &exe, ["--help"], QUICK_TIMEOUT);
    let help = run.stdout("help");
    assert!(status.success(), "{binary} --help: {}", describe(status));
    for opt in ["--config", "--prefix"] {
        assert!(
            help.contains(opt),
            "{binary} --help does not mention {opt}:\n{help}"
        );
    }
    run.finish();
}

#[test]
fn plant_refuses_bad_input() {
    refuses_bad_input("plant");
}

#[test]
fn controller_refuses_bad_input() {
    refuses_bad_input("controller");
}

#[test]
fn observer_refuses_bad_input() {
    refuses_bad_input("observer");
}

#[test]
fn monitor_refuses_bad_input() {
    refuses_bad_input("monitor");
}

/// `scripts/launch.sh` runs a 2 s scenario in `mode` to completion, writes the pid files and the
/// summary, and cleans the prefix's iceoryx2 files itself.
fn launcher_runs(tag: &str, mode: Mode) {
    let _serial = serial();
    let mut run = Run::new(tag);
    let config = run.write_config("config.toml", &scenario(2.0, mode));
    let extra: Vec<OsString> = vec!["--mode".into(), support::mode_arg(mode).into()];
    let out = run.launch(&config, extra, RUN_TIMEOUT, "launch.sh");
    for name in ["plant", "controller", "observer", "monitor"] {
        let pid: PathBuf = out.join("pids").join(format!("{name}.pid"));
        let text =
            std::fs::read_to_string(&pid).unwrap_or_else(|e| panic!("{}: {e}", pid.display()));
        assert!(
            text.trim().parse::<u32>().is_ok(),
            "{} does not hold a pid: {text:?}",
            pid.display()
        );
    }
    let s_file = out.join("summary.json");
    let summary = read_json(&s_file);
    assert_eq!(u64_field(&summary, "ticks", &s_file), 2001, "{summary:#}");
    assert_eq!(
        field(&summary, "mode", &s_file),
        support::mode_arg(mode),
        "{summary:#}"
    );
    // The launcher cleans the prefix itself (before the guard's own cleanup).
    let left = leftover_files(&run.prefix);
    assert!(
        left.is_empty(),
        "launch.sh left iceoryx2 files of its prefix: {left:#?}"
    );
    run.finish();
}

#[test]
fn launcher_runs_lockstep() {
    launcher_runs("launch-ls", Mode::Lockstep);
}

#[test]
fn launcher_runs_realtime() {
    launcher_runs("launch-rt", Mode::Realtime);
}
