//! The live monitor's bookkeeping, independent of IPC and clocks: [`Recorder`] takes the
//! `State`, `Torque` and `Estimate` samples in the order they arrive and turns them into one
//! [`LiveRow`] per tick, strictly in tick order, plus the latency histograms and the summary.
//!
//! How a tick is joined:
//! * every sample first passes a [`TickGate`] of its stream (NaN/Inf, older epoch, duplicate or
//!   out-of-order tick: rejected, counted, never recorded);
//! * `State(k)` waits for `Torque(k)` of the same epoch and for `State(k+1)` (which carries the
//!   loop latency of tick k), or is the last tick of the run (`END_OF_RUN`);
//! * a `State(k)` whose torque has not come once `State(k + join_window)` arrived (the plant moved
//!   on) is written without torque: NaN controller columns, counted in `ticks_without_torque`,
//!   neither a bound violation nor part of the ISE;
//! * a newer epoch (the plant restarted) first finishes every row of the old one, then continues
//!   with the new epoch's ticks (restarting from 0), counted in `plant_restarts`.
//!
//! Rows are decided in [`Recorder::poll`], to be called after each complete drain of the three
//! queues in the order State, Torque, Estimate: a Torque the plant used was published before the
//! next State and an Estimate the controller used before its Torque, so everything a row needs
//! is in hand when the row is written.

use std::collections::{BTreeMap, VecDeque};
use std::io::{self, Write};

use adrc_common::config::{Config, Law, Mode};
use adrc_common::flags;
use adrc_common::gate::{Rejection, TickGate, Verdict};
use adrc_common::sample::{Estimate, State, Torque};

use crate::faults::{FaultDetector, FaultEvent, Faults, Process, RowObs, RunCounters};
use crate::handover::{self, Handover};
use crate::latency::LatencyHistogram;
use crate::record::TickRecord;
use crate::summary::{LatencyNs, RejectedBy, Summary, SummaryBuilder, TimingNs};

/// `timing.csv` in a run directory.
pub const TIMING_FILE: &str = "timing.csv";

/// The columns of `timing.csv` (CLOCK_MONOTONIC time stamps and durations, ns; empty when
/// unknown).
pub const TIMING_HEADER: &str = "tick,state_publish_ns,controller_receive_ns,compute_ns,\
torque_publish_ns,plant_receive_ns,loop_latency_ns,state_hop_ns,torque_hop_ns,estimate_age_ns,\
tick_lateness_ns";

/// Ticks a `State` waits for its `Torque` after the plant moved on (default of
/// [`Recorder::with_join_window`]): a torque the plant used always arrives before the next State,
/// so this only catches late answers.
pub const DEFAULT_JOIN_WINDOW_TICKS: u64 = 3;

/// Torques waiting for their State, at most (a bound on memory if States stop coming).
const MAX_PENDING_TORQUES: usize = 1 << 16;
/// Estimate time stamps kept for the estimate-age look-up.
const MAX_ESTIMATES: usize = 4096;

/// One tick's time stamps and durations, ns (`None`: unknown).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct TimingRow {
    /// k.
    pub tick: u64,
    /// When the plant published `State(k)`.
    pub state_publish_ns: u64,
    /// When the controller received `State(k)`.
    pub controller_receive_ns: Option<u64>,
    /// The controller's compute time for tick k.
    pub compute_ns: Option<u64>,
    /// When the controller published `Torque(k)`.
    pub torque_publish_ns: Option<u64>,
    /// When the plant received `Torque(k)` (state publish + loop latency).
    pub plant_receive_ns: Option<u64>,
    /// `State(k)` published → `Torque(k)` received by the plant (from `State(k+1)`).
    pub loop_latency_ns: Option<u64>,
    /// `State(k)` published → received by the controller.
    pub state_hop_ns: Option<u64>,
    /// `Torque(k)` published → received by the plant.
    pub torque_hop_ns: Option<u64>,
    /// Age of the estimate used at tick k when the controller received `State(k)`.
    pub estimate_age_ns: Option<u64>,
    /// How late the plant woke for tick k.
    pub tick_lateness_ns: u64,
}

impl TimingRow {
    /// Writes the row as one CSV line (with the newline).
    pub fn write_csv<W: Write>(&self, w: &mut W) -> io::Result<()> {
        let opt = |v: Option<u64>| v.map(|v| v.to_string()).unwrap_or_default();
        writeln!(
            w,
            "{},{},{},{},{},{},{},{},{},{},{}",
            self.tick,
            self.state_publish_ns,
            opt(self.controller_receive_ns),
            opt(self.compute_ns),
            opt(self.torque_publish_ns),
            opt(self.plant_receive_ns),
            opt(self.loop_latency_ns),
            opt(self.state_hop_ns),
            opt(self.torque_hop_ns),
            opt(self.estimate_age_ns),
            self.tick_lateness_ns
        )
    }

    /// Reads back one line written by [`TimingRow::write_csv`]; `None` if it is not one.
    #[must_use]
    pub fn parse_csv(line: &str) -> Option<TimingRow> {
        let cols: Vec<&str> = line.split(',').collect();
        if cols.len() != 11 {
            return None;
        }
        let opt = |i: usize| -> Option<Option<u64>> {
            match cols[i] {
                "" => Some(None),
                v => v.parse().ok().map(Some),
            }
        };
        Some(TimingRow {
            tick: cols[0].parse().ok()?,
            state_publish_ns: cols[1].parse().ok()?,
            controller_receive_ns: opt(2)?,
            compute_ns: opt(3)?,
            torque_publish_ns: opt(4)?,
            plant_receive_ns: opt(5)?,
            loop_latency_ns: opt(6)?,
            state_hop_ns: opt(7)?,
            torque_hop_ns: opt(8)?,
            estimate_age_ns: opt(9)?,
            tick_lateness_ns: cols[10].parse().ok()?,
        })
    }
}

/// µs with one decimal, e.g. `12.3us`.
fn us(ns: u64) -> String {
    format!("{:.1}us", ns as f64 / 1e3)
}

fn percentiles(l: Option<LatencyNs>) -> String {
    l.map_or("-".to_string(), |l| {
        format!(
            "p50 {} p99 {} p99.9 {} max {}",
            us(l.p50),
            us(l.p99),
            us(l.p999),
            us(l.max)
        )
    })
}

/// The monitor's one-line live status, e.g. `t=3.0s tick=3000 rate=1000/s loop p50=12.3us
/// p99=40.1us max=210.0us misses=0 violations=0 rejected=0 lost=0 alive: plant controller
/// observer`; `alive` lists the live processes. While processes are lost it ends with e.g.
/// `LOST: controller since tick 3000`.
#[must_use]
pub fn status_line(rec: &Recorder, rows_per_s: f64, alive: &str) -> String {
    let s = rec.summary();
    let tick = rec
        .last_written()
        .map_or("-".to_string(), |(_, k)| k.to_string());
    let lat = s.latency_ns.map_or("loop -".to_string(), |l| {
        format!("loop p50={} p99={} max={}", us(l.p50), us(l.p99), us(l.max))
    });
    let applied = s.applied_torque_violations.unwrap_or(0);
    let applied = if applied > 0 {
        format!(" applied-violations={applied}")
    } else {
        String::new()
    };
    let t = rec.last_t_s();
    let t = if t.is_finite() {
        format!("{t:.1}s")
    } else {
        "-".to_string()
    };
    let lost: Vec<String> = rec
        .faults()
        .lost()
        .iter()
        .map(|(role, k)| format!("{role} since tick {k}"))
        .collect();
    let lost = if lost.is_empty() {
        String::new()
    } else {
        format!(" LOST: {}", lost.join(", "))
    };
    format!(
        "t={t} tick={tick} rate={rows_per_s:.0}/s {lat} misses={} violations={}{applied} \
         rejected={} lost={} alive: {alive}{lost}",
        s.deadline_misses,
        s.torque_bound_violations,
        s.rejected_samples,
        s.lost_ticks.unwrap_or(0),
    )
}

/// The end-of-run report's lines on faults: one per process that was lost, e.g.
/// `  controller lost 1x: ticks 3000-3412 (silent)`; empty when none was.
fn fault_lines(faults: &Faults) -> String {
    let mut out = String::new();
    for role in Process::ALL {
        let f = faults.role(role);
        if f.episodes.is_empty() {
            continue;
        }
        let episodes: Vec<String> = f
            .episodes
            .iter()
            .map(|e| {
                let end = e
                    .recovered_tick
                    .map_or("not recovered".to_string(), |k| k.to_string());
                format!("ticks {}-{end} ({})", e.lost_tick, e.how.name())
            })
            .collect();
        out += &format!(
            "  {:<15} lost {}x, recovered {}x, restarted {}x: {}\n",
            role.name(),
            f.episodes.len(),
            f.recoveries,
            f.restarts,
            episodes.join(", ")
        );
    }
    out
}

/// The end-of-run report printed to stdout, one item a line.
#[must_use]
pub fn report(s: &Summary) -> String {
    let opt = |v: Option<u64>| v.unwrap_or(0);
    let (w, m, l) = (s.ise_omega_e, s.max_abs_torque_nm, s.torque_limit_nm);
    let mut out = format!(
        "law {}: {} ticks recorded ({} mode)\n",
        s.law,
        s.ticks,
        s.mode.as_deref().unwrap_or("?")
    );
    out += &format!("  ISE beta        {:.6e} rad^2 s\n", s.ise_beta);
    out += &format!(
        "  ISE omega_e     {:.6e} {:.6e} {:.6e} rad^2/s\n",
        w[0], w[1], w[2]
    );
    if let Some(q) = s.qv_norm_at_0_5s {
        out += &format!("  |qe_v|(0.5 s)   {q:.4e}\n");
    }
    out += &format!("  |qe_v| final    {:.4e}\n", s.qv_norm_final);
    out += &format!(
        "  max |torque|    {:.4e} {:.4e} {:.4e} N m (limit {:.1e} {:.1e} {:.1e})\n",
        m[0], m[1], m[2], l[0], l[1], l[2]
    );
    out += &format!(
        "  torque bound violations {} (applied: {})\n",
        s.torque_bound_violations,
        opt(s.applied_torque_violations)
    );
    out += &format!("  loop latency    {}\n", percentiles(s.latency_ns));
    out += &format!(
        "  deadline misses {}, failsafe ticks {}, degraded ticks {}, without torque {}, \
         lost {}, rejected {}, plant restarts {}, schedule slips {}\n",
        s.deadline_misses,
        s.failsafe_ticks,
        s.degraded_ticks,
        opt(s.ticks_without_torque),
        opt(s.lost_ticks),
        s.rejected_samples,
        opt(s.plant_restarts),
        opt(s.schedule_slips)
    );
    if let Some(r) = s.tick_rate_hz {
        out += &format!("  tick rate       {r:.0} /s\n");
    }
    if let Some(f) = &s.faults {
        out += &fault_lines(f);
    }
    out
}

/// One tick as the monitor writes it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LiveRow {
    /// The plant epoch of the tick.
    pub epoch: u64,
    /// The `ticks.csv` row (NaN controller columns when `has_torque` is false).
    pub record: TickRecord,
    /// The `timing.csv` row.
    pub timing: TimingRow,
    /// False when `Torque(k)` never came.
    pub has_torque: bool,
}

/// The monitor's latency histograms, ns.
#[derive(Debug, Clone, Default)]
pub struct Histograms {
    /// Loop latency: `State(k)` published → `Torque(k)` received by the plant.
    pub loop_latency: LatencyHistogram,
    /// `State(k)` published → received by the controller.
    pub state_hop: LatencyHistogram,
    /// `Torque(k)` published → received by the plant.
    pub torque_hop: LatencyHistogram,
    /// The controller's compute time.
    pub controller_compute: LatencyHistogram,
    /// The observer's compute time.
    pub observer_compute: LatencyHistogram,
    /// Age of the estimate used, when the controller received the State.
    pub estimate_age: LatencyHistogram,
    /// How late the plant woke for its ticks.
    pub tick_lateness: LatencyHistogram,
}

impl Histograms {
    /// Records the timings of one row of `timing.csv`. (The loop latency is not among them:
    /// it is recorded from the State that carries it, `State(k+1)`.)
    pub fn record_row(&mut self, t: &TimingRow) {
        self.tick_lateness.record(t.tick_lateness_ns);
        for (hist, v) in [
            (&mut self.state_hop, t.state_hop_ns),
            (&mut self.torque_hop, t.torque_hop_ns),
            (&mut self.controller_compute, t.compute_ns),
            (&mut self.estimate_age, t.estimate_age_ns),
        ] {
            if let Some(v) = v {
                hist.record(v);
            }
        }
    }

    /// Each histogram with the name of its file in a run directory.
    #[must_use]
    pub fn files(&self) -> [(&'static str, &LatencyHistogram); 7] {
        [
            ("loop_latency.hgrm", &self.loop_latency),
            ("state_hop.hgrm", &self.state_hop),
            ("torque_hop.hgrm", &self.torque_hop),
            ("compute.hgrm", &self.controller_compute),
            ("observer_compute.hgrm", &self.observer_compute),
            ("estimate_age.hgrm", &self.estimate_age),
            ("tick_lateness.hgrm", &self.tick_lateness),
        ]
    }
}

/// A publisher's cumulative counter, summed over its restarts (a drop means it restarted).
#[derive(Debug, Clone, Copy, Default)]
struct Cumulative {
    base: u64,
    latest: u64,
}

impl Cumulative {
    fn update(&mut self, value: u32) {
        let v = u64::from(value);
        if v < self.latest {
            self.base += self.latest;
        }
        self.latest = v;
    }

    fn total(self) -> u64 {
        self.base + self.latest
    }
}

/// The row of a tick whose `Torque` never came: the State's columns, ω_d from the reference
/// (it depends on t only), NaN where the controller's values belong.
#[must_use]
pub fn record_without_torque(config: &Config, state: &State) -> TickRecord {
    let nan3 = [f64::NAN; 3];
    TickRecord {
        tick: state.header.tick,
        t_s: state.t_s,
        q: state.q,
        omega_rad_s: state.omega_rad_s,
        q_d: [f64::NAN; 4],
        omega_d_rad_s: config.reference.omega_d(state.t_s),
        q_err: [f64::NAN; 4],
        omega_e_rad_s: nan3,
        torque_nm: nan3,
        zeta_hat_nm: nan3,
        disturbance_nm: state.disturbance_nm,
        flags: state.header.flags & !flags::END_OF_RUN,
        zeta_nm: nan3,
    }
}

/// The samples of one drain of the three queues, in the order they were read (see
/// [`Recorder::on_drain`]); kept between drains to reuse its buffers.
#[derive(Debug, Clone, Default)]
pub struct Drain {
    /// States read.
    pub states: Vec<State>,
    /// Torques read.
    pub torques: Vec<Torque>,
    /// Estimates read.
    pub estimates: Vec<Estimate>,
}

/// Joins the three streams into rows, checks them and accumulates the run's summary.
#[derive(Debug, Clone)]
pub struct Recorder {
    config: Config,
    join_window: u64,
    summary: SummaryBuilder,
    law_known: bool,
    hist: Histograms,

    state_gate: TickGate,
    torque_gate: TickGate,
    estimate_gate: TickGate,
    /// Rejections decided here rather than by a gate (samples of an epoch already finished),
    /// and those of the monitors before this one ([`Recorder::take_over`]).
    extra_rejected: u64,
    plant_rejected: Cumulative,
    controller_rejected: Cumulative,
    observer_rejected: Cumulative,

    /// The plant epoch being recorded.
    epoch: Option<u64>,
    /// Accepted States of `epoch` not written yet, in tick order.
    pending: VecDeque<State>,
    /// Newest State tick of `epoch`.
    newest_tick: Option<u64>,
    torques: BTreeMap<(u64, u64), Torque>,
    /// (epoch, tick) → publish_ns of the Estimates.
    estimates: BTreeMap<(u64, u64), u64>,
    ready: Vec<LiveRow>,
    last_written: Option<(u64, u64)>,
    last_t_s: f64,
    rows: u64,

    lost_ticks: u64,
    plant_restarts: u64,
    /// The last tick of the monitor this one continues, until the first State
    /// ([`Recorder::resume_after`]).
    resumed_after: Option<u64>,
    unmatched_torques: u64,
    states_accepted: u64,
    first_state_ns: Option<u64>,
    last_state_ns: u64,
    end_of_run_seen: bool,
    end_of_run_written: bool,
    faults: FaultDetector,
}

impl Recorder {
    /// A recorder for a run of `config` (the law is taken from the first Torque, falling back
    /// to `config.controller.law`).
    #[must_use]
    pub fn new(config: &Config) -> Recorder {
        Recorder {
            config: config.clone(),
            join_window: DEFAULT_JOIN_WINDOW_TICKS,
            summary: SummaryBuilder::new(config, config.controller.law),
            law_known: false,
            hist: Histograms::default(),
            state_gate: TickGate::new(),
            torque_gate: TickGate::new(),
            estimate_gate: TickGate::new(),
            extra_rejected: 0,
            plant_rejected: Cumulative::default(),
            controller_rejected: Cumulative::default(),
            observer_rejected: Cumulative::default(),
            epoch: None,
            pending: VecDeque::new(),
            newest_tick: None,
            torques: BTreeMap::new(),
            estimates: BTreeMap::new(),
            ready: Vec::new(),
            last_written: None,
            last_t_s: f64::NAN,
            rows: 0,
            lost_ticks: 0,
            plant_restarts: 0,
            resumed_after: None,
            unmatched_torques: 0,
            states_accepted: 0,
            first_state_ns: None,
            last_state_ns: 0,
            end_of_run_seen: false,
            end_of_run_written: false,
            faults: FaultDetector::new(config),
        }
    }

    /// Sets how many ticks a State waits for its Torque after the plant moved on (at least 1).
    #[must_use]
    pub fn with_join_window(mut self, ticks: u64) -> Recorder {
        self.join_window = ticks.max(1);
        self
    }

    /// Takes one `State`.
    pub fn on_state(&mut self, s: State) -> Verdict {
        let h = s.header;
        let verdict = self.state_gate.admit(h.epoch, h.tick, s.is_finite());
        match verdict {
            Verdict::Reject(_) => return verdict,
            Verdict::NewEpoch => {
                if let Some(last) = self.resumed_after.take().filter(|_| self.epoch.is_none()) {
                    // The ticks between an earlier monitor's last tick and this monitor's
                    // first: lost while no monitor ran (a lower tick: the plant restarted).
                    if h.tick > last {
                        self.lost_ticks += h.tick - last - 1;
                    } else {
                        self.plant_restarts += 1;
                        self.lost_ticks += h.tick;
                    }
                }
                if self.epoch.is_some() {
                    // The plant restarted: finish the old epoch's rows, then start over.
                    self.finish_epoch();
                    self.plant_restarts += 1;
                    self.lost_ticks += h.tick;
                }
                self.epoch = Some(h.epoch);
                self.newest_tick = None;
                self.torques.retain(|&(e, _), _| e >= h.epoch);
                self.estimates.retain(|&(e, _), _| e >= h.epoch);
            }
            Verdict::Accept => {}
        }
        if let Some(n) = self.newest_tick {
            self.lost_ticks += h.tick - n - 1;
        }
        self.newest_tick = Some(h.tick);
        self.plant_rejected.update(h.rejected_samples);
        self.states_accepted += 1;
        self.first_state_ns.get_or_insert(h.publish_ns);
        self.last_state_ns = h.publish_ns;
        // State(k+1) carries tick k's loop latency (0 when the plant missed Torque(k)).
        if h.tick > 0 && s.prev_loop_latency_ns > 0 {
            self.hist.loop_latency.record(s.prev_loop_latency_ns);
        }
        self.end_of_run_seen |= h.flags & flags::END_OF_RUN != 0;
        self.faults.on_state(&s);
        self.pending.push_back(s);
        verdict
    }

    /// Takes one `Torque`.
    pub fn on_torque(&mut self, t: Torque) -> Verdict {
        let h = t.header;
        let verdict = self.torque_gate.admit(h.epoch, h.tick, t.is_finite());
        if let Verdict::Reject(_) = verdict {
            return verdict;
        }
        self.controller_rejected.update(h.rejected_samples);
        if !self.law_known {
            self.law_known = true;
            if let Some(law) = Law::from_id(t.law) {
                self.summary.set_law(law);
            }
        }
        if self.epoch.is_some_and(|e| h.epoch < e) {
            // Answers a State of a plant run already finished.
            self.extra_rejected += 1;
            return Verdict::Reject(Rejection::StaleEpoch);
        }
        let written = self
            .last_written
            .is_some_and(|(e, k)| e == h.epoch && h.tick <= k);
        let state_lost = Some(h.epoch) == self.epoch
            && self
                .pending
                .front()
                .map_or(self.newest_tick.is_some_and(|n| h.tick <= n), |s| {
                    h.tick < s.header.tick
                });
        if written || state_lost {
            self.discard_torque(&t);
        } else {
            self.torques.insert((h.epoch, h.tick), t);
            if self.torques.len() > MAX_PENDING_TORQUES {
                if let Some((_, old)) = self.torques.pop_first() {
                    self.discard_torque(&old);
                }
            }
        }
        verdict
    }

    /// Takes one `Estimate`.
    pub fn on_estimate(&mut self, e: Estimate) -> Verdict {
        let h = e.header;
        let verdict = self.estimate_gate.admit(h.epoch, h.tick, e.is_finite());
        if let Verdict::Reject(_) = verdict {
            return verdict;
        }
        self.observer_rejected.update(h.rejected_samples);
        if self.epoch.is_some_and(|ep| h.epoch < ep) {
            self.extra_rejected += 1;
            return Verdict::Reject(Rejection::StaleEpoch);
        }
        self.hist.observer_compute.record(e.compute_ns);
        self.estimates.insert((h.epoch, h.tick), h.publish_ns);
        if self.estimates.len() > MAX_ESTIMATES {
            self.estimates.pop_first();
        }
        verdict
    }

    /// A monitor continuing a run whose log ends at tick `last_tick`: the ticks between
    /// that one and the first State this monitor receives count as lost (a lower tick: the
    /// plant restarted meanwhile). Call before the first State.
    pub fn resume_after(&mut self, last_tick: u64) {
        self.resumed_after = Some(last_tick);
    }

    /// Takes one complete drain of the three queues: each stream's samples in (epoch, tick)
    /// order, States first, then Torques, then Estimates (see the module doc), and empties
    /// `drain` for the next one.
    ///
    /// iceoryx2 keeps the order of samples per publisher only: with a second publisher on a
    /// stream (a test's injector, or a restarted process whose predecessor's samples are still
    /// queued) the second one's samples can be read ahead of the first one's queued ones. The
    /// gate judges each stream in tick order, so judged in arrival order a copy of tick k read
    /// first would reject the real k − 1 as out of order. Ordering the drain first makes the
    /// verdicts independent of how the publishers interleave; within a drain everything the
    /// loop published earlier is already there.
    pub fn on_drain(&mut self, drain: &mut Drain) {
        // Stable: of two samples of one (epoch, tick) the first read is judged first.
        drain
            .states
            .sort_by_key(|s| (s.header.epoch, s.header.tick));
        drain
            .torques
            .sort_by_key(|t| (t.header.epoch, t.header.tick));
        drain
            .estimates
            .sort_by_key(|e| (e.header.epoch, e.header.tick));
        for s in drain.states.drain(..) {
            self.on_state(s);
        }
        for t in drain.torques.drain(..) {
            self.on_torque(t);
        }
        for e in drain.estimates.drain(..) {
            self.on_estimate(e);
        }
    }

    /// Writes every row that is complete (call after each drain of the three queues) and
    /// returns the rows written since the last call, in tick order.
    pub fn poll(&mut self) -> Vec<LiveRow> {
        while let Some(s) = self.pending.front() {
            let (epoch, k) = (s.header.epoch, s.header.tick);
            let has_torque = self.torques.contains_key(&(epoch, k));
            let successor_known = self.pending.len() > 1 || s.header.flags & flags::END_OF_RUN != 0;
            let moved_on = self
                .newest_tick
                .is_some_and(|n| n >= k.saturating_add(self.join_window));
            if (has_torque && successor_known) || (!has_torque && moved_on) {
                self.emit_front();
            } else {
                break;
            }
        }
        std::mem::take(&mut self.ready)
    }

    /// Writes every pending row, without torque where it never came (end of the recording),
    /// and returns the rows written since the last call.
    pub fn finish(&mut self) -> Vec<LiveRow> {
        self.finish_epoch();
        self.faults.finish();
        for t in std::mem::take(&mut self.torques).into_values() {
            self.discard_torque(&t);
        }
        std::mem::take(&mut self.ready)
    }

    /// The State flagged `END_OF_RUN` has arrived but its row is not written yet.
    #[must_use]
    pub fn end_of_run_pending(&self) -> bool {
        self.end_of_run_seen && !self.end_of_run_written
    }

    /// The row of the State flagged `END_OF_RUN` has been written.
    #[must_use]
    pub fn end_of_run_written(&self) -> bool {
        self.end_of_run_written
    }

    /// (epoch, tick) of the last row written.
    #[must_use]
    pub fn last_written(&self) -> Option<(u64, u64)> {
        self.last_written
    }

    /// t of the last row written, s (NaN before the first).
    #[must_use]
    pub fn last_t_s(&self) -> f64 {
        self.last_t_s
    }

    /// Rows written so far.
    #[must_use]
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// States accepted so far.
    #[must_use]
    pub fn states_received(&self) -> u64 {
        self.states_accepted
    }

    /// The latency histograms.
    #[must_use]
    pub fn histograms(&self) -> &Histograms {
        &self.hist
    }

    /// Rejected samples by where they were rejected.
    #[must_use]
    pub fn rejected(&self) -> RejectedBy {
        RejectedBy {
            plant: self.plant_rejected.total(),
            controller: self.controller_rejected.total(),
            observer: self.observer_rejected.total(),
            monitor: self.state_gate.rejected().total()
                + self.torque_gate.rejected().total()
                + self.estimate_gate.rejected().total()
                + self.extra_rejected,
        }
    }

    /// The summary of the rows written so far.
    #[must_use]
    pub fn summary(&self) -> Summary {
        let h = &self.hist;
        let mut s = self.summary.build(h.loop_latency.percentiles());
        let rejected = self.rejected();
        s.rejected_samples = rejected.total();
        s.rejected_by = Some(rejected);
        s.mode = Some(
            match self.config.runtime.mode {
                Mode::Realtime => "realtime",
                Mode::Lockstep => "lockstep",
            }
            .to_string(),
        );
        s.ticks_without_torque = Some(self.summary.ticks_without_torque());
        s.lost_ticks = Some(self.lost_ticks);
        s.applied_torque_violations = Some(self.summary.applied_torque_violations());
        s.plant_restarts = Some(self.plant_restarts);
        s.schedule_slips = Some(self.summary.schedule_slips());
        s.unmatched_torques = Some(self.unmatched_torques);
        s.tick_rate_hz = self.first_state_ns.and_then(|first| {
            let dt_s = self.last_state_ns.saturating_sub(first) as f64 * 1e-9;
            (dt_s > 0.0).then(|| (self.states_accepted - 1) as f64 / dt_s)
        });
        s.timing_ns = Some(TimingNs {
            state_hop: h.state_hop.percentiles(),
            torque_hop: h.torque_hop.percentiles(),
            controller_compute: h.controller_compute.percentiles(),
            observer_compute: h.observer_compute.percentiles(),
            estimate_age: h.estimate_age.percentiles(),
            tick_lateness: h.tick_lateness.percentiles(),
        });
        s.faults = Some(self.faults.faults(RunCounters {
            deadline_misses: s.deadline_misses,
            failsafe_ticks: s.failsafe_ticks,
            degraded_ticks: s.degraded_ticks,
            ticks_without_torque: self.summary.ticks_without_torque(),
        }));
        s
    }

    /// What the monitor continuing this run needs that the logs do not hold.
    #[must_use]
    pub fn handover(&self) -> Handover {
        Handover {
            version: handover::VERSION,
            faults: self.faults.record(),
            monitor_rejected: self.rejected().monitor,
        }
    }

    /// Continues from the handover of the monitor before this one, whose logs end at
    /// `last_row` (tick, t): its fault episodes and counts, its open losses, its own
    /// rejections. Call before any sample.
    pub fn take_over(&mut self, earlier: &Handover, last_row: Option<(u64, f64)>) {
        self.faults.restore(&earlier.faults, last_row);
        self.extra_rejected += earlier.monitor_rejected;
    }

    /// The fault detector (fed by this recorder's States and rows; the caller adds the wall
    /// time and the liveness readings).
    #[must_use]
    pub fn faults(&self) -> &FaultDetector {
        &self.faults
    }

    /// The fault detector, to feed it the wall time and liveness.
    pub fn faults_mut(&mut self) -> &mut FaultDetector {
        &mut self.faults
    }

    /// Loss and recovery events since the last call.
    pub fn take_fault_events(&mut self) -> Vec<FaultEvent> {
        self.faults.take_events()
    }

    /// Writes every pending row of the current epoch.
    fn finish_epoch(&mut self) {
        while !self.pending.is_empty() {
            self.emit_front();
        }
    }

    /// Writes the oldest pending State's row, with its Torque if it has come.
    fn emit_front(&mut self) {
        let Some(s) = self.pending.pop_front() else {
            return;
        };
        let (epoch, k) = (s.header.epoch, s.header.tick);
        let loop_latency_ns = self
            .pending
            .front()
            .filter(|n| n.header.tick == k + 1 && n.prev_loop_latency_ns > 0)
            .map(|n| n.prev_loop_latency_ns);
        let plant_receive_ns = loop_latency_ns.map(|l| s.header.publish_ns + l);
        let mut timing = TimingRow {
            tick: k,
            state_publish_ns: s.header.publish_ns,
            loop_latency_ns,
            plant_receive_ns,
            tick_lateness_ns: s.tick_lateness_ns,
            ..TimingRow::default()
        };
        let torque = self.torques.remove(&(epoch, k));
        let record = match &torque {
            Some(t) => {
                let mut r = TickRecord::new(&self.config, &s, t);
                // A protocol marker, not a signal: ticks.csv stays byte-identical to `sim`.
                r.flags &= !flags::END_OF_RUN;
                self.summary.add(&r);
                timing.controller_receive_ns = Some(t.state_receive_ns);
                timing.compute_ns = Some(t.compute_ns);
                timing.torque_publish_ns = Some(t.header.publish_ns);
                timing.state_hop_ns = t.state_receive_ns.checked_sub(t.state_publish_ns);
                timing.torque_hop_ns =
                    plant_receive_ns.and_then(|p| p.checked_sub(t.header.publish_ns));
                timing.estimate_age_ns = (t.estimate_tick != u64::MAX)
                    .then(|| self.estimates.get(&(epoch, t.estimate_tick)))
                    .flatten()
                    .and_then(|&p| t.state_receive_ns.checked_sub(p));
                r
            }
            None => {
                let r = record_without_torque(&self.config, &s);
                self.summary.add_without_torque(&r);
                r
            }
        };
        self.summary.check_applied_torque(&s.applied_torque_nm);
        self.hist.record_row(&timing);
        // Torques older than this row can no longer join one.
        while let Some(entry) = self.torques.first_entry() {
            if *entry.key() < (epoch, k) {
                let t = entry.remove();
                self.discard_torque(&t);
            } else {
                break;
            }
        }
        self.faults.on_row(RowObs {
            epoch,
            tick: k,
            t_s: s.t_s,
            publish_ns: s.header.publish_ns,
            has_torque: torque.is_some(),
            flags: record.flags,
            law: torque.and_then(|t| Law::from_id(t.law)),
            tick_lateness_ns: s.tick_lateness_ns,
        });
        self.end_of_run_written |= s.header.flags & flags::END_OF_RUN != 0;
        self.last_written = Some((epoch, k));
        self.last_t_s = s.t_s;
        self.rows += 1;
        self.ready.push(LiveRow {
            epoch,
            record,
            timing,
            has_torque: torque.is_some(),
        });
    }

    /// A torque with no row: still a commanded torque, so its bound is checked.
    fn discard_torque(&mut self, t: &Torque) {
        self.unmatched_torques += 1;
        self.summary.check_commanded_torque(&t.torque_nm);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use adrc_common::sample::Header;

    const EPOCH: u64 = 1_000;

    fn header(epoch: u64, tick: u64, publish_ns: u64) -> Header {
        Header {
            tick,
            epoch,
            publish_ns,
            ..Header::default()
        }
    }

    /// State(k) published at k ms, with tick k−1's loop latency of 10 µs + k ns.
    fn state(epoch: u64, k: u64) -> State {
        State {
            header: header(epoch, k, k * 1_000_000),
            t_s: k as f64 * 1e-3,
            q: [1.0, 0.0, 0.0, 0.0],
            prev_loop_latency_ns: if k > 0 { 10_000 + k - 1 } else { 0 },
            tick_lateness_ns: 500,
            ..State::default()
        }
    }

    /// Torque(k): received the State 2 µs after its publication, published at 7 µs, used
    /// Estimate(k).
    fn torque(epoch: u64, k: u64) -> Torque {
        let sp = k * 1_000_000;
        Torque {
            header: header(epoch, k, sp + 7_000),
            torque_nm: [1e-3, -1e-3, 5e-4],
            q_err: [1.0, 0.0, 0.0, 0.0],
            q_d: [1.0, 0.0, 0.0, 0.0],
            state_publish_ns: sp,
            state_receive_ns: sp + 2_000,
            compute_ns: 3_000,
            estimate_tick: k,
            law: Law::QuaternionPd.id(),
            ..Torque::default()
        }
    }

    /// Estimate(k), published 100 µs before State(k).
    fn estimate(epoch: u64, k: u64) -> Estimate {
        Estimate {
            header: header(epoch, k, (k * 1_000_000).saturating_sub(100_000)),
            compute_ns: 1_500,
            ..Estimate::default()
        }
    }

    /// Within the histograms' 3 significant digits.
    fn close(a: u64, b: u64) -> bool {
        (a as f64 - b as f64).abs() <= 1e-3 * b as f64
    }

    fn ticks(rows: &[LiveRow]) -> Vec<u64> {
        rows.iter().map(|r| r.record.tick).collect()
    }

    #[test]
    fn joins_in_order_and_waits_for_the_next_state() {
        let c = Config::default();
        let mut r = Recorder::new(&c);
        let mut rows = Vec::new();
        for k in 0..5 {
            r.on_state(state(EPOCH, k));
            r.on_torque(torque(EPOCH, k));
            r.on_estimate(estimate(EPOCH, k + 1));
            rows.extend(r.poll());
        }
        // Row 4 waits for State(5), which carries its loop latency.
        assert_eq!(ticks(&rows), vec![0, 1, 2, 3]);
        let t = &rows[1];
        assert!(t.has_torque);
        assert_eq!(t.record, {
            let mut e = TickRecord::new(&c, &state(EPOCH, 1), &torque(EPOCH, 1));
            e.flags = 0;
            e
        });
        assert_eq!(t.timing.loop_latency_ns, Some(10_001));
        assert_eq!(t.timing.plant_receive_ns, Some(1_010_001));
        assert_eq!(t.timing.state_hop_ns, Some(2_000));
        assert_eq!(t.timing.torque_hop_ns, Some(10_001 - 7_000));
        assert_eq!(t.timing.estimate_age_ns, Some(102_000));
        assert_eq!(t.timing.compute_ns, Some(3_000));
        assert_eq!(t.timing.tick_lateness_ns, 500);
        // Estimate(0) never came: its age is unknown.
        assert_eq!(rows[0].timing.estimate_age_ns, None);
        rows.extend(r.finish());
        assert_eq!(ticks(&rows), vec![0, 1, 2, 3, 4]);
        assert_eq!(rows[4].timing.loop_latency_ns, None);
        let s = r.summary();
        assert_eq!(s.ticks, 5);
        assert_eq!(s.law, "quaternion-pd");
        assert_eq!(s.ticks_without_torque, Some(0));
        assert_eq!(s.torque_bound_violations, 0);
        assert_eq!(s.rejected_samples, 0);
        assert!(close(s.latency_ns.unwrap().max, 10_003));
        assert_eq!(r.histograms().loop_latency.count(), 4);
        assert_eq!(r.histograms().state_hop.count(), 5);
        assert_eq!(r.histograms().torque_hop.count(), 4);
        assert_eq!(r.histograms().estimate_age.count(), 4);
        assert_eq!(r.histograms().observer_compute.count(), 5);
    }

    #[test]
    fn interleaved_arrivals_give_the_same_rows() {
        let c = Config::default();
        let n = 20;
        let mut a = Recorder::new(&c);
        for k in 0..n {
            a.on_estimate(estimate(EPOCH, k));
            a.on_state(state(EPOCH, k));
            a.on_torque(torque(EPOCH, k));
        }
        let mut rows_a = a.poll();
        rows_a.extend(a.finish());
        // Torques ahead of their States, States in bursts, Estimates after the Torques using
        // them; polled after every drain.
        let mut b = Recorder::new(&c);
        let mut rows_b = Vec::new();
        for chunk in (0..n).collect::<Vec<_>>().chunks(3) {
            for &k in chunk {
                b.on_torque(torque(EPOCH, k));
            }
            for &k in chunk {
                b.on_estimate(estimate(EPOCH, k));
            }
            for &k in chunk {
                b.on_state(state(EPOCH, k));
            }
            rows_b.extend(b.poll());
        }
        rows_b.extend(b.finish());
        assert_eq!(ticks(&rows_b), (0..n).collect::<Vec<_>>());
        assert_eq!(rows_a, rows_b);
        assert!(rows_b.iter().all(|r| r.timing.estimate_age_ns.is_some()));
        let s = b.summary();
        assert_eq!(s.unmatched_torques, Some(0));
        assert_eq!(s.rejected_samples, 0);
        assert_eq!(s, a.summary());
    }

    #[test]
    fn a_second_publisher_read_first_does_not_cost_real_samples() {
        // A drain as iceoryx2 may deliver it: another publisher's copies of ticks 3 and 5
        // ahead of the real publisher's queued 2..=5.
        let c = Config::default();
        let mut r = Recorder::new(&c);
        let mut d = Drain::default();
        let mut rows = Vec::new();
        for k in 0..2 {
            d.states.push(state(EPOCH, k));
            d.torques.push(torque(EPOCH, k));
        }
        r.on_drain(&mut d);
        rows.extend(r.poll());
        d.states.extend([state(EPOCH, 3), state(EPOCH, 5)]);
        d.torques.extend([torque(EPOCH, 3), torque(EPOCH, 5)]);
        for k in 2..6 {
            d.states.push(state(EPOCH, k));
            d.torques.push(torque(EPOCH, k));
        }
        r.on_drain(&mut d);
        assert!(d.states.is_empty() && d.torques.is_empty() && d.estimates.is_empty());
        rows.extend(r.poll());
        rows.extend(r.finish());
        assert_eq!(ticks(&rows), (0..6).collect::<Vec<_>>());
        assert!(rows.iter().all(|row| row.has_torque));
        let s = r.summary();
        assert_eq!(s.rejected_samples, 4, "the two copies on each stream");
        assert_eq!(s.lost_ticks, Some(0));
        assert_eq!(s.ticks_without_torque, Some(0));
    }

    #[test]
    fn missing_torque_gives_a_nan_row_counted_apart() {
        let c = Config::default();
        let mut r = Recorder::new(&c).with_join_window(1);
        let mut rows = Vec::new();
        r.on_state(state(EPOCH, 0));
        r.on_torque(torque(EPOCH, 0));
        r.on_state(state(EPOCH, 1));
        rows.extend(r.poll()); // row 0; row 1 waits for its torque
        assert_eq!(ticks(&rows), vec![0]);
        let mut s2 = state(EPOCH, 2);
        s2.prev_loop_latency_ns = 0; // the plant missed Torque(1)
        s2.header.flags = flags::DEADLINE_MISSED | flags::TORQUE_HELD;
        r.on_state(s2);
        rows.extend(r.poll());
        assert_eq!(ticks(&rows), vec![0, 1]);
        // A late Torque(1) is no longer joined, but its bound is still checked.
        let mut late = torque(EPOCH, 1);
        late.torque_nm[2] = 1.0;
        r.on_torque(late);
        r.on_torque(torque(EPOCH, 2));
        let row = rows[1];
        assert!(!row.has_torque);
        for v in row
            .record
            .q_d
            .iter()
            .chain(&row.record.q_err)
            .chain(&row.record.omega_e_rad_s)
            .chain(&row.record.torque_nm)
            .chain(&row.record.zeta_hat_nm)
            .chain(&row.record.zeta_nm)
        {
            assert!(v.is_nan());
        }
        assert_eq!(row.record.q, state(EPOCH, 1).q);
        assert_eq!(row.record.omega_d_rad_s, c.reference.omega_d(1e-3));
        assert_eq!(row.timing.loop_latency_ns, None);
        assert_eq!(row.timing.controller_receive_ns, None);
        rows.extend(r.finish());
        let s = r.summary();
        assert_eq!(s.ticks, 3);
        assert_eq!(s.ticks_without_torque, Some(1));
        assert!(s.ise_beta.is_finite() && s.ise_omega_e.iter().all(|v| v.is_finite()));
        assert_eq!(s.deadline_misses, 1);
        assert_eq!(s.unmatched_torques, Some(1));
        // Only the late torque's 1 N·m counts, not the missing one's NaN.
        assert_eq!(s.torque_bound_violations, 1);
        assert_eq!(s.max_abs_torque_nm[2], 1.0);
        // The CSV row has NaN in it and one value per column.
        let mut buf = Vec::new();
        row.record.write_csv(&mut buf).unwrap();
        let line = String::from_utf8(buf).unwrap();
        assert_eq!(line.split(',').count(), 36);
        assert!(line.contains("NaN"));
    }

    #[test]
    fn a_late_torque_within_the_window_is_still_joined() {
        let c = Config::default();
        let mut r = Recorder::new(&c); // window 3
        let mut rows = Vec::new();
        for k in 0..3 {
            r.on_state(state(EPOCH, k));
        }
        rows.extend(r.poll());
        assert!(rows.is_empty());
        r.on_torque(torque(EPOCH, 0));
        r.on_state(state(EPOCH, 3));
        rows.extend(r.poll());
        // Row 0 joined; row 1 may still get its torque until State(1 + 3) arrives.
        assert_eq!(ticks(&rows), vec![0]);
        assert!(rows[0].has_torque);
        r.on_state(state(EPOCH, 4));
        rows.extend(r.poll());
        assert_eq!(ticks(&rows), vec![0, 1]);
        assert!(!rows[1].has_torque);
    }

    #[test]
    fn a_monitor_taking_over_keeps_the_earlier_rejections_and_adds_its_own() {
        let c = Config::default();
        let mut first = Recorder::new(&c);
        first.on_state(state(EPOCH, 0));
        let mut nan = state(EPOCH, 1);
        nan.q[0] = f64::NAN;
        first.on_state(nan);
        first.on_state(state(EPOCH, 0));
        assert_eq!(first.rejected().monitor, 2);
        let handed = first.handover();
        assert_eq!(handed.monitor_rejected, 2);

        let mut second = Recorder::new(&c);
        second.take_over(&handed, Some((0, 0.0)));
        assert_eq!(second.rejected().monitor, 2);
        second.on_state(state(EPOCH, 300));
        second.on_state(state(EPOCH, 299));
        assert_eq!(second.rejected().monitor, 3);
        // Handed on again, the total, not the total plus the earlier part once more.
        assert_eq!(second.handover().monitor_rejected, 3);
    }

    #[test]
    fn bad_samples_are_rejected_counted_and_never_recorded() {
        let c = Config::default();
        let mut r = Recorder::new(&c);
        let mut rows = Vec::new();
        r.on_state(state(EPOCH, 0));
        let mut nan = state(EPOCH, 1);
        nan.q[0] = f64::NAN;
        assert_eq!(r.on_state(nan), Verdict::Reject(Rejection::NonFinite));
        r.on_state(state(EPOCH, 1));
        assert_eq!(
            r.on_state(state(EPOCH, 1)),
            Verdict::Reject(Rejection::OutOfOrder)
        );
        assert_eq!(
            r.on_state(state(EPOCH, 0)),
            Verdict::Reject(Rejection::OutOfOrder)
        );
        r.on_torque(torque(EPOCH, 0));
        let mut bad = torque(EPOCH, 1);
        bad.torque_nm[0] = f64::INFINITY;
        assert_eq!(r.on_torque(bad), Verdict::Reject(Rejection::NonFinite));
        assert_eq!(
            r.on_torque(torque(EPOCH, 0)),
            Verdict::Reject(Rejection::OutOfOrder)
        );
        let mut e = estimate(EPOCH, 1);
        e.eta2[1] = f64::NAN;
        assert_eq!(r.on_estimate(e), Verdict::Reject(Rejection::NonFinite));
        // Samples of an older epoch.
        assert_eq!(
            r.on_state(state(EPOCH - 1, 7)),
            Verdict::Reject(Rejection::StaleEpoch)
        );
        r.on_torque(torque(EPOCH, 1));
        rows.extend(r.poll());
        rows.extend(r.finish());
        assert_eq!(ticks(&rows), vec![0, 1]);
        assert!(rows
            .iter()
            .all(|row| row.record.q[0] == 1.0 && row.has_torque));
        assert_eq!(rows[1].record.torque_nm, torque(EPOCH, 1).torque_nm);
        let s = r.summary();
        assert_eq!(s.rejected_samples, 7);
        assert_eq!(s.rejected_by.unwrap().monitor, 7);
        assert_eq!(s.lost_ticks, Some(0));
    }

    #[test]
    fn gaps_in_the_states_are_lost_ticks() {
        let c = Config::default();
        let mut r = Recorder::new(&c);
        let mut rows = Vec::new();
        for k in [0u64, 1, 2, 6, 7, 10] {
            r.on_state(state(EPOCH, k));
            r.on_torque(torque(EPOCH, k));
        }
        // A torque whose State was lost cannot join a row.
        r.on_torque(torque(EPOCH, 11));
        r.on_torque(torque(EPOCH, 12));
        r.on_state(state(EPOCH, 12));
        rows.extend(r.poll());
        rows.extend(r.finish());
        assert_eq!(ticks(&rows), vec![0, 1, 2, 6, 7, 10, 12]);
        assert!(rows.iter().all(|row| row.has_torque));
        // Tick 2's loop latency was in the lost State(3); tick 6's is in State(7).
        assert_eq!(rows[2].timing.loop_latency_ns, None);
        assert_eq!(rows[3].timing.loop_latency_ns, Some(10_006));
        let s = r.summary();
        assert_eq!(s.lost_ticks, Some(3 + 2 + 1));
        assert_eq!(s.unmatched_torques, Some(1));
        assert_eq!(s.ticks_without_torque, Some(0));
    }

    #[test]
    fn a_plant_restart_finishes_the_old_epoch_and_continues() {
        let c = Config::default();
        let mut r = Recorder::new(&c).with_join_window(1);
        let mut rows = Vec::new();
        let new = EPOCH + 5_000;
        for k in 0..4 {
            r.on_state(state(EPOCH, k));
            if k < 3 {
                r.on_torque(torque(EPOCH, k));
            }
        }
        rows.extend(r.poll());
        assert_eq!(ticks(&rows), vec![0, 1, 2]);
        // The new plant's first Torque overtakes its first State.
        let mut t0 = torque(new, 0);
        t0.header.rejected_samples = 2;
        r.on_torque(t0);
        r.on_state(state(new, 0));
        // A late Torque of the old run is stale now.
        assert_eq!(
            r.on_torque(torque(EPOCH, 3)),
            Verdict::Reject(Rejection::StaleEpoch)
        );
        r.on_state(state(new, 1));
        let mut t1 = torque(new, 1);
        t1.header.rejected_samples = 2;
        r.on_torque(t1);
        rows.extend(r.poll());
        rows.extend(r.finish());
        assert_eq!(ticks(&rows), vec![0, 1, 2, 3, 0, 1]);
        let epochs: Vec<u64> = rows.iter().map(|row| row.epoch).collect();
        assert_eq!(epochs, vec![EPOCH, EPOCH, EPOCH, EPOCH, new, new]);
        assert!(rows[2].has_torque && !rows[3].has_torque);
        assert!(rows[4].has_torque && rows[5].has_torque);
        assert_eq!(r.last_written(), Some((new, 1)));
        let s = r.summary();
        assert_eq!(s.plant_restarts, Some(1));
        assert_eq!(s.ticks, 6);
        assert_eq!(s.ticks_without_torque, Some(1));
        assert_eq!(s.lost_ticks, Some(0));
        assert_eq!(s.rejected_by.unwrap().monitor, 1);
        assert_eq!(s.rejected_by.unwrap().controller, 2);
    }

    #[test]
    fn rejected_totals_are_summed_from_the_headers() {
        let c = Config::default();
        let mut r = Recorder::new(&c);
        for k in 0..4u64 {
            let mut s = state(EPOCH, k);
            s.header.rejected_samples = k as u32; // the plant's count rises to 3
            r.on_state(s);
            let mut t = torque(EPOCH, k);
            t.header.rejected_samples = 5;
            r.on_torque(t);
            let mut e = estimate(EPOCH, k);
            // The observer restarted after tick 1: its count went 4, 4, then 1, 2.
            e.header.rejected_samples = if k < 2 { 4 } else { k as u32 - 1 };
            r.on_estimate(e);
        }
        let mut dup = state(EPOCH, 3);
        dup.header.rejected_samples = 1000; // rejected: its header is not believed
        r.on_state(dup);
        r.poll();
        r.finish();
        let by = r.rejected();
        assert_eq!(
            by,
            RejectedBy {
                plant: 3,
                controller: 5,
                observer: 4 + 2,
                monitor: 1
            }
        );
        assert_eq!(r.summary().rejected_samples, 3 + 5 + 6 + 1);
    }

    #[test]
    fn loop_latency_is_attributed_to_the_previous_tick() {
        let c = Config::default();
        let mut r = Recorder::new(&c);
        let mut s0 = state(EPOCH, 0);
        s0.prev_loop_latency_ns = 999_999; // tick −1 does not exist: ignored
        r.on_state(s0);
        r.on_torque(torque(EPOCH, 0));
        let mut s1 = state(EPOCH, 1);
        s1.prev_loop_latency_ns = 42_000;
        r.on_state(s1);
        let rows = r.poll();
        assert_eq!(ticks(&rows), vec![0]);
        assert_eq!(rows[0].timing.loop_latency_ns, Some(42_000));
        assert_eq!(rows[0].timing.plant_receive_ns, Some(42_000));
        assert_eq!(r.histograms().loop_latency.count(), 1);
        assert!(close(r.summary().latency_ns.unwrap().max, 42_000));
    }

    #[test]
    fn end_of_run_needs_no_successor_and_is_masked_in_the_flags() {
        let c = Config::default();
        let mut r = Recorder::new(&c);
        r.on_state(state(EPOCH, 0));
        r.on_torque(torque(EPOCH, 0));
        let mut last = state(EPOCH, 1);
        last.header.flags = flags::END_OF_RUN | flags::ACTUATOR_CLIPPED;
        r.on_state(last);
        assert!(r.end_of_run_pending());
        let rows = r.poll();
        assert_eq!(ticks(&rows), vec![0]);
        assert!(r.end_of_run_pending() && !r.end_of_run_written());
        r.on_torque(torque(EPOCH, 1));
        let rows = r.poll();
        assert_eq!(ticks(&rows), vec![1]);
        assert_eq!(rows[0].record.flags, flags::ACTUATOR_CLIPPED);
        assert!(r.end_of_run_written() && !r.end_of_run_pending());
        // Without its torque, finish() writes it torque-less.
        let mut r = Recorder::new(&c);
        r.on_state(last);
        let rows = r.finish();
        assert_eq!(ticks(&rows), vec![1]);
        assert!(!rows[0].has_torque && r.end_of_run_written());
        assert_eq!(rows[0].record.flags, flags::ACTUATOR_CLIPPED);
    }

    #[test]
    fn applied_torque_beyond_the_limit_is_counted() {
        let c = Config::default();
        let mut r = Recorder::new(&c);
        let mut s = state(EPOCH, 0);
        s.applied_torque_nm = [0.0, 0.0, c.vehicle.torque_limit_nm[2]];
        r.on_state(s);
        let mut s = state(EPOCH, 1);
        s.applied_torque_nm = [0.0, -1.01 * c.vehicle.torque_limit_nm[1], 0.0];
        r.on_state(s);
        r.finish();
        assert_eq!(r.summary().applied_torque_violations, Some(1));
    }

    #[test]
    fn commanded_torque_beyond_the_limit_is_a_violation() {
        let c = Config::default();
        let mut r = Recorder::new(&c);
        r.on_state(state(EPOCH, 0));
        let mut t = torque(EPOCH, 0);
        t.torque_nm[0] = 2.0 * c.vehicle.torque_limit_nm[0];
        r.on_torque(t);
        r.finish();
        let s = r.summary();
        assert_eq!(s.torque_bound_violations, 1);
        assert_eq!(s.applied_torque_violations, Some(0));
    }

    #[test]
    fn tick_rate_and_mode_are_reported() {
        let mut c = Config::default();
        c.runtime.mode = Mode::Lockstep;
        let mut r = Recorder::new(&c);
        assert_eq!(r.summary().tick_rate_hz, None);
        for k in 0..=10 {
            r.on_state(state(EPOCH, k)); // 1 ms apart
        }
        let s = r.summary();
        assert!((s.tick_rate_hz.unwrap() - 1000.0).abs() < 1e-6);
        assert_eq!(s.mode.as_deref(), Some("lockstep"));
        let v = serde_json::to_value(&s).unwrap();
        for key in [
            "mode",
            "ticks_without_torque",
            "lost_ticks",
            "applied_torque_violations",
            "plant_restarts",
            "tick_rate_hz",
            "rejected_by",
            "timing_ns",
        ] {
            assert!(v.get(key).is_some(), "missing {key}");
        }
    }

    #[test]
    fn timing_rows_leave_unknown_fields_empty() {
        let row = TimingRow {
            tick: 3,
            state_publish_ns: 100,
            loop_latency_ns: Some(7),
            tick_lateness_ns: 0,
            ..TimingRow::default()
        };
        let mut buf = Vec::new();
        row.write_csv(&mut buf).unwrap();
        assert_eq!(TIMING_HEADER.split(',').count(), 11);
        assert_eq!(String::from_utf8(buf).unwrap(), "3,100,,,,,7,,,,0\n");
        assert_eq!(TimingRow::parse_csv("3,100,,,,,7,,,,0"), Some(row));
    }

    #[test]
    fn a_monitor_resuming_after_a_tick_counts_what_no_monitor_saw() {
        // The log ends at tick 9; the first State this monitor gets is tick 15.
        let c = Config::default();
        let mut r = Recorder::new(&c).with_join_window(1);
        r.resume_after(9);
        for k in 15..=20 {
            r.on_state(state(EPOCH, k));
            r.on_torque(torque(EPOCH, k));
        }
        r.finish();
        let s = r.summary();
        assert_eq!(s.ticks, 6);
        assert_eq!(s.lost_ticks, Some(5), "ticks 10..=14, while no monitor ran");
        assert_eq!(s.plant_restarts, Some(0));
        // A lower first tick: the plant restarted while no monitor ran.
        let mut r = Recorder::new(&c);
        r.resume_after(5);
        r.on_state(state(EPOCH + 1, 3));
        let s = r.summary();
        assert_eq!(s.plant_restarts, Some(1));
        assert_eq!(s.lost_ticks, Some(3), "ticks 0..=2 of the new run");
    }

    #[test]
    fn a_controller_gap_is_in_the_faults_the_status_and_the_report() {
        let c = Config::default();
        let mut r = Recorder::new(&c);
        let gap = 10..15;
        for k in 0..30 {
            let mut s = state(EPOCH, k);
            if k > 0 && gap.contains(&(k - 1)) {
                s.header.flags = flags::DEADLINE_MISSED | flags::TORQUE_HELD;
            }
            r.on_state(s);
            if !gap.contains(&k) {
                r.on_torque(torque(EPOCH, k));
            }
            r.poll();
            if k == 16 {
                let line = status_line(&r, 1000.0, "plant");
                assert!(
                    line.ends_with("alive: plant LOST: controller since tick 10"),
                    "{line}"
                );
            }
        }
        let events: Vec<String> = r
            .take_fault_events()
            .iter()
            .map(|e| e.to_string())
            .collect();
        assert_eq!(
            events,
            vec![
                "controller lost at tick 10 (t=0.010s, silent)",
                "controller recovered at tick 15 (t=0.015s) after 5 ticks",
            ]
        );
        assert!(status_line(&r, 1000.0, "plant").ends_with("alive: plant"));
        r.finish();
        let s = r.summary();
        let f = s.faults.as_ref().unwrap();
        assert_eq!(f.controller.episodes.len(), 1);
        let e = f.controller.episodes[0];
        assert_eq!((e.lost_tick, e.recovered_tick), (10, Some(15)));
        assert_eq!((f.controller.recoveries, f.controller.restarts), (1, 0));
        assert_eq!((f.deadline_misses, f.ticks_without_torque), (5, 5));
        assert_eq!(s.deadline_misses, 5);
        assert!(
            report(&s).contains(
                "  controller      lost 1x, recovered 1x, restarted 0x: ticks 10-15 (silent)\n"
            ),
            "{}",
            report(&s)
        );
        let v = serde_json::to_value(&s).unwrap();
        assert_eq!(v["faults"]["controller"]["episodes"][0]["how"], "silent");
        assert_eq!(v["faults"]["plant"]["restarts"], 0);
    }

    #[test]
    fn a_plant_restart_is_a_plant_episode() {
        let c = Config::default();
        let mut r = Recorder::new(&c);
        let new = EPOCH + 5_000_000_000;
        for k in 0..10 {
            r.on_state(state(EPOCH, k));
            r.on_torque(torque(EPOCH, k));
        }
        r.poll();
        r.faults_mut().check_silence(9_000_000 + 60_000_000);
        for k in 0..5 {
            r.on_state(state(new, k));
            r.on_torque(torque(new, k));
        }
        r.finish();
        let s = r.summary();
        let f = s.faults.unwrap();
        assert_eq!(s.plant_restarts, Some(1));
        assert_eq!(f.plant.restarts, 1);
        let e = f.plant.episodes[0];
        assert_eq!((e.lost_tick, e.recovered_tick), (10, Some(0)));
        assert!(f.controller.episodes.is_empty() && f.observer.episodes.is_empty());
    }

    #[test]
    fn status_and_report_name_the_counts() {
        let c = Config::default();
        let mut r = Recorder::new(&c);
        let line = status_line(&r, 0.0, "none");
        assert!(
            line.starts_with("t=- tick=- rate=0/s loop - misses=0"),
            "{line}"
        );
        for k in 0..3 {
            r.on_state(state(EPOCH, k));
            r.on_torque(torque(EPOCH, k));
        }
        r.poll();
        let line = status_line(&r, 1000.0, "plant controller");
        assert!(
            line.starts_with("t=0.0s tick=1 rate=1000/s loop p50=10.0us"),
            "{line}"
        );
        assert!(
            line.ends_with("misses=0 violations=0 rejected=0 lost=0 alive: plant controller"),
            "{line}"
        );
        r.finish();
        let text = report(&r.summary());
        assert!(
            text.starts_with("law quaternion-pd: 3 ticks recorded (realtime mode)\n"),
            "{text}"
        );
        assert!(
            text.contains("  loop latency    p50 10.0us p99 10.0us p99.9 10.0us max 10.0us"),
            "{text}"
        );
        assert!(text.contains("tick rate       1000 /s"), "{text}");
        assert!(!text.contains(" lost 1x"), "{text}");
    }
}
