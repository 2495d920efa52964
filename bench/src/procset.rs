//! Runs of real processes: the four-process set (the launcher's process set and arguments,
//! `adrc_launch::set`, started in its order) and the two-process transport loop
//! (`adrc-bench loop-peer` twice), both on the launcher's supervisor. Each run has its own
//! iceoryx2 prefix, and a [`RunGuard`] that kills whatever is left and removes the prefix's
//! shared memory on every path out, errors included.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

use adrc_common::config::Config;
use adrc_launch::set::{ProcessSet, RestartPolicy, Role, RunArgs};
use adrc_launch::supervisor::{Event, Ready, Spec, Supervisor};
use anyhow::{anyhow, bail, Context, Result};
use serde_json::Value;

use crate::child::Exit;
use crate::peer::{PeerResult, HGRM_FILE, RESULT_FILE};

/// How long a process may take to bring its node up.
const STARTUP: Duration = Duration::from_secs(20);
/// Lines of a log quoted in an error.
const TAIL: usize = 15;

/// The processes of a run, on the launcher's [`Supervisor`]: a child dying with an error fails
/// the run at once, and dropping it SIGKILLs and reaps whatever still runs and removes the
/// prefix's iceoryx2 resources.
#[derive(Debug)]
pub struct RunGuard {
    sup: Supervisor,
    load: Option<LoadWatch>,
}

/// Samples, about once a second while the run's processes all live, the CPU the rest of the
/// machine uses; keeps the peak. A short burst of other work (another loop started for a few
/// seconds) ruins a long run's percentiles without moving its average much.
#[derive(Debug)]
struct LoadWatch {
    pids: Vec<libc::pid_t>,
    last: Option<(std::time::Instant, Duration, Duration)>,
    peak: f64,
}

/// Sampling interval of [`LoadWatch`].
const LOAD_INTERVAL: Duration = Duration::from_secs(1);

impl LoadWatch {
    fn sample(&mut self) {
        let now = std::time::Instant::now();
        if self
            .last
            .is_some_and(|(t, _, _)| now.duration_since(t) < LOAD_INTERVAL)
        {
            return;
        }
        let mut ours = Duration::ZERO;
        for &pid in &self.pids {
            match crate::child::proc_usage(pid) {
                Some((cpu, _)) => ours += cpu,
                None => {
                    // A process has exited: the sample would be wrong; stop here.
                    self.last = None;
                    self.pids.clear();
                    return;
                }
            }
        }
        let busy = machine_busy();
        if let Some((t, b, o)) = self.last {
            let dt = now.duration_since(t).as_secs_f64();
            let foreign =
                busy.saturating_sub(b).as_secs_f64() - ours.saturating_sub(o).as_secs_f64();
            self.peak = self.peak.max(100.0 * foreign / dt);
        }
        self.last = Some((now, busy, ours));
    }
}

/// Fails on the first process that ended with an error (the measurement would be wrong).
fn fail_on_error(sup: &Supervisor, events: &[Event], waiting_for: &str) -> Result<()> {
    for e in events {
        if let Event::Ended { name, status } = e {
            if *status != 0 && name != waiting_for {
                bail!(
                    "{name} failed (status {status}) while waiting for {waiting_for}; its log:\n{}",
                    sup.log_tail(name, TAIL)
                );
            }
        }
    }
    Ok(())
}

impl RunGuard {
    /// A run on `prefix` in `dir` (logs in `dir/logs`).
    pub fn new(prefix: &str, dir: &Path) -> Result<RunGuard> {
        Ok(RunGuard {
            sup: Supervisor::new(prefix, dir, false)?,
            load: None,
        })
    }

    /// Starts a process of the run and, with `wait` and when it brings up a node, waits until
    /// the node is alive.
    pub fn start(&mut self, spec: Spec, wait: bool) -> Result<()> {
        let name = spec.name.clone();
        let has_node = spec.role.is_some();
        self.sup.start(spec)?;
        if !(wait && has_node) {
            return Ok(());
        }
        let (ready, events) = self.sup.wait_ready(&name, STARTUP)?;
        fail_on_error(&self.sup, &events, &name)?;
        match ready {
            Ready::Up => Ok(()),
            Ready::Exited => bail!(
                "{name} exited before its node was up; its log:\n{}",
                self.sup.log_tail(&name, TAIL)
            ),
            Ready::TimedOut => bail!("watchdog: no live {name} node within {STARTUP:?}"),
        }
    }

    /// Waits up to `timeout` for `name` to exit with status 0; fails as soon as another child
    /// dies with an error.
    pub fn expect_exit(&mut self, name: &str, timeout: Duration) -> Result<Exit> {
        let mut load = self.load.take();
        let r = self.sup.wait_ended(name, timeout, |sup, events| {
            if let Some(l) = &mut load {
                l.sample();
            }
            fail_on_error(sup, events, name)
        });
        self.load = load;
        match r? {
            Some(e) if e.success() => Ok(e),
            Some(e) => bail!(
                "{name} failed ({}); its log:\n{}",
                e.describe(),
                self.sup.log_tail(name, TAIL)
            ),
            None => bail!(
                "watchdog: {name} did not finish within {timeout:?}; its log:\n{}",
                self.sup.log_tail(name, TAIL)
            ),
        }
    }

    /// SIGTERMs `name` (clean shutdown) and reaps it; it must exit 0 within a few seconds.
    pub fn terminate(&mut self, name: &str) -> Result<Exit> {
        if let Some(e) = self.sup.ended(name) {
            bail!(
                "{name} had exited early ({}); its log:\n{}",
                e.describe(),
                self.sup.log_tail(name, TAIL)
            );
        }
        let e = self.sup.terminate(name, Duration::from_secs(5))?;
        if !e.success() {
            bail!(
                "{name} did not stop cleanly on SIGTERM ({}); its log:\n{}",
                e.describe(),
                self.sup.log_tail(name, TAIL)
            );
        }
        Ok(e)
    }

    /// Starts every child's measurement window now (see [`crate::child::Child::mark`]), and
    /// the sampling of the other load on the machine.
    pub fn mark_all(&mut self) {
        self.sup.mark_all();
        let mut l = LoadWatch {
            pids: self.sup.pids(),
            last: None,
            peak: 0.0,
        };
        l.sample();
        self.load = Some(l);
    }

    /// The highest other load seen in a one-second interval, % of one CPU.
    #[must_use]
    pub fn foreign_peak(&self) -> f64 {
        self.load.as_ref().map_or(0.0, |l| l.peak)
    }

    /// Every child's exit, by name (all must have been reaped).
    #[must_use]
    pub fn exits(&self) -> BTreeMap<String, Exit> {
        self.sup.exits()
    }

    /// Kills what is left and removes the prefix's shared memory.
    pub fn finish(&mut self) -> Result<()> {
        self.sup.finish()
    }
}

/// CPU time the whole machine spent busy so far (user, nice, system, irq, softirq of all CPUs;
/// not idle, iowait or steal), from /proc/stat.
fn machine_busy() -> Duration {
    let text = std::fs::read_to_string("/proc/stat").unwrap_or_default();
    let Some(line) = text.lines().find(|l| l.starts_with("cpu ")) else {
        return Duration::ZERO;
    };
    let f: Vec<u64> = line
        .split_whitespace()
        .skip(1)
        .map(|v| v.parse().unwrap_or(0))
        .collect();
    let busy: u64 = [0, 1, 2, 5, 6].iter().filter_map(|&i| f.get(i)).sum();
    // SAFETY: sysconf has no preconditions.
    let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) }.max(1) as u64;
    Duration::from_nanos(busy * 1_000_000_000 / hz)
}

/// Measures the CPU the rest of the machine used while a run went on: the machine's busy time
/// minus the run's processes', in % of one CPU.
#[derive(Debug, Clone, Copy)]
struct ForeignLoad {
    busy: Duration,
    since: std::time::Instant,
}

impl ForeignLoad {
    fn start() -> ForeignLoad {
        ForeignLoad {
            busy: machine_busy(),
            since: std::time::Instant::now(),
        }
    }

    fn percent(self, exits: &BTreeMap<String, Exit>) -> f64 {
        let wall = self.since.elapsed().as_secs_f64().max(1e-3);
        let ours: f64 = exits.values().map(|e| e.cpu.as_secs_f64()).sum();
        let busy = machine_busy().saturating_sub(self.busy).as_secs_f64();
        (100.0 * (busy - ours) / wall).max(0.0)
    }
}

/// What one run measured, before it becomes a table row.
#[derive(Debug, Clone)]
pub struct Measured {
    /// Ticks recorded.
    pub ticks: u64,
    /// Loop latency percentiles.
    pub latency_ns: Option<adrc_monitor::summary::LatencyNs>,
    /// Ticks per second.
    pub tick_rate_hz: f64,
    /// Deadline misses.
    pub deadline_misses: u64,
    /// Per process: how it ended, CPU time and context switches from the run's start.
    pub exits: BTreeMap<String, Exit>,
    /// The run's loop-latency histogram file.
    pub hgrm: PathBuf,
    /// Measured wall time of the loop, s.
    pub duration_s: f64,
    /// Other facts worth keeping (lost ticks, ...).
    pub extra: BTreeMap<String, Value>,
    /// CPU the rest of the machine used meanwhile, % of one CPU (other work disturbing the
    /// figures).
    pub foreign_cpu_percent: f64,
    /// The same in the worst one-second interval.
    pub foreign_cpu_peak_percent: f64,
}

/// Where the binaries are and how to call them.
#[derive(Debug, Clone)]
pub struct Bins {
    /// Directory of `plant`, `controller`, `observer`, `monitor`.
    pub dir: PathBuf,
    /// This executable (for `loop-peer`).
    pub me: PathBuf,
}

impl Bins {
    /// Checks that every binary exists.
    pub fn check(&self) -> Result<()> {
        for b in ["plant", "controller", "observer", "monitor", "adrc-log"] {
            let p = self.dir.join(b);
            if !p.is_file() {
                bail!(
                    "binary {} not found (build with: cargo build --release --workspace, or pass \
                     --bin-dir)",
                    p.display()
                );
            }
        }
        Ok(())
    }
}

/// Runs the four-process set with `config` (mode, period, horizon, waits and cores in it) on
/// `prefix`, writing into `dir`; removes the big per-tick CSVs unless `keep_csv`.
pub fn run_set(
    bins: &Bins,
    config: &Config,
    prefix: &str,
    dir: &Path,
    keep_csv: bool,
) -> Result<Measured> {
    config.validate()?;
    let _ = std::fs::remove_dir_all(dir);
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let config_path = dir.join("bench-config.toml");
    std::fs::write(&config_path, config.to_toml_string())?;
    let run = RunArgs {
        config: Some(config_path),
        prefix: prefix.to_string(),
        mode: config.runtime.mode,
        out: dir.to_path_buf(),
        law: None,
        figures: false,
        // The run's files are exported below, after the measurement: the export formats
        // every tick as text, which is no part of the loop's cost.
        export: false,
    };
    let mut guard = RunGuard::new(prefix, dir)?;
    for spec in ProcessSet::default().specs(&bins.dir, &run, RestartPolicy::default()) {
        // The plant is not waited for: its start is the run's; it starts after the launcher's
        // settle (a live node is not yet a connected port).
        let wait = spec.role != Some(Role::Plant);
        if !wait {
            std::thread::sleep(adrc_launch::launch::SETTLE_BEFORE_PLANT);
        }
        guard.start(spec, wait)?;
    }
    // CPU and context switches count from the plant's start: the others' start-up is left out.
    guard.mark_all();
    let load = ForeignLoad::start();

    let horizon = Duration::from_secs_f64(config.scenario.horizon_s);
    // Lockstep is much faster than real time, but a pathological layout can be far slower.
    let timeout = horizon * 4 + Duration::from_secs(60);
    guard.expect_exit("plant", timeout)?;
    guard.expect_exit("monitor", Duration::from_secs(60))?;
    guard.terminate("controller")?;
    guard.terminate("observer")?;
    let exits = guard.exits();
    guard.finish()?;
    let foreign_cpu_percent = load.percent(&exits);
    let foreign_cpu_peak_percent = guard.foreign_peak();
    let export = std::process::Command::new(bins.dir.join("adrc-log"))
        .args(["export", "--no-figures"])
        .arg(dir)
        .stdout(std::process::Stdio::null())
        .status()
        .context("running adrc-log export")?;
    anyhow::ensure!(
        export.success(),
        "adrc-log export {} failed ({export})",
        dir.display()
    );

    let summary_path = dir.join("summary.json");
    let text = std::fs::read_to_string(&summary_path)
        .with_context(|| format!("the monitor wrote no {}", summary_path.display()))?;
    let summary: Value = serde_json::from_str(&text)
        .with_context(|| format!("{} is not JSON", summary_path.display()))?;
    let latency_ns = summary
        .get("latency_ns")
        .filter(|v| !v.is_null())
        .map(|v| serde_json::from_value(v.clone()))
        .transpose()
        .context("summary.json: latency_ns")?;
    let u = |key: &str| summary.get(key).and_then(Value::as_u64);
    let ticks = u("ticks").ok_or_else(|| anyhow!("summary.json has no `ticks`"))?;
    let tick_rate_hz = summary
        .get("tick_rate_hz")
        .and_then(Value::as_f64)
        .unwrap_or(0.0);
    let mut extra = BTreeMap::new();
    for key in [
        "lost_ticks",
        "ticks_without_torque",
        "failsafe_ticks",
        "degraded_ticks",
        "schedule_slips",
        "rejected_samples",
        "torque_bound_violations",
    ] {
        if let Some(v) = summary.get(key) {
            extra.insert(key.to_string(), v.clone());
        }
    }
    // Every tick, misses and slips included (the loop latency covers successful ticks only),
    // and where the successful ticks' percentile curve ends.
    if let Some(e) = summary.get("end_to_end_ns") {
        extra.insert("end_to_end_ns".to_string(), e.clone());
    }
    if ticks > 0 {
        let misses = u("deadline_misses").unwrap_or(0);
        extra.insert(
            "miss_rate".to_string(),
            Value::from(misses as f64 / ticks as f64),
        );
    }
    if let Some(t) = summary.get("timing_ns") {
        for key in [
            "tick_lateness",
            "state_hop",
            "torque_hop",
            "controller_compute",
        ] {
            if let Some(v) = t.get(key) {
                extra.insert(format!("{key}_ns"), v.clone());
            }
        }
    }
    if !keep_csv {
        for f in ["ticks.csv", "timing.csv"] {
            let _ = std::fs::remove_file(dir.join(f));
        }
    }
    let duration_s = if tick_rate_hz > 0.0 {
        ticks.saturating_sub(1) as f64 / tick_rate_hz
    } else {
        0.0
    };
    Ok(Measured {
        ticks,
        latency_ns,
        tick_rate_hz,
        deadline_misses: u("deadline_misses").unwrap_or(0),
        exits,
        hgrm: dir.join("loop_latency.hgrm"),
        duration_s,
        extra,
        foreign_cpu_percent,
        foreign_cpu_peak_percent,
    })
}

/// The two-process loop over `transport` (`iceoryx2` or `uds`): `loop-peer` options shared by
/// both sides, plus each side's core.
#[derive(Debug, Clone)]
pub struct PairSpec {
    /// `iceoryx2` or `uds`.
    pub transport: &'static str,
    /// `block`, `spin`, `yield`, `hybrid`.
    pub wait: &'static str,
    /// Paced at `period_s`, or back to back.
    pub paced: bool,
    /// Period, s.
    pub period_s: f64,
    /// Ticks after tick 0.
    pub ticks: u64,
    /// Cores of the plant side and the controller side.
    pub cores: [Option<usize>; 2],
}

/// Runs the two-process loop.
pub fn run_pair(bins: &Bins, spec: &PairSpec, prefix: &str, dir: &Path) -> Result<Measured> {
    let _ = std::fs::remove_dir_all(dir);
    let mut args: Vec<String> = vec![
        "loop-peer".into(),
        "--transport".into(),
        spec.transport.into(),
        "--wait".into(),
        spec.wait.into(),
        "--period-s".into(),
        format!("{}", spec.period_s),
        "--ticks".into(),
        spec.ticks.to_string(),
        "--prefix".into(),
        prefix.into(),
        "--out".into(),
        dir.display().to_string(),
    ];
    if spec.paced {
        args.push("--paced".into());
    }
    let side = |name: &str, core: Option<usize>| {
        let mut a = args.clone();
        a.extend(["--side".into(), name.into()]);
        if let Some(c) = core {
            a.extend(["--core".into(), c.to_string()]);
        }
        a
    };
    let peer = |name: &str, role: Option<Role>, core: Option<usize>| Spec {
        name: name.to_string(),
        role,
        program: bins.me.clone(),
        args: side(name, core),
        policy: RestartPolicy::default(),
    };
    let mut guard = RunGuard::new(prefix, dir)?;
    // Over iceoryx2 the plant side starts once the controller side's node is up; a socket
    // peer has no node (the plant side retries its connection).
    let node = (spec.transport == "iceoryx2").then_some(Role::Controller);
    guard.start(peer("controller", node, spec.cores[1]), true)?;
    guard.start(peer("plant", None, spec.cores[0]), false)?;
    guard.mark_all();
    let load = ForeignLoad::start();
    let ticks_time = Duration::from_secs_f64(spec.period_s * spec.ticks as f64);
    guard.expect_exit("plant", ticks_time * 4 + Duration::from_secs(60))?;
    guard.expect_exit("controller", Duration::from_secs(30))?;
    let exits = guard.exits();
    guard.finish()?;
    let foreign_cpu_percent = load.percent(&exits);
    let foreign_cpu_peak_percent = guard.foreign_peak();

    let path = dir.join(RESULT_FILE);
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("the plant side wrote no {}", path.display()))?;
    let r: PeerResult = serde_json::from_str(&text)
        .with_context(|| format!("{} is not a result", path.display()))?;
    let mut extra = BTreeMap::new();
    if r.dropped > 0 {
        extra.insert("dropped_samples".into(), Value::from(r.dropped));
    }
    for (key, v) in [
        ("state_hop_ns", r.state_hop_ns),
        ("torque_hop_ns", r.torque_hop_ns),
        ("controller_compute_ns", r.compute_ns),
    ] {
        if let Some(v) = v {
            extra.insert(key.into(), serde_json::to_value(v)?);
        }
    }
    Ok(Measured {
        ticks: r.ticks,
        latency_ns: r.latency_ns,
        tick_rate_hz: if r.elapsed_s > 0.0 {
            r.ticks.saturating_sub(1) as f64 / r.elapsed_s
        } else {
            0.0
        },
        deadline_misses: r.deadline_misses,
        exits,
        hgrm: dir.join(HGRM_FILE),
        duration_s: r.elapsed_s,
        extra,
        foreign_cpu_percent,
        foreign_cpu_peak_percent,
    })
}
