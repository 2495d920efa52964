//! What `sim` promises to write (the test's own lists of files and figures) and how the tests
//! run it. Shared by every test of the binary, so that each checks against the same promise.

use std::collections::BTreeSet;
use std::ffi::OsString;
use std::fs;
use std::path::{Path, PathBuf};
use std::time::Duration;

use crate::support::{bin, describe, workspace_dir, Run};

/// What docs/outputs.md ("The in-process reference", "A run directory holds") and `sim --help`
/// promise; the test's own list, so that a file dropped or renamed in the code fails here.
pub(crate) const LAWS: [&str; 2] = ["adrc", "quaternion-pd"];
/// The files of every run directory.
pub(crate) const RUN_FILES: [&str; 4] = ["run.log", "ticks.csv", "summary.json", "config.toml"];
/// The figures of every run directory (Figures 3–6 of the paper for that run).
pub(crate) const RUN_FIGURES: [&str; 4] = [
    "fig3_quaternion.png",
    "fig4_angular_velocity.png",
    "fig5_disturbance.png",
    "fig6_torque.png",
];
/// The comparison figures `--law both` writes beside the two run directories.
pub(crate) const COMPARISON_FIGURES: [&str; 5] = [
    "compare_fig3_quaternion.png",
    "compare_fig4_angular_velocity.png",
    "compare_fig6_torque.png",
    "fig7_ise_beta.png",
    "fig8_ise_omega_e.png",
];

/// A 10 s scenario takes ~10 ms per law and ~0.6 s with the figures on this VM; a minute means
/// it hangs, not that it is slow.
const SIM_TIMEOUT: Duration = Duration::from_secs(60);

pub(crate) fn paper_toml() -> PathBuf {
    workspace_dir().join("config/paper.toml")
}

/// Runs `sim args`, which must exit 0.
pub(crate) fn sim(run: &mut Run, name: &str, args: &[&dyn AsRef<std::ffi::OsStr>]) {
    let args: Vec<OsString> = args.iter().map(|a| a.as_ref().to_owned()).collect();
    let status = run.run_tool(name, &bin("sim"), args, SIM_TIMEOUT);
    if !status.success() {
        run.fail(&format!("{name}: sim exited {}", describe(status)));
    }
}

/// Every file below `dir`, as paths relative to it.
pub(crate) fn files_below(dir: &Path) -> BTreeSet<String> {
    fn walk(root: &Path, dir: &Path, out: &mut BTreeSet<String>) {
        let entries =
            fs::read_dir(dir).unwrap_or_else(|e| panic!("cannot list {}: {e}", dir.display()));
        for e in entries.flatten() {
            let path = e.path();
            if path.is_dir() {
                walk(root, &path, out);
            } else {
                out.insert(path.strip_prefix(root).unwrap().display().to_string());
            }
        }
    }
    let mut out = BTreeSet::new();
    walk(dir, dir, &mut out);
    out
}

/// What `sim --law both` (with figures) must leave in its output directory, and nothing else
/// (no `.tmp` of an interrupted atomic write, no stray file).
pub(crate) fn promised_both(figures: bool) -> BTreeSet<String> {
    let mut want = BTreeSet::new();
    for law in LAWS {
        for f in RUN_FILES {
            want.insert(format!("{law}/{f}"));
        }
        if figures {
            for f in RUN_FIGURES {
                want.insert(format!("{law}/{f}"));
            }
        }
    }
    if figures {
        want.extend(COMPARISON_FIGURES.iter().map(|f| f.to_string()));
    }
    want
}
