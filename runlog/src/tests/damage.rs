//! The reader on damaged files: a last record cut anywhere or partly written is a torn tail
//! with the prefix kept, a flipped bit in the middle stops the reader there as corrupt.

use super::*;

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
