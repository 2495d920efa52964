//! Time-series curves: finite runs decimated per pixel column, drawn as joinless (optionally
//! dashed) segments inside a panel chart that lines up with its neighbours.

use std::path::Path;

use plotters::prelude::*;

use super::style::{MARGIN_LEFT, MARGIN_RIGHT, X_LABEL_AREA, Y_LABEL_AREA};
use super::*;
use crate::text::FAMILY;

/// Splits (x, y) into runs of consecutive finite points.
fn finite_runs(x: &[f64], y: &[f64]) -> Vec<Vec<(f64, f64)>> {
    let mut runs = Vec::new();
    let mut cur = Vec::new();
    for (&a, &b) in x.iter().zip(y) {
        if a.is_finite() && b.is_finite() {
            cur.push((a, b));
        } else if !cur.is_empty() {
            runs.push(std::mem::take(&mut cur));
        }
    }
    if !cur.is_empty() {
        runs.push(cur);
    }
    runs
}

/// Min/max decimation to about `buckets` horizontal pixel columns over
/// `[x_lo, x_hi]`: every column keeps its extreme points (in their original
/// order), so peaks stay visible while a 10 001-point run draws only about
/// two points per pixel.
fn decimate(points: Vec<(f64, f64)>, x_lo: f64, x_hi: f64, buckets: usize) -> Vec<(f64, f64)> {
    if points.len() <= 4 * buckets.max(1) || x_hi <= x_lo {
        return points;
    }
    let scale = buckets as f64 / (x_hi - x_lo);
    let bucket_of = |x: f64| ((x - x_lo) * scale).floor() as i64;
    let mut out = Vec::with_capacity(4 * buckets);
    let mut i = 0;
    while i < points.len() {
        let b = bucket_of(points[i].0);
        let mut j = i;
        let (mut imin, mut imax) = (i, i);
        while j < points.len() && bucket_of(points[j].0) == b {
            if points[j].1 < points[imin].1 {
                imin = j;
            }
            if points[j].1 > points[imax].1 {
                imax = j;
            }
            j += 1;
        }
        let last = j - 1;
        let mut keep = [i, imin, imax, last];
        keep.sort_unstable();
        let mut prev = usize::MAX;
        for k in keep {
            if k != prev {
                out.push(points[k]);
                prev = k;
            }
        }
        i = j;
    }
    out
}

/// The chart of a panel's plotting area: the margins and label areas every panel shares, so
/// that stacked panels line up.
pub(crate) fn panel_chart<'a, 'b>(body: &'a Area<'b>) -> ChartBuilder<'a, 'b, BitMapBackend<'b>> {
    let mut b = ChartBuilder::on(body);
    b.margin_left(MARGIN_LEFT)
        .margin_right(MARGIN_RIGHT)
        .margin_top(6)
        .margin_bottom(8)
        .x_label_area_size(X_LABEL_AREA)
        .y_label_area_size(Y_LABEL_AREA);
    b
}

pub(super) fn time_panel(
    root: &Area,
    area: &Area,
    panel: &TimePanel,
    path: &Path,
) -> Result<(), FigureError> {
    let entries: Vec<LegendEntry> = panel
        .lines
        .iter()
        .filter_map(|l| {
            l.label.as_ref().map(|label| LegendEntry {
                label: label.clone(),
                color: l.color,
                mark: Mark::Line {
                    dashed: l.dashed,
                    width: l.width,
                },
            })
        })
        .collect();
    let body = header(area, &panel.title, &entries, path)?;

    let (x_lo, x_hi) = padded(
        finite_min_max(panel.lines.iter().flat_map(|l| l.x.iter())),
        0.0,
    );
    let (y_lo, y_hi) = padded(
        finite_min_max(panel.lines.iter().flat_map(|l| l.y.iter())),
        0.06,
    );
    let x_step = nice_step(x_lo, x_hi, 12);
    let y_step = nice_step(y_lo, y_hi, 10);
    let x_fmt = TickFmt::for_axis(x_step, x_lo, x_hi);
    let y_fmt = TickFmt::for_axis(y_step, y_lo, y_hi);

    let mut chart = panel_chart(&body)
        .build_cartesian_2d(
            Axis::stepped(x_lo, x_hi, x_step),
            Axis::stepped(y_lo, y_hi, y_step),
        )
        .or_plot(path)?;
    chart
        .configure_mesh()
        .x_desc("t [s]")
        .y_desc(panel.y_desc.as_str())
        .x_label_formatter(&|v| x_fmt.format(*v, x_step))
        .y_label_formatter(&|v| y_fmt.format(*v, y_step))
        .label_style((FAMILY, TICK_SIZE))
        .axis_desc_style((FAMILY, DESC_SIZE))
        .bold_line_style(RGBColor(222, 222, 222))
        .light_line_style(WHITE.mix(0.0))
        .axis_style(C_BLACK)
        .draw()
        .or_plot(path)?;

    // Light zero line for error-like signals that cross zero.
    if y_lo < 0.0 && y_hi > 0.0 {
        chart
            .draw_series(LineSeries::new(
                [(x_lo, 0.0), (x_hi, 0.0)],
                RGBColor(170, 170, 170).stroke_width(1),
            ))
            .or_plot(path)?;
    }

    let buckets = chart.plotting_area().dim_in_pixel().0.max(1) as usize;
    for line in &panel.lines {
        let style = line.color.stroke_width(line.width);
        for run in finite_runs(&line.x, &line.y) {
            let pixels: Vec<(i32, i32)> = decimate(run, x_lo, x_hi, buckets)
                .iter()
                .map(|p| chart.backend_coord(p))
                .collect();
            polyline(root, &pixels, style, line.dashed).or_plot(path)?;
        }
    }
    Ok(())
}

/// Length of the dashes and gaps of dashed curves, in pixels.
const DASH: (f64, f64) = (12.0, 7.0);

/// Draws a polyline given in absolute pixel coordinates as independent
/// two-point segments. plotters joins the segments of a wide path with
/// unlimited miters, which turns the sharp zig-zags of min/max-decimated
/// data into long spikes; separate segments have no joins.
fn polyline(
    root: &Area,
    pixels: &[(i32, i32)],
    style: ShapeStyle,
    dashed: bool,
) -> Result<(), String> {
    let seg = |a: (f64, f64), b: (f64, f64)| -> Result<(), String> {
        let a = (a.0.round() as i32, a.1.round() as i32);
        let b = (b.0.round() as i32, b.1.round() as i32);
        if a == b {
            // plotters 0.3.7 never returns from stroking a zero-length wide segment (an isolated
            // sample between gaps): draw a dot instead.
            return root
                .draw(&Circle::new(
                    a,
                    (style.stroke_width / 2).max(1),
                    style.filled(),
                ))
                .map_err(|e| e.to_string());
        }
        root.draw(&PathElement::new(vec![a, b], style))
            .map_err(|e| e.to_string())
    };
    match pixels {
        [] => return Ok(()),
        [p] => {
            return root
                .draw(&Circle::new(*p, style.stroke_width.max(1), style.filled()))
                .map_err(|e| e.to_string())
        }
        _ => {}
    }
    let mut pts: Vec<(f64, f64)> = Vec::with_capacity(pixels.len());
    for &(x, y) in pixels {
        let p = (f64::from(x), f64::from(y));
        if pts.last() != Some(&p) {
            pts.push(p);
        }
    }
    if pts.len() == 1 {
        return seg(pts[0], pts[0]);
    }
    if !dashed {
        for w in pts.windows(2) {
            seg(w[0], w[1])?;
        }
        return Ok(());
    }
    // Dash pattern carried continuously along the whole curve.
    let (on, off) = DASH;
    let mut phase = 0.0; // distance into the current on+off period
    for w in pts.windows(2) {
        let (a, b) = (w[0], w[1]);
        let len = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
        // A segment to a point clamped far off the panel (a value outside the axis range) would
        // be cut into millions of dashes, nearly all invisible: draw it in one stroke.
        if !len.is_finite() || len > MAX_DASHED_SEGMENT_PX {
            seg(a, b)?;
            continue;
        }
        let at = |d: f64| (a.0 + (b.0 - a.0) * d / len, a.1 + (b.1 - a.1) * d / len);
        let mut d = 0.0;
        while d < len {
            let (drawing, remaining) = if phase < on {
                (true, on - phase)
            } else {
                (false, on + off - phase)
            };
            // At least a micro-pixel per step: with `remaining` below the ulp of `d` the
            // position would never advance (this loop once spun forever on such a rounding).
            let end = (d + remaining.max(1e-6)).min(len);
            if drawing {
                seg(at(d), at(end))?;
            }
            phase += end - d;
            d = end;
            if phase >= on + off - 1e-9 {
                phase = 0.0;
            }
        }
    }
    Ok(())
}

/// Longest segment, in pixels, that is drawn dashed (a few panel widths).
const MAX_DASHED_SEGMENT_PX: f64 = 10_000.0;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decimation_keeps_peaks() {
        let pts: Vec<(f64, f64)> = (0..10_001)
            .map(|k| {
                let t = k as f64 * 1e-3;
                let y = if k == 7_500 { 50.0 } else { (t * 3.0).sin() };
                (t, y)
            })
            .collect();
        let out = decimate(pts, 0.0, 10.0, 500);
        assert!(out.len() < 2_100, "{}", out.len());
        assert!(out.iter().any(|p| p.1 == 50.0));
        assert_eq!(out.first().map(|p| p.0), Some(0.0));
        assert_eq!(out.last().map(|p| p.0), Some(10.0));
    }
}
