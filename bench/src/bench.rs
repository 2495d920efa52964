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
use crate::procset::{run_pair, run_set, Bins, Measured, PairSpec};
use crate::report::{group, Entry};

/// Wait strategies of plant, controller, observer.
pub type Waits = [WaitStrategy; 3];

const ALL_WAITS: [WaitStrategy; 4] = [
    WaitStrategy::Block,
    WaitStrategy::Spin,
    WaitStrategy::Yield,
    WaitStrategy::Hybrid,
];

/// A wait strategy's name.
#[must_use]
pub fn wait_name(w: WaitStrategy) -> &'static str {
    match w {
        WaitStrategy::Block => "block",
        WaitStrategy::Spin => "spin",
        WaitStrategy::Yield => "yield",
        WaitStrategy::Hybrid => "hybrid",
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
    /// The four-process set.
    Set {
        /// Table.
        group: &'static str,
        /// What to run.
        spec: SetSpec,
        /// Why it is special.
        note: Option<String>,
    },
    /// A long realtime run of the default or the best alternative.
    Long {
        /// Rate, Hz.
        rate_hz: f64,
        /// Seconds.
        seconds: f64,
        /// Which.
        pick: Pick,
    },
    /// The two-process loop over one transport.
    Pair {
        /// What to run.
        spec: PairSpec,
        /// Layout name.
        pinning: &'static str,
    },
}

/// Durations and sizes of a plan.
#[derive(Debug, Clone, Copy)]
struct Sizes {
    floor_ticks: u64,
    lockstep_ticks: u64,
    sweep_1k_s: f64,
    sweep_hi_s: f64,
    pathological_s: f64,
    long_1k_s: f64,
    long_hi_s: f64,
    pair_paced_ticks: u64,
    pair_free_ticks: u64,
}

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

/// The configurations of a full or quick run on a machine with CPUs `ids`, and the
/// combinations left out (with why).
#[must_use]
pub fn plan(quick: bool, ids: &[usize]) -> (Vec<Job>, Vec<String>) {
    let s = if quick {
        Sizes {
            floor_ticks: 20_000,
            lockstep_ticks: 20_000,
            sweep_1k_s: 2.0,
            sweep_hi_s: 2.0,
            pathological_s: 1.0,
            long_1k_s: 0.0,
            long_hi_s: 0.0,
            pair_paced_ticks: 1_000,
            pair_free_ticks: 5_000,
        }
    } else {
        Sizes {
            floor_ticks: 200_000,
            lockstep_ticks: 100_000,
            sweep_1k_s: 8.0,
            sweep_hi_s: 4.0,
            pathological_s: 3.0,
            long_1k_s: 60.0,
            long_hi_s: 10.0,
            pair_paced_ticks: 4_000,
            pair_free_ticks: 20_000,
        }
    };
    let n = ids.len();
    let layouts = Pinning::available(n);
    let mut jobs = vec![Job::Floor {
        ticks: s.floor_ticks,
    }];
    let mut skipped = Vec::new();
    let (dw, dpin, dcores) = default_spec(ids);
    let set = |mode, rate_hz, horizon_s, waits: Waits, pinning: String, cores| SetSpec {
        mode,
        rate_hz,
        horizon_s,
        waits,
        pinning,
        cores,
    };
    let same = |w| [w; 3];

    // Lockstep: the maximum rate. Every wait strategy on every layout, except spinners that
    // would share a CPU.
    let lockstep_horizon = s.lockstep_ticks as f64 * 1e-3;
    if quick {
        jobs.push(Job::Set {
            group: group::LOCKSTEP,
            spec: set(
                Mode::Lockstep,
                0.0,
                lockstep_horizon,
                dw,
                dpin.clone(),
                dcores,
            ),
            note: None,
        });
        let p = Pinning::Shared;
        jobs.push(Job::Set {
            group: group::LOCKSTEP,
            spec: set(
                Mode::Lockstep,
                0.0,
                lockstep_horizon,
                same(WaitStrategy::Block),
                p.name().into(),
                p.cores(ids),
            ),
            note: None,
        });
    } else {
        for w in ALL_WAITS {
            for p in &layouts {
                let cores = p.cores(ids);
                if let Some(why) = pathological(&same(w), &cores, n) {
                    skipped.push(format!(
                        "lockstep {} pin={}: {why} (ms per hand-off; measured in realtime instead)",
                        wait_name(w),
                        p.name()
                    ));
                    continue;
                }
                jobs.push(Job::Set {
                    group: group::LOCKSTEP,
                    spec: set(
                        Mode::Lockstep,
                        0.0,
                        lockstep_horizon,
                        same(w),
                        p.name().into(),
                        cores,
                    ),
                    note: None,
                });
            }
        }
    }

    // Realtime sweeps.
    for (g, rate, secs) in [
        (group::SWEEP_1K, 1000.0, s.sweep_1k_s),
        (group::SWEEP_HI, HIGH_RATE_HZ, s.sweep_hi_s),
    ] {
        // Pathological configurations (spinning on a shared CPU) get a shorter run.
        let secs_for = |pathological: bool| if pathological { s.pathological_s } else { secs };
        if quick {
            let mut cfgs = vec![(dw, dpin.clone(), dcores)];
            if rate == 1000.0 {
                for w in [WaitStrategy::Block, WaitStrategy::Hybrid] {
                    cfgs.push((same(w), "shared".into(), Pinning::Shared.cores(ids)));
                }
                cfgs.push((
                    same(WaitStrategy::Spin),
                    "split".into(),
                    Pinning::Split.cores(ids),
                ));
            }
            for (w, pin, cores) in cfgs {
                let note = pathological(&w, &cores, n).map(|why| format!("pathological: {why}"));
                let secs = secs_for(note.is_some());
                jobs.push(Job::Set {
                    group: g,
                    spec: set(Mode::Realtime, rate, secs, w, pin, cores),
                    note,
                });
            }
            continue;
        }
        for w in ALL_WAITS {
            for p in &layouts {
                let cores = p.cores(ids);
                let note = pathological(&same(w), &cores, n);
                if note.is_some() && rate != 1000.0 && *p != Pinning::Split {
                    // Measured on every layout at 1 kHz; once at the high rate is enough.
                    skipped.push(format!(
                        "realtime {} Hz spin pin={}: pathological, shown at 1 kHz and with pin=split",
                        rate,
                        p.name()
                    ));
                    continue;
                }
                let secs = secs_for(note.is_some());
                jobs.push(Job::Set {
                    group: g,
                    spec: set(Mode::Realtime, rate, secs, same(w), p.name().into(), cores),
                    note: note.map(|why| format!("pathological: {why}")),
                });
            }
        }
        // Mixed strategies: busy-poll the critical path on CPUs of its own, block the
        // observer (off the critical path); and yield on the critical path with a blocking
        // observer.
        let mixed: [(Waits, Pinning); 2] = [
            (
                [WaitStrategy::Spin, WaitStrategy::Spin, WaitStrategy::Block],
                Pinning::Split,
            ),
            (
                [
                    WaitStrategy::Yield,
                    WaitStrategy::Yield,
                    WaitStrategy::Block,
                ],
                Pinning::Shared,
            ),
        ];
        for (w, p) in mixed {
            if !layouts.contains(&p) {
                continue;
            }
            let cores = p.cores(ids);
            if pathological(&w, &cores, n).is_some() {
                continue;
            }
            jobs.push(Job::Set {
                group: g,
                spec: set(Mode::Realtime, rate, secs, w, p.name().into(), cores),
                note: None,
            });
        }
    }

    if !quick {
        for (rate, secs) in [(1000.0, s.long_1k_s), (HIGH_RATE_HZ, s.long_hi_s)] {
            for pick in [Pick::Default, Pick::BestOther] {
                jobs.push(Job::Long {
                    rate_hz: rate,
                    seconds: secs,
                    pick,
                });
            }
        }
    }

    // Transports: the two-process loop, paced at 1 kHz and free-running.
    let pair_waits: Vec<WaitStrategy> = if quick {
        vec![WaitStrategy::Block, WaitStrategy::Yield]
    } else {
        ALL_WAITS.to_vec()
    };
    let pair_layouts: Vec<Pinning> = if quick {
        vec![Pinning::Shared]
    } else {
        layouts
            .iter()
            .copied()
            .filter(|p| matches!(p, Pinning::Shared | Pinning::Split))
            .collect()
    };
    for paced in [true, false] {
        for &w in &pair_waits {
            for &p in &pair_layouts {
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
                for transport in ["iceoryx2", "uds"] {
                    jobs.push(Job::Pair {
                        spec: PairSpec {
                            transport,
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
                    });
                }
            }
        }
    }
    (jobs, skipped)
}

/// A job's name as `--only` matches it: the name of its bench.json entry (for the long runs,
/// `long-<rate>-default` / `long-<rate>-best`, as the configuration is picked at run time).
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
        Job::Pair { spec, pinning } => pair_name(spec, pinning),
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
    // One window for every process: from the plant's start (where each was marked) to the last
    // exit. Over each process's own window the shares would not add up: a poller that outlives
    // the plant by 100 ms at 100 % while the plant used half a CPU would make the total exceed
    // the machine.
    let span_s = m
        .exits
        .values()
        .map(|x| x.wall.as_secs_f64())
        .fold(0.0, f64::max)
        .max(1e-9);
    let mut cpu: BTreeMap<String, f64> = m
        .exits
        .iter()
        .map(|(k, x)| (k.clone(), 100.0 * x.cpu.as_secs_f64() / span_s))
        .collect();
    let total: f64 = cpu.values().sum();
    cpu.insert("total".into(), total);
    let mut cs: BTreeMap<String, u64> = m
        .exits
        .iter()
        .map(|(k, x)| (k.clone(), x.context_switches))
        .collect();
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
    if is_disturbed(m) {
        let why = format!(
            "disturbed: other work used {:.0}% of a CPU, {:.0}% at peak",
            m.foreign_cpu_percent, m.foreign_cpu_peak_percent
        );
        e.note = Some(match e.note.take() {
            Some(n) => format!("{n}; {why}"),
            None => why,
        });
    }
    e
}

/// The best realtime sweep configuration at `rate_hz` other than the default: fewest
/// deadline misses, then lowest p99.9, then lowest p99.
fn best_other<'a>(
    sweep: &'a [(Entry, SetSpec)],
    rate_hz: f64,
    default: &(Waits, String, [Option<usize>; 4]),
) -> Option<&'a (Entry, SetSpec)> {
    sweep
        .iter()
        .filter(|(e, s)| {
            e.rate_hz == Some(rate_hz)
                && e.note.is_none()
                && e.latency_ns.is_some()
                && !(s.waits == default.0 && s.cores == default.2)
        })
        .min_by_key(|(e, _)| {
            let l = e.latency_ns.expect("filtered");
            (e.deadline_misses, l.p999, l.p99)
        })
}

/// Runs `jobs` in order, printing a progress line per configuration.
pub fn run(settings: &RunSettings, jobs: &[Job], skipped: Vec<String>) -> Result<Outcome> {
    let mut out = Outcome {
        skipped,
        ..Outcome::default()
    };
    let mut sweep: Vec<(Entry, SetSpec)> = Vec::new();
    let total = jobs.len();
    let width = total.to_string().len();
    let runs = settings.out.join("runs");
    let default = default_spec(&settings.ids);
    for (i, job) in jobs.iter().enumerate() {
        if interrupted() {
            return Err(Interrupted.into());
        }
        let prefix = format!("{}-{i}", settings.prefix_base);
        let head = format!("[{:>width$}/{total}]", i + 1);
        // One four-process run of `spec` on this job's prefix, repeated while disturbed.
        let measure_set = |spec: &SetSpec, name: &str| {
            retried(settings.retries, || {
                run_set(
                    &settings.bins,
                    &spec.config(),
                    &prefix,
                    &runs.join(name),
                    settings.keep_csv,
                )
            })
        };
        let result: Result<Entry> = (|| match job {
            Job::Floor { ticks } => {
                progress(&format!("{head} in-process floor {ticks} ticks"));
                floor_entry(*ticks, &settings.out)
            }
            Job::Set { group, spec, note } => {
                progress(&format!("{head} {}", describe_set(spec)));
                let name = set_name(spec, "");
                let m = measure_set(spec, &name)?;
                let e = set_entry(&m, name, group, spec, &prefix, note.clone(), &settings.out)?;
                if *group == group::SWEEP_1K || *group == group::SWEEP_HI {
                    sweep.push((e.clone(), spec.clone()));
                }
                Ok(e)
            }
            Job::Long {
                rate_hz,
                seconds,
                pick,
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
                        None => match best_other(&sweep, *rate_hz, &default) {
                            Some((_, s)) => (
                                SetSpec {
                                    horizon_s: *seconds,
                                    ..s.clone()
                                },
                                "best of the sweep other than the default",
                            ),
                            None => anyhow::bail!(
                                "no sweep result to pick the best from (run the sweep, or name \
                                 the configuration with --best)"
                            ),
                        },
                    },
                };
                progress(&format!("{head} {} ({why})", describe_set(&spec)));
                let name = set_name(&spec, &format!("-{seconds}s"));
                let m = measure_set(&spec, &name)?;
                set_entry(
                    &m,
                    name,
                    group::LONG,
                    &spec,
                    &prefix,
                    Some(why.to_string()),
                    &settings.out,
                )
            }
            Job::Pair { spec, pinning } => {
                let mode = if spec.paced { "realtime" } else { "lockstep" };
                let rate = if spec.paced { " 1kHz" } else { "" };
                progress(&format!(
                    "{head} {} loop {mode}{rate} {} pin={pinning} {} ticks",
                    spec.transport, spec.wait, spec.ticks
                ));
                let name = pair_name(spec, pinning);
                let m = retried(settings.retries, || {
                    run_pair(&settings.bins, spec, &prefix, &runs.join(&name))
                })?;
                copy_hgrm(&m.hgrm, &settings.out, &name)?;
                let mut e = Entry::new(&name, group::TRANSPORT, spec.transport, mode);
                e.wait = spec.wait.to_string();
                e.pinning = (*pinning).to_string();
                e.rate_hz = spec.paced.then_some(1.0 / spec.period_s);
                e.prefix = Some(prefix.clone());
                Ok(measured(&m, e))
            }
        })();
        match result {
            Ok(e) => {
                println!(" ... {}", e.figures());
                out.entries.push(e);
            }
            Err(e) if e.is::<Interrupted>() => {
                println!(" ... interrupted");
                return Err(e);
            }
            Err(e) => {
                println!(" ... FAILED");
                eprintln!("adrc-bench: {head} failed: {e:#}");
                out.failures.push((head, format!("{e:#}")));
            }
        }
    }
    Ok(out)
}

/// Other load above this (% of one CPU) over a run makes it disturbed: it is repeated.
pub const DISTURBED_PERCENT: f64 = 15.0;
/// ... or above this in any one-second interval of the run.
pub const DISTURBED_PEAK_PERCENT: f64 = 40.0;

fn disturbance(m: &Measured) -> f64 {
    m.foreign_cpu_percent
        .max(m.foreign_cpu_peak_percent * DISTURBED_PERCENT / DISTURBED_PEAK_PERCENT)
}

fn is_disturbed(m: &Measured) -> bool {
    m.foreign_cpu_percent > DISTURBED_PERCENT || m.foreign_cpu_peak_percent > DISTURBED_PEAK_PERCENT
}

/// Runs `f` again, up to `retries` times, while other work on the machine disturbed the run
/// (more than [`DISTURBED_PERCENT`] of a CPU on average, or [`DISTURBED_PEAK_PERCENT`] in some
/// second); returns the least disturbed attempt.
fn retried(retries: u32, mut f: impl FnMut() -> Result<Measured>) -> Result<Measured> {
    let mut best: Option<Measured> = None;
    for attempt in 0..=retries {
        let mut m = f()?;
        m.extra.insert("attempts".into(), Value::from(attempt + 1));
        let disturbed = is_disturbed(&m);
        let (avg, peak) = (m.foreign_cpu_percent, m.foreign_cpu_peak_percent);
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
        for e in entries.iter().filter(|e| e.group == g) {
            if !waits.contains(&e.wait.as_str()) {
                waits.push(&e.wait);
            }
        }
        for w in waits {
            // The lowest p99.9 of the strategy, pathological layouts only if nothing else.
            let best = entries
                .iter()
                .filter(|e| e.group == g && e.wait == w && e.latency_ns.is_some())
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
                    "{} pin={} ({:.0} s, {})",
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
        if rate == 1000.0 {
            if let Some(f) = entries.iter().find(|e| e.group == group::FLOOR) {
                curves.push(Curve {
                    label: "floor: one tick's computation, in-process".into(),
                    hgrm: hgrm(f),
                    dashed: true,
                    color: 7,
                });
            }
        }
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
            .filter(|e| e.group == group::LOCKSTEP && e.wait == w && e.latency_ns.is_some())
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
