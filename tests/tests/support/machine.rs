//! The 2-vCPU machine to one test at a time: a lock within a test binary and across them, and
//! the loops of other runs a test waits out, since a second loop disturbs every timing of ours.

use std::fs;
use std::path::Path;
use std::sync::{Mutex, MutexGuard, PoisonError};
use std::time::{Duration, Instant};

use super::workspace_dir;

/// Serialises the system tests of one test binary: the machine has two cores and the processes
/// busy-wait, so two loops at once would only measure each other. Poison-tolerant: a failed
/// test does not fail the ones after it.
pub fn serial() -> MutexGuard<'static, ()> {
    static LOCK: Mutex<()> = Mutex::new(());
    LOCK.lock().unwrap_or_else(PoisonError::into_inner)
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
