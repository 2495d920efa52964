//! Injecting: publishing the bad samples at their ticks, pacing each on the readers' reports,
//! and the report line the tests read. The loop of the run, on top of the forgery, the watch and
//! (in lockstep) the hold.

use std::io::Write as _;
use std::time::{Duration, Instant};

use adrc_common::flags;
use adrc_ipc::channel::Outbox;
use adrc_ipc::clock::monotonic_ns;
use adrc_ipc::LoopNode;
use anyhow::{bail, Result};

use crate::cli::{Args, KindArg, StreamArg};
use crate::forge::{corrupt, Sample};
use crate::hold::{plant_pid, stop_at_rest};
use crate::watch::{Reader, Watch, POLL};

/// Lockstep: ticks after the resumption within which every reporting reader must have reported
/// the sample before the next one goes out anyway. Each reads it at its next input at the
/// latest (the plant: waiting for `Torque(j+1)`; the controller: on `State(j+1)`; the observer:
/// before `Torque(j+1)`) and reports it at its next output, so within 2 ticks; 20 is ten times
/// that.
pub(crate) const PACE_TICKS_LOCKSTEP: u64 = 20;
/// Realtime: the same bound, 0.2 s at 1 kHz: a reader that was not scheduled for that long
/// (this VM stalls processes for ms, not for tenths of seconds) may get the next sample before
/// it read this one.
pub(crate) const PACE_TICKS_REALTIME: u64 = 200;

/// The readers of a stream.
fn readers(stream: StreamArg) -> &'static [Reader] {
    match stream {
        StreamArg::State => &[Reader::Controller, Reader::Monitor],
        StreamArg::Torque => &[Reader::Plant, Reader::Observer, Reader::Monitor],
        StreamArg::Estimate => &[Reader::Controller, Reader::Monitor],
    }
}

/// Readers that have not yet reported the `injected` samples (over their counts `base` before
/// the first one).
fn unreported(watch: &Watch, stream: StreamArg, base: &[u64], injected: u64) -> Vec<String> {
    readers(stream)
        .iter()
        .zip(base)
        .filter_map(|(r, b)| {
            let n = watch.reported(*r)?;
            (n < b + injected)
                .then(|| format!("{} ({} of {injected})", r.name(), n.saturating_sub(*b)))
        })
        .collect()
}

pub(crate) fn inject<T: Sample>(
    node: &LoopNode,
    args: &Args,
    kind: KindArg,
    lockstep: bool,
    horizon: u64,
    watch: &mut Watch,
    out: &Outbox<T>,
) -> Result<()> {
    let stream = args.stream.name();
    let pace_ticks = if lockstep {
        PACE_TICKS_LOCKSTEP
    } else {
        PACE_TICKS_REALTIME
    };
    let started = Instant::now();
    let timeout = Duration::from_secs_f64(args.timeout_s);
    let mut plant: Option<i32> = None;
    let mut injected: u64 = 0;
    let mut of_kind = [0u64; 5];
    let mut at_ticks: Vec<u64> = Vec::new();
    let mut epoch = 0;
    let mut base: Vec<u64> = Vec::new();
    // The tick at which the last sample went out, while its reports are awaited.
    let mut awaiting: Option<u64> = None;
    let mut unconfirmed: Vec<String> = Vec::new();
    // Lockstep: stops that did not find the loop at rest (see `stop_at_rest`).
    let mut restops: u64 = 0;
    let mut next_due = args.start_tick;
    // Why the last due sample could not go out yet.
    let mut held_up: Option<&str> = None;
    let (mut min_reached, mut max_reached) = (usize::MAX, 0);
    // The injector's own subscriber of the target stream receives its samples too.
    let own = 1;
    loop {
        if node.termination_requested() {
            bail!("interrupted after {injected} of {} samples", args.count);
        }
        watch.poll()?;
        let Some((e, k)) = watch.now() else {
            if started.elapsed() > timeout {
                bail!(
                    "no State on {}/state within {} s: is the loop running on this prefix?",
                    args.prefix,
                    args.timeout_s
                );
            }
            std::thread::sleep(POLL);
            continue;
        };
        if let Some(at) = awaiting {
            let missing = unreported(watch, args.stream, &base, injected);
            if missing.is_empty() {
                awaiting = None;
            } else if k >= at + pace_ticks {
                unconfirmed.push(format!("#{injected}@{at}: {}", missing.join(", ")));
                awaiting = None;
            }
        }
        let end = watch
            .state
            .sample
            .is_some_and(|s| s.header.flags & flags::END_OF_RUN != 0);
        if injected == args.count && awaiting.is_none() {
            break;
        }
        if end {
            bail!(
                "the run ended (END_OF_RUN at tick {k}) after {injected} of {} samples{}",
                args.count,
                match awaiting {
                    Some(_) => format!(
                        "; the last one not reported by {}",
                        unreported(watch, args.stream, &base, injected).join(", ")
                    ),
                    None => String::new(),
                }
            );
        }
        if injected == args.count || awaiting.is_some() || k < next_due {
            std::thread::sleep(POLL);
            continue;
        }
        if k + 2 * pace_ticks > horizon {
            bail!(
                "tick {k} of {horizon}: too late for sample {} of {} (a longer horizon or a \
                 smaller --count/--every){}",
                injected + 1,
                args.count,
                held_up.map_or(String::new(), |w| format!("; held up by {w}"))
            );
        }
        let the_kind = kind.nth(injected);
        let nth = of_kind[the_kind as usize];

        // Lockstep: hold the plant until the sample is out.
        let stopped = if lockstep {
            let pid = match plant {
                Some(p) => p,
                None => *plant.insert(plant_pid(&args.prefix)?),
            };
            let (s, _, n) = stop_at_rest(pid, watch)?;
            restops += u64::from(n - 1);
            Some(s)
        } else {
            // Mid-tick: the loop has answered State(k); the sample lands between two ticks.
            let seen_ns = watch.state.sample.map_or(0, |s| s.header.publish_ns);
            let at = seen_ns + args.offset_us * 1000;
            let now = monotonic_ns();
            if at > now {
                std::thread::sleep(Duration::from_nanos(at - now));
            }
            watch.poll()?;
            None
        };
        let (now_epoch, j) = watch.now().unwrap_or((e, k));
        let Some(template) = T::newest(watch).filter(|t| t.header().epoch == now_epoch) else {
            held_up = Some("no sample of the stream in the current epoch yet");
            drop(stopped);
            std::thread::sleep(POLL);
            continue;
        };
        let Some(seen) = watch.monitor_tick() else {
            held_up = Some("no progress of the monitor in the current epoch yet");
            drop(stopped);
            std::thread::sleep(POLL);
            continue;
        };
        if base.is_empty() {
            base = readers(args.stream)
                .iter()
                .map(|r| watch.reported(*r).unwrap_or(0))
                .collect();
        }
        let sample = corrupt(template, the_kind, nth, seen);
        let reached = out.send(&sample)?;
        drop(stopped);
        let others = reached.saturating_sub(own);
        min_reached = min_reached.min(others);
        max_reached = max_reached.max(others);
        epoch = e;
        at_ticks.push(j);
        of_kind[the_kind as usize] += 1;
        injected += 1;
        awaiting = Some(j);
        next_due = j + args.every;
    }
    let ticks: Vec<String> = at_ticks.iter().map(u64::to_string).collect();
    println!(
        "adrc-inject: stream={stream} kind={} mode={} injected={injected} epoch={epoch} \
         ticks={} min_subscribers={} max_subscribers={max_reached} restops={restops} \
         unconfirmed={}{}",
        kind.name(),
        if lockstep { "lockstep" } else { "realtime" },
        ticks.join(","),
        if min_reached == usize::MAX {
            0
        } else {
            min_reached
        },
        unconfirmed.len(),
        if unconfirmed.is_empty() {
            String::new()
        } else {
            format!(" ({})", unconfirmed.join("; "))
        },
    );
    std::io::stdout().flush()?;
    Ok(())
}
