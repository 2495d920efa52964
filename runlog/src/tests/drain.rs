//! Drain marks, the 16-byte records closing a recorder's drain: their bytes, a cut or damaged
//! one, an unknown record code, and continuing right before a torn one. Apart because their
//! damage is judged differently before data and at the end.

use super::*;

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
