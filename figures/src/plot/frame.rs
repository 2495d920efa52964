//! The figure layouts: the white root, a centred title, the column-of-panels figure and the
//! bar figure, and the title-and-legend header above each panel.

use std::path::{Path, PathBuf};

use plotters::prelude::*;

use super::bars::bar_panel;
use super::series::time_panel;
use super::style::{
    HEADING_BAND, HEADING_SIZE, LEGEND_GAP, LEGEND_ROW, LEGEND_SAMPLE, LEGEND_SIZE, MARGIN_LEFT,
    MARGIN_RIGHT, PANEL_TITLE_ROW, PANEL_TITLE_SIZE, Y_LABEL_AREA,
};
use super::{Area, BarChart, Column, LegendEntry, Mark, OrPlot, FIG_TITLE_BAND, FIG_TITLE_SIZE};
use crate::text::{draw_label, label_width, Label};
use crate::FigureError;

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
