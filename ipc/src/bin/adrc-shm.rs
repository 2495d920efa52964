//! `adrc-shm`: inspects and cleans the iceoryx2 resources of a run prefix.
//!
//! `adrc-shm status --prefix P` lists which roles have a live node; `adrc-shm clean --prefix P`
//! removes what dead nodes of the run left behind and, once no node of the run is alive, its
//! management segment. The launcher calls `clean` after every run, killed processes included.

use std::process::ExitCode;

use adrc_ipc::service::{cleanup_run, liveness};
use adrc_ipc::shell::exit_code;
use anyhow::Result;
use clap::{Parser, Subcommand};

fn main() -> ExitCode {
    exit_code("adrc-shm", run(Args::parse()))
}

fn run(args: Args) -> Result<()> {
    match args.command {
        Command::Status { prefix } => {
            let l = liveness(&prefix)?;
            println!(
                "plant={} controller={} observer={} monitor={}",
                l.plant, l.controller, l.observer, l.monitor
            );
        }
        Command::Clean { prefix } => {
            let n = cleanup_run(&prefix)?;
            if n > 0 {
                println!("adrc-shm: removed the resources of {n} dead node(s) of prefix {prefix}");
            }
        }
    }
    Ok(())
}

/// Inspects and cleans the iceoryx2 shared-memory resources of an adrc-loop run.
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Which roles have a live node under the prefix.
    Status {
        /// The run prefix.
        #[arg(long)]
        prefix: String,
    },
    /// Removes the resources of dead nodes, and the prefix's management segment once no node is alive.
    Clean {
        /// The run prefix.
        #[arg(long)]
        prefix: String,
    },
}
