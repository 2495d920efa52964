//! The plant process's loop: the I/O and the waiting around a [`Vehicle`].
//!
//! Per tick k: publish `State(k)`, wait for `Torque(k)` (realtime: until the deadline inside the
//! tick, then hold, then failsafe; lockstep: until it comes), step one period, repeat. The
//! decisions are [`crate::protocol`]'s. The `plant` binary runs it with the dynamics (8)
//! ([`crate::Plant`]); the benchmark's loop-shaped floor runs the very same loop with a vehicle
//! that only copies fields, so that the two differ by the computation alone.

use std::time::SystemTime;

use adrc_common::config::{Config, WaitStrategy};
use adrc_common::sample::{State, Torque};
use adrc_ipc::clock::{monotonic_ns, sleep_then_spin_until_ns};
use adrc_ipc::pace::{sleep_then_spin_adaptive, Margin};
use adrc_ipc::service::{Progress, Stream};
use adrc_ipc::shell::warn_all;
use adrc_ipc::{sched, LoopNode, Role};
use anyhow::Result;
use nalgebra::Vector3;

use crate::protocol::{TickProtocol, TickTiming};
use crate::schedule::Schedule;
use crate::Plant;

/// Lockstep waits are cut into slices this long so that SIGINT/SIGTERM is noticed.
const SLICE_NS: u64 = 50_000_000;
/// The roles that subscribe to State, whose subscriptions the plant waits for before tick 0.
pub const STATE_SUBSCRIBERS: &[Role] = &[Role::Controller, Role::Monitor];

/// What the loop steps: the vehicle's state and its response to a torque.
pub trait Vehicle {
    /// `State(k)` before the protocol stamps it.
    fn state(&self) -> State;
    /// One period under `torque_nm`, with `extra_flags` for the next State.
    fn step_with_flags(&mut self, torque_nm: &Vector3<f64>, extra_flags: u32);
}

impl Vehicle for Plant {
    fn state(&self) -> State {
        Plant::state(self)
    }

    fn step_with_flags(&mut self, torque_nm: &Vector3<f64>, extra_flags: u32) {
        Plant::step_with_flags(self, torque_nm, extra_flags);
    }
}

/// Runs the plant's loop on `prefix` with `config` until the horizon ends or a termination
/// request.
pub fn run(prefix: &str, config: &Config, mut vehicle: impl Vehicle) -> Result<()> {
    let name = "plant";
    let rt = &config.runtime;
    warn_all(name, &sched::apply(&rt.plant));
    let node = LoopNode::new(prefix, Role::Plant, config)?;
    let states = node.outbox::<State>(Stream::State, rt.controller.wait.needs_notification())?;
    let torques = node.inbox::<Torque>(Stream::Torque, 8, rt.plant.wait.needs_notification())?;
    let progress = node.inbox::<Progress>(Stream::Progress, 1, false)?;

    // The epoch is this run's start time: a restarted plant always has a larger one.
    let mut protocol = TickProtocol::new(monotonic_ns(), config);
    warn_all(name, &sched::enter_loop(&rt.plant));
    let stop = || node.termination_requested();
    let Some(missing) =
        states.wait_for_subscribers(STATE_SUBSCRIBERS, protocol.startup_deadline_ns(), stop)
    else {
        return Ok(());
    };
    if let Some(warning) = protocol.without_subscribers(&missing)? {
        eprintln!("{name}: warning: {warning}");
    }

    let (wait, budget_ns) = (rt.plant.wait, rt.plant.spin_budget_us * 1000);
    let t0_ns = monotonic_ns() + protocol.period_ns();
    let mut schedule = Schedule::new(t0_ns, protocol.period_ns(), rt.catch_up_ticks);
    // `scheduled`: the margin before each tick adapts to this machine's wake-ups instead of
    // the fixed `spin_margin_us`.
    let mut margin =
        (rt.plant.wait == WaitStrategy::Scheduled).then(|| Margin::new(protocol.period_ns()));
    // Tick 0 on both clocks: the launcher times its faults from the wall-clock one (a shell
    // has no CLOCK_MONOTONIC), and a user reading the log sees when the run began.
    let banner = protocol.banner(t0_ns, SystemTime::now(), monotonic_ns());
    eprintln!("{name}: {banner}");

    loop {
        if stop() {
            eprintln!("{name}: stopping at tick {} on request", protocol.tick());
            return Ok(());
        }
        let timing = if protocol.lockstep() {
            // Flow control: never run further ahead of the monitor than its queues hold.
            while protocol.must_wait_for_monitor() {
                if stop() {
                    return Ok(());
                }
                progress.recv_until(wait, budget_ns, monotonic_ns() + SLICE_NS, |p| {
                    protocol.on_progress(p).then_some(())
                })?;
            }
            progress.drain(|p| _ = protocol.on_progress(p))?;
            TickTiming::default()
        } else {
            let k = protocol.tick();
            let slot = schedule.slot(k, monotonic_ns());
            let woke_ns = match margin.as_mut() {
                Some(margin) => sleep_then_spin_adaptive(slot.due_ns, margin),
                None => sleep_then_spin_until_ns(slot.due_ns, rt.spin_margin_us * 1000),
            };
            if let Some(behind_ns) = slot.slipped_ns {
                eprintln!("{name}: warning: {}", schedule.slip_warning(k, behind_ns));
            }
            TickTiming::realtime(slot, woke_ns)
        };

        let mut state = protocol.stamp(vehicle.state(), timing);
        state.header.publish_ns = monotonic_ns();
        states.send(&state)?;
        if protocol.is_last_tick() {
            if let Some(margin) = margin {
                eprintln!("{name}: {}", margin.report("the tick was due"));
            }
            let (serving, served) = protocol.serving();
            if served.ticks[1] > 0 || served.failovers > 0 {
                eprintln!(
                    "{name}: torque from controller a for {} ticks, b for {}; {} failover(s), \
                     controller {} serving at the end",
                    served.ticks[0],
                    served.ticks[1],
                    served.failovers,
                    serving.letter()
                );
            }
            return Ok(());
        }

        // Realtime: one wait until the deadline; lockstep: slices until the torque comes (or,
        // with a standby, until the failover is due).
        let fresh = loop {
            let until_ns =
                protocol.torque_deadline_ns(state.header.publish_ns, || monotonic_ns() + SLICE_NS);
            let received = torques.recv_until(wait, budget_ns, until_ns, |t| {
                protocol.admit(t, monotonic_ns())
            })?;
            match received.or_else(|| protocol.give_up(monotonic_ns())) {
                None if protocol.lockstep() && stop() => return Ok(()),
                // A controller restarted meanwhile gets State(k) from the history now.
                None if protocol.lockstep() => states.update_connections()?,
                fresh => break fresh,
            }
        };
        let act = protocol.after_wait(fresh, state.header.publish_ns, monotonic_ns());
        vehicle.step_with_flags(&act.torque_nm, act.flags);
        // A restarted peer's ports are connected here, between ticks, not inside the next
        // tick's send or wait.
        states.update_connections()?;
        torques.update_connections()?;
    }
}
