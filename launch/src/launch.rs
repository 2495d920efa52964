//! One supervised run of the process set, start to end: what `adrc-launch` (and so
//! `scripts/launch.sh`) does.
//!
//! Validates everything before anything starts (config, process set, binaries, the run
//! directory), starts the set in its order, places the injected faults on the plant's tick 0,
//! forwards the monitor's status lines, waits for the plant to finish the horizon and the
//! monitor to write its outputs, stops the rest, removes the run's shared memory and judges the
//! run by its summary. Exit status: 0; 1 when a process failed, no summary was written or a
//! torque bound was violated; 2 on bad usage; 128 + the signal on SIGINT, SIGTERM, SIGHUP.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use adrc_common::config::{Config, Law, Mode};
use anyhow::{Context as _, Result};

use crate::fault::{Action, Fault};
use crate::follow::{last_summary, tick0_announcement, Follower};
use crate::guard::GuardHandle;
use crate::set::{ProcessSet, RestartPolicy, Role, RunArgs};
use crate::signals::{exit_status_for, received, Interrupted};
use crate::supervisor::{Event, Ready, Supervisor, POLL};

/// How long a process may take to bring its node up before the next one starts anyway (the
/// plant then decides, after its `startup_timeout_s`, whether it can run without it).
const READY_TIMEOUT: Duration = Duration::from_secs(20);
/// Pause before the plant starts, once the others' nodes are up. A live node is not yet a
/// connected port: the controller creates its Torque publisher after its node and its State
/// subscriber, and the plant starts tick 0 as soon as every State subscriber is there, so
/// without the pause the first ~15 Torques can miss the plant (seen as a controller lost at
/// tick 0 in the fault suite), or the observer's Torque subscriber is not there for Torque(0)
/// and it stays cold for its 40-tick warm-up (41 degraded ticks in the system tests). The old
/// launcher slept the same 0.2 s; the benchmark and the system tests use this constant too.
pub const SETTLE_BEFORE_PLANT: Duration = Duration::from_millis(200);
/// How long the monitor may take, after the plant's end, to write its outputs.
const MONITOR_GRACE: Duration = Duration::from_secs(60);
/// The same after a plant that failed: no last tick will come.
const MONITOR_GRACE_FAILED: Duration = Duration::from_secs(2);
/// How long a process gets to stop on SIGTERM before SIGKILL.
const STOP_GRACE: Duration = Duration::from_secs(3);

/// What the launcher was asked to do.
#[derive(Debug, Clone)]
pub struct Options {
    /// The configuration (`None`: the built-in paper scenario).
    pub config: Option<PathBuf>,
    /// Overrides `runtime.mode`.
    pub mode: Option<Mode>,
    /// The run directory (`None`: a fresh one in `runs_dir`).
    pub out: Option<PathBuf>,
    /// Where fresh run directories go.
    pub runs_dir: PathBuf,
    /// The iceoryx2 prefix.
    pub prefix: String,
    /// Overrides `controller.law`.
    pub law: Option<Law>,
    /// The binaries of the set.
    pub bin_dir: PathBuf,
    /// The monitor draws its figures.
    pub figures: bool,
    /// The monitor's export writes `run.mcap` too.
    pub mcap: bool,
    /// The process set (`None`: the built-in default, config/processes.toml).
    pub processes: Option<PathBuf>,
    /// Roles to add a hot standby to (`--standby controller,observer`).
    pub standby: Vec<Role>,
    /// The restart policy of processes without one of their own.
    pub restart: RestartPolicy,
    /// Faults to inject.
    pub faults: Vec<Fault>,
    /// This launcher's own executable (the guardian is started from it).
    pub exe: PathBuf,
}

/// Refused before anything started: exit 2.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct Usage(pub String);

/// A fresh run directory `runs_dir/<YYYYmmdd-HHMMSS>-<mode>` (local time), `-2`, `-3`, … when
/// taken.
fn fresh_run_dir(runs_dir: &Path, mode: Mode) -> PathBuf {
    let secs = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_secs()) as libc::time_t;
    // SAFETY: localtime_r fills the zeroed tm from a valid time_t; no shared state.
    let tm = unsafe {
        let mut tm: libc::tm = std::mem::zeroed();
        libc::localtime_r(&secs, &mut tm);
        tm
    };
    let mode = match mode {
        Mode::Realtime => "realtime",
        Mode::Lockstep => "lockstep",
    };
    let base = runs_dir.join(format!(
        "{:04}{:02}{:02}-{:02}{:02}{:02}-{mode}",
        tm.tm_year + 1900,
        tm.tm_mon + 1,
        tm.tm_mday,
        tm.tm_hour,
        tm.tm_min,
        tm.tm_sec
    ));
    let mut out = base.clone();
    let mut n = 2;
    while out.exists() {
        out = PathBuf::from(format!("{}-{n}", base.display()));
        n += 1;
    }
    out
}

/// One fault's next step, at a time.
#[derive(Debug, Clone, Copy)]
struct Due {
    at: Instant,
    fault: Fault,
    /// The second half of a freeze: SIGCONT to this pid.
    resume: Option<libc::pid_t>,
}

/// Runs the process set once; returns the exit status (errors before the start are [`Usage`]).
pub fn launch(opts: &Options) -> Result<u8> {
    // Everything is checked before anything is created: one message, exit 2, nothing left.
    adrc_ipc::service::validate_prefix(&opts.prefix).map_err(|e| Usage(format!("{e}")))?;
    let mut config = match &opts.config {
        Some(p) => Config::load(p),
        None => Ok(Config::default()),
    }
    .map_err(|e| Usage(format!("invalid configuration, nothing was started: {e}")))?;
    if let Some(m) = opts.mode {
        config.runtime.mode = m;
    }
    config
        .validate()
        .map_err(|e| Usage(format!("invalid configuration, nothing was started: {e}")))?;
    let set = match &opts.processes {
        Some(p) => ProcessSet::load(p),
        None => Ok(ProcessSet::default()),
    }
    .map_err(|e| Usage(format!("invalid process set, nothing was started: {e}")))?;
    let set = set
        .with_standby(&opts.standby)
        .map_err(|e| Usage(format!("{e}; nothing was started")))?;
    for f in &opts.faults {
        if !set.process.iter().any(|e| e.name() == f.process()) {
            return Err(Usage(format!(
                "--fault {f}: no process {} in this run (a standby needs --standby); nothing \
                 was started",
                f.process()
            ))
            .into());
        }
    }
    if let Some(w) = standby_overload_warning(&config, &set) {
        eprintln!("launch: warning: {w}");
    }
    for e in &set.process {
        let program = e.program(&opts.bin_dir);
        if !program.is_file() {
            return Err(Usage(format!(
                "binary {} not found (build with: cargo build --release --workspace)",
                program.display()
            ))
            .into());
        }
    }
    let mode = config.runtime.mode;
    let out = match &opts.out {
        Some(o) => {
            for held in ["ticks.csv", "run.log"] {
                if o.join(held).exists() {
                    // A monitor continues the run log it finds (that is how a restarted
                    // monitor resumes a run); a new run must not be appended to an old one.
                    return Err(Usage(format!(
                        "{} already holds a run ({held}); choose another --out or remove it",
                        o.display()
                    ))
                    .into());
                }
            }
            o.clone()
        }
        None => fresh_run_dir(&opts.runs_dir, mode),
    };

    let mut sup = Supervisor::new(&opts.prefix, &out, true)?;
    // The faults and pids of an earlier, failed launch into this directory are not this run's.
    let _ = std::fs::remove_file(out.join("faults.log"));
    if let Ok(d) = std::fs::read_dir(out.join("pids")) {
        for e in d.flatten() {
            let _ = std::fs::remove_file(e.path());
        }
    }
    sup.announce = true;
    let mut guard = GuardHandle::spawn(&opts.exe, &opts.prefix, &out)?;
    let run = RunArgs {
        config: opts.config.clone(),
        prefix: opts.prefix.clone(),
        mode,
        out: out.clone(),
        law: opts.law,
        figures: opts.figures,
        export: true,
        mcap: opts.mcap,
    };
    let specs = set.specs(&opts.bin_dir, &run, opts.restart);
    let mode_name = if mode == Mode::Lockstep {
        "lockstep"
    } else {
        "realtime"
    };
    eprintln!(
        "launch: run {} ({mode_name}) -> {}",
        opts.prefix,
        out.display()
    );

    let result = supervise(&mut sup, &specs, opts);
    match result {
        Ok(failed) => {
            let status = judge(&mut sup, &out, failed);
            guard.release();
            status
        }
        Err(e) if e.is::<Interrupted>() => {
            eprintln!("launch: interrupted, stopping the process set");
            let _ = sup.stop_all(STOP_GRACE);
            let _ = sup.finish();
            guard.release();
            Ok(exit_status_for(received().unwrap_or(libc::SIGINT)))
        }
        Err(e) => {
            let _ = sup.stop_all(STOP_GRACE);
            let _ = sup.finish();
            guard.release();
            Err(e)
        }
    }
}

/// Fails with [`Interrupted`] once a signal came.
fn check_signal() -> Result<()> {
    if received().is_some() {
        return Err(Interrupted.into());
    }
    Ok(())
}

/// Starts the set, runs it to the plant's end, stops the rest; returns whether something
/// failed.
fn supervise(
    sup: &mut Supervisor,
    specs: &[crate::supervisor::Spec],
    opts: &Options,
) -> Result<bool> {
    let mut failed = false;
    let mut status_lines = Follower::from_end(&sup.log_path("monitor"));
    let mut plant_log = Follower::from_end(&sup.log_path("plant"));
    let forward = |f: &mut Follower| {
        for l in f.lines() {
            if l.starts_with("monitor: ") {
                eprintln!("{l}");
            }
        }
    };
    for spec in specs {
        check_signal()?;
        if spec.role == Some(Role::Plant) {
            std::thread::sleep(SETTLE_BEFORE_PLANT);
            check_signal()?;
        }
        sup.start(spec.clone())?;
        if spec.role != Some(Role::Plant) {
            let (ready, _) = sup.wait_ready(&spec.name, READY_TIMEOUT)?;
            if let Ready::TimedOut = ready {
                eprintln!(
                    "launch: warning: no live {} node within {READY_TIMEOUT:?}; starting the rest",
                    spec.name
                );
            }
        }
        forward(&mut status_lines);
    }

    // The faults, once the plant has announced its tick 0.
    let mut due: Vec<Due> = Vec::new();
    let mut tick0_seen = opts.faults.is_empty();
    let plant = Role::Plant.name();
    loop {
        check_signal()?;
        for event in sup.poll()? {
            if let Event::Ended { name, status } = &event {
                if name == plant && *status != 0 {
                    eprintln!(
                        "launch: plant exited with {status} (see {})",
                        sup.log_path(plant).display()
                    );
                    failed = true;
                }
            }
        }
        forward(&mut status_lines);
        if !sup.running(plant) {
            break;
        }
        if !tick0_seen {
            for line in plant_log.lines() {
                if let Some((period_s, t0_ns)) = tick0_announcement(&line) {
                    tick0_seen = true;
                    due = schedule(&opts.faults, period_s, t0_ns);
                    break;
                }
            }
        }
        let now = Instant::now();
        let mut i = 0;
        while i < due.len() {
            if due[i].at <= now {
                let d = due.remove(i);
                if let Some(next) = inject(sup, d)? {
                    due.push(next);
                }
            } else {
                i += 1;
            }
        }
        let next = due.iter().map(|d| d.at).min();
        let sleep = next.map_or(POLL, |t| {
            t.saturating_duration_since(Instant::now()).min(POLL)
        });
        std::thread::sleep(sleep);
    }
    // The plant is done: pending faults are void, but a frozen process must not stay frozen.
    for d in due {
        if let Some(pid) = d.resume {
            // SAFETY: kill(2) with SIGCONT on a process this run froze; no memory involved.
            unsafe {
                libc::kill(pid, libc::SIGCONT);
            }
        }
    }

    // The monitor ends by itself after the last tick; a plant that failed (and was not
    // restarted) sends no last tick, so the monitor is then stopped after a short grace
    // (it writes its outputs on SIGTERM too).
    let monitor = Role::Monitor.name();
    let grace = if failed {
        MONITOR_GRACE_FAILED
    } else {
        MONITOR_GRACE
    };
    let ended = sup.wait_ended(monitor, grace, |_, _| {
        forward(&mut status_lines);
        Ok(())
    })?;
    let status = match ended {
        Some(e) => e.shell_status(),
        None => sup
            .terminate(monitor, Duration::from_secs(30))?
            .shell_status(),
    };
    forward(&mut status_lines);
    if status != 0 {
        eprintln!(
            "launch: monitor exited with {status} (see {})",
            sup.log_path(monitor).display()
        );
        failed = true;
    }

    for spec in specs {
        let name = spec.name.as_str();
        if name == plant || name == monitor {
            continue;
        }
        check_signal()?;
        let status = if sup.pid(name).is_some() {
            sup.terminate(name, STOP_GRACE)?.shell_status()
        } else {
            let _ = sup.poll()?;
            let status = sup
                .terminate(name, STOP_GRACE)
                .map_or(0, |e| e.shell_status());
            eprintln!("launch: {name} had exited early (status {status})");
            failed = true;
            status
        };
        if status != 0 {
            eprintln!(
                "launch: {name} exited with {status} (see {})",
                sup.log_path(name).display()
            );
            failed = true;
        }
    }
    sup.stop_all(STOP_GRACE)?;
    let log = std::fs::read_to_string(sup.log_path(monitor)).unwrap_or_default();
    print!("{}", last_summary(&log));
    Ok(failed)
}

/// Places each fault on the wall clock: tick 0 (CLOCK_REALTIME `t0_ns`) plus its offset.
fn schedule(faults: &[Fault], period_s: f64, t0_ns: u64) -> Vec<Due> {
    let now_wall = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64);
    let now = Instant::now();
    faults
        .iter()
        .map(|&fault| {
            let target = t0_ns.saturating_add(fault.when.offset_ns(period_s));
            Due {
                at: now + Duration::from_nanos(target.saturating_sub(now_wall)),
                fault,
                resume: None,
            }
        })
        .collect()
}

/// Carries out one step of a fault; returns the freeze's resumption.
fn inject(sup: &mut Supervisor, d: Due) -> Result<Option<Due>> {
    let name = d.fault.process();
    if let Some(pid) = d.resume {
        // SAFETY: kill(2) with SIGCONT on the pid this fault froze; no memory involved.
        unsafe {
            libc::kill(pid, libc::SIGCONT);
        }
        return Ok(None);
    }
    let stamp = crate::supervisor::wall_stamp();
    let pid = match d.fault.action {
        Action::Kill => sup.signal(name, libc::SIGKILL),
        Action::Freeze { .. } => sup.signal(name, libc::SIGSTOP),
        Action::Restart => sup.request_restart(name)?,
        Action::Corrupt => sup.signal(name, libc::SIGUSR1),
    };
    let Some(pid) = pid else {
        eprintln!("launch: fault {} skipped: {name} is not running", d.fault);
        return Ok(None);
    };
    sup.log_fault(&format!(
        "{stamp} {} {name} pid={pid}",
        d.fault.action.name()
    ))?;
    eprintln!("launch: fault {} (pid {pid})", d.fault);
    Ok(match d.fault.action {
        Action::Freeze { duration_s } => Some(Due {
            at: Instant::now() + Duration::from_secs_f64(duration_s),
            fault: d.fault,
            resume: Some(pid),
        }),
        _ => None,
    })
}

/// Removes the run's shared memory and judges the run by its summary: 1 on a failure, a
/// missing summary or a bound violated.
fn judge(sup: &mut Supervisor, out: &Path, mut failed: bool) -> Result<u8> {
    sup.finish()?;
    let path = out.join("summary.json");
    let Ok(text) = std::fs::read_to_string(&path) else {
        eprintln!("launch: no summary.json was written");
        return Ok(1);
    };
    let summary: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{} is not JSON", path.display()))?;
    let count = |key: &str| {
        summary
            .get(key)
            .and_then(serde_json::Value::as_u64)
            .unwrap_or(0)
    };
    let applied = count("applied_torque_violations");
    if applied != 0 {
        eprintln!(
            "launch: the plant applied a torque beyond the actuator limit on {applied} ticks"
        );
        failed = true;
    }
    // Law (17) is unbounded by design (the plant clips it); a bounded law never exceeds Γ̄.
    let commanded = count("torque_bound_violations");
    if summary.get("law").and_then(serde_json::Value::as_str) == Some("adrc") && commanded != 0 {
        eprintln!("launch: law (16) commanded a torque beyond Γ̄ on {commanded} ticks");
        failed = true;
    }
    eprintln!("launch: outputs in {}", out.display());
    Ok(u8::from(failed))
}

/// A realtime run with a standby whose loop processes poll (`spin`, `yield`): more pollers than
/// CPUs miss deadlines by the hundred and make the replicas fail over back and forth
/// (docs/faults.md, Hot standby). Not an error: the run is valid, only not at its best.
fn standby_overload_warning(config: &Config, set: &ProcessSet) -> Option<String> {
    use adrc_common::config::WaitStrategy;
    if config.runtime.mode != Mode::Realtime || !set.has_standby() {
        return None;
    }
    let rt = &config.runtime;
    let polls = |p: &adrc_common::config::ProcessConfig| {
        matches!(p.wait, WaitStrategy::Spin | WaitStrategy::Yield)
    };
    let pollers = set
        .process
        .iter()
        .filter(|e| match e.role {
            Role::Plant => polls(&rt.plant),
            Role::Controller => polls(&rt.controller),
            Role::Observer => polls(&rt.observer),
            Role::Monitor => false,
        })
        .count();
    let cpus = std::thread::available_parallelism().map_or(1, usize::from);
    (pollers > cpus).then(|| {
        format!(
            "{pollers} processes of this standby run poll for their input on {cpus} CPU(s); \
             they will miss deadlines and fail over back and forth. For realtime with a \
             standby use --config config/standby.toml (every loop process `scheduled`, \
             under SCHED_FIFO)"
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fault::When;

    #[test]
    fn faults_are_placed_on_tick_0_not_on_now() {
        let now_wall = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .unwrap()
            .as_nanos() as u64;
        // Tick 0 was 0.5 s ago: a fault at 2 s is due in 1.5 s, one at k100 (0.1 s) at once.
        let t0 = now_wall - 500_000_000;
        let faults: Vec<Fault> = ["kill:controller@2", "kill:observer@k100"]
            .iter()
            .map(|s| s.parse().unwrap())
            .collect();
        let start = Instant::now();
        let due = schedule(&faults, 0.001, t0);
        let in_s = |d: &Due| d.at.saturating_duration_since(start).as_secs_f64();
        assert!((in_s(&due[0]) - 1.5).abs() < 0.05, "{}", in_s(&due[0]));
        assert!(in_s(&due[1]) < 0.01, "{}", in_s(&due[1]));
        assert_eq!(due[1].fault.when, When::Ticks(100));
    }

    #[test]
    fn fresh_run_directories_never_collide() {
        let dir = std::env::temp_dir().join(format!("adrc-launch-runs-{}", std::process::id()));
        let a = fresh_run_dir(&dir, Mode::Lockstep);
        std::fs::create_dir_all(&a).unwrap();
        let b = fresh_run_dir(&dir, Mode::Lockstep);
        assert_ne!(a, b);
        assert!(a.to_string_lossy().ends_with("-lockstep"));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    fn set_with_standby() -> ProcessSet {
        ProcessSet::default()
            .with_standby(&[Role::Controller, Role::Observer])
            .unwrap()
    }

    #[test]
    fn polling_standby_runs_in_realtime_are_warned_about() {
        let config = Config::default();
        let cpus = std::thread::available_parallelism().map_or(1, usize::from);
        // Five pollers (plant, two controllers, two observers) by default.
        assert_eq!(
            standby_overload_warning(&config, &set_with_standby()).is_some(),
            5 > cpus
        );
        // Without a standby, in lockstep, or with every loop process scheduled: no warning.
        assert!(standby_overload_warning(&config, &ProcessSet::default()).is_none());
        let mut lockstep = config.clone();
        lockstep.runtime.mode = Mode::Lockstep;
        assert!(standby_overload_warning(&lockstep, &set_with_standby()).is_none());
        let shipped = Config::load(
            &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/standby.toml"),
        )
        .expect("config/standby.toml loads");
        for p in [
            &shipped.runtime.plant,
            &shipped.runtime.controller,
            &shipped.runtime.observer,
        ] {
            assert_eq!(p.wait, adrc_common::config::WaitStrategy::Scheduled);
            assert!(p.lock_memory && p.fifo_priority.is_some() && p.core.is_some());
        }
        assert!(standby_overload_warning(&shipped, &set_with_standby()).is_none());
    }
}
