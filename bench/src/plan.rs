//! The plan of a benchmark run: which configurations, on which layouts, how long and how often.

use std::collections::BTreeMap;

use adrc_common::config::{Config, Mode, WaitStrategy};

use crate::procset::PairSpec;
use crate::report::group;

/// Wait strategies of plant, controller, observer.
pub type Waits = [WaitStrategy; 3];

/// Every wait strategy, by which `--best` names them.
pub(crate) const ALL_WAITS: [WaitStrategy; 5] = [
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
pub(crate) struct Sizes {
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
pub(crate) fn default_spec(ids: &[usize]) -> (Waits, String, [Option<usize>; 4]) {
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
        // Time-triggered and polling waits on the default layout in the same series (issue 11
        // judges one against the other): whichever of the two the default is not.
        for other in [WaitStrategy::Yield, WaitStrategy::Scheduled].map(same) {
            if dw != other {
                if let Some((p, c)) = at(Pinning::Shared) {
                    if !quick || rate == 1000.0 {
                        cfgs.push((other, p, c));
                    }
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

pub(crate) fn pair_name(spec: &PairSpec, pinning: &str) -> String {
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

pub(crate) fn rate_tag(rate_hz: f64) -> String {
    format!("{}khz", rate_hz / 1000.0)
}

pub(crate) fn set_name(spec: &SetSpec, suffix: &str) -> String {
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

pub(crate) fn describe_set(spec: &SetSpec) -> String {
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
