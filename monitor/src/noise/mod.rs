//! What the machine did to a run: the noise record, so that a user can tell a slow loop from a
//! noisy host.
//!
//! While it records, the monitor runs a [`sampler::NoiseSampler`] thread (at nice 19, off the
//! drain loop) that every [`SAMPLE_PERIOD`] reads from `/proc` ([`procfs`]):
//! * per CPU, the hypervisor's steal time (`/proc/stat`) and the interrupts it handled
//!   (`/proc/interrupts`, every row);
//! * per loop process (plant, controller, observer — their pids from the launcher's
//!   `<run dir>/pids/<role>.pid` — and the monitor itself), the CPU it last ran on
//!   (`/proc/<pid>/stat` field 39), its involuntary context switches
//!   (`/proc/<pid>/status`) and its run-queue wait (`/proc/<pid>/schedstat` field 2);
//!
//! and appends each sample as one line to `noise-samples.csv` in the run directory
//! ([`mod@file`]; a monitor continuing the run appends to it). At the end, `adrc-log export` reads
//! the file and puts the record, over the run's ticks, into `summary.json` as `noise`
//! ([`analysis`]): per CPU and per role the totals, which CPUs each process ran on, which
//! sample intervals were noisy and why, and how many slow ticks fell into noisy intervals and
//! how many into quiet ones. The status line shows the same, so far, from the sampler's own
//! samples.
//!
//! Counters are cumulative in `/proc`, so a sample the sampler took late, or a gap while no
//! monitor ran, only makes an interval longer. Anything that cannot be read is unknown, never
//! an error.

pub mod analysis;
pub mod file;
pub mod procfs;
pub mod sampler;

use std::time::Duration;

/// How often the sampler reads `/proc`: 20 small files each time, well under 1 % of a CPU at
/// nice 19, and fine enough to place a tick's trouble within a twentieth of a second.
pub const SAMPLE_PERIOD: Duration = Duration::from_millis(50);

/// The roles whose processes are sampled, in the launcher's pid-file names; the order of
/// [`Sample::procs`].
pub const ROLES: [&str; 4] = ["plant", "controller", "observer", "monitor"];

/// Index of the monitor in [`ROLES`] (its pid is its own, not a pid file's).
pub const MONITOR: usize = 3;

/// One CPU's counters at one sample (None: unknown).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CpuCounters {
    /// Steal time so far, ns (`/proc/stat` counts it in clock ticks, 10 ms here).
    pub steal_ns: Option<u64>,
    /// Interrupts handled so far.
    pub interrupts: Option<u64>,
}

/// One process's counters at one sample (its main thread's, the thread that runs the loop,
/// but for the CPU time).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ProcCounters {
    /// Its pid (a restart changes it).
    pub pid: u32,
    /// The CPU it last ran on.
    pub cpu: Option<u32>,
    /// Involuntary context switches so far.
    pub involuntary_switches: Option<u64>,
    /// CPU time so far of all its threads, ns.
    pub run_ns: Option<u64>,
    /// Time runnable on a run queue without running so far, ns.
    pub wait_ns: Option<u64>,
}

/// One reading of the machine.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Sample {
    /// CLOCK_MONOTONIC, ns (the clock of the samples' `publish_ns`), taken before the reads.
    pub mono_ns: u64,
    /// Per CPU, indexed by CPU number.
    pub cpus: Vec<CpuCounters>,
    /// Per role of [`ROLES`], its process (None: no pid known, or no such process).
    pub procs: [Option<ProcCounters>; 4],
}

#[cfg(test)]
mod tests;
