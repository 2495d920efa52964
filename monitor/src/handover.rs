//! What a monitor leaves in the run directory for the monitor that continues the run after it
//! (`monitor-state.json`): what the run log cannot tell, the fault episodes and counts
//! ([`FaultRecord`]) and the monitor's own rejections.
//!
//! Rewritten atomically (temporary file and rename), when it changed, at the monitor's start
//! (so that even a monitor killed at once leaves its gap), at each loss and recovery it sees,
//! and every status interval but at least every 0.25 s (its own rejections): never half
//! written.

use std::io;
use std::path::Path;

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::faults::FaultRecord;
use crate::output::write_atomically;

/// The file in a run directory.
pub const STATE_FILE: &str = "monitor-state.json";
/// The layout of [`Handover`]; a file of another version is not read.
pub const VERSION: u32 = 1;

/// The state a monitor hands over.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Handover {
    /// [`VERSION`].
    pub version: u32,
    /// Fault episodes, counts, the losses still open.
    pub faults: FaultRecord,
    /// Samples the monitors of this run so far rejected themselves (the other processes'
    /// rejections travel in the sample headers and need no handing over).
    pub monitor_rejected: u64,
}

/// Why a handover could not be read.
#[derive(Debug, Error)]
pub enum HandoverError {
    /// The file exists but cannot be read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// Why.
        source: io::Error,
    },
    /// Not a handover of this layout.
    #[error("{path} is not a monitor state of version {VERSION}: {reason}")]
    Malformed {
        /// The file.
        path: String,
        /// Why.
        reason: String,
    },
}

impl Handover {
    /// The JSON written to the file.
    #[must_use]
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a handover is plain data")
    }

    /// Writes `dir/monitor-state.json` from `json` (see [`Handover::to_json`]).
    pub fn write_json(dir: &Path, json: &str) -> io::Result<()> {
        write_atomically(&dir.join(STATE_FILE), json.as_bytes())
    }

    /// Reads `dir/monitor-state.json`; `None` when there is none (the monitor before was
    /// killed before it wrote one).
    pub fn read(dir: &Path) -> Result<Option<Handover>, HandoverError> {
        let path = dir.join(STATE_FILE);
        let text = match std::fs::read_to_string(&path) {
            Ok(t) => t,
            Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(None),
            Err(source) => {
                return Err(HandoverError::Io {
                    path: path.display().to_string(),
                    source,
                })
            }
        };
        let malformed = |reason: String| HandoverError::Malformed {
            path: path.display().to_string(),
            reason,
        };
        let h: Handover = serde_json::from_str(&text).map_err(|e| malformed(e.to_string()))?;
        if h.version != VERSION {
            return Err(malformed(format!("version {}", h.version)));
        }
        Ok(Some(h))
    }
}

/// Writes `monitor-state.json` only when what it says changed (fault events, restarts: rare),
/// and says once per kind of failure why it could not: the record is history, the run goes on.
#[derive(Debug, Default)]
pub struct HandoverWriter {
    written: Option<String>,
    last_error: Option<String>,
}

impl HandoverWriter {
    /// Writes `handover` into `dir` unless it is what was written last; returns a warning the
    /// first time a write fails for a given reason.
    pub fn write_if_changed(&mut self, dir: &Path, handover: &Handover) -> Option<String> {
        let json = handover.to_json();
        if self.written.as_deref() == Some(json.as_str()) {
            return None;
        }
        match Handover::write_json(dir, &json) {
            Ok(()) => {
                self.written = Some(json);
                self.last_error = None;
                None
            }
            Err(e) => {
                let e = e.to_string();
                let first = self.last_error.as_deref() != Some(e.as_str());
                self.last_error = Some(e.clone());
                first.then(|| {
                    format!(
                        "cannot write {STATE_FILE} in {} ({e}); a monitor continuing this run \
                         will miss the fault record since the last write",
                        dir.display()
                    )
                })
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(name: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("adrc-handover-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn round_trip_and_absence() {
        let d = dir("rt");
        assert!(Handover::read(&d).unwrap().is_none());
        let mut h = Handover {
            version: VERSION,
            monitor_rejected: 7,
            ..Handover::default()
        };
        h.faults.newest_epoch = Some(3);
        h.faults.controller.open = Some((3, Some(12)));
        // iceoryx2's node ids use all 128 bits.
        h.faults.observer.node_id = Some(u128::MAX - 5);
        Handover::write_json(&d, &h.to_json()).unwrap();
        assert_eq!(Handover::read(&d).unwrap(), Some(h));
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn times_come_back_to_the_bit() {
        // serde_json parses floats to the nearest double only with `float_roundtrip`; without
        // it ~13 % of the k·h times of a handed-over episode came back one ulp off.
        for k in 0..10_000u32 {
            let t_s = f64::from(k) * 1e-3;
            let back: f64 = serde_json::from_str(&serde_json::to_string(&t_s).unwrap()).unwrap();
            assert_eq!(back.to_bits(), t_s.to_bits(), "{t_s}");
        }
    }

    #[test]
    fn another_version_or_garbage_is_refused_by_name() {
        let d = dir("bad");
        let h = Handover {
            version: VERSION + 1,
            ..Handover::default()
        };
        Handover::write_json(&d, &h.to_json()).unwrap();
        let e = Handover::read(&d).unwrap_err().to_string();
        assert!(e.contains(STATE_FILE) && e.contains("version 2"), "{e}");
        std::fs::write(d.join(STATE_FILE), "{ not json").unwrap();
        let e = Handover::read(&d).unwrap_err().to_string();
        assert!(e.contains("is not a monitor state of version 1"), "{e}");
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn the_writer_writes_a_record_once_and_again_when_it_changes() {
        let dir = std::env::temp_dir().join(format!("handover-writer-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let mut w = HandoverWriter::default();
        let mut h = Handover {
            version: VERSION,
            ..Handover::default()
        };
        assert_eq!(w.write_if_changed(&dir, &h), None);
        let path = dir.join(STATE_FILE);
        let first = std::fs::metadata(&path).unwrap().modified().unwrap();
        std::fs::remove_file(&path).unwrap();
        // Unchanged: not written again (the file stays gone).
        assert_eq!(w.write_if_changed(&dir, &h), None);
        assert!(!path.exists());
        h.monitor_rejected = 3;
        assert_eq!(w.write_if_changed(&dir, &h), None);
        assert!(path.exists() && std::fs::metadata(&path).unwrap().modified().unwrap() >= first);
        // A directory that is gone: one warning, not one per call.
        std::fs::remove_dir_all(&dir).unwrap();
        h.monitor_rejected = 4;
        assert!(w.write_if_changed(&dir, &h).is_some());
        h.monitor_rejected = 5;
        assert_eq!(w.write_if_changed(&dir, &h), None);
    }
}
