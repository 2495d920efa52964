//! `controller`: law (16) (or (17)) as a process: `State(k)` + newest `Estimate` → `Torque(k)`.

use std::process::ExitCode;

use adrc_common::config::{Law, Mode};
use adrc_common::gate::{TickGate, Verdict};
use adrc_common::sample::{Estimate, State, Torque};
use adrc_controller::node::RecentEstimates;
use adrc_controller::Controller;
use adrc_ipc::channel::idle_aware;
use adrc_ipc::clock::monotonic_ns;
use adrc_ipc::service::{role_names, Stream};
use adrc_ipc::shell::{exit_code, warn_all, CommonArgs};
use adrc_ipc::{sched, LoopNode, Role};
use anyhow::{bail, Result};
use clap::{Parser, ValueEnum};

/// Waits are cut into slices this long so that SIGINT/SIGTERM is noticed while idle.
const SLICE_NS: u64 = 50_000_000;
/// Peers that subscribe to Torque: the plant, the observer and the monitor.
const TORQUE_SUBSCRIBERS: &[Role] = &[Role::Plant, Role::Observer, Role::Monitor];
/// Recent estimates kept to pick the newest one with tick ≤ k.
const ESTIMATES_KEPT: usize = 8;

fn main() -> ExitCode {
    exit_code("controller", run(&Args::parse()))
}

fn run(args: &Args) -> Result<()> {
    let Some(config) = args.common.config_to_run("controller")? else {
        return Ok(());
    };
    let rt = &config.runtime;
    let law = match args.law {
        Some(LawArg::Adrc) => Law::Adrc,
        Some(LawArg::QuaternionPd) => Law::QuaternionPd,
        None => config.controller.law,
    };
    warn_all("controller", &sched::apply(&rt.controller));
    let node = LoopNode::new(&args.common.prefix, Role::Controller, &config)?;
    let listen = rt.controller.wait.needs_notification();
    // Newest state only: a controller that fell behind answers the current tick, not old ones.
    let states = node.inbox::<State>(Stream::State, 1, listen)?;
    let estimates = node.inbox::<Estimate>(Stream::Estimate, ESTIMATES_KEPT, listen)?;
    let notify = rt.plant.wait.needs_notification() || rt.observer.wait.needs_notification();
    let torques = node.outbox::<Torque>(Stream::Torque, notify)?;
    let mut controller = Controller::new(&config, law)?;
    let lockstep = rt.mode == Mode::Lockstep;
    let (wait, budget_ns) = (rt.controller.wait, rt.controller.spin_budget_us * 1000);

    let mut state_gate = TickGate::new();
    let mut recent = RecentEstimates::new(ESTIMATES_KEPT);

    let mut last_input_ns = monotonic_ns();
    while !node.termination_requested() {
        // Spinning while the plant is gone would burn a core for nothing: back off when idle.
        let strategy = idle_aware(wait, last_input_ns);
        let deadline = monotonic_ns() + SLICE_NS;
        let Some(state) = states.recv_until(strategy, budget_ns, deadline, Some)? else {
            continue;
        };
        let received_ns = monotonic_ns();
        last_input_ns = received_ns;
        if let Verdict::Reject(_) =
            state_gate.admit(state.header.epoch, state.header.tick, state.is_finite())
        {
            continue;
        }
        let (epoch, k) = (state.header.epoch, state.header.tick);
        if lockstep && law == Law::Adrc && k == 0 {
            // Torque samples are not kept for late joiners: an observer that subscribes after
            // Torque(0) would never produce Estimate(1) and lockstep would stall. Start the
            // epoch only once plant, observer and monitor all listen.
            let deadline = monotonic_ns() + (rt.startup_timeout_s * 1e9) as u64;
            let missing = torques.wait_for_subscribers(TORQUE_SUBSCRIBERS, deadline, || {
                node.termination_requested()
            });
            let Some(missing) = missing else {
                return Ok(());
            };
            if !missing.is_empty() {
                bail!(
                    "lockstep needs plant, observer and monitor on Torque; no subscriber of the \
                     {} connected within {} s",
                    role_names(&missing),
                    rt.startup_timeout_s
                );
            }
        }
        estimates.drain(|e| recent.keep(e, epoch))?;
        if lockstep && law == Law::Adrc && k > 0 {
            // Lockstep: Estimate(k) is part of tick k; wait for it (the observer computes it
            // from Torque(k−1) while the plant integrates).
            while !recent.has(epoch, k) {
                if node.termination_requested() {
                    return Ok(());
                }
                if let Some(e) =
                    estimates.recv_until(wait, budget_ns, monotonic_ns() + SLICE_NS, Some)?
                {
                    recent.keep(e, epoch);
                }
            }
        }
        // The controller's own time starts once its inputs are complete (not while it waited).
        let compute_start_ns = monotonic_ns();
        let estimate = recent.newest_for(epoch, k);
        let mut torque = controller.on_state(&state, estimate);
        torque.state_publish_ns = state.header.publish_ns;
        torque.state_receive_ns = received_ns;
        let rejected = state_gate.rejected().total() + recent.rejected();
        torque.header.rejected_samples = rejected as u32;
        torque.header.publish_ns = monotonic_ns();
        torque.compute_ns = torque.header.publish_ns - compute_start_ns;
        torques.send(&torque)?;
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Command line.

#[derive(Debug, Clone, Copy, ValueEnum)]
enum LawArg {
    /// The bounded ADRC law (16) with the ESO feedforward.
    Adrc,
    /// The comparison law (17).
    QuaternionPd,
}

/// The controller process: computes the reference (18), the errors (6) and the bounded torque
/// of law (16) (or law (17)) for every State the plant publishes.
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    #[command(flatten)]
    common: CommonArgs,
    /// Control law (default: `controller.law` of the config).
    #[arg(long, value_enum)]
    law: Option<LawArg>,
}
