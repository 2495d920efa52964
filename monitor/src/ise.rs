//! Integral-square-error indices (19)–(21), by the rectangle rule over ticks.

/// ISE of β̃ (20) and of each ω_e component (21).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ise {
    period_s: f64,
    beta: f64,
    omega_e: [f64; 3],
}

impl Ise {
    /// Empty indices for ticks of `period_s`.
    #[must_use]
    pub fn new(period_s: f64) -> Ise {
        Ise {
            period_s,
            beta: 0.0,
            omega_e: [0.0; 3],
        }
    }

    /// Adds one tick: β̃ in rad (β̃ = 2 acos q̃₀), ω_e in rad/s; each contributes x²·h.
    pub fn add(&mut self, beta_rad: f64, omega_e_rad_s: &[f64; 3]) {
        self.beta += beta_rad * beta_rad * self.period_s;
        for (acc, w) in self.omega_e.iter_mut().zip(omega_e_rad_s) {
            *acc += w * w * self.period_s;
        }
    }

    /// ISE_β̃ = ∫β̃² dt, rad²·s.
    #[must_use]
    pub fn beta(&self) -> f64 {
        self.beta
    }

    /// (ISE_ωe1, ISE_ωe2, ISE_ωe3) = ∫ω_e,i² dt, rad²/s.
    #[must_use]
    pub fn omega_e(&self) -> [f64; 3] {
        self.omega_e
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rectangle_rule_of_a_constant_is_exact() {
        let mut ise = Ise::new(1e-3);
        for _ in 0..1000 {
            ise.add(2.0, &[1.0, -3.0, 0.5]);
        }
        assert!((ise.beta() - 4.0).abs() < 1e-12);
        let w = ise.omega_e();
        assert!(
            (w[0] - 1.0).abs() < 1e-12 && (w[1] - 9.0).abs() < 1e-12 && (w[2] - 0.25).abs() < 1e-12
        );
    }

    #[test]
    fn integrates_a_decaying_exponential() {
        // ∫₀^∞ (e^{−t})² dt = 1/2; rectangle rule with h = 1e-3 is within h/2 of it.
        let h = 1e-3;
        let mut ise = Ise::new(h);
        for k in 0..20_000 {
            ise.add((-(k as f64) * h).exp(), &[0.0; 3]);
        }
        assert!((ise.beta() - 0.5).abs() < h);
    }
}
