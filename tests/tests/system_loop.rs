//! Multi-process system tests: the four release binaries (plant, controller, observer, monitor)
//! over iceoryx2, started directly or through `scripts/launch.sh`.
//!
//! They assert correctness only, never wall-clock speed: the machine is a noisy shared 2-core
//! VM. Each test takes [`support::machine_serial`] (the processes busy-wait; two loops at once
//! would only measure each other), except that `two_runs_at_once_with_different_prefixes_stay_apart`
//! runs its two loops concurrently by design. Every wait has a watchdog, and the [`support::Run`]
//! guard kills and cleans up whatever a failing test leaves; every test ends by checking that
//! no iceoryx2 file of its prefix is left in `/dev/shm` or `/tmp/iceoryx2`.
//!
//! The binaries come from `target/release` (or `ADRC_BIN_DIR`): run `scripts/test.sh`, which
//! builds them before `cargo test --release --workspace`.

mod support;

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use adrc_common::config::{Config, Law, Mode, WaitStrategy};
use serde_json::Value;
use support::{
    assert_same_bytes, bin, csv_rows, describe, finish_loop, flag, leftover_files, machine_serial,
    read_json, read_ticks, scenario, start_loop, start_peers, start_plant, Run, TickRow,
};

/// Watchdog of one loop run (lockstep: ~1 s; realtime: the horizon plus startup).
const RUN_TIMEOUT: Duration = Duration::from_secs(90);
/// Watchdog of a process that must fail fast or print its help.
const QUICK_TIMEOUT: Duration = Duration::from_secs(15);

fn field<'a>(summary: &'a Value, key: &str, file: &Path) -> &'a Value {
    summary
        .get(key)
        .unwrap_or_else(|| panic!("{} has no `{key}`: {summary:#}", file.display()))
}

fn u64_field(summary: &Value, key: &str, file: &Path) -> u64 {
    field(summary, key, file)
        .as_u64()
        .unwrap_or_else(|| panic!("`{key}` of {} is not an integer", file.display()))
}

/// A four-process lockstep run of `config_horizon_s` seconds of the paper scenario with `law`;
/// its `ticks.csv` must be byte-identical to `sim`'s on the same config file.
fn lockstep_matches_sim(tag: &str, law: Law, horizon_s: f64, tune: impl FnOnce(&mut Config)) {
    let _serial = machine_serial();
    let mut run = Run::new(tag);
    let mut cfg = scenario(horizon_s, Mode::Lockstep);
    tune(&mut cfg);
    let config = run.write_config("config.toml", &cfg);
    let (out, reference) = (run.path("loop"), run.path("sim"));
    run.sim_reference("sim", &config, law, &reference);

    start_loop(&mut run, &config, Mode::Lockstep, law, &out);
    finish_loop(&mut run, RUN_TIMEOUT);

    assert_same_bytes(&out.join("ticks.csv"), &reference.join("ticks.csv"));

    let (s_file, r_file) = (out.join("summary.json"), reference.join("summary.json"));
    let (summary, sim_summary) = (read_json(&s_file), read_json(&r_file));
    let ticks = (horizon_s * 1000.0).round() as u64 + 1;
    assert_eq!(u64_field(&summary, "ticks", &s_file), ticks);
    assert_eq!(
        field(&summary, "mode", &s_file),
        "lockstep",
        "{}",
        s_file.display()
    );
    for key in [
        "lost_ticks",
        "ticks_without_torque",
        "applied_torque_violations",
    ] {
        assert_eq!(
            u64_field(&summary, key, &s_file),
            0,
            "`{key}` of a lockstep run"
        );
    }
    for key in support::TRAJECTORY_FIELDS {
        assert_eq!(
            field(&summary, key, &s_file),
            field(&sim_summary, key, &r_file),
            "`{key}` of the lockstep monitor's summary differs from sim's"
        );
    }
    run.finish();
}

#[test]
fn lockstep_adrc_is_byte_identical_to_sim() {
    lockstep_matches_sim("ls-adrc", Law::Adrc, 10.0, |_| {});
}

#[test]
fn lockstep_quaternion_pd_is_byte_identical_to_sim() {
    lockstep_matches_sim("ls-pd", Law::QuaternionPd, 10.0, |_| {});
}

// Every wait strategy leaves lockstep byte-identical to `sim`: each process waits for each of
// its inputs on every tick with the configured strategy (`recv_until` in adrc-ipc).

#[test]
fn lockstep_block_wait_is_byte_identical_to_sim() {
    lockstep_matches_sim("ls-block", Law::Adrc, 10.0, |c| {
        set_wait(c, WaitStrategy::Block);
    });
}

#[test]
fn lockstep_hybrid_wait_is_byte_identical_to_sim() {
    lockstep_matches_sim("ls-hybrid", Law::Adrc, 10.0, |c| {
        set_wait(c, WaitStrategy::Hybrid);
    });
}

#[test]
fn lockstep_scheduled_wait_is_byte_identical_to_sim() {
    // Lockstep has no schedule: `scheduled` polls as `yield` does, and must change nothing.
    lockstep_matches_sim("ls-sched", Law::Adrc, 10.0, |c| {
        set_wait(c, WaitStrategy::Scheduled);
    });
}

/// `spin` only where docs/design.md says it is sensible: a core of its own. On 2 CPUs that
/// leaves two spinners, plant on CPU 0 and controller on CPU 1; the observer blocks (woken by the
/// controller's notification) and shares CPU 0 with the plant and the monitor. Two spinners on
/// one CPU wait out each other's time slice (ms per hand-off), which is why there is no
/// realtime `spin` test: on this shared VM nothing has a core of its own (two realtime runs of
/// this layout beside other work missed 100 and 681 of 2001 deadlines), while lockstep only
/// gets slower (10 s of scenario in ~3 s).
#[test]
fn lockstep_spin_wait_is_byte_identical_to_sim() {
    lockstep_matches_sim("ls-spin", Law::Adrc, 10.0, |c| {
        let rt = &mut c.runtime;
        rt.plant.wait = WaitStrategy::Spin;
        rt.plant.core = Some(0);
        rt.controller.wait = WaitStrategy::Spin;
        rt.controller.core = Some(1);
        rt.observer.wait = WaitStrategy::Block;
        rt.observer.core = Some(0);
        rt.monitor.core = Some(0);
    });
}

// ---------------------------------------------------------------------------------------------
// Realtime runs, judged by their outcome.
//
// The bounds below were measured on this 2-vCPU VM with `scripts/launch.sh` runs of the 2 s
// paper scenario (the default `yield` layout, and `block` and `hybrid` on every role), 15 runs
// on the machine as it was (other engineers' builds and tests included) and 15 beside a
// one-core CPU hog (`sh -c 'while :; do :; done'`):
//
// | | quiet (n = 15) | beside the hog (n = 15) |
// |---|---|---|
// | deadline misses | 0–4 | 0–16 |
// | longest run of misses | 2 | 1 |
// | failsafe ticks | 0 | 0 |
// | degraded ticks (sim: 1, tick 0) | 1 | 1–16 (16: the observer's first estimate came at tick 16) |
// | rows without torque | 0–1 | 0–13 |
// | ISE β̃ vs sim's on the same rows | ≤ 1.9e-3 relative | ≤ 7.0e-3, and 2.0e-2 in the run with 16 degraded ticks |
// | max |q̃_v| over 1.5–2 s (sim: 2.58e-5) | ≤ 6.4e-5 | ≤ 1.7e-4 |
// | |q̃_v| at 0.5 s vs sim's 4.0599e-3 | ≤ 0.3 % | ≤ 3.3 % |
//
// A loop that sat in failsafe misses nearly all of its 2001 ticks; a controller that crashed
// once costs at least the ~100 ticks of a restart; an observer that never answered degrades
// every tick: each of those is far outside the bounds.

/// Deadline misses a healthy 2 s realtime run may have (the same bound for rows without a
/// torque, which follow a miss): 1.5 % of the ticks; measured at most 16 beside a CPU hog, 4 on
/// the quiet machine.
const MAX_DEADLINE_MISSES: u64 = 30;
/// Degraded ticks (no feedforward) beyond `sim`'s: measured at most 15 beside a CPU hog (an
/// observer whose first estimate came 16 ticks late), 0 on the quiet machine.
const MAX_EXTRA_DEGRADED: u64 = 30;
/// max |q̃_v| over the last 0.5 s of the 2 s run (and so the final one): the paper's
/// |q̃_v(0.5 s)| ≈ 4.1e-3 only decreases from there (Figure 3); `sim` gives 2.58e-5, 36
/// realtime runs (quiet and beside a hog) at most 1.66e-4; a controller feeding forward an
/// estimate 15 ticks old gave 7.95e-4, one that lost control is near 1.
const QV_SETTLED_MAX: f64 = 4e-4;
/// |q̃_v(0.5 s)| relative to `sim`'s 4.0599e-3: measured within 3.3 % beside a CPU hog.
const QV_HALF_SECOND_REL_TOL: f64 = 5e-2;
/// ISE β̃ (over the rows that have a torque) relative to `sim`'s over the same rows: the
/// issue's 1 %; measured at most 0.19 % quiet and 0.70 % beside a hog.
const ISE_REL_TOL: f64 = 1e-2;
/// The same, for a run whose own flags show degraded ticks (no feedforward) beyond `sim`'s in
/// its first second, where β̃ is large: the one such run measured was 2.0 % off (15 extra
/// degraded ticks at the start); the excuse is bounded by this and by [`MAX_EXTRA_DEGRADED`].
const ISE_REL_TOL_DEGRADED: f64 = 3e-2;
/// The monitor's `ise_beta` against the sum over its own `ticks.csv`: the same rows, the same
/// formula, a different summation order at most (measured ≤ 5e-15).
const MONITOR_ISE_REL_TOL: f64 = 1e-9;
/// The CPU share (of one CPU, over the run) a `block` or `hybrid` controller or observer may
/// use: the benchmark measured 2–6 % for them (docs/performance.md, realtime 1 kHz), a
/// `yield` or `spin` one polls its whole CPU (94–98 %), ~75 % once its idle start and end are
/// counted.
const MAX_BLOCKING_CPU_SHARE: f64 = 0.25;

/// β̃ = 2 acos q̃₀ of a row (rad), as (20) and the monitor define it.
fn beta_of(row: &TickRow) -> f64 {
    2.0 * row.qe[0].clamp(-1.0, 1.0).acos()
}

/// Rows of `rows` with `bit` set, and the longest run of consecutive ticks with it.
fn flagged(rows: &[TickRow], bit: u32) -> (u64, u64) {
    let (mut count, mut run, mut longest) = (0, 0, 0);
    for r in rows {
        if r.flags & bit != 0 {
            count += 1;
            run += 1;
            longest = longest.max(run);
        } else {
            run = 0;
        }
    }
    (count, longest)
}

/// Failsafe ticks that the runs of consecutive misses in `rows` imply: the plant holds the
/// last torque `hold` missed ticks, then applies zero until a torque arrives.
fn implied_failsafe(rows: &[TickRow], hold: u64) -> u64 {
    let (mut run, mut total) = (0u64, 0u64);
    for r in rows {
        if r.flags & flag::DEADLINE_MISSED != 0 {
            run += 1;
            if run > hold {
                total += 1;
            }
        } else {
            run = 0;
        }
    }
    total
}

/// Asserts what a healthy realtime run of `config` (the paper scenario) in `out` implies,
/// against `sim`'s run of the same config in `reference`: every tick recorded once and in
/// order, a handful of misses at most, failsafe only where a run of misses outlasted the hold,
/// the flags agreeing with the summary, and the trajectory `sim`'s (ISE β̃, |q̃_v|).
fn assert_healthy_realtime(out: &Path, reference: &Path, config: &Config) {
    let s_file = out.join("summary.json");
    let summary = read_json(&s_file);
    let sim = read_json(&reference.join("summary.json"));
    let u = |key: &str| u64_field(&summary, key, &s_file);
    let f = |v: &Value, key: &str| {
        field(v, key, &s_file)
            .as_f64()
            .unwrap_or_else(|| panic!("`{key}` is not a number: {v:#}"))
    };
    assert_eq!(field(&summary, "mode", &s_file), "realtime", "{summary:#}");
    // One row per tick 0..=horizon/h; realtime never skips or repeats a tick of the plant.
    let ticks = config.scenario.horizon_ticks() + 1;
    assert_eq!(u("ticks"), ticks, "horizon/h + 1 ticks: {summary:#}");
    let rows = read_ticks(&out.join("ticks.csv"));
    assert_eq!(rows.len() as u64, ticks, "data rows of ticks.csv");
    for (k, r) in rows.iter().enumerate() {
        assert_eq!(r.tick, k as u64, "line {} of ticks.csv", r.line);
    }
    // Neither count depends on timing: law (16) is bounded by M_i2 ≤ Γ̄ by construction, the
    // plant clips at Γ̄. Nothing was lost, nothing restarted.
    for key in [
        "lost_ticks",
        "torque_bound_violations",
        "applied_torque_violations",
        "plant_restarts",
    ] {
        assert_eq!(u(key), 0, "`{key}`: {summary:#}");
    }
    let faults = field(&summary, "faults", &s_file);
    for role in ["plant", "controller", "observer", "monitor"] {
        let restarts = faults
            .get(role)
            .and_then(|r| r.get("restarts"))
            .and_then(Value::as_u64);
        assert_eq!(restarts, Some(0), "faults.{role}.restarts: {faults:#}");
    }

    // Misses, failsafe, degraded: the row flags and the summary agree, and stay small.
    let (misses, longest_miss_run) = flagged(&rows, flag::DEADLINE_MISSED);
    let (failsafe, _) = flagged(&rows, flag::FAILSAFE);
    let (degraded, _) = flagged(&rows, flag::DEGRADED);
    assert_eq!(u("deadline_misses"), misses, "misses flagged in ticks.csv");
    assert_eq!(
        u("failsafe_ticks"),
        failsafe,
        "failsafe ticks flagged in ticks.csv"
    );
    assert_eq!(
        u("degraded_ticks"),
        degraded,
        "degraded ticks flagged in ticks.csv"
    );
    assert!(
        misses <= MAX_DEADLINE_MISSES,
        "{misses} deadline misses (at most {MAX_DEADLINE_MISSES}; longest run \
         {longest_miss_run}): {summary:#}"
    );
    let hold = config.runtime.hold_ticks;
    assert_eq!(
        failsafe,
        implied_failsafe(&rows, hold),
        "failsafe ticks other than those of runs of more than {hold} misses (longest run \
         {longest_miss_run})"
    );
    let without_torque = rows.iter().filter(|r| !r.has_torque()).count() as u64;
    assert_eq!(u("ticks_without_torque"), without_torque, "{summary:#}");
    assert!(
        without_torque <= MAX_DEADLINE_MISSES,
        "{without_torque} rows without a torque (at most {MAX_DEADLINE_MISSES})"
    );
    let sim_degraded = u64_field(&sim, "degraded_ticks", &reference.join("summary.json"));
    assert!(
        degraded <= sim_degraded + MAX_EXTRA_DEGRADED,
        "{degraded} degraded ticks; sim has {sim_degraded}, at most {MAX_EXTRA_DEGRADED} more \
         allowed: {summary:#}"
    );

    // The trajectory is sim's. The monitor leaves rows without a torque out of its ISE (their
    // q̃ is unknown), so sim's ISE is taken over the same ticks.
    let sim_rows = read_ticks(&reference.join("ticks.csv"));
    assert_eq!(sim_rows.len() as u64, ticks, "rows of sim's ticks.csv");
    let h = config.scenario.period_s;
    let (mut ise, mut sim_ise) = (0.0, 0.0);
    for (r, s) in rows.iter().zip(&sim_rows) {
        if r.has_torque() {
            ise += beta_of(r).powi(2) * h;
            sim_ise += beta_of(s).powi(2) * h;
        }
    }
    let reported = f(&summary, "ise_beta");
    assert!(
        (reported / ise - 1.0).abs() <= MONITOR_ISE_REL_TOL,
        "the monitor's ise_beta {reported} is not the sum over its ticks.csv, {ise}"
    );
    let first_second = (1.0 / h).round() as u64;
    let degraded_early = rows
        .iter()
        .filter(|r| r.tick < first_second && r.flags & flag::DEGRADED != 0)
        .count() as u64;
    let sim_degraded_early = sim_rows
        .iter()
        .filter(|r| r.tick < first_second && r.flags & flag::DEGRADED != 0)
        .count() as u64;
    let tol = if degraded_early > sim_degraded_early {
        ISE_REL_TOL_DEGRADED
    } else {
        ISE_REL_TOL
    };
    let rel = ise / sim_ise - 1.0;
    let settled_from = ticks - (0.5 / h).round() as u64;
    let qv_settled = rows
        .iter()
        .filter(|r| r.tick >= settled_from && r.has_torque())
        .map(TickRow::qv_norm)
        .fold(0.0, f64::max);
    let qv_final = f(&summary, "qv_norm_final");
    eprintln!(
        "realtime {}: misses {misses} (longest run {longest_miss_run}), failsafe {failsafe}, \
         degraded {degraded} ({degraded_early} in the first second), without torque \
         {without_torque}; ISE beta {ise:.6e} vs sim {sim_ise:.6e} on the same rows \
         ({rel:+.2e}, tolerance {tol:.0e}), |qv| final {qv_final:.3e}, max over the last 0.5 s \
         {qv_settled:.3e}",
        out.display(),
    );
    assert!(
        rel.abs() <= tol,
        "realtime ISE beta {ise} differs from sim's {sim_ise} on the same rows by {rel:+.3e} \
         (tolerance {tol}; {degraded_early} degraded ticks in the first second, sim \
         {sim_degraded_early})"
    );
    assert!(
        qv_settled < QV_SETTLED_MAX && qv_final < QV_SETTLED_MAX,
        "|q̃_v| over the last 0.5 s up to {qv_settled:e}, at the end {qv_final:e} (at most \
         {QV_SETTLED_MAX:e}): {summary:#}"
    );
    let half = (0.5 / h).round() as usize;
    match field(&summary, "qv_norm_at_0_5s", &s_file).as_f64() {
        Some(qv) => {
            let sim_qv = f(&sim, "qv_norm_at_0_5s");
            assert!(
                (qv / sim_qv - 1.0).abs() <= QV_HALF_SECOND_REL_TOL,
                "|q̃_v(0.5 s)| = {qv:e}, sim's {sim_qv:e} (tolerance {QV_HALF_SECOND_REL_TOL})"
            );
        }
        // Only a row without a torque has no q̃ to report.
        None => assert!(
            !rows[half].has_torque(),
            "qv_norm_at_0_5s is null although tick {half} has a torque: {summary:#}"
        ),
    }
}

/// A realtime run of the 2 s paper scenario, four processes started directly, with `tune`
/// applied to the config; judged by [`assert_healthy_realtime`] against `sim`. Returns the CPU
/// share (of one CPU, from its start to the end of the run) the controller and the observer
/// used.
fn realtime_run(tag: &str, tune: impl FnOnce(&mut Config)) -> (f64, f64) {
    let _serial = machine_serial();
    let mut run = Run::new(tag);
    let mut cfg = scenario(2.0, Mode::Realtime);
    tune(&mut cfg);
    let config = run.write_config("config.toml", &cfg);
    let (out, reference) = (run.path("loop"), run.path("sim"));
    run.sim_reference("sim", &config, Law::Adrc, &reference);
    let started = Instant::now();
    start_loop(&mut run, &config, Mode::Realtime, Law::Adrc, &out);
    run.expect_success("plant", RUN_TIMEOUT);
    run.expect_success("monitor", RUN_TIMEOUT);
    // Read while both still run (finish_loop stops them). A reading of 0 s is a failed one:
    // 2000 ticks cost every process some CPU.
    let wall = started.elapsed().as_secs_f64();
    let share = |run: &Run, name: &str| {
        let cpu = run.cpu_seconds(name);
        assert!(cpu > 0.0, "no CPU time read for the {name}");
        cpu / wall
    };
    let shares = (share(&run, "controller"), share(&run, "observer"));
    finish_loop(&mut run, RUN_TIMEOUT);
    assert_healthy_realtime(&out, &reference, &cfg);
    eprintln!(
        "{tag}: CPU share over {wall:.1} s: controller {:.0} %, observer {:.0} %",
        shares.0 * 100.0,
        shares.1 * 100.0
    );
    run.finish();
    shares
}

#[test]
fn realtime_two_seconds_records_every_tick_within_bounds() {
    // The shipped layout: `yield` everywhere, plant and controller on CPU 0.
    realtime_run("rt", |_| {});
}

/// `wait` on plant, controller and observer (the monitor drains on a timer whatever it says).
fn set_wait(c: &mut Config, wait: WaitStrategy) {
    let rt = &mut c.runtime;
    for p in [&mut rt.plant, &mut rt.controller, &mut rt.observer] {
        p.wait = wait;
    }
}

/// Asserts that a blocking strategy really slept: a poller would use its whole CPU.
fn assert_slept(what: &str, (controller, observer): (f64, f64)) {
    for (name, share) in [("controller", controller), ("observer", observer)] {
        assert!(
            share <= MAX_BLOCKING_CPU_SHARE,
            "{what}: the {name} used {:.0} % of a CPU (at most {:.0} %): it did not sleep",
            share * 100.0,
            MAX_BLOCKING_CPU_SHARE * 100.0
        );
    }
}

#[test]
fn realtime_block_wait_keeps_the_loop() {
    // The default pinning (plant and controller on CPU 0, observer on CPU 1): the bench
    // measured 0 misses in 8 s for it.
    let shares = realtime_run("rt-block", |c| set_wait(c, WaitStrategy::Block));
    assert_slept("wait = block", shares);
}

#[test]
fn realtime_hybrid_wait_keeps_the_loop() {
    let shares = realtime_run("rt-hybrid", |c| set_wait(c, WaitStrategy::Hybrid));
    assert_slept("wait = hybrid", shares);
}

#[test]
fn realtime_scheduled_wait_keeps_the_loop_and_sleeps() {
    // Sleeps until shortly before each input is due, then polls: the same outcome bounds as
    // the polling default, at the CPU of a blocking wait.
    let shares = realtime_run("rt-sched", |c| set_wait(c, WaitStrategy::Scheduled));
    assert_slept("wait = scheduled", shares);
}

#[test]
fn two_runs_at_once_with_different_prefixes_stay_apart() {
    let _serial = machine_serial();
    // Two different loops (law and initial attitude both differ), so that a sample crossing
    // from one run to the other would show in its log.
    let mut a = Run::new("pair-a");
    let mut b = Run::new("pair-b");
    // The full 10 s horizon: a lockstep run takes a fraction of a second, and the two must
    // overlap for the test to mean anything.
    let config_a = a.write_config("config.toml", &scenario(10.0, Mode::Lockstep));
    let mut cb = scenario(10.0, Mode::Lockstep);
    cb.scenario.q0 = [0.9, 0.1, -0.3, 0.2];
    let config_b = b.write_config("config.toml", &cb);
    let (law_a, law_b) = (Law::Adrc, Law::QuaternionPd);
    let (ref_a, ref_b) = (a.path("sim"), b.path("sim"));
    a.sim_reference("sim", &config_a, law_a, &ref_a);
    b.sim_reference("sim", &config_b, law_b, &ref_b);
    assert_ne!(
        std::fs::read(ref_a.join("ticks.csv")).unwrap(),
        std::fs::read(ref_b.join("ticks.csv")).unwrap(),
        "the two references must differ for the test to mean anything"
    );

    let (out_a, out_b) = (a.path("loop"), b.path("loop"));
    start_peers(&mut a, &config_a, Mode::Lockstep, law_a, &out_a);
    start_peers(&mut b, &config_b, Mode::Lockstep, law_b, &out_b);
    start_plant(&mut a, &config_a, Mode::Lockstep);
    start_plant(&mut b, &config_b, Mode::Lockstep);
    finish_loop(&mut a, RUN_TIMEOUT);
    finish_loop(&mut b, RUN_TIMEOUT);

    assert_same_bytes(&out_a.join("ticks.csv"), &ref_a.join("ticks.csv"));
    assert_same_bytes(&out_b.join("ticks.csv"), &ref_b.join("ticks.csv"));
    // The premise: the two loops really ran at the same time (CLOCK_MONOTONIC is shared by
    // all processes of the host).
    let (span_a, span_b) = (publish_span(&out_a), publish_span(&out_b));
    assert!(
        span_a.0 < span_b.1 && span_b.0 < span_a.1,
        "the two runs did not overlap in time: State publish times {span_a:?} and {span_b:?}"
    );
    a.finish();
    b.finish();
}

/// The first and last `state_publish_ns` of a run's `timing.csv`.
fn publish_span(out: &Path) -> (u64, u64) {
    let file = out.join("timing.csv");
    let (header, rows) = csv_rows(&file);
    let col = header
        .split(',')
        .position(|c| c == "state_publish_ns")
        .unwrap_or_else(|| {
            panic!(
                "{} has no state_publish_ns column: {header}",
                file.display()
            )
        });
    let stamps: Vec<u64> = rows
        .iter()
        .filter_map(|r| r.get(col)?.parse().ok())
        .collect();
    match (stamps.iter().min(), stamps.iter().max()) {
        (Some(&lo), Some(&hi)) => (lo, hi),
        _ => panic!("{} has no State publish times", file.display()),
    }
}

/// `binary` refuses a bad config (exit 2, the message names the problem), an unknown key, a
/// missing file and a bad prefix, and prints a help naming --config and --prefix.
fn refuses_bad_input(binary: &str) {
    let _serial = machine_serial();
    let exe = bin(binary);
    let mut run = Run::new(&format!("cfg-{binary}"));
    let out = run.path("out");
    let extra: Vec<OsString> = if binary == "monitor" {
        vec!["--out".into(), out.clone().into(), "--no-figures".into()]
    } else {
        Vec::new()
    };
    let with = |config: &Path, prefix: &str| -> Vec<OsString> {
        let mut v: Vec<OsString> = vec![
            "--config".into(),
            config.into(),
            "--prefix".into(),
            prefix.into(),
        ];
        v.extend(extra.iter().cloned());
        v
    };
    let prefix = run.prefix.clone();

    let expect_refusal = |run: &mut Run, case: &str, args: Vec<OsString>, needle: &str| {
        let status = run.run_tool(case, &exe, args, QUICK_TIMEOUT);
        let stderr = run.stderr(case);
        assert_eq!(
            status.code(),
            Some(2),
            "{binary} {case}: expected exit 2, got {}; stderr:\n{stderr}",
            describe(status)
        );
        assert!(
            stderr.contains(needle),
            "{binary} {case}: stderr does not contain {needle:?}:\n{stderr}"
        );
    };

    let bad = run.write_file(
        "bad-inertia.toml",
        "[vehicle]\ninertia_kg_m2 = [1e-5, 0.0, 2e-5]\n",
    );
    expect_refusal(
        &mut run,
        "bad-value",
        with(&bad, &prefix),
        "`vehicle.inertia_kg_m2[1]` must be > 0",
    );

    let unknown = run.write_file(
        "unknown-key.toml",
        "[vehicle]\ninertia_kg_m2 = [1e-5, 1e-5, 2e-5]\ninertia_typo = 1.0\n",
    );
    expect_refusal(
        &mut run,
        "unknown-key",
        with(&unknown, &prefix),
        "inertia_typo",
    );

    let missing = run.path("no-such-config.toml");
    let missing_str = missing.display().to_string();
    expect_refusal(
        &mut run,
        "missing-file",
        with(&missing, &prefix),
        &missing_str,
    );

    let good = run.write_config("good.toml", &scenario(0.1, Mode::Lockstep));
    expect_refusal(
        &mut run,
        "bad-prefix",
        with(&good, "bad/prefix"),
        "bad/prefix",
    );

    let status = run.run_tool("help", &exe, ["--help"], QUICK_TIMEOUT);
    let help = run.stdout("help");
    assert!(status.success(), "{binary} --help: {}", describe(status));
    for opt in ["--config", "--prefix"] {
        assert!(
            help.contains(opt),
            "{binary} --help does not mention {opt}:\n{help}"
        );
    }
    run.finish();
}

#[test]
fn plant_refuses_bad_input() {
    refuses_bad_input("plant");
}

#[test]
fn controller_refuses_bad_input() {
    refuses_bad_input("controller");
}

#[test]
fn observer_refuses_bad_input() {
    refuses_bad_input("observer");
}

#[test]
fn monitor_refuses_bad_input() {
    refuses_bad_input("monitor");
}

/// `scripts/launch.sh` runs a 2 s scenario in `mode` to completion, writes the pid files and the
/// summary, and cleans the prefix's iceoryx2 files itself; the run is `sim`'s (lockstep: byte
/// for byte; realtime: [`assert_healthy_realtime`]).
fn launcher_runs(tag: &str, mode: Mode) {
    let _serial = machine_serial();
    let mut run = Run::new(tag);
    let cfg = scenario(2.0, mode);
    let config = run.write_config("config.toml", &cfg);
    let reference = run.path("sim");
    run.sim_reference("sim", &config, Law::Adrc, &reference);
    let extra: Vec<OsString> = vec!["--mode".into(), support::mode_arg(mode).into()];
    let out = run.launch(&config, extra, RUN_TIMEOUT, "launch.sh");
    for name in ["plant", "controller", "observer", "monitor"] {
        let pid: PathBuf = out.join("pids").join(format!("{name}.pid"));
        let text =
            std::fs::read_to_string(&pid).unwrap_or_else(|e| panic!("{}: {e}", pid.display()));
        assert!(
            text.trim().parse::<u32>().is_ok(),
            "{} does not hold a pid: {text:?}",
            pid.display()
        );
    }
    let s_file = out.join("summary.json");
    let summary = read_json(&s_file);
    assert_eq!(
        u64_field(&summary, "ticks", &s_file),
        cfg.scenario.horizon_ticks() + 1,
        "{summary:#}"
    );
    assert_eq!(
        field(&summary, "mode", &s_file),
        support::mode_arg(mode),
        "{summary:#}"
    );
    match mode {
        Mode::Lockstep => {
            assert_same_bytes(&out.join("ticks.csv"), &reference.join("ticks.csv"));
        }
        Mode::Realtime => {
            assert_healthy_realtime(&out, &reference, &cfg);
            assert_noise_record(&summary, &out);
        }
    }
    // The launcher cleans the prefix itself (before the guard's own cleanup).
    let left = leftover_files(&run.prefix);
    assert!(
        left.is_empty(),
        "launch.sh left iceoryx2 files of its prefix: {left:#?}"
    );
    run.finish();
}

/// A realtime run's `summary.json` has the monitor's noise record (docs/outputs.md): every
/// CPU, the four roles, each with the process its pid file names and the CPUs it ran on, and
/// the slow ticks accounted for. Values, not timing: what the machine did varies run to run.
fn assert_noise_record(summary: &Value, out: &Path) {
    let noise = summary
        .get("noise")
        .unwrap_or_else(|| panic!("summary.json has no `noise`: {summary:#}"));
    let cpus = noise["cpus"].as_array().expect("noise.cpus");
    assert!(!cpus.is_empty(), "{noise:#}");
    assert!(
        cpus.iter().any(|c| c["loop_cpu"] == true),
        "no CPU of the loop in {noise:#}"
    );
    for role in ["plant", "controller", "observer", "monitor"] {
        let r = &noise["roles"][role];
        let pid_file = out.join("pids").join(format!("{role}.pid"));
        let pid: u64 = std::fs::read_to_string(&pid_file)
            .unwrap_or_else(|e| panic!("{}: {e}", pid_file.display()))
            .trim()
            .parse()
            .unwrap();
        let pids: Vec<u64> = r["pids"]
            .as_array()
            .unwrap_or_else(|| panic!("noise.roles.{role}.pids: {noise:#}"))
            .iter()
            .filter_map(Value::as_u64)
            .collect();
        assert!(
            pids.contains(&pid),
            "{role}: pid {pid} not in {pids:?}: {noise:#}"
        );
        let ran_on = r["cpus"].as_array().map_or(0, Vec::len);
        assert!(ran_on > 0, "{role}: no CPU recorded: {noise:#}");
        assert!(
            r["involuntary_ctx_switches"].is_u64(),
            "{role}: involuntary_ctx_switches unknown: {noise:#}"
        );
    }
    let slow = &noise["slow_ticks"];
    let n = |k: &str| {
        slow[k]
            .as_u64()
            .unwrap_or_else(|| panic!("slow_ticks.{k}: {noise:#}"))
    };
    assert!(n("ticks") > 0, "{noise:#}");
    assert_eq!(
        n("total"),
        n("in_noisy_intervals") + n("in_quiet_intervals") + n("outside_record"),
        "{noise:#}"
    );
    assert!(
        noise["intervals"]["total"].as_u64().unwrap_or(0) > 0,
        "{noise:#}"
    );
}

#[test]
fn launcher_runs_lockstep() {
    launcher_runs("launch-ls", Mode::Lockstep);
}

#[test]
fn launcher_runs_realtime() {
    launcher_runs("launch-rt", Mode::Realtime);
}
