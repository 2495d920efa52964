//! `plant`: the simulated vehicle as a process, and the loop's clock.
//!
//! The loop is [`adrc_plant::process::run`]'s; this shell reads the configuration and hands it
//! the vehicle, [`Plant`] (the attitude dynamics (8)).

use std::process::ExitCode;

use adrc_ipc::shell::{exit_code, CommonArgs};
use adrc_plant::{process, Plant};
use anyhow::Result;
use clap::Parser;

fn main() -> ExitCode {
    exit_code("plant", run(&Args::parse()))
}

fn run(args: &Args) -> Result<()> {
    let Some(config) = args.common.config_to_run("plant")? else {
        return Ok(());
    };
    let plant = Plant::new(&config)?;
    process::run(&args.common.prefix, &config, plant)
}

// ---------------------------------------------------------------------------------------------
// Command line.

/// The plant process: integrates the vehicle's attitude dynamics (8) under the commanded torque,
/// saturated at the actuator limits, and paces the loop (realtime) or steps it (lockstep).
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    #[command(flatten)]
    common: CommonArgs,
}
