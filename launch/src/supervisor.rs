//! Starts, watches, restarts, signals and stops the processes of one run.
//!
//! The [`Supervisor`] is the one owner of a run's processes: the launcher, the benchmark and the
//! system tests start the process set through it. Each process writes its output to
//! `logs/<name>.log` and its current pid to `pids/<name>.pid` in the run directory; a process
//! that fails is restarted as its [`RestartPolicy`] says, and `faults.log` gets one line per
//! restart and per injected fault. Dropping the supervisor SIGKILLs what still runs and removes
//! the run's iceoryx2 resources, so no path out, a panic included, leaves anything behind.

use std::fs::{File, OpenOptions};
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use adrc_ipc::service::{cleanup_run, liveness};
use anyhow::{bail, Context as _, Result};

use crate::child::{Child, Exit};
use crate::set::{Restart, RestartPolicy, Role};
use crate::signals::{interrupted, Interrupted};

/// How often the supervisor's waits poll: rare enough not to disturb the loop.
pub const POLL: Duration = Duration::from_millis(10);

/// How to start one process.
#[derive(Debug, Clone)]
pub struct Spec {
    /// Its name in `logs/`, `pids/`, `faults.log` and messages.
    pub name: String,
    /// The iceoryx2 node it brings up, if any (what [`Supervisor::wait_ready`] waits for).
    pub role: Option<Role>,
    /// Which replica of the role it is (its node is the role's name, `-b` added for B).
    pub replica: adrc_common::replica::Replica,
    /// The program.
    pub program: PathBuf,
    /// Its arguments.
    pub args: Vec<String>,
    /// What happens when it fails.
    pub policy: RestartPolicy,
}

/// Something the supervisor did or saw, for the caller to report or judge.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Event {
    /// `name` ended and stays down: its final status.
    Ended {
        /// The process.
        name: String,
        /// Its status as a shell reports it (128 + signal for a signal).
        status: i32,
    },
    /// `name` failed and will be started again.
    RestartScheduled {
        /// The process.
        name: String,
        /// How it ended.
        status: i32,
        /// The how-manieth restart after a failure this is.
        restart: u32,
    },
    /// `name` was started again (pid in its pid file).
    Restarted {
        /// The process.
        name: String,
    },
}

/// Whether a process came up.
#[derive(Debug, Clone, Copy)]
pub enum Ready {
    /// Its node is alive.
    Up,
    /// It ended before its node was up (its [`Event::Ended`] or restart follows from
    /// [`Supervisor::poll`]).
    Exited,
    /// Neither within the timeout.
    TimedOut,
}

#[derive(Debug)]
struct Supervised {
    spec: Spec,
    child: Child,
    /// Restarts after failures so far.
    failures: u32,
    /// A restart is due then.
    restart_at: Option<Instant>,
    /// The next exit is an injected restart: start again at once, whatever the policy.
    restart_requested: bool,
    /// Its last exit, once it stays down.
    ended: Option<Exit>,
    /// CPU time and context switches of its earlier incarnations (restarts), for [`Exit`].
    earlier: Option<Exit>,
}

/// The processes of one run.
#[derive(Debug)]
pub struct Supervisor {
    prefix: String,
    dir: PathBuf,
    procs: Vec<Supervised>,
    append_logs: bool,
    stopping: bool,
    cleaned: bool,
    /// Print each restart on stderr (`launch: …`), as the launcher does.
    pub announce: bool,
}

/// Wall-clock time as `seconds.nanoseconds`, the stamp of a `faults.log` line.
#[must_use]
pub fn wall_stamp() -> String {
    let d = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap_or_default();
    format!("{}.{:09}", d.as_secs(), d.subsec_nanos())
}

impl Supervisor {
    /// A supervisor of the run `prefix` whose directory is `dir` (`logs/` and `pids/` are
    /// created in it). With `append_logs`, a log continues across runs and restarts (the
    /// launcher's choice); otherwise each start truncates it.
    pub fn new(prefix: &str, dir: &Path, append_logs: bool) -> Result<Supervisor> {
        for sub in ["logs", "pids"] {
            std::fs::create_dir_all(dir.join(sub))
                .with_context(|| format!("cannot create {}", dir.join(sub).display()))?;
        }
        Ok(Supervisor {
            prefix: prefix.to_string(),
            dir: dir.to_path_buf(),
            procs: Vec::new(),
            append_logs,
            stopping: false,
            cleaned: false,
            announce: false,
        })
    }

    /// The run's prefix.
    #[must_use]
    pub fn prefix(&self) -> &str {
        &self.prefix
    }

    /// `logs/<name>.log`.
    #[must_use]
    pub fn log_path(&self, name: &str) -> PathBuf {
        self.dir.join("logs").join(format!("{name}.log"))
    }

    fn spawn(&self, spec: &Spec, fresh: bool) -> Result<Child> {
        let log = self.log_path(&spec.name);
        let child = if self.append_logs || !fresh {
            Child::spawn_appending(&spec.name, &spec.program, &spec.args, &log)?
        } else {
            Child::spawn(&spec.name, &spec.program, &spec.args, &log)?
        };
        let pid_file = self.dir.join("pids").join(format!("{}.pid", spec.name));
        std::fs::write(&pid_file, format!("{}\n", child.pid()))
            .with_context(|| format!("cannot write {}", pid_file.display()))?;
        Ok(child)
    }

    /// Starts a process.
    pub fn start(&mut self, spec: Spec) -> Result<()> {
        if self.procs.iter().any(|p| p.spec.name == spec.name) {
            bail!("process {} started twice", spec.name);
        }
        let child = self.spawn(&spec, true)?;
        self.procs.push(Supervised {
            spec,
            child,
            failures: 0,
            restart_at: None,
            restart_requested: false,
            ended: None,
            earlier: None,
        });
        Ok(())
    }

    fn index(&self, name: &str) -> Result<usize> {
        self.procs
            .iter()
            .position(|p| p.spec.name == name)
            .with_context(|| format!("no process {name} in this run"))
    }

    /// Waits until `name`'s iceoryx2 node is alive, it exits, or `timeout` passes. Polls
    /// the others meanwhile ([`Supervisor::poll`]; their events are returned with the answer).
    pub fn wait_ready(&mut self, name: &str, timeout: Duration) -> Result<(Ready, Vec<Event>)> {
        let i = self.index(name)?;
        let Some(role) = self.procs[i].spec.role else {
            return Ok((Ready::Up, Vec::new()));
        };
        let deadline = Instant::now() + timeout;
        let mut events = Vec::new();
        loop {
            let l = liveness(&self.prefix)?;
            let up = l.is_alive(role.ipc(), self.procs[i].spec.replica);
            if up {
                return Ok((Ready::Up, events));
            }
            if self.procs[i].child.try_wait()?.is_some() {
                events.extend(self.poll()?);
                return Ok((Ready::Exited, events));
            }
            events.extend(self.poll()?);
            if interrupted() {
                return Err(Interrupted.into());
            }
            if Instant::now() > deadline {
                return Ok((Ready::TimedOut, events));
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    /// Reaps what has exited and applies the restart policies; returns what happened.
    pub fn poll(&mut self) -> Result<Vec<Event>> {
        let mut events = Vec::new();
        let now = Instant::now();
        for i in 0..self.procs.len() {
            if self.procs[i].ended.is_some() {
                continue;
            }
            if let Some(at) = self.procs[i].restart_at {
                if self.stopping {
                    let status = self.procs[i].child.exit().map_or(0, |e| e.shell_status());
                    self.end(i, &mut events, status);
                } else if now >= at {
                    self.procs[i].restart_at = None;
                    self.restart(i, &mut events)?;
                }
                continue;
            }
            let Some(exit) = self.procs[i].child.try_wait()? else {
                continue;
            };
            let status = exit.shell_status();
            let p = &mut self.procs[i];
            if self.stopping {
                self.end(i, &mut events, status);
            } else if p.restart_requested {
                p.restart_requested = false;
                if self.announce {
                    eprintln!("launch: restarting {} (fault injection)", p.spec.name);
                }
                self.restart(i, &mut events)?;
            } else if exit.success()
                || p.spec.policy.restart == Restart::Never
                || p.failures >= p.spec.policy.max_restarts
            {
                self.end(i, &mut events, status);
            } else {
                p.failures += 1;
                let delay = Duration::from_secs_f64(p.spec.policy.restart_delay_s);
                p.restart_at = Some(now + delay);
                let name = p.spec.name.clone();
                let (n, max) = (p.failures, p.spec.policy.max_restarts);
                if self.announce {
                    eprintln!(
                        "launch: {name} exited with status {status}; restart {n} of {max} in {}s",
                        p.spec.policy.restart_delay_s
                    );
                }
                self.log_fault(&format!("{} restart {name} status={status}", wall_stamp()))?;
                events.push(Event::RestartScheduled {
                    name,
                    status,
                    restart: n,
                });
            }
        }
        Ok(events)
    }

    fn end(&mut self, i: usize, events: &mut Vec<Event>, status: i32) {
        let total = self.total_exit(i);
        let p = &mut self.procs[i];
        p.restart_at = None;
        p.ended = Some(total);
        events.push(Event::Ended {
            name: self.procs[i].spec.name.clone(),
            status,
        });
    }

    /// Its exit with the CPU time and context switches of every incarnation.
    fn total_exit(&self, i: usize) -> Exit {
        let p = &self.procs[i];
        let last = p.child.exit().expect("reaped");
        match p.earlier {
            Some(e) => Exit {
                status: last.status,
                wall: e.wall + last.wall,
                cpu: e.cpu + last.cpu,
                context_switches: e.context_switches + last.context_switches,
            },
            None => last,
        }
    }

    fn restart(&mut self, i: usize, events: &mut Vec<Event>) -> Result<()> {
        let earlier = self.total_exit(i);
        let child = self.spawn(&self.procs[i].spec, false)?;
        let p = &mut self.procs[i];
        p.earlier = Some(earlier);
        p.child = child;
        events.push(Event::Restarted {
            name: p.spec.name.clone(),
        });
        Ok(())
    }

    /// Appends `line` to `faults.log`.
    pub fn log_fault(&self, line: &str) -> Result<()> {
        let path = self.dir.join("faults.log");
        let mut f: File = OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)
            .with_context(|| format!("cannot open {}", path.display()))?;
        writeln!(f, "{line}").with_context(|| format!("cannot write {}", path.display()))
    }

    /// The current pid of `name`, while it runs.
    #[must_use]
    pub fn pid(&self, name: &str) -> Option<libc::pid_t> {
        let p = self.procs.iter().find(|p| p.spec.name == name)?;
        (p.child.exit().is_none()).then(|| p.child.pid())
    }

    /// Sends `signal` to `name` if it runs; returns the pid signalled.
    pub fn signal(&self, name: &str, signal: libc::c_int) -> Option<libc::pid_t> {
        let p = self.procs.iter().find(|p| p.spec.name == name)?;
        (p.child.exit().is_none()).then(|| {
            p.child.signal(signal);
            p.child.pid()
        })
    }

    /// SIGTERMs `name` and starts it again at once when it has exited, whatever its policy
    /// (an injected restart; not counted against its maximum). Returns the pid signalled.
    pub fn request_restart(&mut self, name: &str) -> Result<Option<libc::pid_t>> {
        let i = self.index(name)?;
        let pid = self.signal(name, libc::SIGTERM);
        if pid.is_some() {
            self.procs[i].restart_requested = true;
        }
        Ok(pid)
    }

    /// Runs: started and not ended (a restart pending counts as running).
    #[must_use]
    pub fn running(&self, name: &str) -> bool {
        self.procs
            .iter()
            .any(|p| p.spec.name == name && p.ended.is_none())
    }

    /// How `name` ended, once it stays down.
    #[must_use]
    pub fn ended(&self, name: &str) -> Option<Exit> {
        self.procs
            .iter()
            .find(|p| p.spec.name == name)
            .and_then(|p| p.ended)
    }

    /// Waits until `name` stays down (restarts included) or `timeout` passes, polling every
    /// process and passing their events to `watch` (which may fail the wait). `None` on the
    /// timeout; [`Interrupted`] on SIGINT/SIGTERM/SIGHUP.
    pub fn wait_ended(
        &mut self,
        name: &str,
        timeout: Duration,
        mut watch: impl FnMut(&mut Supervisor, &[Event]) -> Result<()>,
    ) -> Result<Option<Exit>> {
        let deadline = Instant::now() + timeout;
        loop {
            let events = self.poll()?;
            watch(self, &events)?;
            if let Some(e) = self.ended(name) {
                return Ok(Some(e));
            }
            if interrupted() {
                return Err(Interrupted.into());
            }
            if Instant::now() >= deadline {
                return Ok(None);
            }
            std::thread::sleep(POLL);
        }
    }

    /// SIGTERMs `name` (a clean shutdown, no restart) and waits up to `grace`, then SIGKILLs
    /// it. Returns how it ended.
    pub fn terminate(&mut self, name: &str, grace: Duration) -> Result<Exit> {
        let i = self.index(name)?;
        if let Some(e) = self.procs[i].ended {
            return Ok(e);
        }
        let p = &mut self.procs[i];
        p.restart_at = None;
        p.restart_requested = false;
        p.spec.policy.restart = Restart::Never;
        if p.child.exit().is_none() {
            crate::child::wake_stopped(&[p.child.pid()]);
        }
        p.child.signal(libc::SIGTERM);
        let deadline = Instant::now() + grace;
        while Instant::now() < deadline {
            if self.procs[i].child.try_wait()?.is_some() {
                break;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        if self.procs[i].child.exit().is_none() {
            self.procs[i].child.kill()?;
        }
        let status = self.procs[i].child.exit().map_or(0, |e| e.shell_status());
        let mut events = Vec::new();
        self.end(i, &mut events, status);
        Ok(self.procs[i].ended.expect("just ended"))
    }

    /// Stops everything: no more restarts; SIGCONT to the frozen ones (see
    /// [`crate::child::wake_stopped`]), SIGTERM to every process, SIGKILL to what is left after
    /// `grace`; reaps all.
    pub fn stop_all(&mut self, grace: Duration) -> Result<()> {
        self.stopping = true;
        crate::child::wake_stopped(&self.pids());
        for p in &self.procs {
            p.child.signal(libc::SIGTERM);
        }
        let deadline = Instant::now() + grace;
        loop {
            let _ = self.poll()?;
            if self.procs.iter().all(|p| p.ended.is_some()) || Instant::now() >= deadline {
                break;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        for p in &mut self.procs {
            if p.child.exit().is_none() {
                p.child.kill()?;
            }
        }
        let _ = self.poll()?;
        Ok(())
    }

    /// Starts every process's measurement window now (see [`Child::mark`]).
    pub fn mark_all(&mut self) {
        for p in &mut self.procs {
            p.child.mark();
        }
    }

    /// The pids of the running processes.
    #[must_use]
    pub fn pids(&self) -> Vec<libc::pid_t> {
        self.procs
            .iter()
            .filter(|p| p.child.exit().is_none())
            .map(|p| p.child.pid())
            .collect()
    }

    /// How every ended process ended (all incarnations summed), by name.
    #[must_use]
    pub fn exits(&self) -> std::collections::BTreeMap<String, Exit> {
        self.procs
            .iter()
            .filter_map(|p| p.ended.map(|e| (p.spec.name.clone(), e)))
            .collect()
    }

    /// The last `n` lines of `name`'s log.
    #[must_use]
    pub fn log_tail(&self, name: &str, n: usize) -> String {
        let text = std::fs::read_to_string(self.log_path(name)).unwrap_or_default();
        let lines: Vec<&str> = text.lines().collect();
        lines[lines.len().saturating_sub(n)..].join("\n")
    }

    /// SIGKILLs what is left and removes the prefix's iceoryx2 resources.
    pub fn finish(&mut self) -> Result<()> {
        self.stopping = true;
        for p in &mut self.procs {
            if p.child.exit().is_none() {
                p.child.kill()?;
            }
        }
        let _ = self.poll()?;
        self.cleaned = true;
        cleanup_run(&self.prefix)
            .map(|_| ())
            .with_context(|| format!("removing the shared memory of prefix {}", self.prefix))
    }
}

impl Drop for Supervisor {
    fn drop(&mut self) {
        if !self.cleaned {
            for p in &mut self.procs {
                let _ = p.child.kill();
            }
            if let Err(e) = cleanup_run(&self.prefix) {
                eprintln!("warning: cleaning prefix {}: {e}", self.prefix);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("adrc-sup-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    fn sh(name: &str, script: &str, policy: RestartPolicy) -> Spec {
        Spec {
            name: name.to_string(),
            role: None,
            replica: adrc_common::replica::Replica::A,
            program: "/bin/sh".into(),
            args: vec!["-c".into(), script.into()],
            policy,
        }
    }

    fn on_failure(max_restarts: u32) -> RestartPolicy {
        RestartPolicy {
            restart: Restart::OnFailure,
            max_restarts,
            restart_delay_s: 0.0,
        }
    }

    #[test]
    fn a_failing_process_is_restarted_up_to_its_maximum_and_logged() {
        let d = dir("max");
        let mut sup = Supervisor::new("t-sup-max", &d, true).unwrap();
        sup.start(sh("crashy", "echo run; exit 3", on_failure(2)))
            .unwrap();
        let mut events = Vec::new();
        let e = sup
            .wait_ended("crashy", Duration::from_secs(20), |_, ev| {
                events.extend_from_slice(ev);
                Ok(())
            })
            .unwrap()
            .expect("it ends");
        assert_eq!(e.shell_status(), 3);
        let restarts = events
            .iter()
            .filter(|e| matches!(e, Event::Restarted { .. }))
            .count();
        assert_eq!(restarts, 2, "{events:?}");
        let log = std::fs::read_to_string(d.join("faults.log")).unwrap();
        assert_eq!(log.lines().count(), 2, "{log}");
        assert!(
            log.lines().all(|l| l.ends_with(" restart crashy status=3")),
            "{log}"
        );
        // The log continues across restarts: three runs, three lines.
        assert_eq!(sup.log_tail("crashy", 10), "run\nrun\nrun");
        drop(sup);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn never_means_one_run_and_success_is_never_restarted() {
        let d = dir("never");
        let mut sup = Supervisor::new("t-sup-never", &d, false).unwrap();
        sup.start(sh("fails", "exit 4", RestartPolicy::default()))
            .unwrap();
        sup.start(sh("ok", "exit 0", on_failure(5))).unwrap();
        for (name, status) in [("fails", 4), ("ok", 0)] {
            let e = sup
                .wait_ended(name, Duration::from_secs(20), |_, _| Ok(()))
                .unwrap()
                .expect("it ends");
            assert_eq!(e.shell_status(), status, "{name}");
        }
        assert!(!d.join("faults.log").exists());
        drop(sup);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn an_injected_restart_restarts_whatever_the_policy() {
        let d = dir("inject");
        let mut sup = Supervisor::new("t-sup-inject", &d, true).unwrap();
        sup.start(sh(
            "svc",
            "echo up; exec sleep 30",
            RestartPolicy::default(),
        ))
        .unwrap();
        let first = sup.pid("svc").unwrap();
        std::thread::sleep(Duration::from_millis(100));
        assert_eq!(sup.request_restart("svc").unwrap(), Some(first));
        let deadline = Instant::now() + Duration::from_secs(20);
        let mut restarted = false;
        while !restarted && Instant::now() < deadline {
            restarted = sup
                .poll()
                .unwrap()
                .iter()
                .any(|e| matches!(e, Event::Restarted { .. }));
            std::thread::sleep(Duration::from_millis(5));
        }
        assert!(restarted);
        let second = sup.pid("svc").unwrap();
        assert_ne!(first, second);
        let pid_file = std::fs::read_to_string(d.join("pids/svc.pid")).unwrap();
        assert_eq!(pid_file.trim(), second.to_string(), "the pid file follows");
        let e = sup.terminate("svc", Duration::from_secs(5)).unwrap();
        assert_eq!(e.shell_status(), 128 + libc::SIGTERM);
        drop(sup);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn stop_all_wakes_a_frozen_process_and_ends_it_with_sigterm() {
        let d = dir("frozen");
        let mut sup = Supervisor::new("t-sup-frozen", &d, false).unwrap();
        sup.start(sh("frozen", "exec sleep 30", on_failure(5)))
            .unwrap();
        std::thread::sleep(Duration::from_millis(100));
        sup.signal("frozen", libc::SIGSTOP).unwrap();
        std::thread::sleep(Duration::from_millis(100));
        sup.stop_all(Duration::from_secs(10)).unwrap();
        let e = sup.ended("frozen").expect("stopped");
        // SIGTERM, not the SIGKILL after the grace; and no restart although on-failure.
        assert_eq!(e.shell_status(), 128 + libc::SIGTERM);
        assert!(!d.join("faults.log").exists());
        drop(sup);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn children_get_sigterm_when_the_thread_that_started_them_dies() {
        // PR_SET_PDEATHSIG follows the parent thread: this is what takes a launcher's process
        // set down with it when it is SIGKILLed.
        let d = dir("pdeath");
        std::fs::create_dir_all(&d).unwrap();
        let log = d.join("x.log");
        let child = std::thread::spawn(move || {
            Child::spawn("orphan", Path::new("/bin/sleep"), &["30".to_string()], &log).unwrap()
        })
        .join()
        .unwrap();
        let mut child = child;
        let e = child
            .wait_timeout(Duration::from_secs(20), || Ok(()))
            .unwrap()
            .expect("it ends when its parent thread does");
        assert_eq!(e.shell_status(), 128 + libc::SIGTERM);
        std::fs::remove_dir_all(&d).unwrap();
    }
}
