//! The `ticks.csv` writer and reader: rows come back bit for bit, and whatever is not a file the
//! writer wrote is refused with the file and the line named.

mod common;

use std::path::Path;

use adrc_common::config::Law;
use adrc_log::ticks_csv::{parse_ticks, read_ticks, write_ticks, LineProblem, ReadError};
use adrc_monitor::record::TickRecord;
use common::{short_config, simulated, TempDir};

fn records() -> Vec<TickRecord> {
    simulated(&short_config(0.01), Law::Adrc)
}

/// The written file's lines, edited by `f` (line index, fields), joined again with newlines.
fn edited(f: impl Fn(usize, &mut Vec<String>)) -> Vec<u8> {
    let mut bytes = Vec::new();
    adrc_log::ticks_csv::write_ticks_to(&mut bytes, &records()).unwrap();
    let text = String::from_utf8(bytes).unwrap();
    let lines: Vec<String> = text
        .lines()
        .enumerate()
        .map(|(i, l)| {
            let mut fields: Vec<String> = l.split(',').map(str::to_string).collect();
            f(i, &mut fields);
            fields.join(",")
        })
        .collect();
    (lines.join("\n") + "\n").into_bytes()
}

fn line_error(bytes: &[u8]) -> (usize, LineProblem, String) {
    match parse_ticks(bytes, Path::new("run/ticks.csv")) {
        Err(e @ ReadError::Line { .. }) => {
            let msg = e.to_string();
            let ReadError::Line { line, problem, .. } = e else {
                unreachable!()
            };
            assert!(msg.starts_with("run/ticks.csv: line "), "{msg}");
            (line, problem, msg)
        }
        other => panic!("expected a line error, got {other:?}"),
    }
}

#[test]
fn rows_read_back_bit_for_bit_with_nan_and_infinity() {
    let dir = TempDir::new("csv-rt");
    let mut rows = records();
    rows[2].torque_nm = [f64::NAN; 3];
    rows[3].omega_rad_s[1] = f64::NEG_INFINITY;
    rows[4].q[0] = -0.0;
    let path = dir.path().join("ticks.csv");
    write_ticks(&path, &rows).unwrap();
    let back = read_ticks(&path).unwrap();
    assert_eq!(back.len(), rows.len());
    for (a, b) in back.iter().zip(&rows) {
        assert_eq!(common::csv_line(a), common::csv_line(b));
    }
    assert!(back[2].torque_nm[0].is_nan() && !back[2].has_torque());
    assert_eq!(back[4].q[0].to_bits(), (-0.0f64).to_bits());
    // A header alone is an empty run.
    write_ticks(&path, &[]).unwrap();
    assert!(read_ticks(&path).unwrap().is_empty());
}

#[test]
fn a_missing_or_empty_file_is_named() {
    let dir = TempDir::new("csv-none");
    let path = dir.path().join("ticks.csv");
    let e = read_ticks(&path).unwrap_err();
    assert!(
        matches!(e, ReadError::Io { .. }) && e.to_string().contains("ticks.csv"),
        "{e}"
    );
    std::fs::write(&path, "").unwrap();
    let e = read_ticks(&path).unwrap_err();
    assert!(matches!(e, ReadError::Empty { .. }), "{e}");
    assert!(e.to_string().contains("empty"), "{e}");
}

#[test]
fn another_header_is_refused_with_the_first_difference() {
    let bytes = edited(|i, f| {
        if i == 0 {
            f.remove(21); // we2
        }
    });
    let e = parse_ticks(&bytes, Path::new("ticks.csv")).unwrap_err();
    let msg = e.to_string();
    assert!(matches!(e, ReadError::Header { .. }), "{msg}");
    assert!(
        msg.contains("line 1") && msg.contains("column 22 is `we3`, expected `we2`"),
        "{msg}"
    );
    // Reordered columns are another layout too.
    let bytes = edited(|_, f| f.reverse());
    assert!(matches!(
        parse_ticks(&bytes, Path::new("ticks.csv")),
        Err(ReadError::Header { .. })
    ));
}

#[test]
fn a_short_or_long_row_names_its_line() {
    let (line, problem, msg) = line_error(&edited(|i, f| {
        if i == 5 {
            f.truncate(29);
        }
    }));
    assert_eq!((line, problem), (6, LineProblem::Columns { found: 29 }));
    assert!(msg.contains("29 fields, expected 36"), "{msg}");
    let (line, problem, _) = line_error(&edited(|i, f| {
        if i == 2 {
            f.push("0".to_string());
        }
    }));
    assert_eq!((line, problem), (3, LineProblem::Columns { found: 37 }));
}

#[test]
fn a_bad_value_names_line_and_column() {
    let (line, problem, msg) = line_error(&edited(|i, f| {
        if i == 5 {
            f[24] = "1.2.3".to_string();
        }
    }));
    assert_eq!(line, 6);
    assert_eq!(
        problem,
        LineProblem::BadValue {
            column: "torque2",
            position: 25,
            value: "1.2.3".to_string()
        }
    );
    assert!(
        msg.contains("column `torque2` (field 25) is not a floating-point number: \"1.2.3\""),
        "{msg}"
    );
    let (line, problem, _) = line_error(&edited(|i, f| {
        if i == 3 {
            f[32] = "-1".to_string();
        }
    }));
    assert_eq!(line, 4);
    assert!(matches!(
        problem,
        LineProblem::BadValue {
            column: "flags",
            ..
        }
    ));
    let (_, problem, _) = line_error(&edited(|i, f| {
        if i == 1 {
            f[0] = "0.5".to_string();
        }
    }));
    assert!(matches!(
        problem,
        LineProblem::BadValue { column: "tick", .. }
    ));
}

#[test]
fn a_second_header_a_cut_last_line_and_non_utf8_are_named() {
    let header = adrc_common::ticks_csv::header();
    let mut bytes = edited(|_, _| {});
    bytes.extend(format!("{header}\n").bytes());
    let (line, problem, _) = line_error(&bytes);
    assert_eq!(problem, LineProblem::SecondHeader);
    assert_eq!(line, records().len() + 2);

    // A writer killed inside its last line.
    let mut bytes = edited(|_, _| {});
    bytes.truncate(bytes.len() - 10);
    let (line, problem, msg) = line_error(&bytes);
    assert_eq!(
        (line, problem),
        (records().len() + 1, LineProblem::NoNewline)
    );
    assert!(msg.contains("no newline"), "{msg}");
    // Even when the cut leaves a parseable line.
    let mut bytes = edited(|_, _| {});
    bytes.pop();
    assert_eq!(line_error(&bytes).1, LineProblem::NoNewline);
    // The header alone without its newline.
    let e = parse_ticks(header.as_bytes(), Path::new("t.csv")).unwrap_err();
    assert!(matches!(e, ReadError::Line { line: 1, .. }), "{e}");

    let mut bytes = edited(|_, _| {});
    let at = bytes.len() / 2;
    bytes[at] = 0xff;
    let (line, problem, _) = line_error(&bytes);
    assert_eq!(problem, LineProblem::NotUtf8);
    let want = 1 + bytes[..at].iter().filter(|&&b| b == b'\n').count();
    assert_eq!(line, want);

    // Windows line ends are not this file's.
    let crlf = String::from_utf8(edited(|_, _| {}))
        .unwrap()
        .replace('\n', "\r\n");
    assert!(parse_ticks(crlf.as_bytes(), Path::new("t.csv")).is_err());
}

#[test]
fn a_standby_file_reads_back_and_its_columns_are_checked() {
    use adrc_common::ticks_csv::standby_header;
    let header = standby_header();
    let mut text = format!("{header}\n");
    let plain = String::from_utf8(edited(|_, _| {})).unwrap();
    for (i, line) in plain.lines().skip(1).enumerate() {
        let served = ["a,a", "b,", ","][i % 3];
        text += &format!("{line},{served}\n");
    }
    let back = parse_ticks(text.as_bytes(), Path::new("ticks.csv")).unwrap();
    let want = parse_ticks(plain.as_bytes(), Path::new("ticks.csv")).unwrap();
    assert_eq!(back.len(), want.len());
    for (b, w) in back.iter().zip(&want) {
        assert_eq!(common::csv_line(b), common::csv_line(w));
    }
    // A replica is `a` or `b`.
    let bad = text.replacen(",b,\n", ",c,\n", 1);
    let (line, problem, msg) = line_error(bad.as_bytes());
    assert_eq!(line, 3);
    assert!(
        matches!(
            problem,
            LineProblem::BadValue {
                column: "torque_from",
                position: 37,
                ..
            }
        ),
        "{problem:?}"
    );
    assert!(msg.contains("is not `a`, `b` or empty"), "{msg}");
    // After the standby header every row has both columns.
    let short = text.replacen(",b,\n", "\n", 1);
    assert_eq!(
        line_error(short.as_bytes()).1,
        LineProblem::Columns { found: 36 }
    );
    // And a plain file's rows have none.
    let long = format!("{plain}{},a,a\n", plain.lines().nth(1).unwrap());
    assert_eq!(
        line_error(long.as_bytes()).1,
        LineProblem::Columns { found: 38 }
    );
}
