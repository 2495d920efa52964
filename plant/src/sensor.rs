//! The attitude sensor: what the controller measures of the plant's q and ω
//! (`[robustness]` of docs/configuration.md, docs/robustness.md).
//!
//! At tick k the measurement is (q(k − d), ω(k − d) + b + σ·n_k): the state of d ticks ago
//! (of tick 0 while k < d), a constant gyro bias b and white Gaussian noise n_k, one draw per
//! axis and tick. The noise comes from a PCG-64 generator seeded with `noise_seed` through
//! Box–Muller, so the same seed gives the same noise bit for bit in `sim` and in the plant
//! process (both call [`Sensor::measure`] exactly once per tick, in tick order).
//!
//! The ideal sensor of the defaults returns the truth untouched: no arithmetic at all, so the
//! paper run stays bit-identical (adding a zero bias would turn a −0.0 into +0.0).

use std::collections::VecDeque;

use adrc_common::attitude::Quat;
use adrc_common::config::RobustnessConfig;
use nalgebra::Vector3;
use rand_pcg::rand_core::{Rng as _, SeedableRng as _};
use rand_pcg::Pcg64Mcg;

/// The measured attitude and rate of one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    /// Measured q, scalar first.
    pub q: Quat,
    /// Measured ω, rad/s.
    pub omega_rad_s: Vector3<f64>,
}

/// The sensor model: delay, bias, noise (all off: the ideal sensor).
#[derive(Debug, Clone)]
pub struct Sensor {
    ideal: bool,
    delay_ticks: usize,
    bias_rad_s: Vector3<f64>,
    sigma_rad_s: f64,
    seed: u64,
    rng: Pcg64Mcg,
    /// The true states of the last d + 1 ticks, oldest first.
    history: VecDeque<(Quat, Vector3<f64>)>,
}

impl Sensor {
    /// The sensor of a configuration, before its first measurement.
    #[must_use]
    pub fn new(config: &RobustnessConfig) -> Sensor {
        // Validation bounds the delay by the run's ticks; a delay beyond the address space
        // could not be buffered anyway.
        let delay_ticks = usize::try_from(config.measurement_delay_ticks).unwrap_or(usize::MAX);
        Sensor {
            ideal: config.sensor_is_ideal(),
            delay_ticks,
            bias_rad_s: Vector3::from(config.gyro_bias_rad_s),
            sigma_rad_s: config.gyro_noise_rad_s,
            seed: config.noise_seed,
            rng: Pcg64Mcg::seed_from_u64(config.noise_seed),
            history: VecDeque::new(),
        }
    }

    /// Back to before the first measurement: the same noise is drawn again.
    pub fn reset(&mut self) {
        self.rng = Pcg64Mcg::seed_from_u64(self.seed);
        self.history.clear();
    }

    /// The measurement of the tick whose true state is (`q`, `omega_rad_s`); to be called once
    /// per tick, in tick order (each call is the next tick).
    pub fn measure(&mut self, q: &Quat, omega_rad_s: &Vector3<f64>) -> Measurement {
        if self.ideal {
            return Measurement {
                q: *q,
                omega_rad_s: *omega_rad_s,
            };
        }
        self.history.push_back((*q, *omega_rad_s));
        if self.history.len() > self.delay_ticks.saturating_add(1) {
            self.history.pop_front();
        }
        // The oldest kept: tick k − d, or tick 0 while fewer than d ticks have passed.
        let (q_then, omega_then) = self.history[0];
        let noise = self.noise();
        Measurement {
            q: q_then,
            omega_rad_s: omega_then + self.bias_rad_s + noise * self.sigma_rad_s,
        }
    }

    /// Three independent standard normal draws (Box–Muller on two pairs of uniforms; the
    /// fourth normal is dropped, so that every tick consumes exactly four numbers).
    fn noise(&mut self) -> Vector3<f64> {
        let [a, b] = self.normal_pair();
        let [c, _] = self.normal_pair();
        Vector3::new(a, b, c)
    }

    fn normal_pair(&mut self) -> [f64; 2] {
        // 53 random bits: u1 in (0, 1] (ln(0) must not occur), u2 in [0, 1).
        let unit = |bits: u64| (bits >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
        let u1 = 1.0 - unit(self.rng.next_u64());
        let u2 = unit(self.rng.next_u64());
        let r = (-2.0 * u1.ln()).sqrt();
        let phi = std::f64::consts::TAU * u2;
        [r * phi.cos(), r * phi.sin()]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config(f: impl FnOnce(&mut RobustnessConfig)) -> RobustnessConfig {
        let mut c = RobustnessConfig::default();
        f(&mut c);
        c
    }

    fn truth(k: u64) -> (Quat, Vector3<f64>) {
        let x = k as f64;
        (Quat::new(1.0, 0.0, 0.0, 0.0), Vector3::new(x, -x, 2.0 * x))
    }

    #[test]
    fn the_ideal_sensor_returns_the_truth_bit_for_bit() {
        let mut s = Sensor::new(&RobustnessConfig::default());
        let w = Vector3::new(-0.0, 1e-300, f64::MIN_POSITIVE);
        let m = s.measure(&Quat::new(0.5, -0.5, 0.5, -0.5), &w);
        assert_eq!(m.omega_rad_s[0].to_bits(), (-0.0f64).to_bits());
        assert_eq!(m.omega_rad_s, w);
    }

    #[test]
    fn a_delay_of_d_ticks_returns_the_state_of_d_ticks_ago_and_tick_0_before() {
        let mut s = Sensor::new(&config(|c| c.measurement_delay_ticks = 2));
        for k in 0..10 {
            let (q, w) = truth(k);
            let m = s.measure(&q, &w);
            assert_eq!(m.omega_rad_s, truth(k.saturating_sub(2)).1, "tick {k}");
        }
    }

    #[test]
    fn bias_is_added_and_noise_has_the_asked_spread() {
        let mut s = Sensor::new(&config(|c| c.gyro_bias_rad_s = [0.1, 0.0, -0.2]));
        let m = s.measure(&truth(3).0, &truth(3).1);
        assert_eq!(m.omega_rad_s, truth(3).1 + Vector3::new(0.1, 0.0, -0.2));

        let sigma = 0.05;
        let mut s = Sensor::new(&config(|c| c.gyro_noise_rad_s = sigma));
        let n = 20_000;
        let (mut sum, mut sq) = (Vector3::zeros(), Vector3::zeros());
        for _ in 0..n {
            let e = s.measure(&truth(0).0, &Vector3::zeros()).omega_rad_s;
            sum += e;
            sq += e.component_mul(&e);
        }
        for i in 0..3 {
            let mean = sum[i] / n as f64;
            let sd = (sq[i] / n as f64 - mean * mean).sqrt();
            // Mean within 4 standard errors, spread within 3 %.
            assert!(
                mean.abs() < 4.0 * sigma / (n as f64).sqrt(),
                "axis {i}: mean {mean}"
            );
            assert!((sd / sigma - 1.0).abs() < 0.03, "axis {i}: sd {sd}");
        }
    }

    #[test]
    fn the_same_seed_draws_the_same_noise_and_another_seed_other_noise() {
        let run = |seed: u64| {
            let mut s = Sensor::new(&config(|c| {
                c.gyro_noise_rad_s = 0.01;
                c.noise_seed = seed;
            }));
            (0..100)
                .map(|k| s.measure(&truth(k).0, &truth(k).1).omega_rad_s)
                .collect::<Vec<_>>()
        };
        assert_eq!(run(7), run(7));
        assert_ne!(run(7), run(8));
        let mut s = Sensor::new(&config(|c| c.gyro_noise_rad_s = 0.01));
        let first = s.measure(&truth(0).0, &truth(0).1);
        s.measure(&truth(1).0, &truth(1).1);
        s.reset();
        assert_eq!(s.measure(&truth(0).0, &truth(0).1), first);
    }
}
