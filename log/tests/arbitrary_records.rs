//! Valid records of arbitrary content — ticks and epochs anywhere in u64, any float bits, any
//! flags, in any order — replay and export without a panic: the log is data from other
//! processes, not a promise.
//!
//! The monitor's recorder itself overflows on some of them in debug builds (it adds ticks and
//! time stamps unchecked; release builds wrap): the replay reports those as
//! `ReplayError::Recorder`, naming the record, rather than dying with it.

mod common;

use adrc_common::sample::{Estimate, Header, State, Torque};
use adrc_log::export::{export, ExportError, Options};
use adrc_log::replay::{replay, ReplayError};
use adrc_sim::LoopSample;
use common::{short_config, TempDir};
use proptest::prelude::*;

fn header() -> impl Strategy<Value = Header> {
    // Mostly nearby ticks and two epochs (so that rows join), sometimes anything.
    let tick = prop_oneof![4 => 0u64..40, 1 => any::<u64>()];
    let epoch = prop_oneof![4 => 1u64..3, 1 => any::<u64>()];
    (tick, epoch, any::<u64>(), any::<u32>(), any::<u32>()).prop_map(
        |(tick, epoch, publish_ns, flags, rejected_samples)| Header {
            tick,
            epoch,
            publish_ns,
            flags,
            rejected_samples,
        },
    )
}

/// A float: ordinary values mostly, any bit pattern sometimes (NaN, ±Inf, subnormals).
fn float() -> impl Strategy<Value = f64> {
    prop_oneof![4 => -1.0f64..1.0, 1 => any::<u64>().prop_map(f64::from_bits)]
}

fn floats<const N: usize>() -> impl Strategy<Value = [f64; N]> {
    proptest::array::uniform(float())
}

fn ns() -> impl Strategy<Value = u64> {
    prop_oneof![3 => 0u64..10_000_000, 1 => any::<u64>()]
}

fn sample() -> impl Strategy<Value = LoopSample> {
    let state = (
        header(),
        float(),
        floats::<4>(),
        floats::<3>(),
        floats::<3>(),
        ns(),
        ns(),
    )
        .prop_map(|(header, t_s, q, omega_rad_s, applied, prev, late)| {
            LoopSample::State(State {
                header,
                t_s,
                q,
                omega_rad_s,
                applied_torque_nm: applied,
                disturbance_nm: applied,
                prev_loop_latency_ns: prev,
                tick_lateness_ns: late,
                true_q: q,
                true_omega_rad_s: omega_rad_s,
            })
        });
    let torque = (
        header(),
        floats::<3>(),
        floats::<4>(),
        floats::<3>(),
        (any::<u64>(), ns(), ns(), ns()),
        0u32..4,
    )
        .prop_map(
            |(header, torque_nm, q, w, (estimate_tick, sp, sr, c), law)| {
                LoopSample::Torque(Torque {
                    header,
                    torque_nm,
                    q_d: q,
                    omega_d_rad_s: w,
                    q_err: q,
                    omega_e_rad_s: w,
                    zeta_hat_nm: torque_nm,
                    estimate_tick,
                    state_publish_ns: sp,
                    state_receive_ns: sr,
                    compute_ns: c,
                    law,
                    reserved: 0,
                })
            },
        );
    let estimate = (header(), floats::<3>(), ns()).prop_map(|(header, z, compute_ns)| {
        LoopSample::Estimate(Estimate {
            header,
            zeta_hat_nm: z,
            eta2: z,
            omega_e_hat_rad_s: z,
            compute_ns,
        })
    });
    prop_oneof![3 => state, 3 => torque, 1 => estimate, 2 => Just(LoopSample::DrainEnd)]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn arbitrary_valid_records_export_without_a_panic(
        samples in proptest::collection::vec(sample(), 1..80),
        stamps in proptest::collection::vec(ns(), 80),
    ) {
        let config = short_config(0.05);
        let dir = TempDir::new("arbitrary");
        common::write_log(&dir.log(), &config, &samples, |i| stamps[i]);
        match export(dir.path(), Options { figures: false, mcap: false }) {
            Ok(done) => prop_assert!(done.log.dropped().is_none()),
            Err(ExportError::Replay(ReplayError::NoSamples { .. })) => {}
            // The recorder's arithmetic is checked: no record, however absurd, panics it.
            Err(e) => prop_assert!(false, "{e}"),
        }
    }
}

/// State(0) published just before the clock's end, State(1) reporting a loop latency: the
/// recorder's `publish_ns + loop latency` would overflow (`monitor/src/recorder`,
/// `emit_front`) if it were not checked.
#[test]
fn stamps_at_the_end_of_the_clock_replay_without_overflow() {
    let config = short_config(0.05);
    let state = |tick, publish_ns, prev_loop_latency_ns| {
        LoopSample::State(State {
            header: Header {
                tick,
                epoch: 1,
                publish_ns,
                ..Header::default()
            },
            q: [1.0, 0.0, 0.0, 0.0],
            prev_loop_latency_ns,
            ..State::default()
        })
    };
    let torque = LoopSample::Torque(Torque {
        header: Header {
            epoch: 1,
            ..Header::default()
        },
        q_err: [1.0, 0.0, 0.0, 0.0],
        q_d: [1.0, 0.0, 0.0, 0.0],
        ..Torque::default()
    });
    let samples = [
        state(0, u64::MAX - 5, 0),
        torque,
        LoopSample::DrainEnd,
        state(1, u64::MAX - 4, 100),
        LoopSample::DrainEnd,
    ];
    let dir = TempDir::new("overflow");
    common::write_log(&dir.log(), &config, &samples, |i| i as u64 + 1);
    // The recorder's counters saturate and its sums are checked: absurd but valid records
    // give rows, in debug and release builds alike (no panic to catch).
    let replayed = replay(&dir.log()).expect("absurd stamps replay");
    assert_eq!(replayed.rows.len(), 2);
}
