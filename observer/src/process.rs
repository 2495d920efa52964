//! The observer process's loop: the I/O and the waiting around an estimator.
//!
//! Per Torque(k): admit it (a tick gate: finite, of this epoch, in order), estimate,
//! publish `Estimate(k+1)`. The `observer` binary runs it with [`crate::Observer::on_torque`]
//! (the ESO (13)); the benchmark's loop-shaped floor runs the very same loop with an estimator
//! that only copies fields.

use adrc_common::config::{Config, Mode, WaitStrategy};
use adrc_common::gate::{Rejection, TickGate, Verdict};
use adrc_common::replica::{Replica, ServedCopy, LOCKSTEP_FAILOVER_NS};
use adrc_common::sample::{Estimate, Torque};
use adrc_ipc::clock::monotonic_ns;
use adrc_ipc::pace::{prepare_wait, Pacer};
use adrc_ipc::service::Stream;
use adrc_ipc::shell::{warn_all, Corruption};
use adrc_ipc::{sched, LoopNode, Role};
use anyhow::Result;

/// Waits are cut into slices this long so that SIGINT/SIGTERM is noticed while idle.
const SLICE_NS: u64 = 50_000_000;
/// Torques queued at least: the ESO integrates every tick, so it reads them all, in order.
const MIN_TORQUE_QUEUE: usize = 64;

/// Runs replica `replica` of the observer's loop on `prefix` with `config` until a
/// termination request, turning each admitted Torque into the Estimate `estimate` makes of it.
pub fn run(
    prefix: &str,
    config: &Config,
    replica: Replica,
    mut estimate: impl FnMut(&Torque) -> Estimate,
) -> Result<()> {
    let rt = &config.runtime;
    // Replica b may have a CPU of its own (`standby_core`).
    let scheduling = rt.observer.for_replica(replica);
    warn_all("observer", &sched::apply(&scheduling));
    let node = LoopNode::replica(prefix, Role::Observer, replica, config)?;
    // Deeper than a hold and than the plant's catch-up (up to `catch_up_ticks` ticks back to
    // back after a short stall): an overflow here would throw the ESO's estimate away (it
    // re-initialises on a gap).
    let torque_queue = MIN_TORQUE_QUEUE
        .max(2 * rt.hold_ticks as usize)
        .max(2 * rt.catch_up_ticks as usize);
    // Lockstep: a restarted observer integrates the Torque the controller waits on, published
    // before it came (history, as the controller's State inbox). Realtime: none.
    let history = usize::from(rt.mode == Mode::Lockstep);
    let torques = node.inbox_with_history::<Torque>(
        Stream::Torque,
        torque_queue,
        history,
        rt.observer.wait.needs_notification(),
    )?;
    let estimates =
        node.outbox::<Estimate>(Stream::Estimate, rt.controller.wait.needs_notification())?;
    let (wait, budget_ns) = (rt.observer.wait, rt.observer.spin_budget_us * 1000);
    let mut gate = TickGate::new();
    let mut served = ServedCopy::default();
    let mut paced: Option<(u64, u64)> = None;
    let lockstep = config.runtime.mode == Mode::Lockstep;
    // The plant's torque deadline (plant::protocol), computed the same way.
    let period_ns = (config.scenario.period_s * 1e9).round() as u64;
    let deadline_ns = (config.runtime.deadline_fraction * period_ns as f64) as u64;
    let mut pacer = Pacer::for_process(config, &rt.observer);

    warn_all("observer", &sched::enter_loop(&scheduling));
    let corruption = Corruption::on_sigusr1()?;
    let mut last_input_ns = monotonic_ns();
    while !node.termination_requested() {
        // Spinning while the plant is gone would burn a core for nothing: back off when idle.
        // A held copy waits for the serving controller's, due within microseconds: poll for
        // it rather than sleep until the next tick's input.
        let strategy = if served.due_ns().is_some() {
            WaitStrategy::Yield
        } else {
            prepare_wait(wait, last_input_ns, pacer.as_mut())
        };
        let now_ns = monotonic_ns();
        let deadline = served
            .due_ns()
            .map_or(now_ns + SLICE_NS, |d| d.min(now_ns + SLICE_NS));
        let received = torques.recv_until(strategy, budget_ns, deadline, Some)?;
        let received_ns = monotonic_ns();
        let mut ready: [Option<Torque>; 2] = [None, None];
        match received {
            Some(torque) => {
                last_input_ns = received_ns;
                // The first copy of each tick only: the pacer learns when a tick's input is
                // due, and the second copy of a standby run is no new input (learning from it
                // too made each observer poll half of every period).
                let key = (torque.header.epoch, torque.header.tick);
                if let Some(pacer) = pacer.as_mut().filter(|_| paced != Some(key)) {
                    pacer.arrived(key.0, key.1, torque.header.publish_ns, received_ns);
                    paced = Some(key);
                }
                if !torque.is_finite() {
                    gate.count(Rejection::NonFinite);
                    continue;
                }
                // With a standby controller every Torque(k) comes twice: the ESO integrates
                // the copy the plant applies (ServedCopy).
                let due_ns = if lockstep {
                    received_ns + LOCKSTEP_FAILOVER_NS
                } else {
                    torque.state_publish_ns + deadline_ns
                };
                let mut n = 0;
                let newer = served.offer(torque, due_ns, |t| {
                    ready[n] = Some(t);
                    n += 1;
                });
                if !newer {
                    gate.count(Rejection::OutOfOrder);
                }
            }
            None => ready[0] = served.take_due(received_ns),
        }
        for torque in ready.into_iter().flatten() {
            // A new epoch needs nothing special here: the estimator re-initialises on any
            // epoch change or gap.
            if let Verdict::Reject(_) = gate.admit(torque.header.epoch, torque.header.tick, true) {
                continue;
            }
            let mut out = estimate(&torque);
            if corruption.active() {
                out.zeta_hat_nm = [f64::NAN; 3];
            }
            out.header.flags |= replica.flag();
            out.header.rejected_samples = gate.rejected().total() as u32;
            out.header.publish_ns = monotonic_ns();
            out.compute_ns = out.header.publish_ns - received_ns;
            estimates.send(&out)?;
        }
        // Between ticks: a restarted peer's ports are connected now, not in the next tick.
        estimates.update_connections()?;
        torques.update_connections()?;
    }
    if let Some(pacer) = &pacer {
        eprintln!("observer: {}", pacer.report());
    }
    Ok(())
}
