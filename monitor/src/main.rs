//! `monitor`: records a multi-process run. It drains the State, Torque and Estimate queues on a
//! timer (never per sample, so it never slows the loop), appends every sample to the run log
//! `run.log`, keeps the live bookkeeping (status line, torque bounds, faults, the other
//! processes' liveness), publishes its progress (lockstep flow control) and, at the end of the
//! run or on SIGINT/SIGTERM, runs `adrc-log export` on the run directory. A monitor started on
//! a run directory that already holds a run log continues it.
//!
//! All of that is [`adrc_monitor::session`]'s; this shell parses the command line and maps the
//! result to the exit code.

use std::path::PathBuf;
use std::process::ExitCode;

use adrc_ipc::shell::{exit_code, CommonArgs};
use adrc_monitor::session::{run_session, Options};
use anyhow::Result;
use clap::Parser;

fn main() -> ExitCode {
    exit_code("monitor", run(Args::parse()))
}

fn run(args: Args) -> Result<()> {
    let Some(config) = args.common.config_to_run("monitor")? else {
        return Ok(());
    };
    let options = Options {
        prefix: args.common.prefix,
        out: args.out,
        no_figures: args.no_figures,
        no_export: args.no_export,
        mcap: args.mcap,
    };
    run_session(&config, &options).map(|_| ())
}

// ---------------------------------------------------------------------------------------------
// Command line.

/// The monitor process: records every sample of a run into the run directory's run.log,
/// checks the torque bounds and the processes' liveness as the samples arrive, prints a
/// status line every `runtime.status_interval_s` and, at the end, has `adrc-log export` write
/// ticks.csv, timing.csv, the latency histograms, summary.json and the figures from the log.
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    #[command(flatten)]
    common: CommonArgs,
    /// Run directory to write (an existing ticks.csv/timing.csv there is continued).
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Skip drawing the figures.
    #[arg(long)]
    no_figures: bool,
    /// Leave the run log unexported at the end (a benchmark exports it after its measurement,
    /// with `adrc-log export DIR`).
    #[arg(long)]
    no_export: bool,
    /// Have the export also write run.mcap (the run for Foxglove).
    #[arg(long)]
    mcap: bool,
}
