//! `adrc-bench floor-node --role plant|controller|observer`: the loop-shaped floor (issue 11).
//!
//! Each role runs its process's own loop — [`adrc_plant::process::run`],
//! [`adrc_controller::process::run`], [`adrc_observer::process::run`], the functions the
//! `plant`, `controller` and `observer` binaries call — with the computation swapped out: the
//! same node, streams, queue depths and notifications, the same samples, protocols, schedule,
//! waits (`scheduled` included) and pinning. The real `monitor` records it, so both sides of a
//! comparison are counted by the same code. Where the real loop integrates (8), runs law (16)
//! or the ESO (13), the floor copies fields, keeping every sample valid: finite values, a unit
//! quaternion, the tick, epoch and `publish_ns` stamps the protocols make.
//!
//! The difference between a real run and its floor is therefore the computation, and what the
//! computation does to the caches and the scheduler: the ratio of the two is what the project
//! adds beyond its transport and waiting.

use adrc_common::config::Law;
use adrc_common::flags;
use adrc_common::replica::Replica;
use adrc_common::sample::{Estimate, Header, State, Torque};
use adrc_ipc::shell::CommonArgs;
use adrc_plant::process::Vehicle;
use anyhow::Result;
use clap::ValueEnum;
use nalgebra::Vector3;

/// The role a floor node plays.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum FloorRole {
    /// Paces the ticks and publishes State; no integration.
    Plant,
    /// Answers every State with a Torque; no law.
    Controller,
    /// Answers every Torque with an Estimate; no ESO.
    Observer,
}

/// Options of `floor-node`: the role and the options every process of the set takes.
#[derive(Debug, Clone, clap::Args)]
pub struct FloorNodeArgs {
    /// Which process of the loop this is.
    #[arg(long, value_enum)]
    pub role: FloorRole,
    #[command(flatten)]
    pub common: CommonArgs,
}

/// Runs one floor process until its loop ends (the plant) or it is told to stop.
pub fn run(args: &FloorNodeArgs) -> Result<()> {
    let name = match args.role {
        FloorRole::Plant => "plant",
        FloorRole::Controller => "controller",
        FloorRole::Observer => "observer",
    };
    let Some(config) = args.common.config_to_run(name)? else {
        return Ok(());
    };
    let prefix = &args.common.prefix;
    match args.role {
        FloorRole::Plant => {
            adrc_plant::process::run(prefix, &config, FloorPlant::new(config.scenario.period_s))
        }
        // Law (16)'s protocol: in lockstep it waits for Estimate(k), as the real controller does.
        FloorRole::Controller => {
            adrc_controller::process::run(prefix, &config, Law::Adrc, Replica::A, echo_torque)
        }
        FloorRole::Observer => {
            adrc_observer::process::run(prefix, &config, Replica::A, echo_estimate)
        }
    }
}

/// The plant without the dynamics: its state is the tick's time, the identity attitude, zero
/// rate, and the torque it was last given, with the flags the protocol set.
#[derive(Debug, Clone)]
pub struct FloorPlant {
    tick: u64,
    period_s: f64,
    applied_torque_nm: [f64; 3],
    step_flags: u32,
}

impl Vehicle for FloorPlant {
    fn state(&self) -> State {
        FloorPlant::state(self)
    }

    fn step_with_flags(&mut self, torque_nm: &Vector3<f64>, extra_flags: u32) {
        FloorPlant::step_with_flags(self, torque_nm, extra_flags);
    }
}

impl FloorPlant {
    /// At tick 0, with period `period_s`.
    #[must_use]
    pub fn new(period_s: f64) -> FloorPlant {
        FloorPlant {
            tick: 0,
            period_s,
            applied_torque_nm: [0.0; 3],
            step_flags: 0,
        }
    }

    /// `State(k)` before the protocol stamps it (as `Plant::state`).
    #[must_use]
    pub fn state(&self) -> State {
        State {
            header: Header {
                tick: self.tick,
                flags: self.step_flags,
                ..Header::default()
            },
            t_s: self.tick as f64 * self.period_s,
            q: [1.0, 0.0, 0.0, 0.0],
            omega_rad_s: [0.0; 3],
            applied_torque_nm: self.applied_torque_nm,
            disturbance_nm: [0.0; 3],
            true_q: [1.0, 0.0, 0.0, 0.0],
            true_omega_rad_s: [0.0; 3],
            ..State::default()
        }
    }

    /// One period "applied" (as `Plant::step_with_flags`, without the integration): the torque
    /// is kept (a non-finite component as 0, as the plant's saturation does), the tick advances.
    pub fn step_with_flags(&mut self, torque_nm: &Vector3<f64>, extra_flags: u32) {
        self.applied_torque_nm = [0, 1, 2].map(|i| {
            let c = torque_nm[i];
            if c.is_finite() {
                c
            } else {
                0.0
            }
        });
        self.tick += 1;
        self.step_flags = extra_flags;
    }
}

/// `Torque(k)` answering `state` without the law: zero torque, the State's attitude as the
/// desired one (so the error is the identity), the estimate's ζ̂ passed through. DEGRADED when
/// no warm estimate was offered, as the real controller flags it.
#[must_use]
pub fn echo_torque(state: &State, estimate: Option<&Estimate>) -> Torque {
    let warm = estimate.filter(|e| e.header.flags & flags::WARM != 0);
    Torque {
        header: Header {
            tick: state.header.tick,
            epoch: state.header.epoch,
            flags: if warm.is_some() { 0 } else { flags::DEGRADED },
            ..Header::default()
        },
        torque_nm: [0.0; 3],
        q_d: state.q,
        omega_d_rad_s: [0.0; 3],
        q_err: [1.0, 0.0, 0.0, 0.0],
        omega_e_rad_s: state.omega_rad_s,
        zeta_hat_nm: warm.map_or([0.0; 3], |e| e.zeta_hat_nm),
        estimate_tick: warm.map_or(u64::MAX, |e| e.header.tick),
        law: Law::Adrc.id(),
        ..Torque::default()
    }
}

/// `Estimate(k+1)` from `Torque(k)` without the ESO: warm, zero disturbance, ω̂_e = ω_e.
#[must_use]
pub fn echo_estimate(torque: &Torque) -> Estimate {
    Estimate {
        header: Header {
            tick: torque.header.tick + 1,
            epoch: torque.header.epoch,
            flags: flags::WARM,
            ..Header::default()
        },
        zeta_hat_nm: [0.0; 3],
        eta2: [0.0; 3],
        omega_e_hat_rad_s: torque.omega_e_rad_s,
        ..Estimate::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit(q: [f64; 4]) -> bool {
        (q.iter().map(|v| v * v).sum::<f64>() - 1.0).abs() < 1e-12
    }

    #[test]
    fn the_floor_plant_keeps_its_samples_valid_and_counts_ticks() {
        let mut p = FloorPlant::new(1e-3);
        let s = p.state();
        assert_eq!((s.header.tick, s.t_s), (0, 0.0));
        assert!(s.is_finite() && unit(s.q));
        p.step_with_flags(&Vector3::new(1e-3, f64::NAN, -2e-3), flags::TORQUE_HELD);
        let s = p.state();
        assert_eq!(s.header.tick, 1);
        assert!((s.t_s - 1e-3).abs() < 1e-15);
        assert_eq!(s.applied_torque_nm, [1e-3, 0.0, -2e-3]);
        assert_eq!(s.header.flags, flags::TORQUE_HELD);
        assert!(s.is_finite());
    }

    #[test]
    fn echoes_answer_the_tick_and_epoch_they_were_given() {
        let mut s = FloorPlant::new(1e-3).state();
        s.header.tick = 41;
        s.header.epoch = 7;
        let t = echo_torque(&s, None);
        assert_eq!((t.header.tick, t.header.epoch), (41, 7));
        assert_eq!(t.header.flags, flags::DEGRADED);
        assert!(t.is_finite() && unit(t.q_err) && unit(t.q_d));
        let e = echo_estimate(&t);
        assert_eq!((e.header.tick, e.header.epoch), (42, 7));
        assert_eq!(e.header.flags, flags::WARM);
        assert!(e.is_finite());
        let t = echo_torque(&s, Some(&e));
        assert_eq!(t.header.flags, 0);
        assert_eq!(t.estimate_tick, 42);
    }
}
