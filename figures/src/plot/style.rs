//! The figures' look: palette and sizes in pixels, in one place so that every figure
//! (the paper's and the sweep's) matches.

use plotters::style::RGBColor;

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
pub(super) const HEADING_SIZE: f64 = 25.0;
pub(super) const HEADING_BAND: i32 = 44;
pub(super) const PANEL_TITLE_SIZE: f64 = 22.0;
pub(super) const PANEL_TITLE_ROW: i32 = 32;
pub(super) const LEGEND_SIZE: f64 = 20.0;
pub(super) const LEGEND_ROW: i32 = 28;
pub(super) const LEGEND_SAMPLE: i32 = 38;
pub(super) const LEGEND_GAP: i32 = 30;
pub(crate) const TICK_SIZE: f64 = 18.0;
pub(crate) const DESC_SIZE: f64 = 20.0;
pub(super) const MARGIN_LEFT: i32 = 12;
pub(super) const MARGIN_RIGHT: i32 = 28;
pub(super) const Y_LABEL_AREA: i32 = 96;
pub(super) const X_LABEL_AREA: i32 = 62;
