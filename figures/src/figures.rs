//! The paper's figures 3–8, built from [`Run`]s.

use std::path::{Path, PathBuf};

use crate::plot::{
    bar_figure, time_figure, BarChart, BarGroup, Column, Line, TimePanel, AXIS_COLORS, C_BLACK,
    C_BLUE, C_GREY, C_ORANGE, C_RED,
};
use crate::{FigureError, Run};

/// Pixel size of a single-run figure with two panels (Figs. 3, 4).
pub const SIZE_TWO_PANELS: (u32, u32) = (1400, 1000);
/// Pixel size of a single-run figure with three panels (Figs. 5, 6).
pub const SIZE_THREE_PANELS: (u32, u32) = (1400, 1350);
/// Pixel size of a side-by-side comparison with two panel rows.
pub const SIZE_COMPARE_TWO: (u32, u32) = (2400, 1050);
/// Pixel size of a side-by-side comparison with three panel rows.
pub const SIZE_COMPARE_THREE: (u32, u32) = (2400, 1400);
/// Pixel size of the ISE bar chart of β̃ (Fig. 7).
pub const SIZE_FIG7: (u32, u32) = (1100, 800);
/// Pixel size of the grouped ISE bar chart of ω_e (Fig. 8).
pub const SIZE_FIG8: (u32, u32) = (1400, 850);

/// File names written by [`render_run`], in the returned order.
pub const RUN_FILES: [&str; 4] = [
    "fig3_quaternion.png",
    "fig4_angular_velocity.png",
    "fig5_disturbance.png",
    "fig6_torque.png",
];

/// File names written by [`render_comparison`], in the returned order.
pub const COMPARISON_FILES: [&str; 5] = [
    "compare_fig3_quaternion.png",
    "compare_fig4_angular_velocity.png",
    "compare_fig6_torque.png",
    "fig7_ise_beta.png",
    "fig8_ise_omega_e.png",
];

/// N·m → mN·m (torques are O(10⁻³) N·m, which reads badly on tick labels).
const TO_MILLI: f64 = 1e3;

/// Subscript digit for a 1-based index.
fn sub(i: usize) -> char {
    ['₀', '₁', '₂', '₃', '₄', '₅', '₆', '₇', '₈', '₉']
        .get(i)
        .copied()
        .unwrap_or('ₓ')
}

/// Long description of a law, matching the paper's sub-figure captions.
fn law_caption(run: &Run) -> String {
    match run.law.trim().to_ascii_lowercase().as_str() {
        "adrc" => "ADR-based attitude tracking controller (16) — adrc".to_string(),
        "quaternion-pd" => "Quaternion tracking controller (17) — quaternion-pd".to_string(),
        _ => format!("law `{}`", run.law),
    }
}

/// Short legend name of a law.
fn law_short(run: &Run) -> String {
    match run.law.trim().to_ascii_lowercase().as_str() {
        "adrc" => "adrc — law (16)".to_string(),
        "quaternion-pd" => "quaternion-pd — law (17)".to_string(),
        _ => run.law.clone(),
    }
}

fn milli(v: &[f64]) -> Vec<f64> {
    v.iter().map(|x| x * TO_MILLI).collect()
}

fn fig3_panels(run: &Run) -> Vec<TimePanel<'_>> {
    let t = run.t.as_slice();
    let top = TimePanel {
        title: "Scalar part of the attitude and desired quaternions".to_string(),
        y_desc: "q₀ [-]".to_string(),
        lines: vec![
            Line::new("q₀  attitude", t, run.q[0].clone(), C_BLUE),
            Line::new("qd₀  desired", t, run.qd[0].clone(), C_BLACK).dashed(),
        ],
    };
    let bottom = TimePanel {
        title: "Vector part of the quaternion error q\u{303} = qd\u{207b}\u{00b9} ⊙ q".to_string(),
        y_desc: "quaternion error [-]".to_string(),
        lines: (1..=3)
            .map(|i| {
                Line::new(
                    format!("q\u{303}{}", sub(i)),
                    t,
                    run.qe[i].clone(),
                    AXIS_COLORS[i - 1],
                )
            })
            .collect(),
    };
    vec![top, bottom]
}

fn fig4_panels(run: &Run) -> Vec<TimePanel<'_>> {
    let t = run.t.as_slice();
    let top = TimePanel {
        title: "First component of the angular velocity".to_string(),
        y_desc: "ω₁ [rad/s]".to_string(),
        lines: vec![
            Line::new("ω₁  body rate", t, run.w[0].clone(), C_BLUE),
            Line::new("ωd₁  desired", t, run.wd[0].clone(), C_BLACK).dashed(),
        ],
    };
    let bottom = TimePanel {
        title: "Angular velocity error ωₑ".to_string(),
        y_desc: "ωₑ [rad/s]".to_string(),
        lines: (0..3)
            .map(|i| {
                Line::new(
                    format!("ωₑ{}", sub(i + 1)),
                    t,
                    run.we[i].clone(),
                    AXIS_COLORS[i],
                )
            })
            .collect(),
    };
    vec![top, bottom]
}

fn fig5_panels(run: &Run) -> Vec<TimePanel<'_>> {
    let t = run.t.as_slice();
    (0..3)
        .map(|i| {
            let s = sub(i + 1);
            let mut lines = vec![
                Line::new(
                    format!("Γd{s}  external disturbance"),
                    t,
                    milli(&run.dist[i]),
                    C_GREY,
                ),
                Line::new(
                    format!("ζ{s}  total disturbance (12)"),
                    t,
                    milli(&run.zeta[i]),
                    C_BLUE,
                ),
            ];
            if run.is_adrc() {
                lines.push(
                    Line::new(
                        format!("ζ\u{302}{s}  ESO estimate (13)"),
                        t,
                        milli(&run.zeta_hat[i]),
                        C_RED,
                    )
                    .dashed(),
                );
            }
            TimePanel {
                title: format!("Body axis {}", i + 1),
                y_desc: "torque [mN·m]".to_string(),
                lines,
            }
        })
        .collect()
}

fn fig6_panels(run: &Run) -> Vec<TimePanel<'_>> {
    let t = run.t.as_slice();
    (0..3)
        .map(|i| {
            let s = sub(i + 1);
            let mut lines = vec![Line::new(
                format!("Γ{s}  commanded torque"),
                t,
                milli(&run.torque[i]),
                AXIS_COLORS[i],
            )];
            let limit = run.torque_limit_nm[i].abs() * TO_MILLI;
            let finite_t = || run.t.iter().copied().filter(|v| v.is_finite());
            let t0 = finite_t().reduce(f64::min);
            let t1 = finite_t().reduce(f64::max);
            if let (true, Some(t0), Some(t1)) = (limit.is_finite(), t0, t1) {
                lines.push(
                    Line::new(
                        format!("±Γ\u{304}{s}  actuator bound"),
                        vec![t0, t1],
                        vec![limit, limit],
                        C_RED,
                    )
                    .dashed(),
                );
                lines.push(
                    Line::new("", vec![t0, t1], vec![-limit, -limit], C_RED)
                        .dashed()
                        .unlabelled(),
                );
            }
            TimePanel {
                title: format!("Body axis {}", i + 1),
                y_desc: format!("Γ{s} [mN·m]"),
                lines,
            }
        })
        .collect()
}

fn single(panels: Vec<TimePanel<'_>>) -> Vec<Column<'_>> {
    vec![Column {
        heading: None,
        panels,
    }]
}

fn pair<'a>(
    adrc: &'a Run,
    pd: &'a Run,
    panels: fn(&'a Run) -> Vec<TimePanel<'a>>,
) -> Vec<Column<'a>> {
    vec![
        Column {
            heading: Some(format!("(a) {}", law_caption(adrc))),
            panels: panels(adrc),
        },
        Column {
            heading: Some(format!("(b) {}", law_caption(pd))),
            panels: panels(pd),
        },
    ]
}

fn create_dir(out_dir: &Path) -> Result<(), FigureError> {
    std::fs::create_dir_all(out_dir).map_err(|source| FigureError::Io {
        path: out_dir.to_path_buf(),
        source,
    })
}

/// Writes the single-run figures of `run` into `out_dir` (created if
/// needed) and returns their paths, in the order of [`RUN_FILES`]:
///
/// * `fig3_quaternion.png` — top: q₀ and q_d0; bottom: q̃₁, q̃₂, q̃₃.
/// * `fig4_angular_velocity.png` — top: ω₁ and ω_d1; bottom: ω_e1..3.
/// * `fig5_disturbance.png` — one panel per axis: Γ_d,i, ζᵢ and, for the
///   `adrc` law only, the ESO estimate ζ̂ᵢ.
/// * `fig6_torque.png` — one panel per axis: Γᵢ with dashed ±Γ̄ᵢ bounds.
///
/// Torques and disturbances are plotted in mN·m. Existing files are
/// overwritten.
///
/// # Errors
/// [`FigureError::InvalidRun`] if the run has no samples or inconsistent
/// series lengths; [`FigureError::Io`] / [`FigureError::Plot`] if a file
/// cannot be written.
pub fn render_run(run: &Run, out_dir: &Path) -> Result<Vec<PathBuf>, FigureError> {
    run.validate()?;
    create_dir(out_dir)?;
    let law = &run.law;
    let [f3, f4, f5, f6] = RUN_FILES;
    let fig5_title = if run.is_adrc() {
        format!("Fig. 5 — Real vs. ESO-estimated disturbance — {law}")
    } else {
        format!("Fig. 5 — Disturbances (no ESO for this law) — {law}")
    };
    Ok(vec![
        time_figure(
            &out_dir.join(f3),
            SIZE_TWO_PANELS,
            &format!("Fig. 3 — Quaternion and quaternion error — {law}"),
            &single(fig3_panels(run)),
        )?,
        time_figure(
            &out_dir.join(f4),
            SIZE_TWO_PANELS,
            &format!("Fig. 4 — Angular velocity and angular velocity error — {law}"),
            &single(fig4_panels(run)),
        )?,
        time_figure(
            &out_dir.join(f5),
            SIZE_THREE_PANELS,
            &fig5_title,
            &single(fig5_panels(run)),
        )?,
        time_figure(
            &out_dir.join(f6),
            SIZE_THREE_PANELS,
            &format!("Fig. 6 — Control torque and actuator bounds — {law}"),
            &single(fig6_panels(run)),
        )?,
    ])
}

/// Writes the paper-style comparison figures into `out_dir` (created if
/// needed) and returns their paths, in the order of [`COMPARISON_FILES`]:
///
/// * `compare_fig3_quaternion.png`, `compare_fig4_angular_velocity.png`,
///   `compare_fig6_torque.png` — the panels of [`render_run`], `adrc` in
///   the left column and `pd` in the right one.
/// * `fig7_ise_beta.png` — bars of ISE(β̃), eq. (20), for both laws.
/// * `fig8_ise_omega_e.png` — grouped bars of ISE(ω_e1..3), eq. (21).
///
/// The ISE values come from each run's `summary.json`. The bar charts switch
/// to a logarithmic axis when the values span more than a factor of 30, and
/// every bar is annotated with its value.
///
/// # Errors
/// As [`render_run`], for either run.
pub fn render_comparison(
    adrc: &Run,
    pd: &Run,
    out_dir: &Path,
) -> Result<Vec<PathBuf>, FigureError> {
    adrc.validate()?;
    pd.validate()?;
    create_dir(out_dir)?;
    let [c3, c4, c6, f7, f8] = COMPARISON_FILES;
    let laws = format!("{} vs. {}", adrc.law, pd.law);
    let colors = [C_BLUE, C_ORANGE];

    let fig7 = BarChart {
        title: "Integral of the squared error angle β\u{303} = 2·arccos(q\u{303}₀)".to_string(),
        y_desc: "ISE(β) [rad²·s]".to_string(),
        series: vec![(law_short(adrc), colors[0]), (law_short(pd), colors[1])],
        groups: vec![
            BarGroup {
                label: law_short(adrc),
                bars: vec![(adrc.ise_beta, colors[0])],
            },
            BarGroup {
                label: law_short(pd),
                bars: vec![(pd.ise_beta, colors[1])],
            },
        ],
    };
    let fig8 = BarChart {
        title: "Integral of the squared angular velocity error, per component".to_string(),
        y_desc: "ISE(ωₑ) [rad²/s]".to_string(),
        series: vec![(law_short(adrc), colors[0]), (law_short(pd), colors[1])],
        groups: (0..3)
            .map(|i| BarGroup {
                label: format!("ωₑ{}", sub(i + 1)),
                bars: vec![
                    (adrc.ise_omega_e[i], colors[0]),
                    (pd.ise_omega_e[i], colors[1]),
                ],
            })
            .collect(),
    };

    Ok(vec![
        time_figure(
            &out_dir.join(c3),
            SIZE_COMPARE_TWO,
            &format!("Fig. 3 — Quaternion and quaternion error — {laws}"),
            &pair(adrc, pd, fig3_panels),
        )?,
        time_figure(
            &out_dir.join(c4),
            SIZE_COMPARE_TWO,
            &format!("Fig. 4 — Angular velocity and angular velocity error — {laws}"),
            &pair(adrc, pd, fig4_panels),
        )?,
        time_figure(
            &out_dir.join(c6),
            SIZE_COMPARE_THREE,
            &format!("Fig. 6 — Control torque and actuator bounds — {laws}"),
            &pair(adrc, pd, fig6_panels),
        )?,
        bar_figure(
            &out_dir.join(f7),
            SIZE_FIG7,
            &format!("Fig. 7 — ISE of the quaternion error (20) — {laws}"),
            &fig7,
        )?,
        bar_figure(
            &out_dir.join(f8),
            SIZE_FIG8,
            &format!("Fig. 8 — ISE of the angular velocity error (21) — {laws}"),
            &fig8,
        )?,
    ])
}
