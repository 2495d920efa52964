//! The outputs: `bench.json` (one [`Entry`] per configuration) and `bench.md` (the tables and
//! the goals, judged from the entries).

use std::collections::BTreeMap;
use std::fmt::Write as _;

use adrc_monitor::summary::LatencyNs;
use serde::{Deserialize, Serialize};
use serde_json::Value;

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
        }
    }

    /// The progress/summary line figures: `p50=8.1us p99=23.1us ...`.
    #[must_use]
    pub fn figures(&self) -> String {
        let lat = self
            .latency_ns
            .map_or("no latency samples".to_string(), |l| {
                format!(
                    "p50={} p99={} p99.9={} p99.99={} max={}",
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

fn lat_cells(e: &Entry) -> String {
    match e.latency_ns {
        Some(l) => format!(
            "{} | {} | {} | {} | {}",
            cell_us(l.p50),
            cell_us(l.p99),
            cell_us(l.p999),
            cell_us(l.p9999),
            cell_us(l.max)
        ),
        None => "- | - | - | - | -".to_string(),
    }
}

fn table(out: &mut String, entries: &[&Entry]) {
    out.push_str(
        "| configuration | wait | pinning | rate | ticks | p50 µs | p99 µs | p99.9 µs | p99.99 µs \
         | max µs | misses | ticks/s | CPU % total (P/C/O/M) | ctx sw/tick |\n",
    );
    out.push_str("|---|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
    for e in entries {
        let note = e
            .note
            .as_deref()
            .map_or(String::new(), |n| format!(" ({n})"));
        let _ = writeln!(
            out,
            "| `{}`{note} | {} | {} | {} | {} | {} | {} | {:.0} | {} | {} |",
            e.name,
            e.wait,
            e.pinning,
            rate(e),
            e.ticks,
            lat_cells(e),
            e.deadline_misses,
            e.tick_rate_hz,
            cpu_cell(e),
            cs_per_tick(e),
        );
    }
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

/// The goals, judged from the entries.
fn goals(out: &mut String, entries: &[Entry]) {
    let _ = writeln!(out, "## Goals\n");
    let best_lockstep = entries
        .iter()
        .filter(|e| e.group == group::LOCKSTEP && e.note.is_none())
        .max_by(|a, b| a.tick_rate_hz.total_cmp(&b.tick_rate_hz));
    if let Some(e) = best_lockstep {
        let _ = writeln!(
            out,
            "- lockstep ≥ 100 000 closed-loop ticks/s: **{}** — best {:.0} ticks/s (`{}`)",
            met(e.tick_rate_hz >= 100_000.0),
            e.tick_rate_hz,
            e.name
        );
    }
    let long: Vec<&Entry> = entries
        .iter()
        .filter(|e| e.group == group::LONG && e.rate_hz == Some(1000.0))
        .collect();
    for e in long {
        if let Some(l) = e.latency_ns {
            let _ = writeln!(
                out,
                "- realtime 1 kHz, p99.9 ≤ 20 µs and no deadline miss over {:.0} s: **{}** — \
                 `{}`: p99.9 {} µs, {} misses",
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
         controller's law). CPU %: user + system time of each process from the run's start (the \
         plant's start) to its exit, in % of that wall time (100 = one CPU busy); total = their \
         sum; P/C/O/M = plant/controller/observer/monitor. Context switches: voluntary + \
         involuntary, all processes, per tick.\n\n",
    );
    goals(&mut out, entries);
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
            wait: "yield".into(),
            pinning: "shared".into(),
            rate_hz: Some(1000.0),
            duration_s: 60.0,
            ticks: 60_001,
            latency_ns: Some(LatencyNs {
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
        }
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
