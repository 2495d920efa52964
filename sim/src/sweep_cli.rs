//! `sim sweep`: the robustness sweep from the command line (docs/robustness.md).

use std::io::{IsTerminal as _, Write as _};
use std::path::PathBuf;
use std::time::Instant;

use adrc_common::config::Config;
use adrc_sim::sweep::run::{run_sweep, Finished, ProcessOptions, Via};
use adrc_sim::sweep::{write_outputs, Sweep};
use anyhow::{Context, Result};
use clap::{Args, ValueEnum};

/// Where each case of the sweep runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub(crate) enum ViaArg {
    /// In this process, one simulation per worker thread.
    InProcess,
    /// Each case through the process set in lockstep (adrc-launch), on its own prefix.
    Processes,
}

/// The options of `sim sweep`.
#[derive(Debug, Args)]
pub(crate) struct SweepArgs {
    /// The base configuration every case starts from (default: the paper scenario).
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// The sweep file: parameters, values, laws (e.g. config/sweep.toml).
    #[arg(long, value_name = "SWEEP.toml")]
    sweep: PathBuf,
    /// Where sweep.csv, sweep.md and the figures go (default: runs/sweep-UNIXTIME).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Runs at once (default: one per CPU in process, 1 through the processes, whose set
    /// already keeps two CPUs busy).
    #[arg(long, value_name = "N")]
    jobs: Option<usize>,
    /// Run each case in this process or through the process set in lockstep.
    #[arg(long, value_enum, default_value = "in-process")]
    via: ViaArg,
    /// With --via processes: where adrc-launch and the loop's binaries are (default: this
    /// executable's directory).
    #[arg(long, value_name = "DIR")]
    bin_dir: Option<PathBuf>,
    /// With --via processes: the run of case N with law L (adrc or pd) uses the iceoryx2
    /// prefix P-cN-L (default P: sweep-PID).
    #[arg(long, value_name = "P")]
    prefix: Option<String>,
    /// With --via processes: keep each run's directory under DIR/processes.
    #[arg(long)]
    keep_runs: bool,
    /// Skip drawing the figures.
    #[arg(long)]
    no_figures: bool,
}

/// Runs the sweep and writes its files.
pub(crate) fn sweep(args: SweepArgs) -> Result<()> {
    let base = match &args.config {
        Some(path) => Config::load(path)?,
        None => Config::default(),
    };
    let sweep = Sweep::load(&args.sweep, &base)?;
    let out = args.out.unwrap_or_else(|| {
        let secs = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_secs())
            .unwrap_or(0);
        PathBuf::from(format!("runs/sweep-{secs}"))
    });
    let via = match args.via {
        ViaArg::InProcess => Via::InProcess,
        ViaArg::Processes => {
            let bin_dir = match args.bin_dir {
                Some(dir) => dir,
                None => std::env::current_exe()
                    .context("cannot find this executable's directory (give --bin-dir)")?
                    .parent()
                    .map(PathBuf::from)
                    .unwrap_or_default(),
            };
            let prefix = args
                .prefix
                .unwrap_or_else(|| format!("sweep-{}", std::process::id()));
            Via::Processes(ProcessOptions {
                bin_dir,
                prefix,
                work_dir: out.join("processes"),
                keep_runs: args.keep_runs,
            })
        }
    };
    let jobs = args.jobs.unwrap_or_else(|| match via {
        Via::InProcess => std::thread::available_parallelism().map_or(1, usize::from),
        Via::Processes(_) => 1,
    });
    if jobs == 0 {
        anyhow::bail!("--jobs must be at least 1");
    }
    eprintln!(
        "sim sweep: {} cases x {} laws = {} runs, {jobs} at a time, {}",
        sweep.cases.len(),
        sweep.laws.len(),
        sweep.runs(),
        match args.via {
            ViaArg::InProcess => "in process",
            ViaArg::Processes => "through the processes (lockstep)",
        }
    );
    let started = Instant::now();
    let tty = std::io::stderr().is_terminal();
    let rows = run_sweep(&sweep, &via, jobs, |f: &Finished<'_>| progress(f, tty))?;
    if tty {
        eprintln!();
    }
    let wall = started.elapsed();
    let base_name = args.config.as_ref().map_or_else(
        || "the paper scenario".to_string(),
        |p| format!("`{}`", p.display()),
    );
    let files = write_outputs(
        &out,
        &sweep,
        &rows,
        &args.sweep.display().to_string(),
        &base_name,
        !args.no_figures,
    )?;
    println!(
        "sim sweep: {} runs in {:.1} s ({jobs} at a time)",
        rows.len(),
        wall.as_secs_f64()
    );
    for f in files {
        println!("  wrote {}", f.display());
    }
    Ok(())
}

fn progress(f: &Finished<'_>, tty: bool) {
    let mut err = std::io::stderr().lock();
    if tty {
        let width = 30;
        let filled = f.done * width / f.total.max(1);
        let _ = write!(
            err,
            "\r[{}{}] {}/{} {:<40}",
            "#".repeat(filled),
            "-".repeat(width - filled),
            f.done,
            f.total,
            format!("{} {}", f.row.law, f.row.case)
        );
        let _ = err.flush();
    } else {
        let _ = writeln!(
            err,
            "sim sweep: [{}/{}] {} {}: ISE β̃ {:.4} rad² s, converged {} ({:.2} s)",
            f.done,
            f.total,
            f.row.law,
            f.row.case,
            f.row.ise_beta,
            if f.row.converged { "yes" } else { "no" },
            f.elapsed.as_secs_f64()
        );
    }
}
