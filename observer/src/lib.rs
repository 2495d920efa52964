//! The extended state observer (ESO) of eq. (13), one independent chain per axis.
//!
//! Continuous form, per axis i, with measured y = ω_e,i and input u = Γ_i:
//! ω̂̇_e = u/J + η₁ + L₂ē, η̇₁ = η₂ + L₁ē, η̇₂ = L₀ē, ē = y − ω̂_e, where η₁ = ζ/J and
//! L₂ = 3ω_o, L₁ = 3ω_o², L₀ = ω_o³ put all three error poles at −ω_o (docs/configuration.md).
//!
//! Discretisation (docs/design.md, Processes; docs/configuration.md):
//! * **ZOH, predictive** (default): x̂(k+1) = Φx̂(k) + Γu(k) + L_p(y(k) − x̂₁(k)) with the
//!   exact zero-order-hold model Φ = [[1, h, h²/2], [0, 1, h], [0, 0, 1]], Γ = [h/J, 0, 0]ᵀ and
//!   L_p chosen so that Φ − L_pC has a triple eigenvalue β = e^{−ω_o h};
//! * **forward Euler**: x̂(k+1) = x̂(k) + h·f(x̂(k), u(k), y(k)), eigenvalues 1 − ω_o h,
//!   unstable for ω_o h ≥ 2 (refused by config validation).
//!
//! Both compute `Estimate(k+1)` from `Torque(k)`: the observer runs while the plant
//! integrates and adds no latency to the critical path.
//!
//! ```
//! use adrc_common::config::Config;
//! use adrc_observer::Eso;
//! use nalgebra::Vector3;
//!
//! let config = Config::default();
//! let mut eso = Eso::new(&config).unwrap();
//! let next = eso.update(&Vector3::zeros(), &Vector3::zeros());
//! assert_eq!(next.zeta_hat_nm, Vector3::zeros());
//! ```
#![deny(missing_docs)]

pub mod node;
pub mod process;

use adrc_common::config::{Config, ConfigError, Discretisation};
use nalgebra::{Matrix3, Vector3};

pub use node::Observer;

/// Gains of one axis' discrete observer: x̂(k+1) = Φx̂ + g·u + l·(y − x̂₁).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisGains {
    /// State transition Φ.
    pub phi: Matrix3<f64>,
    /// Input column g (multiplies u = Γ_i, N·m).
    pub input: Vector3<f64>,
    /// Output-injection column l.
    pub injection: Vector3<f64>,
}

impl AxisGains {
    /// Gains of the predictive ZOH observer for bandwidth ω_o, period h and inertia J_i.
    #[must_use]
    pub fn zoh(bandwidth_rad_s: f64, period_s: f64, inertia_kg_m2: f64) -> AxisGains {
        let h = period_s;
        let beta = (-bandwidth_rad_s * h).exp();
        let b = 1.0 - beta;
        AxisGains {
            phi: Matrix3::new(1.0, h, 0.5 * h * h, 0.0, 1.0, h, 0.0, 0.0, 1.0),
            input: Vector3::new(h / inertia_kg_m2, 0.0, 0.0),
            injection: Vector3::new(
                3.0 * b,
                b * b * (5.0 + beta) / (2.0 * h),
                b * b * b / (h * h),
            ),
        }
    }

    /// Gains of the forward-Euler observer: x̂ + h(Ax̂ + Bu + L(y − x̂₁)).
    #[must_use]
    pub fn euler(bandwidth_rad_s: f64, period_s: f64, inertia_kg_m2: f64) -> AxisGains {
        let (h, w) = (period_s, bandwidth_rad_s);
        AxisGains {
            phi: Matrix3::new(1.0, h, 0.0, 0.0, 1.0, h, 0.0, 0.0, 1.0),
            input: Vector3::new(h / inertia_kg_m2, 0.0, 0.0),
            injection: Vector3::new(3.0 * w, 3.0 * w * w, w * w * w) * h,
        }
    }

    /// The estimation-error transition Φ − l·C with C = [1, 0, 0]: e(k+1) = (Φ − lC)e(k)
    /// when the disturbance is constant.
    #[must_use]
    pub fn error_transition(&self) -> Matrix3<f64> {
        let mut m = self.phi;
        for r in 0..3 {
            m[(r, 0)] -= self.injection[r];
        }
        m
    }
}

/// The observer's state after an update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EsoOutput {
    /// ζ̂ = J η₁, N·m: the feedforward for the next tick.
    pub zeta_hat_nm: Vector3<f64>,
    /// η₂, rad/s³.
    pub eta2: Vector3<f64>,
    /// ω̂_e, rad/s.
    pub omega_e_hat_rad_s: Vector3<f64>,
    /// Measurements processed since the last (re)initialisation.
    pub measurements: u64,
}

/// The three-axis ESO (13), discretised per the config.
#[derive(Debug, Clone)]
pub struct Eso {
    gains: [AxisGains; 3],
    inertia_kg_m2: Vector3<f64>,
    torque_limit_nm: Vector3<f64>,
    /// Rows: axis; columns: (ω̂_e, η₁, η₂).
    x: [Vector3<f64>; 3],
    measurements: u64,
}

impl Eso {
    /// An observer with the gains of `config.observer`, not yet initialised.
    pub fn new(config: &Config) -> Result<Eso, ConfigError> {
        config.validate()?;
        let o = &config.observer;
        let h = config.scenario.period_s;
        let j = config.vehicle.inertia_kg_m2;
        let gains = std::array::from_fn(|i| match o.discretisation {
            Discretisation::Zoh => AxisGains::zoh(o.bandwidth_rad_s, h, j[i]),
            Discretisation::Euler => AxisGains::euler(o.bandwidth_rad_s, h, j[i]),
        });
        Ok(Eso {
            gains,
            inertia_kg_m2: Vector3::from(j),
            // The bound in force: the plant applies no more (a scaled bound included).
            torque_limit_nm: Vector3::from(config.torque_limit_nm()),
            x: [Vector3::zeros(); 3],
            measurements: 0,
        })
    }

    /// Forgets everything: the next update re-initialises from its measurement.
    pub fn reset(&mut self) {
        self.x = [Vector3::zeros(); 3];
        self.measurements = 0;
    }

    /// The gains of axis `i` (0-based).
    #[must_use]
    pub fn gains(&self, i: usize) -> &AxisGains {
        &self.gains[i]
    }

    /// Measurements processed since the last reset.
    #[must_use]
    pub fn measurements(&self) -> u64 {
        self.measurements
    }

    /// Corrects with ω_e(k), propagates with Γ(k) clamped to Γ̄ (the plant applies no more),
    /// and returns the estimate for tick k+1.
    ///
    /// The first measurement after a reset sets x̂ = (ω_e(k), 0, 0): the innovation is then zero
    /// and the initial peaking of a zero-initialised observer is avoided (docs/configuration.md).
    pub fn update(&mut self, omega_e_rad_s: &Vector3<f64>, torque_nm: &Vector3<f64>) -> EsoOutput {
        if self.measurements == 0 {
            for i in 0..3 {
                self.x[i] = Vector3::new(omega_e_rad_s[i], 0.0, 0.0);
            }
        }
        for i in 0..3 {
            let limit = self.torque_limit_nm[i];
            let u = torque_nm[i].clamp(-limit, limit);
            let g = &self.gains[i];
            let innovation = omega_e_rad_s[i] - self.x[i][0];
            self.x[i] = g.phi * self.x[i] + g.input * u + g.injection * innovation;
        }
        self.measurements += 1;
        self.output()
    }

    /// Propagates one period without a measurement (a tick whose `Torque` never arrived), with
    /// the torque the plant held over it.
    pub fn predict(&mut self, torque_nm: &Vector3<f64>) -> EsoOutput {
        for i in 0..3 {
            let limit = self.torque_limit_nm[i];
            let u = torque_nm[i].clamp(-limit, limit);
            let g = &self.gains[i];
            self.x[i] = g.phi * self.x[i] + g.input * u;
        }
        self.output()
    }

    /// The current estimate (for tick k+1 after the update of tick k).
    #[must_use]
    pub fn output(&self) -> EsoOutput {
        EsoOutput {
            zeta_hat_nm: Vector3::from_fn(|i, _| self.inertia_kg_m2[i] * self.x[i][1]),
            eta2: Vector3::from_fn(|i, _| self.x[i][2]),
            omega_e_hat_rad_s: Vector3::from_fn(|i, _| self.x[i][0]),
            measurements: self.measurements,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Coefficients (c₂, c₁, c₀) of det(zI − M) = z³ − c₂z² + c₁z − c₀.
    fn char_poly(m: &Matrix3<f64>) -> (f64, f64, f64) {
        let minors = m[(0, 0)] * m[(1, 1)] - m[(0, 1)] * m[(1, 0)] + m[(0, 0)] * m[(2, 2)]
            - m[(0, 2)] * m[(2, 0)]
            + m[(1, 1)] * m[(2, 2)]
            - m[(1, 2)] * m[(2, 1)];
        (m.trace(), minors, m.determinant())
    }

    #[test]
    fn zoh_gains_match_design_numbers() {
        // docs/configuration.md: ω_o = 200, h = 1 ms → β = 0.818731, L_p = [0.54381, 95.597, 5956.2].
        let g = AxisGains::zoh(200.0, 1e-3, 1.09e-5);
        assert!((g.injection[0] - 0.54381).abs() < 1e-5);
        assert!((g.injection[1] - 95.597).abs() < 1e-3);
        assert!((g.injection[2] - 5956.2).abs() < 0.1);
    }

    #[test]
    fn zoh_error_dynamics_have_a_triple_pole_at_exp_minus_wo_h() {
        for (w, h) in [(200.0f64, 1e-3f64), (50.0, 2e-3), (1000.0, 1e-4)] {
            let beta: f64 = (-w * h).exp();
            let (c2, c1, c0) = char_poly(&AxisGains::zoh(w, h, 2e-5).error_transition());
            // (z − β)³ = z³ − 3βz² + 3β²z − β³; relative 1e-9 covers rounding in the gains.
            assert!((c2 - 3.0 * beta).abs() < 1e-9, "{c2}");
            assert!((c1 - 3.0 * beta * beta).abs() < 1e-9, "{c1}");
            assert!((c0 - beta.powi(3)).abs() < 1e-9, "{c0}");
        }
    }

    #[test]
    fn euler_error_dynamics_have_a_triple_pole_at_one_minus_wo_h() {
        let (w, h) = (200.0, 1e-3);
        let p: f64 = 1.0 - w * h;
        let (c2, c1, c0) = char_poly(&AxisGains::euler(w, h, 2e-5).error_transition());
        assert!((c2 - 3.0 * p).abs() < 1e-12);
        assert!((c1 - 3.0 * p * p).abs() < 1e-12);
        assert!((c0 - p.powi(3)).abs() < 1e-12);
    }

    /// Runs the ESO against the exact single-axis model J ω̇_e = u + ζ(t) (ZOH on u, ζ sampled
    /// finely) and returns (t, ζ(t), ζ̂(t)) per tick on axis 0.
    fn track(config: &Config, zeta: impl Fn(f64) -> f64, seconds: f64) -> Vec<(f64, f64, f64)> {
        let mut eso = Eso::new(config).unwrap();
        let h = config.scenario.period_s;
        let j = config.vehicle.inertia_kg_m2[0];
        let mut w = 0.01;
        let mut out = Vec::new();
        let n = (seconds / h) as usize;
        for k in 0..n {
            let t = k as f64 * h;
            let u = 1e-3 * (3.0 * t).sin();
            let est = eso.update(&Vector3::new(w, 0.0, 0.0), &Vector3::new(u, 0.0, 0.0));
            // ζ̂ after the update of tick k is meant for tick k+1.
            out.push((t + h, zeta(t + h), est.zeta_hat_nm[0]));
            let sub = 100;
            for s in 0..sub {
                let ts = t + (s as f64 + 0.5) * h / sub as f64;
                w += (u + zeta(ts)) / j * h / sub as f64;
            }
        }
        out
    }

    #[test]
    fn tracks_a_constant_disturbance() {
        let c = Config::default();
        let zeta = 2e-3;
        let run = track(&c, |_| zeta, 0.2);
        // After 40 observer time constants the error has decayed by far more than 1e-6.
        let &(_, z, zh) = run.last().unwrap();
        assert!((zh - z).abs() < 1e-6 * zeta, "ζ̂ = {zh}, ζ = {z}");
    }

    #[test]
    fn tracks_a_constant_disturbance_with_euler() {
        let mut c = Config::default();
        c.observer.discretisation = Discretisation::Euler;
        let run = track(&c, |_| -1e-3, 0.3);
        let &(_, z, zh) = run.last().unwrap();
        assert!((zh - z).abs() < 1e-6 * 1e-3, "ζ̂ = {zh}, ζ = {z}");
    }

    #[test]
    fn tracks_a_sinusoidal_disturbance() {
        // A 1 Hz disturbance is well inside the 200 rad/s bandwidth: the steady-state error of a
        // type-3 observer to a sinusoid is ≈ (ω/ω_o)³ relative → 3e-5; allow 1 % for the
        // discretisation and the one-tick prediction.
        let c = Config::default();
        let w = std::f64::consts::TAU;
        let amp = 2e-3;
        let run = track(&c, |t| amp * (w * t).sin(), 3.0);
        let worst = run
            .iter()
            .filter(|(t, _, _)| *t > 1.0)
            .map(|(_, z, zh)| (z - zh).abs())
            .fold(0.0, f64::max);
        assert!(worst < 0.01 * amp, "worst error {worst}");
    }

    #[test]
    fn first_measurement_initialises_without_peaking() {
        let c = Config::default();
        let mut eso = Eso::new(&c).unwrap();
        let out = eso.update(&Vector3::new(0.3, -0.2, 0.1), &Vector3::zeros());
        assert_eq!(out.zeta_hat_nm, Vector3::zeros());
        assert_eq!(out.omega_e_hat_rad_s, Vector3::new(0.3, -0.2, 0.1));
        assert_eq!(out.measurements, 1);
    }

    #[test]
    fn input_is_clamped_to_the_actuator_limit() {
        // A command beyond Γ̄ is not what the plant applies; the observer must not believe it.
        let c = Config::default();
        let mut a = Eso::new(&c).unwrap();
        let mut b = Eso::new(&c).unwrap();
        let w = Vector3::zeros();
        a.update(&w, &Vector3::new(1.0, 1.0, 1.0));
        b.update(&w, &Vector3::new(9.6e-3, 9.6e-3, 4.9e-3));
        assert_eq!(a.output(), b.output());
    }
}
