//! The run summary (`summary.json`) and the checks accumulated over ticks.

use adrc_common::config::{Config, Law};
use adrc_common::flags;
use serde::{Deserialize, Serialize};

use crate::ise::Ise;
use crate::record::TickRecord;

/// Latency percentiles, ns (multi-process runs only).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LatencyNs {
    /// Median.
    pub p50: u64,
    /// 99th percentile.
    pub p99: u64,
    /// 99.9th percentile.
    pub p999: u64,
    /// Maximum.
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
    /// Loop latency percentiles, multi-process runs only.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub latency_ns: Option<LatencyNs>,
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
    /// Samples rejected anywhere in the loop; the shells add theirs.
    pub rejected_samples: u64,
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
            torque_limit_nm: config.vehicle.torque_limit_nm,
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
            rejected_samples: 0,
        }
    }

    /// Adds one tick; returns true when its commanded torque violates the bound Γ̄.
    pub fn add(&mut self, r: &TickRecord) -> bool {
        self.ticks += 1;
        self.ise.add(r.error_angle_rad(), &r.omega_e_rad_s);
        self.last_qv_norm = r.q_err_vector_norm();
        if r.tick == self.half_second_tick {
            self.qv_at_half_second = Some(self.last_qv_norm);
        }
        for i in 0..3 {
            self.max_abs_torque_nm[i] = self.max_abs_torque_nm[i].max(r.torque_nm[i].abs());
        }
        let violated = violates_torque_bound(&r.torque_nm, &self.torque_limit_nm);
        self.torque_bound_violations += u64::from(violated);
        self.deadline_misses += u64::from(r.flags & flags::DEADLINE_MISSED != 0);
        self.failsafe_ticks += u64::from(r.flags & flags::FAILSAFE != 0);
        self.degraded_ticks += u64::from(r.flags & flags::DEGRADED != 0);
        violated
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
            latency_ns,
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
}
