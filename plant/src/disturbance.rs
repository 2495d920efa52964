//! The external disturbance torque Γ_d = Γ_d^slow + Γ_d^pulse of Section 5.1 (docs/configuration.md).

use adrc_common::config::{DisturbanceConfig, PulseShape};
use nalgebra::Vector3;

/// Γ_d(t), N·m, as a pure function of time.
#[derive(Debug, Clone)]
pub struct Disturbance {
    config: DisturbanceConfig,
    scale: f64,
}

impl Disturbance {
    /// The disturbance of a configuration.
    #[must_use]
    pub fn new(config: &DisturbanceConfig) -> Disturbance {
        Disturbance::scaled(config, 1.0)
    }

    /// The disturbance of a configuration times `scale` (`robustness.disturbance_scale`).
    #[must_use]
    pub fn scaled(config: &DisturbanceConfig, scale: f64) -> Disturbance {
        Disturbance {
            config: config.clone(),
            scale,
        }
    }

    /// Γ_d^slow(t) = ((1 + e^{−sin 0.5t·sin 0.3t}) cos 0.1t, −(1 + e^{−sin 0.5t·sin 0.3t}) cos 0.2t,
    /// cos 0.3t)·10⁻³ N·m, scaled by `slow_gain`.
    #[must_use]
    pub fn slow_nm(&self, t_s: f64) -> Vector3<f64> {
        let t = t_s;
        let envelope = 1.0 + (-(0.5 * t).sin() * (0.3 * t).sin()).exp();
        Vector3::new(
            envelope * (0.1 * t).cos(),
            -envelope * (0.2 * t).cos(),
            (0.3 * t).cos(),
        ) * (1e-3 * self.config.slow_gain)
    }

    /// Γ_d^pulse(t) = A·(s₁Ỹ(t − τ₁), s₂Ỹ(t − τ₂), s₃Ỹ(t − τ₃)) N·m: one signed pulse per axis
    /// (the paper's printed row vector, transposed; docs/configuration.md).
    #[must_use]
    pub fn pulse_nm(&self, t_s: f64) -> Vector3<f64> {
        let c = &self.config;
        Vector3::from_fn(|i, _| {
            c.pulse_amplitude_nm
                * c.pulse_sign[i]
                * unit_pulse(
                    c.pulse_shape,
                    c.pulse_width_s,
                    c.logistic_edge_s,
                    t_s - c.pulse_start_s[i],
                )
        })
    }

    /// Γ_d(t), N·m: (slow + pulse) times the scale (× 1 is exact: the paper's bits).
    #[must_use]
    pub fn torque_nm(&self, t_s: f64) -> Vector3<f64> {
        (self.slow_nm(t_s) + self.pulse_nm(t_s)) * self.scale
    }
}

/// The smooth unit pulse Ỹ(s) of width `width_s` starting at s = 0.
///
/// * Hann: ½(1 − cos(2πs/PW)) on [0, PW], 0 elsewhere: C¹, peak 1 at PW/2.
/// * Logistic: σ(s/ε) − σ((s − PW)/ε), a plateau of height ≈ 1 with smooth edges at 0 and PW.
#[must_use]
pub fn unit_pulse(shape: PulseShape, width_s: f64, edge_s: f64, s: f64) -> f64 {
    match shape {
        PulseShape::Hann => {
            if (0.0..=width_s).contains(&s) {
                0.5 * (1.0 - (std::f64::consts::TAU * s / width_s).cos())
            } else {
                0.0
            }
        }
        PulseShape::Logistic => {
            let sigma = |x: f64| 1.0 / (1.0 + (-x).exp());
            sigma(s / edge_s) - sigma((s - width_s) / edge_s)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hann_pulse_has_unit_peak_at_mid_width_and_compact_support() {
        let y = |s| unit_pulse(PulseShape::Hann, 0.25, 0.01, s);
        assert!((y(0.125) - 1.0).abs() < 1e-15);
        assert_eq!(y(-1e-9), 0.0);
        assert_eq!(y(0.25 + 1e-9), 0.0);
        assert!(y(0.0).abs() < 1e-15 && y(0.25).abs() < 1e-15);
    }

    #[test]
    fn logistic_pulse_is_a_plateau() {
        let y = |s| unit_pulse(PulseShape::Logistic, 0.25, 0.005, s);
        assert!((y(0.125) - 1.0).abs() < 1e-9);
        assert!((y(0.0) - 0.5).abs() < 1e-6);
        assert!(y(-0.1) < 1e-8 && y(0.35) < 1e-8);
    }

    #[test]
    fn paper_pulses_are_signed_one_per_axis() {
        let d = Disturbance::new(&DisturbanceConfig::default());
        let p = |t| d.pulse_nm(t);
        assert!((p(2.625) - Vector3::new(7e-3, 0.0, 0.0)).norm() < 1e-15);
        assert!((p(5.125) - Vector3::new(0.0, -7e-3, 0.0)).norm() < 1e-15);
        assert!((p(7.625) - Vector3::new(0.0, 0.0, -7e-3)).norm() < 1e-15);
        assert_eq!(p(1.0), Vector3::zeros());
    }

    #[test]
    fn slow_term_at_time_zero() {
        let d = Disturbance::new(&DisturbanceConfig::default());
        // t = 0: envelope 1 + e⁰ = 2.
        assert!((d.slow_nm(0.0) - Vector3::new(2e-3, -2e-3, 1e-3)).norm() < 1e-18);
    }

    #[test]
    fn only_the_yaw_pulse_exceeds_the_authority() {
        // docs/configuration.md: only the 7.5 s pulse exceeds M32 = 4.9e-3 (on its own axis).
        let d = Disturbance::new(&DisturbanceConfig::default());
        let limit = [9.6e-3, 9.6e-3, 4.9e-3];
        let mut exceed = [false; 3];
        for k in 0..=10_000 {
            let g = d.torque_nm(k as f64 * 1e-3);
            for i in 0..3 {
                exceed[i] |= g[i].abs() > limit[i];
            }
        }
        assert_eq!(exceed, [false, false, true]);
    }
}
