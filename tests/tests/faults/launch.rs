//! Running the launcher for a fault test, and what its `faults.log` and pid files must say it
//! did: the machine to the test alone, the run with its noise record, the pid of a replaced
//! process, and exactly the injected restarts.

use std::ffi::OsString;
use std::path::{Path, PathBuf};

use adrc_common::config::Config;

use crate::plan::{OTHERS_WAIT, RESTART_DELAY_S, RUN_TIMEOUT};
use crate::support::noise::{NoiseRecord, NoiseSampler};
use crate::support::{machine_serial, wait_for_other_loops, MachineGuard, Run};

/// `pids/<role>.pid` names a live successor, not the process the launcher's `faults.log`
/// says it hit with `action` (`kill` or `restart`).
pub fn assert_pid_file_follows(out: &Path, action: &str, role: &str, log: &str) {
    let hit = log
        .lines()
        .find(|l| l.contains(&format!(" {action} {role} pid=")))
        .and_then(|l| l.rsplit("pid=").next())
        .map(|p| p.trim().to_string())
        .unwrap_or_else(|| panic!("faults.log does not record the {action} of {role}:\n{log}"));
    let current = std::fs::read_to_string(out.join(format!("pids/{role}.pid")))
        .unwrap_or_default()
        .trim()
        .to_string();
    assert!(
        !current.is_empty() && current != hit,
        "pids/{role}.pid holds {current:?}, the {action} hit {hit}"
    );
}

/// Waits (up to [`OTHERS_WAIT`]) until no other loop runs on this machine; notes any left.
fn wait_for_quiet_machine(run: &Run) {
    let others = wait_for_other_loops(&run.prefix, OTHERS_WAIT);
    if !others.is_empty() {
        eprintln!("note: other loops share this machine's 2 vCPUs during the run: {others:?}");
    }
}

/// Runs `scripts/launch.sh` with `faults` to completion (exit 0 required) into `<run>/launch`,
/// with the machine's noise record of the run beside it.
pub fn launch(run: &mut Run, config: &Path, faults: &[String]) -> (PathBuf, NoiseRecord) {
    let mut extra: Vec<OsString> = vec![
        "--restart".into(),
        "on-failure".into(),
        "--restart-delay".into(),
        RESTART_DELAY_S.into(),
    ];
    for f in faults {
        extra.extend(["--fault".into(), f.into()]);
    }
    let what = format!("launch.sh {faults:?} (1: a process failed or a torque bound was violated)");
    let sampler = NoiseSampler::start(run.path("launch").join("pids"));
    let out = run.launch(config, extra, RUN_TIMEOUT, &what);
    let noise = sampler.stop();
    // Kept with the run directory when the test fails.
    if let Err(e) = noise.write_csv(&out.join("noise.csv")) {
        eprintln!("note: cannot write noise.csv: {e}");
    }
    (out, noise)
}

/// The start of every test that runs a loop: the machine to itself (no other test of this kind,
/// no other loop left running), a run of its own prefix, and `config` written into it.
pub fn quiet_run(name: &str, config: &Config) -> (MachineGuard, Run, PathBuf) {
    let serial = machine_serial();
    let run = Run::new(name);
    wait_for_quiet_machine(&run);
    let config_path = run.write_config("config.toml", config);
    (serial, run, config_path)
}

/// `faults.log` restarted each role exactly `expected(role)` times, each for a SIGKILL (status
/// 137): a process that died again, or a crash loop the launcher papered over, fails.
pub fn assert_restarts_logged(log: &str, expected: &dyn Fn(&str) -> u64) {
    for role in ["plant", "controller", "observer", "monitor"] {
        let restarts: Vec<&str> = log
            .lines()
            .filter(|l| l.contains(&format!(" restart {role} status=")))
            .collect();
        assert_eq!(
            restarts.len() as u64,
            expected(role),
            "faults.log restarted the {role} {} times, {} injected:\n{log}",
            restarts.len(),
            expected(role)
        );
        for l in restarts {
            assert!(
                l.ends_with("status=137"),
                "the {role} was restarted after exiting on its own, not after the injected \
                 SIGKILL: {l}"
            );
        }
    }
}
