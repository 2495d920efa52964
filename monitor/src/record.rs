//! The per-tick record, one row of `ticks.csv`.
//!
//! A row holds the state at tick k, the torque commanded at tick k, the ζ̂ used at tick k and
//! the disturbance at t_k — nothing timing-dependent, so that the multi-process lockstep run
//! writes the same bytes as the in-process simulation. The state is the plant's true one; the
//! controller's q̃ and ω_e are of what it measured (equal with the ideal sensor of the
//! defaults, `[robustness]`), and [`TickRecord::true_errors`] recomputes them from the truth. Floats are written in Rust's shortest
//! round-trip form (`{:?}`), so the file loses no precision.

use std::io::{self, Write};

use adrc_common::attitude::{
    error_angle_rad, quat_from_array, quaternion_error, reference_velocity, total_disturbance, Quat,
};
use adrc_common::config::Config;
use adrc_common::flags;
use adrc_common::sample::{State, Torque};
use nalgebra::Vector3;

/// One tick of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickRecord {
    /// k.
    pub tick: u64,
    /// t_k, s.
    pub t_s: f64,
    /// The true q(k), scalar first.
    pub q: [f64; 4],
    /// The true ω(k), rad/s.
    pub omega_rad_s: [f64; 3],
    /// q_d(k).
    pub q_d: [f64; 4],
    /// ω_d(t_k), rad/s.
    pub omega_d_rad_s: [f64; 3],
    /// q̃(k) as the controller computed it (from the measured q).
    pub q_err: [f64; 4],
    /// ω_e(k) as the controller computed it (from the measured q and ω), rad/s.
    pub omega_e_rad_s: [f64; 3],
    /// Γ(k) commanded, N·m.
    pub torque_nm: [f64; 3],
    /// ζ̂ used at tick k, N·m.
    pub zeta_hat_nm: [f64; 3],
    /// Γ_d(t_k), N·m.
    pub disturbance_nm: [f64; 3],
    /// `state.flags | torque.flags`.
    pub flags: u32,
    /// True total disturbance ζ(k) of eq. (12), N·m (what ζ̂ estimates).
    pub zeta_nm: [f64; 3],
}

impl TickRecord {
    /// Joins `State(k)` and `Torque(k)` of the same tick.
    #[must_use]
    pub fn new(config: &Config, state: &State, torque: &Torque) -> TickRecord {
        let q_err = quat_from_array(torque.q_err);
        let omega_e = Vector3::from(torque.omega_e_rad_s);
        let omega_r = state.omega() - omega_e;
        let zeta = total_disturbance(
            &Vector3::from(config.vehicle.inertia_kg_m2),
            &omega_e,
            &omega_r,
            &q_err,
            &Vector3::from(config.reference.omega_d_dot(state.t_s)),
            &Vector3::from(state.disturbance_nm),
        );
        TickRecord {
            tick: state.header.tick,
            t_s: state.t_s,
            q: state.true_q,
            omega_rad_s: state.true_omega_rad_s,
            q_d: torque.q_d,
            omega_d_rad_s: torque.omega_d_rad_s,
            q_err: torque.q_err,
            omega_e_rad_s: torque.omega_e_rad_s,
            torque_nm: torque.torque_nm,
            zeta_hat_nm: torque.zeta_hat_nm,
            disturbance_nm: state.disturbance_nm,
            // Who published or served is not what was computed: a failover changes nothing here.
            flags: (state.header.flags | torque.header.flags) & !flags::REPLICA_BITS,
            zeta_nm: zeta.into(),
        }
    }

    /// The true errors of the tick: q̃ = q_d⁻¹ ⊙ q (6) and ω_e = ω − Rᵀ(q̃)ω_d from the true q
    /// and ω and the controller's q_d, ω_d, computed as the controller computes them, so that
    /// with the ideal sensor they are its `q_err` and `omega_e_rad_s` bit for bit.
    #[must_use]
    pub fn true_errors(&self) -> (Quat, Vector3<f64>) {
        let q_err = quaternion_error(&quat_from_array(self.q_d), &quat_from_array(self.q));
        let omega_r = reference_velocity(&q_err, &Vector3::from(self.omega_d_rad_s));
        (q_err, Vector3::from(self.omega_rad_s) - omega_r)
    }

    /// β̃ = 2 acos q̃₀ of the controller's q̃, rad.
    #[must_use]
    pub fn error_angle_rad(&self) -> f64 {
        error_angle_rad(&quat_from_array(self.q_err))
    }

    /// |q̃_v|.
    #[must_use]
    pub fn q_err_vector_norm(&self) -> f64 {
        Vector3::new(self.q_err[1], self.q_err[2], self.q_err[3]).norm()
    }

    /// Writes the record as one CSV line (with the newline).
    pub fn write_csv<W: Write>(&self, w: &mut W) -> io::Result<()> {
        self.write_csv_fields(w)?;
        writeln!(w)
    }

    /// Writes the record's fields as [`TickRecord::write_csv`] does, without the newline (a
    /// run with a standby adds its columns after them).
    pub fn write_csv_fields<W: Write>(&self, w: &mut W) -> io::Result<()> {
        write!(w, "{},{:?}", self.tick, self.t_s)?;
        let groups: [&[f64]; 10] = [
            &self.q,
            &self.omega_rad_s,
            &self.q_d,
            &self.omega_d_rad_s,
            &self.q_err,
            &self.omega_e_rad_s,
            &self.torque_nm,
            &self.zeta_hat_nm,
            &self.disturbance_nm,
            &[],
        ];
        for g in groups {
            for v in g {
                write!(w, ",{v:?}")?;
            }
        }
        write!(w, ",{}", self.flags)?;
        for v in &self.zeta_nm {
            write!(w, ",{v:?}")?;
        }
        Ok(())
    }

    /// Reads back one line written by [`TickRecord::write_csv`] (without the newline); `None`
    /// if it is not such a line (the header, a line cut short, a foreign file).
    #[must_use]
    pub fn parse_csv(line: &str) -> Option<TickRecord> {
        let mut cols = line.split(',');
        let tick = cols.next()?.parse().ok()?;
        let mut f = || cols.next()?.parse::<f64>().ok();
        let mut take = |n: usize| -> Option<Vec<f64>> { (0..n).map(|_| f()).collect() };
        let t_s = take(1)?[0];
        let arr4 = |v: Vec<f64>| [v[0], v[1], v[2], v[3]];
        let arr3 = |v: Vec<f64>| [v[0], v[1], v[2]];
        let q = arr4(take(4)?);
        let omega_rad_s = arr3(take(3)?);
        let q_d = arr4(take(4)?);
        let omega_d_rad_s = arr3(take(3)?);
        let q_err = arr4(take(4)?);
        let omega_e_rad_s = arr3(take(3)?);
        let torque_nm = arr3(take(3)?);
        let zeta_hat_nm = arr3(take(3)?);
        let disturbance_nm = arr3(take(3)?);
        let flags = cols.next()?.parse().ok()?;
        let mut z = || cols.next()?.parse::<f64>().ok();
        let zeta_nm = [z()?, z()?, z()?];
        if cols.next().is_some() {
            return None;
        }
        Some(TickRecord {
            tick,
            t_s,
            q,
            omega_rad_s,
            q_d,
            omega_d_rad_s,
            q_err,
            omega_e_rad_s,
            torque_nm,
            zeta_hat_nm,
            disturbance_nm,
            flags,
            zeta_nm,
        })
    }

    /// Whether the row has its controller columns (a row written without `Torque(k)` has NaN
    /// there).
    #[must_use]
    pub fn has_torque(&self) -> bool {
        !self.torque_nm.iter().any(|v| v.is_nan())
    }
}

/// The row of a tick whose `Torque` never came: the State's columns, ω_d from the reference
/// (it depends on t only), NaN where the controller's values belong.
#[must_use]
pub fn record_without_torque(config: &Config, state: &State) -> TickRecord {
    let nan3 = [f64::NAN; 3];
    TickRecord {
        tick: state.header.tick,
        t_s: state.t_s,
        q: state.true_q,
        omega_rad_s: state.true_omega_rad_s,
        q_d: [f64::NAN; 4],
        omega_d_rad_s: config.reference.omega_d(state.t_s),
        q_err: [f64::NAN; 4],
        omega_e_rad_s: nan3,
        torque_nm: nan3,
        zeta_hat_nm: nan3,
        disturbance_nm: state.disturbance_nm,
        flags: state.header.flags & !(flags::END_OF_RUN | flags::REPLICA_BITS),
        zeta_nm: nan3,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use adrc_common::ticks_csv;

    #[test]
    fn row_has_one_value_per_header_column_and_round_trips() {
        let state = State {
            t_s: 0.1,
            q: [0.1, 0.2, 0.3, 0.927_361_849_549_570_4],
            omega_rad_s: [1e-20, -2.5, 3.0],
            disturbance_nm: [1e-3, 2e-3, 3e-3],
            true_q: [0.1, 0.2, 0.3, 0.927_361_849_549_570_4],
            true_omega_rad_s: [1e-20, -2.5, 3.0],
            ..State::default()
        };
        let torque = Torque {
            q_err: [1.0, 0.0, 0.0, 0.0],
            torque_nm: [std::f64::consts::PI * 1e-3, 0.0, -0.0],
            ..Torque::default()
        };
        let r = TickRecord::new(&Config::default(), &state, &torque);
        let mut buf = format!("{}\n", ticks_csv::header()).into_bytes();
        r.write_csv(&mut buf).unwrap();
        let text = String::from_utf8(buf).unwrap();
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        let row: Vec<&str> = lines.next().unwrap().split(',').collect();
        assert_eq!(header.len(), row.len());
        assert_eq!(header.len(), 36);
        let col = |name: &str| row[header.iter().position(|h| *h == name).unwrap()];
        assert_eq!(col("w1").parse::<f64>().unwrap(), 1e-20);
        assert_eq!(
            col("torque1").parse::<f64>().unwrap(),
            std::f64::consts::PI * 1e-3
        );
        assert_eq!(col("q3").parse::<f64>().unwrap(), 0.927_361_849_549_570_4);
        assert_eq!(col("flags"), "0");
        let back = TickRecord::parse_csv(text.lines().nth(1).unwrap()).unwrap();
        assert_eq!(back, r, "a row reads back bit for bit");
        assert!(back.has_torque());
        assert_eq!(TickRecord::parse_csv(&ticks_csv::header()), None);
        let line = text.lines().nth(1).unwrap();
        // (A line cut inside a number parses; only complete lines, ending with a newline,
        // are to be read back.)
        let cut = &line[..line.rfind(',').unwrap()];
        assert_eq!(TickRecord::parse_csv(cut), None, "a column short");
        assert_eq!(
            TickRecord::parse_csv(&format!("{line},1")),
            None,
            "a column too many"
        );
    }

    #[test]
    fn rows_carry_the_truth_and_true_errors_equal_the_controllers_with_an_ideal_sensor() {
        let config = Config::default();
        let mut controller_state = State {
            t_s: 0.0,
            q: [0.6, 0.0, 0.8, 0.0],
            omega_rad_s: [0.1, -0.2, 0.3],
            true_q: [0.6, 0.0, 0.8, 0.0],
            true_omega_rad_s: [0.1, -0.2, 0.3],
            ..State::default()
        };
        let q_d = quat_from_array([0.0, 1.0, 0.0, 0.0]);
        let omega_d = Vector3::new(0.05, 0.0, -0.05);
        let answer = |s: &State| {
            // What the controller does with the measured q and ω (controller/src/node.rs).
            let q_err = quaternion_error(&q_d, &s.attitude());
            let omega_e = s.omega() - reference_velocity(&q_err, &omega_d);
            Torque {
                q_d: [q_d.w, q_d.i, q_d.j, q_d.k],
                omega_d_rad_s: omega_d.into(),
                q_err: [q_err.w, q_err.i, q_err.j, q_err.k],
                omega_e_rad_s: omega_e.into(),
                ..Torque::default()
            }
        };
        let r = TickRecord::new(&config, &controller_state, &answer(&controller_state));
        let (q_err, omega_e) = r.true_errors();
        assert_eq!([q_err.w, q_err.i, q_err.j, q_err.k], r.q_err);
        assert_eq!(<[f64; 3]>::from(omega_e), r.omega_e_rad_s);
        // A biased, delayed measurement: the row keeps the truth, the true errors differ.
        controller_state.q = [1.0, 0.0, 0.0, 0.0];
        controller_state.omega_rad_s = [0.2, -0.2, 0.3];
        let r = TickRecord::new(&config, &controller_state, &answer(&controller_state));
        assert_eq!(r.q, [0.6, 0.0, 0.8, 0.0]);
        assert_eq!(r.omega_rad_s, [0.1, -0.2, 0.3]);
        let q = r.true_errors().0;
        assert_ne!([q.w, q.i, q.j, q.k], r.q_err);
    }

    #[test]
    fn header_starts_with_the_contract_columns() {
        assert!(ticks_csv::header().starts_with(
            "tick,t,q0,q1,q2,q3,w1,w2,w3,qd0,qd1,qd2,qd3,wd1,wd2,wd3,qe0,qe1,qe2,qe3,we1,we2,we3,\
             torque1,torque2,torque3,zeta_hat1,zeta_hat2,zeta_hat3,dist1,dist2,dist3,flags"
        ));
    }
}
