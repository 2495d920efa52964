//! The latency benchmark's quick run (`scripts/bench.sh --quick`), so that it cannot rot: it
//! must finish, write every output, cover every transport and mode, leave nothing behind, and
//! its figures must be what a run of that length implies.
//!
//! Latency is never judged (the machine is a noisy shared VM). What is checked is what the
//! run's own records imply: every configuration ran all its ticks (the count is exact, set by
//! the quick plan); a realtime run kept its rate to 1 % between its first and last tick, once
//! the time its plant lost to schedule slips (stalls it re-anchored after, each in its log) is
//! taken out; no process used more CPU than the machine has; the percentiles of bench.json are
//! ordered and are those of its histogram file, whose sample count is the run's ticks less the
//! misses. The benchmark runs with `--retries 0`, so that every figure of bench.json comes from
//! the one attempt whose summary and logs are on disk. It starts the release binaries from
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

/// Watchdog of the quick run (it takes well under a minute on an idle 2-core machine).
const QUICK_TIMEOUT: Duration = Duration::from_secs(300);

/// The quick plan (`adrc-bench --quick`, bench/src/bench.rs `plan`), as this test expects it:
/// the in-process floor's ticks,
const FLOOR_TICKS: u64 = 20_000;
/// the four-process lockstep runs' ticks after tick 0 (a 20 s horizon at 1 ms),
const LOCKSTEP_TICKS: u64 = 20_000;
/// a realtime four-process run's length, s (a pathological layout's is shorter),
const REALTIME_S: f64 = 2.0;
const PATHOLOGICAL_S: f64 = 1.0;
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
    let ncpus = std::thread::available_parallelism().map_or(1, usize::from) as f64;
    // SAFETY: sysconf has no preconditions.
    let clk_tck = unsafe { libc::sysconf(libc::_SC_CLK_TCK) };
    assert!(clk_tck > 0, "sysconf(_SC_CLK_TCK) = {clk_tck}");
    for e in entries {
        check_entry(e, &out, ncpus, clk_tck as f64);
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

/// Everything one entry of bench.json claims that its own raw data can confirm.
fn check_entry(e: &Value, out: &Path, ncpus: f64, clk_tck: f64) {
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
    let pathological = e["note"]
        .as_str()
        .is_some_and(|n| n.contains("pathological"));
    let hgrm_path = out.join(e["hgrm"].as_str().expect("an hgrm file name"));
    let h = read_hgrm(&hgrm_path);
    let run_dir = out.join("runs").join(name);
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
            let secs = if pathological {
                PATHOLOGICAL_S
            } else {
                REALTIME_S
            };
            let n = (secs * asked).round() as u64;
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
