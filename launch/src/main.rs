//! `adrc-launch`: one supervised run of the process set (`scripts/launch.sh` builds the
//! binaries when needed and runs this).

use std::path::PathBuf;
use std::process::ExitCode;

use adrc_common::config::{Law, Mode};
use adrc_launch::fault::Fault;
use adrc_launch::launch::{launch, Options, Usage};
use adrc_launch::set::{Restart, RestartPolicy, Role};
use adrc_launch::signals::install_signal_flag;
use clap::{Parser, ValueEnum};

/// Launches the adrc-loop process set (monitor, observer, controller, plant) for one run.
///
/// With no arguments: the paper scenario in realtime at 1 kHz into a fresh run directory
/// runs/<date>-<mode>. Waits for the plant to finish the horizon and the monitor to write its
/// outputs, stops the rest, removes the run's iceoryx2 files, prints the monitor's summary.
///
/// Exit status: 0 on success; 1 when a process failed, no summary was written or a torque bound
/// was violated; 2 on bad usage; 130 on SIGINT (Ctrl-C), 143 on SIGTERM, 129 on SIGHUP
/// (everything is stopped and cleaned up first). Killed outright (SIGKILL), its processes get
/// SIGTERM from the kernel and a guardian removes the run's shared memory.
#[derive(Debug, Parser)]
#[command(
    version,
    args_override_self = true,
    after_help = "scripts/launch.sh takes the same options, and --no-build (it builds the \
                  release binaries first unless given --no-build or --bin-dir)."
)]
struct Args {
    /// TOML configuration (default: the built-in paper scenario, as config/paper.toml).
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Overrides `runtime.mode` of the config.
    #[arg(long, value_enum)]
    mode: Option<ModeArg>,
    /// Run directory (default: a fresh RUNS_DIR/<YYYYmmdd-HHMMSS>-<mode>).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Where fresh run directories go.
    #[arg(long, value_name = "DIR", default_value = "runs")]
    runs_dir: PathBuf,
    /// iceoryx2 prefix of the run (default: adrc-<pid>).
    #[arg(long)]
    prefix: Option<String>,
    /// Overrides `controller.law` of the config.
    #[arg(long, value_enum)]
    law: Option<LawArg>,
    /// Directory of the binaries (default: this executable's).
    #[arg(long, value_name = "DIR")]
    bin_dir: Option<PathBuf>,
    /// The monitor draws no figures.
    #[arg(long)]
    no_figures: bool,
    /// The run directory gets run.mcap too, at the end of the run (the run for Foxglove).
    #[arg(long)]
    mcap: bool,
    /// The process set (default: the built-in one, as config/processes.toml).
    #[arg(long, value_name = "FILE")]
    processes: Option<PathBuf>,
    /// Runs a hot standby of these roles beside them (controller, observer): a second
    /// replica fed the same samples, which serves when the first fails (docs/faults.md).
    #[arg(long, value_name = "ROLES", value_delimiter = ',', value_parser = standby_role)]
    standby: Vec<Role>,
    /// Restart policy of processes without one in the process set.
    #[arg(long, value_enum, default_value = "never")]
    restart: RestartArg,
    /// Delay before a restart after a failure, s.
    #[arg(long, value_name = "S", default_value_t = 0.1)]
    restart_delay: f64,
    /// Restarts after failures at most, per process.
    #[arg(long, value_name = "N", default_value_t = 5)]
    max_restarts: u32,
    /// Inject a fault: kill:NAME@WHEN, freeze:NAME@WHEN+D, restart:NAME@WHEN or
    /// corrupt:NAME@WHEN (a controller or observer, or its standby NAME-b, publishes NaN from
    /// WHEN on). WHEN is T (seconds after the plant's tick 0) or kN (N periods after it); D in s.
    #[arg(long, value_name = "SPEC", action = clap::ArgAction::Append)]
    fault: Vec<Fault>,
    /// Internal: the guardian of a launcher (see the adrc-launch guard module).
    #[arg(long, hide = true)]
    guard: bool,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum ModeArg {
    /// The plant paces ticks in real time.
    Realtime,
    /// Deterministic, as fast as the IPC allows; bit-identical to `sim`.
    Lockstep,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum LawArg {
    /// The bounded ADRC law (16).
    Adrc,
    /// The comparison law (17).
    QuaternionPd,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum RestartArg {
    /// A failed process stays down.
    Never,
    /// A failed process is restarted after --restart-delay, at most --max-restarts times.
    OnFailure,
}

fn main() -> ExitCode {
    let args = Args::parse();
    let prefix = args
        .prefix
        .clone()
        .unwrap_or_else(|| format!("adrc-{}", std::process::id()));
    let exe = std::env::current_exe().unwrap_or_else(|_| PathBuf::from("adrc-launch"));
    if args.guard {
        let out = args.out.clone().unwrap_or_default();
        return match adrc_launch::guard::run(&prefix, &out) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("launch: guardian: error: {e:#}");
                ExitCode::FAILURE
            }
        };
    }
    if !(args.restart_delay.is_finite() && (0.0..=60.0).contains(&args.restart_delay)) {
        eprintln!(
            "launch: error: --restart-delay must be seconds within 0..=60 (got {})",
            args.restart_delay
        );
        return ExitCode::from(2);
    }
    install_signal_flag();
    let opts = Options {
        config: args.config,
        mode: args.mode.map(|m| match m {
            ModeArg::Realtime => Mode::Realtime,
            ModeArg::Lockstep => Mode::Lockstep,
        }),
        out: args.out,
        runs_dir: args.runs_dir,
        prefix,
        law: args.law.map(|l| match l {
            LawArg::Adrc => Law::Adrc,
            LawArg::QuaternionPd => Law::QuaternionPd,
        }),
        bin_dir: args.bin_dir.unwrap_or_else(|| {
            exe.parent()
                .map_or_else(|| PathBuf::from("."), PathBuf::from)
        }),
        figures: !args.no_figures,
        mcap: args.mcap,
        processes: args.processes,
        standby: args.standby,
        restart: RestartPolicy {
            restart: match args.restart {
                RestartArg::Never => Restart::Never,
                RestartArg::OnFailure => Restart::OnFailure,
            },
            max_restarts: args.max_restarts,
            restart_delay_s: args.restart_delay,
        },
        faults: args.fault,
        exe,
    };
    match launch(&opts) {
        Ok(status) => ExitCode::from(status),
        Err(e) if e.is::<Usage>() => {
            eprintln!("launch: error: {e}");
            ExitCode::from(2)
        }
        Err(e) => {
            eprintln!("launch: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// A `--standby` role: the controller or the observer.
fn standby_role(name: &str) -> Result<Role, String> {
    match Role::from_name(name) {
        Some(r) if r.has_standby() => Ok(r),
        _ => Err(format!(
            "`{name}` has no standby: --standby takes controller, observer or both"
        )),
    }
}
