//! `monitor`: records a multi-process run. It drains the State, Torque and Estimate queues on a
//! timer (it never wakes per sample, so it never slows the loop), joins them with
//! [`adrc_monitor::live::Recorder`], appends `ticks.csv` and `timing.csv` as it goes, publishes
//! its progress (lockstep flow control) and, at the end of the run or on SIGINT/SIGTERM, writes
//! `summary.json`, the latency histograms and the figures.
//!
//! It also watches the other processes ([`adrc_monitor::faults`]): after every drain it checks
//! the plant's silence against CLOCK_MONOTONIC, every [`LIVENESS_INTERVAL`] it reads which
//! iceoryx2 nodes are alive, and it prints one line on stderr at each loss and recovery.
//!
//! A monitor started on a run directory that already holds logs continues them: it reads the
//! rows back into its summary and takes over its predecessor's fault record
//! ([`adrc_monitor::handover`], `monitor-state.json`, which every monitor rewrites after each
//! flush of the logs).

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use adrc_common::sample::{Estimate, State, Torque};
use adrc_ipc::clock::monotonic_ns;
use adrc_ipc::service::{liveness, Liveness, Progress, Stream};
use adrc_ipc::shell::{exit_code, warn_all, CommonArgs};
use adrc_ipc::{sched, LoopNode, Role};
use adrc_monitor::handover::{Handover, STATE_FILE};
use adrc_monitor::live::{
    last_row, replay_run_logs, report, status_line, Drain, EarlierLogs, Recorder, RunLogs,
};
use adrc_monitor::output::{self, TICKS_FILE};
use anyhow::{Context, Result};
use clap::Parser;

/// Polls the END_OF_RUN State's row may wait for its Torque before it is written without one.
const END_OF_RUN_GRACE_POLLS: u32 = 50;
/// Longest time rows stay in the write buffers (a SIGKILL loses at most this much).
const MAX_FLUSH_INTERVAL_S: f64 = 0.25;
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
    let depth = rt.monitor_buffer_ticks as usize;
    // Subscribed in reverse order of the loop, so that every State received has its Torque
    // received too, and every Torque the Estimate it used (a monitor joining a running loop).
    let estimates = node.inbox::<Estimate>(Stream::Estimate, depth, false)?;
    let torques = node.inbox::<Torque>(Stream::Torque, depth, false)?;
    let states = node.inbox::<State>(Stream::State, depth, false)?;
    let progress = node.outbox::<Progress>(Stream::Progress, false)?;

    let (mut logs, resumed) =
        RunLogs::open(out).with_context(|| format!("cannot open the logs in {}", out.display()))?;
    let mut rec = Recorder::new(&config);
    // A restarted monitor reads its predecessor's rows back into the summary, in the background:
    // a long run's file takes seconds, longer than the queues hold the live samples.
    let mut earlier: Option<std::thread::JoinHandle<Result<(Recorder, u64, Duration)>>> = None;
    if resumed {
        let lens = EarlierLogs::measure(out)
            .with_context(|| format!("cannot read the logs in {}", out.display()))?;
        let ticks = out.join(TICKS_FILE);
        let last = last_row(&ticks).with_context(|| format!("cannot read {}", ticks.display()))?;
        // Before anything else reaches the fault detector: the episodes come first.
        match Handover::read(out) {
            Ok(Some(h)) => rec.take_over(&h, last),
            Ok(None) => eprintln!(
                "monitor: warning: no {STATE_FILE} in {}: the earlier monitor's fault episodes \
                 and own rejections are not in this summary",
                out.display()
            ),
            // History is worth less than recording on: say so, and record.
            Err(e) => eprintln!(
                "monitor: warning: {e}; the earlier monitor's fault episodes and own \
                 rejections are not in this summary"
            ),
        }
        // It was gone from the file's last tick on.
        if let Some((tick, t_s)) = last {
            rec.resume_after(tick);
            rec.faults_mut().monitor_restarted(tick, t_s);
        }
        eprintln!(
            "monitor: warning: continuing the logs already in {}; reading the earlier rows \
             back into the summary",
            out.display()
        );
        let (dir, cfg) = (out.clone(), config.clone());
        earlier = Some(std::thread::spawn(move || {
            if let Some(w) = sched::background_thread() {
                eprintln!("monitor: warning: {w}");
            }
            let started = Instant::now();
            let mut e = Recorder::new(&cfg);
            let n = replay_run_logs(&dir, lens, &mut e)
                .with_context(|| format!("cannot read the logs in {}", dir.display()))?;
            Ok((e, n, started.elapsed()))
        }));
    }
    let poll = Duration::from_millis(rt.monitor_poll_ms);
    let status_every = Duration::from_secs_f64(rt.status_interval_s);
    let flush_every = Duration::from_secs_f64(rt.status_interval_s.min(MAX_FLUSH_INTERVAL_S));
    let (mut last_status, mut last_flush) = (Instant::now(), Instant::now());
    let mut last_liveness: Option<Instant> = None;
    let mut alive = Err("not read yet".to_string());
    // Rows read back from an earlier monitor are not part of this one's rate.
    let mut rows_at_status = rec.rows();
    let mut grace = 0;
    let mut batch = Drain::default();
    // Written now, so that a monitor killed before its first flush still leaves its gap (and
    // whatever it took over) to the next one.
    let mut handover = HandoverFile::default();
    handover.write_if_changed(out, &rec);
    let outcome = loop {
        if node.termination_requested() {
            eprintln!("monitor: stopping on request");
            break Ok(());
        }
        // State, then Torque, then Estimate: what a row needs is in hand when it is decided.
        let drained = (|| -> Result<(), adrc_ipc::IpcError> {
            states.drain(|s| batch.states.push(s))?;
            torques.drain(|t| batch.torques.push(t))?;
            estimates.drain(|e| batch.estimates.push(e))?;
            Ok(())
        })();
        if let Err(e) = drained {
            break Err(anyhow::Error::new(e).context("receiving samples"));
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
        if earlier
            .as_ref()
            .is_some_and(std::thread::JoinHandle::is_finished)
        {
            if let Err(e) = merge_earlier(&mut rec, earlier.take()) {
                break Err(e);
            }
        }
        let mut rows = rec.poll();
        if rec.end_of_run_pending() {
            grace += 1;
            if grace > END_OF_RUN_GRACE_POLLS {
                rows.extend(rec.finish());
            }
        }
        let events = rec.take_fault_events();
        for event in &events {
            eprintln!("monitor: {event}");
        }
        if let Err(e) = logs.write(&rows) {
            break Err(anyhow::Error::new(e).context("writing ticks.csv/timing.csv"));
        }
        if let Some((epoch, tick)) = rec.last_written() {
            if let Err(e) = progress.send(&Progress { epoch, tick }) {
                break Err(anyhow::Error::new(e).context("publishing progress"));
            }
        }
        if rec.end_of_run_written() {
            break Ok(());
        }
        let flush = last_flush.elapsed() >= flush_every;
        if flush {
            last_flush = Instant::now();
            if let Err(e) = logs.flush() {
                break Err(anyhow::Error::new(e).context("writing ticks.csv/timing.csv"));
            }
        }
        // The rows reach the file every few ticks (whenever the write buffer fills); the fault
        // record must not lag them by a flush interval, so it is written at each event too.
        if flush || !events.is_empty() {
            handover.write_if_changed(out, &rec);
        }
        if last_status.elapsed() >= status_every {
            let dt = last_status.elapsed().as_secs_f64();
            last_status = Instant::now();
            let rate = (rec.rows() - rows_at_status) as f64 / dt;
            rows_at_status = rec.rows();
            eprintln!("monitor: {}", status_line(&rec, rate, &alive_names(&alive)));
        }
        std::thread::sleep(poll);
    };

    let outcome = outcome.and(merge_earlier(&mut rec, earlier.take()));
    // Finalise whatever happened: every row the monitor holds is written.
    logs.write(&rec.finish())
        .and_then(|()| logs.flush())
        .context("writing ticks.csv/timing.csv")?;
    for event in rec.take_fault_events() {
        eprintln!("monitor: {event}");
    }
    drop(logs);
    handover.write_if_changed(out, &rec);
    let summary = rec.summary();
    output::write_summary(out, &summary).context("writing summary.json")?;
    rec.histograms()
        .write_files(out)
        .context("writing the latency histograms")?;
    if rec.states_received() == 0 {
        eprintln!(
            "monitor: warning: no State received on prefix {:?}; wrote an empty run",
            node.prefix()
        );
    }
    print!("{}", report(&summary));
    println!("  wrote {}", out.display());
    if !args.no_figures && summary.ticks > 0 {
        match adrc_figures::load_run(out).and_then(|run| adrc_figures::render_run(&run, out)) {
            Ok(files) => println!("  {} figures", files.len()),
            Err(e) => eprintln!("monitor: warning: no figures: {e}"),
        }
    }
    drop((states, torques, estimates, progress));
    drop(node);
    outcome
}

/// Waits for the read-back of an earlier monitor's rows (if any) and merges it into `rec`.
fn merge_earlier(
    rec: &mut Recorder,
    earlier: Option<std::thread::JoinHandle<Result<(Recorder, u64, Duration)>>>,
) -> Result<()> {
    let Some(handle) = earlier else {
        return Ok(());
    };
    let (e, n, took) = handle
        .join()
        .map_err(|_| anyhow::anyhow!("reading the earlier rows back panicked"))??;
    rec.merge_earlier(&e);
    eprintln!(
        "monitor: read {n} earlier rows back into the summary in {:.1} ms",
        took.as_secs_f64() * 1e3
    );
    Ok(())
}

/// `monitor-state.json`, rewritten only when what it says changed (fault events, restarts and
/// the monitor's own rejections: rare). A failure to write it is reported, once per kind, and
/// recording goes on: the record is history, the rows are the run.
#[derive(Default)]
struct HandoverFile {
    written: Option<String>,
    last_error: Option<String>,
}

impl HandoverFile {
    fn write_if_changed(&mut self, out: &Path, rec: &Recorder) {
        let json = rec.handover().to_json();
        if self.written.as_deref() == Some(json.as_str()) {
            return;
        }
        match Handover::write_json(out, &json) {
            Ok(()) => {
                self.written = Some(json);
                self.last_error = None;
            }
            Err(e) => {
                let e = e.to_string();
                if self.last_error.as_deref() != Some(e.as_str()) {
                    eprintln!(
                        "monitor: warning: cannot write {STATE_FILE} in {} ({e}); a monitor \
                         continuing this run will miss the fault record since the last write",
                        out.display()
                    );
                }
                self.last_error = Some(e);
            }
        }
    }
}

/// The live processes of the last liveness reading, for the status line.
fn alive_names(alive: &Result<Liveness, String>) -> String {
    match alive {
        Ok(l) => {
            let up = [
                ("plant", l.plant),
                ("controller", l.controller),
                ("observer", l.observer),
            ];
            let names: Vec<&str> = up.iter().filter(|u| u.1).map(|u| u.0).collect();
            if names.is_empty() {
                "none".to_string()
            } else {
                names.join(" ")
            }
        }
        Err(e) => format!("? ({e})"),
    }
}

// ---------------------------------------------------------------------------------------------
// Command line.

/// The monitor process: subscribes to every sample of a run, writes ticks.csv, timing.csv,
/// the latency histograms (HdrHistogram text, µs), summary.json and the figures into a run
/// directory, and prints a status line every `runtime.status_interval_s`.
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
}
