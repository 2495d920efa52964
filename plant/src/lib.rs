//! The plant: rigid-body attitude dynamics (8) of the multirotor with actuator saturation,
//! driven by the external disturbance of Section 5.1.
//!
//! One [`Plant::step`] advances one control period h with the torque held (zero-order hold),
//! by classical RK4 with the disturbance evaluated at the stage times, then renormalises q.
//!
//! ```
//! use adrc_common::config::Config;
//! use adrc_plant::Plant;
//! use nalgebra::Vector3;
//!
//! let mut plant = Plant::new(&Config::default()).unwrap();
//! let s0 = plant.state();
//! plant.step(&Vector3::zeros());
//! assert_eq!(plant.state().header.tick, s0.header.tick + 1);
//! ```
#![deny(missing_docs)]

pub mod actuation;
pub mod disturbance;
pub mod process;
pub mod protocol;
pub mod schedule;

use adrc_common::attitude::{quat_from_array, quat_to_array, quaternion_rate, Quat};
use adrc_common::config::{Config, ConfigError};
use adrc_common::flags;
use adrc_common::sample::{Header, State};
use nalgebra::Vector3;

pub use disturbance::Disturbance;

/// The simulated vehicle: attitude q, body rate ω and the time of tick k.
#[derive(Debug, Clone)]
pub struct Plant {
    inertia_kg_m2: Vector3<f64>,
    torque_limit_nm: Vector3<f64>,
    disturbance: Disturbance,
    period_s: f64,
    q0: Quat,
    omega0_rad_s: Vector3<f64>,
    tick: u64,
    q: Quat,
    omega_rad_s: Vector3<f64>,
    applied_torque_nm: Vector3<f64>,
    step_flags: u32,
}

/// (q̇, ω̇) of eq. (8).
#[derive(Clone, Copy)]
struct Derivative {
    q: Quat,
    omega: Vector3<f64>,
}

impl Plant {
    /// A plant at tick 0 in the scenario's initial state (q(0) normalised).
    pub fn new(config: &Config) -> Result<Plant, ConfigError> {
        config.validate()?;
        let q0 = quat_from_array(config.scenario.q0).normalize();
        let omega0 = Vector3::from(config.scenario.omega0_rad_s);
        Ok(Plant {
            inertia_kg_m2: Vector3::from(config.vehicle.inertia_kg_m2),
            torque_limit_nm: Vector3::from(config.vehicle.torque_limit_nm),
            disturbance: Disturbance::new(&config.disturbance),
            period_s: config.scenario.period_s,
            q0,
            omega0_rad_s: omega0,
            tick: 0,
            q: q0,
            omega_rad_s: omega0,
            applied_torque_nm: Vector3::zeros(),
            step_flags: 0,
        })
    }

    /// Back to tick 0 and the initial state.
    pub fn reset(&mut self) {
        self.tick = 0;
        self.q = self.q0;
        self.omega_rad_s = self.omega0_rad_s;
        self.applied_torque_nm = Vector3::zeros();
        self.step_flags = 0;
    }

    /// The current tick k.
    #[must_use]
    pub fn tick(&self) -> u64 {
        self.tick
    }

    /// t_k = k·h, s. Computed from the tick, never accumulated, so it does not drift.
    #[must_use]
    pub fn time_s(&self) -> f64 {
        self.tick as f64 * self.period_s
    }

    /// The external disturbance model.
    #[must_use]
    pub fn disturbance(&self) -> &Disturbance {
        &self.disturbance
    }

    /// `State(k)` of the current tick; `epoch`, `publish_ns` and timing are the shell's to set.
    #[must_use]
    pub fn state(&self) -> State {
        let t = self.time_s();
        State {
            header: Header {
                tick: self.tick,
                flags: self.step_flags,
                ..Header::default()
            },
            t_s: t,
            q: quat_to_array(&self.q),
            omega_rad_s: self.omega_rad_s.into(),
            applied_torque_nm: self.applied_torque_nm.into(),
            disturbance_nm: self.disturbance.torque_nm(t).into(),
            ..State::default()
        }
    }

    /// Clips a commanded torque at the actuator limits Γ̄; non-finite components become 0
    /// (the shell rejects such samples before they get here; this keeps the plant safe anyway).
    #[must_use]
    pub fn saturate(&self, commanded_nm: &Vector3<f64>) -> (Vector3<f64>, bool) {
        let mut clipped = false;
        let applied = Vector3::from_fn(|i, _| {
            let limit = self.torque_limit_nm[i];
            let c = commanded_nm[i];
            if !c.is_finite() {
                clipped = true;
                0.0
            } else if c.abs() > limit {
                clipped = true;
                c.clamp(-limit, limit)
            } else {
                c
            }
        });
        (applied, clipped)
    }

    /// Advances from t_k to t_{k+1} with `commanded_nm` saturated at Γ̄ and held; returns the
    /// applied torque. `extra_flags` (e.g. [`flags::TORQUE_HELD`]) go into the next State.
    pub fn step_with_flags(
        &mut self,
        commanded_nm: &Vector3<f64>,
        extra_flags: u32,
    ) -> Vector3<f64> {
        let (torque, clipped) = self.saturate(commanded_nm);
        let h = self.period_s;
        let t = self.time_s();
        let (q, w) = (self.q, self.omega_rad_s);

        let k1 = self.derivative(t, &q, &w, &torque);
        let k2 = self.derivative(
            t + 0.5 * h,
            &(q + k1.q * (0.5 * h)),
            &(w + k1.omega * (0.5 * h)),
            &torque,
        );
        let k3 = self.derivative(
            t + 0.5 * h,
            &(q + k2.q * (0.5 * h)),
            &(w + k2.omega * (0.5 * h)),
            &torque,
        );
        let k4 = self.derivative(t + h, &(q + k3.q * h), &(w + k3.omega * h), &torque);

        let sixth = h / 6.0;
        let q_next = q + (k1.q + k2.q * 2.0 + k3.q * 2.0 + k4.q) * sixth;
        let w_next = w + (k1.omega + k2.omega * 2.0 + k3.omega * 2.0 + k4.omega) * sixth;

        // RK4 leaves |q| off by O(h⁵); renormalising keeps q on S³ over long runs.
        self.q = q_next.normalize();
        self.omega_rad_s = w_next;
        self.applied_torque_nm = torque;
        self.tick += 1;
        self.step_flags = extra_flags | if clipped { flags::ACTUATOR_CLIPPED } else { 0 };
        torque
    }

    /// [`Plant::step_with_flags`] without flags: the lockstep and in-process path.
    pub fn step(&mut self, commanded_nm: &Vector3<f64>) -> Vector3<f64> {
        self.step_with_flags(commanded_nm, 0)
    }

    /// Eq. (8): q̇ = ½Ξ(q)ω, Jω̇ = −ω×Jω + Γ + Γ_d(t).
    fn derivative(
        &self,
        t_s: f64,
        q: &Quat,
        w: &Vector3<f64>,
        torque: &Vector3<f64>,
    ) -> Derivative {
        let j = &self.inertia_kg_m2;
        let jw = j.component_mul(w);
        let net = -w.cross(&jw) + torque + self.disturbance.torque_nm(t_s);
        Derivative {
            q: quaternion_rate(q, w),
            omega: net.component_div(j),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quiet_config() -> Config {
        let mut c = Config::default();
        c.disturbance.slow_gain = 0.0;
        c.disturbance.pulse_amplitude_nm = 0.0;
        c
    }

    #[test]
    fn initial_state_is_normalised_paper_attitude() {
        let p = Plant::new(&Config::default()).unwrap();
        let s = p.state();
        let n: f64 = s.q.iter().map(|x| x * x).sum::<f64>().sqrt();
        assert!((n - 1.0).abs() < 1e-15);
        assert!((s.q[0] - (-0.36 / 0.989_798_97)).abs() < 1e-6);
        assert_eq!(s.header.tick, 0);
        assert_eq!(s.t_s, 0.0);
    }

    #[test]
    fn torque_free_symmetric_spin_is_preserved() {
        // With no torque, ω about a principal axis is an equilibrium of Euler's equations,
        // and q rotates about that axis at |ω|.
        let mut c = quiet_config();
        c.scenario.q0 = [1.0, 0.0, 0.0, 0.0];
        c.scenario.omega0_rad_s = [0.0, 0.0, 2.0];
        let mut p = Plant::new(&c).unwrap();
        for _ in 0..1000 {
            p.step(&Vector3::zeros());
        }
        let s = p.state();
        assert!((s.omega_rad_s[2] - 2.0).abs() < 1e-12);
        // After 1 s: rotation by 2 rad about z → q = (cos 1, 0, 0, sin 1).
        assert!((s.q[0] - 1.0f64.cos()).abs() < 1e-10, "{:?}", s.q);
        assert!((s.q[3] - 1.0f64.sin()).abs() < 1e-10, "{:?}", s.q);
    }

    #[test]
    fn constant_torque_gives_constant_angular_acceleration_about_one_axis() {
        let c = quiet_config();
        let mut p = Plant::new(&c).unwrap();
        let tau = Vector3::new(0.0, 1e-3, 0.0);
        for _ in 0..100 {
            p.step(&tau);
        }
        // ω₂ = τ/J₂ · t; ω × Jω = 0 for rotation about one principal axis.
        let expected = 1e-3 / 1.10e-5 * 0.1;
        assert!((p.state().omega_rad_s[1] - expected).abs() < 1e-9 * expected);
    }

    #[test]
    fn applied_torque_never_exceeds_actuator_limit() {
        let c = quiet_config();
        let mut p = Plant::new(&c).unwrap();
        let applied = p.step(&Vector3::new(1.0, -1.0, f64::NAN));
        assert_eq!(applied, Vector3::new(9.6e-3, -9.6e-3, 0.0));
        let s = p.state();
        assert_eq!(s.applied_torque_nm, [9.6e-3, -9.6e-3, 0.0]);
        assert_ne!(s.header.flags & flags::ACTUATOR_CLIPPED, 0);
    }

    #[test]
    fn rk4_converges_at_fourth_order() {
        // Compare one run with h and h/2 against h/4 on a tumbling body: the error ratio of a
        // 4th-order method is 2⁴ = 16 (accept ≥ 10 for rounding at the small end).
        let run = |period_s: f64| {
            let mut c = Config::default();
            c.scenario.q0 = [1.0, 0.0, 0.0, 0.0];
            c.scenario.omega0_rad_s = [3.0, 1.0, -2.0];
            c.scenario.period_s = period_s;
            let mut p = Plant::new(&c).unwrap();
            let steps = (0.5 / period_s).round() as usize;
            for _ in 0..steps {
                p.step(&Vector3::new(1e-4, 0.0, -1e-4));
            }
            Vector3::from(p.state().omega_rad_s)
        };
        let (a, b, c) = (run(0.01), run(0.005), run(0.0025));
        let ratio = (a - c).norm() / (b - c).norm();
        assert!(ratio > 10.0, "ratio {ratio}");
    }

    #[test]
    fn reset_returns_to_tick_zero() {
        let mut p = Plant::new(&Config::default()).unwrap();
        let s0 = p.state();
        p.step(&Vector3::new(1e-3, 0.0, 0.0));
        p.reset();
        assert_eq!(p.state(), s0);
    }
}
