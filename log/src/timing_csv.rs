//! `timing.csv`, the per-tick time stamps and durations of a multi-process run (CLOCK_MONOTONIC,
//! ns; empty where unknown): the workspace's writer of it. The columns are
//! `adrc_monitor::timing::TIMING_HEADER`, a row is a `TimingRow` in its own text form
//! (`TimingRow::write_csv`).

use std::io::{self, Write};
use std::path::Path;

use adrc_monitor::timing::{TimingRow, TIMING_HEADER};

use crate::files::{write_atomically, WriteError};

/// `timing.csv` in a run directory.
pub const TIMING_FILE: &str = adrc_monitor::timing::TIMING_FILE;

/// Writes `rows` as the `timing.csv` at `path`: the header, then one line per row, atomically.
///
/// # Errors
/// [`WriteError`] naming the file.
pub fn write_timing<'a>(
    path: &Path,
    rows: impl IntoIterator<Item = &'a TimingRow>,
) -> Result<(), WriteError> {
    write_atomically(path, |w| write_timing_to(w, rows))
}

/// Writes the header and `rows` to `out` (what [`write_timing`] puts in the file).
///
/// # Errors
/// `out`'s.
pub fn write_timing_to<'a, W: Write>(
    out: &mut W,
    rows: impl IntoIterator<Item = &'a TimingRow>,
) -> io::Result<()> {
    writeln!(out, "{TIMING_HEADER}")?;
    for r in rows {
        r.write_csv(out)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_then_one_line_a_row() {
        let row = TimingRow {
            tick: 3,
            state_publish_ns: 100,
            loop_latency_ns: Some(7),
            ..TimingRow::default()
        };
        let mut buf = Vec::new();
        write_timing_to(&mut buf, [&row, &row]).unwrap();
        let text = String::from_utf8(buf).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(
            lines,
            [TIMING_HEADER, "3,100,,,,,7,,,,0", "3,100,,,,,7,,,,0"]
        );
    }
}
