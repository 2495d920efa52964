//! Synthetic run directories for the tests and the demo example.
//!
//! A small rigid-body simulation of the paper's Section 5 scenario
//! (Crazyflie inertia, the paper's ω_d, Γ_d and initial attitude, torque
//! saturation) with a simple saturated PD law, plus — for `adrc` — a
//! first-order stand-in for the ESO estimate that is fed forward. It is not
//! the paper's controller, only plausible-looking data in the real format.

#![allow(dead_code)]

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

type V3 = [f64; 3];
type Q = [f64; 4];

fn qmul(a: Q, b: Q) -> Q {
    [
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ]
}

fn qconj(a: Q) -> Q {
    [a[0], -a[1], -a[2], -a[3]]
}

fn qnorm(a: Q) -> Q {
    let n = a.iter().map(|x| x * x).sum::<f64>().sqrt();
    [a[0] / n, a[1] / n, a[2] / n, a[3] / n]
}

/// q ← q + dt · ½ q ⊙ (0, ω), renormalised.
fn qstep(q: Q, w: V3, dt: f64) -> Q {
    let d = qmul(q, [0.0, w[0], w[1], w[2]]);
    qnorm([
        q[0] + 0.5 * dt * d[0],
        q[1] + 0.5 * dt * d[1],
        q[2] + 0.5 * dt * d[2],
        q[3] + 0.5 * dt * d[3],
    ])
}

fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// Smooth unit pulse of width 0.25 s starting at 0.
fn pulse(t: f64) -> f64 {
    let s = |x: f64| 1.0 / (1.0 + (-x / 0.01).exp());
    s(t) - s(t - 0.25)
}

/// The paper's external disturbance Γ_d(t) [N·m].
pub fn disturbance(t: f64) -> V3 {
    let e = 1.0 + (-(0.5 * t).sin() * (0.3 * t).sin()).exp();
    let p = 7.0 * (pulse(t - 2.5) - pulse(t - 5.0) - pulse(t - 7.5));
    [
        (e * (0.1 * t).cos() + p) * 1e-3,
        (-e * (0.2 * t).cos() + p) * 1e-3,
        ((0.3 * t).cos() + p) * 1e-3,
    ]
}

/// Header of the synthetic ticks.csv (the documented columns, plus one
/// extra trailing column that the loader must ignore).
pub const HEADER: &str = "tick,t,q0,q1,q2,q3,w1,w2,w3,qd0,qd1,qd2,qd3,wd1,wd2,wd3,\
qe0,qe1,qe2,qe3,we1,we2,we3,torque1,torque2,torque3,zeta_hat1,zeta_hat2,zeta_hat3,\
dist1,dist2,dist3,flags,zeta1,zeta2,zeta3,extra_debug";

/// Actuator bounds Γ̄ [N·m].
pub const LIMITS: V3 = [9.6e-3, 9.6e-3, 4.9e-3];

/// Writes `ticks.csv` and `summary.json` for `law` ("adrc" or
/// "quaternion-pd") into `dir`, simulating `duration` seconds at step `dt`.
pub fn write_run(dir: &Path, law: &str, duration: f64, dt: f64) {
    std::fs::create_dir_all(dir).expect("create run dir");
    let adrc = law == "adrc";
    let j = [1.09e-5, 1.10e-5, 2.11e-5];
    let (kp, kd) = ([2.2e-3, 2.2e-3, 4.0e-3], [2.4e-4, 2.4e-4, 4.5e-4]);
    let mut q: Q = qnorm([-0.36, 0.56, -0.39, -0.62]);
    let mut qd: Q = [1.0, 0.0, 0.0, 0.0];
    let mut w: V3 = [0.0; 3];
    let mut zeta_hat: V3 = [0.0; 3];
    let steps = (duration / dt).round() as usize;
    let (mut ise_beta, mut ise_we) = (0.0, [0.0; 3]);
    let mut csv = String::with_capacity(400 * (steps + 2));
    csv.push_str(HEADER);
    csv.push('\n');
    for k in 0..=steps {
        let t = k as f64 * dt;
        let wd = [
            0.1 * (2.0 * t).sin(),
            0.1 * (0.5 * t).sin(),
            -0.1 * (0.2 * t).sin(),
        ];
        let mut qe = qmul(qconj(qd), q);
        if qe[0] < 0.0 {
            qe = [-qe[0], -qe[1], -qe[2], -qe[3]];
        }
        let we = [w[0] - wd[0], w[1] - wd[1], w[2] - wd[2]];
        let dist = disturbance(t);
        let gyro = cross(w, [j[0] * w[0], j[1] * w[1], j[2] * w[2]]);
        let zeta = [dist[0] - gyro[0], dist[1] - gyro[1], dist[2] - gyro[2]];
        let mut torque = [0.0; 3];
        let mut flags = 0u32;
        for i in 0..3 {
            let ff = if adrc { zeta_hat[i] } else { 0.0 };
            let u = -kp[i] * qe[i + 1] - kd[i] * we[i] - ff;
            torque[i] = u.clamp(-LIMITS[i], LIMITS[i]);
            if torque[i] != u {
                flags |= 1 << i;
            }
        }
        let beta = 2.0 * qe[0].clamp(-1.0, 1.0).acos();
        ise_beta += beta * beta * dt;
        for i in 0..3 {
            ise_we[i] += we[i] * we[i] * dt;
        }
        let zh = if adrc { zeta_hat } else { [0.0; 3] };
        let _ = write!(csv, "{k},{t}");
        for v in q
            .iter()
            .chain(&w)
            .chain(&qd)
            .chain(&wd)
            .chain(&qe)
            .chain(&we)
        {
            let _ = write!(csv, ",{v}");
        }
        for v in torque.iter().chain(&zh).chain(&dist) {
            let _ = write!(csv, ",{v}");
        }
        let _ = write!(csv, ",{flags}");
        for v in &zeta {
            let _ = write!(csv, ",{v}");
        }
        csv.push_str(",0\n");

        // Advance the plant, the desired attitude and the "ESO".
        for i in 0..3 {
            let wdot = (torque[i] + zeta[i]) / j[i];
            w[i] += dt * wdot;
            zeta_hat[i] += dt * 60.0 * (zeta[i] - zeta_hat[i]);
        }
        q = qstep(q, w, dt);
        qd = qstep(qd, wd, dt);
    }
    std::fs::write(dir.join("ticks.csv"), csv).expect("write ticks.csv");
    let summary = format!(
        "{{\n  \"law\": \"{law}\",\n  \"ticks\": {},\n  \"period_s\": {dt},\n  \
         \"ise_beta\": {ise_beta},\n  \"ise_omega_e\": [{}, {}, {}],\n  \
         \"torque_limit_nm\": [{}, {}, {}],\n  \"git_rev\": \"synthetic\",\n  \
         \"observer\": {{ \"bandwidth\": 60.0 }}\n}}\n",
        steps + 1,
        ise_we[0],
        ise_we[1],
        ise_we[2],
        LIMITS[0],
        LIMITS[1],
        LIMITS[2],
    );
    std::fs::write(dir.join("summary.json"), summary).expect("write summary.json");
}

/// A unique, empty directory under the system temp dir, removed on drop.
pub struct TempDir(pub PathBuf);

impl TempDir {
    /// Creates `<tmp>/adrc-figures-<tag>-<pid>-<nanos>-<n>`.
    pub fn new(tag: &str) -> Self {
        use std::sync::atomic::{AtomicUsize, Ordering};
        static N: AtomicUsize = AtomicUsize::new(0);
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos())
            .unwrap_or(0);
        let path = std::env::temp_dir().join(format!(
            "adrc-figures-{tag}-{}-{nanos}-{}",
            std::process::id(),
            N.fetch_add(1, Ordering::Relaxed)
        ));
        std::fs::create_dir_all(&path).expect("create temp dir");
        TempDir(path)
    }

    /// The directory.
    pub fn path(&self) -> &Path {
        &self.0
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}
