//! What a sweep writes: `sweep.csv` (every number in Rust's shortest round-trip form, so the
//! file loses nothing and two runs of the same sweep write the same bytes), `sweep.md` (the
//! same rows, rounded, as a table) and one figure per parameter (ISE β̃ against its values,
//! both laws on one chart).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use adrc_common::config::Law;
use adrc_figures::{render_sweep_chart, FigureError, SweepChart, SweepSeries};

use super::metrics::{
    Row, CONVERGED_QV, CONVERGED_WINDOW_S, PRE_PULSE_WINDOW_S, RECOVERY_FLOOR_QV,
};
use super::spec::{Mode, Sweep};

/// The columns of `sweep.csv`.
pub const CSV_HEADER: &str = "case,law,ise_beta_rad2_s,ise_omega_e1_rad2_per_s,\
ise_omega_e2_rad2_per_s,ise_omega_e3_rad2_per_s,max_qv_after_pulse1,max_qv_after_pulse2,\
max_qv_after_pulse3,saturated1_s,saturated2_s,saturated3_s,recovery_s,bound_violations,\
max_torque_over_m2,qv_final,converged";

/// A CSV field: quoted when it holds a comma or a quote.
fn field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// One row of `sweep.csv` (without the newline).
#[must_use]
pub fn csv_line(r: &Row) -> String {
    let mut s = format!("{},{}", field(&r.case), r.law.name());
    let mut num = |v: f64| write!(s, ",{v:?}").expect("a String takes writes");
    num(r.ise_beta);
    r.ise_omega_e.iter().for_each(|v| num(*v));
    r.max_qv_after_pulse.iter().for_each(|v| num(*v));
    r.saturated_s.iter().for_each(|v| num(*v));
    match r.recovery_s {
        Some(v) => num(v),
        None => s.push_str(",never"),
    }
    write!(s, ",{}", r.bound_violations).expect("a String takes writes");
    let mut num = |v: f64| write!(s, ",{v:?}").expect("a String takes writes");
    num(r.max_torque_over_m2);
    num(r.qv_final);
    s.push_str(if r.converged { ",yes" } else { ",no" });
    s
}

/// The whole of `sweep.csv`.
#[must_use]
pub fn csv(rows: &[Row]) -> String {
    let mut s = format!("{CSV_HEADER}\n");
    for r in rows {
        s.push_str(&csv_line(r));
        s.push('\n');
    }
    s
}

/// Four significant digits, or a dash for NaN.
fn sig(v: f64) -> String {
    if v.is_nan() {
        "—".into()
    } else if v == 0.0 {
        "0".into()
    } else if (1e-2..1e4).contains(&v.abs()) {
        let decimals = (3 - v.abs().log10().floor() as i32).max(0) as usize;
        format!("{v:.decimals$}")
    } else {
        format!("{v:.3e}")
    }
}

fn law_label(law: Law) -> &'static str {
    match law {
        Law::Adrc => "ADRC (16)",
        Law::QuaternionPd => "law (17)",
    }
}

/// The rows as a Markdown table.
#[must_use]
pub fn table(rows: &[Row]) -> String {
    let mut s = String::from(
        "| case | law | ISE β̃ (rad² s) | ISE ω_e 1 / 2 / 3 (rad²/s) | max \\|q̃_v\\| after pulse 1 / 2 / 3 \
         | saturated 1 / 2 / 3 (s) | recovery (s) | > Γ̄ | max \\|Γ\\|/M₂ | \\|q̃_v\\|(T) | converged |\n\
         |---|---|---:|---:|---:|---:|---:|---:|---:|---:|:-:|\n",
    );
    let three = |v: &[f64; 3]| format!("{} / {} / {}", sig(v[0]), sig(v[1]), sig(v[2]));
    for r in rows {
        writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            r.case.replace('|', "\\|"),
            law_label(r.law),
            sig(r.ise_beta),
            three(&r.ise_omega_e),
            three(&r.max_qv_after_pulse),
            three(&r.saturated_s),
            r.recovery_s.map_or_else(|| "never".to_string(), sig),
            r.bound_violations,
            sig(r.max_torque_over_m2),
            sig(r.qv_final),
            if r.converged { "yes" } else { "**no**" },
        )
        .expect("a String takes writes");
    }
    s
}

/// `sweep.md`: what was run (`config_file`: how to name the base configuration), the
/// definitions in one paragraph, the table.
#[must_use]
pub fn markdown(sweep: &Sweep, sweep_file: &str, config_file: &str, rows: &[Row]) -> String {
    let mode = match sweep.mode {
        Mode::OneAtATime => "one parameter at a time around the base configuration",
        Mode::Product => "every combination of the parameters' values",
    };
    let laws: Vec<&str> = sweep.laws.iter().map(|l| law_label(*l)).collect();
    let mut s = format!(
        "# Robustness sweep\n\n`sim sweep --sweep {sweep_file}` over {config_file}: {} cases \
         ({mode}), each with {}; {} runs. Definitions: docs/robustness.md.\n\n",
        sweep.cases.len(),
        laws.join(" and "),
        sweep.runs(),
    );
    s.push_str(&format!(
        "All errors are the plant's true ones. ISE as in (19)–(21). Pulse i: the pulse of axis \
         i, from its start to the next pulse's. Recovery: from the end of the last pulse until \
         |q̃_v| stays within max(2 × its largest value over the {PRE_PULSE_WINDOW_S} s before the \
         pulse, {RECOVERY_FLOOR_QV:e}). > Γ̄: ticks with a commanded |Γ_i| above the bound in \
         force. Converged: |q̃_v| < {CONVERGED_QV} over the last {CONVERGED_WINDOW_S} s.\n\n"
    ));
    s.push_str(&table(rows));
    s
}

/// Draws `ise_beta_<parameter>.png` into `dir` for each parameter: ISE β̃ against the
/// parameter's values (scaled by its `display_scale`), one series per law.
///
/// # Errors
/// [`FigureError`] of the first figure that cannot be drawn.
pub fn figures(sweep: &Sweep, rows: &[Row], dir: &Path) -> Result<Vec<PathBuf>, FigureError> {
    let laws = sweep.laws.len();
    let mut files = Vec::new();
    for p in &sweep.parameters {
        let series = sweep
            .laws
            .iter()
            .enumerate()
            .map(|(l, law)| SweepSeries {
                label: law_label(*law).to_string(),
                points: p
                    .points
                    .iter()
                    .map(|&(v, case)| (v * p.display_scale, rows[case * laws + l].ise_beta))
                    .collect(),
            })
            .collect();
        let chart = SweepChart {
            title: format!("ISE of β\u{303} (20) against {}", p.label),
            x_desc: p.label.clone(),
            y_desc: "ISE(β) [rad²·s]".into(),
            lines: sweep.mode == Mode::OneAtATime,
            series,
        };
        let name: String = p
            .name
            .chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || c == '-' {
                    c
                } else {
                    '_'
                }
            })
            .collect();
        files.push(render_sweep_chart(
            &dir.join(format!("ise_beta_{name}.png")),
            &chart,
        )?);
    }
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(case: &str, law: Law, recovery_s: Option<f64>) -> Row {
        Row {
            case: case.into(),
            law,
            ise_beta: 1.627_123_456_789,
            ise_omega_e: [24.7, 8.26, 32.0],
            max_qv_after_pulse: [1e-3, 2e-3, f64::NAN],
            saturated_s: [0.0, 0.001, 0.25],
            recovery_s,
            bound_violations: 0,
            max_torque_over_m2: 1.0,
            qv_final: 2.4e-5,
            converged: true,
        }
    }

    #[test]
    fn csv_rows_have_every_column_and_lose_no_digit() {
        let text = csv(&[
            row("nominal", Law::Adrc, Some(0.125)),
            row("a=1 b,2", Law::QuaternionPd, None),
        ]);
        let lines: Vec<&str> = text.lines().collect();
        let columns = CSV_HEADER.split(',').count();
        assert_eq!(lines[1].split(',').count(), columns);
        assert!(lines[1].starts_with("nominal,adrc,1.627123456789,24.7,8.26,32.0,0.001,0.002,NaN,"));
        assert!(
            lines[1].ends_with(",0.125,0,1.0,2.4e-5,yes"),
            "{}",
            lines[1]
        );
        assert!(lines[2].starts_with("\"a=1 b,2\",quaternion-pd,"));
        assert!(lines[2].contains(",never,"));
    }

    #[test]
    fn the_table_rounds_and_marks_what_did_not_converge() {
        let mut r = row("x", Law::Adrc, None);
        r.converged = false;
        let t = table(&[r]);
        assert!(
            t.contains("| x | ADRC (16) | 1.627 | 24.70 / 8.260 / 32.00 |"),
            "{t}"
        );
        assert!(t.contains("| never |") && t.contains("**no**"), "{t}");
        assert_eq!(sig(2.4e-5), "2.400e-5");
    }
}
