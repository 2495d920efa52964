//! Latency histograms (HdrHistogram) and their percentile-distribution text format.

use std::io::{self, Write};

use hdrhistogram::Histogram;

use crate::summary::LatencyNs;

/// A latency histogram in nanoseconds: 1 ns to 60 s at 3 significant digits, saturating
/// beyond the top so that one absurd outlier cannot fail a run.
#[derive(Debug, Clone)]
pub struct LatencyHistogram {
    hist: Histogram<u64>,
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
        }
    }

    /// Records one value, ns (0 is recorded as the lowest bucket).
    pub fn record(&mut self, value_ns: u64) {
        self.hist.saturating_record(value_ns.max(1));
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
