//! The floor: one tick's computation in-process, no IPC — `Plant::state`,
//! `Controller::on_state`, `Observer::on_torque`, `Plant::step`: [`adrc_sim::tick::Loop`], the tick order
//! `adrc_sim::simulate` runs (docs/design.md, Processes).
//!
//! Ticks are timed in batches (one clock read per batch, so the clock's own cost is spread
//! over the batch); each batch gives one ns/tick value, and the percentiles are over batches.
//! The scenario restarts every horizon (fresh components, outside the timed region), so the
//! ticks measured are the paper scenario's, pulses included.

use std::convert::Infallible;
use std::hint::black_box;

use adrc_common::config::{Config, Law};
use adrc_ipc::clock::monotonic_ns;
use adrc_monitor::latency::LatencyHistogram;
use anyhow::Result;

use adrc_sim::tick::Loop;

/// Ticks per timed batch.
pub const BATCH: u64 = 100;

/// What the floor measured.
#[derive(Debug, Clone)]
pub struct Floor {
    /// ns/tick of each batch.
    pub per_batch: LatencyHistogram,
    /// Ticks computed.
    pub ticks: u64,
    /// Wall time of the timed batches, ns.
    pub elapsed_ns: u64,
    /// Mean ns per call of each part, from a second pass timing every call (includes one
    /// clock read, ~20-30 ns, per call): plant step, controller, observer.
    pub parts_ns: [f64; 3],
}

/// Runs `ticks` ticks (rounded up to whole batches).
pub fn measure(ticks: u64) -> Result<Floor> {
    let config = Config::default();
    let horizon = config.scenario.horizon_ticks();
    let batches = ticks.div_ceil(BATCH).max(1);
    let mut per_batch = LatencyHistogram::new();
    let mut elapsed_ns = 0;
    let mut done = 0;
    while done < batches {
        // One episode: the scenario from t = 0.
        let mut tick_loop = Loop::new(&config, Law::Adrc)?;
        let mut k = 0;
        while k + BATCH <= horizon && done < batches {
            let start = monotonic_ns();
            for _ in 0..BATCH {
                black_box(tick_loop.tick());
            }
            let dt = monotonic_ns() - start;
            elapsed_ns += dt;
            per_batch.record(dt / BATCH);
            k += BATCH;
            done += 1;
        }
    }

    // Per part, each call timed (a smaller sample).
    let mut sums = [0u64; 3];
    let mut n = 0u64;
    let mut tick_loop = Loop::new(&config, Law::Adrc)?;
    // The time each part of the tick ended, by `Part::index` (the last tick, which has no
    // estimate and no step, is never reached: at most `horizon` ticks, 0..horizon).
    let mut at = [0u64; 4];
    for _ in 0..horizon.min(ticks.max(1)) {
        tick_loop.tick_with(|part| {
            at[part.index()] = monotonic_ns();
            Ok::<(), Infallible>(())
        })?;
        let [state, torque, estimate, step] = at;
        sums[0] += step - estimate;
        sums[1] += torque - state;
        sums[2] += estimate - torque;
        n += 1;
    }
    Ok(Floor {
        per_batch,
        ticks: batches * BATCH,
        elapsed_ns,
        parts_ns: sums.map(|s| s as f64 / n as f64),
    })
}
