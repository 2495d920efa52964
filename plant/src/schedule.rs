//! The realtime tick schedule: when tick k is due on the CLOCK_MONOTONIC time line.
//!
//! Tick k is due at `t0 + k·h`. A plant that wakes up a little late (the timer, a short
//! preemption) catches up by running the late ticks back to back, so the simulated time keeps
//! pace with the wall clock. A plant that was stopped (SIGSTOP, a long deschedule) and is more
//! than `catch_up_ticks` periods behind does not: replaying hundreds of ticks in a burst would
//! hand the controller and the observer a stream far faster than the rate they are built for
//! (their queues overflow, the observer restarts) while the vehicle, frozen with the process,
//! has not moved. Instead it starts the late tick now and keeps the period from there — the
//! simulated world paused with the process, like `tokio::time::MissedTickBehavior::Delay`.

/// When the next tick is due, and whether it had to slip.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Slot {
    /// When the tick is due, CLOCK_MONOTONIC ns.
    pub due_ns: u64,
    /// How far behind its previous schedule the tick was when the schedule was re-anchored
    /// at it, ns; `None` if it is on (or catching up with) its schedule.
    pub slipped_ns: Option<u64>,
}

/// The schedule of a realtime run: period h and the origin t0, moved when the plant slips.
#[derive(Debug, Clone)]
pub struct Schedule {
    origin_ns: u64,
    period_ns: u64,
    catch_up_ticks: u64,
    catch_up_ns: u64,
    slips: u64,
}

impl Schedule {
    /// Tick 0 at `t0_ns`, one tick per `period_ns`; more than `catch_up_ticks` periods
    /// behind re-anchors the schedule.
    #[must_use]
    pub fn new(t0_ns: u64, period_ns: u64, catch_up_ticks: u64) -> Schedule {
        Schedule {
            origin_ns: t0_ns,
            period_ns,
            catch_up_ticks,
            catch_up_ns: catch_up_ticks.saturating_mul(period_ns),
            slips: 0,
        }
    }

    /// When tick `k` is due, given the time now. Re-anchors the schedule at `k` (due now) if
    /// `k` is more than `catch_up_ticks` periods overdue.
    pub fn slot(&mut self, k: u64, now_ns: u64) -> Slot {
        let due_ns = self.origin_ns + k * self.period_ns;
        let behind_ns = now_ns.saturating_sub(due_ns);
        if behind_ns > self.catch_up_ns {
            self.origin_ns += behind_ns;
            self.slips += 1;
            Slot {
                due_ns: now_ns,
                slipped_ns: Some(behind_ns),
            }
        } else {
            Slot {
                due_ns,
                slipped_ns: None,
            }
        }
    }

    /// Re-anchorings so far.
    #[must_use]
    pub fn slips(&self) -> u64 {
        self.slips
    }

    /// The warning for tick `k`, re-anchored `behind_ns` behind its schedule.
    #[must_use]
    pub fn slip_warning(&self, k: u64, behind_ns: u64) -> String {
        format!(
            "tick {k} was {:.1} ms behind schedule (more than catch_up_ticks = {}); started it \
             now and kept the period from here (slip {} of this run)",
            behind_ns as f64 * 1e-6,
            self.catch_up_ticks,
            self.slips
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const H: u64 = 1_000_000;

    #[test]
    fn on_time_ticks_are_due_every_period() {
        let mut s = Schedule::new(5 * H, H, 10);
        for k in 0..100 {
            let slot = s.slot(k, 5 * H + k * H - 100);
            assert_eq!(slot.due_ns, 5 * H + k * H);
            assert_eq!(slot.slipped_ns, None);
        }
        assert_eq!(s.slips(), 0);
    }

    #[test]
    fn a_short_delay_is_caught_up_back_to_back() {
        let mut s = Schedule::new(0, H, 10);
        // Woke at 10.5 periods for tick 1: ticks 1..=10 are overdue, run without sleeping.
        let now = 10 * H + H / 2;
        for k in 1..=10 {
            let slot = s.slot(k, now);
            assert_eq!(slot.due_ns, k * H, "tick {k}");
            assert!(slot.due_ns <= now);
            assert_eq!(slot.slipped_ns, None);
        }
        // Tick 11 is due in the future again: the original schedule held.
        assert_eq!(s.slot(11, now).due_ns, 11 * H);
    }

    #[test]
    fn a_long_stop_re_anchors_at_the_late_tick() {
        let mut s = Schedule::new(0, H, 10);
        assert_eq!(s.slot(100, 100 * H).slipped_ns, None);
        // Stopped 300 ms after tick 100: tick 101 is 299 periods late.
        let now = 400 * H;
        let slot = s.slot(101, now);
        assert_eq!(slot.due_ns, now);
        assert_eq!(slot.slipped_ns, Some(299 * H));
        // The period continues from there, with no burst.
        assert_eq!(s.slot(102, now + 10).due_ns, now + H);
        assert_eq!(s.slot(103, now + H + 10).due_ns, now + 2 * H);
        assert_eq!(s.slips(), 1);
        assert_eq!(
            s.slip_warning(101, 299 * H),
            "tick 101 was 299.0 ms behind schedule (more than catch_up_ticks = 10); started it \
             now and kept the period from here (slip 1 of this run)"
        );
    }

    #[test]
    fn exactly_the_catch_up_limit_still_catches_up() {
        let mut s = Schedule::new(0, H, 10);
        assert_eq!(s.slot(1, 11 * H).slipped_ns, None);
        assert_eq!(s.slot(2, 12 * H + 1).slipped_ns, Some(10 * H + 1));
    }
}
