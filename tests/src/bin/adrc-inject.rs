//! `adrc-inject`: a test-only tool that publishes malformed samples on a running loop's streams,
//! to prove that every process rejects and counts them (DESIGN §5: "NaN/Inf or out-of-order
//! sample: rejected, counted, never applied").
//!
//! It joins the run as an iceoryx2 node of role `injector` (no role lock: it never displaces a
//! real process), learns the current plant epoch and tick from the `State` stream, and every
//! `--every` ticks — `--offset-us` after it saw `State(k)`, i.e. in the middle of the tick, once
//! the loop has answered it — publishes one malformed copy of the newest real sample of the
//! chosen stream:
//!
//! | kind | the sample |
//! |---|---|
//! | `nan` | the next tick of the stream, one value NaN, +Inf or −Inf in turn |
//! | `out-of-order` | a tick 5 below the newest one |
//! | `wrong-epoch` | the next tick, from the epoch before the current one |
//! | `future-epoch` | the next tick, from an epoch after the current one (a probe) |
//! | `duplicate` | an exact copy of the newest sample |
//!
//! It starts at tick `--start-tick` (default 200: the loop is up and every reader connected).
//! It prints one line `adrc-inject: stream=… kind=… injected=N …` and exits 0 once `--count`
//! samples are out; 2 with a message when the run has no State within `--timeout-s` or ends
//! first.
//!
//! `--layout-v2` instead creates (or opens) `<prefix>/state` with a sample type of the same
//! service name but another layout (`adrc_loop::State.v2`, larger), prints
//! `adrc-inject: holding …` and holds it until SIGINT/SIGTERM or `--hold-s`: a real binary
//! started on that prefix must refuse to connect.

use std::io::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use adrc_common::config::Config;
use adrc_common::flags;
use adrc_common::gate::{TickGate, Verdict};
use adrc_common::sample::{Estimate, Header, State, Torque};
use adrc_ipc::channel::{Inbox, Outbox};
use adrc_ipc::clock::monotonic_ns;
use adrc_ipc::service::{validate_prefix, Stream};
use adrc_ipc::shell::exit_code;
use adrc_ipc::{LoopNode, Role};
use anyhow::{bail, Context, Result};
use clap::{Parser, ValueEnum};
use iceoryx2::prelude::ZeroCopySend;

/// How long the injector sleeps between polls of its queues.
const POLL: Duration = Duration::from_micros(200);
/// How far below the newest tick an out-of-order sample is.
const OUT_OF_ORDER_BY: u64 = 5;

fn main() -> ExitCode {
    exit_code("adrc-inject", run(&Args::parse()))
}

fn run(args: &Args) -> Result<()> {
    validate_prefix(&args.prefix)?;
    let config = match &args.config {
        Some(path) => Config::load(path)?,
        None => Config::default(),
    };
    let node = LoopNode::new(&args.prefix, Role::Injector, &config)?;
    if args.layout_v2 {
        return hold_v2(&node, args);
    }
    let Some(kind) = args.kind else {
        bail!("--kind is required (unless --layout-v2)");
    };
    if args.count == 0 {
        bail!("--count must be at least 1");
    }
    // The State stream gives the epoch and tick; the target stream its newest real sample.
    let states = node.inbox::<State>(Stream::State, 16, false)?;
    match args.stream {
        StreamArg::State => {
            let out = node.outbox::<State>(Stream::State, false)?;
            inject::<State>(&node, args, kind, &states, None, &out)
        }
        StreamArg::Torque => {
            let inbox = node.inbox::<Torque>(Stream::Torque, 16, false)?;
            let out = node.outbox::<Torque>(Stream::Torque, false)?;
            inject::<Torque>(&node, args, kind, &states, Some(&inbox), &out)
        }
        StreamArg::Estimate => {
            let inbox = node.inbox::<Estimate>(Stream::Estimate, 16, false)?;
            let out = node.outbox::<Estimate>(Stream::Estimate, false)?;
            inject::<Estimate>(&node, args, kind, &states, Some(&inbox), &out)
        }
    }
}

/// A sample kind the injector can corrupt.
trait Sample: std::fmt::Debug + Copy + ZeroCopySend + 'static {
    fn header(&self) -> &Header;
    fn header_mut(&mut self) -> &mut Header;
    fn finite(&self) -> bool;
    /// Puts a non-finite value (`which` picks NaN, +Inf, −Inf in turn) into one field.
    fn poison(&mut self, which: u64);
    /// The template taken from the newest State: the State itself for the State stream; the
    /// other streams copy their own newest sample.
    fn from_state(_s: &State) -> Option<Self> {
        None
    }
}

fn non_finite(which: u64) -> f64 {
    match which % 3 {
        0 => f64::NAN,
        1 => f64::INFINITY,
        _ => f64::NEG_INFINITY,
    }
}

impl Sample for State {
    fn header(&self) -> &Header {
        &self.header
    }
    fn header_mut(&mut self) -> &mut Header {
        &mut self.header
    }
    fn finite(&self) -> bool {
        self.is_finite()
    }
    fn poison(&mut self, which: u64) {
        self.omega_rad_s[(which % 3) as usize] = non_finite(which);
    }
    fn from_state(s: &State) -> Option<Self> {
        Some(*s)
    }
}

impl Sample for Torque {
    fn header(&self) -> &Header {
        &self.header
    }
    fn header_mut(&mut self) -> &mut Header {
        &mut self.header
    }
    fn finite(&self) -> bool {
        self.is_finite()
    }
    fn poison(&mut self, which: u64) {
        self.torque_nm[(which % 3) as usize] = non_finite(which);
    }
}

impl Sample for Estimate {
    fn header(&self) -> &Header {
        &self.header
    }
    fn header_mut(&mut self) -> &mut Header {
        &mut self.header
    }
    fn finite(&self) -> bool {
        self.is_finite()
    }
    fn poison(&mut self, which: u64) {
        self.zeta_hat_nm[(which % 3) as usize] = non_finite(which);
    }
}

/// The newest sample of a stream that passed the admission rules of the processes. The
/// injector's own samples come back on its subscriber too; they are never templates: they are
/// recognised by their (epoch, tick, publish time), which no real sample shares (a duplicate
/// shares them with its original, and the gate rejects it as not newer).
struct Newest<T> {
    gate: TickGate,
    sample: Option<T>,
}

/// The (epoch, tick, publish_ns) of the samples the injector sent, newest last.
type Sent = Vec<(u64, u64, u64)>;
/// How many of them are remembered.
const SENT_KEPT: usize = 256;

impl<T: Sample> Newest<T> {
    fn new() -> Self {
        Newest {
            gate: TickGate::new(),
            sample: None,
        }
    }

    fn drain(&mut self, inbox: &Inbox<T>, sent: &Sent) -> Result<()> {
        inbox.drain(|s| {
            let h = *s.header();
            if sent.contains(&(h.epoch, h.tick, h.publish_ns)) {
                return;
            }
            if !matches!(
                self.gate.admit(h.epoch, h.tick, s.finite()),
                Verdict::Reject(_)
            ) {
                self.sample = Some(s);
            }
        })?;
        Ok(())
    }
}

fn inject<T: Sample>(
    node: &LoopNode,
    args: &Args,
    kind: KindArg,
    states: &Inbox<State>,
    target: Option<&Inbox<T>>,
    out: &Outbox<T>,
) -> Result<()> {
    let stream = args.stream.name();
    let service = format!("{}/{stream}", args.prefix);
    let mut state = Newest::<State>::new();
    let mut newest = Newest::<T>::new();
    let started = Instant::now();
    let timeout = Duration::from_secs_f64(args.timeout_s);
    let mut last_used: Option<(u64, u64)> = None;
    let mut injected: u64 = 0;
    let mut sent: Sent = Vec::new();
    let (mut first_tick, mut last_tick) = (None, 0);
    let (mut min_reached, mut max_reached) = (usize::MAX, 0);
    // The injector's own subscriber of the target stream receives its samples too.
    let own = 1;
    while injected < args.count {
        if node.termination_requested() {
            bail!("interrupted after {injected} of {} samples", args.count);
        }
        state.drain(states, &sent)?;
        if let Some(inbox) = target {
            newest.drain(inbox, &sent)?;
        }
        let Some(s) = state.sample else {
            if started.elapsed() > timeout {
                bail!(
                    "no State on {}/state within {} s: is the loop running on this prefix?",
                    args.prefix,
                    args.timeout_s
                );
            }
            std::thread::sleep(POLL);
            continue;
        };
        if s.header.flags & flags::END_OF_RUN != 0 {
            bail!(
                "the run ended (END_OF_RUN at tick {}) after {injected} of {} samples",
                s.header.tick,
                args.count
            );
        }
        let (epoch, k) = (s.header.epoch, s.header.tick);
        if k < args.start_tick {
            std::thread::sleep(POLL);
            continue;
        }
        let due = last_used.is_none_or(|(e, t)| e != epoch || k >= t + args.every);
        let template = match target {
            None => T::from_state(&s),
            Some(_) => newest.sample.filter(|t| t.header().epoch == epoch),
        };
        let Some(template) = template.filter(|_| due) else {
            if started.elapsed() > timeout && injected == 0 {
                bail!(
                    "no {stream} sample of the current epoch on {service} within {} s",
                    args.timeout_s
                );
            }
            std::thread::sleep(POLL);
            continue;
        };
        // Mid-tick: the loop has answered State(k); the sample lands between two ticks.
        let seen_ns = s.header.publish_ns;
        let at = seen_ns + args.offset_us * 1000;
        let now = monotonic_ns();
        if at > now {
            std::thread::sleep(Duration::from_nanos(at - now));
        }
        // The newest real sample of the target stream, as of now.
        let template = match target {
            Some(inbox) => {
                newest.drain(inbox, &sent)?;
                newest
                    .sample
                    .filter(|t| t.header().epoch == epoch)
                    .unwrap_or(template)
            }
            None => template,
        };
        let sample = corrupt(template, kind, injected);
        let h = *sample.header();
        if kind != KindArg::Duplicate {
            sent.push((h.epoch, h.tick, h.publish_ns));
            if sent.len() > SENT_KEPT {
                sent.remove(0);
            }
        }
        let reached = out.send(&sample)?;
        let others = reached.saturating_sub(own);
        min_reached = min_reached.min(others);
        max_reached = max_reached.max(others);
        first_tick.get_or_insert(sample.header().tick);
        last_tick = sample.header().tick;
        last_used = Some((epoch, k));
        injected += 1;
    }
    println!(
        "adrc-inject: stream={stream} kind={} injected={injected} epoch={} first_tick={} \
         last_tick={last_tick} min_subscribers={} max_subscribers={max_reached}",
        kind.name(),
        last_used.map_or(0, |(e, _)| e),
        first_tick.unwrap_or(0),
        if min_reached == usize::MAX {
            0
        } else {
            min_reached
        },
    );
    std::io::stdout().flush()?;
    Ok(())
}

/// The malformed copy of `template` (`n`: the how-manyth sample, to vary the poison).
fn corrupt<T: Sample>(template: T, kind: KindArg, n: u64) -> T {
    let mut s = template;
    let h = *template.header();
    match kind {
        KindArg::Nan => {
            s.header_mut().tick = h.tick + 1;
            s.poison(n);
        }
        KindArg::OutOfOrder => s.header_mut().tick = h.tick.saturating_sub(OUT_OF_ORDER_BY),
        KindArg::WrongEpoch => {
            s.header_mut().epoch = h.epoch.saturating_sub(1);
            s.header_mut().tick = h.tick + 1;
        }
        KindArg::FutureEpoch => {
            s.header_mut().epoch = h.epoch + 1;
            s.header_mut().tick = h.tick + 1;
        }
        KindArg::Duplicate => return s,
    }
    s.header_mut().publish_ns = monotonic_ns();
    s
}

/// A `State` of another layout version: same service name, another type name and size.
#[derive(Debug, Default, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("adrc_loop::State.v2")]
struct StateV2 {
    header: Header,
    t_s: f64,
    q: [f64; 4],
    omega_rad_s: [f64; 3],
    applied_torque_nm: [f64; 3],
    disturbance_nm: [f64; 3],
    /// What made it a new version: a field v1 does not have.
    thrust_n: f64,
    prev_loop_latency_ns: u64,
    tick_lateness_ns: u64,
}

fn hold_v2(node: &LoopNode, args: &Args) -> Result<()> {
    if args.stream != StreamArg::State {
        bail!("--layout-v2 is implemented for --stream state only");
    }
    let service = format!("{}/state", args.prefix);
    let _out = node
        .outbox::<StateV2>(Stream::State, false)
        .with_context(|| format!("creating {service} with layout adrc_loop::State.v2"))?;
    println!(
        "adrc-inject: holding {service} with layout adrc_loop::State.v2 ({} bytes)",
        std::mem::size_of::<StateV2>()
    );
    std::io::stdout().flush()?;
    let until = args
        .hold_s
        .map(|s| Instant::now() + Duration::from_secs_f64(s));
    while !node.termination_requested() {
        if until.is_some_and(|u| Instant::now() >= u) {
            break;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Command line.

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum StreamArg {
    /// `State` (read by the controller and the monitor).
    State,
    /// `Torque` (read by the plant, the observer and the monitor).
    Torque,
    /// `Estimate` (read by the controller and the monitor).
    Estimate,
}

impl StreamArg {
    fn name(self) -> &'static str {
        match self {
            StreamArg::State => "state",
            StreamArg::Torque => "torque",
            StreamArg::Estimate => "estimate",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum KindArg {
    /// The next tick with a NaN, +Inf or −Inf value (in turn).
    Nan,
    /// A tick 5 below the newest one.
    OutOfOrder,
    /// The next tick, from the epoch before the current one.
    WrongEpoch,
    /// The next tick, from an epoch after the current one (only a plant restart may start
    /// one: a probe of who believes an epoch it did not get from the State stream).
    FutureEpoch,
    /// An exact copy of the newest sample.
    Duplicate,
}

impl KindArg {
    fn name(self) -> &'static str {
        match self {
            KindArg::Nan => "nan",
            KindArg::OutOfOrder => "out-of-order",
            KindArg::WrongEpoch => "wrong-epoch",
            KindArg::FutureEpoch => "future-epoch",
            KindArg::Duplicate => "duplicate",
        }
    }
}

/// Test tool: publishes malformed samples (NaN/Inf, out of order, wrong epoch, duplicate) on a
/// running loop's stream, or holds a stream with another sample layout (--layout-v2).
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    /// Run prefix of the loop to inject into.
    #[arg(long)]
    prefix: String,
    /// The stream to publish on.
    #[arg(long, value_enum, default_value = "state")]
    stream: StreamArg,
    /// What is wrong with the samples (required unless --layout-v2).
    #[arg(long, value_enum)]
    kind: Option<KindArg>,
    /// How many samples to publish.
    #[arg(long, default_value_t = 50)]
    count: u64,
    /// Publish one sample every this many ticks.
    #[arg(long, default_value_t = 2)]
    every: u64,
    /// Publish this long after the State of the tick was published, µs (mid-tick).
    #[arg(long, default_value_t = 400)]
    offset_us: u64,
    /// Start at this tick of the run (after the loop's start-up, when every reader is
    /// connected).
    #[arg(long, default_value_t = 200)]
    start_tick: u64,
    /// Give up when no State arrives within this time, s.
    #[arg(long, default_value_t = 20.0)]
    timeout_s: f64,
    /// The run's config (its monitor_buffer_ticks sizes the service; default: built-in).
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Create/open `<prefix>/state` with a sample type of another layout version and hold it.
    #[arg(long)]
    layout_v2: bool,
    /// With --layout-v2: release the service after this many seconds (default: until SIGTERM).
    #[arg(long)]
    hold_s: Option<f64>,
}
