//! Reading `/proc`: the parsers take the files' text (so they are tested on fixtures), and
//! [`ProcFs`] reads them under a root directory (`/proc`, or a fake tree in the tests).
//!
//! Every reading fails open: a file that is missing, unreadable or not in the expected form
//! gives `None` ("unknown"), never an error — a kernel without `/proc/interrupts`, a process
//! that exited between two reads, a container that hides steal. Which of those it was does not
//! change what the record can say, so the parsers do not tell them apart.

use std::path::{Path, PathBuf};

use super::{CpuCounters, ProcCounters};

/// The fields of one `cpuN` line of `/proc/stat` the record uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CpuTimes {
    /// N.
    pub cpu: usize,
    /// The hypervisor's steal time, in clock ticks (USER_HZ, `sysconf(_SC_CLK_TCK)`).
    pub steal_ticks: u64,
}

/// The `cpuN` lines of `/proc/stat` (not the aggregate `cpu` line), in file order. None when
/// there is none, or one is short or not numbers: a line that cannot be read must not read as
/// "no steal".
#[must_use]
pub fn parse_cpu_times(stat: &str) -> Option<Vec<CpuTimes>> {
    let mut out = Vec::new();
    for line in stat.lines() {
        let mut f = line.split_whitespace();
        let Some(name) = f.next() else { continue };
        let Some(n) = name.strip_prefix("cpu").filter(|n| !n.is_empty()) else {
            continue;
        };
        let cpu = n.parse().ok()?;
        // user nice system idle iowait irq softirq steal …
        let steal_ticks = f.nth(7)?.parse().ok()?;
        out.push(CpuTimes { cpu, steal_ticks });
    }
    (!out.is_empty()).then_some(out)
}

/// The steal time of every CPU so far, ns, indexed by CPU number (a CPU `/proc/stat` leaves
/// out, being offline, has 0). None as [`parse_cpu_times`].
#[must_use]
pub fn parse_steal_ns(stat: &str, ticks_per_s: u64) -> Option<Vec<u64>> {
    let times = parse_cpu_times(stat)?;
    let n = times.iter().map(|t| t.cpu + 1).max().unwrap_or(0);
    let mut out = vec![0; n];
    for t in times {
        out[t.cpu] = ticks_to_ns(t.steal_ticks, ticks_per_s);
    }
    Some(out)
}

fn ticks_to_ns(ticks: u64, ticks_per_s: u64) -> u64 {
    ticks.saturating_mul(1_000_000_000 / ticks_per_s.max(1))
}

/// The interrupts each CPU has handled so far, summed over every row of `/proc/interrupts`
/// (device interrupts and the per-CPU ones: timer, rescheduling and function-call IPIs, …),
/// indexed by CPU number (from the header's `CPUn` names; a CPU the header leaves out has
/// None). Rows with fewer numbers than CPUs (`ERR:`, `MIS:`, machine-wide counts) are left out.
/// None when the header is not there.
#[must_use]
pub fn parse_interrupts(text: &str) -> Option<Vec<Option<u64>>> {
    let mut lines = text.lines();
    let header: Vec<usize> = lines
        .next()?
        .split_whitespace()
        .map(|c| c.strip_prefix("CPU")?.parse().ok())
        .collect::<Option<_>>()?;
    let n = header.iter().map(|c| c + 1).max()?;
    let mut sums = vec![0u64; header.len()];
    for line in lines {
        let Some((_, rest)) = line.split_once(':') else {
            continue;
        };
        let counts: Vec<u64> = rest
            .split_whitespace()
            .take(header.len())
            .map_while(|f| f.parse().ok())
            .collect();
        if counts.len() < header.len() {
            continue;
        }
        for (s, c) in sums.iter_mut().zip(counts) {
            *s = s.saturating_add(c);
        }
    }
    let mut out = vec![None; n];
    for (cpu, s) in header.into_iter().zip(sums) {
        out[cpu] = Some(s);
    }
    Some(out)
}

/// `nonvoluntary_ctxt_switches` of `/proc/<pid>/status`: how often the kernel took the CPU
/// from the task while it could still run (preempted, or handing the CPU to another task at a
/// `sched_yield`).
#[must_use]
pub fn parse_involuntary_switches(status: &str) -> Option<u64> {
    status
        .lines()
        .find_map(|l| l.strip_prefix("nonvoluntary_ctxt_switches:"))?
        .trim()
        .parse()
        .ok()
}

/// Field 39 of `/proc/<pid>/stat` (`processor`): the CPU the task last ran on. The fields are
/// counted after the command name's closing parenthesis, since the name (field 2) may itself
/// hold spaces and parentheses.
#[must_use]
pub fn parse_processor(stat: &str) -> Option<u32> {
    let (_, rest) = stat.rsplit_once(')')?;
    // `rest` starts with field 3 (state).
    rest.split_whitespace().nth(39 - 3)?.parse().ok()
}

/// Fields 1 and 2 of `/proc/<pid>/schedstat` (`run_ns wait_ns timeslices`): CPU time and
/// time spent runnable on a run queue without running, ns.
#[must_use]
pub fn parse_schedstat(text: &str) -> Option<(u64, u64)> {
    let f: Vec<&str> = text.split_whitespace().collect();
    (f.len() == 3).then_some(())?;
    Some((f[0].parse().ok()?, f[1].parse().ok()?))
}

/// The kernel's clock ticks per second (USER_HZ), the unit of `/proc/stat`.
#[must_use]
pub fn clock_ticks_per_s() -> u64 {
    // SAFETY: sysconf has no preconditions.
    let t = unsafe { libc::sysconf(libc::_SC_CLK_TCK) };
    // 100 is USER_HZ on every architecture Linux runs this on; a failed sysconf must not turn
    // steal into nonsense.
    if t > 0 {
        t as u64
    } else {
        100
    }
}

/// `/proc`, or a directory laid out like it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ProcFs {
    root: PathBuf,
    ticks_per_s: u64,
}

impl ProcFs {
    /// The machine's `/proc`.
    #[must_use]
    pub fn system() -> ProcFs {
        ProcFs::new(Path::new("/proc"), clock_ticks_per_s())
    }

    /// The tree under `root`, its `/proc/stat` in `ticks_per_s` clock ticks.
    #[must_use]
    pub fn new(root: &Path, ticks_per_s: u64) -> ProcFs {
        ProcFs {
            root: root.to_path_buf(),
            ticks_per_s,
        }
    }

    /// The root directory.
    #[must_use]
    pub fn root(&self) -> &Path {
        &self.root
    }

    fn read(&self, rel: &str) -> Option<String> {
        std::fs::read_to_string(self.root.join(rel)).ok()
    }

    /// The CPU time of every thread of `pid`, ns (None: its tasks cannot be listed, or a
    /// thread's schedstat not read — a thread that ended meanwhile is left out).
    fn threads_run_ns(&self, pid: u32) -> Option<u64> {
        let dir = std::fs::read_dir(self.root.join(format!("{pid}/task"))).ok()?;
        let mut total = 0u64;
        let mut any = false;
        for entry in dir.flatten() {
            let Ok(text) = std::fs::read_to_string(entry.path().join("schedstat")) else {
                continue;
            };
            total = total.saturating_add(parse_schedstat(&text)?.0);
            any = true;
        }
        any.then_some(total)
    }

    /// Every CPU's counters so far, indexed by CPU number (empty when neither `stat` nor
    /// `interrupts` can be read).
    #[must_use]
    pub fn cpus(&self) -> Vec<CpuCounters> {
        let steal = self
            .read("stat")
            .and_then(|s| parse_steal_ns(&s, self.ticks_per_s));
        let irqs = self.read("interrupts").and_then(|s| parse_interrupts(&s));
        let n = steal
            .as_ref()
            .map_or(0, Vec::len)
            .max(irqs.as_ref().map_or(0, Vec::len));
        (0..n)
            .map(|c| CpuCounters {
                steal_ns: steal.as_ref().and_then(|s| s.get(c).copied()),
                interrupts: irqs.as_ref().and_then(|i| i.get(c).copied().flatten()),
            })
            .collect()
    }

    /// The counters of process `pid`, None when it does not exist (`<pid>/stat` cannot be
    /// read); each field is None on its own when its file cannot be read. Its CPU, switches and
    /// wait are its main thread's (the one that runs the loop); its CPU time is every thread's
    /// (`<pid>/task/*/schedstat`, the main thread's alone when the tasks cannot be listed), so
    /// that the monitor's sampler and sync threads count as the loop's own use of its CPU.
    #[must_use]
    pub fn process(&self, pid: u32) -> Option<ProcCounters> {
        let stat = self.read(&format!("{pid}/stat"))?;
        let sched = self
            .read(&format!("{pid}/schedstat"))
            .and_then(|s| parse_schedstat(&s));
        Some(ProcCounters {
            pid,
            cpu: parse_processor(&stat),
            involuntary_switches: self
                .read(&format!("{pid}/status"))
                .and_then(|s| parse_involuntary_switches(&s)),
            run_ns: self.threads_run_ns(pid).or(sched.map(|s| s.0)),
            wait_ns: sched.map(|s| s.1),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// As this 2-vCPU VM's, shortened.
    const STAT: &str = "cpu  1025 0 715 39146 77 0 19 9 0 0\n\
                        cpu0 373 0 317 19794 7 0 6 2 0 0\n\
                        cpu1 652 0 398 19352 69 0 13 7 0 0\n\
                        intr 73722 0 0 0 0\nctxt 123\nbtime 1\n";
    const INTERRUPTS: &str = "           CPU0       CPU1       \n \
         24:          1          0  IO-APIC   5-edge      ACPI:Ged\n \
         26:          0          2  IO-APIC   4-edge      ttyS0\n\
        NMI:          0          0   Non-maskable interrupts\n\
        LOC:     140259     140397   Local timer interrupts\n\
        RES:      13827      13413   Rescheduling interrupts\n\
        ERR:          0\n\
        MIS:          0\n";

    #[test]
    fn steal_comes_from_the_cpu_lines_in_clock_ticks() {
        assert_eq!(
            parse_steal_ns(STAT, 100),
            Some(vec![20_000_000, 70_000_000])
        );
        // An offline CPU is left out of /proc/stat: indexed by number, it reads 0.
        let gap = "cpu 0 0 0 0 0 0 0 0\ncpu0 1 0 0 0 0 0 0 3\ncpu2 1 0 0 0 0 0 0 5\n";
        assert_eq!(
            parse_steal_ns(gap, 100),
            Some(vec![30_000_000, 0, 50_000_000])
        );
        // Short or garbled: unknown, not "no steal".
        assert_eq!(parse_steal_ns("cpu0 1 2 3\n", 100), None);
        assert_eq!(parse_steal_ns("cpu0 1 2 3 4 5 6 7 x\n", 100), None);
        assert_eq!(parse_steal_ns("intr 9\n", 100), None);
        assert_eq!(parse_steal_ns("", 100), None);
    }

    #[test]
    fn interrupts_sum_every_per_cpu_row() {
        assert_eq!(
            parse_interrupts(INTERRUPTS),
            Some(vec![Some(1 + 140259 + 13827), Some(2 + 140397 + 13413)])
        );
        // CPUs named in the header, CPU1 offline.
        let gap = "  CPU0 CPU2\n LOC: 5 7 Local timer\n";
        assert_eq!(parse_interrupts(gap), Some(vec![Some(5), None, Some(7)]));
        assert_eq!(parse_interrupts(""), None);
        assert_eq!(parse_interrupts("garbage here\nLOC: 1 2\n"), None);
    }

    #[test]
    fn a_process_reads_from_status_stat_and_schedstat() {
        let status = "Name:\tcontroller\nState:\tR (running)\nvoluntary_ctxt_switches:\t342\n\
                      nonvoluntary_ctxt_switches:\t5554\n";
        assert_eq!(parse_involuntary_switches(status), Some(5554));
        assert_eq!(parse_involuntary_switches("Name:\tx\n"), None);
        // This machine's `cat /proc/self/stat`, with a command name that has a space and a
        // parenthesis in it: field 39 is 1.
        let stat = "3346 (c at) x) R 3336 3336 2133 0 -1 4194304 100 0 0 0 0 0 0 0 20 0 1 0 \
                    20560 3133440 354 18446744073709551615 94594701398016 94594701417897 \
                    140726000593168 0 0 0 0 0 0 0 0 0 17 1 0 0 0 0 0 94594701433904";
        assert_eq!(parse_processor(stat), Some(1));
        assert_eq!(parse_processor("3346 (cat) R 1 2"), None);
        assert_eq!(parse_schedstat("123 456 7\n"), Some((123, 456)));
        assert_eq!(parse_schedstat("123 x 7"), None);
        assert_eq!(parse_schedstat(""), None);
    }
}
