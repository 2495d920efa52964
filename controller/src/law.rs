//! The control laws of Section 4.2 and 5.1.

use adrc_common::attitude::{rotation_matrix, Quat};
use adrc_common::config::{Config, ControllerConfig};
use nalgebra::{Matrix3, Vector3};

/// σ_M(s) of Definition 2, eq. (15): s inside (−M, M), sign(s)·M outside.
///
/// A NaN argument yields 0: the controller rejects non-finite inputs before they get here, and
/// should one slip through, no torque is the safe command (`f64::clamp` would pass NaN on).
#[must_use]
pub fn saturate(s: f64, m: f64) -> f64 {
    if s.is_nan() {
        0.0
    } else {
        s.clamp(-m, m)
    }
}

/// Gains of law (16), per axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoundedLawGains {
    /// λ̄_i, N·m·s/rad.
    pub lambda_nm_s_rad: Vector3<f64>,
    /// ρ_i, rad/s.
    pub rho_rad_s: Vector3<f64>,
    /// Inner bound M_i1, N·m.
    pub m1_nm: Vector3<f64>,
    /// Outer bound M_i2, N·m.
    pub m2_nm: Vector3<f64>,
}

impl BoundedLawGains {
    /// The gains of a controller config.
    #[must_use]
    pub fn from_config(c: &ControllerConfig) -> BoundedLawGains {
        BoundedLawGains {
            lambda_nm_s_rad: Vector3::from(c.lambda_nm_s_rad),
            rho_rad_s: Vector3::from(c.rho_rad_s),
            m1_nm: Vector3::from(c.m1_nm),
            m2_nm: Vector3::from(c.m2_nm),
        }
    }

    /// The gains in force in a run of `config`: [`BoundedLawGains::from_config`] with M_i1 and
    /// M_i2 scaled with the actuator bound (`robustness.actuator_bound_scale`,
    /// [`Config::saturation_levels_nm`]).
    #[must_use]
    pub fn for_run(config: &Config) -> BoundedLawGains {
        let (m1, m2) = config.saturation_levels_nm();
        BoundedLawGains {
            m1_nm: Vector3::from(m1),
            m2_nm: Vector3::from(m2),
            ..BoundedLawGains::from_config(&config.controller)
        }
    }
}

/// A law's output.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LawOutput {
    /// Commanded torque Γ, N·m.
    pub torque_nm: Vector3<f64>,
    /// Per axis: the outer bound is active (16), or the command exceeds Γ̄ (17).
    pub saturated: [bool; 3],
}

/// The bounded ADRC law (16): Γ_i = −σ_{M_i2}(ζ̂_i + σ_{M_i1}(λ̄_i[ω_e,i + ρ_i q̃_i])).
///
/// `q_err_v` is the vector part of q̃ (already sign-corrected if shortest rotation is on);
/// `zeta_hat_nm` the ESO feedforward ζ̂ = Jη₁ (zero when degraded). |Γ_i| ≤ M_i2 always.
#[must_use]
pub fn bounded_law(
    gains: &BoundedLawGains,
    omega_e_rad_s: &Vector3<f64>,
    q_err_v: &Vector3<f64>,
    zeta_hat_nm: &Vector3<f64>,
) -> LawOutput {
    let mut saturated = [false; 3];
    let torque = Vector3::from_fn(|i, _| {
        let feedback = saturate(
            gains.lambda_nm_s_rad[i] * (omega_e_rad_s[i] + gains.rho_rad_s[i] * q_err_v[i]),
            gains.m1_nm[i],
        );
        let arg = zeta_hat_nm[i] + feedback;
        saturated[i] = arg.abs() >= gains.m2_nm[i];
        -saturate(arg, gains.m2_nm[i])
    });
    LawOutput {
        torque_nm: torque,
        saturated,
    }
}

/// Inputs of the comparison law (17) beyond the gains.
#[derive(Debug, Clone, Copy)]
pub struct ComparisonInputs<'a> {
    /// Diagonal of J, kg·m².
    pub inertia_kg_m2: &'a Vector3<f64>,
    /// ω, rad/s.
    pub omega_rad_s: &'a Vector3<f64>,
    /// ω_e, rad/s.
    pub omega_e_rad_s: &'a Vector3<f64>,
    /// ω_r = Rᵀ(q̃)ω_d, rad/s.
    pub omega_r_rad_s: &'a Vector3<f64>,
    /// q̃ (the law uses Rᵀ(q̃) and q̃_v).
    pub q_err: &'a Quat,
    /// Vector part of q̃ used in the feedback (sign-corrected if shortest rotation is on).
    pub q_err_v: &'a Vector3<f64>,
    /// ω̇_d, rad/s².
    pub omega_d_dot_rad_s2: &'a Vector3<f64>,
    /// Actuator limits Γ̄, N·m (only to flag saturation; the plant clips).
    pub torque_limit_nm: &'a Vector3<f64>,
}

/// The comparison quaternion tracking law (17) in its corrected form (docs/design.md, The paper and its errata erratum:
/// the printed sign of the [ω_e×]ω_r term and the missing J are typos):
/// Γ_c = ω×Jω − J[ω_e×]ω_r + J Rᵀ(q̃)ω̇_d − λ̄(ω_e + ρq̃_v).
///
/// With the erratum dynamics Jω̇_e = −ω×Jω + J[ω_e×]ω_r − J Rᵀω̇_d + Γ + Γ_d this cancels
/// everything but −λ̄(ω_e + ρq̃_v) + Γ_d. Unbounded: the plant saturates it at Γ̄.
#[must_use]
pub fn comparison_law(gains: &BoundedLawGains, x: &ComparisonInputs<'_>) -> LawOutput {
    let j = Matrix3::from_diagonal(x.inertia_kg_m2);
    let w = x.omega_rad_s;
    let feedforward = w.cross(&(j * w)) - j * x.omega_e_rad_s.cross(x.omega_r_rad_s)
        + j * (rotation_matrix(x.q_err).transpose() * x.omega_d_dot_rad_s2);
    let feedback = gains
        .lambda_nm_s_rad
        .component_mul(&(x.omega_e_rad_s + gains.rho_rad_s.component_mul(x.q_err_v)));
    let torque = feedforward - feedback;
    LawOutput {
        torque_nm: torque,
        saturated: std::array::from_fn(|i| torque[i].abs() > x.torque_limit_nm[i]),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use adrc_common::config::Config;
    use proptest::prelude::*;

    fn gains() -> BoundedLawGains {
        BoundedLawGains::from_config(&Config::default().controller)
    }

    proptest! {
        #[test]
        fn bounded_law_never_exceeds_m2(
            we in prop::array::uniform3(-1e12f64..1e12),
            qv in prop::array::uniform3(-1.0f64..1.0),
            zh in prop::array::uniform3(-1e12f64..1e12),
            scale in prop::sample::select(vec![1e-9, 1e-3, 1.0, 1e6]),
        ) {
            let g = gains();
            let out = bounded_law(&g, &(Vector3::from(we) * scale), &Vector3::from(qv), &(Vector3::from(zh) * scale));
            for i in 0..3 {
                prop_assert!(out.torque_nm[i].abs() <= g.m2_nm[i]);
            }
        }

        #[test]
        fn bounded_law_is_linear_inside_both_bounds(
            we in prop::array::uniform3(-1e-3f64..1e-3),
            qv in prop::array::uniform3(-1e-4f64..1e-4),
            zh in prop::array::uniform3(-1e-4f64..1e-4),
        ) {
            // Small arguments: Γ = −ζ̂ − λ̄(ω_e + ρq̃_v) exactly (A15).
            let g = gains();
            let (we, qv, zh) = (Vector3::from(we), Vector3::from(qv), Vector3::from(zh));
            let out = bounded_law(&g, &we, &qv, &zh);
            let expected = -zh - g.lambda_nm_s_rad.component_mul(&(we + g.rho_rad_s.component_mul(&qv)));
            prop_assert!((out.torque_nm - expected).norm() <= 1e-18);
            prop_assert_eq!(out.saturated, [false; 3]);
        }
    }

    #[test]
    fn saturation_is_definition_2() {
        assert_eq!(saturate(0.5, 1.0), 0.5);
        assert_eq!(saturate(2.0, 1.0), 1.0);
        assert_eq!(saturate(-2.0, 1.0), -1.0);
        assert_eq!(saturate(f64::INFINITY, 1.0), 1.0);
        assert_eq!(saturate(f64::NAN, 1.0), 0.0);
    }

    #[test]
    fn bounded_law_stays_bounded_for_non_finite_inputs() {
        let g = gains();
        let out = bounded_law(
            &g,
            &Vector3::new(f64::NAN, f64::INFINITY, 0.0),
            &Vector3::zeros(),
            &Vector3::new(0.0, 0.0, f64::NEG_INFINITY),
        );
        for i in 0..3 {
            assert!(out.torque_nm[i].abs() <= g.m2_nm[i], "{:?}", out.torque_nm);
        }
    }

    #[test]
    fn inner_bound_leaves_room_for_the_feedforward() {
        // Huge error, no disturbance: |Γ| = M_i1 (inner bound), not M_i2.
        let g = gains();
        let out = bounded_law(
            &g,
            &Vector3::repeat(1e3),
            &Vector3::zeros(),
            &Vector3::zeros(),
        );
        assert_eq!(out.torque_nm, -g.m1_nm);
        // Add a feedforward of the same sign: the outer bound takes over.
        let out = bounded_law(
            &g,
            &Vector3::repeat(1e3),
            &Vector3::zeros(),
            &Vector3::repeat(1.0),
        );
        assert_eq!(out.torque_nm, -g.m2_nm);
        assert_eq!(out.saturated, [true; 3]);
    }
}
