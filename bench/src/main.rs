//! `adrc-bench`: the loop's latency benchmark, in one run (issue 5).
//!
//! * the computation floor: one tick's computation in-process (plant step, ESO, law), ns/tick;
//! * the four-process set over iceoryx2 (the release binaries `plant`, `controller`,
//!   `observer`, `monitor`): lockstep free-running (the maximum closed-loop rate) and
//!   realtime at 1 kHz and 5 kHz, for the wait strategies and pinning layouts of the plan,
//!   each several times interleaved with its loop-shaped floor (`adrc-bench floor-node`: the
//!   same processes without the computation, recorded by the real monitor), as medians with
//!   their spread and their ratios to the floor; CPU % and context switches per process over
//!   one window;
//! * the two-process critical path (plant side, controller side: `adrc-bench loop-peer`)
//!   over iceoryx2 and over Unix domain sockets, alternating, per wait strategy.
//!
//! Writes `bench.json`, `bench.md`, one `.hgrm` per configuration and
//! `latency_percentiles.png` into `--out`. `scripts/bench.sh` builds and runs it.

mod bench;
mod chart;
mod floor;
mod floor_node;
mod peer;
mod plan;
mod plot;
mod procset;
mod repeats;
mod report;
mod transport;

/// The launcher's child processes and signal flag, under the name the modules use.
mod child {
    pub use adrc_launch::child::*;
    pub use adrc_launch::signals::*;
}

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use adrc_common::config::WaitStrategy;
use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand, ValueEnum};

use crate::bench::RunSettings;
use crate::procset::Bins;
use crate::report::{Entry, JSON_FILE, MD_FILE, PNG_FILE};

fn main() -> ExitCode {
    let args = Args::parse();
    let result = match &args.command {
        Some(Command::LoopPeer(p)) => peer::run(p),
        Some(Command::FloorNode(f)) => floor_node::run(f),
        Some(Command::Report { dir }) => rerender(dir),
        None => run_bench(&args.run),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if e.is::<child::Interrupted>() => {
            eprintln!("adrc-bench: interrupted; the processes of the run were stopped");
            ExitCode::from(130)
        }
        Err(e) => {
            eprintln!("adrc-bench: error: {e:#}");
            ExitCode::from(2)
        }
    }
}

fn machine() -> String {
    let cpus = std::thread::available_parallelism().map_or(0, usize::from);
    let model = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|s| s.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let kernel = std::fs::read_to_string("/proc/sys/kernel/osrelease")
        .map(|s| s.trim().to_string())
        .unwrap_or_else(|_| "unknown".into());
    format!("{cpus} CPUs ({model}), Linux {kernel}")
}

/// The 1- and 5-minute load averages.
fn load_average() -> (f64, f64) {
    let text = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    let mut f = text
        .split_whitespace()
        .map(|v| v.parse::<f64>().unwrap_or(0.0));
    (f.next().unwrap_or(0.0), f.next().unwrap_or(0.0))
}

fn run_bench(a: &RunArgs) -> Result<()> {
    child::install_signal_flag();
    let me = std::env::current_exe().context("locating this executable")?;
    let bin_dir = match &a.bin_dir {
        Some(d) => d.clone(),
        None => me
            .parent()
            .map(Path::to_path_buf)
            .context("this executable has no directory")?,
    };
    let bins = Bins { dir: bin_dir, me };
    bins.check()?;
    let prefix_base = a
        .prefix
        .clone()
        .unwrap_or_else(|| format!("bench{}", std::process::id()));
    if prefix_base.len() > 32 {
        bail!("--prefix {prefix_base:?} is longer than 32 characters");
    }
    adrc_ipc::service::validate_prefix(&prefix_base)?;
    let ids: Vec<usize> = core_affinity::get_core_ids()
        .unwrap_or_default()
        .into_iter()
        .map(|c| c.id)
        .collect();
    let best = a
        .best
        .as_deref()
        .map(|b| bench::parse_best(b, ids.len()))
        .transpose()?;
    let (mut jobs, skipped) = plan::plan(a.quick, &ids);
    if let Some(only) = &a.only {
        jobs.retain(|j| plan::job_name(j).contains(only.as_str()));
        if jobs.is_empty() {
            bail!("no configuration's name contains {only:?}");
        }
    }
    if a.list {
        for (i, j) in jobs.iter().enumerate() {
            println!("{:>3} {}", i + 1, plan::job_name(j));
        }
        for s in &skipped {
            println!("  left out: {s}");
        }
        return Ok(());
    }
    let out = match &a.out {
        Some(d) => d.clone(),
        None => {
            let t = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_secs());
            PathBuf::from(format!("runs/bench-{t}"))
        }
    };
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    let machine = machine();
    let load = load_average();
    if load.0 > 0.5 {
        eprintln!(
            "adrc-bench: warning: the load average is {:.2}: other work on this machine will show \
             in the figures",
            load.0
        );
    }
    println!(
        "adrc-bench: {} configurations{} on {machine} -> {}",
        jobs.len(),
        if a.quick { " (quick)" } else { "" },
        out.display()
    );
    for s in &skipped {
        println!("  left out: {s}");
    }
    // The benchmark's own polling stays on the last CPU, where the monitor (and the observer)
    // run in every layout, away from the plant's and the controller's.
    if let Some(&last) = ids.last() {
        if ids.len() > 1 {
            child::pin_self_to(last);
        }
    }
    let settings = RunSettings {
        out: out.clone(),
        bins,
        prefix_base,
        keep_csv: a.keep_csv,
        ids,
        retries: a.retries.unwrap_or(if a.quick { 1 } else { 2 }),
        best,
    };
    let started = std::time::Instant::now();
    let outcome = bench::run(&settings, &jobs, skipped)?;
    let end_load = load_average();
    let machine = format!(
        "{machine}; load average {:.2} at the start, {:.2} at the end",
        load.0, end_load.0
    );
    let command = if a.quick {
        "scripts/bench.sh --quick"
    } else {
        "scripts/bench.sh"
    };
    write_outputs(&out, &outcome.entries, &machine, command, &outcome.skipped)?;
    println!(
        "adrc-bench: {} rows in {:.0} s; wrote {}/{{{JSON_FILE},{MD_FILE},{PNG_FILE},*.hgrm}}",
        outcome.entries.len(),
        started.elapsed().as_secs_f64(),
        out.display()
    );
    if !outcome.failures.is_empty() {
        for (head, e) in &outcome.failures {
            eprintln!("adrc-bench: failed {head}: {e}");
        }
        bail!("{} configurations failed", outcome.failures.len());
    }
    Ok(())
}

fn write_outputs(
    out: &Path,
    entries: &[Entry],
    machine: &str,
    command: &str,
    skipped: &[String],
) -> Result<()> {
    std::fs::write(out.join(JSON_FILE), serde_json::to_string_pretty(entries)?)
        .context("writing bench.json")?;
    let mut md = report::markdown(entries, machine, command);
    if !skipped.is_empty() {
        md.push_str("## Left out\n\n");
        for s in skipped {
            md.push_str(&format!("- {s}\n"));
        }
    }
    std::fs::write(out.join(MD_FILE), md).context("writing bench.md")?;
    let panels = chart::panels(entries, out);
    // The machine without the load averages, which do not fit a title.
    let short = machine.split(';').next().unwrap_or(machine);
    plot::draw(
        &out.join(PNG_FILE),
        &format!("Loop latency percentiles — {short}"),
        &panels,
    )
    .context("drawing the chart")?;
    Ok(())
}

/// `report DIR`: redraws bench.md and the chart from an existing bench.json.
fn rerender(dir: &Path) -> Result<()> {
    let path = dir.join(JSON_FILE);
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let entries: Vec<Entry> =
        serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
    let md = std::fs::read_to_string(dir.join(MD_FILE)).unwrap_or_default();
    let skipped: Vec<String> = md
        .split("## Left out\n\n")
        .nth(1)
        .map(|s| {
            s.lines()
                .filter_map(|l| l.strip_prefix("- ").map(str::to_string))
                .collect()
        })
        .unwrap_or_default();
    let machine = md
        .lines()
        .find_map(|l| l.strip_prefix("Machine: "))
        .map_or_else(machine, |m| m.trim_end().to_string());
    let command = if entries.iter().any(|e| e.group == report::group::LONG) {
        "scripts/bench.sh"
    } else {
        "scripts/bench.sh --quick"
    };
    write_outputs(dir, &entries, &machine, command, &skipped)?;
    println!("adrc-bench: redrew {}", dir.display());
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Command line.

/// A wait strategy on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum WaitArg {
    /// Sleep on an event / in ppoll.
    Block,
    /// Busy-poll.
    Spin,
    /// Poll, then sched_yield.
    Yield,
    /// Spin a budget, then block.
    Hybrid,
}

impl From<WaitArg> for WaitStrategy {
    fn from(w: WaitArg) -> WaitStrategy {
        match w {
            WaitArg::Block => WaitStrategy::Block,
            WaitArg::Spin => WaitStrategy::Spin,
            WaitArg::Yield => WaitStrategy::Yield,
            WaitArg::Hybrid => WaitStrategy::Hybrid,
        }
    }
}

/// A transport on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum TransportArg {
    /// iceoryx2 shared memory (adrc-ipc).
    Iceoryx2,
    /// Unix domain datagram sockets.
    Uds,
}

/// The loop's latency benchmark: the in-process floor, the four-process set over iceoryx2
/// (lockstep, realtime 1 kHz and 5 kHz, every wait strategy and pinning layout), and the
/// critical path over iceoryx2 vs Unix domain sockets, in one run. Writes bench.json,
/// bench.md, latency_percentiles.png and one .hgrm per configuration into --out.
///
/// Every realtime and lockstep configuration runs 5 times (--quick: 3) interleaved with its
/// loop-shaped floor; bench.md gives medians, spreads and the ratios to the floor. The full
/// run takes about 30 minutes on 2 CPUs, --quick about 3. Timing figures depend on what else
/// runs on the machine: run it on an idle one.
#[derive(Debug, Parser)]
#[command(version, args_conflicts_with_subcommands = true)]
struct Args {
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    run: RunArgs,
}

#[derive(Debug, Clone, clap::Args)]
struct RunArgs {
    /// Output directory (default: runs/bench-UNIXTIME).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// A short run (about 3 minutes): fewer configurations, 2 s each, 3 pairs with the floor.
    #[arg(long)]
    quick: bool,
    /// Directory of plant, controller, observer, monitor (default: this executable's).
    #[arg(long, value_name = "DIR")]
    bin_dir: Option<PathBuf>,
    /// Run prefix base: configuration i runs on prefix P-i (default: "bench" and the pid).
    #[arg(long, value_name = "P")]
    prefix: Option<String>,
    /// Keep each run's ticks.csv and timing.csv (large) under DIR/runs/.
    #[arg(long)]
    keep_csv: bool,
    /// Repeat a run up to N times while other work on the machine disturbs it (uses more
    /// than 15 % of a CPU over the run, the hypervisor's steal included, or 40 % in some
    /// second; default 2, with --quick 1); the least disturbed attempt is kept.
    #[arg(long, value_name = "N")]
    retries: Option<u32>,
    /// The configuration of the long "best" runs (`long-*-best`) instead of the sweep's best,
    /// as WAIT:PINNING or PLANT/CONTROLLER/OBSERVER:PINNING, e.g. `yield:monitor-apart`; to
    /// repeat them with `--only long-`.
    #[arg(long, value_name = "WAITS:PINNING")]
    best: Option<String>,
    /// Print the configurations the run would measure (with --quick / --only) and exit.
    #[arg(long)]
    list: bool,
    /// Run only the configurations whose name contains this (e.g. to repeat a suspicious one:
    /// `--only realtime-1khz-yield-shared`); the names are those of bench.json.
    #[arg(long, value_name = "TEXT")]
    only: Option<String>,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Redraws bench.md and latency_percentiles.png from DIR/bench.json and the .hgrm files.
    Report {
        /// A benchmark output directory.
        dir: PathBuf,
    },
    /// One side of the two-process transport loop (started by the benchmark itself).
    #[command(hide = true)]
    LoopPeer(peer::PeerArgs),
    /// One process of the loop-shaped floor: the plant's, controller's or observer's main with
    /// the computation taken out (started by the benchmark itself, beside the real monitor).
    #[command(hide = true)]
    FloorNode(floor_node::FloorNodeArgs),
}
