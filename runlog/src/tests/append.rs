//! The writer: growing past its preallocation, continuing a log (`open_append`) over a torn
//! tail or after a clean end, one writer at a time, and flushing.

use super::*;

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
