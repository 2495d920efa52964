//! `observer`: the ESO (13) as a process: `Torque(k)` → `Estimate(k+1)`, off the critical path.

use std::process::ExitCode;

use adrc_common::replica::Replica;
use adrc_ipc::shell::{exit_code, CommonArgs};
use adrc_observer::{process, Observer};
use anyhow::Result;
use clap::Parser;

fn main() -> ExitCode {
    exit_code("observer", run(&Args::parse()))
}

fn run(args: &Args) -> Result<()> {
    let Some(config) = args.common.config_to_run("observer")? else {
        return Ok(());
    };
    let mut observer = Observer::new(&config)?;
    process::run(&args.common.prefix, &config, args.replica, |torque| {
        observer.on_torque(torque)
    })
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
    /// Which replica this is: `a`, or `b` for the hot standby (its node is `observer-b`, its
    /// Estimate samples say so; docs/design.md, Hot standby).
    #[arg(long, default_value = "a")]
    replica: Replica,
}
