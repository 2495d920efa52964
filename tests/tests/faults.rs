//! Fault injection with the real binaries (what each failure must do): `scripts/launch.sh`
//! runs the four processes in realtime under `--restart on-failure --restart-delay 0.1` and
//! injects, at a random time T ∈ [1.5, 3.0) s after the plant's tick 0 (≈ tick 1000·T; the test
//! places the fault on the plant's ticks exactly from the launcher's `faults.log` and the State
//! time stamps),
//! * a SIGKILL of each process (plant, controller, observer, monitor), which the launcher
//!   restarts;
//! * a SIGSTOP of each for 300 ms, then SIGCONT;
//! * a SIGKILL of the controller and the observer at once.
//!
//! T comes from a seeded xorshift generator: the suite seed is printed by every test and is
//! taken from `ADRC_FAULT_SEED` when set (decimal or 0x-hex), so a failing draw can be
//! repeated; each test derives its own T from the seed and its name.
//!
//! Every test asserts, from `summary.json`, `ticks.csv`, `timing.csv`, `faults.log` and the
//! run's noise record (what the machine withheld from each process, sampled from `/proc`
//! while the run ran: [`support::noise`]):
//! * **bounds**: the launcher exited 0 (it exits 1 on any commanded or applied torque beyond Γ̄
//!   of law (16), or a failed process); `torque_bound_violations == 0`,
//!   `applied_torque_violations == 0`, and every commanded torque in `ticks.csv` is within Γ̄;
//! * **the plant kept ticking**: `ticks.csv` is well formed and holds every tick 0..=N in
//!   order — except that a killed monitor loses the rows of its down time (one gap), and a
//!   killed plant starts a new run of the horizon at tick 0 (two runs, the second complete);
//! * **exactly the injected restarts**: `faults.log` records a restart of each killed role, once,
//!   and of no other; `summary.json`'s `faults.<role>.restarts` and `plant_restarts` equal the
//!   injected kills per role (a crash loop, or a process that dies again, fails);
//! * **recovery**: the rows the fault disturbed (no torque, or flagged deadline-missed, held,
//!   failsafe or degraded) form one episode starting at the fault's tick, no longer than
//!   [`FAULT_EPISODE_MAX_TICKS`](bounds::FAULT_EPISODE_MAX_TICKS); from its end (fresh, warm torque again: the "fresh tick")
//!   |q̃_v| returns below 1e-2 within [`RECOVERY_BOUND_TICKS`](bounds::RECOVERY_BOUND_TICKS) and stays below it until the end;
//! * **no excuse without evidence** ([`judge`]): every other disturbance of the loop — a
//!   cluster of bad rows nobody injected — must be the machine's: for every stall in it longer
//!   than a blip, the noise record shows the machine withholding the CPU from the stalled
//!   process for most of the stall. Only such a stall may take |q̃_v| above 1e-2 again after the
//!   recovery, by at most [`judge::EXCUSED_PEAK_MAX`], and only briefly. Blips (one or two late
//!   samples) are counted and bounded. A monitor fault must not disturb the loop at all: no
//!   cluster, no schedule slip and no late plant wake-up around it that the machine does not
//!   explain;
//! * **the monitor recorded the loss and the recovery**: `summary.json`'s `faults` section
//!   (required) holds an episode of the faulted role with the loss and recovery ticks matching
//!   the data, and no episode that the data does not show;
//! * afterwards nothing of the run's prefix is left in `/dev/shm` (`Run::finish`).
//!
//! The scenario is the paper's with its disturbance pulses at half amplitude (3.5e-3 N·m): at
//! full amplitude the 2.5 s and 5.0 s pulses alone take the nominal |q̃_v| to 9.3e-3 and 9.2e-3,
//! within 8 % of the 1e-2 threshold, and a single late estimate during a pulse would fail a
//! recovery check for a reason that has nothing to do with the fault. At half amplitude the
//! nominal peaks are about 4.6e-3.
//!
//! Each test prints a `measured:` line (fault tick, disturbed ticks, recovery ticks, misses,
//! failsafe and degraded ticks, the monitor's episodes, the verdict on every other cluster) for
//! the report.
//!
//! The suite is split into modules by responsibility, so that a case, a bound or a reader can
//! be found and changed without reading the rest: [`plan`] (what is injected, when), [`bounds`]
//! (what the fault may do), [`launch`] (running the launcher and what it must log), [`outputs`]
//! (reading the run), [`judge`] (the machine's evidence), [`checks`], [`record`] and [`report`]
//! (the checks and the wording of one run), [`matrix`] (the one test every fault kind runs),
//! and the cases: [`kill`], [`freeze`], [`supervision`].

#[path = "faults/bounds.rs"]
mod bounds;
#[path = "faults/checks.rs"]
mod checks;
#[path = "faults/freeze.rs"]
mod freeze;
#[path = "faults/judge.rs"]
mod judge;
#[path = "faults/kill.rs"]
mod kill;
#[path = "faults/launch.rs"]
mod launch;
#[path = "faults/matrix.rs"]
mod matrix;
#[path = "faults/outputs.rs"]
mod outputs;
#[path = "faults/plan.rs"]
mod plan;
#[path = "faults/record.rs"]
mod record;
#[path = "faults/report.rs"]
mod report;
#[path = "faults/supervision.rs"]
mod supervision;
mod support;
