//! Every tick counted: the end-to-end latency of each tick, from its due time to the Torque's
//! arrival at the plant, misses and skipped ticks included.
//!
//! The loop latency (`State(k)` published → `Torque(k)` received) leaves out two things a
//! vehicle feels: a plant that woke late for tick k (its lateness, up to milliseconds on a
//! noisy host) and a Torque that missed its deadline (the plant held the last torque; the late
//! Torque is read in the next tick and dropped as stale, so a latency histogram of the
//! successful ticks is cut off at the deadline). Here:
//!
//! * an on-time tick counts `lateness + loop latency`;
//! * a missed tick counts `lateness + max(deadline, late arrival)`: the late arrival is the
//!   Torque's publication after its State's (one hop short of the plant's receipt, which the
//!   plant never reports for a torque it dropped), and where the Torque never came, the
//!   deadline, the least it cost;
//! * a tick on which the plant slipped its schedule (`SCHEDULE_SLIPPED`: it was more than
//!   `catch_up_ticks` behind and re-anchored instead of replaying) stands for the ticks that
//!   were due meanwhile and never ran: it is recorded with HdrHistogram's expected-interval
//!   correction (`recordValueWithExpectedInterval`), which adds `v − h`, `v − 2h`, … down to
//!   `h`, one value per swallowed period.
//!
//! So the percentiles are over every tick the schedule owed, and the miss rate says where the
//! percentile curve of the successful ticks ends (1 − miss rate).

use crate::latency::LatencyHistogram;
use crate::summary::LatencyNs;

/// The largest value back-filled from, ns: [`LatencyHistogram`]'s top, 60 s.
pub const BACKFILL_TOP_NS: u64 = 60_000_000_000;

/// How tick k's Torque reached the plant, as `State(k+1)` reports it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Arrival {
    /// Within the deadline: the loop latency, ns.
    InTime {
        /// `State(k)` published → `Torque(k)` received, ns.
        loop_latency_ns: u64,
    },
    /// Missed: the plant held or failed safe.
    Missed {
        /// `Torque(k)` published − `State(k)` published, ns, when `Torque(k)` came at all.
        late_publish_ns: Option<u64>,
    },
}

/// The end-to-end figure of one run.
#[derive(Debug, Clone)]
pub struct EndToEnd {
    period_ns: u64,
    deadline_ns: u64,
    hist: LatencyHistogram,
    ticks: u64,
    misses: u64,
    backfilled: u64,
}

/// What [`EndToEnd`] reports in `summary.json`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EndToEndNs {
    /// Percentiles over every counted tick, back-filled ones included, ns.
    pub latency: LatencyNs,
    /// Ticks counted (whose arrival the next State reports).
    pub ticks: u64,
    /// Of those, ticks whose Torque missed the deadline.
    pub misses: u64,
    /// `misses / ticks`.
    pub miss_rate: f64,
    /// Values added for periods a schedule slip swallowed.
    pub backfilled: u64,
}

impl EndToEnd {
    /// For a plant of period `period_s` whose deadline is `deadline_fraction` of it.
    #[must_use]
    pub fn new(period_s: f64, deadline_fraction: f64) -> EndToEnd {
        let period_ns = (period_s * 1e9).round().max(1.0) as u64;
        EndToEnd {
            period_ns,
            deadline_ns: (period_s * deadline_fraction * 1e9).round() as u64,
            hist: LatencyHistogram::new(),
            ticks: 0,
            misses: 0,
            backfilled: 0,
        }
    }

    /// Counts one tick: the plant woke `lateness_ns` after its due time, the Torque arrived as
    /// `arrival` says; `slipped` when the plant re-anchored its schedule on this tick.
    /// Returns the tick's end-to-end latency, ns.
    pub fn record(&mut self, lateness_ns: u64, arrival: Arrival, slipped: bool) -> u64 {
        let after_publish_ns = match arrival {
            Arrival::InTime { loop_latency_ns } => loop_latency_ns,
            Arrival::Missed { late_publish_ns } => {
                self.misses += 1;
                late_publish_ns.map_or(self.deadline_ns, |l| l.max(self.deadline_ns))
            }
        };
        let value_ns = lateness_ns.saturating_add(after_publish_ns);
        self.ticks += 1;
        self.hist.record(value_ns);
        if slipped {
            // Bounded by the histogram's top (it saturates there): a damaged or hostile log's
            // absurd lateness must not turn into 10^13 back-filled values.
            let mut missing = value_ns.min(BACKFILL_TOP_NS).saturating_sub(self.period_ns);
            while missing >= self.period_ns {
                self.hist.record(missing);
                self.backfilled += 1;
                missing -= self.period_ns;
            }
        }
        value_ns
    }

    /// The histogram, back-filled values included.
    #[must_use]
    pub fn histogram(&self) -> &LatencyHistogram {
        &self.hist
    }

    /// The summary figure, `None` before any tick.
    #[must_use]
    pub fn summary(&self) -> Option<EndToEndNs> {
        Some(EndToEndNs {
            latency: self.hist.percentiles()?,
            ticks: self.ticks,
            misses: self.misses,
            miss_rate: self.misses as f64 / self.ticks.max(1) as f64,
            backfilled: self.backfilled,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const H: u64 = 1_000_000; // 1 kHz

    fn in_time(l: u64) -> Arrival {
        Arrival::InTime { loop_latency_ns: l }
    }

    #[test]
    fn on_time_ticks_count_lateness_plus_latency() {
        let mut e = EndToEnd::new(1e-3, 0.5);
        assert_eq!(e.record(5_000, in_time(20_000), false), 25_000);
        assert_eq!(e.record(0, in_time(10_000), false), 10_000);
        let s = e.summary().unwrap();
        assert_eq!((s.ticks, s.misses, s.backfilled), (2, 0, 0));
        // (the histogram keeps 3 significant digits)
        assert!((s.latency.max as f64 - 25_000.0).abs() <= 25.0, "{s:?}");
    }

    #[test]
    fn a_miss_counts_at_its_late_arrival_or_at_least_the_deadline() {
        let mut e = EndToEnd::new(1e-3, 0.5);
        // Torque(k) published 700 µs after State(k): past the 500 µs deadline.
        let late = Arrival::Missed {
            late_publish_ns: Some(700_000),
        };
        assert_eq!(e.record(10_000, late, false), 710_000);
        // Published before the deadline but received after it: the deadline is the least.
        let early = Arrival::Missed {
            late_publish_ns: Some(450_000),
        };
        assert_eq!(e.record(0, early, false), 500_000);
        // Never came.
        let never = Arrival::Missed {
            late_publish_ns: None,
        };
        assert_eq!(e.record(2_000, never, false), 502_000);
        let s = e.summary().unwrap();
        assert_eq!((s.ticks, s.misses), (3, 3));
        assert_eq!(s.miss_rate, 1.0);
    }

    #[test]
    fn a_synthetic_run_gives_the_percentiles_computed_by_hand() {
        // 1000 ticks: 990 at 20 µs (lateness 5 + latency 15), 9 misses whose Torque never came
        // (500 µs deadline, lateness 0), and one tick 3.5 periods late on a schedule slip.
        let mut e = EndToEnd::new(1e-3, 0.5);
        for _ in 0..990 {
            e.record(5_000, in_time(15_000), false);
        }
        for _ in 0..9 {
            e.record(
                0,
                Arrival::Missed {
                    late_publish_ns: None,
                },
                false,
            );
        }
        let slip = e.record(3 * H + H / 2, in_time(20_000), true);
        assert_eq!(slip, 3_520_000);
        let s = e.summary().unwrap();
        // The slip swallowed periods: values 2.52 ms and 1.52 ms are added (v − h, v − 2h;
        // 0.52 ms < h ends it).
        assert_eq!(s.backfilled, 2);
        assert_eq!(s.ticks, 1000);
        assert_eq!(s.misses, 9);
        assert!((s.miss_rate - 0.009).abs() < 1e-12);
        assert_eq!(e.histogram().count(), 1002);
        // By hand, over 1002 values sorted: 990 × 20 µs, 9 × 500 µs, 1.52, 2.52, 3.52 ms.
        // p50 (rank 501) is 20 µs, p99 (rank ⌈991.98⌉ = 992) 500 µs, p99.9 (rank 1001)
        // 2.52 ms, the max 3.52 ms.
        let close = |a: u64, b: u64| (a as f64 - b as f64).abs() <= 0.001 * b as f64;
        assert!(close(s.latency.p50, 20_000), "{s:?}");
        assert!(close(s.latency.p99, 500_000), "{s:?}");
        assert!(close(s.latency.p999, 2_520_000), "{s:?}");
        assert!(close(s.latency.max, 3_520_000), "{s:?}");
        // The loop latency of the successful ticks alone would have said 15-20 µs to the max.
    }

    #[test]
    fn an_absurd_slip_back_fills_at_most_up_to_the_histograms_top() {
        let mut e = EndToEnd::new(1e-3, 0.5);
        e.record(u64::MAX, in_time(1), true);
        // 60 s at 1 kHz: 59 999 periods below the top.
        assert_eq!(e.summary().unwrap().backfilled, 59_999);
    }

    #[test]
    fn lateness_alone_is_not_back_filled_unless_the_schedule_slipped() {
        // A plant catching up replays its owed ticks: they exist and count themselves.
        let mut e = EndToEnd::new(1e-3, 0.5);
        e.record(5 * H, in_time(10_000), false);
        assert_eq!(e.summary().unwrap().backfilled, 0);
        assert!(EndToEnd::new(1e-3, 0.5).summary().is_none());
    }
}
