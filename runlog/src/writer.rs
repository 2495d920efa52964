//! The appending side: the monitor's (and `sim`'s) hot path.

use std::fs::{File, OpenOptions, TryLockError};
use std::path::{Path, PathBuf};

use memmap2::{Advice, MmapMut, MmapOptions, RemapOptions};

use crate::format::{
    decode_header, decode_record, encode_drain, encode_header, encode_record, End, LogSample,
    DRAIN_RECORD_BYTES, MAX_RECORD_BYTES,
};
use crate::RunLogError;

/// Appends records to a run log through a shared, writable memory map of it.
///
/// One writer per file: the file is locked (`flock`, exclusive) while the writer lives, and
/// the lock goes with the process, however it dies. Dropping the writer unmaps the file
/// without flushing: the data is already in the page cache (see the crate's overview).
#[derive(Debug)]
pub struct RunLogWriter {
    path: PathBuf,
    file: File,
    map: MmapMut,
    /// Where the next record goes.
    end: usize,
    /// Bytes before this were flushed by the last `flush`/`flush_async`.
    flushed: usize,
}

fn io<'a>(path: &'a Path, step: &'static str) -> impl FnOnce(std::io::Error) -> RunLogError + 'a {
    move |source| RunLogError::Io {
        path: path.to_path_buf(),
        step,
        source,
    }
}

fn lock(file: &File, path: &Path) -> Result<(), RunLogError> {
    match file.try_lock() {
        Ok(()) => Ok(()),
        Err(TryLockError::WouldBlock) => Err(RunLogError::Locked {
            path: path.to_path_buf(),
        }),
        Err(TryLockError::Error(e)) => Err(io(path, "lock")(e)),
    }
}

fn map(file: &File, path: &Path) -> Result<MmapMut, RunLogError> {
    // SAFETY: a file mapping is sound while no one changes the file behind the map's back:
    // other writers of this crate are excluded by the lock taken before; readers only read;
    // this writer never shrinks the file, and extends it before extending the map (`grow`).
    // A process outside this crate truncating or writing the file is not defended against
    // (truncation would raise SIGBUS on the next access).
    unsafe { MmapOptions::new().map_mut(file) }.map_err(io(path, "map"))
}

impl RunLogWriter {
    /// Creates the run log at `path` (which must not exist), `capacity_bytes` long (at least
    /// the header and one record), with this binary's sample layouts and `config_toml`, the
    /// run's resolved configuration, in its header.
    ///
    /// # Errors
    /// [`RunLogError::ConfigTooLarge`], [`RunLogError::Locked`], or [`RunLogError::Io`] (the file exists, the directory is not writable, ...).
    pub fn create(
        path: impl AsRef<Path>,
        config_toml: &str,
        capacity_bytes: u64,
    ) -> Result<Self, RunLogError> {
        let path = path.as_ref();
        let header = encode_header(config_toml)?;
        let file_bytes = capacity_bytes.max((header.len() + MAX_RECORD_BYTES) as u64);
        let file = OpenOptions::new()
            .read(true)
            .write(true)
            .create_new(true)
            .open(path)
            .map_err(io(path, "create"))?;
        lock(&file, path)?;
        file.set_len(file_bytes).map_err(io(path, "preallocate"))?;
        let mut map = map(&file, path)?;
        map[..header.len()].copy_from_slice(&header);
        Ok(Self {
            path: path.to_path_buf(),
            file,
            map,
            end: header.len(),
            flushed: 0,
        })
    }

    /// Opens an existing run log to continue it (a restarted monitor): checks its header as
    /// [`RunLog::open`](crate::RunLog::open) does, finds the end of its valid records, zeroes
    /// a torn last record so that the next append overwrites it, and returns the writer with
    /// where and why the old records ended ([`End::Clean`] or [`End::TornTail`]).
    ///
    /// The config in the header stays as it is; the caller de-duplicates samples the log
    /// already has (by epoch and tick, with [`RunLog`](crate::RunLog) to read them).
    ///
    /// # Errors
    /// The header errors of [`RunLog::open`](crate::RunLog::open); [`RunLogError::Corrupt`]
    /// when valid-looking data follows an invalid record (appending would hide it);
    /// [`RunLogError::Locked`], [`RunLogError::Io`].
    pub fn open_append(path: impl AsRef<Path>) -> Result<(Self, End), RunLogError> {
        let path = path.as_ref();
        let file = OpenOptions::new()
            .read(true)
            .write(true)
            .open(path)
            .map_err(io(path, "open"))?;
        lock(&file, path)?;
        let mut map = map(&file, path)?;
        let mut offset = decode_header(&map, path)?.records_offset;
        let end = loop {
            match decode_record(&map, offset) {
                Ok((_, len)) => offset += len,
                Err(end) => break end,
            }
        };
        if let End::Corrupt { offset, defect } = end {
            return Err(RunLogError::Corrupt {
                path: path.to_path_buf(),
                offset,
                defect,
            });
        }
        if let End::TornTail { .. } = end {
            // Beyond the torn record's reach there are only zeros (that is what makes it the
            // tail): zeroing its reach leaves the space after `offset` as if never written.
            let reach = map.len().min(offset + MAX_RECORD_BYTES);
            map[offset..reach].fill(0);
            map.flush_range(offset, reach - offset)
                .map_err(io(path, "msync"))?;
        }
        let writer = Self {
            path: path.to_path_buf(),
            file,
            map,
            end: offset,
            flushed: offset,
        };
        Ok((writer, end))
    }

    /// Appends one record: `sample`, received at CLOCK_MONOTONIC `receive_ns`.
    ///
    /// The hot path: a bounds check, a copy of the sample into the map and a CRC32 over the
    /// record, with no allocation (no `Vec`, `String` or `format!` on this path) and no system
    /// call. Only when the file is full does it grow ([`Self::capacity_bytes`] doubles, one
    /// `ftruncate` and one `mremap`): the one system call, rare by construction. Touching a
    /// page of the map for the first time costs a page fault (no system call), once per 4 KiB.
    ///
    /// # Errors
    /// Only from growing: [`RunLogError::Io`] when the file cannot be extended or remapped.
    #[inline]
    pub fn append<S: LogSample>(&mut self, sample: &S, receive_ns: u64) -> Result<(), RunLogError> {
        let len = S::KIND.record_bytes();
        if self.map.len() - self.end < len {
            self.grow(len)?;
        }
        encode_record(&mut self.map[self.end..self.end + len], sample, receive_ns);
        self.end += len;
        Ok(())
    }

    /// Appends a drain mark ([`Record::Drain`](crate::Record::Drain)) stamped `receive_ns`:
    /// the samples appended since the last mark were decided on together. Like
    /// [`Self::append`]: no allocation, no system call but a rare growth.
    ///
    /// # Errors
    /// Only from growing, as [`Self::append`].
    #[inline]
    pub fn append_drain(&mut self, receive_ns: u64) -> Result<(), RunLogError> {
        let len = DRAIN_RECORD_BYTES;
        if self.map.len() - self.end < len {
            self.grow(len)?;
        }
        encode_drain(&mut self.map[self.end..self.end + len], receive_ns);
        self.end += len;
        Ok(())
    }

    #[cold]
    #[inline(never)]
    fn grow(&mut self, needed_bytes: usize) -> Result<(), RunLogError> {
        let old = self.map.len();
        let new = old.saturating_mul(2).max(self.end + needed_bytes);
        self.file
            .set_len(new as u64)
            .map_err(io(&self.path, "extend"))?;
        // SAFETY: the file is now `new` bytes long, so the extended map lies within it (and
        // the file never shrinks, see `map`); `may_move` lets the kernel relocate the map,
        // which invalidates no reference because `&mut self` is held.
        unsafe { self.map.remap(new, RemapOptions::new().may_move(true)) }
            .map_err(io(&self.path, "mremap"))
    }

    /// Writes the records appended since the last flush to the disk and waits for it
    /// (`msync(MS_SYNC)`): they then survive a machine crash. Blocks for the disk; not needed
    /// for a killed process (the page cache keeps what was appended).
    ///
    /// # Errors
    /// [`RunLogError::Io`] when `msync` fails.
    pub fn flush(&mut self) -> Result<(), RunLogError> {
        self.map
            .flush_range(self.flushed, self.end - self.flushed)
            .map_err(io(&self.path, "msync"))?;
        self.flushed = self.end;
        Ok(())
    }

    /// Like [`Self::flush`] with `msync(MS_ASYNC)`, which does not wait and guarantees nothing:
    /// on Linux it starts no write either (the kernel already tracks the dirty pages, and its writeback thread
    /// writes them within `vm.dirty_expire_centisecs`, 30 s by default).
    ///
    /// # Errors
    /// [`RunLogError::Io`] when `msync` fails.
    pub fn flush_async(&mut self) -> Result<(), RunLogError> {
        self.map
            .flush_async_range(self.flushed, self.end - self.flushed)
            .map_err(io(&self.path, "msync"))
        // `flushed` stays: a later `flush` must still write these records.
    }

    /// Faults in, writable, the next `bytes` of the preallocated space (at most to the end
    /// of the file), so that appending there costs no page fault: a first write to a page of
    /// a sparse file makes the kernel allocate and zero it, which on a loop running flat out
    /// is most of the recorder's time. Call before the recording starts; returns the bytes
    /// faulted in. `MADV_POPULATE_WRITE` writes no data, so the records are untouched.
    ///
    /// # Errors
    /// [`RunLogError::Io`] when the kernel refuses (before Linux 5.14, or out of memory):
    /// appending works anyway, page by page.
    pub fn prefault(&self, bytes: u64) -> Result<u64, RunLogError> {
        let len = (self.map.len() - self.end).min(usize::try_from(bytes).unwrap_or(usize::MAX));
        if len > 0 {
            self.map
                .advise_range(Advice::PopulateWrite, self.end, len)
                .map_err(io(&self.path, "prefault"))?;
        }
        Ok(len as u64)
    }

    /// A second handle on the log's file, for a thread that makes the records durable on a
    /// timer with `File::sync_data` (`fdatasync`, which writes back the pages dirtied through
    /// the map as `msync(MS_SYNC)` does) while the writer appends without any system call.
    ///
    /// # Errors
    /// [`RunLogError::Io`] when the descriptor cannot be duplicated.
    pub fn sync_handle(&self) -> Result<File, RunLogError> {
        self.file.try_clone().map_err(io(&self.path, "dup"))
    }

    /// Bytes used: the header and the records appended (where the next record goes).
    #[must_use]
    pub fn used_bytes(&self) -> u64 {
        self.end as u64
    }

    /// The file's current length, bytes (preallocated space included).
    #[must_use]
    pub fn capacity_bytes(&self) -> u64 {
        self.map.len() as u64
    }

    /// The file.
    #[must_use]
    pub fn path(&self) -> &Path {
        &self.path
    }
}
