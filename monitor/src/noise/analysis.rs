//! The noise record over a run: totals, noisy intervals, and the slow ticks that coincided with
//! them (`summary.json`'s `noise`). Pure: samples and ticks in, [`NoiseSummary`] out.
//!
//! **Noisy intervals.** Between two consecutive samples, an interval is noisy when
//! * a CPU the loop ran on (the plant's, the controller's or the observer's CPU at either end)
//!   had steal time: the hypervisor ran something else on it, never the loop's own doing; or
//! * such a CPU handled more than [`EXCESS_FACTOR`] times its median interrupt rate over the
//!   run: the timer tick and the loop's own wake-ups (rescheduling and function-call IPIs) are
//!   its steady baseline, a burst above twice that is another source (a device, a TLB
//!   shoot-down storm, another process's wake-ups); or
//! * plant, controller or observer had more than [`EXCESS_FACTOR`] times its median rate of
//!   involuntary context switches. The baseline is not zero: a process polling with
//!   `sched_yield` switches involuntarily at every yield that hands the CPU to its neighbour
//!   (the controller here: ~2000/s beside the plant); another process on its CPU shows as the
//!   excess over that (a yield that has someone else to hand the CPU to: 100 000/s and more
//!   beside a benchmark). A process that never switches involuntarily (a median of 0) is noisy
//!   at its first one; or
//! * plant, controller or observer waited on the run queue behind something outside the loop
//!   for more than [`FOREIGN_WAIT_SHARE`] of the interval: its run-queue wait less the CPU time
//!   of the other loop processes on its CPU (which may be all its wait: the controller waits
//!   while the plant it yielded to runs). What is left is time the CPU went to another process
//!   or a kernel thread; it is an absolute measure, so it also shows a competitor that stays
//!   the whole run, which a median would take for the baseline (seen here beside a compiler:
//!   the controller waited behind it ~48 % of every interval). The share is 1 ms of a 50 ms
//!   interval, far above what the kernel's own threads and the monitor's other threads take.
//!
//! The monitor's own counters and CPU are recorded but make no interval noisy: it never holds
//! the loop up, so what the machine does to it cannot slow a tick.
//!
//! Rates, not counts, are compared, since a late sample makes an interval longer.
//!
//! **Slow ticks.** A tick's figure is its end-to-end time ([`crate::end_to_end`]): lateness +
//! loop latency, or lateness + the later of the deadline and its Torque's publication when it
//! missed. It is slow when it missed, or when its figure exceeds the larger of
//! [`SLOW_MEDIAN_FACTOR`] × the run's median and [`SLOW_DEADLINE_DIVISOR`]⁻¹ × the deadline:
//! 10× the median is far outside what a quiet CPU does to this loop (measured on this 2-vCPU
//! VM with both CPUs quiet: p50 5–6 µs, p99.9 ≈ 25 µs, 4–5× the median), so something happened
//! to such a tick; the tenth of the deadline keeps a very fast median (1–2 µs on a fast machine) from
//! calling a 15 µs tick slow. A slow tick coincides with noise when any interval its span (due
//! time to the Torque's arrival) overlaps is noisy; the noisy intervals' share of the run's time
//! says how many would by chance.

use serde::{Deserialize, Serialize};

use super::{Sample, MONITOR, ROLES, SAMPLE_PERIOD};

/// How far above its median rate a counter must be for an interval to be noisy.
pub const EXCESS_FACTOR: f64 = 2.0;
/// The share of an interval a loop process may wait behind processes outside the loop before
/// the interval is noisy.
pub const FOREIGN_WAIT_SHARE: f64 = 0.02;
/// A tick is slow above this many times the run's median end-to-end figure …
pub const SLOW_MEDIAN_FACTOR: u64 = 10;
/// … and above the deadline divided by this.
pub const SLOW_DEADLINE_DIVISOR: u64 = 10;

/// A tick as the coincidence count sees it (CLOCK_MONOTONIC, ns).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TickSpan {
    /// When it was due (State published − lateness).
    pub start_ns: u64,
    /// When its Torque arrived at the plant (at a miss: the deadline or its late publication).
    pub end_ns: u64,
    /// Its end-to-end figure, ns.
    pub value_ns: u64,
    /// Its Torque missed the deadline.
    pub missed: bool,
}

/// Why an interval was noisy.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Causes {
    /// Steal on a loop CPU.
    pub steal: bool,
    /// A burst of interrupts on a loop CPU.
    pub interrupts: bool,
    /// A loop process switched involuntarily beyond its baseline.
    pub involuntary_switches: bool,
    /// A loop process waited on the run queue behind something outside the loop.
    pub foreign_wait: bool,
}

impl Causes {
    /// Any cause.
    #[must_use]
    pub fn any(self) -> bool {
        self.steal || self.interrupts || self.involuntary_switches || self.foreign_wait
    }
}

/// One interval between two consecutive samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Interval {
    /// Its start, CLOCK_MONOTONIC ns.
    pub from_ns: u64,
    /// Its end.
    pub to_ns: u64,
    /// Why it was noisy (none: quiet).
    pub causes: Causes,
}

/// One CPU over the run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CpuNoise {
    /// Its number.
    pub cpu: u32,
    /// Steal time, ns (null: unknown); in steps of the kernel's clock tick (10 ms here).
    pub steal_ns: Option<u64>,
    /// Interrupts handled (null: unknown).
    pub interrupts: Option<u64>,
    /// The plant, the controller or the observer ran on it.
    pub loop_cpu: bool,
}

/// One role's processes over the run.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RoleNoise {
    /// Its pids, in order (more than one: it was restarted); empty: never seen.
    pub pids: Vec<u32>,
    /// The CPUs it was seen on, ascending.
    pub cpus: Vec<u32>,
    /// Involuntary context switches, summed over its pids (null: unknown).
    pub involuntary_ctx_switches: Option<u64>,
    /// Time runnable but not running, ns, summed over its pids (null: unknown).
    pub runqueue_wait_ns: Option<u64>,
    /// Of that, the wait behind something outside the loop (its wait less the CPU time of the
    /// other loop processes on its CPU, per interval), ns (null: unknown).
    pub foreign_wait_ns: Option<u64>,
}

/// Every role's [`RoleNoise`].
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RoleNoises {
    /// The plant.
    pub plant: RoleNoise,
    /// The controller.
    pub controller: RoleNoise,
    /// The observer.
    pub observer: RoleNoise,
    /// The monitor.
    pub monitor: RoleNoise,
}

impl RoleNoises {
    /// In [`ROLES`] order.
    #[must_use]
    pub fn all(&self) -> [&RoleNoise; 4] {
        [&self.plant, &self.controller, &self.observer, &self.monitor]
    }

    fn all_mut(&mut self) -> [&mut RoleNoise; 4] {
        [
            &mut self.plant,
            &mut self.controller,
            &mut self.observer,
            &mut self.monitor,
        ]
    }
}

/// How many intervals were noisy, and why (an interval may have several causes).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct IntervalCounts {
    /// Intervals in the record.
    pub total: u64,
    /// Noisy ones.
    pub noisy: u64,
    /// The noisy intervals' share of the record's time: the share of slow ticks that would
    /// coincide with noise by chance.
    pub noisy_share: f64,
    /// With steal on a loop CPU.
    pub steal: u64,
    /// With an interrupt burst on a loop CPU.
    pub interrupts: u64,
    /// With a loop process's involuntary switches beyond its baseline.
    pub involuntary_ctx_switches: u64,
    /// With a loop process waiting behind something outside the loop.
    pub foreign_wait: u64,
}

/// The slow ticks and where they fell.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SlowTicks {
    /// A tick was slow above this end-to-end figure (or when it missed), ns.
    pub threshold_ns: u64,
    /// Ticks judged (those whose arrival is known).
    pub ticks: u64,
    /// Slow ticks.
    pub total: u64,
    /// Of those, in a noisy interval.
    pub in_noisy_intervals: u64,
    /// In quiet intervals only.
    pub in_quiet_intervals: u64,
    /// Not within the record (before its first sample or after its last).
    pub outside_record: u64,
}

/// `summary.json`'s `noise`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NoiseSummary {
    /// The sampler's period, ns.
    pub sample_period_ns: u64,
    /// Samples over the run.
    pub samples: u64,
    /// From the first to the last of them, ns.
    pub span_ns: u64,
    /// Per CPU.
    pub cpus: Vec<CpuNoise>,
    /// Per role.
    pub roles: RoleNoises,
    /// The intervals between samples.
    pub intervals: IntervalCounts,
    /// The slow ticks (left out of the live status's record, which has no ticks).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub slow_ticks: Option<SlowTicks>,
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    Some(v[(v.len() - 1) / 2])
}

/// `b − a` of two readings of a cumulative counter (None: either unknown, or it went back).
fn delta(a: Option<u64>, b: Option<u64>) -> Option<u64> {
    b?.checked_sub(a?)
}

/// The deltas of one interval, as rates' raw material.
struct Deltas {
    dt_s: f64,
    steal: Vec<Option<u64>>,
    irqs: Vec<Option<u64>>,
    ivcs: [Option<u64>; 4],
    /// Run-queue wait not explained by the other loop processes on the same CPU.
    foreign_wait: [Option<u64>; 4],
    loop_cpus: Vec<usize>,
}

fn deltas(a: &Sample, b: &Sample, cpus: usize) -> Deltas {
    let cpu = |s: &Sample, c: usize| s.cpus.get(c).copied().unwrap_or_default();
    let same = |r: usize| match (a.procs[r], b.procs[r]) {
        (Some(x), Some(y)) if x.pid == y.pid => Some((x, y)),
        _ => None,
    };
    let ivcs = std::array::from_fn(|r| {
        same(r).and_then(|(x, y)| delta(x.involuntary_switches, y.involuntary_switches))
    });
    // A process whose CPU is known and the same at both ends; its run and wait deltas.
    let placed = |r: usize| {
        let (x, y) = same(r)?;
        (x.cpu.is_some() && x.cpu == y.cpu).then_some(())?;
        Some((
            x.cpu?,
            delta(x.run_ns, y.run_ns)?,
            delta(x.wait_ns, y.wait_ns)?,
        ))
    };
    let foreign_wait = std::array::from_fn(|r| {
        let (cpu, _, wait) = placed(r)?;
        let neighbours: u64 = (0..ROLES.len())
            .filter(|&q| q != r)
            .filter_map(placed)
            .filter(|&(c, _, _)| c == cpu)
            .map(|(_, run, _)| run)
            .sum();
        Some(wait.saturating_sub(neighbours))
    });
    let mut loop_cpus: Vec<usize> = a.procs[..MONITOR]
        .iter()
        .chain(&b.procs[..MONITOR])
        .filter_map(|p| p.and_then(|p| p.cpu))
        .map(|c| c as usize)
        .filter(|&c| c < cpus)
        .collect();
    loop_cpus.sort_unstable();
    loop_cpus.dedup();
    if loop_cpus.is_empty() {
        // Nobody's CPU known: every CPU may be the loop's.
        loop_cpus = (0..cpus).collect();
    }
    Deltas {
        dt_s: (b.mono_ns - a.mono_ns) as f64 * 1e-9,
        steal: (0..cpus)
            .map(|c| delta(cpu(a, c).steal_ns, cpu(b, c).steal_ns))
            .collect(),
        irqs: (0..cpus)
            .map(|c| delta(cpu(a, c).interrupts, cpu(b, c).interrupts))
            .collect(),
        ivcs,
        foreign_wait,
        loop_cpus,
    }
}

/// True when `d` over `dt_s` exceeds [`EXCESS_FACTOR`] × `median_rate` (per s).
fn excess(d: Option<u64>, dt_s: f64, median_rate: Option<f64>) -> bool {
    match (d, median_rate) {
        (Some(d), Some(m)) => d as f64 > EXCESS_FACTOR * m * dt_s,
        _ => false,
    }
}

/// The samples in time order, one per time stamp, cut to the window `[from_ns, to_ns]`: from
/// the last sample at or before `from_ns` to the first at or after `to_ns`, so the intervals
/// cover the window.
fn window(samples: &[Sample], span: Option<(u64, u64)>) -> Vec<Sample> {
    let mut s = samples.to_vec();
    s.sort_by_key(|x| x.mono_ns);
    s.dedup_by_key(|x| x.mono_ns);
    let Some((from, to)) = span else {
        return s;
    };
    let a = s.partition_point(|x| x.mono_ns <= from).saturating_sub(1);
    let b = (s.partition_point(|x| x.mono_ns < to) + 1).min(s.len());
    s.get(a..b).map(<[Sample]>::to_vec).unwrap_or_default()
}

/// The intervals of `samples` (in time order, distinct time stamps) with their causes.
#[must_use]
pub fn intervals(samples: &[Sample]) -> Vec<Interval> {
    let cpus = samples.iter().map(|s| s.cpus.len()).max().unwrap_or(0);
    let ds: Vec<Deltas> = samples
        .windows(2)
        .map(|w| deltas(&w[0], &w[1], cpus))
        .collect();
    let rates = |f: &dyn Fn(&Deltas) -> Option<u64>| -> Option<f64> {
        median(
            ds.iter()
                .filter_map(|d| f(d).map(|v| v as f64 / d.dt_s))
                .collect(),
        )
    };
    let irq_median: Vec<Option<f64>> = (0..cpus).map(|c| rates(&|d| d.irqs[c])).collect();
    let ivcs_median: [Option<f64>; 4] = std::array::from_fn(|r| rates(&|d| d.ivcs[r]));
    samples
        .windows(2)
        .zip(&ds)
        .map(|(w, d)| {
            let on_loop = |f: &dyn Fn(usize) -> bool| d.loop_cpus.iter().any(|&c| f(c));
            let causes = Causes {
                steal: on_loop(&|c| d.steal[c].is_some_and(|s| s > 0)),
                interrupts: on_loop(&|c| excess(d.irqs[c], d.dt_s, irq_median[c])),
                involuntary_switches: (0..MONITOR)
                    .any(|r| excess(d.ivcs[r], d.dt_s, ivcs_median[r])),
                foreign_wait: (0..MONITOR).any(|r| {
                    d.foreign_wait[r].is_some_and(|w| w as f64 > FOREIGN_WAIT_SHARE * d.dt_s * 1e9)
                }),
            };
            Interval {
                from_ns: w[0].mono_ns,
                to_ns: w[1].mono_ns,
                causes,
            }
        })
        .collect()
}

/// The slow-tick threshold of a run whose ticks have the end-to-end figures `values_ns` and
/// whose deadline is `deadline_ns` (see the module documentation).
#[must_use]
pub fn slow_threshold_ns(values_ns: &[u64], deadline_ns: u64) -> u64 {
    let mut v = values_ns.to_vec();
    v.sort_unstable();
    let median = v.get(v.len().saturating_sub(1) / 2).copied().unwrap_or(0);
    (SLOW_MEDIAN_FACTOR * median).max(deadline_ns / SLOW_DEADLINE_DIVISOR)
}

/// Where the slow ticks of `ticks` fell among `intervals` (in time order).
#[must_use]
pub fn slow_ticks(ticks: &[TickSpan], intervals: &[Interval], deadline_ns: u64) -> SlowTicks {
    let values: Vec<u64> = ticks.iter().map(|t| t.value_ns).collect();
    let threshold_ns = slow_threshold_ns(&values, deadline_ns);
    let mut out = SlowTicks {
        threshold_ns,
        ticks: ticks.len() as u64,
        ..SlowTicks::default()
    };
    let (Some(first), Some(last)) = (intervals.first(), intervals.last()) else {
        out.total = ticks
            .iter()
            .filter(|t| t.missed || t.value_ns > threshold_ns)
            .count() as u64;
        out.outside_record = out.total;
        return out;
    };
    for t in ticks {
        if !(t.missed || t.value_ns > threshold_ns) {
            continue;
        }
        out.total += 1;
        if t.start_ns < first.from_ns || t.end_ns > last.to_ns {
            out.outside_record += 1;
            continue;
        }
        // The intervals the span [start, end] overlaps.
        let a = intervals.partition_point(|i| i.to_ns < t.start_ns);
        let b = intervals.partition_point(|i| i.from_ns <= t.end_ns);
        if intervals[a..b.max(a)].iter().any(|i| i.causes.any()) {
            out.in_noisy_intervals += 1;
        } else {
            out.in_quiet_intervals += 1;
        }
    }
    out
}

/// The noise record `samples` over the window of `ticks` (all of it when there are none or
/// `ticks` is None), with the slow ticks when `ticks` is given; `deadline_ns` is the plant's
/// deadline. None when fewer than two samples are in the window.
#[must_use]
pub fn analyse(
    samples: &[Sample],
    ticks: Option<&[TickSpan]>,
    deadline_ns: u64,
) -> Option<NoiseSummary> {
    let span = ticks.filter(|t| !t.is_empty()).map(|t| {
        (
            t.iter().map(|x| x.start_ns).min().unwrap_or(0),
            t.iter().map(|x| x.end_ns).max().unwrap_or(0),
        )
    });
    let s = window(samples, span);
    if s.len() < 2 {
        return None;
    }
    let ivals = intervals(&s);
    let cpus = s.iter().map(|x| x.cpus.len()).max().unwrap_or(0);
    let mut cpu_noise: Vec<CpuNoise> = (0..cpus)
        .map(|c| CpuNoise {
            cpu: c as u32,
            steal_ns: None,
            interrupts: None,
            loop_cpu: false,
        })
        .collect();
    for w in s.windows(2) {
        for (c, n) in cpu_noise.iter_mut().enumerate() {
            let get = |x: &Sample| x.cpus.get(c).copied().unwrap_or_default();
            let (a, b) = (get(&w[0]), get(&w[1]));
            if let Some(d) = delta(a.steal_ns, b.steal_ns) {
                *n.steal_ns.get_or_insert(0) += d;
            }
            if let Some(d) = delta(a.interrupts, b.interrupts) {
                *n.interrupts.get_or_insert(0) += d;
            }
        }
    }
    let mut roles = RoleNoises::default();
    let ds: Vec<Deltas> = s.windows(2).map(|w| deltas(&w[0], &w[1], cpus)).collect();
    for (r, role) in roles.all_mut().into_iter().enumerate() {
        *role = role_noise(&s, r);
        role.foreign_wait_ns = ds
            .iter()
            .filter_map(|d| d.foreign_wait[r])
            .fold(None, |acc, w| Some(acc.unwrap_or(0) + w));
        if r == MONITOR {
            continue;
        }
        for &c in &role.cpus {
            if let Some(n) = cpu_noise.get_mut(c as usize) {
                n.loop_cpu = true;
            }
        }
    }
    let span_ns = s[s.len() - 1].mono_ns - s[0].mono_ns;
    let noisy_ns: u64 = ivals
        .iter()
        .filter(|i| i.causes.any())
        .map(|i| i.to_ns - i.from_ns)
        .sum();
    let count = |f: fn(&Causes) -> bool| ivals.iter().filter(|i| f(&i.causes)).count() as u64;
    let intervals = IntervalCounts {
        total: ivals.len() as u64,
        noisy: count(|c| c.any()),
        noisy_share: noisy_ns as f64 / span_ns.max(1) as f64,
        steal: count(|c| c.steal),
        interrupts: count(|c| c.interrupts),
        involuntary_ctx_switches: count(|c| c.involuntary_switches),
        foreign_wait: count(|c| c.foreign_wait),
    };
    Some(NoiseSummary {
        sample_period_ns: SAMPLE_PERIOD.as_nanos() as u64,
        samples: s.len() as u64,
        span_ns,
        cpus: cpu_noise,
        roles,
        intervals,
        slow_ticks: ticks.map(|t| slow_ticks(t, &ivals, deadline_ns)),
    })
}

/// One pid's first and last reading of a counter.
#[derive(Debug, Clone, Copy, Default)]
struct Span {
    first: Option<u64>,
    last: Option<u64>,
}

impl Span {
    fn add(&mut self, v: Option<u64>) {
        self.first = self.first.or(v);
        self.last = v.or(self.last);
    }
}

/// Role `r` over `s`: its pids, CPUs and, per pid, the last reading less the first, summed.
fn role_noise(s: &[Sample], r: usize) -> RoleNoise {
    let mut out = RoleNoise::default();
    // Per pid: involuntary switches, run-queue wait.
    let mut per_pid: Vec<(u32, Span, Span)> = Vec::new();
    for p in s.iter().filter_map(|x| x.procs[r]) {
        if let Some(c) = p.cpu {
            if !out.cpus.contains(&c) {
                out.cpus.push(c);
            }
        }
        let i = match per_pid.iter().position(|e| e.0 == p.pid) {
            Some(i) => i,
            None => {
                per_pid.push((p.pid, Span::default(), Span::default()));
                per_pid.len() - 1
            }
        };
        per_pid[i].1.add(p.involuntary_switches);
        per_pid[i].2.add(p.wait_ns);
    }
    out.cpus.sort_unstable();
    out.pids = per_pid.iter().map(|e| e.0).collect();
    let sum = |spans: &mut dyn Iterator<Item = Span>| {
        spans
            .filter_map(|x| delta(x.first, x.last))
            .fold(None, |acc: Option<u64>, d| Some(acc.unwrap_or(0) + d))
    };
    out.involuntary_ctx_switches = sum(&mut per_pid.iter().map(|e| e.1));
    out.runqueue_wait_ns = sum(&mut per_pid.iter().map(|e| e.2));
    out
}

/// ms with one decimal, e.g. `0.3ms`.
fn ms(ns: u64) -> String {
    format!("{:.1}ms", ns as f64 * 1e-6)
}

/// A count in short form: `950`, `21.3k`, `1.2M`.
fn short(n: u64) -> String {
    match n {
        0..=9_999 => n.to_string(),
        10_000..=999_999 => format!("{:.1}k", n as f64 / 1e3),
        _ => format!("{:.1}M", n as f64 / 1e6),
    }
}

/// The status line's part, e.g. `noise: steal cpu1 0.3ms, ivcs 21.3k, noisy 4/120`: the
/// steal of each loop CPU that had some (`steal 0` when none had), the loop processes'
/// involuntary context switches, and the noisy intervals, over the samples given (the live
/// status: the last minute).
#[must_use]
pub fn status_part(n: &NoiseSummary) -> String {
    let steal: Vec<String> = n
        .cpus
        .iter()
        .filter(|c| c.loop_cpu && c.steal_ns.is_some_and(|s| s > 0))
        .map(|c| format!("cpu{} {}", c.cpu, ms(c.steal_ns.unwrap_or(0))))
        .collect();
    let steal = if steal.is_empty() {
        "0".to_string()
    } else {
        steal.join(" ")
    };
    let ivcs: Option<u64> = n
        .roles
        .all()
        .iter()
        .filter_map(|r| r.involuntary_ctx_switches)
        .fold(None, |a, v| Some(a.unwrap_or(0) + v));
    format!(
        "noise: steal {steal}, ivcs {}, noisy {}/{}",
        ivcs.map_or("?".to_string(), short),
        n.intervals.noisy,
        n.intervals.total
    )
}

/// The end-of-run report's lines on the noise record (each with its newline).
#[must_use]
pub fn report_lines(n: &NoiseSummary) -> String {
    let opt_ms =
        |v: Option<u64>| v.map_or("?".to_string(), |v| format!("{:.1} ms", v as f64 * 1e-6));
    let opt = |v: Option<u64>| v.map_or("?".to_string(), |v| v.to_string());
    let cpus: Vec<String> = n
        .cpus
        .iter()
        .map(|c| {
            format!(
                "cpu{}{} steal {}, {} interrupts",
                c.cpu,
                if c.loop_cpu { " (loop)" } else { "" },
                opt_ms(c.steal_ns),
                opt(c.interrupts)
            )
        })
        .collect();
    let mut out = format!("  noise           {}\n", cpus.join("; "));
    for (name, r) in ROLES.iter().zip(n.roles.all()) {
        let cpus: Vec<String> = r.cpus.iter().map(u32::to_string).collect();
        let pids: Vec<String> = r.pids.iter().map(u32::to_string).collect();
        out += &format!(
            "    {name:<13} pid {} on cpu {}: {} involuntary switches, run-queue wait {} ({} \
             behind others)\n",
            if pids.is_empty() {
                "?".to_string()
            } else {
                pids.join(",")
            },
            if cpus.is_empty() {
                "?".to_string()
            } else {
                cpus.join(",")
            },
            opt(r.involuntary_ctx_switches),
            opt_ms(r.runqueue_wait_ns),
            opt_ms(r.foreign_wait_ns)
        );
    }
    let i = &n.intervals;
    out += &format!(
        "    intervals     {} of {} ms, {} noisy ({:.1} % of the time): steal {}, interrupts {}, \
         involuntary switches {}, waits behind others {}\n",
        i.total,
        n.sample_period_ns / 1_000_000,
        i.noisy,
        100.0 * i.noisy_share,
        i.steal,
        i.interrupts,
        i.involuntary_ctx_switches,
        i.foreign_wait
    );
    if let Some(t) = n.slow_ticks {
        out += &format!(
            "  slow ticks      {} of {} above {:.1}us or missed: {} in noisy intervals, {} in \
             quiet ones, {} outside the record\n",
            t.total,
            t.ticks,
            t.threshold_ns as f64 / 1e3,
            t.in_noisy_intervals,
            t.in_quiet_intervals,
            t.outside_record
        );
    }
    out
}
