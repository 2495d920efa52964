//! The plan of a benchmark run (which configurations, how long) and its execution, one
//! configuration after another with a progress line each.

use std::collections::BTreeMap;
use std::io::Write as _;
use std::path::{Path, PathBuf};

use adrc_common::config::{Config, Mode, WaitStrategy};
use anyhow::{Context, Result};
use serde_json::Value;

use crate::child::{interrupted, Interrupted};
use crate::plot::{Curve, Panel};
use crate::procset::{run_pair, run_set, Bins, LoopKind, Measured, PairSpec};
use crate::repeats::{aggregate, floor_ratios, interleaved, Turn};
use crate::report::{group, Entry};

/// Wait strategies of plant, controller, observer.
pub type Waits = [WaitStrategy; 3];

/// Every wait strategy, by which `--best` names them.
const ALL_WAITS: [WaitStrategy; 5] = [
    WaitStrategy::Block,
    WaitStrategy::Spin,
    WaitStrategy::Yield,
    WaitStrategy::Hybrid,
    WaitStrategy::Scheduled,
];

/// A wait strategy's name.
#[must_use]
pub fn wait_name(w: WaitStrategy) -> &'static str {
    match w {
        WaitStrategy::Block => "block",
        WaitStrategy::Spin => "spin",
        WaitStrategy::Yield => "yield",
        WaitStrategy::Hybrid => "hybrid",
        WaitStrategy::Scheduled => "scheduled",
    }
}

/// `yield` when all three agree, else `plant/controller/observer`.
#[must_use]
pub fn waits_name(w: &Waits) -> String {
    if w[0] == w[1] && w[1] == w[2] {
        wait_name(w[0]).to_string()
    } else {
        w.map(wait_name).join("/")
    }
}

/// Where the processes run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pinning {
    /// No pinning: the scheduler places them.
    None,
    /// Plant and controller on the first CPU, observer and monitor on the second (the shipped
    /// default: the critical path hands off within one core).
    Shared,
    /// Plant alone on the first CPU; controller, observer and monitor on the second.
    Split,
    /// Plant, controller and observer on the first CPU, the monitor alone on the second: the
    /// monitor's per-tick bookkeeping (CSV rows) never competes with the loop.
    MonitorApart,
    /// One CPU each (needs four).
    Dedicated,
}

impl Pinning {
    /// Its name in the tables.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Pinning::None => "none",
            Pinning::Shared => "shared",
            Pinning::Split => "split",
            Pinning::MonitorApart => "monitor-apart",
            Pinning::Dedicated => "dedicated",
        }
    }

    /// The layouts that make sense with `n` CPUs.
    #[must_use]
    pub fn available(n: usize) -> Vec<Pinning> {
        let mut v = vec![Pinning::None];
        if n >= 2 {
            v.extend([Pinning::Shared, Pinning::Split, Pinning::MonitorApart]);
        }
        if n >= 4 {
            v.push(Pinning::Dedicated);
        }
        v
    }

    /// CPUs of plant, controller, observer, monitor (indices into `ids`, the CPUs we may use).
    #[must_use]
    pub fn cores(self, ids: &[usize]) -> [Option<usize>; 4] {
        let c = |i: usize| ids.get(i).copied();
        match self {
            Pinning::None => [None; 4],
            Pinning::Shared => [c(0), c(0), c(1), c(1)],
            Pinning::Split => [c(0), c(1), c(1), c(1)],
            Pinning::MonitorApart => [c(0), c(0), c(0), c(1)],
            Pinning::Dedicated => [c(0), c(1), c(2), c(3)],
        }
    }

    /// CPUs of the two sides of the transport loop (plant side, controller side).
    #[must_use]
    pub fn pair_cores(self, ids: &[usize]) -> [Option<usize>; 2] {
        let c = self.cores(ids);
        [c[0], c[1]]
    }
}

/// Why a layout is pathological for these waits: two busy-pollers share a CPU (each waits out
/// the other's time slice, ms per hand-off), or more of them than CPUs float unpinned.
#[must_use]
pub fn pathological(
    waits: &[WaitStrategy],
    cores: &[Option<usize>],
    ncpus: usize,
) -> Option<String> {
    let spinners: Vec<Option<usize>> = waits
        .iter()
        .zip(cores)
        .filter(|(w, _)| **w == WaitStrategy::Spin)
        .map(|(_, c)| *c)
        .collect();
    let mut per_core: BTreeMap<usize, usize> = BTreeMap::new();
    for c in spinners.iter().flatten() {
        *per_core.entry(*c).or_default() += 1;
    }
    if per_core.values().any(|&n| n > 1) {
        return Some("two spinners share a CPU".into());
    }
    if spinners.iter().any(Option::is_none) && spinners.len() >= ncpus {
        return Some(format!(
            "{} unpinned spinners on {ncpus} CPUs",
            spinners.len()
        ));
    }
    None
}

/// The four-process set: one configuration.
#[derive(Debug, Clone)]
pub struct SetSpec {
    /// Lockstep or realtime.
    pub mode: Mode,
    /// Paced rate (realtime), Hz.
    pub rate_hz: f64,
    /// Realtime: seconds; lockstep: ticks × 1 ms.
    pub horizon_s: f64,
    /// Waits of plant, controller, observer.
    pub waits: Waits,
    /// Layout name.
    pub pinning: String,
    /// CPUs of plant, controller, observer, monitor.
    pub cores: [Option<usize>; 4],
}

impl SetSpec {
    /// The run's configuration: the shipped defaults with this mode, period, horizon, waits
    /// and CPUs.
    #[must_use]
    pub fn config(&self) -> Config {
        let mut c = Config::default();
        c.runtime.mode = self.mode;
        c.scenario.period_s = if self.mode == Mode::Realtime {
            1.0 / self.rate_hz
        } else {
            1e-3
        };
        c.scenario.horizon_s = self.horizon_s;
        // The plant sleeps until this margin before each tick and spins the rest: it must stay
        // shorter than the period (100 µs against 200 µs at 5 kHz).
        let period_us = c.scenario.period_s * 1e6;
        if c.runtime.spin_margin_us as f64 >= period_us {
            c.runtime.spin_margin_us = (period_us / 2.0) as u64;
        }
        let rt = &mut c.runtime;
        for (p, w) in [&mut rt.plant, &mut rt.controller, &mut rt.observer]
            .into_iter()
            .zip(self.waits)
        {
            p.wait = w;
        }
        for (p, core) in [
            &mut rt.plant,
            &mut rt.controller,
            &mut rt.observer,
            &mut rt.monitor,
        ]
        .into_iter()
        .zip(self.cores)
        {
            p.core = core;
        }
        c
    }
}

/// Which realtime configuration a long run uses, decided after the sweep.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pick {
    /// The shipped default (`Config::default().runtime`).
    Default,
    /// The best configuration of the sweep at that rate other than the default.
    BestOther,
}

/// One configuration to run.
#[derive(Debug, Clone)]
pub enum Job {
    /// The in-process floor.
    Floor {
        /// Ticks to time.
        ticks: u64,
    },
    /// The four-process set, `repeats` times interleaved with its loop-shaped floor.
    Set {
        /// Table.
        group: &'static str,
        /// What to run.
        spec: SetSpec,
        /// Why it is special.
        note: Option<String>,
        /// Interleaved pairs (floor, loop).
        repeats: u32,
    },
    /// A long realtime run of the default or the best alternative, `repeats` times
    /// interleaved with its floor.
    Long {
        /// Rate, Hz.
        rate_hz: f64,
        /// Seconds.
        seconds: f64,
        /// Which.
        pick: Pick,
        /// Interleaved pairs (floor, loop).
        repeats: u32,
    },
    /// The two-process loop over iceoryx2 and over sockets, alternating, `repeats` each.
    Pair {
        /// What to run (its `transport` is set per run).
        spec: PairSpec,
        /// Layout name.
        pinning: &'static str,
        /// Runs per transport.
        repeats: u32,
    },
}

/// Durations and sizes of a plan.
#[derive(Debug, Clone, Copy)]
struct Sizes {
    floor_ticks: u64,
    lockstep_ticks: u64,
    sweep_1k_s: f64,
    sweep_hi_s: f64,
    long_1k_s: f64,
    long_hi_s: f64,
    pair_paced_ticks: u64,
    pair_free_ticks: u64,
    /// Interleaved pairs of every realtime and lockstep configuration, and runs per transport.
    repeats: u32,
    /// Interleaved pairs of the 60 s runs at 1 kHz (each pair is two minutes).
    long_1k_repeats: u32,
}

/// Interleaved pairs of each configuration in the full benchmark (issue 11: at least 5).
pub const REPEATS_FULL: u32 = 5;
/// ... and in `--quick` (at least 3).
pub const REPEATS_QUICK: u32 = 3;
/// Interleaved pairs of the 60 s runs at 1 kHz (issue 11: at least 3).
pub const REPEATS_LONG_1K: u32 = 3;

/// The higher realtime rate, Hz.
pub const HIGH_RATE_HZ: f64 = 5000.0;

/// The shipped default's waits and layout name.
fn default_spec(ids: &[usize]) -> (Waits, String, [Option<usize>; 4]) {
    let rt = Config::default().runtime;
    let waits = [rt.plant.wait, rt.controller.wait, rt.observer.wait];
    let cores = [
        rt.plant.core,
        rt.controller.core,
        rt.observer.core,
        rt.monitor.core,
    ];
    let name = Pinning::available(ids.len().max(4))
        .into_iter()
        .find(|p| p.cores(&[0, 1, 2, 3]) == cores)
        .map_or("default", Pinning::name);
    // The default names CPUs 0 and 1; map them onto the CPUs we may use.
    let cores = cores.map(|c| c.map(|i| ids.get(i).copied().unwrap_or(i)));
    (waits, name.to_string(), cores)
}

/// The shipped default's wait strategy and layout names, as the rows of bench.json name them.
#[must_use]
pub fn default_label() -> (String, String) {
    let (w, p, _) = default_spec(&[0, 1]);
    (waits_name(&w), p)
}

/// The configurations of a full or quick run on a machine with CPUs `ids`, and the
/// combinations left out (with why).
///
/// Every realtime and lockstep configuration runs [`REPEATS_FULL`] (quick:
/// [`REPEATS_QUICK`]) times interleaved with its floor, which doubles each one's cost and
/// multiplies it by the repeats: the matrix is cut to what answers a question within ~30 min
/// on 2 CPUs (docs/performance.head.md says what was dropped and why).
#[must_use]
pub fn plan(quick: bool, ids: &[usize]) -> (Vec<Job>, Vec<String>) {
    let s = if quick {
        Sizes {
            floor_ticks: 20_000,
            lockstep_ticks: 20_000,
            sweep_1k_s: 2.0,
            sweep_hi_s: 2.0,
            long_1k_s: 0.0,
            long_hi_s: 0.0,
            pair_paced_ticks: 1_000,
            pair_free_ticks: 5_000,
            repeats: REPEATS_QUICK,
            long_1k_repeats: REPEATS_QUICK,
        }
    } else {
        Sizes {
            floor_ticks: 200_000,
            lockstep_ticks: 100_000,
            sweep_1k_s: 4.0,
            sweep_hi_s: 2.0,
            long_1k_s: 60.0,
            long_hi_s: 10.0,
            pair_paced_ticks: 4_000,
            pair_free_ticks: 20_000,
            repeats: REPEATS_FULL,
            long_1k_repeats: REPEATS_LONG_1K,
        }
    };
    let n = ids.len();
    let layouts = Pinning::available(n);
    let mut jobs = vec![Job::Floor {
        ticks: s.floor_ticks,
    }];
    let mut skipped = Vec::new();
    let (dw, dpin, dcores) = default_spec(ids);
    let set = |mode, rate_hz, horizon_s, waits: Waits, pinning: &str, cores| SetSpec {
        mode,
        rate_hz,
        horizon_s,
        waits,
        pinning: pinning.to_string(),
        cores,
    };
    let same = |w| [w; 3];
    let yield_ = WaitStrategy::Yield;
    let block = WaitStrategy::Block;
    let spin = WaitStrategy::Spin;
    // A layout of the plan where the machine has it (`none` always exists).
    let at = |p: Pinning| layouts.contains(&p).then(|| (p.name(), p.cores(ids)));
    let push = |group, spec: SetSpec, jobs: &mut Vec<Job>| {
        let note = pathological(&spec.waits, &spec.cores[..3], n)
            .map(|why| format!("pathological: {why}"));
        jobs.push(Job::Set {
            group,
            spec,
            note,
            repeats: s.repeats,
        });
    };

    // Lockstep: the maximum rate, of the default, the blocking waits, and the layout that
    // keeps the loop on one CPU.
    let lockstep_horizon = s.lockstep_ticks as f64 * 1e-3;
    let mut lockstep: Vec<(Waits, &str, [Option<usize>; 4])> = vec![(dw, &dpin, dcores)];
    if let Some((p, c)) = at(Pinning::Shared) {
        lockstep.push((same(block), p, c));
    }
    if !quick {
        if let Some((p, c)) = at(Pinning::MonitorApart) {
            lockstep.push((same(yield_), p, c));
        }
    }
    for (w, p, c) in lockstep {
        push(
            group::LOCKSTEP,
            set(Mode::Lockstep, 0.0, lockstep_horizon, w, p, c),
            &mut jobs,
        );
    }

    // Realtime sweeps: the default, each other wait strategy on the default layout, the
    // lower-CPU layout, and the busy-polled critical path on CPUs of its own.
    for (g, rate, secs) in [
        (group::SWEEP_1K, 1000.0, s.sweep_1k_s),
        (group::SWEEP_HI, HIGH_RATE_HZ, s.sweep_hi_s),
    ] {
        let mut cfgs: Vec<(Waits, &str, [Option<usize>; 4])> = vec![(dw, &dpin, dcores)];
        // Time-triggered waiting on the default layout, in the same series as the polling
        // default (issue 11 judges one against the other).
        let scheduled = same(WaitStrategy::Scheduled);
        if dw != scheduled {
            if let Some((p, c)) = at(Pinning::Shared) {
                if !quick || rate == 1000.0 {
                    cfgs.push((scheduled, p, c));
                }
            }
        }
        if quick {
            if rate == 1000.0 {
                if let Some((p, c)) = at(Pinning::Shared) {
                    cfgs.push((same(block), p, c));
                }
            }
        } else {
            let shared = at(Pinning::Shared);
            if rate == 1000.0 {
                if let Some((p, c)) = shared {
                    cfgs.push((same(block), p, c));
                    cfgs.push((same(WaitStrategy::Hybrid), p, c));
                    cfgs.push(([yield_, yield_, block], p, c));
                }
            }
            if let Some((p, c)) = at(Pinning::MonitorApart) {
                cfgs.push((same(yield_), p, c));
            }
            if let Some((p, c)) = at(Pinning::Split) {
                cfgs.push(([spin, spin, block], p, c));
            }
        }
        for (w, p, c) in cfgs {
            push(g, set(Mode::Realtime, rate, secs, w, p, c), &mut jobs);
        }
    }
    skipped.push(
        "layout `none` and `split` except for spin/spin/block: the scheduler's placement and a \
         plant alone on a CPU were never the best in earlier sweeps (docs/performance.head.md)"
            .into(),
    );
    skipped.push(
        "`spin` on plant, controller and observer, and every pathological layout (two spinners \
         on a CPU): ms per hand-off, known; spin/spin/block pin=split is the busy-polled \
         critical path"
            .into(),
    );
    if quick {
        skipped.push("the long runs (60 s at 1 kHz, 10 s at 5 kHz): not in --quick".into());
    }

    if !quick {
        for (rate, secs, repeats) in [
            (1000.0, s.long_1k_s, s.long_1k_repeats),
            (HIGH_RATE_HZ, s.long_hi_s, s.repeats),
        ] {
            for pick in [Pick::Default, Pick::BestOther] {
                jobs.push(Job::Long {
                    rate_hz: rate,
                    seconds: secs,
                    pick,
                    repeats,
                });
            }
        }
    }

    // Transports: the two-process loop, paced at 1 kHz and free-running.
    let mut pair_cfgs: Vec<(WaitStrategy, Pinning)> = vec![(yield_, Pinning::Shared)];
    pair_cfgs.push((block, Pinning::Shared));
    if !quick {
        pair_cfgs.push((spin, Pinning::Split));
    }
    for paced in [true, false] {
        for &(w, p) in &pair_cfgs {
            if !layouts.contains(&p) {
                continue;
            }
            let cores = p.pair_cores(ids);
            if let Some(why) = pathological(&[w, w], &cores, n) {
                if paced {
                    skipped.push(format!(
                        "transport loop {} pin={}: {why} (ms per hand-off for both transports)",
                        wait_name(w),
                        p.name()
                    ));
                }
                continue;
            }
            jobs.push(Job::Pair {
                spec: PairSpec {
                    transport: "iceoryx2",
                    wait: wait_name(w),
                    paced,
                    period_s: 1e-3,
                    ticks: if paced {
                        s.pair_paced_ticks
                    } else {
                        s.pair_free_ticks
                    },
                    cores,
                },
                pinning: p.name(),
                repeats: s.repeats,
            });
        }
    }
    if !quick {
        skipped.push(
            "transport loop `hybrid`, and `block`/`yield` pin=split: the sweep's hybrid and \
             split rows answer those"
                .into(),
        );
    }
    (jobs, skipped)
}

/// A job's name as `--only` matches it: the name of its bench.json entry (for the long runs,
/// `long-<rate>-default` / `long-<rate>-best`, as the configuration is picked at run time; for
/// the transport pairs `iceoryx2-vs-uds-loop-…`, whose entries are `iceoryx2-loop-…` and
/// `uds-loop-…`).
#[must_use]
pub fn job_name(job: &Job) -> String {
    match job {
        Job::Floor { .. } => "in-process-floor".into(),
        Job::Set { spec, .. } => set_name(spec, ""),
        Job::Long { rate_hz, pick, .. } => format!(
            "long-{}-{}",
            rate_tag(*rate_hz),
            if *pick == Pick::Default {
                "default"
            } else {
                "best"
            }
        ),
        Job::Pair { spec, pinning, .. } => {
            pair_name(spec, pinning).replacen("iceoryx2-", "iceoryx2-vs-uds-", 1)
        }
    }
}

fn pair_name(spec: &PairSpec, pinning: &str) -> String {
    format!(
        "{}-loop-{}-{}-{pinning}",
        spec.transport,
        if spec.paced {
            "realtime-1khz"
        } else {
            "lockstep"
        },
        spec.wait
    )
}

fn rate_tag(rate_hz: f64) -> String {
    format!("{}khz", rate_hz / 1000.0)
}

fn set_name(spec: &SetSpec, suffix: &str) -> String {
    let mode = match spec.mode {
        Mode::Realtime => format!("realtime-{}", rate_tag(spec.rate_hz)),
        Mode::Lockstep => "lockstep".to_string(),
    };
    format!(
        "iceoryx2-{mode}-{}-{}{suffix}",
        waits_name(&spec.waits).replace('/', "-"),
        spec.pinning
    )
}

fn describe_set(spec: &SetSpec) -> String {
    let mode = match spec.mode {
        Mode::Realtime => format!("realtime {}kHz", spec.rate_hz / 1000.0),
        Mode::Lockstep => "lockstep".to_string(),
    };
    let len = if spec.mode == Mode::Lockstep {
        format!("{} ticks", (spec.horizon_s * 1000.0).round())
    } else {
        format!("{}s", spec.horizon_s)
    };
    format!(
        "iceoryx2 {mode} {} pin={} {len}",
        waits_name(&spec.waits),
        spec.pinning
    )
}

/// Settings of a run.
#[derive(Debug, Clone)]
pub struct RunSettings {
    /// Output directory.
    pub out: PathBuf,
    /// Binaries.
    pub bins: Bins,
    /// Prefix base: run i uses `<base>-<i>`.
    pub prefix_base: String,
    /// Keep ticks.csv / timing.csv of each run.
    pub keep_csv: bool,
    /// CPUs we may use.
    pub ids: Vec<usize>,
    /// How often a disturbed configuration is repeated.
    pub retries: u32,
    /// The configuration of the long "best" runs, instead of the sweep's best.
    pub best: Option<(Waits, Pinning)>,
}

/// Parses `--best WAIT[/WAIT/WAIT]:PINNING`, e.g. `yield:monitor-apart`, `spin/spin/block:split`.
pub fn parse_best(text: &str, ncpus: usize) -> Result<(Waits, Pinning)> {
    let (w, p) = text
        .split_once(':')
        .ok_or_else(|| anyhow::anyhow!("--best {text:?}: expected WAIT:PINNING"))?;
    let parse_wait = |s: &str| {
        ALL_WAITS
            .into_iter()
            .find(|w| wait_name(*w) == s)
            .ok_or_else(|| anyhow::anyhow!("--best: unknown wait strategy {s:?}"))
    };
    let parts: Vec<&str> = w.split('/').collect();
    let waits = match parts.as_slice() {
        [one] => [parse_wait(one)?; 3],
        [a, b, c] => [parse_wait(a)?, parse_wait(b)?, parse_wait(c)?],
        _ => {
            anyhow::bail!("--best {text:?}: one wait strategy or three (plant/controller/observer)")
        }
    };
    let pinning = Pinning::available(ncpus)
        .into_iter()
        .find(|x| x.name() == p)
        .ok_or_else(|| anyhow::anyhow!("--best: pinning {p:?} is not available on {ncpus} CPUs"))?;
    Ok((waits, pinning))
}

/// Everything a finished run produced.
#[derive(Debug, Default)]
pub struct Outcome {
    /// One per configuration measured.
    pub entries: Vec<Entry>,
    /// Configurations that failed, with the error.
    pub failures: Vec<(String, String)>,
    /// Combinations left out and why.
    pub skipped: Vec<String>,
}

/// Fills the measured fields of `e` (whose labels are set) from `m`.
fn measured(m: &Measured, mut e: Entry) -> Entry {
    // One window for every process (see `procset::CpuWindow`): from the plant's start to the
    // loop's end. Over each process's own window the shares would not add up: controller and
    // observer poll on after the plant's end until they are stopped. A process whose /proc
    // could not be read falls back to its own window (from wait4), and is named.
    let window = m.cpu_window.clone().unwrap_or_default();
    let span_s = if window.seconds > 0.0 {
        window.seconds
    } else {
        m.exits
            .values()
            .map(|x| x.wall.as_secs_f64())
            .fold(0.0, f64::max)
            .max(1e-9)
    };
    let mut unknown = Vec::new();
    let mut cpu = BTreeMap::new();
    let mut cs = BTreeMap::new();
    for (k, x) in &m.exits {
        let (c, n) = match (
            window.cpu_s.get(k).copied().flatten(),
            window.context_switches.get(k).copied().flatten(),
        ) {
            (Some(c), Some(n)) => (c, n),
            _ => {
                unknown.push(k.clone());
                (x.cpu.as_secs_f64(), x.context_switches)
            }
        };
        cpu.insert(k.clone(), 100.0 * c / span_s);
        cs.insert(k.clone(), n);
    }
    let total: f64 = cpu.values().sum();
    cpu.insert("total".into(), total);
    let total: u64 = cs.values().sum();
    cs.insert("total".into(), total);
    e.hgrm = Some(format!("{}.hgrm", e.name));
    e.processes = m.exits.keys().cloned().collect();
    e.duration_s = m.duration_s;
    e.ticks = m.ticks;
    e.latency_ns = m.latency_ns;
    e.tick_rate_hz = m.tick_rate_hz;
    e.deadline_misses = m.deadline_misses;
    e.cpu_percent = cpu;
    e.context_switches = cs;
    e.extra = m.extra.clone();
    e.extra.insert(
        "cpu_window".into(),
        serde_json::json!({
            "from": "plant start",
            "to": "plant exit (the loop's end)",
            "seconds": (span_s * 1e4).round() / 1e4,
            "unknown": unknown,
        }),
    );
    let round = |v: f64| (v * 10.0).round() / 10.0;
    match &m.steal_percent {
        Some(s) => {
            let per_cpu: BTreeMap<&String, f64> = s.iter().map(|(k, v)| (k, round(*v))).collect();
            e.extra
                .insert("steal_percent".into(), serde_json::json!(per_cpu));
        }
        None => {
            e.extra.insert("steal_percent".into(), Value::Null);
        }
    }
    if is_disturbed(m) {
        let why = format!(
            "disturbed: other work used {:.0}% of a CPU ({:.0}% steal), {:.0}% at peak",
            m.foreign_cpu_percent + m.steal_total_percent(),
            m.steal_total_percent(),
            m.foreign_cpu_peak_percent
        );
        e.note = Some(match e.note.take() {
            Some(n) => format!("{n}; {why}"),
            None => why,
        });
    }
    e
}

/// The best realtime sweep configuration at `rate_hz` other than the default: undisturbed
/// rows first (a disturbed one only if nothing else), then fewest deadline misses, lowest
/// p99.9, lowest p99 (the medians over its repeats). Pathological rows are never the best.
fn best_other<'a>(
    sweep: &'a [(Entry, SetSpec)],
    rate_hz: f64,
    default: &(Waits, String, [Option<usize>; 4]),
) -> Option<&'a (Entry, SetSpec)> {
    let has = |e: &Entry, what: &str| e.note.as_deref().is_some_and(|n| n.contains(what));
    sweep
        .iter()
        .filter(|(e, s)| {
            e.rate_hz == Some(rate_hz)
                && !has(e, "pathological")
                && e.latency_ns.is_some()
                && !(s.waits == default.0 && s.cores == default.2)
        })
        .min_by_key(|(e, _)| {
            let l = e.latency_ns.expect("filtered");
            (has(e, "disturbed"), e.deadline_misses, l.p999, l.p99)
        })
}

/// Runs `jobs` in order, printing a progress line per configuration and one per row.
pub fn run(settings: &RunSettings, jobs: &[Job], skipped: Vec<String>) -> Result<Outcome> {
    let mut out = Outcome {
        skipped,
        ..Outcome::default()
    };
    let mut sweep: Vec<(Entry, SetSpec)> = Vec::new();
    let total = jobs.len();
    let width = total.to_string().len();
    let default = default_spec(&settings.ids);
    for (i, job) in jobs.iter().enumerate() {
        if interrupted() {
            return Err(Interrupted.into());
        }
        let head = format!("[{:>width$}/{total}]", i + 1);
        let ctx = JobCtx {
            settings,
            index: i,
            head: &head,
        };
        let result: Result<Vec<Entry>> = (|| match job {
            Job::Floor { ticks } => {
                println!("{head} in-process floor {ticks} ticks");
                Ok(vec![floor_entry(*ticks, &settings.out)?])
            }
            Job::Set {
                group,
                spec,
                note,
                repeats,
            } => {
                println!(
                    "{head} {}, {repeats} pairs with its floor",
                    describe_set(spec)
                );
                let rows = ctx.set_with_floor(group, spec, note.clone(), "", *repeats)?;
                if *group == group::SWEEP_1K || *group == group::SWEEP_HI {
                    if let Some(real) = rows.iter().find(|e| e.kind == LoopKind::Adrc.name()) {
                        sweep.push((real.clone(), spec.clone()));
                    }
                }
                Ok(rows)
            }
            Job::Long {
                rate_hz,
                seconds,
                pick,
                repeats,
            } => {
                let (spec, why) = match pick {
                    Pick::Default => (
                        SetSpec {
                            mode: Mode::Realtime,
                            rate_hz: *rate_hz,
                            horizon_s: *seconds,
                            waits: default.0,
                            pinning: default.1.clone(),
                            cores: default.2,
                        },
                        "the shipped default",
                    ),
                    Pick::BestOther => match settings
                        .best
                        .as_ref()
                        .map(|(w, p)| (w, p, p.cores(&settings.ids)))
                    {
                        Some((w, p, cores)) => (
                            SetSpec {
                                mode: Mode::Realtime,
                                rate_hz: *rate_hz,
                                horizon_s: *seconds,
                                waits: *w,
                                pinning: p.name().into(),
                                cores,
                            },
                            "given with --best",
                        ),
                        // The sweep's best is measured again here, with repeats of its own,
                        // before it is reported as the best.
                        None => match best_other(&sweep, *rate_hz, &default) {
                            Some((_, s)) => (
                                SetSpec {
                                    horizon_s: *seconds,
                                    ..s.clone()
                                },
                                "best of the sweep other than the default, measured again",
                            ),
                            None => anyhow::bail!(
                                "no sweep result to pick the best from (run the sweep, or name \
                                 the configuration with --best)"
                            ),
                        },
                    },
                };
                println!(
                    "{head} {} ({why}), {repeats} pairs with its floor",
                    describe_set(&spec)
                );
                ctx.set_with_floor(
                    group::LONG,
                    &spec,
                    Some(why.to_string()),
                    &format!("-{seconds}s"),
                    *repeats,
                )
            }
            Job::Pair {
                spec,
                pinning,
                repeats,
            } => {
                let mode = if spec.paced { "realtime" } else { "lockstep" };
                let rate = if spec.paced { " 1kHz" } else { "" };
                println!(
                    "{head} iceoryx2 vs uds loop {mode}{rate} {} pin={pinning} {} ticks, {repeats} \
                     each, alternating",
                    spec.wait, spec.ticks
                );
                ctx.pair_alternating(spec, pinning, *repeats)
            }
        })();
        match result {
            Ok(rows) => {
                for e in rows {
                    println!("{head} = {}: {}", e.name, e.figures());
                    out.entries.push(e);
                }
            }
            Err(e) if e.is::<Interrupted>() => {
                println!("{head} ... interrupted");
                return Err(e);
            }
            Err(e) => {
                println!("{head} ... FAILED");
                eprintln!("adrc-bench: {head} failed: {e:#}");
                out.failures.push((head, format!("{e:#}")));
            }
        }
    }
    Ok(out)
}

/// What every run of a job needs.
struct JobCtx<'a> {
    settings: &'a RunSettings,
    index: usize,
    head: &'a str,
}

impl JobCtx<'_> {
    /// The prefix of run `r` (`tag` says which side) of this job: every run has its own.
    fn prefix(&self, tag: &str, r: u32) -> String {
        format!(
            "{}-{}-{tag}{}",
            self.settings.prefix_base,
            self.index,
            r + 1
        )
    }

    /// `spec` `repeats` times interleaved with its floor (floor first in each pair): the
    /// floor's row and the loop's, each the median of its runs, the loop's with its ratios.
    fn set_with_floor(
        &self,
        group: &str,
        spec: &SetSpec,
        note: Option<String>,
        suffix: &str,
        repeats: u32,
    ) -> Result<Vec<Entry>> {
        let name = set_name(spec, suffix);
        let floor_name = format!("{name}-floor");
        let mut runs: [Vec<Entry>; 2] = [Vec::new(), Vec::new()];
        for (r, turn) in interleaved(repeats) {
            if interrupted() {
                return Err(Interrupted.into());
            }
            let (kind, row, tag, slot) = match turn {
                Turn::First => (LoopKind::Floor, &floor_name, "f", 0),
                Turn::Second => (LoopKind::Adrc, &name, "a", 1),
            };
            let run_name = format!("{row}.r{}", r + 1);
            let run_dir = format!("runs/{row}/r{}", r + 1);
            let prefix = self.prefix(tag, r);
            progress(&format!(
                "{}   {} {}/{repeats}",
                self.head,
                kind.name(),
                r + 1
            ));
            let m = retried(self.settings.retries, || {
                run_set(
                    &self.settings.bins,
                    kind,
                    &spec.config(),
                    &prefix,
                    &self.settings.out.join(&run_dir),
                    self.settings.keep_csv,
                )
            })?;
            let mut e = set_entry(
                &m,
                run_name,
                group,
                spec,
                &prefix,
                note.clone(),
                &self.settings.out,
            )?;
            e.kind = kind.name().into();
            e.extra.insert("run_dir".into(), Value::from(run_dir));
            println!(" ... {}", e.figures());
            runs[slot].push(e);
        }
        let [floor_runs, real_runs] = runs;
        let ratios = floor_ratios(&floor_name, &real_runs, &floor_runs);
        let floor = aggregate(&floor_name, floor_runs);
        let mut real = aggregate(&name, real_runs);
        real.floor_ratio = Some(ratios);
        Ok(vec![floor, real])
    }

    /// The two-process loop over iceoryx2 and over sockets, alternating, `repeats` each.
    fn pair_alternating(
        &self,
        spec: &PairSpec,
        pinning: &'static str,
        repeats: u32,
    ) -> Result<Vec<Entry>> {
        let mut runs: [Vec<Entry>; 2] = [Vec::new(), Vec::new()];
        let mode = if spec.paced { "realtime" } else { "lockstep" };
        for (r, turn) in interleaved(repeats) {
            if interrupted() {
                return Err(Interrupted.into());
            }
            let (transport, tag, slot) = match turn {
                Turn::First => ("iceoryx2", "i", 0),
                Turn::Second => ("uds", "u", 1),
            };
            let spec = PairSpec {
                transport,
                ..spec.clone()
            };
            let row = pair_name(&spec, pinning);
            let run_name = format!("{row}.r{}", r + 1);
            let run_dir = format!("runs/{row}/r{}", r + 1);
            let prefix = self.prefix(tag, r);
            progress(&format!("{}   {transport} {}/{repeats}", self.head, r + 1));
            let m = retried(self.settings.retries, || {
                run_pair(
                    &self.settings.bins,
                    &spec,
                    &prefix,
                    &self.settings.out.join(&run_dir),
                )
            })?;
            copy_hgrm(&m.hgrm, &self.settings.out, &run_name)?;
            let mut e = Entry::new(&run_name, group::TRANSPORT, transport, mode);
            e.wait = spec.wait.to_string();
            e.pinning = pinning.to_string();
            e.rate_hz = spec.paced.then_some(1.0 / spec.period_s);
            e.prefix = Some(prefix.clone());
            let mut e = measured(&m, e);
            e.extra.insert("run_dir".into(), Value::from(run_dir));
            println!(" ... {}", e.figures());
            runs[slot].push(e);
        }
        let [iox, uds] = runs;
        let name = |s: &str| {
            pair_name(
                &PairSpec {
                    transport: if s == "i" { "iceoryx2" } else { "uds" },
                    ..spec.clone()
                },
                pinning,
            )
        };
        Ok(vec![aggregate(&name("i"), iox), aggregate(&name("u"), uds)])
    }
}

/// Other load above this (% of one CPU, steal included) over a run makes it disturbed: it is
/// repeated.
pub const DISTURBED_PERCENT: f64 = 15.0;
/// ... or above this in any one-second interval of the run.
pub const DISTURBED_PEAK_PERCENT: f64 = 40.0;

/// Other work on the machine during the run, steal included (the hypervisor running someone
/// else on our vCPUs is other work too), % of one CPU.
fn other_work(m: &Measured) -> f64 {
    m.foreign_cpu_percent + m.steal_total_percent()
}

fn disturbance(m: &Measured) -> f64 {
    other_work(m).max(m.foreign_cpu_peak_percent * DISTURBED_PERCENT / DISTURBED_PEAK_PERCENT)
}

fn is_disturbed(m: &Measured) -> bool {
    other_work(m) > DISTURBED_PERCENT || m.foreign_cpu_peak_percent > DISTURBED_PEAK_PERCENT
}

/// Runs `f` again, up to `retries` times, while other work on the machine disturbed the run
/// (more than [`DISTURBED_PERCENT`] of a CPU on average, steal included, or
/// [`DISTURBED_PEAK_PERCENT`] in some second); returns the least disturbed attempt.
fn retried(retries: u32, mut f: impl FnMut() -> Result<Measured>) -> Result<Measured> {
    let mut best: Option<Measured> = None;
    for attempt in 0..=retries {
        let mut m = f()?;
        m.extra.insert("attempts".into(), Value::from(attempt + 1));
        let disturbed = is_disturbed(&m);
        let (avg, peak) = (other_work(&m), m.foreign_cpu_peak_percent);
        if best
            .as_ref()
            .is_none_or(|b| disturbance(&m) < disturbance(b))
        {
            best = Some(m);
        }
        if !disturbed {
            break;
        }
        if attempt < retries {
            progress(&format!(
                " (disturbed: other work used {avg:.0}% of a CPU, {peak:.0}% at peak; again)"
            ));
        }
    }
    let mut m = best.expect("at least one attempt");
    let round = |v: f64| Value::from((v * 10.0).round() / 10.0);
    m.extra
        .insert("foreign_cpu_percent".into(), round(m.foreign_cpu_percent));
    m.extra.insert(
        "foreign_cpu_peak_percent".into(),
        round(m.foreign_cpu_peak_percent),
    );
    m.extra.insert(
        "steal_total_percent".into(),
        match m.steal_percent {
            Some(_) => round(m.steal_total_percent()),
            None => Value::Null,
        },
    );
    Ok(m)
}

fn progress(s: &str) {
    print!("{s}");
    let _ = std::io::stdout().flush();
}

fn copy_hgrm(from: &Path, out: &Path, name: &str) -> Result<()> {
    let to = out.join(format!("{name}.hgrm"));
    std::fs::copy(from, &to)
        .with_context(|| format!("copying {} to {}", from.display(), to.display()))?;
    Ok(())
}

fn set_entry(
    m: &Measured,
    name: String,
    group: &str,
    spec: &SetSpec,
    prefix: &str,
    note: Option<String>,
    out: &Path,
) -> Result<Entry> {
    copy_hgrm(&m.hgrm, out, &name)?;
    let (mode, rate) = match spec.mode {
        Mode::Realtime => ("realtime", Some(spec.rate_hz)),
        Mode::Lockstep => ("lockstep", None),
    };
    let mut e = Entry::new(&name, group, "iceoryx2", mode);
    e.wait = waits_name(&spec.waits);
    e.pinning.clone_from(&spec.pinning);
    e.rate_hz = rate;
    e.prefix = Some(prefix.to_string());
    e.note = note;
    Ok(measured(m, e))
}

fn floor_entry(ticks: u64, out: &Path) -> Result<Entry> {
    // SAFETY: getrusage on the calling process with a valid out-pointer.
    let cpu = || unsafe {
        let mut ru: libc::rusage = std::mem::zeroed();
        libc::getrusage(libc::RUSAGE_SELF, &mut ru);
        (ru.ru_utime.tv_sec as f64 + ru.ru_utime.tv_usec as f64 * 1e-6)
            + (ru.ru_stime.tv_sec as f64 + ru.ru_stime.tv_usec as f64 * 1e-6)
    };
    let (cpu0, wall0) = (cpu(), std::time::Instant::now());
    let f = crate::floor::measure(ticks)?;
    let cpu_percent = 100.0 * (cpu() - cpu0) / wall0.elapsed().as_secs_f64();
    let name = "in-process-floor".to_string();
    let path = out.join(format!("{name}.hgrm"));
    let mut w = std::io::BufWriter::new(std::fs::File::create(&path)?);
    f.per_batch.write_percentile_distribution(&mut w, 1000.0)?;
    w.flush()?;
    let mut extra = BTreeMap::new();
    extra.insert(
        "parts_mean_ns".into(),
        serde_json::json!({
            "plant_step": f.parts_ns[0],
            "controller": f.parts_ns[1],
            "observer": f.parts_ns[2],
        }),
    );
    extra.insert("batch_ticks".into(), Value::from(crate::floor::BATCH));
    Ok(Entry {
        name: name.clone(),
        group: group::FLOOR.into(),
        transport: "in-process".into(),
        processes: vec!["adrc-bench".into()],
        mode: "in-process".into(),
        wait: "none".into(),
        pinning: "none".into(),
        rate_hz: None,
        duration_s: f.elapsed_ns as f64 * 1e-9,
        ticks: f.ticks,
        latency_ns: f.per_batch.percentiles(),
        tick_rate_hz: f.ticks as f64 / (f.elapsed_ns as f64 * 1e-9),
        deadline_misses: 0,
        cpu_percent: BTreeMap::from([
            ("adrc-bench".into(), cpu_percent),
            ("total".into(), cpu_percent),
        ]),
        context_switches: BTreeMap::new(),
        hgrm: Some(format!("{name}.hgrm")),
        prefix: None,
        note: Some("ns per tick of the computation".into()),
        extra,
        kind: "computation".into(),
        spread: None,
        floor_ratio: None,
        repeats: Vec::new(),
    })
}

/// The chart's panels from the entries.
#[must_use]
pub fn panels(entries: &[Entry], out: &Path) -> Vec<Panel> {
    let hgrm = |e: &Entry| out.join(e.hgrm.clone().unwrap_or_default());
    let wait_color = |w: &str| match w {
        "block" => 0,
        "spin" => 3,
        "yield" => 2,
        "hybrid" => 1,
        "spin/spin/block" => 4,
        "scheduled" => 6,
        _ => 9,
    };
    let mut panels = Vec::new();
    // Per realtime rate: the best layout of each wait strategy, plus the long runs.
    for (g, rate, title) in [
        (
            group::SWEEP_1K,
            1000.0,
            "Realtime 1 kHz, four processes: best layout per wait strategy",
        ),
        (
            group::SWEEP_HI,
            HIGH_RATE_HZ,
            "Realtime 5 kHz, four processes: best layout per wait strategy",
        ),
    ] {
        let mut curves = Vec::new();
        let mut waits: Vec<&str> = Vec::new();
        // The loop's rows; its floor's are in the tables and, for the long runs, below.
        for e in entries.iter().filter(|e| e.group == g && e.kind == "adrc") {
            if !waits.contains(&e.wait.as_str()) {
                waits.push(&e.wait);
            }
        }
        for w in waits {
            // The lowest p99.9 of the strategy, pathological layouts only if nothing else.
            let best = entries
                .iter()
                .filter(|e| {
                    e.group == g && e.kind == "adrc" && e.wait == w && e.latency_ns.is_some()
                })
                .min_by_key(|e| {
                    let pathological = e
                        .note
                        .as_deref()
                        .is_some_and(|n| n.contains("pathological"));
                    (pathological, e.latency_ns.map(|l| l.p999))
                });
            if let Some(e) = best {
                curves.push(Curve {
                    label: format!("{} pin={} ({:.0} s)", e.wait, e.pinning, e.duration_s),
                    hgrm: hgrm(e),
                    dashed: false,
                    color: wait_color(&e.wait),
                });
            }
        }
        for (j, e) in entries
            .iter()
            .filter(|e| e.group == group::LONG && e.rate_hz == Some(rate))
            .enumerate()
        {
            curves.push(Curve {
                label: format!(
                    "{}{} pin={} ({:.0} s, {})",
                    if e.kind == "floor" { "floor: " } else { "" },
                    e.wait,
                    e.pinning,
                    e.duration_s,
                    e.note.as_deref().unwrap_or("")
                ),
                hgrm: hgrm(e),
                dashed: true,
                color: 5 + j,
            });
        }
        // The in-process floor is a computation time per tick, not a latency: it is a row of
        // the tables, never a curve here.
        if !curves.is_empty() {
            panels.push(Panel {
                title: title.into(),
                curves,
            });
        }
    }
    // Lockstep: the fastest layout per wait strategy.
    let mut curves = Vec::new();
    for w in ["block", "spin", "yield", "hybrid"] {
        if let Some(e) = entries
            .iter()
            .filter(|e| {
                e.group == group::LOCKSTEP
                    && e.kind == "adrc"
                    && e.wait == w
                    && e.latency_ns.is_some()
            })
            .max_by(|a, b| a.tick_rate_hz.total_cmp(&b.tick_rate_hz))
        {
            curves.push(Curve {
                label: format!("{w} pin={} ({:.0} ticks/s)", e.pinning, e.tick_rate_hz),
                hgrm: hgrm(e),
                dashed: false,
                color: wait_color(w),
            });
        }
    }
    if !curves.is_empty() {
        panels.push(Panel {
            title: "Lockstep (free-running), four processes: fastest layout per wait strategy"
                .into(),
            curves,
        });
    }
    // Transports, paced at 1 kHz.
    let mut curves = Vec::new();
    for e in entries
        .iter()
        .filter(|e| e.group == group::TRANSPORT && e.rate_hz.is_some())
    {
        // One layout per wait strategy: split if measured, else what there is.
        let has_split = entries.iter().any(|o| {
            o.group == group::TRANSPORT
                && o.rate_hz.is_some()
                && o.wait == e.wait
                && o.pinning == "split"
        });
        if has_split && e.pinning != "split" {
            continue;
        }
        curves.push(Curve {
            label: format!(
                "{} {} pin={}",
                if e.transport == "uds" {
                    "UDS"
                } else {
                    "iceoryx2"
                },
                e.wait,
                e.pinning
            ),
            hgrm: hgrm(e),
            dashed: e.transport == "uds",
            color: wait_color(&e.wait),
        });
    }
    if !curves.is_empty() {
        panels.push(Panel {
            title: "Two processes, 1 kHz: iceoryx2 (solid) vs Unix sockets (dashed)".into(),
            curves,
        });
    }
    panels
}

#[cfg(test)]
mod tests {
    use super::*;

    fn repeats_of(job: &Job) -> Option<u32> {
        match job {
            Job::Floor { .. } => None,
            Job::Set { repeats, .. } | Job::Long { repeats, .. } | Job::Pair { repeats, .. } => {
                Some(*repeats)
            }
        }
    }

    #[test]
    fn every_configuration_repeats_enough() {
        for (quick, least) in [(true, 3), (false, 5)] {
            let (jobs, _) = plan(quick, &[0, 1]);
            for j in &jobs {
                let Some(r) = repeats_of(j) else { continue };
                let long_1k = matches!(j, Job::Long { rate_hz, .. } if *rate_hz == 1000.0);
                assert!(
                    r >= if long_1k { 3 } else { least },
                    "{}: {r} repeats",
                    job_name(j)
                );
            }
            let names: Vec<String> = jobs.iter().map(job_name).collect();
            let unique: std::collections::BTreeSet<&String> = names.iter().collect();
            assert_eq!(unique.len(), names.len(), "{names:?}");
        }
        // The full plan keeps the long runs: 60 s at 1 kHz, 10 s at 5 kHz, default and best.
        let (jobs, _) = plan(false, &[0, 1]);
        let long: Vec<(f64, f64)> = jobs
            .iter()
            .filter_map(|j| match j {
                Job::Long {
                    rate_hz, seconds, ..
                } => Some((*rate_hz, *seconds)),
                _ => None,
            })
            .collect();
        assert_eq!(
            long,
            [
                (1000.0, 60.0),
                (1000.0, 60.0),
                (5000.0, 10.0),
                (5000.0, 10.0)
            ]
        );
    }

    #[test]
    fn the_default_is_named_as_its_rows_are() {
        // Whatever the default is, it is one of the plan's layouts, by the name its rows carry.
        let (wait, pinning) = default_label();
        assert!(!wait.is_empty());
        assert!(
            Pinning::available(4).iter().any(|p| p.name() == pinning),
            "{pinning}"
        );
    }
}
