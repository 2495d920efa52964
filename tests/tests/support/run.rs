//! A test's run and its child processes: spawning them with their logs, bounded waits that fail
//! with the tails of every log, and the guard that kills whatever is left and cleans the
//! prefix's iceoryx2 resources, so that a failing test leaves nothing behind.

use std::ffi::OsString;
use std::fmt::Write as _;
use std::fs;
use std::os::unix::process::{CommandExt as _, ExitStatusExt as _};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use adrc_common::config::Config;

use super::{leftover_files, tail, unique_prefix, workspace_dir};

/// Poll interval of every wait.
const POLL: Duration = Duration::from_millis(5);
/// Lines of each log shown when a test fails.
const TAIL_LINES: usize = 30;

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

    /// The pid of `name`.
    #[must_use]
    pub fn pid_of(&self, name: &str) -> u32 {
        self.procs[self.index(name)].child.id()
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
