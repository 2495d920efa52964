//! The monitor's latency histograms, [`Histograms`]: one per measured interval, each with the
//! name of the `.hgrm` file it goes to.

use crate::end_to_end::EndToEnd;
use crate::intervals::Intervals;
use crate::latency::LatencyHistogram;
use crate::timing::TimingRow;

/// The monitor's latency histograms, ns.
#[derive(Debug, Clone)]
pub struct Histograms {
    /// Loop latency: `State(k)` published → `Torque(k)` received by the plant.
    pub loop_latency: LatencyHistogram,
    /// `State(k)` published → received by the controller.
    pub state_hop: LatencyHistogram,
    /// `Torque(k)` published → received by the plant.
    pub torque_hop: LatencyHistogram,
    /// The controller's compute time.
    pub controller_compute: LatencyHistogram,
    /// The observer's compute time.
    pub observer_compute: LatencyHistogram,
    /// Age of the estimate used, when the controller received the State.
    pub estimate_age: LatencyHistogram,
    /// How late the plant woke for its ticks.
    pub tick_lateness: LatencyHistogram,
    /// Every tick from its due time to its Torque's arrival, misses and slips included.
    pub end_to_end: EndToEnd,
    /// The loop latency and tick lateness a second at a time (the `.hlog` files), kept only
    /// when asked for ([`Histograms::with_intervals`]): the replay keeps them, the live
    /// monitor does not.
    intervals: Option<Box<Intervals>>,
}

impl Histograms {
    /// Empty histograms for a plant of period `period_s` and deadline `deadline_fraction`·h.
    #[must_use]
    pub fn new(period_s: f64, deadline_fraction: f64) -> Histograms {
        Histograms {
            loop_latency: LatencyHistogram::new(),
            state_hop: LatencyHistogram::new(),
            torque_hop: LatencyHistogram::new(),
            controller_compute: LatencyHistogram::new(),
            observer_compute: LatencyHistogram::new(),
            estimate_age: LatencyHistogram::new(),
            tick_lateness: LatencyHistogram::new(),
            end_to_end: EndToEnd::new(period_s, deadline_fraction),
            intervals: None,
        }
    }

    /// The same, keeping the per-second intervals too.
    #[must_use]
    pub fn with_intervals(mut self) -> Histograms {
        self.intervals = Some(Box::default());
        self
    }

    /// The per-second intervals, when kept.
    #[must_use]
    pub fn intervals(&self) -> Option<&Intervals> {
        self.intervals.as_deref()
    }

    /// A State published at `publish_ns` was accepted (the first starts the intervals).
    pub fn on_state(&mut self, publish_ns: u64) {
        if let Some(iv) = &mut self.intervals {
            iv.start_at(publish_ns);
        }
    }

    /// Records a loop latency carried by the State published at `publish_ns`.
    pub fn record_loop_latency(&mut self, value_ns: u64, publish_ns: u64) {
        self.loop_latency.record(value_ns);
        if let Some(iv) = &mut self.intervals {
            iv.record_loop_latency(value_ns, publish_ns);
        }
    }

    /// Records the timings of one row of `timing.csv`. (The loop latency is not among them:
    /// it is recorded from the State that carries it, `State(k+1)`.)
    pub fn record_row(&mut self, t: &TimingRow) {
        self.tick_lateness.record(t.tick_lateness_ns);
        if let Some(iv) = &mut self.intervals {
            iv.record_tick_lateness(t.tick_lateness_ns, t.state_publish_ns);
        }
        for (hist, v) in [
            (&mut self.state_hop, t.state_hop_ns),
            (&mut self.torque_hop, t.torque_hop_ns),
            (&mut self.controller_compute, t.compute_ns),
            (&mut self.estimate_age, t.estimate_age_ns),
        ] {
            if let Some(v) = v {
                hist.record(v);
            }
        }
    }

    /// Each histogram with the name of its file in a run directory.
    #[must_use]
    pub fn files(&self) -> [(&'static str, &LatencyHistogram); 8] {
        [
            ("loop_latency.hgrm", &self.loop_latency),
            ("state_hop.hgrm", &self.state_hop),
            ("torque_hop.hgrm", &self.torque_hop),
            ("compute.hgrm", &self.controller_compute),
            ("observer_compute.hgrm", &self.observer_compute),
            ("estimate_age.hgrm", &self.estimate_age),
            ("tick_lateness.hgrm", &self.tick_lateness),
            ("end_to_end.hgrm", self.end_to_end.histogram()),
        ]
    }
}
