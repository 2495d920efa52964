//! The latency benchmark's quick run (`scripts/bench.sh --quick`), so that it cannot rot: it
//! must finish, write every output, cover every transport and mode, leave nothing behind, and
//! its figures must be what a run of that length implies.
//!
//! Latency is never judged (the machine is a noisy shared VM). What is checked is what the
//! run's own records imply: every run ran all its ticks (the count is exact, set by the quick
//! plan); a realtime run kept its rate to 1 % between its first and last tick, once the time
//! its plant lost to schedule slips (stalls it re-anchored after, each in its log) is taken
//! out; no process used more CPU than the machine has; the percentiles of each run are ordered
//! and are those of its histogram file, whose sample count is the run's ticks less the misses.
//! Each row is the median of its runs (`repeats`, at least [`REPEATS`]), interleaved with its
//! loop-shaped floor (a row of its own), and every realtime and lockstep row of the loop
//! carries its ratios to that floor, which are the medians of the pairs' ratios computed here
//! again from the runs. The benchmark runs with `--retries 0`, so that every figure of
//! bench.json comes from the one attempt whose summary and logs are on disk. It starts the release binaries from
//! `target/release` (or `ADRC_BIN_DIR`): run `scripts/test.sh`, which builds them first.

mod support;

use std::collections::BTreeMap;
use std::ffi::OsString;
use std::fs;
use std::path::Path;
use std::process::Command;
use std::time::Duration;

use serde_json::Value;
use support::{bin, bin_dir, describe, leftover_files, read_json, workspace_dir, Run};

/// Watchdog of the quick run (about two minutes on an idle 2-core machine: ~60 runs of 1–2 s,
/// each started, settled and exported; twice that beside a build).
const QUICK_TIMEOUT: Duration = Duration::from_secs(600);

/// Runs per row in the quick plan (`REPEATS_QUICK` in bench/src/bench.rs): the issue asks for
/// at least 3.
const REPEATS: usize = 3;

/// The quick plan (`adrc-bench --quick`, bench/src/bench.rs `plan`), as this test expects it:
/// the in-process floor's ticks,
const FLOOR_TICKS: u64 = 20_000;
/// the four-process lockstep runs' ticks after tick 0 (a 20 s horizon at 1 ms),
const LOCKSTEP_TICKS: u64 = 20_000;
/// a realtime four-process run's length, s,
const REALTIME_S: f64 = 2.0;
/// the two-process loop's ticks after tick 0, paced at 1 kHz and free-running.
const PAIR_PACED_TICKS: u64 = 1_000;
const PAIR_FREE_TICKS: u64 = 5_000;

/// A realtime run's achieved rate, ticks per second between its first and its last tick with
/// the slipped time taken out, is within this fraction of the asked rate.
///
/// Justification (arithmetic): the plant's tick k is due at t0 + k·h; a tick that is not
/// flagged as a slip starts at most `catch_up_ticks` (10) periods late (later re-anchors the
/// schedule, and the plant logs by how much). So the first and the last tick move the span by
/// at most 10 periods: 0.5 % of a 2 s run at 1 kHz, 0.1 % at 5 kHz, 1 % of the 1 s
/// pathological run, every quick run's share being ≤ 1 %. The two-process loop catches up
/// without limit and its span ends at the last answer received: the same 1 %, plus a tick per
/// deadline miss (see `pair_rate_ok`). Measured on this VM: the four-process runs within
/// 0.01 % idle, 0.55 % beside a one-core hog (the 1 s run, after 51 slips, 0.83 s of them;
/// the 5 kHz run after 354 slips within 0.004 %); the undisturbed loop runs within 0.25 %.
/// A plant paced at half the rate is off by 50 % (measured: 500.00 ticks/s).
const RATE_TOLERANCE: f64 = 0.01;

/// The plant logs each slip's size in ms with one decimal: off by up to this, s.
const SLIP_LOG_ROUNDING_S: f64 = 0.05e-3;

/// The two-process loop keeps no record of its stalls (it catches up without limit, and a
/// round trip per late tick under load can take far longer than the stall): its rate is held
/// to [`RATE_TOLERANCE`] unless the benchmark's own record of the other work on the machine
/// during the run (`foreign_cpu_percent`, `foreign_cpu_peak_percent`) shows more than this on
/// average, % of a CPU ... (1 % of a 1 s run is 10 ms: a second in which other work took 40 %
/// of a CPU can hold the plant side back that long; measured: 763 ticks/s beside a release
/// build, within 0.25 % otherwise.) These are the figures adrc-bench calls "disturbed" too.
const DISTURBED_PERCENT: f64 = 15.0;
/// ... or this in its worst second. A disturbed loop must still not be faster than asked.
const DISTURBED_PEAK_PERCENT: f64 = 40.0;

fn num(e: &Value, key: &str) -> f64 {
    e.get(key)
        .and_then(Value::as_f64)
        .unwrap_or_else(|| panic!("entry has no number `{key}`: {e:#}"))
}

fn count(e: &Value, key: &str) -> u64 {
    e.get(key)
        .and_then(Value::as_u64)
        .unwrap_or_else(|| panic!("no count `{key}` in {e:#}"))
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

/// An HdrHistogram percentile file: its rows (value in µs, percentile, count at or below the
/// value) and its footer's max (µs) and total count.
struct Hgrm {
    rows: Vec<(f64, f64, u64)>,
    max_us: f64,
    total: u64,
}

fn read_hgrm(path: &Path) -> Hgrm {
    let text =
        fs::read_to_string(path).unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    let mut rows = Vec::new();
    for line in text.lines().filter(|l| !l.starts_with('#')) {
        let f: Vec<&str> = line.split_whitespace().collect();
        if f.len() < 3 {
            continue;
        }
        if let (Ok(v), Ok(p), Ok(c)) = (f[0].parse(), f[1].parse(), f[2].parse()) {
            rows.push((v, p, c));
        } else if f[0] != "Value" {
            panic!("{}: a row that does not parse: {line:?}", path.display());
        }
    }
    // `#[Max     =    12517.375, Total count    =          500]`
    let footer = text
        .lines()
        .find(|l| l.starts_with("#[Max"))
        .unwrap_or_else(|| panic!("{}: no #[Max ...] line:\n{text}", path.display()));
    let field = |key: &str| -> &str {
        footer
            .split(key)
            .nth(1)
            .and_then(|r| r.split(['=', ',', ']']).nth(1))
            .map(str::trim)
            .unwrap_or_else(|| panic!("{}: no {key} in {footer:?}", path.display()))
    };
    let max_us = field("Max")
        .parse()
        .unwrap_or_else(|e| panic!("{}: Max in {footer:?}: {e}", path.display()));
    let total = field("Total count")
        .parse()
        .unwrap_or_else(|e| panic!("{}: Total count in {footer:?}: {e}", path.display()));
    assert!(!rows.is_empty(), "{}: no rows:\n{text}", path.display());
    Hgrm {
        rows,
        max_us,
        total,
    }
}

/// The slips the plant logged: `tick K was X ms behind schedule`, in ms.
fn logged_slips_ms(log: &str) -> Vec<f64> {
    log.lines()
        .filter(|l| l.contains("behind schedule"))
        .map(|l| {
            l.split(" was ")
                .nth(1)
                .and_then(|r| r.split(" ms behind").next())
                .and_then(|v| v.trim().parse::<f64>().ok())
                .unwrap_or_else(|| panic!("a slip line that does not parse: {l:?}"))
        })
        .collect()
}

/// `key = N` of a TOML file's text.
fn toml_count(text: &str, key: &str) -> u64 {
    text.lines()
        .find_map(|l| {
            l.split_once('=')
                .filter(|(k, _)| k.trim() == key)
                .map(|(_, v)| v.trim().parse::<u64>())
        })
        .and_then(Result::ok)
        .unwrap_or_else(|| panic!("no `{key} = N` in:\n{text}"))
}

/// A paced two-process loop: `ticks - 1` periods between the first State published and the
/// last Torque received. The span ends early by a period per missed tick at the end (the last
/// answer received is an earlier tick's), so the rate may be high by the misses' share too.
fn pair_rate_ok(rate: f64, asked: f64, ticks: u64, misses: u64) -> bool {
    let n = ticks.saturating_sub(1).max(1) as f64;
    let low = asked * (1.0 - RATE_TOLERANCE);
    let high = asked * (1.0 + RATE_TOLERANCE) * n / (n - misses as f64).max(1.0);
    (low..=high).contains(&rate)
}

#[test]
fn quick_benchmark_writes_every_output_and_leaves_nothing_behind() {
    // The benchmark runs loops, paced ones among them: it queues behind the other loop tests
    // of the machine like they do behind each other.
    let _serial = support::machine_serial();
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
        // One attempt per configuration: its summary and logs are the ones on disk.
        "--retries".into(),
        "0".into(),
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

    // One result line per row: `[i/N] = NAME: figures`.
    let text = &log;
    let progress = text
        .lines()
        .filter(|l| l.starts_with('[') && l.contains("] = "))
        .count();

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
    let ncpus = std::thread::available_parallelism().map_or(1, usize::from) as f64;
    // SAFETY: sysconf has no preconditions.
    let clk_tck = unsafe { libc::sysconf(libc::_SC_CLK_TCK) };
    assert!(clk_tck > 0, "sysconf(_SC_CLK_TCK) = {clk_tck}");
    for e in entries {
        check_row(e, entries, &out, ncpus, clk_tck as f64);
    }
    let md = fs::read_to_string(out.join("bench.md")).expect("bench.md");
    assert!(
        md.contains("| configuration |")
            && md.contains("## Goals")
            && md.contains("## Ratios to the floor"),
        "{md}"
    );
    let png = fs::read(out.join("latency_percentiles.png")).expect("the chart");
    assert!(
        png.starts_with(b"\x89PNG\r\n\x1a\n") && png.len() > 10_000,
        "not a PNG"
    );

    // Nothing left in shared memory, for any run of the benchmark.
    for e in entries.iter().flat_map(runs_of) {
        if let Some(prefix) = e["prefix"].as_str() {
            let left = leftover_files(prefix);
            assert!(left.is_empty(), "files of prefix {prefix} left: {left:#?}");
        }
    }
    let left = leftovers_of_base(&base);
    assert!(left.is_empty(), "files left: {left:#?}");
    run.finish();
}

/// The runs of a row (`repeats`), or the row itself when it is one run (the in-process floor).
fn runs_of(e: &Value) -> Vec<&Value> {
    match e["repeats"].as_array() {
        Some(r) if !r.is_empty() => r.iter().collect(),
        _ => vec![e],
    }
}

/// The median of `v` (of an even count: the mean of the two middle values), as bench.json
/// computes it.
fn median(v: &[f64]) -> f64 {
    let mut v = v.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    assert!(n > 0, "a median of nothing");
    if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    }
}

/// Within this relative error, two figures are the same number (JSON round trips of f64).
const SAME: f64 = 1e-9;

fn same(a: f64, b: f64) -> bool {
    (a - b).abs() <= SAME * a.abs().max(b.abs()).max(1.0)
}

/// `{median, min, max, n}` of bench.json against the values it summarises.
fn check_stat(name: &str, what: &str, stat: &Value, values: &[f64]) {
    assert!(!values.is_empty(), "{name}: {what}: no values");
    let m = median(values);
    let lo = values.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    for (key, want) in [("median", m), ("min", lo), ("max", hi)] {
        let got = num(stat, key);
        assert!(
            same(got, want),
            "{name}: {what}.{key} = {got}, from the runs {want}"
        );
    }
    assert_eq!(count(stat, "n") as usize, values.len(), "{name}: {what}.n");
}

/// A row: each of its runs as its raw data confirms it; the row the medians of its runs; a
/// loop row's ratios those of its pairs with its floor's runs.
fn check_row(e: &Value, all: &[Value], out: &Path, ncpus: f64, clk_tck: f64) {
    let name = e["name"].as_str().expect("a name");
    let runs = runs_of(e);
    for r in &runs {
        check_run(r, out, ncpus, clk_tck);
    }
    let group = e["group"].as_str().unwrap_or_default();
    if group == "floor" {
        assert!(e.get("repeats").is_none(), "{name}: one in-process run");
        return;
    }
    assert!(
        runs.len() >= REPEATS,
        "{name}: {} runs, the quick plan has {REPEATS}",
        runs.len()
    );
    // The row's figures are the runs' medians.
    for k in ["p50", "p99", "p999", "p9999", "max"] {
        let v: Vec<f64> = runs.iter().map(|r| num(&r["latency_ns"], k)).collect();
        assert_eq!(
            num(&e["latency_ns"], k),
            median(&v).round(),
            "{name}: latency_ns.{k} is not the median of {v:?}"
        );
        check_stat(
            name,
            &format!("spread.latency_ns.{k}"),
            &e["spread"]["latency_ns"][k],
            &v,
        );
    }
    let misses: Vec<f64> = runs.iter().map(|r| num(r, "deadline_misses")).collect();
    assert_eq!(
        num(e, "deadline_misses"),
        median(&misses).round(),
        "{name}: misses"
    );
    check_stat(
        name,
        "spread.deadline_misses",
        &e["spread"]["deadline_misses"],
        &misses,
    );
    let rates: Vec<f64> = runs.iter().map(|r| num(r, "tick_rate_hz")).collect();
    assert!(
        same(num(e, "tick_rate_hz"), median(&rates)),
        "{name}: tick rate"
    );
    assert_eq!(
        count(&e["spread"], "repeats") as usize,
        runs.len(),
        "{name}: spread.repeats"
    );

    let kind = e["kind"].as_str().unwrap_or_default();
    let looped = matches!(
        group,
        "lockstep" | "realtime-1khz-sweep" | "realtime-5khz-sweep" | "realtime-long"
    );
    if !(looped && kind == "adrc") {
        assert!(
            e.get("floor_ratio").is_none(),
            "{name}: a ratio on a row without a floor"
        );
        return;
    }
    // Every realtime and lockstep row of the loop: its ratios to its floor, pair by pair.
    let r = &e["floor_ratio"];
    assert!(r.is_object(), "{name}: no floor_ratio");
    let floor_name = r["floor"].as_str().expect("floor_ratio.floor");
    let floor = all
        .iter()
        .find(|f| f["name"] == floor_name)
        .unwrap_or_else(|| panic!("{name}: its floor {floor_name} is not a row"));
    assert_eq!(floor["kind"], "floor", "{name}: {floor_name}");
    for key in ["group", "mode", "wait", "pinning", "rate_hz", "ticks"] {
        assert_eq!(floor[key], e[key], "{name}: the floor's {key}");
    }
    let floor_runs = runs_of(floor);
    assert_eq!(floor_runs.len(), runs.len(), "{name}: pairs");
    assert_eq!(
        count(r, "pairs") as usize,
        runs.len(),
        "{name}: floor_ratio.pairs"
    );
    let e2e = |x: &Value, k: &str| x["extra"]["end_to_end_ns"]["latency"][k].as_f64();
    let lat = |x: &Value, k: &str| x["latency_ns"][k].as_f64();
    type Get = fn(&Value, &str) -> Option<f64>;
    let mut ratios: Vec<(&str, Get, &str)> = vec![
        ("latency_p999", lat, "p999"),
        ("latency_p9999", lat, "p9999"),
    ];
    if e["mode"] == "realtime" {
        ratios.push(("end_to_end_p999", e2e, "p999"));
        ratios.push(("end_to_end_p9999", e2e, "p9999"));
    }
    for (key, get, k) in ratios {
        let v: Vec<f64> = runs
            .iter()
            .zip(&floor_runs)
            .filter_map(|(a, f)| match (get(a, k), get(f, k)) {
                (Some(a), Some(f)) if f > 0.0 => Some(a / f),
                _ => None,
            })
            .collect();
        assert_eq!(
            v.len(),
            runs.len(),
            "{name}: {key}: a pair without the figure"
        );
        check_stat(name, &format!("floor_ratio.{key}"), &r[key], &v);
    }
    let v: Vec<f64> = runs
        .iter()
        .zip(&floor_runs)
        .map(|(a, f)| num(a, "tick_rate_hz") / num(f, "tick_rate_hz"))
        .collect();
    check_stat(name, "floor_ratio.tick_rate", &r["tick_rate"], &v);
}

/// Everything one run of bench.json claims that its own raw data can confirm.
fn check_run(e: &Value, out: &Path, ncpus: f64, clk_tck: f64) {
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
    let (transport, mode) = (e["transport"].as_str(), e["mode"].as_str());
    let ticks = count(e, "ticks");
    let misses = count(e, "deadline_misses");
    let rate = num(e, "tick_rate_hz");
    let duration_s = num(e, "duration_s");
    let extra = &e["extra"];
    let extra_count = |key: &str| extra.get(key).map(|_| count(extra, key));
    assert!(
        rate > 0.0 && duration_s > 0.0,
        "{name}: rate {rate}, duration {duration_s}"
    );
    assert!(misses <= ticks, "{name}: {misses} misses of {ticks} ticks");
    for key in [
        "lost_ticks",
        "ticks_without_torque",
        "failsafe_ticks",
        "degraded_ticks",
    ] {
        if let Some(n) = extra_count(key) {
            assert!(n <= ticks, "{name}: {key} = {n} of {ticks} ticks");
        }
    }
    assert_eq!(
        extra_count("attempts").unwrap_or(1),
        1,
        "{name}: run with --retries 0"
    );
    // Ticks: exactly what the quick plan asks for; samples in the histogram: the ticks that
    // had a latency.
    let hgrm_path = out.join(e["hgrm"].as_str().expect("an hgrm file name"));
    let h = read_hgrm(&hgrm_path);
    let run_dir = out.join(extra["run_dir"].as_str().unwrap_or_default());
    if transport != Some("in-process") {
        // One CPU window for all processes, read from /proc (known on Linux).
        let w = &extra["cpu_window"];
        assert!(num(w, "seconds") > 0.0, "{name}: cpu_window {w}");
        assert_eq!(
            w["unknown"],
            serde_json::json!([]),
            "{name}: cpu_window {w}"
        );
        assert!(
            extra.get("steal_percent").is_some(),
            "{name}: no steal_percent"
        );
    }
    let group = e["group"].as_str();
    match (group, mode) {
        (Some("floor"), _) => {
            assert_eq!(ticks, FLOOR_TICKS, "{name}: ticks");
            let batch = extra_count("batch_ticks").expect("batch_ticks");
            assert_eq!(h.total * batch, ticks, "{name}: one sample per batch");
        }
        (Some("lockstep"), Some("lockstep")) => {
            // Lockstep has flow control: no State is lost, every tick has its row.
            assert_eq!(
                ticks,
                LOCKSTEP_TICKS + 1,
                "{name}: ticks 0..={LOCKSTEP_TICKS}"
            );
            assert_eq!(extra_count("lost_ticks"), Some(0), "{name}: lost ticks");
            // State k+1 carries tick k's latency (none for the last tick, none on a miss).
            assert_eq!(h.total, ticks - 1 - misses, "{name}: latency samples");
        }
        (Some("realtime-1khz-sweep" | "realtime-5khz-sweep"), Some("realtime")) => {
            let asked = num(e, "rate_hz");
            let n = (REALTIME_S * asked).round() as u64;
            let lost = extra_count("lost_ticks").expect("lost_ticks");
            assert_eq!(
                ticks + lost,
                n + 1,
                "{name}: ticks 0..={n} recorded or lost ({ticks} + {lost})"
            );
            if lost == 0 {
                assert_eq!(h.total, ticks - 1 - misses, "{name}: latency samples");
            } else {
                assert!(h.total + misses < ticks, "{name}: latency samples");
            }
            // The attempt on disk is the one of bench.json.
            let summary = read_json(&run_dir.join("summary.json"));
            assert_eq!(count(&summary, "ticks"), ticks, "{name}: summary.json");
            assert_eq!(num(&summary, "tick_rate_hz"), rate, "{name}: summary.json");
            let config = fs::read_to_string(run_dir.join("bench-config.toml"))
                .unwrap_or_else(|e| panic!("{name}: bench-config.toml: {e}"));
            let catch_up = toml_count(&config, "catch_up_ticks") as f64;
            let period_ms = 1e3 / asked;
            let log = fs::read_to_string(run_dir.join("logs/plant.log"))
                .unwrap_or_else(|e| panic!("{name}: plant.log: {e}"));
            let slips = logged_slips_ms(&log);
            let late_max_ms = num(&extra["tick_lateness_ns"], "max") * 1e-6;
            assert_eq!(
                slips.len() as u64,
                count(&summary, "schedule_slips"),
                "{name}: slips logged vs counted; plant.log:\n{log}"
            );
            // A slip is a tick more than catch_up_ticks periods late, and its lateness is
            // recorded (the log rounds to 0.1 ms).
            for &ms in &slips {
                assert!(
                    ms + 0.05 >= catch_up * period_ms && ms <= late_max_ms + 0.05,
                    "{name}: a slip of {ms} ms (catch-up {catch_up} periods of {period_ms} ms, \
                     largest lateness {late_max_ms} ms)"
                );
            }
            // The span between the first and the last State, less the slipped time.
            let span_s = (ticks - 1) as f64 / rate;
            let slipped_s = slips.iter().fold(0.0, |a, ms| a + ms * 1e-3);
            let achieved = n as f64 / (span_s - slipped_s);
            eprintln!(
                "measured: {name}: {ticks} ticks + {lost} lost, span {span_s:.6} s, {} slips \
                 ({slipped_s:.4} s), achieved {achieved:.3}/s of {asked}/s",
                slips.len()
            );
            // The rate to 1 %, and the log's rounding of each slip to 0.1 ms on top.
            let expected_s = n as f64 / asked;
            let rounding_s = slips.len() as f64 * SLIP_LOG_ROUNDING_S;
            assert!(
                (span_s - slipped_s - expected_s).abs() <= RATE_TOLERANCE * expected_s + rounding_s,
                "{name}: {achieved:.2} ticks/s achieved against {asked} asked ({n} periods in \
                 {span_s:.6} s less {slipped_s:.6} s slipped)"
            );
        }
        (Some("transport"), Some(m)) => {
            // The two-process loop: ticks 0..=N, a latency per answered tick.
            let paced = m == "realtime";
            let n = if paced {
                PAIR_PACED_TICKS
            } else {
                PAIR_FREE_TICKS
            };
            assert_eq!(ticks, n + 1, "{name}: ticks 0..={n}");
            assert_eq!(h.total, ticks - misses, "{name}: latency samples");
            if paced {
                let asked = num(e, "rate_hz");
                let foreign = [
                    num(extra, "foreign_cpu_percent"),
                    num(extra, "foreign_cpu_peak_percent"),
                ];
                let disturbed =
                    foreign[0] > DISTURBED_PERCENT || foreign[1] > DISTURBED_PEAK_PERCENT;
                eprintln!(
                    "measured: {name}: {rate:.3}/s of {asked}/s, {misses} misses, other work \
                     {:.0} % of a CPU ({:.0} % at peak){}",
                    foreign[0],
                    foreign[1],
                    if disturbed { ": disturbed" } else { "" }
                );
                if disturbed {
                    // Slow is explained by the run's own record of other work; fast is not.
                    assert!(
                        pair_rate_ok(rate, asked.min(rate), ticks, misses),
                        "{name}: {rate:.2} ticks/s against {asked} asked ({misses} misses)"
                    );
                } else {
                    assert!(
                        pair_rate_ok(rate, asked, ticks, misses),
                        "{name}: {rate:.2} ticks/s against {asked} asked ({misses} misses), \
                         undisturbed (other work {:.0} % of a CPU, {:.0} % at peak)",
                        foreign[0],
                        foreign[1]
                    );
                }
            } else {
                assert_eq!(
                    misses, 0,
                    "{name}: a free-running loop waits for every answer"
                );
            }
        }
        _ => panic!("{name}: a group/mode the quick run does not have: {group:?} {mode:?}"),
    }

    // Percentiles: ordered, and those of the histogram file.
    let l = &e["latency_ns"];
    let p: Vec<(f64, f64)> = [
        ("p50", 0.5),
        ("p99", 0.99),
        ("p999", 0.999),
        ("p9999", 0.9999),
        ("max", 1.0),
    ]
    .iter()
    .map(|&(k, q)| {
        let v = l
            .get(k)
            .and_then(Value::as_f64)
            .unwrap_or_else(|| panic!("{name}: no latency_ns.{k}: {l}"));
        (v, q)
    })
    .collect();
    assert!(p[0].0 > 0.0, "{name}: p50 not positive: {l}");
    assert!(
        p.windows(2).all(|w| w[0].0 <= w[1].0),
        "{name}: percentiles out of order: {l}"
    );
    assert!(
        (h.max_us - p[4].0 / 1e3).abs() <= 1e-3,
        "{name}: max {} ns, the histogram's {} µs",
        p[4].0,
        h.max_us
    );
    // v is the q-quantile of N samples: fewer than q·N lie below it, at least q·N at or below
    // (one sample either way for the rounding of q·N).
    let total = h.total as f64;
    for &(v_ns, q) in &p {
        let v = v_ns / 1e3;
        for &(value, _, at_or_below) in &h.rows {
            let c = at_or_below as f64;
            assert!(
                if value < v - 1e-3 {
                    c <= q * total + 1.0
                } else if value > v + 1e-3 {
                    c >= q * total - 1.0
                } else {
                    true
                },
                "{name}: the {q}-quantile {v} µs does not fit the histogram's row ({value} µs: \
                 {at_or_below} of {total} samples)"
            );
        }
    }

    // CPU: no process above the machine's CPUs. The per-process figures start from a
    // /proc/<pid>/stat reading in clock ticks (rounded down), so each may be high by a tick
    // over the run's wall time (≥ its loop's duration); the in-process floor's is getrusage's.
    let cpu = e["cpu_percent"]
        .as_object()
        .unwrap_or_else(|| panic!("{name}: cpu_percent"));
    let procs: Vec<&String> = cpu.keys().filter(|k| *k != "total").collect();
    let tick_pct = if transport == Some("in-process") {
        0.0
    } else {
        100.0 / clk_tck / duration_s
    };
    let mut sum = 0.0;
    for k in &procs {
        let c = cpu[k.as_str()].as_f64().expect("a number");
        assert!(
            (0.0..=100.0 * ncpus + tick_pct).contains(&c),
            "{name}: {k} used {c:.1} % CPU on {ncpus} CPUs"
        );
        sum += c;
    }
    let total = cpu.get("total").and_then(Value::as_f64).expect("total");
    assert!(
        (total - sum).abs() <= 1e-6 * sum.max(1.0),
        "{name}: cpu total {total} ≠ sum {sum}"
    );
    assert!(
        total <= 100.0 * ncpus + tick_pct * procs.len() as f64,
        "{name}: {total:.1} % CPU in all on {ncpus} CPUs"
    );
    let listed: Vec<String> = e["processes"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(Value::as_str)
                .map(str::to_string)
                .collect()
        })
        .unwrap_or_default();
    let mut listed_sorted = listed.clone();
    listed_sorted.sort();
    assert_eq!(
        listed_sorted,
        procs.iter().map(|s| s.to_string()).collect::<Vec<_>>(),
        "{name}: processes vs cpu_percent"
    );
    if let Some(cs) = e["context_switches"].as_object().filter(|o| !o.is_empty()) {
        let parts: BTreeMap<&String, u64> = cs
            .iter()
            .filter(|(k, _)| *k != "total")
            .map(|(k, v)| (k, v.as_u64().expect("a count")))
            .collect();
        assert_eq!(
            cs.get("total").and_then(Value::as_u64),
            Some(parts.values().sum()),
            "{name}: context switches"
        );
    }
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
