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
//!
//! [`QUIET`]: hold::QUIET
//! [`PACE_TICKS_LOCKSTEP`]: inject::PACE_TICKS_LOCKSTEP
//! [`PACE_TICKS_REALTIME`]: inject::PACE_TICKS_REALTIME

mod cli;
mod forge;
mod hold;
mod inject;
mod other_layout;
mod watch;

use std::io::Write as _;
use std::process::ExitCode;

use adrc_common::config::{Config, Mode};
use adrc_common::gate::NEW_EPOCH_MAX_TICK;
use adrc_common::sample::{Estimate, State, Torque};
use adrc_ipc::service::{validate_prefix, Stream};
use adrc_ipc::shell::exit_code;
use adrc_ipc::{LoopNode, Role};
use anyhow::{bail, Result};
use clap::Parser;

use cli::{Args, StreamArg};
use inject::inject;
use other_layout::hold_other;
use watch::Watch;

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
