//! Files of a run directory (docs/outputs.md) written whole, through a temporary file and a rename:
//! `config.toml` and `summary.json` (by `sim`, the monitor and `adrc-log`), and the
//! monitor's `monitor-state.json` ([`crate::handover`]).

use std::fs::File;
use std::io::{self, Write};
use std::path::Path;

use adrc_common::config::Config;

use crate::summary::Summary;

/// `summary.json` in a run directory.
pub const SUMMARY_FILE: &str = "summary.json";
/// The resolved configuration in a run directory.
pub const CONFIG_FILE: &str = "config.toml";

/// Writes `dir/summary.json` atomically (temp file + rename), so a reader never sees half a file.
pub fn write_summary(dir: &Path, summary: &Summary) -> io::Result<()> {
    let json = serde_json::to_string_pretty(summary).map_err(io::Error::other)?;
    write_atomically(&dir.join(SUMMARY_FILE), json.as_bytes())
}

/// Writes the resolved configuration as `dir/config.toml`.
pub fn write_config(dir: &Path, config: &Config) -> io::Result<()> {
    write_atomically(&dir.join(CONFIG_FILE), config.to_toml_string().as_bytes())
}

/// Writes `bytes` to `path` through a temporary sibling and a rename.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> io::Result<()> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = std::path::PathBuf::from(tmp);
    {
        let mut f = File::create(&tmp)?;
        f.write_all(bytes)?;
        f.write_all(b"\n")?;
        f.sync_all()?;
    }
    std::fs::rename(&tmp, path)
}
