//! Comparing a run's outputs with a reference byte for byte, which is what the lockstep and
//! standby suites promise; a difference names its first line.

use std::fs;
use std::path::{Path, PathBuf};

/// Compares two files byte for byte; on a difference panics with the first differing line
/// (1-based) and both lines.
pub fn assert_same_bytes(actual: &Path, expected: &Path) {
    let a = fs::read(actual).unwrap_or_else(|e| panic!("cannot read {}: {e}", actual.display()));
    let b =
        fs::read(expected).unwrap_or_else(|e| panic!("cannot read {}: {e}", expected.display()));
    if a == b {
        return;
    }
    let (ta, tb) = (String::from_utf8_lossy(&a), String::from_utf8_lossy(&b));
    let (la, lb): (Vec<&str>, Vec<&str>) = (ta.lines().collect(), tb.lines().collect());
    let first = (0..la.len().max(lb.len()))
        .find(|&i| la.get(i) != lb.get(i))
        .unwrap_or(la.len().min(lb.len()));
    panic!(
        "{} ({} lines, {} bytes) differs from {} ({} lines, {} bytes); first difference at line {}:\n  \
         actual:   {}\n  expected: {}",
        actual.display(),
        la.len(),
        a.len(),
        expected.display(),
        lb.len(),
        b.len(),
        first + 1,
        la.get(first).unwrap_or(&"<end of file>"),
        lb.get(first).unwrap_or(&"<end of file>"),
    );
}

/// The `ticks.csv` at `ticks` of a run with a hot standby cut to the columns of a run without
/// one (it must end with the two standby columns, `adrc_common::ticks_csv::STANDBY_COLUMNS`),
/// written beside it as `ticks.signals.csv`, whose path is returned: what
/// [`assert_same_bytes`] compares with `sim`'s.
pub fn signal_columns(ticks: &Path) -> PathBuf {
    use adrc_common::ticks_csv::{standby_header, COLUMNS};
    let text = fs::read_to_string(ticks)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", ticks.display()));
    assert!(
        text.lines().next() == Some(standby_header().as_str()),
        "{} has not the standby columns: {:?}",
        ticks.display(),
        text.lines().next()
    );
    let mut cut = String::with_capacity(text.len());
    for line in text.lines() {
        let fields: Vec<&str> = line.split(',').collect();
        assert_eq!(
            fields.len(),
            COLUMNS.len() + 2,
            "{}: {line}",
            ticks.display()
        );
        cut += &fields[..COLUMNS.len()].join(",");
        cut.push('\n');
    }
    let path = ticks.with_file_name("ticks.signals.csv");
    fs::write(&path, cut).unwrap_or_else(|e| panic!("cannot write {}: {e}", path.display()));
    path
}
