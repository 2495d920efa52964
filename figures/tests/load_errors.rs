//! `load_run` error reporting: every message names the file, and CSV
//! problems the line and the column.

mod common;

use std::path::Path;

use adrc_figures::{load_run, FigureError};
use common::{write_run, TempDir};

fn run_dir(tmp: &TempDir) -> std::path::PathBuf {
    let dir = tmp.path().join("run");
    write_run(&dir, "adrc", 0.5, 0.01);
    dir
}

fn edit_csv(dir: &Path, f: impl Fn(usize, Vec<String>) -> Vec<String>) {
    let path = dir.join("ticks.csv");
    let text = std::fs::read_to_string(&path).expect("read");
    let out: Vec<String> = text
        .lines()
        .enumerate()
        .map(|(i, l)| f(i, l.split(',').map(str::to_string).collect()).join(","))
        .collect();
    std::fs::write(&path, out.join("\n") + "\n").expect("write");
}

fn column_index(dir: &Path, name: &str) -> usize {
    let text = std::fs::read_to_string(dir.join("ticks.csv")).expect("read");
    let header = text.lines().next().expect("header");
    header.split(',').position(|c| c == name).expect("column")
}

#[test]
fn missing_column_is_named() {
    let tmp = TempDir::new("missing-col");
    let dir = run_dir(&tmp);
    let idx = column_index(&dir, "we2");
    edit_csv(&dir, |_, mut fields| {
        fields.remove(idx);
        fields
    });
    let err = load_run(&dir).unwrap_err();
    match &err {
        FigureError::MissingColumn { path, column } => {
            assert_eq!(column, "we2");
            assert!(path.ends_with("ticks.csv"));
        }
        other => panic!("unexpected error: {other}"),
    }
    let msg = err.to_string();
    assert!(msg.contains("`we2`") && msg.contains("ticks.csv"), "{msg}");
}

#[test]
fn missing_zeta_columns_are_named() {
    let tmp = TempDir::new("missing-zeta");
    let dir = run_dir(&tmp);
    // Drop everything after `flags` (zeta1..3 and the extra column).
    let flags = column_index(&dir, "flags");
    edit_csv(&dir, |_, mut fields| {
        fields.truncate(flags + 1);
        fields
    });
    let err = load_run(&dir).unwrap_err();
    assert!(
        matches!(&err, FigureError::MissingColumn { column, .. } if column == "zeta1"),
        "{err}"
    );
}

#[test]
fn columns_are_found_by_name_in_any_order() {
    let tmp = TempDir::new("order");
    let dir = run_dir(&tmp);
    let reference = load_run(&dir).expect("load");
    // Reverse every line's fields.
    edit_csv(&dir, |_, mut fields| {
        fields.reverse();
        fields
    });
    let shuffled = load_run(&dir).expect("load reversed");
    assert_eq!(reference, shuffled);
}

#[test]
fn bad_value_names_line_and_column() {
    let tmp = TempDir::new("bad-value");
    let dir = run_dir(&tmp);
    let idx = column_index(&dir, "torque2");
    edit_csv(&dir, |i, mut fields| {
        if i == 5 {
            fields[idx] = "1.2.3".to_string();
        }
        fields
    });
    let err = load_run(&dir).unwrap_err();
    match &err {
        FigureError::BadValue {
            line,
            column,
            position,
            value,
            ..
        } => {
            assert_eq!(*line, 6);
            assert_eq!(column, "torque2");
            assert_eq!(*position, idx + 1);
            assert_eq!(value, "1.2.3");
        }
        other => panic!("unexpected error: {other}"),
    }
    let msg = err.to_string();
    assert!(msg.contains("line 6") && msg.contains("torque2") && msg.contains("ticks.csv"));
}

#[test]
fn bad_flags_and_tick_are_reported() {
    let tmp = TempDir::new("bad-flags");
    let dir = run_dir(&tmp);
    let idx = column_index(&dir, "flags");
    edit_csv(&dir, |i, mut fields| {
        if i == 3 {
            fields[idx] = "-1".to_string();
        }
        fields
    });
    let err = load_run(&dir).unwrap_err();
    assert!(
        matches!(&err, FigureError::BadValue { line: 4, column, .. } if column == "flags"),
        "{err}"
    );
}

#[test]
fn short_row_is_reported() {
    let tmp = TempDir::new("short-row");
    let dir = run_dir(&tmp);
    let idx = column_index(&dir, "dist1");
    edit_csv(&dir, |i, mut fields| {
        if i == 10 {
            fields.truncate(idx);
        }
        fields
    });
    let err = load_run(&dir).unwrap_err();
    match &err {
        FigureError::ShortRow {
            line,
            column,
            found,
            ..
        } => {
            assert_eq!(*line, 11);
            assert_eq!(column, "dist1");
            assert_eq!(*found, idx);
        }
        other => panic!("unexpected error: {other}"),
    }
}

#[test]
fn non_finite_values_and_blank_lines_are_accepted() {
    let tmp = TempDir::new("nan");
    let dir = run_dir(&tmp);
    let idx = column_index(&dir, "we1");
    edit_csv(&dir, |i, mut fields| {
        if i == 2 {
            fields[idx] = "NaN".to_string();
        }
        if i == 3 {
            fields[idx] = "-inf".to_string();
        }
        fields
    });
    let path = dir.join("ticks.csv");
    let text = std::fs::read_to_string(&path).expect("read");
    std::fs::write(&path, text.replace('\n', "\r\n") + "\r\n\r\n").expect("write");
    let run = load_run(&dir).expect("load");
    assert!(run.we[0][1].is_nan());
    assert_eq!(run.we[0][2], f64::NEG_INFINITY);
    assert_eq!(run.len(), 51);
}

#[test]
fn empty_and_header_only_csv() {
    let tmp = TempDir::new("empty");
    let dir = run_dir(&tmp);
    let path = dir.join("ticks.csv");
    std::fs::write(&path, "").expect("write");
    assert!(matches!(load_run(&dir), Err(FigureError::EmptyFile { .. })));
    std::fs::write(&path, common::HEADER.to_string() + "\n").expect("write");
    assert!(matches!(load_run(&dir), Err(FigureError::NoRows { .. })));
}

#[test]
fn duplicate_column_is_reported() {
    let tmp = TempDir::new("dup");
    let dir = run_dir(&tmp);
    edit_csv(&dir, |i, mut fields| {
        let extra = if i == 0 { "t" } else { "0" };
        fields.push(extra.to_string());
        fields
    });
    let err = load_run(&dir).unwrap_err();
    assert!(
        matches!(&err, FigureError::DuplicateColumn { column, first: 2, .. } if column == "t"),
        "{err}"
    );
}

#[test]
fn missing_files_name_the_path() {
    let tmp = TempDir::new("no-files");
    let err = load_run(tmp.path()).unwrap_err();
    assert!(matches!(&err, FigureError::Io { path, .. } if path.ends_with("ticks.csv")));
    assert!(err.to_string().contains("ticks.csv"), "{err}");

    let dir = run_dir(&tmp);
    std::fs::remove_file(dir.join("summary.json")).expect("rm");
    let err = load_run(&dir).unwrap_err();
    assert!(err.to_string().contains("summary.json"), "{err}");
}

#[test]
fn summary_errors_name_the_field() {
    let tmp = TempDir::new("summary");
    let dir = run_dir(&tmp);
    let path = dir.join("summary.json");
    let original = std::fs::read_to_string(&path).expect("read");
    let check = |text: &str, field: &str| {
        std::fs::write(&path, text).expect("write");
        let err = load_run(&dir).unwrap_err();
        match &err {
            FigureError::BadSummaryField { field: f, path, .. } => {
                assert_eq!(f, field, "{err}");
                assert!(path.ends_with("summary.json"));
            }
            other => panic!("unexpected error for {field}: {other}"),
        }
    };
    let value: serde_json::Value = serde_json::from_str(&original).expect("json");
    let mut without = value.clone();
    without.as_object_mut().map(|o| o.remove("ise_beta"));
    check(&without.to_string(), "ise_beta");
    let mut short = value.clone();
    short["torque_limit_nm"] = serde_json::json!([1.0, 2.0]);
    check(&short.to_string(), "torque_limit_nm");
    let mut wrong = value.clone();
    wrong["ise_omega_e"] = serde_json::json!([1.0, "x", 2.0]);
    check(&wrong.to_string(), "ise_omega_e[1]");
    let mut law = value.clone();
    law["law"] = serde_json::json!(3);
    check(&law.to_string(), "law");
    check("[1, 2]", "<root>");

    std::fs::write(&path, "{ \"law\": ").expect("write");
    assert!(matches!(load_run(&dir), Err(FigureError::Json { .. })));

    // `null` (serde_json's encoding of a non-finite float) reads as NaN.
    let mut nulls = value;
    nulls["ise_beta"] = serde_json::Value::Null;
    std::fs::write(&path, nulls.to_string()).expect("write");
    assert!(load_run(&dir).expect("load").ise_beta.is_nan());
}
