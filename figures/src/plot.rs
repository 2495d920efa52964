//! Drawing primitives: time-series panels with a legend header, grouped bar
//! charts and the figure frame around them.

use std::borrow::Cow;
use std::fmt::Display;
use std::path::{Path, PathBuf};

use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint, Ranged};
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::text::{draw_label, label_width, Label, FAMILY};
use crate::FigureError;

pub(crate) type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

// ----- palette (matplotlib "tab10", readable on white) ---------------------

/// Blue.
pub(crate) const C_BLUE: RGBColor = RGBColor(31, 119, 180);
/// Orange.
pub(crate) const C_ORANGE: RGBColor = RGBColor(255, 127, 14);
/// Green.
pub(crate) const C_GREEN: RGBColor = RGBColor(44, 160, 44);
/// Red.
pub(crate) const C_RED: RGBColor = RGBColor(214, 39, 40);
/// Dark grey.
pub(crate) const C_GREY: RGBColor = RGBColor(90, 90, 90);
/// Black.
pub(crate) const C_BLACK: RGBColor = RGBColor(0, 0, 0);

/// Colours of the three body axes / vector components.
pub(crate) const AXIS_COLORS: [RGBColor; 3] = [C_BLUE, C_ORANGE, C_GREEN];

// ----- sizes (pixels) -------------------------------------------------------

pub(crate) const FIG_TITLE_SIZE: f64 = 30.0;
pub(crate) const FIG_TITLE_BAND: i32 = 56;
const HEADING_SIZE: f64 = 25.0;
const HEADING_BAND: i32 = 44;
const PANEL_TITLE_SIZE: f64 = 22.0;
const PANEL_TITLE_ROW: i32 = 32;
const LEGEND_SIZE: f64 = 20.0;
const LEGEND_ROW: i32 = 28;
const LEGEND_SAMPLE: i32 = 38;
const LEGEND_GAP: i32 = 30;
pub(crate) const TICK_SIZE: f64 = 18.0;
pub(crate) const DESC_SIZE: f64 = 20.0;
const MARGIN_LEFT: i32 = 12;
const MARGIN_RIGHT: i32 = 28;
const Y_LABEL_AREA: i32 = 96;
const X_LABEL_AREA: i32 = 62;

/// Turns any plotting-library error into a [`FigureError::Plot`] naming
/// the PNG being produced.
pub(crate) trait OrPlot<T> {
    fn or_plot(self, path: &Path) -> Result<T, FigureError>;
}

impl<T, E: Display> OrPlot<T> for Result<T, E> {
    fn or_plot(self, path: &Path) -> Result<T, FigureError> {
        self.map_err(|e| FigureError::Plot {
            path: path.to_path_buf(),
            message: e.to_string(),
        })
    }
}

/// A linear f64 axis with explicitly chosen tick positions (plotters'
/// `WithKeyPoints` combinator loses the label formatter for f64).
#[derive(Clone)]
pub(crate) struct Axis {
    pub lo: f64,
    pub hi: f64,
    pub keys: Vec<f64>,
}

impl Ranged for Axis {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        let frac = (value - self.lo) / (self.hi - self.lo);
        let px = limit.0 as f64 + frac * (limit.1 - limit.0) as f64;
        // Non-finite or huge values are clamped far outside the area.
        px.clamp(-1e7, 1e7).round() as i32
    }

    fn key_points<Hint: KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        if hint.weight().allow_light_points() || hint.max_num_points() == 0 {
            Vec::new()
        } else {
            self.keys.clone()
        }
    }

    fn range(&self) -> std::ops::Range<f64> {
        self.lo..self.hi
    }
}

// ----- data ------------------------------------------------------------------

/// One curve of a time-series panel.
pub(crate) struct Line<'a> {
    /// Legend text; `None` draws the curve without a legend entry.
    pub label: Option<String>,
    /// Abscissae (time).
    pub x: Cow<'a, [f64]>,
    /// Ordinates (already scaled to the panel's unit).
    pub y: Vec<f64>,
    /// Colour.
    pub color: RGBColor,
    /// Dashed instead of solid.
    pub dashed: bool,
    /// Stroke width in pixels.
    pub width: u32,
}

impl<'a> Line<'a> {
    /// A solid 2-px curve.
    pub fn new(
        label: impl Into<String>,
        x: impl Into<Cow<'a, [f64]>>,
        y: Vec<f64>,
        color: RGBColor,
    ) -> Self {
        Line {
            label: Some(label.into()),
            x: x.into(),
            y,
            color,
            dashed: false,
            width: 2,
        }
    }

    /// Makes the curve dashed.
    pub fn dashed(mut self) -> Self {
        self.dashed = true;
        self
    }

    /// Removes the legend entry.
    pub fn unlabelled(mut self) -> Self {
        self.label = None;
        self
    }
}

/// A time-series subplot.
pub(crate) struct TimePanel<'a> {
    /// Title drawn above the plot (combining accents allowed).
    pub title: String,
    /// Y axis description with unit (no combining accents: drawn rotated
    /// by plotters).
    pub y_desc: String,
    /// The curves.
    pub lines: Vec<Line<'a>>,
}

/// A column of panels, with an optional heading above it.
pub(crate) struct Column<'a> {
    /// Heading drawn above the column (e.g. which law).
    pub heading: Option<String>,
    /// Panels from top to bottom.
    pub panels: Vec<TimePanel<'a>>,
}

/// How a legend entry is drawn.
#[derive(Clone, Copy)]
pub(crate) enum Mark {
    Line { dashed: bool, width: u32 },
    Swatch,
}

pub(crate) struct LegendEntry {
    pub label: String,
    pub color: RGBColor,
    pub mark: Mark,
}

/// One bar group (a category on the x axis).
pub(crate) struct BarGroup {
    /// Category label under the axis (no combining accents).
    pub label: String,
    /// The bars: value (NaN = not available) and colour.
    pub bars: Vec<(f64, RGBColor)>,
}

/// A grouped bar chart.
pub(crate) struct BarChart {
    /// Title above the chart.
    pub title: String,
    /// Y axis description with unit.
    pub y_desc: String,
    /// Legend entries: label and colour.
    pub series: Vec<(String, RGBColor)>,
    /// The groups, left to right.
    pub groups: Vec<BarGroup>,
}

// ----- figure frames ---------------------------------------------------------

pub(crate) fn new_root<'a>(path: &'a Path, size: (u32, u32)) -> Result<Area<'a>, FigureError> {
    let root = BitMapBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).or_plot(path)?;
    Ok(root)
}

pub(crate) fn draw_centered(area: &Area, text: &str, y: i32, label: Label) -> Result<(), String> {
    let (w, _) = area.dim_in_pixel();
    let tw = label_width(text, label).map_err(|e| e.to_string())?;
    let x = ((w as i32 - tw) / 2).max(4);
    draw_label(area, text, (x, y), label)
}

/// Renders a figure made of columns of time-series panels to `path`.
pub(crate) fn time_figure(
    path: &Path,
    size: (u32, u32),
    title: &str,
    columns: &[Column],
) -> Result<PathBuf, FigureError> {
    let root = new_root(path, size)?;
    let (title_area, body) = root.split_vertically(FIG_TITLE_BAND);
    draw_centered(&title_area, title, 14, Label::new(FIG_TITLE_SIZE).bold()).or_plot(path)?;
    let cols = body.split_evenly((1, columns.len().max(1)));
    for (column, area) in columns.iter().zip(cols.iter()) {
        let area = match &column.heading {
            Some(heading) => {
                let (head, rest) = area.split_vertically(HEADING_BAND);
                draw_centered(&head, heading, 10, Label::new(HEADING_SIZE).bold()).or_plot(path)?;
                rest
            }
            None => area.clone(),
        };
        let cells = area.split_evenly((column.panels.len().max(1), 1));
        for (panel, cell) in column.panels.iter().zip(cells.iter()) {
            time_panel(&root, cell, panel, path)?;
        }
    }
    root.present().or_plot(path)?;
    Ok(path.to_path_buf())
}

/// Renders a single grouped bar chart to `path`.
pub(crate) fn bar_figure(
    path: &Path,
    size: (u32, u32),
    title: &str,
    chart: &BarChart,
) -> Result<PathBuf, FigureError> {
    let root = new_root(path, size)?;
    let (title_area, body) = root.split_vertically(FIG_TITLE_BAND);
    draw_centered(&title_area, title, 14, Label::new(FIG_TITLE_SIZE).bold()).or_plot(path)?;
    bar_panel(&root, &body, chart, path)?;
    root.present().or_plot(path)?;
    Ok(path.to_path_buf())
}

// ----- header: panel title + legend -----------------------------------------

/// Lays legend entries out in rows no wider than `avail`; returns, per row,
/// the x offset of each entry.
fn layout_legend(
    entries: &[LegendEntry],
    avail: i32,
) -> Result<Vec<Vec<(i32, usize)>>, FigureError> {
    let mut rows: Vec<Vec<(i32, usize)>> = Vec::new();
    let mut row: Vec<(i32, usize)> = Vec::new();
    let mut x = 0;
    for (i, e) in entries.iter().enumerate() {
        let w = LEGEND_SAMPLE + 8 + label_width(&e.label, Label::new(LEGEND_SIZE))?;
        if x > 0 && x + w > avail {
            rows.push(std::mem::take(&mut row));
            x = 0;
        }
        row.push((x, i));
        x += w + LEGEND_GAP;
    }
    if !row.is_empty() {
        rows.push(row);
    }
    Ok(rows)
}

/// Draws the panel title and the legend rows into the top of `area` and
/// returns the remaining area below them.
pub(crate) fn header<'a>(
    area: &Area<'a>,
    title: &str,
    entries: &[LegendEntry],
    path: &Path,
) -> Result<Area<'a>, FigureError> {
    let (w, _) = area.dim_in_pixel();
    let x0 = MARGIN_LEFT + Y_LABEL_AREA;
    let rows = layout_legend(entries, w as i32 - x0 - MARGIN_RIGHT)?;
    let height = 6 + PANEL_TITLE_ROW + LEGEND_ROW * rows.len() as i32;
    let (head, rest) = area.split_vertically(height);
    draw_label(&head, title, (x0, 10), Label::new(PANEL_TITLE_SIZE).bold()).or_plot(path)?;
    for (r, row) in rows.iter().enumerate() {
        let y = 8 + PANEL_TITLE_ROW + LEGEND_ROW * r as i32;
        for &(dx, i) in row {
            let Some(e) = entries.get(i) else { continue };
            let x = x0 + dx;
            // Text drawn at y has its x-height band around y + 0.25·size.
            let yc = y + (LEGEND_SIZE * 0.22) as i32;
            match e.mark {
                Mark::Line { dashed, width } => {
                    let style = e.color.stroke_width(width + 1);
                    if dashed {
                        let mut s = 0;
                        while s < LEGEND_SAMPLE {
                            let end = (s + 10).min(LEGEND_SAMPLE);
                            head.draw(&PathElement::new(vec![(x + s, yc), (x + end, yc)], style))
                                .or_plot(path)?;
                            s += 16;
                        }
                    } else {
                        head.draw(&PathElement::new(
                            vec![(x, yc), (x + LEGEND_SAMPLE, yc)],
                            style,
                        ))
                        .or_plot(path)?;
                    }
                }
                Mark::Swatch => {
                    let h = (LEGEND_SIZE * 0.7) as i32;
                    head.draw(&Rectangle::new(
                        [(x + 6, yc - h / 2), (x + LEGEND_SAMPLE - 6, yc + h / 2)],
                        e.color.filled(),
                    ))
                    .or_plot(path)?;
                }
            }
            draw_label(
                &head,
                &e.label,
                (x + LEGEND_SAMPLE + 8, y - 2),
                Label::new(LEGEND_SIZE),
            )
            .or_plot(path)?;
        }
    }
    Ok(rest)
}

// ----- axis helpers ------------------------------------------------------------

/// Min and max of the finite values, if any.
pub(crate) fn finite_min_max<'a>(values: impl IntoIterator<Item = &'a f64>) -> Option<(f64, f64)> {
    values
        .into_iter()
        .copied()
        .filter(|v| v.is_finite())
        .fold(None, |acc, v| match acc {
            None => Some((v, v)),
            Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
        })
}

/// A finite, non-empty range around `mm`, padded by `pad` of its span.
pub(crate) fn padded(mm: Option<(f64, f64)>, pad: f64) -> (f64, f64) {
    let (lo, hi) = mm.unwrap_or((-1.0, 1.0));
    let span = hi - lo;
    let (lo, hi) = if span.is_finite() && span > 1e-12 * lo.abs().max(hi.abs()) && span > 0.0 {
        (lo - pad * span, hi + pad * span)
    } else {
        let half = (lo.abs() * 0.1).max(1e-9);
        (lo - half, hi + half)
    };
    if lo.is_finite() && hi.is_finite() && lo < hi {
        (lo, hi)
    } else {
        (-1.0, 1.0)
    }
}

/// "Nice" tick step (1, 2 or 5 × 10ᵏ) giving at most about `max_ticks`.
pub(crate) fn nice_step(lo: f64, hi: f64, max_ticks: usize) -> f64 {
    let raw = (hi - lo) / max_ticks.max(1) as f64;
    if !(raw.is_finite() && raw > 0.0) {
        return 1.0;
    }
    let mag = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw * (1.0 - 1e-9))
        .unwrap_or(10.0 * mag)
}

/// Tick positions (multiples of `step`) inside `[lo, hi]`.
pub(crate) fn ticks(lo: f64, hi: f64, step: f64) -> Vec<f64> {
    let first = (lo / step - 1e-9).ceil() as i64;
    let last = (hi / step + 1e-9).floor() as i64;
    if last < first || last - first > 1000 {
        return vec![lo, hi];
    }
    (first..=last).map(|k| k as f64 * step).collect()
}

/// How to print tick values for a given step.
#[derive(Clone, Copy)]
pub(crate) enum TickFmt {
    Fixed(usize),
    Sci,
}

impl TickFmt {
    pub(crate) fn for_axis(step: f64, lo: f64, hi: f64) -> Self {
        let decimals = (-(step.log10() + 1e-9).floor()).max(0.0);
        let big = lo.abs().max(hi.abs());
        if decimals > 6.0 || big >= 1e6 {
            TickFmt::Sci
        } else {
            TickFmt::Fixed(decimals as usize)
        }
    }

    pub(crate) fn format(self, v: f64, step: f64) -> String {
        let v = if v.abs() < step * 1e-6 { 0.0 } else { v };
        match self {
            TickFmt::Fixed(d) => format!("{v:.d$}"),
            TickFmt::Sci if v == 0.0 => "0".to_string(),
            TickFmt::Sci => format!("{v:.2e}"),
        }
    }
}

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

// ----- panels --------------------------------------------------------------------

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

fn time_panel(root: &Area, area: &Area, panel: &TimePanel, path: &Path) -> Result<(), FigureError> {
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
            Axis {
                lo: x_lo,
                hi: x_hi,
                keys: ticks(x_lo, x_hi, x_step),
            },
            Axis {
                lo: y_lo,
                hi: y_hi,
                keys: ticks(y_lo, y_hi, y_step),
            },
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

/// Superscript digits and minus sign for exponents.
pub(crate) fn superscript(n: i64) -> String {
    const DIGITS: [char; 10] = ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'];
    let mut s: String = n
        .unsigned_abs()
        .to_string()
        .chars()
        .map(|c| DIGITS[c.to_digit(10).unwrap_or(0) as usize])
        .collect();
    if n < 0 {
        s.insert(0, '⁻');
    }
    s
}

/// A value for an annotation: 4 significant digits, with a power of ten
/// (`1.234×10⁻⁵`) when it is very small or large.
pub(crate) fn format_value(v: f64) -> String {
    if !v.is_finite() {
        return "n/a".to_string();
    }
    if v == 0.0 {
        return "0".to_string();
    }
    let exp = v.abs().log10().floor() as i64;
    if (-2..4).contains(&exp) {
        let decimals = (3 - exp).max(0) as usize;
        format!("{v:.decimals$}")
    } else {
        let mantissa = v / 10f64.powi(exp as i32);
        // Rounding may carry the mantissa to 10.
        let (mantissa, exp) = if mantissa.abs() >= 9.9995 {
            (mantissa / 10.0, exp + 1)
        } else {
            (mantissa, exp)
        };
        format!("{mantissa:.3}×10{}", superscript(exp))
    }
}

fn bar_panel(root: &Area, area: &Area, chart: &BarChart, path: &Path) -> Result<(), FigureError> {
    let entries: Vec<LegendEntry> = chart
        .series
        .iter()
        .map(|(label, color)| LegendEntry {
            label: label.clone(),
            color: *color,
            mark: Mark::Swatch,
        })
        .collect();
    let body = header(area, &chart.title, &entries, path)?;

    let values: Vec<f64> = chart
        .groups
        .iter()
        .flat_map(|g| g.bars.iter().map(|b| b.0))
        .collect();
    let positive = finite_min_max(values.iter().filter(|v| **v > 0.0));
    // A log axis when the values span more than ~1.5 decades.
    let log = matches!(positive, Some((lo, hi)) if hi / lo > 30.0);
    let (y_lo, y_hi, y_keys, y_step) = match positive {
        Some((lo, hi)) if log => {
            let lo = (lo.log10() - 0.3).floor();
            let hi = hi.log10() + 0.45;
            let step = ((hi - lo) / 10.0).ceil().max(1.0);
            (lo, hi, ticks(lo, hi, step), step)
        }
        Some((_, hi)) => {
            let hi = hi * 1.18;
            let step = nice_step(0.0, hi, 7);
            (0.0, hi, ticks(0.0, hi, step), step)
        }
        None => (0.0, 1.0, ticks(0.0, 1.0, 0.2), 0.2),
    };
    // Plotted ordinate of a value (log10 on a log axis).
    let to_y = |v: f64| if log { v.log10() } else { v };
    let y_fmt = TickFmt::for_axis(y_step, y_lo, y_hi);

    let n = chart.groups.len().max(1);
    let x_keys: Vec<f64> = (0..n).map(|i| i as f64).collect();
    let labels: Vec<String> = chart.groups.iter().map(|g| g.label.clone()).collect();
    let y_desc = if log {
        format!("{} (log scale)", chart.y_desc)
    } else {
        chart.y_desc.clone()
    };

    let mut ctx = panel_chart(&body)
        .build_cartesian_2d(
            Axis {
                lo: -0.5,
                hi: n as f64 - 0.5,
                keys: x_keys,
            },
            Axis {
                lo: y_lo,
                hi: y_hi,
                keys: y_keys,
            },
        )
        .or_plot(path)?;
    ctx.configure_mesh()
        .disable_x_mesh()
        .y_desc(y_desc.as_str())
        .x_label_formatter(&|v| {
            let i = v.round();
            if i >= 0.0 {
                labels.get(i as usize).cloned().unwrap_or_default()
            } else {
                String::new()
            }
        })
        .y_label_formatter(&|v| {
            if log {
                format!("10{}", superscript(v.round() as i64))
            } else {
                y_fmt.format(*v, y_step)
            }
        })
        .x_label_style((FAMILY, DESC_SIZE))
        .y_label_style((FAMILY, TICK_SIZE))
        .axis_desc_style((FAMILY, DESC_SIZE))
        .bold_line_style(RGBColor(222, 222, 222))
        .light_line_style(WHITE.mix(0.0))
        .axis_style(C_BLACK)
        .draw()
        .or_plot(path)?;

    let mut notes: Vec<(f64, f64, String)> = Vec::new();
    for (gi, group) in chart.groups.iter().enumerate() {
        let m = group.bars.len().max(1);
        let group_width = (0.3 * m as f64).min(0.72);
        let bar_width = group_width / m as f64;
        for (bi, &(v, color)) in group.bars.iter().enumerate() {
            let x0 = gi as f64 - group_width / 2.0 + bi as f64 * bar_width;
            let x1 = x0 + bar_width * 0.92;
            let xc = (x0 + x1) / 2.0;
            if v.is_finite() && v > 0.0 {
                let top = to_y(v);
                ctx.draw_series([
                    Rectangle::new([(x0, y_lo), (x1, top)], color.filled()),
                    Rectangle::new([(x0, y_lo), (x1, top)], C_BLACK.stroke_width(1)),
                ])
                .or_plot(path)?;
                notes.push((xc, top, format_value(v)));
            } else {
                notes.push((xc, y_lo, format_value(v)));
            }
        }
    }
    // Value annotations above the bars, in pixel space on the root area.
    let label = Label::new(LEGEND_SIZE);
    for (xc, y, text) in notes {
        let (px, py) = ctx.backend_coord(&(xc, y));
        let w = label_width(&text, label)?;
        draw_label(root, &text, (px - w / 2, py - 28), label).or_plot(path)?;
    }
    Ok(())
}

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

    #[test]
    fn ticks_and_formats() {
        let s = nice_step(0.0, 10.0, 12);
        assert_eq!(s, 1.0);
        assert_eq!(ticks(0.0, 10.0, s).len(), 11);
        let f = TickFmt::for_axis(0.002, -0.01, 0.01);
        assert_eq!(f.format(-0.004, 0.002), "-0.004");
        assert_eq!(f.format(1e-19, 0.002), "0.000");
        assert_eq!(format_value(1.23456e-5), "1.235×10⁻⁵");
        assert_eq!(format_value(0.5), "0.5000");
        assert_eq!(format_value(f64::NAN), "n/a");
        assert_eq!(superscript(-12), "⁻¹²");
        assert_eq!(padded(None, 0.0), (-1.0, 1.0));
        let (lo, hi) = padded(Some((2.0, 2.0)), 0.1);
        assert!(lo < 2.0 && hi > 2.0);
    }
}
