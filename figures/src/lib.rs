//! PNG figures for the ADRC attitude-control reproduction.
//!
//! This crate turns the data of simulation runs into the simulation figures
//! 3–8 of Guerrero-Castellanos et al., *Bounded Attitude Control with Active
//! Disturbance Rejection Capabilities for Multirotor UAVs* (Applied Sciences,
//! 2021, Section 5), for the two control laws of the project: `adrc` (the
//! proposed bounded law (16) with the extended state observer (13)) and
//! `quaternion-pd` (the comparison law (17)).
//!
//! The crate reads no `ticks.csv`: a [`Run`] is built in memory from the
//! run's ticks ([`Sample`]s, see [`Run::from_samples`]) and its summary
//! values ([`RunInfo`]), by whoever holds them — the export of a run log
//! (`adrc-log export`), or `sim figures`/`sim compare` reading a run
//! directory with the workspace's one `ticks.csv` reader
//! (`adrc_log::ticks_csv`). [`read_summary`] reads the summary values of a
//! run directory's `summary.json`.
//!
//! * [`render_run`] writes the single-run figures `fig3_quaternion.png`,
//!   `fig4_angular_velocity.png`, `fig5_disturbance.png`, `fig6_torque.png`.
//! * [`render_comparison`] writes the paper-style side-by-side figures
//!   `compare_fig3_quaternion.png`, `compare_fig4_angular_velocity.png`,
//!   `compare_fig6_torque.png` (left column `adrc`, right column
//!   `quaternion-pd`) and the ISE bar charts `fig7_ise_beta.png` and
//!   `fig8_ise_omega_e.png`.
//! * [`render_sweep_chart`] draws one index of the robustness sweep (`sim sweep`) against a
//!   varied parameter, both laws on one chart.
//!
//! ```
//! use adrc_figures::{Run, RunInfo, Sample};
//! let info = RunInfo {
//!     law: "adrc".to_string(),
//!     ticks: 1,
//!     period_s: 1e-3,
//!     ise_beta: 0.0,
//!     ise_omega_e: [0.0; 3],
//!     torque_limit_nm: [9.6e-3, 9.6e-3, 4.9e-3],
//! };
//! let sample = Sample {
//!     tick: 0,
//!     t_s: 0.0,
//!     q: [1.0, 0.0, 0.0, 0.0],
//!     w_rad_s: [0.0; 3],
//!     qd: [1.0, 0.0, 0.0, 0.0],
//!     wd_rad_s: [0.0; 3],
//!     qe: [1.0, 0.0, 0.0, 0.0],
//!     we_rad_s: [0.0; 3],
//!     torque_nm: [0.0; 3],
//!     zeta_hat_nm: [0.0; 3],
//!     dist_nm: [0.0; 3],
//!     zeta_nm: [0.0; 3],
//!     flags: 0,
//! };
//! let run = Run::from_samples(info, [sample]);
//! assert_eq!(run.len(), 1);
//! // adrc_figures::render_run(&run, std::path::Path::new("runs/adrc"))?;
//! ```
//!
//! Rendering is pure Rust: plotters' bitmap backend encodes the PNGs and
//! text is rasterised with `ab_glyph` from the DejaVu Sans font embedded by
//! the `dejavu` crate, so no system fonts or C libraries are needed.
//! Long runs are decimated per pixel column (minimum and maximum kept), so
//! peaks such as the disturbance pulses stay visible. Nothing here panics on
//! bad input: a malformed summary and unusable runs give a [`FigureError`].

#![deny(missing_docs)]

mod error;
mod figures;
mod plot;
mod run;
mod summary;
mod sweep;
mod text;

pub use error::FigureError;
pub use figures::{
    render_comparison, render_run, COMPARISON_FILES, RUN_FILES, SIZE_COMPARE_THREE,
    SIZE_COMPARE_TWO, SIZE_FIG7, SIZE_FIG8, SIZE_THREE_PANELS, SIZE_TWO_PANELS,
};
pub use run::{Run, RunInfo, Sample};
pub use summary::{parse_summary, read_summary, SUMMARY_FILE};
pub use sweep::{render_sweep_chart, SweepChart, SweepSeries, SIZE_SWEEP};
