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
    /// Per process: CPU time and context switches at [`RunGuard::mark_all`] (`None`: /proc
    /// could not be read), and when.
    window_start: Option<(std::time::Instant, Usages)>,
    /// The CPU window, once closed by [`RunGuard::close_window`].
    window: Option<CpuWindow>,
}

/// Per process: CPU time and context switches (`None`: unknown).
type Usages = BTreeMap<String, Option<(Duration, u64)>>;

/// Every process's CPU time and context switches over one window of wall time: from the
/// plant's start (where the benchmark starts the run's clock) to the moment the benchmark saw
/// the plant's exit, the loop's end (within its poll interval, 10 ms). A process that
/// outlives the loop (controller, observer, monitor) is read from /proc at that moment, the
/// plant from its `wait4` figures (it used nothing after its exit): so all share one window,
/// and the shares add up to at most the machine.
#[derive(Debug, Clone, Default)]
pub struct CpuWindow {
    /// The window's length, s.
    pub seconds: f64,
    /// Per process: user + system CPU time over the window, s (`None`: unknown, /proc could not
    /// be read at one end).
    pub cpu_s: BTreeMap<String, Option<f64>>,
    /// Per process: voluntary + involuntary context switches over the window.
    pub context_switches: BTreeMap<String, Option<u64>>,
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
        // Steal counts as other work: the hypervisor ran someone else on our CPUs.
        let times = read_proc_stat();
        let busy = times
            .as_ref()
            .map_or(Duration::ZERO, |t| t.busy + t.steal_total());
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
            window_start: None,
            window: None,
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
        let start = self
            .names()
            .into_iter()
            .map(|n| {
                let usage = self.sup.pid(&n).and_then(crate::child::proc_usage);
                (n, usage)
            })
            .collect();
        self.window_start = Some((std::time::Instant::now(), start));
        let mut l = LoadWatch {
            pids: self.sup.pids(),
            last: None,
            peak: 0.0,
        };
        l.sample();
        self.load = Some(l);
    }

    /// The names of the run's processes, from the pid files the supervisor keeps.
    fn names(&self) -> Vec<String> {
        ["plant", "controller", "observer", "monitor"]
            .into_iter()
            .filter(|n| self.sup.pid(n).is_some())
            .map(str::to_string)
            .collect()
    }

    /// Ends the CPU window now (call it as soon as the loop's last process, the plant, has
    /// exited): reads every live process's usage from /proc, takes the ended ones' from their
    /// exit. A /proc file that cannot be read makes that process's figure unknown.
    pub fn close_window(&mut self) {
        let Some((since, start)) = &self.window_start else {
            return;
        };
        let seconds = since.elapsed().as_secs_f64();
        let mut w = CpuWindow {
            seconds,
            ..CpuWindow::default()
        };
        for (name, at_start) in start {
            let usage = match self.sup.ended(name) {
                // Its wait4 figures count from the same mark.
                Some(e) => Some((e.cpu, e.context_switches)),
                None => match (
                    self.sup.pid(name).and_then(crate::child::proc_usage),
                    at_start,
                ) {
                    (Some((cpu, cs)), Some((cpu0, cs0))) => {
                        Some((cpu.saturating_sub(*cpu0), cs.saturating_sub(*cs0)))
                    }
                    _ => None,
                },
            };
            w.cpu_s
                .insert(name.clone(), usage.map(|(c, _)| c.as_secs_f64()));
            w.context_switches
                .insert(name.clone(), usage.map(|(_, n)| n));
        }
        self.window = Some(w);
    }

    /// The CPU window closed by [`RunGuard::close_window`].
    #[must_use]
    pub fn window(&self) -> Option<CpuWindow> {
        self.window.clone()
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

/// What /proc/stat says about the machine's CPUs so far.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ProcStat {
    /// Time all CPUs spent busy: user, nice, system, irq, softirq (not idle, iowait, steal).
    pub busy: Duration,
    /// Per CPU (`cpu0`, `cpu1`, …): time the hypervisor ran something else while the CPU had
    /// work (steal).
    pub steal: BTreeMap<String, Duration>,
}

impl ProcStat {
    /// Steal over all CPUs.
    #[must_use]
    pub fn steal_total(&self) -> Duration {
        self.steal.values().sum()
    }
}

/// Parses /proc/stat's text (`clk_tck` ticks per second); `None` when it has no `cpu ` line.
#[must_use]
pub fn parse_proc_stat(text: &str, clk_tck: u64) -> Option<ProcStat> {
    let fields = |line: &str| -> Vec<u64> {
        line.split_whitespace()
            .skip(1)
            .map(|v| v.parse().unwrap_or(0))
            .collect()
    };
    let ticks = |n: u64| Duration::from_nanos(n * 1_000_000_000 / clk_tck.max(1));
    let total = text.lines().find(|l| l.starts_with("cpu "))?;
    let f = fields(total);
    let busy: u64 = [0, 1, 2, 5, 6].iter().filter_map(|&i| f.get(i)).sum();
    let mut steal = BTreeMap::new();
    for line in text.lines() {
        let Some(name) = line.split_whitespace().next() else {
            continue;
        };
        if name.len() > 3 && name.starts_with("cpu") && name[3..].parse::<u32>().is_ok() {
            // Kernels before 2.6.11 have no steal column: no steal.
            let f = fields(line);
            steal.insert(name.to_string(), ticks(f.get(7).copied().unwrap_or(0)));
        }
    }
    Some(ProcStat {
        busy: ticks(busy),
        steal,
    })
}

/// /proc/stat now; `None` when it cannot be read (the figures that need it are then unknown).
fn read_proc_stat() -> Option<ProcStat> {
    let text = std::fs::read_to_string("/proc/stat").ok()?;
    // SAFETY: sysconf has no preconditions.
    let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) }.max(1) as u64;
    parse_proc_stat(&text, hz)
}

/// Steal per CPU between two readings over `wall_s`, % of that CPU.
#[must_use]
pub fn steal_percent(before: &ProcStat, after: &ProcStat, wall_s: f64) -> BTreeMap<String, f64> {
    after
        .steal
        .iter()
        .map(|(cpu, s)| {
            let s0 = before.steal.get(cpu).copied().unwrap_or_default();
            let pct = 100.0 * s.saturating_sub(s0).as_secs_f64() / wall_s.max(1e-3);
            (cpu.clone(), pct)
        })
        .collect()
}

/// Measures the CPU the rest of the machine used while a run went on: the machine's busy time
/// minus the run's processes', in % of one CPU.
#[derive(Debug, Clone)]
struct ForeignLoad {
    stat: Option<ProcStat>,
    since: std::time::Instant,
}

impl ForeignLoad {
    fn start() -> ForeignLoad {
        ForeignLoad {
            stat: read_proc_stat(),
            since: std::time::Instant::now(),
        }
    }

    /// The other work (% of one CPU) and the steal per CPU (% of that CPU) over the run; each
    /// `None`/empty when /proc/stat could not be read.
    fn measure(&self, exits: &BTreeMap<String, Exit>) -> (f64, Option<BTreeMap<String, f64>>) {
        let wall = self.since.elapsed().as_secs_f64().max(1e-3);
        let (Some(before), Some(after)) = (&self.stat, read_proc_stat()) else {
            return (0.0, None);
        };
        let ours: f64 = exits.values().map(|e| e.cpu.as_secs_f64()).sum();
        let busy = after.busy.saturating_sub(before.busy).as_secs_f64();
        let foreign = (100.0 * (busy - ours) / wall).max(0.0);
        (foreign, Some(steal_percent(before, &after, wall)))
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
    /// The same in the worst one-second interval, steal included.
    pub foreign_cpu_peak_percent: f64,
    /// Steal per CPU over the run, % of that CPU (`None`: /proc/stat unreadable).
    pub steal_percent: Option<BTreeMap<String, f64>>,
    /// Every process's CPU over one window (`None`: not measured).
    pub cpu_window: Option<CpuWindow>,
}

impl Measured {
    /// Steal over all CPUs during the run, % of one CPU (0 when unknown).
    #[must_use]
    pub fn steal_total_percent(&self) -> f64 {
        self.steal_percent
            .as_ref()
            .map_or(0.0, |s| s.values().sum())
    }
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

/// Which loop a four-process run is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LoopKind {
    /// The release binaries `plant`, `controller`, `observer`, `monitor`.
    Adrc,
    /// The loop-shaped floor: `adrc-bench floor-node` as plant, controller and observer, the
    /// real `monitor` (see `floor_node.rs`).
    Floor,
}

impl LoopKind {
    /// Its name in bench.json (`kind`).
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            LoopKind::Adrc => "adrc",
            LoopKind::Floor => "floor",
        }
    }
}

/// The process specs of a run of `kind`: the launcher's set; for the floor, plant, controller
/// and observer are `adrc-bench floor-node --role ROLE` with the same common arguments.
fn set_specs(bins: &Bins, run: &RunArgs, kind: LoopKind) -> Vec<Spec> {
    let mut specs = ProcessSet::default().specs(&bins.dir, run, RestartPolicy::default());
    if kind == LoopKind::Floor {
        for spec in &mut specs {
            let role = match spec.role {
                Some(Role::Plant) => "plant",
                Some(Role::Controller) => "controller",
                Some(Role::Observer) => "observer",
                Some(Role::Monitor) | None => continue,
            };
            let mut args: Vec<String> = vec!["floor-node".into(), "--role".into(), role.into()];
            args.append(&mut spec.args);
            spec.args = args;
            spec.program.clone_from(&bins.me);
        }
    }
    specs
}

/// Runs the four-process set of `kind` with `config` (mode, period, horizon, waits and cores
/// in it) on `prefix`, writing into `dir`; removes the big per-tick CSVs unless `keep_csv`.
pub fn run_set(
    bins: &Bins,
    kind: LoopKind,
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
        mcap: false,
    };
    let mut guard = RunGuard::new(prefix, dir)?;
    for spec in set_specs(bins, &run, kind) {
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
    guard.close_window();
    guard.expect_exit("monitor", Duration::from_secs(60))?;
    guard.terminate("controller")?;
    guard.terminate("observer")?;
    let exits = guard.exits();
    guard.finish()?;
    let (foreign_cpu_percent, steal_percent) = load.measure(&exits);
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
        steal_percent,
        cpu_window: guard.window(),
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
        replica: adrc_common::replica::Replica::A,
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
    guard.close_window();
    guard.expect_exit("controller", Duration::from_secs(30))?;
    let exits = guard.exits();
    guard.finish()?;
    let (foreign_cpu_percent, steal_percent) = load.measure(&exits);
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
        steal_percent,
        cpu_window: guard.window(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const STAT: &str = "cpu  100 5 50 1000 7 3 2 40 0 0\n\
                        cpu0 60 5 30 500 3 2 1 10 0 0\n\
                        cpu1 40 0 20 500 4 1 1 30 0 0\n\
                        intr 12345\n";

    #[test]
    fn proc_stat_gives_busy_time_and_steal_per_cpu() {
        let s = parse_proc_stat(STAT, 100).unwrap();
        // user + nice + system + irq + softirq = 160 ticks of 10 ms.
        assert_eq!(s.busy, Duration::from_millis(1600));
        assert_eq!(s.steal["cpu0"], Duration::from_millis(100));
        assert_eq!(s.steal["cpu1"], Duration::from_millis(300));
        assert_eq!(s.steal_total(), Duration::from_millis(400));
        // A second later cpu1 had 50 ticks more steal: 50 % of it.
        let later = STAT.replace("cpu1 40 0 20 500 4 1 1 30", "cpu1 40 0 20 500 4 1 1 80");
        let after = parse_proc_stat(&later, 100).unwrap();
        let p = steal_percent(&s, &after, 1.0);
        assert_eq!(p["cpu0"], 0.0);
        assert!((p["cpu1"] - 50.0).abs() < 1e-9);
    }

    #[test]
    fn a_proc_stat_without_cpus_or_steal_is_unknown_or_zero() {
        assert_eq!(parse_proc_stat("", 100), None);
        assert_eq!(parse_proc_stat("intr 1\n", 100), None);
        // An old kernel's lines without a steal column: no steal, not an error.
        let s = parse_proc_stat("cpu 1 2 3 4\ncpu0 1 2 3 4\n", 100).unwrap();
        assert_eq!(s.steal["cpu0"], Duration::ZERO);
    }

    #[test]
    fn the_floor_runs_the_bench_as_plant_controller_and_observer_beside_the_real_monitor() {
        let bins = Bins {
            dir: PathBuf::from("/bin-dir"),
            me: PathBuf::from("/bench/adrc-bench"),
        };
        let run = RunArgs {
            config: Some(PathBuf::from("c.toml")),
            prefix: "p-1".into(),
            mode: adrc_common::config::Mode::Realtime,
            out: PathBuf::from("/out"),
            law: None,
            figures: false,
            export: false,
            mcap: false,
        };
        let real = set_specs(&bins, &run, LoopKind::Adrc);
        let floor = set_specs(&bins, &run, LoopKind::Floor);
        assert_eq!(real.len(), 4);
        for (r, f) in real.iter().zip(&floor) {
            assert_eq!((&r.name, r.role), (&f.name, f.role));
            if r.role == Some(Role::Monitor) {
                assert_eq!((&r.program, &r.args), (&f.program, &f.args));
            } else {
                assert_eq!(f.program, bins.me);
                assert_eq!(f.args[..3], ["floor-node", "--role", r.name.as_str()]);
                assert_eq!(f.args[3..], r.args[..]);
            }
        }
    }
}
