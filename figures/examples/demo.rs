//! Renders every figure from synthetic ADRC and quaternion-PD runs.
//!
//! ```text
//! cargo run -p adrc-figures --example demo -- /tmp/figures-demo
//! ```
//! writes the PNGs to `<out>/{adrc,quaternion-pd}/` and `<out>/compare/`.

#[path = "../tests/common/mod.rs"]
mod common;

use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = PathBuf::from(
        std::env::args()
            .nth(1)
            .unwrap_or_else(|| "/tmp/figures-demo".to_string()),
    );
    let mut runs = Vec::new();
    for law in ["adrc", "quaternion-pd"] {
        let run = common::synthetic_run(law, 10.0, 1e-3);
        for p in adrc_figures::render_run(&run, &out.join(law))? {
            println!("{}", p.display());
        }
        runs.push(run);
    }
    for p in adrc_figures::render_comparison(&runs[0], &runs[1], &out.join("compare"))? {
        println!("{}", p.display());
    }
    Ok(())
}
