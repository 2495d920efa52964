//! The robustness sweep's figures (`sim sweep`, docs/robustness.md): an index against one
//! varied parameter, one series per control law on the same chart.

use std::path::{Path, PathBuf};

use plotters::prelude::*;

use crate::plot::{
    draw_centered, finite_min_max, header, new_root, nice_step, padded, panel_chart, y_description,
    y_tick_label, Axis, LegendEntry, Mark, OrPlot, TickFmt, C_BLACK, C_BLUE, C_GREEN, C_ORANGE,
    C_RED, DESC_SIZE, FIG_TITLE_BAND, FIG_TITLE_SIZE, TICK_SIZE,
};
use crate::text::{Label, FAMILY};
use crate::FigureError;

/// Size of a sweep figure, pixels.
pub const SIZE_SWEEP: (u32, u32) = (1200, 800);

/// One series of a sweep chart: a law's index at each value of the parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepSeries {
    /// Legend text (the law).
    pub label: String,
    /// (parameter value as displayed, index) points; NaN indices are left out.
    pub points: Vec<(f64, f64)>,
}

/// What a sweep chart shows.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepChart {
    /// Figure title.
    pub title: String,
    /// X axis description, with the unit.
    pub x_desc: String,
    /// Y axis description, with the unit (no combining accents: it is drawn rotated).
    pub y_desc: String,
    /// Join each series' points, in x order, by a line (a one-at-a-time sweep); without, the
    /// points alone (a product, several values per x).
    pub lines: bool,
    /// The series.
    pub series: Vec<SweepSeries>,
}

const SERIES_COLORS: [RGBColor; 4] = [C_BLUE, C_ORANGE, C_GREEN, C_RED];

/// Draws `chart` to `path` as a PNG: a log y axis when the values span more than a factor 30.
///
/// # Errors
/// [`FigureError::Plot`] when drawing or writing fails.
pub fn render_sweep_chart(path: &Path, chart: &SweepChart) -> Result<PathBuf, FigureError> {
    crate::text::fonts()?;
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|source| FigureError::Io {
            path: dir.to_path_buf(),
            source,
        })?;
    }
    let root = new_root(path, SIZE_SWEEP)?;
    let (title_area, body) = root.split_vertically(FIG_TITLE_BAND);
    draw_centered(
        &title_area,
        &chart.title,
        14,
        Label::new(FIG_TITLE_SIZE).bold(),
    )
    .or_plot(path)?;
    let entries: Vec<LegendEntry> = chart
        .series
        .iter()
        .zip(SERIES_COLORS.iter().cycle())
        .map(|(s, c)| LegendEntry {
            label: s.label.clone(),
            color: *c,
            mark: Mark::Line {
                dashed: false,
                width: 3,
            },
        })
        .collect();
    let area = header(&body, "", &entries, path)?;

    let xs = chart
        .series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.0));
    let xs: Vec<f64> = xs.collect();
    let (x_lo, x_hi) = padded(finite_min_max(xs.iter()), 0.06);
    let ys: Vec<f64> = chart
        .series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.1))
        .collect();
    let positive = finite_min_max(ys.iter().filter(|v| **v > 0.0));
    let log = matches!(positive, Some((lo, hi)) if hi / lo > 30.0);
    let to_y = |v: f64| if log { v.log10() } else { v };
    let (y_lo, y_hi) = if log {
        let (lo, hi) = positive.unwrap_or((1.0, 10.0));
        ((lo.log10() - 0.2).floor(), (hi.log10() + 0.2).ceil())
    } else {
        let (_, hi) = finite_min_max(ys.iter()).unwrap_or((0.0, 1.0));
        padded(Some((0.0, hi)), 0.08)
    };
    let x_step = nice_step(x_lo, x_hi, 10);
    let y_step = if log { 1.0 } else { nice_step(y_lo, y_hi, 8) };
    let x_fmt = TickFmt::for_axis(x_step, x_lo, x_hi);
    let y_fmt = TickFmt::for_axis(y_step, y_lo, y_hi);
    let y_desc = y_description(&chart.y_desc, log);
    let mut ctx = panel_chart(&area)
        .build_cartesian_2d(
            Axis::stepped(x_lo, x_hi, x_step),
            Axis::stepped(y_lo, y_hi, y_step),
        )
        .or_plot(path)?;
    ctx.configure_mesh()
        .x_desc(chart.x_desc.as_str())
        .y_desc(y_desc.as_str())
        .x_label_formatter(&|v| x_fmt.format(*v, x_step))
        .y_label_formatter(&|v| y_tick_label(*v, log, &y_fmt, y_step))
        .label_style((FAMILY, TICK_SIZE))
        .axis_desc_style((FAMILY, DESC_SIZE))
        .bold_line_style(RGBColor(222, 222, 222))
        .light_line_style(WHITE.mix(0.0))
        .axis_style(C_BLACK)
        .draw()
        .or_plot(path)?;
    for (s, color) in chart.series.iter().zip(SERIES_COLORS.iter().cycle()) {
        let mut pts: Vec<(f64, f64)> = s
            .points
            .iter()
            .filter(|p| p.0.is_finite() && p.1.is_finite() && (!log || p.1 > 0.0))
            .map(|&(x, y)| (x, to_y(y)))
            .collect();
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        if chart.lines && pts.len() > 1 {
            ctx.draw_series(LineSeries::new(pts.clone(), color.stroke_width(3)))
                .or_plot(path)?;
        }
        ctx.draw_series(pts.iter().map(|p| Circle::new(*p, 6, color.filled())))
            .or_plot(path)?;
    }
    root.present().or_plot(path)?;
    Ok(path.to_path_buf())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_both_laws_on_a_linear_and_on_a_log_axis() {
        let dir = std::env::temp_dir().join(format!("adrc-sweep-fig-{}", std::process::id()));
        for (name, pd) in [("lin.png", 4.7), ("log.png", 470.0)] {
            let chart = SweepChart {
                title: "ISE of β̃ against δ".into(),
                x_desc: "δ [%]".into(),
                y_desc: "ISE(β) [rad²·s]".into(),
                lines: true,
                series: vec![
                    SweepSeries {
                        label: "ADRC (16)".into(),
                        points: vec![(-30.0, 1.7), (0.0, 1.6), (30.0, f64::NAN)],
                    },
                    SweepSeries {
                        label: "law (17)".into(),
                        points: vec![(-30.0, pd), (0.0, 4.6), (30.0, 4.8)],
                    },
                ],
            };
            let path = render_sweep_chart(&dir.join(name), &chart).unwrap();
            let bytes = std::fs::read(&path).unwrap();
            assert!(
                bytes.starts_with(b"\x89PNG") && bytes.len() > 10_000,
                "{name}"
            );
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
