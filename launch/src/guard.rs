//! The guardian: a small process that outlives a launcher killed outright (SIGKILL, the OOM
//! killer) and stops what that launcher started.
//!
//! The launcher holds the only writer of a pipe whose reader is the guardian's stdin. On its
//! way out (a normal end, a handled signal, an error) it writes `done` and the guardian leaves.
//! End-of-file without `done` means the launcher died without cleaning up: its children have
//! had SIGTERM from the kernel (`PR_SET_PDEATHSIG`) but a frozen one cannot act on it and none
//! removes the run's last shared-memory files. The guardian then does what the launcher's stop
//! does: SIGCONT to the frozen ones, SIGTERM to every process named in `pids/`, SIGKILL after
//! the grace, and removes the prefix's iceoryx2 resources.

use std::io::{BufRead as _, Write as _};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context as _, Result};
use std::os::unix::process::CommandExt as _;

/// How long the processes get to stop on SIGTERM before SIGKILL.
const GRACE: Duration = Duration::from_secs(3);

/// The launcher's end of the pipe; dropping it releases the guardian (writes `done`).
#[derive(Debug)]
pub struct GuardHandle {
    writer: Option<std::io::PipeWriter>,
    child: std::process::Child,
}

impl GuardHandle {
    /// Starts `exe --guard --prefix P --out DIR` (the launcher's own binary) in a process group
    /// of its own, with SIGINT ignored (a Ctrl-C to the launcher's group does not reach it).
    pub fn spawn(exe: &Path, prefix: &str, out: &Path) -> Result<GuardHandle> {
        let (reader, writer) = std::io::pipe().context("creating the guardian's pipe")?;
        // std's pipes are close-on-exec: no other child inherits the writer, so end-of-file
        // comes exactly when this process is gone.
        let child = Command::new(exe)
            .arg("--guard")
            .arg("--prefix")
            .arg(prefix)
            .arg("--out")
            .arg(out)
            .stdin(Stdio::from(reader))
            .stdout(Stdio::null())
            .process_group(0)
            .spawn()
            .with_context(|| format!("cannot start the guardian {}", exe.display()))?;
        Ok(GuardHandle {
            writer: Some(writer),
            child,
        })
    }

    /// Releases the guardian and reaps it.
    pub fn release(&mut self) {
        if let Some(mut w) = self.writer.take() {
            let _ = w.write_all(b"done\n");
        }
        let _ = self.child.wait();
    }
}

impl Drop for GuardHandle {
    fn drop(&mut self) {
        self.release();
    }
}

/// A process of the run still there: it exists, is no zombie, and its command line names the
/// prefix (a reused pid is someone else's).
fn still_ours(pid: libc::pid_t, prefix: &str) -> bool {
    if matches!(crate::child::proc_state(pid), None | Some('Z')) {
        return false;
    }
    let cmdline = std::fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default();
    let cmdline = String::from_utf8_lossy(&cmdline).replace('\0', " ");
    cmdline.split(' ').any(|arg| arg == prefix)
}

/// The guardian's body (`adrc-launch --guard`): waits for the launcher's `done` or its death.
pub fn run(prefix: &str, out: &Path) -> Result<()> {
    for sig in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP] {
        // SAFETY: setting a signal to SIG_IGN involves no handler and no memory.
        unsafe {
            libc::signal(sig, libc::SIG_IGN);
        }
    }
    let mut line = String::new();
    let _ = std::io::stdin().lock().read_line(&mut line);
    if line.trim() == "done" {
        return Ok(());
    }
    eprintln!("launch: the launcher died; stopping its process set");
    let pids: Vec<libc::pid_t> = std::fs::read_dir(out.join("pids"))
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| std::fs::read_to_string(e.path()).ok())
        .filter_map(|t| t.trim().parse().ok())
        .collect();
    let ours = |pid: libc::pid_t| still_ours(pid, prefix);
    let pids: Vec<libc::pid_t> = pids.into_iter().filter(|&p| ours(p)).collect();
    // The kernel has SIGTERMed them already (PR_SET_PDEATHSIG); a second SIGTERM is for one
    // that was frozen, woken first.
    crate::child::wake_stopped(&pids);
    for &pid in &pids {
        // SAFETY: kill(2) on a process of this run (checked just above); no memory involved.
        unsafe {
            libc::kill(pid, libc::SIGTERM);
        }
    }
    let deadline = Instant::now() + GRACE;
    while pids.iter().any(|&p| ours(p)) && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(50));
    }
    for &pid in pids.iter().filter(|&&p| ours(p)) {
        // SAFETY: as above.
        unsafe {
            libc::kill(pid, libc::SIGKILL);
        }
    }
    std::thread::sleep(Duration::from_millis(100));
    adrc_ipc::service::cleanup_run(prefix)
        .with_context(|| format!("removing the shared memory of prefix {prefix}"))?;
    Ok(())
}
