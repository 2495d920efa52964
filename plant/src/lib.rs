//! The plant: rigid-body attitude dynamics (8) of the multirotor with actuator saturation,
//! driven by the external disturbance of Section 5.1.
//!
//! One [`Plant::step`] advances one control period h with the torque held (zero-order hold),
//! by classical RK4 with the disturbance evaluated at the stage times, then renormalises q.
//!
//! The plant is the true vehicle of the run: it integrates the true inertia J_true, clips at
//! the actuator bound in force and applies the scaled disturbance (`[robustness]`), and its
//! `State` carries what the [`sensor`] measures beside the truth (docs/robustness.md).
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
pub mod sensor;

use adrc_common::attitude::{quat_from_array, quat_to_array, quaternion_rate, Quat};
use adrc_common::config::{Config, ConfigError};
use adrc_common::flags;
use adrc_common::sample::{Header, State};
use nalgebra::Vector3;

pub use disturbance::Disturbance;
pub use sensor::Sensor;

/// The simulated vehicle: attitude q, body rate ω and the time of tick k, and what its sensor
/// measures of them.
#[derive(Debug, Clone)]
pub struct Plant {
    /// J_true of (8), kg·m².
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
    sensor: Sensor,
    /// The sensor's measurement of the current tick: drawn once, when the tick begins, so
    /// that [`Plant::state`] may be called any number of times.
    measured: sensor::Measurement,
}

/// (q̇, ω̇) of eq. (8).
#[derive(Clone, Copy)]
struct Derivative {
    q: Quat,
    omega: Vector3<f64>,
}

impl Plant {
    /// A plant at tick 0 in the scenario's initial state (q(0) normalised), with the true
    /// inertia, actuator bound and disturbance of `config.robustness`.
    pub fn new(config: &Config) -> Result<Plant, ConfigError> {
        config.validate()?;
        let q0 = quat_from_array(config.scenario.q0).normalize();
        let omega0 = Vector3::from(config.scenario.omega0_rad_s);
        let mut sensor = Sensor::new(&config.robustness);
        let measured = sensor.measure(&q0, &omega0);
        Ok(Plant {
            inertia_kg_m2: Vector3::from(config.true_inertia_kg_m2()),
            torque_limit_nm: Vector3::from(config.torque_limit_nm()),
            disturbance: Disturbance::scaled(
                &config.disturbance,
                config.robustness.disturbance_scale,
            ),
            period_s: config.scenario.period_s,
            q0,
            omega0_rad_s: omega0,
            tick: 0,
            q: q0,
            omega_rad_s: omega0,
            applied_torque_nm: Vector3::zeros(),
            step_flags: 0,
            sensor,
            measured,
        })
    }

    /// Back to tick 0 and the initial state (the sensor draws the same noise again).
    pub fn reset(&mut self) {
        self.tick = 0;
        self.q = self.q0;
        self.omega_rad_s = self.omega0_rad_s;
        self.applied_torque_nm = Vector3::zeros();
        self.step_flags = 0;
        self.sensor.reset();
        self.measured = self.sensor.measure(&self.q0, &self.omega0_rad_s);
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

    /// `State(k)` of the current tick: the measured q and ω, and the true ones at the end;
    /// `epoch`, `publish_ns` and timing are the shell's to set.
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
            q: quat_to_array(&self.measured.q),
            omega_rad_s: self.measured.omega_rad_s.into(),
            applied_torque_nm: self.applied_torque_nm.into(),
            disturbance_nm: self.disturbance.torque_nm(t).into(),
            true_q: quat_to_array(&self.q),
            true_omega_rad_s: self.omega_rad_s.into(),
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
        self.measured = self.sensor.measure(&self.q, &self.omega_rad_s);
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
    fn the_plant_integrates_the_true_inertia_and_clips_at_the_scaled_bound() {
        let mut c = quiet_config();
        c.robustness.inertia_error = [0.0, 0.1, 0.0];
        c.robustness.actuator_bound_scale = 0.5;
        let mut p = Plant::new(&c).unwrap();
        let tau = Vector3::new(0.0, 1e-3, 0.0);
        for _ in 0..100 {
            p.step(&tau);
        }
        // ω₂ = τ/J_true,2 · t with J_true,2 = 1.1·J₂.
        let expected = 1e-3 / (1.10e-5 * 1.1) * 0.1;
        let w = p.state().true_omega_rad_s[1];
        assert!((w - expected).abs() < 1e-9 * expected, "{w} vs {expected}");
        let applied = p.step(&Vector3::new(1.0, 0.0, -1.0));
        assert_eq!(applied, Vector3::new(4.8e-3, 0.0, -2.45e-3));
    }

    #[test]
    fn the_disturbance_is_scaled() {
        let mut c = Config::default();
        c.robustness.disturbance_scale = 2.0;
        let p = Plant::new(&c).unwrap();
        let nominal = Plant::new(&Config::default()).unwrap();
        for t in [0.0, 2.6, 5.1] {
            let (a, b) = (
                p.disturbance().torque_nm(t),
                nominal.disturbance().torque_nm(t),
            );
            assert_eq!(a, b * 2.0);
        }
    }

    #[test]
    fn the_state_carries_the_delayed_biased_measurement_and_the_truth() {
        let mut c = quiet_config();
        c.robustness.measurement_delay_ticks = 3;
        c.robustness.gyro_bias_rad_s = [0.01, 0.0, 0.0];
        let mut p = Plant::new(&c).unwrap();
        let mut states = Vec::new();
        for _ in 0..10 {
            let s = p.state();
            assert_eq!(s, p.state(), "reading the state draws nothing");
            states.push(s);
            p.step(&Vector3::new(1e-4, 2e-4, -1e-4));
        }
        for (k, s) in states.iter().enumerate() {
            let then = &states[k.saturating_sub(3)];
            assert_eq!(s.q, then.true_q, "tick {k}");
            assert_eq!(
                s.omega_rad_s[0],
                then.true_omega_rad_s[0] + 0.01,
                "tick {k}"
            );
            assert_eq!(s.omega_rad_s[1..], then.true_omega_rad_s[1..], "tick {k}");
        }
        assert_ne!(states[9].q, states[9].true_q);
    }

    #[test]
    fn with_the_defaults_the_measurement_is_the_truth_bit_for_bit() {
        let mut p = Plant::new(&Config::default()).unwrap();
        for _ in 0..50 {
            let s = p.state();
            assert_eq!(s.q, s.true_q);
            assert_eq!(s.omega_rad_s, s.true_omega_rad_s);
            p.step(&Vector3::new(1e-3, -1e-3, 1e-3));
        }
    }

    #[test]
    fn a_noisy_plant_repeats_its_noise_after_reset_and_in_a_new_plant() {
        let mut c = Config::default();
        c.robustness.gyro_noise_rad_s = 0.05;
        c.robustness.noise_seed = 42;
        let run = |p: &mut Plant| {
            (0..20)
                .map(|_| {
                    let s = p.state();
                    p.step(&Vector3::new(1e-3, 0.0, 0.0));
                    s
                })
                .collect::<Vec<_>>()
        };
        let mut p = Plant::new(&c).unwrap();
        let first = run(&mut p);
        p.reset();
        assert_eq!(run(&mut p), first);
        assert_eq!(run(&mut Plant::new(&c).unwrap()), first);
        assert!(first.iter().all(|s| s.omega_rad_s != s.true_omega_rad_s));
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
