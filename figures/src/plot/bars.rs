//! The grouped bar chart of a bar figure: bars, value annotations and its legend.

use std::path::Path;

use plotters::prelude::*;

use super::axes::format_value;
use super::style::LEGEND_SIZE;
use super::*;
use crate::text::{draw_label, label_width, Label, FAMILY};

pub(super) fn bar_panel(
    root: &Area,
    area: &Area,
    chart: &BarChart,
    path: &Path,
) -> Result<(), FigureError> {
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
    let y_desc = y_description(&chart.y_desc, log);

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
        .y_label_formatter(&|v| y_tick_label(*v, log, &y_fmt, y_step))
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
