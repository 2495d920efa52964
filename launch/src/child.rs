//! Child processes with their resource usage.
//!
//! Children are reaped with `wait4(2)`, which hands back their `rusage`: CPU time (user +
//! system) and context switches (voluntary + involuntary), the per-process figures of the
//! benchmark. A [`Child`] that is dropped unreaped is SIGKILLed and reaped, and every child
//! gets SIGTERM when the thread that started it dies (`PR_SET_PDEATHSIG`), so no run outlives
//! its launcher. Start children from the thread that lives longest (the main thread): the
//! signal follows the parent *thread*, not the process.

use std::fs::File;
use std::os::unix::process::CommandExt as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};

use crate::signals::{interrupted, Interrupted};

/// How often waits poll their children: rare enough not to disturb the loop being measured.
const POLL: Duration = Duration::from_millis(10);

/// The CPU set of every CPU this process may use when it starts (its inherited mask).
fn all_cpus() -> libc::cpu_set_t {
    static ALL: std::sync::OnceLock<CpuSet> = std::sync::OnceLock::new();
    ALL.get_or_init(|| {
        // SAFETY: cpu_set_t is plain data; sched_getaffinity fills it for the calling thread.
        unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            libc::sched_getaffinity(0, size_of::<libc::cpu_set_t>(), &mut set);
            CpuSet(set)
        }
    })
    .0
}

#[derive(Clone, Copy)]
struct CpuSet(libc::cpu_set_t);

/// Pins the benchmark's own thread to `cpu` (the CPU of the monitor in every layout), so that
/// its polling of the children never lands on the critical path's CPU. Children are not
/// affected (see [`Child::spawn`]).
pub fn pin_self_to(cpu: usize) {
    let _ = all_cpus();
    // SAFETY: plain data, filled with CPU_SET; sched_setaffinity on the calling thread.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(cpu, &mut set);
        libc::sched_setaffinity(0, size_of::<libc::cpu_set_t>(), &set);
    }
}

/// How a child ended and what it used.
#[derive(Debug, Clone, Copy)]
pub struct Exit {
    /// The raw wait status.
    pub status: libc::c_int,
    /// Spawn (or [`Child::mark`]) to reap.
    pub wall: Duration,
    /// User + system CPU time over that window.
    pub cpu: Duration,
    /// Voluntary + involuntary context switches over that window.
    pub context_switches: u64,
}

impl Exit {
    /// Exited with status 0.
    #[must_use]
    pub fn success(&self) -> bool {
        libc::WIFEXITED(self.status) && libc::WEXITSTATUS(self.status) == 0
    }

    /// The status as a shell reports it: the exit code, or 128 + the signal's number.
    #[must_use]
    pub fn shell_status(&self) -> i32 {
        if libc::WIFEXITED(self.status) {
            libc::WEXITSTATUS(self.status)
        } else if libc::WIFSIGNALED(self.status) {
            128 + libc::WTERMSIG(self.status)
        } else {
            255
        }
    }

    /// `exit 2`, `signal 9`.
    #[must_use]
    pub fn describe(&self) -> String {
        if libc::WIFEXITED(self.status) {
            format!("exit {}", libc::WEXITSTATUS(self.status))
        } else if libc::WIFSIGNALED(self.status) {
            format!("signal {}", libc::WTERMSIG(self.status))
        } else {
            format!("status {:#x}", self.status)
        }
    }
}

/// A child process, killed and reaped if dropped while still running.
#[derive(Debug)]
pub struct Child {
    /// Its name in messages and in the per-process figures.
    pub name: String,
    pid: libc::pid_t,
    started: Instant,
    log: PathBuf,
    /// CPU time and context switches already used at [`Child::mark`], and when.
    baseline: Option<(Instant, Duration, u64)>,
    exit: Option<Exit>,
}

/// User + system CPU time and voluntary + involuntary context switches of a live process,
/// from /proc.
pub fn proc_usage(pid: libc::pid_t) -> Option<(Duration, u64)> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // Fields after the command name (which may contain spaces) start at field 3 (state);
    // utime and stime are fields 14 and 15, in clock ticks.
    let rest = &stat[stat.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks: u64 = f.get(11)?.parse::<u64>().ok()? + f.get(12)?.parse::<u64>().ok()?;
    // SAFETY: sysconf has no preconditions.
    let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) }.max(1) as u64;
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let mut cs = 0;
    for line in status.lines() {
        if let Some(v) = line
            .strip_prefix("voluntary_ctxt_switches:")
            .or_else(|| line.strip_prefix("nonvoluntary_ctxt_switches:"))
        {
            cs += v.trim().parse::<u64>().ok()?;
        }
    }
    Some((Duration::from_nanos(ticks * 1_000_000_000 / hz), cs))
}

/// The state letter of a live process (`R`, `S`, `T` stopped, `Z` zombie, …), from /proc.
#[must_use]
pub fn proc_state(pid: libc::pid_t) -> Option<char> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    stat[stat.rfind(')')? + 1..].trim_start().chars().next()
}

/// SIGCONTs the stopped ones among `pids` (a frozen process cannot act on SIGTERM) and gives
/// them a moment to run. Only the stopped ones, and before any SIGTERM: pending together,
/// SIGTERM (15) is delivered before SIGCONT (18), and iceoryx2's handler, which catches both,
/// then keeps SIGCONT as the last signal and the process never sees its termination request.
pub fn wake_stopped(pids: &[libc::pid_t]) {
    let mut woke = false;
    for &pid in pids {
        if matches!(proc_state(pid), Some('T' | 't')) {
            // SAFETY: kill(2) on a process of this run; no memory involved.
            unsafe {
                libc::kill(pid, libc::SIGCONT);
            }
            woke = true;
        }
    }
    if woke {
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn timeval(t: libc::timeval) -> Duration {
    Duration::from_secs(t.tv_sec as u64) + Duration::from_micros(t.tv_usec as u64)
}

impl Child {
    /// Starts `program args` with stdout and stderr written to `log` (truncated), in a process
    /// group of its own (a Ctrl-C reaches the launcher only, which stops the children itself,
    /// in its order: the monitor last, so that it records the others' end).
    pub fn spawn(name: &str, program: &Path, args: &[String], log: &Path) -> Result<Child> {
        let out = File::create(log).with_context(|| format!("cannot create {}", log.display()))?;
        Child::spawn_into(name, program, args, log, out)
    }

    /// [`Child::spawn`], appending to `log` (a restarted process continues its log).
    pub fn spawn_appending(
        name: &str,
        program: &Path,
        args: &[String],
        log: &Path,
    ) -> Result<Child> {
        let out = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(log)
            .with_context(|| format!("cannot open {}", log.display()))?;
        Child::spawn_into(name, program, args, log, out)
    }

    fn spawn_into(
        name: &str,
        program: &Path,
        args: &[String],
        log: &Path,
        out: File,
    ) -> Result<Child> {
        let err = out.try_clone()?;
        let mut cmd = Command::new(program);
        cmd.args(args)
            .stdin(Stdio::null())
            .stdout(out)
            .stderr(err)
            .process_group(0);
        // The benchmark itself may be pinned (see [`pin_self_to`]); its children start with
        // every CPU allowed and pin themselves as their config says.
        let all = all_cpus();
        // SAFETY: getpid has no preconditions.
        let parent = unsafe { libc::getpid() };
        // SAFETY: prctl and sched_setaffinity are async-signal-safe syscalls; the closure only
        // reads `all`, a plain cpu_set_t copied into it before the fork.
        unsafe {
            cmd.pre_exec(move || {
                // The child gets SIGTERM (a clean shutdown) if its launcher dies first. A
                // launcher that died between the fork and this call would never send it: then
                // the child has been re-parented already, and must not start at all.
                libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM, 0, 0, 0);
                if libc::getppid() != parent {
                    return Err(std::io::Error::other("the launcher died during the start"));
                }
                libc::sched_setaffinity(0, size_of::<libc::cpu_set_t>(), &all);
                Ok(())
            });
        }
        let child = cmd
            .spawn()
            .with_context(|| format!("cannot start {}", program.display()))?;
        // Reaped with wait4 below, never through std's handle (dropping it does not wait).
        let pid = child.id() as libc::pid_t;
        Ok(Child {
            name: name.to_string(),
            pid,
            started: Instant::now(),
            log: log.to_path_buf(),
            baseline: None,
            exit: None,
        })
    }

    /// Starts its measurement window now: [`Exit`] then counts CPU time, context switches
    /// and wall time from here (its start-up before the run began is left out).
    pub fn mark(&mut self) {
        if self.exit.is_none() {
            if let Some((cpu, cs)) = proc_usage(self.pid) {
                self.baseline = Some((Instant::now(), cpu, cs));
            }
        }
    }

    /// Its process id.
    #[must_use]
    pub fn pid(&self) -> libc::pid_t {
        self.pid
    }

    /// How it ended, once reaped.
    #[must_use]
    pub fn exit(&self) -> Option<Exit> {
        self.exit
    }

    fn reap(&mut self, block: bool) -> Result<Option<Exit>> {
        if self.exit.is_some() {
            return Ok(self.exit);
        }
        let mut status: libc::c_int = 0;
        // SAFETY: rusage is plain data, filled by the kernel.
        let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
        let flags = if block { 0 } else { libc::WNOHANG };
        // SAFETY: wait4 on our own child with valid out-pointers.
        let rc = unsafe { libc::wait4(self.pid, &mut status, flags, &mut ru) };
        if rc == 0 {
            return Ok(None);
        }
        if rc < 0 {
            let e = std::io::Error::last_os_error();
            if e.raw_os_error() == Some(libc::EINTR) {
                return Ok(None);
            }
            bail!("wait4 on {} (pid {}): {e}", self.name, self.pid);
        }
        let (since, cpu0, cs0) = self.baseline.unwrap_or((self.started, Duration::ZERO, 0));
        let cpu = timeval(ru.ru_utime) + timeval(ru.ru_stime);
        self.exit = Some(Exit {
            status,
            wall: since.elapsed(),
            cpu: cpu.saturating_sub(cpu0),
            context_switches: ((ru.ru_nvcsw + ru.ru_nivcsw) as u64).saturating_sub(cs0),
        });
        Ok(self.exit)
    }

    /// Reaps it if it has exited.
    pub fn try_wait(&mut self) -> Result<Option<Exit>> {
        self.reap(false)
    }

    /// Waits up to `timeout` for it to exit; `None` on the timeout. Fails early when a signal
    /// interrupted the benchmark ([`Interrupted`]) or when `watch` reports a problem (another
    /// process of the run died).
    pub fn wait_timeout(
        &mut self,
        timeout: Duration,
        mut watch: impl FnMut() -> Result<()>,
    ) -> Result<Option<Exit>> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(e) = self.try_wait()? {
                return Ok(Some(e));
            }
            if interrupted() {
                return Err(Interrupted.into());
            }
            watch()?;
            if Instant::now() >= deadline {
                return Ok(None);
            }
            std::thread::sleep(POLL);
        }
    }

    /// Sends `signal` unless it has been reaped already.
    pub fn signal(&self, signal: libc::c_int) {
        if self.exit.is_none() {
            // SAFETY: kill(2) on our own unreaped child (its pid cannot have been reused).
            unsafe {
                libc::kill(self.pid, signal);
            }
        }
    }

    /// SIGTERM, then SIGKILL after `grace`; always reaps. Returns how it ended.
    pub fn stop(&mut self, grace: Duration) -> Result<Exit> {
        if let Some(e) = self.try_wait()? {
            return Ok(e);
        }
        self.signal(libc::SIGTERM);
        let deadline = Instant::now() + grace;
        while Instant::now() < deadline {
            if let Some(e) = self.try_wait()? {
                return Ok(e);
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        self.kill()
    }

    /// SIGKILL and reap.
    pub fn kill(&mut self) -> Result<Exit> {
        self.signal(libc::SIGKILL);
        loop {
            if let Some(e) = self.reap(true)? {
                return Ok(e);
            }
        }
    }

    /// The last `n` lines of its log.
    #[must_use]
    pub fn log_tail(&self, n: usize) -> String {
        let text = std::fs::read_to_string(&self.log).unwrap_or_default();
        let lines: Vec<&str> = text.lines().collect();
        lines[lines.len().saturating_sub(n)..].join("\n")
    }
}

impl Drop for Child {
    fn drop(&mut self) {
        if self.exit.is_none() {
            let _ = self.kill();
        }
    }
}
