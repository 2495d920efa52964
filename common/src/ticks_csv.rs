//! The columns of `ticks.csv`, the per-tick log of a run: the project's file contract, written
//! by `sim` and the monitor (`adrc_monitor::record`), read by the figures (`adrc_figures`) and by
//! a restarted monitor. One definition, so that writer and readers cannot drift apart.

/// `ticks.csv`'s columns, in file order: k, t_k (s), q (scalar first), ω (rad/s), q_d, ω_d
/// (rad/s), q̃ (6), ω_e (rad/s), the commanded torque Γ (N m), ζ̂ used (N m), the disturbance
/// Γ_d (N m), the flag bits (`crate::flags`), then the true total disturbance ζ (12) (N m).
pub const COLUMNS: [&str; 36] = [
    "tick",
    "t",
    "q0",
    "q1",
    "q2",
    "q3",
    "w1",
    "w2",
    "w3",
    "qd0",
    "qd1",
    "qd2",
    "qd3",
    "wd1",
    "wd2",
    "wd3",
    "qe0",
    "qe1",
    "qe2",
    "qe3",
    "we1",
    "we2",
    "we3",
    "torque1",
    "torque2",
    "torque3",
    "zeta_hat1",
    "zeta_hat2",
    "zeta_hat3",
    "dist1",
    "dist2",
    "dist3",
    "flags",
    "zeta1",
    "zeta2",
    "zeta3",
];

/// The header line (without the newline).
#[must_use]
pub fn header() -> String {
    COLUMNS.join(",")
}

/// The columns a run with a hot standby adds after [`COLUMNS`], one `a` or `b` each (empty when
/// none): the controller replica whose `Torque(k)` the plant applied (`State(k+1)`'s
/// `SERVED_BY_B`), and the observer replica whose estimate that torque used (its
/// `ESTIMATE_FROM_B`). A run without a standby has neither: its file is `sim`'s, byte for byte.
pub const STANDBY_COLUMNS: [&str; 2] = ["torque_from", "estimate_from"];

/// The header line of a run with a standby: [`COLUMNS`], then [`STANDBY_COLUMNS`].
#[must_use]
pub fn standby_header() -> String {
    format!("{},{}", header(), STANDBY_COLUMNS.join(","))
}
