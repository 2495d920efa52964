//! The fixed-layout samples the processes exchange (docs/design.md, Samples).
//!
//! Every sample is `#[repr(C)]`, `Copy`, made only of `f64`/`u64`/`u32` and arrays of them,
//! with an explicit, versioned iceoryx2 `type_name`: a binary built from another layout
//! refuses to connect instead of misreading memory. Change a layout ⇒ bump its version.
//!
//! Vectors are body-frame, axis order (1, 2, 3); quaternions scalar first.

use iceoryx2::prelude::ZeroCopySend;
use nalgebra::Vector3;

use crate::attitude::{quat_from_array, Quat};

/// iceoryx2 type name of [`State`].
pub const STATE_TYPE_NAME: &str = "adrc_loop::State.v2";
/// iceoryx2 type name of [`Torque`].
pub const TORQUE_TYPE_NAME: &str = "adrc_loop::Torque.v1";
/// iceoryx2 type name of [`Estimate`].
pub const ESTIMATE_TYPE_NAME: &str = "adrc_loop::Estimate.v1";

/// Fields every sample starts with.
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("adrc_loop::Header.v1")]
pub struct Header {
    /// Tick k the sample belongs to.
    pub tick: u64,
    /// Identity of the plant's run: changes whenever the plant (re)starts.
    pub epoch: u64,
    /// CLOCK_MONOTONIC at publication, ns (0 in the in-process simulation).
    pub publish_ns: u64,
    /// Bits of [`crate::flags`].
    pub flags: u32,
    /// Input samples the publishing process has rejected so far (NaN/Inf, stale, out of order,
    /// wrong epoch), cumulative: how the monitor learns every process's rejections.
    pub rejected_samples: u32,
}

/// The plant's output at tick k: measured attitude and rate, plus truth for monitoring.
///
/// v2 added the truth at the end (`true_q`, `true_omega_rad_s`): with a sensor model
/// (`[robustness]`: gyro noise, bias, delay) `q` and `omega_rad_s` are what the controller
/// measures, the plant integrates the truth, and the monitor records both. With the ideal
/// sensor of the defaults both pairs are equal.
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("adrc_loop::State.v2")]
pub struct State {
    /// Tick, epoch, time stamp, flags (deadline missed, torque held, failsafe).
    pub header: Header,
    /// t_k = k·h, s.
    pub t_s: f64,
    /// Measured attitude q(k), scalar first, unit norm (the controller's input).
    pub q: [f64; 4],
    /// Measured body angular velocity ω(k), rad/s (the controller's input).
    pub omega_rad_s: [f64; 3],
    /// Torque actually applied over [t_{k−1}, t_k] (after actuator saturation), N·m.
    pub applied_torque_nm: [f64; 3],
    /// External disturbance Γ_d(t_k), N·m: ground truth, for the monitor only.
    pub disturbance_nm: [f64; 3],
    /// Loop latency of tick k−1 as the plant measured it (State published → Torque received), ns.
    pub prev_loop_latency_ns: u64,
    /// How late the plant woke for this tick (actual − scheduled), ns; 0 outside realtime.
    pub tick_lateness_ns: u64,
    /// True attitude q(k) the plant integrates, scalar first: ground truth, for the monitor only.
    pub true_q: [f64; 4],
    /// True body angular velocity ω(k), rad/s: ground truth, for the monitor only.
    pub true_omega_rad_s: [f64; 3],
}

/// The controller's output at tick k, with everything it used to compute it.
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("adrc_loop::Torque.v1")]
pub struct Torque {
    /// Tick, epoch (of the State it answers), time stamp, flags (degraded, saturated axes).
    pub header: Header,
    /// Commanded torque Γ(k), N·m.
    pub torque_nm: [f64; 3],
    /// Desired attitude q_d(k), scalar first.
    pub q_d: [f64; 4],
    /// Desired angular velocity ω_d(t_k), rad/s.
    pub omega_d_rad_s: [f64; 3],
    /// Quaternion error q̃(k) of eq. (6), scalar first.
    pub q_err: [f64; 4],
    /// Angular velocity error ω_e(k) = ω − Rᵀ(q̃)ω_d, rad/s.
    pub omega_e_rad_s: [f64; 3],
    /// Feedforward ζ̂ used in law (16) at this tick, N·m (zero when degraded or for law (17)).
    pub zeta_hat_nm: [f64; 3],
    /// Tick of the estimate used (`u64::MAX` when none was used).
    pub estimate_tick: u64,
    /// `publish_ns` of the State this answers.
    pub state_publish_ns: u64,
    /// CLOCK_MONOTONIC when the controller received that State, ns.
    pub state_receive_ns: u64,
    /// Time the controller spent computing, ns.
    pub compute_ns: u64,
    /// [`crate::config::Law::id`] of the law that produced the torque.
    pub law: u32,
    /// Keeps the layout free of implicit padding.
    pub reserved: u32,
}

/// The observer's output: the estimate meant for tick `header.tick`, computed from `Torque(tick−1)`.
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("adrc_loop::Estimate.v1")]
pub struct Estimate {
    /// Tick the estimate is meant for, epoch, time stamp, flags (warm).
    pub header: Header,
    /// Estimated total disturbance ζ̂ = J η₁, N·m.
    pub zeta_hat_nm: [f64; 3],
    /// η₂, the estimated derivative of J⁻¹ζ, rad/s³.
    pub eta2: [f64; 3],
    /// ω̂_e, the observer's estimate of ω_e, rad/s.
    pub omega_e_hat_rad_s: [f64; 3],
    /// Time the observer spent computing, ns.
    pub compute_ns: u64,
}

fn all_finite(values: &[f64]) -> bool {
    values.iter().all(|v| v.is_finite())
}

impl State {
    /// q(k) as a quaternion.
    #[must_use]
    pub fn attitude(&self) -> Quat {
        quat_from_array(self.q)
    }

    /// ω(k) as a vector.
    #[must_use]
    pub fn omega(&self) -> Vector3<f64> {
        Vector3::from(self.omega_rad_s)
    }

    /// The true ω(k) as a vector.
    #[must_use]
    pub fn true_omega(&self) -> Vector3<f64> {
        Vector3::from(self.true_omega_rad_s)
    }

    /// True when every float is finite: a sample with NaN/Inf is never applied.
    #[must_use]
    pub fn is_finite(&self) -> bool {
        self.t_s.is_finite()
            && all_finite(&self.q)
            && all_finite(&self.omega_rad_s)
            && all_finite(&self.applied_torque_nm)
            && all_finite(&self.disturbance_nm)
            && all_finite(&self.true_q)
            && all_finite(&self.true_omega_rad_s)
    }
}

impl Torque {
    /// Γ(k) as a vector.
    #[must_use]
    pub fn torque(&self) -> Vector3<f64> {
        Vector3::from(self.torque_nm)
    }

    /// True when every float is finite.
    #[must_use]
    pub fn is_finite(&self) -> bool {
        all_finite(&self.torque_nm)
            && all_finite(&self.q_d)
            && all_finite(&self.omega_d_rad_s)
            && all_finite(&self.q_err)
            && all_finite(&self.omega_e_rad_s)
            && all_finite(&self.zeta_hat_nm)
    }
}

impl Estimate {
    /// True when every float is finite.
    #[must_use]
    pub fn is_finite(&self) -> bool {
        all_finite(&self.zeta_hat_nm)
            && all_finite(&self.eta2)
            && all_finite(&self.omega_e_hat_rad_s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::mem::{align_of, offset_of, size_of};

    // The layouts are a wire contract between separately built binaries: these numbers only
    // change together with the `.vN` in the type name.
    #[test]
    fn layouts_have_the_expected_sizes() {
        assert_eq!(size_of::<Header>(), 32);
        assert_eq!(
            size_of::<State>(),
            32 + 8 + 4 * 8 + 3 * 3 * 8 + 2 * 8 + 4 * 8 + 3 * 8
        );
        assert_eq!(
            size_of::<Torque>(),
            32 + (3 + 4 + 3 + 4 + 3 + 3) * 8 + 4 * 8 + 2 * 4
        );
        assert_eq!(size_of::<Estimate>(), 32 + 3 * 3 * 8 + 8);
        assert_eq!(align_of::<State>(), 8);
    }

    #[test]
    fn header_comes_first_and_fields_are_where_expected() {
        assert_eq!(offset_of!(State, header), 0);
        assert_eq!(offset_of!(State, t_s), 32);
        assert_eq!(offset_of!(State, q), 40);
        // v2 appended the truth: every v1 field kept its place.
        assert_eq!(offset_of!(State, tick_lateness_ns), 152);
        assert_eq!(offset_of!(State, true_q), 160);
        assert_eq!(offset_of!(Torque, torque_nm), 32);
        assert_eq!(offset_of!(Torque, law), 32 + 20 * 8 + 4 * 8);
        assert_eq!(offset_of!(Estimate, zeta_hat_nm), 32);
        assert_eq!(offset_of!(Header, flags), 24);
    }

    #[test]
    fn type_names_are_versioned() {
        for name in [STATE_TYPE_NAME, TORQUE_TYPE_NAME, ESTIMATE_TYPE_NAME] {
            assert!(
                name.starts_with("adrc_loop::") && name.contains(".v"),
                "{name}"
            );
        }
    }

    #[test]
    fn non_finite_values_are_detected() {
        let mut s = State {
            q: [1.0, 0.0, 0.0, 0.0],
            ..State::default()
        };
        assert!(s.is_finite());
        s.omega_rad_s[1] = f64::NAN;
        assert!(!s.is_finite());
        s.omega_rad_s[1] = 0.0;
        s.true_omega_rad_s[2] = f64::INFINITY;
        assert!(!s.is_finite());
        let mut t = Torque::default();
        assert!(t.is_finite());
        t.torque_nm[2] = f64::INFINITY;
        assert!(!t.is_finite());
        let mut e = Estimate::default();
        e.zeta_hat_nm[0] = f64::NEG_INFINITY;
        assert!(!e.is_finite());
    }
}
