//! CLOCK_MONOTONIC, comparable across the processes of one host.

/// Now, on CLOCK_MONOTONIC, ns.
#[must_use]
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC is always supported on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// Sleeps until the absolute CLOCK_MONOTONIC time `deadline_ns` (no drift from relative sleeps).
pub fn sleep_until_ns(deadline_ns: u64) {
    let ts = libc::timespec {
        tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long,
    };
    loop {
        // SAFETY: valid timespec; a null remainder is allowed with TIMER_ABSTIME.
        let rc = unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &ts,
                std::ptr::null_mut(),
            )
        };
        // EINTR (a signal): sleep again towards the same absolute time, unless it has passed.
        if rc != libc::EINTR || monotonic_ns() >= deadline_ns {
            return;
        }
    }
}

/// Sleeps until `margin_ns` before `deadline_ns`, then spins to it: the usual cure for a
/// sleep that wakes tens of µs late (docs/design.md, Waiting and pinning). Returns the time it actually got there.
pub fn sleep_then_spin_until_ns(deadline_ns: u64, margin_ns: u64) -> u64 {
    if deadline_ns > margin_ns {
        let wake = deadline_ns - margin_ns;
        if monotonic_ns() < wake {
            sleep_until_ns(wake);
        }
    }
    spin_until_ns(deadline_ns)
}

/// Spins until the CLOCK_MONOTONIC time `deadline_ns`; returns the time it got there.
pub fn spin_until_ns(deadline_ns: u64) -> u64 {
    loop {
        let now = monotonic_ns();
        if now >= deadline_ns {
            return now;
        }
        std::hint::spin_loop();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn monotonic_never_goes_back() {
        let a = monotonic_ns();
        let b = monotonic_ns();
        assert!(b >= a);
    }

    #[test]
    fn sleep_until_does_not_return_early() {
        let target = monotonic_ns() + 2_000_000;
        sleep_until_ns(target);
        assert!(monotonic_ns() >= target);
        let target = monotonic_ns() + 1_000_000;
        assert!(sleep_then_spin_until_ns(target, 200_000) >= target);
    }
}
