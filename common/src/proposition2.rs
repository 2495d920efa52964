//! The sufficient conditions of the paper's Proposition 2 for the bounded law (16), checked
//! against a configuration's gains and its disturbance bound, per axis i:
//!
//! * K0 < M_i2 − M_i1: the disturbance bound fits between the two saturation levels, so that
//!   the law can reject the peak disturbance;
//! * M_i1 ≥ 3·λ̄_i·ρ_i: the inner saturation level leaves the linear feedback its range.
//!
//! They are sufficient, not necessary: with the paper's own gains (fast ESO, small M_i1) both
//! fail on every axis, and the closed loop still converges (the paper's Figures 3–6, and the
//! tests that pin them). So a run is not refused for them; it says in one line which fail,
//! and `summary.json` holds the values.

use std::fmt;

use serde::{Deserialize, Serialize};

use crate::config::Config;

/// One of the two conditions of Proposition 2.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Condition {
    /// K0 < M_i2 − M_i1.
    DisturbanceMargin,
    /// M_i1 ≥ 3·λ̄_i·ρ_i.
    InnerLevel,
}

impl Condition {
    /// The condition for axis `axis` (1..=3), as the paper writes it.
    #[must_use]
    pub fn formula(self, axis: usize) -> String {
        match self {
            Condition::DisturbanceMargin => format!("K0 < M{axis}2 - M{axis}1"),
            Condition::InnerLevel => format!("M{axis}1 >= 3·λ̄{axis}·ρ{axis}"),
        }
    }
}

/// A condition of Proposition 2 that an axis does not meet, with both sides.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NotMet {
    /// The body axis, 1..=3.
    pub axis: usize,
    /// Which condition.
    pub condition: Condition,
    /// Its left side: K0 (the disturbance bound), or M_i1; N·m.
    pub lhs_nm: f64,
    /// Its right side: M_i2 − M_i1, or 3·λ̄_i·ρ_i; N·m.
    pub rhs_nm: f64,
}

impl fmt::Display for NotMet {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let i = self.axis;
        write!(
            f,
            "axis {i}: sufficient condition {} of Proposition 2 not met ",
            self.condition.formula(i)
        )?;
        match self.condition {
            Condition::DisturbanceMargin => write!(
                f,
                "(disturbance bound {:.3e} N·m >= {:.3e} N·m): the law cannot reject the peak \
                 disturbance",
                self.lhs_nm, self.rhs_nm
            ),
            Condition::InnerLevel => {
                write!(f, "({:.3e} N·m < {:.3e} N·m)", self.lhs_nm, self.rhs_nm)
            }
        }
    }
}

/// The conditions of Proposition 2 that `config` does not meet, axis by axis.
#[must_use]
pub fn not_met(config: &Config) -> Vec<NotMet> {
    let c = &config.controller;
    // The levels and the disturbance in force (scaled by `[robustness]`).
    let (m1_nm, m2_nm) = config.saturation_levels_nm();
    let k0 = config.disturbance_bound_nm();
    let mut out = Vec::new();
    for i in 0..3 {
        let margin = m2_nm[i] - m1_nm[i];
        if k0[i] >= margin {
            out.push(NotMet {
                axis: i + 1,
                condition: Condition::DisturbanceMargin,
                lhs_nm: k0[i],
                rhs_nm: margin,
            });
        }
        let needed = 3.0 * c.lambda_nm_s_rad[i] * c.rho_rad_s[i];
        if m1_nm[i] < needed {
            out.push(NotMet {
                axis: i + 1,
                condition: Condition::InnerLevel,
                lhs_nm: m1_nm[i],
                rhs_nm: needed,
            });
        }
    }
    out
}

/// One line naming the conditions that fail and on which axes, `None` when all hold: what a
/// run prints by default (the values are in `summary.json` and behind `--verbose`).
#[must_use]
pub fn one_line(not_met: &[NotMet]) -> Option<String> {
    if not_met.is_empty() {
        return None;
    }
    let axes = |cond: Condition| {
        let a: Vec<String> = not_met
            .iter()
            .filter(|n| n.condition == cond)
            .map(|n| n.axis.to_string())
            .collect();
        let noun = if a.len() == 1 { "axis" } else { "axes" };
        (!a.is_empty()).then(|| format!("{noun} {}", a.join(", ")))
    };
    let parts: Vec<String> = [
        (Condition::DisturbanceMargin, "K0 < Mi2 - Mi1"),
        (Condition::InnerLevel, "Mi1 >= 3·λ̄i·ρi"),
    ]
    .into_iter()
    .filter_map(|(cond, formula)| axes(cond).map(|a| format!("{formula} on {a}")))
    .collect();
    Some(format!(
        "Proposition 2's sufficient conditions are not met ({}): no guarantee from it for \
         these gains, the torque bounds hold regardless",
        parts.join("; ")
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_paper_gains_miss_both_conditions_on_every_axis_in_one_line() {
        let n = not_met(&Config::default());
        assert_eq!(n.len(), 6, "{n:?}");
        let line = one_line(&n).unwrap();
        assert!(
            line.contains("K0 < Mi2 - Mi1 on axes 1, 2, 3; Mi1 >= 3·λ̄i·ρi on axes 1, 2, 3"),
            "{line}"
        );
        assert!(n[0].to_string().contains("K0 < M12 - M11"), "{}", n[0]);
        assert!(n[1].to_string().contains("M11 >= 3·λ̄1·ρ1"), "{}", n[1]);
    }

    #[test]
    fn gains_that_meet_both_conditions_say_nothing() {
        let mut c = Config::default();
        c.disturbance.slow_gain = 0.0;
        c.disturbance.pulse_amplitude_nm = 0.0;
        c.controller.lambda_nm_s_rad = [1e-4; 3];
        c.controller.rho_rad_s = [1.0; 3];
        let n = not_met(&c);
        assert!(n.is_empty(), "{n:?}");
        assert_eq!(one_line(&n), None);
    }
}
