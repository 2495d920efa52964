//! Unit tests of the format, the writer and the reader, including a writer killed by SIGKILL;
//! one file per part, with the records and logs they build here.

use std::io::{BufRead, BufReader, Write};
use std::mem::{offset_of, size_of};
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use adrc_common::sample::{Estimate, Header, State, Torque};

use crate::format::{decode_header, decode_record, sample_as_bytes, CONFIG_OFFSET};
use crate::{Defect, End, Kind, LogSample, Record, RunLog, RunLogError, RunLogWriter};

mod append;
mod damage;
mod drain;
mod layout;
mod sigkill;

const CONFIG: &str = "[run]\nmode = \"lockstep\"\nhorizon_s = 10.0\n# ünïcode ok\n";

/// A fresh path in the temporary directory, removed when dropped.
struct TempFile(PathBuf);

impl TempFile {
    fn new(name: &str) -> Self {
        let path =
            std::env::temp_dir().join(format!("adrc-runlog-{name}-{}.bin", std::process::id()));
        let _ = std::fs::remove_file(&path);
        Self(path)
    }
}

impl Drop for TempFile {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// Floats a text round trip would not keep: NaN payloads and sign, −0.0, ±Inf, subnormals.
const AWKWARD: [f64; 8] = [
    f64::from_bits(0x7ff8_dead_beef_0001), // quiet NaN with payload
    f64::from_bits(0xfff0_0000_0000_0001), // signalling NaN, sign bit set
    -0.0,
    f64::INFINITY,
    f64::NEG_INFINITY,
    f64::MIN_POSITIVE / 3.0,
    f64::MAX,
    0.1,
];

fn awkward(i: u64, k: usize) -> f64 {
    // Reduced before adding: `i` may be u64::MAX (a sample far from the others' ticks).
    let n = AWKWARD.len() as u64;
    AWKWARD[((i % n + k as u64) % n) as usize]
}

fn header(tick: u64) -> Header {
    Header {
        tick,
        epoch: 0xe90c_0000_0000_0001,
        publish_ns: u64::MAX - tick,
        flags: 0x8000_0001,
        rejected_samples: u32::MAX,
    }
}

fn state(tick: u64) -> State {
    State {
        header: header(tick),
        t_s: awkward(tick, 0),
        q: [awkward(tick, 1), awkward(tick, 2), awkward(tick, 3), -0.0],
        omega_rad_s: [awkward(tick, 4), awkward(tick, 5), awkward(tick, 6)],
        applied_torque_nm: [awkward(tick, 7); 3],
        disturbance_nm: [f64::NAN, 1.0, awkward(tick, 1)],
        prev_loop_latency_ns: tick * 3,
        tick_lateness_ns: u64::MAX,
        true_q: [awkward(tick, 8), -0.0, f64::INFINITY, awkward(tick, 2)],
        true_omega_rad_s: [awkward(tick, 9), awkward(tick, 10), f64::NAN],
    }
}

fn torque(tick: u64) -> Torque {
    Torque {
        header: header(tick),
        torque_nm: [awkward(tick, 0), awkward(tick, 1), awkward(tick, 2)],
        q_err: [awkward(tick, 3); 4],
        zeta_hat_nm: [awkward(tick, 4); 3],
        estimate_tick: u64::MAX,
        law: 17,
        reserved: 0xdead_beef,
        ..Torque::default()
    }
}

fn estimate(tick: u64) -> Estimate {
    Estimate {
        header: header(tick),
        zeta_hat_nm: [awkward(tick, 5); 3],
        eta2: [awkward(tick, 6), -0.0, f64::NAN],
        omega_e_hat_rad_s: [awkward(tick, 7); 3],
        // Its last byte non-zero, as every record's here: a record torn before its last byte
        // then differs from the whole one (see `a_partly_written_last_record_is_a_torn_tail`).
        compute_ns: u64::MAX - tick,
    }
}

/// Records per tick in [`tick_records`].
const PER_TICK: usize = 4;

/// The stamp of tick `k`'s drain mark: after the tick's samples, and with a non-zero last
/// byte in the file (a drain mark torn before its last byte then differs from the whole one).
const fn drain_ns(k: u64) -> u64 {
    0x0101_0101_0000_0000 + 1_000 * k + 4
}

/// The records of tick `k` in loop order: State, Estimate, Torque, and the drain mark that
/// closes the recorder's drain of them.
fn tick_records(k: u64) -> [Record; PER_TICK] {
    [
        Record::State {
            sample: state(k),
            receive_ns: 1_000 * k + 1,
        },
        Record::Estimate {
            sample: estimate(k),
            receive_ns: 1_000 * k + 2,
        },
        Record::Torque {
            sample: torque(k),
            receive_ns: 1_000 * k + 3,
        },
        Record::Drain {
            receive_ns: drain_ns(k),
        },
    ]
}

/// The records of ticks `0..ticks`.
fn records(ticks: u64) -> Vec<Record> {
    (0..ticks).flat_map(tick_records).collect()
}

fn append(log: &mut RunLogWriter, record: &Record) {
    match *record {
        Record::State { sample, receive_ns } => log.append(&sample, receive_ns),
        Record::Torque { sample, receive_ns } => log.append(&sample, receive_ns),
        Record::Estimate { sample, receive_ns } => log.append(&sample, receive_ns),
        Record::Drain { receive_ns } => log.append_drain(receive_ns),
    }
    .unwrap();
}

fn write_log(path: &Path, records: &[Record], capacity_bytes: u64) -> RunLogWriter {
    let mut log = RunLogWriter::create(path, CONFIG, capacity_bytes).unwrap();
    for r in records {
        append(&mut log, r);
    }
    log
}

/// The record's bytes as stored: equal bytes mean bit-identical samples (NaNs included,
/// which `==` would call different).
fn bytes_of(record: &Record) -> (Option<Kind>, u64, Vec<u8>) {
    let bytes = match record {
        Record::State { sample, .. } => sample_as_bytes(sample).to_vec(),
        Record::Torque { sample, .. } => sample_as_bytes(sample).to_vec(),
        Record::Estimate { sample, .. } => sample_as_bytes(sample).to_vec(),
        Record::Drain { .. } => Vec::new(),
    };
    (record.kind(), record.receive_ns(), bytes)
}

fn assert_identical(read: &[Record], written: &[Record]) {
    assert_eq!(read.len(), written.len(), "record count");
    for (i, (r, w)) in read.iter().zip(written).enumerate() {
        assert_eq!(bytes_of(r), bytes_of(w), "record {i}");
    }
}

/// Records and end of a log's bytes in memory (what `RunLog` does on a file).
fn scan(buf: &[u8]) -> (Vec<Record>, End) {
    let mut offset = decode_header(buf, Path::new("mem")).unwrap().records_offset;
    let mut out = Vec::new();
    loop {
        match decode_record(buf, offset) {
            Ok((r, len)) => {
                out.push(r);
                offset += len;
            }
            Err(end) => return (out, end),
        }
    }
}

fn read_file(path: &Path) -> (Vec<Record>, End) {
    let log = RunLog::open(path).unwrap();
    let mut records = log.records();
    let read: Vec<Record> = records.by_ref().collect();
    (read, records.end().expect("iteration finished"))
}

/// Byte offsets at which each record starts, and the end.
fn offsets(records: &[Record]) -> Vec<usize> {
    let mut at = crate::format::header_bytes(CONFIG.len());
    let mut v = vec![at];
    for r in records {
        at += r.record_bytes();
        v.push(at);
    }
    v
}

/// Writes `buf` as a file and reads it.
fn read_bytes(name: &str, buf: &[u8]) -> Result<(Vec<Record>, End), RunLogError> {
    let tmp = TempFile::new(name);
    std::fs::write(&tmp.0, buf).unwrap();
    let log = RunLog::open(&tmp.0)?;
    let mut records = log.records();
    let read = records.by_ref().collect();
    Ok((read, records.end().unwrap()))
}

/// The bytes of a log of `records`, up to the end of the last one (no zeroed space).
fn log_bytes(name: &str, records: &[Record]) -> Vec<u8> {
    let tmp = TempFile::new(name);
    let used = write_log(&tmp.0, records, 0).used_bytes();
    let mut buf = std::fs::read(&tmp.0).unwrap();
    buf.truncate(used as usize);
    buf
}
