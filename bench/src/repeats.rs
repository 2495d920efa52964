//! Repeats, not luck (issue 11): the order in which a configuration and its floor (or the two
//! transports) are run, and the arithmetic that turns the repeats into one row: medians with
//! their spread (min–max over the repeats), and ratios to the floor over interleaved pairs.
//!
//! Pure functions, no timing: unit-tested below.

use std::collections::BTreeMap;

use adrc_monitor::summary::LatencyNs;
use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::report::Entry;

/// Which of two alternated subjects a run is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Turn {
    /// The first of the pair: the floor, or iceoryx2.
    First,
    /// The second: the real loop, or the sockets.
    Second,
}

/// `repeats` pairs, alternated: first, second, first, second, … Each pair runs the two back
/// to back, so that slow drifts of the machine (noise moving between vCPUs over minutes) hit
/// both sides of a pair alike instead of one side's whole series.
#[must_use]
pub fn interleaved(repeats: u32) -> Vec<(u32, Turn)> {
    (0..repeats)
        .flat_map(|i| [(i, Turn::First), (i, Turn::Second)])
        .collect()
}

/// A median with its spread over the repeats.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Stat {
    /// The median (of an even count: the mean of the two middle values).
    pub median: f64,
    /// The smallest value.
    pub min: f64,
    /// The largest value.
    pub max: f64,
    /// How many values.
    pub n: usize,
}

impl Stat {
    /// Of `values`; `None` when there are none (or one is not a number).
    #[must_use]
    pub fn of(values: &[f64]) -> Option<Stat> {
        if values.is_empty() || values.iter().any(|v| v.is_nan()) {
            return None;
        }
        let mut v = values.to_vec();
        v.sort_by(f64::total_cmp);
        let n = v.len();
        let median = if n % 2 == 1 {
            v[n / 2]
        } else {
            (v[n / 2 - 1] + v[n / 2]) / 2.0
        };
        Some(Stat {
            median,
            min: v[0],
            max: v[n - 1],
            n,
        })
    }
}

/// The median of u64 values (rounded to the nearest integer), 0 for none.
#[must_use]
pub fn median_u64(values: &[u64]) -> u64 {
    let f: Vec<f64> = values.iter().map(|&v| v as f64).collect();
    Stat::of(&f).map_or(0, |s| s.median.round() as u64)
}

/// The spread of a configuration's figures over its repeats.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Spread {
    /// Repeats measured.
    pub repeats: usize,
    /// Loop latency percentiles, ns, by name (`p50`, `p99`, `p999`, `p9999`, `max`).
    pub latency_ns: BTreeMap<String, Stat>,
    /// End-to-end percentiles (due time → Torque received, every tick), ns, by name.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub end_to_end_ns: BTreeMap<String, Stat>,
    /// Deadline misses.
    pub deadline_misses: Option<Stat>,
    /// Ticks per second.
    pub tick_rate_hz: Option<Stat>,
    /// Total CPU %.
    pub cpu_total_percent: Option<Stat>,
}

/// Ratios of a configuration to its floor, each the median over the interleaved pairs
/// (run i of the configuration ÷ run i of its floor) with the spread of the pairs' ratios.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct FloorRatios {
    /// The floor's entry in bench.json.
    pub floor: String,
    /// Interleaved pairs the ratios are over.
    pub pairs: usize,
    /// Loop latency p99.9 ÷ the floor's.
    pub latency_p999: Option<Stat>,
    /// Loop latency p99.99 ÷ the floor's.
    pub latency_p9999: Option<Stat>,
    /// End-to-end p99.9 ÷ the floor's.
    pub end_to_end_p999: Option<Stat>,
    /// End-to-end p99.99 ÷ the floor's.
    pub end_to_end_p9999: Option<Stat>,
    /// Ticks per second ÷ the floor's (lockstep: the rate is the figure).
    pub tick_rate: Option<Stat>,
}

/// The percentiles of a [`LatencyNs`] by name.
fn named(l: &LatencyNs) -> [(&'static str, u64); 5] {
    [
        ("p50", l.p50),
        ("p99", l.p99),
        ("p999", l.p999),
        ("p9999", l.p9999),
        ("max", l.max),
    ]
}

/// A run's end-to-end percentiles (from the monitor's `end_to_end_ns.latency`, in `extra`).
#[must_use]
pub fn end_to_end(e: &Entry) -> Option<LatencyNs> {
    e.extra
        .get("end_to_end_ns")
        .and_then(|v| v.get("latency"))
        .and_then(|v| serde_json::from_value(v.clone()).ok())
}

/// A run's tick lateness (from the monitor's `timing_ns.tick_lateness`, in `extra`).
#[must_use]
pub fn tick_lateness(e: &Entry) -> Option<LatencyNs> {
    e.extra
        .get("tick_lateness_ns")
        .and_then(|v| serde_json::from_value(v.clone()).ok())
}

/// Element-wise medians of percentiles (order-preserving: each run's are ordered, so are the
/// medians).
fn median_latency(all: &[LatencyNs]) -> Option<LatencyNs> {
    if all.is_empty() {
        return None;
    }
    let m = |f: fn(&LatencyNs) -> u64| median_u64(&all.iter().map(f).collect::<Vec<_>>());
    let means: Vec<f64> = all.iter().map(|l| l.mean).collect();
    Some(LatencyNs {
        min: m(|l| l.min),
        mean: Stat::of(&means).map_or(0.0, |s| s.median),
        p50: m(|l| l.p50),
        p99: m(|l| l.p99),
        p999: m(|l| l.p999),
        p9999: m(|l| l.p9999),
        max: m(|l| l.max),
    })
}

fn spread_of(all: &[LatencyNs]) -> BTreeMap<String, Stat> {
    let mut out = BTreeMap::new();
    for (i, name) in ["p50", "p99", "p999", "p9999", "max"].iter().enumerate() {
        let v: Vec<f64> = all.iter().map(|l| named(l)[i].1 as f64).collect();
        if let Some(s) = Stat::of(&v) {
            out.insert((*name).to_string(), s);
        }
    }
    out
}

/// The index of the representative run: the one whose p99.9 is the median's (the lower middle
/// of an even count); its histogram is the row's `hgrm`.
#[must_use]
pub fn representative(runs: &[Entry]) -> usize {
    let mut idx: Vec<usize> = (0..runs.len()).collect();
    idx.sort_by_key(|&i| runs[i].latency_ns.map_or(0, |l| l.p999));
    idx.get(runs.len().saturating_sub(1) / 2)
        .copied()
        .unwrap_or(0)
}

/// One row from the repeats of a configuration: the identity of the first run, the medians
/// of every figure (per process for CPU and context switches, `total` their sum so that the
/// row adds up), the spread, and the runs themselves under `repeats`.
#[must_use]
pub fn aggregate(name: &str, runs: Vec<Entry>) -> Entry {
    let Some(first) = runs.first() else {
        return Entry::new(name, "", "", "");
    };
    let mut e = first.clone();
    e.name = name.to_string();
    let lat: Vec<LatencyNs> = runs.iter().filter_map(|r| r.latency_ns).collect();
    let e2e: Vec<LatencyNs> = runs.iter().filter_map(end_to_end).collect();
    let late: Vec<LatencyNs> = runs.iter().filter_map(tick_lateness).collect();
    e.latency_ns = median_latency(&lat);
    let f = |g: fn(&Entry) -> f64| Stat::of(&runs.iter().map(g).collect::<Vec<_>>());
    e.duration_s = f(|r| r.duration_s).map_or(0.0, |s| s.median);
    e.ticks = median_u64(&runs.iter().map(|r| r.ticks).collect::<Vec<_>>());
    e.tick_rate_hz = f(|r| r.tick_rate_hz).map_or(0.0, |s| s.median);
    e.deadline_misses = median_u64(&runs.iter().map(|r| r.deadline_misses).collect::<Vec<_>>());
    let mut cpu = BTreeMap::new();
    for k in first.cpu_percent.keys().filter(|k| *k != "total") {
        let v: Vec<f64> = runs
            .iter()
            .filter_map(|r| r.cpu_percent.get(k).copied())
            .collect();
        if let Some(s) = Stat::of(&v) {
            cpu.insert(k.clone(), s.median);
        }
    }
    let total: f64 = cpu.values().sum();
    cpu.insert("total".into(), total);
    e.cpu_percent = cpu;
    let mut cs = BTreeMap::new();
    for k in first.context_switches.keys().filter(|k| *k != "total") {
        let v: Vec<u64> = runs
            .iter()
            .filter_map(|r| r.context_switches.get(k).copied())
            .collect();
        cs.insert(k.clone(), median_u64(&v));
    }
    if !cs.is_empty() {
        let total: u64 = cs.values().sum();
        cs.insert("total".into(), total);
    }
    e.context_switches = cs;
    let rep = representative(&runs);
    e.hgrm.clone_from(&runs[rep].hgrm);
    e.prefix.clone_from(&runs[rep].prefix);
    // A row's notes: its runs' (pathological, why it runs), once each; the disturbed runs
    // counted (each run keeps its own figures under `repeats`).
    let mut notes: Vec<String> = Vec::new();
    let mut disturbed = 0;
    for n in runs.iter().filter_map(|r| r.note.clone()) {
        let mut this_disturbed = false;
        for part in n.split("; ") {
            if part.starts_with("disturbed") {
                this_disturbed = true;
            } else if !notes.iter().any(|x| x == part) {
                notes.push(part.to_string());
            }
        }
        disturbed += usize::from(this_disturbed);
    }
    if disturbed > 0 {
        notes.push(format!("disturbed: {disturbed} of {} runs", runs.len()));
    }
    e.note = (!notes.is_empty()).then(|| notes.join("; "));
    e.extra = BTreeMap::new();
    e.extra
        .insert("representative_repeat".into(), Value::from(rep + 1));
    if !e2e.is_empty() {
        e.extra.insert(
            "end_to_end_ns".into(),
            serde_json::json!({ "latency": median_latency(&e2e) }),
        );
    }
    if !late.is_empty() {
        e.extra.insert(
            "tick_lateness_ns".into(),
            serde_json::json!(median_latency(&late)),
        );
    }
    e.spread = Some(Spread {
        repeats: runs.len(),
        latency_ns: spread_of(&lat),
        end_to_end_ns: spread_of(&e2e),
        deadline_misses: f(|r| r.deadline_misses as f64),
        tick_rate_hz: f(|r| r.tick_rate_hz),
        cpu_total_percent: f(|r| r.cpu_percent.get("total").copied().unwrap_or(0.0)),
    });
    e.repeats = runs;
    e
}

/// Ratios of `real`'s runs to `floor`'s, pair by pair (run i with run i: they ran back to
/// back). A pair where either side lacks the figure, or the floor's is 0, is left out of that
/// ratio.
#[must_use]
pub fn floor_ratios(floor_name: &str, real: &[Entry], floor: &[Entry]) -> FloorRatios {
    let pairs: Vec<(&Entry, &Entry)> = real.iter().zip(floor).collect();
    let ratio = |get: &dyn Fn(&Entry) -> Option<f64>| {
        let v: Vec<f64> = pairs
            .iter()
            .filter_map(|(r, f)| match (get(r), get(f)) {
                (Some(a), Some(b)) if b > 0.0 => Some(a / b),
                _ => None,
            })
            .collect();
        Stat::of(&v)
    };
    FloorRatios {
        floor: floor_name.to_string(),
        pairs: pairs.len(),
        latency_p999: ratio(&|e| e.latency_ns.map(|l| l.p999 as f64)),
        latency_p9999: ratio(&|e| e.latency_ns.map(|l| l.p9999 as f64)),
        end_to_end_p999: ratio(&|e| end_to_end(e).map(|l| l.p999 as f64)),
        end_to_end_p9999: ratio(&|e| end_to_end(e).map(|l| l.p9999 as f64)),
        tick_rate: ratio(&|e| Some(e.tick_rate_hz)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(p999: u64, misses: u64, rate: f64, cpu: f64) -> Entry {
        let mut e = Entry::new("x", "g", "iceoryx2", "realtime");
        e.latency_ns = Some(LatencyNs {
            min: p999 / 20,
            mean: (p999 / 8) as f64,
            p50: p999 / 10,
            p99: p999 / 2,
            p999,
            p9999: p999 * 2,
            max: p999 * 3,
        });
        e.deadline_misses = misses;
        e.tick_rate_hz = rate;
        e.ticks = 1001;
        e.cpu_percent = BTreeMap::from([
            ("plant".into(), cpu),
            ("controller".into(), 2.0 * cpu),
            ("total".into(), 3.0 * cpu),
        ]);
        e.extra.insert(
            "end_to_end_ns".into(),
            serde_json::json!({"latency": {"p50": 1, "p99": 2, "p999": p999 + 100,
                "p9999": p999 + 200, "max": p999 + 300}}),
        );
        e
    }

    #[test]
    fn interleaving_alternates_the_pairs() {
        assert_eq!(
            interleaved(3),
            vec![
                (0, Turn::First),
                (0, Turn::Second),
                (1, Turn::First),
                (1, Turn::Second),
                (2, Turn::First),
                (2, Turn::Second),
            ]
        );
        assert!(interleaved(0).is_empty());
    }

    #[test]
    fn median_and_spread() {
        let s = Stat::of(&[5.0, 1.0, 3.0]).unwrap();
        assert_eq!((s.median, s.min, s.max, s.n), (3.0, 1.0, 5.0, 3));
        let s = Stat::of(&[4.0, 1.0, 3.0, 10.0]).unwrap();
        assert_eq!((s.median, s.min, s.max), (3.5, 1.0, 10.0));
        assert_eq!(Stat::of(&[]), None);
        assert_eq!(Stat::of(&[1.0, f64::NAN]), None);
        assert_eq!(median_u64(&[7, 1, 4]), 4);
        assert_eq!(median_u64(&[1, 2]), 2); // 1.5 rounds up
        assert_eq!(median_u64(&[]), 0);
    }

    #[test]
    fn the_aggregate_row_is_the_medians_and_adds_up() {
        let runs = vec![
            run(30_000, 2, 999.0, 10.0),
            run(10_000, 0, 1000.0, 30.0),
            run(20_000, 1, 1001.0, 20.0),
        ];
        let e = aggregate("row", runs);
        let l = e.latency_ns.unwrap();
        assert_eq!(
            (l.p50, l.p99, l.p999, l.p9999, l.max),
            (2000, 10_000, 20_000, 40_000, 60_000)
        );
        assert_eq!(e.deadline_misses, 1);
        assert_eq!(e.tick_rate_hz, 1000.0);
        assert_eq!(e.cpu_percent["plant"], 20.0);
        assert_eq!(e.cpu_percent["controller"], 40.0);
        assert_eq!(e.cpu_percent["total"], 60.0);
        let s = e.spread.as_ref().unwrap();
        assert_eq!(s.repeats, 3);
        assert_eq!(
            s.latency_ns["p999"],
            Stat {
                median: 20_000.0,
                min: 10_000.0,
                max: 30_000.0,
                n: 3
            }
        );
        assert_eq!(s.end_to_end_ns["p9999"].median, 20_200.0);
        assert_eq!(s.deadline_misses.unwrap().max, 2.0);
        // The representative run is the median p99.9's: the third.
        assert_eq!(e.extra["representative_repeat"], 3);
        assert_eq!(e.repeats.len(), 3);
        assert_eq!(end_to_end(&e).unwrap().p999, 20_100);
        assert_eq!(e.note, None);
    }

    #[test]
    fn notes_are_kept_once_and_disturbed_runs_counted() {
        let mut runs = vec![
            run(1, 0, 1.0, 1.0),
            run(2, 0, 1.0, 1.0),
            run(3, 0, 1.0, 1.0),
        ];
        runs[0].note = Some("the shipped default; disturbed: other work used 20%".into());
        runs[1].note = Some("the shipped default".into());
        runs[2].note = Some("the shipped default; disturbed: other work used 30%".into());
        let e = aggregate("row", runs);
        assert_eq!(
            e.note.as_deref(),
            Some("the shipped default; disturbed: 2 of 3 runs")
        );
    }

    #[test]
    fn ratios_are_taken_pair_by_pair() {
        let floor = vec![
            run(10_000, 0, 1000.0, 1.0),
            run(20_000, 0, 1000.0, 1.0),
            run(40_000, 0, 500.0, 1.0),
        ];
        let real = vec![
            run(12_000, 0, 1000.0, 1.0),
            run(20_000, 0, 1000.0, 1.0),
            run(20_000, 0, 1000.0, 1.0),
        ];
        let r = floor_ratios("f", &real, &floor);
        assert_eq!(r.pairs, 3);
        // Pairs: 1.2, 1.0, 0.5 — not median(real) / median(floor) = 1.0.
        let p = r.latency_p999.unwrap();
        assert_eq!((p.median, p.min, p.max), (1.0, 0.5, 1.2));
        assert_eq!(r.latency_p9999.unwrap().median, 1.0);
        assert_eq!(r.tick_rate.unwrap().max, 2.0);
        let e = r.end_to_end_p999.unwrap();
        assert!((e.max - 12_100.0 / 10_100.0).abs() < 1e-12);
        // A floor without the figure leaves the pair out.
        let mut f0 = floor.clone();
        f0[0].latency_ns = None;
        assert_eq!(floor_ratios("f", &real, &f0).latency_p999.unwrap().n, 2);
    }
}
