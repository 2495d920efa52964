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

pub mod noise;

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

/// The `ticks.csv` at `ticks` of a run with a hot standby cut to the columns of a run without
/// one (it must end with the two standby columns, `adrc_common::ticks_csv::STANDBY_COLUMNS`),
/// written beside it as `ticks.signals.csv`, whose path is returned: what
/// [`assert_same_bytes`] compares with `sim`'s.
pub fn signal_columns(ticks: &Path) -> PathBuf {
    use adrc_common::ticks_csv::{standby_header, COLUMNS};
    let text = fs::read_to_string(ticks)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", ticks.display()));
    assert!(
        text.lines().next() == Some(standby_header().as_str()),
        "{} has not the standby columns: {:?}",
        ticks.display(),
        text.lines().next()
    );
    let mut cut = String::with_capacity(text.len());
    for line in text.lines() {
        let fields: Vec<&str> = line.split(',').collect();
        assert_eq!(
            fields.len(),
            COLUMNS.len() + 2,
            "{}: {line}",
            ticks.display()
        );
        cut += &fields[..COLUMNS.len()].join(",");
        cut.push('\n');
    }
    let path = ticks.with_file_name("ticks.signals.csv");
    fs::write(&path, cut).unwrap_or_else(|e| panic!("cannot write {}: {e}", path.display()));
    path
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

    /// Sends SIGKILL to `name` and reaps it (an injected fault: its death is expected).
    pub fn kill(&mut self, name: &str) {
        let i = self.index(name);
        if self.procs[i].poll().is_none() {
            let _ = self.procs[i].child.kill();
            let status = self.procs[i].child.wait().ok();
            self.procs[i].status = status;
        }
        self.procs[i].settled = true;
    }

    /// CPU time `name` has used so far (user + system, from `/proc/<pid>/stat`), s.
    #[must_use]
    pub fn cpu_seconds(&self, name: &str) -> f64 {
        let pid = self.procs[self.index(name)].child.id();
        let stat = fs::read_to_string(format!("/proc/{pid}/stat"))
            .unwrap_or_else(|e| panic!("cannot read /proc/{pid}/stat of {name}: {e}"));
        // The fields after "(comm) ": state is the first, utime the 12th, stime the 13th. A
        // line that does not parse fails the test: read as 0 s, it would pass any CPU bound.
        let fields: Vec<&str> = stat
            .rfind(')')
            .and_then(|i| stat.get(i + 2..))
            .unwrap_or_else(|| panic!("/proc/{pid}/stat of {name} has no \"(comm) \": {stat:?}"))
            .split_whitespace()
            .collect();
        let field = |i: usize, what: &str| -> u64 {
            fields
                .get(i)
                .and_then(|v| v.parse::<u64>().ok())
                .unwrap_or_else(|| panic!("/proc/{pid}/stat of {name}: no {what}: {stat:?}"))
        };
        let ticks = field(11, "utime") + field(12, "stime");
        // SAFETY: sysconf has no preconditions.
        let per_s = unsafe { libc::sysconf(libc::_SC_CLK_TCK) };
        assert!(per_s > 0, "sysconf(_SC_CLK_TCK) = {per_s}");
        ticks as f64 / per_s as f64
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

// ---------------------------------------------------------------------------------------------
// Additions for the fault-injection and bad-input suites (tests/tests/faults.rs, bad_input.rs).

/// Flag bits of `ticks.csv` (`common/src/flags.rs`) the fault checks read.
pub mod flag {
    #[allow(unused_imports)]
    pub use adrc_common::flags::{
        DEADLINE_MISSED, DEGRADED, FAILSAFE, SCHEDULE_SLIPPED, TORQUE_HELD,
    };
}

/// One data row of `ticks.csv`, typed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickRow {
    /// Line number in the file (1-based; the header is line 1).
    pub line: usize,
    /// k.
    pub tick: u64,
    /// Which plant run the row belongs to: 0, then +1 each time the ticks start over (a
    /// restarted plant begins a new epoch at tick 0).
    pub segment: usize,
    /// q(k).
    pub q: [f64; 4],
    /// ω(k).
    pub w: [f64; 3],
    /// q_d(k) (NaN without torque).
    pub qd: [f64; 4],
    /// q̃(k) (NaN without torque).
    pub qe: [f64; 4],
    /// Γ(k) commanded (NaN without torque).
    pub torque: [f64; 3],
    /// `state.flags | torque.flags`.
    pub flags: u32,
}

impl TickRow {
    /// `Torque(k)` reached the monitor (the controller columns are not NaN).
    #[must_use]
    pub fn has_torque(&self) -> bool {
        self.torque.iter().all(|v| !v.is_nan())
    }

    /// |q̃_v|, NaN without torque.
    #[must_use]
    pub fn qv_norm(&self) -> f64 {
        (self.qe[1] * self.qe[1] + self.qe[2] * self.qe[2] + self.qe[3] * self.qe[3]).sqrt()
    }
}

/// |q̃_v| of every row, also of the rows without a torque (whose controller columns, q_d and q̃
/// included, are NaN): there q_d is interpolated linearly (then normalised) between the nearest
/// rows of the same plant run that have one — q_d turns at |ω_d| ≤ 0.18 rad/s, smoothly, so
/// over a 300 ms outage the interpolation is off by far less than 1e-3 — and q̃ = q_d* ⊗ q (6).
/// NaN where no row of the run has a q_d.
#[must_use]
pub fn attitude_errors(rows: &[TickRow]) -> Vec<f64> {
    use adrc_common::attitude::{quat_from_array, quaternion_error};
    let known = |r: &TickRow| r.qd.iter().all(|v| v.is_finite());
    let mut out = vec![f64::NAN; rows.len()];
    let mut prev: Option<usize> = None;
    for i in 0..rows.len() {
        let r = &rows[i];
        if r.has_torque() && r.qe.iter().all(|v| v.is_finite()) {
            out[i] = r.qv_norm();
            prev = Some(i);
            continue;
        }
        if prev.is_some_and(|p| rows[p].segment != r.segment) {
            prev = None;
        }
        let next = rows[i..]
            .iter()
            .position(|n| n.segment == r.segment && known(n))
            .map(|j| i + j);
        let qd = match (prev, next) {
            (Some(a), Some(b)) => {
                let (ka, kb) = (rows[a].tick as f64, rows[b].tick as f64);
                let w = if kb > ka {
                    (r.tick as f64 - ka) / (kb - ka)
                } else {
                    0.0
                };
                let (qa, qb) = (quat_from_array(rows[a].qd), quat_from_array(rows[b].qd));
                (qa * (1.0 - w) + qb * w).normalize()
            }
            (Some(a), None) => quat_from_array(rows[a].qd),
            (None, Some(b)) => quat_from_array(rows[b].qd),
            (None, None) => continue,
        };
        let e = quaternion_error(&qd, &quat_from_array(r.q).normalize());
        out[i] = e.imag().norm();
    }
    out
}

/// Reads a `ticks.csv` and checks that it is well formed: exactly one header (the monitor's
/// [`adrc_common::ticks_csv::COLUMNS`]), every line complete (all 36 columns, each a number,
/// the last one ended by a newline) — the checks of the workspace's one reader,
/// `adrc_log::ticks_csv::read_ticks` — and ticks strictly increasing within a plant run, a
/// tick that goes back only to 0 (a new plant run). Panics naming the line otherwise.
#[must_use]
pub fn read_ticks(path: &Path) -> Vec<TickRow> {
    let records = adrc_log::ticks_csv::read_ticks(path).unwrap_or_else(|e| panic!("{e}"));
    let mut rows: Vec<TickRow> = Vec::with_capacity(records.len());
    for (i, r) in records.iter().enumerate() {
        // The reader refuses any line that is not a row, so row i is line i + 2.
        let line = i + 2;
        let tick = r.tick;
        let segment = match rows.last() {
            None => 0,
            Some(p) if tick > p.tick => p.segment,
            Some(p) if tick == 0 => p.segment + 1,
            Some(p) => panic!(
                "{} line {line}: tick {tick} after tick {} (ticks must increase; only a new \
                 plant run starts again at 0)",
                path.display(),
                p.tick
            ),
        };
        rows.push(TickRow {
            line,
            tick,
            segment,
            q: r.q,
            w: r.omega_rad_s,
            qd: r.q_d,
            qe: r.q_err,
            torque: r.torque_nm,
            flags: r.flags,
        });
    }
    rows
}

/// The suite seed of the fault tests: `ADRC_FAULT_SEED` (decimal or 0x-hex), or the clock.
#[must_use]
pub fn suite_seed() -> u64 {
    static SEED: std::sync::OnceLock<u64> = std::sync::OnceLock::new();
    *SEED.get_or_init(|| match std::env::var("ADRC_FAULT_SEED") {
        Ok(s) => {
            let s = s.trim();
            let parsed = match s.strip_prefix("0x") {
                Some(hex) => u64::from_str_radix(hex, 16),
                None => s.parse(),
            };
            parsed.unwrap_or_else(|_| panic!("ADRC_FAULT_SEED={s:?} is not a number"))
        }
        Err(_) => std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(1, |d| d.as_nanos() as u64),
    })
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

/// The paper scenario in realtime with the runtime of `config/standby.toml` (every loop
/// process `scheduled` under SCHED_FIFO, each standby on the other CPU from its primary).
#[must_use]
pub fn realtime_standby_config() -> Config {
    let shipped = Config::load(&workspace_dir().join("config/standby.toml"))
        .expect("config/standby.toml loads");
    let mut c = scenario(10.0, Mode::Realtime);
    c.runtime = shipped.runtime;
    c.runtime.mode = Mode::Realtime;
    c
}

/// A small, seedable PRNG (xorshift64*): the fault times of the suite.
#[derive(Debug, Clone)]
pub struct XorShift(u64);

impl XorShift {
    /// A generator from `seed` (0 is mapped to a fixed non-zero state).
    #[must_use]
    pub fn new(seed: u64) -> XorShift {
        XorShift(if seed == 0 {
            0x9E37_79B9_7F4A_7C15
        } else {
            seed
        })
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        x.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }

    /// Uniform in [lo, hi).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * ((self.next_u64() >> 11) as f64 / (1u64 << 53) as f64)
    }
}

/// FNV-1a of a string: derives a per-test stream from one suite seed.
#[must_use]
pub fn fnv1a(s: &str) -> u64 {
    s.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// Loop processes of *other* runs on this machine (their `--prefix` is not `ours`), as
/// `name --prefix P` strings, and any `adrc-bench` or `sim` process: on a 2-core VM a second
/// loop disturbs every timing of ours, so the tests print them next to their measurements.
#[must_use]
pub fn other_loops_running(ours: &str) -> Vec<String> {
    let mut found = Vec::new();
    let Ok(entries) = fs::read_dir("/proc") else {
        return found;
    };
    for e in entries.flatten() {
        if !e
            .file_name()
            .to_string_lossy()
            .bytes()
            .all(|b| b.is_ascii_digit())
        {
            continue;
        }
        let Ok(cmdline) = fs::read(e.path().join("cmdline")) else {
            continue;
        };
        let args: Vec<String> = cmdline
            .split(|&b| b == 0)
            .map(|a| String::from_utf8_lossy(a).into_owned())
            .collect();
        let Some(exe) = args.first() else { continue };
        let name = Path::new(exe)
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        if name == "adrc-bench" || name == "sim" {
            // Benchmarks and parameter sweeps of this workspace load the cores just as much.
            found.push(name);
            continue;
        }
        if !["plant", "controller", "observer", "monitor"].contains(&name.as_str()) {
            continue;
        }
        let prefix = args
            .iter()
            .position(|a| a == "--prefix")
            .and_then(|i| args.get(i + 1))
            .cloned()
            .unwrap_or_else(|| "adrc".to_string());
        if prefix != ours {
            found.push(format!("{name} --prefix {prefix}"));
        }
    }
    found.sort();
    found
}

/// [`serial`] across processes: holds the in-process lock and an exclusive `flock` on
/// `target/test-runs/.machine.lock` until dropped, so that two test binaries (e.g. `faults` and
/// `bad_input` started from two shells) never run their loops at the same time on the 2 vCPUs.
#[derive(Debug)]
pub struct MachineGuard {
    _file: fs::File,
    _serial: MutexGuard<'static, ()>,
}

/// Takes [`MachineGuard`]; waits (saying so once) while another test binary holds it.
#[must_use]
pub fn machine_serial() -> MachineGuard {
    use std::os::fd::AsRawFd as _;
    let serial = serial();
    let path = workspace_dir().join("target/test-runs/.machine.lock");
    if let Some(dir) = path.parent() {
        let _ = fs::create_dir_all(dir);
    }
    let file = fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&path)
        .unwrap_or_else(|e| panic!("cannot open {}: {e}", path.display()));
    // SAFETY: flock(2) on a file descriptor we own; no memory is involved.
    let free = unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } == 0;
    if !free {
        eprintln!(
            "note: waiting for {} (another test binary is running its loops)",
            path.display()
        );
        // SAFETY: as above; blocks until the other holder closes its descriptor.
        let rc = unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX) };
        assert_eq!(rc, 0, "flock {}: {}", path.display(), io_error());
    }
    MachineGuard {
        _file: file,
        _serial: serial,
    }
}

fn io_error() -> std::io::Error {
    std::io::Error::last_os_error()
}

/// Waits up to `max` for the loops of other runs (see [`other_loops_running`]) to end: the
/// timing-sensitive fault tests measure nothing useful while another loop shares the 2 vCPUs.
/// Returns the ones still running when it gives up (the caller notes them and proceeds).
pub fn wait_for_other_loops(ours: &str, max: Duration) -> Vec<String> {
    let deadline = Instant::now() + max;
    loop {
        let others = other_loops_running(ours);
        if others.is_empty() || Instant::now() > deadline {
            return others;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// The files (recursively, relative paths) below `dir`, except `logs/`: what a refused process
/// may not leave behind.
#[must_use]
pub fn files_below(dir: &Path) -> Vec<PathBuf> {
    fn walk(root: &Path, dir: &Path, out: &mut Vec<PathBuf>) {
        let Ok(entries) = fs::read_dir(dir) else {
            return;
        };
        for e in entries.flatten() {
            let path = e.path();
            let rel = path.strip_prefix(root).unwrap_or(&path).to_path_buf();
            if rel == Path::new("logs") {
                continue;
            }
            out.push(rel);
            if e.file_type().is_ok_and(|t| t.is_dir()) {
                walk(root, &path, out);
            }
        }
    }
    let mut out = Vec::new();
    walk(dir, dir, &mut out);
    out.sort();
    out
}

impl Run {
    /// Waits until `path` exists; fails the test if process `name` exits first or the timeout
    /// expires. E.g. the monitor creates `ticks.csv` only once it subscribed to every stream.
    pub fn wait_file(&mut self, name: &str, path: &Path, timeout: Duration) {
        let deadline = Instant::now() + timeout;
        while !path.exists() {
            if !self.running(name) {
                let s = self.procs[self.index(name)].status.expect("exited");
                self.fail(&format!(
                    "{name} exited ({}) before {} appeared",
                    describe(s),
                    path.display()
                ));
            }
            if Instant::now() > deadline {
                self.fail(&format!(
                    "watchdog: {} did not appear within {timeout:?}",
                    path.display()
                ));
            }
            std::thread::sleep(POLL);
        }
    }

    /// Waits until `name`'s stdout contains `needle` (a readiness line); fails the test if
    /// `name` exits first or the timeout expires.
    pub fn wait_stdout(&mut self, name: &str, needle: &str, timeout: Duration) -> String {
        let deadline = Instant::now() + timeout;
        loop {
            let out = self.stdout(name);
            if out.contains(needle) {
                return out;
            }
            if !self.running(name) {
                let s = self.procs[self.index(name)].status.expect("exited");
                self.fail(&format!(
                    "{name} exited ({}) before printing {needle:?}",
                    describe(s)
                ));
            }
            if Instant::now() > deadline {
                self.fail(&format!(
                    "watchdog: {name} did not print {needle:?} within {timeout:?}"
                ));
            }
            std::thread::sleep(POLL);
        }
    }
}

// Wake-ups of a process of a run (tests/tests/idle_cpu.rs), read so that a reading that does
// not parse fails the test instead of passing it as zero.
impl Run {
    /// The pid of `name`.
    #[must_use]
    pub fn pid_of(&self, name: &str) -> u32 {
        self.procs[self.index(name)].child.id()
    }

    /// The voluntary context switches of `name` so far (`voluntary_ctxt_switches` of
    /// `/proc/<pid>/status`): one per sleep it woke from, so the count of its wake-ups; a
    /// busy-polling or yielding process adds (almost) none. Panics with the file's content if
    /// the line is missing or does not parse.
    #[must_use]
    pub fn voluntary_switches(&self, name: &str) -> u64 {
        let pid = self.pid_of(name);
        let status = fs::read_to_string(format!("/proc/{pid}/status"))
            .unwrap_or_else(|e| panic!("cannot read /proc/{pid}/status of {name}: {e}"));
        let mut found = status
            .lines()
            .filter_map(|l| l.strip_prefix("voluntary_ctxt_switches:"));
        match (found.next().map(|v| v.trim().parse::<u64>()), found.next()) {
            (Some(Ok(n)), None) => n,
            _ => panic!(
                "/proc/{pid}/status of {name}: no single voluntary_ctxt_switches count:\n{status}"
            ),
        }
    }
}

impl Run {
    /// `/proc/<pid>/schedstat` of `name`: time on a CPU, time runnable but waiting for one
    /// (run-queue delay), ns. Panics with the file's content if it does not parse.
    #[must_use]
    pub fn schedstat_ns(&self, name: &str) -> (u64, u64) {
        let pid = self.pid_of(name);
        let text = fs::read_to_string(format!("/proc/{pid}/schedstat"))
            .unwrap_or_else(|e| panic!("cannot read /proc/{pid}/schedstat of {name}: {e}"));
        let f: Vec<u64> = text
            .split_whitespace()
            .map(|v| {
                v.parse::<u64>().unwrap_or_else(|e| {
                    panic!("/proc/{pid}/schedstat of {name}: {v:?} is not a count ({e}): {text:?}")
                })
            })
            .collect();
        match f.as_slice() {
            [run, wait, _slices] => (*run, *wait),
            _ => panic!("/proc/{pid}/schedstat of {name}: not three counts: {text:?}"),
        }
    }
}

/// The longest run of consecutive ticks in `ticks` (ascending).
#[must_use]
pub fn longest_run(ticks: &[u64]) -> u64 {
    let (mut best, mut run) = (0, 0);
    for (i, &k) in ticks.iter().enumerate() {
        run = if i > 0 && ticks[i - 1] + 1 == k {
            run + 1
        } else {
            1
        };
        best = best.max(run);
    }
    best
}
