//! `adrc-bench loop-peer`: one side of the two-process critical-path loop, over either
//! transport (the comparison iceoryx2 / Unix domain sockets).
//!
//! The plant side runs the real [`Plant`] in the loop's tick order ([`step_tick`]) under the
//! plant's own [`TickProtocol`]: per tick it publishes `State(k)` (paced on CLOCK_MONOTONIC in
//! realtime, back to back in lockstep), waits for `Torque(k)` (realtime: until
//! `deadline_fraction`·h after publishing, then it is a deadline miss: the last torque is held
//! `hold_ticks` ticks, then zero torque is applied, as the plant does), records State
//! published → Torque received in a [`LatencyHistogram`] and integrates one period. The
//! controller side runs the real [`Controller::on_state`] (law (16), without the observer's
//! estimate, which is off the critical path) and answers every State. The plant side writes
//! `result.json` and `loop_latency.hgrm` into `--out`.

use std::io::Write as _;
use std::path::PathBuf;

use adrc_common::config::{Config, Law, Mode, WaitStrategy};
use adrc_common::flags;
use adrc_common::sample::{State, Torque};
use adrc_controller::Controller;
use adrc_ipc::clock::{monotonic_ns, sleep_then_spin_until_ns};
use adrc_monitor::latency::LatencyHistogram;
use adrc_monitor::summary::LatencyNs;
use adrc_plant::protocol::{TickProtocol, TickTiming};
use adrc_plant::schedule::Slot;
use adrc_plant::Plant;
use adrc_sim::tick::step_tick;
use anyhow::{bail, Context, Result};
use serde::{Deserialize, Serialize};

use crate::transport::{Endpoint, Iceoryx, Uds};
use crate::{TransportArg, WaitArg};

/// Waits without a deadline are cut into slices this long (termination is checked between).
const SLICE_NS: u64 = 50_000_000;
/// A peer that hears nothing for this long gives up (its partner died).
const STALL_NS: u64 = 20_000_000_000;
/// How long each side waits for the other to appear.
const CONNECT_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(20);

/// Which side of the loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Side {
    /// Publishes State, measures the loop latency.
    Plant,
    /// Answers every State with a Torque.
    Controller,
}

/// `loop-peer` options.
#[derive(Debug, Clone, clap::Args)]
pub struct PeerArgs {
    /// Which side.
    #[arg(long, value_enum)]
    pub side: Side,
    /// Transport.
    #[arg(long, value_enum)]
    pub transport: TransportArg,
    /// Wait strategy of this side.
    #[arg(long, value_enum)]
    pub wait: WaitArg,
    /// Spin budget of `hybrid`, µs.
    #[arg(long, default_value_t = 20)]
    pub spin_budget_us: u64,
    /// Paced at `--period-s` (realtime) or back to back (lockstep).
    #[arg(long)]
    pub paced: bool,
    /// Tick period, s (paced runs).
    #[arg(long, default_value_t = 1e-3)]
    pub period_s: f64,
    /// Ticks after tick 0 (the run publishes ticks 0..=N), at least 1.
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    pub ticks: u64,
    /// CPU to pin this side to.
    #[arg(long)]
    pub core: Option<usize>,
    /// Run identity (iceoryx2 prefix, socket names).
    #[arg(long)]
    pub prefix: String,
    /// Where the plant side writes `result.json` and `loop_latency.hgrm`.
    #[arg(long)]
    pub out: PathBuf,
}

/// What the plant side measured.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PeerResult {
    /// States published.
    pub ticks: u64,
    /// Ticks whose Torque did not come within the deadline (paced runs).
    pub deadline_misses: u64,
    /// First State published → last Torque received, s.
    pub elapsed_s: f64,
    /// Loop latency percentiles, ns.
    pub latency_ns: Option<LatencyNs>,
    /// Samples the transport dropped (a full socket queue).
    pub dropped: u64,
    /// State published → received by the controller side, ns.
    pub state_hop_ns: Option<LatencyNs>,
    /// Torque published → received by the plant side, ns.
    pub torque_hop_ns: Option<LatencyNs>,
    /// The controller side's law, ns.
    pub compute_ns: Option<LatencyNs>,
}

/// The result file of the plant side.
pub const RESULT_FILE: &str = "result.json";
/// Its histogram.
pub const HGRM_FILE: &str = "loop_latency.hgrm";

/// Runs one side.
pub fn run(args: &PeerArgs) -> Result<()> {
    let wait: WaitStrategy = args.wait.into();
    let mut config = Config::default();
    config.scenario.period_s = args.period_s;
    config.scenario.horizon_s = args.period_s * args.ticks as f64;
    config.runtime.mode = if args.paced {
        Mode::Realtime
    } else {
        Mode::Lockstep
    };
    // Divided, as validate() does: 100 * 1e-6 rounds below 1e-4 and would let an equal margin
    // through here, for validate() to refuse.
    if config.runtime.spin_margin_us as f64 / 1e6 >= args.period_s {
        config.runtime.spin_margin_us = (args.period_s * 0.5e6) as u64;
    }
    config.validate()?;
    if let Some(core) = args.core {
        let cfg = adrc_common::config::ProcessConfig {
            core: Some(core),
            ..Default::default()
        };
        for w in adrc_ipc::sched::apply(&cfg) {
            eprintln!("loop-peer: warning: {w}");
        }
    }
    match (args.side, args.transport) {
        (Side::Plant, TransportArg::Iceoryx2) => {
            let ep = Iceoryx::plant(&args.prefix, &config, wait)?;
            plant_side(args, &config, wait, ep, |_| 0)
        }
        (Side::Plant, TransportArg::Uds) => {
            crate::child::install_signal_flag();
            let ep =
                Uds::<State, Torque>::new(&args.prefix, "plant", "controller", CONNECT_TIMEOUT)?;
            plant_side(args, &config, wait, ep, |ep| ep.dropped())
        }
        (Side::Controller, TransportArg::Iceoryx2) => {
            let ep = Iceoryx::controller(&args.prefix, &config, wait)?;
            controller_side(args, &config, wait, ep)
        }
        (Side::Controller, TransportArg::Uds) => {
            crate::child::install_signal_flag();
            let ep =
                Uds::<Torque, State>::new(&args.prefix, "controller", "plant", CONNECT_TIMEOUT)?;
            controller_side(args, &config, wait, ep)
        }
    }
}

fn plant_side<E: Endpoint<State, Torque>>(
    args: &PeerArgs,
    config: &Config,
    wait: WaitStrategy,
    mut ep: E,
    dropped: impl Fn(&E) -> u64,
) -> Result<()> {
    let mut plant = Plant::new(config)?;
    // The plant's own protocol decides what State(k) carries, which Torque is Torque(k) and
    // what is applied after the wait: realtime (paced), the deadline, hold, then failsafe;
    // lockstep (back to back), until the torque comes.
    let mut protocol = TickProtocol::new(monotonic_ns(), config);
    if protocol.last_tick() != args.ticks {
        bail!(
            "--ticks {} makes a run of ticks 0..={}",
            args.ticks,
            protocol.last_tick()
        );
    }
    let connect_deadline = protocol.epoch() + CONNECT_TIMEOUT.as_nanos() as u64;
    while !ep.peer_connected() {
        if ep.termination_requested() {
            return Ok(());
        }
        if monotonic_ns() > connect_deadline {
            bail!("the controller side did not connect within {CONNECT_TIMEOUT:?}");
        }
        std::thread::sleep(std::time::Duration::from_millis(1));
    }
    let period_ns = protocol.period_ns();
    let margin_ns = config.runtime.spin_margin_us * 1000;
    let budget_ns = args.spin_budget_us * 1000;
    let mut hist = LatencyHistogram::new();
    let (mut state_hop, mut torque_hop, mut compute) = (
        LatencyHistogram::new(),
        LatencyHistogram::new(),
        LatencyHistogram::new(),
    );
    let mut misses = 0u64;
    let t0 = monotonic_ns() + period_ns;
    let mut first_publish = None;
    let mut last_receive = 0;
    loop {
        let k = protocol.tick();
        if ep.termination_requested() {
            bail!("stopped at tick {k} on request");
        }
        let timing = if args.paced {
            let slot = Slot {
                due_ns: t0 + k * period_ns,
                slipped_ns: None,
            };
            TickTiming::realtime(slot, sleep_then_spin_until_ns(slot.due_ns, margin_ns))
        } else {
            TickTiming::default()
        };
        // The loop's tick order: State(k), the answer (here: the exchange with the controller
        // side, which also waits for the last tick's Torque, to time it), then the plant
        // integrates what the protocol applies, unless k is the last tick.
        let last = step_tick(&mut plant, protocol.last_tick(), |state, last| {
            let mut state = protocol.stamp(*state, timing);
            state.header.publish_ns = monotonic_ns();
            let published = state.header.publish_ns;
            first_publish.get_or_insert(published);
            ep.send(&state)?;
            let fresh = loop {
                let until = protocol.torque_deadline_ns(published, || monotonic_ns() + SLICE_NS);
                // Answers to earlier ticks (late ones) are rejected and counted, as the plant
                // does.
                let got = loop {
                    match ep.recv_until(wait, budget_ns, until)? {
                        Some(t) => {
                            if let Some(t) = protocol.admit(t, monotonic_ns()) {
                                break Some(t);
                            }
                        }
                        None => break None,
                    }
                };
                if got.is_some() || !protocol.lockstep() {
                    break got;
                }
                if ep.termination_requested() {
                    bail!("stopped at tick {k} on request");
                }
                if monotonic_ns() - published > STALL_NS {
                    bail!("no Torque({k}) within {} s", STALL_NS / 1_000_000_000);
                }
            };
            let received = monotonic_ns();
            match &fresh {
                Some(t) => {
                    hist.record(received - published);
                    state_hop.record(t.state_receive_ns.saturating_sub(published));
                    torque_hop.record(received.saturating_sub(t.header.publish_ns));
                    compute.record(t.compute_ns);
                    last_receive = received;
                }
                None => misses += 1,
            }
            Ok((last, protocol.after_wait(fresh, published, received)))
        })?;
        if last {
            break;
        }
    }
    let result = PeerResult {
        ticks: args.ticks + 1,
        deadline_misses: misses,
        elapsed_s: last_receive.saturating_sub(first_publish.unwrap_or(0)) as f64 * 1e-9,
        latency_ns: hist.percentiles(),
        dropped: dropped(&ep),
        state_hop_ns: state_hop.percentiles(),
        torque_hop_ns: torque_hop.percentiles(),
        compute_ns: compute.percentiles(),
    };
    std::fs::create_dir_all(&args.out)?;
    let path = args.out.join(RESULT_FILE);
    std::fs::write(&path, serde_json::to_string_pretty(&result)?)
        .with_context(|| format!("writing {}", path.display()))?;
    let path = args.out.join(HGRM_FILE);
    let mut f = std::io::BufWriter::new(std::fs::File::create(&path)?);
    hist.write_percentile_distribution(&mut f, 1000.0)?;
    f.flush()?;
    Ok(())
}

fn controller_side<E: Endpoint<Torque, State>>(
    args: &PeerArgs,
    config: &Config,
    wait: WaitStrategy,
    mut ep: E,
) -> Result<()> {
    let mut controller = Controller::new(config, Law::Adrc)?;
    let budget_ns = args.spin_budget_us * 1000;
    let mut last_heard = monotonic_ns();
    while !ep.termination_requested() {
        let Some(state) = ep.recv_until(wait, budget_ns, monotonic_ns() + SLICE_NS)? else {
            if monotonic_ns() - last_heard > STALL_NS {
                bail!(
                    "no State for {} s: the plant side is gone",
                    STALL_NS / 1_000_000_000
                );
            }
            continue;
        };
        let received = monotonic_ns();
        last_heard = received;
        // The law of the real controller; the estimate is off the critical path (observer).
        let mut torque = controller.on_state(&state, None);
        torque.state_publish_ns = state.header.publish_ns;
        torque.state_receive_ns = received;
        torque.header.publish_ns = monotonic_ns();
        torque.compute_ns = torque.header.publish_ns - received;
        ep.send(&torque)?;
        if state.header.flags & flags::END_OF_RUN != 0 {
            break;
        }
    }
    Ok(())
}
