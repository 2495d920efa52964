//! The in-process simulation: the plant, the controller and the observer run in one process,
//! in the tick order of docs/design.md, Processes, with no IPC. It is the reference the multi-process lockstep
//! run must reproduce bit for bit, and the tool for parameter studies and the paper's figures.
//!
//! The tick order is written once, in [`tick`] ([`Loop`], [`step_tick`]), which the benchmark's
//! floor and its two-process loop run too. [`run_loop`] runs it over the scenario and hands
//! every sample to a sink in the order the monitor of the process set would receive them;
//! [`simulate`] joins them into the records and the summary, [`write_run_log`] appends them to a run log (`run.log`), from
//! which `adrc-log`'s export writes the run directory's files as it does for the monitor.
//! [`sweep`] runs named variations of a configuration (model error, sensor, actuators,
//! observer) with both laws and tabulates how robust the loop is (docs/robustness.md).
//!
//! ```
//! use adrc_common::config::{Config, Law};
//! let mut config = Config::default();
//! config.scenario.horizon_s = 0.01;
//! let run = adrc_sim::simulate(&config, Law::Adrc).unwrap();
//! assert_eq!(run.records.len(), 11); // ticks 0..=10
//! ```
#![deny(missing_docs)]

pub mod sweep;
pub mod tick;

use std::path::{Path, PathBuf};

use adrc_common::config::{Config, ConfigError, Law};
use adrc_common::sample::{Estimate, State, Torque};
use adrc_monitor::record::TickRecord;
use adrc_monitor::summary::{Summary, SummaryBuilder};
use adrc_runlog::{Kind, Record, RunLogError, RunLogWriter};

pub use tick::{step_tick, Loop, Part};

/// The outcome of an in-process run.
#[derive(Debug, Clone)]
pub struct SimRun {
    /// One record per tick, 0..=horizon_ticks.
    pub records: Vec<TickRecord>,
    /// The summary of the run.
    pub summary: Summary,
}

/// One sample of the in-process loop, as [`run_loop`] hands it over.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LoopSample {
    /// `State(k)`.
    State(State),
    /// `Torque(k)`.
    Torque(Torque),
    /// `Estimate(k+1)`, the observer's answer to `Torque(k)`.
    Estimate(Estimate),
    /// The end of tick k's samples: what a monitor draining once per tick would have in hand
    /// together (a drain mark of the run log).
    DrainEnd,
}

/// Runs the scenario of `config` with `law`, handing every sample to `sink` in the order the
/// monitor receives them: per tick k, `State(k)`, `Torque(k)`, then (unless k is the last
/// tick) `Estimate(k+1)`, then [`LoopSample::DrainEnd`].
///
/// Per tick k, [`Loop::tick`] (docs/design.md, Processes): the controller turns State(k) and
/// Estimate(k) into Torque(k); the observer turns Torque(k) into Estimate(k+1); the plant
/// applies Torque(k) over [t_k, t_k + h]. The last tick is recorded but not integrated past.
///
/// # Errors
/// An invalid `config` ([`ConfigError`]), or the first error of `sink`, which ends the run.
pub fn run_loop<E: From<ConfigError>>(
    config: &Config,
    law: Law,
    mut sink: impl FnMut(&LoopSample) -> Result<(), E>,
) -> Result<(), E> {
    let mut tick_loop = Loop::new(config, law)?;
    loop {
        let last = tick_loop.tick_with(|part| match part {
            Part::State(s) => sink(&LoopSample::State(*s)),
            Part::Torque(t) => sink(&LoopSample::Torque(*t)),
            Part::Estimate(e) => sink(&LoopSample::Estimate(*e)),
            Part::Step => Ok(()),
        })?;
        sink(&LoopSample::DrainEnd)?;
        if last {
            return Ok(());
        }
    }
}

/// Runs the scenario of `config` with `law` ([`run_loop`]) and joins each tick's State and
/// Torque into its record and the summary.
///
/// # Errors
/// An invalid `config`.
pub fn simulate(config: &Config, law: Law) -> Result<SimRun, ConfigError> {
    let mut summary = SummaryBuilder::new(config, law);
    let mut records = Vec::with_capacity(config.scenario.horizon_ticks() as usize + 1);
    let mut state: Option<State> = None;
    run_loop(config, law, |sample| {
        match sample {
            LoopSample::State(s) => state = Some(*s),
            LoopSample::Torque(t) => {
                if let Some(s) = &state {
                    let record = TickRecord::new(config, s, t);
                    summary.add(&record);
                    records.push(record);
                }
            }
            LoopSample::Estimate(_) | LoopSample::DrainEnd => {}
        }
        Ok::<(), ConfigError>(())
    })?;
    Ok(SimRun {
        records,
        summary: summary.build(None),
    })
}

/// Why a run log of an in-process run could not be written.
#[derive(Debug, thiserror::Error)]
pub enum SimLogError {
    /// The configuration is invalid.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The run log could not be created or appended to.
    #[error(transparent)]
    RunLog(#[from] RunLogError),
    /// The finished log could not be cut to its records.
    #[error("cannot trim {}: {source}", path.display())]
    Trim {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
}

/// What [`write_run_log`] wrote.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LogWritten {
    /// Records appended (samples and drain marks).
    pub records: u64,
    /// The file's length, bytes.
    pub bytes: u64,
}

/// Runs the scenario of `config` with `law` ([`run_loop`]) and writes every sample, in
/// [`run_loop`]'s order, with a drain mark per tick, into a new run log at `path` (which must
/// not exist), the resolved `config` in its header. No record has a reception time (the
/// stamps are 0): that is what makes the log an in-process one for the export, which then
/// writes no timing. The file is cut to its records at the end (nothing appends to it later).
///
/// # Errors
/// [`SimLogError`].
pub fn write_run_log(config: &Config, law: Law, path: &Path) -> Result<LogWritten, SimLogError> {
    let tick_bytes = Kind::ALL.iter().map(|k| k.record_bytes()).sum::<usize>()
        + Record::Drain { receive_ns: 0 }.record_bytes();
    let capacity_bytes = (config.scenario.horizon_ticks() + 1) * tick_bytes as u64 + (64 << 10);
    let mut log = RunLogWriter::create(path, &config.to_toml_string(), capacity_bytes)?;
    let mut records = 0u64;
    run_loop(config, law, |sample| {
        records += 1;
        match sample {
            LoopSample::State(s) => log.append(s, 0),
            LoopSample::Torque(t) => log.append(t, 0),
            LoopSample::Estimate(e) => log.append(e, 0),
            LoopSample::DrainEnd => log.append_drain(0),
        }
        .map_err(SimLogError::from)
    })?;
    let bytes = log.used_bytes();
    drop(log);
    let trim = |source| SimLogError::Trim {
        path: path.to_path_buf(),
        source,
    };
    std::fs::OpenOptions::new()
        .write(true)
        .open(path)
        .and_then(|f| f.set_len(bytes))
        .map_err(trim)?;
    Ok(LogWritten { records, bytes })
}

#[cfg(test)]
mod tests {
    use super::*;
    use adrc_controller::Controller;
    use adrc_observer::Observer;
    use adrc_plant::Plant;

    /// The tick order written out, call by call, as `sim` ran it before [`Loop`]: the
    /// samples of `ticks` ticks (the run's last tick not among them).
    fn written_out(config: &Config, law: Law, ticks: u64) -> Vec<LoopSample> {
        let mut plant = Plant::new(config).unwrap();
        let mut controller = Controller::new(config, law).unwrap();
        let mut observer = Observer::new(config).unwrap();
        let mut estimate: Option<Estimate> = None;
        let mut samples = Vec::new();
        for _ in 0..ticks {
            let state = plant.state();
            let torque = controller.on_state(&state, estimate.as_ref());
            let next = observer.on_torque(&torque);
            samples.extend([
                LoopSample::State(state),
                LoopSample::Torque(torque),
                LoopSample::Estimate(next),
                LoopSample::DrainEnd,
            ]);
            estimate = Some(next);
            plant.step(&torque.torque());
        }
        samples
    }

    #[test]
    fn the_shared_tick_order_is_the_simulations_trajectory() {
        // Through the first pulse of the disturbance (t = 0.5 s) and the ESO's warm-up.
        let mut config = Config::default();
        config.scenario.horizon_s = 0.6;
        let ticks = config.scenario.horizon_ticks();
        for law in [Law::Adrc, Law::QuaternionPd] {
            let reference = written_out(&config, law, ticks);

            // The loop itself, without a hook: the same plant trajectory.
            let mut tick_loop = Loop::new(&config, law).unwrap();
            for k in 0..ticks {
                let LoopSample::State(s) = reference[4 * k as usize] else {
                    unreachable!()
                };
                assert_eq!(tick_loop.plant().state(), s, "{law:?} tick {k}");
                assert!(!tick_loop.tick());
            }
            assert!(tick_loop.tick());
            assert_eq!(tick_loop.plant().tick(), ticks);

            let mut from_sim = Vec::new();
            run_loop(&config, law, |s| {
                from_sim.push(*s);
                Ok::<(), ConfigError>(())
            })
            .unwrap();
            assert_eq!(from_sim[..reference.len()], reference[..], "{law:?}");
            // The last tick: its State and Torque and a drain mark, no estimate.
            let tail = &from_sim[reference.len()..];
            assert!(
                matches!(
                    tail,
                    [
                        LoopSample::State(s),
                        LoopSample::Torque(t),
                        LoopSample::DrainEnd
                    ] if s.header.tick == ticks && t.header.tick == ticks
                ),
                "{law:?}: {tail:?}"
            );

            let run = simulate(&config, law).unwrap();
            assert_eq!(run.records.len() as u64, ticks + 1);
            for (record, pair) in run.records.iter().zip(from_sim.chunks(4)) {
                let (LoopSample::State(s), LoopSample::Torque(t)) = (&pair[0], &pair[1]) else {
                    panic!("{pair:?}");
                };
                assert_eq!(*record, TickRecord::new(&config, s, t));
            }
        }
    }
}
