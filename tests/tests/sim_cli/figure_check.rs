//! The figure check: a decoded PNG of a sane size that is not blank, and the test that neither
//! the check nor its decoder is a rubber stamp. Apart from the run tests because it judges one
//! file, whoever wrote it.

use std::collections::HashMap;
use std::fs;
use std::path::Path;

use super::outputs::{sim, RUN_FIGURES};
use super::png;
use crate::support::Run;

/// Bounds of a sane figure, px: plotters' bitmaps here are ~1000–2000 px a side; under 200 px
/// nothing is legible, over 8000 px a size computation went wrong.
const MIN_SIDE_PX: u32 = 200;
const MAX_SIDE_PX: u32 = 8000;
/// A drawn figure has a white canvas with axes, tick labels, a legend and curves on it: measured
/// on the paper scenario, the least-inked figure (fig4 of ADRC) has 4.0 % of its pixels off the
/// background and the fewest colours are 257 (fig7, fig8; anti-aliased text). A blank or undrawn
/// canvas has one colour and 0 %. Bounds: 0.5 % ink and 16 colours, an order of magnitude under
/// the measured least. This tells a drawn figure from a blank one, not a right figure from a
/// wrong one: the figures of a 2 ms run, nearly empty axes, measured 4.8–23 % ink as well. What
/// the curves show is the figures crate's tests' business; here the same figures drawn three
/// ways (`--law both`, `compare`, `figures`) must agree byte for byte.
const MIN_INK_FRACTION: f64 = 0.005;
const MIN_COLOURS: usize = 16;

/// Decodes `path` and checks that it is a sane, non-blank figure; returns a one-line description.
pub(crate) fn check_figure(path: &Path) -> String {
    let bytes = fs::read(path).unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    let img = png::decode(&bytes)
        .unwrap_or_else(|e| panic!("{} is not a valid PNG: {e}", path.display()));
    let (w, h) = (img.width, img.height);
    assert!(
        (MIN_SIDE_PX..=MAX_SIDE_PX).contains(&w) && (MIN_SIDE_PX..=MAX_SIDE_PX).contains(&h),
        "{}: {w}×{h} px is not a sane figure size",
        path.display()
    );
    let mut colours: HashMap<&[u8], usize> = HashMap::new();
    for px in img.pixels.chunks_exact(img.channels) {
        *colours.entry(px).or_default() += 1;
    }
    let (&background_colour, &background) = colours
        .iter()
        .max_by_key(|(_, n)| **n)
        .expect("at least one pixel");
    // The canvas is white, and the corner is canvas: a decoder that got the filters or the
    // channel count wrong would not find this.
    let white = vec![255u8; img.channels];
    assert!(
        background_colour == white.as_slice() && &img.pixels[..img.channels] == white.as_slice(),
        "{}: background {background_colour:?}, top-left pixel {:?}; expected white",
        path.display(),
        &img.pixels[..img.channels]
    );
    let total = (w as usize) * (h as usize);
    let ink = 1.0 - background as f64 / total as f64;
    let summary = format!(
        "{}: {w}×{h} px, {} channels, {} colours, {:.1} % ink",
        path.file_name().unwrap().to_string_lossy(),
        img.channels,
        colours.len(),
        100.0 * ink
    );
    assert!(
        colours.len() >= MIN_COLOURS && ink >= MIN_INK_FRACTION,
        "{} looks blank: {summary}",
        path.display()
    );
    summary
}

#[test]
fn png_decoder_rejects_what_it_must() {
    // The decoder (png.rs) is the test's own; show that it is not a rubber stamp on a real file.
    let mut run = Run::new("sim-png");
    let out = run.path("one");
    sim(&mut run, "one", &[&"--law", &"adrc", &"--out", &out]);
    let good = fs::read(out.join(RUN_FIGURES[0])).unwrap();
    let img = png::decode(&good).expect("a figure decodes");
    assert!(img.width > 0 && img.height > 0);
    // A flipped bit in the image data: the chunk CRC catches it.
    let mut bad = good.clone();
    let mid = bad.len() / 2;
    bad[mid] ^= 0x10;
    assert!(png::decode(&bad).is_err(), "a corrupted IDAT decoded");
    // Truncated (a write that stopped half way).
    assert!(
        png::decode(&good[..good.len() / 2]).is_err(),
        "half a PNG decoded"
    );
    // No signature.
    assert!(
        png::decode(&good[8..]).is_err(),
        "a PNG without its signature decoded"
    );
    // The same flip with the CRC recomputed: now inflate's or zlib's checks (Adler-32, code
    // validity, the decoded length) must catch it.
    let fixed = png::recompute_crcs(&bad);
    assert!(
        png::decode(&fixed).is_err(),
        "corrupted image data with valid CRCs decoded"
    );
    // A blank canvas of the same size is refused by the figure check.
    let blank = png::encode_stored(
        img.width,
        img.height,
        &vec![255u8; (img.width * img.height * 3) as usize],
    );
    let blank_path = run.path("blank.png");
    fs::write(&blank_path, &blank).unwrap();
    let decoded = png::decode(&blank).expect("the blank canvas is a valid PNG");
    assert_eq!((decoded.width, decoded.height), (img.width, img.height));
    let refused = std::panic::catch_unwind(|| check_figure(&blank_path));
    assert!(refused.is_err(), "a blank canvas passed the figure check");
    run.finish();
}
