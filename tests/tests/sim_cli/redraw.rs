//! `sim compare` and `sim figures` redraw the figures `--law both` drew, byte for byte, and
//! `--no-figures` draws none: the figures are a function of the run directories alone.

use std::collections::BTreeSet;
use std::fs;

use super::outputs::{
    files_below, paper_toml, promised_both, sim, COMPARISON_FIGURES, LAWS, RUN_FIGURES, RUN_FILES,
};
use crate::support::{assert_same_bytes, Run};

#[test]
fn compare_and_figures_redraw_the_same_pngs_and_no_figures_draws_none() {
    let mut run = Run::new("sim-redraw");
    let config = paper_toml();
    let out = run.path("both");
    sim(
        &mut run,
        "both",
        &[&"--law", &"both", &"--config", &config, &"--out", &out],
    );

    // `sim compare` of the two run directories draws the comparison figures `--law both` drew,
    // byte for byte (the figures are a function of the run directories; plotters is
    // deterministic).
    let cmp = run.path("compare");
    let (adrc, pd) = (out.join(LAWS[0]), out.join(LAWS[1]));
    sim(
        &mut run,
        "compare",
        &[&"compare", &adrc, &pd, &"--out", &cmp],
    );
    let want: BTreeSet<String> = COMPARISON_FIGURES.iter().map(|f| f.to_string()).collect();
    assert_eq!(files_below(&cmp), want);
    for f in COMPARISON_FIGURES {
        assert_same_bytes(&cmp.join(f), &out.join(f));
    }

    // `sim figures` on a copy of a run directory without its figures redraws them, byte for
    // byte, and touches nothing else.
    for law in LAWS {
        let copy = run.path(&format!("redraw-{law}"));
        fs::create_dir_all(&copy).unwrap();
        for f in RUN_FILES {
            fs::copy(out.join(law).join(f), copy.join(f)).unwrap();
        }
        sim(&mut run, &format!("figures-{law}"), &[&"figures", &copy]);
        let mut want: BTreeSet<String> = RUN_FILES.iter().map(|f| f.to_string()).collect();
        want.extend(RUN_FIGURES.iter().map(|f| f.to_string()));
        assert_eq!(files_below(&copy), want, "sim figures on {law}");
        for f in RUN_FIGURES {
            assert_same_bytes(&copy.join(f), &out.join(law).join(f));
        }
    }

    // `--no-figures` with both laws: the run files, no PNG at all.
    let bare = run.path("bare");
    sim(
        &mut run,
        "bare",
        &[
            &"--law",
            &"both",
            &"--config",
            &config,
            &"--out",
            &bare,
            &"--no-figures",
        ],
    );
    assert_eq!(files_below(&bare), promised_both(false));
    for law in LAWS {
        for f in RUN_FILES {
            assert_same_bytes(&bare.join(law).join(f), &out.join(law).join(f));
        }
    }
    run.finish();
}
