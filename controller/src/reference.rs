//! The reference generator: q_d from the kinematics (18), q̇_d = ½Ξ(q_d)ω_d(t), q_d(0) given.

use adrc_common::attitude::{quat_from_array, quaternion_rate, Quat};
use adrc_common::config::{Config, ReferenceConfig};
use nalgebra::Vector3;

/// The desired trajectory at one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferencePoint {
    /// q_d(t_k), unit norm.
    pub q_d: Quat,
    /// ω_d(t_k), rad/s.
    pub omega_d_rad_s: Vector3<f64>,
    /// ω̇_d(t_k), rad/s² (analytic).
    pub omega_d_dot_rad_s2: Vector3<f64>,
}

/// q_d(t_k) as a deterministic function of the tick: RK4 steps of one period from q_d(0),
/// normalised after each step, exactly as the plant integrates q.
///
/// Being a function of k (not of how often it was called) is what lets a restarted controller
/// rejoin a running plant at any tick and still produce the bits the in-process run produced.
#[derive(Debug, Clone)]
pub struct Reference {
    signal: ReferenceConfig,
    period_s: f64,
    qd0: Quat,
    tick: u64,
    q_d: Quat,
}

impl Reference {
    /// The reference of a configuration, at tick 0.
    #[must_use]
    pub fn new(config: &Config) -> Reference {
        let qd0 = quat_from_array(config.scenario.qd0).normalize();
        Reference {
            signal: config.reference.clone(),
            period_s: config.scenario.period_s,
            qd0,
            tick: 0,
            q_d: qd0,
        }
    }

    /// The reference at tick `k`. Steps forward from the last tick asked for; going back
    /// (a new plant epoch) recomputes from tick 0.
    pub fn at_tick(&mut self, k: u64) -> ReferencePoint {
        if k < self.tick {
            self.tick = 0;
            self.q_d = self.qd0;
        }
        while self.tick < k {
            self.step();
        }
        let t = k as f64 * self.period_s;
        ReferencePoint {
            q_d: self.q_d,
            omega_d_rad_s: Vector3::from(self.signal.omega_d(t)),
            omega_d_dot_rad_s2: Vector3::from(self.signal.omega_d_dot(t)),
        }
    }

    fn omega_d(&self, t_s: f64) -> Vector3<f64> {
        Vector3::from(self.signal.omega_d(t_s))
    }

    fn step(&mut self) {
        let h = self.period_s;
        let t = self.tick as f64 * h;
        let q = self.q_d;
        let k1 = quaternion_rate(&q, &self.omega_d(t));
        let k2 = quaternion_rate(&(q + k1 * (0.5 * h)), &self.omega_d(t + 0.5 * h));
        let k3 = quaternion_rate(&(q + k2 * (0.5 * h)), &self.omega_d(t + 0.5 * h));
        let k4 = quaternion_rate(&(q + k3 * h), &self.omega_d(t + h));
        self.q_d = (q + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0)).normalize();
        self.tick += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn starts_at_qd0_with_zero_rate() {
        let mut r = Reference::new(&Config::default());
        let p = r.at_tick(0);
        assert_eq!(p.q_d, Quat::identity());
        assert_eq!(p.omega_d_rad_s, Vector3::zeros());
    }

    #[test]
    fn single_axis_rate_integrates_to_the_closed_form_angle() {
        // Rotation about one fixed axis: the angle is the integral of the rate, so q_d has a
        // closed form to compare RK4 against (error O(h⁴), far below 1e-12 here).
        let mut c = Config::default();
        c.reference.amplitude_rad_s = [0.0, 0.0, 0.5];
        c.reference.frequency_rad_s = [0.0, 0.0, 1.0];
        let mut r = Reference::new(&c);
        let k = 3000;
        let t = k as f64 * 1e-3;
        // angle(t) = ∫ 0.5 sin(s) ds = 0.5 (1 − cos t); q_d = (cos(angle/2), 0, 0, sin(angle/2)).
        let angle = 0.5 * (1.0 - t.cos());
        let q = r.at_tick(k).q_d;
        assert!((q.w - (angle / 2.0).cos()).abs() < 1e-12, "{q:?}");
        assert!((q.k - (angle / 2.0).sin()).abs() < 1e-12, "{q:?}");
    }

    #[test]
    fn is_a_function_of_the_tick_alone() {
        let c = Config::default();
        let mut a = Reference::new(&c);
        for k in 0..=500 {
            a.at_tick(k);
        }
        let mut b = Reference::new(&c);
        assert_eq!(a.at_tick(500), b.at_tick(500));
        // Going back recomputes from scratch, bit for bit.
        let back = a.at_tick(200);
        assert_eq!(back, Reference::new(&c).at_tick(200));
    }
}
