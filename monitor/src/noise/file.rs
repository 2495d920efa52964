//! `noise-samples.csv`: the noise record in the run directory, one sample a line, appended by
//! the sampler as it goes (a killed monitor loses at most the line it was writing) and read by
//! `adrc-log export`.
//!
//! Each monitor session starts with a header line naming the columns, so the file of a run
//! whose monitor was restarted holds one header per session; the CPU count comes from the
//! header. Empty fields are unknown. A line that does not fit its header (a torn last line,
//! damage) is skipped and counted, never an error.
//!
//! ```text
//! mono_ns,cpu0_steal_ns,cpu0_interrupts,cpu1_steal_ns,cpu1_interrupts,plant_pid,plant_cpu,plant_ivcs,plant_run_ns,plant_wait_ns,controller_pid,…,monitor_wait_ns
//! 695134275265,1270000000,154087,1340000000,153812,4242,0,2824,…
//! ```

use std::fmt::Write as _;
use std::path::Path;

use super::{CpuCounters, ProcCounters, Sample, ROLES};

/// The noise record in a run directory.
pub const NOISE_FILE: &str = "noise-samples.csv";

/// The per-CPU columns, after `cpuN_`.
const CPU_COLUMNS: [&str; 2] = ["steal_ns", "interrupts"];
/// The per-role columns, after `<role>_`.
const ROLE_COLUMNS: [&str; 5] = ["pid", "cpu", "ivcs", "run_ns", "wait_ns"];

/// The header line of a record of `cpus` CPUs (without the newline).
#[must_use]
pub fn header(cpus: usize) -> String {
    let mut h = String::from("mono_ns");
    for c in 0..cpus {
        for col in CPU_COLUMNS {
            let _ = write!(h, ",cpu{c}_{col}");
        }
    }
    for r in ROLES {
        for col in ROLE_COLUMNS {
            let _ = write!(h, ",{r}_{col}");
        }
    }
    h
}

/// One sample as a line of a record of `cpus` CPUs (with the newline; CPUs beyond `cpus` are
/// left out, missing ones empty).
#[must_use]
pub fn line(s: &Sample, cpus: usize) -> String {
    let opt = |v: Option<u64>| v.map(|v| v.to_string()).unwrap_or_default();
    let mut l = s.mono_ns.to_string();
    for c in 0..cpus {
        let x = s.cpus.get(c).copied().unwrap_or_default();
        let _ = write!(l, ",{},{}", opt(x.steal_ns), opt(x.interrupts));
    }
    for p in &s.procs {
        match p {
            Some(p) => {
                let _ = write!(
                    l,
                    ",{},{},{},{},{}",
                    p.pid,
                    opt(p.cpu.map(u64::from)),
                    opt(p.involuntary_switches),
                    opt(p.run_ns),
                    opt(p.wait_ns)
                );
            }
            None => l.push_str(",,,,,"),
        }
    }
    l.push('\n');
    l
}

/// A record read back.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Parsed {
    /// The samples, in file order.
    pub samples: Vec<Sample>,
    /// Lines skipped: not a header and not a sample of the header before them.
    pub bad_lines: usize,
}

/// The CPU count a header line names, None when it is not a header.
fn header_cpus(l: &str) -> Option<usize> {
    let cols = l.split(',').count();
    let fixed = 1 + ROLES.len() * ROLE_COLUMNS.len();
    let cpus = cols.checked_sub(fixed)? / CPU_COLUMNS.len();
    (header(cpus) == l).then_some(cpus)
}

/// Parses one sample line of a record of `cpus` CPUs.
fn parse_line(l: &str, cpus: usize) -> Option<Sample> {
    let f: Vec<&str> = l.split(',').collect();
    if f.len() != 1 + cpus * CPU_COLUMNS.len() + ROLES.len() * ROLE_COLUMNS.len() {
        return None;
    }
    // Empty: unknown; anything else must be a number.
    let opt = |s: &str| -> Option<Option<u64>> {
        if s.is_empty() {
            Some(None)
        } else {
            s.parse().ok().map(Some)
        }
    };
    let mono_ns = f[0].parse().ok()?;
    let mut cpu_list = Vec::with_capacity(cpus);
    for c in 0..cpus {
        let i = 1 + c * CPU_COLUMNS.len();
        cpu_list.push(CpuCounters {
            steal_ns: opt(f[i])?,
            interrupts: opt(f[i + 1])?,
        });
    }
    let mut procs = [None; 4];
    for (r, slot) in procs.iter_mut().enumerate() {
        let i = 1 + cpus * CPU_COLUMNS.len() + r * ROLE_COLUMNS.len();
        let Some(pid) = opt(f[i])? else {
            // No process: the other fields must be empty too.
            if f[i + 1..i + ROLE_COLUMNS.len()]
                .iter()
                .any(|x| !x.is_empty())
            {
                return None;
            }
            continue;
        };
        *slot = Some(ProcCounters {
            pid: u32::try_from(pid).ok()?,
            cpu: opt(f[i + 1])?.map(u32::try_from).transpose().ok()?,
            involuntary_switches: opt(f[i + 2])?,
            run_ns: opt(f[i + 3])?,
            wait_ns: opt(f[i + 4])?,
        });
    }
    Some(Sample {
        mono_ns,
        cpus: cpu_list,
        procs,
    })
}

/// Parses a record's text.
#[must_use]
pub fn parse(text: &str) -> Parsed {
    let mut out = Parsed::default();
    let mut cpus = None;
    for l in text.lines() {
        if l.is_empty() {
            continue;
        }
        if let Some(n) = header_cpus(l) {
            cpus = Some(n);
            continue;
        }
        match cpus.and_then(|n| parse_line(l, n)) {
            Some(s) => out.samples.push(s),
            None => out.bad_lines += 1,
        }
    }
    out
}

/// Reads `dir/noise-samples.csv`; None when there is none (an in-process run, a monitor of
/// an older version).
///
/// # Errors
/// The file exists but cannot be read.
pub fn read(dir: &Path) -> std::io::Result<Option<Parsed>> {
    match std::fs::read(dir.join(NOISE_FILE)) {
        Ok(bytes) => Ok(Some(parse(&String::from_utf8_lossy(&bytes)))),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(e),
    }
}
