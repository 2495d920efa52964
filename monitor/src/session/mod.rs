//! A monitor's recording session, the `monitor` binary's whole body: it drains the State,
//! Torque and Estimate queues on a timer (it never wakes per sample, so it never slows the
//! loop), appends every sample to the run log `run.log` ([`crate::capture`]: raw records in a
//! memory-mapped file, no text), keeps the live bookkeeping ([`Recorder`]: the status line, the
//! torque bounds, the fault detector), publishes its progress (lockstep flow control) and, at
//! the end of the run or on SIGINT/SIGTERM, runs `adrc-log export` on the run directory, which
//! writes `ticks.csv`, `timing.csv`, the histograms, `summary.json` and the figures from the
//! log.
//!
//! It also watches the other processes ([`crate::faults`]): after every drain it checks the
//! plant's silence against CLOCK_MONOTONIC, every [`decide::LIVENESS_INTERVAL`] it reads which
//! iceoryx2 nodes are alive, and it prints one line on stderr at each loss and recovery. And
//! the machine ([`crate::noise`]): a sampler thread beside the drain loop records what the host
//! did to the run into `noise-samples.csv`; the status line takes its part from it.
//!
//! A session started on a run directory that already holds a run log continues it: the
//! publishers' history gives it the samples it missed, of which it appends those the log does
//! not have, and it takes over its predecessor's fault record ([`crate::handover`],
//! `monitor-state.json`, rewritten at each event and every status interval; [`resume`]).
//!
//! This module does the I/O (iceoryx2, the run log, the files, the clocks, the sleeping); what
//! it does when is decided by [`decide`] and [`resume`], which touch none of it and are
//! unit-tested on their own.

pub mod decide;
pub mod resume;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use adrc_common::config::{Config, RuntimeConfig};
use adrc_common::sample::{Estimate, State, Torque};
use adrc_ipc::channel::{Inbox, Outbox};
use adrc_ipc::clock::monotonic_ns;
use adrc_ipc::service::{liveness, Liveness, Progress, Stream};
use adrc_ipc::shell::warn_all;
use adrc_ipc::{sched, LoopNode, Role};
use adrc_runlog::RunLogError;
use anyhow::{Context, Result};

use crate::capture::{Capture, Resumed, RUN_LOG_FILE};
use crate::handover::{Handover, HandoverWriter};
use crate::noise::sampler::NoiseSampler;
use crate::output;
use crate::recorder::{Drain, Recorder};
use crate::status::{alive_names, status_line};
use decide::{
    handover_interval, Cadence, EndOfRunGrace, Every, Exported, Finale, Pause, ProgressGate,
    StatusClock, HISTORY_WAIT, LIVENESS_INTERVAL,
};
use resume::PendingGap;

/// The most of the run log's preallocation faulted in before the recording (a paper run needs
/// 6.2 MB; a longer one faults in the rest as it goes).
const PREFAULT_BYTES: u64 = 256 << 20;
/// How often the run log is written to the disk (`fdatasync`, off the hot path).
const SYNC_INTERVAL: Duration = Duration::from_secs(1);

/// What a session is told on the command line besides the config.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Options {
    /// Run identity (iceoryx2 prefix): the session sees only this run's samples.
    pub prefix: String,
    /// Run directory to record into (a run log there is continued).
    pub out: PathBuf,
    /// Have `adrc-log export` skip the figures.
    pub no_figures: bool,
    /// Leave the run log unexported at the end.
    pub no_export: bool,
    /// Have `adrc-log export` write `run.mcap` too.
    pub mcap: bool,
}

/// Why the recording stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ended {
    /// The END_OF_RUN tick's row was decided: the plant ended the run.
    EndOfRun,
    /// SIGINT/SIGTERM (the launcher stopping the run, or a user).
    Stopped,
}

/// How a session that succeeded ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Outcome {
    /// Why the recording stopped.
    pub ended: Ended,
    /// Bytes of the run log in use at the end.
    pub log_bytes: u64,
    /// What became of the log.
    pub finale: Finale,
}

/// Records a run into `options.out` until its end or SIGINT/SIGTERM, then finalises it (the
/// fault record, the log on the disk, the export). Fails before the recording when the
/// directory, the log or the node cannot be had (a second monitor of the same run is refused);
/// a failure during it (receiving, appending, publishing progress) still finalises what was
/// recorded, then is returned.
pub fn run_session(config: &Config, options: &Options) -> Result<Outcome> {
    let mut session = Session::open(config, options)?;
    let stop = session.wait_for_histories()?;
    let ended = session.record(stop);
    session.finish(ended)
}

/// The open recording: the ports, the log, the bookkeeping and the loop's decisions. Fields
/// drop in declaration order: the ports before the log, the node last.
struct Session<'a> {
    progress: Outbox<Progress>,
    states: Inbox<State>,
    torques: Inbox<Torque>,
    estimates: Inbox<Estimate>,
    capture: Capture,
    node: LoopNode,
    options: &'a Options,
    rt: &'a RuntimeConfig,
    resumed: Option<Resumed>,
    rec: Recorder,
    batch: Drain,
    handover: HandoverWriter,
    alive: Result<Liveness, String>,
    /// The noise record's sampler (None: it could not start; the run goes on without).
    noise: Option<NoiseSampler>,
    /// Its last status part (kept when the sampler holds it at the moment of a status line).
    noise_status: String,
}

impl<'a> Session<'a> {
    fn open(config: &'a Config, options: &'a Options) -> Result<Session<'a>> {
        let (rt, out) = (&config.runtime, &options.out);
        // The node first: a second monitor of the same run is refused before it touches any
        // file.
        let node = LoopNode::new(&options.prefix, Role::Monitor, config)?;
        std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
        output::write_config(out, config).context("writing config.toml")?;
        warn_all("monitor", &sched::apply(&rt.monitor));
        warn_all("monitor", &sched::enter_loop(&rt.monitor));
        // Started before the log's pages are faulted in and the loop starts, so the record
        // covers the whole run; a thread of its own at nice 19, never the drain loop's work,
        // and after the pinning, so that it shares the monitor's CPU rather than the loop's.
        let noise = NoiseSampler::for_run(out)
            .map_err(|e| {
                eprintln!("monitor: warning: no noise record ({e}); the run goes on without");
            })
            .ok();
        let (capture, resumed) = Capture::open(out, config, monotonic_ns())
            .with_context(|| format!("cannot record into {}", out.join(RUN_LOG_FILE).display()))?;
        // Zeroing the log's pages now rather than at the first write to each keeps it off the
        // hot path; it holds the CPU for tens of ms, so it must come before the monitor
        // subscribes (the plant starts tick 0 only once the monitor has), never beside a
        // running loop: a continuing monitor faults its pages in as it writes them.
        if resumed.is_none() {
            if let Err(e) = capture.prefault(PREFAULT_BYTES) {
                eprintln!("monitor: warning: {e}; the run log's pages are faulted in as it grows");
            }
        }
        capture
            .sync_every(SYNC_INTERVAL)
            .context("starting the run log's sync thread")?;
        // Subscribed in reverse order of the loop, so that every State received has its Torque
        // received too, and every Torque the Estimate it used (a monitor joining a running
        // loop). Each with the publishers' history: a monitor continuing a run gets what it
        // missed.
        let estimates = node.catch_up_inbox::<Estimate>(Stream::Estimate)?;
        let torques = node.catch_up_inbox::<Torque>(Stream::Torque)?;
        let states = node.catch_up_inbox::<State>(Stream::State)?;
        let progress = node.outbox::<Progress>(Stream::Progress, false)?;

        let mut rec = Recorder::new(config);
        if let Some(r) = &resumed {
            let lines =
                resume::continue_run(&mut rec, r, Handover::read(out), out, &capture.path());
            for line in lines {
                eprintln!("monitor: {line}");
            }
        }
        Ok(Session {
            progress,
            states,
            torques,
            estimates,
            capture,
            node,
            options,
            rt,
            resumed,
            rec,
            batch: Drain::default(),
            handover: HandoverWriter::default(),
            alive: Err("not read yet".to_string()),
            noise,
            noise_status: String::new(),
        })
    }

    /// A continuing monitor's start: each publisher hands over its history when it next
    /// publishes, the plant's States first, the controller's Torques a moment later. A first
    /// drain in between would hold thousands of States and none of their Torques, and write
    /// those ticks without one; so it starts once all three histories are in, or after
    /// [`HISTORY_WAIT`] (a stream that is silent). Returns whether a stop was requested
    /// meanwhile.
    fn wait_for_histories(&self) -> Result<bool> {
        if self.resumed.is_none() {
            return Ok(false);
        }
        let since = Instant::now();
        while since.elapsed() < HISTORY_WAIT {
            if self.node.termination_requested() {
                return Ok(true);
            }
            let all = self.states.has_samples()?
                && self.torques.has_samples()?
                && self.estimates.has_samples()?;
            if all {
                break;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        Ok(false)
    }

    /// The drain loop, until the END_OF_RUN row is decided, a stop is requested (or was,
    /// `stop`) or receiving, appending or publishing fails.
    fn record(&mut self, stop: bool) -> Result<Ended> {
        let rt = self.rt;
        let cadence = Cadence::new(rt);
        let start = Instant::now();
        let mut status = StatusClock::new(rt, start, self.rec.rows());
        let mut handover_due = Every::after(start, handover_interval(rt));
        let mut liveness_due = Every::at_once(LIVENESS_INTERVAL);
        let mut grace = EndOfRunGrace::default();
        let mut progress = ProgressGate::default();
        let mut gap = PendingGap::new(self.resumed);
        // Written now, so that a monitor killed before its first event still leaves its gap
        // (and whatever it took over) to the next one.
        self.write_handover();
        loop {
            if stop || self.node.termination_requested() {
                eprintln!("monitor: stopping on request");
                return Ok(Ended::Stopped);
            }
            let full = self.drain(cadence, monotonic_ns())?;
            if let Some(line) = gap.on_drain(self.batch.states.first(), rt.monitor_buffer_ticks) {
                eprintln!("monitor: {line}");
            }
            let rec = &mut self.rec;
            rec.on_drain(&mut self.batch);
            rec.faults_mut().check_silence(monotonic_ns());
            if liveness_due.due(Instant::now()) {
                self.alive = liveness(self.node.prefix()).map_err(|e| e.to_string());
                if let Ok(l) = self.alive {
                    rec.faults_mut().on_liveness(l, monotonic_ns());
                }
            }
            // The rows themselves are the export's (from the log); live, only what they feed.
            rec.poll_discarding();
            if grace.expired(rec.end_of_run_pending(), Instant::now()) {
                rec.finish();
            }
            let events = rec.take_fault_events();
            for event in &events {
                eprintln!("monitor: {event}");
            }
            // Progress is the last row decided (see ProgressGate).
            if let Some(p) = progress.next(rec.last_written()) {
                self.progress
                    .send(&p)
                    .map_err(|e| anyhow::Error::new(e).context("publishing progress"))?;
                progress.sent(p);
            }
            if rec.end_of_run_written() {
                return Ok(Ended::EndOfRun);
            }
            // The fault record must not lag the log, which has every sample at once: written
            // at each event, and every status interval for the counts.
            if handover_due.due_or(!events.is_empty(), Instant::now()) {
                self.write_handover();
            }
            if let Some(rate) = status.due(Instant::now(), self.rec.rows()) {
                self.take_noise_status();
                let line = status_line(
                    &self.rec,
                    rate,
                    &alive_names(&self.alive),
                    &self.noise_status,
                );
                eprintln!("monitor: {line}");
            }
            match cadence.pause(full) {
                Pause::Yield => sched::yield_now(),
                Pause::Sleep(d) => std::thread::sleep(d),
            }
        }
    }

    /// One drain, State, then Torque, then Estimate, so that what a row needs is in hand when
    /// it is decided. Each sample goes into the run log as it is taken from its queue (the
    /// first append error is kept for after the drain: a queue's callback cannot fail); the
    /// live bookkeeping works on the new ones, left in `batch`. Returns whether the States
    /// filled the cadence's chunk.
    fn drain(&mut self, cadence: Cadence, now_ns: u64) -> Result<bool> {
        let Session {
            states,
            torques,
            estimates,
            capture,
            batch,
            ..
        } = self;
        let mut append_error = None;
        let received = (|| -> Result<usize> {
            let n = states.drain_up_to(cadence.states, |s| {
                keep(
                    capture.state(&s, now_ns),
                    s,
                    &mut batch.states,
                    &mut append_error,
                );
            })?;
            torques.drain(|t| {
                keep(
                    capture.torque(&t, now_ns),
                    t,
                    &mut batch.torques,
                    &mut append_error,
                );
            })?;
            estimates.drain(|e| {
                keep(
                    capture.estimate(&e, now_ns),
                    e,
                    &mut batch.estimates,
                    &mut append_error,
                );
            })?;
            capture.end_drain(now_ns)?;
            Ok(n)
        })();
        let n = received.context("receiving samples")?;
        if let Some(e) = append_error {
            return Err(anyhow::Error::new(e).context("appending to the run log"));
        }
        Ok(cadence.full(n))
    }

    /// Finalises whatever happened: the fault record, then the log on the disk, then the
    /// files. A failure to sync or export is returned first (the run's files are what is
    /// missing); otherwise the recording's own result.
    fn finish(self, ended: Result<Ended>) -> Result<Outcome> {
        let Session {
            progress,
            states,
            torques,
            estimates,
            mut capture,
            node,
            options,
            mut rec,
            mut handover,
            noise,
            ..
        } = self;
        let out = &options.out;
        // Its last sample now, and the file complete before the export reads it.
        if let Some(n) = noise {
            n.stop();
        }
        rec.finish();
        for event in rec.take_fault_events() {
            eprintln!("monitor: {event}");
        }
        write_handover(&mut handover, out, &rec);
        let log_bytes = capture.used_bytes();
        capture
            .sync()
            .with_context(|| format!("writing {} to the disk", capture.path().display()))?;
        // Closed before the export reads it.
        drop(capture);
        let finale = Finale::new(rec.states_received(), options.no_export);
        match finale {
            Finale::NothingRecorded => eprintln!(
                "monitor: warning: no State received on prefix {:?}; nothing to export",
                node.prefix()
            ),
            Finale::Unexported => eprintln!(
                "monitor: recorded {log_bytes} bytes; not exported (--no-export): run `adrc-log \
                 export {}`",
                out.display()
            ),
            Finale::Export => {
                eprintln!("monitor: recorded {log_bytes} bytes; exporting");
                export(out, options.no_figures, options.mcap)?;
            }
        }
        drop((states, torques, estimates, progress));
        drop(node);
        ended.map(|ended| Outcome {
            ended,
            log_bytes,
            finale,
        })
    }

    fn write_handover(&mut self) {
        write_handover(&mut self.handover, &self.options.out, &self.rec);
    }

    /// The noise sampler's status part and first warning, without waiting for it.
    fn take_noise_status(&mut self) {
        let Some(n) = &self.noise else { return };
        if let Some(w) = n.take_warning() {
            eprintln!("monitor: warning: noise record: {w}");
        }
        if let Some(s) = n.status() {
            self.noise_status = s;
        }
    }
}

/// A sample the run log took (`appended`): kept in `batch` when it was new to the log (a
/// continuing monitor's history repeats what the log has); the first append error is kept in
/// `error`.
fn keep<T>(
    appended: Result<bool, RunLogError>,
    sample: T,
    batch: &mut Vec<T>,
    error: &mut Option<RunLogError>,
) {
    if appended.unwrap_or_else(|e| {
        error.get_or_insert(e);
        false
    }) {
        batch.push(sample);
    }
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
fn export(out: &Path, no_figures: bool, mcap: bool) -> Result<()> {
    let exe = std::env::current_exe().context("finding the monitor's own executable")?;
    let tool = exe.with_file_name("adrc-log");
    let mut cmd = std::process::Command::new(&tool);
    cmd.arg("export");
    if no_figures {
        cmd.arg("--no-figures");
    }
    if mcap {
        cmd.arg("--mcap");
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
    match Exported::from_status(status) {
        Exported::Clean => Ok(()),
        Exported::Damaged => {
            eprintln!("monitor: warning: the run log was damaged; its valid records were exported");
            Ok(())
        }
        Exported::Failed => anyhow::bail!(
            "`{} export {}` failed ({status}); the run log is kept",
            tool.display(),
            out.display()
        ),
    }
}
