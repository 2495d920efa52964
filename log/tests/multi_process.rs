//! Logs as the monitor writes them (receive stamps, publish times): the replay decides the rows
//! the live monitor decided, drain by drain, and the export writes the timing files and the
//! live monitor's summary, its faults taken from the fault record it left.

mod common;

use adrc_common::config::{Config, Law};
use adrc_log::export::{export, Options};
use adrc_log::replay::{replay, Origin};
use adrc_monitor::handover::Handover;
use adrc_monitor::recorder::{Drain, LiveRow, Recorder};
use adrc_sim::LoopSample;
use common::{short_config, TempDir};

const EPOCH: u64 = 7_000_000_000;
const MS: u64 = 1_000_000;

/// The publish time of tick k's State.
fn t0(k: u64) -> u64 {
    EPOCH + 1_000 + k * MS
}

/// `samples` as the processes would have published them: an epoch, publish times, the
/// controller's and the plant's timing fields.
fn stamped(samples: &[LoopSample]) -> Vec<LoopSample> {
    samples
        .iter()
        .map(|s| match *s {
            LoopSample::State(mut x) => {
                let k = x.header.tick;
                x.header.epoch = EPOCH;
                x.header.publish_ns = t0(k);
                x.prev_loop_latency_ns = if k > 0 { 20_000 + k } else { 0 };
                x.tick_lateness_ns = 1_000 + k;
                LoopSample::State(x)
            }
            LoopSample::Torque(mut x) => {
                let k = x.header.tick;
                x.header.epoch = EPOCH;
                x.header.publish_ns = t0(k) + 15_000;
                x.state_publish_ns = t0(k);
                x.state_receive_ns = t0(k) + 5_000;
                x.compute_ns = 3_000 + k;
                LoopSample::Torque(x)
            }
            LoopSample::Estimate(mut x) => {
                let k = x.header.tick;
                x.header.epoch = EPOCH;
                x.header.publish_ns = t0(k - 1) + 18_000;
                x.compute_ns = 2_000;
                LoopSample::Estimate(x)
            }
            LoopSample::DrainEnd => LoopSample::DrainEnd,
        })
        .collect()
}

/// The receive stamp of each sample: its tick's State publish time plus 30 µs.
fn receive_ns(samples: &[LoopSample]) -> Vec<u64> {
    let mut now = EPOCH;
    samples
        .iter()
        .map(|s| {
            if let LoopSample::State(x) = s {
                now = x.header.publish_ns + 30_000;
            }
            now
        })
        .collect()
}

/// What the live monitor does with `samples`: a drain per mark, then a poll; `between` runs
/// after each drain (the wall clock and liveness the log does not have).
fn live(
    config: &Config,
    samples: &[LoopSample],
    mut between: impl FnMut(&mut Recorder, usize),
) -> (Recorder, Vec<LiveRow>) {
    let mut rec = Recorder::new(config);
    let (mut drain, mut rows, mut drains) = (Drain::default(), Vec::new(), 0);
    for s in samples {
        match s {
            LoopSample::State(x) => drain.states.push(*x),
            LoopSample::Torque(x) => drain.torques.push(*x),
            LoopSample::Estimate(x) => drain.estimates.push(*x),
            LoopSample::DrainEnd => {
                rec.on_drain(&mut drain);
                between(&mut rec, drains);
                drains += 1;
                rows.extend(rec.poll());
            }
        }
    }
    rows.extend(rec.finish());
    (rec, rows)
}

/// The rows as their file lines and timing (`==` on the rows would fail on their NaNs).
fn lines(rows: &[LiveRow]) -> Vec<(u64, Vec<u8>, adrc_monitor::timing::TimingRow, bool)> {
    rows.iter()
        .map(|r| (r.epoch, common::csv_line(&r.record), r.timing, r.has_torque))
        .collect()
}

fn write(dir: &TempDir, config: &Config, samples: &[LoopSample]) {
    let stamps = receive_ns(samples);
    common::write_log(&dir.log(), config, samples, |i| stamps[i]);
}

#[test]
fn the_export_is_what_the_live_monitor_recorded() {
    let config = short_config(0.05);
    let samples = stamped(&common::samples(&config, Law::Adrc));
    // Live, the plant went silent for 60 ms of wall time after tick 20's drain (the log does
    // not show it: its samples look the same).
    let (rec, rows) = live(&config, &samples, |rec, drain| {
        if drain == 20 {
            rec.faults_mut().check_silence(t0(20) + 60 * MS);
        }
    });
    let live_summary = rec.summary();
    let plant = &live_summary.faults.as_ref().unwrap().plant;
    assert_eq!(
        plant.episodes.len(),
        1,
        "the live monitor saw the plant's silence"
    );

    let dir = TempDir::new("mp");
    write(&dir, &config, &samples);
    let replayed = replay(&dir.log()).unwrap();
    assert_eq!(replayed.origin, Origin::MultiProcess);
    assert_eq!(
        lines(&replayed.rows),
        lines(&rows),
        "the rows the live monitor decided"
    );

    // Without the fault record: the samples alone, and a warning.
    let done = export(
        dir.path(),
        Options {
            figures: false,
            mcap: false,
        },
    )
    .unwrap();
    assert!(
        done.warnings[0].contains("monitor-state.json"),
        "{:?}",
        done.warnings
    );
    let faults = done.summary.faults.as_ref().unwrap();
    assert!(faults.plant.episodes.is_empty(), "not in the samples");
    assert_eq!(done.summary.mode.as_deref(), Some("realtime"));

    // With it: the live monitor's summary, field for field (as written: an episode's epoch
    // and publication time are the detector's own, not summary fields).
    Handover::write_json(dir.path(), &rec.handover().to_json()).unwrap();
    let done = export(
        dir.path(),
        Options {
            figures: false,
            mcap: false,
        },
    )
    .unwrap();
    assert!(done.warnings.is_empty(), "{:?}", done.warnings);
    assert_eq!(
        serde_json::to_value(&done.summary).unwrap(),
        serde_json::to_value(&live_summary).unwrap()
    );
    let written: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(written, serde_json::to_value(&live_summary).unwrap());
    assert!(written["latency_ns"]["p50"].as_u64().unwrap() >= 20_000);

    // The timing files.
    let timing = std::fs::read_to_string(dir.path().join("timing.csv")).unwrap();
    let mut want = Vec::new();
    adrc_log::timing_csv::write_timing_to(&mut want, rows.iter().map(|r| &r.timing)).unwrap();
    assert_eq!(timing.as_bytes(), want.as_slice());
    assert_eq!(timing.lines().count(), 1 + 51);
    for (name, hist) in rec.histograms().files() {
        let mut want = Vec::new();
        hist.write_percentile_distribution(&mut want, 1000.0)
            .unwrap();
        let got = std::fs::read(dir.path().join(name)).unwrap();
        assert!(got == want, "{name}");
    }
    // And a rows-only replay of the ticks gives the same bytes as the live rows.
    let ticks = std::fs::read(dir.path().join("ticks.csv")).unwrap();
    let records: Vec<_> = rows.iter().map(|r| r.record).collect();
    assert!(ticks == common::ticks_bytes(&records));
}

#[test]
fn a_late_torque_is_decided_at_the_drain_it_came_in_as_live() {
    let config = short_config(0.03);
    let mut samples = stamped(&common::samples(&config, Law::QuaternionPd));
    // Torque(5) reaches the monitor four drains late: live, State(5)'s row is written without
    // it once State(8) came (the join window), and the torque, behind Torque(8) in its
    // stream, is rejected as out of order.
    let i = samples
        .iter()
        .position(|s| matches!(s, LoopSample::Torque(t) if t.header.tick == 5))
        .unwrap();
    let late = samples.remove(i);
    let j = samples
        .iter()
        .position(|s| matches!(s, LoopSample::State(x) if x.header.tick == 9))
        .unwrap();
    samples.insert(j + 1, late);
    let (rec, rows) = live(&config, &samples, |_, _| {});
    assert!(!rows[5].has_torque, "decided without it live");
    assert_eq!(rec.summary().rejected_by.unwrap().monitor, 1);

    let dir = TempDir::new("late");
    write(&dir, &config, &samples);
    let replayed = replay(&dir.log()).unwrap();
    assert_eq!(lines(&replayed.rows), lines(&rows));
    assert_eq!(replayed.recorder.summary(), rec.summary());
    assert_eq!(replayed.recorder.summary().rejected_samples, 1);

    // Had the replay ignored the marks (one drain), the torque would have joined its row.
    let mut marks_dropped = samples.clone();
    marks_dropped.retain(|s| !matches!(s, LoopSample::DrainEnd));
    marks_dropped.push(LoopSample::DrainEnd);
    let (_, one_drain) = live(&config, &marks_dropped, |_, _| {});
    assert!(one_drain[5].has_torque, "the marks matter");
}

/// The monitor's noise record (`noise-samples.csv`) goes into the summary as `noise`, over the
/// replayed ticks: a slow tick inside an interval with steal on the plant's CPU coincides with
/// noise, one in a quiet interval does not.
#[test]
fn the_export_puts_the_noise_record_over_the_ticks_into_the_summary() {
    use adrc_monitor::noise::file::{header, line, NOISE_FILE};
    use adrc_monitor::noise::{CpuCounters, ProcCounters, Sample};
    let config = short_config(0.05);
    let mut samples = stamped(&common::samples(&config, Law::Adrc));
    // Tick 10 took 300 µs, tick 30 400 µs (each reported in the next State); the others about
    // 21 µs end to end, so the slow threshold is max(10 × 21 µs, 500 µs / 10) ≈ 210 µs.
    for s in &mut samples {
        if let LoopSample::State(x) = s {
            match x.header.tick {
                11 => x.prev_loop_latency_ns = 300_000,
                31 => x.prev_loop_latency_ns = 400_000,
                _ => {}
            }
        }
    }
    let dir = TempDir::new("noise");
    write(&dir, &config, &samples);
    // Samples every 25 ms from the epoch; the plant (pid 40) on cpu 0, which steals 10 ms
    // between 25 and 50 ms. The sample at 75 ms lies beyond the ticks and is left out.
    let at = |i: u64, steal_ns: u64| Sample {
        mono_ns: EPOCH + i * 25 * MS,
        cpus: vec![
            CpuCounters {
                steal_ns: Some(steal_ns),
                interrupts: Some(100 * i),
            },
            CpuCounters {
                steal_ns: Some(0),
                interrupts: Some(100 * i),
            },
        ],
        procs: [
            Some(ProcCounters {
                pid: 40,
                cpu: Some(0),
                involuntary_switches: Some(i),
                run_ns: Some(0),
                wait_ns: Some(0),
            }),
            None,
            None,
            None,
        ],
    };
    let mut text = format!("{}\n", header(2));
    for (i, steal) in [(0, 0), (1, 0), (2, 10 * MS), (3, 10 * MS)] {
        text += &line(&at(i, steal), 2);
    }
    std::fs::write(dir.path().join(NOISE_FILE), text).unwrap();
    let done = export(
        dir.path(),
        Options {
            figures: false,
            mcap: false,
        },
    )
    .unwrap();
    let n = done.summary.noise.as_ref().expect("a noise record");
    assert_eq!((n.samples, n.intervals.total, n.intervals.noisy), (3, 2, 1));
    assert_eq!(n.cpus[0].steal_ns, Some(10 * MS));
    assert!(n.cpus[0].loop_cpu && !n.cpus[1].loop_cpu);
    assert_eq!(n.roles.plant.pids, vec![40]);
    assert_eq!(n.roles.plant.involuntary_ctx_switches, Some(2));
    let slow = n.slow_ticks.unwrap();
    // Ticks 0..=49 have a known arrival (tick 50's would be in a State 51).
    assert_eq!(slow.ticks, 50);
    assert_eq!(
        (slow.total, slow.in_noisy_intervals, slow.in_quiet_intervals),
        (2, 1, 1),
        "{slow:?}"
    );
    assert!((200_000..220_000).contains(&slow.threshold_ns), "{slow:?}");
    let written: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(written["noise"]["slow_ticks"]["in_noisy_intervals"], 1);
    assert_eq!(written["noise"]["roles"]["plant"]["cpus"][0], 0);
}

/// A run with a hot standby: both controllers' Torques and both observers' Estimates reach the
/// monitor; controller a publishes NaN from tick 20 on and the plant applies b's torques from
/// then on; the controllers use observer b's estimates from tick 35. The export writes the
/// standby columns, the rows the live monitor decided, and its summary.
#[test]
fn a_standby_run_exports_who_served_as_the_live_monitor_decided() {
    use adrc_common::flags;
    use adrc_common::replica::Replica;
    let config = short_config(0.05);
    let mut samples = Vec::new();
    for s in stamped(&common::samples(&config, Law::Adrc)) {
        match s {
            LoopSample::State(mut x) => {
                if x.header.tick > 20 {
                    x.header.flags |= flags::SERVED_BY_B;
                }
                samples.push(LoopSample::State(x));
            }
            LoopSample::Torque(mut x) => {
                if x.header.tick >= 35 {
                    x.header.flags |= flags::ESTIMATE_FROM_B;
                }
                let mut b = x;
                b.header.flags |= Replica::B.flag();
                if x.header.tick >= 20 {
                    x.torque_nm[0] = f64::NAN;
                }
                samples.extend([LoopSample::Torque(x), LoopSample::Torque(b)]);
            }
            LoopSample::Estimate(x) => {
                let mut b = x;
                b.header.flags |= Replica::B.flag();
                samples.extend([LoopSample::Estimate(b), LoopSample::Estimate(x)]);
            }
            LoopSample::DrainEnd => samples.push(s),
        }
    }
    let (rec, rows) = live(&config, &samples, |_, _| {});
    let served = |rows: &[LiveRow]| -> Vec<(Option<Replica>, Option<Replica>)> {
        rows.iter()
            .map(|r| (r.torque_from, r.estimate_from))
            .collect()
    };
    let live_summary = rec.summary();
    let replicas = live_summary
        .faults
        .as_ref()
        .unwrap()
        .replicas
        .as_ref()
        .unwrap();
    assert_eq!(replicas.controller_a.episodes[0].lost_tick, 20);
    assert_eq!(live_summary.standby.unwrap().controller.ticks_b, 30);

    let dir = TempDir::new("standby");
    write(&dir, &config, &samples);
    let replayed = replay(&dir.log()).unwrap();
    assert_eq!(lines(&replayed.rows), lines(&rows));
    assert_eq!(served(&replayed.rows), served(&rows));
    Handover::write_json(dir.path(), &rec.handover().to_json()).unwrap();
    let done = export(
        dir.path(),
        Options {
            figures: false,
            mcap: false,
        },
    )
    .unwrap();
    assert_eq!(
        serde_json::to_value(&done.summary).unwrap(),
        serde_json::to_value(&live_summary).unwrap()
    );
    let ticks = std::fs::read(dir.path().join("ticks.csv")).unwrap();
    let mut want = Vec::new();
    adrc_log::ticks_csv::write_rows_to(&mut want, &rows, true).unwrap();
    assert!(ticks == want);
    let text = String::from_utf8(ticks).unwrap();
    let mut lines_of = text.lines();
    assert!(lines_of
        .next()
        .unwrap()
        .ends_with(",zeta3,torque_from,estimate_from"));
    let cols: Vec<String> = lines_of
        .map(|l| l.split(',').skip(36).collect::<Vec<_>>().join(","))
        .collect();
    assert_eq!(cols[0], "a,", "tick 0 used no estimate");
    assert_eq!(cols[19], "a,a");
    assert_eq!(cols[20], "b,a");
    assert_eq!(cols[35], "b,b");
    assert_eq!(cols[50], ",", "the last tick's torque was never applied");
    // Cut to the signal columns, the file is that of the same run without a standby.
    let records: Vec<_> = rows.iter().map(|r| r.record).collect();
    let cut: String = text
        .lines()
        .map(|l| l.split(',').take(36).collect::<Vec<_>>().join(",") + "\n")
        .collect();
    assert!(cut.into_bytes() == common::ticks_bytes(&records));
    // And the reader reads it back.
    let back = adrc_log::ticks_csv::read_ticks(&dir.path().join("ticks.csv")).unwrap();
    assert_eq!(back.len(), 51);
}
