//! Damaged and foreign run logs: a log cut at any byte, or with a damaged record, exports every
//! valid record's rows and says what it dropped; a file that is not a run log of this format
//! is refused with the reason. Nothing panics.

mod common;

use std::collections::BTreeSet;
use std::sync::OnceLock;

use adrc_common::config::{Config, Law};
use adrc_log::export::{export, Export, ExportError, Options};
use adrc_log::replay::{replay, ReplayError};
use adrc_log::ticks_csv::read_ticks;
use adrc_monitor::record::TickRecord;
use adrc_runlog::{Defect, End, RunLogError};
use adrc_sim::LoopSample;
use common::{csv_line, short_config, TempDir};
use proptest::prelude::*;

/// A short in-process run (ticks 0..=50) and its log.
struct SimLog {
    config: Config,
    samples: Vec<LoopSample>,
    records: Vec<TickRecord>,
    ranges: Vec<std::ops::Range<usize>>,
    bytes: Vec<u8>,
}

fn sim_log() -> &'static SimLog {
    static LOG: OnceLock<SimLog> = OnceLock::new();
    LOG.get_or_init(|| {
        let config = short_config(0.05);
        let samples = common::samples(&config, Law::Adrc);
        let dir = TempDir::new("sim-log");
        let (ranges, bytes) = common::write_log(&dir.log(), &config, &samples, |_| 0);
        SimLog {
            records: common::simulated(&config, Law::Adrc),
            config,
            samples,
            ranges,
            bytes,
        }
    })
}

const NO_FIGURES: Options = Options {
    figures: false,
    mcap: false,
};

/// Exports `bytes` as a run directory's run.log.
fn export_bytes(bytes: &[u8]) -> (TempDir, Result<Export, ExportError>) {
    let dir = TempDir::new("bad");
    std::fs::write(dir.log(), bytes).unwrap();
    let done = export(dir.path(), NO_FIGURES);
    (dir, done)
}

/// The exported ticks.csv holds one row per State among the first `kept` records, which is
/// `simulate()`'s row when its Torque is among them too, and a row without torque otherwise.
fn check_rows(dir: &TempDir, kept: usize) {
    let log = sim_log();
    let mut states = Vec::new();
    let mut torques = BTreeSet::new();
    for s in &log.samples[..kept] {
        match s {
            LoopSample::State(x) => states.push(x.header.tick),
            LoopSample::Torque(x) => {
                torques.insert(x.header.tick);
            }
            _ => {}
        }
    }
    let rows = read_ticks(&dir.path().join("ticks.csv")).expect("a well-formed ticks.csv");
    let ticks: Vec<u64> = rows.iter().map(|r| r.tick).collect();
    assert_eq!(ticks, states, "one row per State kept");
    for row in &rows {
        if torques.contains(&row.tick) {
            assert_eq!(
                csv_line(row),
                csv_line(&log.records[row.tick as usize]),
                "tick {}",
                row.tick
            );
        } else {
            assert!(
                !row.has_torque(),
                "tick {} has no torque in the log",
                row.tick
            );
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    /// Cut at any byte: the header refused as such, or every complete record's rows exported
    /// and the cut reported (a cut at a record boundary is a shorter log, clean).
    #[test]
    fn a_log_cut_at_any_byte_exports_every_complete_record(at in any::<prop::sample::Index>()) {
        let log = sim_log();
        let cut = at.index(log.bytes.len() + 1);
        let (dir, done) = export_bytes(&log.bytes[..cut]);
        let header_bytes = log.ranges[0].start;
        let kept = log.ranges.iter().take_while(|r| r.end <= cut).count();
        match done {
            Err(ExportError::Replay(ReplayError::EmptyFile { .. })) => prop_assert_eq!(cut, 0),
            Err(ExportError::Replay(ReplayError::Open(e))) => {
                prop_assert!(cut > 0 && cut < header_bytes, "{e}");
                prop_assert!(e.to_string().contains("run.log"), "{e}");
            }
            Err(ExportError::Replay(ReplayError::NoSamples { .. })) => {
                prop_assert!(cut >= header_bytes && kept == 0);
            }
            Err(e) => prop_assert!(false, "unexpected error: {e}"),
            Ok(done) => {
                prop_assert!(kept > 0);
                prop_assert_eq!(done.log.records, kept as u64);
                if cut == log.ranges[kept - 1].end {
                    prop_assert_eq!(done.log.end, End::Clean { offset: cut as u64 });
                    prop_assert!(done.log.dropped().is_none());
                } else {
                    let offset = log.ranges[kept].start;
                    prop_assert!(
                        matches!(done.log.end, End::TornTail { offset: o, .. } if o == offset as u64),
                        "{:?}", done.log.end
                    );
                    prop_assert!(done.log.unread_bytes >= 1);
                    prop_assert!(done.log.unread_bytes <= (cut - offset) as u64);
                    let said = done.log.dropped().unwrap();
                    prop_assert!(said.contains(&format!("kept {kept} records")), "{said}");
                    prop_assert!(said.contains(&format!("at offset {offset}")), "{said}");
                }
                check_rows(&dir, kept);
            }
        }
    }
}

/// The log with byte `at` changed by `f`.
fn patched(at: usize, f: impl Fn(u8) -> u8) -> Vec<u8> {
    let mut bytes = sim_log().bytes.clone();
    bytes[at] = f(bytes[at]);
    bytes
}

/// Index of the record of `Torque(tick)`.
fn torque_record(tick: u64) -> usize {
    sim_log()
        .samples
        .iter()
        .position(|s| matches!(s, LoopSample::Torque(t) if t.header.tick == tick))
        .unwrap()
}

#[test]
fn a_damaged_record_is_corrupt_and_the_rows_before_it_are_exported() {
    let log = sim_log();
    let i = torque_record(20);
    let r = log.ranges[i].clone();
    for (what, at, defect) in [
        ("a sample byte", r.start + 40, "checksum"),
        ("the checksum", r.start + 5, "checksum"),
        ("the kind", r.start, "kind"),
    ] {
        let (dir, done) = export_bytes(&patched(at, |b| b ^ 0x5a));
        let done = done.unwrap_or_else(|e| panic!("{what}: {e}"));
        match (done.log.end, defect) {
            (
                End::Corrupt {
                    offset,
                    defect: Defect::Checksum { .. },
                },
                "checksum",
            )
            | (
                End::Corrupt {
                    offset,
                    defect: Defect::UnknownKind { .. },
                },
                "kind",
            ) => {
                assert_eq!(offset, r.start as u64, "{what}");
            }
            (end, _) => panic!("{what}: {end:?}"),
        }
        assert_eq!(done.log.records, i as u64, "{what}");
        // Up to the last non-zero byte (the last drain mark ends in its zero stamp).
        let end = log.bytes.iter().rposition(|&b| b != 0).unwrap() + 1;
        assert_eq!(done.log.unread_bytes, (end - r.start) as u64);
        let said = done.log.dropped().unwrap();
        assert!(said.contains("damaged record"), "{said}");
        check_rows(&dir, i);
    }
    // A damaged last record, with nothing after it, is the torn tail.
    let last = log.ranges.len() - 1;
    let (dir, done) = export_bytes(&patched(log.ranges[last].start + 9, |b| b ^ 1));
    let done = done.unwrap();
    assert!(
        matches!(done.log.end, End::TornTail { .. }),
        "{:?}",
        done.log.end
    );
    check_rows(&dir, last);
}

#[test]
fn foreign_and_empty_files_are_refused_with_the_reason() {
    let log = sim_log();
    let header_bytes = log.ranges[0].start;
    let reason = |bytes: &[u8]| match export_bytes(bytes).1 {
        Err(e) => e.to_string(),
        Ok(_) => panic!("exported"),
    };
    let other_version = {
        let mut b = log.bytes.clone();
        b[8..12].copy_from_slice(&2u32.to_le_bytes());
        b
    };
    match export_bytes(&other_version).1 {
        Err(ExportError::Replay(ReplayError::Open(RunLogError::FormatVersion {
            found: 2,
            ..
        }))) => {}
        other => panic!("{other:?}"),
    }
    assert!(reason(&other_version).contains("format version 2"));
    assert!(reason(b"tick,t,q0\n0,0,1\n").contains("is not a run log"));
    assert!(reason(b"").contains("is empty"));
    assert!(reason(&log.bytes[..header_bytes]).contains("no valid sample"));
    assert!(reason(&patched(header_bytes / 2, |b| b ^ 0x10)).contains("checksum"));
    // A missing log names its path.
    let dir = TempDir::new("no-log");
    let e = export(dir.path(), NO_FIGURES).unwrap_err().to_string();
    assert!(e.contains("run.log"), "{e}");
    // An invalid config in a valid header.
    let dir = TempDir::new("bad-config");
    let mut config = log.config.clone();
    config.scenario.period_s = -1.0;
    let text = config.to_toml_string();
    let mut w = adrc_runlog::RunLogWriter::create(dir.log(), &text, 1 << 12).unwrap();
    w.append_drain(0).unwrap();
    drop(w);
    let e = replay(&dir.log()).unwrap_err();
    assert!(matches!(e, ReplayError::Config { .. }), "{e}");
    assert!(e.to_string().contains("config in its header"), "{e}");
}

/// The exit status and output of `adrc-log args`.
fn cli(args: &[&std::ffi::OsStr]) -> (i32, String, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_adrc-log"))
        .args(args)
        .output()
        .expect("run adrc-log");
    (
        out.status.code().expect("exited"),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn the_cli_exits_0_1_or_2_and_says_why() {
    let log = sim_log();
    let export = |bytes: &[u8]| {
        let dir = TempDir::new("cli");
        std::fs::write(dir.log(), bytes).unwrap();
        let r = cli(&[
            "export".as_ref(),
            "--no-figures".as_ref(),
            dir.path().as_os_str(),
        ]);
        (dir, r)
    };

    let (dir, (code, out, err)) = export(&log.bytes);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.starts_with("law adrc: 51 ticks recorded (in-process mode)\n"),
        "{out}"
    );
    assert!(out.contains(&format!(
        "  wrote {}",
        dir.path().join("ticks.csv").display()
    )));
    assert!(out.contains("summary.json"), "{out}");
    assert!(err.is_empty(), "{err}");

    let cut = log.ranges[100].start + 7;
    let (dir, (code, _, err)) = export(&log.bytes[..cut]);
    assert_eq!(code, 1, "{err}");
    let want = format!(
        "kept 100 records; dropped the last 7 bytes at offset {}: torn last record",
        log.ranges[100].start
    );
    assert!(err.contains(&want), "{err}");
    assert!(err.contains("damaged") && err.contains("exported"), "{err}");
    // Ticks 0..=24 complete (4 records a tick), State(25) cut.
    assert_eq!(read_ticks(&dir.path().join("ticks.csv")).unwrap().len(), 25);

    let mut other_version = log.bytes.clone();
    other_version[8] = 9;
    for (bytes, why) in [
        (&other_version[..], "format version 9"),
        (&b"not a log"[..], "is not a run log"),
        (&b""[..], "is empty"),
        (&log.bytes[..log.ranges[0].start], "no valid sample"),
        (&log.bytes[..40], "ends inside its header"),
    ] {
        let (dir, (code, out, err)) = export(bytes);
        assert_eq!(code, 2, "{why}: {err}");
        assert!(err.starts_with("adrc-log: error: "), "{err}");
        assert!(err.contains(why) && err.contains("run.log"), "{why}: {err}");
        assert!(out.is_empty(), "{out}");
        assert!(!dir.path().join("ticks.csv").exists(), "{why}");
        assert!(!dir.path().join("summary.json").exists(), "{why}");
    }
    let (code, _, err) = cli(&["export".as_ref(), "/nonexistent/run".as_ref()]);
    assert_eq!(code, 2);
    assert!(err.contains("/nonexistent/run/run.log"), "{err}");
    // Usage errors are clap's (2 as well); --help is success.
    assert_eq!(cli(&["export".as_ref()]).0, 2);
    for args in [
        &["--help"][..],
        &["export", "--help"],
        &["summary", "--help"],
    ] {
        let args: Vec<&std::ffi::OsStr> = args.iter().map(|a| a.as_ref()).collect();
        let (code, out, _) = cli(&args);
        assert_eq!(code, 0);
        assert!(out.contains("Usage: adrc-log"), "{out}");
    }
}

#[test]
fn summary_writes_only_the_summary_and_export_draws_the_figures() {
    let log = sim_log();
    let dir = TempDir::new("cli-summary");
    std::fs::write(dir.log(), &log.bytes).unwrap();
    let (code, out, err) = cli(&["summary".as_ref(), dir.path().as_os_str()]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("ISE beta"), "{out}");
    let names = |dir: &TempDir| -> BTreeSet<String> {
        std::fs::read_dir(dir.path())
            .unwrap()
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .collect()
    };
    assert_eq!(
        names(&dir),
        ["run.log", "summary.json"].map(String::from).into()
    );
    let (code, out, err) = cli(&["export".as_ref(), dir.path().as_os_str()]);
    assert_eq!(code, 0, "{err}");
    let mut want: BTreeSet<String> = ["run.log", "summary.json", "ticks.csv"]
        .map(String::from)
        .into();
    want.extend(adrc_figures::RUN_FILES.map(String::from));
    assert_eq!(names(&dir), want);
    assert_eq!(out.matches("  wrote ").count(), 6, "{out}");
}
