//! Command line: the arguments, the streams and the kinds of bad sample as the user names them.
//! Kept apart so that `--help` and the parsing are read in one place.

use std::path::PathBuf;

use clap::{Parser, ValueEnum};

use crate::forge::Kind;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub(crate) enum StreamArg {
    /// `State` (read by the controller and the monitor).
    State,
    /// `Torque` (read by the plant, the observer and the monitor).
    Torque,
    /// `Estimate` (read by the controller and the monitor).
    Estimate,
}

impl StreamArg {
    pub(crate) fn name(self) -> &'static str {
        match self {
            StreamArg::State => "state",
            StreamArg::Torque => "torque",
            StreamArg::Estimate => "estimate",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub(crate) enum KindArg {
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
    pub(crate) fn name(self) -> &'static str {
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
    pub(crate) fn nth(self, n: u64) -> Kind {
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
pub(crate) struct Args {
    /// Run prefix of the loop to inject into.
    #[arg(long)]
    pub(crate) prefix: String,
    /// The stream to publish on.
    #[arg(long, value_enum, default_value = "state")]
    pub(crate) stream: StreamArg,
    /// What is wrong with the samples (required unless --other-layout).
    #[arg(long, value_enum)]
    pub(crate) kind: Option<KindArg>,
    /// How many samples to publish.
    #[arg(long, default_value_t = 50)]
    pub(crate) count: u64,
    /// Publish one sample every this many ticks (at least: each waits for the previous one's
    /// reports).
    #[arg(long, default_value_t = 2)]
    pub(crate) every: u64,
    /// Realtime: publish this long after the State of the tick was published, µs (mid-tick).
    #[arg(long, default_value_t = 400)]
    pub(crate) offset_us: u64,
    /// Start at this tick of the run (after the loop's start-up, when every reader is
    /// connected; above the ticks where a new epoch is believed).
    #[arg(long, default_value_t = 200)]
    pub(crate) start_tick: u64,
    /// Give up when no State arrives within this time, s.
    #[arg(long, default_value_t = 20.0)]
    pub(crate) timeout_s: f64,
    /// The run's config (its mode says whether to hold a lockstep loop; its
    /// monitor_buffer_ticks sizes the services; default: built-in, realtime).
    #[arg(long, value_name = "FILE")]
    pub(crate) config: Option<PathBuf>,
    /// Create/open `<prefix>/state` with a sample type of another layout version and hold it.
    #[arg(long)]
    pub(crate) other_layout: bool,
    /// With --other-layout: release the service after this many seconds (default: until SIGTERM).
    #[arg(long)]
    pub(crate) hold_s: Option<f64>,
}
