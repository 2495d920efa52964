//! The latency-percentile chart, HdrHistogram style: x is the percentile on a log scale of
//! 1/(1−p) (0 %, 90 %, 99 %, 99.9 %, …), y the latency in µs (log scale, so that µs and ms
//! outliers fit one panel). The curves are read back from the `.hgrm` files.
//!
//! Drawn as in `figures/`: plotters' bitmap backend with the DejaVu Sans font embedded by the
//! `dejavu` crate, rasterised through ab_glyph (no system fonts).

use std::ops::Range;
use std::path::Path;
use std::sync::OnceLock;

use anyhow::{anyhow, Context, Result};
use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint, Ranged};
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};

const FAMILY: &str = "sans-serif";

/// matplotlib's tab10, readable on white.
const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

fn fonts() -> Result<()> {
    static DONE: OnceLock<Result<(), String>> = OnceLock::new();
    DONE.get_or_init(|| {
        register_font(FAMILY, FontStyle::Normal, dejavu::sans::regular())
            .map_err(|_| "DejaVu Sans".to_string())?;
        register_font(FAMILY, FontStyle::Bold, dejavu::sans::bold())
            .map_err(|_| "DejaVu Sans Bold".to_string())
    })
    .clone()
    .map_err(|f| anyhow!("cannot register the font {f}"))
}

/// One curve: a label and the `.hgrm` file it comes from.
#[derive(Debug, Clone)]
pub struct Curve {
    /// Legend text.
    pub label: String,
    /// The percentile file.
    pub hgrm: std::path::PathBuf,
    /// Dashed (e.g. the socket transport).
    pub dashed: bool,
    /// Palette index.
    pub color: usize,
}

/// One panel of the chart.
#[derive(Debug, Clone)]
pub struct Panel {
    /// Its title.
    pub title: String,
    /// Its curves.
    pub curves: Vec<Curve>,
}

/// (1/(1−p), value µs) points of a percentile file; the 100 % row is placed at
/// 1/(1−p) = total count (where the last value of a sample that size lies), or at the previous
/// row's if that is further right.
pub fn read_hgrm(path: &Path) -> Result<Vec<(f64, f64)>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut points = Vec::new();
    let mut total = 0.0f64;
    let mut last_x = 1.0f64;
    for line in text.lines() {
        let f: Vec<f64> = line
            .split_whitespace()
            .map_while(|w| w.parse::<f64>().ok())
            .collect();
        if f.len() < 3 || line.trim_start().starts_with('#') {
            continue;
        }
        let (value, q, count) = (f[0], f[1], f[2]);
        total = total.max(count);
        let x = if q < 1.0 {
            1.0 / (1.0 - q)
        } else {
            total.max(last_x)
        };
        last_x = x;
        points.push((x, value.max(1e-3)));
    }
    Ok(points)
}

/// A log-scaled f64 axis with explicit key points.
#[derive(Clone)]
struct LogAxis {
    lo: f64,
    hi: f64,
    keys: Vec<f64>,
}

impl LogAxis {
    /// Decades from 10^a to 10^b.
    fn decades(a: i32, b: i32) -> LogAxis {
        LogAxis {
            lo: 10f64.powi(a),
            hi: 10f64.powi(b),
            keys: (a..=b).map(|e| 10f64.powi(e)).collect(),
        }
    }
}

impl Ranged for LogAxis {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        let v = value.max(self.lo * 1e-3);
        let frac = (v.ln() - self.lo.ln()) / (self.hi.ln() - self.lo.ln());
        let px = limit.0 as f64 + frac * (limit.1 - limit.0) as f64;
        px.clamp(-1e7, 1e7).round() as i32
    }

    fn key_points<Hint: KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        if hint.weight().allow_light_points() || hint.max_num_points() == 0 {
            Vec::new()
        } else {
            self.keys.clone()
        }
    }

    fn range(&self) -> Range<f64> {
        self.lo..self.hi
    }
}

fn percentile_label(x: &f64) -> String {
    // x = 1/(1-p): 1 → 0 %, 10 → 90 %, 100 → 99 %, ...
    let decades = x.log10().round() as i32;
    match decades {
        0 => "0%".into(),
        1 => "90%".into(),
        2 => "99%".into(),
        d => format!("99.{}%", "9".repeat((d - 2) as usize)),
    }
}

fn latency_label(y: &f64) -> String {
    if *y >= 1000.0 {
        format!("{} ms", y / 1000.0)
    } else if *y >= 1.0 {
        format!("{y} µs")
    } else {
        let decimals = (-y.log10().floor()).max(1.0) as usize;
        format!("{y:.decimals$} µs")
    }
}

/// A curve with its points: label, dashed, colour, points.
type Loaded = (String, bool, usize, Vec<(f64, f64)>);

/// Draws `panels` (a grid of two columns) into `path`.
pub fn draw(path: &Path, title: &str, panels: &[Panel]) -> Result<()> {
    fonts()?;
    let data: Vec<Vec<Loaded>> = panels
        .iter()
        .map(|p| {
            p.curves
                .iter()
                .map(|c| Ok((c.label.clone(), c.dashed, c.color, read_hgrm(&c.hgrm)?)))
                .collect::<Result<Vec<_>>>()
        })
        .collect::<Result<_>>()?;
    let rows = panels.len().div_ceil(2).max(1);
    let (w, h) = (1800u32, 80 + 700 * rows as u32);
    let root = BitMapBackend::new(path, (w, h)).into_drawing_area();
    let plot = |e: &dyn std::fmt::Display| anyhow!("drawing {}: {e}", path.display());
    root.fill(&WHITE).map_err(|e| plot(&e))?;
    let (head, body) = root.split_vertically(80);
    head.draw_text(
        title,
        &(FAMILY, 32.0, FontStyle::Bold).into_font().color(&BLACK),
        (30, 24),
    )
    .map_err(|e| plot(&e))?;
    let cells = body.split_evenly((rows, 2));
    for (panel, (cell, curves)) in panels.iter().zip(cells.iter().zip(&data)) {
        let all = curves.iter().flat_map(|c| c.3.iter());
        let (mut xmax, mut ymin, mut ymax) = (10.0f64, f64::INFINITY, 0.0f64);
        for &(x, y) in all {
            xmax = xmax.max(x);
            ymin = ymin.min(y);
            ymax = ymax.max(y);
        }
        if !ymin.is_finite() {
            (ymin, ymax) = (1.0, 10.0);
        }
        let x_axis = LogAxis::decades(0, xmax.log10().ceil().max(1.0) as i32);
        let y_axis = LogAxis::decades(
            ymin.log10().floor() as i32,
            (ymax.log10().ceil() as i32).max(ymin.log10().floor() as i32 + 1),
        );
        let mut chart = ChartBuilder::on(cell)
            .caption(
                &panel.title,
                (FAMILY, 24.0, FontStyle::Bold).into_font().color(&BLACK),
            )
            .margin(18)
            .margin_right(48)
            .x_label_area_size(56)
            .y_label_area_size(96)
            .build_cartesian_2d(x_axis, y_axis)
            .map_err(|e| plot(&e))?;
        chart
            .configure_mesh()
            .x_label_formatter(&percentile_label)
            .y_label_formatter(&latency_label)
            .x_desc("percentile")
            .y_desc("loop latency")
            .label_style((FAMILY, 18.0).into_font())
            .axis_desc_style((FAMILY, 20.0).into_font())
            .light_line_style(WHITE)
            .bold_line_style(RGBColor(220, 220, 220))
            .draw()
            .map_err(|e| plot(&e))?;
        for (label, dashed, color, points) in curves {
            let c = PALETTE[*color % PALETTE.len()];
            let style = c.stroke_width(3);
            let series = if *dashed {
                chart
                    .draw_series(DashedLineSeries::new(points.iter().copied(), 12, 8, style))
                    .map_err(|e| plot(&e))?
            } else {
                chart
                    .draw_series(LineSeries::new(points.iter().copied(), style))
                    .map_err(|e| plot(&e))?
            };
            let style = c.stroke_width(3);
            let series = series.label(label.as_str());
            if *dashed {
                series.legend(move |(x, y)| {
                    EmptyElement::at((x, y))
                        + PathElement::new(vec![(0, 0), (9, 0)], style)
                        + PathElement::new(vec![(13, 0), (21, 0)], style)
                        + PathElement::new(vec![(25, 0), (30, 0)], style)
                });
            } else {
                series.legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 30, y)], style));
            }
        }
        chart
            .configure_series_labels()
            // The curves rise to the right: the lower right corner is where they are not.
            .position(SeriesLabelPosition::LowerRight)
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(180, 180, 180))
            .label_font((FAMILY, 17.0).into_font())
            .draw()
            .map_err(|e| plot(&e))?;
    }
    root.present().map_err(|e| plot(&e))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels() {
        assert_eq!(percentile_label(&1.0), "0%");
        assert_eq!(percentile_label(&10.0), "90%");
        assert_eq!(percentile_label(&100.0), "99%");
        assert_eq!(percentile_label(&1000.0), "99.9%");
        assert_eq!(percentile_label(&10000.0), "99.99%");
        assert_eq!(latency_label(&10.0), "10 µs");
        assert_eq!(latency_label(&1000.0), "1 ms");
        assert_eq!(latency_label(&0.1), "0.1 µs");
    }

    #[test]
    fn hgrm_points_rise() {
        let mut h = adrc_monitor::latency::LatencyHistogram::new();
        for v in 1..=1000u64 {
            h.record(v * 1000);
        }
        let dir = std::env::temp_dir().join(format!("adrc-bench-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("x.hgrm");
        let mut w = std::fs::File::create(&f).unwrap();
        h.write_percentile_distribution(&mut w, 1000.0).unwrap();
        let p = read_hgrm(&f).unwrap();
        assert!(p.len() > 10);
        assert!(p.windows(2).all(|w| w[0].0 <= w[1].0 && w[0].1 <= w[1].1));
        assert!((p.last().unwrap().1 - 1000.0).abs() < 1.0);
        assert!(p.last().unwrap().0 >= 1000.0);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
