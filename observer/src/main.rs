//! `observer`: the ESO (13) as a process: `Torque(k)` → `Estimate(k+1)`, off the critical path.

use std::process::ExitCode;

use adrc_common::config::WaitStrategy;
use adrc_common::gate::{TickGate, Verdict};
use adrc_common::sample::{Estimate, Torque};
use adrc_ipc::channel::idle_aware;
use adrc_ipc::clock::monotonic_ns;
use adrc_ipc::pace::Pacer;
use adrc_ipc::service::Stream;
use adrc_ipc::shell::{exit_code, warn_all, CommonArgs};
use adrc_ipc::{sched, LoopNode, Role};
use adrc_observer::Observer;
use anyhow::Result;
use clap::Parser;

/// Waits are cut into slices this long so that SIGINT/SIGTERM is noticed while idle.
const SLICE_NS: u64 = 50_000_000;
/// Torques queued at least: the ESO integrates every tick, so it reads them all, in order.
const MIN_TORQUE_QUEUE: usize = 64;

fn main() -> ExitCode {
    exit_code("observer", run(&Args::parse()))
}

fn run(args: &Args) -> Result<()> {
    let Some(config) = args.common.config_to_run("observer")? else {
        return Ok(());
    };
    let rt = &config.runtime;
    warn_all("observer", &sched::apply(&rt.observer));
    let node = LoopNode::new(&args.common.prefix, Role::Observer, &config)?;
    // Deeper than a hold and than the plant's catch-up (up to `catch_up_ticks` ticks back to
    // back after a short stall): an overflow here would throw the ESO's estimate away (it
    // re-initialises on a gap).
    let torque_queue = MIN_TORQUE_QUEUE
        .max(2 * rt.hold_ticks as usize)
        .max(2 * rt.catch_up_ticks as usize);
    let torques = node.inbox::<Torque>(
        Stream::Torque,
        torque_queue,
        rt.observer.wait.needs_notification(),
    )?;
    let estimates =
        node.outbox::<Estimate>(Stream::Estimate, rt.controller.wait.needs_notification())?;
    let mut observer = Observer::new(&config)?;
    let (wait, budget_ns) = (rt.observer.wait, rt.observer.spin_budget_us * 1000);
    let mut gate = TickGate::new();
    let mut pacer = Pacer::for_process(&config, &rt.observer);

    let mut last_input_ns = monotonic_ns();
    while !node.termination_requested() {
        // Spinning while the plant is gone would burn a core for nothing: back off when idle.
        let strategy = idle_aware(wait, last_input_ns);
        if let (WaitStrategy::Scheduled, Some(pacer)) = (strategy, pacer.as_mut()) {
            pacer.sleep();
        }
        let deadline = monotonic_ns() + SLICE_NS;
        let Some(torque) = torques.recv_until(strategy, budget_ns, deadline, Some)? else {
            continue;
        };
        let received_ns = monotonic_ns();
        last_input_ns = received_ns;
        // A new epoch needs nothing special here: `on_torque` re-initialises the ESO on any
        // epoch change or gap.
        if let Verdict::Reject(_) =
            gate.admit(torque.header.epoch, torque.header.tick, torque.is_finite())
        {
            continue;
        }
        if let Some(pacer) = pacer.as_mut() {
            let h = &torque.header;
            pacer.arrived(h.epoch, h.tick, h.publish_ns, received_ns);
        }
        let mut estimate = observer.on_torque(&torque);
        estimate.header.rejected_samples = gate.rejected().total() as u32;
        estimate.header.publish_ns = monotonic_ns();
        estimate.compute_ns = estimate.header.publish_ns - received_ns;
        estimates.send(&estimate)?;
    }
    if let Some(pacer) = &pacer {
        eprintln!("observer: {}", pacer.report());
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Command line.

/// The observer process: the extended state observer (13) estimating the total disturbance ζ
/// from each Torque (which carries ω_e and Γ), publishing the estimate for the next tick.
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    #[command(flatten)]
    common: CommonArgs,
}
