//! `adrc-inject`: a test-only tool that publishes malformed samples on a running loop's streams,
//! to prove that every process rejects and counts them and never applies them (docs/design.md, Faults:
//! "NaN/Inf or out-of-order sample: rejected, counted, never applied").
//!
//! It joins the run as an iceoryx2 node of role `injector` (no role lock: it never displaces a
//! real process), subscribes to `State`, `Torque`, `Estimate` and the monitor's progress, prints
//! `adrc-inject: subscribed …` (start the plant only after that line: a lockstep loop would
//! otherwise be past the first injection before the injector listens), and from tick
//! `--start-tick` on publishes `--count` malformed copies of the newest real sample of the
//! chosen stream:
//!
//! | kind | the sample |
//! |---|---|
//! | `nan` | the next tick of the stream, one float NaN, +Inf or −Inf (every field in turn) |
//! | `out-of-order` | a tick 5 below the newest one, and no later than the monitor's progress |
//! | `wrong-epoch` | the next tick, from the epoch before the current one |
//! | `future-epoch` | the next tick, from an epoch after the current one (a probe) |
//! | `duplicate` | an exact copy of the newest sample |
//! | `all` | the five above in turn |
//!
//! What each kind means to a reader: `nan`, `wrong-epoch` and `future-epoch` are refused
//! whenever they arrive (the start tick is past the ticks where a new epoch is believed, see
//! [`adrc_common::gate::NEW_EPOCH_MAX_TICK`]). `out-of-order` is a tick every reader has
//! already accepted: 5 ticks below the newest, and capped at the monitor's progress, the reader
//! that lags most (a tick a lagging reader has *not* seen yet would be a forgery it cannot tell
//! from the real sample, not an out-of-order one). A `duplicate` of a sample a reader has not
//! read yet is indistinguishable from the original: the reader applies whichever copy it reads
//! first and rejects the other, so the trajectory is the same and the count is one either way.
//!
//! **Lockstep** (the run's config says `mode = "lockstep"`): the loop is faster than any poll,
//! so the injector holds it. At each injection it finds the run's plant (the live iceoryx2
//! node `plant` of the prefix whose command line names the prefix) and stops it with SIGSTOP
//! once `State(k ≥ due)` is out; then it waits until the loop has come to rest at the newest
//! State j: the controller answered it (`Torque(j)`), the observer answered that
//! (`Estimate(j+1)`), the monitor recorded row j−1, and nothing new came for
//! [`QUIET`] (a plant stopped halfway through publishing a State never gets there: it is let
//! go on to its next State and stopped again, counted as `restops`). Only then it publishes
//! the bad sample, built from those newest samples, and resumes the plant with SIGCONT. So every bad sample is read after the real samples of tick
//! j and before or after those of j+1, and each kind is rejected in either order (above); the
//! trajectory must equal `sim`'s. In lockstep time does not exist for the loop, so the pause
//! changes nothing in it.
//!
//! **Realtime**: every `--every` ticks, `--offset-us` after `State(k)` was published (mid-tick,
//! once the loop has answered it), it publishes one bad sample built from the newest samples.
//!
//! In both modes the next sample waits until every reader that reports its rejections (the
//! plant in `State`, the controller in `Torque`, the observer in `Estimate`; not the monitor,
//! whose queues are deep) has reported the previous one, for at most [`PACE_TICKS_LOCKSTEP`] /
//! [`PACE_TICKS_REALTIME`] ticks: the controller keeps one `State` per publisher, so a second
//! bad State sent before it read the first would overwrite it unread. This is pacing only:
//! the tests judge from `summary.json` and `ticks.csv`, never from these reports.
//!
//! It prints one line `adrc-inject: stream=… kind=… mode=… injected=N ticks=… …` and exits 0
//! once `--count` samples are out and reported; 2 with a message when the run has no State
//! within `--timeout-s`, does not come to rest, or ends first.
//!
//! `--other-layout` instead creates (or opens) `<prefix>/state` with a sample type of the same
//! service name but another layout (`adrc_loop::State.v3`, larger), prints
//! `adrc-inject: holding …` and holds it until SIGINT/SIGTERM or `--hold-s`: a real binary
//! started on that prefix must refuse to connect.

use std::io::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use adrc_common::config::{Config, Mode};
use adrc_common::flags;
use adrc_common::gate::{TickGate, Verdict, NEW_EPOCH_MAX_TICK};
use adrc_common::sample::{Estimate, Header, State, Torque};
use adrc_ipc::channel::{Inbox, Outbox};
use adrc_ipc::clock::monotonic_ns;
use adrc_ipc::service::{iceoryx_config, validate_prefix, Progress, Stream};
use adrc_ipc::shell::exit_code;
use adrc_ipc::{LoopNode, Role};
use anyhow::{bail, Context, Result};
use clap::{Parser, ValueEnum};
use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;

/// How long the injector sleeps between polls of its queues.
const POLL: Duration = Duration::from_micros(200);
/// How far below the newest tick an out-of-order sample is.
const OUT_OF_ORDER_BY: u64 = 5;
/// Lockstep: the loop is at rest once nothing new came for this long after the plant stopped
/// and every process answered the newest State (the monitor drains every 2 ms by default).
const QUIET: Duration = Duration::from_millis(3);
/// Lockstep: a stopped loop not at rest within this is stopped again (it comes to rest within
/// ~5 ms here: the monitor's 2 ms drain plus [`QUIET`]).
const REST_WAIT: Duration = Duration::from_millis(100);
/// Lockstep: a loop that has not come to rest within this, however often stopped, is stuck.
const REST_TIMEOUT: Duration = Duration::from_secs(10);
/// Lockstep: ticks after the resumption within which every reporting reader must have reported
/// the sample before the next one goes out anyway. Each reads it at its next input at the
/// latest (the plant: waiting for `Torque(j+1)`; the controller: on `State(j+1)`; the observer:
/// before `Torque(j+1)`) and reports it at its next output, so within 2 ticks; 20 is ten times
/// that.
const PACE_TICKS_LOCKSTEP: u64 = 20;
/// Realtime: the same bound, 0.2 s at 1 kHz: a reader that was not scheduled for that long
/// (this VM stalls processes for ms, not for tenths of seconds) may get the next sample before
/// it read this one.
const PACE_TICKS_REALTIME: u64 = 200;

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
    if args.other_layout {
        return hold_other(&node, args);
    }
    let Some(kind) = args.kind else {
        bail!("--kind is required (unless --other-layout)");
    };
    if args.count == 0 {
        bail!("--count must be at least 1");
    }
    if args.start_tick <= NEW_EPOCH_MAX_TICK {
        // A new epoch is believed near tick 0 (a restarted plant): a future-epoch sample there
        // is a restart by design, not a bad sample.
        bail!("--start-tick must be above {NEW_EPOCH_MAX_TICK}");
    }
    let mut watch = Watch::new(&node)?;
    let lockstep = config.runtime.mode == Mode::Lockstep;
    println!(
        "adrc-inject: subscribed to {} ({})",
        args.prefix,
        if lockstep {
            "lockstep: stops the plant at each injection"
        } else {
            "realtime"
        }
    );
    std::io::stdout().flush()?;
    let horizon = config.scenario.horizon_ticks();
    match args.stream {
        StreamArg::State => {
            let out = node.outbox::<State>(Stream::State, false)?;
            inject(&node, args, kind, lockstep, horizon, &mut watch, &out)
        }
        StreamArg::Torque => {
            let out = node.outbox::<Torque>(Stream::Torque, false)?;
            inject(&node, args, kind, lockstep, horizon, &mut watch, &out)
        }
        StreamArg::Estimate => {
            let out = node.outbox::<Estimate>(Stream::Estimate, false)?;
            inject(&node, args, kind, lockstep, horizon, &mut watch, &out)
        }
    }
}

// ---------------------------------------------------------------------------------------------
// The samples.

/// A sample kind the injector can corrupt.
trait Sample: std::fmt::Debug + Copy + ZeroCopySend + 'static {
    fn header(&self) -> &Header;
    fn header_mut(&mut self) -> &mut Header;
    fn finite(&self) -> bool;
    /// Every float of the sample, in layout order.
    fn floats(&mut self) -> Vec<&mut f64>;
    /// The newest real sample of this stream.
    fn newest(watch: &Watch) -> Option<Self>;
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
    fn floats(&mut self) -> Vec<&mut f64> {
        std::iter::once(&mut self.t_s)
            .chain(self.q.iter_mut())
            .chain(self.omega_rad_s.iter_mut())
            .chain(self.applied_torque_nm.iter_mut())
            .chain(self.disturbance_nm.iter_mut())
            .chain(self.true_q.iter_mut())
            .chain(self.true_omega_rad_s.iter_mut())
            .collect()
    }
    fn newest(watch: &Watch) -> Option<Self> {
        watch.state.sample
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
    fn floats(&mut self) -> Vec<&mut f64> {
        self.torque_nm
            .iter_mut()
            .chain(self.q_d.iter_mut())
            .chain(self.omega_d_rad_s.iter_mut())
            .chain(self.q_err.iter_mut())
            .chain(self.omega_e_rad_s.iter_mut())
            .chain(self.zeta_hat_nm.iter_mut())
            .collect()
    }
    fn newest(watch: &Watch) -> Option<Self> {
        watch.torque.sample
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
    fn floats(&mut self) -> Vec<&mut f64> {
        self.zeta_hat_nm
            .iter_mut()
            .chain(self.eta2.iter_mut())
            .chain(self.omega_e_hat_rad_s.iter_mut())
            .collect()
    }
    fn newest(watch: &Watch) -> Option<Self> {
        watch.estimate.sample
    }
}

/// NaN, +Inf, −Inf for `which` = 0, 1, 2 (mod 3).
fn non_finite(which: u64) -> f64 {
    match which % 3 {
        0 => f64::NAN,
        1 => f64::INFINITY,
        _ => f64::NEG_INFINITY,
    }
}

/// Poisons one float of `s`: over 3·F samples (F floats) every field gets NaN, +Inf and −Inf.
fn poison<T: Sample>(s: &mut T, n: u64) {
    let mut fields = s.floats();
    let f = fields.len() as u64;
    *fields[(n % f) as usize] = non_finite(n + n / f);
}

/// The malformed copy of `template`: `n` is the how-manyth sample of this kind (it varies the
/// poison), `seen` the newest tick every reader has accepted (the monitor's progress).
fn corrupt<T: Sample>(template: T, kind: Kind, n: u64, seen: u64) -> T {
    let mut s = template;
    let h = *template.header();
    match kind {
        Kind::Nan => {
            s.header_mut().tick = h.tick + 1;
            poison(&mut s, n);
        }
        Kind::OutOfOrder => {
            s.header_mut().tick = h.tick.saturating_sub(OUT_OF_ORDER_BY).min(seen);
        }
        Kind::WrongEpoch => {
            s.header_mut().epoch = h.epoch.saturating_sub(1);
            s.header_mut().tick = h.tick + 1;
        }
        Kind::FutureEpoch => {
            s.header_mut().epoch = h.epoch + 1;
            s.header_mut().tick = h.tick + 1;
        }
        Kind::Duplicate => return s,
    }
    s.header_mut().publish_ns = monotonic_ns();
    s
}

// ---------------------------------------------------------------------------------------------
// What the injector sees of the loop.

/// The newest sample of a stream that passed the admission rules of the processes. The
/// injector's own samples come back on its subscriber too; they are never templates: the gate
/// refuses every kind but the duplicate, which equals its original.
struct Newest<T> {
    gate: TickGate,
    sample: Option<T>,
}

impl<T: Sample> Newest<T> {
    fn new() -> Self {
        Newest {
            gate: TickGate::new(),
            sample: None,
        }
    }

    /// Takes what `inbox` holds; returns how many new samples were admitted.
    fn drain(&mut self, inbox: &Inbox<T>) -> Result<usize> {
        let mut admitted = 0;
        inbox.drain(|s| {
            let h = *s.header();
            if !matches!(
                self.gate.admit(h.epoch, h.tick, s.finite()),
                Verdict::Reject(_)
            ) {
                self.sample = Some(s);
                admitted += 1;
            }
        })?;
        Ok(admitted)
    }
}

/// A process that reads a stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Reader {
    Plant,
    Controller,
    Observer,
    Monitor,
}

impl Reader {
    fn name(self) -> &'static str {
        match self {
            Reader::Plant => "plant",
            Reader::Controller => "controller",
            Reader::Observer => "observer",
            Reader::Monitor => "monitor",
        }
    }
}

/// The loop as the injector sees it: the newest real sample of every stream and the monitor's
/// progress.
struct Watch {
    states: Inbox<State>,
    torques: Inbox<Torque>,
    estimates: Inbox<Estimate>,
    progress: Inbox<Progress>,
    state: Newest<State>,
    torque: Newest<Torque>,
    estimate: Newest<Estimate>,
    /// The monitor's last recorded (epoch, tick).
    recorded: Option<(u64, u64)>,
}

impl Watch {
    fn new(node: &LoopNode) -> Result<Watch> {
        Ok(Watch {
            states: node.inbox::<State>(Stream::State, 16, false)?,
            torques: node.inbox::<Torque>(Stream::Torque, 16, false)?,
            estimates: node.inbox::<Estimate>(Stream::Estimate, 16, false)?,
            progress: node.inbox::<Progress>(Stream::Progress, 1, false)?,
            state: Newest::new(),
            torque: Newest::new(),
            estimate: Newest::new(),
            recorded: None,
        })
    }

    /// Takes everything queued; true when something new arrived.
    fn poll(&mut self) -> Result<bool> {
        let mut new = self.state.drain(&self.states)?
            + self.torque.drain(&self.torques)?
            + self.estimate.drain(&self.estimates)?;
        let recorded = &mut self.recorded;
        self.progress.drain(|p| {
            if *recorded != Some((p.epoch, p.tick)) {
                *recorded = Some((p.epoch, p.tick));
                new += 1;
            }
        })?;
        Ok(new > 0)
    }

    /// The plant's current epoch and newest tick.
    fn now(&self) -> Option<(u64, u64)> {
        self.state.sample.map(|s| (s.header.epoch, s.header.tick))
    }

    /// The newest tick of a sample of the current epoch.
    fn tick_of(&self, h: Option<Header>) -> Option<u64> {
        let (epoch, _) = self.now()?;
        h.filter(|h| h.epoch == epoch).map(|h| h.tick)
    }

    /// The newest tick the monitor has recorded in the current epoch.
    fn monitor_tick(&self) -> Option<u64> {
        let (epoch, _) = self.now()?;
        self.recorded.filter(|r| r.0 == epoch).map(|r| r.1)
    }

    /// The rejections `reader` reported in its newest sample; `None` for the monitor (it
    /// publishes no count) or before its first sample.
    fn reported(&self, reader: Reader) -> Option<u64> {
        let h = match reader {
            Reader::Plant => self.state.sample.map(|s| s.header),
            Reader::Controller => self.torque.sample.map(|t| t.header),
            Reader::Observer => self.estimate.sample.map(|e| e.header),
            Reader::Monitor => None,
        };
        h.map(|h| u64::from(h.rejected_samples))
    }

    /// The loop has answered its newest State j: `Torque(j)` (or later: a plant stopped while
    /// publishing `State(j+1)` may have reached the controller but not the injector yet),
    /// the Estimate computed from the newest Torque, and the monitor's row j−1.
    fn at_rest(&self) -> Option<u64> {
        let (_, j) = self.now()?;
        let t = self.tick_of(self.torque.sample.map(|t| t.header))?;
        let e = self.tick_of(self.estimate.sample.map(|e| e.header))?;
        let m = self.monitor_tick()?;
        (t >= j && e > t && m + 1 >= j).then_some(j)
    }
}

// ---------------------------------------------------------------------------------------------
// Holding a lockstep loop.

/// kill(2), for holding the plant.
mod signal {
    pub use libc::{SIGCONT, SIGSTOP};

    /// Sends `sig` to `pid`.
    pub fn send(pid: i32, sig: i32) -> std::io::Result<()> {
        // SAFETY: kill(2) takes two integers and touches no memory of ours.
        if unsafe { libc::kill(pid, sig) } == 0 {
            Ok(())
        } else {
            Err(std::io::Error::last_os_error())
        }
    }
}

/// The pid of the run's plant: the live iceoryx2 node named `plant` on the prefix, whose
/// command line names the prefix (a pid is never taken on the node's word alone).
fn plant_pid(prefix: &str) -> Result<i32> {
    let cfg = iceoryx_config(prefix)?;
    let mut pids = Vec::new();
    Node::<ipc::Service>::list(&cfg, |state| {
        if let NodeState::Alive(view) = state {
            let is_plant = view
                .details()
                .as_ref()
                .is_some_and(|d| d.name().as_str() == Role::Plant.name());
            if is_plant {
                if let Ok(pid) = view.id().pid::<ipc::Service>() {
                    pids.push(pid.value());
                }
            }
        }
        CallbackProgression::Continue
    })
    .map_err(|e| anyhow::anyhow!("listing the nodes of {prefix}: {e:?}"))?;
    let [pid] = pids[..] else {
        bail!("expected one live plant node on {prefix}, found pids {pids:?}");
    };
    let cmdline = std::fs::read(format!("/proc/{pid}/cmdline"))
        .with_context(|| format!("reading /proc/{pid}/cmdline"))?;
    if !cmdline.split(|&b| b == 0).any(|a| a == prefix.as_bytes()) {
        bail!(
            "process {pid} holds the plant node of {prefix} but its command line does not name it"
        );
    }
    Ok(pid)
}

/// The plant, stopped until this is dropped (then continued, also on every error path).
struct Stopped {
    pid: i32,
}

impl Stopped {
    fn new(pid: i32) -> Result<Stopped> {
        signal::send(pid, signal::SIGSTOP)
            .with_context(|| format!("SIGSTOP to the plant {pid}"))?;
        Ok(Stopped { pid })
    }
}

impl Drop for Stopped {
    fn drop(&mut self) {
        if let Err(e) = signal::send(self.pid, signal::SIGCONT) {
            eprintln!(
                "adrc-inject: warning: SIGCONT to the plant {}: {e}",
                self.pid
            );
        }
    }
}

/// Waits, with the plant stopped, until the loop is at rest ([`Watch::at_rest`]) and nothing
/// new came for [`QUIET`]; returns the newest tick j, or `None` when it is not at rest within
/// [`REST_WAIT`].
fn come_to_rest(watch: &mut Watch) -> Result<Option<u64>> {
    let started = Instant::now();
    let mut changed = Instant::now();
    loop {
        if watch.poll()? {
            changed = Instant::now();
        }
        if let Some(j) = watch.at_rest().filter(|_| changed.elapsed() >= QUIET) {
            return Ok(Some(j));
        }
        if started.elapsed() > REST_WAIT {
            return Ok(None);
        }
        std::thread::sleep(POLL);
    }
}

/// Stops the plant with the loop at rest at its newest tick j. A plant stopped halfway through
/// publishing a State (iceoryx2 delivers to one subscriber after the other: some readers have
/// it, the controller perhaps not) cannot come to rest: it is let go on until its next State
/// and stopped again. Returns the stopped plant, j and how many stops it took.
fn stop_at_rest(pid: i32, watch: &mut Watch) -> Result<(Stopped, u64, u32)> {
    let started = Instant::now();
    let mut stops = 0;
    loop {
        let stopped = Stopped::new(pid)?;
        stops += 1;
        if let Some(j) = come_to_rest(watch)? {
            return Ok((stopped, j, stops));
        }
        if started.elapsed() > REST_TIMEOUT {
            bail!(
                "the stopped loop did not come to rest within {REST_TIMEOUT:?} ({stops} stops): \
                 newest State {:?}, Torque {:?}, Estimate {:?}, monitor row {:?}",
                watch.now().map(|n| n.1),
                watch.tick_of(watch.torque.sample.map(|t| t.header)),
                watch.tick_of(watch.estimate.sample.map(|e| e.header)),
                watch.monitor_tick()
            );
        }
        let before = watch.now();
        drop(stopped);
        let resumed = Instant::now();
        while watch.now() == before && resumed.elapsed() < REST_WAIT {
            watch.poll()?;
            std::thread::sleep(POLL);
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Injecting.

/// The readers of a stream.
fn readers(stream: StreamArg) -> &'static [Reader] {
    match stream {
        StreamArg::State => &[Reader::Controller, Reader::Monitor],
        StreamArg::Torque => &[Reader::Plant, Reader::Observer, Reader::Monitor],
        StreamArg::Estimate => &[Reader::Controller, Reader::Monitor],
    }
}

/// Readers that have not yet reported the `injected` samples (over their counts `base` before
/// the first one).
fn unreported(watch: &Watch, stream: StreamArg, base: &[u64], injected: u64) -> Vec<String> {
    readers(stream)
        .iter()
        .zip(base)
        .filter_map(|(r, b)| {
            let n = watch.reported(*r)?;
            (n < b + injected)
                .then(|| format!("{} ({} of {injected})", r.name(), n.saturating_sub(*b)))
        })
        .collect()
}

fn inject<T: Sample>(
    node: &LoopNode,
    args: &Args,
    kind: KindArg,
    lockstep: bool,
    horizon: u64,
    watch: &mut Watch,
    out: &Outbox<T>,
) -> Result<()> {
    let stream = args.stream.name();
    let pace_ticks = if lockstep {
        PACE_TICKS_LOCKSTEP
    } else {
        PACE_TICKS_REALTIME
    };
    let started = Instant::now();
    let timeout = Duration::from_secs_f64(args.timeout_s);
    let mut plant: Option<i32> = None;
    let mut injected: u64 = 0;
    let mut of_kind = [0u64; 5];
    let mut at_ticks: Vec<u64> = Vec::new();
    let mut epoch = 0;
    let mut base: Vec<u64> = Vec::new();
    // The tick at which the last sample went out, while its reports are awaited.
    let mut awaiting: Option<u64> = None;
    let mut unconfirmed: Vec<String> = Vec::new();
    // Lockstep: stops that did not find the loop at rest (see `stop_at_rest`).
    let mut restops: u64 = 0;
    let mut next_due = args.start_tick;
    // Why the last due sample could not go out yet.
    let mut held_up: Option<&str> = None;
    let (mut min_reached, mut max_reached) = (usize::MAX, 0);
    // The injector's own subscriber of the target stream receives its samples too.
    let own = 1;
    loop {
        if node.termination_requested() {
            bail!("interrupted after {injected} of {} samples", args.count);
        }
        watch.poll()?;
        let Some((e, k)) = watch.now() else {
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
        if let Some(at) = awaiting {
            let missing = unreported(watch, args.stream, &base, injected);
            if missing.is_empty() {
                awaiting = None;
            } else if k >= at + pace_ticks {
                unconfirmed.push(format!("#{injected}@{at}: {}", missing.join(", ")));
                awaiting = None;
            }
        }
        let end = watch
            .state
            .sample
            .is_some_and(|s| s.header.flags & flags::END_OF_RUN != 0);
        if injected == args.count && awaiting.is_none() {
            break;
        }
        if end {
            bail!(
                "the run ended (END_OF_RUN at tick {k}) after {injected} of {} samples{}",
                args.count,
                match awaiting {
                    Some(_) => format!(
                        "; the last one not reported by {}",
                        unreported(watch, args.stream, &base, injected).join(", ")
                    ),
                    None => String::new(),
                }
            );
        }
        if injected == args.count || awaiting.is_some() || k < next_due {
            std::thread::sleep(POLL);
            continue;
        }
        if k + 2 * pace_ticks > horizon {
            bail!(
                "tick {k} of {horizon}: too late for sample {} of {} (a longer horizon or a \
                 smaller --count/--every){}",
                injected + 1,
                args.count,
                held_up.map_or(String::new(), |w| format!("; held up by {w}"))
            );
        }
        let the_kind = kind.nth(injected);
        let nth = of_kind[the_kind as usize];

        // Lockstep: hold the plant until the sample is out.
        let stopped = if lockstep {
            let pid = match plant {
                Some(p) => p,
                None => *plant.insert(plant_pid(&args.prefix)?),
            };
            let (s, _, n) = stop_at_rest(pid, watch)?;
            restops += u64::from(n - 1);
            Some(s)
        } else {
            // Mid-tick: the loop has answered State(k); the sample lands between two ticks.
            let seen_ns = watch.state.sample.map_or(0, |s| s.header.publish_ns);
            let at = seen_ns + args.offset_us * 1000;
            let now = monotonic_ns();
            if at > now {
                std::thread::sleep(Duration::from_nanos(at - now));
            }
            watch.poll()?;
            None
        };
        let (now_epoch, j) = watch.now().unwrap_or((e, k));
        let Some(template) = T::newest(watch).filter(|t| t.header().epoch == now_epoch) else {
            held_up = Some("no sample of the stream in the current epoch yet");
            drop(stopped);
            std::thread::sleep(POLL);
            continue;
        };
        let Some(seen) = watch.monitor_tick() else {
            held_up = Some("no progress of the monitor in the current epoch yet");
            drop(stopped);
            std::thread::sleep(POLL);
            continue;
        };
        if base.is_empty() {
            base = readers(args.stream)
                .iter()
                .map(|r| watch.reported(*r).unwrap_or(0))
                .collect();
        }
        let sample = corrupt(template, the_kind, nth, seen);
        let reached = out.send(&sample)?;
        drop(stopped);
        let others = reached.saturating_sub(own);
        min_reached = min_reached.min(others);
        max_reached = max_reached.max(others);
        epoch = e;
        at_ticks.push(j);
        of_kind[the_kind as usize] += 1;
        injected += 1;
        awaiting = Some(j);
        next_due = j + args.every;
    }
    let ticks: Vec<String> = at_ticks.iter().map(u64::to_string).collect();
    println!(
        "adrc-inject: stream={stream} kind={} mode={} injected={injected} epoch={epoch} \
         ticks={} min_subscribers={} max_subscribers={max_reached} restops={restops} \
         unconfirmed={}{}",
        kind.name(),
        if lockstep { "lockstep" } else { "realtime" },
        ticks.join(","),
        if min_reached == usize::MAX {
            0
        } else {
            min_reached
        },
        unconfirmed.len(),
        if unconfirmed.is_empty() {
            String::new()
        } else {
            format!(" ({})", unconfirmed.join("; "))
        },
    );
    std::io::stdout().flush()?;
    Ok(())
}

/// A `State` of another layout version: same service name, another type name and size.
#[derive(Debug, Default, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("adrc_loop::State.v3")]
struct StateV3 {
    header: Header,
    t_s: f64,
    q: [f64; 4],
    omega_rad_s: [f64; 3],
    applied_torque_nm: [f64; 3],
    disturbance_nm: [f64; 3],
    /// What made it another version: a field the real layout does not have.
    thrust_n: f64,
    prev_loop_latency_ns: u64,
    tick_lateness_ns: u64,
}

fn hold_other(node: &LoopNode, args: &Args) -> Result<()> {
    if args.stream != StreamArg::State {
        bail!("--other-layout is implemented for --stream state only");
    }
    let service = format!("{}/state", args.prefix);
    let _out = node
        .outbox::<StateV3>(Stream::State, false)
        .with_context(|| format!("creating {service} with layout adrc_loop::State.v3"))?;
    println!(
        "adrc-inject: holding {service} with layout adrc_loop::State.v3 ({} bytes)",
        std::mem::size_of::<StateV3>()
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

/// One kind of bad sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Nan = 0,
    OutOfOrder = 1,
    WrongEpoch = 2,
    FutureEpoch = 3,
    Duplicate = 4,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum KindArg {
    /// The next tick with a NaN, +Inf or −Inf value (every float field in turn).
    Nan,
    /// A tick 5 below the newest one (and one the monitor has already recorded).
    OutOfOrder,
    /// The next tick, from the epoch before the current one.
    WrongEpoch,
    /// The next tick, from an epoch after the current one (only a plant restart may start
    /// one, near tick 0: a probe of who believes an epoch deep into a run).
    FutureEpoch,
    /// An exact copy of the newest sample.
    Duplicate,
    /// The five kinds in turn.
    All,
}

impl KindArg {
    fn name(self) -> &'static str {
        match self {
            KindArg::Nan => "nan",
            KindArg::OutOfOrder => "out-of-order",
            KindArg::WrongEpoch => "wrong-epoch",
            KindArg::FutureEpoch => "future-epoch",
            KindArg::Duplicate => "duplicate",
            KindArg::All => "all",
        }
    }

    /// The kind of the `n`th sample.
    fn nth(self, n: u64) -> Kind {
        const ALL: [Kind; 5] = [
            Kind::Nan,
            Kind::OutOfOrder,
            Kind::WrongEpoch,
            Kind::FutureEpoch,
            Kind::Duplicate,
        ];
        match self {
            KindArg::Nan => Kind::Nan,
            KindArg::OutOfOrder => Kind::OutOfOrder,
            KindArg::WrongEpoch => Kind::WrongEpoch,
            KindArg::FutureEpoch => Kind::FutureEpoch,
            KindArg::Duplicate => Kind::Duplicate,
            KindArg::All => ALL[(n % 5) as usize],
        }
    }
}

/// Test tool: publishes malformed samples (NaN/Inf, out of order, wrong epoch, duplicate) on a
/// running loop's stream, or holds a stream with another sample layout (--other-layout).
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    /// Run prefix of the loop to inject into.
    #[arg(long)]
    prefix: String,
    /// The stream to publish on.
    #[arg(long, value_enum, default_value = "state")]
    stream: StreamArg,
    /// What is wrong with the samples (required unless --other-layout).
    #[arg(long, value_enum)]
    kind: Option<KindArg>,
    /// How many samples to publish.
    #[arg(long, default_value_t = 50)]
    count: u64,
    /// Publish one sample every this many ticks (at least: each waits for the previous one's
    /// reports).
    #[arg(long, default_value_t = 2)]
    every: u64,
    /// Realtime: publish this long after the State of the tick was published, µs (mid-tick).
    #[arg(long, default_value_t = 400)]
    offset_us: u64,
    /// Start at this tick of the run (after the loop's start-up, when every reader is
    /// connected; above the ticks where a new epoch is believed).
    #[arg(long, default_value_t = 200)]
    start_tick: u64,
    /// Give up when no State arrives within this time, s.
    #[arg(long, default_value_t = 20.0)]
    timeout_s: f64,
    /// The run's config (its mode says whether to hold a lockstep loop; its
    /// monitor_buffer_ticks sizes the services; default: built-in, realtime).
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Create/open `<prefix>/state` with a sample type of another layout version and hold it.
    #[arg(long)]
    other_layout: bool,
    /// With --other-layout: release the service after this many seconds (default: until SIGTERM).
    #[arg(long)]
    hold_s: Option<f64>,
}
