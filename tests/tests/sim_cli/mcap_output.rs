//! `--mcap` adds `run.mcap` with the whole run in it and changes no other file. Its own module:
//! the only test that reads an MCAP file.

use std::collections::BTreeSet;
use std::fs;

use adrc_common::config::Law;

use super::outputs::{files_below, paper_toml, sim, RUN_FILES};
use crate::support::{assert_same_bytes, Run};

#[test]
fn mcap_adds_run_mcap_and_changes_nothing_else() {
    let mut run = Run::new("sim-mcap");
    let config = paper_toml();
    let out = run.path("mcap");
    sim(
        &mut run,
        "mcap",
        &[
            &"--config",
            &config,
            &"--law",
            &"adrc",
            &"--out",
            &out,
            &"--no-figures",
            &"--mcap",
        ],
    );
    let mut want: BTreeSet<String> = RUN_FILES.iter().map(|f| f.to_string()).collect();
    want.insert("run.mcap".to_string());
    assert_eq!(files_below(&out), want);
    // The other files are a run's without --mcap, byte for byte.
    let plain = run.path("plain");
    run.sim_reference("plain", &config, Law::Adrc, &plain);
    for f in RUN_FILES {
        assert_same_bytes(&out.join(f), &plain.join(f));
    }
    let bytes = fs::read(out.join("run.mcap")).unwrap();
    let s = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("a summary section");
    let stats = s.stats.expect("a statistics record");
    let state = s
        .channels
        .values()
        .find(|c| c.topic == "/state")
        .expect("/state");
    assert_eq!(stats.channel_message_counts.get(&state.id), Some(&10_001));
    // t_k in ns: 0 to the 10 s horizon.
    assert_eq!(
        (stats.message_start_time, stats.message_end_time),
        (0, 10_000_000_000)
    );
    run.finish();
}
