//! Per-second histograms of the loop latency and the tick lateness ([`Intervals`]) and their
//! HdrHistogram interval log, the `.hlog` files of a run directory ([`write_interval_log`]),
//! in the format of HdrHistogram's `HistogramLogWriter` (written with the hdrhistogram crate's
//! interval log writer), so that HistogramLogAnalyzer and `HistogramLogProcessor` read it.
//!
//! An interval is one second of the run's CLOCK_MONOTONIC time from the first State's
//! publication: a value is counted in the second in which the State that carries it was
//! published (the loop latency of tick k: `State(k+1)`; the lateness of tick k: `State(k)`).
//! Values come in publication order, so a second is closed once a value of a later second
//! comes; a value of a second already closed (not seen in practice) is counted in the open
//! one, so that no value is ever lost and the intervals always add up to the run's histogram.
//!
//! Recording them is the replay's business (`Recorder::with_intervals`): the live monitor
//! keeps none, its hot path pays nothing for them.

use std::io::{self, Write};
use std::time::{Duration, SystemTime};

use hdrhistogram::serialization::interval_log::IntervalLogWriterBuilder;
use hdrhistogram::serialization::V2Serializer;
use hdrhistogram::Histogram;

use crate::latency::LatencyHistogram;

/// The length of an interval, ns.
pub const INTERVAL_NS: u64 = 1_000_000_000;

/// The longest run of empty seconds written out as empty intervals. A longer gap (a plant
/// stopped for over an hour, or an absurd time stamp in a damaged log) is left as a jump in
/// the start times: the next interval's start still places it, and a stamp near `u64::MAX`
/// cannot make the export write billions of lines.
pub const MAX_EMPTY_RUN: u64 = 3600;

/// One quantity's intervals: the open one, and every closed one as its recorded buckets
/// (value, count) — a few kB a second instead of the 200 kB of a full histogram.
#[derive(Debug, Clone, Default)]
pub struct IntervalSeries {
    open_index: u64,
    open: LatencyHistogram,
    closed: Vec<(u64, Vec<(u64, u64)>)>,
}

impl IntervalSeries {
    /// Records `value_ns` in interval `index` (or the open one, if `index` is already closed).
    fn record(&mut self, value_ns: u64, index: u64) {
        if index > self.open_index {
            self.close();
            self.open_index = index;
        }
        self.open.record(value_ns);
    }

    fn close(&mut self) {
        if self.open.count() == 0 {
            return;
        }
        let buckets = self
            .open
            .histogram()
            .iter_recorded()
            .map(|v| (v.value_iterated_to(), v.count_at_value()))
            .collect();
        self.closed.push((self.open_index, buckets));
        self.open.reset();
    }

    /// Every interval that holds a value, in order: its index (seconds from the origin) and
    /// its histogram (same bounds as [`LatencyHistogram`]'s).
    #[must_use]
    pub fn intervals(&self) -> Vec<(u64, Histogram<u64>)> {
        let mut out: Vec<(u64, Histogram<u64>)> = self
            .closed
            .iter()
            .map(|(i, buckets)| {
                let mut h = LatencyHistogram::new().histogram().clone();
                for &(v, n) in buckets {
                    // The value is its bucket's highest equivalent: it lands in the same bucket.
                    h.saturating_record_n(v, n);
                }
                (*i, h)
            })
            .collect();
        if self.open.count() > 0 {
            out.push((self.open_index, self.open.histogram().clone()));
        }
        out
    }

    /// Values recorded in all intervals.
    #[must_use]
    pub fn count(&self) -> u64 {
        let closed: u64 = self
            .closed
            .iter()
            .flat_map(|(_, b)| b.iter().map(|&(_, n)| n))
            .sum();
        closed + self.open.count()
    }
}

/// The loop latency's and the tick lateness's intervals, and their origin.
#[derive(Debug, Clone, Default)]
pub struct Intervals {
    /// CLOCK_MONOTONIC of the first State's publication, ns: where interval 0 starts.
    origin_ns: Option<u64>,
    /// Loop latency (as `loop_latency.hgrm`).
    pub loop_latency: IntervalSeries,
    /// Tick lateness (as `tick_lateness.hgrm`).
    pub tick_lateness: IntervalSeries,
}

impl Intervals {
    /// Sets the origin to `publish_ns` unless it is set (call with every State: the first
    /// sets it).
    pub fn start_at(&mut self, publish_ns: u64) {
        self.origin_ns.get_or_insert(publish_ns);
    }

    /// CLOCK_MONOTONIC where interval 0 starts, ns (`None` before the first State).
    #[must_use]
    pub fn origin_ns(&self) -> Option<u64> {
        self.origin_ns
    }

    fn index(&self, at_ns: u64) -> u64 {
        at_ns.saturating_sub(self.origin_ns.unwrap_or(at_ns)) / INTERVAL_NS
    }

    /// Records a loop latency carried by a State published at `at_ns`.
    pub fn record_loop_latency(&mut self, value_ns: u64, at_ns: u64) {
        let i = self.index(at_ns);
        self.loop_latency.record(value_ns, i);
    }

    /// Records the lateness of a tick whose State was published at `at_ns`.
    pub fn record_tick_lateness(&mut self, value_ns: u64, at_ns: u64) {
        let i = self.index(at_ns);
        self.tick_lateness.record(value_ns, i);
    }
}

/// Writes `series` as an HdrHistogram interval log: comment lines naming `what`, StartTime and
/// BaseTime at `start` (the wall-clock time of interval 0), then one line per second from 0
/// to the last interval with a value, each 1 s long (an empty histogram for a second without
/// one, so the time axis has no holes, up to [`MAX_EMPTY_RUN`] of them in a row), values in ns.
///
/// # Errors
/// `w`'s, and a histogram that cannot be encoded (as an I/O error of kind `Other`).
pub fn write_interval_log<W: Write>(
    w: &mut W,
    series: &IntervalSeries,
    what: &str,
    start: SystemTime,
) -> io::Result<()> {
    let mut serializer = V2Serializer::new();
    let mut log = IntervalLogWriterBuilder::new()
        .add_comment(&format!(
            "adrc-loop: {what}, ns, one interval per second of the run"
        ))
        .with_start_time(start)
        .with_base_time(start)
        .begin_log_with(w, &mut serializer)?;
    let intervals = series.intervals();
    let empty = LatencyHistogram::new().histogram().clone();
    let mut next = 0u64;
    for (index, h) in &intervals {
        if index - next <= MAX_EMPTY_RUN {
            while next < *index {
                write_one(&mut log, &empty, next)?;
                next += 1;
            }
        }
        write_one(&mut log, h, *index)?;
        next = index + 1;
    }
    Ok(())
}

fn write_one<W: Write>(
    log: &mut hdrhistogram::serialization::interval_log::IntervalLogWriter<'_, '_, W, V2Serializer>,
    h: &Histogram<u64>,
    index: u64,
) -> io::Result<()> {
    log.write_histogram(
        h,
        Duration::from_secs(index),
        Duration::from_nanos(INTERVAL_NS),
        None,
    )
    .map_err(|e| io::Error::other(format!("interval {index}: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;
    use base64::engine::general_purpose::STANDARD;
    use base64::Engine as _;
    use hdrhistogram::serialization::interval_log::{IntervalLogIterator, LogEntry};
    use hdrhistogram::serialization::Deserializer;

    const S: u64 = INTERVAL_NS;

    #[test]
    fn values_go_to_the_second_of_their_publication_and_add_up() {
        let mut iv = Intervals::default();
        iv.start_at(10 * S + 5);
        iv.start_at(99 * S);
        assert_eq!(iv.origin_ns(), Some(10 * S + 5));
        iv.record_loop_latency(1_000, 10 * S + 5);
        iv.record_loop_latency(2_000, 11 * S);
        iv.record_loop_latency(3_000, 11 * S + 6);
        iv.record_loop_latency(4_000, 13 * S + 6);
        // Late: its second (0) is closed; counted in the open one (3).
        iv.record_loop_latency(5_000, 10 * S + 7);
        let got: Vec<(u64, u64)> = iv
            .loop_latency
            .intervals()
            .iter()
            .map(|(i, h)| (*i, h.len()))
            .collect();
        assert_eq!(got, [(0, 2), (1, 1), (3, 2)]);
        assert_eq!(iv.loop_latency.count(), 5);
        assert_eq!(iv.tick_lateness.count(), 0);
    }

    #[test]
    fn the_log_reads_back_one_interval_a_second_with_every_value() {
        let mut iv = Intervals::default();
        iv.start_at(0);
        for k in 0..2500u64 {
            // 0..2.5 s, nothing in second 1.
            if !(1000..2000).contains(&k) {
                iv.record_tick_lateness(k * 7, k * 1_000_000);
            }
        }
        let mut buf = Vec::new();
        let start = SystemTime::UNIX_EPOCH + Duration::from_secs(1_700_000_000);
        write_interval_log(&mut buf, &iv.tick_lateness, "tick lateness", start).unwrap();
        let text = String::from_utf8(buf.clone()).unwrap();
        assert!(text.starts_with("#adrc-loop: tick lateness, ns"), "{text}");
        assert!(text.contains("#[StartTime: 1700000000.000"), "{text}");
        let mut de = Deserializer::new();
        let mut seen = Vec::new();
        for entry in IntervalLogIterator::new(&buf) {
            if let LogEntry::Interval(ilh) = entry.unwrap() {
                let bytes = STANDARD.decode(ilh.encoded_histogram()).unwrap();
                let h: Histogram<u64> = de.deserialize(&mut &bytes[..]).unwrap();
                seen.push((ilh.start_timestamp().as_secs(), ilh.duration(), h.len()));
            }
        }
        let second = Duration::from_secs(1);
        assert_eq!(seen, [(0, second, 1000), (1, second, 0), (2, second, 500)]);
    }
}
