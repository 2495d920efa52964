//! `sim --law both`: exactly the promised files, each figure a real PNG, each law's directory
//! what a single-law run writes and its summary what the in-process `simulate` returns.

use std::collections::BTreeSet;

use adrc_common::config::{Config, Law};

use super::figure_check::check_figure;
use super::outputs::{
    files_below, paper_toml, promised_both, sim, COMPARISON_FIGURES, LAWS, RUN_FILES,
};
use crate::support::{assert_same_bytes, read_json, Run};

#[test]
fn law_both_writes_every_promised_file_and_the_single_law_results() {
    let mut run = Run::new("sim-both");
    let config = paper_toml();
    let out = run.path("both");
    sim(
        &mut run,
        "both",
        &[&"--law", &"both", &"--config", &config, &"--out", &out],
    );

    // Exactly the promised files.
    let found = files_below(&out);
    let want = promised_both(true);
    assert_eq!(
        found,
        want,
        "sim --law both wrote {:?} and lacks {:?}",
        found.difference(&want).collect::<Vec<_>>(),
        want.difference(&found).collect::<Vec<_>>()
    );

    // Every figure a real, non-blank PNG.
    for f in found.iter().filter(|f| f.ends_with(".png")) {
        println!("{}", check_figure(&out.join(f)));
    }

    // It says what it wrote.
    let stdout = run.stdout("both");
    for f in COMPARISON_FIGURES {
        let line = format!("wrote {}", out.join(f).display());
        assert!(stdout.contains(&line), "stdout lacks {line:?}:\n{stdout}");
    }

    // Each law's directory is what a single-law run writes (ticks, summary and config byte for
    // byte), and its summary is the in-process simulation's, field for field.
    let paper = Config::load(&config).expect("config/paper.toml is valid");
    for (law, name) in [(Law::Adrc, LAWS[0]), (Law::QuaternionPd, LAWS[1])] {
        let single = run.path(&format!("single-{name}"));
        run.sim_reference(&format!("single-{name}"), &config, law, &single);
        let listed: BTreeSet<String> = RUN_FILES.iter().map(|f| f.to_string()).collect();
        assert_eq!(files_below(&single), listed, "--no-figures run of {name}");
        for f in RUN_FILES {
            assert_same_bytes(&out.join(name).join(f), &single.join(f));
        }
        let written = read_json(&out.join(name).join("summary.json"));
        let simulated = serde_json::to_value(adrc_sim::simulate(&paper, law).unwrap().summary)
            .expect("a Summary serialises");
        assert_eq!(
            written, simulated,
            "{name}: summary.json is not simulate()'s summary"
        );
        assert_eq!(written["law"], name);
        assert!(
            stdout.contains(&format!("law {name}: 10001 ticks")),
            "{stdout}"
        );
    }
    run.finish();
}
