//! Starts refused although the config is good: a launch into a directory that holds an old run,
//! and a second process of a role already running on the prefix. Each must leave what already
//! exists (the old run, the first process) untouched.

use std::ffi::OsString;
use std::time::Duration;

use adrc_common::config::Mode;

use super::harness::{process_args, QUICK_TIMEOUT};
use crate::support::{self, bin, describe, leftover_files, machine_serial, scenario, Run};

/// A new run is never appended to an old one: `scripts/launch.sh --out DIR` where DIR holds a
/// `ticks.csv` is refused (exit 2) before anything starts, and the old run is untouched. (A
/// monitor does continue a `ticks.csv`: that is how a restarted monitor resumes its run.)
#[test]
fn the_launcher_refuses_to_append_a_new_run_to_an_old_one() {
    let _serial = machine_serial();
    let mut run = Run::new("old-run");
    let out = run.path("old");
    std::fs::create_dir_all(&out).expect("create the old run directory");
    let old = format!("{}\n0,0.0\n", adrc_common::ticks_csv::header());
    std::fs::write(out.join("ticks.csv"), &old).expect("write the old ticks.csv");
    let args: Vec<OsString> = vec![
        "--out".into(),
        out.clone().into(),
        "--prefix".into(),
        run.prefix.clone().into(),
        "--bin-dir".into(),
        support::bin_dir().into(),
        "--no-figures".into(),
    ];
    let script = support::workspace_dir().join("scripts/launch.sh");
    let status = run.run_tool("launch", &script, args, QUICK_TIMEOUT);
    let stderr = run.stderr("launch");
    assert_eq!(status.code(), Some(2), "{}: {stderr}", describe(status));
    assert!(
        stderr.contains("already holds a run (ticks.csv); choose another --out or remove it"),
        "{stderr}"
    );
    assert_eq!(
        std::fs::read_to_string(out.join("ticks.csv")).unwrap_or_default(),
        old,
        "the old run's ticks.csv changed"
    );
    let left = leftover_files(&run.prefix);
    assert!(left.is_empty(), "iceoryx2 files left: {left:#?}");
    run.finish();
}

/// A second plant, controller, observer or monitor on a prefix where one runs is refused
/// (exit 2, "another <role> is already running") without disturbing the first, which then
/// stops cleanly on SIGTERM.
#[test]
fn a_second_process_of_a_role_is_refused() {
    let _serial = machine_serial();
    let mut run = Run::new("second");
    // Long enough that the lone plant is still running when the second one is tried.
    let config = run.write_config("config.toml", &scenario(60.0, Mode::Realtime));
    let prefix = run.prefix.clone();
    for binary in ["controller", "observer", "monitor", "plant"] {
        let out = run.path(&format!("out-{binary}"));
        let first = format!("first-{binary}");
        run.spawn(
            &first,
            &bin(binary),
            process_args(binary, &config, &prefix, &out),
        );
        run.wait_alive(&first, binary, Duration::from_secs(20));
        let out2 = run.path(&format!("out2-{binary}"));
        let second = format!("second-{binary}");
        let status = run.run_tool(
            &second,
            &bin(binary),
            process_args(binary, &config, &prefix, &out2),
            QUICK_TIMEOUT,
        );
        let stderr = run.stderr(&second);
        eprintln!("second {binary}: {} {}", describe(status), stderr.trim());
        assert_eq!(
            status.code(),
            Some(2),
            "a second {binary}: expected exit 2, got {}; stderr:\n{stderr}",
            describe(status)
        );
        let needle = format!("another {binary} is already running");
        assert!(
            stderr.contains(&needle) && stderr.contains(&prefix),
            "a second {binary}: the error does not say {needle:?} with the prefix:\n{stderr}"
        );
        if binary == "monitor" {
            assert!(
                !out2.exists(),
                "the refused monitor created its output directory {}",
                out2.display()
            );
        }
        assert!(run.running(&first), "the first {binary} stopped");
        run.terminate(&first);
        run.expect_success(&first, QUICK_TIMEOUT);
    }
    run.finish();
}
