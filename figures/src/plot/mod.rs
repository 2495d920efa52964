//! Drawing primitives: time-series panels with a legend header, grouped bar
//! charts and the figure frame around them. One file per job: the palette and
//! sizes (`style`), axes and number formats (`axes`), what a figure is made of
//! (`data`), the figure frames and panel headers (`frame`), the time-series
//! curves (`series`) and the bar charts (`bars`).

use std::fmt::Display;
use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::FigureError;

mod axes;
mod bars;
mod data;
mod frame;
mod series;
mod style;

pub(crate) use axes::{
    finite_min_max, nice_step, padded, ticks, y_description, y_tick_label, Axis, TickFmt,
};
pub(crate) use data::{BarChart, BarGroup, Column, LegendEntry, Line, Mark, TimePanel};
pub(crate) use frame::{bar_figure, draw_centered, header, new_root, time_figure};
pub(crate) use series::panel_chart;
pub(crate) use style::{
    AXIS_COLORS, C_BLACK, C_BLUE, C_GREEN, C_GREY, C_ORANGE, C_RED, DESC_SIZE, FIG_TITLE_BAND,
    FIG_TITLE_SIZE, TICK_SIZE,
};

pub(crate) type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;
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
