//! The outputs: `bench.json` (one [`Entry`] per configuration) and `bench.md` (the tables and
//! the goals, judged from the entries).

use std::collections::BTreeMap;
use std::fmt::Write as _;

use adrc_monitor::summary::LatencyNs;
use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::repeats::{end_to_end, tick_lateness, FloorRatios, Spread, Stat};

/// `bench.json`.
pub const JSON_FILE: &str = "bench.json";
/// `bench.md`.
pub const MD_FILE: &str = "bench.md";
/// The chart.
pub const PNG_FILE: &str = "latency_percentiles.png";

/// Groups of configurations (one table each in `bench.md`).
pub mod group {
    /// The in-process floor.
    pub const FLOOR: &str = "floor";
    /// Lockstep, free-running: the maximum closed-loop tick rate.
    pub const LOCKSTEP: &str = "lockstep";
    /// The realtime sweep at 1 kHz.
    pub const SWEEP_1K: &str = "realtime-1khz-sweep";
    /// The realtime sweep at the higher rate.
    pub const SWEEP_HI: &str = "realtime-5khz-sweep";
    /// The long realtime runs (the default and the best alternative).
    pub const LONG: &str = "realtime-long";
    /// The two-process loop over iceoryx2 and over Unix domain sockets.
    pub const TRANSPORT: &str = "transport";
}

/// One configuration's figures.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Entry {
    /// Unique name; also the stem of its `.hgrm` file.
    pub name: String,
    /// Which table it belongs to (see [`group`]).
    pub group: String,
    /// `iceoryx2`, `uds` or `in-process`.
    pub transport: String,
    /// The processes of the run (`plant`, `controller`, `observer`, `monitor`).
    pub processes: Vec<String>,
    /// `realtime`, `lockstep` or `in-process`.
    pub mode: String,
    /// Wait strategy of plant, controller and observer: one name when they agree, else
    /// `plant/controller/observer`, e.g. `spin/spin/block`.
    pub wait: String,
    /// `none`, `shared`, `split` or `dedicated`.
    pub pinning: String,
    /// The paced tick rate, Hz; null when free-running.
    pub rate_hz: Option<f64>,
    /// Wall time of the loop, s.
    pub duration_s: f64,
    /// Ticks recorded.
    pub ticks: u64,
    /// Loop latency (State published → Torque received by the plant), ns; for the in-process
    /// floor: the computation of one tick, ns (percentiles over batches).
    pub latency_ns: Option<LatencyNs>,
    /// Ticks per second achieved.
    pub tick_rate_hz: f64,
    /// Ticks whose Torque missed the deadline.
    pub deadline_misses: u64,
    /// CPU time (user + system) per process as % of the wall time from the run's start (the
    /// plant's start) to that process's exit (100 = one CPU busy), plus `total`, their sum.
    pub cpu_percent: BTreeMap<String, f64>,
    /// Context switches (voluntary + involuntary) per process over the same window, plus
    /// `total`.
    pub context_switches: BTreeMap<String, u64>,
    /// The HdrHistogram percentile file beside `bench.json`.
    pub hgrm: Option<String>,
    /// The iceoryx2 prefix of the run.
    pub prefix: Option<String>,
    /// Why a run is special (pathological, shortened, ...).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub note: Option<String>,
    /// Anything else measured (lost ticks, per-hop percentiles, the floor's parts).
    #[serde(skip_serializing_if = "BTreeMap::is_empty", default)]
    pub extra: BTreeMap<String, Value>,
    /// `adrc` (the project's loop), `floor` (the loop-shaped floor, `adrc-bench floor-node`),
    /// `computation` (the in-process floor).
    #[serde(default = "adrc_kind")]
    pub kind: String,
    /// Over the repeats of a row: every figure's median with its min–max.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub spread: Option<Spread>,
    /// A realtime or lockstep row of the loop: its ratios to its floor over the interleaved
    /// pairs.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub floor_ratio: Option<FloorRatios>,
    /// The runs this row is the median of, in the order they ran (each a row of its own).
    #[serde(skip_serializing_if = "Vec::is_empty", default)]
    pub repeats: Vec<Entry>,
}

fn adrc_kind() -> String {
    "adrc".into()
}

impl Entry {
    /// An entry with its identity set and nothing measured yet.
    #[must_use]
    pub fn new(name: &str, group: &str, transport: &str, mode: &str) -> Entry {
        Entry {
            name: name.into(),
            group: group.into(),
            transport: transport.into(),
            processes: Vec::new(),
            mode: mode.into(),
            wait: String::new(),
            pinning: String::new(),
            rate_hz: None,
            duration_s: 0.0,
            ticks: 0,
            latency_ns: None,
            tick_rate_hz: 0.0,
            deadline_misses: 0,
            cpu_percent: BTreeMap::new(),
            context_switches: BTreeMap::new(),
            hgrm: None,
            prefix: None,
            note: None,
            extra: BTreeMap::new(),
            kind: adrc_kind(),
            spread: None,
            floor_ratio: None,
            repeats: Vec::new(),
        }
    }

    /// The progress/summary line figures: `p50=8.1us p99=23.1us ...`.
    #[must_use]
    pub fn figures(&self) -> String {
        let lat = self
            .latency_ns
            .map_or("no latency samples".to_string(), |l| {
                format!(
                    "min={} mean={} p50={} p99={} p99.9={} p99.99={} max={}",
                    us(l.min),
                    us(l.mean.round() as u64),
                    us(l.p50),
                    us(l.p99),
                    us(l.p999),
                    us(l.p9999),
                    us(l.max)
                )
            });
        let cpu = self
            .cpu_percent
            .get("total")
            .map_or(String::new(), |c| format!(" cpu={c:.0}%"));
        if self.mode == "in-process" {
            return format!("per tick {lat}, {:.0} ticks/s", self.tick_rate_hz);
        }
        format!(
            "{lat} misses={} rate={:.0}/s{cpu}",
            self.deadline_misses, self.tick_rate_hz
        )
    }
}

/// `12.3us`, `1.23ms`.
#[must_use]
pub fn us(ns: u64) -> String {
    if ns >= 1_000_000 {
        format!("{:.2}ms", ns as f64 / 1e6)
    } else if ns < 1000 {
        format!("{:.2}us", ns as f64 / 1e3)
    } else {
        format!("{:.1}us", ns as f64 / 1e3)
    }
}

/// µs for a table cell: 3 significant digits.
fn cell_us(ns: u64) -> String {
    let v = ns as f64 / 1e3;
    if v >= 100.0 {
        format!("{v:.0}")
    } else if v >= 10.0 {
        format!("{v:.1}")
    } else {
        format!("{v:.2}")
    }
}

fn rate(e: &Entry) -> String {
    match e.rate_hz {
        Some(r) if r >= 1000.0 => format!("{} kHz", r / 1000.0),
        Some(r) => format!("{r} Hz"),
        None => "free".to_string(),
    }
}

fn cpu_cell(e: &Entry) -> String {
    let order = ["plant", "controller", "observer", "monitor"];
    let parts: Vec<String> = order
        .iter()
        .filter_map(|p| e.cpu_percent.get(*p).map(|c| format!("{c:.0}")))
        .collect();
    let total = e.cpu_percent.get("total").copied().unwrap_or(0.0);
    if parts.len() > 1 {
        format!("{total:.0} ({})", parts.join("/"))
    } else {
        format!("{total:.0}")
    }
}

fn cs_per_tick(e: &Entry) -> String {
    match e.context_switches.get("total") {
        Some(&n) if e.ticks > 0 => format!("{:.2}", n as f64 / e.ticks as f64),
        _ => "-".to_string(),
    }
}

/// `25.0 (21.0–30.1)`: a median in µs with the spread of its repeats, when it has any.
fn cell_spread(median_ns: u64, s: Option<&Stat>) -> String {
    match s {
        Some(s) if s.n > 1 => format!(
            "{} ({}–{})",
            cell_us(median_ns),
            cell_us(s.min.round() as u64),
            cell_us(s.max.round() as u64)
        ),
        _ => cell_us(median_ns),
    }
}

/// `1.05× (0.91–1.30)`, or `-`.
fn cell_ratio(r: Option<&Stat>) -> String {
    match r {
        Some(r) if r.n > 1 => format!("{:.2}× ({:.2}–{:.2})", r.median, r.min, r.max),
        Some(r) => format!("{:.2}×", r.median),
        None => "-".into(),
    }
}

fn lat_cells(e: &Entry) -> String {
    let spread = |k: &str| e.spread.as_ref().and_then(|s| s.latency_ns.get(k));
    let e2e_spread = |k: &str| e.spread.as_ref().and_then(|s| s.end_to_end_ns.get(k));
    let lat = match e.latency_ns {
        Some(l) => format!(
            "{} | {} | {} | {} | {} | {} | {}",
            cell_us(l.min),
            cell_us(l.mean.round() as u64),
            cell_us(l.p50),
            cell_us(l.p99),
            cell_spread(l.p999, spread("p999")),
            cell_spread(l.p9999, spread("p9999")),
            cell_us(l.max)
        ),
        None => "- | - | - | - | - | - | -".to_string(),
    };
    let e2e = match end_to_end(e) {
        Some(l) => format!(
            "{} | {}",
            cell_spread(l.p999, e2e_spread("p999")),
            cell_spread(l.p9999, e2e_spread("p9999"))
        ),
        None => "- | -".to_string(),
    };
    // cyclictest's min / avg / max of how late the plant woke.
    let late = tick_lateness(e).map_or("-".to_string(), |l| {
        format!(
            "{} / {} / {}",
            cell_us(l.min),
            cell_us(l.mean.round() as u64),
            cell_us(l.max)
        )
    });
    format!("{lat} | {e2e} | {late}")
}

fn misses_cell(e: &Entry) -> String {
    match e.spread.as_ref().and_then(|s| s.deadline_misses) {
        Some(s) if s.n > 1 && s.min < s.max => {
            format!("{} ({:.0}–{:.0})", e.deadline_misses, s.min, s.max)
        }
        _ => e.deadline_misses.to_string(),
    }
}

fn repeats_cell(e: &Entry) -> String {
    e.spread
        .as_ref()
        .map_or("1".to_string(), |s| s.repeats.to_string())
}

fn table(out: &mut String, entries: &[&Entry]) {
    out.push_str(
        "| configuration | loop | wait | pinning | rate | runs | ticks | min µs | mean µs | p50 µs \
         | p99 µs | p99.9 µs | p99.99 µs | max µs | e2e p99.9 µs | e2e p99.99 µs \
         | lateness min / mean / max µs | misses | ticks/s | CPU % total (P/C/O/M) | ctx sw/tick |\n",
    );
    out.push_str(
        "|---|---|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:\
         |---:|---:|\n",
    );
    for e in entries {
        let note = e
            .note
            .as_deref()
            .map_or(String::new(), |n| format!(" ({n})"));
        let _ = writeln!(
            out,
            "| `{}`{note} | {} | {} | {} | {} | {} | {} | {} | {} | {:.0} | {} | {} |",
            e.name,
            e.kind,
            e.wait,
            e.pinning,
            rate(e),
            repeats_cell(e),
            e.ticks,
            lat_cells(e),
            misses_cell(e),
            e.tick_rate_hz,
            cpu_cell(e),
            cs_per_tick(e),
        );
    }
}

/// Every row of the loop with a floor: its ratios to it, medians over the interleaved pairs
/// with their spread.
fn ratio_table(out: &mut String, entries: &[Entry]) {
    let rows: Vec<&Entry> = entries.iter().filter(|e| e.floor_ratio.is_some()).collect();
    if rows.is_empty() {
        return;
    }
    let _ = writeln!(out, "## Ratios to the floor\n");
    out.push_str(
        "Each figure of the loop ÷ the same figure of its loop-shaped floor (the same four \
         processes, transport, waits, pinning and monitor, without the computation), run by run \
         over the interleaved pairs (floor, loop, floor, loop, …): the median ratio, and the \
         smallest and largest of the pairs' ratios. Loop latency: State published → Torque \
         received; end-to-end (e2e): the tick's due time → Torque received, every tick.\n\n",
    );
    out.push_str(
        "| configuration | pairs | p99.9 ÷ floor | p99.99 ÷ floor | e2e p99.9 ÷ floor \
         | e2e p99.99 ÷ floor | ticks/s ÷ floor | misses (floor) |\n",
    );
    out.push_str("|---|---:|---:|---:|---:|---:|---:|---:|\n");
    for e in rows {
        let r = e.floor_ratio.as_ref().expect("filtered");
        let floor_misses = entries
            .iter()
            .find(|f| f.name == r.floor)
            .map_or("-".to_string(), |f| f.deadline_misses.to_string());
        let _ = writeln!(
            out,
            "| `{}` | {} | {} | {} | {} | {} | {} | {} ({floor_misses}) |",
            e.name,
            r.pairs,
            cell_ratio(r.latency_p999.as_ref()),
            cell_ratio(r.latency_p9999.as_ref()),
            cell_ratio(r.end_to_end_p999.as_ref()),
            cell_ratio(r.end_to_end_p9999.as_ref()),
            cell_ratio(r.tick_rate.as_ref()),
            e.deadline_misses,
        );
    }
    out.push('\n');
}

/// The transport comparison: iceoryx2 and UDS side by side per (mode, wait, pinning).
fn transport_table(out: &mut String, entries: &[Entry]) {
    let pairs: Vec<(&Entry, &Entry)> = entries
        .iter()
        .filter(|e| e.group == group::TRANSPORT && e.transport == "iceoryx2")
        .filter_map(|i| {
            entries
                .iter()
                .find(|u| {
                    u.group == group::TRANSPORT
                        && u.transport == "uds"
                        && u.mode == i.mode
                        && u.wait == i.wait
                        && u.pinning == i.pinning
                        && u.rate_hz == i.rate_hz
                })
                .map(|u| (i, u))
        })
        .collect();
    if pairs.is_empty() {
        return;
    }
    out.push_str(
        "| mode | wait | pinning | iceoryx2 p50 / p99 / p99.9 µs | UDS p50 / p99 / p99.9 µs \
         | p99 UDS ÷ iceoryx2 | ticks/s iceoryx2 / UDS | CPU % iceoryx2 / UDS |\n",
    );
    out.push_str("|---|---|---|---:|---:|---:|---:|---:|\n");
    for (i, u) in pairs {
        let three = |e: &Entry| {
            e.latency_ns.map_or("-".into(), |l| {
                format!(
                    "{} / {} / {}",
                    cell_us(l.p50),
                    cell_us(l.p99),
                    cell_us(l.p999)
                )
            })
        };
        let ratio = match (i.latency_ns, u.latency_ns) {
            (Some(a), Some(b)) if a.p99 > 0 => format!("{:.1}×", b.p99 as f64 / a.p99 as f64),
            _ => "-".into(),
        };
        let mode = if i.rate_hz.is_some() {
            format!("{} {}", i.mode, rate(i))
        } else {
            format!("{} (free)", i.mode)
        };
        let cpu = |e: &Entry| e.cpu_percent.get("total").copied().unwrap_or(0.0);
        let _ = writeln!(
            out,
            "| {mode} | {} | {} | {} | {} | {ratio} | {:.0} / {:.0} | {:.0} / {:.0} |",
            i.wait,
            i.pinning,
            three(i),
            three(u),
            i.tick_rate_hz,
            u.tick_rate_hz,
            cpu(i),
            cpu(u)
        );
    }
}

/// The goals against the floor (issue 11, "Must show"): the default at 1 kHz for 60 s
/// and at 5 kHz for 10 s, judged on the medians over the interleaved pairs. Without the long
/// runs (`--quick`, `--only`) the same figures of the default's sweep row are shown, not
/// judged: the goals name the long runs.
fn floor_goals(out: &mut String, entries: &[Entry]) {
    let (dwait, dpin) = crate::plan::default_label();
    let is_default = |e: &&Entry| e.kind == "adrc" && e.wait == dwait && e.pinning == dpin;
    let floor_of = |e: &Entry| {
        e.floor_ratio
            .as_ref()
            .and_then(|r| entries.iter().find(|f| f.name == r.floor))
    };
    for (rate, seconds, sweep) in [
        (1000.0, 60.0, group::SWEEP_1K),
        (crate::plan::HIGH_RATE_HZ, 10.0, group::SWEEP_HI),
    ] {
        let long = entries.iter().filter(is_default).find(|e| {
            e.group == group::LONG && e.rate_hz == Some(rate) && e.duration_s >= seconds - 1.0
        });
        let (row, judged) = match long {
            Some(e) => (Some(e), true),
            None => (
                entries
                    .iter()
                    .filter(is_default)
                    .find(|e| e.group == sweep && e.rate_hz == Some(rate)),
                false,
            ),
        };
        let Some(e) = row else { continue };
        let Some(r) = &e.floor_ratio else { continue };
        let khz = rate / 1000.0;
        let verdict = |ok: Option<bool>| match (judged, ok) {
            (false, _) => "not judged".to_string(),
            (true, None) => "not measured".to_string(),
            (true, Some(ok)) => met(ok).to_string(),
        };
        let whence = if judged {
            format!("`{}`, {} pairs", e.name, r.pairs)
        } else {
            format!(
                "no {seconds:.0} s run in this benchmark (`--quick` or `--only`); indicative, \
                 from the {:.0} s sweep row `{}`, {} pairs",
                e.duration_s, e.name, r.pairs
            )
        };
        let enough = r.pairs >= if rate == 1000.0 { 3 } else { 1 };
        let mut goals: Vec<(&str, f64, Option<&Stat>)> = vec![(
            "p99.9",
            if rate == 1000.0 { 1.2 } else { 1.5 },
            r.latency_p999.as_ref(),
        )];
        if rate == 1000.0 {
            goals.push(("p99.99", 1.5, r.latency_p9999.as_ref()));
        }
        for (what, limit, stat) in goals {
            let e2e = if what == "p99.9" {
                r.end_to_end_p999.as_ref()
            } else {
                r.end_to_end_p9999.as_ref()
            };
            let _ = writeln!(
                out,
                "- realtime {khz} kHz, {seconds:.0} s, the default: median loop-latency {what} ≤ \
                 {limit}× the floor's: **{}** — {} ({whence}; end-to-end {what}: {})",
                verdict(stat.map(|s| enough && s.median <= limit)),
                cell_ratio(stat),
                cell_ratio(e2e),
            );
        }
        if rate == 1000.0 {
            if let Some(f) = floor_of(e) {
                let ok = e.deadline_misses <= f.deadline_misses + 1;
                let _ = writeln!(
                    out,
                    "- realtime 1 kHz, {seconds:.0} s, the default: deadline misses ≤ the \
                     floor's + 1: **{}** — median {} against the floor's {} ({whence})",
                    verdict(Some(enough && ok)),
                    misses_cell(e),
                    misses_cell(f),
                );
            }
        }
    }
}

/// `scheduled` at 1 kHz against polling (`yield`) on the default layout in the same series
/// (issue 11): total CPU ≤ 30 % (of 100 × the CPUs) with a median p99 ≤ 1.5× the poller's.
/// Judged on the 60 s runs when the benchmark has both (a 60 s p99 rests on 600 ticks per
/// run, a 4 s one on 40, within the first seconds' start-up); the sweep's pair is shown
/// beside it, and judges when there is no long pair (`--quick`).
fn scheduled_goal(out: &mut String, entries: &[Entry]) {
    let (_, dpin) = crate::plan::default_label();
    let pair = |group: &str| {
        let row = |wait: &str| {
            entries.iter().find(|e| {
                e.group == group
                    && e.kind == "adrc"
                    && e.wait == wait
                    && e.pinning == dpin
                    && e.rate_hz == Some(1000.0)
            })
        };
        let (s, d) = (row("scheduled")?, row("yield")?);
        let (ls, ld) = (s.latency_ns?, d.latency_ns?);
        (s.name != d.name).then_some((s, d, ls.p99, ld.p99))
    };
    let long = pair(group::LONG);
    let sweep = pair(group::SWEEP_1K);
    let judged = long.or(sweep);
    for (i, (s, d, p99_s, p99_d)) in [long, sweep].into_iter().flatten().enumerate() {
        let cpu = s.cpu_percent.get("total").copied().unwrap_or(f64::INFINITY);
        let ratio = p99_s as f64 / p99_d.max(1) as f64;
        let ok = cpu <= 30.0 && ratio <= 1.5;
        let verdict = if judged.is_some_and(|j| j.0.name == s.name) {
            format!("**{}**", met(ok))
        } else {
            format!("{} (not judged: the 60 s pair above is)", met(ok))
        };
        let _ = writeln!(
            out,
            "{}`scheduled` at 1 kHz, {:.0} s runs: total CPU ≤ 30 % with median p99 ≤ 1.5× \
             polling (`yield`)'s: {verdict} — `{}`: CPU {cpu:.0} % (`yield` {:.0} %), p99 {} µs \
             against {} µs ({ratio:.2}×)",
            if i == 0 { "- " } else { "  - " },
            s.duration_s,
            s.name,
            d.cpu_percent.get("total").copied().unwrap_or(0.0),
            cell_us(p99_s),
            cell_us(p99_d),
        );
    }
}

/// The goals, judged from the entries.
fn goals(out: &mut String, entries: &[Entry]) {
    let _ = writeln!(out, "## Goals\n");
    floor_goals(out, entries);
    scheduled_goal(out, entries);
    let best_lockstep = entries
        .iter()
        .filter(|e| e.group == group::LOCKSTEP && e.kind == "adrc" && e.note.is_none())
        .max_by(|a, b| a.tick_rate_hz.total_cmp(&b.tick_rate_hz));
    if let Some(e) = best_lockstep {
        let _ = writeln!(
            out,
            "- lockstep ≥ 100 000 closed-loop ticks/s: **{}** — best median {:.0} ticks/s (`{}`)",
            met(e.tick_rate_hz >= 100_000.0),
            e.tick_rate_hz,
            e.name
        );
    }
    let long: Vec<&Entry> = entries
        .iter()
        .filter(|e| e.group == group::LONG && e.kind == "adrc" && e.rate_hz == Some(1000.0))
        .collect();
    for e in long {
        if let Some(l) = e.latency_ns {
            let _ = writeln!(
                out,
                "- realtime 1 kHz, p99.9 ≤ 20 µs and no deadline miss over {:.0} s: **{}** — \
                 `{}`: median p99.9 {} µs, {} misses",
                e.duration_s,
                met(l.p999 <= 20_000 && e.deadline_misses == 0 && e.duration_s >= 59.0),
                e.name,
                cell_us(l.p999),
                e.deadline_misses
            );
        }
    }
    let mut ratios = Vec::new();
    for i in entries
        .iter()
        .filter(|e| e.group == group::TRANSPORT && e.transport == "iceoryx2")
    {
        if let Some(u) = entries.iter().find(|u| {
            u.group == group::TRANSPORT
                && u.transport == "uds"
                && u.mode == i.mode
                && u.wait == i.wait
                && u.pinning == i.pinning
        }) {
            if let (Some(a), Some(b)) = (i.latency_ns, u.latency_ns) {
                ratios.push((b.p99 as f64 / a.p99.max(1) as f64, i));
            }
        }
    }
    if !ratios.is_empty() {
        let best = ratios.iter().map(|r| r.0).fold(0.0, f64::max);
        let worst = ratios.iter().map(|r| r.0).fold(f64::INFINITY, f64::min);
        let list: Vec<String> = ratios
            .iter()
            .map(|(r, e)| format!("{} {} {}: {r:.1}×", e.mode, e.wait, e.pinning))
            .collect();
        let _ = writeln!(
            out,
            "- iceoryx2 ≥ 5× lower p99 loop latency than sockets: **{}** — p99 UDS ÷ iceoryx2 \
             from {worst:.1}× to {best:.1}× ({})",
            if worst >= 5.0 {
                "met"
            } else if best >= 5.0 {
                "met for some strategies only"
            } else {
                "not met"
            },
            list.join("; ")
        );
    }
    if let Some(f) = entries.iter().find(|e| e.group == group::FLOOR) {
        if let Some(l) = f.latency_ns {
            let _ = writeln!(
                out,
                "- one tick's computation ≤ 1 µs: **{}** — p50 {} µs, p99 {} µs per tick",
                met(l.p50 <= 1000),
                cell_us(l.p50),
                cell_us(l.p99)
            );
        }
    }
    out.push('\n');
}

fn met(ok: bool) -> &'static str {
    if ok {
        "met"
    } else {
        "not met"
    }
}

/// `bench.md`: the machine, the goals, one table per group.
#[must_use]
pub fn markdown(entries: &[Entry], machine: &str, command: &str) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "# adrc-loop latency benchmark\n");
    let _ = writeln!(out, "Machine: {machine}  \nCommand: `{command}`\n");
    out.push_str(
        "Loop latency: State(k) published → Torque(k) received by the plant (two hops and the \
         controller's law); end-to-end (e2e): the tick's due time → Torque(k) received, every \
         tick counted (misses at their late arrival or the deadline, slips back-filled). Each \
         realtime and lockstep configuration ran several times interleaved with its floor \
         (`loop` = `floor`: the same four processes, transport, waits and pinning, with the \
         real monitor, and no computation); the transport loop alternated iceoryx2 and sockets. \
         A row is the median of its runs (`runs`), with the min–max of the runs in brackets; \
         its runs are under `repeats` in bench.json. CPU %: user + system time of each process \
         over one window for all of them, from the plant's start to the loop's end (the \
         plant's exit; the others read from /proc/PID/stat at that moment), in % of that window \
         (100 = one CPU busy); each process's median, total = their sum; P/C/O/M = \
         plant/controller/observer/monitor. Context switches: voluntary + involuntary, all \
         processes, per tick, over the same window. A run is *disturbed* when other work, the \
         hypervisor's steal included (/proc/stat, per CPU), used more than 15 % of a CPU over \
         it or 40 % in some second.\n\n",
    );
    goals(&mut out, entries);
    ratio_table(&mut out, entries);
    let sections = [
        (
            group::FLOOR,
            "In-process floor (one tick's computation, no IPC)",
        ),
        (
            group::LOCKSTEP,
            "Lockstep, free-running: the maximum closed-loop rate",
        ),
        (group::SWEEP_1K, "Realtime 1 kHz: wait strategies × pinning"),
        (group::SWEEP_HI, "Realtime 5 kHz: wait strategies × pinning"),
        (
            group::LONG,
            "Realtime, long runs: the default and the best alternative",
        ),
        (
            group::TRANSPORT,
            "Two-process loop: iceoryx2 vs Unix domain sockets",
        ),
    ];
    for (g, title) in sections {
        let rows: Vec<&Entry> = entries.iter().filter(|e| e.group == g).collect();
        if rows.is_empty() {
            continue;
        }
        let _ = writeln!(out, "## {title}\n");
        if g == group::TRANSPORT {
            transport_table(&mut out, entries);
            out.push('\n');
        }
        table(&mut out, &rows);
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn entry(name: &str, g: &str, transport: &str, p99: u64) -> Entry {
        Entry {
            name: name.into(),
            group: g.into(),
            transport: transport.into(),
            processes: vec!["plant".into(), "controller".into()],
            mode: "realtime".into(),
            // The shipped default's rows are the ones the goals judge.
            wait: crate::plan::default_label().0,
            pinning: crate::plan::default_label().1,
            rate_hz: Some(1000.0),
            duration_s: 60.0,
            ticks: 60_001,
            latency_ns: Some(LatencyNs {
                min: p99 / 4,
                mean: (p99 / 2) as f64,
                p50: p99 / 2,
                p99,
                p999: p99 * 2,
                p9999: p99 * 3,
                max: p99 * 10,
            }),
            tick_rate_hz: 1000.0,
            deadline_misses: 0,
            cpu_percent: BTreeMap::from([("plant".into(), 10.0), ("total".into(), 10.0)]),
            context_switches: BTreeMap::from([("total".into(), 120_002)]),
            hgrm: None,
            prefix: None,
            note: None,
            extra: BTreeMap::new(),
            kind: "adrc".into(),
            spread: None,
            floor_ratio: None,
            repeats: Vec::new(),
        }
    }

    /// A realtime row of the default and its floor, `pairs` runs each, the loop's p99.9 `k`
    /// times the floor's in every pair.
    fn with_floor(g: &str, rate_hz: f64, seconds: f64, k: u64, misses: u64) -> Vec<Entry> {
        let mut floor_runs = Vec::new();
        let mut real_runs = Vec::new();
        for i in 0..3 {
            let mut f = entry(&format!("f.r{i}"), g, "iceoryx2", 10_000 + 1000 * i);
            f.rate_hz = Some(rate_hz);
            f.duration_s = seconds;
            f.kind = "floor".into();
            let mut r = entry(&format!("a.r{i}"), g, "iceoryx2", (10_000 + 1000 * i) * k);
            r.rate_hz = Some(rate_hz);
            r.duration_s = seconds;
            r.deadline_misses = misses;
            floor_runs.push(f);
            real_runs.push(r);
        }
        let ratios = crate::repeats::floor_ratios("row-floor", &real_runs, &floor_runs);
        let floor = crate::repeats::aggregate("row-floor", floor_runs);
        let mut real = crate::repeats::aggregate("row", real_runs);
        real.floor_ratio = Some(ratios);
        vec![floor, real]
    }

    #[test]
    fn the_floor_goals_are_judged_on_the_long_runs_only() {
        let md = markdown(
            &with_floor(group::LONG, 1000.0, 60.0, 1, 1),
            "test",
            "adrc-bench",
        );
        assert!(
            md.contains(
                "median loop-latency p99.9 ≤ 1.2× the floor's: **met** — 1.00× (1.00–1.00)"
            ),
            "{md}"
        );
        assert!(md.contains("p99.99 ≤ 1.5× the floor's: **met**"), "{md}");
        assert!(
            md.contains(
                "deadline misses ≤ the floor's + 1: **met** — median 1 against the floor's 0"
            ),
            "{md}"
        );
        assert!(md.contains("| `row` | 3 | 1.00× (1.00–1.00) |"), "{md}");
        // Twice the floor's tail, two misses more: not met.
        let md = markdown(
            &with_floor(group::LONG, 1000.0, 60.0, 2, 2),
            "test",
            "adrc-bench",
        );
        assert!(
            md.contains("p99.9 ≤ 1.2× the floor's: **not met** — 2.00×"),
            "{md}"
        );
        assert!(md.contains("floor's + 1: **not met**"), "{md}");
        // From a sweep row: shown, not judged.
        let md = markdown(
            &with_floor(group::SWEEP_HI, 5000.0, 2.0, 1, 0),
            "test",
            "adrc-bench",
        );
        assert!(
            md.contains(
                "5 kHz, 10 s, the default: median loop-latency p99.9 ≤ 1.5× the floor's: \
                         **not judged**"
            ),
            "{md}"
        );
        // The p99.9 cell carries the spread of the runs.
        assert!(md.contains("| 22.0 (20.0–24.0) |"), "{md}");
    }

    #[test]
    fn goals_judge_the_ratio_and_the_long_run() {
        let entries = vec![
            entry("a", group::TRANSPORT, "iceoryx2", 4_000),
            entry("b", group::TRANSPORT, "uds", 40_000),
            entry("c", group::LONG, "iceoryx2", 9_000),
        ];
        let md = markdown(&entries, "test", "adrc-bench");
        assert!(
            md.contains("iceoryx2 ≥ 5× lower p99 loop latency than sockets: **met**"),
            "{md}"
        );
        assert!(
            md.contains("p99.9 ≤ 20 µs and no deadline miss over 60 s: **met**"),
            "{md}"
        );
        assert!(
            md.contains("| 2.00 / 4.00 / 8.00 | 20.0 / 40.0 / 80.0 |"),
            "{md}"
        );
        assert!(md.contains("10.0×"), "{md}");
        assert!(md.contains("| 2.00 |"), "{md}");
    }
}
