//! Quaternion conventions of the paper, Section 3.1, and the error dynamics of Section 3.3.
//!
//! Conventions (checked by the tests below against nalgebra):
//! * a quaternion is stored **scalar first**, q = (q₀, q_v), as in eq. (3); in arrays
//!   `[q0, q1, q2, q3]`. nalgebra's `Quaternion::new(w, i, j, k)` takes the same order, but
//!   *stores* `[i, j, k, w]`: never index `coords` directly, use [`quat_from_array`] /
//!   [`quat_to_array`];
//! * `⊙` is the Hamilton product (nalgebra's `*` on `Quaternion`);
//! * R(q) of eq. (4) rotates body coordinates into the inertial frame (R = R_b^f), which is
//!   nalgebra's `UnitQuaternion::to_rotation_matrix`;
//! * ω is the body angular velocity expressed in the body frame, in rad/s.

use nalgebra::{Matrix3, Matrix4x3, Quaternion, Vector3};

/// A quaternion, scalar first (q₀ = `w`).
pub type Quat = Quaternion<f64>;

/// Builds a quaternion from a scalar-first array `[q0, q1, q2, q3]`.
#[must_use]
pub fn quat_from_array(a: [f64; 4]) -> Quat {
    Quat::new(a[0], a[1], a[2], a[3])
}

/// The scalar-first array `[q0, q1, q2, q3]` of a quaternion.
#[must_use]
pub fn quat_to_array(q: &Quat) -> [f64; 4] {
    [q.w, q.i, q.j, q.k]
}

/// The skew-symmetric matrix [r×] with [r×] v = r × v.
#[must_use]
pub fn skew(r: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -r.z, r.y, r.z, 0.0, -r.x, -r.y, r.x, 0.0)
}

/// R(q) = I₃ + 2q₀[q_v×] + 2[q_v×]², eq. (4). `q` must be a unit quaternion.
#[must_use]
pub fn rotation_matrix(q: &Quat) -> Matrix3<f64> {
    let s = skew(&q.imag());
    Matrix3::identity() + 2.0 * q.w * s + 2.0 * s * s
}

/// Ξ(q) = [−q_vᵀ; I₃q₀ + [q_v×]] of eq. (5).
#[must_use]
pub fn xi(q: &Quat) -> Matrix4x3<f64> {
    let lower = Matrix3::identity() * q.w + skew(&q.imag());
    let qv = q.imag();
    Matrix4x3::new(
        -qv.x,
        -qv.y,
        -qv.z,
        lower[(0, 0)],
        lower[(0, 1)],
        lower[(0, 2)],
        lower[(1, 0)],
        lower[(1, 1)],
        lower[(1, 2)],
        lower[(2, 0)],
        lower[(2, 1)],
        lower[(2, 2)],
    )
}

/// q̇ = ½ Ξ(q) ω, the attitude kinematics (5) (and (18) for the reference).
#[must_use]
pub fn quaternion_rate(q: &Quat, omega_rad_s: &Vector3<f64>) -> Quat {
    let d = xi(q) * omega_rad_s * 0.5;
    Quat::new(d[0], d[1], d[2], d[3])
}

/// The quaternion error q̃ = (q_d)⁻¹ ⊙ q of eq. (6); `q_d` must be a unit quaternion, so that
/// its inverse is its conjugate (q₀, −q_v).
#[must_use]
pub fn quaternion_error(q_d: &Quat, q: &Quat) -> Quat {
    q_d.conjugate() * q
}

/// ω_r = Rᵀ(q̃) ω_d: the desired angular velocity expressed in the body frame (Section 3.3).
#[must_use]
pub fn reference_velocity(q_err: &Quat, omega_d_rad_s: &Vector3<f64>) -> Vector3<f64> {
    rotation_matrix(q_err).transpose() * omega_d_rad_s
}

/// The rotation angle β̃ = 2 acos(q̃₀) of the attitude error, in rad, in [0, 2π] (Section 5.4).
///
/// q̃₀ is clamped to [−1, 1] first: a normalised quaternion can exceed 1 by an ulp.
#[must_use]
pub fn error_angle_rad(q_err: &Quat) -> f64 {
    2.0 * q_err.w.clamp(-1.0, 1.0).acos()
}

/// The total disturbance ζ of eq. (12), in N·m, in the corrected form of docs/design.md, The paper and its errata:
/// ζ = −ω×Jω + J[ω_e×]ω_r − J Rᵀ(q̃) ω̇_d + Γ_d, so that J ω̇_e = Γ + ζ (eq. (11)).
///
/// `inertia_kg_m2` is the diagonal of J; ω = ω_e + ω_r.
#[must_use]
pub fn total_disturbance(
    inertia_kg_m2: &Vector3<f64>,
    omega_e_rad_s: &Vector3<f64>,
    omega_r_rad_s: &Vector3<f64>,
    q_err: &Quat,
    omega_d_dot_rad_s2: &Vector3<f64>,
    disturbance_nm: &Vector3<f64>,
) -> Vector3<f64> {
    let j = Matrix3::from_diagonal(inertia_kg_m2);
    let omega = omega_e_rad_s + omega_r_rad_s;
    -omega.cross(&(j * omega)) + j * omega_e_rad_s.cross(omega_r_rad_s)
        - j * (rotation_matrix(q_err).transpose() * omega_d_dot_rad_s2)
        + disturbance_nm
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::UnitQuaternion;
    use proptest::prelude::*;

    fn unit(a: [f64; 4]) -> Quat {
        quat_from_array(a).normalize()
    }

    fn arb_unit_quat() -> impl Strategy<Value = Quat> {
        prop::array::uniform4(-1.0f64..1.0)
            .prop_filter("non-degenerate", |a| {
                a.iter().map(|x| x * x).sum::<f64>() > 1e-3
            })
            .prop_map(unit)
    }

    proptest! {
        #[test]
        fn rotation_matrix_is_orthonormal_with_unit_determinant(q in arb_unit_quat()) {
            let r = rotation_matrix(&q);
            prop_assert!((r.transpose() * r - Matrix3::identity()).norm() < 1e-12);
            prop_assert!((r.determinant() - 1.0).abs() < 1e-12);
        }

        #[test]
        fn rotation_matrix_matches_nalgebra_body_to_inertial(q in arb_unit_quat()) {
            let reference = UnitQuaternion::from_quaternion(q).to_rotation_matrix();
            prop_assert!((rotation_matrix(&q) - reference.matrix()).norm() < 1e-12);
        }

        #[test]
        fn kinematics_are_tangent_to_the_unit_sphere(
            q in arb_unit_quat(),
            w in prop::array::uniform3(-10.0f64..10.0),
        ) {
            // d/dt |q|² = 2 q·q̇ must vanish: (5) preserves the norm.
            let qdot = quaternion_rate(&q, &Vector3::from(w));
            prop_assert!(q.dot(&qdot).abs() < 1e-12);
        }

        #[test]
        fn kinematics_equal_half_q_times_pure_omega(
            q in arb_unit_quat(),
            w in prop::array::uniform3(-10.0f64..10.0),
        ) {
            // ½Ξ(q)ω is the Hamilton product ½ q ⊙ (0, ω): the body-rate convention.
            let omega = Vector3::from(w);
            let expected = q * Quat::from_imag(omega) * 0.5;
            prop_assert!((quaternion_rate(&q, &omega) - expected).norm() < 1e-12);
        }

        #[test]
        fn error_is_identity_when_attitude_equals_reference(q in arb_unit_quat()) {
            let e = quaternion_error(&q, &q);
            prop_assert!((e.w - 1.0).abs() < 1e-12);
            prop_assert!(e.imag().norm() < 1e-12);
        }

        #[test]
        fn error_composes_back_to_attitude(qd in arb_unit_quat(), q in arb_unit_quat()) {
            let e = quaternion_error(&qd, &q);
            prop_assert!((qd * e - q).norm() < 1e-12);
        }
    }

    #[test]
    fn nalgebra_constructor_is_scalar_first() {
        let q = quat_from_array([0.1, 0.2, 0.3, 0.4]);
        assert_eq!(q.w, 0.1);
        assert_eq!(quat_to_array(&q), [0.1, 0.2, 0.3, 0.4]);
    }

    #[test]
    fn hamilton_product_i_times_j_is_k() {
        let i = Quat::new(0.0, 1.0, 0.0, 0.0);
        let j = Quat::new(0.0, 0.0, 1.0, 0.0);
        assert_eq!(i * j, Quat::new(0.0, 0.0, 0.0, 1.0));
    }

    #[test]
    fn rotation_about_z_by_90_degrees_maps_x_to_y() {
        let h = std::f64::consts::FRAC_PI_4;
        let q = Quat::new(h.cos(), 0.0, 0.0, h.sin());
        let v = rotation_matrix(&q) * Vector3::x();
        assert!((v - Vector3::y()).norm() < 1e-15);
    }

    #[test]
    fn error_angle_of_paper_initial_condition_is_222_7_degrees() {
        // docs/configuration.md: q(0) = normalise(−0.36, 0.56, −0.39, −0.62), q_d(0) = 1.
        let q0 = unit([-0.36, 0.56, -0.39, -0.62]);
        let e = quaternion_error(&Quat::identity(), &q0);
        let deg = error_angle_rad(&e).to_degrees();
        assert!((deg - 222.7).abs() < 0.05, "got {deg}");
    }

    #[test]
    fn total_disturbance_reduces_to_external_torque_at_rest() {
        let j = Vector3::new(1.0, 2.0, 3.0);
        let d = Vector3::new(1e-3, -2e-3, 3e-3);
        let z = Vector3::zeros();
        let zeta = total_disturbance(&j, &z, &z, &Quat::identity(), &z, &d);
        assert_eq!(zeta, d);
    }
}
