//! Axes and numbers: the axis type with explicit ticks, ranges and "nice" tick steps, and
//! the formatting of tick labels and annotated values.

use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint, Ranged};

/// A linear f64 axis with explicitly chosen tick positions (plotters'
/// `WithKeyPoints` combinator loses the label formatter for f64).
#[derive(Clone)]
pub(crate) struct Axis {
    pub lo: f64,
    pub hi: f64,
    pub keys: Vec<f64>,
}

impl Axis {
    /// `lo..hi` with a tick at every multiple of `step` inside it.
    pub(crate) fn stepped(lo: f64, hi: f64, step: f64) -> Axis {
        Axis {
            lo,
            hi,
            keys: ticks(lo, hi, step),
        }
    }
}

/// A y axis' description, marked when the axis is log₁₀ (its values are exponents).
pub(crate) fn y_description(desc: &str, log: bool) -> String {
    if log {
        format!("{desc} (log scale)")
    } else {
        desc.to_string()
    }
}

/// A y tick label: `10ⁿ` on a log₁₀ axis (`v` is the exponent), else `v` in `fmt`.
pub(crate) fn y_tick_label(v: f64, log: bool, fmt: &TickFmt, step: f64) -> String {
    if log {
        format!("10{}", superscript(v.round() as i64))
    } else {
        fmt.format(v, step)
    }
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

#[cfg(test)]
mod tests {
    use super::*;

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
