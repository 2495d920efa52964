//! `plant`: the simulated vehicle as a process, and the loop's clock.
//!
//! Per tick k: publish `State(k)`, wait for `Torque(k)` (realtime: until the deadline inside the
//! tick, then hold, then failsafe; lockstep: until it comes), integrate one period, repeat.

use std::process::ExitCode;

use adrc_common::config::Mode;
use adrc_common::flags;
use adrc_common::sample::{State, Torque};
use adrc_ipc::channel::Inbox;
use adrc_ipc::clock::{monotonic_ns, sleep_then_spin_until_ns};
use adrc_ipc::service::{role_names, Progress, Stream};
use adrc_ipc::shell::{exit_code, warn_all, CommonArgs};
use adrc_ipc::{sched, LoopNode, Role};
use adrc_plant::actuation::TorqueHold;
use adrc_plant::schedule::Schedule;
use adrc_plant::Plant;
use anyhow::{bail, Result};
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
    let lockstep = rt.mode == Mode::Lockstep;

    // The epoch is this run's start time: a restarted plant always has a larger one.
    let epoch = monotonic_ns();
    let startup_deadline = epoch + (rt.startup_timeout_s * 1e9) as u64;
    let missing = states.wait_for_subscribers(STATE_SUBSCRIBERS, startup_deadline, || {
        node.termination_requested()
    });
    let Some(missing) = missing else {
        return Ok(());
    };
    if !missing.is_empty() {
        let missing = role_names(&missing);
        if lockstep {
            bail!(
                "lockstep needs the controller and the monitor; no State subscriber of the \
                 {missing} connected within {} s",
                rt.startup_timeout_s
            );
        }
        eprintln!("plant: warning: starting without the {missing} subscribed to State");
    }

    let period_ns = (config.scenario.period_s * 1e9).round() as u64;
    let deadline_ns = (rt.deadline_fraction * period_ns as f64) as u64;
    let margin_ns = rt.spin_margin_us * 1000;
    let window = rt.monitor_buffer_ticks.saturating_sub(64).max(1);
    let last_tick = config.scenario.horizon_ticks();
    let wait = rt.plant.wait;
    let budget_ns = rt.plant.spin_budget_us * 1000;
    let mut hold = TorqueHold::new(rt.hold_ticks);
    let mut rejected: u64 = 0;
    let mut prev_latency_ns = 0;
    let mut monitor_tick: Option<u64> = None;
    let t0_ns = monotonic_ns() + period_ns;
    let mut schedule = Schedule::new(t0_ns, period_ns, rt.catch_up_ticks);
    // Before tick 0, with its time on both clocks: the launcher times its faults from the
    // wall-clock one (a shell has no CLOCK_MONOTONIC), and a user reading the log sees when
    // the run began.
    let wall_ns = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64);
    let t0_wall_ns = wall_ns + t0_ns.saturating_sub(monotonic_ns());
    eprintln!(
        "plant: epoch {epoch}: ticks 0..={last_tick}, period {} s ({}), tick 0 at \
         monotonic {t0_ns} ns, realtime {t0_wall_ns} ns",
        config.scenario.period_s,
        if lockstep { "lockstep" } else { "realtime" }
    );

    for k in 0..=last_tick {
        if node.termination_requested() {
            eprintln!("plant: stopping at tick {k} on request");
            return Ok(());
        }
        let mut lateness_ns = 0;
        let mut slipped = false;
        if lockstep {
            // Flow control: never run further ahead of the monitor than its queues hold.
            while k > window && monitor_tick.is_none_or(|m| k - m > window) {
                if node.termination_requested() {
                    return Ok(());
                }
                progress.recv_until(wait, budget_ns, monotonic_ns() + SLICE_NS, |p| {
                    (p.epoch == epoch).then(|| monitor_tick = Some(p.tick))
                })?;
            }
            progress.drain(|p| {
                if p.epoch == epoch {
                    monitor_tick = Some(p.tick);
                }
            })?;
        } else {
            let slot = schedule.slot(k, monotonic_ns());
            lateness_ns = sleep_then_spin_until_ns(slot.due_ns, margin_ns) - slot.due_ns;
            if let Some(behind_ns) = slot.slipped_ns {
                slipped = true;
                lateness_ns += behind_ns;
                eprintln!(
                    "plant: warning: tick {k} was {:.1} ms behind schedule (more than \
                     catch_up_ticks = {}); started it now and kept the period from here \
                     (slip {} of this run)",
                    behind_ns as f64 * 1e-6,
                    rt.catch_up_ticks,
                    schedule.slips()
                );
            }
        }

        let mut state = plant.state();
        state.header.epoch = epoch;
        state.header.rejected_samples = rejected as u32;
        state.prev_loop_latency_ns = prev_latency_ns;
        state.tick_lateness_ns = lateness_ns;
        if slipped {
            state.header.flags |= flags::SCHEDULE_SLIPPED;
        }
        if k == last_tick {
            state.header.flags |= flags::END_OF_RUN;
        }
        state.header.publish_ns = monotonic_ns();
        states.send(&state)?;
        if k == last_tick {
            break;
        }

        let fresh = if lockstep {
            loop {
                if let Some(t) = next_torque(
                    &torques,
                    wait,
                    budget_ns,
                    monotonic_ns() + SLICE_NS,
                    epoch,
                    k,
                    &mut rejected,
                )? {
                    break Some(t);
                }
                if node.termination_requested() {
                    return Ok(());
                }
            }
        } else {
            // The controller's budget runs from the State's publication, not from the scheduled
            // tick: when the plant itself wakes late (the VM's timer, ms at worst here) the
            // answer can still make it; the lateness is recorded on its own.
            next_torque(
                &torques,
                wait,
                budget_ns,
                state.header.publish_ns + deadline_ns,
                epoch,
                k,
                &mut rejected,
            )?
        };
        let received_ns = monotonic_ns();
        prev_latency_ns = fresh.map_or(0, |_| received_ns - state.header.publish_ns);
        let act = hold.next(fresh.map(|t| t.torque()));
        plant.step_with_flags(&act.torque_nm, act.flags);
    }
    Ok(())
}

/// Waits until `deadline_ns` for `Torque(k)` of this epoch; everything else that arrives is
/// rejected and counted (NaN/Inf, another epoch, an answer to an earlier tick).
fn next_torque(
    torques: &Inbox<Torque>,
    wait: adrc_common::config::WaitStrategy,
    budget_ns: u64,
    deadline_ns: u64,
    epoch: u64,
    k: u64,
    rejected: &mut u64,
) -> Result<Option<Torque>> {
    Ok(torques.recv_until(wait, budget_ns, deadline_ns, |t| {
        if t.is_finite() && t.header.epoch == epoch && t.header.tick == k {
            Some(t)
        } else {
            *rejected += 1;
            None
        }
    })?)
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
