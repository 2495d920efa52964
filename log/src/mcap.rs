//! `run.mcap`: a run as an [MCAP](https://mcap.dev/spec) file, to open in Foxglove (or any MCAP
//! reader) with `docs/foxglove/adrc-loop.json`'s panels.
//!
//! One JSON message (`json` encoding, a `jsonschema` schema from [`crate::mcap_schema`]) per
//! row and channel:
//!
//! | topic | what | from |
//! |---|---|---|
//! | `/state` | the true q(k), ω(k); what the sensor measured of them | `ticks.csv`, State(k) |
//! | `/reference` | q_d(k), ω_d(t_k) | `ticks.csv` |
//! | `/error` | q̃(k), ω_e(k), β̃, \|q̃_v\| | `ticks.csv` |
//! | `/torque` | Γ(k) commanded and applied, ±Γ̄, the flags | `ticks.csv`, State(k) |
//! | `/estimate` | ζ̂ used at k | `ticks.csv` |
//! | `/disturbance` | Γ_d(t_k), ζ(k) | `ticks.csv` |
//! | `/timing` | latencies, hops, estimate age, lateness (multi-process runs) | `timing.csv` |
//! | `/tf` | `foxglove.FrameTransform` world → body, q(k) as x, y, z, w | `ticks.csv` |
//! | `/faults` | each loss, recovery and restart | `summary.json`'s `faults` |
//!
//! Floats are written in serde_json's shortest round-trip form (the workspace builds it with
//! `float_roundtrip`), so they read back bit for bit, as `ticks.csv`'s do; a NaN of
//! `ticks.csv` (no Torque for the tick) is `null`. The quaternions of the per-tick channels
//! keep this project's scalar-first order [q0, q1, q2, q3]; only `/tf` uses Foxglove's
//! x, y, z, w = q1, q2, q3, q0. q rotates body coordinates into the inertial frame (the
//! paper's R(q), [`adrc_common::attitude`]), i.e. it is the body frame's orientation in the
//! world frame: the FrameTransform's child (`body`) in its parent (`world`).
//!
//! Message times ([`TimeBase`]): a tick's log and publish time is its simulated time t_k for
//! an in-process or a lockstep run (the run has no other meaningful clock: lockstep runs as
//! fast as it can), and its State's publication on CLOCK_REALTIME for a realtime run (the
//! CLOCK_MONOTONIC stamp moved by [`WallClock`]).
//!
//! The file is chunked (1 MiB of messages a chunk) and zstd-compressed (level 1), with message indexes,
//! chunk indexes, the summary section and the statistics record (message counts per channel),
//! and a metadata record `adrc-loop` naming the run (law, mode, period, bounds, time base).

use std::collections::BTreeMap;
use std::io::{self, Seek, Write};
use std::sync::mpsc::{self, Receiver, Sender, SyncSender};
use std::thread;

use adrc_common::flags;
use adrc_monitor::faults::Process;
use adrc_monitor::recorder::LiveRow;
use adrc_monitor::summary::Summary;
use adrc_monitor::timing::TimingRow;
use mcap::records::{MessageHeader, Metadata};
use mcap::{McapError, WriteOptions, Writer};
use serde::Serialize;

use crate::mcap_schema::{self, Schema};
use crate::wall_clock::WallClock;

/// `run.mcap` in a run directory.
pub const MCAP_FILE: &str = "run.mcap";

/// The topics, in the order their channels are declared.
pub mod topic {
    /// The true q, ω and the measured ones.
    pub const STATE: &str = "/state";
    /// q_d, ω_d.
    pub const REFERENCE: &str = "/reference";
    /// q̃, ω_e.
    pub const ERROR: &str = "/error";
    /// Commanded and applied torque, flags.
    pub const TORQUE: &str = "/torque";
    /// ζ̂.
    pub const ESTIMATE: &str = "/estimate";
    /// Γ_d, ζ.
    pub const DISTURBANCE: &str = "/disturbance";
    /// Timing (multi-process runs).
    pub const TIMING: &str = "/timing";
    /// The body attitude as `foxglove.FrameTransform`.
    pub const TF: &str = "/tf";
    /// Losses, recoveries, restarts.
    pub const FAULTS: &str = "/faults";
}

/// Every topic with its message schema, in the order declared (an in-process run has no
/// `/timing`).
#[must_use]
pub fn channels() -> [(&'static str, Schema); 9] {
    [
        (topic::STATE, mcap_schema::state()),
        (topic::REFERENCE, mcap_schema::reference()),
        (topic::ERROR, mcap_schema::error()),
        (topic::TORQUE, mcap_schema::torque()),
        (topic::ESTIMATE, mcap_schema::estimate()),
        (topic::DISTURBANCE, mcap_schema::disturbance()),
        (topic::TIMING, mcap_schema::timing()),
        (topic::TF, mcap_schema::frame_transform()),
        (topic::FAULTS, mcap_schema::fault()),
    ]
}

/// The frames of `/tf`.
pub const WORLD_FRAME: &str = "world";
/// The body frame.
pub const BODY_FRAME: &str = "body";

/// What a message's time is.
#[derive(Debug, Clone)]
pub enum TimeBase {
    /// t_k, ns (in-process and lockstep runs).
    Simulated,
    /// The State's publication on CLOCK_REALTIME (realtime runs).
    Realtime(WallClock),
}

impl TimeBase {
    /// The time of `row`, ns.
    #[must_use]
    pub fn of(&self, row: &LiveRow) -> u64 {
        match self {
            TimeBase::Simulated => simulated_ns(row.record.t_s),
            TimeBase::Realtime(w) => w.realtime_ns(row.epoch, row.timing.state_publish_ns),
        }
    }

    /// Its name in the metadata record.
    #[must_use]
    pub fn name(&self) -> &'static str {
        match self {
            TimeBase::Simulated => "simulated",
            TimeBase::Realtime(_) => "realtime",
        }
    }
}

/// t, s, as ns (negative or NaN: 0).
#[must_use]
pub fn simulated_ns(t_s: f64) -> u64 {
    (t_s * 1e9).round() as u64
}

/// What goes into the file.
#[derive(Debug, Clone, Copy)]
pub struct Input<'a> {
    /// The rows, in order.
    pub rows: &'a [LiveRow],
    /// The run's summary (law, bounds, faults).
    pub summary: &'a Summary,
    /// `in-process`, `lockstep` or `realtime`.
    pub mode: &'a str,
    /// Write `/timing` (multi-process runs: an in-process run has no timing).
    pub timing: bool,
    /// The messages' times.
    pub time_base: &'a TimeBase,
}

// ---------------------------------------------------------------------------------------------
// Messages.

#[derive(Serialize)]
struct StateMsg {
    tick: u64,
    epoch: u64,
    t_s: f64,
    q: [f64; 4],
    omega_rad_s: [f64; 3],
    measured_q: [f64; 4],
    measured_omega_rad_s: [f64; 3],
}

#[derive(Serialize)]
struct ReferenceMsg {
    tick: u64,
    epoch: u64,
    t_s: f64,
    q_d: [f64; 4],
    omega_d_rad_s: [f64; 3],
}

#[derive(Serialize)]
struct ErrorMsg {
    tick: u64,
    epoch: u64,
    t_s: f64,
    q_err: [f64; 4],
    omega_e_rad_s: [f64; 3],
    beta_rad: f64,
    qv_norm: f64,
}

#[derive(Serialize)]
struct TorqueMsg {
    tick: u64,
    epoch: u64,
    t_s: f64,
    torque_nm: [f64; 3],
    applied_torque_nm: [f64; 3],
    bound_nm: [f64; 3],
    neg_bound_nm: [f64; 3],
    has_torque: bool,
    flags: u32,
    deadline_missed: bool,
    torque_held: bool,
    failsafe: bool,
    degraded: bool,
    saturated: [bool; 3],
    actuator_clipped: bool,
    schedule_slipped: bool,
}

#[derive(Serialize)]
struct EstimateMsg {
    tick: u64,
    epoch: u64,
    t_s: f64,
    zeta_hat_nm: [f64; 3],
}

#[derive(Serialize)]
struct DisturbanceMsg {
    tick: u64,
    epoch: u64,
    t_s: f64,
    disturbance_nm: [f64; 3],
    zeta_nm: [f64; 3],
}

#[derive(Serialize)]
struct TimingMsg<'a> {
    epoch: u64,
    #[serde(flatten)]
    row: &'a TimingRow,
}

#[derive(Serialize)]
struct Timestamp {
    sec: u64,
    nsec: u64,
}

#[derive(Serialize)]
struct Vector3 {
    x: f64,
    y: f64,
    z: f64,
}

#[derive(Serialize)]
struct Quaternion {
    x: f64,
    y: f64,
    z: f64,
    w: f64,
}

#[derive(Serialize)]
struct FrameTransform {
    timestamp: Timestamp,
    parent_frame_id: &'static str,
    child_frame_id: &'static str,
    translation: Vector3,
    rotation: Quaternion,
}

#[derive(Serialize)]
struct FaultMsg {
    event: &'static str,
    process: &'static str,
    tick: u64,
    epoch: u64,
    t_s: f64,
    how: Option<&'static str>,
    outage_s: Option<f64>,
}

// ---------------------------------------------------------------------------------------------
// Writing.
//
// Two threads: one serializes the messages into batches of JSON, the other frames them as MCAP
// records and compresses the chunks. Each is about half the work (a 60 s run: ~480 000 messages,
// 124 MB of JSON), so on two CPUs the file is written in about the time of the larger half. The
// batches go through a bounded channel in row order, and the messages of a batch in the order
// they were serialized, so the file is the same bytes as a one-thread writer's.

/// A channel's index in [`channels`].
#[derive(Debug, Clone, Copy)]
enum Ch {
    State = 0,
    Reference,
    Error,
    Torque,
    Estimate,
    Disturbance,
    Timing,
    Tf,
    Faults,
}

/// Rows serialized per batch: ~0.5 MB of JSON, small enough that the writer starts at once.
const BATCH_ROWS: usize = 256;

/// Batches serialized ahead of the writer: enough to ride over a chunk's compression.
const BATCHES_IN_FLIGHT: usize = 4;

/// Messages serialized, for the writer.
#[derive(Default)]
struct Batch {
    /// The messages' JSON, one after the other.
    bytes: Vec<u8>,
    /// Each message: its channel, its time (ns) and where its JSON ends in `bytes`.
    messages: Vec<(Ch, u64, usize)>,
}

impl Batch {
    fn push<T: Serialize>(&mut self, ch: Ch, time_ns: u64, msg: &T) -> io::Result<()> {
        serde_json::to_writer(&mut self.bytes, msg).map_err(io::Error::other)?;
        self.messages.push((ch, time_ns, self.bytes.len()));
        Ok(())
    }

    fn clear(&mut self) {
        self.bytes.clear();
        self.messages.clear();
    }
}

/// One declared channel: its id and how many messages it got.
struct Channel {
    id: u16,
    sequence: u32,
}

/// Writes `input` as MCAP to `out` (see the module documentation).
///
/// # Errors
/// `out`'s as it was, or the MCAP writer's (as an I/O error of kind `Other`).
pub fn write_mcap<W: Write + Seek>(out: W, input: &Input<'_>) -> io::Result<()> {
    // zstd level 1 on the writing thread: measured on a 60 s run (60 001 ticks, 124 MB of
    // JSON), smaller than the crate's default (level 3 with a worker per CPU: 29.5 against
    // 32.5 MB) and half its CPU time; the file stays well within what Foxglove opens at once.
    let options = WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .compression_level(1)
        .compression_threads(0)
        .profile("")
        .library(concat!("adrc-log ", env!("CARGO_PKG_VERSION")));
    let mut writer = options.create(out).map_err(io_error)?;
    let mut declared: [Option<Channel>; 9] = Default::default();
    for (i, (t, (name, schema))) in channels().into_iter().enumerate() {
        if t == topic::TIMING && !input.timing {
            continue;
        }
        let data = serde_json::to_vec(&schema).map_err(io::Error::other)?;
        let schema_id = writer
            .add_schema(name, "jsonschema", &data)
            .map_err(io_error)?;
        let id = writer
            .add_channel(schema_id, t, "json", &BTreeMap::new())
            .map_err(io_error)?;
        declared[i] = Some(Channel { id, sequence: 0 });
    }
    write_metadata(&mut writer, input)?;
    let events = fault_events(input.rows, input.summary);
    thread::scope(|s| {
        let (full_tx, full_rx) = mpsc::sync_channel(BATCHES_IN_FLIGHT);
        let (empty_tx, empty_rx) = mpsc::channel();
        let encoder = s.spawn(|| encode(input, &events, full_tx, empty_rx));
        let written = write_batches(&mut writer, &mut declared, full_rx, &empty_tx);
        // The encoder stops at its next send once the writer has given up (its receiver gone).
        let encoded = encoder
            .join()
            .unwrap_or_else(|panic| std::panic::resume_unwind(panic));
        written.and(encoded)
    })?;
    writer.finish().map_err(io_error)?;
    Ok(())
}

/// The MCAP writer's error as an I/O error: the output's own error as it was (a full disk is
/// "No space left on device", not the crate's "I/O error from writing"), any other as `Other`.
fn io_error(e: McapError) -> io::Error {
    match e {
        McapError::Io(e) => e,
        other => io::Error::other(other),
    }
}

/// The writer's half: every message of every batch, in order, as an MCAP message record; each
/// batch emptied goes back to the encoder to be filled again.
fn write_batches<W: Write + Seek>(
    writer: &mut Writer<W>,
    declared: &mut [Option<Channel>; 9],
    full: Receiver<Batch>,
    empty: &Sender<Batch>,
) -> io::Result<()> {
    for mut batch in full {
        let mut start = 0;
        for &(ch, time_ns, end) in &batch.messages {
            let channel = declared[ch as usize]
                .as_mut()
                .expect("messages only for the channels declared");
            let header = MessageHeader {
                channel_id: channel.id,
                sequence: channel.sequence,
                log_time: time_ns,
                publish_time: time_ns,
            };
            channel.sequence = channel.sequence.wrapping_add(1);
            writer
                .write_to_known_channel(&header, &batch.bytes[start..end])
                .map_err(io_error)?;
            start = end;
        }
        batch.clear();
        // The encoder may be done already: then the batch is simply dropped.
        let _ = empty.send(batch);
    }
    Ok(())
}

/// The encoder's half: the rows' messages and the fault events, serialized in batches of
/// [`BATCH_ROWS`] rows; stops early when the writer has gone.
fn encode(
    input: &Input<'_>,
    events: &[(usize, FaultMsg)],
    full: SyncSender<Batch>,
    empty: Receiver<Batch>,
) -> io::Result<()> {
    let bound = input.summary.torque_limit_nm;
    let mut next_event = events.iter().peekable();
    for (b, rows) in input.rows.chunks(BATCH_ROWS).enumerate() {
        let mut batch = empty.try_recv().unwrap_or_default();
        for (j, row) in rows.iter().enumerate() {
            let i = b * BATCH_ROWS + j;
            let t = input.time_base.of(row);
            encode_row(&mut batch, row, t, bound, input.timing)?;
            while let Some((_, ev)) = next_event.next_if(|(at, _)| *at == i) {
                batch.push(Ch::Faults, t, ev)?;
            }
        }
        if full.send(batch).is_err() {
            break;
        }
    }
    Ok(())
}

fn encode_row(
    batch: &mut Batch,
    row: &LiveRow,
    t: u64,
    bound: [f64; 3],
    timing: bool,
) -> io::Result<()> {
    let r = &row.record;
    let (tick, epoch, t_s) = (r.tick, row.epoch, r.t_s);
    batch.push(
        Ch::State,
        t,
        &StateMsg {
            tick,
            epoch,
            t_s,
            q: r.q,
            omega_rad_s: r.omega_rad_s,
            measured_q: row.measured_q,
            measured_omega_rad_s: row.measured_omega_rad_s,
        },
    )?;
    batch.push(
        Ch::Reference,
        t,
        &ReferenceMsg {
            tick,
            epoch,
            t_s,
            q_d: r.q_d,
            omega_d_rad_s: r.omega_d_rad_s,
        },
    )?;
    batch.push(
        Ch::Error,
        t,
        &ErrorMsg {
            tick,
            epoch,
            t_s,
            q_err: r.q_err,
            omega_e_rad_s: r.omega_e_rad_s,
            beta_rad: r.error_angle_rad(),
            qv_norm: r.q_err_vector_norm(),
        },
    )?;
    let f = r.flags;
    let on = |bit: u32| f & bit != 0;
    batch.push(
        Ch::Torque,
        t,
        &TorqueMsg {
            tick,
            epoch,
            t_s,
            torque_nm: r.torque_nm,
            applied_torque_nm: row.applied_torque_nm,
            bound_nm: bound,
            neg_bound_nm: bound.map(|b| -b),
            has_torque: row.has_torque,
            flags: f,
            deadline_missed: on(flags::DEADLINE_MISSED),
            torque_held: on(flags::TORQUE_HELD),
            failsafe: on(flags::FAILSAFE),
            degraded: on(flags::DEGRADED),
            saturated: [0, 1, 2].map(|i| on(flags::saturated(i))),
            actuator_clipped: on(flags::ACTUATOR_CLIPPED),
            schedule_slipped: on(flags::SCHEDULE_SLIPPED),
        },
    )?;
    batch.push(
        Ch::Estimate,
        t,
        &EstimateMsg {
            tick,
            epoch,
            t_s,
            zeta_hat_nm: r.zeta_hat_nm,
        },
    )?;
    batch.push(
        Ch::Disturbance,
        t,
        &DisturbanceMsg {
            tick,
            epoch,
            t_s,
            disturbance_nm: r.disturbance_nm,
            zeta_nm: r.zeta_nm,
        },
    )?;
    if timing {
        batch.push(
            Ch::Timing,
            t,
            &TimingMsg {
                epoch,
                row: &row.timing,
            },
        )?;
    }
    batch.push(
        Ch::Tf,
        t,
        &FrameTransform {
            timestamp: Timestamp {
                sec: t / 1_000_000_000,
                nsec: t % 1_000_000_000,
            },
            parent_frame_id: WORLD_FRAME,
            child_frame_id: BODY_FRAME,
            translation: Vector3 {
                x: 0.0,
                y: 0.0,
                z: 0.0,
            },
            // Scalar-first q = [q0, q1, q2, q3] → Foxglove's (x, y, z, w).
            rotation: Quaternion {
                x: r.q[1],
                y: r.q[2],
                z: r.q[3],
                w: r.q[0],
            },
        },
    )
}

fn write_metadata<W: Write + Seek>(writer: &mut Writer<W>, input: &Input<'_>) -> io::Result<()> {
    let s = input.summary;
    let metadata = BTreeMap::from([
        ("law".to_string(), s.law.clone()),
        ("mode".to_string(), input.mode.to_string()),
        ("ticks".to_string(), s.ticks.to_string()),
        ("period_s".to_string(), format!("{:?}", s.period_s)),
        (
            "torque_limit_nm".to_string(),
            serde_json::to_string(&s.torque_limit_nm).map_err(io::Error::other)?,
        ),
        ("log_time".to_string(), input.time_base.name().to_string()),
        (
            "quaternion_order".to_string(),
            "per-tick channels: scalar first [q0, q1, q2, q3]; /tf: x, y, z, w".to_string(),
        ),
    ]);
    writer
        .write_metadata(&Metadata {
            name: "adrc-loop".to_string(),
            metadata,
        })
        .map_err(io_error)
}

/// Every loss, recovery and restart of `summary.faults`, and each plant restart (a new epoch
/// in the rows), with the index of the row it happened at, in row order.
fn fault_events(rows: &[LiveRow], summary: &Summary) -> Vec<(usize, FaultMsg)> {
    let mut out = Vec::new();
    for i in 1..rows.len() {
        if rows[i].epoch != rows[i - 1].epoch {
            out.push((
                i,
                FaultMsg {
                    event: "restarted",
                    process: Process::Plant.name(),
                    tick: rows[i].record.tick,
                    epoch: rows[i].epoch,
                    t_s: rows[i].record.t_s,
                    how: None,
                    outage_s: None,
                },
            ));
        }
    }
    if let Some(faults) = &summary.faults {
        for role in Process::ALL {
            // Episodes are in the order seen: each is looked for from the previous one's row
            // on, so a tick that recurs after a plant restart is placed in its own epoch.
            let mut from = 0;
            for e in &faults.role(role).episodes {
                let lost = find_row(rows, from, e.lost_tick, e.lost_t_s);
                from = lost;
                out.push((
                    lost,
                    FaultMsg {
                        event: "lost",
                        process: role.name(),
                        tick: e.lost_tick,
                        epoch: rows.get(lost).map_or(0, |r| r.epoch),
                        t_s: e.lost_t_s,
                        how: Some(e.how.name()),
                        outage_s: None,
                    },
                ));
                if let (Some(tick), Some(t_s)) = (e.recovered_tick, e.recovered_t_s) {
                    let back = find_row(rows, lost, tick, t_s);
                    from = back;
                    out.push((
                        back,
                        FaultMsg {
                            event: "recovered",
                            process: role.name(),
                            tick,
                            epoch: rows.get(back).map_or(0, |r| r.epoch),
                            t_s,
                            how: Some(e.how.name()),
                            outage_s: e.outage_s,
                        },
                    ));
                }
            }
        }
    }
    // Stable: at one row, restarts first, then the roles in their order.
    out.sort_by_key(|(i, _)| *i);
    out
}

/// The first row from `from` on of tick `tick` at `t_s`; else the first from `from` on at or
/// after `t_s` in the same epoch run; else the last row.
fn find_row(rows: &[LiveRow], from: usize, tick: u64, t_s: f64) -> usize {
    let tail = rows.get(from..).unwrap_or_default();
    tail.iter()
        .position(|r| r.record.tick == tick && r.record.t_s.to_bits() == t_s.to_bits())
        .or_else(|| tail.iter().position(|r| r.record.t_s >= t_s))
        .map_or(rows.len().saturating_sub(1), |i| from + i)
}
