//! `controller`: law (16) (or (17)) as a process: `State(k)` + newest `Estimate` → `Torque(k)`.
//!
//! The loop (which States are answered, what lockstep waits for, the I/O and the waiting) is
//! [`adrc_controller::process::run`]'s; this shell reads the configuration and hands it the law.

use std::process::ExitCode;

use adrc_common::config::Law;
use adrc_common::replica::Replica;
use adrc_controller::{process, Controller};
use adrc_ipc::shell::{exit_code, CommonArgs};
use anyhow::Result;
use clap::{Parser, ValueEnum};

fn main() -> ExitCode {
    exit_code("controller", run(&Args::parse()))
}

fn run(args: &Args) -> Result<()> {
    let Some(config) = args.common.config_to_run("controller")? else {
        return Ok(());
    };
    let law = match args.law {
        Some(LawArg::Adrc) => Law::Adrc,
        Some(LawArg::QuaternionPd) => Law::QuaternionPd,
        None => config.controller.law,
    };
    let mut controller = Controller::new(&config, law)?;
    process::run(
        &args.common.prefix,
        &config,
        law,
        args.replica,
        |state, estimate| controller.on_state(state, estimate),
    )
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum LawArg {
    /// The bounded ADRC law (16) with the ESO feedforward.
    Adrc,
    /// The comparison law (17).
    QuaternionPd,
}

/// The controller process: computes the reference (18), the errors (6) and the bounded torque
/// of law (16) (or law (17)) for every State the plant publishes.
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    #[command(flatten)]
    common: CommonArgs,
    /// Control law (default: `controller.law` of the config).
    #[arg(long, value_enum)]
    law: Option<LawArg>,
    /// Which replica this is: `a`, or `b` for the hot standby (its node is `controller-b`,
    /// its Torque samples say so; docs/design.md, Hot standby).
    #[arg(long, default_value = "a")]
    replica: Replica,
}
