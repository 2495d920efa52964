//! The error type of this crate.

use std::path::PathBuf;

/// Everything that can go wrong while reading a run's summary or rendering
/// its figures.
///
/// Every variant that concerns a file names that file (and, for
/// `summary.json`, the field), so a malformed run can be fixed without
/// guessing.
#[derive(Debug, thiserror::Error)]
pub enum FigureError {
    /// `summary.json` could not be read, a directory could not be created or
    /// a PNG could not be written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or directory involved.
        path: PathBuf,
        /// The underlying I/O error.
        #[source]
        source: std::io::Error,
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
