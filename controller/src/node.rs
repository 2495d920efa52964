//! The controller as a loop component: `State(k)` + newest `Estimate` in, `Torque(k)` out.
//!
//! Pure (no IPC, no clock): the controller process and the in-process simulation both call
//! [`Controller::on_state`], which is what makes lockstep runs bit-identical to `sim`.

use adrc_common::attitude::{quat_to_array, quaternion_error, reference_velocity};
use adrc_common::config::{Config, ConfigError, Law};
use adrc_common::flags;
use adrc_common::sample::{Estimate, Header, State, Torque};
use nalgebra::Vector3;

use crate::law::{bounded_law, comparison_law, BoundedLawGains, ComparisonInputs};
use crate::reference::Reference;

/// Why an estimate was not used as feedforward at a tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EstimateUse {
    /// Used.
    Used,
    /// None received yet (e.g. tick 0, observer not started).
    Missing,
    /// From another plant epoch.
    WrongEpoch,
    /// Meant for a later tick than the current one (out of order).
    FromTheFuture,
    /// Older than `max_estimate_age_ticks`.
    Stale,
    /// The observer has not seen enough measurements yet.
    NotWarm,
    /// Contains NaN/Inf.
    NonFinite,
    /// The law does not use a feedforward (law (17)).
    NotUsedByLaw,
}

/// The attitude controller of docs/design.md, Processes step 2.
#[derive(Debug, Clone)]
pub struct Controller {
    law: Law,
    gains: BoundedLawGains,
    reference: Reference,
    inertia_kg_m2: Vector3<f64>,
    torque_limit_nm: Vector3<f64>,
    max_estimate_age_ticks: u64,
    shortest_rotation: bool,
    hysteresis: f64,
    rotation_sign: f64,
    last_estimate_use: EstimateUse,
}

impl Controller {
    /// A controller running `law` with the gains of `config.controller`.
    pub fn new(config: &Config, law: Law) -> Result<Controller, ConfigError> {
        config.validate()?;
        Ok(Controller {
            law,
            // The bounds in force (scaled with weaker actuators); the nominal J: the law knows
            // the vehicle only as the config describes it (docs/robustness.md).
            gains: BoundedLawGains::for_run(config),
            reference: Reference::new(config),
            inertia_kg_m2: Vector3::from(config.vehicle.inertia_kg_m2),
            torque_limit_nm: Vector3::from(config.torque_limit_nm()),
            max_estimate_age_ticks: config.controller.max_estimate_age_ticks,
            shortest_rotation: config.controller.shortest_rotation,
            hysteresis: config.controller.shortest_rotation_hysteresis,
            rotation_sign: 1.0,
            last_estimate_use: EstimateUse::Missing,
        })
    }

    /// The law this controller runs.
    #[must_use]
    pub fn law(&self) -> Law {
        self.law
    }

    /// How the estimate offered at the last tick was treated.
    #[must_use]
    pub fn last_estimate_use(&self) -> EstimateUse {
        self.last_estimate_use
    }

    /// Decides whether `estimate` may feed tick `tick` of `epoch` forward (docs/design.md, Modes).
    #[must_use]
    pub fn judge_estimate(
        &self,
        tick: u64,
        epoch: u64,
        estimate: Option<&Estimate>,
    ) -> EstimateUse {
        if self.law != Law::Adrc {
            return EstimateUse::NotUsedByLaw;
        }
        let Some(e) = estimate else {
            return EstimateUse::Missing;
        };
        if !e.is_finite() {
            EstimateUse::NonFinite
        } else if e.header.epoch != epoch {
            EstimateUse::WrongEpoch
        } else if e.header.tick > tick {
            EstimateUse::FromTheFuture
        } else if tick - e.header.tick > self.max_estimate_age_ticks {
            EstimateUse::Stale
        } else if e.header.flags & flags::WARM == 0 {
            EstimateUse::NotWarm
        } else {
            EstimateUse::Used
        }
    }

    /// Computes `Torque(k)` from `State(k)` and the newest estimate (tick ≤ k), docs/design.md, Processes step 2:
    /// reference (18), q̃ (6), ω_r = Rᵀ(q̃)ω_d, ω_e = ω − ω_r, then law (16) or (17).
    ///
    /// The caller has validated `state` (finite, current epoch, in order). Timing fields of the
    /// result are the shell's to fill.
    pub fn on_state(&mut self, state: &State, estimate: Option<&Estimate>) -> Torque {
        let (tick, epoch) = (state.header.tick, state.header.epoch);
        let r = self.reference.at_tick(tick);
        let q = state.attitude();
        let omega = state.omega();
        let q_err = quaternion_error(&r.q_d, &q);
        let omega_r = reference_velocity(&q_err, &r.omega_d_rad_s);
        let omega_e = omega - omega_r;

        if self.shortest_rotation {
            // Flip only past the hysteresis band so noise around q̃₀ = 0 cannot chatter.
            if self.rotation_sign * q_err.w < -self.hysteresis {
                self.rotation_sign = -self.rotation_sign;
            }
        } else {
            self.rotation_sign = 1.0;
        }
        let q_err_v = q_err.imag() * self.rotation_sign;

        let usage = self.judge_estimate(tick, epoch, estimate);
        self.last_estimate_use = usage;
        let (zeta_hat, estimate_tick) = match (usage, estimate) {
            (EstimateUse::Used, Some(e)) => (Vector3::from(e.zeta_hat_nm), e.header.tick),
            _ => (Vector3::zeros(), u64::MAX),
        };

        let out = match self.law {
            Law::Adrc => bounded_law(&self.gains, &omega_e, &q_err_v, &zeta_hat),
            Law::QuaternionPd => comparison_law(
                &self.gains,
                &ComparisonInputs {
                    inertia_kg_m2: &self.inertia_kg_m2,
                    omega_rad_s: &omega,
                    omega_e_rad_s: &omega_e,
                    omega_r_rad_s: &omega_r,
                    q_err: &q_err,
                    q_err_v: &q_err_v,
                    omega_d_dot_rad_s2: &r.omega_d_dot_rad_s2,
                    torque_limit_nm: &self.torque_limit_nm,
                },
            ),
        };

        let mut f = 0;
        if self.law == Law::Adrc && usage != EstimateUse::Used {
            f |= flags::DEGRADED;
        }
        for (i, s) in out.saturated.iter().enumerate() {
            if *s {
                f |= flags::saturated(i);
            }
        }
        if self.rotation_sign < 0.0 {
            f |= flags::ROTATION_FLIPPED;
        }

        Torque {
            header: Header {
                tick,
                epoch,
                flags: f,
                ..Header::default()
            },
            torque_nm: out.torque_nm.into(),
            q_d: quat_to_array(&r.q_d),
            omega_d_rad_s: r.omega_d_rad_s.into(),
            q_err: quat_to_array(&q_err),
            omega_e_rad_s: omega_e.into(),
            zeta_hat_nm: zeta_hat.into(),
            estimate_tick,
            law: self.law.id(),
            ..Torque::default()
        }
    }
}

/// The last few estimates received, so that the controller can use the newest one with
/// tick ≤ k even when estimates for k+1 already arrived (they are computed in parallel).
#[derive(Debug, Clone)]
pub struct RecentEstimates {
    kept: Vec<Estimate>,
    capacity: usize,
    rejected: u64,
}

impl RecentEstimates {
    /// Keeps up to `capacity` estimates.
    #[must_use]
    pub fn new(capacity: usize) -> RecentEstimates {
        RecentEstimates {
            kept: Vec::with_capacity(capacity + 1),
            capacity: capacity.max(1),
            rejected: 0,
        }
    }

    /// Adds an estimate for the plant epoch `epoch`; NaN/Inf, another epoch's, and anything not
    /// newer than what is kept are rejected and counted (another epoch's would otherwise push
    /// real estimates out of the buffer).
    pub fn keep(&mut self, e: Estimate, epoch: u64) {
        let not_newer = self
            .kept
            .iter()
            .any(|r| r.header.epoch == e.header.epoch && r.header.tick >= e.header.tick);
        if !e.is_finite() || not_newer || e.header.epoch != epoch {
            self.rejected += 1;
            return;
        }
        self.kept.push(e);
        if self.kept.len() > self.capacity {
            self.kept.remove(0);
        }
    }

    /// True when `Estimate(tick)` of `epoch` has arrived.
    #[must_use]
    pub fn has(&self, epoch: u64, tick: u64) -> bool {
        self.kept
            .iter()
            .any(|e| e.header.epoch == epoch && e.header.tick == tick)
    }

    /// The estimates of `epoch` kept for ticks before `tick`, oldest first.
    pub fn older_than(&self, epoch: u64, tick: u64) -> impl Iterator<Item = &Estimate> {
        self.kept
            .iter()
            .filter(move |e| e.header.epoch == epoch && e.header.tick < tick)
    }

    /// `Estimate(tick)` of `epoch`, if it has arrived.
    #[must_use]
    pub fn get(&self, epoch: u64, tick: u64) -> Option<&Estimate> {
        self.kept
            .iter()
            .find(|e| e.header.epoch == epoch && e.header.tick == tick)
    }

    /// The newest estimate of `epoch` meant for a tick ≤ `tick`.
    #[must_use]
    pub fn newest_for(&self, epoch: u64, tick: u64) -> Option<&Estimate> {
        self.kept
            .iter()
            .filter(|e| e.header.epoch == epoch && e.header.tick <= tick)
            .max_by_key(|e| e.header.tick)
    }

    /// Estimates rejected so far.
    #[must_use]
    pub fn rejected(&self) -> u64 {
        self.rejected
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(tick: u64, q: [f64; 4]) -> State {
        State {
            header: Header {
                tick,
                epoch: 1,
                ..Header::default()
            },
            t_s: tick as f64 * 1e-3,
            q,
            ..State::default()
        }
    }

    fn estimate(tick: u64, epoch: u64, warm: bool) -> Estimate {
        Estimate {
            header: Header {
                tick,
                epoch,
                flags: if warm { flags::WARM } else { 0 },
                ..Header::default()
            },
            zeta_hat_nm: [1e-3, 0.0, 0.0],
            ..Estimate::default()
        }
    }

    #[test]
    fn estimate_rules_of_design_section_3() {
        let mut cfg = Config::default();
        cfg.controller.max_estimate_age_ticks = 5;
        let c = Controller::new(&cfg, Law::Adrc).unwrap();
        assert_eq!(c.judge_estimate(10, 1, None), EstimateUse::Missing);
        assert_eq!(
            c.judge_estimate(10, 1, Some(&estimate(10, 1, true))),
            EstimateUse::Used
        );
        assert_eq!(
            c.judge_estimate(10, 1, Some(&estimate(5, 1, true))),
            EstimateUse::Used
        );
        assert_eq!(
            c.judge_estimate(10, 1, Some(&estimate(4, 1, true))),
            EstimateUse::Stale
        );
        assert_eq!(
            c.judge_estimate(10, 1, Some(&estimate(11, 1, true))),
            EstimateUse::FromTheFuture
        );
        assert_eq!(
            c.judge_estimate(10, 1, Some(&estimate(10, 2, true))),
            EstimateUse::WrongEpoch
        );
        assert_eq!(
            c.judge_estimate(10, 1, Some(&estimate(10, 1, false))),
            EstimateUse::NotWarm
        );
        let mut nan = estimate(10, 1, true);
        nan.zeta_hat_nm[2] = f64::NAN;
        assert_eq!(c.judge_estimate(10, 1, Some(&nan)), EstimateUse::NonFinite);
    }

    #[test]
    fn recent_estimates_pick_the_newest_not_from_the_future() {
        let mut r = RecentEstimates::new(3);
        r.keep(estimate(4, 1, true), 1);
        r.keep(estimate(5, 1, true), 1);
        r.keep(estimate(6, 1, true), 1);
        assert_eq!(r.newest_for(1, 5).unwrap().header.tick, 5);
        assert!(r.has(1, 6) && !r.has(1, 7) && !r.has(2, 6));
        // Duplicates, reordering and NaN are refused.
        r.keep(estimate(6, 1, true), 1);
        r.keep(estimate(3, 1, true), 1);
        let mut nan = estimate(7, 1, true);
        nan.eta2[0] = f64::NAN;
        r.keep(nan, 1);
        // Another epoch than the current State's is refused too.
        r.keep(estimate(8, 2, true), 1);
        assert_eq!(r.rejected(), 4);
        // Capacity: the oldest goes.
        r.keep(estimate(7, 1, true), 1);
        assert!(r.newest_for(1, 4).is_none());
        // After a plant restart the new epoch's estimates are kept.
        r.keep(estimate(0, 2, true), 2);
        assert_eq!(r.newest_for(2, 10).unwrap().header.epoch, 2);
    }

    #[test]
    fn degraded_tick_runs_without_feedforward() {
        let mut c = Controller::new(&Config::default(), Law::Adrc).unwrap();
        let s = state(30, [1.0, 0.0, 0.0, 0.0]);
        // 28 ticks old: older than max_estimate_age_ticks (20 by default).
        let t = c.on_state(&s, Some(&estimate(2, 1, true)));
        assert_ne!(t.header.flags & flags::DEGRADED, 0);
        assert_eq!(t.zeta_hat_nm, [0.0; 3]);
        assert_eq!(t.estimate_tick, u64::MAX);
        let t = c.on_state(&s, Some(&estimate(10, 1, true)));
        assert_eq!(t.header.flags & flags::DEGRADED, 0);
        assert_eq!(t.zeta_hat_nm, [1e-3, 0.0, 0.0]);
        assert_eq!(t.estimate_tick, 10);
    }

    #[test]
    fn weaker_actuators_scale_both_levels_of_law_16() {
        let mut cfg = Config::default();
        cfg.robustness.actuator_bound_scale = 0.6;
        let (m1, m2) = cfg.saturation_levels_nm();
        let mut c = Controller::new(&cfg, Law::Adrc).unwrap();
        // A large error: the feedback alone sits on the scaled M_i1, with a large ζ̂ the sum on
        // the scaled M_i2.
        let s = state(10, [0.0, 0.6, -0.48, 0.64]);
        let t = c.on_state(&s, None);
        for i in 0..3 {
            assert_eq!(t.torque_nm[i].abs(), m1[i], "axis {i}: {:?}", t.torque_nm);
        }
        let mut e = estimate(10, 1, true);
        e.zeta_hat_nm = [1.0, -1.0, 1.0];
        let t = c.on_state(&s, Some(&e));
        for i in 0..3 {
            assert_eq!(t.torque_nm[i].abs(), m2[i], "axis {i}: {:?}", t.torque_nm);
            assert!(m2[i] < cfg.controller.m2_nm[i]);
        }
    }

    #[test]
    fn identity_error_at_rest_on_the_reference_gives_zero_torque() {
        let mut c = Controller::new(&Config::default(), Law::Adrc).unwrap();
        let t = c.on_state(&state(0, [1.0, 0.0, 0.0, 0.0]), None);
        assert_eq!(t.q_err, [1.0, 0.0, 0.0, 0.0]);
        assert_eq!(t.torque_nm.map(f64::abs), [0.0; 3]);
    }

    #[test]
    fn shortest_rotation_flips_with_hysteresis() {
        let mut cfg = Config::default();
        cfg.controller.shortest_rotation = true;
        let mut c = Controller::new(&cfg, Law::Adrc).unwrap();
        let n = |w: f64| {
            let v = (1.0 - w * w).sqrt();
            [w, v, 0.0, 0.0]
        };
        // Inside the band: no flip yet.
        let t = c.on_state(&state(0, n(-0.04)), None);
        assert_eq!(t.header.flags & flags::ROTATION_FLIPPED, 0);
        // Past the band: flipped, and the feedback now pushes the other way.
        let t = c.on_state(&state(0, n(-0.2)), None);
        assert_ne!(t.header.flags & flags::ROTATION_FLIPPED, 0);
        assert!(t.torque_nm[0] > 0.0);
        // Back just across zero: stays flipped until s·q̃₀ < −0.05 again.
        let t = c.on_state(&state(0, n(0.04)), None);
        assert_ne!(t.header.flags & flags::ROTATION_FLIPPED, 0);
        let t = c.on_state(&state(0, n(0.2)), None);
        assert_eq!(t.header.flags & flags::ROTATION_FLIPPED, 0);
    }
}
