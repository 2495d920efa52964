//! Process scheduling: CPU pinning, SCHED_FIFO, memory locking. The OS may refuse each of them
//! (no CAP_SYS_NICE in a container, fewer cores than configured); that is a warning, not a crash.

use adrc_common::config::{ProcessConfig, WaitStrategy};

/// Timer slack of a process that waits `scheduled`, ns. Linux lets a SCHED_OTHER sleep end up
/// to 50 µs late by default (`PR_SET_TIMERSLACK`, to batch wake-ups); a scheduled wait's margin
/// would have to cover that on every tick.
const SCHEDULED_TIMER_SLACK_NS: libc::c_ulong = 1_000;

/// Applies `config` to the calling process (its main thread), all but its SCHED_FIFO priority
/// ([`enter_loop`], once the ports exist); returns one warning per refusal.
#[must_use]
pub fn apply(config: &ProcessConfig) -> Vec<String> {
    let mut warnings = Vec::new();
    if let Some(core) = config.core {
        let cores = core_affinity::get_core_ids().unwrap_or_default();
        match cores.iter().find(|c| c.id == core) {
            Some(id) => {
                if !core_affinity::set_for_current(*id) {
                    warnings.push(format!("could not pin to CPU {core}; running unpinned"));
                }
            }
            None => warnings.push(format!(
                "CPU {core} does not exist here (CPUs: {:?}); running unpinned",
                cores.iter().map(|c| c.id).collect::<Vec<_>>()
            )),
        }
    }
    if config.wait == WaitStrategy::Scheduled {
        // SAFETY: prctl(PR_SET_TIMERSLACK) takes one integer argument and changes only the
        // calling thread's (here the main thread's, inherited by later threads) timer slack.
        let rc = unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, SCHEDULED_TIMER_SLACK_NS) };
        if rc != 0 {
            warnings.push(format!(
                "cannot lower the timer slack ({}); scheduled waits may wake up to 50 µs late",
                std::io::Error::last_os_error()
            ));
        }
    }
    if config.lock_memory {
        // SAFETY: plain syscall; flags are valid constants.
        let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
        if rc != 0 {
            warnings.push(format!(
                "mlockall refused ({}); pages fault in during the loop's first seconds \
                 (run as root, raise `ulimit -l` above ~32 MB, or set lock_memory = false)",
                std::io::Error::last_os_error()
            ));
        }
    }
    warnings
}

/// The process's memory is locked and its iceoryx2 ports exist: from here on it runs its loop.
/// Moves it to SCHED_FIFO at `config.fifo_priority`, if set, and (with `lock_memory`) has the
/// mappings made from now on locked page by page as they are touched rather than whole when
/// they are made; returns a warning per refusal.
///
/// Both come last for the same reason: the ~8 ms of `mlockall` and port creation (which
/// faults the shared memory in) ran at the loop's priority otherwise, and a SCHED_FIFO process
/// keeps its CPU through a system call against a peer of equal priority; and a peer that
/// restarts maps new ports into every process it talks to, which `MCL_FUTURE` alone would
/// fault in whole, ~1 MB at once, inside a tick (measured: a restarted controller held the
/// plant for 8 ms, then cost two deadline misses).
#[must_use]
pub fn enter_loop(config: &ProcessConfig) -> Vec<String> {
    let mut warnings = Vec::new();
    if config.lock_memory {
        // Without MCL_CURRENT this changes only how later mappings are locked; the current
        // ones stay locked and resident.
        // SAFETY: plain syscall; flags are valid constants.
        let rc = unsafe { libc::mlockall(libc::MCL_FUTURE | libc::MCL_ONFAULT) };
        let refused = std::io::Error::last_os_error();
        // EPERM and ENOMEM: `apply` has said that memory cannot be locked here.
        if rc != 0 && !matches!(refused.raw_os_error(), Some(libc::EPERM | libc::ENOMEM)) {
            warnings.push(format!(
                "cannot lock later mappings on fault ({refused}); a restarted peer's ports \
                 are faulted in whole"
            ));
        }
    }
    if let Some(priority) = config.fifo_priority {
        let param = libc::sched_param {
            sched_priority: priority,
        };
        // SAFETY: plain syscall on the calling process with a valid sched_param.
        let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
        if rc != 0 {
            warnings.push(format!(
                "SCHED_FIFO priority {priority} refused ({}); running SCHED_OTHER",
                std::io::Error::last_os_error()
            ));
        }
    }
    warnings
}

/// Lowers the calling thread to the weakest CFS share (nice 19), for background work that
/// shares a CPU with the loop; returns a warning if the kernel refused.
pub fn background_thread() -> Option<String> {
    // SAFETY: gettid and setpriority have no preconditions; PRIO_PROCESS with a thread id
    // applies to that thread only on Linux.
    let rc = unsafe {
        let tid = libc::gettid();
        libc::setpriority(libc::PRIO_PROCESS, tid as libc::id_t, 19)
    };
    (rc != 0).then(|| {
        format!(
            "cannot lower a background thread's priority ({})",
            std::io::Error::last_os_error()
        )
    })
}

/// Gives up the CPU to another runnable thread (the `yield` wait strategy).
pub fn yield_now() {
    // SAFETY: sched_yield has no preconditions.
    unsafe { libc::sched_yield() };
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_core_that_does_not_exist_is_a_warning() {
        let cfg = ProcessConfig {
            core: Some(100_000),
            ..ProcessConfig::default()
        };
        let w = apply(&cfg);
        assert_eq!(w.len(), 1);
        assert!(w[0].contains("CPU 100000 does not exist"), "{w:?}");
    }

    /// A `kB` line of this process's /proc status (`VmLck`, `VmRSS`).
    fn status_kb(key: &str) -> u64 {
        let status = std::fs::read_to_string("/proc/self/status").expect("/proc/self/status");
        status
            .lines()
            .find_map(|l| l.strip_prefix(key)?.strip_prefix(':'))
            .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
            .unwrap_or_else(|| panic!("a {key} line"))
    }

    fn locked_kb() -> u64 {
        status_kb("VmLck")
    }

    #[test]
    fn the_loop_processes_lock_their_memory_by_default_or_say_why_not() {
        let rt = adrc_common::config::RuntimeConfig::default();
        for p in [&rt.plant, &rt.controller, &rt.observer] {
            assert!(p.lock_memory, "{p:?}");
        }
        assert!(!rt.monitor.lock_memory, "the monitor grows with the run");
        let w = apply(&ProcessConfig {
            lock_memory: true,
            ..ProcessConfig::default()
        });
        // Both ways are correct behaviour; silence with nothing locked is not.
        match w.as_slice() {
            [] => assert!(locked_kb() > 0, "mlockall succeeded but nothing is locked"),
            [warning] => assert!(warning.contains("mlockall refused"), "{warning}"),
            more => panic!("one warning at most: {more:?}"),
        }
        // A page mapped after the call is locked too (MCL_FUTURE): the ports come later.
        if w.is_empty() {
            let before = locked_kb();
            let pages = std::hint::black_box(vec![1u8; 4 << 20]);
            assert!(locked_kb() >= before + 4000, "a new 4 MB mapping is locked");
            drop(pages);
            // Once in the loop, a new mapping is locked as it is touched, not faulted in when it
            // is made (VmLck counts it at once; what is resident says when it is faulted in).
            let locked = ProcessConfig {
                lock_memory: true,
                ..ProcessConfig::default()
            };
            assert_eq!(enter_loop(&locked), Vec::<String>::new());
            let before = status_kb("VmRSS");
            let mut reserved = std::hint::black_box(Vec::<u8>::with_capacity(16 << 20));
            assert!(
                status_kb("VmRSS") < before + 8000,
                "an untouched 16 MB mapping is not faulted in: {} kB resident, {before} before",
                status_kb("VmRSS")
            );
            reserved.resize(16 << 20, 1);
            assert!(
                status_kb("VmRSS") >= before + 16000,
                "touched, it is resident"
            );
            drop(std::hint::black_box(reserved));
        }
    }
}
