//! The bytes on disk (the layout drawn in the crate's overview): header, records, checksums,
//! and the one record decoder the reader and the resuming writer share.

use std::fmt;
use std::mem::size_of;
use std::path::Path;

use adrc_common::sample::{
    Estimate, Header, State, Torque, ESTIMATE_TYPE_NAME, STATE_TYPE_NAME, TORQUE_TYPE_NAME,
};

use crate::RunLogError;

/// The first 8 bytes of every run log.
pub const MAGIC: [u8; 8] = *b"ADRCRLOG";
/// The layout of the header and the records described here; a reader refuses any other.
/// Bytes 0..12 (magic, version) keep their place in every version.
pub const FORMAT_VERSION: u32 = 1;

/// A type name's field in the header: UTF-8, NUL-padded.
const TYPE_NAME_BYTES: usize = 64;
/// One header layout entry: type name, size u32, reserved u32.
const LAYOUT_ENTRY_BYTES: usize = TYPE_NAME_BYTES + 8;
/// Where the layout entries start (after magic, version, config length).
const LAYOUTS_OFFSET: usize = 16;
/// Where the config text starts.
pub(crate) const CONFIG_OFFSET: usize = LAYOUTS_OFFSET + 3 * LAYOUT_ENTRY_BYTES;
/// Kind u32, CRC32 u32, receive stamp u64; the sample's bytes follow.
const RECORD_HEADER_BYTES: usize = 16;
/// Records start, and have lengths, at multiples of this.
const RECORD_ALIGN: usize = 8;
/// The longest record: how far a torn record can reach.
pub(crate) const MAX_RECORD_BYTES: usize = Kind::Torque.record_bytes();
/// The shortest record: a drain mark.
const MIN_RECORD_BYTES: usize = DRAIN_RECORD_BYTES;
/// The code of a drain mark (after the three sample kinds' codes).
pub(crate) const DRAIN_CODE: u32 = 4;
/// A drain mark has no payload: kind, CRC and stamp only.
pub(crate) const DRAIN_RECORD_BYTES: usize = RECORD_HEADER_BYTES;

/// The three streams a run log records.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Kind {
    /// [`State`], from the plant.
    State,
    /// [`Torque`], from the controller.
    Torque,
    /// [`Estimate`], from the observer.
    Estimate,
}

impl Kind {
    /// Every kind, in header order.
    pub const ALL: [Kind; 3] = [Kind::State, Kind::Torque, Kind::Estimate];

    /// The code in a record's first 4 bytes (0 is never written: it marks zeroed space).
    #[must_use]
    pub const fn code(self) -> u32 {
        match self {
            Kind::State => 1,
            Kind::Torque => 2,
            Kind::Estimate => 3,
        }
    }

    /// The kind of a record code, if it is one.
    #[must_use]
    pub const fn from_code(code: u32) -> Option<Kind> {
        match code {
            1 => Some(Kind::State),
            2 => Some(Kind::Torque),
            3 => Some(Kind::Estimate),
            _ => None,
        }
    }

    /// The versioned type name of the sample (the iceoryx2 one).
    #[must_use]
    pub const fn type_name(self) -> &'static str {
        match self {
            Kind::State => STATE_TYPE_NAME,
            Kind::Torque => TORQUE_TYPE_NAME,
            Kind::Estimate => ESTIMATE_TYPE_NAME,
        }
    }

    /// `size_of` the sample, bytes.
    #[must_use]
    pub const fn sample_bytes(self) -> usize {
        match self {
            Kind::State => size_of::<State>(),
            Kind::Torque => size_of::<Torque>(),
            Kind::Estimate => size_of::<Estimate>(),
        }
    }

    /// Length of a record of this kind, bytes (a multiple of 8).
    #[must_use]
    pub const fn record_bytes(self) -> usize {
        RECORD_HEADER_BYTES + self.sample_bytes()
    }
}

impl fmt::Display for Kind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Kind::State => "State",
            Kind::Torque => "Torque",
            Kind::Estimate => "Estimate",
        })
    }
}

const _: () = {
    let mut i = 0;
    while i < Kind::ALL.len() {
        let kind = Kind::ALL[i];
        assert!(
            kind.sample_bytes().is_multiple_of(RECORD_ALIGN),
            "records must stay 8-byte aligned"
        );
        assert!(MIN_RECORD_BYTES <= kind.record_bytes() && kind.record_bytes() <= MAX_RECORD_BYTES);
        assert!(
            kind.type_name().len() < TYPE_NAME_BYTES,
            "type name too long for the header"
        );
        i += 1;
    }
};

mod sealed {
    pub trait Sealed {}
    impl Sealed for adrc_common::sample::State {}
    impl Sealed for adrc_common::sample::Torque {}
    impl Sealed for adrc_common::sample::Estimate {}
}

/// A sample the run log stores as its raw bytes: [`State`], [`Torque`], [`Estimate`] and no
/// other type (the trait is sealed, because reading raw bytes back is sound only for types
/// checked to be plain old data without padding, as these three are below).
pub trait LogSample: Copy + sealed::Sealed {
    /// The record kind.
    const KIND: Kind;
}

impl LogSample for State {
    const KIND: Kind = Kind::State;
}
impl LogSample for Torque {
    const KIND: Kind = Kind::Torque;
}
impl LogSample for Estimate {
    const KIND: Kind = Kind::Estimate;
}

/// `size_of` the field a projection closure selects (a const stand-in for a field's type).
const fn field_bytes<T, F>(_: fn(&T) -> &F) -> usize {
    size_of::<F>()
}

/// Compile-time proof that a struct has no padding: its listed fields' sizes add up to its
/// size. A new field missing from the list fails the same way, so the list stays complete.
macro_rules! assert_no_padding {
    ($t:ty { $($field:ident),+ $(,)? }) => {
        const _: () = assert!(
            size_of::<$t>() == 0 $(+ field_bytes(|s: &$t| &s.$field))+,
            concat!(stringify!($t), " has padding, or a field missing from this list")
        );
    };
}

assert_no_padding!(Header {
    tick,
    epoch,
    publish_ns,
    flags,
    rejected_samples
});
assert_no_padding!(State {
    header,
    t_s,
    q,
    omega_rad_s,
    applied_torque_nm,
    disturbance_nm,
    prev_loop_latency_ns,
    tick_lateness_ns,
    true_q,
    true_omega_rad_s,
});
assert_no_padding!(Torque {
    header,
    torque_nm,
    q_d,
    omega_d_rad_s,
    q_err,
    omega_e_rad_s,
    zeta_hat_nm,
    estimate_tick,
    state_publish_ns,
    state_receive_ns,
    compute_ns,
    law,
    reserved,
});
assert_no_padding!(Estimate {
    header,
    zeta_hat_nm,
    eta2,
    omega_e_hat_rad_s,
    compute_ns
});

/// The sample's bytes, as they are in memory.
pub(crate) fn sample_as_bytes<S: LogSample>(sample: &S) -> &[u8] {
    // SAFETY: `S` is State, Torque or Estimate (sealed trait): `#[repr(C)]`, made only of
    // f64/u64/u32 and arrays of them, and free of padding (asserted above at compile time),
    // so all `size_of::<S>()` bytes behind the reference are initialised. The slice borrows
    // `sample`, so it cannot outlive it, and u8 needs no alignment.
    unsafe { std::slice::from_raw_parts(std::ptr::from_ref(sample).cast::<u8>(), size_of::<S>()) }
}

/// The sample whose bytes these are, bit for bit (NaN payloads and −0.0 included: no float
/// is ever operated on).
///
/// # Panics
/// If `bytes` is not `size_of::<S>()` long (callers slice exactly that).
pub(crate) fn sample_from_bytes<S: LogSample>(bytes: &[u8]) -> S {
    assert_eq!(
        bytes.len(),
        size_of::<S>(),
        "sample slice of the wrong length"
    );
    // SAFETY: the length is checked; every bit pattern is a valid `S` (only integers and
    // floats, no padding, no bool/enum/reference/pointer fields); `read_unaligned` needs no
    // alignment of the source and copies, so the result does not borrow the file.
    unsafe { bytes.as_ptr().cast::<S>().read_unaligned() }
}

/// Rounds up to the record alignment.
const fn align(n: usize) -> usize {
    n.div_ceil(RECORD_ALIGN) * RECORD_ALIGN
}

/// Header length for a config of `config_bytes`: where the first record starts.
pub(crate) const fn header_bytes(config_bytes: usize) -> usize {
    align(CONFIG_OFFSET + config_bytes + 4)
}

fn u32_at(buf: &[u8], offset: usize) -> u32 {
    u32::from_le_bytes(buf[offset..offset + 4].try_into().expect("4 bytes"))
}

fn u64_at(buf: &[u8], offset: usize) -> u64 {
    u64::from_le_bytes(buf[offset..offset + 8].try_into().expect("8 bytes"))
}

/// The header of a new run log: this binary's layouts and `config_toml`.
pub(crate) fn encode_header(config_toml: &str) -> Result<Vec<u8>, RunLogError> {
    let config_len = u32::try_from(config_toml.len()).map_err(|_| RunLogError::ConfigTooLarge {
        config_bytes: config_toml.len(),
    })?;
    let mut buf = vec![0u8; header_bytes(config_toml.len())];
    buf[0..8].copy_from_slice(&MAGIC);
    buf[8..12].copy_from_slice(&FORMAT_VERSION.to_le_bytes());
    buf[12..16].copy_from_slice(&config_len.to_le_bytes());
    for (i, kind) in Kind::ALL.into_iter().enumerate() {
        let entry = LAYOUTS_OFFSET + i * LAYOUT_ENTRY_BYTES;
        let name = kind.type_name().as_bytes();
        buf[entry..entry + name.len()].copy_from_slice(name);
        let size = u32::try_from(kind.sample_bytes()).expect("samples are small");
        buf[entry + TYPE_NAME_BYTES..entry + TYPE_NAME_BYTES + 4]
            .copy_from_slice(&size.to_le_bytes());
    }
    let crc_at = CONFIG_OFFSET + config_toml.len();
    buf[CONFIG_OFFSET..crc_at].copy_from_slice(config_toml.as_bytes());
    let crc = crc32fast::hash(&buf[..crc_at]);
    buf[crc_at..crc_at + 4].copy_from_slice(&crc.to_le_bytes());
    Ok(buf)
}

/// A validated header: where its parts are in the file.
#[derive(Debug, Clone, Copy)]
pub(crate) struct HeaderInfo {
    /// Byte range of the config text, valid UTF-8.
    pub config: (usize, usize),
    /// Where the first record starts.
    pub records_offset: usize,
}

/// Checks `buf` is a run log of this format version and of this binary's sample layouts.
pub(crate) fn decode_header(buf: &[u8], path: &Path) -> Result<HeaderInfo, RunLogError> {
    let path_buf = || path.to_path_buf();
    if buf.len() < MAGIC.len() || buf[..MAGIC.len()] != MAGIC {
        return Err(RunLogError::NotARunLog { path: path_buf() });
    }
    let truncated = |needed_bytes: usize| RunLogError::HeaderTruncated {
        path: path_buf(),
        file_bytes: buf.len() as u64,
        needed_bytes: needed_bytes as u64,
    };
    if buf.len() < 12 {
        return Err(truncated(12));
    }
    let version = u32_at(buf, 8);
    if version != FORMAT_VERSION {
        return Err(RunLogError::FormatVersion {
            path: path_buf(),
            found: version,
            expected: FORMAT_VERSION,
        });
    }
    if buf.len() < 16 {
        return Err(truncated(16));
    }
    let config_len = u32_at(buf, 12) as usize;
    let crc_at = CONFIG_OFFSET + config_len;
    let records_offset = header_bytes(config_len);
    if buf.len() < records_offset {
        return Err(truncated(records_offset));
    }
    let stored = u32_at(buf, crc_at);
    let computed = crc32fast::hash(&buf[..crc_at]);
    if stored != computed {
        return Err(RunLogError::HeaderChecksum {
            path: path_buf(),
            stored,
            computed,
        });
    }
    for (i, kind) in Kind::ALL.into_iter().enumerate() {
        let entry = LAYOUTS_OFFSET + i * LAYOUT_ENTRY_BYTES;
        let name_field = &buf[entry..entry + TYPE_NAME_BYTES];
        let name_len = name_field
            .iter()
            .position(|&b| b == 0)
            .unwrap_or(TYPE_NAME_BYTES);
        let found_type_name = String::from_utf8_lossy(&name_field[..name_len]).into_owned();
        let found_bytes = u32_at(buf, entry + TYPE_NAME_BYTES);
        if found_type_name != kind.type_name() || found_bytes as usize != kind.sample_bytes() {
            return Err(RunLogError::LayoutMismatch {
                path: path_buf(),
                kind,
                found_type_name,
                found_bytes,
                expected_type_name: kind.type_name(),
                expected_bytes: kind.sample_bytes(),
            });
        }
    }
    if std::str::from_utf8(&buf[CONFIG_OFFSET..crc_at]).is_err() {
        return Err(RunLogError::ConfigNotUtf8 { path: path_buf() });
    }
    Ok(HeaderInfo {
        config: (CONFIG_OFFSET, crc_at),
        records_offset,
    })
}

/// One sample as recorded, with the stamp of its reception.
///
/// `==` compares the floats as floats (a NaN is unequal to itself); the samples themselves
/// are bit-identical to those appended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Record {
    /// A [`State`] record.
    State {
        /// The sample, bit for bit as received.
        sample: State,
        /// CLOCK_MONOTONIC when the recorder received it, ns.
        receive_ns: u64,
    },
    /// A [`Torque`] record.
    Torque {
        /// The sample, bit for bit as received.
        sample: Torque,
        /// CLOCK_MONOTONIC when the recorder received it, ns.
        receive_ns: u64,
    },
    /// An [`Estimate`] record.
    Estimate {
        /// The sample, bit for bit as received.
        sample: Estimate,
        /// CLOCK_MONOTONIC when the recorder received it, ns.
        receive_ns: u64,
    },
    /// The end of one drain of the recorder's queues: the samples since the previous mark
    /// were in hand together when the recorder decided its rows, so a replay that decides at
    /// the same marks decides the same rows. Written only after a drain that received
    /// something, and by a recorder continuing a log before its first sample (closing the
    /// drain its predecessor may have left open).
    Drain {
        /// CLOCK_MONOTONIC at the end of the drain, ns.
        receive_ns: u64,
    },
}

impl Record {
    /// The sample stream of the record (`None` for a drain mark).
    #[must_use]
    pub const fn kind(&self) -> Option<Kind> {
        match self {
            Record::State { .. } => Some(Kind::State),
            Record::Torque { .. } => Some(Kind::Torque),
            Record::Estimate { .. } => Some(Kind::Estimate),
            Record::Drain { .. } => None,
        }
    }

    /// Length of the record in the file, bytes.
    #[must_use]
    pub const fn record_bytes(&self) -> usize {
        match self.kind() {
            Some(kind) => kind.record_bytes(),
            None => DRAIN_RECORD_BYTES,
        }
    }

    /// CLOCK_MONOTONIC when the recorder received the sample, ns.
    #[must_use]
    pub const fn receive_ns(&self) -> u64 {
        match *self {
            Record::State { receive_ns, .. }
            | Record::Torque { receive_ns, .. }
            | Record::Estimate { receive_ns, .. }
            | Record::Drain { receive_ns } => receive_ns,
        }
    }

    /// The sample's header: tick and epoch (the key that de-duplicates a resumed log), flags
    /// (`None` for a drain mark).
    #[must_use]
    pub const fn sample_header(&self) -> Option<&Header> {
        match self {
            Record::State { sample, .. } => Some(&sample.header),
            Record::Torque { sample, .. } => Some(&sample.header),
            Record::Estimate { sample, .. } => Some(&sample.header),
            Record::Drain { .. } => None,
        }
    }
}

/// Why a record is not one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Defect {
    /// The file ends inside the record.
    Truncated {
        /// Bytes the record lacks (counted from the record's kind when that is readable,
        /// else from the shortest record).
        missing_bytes: usize,
    },
    /// The kind code is none of [`Kind`]'s (0 where the kind was never written).
    UnknownKind {
        /// The code found.
        code: u32,
    },
    /// The record's CRC32 does not match its bytes.
    Checksum {
        /// The CRC stored in the record.
        stored: u32,
        /// The CRC of the record's bytes.
        computed: u32,
    },
}

/// Where and why the records end.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum End {
    /// Zeroed (preallocated, never written) space or the end of the file at a record
    /// boundary: every record written is accounted for.
    Clean {
        /// Byte offset where the next record would go.
        offset: u64,
    },
    /// An invalid last record with only zeros (or the end of the file) after it: a record
    /// being written when the writer died, a file cut short, or an unflushed page lost in a
    /// machine crash. The records before it are the complete data.
    TornTail {
        /// Byte offset of the invalid record.
        offset: u64,
        /// What is wrong with it.
        defect: Defect,
    },
    /// An invalid record with non-zero bytes after it: damaged data. The records before it
    /// are valid; whatever follows it is not read.
    Corrupt {
        /// Byte offset of the invalid record.
        offset: u64,
        /// What is wrong with it.
        defect: Defect,
    },
}

impl End {
    /// Byte offset where the valid records stop.
    #[must_use]
    pub const fn offset(&self) -> u64 {
        match *self {
            End::Clean { offset } | End::TornTail { offset, .. } | End::Corrupt { offset, .. } => {
                offset
            }
        }
    }
}

/// CRC32 of a record: its kind, stamp and sample, i.e. every byte but the CRC field.
pub(crate) fn record_crc(record: &[u8]) -> u32 {
    let mut hasher = crc32fast::Hasher::new();
    hasher.update(&record[0..4]);
    hasher.update(&record[8..]);
    hasher.finalize()
}

/// Writes a record into `out` (exactly `S::KIND.record_bytes()` long): kind, stamp, sample,
/// and last the CRC over them. No allocation.
pub(crate) fn encode_record<S: LogSample>(out: &mut [u8], sample: &S, receive_ns: u64) {
    out[0..4].copy_from_slice(&S::KIND.code().to_le_bytes());
    out[8..16].copy_from_slice(&receive_ns.to_le_bytes());
    out[RECORD_HEADER_BYTES..].copy_from_slice(sample_as_bytes(sample));
    let crc = record_crc(out);
    out[4..8].copy_from_slice(&crc.to_le_bytes());
}

/// Writes a drain mark into `out` (exactly [`DRAIN_RECORD_BYTES`] long).
pub(crate) fn encode_drain(out: &mut [u8], receive_ns: u64) {
    out[0..4].copy_from_slice(&DRAIN_CODE.to_le_bytes());
    out[8..16].copy_from_slice(&receive_ns.to_le_bytes());
    let crc = record_crc(out);
    out[4..8].copy_from_slice(&crc.to_le_bytes());
}

/// The record at `offset` of `buf` and its length, or where and why the records end there.
pub(crate) fn decode_record(buf: &[u8], offset: usize) -> Result<(Record, usize), End> {
    let rest = &buf[offset..];
    let at = offset as u64;
    let zeros_from = |from: usize| rest.get(from..).is_none_or(|b| b.iter().all(|&x| x == 0));
    if zeros_from(0) {
        return Err(End::Clean { offset: at });
    }
    if rest.len() < 4 {
        let missing_bytes = MIN_RECORD_BYTES - rest.len();
        let defect = Defect::Truncated { missing_bytes };
        return Err(End::TornTail { offset: at, defect });
    }
    let code = u32_at(rest, 0);
    // An invalid record is the torn tail when nothing but zeros follows as far as it can reach.
    let invalid = |reach: usize, defect: Defect| {
        if zeros_from(reach) {
            End::TornTail { offset: at, defect }
        } else {
            End::Corrupt { offset: at, defect }
        }
    };
    let kind = Kind::from_code(code);
    if kind.is_none() && code != DRAIN_CODE {
        return Err(invalid(MAX_RECORD_BYTES, Defect::UnknownKind { code }));
    }
    let len = kind.map_or(DRAIN_RECORD_BYTES, Kind::record_bytes);
    if rest.len() < len {
        let missing_bytes = len - rest.len();
        return Err(End::TornTail {
            offset: at,
            defect: Defect::Truncated { missing_bytes },
        });
    }
    let bytes = &rest[..len];
    let (stored, computed) = (u32_at(bytes, 4), record_crc(bytes));
    if stored != computed {
        return Err(invalid(len, Defect::Checksum { stored, computed }));
    }
    let receive_ns = u64_at(bytes, 8);
    let sample = &bytes[RECORD_HEADER_BYTES..];
    let Some(kind) = kind else {
        return Ok((Record::Drain { receive_ns }, len));
    };
    let record = match kind {
        Kind::State => Record::State {
            sample: sample_from_bytes(sample),
            receive_ns,
        },
        Kind::Torque => Record::Torque {
            sample: sample_from_bytes(sample),
            receive_ns,
        },
        Kind::Estimate => Record::Estimate {
            sample: sample_from_bytes(sample),
            receive_ns,
        },
    };
    Ok((record, len))
}
