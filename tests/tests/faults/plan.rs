//! What a fault test injects and into which run: the horizon, the window of the fault times T
//! and how each test draws its T from the suite seed, the freeze durations, the launcher's
//! restart delay and watchdogs, the scenario, and the two kinds of fault. Kept apart from the
//! checks so that a test and the judge of its run read the same plan.

use std::time::Duration;

use adrc_common::config::{Config, Mode};

use crate::support::{fnv1a, scenario, suite_seed, XorShift};

/// Horizon of every run, s.
pub const HORIZON_S: f64 = 6.0;
/// The faults happen at T ∈ [FAULT_FROM_S, FAULT_TO_S).
pub const FAULT_FROM_S: f64 = 1.5;
pub const FAULT_TO_S: f64 = 3.0;
/// SIGSTOP duration of a loop process, s.
pub const FREEZE_S: f64 = 0.3;
/// SIGSTOP duration of the monitor, s: a second, which its queues (4096 samples) hold and the
/// plant must not notice (issue 9).
const MONITOR_FREEZE_S: f64 = 1.0;

/// How long `roles` are frozen for.
pub fn freeze_s(roles: &[&str]) -> f64 {
    if roles == ["monitor"] {
        MONITOR_FREEZE_S
    } else {
        FREEZE_S
    }
}
/// The launcher's restart delay, s.
pub const RESTART_DELAY_S: &str = "0.1";
/// Watchdog of one launcher run (a killed plant runs the horizon twice).
pub const RUN_TIMEOUT: Duration = Duration::from_secs(90);
/// How long a test waits for the loops of other runs on this machine to end before it starts
/// its own (then it proceeds and says so).
pub const OTHERS_WAIT: Duration = Duration::from_secs(60);
/// T of the test `name`, s (ms resolution).
pub fn fault_time(name: &str) -> f64 {
    let mut rng = XorShift::new(suite_seed() ^ fnv1a(name));
    (rng.uniform(FAULT_FROM_S, FAULT_TO_S) * 1000.0).floor() / 1000.0
}

/// The paper scenario, realtime, [`HORIZON_S`], pulses at half amplitude (see the doc of faults.rs).
pub fn fault_config() -> Config {
    let mut c = scenario(HORIZON_S, Mode::Realtime);
    c.disturbance.pulse_amplitude_nm *= 0.5;
    c
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    Kill,
    Freeze,
}

impl Action {
    pub fn name(self) -> &'static str {
        match self {
            Action::Kill => "kill",
            Action::Freeze => "freeze",
        }
    }
}

/// The pinned CPU of each role of the noise record (`runtime.<role>.core`).
pub fn role_cpus(config: &Config) -> [Option<usize>; 4] {
    let r = &config.runtime;
    [
        r.plant.core,
        r.controller.core,
        r.observer.core,
        r.monitor.core,
    ]
}
