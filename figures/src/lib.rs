//! PNG figures for the ADRC attitude-control reproduction.
//!
//! This crate turns simulation run directories into the simulation figures
//! 3–8 of Guerrero-Castellanos et al., *Bounded Attitude Control with Active
//! Disturbance Rejection Capabilities for Multirotor UAVs* (Applied Sciences,
//! 2021, Section 5), for the two control laws of the project: `adrc` (the
//! proposed bounded law (16) with the extended state observer (13)) and
//! `quaternion-pd` (the comparison law (17)).
//!
//! A run directory holds `ticks.csv` (one row per control tick, columns
//! located by header name) and `summary.json` (law name, ISE indices and
//! actuator bounds); see [`load_run`] for the exact format.
//!
//! * [`load_run`] parses a run directory into a [`Run`].
//! * [`render_run`] writes the single-run figures `fig3_quaternion.png`,
//!   `fig4_angular_velocity.png`, `fig5_disturbance.png`, `fig6_torque.png`.
//! * [`render_comparison`] writes the paper-style side-by-side figures
//!   `compare_fig3_quaternion.png`, `compare_fig4_angular_velocity.png`,
//!   `compare_fig6_torque.png` (left column `adrc`, right column
//!   `quaternion-pd`) and the ISE bar charts `fig7_ise_beta.png` and
//!   `fig8_ise_omega_e.png`.
//!
//! ```no_run
//! use std::path::Path;
//! # fn main() -> Result<(), adrc_figures::FigureError> {
//! let adrc = adrc_figures::load_run(Path::new("runs/adrc"))?;
//! let pd = adrc_figures::load_run(Path::new("runs/quaternion-pd"))?;
//! adrc_figures::render_run(&adrc, Path::new("figures/adrc"))?;
//! adrc_figures::render_run(&pd, Path::new("figures/quaternion-pd"))?;
//! adrc_figures::render_comparison(&adrc, &pd, Path::new("figures"))?;
//! # Ok(())
//! # }
//! ```
//!
//! Rendering is pure Rust: plotters' bitmap backend encodes the PNGs and
//! text is rasterised with `ab_glyph` from the DejaVu Sans font embedded by
//! the `dejavu` crate, so no system fonts or C libraries are needed.
//! Long runs are decimated per pixel column (minimum and maximum kept), so
//! peaks such as the disturbance pulses stay visible. Nothing here panics on
//! bad input: malformed files and unusable runs give a [`FigureError`].

#![deny(missing_docs)]

mod error;
mod figures;
mod load;
mod plot;
mod text;

pub use error::FigureError;
pub use figures::{
    render_comparison, render_run, COMPARISON_FILES, RUN_FILES, SIZE_COMPARE_THREE,
    SIZE_COMPARE_TWO, SIZE_FIG7, SIZE_FIG8, SIZE_THREE_PANELS, SIZE_TWO_PANELS,
};
pub use load::{load_run, Run, REQUIRED_COLUMNS, SUMMARY_FILE, TICKS_FILE};
