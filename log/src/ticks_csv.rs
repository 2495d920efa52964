//! `ticks.csv`, the per-tick file of a run: the workspace's one writer ([`write_ticks`]) and
//! one reader ([`read_ticks`]) of it, so that what is written and what is read back cannot
//! drift apart. The columns are `adrc_common::ticks_csv`'s; a row is a
//! [`TickRecord`] in its own text form (`TickRecord::write_csv`, floats in shortest
//! round-trip form, so a row reads back bit for bit).
//!
//! A run with a hot standby adds two columns at the end of each row
//! (`adrc_common::ticks_csv::STANDBY_COLUMNS`: `torque_from`, `estimate_from`, each `a`, `b` or
//! empty); whether a file has them is decided once, for the whole file, by whether the run log
//! shows a standby ([`Recorder::has_standby`](adrc_monitor::recorder::Recorder::has_standby)),
//! so a run without one writes `sim`'s bytes.
//!
//! The reader reads exactly what the writer writes and refuses anything else, naming the
//! line: the header line first and only once, then complete rows of the 36 columns (each a
//! number of its column's type; 38 after the standby header, the last two `a`, `b` or empty),
//! every line ending with a newline. A file cut short by a killed writer, edited by hand or
//! from another layout is an error, not a partial read.

use std::io::{self, Write};
use std::path::{Path, PathBuf};

use adrc_common::replica::Replica;
use adrc_common::ticks_csv::{header, standby_header, COLUMNS, STANDBY_COLUMNS};
use adrc_monitor::record::TickRecord;
use adrc_monitor::recorder::LiveRow;

use crate::files::{write_atomically, WriteError};

/// `ticks.csv` in a run directory.
pub const TICKS_FILE: &str = "ticks.csv";

/// Writes `rows` as the `ticks.csv` at `path`: the header, then one line per row, atomically
/// (a temporary file renamed over `path`).
///
/// # Errors
/// [`WriteError`] naming the file.
pub fn write_ticks<'a>(
    path: &Path,
    rows: impl IntoIterator<Item = &'a TickRecord>,
) -> Result<(), WriteError> {
    write_atomically(path, |w| write_ticks_to(w, rows))
}

/// Writes the header and `rows` to `out` (what [`write_ticks`] puts in the file).
///
/// # Errors
/// `out`'s.
pub fn write_ticks_to<'a, W: Write>(
    out: &mut W,
    rows: impl IntoIterator<Item = &'a TickRecord>,
) -> io::Result<()> {
    writeln!(out, "{}", header())?;
    for r in rows {
        r.write_csv(out)?;
    }
    Ok(())
}

/// Writes `rows` as the `ticks.csv` at `path`, atomically: with the standby columns when
/// `standby` (the run has a standby), else exactly as [`write_ticks`].
///
/// # Errors
/// [`WriteError`] naming the file.
pub fn write_rows(path: &Path, rows: &[LiveRow], standby: bool) -> Result<(), WriteError> {
    write_atomically(path, |w| write_rows_to(w, rows, standby))
}

/// Writes the header and `rows` to `out` (what [`write_rows`] puts in the file).
///
/// # Errors
/// `out`'s.
pub fn write_rows_to<W: Write>(out: &mut W, rows: &[LiveRow], standby: bool) -> io::Result<()> {
    if !standby {
        return write_ticks_to(out, rows.iter().map(|r| &r.record));
    }
    writeln!(out, "{}", standby_header())?;
    let letter = |r: Option<Replica>| r.map_or("", Replica::letter);
    for r in rows {
        r.record.write_csv_fields(out)?;
        writeln!(
            out,
            ",{},{}",
            letter(r.torque_from),
            letter(r.estimate_from)
        )?;
    }
    Ok(())
}

/// What is wrong with one line of a `ticks.csv`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LineProblem {
    /// The line does not have one field per column.
    Columns {
        /// Fields found.
        found: usize,
    },
    /// A field is not a number of its column's type.
    BadValue {
        /// The column's name.
        column: &'static str,
        /// Its 1-based position.
        position: usize,
        /// The text found.
        value: String,
    },
    /// The header again, after the first line.
    SecondHeader,
    /// The file ends inside this line (no newline after it): a writer cut short.
    NoNewline,
    /// The line is not UTF-8 text.
    NotUtf8,
}

impl std::fmt::Display for LineProblem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LineProblem::Columns { found } => write!(
                f,
                "{found} fields, expected {} ({} after the standby header)",
                COLUMNS.len(),
                COLUMNS.len() + STANDBY_COLUMNS.len()
            ),
            LineProblem::BadValue {
                column,
                position,
                value,
            } => write!(
                f,
                "column `{column}` (field {position}) is not {}: {value:?}",
                expected(column)
            ),
            LineProblem::SecondHeader => write!(f, "a second header"),
            LineProblem::NoNewline => {
                write!(f, "incomplete: the file ends inside it (no newline)")
            }
            LineProblem::NotUtf8 => write!(f, "not UTF-8 text"),
        }
    }
}

/// Why a `ticks.csv` could not be read.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// The file could not be read.
    #[error("cannot read {}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        #[source]
        source: io::Error,
    },
    /// The file is empty: not even the header.
    #[error("{}: the file is empty (no header line)", path.display())]
    Empty {
        /// The file.
        path: PathBuf,
    },
    /// Line 1 is not a header of `adrc_common::ticks_csv` (with or without the standby
    /// columns).
    #[error("{}: line 1 is not the ticks.csv header: {problem}", path.display())]
    Header {
        /// The file.
        path: PathBuf,
        /// How it differs.
        problem: String,
    },
    /// A data line is not a row.
    #[error("{}: line {line}: {problem}", path.display())]
    Line {
        /// The file.
        path: PathBuf,
        /// 1-based line number (the header is line 1).
        line: usize,
        /// What is wrong.
        problem: LineProblem,
    },
}

/// Reads the `ticks.csv` at `path`: one [`TickRecord`] per row, in file order (row i is line
/// i + 2). A header without rows is an empty run (no records).
///
/// # Errors
/// [`ReadError`] naming the file and, for its content, the line.
pub fn read_ticks(path: &Path) -> Result<Vec<TickRecord>, ReadError> {
    let bytes = std::fs::read(path).map_err(|source| ReadError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_ticks(&bytes, path)
}

/// Parses the bytes of a `ticks.csv` (`path` only names it in errors); see [`read_ticks`].
///
/// # Errors
/// [`ReadError`] other than [`ReadError::Io`].
pub fn parse_ticks(bytes: &[u8], path: &Path) -> Result<Vec<TickRecord>, ReadError> {
    let line_error = |line: usize, problem: LineProblem| ReadError::Line {
        path: path.to_path_buf(),
        line,
        problem,
    };
    let text = std::str::from_utf8(bytes).map_err(|e| {
        let line = 1 + bytes[..e.valid_up_to()]
            .iter()
            .filter(|&&b| b == b'\n')
            .count();
        line_error(line, LineProblem::NotUtf8)
    })?;
    if text.is_empty() {
        return Err(ReadError::Empty {
            path: path.to_path_buf(),
        });
    }
    let complete = text.ends_with('\n');
    let lines: Vec<&str> = text.split_terminator('\n').collect();
    let last = lines.len();
    let standby = lines[0] == standby_header();
    let expected_header = if standby { standby_header() } else { header() };
    let check_complete = |line: usize| {
        if line == last && !complete {
            Err(line_error(line, LineProblem::NoNewline))
        } else {
            Ok(())
        }
    };
    if lines[0] != expected_header {
        return Err(ReadError::Header {
            path: path.to_path_buf(),
            problem: header_problem(lines[0]),
        });
    }
    check_complete(1)?;
    let mut records = Vec::with_capacity(last - 1);
    for (i, text) in lines.iter().enumerate().skip(1) {
        let line = i + 1;
        check_complete(line)?;
        if *text == header() || *text == standby_header() {
            return Err(line_error(line, LineProblem::SecondHeader));
        }
        records.push(parse_row(text, standby).map_err(|p| line_error(line, p))?);
    }
    Ok(records)
}

/// One data line as a record (of a file with the standby columns when `standby`), or what is
/// wrong with it.
fn parse_row(line: &str, standby: bool) -> Result<TickRecord, LineProblem> {
    let fields: Vec<&str> = line.split(',').collect();
    let extra = if standby { STANDBY_COLUMNS.len() } else { 0 };
    if fields.len() != COLUMNS.len() + extra {
        return Err(LineProblem::Columns {
            found: fields.len(),
        });
    }
    let columns = COLUMNS.iter().chain(&STANDBY_COLUMNS[..extra]);
    for (i, (field, &column)) in fields.iter().zip(columns).enumerate() {
        let ok = match column {
            "tick" => field.parse::<u64>().is_ok(),
            "flags" => field.parse::<u32>().is_ok(),
            "torque_from" | "estimate_from" => matches!(*field, "" | "a" | "b"),
            _ => field.parse::<f64>().is_ok(),
        };
        if !ok {
            return Err(LineProblem::BadValue {
                column,
                position: i + 1,
                value: (*field).to_string(),
            });
        }
    }
    // Every field is well formed, so this reads it; were the two ever to disagree, the row is
    // still refused rather than misread.
    let signals = if standby {
        &line[..line.len() - fields[COLUMNS.len()..].join(",").len() - 1]
    } else {
        line
    };
    TickRecord::parse_csv(signals).ok_or(LineProblem::Columns {
        found: fields.len(),
    })
}

/// What a column's fields must be.
fn expected(column: &str) -> &'static str {
    match column {
        "tick" => "a non-negative integer (u64)",
        "flags" => "a non-negative integer (u32)",
        "torque_from" | "estimate_from" => "`a`, `b` or empty",
        _ => "a floating-point number",
    }
}

/// How a first line differs from the header.
fn header_problem(found: &str) -> String {
    let names: Vec<&str> = found.split(',').collect();
    if let Some((i, (got, want))) = names
        .iter()
        .zip(COLUMNS)
        .enumerate()
        .find(|(_, (got, want))| *got != want)
    {
        return format!("column {} is `{got}`, expected `{want}`", i + 1);
    }
    format!(
        "{} columns, expected {} (or {} ending {})",
        names.len(),
        COLUMNS.len(),
        COLUMNS.len() + STANDBY_COLUMNS.len(),
        STANDBY_COLUMNS.join(",")
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_header_problem_names_the_first_difference() {
        assert_eq!(
            header_problem("tick,t,q1"),
            "column 3 is `q1`, expected `q0`"
        );
        assert_eq!(
            header_problem("tick,t"),
            "2 columns, expected 36 (or 38 ending torque_from,estimate_from)"
        );
        let extra = header() + ",extra";
        assert_eq!(
            header_problem(&extra),
            "37 columns, expected 36 (or 38 ending torque_from,estimate_from)"
        );
    }
}
