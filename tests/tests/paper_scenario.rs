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
    // and the discretisation open, so 15 % (the tolerance) is the honest band.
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
