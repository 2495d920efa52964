//! The latency benchmark's quick run (`scripts/bench.sh --quick`), so that it cannot rot: it
//! must finish, write every output, cover every transport and mode, and leave nothing behind.
//!
//! Timing is never asserted (the machine is a noisy shared VM): only that the figures exist,
//! are positive and ordered. The benchmark starts the release binaries from `target/release`
//! (or `ADRC_BIN_DIR`): run `scripts/test.sh`, which builds them first.

mod support;

use std::ffi::OsString;
use std::fs;
use std::process::Command;
use std::time::Duration;

use serde_json::Value;
use support::{bin, bin_dir, describe, leftover_files, read_json, workspace_dir, Run};

/// Watchdog of the quick run (it takes well under a minute on an idle 2-core machine).
const QUICK_TIMEOUT: Duration = Duration::from_secs(300);

fn num(e: &Value, key: &str) -> f64 {
    e.get(key)
        .and_then(Value::as_f64)
        .unwrap_or_else(|| panic!("entry has no number `{key}`: {e:#}"))
}

/// Files of ours in /dev/shm or iceoryx2's root whose names start with `<base>-`.
fn leftovers_of_base(base: &str) -> Vec<String> {
    let start = format!("{base}-");
    let mut found = Vec::new();
    for dir in ["/dev/shm", support::ICEORYX_ROOT] {
        if let Ok(entries) = fs::read_dir(dir) {
            for e in entries.flatten() {
                let name = e.file_name().to_string_lossy().to_string();
                if name.starts_with(&start) {
                    found.push(format!("{dir}/{name}"));
                }
            }
        }
    }
    found
}

#[test]
fn quick_benchmark_writes_every_output_and_leaves_nothing_behind() {
    let _serial = support::serial();
    let _ = bin("adrc-bench");
    // The run's prefix is the benchmark's prefix base: configuration i runs on `<base>-<i>`.
    let mut run = Run::new("bench");
    let base = run.prefix.clone();
    let out = run.path("bench");
    let script = workspace_dir().join("scripts/bench.sh");
    let dir = bin_dir();
    let args: Vec<OsString> = vec![
        "--quick".into(),
        "--bin-dir".into(),
        dir.into(),
        "--out".into(),
        out.clone().into(),
        "--prefix".into(),
        base.clone().into(),
    ];
    let status = run.run_tool("bench", &script, args, QUICK_TIMEOUT);
    let log = format!("{}{}", run.stdout("bench"), run.stderr("bench"));
    let tail_of_log: String = {
        let lines: Vec<&str> = log.lines().collect();
        lines[lines.len().saturating_sub(60)..].join("\n")
    };
    assert!(
        status.success(),
        "scripts/bench.sh --quick failed ({}); log:\n{tail_of_log}",
        describe(status)
    );

    // One progress line per configuration.
    let text = &log;
    let progress = text.lines().filter(|l| l.starts_with('[')).count();

    let json = out.join("bench.json");
    let entries = read_json(&json);
    let entries = entries.as_array().expect("bench.json is an array");
    assert_eq!(
        progress,
        entries.len(),
        "one progress line per entry:\n{text}"
    );
    for (transport, mode) in [
        ("in-process", "in-process"),
        ("iceoryx2", "lockstep"),
        ("iceoryx2", "realtime"),
        ("uds", "lockstep"),
        ("uds", "realtime"),
    ] {
        assert!(
            entries
                .iter()
                .any(|e| e["transport"] == transport && e["mode"] == mode),
            "no {transport} {mode} entry in {}",
            json.display()
        );
    }
    assert!(
        entries
            .iter()
            .any(|e| e["mode"] == "realtime" && e["rate_hz"].as_f64() == Some(5000.0)),
        "no realtime entry at 5 kHz"
    );
    for e in entries {
        let name = e["name"].as_str().expect("a name");
        for key in [
            "transport",
            "mode",
            "wait",
            "pinning",
            "ticks",
            "tick_rate_hz",
            "deadline_misses",
            "cpu_percent",
        ] {
            assert!(e.get(key).is_some(), "{name}: no `{key}`");
        }
        assert!(num(e, "ticks") > 0.0, "{name}: no ticks");
        assert!(
            num(e, "tick_rate_hz") > 0.0,
            "{name}: tick rate not positive"
        );
        assert!(e["deadline_misses"].is_u64(), "{name}: deadline_misses");
        let l = &e["latency_ns"];
        let p: Vec<f64> = ["p50", "p99", "p999", "max"]
            .iter()
            .map(|k| {
                l.get(*k)
                    .and_then(Value::as_f64)
                    .unwrap_or_else(|| panic!("{name}: no latency_ns.{k}: {l}"))
            })
            .collect();
        assert!(p[0] > 0.0, "{name}: p50 not positive: {l}");
        assert!(
            p.windows(2).all(|w| w[0] <= w[1]),
            "{name}: percentiles out of order: {l}"
        );
        let cpu = e["cpu_percent"]["total"].as_f64();
        assert!(cpu.is_some_and(|c| c >= 0.0), "{name}: cpu_percent.total");
        let hgrm = out.join(e["hgrm"].as_str().expect("an hgrm file name"));
        let h = fs::read_to_string(&hgrm)
            .unwrap_or_else(|err| panic!("{name}: cannot read {}: {err}", hgrm.display()));
        assert!(
            h.contains("Percentile") && h.contains("#[Max"),
            "{name}: {h}"
        );
    }
    let md = fs::read_to_string(out.join("bench.md")).expect("bench.md");
    assert!(
        md.contains("| configuration |") && md.contains("## Goals"),
        "{md}"
    );
    let png = fs::read(out.join("latency_percentiles.png")).expect("the chart");
    assert!(
        png.starts_with(b"\x89PNG\r\n\x1a\n") && png.len() > 10_000,
        "not a PNG"
    );

    // Nothing left in shared memory, for any run of the benchmark.
    for e in entries {
        if let Some(prefix) = e["prefix"].as_str() {
            let left = leftover_files(prefix);
            assert!(left.is_empty(), "files of prefix {prefix} left: {left:#?}");
        }
    }
    let left = leftovers_of_base(&base);
    assert!(left.is_empty(), "files left: {left:#?}");
    run.finish();
}

#[test]
fn bench_explains_itself_and_refuses_bad_input() {
    let bench = bin("adrc-bench");
    let out = Command::new(&bench)
        .arg("--help")
        .output()
        .expect("run --help");
    let help = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{help}");
    for word in ["--quick", "--out", "--bin-dir", "bench.json"] {
        assert!(
            help.contains(word),
            "--help does not mention {word}:\n{help}"
        );
    }
    let out = Command::new(&bench)
        .args(["--bin-dir", "/nonexistent/adrc", "--out"])
        .arg(std::env::temp_dir().join("adrc-bench-refused"))
        .output()
        .expect("run");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("/nonexistent/adrc/plant not found"), "{err}");
    let out = Command::new(&bench)
        .args(["--prefix", "bad/prefix"])
        .output()
        .expect("run");
    assert_eq!(out.status.code(), Some(2));
}
