//! Run logs for the tests, built from the samples of short in-process runs.

#![allow(dead_code)]

use std::path::{Path, PathBuf};

use adrc_common::config::{Config, Law};
use adrc_log::RUN_LOG_FILE;
use adrc_monitor::record::TickRecord;
use adrc_runlog::RunLogWriter;
use adrc_sim::LoopSample;

/// A fresh directory under the system temp dir, removed on drop.
pub struct TempDir(pub PathBuf);

impl TempDir {
    /// `<tmp>/adrc-log-<tag>-<pid>-<n>`, empty.
    pub fn new(tag: &str) -> TempDir {
        use std::sync::atomic::{AtomicUsize, Ordering};
        static N: AtomicUsize = AtomicUsize::new(0);
        let path = std::env::temp_dir().join(format!(
            "adrc-log-{tag}-{}-{}",
            std::process::id(),
            N.fetch_add(1, Ordering::Relaxed)
        ));
        let _ = std::fs::remove_dir_all(&path);
        std::fs::create_dir_all(&path).expect("create temp dir");
        TempDir(path)
    }

    /// The directory.
    pub fn path(&self) -> &Path {
        &self.0
    }

    /// Its run log's path.
    pub fn log(&self) -> PathBuf {
        self.0.join(RUN_LOG_FILE)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// The default configuration with a horizon of `horizon_s` (0.05 s: ticks 0..=50).
pub fn short_config(horizon_s: f64) -> Config {
    let mut c = Config::default();
    c.scenario.horizon_s = horizon_s;
    c
}

/// The samples of an in-process run, in the order the monitor receives them.
pub fn samples(config: &Config, law: Law) -> Vec<LoopSample> {
    let mut out = Vec::new();
    adrc_sim::run_loop(config, law, |s| {
        out.push(*s);
        Ok::<(), adrc_common::config::ConfigError>(())
    })
    .expect("valid config");
    out
}

/// The records of `simulate()`: what every complete tick's row must be.
pub fn simulated(config: &Config, law: Law) -> Vec<TickRecord> {
    adrc_sim::simulate(config, law)
        .expect("valid config")
        .records
}

/// A run log at `path` of `samples`, the `i`-th record stamped `stamp(i)` (all 0: an
/// in-process log); returns each record's byte range in the file (drain marks included) and
/// the file's bytes. The file is cut to its records.
pub fn write_log(
    path: &Path,
    config: &Config,
    samples: &[LoopSample],
    stamp: impl Fn(usize) -> u64,
) -> (Vec<std::ops::Range<usize>>, Vec<u8>) {
    let _ = std::fs::remove_file(path);
    let mut log = RunLogWriter::create(path, &config.to_toml_string(), 1 << 16).expect("create");
    let mut ranges = Vec::with_capacity(samples.len());
    for (i, s) in samples.iter().enumerate() {
        let start = log.used_bytes() as usize;
        let ns = stamp(i);
        match s {
            LoopSample::State(x) => log.append(x, ns),
            LoopSample::Torque(x) => log.append(x, ns),
            LoopSample::Estimate(x) => log.append(x, ns),
            LoopSample::DrainEnd => log.append_drain(ns),
        }
        .expect("append");
        ranges.push(start..log.used_bytes() as usize);
    }
    let used = log.used_bytes();
    drop(log);
    let f = std::fs::OpenOptions::new().write(true).open(path).unwrap();
    f.set_len(used).unwrap();
    drop(f);
    (ranges, std::fs::read(path).unwrap())
}

/// The CSV line of a record (with its newline).
pub fn csv_line(r: &TickRecord) -> Vec<u8> {
    let mut b = Vec::new();
    r.write_csv(&mut b).unwrap();
    b
}

/// The bytes `ticks.csv` must hold for `records`, computed from the row writer itself.
pub fn ticks_bytes(records: &[TickRecord]) -> Vec<u8> {
    let mut out = adrc_common::ticks_csv::header().into_bytes();
    out.push(b'\n');
    for r in records {
        out.extend(csv_line(r));
    }
    out
}

/// `samples` as the processes of a multi-process run would have published them: plant epoch
/// `epoch`, State(k) published at `t0 + k·spacing_ns`, the plant's loop latency of tick k−1
/// (20 µs + 3k ns) and lateness (1 µs + 7k ns mod 5 µs), the controller's stamps. (As
/// `multi_process.rs` does at 1 ms, here at any spacing, for runs spanning seconds.)
pub fn stamped(samples: &[LoopSample], epoch: u64, t0: u64, spacing_ns: u64) -> Vec<LoopSample> {
    let at = |k: u64| t0 + k * spacing_ns;
    samples
        .iter()
        .map(|s| match *s {
            LoopSample::State(mut x) => {
                let k = x.header.tick;
                x.header.epoch = epoch;
                x.header.publish_ns = at(k);
                x.prev_loop_latency_ns = if k > 0 { 20_000 + 3 * k } else { 0 };
                x.tick_lateness_ns = 1_000 + (7 * k) % 5_000;
                LoopSample::State(x)
            }
            LoopSample::Torque(mut x) => {
                let k = x.header.tick;
                x.header.epoch = epoch;
                x.header.publish_ns = at(k) + 15_000;
                x.state_publish_ns = at(k);
                x.state_receive_ns = at(k) + 5_000;
                x.compute_ns = 3_000 + k;
                LoopSample::Torque(x)
            }
            LoopSample::Estimate(mut x) => {
                let k = x.header.tick;
                x.header.epoch = epoch;
                x.header.publish_ns = at(k.saturating_sub(1)) + 18_000;
                x.compute_ns = 2_000;
                LoopSample::Estimate(x)
            }
            LoopSample::DrainEnd => LoopSample::DrainEnd,
        })
        .collect()
}

/// Receive stamps for `samples`: each sample's tick's State publish time plus 30 µs (never 0:
/// a multi-process log).
pub fn receive_ns(samples: &[LoopSample]) -> Vec<u64> {
    let mut now = 1;
    samples
        .iter()
        .map(|s| {
            if let LoopSample::State(x) = s {
                now = x.header.publish_ns + 30_000;
            }
            now
        })
        .collect()
}
