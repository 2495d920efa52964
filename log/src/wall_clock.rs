//! A multi-process run's CLOCK_MONOTONIC time stamps on the wall clock (CLOCK_REALTIME), for
//! the MCAP log times of a realtime run and the `.hlog` files' StartTime.
//!
//! The samples carry CLOCK_MONOTONIC only (comparable across the processes of one host, immune
//! to clock steps). The plant announces each epoch's tick 0 on both clocks in its log
//! (`plant: epoch E: …, tick 0 at monotonic T ns, realtime W ns`, kept by the launcher in
//! `logs/<name>.log`): W − T is the offset of that epoch, taken where the run happened. A run
//! directory without the announcement (processes started by hand, logs removed) gets the
//! offset of the machine now, which is right only if the machine has not been rebooted nor its
//! clock stepped since the run; [`WallClock::source`] says which.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

/// Where the offsets come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    /// The plant's announcements in `logs/`.
    PlantLog,
    /// The clocks now, at the export.
    Now,
}

/// CLOCK_REALTIME − CLOCK_MONOTONIC for each plant epoch of a run.
#[derive(Debug, Clone)]
pub struct WallClock {
    by_epoch: BTreeMap<u64, i128>,
    fallback: i128,
    source: Source,
}

impl WallClock {
    /// The offsets of the run directory `dir`, from the announcements in `dir/logs/*.log`
    /// (the first epoch's also for epochs not announced), else the clocks now.
    #[must_use]
    pub fn of_run(dir: &Path) -> WallClock {
        let mut by_epoch = BTreeMap::new();
        if let Ok(entries) = std::fs::read_dir(dir.join("logs")) {
            let mut paths: Vec<_> = entries.flatten().map(|e| e.path()).collect();
            paths.sort();
            for p in paths
                .iter()
                .filter(|p| p.extension().is_some_and(|e| e == "log"))
            {
                let Ok(text) = std::fs::read_to_string(p) else {
                    continue;
                };
                for (epoch, mono, real) in text.lines().filter_map(announcement) {
                    by_epoch
                        .entry(epoch)
                        .or_insert(i128::from(real) - i128::from(mono));
                }
            }
        }
        match by_epoch.values().next().copied() {
            Some(fallback) => WallClock {
                by_epoch,
                fallback,
                source: Source::PlantLog,
            },
            None => WallClock::now(),
        }
    }

    /// The offset of the clocks now.
    #[must_use]
    pub fn now() -> WallClock {
        let mono = adrc_ipc::clock::monotonic_ns();
        let real = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as i128);
        WallClock {
            by_epoch: BTreeMap::new(),
            fallback: real - i128::from(mono),
            source: Source::Now,
        }
    }

    /// A fixed offset (tests).
    #[must_use]
    pub fn fixed(offset_ns: i128) -> WallClock {
        WallClock {
            by_epoch: BTreeMap::new(),
            fallback: offset_ns,
            source: Source::PlantLog,
        }
    }

    /// Where the offsets come from.
    #[must_use]
    pub fn source(&self) -> Source {
        self.source
    }

    /// `monotonic_ns` of plant epoch `epoch` on CLOCK_REALTIME, ns since the Unix epoch
    /// (clamped to u64).
    #[must_use]
    pub fn realtime_ns(&self, epoch: u64, monotonic_ns: u64) -> u64 {
        let offset = self.by_epoch.get(&epoch).copied().unwrap_or(self.fallback);
        (i128::from(monotonic_ns) + offset).clamp(0, i128::from(u64::MAX)) as u64
    }

    /// The same as a [`SystemTime`].
    #[must_use]
    pub fn system_time(&self, epoch: u64, monotonic_ns: u64) -> SystemTime {
        UNIX_EPOCH + Duration::from_nanos(self.realtime_ns(epoch, monotonic_ns))
    }
}

/// `(epoch, monotonic, realtime)` of a plant's announcement of tick 0.
fn announcement(line: &str) -> Option<(u64, u64, u64)> {
    let rest = &line[line.find(": epoch ")? + ": epoch ".len()..];
    let epoch = rest.split(':').next()?.trim().parse().ok()?;
    let number_after =
        |key: &str| -> Option<u64> { rest.split(key).nth(1)?.split(' ').next()?.parse().ok() };
    Some((
        epoch,
        number_after("tick 0 at monotonic ")?,
        number_after("realtime ")?,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_plants_announcement_gives_each_epochs_offset() {
        let line = "plant: epoch 77: ticks 0..=10000, period 0.001 s (realtime), tick 0 at \
                    monotonic 5000 ns, realtime 1765000000000005000 ns";
        assert_eq!(
            announcement(line),
            Some((77, 5000, 1_765_000_000_000_005_000))
        );
        assert_eq!(announcement("plant: warning: something"), None);
        assert_eq!(
            announcement("plant: epoch x: tick 0 at monotonic 1 ns"),
            None
        );

        let dir = std::env::temp_dir().join(format!("adrc-wall-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(dir.join("logs")).unwrap();
        std::fs::write(
            dir.join("logs/plant.log"),
            format!(
                "{line}\nplant: epoch 78: ticks 0..=10, period 0.001 s (realtime), tick 0 at \
                 monotonic 9000 ns, realtime 1765000000000010000 ns\n"
            ),
        )
        .unwrap();
        let w = WallClock::of_run(&dir);
        assert_eq!(w.source(), Source::PlantLog);
        assert_eq!(w.realtime_ns(77, 6000), 1_765_000_000_000_006_000);
        assert_eq!(w.realtime_ns(78, 9000), 1_765_000_000_000_010_000);
        // An epoch not announced: the first one's offset.
        assert_eq!(w.realtime_ns(5, 5000), 1_765_000_000_000_005_000);
        std::fs::remove_dir_all(&dir).unwrap();

        let missing = WallClock::of_run(Path::new("/nonexistent/adrc-run"));
        assert_eq!(missing.source(), Source::Now);
        let now = SystemTime::now().duration_since(UNIX_EPOCH).unwrap();
        let got = missing.realtime_ns(1, adrc_ipc::clock::monotonic_ns());
        assert!((got as i128 - now.as_nanos() as i128).abs() < 5_000_000_000);
    }
}
