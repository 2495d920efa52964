//! `scripts/launch.sh` (which runs `adrc-launch`), judged by its exit paths: exit 1 when law (16) exceeded Γ̄, when the
//! plant applied more than Γ̄, when a process failed or when no summary was written; 130 on
//! Ctrl-C (SIGINT to its process group, as a terminal sends it) and on SIGINT to the launcher
//! alone, 143 on SIGTERM; and, killed outright (SIGKILL), a process set that still stops. After
//! each, nothing of the run may still run and no iceoryx2 file of its prefix may be left. And
//! `--mcap`: the run directory gets `run.mcap` with one message per tick on each channel.
//!
//! The failures are provoked honestly: `--bin-dir` points at a directory of symlinks to the real
//! binaries in which one is replaced by a small script (a controller or a plant that exits at
//! once, a monitor that writes no summary, or a monitor that runs the real one and then
//! reports violations in the summary it wrote: law (16) cannot exceed Γ̄ — validation refuses
//! M_i2 > Γ̄_i — and the plant clips at Γ̄, so only the launcher's reading of the summary can
//! be put to the test). Law (17) really exceeds Γ̄ in the paper scenario (it is unbounded by
//! design), which must not fail the run.
//!
//! The launcher's guard (`Run`) SIGKILLs whatever a failing test leaves; each test takes
//! [`support::machine_serial`].

mod support;

use std::ffi::OsString;
use std::fs;
use std::os::unix::fs::{symlink, PermissionsExt as _};
use std::path::{Path, PathBuf};
use std::process::ExitStatus;
use std::time::{Duration, Instant};

use adrc_common::config::{Config, Mode};
use support::{bin_dir, describe, leftover_files, machine_serial, read_json, scenario, Run};

/// Watchdog of a launcher run that ends by itself (a lockstep run takes ~1 s, the short
/// realtime ones below the startup timeout plus their horizon).
const RUN_TIMEOUT: Duration = Duration::from_secs(90);
/// Watchdog of a launcher run whose plant failed: the launcher gives the monitor 2 s, then
/// stops it (it used to wait a minute for a last tick that could not come).
const FAILED_PLANT_TIMEOUT: Duration = Duration::from_secs(30);
/// How long a signalled launcher may take to stop everything: its SIGTERM grace is 3 s, then
/// SIGKILL and the shared-memory cleanup (well under a second); 15 s leaves room for a loaded
/// machine without letting a hang pass.
const STOP_TIMEOUT: Duration = Duration::from_secs(15);
/// The roles' binaries the launcher needs in its `--bin-dir`.
const BINARIES: &[&str] = &["plant", "controller", "observer", "monitor"];

/// A `--bin-dir` of symlinks to the real binaries, with the binaries named in `scripts`
/// replaced by shell scripts of the given text.
fn bin_dir_with(run: &Run, scripts: &[(&str, String)]) -> PathBuf {
    let dir = run.path("bin");
    fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    for name in BINARIES {
        let path = dir.join(name);
        match scripts.iter().find(|(n, _)| n == name) {
            Some((_, text)) => {
                fs::write(&path, text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
                fs::set_permissions(&path, fs::Permissions::from_mode(0o755))
                    .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            }
            None => symlink(bin_dir().join(name), &path)
                .unwrap_or_else(|e| panic!("{}: {e}", path.display())),
        }
    }
    dir
}

/// A monitor that runs the real one and then sets `key` to `value` in the summary it wrote.
fn monitor_reporting(out: &Path, key: &str, value: u64) -> String {
    format!(
        "#!/bin/sh\n\"{real}\" \"$@\" || exit $?\nsed -i 's/\"{key}\": 0,/\"{key}\": {value},/' \
         \"{summary}\"\n",
        real = bin_dir().join("monitor").display(),
        summary = out.join("summary.json").display(),
    )
}

/// Starts `scripts/launch.sh` (process name `launch`, its own process group) on `config` with
/// the binaries of `bin`, into `<run>/launch`, with `extra` options. Returns the run directory.
fn start_launcher(run: &mut Run, config: &Path, bin: &Path, extra: &[&str]) -> PathBuf {
    start_launcher_as(run, "launch", config, bin, extra)
}

/// [`start_launcher`] as process `name` of the run, into `<run>/<name>`.
fn start_launcher_as(
    run: &mut Run,
    name: &str,
    config: &Path,
    bin: &Path,
    extra: &[&str],
) -> PathBuf {
    // bash cannot trap a signal that was ignored when it started: a test binary started in the
    // background of a non-interactive shell would hand SIGINT ignored to the launcher.
    // SAFETY: signal(2) with SIG_DFL on this test process; no handler, no memory involved.
    unsafe {
        libc::signal(libc::SIGINT, libc::SIG_DFL);
        libc::signal(libc::SIGTERM, libc::SIG_DFL);
    }
    let out = run.path(name);
    run.watch_pid_dir(out.join("pids"));
    let script = support::workspace_dir().join("scripts/launch.sh");
    let mut args: Vec<OsString> = vec![
        "--config".into(),
        config.into(),
        "--out".into(),
        out.clone().into(),
        "--prefix".into(),
        run.prefix.clone().into(),
        "--bin-dir".into(),
        bin.into(),
        "--no-figures".into(),
    ];
    args.extend(extra.iter().map(OsString::from));
    run.spawn(name, &script, args);
    out
}

/// Runs the launcher to its end (bounded by `timeout`) and returns its status.
fn launch(
    run: &mut Run,
    config: &Path,
    bin: &Path,
    extra: &[&str],
    timeout: Duration,
) -> ExitStatus {
    start_launcher(run, config, bin, extra);
    run.wait("launch", timeout)
}

/// One process of `/proc`: pid, parent, process group, state, command line.
#[derive(Debug)]
struct ProcInfo {
    pid: i32,
    ppid: i32,
    pgrp: i32,
    state: char,
    cmdline: String,
}

fn processes() -> Vec<ProcInfo> {
    let mut found = Vec::new();
    let Ok(entries) = fs::read_dir("/proc") else {
        return found;
    };
    for e in entries.flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<i32>() else {
            continue;
        };
        let Ok(stat) = fs::read_to_string(e.path().join("stat")) else {
            continue;
        };
        // "pid (comm) state ppid pgrp …": comm may hold spaces and parentheses.
        let Some(rest) = stat.rfind(')').map(|i| &stat[i + 2..]) else {
            continue;
        };
        let f: Vec<&str> = rest.split_whitespace().collect();
        let (Some(state), Some(ppid), Some(pgrp)) = (
            f.first().and_then(|s| s.chars().next()),
            f.get(1).and_then(|s| s.parse().ok()),
            f.get(2).and_then(|s| s.parse().ok()),
        ) else {
            continue;
        };
        let cmdline = fs::read(e.path().join("cmdline"))
            .map(|b| String::from_utf8_lossy(&b).replace('\0', " "))
            .unwrap_or_default();
        found.push(ProcInfo {
            pid,
            ppid,
            pgrp,
            state,
            cmdline,
        });
    }
    found
}

/// The launcher's pid: our child running `adrc-launch` (which `launch.sh` execs) with this
/// run's prefix (looked for for up to 5 s: right after the spawn the child may not have exec'd
/// the launcher yet).
fn launcher_pid(run: &Run) -> i32 {
    let me = std::process::id() as i32;
    let deadline = Instant::now() + Duration::from_secs(5);
    loop {
        let found: Vec<ProcInfo> = processes()
            .into_iter()
            .filter(|p| {
                p.ppid == me && p.cmdline.contains("adrc-launch") && p.cmdline.contains(&run.prefix)
            })
            .collect();
        match found.as_slice() {
            [p] => return p.pid,
            [] if Instant::now() < deadline => std::thread::sleep(Duration::from_millis(5)),
            other => panic!(
                "not exactly one launcher of {} among our children: {other:#?}",
                run.prefix
            ),
        }
    }
}

/// What of the run still runs (zombies excepted: they run nothing, and an orphan's zombie may
/// never be reaped on a machine whose init does not reap): members of the launcher's process
/// group, and any process naming the run's prefix.
fn still_running(run: &Run, pgid: i32) -> Vec<String> {
    let me = std::process::id() as i32;
    processes()
        .into_iter()
        .filter(|p| p.state != 'Z' && p.pid != me)
        .filter(|p| p.pgrp == pgid || p.cmdline.contains(&run.prefix))
        .map(|p| format!("{} ({}): {}", p.pid, p.state, p.cmdline))
        .collect()
}

/// Waits up to [`STOP_TIMEOUT`] until nothing of the run runs and no iceoryx2 file of its prefix
/// is left; fails the test with what is left otherwise.
fn assert_all_stopped(run: &mut Run, pgid: i32, what: &str) {
    let deadline = Instant::now() + STOP_TIMEOUT;
    loop {
        let (procs, files) = (still_running(run, pgid), leftover_files(&run.prefix));
        if procs.is_empty() && files.is_empty() {
            return;
        }
        if Instant::now() > deadline {
            // They are this run's (its process group, or naming its prefix): a failing test
            // leaves nothing behind either.
            for p in processes() {
                let ours = p.pgrp == pgid || p.cmdline.contains(&run.prefix);
                if ours && p.state != 'Z' && p.pid != std::process::id() as i32 {
                    // SAFETY: kill(2) on a process of this run; no memory involved.
                    unsafe {
                        libc::kill(p.pid, libc::SIGKILL);
                    }
                }
            }
            run.fail(&format!(
                "{what}: {STOP_TIMEOUT:?} later, still running: {procs:#?}; iceoryx2 files left: \
                 {files:#?}"
            ));
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Asserts the launcher's exit status and that its stderr says `needle`.
fn assert_exit(run: &mut Run, status: ExitStatus, code: i32, needle: &str) {
    let stderr = run.stderr("launch");
    if status.code() != Some(code) || !stderr.contains(needle) {
        run.fail(&format!(
            "launch.sh: expected exit {code} saying {needle:?}, got {}; stderr:\n{stderr}",
            describe(status)
        ));
    }
}

/// A config with `horizon_s` of the paper scenario in `mode`, whose plant waits at most 1 s for
/// subscribers (a replaced role never subscribes; the default would wait 10 s).
fn short_config(run: &Run, horizon_s: f64, mode: Mode) -> PathBuf {
    let mut c: Config = scenario(horizon_s, mode);
    c.runtime.startup_timeout_s = 1.0;
    run.write_config("config.toml", &c)
}

#[test]
fn exits_1_when_law_16_exceeds_its_bound() {
    let _serial = machine_serial();
    let mut run = Run::new("l-bound");
    let config = short_config(&run, 1.0, Mode::Lockstep);
    let out = run.path("launch");
    let bin = bin_dir_with(
        &run,
        &[(
            "monitor",
            monitor_reporting(&out, "torque_bound_violations", 3),
        )],
    );
    let status = launch(
        &mut run,
        &config,
        &bin,
        &["--mode", "lockstep"],
        RUN_TIMEOUT,
    );
    let summary = read_json(&out.join("summary.json"));
    assert_eq!(summary["law"], "adrc", "{summary:#}");
    assert_eq!(
        summary["torque_bound_violations"], 3,
        "the premise: {summary:#}"
    );
    assert_eq!(summary["applied_torque_violations"], 0, "{summary:#}");
    assert_exit(
        &mut run,
        status,
        1,
        "law (16) commanded a torque beyond Γ̄ on 3 ticks",
    );
    assert!(
        leftover_files(&run.prefix).is_empty(),
        "{:#?}",
        leftover_files(&run.prefix)
    );
    run.finish();
}

#[test]
fn law_17_beyond_the_limit_is_not_a_failure() {
    let _serial = machine_serial();
    let mut run = Run::new("l-pd");
    let config = short_config(&run, 2.0, Mode::Lockstep);
    let bin = bin_dir_with(&run, &[]);
    let extra = ["--mode", "lockstep", "--law", "quaternion-pd"];
    let status = launch(&mut run, &config, &bin, &extra, RUN_TIMEOUT);
    let out = run.path("launch");
    let summary = read_json(&out.join("summary.json"));
    // The premise, from the real run: law (17) asks for more than Γ̄_3 (sim: on 26 of the 2001
    // ticks); the plant clips it, so nothing beyond Γ̄ is applied.
    let commanded = summary["torque_bound_violations"].as_u64().unwrap_or(0);
    assert!(commanded > 0, "law (17) stayed within Γ̄: {summary:#}");
    assert_eq!(summary["applied_torque_violations"], 0, "{summary:#}");
    if !status.success() {
        let stderr = run.stderr("launch");
        run.fail(&format!(
            "launch.sh failed ({}) a law (17) run:\n{stderr}",
            describe(status)
        ));
    }
    run.finish();
}

#[test]
fn exits_1_on_an_applied_torque_violation() {
    let _serial = machine_serial();
    let mut run = Run::new("l-applied");
    let config = short_config(&run, 1.0, Mode::Lockstep);
    let out = run.path("launch");
    let bin = bin_dir_with(
        &run,
        &[(
            "monitor",
            monitor_reporting(&out, "applied_torque_violations", 2),
        )],
    );
    let status = launch(
        &mut run,
        &config,
        &bin,
        &["--mode", "lockstep"],
        RUN_TIMEOUT,
    );
    let summary = read_json(&out.join("summary.json"));
    assert_eq!(
        summary["applied_torque_violations"], 2,
        "the premise: {summary:#}"
    );
    assert_eq!(summary["torque_bound_violations"], 0, "{summary:#}");
    assert_exit(
        &mut run,
        status,
        1,
        "the plant applied a torque beyond the actuator limit on 2 ticks",
    );
    run.finish();
}

#[test]
fn exits_1_when_the_controller_fails() {
    let _serial = machine_serial();
    let mut run = Run::new("l-ctl-fails");
    // Realtime: the plant starts without the controller (after the 1 s startup timeout) and
    // runs its 0.5 s in failsafe; the monitor records it and writes its summary.
    let config = short_config(&run, 0.5, Mode::Realtime);
    let bin = bin_dir_with(&run, &[("controller", "#!/bin/sh\nexit 1\n".to_string())]);
    let status = launch(
        &mut run,
        &config,
        &bin,
        &["--mode", "realtime"],
        RUN_TIMEOUT,
    );
    assert_exit(
        &mut run,
        status,
        1,
        "controller had exited early (status 1)",
    );
    let summary = read_json(&run.path("launch/summary.json"));
    assert_eq!(
        summary["ticks"], 501,
        "the run went on without it: {summary:#}"
    );
    assert!(
        leftover_files(&run.prefix).is_empty(),
        "{:#?}",
        leftover_files(&run.prefix)
    );
    run.finish();
}

#[test]
fn exits_1_when_the_plant_fails_without_waiting_a_minute() {
    let _serial = machine_serial();
    let mut run = Run::new("l-plant-fails");
    let config = short_config(&run, 0.5, Mode::Realtime);
    // It passes the launcher's `--check-config` (the real plant answers that), then fails.
    let plant = format!(
        "#!/bin/sh\ncase \" $* \" in *\" --check-config \"*) exec \"{}\" \"$@\" ;; esac\nexit 3\n",
        bin_dir().join("plant").display()
    );
    let bin = bin_dir_with(&run, &[("plant", plant)]);
    start_launcher(&mut run, &config, &bin, &["--mode", "realtime"]);
    // `Run::spawn` makes the launcher the leader of a process group of its own.
    let pgid = launcher_pid(&run);
    // The watchdog is the assertion: with no plant, no last tick comes, and the launcher must
    // stop the monitor rather than wait for it for a minute.
    let status = run.wait("launch", FAILED_PLANT_TIMEOUT);
    assert_exit(&mut run, status, 1, "plant exited with 3");
    assert_all_stopped(&mut run, pgid, "after a failed plant");
    run.finish();
}

#[test]
fn exits_1_when_no_summary_is_written() {
    let _serial = machine_serial();
    let mut run = Run::new("l-no-summary");
    let config = short_config(&run, 0.5, Mode::Realtime);
    let bin = bin_dir_with(&run, &[("monitor", "#!/bin/sh\nexit 0\n".to_string())]);
    let status = launch(
        &mut run,
        &config,
        &bin,
        &["--mode", "realtime"],
        RUN_TIMEOUT,
    );
    assert!(
        !run.path("launch/summary.json").exists(),
        "the premise: a summary was written"
    );
    assert_exit(&mut run, status, 1, "no summary.json was written");
    assert!(
        leftover_files(&run.prefix).is_empty(),
        "{:#?}",
        leftover_files(&run.prefix)
    );
    run.finish();
}

/// Starts a 10 s realtime run, waits until it is `after` past tick 0, and signals it with
/// `signal`: to its whole process group when `group` (what a terminal's Ctrl-C does), else to
/// the launcher alone. Returns the launcher's process group.
fn signal_running_launch(run: &mut Run, signal: i32, group: bool, after: Duration) -> i32 {
    let config = short_config(run, 10.0, Mode::Realtime);
    let bin = bin_dir_with(run, &[]);
    let out = start_launcher(run, &config, &bin, &["--mode", "realtime"]);
    let pid = launcher_pid(run);
    // `Run::spawn` makes the launcher the leader of a process group of its own.
    let pgid = pid;
    let plant_log = out.join("logs/plant.log");
    let deadline = Instant::now() + RUN_TIMEOUT;
    while !fs::read_to_string(&plant_log).is_ok_and(|t| t.contains("plant: epoch ")) {
        if !run.running("launch") {
            run.fail("the launcher ended before the plant's tick 0");
        }
        if Instant::now() > deadline {
            run.fail("watchdog: no tick 0 in the plant's log");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(after);
    assert!(
        run.running("launch"),
        "the launcher ended before the signal"
    );
    let target = if group { -pgid } else { pid };
    // SAFETY: kill(2) on our own child (or its process group); no memory involved.
    let rc = unsafe { libc::kill(target, signal) };
    assert_eq!(
        rc,
        0,
        "kill({target}, {signal}): {}",
        std::io::Error::last_os_error()
    );
    pgid
}

/// A signalled launcher exits with `code` (saying it stops the process set) and leaves nothing.
fn signal_stops_everything(tag: &str, signal: i32, group: bool, code: i32) {
    let _serial = machine_serial();
    let mut run = Run::new(tag);
    let pgid = signal_running_launch(&mut run, signal, group, Duration::from_secs(1));
    let status = run.wait("launch", STOP_TIMEOUT);
    assert_exit(
        &mut run,
        status,
        code,
        "interrupted, stopping the process set",
    );
    assert_all_stopped(&mut run, pgid, "after the launcher's exit");
    run.finish();
}

#[test]
fn ctrl_c_to_the_process_group_exits_130_and_leaves_nothing() {
    signal_stops_everything("l-ctrl-c", libc::SIGINT, true, 130);
}

#[test]
fn sigint_to_the_launcher_alone_exits_130_and_leaves_nothing() {
    signal_stops_everything("l-sigint", libc::SIGINT, false, 130);
}

#[test]
fn sigterm_to_the_launcher_alone_exits_143_and_leaves_nothing() {
    signal_stops_everything("l-sigterm", libc::SIGTERM, false, 143);
}

#[test]
fn sigterm_to_the_process_group_exits_143_and_leaves_nothing() {
    signal_stops_everything("l-sigterm-grp", libc::SIGTERM, true, 143);
}

/// Issue 10: SIGTERM to the launcher alone stops everything within 5 s (its SIGTERM grace
/// is 3 s; the processes stop in well under one).
#[test]
fn sigterm_to_the_launcher_alone_ends_the_run_within_5_s() {
    let _serial = machine_serial();
    let mut run = Run::new("l-sigterm-5s");
    let pgid = signal_running_launch(&mut run, libc::SIGTERM, false, Duration::from_secs(1));
    let status = run.wait("launch", Duration::from_secs(5));
    assert_exit(
        &mut run,
        status,
        143,
        "interrupted, stopping the process set",
    );
    assert_all_stopped(&mut run, pgid, "after the launcher's exit");
    run.finish();
}

/// The pids in a launcher's `pids/` whose process still runs (and is this run's).
fn roles_alive(run: &Run, out: &Path) -> Vec<String> {
    let mut alive = Vec::new();
    for role in ["monitor", "observer", "controller", "plant"] {
        let Ok(text) = fs::read_to_string(out.join(format!("pids/{role}.pid"))) else {
            continue;
        };
        let Ok(pid) = text.trim().parse::<i32>() else {
            continue;
        };
        if processes()
            .iter()
            .any(|p| p.pid == pid && p.state != 'Z' && p.cmdline.contains(&run.prefix))
        {
            alive.push(format!("{role} ({pid})"));
        }
    }
    alive
}

#[test]
fn a_sigkilled_launcher_leaves_nothing_running() {
    let _serial = machine_serial();
    let mut run = Run::new("l-sigkill");
    // 2.5 s into the run, as issue 10 reports it (it left controller and observer running).
    let pgid = signal_running_launch(&mut run, libc::SIGKILL, false, Duration::from_millis(2500));
    let status = run.wait("launch", STOP_TIMEOUT);
    assert_eq!(status.code(), None, "SIGKILL: {}", describe(status));
    // The kernel SIGTERMs the children as their launcher dies (PR_SET_PDEATHSIG): 1 s later
    // none of them runs.
    std::thread::sleep(Duration::from_secs(1));
    let out = run.path("launch");
    let alive = roles_alive(&run, &out);
    if !alive.is_empty() {
        run.fail(&format!(
            "1 s after SIGKILL of the launcher, still running: {alive:?}"
        ));
    }
    assert_all_stopped(&mut run, pgid, "after SIGKILL of the launcher");
    // The next launch on the same prefix starts cleanly and runs to its end.
    let config = short_config(&run, 0.5, Mode::Lockstep);
    let bin = run.path("bin");
    start_launcher_as(&mut run, "relaunch", &config, &bin, &["--mode", "lockstep"]);
    let status = run.wait("relaunch", RUN_TIMEOUT);
    if !status.success() {
        let stderr = run.stderr("relaunch");
        run.fail(&format!(
            "the launch after the SIGKILL failed ({}):\n{stderr}",
            describe(status)
        ));
    }
    let summary = read_json(&run.path("relaunch/summary.json"));
    assert_eq!(summary["ticks"], 501, "{summary:#}");
    run.finish();
}

#[test]
fn a_launch_with_mcap_leaves_a_run_mcap_of_every_tick_and_the_interval_logs() {
    let _serial = machine_serial();
    let mut run = Run::new("l-mcap");
    let config = short_config(&run, 0.5, Mode::Lockstep);
    let out = run.launch(
        &config,
        vec!["--mode".into(), "lockstep".into(), "--mcap".into()],
        RUN_TIMEOUT,
        "launch.sh --mcap",
    );
    let summary = read_json(&out.join("summary.json"));
    let ticks = summary["ticks"].as_u64().unwrap();
    assert_eq!(ticks, 501, "{summary:#}");
    let bytes = fs::read(out.join("run.mcap")).expect("the monitor's export wrote run.mcap");
    let s = mcap::Summary::read(&bytes)
        .expect("readable")
        .expect("a summary section");
    let stats = s.stats.as_ref().expect("a statistics record");
    let mut counts = std::collections::BTreeMap::new();
    for (id, ch) in &s.channels {
        assert!(ch.schema.is_some(), "{}: no schema", ch.topic);
        counts.insert(
            ch.topic.clone(),
            stats.channel_message_counts.get(id).copied().unwrap_or(0),
        );
    }
    for topic in [
        "/state",
        "/reference",
        "/error",
        "/torque",
        "/estimate",
        "/disturbance",
        "/timing",
        "/tf",
    ] {
        assert_eq!(counts.get(topic), Some(&ticks), "{topic}: {counts:?}");
    }
    assert_eq!(counts.get("/faults"), Some(&0), "{counts:?}");
    // Lockstep: the messages are at the ticks' simulated times, 0 to 0.5 s.
    assert_eq!(
        (stats.message_start_time, stats.message_end_time),
        (0, 500_000_000)
    );
    for f in ["loop_latency.hlog", "tick_lateness.hlog"] {
        let text = fs::read_to_string(out.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
        assert!(text.starts_with("#adrc-loop: "), "{f}:\n{text}");
    }
    run.finish();
}
