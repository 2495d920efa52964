//! The plant's tick protocol, pure (no IPC, no clock reads): what `State(k)` carries, when
//! lockstep flow control waits for the monitor, which `Torque` samples are admitted, and what
//! is applied after the wait (fresh torque, hold, failsafe).
//!
//! The process shell (`main.rs`) owns the node, the streams, the clock and the sleeping; per
//! tick k it calls, in order: [`TickProtocol::on_progress`] and
//! [`TickProtocol::must_wait_for_monitor`] (lockstep), [`TickProtocol::stamp`] on the plant's
//! state before publishing it, [`TickProtocol::admit`] on every Torque that arrives until one
//! is accepted or the [`TickProtocol::torque_deadline_ns`] passes, then
//! [`TickProtocol::after_wait`], which moves on to tick k + 1.
//!
//! ```
//! use adrc_common::config::Config;
//! use adrc_plant::protocol::{TickProtocol, TickTiming};
//! use adrc_plant::Plant;
//!
//! let config = Config::default();
//! let mut protocol = TickProtocol::new(7, &config);
//! let plant = Plant::new(&config).unwrap();
//! let state = protocol.stamp(plant.state(), TickTiming::default());
//! assert_eq!(state.header.epoch, 7);
//! let act = protocol.after_wait(None, 0, 0); // nothing arrived: hold the last torque
//! assert_ne!(act.flags & adrc_common::flags::TORQUE_HELD, 0);
//! ```

use std::time::{SystemTime, UNIX_EPOCH};

use adrc_common::config::{Config, Mode};
use adrc_common::flags;
use adrc_common::replica::{Offered, Replica, Replicated, Served, Standby};
use adrc_common::sample::{State, Torque};
use adrc_ipc::service::{role_names, Progress};
use adrc_ipc::Role;

use crate::actuation::{Actuation, TorqueHold};
use crate::schedule::Slot;

/// Flow control keeps this many ticks of the monitor's queues in reserve.
const MONITOR_RESERVE_TICKS: u64 = 64;

/// Lockstep has no deadline: once the standby controller's `Torque(k)` is there, the plant
/// waits this much longer for the serving one's before it fails over (docs/design.md, Hot
/// standby): longer than any descheduling a live controller sees here, so a slow replica is
/// not mistaken for a dead one. The observers wait as long ([`adrc_common::replica::ServedCopy`]).
pub use adrc_common::replica::LOCKSTEP_FAILOVER_NS;

/// How tick k started against the realtime schedule (all zero in lockstep).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct TickTiming {
    /// How late the tick started: wake-up after its due time plus any slip, ns.
    pub lateness_ns: u64,
    /// The schedule was re-anchored at this tick ([`flags::SCHEDULE_SLIPPED`]).
    pub slipped: bool,
}

impl TickTiming {
    /// The timing of a realtime tick that was due at `slot` and started at `woke_ns`.
    #[must_use]
    pub fn realtime(slot: Slot, woke_ns: u64) -> TickTiming {
        TickTiming {
            lateness_ns: woke_ns.saturating_sub(slot.due_ns) + slot.slipped_ns.unwrap_or(0),
            slipped: slot.slipped_ns.is_some(),
        }
    }
}

/// The verdict on a `Torque` received while waiting for `Torque(k)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Admission {
    /// Finite, of this epoch, for tick k: applied.
    Accept,
    /// Contains NaN/Inf.
    NonFinite,
    /// From another plant epoch (a controller still answering an earlier plant).
    WrongEpoch,
    /// For another tick than k (an answer that came after its deadline, or a duplicate).
    WrongTick,
}

/// The plant's side of the loop protocol for one epoch (one run of the process).
#[derive(Debug, Clone)]
pub struct TickProtocol {
    epoch: u64,
    last_tick: u64,
    window: u64,
    lockstep: bool,
    period_s: f64,
    period_ns: u64,
    deadline_ns: u64,
    startup_timeout_s: f64,
    tick: u64,
    hold: TorqueHold,
    rejected: u64,
    prev_latency_ns: u64,
    monitor_tick: Option<u64>,
    /// Which controller replica's `Torque(k)` to apply (one replica alone always serves).
    standby: Standby<Torque>,
    /// The replica whose torque is applied over the current interval (none: held or zero).
    applied_from: Option<Replica>,
    /// When the standby's `Torque(k)` arrived, while the serving one's had not (lockstep
    /// failover timer).
    standby_since_ns: Option<u64>,
    /// A Torque of replica B was seen: the run has a standby controller.
    standby_seen: bool,
}

impl TickProtocol {
    /// The protocol of the run `config` describes, for the epoch `epoch`, at tick 0.
    #[must_use]
    pub fn new(epoch: u64, config: &Config) -> TickProtocol {
        let rt = &config.runtime;
        let period_ns = (config.scenario.period_s * 1e9).round() as u64;
        TickProtocol {
            epoch,
            last_tick: config.scenario.horizon_ticks(),
            window: rt
                .monitor_buffer_ticks
                .saturating_sub(MONITOR_RESERVE_TICKS)
                .max(1),
            lockstep: rt.mode == Mode::Lockstep,
            period_s: config.scenario.period_s,
            period_ns,
            startup_timeout_s: rt.startup_timeout_s,
            deadline_ns: (rt.deadline_fraction * period_ns as f64) as u64,
            tick: 0,
            hold: TorqueHold::new(rt.hold_ticks),
            rejected: 0,
            prev_latency_ns: 0,
            monitor_tick: None,
            standby: {
                let mut s = Standby::new();
                s.begin(epoch, 0);
                s
            },
            applied_from: None,
            standby_since_ns: None,
            standby_seen: false,
        }
    }

    /// This run's epoch.
    #[must_use]
    pub fn epoch(&self) -> u64 {
        self.epoch
    }

    /// The tick whose State is published next (or was just published).
    #[must_use]
    pub fn tick(&self) -> u64 {
        self.tick
    }

    /// The run's last tick, the one flagged [`flags::END_OF_RUN`].
    #[must_use]
    pub fn last_tick(&self) -> u64 {
        self.last_tick
    }

    /// Whether the current tick is the last one (nothing is awaited or integrated after it).
    #[must_use]
    pub fn is_last_tick(&self) -> bool {
        self.tick == self.last_tick
    }

    /// The control period h, ns.
    #[must_use]
    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }

    /// Until when, CLOCK_MONOTONIC, the plant waits for the State subscribers before tick 0:
    /// `startup_timeout_s` after its epoch (its start time).
    #[must_use]
    pub fn startup_deadline_ns(&self) -> u64 {
        self.epoch + (self.startup_timeout_s * 1e9) as u64
    }

    /// Whether the run is lockstep (flow control, no deadline) rather than realtime.
    #[must_use]
    pub fn lockstep(&self) -> bool {
        self.lockstep
    }

    /// How far (ticks) lockstep may run ahead of the monitor: its queues less a reserve.
    #[must_use]
    pub fn window(&self) -> u64 {
        self.window
    }

    /// Samples rejected so far (reported in every State's header).
    #[must_use]
    pub fn rejected(&self) -> u64 {
        self.rejected
    }

    /// The line that announces the run before tick 0, due at `t0_ns` on CLOCK_MONOTONIC, given
    /// the time now on the wall clock (`wall_now`) and on CLOCK_MONOTONIC (`now_ns`): the tick's
    /// time on both clocks.
    #[must_use]
    pub fn banner(&self, t0_ns: u64, wall_now: SystemTime, now_ns: u64) -> String {
        let wall_ns = wall_now
            .duration_since(UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as u64);
        let t0_wall_ns = wall_ns + t0_ns.saturating_sub(now_ns);
        let mode = if self.lockstep {
            "lockstep"
        } else {
            "realtime"
        };
        format!(
            "epoch {}: ticks 0..={}, period {} s ({mode}), tick 0 at monotonic {t0_ns} ns, \
             realtime {t0_wall_ns} ns",
            self.epoch, self.last_tick, self.period_s
        )
    }

    /// Starting with the State subscribers `missing` absent after the startup timeout: none
    /// missing is fine; realtime runs without them (a warning to print); lockstep cannot.
    pub fn without_subscribers(&self, missing: &[Role]) -> anyhow::Result<Option<String>> {
        if missing.is_empty() {
            return Ok(None);
        }
        let missing = role_names(missing);
        if self.lockstep {
            anyhow::bail!(
                "lockstep needs the controller and the monitor; no State subscriber of the \
                 {missing} connected within {} s",
                self.startup_timeout_s
            );
        }
        Ok(Some(format!(
            "starting without the {missing} subscribed to State"
        )))
    }

    /// Takes the monitor's progress into account; returns whether it was of this epoch
    /// (progress of another epoch is ignored).
    pub fn on_progress(&mut self, progress: Progress) -> bool {
        let ours = progress.epoch == self.epoch;
        if ours {
            self.monitor_tick = Some(progress.tick);
        }
        ours
    }

    /// Lockstep flow control: whether the current tick must wait for the monitor, i.e. it is
    /// past the first window and the monitor (of this epoch) is more than a window behind.
    #[must_use]
    pub fn must_wait_for_monitor(&self) -> bool {
        let k = self.tick;
        // With a standby every tick puts two Torques (and two Estimates) in the monitor's
        // queues, which so hold half as many ticks.
        let window = if self.standby_seen {
            (self.window / 2).max(1)
        } else {
            self.window
        };
        k > window && self.monitor_tick.is_none_or(|m| k - m > window)
    }

    /// `State(k)` as published: the plant's state with this epoch, the rejected count, the
    /// previous loop latency, the timing and the flags. `publish_ns` is the shell's to set.
    #[must_use]
    pub fn stamp(&self, mut state: State, timing: TickTiming) -> State {
        state.header.epoch = self.epoch;
        state.header.rejected_samples = self.rejected as u32;
        state.prev_loop_latency_ns = self.prev_latency_ns;
        state.tick_lateness_ns = timing.lateness_ns;
        if timing.slipped {
            state.header.flags |= flags::SCHEDULE_SLIPPED;
        }
        if self.is_last_tick() {
            state.header.flags |= flags::END_OF_RUN;
        }
        if self.applied_from == Some(Replica::B) {
            state.header.flags |= flags::SERVED_BY_B;
        }
        state
    }

    /// The controller replica that serves now, and the counts of who served.
    #[must_use]
    pub fn serving(&self) -> (Replica, Served) {
        (self.standby.serving(), self.standby.served())
    }

    /// Until when to wait for `Torque(k)` after publishing `State(k)` at `published_ns`:
    /// realtime, the deadline; lockstep, the end of the current wait slice, `slice_end_ns()`
    /// (and on after it until the torque comes).
    /// The controller's budget runs from the State's publication, not from the scheduled tick:
    /// when the plant itself wakes late the answer can still make it.
    #[must_use]
    pub fn torque_deadline_ns(&self, published_ns: u64, slice_end_ns: impl FnOnce() -> u64) -> u64 {
        if self.lockstep {
            let end = slice_end_ns();
            self.failover_due_ns().map_or(end, |due| due.min(end))
        } else {
            published_ns + self.deadline_ns
        }
    }

    /// Lockstep: when the wait for the serving controller ends in a failover, if the standby's
    /// `Torque(k)` is there ([`LOCKSTEP_FAILOVER_NS`] after it came).
    fn failover_due_ns(&self) -> Option<u64> {
        self.standby_since_ns.map(|t| t + LOCKSTEP_FAILOVER_NS)
    }

    /// The verdict on `torque` for the current tick, without counting it.
    #[must_use]
    pub fn verdict(&self, torque: &Torque) -> Admission {
        if !torque.is_finite() {
            Admission::NonFinite
        } else if torque.header.epoch != self.epoch {
            Admission::WrongEpoch
        } else if torque.header.tick != self.tick {
            Admission::WrongTick
        } else {
            Admission::Accept
        }
    }

    /// The accept filter of the torque wait, given the time `now_ns`: `Torque(k)` of this
    /// epoch, finite, from the serving controller replica (with a standby, the other's is kept
    /// in case the serving one fails; its late copy of the last tick is compared with what
    /// was applied). Anything else is rejected, counted, and reported in the next State's
    /// header.
    pub fn admit(&mut self, torque: Torque, now_ns: u64) -> Option<Torque> {
        self.standby_seen |= torque.replica() == Replica::B;
        let offered = match self.verdict(&torque) {
            Admission::Accept | Admission::WrongTick => self.standby.offer(torque),
            Admission::NonFinite | Admission::WrongEpoch => Offered::Stale,
        };
        match offered {
            Offered::Candidate => {
                if let Some(r) = self.standby.choice(false) {
                    return Some(self.take(r));
                }
                if self.standby.standby_ready() && self.standby_since_ns.is_none() {
                    self.standby_since_ns = Some(now_ns);
                }
            }
            Offered::LateCopy { .. } => {}
            Offered::Duplicate | Offered::Stale => self.rejected += 1,
        }
        None
    }

    /// The wait for the serving replica's `Torque(k)` is over (realtime: its deadline passed;
    /// lockstep: [`LOCKSTEP_FAILOVER_NS`] after the standby's came, `now_ns` ≥ that): the
    /// standby's, if it is there and in sync (a failover); else none, and the plant holds.
    pub fn give_up(&mut self, now_ns: u64) -> Option<Torque> {
        if self.lockstep && self.failover_due_ns().is_none_or(|due| now_ns < due) {
            return None;
        }
        let r = self.standby.choice(true)?;
        Some(self.take(r))
    }

    fn take(&mut self, r: Replica) -> Torque {
        self.applied_from = Some(r);
        self.standby_since_ns = None;
        self.standby.take(r)
    }

    /// Ends the current tick after the wait: the actuation to integrate with (the fresh
    /// torque, else hold, else failsafe) and the loop latency the next State carries (0 after
    /// a miss). Advances to the next tick.
    pub fn after_wait(
        &mut self,
        fresh: Option<Torque>,
        published_ns: u64,
        received_ns: u64,
    ) -> Actuation {
        self.prev_latency_ns = fresh.map_or(0, |_| received_ns.saturating_sub(published_ns));
        if fresh.is_none() {
            self.applied_from = None;
        }
        self.standby_since_ns = None;
        self.tick += 1;
        self.standby.begin(self.epoch, self.tick);
        self.hold.next(fresh.map(|t| t.torque()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use adrc_common::sample::Header;
    use nalgebra::Vector3;
    use std::time::Duration;

    const EPOCH: u64 = 1_000;

    fn config(lockstep: bool, last_tick: u64, monitor_buffer_ticks: u64) -> Config {
        let mut c = Config::default();
        c.scenario.horizon_s = last_tick as f64 * c.scenario.period_s;
        c.runtime.monitor_buffer_ticks = monitor_buffer_ticks;
        c.runtime.hold_ticks = 2;
        c.runtime.mode = if lockstep {
            Mode::Lockstep
        } else {
            Mode::Realtime
        };
        c
    }

    fn protocol() -> TickProtocol {
        TickProtocol::new(EPOCH, &config(false, 10, 4096))
    }

    fn torque(epoch: u64, tick: u64, nm: f64) -> Torque {
        Torque {
            header: Header {
                epoch,
                tick,
                ..Header::default()
            },
            torque_nm: [nm, 0.0, 0.0],
            ..Torque::default()
        }
    }

    fn state(p: &TickProtocol) -> State {
        let mut s = State::default();
        s.header.tick = p.tick();
        p.stamp(s, TickTiming::default())
    }

    #[test]
    fn reads_the_run_from_the_config() {
        let c = config(true, 10, 4096);
        let p = TickProtocol::new(EPOCH, &c);
        assert_eq!(p.epoch(), EPOCH);
        assert_eq!(p.last_tick(), 10);
        assert_eq!(p.window(), 4096 - 64);
        assert!(p.lockstep());
        assert_eq!(p.torque_deadline_ns(5, || 9), 9);
        assert_eq!(p.startup_deadline_ns(), EPOCH + 10_000_000_000);
        let p = protocol();
        // Default period 1 ms, deadline fraction 0.5.
        assert_eq!(p.period_ns(), 1_000_000);
        assert_eq!(
            p.torque_deadline_ns(1_000, || unreachable!()),
            1_000 + 500_000
        );
        // A buffer smaller than the reserve still allows one tick.
        assert_eq!(TickProtocol::new(EPOCH, &config(true, 10, 16)).window(), 1);
    }

    #[test]
    fn missing_subscribers_stop_lockstep_and_warn_in_realtime() {
        let lockstep = TickProtocol::new(EPOCH, &config(true, 10, 4096));
        assert_eq!(lockstep.without_subscribers(&[]).unwrap(), None);
        let e = lockstep.without_subscribers(&[Role::Monitor]).unwrap_err();
        let e = e.to_string();
        assert!(
            e.contains("lockstep needs") && e.contains("within 10 s"),
            "{e}"
        );
        let w = protocol().without_subscribers(&[Role::Monitor]).unwrap();
        assert_eq!(
            w.unwrap(),
            "starting without the monitor subscribed to State"
        );
        assert_eq!(protocol().without_subscribers(&[]).unwrap(), None);
        assert_eq!(
            protocol().banner(1_005, UNIX_EPOCH + Duration::from_nanos(6), 1_000),
            "epoch 1000: ticks 0..=10, period 0.001 s (realtime), tick 0 at monotonic 1005 ns, \
             realtime 11 ns"
        );
    }

    #[test]
    fn rejects_and_counts_other_epochs_earlier_ticks_and_nan() {
        let mut p = protocol();
        // Tick 0 answered, tick 1 waiting.
        assert!(p.admit(torque(EPOCH, 0, 1e-3), 0).is_some());
        p.after_wait(Some(torque(EPOCH, 0, 1e-3)), 0, 10);
        assert_eq!(state(&p).header.rejected_samples, 0);

        let other_epoch = torque(EPOCH - 1, 1, 1e-3);
        let earlier_tick = torque(EPOCH, 0, 1e-3);
        let later_tick = torque(EPOCH, 2, 1e-3);
        let nan = torque(EPOCH, 1, f64::NAN);
        let mut inf = torque(EPOCH, 1, 0.0);
        inf.zeta_hat_nm[2] = f64::INFINITY;
        assert_eq!(p.verdict(&other_epoch), Admission::WrongEpoch);
        assert_eq!(p.verdict(&earlier_tick), Admission::WrongTick);
        assert_eq!(p.verdict(&later_tick), Admission::WrongTick);
        assert_eq!(p.verdict(&nan), Admission::NonFinite);
        assert_eq!(p.verdict(&inf), Admission::NonFinite);
        // A NaN of another epoch is still one rejection.
        let nan_other = torque(EPOCH + 1, 0, f64::NAN);
        for t in [other_epoch, earlier_tick, later_tick, nan, inf, nan_other] {
            assert_eq!(p.admit(t, 0), None);
        }
        assert_eq!(p.rejected(), 6);
        let good = torque(EPOCH, 1, 2e-3);
        assert_eq!(p.admit(good, 0), Some(good));
        assert_eq!(p.rejected(), 6);
        // The count is reported in the next State and keeps accumulating.
        let act = p.after_wait(Some(good), 0, 10);
        assert_eq!(act.torque_nm, Vector3::new(2e-3, 0.0, 0.0));
        assert_eq!(state(&p).header.rejected_samples, 6);
        assert_eq!(p.admit(torque(EPOCH, 1, 2e-3), 0), None);
        p.after_wait(None, 0, 10);
        assert_eq!(state(&p).header.rejected_samples, 7);
    }

    #[test]
    fn end_of_run_only_on_the_last_tick() {
        let mut p = protocol();
        for k in 0..=10 {
            assert_eq!(p.tick(), k);
            let s = state(&p);
            assert_eq!(s.header.epoch, EPOCH);
            assert_eq!(s.header.flags & flags::END_OF_RUN != 0, k == 10, "tick {k}");
            assert_eq!(p.is_last_tick(), k == 10);
            if !p.is_last_tick() {
                p.after_wait(Some(torque(EPOCH, k, 0.0)), 0, 1);
            }
        }
    }

    #[test]
    fn schedule_slipped_and_lateness_when_the_schedule_slipped() {
        let p = protocol();
        let on_time = Slot {
            due_ns: 1_000,
            slipped_ns: None,
        };
        let t = TickTiming::realtime(on_time, 1_250);
        assert_eq!(
            t,
            TickTiming {
                lateness_ns: 250,
                slipped: false
            }
        );
        let s = p.stamp(State::default(), t);
        assert_eq!(s.header.flags & flags::SCHEDULE_SLIPPED, 0);
        assert_eq!(s.tick_lateness_ns, 250);

        let slipped = Slot {
            due_ns: 1_000,
            slipped_ns: Some(300_000_000),
        };
        let t = TickTiming::realtime(slipped, 1_010);
        assert_eq!(t.lateness_ns, 300_000_010);
        assert!(t.slipped);
        let s = p.stamp(State::default(), t);
        assert_ne!(s.header.flags & flags::SCHEDULE_SLIPPED, 0);
        assert_eq!(s.tick_lateness_ns, 300_000_010);
        // Flags of the plant's own step are kept.
        let mut held = State::default();
        held.header.flags = flags::TORQUE_HELD;
        let s = p.stamp(held, t);
        assert_eq!(s.header.flags, flags::TORQUE_HELD | flags::SCHEDULE_SLIPPED);
    }

    /// Runs `p` to tick `k` with every torque answered.
    fn advance_to(p: &mut TickProtocol, k: u64) {
        while p.tick() < k {
            let t = p.tick();
            p.after_wait(Some(torque(EPOCH, t, 0.0)), 0, 1);
        }
    }

    #[test]
    fn with_a_standby_flow_control_keeps_the_monitor_within_half_a_window() {
        // Two Torques per tick fill the monitor's queues twice as fast.
        let mut p = TickProtocol::new(EPOCH, &config(true, 100_000, 4096 + 64));
        let mut b = torque(EPOCH, 0, 0.0);
        b.header.flags |= Replica::B.flag();
        p.admit(b, 0);
        advance_to(&mut p, 2049);
        assert!(
            p.must_wait_for_monitor(),
            "no progress and past half the window"
        );
        p.on_progress(Progress {
            epoch: EPOCH,
            tick: 1,
        });
        assert!(
            !p.must_wait_for_monitor(),
            "2048 ticks behind: within half the window"
        );
    }

    #[test]
    fn flow_control_waits_exactly_when_the_monitor_is_more_than_a_window_behind() {
        // monitor_buffer_ticks 74 → window 10.
        let mut p = TickProtocol::new(EPOCH, &config(true, 100, 74));
        assert_eq!(p.window(), 10);
        // Within the first window no progress is needed.
        for k in 0..=10 {
            advance_to(&mut p, k);
            assert!(!p.must_wait_for_monitor(), "tick {k}");
        }
        // Past it, without progress of this epoch, it waits.
        advance_to(&mut p, 11);
        assert!(p.must_wait_for_monitor());
        // Progress of another epoch (a monitor still logging the previous plant) is ignored.
        assert!(!p.on_progress(Progress {
            epoch: EPOCH - 1,
            tick: 50,
        }));
        assert!(p.must_wait_for_monitor());
        // The monitor at tick 0: 11 − 0 > 10, still waits; at tick 1: exactly a window, runs.
        assert!(p.on_progress(Progress {
            epoch: EPOCH,
            tick: 0
        }));
        assert!(p.must_wait_for_monitor());
        assert!(p.on_progress(Progress {
            epoch: EPOCH,
            tick: 1
        }));
        assert!(!p.must_wait_for_monitor());
        // The next tick needs the monitor one further.
        advance_to(&mut p, 12);
        assert!(p.must_wait_for_monitor());
        p.on_progress(Progress {
            epoch: EPOCH,
            tick: 2,
        });
        assert!(!p.must_wait_for_monitor());
        // Another epoch's progress does not overwrite this epoch's.
        p.on_progress(Progress {
            epoch: EPOCH + 1,
            tick: 0,
        });
        assert!(!p.must_wait_for_monitor());
    }

    #[test]
    fn holds_for_hold_ticks_misses_then_failsafe_until_a_fresh_torque() {
        let mut p = protocol(); // hold_ticks = 2
        let first = p.after_wait(Some(torque(EPOCH, 0, 1e-3)), 0, 1);
        assert_eq!((first.torque_nm[0], first.flags), (1e-3, 0));
        for _ in 0..2 {
            let a = p.after_wait(None, 0, 1);
            assert_eq!(a.torque_nm[0], 1e-3);
            assert_eq!(a.flags, flags::DEADLINE_MISSED | flags::TORQUE_HELD);
        }
        for _ in 0..3 {
            let a = p.after_wait(None, 0, 1);
            assert_eq!(a.torque_nm, Vector3::zeros());
            assert_eq!(a.flags, flags::DEADLINE_MISSED | flags::FAILSAFE);
        }
        let t = p.tick();
        let a = p.after_wait(Some(torque(EPOCH, t, -2e-3)), 0, 1);
        assert_eq!((a.torque_nm[0], a.flags), (-2e-3, 0));
        // And a miss after it holds the new torque again.
        let a = p.after_wait(None, 0, 1);
        assert_eq!(a.torque_nm[0], -2e-3);
        assert_eq!(a.flags, flags::DEADLINE_MISSED | flags::TORQUE_HELD);
    }

    #[test]
    fn prev_loop_latency_is_the_answer_time_and_zero_after_a_miss() {
        let mut p = protocol();
        assert_eq!(state(&p).prev_loop_latency_ns, 0);
        p.after_wait(Some(torque(EPOCH, 0, 0.0)), 1_000, 1_350);
        assert_eq!(state(&p).prev_loop_latency_ns, 350);
        p.after_wait(None, 2_000, 600_000);
        assert_eq!(state(&p).prev_loop_latency_ns, 0);
        p.after_wait(Some(torque(EPOCH, 2, 0.0)), 3_000, 3_040);
        assert_eq!(state(&p).prev_loop_latency_ns, 40);
    }
}
