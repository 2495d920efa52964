//! SIGINT, SIGTERM and SIGHUP as a flag: a launcher (or the benchmark) that receives one stops
//! its children and removes their shared memory before it exits, instead of dying at once.

use std::sync::atomic::{AtomicI32, Ordering};

/// The signal that arrived first, 0 before any.
static RECEIVED: AtomicI32 = AtomicI32::new(0);

extern "C" fn on_signal(signal: libc::c_int) {
    // Only the first counts: the exit status names the signal that started the shutdown.
    let _ = RECEIVED.compare_exchange(0, signal, Ordering::SeqCst, Ordering::SeqCst);
}

/// Makes SIGINT, SIGTERM and SIGHUP set a flag instead of killing the process. Children
/// started afterwards get the default dispositions back (exec resets caught signals).
pub fn install_signal_flag() {
    for sig in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP] {
        // SAFETY: the handler only does an atomic compare-exchange (async-signal-safe); the
        // sigaction is zero-initialised and then filled in, as sigaction(2) expects.
        unsafe {
            let mut sa: libc::sigaction = std::mem::zeroed();
            sa.sa_sigaction = on_signal as extern "C" fn(libc::c_int) as usize;
            libc::sigemptyset(&mut sa.sa_mask);
            sa.sa_flags = 0;
            libc::sigaction(sig, &sa, std::ptr::null_mut());
        }
    }
}

/// True once SIGINT/SIGTERM/SIGHUP arrived (with [`install_signal_flag`]).
#[must_use]
pub fn interrupted() -> bool {
    RECEIVED.load(Ordering::SeqCst) != 0
}

/// The first of SIGINT/SIGTERM/SIGHUP that arrived, if any.
#[must_use]
pub fn received() -> Option<libc::c_int> {
    match RECEIVED.load(Ordering::SeqCst) {
        0 => None,
        s => Some(s),
    }
}

/// The shell's exit status for a process ended by `signal`: 128 + its number (130 for SIGINT,
/// 143 for SIGTERM, 129 for SIGHUP), what supervisors and shells expect.
#[must_use]
pub fn exit_status_for(signal: libc::c_int) -> u8 {
    u8::try_from(128 + signal).unwrap_or(255)
}

/// The error of a wait cut short by a signal (binaries map it to [`exit_status_for`]).
#[derive(Debug, Clone, Copy, thiserror::Error)]
#[error("interrupted")]
pub struct Interrupted;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exit_status_is_128_plus_the_signal() {
        assert_eq!(exit_status_for(libc::SIGINT), 130);
        assert_eq!(exit_status_for(libc::SIGTERM), 143);
        assert_eq!(exit_status_for(libc::SIGHUP), 129);
    }
}
