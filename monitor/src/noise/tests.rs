//! The noise record on a faked `/proc`: known deltas through two samples, a missing file, a
//! restarted process, the record file and its reading back, and the coincidence count on a
//! synthetic run with the answer worked out by hand.

use std::path::{Path, PathBuf};

use super::analysis::{analyse, intervals, slow_threshold_ns, slow_ticks, status_part, TickSpan};
use super::file::{self, NOISE_FILE};
use super::procfs::ProcFs;
use super::sampler::{sample, NoiseSampler, Pids};
use super::{CpuCounters, ProcCounters, Sample, SAMPLE_PERIOD};

const MS: u64 = 1_000_000;

/// A directory of its own under the system's temporary directory, removed when dropped.
struct TempTree(PathBuf);

impl TempTree {
    fn new(name: &str) -> TempTree {
        let dir = std::env::temp_dir().join(format!(
            "adrc-noise-{}-{name}-{}",
            std::process::id(),
            adrc_ipc::clock::monotonic_ns()
        ));
        std::fs::create_dir_all(&dir).unwrap();
        TempTree(dir)
    }

    fn path(&self) -> &Path {
        &self.0
    }

    fn write(&self, rel: &str, text: &str) {
        let p = self.0.join(rel);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, text).unwrap();
    }
}

impl Drop for TempTree {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A 2-CPU `/proc` at one moment: steal (clock ticks) and interrupts per CPU; per process
/// (pid, cpu, involuntary switches, wait ns).
fn fake_proc(root: &TempTree, steal: [u64; 2], irqs: [u64; 2], procs: &[(u32, u32, u64, u64)]) {
    root.write(
        "proc/stat",
        &format!(
            "cpu  9 9 9 9 9 9 9 {} 0 0\ncpu0 5 0 5 100 0 0 0 {} 0 0\ncpu1 5 0 5 100 0 0 0 {} 0 0\n\
             intr 1 2 3\nctxt 5\n",
            steal[0] + steal[1],
            steal[0],
            steal[1]
        ),
    );
    root.write(
        "proc/interrupts",
        &format!(
            "           CPU0       CPU1\n  1:   7   3   IO-APIC 1-edge i8042\n\
             LOC: {} {} Local timer interrupts\nERR: 0\n",
            irqs[0] - 7,
            irqs[1] - 3
        ),
    );
    for &(pid, cpu, ivcs, wait) in procs {
        root.write(
            &format!("proc/{pid}/stat"),
            &format!(
                "{pid} (plant) S 1 1 1 0 -1 0 0 0 0 0 0 0 0 0 20 0 1 0 100 1000 10 1 1 1 0 0 0 \
                 0 0 0 0 0 0 0 17 {cpu} 0 0 0 0 0\n"
            ),
        );
        root.write(
            &format!("proc/{pid}/status"),
            &format!(
                "Name:\tx\nvoluntary_ctxt_switches:\t1\nnonvoluntary_ctxt_switches:\t{ivcs}\n"
            ),
        );
        root.write(
            &format!("proc/{pid}/schedstat"),
            &format!("{} {wait} 10\n", 1000 + wait),
        );
    }
}

fn pids(root: &TempTree, roles: &[(&str, u32)], monitor: u32) -> Pids {
    for (role, pid) in roles {
        root.write(&format!("pids/{role}.pid"), &format!("{pid}\n"));
    }
    Pids {
        dir: root.path().join("pids"),
        monitor,
    }
}

#[test]
fn two_samples_of_a_faked_proc_give_the_known_deltas() {
    let root = TempTree::new("deltas");
    let p = pids(
        &root,
        &[("plant", 10), ("controller", 11), ("observer", 12)],
        13,
    );
    let fs = ProcFs::new(&root.path().join("proc"), 100);
    fake_proc(
        &root,
        [1, 2],
        [1000, 2000],
        &[
            (10, 0, 5, 100),
            (11, 0, 50, 1000),
            (12, 1, 7, 10),
            (13, 1, 0, 0),
        ],
    );
    let a = sample(&fs, &p, 1_000 * MS);
    assert_eq!(
        a.cpus,
        vec![
            CpuCounters {
                steal_ns: Some(10 * MS),
                interrupts: Some(1000)
            },
            CpuCounters {
                steal_ns: Some(20 * MS),
                interrupts: Some(2000)
            },
        ]
    );
    assert_eq!(
        a.procs[1],
        Some(ProcCounters {
            pid: 11,
            cpu: Some(0),
            involuntary_switches: Some(50),
            run_ns: Some(2000),
            wait_ns: Some(1000),
        })
    );
    // 50 ms later: cpu1 stole 1 clock tick (10 ms), cpu0 handled 60 interrupts, cpu1 40; the
    // controller switched 100 times and waited 2 ms; the observer moved to cpu 0.
    fake_proc(
        &root,
        [1, 3],
        [1060, 2040],
        &[
            (10, 0, 5, 100),
            (11, 0, 150, 1000 + 2 * MS),
            (12, 0, 7, 10),
            (13, 1, 1, 500),
        ],
    );
    let b = sample(&fs, &p, 1_050 * MS);
    let n = analyse(&[a, b], None, 500_000).unwrap();
    assert_eq!((n.samples, n.span_ns), (2, 50 * MS));
    assert_eq!(
        n.cpus
            .iter()
            .map(|c| (c.cpu, c.steal_ns, c.interrupts, c.loop_cpu))
            .collect::<Vec<_>>(),
        vec![
            (0, Some(0), Some(60), true),
            (1, Some(10 * MS), Some(40), true)
        ]
    );
    let r = &n.roles;
    assert_eq!(
        (r.plant.pids.clone(), r.plant.cpus.clone()),
        (vec![10], vec![0])
    );
    assert_eq!(r.controller.involuntary_ctx_switches, Some(100));
    assert_eq!(r.controller.runqueue_wait_ns, Some(2 * MS));
    assert_eq!(r.observer.cpus, vec![0, 1]);
    assert_eq!(r.monitor.involuntary_ctx_switches, Some(1));
    assert_eq!(r.plant.involuntary_ctx_switches, Some(0));
    // The controller's 2 ms of wait: the plant beside it on cpu 0 ran 0 ns meanwhile, so all
    // of it was behind something outside the loop (above 2 % of 50 ms). The plant's wait did
    // not grow. The observer changed CPU: unknown. The monitor waited 500 ns behind nothing of
    // the loop's on cpu 1.
    assert_eq!(r.controller.foreign_wait_ns, Some(2 * MS));
    assert_eq!(r.plant.foreign_wait_ns, Some(0));
    assert_eq!(r.observer.foreign_wait_ns, None);
    assert_eq!(r.monitor.foreign_wait_ns, Some(500));
    // One interval: steal on a loop CPU and the controller's foreign wait make it noisy; with a
    // single interval every rate is its own median, so no excess.
    let i = n.intervals;
    assert_eq!((i.total, i.noisy, i.steal, i.foreign_wait), (1, 1, 1, 1));
    assert_eq!((i.interrupts, i.involuntary_ctx_switches), (0, 0));
    assert_eq!(i.noisy_share, 1.0);
    assert!(n.slow_ticks.is_none());
    assert_eq!(
        status_part(&n),
        "noise: steal cpu1 10.0ms, ivcs 101, noisy 1/1"
    );
}

#[test]
fn a_missing_proc_file_is_unknown_never_an_error() {
    let root = TempTree::new("missing");
    let fs = ProcFs::new(&root.path().join("proc"), 100);
    // Nothing at all: no CPUs, no processes (the pid files name processes that do not exist).
    let p = pids(&root, &[("plant", 10), ("controller", 11)], 13);
    let s = sample(&fs, &p, 1);
    assert!(s.cpus.is_empty());
    assert_eq!(s.procs, [None; 4]);
    // No /proc/interrupts, no schedstat and a status without the counter.
    fake_proc(&root, [0, 0], [10, 10], &[(10, 1, 3, 4)]);
    std::fs::remove_file(root.path().join("proc/interrupts")).unwrap();
    std::fs::remove_file(root.path().join("proc/10/schedstat")).unwrap();
    std::fs::write(root.path().join("proc/10/status"), "Name:\tplant\n").unwrap();
    let s = sample(&fs, &p, 2);
    assert_eq!(s.cpus.len(), 2);
    assert_eq!(s.cpus[0].interrupts, None);
    assert_eq!(s.cpus[0].steal_ns, Some(0));
    let plant = s.procs[0].unwrap();
    assert_eq!(plant.cpu, Some(1));
    assert_eq!((plant.involuntary_switches, plant.wait_ns), (None, None));
    // Garbage in /proc/stat: unknown steal, not "no steal".
    std::fs::write(root.path().join("proc/stat"), "cpu0 1 2\n").unwrap();
    assert!(sample(&fs, &p, 3).cpus.is_empty());
    // And the analysis of unknowns reports them unknown.
    let n = analyse(
        &[
            s.clone(),
            Sample {
                mono_ns: 50 * MS,
                ..s
            },
        ],
        None,
        0,
    )
    .unwrap();
    assert_eq!(n.cpus[0].interrupts, None);
    assert_eq!(n.roles.plant.involuntary_ctx_switches, None);
    assert_eq!(n.roles.controller.pids, Vec::<u32>::new());
    assert_eq!(n.intervals.noisy, 0);
}

fn proc(pid: u32, cpu: u32, ivcs: u64, wait_ns: u64) -> Option<ProcCounters> {
    Some(ProcCounters {
        pid,
        cpu: Some(cpu),
        involuntary_switches: Some(ivcs),
        run_ns: Some(0),
        wait_ns: Some(wait_ns),
    })
}

#[test]
fn a_restarted_process_counts_each_pid_from_its_own_first_sample() {
    let s = |t: u64, ctrl: Option<ProcCounters>| Sample {
        mono_ns: t * 50 * MS,
        cpus: vec![CpuCounters::default()],
        procs: [None, ctrl, None, None],
    };
    let n = analyse(
        &[
            s(0, proc(20, 0, 100, 0)),
            s(1, proc(20, 0, 130, 0)),
            s(2, None),
            s(3, proc(21, 1, 5, 0)),
            s(4, proc(21, 1, 25, 0)),
        ],
        None,
        0,
    )
    .unwrap();
    let c = &n.roles.controller;
    assert_eq!(c.pids, vec![20, 21]);
    assert_eq!(c.cpus, vec![0, 1]);
    // 30 of the first, 20 of the second.
    assert_eq!(c.involuntary_ctx_switches, Some(50));
}

#[test]
fn the_record_file_reads_back_what_was_written_and_skips_torn_lines() {
    let a = Sample {
        mono_ns: 5,
        cpus: vec![
            CpuCounters {
                steal_ns: Some(1),
                interrupts: None,
            },
            CpuCounters {
                steal_ns: Some(2),
                interrupts: Some(3),
            },
        ],
        procs: [proc(1, 0, 2, 3), None, proc(4, 1, 5, 6), None],
    };
    let b = Sample {
        mono_ns: 9,
        ..a.clone()
    };
    let text = format!(
        "{}\n{}{}\n{}\n{}\n{}",
        file::header(2),
        file::line(&a, 2),
        // A torn line, then a second session with one CPU.
        &file::line(&b, 2)[..7],
        file::header(1),
        file::line(&b, 1).trim_end(),
        "garbage\n"
    );
    let p = file::parse(&text);
    assert_eq!(p.bad_lines, 2);
    assert_eq!(p.samples.len(), 2);
    assert_eq!(p.samples[0], a);
    assert_eq!(p.samples[1].cpus, vec![a.cpus[0]]);
    assert_eq!(p.samples[1].procs, a.procs);
    assert!(file::header(1).starts_with("mono_ns,cpu0_steal_ns,cpu0_interrupts,plant_pid,"));
}

#[test]
fn the_sampler_thread_appends_its_samples_to_the_run_directory() {
    let root = TempTree::new("sampler");
    let p = pids(&root, &[("plant", 10)], 13);
    fake_proc(&root, [0, 0], [10, 10], &[(10, 1, 3, 4), (13, 0, 0, 0)]);
    let fs = ProcFs::new(&root.path().join("proc"), 100);
    // A torn line left by a killed monitor: the next session starts on a line of its own.
    std::fs::write(root.path().join(NOISE_FILE), "mono_ns,cpu0_st").unwrap();
    let sampler = NoiseSampler::start(fs, p, root.path(), SAMPLE_PERIOD).unwrap();
    // Stopping takes a last sample: two at least, whatever the timing.
    sampler.stop();
    let parsed = file::read(root.path()).unwrap().unwrap();
    assert_eq!(parsed.bad_lines, 1);
    assert!(parsed.samples.len() >= 2, "{parsed:?}");
    let s = &parsed.samples[0];
    assert_eq!(s.procs[0].unwrap().involuntary_switches, Some(3));
    assert_eq!(s.procs[3].unwrap().pid, 13);
    assert_eq!(s.cpus.len(), 2);
    assert!(file::read(&root.path().join("nowhere")).unwrap().is_none());
}

/// A quiet 2-CPU run of 10 intervals of 50 ms, the loop on cpu 0 (plant, pid 1) and cpu 1
/// (observer, pid 3); into it: steal on cpu 0 in interval 2, an interrupt burst on cpu 1 in
/// interval 5 (300 against a baseline of 100), the plant switching involuntarily 9 times in
/// interval 7 (baseline 2), and steal on cpu 2, which the loop does not use, in interval 8.
fn synthetic_run() -> Vec<Sample> {
    let (mut steal, mut irqs, mut ivcs) = ([0u64; 3], [0u64; 3], 0u64);
    let mut out = Vec::new();
    for i in 0..=10u64 {
        if i > 0 {
            irqs[0] += 100;
            irqs[1] += if i == 5 { 300 } else { 100 };
            irqs[2] += 100;
            steal[0] += if i == 2 { 10 * MS } else { 0 };
            steal[2] += if i == 8 { 10 * MS } else { 0 };
            ivcs += if i == 7 { 9 } else { 2 };
        }
        out.push(Sample {
            mono_ns: 1_000 * MS + i * 50 * MS,
            cpus: (0..3)
                .map(|c| CpuCounters {
                    steal_ns: Some(steal[c]),
                    interrupts: Some(irqs[c]),
                })
                .collect(),
            procs: [proc(1, 0, ivcs, 0), None, proc(3, 1, 0, 0), None],
        });
    }
    out
}

#[test]
fn noisy_intervals_are_steal_on_a_loop_cpu_or_an_excess_over_the_baseline() {
    let ivals = intervals(&synthetic_run());
    let noisy: Vec<usize> = (0..ivals.len())
        .filter(|&i| ivals[i].causes.any())
        .collect();
    // Interval i runs from sample i-1 to sample i: indexes 1, 4, 6 here. Interval 8's steal is
    // on cpu 2, where nothing of the loop ran.
    assert_eq!(noisy, vec![1, 4, 6]);
    assert!(ivals[1].causes.steal);
    assert!(ivals[4].causes.interrupts && !ivals[4].causes.steal);
    assert!(ivals[6].causes.involuntary_switches);
    let n = analyse(&synthetic_run(), None, 0).unwrap();
    assert_eq!(n.intervals.noisy, 3);
    assert!((n.intervals.noisy_share - 0.3).abs() < 1e-12);
    assert_eq!(n.cpus[2].steal_ns, Some(10 * MS));
    assert!(!n.cpus[2].loop_cpu);
}

#[test]
fn slow_ticks_coincide_with_noise_as_computed_by_hand() {
    let samples = synthetic_run();
    let t0 = samples[0].mono_ns;
    // 1 kHz, 500 µs deadline: a tick every ms over the 500 ms, each 20 µs end to end but for:
    //   tick 60 (in interval [50,100) ms, noisy by steal): 300 µs;
    //   tick 120 (interval [100,150), quiet): 250 µs;
    //   tick 230 (interval [200,250), noisy by interrupts): missed, at the deadline;
    //   tick 349.9 ms, 400 µs long (from interval [300,350), noisy by ivcs, into the quiet
    //   [350,400)): overlapping a noisy interval;
    //   tick 370 (interval [350,400), quiet but for steal on cpu 2, not the loop's): 250 µs;
    //   tick 450 (interval [450,500), quiet): 199 µs, below the threshold of 200 µs.
    let mut ticks: Vec<TickSpan> = (0..500u64)
        .map(|k| TickSpan {
            start_ns: t0 + k * MS,
            end_ns: t0 + k * MS + 20_000,
            value_ns: 20_000,
            missed: false,
        })
        .collect();
    let mut set = |at_ns: u64, value_ns: u64, missed: bool| {
        let k = (at_ns / MS) as usize;
        ticks[k] = TickSpan {
            start_ns: t0 + at_ns,
            end_ns: t0 + at_ns + value_ns,
            value_ns,
            missed,
        };
    };
    set(60 * MS, 300_000, false);
    set(120 * MS, 250_000, false);
    set(230 * MS, 500_000, true);
    set(349 * MS + 900_000, 400_000, false);
    set(370 * MS, 250_000, false);
    set(450 * MS, 199_000, false);
    // A slow tick before the record's first sample.
    ticks.insert(
        0,
        TickSpan {
            start_ns: t0 - 10 * MS,
            end_ns: t0 - 10 * MS + 300_000,
            value_ns: 300_000,
            missed: false,
        },
    );
    // Median 20 µs: threshold max(10 × 20 µs, 500 µs / 10) = 200 µs.
    let values: Vec<u64> = ticks.iter().map(|t| t.value_ns).collect();
    assert_eq!(slow_threshold_ns(&values, 500_000), 200_000);
    let s = slow_ticks(&ticks, &intervals(&samples), 500_000);
    assert_eq!(s.threshold_ns, 200_000);
    assert_eq!(s.ticks, 501);
    // Slow: 60, 120, 230 (missed), 349.9, 370 — and the one before the record.
    assert_eq!(s.total, 6);
    assert_eq!(s.in_noisy_intervals, 3, "{s:?}");
    assert_eq!(s.in_quiet_intervals, 2, "{s:?}");
    assert_eq!(s.outside_record, 1, "{s:?}");
    // A fast median: the tenth of the deadline is the floor.
    assert_eq!(slow_threshold_ns(&[1_000, 1_000, 90_000], 500_000), 50_000);
    // Through analyse: the window is the ticks' (the early tick widens it to the first sample).
    let n = analyse(&samples, Some(&ticks), 500_000).unwrap();
    assert_eq!(n.slow_ticks, Some(s));
    assert_eq!(n.samples, 11);
}

#[test]
fn the_window_of_the_ticks_cuts_the_record() {
    let samples = synthetic_run();
    let t0 = samples[0].mono_ns;
    // Ticks from 120 ms to 180 ms: samples at 100..=200 ms, two intervals, neither noisy.
    let ticks: Vec<TickSpan> = (120..180u64)
        .map(|k| TickSpan {
            start_ns: t0 + k * MS,
            end_ns: t0 + k * MS + 20_000,
            value_ns: 20_000,
            missed: false,
        })
        .collect();
    let n = analyse(&samples, Some(&ticks), 500_000).unwrap();
    assert_eq!((n.samples, n.intervals.total, n.intervals.noisy), (3, 2, 0));
    assert_eq!(n.cpus[1].interrupts, Some(200));
    let json = serde_json::to_value(&n).unwrap();
    for role in ["plant", "controller", "observer", "monitor"] {
        assert!(json["roles"].get(role).is_some(), "{json:#}");
    }
    assert_eq!(json["slow_ticks"]["total"], 0);
}

#[test]
fn wait_behind_the_loops_own_processes_is_no_noise_wait_behind_others_is() {
    // Plant and controller on cpu 0. In the first interval the controller waits 20 ms while
    // the plant runs 20 ms (it yielded to the plant); in the second it waits 20 ms while the
    // plant runs 5 ms: 15 ms behind something else, above 2 % of 50 ms. Every interval alike
    // would not hide it: the rule is absolute, not against the run's median.
    let at = |i: u64, plant_run: u64, ctrl_wait: u64| Sample {
        mono_ns: i * 50 * MS,
        cpus: vec![CpuCounters::default()],
        procs: [
            Some(ProcCounters {
                pid: 1,
                cpu: Some(0),
                involuntary_switches: Some(0),
                run_ns: Some(plant_run),
                wait_ns: Some(0),
            }),
            Some(ProcCounters {
                pid: 2,
                cpu: Some(0),
                involuntary_switches: Some(0),
                run_ns: Some(0),
                wait_ns: Some(ctrl_wait),
            }),
            None,
            None,
        ],
    };
    let samples = [
        at(0, 0, 0),
        at(1, 20 * MS, 20 * MS),
        at(2, 25 * MS, 40 * MS),
    ];
    let ivals = intervals(&samples);
    assert!(!ivals[0].causes.any(), "{:?}", ivals[0]);
    assert!(ivals[1].causes.foreign_wait, "{:?}", ivals[1]);
    let n = analyse(&samples, None, 0).unwrap();
    assert_eq!(n.roles.controller.runqueue_wait_ns, Some(40 * MS));
    assert_eq!(n.roles.controller.foreign_wait_ns, Some(15 * MS));
    assert_eq!(n.intervals.foreign_wait, 1);
}

#[test]
fn a_process_cpu_time_is_every_threads_its_wait_the_main_threads() {
    let root = TempTree::new("threads");
    fake_proc(&root, [0, 0], [10, 10], &[(13, 1, 2, 300)]);
    let fs = ProcFs::new(&root.path().join("proc"), 100);
    // Without task/: the main thread's schedstat (run 1300).
    assert_eq!(fs.process(13).unwrap().run_ns, Some(1300));
    // The monitor's main thread and its sampler thread.
    root.write("proc/13/task/13/schedstat", "1300 300 5\n");
    root.write("proc/13/task/14/schedstat", "700 9000 5\n");
    let p = fs.process(13).unwrap();
    assert_eq!((p.run_ns, p.wait_ns), (Some(2000), Some(300)));
    // A thread's garbage: unknown, not a smaller sum; then the main thread's alone.
    root.write("proc/13/task/14/schedstat", "x\n");
    assert_eq!(fs.process(13).unwrap().run_ns, Some(1300));
}
