//! The run summary (`summary.json`) and the checks accumulated over ticks.

use adrc_common::attitude::error_angle_rad;
use adrc_common::config::{Config, Law};
use adrc_common::flags;
use adrc_common::proposition2::{self, NotMet};
use adrc_common::replica::Replica;
use serde::{Deserialize, Serialize};

use crate::faults::Faults;
use crate::ise::Ise;
use crate::record::TickRecord;

/// Latency statistics, ns (multi-process runs only): cyclictest's min / mean / max beside
/// HdrHistogram's percentiles.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LatencyNs {
    /// Smallest value recorded, exact (not a histogram bucket); absent (0) in files written
    /// before it was added.
    #[serde(default)]
    pub min: u64,
    /// Mean of the values recorded, exact (their sum over their count, not the histogram's
    /// bucketed mean); absent (0) in files written before it was added.
    #[serde(default)]
    pub mean: f64,
    /// Median.
    pub p50: u64,
    /// 99th percentile.
    pub p99: u64,
    /// 99.9th percentile.
    pub p999: u64,
    /// 99.99th percentile: from a 10 s run at 1 kHz, the tenth-worst tick; absent (0) in
    /// files written before it was added.
    #[serde(default)]
    pub p9999: u64,
    /// Maximum: the histogram's (the highest value of the largest value's bucket, at most
    /// 0.1 % above the exact maximum at 3 significant digits), as in the `.hgrm` files.
    pub max: u64,
}

/// What a run achieved, as written to `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// `adrc` or `quaternion-pd`.
    pub law: String,
    /// Ticks recorded.
    pub ticks: u64,
    /// Control period, s.
    pub period_s: f64,
    /// ISE of β̃ (20), rad²·s.
    pub ise_beta: f64,
    /// ISE of ω_e,1..3 (21), rad²/s.
    pub ise_omega_e: [f64; 3],
    /// |q̃_v| at the last tick.
    pub qv_norm_final: f64,
    /// |q̃_v| at t = 0.5 s (the paper quotes ≈ 4.1e-3 for law (16)); null if the run is shorter.
    pub qv_norm_at_0_5s: Option<f64>,
    /// max_k |Γ_i(k)| of the commanded torque, N·m.
    pub max_abs_torque_nm: [f64; 3],
    /// The actuator limits Γ̄, N·m.
    pub torque_limit_nm: [f64; 3],
    /// Ticks on which some commanded |Γ_i| > Γ̄_i.
    pub torque_bound_violations: u64,
    /// Ticks on which the plant missed the torque deadline.
    pub deadline_misses: u64,
    /// Ticks run in failsafe (zero torque).
    pub failsafe_ticks: u64,
    /// Ticks the controller ran without feedforward.
    pub degraded_ticks: u64,
    /// Samples rejected (non-finite, stale, out of order, wrong epoch).
    pub rejected_samples: u64,
    /// The sufficient conditions of Proposition 2 that the run's gains do not meet, with both
    /// sides ([`adrc_common::proposition2`]); empty (and left out) when all hold.
    #[serde(skip_serializing_if = "Vec::is_empty", default)]
    pub proposition2_not_met: Vec<NotMet>,
    /// Loop latency percentiles, multi-process runs only.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub latency_ns: Option<LatencyNs>,
    // The fields below are written by the monitor process only (multi-process runs); the
    // in-process simulation leaves them out.
    /// `realtime` or `lockstep`.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub mode: Option<String>,
    /// Rows written without a torque: the controller's `Torque(k)` never reached the monitor
    /// (their controller columns are NaN; not counted as bound violations nor in the ISE).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub ticks_without_torque: Option<u64>,
    /// Ticks of the plant's run the monitor never saw (gaps in `State`, e.g. its queue
    /// overflowed in realtime): they have no row.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub lost_ticks: Option<u64>,
    /// Ticks on which the plant *applied* some |Γ_i| > Γ̄_i (it must never happen).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub applied_torque_violations: Option<u64>,
    /// Times the plant restarted (a new epoch) during the recording.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub plant_restarts: Option<u64>,
    /// Ticks at which the plant, more than `catch_up_ticks` periods behind (stopped or
    /// descheduled), re-anchored its schedule instead of replaying the missed ticks.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub schedule_slips: Option<u64>,
    /// Torques that had no row to join (their State was lost, or their row had already been
    /// written without torque); their bound is still checked.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub unmatched_torques: Option<u64>,
    /// States received per second of wall time between the first and the last one.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub tick_rate_hz: Option<f64>,
    /// Where the rejected samples were rejected (they sum to `rejected_samples`).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub rejected_by: Option<RejectedBy>,
    /// Percentiles of the other timing histograms.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub timing_ns: Option<TimingNs>,
    /// Every tick from its due time to its Torque's arrival, misses at their late arrival (at
    /// least the deadline), periods swallowed by a schedule slip back-filled
    /// ([`crate::end_to_end`]).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub end_to_end_ns: Option<crate::end_to_end::EndToEndNs>,
    /// Runs with a hot standby: which replica of the controller and of the observer served,
    /// from the rows (`ticks.csv`'s `torque_from`, `estimate_from`).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub standby: Option<StandbySummary>,
    /// Losses and recoveries of each process, and the run's fault counters.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub faults: Option<Faults>,
    /// What the machine did to the run (the monitor's noise record, `noise-samples.csv`,
    /// over the run's ticks); left out when the run directory has no record.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub noise: Option<crate::noise::analysis::NoiseSummary>,
}

/// Who served the controller and the observer in a run with a hot standby (`standby`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct StandbySummary {
    /// The controller replica whose torque the plant applied.
    pub controller: ServedBy,
    /// The observer replica whose estimate the applied torque used.
    pub observer: ServedBy,
}

/// Who served one role, tick by tick ([`StandbySummary`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ServedBy {
    /// Ticks served by replica a.
    pub ticks_a: u64,
    /// Ticks served by replica b.
    pub ticks_b: u64,
    /// Switches of who served, from one served tick to the next.
    pub failovers: u64,
    /// The replica that served the last served tick (`null`: none did).
    pub serving: Option<Replica>,
}

impl ServedBy {
    /// One more row, served by `by` (none: nothing served it, which neither counts nor switches).
    pub fn add(&mut self, by: Option<Replica>) {
        let Some(r) = by else {
            return;
        };
        match r {
            Replica::A => self.ticks_a += 1,
            Replica::B => self.ticks_b += 1,
        }
        if self.serving.is_some_and(|s| s != r) {
            self.failovers += 1;
        }
        self.serving = Some(r);
    }
}

/// Rejected samples by the process that rejected them.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RejectedBy {
    /// Inputs the plant rejected (from its `State` headers).
    pub plant: u64,
    /// Inputs the controller rejected (from its `Torque` headers).
    pub controller: u64,
    /// Inputs the observer rejected (from its `Estimate` headers).
    pub observer: u64,
    /// Samples the monitor itself rejected.
    pub monitor: u64,
}

impl RejectedBy {
    /// All rejections.
    #[must_use]
    pub fn total(&self) -> u64 {
        self.plant + self.controller + self.observer + self.monitor
    }
}

/// Percentiles of the per-hop timing histograms, ns (`None` when nothing was recorded).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct TimingNs {
    /// State published → received by the controller.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub state_hop: Option<LatencyNs>,
    /// Torque published → received by the plant.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub torque_hop: Option<LatencyNs>,
    /// The controller's compute time.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub controller_compute: Option<LatencyNs>,
    /// The observer's compute time.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub observer_compute: Option<LatencyNs>,
    /// Age of the estimate the controller used, at the time it received the State.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub estimate_age: Option<LatencyNs>,
    /// How late the plant woke for its ticks.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub tick_lateness: Option<LatencyNs>,
}

/// Accumulates a [`Summary`] tick by tick.
#[derive(Debug, Clone)]
pub struct SummaryBuilder {
    law: Law,
    period_s: f64,
    torque_limit_nm: [f64; 3],
    ise: Ise,
    ticks: u64,
    last_qv_norm: f64,
    qv_at_half_second: Option<f64>,
    half_second_tick: u64,
    max_abs_torque_nm: [f64; 3],
    torque_bound_violations: u64,
    deadline_misses: u64,
    failsafe_ticks: u64,
    degraded_ticks: u64,
    ticks_without_torque: u64,
    applied_torque_violations: u64,
    schedule_slips: u64,
    /// Samples rejected anywhere in the loop; the shells add theirs.
    pub rejected_samples: u64,
    proposition2_not_met: Vec<NotMet>,
}

/// True when some |Γ_i| exceeds Γ̄_i (NaN counts as a violation).
#[must_use]
pub fn violates_torque_bound(torque_nm: &[f64; 3], limit_nm: &[f64; 3]) -> bool {
    torque_nm
        .iter()
        .zip(limit_nm)
        .any(|(t, l)| t.abs() > *l || t.is_nan())
}

impl SummaryBuilder {
    /// An empty summary for a run of `config` with `law`.
    #[must_use]
    pub fn new(config: &Config, law: Law) -> SummaryBuilder {
        let period_s = config.scenario.period_s;
        SummaryBuilder {
            law,
            period_s,
            torque_limit_nm: config.torque_limit_nm(),
            ise: Ise::new(period_s),
            ticks: 0,
            last_qv_norm: f64::NAN,
            qv_at_half_second: None,
            half_second_tick: (0.5 / period_s).round() as u64,
            max_abs_torque_nm: [0.0; 3],
            torque_bound_violations: 0,
            deadline_misses: 0,
            failsafe_ticks: 0,
            degraded_ticks: 0,
            ticks_without_torque: 0,
            applied_torque_violations: 0,
            schedule_slips: 0,
            rejected_samples: 0,
            proposition2_not_met: proposition2::not_met(config),
        }
    }

    /// Adds one tick; returns true when its commanded torque violates the bound Γ̄.
    ///
    /// The ISE (19)–(21) and |q̃_v| are of the true errors ([`TickRecord::true_errors`]): with
    /// a sensor model the controller's own q̃ and ω_e are of its measurement; with the ideal
    /// sensor both are the same bits.
    pub fn add(&mut self, r: &TickRecord) -> bool {
        self.ticks += 1;
        let (q_err, omega_e) = r.true_errors();
        self.ise.add(error_angle_rad(&q_err), &omega_e.into());
        self.last_qv_norm = q_err.imag().norm();
        if r.tick == self.half_second_tick {
            self.qv_at_half_second = Some(self.last_qv_norm);
        }
        let violated = self.check_commanded_torque(&r.torque_nm);
        self.count_flags(r.flags);
        violated
    }

    /// Adds a tick whose `Torque(k)` never came: counts it (and its State's flags) but leaves the
    /// ISE, |q̃_v| and the torque-bound check alone, since its controller columns are unknown.
    pub fn add_without_torque(&mut self, r: &TickRecord) {
        self.ticks += 1;
        self.ticks_without_torque += 1;
        self.count_flags(r.flags);
    }

    /// Checks a commanded torque against Γ̄ (and updates max |Γ_i|) without adding a tick: for
    /// a torque that has no row; [`SummaryBuilder::add`] does this for every row.
    pub fn check_commanded_torque(&mut self, torque_nm: &[f64; 3]) -> bool {
        for i in 0..3 {
            self.max_abs_torque_nm[i] = self.max_abs_torque_nm[i].max(torque_nm[i].abs());
        }
        let violated = violates_torque_bound(torque_nm, &self.torque_limit_nm);
        self.torque_bound_violations += u64::from(violated);
        violated
    }

    /// Checks the torque the plant *applied* against Γ̄ (it must never exceed it); returns true
    /// and counts the tick when it does.
    pub fn check_applied_torque(&mut self, applied_nm: &[f64; 3]) -> bool {
        let violated = violates_torque_bound(applied_nm, &self.torque_limit_nm);
        self.applied_torque_violations += u64::from(violated);
        violated
    }

    /// Sets the law reported (the monitor learns it from the first `Torque`).
    pub fn set_law(&mut self, law: Law) {
        self.law = law;
    }

    /// Ticks added so far (with or without torque).
    #[must_use]
    pub fn ticks(&self) -> u64 {
        self.ticks
    }

    /// Ticks added by [`SummaryBuilder::add_without_torque`].
    #[must_use]
    pub fn ticks_without_torque(&self) -> u64 {
        self.ticks_without_torque
    }

    /// Ticks counted by [`SummaryBuilder::check_applied_torque`].
    #[must_use]
    pub fn applied_torque_violations(&self) -> u64 {
        self.applied_torque_violations
    }

    /// Ticks flagged `SCHEDULE_SLIPPED` so far.
    #[must_use]
    pub fn schedule_slips(&self) -> u64 {
        self.schedule_slips
    }

    fn count_flags(&mut self, f: u32) {
        self.schedule_slips += u64::from(f & flags::SCHEDULE_SLIPPED != 0);
        self.deadline_misses += u64::from(f & flags::DEADLINE_MISSED != 0);
        self.failsafe_ticks += u64::from(f & flags::FAILSAFE != 0);
        self.degraded_ticks += u64::from(f & flags::DEGRADED != 0);
    }

    /// The summary so far.
    #[must_use]
    pub fn build(&self, latency_ns: Option<LatencyNs>) -> Summary {
        Summary {
            law: self.law.name().to_string(),
            ticks: self.ticks,
            period_s: self.period_s,
            ise_beta: self.ise.beta(),
            ise_omega_e: self.ise.omega_e(),
            qv_norm_final: self.last_qv_norm,
            qv_norm_at_0_5s: self.qv_at_half_second,
            max_abs_torque_nm: self.max_abs_torque_nm,
            torque_limit_nm: self.torque_limit_nm,
            torque_bound_violations: self.torque_bound_violations,
            deadline_misses: self.deadline_misses,
            failsafe_ticks: self.failsafe_ticks,
            degraded_ticks: self.degraded_ticks,
            rejected_samples: self.rejected_samples,
            proposition2_not_met: self.proposition2_not_met.clone(),
            latency_ns,
            mode: None,
            ticks_without_torque: None,
            lost_ticks: None,
            applied_torque_violations: None,
            plant_restarts: None,
            schedule_slips: None,
            unmatched_torques: None,
            tick_rate_hz: None,
            rejected_by: None,
            timing_ns: None,
            end_to_end_ns: None,
            standby: None,
            faults: None,
            noise: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use adrc_common::sample::{State, Torque};

    #[test]
    fn counts_bound_violations_per_tick() {
        let c = Config::default();
        let mut b = SummaryBuilder::new(&c, Law::QuaternionPd);
        let s = State::default();
        let mut t = Torque {
            q_err: [1.0, 0.0, 0.0, 0.0],
            ..Torque::default()
        };
        t.torque_nm = [9.6e-3, -9.6e-3, 4.9e-3];
        assert!(!b.add(&TickRecord::new(&c, &s, &t)));
        t.torque_nm = [0.0, 0.0, -4.9001e-3];
        assert!(b.add(&TickRecord::new(&c, &s, &t)));
        let sum = b.build(None);
        assert_eq!(sum.torque_bound_violations, 1);
        assert_eq!(sum.max_abs_torque_nm, [9.6e-3, 9.6e-3, 4.9001e-3]);
        assert_eq!(sum.ticks, 2);
    }

    #[test]
    fn nan_torque_is_a_violation() {
        assert!(violates_torque_bound(&[f64::NAN, 0.0, 0.0], &[1.0; 3]));
    }

    #[test]
    fn summary_json_has_the_contract_fields() {
        let b = SummaryBuilder::new(&Config::default(), Law::Adrc);
        let v = serde_json::to_value(b.build(None)).unwrap();
        for key in [
            "law",
            "ticks",
            "ise_beta",
            "ise_omega_e",
            "qv_norm_final",
            "torque_bound_violations",
            "deadline_misses",
            "rejected_samples",
        ] {
            assert!(v.get(key).is_some(), "missing {key}");
        }
        assert_eq!(v["law"], "adrc");
    }

    #[test]
    fn in_process_summary_has_none_of_the_monitor_fields() {
        let b = SummaryBuilder::new(&Config::default(), Law::Adrc);
        let v = serde_json::to_value(b.build(None)).unwrap();
        for key in [
            "latency_ns",
            "mode",
            "ticks_without_torque",
            "lost_ticks",
            "applied_torque_violations",
            "plant_restarts",
            "unmatched_torques",
            "tick_rate_hz",
            "rejected_by",
            "timing_ns",
            "end_to_end_ns",
            "standby",
            "faults",
            "noise",
        ] {
            assert!(v.get(key).is_none(), "unexpected {key}");
        }
    }

    #[test]
    fn a_tick_without_torque_counts_but_stays_out_of_ise_and_bounds() {
        let c = Config::default();
        let mut b = SummaryBuilder::new(&c, Law::Adrc);
        let s = State {
            header: adrc_common::sample::Header {
                flags: flags::DEADLINE_MISSED | flags::FAILSAFE,
                ..Default::default()
            },
            ..State::default()
        };
        let t = Torque {
            q_err: [1.0, 0.0, 0.0, 0.0],
            ..Torque::default()
        };
        let mut r = TickRecord::new(&c, &s, &t);
        r.torque_nm = [f64::NAN; 3];
        r.omega_e_rad_s = [f64::NAN; 3];
        r.q_err = [f64::NAN; 4];
        b.add_without_torque(&r);
        assert!(b.check_applied_torque(&[0.0, 0.0, 5e-3]));
        assert!(!b.check_applied_torque(&[9.6e-3, 0.0, 0.0]));
        b.set_law(Law::QuaternionPd);
        let sum = b.build(None);
        assert_eq!(sum.ticks, 1);
        assert_eq!(b.ticks_without_torque(), 1);
        assert_eq!(b.applied_torque_violations(), 1);
        assert_eq!(sum.torque_bound_violations, 0);
        assert_eq!(sum.ise_beta, 0.0);
        assert_eq!(sum.max_abs_torque_nm, [0.0; 3]);
        assert_eq!((sum.deadline_misses, sum.failsafe_ticks), (1, 1));
        assert_eq!(sum.law, "quaternion-pd");
    }
}
