//! Holding a lockstep loop: finding the run's plant, stopping it with SIGSTOP and waiting until
//! the loop has come to rest. Its own module because only lockstep needs it, and it is the one
//! part that signals another process.

use std::time::{Duration, Instant};

use adrc_ipc::service::iceoryx_config;
use adrc_ipc::Role;
use anyhow::{bail, Context, Result};
use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;

use crate::watch::{Watch, POLL};

/// Lockstep: the loop is at rest once nothing new came for this long after the plant stopped
/// and every process answered the newest State (the monitor drains every 2 ms by default).
pub(crate) const QUIET: Duration = Duration::from_millis(3);
/// Lockstep: a stopped loop not at rest within this is stopped again (it comes to rest within
/// ~5 ms here: the monitor's 2 ms drain plus [`QUIET`]).
const REST_WAIT: Duration = Duration::from_millis(100);
/// Lockstep: a loop that has not come to rest within this, however often stopped, is stuck.
const REST_TIMEOUT: Duration = Duration::from_secs(10);

/// kill(2), for holding the plant.
mod signal {
    pub use libc::{SIGCONT, SIGSTOP};

    /// Sends `sig` to `pid`.
    pub fn send(pid: i32, sig: i32) -> std::io::Result<()> {
        // SAFETY: kill(2) takes two integers and touches no memory of ours.
        if unsafe { libc::kill(pid, sig) } == 0 {
            Ok(())
        } else {
            Err(std::io::Error::last_os_error())
        }
    }
}

/// The pid of the run's plant: the live iceoryx2 node named `plant` on the prefix, whose
/// command line names the prefix (a pid is never taken on the node's word alone).
pub(crate) fn plant_pid(prefix: &str) -> Result<i32> {
    let cfg = iceoryx_config(prefix)?;
    let mut pids = Vec::new();
    Node::<ipc::Service>::list(&cfg, |state| {
        if let NodeState::Alive(view) = state {
            let is_plant = view
                .details()
                .as_ref()
                .is_some_and(|d| d.name().as_str() == Role::Plant.name());
            if is_plant {
                if let Ok(pid) = view.id().pid::<ipc::Service>() {
                    pids.push(pid.value());
                }
            }
        }
        CallbackProgression::Continue
    })
    .map_err(|e| anyhow::anyhow!("listing the nodes of {prefix}: {e:?}"))?;
    let [pid] = pids[..] else {
        bail!("expected one live plant node on {prefix}, found pids {pids:?}");
    };
    let cmdline = std::fs::read(format!("/proc/{pid}/cmdline"))
        .with_context(|| format!("reading /proc/{pid}/cmdline"))?;
    if !cmdline.split(|&b| b == 0).any(|a| a == prefix.as_bytes()) {
        bail!(
            "process {pid} holds the plant node of {prefix} but its command line does not name it"
        );
    }
    Ok(pid)
}

/// The plant, stopped until this is dropped (then continued, also on every error path).
pub(crate) struct Stopped {
    pid: i32,
}

impl Stopped {
    fn new(pid: i32) -> Result<Stopped> {
        signal::send(pid, signal::SIGSTOP)
            .with_context(|| format!("SIGSTOP to the plant {pid}"))?;
        Ok(Stopped { pid })
    }
}

impl Drop for Stopped {
    fn drop(&mut self) {
        if let Err(e) = signal::send(self.pid, signal::SIGCONT) {
            eprintln!(
                "adrc-inject: warning: SIGCONT to the plant {}: {e}",
                self.pid
            );
        }
    }
}

/// Waits, with the plant stopped, until the loop is at rest ([`Watch::at_rest`]) and nothing
/// new came for [`QUIET`]; returns the newest tick j, or `None` when it is not at rest within
/// [`REST_WAIT`].
fn come_to_rest(watch: &mut Watch) -> Result<Option<u64>> {
    let started = Instant::now();
    let mut changed = Instant::now();
    loop {
        if watch.poll()? {
            changed = Instant::now();
        }
        if let Some(j) = watch.at_rest().filter(|_| changed.elapsed() >= QUIET) {
            return Ok(Some(j));
        }
        if started.elapsed() > REST_WAIT {
            return Ok(None);
        }
        std::thread::sleep(POLL);
    }
}

/// Stops the plant with the loop at rest at its newest tick j. A plant stopped halfway through
/// publishing a State (iceoryx2 delivers to one subscriber after the other: some readers have
/// it, the controller perhaps not) cannot come to rest: it is let go on until its next State
/// and stopped again. Returns the stopped plant, j and how many stops it took.
pub(crate) fn stop_at_rest(pid: i32, watch: &mut Watch) -> Result<(Stopped, u64, u32)> {
    let started = Instant::now();
    let mut stops = 0;
    loop {
        let stopped = Stopped::new(pid)?;
        stops += 1;
        if let Some(j) = come_to_rest(watch)? {
            return Ok((stopped, j, stops));
        }
        if started.elapsed() > REST_TIMEOUT {
            bail!(
                "the stopped loop did not come to rest within {REST_TIMEOUT:?} ({stops} stops): \
                 newest State {:?}, Torque {:?}, Estimate {:?}, monitor row {:?}",
                watch.now().map(|n| n.1),
                watch.tick_of(watch.torque.sample.map(|t| t.header)),
                watch.tick_of(watch.estimate.sample.map(|e| e.header)),
                watch.monitor_tick()
            );
        }
        let before = watch.now();
        drop(stopped);
        let resumed = Instant::now();
        while watch.now() == before && resumed.elapsed() < REST_WAIT {
            watch.poll()?;
            std::thread::sleep(POLL);
        }
    }
}
