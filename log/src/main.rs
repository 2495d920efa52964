//! `adrc-log`: writes a run directory's files from its run log (`run.log`).
//!
//! `adrc-log export [--no-figures] [--mcap] RUN_DIR` writes `ticks.csv`, `timing.csv`, the
//! latency histograms and interval logs (multi-process runs), `summary.json`, the figures and,
//! with `--mcap`, `run.mcap` (for Foxglove); `adrc-log summary RUN_DIR`
//! writes `summary.json` only. Both print the run's report. Exit status: 0 done; 1 the log was
//! damaged (a torn or corrupt record) and the valid records before it were exported; 2 nothing
//! could be exported (no run log, another format, a damaged header, no sample) or another
//! error.

use std::path::PathBuf;
use std::process::ExitCode;

use adrc_log::export::{self, Export, Options};
use adrc_log::replay::Origin;
use adrc_monitor::status::report;
use adrc_monitor::summary::Summary;
use anyhow::Result;
use clap::{Parser, Subcommand};

/// The log was damaged; the valid records were exported.
const EXIT_DAMAGED: u8 = 1;
/// Nothing exported.
const EXIT_FAILED: u8 = 2;

fn main() -> ExitCode {
    let args = Args::parse();
    match run(&args) {
        Ok(done) => {
            for w in &done.warnings {
                eprintln!("adrc-log: warning: {w}");
            }
            match done.log.dropped() {
                None => ExitCode::SUCCESS,
                Some(dropped) => {
                    eprintln!(
                        "adrc-log: warning: {}: {dropped}; the valid records before it were \
                         exported (exit {EXIT_DAMAGED}: the log is damaged)",
                        done.dir.join(adrc_log::RUN_LOG_FILE).display()
                    );
                    ExitCode::from(EXIT_DAMAGED)
                }
            }
        }
        Err(e) => {
            eprintln!("adrc-log: error: {e:#}");
            ExitCode::from(EXIT_FAILED)
        }
    }
}

fn run(args: &Args) -> Result<Export> {
    let done = match &args.command {
        Command::Export {
            no_figures,
            mcap,
            run,
        } => export::export(
            run,
            Options {
                figures: !no_figures,
                mcap: *mcap,
            },
        )?,
        Command::Summary { run } => export::export_summary(run)?,
    };
    print!("{}", report(&for_report(&done)));
    for f in &done.files {
        println!("  wrote {}", f.display());
    }
    Ok(done)
}

/// The summary as the report shows it: an in-process run has no `mode` in its summary, the
/// report names it.
fn for_report(done: &Export) -> Summary {
    let mut s = done.summary.clone();
    if done.origin == Origin::InProcess {
        s.mode = Some("in-process".to_string());
    }
    s
}

/// Writes a run directory's files from its run log (run.log): the rows, the summary and the
/// figures are decided by replaying the log as the monitor decided them live.
///
/// Exit status: 0 done; 1 the log was damaged (a torn or corrupt record) and the valid records
/// before it were exported; 2 nothing could be exported (no run log, another format version,
/// a truncated or damaged header, no valid sample) or another error.
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Writes ticks.csv, timing.csv, the latency histograms and interval logs (.hgrm, .hlog:
    /// multi-process runs only), summary.json, the figures and, with --mcap, run.mcap into
    /// RUN_DIR, from RUN_DIR/run.log.
    Export {
        /// Skip drawing the figures.
        #[arg(long)]
        no_figures: bool,
        /// Also write RUN_DIR/run.mcap (the run for Foxglove: one JSON channel per signal,
        /// the timing, the faults and the body attitude as foxglove.FrameTransform).
        #[arg(long)]
        mcap: bool,
        /// The run directory (holding run.log; monitor-state.json, when present, gives the
        /// summary's faults).
        #[arg(value_name = "RUN_DIR")]
        run: PathBuf,
    },
    /// Replays RUN_DIR/run.log and writes only RUN_DIR/summary.json; prints the report.
    Summary {
        /// The run directory (holding run.log).
        #[arg(value_name = "RUN_DIR")]
        run: PathBuf,
    },
}
