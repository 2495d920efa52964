//! Reading what a run wrote: log tails, JSON, CSV rows, and `ticks.csv` as typed rows with the
//! attitude error of each, read strictly so that a malformed output fails the test.

use std::fs;
use std::path::Path;

/// The last `n` lines of a file (or why it cannot be read).
#[must_use]
pub fn tail(path: &Path, n: usize) -> String {
    match fs::read(path) {
        Ok(bytes) => {
            let text = String::from_utf8_lossy(&bytes);
            let lines: Vec<&str> = text.lines().collect();
            lines[lines.len().saturating_sub(n)..].join("\n")
        }
        Err(e) => format!("<cannot read: {e}>"),
    }
}

/// Reads and parses a JSON file.
#[must_use]
pub fn read_json(path: &Path) -> serde_json::Value {
    let text =
        fs::read_to_string(path).unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{} is not JSON: {e}", path.display()))
}

/// Data rows of a `ticks.csv` (the header excluded), split at commas.
#[must_use]
pub fn csv_rows(path: &Path) -> (String, Vec<Vec<String>>) {
    let text =
        fs::read_to_string(path).unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    let mut lines = text.lines();
    let header = lines.next().unwrap_or_default().to_string();
    let rows = lines
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    (header, rows)
}

// ---------------------------------------------------------------------------------------------
// Additions for the fault-injection and bad-input suites (tests/tests/faults.rs, bad_input.rs).

/// Flag bits of `ticks.csv` (`common/src/flags.rs`) the fault checks read.
pub mod flag {
    #[allow(unused_imports)]
    pub use adrc_common::flags::{
        DEADLINE_MISSED, DEGRADED, FAILSAFE, SCHEDULE_SLIPPED, TORQUE_HELD,
    };
}

/// One data row of `ticks.csv`, typed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickRow {
    /// Line number in the file (1-based; the header is line 1).
    pub line: usize,
    /// k.
    pub tick: u64,
    /// Which plant run the row belongs to: 0, then +1 each time the ticks start over (a
    /// restarted plant begins a new epoch at tick 0).
    pub segment: usize,
    /// q(k).
    pub q: [f64; 4],
    /// ω(k).
    pub w: [f64; 3],
    /// q_d(k) (NaN without torque).
    pub qd: [f64; 4],
    /// q̃(k) (NaN without torque).
    pub qe: [f64; 4],
    /// Γ(k) commanded (NaN without torque).
    pub torque: [f64; 3],
    /// `state.flags | torque.flags`.
    pub flags: u32,
}

impl TickRow {
    /// `Torque(k)` reached the monitor (the controller columns are not NaN).
    #[must_use]
    pub fn has_torque(&self) -> bool {
        self.torque.iter().all(|v| !v.is_nan())
    }

    /// |q̃_v|, NaN without torque.
    #[must_use]
    pub fn qv_norm(&self) -> f64 {
        (self.qe[1] * self.qe[1] + self.qe[2] * self.qe[2] + self.qe[3] * self.qe[3]).sqrt()
    }
}

/// |q̃_v| of every row, also of the rows without a torque (whose controller columns, q_d and q̃
/// included, are NaN): there q_d is interpolated linearly (then normalised) between the nearest
/// rows of the same plant run that have one — q_d turns at |ω_d| ≤ 0.18 rad/s, smoothly, so
/// over a 300 ms outage the interpolation is off by far less than 1e-3 — and q̃ = q_d* ⊗ q (6).
/// NaN where no row of the run has a q_d.
#[must_use]
pub fn attitude_errors(rows: &[TickRow]) -> Vec<f64> {
    use adrc_common::attitude::{quat_from_array, quaternion_error};
    let known = |r: &TickRow| r.qd.iter().all(|v| v.is_finite());
    let mut out = vec![f64::NAN; rows.len()];
    let mut prev: Option<usize> = None;
    for i in 0..rows.len() {
        let r = &rows[i];
        if r.has_torque() && r.qe.iter().all(|v| v.is_finite()) {
            out[i] = r.qv_norm();
            prev = Some(i);
            continue;
        }
        if prev.is_some_and(|p| rows[p].segment != r.segment) {
            prev = None;
        }
        let next = rows[i..]
            .iter()
            .position(|n| n.segment == r.segment && known(n))
            .map(|j| i + j);
        let qd = match (prev, next) {
            (Some(a), Some(b)) => {
                let (ka, kb) = (rows[a].tick as f64, rows[b].tick as f64);
                let w = if kb > ka {
                    (r.tick as f64 - ka) / (kb - ka)
                } else {
                    0.0
                };
                let (qa, qb) = (quat_from_array(rows[a].qd), quat_from_array(rows[b].qd));
                (qa * (1.0 - w) + qb * w).normalize()
            }
            (Some(a), None) => quat_from_array(rows[a].qd),
            (None, Some(b)) => quat_from_array(rows[b].qd),
            (None, None) => continue,
        };
        let e = quaternion_error(&qd, &quat_from_array(r.q).normalize());
        out[i] = e.imag().norm();
    }
    out
}

/// Reads a `ticks.csv` and checks that it is well formed: exactly one header (the monitor's
/// [`adrc_common::ticks_csv::COLUMNS`]), every line complete (all 36 columns, each a number,
/// the last one ended by a newline) — the checks of the workspace's one reader,
/// `adrc_log::ticks_csv::read_ticks` — and ticks strictly increasing within a plant run, a
/// tick that goes back only to 0 (a new plant run). Panics naming the line otherwise.
#[must_use]
pub fn read_ticks(path: &Path) -> Vec<TickRow> {
    let records = adrc_log::ticks_csv::read_ticks(path).unwrap_or_else(|e| panic!("{e}"));
    let mut rows: Vec<TickRow> = Vec::with_capacity(records.len());
    for (i, r) in records.iter().enumerate() {
        // The reader refuses any line that is not a row, so row i is line i + 2.
        let line = i + 2;
        let tick = r.tick;
        let segment = match rows.last() {
            None => 0,
            Some(p) if tick > p.tick => p.segment,
            Some(p) if tick == 0 => p.segment + 1,
            Some(p) => panic!(
                "{} line {line}: tick {tick} after tick {} (ticks must increase; only a new \
                 plant run starts again at 0)",
                path.display(),
                p.tick
            ),
        };
        rows.push(TickRow {
            line,
            tick,
            segment,
            q: r.q,
            w: r.omega_rad_s,
            qd: r.q_d,
            qe: r.q_err,
            torque: r.torque_nm,
            flags: r.flags,
        });
    }
    rows
}
/// The longest run of consecutive ticks in `ticks` (ascending).
#[must_use]
pub fn longest_run(ticks: &[u64]) -> u64 {
    let (mut best, mut run) = (0, 0);
    for (i, &k) in ticks.iter().enumerate() {
        run = if i > 0 && ticks[i - 1] + 1 == k {
            run + 1
        } else {
            1
        };
        best = best.max(run);
    }
    best
}

/// The `summary.json` fields `sim` writes that depend only on the trajectory: a lockstep run's
/// monitor must report the same values as the in-process reference.
pub const TRAJECTORY_FIELDS: &[&str] = &[
    "law",
    "ticks",
    "period_s",
    "ise_beta",
    "ise_omega_e",
    "qv_norm_final",
    "qv_norm_at_0_5s",
    "max_abs_torque_nm",
    "torque_limit_nm",
    "torque_bound_violations",
    "deadline_misses",
    "failsafe_ticks",
    "degraded_ticks",
];
