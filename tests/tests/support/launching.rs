//! Starting a loop: through `scripts/launch.sh`, with or without the hot standbys, as the four
//! processes directly (the launcher's own process set), and `sim` as the reference beside it.

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::process::ExitStatus;
use std::time::Duration;

use adrc_common::config::{Config, Law, Mode};

use super::{bin, bin_dir, describe, leftover_files, workspace_dir, Run, ICEORYX_ROOT};

impl Run {
    /// Runs `program args` to completion (bounded by `timeout`) and returns its status.
    pub fn run_tool<I, S>(
        &mut self,
        name: &str,
        program: &Path,
        args: I,
        timeout: Duration,
    ) -> ExitStatus
    where
        I: IntoIterator<Item = S>,
        S: Into<OsString>,
    {
        self.spawn(name, program, args);
        self.wait(name, timeout)
    }

    /// Runs `scripts/launch.sh` on this run's prefix with the release binaries (`--no-build
    /// --bin-dir … --no-figures`), `config` and the `extra` options, into `<run>/launch`, and
    /// fails the test with `what` unless it exits 0. Returns the run directory.
    pub fn launch(
        &mut self,
        config: &Path,
        extra: Vec<OsString>,
        timeout: Duration,
        what: &str,
    ) -> PathBuf {
        let out = self.path("launch");
        self.watch_pid_dir(out.join("pids"));
        let script = workspace_dir().join("scripts/launch.sh");
        assert!(script.is_file(), "{} is missing", script.display());
        let mut args: Vec<OsString> = vec![
            "--config".into(),
            config.into(),
            "--out".into(),
            out.clone().into(),
            "--prefix".into(),
            self.prefix.clone().into(),
            "--no-build".into(),
            "--bin-dir".into(),
            bin_dir().into(),
            "--no-figures".into(),
        ];
        args.extend(extra);
        let status = self.run_tool("launch", &script, args, timeout);
        if !status.success() {
            self.fail(&format!("{what} exited {}", describe(status)));
        }
        out
    }

    /// Runs `sim --config CONFIG --law LAW --out OUT --no-figures`, which must succeed.
    pub fn sim_reference(&mut self, name: &str, config: &Path, law: Law, out: &Path) {
        let sim = bin("sim");
        let args: Vec<OsString> = vec![
            "--config".into(),
            config.into(),
            "--law".into(),
            law.name().into(),
            "--out".into(),
            out.into(),
            "--no-figures".into(),
        ];
        let s = self.run_tool(name, &sim, args, Duration::from_secs(60));
        if !s.success() {
            self.fail(&format!("{name} (sim) failed: {}", describe(s)));
        }
    }
}

/// How long a process may take to bring its node up.
const STARTUP: Duration = Duration::from_secs(20);

/// How each process of the loop is started: the launcher's process set and arguments
/// (`adrc_launch::set`), so that the tests start exactly what `scripts/launch.sh` starts.
fn loop_specs(
    run: &Run,
    config: &Path,
    mode: Mode,
    law: Law,
    out: &Path,
) -> Vec<adrc_launch::supervisor::Spec> {
    let args = adrc_launch::set::RunArgs {
        config: Some(config.to_path_buf()),
        prefix: run.prefix.clone(),
        mode,
        out: out.to_path_buf(),
        law: Some(law),
        figures: false,
        export: true,
        mcap: false,
    };
    adrc_launch::set::ProcessSet::default().specs(
        &bin_dir(),
        &args,
        adrc_launch::set::RestartPolicy::default(),
    )
}

/// Starts the plant's peers directly (no launcher), in the process set's order (monitor,
/// observer, controller). Each one's node must be listed before the next is started, so that
/// the monitor and the observer listen before the plant can publish tick 0.
pub fn start_peers(run: &mut Run, config: &Path, mode: Mode, law: Law, out: &Path) {
    for spec in loop_specs(run, config, mode, law, out) {
        if spec.name == "plant" {
            continue;
        }
        run.spawn(&spec.name, &bin(&spec.name), spec.args);
        run.wait_alive(&spec.name, &spec.name, STARTUP);
    }
    // A live node is not yet a connected port: the launcher's settle before the plant.
    std::thread::sleep(adrc_launch::launch::SETTLE_BEFORE_PLANT);
    // The leftover check at the end of the test is only meaningful if it sees live files.
    let live = leftover_files(&run.prefix);
    let in_shm = live.iter().any(|p| p.starts_with("/dev/shm"));
    let in_root = live.iter().any(|p| p.starts_with(ICEORYX_ROOT));
    if !(in_shm && in_root) {
        run.fail(&format!(
            "leftover_files({}) does not see the live run's files in /dev/shm and {ICEORYX_ROOT}: \
             {live:#?}",
            run.prefix
        ));
    }
}

/// Starts the plant, which starts the run.
pub fn start_plant(run: &mut Run, config: &Path, mode: Mode) {
    let out = run.path("unused");
    let plant = loop_specs(run, config, mode, Law::Adrc, &out)
        .into_iter()
        .find(|s| s.name == "plant")
        .expect("the process set has a plant");
    run.spawn("plant", &bin("plant"), plant.args);
}

/// The four processes of a loop: [`start_peers`], then [`start_plant`].
pub fn start_loop(run: &mut Run, config: &Path, mode: Mode, law: Law, out: &Path) {
    start_peers(run, config, mode, law, out);
    start_plant(run, config, mode);
}

/// Waits for the plant and the monitor to finish (exit 0), then asks the controller and the
/// observer to stop with SIGTERM and checks that they exit 0.
pub fn finish_loop(run: &mut Run, timeout: Duration) {
    run.expect_success("plant", timeout);
    run.expect_success("monitor", timeout);
    run.terminate("controller");
    run.terminate("observer");
    run.expect_success("controller", Duration::from_secs(10));
    run.expect_success("observer", Duration::from_secs(10));
    // A clean exit removes a node's resources; only the prefix's management segment stays
    // (iceoryx2 keeps it, docs/design.md, Waiting and pinning; `cleanup_run` removes it).
    let left: Vec<PathBuf> = leftover_files(&run.prefix)
        .into_iter()
        .filter(|p| !p.to_string_lossy().ends_with(".global_mgmt"))
        .collect();
    if !left.is_empty() {
        run.fail(&format!(
            "every process exited 0, yet iceoryx2 files other than the management segment are \
             left: {left:#?}"
        ));
    }
}

/// `adrc-launch`'s arguments for a run with both hot standbys (`--standby controller,observer`),
/// restarting what fails (a killed replica rejoins as the standby), and `faults`.
#[must_use]
pub fn standby_args<S: AsRef<str>>(faults: &[S]) -> Vec<OsString> {
    let mut extra: Vec<OsString> = vec![
        "--standby".into(),
        "controller,observer".into(),
        "--restart".into(),
        "on-failure".into(),
    ];
    for f in faults {
        extra.extend(["--fault".into(), f.as_ref().into()]);
    }
    extra
}

/// Runs `config` through the launcher with both standbys and `faults`, and `sim` beside it;
/// returns the run and its two directories (launch, sim).
pub fn run_with_standby(tag: &str, config: &Config, faults: &[&str]) -> (Run, PathBuf, PathBuf) {
    let mut run = Run::new(tag);
    let path = run.write_config("config.toml", config);
    let sim = run.path("sim");
    run.sim_reference("sim", &path, Law::Adrc, &sim);
    let out = run.launch(
        &path,
        standby_args(faults),
        Duration::from_secs(120),
        "the standby run",
    );
    (run, out, sim)
}
