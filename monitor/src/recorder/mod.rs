//! The monitor's bookkeeping, independent of IPC and clocks: [`Recorder`] takes the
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
//! * with a hot standby both controllers' `Torque(k)` may come: the row takes the one the plant
//!   applied (`State(k+1)`'s `SERVED_BY_B`), and says so ([`LiveRow::torque_from`], and the
//!   observer replica whose estimate it used, [`LiveRow::estimate_from`]); the other copy is
//!   dropped uncounted, as is a copy of a tick already written.
//!
//! Rows are decided in [`Recorder::poll`], to be called after each complete drain of the three
//! queues in the order State, Torque, Estimate: a Torque the plant used was published before the
//! next State and an Estimate the controller used before its Torque, so everything a row needs
//! is in hand when the row is written.

use std::collections::{BTreeMap, VecDeque};

use adrc_common::config::{Config, Law, Mode};
use adrc_common::flags;
use adrc_common::gate::{Rejection, TickGate, Verdict};
use adrc_common::replica::{FirstCopy, Replica, Replicated};
use adrc_common::sample::{Estimate, State, Torque};

use crate::end_to_end::Arrival;
use crate::faults::{FaultDetector, FaultEvent, Process, ReplicaId, RowObs, RunCounters};
use crate::handover::{self, Handover};
use crate::histograms::Histograms;
use crate::record::{record_without_torque, TickRecord};
use crate::summary::{RejectedBy, ServedBy, StandbySummary, Summary, SummaryBuilder, TimingNs};
use crate::timing::TimingRow;

#[cfg(test)]
pub(crate) mod tests;

/// Ticks a `State` waits for its `Torque` after the plant moved on (default of
/// [`Recorder::with_join_window`]): a torque the plant used always arrives before the next State,
/// so this only catches late answers.
pub const DEFAULT_JOIN_WINDOW_TICKS: u64 = 3;

/// Torques waiting for their State, at most (a bound on memory if States stop coming).
const MAX_PENDING_TORQUES: usize = 1 << 16;
/// Estimate time stamps kept for the estimate-age look-up.
const MAX_ESTIMATES: usize = 4096;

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
    /// The torque the plant applied over [t_{k−1}, t_k] (after saturation), N·m, as `State(k)`
    /// reports it: not a `ticks.csv` column (that file stays byte-identical to `sim`'s), but
    /// the MCAP export shows it beside the commanded one.
    pub applied_torque_nm: [f64; 3],
    /// The q(k) and ω(k) `State(k)` gave the controller: its sensor's measurement, which a
    /// `[robustness]` gyro noise, bias or delay sets apart from the truth in `record` (with the
    /// ideal sensor of the defaults, the same bits). Not a `ticks.csv` column either; the MCAP
    /// export shows it beside the truth.
    pub measured_q: [f64; 4],
    /// The measured ω(k), rad/s.
    pub measured_omega_rad_s: [f64; 3],
    /// The controller replica whose `Torque(k)` the plant applied (`State(k+1)`'s
    /// `SERVED_BY_B`); `None` when the row has no torque, the plant applied none (it missed
    /// it) or no `State(k+1)` tells.
    pub torque_from: Option<Replica>,
    /// The observer replica whose estimate that torque used (its `ESTIMATE_FROM_B`); `None`
    /// without an applied torque or when it used no estimate.
    pub estimate_from: Option<Replica>,
}

/// State flags that say the plant applied no fresh `Torque(k)` over tick k.
const NOT_APPLIED: u32 = flags::DEADLINE_MISSED | flags::TORQUE_HELD | flags::FAILSAFE;

/// The copies of one tick's `Torque` that reached the monitor: one per controller replica.
#[derive(Debug, Clone, Copy)]
struct Copies {
    /// The replica whose copy came (and was accepted) first.
    first: Replica,
    of: [Option<Torque>; 2],
}

impl Copies {
    fn new(t: Torque) -> Copies {
        let mut of = [None, None];
        of[t.replica().index()] = Some(t);
        Copies {
            first: t.replica(),
            of,
        }
    }

    fn first(&self) -> &Torque {
        self.of[self.first.index()]
            .as_ref()
            .expect("the first copy is kept")
    }

    /// `replica`'s copy, if it came.
    fn of(&self, replica: Replica) -> Option<&Torque> {
        self.of[replica.index()].as_ref()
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
    /// The standby's copies of what was recorded, dropped uncounted.
    torque_copies: FirstCopy,
    estimate_copies: FirstCopy,
    /// Rejections decided here rather than by a gate (samples of an epoch already finished),
    /// and those of the monitors before this one ([`Recorder::take_over`]).
    extra_rejected: u64,
    plant_rejected: Cumulative,
    /// Each replica's rejection counts (a standby counts its own: one sum would read the two
    /// replicas' counters alternately as restarts).
    controller_rejected: [Cumulative; 2],
    observer_rejected: [Cumulative; 2],

    /// The plant epoch being recorded.
    epoch: Option<u64>,
    /// Accepted States of `epoch` not written yet, in tick order.
    pending: VecDeque<State>,
    /// Newest State tick of `epoch`.
    newest_tick: Option<u64>,
    torques: BTreeMap<(u64, u64), Copies>,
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
    /// The log holds a sample of a replica B or a State that B served: the run has a standby.
    standby: bool,
    /// Who served the rows so far: the controller, the observer.
    served: [ServedBy; 2],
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
            hist: Histograms::new(config.scenario.period_s, config.runtime.deadline_fraction),
            state_gate: TickGate::new(),
            torque_gate: TickGate::new(),
            estimate_gate: TickGate::new(),
            torque_copies: FirstCopy::default(),
            estimate_copies: FirstCopy::default(),
            extra_rejected: 0,
            plant_rejected: Cumulative::default(),
            controller_rejected: Default::default(),
            observer_rejected: Default::default(),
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
            standby: false,
            served: [ServedBy::default(); 2],
        }
    }

    /// Keeps the loop latency and the tick lateness a second at a time as well
    /// ([`Histograms::intervals`], the `.hlog` files): for the replay, not the live monitor.
    #[must_use]
    pub fn with_intervals(mut self) -> Recorder {
        self.hist = self.hist.with_intervals();
        self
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
        if h.flags & flags::SERVED_BY_B != 0 {
            self.standby_seen();
        }
        let verdict = self.state_gate.admit(h.epoch, h.tick, s.is_finite());
        match verdict {
            Verdict::Reject(_) => return verdict,
            Verdict::NewEpoch => {
                if let Some(last) = self.resumed_after.take().filter(|_| self.epoch.is_none()) {
                    // The ticks between an earlier monitor's last tick and this monitor's
                    // first: lost while no monitor ran (a lower tick: the plant restarted).
                    if h.tick > last {
                        self.lost_ticks = self.lost_ticks.saturating_add(h.tick - last - 1);
                    } else {
                        self.plant_restarts += 1;
                        self.lost_ticks = self.lost_ticks.saturating_add(h.tick);
                    }
                }
                if self.epoch.is_some() {
                    // The plant restarted: finish the old epoch's rows, then start over.
                    self.finish_epoch();
                    self.plant_restarts += 1;
                    self.lost_ticks = self.lost_ticks.saturating_add(h.tick);
                }
                self.epoch = Some(h.epoch);
                self.newest_tick = None;
                self.torques.retain(|&(e, _), _| e >= h.epoch);
                self.estimates.retain(|&(e, _), _| e >= h.epoch);
            }
            Verdict::Accept => {}
        }
        if let Some(n) = self.newest_tick {
            self.lost_ticks = self.lost_ticks.saturating_add(h.tick - n - 1);
        }
        self.newest_tick = Some(h.tick);
        self.plant_rejected.update(h.rejected_samples);
        self.states_accepted += 1;
        self.first_state_ns.get_or_insert(h.publish_ns);
        self.last_state_ns = h.publish_ns;
        self.hist.on_state(h.publish_ns);
        // State(k+1) carries tick k's loop latency (0 when the plant missed Torque(k)).
        if h.tick > 0 && s.prev_loop_latency_ns > 0 {
            self.hist
                .record_loop_latency(s.prev_loop_latency_ns, h.publish_ns);
        }
        self.end_of_run_seen |= h.flags & flags::END_OF_RUN != 0;
        self.faults.on_state(&s);
        self.pending.push_back(s);
        verdict
    }

    /// Takes one `Torque`.
    pub fn on_torque(&mut self, t: Torque) -> Verdict {
        let h = t.header;
        let r = t.replica();
        if r == Replica::B {
            self.standby_seen();
        }
        let who = ReplicaId::new(Process::Controller, r);
        // A standby controller's copy of a tick already taken: the same bits when the two are
        // in sync, and the plant says which one it applied (docs/design.md, Hot standby). Kept
        // beside the first while its row is not written, dropped uncounted after.
        if self.torque_copies.is_other_copy(&t) {
            self.controller_rejected[r.index()].update(h.rejected_samples);
            self.faults.on_replica_sample(who, h.epoch, h.tick, true);
            if let Some(c) = self.torques.get_mut(&(h.epoch, h.tick)) {
                c.of[r.index()].get_or_insert(t);
            }
            return Verdict::Accept;
        }
        let verdict = self.torque_gate.admit(h.epoch, h.tick, t.is_finite());
        if let Verdict::Reject(why) = verdict {
            if why == Rejection::NonFinite {
                self.faults.on_replica_sample(who, h.epoch, h.tick, false);
            }
            return verdict;
        }
        self.torque_copies.taken(&t);
        self.controller_rejected[r.index()].update(h.rejected_samples);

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
        self.faults.on_replica_sample(who, h.epoch, h.tick, true);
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
            self.torques.insert((h.epoch, h.tick), Copies::new(t));
            if self.torques.len() > MAX_PENDING_TORQUES {
                if let Some((_, old)) = self.torques.pop_first() {
                    self.discard_torque(old.first());
                }
            }
        }
        verdict
    }

    /// Takes one `Estimate`.
    pub fn on_estimate(&mut self, e: Estimate) -> Verdict {
        let h = e.header;
        let r = e.replica();
        if r == Replica::B {
            self.standby_seen();
        }
        let who = ReplicaId::new(Process::Observer, r);
        if self.estimate_copies.is_other_copy(&e) {
            self.observer_rejected[r.index()].update(h.rejected_samples);
            self.faults.on_replica_sample(who, h.epoch, h.tick, true);
            return Verdict::Accept;
        }
        let verdict = self.estimate_gate.admit(h.epoch, h.tick, e.is_finite());
        if let Verdict::Reject(why) = verdict {
            if why == Rejection::NonFinite {
                self.faults.on_replica_sample(who, h.epoch, h.tick, false);
            }
            return verdict;
        }
        self.estimate_copies.taken(&e);
        self.observer_rejected[r.index()].update(h.rejected_samples);

        if self.epoch.is_some_and(|ep| h.epoch < ep) {
            self.extra_rejected += 1;
            return Verdict::Reject(Rejection::StaleEpoch);
        }
        self.faults.on_replica_sample(who, h.epoch, h.tick, true);
        self.hist.observer_compute.record(e.compute_ns);
        self.estimates.insert((h.epoch, h.tick), h.publish_ns);
        if self.estimates.len() > MAX_ESTIMATES {
            self.estimates.pop_first();
        }
        verdict
    }

    /// The run has a standby (from now on the summary says who served).
    fn standby_seen(&mut self) {
        if !self.standby {
            self.standby = true;
            self.faults.standby_seen();
        }
    }

    /// Whether the run has a standby: a sample of a replica B, or a State saying B served,
    /// has come. `ticks.csv` then has the `torque_from` and `estimate_from` columns.
    #[must_use]
    pub fn has_standby(&self) -> bool {
        self.standby
    }

    /// Who served the last row that was served: the controller replica, the observer
    /// replica (`None` before any).
    #[must_use]
    pub fn serving(&self) -> (Option<Replica>, Option<Replica>) {
        (self.served[0].serving, self.served[1].serving)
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
        self.decide();
        std::mem::take(&mut self.ready)
    }

    /// Decides the complete rows as [`Recorder::poll`] does, for a caller that needs only what
    /// they feed (the summary, the bound checks, the fault detector) and not the rows: the live
    /// monitor, whose rows the export makes from the run log. They are dropped and their buffer
    /// kept, so a drain allocates nothing here. Returns how many rows were decided.
    pub fn poll_discarding(&mut self) -> usize {
        self.decide();
        let n = self.ready.len();
        self.ready.clear();
        n
    }

    fn decide(&mut self) {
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
    }

    /// Writes every pending row, without torque where it never came (end of the recording),
    /// and returns the rows written since the last call.
    pub fn finish(&mut self) -> Vec<LiveRow> {
        self.finish_epoch();
        self.faults.finish();
        for c in std::mem::take(&mut self.torques).into_values() {
            self.discard_torque(c.first());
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
            controller: self.controller_rejected.iter().map(|c| c.total()).sum(),
            observer: self.observer_rejected.iter().map(|c| c.total()).sum(),
            monitor: self.state_gate.rejected().total()
                + self.torque_gate.rejected().total()
                + self.estimate_gate.rejected().total()
                + self.extra_rejected,
        }
    }

    /// The summary of the signals alone, as of an in-process run (`sim`): the rows' ISE,
    /// errors, torques and flag counts, none of the process counters, timing or faults.
    #[must_use]
    pub fn signal_summary(&self) -> Summary {
        self.summary.build(None)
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
        s.end_to_end_ns = h.end_to_end.summary();
        s.standby = self.standby.then_some(StandbySummary {
            controller: self.served[0],
            observer: self.served[1],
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
        // State(k+1) reports how Torque(k) reached the plant: its loop latency, or 0 for a miss,
        // and (with a standby) whose it applied.
        let next_state = self
            .pending
            .front()
            .filter(|n| Some(n.header.tick) == k.checked_add(1))
            .copied();
        let next = next_state.map(|n| n.prev_loop_latency_ns);
        let applied = next_state
            .filter(|n| n.header.flags & NOT_APPLIED == 0)
            .map(|n| {
                if n.header.flags & flags::SERVED_BY_B != 0 {
                    Replica::B
                } else {
                    Replica::A
                }
            });
        let loop_latency_ns = next.filter(|&l| l > 0);
        let plant_receive_ns = loop_latency_ns.map(|l| s.header.publish_ns.saturating_add(l));
        let mut timing = TimingRow {
            tick: k,
            state_publish_ns: s.header.publish_ns,
            loop_latency_ns,
            plant_receive_ns,
            tick_lateness_ns: s.tick_lateness_ns,
            ..TimingRow::default()
        };
        let copies = self.torques.remove(&(epoch, k));
        // The copy the plant applied; else (no State(k+1) tells) that of the replica that served
        // last, as the plant prefers it; else the first.
        let torque = copies.map(|c| {
            *applied
                .or(self.served[0].serving)
                .and_then(|r| c.of(r))
                .unwrap_or(c.first())
        });
        let torque_from = applied.filter(|_| torque.is_some());
        let estimate_from = torque
            .filter(|t| torque_from.is_some() && t.estimate_tick != u64::MAX)
            .map(|t| {
                if t.header.flags & flags::ESTIMATE_FROM_B != 0 {
                    Replica::B
                } else {
                    Replica::A
                }
            });
        self.served[0].add(torque_from);
        self.served[1].add(estimate_from);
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
        if let Some(l) = next {
            let arrival = if l > 0 {
                Arrival::InTime { loop_latency_ns: l }
            } else {
                Arrival::Missed {
                    late_publish_ns: torque
                        .as_ref()
                        .map(|t| t.header.publish_ns.saturating_sub(s.header.publish_ns)),
                }
            };
            let slipped = s.header.flags & flags::SCHEDULE_SLIPPED != 0;
            self.hist
                .end_to_end
                .record(s.tick_lateness_ns, arrival, slipped);
        }
        // Torques older than this row can no longer join one.
        while let Some(entry) = self.torques.first_entry() {
            if *entry.key() < (epoch, k) {
                let c = entry.remove();
                self.discard_torque(c.first());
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
            applied_torque_nm: s.applied_torque_nm,
            measured_q: s.q,
            measured_omega_rad_s: s.omega_rad_s,
            torque_from,
            estimate_from,
        });
    }

    /// A torque with no row: still a commanded torque, so its bound is checked.
    fn discard_torque(&mut self, t: &Torque) {
        self.unmatched_torques += 1;
        self.summary.check_commanded_torque(&t.torque_nm);
    }
}
