//! The controller's tick protocol, pure (no IPC, no clock reads): which `State` samples are
//! answered, what lockstep waits for before `Torque(k)` is computed (the Torque subscribers at
//! tick 0, `Estimate(k)` after it), which estimate feeds law (16) forward, and what the
//! published `Torque(k)` carries besides the law's output.
//!
//! The process shell (`main.rs`) owns the node, the streams, the clock and the waiting; for
//! every `State` it receives it calls [`TickProtocol::on_state`] and then follows the
//! [`Decision`]s:
//!
//! 1. [`Decision::Reject`]: the State was refused and counted; receive the next one;
//! 2. [`Decision::WaitForSubscribers`]: wait for [`TORQUE_SUBSCRIBERS`] until
//!    [`TickProtocol::subscriber_deadline_ns`], then [`TickProtocol::on_subscribers`];
//! 3. [`Decision::TakeEstimates`]: pass every queued estimate to [`TickProtocol::on_estimate`],
//!    then call [`TickProtocol::estimates_taken`];
//! 4. [`Decision::WaitForEstimate`]: receive estimates into [`TickProtocol::on_estimate`]
//!    until the decision changes;
//! 5. [`Decision::Compute`]: compute the torque from [`TickProtocol::inputs`] and publish what
//!    [`TickProtocol::stamp`] makes of it, which ends the tick.
//!
//! ```
//! use adrc_common::config::{Config, Law, Mode};
//! use adrc_common::sample::{Estimate, State};
//! use adrc_controller::protocol::{Decision, TickProtocol};
//!
//! let mut config = Config::default();
//! config.runtime.mode = Mode::Lockstep;
//! let mut protocol = TickProtocol::new(&config, Law::Adrc);
//! let mut state = State::default();
//! state.header.epoch = 7;
//! state.header.tick = 1;
//! assert_eq!(protocol.on_state(state, 100), Decision::TakeEstimates);
//! // Nothing queued: lockstep waits for Estimate(1).
//! assert_eq!(protocol.estimates_taken(), Decision::WaitForEstimate(1));
//! let mut estimate = Estimate::default();
//! estimate.header.epoch = 7;
//! estimate.header.tick = 1;
//! assert_eq!(protocol.on_estimate(estimate), Decision::Compute { estimate_tick: Some(1) });
//! ```

use adrc_common::config::{Config, Law, Mode};
use adrc_common::flags;
use adrc_common::gate::{Rejection, TickGate, Verdict};
use adrc_common::replica::{Replica, Replicated, Served, Standby};
use adrc_common::sample::{Estimate, State, Torque};
use adrc_ipc::service::role_names;
use adrc_ipc::Role;

use crate::node::RecentEstimates;

/// Peers that subscribe to Torque: the plant, the observer and the monitor.
pub const TORQUE_SUBSCRIBERS: &[Role] = &[Role::Plant, Role::Observer, Role::Monitor];

/// Recent estimates kept to pick the newest one with tick ≤ k (also the depth of the
/// controller's Estimate queue).
pub const ESTIMATES_KEPT: usize = 8;

/// Lockstep with a standby observer: once its `Estimate(k)` is there, how much longer the
/// controller waits for the serving observer's before it fails over (as the plant does for
/// Torque, and for the same reason: docs/design.md, Hot standby).
pub use adrc_common::replica::LOCKSTEP_FAILOVER_NS;

/// What the shell does next with the State it is answering.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Decision {
    /// No State to answer (none yet, or the last one was answered): receive the next one.
    NextState,
    /// The State just received was refused and counted (reported in every later Torque's
    /// header); receive the next one.
    Reject(Rejection),
    /// Lockstep, law (16), tick 0 of an epoch: wait until [`TORQUE_SUBSCRIBERS`] listen.
    WaitForSubscribers,
    /// Take the estimates queued now, then call [`TickProtocol::estimates_taken`].
    TakeEstimates,
    /// Lockstep, law (16), tick k > 0: wait for `Estimate(k)` of the State's epoch.
    WaitForEstimate(u64),
    /// Compute `Torque(k)` now, fed forward by the estimate of this tick (`None`: none of this
    /// epoch with tick ≤ k; [`crate::Controller::on_state`] judges it further).
    Compute {
        /// The tick of the estimate [`TickProtocol::inputs`] offers.
        estimate_tick: Option<u64>,
    },
}

/// Where the State being answered is in its tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    Idle,
    Subscribers,
    TakeEstimates,
    Estimate,
    Ready,
}

/// The State being answered and when it arrived.
#[derive(Debug, Clone, Copy)]
struct Pending {
    state: State,
    received_ns: u64,
}

/// The controller's side of the loop protocol, across plant epochs (a restarted plant is
/// answered by the same controller).
#[derive(Debug, Clone)]
pub struct TickProtocol {
    /// Lockstep with law (16): the estimate ζ̂ of the ESO (13) is part of tick k, so the
    /// controller waits for it. Law (17) uses no ζ̂, and realtime never waits.
    waits_for_inputs: bool,
    startup_timeout_s: f64,
    state_gate: TickGate,
    /// Each observer replica's recent estimates (index [`Replica::index`]).
    recent: [RecentEstimates; 2],
    /// Which observer replica's `Estimate(k)` feeds tick k.
    standby: Standby<Estimate>,
    /// The estimate chosen for the pending State, once its phase is Ready.
    chosen: Option<Estimate>,
    /// Lockstep: when the standby observer's `Estimate(k)` was first seen while the serving
    /// one's was missing (the failover timer).
    standby_since_ns: Option<u64>,
    /// This controller's replica, named in every Torque it publishes.
    replica: Replica,
    pending: Option<Pending>,
    phase: Phase,
}

impl TickProtocol {
    /// The protocol of the run `config` describes, for the law `law`, before any State.
    #[must_use]
    pub fn new(config: &Config, law: Law) -> TickProtocol {
        let rt = &config.runtime;
        TickProtocol {
            waits_for_inputs: rt.mode == Mode::Lockstep && law == Law::Adrc,
            startup_timeout_s: rt.startup_timeout_s,
            state_gate: TickGate::new(),
            recent: [
                RecentEstimates::new(ESTIMATES_KEPT),
                RecentEstimates::new(ESTIMATES_KEPT),
            ],
            standby: Standby::new(),
            chosen: None,
            standby_since_ns: None,
            replica: Replica::A,
            pending: None,
            phase: Phase::Idle,
        }
    }

    /// The protocol of replica `replica` of the controller (`--replica`).
    #[must_use]
    pub fn with_replica(mut self, replica: Replica) -> TickProtocol {
        self.replica = replica;
        self
    }

    /// The observer replica that serves now, and the counts of who served.
    #[must_use]
    pub fn serving_observer(&self) -> (Replica, Served) {
        (self.standby.serving(), self.standby.served())
    }

    /// Whether this run waits for its inputs (lockstep with law (16)).
    #[must_use]
    pub fn waits_for_inputs(&self) -> bool {
        self.waits_for_inputs
    }

    /// A State arrived at `received_ns` (CLOCK_MONOTONIC). NaN/Inf, another epoch's that is no
    /// restart, duplicates and ticks out of order are rejected and counted
    /// ([`adrc_common::gate`]); an admitted State replaces any one not answered yet (the
    /// controller answers the current tick, not old ones).
    pub fn on_state(&mut self, state: State, received_ns: u64) -> Decision {
        let (epoch, k) = (state.header.epoch, state.header.tick);
        if let Verdict::Reject(why) = self.state_gate.admit(epoch, k, state.is_finite()) {
            return Decision::Reject(why);
        }
        self.pending = Some(Pending { state, received_ns });
        self.chosen = None;
        self.standby_since_ns = None;
        // Tick 0 starts an epoch (the first run, or a restarted plant). Torque samples are not
        // kept for late joiners: an observer that subscribes after Torque(0) would never
        // produce Estimate(1) and lockstep would stall, so the epoch starts only once plant,
        // observer and monitor all listen.
        self.phase = if self.waits_for_inputs && k == 0 {
            Phase::Subscribers
        } else {
            Phase::TakeEstimates
        };
        self.decision()
    }

    /// Until when (CLOCK_MONOTONIC) to wait for the Torque subscribers, starting at `now_ns`:
    /// `startup_timeout_s` later.
    #[must_use]
    pub fn subscriber_deadline_ns(&self, now_ns: u64) -> u64 {
        now_ns + (self.startup_timeout_s * 1e9) as u64
    }

    /// The subscriber wait ended with the roles `missing` still absent: none missing moves on;
    /// any missing is an error, since lockstep cannot run without them.
    pub fn on_subscribers(&mut self, missing: &[Role]) -> anyhow::Result<Decision> {
        if !missing.is_empty() {
            anyhow::bail!(
                "lockstep needs plant, observer and monitor on Torque; no subscriber of the {} \
                 connected within {} s",
                role_names(missing),
                self.startup_timeout_s
            );
        }
        if self.phase == Phase::Subscribers {
            self.phase = Phase::TakeEstimates;
        }
        Ok(self.decision())
    }

    /// An estimate arrived. It is judged against the epoch of the last admitted State: NaN/Inf,
    /// another epoch's (an observer still answering an earlier plant), and anything not newer
    /// than what is kept are rejected and counted, and never satisfy a wait. Before any State
    /// it is ignored (the shell takes estimates only after a State).
    pub fn on_estimate(&mut self, estimate: Estimate) -> Decision {
        if let Some(epoch) = self.state_gate.epoch() {
            self.recent[estimate.replica().index()].keep(estimate, epoch);
        }
        if self.phase == Phase::Estimate && self.has_own_estimate() {
            self.ready(false);
        }
        self.decision()
    }

    /// Lockstep, waiting for `Estimate(k)`, at `now_ns`: until when to wait before the next
    /// look — the end of the shell's slice `slice_end_ns`, or the failover once the standby
    /// observer's `Estimate(k)` has waited [`LOCKSTEP_FAILOVER_NS`] for the serving one's.
    pub fn estimate_wait_until_ns(&mut self, now_ns: u64, slice_end_ns: u64) -> u64 {
        if self.phase == Phase::Estimate && self.standby_has_own_estimate() {
            let since = *self.standby_since_ns.get_or_insert(now_ns);
            return slice_end_ns.min(since + LOCKSTEP_FAILOVER_NS);
        }
        slice_end_ns
    }

    /// Lockstep, the wait for the serving observer's `Estimate(k)` timed out at `now_ns`:
    /// compute with the standby's once the failover is due (a failover), else wait on.
    pub fn estimate_wait_timed_out(&mut self, now_ns: u64) -> Decision {
        let due = self
            .standby_since_ns
            .is_some_and(|t| now_ns >= t + LOCKSTEP_FAILOVER_NS);
        if self.phase == Phase::Estimate && due && self.standby_has_own_estimate() {
            self.ready(true);
        }
        self.decision()
    }

    /// The estimates queued when the State was admitted have all been passed to
    /// [`Self::on_estimate`]: compute now, or (lockstep, law (16), k > 0) wait for
    /// `Estimate(k)`, which the observer computes from Torque(k−1) while the plant integrates.
    pub fn estimates_taken(&mut self) -> Decision {
        if self.phase == Phase::TakeEstimates {
            let tick = self.pending.as_ref().map_or(0, |p| p.state.header.tick);
            if self.waits_for_inputs && tick > 0 && !self.has_own_estimate() {
                self.phase = Phase::Estimate;
            } else {
                // Realtime never waits: a serving observer without Estimate(k) is given up on.
                self.ready(!self.waits_for_inputs);
            }
        }
        self.decision()
    }

    /// The pending State's inputs are complete: chooses its estimate. `given_up`: the serving
    /// observer's `Estimate(k)` is not to be waited for, so the standby's (in sync) serves.
    fn ready(&mut self, given_up: bool) {
        self.phase = Phase::Ready;
        let Some(p) = self.pending.as_ref() else {
            return;
        };
        let (epoch, k) = (p.state.header.epoch, p.state.header.tick);
        self.standby.begin(epoch, k);
        let serving = self.standby.serving();
        // The other replica's copies of earlier ticks that came after those ticks' choice
        // (a copy already compared is a duplicate to the choice, and ignored).
        for late in self.recent[serving.other().index()].older_than(epoch, k) {
            self.standby.offer(*late);
        }
        for r in Replica::ALL {
            if let Some(e) = self.recent[r.index()].get(epoch, k) {
                self.standby.offer(*e);
            }
        }
        self.chosen = match self.standby.choice(given_up) {
            Some(r) => Some(self.standby.take(r)),
            // No Estimate(k) to serve: the serving observer's newest older one (it may be too
            // old to use: the law judges its age).
            None => self.recent[self.standby.serving().index()]
                .newest_for(epoch, k)
                .copied(),
        };
    }

    /// The decision for the State being answered.
    #[must_use]
    pub fn decision(&self) -> Decision {
        match (self.phase, self.pending.as_ref()) {
            (Phase::Idle, _) | (_, None) => Decision::NextState,
            (Phase::Subscribers, _) => Decision::WaitForSubscribers,
            (Phase::TakeEstimates, _) => Decision::TakeEstimates,
            (Phase::Estimate, Some(p)) => Decision::WaitForEstimate(p.state.header.tick),
            (Phase::Ready, Some(_)) => Decision::Compute {
                estimate_tick: self.inputs().and_then(|(_, e)| e).map(|e| e.header.tick),
            },
        }
    }

    /// On [`Decision::Compute`], the inputs of [`crate::Controller::on_state`]: the State and
    /// the newest estimate of its epoch with tick ≤ k (estimates for k + 1 may already have
    /// arrived; they are computed in parallel with the plant's step).
    #[must_use]
    pub fn inputs(&self) -> Option<(&State, Option<&Estimate>)> {
        let p = self
            .pending
            .as_ref()
            .filter(|_| self.phase == Phase::Ready)?;
        Some((&p.state, self.chosen.as_ref()))
    }

    /// `Torque(k)` as published, from the controller's output `torque`: the State's publish and
    /// receive times, the rejections of both gates (States and estimates) so far, the
    /// publication time `publish_ns` and the compute time since `compute_start_ns` (the
    /// controller's own time starts once its inputs are complete, not while it waited). Ends
    /// the tick.
    pub fn stamp(&mut self, mut torque: Torque, compute_start_ns: u64, publish_ns: u64) -> Torque {
        if let Some(p) = self.pending.take() {
            torque.state_publish_ns = p.state.header.publish_ns;
            torque.state_receive_ns = p.received_ns;
            // State(k) says whose torque the plant applied last: that replica's Torque(k) is
            // the one the observers integrate (the plant takes it unless it fails over).
            let served_by = if p.state.header.flags & flags::SERVED_BY_B != 0 {
                Replica::B
            } else {
                Replica::A
            };
            if served_by == self.replica {
                torque.header.flags |= flags::FROM_SERVING;
            }
        }
        torque.header.rejected_samples = self.rejected() as u32;
        torque.header.publish_ns = publish_ns;
        torque.header.flags |= self.replica.flag();
        if self.chosen.is_some_and(|e| e.replica() == Replica::B) {
            torque.header.flags |= flags::ESTIMATE_FROM_B;
        }
        torque.compute_ns = publish_ns.saturating_sub(compute_start_ns);
        self.phase = Phase::Idle;
        torque
    }

    /// Samples rejected so far: States and estimates.
    #[must_use]
    pub fn rejected(&self) -> u64 {
        self.state_gate.rejected().total() + self.recent.iter().map(|r| r.rejected()).sum::<u64>()
    }

    /// Whether the serving observer's `Estimate(k)` of the pending State's epoch has arrived.
    fn has_own_estimate(&self) -> bool {
        self.replica_has_own_estimate(self.standby.serving())
    }

    /// Whether the standby observer's `Estimate(k)` has arrived and it is in sync.
    fn standby_has_own_estimate(&self) -> bool {
        let other = self.standby.serving().other();
        self.standby.in_sync(other) && self.replica_has_own_estimate(other)
    }

    fn replica_has_own_estimate(&self, r: Replica) -> bool {
        self.pending
            .as_ref()
            .is_some_and(|p| self.recent[r.index()].has(p.state.header.epoch, p.state.header.tick))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Controller;
    use adrc_common::flags;
    use adrc_common::gate::NEW_EPOCH_MAX_TICK;
    use adrc_common::sample::Header;
    use proptest::prelude::*;

    const EPOCH: u64 = 1_000;

    fn config(mode: Mode) -> Config {
        let mut c = Config::default();
        c.runtime.mode = mode;
        c
    }

    fn lockstep() -> TickProtocol {
        TickProtocol::new(&config(Mode::Lockstep), Law::Adrc)
    }

    fn state(epoch: u64, tick: u64) -> State {
        State {
            header: Header {
                epoch,
                tick,
                publish_ns: 10 * tick + 1,
                ..Header::default()
            },
            q: [1.0, 0.0, 0.0, 0.0],
            ..State::default()
        }
    }

    fn estimate(epoch: u64, tick: u64) -> Estimate {
        Estimate {
            header: Header {
                epoch,
                tick,
                flags: flags::WARM,
                ..Header::default()
            },
            zeta_hat_nm: [1e-4, 0.0, 0.0],
            ..Estimate::default()
        }
    }

    /// Takes `queued` as the queue drained after the State, as the shell does.
    fn take(p: &mut TickProtocol, queued: &[Estimate]) -> Decision {
        assert_eq!(p.decision(), Decision::TakeEstimates);
        for e in queued {
            assert_eq!(p.on_estimate(*e), Decision::TakeEstimates);
        }
        p.estimates_taken()
    }

    /// Computes and stamps the torque of the pending State, ending its tick.
    fn answer(p: &mut TickProtocol) -> Torque {
        let (s, e) = p.inputs().expect("a State ready to answer");
        let torque = Controller::new(&Config::default(), Law::Adrc)
            .unwrap()
            .on_state(s, e);
        p.stamp(torque, 0, 0)
    }

    /// Answers tick 0 of `epoch` in lockstep (subscribers present, no estimate yet).
    fn start_epoch(p: &mut TickProtocol, epoch: u64) {
        assert_eq!(p.on_state(state(epoch, 0), 0), Decision::WaitForSubscribers);
        assert_eq!(p.on_subscribers(&[]).unwrap(), Decision::TakeEstimates);
        assert_eq!(
            take(p, &[]),
            Decision::Compute {
                estimate_tick: None
            }
        );
        answer(p);
    }

    #[test]
    fn reads_the_run_from_the_config() {
        let p = lockstep();
        assert!(p.waits_for_inputs());
        assert_eq!(p.decision(), Decision::NextState);
        assert_eq!(p.inputs(), None);
        assert_eq!(p.rejected(), 0);
        // Default startup timeout 10 s.
        assert_eq!(p.subscriber_deadline_ns(5), 5 + 10_000_000_000);
        let pd = TickProtocol::new(&config(Mode::Lockstep), Law::QuaternionPd);
        assert!(!pd.waits_for_inputs());
        let rt = TickProtocol::new(&config(Mode::Realtime), Law::Adrc);
        assert!(!rt.waits_for_inputs());
    }

    #[test]
    fn lockstep_waits_for_the_subscribers_at_tick_0_then_for_estimate_k() {
        let mut p = lockstep();
        assert_eq!(p.on_state(state(EPOCH, 0), 5), Decision::WaitForSubscribers);
        // Nothing to compute before the subscribers are there.
        assert_eq!(p.inputs(), None);
        assert_eq!(p.on_subscribers(&[]).unwrap(), Decision::TakeEstimates);
        assert_eq!(
            take(&mut p, &[]),
            Decision::Compute {
                estimate_tick: None
            }
        );
        let t = answer(&mut p);
        assert_eq!((t.header.tick, t.header.epoch), (0, EPOCH));
        assert_eq!(p.decision(), Decision::NextState);

        // Tick 1: Estimate(1) not there yet; an Estimate(0) does not do.
        assert_eq!(p.on_state(state(EPOCH, 1), 15), Decision::TakeEstimates);
        assert_eq!(
            take(&mut p, &[estimate(EPOCH, 0)]),
            Decision::WaitForEstimate(1)
        );
        assert_eq!(p.inputs(), None);
        assert_eq!(
            p.on_estimate(estimate(EPOCH, 1)),
            Decision::Compute {
                estimate_tick: Some(1)
            }
        );
        answer(&mut p);

        // Tick 2: Estimate(2) already queued: no wait.
        p.on_state(state(EPOCH, 2), 25);
        assert_eq!(
            take(&mut p, &[estimate(EPOCH, 2)]),
            Decision::Compute {
                estimate_tick: Some(2)
            }
        );
        // Tick 0 is waited for only once per epoch: no subscriber wait after it.
        answer(&mut p);
        assert_eq!(p.rejected(), 0);
    }

    #[test]
    fn missing_subscribers_stop_lockstep() {
        let mut p = lockstep();
        p.on_state(state(EPOCH, 0), 0);
        let e = p
            .on_subscribers(&[Role::Observer, Role::Monitor])
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "lockstep needs plant, observer and monitor on Torque; no subscriber of the observer \
             and monitor connected within 10 s"
        );
        assert_eq!(p.decision(), Decision::WaitForSubscribers);
    }

    #[test]
    fn picks_the_newest_estimate_not_from_the_future() {
        let mut p = lockstep();
        start_epoch(&mut p, EPOCH);
        p.on_state(state(EPOCH, 5), 0);
        // Estimate(6) is computed while the plant integrates tick 5 and may come first.
        let queued = [
            estimate(EPOCH, 3),
            estimate(EPOCH, 4),
            estimate(EPOCH, 5),
            estimate(EPOCH, 6),
        ];
        assert_eq!(
            take(&mut p, &queued),
            Decision::Compute {
                estimate_tick: Some(5)
            }
        );
        let (s, e) = p.inputs().unwrap();
        assert_eq!(s.header.tick, 5);
        assert_eq!(e.unwrap().header.tick, 5);
        let t = answer(&mut p);
        assert_eq!(t.estimate_tick, 5);
        // Tick 6: the early Estimate(6) is there already.
        p.on_state(state(EPOCH, 6), 0);
        assert_eq!(
            take(&mut p, &[]),
            Decision::Compute {
                estimate_tick: Some(6)
            }
        );
    }

    #[test]
    fn stale_out_of_order_and_nan_states_are_rejected_and_counted() {
        let mut p = lockstep();
        start_epoch(&mut p, EPOCH);
        p.on_state(state(EPOCH, 3), 0);
        take(&mut p, &[estimate(EPOCH, 3)]);
        answer(&mut p);

        let mut nan = state(EPOCH, 4);
        nan.omega_rad_s[1] = f64::NAN;
        let mut inf = state(EPOCH, 4);
        inf.q[0] = f64::INFINITY;
        let cases = [
            (state(EPOCH, 3), Rejection::OutOfOrder),
            (state(EPOCH, 2), Rejection::OutOfOrder),
            (nan, Rejection::NonFinite),
            (inf, Rejection::NonFinite),
            (state(EPOCH - 1, 4), Rejection::StaleEpoch),
            // A newer epoch deep into a run is no restart.
            (
                state(EPOCH + 1, NEW_EPOCH_MAX_TICK + 1),
                Rejection::ImplausibleEpoch,
            ),
        ];
        for (i, (s, why)) in cases.into_iter().enumerate() {
            assert_eq!(p.on_state(s, 0), Decision::Reject(why), "case {i}");
            assert_eq!(p.decision(), Decision::NextState);
            assert_eq!(p.rejected(), i as u64 + 1);
        }
        // The stream did not move: State(4) of the epoch is still answered.
        assert_eq!(p.on_state(state(EPOCH, 4), 0), Decision::TakeEstimates);
    }

    #[test]
    fn a_rejected_state_leaves_the_pending_one() {
        let mut p = lockstep();
        start_epoch(&mut p, EPOCH);
        p.on_state(state(EPOCH, 1), 0);
        assert_eq!(take(&mut p, &[]), Decision::WaitForEstimate(1));
        assert_eq!(
            p.on_state(state(EPOCH, 1), 0),
            Decision::Reject(Rejection::OutOfOrder)
        );
        assert_eq!(p.decision(), Decision::WaitForEstimate(1));
    }

    #[test]
    fn estimates_of_another_epoch_are_ignored_and_counted() {
        let mut p = lockstep();
        start_epoch(&mut p, EPOCH);
        p.on_state(state(EPOCH, 1), 0);
        // An observer still answering the previous plant: its Estimate(1) is not ours.
        assert_eq!(
            take(&mut p, &[estimate(EPOCH - 1, 1)]),
            Decision::WaitForEstimate(1)
        );
        assert_eq!(
            p.on_estimate(estimate(EPOCH - 1, 2)),
            Decision::WaitForEstimate(1)
        );
        // A NaN Estimate(1) of the right epoch does not satisfy it either.
        let mut nan = estimate(EPOCH, 1);
        nan.eta2[0] = f64::NAN;
        assert_eq!(p.on_estimate(nan), Decision::WaitForEstimate(1));
        assert_eq!(p.rejected(), 3);
        assert_eq!(
            p.on_estimate(estimate(EPOCH, 1)),
            Decision::Compute {
                estimate_tick: Some(1)
            }
        );
        assert_eq!(
            p.on_estimate(estimate(EPOCH, 1)),
            Decision::Compute {
                estimate_tick: Some(1)
            }
        );
        assert_eq!(p.rejected(), 4);
    }

    #[test]
    fn a_new_epoch_restarts_the_handshake() {
        let mut p = lockstep();
        start_epoch(&mut p, EPOCH);
        for k in 1..=3 {
            p.on_state(state(EPOCH, k), 0);
            take(&mut p, &[estimate(EPOCH, k)]);
            answer(&mut p);
        }
        // The plant restarted: tick 0 of a newer epoch waits for the subscribers again (a
        // restarted observer must be listening before Torque(0)).
        let next = EPOCH + 500;
        assert_eq!(p.on_state(state(next, 0), 0), Decision::WaitForSubscribers);
        assert_eq!(p.on_subscribers(&[]).unwrap(), Decision::TakeEstimates);
        // Estimates of the old epoch that were still queued are refused and counted.
        assert_eq!(
            take(&mut p, &[estimate(EPOCH, 4)]),
            Decision::Compute {
                estimate_tick: None
            }
        );
        assert_eq!(p.rejected(), 1);
        let t = answer(&mut p);
        assert_eq!((t.header.epoch, t.header.tick), (next, 0));
        assert_eq!(t.estimate_tick, u64::MAX);
        // Tick 1 of the new epoch waits for its own Estimate(1), not the old run's.
        p.on_state(state(next, 1), 0);
        assert_eq!(
            take(&mut p, &[estimate(EPOCH, 5)]),
            Decision::WaitForEstimate(1)
        );
        assert_eq!(
            p.on_estimate(estimate(next, 1)),
            Decision::Compute {
                estimate_tick: Some(1)
            }
        );
        answer(&mut p);
        // The old run's States are stale now.
        assert_eq!(
            p.on_state(state(EPOCH, 6), 0),
            Decision::Reject(Rejection::StaleEpoch)
        );
        assert_eq!(p.rejected(), 3);
    }

    #[test]
    fn a_controller_joining_mid_run_waits_for_estimate_k_but_not_for_subscribers() {
        // A restarted controller's first State is deep into the run: it starts no epoch.
        let mut p = lockstep();
        assert_eq!(p.on_state(state(EPOCH, 5_000), 0), Decision::TakeEstimates);
        assert_eq!(take(&mut p, &[]), Decision::WaitForEstimate(5_000));
    }

    #[test]
    fn law_17_never_waits_for_estimates() {
        let mut p = TickProtocol::new(&config(Mode::Lockstep), Law::QuaternionPd);
        // Not for the subscribers at tick 0 either: it needs no observer.
        assert_eq!(p.on_state(state(EPOCH, 0), 0), Decision::TakeEstimates);
        assert_eq!(
            take(&mut p, &[]),
            Decision::Compute {
                estimate_tick: None
            }
        );
        answer(&mut p);
        for k in 1..5 {
            assert_eq!(p.on_state(state(EPOCH, k), 0), Decision::TakeEstimates);
            assert_eq!(
                take(&mut p, &[]),
                Decision::Compute {
                    estimate_tick: None
                }
            );
            answer(&mut p);
        }
        // Estimates are still judged and counted (the header reports every rejection).
        p.on_state(state(EPOCH, 5), 0);
        let mut nan = estimate(EPOCH, 5);
        nan.zeta_hat_nm[0] = f64::NAN;
        take(&mut p, &[nan]);
        assert_eq!(answer(&mut p).header.rejected_samples, 1);
    }

    #[test]
    fn realtime_never_waits() {
        let mut p = TickProtocol::new(&config(Mode::Realtime), Law::Adrc);
        assert_eq!(p.on_state(state(EPOCH, 0), 0), Decision::TakeEstimates);
        assert_eq!(
            take(&mut p, &[]),
            Decision::Compute {
                estimate_tick: None
            }
        );
        answer(&mut p);
        // No estimate yet: compute without one (the law drops the feedforward).
        p.on_state(state(EPOCH, 1), 0);
        assert_eq!(
            take(&mut p, &[]),
            Decision::Compute {
                estimate_tick: None
            }
        );
        answer(&mut p);
        p.on_state(state(EPOCH, 2), 0);
        take(&mut p, &[estimate(EPOCH, 1)]);
        answer(&mut p);
        // Without Estimate(k) the newest older one is offered (the controller judges its age).
        p.on_state(state(EPOCH, 7), 0);
        assert_eq!(
            take(&mut p, &[]),
            Decision::Compute {
                estimate_tick: Some(1)
            }
        );
        // A restarted plant in realtime: no subscriber wait.
        answer(&mut p);
        assert_eq!(p.on_state(state(EPOCH + 1, 0), 0), Decision::TakeEstimates);
    }

    #[test]
    fn the_torque_header_counts_both_gates_rejections() {
        let mut p = lockstep();
        start_epoch(&mut p, EPOCH);
        // Two refused States, three refused estimates.
        p.on_state(state(EPOCH, 0), 0);
        p.on_state(state(EPOCH - 1, 1), 0);
        assert_eq!(p.on_state(state(EPOCH, 1), 0), Decision::TakeEstimates);
        let mut nan = estimate(EPOCH, 1);
        nan.omega_e_hat_rad_s[2] = f64::INFINITY;
        take(&mut p, &[nan, estimate(EPOCH + 1, 1), estimate(EPOCH, 1)]);
        p.on_estimate(estimate(EPOCH, 0));
        let t = answer(&mut p);
        assert_eq!(t.header.rejected_samples, 5);
        // Cumulative: the next Torque reports them again, plus new ones.
        p.on_state(state(EPOCH, 1), 0);
        p.on_state(state(EPOCH, 2), 0);
        take(&mut p, &[estimate(EPOCH, 2)]);
        assert_eq!(answer(&mut p).header.rejected_samples, 6);
    }

    #[test]
    fn stamp_adds_the_timing_and_keeps_the_law_output() {
        let mut p = lockstep();
        start_epoch(&mut p, EPOCH);
        let s = state(EPOCH, 1);
        p.on_state(s, 1_234);
        take(&mut p, &[estimate(EPOCH, 1)]);
        let (s_in, e_in) = p.inputs().unwrap();
        assert_eq!(*s_in, s);
        let mut controller = Controller::new(&Config::default(), Law::Adrc).unwrap();
        let computed = controller.on_state(s_in, e_in);
        let t = p.stamp(computed, 2_000, 2_350);
        assert_eq!(t.state_publish_ns, s.header.publish_ns);
        assert_eq!(t.state_receive_ns, 1_234);
        assert_eq!(t.header.publish_ns, 2_350);
        assert_eq!(t.compute_ns, 350);
        assert_eq!(t.header.rejected_samples, 0);
        // Everything else is the law's, untouched.
        let mut expected = computed;
        expected.state_publish_ns = t.state_publish_ns;
        expected.state_receive_ns = t.state_receive_ns;
        expected.header.publish_ns = t.header.publish_ns;
        expected.compute_ns = t.compute_ns;
        // State(1) says the plant applied replica a's torque (no SERVED_BY_B): replica a
        // marks its copy as the one the observers integrate.
        expected.header.flags |= flags::FROM_SERVING;
        assert_eq!(t, expected);
        let mut b = lockstep().with_replica(Replica::B);
        start_epoch(&mut b, EPOCH);
        b.on_state(s, 1_234);
        take(&mut b, &[estimate(EPOCH, 1)]);
        let tb = b.stamp(computed, 2_000, 2_350);
        assert_eq!(
            tb.header.flags & flags::FROM_SERVING,
            0,
            "b was not applied last"
        );
        let mut served_b = state(EPOCH, 2);
        served_b.header.flags |= flags::SERVED_BY_B;
        b.on_state(served_b, 2_234);
        take(&mut b, &[estimate(EPOCH, 2)]);
        let tb = b.stamp(computed, 3_000, 3_350);
        assert_ne!(
            tb.header.flags & flags::FROM_SERVING,
            0,
            "b was applied last"
        );
        // The tick is over: nothing to compute until the next State.
        assert_eq!(p.decision(), Decision::NextState);
        assert_eq!(p.inputs(), None);
    }

    #[test]
    fn estimates_before_any_state_are_ignored() {
        let mut p = lockstep();
        assert_eq!(p.on_estimate(estimate(EPOCH, 1)), Decision::NextState);
        assert_eq!(p.rejected(), 0);
        assert_eq!(p.estimates_taken(), Decision::NextState);
    }

    /// An event the shell may pass on: a State or an estimate (epoch offset, tick, finite).
    #[derive(Debug, Clone, Copy)]
    enum Event {
        State(u64, u64, bool),
        Estimate(u64, u64, bool),
    }

    fn event() -> impl Strategy<Value = Event> {
        let fields = (0u64..3, 0u64..12, prop::bool::weighted(0.9));
        prop_oneof![
            fields.clone().prop_map(|(e, k, f)| Event::State(e, k, f)),
            fields.prop_map(|(e, k, f)| Event::Estimate(e, k, f)),
        ]
    }

    proptest! {
        /// Whatever arrives, in any order: realtime and law (17) never wait; lockstep law (16)
        /// computes tick k > 0 only once Estimate(k) of the State's epoch arrived; the estimate
        /// offered is of the State's epoch and not from the future; the header counts every
        /// rejection of both gates.
        #[test]
        fn decisions_follow_the_protocol(
            events in prop::collection::vec(event(), 0..60),
            lockstep_run in any::<bool>(),
            adrc in any::<bool>(),
        ) {
            let mode = if lockstep_run { Mode::Lockstep } else { Mode::Realtime };
            let law = if adrc { Law::Adrc } else { Law::QuaternionPd };
            let mut p = TickProtocol::new(&config(mode), law);
            let waits = lockstep_run && adrc;
            let (mut states_refused, mut offered) = (0u64, Vec::new());
            for ev in events {
                let decision = match ev {
                    Event::State(e, k, finite) => {
                        let mut s = state(EPOCH + e, k);
                        if !finite {
                            s.q[2] = f64::NAN;
                        }
                        let d = p.on_state(s, 0);
                        if let Decision::Reject(_) = d {
                            states_refused += 1;
                            continue;
                        }
                        let mut d = d;
                        if d == Decision::WaitForSubscribers {
                            prop_assert!(waits && k == 0);
                            d = p.on_subscribers(&[]).unwrap();
                        }
                        prop_assert_eq!(d, Decision::TakeEstimates);
                        p.estimates_taken()
                    }
                    Event::Estimate(e, k, finite) => {
                        let mut est = estimate(EPOCH + e, k);
                        if !finite {
                            est.eta2[1] = f64::INFINITY;
                        }
                        if finite {
                            offered.push((EPOCH + e, k));
                        }
                        p.on_estimate(est)
                    }
                };
                prop_assert!(waits || !matches!(decision, Decision::WaitForEstimate(_)));
                if let Decision::Compute { estimate_tick } = decision {
                    let (s, e) = p.inputs().unwrap();
                    let (epoch, k) = (s.header.epoch, s.header.tick);
                    prop_assert_eq!(estimate_tick, e.map(|e| e.header.tick));
                    if let Some(e) = e {
                        prop_assert!(e.header.epoch == epoch && e.header.tick <= k);
                    }
                    if waits && k > 0 {
                        prop_assert!(offered.contains(&(epoch, k)));
                        prop_assert_eq!(estimate_tick, Some(k));
                    }
                    let t = p.stamp(Torque::default(), 0, 0);
                    prop_assert_eq!(u64::from(t.header.rejected_samples), p.rejected());
                    prop_assert_eq!(p.state_gate.rejected().total(), states_refused);
                }
            }
        }
    }
}
