//! The edge every process binary shares: common options, config loading, exit codes.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use adrc_common::config::{Config, Mode};
use clap::ValueEnum;

/// `--mode` on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ModeArg {
    /// The plant paces ticks in real time.
    Realtime,
    /// Deterministic, as fast as the IPC allows.
    Lockstep,
}

/// Options every process takes.
#[derive(Debug, Clone, clap::Args)]
pub struct CommonArgs {
    /// TOML configuration; all processes of a run must read the same file
    /// (default: the built-in paper scenario, as in config/paper.toml).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Run identity: processes see only samples of their own prefix
    /// (1-40 characters of [A-Za-z0-9_-]).
    #[arg(long, default_value = "adrc")]
    pub prefix: String,
    /// Overrides `runtime.mode` of the config.
    #[arg(long, value_enum)]
    pub mode: Option<ModeArg>,
    /// Only validate the configuration (with --mode and --prefix) and exit: 0 if it is valid,
    /// 2 with the field and the constraint if not. Touches no shared memory and no file.
    #[arg(long)]
    pub check_config: bool,
}

impl CommonArgs {
    /// Loads and validates the configuration, with `--mode` applied.
    pub fn load_config(&self) -> anyhow::Result<Config> {
        let mut config = match &self.config {
            Some(path) => Config::load(path)?,
            None => Config::default(),
        };
        if let Some(m) = self.mode {
            config.runtime.mode = match m {
                ModeArg::Realtime => Mode::Realtime,
                ModeArg::Lockstep => Mode::Lockstep,
            };
        }
        crate::service::validate_prefix(&self.prefix)?;
        Ok(config)
    }

    /// [`CommonArgs::load_config`], or `None` after reporting a valid configuration when
    /// `--check-config` was given (the process then exits 0 without starting).
    pub fn config_to_run(&self, role: &str) -> anyhow::Result<Option<Config>> {
        let config = self.load_config()?;
        if self.check_config {
            let file = self
                .config
                .as_ref()
                .map_or("the built-in paper scenario".to_string(), |p| {
                    p.display().to_string()
                });
            println!("{role}: configuration valid: {file}");
            return Ok(None);
        }
        Ok(Some(config))
    }
}

/// Runs a binary's body and maps its outcome to an exit code: 0 on success, 2 with the error
/// chain on stderr otherwise.
pub fn exit_code(role: &str, result: anyhow::Result<()>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{role}: error: {e:#}");
            ExitCode::from(2)
        }
    }
}

/// Prints scheduling warnings (pinning, SCHED_FIFO, mlockall refused) for `role`.
pub fn warn_all(role: &str, warnings: &[String]) {
    for w in warnings {
        eprintln!("{role}: warning: {w}");
    }
}

/// The test fault `corrupt` (docs/faults.md): after SIGUSR1 a replica publishes NaN in place
/// of its output, as a process whose computation went wrong would, so that the tests can show
/// its consumers reject it and the other replica serve. Nothing else sends SIGUSR1 to the
/// loop's processes.
#[derive(Debug, Clone)]
pub struct Corruption(Arc<AtomicBool>);

impl Corruption {
    /// Starts listening for SIGUSR1.
    ///
    /// # Errors
    /// When the handler cannot be installed.
    pub fn on_sigusr1() -> anyhow::Result<Corruption> {
        let flag = Arc::new(AtomicBool::new(false));
        signal_hook::flag::register(signal_hook::consts::SIGUSR1, Arc::clone(&flag))?;
        Ok(Corruption(flag))
    }

    /// Whether the outputs are to be corrupted from now on.
    #[must_use]
    pub fn active(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }
}
