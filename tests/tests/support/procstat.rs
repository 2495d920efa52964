//! What `/proc` says about a process of a run (CPU time, wake-ups, run-queue delay), read so
//! that a reading that does not parse fails the test instead of passing as zero.

use std::fs;

use super::Run;

impl Run {
    /// CPU time `name` has used so far (user + system, from `/proc/<pid>/stat`), s.
    #[must_use]
    pub fn cpu_seconds(&self, name: &str) -> f64 {
        let pid = self.pid_of(name);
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
}

// Wake-ups of a process of a run (tests/tests/idle_cpu.rs), read so that a reading that does
// not parse fails the test instead of passing it as zero.
impl Run {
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
