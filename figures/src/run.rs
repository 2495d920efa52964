//! The data of one run, in memory: a [`Run`] is built from the run's ticks ([`Sample`]s) and
//! its summary values ([`RunInfo`]). This crate reads no `ticks.csv`: the workspace has one
//! reader of that file (`adrc_log::ticks_csv`), and whoever holds the ticks — the export
//! replaying a run log, `sim` reading a run directory — hands them over here.

use crate::FigureError;

/// The run-level values the figures show, as in `summary.json` (see [`crate::read_summary`]).
#[derive(Debug, Clone, PartialEq)]
pub struct RunInfo {
    /// Control law name (`"adrc"` or `"quaternion-pd"`).
    pub law: String,
    /// Ticks recorded.
    pub ticks: u64,
    /// Control period, s.
    pub period_s: f64,
    /// ISE of the error angle β̃, eq. (20), rad²·s (`NaN` when unknown).
    pub ise_beta: f64,
    /// ISE of ω_e1..3, eq. (21), rad²/s (`NaN` entries when unknown).
    pub ise_omega_e: [f64; 3],
    /// Actuator bounds Γ̄, N·m (`NaN` entries when unknown).
    pub torque_limit_nm: [f64; 3],
}

/// One tick of a run: the values of one `ticks.csv` row that the figures draw.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Tick index k.
    pub tick: u64,
    /// t_k, s.
    pub t_s: f64,
    /// Attitude quaternion q, scalar first.
    pub q: [f64; 4],
    /// Body angular velocity ω, rad/s.
    pub w_rad_s: [f64; 3],
    /// Desired quaternion q_d, scalar first.
    pub qd: [f64; 4],
    /// Desired angular velocity ω_d, rad/s.
    pub wd_rad_s: [f64; 3],
    /// Quaternion error q̃, scalar first.
    pub qe: [f64; 4],
    /// Angular velocity error ω_e, rad/s.
    pub we_rad_s: [f64; 3],
    /// Commanded torque Γ, N·m.
    pub torque_nm: [f64; 3],
    /// ESO estimate ζ̂, N·m.
    pub zeta_hat_nm: [f64; 3],
    /// External disturbance Γ_d, N·m.
    pub dist_nm: [f64; 3],
    /// True total disturbance ζ of eq. (12), N·m.
    pub zeta_nm: [f64; 3],
    /// Status flag bits.
    pub flags: u32,
}

/// One run, column by column, as the figures draw it.
///
/// All per-tick series have the same length as [`Run::t`]. Quaternions are
/// scalar-first (`[q0, q1, q2, q3]`); three-vectors are indexed by body axis
/// (`[x1, x2, x3]`). Torques and disturbances are in N·m, angular rates in
/// rad/s, as in `ticks.csv`. Non-finite values (`NaN`, `inf`) are kept as they
/// are; the figures skip them.
#[derive(Debug, Clone, PartialEq)]
pub struct Run {
    /// Control law name (`"adrc"` or `"quaternion-pd"`).
    pub law: String,
    /// Tick index `k` of each row.
    pub tick: Vec<u64>,
    /// Time of each row, t, in s.
    pub t: Vec<f64>,
    /// Attitude quaternion q, scalar first.
    pub q: [Vec<f64>; 4],
    /// Body angular velocity ω [rad/s].
    pub w: [Vec<f64>; 3],
    /// Desired quaternion q_d, scalar first.
    pub qd: [Vec<f64>; 4],
    /// Desired angular velocity ω_d [rad/s].
    pub wd: [Vec<f64>; 3],
    /// Quaternion error q̃ = q_d⁻¹ ⊙ q, scalar first.
    pub qe: [Vec<f64>; 4],
    /// Angular velocity error ω_e [rad/s].
    pub we: [Vec<f64>; 3],
    /// Commanded control torque Γ [N·m].
    pub torque: [Vec<f64>; 3],
    /// ESO estimate ζ̂ of the total disturbance [N·m]; zero for the
    /// quaternion-PD law.
    pub zeta_hat: [Vec<f64>; 3],
    /// External disturbance torque Γ_d [N·m].
    pub dist: [Vec<f64>; 3],
    /// True total disturbance ζ of eq. (12) [N·m].
    pub zeta: [Vec<f64>; 3],
    /// Per-tick status flags.
    pub flags: Vec<u32>,
    /// Ticks recorded, from the summary.
    pub ticks: u64,
    /// Control period from the summary, in s.
    pub period_s: f64,
    /// ISE of the error angle β̃, eq. (20) [rad²·s]. `NaN` when unknown.
    pub ise_beta: f64,
    /// ISE of ω_e1..3, eq. (21) [rad²/s]. `NaN` entries when unknown.
    pub ise_omega_e: [f64; 3],
    /// Actuator bounds Γ̄ [N·m]. `NaN` entries when unknown.
    pub torque_limit_nm: [f64; 3],
}

fn push<const N: usize>(series: &mut [Vec<f64>; N], values: &[f64; N]) {
    for (s, v) in series.iter_mut().zip(values) {
        s.push(*v);
    }
}

impl Run {
    /// A run of `info` with no samples yet ([`Run::push`] adds them).
    #[must_use]
    pub fn new(info: RunInfo) -> Run {
        Run {
            law: info.law,
            tick: Vec::new(),
            t: Vec::new(),
            q: Default::default(),
            w: Default::default(),
            qd: Default::default(),
            wd: Default::default(),
            qe: Default::default(),
            we: Default::default(),
            torque: Default::default(),
            zeta_hat: Default::default(),
            dist: Default::default(),
            zeta: Default::default(),
            flags: Vec::new(),
            ticks: info.ticks,
            period_s: info.period_s,
            ise_beta: info.ise_beta,
            ise_omega_e: info.ise_omega_e,
            torque_limit_nm: info.torque_limit_nm,
        }
    }

    /// The run of `info` with `samples`, in order.
    #[must_use]
    pub fn from_samples(info: RunInfo, samples: impl IntoIterator<Item = Sample>) -> Run {
        let mut run = Run::new(info);
        for s in samples {
            run.push(&s);
        }
        run
    }

    /// Appends one sample to every series.
    pub fn push(&mut self, s: &Sample) {
        self.tick.push(s.tick);
        self.t.push(s.t_s);
        push(&mut self.q, &s.q);
        push(&mut self.w, &s.w_rad_s);
        push(&mut self.qd, &s.qd);
        push(&mut self.wd, &s.wd_rad_s);
        push(&mut self.qe, &s.qe);
        push(&mut self.we, &s.we_rad_s);
        push(&mut self.torque, &s.torque_nm);
        push(&mut self.zeta_hat, &s.zeta_hat_nm);
        push(&mut self.dist, &s.dist_nm);
        push(&mut self.zeta, &s.zeta_nm);
        self.flags.push(s.flags);
    }

    /// Number of samples (rows) in the run.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// `true` when the run has no samples.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// `true` when the law is the proposed ADRC law (16) (`law == "adrc"`,
    /// compared case-insensitively), i.e. when ζ̂ is meaningful.
    pub fn is_adrc(&self) -> bool {
        self.law.trim().eq_ignore_ascii_case("adrc")
    }

    /// Checks that every series has as many samples as [`Run::t`] and that
    /// there is at least one sample.
    pub fn validate(&self) -> Result<(), FigureError> {
        let invalid = |problem: String| FigureError::InvalidRun {
            law: self.law.clone(),
            problem,
        };
        let n = self.t.len();
        if n == 0 {
            return Err(invalid("it has no samples".to_string()));
        }
        let mut lengths: Vec<(String, usize)> = vec![
            ("tick".to_string(), self.tick.len()),
            ("flags".to_string(), self.flags.len()),
        ];
        let groups4: [(&str, &[Vec<f64>; 4]); 3] =
            [("q", &self.q), ("qd", &self.qd), ("qe", &self.qe)];
        for (name, group) in groups4 {
            for (i, s) in group.iter().enumerate() {
                lengths.push((format!("{name}[{i}]"), s.len()));
            }
        }
        let groups3: [(&str, &[Vec<f64>; 3]); 7] = [
            ("w", &self.w),
            ("wd", &self.wd),
            ("we", &self.we),
            ("torque", &self.torque),
            ("zeta_hat", &self.zeta_hat),
            ("dist", &self.dist),
            ("zeta", &self.zeta),
        ];
        for (name, group) in groups3 {
            for (i, s) in group.iter().enumerate() {
                lengths.push((format!("{name}[{i}]"), s.len()));
            }
        }
        for (name, len) in lengths {
            if len != n {
                return Err(invalid(format!(
                    "series `{name}` has {len} samples but `t` has {n}"
                )));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn info() -> RunInfo {
        RunInfo {
            law: "adrc".to_string(),
            ticks: 2,
            period_s: 1e-3,
            ise_beta: 1.0,
            ise_omega_e: [1.0, 2.0, 3.0],
            torque_limit_nm: [9.6e-3, 9.6e-3, 4.9e-3],
        }
    }

    #[test]
    fn samples_become_columns_in_order() {
        let s = |k: u64| Sample {
            tick: k,
            t_s: k as f64 * 1e-3,
            q: [1.0, 0.1, 0.2, 0.3],
            w_rad_s: [k as f64, 0.0, -1.0],
            qd: [1.0, 0.0, 0.0, 0.0],
            wd_rad_s: [0.0; 3],
            qe: [1.0, 0.0, 0.0, 0.5],
            we_rad_s: [0.0; 3],
            torque_nm: [1e-3, 2e-3, f64::NAN],
            zeta_hat_nm: [0.0; 3],
            dist_nm: [0.0; 3],
            zeta_nm: [0.0; 3],
            flags: k as u32,
        };
        let run = Run::from_samples(info(), [s(0), s(1)]);
        run.validate().unwrap();
        assert_eq!(run.len(), 2);
        assert_eq!(run.tick, vec![0, 1]);
        assert_eq!(run.w[0], vec![0.0, 1.0]);
        assert_eq!(run.qe[3], vec![0.5, 0.5]);
        assert!(run.torque[2][1].is_nan());
        assert_eq!(run.flags, vec![0, 1]);
        assert_eq!((run.ticks, run.period_s), (2, 1e-3));
        assert!(run.is_adrc());
        assert!(Run::new(info()).validate().is_err());
    }
}
