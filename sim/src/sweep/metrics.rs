//! One row of the sweep: what a run of a case achieved, computed from its tick records alone,
//! so that the in-process run and the process set's `ticks.csv` give the same row bit for bit
//! (definitions in docs/robustness.md).

use adrc_common::config::{Config, Law};
use adrc_common::flags;
use adrc_monitor::record::TickRecord;
use adrc_monitor::summary::SummaryBuilder;

/// The band a recovered error is back in: twice its level before the pulse, and never tighter
/// than this |q̃_v| (β̃ ≈ 0.11°), so that a run that sat at 1e-5 before the pulse is not asked
/// to get back below the noise of its own numerics.
pub const RECOVERY_FLOOR_QV: f64 = 1e-3;
/// How long before the pulse the error's level is taken, s.
pub const PRE_PULSE_WINDOW_S: f64 = 0.5;
/// A run has converged when every true |q̃_v| of its last [`CONVERGED_WINDOW_S`] is below
/// this (β̃ < 1.15°).
pub const CONVERGED_QV: f64 = 1e-2;
/// The end of the run over which convergence is judged, s.
pub const CONVERGED_WINDOW_S: f64 = 1.0;

/// One case run with one law.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// The case's name.
    pub case: String,
    /// The law.
    pub law: Law,
    /// ISE of the true β̃ (20), rad²·s.
    pub ise_beta: f64,
    /// ISE of the true ω_e (21) per axis, rad²/s.
    pub ise_omega_e: [f64; 3],
    /// Per axis i: the largest true |q̃_v| from the start of axis i's pulse to the start of the
    /// next pulse (or the end of the run); NaN when the pulse starts after the run.
    pub max_qv_after_pulse: [f64; 3],
    /// Per axis: time the controller flagged the axis saturated, s.
    pub saturated_s: [f64; 3],
    /// After the last pulse (the paper's 7.5 s yaw pulse): from its end until |q̃_v| is back in
    /// its band for good, s; `None` when it is not back by the end of the run.
    pub recovery_s: Option<f64>,
    /// Ticks on which some commanded |Γ_i| exceeds the bound Γ̄_i in force.
    pub bound_violations: u64,
    /// max over ticks and axes of |Γ_i| / M_i2 (M_i2 in force): ≤ 1 for law (16).
    pub max_torque_over_m2: f64,
    /// True |q̃_v| at the last tick.
    pub qv_final: f64,
    /// Every true |q̃_v| of the run's last second is finite and below [`CONVERGED_QV`].
    pub converged: bool,
}

/// The row of a run of `config` with `law` whose ticks are `records` (0..=N, in order).
#[must_use]
pub fn row(case: &str, config: &Config, law: Law, records: &[TickRecord]) -> Row {
    let mut summary = SummaryBuilder::new(config, law);
    let h = config.scenario.period_s;
    let (_, m2_nm) = config.saturation_levels_nm();
    let mut saturated_ticks = [0u64; 3];
    let mut max_torque_over_m2: f64 = 0.0;
    let mut qv = Vec::with_capacity(records.len());
    for r in records {
        summary.add(r);
        qv.push(r.true_errors().0.imag().norm());
        for i in 0..3 {
            saturated_ticks[i] += u64::from(r.flags & flags::saturated(i) != 0);
            max_torque_over_m2 = max_torque_over_m2.max(r.torque_nm[i].abs() / m2_nm[i]);
        }
    }
    let s = summary.build(None);
    let t_end = config.scenario.horizon_ticks() as f64 * h;
    let d = &config.disturbance;
    let starts = d.pulse_start_s;
    let max_qv_after_pulse = std::array::from_fn(|i| {
        let next = starts
            .iter()
            .copied()
            .filter(|&t| t > starts[i])
            .fold(f64::INFINITY, f64::min);
        max_over(records, &qv, starts[i], next)
    });
    let last_start = starts.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let converged = records
        .iter()
        .zip(&qv)
        .filter(|(r, _)| r.t_s >= t_end - CONVERGED_WINDOW_S)
        .all(|(_, q)| q.is_finite() && *q < CONVERGED_QV)
        && !records.is_empty();
    Row {
        case: case.to_string(),
        law,
        ise_beta: s.ise_beta,
        ise_omega_e: s.ise_omega_e,
        max_qv_after_pulse,
        saturated_s: saturated_ticks.map(|n| n as f64 * h),
        recovery_s: recovery(records, &qv, last_start, d.pulse_width_s),
        bound_violations: s.torque_bound_violations,
        max_torque_over_m2,
        qv_final: qv.last().copied().unwrap_or(f64::NAN),
        converged,
    }
}

/// The largest |q̃_v| of the ticks with t in [from, to) (NaN when there are none).
fn max_over(records: &[TickRecord], qv: &[f64], from_s: f64, to_s: f64) -> f64 {
    records
        .iter()
        .zip(qv)
        .filter(|(r, _)| r.t_s >= from_s && r.t_s < to_s)
        .map(|(_, q)| *q)
        .fold(f64::NAN, f64::max)
}

/// The recovery after the pulse starting at `start_s` of width `width_s` (docs/robustness.md):
/// band = max(2 × the largest |q̃_v| of the [`PRE_PULSE_WINDOW_S`] before the pulse,
/// [`RECOVERY_FLOOR_QV`]); the recovery time is the first t_k ≥ start + width from which every
/// later |q̃_v| is inside the band, minus start + width. `None` when the last tick is outside
/// the band, or the run ends before the pulse does.
fn recovery(records: &[TickRecord], qv: &[f64], start_s: f64, width_s: f64) -> Option<f64> {
    let end_s = start_s + width_s;
    if records.last().is_none_or(|r| r.t_s < end_s) {
        return None;
    }
    let before = max_over(records, qv, start_s - PRE_PULSE_WINDOW_S, start_s);
    let band = (2.0 * before).max(RECOVERY_FLOOR_QV);
    let mut back_at = None;
    for (r, q) in records.iter().zip(qv).filter(|(r, _)| r.t_s >= end_s) {
        if q.is_finite() && *q <= band {
            back_at.get_or_insert(r.t_s);
        } else {
            back_at = None;
        }
    }
    back_at.map(|t| t - end_s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_nominal_row_has_the_summarys_indices_and_the_paper_behaviour() {
        let mut config = Config::default();
        config.scenario.horizon_s = 4.0;
        let run = crate::simulate(&config, Law::Adrc).unwrap();
        let r = row("nominal", &config, Law::Adrc, &run.records);
        assert_eq!(r.ise_beta.to_bits(), run.summary.ise_beta.to_bits());
        assert_eq!(r.ise_omega_e, run.summary.ise_omega_e);
        assert_eq!(r.qv_final, run.summary.qv_norm_final);
        assert_eq!(r.bound_violations, 0);
        assert!(r.max_torque_over_m2 <= 1.0);
        assert!(r.converged, "{r:?}");
        // The 2.5 s pulse is inside the run; the others start after it.
        assert!(r.max_qv_after_pulse[0] > 0.0 && r.max_qv_after_pulse[1].is_nan());
        // The last pulse (7.5 s) ends after the run: no recovery to speak of.
        assert_eq!(r.recovery_s, None);
    }

    fn record(t_s: f64, qv: f64) -> TickRecord {
        let w = (1.0 - qv * qv).sqrt();
        TickRecord {
            tick: (t_s * 1e3).round() as u64,
            t_s,
            q: [w, qv, 0.0, 0.0],
            omega_rad_s: [0.0; 3],
            q_d: [1.0, 0.0, 0.0, 0.0],
            omega_d_rad_s: [0.0; 3],
            q_err: [w, qv, 0.0, 0.0],
            omega_e_rad_s: [0.0; 3],
            torque_nm: [0.0; 3],
            zeta_hat_nm: [0.0; 3],
            disturbance_nm: [0.0; 3],
            flags: 0,
            zeta_nm: [0.0; 3],
        }
    }

    #[test]
    fn recovery_is_measured_from_the_pulse_end_to_the_last_entry_into_the_band() {
        // Level 1e-3 before a pulse at 1 s of 0.25 s: band 2e-3. Out until 1.5 s, back in,
        // out once more at 1.6 s, in for good from 1.7 s.
        let qv = |t: f64| match t {
            t if t < 1.0 => 1e-3,
            t if t < 1.5 => 0.1,
            t if (1.6..1.7).contains(&t) => 0.01,
            _ => 1.5e-3,
        };
        let records: Vec<TickRecord> = (0..3000)
            .map(|k| record(k as f64 * 1e-3, qv(k as f64 * 1e-3)))
            .collect();
        let q: Vec<f64> = records
            .iter()
            .map(|r| r.true_errors().0.imag().norm())
            .collect();
        let r = recovery(&records, &q, 1.0, 0.25).unwrap();
        assert!((r - 0.45).abs() < 1e-9, "{r}");
        // Never back: none.
        let mut stuck = records.clone();
        stuck.last_mut().unwrap().q = [0.0, 1.0, 0.0, 0.0];
        let q: Vec<f64> = stuck
            .iter()
            .map(|r| r.true_errors().0.imag().norm())
            .collect();
        assert_eq!(recovery(&stuck, &q, 1.0, 0.25), None);
        // Already in the band when the pulse ends: 0.
        let flat: Vec<TickRecord> = (0..3000).map(|k| record(k as f64 * 1e-3, 1e-4)).collect();
        let q: Vec<f64> = flat
            .iter()
            .map(|r| r.true_errors().0.imag().norm())
            .collect();
        assert_eq!(recovery(&flat, &q, 1.0, 0.25), Some(0.0));
    }
}
