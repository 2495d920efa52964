//! `sim`: runs the paper scenario in one process and writes a run directory.
//!
//! `sim --config config/paper.toml --law adrc --out runs/adrc` writes the run log `run.log`
//! and `config.toml`, then exports the log (`adrc_log::export`, as the monitor's runs are
//! exported) into `ticks.csv`, `summary.json`, the figures and, with `--mcap`, `run.mcap`;
//! `sim --law both` runs both laws
//! and draws the paper's comparison figures; `sim compare ADRC_DIR PD_DIR --out DIR` draws them
//! from two existing runs, read with `adrc_log`'s `ticks.csv` reader; `sim sweep --sweep
//! config/sweep.toml` runs the robustness sweep (docs/robustness.md).

mod sweep_cli;

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use adrc_common::config::{Config, Law};
use adrc_log::export::{self, Options};
use adrc_log::figures::load_run;
use adrc_log::RUN_LOG_FILE;
use adrc_monitor::output;
use anyhow::{Context, Result};
use clap::{Parser, Subcommand, ValueEnum};

fn main() -> ExitCode {
    let args = Args::parse();
    match run(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("sim: error: {e:#}");
            ExitCode::from(2)
        }
    }
}

fn run(args: Args) -> Result<()> {
    match args.command {
        Some(Command::Compare { adrc, pd, out }) => {
            let out = out.unwrap_or_else(|| adrc.parent().unwrap_or(Path::new(".")).to_path_buf());
            return compare(&adrc, &pd, &out);
        }
        Some(Command::Sweep(sweep)) => return sweep_cli::sweep(sweep),
        Some(Command::Figures { run }) => {
            let loaded = load_run(&run)?;
            for f in adrc_figures::render_run(&loaded, &run)? {
                println!("wrote {}", f.display());
            }
            return Ok(());
        }
        None => {}
    }
    let config = match &args.config {
        Some(path) => Config::load(path)?,
        None => Config::default(),
    };
    // Expected with the paper's own gains, so one line by default (the values are in
    // summary.json; --verbose prints them).
    let not_met = adrc_common::proposition2::not_met(&config);
    if args.verbose {
        for n in &not_met {
            eprintln!("sim: note: {n}");
        }
    } else if let Some(line) = adrc_common::proposition2::one_line(&not_met) {
        eprintln!("sim: note: {line} (--verbose for the values)");
    }
    let out = args.out.unwrap_or_else(default_out_dir);
    let laws: Vec<Law> = match args.law {
        Some(LawArg::Adrc) => vec![Law::Adrc],
        Some(LawArg::QuaternionPd) => vec![Law::QuaternionPd],
        Some(LawArg::Both) => vec![Law::Adrc, Law::QuaternionPd],
        None => vec![config.controller.law],
    };
    let both = laws.len() == 2;
    for &law in &laws {
        let dir = if both {
            out.join(law.name())
        } else {
            out.clone()
        };
        run_one(&config, law, &dir, args.no_figures, args.mcap)?;
    }
    if both && !args.no_figures {
        compare(
            &out.join(Law::Adrc.name()),
            &out.join(Law::QuaternionPd.name()),
            &out,
        )?;
    }
    Ok(())
}

fn run_one(config: &Config, law: Law, dir: &Path, no_figures: bool, mcap: bool) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    // The run directory is this run's: a log of an earlier run there is replaced, as the
    // other files are.
    let log = dir.join(RUN_LOG_FILE);
    match std::fs::remove_file(&log) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            return Err(e).with_context(|| format!("cannot replace {}", log.display()));
        }
        _ => {}
    }
    let started = Instant::now();
    adrc_sim::write_run_log(config, law, &log)
        .with_context(|| format!("writing {}", log.display()))?;
    let elapsed = started.elapsed();
    output::write_config(dir, config)?;
    let done = export::export(
        dir,
        Options {
            figures: !no_figures,
            mcap,
        },
    )?;
    for w in &done.warnings {
        eprintln!("sim: warning: {w}");
    }
    let s = &done.summary;
    println!(
        "law {}: {} ticks simulated in {:.1} ms",
        s.law,
        s.ticks,
        elapsed.as_secs_f64() * 1e3
    );
    println!("  ISE beta        {:.6e} rad^2 s", s.ise_beta);
    println!(
        "  ISE omega_e     {:.6e} {:.6e} {:.6e} rad^2/s",
        s.ise_omega_e[0], s.ise_omega_e[1], s.ise_omega_e[2]
    );
    if let Some(q) = s.qv_norm_at_0_5s {
        println!("  |qe_v|(0.5 s)   {q:.4e}");
    }
    println!("  |qe_v| final    {:.4e}", s.qv_norm_final);
    println!(
        "  max |torque|    {:.4e} {:.4e} {:.4e} N m (limit {:.1e} {:.1e} {:.1e})",
        s.max_abs_torque_nm[0],
        s.max_abs_torque_nm[1],
        s.max_abs_torque_nm[2],
        s.torque_limit_nm[0],
        s.torque_limit_nm[1],
        s.torque_limit_nm[2]
    );
    println!("  torque bound violations {}", s.torque_bound_violations);
    if !no_figures {
        let figures = done
            .files
            .iter()
            .filter(|f| f.extension().is_some_and(|e| e == "png"))
            .count();
        println!("  {figures} figures");
    }
    println!("  wrote {}", dir.display());
    Ok(())
}

fn compare(adrc: &Path, pd: &Path, out: &Path) -> Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let a = load_run(adrc)?;
    let b = load_run(pd)?;
    let files = adrc_figures::render_comparison(&a, &b, out)?;
    for f in files {
        println!("wrote {}", f.display());
    }
    Ok(())
}

fn default_out_dir() -> PathBuf {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    PathBuf::from(format!("runs/sim-{secs}"))
}

// ---------------------------------------------------------------------------------------------
// Command line.

#[derive(Debug, Clone, Copy, ValueEnum)]
enum LawArg {
    /// The bounded ADRC law (16) with the ESO.
    Adrc,
    /// The comparison law (17).
    QuaternionPd,
    /// Both, into DIR/adrc and DIR/quaternion-pd, plus the comparison figures in DIR (DIR: --out).
    Both,
}

/// Runs the attitude-control scenario of the paper in one process (no IPC) and writes
/// run.log, config.toml, and from the log ticks.csv, summary.json and the figures into a run
/// directory.
#[derive(Debug, Parser)]
#[command(version, args_conflicts_with_subcommands = true)]
struct Args {
    /// TOML configuration (default: the paper scenario, as in config/paper.toml).
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Control law (default: `controller.law` of the config).
    #[arg(long, value_enum)]
    law: Option<LawArg>,
    /// Run directory to write (default: runs/sim-UNIXTIME).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Skip drawing the figures.
    #[arg(long)]
    no_figures: bool,
    /// Also write run.mcap into the run directory (the run for Foxglove; see docs/outputs.md).
    #[arg(long)]
    mcap: bool,
    /// Print each unmet condition of Proposition 2 with its values (default: one line).
    #[arg(long, short)]
    verbose: bool,
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Redraws the figures (3-6) of an existing run directory (from sim or the monitor).
    Figures {
        /// The run directory (holding ticks.csv and summary.json).
        run: PathBuf,
    },
    /// Draws the paper's comparison figures (3, 4, 6, 7, 8) from an adrc and a quaternion-pd run.
    Compare {
        /// Run directory of the adrc run.
        adrc: PathBuf,
        /// Run directory of the quaternion-pd run.
        pd: PathBuf,
        /// Where to write the figures (default: the parent of the adrc run).
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
    },
    /// Runs a robustness sweep: named variations of the configuration (model error, gyro,
    /// delay, actuators, observer), each with both laws, in parallel; writes sweep.csv,
    /// sweep.md and one figure per parameter (docs/robustness.md).
    Sweep(sweep_cli::SweepArgs),
}
