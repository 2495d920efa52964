//! The error type of this crate.

use std::path::PathBuf;

/// Everything that can go wrong while loading a run directory or rendering
/// its figures.
///
/// Every variant that concerns an input file names that file; CSV problems
/// also name the 1-based line number and the column (header name and
/// 1-based position), so a malformed run can be fixed without guessing.
#[derive(Debug, thiserror::Error)]
pub enum FigureError {
    /// A file could not be read, a directory could not be created or a PNG
    /// could not be written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or directory involved.
        path: PathBuf,
        /// The underlying I/O error.
        #[source]
        source: std::io::Error,
    },

    /// `ticks.csv` is empty: it has no header line.
    #[error("{}: the file is empty (no header line)", path.display())]
    EmptyFile {
        /// The CSV file.
        path: PathBuf,
    },

    /// `ticks.csv` has a header but no data rows.
    #[error("{}: the file has a header but no data rows", path.display())]
    NoRows {
        /// The CSV file.
        path: PathBuf,
    },

    /// A column that the figures need is absent from the CSV header.
    #[error("{}: line 1 (header): required column `{column}` is missing", path.display())]
    MissingColumn {
        /// The CSV file.
        path: PathBuf,
        /// The name of the missing column.
        column: String,
    },

    /// A column name that the figures need appears more than once in the
    /// CSV header, so it is ambiguous which one to use.
    #[error(
        "{}: line 1 (header): column `{column}` appears more than once (positions {first} and {second})",
        path.display()
    )]
    DuplicateColumn {
        /// The CSV file.
        path: PathBuf,
        /// The duplicated column name.
        column: String,
        /// 1-based position of the first occurrence.
        first: usize,
        /// 1-based position of the second occurrence.
        second: usize,
    },

    /// A data row has fewer fields than needed to reach a required column.
    #[error(
        "{}: line {line}: row has {found} fields, but column `{column}` is field {position}",
        path.display()
    )]
    ShortRow {
        /// The CSV file.
        path: PathBuf,
        /// 1-based line number in the file.
        line: usize,
        /// Number of fields found on that line.
        found: usize,
        /// The first required column that is absent from the row.
        column: String,
        /// 1-based position of that column in the header.
        position: usize,
    },

    /// A field could not be parsed as the expected number type.
    #[error(
        "{}: line {line}, column `{column}` (field {position}): cannot parse {value:?} as {expected}",
        path.display()
    )]
    BadValue {
        /// The CSV file.
        path: PathBuf,
        /// 1-based line number in the file.
        line: usize,
        /// Header name of the column.
        column: String,
        /// 1-based position of the column.
        position: usize,
        /// The offending text (trimmed).
        value: String,
        /// What was expected, e.g. `"a floating-point number"`.
        expected: &'static str,
    },

    /// `summary.json` is not valid JSON.
    #[error("{}: invalid JSON: {source}", path.display())]
    Json {
        /// The JSON file.
        path: PathBuf,
        /// The parser error (it carries line and column).
        #[source]
        source: serde_json::Error,
    },

    /// A field of `summary.json` is missing or has the wrong type/shape.
    #[error("{}: field `{field}`: {problem}", path.display())]
    BadSummaryField {
        /// The JSON file.
        path: PathBuf,
        /// The field name (`"<root>"` when the document is not an object).
        field: String,
        /// What is wrong, e.g. `"missing"` or `"expected an array of 3 numbers"`.
        problem: String,
    },

    /// A [`Run`](crate::Run) handed to a render function is unusable, e.g.
    /// it has no samples or its series have different lengths.
    #[error("run `{law}` cannot be plotted: {problem}")]
    InvalidRun {
        /// The run's law name.
        law: String,
        /// What is wrong with it.
        problem: String,
    },

    /// The embedded font could not be loaded (should never happen).
    #[error("the embedded font `{0}` could not be loaded")]
    Font(&'static str),

    /// The plotting library failed while drawing or encoding a PNG.
    #[error("{}: drawing failed: {message}", path.display())]
    Plot {
        /// The PNG being produced.
        path: PathBuf,
        /// The plotting library's error message.
        message: String,
    },
}
