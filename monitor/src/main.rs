//! `monitor`: records a multi-process run. It drains the State, Torque and Estimate queues on a
//! timer (it never wakes per sample, so it never slows the loop), appends every sample to the
//! run log `run.log` ([`adrc_monitor::capture`]: raw records in a memory-mapped file, no text),
//! keeps the live bookkeeping ([`adrc_monitor::recorder::Recorder`]: the status line, the torque
//! bounds, the fault detector), publishes its progress (lockstep flow control) and, at the end
//! of the run or on SIGINT/SIGTERM, runs `adrc-log export` on the run directory, which writes
//! `ticks.csv`, `timing.csv`, the histograms, `summary.json` and the figures from the log.
//!
//! It also watches the other processes ([`adrc_monitor::faults`]): after every drain it checks
//! the plant's silence against CLOCK_MONOTONIC, every [`LIVENESS_INTERVAL`] it reads which
//! iceoryx2 nodes are alive, and it prints one line on stderr at each loss and recovery.
//!
//! A monitor started on a run directory that already holds a run log continues it: the
//! publishers' history gives it the samples it missed, of which it appends those the log does
//! not have, and it takes over its predecessor's fault record ([`adrc_monitor::handover`],
//! `monitor-state.json`, rewritten at each event and every status interval).

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use adrc_common::sample::{Estimate, State, Torque};
use adrc_ipc::clock::monotonic_ns;
use adrc_ipc::service::{liveness, Progress, Stream};
use adrc_ipc::shell::{exit_code, warn_all, CommonArgs};
use adrc_ipc::{sched, LoopNode, Role};
use adrc_monitor::capture::{Capture, RUN_LOG_FILE};
use adrc_monitor::handover::{Handover, HandoverWriter, STATE_FILE};
use adrc_monitor::output;
use adrc_monitor::recorder::{Drain, Recorder};
use adrc_monitor::status::{alive_names, status_line};
use anyhow::{Context, Result};
use clap::Parser;

/// How long the END_OF_RUN State's row may wait for its Torque before it is written without
/// one (time, not polls: a lockstep monitor polls every few microseconds).
const END_OF_RUN_GRACE: Duration = Duration::from_millis(100);
/// Longest time the fault counts in `monitor-state.json` lag the live ones.
const MAX_HANDOVER_INTERVAL_S: f64 = 0.25;
/// Lockstep: the most States one drain takes before the monitor yields its CPU (~20 µs of
/// work), and the pause once it has caught up.
const LOCKSTEP_CHUNK_TICKS: usize = 16;
const LOCKSTEP_POLL: Duration = Duration::from_micros(200);
/// Torques and Estimates a drain may take beyond its States: a Torque is published after its
/// State, so a chunk of States must not leave behind the Torques it needs.
const CHUNK_SLACK: usize = 8;
/// The most of the run log's preallocation faulted in before the recording (a paper run needs
/// 5.7 MB; a longer one faults in the rest as it goes).
const PREFAULT_BYTES: u64 = 256 << 20;
/// How long a continuing monitor waits for the publishers' histories before its first drain.
const HISTORY_WAIT: Duration = Duration::from_millis(250);
/// How often the run log is written to the disk (`fdatasync`, off the hot path).
const SYNC_INTERVAL: Duration = Duration::from_secs(1);
/// How often the nodes' liveness is read (it costs ~0.2 ms).
const LIVENESS_INTERVAL: Duration = Duration::from_millis(100);

fn main() -> ExitCode {
    exit_code("monitor", run(&Args::parse()))
}

fn run(args: &Args) -> Result<()> {
    let Some(config) = args.common.config_to_run("monitor")? else {
        return Ok(());
    };
    let rt = &config.runtime;
    let out = &args.out;
    // The node first: a second monitor of the same run is refused before it touches any file.
    let node = LoopNode::new(&args.common.prefix, Role::Monitor, &config)?;
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    output::write_config(out, &config).context("writing config.toml")?;
    warn_all("monitor", &sched::apply(&rt.monitor));
    let (mut capture, resumed) = Capture::open(out, &config, monotonic_ns())
        .with_context(|| format!("cannot record into {}", out.join(RUN_LOG_FILE).display()))?;
    // Zeroing the log's pages now rather than at the first write to each keeps it off the hot
    // path; it holds the CPU for tens of ms, so it must come before the monitor subscribes
    // (the plant starts tick 0 only once the monitor has), never beside a running loop: a
    // continuing monitor faults its pages in as it writes them.
    if resumed.is_none() {
        if let Err(e) = capture.prefault(PREFAULT_BYTES) {
            eprintln!("monitor: warning: {e}; the run log's pages are faulted in as it grows");
        }
    }
    capture
        .sync_every(SYNC_INTERVAL)
        .context("starting the run log's sync thread")?;
    // Subscribed in reverse order of the loop, so that every State received has its Torque
    // received too, and every Torque the Estimate it used (a monitor joining a running loop).
    // Each with the publishers' history: a monitor continuing a run gets what it missed.
    let estimates = node.catch_up_inbox::<Estimate>(Stream::Estimate)?;
    let torques = node.catch_up_inbox::<Torque>(Stream::Torque)?;
    let states = node.catch_up_inbox::<State>(Stream::State)?;
    let progress = node.outbox::<Progress>(Stream::Progress, false)?;

    let mut rec = Recorder::new(&config);
    if let Some(r) = &resumed {
        let last = r.last_state.map(|(_, tick, t_s)| (tick, t_s));
        // Before anything else reaches the fault detector: the episodes come first.
        match Handover::read(out) {
            Ok(Some(h)) => rec.take_over(&h, last),
            Ok(None) => eprintln!(
                "monitor: warning: no {STATE_FILE} in {}: the earlier monitor's fault episodes \
                 are not in this summary",
                out.display()
            ),
            // History is worth less than recording on: say so, and record.
            Err(e) => eprintln!(
                "monitor: warning: {e}; the earlier monitor's fault episodes are not in this \
                 summary"
            ),
        }
        // It was gone from the log's last tick on.
        if let Some((tick, t_s)) = last {
            rec.resume_after(tick);
            rec.faults_mut().monitor_restarted(tick, t_s);
        }
        let torn = match r.end {
            adrc_runlog::End::TornTail { offset, .. } => {
                format!(" (its last record, at byte {offset}, was torn: overwritten)")
            }
            _ => String::new(),
        };
        eprintln!(
            "monitor: continuing {} after {} records{torn}, last State {}; the samples it \
             already has are dropped from the publishers' history",
            capture.path().display(),
            r.records,
            r.last_state.map_or("none".to_string(), |(e, k, _)| format!(
                "epoch {e} tick {k}"
            )),
        );
    }
    let mut stop_requested = false;
    if resumed.is_some() {
        // Each publisher hands over its history when it next publishes: the plant's States
        // first, the controller's Torques a moment later. A first drain in between would hold
        // thousands of States and none of their Torques, and write those ticks without one;
        // so a continuing monitor starts once all three histories are in (or gives up waiting
        // for a stream that is silent).
        let since = Instant::now();
        while since.elapsed() < HISTORY_WAIT {
            if node.termination_requested() {
                stop_requested = true;
                break;
            }
            let all = states.has_samples()? && torques.has_samples()? && estimates.has_samples()?;
            if all {
                break;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }
    let lockstep = rt.mode == adrc_common::config::Mode::Lockstep;
    let (poll, chunk) = if lockstep {
        (LOCKSTEP_POLL, LOCKSTEP_CHUNK_TICKS)
    } else {
        (
            Duration::from_millis(rt.monitor_poll_ms),
            usize::MAX - CHUNK_SLACK,
        )
    };
    let status_every = Duration::from_secs_f64(rt.status_interval_s);
    let handover_every = Duration::from_secs_f64(rt.status_interval_s.min(MAX_HANDOVER_INTERVAL_S));
    let (mut last_status, mut last_handover) = (Instant::now(), Instant::now());
    let mut last_liveness: Option<Instant> = None;
    let mut alive = Err("not read yet".to_string());
    let mut rows_at_status = rec.rows();
    let mut end_of_run_seen: Option<Instant> = None;
    let mut batch = Drain::default();
    let mut append_error: Option<adrc_runlog::RunLogError> = None;
    let mut sent: Option<(u64, u64)> = None;
    let mut gap_reported = resumed.is_none();
    // Written now, so that a monitor killed before its first event still leaves its gap (and
    // whatever it took over) to the next one.
    let mut handover = HandoverWriter::default();
    write_handover(&mut handover, out, &rec);
    let outcome = loop {
        if stop_requested || node.termination_requested() {
            eprintln!("monitor: stopping on request");
            break Ok(());
        }
        // State, then Torque, then Estimate: what a row needs is in hand when it is decided.
        // Each sample goes into the run log as it is taken from its queue; the live
        // bookkeeping (status, bounds, faults) works on the same samples after the drain.
        let now_ns = monotonic_ns();
        let mut full = false;
        let drained = (|| -> Result<()> {
            full = states.drain_up_to(chunk, |s| {
                if capture.state(&s, now_ns).unwrap_or_else(|e| {
                    append_error.get_or_insert(e);
                    false
                }) {
                    batch.states.push(s);
                }
            })? == chunk;
            torques.drain_up_to(chunk + CHUNK_SLACK, |t| {
                if capture.torque(&t, now_ns).unwrap_or_else(|e| {
                    append_error.get_or_insert(e);
                    false
                }) {
                    batch.torques.push(t);
                }
            })?;
            estimates.drain_up_to(chunk + CHUNK_SLACK, |e| {
                if capture.estimate(&e, now_ns).unwrap_or_else(|err| {
                    append_error.get_or_insert(err);
                    false
                }) {
                    batch.estimates.push(e);
                }
            })?;
            capture.end_drain(now_ns)?;
            Ok(())
        })();
        if let Err(e) = drained {
            break Err(e.context("receiving samples"));
        }
        if let Some(e) = append_error.take() {
            break Err(anyhow::Error::new(e).context("appending to the run log"));
        }
        if !gap_reported {
            if let (Some(r), Some(s)) = (&resumed, batch.states.first()) {
                gap_reported = true;
                if let Some(line) = r.gap(s, rt.monitor_buffer_ticks) {
                    eprintln!("monitor: {line}");
                }
            }
        }
        rec.on_drain(&mut batch);
        rec.faults_mut().check_silence(monotonic_ns());
        if last_liveness.is_none_or(|t| t.elapsed() >= LIVENESS_INTERVAL) {
            last_liveness = Some(Instant::now());
            alive = liveness(node.prefix()).map_err(|e| e.to_string());
            if let Ok(l) = alive {
                rec.faults_mut().on_liveness(l, monotonic_ns());
            }
        }
        // The rows themselves are the export's (from the log); live, only what they feed.
        rec.poll_discarding();
        if rec.end_of_run_pending()
            && end_of_run_seen.get_or_insert_with(Instant::now).elapsed() > END_OF_RUN_GRACE
        {
            rec.finish();
        }
        let events = rec.take_fault_events();
        for event in &events {
            eprintln!("monitor: {event}");
        }
        // Progress is the last row decided: its samples are in the log, and it moves only on
        // samples the gates admitted (an injected State of a future epoch must not advance it).
        if let Some((epoch, tick)) = rec.last_written().filter(|&p| Some(p) != sent) {
            if let Err(e) = progress.send(&Progress { epoch, tick }) {
                break Err(anyhow::Error::new(e).context("publishing progress"));
            }
            sent = Some((epoch, tick));
        }
        if rec.end_of_run_written() {
            break Ok(());
        }
        // The fault record must not lag the log, which has every sample at once: written at
        // each event, and every status interval for the counts.
        if !events.is_empty() || last_handover.elapsed() >= handover_every {
            last_handover = Instant::now();
            write_handover(&mut handover, out, &rec);
        }
        if last_status.elapsed() >= status_every {
            let dt = last_status.elapsed().as_secs_f64();
            last_status = Instant::now();
            let rate = (rec.rows() - rows_at_status) as f64 / dt;
            rows_at_status = rec.rows();
            eprintln!("monitor: {}", status_line(&rec, rate, &alive_names(&alive)));
        }
        // A lockstep loop runs flat out: its States arrive faster than a timer could drain
        // them in one short go, and a long drain holds up the observer beside the monitor (the
        // CPU is not taken from a running task before its slice ends). So the monitor drains
        // at most `chunk` ticks at a time and yields between chunks, and polls again soon
        // when it has caught up; realtime drains everything on the timer.
        if full {
            sched::yield_now();
        } else {
            std::thread::sleep(poll);
        }
    };

    // Finalise whatever happened: the fault record, then the log on the disk, then the files.
    rec.finish();
    for event in rec.take_fault_events() {
        eprintln!("monitor: {event}");
    }
    write_handover(&mut handover, out, &rec);
    let log_bytes = capture.used_bytes();
    capture
        .sync()
        .with_context(|| format!("writing {} to the disk", capture.path().display()))?;
    drop(capture);
    if rec.states_received() == 0 {
        eprintln!(
            "monitor: warning: no State received on prefix {:?}; nothing to export",
            node.prefix()
        );
    } else if args.no_export {
        eprintln!(
            "monitor: recorded {log_bytes} bytes; not exported (--no-export): run `adrc-log \
             export {}`",
            out.display()
        );
    } else {
        eprintln!("monitor: recorded {log_bytes} bytes; exporting");
        export(out, args.no_figures)?;
    }
    drop((states, torques, estimates, progress));
    drop(node);
    outcome
}

/// Rewrites `monitor-state.json` if the fault record changed; a failure is reported (once per
/// kind) and recording goes on.
fn write_handover(w: &mut HandoverWriter, out: &Path, rec: &Recorder) {
    if let Some(warning) = w.write_if_changed(out, &rec.handover()) {
        eprintln!("monitor: warning: {warning}");
    }
}

/// Runs `adrc-log export` on the run directory (the binary beside this one): the run's
/// ticks.csv, timing.csv, histograms, summary.json and figures come from the log, in a
/// process of their own (the figures cost seconds of CPU and a renderer the monitor need not
/// link).
fn export(out: &Path, no_figures: bool) -> Result<()> {
    let exe = std::env::current_exe().context("finding the monitor's own executable")?;
    let tool = exe.with_file_name("adrc-log");
    let mut cmd = std::process::Command::new(&tool);
    cmd.arg("export");
    if no_figures {
        cmd.arg("--no-figures");
    }
    cmd.arg(out);
    let status = cmd.status().with_context(|| {
        format!(
            "cannot run {} (build it with cargo build --release -p adrc-log); the run log is \
             complete: export it with `adrc-log export {}`",
            tool.display(),
            out.display()
        )
    })?;
    // 1: the log was damaged and its valid part exported (adrc-log said what it dropped).
    if status.code() == Some(1) {
        eprintln!("monitor: warning: the run log was damaged; its valid records were exported");
        return Ok(());
    }
    anyhow::ensure!(
        status.success(),
        "`{} export {}` failed ({status}); the run log is kept",
        tool.display(),
        out.display()
    );
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Command line.

/// The monitor process: records every sample of a run into the run directory's run.log,
/// checks the torque bounds and the processes' liveness as the samples arrive, prints a
/// status line every `runtime.status_interval_s` and, at the end, has `adrc-log export` write
/// ticks.csv, timing.csv, the latency histograms, summary.json and the figures from the log.
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    #[command(flatten)]
    common: CommonArgs,
    /// Run directory to write (an existing ticks.csv/timing.csv there is continued).
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Skip drawing the figures.
    #[arg(long)]
    no_figures: bool,
    /// Leave the run log unexported at the end (a benchmark exports it after its measurement,
    /// with `adrc-log export DIR`).
    #[arg(long)]
    no_export: bool,
}
