//! End-to-end tests: synthetic runs → PNG files.

mod common;

use std::path::{Path, PathBuf};

use adrc_figures::{
    render_comparison, render_run, FigureError, Run, COMPARISON_FILES, RUN_FILES,
    SIZE_COMPARE_THREE, SIZE_COMPARE_TWO, SIZE_FIG7, SIZE_FIG8, SIZE_THREE_PANELS, SIZE_TWO_PANELS,
};
use common::{synthetic_run, TempDir};

const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', b'\r', b'\n', 0x1a, b'\n'];

/// Checks the PNG signature and returns (width, height) from the IHDR chunk.
fn png_size(path: &Path) -> (u32, u32) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(bytes.len() > 24, "{} is too short", path.display());
    assert_eq!(bytes[..8], PNG_SIGNATURE, "{} is not a PNG", path.display());
    assert_eq!(&bytes[12..16], b"IHDR", "{}: first chunk", path.display());
    let be = |s: &[u8]| u32::from_be_bytes([s[0], s[1], s[2], s[3]]);
    (be(&bytes[16..20]), be(&bytes[20..24]))
}

fn check_pngs(paths: &[PathBuf], dir: &Path, names: &[&str], sizes: &[(u32, u32)]) {
    assert_eq!(paths.len(), names.len());
    for ((path, name), size) in paths.iter().zip(names).zip(sizes) {
        assert_eq!(path, &dir.join(name));
        assert!(path.is_file(), "{} missing", path.display());
        assert_eq!(png_size(path), *size, "{}", path.display());
        // A blank white image compresses to a few KB; a figure does not.
        let len = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
        assert!(
            len > 20_000,
            "{} suspiciously small ({len} B)",
            path.display()
        );
    }
}

fn synthetic_runs() -> (Run, Run) {
    (
        synthetic_run("adrc", 2.99, 0.01),
        synthetic_run("quaternion-pd", 2.99, 0.01),
    )
}

#[test]
fn synthetic_runs_are_what_the_figures_expect() {
    let (adrc, pd) = synthetic_runs();
    assert_eq!(adrc.law, "adrc");
    assert_eq!(pd.law, "quaternion-pd");
    assert!(adrc.is_adrc() && !pd.is_adrc());
    assert_eq!(adrc.len(), 300);
    assert_eq!(adrc.ticks, 300);
    assert_eq!(adrc.tick[299], 299);
    assert_eq!(adrc.period_s, 0.01);
    assert!((adrc.t[299] - 2.99).abs() < 1e-12);
    assert_eq!(adrc.torque_limit_nm, [9.6e-3, 9.6e-3, 4.9e-3]);
    assert!(adrc.ise_beta > 0.0 && adrc.ise_omega_e.iter().all(|v| *v > 0.0));
    // The initial attitude of the paper, scalar first.
    assert!((adrc.q[0][0] + 0.36).abs() < 0.01 && (adrc.q[3][0] + 0.62).abs() < 0.01);
    assert_eq!(adrc.qd[0][0], 1.0);
    assert!(pd.zeta_hat.iter().all(|s| s.iter().all(|v| *v == 0.0)));
    adrc.validate().expect("consistent");
}

#[test]
fn renders_single_runs_and_comparison() {
    let tmp = TempDir::new("render");
    let (adrc, pd) = synthetic_runs();
    let single = [
        SIZE_TWO_PANELS,
        SIZE_TWO_PANELS,
        SIZE_THREE_PANELS,
        SIZE_THREE_PANELS,
    ];
    for run in [&adrc, &pd] {
        // A nested, not yet existing output directory is created.
        let out = tmp.path().join("figures").join(&run.law);
        let paths = render_run(run, &out).expect("render_run");
        check_pngs(&paths, &out, &RUN_FILES, &single);
    }
    let out = tmp.path().join("figures/compare");
    let paths = render_comparison(&adrc, &pd, &out).expect("render_comparison");
    check_pngs(
        &paths,
        &out,
        &COMPARISON_FILES,
        &[
            SIZE_COMPARE_TWO,
            SIZE_COMPARE_TWO,
            SIZE_COMPARE_THREE,
            SIZE_FIG7,
            SIZE_FIG8,
        ],
    );
}

#[test]
fn renders_degenerate_runs_without_panicking() {
    let tmp = TempDir::new("degenerate");
    let (adrc, pd) = synthetic_runs();

    // A diverged run: NaN / inf samples, NaN ISE (summary `null`), no bounds.
    let mut bad = adrc.clone();
    for k in 100..150 {
        bad.qe[1][k] = f64::NAN;
        bad.torque[2][k] = f64::INFINITY;
    }
    bad.w[0][10] = 1e300;
    bad.we[1][20] = -1e300;
    bad.t[0] = f64::NAN;
    bad.ise_beta = f64::NAN;
    bad.ise_omega_e = [0.0, f64::NAN, 1e-12];
    bad.torque_limit_nm = [f64::NAN; 3];
    let out = tmp.path().join("bad");
    render_run(&bad, &out).expect("render with NaN");
    render_comparison(&bad, &pd, &out).expect("compare with NaN");

    // A single sample, and a constant signal.
    let mut one = pd.clone();
    for_each_series(&mut one, |s| s.truncate(1));
    one.tick.truncate(1);
    one.flags.truncate(1);
    render_run(&one, &tmp.path().join("one")).expect("render one sample");

    // Empty and inconsistent runs are errors, not panics.
    let mut empty = pd.clone();
    for_each_series(&mut empty, Vec::clear);
    empty.tick.clear();
    empty.flags.clear();
    assert!(matches!(
        render_run(&empty, &tmp.path().join("empty")),
        Err(FigureError::InvalidRun { .. })
    ));
    let mut ragged = pd.clone();
    ragged.we[2].pop();
    let err = render_comparison(&adrc, &ragged, &tmp.path().join("ragged")).unwrap_err();
    assert!(err.to_string().contains("we[2]"), "{err}");
}

#[test]
fn renders_dashed_curves_with_isolated_samples_between_gaps() {
    // A realtime run whose controller missed scattered ticks: the controller columns (ζ̂ is
    // drawn dashed) are NaN on those rows, leaving runs of one or two finite samples. This
    // once hung the dash loop forever; a watchdog thread turns a hang into a failure.
    let tmp = TempDir::new("gaps");
    let mut gappy = synthetic_run("adrc", 10.0, 0.001);
    let n = gappy.t.len();
    for k in (97..n).step_by(181).chain((500..n).step_by(1013)) {
        for i in 0..3 {
            gappy.zeta_hat[i][k] = f64::NAN;
            gappy.zeta[i][k] = f64::NAN;
            gappy.torque[i][k] = f64::NAN;
        }
    }
    let out = tmp.path().join("gappy");
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(render_run(&gappy, &out).map(|files| files.len()));
    });
    let rendered = rx
        .recv_timeout(std::time::Duration::from_secs(60))
        .expect("render_run did not finish within 60 s");
    assert_eq!(rendered.expect("render with gaps"), RUN_FILES.len());
}

fn for_each_series(run: &mut Run, mut f: impl FnMut(&mut Vec<f64>)) {
    f(&mut run.t);
    for s in run.q.iter_mut().chain(&mut run.qd).chain(&mut run.qe) {
        f(s);
    }
    for s in run
        .w
        .iter_mut()
        .chain(&mut run.wd)
        .chain(&mut run.we)
        .chain(&mut run.torque)
        .chain(&mut run.zeta_hat)
        .chain(&mut run.dist)
        .chain(&mut run.zeta)
    {
        f(s);
    }
}

#[test]
fn unwritable_output_is_an_error() {
    let tmp = TempDir::new("unwritable");
    let (adrc, _) = synthetic_runs();
    // A regular file where the output directory should be.
    let blocker = tmp.path().join("blocker");
    std::fs::write(&blocker, b"x").expect("write");
    let err = render_run(&adrc, &blocker.join("sub")).unwrap_err();
    assert!(matches!(err, FigureError::Io { .. }), "{err}");
}
