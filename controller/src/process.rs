//! The controller process's loop: the I/O and the waiting around a law.
//!
//! Per State: admit it ([`crate::protocol`] decides), take the newest estimates (in lockstep
//! wait for Estimate(k)), answer with `Torque(k)`. The `controller` binary runs it with
//! [`crate::Controller::on_state`] (law (16) or (17)); the benchmark's loop-shaped floor runs
//! the very same loop with an answer that only copies fields.

use adrc_common::config::{Config, Law, Mode};
use adrc_common::replica::Replica;
use adrc_common::sample::{Estimate, State, Torque};
use adrc_ipc::clock::monotonic_ns;
use adrc_ipc::pace::{prepare_wait, Pacer};
use adrc_ipc::service::Stream;
use adrc_ipc::shell::{warn_all, Corruption};
use adrc_ipc::{sched, LoopNode, Role};
use anyhow::Result;

use crate::protocol::{Decision, TickProtocol, ESTIMATES_KEPT, TORQUE_SUBSCRIBERS};

/// Waits are cut into slices this long so that SIGINT/SIGTERM is noticed while idle.
const SLICE_NS: u64 = 50_000_000;

/// Runs replica `replica` of the controller's loop on `prefix` with `config` until a
/// termination request, answering each admitted State (and the serving observer's estimate,
/// if any) with `answer`, for `law` (which decides whether lockstep waits for the estimate).
pub fn run(
    prefix: &str,
    config: &Config,
    law: Law,
    replica: Replica,
    mut answer: impl FnMut(&State, Option<&Estimate>) -> Torque,
) -> Result<()> {
    let rt = &config.runtime;
    // Replica b may have a CPU of its own (`standby_core`).
    let scheduling = rt.controller.for_replica(replica);
    warn_all("controller", &sched::apply(&scheduling));
    let node = LoopNode::replica(prefix, Role::Controller, replica, config)?;
    let listen = rt.controller.wait.needs_notification();
    // Newest state only: a controller that fell behind answers the current tick, not old ones.
    // Lockstep: a restarted controller answers the State the plant waits on and uses the
    // Estimate for it, both published before it came (their publishers' history, delivered
    // while they wait). Realtime: never an old sample.
    let history = usize::from(rt.mode == Mode::Lockstep);
    let states = node.inbox_with_history::<State>(Stream::State, 1, history, listen)?;
    let estimates =
        node.inbox_with_history::<Estimate>(Stream::Estimate, ESTIMATES_KEPT, history, listen)?;
    let notify = rt.plant.wait.needs_notification() || rt.observer.wait.needs_notification();
    let torques = node.outbox::<Torque>(Stream::Torque, notify)?;
    let mut protocol = TickProtocol::new(config, law).with_replica(replica);
    let (wait, budget_ns) = (rt.controller.wait, rt.controller.spin_budget_us * 1000);
    let stop = || node.termination_requested();
    let mut pacer = Pacer::for_process(config, &rt.controller);

    warn_all("controller", &sched::enter_loop(&scheduling));
    let corruption = Corruption::on_sigusr1()?;
    let mut last_input_ns = monotonic_ns();
    while !stop() {
        // Spinning while the plant is gone would burn a core for nothing: back off when idle.
        let strategy = prepare_wait(wait, last_input_ns, pacer.as_mut());
        let deadline = monotonic_ns() + SLICE_NS;
        let Some(state) = states.recv_until(strategy, budget_ns, deadline, Some)? else {
            continue;
        };
        last_input_ns = monotonic_ns();
        let mut decision = protocol.on_state(state, last_input_ns);
        if let (false, Some(pacer)) = (matches!(decision, Decision::Reject(_)), pacer.as_mut()) {
            let h = &state.header;
            pacer.arrived(h.epoch, h.tick, h.publish_ns, last_input_ns);
        }
        if decision == Decision::WaitForSubscribers {
            let deadline = protocol.subscriber_deadline_ns(monotonic_ns());
            match torques.wait_for_subscribers(TORQUE_SUBSCRIBERS, deadline, stop) {
                Some(missing) => decision = protocol.on_subscribers(&missing)?,
                None => return Ok(()),
            }
        }
        if decision == Decision::TakeEstimates {
            estimates.drain(|e| _ = protocol.on_estimate(e))?;
            decision = protocol.estimates_taken();
        }
        while let Decision::WaitForEstimate(_) = decision {
            if stop() {
                return Ok(());
            }
            let now_ns = monotonic_ns();
            let until_ns = protocol.estimate_wait_until_ns(now_ns, now_ns + SLICE_NS);
            let next = estimates
                .recv_until(wait, budget_ns, until_ns, |e| Some(protocol.on_estimate(e)))?;
            // A restarted observer gets the Torque it must integrate from this history.
            torques.update_connections()?;
            decision = match next {
                Some(d) => d,
                None => protocol.estimate_wait_timed_out(monotonic_ns()),
            };
        }
        let compute_start_ns = monotonic_ns();
        // Nothing to answer: the State was rejected (and counted).
        let Some((state, estimate)) = protocol.inputs() else {
            continue;
        };
        let mut torque = answer(state, estimate);
        if corruption.active() {
            torque.torque_nm = [f64::NAN; 3];
        }
        torques.send(&protocol.stamp(torque, compute_start_ns, monotonic_ns()))?;
        // Between ticks: a restarted peer's ports are connected now, not in the next tick.
        torques.update_connections()?;
        states.update_connections()?;
        estimates.update_connections()?;
    }
    if let Some(pacer) = &pacer {
        eprintln!("controller: {}", pacer.report());
    }
    let (serving, served) = protocol.serving_observer();
    if served.ticks[1] > 0 || served.failovers > 0 {
        eprintln!(
            "controller: estimates from observer a for {} ticks, b for {}; {} failover(s), \
             observer {} serving at the end",
            served.ticks[0],
            served.ticks[1],
            served.failovers,
            serving.letter()
        );
    }
    Ok(())
}
