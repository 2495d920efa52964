//! The `scheduled` wait strategy: sleep until shortly before an input is due, then poll.
//!
//! In realtime every input of the loop is due at a known time: the plant starts tick k at
//! `t0 + k·h`, so `State(k)` is published then, and `Torque(k)` and `Estimate(k)` a few µs
//! later. Polling for them all period long (`yield`, `spin`) answers fastest but keeps a CPU
//! busy for a loop that computes for ~1 µs per tick; blocking on an event costs a wake-up
//! through the kernel on the critical path. `scheduled` does what a time-triggered system
//! does instead: it sleeps with `clock_nanosleep(TIMER_ABSTIME)` until `due − margin`, then
//! polls until the input arrives, so the critical path sees a poll, at the CPU cost of the
//! margin.
//!
//! Two pure parts, unit-tested without a clock:
//! * [`DueTimes`] predicts when the next input is due from the ticks and publication times of
//!   the inputs seen so far: the plant's schedule, learnt by its consumers, with the same
//!   catch-up rule the plant's own schedule has (a short lateness is caught up, a long stall
//!   re-anchors);
//! * [`Margin`] adapts how long before the due time to wake: a wake-up after the input was
//!   already there (the sleep overshot, or the input came early) raises it at once; a poll
//!   that had time to spare lowers it slowly. It so settles just above the sleeps' overshoot
//!   on this machine, which is what the CPU cost is.
//!
//! [`Pacer`] puts them together with the sleep. A late input needs nothing special: after the
//! wake-up the caller polls (as `yield` does) until the input comes or its own deadline passes.

use adrc_common::config::{Config, Mode, ProcessConfig, WaitStrategy};

use crate::channel::idle_aware;
use crate::clock::{monotonic_ns, sleep_until_ns, spin_until_ns};

/// The longest single sleep, ns: a termination request (which interrupts the sleep, only for
/// `clock_nanosleep` to resume it) is noticed within this, and a garbled prediction costs
/// at most this.
const MAX_SLEEP_NS: u64 = 50_000_000;

/// Spare time a poll should have left between the wake-up and the input's publication, ns:
/// enough for the poll loop to be running when the sample lands, so that the sample is seen
/// at the poll's latency (~1 µs), not after a sleep.
pub const GUARD_NS: u64 = 5_000;
/// The margin a pacer starts with, ns: the plant's default spin margin, known to suffice here.
pub const INITIAL_MARGIN_NS: u64 = 100_000;
/// The smallest margin, ns: below this a `clock_nanosleep` wake-up is not reliably on time on
/// any Linux we know of.
pub const MIN_MARGIN_NS: u64 = 5_000;
/// How fast the margin shrinks: by this fraction of the spare time beyond [`GUARD_NS`] per input.
/// Slow on purpose (a 32-tick time constant): one quiet tick says little about the next.
const SHRINK_DIVISOR: u64 = 32;

/// The adaptive margin: how long before an input is due to stop sleeping.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Margin {
    margin_ns: u64,
    max_ns: u64,
    /// Wake-ups that came after the input (the margin was too short that time).
    late_wakeups: u64,
}

impl Margin {
    /// A margin for inputs `period_ns` apart. It never exceeds half the period: a process that
    /// must wake earlier than that to be on time polls, in effect, all the time.
    #[must_use]
    pub fn new(period_ns: u64) -> Margin {
        let max_ns = (period_ns / 2).max(MIN_MARGIN_NS);
        Margin {
            margin_ns: INITIAL_MARGIN_NS.clamp(MIN_MARGIN_NS, max_ns),
            max_ns,
            late_wakeups: 0,
        }
    }

    /// The margin now, ns.
    #[must_use]
    pub fn ns(&self) -> u64 {
        self.margin_ns
    }

    /// Wake-ups so far that found the input already there (or the due time already passed).
    #[must_use]
    pub fn late_wakeups(&self) -> u64 {
        self.late_wakeups
    }

    /// A one-line account for an exit message: the final margin and the wake-ups that came
    /// after `what` (the input, or the tick's due time).
    #[must_use]
    pub fn report(&self, what: &str) -> String {
        format!(
            "scheduled wait: margin {:.1} µs at the end, {} wake-up(s) after {what}",
            self.margin_ns as f64 * 1e-3,
            self.late_wakeups
        )
    }

    /// Learns from one input: the pacer woke at `woke_ns` and the input was published (or, for
    /// the plant's own tick, due) at `arrived_ns`. A spare below [`GUARD_NS`] raises the margin
    /// by the shortfall, at most doubling it (a single long preemption is not a reason to poll
    /// for a whole period from now on); more spare lowers it by 1/32 of the excess.
    pub fn observe(&mut self, woke_ns: u64, arrived_ns: u64) {
        let spare_ns = arrived_ns as i128 - woke_ns as i128;
        let guard = GUARD_NS as i128;
        if spare_ns < guard {
            self.late_wakeups += u64::from(spare_ns < 0);
            let shortfall = (guard - spare_ns).min(self.margin_ns as i128) as u64;
            self.margin_ns = (self.margin_ns + shortfall).min(self.max_ns);
        } else {
            // At least 1 ns, so that the margin does reach the minimum when there is room.
            let shrink = ((spare_ns - guard) as u64 / SHRINK_DIVISOR).max(1);
            self.margin_ns = self.margin_ns.saturating_sub(shrink).max(MIN_MARGIN_NS);
        }
    }
}

/// When the next input of a stream is due, learnt from the inputs seen (tick and publication
/// time), on the plant's schedule: input k is due at `anchor + (k − anchor_tick)·h`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DueTimes {
    period_ns: u64,
    /// An input this much later than predicted means the plant re-anchored its schedule (it
    /// was stopped or descheduled for longer than it catches up): predict from it from now on.
    resync_ns: u64,
    /// `(epoch, tick, publish_ns)` of the input the schedule is anchored at.
    anchor: Option<(u64, u64, u64)>,
    /// The tick after the last input seen.
    next_tick: u64,
}

impl DueTimes {
    /// Inputs `period_ns` apart, from a plant that catches up to `catch_up_ticks` periods of
    /// lateness back to back (the runtime's `catch_up_ticks`).
    #[must_use]
    pub fn new(period_ns: u64, catch_up_ticks: u64) -> DueTimes {
        DueTimes {
            period_ns,
            resync_ns: catch_up_ticks.max(1).saturating_mul(period_ns),
            anchor: None,
            next_tick: 0,
        }
    }

    /// When input `tick` of `epoch` is due according to the anchor, if it lies on it.
    fn predicted(&self, epoch: u64, tick: u64) -> Option<u64> {
        let (e, k0, t0) = self.anchor?;
        (e == epoch && tick >= k0).then(|| t0 + (tick - k0) * self.period_ns)
    }

    /// Learns from input `tick` of plant epoch `epoch`, published at `publish_ns`. An input
    /// earlier than predicted moves the anchor to it (the first inputs may have been late, the
    /// earliest phase is the schedule's); a later one is lateness the plant catches up, unless
    /// it is later than a catch-up: then the plant re-anchored and so does this.
    pub fn observe(&mut self, epoch: u64, tick: u64, publish_ns: u64) {
        let re_anchor = match self.predicted(epoch, tick) {
            None => true,
            Some(due_ns) => publish_ns < due_ns || publish_ns - due_ns > self.resync_ns,
        };
        if re_anchor {
            self.anchor = Some((epoch, tick, publish_ns));
        }
        self.next_tick = tick + 1;
    }

    /// When the next input (the tick after the last one seen) is due, CLOCK_MONOTONIC ns;
    /// `None` before the first input.
    #[must_use]
    pub fn next_due_ns(&self) -> Option<u64> {
        let (epoch, ..) = self.anchor?;
        self.predicted(epoch, self.next_tick)
    }
}

/// A consumer's pacing: sleeps until shortly before its next input is due.
#[derive(Debug, Clone)]
pub struct Pacer {
    due: DueTimes,
    margin: Margin,
    /// When the last sleep ended, if the wait that follows it is still unobserved.
    woke_ns: Option<u64>,
}

impl Pacer {
    /// A pacer for inputs `period_ns` apart from a plant with `catch_up_ticks`.
    #[must_use]
    pub fn new(period_ns: u64, catch_up_ticks: u64) -> Pacer {
        Pacer {
            due: DueTimes::new(period_ns, catch_up_ticks),
            margin: Margin::new(period_ns),
            woke_ns: None,
        }
    }

    /// The pacer of a process with scheduling `process` in a run of `config`: one in realtime
    /// with `wait = "scheduled"`, none otherwise (lockstep has no schedule to learn; the wait
    /// then polls as `yield`).
    #[must_use]
    pub fn for_process(config: &Config, process: &ProcessConfig) -> Option<Pacer> {
        (config.runtime.mode == Mode::Realtime && process.wait == WaitStrategy::Scheduled).then(
            || {
                let period_ns = (config.scenario.period_s * 1e9).round() as u64;
                Pacer::new(period_ns, config.runtime.catch_up_ticks)
            },
        )
    }

    /// When to stop sleeping for the next input, if it is known and not past at `now_ns`.
    #[must_use]
    pub fn wake_at_ns(&self, now_ns: u64) -> Option<u64> {
        let due_ns = self.due.next_due_ns()?;
        let wake_ns = due_ns.saturating_sub(self.margin.ns());
        (wake_ns > now_ns).then_some(wake_ns)
    }

    /// Sleeps until `margin` before the next input is due (returns at once if that is unknown
    /// or past; the caller then polls, as `yield` does).
    pub fn sleep(&mut self) {
        let now_ns = monotonic_ns();
        self.woke_ns = None;
        if let Some(wake_ns) = self.wake_at_ns(now_ns) {
            if wake_ns - now_ns > MAX_SLEEP_NS {
                // Not a wake-up before an input: nothing to learn from it.
                sleep_until_ns(now_ns + MAX_SLEEP_NS);
            } else {
                sleep_until_ns(wake_ns);
                self.woke_ns = Some(monotonic_ns());
            }
        }
    }

    /// Learns from the input that ended the wait, received at `now_ns`: tick `tick` of
    /// `epoch`, published at `publish_ns`. Only a wait that slept adapts the margin; a
    /// publication time after its receipt is not on this clock (a garbled sample) and is
    /// ignored.
    pub fn arrived(&mut self, epoch: u64, tick: u64, publish_ns: u64, now_ns: u64) {
        let woke_ns = self.woke_ns.take();
        if publish_ns > now_ns {
            return;
        }
        if let Some(woke_ns) = woke_ns {
            self.margin.observe(woke_ns, publish_ns);
        }
        self.due.observe(epoch, tick, publish_ns);
    }

    /// The margin now.
    #[must_use]
    pub fn margin(&self) -> Margin {
        self.margin
    }

    /// A one-line account for the process's exit message.
    #[must_use]
    pub fn report(&self) -> String {
        self.margin.report("the input")
    }
}

/// The strategy to wait for the next input with, having first slept to just before it is due
/// when that strategy is `scheduled` and `pacer` knows when (the controller's and observer's
/// loops): [`idle_aware`] of the configured one, given when the last input came.
pub fn prepare_wait(
    configured: WaitStrategy,
    last_input_ns: u64,
    pacer: Option<&mut Pacer>,
) -> WaitStrategy {
    let strategy = idle_aware(configured, last_input_ns);
    if let (WaitStrategy::Scheduled, Some(pacer)) = (strategy, pacer) {
        pacer.sleep();
    }
    strategy
}

/// Sleeps until `margin` before `due_ns`, then spins to it, adapting `margin` to how much
/// time the sleep left (the plant's wait for its own tick with `wait = "scheduled"`, where
/// the due time is exact). Returns the time it got there.
pub fn sleep_then_spin_adaptive(due_ns: u64, margin: &mut Margin) -> u64 {
    let wake_ns = due_ns.saturating_sub(margin.ns());
    if monotonic_ns() < wake_ns {
        sleep_until_ns(wake_ns);
        margin.observe(monotonic_ns(), due_ns);
    }
    spin_until_ns(due_ns)
}

#[cfg(test)]
mod tests {
    use super::*;

    const H: u64 = 1_000_000;

    #[test]
    fn a_late_wakeup_raises_the_margin_at_once_by_the_shortfall() {
        let mut m = Margin::new(H);
        assert_eq!(m.ns(), INITIAL_MARGIN_NS);
        // Woke 30 µs after the input was published: the next wake-up must be 30 µs + the guard
        // earlier.
        m.observe(1_030_000, 1_000_000);
        assert_eq!(m.ns(), INITIAL_MARGIN_NS + 30_000 + GUARD_NS);
        assert_eq!(m.late_wakeups(), 1);
        // Woke 2 µs before: not late, but inside the guard: raised by 3 µs.
        m.observe(998_000, 1_000_000);
        assert_eq!(m.ns(), INITIAL_MARGIN_NS + 30_000 + GUARD_NS + 3_000);
        assert_eq!(m.late_wakeups(), 1);
    }

    #[test]
    fn a_long_preemption_at_most_doubles_the_margin_and_the_half_period_caps_it() {
        let mut m = Margin::new(H);
        m.observe(10_000_000, 1_000_000); // woke 9 ms late
        assert_eq!(m.ns(), 2 * INITIAL_MARGIN_NS);
        for _ in 0..10 {
            m.observe(10_000_000, 1_000_000);
        }
        assert_eq!(m.ns(), H / 2);
    }

    #[test]
    fn spare_time_shrinks_the_margin_by_a_32nd_of_the_excess_down_to_the_minimum() {
        let mut m = Margin::new(H);
        // Woke 100 µs before the input (the whole margin, so the sleep was exact).
        m.observe(0, 100_000);
        assert_eq!(m.ns(), INITIAL_MARGIN_NS - (100_000 - GUARD_NS) / 32);
        for _ in 0..10_000 {
            m.observe(0, m.ns());
        }
        assert_eq!(m.ns(), MIN_MARGIN_NS);
    }

    #[test]
    fn the_margin_settles_above_a_steady_overshoot() {
        // Every sleep overshoots by 20 µs, and the input comes exactly at its due time.
        let mut m = Margin::new(H);
        for _ in 0..2_000 {
            let woke = 1_000_000 - m.ns() + 20_000;
            m.observe(woke, 1_000_000);
        }
        let spare = m.ns() as i64 - 20_000;
        assert!(
            (GUARD_NS as i64..GUARD_NS as i64 + 1_000).contains(&spare),
            "margin {} ns leaves {spare} ns spare",
            m.ns()
        );
    }

    #[test]
    fn a_short_period_caps_the_initial_margin() {
        // 5 kHz: 200 µs period, at most 100 µs; 50 kHz: 10 µs, the minimum.
        assert_eq!(Margin::new(200_000).ns(), 100_000);
        assert_eq!(Margin::new(20_000).ns(), 10_000);
        assert_eq!(Margin::new(2_000).ns(), MIN_MARGIN_NS);
    }

    #[test]
    fn due_times_follow_the_schedule_from_the_first_input() {
        let mut d = DueTimes::new(H, 10);
        assert_eq!(d.next_due_ns(), None);
        d.observe(7, 0, 5 * H + 300);
        assert_eq!(d.next_due_ns(), Some(6 * H + 300));
        // A tick 200 µs late (a catch-up) does not move the schedule.
        d.observe(7, 1, 6 * H + 200_300);
        assert_eq!(d.next_due_ns(), Some(7 * H + 300));
    }

    #[test]
    fn an_earlier_input_than_predicted_moves_the_anchor_to_it() {
        let mut d = DueTimes::new(H, 10);
        d.observe(1, 0, 50_000); // the first tick was 50 µs late
        d.observe(1, 1, H + 1_000);
        assert_eq!(d.next_due_ns(), Some(2 * H + 1_000));
    }

    #[test]
    fn a_stall_longer_than_the_catch_up_re_anchors_and_so_does_a_new_epoch() {
        let mut d = DueTimes::new(H, 10);
        d.observe(1, 0, 0);
        // Tick 1 came 50 ms late: the plant re-anchored its schedule there.
        d.observe(1, 1, 51 * H);
        assert_eq!(d.next_due_ns(), Some(52 * H));
        // 9 ms late (inside the catch-up): the plant runs the missed ticks back to back.
        d.observe(1, 2, 61 * H);
        assert_eq!(d.next_due_ns(), Some(53 * H));
        // A restarted plant: a new epoch, ticks from 0.
        d.observe(2, 0, 100 * H);
        assert_eq!(d.next_due_ns(), Some(101 * H));
    }

    #[test]
    fn a_skipped_input_is_predicted_from_the_one_seen() {
        let mut d = DueTimes::new(H, 10);
        d.observe(1, 0, 0);
        // Ticks 1 and 2 were lost (a newest-only queue): tick 3 lies on the schedule.
        d.observe(1, 3, 3 * H);
        assert_eq!(d.next_due_ns(), Some(4 * H));
    }

    #[test]
    fn the_pacer_sleeps_only_for_a_known_future_input_and_learns_only_after_a_sleep() {
        let mut p = Pacer::new(H, 10);
        assert_eq!(p.wake_at_ns(0), None);
        p.arrived(1, 0, 10 * H, 10 * H + 1_000);
        assert_eq!(p.wake_at_ns(10 * H), Some(11 * H - INITIAL_MARGIN_NS));
        // Already past the wake-up time: poll at once.
        assert_eq!(p.wake_at_ns(11 * H - INITIAL_MARGIN_NS), None);
        // An input after a wait that did not sleep leaves the margin alone.
        p.arrived(1, 1, 11 * H + 500_000, 11 * H + 501_000);
        assert_eq!(p.margin().ns(), INITIAL_MARGIN_NS);
    }

    #[test]
    fn a_publication_time_after_its_receipt_is_ignored() {
        let mut p = Pacer::new(H, 10);
        p.arrived(1, 0, 10 * H, 10 * H + 1_000);
        p.arrived(1, 1, u64::MAX / 2, 11 * H);
        assert_eq!(p.wake_at_ns(10 * H), Some(11 * H - INITIAL_MARGIN_NS));
    }

    #[test]
    fn the_adaptive_spin_arrives_at_the_due_time_and_learns_from_the_sleep() {
        // Not a timing assertion: only that it never returns early, and that a sleep of
        // 100 µs margin with time to spare is learnt from (the margin moves).
        let mut m = Margin::new(H);
        let due = monotonic_ns() + 2_000_000;
        assert!(sleep_then_spin_adaptive(due, &mut m) >= due);
        assert_ne!(m.ns(), INITIAL_MARGIN_NS);
    }
}
