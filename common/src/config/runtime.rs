//! `[runtime]`: how the process set runs — the mode, the deadlines, and each process's waiting,
//! pinning, priority and memory locking (docs/configuration.md). Validated with the rest of
//! the configuration in [`super::Config::validate`].

use serde::{Deserialize, Serialize};

/// How the process set is driven (docs/design.md, Modes).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Mode {
    /// The plant is the clock: absolute-time ticks, deadlines, hold and failsafe.
    #[default]
    Realtime,
    /// Deterministic: every process waits for its inputs, no sleeping; bit-identical to `sim`.
    Lockstep,
}

/// How a process waits for its next input (docs/design.md, Waiting and pinning). Every wait is bounded by a timeout.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum WaitStrategy {
    /// Sleep on an iceoryx2 event with a timeout; the publisher notifies after each send.
    Block,
    /// Busy-poll. Only sensible with a core of its own.
    Spin,
    /// Poll, then `sched_yield`: cheap hand-off between processes sharing a core.
    #[default]
    Yield,
    /// Spin for `spin_budget_us`, then block.
    Hybrid,
    /// Realtime: sleep (`clock_nanosleep`, absolute time) until shortly before the input is
    /// due on the plant's schedule, then poll as `yield` does; the margin adapts to how late
    /// the wake-ups are (docs/design.md, Waiting and pinning). Lockstep: as `yield`.
    Scheduled,
}

impl WaitStrategy {
    /// True when the strategy sleeps on an event, so its publisher must notify.
    #[must_use]
    pub const fn needs_notification(self) -> bool {
        matches!(self, WaitStrategy::Block | WaitStrategy::Hybrid)
    }
}

/// Scheduling of one process.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ProcessConfig {
    /// How it waits for input.
    pub wait: WaitStrategy,
    /// Spin budget before blocking, with `wait = "hybrid"`, µs.
    pub spin_budget_us: u64,
    /// CPU to pin the process to (`core_affinity` index); none when absent.
    pub core: Option<usize>,
    /// CPU of the role's hot standby (replica b: controller and observer only), so that the two
    /// replicas need not share a CPU; `core` when absent.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub standby_core: Option<usize>,
    /// SCHED_FIFO priority 1–99; none when absent (needs CAP_SYS_NICE, warns if refused).
    pub fifo_priority: Option<i32>,
    /// `mlockall(MCL_CURRENT | MCL_FUTURE)` the process before it creates its ports, so that
    /// every page it will use is faulted in before the loop starts (warns if refused: no
    /// CAP_IPC_LOCK and a `ulimit -l` below the process's ~25 MB).
    pub lock_memory: bool,
}

impl ProcessConfig {
    fn with(wait: WaitStrategy, core: Option<usize>) -> ProcessConfig {
        ProcessConfig {
            wait,
            spin_budget_us: 20,
            core,
            standby_core: None,
            fifo_priority: None,
            lock_memory: false,
        }
    }

    /// The loop processes lock their memory: on this VM a page's first touch in the loop
    /// (iceoryx2's sample slots are first used one after the other over the first seconds)
    /// costs tens of µs, and locking faults every mapping in before tick 0 (docs/design.md,
    /// Waiting and pinning).
    fn locked(self) -> ProcessConfig {
        ProcessConfig {
            lock_memory: true,
            ..self
        }
    }
}

impl ProcessConfig {
    /// The scheduling of replica `replica` of the process: replica b runs on `standby_core`
    /// when one is set.
    #[must_use]
    pub fn for_replica(&self, replica: crate::replica::Replica) -> ProcessConfig {
        match (replica, self.standby_core) {
            (crate::replica::Replica::B, Some(core)) => ProcessConfig {
                core: Some(core),
                ..self.clone()
            },
            _ => self.clone(),
        }
    }
}

impl Default for ProcessConfig {
    fn default() -> Self {
        ProcessConfig::with(WaitStrategy::Yield, None)
    }
}

/// The multi-process runtime: mode, deadlines, waiting and pinning per process.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RuntimeConfig {
    /// `realtime` or `lockstep`.
    pub mode: Mode,
    /// Realtime: the plant waits for `Torque(k)` until deadline_fraction·h after publishing `State(k)`.
    pub deadline_fraction: f64,
    /// Realtime: missed ticks during which the last torque is held before failsafe (zero torque).
    pub hold_ticks: u64,
    /// Realtime: the plant sleeps until this long before a tick and spins the rest, µs.
    pub spin_margin_us: u64,
    /// Realtime: a plant more than this many periods behind its schedule (it was stopped or
    /// descheduled) starts the late tick now and keeps the period from there, rather than
    /// running every missed tick back to back; the tick is flagged `SCHEDULE_SLIPPED`.
    pub catch_up_ticks: u64,
    /// How long the plant waits at start for the other processes to connect, s.
    pub startup_timeout_s: f64,
    /// Depth of the monitor's queues, samples: in realtime the monitor may fall this far behind
    /// before it loses ticks (it counts them); in lockstep the plant never runs further ahead
    /// of the monitor than this, so nothing is lost. Every publisher also keeps this many of
    /// its last samples (iceoryx2 history) for a restarted monitor, which so loses no tick
    /// when it is back within this many ticks.
    pub monitor_buffer_ticks: u64,
    /// How often the monitor drains its queues in realtime, ms (in lockstep it drains in
    /// short chunks as fast as the loop runs). Default 5: each wake-up costs the monitor
    /// ~15 µs of CPU on this VM, and the queues hold far more than 5 ticks (measured at 1 kHz:
    /// 1.7 % of a CPU at 2 ms, 1.2 % at 5 ms).
    pub monitor_poll_ms: u64,
    /// Period of the monitor's live status line, s.
    pub status_interval_s: f64,
    /// The plant.
    pub plant: ProcessConfig,
    /// The controller.
    pub controller: ProcessConfig,
    /// The observer.
    pub observer: ProcessConfig,
    /// The monitor (its `wait` is ignored: it drains on a timer and never slows the loop).
    pub monitor: ProcessConfig,
}

impl Default for RuntimeConfig {
    fn default() -> Self {
        RuntimeConfig {
            mode: Mode::Realtime,
            deadline_fraction: 0.5,
            hold_ticks: 20,
            spin_margin_us: 100,
            catch_up_ticks: 10,
            startup_timeout_s: 10.0,
            monitor_buffer_ticks: 4096,
            monitor_poll_ms: 5,
            status_interval_s: 1.0,
            plant: ProcessConfig::with(WaitStrategy::Yield, Some(0)).locked(),
            controller: ProcessConfig::with(WaitStrategy::Yield, Some(0)).locked(),
            observer: ProcessConfig::with(WaitStrategy::Yield, Some(1)).locked(),
            // Off the critical path, and its memory grows with the run: not locked.
            monitor: ProcessConfig::with(WaitStrategy::Block, Some(1)),
        }
    }
}
