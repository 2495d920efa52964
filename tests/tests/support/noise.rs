//! What the machine did to a run while it ran: the evidence the fault suite needs before it may
//! blame a disturbance of the loop on this shared VM rather than on the code.
//!
//! A [`NoiseSampler`] thread reads, every [`SAMPLE_PERIOD`], for each role's current process
//! (`<run>/pids/<role>.pid`, as the launcher writes them) the kernel's run-queue wait
//! (`/proc/<pid>/schedstat`, field 2: time the task was runnable but not running) and, for every
//! CPU, the hypervisor's steal time (`/proc/stat`, field 8). Together they bound from below how
//! long the machine withheld a CPU from a process that wanted one. A process that *chose* not to
//! run — asleep in a bug, blocked on a lock, dead — accrues neither, so a stall with no wait and
//! no steal behind it is the code's, whatever the timing looks like.
//!
//! Why both: a task that the guest scheduler leaves on the run queue accrues wait; a vCPU that
//! the host deschedules accrues steal for whatever ran on it (the running task is charged
//! neither: with paravirtual steal accounting its run time excludes the stolen time).
//!
//! The record is coarse on purpose: 5 ms samples and steal in USER_HZ units (10 ms here). The
//! suite asks only whether the machine withheld most of a stall of tens of ms.
//!
//! The files are parsed by the monitor's own parsers ([`adrc_monitor::noise::procfs`], which
//! the product's noise record uses too); where the product takes a reading it cannot parse as
//! unknown, this sampler panics: evidence that cannot be read must not read as "none".

use std::fs;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

/// How often the sampler reads `/proc`. Four small files and `/proc/stat` every 5 ms cost well
/// under 1 % of a core.
pub const SAMPLE_PERIOD: Duration = Duration::from_millis(5);

use adrc_monitor::noise::procfs::clock_ticks_per_s;
pub use adrc_monitor::noise::procfs::{parse_schedstat, parse_steal_ns};
/// The roles whose processes are sampled, in the launcher's pid-file names.
pub use adrc_monitor::noise::ROLES;

/// One role's process at one sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ProcSample {
    /// Its pid (a restart changes it).
    pub pid: i32,
    /// CPU time so far, ns (`/proc/<pid>/schedstat` field 1): not evidence of anything, but
    /// it tells a stalled process that spun in its own code from one that slept.
    pub run_ns: u64,
    /// Run-queue wait so far, ns (`/proc/<pid>/schedstat` field 2).
    pub wait_ns: u64,
}

/// One reading of the machine.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Sample {
    /// CLOCK_MONOTONIC, ns (the clock of the samples' `publish_ns`).
    pub mono_ns: u64,
    /// Steal time of each CPU so far, ns.
    pub steal_ns: Vec<u64>,
    /// Per role of [`ROLES`], its process (None: no pid file, or the process is gone).
    pub procs: [Option<ProcSample>; 4],
}

/// The samples of one run.
#[derive(Debug, Clone, Default)]
pub struct NoiseRecord {
    /// In time order.
    pub samples: Vec<Sample>,
}

/// How long the machine withheld a CPU from one role's process over a window.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Withheld {
    /// Run-queue wait of the process plus steal of its CPU(s), ns, over the samples that
    /// bracket the window (so up to one period more on each side).
    Ns { wait_ns: u64, steal_ns: u64 },
    /// The role's process changed or was missing inside the window: a restart, a death — a
    /// fault, never the machine's.
    ProcessChanged,
    /// No samples bracket the window (it lies outside the record).
    Unknown,
}

impl Withheld {
    /// The total, ns (0 when the record cannot say, or the process changed).
    #[must_use]
    pub fn total_ns(self) -> u64 {
        match self {
            Withheld::Ns { wait_ns, steal_ns } => wait_ns + steal_ns,
            Withheld::ProcessChanged | Withheld::Unknown => 0,
        }
    }
}

impl std::fmt::Display for Withheld {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Withheld::Ns { wait_ns, steal_ns } => write!(
                f,
                "{:.1} ms withheld (wait {:.1} + steal {:.1})",
                (wait_ns + steal_ns) as f64 * 1e-6,
                *wait_ns as f64 * 1e-6,
                *steal_ns as f64 * 1e-6
            ),
            Withheld::ProcessChanged => write!(f, "process changed (a restart)"),
            Withheld::Unknown => write!(f, "outside the noise record"),
        }
    }
}

impl NoiseRecord {
    /// What the machine withheld from `role`'s process between `from_ns` and `to_ns`
    /// (CLOCK_MONOTONIC): its run-queue wait plus the steal of `cpu` (every CPU's, summed, when
    /// the role is not pinned: a bound from above of what it may have lost).
    #[must_use]
    pub fn withheld(&self, role: &str, cpu: Option<usize>, from_ns: u64, to_ns: u64) -> Withheld {
        let Some(r) = ROLES.iter().position(|x| *x == role) else {
            panic!("unknown role {role}");
        };
        let s = &self.samples;
        // The last sample at or before `from_ns`, the first at or after `to_ns`.
        let a = s.partition_point(|x| x.mono_ns <= from_ns);
        let b = s.partition_point(|x| x.mono_ns < to_ns);
        if a == 0 || b >= s.len() {
            return Withheld::Unknown;
        }
        let (first, last) = (&s[a - 1], &s[b]);
        let window = &s[a - 1..=b];
        let pid = first.procs[r].map(|p| p.pid);
        if pid.is_none() || window.iter().any(|x| x.procs[r].map(|p| p.pid) != pid) {
            return Withheld::ProcessChanged;
        }
        let wait = |x: &Sample| x.procs[r].map_or(0, |p| p.wait_ns);
        let steal = |x: &Sample| -> u64 {
            match cpu {
                Some(c) => x.steal_ns.get(c).copied().unwrap_or(0),
                None => x.steal_ns.iter().sum(),
            }
        };
        Withheld::Ns {
            wait_ns: wait(last).saturating_sub(wait(first)),
            steal_ns: steal(last).saturating_sub(steal(first)),
        }
    }

    /// CPU time `role`'s process used between two CLOCK_MONOTONIC times, ns (None when the
    /// record cannot say or the process changed).
    #[must_use]
    pub fn run_ns(&self, role: &str, from_ns: u64, to_ns: u64) -> Option<u64> {
        let r = ROLES.iter().position(|x| *x == role)?;
        let s = &self.samples;
        let a = s.partition_point(|x| x.mono_ns <= from_ns);
        let b = s.partition_point(|x| x.mono_ns < to_ns);
        if a == 0 || b >= s.len() {
            return None;
        }
        let (p, q) = (s[a - 1].procs[r]?, s[b].procs[r]?);
        (p.pid == q.pid).then(|| q.run_ns.saturating_sub(p.run_ns))
    }

    /// The share of the whole record `role`'s processes spent on a CPU (run time over
    /// elapsed time, summed over the pids it had).
    #[must_use]
    pub fn run_share(&self, role: &str) -> Option<f64> {
        let r = ROLES.iter().position(|x| *x == role)?;
        let (mut run, mut elapsed) = (0u64, 0u64);
        for w in self.samples.windows(2) {
            if let (Some(a), Some(b)) = (w[0].procs[r], w[1].procs[r]) {
                if a.pid == b.pid {
                    run += b.run_ns.saturating_sub(a.run_ns);
                    elapsed += w[1].mono_ns - w[0].mono_ns;
                }
            }
        }
        (elapsed > 0).then(|| run as f64 / elapsed as f64)
    }

    /// Writes the record as CSV (`mono_ns,steal_ns…,<role>_pid,<role>_run_ns,<role>_wait_ns…`)
    /// into `path`, for the post-mortem of a failed test.
    pub fn write_csv(&self, path: &Path) -> std::io::Result<()> {
        use std::fmt::Write as _;
        let cpus = self.samples.first().map_or(0, |s| s.steal_ns.len());
        let mut out = String::from("mono_ns");
        for c in 0..cpus {
            let _ = write!(out, ",steal{c}_ns");
        }
        for r in ROLES {
            let _ = write!(out, ",{r}_pid,{r}_run_ns,{r}_wait_ns");
        }
        out.push('\n');
        for s in &self.samples {
            let _ = write!(out, "{}", s.mono_ns);
            for v in &s.steal_ns {
                let _ = write!(out, ",{v}");
            }
            for p in &s.procs {
                match p {
                    Some(p) => {
                        let _ = write!(out, ",{},{},{}", p.pid, p.run_ns, p.wait_ns);
                    }
                    None => out.push_str(",,,"),
                }
            }
            out.push('\n');
        }
        fs::write(path, out)
    }

    /// Total steal of every CPU over the record, ns.
    #[must_use]
    pub fn steal_total_ns(&self) -> Vec<u64> {
        match (self.samples.first(), self.samples.last()) {
            (Some(a), Some(b)) => a
                .steal_ns
                .iter()
                .zip(&b.steal_ns)
                .map(|(x, y)| y.saturating_sub(*x))
                .collect(),
            _ => Vec::new(),
        }
    }
}

/// Samples the machine in a thread until [`NoiseSampler::stop`].
#[derive(Debug)]
pub struct NoiseSampler {
    stop: Arc<AtomicBool>,
    handle: Option<JoinHandle<NoiseRecord>>,
}

impl NoiseSampler {
    /// Starts sampling the processes named by `pid_dir/<role>.pid` (which need not exist yet).
    #[must_use]
    pub fn start(pid_dir: PathBuf) -> NoiseSampler {
        let stop = Arc::new(AtomicBool::new(false));
        let flag = Arc::clone(&stop);
        let handle = std::thread::spawn(move || {
            let mut record = NoiseRecord::default();
            while !flag.load(Ordering::Relaxed) {
                record.samples.push(sample(&pid_dir));
                std::thread::sleep(SAMPLE_PERIOD);
            }
            record.samples.push(sample(&pid_dir));
            record
        });
        NoiseSampler {
            stop,
            handle: Some(handle),
        }
    }

    /// Stops the thread and returns what it recorded.
    #[must_use]
    pub fn stop(mut self) -> NoiseRecord {
        self.stop.store(true, Ordering::Relaxed);
        self.handle
            .take()
            .expect("joined once")
            .join()
            .expect("the noise sampler panicked")
    }
}

impl Drop for NoiseSampler {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

fn sample(pid_dir: &Path) -> Sample {
    let mono_ns = adrc_ipc::clock::monotonic_ns();
    let procs = ROLES.map(|role| {
        let pid = fs::read_to_string(pid_dir.join(format!("{role}.pid")))
            .ok()?
            .trim()
            .parse::<i32>()
            .ok()?;
        // A process that exited between the two reads is simply absent from this sample.
        let text = fs::read_to_string(format!("/proc/{pid}/schedstat")).ok()?;
        let (run_ns, wait_ns) = parse_schedstat(&text)
            .unwrap_or_else(|| panic!("/proc/{pid}/schedstat is not `run wait slices`: {text:?}"));
        Some(ProcSample {
            pid,
            run_ns,
            wait_ns,
        })
    });
    let stat = fs::read_to_string("/proc/stat").expect("/proc/stat is readable");
    let steal_ns = parse_steal_ns(&stat, clock_ticks_per_s())
        .unwrap_or_else(|| panic!("/proc/stat has no per-CPU steal column: {stat:.300}"));
    Sample {
        mono_ns,
        steal_ns,
        procs,
    }
}
