//! The run-level values of a run directory's `summary.json` ([`RunInfo`]), for redrawing the
//! figures of a run that is on disk. Read leniently — only the fields the figures use, any
//! other field ignored, `null` (serde_json's non-finite float) as `NaN` — so that the summary
//! of a diverged or partial run still draws.

use std::path::Path;

use serde_json::Value;

use crate::{FigureError, RunInfo};

/// File name of the run summary inside a run directory.
pub const SUMMARY_FILE: &str = "summary.json";

/// Reads `dir/summary.json` into a [`RunInfo`].
///
/// The fields `law` (string), `ticks` (non-negative integer), `period_s`, `ise_beta`
/// (numbers), `ise_omega_e` and `torque_limit_nm` (arrays of 3 numbers) are required; any
/// other field is ignored. A `null` where a float is expected is read as `NaN`.
///
/// # Errors
/// A [`FigureError`] naming the file (and the field) when it is missing, unreadable or
/// malformed.
pub fn read_summary(dir: &Path) -> Result<RunInfo, FigureError> {
    let path = dir.join(SUMMARY_FILE);
    let text = std::fs::read_to_string(&path).map_err(|source| FigureError::Io {
        path: path.clone(),
        source,
    })?;
    parse_summary(&text, &path)
}

/// Parses the text of a `summary.json` (`path` only names it in errors); see [`read_summary`].
///
/// # Errors
/// [`FigureError::Json`] or [`FigureError::BadSummaryField`].
pub fn parse_summary(text: &str, path: &Path) -> Result<RunInfo, FigureError> {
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
    Ok(RunInfo {
        law,
        ticks,
        period_s: number("period_s", get("period_s")?)?,
        ise_beta: number("ise_beta", get("ise_beta")?)?,
        ise_omega_e: triple("ise_omega_e")?,
        torque_limit_nm: triple("torque_limit_nm")?,
    })
}
