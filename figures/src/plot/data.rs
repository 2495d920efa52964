//! What a figure is made of (curves, panels, columns, legend entries, bar groups): plain
//! data the figure builders fill and the drawing code reads.

use std::borrow::Cow;

use plotters::style::RGBColor;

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
