//! The monitor's latency histograms, [`Histograms`]: one per measured interval, each with the
//! name of the `.hgrm` file it goes to.

use crate::latency::LatencyHistogram;
use crate::timing::TimingRow;

/// The monitor's latency histograms, ns.
#[derive(Debug, Clone, Default)]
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
}

impl Histograms {
    /// Records the timings of one row of `timing.csv`. (The loop latency is not among them:
    /// it is recorded from the State that carries it, `State(k+1)`.)
    pub fn record_row(&mut self, t: &TimingRow) {
        self.tick_lateness.record(t.tick_lateness_ns);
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
    pub fn files(&self) -> [(&'static str, &LatencyHistogram); 7] {
        [
            ("loop_latency.hgrm", &self.loop_latency),
            ("state_hop.hgrm", &self.state_hop),
            ("torque_hop.hgrm", &self.torque_hop),
            ("compute.hgrm", &self.controller_compute),
            ("observer_compute.hgrm", &self.observer_compute),
            ("estimate_age.hgrm", &self.estimate_age),
            ("tick_lateness.hgrm", &self.tick_lateness),
        ]
    }
}
