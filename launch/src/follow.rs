//! Reading a growing log file line by line: the monitor's status lines, live, and the plant's
//! announcement of tick 0.

use std::io::{Read as _, Seek as _, SeekFrom};
use std::path::{Path, PathBuf};

/// Follows a file from an offset; hands out each complete line once.
#[derive(Debug)]
pub struct Follower {
    path: PathBuf,
    offset: u64,
    partial: String,
}

impl Follower {
    /// Follows `path` from its current end (what it already holds is an earlier run's).
    #[must_use]
    pub fn from_end(path: &Path) -> Follower {
        let offset = std::fs::metadata(path).map_or(0, |m| m.len());
        Follower {
            path: path.to_path_buf(),
            offset,
            partial: String::new(),
        }
    }

    /// The complete lines written since the last call.
    pub fn lines(&mut self) -> Vec<String> {
        let Ok(mut f) = std::fs::File::open(&self.path) else {
            return Vec::new();
        };
        if f.seek(SeekFrom::Start(self.offset)).is_err() {
            return Vec::new();
        }
        let mut bytes = Vec::new();
        let Ok(n) = f.read_to_end(&mut bytes) else {
            return Vec::new();
        };
        self.offset += n as u64;
        self.partial.push_str(&String::from_utf8_lossy(&bytes));
        let mut out = Vec::new();
        while let Some(i) = self.partial.find('\n') {
            out.push(self.partial[..i].to_string());
            self.partial.drain(..=i);
        }
        out
    }
}

/// The plant's announcement of an epoch's tick 0 (`plant: epoch E: …, period H s (…), …,
/// realtime T0 ns`): its period, s, and its tick 0 on CLOCK_REALTIME, ns.
#[must_use]
pub fn tick0_announcement(line: &str) -> Option<(f64, u64)> {
    let rest = line.strip_prefix("plant: epoch ")?;
    let period = rest
        .split("period ")
        .nth(1)?
        .split(' ')
        .next()?
        .parse()
        .ok()?;
    let t0 = rest
        .split("realtime ")
        .nth(1)?
        .split(' ')
        .next()?
        .parse()
        .ok()?;
    Some((period, t0))
}

/// The monitor's last run summary in its log: from the last line starting with `law ` to the
/// end, without its `monitor: ` status lines.
#[must_use]
pub fn last_summary(log: &str) -> String {
    let lines: Vec<&str> = log.lines().collect();
    let start = lines
        .iter()
        .rposition(|l| l.starts_with("law "))
        .unwrap_or(0);
    let mut out = String::new();
    for l in &lines[start..] {
        if !l.starts_with("monitor: ") {
            out.push_str(l);
            out.push('\n');
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_announcement_gives_period_and_tick_0() {
        let line = "plant: epoch 1: ticks 0..=10000, period 0.001 s (realtime), tick 0 at \
                    monotonic 5000 ns, realtime 1765000000123456789 ns";
        assert_eq!(
            tick0_announcement(line),
            Some((0.001, 1_765_000_000_123_456_789))
        );
        assert_eq!(tick0_announcement("plant: warning: x"), None);
    }

    #[test]
    fn lines_come_whole_and_once() {
        let dir = std::env::temp_dir().join(format!("adrc-follow-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("x.log");
        std::fs::write(&path, "old\n").unwrap();
        let mut f = Follower::from_end(&path);
        assert!(f.lines().is_empty());
        use std::io::Write as _;
        let mut w = std::fs::OpenOptions::new()
            .append(true)
            .open(&path)
            .unwrap();
        write!(w, "a\nb").unwrap();
        assert_eq!(f.lines(), ["a"]);
        writeln!(w, "c").unwrap();
        assert_eq!(f.lines(), ["bc"]);
        assert!(f.lines().is_empty());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_last_summary_skips_status_lines() {
        let log = "law adrc\nold\nmonitor: 1\nlaw adrc\nISE 1\nmonitor: 2\nbounds ok\n";
        assert_eq!(last_summary(log), "law adrc\nISE 1\nbounds ok\n");
    }
}
