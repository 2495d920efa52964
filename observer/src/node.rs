//! The observer as a loop component: `Torque(k)` in, `Estimate(k+1)` out.
//!
//! Pure (no IPC, no clock): the observer process and the in-process simulation both call
//! [`Observer::on_torque`], so they compute the same bits.

use adrc_common::config::{Config, ConfigError};
use adrc_common::flags;
use adrc_common::sample::{Estimate, Header, Torque};
use nalgebra::Vector3;

use crate::Eso;

/// The ESO wrapped with the sample contract of DESIGN §2.
#[derive(Debug, Clone)]
pub struct Observer {
    eso: Eso,
    warmup_ticks: u64,
    last: Option<(u64, u64)>,
    reinitialisations: u64,
}

impl Observer {
    /// An observer for a configuration.
    pub fn new(config: &Config) -> Result<Observer, ConfigError> {
        Ok(Observer {
            eso: Eso::new(config)?,
            warmup_ticks: config.observer.warmup_ticks,
            last: None,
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
    /// The ESO integrates one period per call, so it needs consecutive ticks of one epoch: on a
    /// gap or a new epoch it re-initialises from the measurement (and is not warm again until
    /// `warmup_ticks` measurements later) instead of integrating over a wrong interval.
    pub fn on_torque(&mut self, torque: &Torque) -> Estimate {
        let (tick, epoch) = (torque.header.tick, torque.header.epoch);
        let consecutive = matches!(self.last, Some((t, e)) if e == epoch && tick == t + 1);
        if !consecutive && self.eso.measurements() > 0 {
            self.eso.reset();
            self.reinitialisations += 1;
        }
        self.last = Some((tick, epoch));
        let out = self.eso.update(
            &Vector3::from(torque.omega_e_rad_s),
            &Vector3::from(torque.torque_nm),
        );
        let warm = out.measurements > self.warmup_ticks;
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
        let e = o.on_torque(&torque(7, 3, 0.0));
        assert_eq!((e.header.tick, e.header.epoch), (8, 3));
        assert_eq!(e.header.flags & flags::WARM, 0);
        o.on_torque(&torque(8, 3, 0.0));
        assert_eq!(
            o.on_torque(&torque(9, 3, 0.0)).header.flags & flags::WARM,
            flags::WARM
        );
    }

    #[test]
    fn a_gap_or_a_new_epoch_reinitialises() {
        let mut c = Config::default();
        c.observer.warmup_ticks = 1;
        let mut o = Observer::new(&c).unwrap();
        o.on_torque(&torque(0, 1, 0.1));
        assert_eq!(o.on_torque(&torque(1, 1, 0.1)).header.flags, flags::WARM);
        assert_eq!(o.on_torque(&torque(5, 1, 0.1)).header.flags, 0);
        assert_eq!(o.reinitialisations(), 1);
        o.on_torque(&torque(6, 1, 0.1));
        assert_eq!(o.on_torque(&torque(7, 2, 0.1)).header.flags, 0);
        assert_eq!(o.reinitialisations(), 2);
    }
}
