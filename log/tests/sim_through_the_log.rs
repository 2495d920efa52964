//! `sim` through its run log: the paper scenario written to `run.log` and exported must give
//! the `ticks.csv` and `summary.json` that `simulate()` gives, byte for byte, for both laws.

mod common;

use std::path::PathBuf;

use adrc_common::config::{Config, Law};
use adrc_log::export::{export, Options};
use adrc_log::replay::Origin;
use common::{ticks_bytes, TempDir};

fn paper() -> Config {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../config/paper.toml");
    Config::load(&path).expect("config/paper.toml is valid")
}

#[test]
fn the_paper_run_exported_from_its_log_is_simulate_byte_for_byte() {
    let config = paper();
    for law in [Law::Adrc, Law::QuaternionPd] {
        let dir = TempDir::new(law.name());
        let written = adrc_sim::write_run_log(&config, law, &dir.log()).expect("write run.log");
        let done = export(
            dir.path(),
            Options {
                figures: false,
                mcap: false,
            },
        )
        .expect("export");
        let run = adrc_sim::simulate(&config, law).expect("simulate");

        // What `output::write_ticks(simulate().records)` wrote before the log existed: the
        // header, then each record's CSV line.
        let ticks = std::fs::read(dir.path().join("ticks.csv")).unwrap();
        let want = ticks_bytes(&run.records);
        assert!(
            ticks == want,
            "{}: ticks.csv differs from simulate()'s",
            law.name()
        );

        // And the summary sim has always written (SummaryBuilder's fields only).
        let summary = std::fs::read_to_string(dir.path().join("summary.json")).unwrap();
        let want = serde_json::to_string_pretty(&run.summary).unwrap() + "\n";
        assert_eq!(summary, want, "{}", law.name());
        assert_eq!(done.summary, run.summary);

        // An in-process log: no timing, nothing dropped, every record read.
        assert_eq!(done.origin, Origin::InProcess);
        assert!(done.log.dropped().is_none());
        assert_eq!(done.log.records, written.records);
        assert_eq!(done.log.file_bytes, written.bytes);
        let n = run.records.len() as u64;
        assert_eq!(
            written.records,
            4 * n - 1,
            "3 samples and a mark a tick, no last estimate"
        );
        for name in ["timing.csv", "loop_latency.hgrm"] {
            assert!(
                !dir.path().join(name).exists(),
                "{name} of an in-process run"
            );
        }
        let names: Vec<String> = done
            .files
            .iter()
            .map(|f| f.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names, ["ticks.csv", "summary.json"]);
    }
}

#[test]
fn run_loop_hands_over_the_samples_in_the_monitors_order() {
    use adrc_sim::LoopSample;
    let config = common::short_config(0.003);
    let order: Vec<String> = common::samples(&config, Law::Adrc)
        .iter()
        .map(|s| match s {
            LoopSample::State(x) => format!("S{}", x.header.tick),
            LoopSample::Torque(x) => format!("T{}", x.header.tick),
            LoopSample::Estimate(x) => format!("E{}", x.header.tick),
            LoopSample::DrainEnd => "|".to_string(),
        })
        .collect();
    assert_eq!(
        order.join(" "),
        "S0 T0 E1 | S1 T1 E2 | S2 T2 E3 | S3 T3 |",
        "State(k), Torque(k), Estimate(k+1) but after the last tick, a drain mark"
    );
}
