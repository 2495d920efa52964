//! Admission of incoming samples: what a process accepts, and what it rejects and counts.
//!
//! A sample is applied only if it is finite, belongs to the current plant epoch (or starts a
//! newer one) and is newer than the last accepted tick of that stream. Epochs are the plant's
//! CLOCK_MONOTONIC start time, so a restarted plant always has a larger epoch than the run
//! before it, and leftovers of the old run are recognisably stale.

/// Why a sample was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rejection {
    /// A NaN or infinite value.
    NonFinite,
    /// From an epoch older than the current one (a previous plant run).
    StaleEpoch,
    /// Not newer than the last accepted tick of this epoch (duplicate or out of order).
    OutOfOrder,
    /// A newer epoch that does not start near tick 0: a restarted plant begins its run at tick
    /// 0, so a sample claiming a new epoch deep into a run is not a restart.
    ImplausibleEpoch,
}

/// A new epoch is believed only from a sample at most this many ticks into its run (a
/// restarted plant starts at 0; a subscriber may miss its first few samples).
pub const NEW_EPOCH_MAX_TICK: u64 = 100;

/// What to do with a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Newer tick of the current epoch: apply it.
    Accept,
    /// First sample of a newer epoch: the plant (re)started; resynchronise, then apply it.
    NewEpoch,
    /// Refused (and counted).
    Reject(Rejection),
}

/// Counts of rejected samples by reason.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RejectCounts {
    /// NaN/Inf.
    pub non_finite: u64,
    /// Older epoch, or a newer one that cannot be a restart.
    pub stale_epoch: u64,
    /// Duplicate or out-of-order tick.
    pub out_of_order: u64,
}

impl RejectCounts {
    /// All rejections.
    #[must_use]
    pub fn total(&self) -> u64 {
        self.non_finite + self.stale_epoch + self.out_of_order
    }
}

/// Tracks one input stream's epoch and last accepted tick.
#[derive(Debug, Clone, Default)]
pub struct TickGate {
    epoch: Option<u64>,
    last_tick: Option<u64>,
    rejected: RejectCounts,
}

impl TickGate {
    /// A gate that has seen nothing yet.
    #[must_use]
    pub fn new() -> TickGate {
        TickGate::default()
    }

    /// Judges a sample and, if it is admitted, records its epoch and tick.
    pub fn admit(&mut self, epoch: u64, tick: u64, finite: bool) -> Verdict {
        let verdict = if !finite {
            Verdict::Reject(Rejection::NonFinite)
        } else {
            match self.epoch {
                None => Verdict::NewEpoch,
                Some(e) if epoch > e && tick <= NEW_EPOCH_MAX_TICK => Verdict::NewEpoch,
                Some(e) if epoch > e => Verdict::Reject(Rejection::ImplausibleEpoch),
                Some(e) if epoch < e => Verdict::Reject(Rejection::StaleEpoch),
                Some(_) => match self.last_tick {
                    Some(t) if tick <= t => Verdict::Reject(Rejection::OutOfOrder),
                    _ => Verdict::Accept,
                },
            }
        };
        match verdict {
            Verdict::Accept | Verdict::NewEpoch => {
                self.epoch = Some(epoch);
                self.last_tick = Some(tick);
            }
            Verdict::Reject(r) => self.count(r),
        }
        verdict
    }

    /// The current epoch, once a sample was admitted.
    #[must_use]
    pub fn epoch(&self) -> Option<u64> {
        self.epoch
    }

    /// The last admitted tick.
    #[must_use]
    pub fn last_tick(&self) -> Option<u64> {
        self.last_tick
    }

    /// Rejections so far.
    #[must_use]
    pub fn rejected(&self) -> RejectCounts {
        self.rejected
    }

    /// Counts a rejection decided elsewhere (e.g. a sample of the right stream for the wrong tick).
    pub fn count(&mut self, why: Rejection) {
        match why {
            Rejection::NonFinite => self.rejected.non_finite += 1,
            Rejection::StaleEpoch | Rejection::ImplausibleEpoch => self.rejected.stale_epoch += 1,
            Rejection::OutOfOrder => self.rejected.out_of_order += 1,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn accepts_in_order_and_rejects_duplicates_and_reordering() {
        let mut g = TickGate::new();
        assert_eq!(g.admit(10, 0, true), Verdict::NewEpoch);
        assert_eq!(g.admit(10, 1, true), Verdict::Accept);
        assert_eq!(g.admit(10, 1, true), Verdict::Reject(Rejection::OutOfOrder));
        assert_eq!(g.admit(10, 0, true), Verdict::Reject(Rejection::OutOfOrder));
        assert_eq!(
            g.admit(10, 5, true),
            Verdict::Accept,
            "gaps are allowed, counted elsewhere"
        );
        assert_eq!(g.rejected().out_of_order, 2);
        assert_eq!(g.last_tick(), Some(5));
    }

    #[test]
    fn non_finite_is_rejected_without_moving_the_stream() {
        let mut g = TickGate::new();
        g.admit(1, 3, true);
        assert_eq!(g.admit(1, 4, false), Verdict::Reject(Rejection::NonFinite));
        assert_eq!(g.admit(1, 4, true), Verdict::Accept);
        assert_eq!(g.rejected().non_finite, 1);
    }

    #[test]
    fn a_newer_epoch_deep_into_a_run_is_not_a_restart() {
        let mut g = TickGate::new();
        g.admit(100, 5000, true);
        assert_eq!(
            g.admit(101, 5001, true),
            Verdict::Reject(Rejection::ImplausibleEpoch)
        );
        assert_eq!(g.admit(100, 5001, true), Verdict::Accept);
        assert_eq!(g.admit(200, NEW_EPOCH_MAX_TICK, true), Verdict::NewEpoch);
        // The first sample a (re)started reader sees may be anywhere in a run.
        let mut fresh = TickGate::new();
        assert_eq!(fresh.admit(100, 5000, true), Verdict::NewEpoch);
    }

    #[test]
    fn newer_epoch_resyncs_and_older_epoch_is_stale() {
        let mut g = TickGate::new();
        g.admit(100, 5000, true);
        assert_eq!(g.admit(200, 0, true), Verdict::NewEpoch);
        assert_eq!(
            g.admit(100, 5001, true),
            Verdict::Reject(Rejection::StaleEpoch)
        );
        assert_eq!(g.admit(200, 1, true), Verdict::Accept);
        assert_eq!(g.rejected().total(), 1);
    }
}
