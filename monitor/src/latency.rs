//! Latency histograms (HdrHistogram) and their percentile-distribution text format.

use std::io::{self, Write};

use hdrhistogram::Histogram;

use crate::summary::LatencyNs;

/// A latency histogram in nanoseconds: 1 ns to 60 s at 3 significant digits, saturating
/// beyond the top so that one absurd outlier cannot fail a run; beside it the exact smallest
/// value and sum, for cyclictest's min and mean (a bucket is up to 0.1 % wide, and a mean of
/// bucket midpoints is not the mean of the values).
#[derive(Debug, Clone)]
pub struct LatencyHistogram {
    hist: Histogram<u64>,
    /// Smallest value recorded (`u64::MAX` before the first).
    min_ns: u64,
    /// Sum of the values recorded; u128, so that no run can overflow it.
    sum_ns: u128,
}

impl Default for LatencyHistogram {
    fn default() -> Self {
        Self::new()
    }
}

impl LatencyHistogram {
    /// An empty histogram.
    #[must_use]
    pub fn new() -> LatencyHistogram {
        LatencyHistogram {
            hist: Histogram::new_with_bounds(1, 60_000_000_000, 3)
                .expect("static bounds are valid"),
            min_ns: u64::MAX,
            sum_ns: 0,
        }
    }

    /// Records one value, ns (0 is recorded as the lowest bucket; the exact min and mean see
    /// the value itself).
    pub fn record(&mut self, value_ns: u64) {
        self.hist.saturating_record(value_ns.max(1));
        self.min_ns = self.min_ns.min(value_ns);
        self.sum_ns += u128::from(value_ns);
    }

    /// Empties the histogram (its buffers kept).
    pub fn reset(&mut self) {
        self.hist.reset();
        self.min_ns = u64::MAX;
        self.sum_ns = 0;
    }

    /// The exact mean of the values recorded, ns (`None` when nothing was).
    #[must_use]
    pub fn mean(&self) -> Option<f64> {
        let n = self.hist.len();
        (n > 0).then(|| self.sum_ns as f64 / n as f64)
    }

    /// The exact smallest value recorded, ns (`None` when nothing was).
    #[must_use]
    pub fn min(&self) -> Option<u64> {
        (!self.hist.is_empty()).then_some(self.min_ns)
    }

    /// Values recorded.
    #[must_use]
    pub fn count(&self) -> u64 {
        self.hist.len()
    }

    /// Percentiles, or `None` when nothing was recorded.
    #[must_use]
    pub fn percentiles(&self) -> Option<LatencyNs> {
        if self.hist.is_empty() {
            return None;
        }
        Some(LatencyNs {
            min: self.min_ns,
            mean: self.sum_ns as f64 / self.hist.len() as f64,
            p50: self.hist.value_at_quantile(0.5),
            p99: self.hist.value_at_quantile(0.99),
            p999: self.hist.value_at_quantile(0.999),
            p9999: self.hist.value_at_quantile(0.9999),
            max: self.hist.max(),
        })
    }

    /// The underlying histogram.
    #[must_use]
    pub fn histogram(&self) -> &Histogram<u64> {
        &self.hist
    }

    /// Writes HdrHistogram's percentile-distribution text format (as Java's
    /// `outputPercentileDistribution` and `HistogramLogProcessor` print it, readable by the
    /// HdrHistogram plotter), with values divided by `unit_ratio` (1000.0 → microseconds).
    pub fn write_percentile_distribution<W: Write>(
        &self,
        w: &mut W,
        unit_ratio: f64,
    ) -> io::Result<()> {
        writeln!(
            w,
            "{:>12} {:>14} {:>10} {:>14}\n",
            "Value", "Percentile", "TotalCount", "1/(1-Percentile)"
        )?;
        let h = &self.hist;
        if !h.is_empty() {
            let mut total = 0u64;
            for v in h.iter_quantiles(5) {
                let value = v.value_iterated_to() as f64 / unit_ratio;
                let q = v.quantile_iterated_to();
                total += v.count_since_last_iteration();
                if q < 1.0 {
                    writeln!(
                        w,
                        "{value:12.3} {q:2.12} {total:10} {:14.2}",
                        1.0 / (1.0 - q)
                    )?;
                } else {
                    writeln!(w, "{value:12.3} {q:2.12} {:10}", h.len())?;
                }
            }
        }
        writeln!(
            w,
            "#[Mean    = {:12.3}, StdDeviation   = {:12.3}]",
            h.mean() / unit_ratio,
            h.stdev() / unit_ratio
        )?;
        writeln!(
            w,
            "#[Max     = {:12.3}, Total count    = {:12}]",
            h.max() as f64 / unit_ratio,
            h.len()
        )?;
        writeln!(
            w,
            "#[Buckets = {:12}, SubBuckets     = {:12}]",
            h.buckets(),
            h.distinct_values()
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_of_a_uniform_sample() {
        let mut h = LatencyHistogram::new();
        for v in 1..=10_000u64 {
            h.record(v * 1000);
        }
        let p = h.percentiles().unwrap();
        // 3 significant digits: each value within 0.1 %.
        let close = |a: u64, b: u64| (a as f64 - b as f64).abs() <= 0.001 * b as f64;
        assert!(close(p.p50, 5_000_000), "{p:?}");
        assert!(close(p.p99, 9_900_000), "{p:?}");
        assert!(close(p.p999, 9_990_000), "{p:?}");
        assert!(close(p.p9999, 9_999_000), "{p:?}");
        assert!(close(p.max, 10_000_000), "{p:?}");
        assert!(LatencyHistogram::new().percentiles().is_none());
        // Exact, not bucketed: 1000 and the mean of 1000..=10_000_000 step 1000.
        assert_eq!(p.min, 1000);
        assert_eq!(p.mean, 5_000_500.0);
    }

    #[test]
    fn min_and_mean_are_the_values_not_their_buckets() {
        let mut h = LatencyHistogram::new();
        assert_eq!((h.min(), h.mean()), (None, None));
        // 123_456 lies in a bucket 64 ns wide; 0 is recorded as 1 in the histogram.
        for v in [123_456u64, 0, 7] {
            h.record(v);
        }
        let p = h.percentiles().unwrap();
        assert_eq!(p.min, 0);
        assert_eq!(p.mean, 123_463.0 / 3.0);
        assert_eq!((h.min(), h.mean()), (Some(0), Some(123_463.0 / 3.0)));
        assert!(p.max >= 123_456 && p.max <= 123_456 + 124, "{p:?}");
    }

    #[test]
    fn a_summary_written_before_min_and_mean_still_reads() {
        let old = r#"{"p50": 1, "p99": 2, "p999": 3, "max": 4}"#;
        let l: LatencyNs = serde_json::from_str(old).unwrap();
        assert_eq!((l.min, l.mean, l.p9999, l.max), (0, 0.0, 0, 4));
    }

    #[test]
    fn text_format_has_the_hdrhistogram_layout() {
        let mut h = LatencyHistogram::new();
        for v in [1000u64, 2000, 3000, 50_000] {
            h.record(v);
        }
        let mut out = Vec::new();
        h.write_percentile_distribution(&mut out, 1000.0).unwrap();
        let text = String::from_utf8(out).unwrap();
        let mut lines = text.lines();
        assert!(lines
            .next()
            .unwrap()
            .contains("Value     Percentile TotalCount 1/(1-Percentile)"));
        assert_eq!(lines.next(), Some(""));
        let rows: Vec<Vec<&str>> = text
            .lines()
            .skip(2)
            .take_while(|l| !l.starts_with('#'))
            .map(|l| l.split_whitespace().collect())
            .collect();
        // Percentiles rise to 1 and the last row counts everything.
        let last = rows.last().unwrap();
        assert_eq!(last[1].parse::<f64>().unwrap(), 1.0);
        assert_eq!(last[2], "4");
        assert!((last[0].parse::<f64>().unwrap() - 50.0).abs() < 0.05);
        assert!(text.contains("#[Max     ="));
        assert!(text.contains("Total count    =            4]"));
    }
}
