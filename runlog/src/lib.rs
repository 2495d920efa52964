//! The run log: every sample the recorder receives, as raw fixed-layout records in one
//! preallocated, memory-mapped, append-only binary file of the run directory (issue 9).
//!
//! * [`RunLogWriter`]: creates a log ([`RunLogWriter::create`]) or continues one after a
//!   restart ([`RunLogWriter::open_append`]); [`RunLogWriter::append`] and
//!   [`RunLogWriter::append_drain`] are the hot path: a copy into the map and a CRC32, no
//!   allocation, no system call, no text.
//! * [`RunLog`]: opens a log, refusing another format version or other sample layouts, and
//!   iterates its [`Record`]s up to the first invalid one, saying why they [`End`]ed.
//!
//! Inside, `format` holds the bytes on disk (header and record codecs, the raw sample
//! bytes and the compile-time proof that the samples have no padding), `writer` and
//! `reader` the two sides; the error type is here.
//!
//! # File layout (format version 1)
//!
//! Integers little-endian, samples in memory layout (the crate builds only for 64-bit
//! little-endian targets, so the two agree). Records start at multiples of 8 bytes.
//!
//! ```text
//! header
//!   0     8  magic "ADRCRLOG"
//!   8     4  format version u32 = 1      (bytes 0..12 keep their place in every version)
//!  12     4  c = config length, bytes, u32
//!  16    72  layout of State    ┐ each: type name [u8; 64], UTF-8, NUL-padded
//!  88    72  layout of Torque   │       size_of the sample, bytes, u32
//! 160    72  layout of Estimate ┘       reserved u32 = 0
//! 232     c  the resolved config, TOML text, UTF-8
//! 232+c   4  CRC32 of bytes 0..232+c
//!         …  zeros up to H = 236+c rounded up to a multiple of 8
//! records, from H, back to back, each at a multiple of 8
//!   +0    4  kind u32: 1 State, 2 Torque, 3 Estimate, 4 drain mark (0: zeroed space,
//!            never written)
//!   +4    4  CRC32 of bytes +0..+4 and +8..end (the whole record but this field)
//!   +8    8  receive_ns u64: CLOCK_MONOTONIC when the recorder received the sample
//!  +16    n  the sample's bytes as in memory, n = size_of: State 160, Torque 232,
//!            Estimate 112 (multiples of 8, so records stay aligned); none for a drain
//!            mark, which says that the samples since the previous one were decided on
//!            together (a replay deciding at the marks decides what the recorder did)
//! zeros: preallocated space, to the end of the file
//! ```
//!
//! # What a dead writer leaves
//!
//! Appending writes into a shared file mapping, that is into the kernel's page cache of the
//! file: each record is in the file the moment `append` returns, for every other process,
//! whether or not it was flushed. A writer killed (even by SIGKILL) therefore leaves every
//! record it appended, and at most one torn record after them, which its checksum exposes
//! ([`End::TornTail`]); [`RunLogWriter::open_append`] continues right before it. Only a crash
//! of the machine loses what [`RunLogWriter::flush`] (`msync`) had not yet written to the
//! disk; a reader then still gets the valid records before the first page lost.
//!
//! ```
//! use adrc_common::sample::State;
//! use adrc_runlog::{End, Record, RunLog, RunLogWriter};
//!
//! let path = std::env::temp_dir().join(format!("runlog-doc-{}.bin", std::process::id()));
//! # let _ = std::fs::remove_file(&path);
//! let mut log = RunLogWriter::create(&path, "[run]\nmode = \"lockstep\"\n", 1 << 20)?;
//! log.append(&State::default(), 1_000)?;
//! drop(log);
//!
//! let log = RunLog::open(&path)?;
//! let mut records = log.records();
//! assert!(matches!(records.next(), Some(Record::State { receive_ns: 1_000, .. })));
//! assert_eq!(records.next(), None);
//! assert!(matches!(records.end(), Some(End::Clean { .. })));
//! # std::fs::remove_file(&path).unwrap();
//! # Ok::<(), adrc_runlog::RunLogError>(())
//! ```
#![deny(missing_docs)]

#[cfg(not(all(target_endian = "little", target_pointer_width = "64")))]
compile_error!("adrc-runlog stores samples in memory layout: 64-bit little-endian targets only");

use std::path::PathBuf;

mod format;
mod reader;
mod writer;

#[cfg(test)]
mod tests;

pub use format::{Defect, End, Kind, LogSample, Record, FORMAT_VERSION, MAGIC};
pub use reader::{Records, RunLog};
pub use writer::RunLogWriter;

/// Why a run log cannot be created, opened or continued.
#[derive(Debug, thiserror::Error)]
pub enum RunLogError {
    /// A file operation failed.
    #[error("{step} {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What was being done (create, lock, map, extend, msync, ...).
        step: &'static str,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// Another writer has the file open (a second recorder of the same run).
    #[error("{path} is being written by another process")]
    Locked {
        /// The file.
        path: PathBuf,
    },
    /// The file does not start with [`MAGIC`].
    #[error("{path} is not a run log")]
    NotARunLog {
        /// The file.
        path: PathBuf,
    },
    /// The file is a run log of another format version.
    #[error("{path} is a run log of format version {found}; this binary reads version {expected}")]
    FormatVersion {
        /// The file.
        path: PathBuf,
        /// The file's version.
        found: u32,
        /// [`FORMAT_VERSION`].
        expected: u32,
    },
    /// The file ends inside its header.
    #[error("{path} ends inside its header: {file_bytes} bytes, the header needs {needed_bytes}")]
    HeaderTruncated {
        /// The file.
        path: PathBuf,
        /// The file's length, bytes.
        file_bytes: u64,
        /// The header's length, bytes (as far as it could be read).
        needed_bytes: u64,
    },
    /// The header's bytes do not match its checksum.
    #[error("{path}: header checksum {stored:#010x} stored, {computed:#010x} computed")]
    HeaderChecksum {
        /// The file.
        path: PathBuf,
        /// The CRC32 in the file.
        stored: u32,
        /// The CRC32 of the header's bytes.
        computed: u32,
    },
    /// The file's samples have another layout than this binary's (built from other sources).
    #[error(
        "{path} holds {kind} samples of layout {found_type_name:?} ({found_bytes} bytes); \
         this binary's is {expected_type_name:?} ({expected_bytes} bytes)"
    )]
    LayoutMismatch {
        /// The sample stream.
        kind: Kind,
        /// The file.
        path: PathBuf,
        /// The type name in the file.
        found_type_name: String,
        /// The sample size in the file, bytes.
        found_bytes: u32,
        /// This binary's type name.
        expected_type_name: &'static str,
        /// This binary's `size_of`, bytes.
        expected_bytes: usize,
    },
    /// The header's config is not UTF-8 text.
    #[error("{path}: the config in the header is not UTF-8")]
    ConfigNotUtf8 {
        /// The file.
        path: PathBuf,
    },
    /// The config does not fit the header's u32 length.
    #[error("config of {config_bytes} bytes does not fit a run log header")]
    ConfigTooLarge {
        /// The config's length, bytes.
        config_bytes: usize,
    },
    /// Valid-looking data follows an invalid record, so the log cannot be continued without
    /// hiding it.
    #[error(
        "{path}: damaged record at byte {offset} ({defect:?}) with data after it; not appending"
    )]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// Byte offset of the invalid record.
        offset: u64,
        /// What is wrong with it.
        defect: Defect,
    },
}
