//! The in-process simulation: the plant, the controller and the observer run in one process,
//! in the tick order of DESIGN §1, with no IPC. It is the reference the multi-process lockstep
//! run must reproduce bit for bit, and the tool for parameter studies and the paper's figures.
//!
//! ```
//! use adrc_common::config::{Config, Law};
//! let mut config = Config::default();
//! config.scenario.horizon_s = 0.01;
//! let run = adrc_sim::simulate(&config, Law::Adrc).unwrap();
//! assert_eq!(run.records.len(), 11); // ticks 0..=10
//! ```
#![deny(missing_docs)]

use adrc_common::config::{Config, ConfigError, Law};
use adrc_common::sample::Estimate;
use adrc_controller::Controller;
use adrc_monitor::record::TickRecord;
use adrc_monitor::summary::{Summary, SummaryBuilder};
use adrc_observer::Observer;
use adrc_plant::Plant;

/// The outcome of an in-process run.
#[derive(Debug, Clone)]
pub struct SimRun {
    /// One record per tick, 0..=horizon_ticks.
    pub records: Vec<TickRecord>,
    /// The summary of the run.
    pub summary: Summary,
}

/// Runs the scenario of `config` with `law`.
///
/// Per tick k (DESIGN §1): the controller turns State(k) and Estimate(k) into Torque(k); the
/// monitor records the tick; the observer turns Torque(k) into Estimate(k+1); the plant applies
/// Torque(k) over [t_k, t_k + h]. The last tick is recorded but not integrated past.
pub fn simulate(config: &Config, law: Law) -> Result<SimRun, ConfigError> {
    let mut plant = Plant::new(config)?;
    let mut controller = Controller::new(config, law)?;
    let mut observer = Observer::new(config)?;
    let mut summary = SummaryBuilder::new(config, law);
    let last_tick = config.scenario.horizon_ticks();
    let mut records = Vec::with_capacity(last_tick as usize + 1);
    let mut estimate: Option<Estimate> = None;
    loop {
        let state = plant.state();
        let torque = controller.on_state(&state, estimate.as_ref());
        let record = TickRecord::new(config, &state, &torque);
        summary.add(&record);
        records.push(record);
        if state.header.tick == last_tick {
            break;
        }
        estimate = Some(observer.on_torque(&torque));
        plant.step(&torque.torque());
    }
    Ok(SimRun {
        records,
        summary: summary.build(None),
    })
}
