//! docs/design.md, Faults: while the plant is gone, controller and observer wait with bounded CPU, in two
//! stages, and they resync on a restarted plant's epoch.
//!
//! Both wait with `yield` here (the default `scheduled` sleeps between ticks, which would hide
//! the baseline): a polling loop that owns its core while samples come. 100 ms after the last sample they fall back to sleeping polls 100 µs apart, and about a
//! second later to polls 400 µs apart (adrc-ipc's `idle_aware` and `Inbox::recv_until`).
//!
//! What tells the stages apart is not the CPU share (a loaded machine gives a process less of
//! it, whatever it does) but the wake-ups. A sleeping poll is one voluntary context switch
//! (`/proc/<pid>/status`), and the time it slept is the window minus the time the process ran
//! and the time it waited, runnable, for a CPU (`/proc/<pid>/schedstat`). So the mean sleep per
//! wake-up is the poll interval asked for plus the timer's slack, and a busy machine does not
//! move it: it delays the wake-ups (run-queue wait, taken out) but cannot make a sleep shorter.
//!
//! The bounds are the test's own, from the intervals the design names and measurements on this
//! 2-vCPU VM (printed as `measured:` lines).

mod support;

use std::ffi::OsString;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use adrc_common::config::{Config, Law, Mode, WaitStrategy};
use support::{
    longest_run, machine_serial, read_json, read_ticks, scenario, start_loop, wait_for_other_loops,
    MachineGuard, Run, TickRow,
};

/// Rows before this tick are the start-up transient of a plant run (tick 0 has no estimate).
const STARTUP_TICKS: u64 = 100;
/// Rows without torque at the start of the new plant's run that are still jitter, not a
/// controller that failed to resync: one or two late samples at a time, at most this many in
/// all (three in a row is a process that was not there for 2 ms).
const RESYNC_BLIP_TICKS: u64 = 3;
/// While the plant runs, controller and observer poll with `yield`: they never sleep, so they
/// are on a CPU or waiting for one all the window. Measured 99.8–100.1 % on this VM, idle and
/// beside a one-core hog (where the one yielding to the hog on its core was on a CPU 0.5 % of
/// the time: the CPU share is no baseline, the runnable share is).
const BASELINE_MIN_RUNNABLE: f64 = 0.9;
/// ... and wake from a sleep (almost) never: measured 0 per second.
const BASELINE_MAX_WAKEUPS_PER_S: f64 = 50.0;
/// Mean sleep per wake-up in the first idle stage, µs: polls 100 µs apart sleep at least
/// 100 µs (a sleep never ends early), plus the timer slack (50 µs by default) and the wake-up
/// path; measured 152–167 µs, idle and beside a hog. The upper end stays below the second
/// stage's 400 µs floor, so that the two cannot be mistaken for each other.
const FIRST_STAGE_SLEEP_US: (f64, f64) = (100.0, 300.0);
/// The same in the second stage, polls 400 µs apart: measured 452–483 µs. A process stuck in
/// the first stage (≈ 155 µs) fails the lower end. The upper end leaves a slower timer 45 %
/// over the measured worst and stays under the 1 ms period of the default 1 kHz: a process
/// that sleeps longer would not see a returning plant's first State before its second.
const SECOND_STAGE_SLEEP_US: (f64, f64) = (400.0, 700.0);
/// CPU share bounds, a second line behind the wake-ups: a process that spins or yields on
/// fails them on an idle machine (measured: first stage 10–14 %, second 4–6.5 % of a core;
/// a busy machine gives a process less CPU time, not more).
const FIRST_STAGE_MAX_CPU: f64 = 0.50;
const SECOND_STAGE_MAX_CPU: f64 = 0.25;
/// How long the test waits for the loops of other runs on the machine to end.
const OTHERS_WAIT: Duration = Duration::from_secs(60);

/// One window's reading of one process.
#[derive(Debug, Clone, Copy)]
struct Reading {
    /// CPU time used / the window (1 = a core).
    cpu_share: f64,
    /// Time on a CPU or runnable and waiting for one / the window: a poller that never
    /// sleeps is ≈ 1 whatever its CPU share.
    runnable_share: f64,
    /// Time on a CPU / the window, from schedstat (ns, not clock ticks).
    on_cpu_share: f64,
    /// Voluntary context switches per second.
    wakeups_per_s: f64,
    /// Time asleep per wake-up, µs: (window − on a CPU − waiting for one) / wake-ups.
    sleep_per_wakeup_us: f64,
}

impl std::fmt::Display for Reading {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "cpu {:.1} % ({:.1} % on a CPU, {:.1} % runnable), {:.0} wake-ups/s, {:.0} µs \
             asleep per wake-up",
            self.cpu_share * 100.0,
            self.on_cpu_share * 100.0,
            self.runnable_share * 100.0,
            self.wakeups_per_s,
            self.sleep_per_wakeup_us
        )
    }
}

/// Counters of one process at an instant.
#[derive(Debug, Clone, Copy)]
struct Counters {
    cpu_s: f64,
    on_cpu_ns: u64,
    waiting_ns: u64,
    wakeups: u64,
}

fn counters(run: &Run, name: &str) -> Counters {
    let (on_cpu_ns, waiting_ns) = run.schedstat_ns(name);
    Counters {
        cpu_s: run.cpu_seconds(name),
        on_cpu_ns,
        waiting_ns,
        wakeups: run.voluntary_switches(name),
    }
}

const PEERS: [&str; 2] = ["controller", "observer"];

/// Reads controller and observer over `window` (sleeping meanwhile).
fn measure(run: &Run, window: Duration) -> [Reading; 2] {
    let before = PEERS.map(|p| counters(run, p));
    let t0 = Instant::now();
    std::thread::sleep(window);
    let after = PEERS.map(|p| counters(run, p));
    let wall_s = t0.elapsed().as_secs_f64();
    [0, 1].map(|i| {
        let (a, b) = (after[i], before[i]);
        let wakeups = a.wakeups - b.wakeups;
        let on_cpu_s = (a.on_cpu_ns - b.on_cpu_ns) as f64 * 1e-9;
        let busy_s = on_cpu_s + (a.waiting_ns - b.waiting_ns) as f64 * 1e-9;
        Reading {
            cpu_share: (a.cpu_s - b.cpu_s) / wall_s,
            runnable_share: busy_s / wall_s,
            on_cpu_share: on_cpu_s / wall_s,
            wakeups_per_s: wakeups as f64 / wall_s,
            sleep_per_wakeup_us: if wakeups == 0 {
                f64::INFINITY
            } else {
                (wall_s - busy_s).max(0.0) / wakeups as f64 * 1e6
            },
        }
    })
}

fn quiet_run(name: &str, config: &Config) -> (MachineGuard, Run, PathBuf) {
    let serial = machine_serial();
    let run = Run::new(name);
    let others = wait_for_other_loops(&run.prefix, OTHERS_WAIT);
    if !others.is_empty() {
        eprintln!("note: other loops share this machine's 2 vCPUs during the run: {others:?}");
    }
    let config_path = run.write_config("config.toml", config);
    (serial, run, config_path)
}

#[test]
fn controller_and_observer_idle_in_two_stages_while_the_plant_is_gone() {
    let mut polling = scenario(3.0, Mode::Realtime);
    for p in [
        &mut polling.runtime.controller,
        &mut polling.runtime.observer,
    ] {
        p.wait = WaitStrategy::Yield;
    }
    let (_serial, mut run, config) = quiet_run("idle-cpu", &polling);
    let out = run.path("loop");
    start_loop(&mut run, &config, Mode::Realtime, Law::Adrc, &out);
    std::thread::sleep(Duration::from_millis(300));
    let running = measure(&run, Duration::from_secs(2));
    run.kill("plant");
    // The first stage: from 100 ms after the last sample, polls 100 µs apart.
    std::thread::sleep(Duration::from_millis(150));
    let shallow = measure(&run, Duration::from_millis(800));
    // The second: from a second after the first sleeping poll (≈ 1.1 s), 400 µs apart.
    std::thread::sleep(Duration::from_millis(300));
    let deep = measure(&run, Duration::from_secs(2));
    for (i, who) in PEERS.iter().enumerate() {
        eprintln!(
            "measured: {who}: while the plant ran {}; first idle stage {}; second {}",
            running[i], shallow[i], deep[i]
        );
    }
    for (i, who) in PEERS.iter().enumerate() {
        let (run_, first, second) = (running[i], shallow[i], deep[i]);
        // The baseline: while samples come, a yielding poller never sleeps. A reading that
        // shows it asleep, or never on a CPU, is a measurement that would also miss the idle
        // stages.
        assert!(
            run_.runnable_share >= BASELINE_MIN_RUNNABLE
                && run_.on_cpu_share > 0.0
                && run_.wakeups_per_s <= BASELINE_MAX_WAKEUPS_PER_S,
            "the {who} while the plant ran: {run_} (a poller is runnable ≥ {:.0} % of the time, \
             on a CPU some of it, and wakes from sleep ≤ {BASELINE_MAX_WAKEUPS_PER_S} times/s)",
            BASELINE_MIN_RUNNABLE * 100.0
        );
        for (stage, r, (lo, hi), cpu_max) in [
            ("first", first, FIRST_STAGE_SLEEP_US, FIRST_STAGE_MAX_CPU),
            (
                "second",
                second,
                SECOND_STAGE_SLEEP_US,
                SECOND_STAGE_MAX_CPU,
            ),
        ] {
            assert!(
                (lo..=hi).contains(&r.sleep_per_wakeup_us) && r.cpu_share < cpu_max,
                "the {who} in the {stage} idle stage: {r} (bounds: {lo:.0}–{hi:.0} µs asleep per \
                 wake-up, under {:.0} % of a core)",
                cpu_max * 100.0
            );
        }
    }

    // A new plant: a new epoch, which both follow from its first ticks.
    run.spawn(
        "plant-2",
        &support::bin("plant"),
        [
            OsString::from("--config"),
            config.clone().into(),
            "--prefix".into(),
            run.prefix.clone().into(),
            "--mode".into(),
            "realtime".into(),
        ],
    );
    run.expect_success("plant-2", Duration::from_secs(30));
    run.expect_success("monitor", Duration::from_secs(30));
    for p in PEERS {
        run.terminate(p);
        run.expect_success(p, Duration::from_secs(10));
    }
    let rows = read_ticks(&out.join("ticks.csv"));
    let second: Vec<&TickRow> = rows.iter().filter(|r| r.segment == 1).collect();
    assert_eq!(
        second.iter().map(|r| r.tick).collect::<Vec<_>>(),
        (0..=3000).collect::<Vec<_>>(),
        "the new plant's run is in ticks.csv, every tick"
    );
    let without: Vec<u64> = second
        .iter()
        .filter(|r| r.tick < STARTUP_TICKS && !r.has_torque())
        .map(|r| r.tick)
        .collect();
    assert!(
        longest_run(&without) < RESYNC_BLIP_TICKS
            && without.len() as u64 <= RESYNC_BLIP_TICKS
            && without.first() != Some(&0),
        "no torque for the new epoch's ticks {without:?}: the controller did not resync"
    );
    let summary = read_json(&out.join("summary.json"));
    assert_eq!(
        summary
            .get("plant_restarts")
            .and_then(serde_json::Value::as_u64),
        Some(1),
        "{summary:#}"
    );
    run.finish();
}
