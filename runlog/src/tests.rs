//! Unit tests of the format, the writer and the reader, including a writer killed by SIGKILL.

use std::io::{BufRead, BufReader, Write};
use std::mem::{offset_of, size_of};
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use adrc_common::sample::{Estimate, Header, State, Torque};

use crate::format::{decode_header, decode_record, sample_as_bytes, CONFIG_OFFSET};
use crate::{Defect, End, Kind, LogSample, Record, RunLog, RunLogError, RunLogWriter};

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

#[test]
fn layout_is_as_documented() {
    assert_eq!(CONFIG_OFFSET, 232);
    assert_eq!(Kind::State.record_bytes(), 16 + 216);
    assert_eq!(Kind::Torque.record_bytes(), 16 + 232);
    assert_eq!(Kind::Estimate.record_bytes(), 16 + 112);
    // The last field of each sample ends at its size: no trailing padding (the const
    // assertions in `format` cover every field).
    assert_eq!(offset_of!(Torque, reserved) + 4, size_of::<Torque>());
    assert_eq!(offset_of!(State, true_omega_rad_s) + 24, size_of::<State>());
    assert_eq!(offset_of!(Estimate, compute_ns) + 8, size_of::<Estimate>());
    for at in offsets(&records(3)) {
        assert!(at.is_multiple_of(8), "record at {at} not 8-byte aligned");
    }
    assert_eq!(<State as LogSample>::KIND, Kind::State);
    for kind in Kind::ALL {
        assert_eq!(Kind::from_code(kind.code()), Some(kind));
    }
    assert_eq!(Kind::from_code(0), None);
    // A drain mark: code 4, after the kinds' codes, and no sample kind; header only.
    assert_eq!(Kind::from_code(4), None);
    assert_eq!(Record::Drain { receive_ns: 0 }.record_bytes(), 16);
    for r in tick_records(0) {
        assert_eq!(r.record_bytes(), r.kind().map_or(16, Kind::record_bytes));
    }
}

#[test]
fn round_trip_is_bit_identical() {
    let tmp = TempFile::new("round-trip");
    let written = records(50);
    let log = write_log(&tmp.0, &written, 1 << 20);
    let used = log.used_bytes();
    assert_eq!(used as usize, *offsets(&written).last().unwrap());
    drop(log);

    let log = RunLog::open(&tmp.0).unwrap();
    assert_eq!(log.config_toml(), CONFIG);
    assert_eq!(log.file_bytes(), 1 << 20);
    let (read, end) = read_file(&tmp.0);
    assert_identical(&read, &written);
    assert_eq!(end, End::Clean { offset: used });
    assert!(read[0].receive_ns() == 1 && read[1].sample_header().is_some_and(|h| h.tick == 0));
    let mark = read[PER_TICK - 1];
    assert!(
        matches!(mark, Record::Drain { receive_ns } if receive_ns == drain_ns(0))
            && mark.kind().is_none()
            && mark.sample_header().is_none(),
        "{mark:?}"
    );
    // The first record of tick 1: its floats are AWKWARD shifted by one.
    let Record::State { sample, .. } = read[PER_TICK] else {
        panic!("{:?}", read[PER_TICK])
    };
    assert_eq!(sample.t_s.to_bits(), AWKWARD[1].to_bits());
    assert_eq!(sample.q[3].to_bits(), (-0.0f64).to_bits());
}

#[test]
fn an_empty_log_ends_cleanly_after_its_header() {
    let tmp = TempFile::new("empty");
    drop(write_log(&tmp.0, &[], 0));
    let (read, end) = read_file(&tmp.0);
    assert!(read.is_empty());
    assert_eq!(
        end,
        End::Clean {
            offset: offsets(&[])[0] as u64
        }
    );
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

/// Patches a header and recomputes its checksum, as a writer of another layout would have.
fn patch_header(buf: &mut [u8], at: usize, bytes: &[u8]) {
    buf[at..at + bytes.len()].copy_from_slice(bytes);
    let crc_at = CONFIG_OFFSET + CONFIG.len();
    let crc = crc32fast::hash(&buf[..crc_at]);
    buf[crc_at..crc_at + 4].copy_from_slice(&crc.to_le_bytes());
}

#[test]
fn the_header_refuses_other_formats_and_layouts() {
    let good = log_bytes("header", &records(1));
    assert!(read_bytes("header-good", &good).is_ok());

    for junk in [&b""[..], b"ADRCRLO", b"tick,epoch\n0,1\n", &[0u8; 4096]] {
        let e = read_bytes("header-junk", junk).unwrap_err();
        assert!(matches!(e, RunLogError::NotARunLog { .. }), "{e}");
    }

    let mut v2 = good.clone();
    patch_header(&mut v2, 8, &2u32.to_le_bytes());
    let e = read_bytes("header-v2", &v2).unwrap_err();
    assert!(
        matches!(
            e,
            RunLogError::FormatVersion {
                found: 2,
                expected: 1,
                ..
            }
        ),
        "{e}"
    );

    // Torque grew by 8 bytes (same name: a layout change without a version bump).
    let mut bigger = good.clone();
    patch_header(&mut bigger, 16 + 72 + 64, &240u32.to_le_bytes());
    let e = read_bytes("header-size", &bigger).unwrap_err();
    let RunLogError::LayoutMismatch {
        kind: Kind::Torque,
        ref found_type_name,
        found_bytes: 240,
        expected_type_name: "adrc_loop::Torque.v1",
        expected_bytes: 232,
        ..
    } = e
    else {
        panic!("{e}")
    };
    assert_eq!(found_type_name, "adrc_loop::Torque.v1");
    assert!(
        e.to_string().contains("240 bytes") && e.to_string().contains("232 bytes"),
        "{e}"
    );

    let mut renamed = good.clone();
    patch_header(&mut renamed, 16 + 2 * 72, b"adrc_loop::Estimate.v2");
    let e = read_bytes("header-name", &renamed).unwrap_err();
    assert!(
        matches!(e, RunLogError::LayoutMismatch { kind: Kind::Estimate, ref found_type_name, .. }
            if found_type_name == "adrc_loop::Estimate.v2"),
        "{e}"
    );

    let mut not_text = good.clone();
    patch_header(&mut not_text, CONFIG_OFFSET + 3, &[0xff]);
    let e = read_bytes("header-utf8", &not_text).unwrap_err();
    assert!(matches!(e, RunLogError::ConfigNotUtf8 { .. }), "{e}");

    let mut flipped = good.clone();
    flipped[CONFIG_OFFSET + 3] ^= 0x10;
    let e = read_bytes("header-crc", &flipped).unwrap_err();
    assert!(matches!(e, RunLogError::HeaderChecksum { .. }), "{e}");

    let records_offset = crate::format::header_bytes(CONFIG.len());
    for cut in [
        8,
        11,
        12,
        100,
        CONFIG_OFFSET + CONFIG.len(),
        records_offset - 1,
    ] {
        let e = read_bytes("header-cut", &good[..cut]).unwrap_err();
        assert!(
            matches!(e, RunLogError::HeaderTruncated { .. }),
            "cut at {cut}: {e}"
        );
    }
}

/// The logs whose last record is each record type in turn: `records(ticks)` cut after each
/// record of its last tick.
fn logs_ending_in_each_record_type(ticks: u64) -> Vec<Vec<Record>> {
    let all = records(ticks);
    let logs: Vec<Vec<Record>> = (all.len() - PER_TICK + 1..=all.len())
        .map(|n| all[..n].to_vec())
        .collect();
    let mut last: Vec<Option<Kind>> = logs.iter().map(|l| l[l.len() - 1].kind()).collect();
    last.sort_by_key(|k| k.map(Kind::code));
    assert_eq!(
        last,
        [
            None,
            Some(Kind::State),
            Some(Kind::Torque),
            Some(Kind::Estimate)
        ],
        "every record type last once"
    );
    logs
}

#[test]
fn a_file_cut_anywhere_in_its_last_record_keeps_the_prefix_and_reports_a_torn_tail() {
    for written in logs_ending_in_each_record_type(3) {
        let kind = written[written.len() - 1].kind();
        let buf = log_bytes("cut", &written);
        let at = offsets(&written);
        let (last, end) = (at[at.len() - 2], at[at.len() - 1]);
        assert_eq!(buf.len(), end);
        for cut in last..=end {
            let (read, stop) = scan(&buf[..cut]);
            if cut == end {
                assert_identical(&read, &written);
                assert_eq!(stop, End::Clean { offset: end as u64 });
                continue;
            }
            assert_identical(&read, &written[..written.len() - 1]);
            if cut == last {
                assert_eq!(
                    stop,
                    End::Clean {
                        offset: last as u64
                    }
                );
                continue;
            }
            // Counted from the record's kind once its 4 bytes are there, else from the
            // shortest record (a drain mark).
            let missing = if cut - last >= 4 {
                end - cut
            } else {
                16 - (cut - last)
            };
            assert!(
                matches!(stop, End::TornTail { offset, defect: Defect::Truncated { missing_bytes } }
                    if offset == last as u64 && missing_bytes == missing),
                "{kind:?} cut at {cut}: {stop:?}"
            );
        }
        // Through a real file too, at one cut.
        let (read, stop) = read_bytes("cut-file", &buf[..last.midpoint(end)]).unwrap();
        assert_eq!(read.len(), written.len() - 1, "{kind:?}");
        assert!(
            matches!(stop, End::TornTail { offset, .. } if offset == last as u64),
            "{kind:?}: {stop:?}"
        );
    }
}

#[test]
fn a_partly_written_last_record_is_a_torn_tail() {
    // The writer died mid-append: the record's first `k` bytes are there, the rest still
    // zero, the preallocated space after it too.
    for written in logs_ending_in_each_record_type(2) {
        let kind = written[written.len() - 1].kind();
        let tmp = TempFile::new("partial");
        drop(write_log(&tmp.0, &written, 1 << 16));
        let full = std::fs::read(&tmp.0).unwrap();
        let at = offsets(&written);
        let (last, end) = (at[at.len() - 2], at[at.len() - 1]);
        // Else the record's first `k` bytes could be all of it.
        assert_ne!(full[end - 1], 0, "{kind:?} ends in a zero byte");
        for k in 0..end - last {
            let mut buf = full.clone();
            buf[last + k..end].fill(0);
            let (read, stop) = scan(&buf);
            assert_identical(&read, &written[..written.len() - 1]);
            if k == 0 {
                assert_eq!(
                    stop,
                    End::Clean {
                        offset: last as u64
                    }
                );
            } else {
                assert!(
                    matches!(stop, End::TornTail { offset, .. } if offset == last as u64),
                    "{kind:?}, first {k} bytes written: {stop:?}"
                );
            }
        }
    }
}

#[test]
fn a_flipped_bit_in_a_middle_record_stops_the_reader_there_as_corrupt() {
    let written = records(3);
    let buf = log_bytes("flip", &written);
    let at = offsets(&written);
    let middle = written.len() / 2;
    let (start, end) = (at[middle], at[middle + 1]);
    for bit in 0..(end - start) * 8 {
        let mut damaged = buf.clone();
        damaged[start + bit / 8] ^= 1 << (bit % 8);
        let (read, stop) = scan(&damaged);
        assert_identical(&read, &written[..middle]);
        assert!(
            matches!(stop, End::Corrupt { offset, .. } if offset == start as u64),
            "bit {bit}: {stop:?}"
        );
    }
    let mut damaged = buf.clone();
    damaged[start + 40] ^= 4;
    let (read, stop) = read_bytes("flip-file", &damaged).unwrap();
    assert_eq!(read.len(), middle);
    assert!(
        matches!(stop, End::Corrupt { offset, defect: Defect::Checksum { .. } }
            if offset == start as u64),
        "{stop:?}"
    );
}

#[test]
fn the_log_grows_past_its_preallocation() {
    let tmp = TempFile::new("grow");
    let written = records(1_000);
    let log = write_log(&tmp.0, &written, 0);
    let needed = *offsets(&written).last().unwrap() as u64;
    assert_eq!(log.used_bytes(), needed);
    assert!(log.capacity_bytes() >= needed);
    assert_eq!(
        std::fs::metadata(&tmp.0).unwrap().len(),
        log.capacity_bytes()
    );
    drop(log);
    let (read, end) = read_file(&tmp.0);
    assert_identical(&read, &written);
    assert_eq!(end.offset(), needed);
}

#[test]
fn open_append_overwrites_a_torn_tail_and_continues_cleanly() {
    let tmp = TempFile::new("append-torn");
    let first = records(4);
    let mut log = write_log(&tmp.0, &first, 1 << 16);
    let torn_at = log.used_bytes();
    log.append(&state(99), 7).unwrap();
    drop(log);
    // Tear the record after its first 100 bytes.
    let mut buf = std::fs::read(&tmp.0).unwrap();
    buf[torn_at as usize + 100..torn_at as usize + Kind::State.record_bytes()].fill(0);
    std::fs::write(&tmp.0, &buf).unwrap();

    let (mut log, end) = RunLogWriter::open_append(&tmp.0).unwrap();
    assert!(
        matches!(end, End::TornTail { offset, defect: Defect::Checksum { .. } } if offset == torn_at),
        "{end:?}"
    );
    assert_eq!(log.used_bytes(), torn_at);
    // A shorter record lands on the torn one: the rest of it must not show through.
    let more = [
        Record::Estimate {
            sample: estimate(4),
            receive_ns: 4_002,
        },
        Record::Torque {
            sample: torque(4),
            receive_ns: 4_003,
        },
    ];
    for r in &more {
        append(&mut log, r);
    }
    log.flush().unwrap();
    let used = log.used_bytes();
    drop(log);
    let (read, end) = read_file(&tmp.0);
    assert_identical(&read, &[first, more.to_vec()].concat());
    assert_eq!(end, End::Clean { offset: used });
}

#[test]
fn open_append_continues_a_clean_log_and_a_cut_one() {
    let tmp = TempFile::new("append-clean");
    let written = records(6);
    let (a, b) = written.split_at(9);
    drop(write_log(&tmp.0, a, 1 << 16));
    let (mut log, end) = RunLogWriter::open_append(&tmp.0).unwrap();
    assert!(matches!(end, End::Clean { .. }), "{end:?}");
    for r in b {
        append(&mut log, r);
    }
    drop(log);
    assert_identical(&read_file(&tmp.0).0, &written);

    // Cut inside the last record, without zeroed space after: the writer grows the file.
    let cut = TempFile::new("append-cut");
    let buf = log_bytes("append-cut-src", a);
    let at = offsets(a);
    std::fs::write(&cut.0, &buf[..at[at.len() - 2] + 30]).unwrap();
    let (mut log, end) = RunLogWriter::open_append(&cut.0).unwrap();
    assert!(
        matches!(
            end,
            End::TornTail {
                defect: Defect::Truncated { .. },
                ..
            }
        ),
        "{end:?}"
    );
    for r in &written[a.len() - 1..] {
        append(&mut log, r);
    }
    drop(log);
    let (read, end) = read_file(&cut.0);
    assert_identical(&read, &written);
    assert!(matches!(end, End::Clean { .. }), "{end:?}");
}

#[test]
fn one_writer_at_a_time_and_no_appending_over_damage() {
    let tmp = TempFile::new("exclusive");
    let written = records(3);
    let log = write_log(&tmp.0, &written, 1 << 16);
    let e = RunLogWriter::open_append(&tmp.0).unwrap_err();
    assert!(matches!(e, RunLogError::Locked { .. }), "{e}");
    let e = RunLogWriter::create(&tmp.0, CONFIG, 0).unwrap_err();
    assert!(
        matches!(e, RunLogError::Io { ref source, .. } if source.kind() == std::io::ErrorKind::AlreadyExists),
        "{e}"
    );
    assert!(RunLog::open(&tmp.0).is_ok(), "readers need no lock");
    drop(log);

    let mut buf = std::fs::read(&tmp.0).unwrap();
    let middle = offsets(&written)[4];
    buf[middle + 20] ^= 1;
    std::fs::write(&tmp.0, &buf).unwrap();
    let e = RunLogWriter::open_append(&tmp.0).unwrap_err();
    assert!(
        matches!(e, RunLogError::Corrupt { offset, .. } if offset == middle as u64),
        "{e}"
    );
    assert_eq!(
        std::fs::read(&tmp.0).unwrap(),
        buf,
        "a refused log is left as it was"
    );
}

#[test]
fn flushing_keeps_the_records() {
    let tmp = TempFile::new("flush");
    let written = records(10);
    let mut log = RunLogWriter::create(&tmp.0, CONFIG, 1 << 16).unwrap();
    for (i, r) in written.iter().enumerate() {
        append(&mut log, r);
        if i % 7 == 0 {
            log.flush_async().unwrap();
        }
        if i % 11 == 0 {
            log.flush().unwrap();
        }
    }
    log.flush().unwrap();
    log.flush().unwrap();
    drop(log);
    assert_identical(&read_file(&tmp.0).0, &written);
}

// ---- Drain marks ----

/// Offset of drain mark `n` (0-based, counting drain marks only) in a log of `written`.
fn drain_mark_at(written: &[Record], n: usize) -> (usize, usize) {
    let i = written
        .iter()
        .enumerate()
        .filter(|(_, r)| matches!(r, Record::Drain { .. }))
        .nth(n)
        .expect("that many drain marks")
        .0;
    let at = offsets(written);
    (i, at[i])
}

/// Rewrites the record at `at` with kind `code` and a matching CRC, as a writer of a later
/// format with a 16-byte record of that code would have.
fn recode(buf: &mut [u8], at: usize, code: u32) {
    buf[at..at + 4].copy_from_slice(&code.to_le_bytes());
    let crc = crate::format::record_crc(&buf[at..at + 16]);
    buf[at + 4..at + 8].copy_from_slice(&crc.to_le_bytes());
}

#[test]
fn a_drain_mark_round_trips_as_its_16_documented_bytes() {
    let tmp = TempFile::new("drain");
    // Alone, first, two in a row, between samples, and stamps at both ends of u64.
    let mut written: Vec<Record> = [0, u64::MAX, 1, drain_ns(7)]
        .into_iter()
        .map(|receive_ns| Record::Drain { receive_ns })
        .collect();
    written.splice(2..2, tick_records(5));
    written.extend(tick_records(6));
    let log = write_log(&tmp.0, &written, 1 << 16);
    let used = log.used_bytes() as usize;
    drop(log);
    let at = offsets(&written);
    assert_eq!(used, at[at.len() - 1]);

    let (read, end) = read_file(&tmp.0);
    assert_identical(&read, &written);
    assert_eq!(
        end,
        End::Clean {
            offset: used as u64
        }
    );
    for (r, w) in read.iter().zip(&written) {
        if let Record::Drain { .. } = w {
            assert_eq!(r, w, "a drain mark compares equal to the one appended");
        }
    }

    // On disk as the layout says: code 4, CRC32 of bytes +0..+4 and +8..+16, stamp; the next
    // record right after it.
    let buf = std::fs::read(&tmp.0).unwrap();
    let mut marks = 0;
    for (i, w) in written.iter().enumerate() {
        let Record::Drain { receive_ns } = *w else {
            continue;
        };
        marks += 1;
        let bytes = &buf[at[i]..at[i + 1]];
        assert_eq!(bytes.len(), 16);
        assert_eq!(bytes[0..4], 4u32.to_le_bytes());
        assert_eq!(bytes[8..16], receive_ns.to_le_bytes());
        let mut crc = crc32fast::Hasher::new();
        crc.update(&bytes[0..4]);
        crc.update(&bytes[8..16]);
        assert_eq!(bytes[4..8], crc.finalize().to_le_bytes());
    }
    assert_eq!(marks, 6);
    assert!(
        buf[used..].iter().all(|&b| b == 0),
        "nothing past the last mark"
    );
}

#[test]
fn a_file_cut_anywhere_in_a_drain_mark_keeps_the_prefix_and_reports_a_torn_tail() {
    // The mark first (right after the header) and after a tick's samples.
    for written in [vec![Record::Drain { receive_ns: 9 }], records(2)] {
        let buf = log_bytes("drain-cut", &written);
        let (i, start) = drain_mark_at(&written, written.len().div_ceil(PER_TICK) - 1);
        assert_eq!(i, written.len() - 1);
        assert_eq!(buf.len(), start + 16);
        for cut in start + 1..start + 16 {
            let (read, stop) = scan(&buf[..cut]);
            assert_identical(&read, &written[..i]);
            assert_eq!(
                stop,
                End::TornTail {
                    offset: start as u64,
                    defect: Defect::Truncated {
                        missing_bytes: start + 16 - cut
                    }
                },
                "cut at {cut}"
            );
        }
    }
}

#[test]
fn a_damaged_drain_mark_is_corrupt_before_data_and_a_torn_tail_at_the_end() {
    let written = records(3);
    let buf = log_bytes("drain-flip", &written);
    for (n, followed_by_data) in [(1, true), (2, false)] {
        let (i, start) = drain_mark_at(&written, n);
        assert_eq!(i + 1 < written.len(), followed_by_data);
        // Every single bit, and every whole byte.
        let flips = (0..16).flat_map(|byte| {
            (0..8)
                .map(|b| 1u8 << b)
                .chain([0xff])
                .map(move |m| (byte, m))
        });
        for (byte, mask) in flips {
            let mut damaged = buf.clone();
            damaged[start + byte] ^= mask;
            let (read, stop) = scan(&damaged);
            assert_identical(&read, &written[..i]);
            let code = u32::from_le_bytes(damaged[start..start + 4].try_into().unwrap());
            let (offset, defect) = match stop {
                End::Corrupt { offset, defect } if followed_by_data => (offset, defect),
                End::TornTail { offset, defect } if !followed_by_data => (offset, defect),
                _ => panic!("mark {n}, byte {byte} ^ {mask:#04x}: {stop:?}"),
            };
            assert_eq!(offset, start as u64, "mark {n}, byte {byte} ^ {mask:#04x}");
            if byte < 4 {
                // A code 4 with a bit or a byte off is no code at all (never 1, 2 or 3).
                assert_eq!(
                    defect,
                    Defect::UnknownKind { code },
                    "mark {n}, byte {byte} ^ {mask:#04x}"
                );
            } else {
                assert!(
                    matches!(defect, Defect::Checksum { .. }),
                    "mark {n}, byte {byte} ^ {mask:#04x}: {defect:?}"
                );
            }
        }
    }

    // The writer will not append over a damaged mark with data after it.
    let tmp = TempFile::new("drain-flip-append");
    let (_, start) = drain_mark_at(&written, 1);
    let mut damaged = buf.clone();
    damaged[start + 9] ^= 0x20;
    std::fs::write(&tmp.0, &damaged).unwrap();
    let e = RunLogWriter::open_append(&tmp.0).unwrap_err();
    assert!(
        matches!(e, RunLogError::Corrupt { offset, defect: Defect::Checksum { .. }, .. }
            if offset == start as u64),
        "{e}"
    );
    assert_eq!(std::fs::read(&tmp.0).unwrap(), damaged);
}

#[test]
fn an_unknown_record_code_5_is_unknown_kind_even_with_a_valid_crc() {
    let written = records(3);
    let buf = log_bytes("code5", &written);
    for (n, followed_by_data) in [(0, true), (2, false)] {
        let (i, start) = drain_mark_at(&written, n);
        let mut later = buf.clone();
        recode(&mut later, start, 5);
        let (read, stop) = scan(&later);
        assert_identical(&read, &written[..i]);
        let defect = Defect::UnknownKind { code: 5 };
        let offset = start as u64;
        if followed_by_data {
            assert_eq!(stop, End::Corrupt { offset, defect });
        } else {
            assert_eq!(stop, End::TornTail { offset, defect });
        }
        // The same through a file, and for the writer.
        let (read, stop_file) = read_bytes("code5-file", &later).unwrap();
        assert_eq!((read.len(), stop_file), (i, stop));
        let tmp = TempFile::new("code5-append");
        std::fs::write(&tmp.0, &later).unwrap();
        let resumed = RunLogWriter::open_append(&tmp.0);
        if followed_by_data {
            let e = resumed.unwrap_err();
            assert!(
                matches!(e, RunLogError::Corrupt { offset: o, defect: d, .. }
                    if o == offset && d == defect),
                "{e}"
            );
        } else {
            let (log, end) = resumed.unwrap();
            assert_eq!(end, stop);
            assert_eq!(log.used_bytes(), offset);
        }
    }
    // Code 4 with the same bytes is the drain mark again: only the code was unknown.
    let (_, start) = drain_mark_at(&written, 0);
    let mut again = buf.clone();
    recode(&mut again, start, 5);
    recode(&mut again, start, 4);
    assert_eq!(again, buf);
}

#[test]
fn open_append_after_a_torn_drain_mark_continues_right_before_it() {
    let first = records(2);
    let (i, torn_at) = drain_mark_at(&first, 1);
    assert_eq!(i, first.len() - 1);
    let rest: Vec<Record> = [first[i]].into_iter().chain(tick_records(2)).collect();
    let expected = [&first[..i], &rest[..]].concat();
    let full = log_bytes("drain-torn-src", &first);
    // The mark's first `k` bytes written, zeroed space after (a killed writer), or the file
    // ending there (cut short, so the writer grows it).
    for (k, cut) in (1..16).flat_map(|k| [(k, false), (k, true)]) {
        let case = format!("first {k} bytes, cut {cut}");
        let tmp = TempFile::new("drain-torn");
        let mut buf = full.clone();
        if cut {
            buf.truncate(torn_at + k);
        } else {
            buf[torn_at + k..].fill(0);
            buf.resize(buf.len() + 4096, 0);
        }
        std::fs::write(&tmp.0, &buf).unwrap();

        let (log, end) = RunLogWriter::open_append(&tmp.0).unwrap();
        assert!(
            matches!(end, End::TornTail { offset, .. } if offset == torn_at as u64),
            "{case}: {end:?}"
        );
        assert_eq!(log.used_bytes(), torn_at as u64, "{case}");
        drop(log);
        // Nothing of the torn mark is left: the log now ends cleanly right before it.
        let (read, end) = read_file(&tmp.0);
        assert_identical(&read, &first[..i]);
        assert_eq!(
            end,
            End::Clean {
                offset: torn_at as u64
            },
            "{case}"
        );

        let (mut log, end) = RunLogWriter::open_append(&tmp.0).unwrap();
        assert_eq!(
            end,
            End::Clean {
                offset: torn_at as u64
            },
            "{case}"
        );
        for r in &rest {
            append(&mut log, r);
        }
        let used = log.used_bytes();
        drop(log);
        let (read, end) = read_file(&tmp.0);
        assert_identical(&read, &expected);
        assert_eq!(end, End::Clean { offset: used }, "{case}");
    }
}

// ---- A writer killed by SIGKILL, without flushing ----
//
// The parent re-runs this test binary with only `sigkill_child` selected and the env var set;
// the child appends, says so on stdout, and is killed by the parent.

const CHILD_PATH_ENV: &str = "ADRC_RUNLOG_TEST_CHILD_PATH";
const CHILD_TICKS_ENV: &str = "ADRC_RUNLOG_TEST_CHILD_TICKS";

/// Not a test on its own: the child process of the SIGKILL tests (returns at once otherwise).
/// With `ticks` = 0 it appends for ever, reporting every 1 000 ticks; else it appends `ticks`
/// ticks, reports, and sleeps.
#[test]
fn sigkill_child() {
    let Ok(path) = std::env::var(CHILD_PATH_ENV) else {
        return;
    };
    let ticks: u64 = std::env::var(CHILD_TICKS_ENV).unwrap().parse().unwrap();
    // A small preallocation: the child grows the file too.
    let mut log = RunLogWriter::create(&path, CONFIG, 4096).unwrap();
    let mut out = std::io::stdout();
    for k in 0.. {
        for r in &tick_records(k) {
            append(&mut log, r);
        }
        if (ticks == 0 && (k + 1) % 1_000 == 0) || k + 1 == ticks {
            writeln!(out, "CHILD-APPENDED {}", k + 1).unwrap();
            out.flush().unwrap();
        }
        if k + 1 == ticks {
            loop {
                std::thread::sleep(std::time::Duration::from_secs(1));
            }
        }
    }
}

/// Runs the child, waits until it has appended at least `wait_for` ticks, SIGKILLs it.
fn run_and_kill(path: &Path, ticks: u64, wait_for: u64) -> u64 {
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args([
            "tests::sigkill_child",
            "--exact",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(CHILD_PATH_ENV, path)
        .env(CHILD_TICKS_ENV, ticks.to_string())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    // Lines come through a thread so that a silent child fails the test instead of hanging it.
    // (libtest may print the child's report right after "test tests::sigkill_child ... ".)
    let stdout = BufReader::new(child.stdout.take().unwrap());
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in stdout.lines().map_while(Result::ok) {
            if let Some((_, n)) = line.split_once("CHILD-APPENDED ") {
                if tx.send(n.parse::<u64>().unwrap()).is_err() {
                    break;
                }
            }
        }
    });
    let mut reported = 0;
    while reported < wait_for {
        match rx.recv_timeout(std::time::Duration::from_secs(60)) {
            Ok(n) => reported = n,
            Err(_) => break,
        }
    }
    child.kill().unwrap(); // SIGKILL
    let status = child.wait().unwrap();
    assert_eq!(status.signal(), Some(SIGKILL), "{status:?}");
    assert!(
        reported >= wait_for,
        "the child stopped reporting at {reported}"
    );
    reported
}

/// SIGKILL's number on Linux, every architecture.
const SIGKILL: i32 = 9;

#[test]
fn a_sigkilled_writer_leaves_every_record_it_appended() {
    let tmp = TempFile::new("sigkill");
    let ticks = 500;
    run_and_kill(&tmp.0, ticks, ticks);
    let (read, end) = read_file(&tmp.0);
    assert_identical(&read, &records(ticks));
    assert!(matches!(end, End::Clean { .. }), "{end:?}");
}

#[test]
fn a_writer_sigkilled_mid_stream_leaves_a_valid_prefix_that_can_be_continued() {
    let tmp = TempFile::new("sigkill-stream");
    let reported = run_and_kill(&tmp.0, 0, 20_000);
    let (read, end) = read_file(&tmp.0);
    assert!(
        read.len() as u64 >= PER_TICK as u64 * reported,
        "{} < {PER_TICK} × {reported}",
        read.len()
    );
    assert_identical(
        &read,
        &records(read.len().div_ceil(PER_TICK) as u64)[..read.len()],
    );
    assert!(
        matches!(end, End::Clean { .. } | End::TornTail { .. }),
        "{end:?}"
    );

    // As a restarted recorder does: a drain mark first (closing the drain the killed one may
    // have left open), then samples.
    let (mut log, resumed) = RunLogWriter::open_append(&tmp.0).unwrap();
    assert_eq!(resumed.offset(), end.offset());
    let more = [
        Record::Drain { receive_ns: 2 },
        Record::Estimate {
            sample: estimate(u64::MAX),
            receive_ns: 1,
        },
    ];
    for r in &more {
        append(&mut log, r);
    }
    drop(log);
    let (again, end) = read_file(&tmp.0);
    assert_identical(&again, &[read, more.to_vec()].concat());
    assert!(matches!(end, End::Clean { .. }), "{end:?}");
}
