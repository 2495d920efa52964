//! How the fault suite reads a run: bad rows, their clusters, the stalls inside them, the
//! machine's evidence for a stall, and the recovery of |q̃_v|.
//!
//! The rule this module exists for (issue 15): **an excuse needs evidence.** A disturbance of
//! the loop that nobody injected may be blamed on this shared VM only when the run's own noise
//! record ([`support::noise`]) shows the machine withholding the CPU from the process that
//! stalled, for most of the stall; and the harm an excused stall may do is bounded. Everything
//! else fails the test. Every threshold here is the test's own constant, chosen from the paper
//! scenario and measurements on this machine, not read from the code under test.

use crate::support::flag;
use crate::support::noise::{NoiseRecord, Withheld};
use crate::support::{attitude_errors, longest_run, TickRow};

/// |q̃_v| the attitude error must return below and stay below.
pub const QV_LIMIT: f64 = 1e-2;

/// Bad rows closer than this belong to one cluster.
pub const EPISODE_JOIN_TICKS: u64 = 200;

/// Rows before this tick are the start-up transient (tick 0 has no estimate yet).
pub const STARTUP_TICKS: u64 = 100;

/// A stall of fewer bad rows in a row than this is a blip: one or two late samples, which this
/// VM produces without any fault (a wake-up across vCPUs costs ~40 µs, a timer a few hundred
/// µs late now and then, against a 500 µs deadline). Blips are judged by the same evidence
/// one by one, but at their scale the 5 ms record is coarse, so the ones the machine does not
/// explain are counted and bounded ([`MAX_BLIP_ROWS`]) rather than failed one by one. Three
/// in a row is no longer a late sample: it is a process that was not there for 2 ms or more.
pub const BLIP_TICKS: u64 = 3;

/// Rows of blips the machine does not explain that a run may have, at most. Measured: 30–84
/// blip rows per 6 s run beside a one-core CPU hog, every one of them explained; 0–4 rows on
/// a quieter machine, unexplained ones among them rare. A controller that dropped every
/// 100th tick in its own code would leave 60.
pub const MAX_BLIP_ROWS: u64 = 45;

/// The share of a stall the machine must have withheld from the stalled process (run-queue
/// wait plus steal) for the stall to be the machine's. A process descheduled by the guest or
/// the host for the whole stall accrues about all of it; a process that slept, blocked or
/// spun inside the code accrues only the background rate of its CPU (10–50 % here, see the
/// measured lines), so 75 % separates the two with room for the record's 5 ms sampling.
pub const EVIDENCE_SHARE: f64 = 0.75;

/// The worst |q̃_v| an excused stall may cause. The longest stalls this VM has produced
/// unprompted are ~100 ms (a process unscheduled; seen in CI and here); a controller missing
/// for 111 ticks (a SIGKILL and a 0.1 s restart) takes |q̃_v| to 0.52 in the paper scenario. A
/// stall that does more harm than a killed controller is a fault to be found, not noise.
pub const EXCUSED_PEAK_MAX: f64 = 0.6;

/// A CPU froze, when a witness — another role pinned to it — ran less than this share of its
/// usual CPU time over a window of at least [`FROZEN_WINDOW_NS`]. A vCPU the host stopped
/// while it was idle (waiting for a timer) shows no steal, and its sleeping tasks no wait;
/// but then nothing on it runs, the monitor's 2 ms drain timer included (it uses ~3 % of a
/// core), while a process stalled in its own code leaves its CPU-mates running as usual.
pub const FROZEN_SHARE: f64 = 0.2;

/// The shortest window over which a witness's CPU time says anything: the monitor wakes every
/// 2 ms and the record is sampled every 5 ms, so below this a normal witness can read as idle.
pub const FROZEN_WINDOW_NS: u64 = 50_000_000;

/// A plant wake-up later than this starts a catch-up: the plant replays the ticks it owes
/// (at most `catch_up_ticks`) back to back. Five periods, as the monitor judges it; the
/// test's own copy.
pub const PLANT_CATCH_UP_NS: u64 = 5_000_000;

/// The estimate age beyond which the controller drops the feedforward, ticks. The scenario's
/// config sets it (`max_estimate_age_ticks = 20`, the paper config's value); an observer stall
/// shows in the rows only once it exceeds this, so an observer stall's evidence is sought from
/// this many ticks before its first degraded row.
pub const ESTIMATE_AGE_TICKS: u64 = 20;

/// A bad row: the fault shows in it.
#[must_use]
pub fn is_bad(r: &TickRow) -> bool {
    controller_bad(r) || r.flags & flag::DEGRADED != 0
}

/// No torque this tick, or the plant did not have it in time: the controller (or the plant's
/// wait for it) stalled.
fn controller_bad(r: &TickRow) -> bool {
    !r.has_torque() || r.flags & (flag::DEADLINE_MISSED | flag::TORQUE_HELD | flag::FAILSAFE) != 0
}

/// Consecutive bad rows (closer than [`EPISODE_JOIN_TICKS`]) after the start-up transient.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Cluster {
    pub first: u64,
    pub last: u64,
    pub bad_rows: u64,
}

#[must_use]
pub fn clusters(rows: &[TickRow]) -> Vec<Cluster> {
    clusters_split_at(rows, None)
}

/// [`clusters`], but bad rows from tick `split` on never join a cluster that ended before it
/// (a run of bad rows through the split stays one): a fault's own episode starts where the
/// fault could start it, not at bad rows this VM's jitter left shortly before.
#[must_use]
pub fn clusters_split_at(rows: &[TickRow], split: Option<u64>) -> Vec<Cluster> {
    let mut out: Vec<Cluster> = Vec::new();
    for r in rows.iter().filter(|r| r.tick >= STARTUP_TICKS && is_bad(r)) {
        // The cluster ended before the split, this row is past it, and good rows lie between.
        let crosses =
            |c: &Cluster| split.is_some_and(|s| c.last < s && s <= r.tick && c.last + 1 < r.tick);
        match out.last_mut() {
            Some(c) if r.tick <= c.last + EPISODE_JOIN_TICKS && !crosses(c) => {
                c.last = r.tick;
                c.bad_rows += 1;
            }
            _ => out.push(Cluster {
                first: r.tick,
                last: r.tick,
                bad_rows: 1,
            }),
        }
    }
    out
}

/// The bad ticks (ascending) at the start of a new plant run are jitter, not a process that
/// failed to resync: blips only, at most [`BLIP_TICKS`] of them in all, and not tick 0 itself.
#[must_use]
pub fn resynced(bad: &[u64]) -> bool {
    longest_run(bad) < BLIP_TICKS && bad.len() as u64 <= BLIP_TICKS && bad.first() != Some(&0)
}

/// Which process a stall of rows points at.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StallKind {
    /// Rows without a timely torque.
    Controller,
    /// Rows with a torque but no fresh estimate (the feedforward dropped).
    Observer,
}

/// Consecutive bad rows of one kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stall {
    pub kind: StallKind,
    pub first: u64,
    pub last: u64,
}

impl Stall {
    #[must_use]
    pub fn ticks(&self) -> u64 {
        self.last - self.first + 1
    }
}

/// The stalls of the rows `first..=last`: maximal runs of consecutive ticks that are bad the
/// same way.
#[must_use]
pub fn stalls(rows: &[TickRow], first: u64, last: u64) -> Vec<Stall> {
    let mut out: Vec<Stall> = Vec::new();
    for r in rows.iter().filter(|r| (first..=last).contains(&r.tick)) {
        let kind = if controller_bad(r) {
            StallKind::Controller
        } else if r.flags & flag::DEGRADED != 0 {
            StallKind::Observer
        } else {
            continue;
        };
        match out.last_mut() {
            Some(s) if s.kind == kind && s.last + 1 == r.tick => s.last = r.tick,
            _ => out.push(Stall {
                kind,
                first: r.tick,
                last: r.tick,
            }),
        }
    }
    out
}

/// What the run's records say the machine did: the noise record, placed on the plant's ticks
/// by the States' publication times.
pub struct Machine<'a> {
    pub noise: &'a NoiseRecord,
    /// (tick, `state_publish_ns`) of the judged plant run, ascending.
    pub published: &'a [(u64, u64)],
    /// (tick, `tick_lateness_ns`) of the judged plant run.
    pub late: &'a [(u64, u64)],
    pub period_ns: u64,
    /// The CPU each role is pinned to (`runtime.<role>.core`), in the noise record's role order.
    pub cpus: [Option<usize>; 4],
}

/// The verdict on one stall.
#[derive(Debug, Clone, Copy)]
pub struct Verdict {
    pub stall: Stall,
    /// The role judged and what the machine withheld from it.
    pub role: &'static str,
    pub withheld: Withheld,
    /// The CPU time the role's process used in the window, ns: a stalled process that used
    /// most of it was busy in its own code.
    pub run_ns: Option<u64>,
    /// The CPU the role is pinned to froze (its witnesses ran < [`FROZEN_SHARE`] of their
    /// usual time), with the witness that shows it.
    pub frozen: Option<&'static str>,
    /// The machine withheld at least [`EVIDENCE_SHARE`] of the stall, or froze its CPU.
    pub machine: bool,
}

impl std::fmt::Display for Verdict {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{:?} stall {}..={} ({} ticks): {} {}, ran {}{} → {}",
            self.stall.kind,
            self.stall.first,
            self.stall.last,
            self.stall.ticks(),
            self.role,
            self.withheld,
            self.run_ns
                .map_or("?".to_string(), |ns| format!("{:.1} ms", ns as f64 * 1e-6)),
            self.frozen.map_or(String::new(), |w| format!(
                ", its CPU froze (the {w} stopped too)"
            )),
            if self.machine {
                "the machine's"
            } else {
                "NOT the machine's"
            }
        )
    }
}

impl Machine<'_> {
    /// CLOCK_MONOTONIC time of tick `k`'s State: published, or extrapolated from the nearest
    /// earlier publication by whole periods.
    #[must_use]
    pub fn time_of(&self, k: u64) -> Option<u64> {
        let n = self.published.partition_point(|&(t, _)| t <= k);
        if n == 0 {
            let &(t, ns) = self.published.first()?;
            return ns.checked_sub((t - k) * self.period_ns);
        }
        let (t, ns) = self.published[n - 1];
        Some(ns + (k - t) * self.period_ns)
    }

    fn role_index(role: &str) -> usize {
        crate::support::noise::ROLES
            .iter()
            .position(|r| *r == role)
            .expect("a role of the noise record")
    }

    /// What the machine withheld from `role` between two CLOCK_MONOTONIC times.
    #[must_use]
    pub fn withheld(&self, role: &str, from_ns: u64, to_ns: u64) -> Withheld {
        self.noise
            .withheld(role, self.cpus[Self::role_index(role)], from_ns, to_ns)
    }

    /// A role pinned to the same CPU as `role` that shows the CPU froze over the window (it
    /// ran less than [`FROZEN_SHARE`] of its usual share), if any. Windows shorter than
    /// [`FROZEN_WINDOW_NS`] and unpinned roles have no witness.
    #[must_use]
    pub fn frozen_witness(&self, role: &str, from_ns: u64, to_ns: u64) -> Option<&'static str> {
        let cpu = self.cpus[Self::role_index(role)]?;
        if to_ns.saturating_sub(from_ns) < FROZEN_WINDOW_NS {
            return None;
        }
        crate::support::noise::ROLES
            .iter()
            .enumerate()
            .filter(|&(i, w)| *w != role && self.cpus[i] == Some(cpu))
            .find(|&(_, w)| {
                let (Some(share), Some(ran)) = (
                    self.noise.run_share(w),
                    self.noise.run_ns(w, from_ns, to_ns),
                ) else {
                    return false;
                };
                // A witness that barely runs anyway says nothing.
                share >= 0.005 && (ran as f64) < FROZEN_SHARE * share * (to_ns - from_ns) as f64
            })
            .map(|(_, w)| *w)
    }

    /// Whether the machine explains `stall`.
    ///
    /// * A controller stall of n ticks (no timely torque): the controller — or the plant, which
    ///   waits for the torque on the same CPU — was withheld [`EVIDENCE_SHARE`]·n periods
    ///   within the stall (from two periods before it, when the missing torque was due).
    /// * An observer stall of n ticks: the observer was withheld that share of
    ///   n + [`ESTIMATE_AGE_TICKS`] periods (an estimate shows as late only once older than
    ///   that, so the observer had published nothing for that long), within
    ///   [`ESTIMATE_AGE_TICKS`] + 10 ticks before the first degraded row to the last.
    /// * Either way, also when the role's CPU froze ([`Machine::frozen_witness`]).
    /// * An observer stall of at most [`ESTIMATE_AGE_TICKS`] rows, also when it follows a
    ///   plant catch-up (a wake-up later than [`PLANT_CATCH_UP_NS`]) that the machine explains.
    #[must_use]
    pub fn judge(&self, stall: Stall) -> Verdict {
        // An observer stall shows only once the estimate is older than ESTIMATE_AGE_TICKS:
        // n degraded rows are an observer that published nothing for n + that many periods.
        let stalled_ticks = match stall.kind {
            StallKind::Controller => stall.ticks(),
            StallKind::Observer => stall.ticks() + ESTIMATE_AGE_TICKS,
        };
        let need_ns = (EVIDENCE_SHARE * (stalled_ticks * self.period_ns) as f64) as u64;
        let (Some(t_first), Some(t_last)) = (self.time_of(stall.first), self.time_of(stall.last))
        else {
            return Verdict {
                stall,
                role: "none",
                withheld: Withheld::Unknown,
                run_ns: None,
                frozen: None,
                machine: false,
            };
        };
        let candidates: &[&'static str] = match stall.kind {
            StallKind::Controller => &["controller", "plant"],
            StallKind::Observer => &["observer"],
        };
        let lead = match stall.kind {
            StallKind::Controller => 2,
            StallKind::Observer => ESTIMATE_AGE_TICKS + 10,
        };
        let from = t_first.saturating_sub(lead * self.period_ns);
        let to = t_last + self.period_ns;
        // The machine's if it withheld enough from any candidate; otherwise the candidate it
        // withheld the most from, to be printed.
        let verdicts = candidates.iter().map(|&role| {
            let withheld = self.withheld(role, from, to);
            let frozen = self.frozen_witness(role, from, to);
            Verdict {
                stall,
                role,
                withheld,
                run_ns: self.noise.run_ns(role, from, to),
                frozen,
                machine: (matches!(withheld, Withheld::Ns { .. })
                    && withheld.total_ns() >= need_ns)
                    || frozen.is_some(),
            }
        });
        let best = verdicts
            .max_by_key(|v| (v.machine, v.withheld.total_ns()))
            .expect("at least one candidate");
        if best.machine || stall.kind != StallKind::Observer || stall.ticks() > ESTIMATE_AGE_TICKS {
            return best;
        }
        // A short observer stall right after the machine stalled the plant: the plant then
        // replays up to catch_up_ticks ticks back to back, faster than the estimates follow
        // (the monitor leaves such ticks unjudged for that reason). Seen on a quiet machine: a
        // wake-up 6.5 ms late, the plant withheld 7.8 ms, then 8 degraded rows while the
        // observer ran.
        let look_back = stall.first.saturating_sub(ESTIMATE_AGE_TICKS + 10)..=stall.first;
        let catch_up = self.late.iter().find(|&&(k, ns)| {
            look_back.contains(&k)
                && ns > PLANT_CATCH_UP_NS
                && self.explains_plant_lateness(k, ns).0
        });
        match catch_up {
            Some(&(k, ns)) => Verdict {
                role: "plant",
                withheld: self.explains_plant_lateness(k, ns).1,
                machine: true,
                ..best
            },
            None => best,
        }
    }

    /// The verdicts on every stall of `c` that is not a blip. An observer stall that follows a
    /// controller stall within [`ESTIMATE_AGE_TICKS`] + 5 ticks is its consequence (the observer
    /// had no torque to propagate, so its estimate is too old once the torque is back) and
    /// takes its verdict.
    #[must_use]
    pub fn judge_cluster(&self, rows: &[TickRow], c: &Cluster) -> Vec<Verdict> {
        let mut out: Vec<Verdict> = Vec::new();
        let mut last_controller: Option<Verdict> = None;
        for s in stalls(rows, c.first, c.last) {
            let follows = last_controller.filter(|v| {
                s.kind == StallKind::Observer && s.first <= v.stall.last + ESTIMATE_AGE_TICKS + 5
            });
            if s.ticks() < BLIP_TICKS && follows.is_none() {
                continue;
            }
            let v = match follows {
                Some(cause) => Verdict { stall: s, ..cause },
                None => self.judge(s),
            };
            if s.kind == StallKind::Controller {
                last_controller = Some(v);
            }
            out.push(v);
        }
        out
    }

    /// The cluster is the machine's: every stall in it that is not a blip is.
    #[must_use]
    pub fn explains(&self, rows: &[TickRow], c: &Cluster) -> bool {
        self.judge_cluster(rows, c).iter().all(|v| v.machine)
    }

    /// Whether the machine took `stalled_ns` from `role` between two CLOCK_MONOTONIC times:
    /// it withheld [`EVIDENCE_SHARE`] of it, or the role's CPU froze; with what it withheld.
    fn took(&self, role: &str, from_ns: u64, to_ns: u64, stalled_ns: u64) -> (bool, Withheld) {
        let w = self.withheld(role, from_ns, to_ns);
        let need = (EVIDENCE_SHARE * stalled_ns as f64) as u64;
        let frozen = self.frozen_witness(role, from_ns, to_ns).is_some();
        (
            (matches!(w, Withheld::Ns { .. }) && w.total_ns() >= need) || frozen,
            w,
        )
    }

    /// Whether the machine explains a plant wake-up `lateness_ns` late at tick `k`: the plant
    /// (asleep until its tick, so accruing no wait before it was due) was withheld
    /// [`EVIDENCE_SHARE`] of the lateness between the scheduled and the actual wake-up.
    #[must_use]
    pub fn explains_plant_lateness(&self, k: u64, lateness_ns: u64) -> (bool, Withheld) {
        let Some(woke) = self.time_of(k) else {
            return (false, Withheld::Unknown);
        };
        self.took("plant", woke.saturating_sub(lateness_ns), woke, lateness_ns)
    }
}

/// An estimate older than this when the controller used it is stale. Estimate(k) is
/// published about a period before State(k) (the observer works on Torque(k−1) while the plant
/// integrates), so its age is ~1 ms on a quiet machine; 5 ms is five periods. A stale estimate
/// is not a bad row (the controller keeps the feedforward up to `max_estimate_age_ticks`), but
/// during a disturbance pulse it lags the truth, and an observer kept off its CPU for 10–20 ms
/// at a time (seen here beside a CPU hog) takes |q̃_v| over the limit with no bad row at all.
pub const STALE_ESTIMATE_NS: u64 = 5_000_000;

/// Runs of consecutive ticks whose estimate was stale (from `timing.csv`'s `estimate_age_ns`,
/// (tick, ns) ascending), each with its worst (tick, age).
#[must_use]
pub fn stale_estimates(ages: &[(u64, u64)]) -> Vec<(Cluster, (u64, u64))> {
    let mut out: Vec<(Cluster, (u64, u64))> = Vec::new();
    for &(k, age) in ages
        .iter()
        .filter(|(k, a)| *k >= STARTUP_TICKS && *a > STALE_ESTIMATE_NS)
    {
        match out.last_mut() {
            Some((c, worst)) if c.last + 1 == k => {
                c.last = k;
                c.bad_rows += 1;
                if age > worst.1 {
                    *worst = (k, age);
                }
            }
            _ => out.push((
                Cluster {
                    first: k,
                    last: k,
                    bad_rows: 1,
                },
                (k, age),
            )),
        }
    }
    out
}

/// Whether `cause` may have caused an excursion of |q̃_v| that began at tick `first`, after the
/// loop had settled at `settle`: it began after the settling, at the latest 5 ticks after the
/// excursion did, and the excursion began during it or within 50 ticks of its end.
#[must_use]
pub fn may_cause(cause: &Cluster, settle: u64, first: u64) -> bool {
    cause.first >= settle && cause.first <= first + 5 && first <= cause.last + 50
}

impl Machine<'_> {
    /// Whether the machine explains the estimate `age_ns` old that the controller used at tick
    /// `k`: the observer was withheld [`EVIDENCE_SHARE`] of its lag beyond one period, within
    /// the age before State(k).
    #[must_use]
    pub fn explains_stale_estimate(&self, k: u64, age_ns: u64) -> (bool, Withheld) {
        let Some(t) = self.time_of(k) else {
            return (false, Withheld::Unknown);
        };
        let lag_ns = age_ns.saturating_sub(self.period_ns);
        self.took("observer", t.saturating_sub(age_ns), t, lag_ns)
    }
}

/// An excursion of |q̃_v| above [`QV_LIMIT`] after the recovery, with the machine-explained
/// cluster that caused it.
#[derive(Debug, Clone, Copy)]
pub struct Excursion {
    pub first: u64,
    pub last: u64,
    pub peak: f64,
    pub cause: Cluster,
}

/// The recovery: the first tick s ≥ `fresh` with |q̃_v| < [`QV_LIMIT`] (rows without a torque
/// included, their q̃ from the interpolated q_d: [`attitude_errors`]) from which it stays below
/// until the end of the run — except for excursions that `excuse(s, first, last)` attributes to
/// a stall of the machine (it returns the stall) whose harm is bounded: a peak of at most
/// [`EXCUSED_PEAK_MAX`], and back below the limit within `recovery_bound` ticks of the
/// stall's end. Those are returned, to be printed. Any other excursion moves the recovery past
/// it.
#[must_use]
pub fn recovery(
    rows: &[TickRow],
    fresh: u64,
    excuse: &dyn Fn(u64, u64, u64) -> Option<Cluster>,
    recovery_bound: u64,
) -> (Option<u64>, Vec<Excursion>) {
    let qv = attitude_errors(rows);
    let below = |e: f64| e < QV_LIMIT;
    let mut settle: Option<u64> = None;
    let mut excused: Vec<Excursion> = Vec::new();
    let mut i = rows
        .iter()
        .position(|r| r.tick >= fresh)
        .unwrap_or(rows.len());
    while i < rows.len() {
        if below(qv[i]) {
            settle.get_or_insert(rows[i].tick);
            i += 1;
            continue;
        }
        let start = i;
        let mut peak = 0.0_f64;
        while i < rows.len() && !below(qv[i]) {
            peak = peak.max(if qv[i].is_nan() { f64::INFINITY } else { qv[i] });
            i += 1;
        }
        let (first, last) = (rows[start].tick, rows[i - 1].tick);
        let ended = i < rows.len();
        let cause = settle
            .and_then(|s| excuse(s, first, last))
            .filter(|c| peak <= EXCUSED_PEAK_MAX && ended && last <= c.last + recovery_bound);
        match cause {
            Some(cause) => excused.push(Excursion {
                first,
                last,
                peak,
                cause,
            }),
            None => {
                settle = None;
                excused.clear();
            }
        }
    }
    (settle, excused)
}

/// One episode of `summary.json`'s `faults.<role>.episodes`.
#[derive(Debug, Clone, Copy)]
pub struct Episode {
    pub lost: u64,
    pub recovered: Option<u64>,
}

/// Whether the bad rows of `c` are the monitor's episode `e`: lost at the first bad row or,
/// when the data cannot tell (the observer while the controller is gone too: no torque says
/// whether the feedforward is there), when the monitor's liveness reading (every 100 ms) finds
/// the node dead, up to ~150 ticks later; recovered, if at all, by the row after the last.
#[must_use]
pub fn explains(c: &Cluster, e: &Episode) -> bool {
    e.lost + 50 >= c.first
        && e.lost <= c.first + 150
        && e.recovered.is_none_or(|k| k > e.lost && k <= c.last + 51)
}

/// The rules on synthetic rows and synthetic noise records: no IPC, no processes.
#[cfg(test)]
mod tests {
    use super::*;
    use crate::bounds::RECOVERY_BOUND_TICKS;

    /// Which recorded episodes the data explains, on the numbers of the CI run that failed a
    /// monitor freeze for an episode the VM caused: the observer unscheduled from ≈1062, 81 bad
    /// rows 1082..=1162, recorded as lost 1082, recovered 1163.
    #[test]
    fn an_episode_is_explained_only_by_bad_rows_where_it_was_recorded() {
        let c = Cluster {
            first: 1082,
            last: 1162,
            bad_rows: 81,
        };
        let at = |lost, recovered| Episode { lost, recovered };
        assert!(explains(&c, &at(1082, Some(1163))));
        // Found dead by the 100 ms liveness reading, after the first bad row.
        assert!(explains(&c, &at(1200, Some(1210))));
        // Still lost when the run ended.
        assert!(explains(&c, &at(1082, None)));
        // Invented: before the rows went bad, long after, or recovered after they were good again.
        assert!(!explains(&c, &at(1000, Some(1163))));
        assert!(!explains(&c, &at(1300, Some(1310))));
        assert!(!explains(&c, &at(1082, Some(1300))));
        assert!(!explains(&c, &at(1100, Some(1090))));
    }

    /// Row `tick` of a synthetic run: attitude error |q̃_v| = `qv` on axis 1, flagged degraded
    /// (a bad row) or not.
    fn synthetic_row(tick: u64, qv: f64, bad: bool) -> TickRow {
        TickRow {
            line: tick as usize + 2,
            tick,
            segment: 0,
            q: [1.0, 0.0, 0.0, 0.0],
            w: [0.0; 3],
            qd: [1.0, 0.0, 0.0, 0.0],
            qe: [(1.0 - qv * qv).sqrt(), qv, 0.0, 0.0],
            torque: [0.0; 3],
            flags: if bad { flag::DEGRADED } else { 0 },
        }
    }

    /// A fault's episode starts at the split (fault tick − ONSET_EARLY_TICKS), not at jitter's bad
    /// rows shortly before it, which would otherwise join it (closer than EPISODE_JOIN_TICKS).
    #[test]
    fn bad_rows_before_the_fault_do_not_join_its_episode() {
        let rows: Vec<TickRow> = (0..1000)
            .map(|k| synthetic_row(k, 0.0, k == 500 || (610..=650).contains(&k)))
            .collect();
        let span = |c: &[Cluster]| -> Vec<(u64, u64, u64)> {
            c.iter().map(|c| (c.first, c.last, c.bad_rows)).collect()
        };
        assert_eq!(span(&clusters(&rows)), vec![(500, 650, 42)]);
        assert_eq!(
            span(&clusters_split_at(&rows, Some(600))),
            vec![(500, 500, 1), (610, 650, 41)]
        );
        // A split inside an episode does not cut it.
        assert_eq!(
            span(&clusters_split_at(&rows, Some(620))),
            vec![(500, 650, 42)]
        );
        // A cluster that ends right before the split is still apart from bad rows after good ones.
        assert_eq!(
            span(&clusters_split_at(&rows, Some(501))),
            vec![(500, 500, 1), (610, 650, 41)]
        );
    }

    /// The recovery rule on synthetic rows: an excursion that a later, machine-explained cluster
    /// caused is excused when its peak is bounded and it ends in time; any other moves the
    /// recovery past it.
    #[test]
    fn recovery_rule_excuses_only_bounded_excursions_of_explained_stalls() {
        let row = synthetic_row;
        // Fault episode 100..=199 (error 0.5), recovered below 1e-2 from 300; a separate cluster
        // 600..=640 drives the error to `peak` over 610..=800.
        let rows = |peak: f64| -> Vec<TickRow> {
            (0..1200)
                .map(|k| match k {
                    100..=199 => row(k, 0.5, true),
                    200..=299 => row(k, 0.05, false),
                    600..=640 => row(k, if k >= 610 { peak } else { 1e-3 }, true),
                    641..=800 => row(k, peak, false),
                    _ => row(k, 1e-3, false),
                })
                .collect()
        };
        let moderate = rows(0.05);
        let found = clusters(&moderate);
        assert_eq!(found.len(), 2, "{found:?}");
        let machines = [found[1]];
        let by_machine = |s: u64, first: u64, _last: u64| {
            machines.iter().find(|c| may_cause(c, s, first)).copied()
        };
        let nothing = |_: u64, _: u64, _: u64| None;
        let (settle, excused) = recovery(&moderate, 200, &by_machine, RECOVERY_BOUND_TICKS);
        assert_eq!(settle, Some(300));
        assert_eq!(excused.len(), 1);
        assert_eq!((excused[0].first, excused[0].last), (610, 800));
        // Not the machine's: the excursion counts.
        let (settle, excused) = recovery(&moderate, 200, &nothing, RECOVERY_BOUND_TICKS);
        assert_eq!(settle, Some(801));
        assert!(excused.is_empty());
        // The machine's, but worse than the bound on an excused peak.
        let severe = rows(EXCUSED_PEAK_MAX * 1.01);
        let (settle, _) = recovery(&severe, 200, &by_machine, RECOVERY_BOUND_TICKS);
        assert_eq!(settle, Some(801));
        // The machine's, but the error stayed up longer than a recovery may take.
        let (settle, _) = recovery(&moderate, 200, &by_machine, 100);
        assert_eq!(settle, Some(801));
    }

    /// The evidence rule on a synthetic noise record: a 40-tick controller stall is the machine's
    /// only when the controller (or the plant beside it) was withheld ≥ 75 % of it, never when the
    /// process changed (a restart); an observer stall is sought from the estimate-age threshold
    /// before it; a controller stall's degraded tail takes the controller stall's verdict.
    #[test]
    fn a_stall_is_the_machines_only_when_the_noise_record_shows_it() {
        use crate::support::noise::{ProcSample, Sample};
        let ms = 1_000_000u64;
        // Ticks 0..2000, State k published at 1 s + k ms.
        let published: Vec<(u64, u64)> = (0..2000).map(|k| (k, 1_000 * ms + k * ms)).collect();
        // Samples every 5 ms; `wait(role, t)` is the run-queue wait so far of each role.
        let record = |wait: &dyn Fn(usize, u64) -> u64, pid_of: &dyn Fn(usize, u64) -> i32| {
            let samples = (0..700)
                .map(|i| {
                    let t = 995 * ms + i * 5 * ms;
                    Sample {
                        mono_ns: t,
                        steal_ns: vec![0, 0],
                        procs: [0, 1, 2, 3].map(|r| {
                            Some(ProcSample {
                                pid: pid_of(r, t),
                                run_ns: 0,
                                wait_ns: wait(r, t),
                            })
                        }),
                    }
                })
                .collect();
            NoiseRecord { samples }
        };
        // The controller (role 1) is kept off the CPU for `withheld` ms from tick 1000 on.
        let stalled = |withheld: u64| {
            move |r: usize, t: u64| -> u64 {
                let start = 2_000 * ms;
                if r == 1 && t > start {
                    (t - start).min(withheld * ms)
                } else {
                    0
                }
            }
        };
        let same_pid = |r: usize, _t: u64| r as i32 + 100;
        let rows: Vec<TickRow> = (0..2000)
            .map(|k| {
                let mut r = synthetic_row(k, 1e-3, false);
                if (1000..1040).contains(&k) {
                    r.torque = [f64::NAN; 3];
                }
                if (1040..1060).contains(&k) || (1500..1530).contains(&k) {
                    r.flags = flag::DEGRADED;
                }
                r
            })
            .collect();
        let found = clusters(&rows);
        assert_eq!(found.len(), 2, "{found:?}");
        let judge_with = |noise: &NoiseRecord| -> (bool, bool) {
            let machine = Machine {
                noise,
                published: &published,
                late: &[],
                period_ns: ms,
                cpus: [Some(0), Some(0), Some(1), Some(1)],
            };
            (
                machine.explains(&rows, &found[0]),
                machine.explains(&rows, &found[1]),
            )
        };
        // Withheld 40 ms of the 40 ms stall: the machine's; its degraded tail too. The observer
        // stall at 1500 had nothing withheld: not the machine's.
        assert_eq!(judge_with(&record(&stalled(40), &same_pid)), (true, false));
        // Withheld 20 of 40 ms: a process that mostly slept on its own.
        assert_eq!(judge_with(&record(&stalled(20), &same_pid)), (false, false));
        // Withheld all of it, but the controller's pid changed inside: a restart.
        let restarted = |r: usize, t: u64| {
            if r == 1 && t > 2_020 * ms {
                999
            } else {
                r as i32 + 100
            }
        };
        assert_eq!(
            judge_with(&record(&stalled(40), &restarted)),
            (false, false)
        );
        // The observer (role 2) withheld 50 ms from 20 ticks before its first degraded row: the
        // 30 degraded rows and the 20 ticks its estimate took to grow stale.
        let observer = |r: usize, t: u64| -> u64 {
            let start = 2_480 * ms;
            if r == 2 && t > start {
                (t - start).min(50 * ms)
            } else {
                0
            }
        };
        assert_eq!(judge_with(&record(&observer, &same_pid)), (false, true));
    }

    /// The noise record's parsers fail closed: a reading that cannot be parsed is an error, never
    /// "no wait" or "no steal".
    #[test]
    fn noise_record_parsers_read_proc_and_refuse_garbage() {
        use crate::support::noise::{parse_schedstat, parse_steal_ns};
        assert_eq!(parse_schedstat("123 456 7\n"), Some((123, 456)));
        assert_eq!(parse_schedstat("123 x 7"), None);
        assert_eq!(parse_schedstat(""), None);
        let stat =
            "cpu  1 2 3 4 5 6 7 8 0 0\ncpu0 1 0 1 4 0 0 0 3 0 0\ncpu1 1 0 1 4 0 0 0 5 0 0\nintr 9\n";
        assert_eq!(
            parse_steal_ns(stat, 100),
            Some(vec![30_000_000, 50_000_000])
        );
        assert_eq!(parse_steal_ns("cpu0 1 2 3\n", 100), None);
        assert_eq!(parse_steal_ns("intr 9\n", 100), None);
    }

    /// Stale estimates: runs of ticks whose estimate was older than 5 ms, each with its worst; one
    /// is the machine's only when the observer was kept off its CPU for most of its lag.
    #[test]
    fn a_stale_estimate_is_the_machines_only_when_the_observer_was_withheld() {
        use crate::support::noise::{ProcSample, Sample};
        let ms = 1_000_000u64;
        let ages: Vec<(u64, u64)> = (0..2000)
            .map(|k| {
                let age = match k {
                    50..=60 => 9 * ms, // the start-up transient: ignored
                    1000..=1004 => (6 + k - 1000) * ms,
                    1010 => 12 * ms,
                    _ => ms,
                };
                (k, age)
            })
            .collect();
        let runs = stale_estimates(&ages);
        let spans: Vec<(u64, u64, (u64, u64))> =
            runs.iter().map(|(c, w)| (c.first, c.last, *w)).collect();
        assert_eq!(
            spans,
            vec![(1000, 1004, (1004, 10 * ms)), (1010, 1010, (1010, 12 * ms))]
        );
        let published: Vec<(u64, u64)> = (0..2000).map(|k| (k, 1_000 * ms + k * ms)).collect();
        // The observer (role 2) waits `share` of the time from 1.99 s on.
        let record = |share: f64| NoiseRecord {
            samples: (0..700)
                .map(|i| {
                    let t = 995 * ms + i * 5 * ms;
                    let wait = (t.saturating_sub(1_990 * ms) as f64 * share) as u64;
                    Sample {
                        mono_ns: t,
                        steal_ns: vec![0, 0],
                        procs: [0, 1, 2, 3].map(|r| {
                            Some(ProcSample {
                                pid: r + 100,
                                run_ns: 0,
                                wait_ns: if r == 2 { wait } else { 0 },
                            })
                        }),
                    }
                })
                .collect(),
        };
        let verdict = |noise: &NoiseRecord, k: u64, age: u64| {
            Machine {
                noise,
                published: &published,
                late: &[],
                period_ns: ms,
                cpus: [Some(0), Some(0), Some(1), Some(1)],
            }
            .explains_stale_estimate(k, age)
            .0
        };
        // Kept off its CPU the whole time: the 12 ms estimate at 1010 is the machine's.
        assert!(verdict(&record(1.0), 1010, 12 * ms));
        // Waiting a third of the time (a busy CPU, but the observer slept on its own mostly): not.
        assert!(!verdict(&record(0.33), 1010, 12 * ms));
    }

    /// A CPU that froze: the observer's 100-tick stall with no wait and no steal is the machine's
    /// when the monitor, pinned beside it, stopped running too — and not when the monitor went on
    /// as usual (an observer stalled in its own code).
    #[test]
    fn a_frozen_cpu_is_shown_by_the_processes_beside_the_stalled_one() {
        use crate::support::noise::{ProcSample, Sample};
        let ms = 1_000_000u64;
        let published: Vec<(u64, u64)> = (0..3000).map(|k| (k, 1_000 * ms + k * ms)).collect();
        // The monitor (role 3) runs 3 % of the time; with `frozen`, not at all from 2.47 to 2.60 s.
        let record = |frozen: bool| NoiseRecord {
            samples: (0..900)
                .map(|i| {
                    let t = 995 * ms + i * 5 * ms;
                    let stopped = if frozen {
                        t.clamp(2_470 * ms, 2_600 * ms) - 2_470 * ms
                    } else {
                        0
                    };
                    let monitor_run = ((t - stopped) as f64 * 0.03) as u64;
                    Sample {
                        mono_ns: t,
                        steal_ns: vec![0, 0],
                        procs: [0, 1, 2, 3].map(|r| {
                            Some(ProcSample {
                                pid: r + 100,
                                run_ns: if r == 3 { monitor_run } else { 0 },
                                wait_ns: 0,
                            })
                        }),
                    }
                })
                .collect(),
        };
        let rows: Vec<TickRow> = (0..3000)
            .map(|k| synthetic_row(k, 1e-3, (1500..1600).contains(&k)))
            .collect();
        let found = clusters(&rows);
        assert_eq!(found.len(), 1, "{found:?}");
        let explained = |noise: &NoiseRecord| {
            Machine {
                noise,
                published: &published,
                late: &[],
                period_ns: ms,
                cpus: [Some(0), Some(0), Some(1), Some(1)],
            }
            .explains(&rows, &found[0])
        };
        assert!(explained(&record(true)));
        assert!(!explained(&record(false)));
    }

    /// A short observer stall right after a plant catch-up is the machine's when the machine
    /// explains the plant's late wake-up (the case CI showed: 6.5 ms late, 8 degraded rows),
    /// and not without that wake-up.
    #[test]
    fn a_short_observer_stall_after_an_explained_plant_catch_up_is_the_machines() {
        use crate::support::noise::{ProcSample, Sample};
        let ms = 1_000_000u64;
        let published: Vec<(u64, u64)> = (0..2000).map(|k| (k, 1_000 * ms + k * ms)).collect();
        // The plant (role 0) is kept waiting 8 ms before tick 1310 (published at 2.310 s).
        let noise = NoiseRecord {
            samples: (0..700)
                .map(|i| {
                    let t = 995 * ms + i * 5 * ms;
                    let plant_wait = t.clamp(2_302 * ms, 2_310 * ms) - 2_302 * ms;
                    Sample {
                        mono_ns: t,
                        steal_ns: vec![0, 0],
                        procs: [0, 1, 2, 3].map(|r| {
                            Some(ProcSample {
                                pid: r + 100,
                                run_ns: 0,
                                wait_ns: if r == 0 { plant_wait } else { 0 },
                            })
                        }),
                    }
                })
                .collect(),
        };
        let rows: Vec<TickRow> = (0..2000)
            .map(|k| synthetic_row(k, 1e-3, (1313..=1320).contains(&k)))
            .collect();
        let found = clusters(&rows);
        assert_eq!(found.len(), 1, "{found:?}");
        let explained = |late: &[(u64, u64)]| {
            Machine {
                noise: &noise,
                published: &published,
                late,
                period_ns: ms,
                cpus: [Some(0), Some(0), Some(1), Some(1)],
            }
            .explains(&rows, &found[0])
        };
        assert!(explained(&[(1310, 6_500_000)]));
        assert!(!explained(&[]));
    }
}
