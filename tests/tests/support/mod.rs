//! Helpers of the multi-process system tests: binaries, unique run prefixes, run directories,
//! child processes with a watchdog, and a guard that leaves nothing behind.
//!
//! Every wait is bounded: when a timeout expires, or a process of the run dies unexpectedly,
//! the whole process set of the run is SIGKILLed and the test fails with the tails of every log.
//! The [`Run`] guard SIGKILLs whatever is still running when it is dropped (a failed assertion
//! included) and removes the run's iceoryx2 resources, so a failing test leaves nothing in
//! `/dev/shm` or `/tmp/iceoryx2`.
// Each test file that includes this module uses a subset of it.
#![allow(dead_code)]

use std::ffi::OsString;
use std::fmt::Write as _;
use std::fs;
use std::os::unix::process::{CommandExt as _, ExitStatusExt as _};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::{Mutex, MutexGuard, PoisonError};
use std::time::{Duration, Instant};

use adrc_common::config::{Config, Law, Mode};

/// Poll interval of every wait.
const POLL: Duration = Duration::from_millis(5);
/// Lines of each log shown when a test fails.
const TAIL_LINES: usize = 30;
/// iceoryx2's default root path (node and service files; the shared memory is in /dev/shm).
pub const ICEORYX_ROOT: &str = "/tmp/iceoryx2";

/// The release binaries the tests start: `ADRC_BIN_DIR`, or the workspace's `target/release`.
#[must_use]
pub fn bin_dir() -> PathBuf {
    match std::env::var_os("ADRC_BIN_DIR") {
        Some(dir) => PathBuf::from(dir),
        None => PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../target/release")),
    }
}

/// The path of binary `name`; panics with the remedy when it has not been built.
#[must_use]
pub fn bin(name: &str) -> PathBuf {
    let path = bin_dir().join(name);
    assert!(
        path.is_file(),
        "binary {} is missing: the system tests start the release binaries; run scripts/test.sh \
         (it runs `cargo build --release --workspace --bins` first), or point ADRC_BIN_DIR at them",
        path.display()
    );
    path
}

/// The workspace root.
#[must_use]
pub fn workspace_dir() -> PathBuf {
    let tests = Path::new(env!("CARGO_MANIFEST_DIR"));
    tests.parent().unwrap_or(tests).to_path_buf()
}

/// Serialises the system tests of one test binary: the machine has two cores and the processes
/// busy-wait, so two loops at once would only measure each other. Poison-tolerant: a failed
/// test does not fail the ones after it.
pub fn serial() -> MutexGuard<'static, ()> {
    static LOCK: Mutex<()> = Mutex::new(());
    LOCK.lock().unwrap_or_else(PoisonError::into_inner)
}

/// A run prefix unique to this test process and call: `t<pid>-<tag>-<n>`, at most 40 characters
/// of `[A-Za-z0-9-]`. No `_`: iceoryx2 appends `_` to the prefix, so no prefix of ours can be
/// the beginning of another's file names.
#[must_use]
pub fn unique_prefix(tag: &str) -> String {
    static COUNTER: AtomicU32 = AtomicU32::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let tag: String = tag
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '-' })
        .take(16)
        .collect();
    let prefix = format!("t{}-{tag}-{n}", std::process::id());
    assert!(prefix.len() <= 40, "prefix {prefix} too long");
    prefix
}

/// The iceoryx2 files of `prefix` that exist: `/dev/shm/<prefix>_*` and every file below
/// `/tmp/iceoryx2` whose name starts with `<prefix>_` (iceoryx2 keeps node files in
/// per-node-id directories, `nodes/<id>/<prefix>_…`).
#[must_use]
pub fn leftover_files(prefix: &str) -> Vec<PathBuf> {
    let start = format!("{prefix}_");
    let mut found = Vec::new();
    if let Ok(entries) = fs::read_dir("/dev/shm") {
        for e in entries.flatten() {
            if e.file_name().to_string_lossy().starts_with(&start) {
                found.push(e.path());
            }
        }
    }
    fn walk(dir: &Path, start: &str, found: &mut Vec<PathBuf>) {
        let Ok(entries) = fs::read_dir(dir) else {
            return;
        };
        for e in entries.flatten() {
            let path = e.path();
            if e.file_name().to_string_lossy().starts_with(start) {
                found.push(path.clone());
            }
            if e.file_type().is_ok_and(|t| t.is_dir()) {
                walk(&path, start, found);
            }
        }
    }
    walk(Path::new(ICEORYX_ROOT), &start, &mut found);
    found.sort();
    found
}

/// The paper scenario with `horizon_s` and the runtime `mode`.
#[must_use]
pub fn scenario(horizon_s: f64, mode: Mode) -> Config {
    let mut c = Config::default();
    c.scenario.horizon_s = horizon_s;
    c.runtime.mode = mode;
    c
}

/// The `--mode` / `--law` spellings.
#[must_use]
pub fn mode_arg(mode: Mode) -> &'static str {
    match mode {
        Mode::Realtime => "realtime",
        Mode::Lockstep => "lockstep",
    }
}

/// The last `n` lines of a file (or why it cannot be read).
#[must_use]
pub fn tail(path: &Path, n: usize) -> String {
    match fs::read(path) {
        Ok(bytes) => {
            let text = String::from_utf8_lossy(&bytes);
            let lines: Vec<&str> = text.lines().collect();
            lines[lines.len().saturating_sub(n)..].join("\n")
        }
        Err(e) => format!("<cannot read: {e}>"),
    }
}

/// Compares two files byte for byte; on a difference panics with the first differing line
/// (1-based) and both lines.
pub fn assert_same_bytes(actual: &Path, expected: &Path) {
    let a = fs::read(actual).unwrap_or_else(|e| panic!("cannot read {}: {e}", actual.display()));
    let b =
        fs::read(expected).unwrap_or_else(|e| panic!("cannot read {}: {e}", expected.display()));
    if a == b {
        return;
    }
    let (ta, tb) = (String::from_utf8_lossy(&a), String::from_utf8_lossy(&b));
    let (la, lb): (Vec<&str>, Vec<&str>) = (ta.lines().collect(), tb.lines().collect());
    let first = (0..la.len().max(lb.len()))
        .find(|&i| la.get(i) != lb.get(i))
        .unwrap_or(la.len().min(lb.len()));
    panic!(
        "{} ({} lines, {} bytes) differs from {} ({} lines, {} bytes); first difference at line {}:\n  \
         actual:   {}\n  expected: {}",
        actual.display(),
        la.len(),
        a.len(),
        expected.display(),
        lb.len(),
        b.len(),
        first + 1,
        la.get(first).unwrap_or(&"<end of file>"),
        lb.get(first).unwrap_or(&"<end of file>"),
    );
}

/// Reads and parses a JSON file.
#[must_use]
pub fn read_json(path: &Path) -> serde_json::Value {
    let text =
        fs::read_to_string(path).unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{} is not JSON: {e}", path.display()))
}

/// One child process of a run.
#[derive(Debug)]
struct Proc {
    name: String,
    child: Child,
    stdout: PathBuf,
    stderr: PathBuf,
    status: Option<ExitStatus>,
    /// Its exit status was handed to the test (which judges it), so it no longer counts as an
    /// unexpected death.
    settled: bool,
}

impl Proc {
    fn poll(&mut self) -> Option<ExitStatus> {
        if self.status.is_none() {
            if let Ok(Some(s)) = self.child.try_wait() {
                self.status = Some(s);
            }
        }
        self.status
    }

    /// SIGKILLs the process group (the child and whatever it started), then reaps the child.
    fn kill(&mut self) {
        if self.poll().is_none() {
            // The child leads its own process group (`process_group(0)`) and has not been reaped,
            // so the group id is still ours.
            let pgid = self.child.id() as libc::pid_t;
            // SAFETY: kill(2) with a negative pid signals that process group; no memory involved.
            unsafe {
                libc::kill(-pgid, libc::SIGKILL);
            }
            let _ = self.child.kill();
            self.status = self.child.wait().ok();
        }
    }
}

/// Describes an exit status: `exit 2` or `signal 9`.
#[must_use]
pub fn describe(status: ExitStatus) -> String {
    match (status.code(), status.signal()) {
        (Some(c), _) => format!("exit {c}"),
        (None, Some(s)) => format!("signal {s}"),
        _ => format!("{status:?}"),
    }
}

/// A test's run: its prefix, its directory, its processes. Dropping it SIGKILLs every process
/// still running and cleans the prefix's iceoryx2 resources.
#[derive(Debug)]
pub struct Run {
    /// The run prefix (`--prefix`).
    pub prefix: String,
    /// `target/test-runs/<prefix>/`: configs, logs, outputs.
    pub dir: PathBuf,
    procs: Vec<Proc>,
    /// Directories of pid files written by a launcher started by this run.
    pid_dirs: Vec<PathBuf>,
    finished: bool,
}

impl Run {
    /// A new run with a unique prefix and an empty directory.
    #[must_use]
    pub fn new(tag: &str) -> Run {
        let prefix = unique_prefix(tag);
        let dir = workspace_dir().join("target/test-runs").join(&prefix);
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(dir.join("logs"))
            .unwrap_or_else(|e| panic!("cannot create {}: {e}", dir.display()));
        Run {
            prefix,
            dir,
            procs: Vec::new(),
            pid_dirs: Vec::new(),
            finished: false,
        }
    }

    /// A path inside the run directory.
    #[must_use]
    pub fn path(&self, rel: &str) -> PathBuf {
        self.dir.join(rel)
    }

    /// Writes `text` to `rel` in the run directory.
    pub fn write_file(&self, rel: &str, text: &str) -> PathBuf {
        let path = self.path(rel);
        fs::write(&path, text).unwrap_or_else(|e| panic!("cannot write {}: {e}", path.display()));
        path
    }

    /// Writes `config` as TOML to `rel` in the run directory.
    pub fn write_config(&self, rel: &str, config: &Config) -> PathBuf {
        self.write_file(rel, &config.to_toml_string())
    }

    /// Starts `program` with `args`, stdout and stderr to `logs/<name>.stdout|.stderr`, in a
    /// process group of its own (so that a kill reaches whatever it starts).
    pub fn spawn<I, S>(&mut self, name: &str, program: &Path, args: I)
    where
        I: IntoIterator<Item = S>,
        S: Into<OsString>,
    {
        assert!(
            self.procs.iter().all(|p| p.name != name),
            "process name {name} used twice"
        );
        let args: Vec<OsString> = args.into_iter().map(Into::into).collect();
        let stdout = self.path(&format!("logs/{name}.stdout"));
        let stderr = self.path(&format!("logs/{name}.stderr"));
        let out = fs::File::create(&stdout).expect("create stdout log");
        let err = fs::File::create(&stderr).expect("create stderr log");
        let child = Command::new(program)
            .args(&args)
            .current_dir(&self.dir)
            .stdin(Stdio::null())
            .stdout(out)
            .stderr(err)
            .process_group(0)
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {}: {e}", program.display()));
        self.procs.push(Proc {
            name: name.to_string(),
            child,
            stdout,
            stderr,
            status: None,
            settled: false,
        });
    }

    fn index(&self, name: &str) -> usize {
        self.procs
            .iter()
            .position(|p| p.name == name)
            .unwrap_or_else(|| panic!("no process {name} in this run"))
    }

    /// Records the pid files of a launcher started by this run: the guard also kills those
    /// processes (when they are still ours: their command line names this run's prefix).
    pub fn watch_pid_dir(&mut self, dir: PathBuf) {
        self.pid_dirs.push(dir);
    }

    /// Kills every process of the run and panics with `why` and the tails of all logs.
    pub fn fail(&mut self, why: &str) -> ! {
        self.kill_all();
        let mut msg = format!("{why}\nrun {} in {}\n", self.prefix, self.dir.display());
        for p in &self.procs {
            let status = p.status.map_or("running".to_string(), describe);
            let _ = writeln!(msg, "--- {} ({status}) stdout:", p.name);
            let _ = writeln!(msg, "{}", tail(&p.stdout, TAIL_LINES));
            let _ = writeln!(msg, "--- {} stderr:", p.name);
            let _ = writeln!(msg, "{}", tail(&p.stderr, TAIL_LINES));
        }
        for d in &self.pid_dirs {
            if let Some(logs) = d.parent().map(|o| o.join("logs")) {
                if let Ok(entries) = fs::read_dir(&logs) {
                    for e in entries.flatten() {
                        let _ = writeln!(msg, "--- {}:", e.path().display());
                        let _ = writeln!(msg, "{}", tail(&e.path(), TAIL_LINES));
                    }
                }
            }
        }
        panic!("{msg}");
    }

    /// Waits up to `timeout` for process `name` to exit and returns its status. Fails the test
    /// (killing the run) on the timeout, or as soon as another process of the run exits with
    /// an error: a loop with a dead member would otherwise only time out.
    pub fn wait(&mut self, name: &str, timeout: Duration) -> ExitStatus {
        let i = self.index(name);
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(s) = self.procs[i].poll() {
                self.procs[i].settled = true;
                return s;
            }
            for j in 0..self.procs.len() {
                if j != i && !self.procs[j].settled {
                    if let Some(s) = self.procs[j].poll() {
                        if !s.success() {
                            let other = self.procs[j].name.clone();
                            self.fail(&format!(
                                "{other} failed ({}) while waiting for {name}",
                                describe(s)
                            ));
                        }
                    }
                }
            }
            if Instant::now() > deadline {
                self.fail(&format!("watchdog: {name} did not exit within {timeout:?}"));
            }
            std::thread::sleep(POLL);
        }
    }

    /// Waits for `name` to exit with status 0.
    pub fn expect_success(&mut self, name: &str, timeout: Duration) {
        let s = self.wait(name, timeout);
        if !s.success() {
            self.fail(&format!("{name} failed: {}", describe(s)));
        }
    }

    /// Sends SIGTERM to `name` (a clean-shutdown request).
    pub fn terminate(&mut self, name: &str) {
        let i = self.index(name);
        if self.procs[i].poll().is_none() {
            // SAFETY: kill(2) on our own, not yet reaped child.
            unsafe {
                libc::kill(self.procs[i].child.id() as libc::pid_t, libc::SIGTERM);
            }
        }
    }

    /// True while `name` is running.
    pub fn running(&mut self, name: &str) -> bool {
        let i = self.index(name);
        self.procs[i].poll().is_none()
    }

    /// Waits until iceoryx2 lists a live node of `role` for this run's prefix; fails early if
    /// process `name` exits meanwhile.
    pub fn wait_alive(&mut self, name: &str, role: &str, timeout: Duration) {
        let deadline = Instant::now() + timeout;
        loop {
            let l = adrc_ipc::service::liveness(&self.prefix)
                .unwrap_or_else(|e| panic!("listing nodes of {}: {e}", self.prefix));
            let alive = match role {
                "plant" => l.plant,
                "controller" => l.controller,
                "observer" => l.observer,
                "monitor" => l.monitor,
                other => panic!("unknown role {other}"),
            };
            if alive {
                return;
            }
            if !self.running(name) {
                let s = self.procs[self.index(name)].status.expect("exited");
                self.fail(&format!(
                    "{name} exited ({}) before its node was up",
                    describe(s)
                ));
            }
            if Instant::now() > deadline {
                self.fail(&format!("watchdog: no live {role} node within {timeout:?}"));
            }
            std::thread::sleep(POLL);
        }
    }

    /// The whole stderr of `name`.
    #[must_use]
    pub fn stderr(&self, name: &str) -> String {
        fs::read_to_string(&self.procs[self.index(name)].stderr).unwrap_or_default()
    }

    /// The whole stdout of `name`.
    #[must_use]
    pub fn stdout(&self, name: &str) -> String {
        fs::read_to_string(&self.procs[self.index(name)].stdout).unwrap_or_default()
    }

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

    /// Runs `sim --config <config> --law <law> --out <out> --no-figures`, which must succeed.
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

    fn kill_all(&mut self) {
        for p in &mut self.procs {
            p.kill();
        }
        for d in &self.pid_dirs {
            kill_listed_pids(d, &self.prefix);
        }
    }

    /// Kills whatever is left, cleans the prefix's iceoryx2 resources, asserts that none are
    /// left, and removes the run directory (the test passed).
    pub fn finish(mut self) {
        for i in 0..self.procs.len() {
            if self.procs[i].poll().is_none() {
                let name = self.procs[i].name.clone();
                self.fail(&format!("{name} is still running at the end of the test"));
            }
        }
        self.kill_all();
        if let Err(e) = adrc_ipc::service::cleanup_run(&self.prefix) {
            self.fail(&format!("cleanup_run({}) failed: {e}", self.prefix));
        }
        let left = leftover_files(&self.prefix);
        if !left.is_empty() {
            self.fail(&format!(
                "iceoryx2 files of prefix {} left after the run and its cleanup: {left:#?}",
                self.prefix
            ));
        }
        self.finished = true;
        let _ = fs::remove_dir_all(&self.dir);
    }
}

/// SIGKILLs the processes named by `<dir>/*.pid` that still run with `prefix` on their command
/// line (a pid file outliving its process must not make us kill a stranger).
fn kill_listed_pids(dir: &Path, prefix: &str) {
    let Ok(entries) = fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let Ok(text) = fs::read_to_string(e.path()) else {
            continue;
        };
        let Ok(pid) = text.trim().parse::<libc::pid_t>() else {
            continue;
        };
        if pid <= 1 {
            continue;
        }
        let cmdline = fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default();
        let ours = cmdline
            .split(|&b| b == 0)
            .any(|arg| arg == prefix.as_bytes());
        if ours {
            // SAFETY: kill(2) on a process this run started (its command line names our prefix).
            unsafe {
                libc::kill(pid, libc::SIGKILL);
            }
        }
    }
}

impl Drop for Run {
    fn drop(&mut self) {
        if self.finished {
            return;
        }
        self.kill_all();
        // Give killed launcher children a moment to die before their nodes are cleaned.
        if !self.pid_dirs.is_empty() {
            std::thread::sleep(Duration::from_millis(50));
        }
        if let Err(e) = adrc_ipc::service::cleanup_run(&self.prefix) {
            eprintln!("cleanup_run({}) failed: {e}", self.prefix);
        }
        let left = leftover_files(&self.prefix);
        if !left.is_empty() {
            eprintln!(
                "iceoryx2 files of prefix {} left after cleanup: {left:#?}",
                self.prefix
            );
        }
        eprintln!("run directory kept for inspection: {}", self.dir.display());
    }
}

/// The arguments every process of a loop takes.
fn common_args(run: &Run, config: &Path, mode: Mode) -> Vec<OsString> {
    vec![
        "--config".into(),
        config.into(),
        "--prefix".into(),
        run.prefix.clone().into(),
        "--mode".into(),
        mode_arg(mode).into(),
    ]
}

/// How long a process may take to bring its node up.
const STARTUP: Duration = Duration::from_secs(20);

/// Starts the plant's peers directly (no launcher), in the order of dependence: monitor,
/// observer, controller. Each one's node must be listed before the next is started, so that
/// the monitor and the observer listen before the plant can publish tick 0.
pub fn start_peers(run: &mut Run, config: &Path, mode: Mode, law: Law, out: &Path) {
    let mut args = common_args(run, config, mode);
    args.extend(["--out".into(), out.into(), "--no-figures".into()]);
    run.spawn("monitor", &bin("monitor"), args);
    run.wait_alive("monitor", "monitor", STARTUP);
    run.spawn("observer", &bin("observer"), common_args(run, config, mode));
    run.wait_alive("observer", "observer", STARTUP);
    let mut args = common_args(run, config, mode);
    args.extend(["--law".into(), law.name().into()]);
    run.spawn("controller", &bin("controller"), args);
    run.wait_alive("controller", "controller", STARTUP);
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
    run.spawn("plant", &bin("plant"), common_args(run, config, mode));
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
    // (iceoryx2 keeps it, DESIGN §4; `cleanup_run` removes it).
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

/// Data rows of a `ticks.csv` (the header excluded), split at commas.
#[must_use]
pub fn csv_rows(path: &Path) -> (String, Vec<Vec<String>>) {
    let text =
        fs::read_to_string(path).unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    let mut lines = text.lines();
    let header = lines.next().unwrap_or_default().to_string();
    let rows = lines
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    (header, rows)
}
