//! The paper's Section 5 results, reproduced by the in-process simulation with
//! `config/paper.toml`. Tolerances are justified next to each assertion.

use std::path::PathBuf;
use std::sync::OnceLock;

use adrc_common::config::{Config, Law};
use adrc_common::flags;
use adrc_sim::{simulate, SimRun};

fn paper_config() -> Config {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../config/paper.toml");
    Config::load(&path).expect("config/paper.toml is valid")
}

fn adrc() -> &'static SimRun {
    static RUN: OnceLock<SimRun> = OnceLock::new();
    RUN.get_or_init(|| simulate(&paper_config(), Law::Adrc).unwrap())
}

fn pd() -> &'static SimRun {
    static RUN: OnceLock<SimRun> = OnceLock::new();
    RUN.get_or_init(|| simulate(&paper_config(), Law::QuaternionPd).unwrap())
}

fn at(run: &SimRun, t_s: f64) -> &adrc_monitor::record::TickRecord {
    &run.records[(t_s / 1e-3).round() as usize]
}

#[test]
fn paper_toml_is_the_built_in_default() {
    assert_eq!(paper_config(), Config::default());
}

#[test]
fn quaternion_error_at_half_a_second_matches_the_paper() {
    // Section 5.2: |q̃_v(0.5 s)| ≈ 4.1e-3. The paper gives two digits and leaves the pulse shape
    // and the discretisation open, so 15 % (the tolerance) is the honest band. This is
    // the comparison with the paper; `sim_results_are_pinned` below is the regression check of
    // the same number (and the others) to 1e-6: a change inside the 15 % band fails there.
    let qv = at(adrc(), 0.5).q_err_vector_norm();
    assert!((qv - 4.1e-3).abs() < 0.15 * 4.1e-3, "|q̃_v(0.5 s)| = {qv:e}");
    assert_eq!(adrc().summary.qv_norm_at_0_5s, Some(qv));
}

#[test]
fn adrc_commanded_torque_never_exceeds_the_actuator_limit() {
    // Law (16) is bounded by M_i2 = Γ̄_i by construction: no tolerance.
    let run = adrc();
    assert_eq!(run.summary.torque_bound_violations, 0);
    for r in &run.records {
        for i in 0..3 {
            assert!(
                r.torque_nm[i].abs() <= run.summary.torque_limit_nm[i],
                "tick {}",
                r.tick
            );
        }
    }
}

#[test]
fn comparison_law_asks_for_more_than_the_actuators_have() {
    // Law (17) is unbounded; the yaw pulse at 7.5 s (7e-3 N·m > Γ̄3 = 4.9e-3) makes it exceed Γ̄,
    // which the plant clips. This is what makes the comparison interesting, so pin it.
    assert!(pd().summary.torque_bound_violations > 0);
    assert!(pd().summary.max_abs_torque_nm[2] > 4.9e-3);
}

#[test]
fn adrc_beats_the_comparison_law_on_ise_of_the_attitude_error() {
    // Section 5.4, Figure 7.
    let (a, b) = (adrc().summary.ise_beta, pd().summary.ise_beta);
    assert!(a < b, "ISE β̃: adrc {a} vs quaternion-pd {b}");
}

#[test]
fn yaw_torque_saturates_during_the_7_5_s_pulse_and_the_error_recovers() {
    let run = adrc();
    // The yaw pulse spans [7.5, 7.75] s; its peak (7e-3) exceeds M32 = 4.9e-3, so the command
    // sits on the bound for part of it.
    let saturated: Vec<_> = run
        .records
        .iter()
        .filter(|r| r.flags & flags::saturated(2) != 0)
        .map(|r| r.t_s)
        .collect();
    assert!(
        saturated.iter().any(|t| (7.5..7.8).contains(t)),
        "no yaw saturation near 7.5 s"
    );
    assert!(
        run.records
            .iter()
            .filter(|r| (7.5..7.8).contains(&r.t_s))
            .any(|r| r.torque_nm[2].abs() == 4.9e-3),
        "yaw torque never reached Γ̄3 during the pulse"
    );
    // During the pulse the loop is open on yaw and the error grows ...
    let worst_in_pulse = run
        .records
        .iter()
        .filter(|r| (7.5..8.0).contains(&r.t_s))
        .map(|r| r.q_err_vector_norm())
        .fold(0.0, f64::max);
    let before = at(run, 7.4).q_err_vector_norm();
    assert!(
        worst_in_pulse > 10.0 * before,
        "pulse {worst_in_pulse:e}, before {before:e}"
    );
    // ... and once the pulse is over it recovers to the level it had before (within 2x, the
    // slow disturbance keeps changing), well inside the remaining 2 s.
    let after = at(run, 9.0).q_err_vector_norm();
    assert!(
        after < 2.0 * before.max(1e-4),
        "after {after:e}, before {before:e}"
    );
}

#[test]
fn eso_tracks_the_total_disturbance_between_the_pulses() {
    // Between pulses ζ varies slowly (≤ 0.3 rad/s content, amplitude ~ 1e-3 N·m); the ESO
    // with ω_o = 200 rad/s follows it with an error far below 1 % of that amplitude, i.e.
    // 1e-5 N·m. Windows start 0.5 s after each pulse to let the error transient decay.
    let run = adrc();
    let windows = [(1.0, 2.5), (3.25, 5.0), (5.75, 7.5), (8.25, 10.0)];
    for (from, to) in windows {
        let worst = run
            .records
            .iter()
            .filter(|r| r.t_s >= from && r.t_s < to)
            .flat_map(|r| (0..3).map(move |i| (r.zeta_nm[i] - r.zeta_hat_nm[i]).abs()))
            .fold(0.0, f64::max);
        assert!(
            worst < 1e-5,
            "window [{from}, {to}] s: max |ζ − ζ̂| = {worst:e} N·m"
        );
    }
}

#[test]
fn comparison_law_cancels_the_dynamics_exactly_without_disturbance_and_saturation() {
    // With Γ_d = 0 and no saturation, (17) leaves J ω̇_e = −λ̄(ω_e + ρq̃_v) at every sampling
    // instant. The Crazyflie's J is so small that the endogenous terms (ω×Jω, J[ω_e×]ω_r) are
    // ~1e-4 of the feedback, too small to tell a wrong sign from rounding, so this uses a
    // heavy body (J ~ 1 kg·m²) and a fast reference where they are ~1 % of it.
    let mut c = paper_config();
    c.vehicle.inertia_kg_m2 = [1.0, 2.0, 3.0];
    c.vehicle.torque_limit_nm = [1e3; 3];
    c.controller.m1_nm = [5e2; 3];
    c.controller.m2_nm = [1e3; 3];
    c.controller.lambda_nm_s_rad = [40.0, 80.0, 120.0];
    c.reference.amplitude_rad_s = [1.0, 1.0, -1.0];
    c.disturbance.slow_gain = 0.0;
    c.disturbance.pulse_amplitude_nm = 0.0;
    c.scenario.q0 = [0.995, 0.05, -0.05, 0.07];
    c.scenario.omega0_rad_s = [0.5, -0.3, 0.2];
    c.scenario.period_s = 1e-4;
    // `sim` ignores the runtime, but the config must still be valid: the default 100 µs spin
    // margin is not shorter than this 100 µs period.
    c.runtime.spin_margin_us = 0;
    c.scenario.horizon_s = 0.3;
    let run = simulate(&c, Law::QuaternionPd).unwrap();
    assert_eq!(
        run.summary.torque_bound_violations, 0,
        "the check needs no saturation"
    );
    let h = c.scenario.period_s;
    let j = c.vehicle.inertia_kg_m2;
    let (lam, rho) = (c.controller.lambda_nm_s_rad, c.controller.rho_rad_s);
    let mut worst_rel: f64 = 0.0;
    for w in run.records.windows(2) {
        let (cur, next) = (&w[0], &w[1]);
        let mut residual = 0.0;
        let mut scale = 0.0;
        for i in 0..3 {
            // The forward difference estimates ω̇_e at t_k + h/2; the torque is held over the
            // interval, so the identity holds at t_k and drifts by O(h·20 rad/s) ≈ 1e-3 relative.
            let measured = j[i] * (next.omega_e_rad_s[i] - cur.omega_e_rad_s[i]) / h;
            let expected = -lam[i] * (cur.omega_e_rad_s[i] + rho[i] * cur.q_err[i + 1]);
            residual += (measured - expected).powi(2);
            scale += expected.powi(2);
        }
        worst_rel = worst_rel.max((residual / scale).sqrt());
    }
    assert!(worst_rel < 4e-3, "worst relative residual {worst_rel:e}");
}

#[test]
fn runs_are_deterministic() {
    let a = simulate(&paper_config(), Law::Adrc).unwrap();
    assert_eq!(a.records, adrc().records);
}

// ---------------------------------------------------------------------------------------------
// The deterministic results, pinned.
//
// The checks above compare with the paper, whose two-digit figures leave room for any of the
// choices it leaves open; a change of the loop that stays inside those bands would pass them.
// The pins below are the regression check: the exact results of this code on config/paper.toml,
// written out here (they are the test's own numbers, not read from the crate under test).
//
// Produced by (release build):
//     cargo build --release --workspace --bins
//     target/release/sim --law both --config config/paper.toml --out DIR --no-figures
// then the fields `ise_beta`, `ise_omega_e`, `qv_norm_at_0_5s`, `qv_norm_final`,
// `max_abs_torque_nm` and `torque_bound_violations` of DIR/adrc/summary.json and
// DIR/quaternion-pd/summary.json (shortest round-trip form, copied verbatim).
// tests/tests/sim_cli.rs checks that the binary writes what `simulate` returns.
//
// Tolerance 1e-6 relative: `sim` is deterministic (no threads, no clocks, no randomness: see
// `runs_are_deterministic`), so the same source gives the same bits on every run. The only drift
// allowed is rounding: a compiler change that reassociates or contracts (FMA) floating-point
// operations differently for the same source (or a libm whose sin/cos/acos differ in the last
// bit). Each such change is a perturbation of one ulp somewhere in the loop; the closed loop is
// stable, so it damps them rather than amplifying them. `pins_are_far_above_rounding` measures
// it: a one-ulp change of the initial attitude, the inertia or a reference frequency moves every
// pinned number by at most 2.9e-12 relative (ADRC; 6.6e-16 for law (17)); a rounding change in
// every one of the ~1e3 operations of a tick, added up in the worst case, stays below 3e-9.
// 1e-6 leaves more than two decades above that, and no room for a change of the model, the
// laws, the ESO, the integrator or the ISE (the deliberate breaks tried for issue 15, in its
// report, moved the pinned numbers by far more than 1e-6).

/// `sim`'s results for one law on config/paper.toml.
struct Pinned {
    ise_beta: f64,
    ise_omega_e: [f64; 3],
    qv_norm_at_0_5s: f64,
    qv_norm_final: f64,
    max_abs_torque_nm: [f64; 3],
    torque_bound_violations: u64,
}

const ADRC_PINNED: Pinned = Pinned {
    ise_beta: 1.626_547_878_251_780_8,
    ise_omega_e: [
        24.746_913_701_101_132,
        8.263_676_557_927_276,
        32.000_774_908_765_976,
    ],
    qv_norm_at_0_5s: 0.004_059_904_502_154_299,
    qv_norm_final: 2.433_226_881_949_153_2e-5,
    max_abs_torque_nm: [0.008_535_979_151_781_871, 0.007_903_480_421_345_498, 0.0049],
    torque_bound_violations: 0,
};

const PD_PINNED: Pinned = Pinned {
    ise_beta: 4.714_509_928_577_087,
    ise_omega_e: [
        18.972_228_750_820_157,
        21.657_195_914_198_51,
        61.791_050_625_360_18,
    ],
    qv_norm_at_0_5s: 0.323_854_616_490_793_83,
    qv_norm_final: 0.178_774_269_679_725_72,
    max_abs_torque_nm: [
        0.008_845_727_577_852_779,
        0.008_244_065_693_902_567,
        0.019_461_658_565_484_038,
    ],
    torque_bound_violations: 246,
};

/// Relative tolerance of the pins (see above).
const PIN_REL_TOL: f64 = 1e-6;

/// Every pinned quantity of `run` against `pinned`; all mismatches are listed, not just the first.
fn check_pinned(law: &str, run: &SimRun, pinned: &Pinned) {
    let s = &run.summary;
    let mut wrong = Vec::new();
    let mut check = |name: String, got: f64, want: f64| {
        let rel = (got - want).abs() / want.abs();
        // A NaN fails too.
        if rel.is_nan() || rel > PIN_REL_TOL {
            wrong.push(format!(
                "{name}: got {got:e}, pinned {want:e} (relative {rel:.2e})"
            ));
        }
    };
    check("ise_beta".into(), s.ise_beta, pinned.ise_beta);
    for i in 0..3 {
        check(
            format!("ise_omega_e[{i}]"),
            s.ise_omega_e[i],
            pinned.ise_omega_e[i],
        );
    }
    check(
        "qv_norm_at_0_5s".into(),
        s.qv_norm_at_0_5s.unwrap_or(f64::NAN),
        pinned.qv_norm_at_0_5s,
    );
    check(
        "qv_norm_final".into(),
        s.qv_norm_final,
        pinned.qv_norm_final,
    );
    for i in 0..3 {
        check(
            format!("max_abs_torque_nm[{i}]"),
            s.max_abs_torque_nm[i],
            pinned.max_abs_torque_nm[i],
        );
    }
    // A count: exact.
    if s.torque_bound_violations != pinned.torque_bound_violations {
        wrong.push(format!(
            "torque_bound_violations: got {}, pinned {}",
            s.torque_bound_violations, pinned.torque_bound_violations
        ));
    }
    assert!(
        wrong.is_empty(),
        "{law} on config/paper.toml moved from its pinned results:\n  {}",
        wrong.join("\n  ")
    );
}

#[test]
fn sim_results_are_pinned_adrc() {
    // The summary's values are the records' values: the pin covers both.
    assert_eq!(
        adrc().summary.qv_norm_final,
        adrc().records.last().unwrap().q_err_vector_norm()
    );
    assert_eq!(
        adrc().records.len(),
        10_001,
        "ticks 0..=10 000 of the 10 s horizon"
    );
    check_pinned("adrc", adrc(), &ADRC_PINNED);
}

#[test]
fn sim_results_are_pinned_quaternion_pd() {
    assert_eq!(
        pd().summary.qv_norm_final,
        pd().records.last().unwrap().q_err_vector_norm()
    );
    assert_eq!(
        pd().summary.qv_norm_at_0_5s,
        Some(at(pd(), 0.5).q_err_vector_norm())
    );
    assert_eq!(
        pd().records.len(),
        10_001,
        "ticks 0..=10 000 of the 10 s horizon"
    );
    check_pinned("quaternion-pd", pd(), &PD_PINNED);
}

#[test]
fn pins_are_far_above_rounding() {
    // The measurement behind PIN_REL_TOL: one-ulp perturbations stand in for the rounding a
    // compiler change may alter. Bound: 1e-9, three decades below the pin's tolerance (measured:
    // ≤ 2.9e-12), so a pin failure cannot be rounding noise of this size.
    const ROUNDING_BOUND: f64 = 1e-9;
    fn next_up(x: &mut f64) {
        *x = f64::from_bits(x.to_bits() + 1);
    }
    type Perturbation = (&'static str, fn(&mut Config));
    let perturbations: [Perturbation; 3] = [
        ("scenario.q0[1] + 1 ulp", |c| next_up(&mut c.scenario.q0[1])),
        ("vehicle.inertia_kg_m2[2] + 1 ulp", |c| {
            next_up(&mut c.vehicle.inertia_kg_m2[2])
        }),
        ("reference.frequency_rad_s[0] + 1 ulp", |c| {
            next_up(&mut c.reference.frequency_rad_s[0])
        }),
    ];
    for (law, base) in [(Law::Adrc, adrc()), (Law::QuaternionPd, pd())] {
        for (what, perturb) in perturbations {
            let mut c = paper_config();
            perturb(&mut c);
            assert_ne!(c, paper_config(), "{what} changed nothing");
            let (a, b) = (&simulate(&c, law).unwrap().summary, &base.summary);
            let mut pairs = vec![
                (a.ise_beta, b.ise_beta),
                (a.qv_norm_final, b.qv_norm_final),
                (
                    a.qv_norm_at_0_5s.unwrap_or(f64::NAN),
                    b.qv_norm_at_0_5s.unwrap_or(f64::NAN),
                ),
            ];
            for i in 0..3 {
                pairs.push((a.ise_omega_e[i], b.ise_omega_e[i]));
                pairs.push((a.max_abs_torque_nm[i], b.max_abs_torque_nm[i]));
            }
            let worst = pairs
                .iter()
                .map(|(x, y)| ((x - y) / y).abs())
                .fold(0.0, f64::max);
            println!("{law}, {what}: worst relative change {worst:e}");
            assert!(
                worst < ROUNDING_BOUND,
                "{law}, {what}: a one-ulp change moved a pinned result by {worst:e}"
            );
            assert_eq!(a.torque_bound_violations, b.torque_bound_violations);
        }
    }
}
