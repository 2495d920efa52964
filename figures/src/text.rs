//! Embedded font and text drawing.
//!
//! The PNGs are drawn with plotters' pure-Rust `ab_glyph` text path and the
//! DejaVu Sans TTF files shipped inside the `dejavu` crate (Bitstream Vera
//! licence with public-domain DejaVu changes), so no system font, fontconfig
//! or freetype is needed at build or run time.
//!
//! plotters lays text out glyph by glyph without mark positioning, so a
//! combining accent (q̃, ζ̂, Γ̄) would land beside its letter. [`draw_label`]
//! therefore strips combining marks from the string, draws the rest and then
//! places each mark centred above its base glyph, clear of its top.

use std::sync::OnceLock;

use ab_glyph::{Font, FontRef, ScaleFont};
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};

use crate::FigureError;

/// Family name under which the embedded font is registered with plotters;
/// plotters' own defaults (mesh labels, captions) use this family.
pub(crate) const FAMILY: &str = "sans-serif";

/// The two faces used for measuring text (plotters keeps its own copies).
pub(crate) struct Fonts {
    regular: FontRef<'static>,
    bold: FontRef<'static>,
}

static FONTS: OnceLock<Result<Fonts, &'static str>> = OnceLock::new();

/// Registers the embedded DejaVu Sans faces with plotters (once per
/// process) and returns them for measurement.
pub(crate) fn fonts() -> Result<&'static Fonts, FigureError> {
    FONTS
        .get_or_init(|| {
            let regular_bytes = dejavu::sans::regular();
            let bold_bytes = dejavu::sans::bold();
            register_font(FAMILY, FontStyle::Normal, regular_bytes).map_err(|_| "DejaVu Sans")?;
            register_font(FAMILY, FontStyle::Bold, bold_bytes).map_err(|_| "DejaVu Sans Bold")?;
            Ok(Fonts {
                regular: FontRef::try_from_slice(regular_bytes).map_err(|_| "DejaVu Sans")?,
                bold: FontRef::try_from_slice(bold_bytes).map_err(|_| "DejaVu Sans Bold")?,
            })
        })
        .as_ref()
        .map_err(|name| FigureError::Font(name))
}

/// Is `c` a combining diacritical mark (U+0300–U+036F)?
fn is_mark(c: char) -> bool {
    ('\u{0300}'..='\u{036F}').contains(&c)
}

/// A text style for [`draw_label`] and [`label_width`].
#[derive(Clone, Copy)]
pub(crate) struct Label {
    /// Pixel size as handed to plotters.
    pub size: f64,
    /// Bold face?
    pub bold: bool,
    /// Colour.
    pub color: RGBColor,
}

impl Label {
    /// A regular-weight black label of `size` px.
    pub fn new(size: f64) -> Self {
        Label {
            size,
            bold: false,
            color: BLACK,
        }
    }

    /// The same label in bold.
    pub fn bold(mut self) -> Self {
        self.bold = true;
        self
    }

    fn font_ref(self, fonts: &Fonts) -> &FontRef<'static> {
        if self.bold {
            &fonts.bold
        } else {
            &fonts.regular
        }
    }

    fn style(self) -> TextStyle<'static> {
        let style = if self.bold {
            FontStyle::Bold
        } else {
            FontStyle::Normal
        };
        (FAMILY, self.size, style).into_font().color(&self.color)
    }
}

/// Horizontal pen positions as plotters' ab_glyph backend computes them:
/// for each base (non-mark) character, the x where its bounding box starts
/// and the box's width, plus the total advance.
fn layout(font: &FontRef<'static>, size: f64, text: &str) -> (Vec<(f32, f32)>, f32) {
    let scaled = font.as_scaled(size as f32);
    let mut out = Vec::new();
    let mut x = 0f32;
    let mut prev = None;
    for c in text.chars().filter(|&c| !is_mark(c)) {
        if let Some(pc) = prev {
            x += scaled.kern(scaled.glyph_id(pc), scaled.glyph_id(c));
        }
        prev = Some(c);
        let width = scaled
            .outline_glyph(scaled.scaled_glyph(c))
            .map(|g| g.px_bounds().width())
            .unwrap_or(0.0);
        out.push((x.trunc(), width));
        x += scaled.h_advance(scaled.glyph_id(c));
    }
    (out, x)
}

/// Width in pixels of `text` drawn with `label`.
pub(crate) fn label_width(text: &str, label: Label) -> Result<i32, FigureError> {
    let fonts = fonts()?;
    Ok(layout(label.font_ref(fonts), label.size, text).1.ceil() as i32)
}

/// Draws `text` with its top-left corner at `pos` (in `area` coordinates),
/// placing combining marks above their base letters.
pub(crate) fn draw_label<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    text: &str,
    pos: (i32, i32),
    label: Label,
) -> Result<(), String> {
    let fonts = fonts().map_err(|e| e.to_string())?;
    let font = label.font_ref(fonts);
    let base: String = text.chars().filter(|&c| !is_mark(c)).collect();
    let style = label.style();
    area.draw_text(&base, &style, pos)
        .map_err(|e| e.to_string())?;
    if base.len() == text.len() {
        return Ok(());
    }
    let (boxes, _) = layout(font, label.size, text);
    let scaled = font.as_scaled(label.size as f32);
    let mut base_index: Option<usize> = None;
    let mut prev_base: Option<char> = None;
    for c in text.chars() {
        if !is_mark(c) {
            base_index = Some(base_index.map_or(0, |i| i + 1));
            prev_base = Some(c);
            continue;
        }
        let (Some(i), Some(b)) = (base_index, prev_base) else {
            continue;
        };
        let Some(&(bx, bw)) = boxes.get(i) else {
            continue;
        };
        let Some(mark) = scaled.outline_glyph(scaled.scaled_glyph(c)) else {
            continue;
        };
        let mark_box = mark.px_bounds();
        let base_top = scaled
            .outline_glyph(scaled.scaled_glyph(b))
            .map(|g| g.px_bounds().min.y)
            .unwrap_or(mark_box.max.y);
        // plotters puts a glyph's top at y + size/2 + bounds.min.y; lift the
        // mark so that its bottom clears the base glyph's top by a small gap.
        let gap = (label.size as f32 * 0.06).max(1.0);
        let lift = (base_top - gap - mark_box.max.y).min(0.0);
        let x = pos.0 + (bx + (bw - mark_box.width()) / 2.0).round() as i32;
        let y = pos.1 + lift.round() as i32;
        area.draw_text(&c.to_string(), &style, (x, y))
            .map_err(|e| e.to_string())?;
    }
    Ok(())
}
