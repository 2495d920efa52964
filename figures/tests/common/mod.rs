//! Synthetic run directories for the tests and the demo example.
//!
//! A small rigid-body simulation of the paper's Section 5 scenario
//! (Crazyflie inertia, the paper's ω_d, Γ_d and initial attitude, torque
//! saturation) with a simple saturated PD law, plus — for `adrc` — a
//! first-order stand-in for the ESO estimate that is fed forward. It is not
//! the paper's controller, only plausible-looking data.

#![allow(dead_code)]

use std::path::{Path, PathBuf};

use adrc_figures::{Run, RunInfo, Sample};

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

/// Actuator bounds Γ̄ [N·m].
pub const LIMITS: V3 = [9.6e-3, 9.6e-3, 4.9e-3];

/// A run of `law` ("adrc" or "quaternion-pd"), simulating `duration` seconds
/// at step `dt`.
pub fn synthetic_run(law: &str, duration: f64, dt: f64) -> Run {
    let adrc = law == "adrc";
    let j = [1.09e-5, 1.10e-5, 2.11e-5];
    let (kp, kd) = ([2.2e-3, 2.2e-3, 4.0e-3], [2.4e-4, 2.4e-4, 4.5e-4]);
    let mut q: Q = qnorm([-0.36, 0.56, -0.39, -0.62]);
    let mut qd: Q = [1.0, 0.0, 0.0, 0.0];
    let mut w: V3 = [0.0; 3];
    let mut zeta_hat: V3 = [0.0; 3];
    let steps = (duration / dt).round() as usize;
    let (mut ise_beta, mut ise_we) = (0.0, [0.0; 3]);
    let mut samples = Vec::with_capacity(steps + 1);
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
        samples.push(Sample {
            tick: k as u64,
            t_s: t,
            q,
            w_rad_s: w,
            qd,
            wd_rad_s: wd,
            qe,
            we_rad_s: we,
            torque_nm: torque,
            zeta_hat_nm: zh,
            dist_nm: dist,
            zeta_nm: zeta,
            flags,
        });

        // Advance the plant, the desired attitude and the "ESO".
        for i in 0..3 {
            let wdot = (torque[i] + zeta[i]) / j[i];
            w[i] += dt * wdot;
            zeta_hat[i] += dt * 60.0 * (zeta[i] - zeta_hat[i]);
        }
        q = qstep(q, w, dt);
        qd = qstep(qd, wd, dt);
    }
    let info = RunInfo {
        law: law.to_string(),
        ticks: steps as u64 + 1,
        period_s: dt,
        ise_beta,
        ise_omega_e: ise_we,
        torque_limit_nm: LIMITS,
    };
    Run::from_samples(info, samples)
}

/// Writes a `summary.json` of `run` into `dir`, with fields the figures do
/// not use beside those they do.
pub fn write_summary(dir: &Path, run: &Run) {
    std::fs::create_dir_all(dir).expect("create run dir");
    let summary = format!(
        "{{\n  \"law\": \"{}\",\n  \"ticks\": {},\n  \"period_s\": {:?},\n  \
         \"ise_beta\": {:?},\n  \"ise_omega_e\": [{:?}, {:?}, {:?}],\n  \
         \"torque_limit_nm\": [{:?}, {:?}, {:?}],\n  \"git_rev\": \"synthetic\",\n  \
         \"observer\": {{ \"bandwidth\": 60.0 }}\n}}\n",
        run.law,
        run.ticks,
        run.period_s,
        run.ise_beta,
        run.ise_omega_e[0],
        run.ise_omega_e[1],
        run.ise_omega_e[2],
        run.torque_limit_nm[0],
        run.torque_limit_nm[1],
        run.torque_limit_nm[2],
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
