//! `adrc-bench floor-node --role plant|controller|observer`: the loop-shaped floor (issue 11).
//!
//! Each role is its process's main (`plant/src/main.rs`, `controller/src/main.rs`,
//! `observer/src/main.rs`) with the computation taken out and nothing else changed: the same
//! node, streams, queue depths and notifications (`adrc_ipc::LoopNode`, `Outbox`, `Inbox`), the
//! same samples (`adrc_common::sample`), the same protocols (`adrc_plant::protocol`,
//! `adrc_controller::protocol`, `adrc_common::gate`), the realtime `Schedule` and
//! `sleep_then_spin_until_ns`, the same waits (`Inbox::recv_until`, `idle_aware`, and for
//! `scheduled` the same `adrc_ipc::pace` calls) and pinning (`adrc_ipc::sched::apply`). The real `monitor` records it, so both sides of a comparison are
//! counted by the same code. Where the real loop integrates (8), runs law (16) or the ESO (13),
//! the floor copies fields, keeping every sample valid: finite values, a unit quaternion, the
//! tick, epoch and `publish_ns` stamps the protocols make.
//!
//! The difference between a real run and its floor is therefore the computation, and what the
//! computation does to the caches and the scheduler: the ratio of the two is what the project
//! adds beyond its transport and waiting.

use adrc_common::config::{Law, WaitStrategy};
use adrc_common::flags;
use adrc_common::gate::{TickGate, Verdict};
use adrc_common::sample::{Estimate, Header, State, Torque};
use adrc_controller::protocol::{Decision, TickProtocol as ControllerProtocol};
use adrc_controller::protocol::{ESTIMATES_KEPT, TORQUE_SUBSCRIBERS};
use adrc_ipc::channel::idle_aware;
use adrc_ipc::clock::{monotonic_ns, sleep_then_spin_until_ns};
use adrc_ipc::pace::{sleep_then_spin_adaptive, Margin, Pacer};
use adrc_ipc::service::{Progress, Stream};
use adrc_ipc::shell::{warn_all, CommonArgs};
use adrc_ipc::{sched, LoopNode, Role};
use adrc_plant::protocol::{TickProtocol as PlantProtocol, TickTiming};
use adrc_plant::schedule::Schedule;
use anyhow::Result;
use clap::ValueEnum;
use nalgebra::Vector3;

/// Waits are cut into slices this long so that SIGINT/SIGTERM is noticed (as in the mains).
const SLICE_NS: u64 = 50_000_000;
/// The roles that subscribe to State, whose subscriptions the plant waits for before tick 0.
const STATE_SUBSCRIBERS: &[Role] = &[Role::Controller, Role::Monitor];
/// Torques the observer queues at least (as `observer/src/main.rs`).
const MIN_TORQUE_QUEUE: usize = 64;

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
        FloorRole::Plant => plant(prefix, &config),
        FloorRole::Controller => controller(prefix, &config),
        FloorRole::Observer => observer(prefix, &config),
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

/// `plant/src/main.rs` with [`FloorPlant`] for `Plant`.
fn plant(prefix: &str, config: &adrc_common::config::Config) -> Result<()> {
    let rt = &config.runtime;
    warn_all("plant", &sched::apply(&rt.plant));
    let node = LoopNode::new(prefix, Role::Plant, config)?;
    let states = node.outbox::<State>(Stream::State, rt.controller.wait.needs_notification())?;
    let torques = node.inbox::<Torque>(Stream::Torque, 8, rt.plant.wait.needs_notification())?;
    let progress = node.inbox::<Progress>(Stream::Progress, 1, false)?;
    let mut plant = FloorPlant::new(config.scenario.period_s);

    let mut protocol = PlantProtocol::new(monotonic_ns(), config);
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
    let mut margin =
        (rt.plant.wait == WaitStrategy::Scheduled).then(|| Margin::new(protocol.period_ns()));
    let banner = protocol.banner(t0_ns, std::time::SystemTime::now(), monotonic_ns());
    eprintln!("plant: floor: {banner}");

    loop {
        if stop() {
            eprintln!("plant: stopping at tick {} on request", protocol.tick());
            return Ok(());
        }
        let timing = if protocol.lockstep() {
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

/// `controller/src/main.rs` with [`echo_torque`] for the law.
fn controller(prefix: &str, config: &adrc_common::config::Config) -> Result<()> {
    let rt = &config.runtime;
    warn_all("controller", &sched::apply(&rt.controller));
    let node = LoopNode::new(prefix, Role::Controller, config)?;
    let listen = rt.controller.wait.needs_notification();
    let states = node.inbox::<State>(Stream::State, 1, listen)?;
    let estimates = node.inbox::<Estimate>(Stream::Estimate, ESTIMATES_KEPT, listen)?;
    let notify = rt.plant.wait.needs_notification() || rt.observer.wait.needs_notification();
    let torques = node.outbox::<Torque>(Stream::Torque, notify)?;
    // Law (16)'s protocol: in lockstep it waits for Estimate(k), as the real controller does.
    let mut protocol = ControllerProtocol::new(config, Law::Adrc);
    let (wait, budget_ns) = (rt.controller.wait, rt.controller.spin_budget_us * 1000);
    let stop = || node.termination_requested();
    let mut pacer = Pacer::for_process(config, &rt.controller);

    let mut last_input_ns = monotonic_ns();
    while !stop() {
        let strategy = idle_aware(wait, last_input_ns);
        if let (WaitStrategy::Scheduled, Some(pacer)) = (strategy, pacer.as_mut()) {
            pacer.sleep();
        }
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
            let until_ns = monotonic_ns() + SLICE_NS;
            let next = estimates
                .recv_until(wait, budget_ns, until_ns, |e| Some(protocol.on_estimate(e)))?;
            decision = next.unwrap_or(decision);
        }
        let compute_start_ns = monotonic_ns();
        let Some((state, estimate)) = protocol.inputs() else {
            continue;
        };
        let torque = echo_torque(state, estimate);
        torques.send(&protocol.stamp(torque, compute_start_ns, monotonic_ns()))?;
    }
    if let Some(pacer) = &pacer {
        eprintln!("controller: {}", pacer.report());
    }
    Ok(())
}

/// `observer/src/main.rs` with [`echo_estimate`] for the ESO.
fn observer(prefix: &str, config: &adrc_common::config::Config) -> Result<()> {
    let rt = &config.runtime;
    warn_all("observer", &sched::apply(&rt.observer));
    let node = LoopNode::new(prefix, Role::Observer, config)?;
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
    let (wait, budget_ns) = (rt.observer.wait, rt.observer.spin_budget_us * 1000);
    let mut gate = TickGate::new();
    let mut pacer = Pacer::for_process(config, &rt.observer);

    let mut last_input_ns = monotonic_ns();
    while !node.termination_requested() {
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
        if let Verdict::Reject(_) =
            gate.admit(torque.header.epoch, torque.header.tick, torque.is_finite())
        {
            continue;
        }
        if let Some(pacer) = pacer.as_mut() {
            let h = &torque.header;
            pacer.arrived(h.epoch, h.tick, h.publish_ns, received_ns);
        }
        let mut estimate = echo_estimate(&torque);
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
