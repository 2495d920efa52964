//! Helpers of the multi-process system tests: binaries, unique run prefixes, run directories,
//! child processes with a watchdog, and a guard that leaves nothing behind.
//!
//! Every wait is bounded: when a timeout expires, or a process of the run dies unexpectedly,
//! the whole process set of the run is SIGKILLed and the test fails with the tails of every log.
//! The [`Run`] guard SIGKILLs whatever is still running when it is dropped (a failed assertion
//! included) and removes the run's iceoryx2 resources, so a failing test leaves nothing in
//! `/dev/shm` or `/tmp/iceoryx2`.
// Each test file that includes this module uses a subset of it.
#![allow(dead_code)]

pub mod noise;

// The helpers live in submodules by what they are for; they are re-exported flat because the
// test files name them `support::X`.
mod compare;
mod config;
mod launching;
mod machine;
mod outputs;
mod paths;
mod procstat;
mod rng;
mod run;

// Each test binary uses a part of these, and an unused re-export is an unused import.
#[allow(unused_imports)]
pub use self::{
    compare::{assert_same_bytes, signal_columns},
    config::{mode_arg, realtime_standby_config, scenario},
    launching::{
        finish_loop, run_with_standby, standby_args, start_loop, start_peers, start_plant,
    },
    machine::{machine_serial, other_loops_running, serial, wait_for_other_loops, MachineGuard},
    outputs::{
        attitude_errors, csv_rows, flag, longest_run, read_json, read_ticks, tail, TickRow,
        TRAJECTORY_FIELDS,
    },
    paths::{
        bin, bin_dir, files_below, leftover_files, unique_prefix, workspace_dir, ICEORYX_ROOT,
    },
    rng::{fnv1a, suite_seed, XorShift},
    run::{describe, Run},
};
