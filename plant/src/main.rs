//! `plant`: the simulated vehicle as a process, and the loop's clock.
//!
//! Per tick k: publish `State(k)`, wait for `Torque(k)` (realtime: until the deadline inside the
//! tick, then hold, then failsafe; lockstep: until it comes), integrate one period, repeat.
//! The decisions are [`adrc_plant::protocol`]'s; this shell does the I/O and the waiting.

use std::process::ExitCode;
use std::time::SystemTime;

use adrc_common::config::WaitStrategy;
use adrc_common::sample::{State, Torque};
use adrc_ipc::clock::{monotonic_ns, sleep_then_spin_until_ns};
use adrc_ipc::pace::{sleep_then_spin_adaptive, Margin};
use adrc_ipc::service::{Progress, Stream};
use adrc_ipc::shell::{exit_code, warn_all, CommonArgs};
use adrc_ipc::{sched, LoopNode, Role};
use adrc_plant::protocol::{TickProtocol, TickTiming};
use adrc_plant::schedule::Schedule;
use adrc_plant::Plant;
use anyhow::Result;
use clap::Parser;

/// Lockstep waits are cut into slices this long so that SIGINT/SIGTERM is noticed.
const SLICE_NS: u64 = 50_000_000;
/// The roles that subscribe to State, whose subscriptions the plant waits for before tick 0.
const STATE_SUBSCRIBERS: &[Role] = &[Role::Controller, Role::Monitor];

fn main() -> ExitCode {
    exit_code("plant", run(&Args::parse()))
}

fn run(args: &Args) -> Result<()> {
    let Some(config) = args.common.config_to_run("plant")? else {
        return Ok(());
    };
    let rt = &config.runtime;
    warn_all("plant", &sched::apply(&rt.plant));
    let node = LoopNode::new(&args.common.prefix, Role::Plant, &config)?;
    let states = node.outbox::<State>(Stream::State, rt.controller.wait.needs_notification())?;
    let torques = node.inbox::<Torque>(Stream::Torque, 8, rt.plant.wait.needs_notification())?;
    let progress = node.inbox::<Progress>(Stream::Progress, 1, false)?;
    let mut plant = Plant::new(&config)?;

    // The epoch is this run's start time: a restarted plant always has a larger one.
    let mut protocol = TickProtocol::new(monotonic_ns(), &config);
    let stop = || node.termination_requested();
    let Some(missing) =
        states.wait_for_subscribers(STATE_SUBSCRIBERS, protocol.startup_deadline_ns(), stop)
    else {
        return Ok(());
    };
    if let Some(warning) = protocol.without_subscribers(&missing)? {
        eprintln!("plant: warning: {warning}");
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
    eprintln!("plant: {banner}");

    loop {
        if stop() {
            eprintln!("plant: stopping at tick {} on request", protocol.tick());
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
                eprintln!("plant: warning: {}", schedule.slip_warning(k, behind_ns));
            }
            TickTiming::realtime(slot, woke_ns)
        };

        let mut state = protocol.stamp(plant.state(), timing);
        state.header.publish_ns = monotonic_ns();
        states.send(&state)?;
        if protocol.is_last_tick() {
            if let Some(margin) = margin {
                eprintln!(
                    "plant: scheduled wait: margin {:.1} µs at the end, {} wake-up(s) after the \
                     tick was due",
                    margin.ns() as f64 * 1e-3,
                    margin.late_wakeups()
                );
            }
            return Ok(());
        }

        // Realtime: one wait until the deadline; lockstep: slices until the torque comes.
        let fresh = loop {
            let until_ns =
                protocol.torque_deadline_ns(state.header.publish_ns, || monotonic_ns() + SLICE_NS);
            match torques.recv_until(wait, budget_ns, until_ns, |t| protocol.admit(t))? {
                None if protocol.lockstep() && stop() => return Ok(()),
                None if protocol.lockstep() => {}
                fresh => break fresh,
            }
        };
        let act = protocol.after_wait(fresh, state.header.publish_ns, monotonic_ns());
        plant.step_with_flags(&act.torque_nm, act.flags);
    }
}

// ---------------------------------------------------------------------------------------------
// Command line.

/// The plant process: integrates the vehicle's attitude dynamics (8) under the commanded torque,
/// saturated at the actuator limits, and paces the loop (realtime) or steps it (lockstep).
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    #[command(flatten)]
    common: CommonArgs,
}
