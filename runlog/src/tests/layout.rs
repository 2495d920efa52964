//! The layout of the format: header and record bytes as documented, a bit-identical round
//! trip, and a header of another format or layout refused. What every other test relies on.

use super::*;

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
