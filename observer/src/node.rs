//! The observer as a loop component: `Torque(k)` in, `Estimate(k+1)` out.
//!
//! Pure (no IPC, no clock): the observer process and the in-process simulation both call
//! [`Observer::on_torque`], so they compute the same bits.

use adrc_common::config::{Config, ConfigError};
use adrc_common::flags;
use adrc_common::sample::{Estimate, Header, Torque};
use nalgebra::Vector3;

use crate::Eso;

/// Measurements an observer that joins a running loop needs before its estimate is used:
/// 8 time constants 1/ω_o (the triple-pole error t²e^{−ω_o t} has decayed below 1 % of its
/// start by then), at least one tick.
#[must_use]
pub fn join_warmup_ticks(config: &Config) -> u64 {
    let time_constant_ticks = 1.0 / (config.observer.bandwidth_rad_s * config.scenario.period_s);
    ((8.0 * time_constant_ticks).ceil() as u64).max(1)
}

/// The ESO wrapped with the sample contract of docs/design.md, Samples.
#[derive(Debug, Clone)]
pub struct Observer {
    eso: Eso,
    warmup_ticks: u64,
    join_warmup_ticks: u64,
    required_warmup: u64,
    max_bridged_ticks: u64,
    last: Option<(u64, u64)>,
    last_torque_nm: Vector3<f64>,
    reinitialisations: u64,
}

impl Observer {
    /// An observer for a configuration.
    pub fn new(config: &Config) -> Result<Observer, ConfigError> {
        Ok(Observer {
            eso: Eso::new(config)?,
            warmup_ticks: config.observer.warmup_ticks,
            join_warmup_ticks: join_warmup_ticks(config),
            required_warmup: config.observer.warmup_ticks,
            max_bridged_ticks: config.runtime.hold_ticks,
            last: None,
            last_torque_nm: Vector3::zeros(),
            reinitialisations: 0,
        })
    }

    /// Forgets the history, as after a restart.
    pub fn reset(&mut self) {
        self.eso.reset();
        self.last = None;
    }

    /// Times the estimator restarted from a measurement because the ticks were not consecutive
    /// (a gap, a new plant epoch).
    #[must_use]
    pub fn reinitialisations(&self) -> u64 {
        self.reinitialisations
    }

    /// Processes `Torque(k)` and returns `Estimate(k+1)`.
    ///
    /// The ESO integrates one period per call. A short gap in the ticks (torques the observer
    /// never saw, at most `runtime.hold_ticks`) is bridged by propagating without measurement
    /// under the last torque — what the plant holds over missed ticks — so that one late sample
    /// does not throw the disturbance estimate away. A longer gap, a step back or a new epoch
    /// re-initialises from the measurement (not warm again until `warmup_ticks` later).
    pub fn on_torque(&mut self, torque: &Torque) -> Estimate {
        let (tick, epoch) = (torque.header.tick, torque.header.epoch);
        match self.last {
            Some((t, e)) if e == epoch && tick > t && tick - t - 1 <= self.max_bridged_ticks => {
                for _ in t + 1..tick {
                    self.eso.predict(&self.last_torque_nm);
                }
            }
            _ => {
                if self.eso.measurements() > 0 {
                    self.eso.reset();
                    self.reinitialisations += 1;
                }
                // Starting with the run (tick 0), x̂ = (ω_e, 0, 0) is the paper's initial
                // condition; joining a running loop (a restart, a long gap) it is a guess that
                // takes a few time constants to converge: not warm until then.
                self.required_warmup = if tick == 0 {
                    self.warmup_ticks
                } else {
                    self.warmup_ticks.max(self.join_warmup_ticks)
                };
            }
        }
        self.last = Some((tick, epoch));
        self.last_torque_nm = Vector3::from(torque.torque_nm);
        let out = self.eso.update(
            &Vector3::from(torque.omega_e_rad_s),
            &Vector3::from(torque.torque_nm),
        );
        let warm = out.measurements > self.required_warmup;
        Estimate {
            header: Header {
                tick: tick + 1,
                epoch,
                flags: if warm { flags::WARM } else { 0 },
                ..Header::default()
            },
            zeta_hat_nm: out.zeta_hat_nm.into(),
            eta2: out.eta2.into(),
            omega_e_hat_rad_s: out.omega_e_hat_rad_s.into(),
            ..Estimate::default()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn torque(tick: u64, epoch: u64, we: f64) -> Torque {
        Torque {
            header: Header {
                tick,
                epoch,
                ..Header::default()
            },
            omega_e_rad_s: [we, 0.0, 0.0],
            ..Torque::default()
        }
    }

    #[test]
    fn estimate_is_for_the_next_tick_and_warms_up() {
        let mut c = Config::default();
        c.observer.warmup_ticks = 2;
        let mut o = Observer::new(&c).unwrap();
        let e = o.on_torque(&torque(0, 3, 0.0));
        assert_eq!((e.header.tick, e.header.epoch), (1, 3));
        assert_eq!(e.header.flags & flags::WARM, 0);
        o.on_torque(&torque(1, 3, 0.0));
        assert_eq!(
            o.on_torque(&torque(2, 3, 0.0)).header.flags & flags::WARM,
            flags::WARM
        );
    }

    #[test]
    fn a_restarted_observer_is_warm_after_eight_time_constants() {
        // ω_o = 200 rad/s, h = 1 ms: 1/ω_o = 5 ticks, 8 of them = 40.
        let c = Config::default();
        assert_eq!(join_warmup_ticks(&c), 40);
        let mut o = Observer::new(&c).unwrap();
        for k in 5000..5040 {
            assert_eq!(o.on_torque(&torque(k, 1, 0.1)).header.flags, 0, "tick {k}");
        }
        assert_eq!(o.on_torque(&torque(5040, 1, 0.1)).header.flags, flags::WARM);
        // Starting with the run, the paper's initial condition is used at once (warmup_ticks = 0).
        let mut fresh = Observer::new(&c).unwrap();
        assert_eq!(
            fresh.on_torque(&torque(0, 1, 0.1)).header.flags,
            flags::WARM
        );
    }

    #[test]
    fn a_gap_or_a_new_epoch_reinitialises() {
        let mut c = Config::default();
        c.observer.warmup_ticks = 1;
        let join = join_warmup_ticks(&c);
        let mut o = Observer::new(&c).unwrap();
        o.on_torque(&torque(0, 1, 0.1));
        assert_eq!(o.on_torque(&torque(1, 1, 0.1)).header.flags, flags::WARM);
        // A gap longer than hold_ticks (20) cannot be bridged.
        assert_eq!(o.on_torque(&torque(30, 1, 0.1)).header.flags, 0);
        assert_eq!(o.reinitialisations(), 1);
        for k in 31..30 + join {
            assert_eq!(o.on_torque(&torque(k, 1, 0.1)).header.flags, 0);
        }
        assert_eq!(
            o.on_torque(&torque(30 + join, 1, 0.1)).header.flags,
            flags::WARM
        );
        assert_eq!(o.on_torque(&torque(0, 2, 0.1)).header.flags, 0);
        assert_eq!(o.reinitialisations(), 2);
        // A step back within the epoch (a duplicate that slipped through) re-initialises too.
        o.on_torque(&torque(1, 2, 0.1));
        o.on_torque(&torque(1, 2, 0.1));
        assert_eq!(o.reinitialisations(), 3);
    }

    #[test]
    fn a_short_gap_is_bridged_like_a_missed_measurement() {
        // Bridging two missing ticks must equal running the ESO through them without a
        // measurement under the held torque, and must keep the estimate warm.
        let c = Config::default();
        let mut o = Observer::new(&c).unwrap();
        let mut eso = Eso::new(&c).unwrap();
        let held = Vector3::new(1e-3, -2e-3, 0.5e-3);
        let mut t0 = torque(0, 1, 0.2);
        t0.torque_nm = held.into();
        o.on_torque(&t0);
        eso.update(&Vector3::new(0.2, 0.0, 0.0), &held);
        let e = o.on_torque(&torque(3, 1, 0.1));
        eso.predict(&held);
        eso.predict(&held);
        let expected = eso.update(&Vector3::new(0.1, 0.0, 0.0), &Vector3::zeros());
        assert_eq!(e.zeta_hat_nm, <[f64; 3]>::from(expected.zeta_hat_nm));
        assert_eq!(e.header.flags, flags::WARM);
        assert_eq!(o.reinitialisations(), 0);
    }
}
