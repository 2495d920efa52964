//! Loading a run directory (`ticks.csv` + `summary.json`) into a [`Run`].

use std::collections::HashMap;
use std::path::Path;

use serde_json::Value;

use crate::FigureError;

/// File name of the per-tick log inside a run directory.
pub const TICKS_FILE: &str = "ticks.csv";
/// File name of the run summary inside a run directory.
pub const SUMMARY_FILE: &str = "summary.json";

/// One simulation run, as read from a run directory by [`load_run`].
///
/// All per-tick series have the same length as [`Run::t`]. Quaternions are
/// scalar-first (`[q0, q1, q2, q3]`); three-vectors are indexed by body axis
/// (`[x1, x2, x3]`). Torques and disturbances are in N·m, angular rates in
/// rad/s, as in the CSV. Non-finite values (`NaN`, `inf`) are kept as they
/// are; the figures skip them.
#[derive(Debug, Clone, PartialEq)]
pub struct Run {
    /// Control law name from `summary.json` (`"adrc"` or `"quaternion-pd"`).
    pub law: String,
    /// Tick index `k` of each row (`tick` column).
    pub tick: Vec<u64>,
    /// Time of each row, t, in s (`t` column).
    pub t: Vec<f64>,
    /// Attitude quaternion q, scalar first (`q0..q3`).
    pub q: [Vec<f64>; 4],
    /// Body angular velocity ω [rad/s] (`w1..w3`).
    pub w: [Vec<f64>; 3],
    /// Desired quaternion q_d, scalar first (`qd0..qd3`).
    pub qd: [Vec<f64>; 4],
    /// Desired angular velocity ω_d [rad/s] (`wd1..wd3`).
    pub wd: [Vec<f64>; 3],
    /// Quaternion error q̃ = q_d⁻¹ ⊙ q, scalar first (`qe0..qe3`).
    pub qe: [Vec<f64>; 4],
    /// Angular velocity error ω_e [rad/s] (`we1..we3`).
    pub we: [Vec<f64>; 3],
    /// Commanded control torque Γ [N·m] (`torque1..torque3`).
    pub torque: [Vec<f64>; 3],
    /// ESO estimate ζ̂ of the total disturbance [N·m] (`zeta_hat1..3`);
    /// zero for the quaternion-PD law.
    pub zeta_hat: [Vec<f64>; 3],
    /// External disturbance torque Γ_d [N·m] (`dist1..dist3`).
    pub dist: [Vec<f64>; 3],
    /// True total disturbance ζ of eq. (12) [N·m] (`zeta1..zeta3`).
    pub zeta: [Vec<f64>; 3],
    /// Per-tick status flags (`flags` column).
    pub flags: Vec<u32>,
    /// `ticks` from `summary.json`.
    pub ticks: u64,
    /// `period_s` from `summary.json`: control period, in s.
    pub period_s: f64,
    /// `ise_beta` from `summary.json`: ISE of the error angle β̃, eq. (20)
    /// [rad²·s]. `NaN` when the summary holds `null`.
    pub ise_beta: f64,
    /// `ise_omega_e` from `summary.json`: ISE of ω_e1..3, eq. (21)
    /// [rad²/s]. `NaN` entries where the summary holds `null`.
    pub ise_omega_e: [f64; 3],
    /// `torque_limit_nm` from `summary.json`: actuator bounds Γ̄ [N·m].
    /// `NaN` entries where the summary holds `null`.
    pub torque_limit_nm: [f64; 3],
}

impl Run {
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

/// Every column that [`load_run`] requires, in the documented order (the contract of
/// `adrc_common::ticks_csv`).
pub const REQUIRED_COLUMNS: [&str; 36] = adrc_common::ticks_csv::COLUMNS;

/// The floating-point columns, in the order in which [`parse_ticks`] stores them: all but
/// `tick` and `flags`.
fn f64_columns() -> impl Iterator<Item = &'static str> {
    REQUIRED_COLUMNS
        .into_iter()
        .filter(|c| !matches!(*c, "tick" | "flags"))
}

/// Reads `dir/ticks.csv` and `dir/summary.json` into a [`Run`].
///
/// CSV columns are located by header name, so their order does not matter
/// and extra columns are ignored; every column in [`REQUIRED_COLUMNS`] must
/// be present. Blank lines are skipped. Floats are parsed with
/// [`str::parse::<f64>`] (so `NaN` and `inf` are accepted), `tick` as `u64`
/// and `flags` as `u32`.
///
/// In `summary.json` the fields `law` (string), `ticks` (non-negative
/// integer), `period_s`, `ise_beta` (numbers), `ise_omega_e` and
/// `torque_limit_nm` (arrays of 3 numbers) are required; any other field is
/// ignored. A `null` where a float is expected is read as `NaN` (this is how
/// `serde_json` writes a non-finite float).
///
/// # Errors
/// A [`FigureError`] naming the file — and for CSV problems the line and
/// column — when a file is missing, unreadable or malformed.
pub fn load_run(dir: &Path) -> Result<Run, FigureError> {
    let ticks_path = dir.join(TICKS_FILE);
    let summary_path = dir.join(SUMMARY_FILE);
    let csv_text = read_text(&ticks_path)?;
    let json_text = read_text(&summary_path)?;
    let summary = parse_summary(&json_text, &summary_path)?;
    let ticks = parse_ticks(&csv_text, &ticks_path)?;

    let mut cols = ticks.f64_cols.into_iter();
    let mut next = || cols.next().unwrap_or_default();
    let t = next();
    let q = [next(), next(), next(), next()];
    let w = [next(), next(), next()];
    let qd = [next(), next(), next(), next()];
    let wd = [next(), next(), next()];
    let qe = [next(), next(), next(), next()];
    let we = [next(), next(), next()];
    let torque = [next(), next(), next()];
    let zeta_hat = [next(), next(), next()];
    let dist = [next(), next(), next()];
    let zeta = [next(), next(), next()];

    Ok(Run {
        law: summary.law,
        tick: ticks.tick,
        t,
        q,
        w,
        qd,
        wd,
        qe,
        we,
        torque,
        zeta_hat,
        dist,
        zeta,
        flags: ticks.flags,
        ticks: summary.ticks,
        period_s: summary.period_s,
        ise_beta: summary.ise_beta,
        ise_omega_e: summary.ise_omega_e,
        torque_limit_nm: summary.torque_limit_nm,
    })
}

fn read_text(path: &Path) -> Result<String, FigureError> {
    std::fs::read_to_string(path).map_err(|source| FigureError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// The parsed CSV columns.
struct Ticks {
    /// One vector per entry of [`f64_columns`], in that order.
    f64_cols: Vec<Vec<f64>>,
    tick: Vec<u64>,
    flags: Vec<u32>,
}

/// A required column: its name and 0-based position in the header.
#[derive(Clone, Copy)]
struct Col {
    name: &'static str,
    index: usize,
}

fn parse_ticks(text: &str, path: &Path) -> Result<Ticks, FigureError> {
    let mut lines = text
        .split('\n')
        .enumerate()
        .map(|(i, l)| (i + 1, l.strip_suffix('\r').unwrap_or(l)));
    let header = loop {
        match lines.next() {
            None => {
                return Err(FigureError::EmptyFile {
                    path: path.to_path_buf(),
                })
            }
            Some((_, l)) if l.trim().is_empty() => continue,
            Some((_, l)) => break l,
        }
    };
    // A UTF-8 byte-order mark would otherwise stick to the first name.
    let header = header.strip_prefix('\u{feff}').unwrap_or(header);

    let mut positions: HashMap<&str, usize> = HashMap::new();
    for (index, name) in header.split(',').map(str::trim).enumerate() {
        if let Some(&first) = positions.get(name) {
            if REQUIRED_COLUMNS.contains(&name) {
                return Err(FigureError::DuplicateColumn {
                    path: path.to_path_buf(),
                    column: name.to_string(),
                    first: first + 1,
                    second: index + 1,
                });
            }
        } else {
            positions.insert(name, index);
        }
    }
    let locate = |name: &'static str| -> Result<Col, FigureError> {
        positions
            .get(name)
            .map(|&index| Col { name, index })
            .ok_or_else(|| FigureError::MissingColumn {
                path: path.to_path_buf(),
                column: name.to_string(),
            })
    };
    // Report the first missing column in the documented order.
    for name in REQUIRED_COLUMNS {
        locate(name)?;
    }
    let f64_cols: Vec<Col> = f64_columns().map(locate).collect::<Result<_, _>>()?;
    let tick_col = locate("tick")?;
    let flags_col = locate("flags")?;
    // The column that needs the most fields, for the short-row check.
    let widest = f64_cols
        .iter()
        .chain([&tick_col, &flags_col])
        .copied()
        .max_by_key(|c| c.index)
        .unwrap_or(tick_col);

    let capacity = text.len() / 400 + 1;
    let mut out = Ticks {
        f64_cols: vec![Vec::with_capacity(capacity); f64_cols.len()],
        tick: Vec::with_capacity(capacity),
        flags: Vec::with_capacity(capacity),
    };
    let mut fields: Vec<&str> = Vec::with_capacity(64);
    for (line_no, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        fields.clear();
        fields.extend(line.split(','));
        if fields.len() <= widest.index {
            // Name the first required column that the row does not reach.
            let missing = f64_cols
                .iter()
                .chain([&tick_col, &flags_col])
                .filter(|c| c.index >= fields.len())
                .min_by_key(|c| c.index)
                .copied()
                .unwrap_or(widest);
            return Err(FigureError::ShortRow {
                path: path.to_path_buf(),
                line: line_no,
                found: fields.len(),
                column: missing.name.to_string(),
                position: missing.index + 1,
            });
        }
        let bad = |col: Col, expected: &'static str| FigureError::BadValue {
            path: path.to_path_buf(),
            line: line_no,
            column: col.name.to_string(),
            position: col.index + 1,
            value: fields[col.index].trim().to_string(),
            expected,
        };
        for (col, dst) in f64_cols.iter().zip(out.f64_cols.iter_mut()) {
            let v = fields[col.index]
                .trim()
                .parse::<f64>()
                .map_err(|_| bad(*col, "a floating-point number"))?;
            dst.push(v);
        }
        out.tick.push(
            fields[tick_col.index]
                .trim()
                .parse::<u64>()
                .map_err(|_| bad(tick_col, "a non-negative integer (u64)"))?,
        );
        out.flags.push(
            fields[flags_col.index]
                .trim()
                .parse::<u32>()
                .map_err(|_| bad(flags_col, "a non-negative integer (u32)"))?,
        );
    }
    if out.tick.is_empty() {
        return Err(FigureError::NoRows {
            path: path.to_path_buf(),
        });
    }
    Ok(out)
}

/// The fields of `summary.json` that the figures use.
struct Summary {
    law: String,
    ticks: u64,
    period_s: f64,
    ise_beta: f64,
    ise_omega_e: [f64; 3],
    torque_limit_nm: [f64; 3],
}

fn parse_summary(text: &str, path: &Path) -> Result<Summary, FigureError> {
    let value: Value = serde_json::from_str(text).map_err(|source| FigureError::Json {
        path: path.to_path_buf(),
        source,
    })?;
    let bad = |field: &str, problem: &str| FigureError::BadSummaryField {
        path: path.to_path_buf(),
        field: field.to_string(),
        problem: problem.to_string(),
    };
    let obj = value
        .as_object()
        .ok_or_else(|| bad("<root>", "the document must be a JSON object"))?;
    let get = |field: &str| obj.get(field).ok_or_else(|| bad(field, "missing"));

    let law = get("law")?
        .as_str()
        .ok_or_else(|| bad("law", "expected a string"))?
        .to_string();
    let ticks = get("ticks")?
        .as_u64()
        .ok_or_else(|| bad("ticks", "expected a non-negative integer"))?;
    let number = |field: &str, v: &Value| -> Result<f64, FigureError> {
        match v {
            Value::Null => Ok(f64::NAN),
            Value::Number(n) => n.as_f64().ok_or_else(|| bad(field, "number out of range")),
            _ => Err(bad(field, "expected a number (or null)")),
        }
    };
    let triple = |field: &str| -> Result<[f64; 3], FigureError> {
        let shape = "expected an array of 3 numbers";
        let arr = get(field)?.as_array().ok_or_else(|| bad(field, shape))?;
        if arr.len() != 3 {
            return Err(bad(
                field,
                &format!("{shape}, found an array of {}", arr.len()),
            ));
        }
        let mut out = [0.0; 3];
        for (i, (dst, v)) in out.iter_mut().zip(arr).enumerate() {
            *dst = number(&format!("{field}[{i}]"), v)?;
        }
        Ok(out)
    };
    Ok(Summary {
        law,
        ticks,
        period_s: number("period_s", get("period_s")?)?,
        ise_beta: number("ise_beta", get("ise_beta")?)?,
        ise_omega_e: triple("ise_omega_e")?,
        torque_limit_nm: triple("torque_limit_nm")?,
    })
}
