//! The recorder's tests, one file per job of the recorder; the sample builders here are
//! shared by them and with the status line's tests.

use super::*;
use adrc_common::sample::Header;

mod counters;
mod epochs;
mod joining;
mod rejections;
mod standby;

pub(crate) const EPOCH: u64 = 1_000;

fn header(epoch: u64, tick: u64, publish_ns: u64) -> Header {
    Header {
        tick,
        epoch,
        publish_ns,
        ..Header::default()
    }
}

/// State(k) published at k ms, with tick k−1's loop latency of 10 µs + k ns.
pub(crate) fn state(epoch: u64, k: u64) -> State {
    State {
        header: header(epoch, k, k * 1_000_000),
        t_s: k as f64 * 1e-3,
        q: [1.0, 0.0, 0.0, 0.0],
        true_q: [1.0, 0.0, 0.0, 0.0],
        prev_loop_latency_ns: if k > 0 { 10_000 + k - 1 } else { 0 },
        tick_lateness_ns: 500,
        ..State::default()
    }
}

/// Torque(k): received the State 2 µs after its publication, published at 7 µs, used
/// Estimate(k).
pub(crate) fn torque(epoch: u64, k: u64) -> Torque {
    let sp = k * 1_000_000;
    Torque {
        header: header(epoch, k, sp + 7_000),
        torque_nm: [1e-3, -1e-3, 5e-4],
        q_err: [1.0, 0.0, 0.0, 0.0],
        q_d: [1.0, 0.0, 0.0, 0.0],
        state_publish_ns: sp,
        state_receive_ns: sp + 2_000,
        compute_ns: 3_000,
        estimate_tick: k,
        law: Law::QuaternionPd.id(),
        ..Torque::default()
    }
}

/// Estimate(k), published 100 µs before State(k).
fn estimate(epoch: u64, k: u64) -> Estimate {
    Estimate {
        header: header(epoch, k, (k * 1_000_000).saturating_sub(100_000)),
        compute_ns: 1_500,
        ..Estimate::default()
    }
}

/// Within the histograms' 3 significant digits.
fn close(a: u64, b: u64) -> bool {
    (a as f64 - b as f64).abs() <= 1e-3 * b as f64
}

fn ticks(rows: &[LiveRow]) -> Vec<u64> {
    rows.iter().map(|r| r.record.tick).collect()
}
