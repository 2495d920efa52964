//! The reading side: exports, tests, and anyone looking at a run after (or during) it.

use std::fs::File;
use std::iter::FusedIterator;
use std::path::Path;

use memmap2::{Mmap, MmapOptions};

use crate::format::{decode_header, decode_record, End, HeaderInfo, Record};
use crate::RunLogError;

/// A run log opened for reading, its header checked.
///
/// The file is mapped read-only as long as it was when opened: records a live writer appends
/// later are not seen (reopen for them), and a record it is writing at that moment reads as a
/// torn tail.
#[derive(Debug)]
pub struct RunLog {
    map: Mmap,
    header: HeaderInfo,
}

impl RunLog {
    /// Opens the run log at `path` and checks its header: magic, format version, this
    /// binary's sample type names and sizes, header checksum.
    ///
    /// # Errors
    /// [`RunLogError::NotARunLog`], [`RunLogError::FormatVersion`],
    /// [`RunLogError::HeaderTruncated`], [`RunLogError::HeaderChecksum`],
    /// [`RunLogError::LayoutMismatch`], [`RunLogError::ConfigNotUtf8`], [`RunLogError::Io`].
    pub fn open(path: impl AsRef<Path>) -> Result<Self, RunLogError> {
        let path = path.as_ref();
        let io = |step| {
            move |source| RunLogError::Io {
                path: path.to_path_buf(),
                step,
                source,
            }
        };
        let file = File::open(path).map_err(io("open"))?;
        // SAFETY: the map is only read. Writers of this crate never shrink the file (which
        // would raise SIGBUS here) and change bytes only past the valid records or in a torn
        // tail, which the checksums expose. A process outside this crate truncating the file
        // meanwhile is not defended against.
        let map = unsafe { MmapOptions::new().map(&file) }.map_err(io("map"))?;
        let header = decode_header(&map, path)?;
        Ok(Self { map, header })
    }

    /// The resolved configuration of the run, TOML, as the writer was given it.
    #[must_use]
    pub fn config_toml(&self) -> &str {
        let (start, end) = self.header.config;
        std::str::from_utf8(&self.map[start..end]).expect("checked by decode_header")
    }

    /// The records in file order, up to the first invalid one; [`Records::end`] then says
    /// where and why they stopped.
    #[must_use]
    pub fn records(&self) -> Records<'_> {
        Records {
            buf: &self.map,
            offset: self.header.records_offset,
            end: None,
        }
    }

    /// The file's length when opened, bytes.
    #[must_use]
    pub fn file_bytes(&self) -> u64 {
        self.map.len() as u64
    }
}

/// Iterator over a run log's valid records (see [`RunLog::records`]).
#[derive(Debug, Clone)]
pub struct Records<'a> {
    buf: &'a [u8],
    offset: usize,
    end: Option<End>,
}

impl Records<'_> {
    /// Where and why the records ended, once the iterator has returned `None` (before that,
    /// `None`).
    #[must_use]
    pub fn end(&self) -> Option<End> {
        self.end
    }
}

impl Iterator for Records<'_> {
    type Item = Record;

    fn next(&mut self) -> Option<Record> {
        if self.end.is_some() {
            return None;
        }
        match decode_record(self.buf, self.offset) {
            Ok((record, len)) => {
                self.offset += len;
                Some(record)
            }
            Err(end) => {
                self.end = Some(end);
                None
            }
        }
    }
}

impl FusedIterator for Records<'_> {}
