//! The sampler thread: reads `/proc` every [`SAMPLE_PERIOD`], appends each sample to the
//! record file and keeps the live status part up to date — all off the monitor's drain loop,
//! which only copies a short string out of a mutex, without waiting for it, once per status
//! interval.

use std::fs::{File, OpenOptions};
use std::io::{Read as _, Seek as _, SeekFrom, Write as _};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

use super::analysis::{analyse, status_part};
use super::file::{header, line, NOISE_FILE};
use super::procfs::ProcFs;
use super::{Sample, MONITOR, ROLES, SAMPLE_PERIOD};

/// Where the processes of a run are found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Pids {
    /// The launcher's `<run dir>/pids` (`<role>.pid`, rewritten at each restart).
    pub dir: PathBuf,
    /// The monitor's own pid (the monitor may run without a launcher).
    pub monitor: u32,
}

impl Pids {
    /// The pid of each role now (None: no pid file, or not a pid).
    #[must_use]
    pub fn current(&self) -> [Option<u32>; 4] {
        std::array::from_fn(|r| {
            if r == MONITOR {
                return Some(self.monitor);
            }
            std::fs::read_to_string(self.dir.join(format!("{}.pid", ROLES[r])))
                .ok()?
                .trim()
                .parse()
                .ok()
        })
    }
}

/// Takes one sample: the time, then every CPU, then each role's process.
#[must_use]
pub fn sample(proc: &ProcFs, pids: &Pids, mono_ns: u64) -> Sample {
    let cpus = proc.cpus();
    let procs = pids.current().map(|p| p.and_then(|p| proc.process(p)));
    Sample {
        mono_ns,
        cpus,
        procs,
    }
}

/// Samples in the status part is recomputed after (about once a second).
const STATUS_EVERY: u64 = 20;
/// Samples the status part covers: the last minute. The file keeps the whole record (the
/// summary is computed from it); in memory, and in each recomputation, a run of any length
/// then costs the same (at 50 ms, an hour would be 72 000 samples, re-read every second).
const STATUS_WINDOW: usize = 1200;

/// What the thread shares with the monitor.
#[derive(Debug, Default)]
struct Shared {
    status: String,
    warning: Option<String>,
}

/// The running sampler; stops (with a last sample) when dropped or [`NoiseSampler::stop`]ped.
#[derive(Debug)]
pub struct NoiseSampler {
    stop: Arc<AtomicBool>,
    shared: Arc<Mutex<Shared>>,
    handle: Option<JoinHandle<()>>,
}

/// Opens `path` for appending; a last line torn by a killed monitor is ended first, so that it
/// stays one bad line rather than spoiling the next session's header.
fn open_for_append(path: &Path) -> std::io::Result<File> {
    let mut f = OpenOptions::new()
        .read(true)
        .append(true)
        .create(true)
        .open(path)?;
    let len = f.metadata()?.len();
    if len > 0 {
        f.seek(SeekFrom::Start(len - 1))?;
        let mut last = [0u8; 1];
        f.read_exact(&mut last)?;
        if last[0] != b'\n' {
            f.write_all(b"\n")?;
        }
    }
    Ok(f)
}

impl NoiseSampler {
    /// Starts sampling `proc` for the processes `pids` into `out/noise-samples.csv` (appended
    /// to, after a header line), every `period`. Errors only when the file cannot be opened
    /// or the thread not started.
    ///
    /// # Errors
    /// As said.
    pub fn start(
        proc: ProcFs,
        pids: Pids,
        out: &Path,
        period: Duration,
    ) -> std::io::Result<NoiseSampler> {
        let path = out.join(NOISE_FILE);
        let mut file = open_for_append(&path)?;
        let stop = Arc::new(AtomicBool::new(false));
        let shared = Arc::new(Mutex::new(Shared::default()));
        let (flag, to) = (Arc::clone(&stop), Arc::clone(&shared));
        let handle = std::thread::Builder::new()
            .name("noise-sampler".to_string())
            .spawn(move || {
                let warn = |w: String| {
                    if let Ok(mut s) = to.lock() {
                        s.warning.get_or_insert(w);
                    }
                };
                if let Some(w) = adrc_ipc::sched::background_thread() {
                    warn(w);
                }
                let first = sample(&proc, &pids, adrc_ipc::clock::monotonic_ns());
                // The CPU count of this session's header: a CPU brought online later is left
                // out rather than shifting the columns.
                let cpus = first.cpus.len();
                let mut writable = match file.write_all(format!("{}\n", header(cpus)).as_bytes()) {
                    Ok(()) => true,
                    Err(e) => {
                        warn(format!("cannot write {}: {e}", path.display()));
                        false
                    }
                };
                let mut samples = std::collections::VecDeque::from([first]);
                let mut taken: u64 = 1;
                let mut stopping = false;
                loop {
                    let last = samples.back().expect("one at least");
                    if writable {
                        if let Err(e) = file.write_all(line(last, cpus).as_bytes()) {
                            warn(format!("cannot write {}: {e}", path.display()));
                            writable = false;
                        }
                    }
                    if taken % STATUS_EVERY == 2 {
                        // Early (at the second sample) and then about once a second.
                        if let Some(n) = analyse(samples.make_contiguous(), None, 0) {
                            let status = status_part(&n);
                            if let Ok(mut s) = to.lock() {
                                s.status = status;
                            }
                        }
                    }
                    if stopping {
                        return;
                    }
                    // A stop wakes it at once (unpark), or finds the flag before the sleep.
                    if !flag.load(Ordering::Relaxed) {
                        std::thread::park_timeout(period);
                    }
                    stopping = flag.load(Ordering::Relaxed);
                    // After a stop too: the record ends at the end.
                    if samples.len() == STATUS_WINDOW {
                        samples.pop_front();
                    }
                    samples.push_back(sample(&proc, &pids, adrc_ipc::clock::monotonic_ns()));
                    taken += 1;
                }
            })?;
        Ok(NoiseSampler {
            stop,
            shared,
            handle: Some(handle),
        })
    }

    /// Starts the sampler of a monitor recording into `out`: the machine's `/proc`, the
    /// launcher's pid files in `out/pids`, every [`SAMPLE_PERIOD`].
    ///
    /// # Errors
    /// As [`NoiseSampler::start`].
    pub fn for_run(out: &Path) -> std::io::Result<NoiseSampler> {
        let pids = Pids {
            dir: out.join("pids"),
            monitor: std::process::id(),
        };
        NoiseSampler::start(ProcFs::system(), pids, out, SAMPLE_PERIOD)
    }

    /// The status line's part so far (empty before the second sample), or None when the
    /// sampler holds it this instant: the caller keeps its last one rather than wait.
    #[must_use]
    pub fn status(&self) -> Option<String> {
        self.shared.try_lock().ok().map(|s| s.status.clone())
    }

    /// The first problem the sampler met (its priority, its file), to be reported once.
    #[must_use]
    pub fn take_warning(&self) -> Option<String> {
        self.shared
            .try_lock()
            .ok()
            .and_then(|mut s| s.warning.take())
    }

    /// Takes a last sample and stops the thread.
    pub fn stop(mut self) {
        self.halt();
    }

    fn halt(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(h) = self.handle.take() {
            h.thread().unpark();
            let _ = h.join();
        }
    }
}

impl Drop for NoiseSampler {
    fn drop(&mut self) {
        self.halt();
    }
}
