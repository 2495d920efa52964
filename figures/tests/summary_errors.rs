//! `read_summary` error reporting: every message names the file and the field.

mod common;

use adrc_figures::{read_summary, FigureError};
use common::{synthetic_run, write_summary, TempDir};

#[test]
fn reads_back_what_the_run_holds_and_ignores_other_fields() {
    let tmp = TempDir::new("summary-ok");
    let run = synthetic_run("adrc", 0.5, 0.01);
    write_summary(tmp.path(), &run);
    let info = read_summary(tmp.path()).expect("read");
    assert_eq!(info.law, "adrc");
    assert_eq!(info.ticks, run.ticks);
    assert_eq!(info.period_s, 0.01);
    assert_eq!(info.ise_beta, run.ise_beta);
    assert_eq!(info.ise_omega_e, run.ise_omega_e);
    assert_eq!(info.torque_limit_nm, run.torque_limit_nm);
}

#[test]
fn a_missing_file_names_the_path() {
    let tmp = TempDir::new("summary-none");
    let err = read_summary(tmp.path()).unwrap_err();
    assert!(matches!(&err, FigureError::Io { path, .. } if path.ends_with("summary.json")));
    assert!(err.to_string().contains("summary.json"), "{err}");
}

#[test]
fn summary_errors_name_the_field() {
    let tmp = TempDir::new("summary");
    let dir = tmp.path();
    write_summary(dir, &synthetic_run("adrc", 0.5, 0.01));
    let path = dir.join("summary.json");
    let original = std::fs::read_to_string(&path).expect("read");
    let check = |text: &str, field: &str| {
        std::fs::write(&path, text).expect("write");
        let err = read_summary(dir).unwrap_err();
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
    assert!(matches!(read_summary(dir), Err(FigureError::Json { .. })));

    // `null` (serde_json's encoding of a non-finite float) reads as NaN.
    let mut nulls = value;
    nulls["ise_beta"] = serde_json::Value::Null;
    std::fs::write(&path, nulls.to_string()).expect("write");
    assert!(read_summary(dir).expect("read").ise_beta.is_nan());
}
