//! The robustness study (docs/robustness.md): `sim sweep` over the default sweep file, its
//! nominal row against the plain paper run, law (16)'s bound in every row, the same sweep
//! through the process set in lockstep, seeded noise repeating bit for bit, and the new config
//! keys refused by the binaries with the field named.

mod support;

use std::ffi::OsString;
use std::fs;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::time::Duration;

use adrc_common::config::{Config, Law};
use adrc_sim::sweep::report::{csv_line, CSV_HEADER};
use adrc_sim::sweep::run::run_tag;
use support::{
    assert_same_bytes, bin, describe, leftover_files, machine_serial, read_json, workspace_dir, Run,
};

/// The default sweep takes about a second in process on this VM (10 ms per run, 52 runs, on two
/// cores, plus the figures): two minutes means it hangs.
const SWEEP_TIMEOUT: Duration = Duration::from_secs(120);
/// A 10 s lockstep run of the process set takes a few seconds here; four of them, with the
/// launcher's start-up and settle, well within this.
const PROCESS_SWEEP_TIMEOUT: Duration = Duration::from_secs(300);

fn default_sweep() -> PathBuf {
    workspace_dir().join("config/sweep.toml")
}

/// `sim args`, which must exit 0.
fn sim(run: &mut Run, name: &str, args: Vec<OsString>, timeout: Duration) {
    let status = run.run_tool(name, &bin("sim"), args, timeout);
    if !status.success() {
        run.fail(&format!("{name}: sim exited {}", describe(status)));
    }
}

fn os(args: &[&dyn AsRef<std::ffi::OsStr>]) -> Vec<OsString> {
    args.iter().map(|a| a.as_ref().to_owned()).collect()
}

/// `sweep.csv` as (header, rows split at commas; no case name of these sweeps has a comma).
fn sweep_rows(dir: &Path) -> (String, Vec<Vec<String>>) {
    let text = fs::read_to_string(dir.join("sweep.csv")).expect("sweep.csv");
    let mut lines = text.lines();
    let header = lines.next().unwrap_or_default().to_string();
    (
        header,
        lines
            .map(|l| l.split(',').map(str::to_string).collect())
            .collect(),
    )
}

fn column(header: &str, name: &str) -> usize {
    header
        .split(',')
        .position(|c| c == name)
        .unwrap_or_else(|| panic!("sweep.csv has no column {name}: {header}"))
}

/// The default sweep, run once by `sim sweep` for the tests of this file that read it, into
/// `target/test-runs/robustness-default/`.
fn default_sweep_dir() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let mut run = Run::new("sweep-default");
        let out = run.path("sweep");
        sim(
            &mut run,
            "sweep",
            os(&[
                &"sweep",
                &"--sweep",
                &default_sweep(),
                &"--out",
                &out,
                &"--jobs",
                &"2",
            ]),
            SWEEP_TIMEOUT,
        );
        let keep = workspace_dir().join("target/test-runs/robustness-default");
        let _ = fs::remove_dir_all(&keep);
        fs::rename(&out, &keep).expect("move the sweep out of the run directory");
        run.finish();
        keep
    })
}

#[test]
fn the_default_sweep_writes_its_table_and_one_figure_per_parameter() {
    let dir = default_sweep_dir();
    let (header, rows) = sweep_rows(dir);
    assert_eq!(header, CSV_HEADER);
    // 26 distinct cases (docs/robustness.md) with both laws.
    assert_eq!(rows.len(), 52, "{rows:?}");
    let md = fs::read_to_string(dir.join("sweep.md")).unwrap();
    assert_eq!(
        md.lines().filter(|l| l.starts_with("| ")).count(),
        53,
        "{md}"
    );
    for p in [
        "delta_all",
        "delta_1",
        "delta_2",
        "delta_3",
        "sigma",
        "delay",
        "omega_o",
        "bound_scale",
    ] {
        let png = fs::read(dir.join(format!("ise_beta_{p}.png"))).unwrap();
        assert!(png.starts_with(b"\x89PNG") && png.len() > 10_000, "{p}");
    }
}

#[test]
fn the_nominal_row_equals_the_plain_paper_run_exactly() {
    let dir = default_sweep_dir();
    let (header, rows) = sweep_rows(dir);
    let mut run = Run::new("sweep-plain");
    let plain = run.path("plain");
    sim(
        &mut run,
        "plain",
        os(&[&"--law", &"both", &"--out", &plain, &"--no-figures"]),
        SWEEP_TIMEOUT,
    );
    let config = Config::default();
    for law in [Law::Adrc, Law::QuaternionPd] {
        // The case with δ = 0, σ = 0, d = 0 (and every other value at the paper's) is `nominal`.
        let nominal: Vec<&Vec<String>> = rows
            .iter()
            .filter(|r| r[0] == "nominal" && r[1] == law.name())
            .collect();
        assert_eq!(nominal.len(), 1, "{law}");
        let got = nominal[0].join(",");
        // The same row from the plain run's ticks.csv: every index bit for bit.
        let records = adrc_log::ticks_csv::read_ticks(&plain.join(law.name()).join("ticks.csv"))
            .expect("the plain run's ticks.csv");
        let expected = adrc_sim::sweep::metrics::row("nominal", &config, law, &records);
        assert_eq!(got, csv_line(&expected), "{law}");
        // And the indices are the plain run's summary.json's.
        let summary = read_json(&plain.join(law.name()).join("summary.json"));
        let num = |name: &str| -> f64 { nominal[0][column(&header, name)].parse().unwrap() };
        assert_eq!(
            num("ise_beta_rad2_s"),
            summary["ise_beta"].as_f64().unwrap()
        );
        for i in 0..3 {
            assert_eq!(
                num(&format!("ise_omega_e{}_rad2_per_s", i + 1)),
                summary["ise_omega_e"][i].as_f64().unwrap()
            );
        }
        assert_eq!(num("qv_final"), summary["qv_norm_final"].as_f64().unwrap());
    }
    run.finish();
}

#[test]
fn law_16_never_commands_over_m2_in_any_row() {
    let (header, rows) = sweep_rows(default_sweep_dir());
    let (ratio, violations) = (
        column(&header, "max_torque_over_m2"),
        column(&header, "bound_violations"),
    );
    let adrc: Vec<&Vec<String>> = rows.iter().filter(|r| r[1] == "adrc").collect();
    assert_eq!(adrc.len(), 26);
    for r in adrc {
        let m: f64 = r[ratio].parse().unwrap();
        assert!(m <= 1.0, "{}: max |Γ_i|/M_i2 = {m}", r[0]);
        assert_eq!(r[violations], "0", "{}", r[0]);
    }
    // The bound is reached where the actuators are weakest: the check is not vacuous.
    let weak = rows
        .iter()
        .find(|r| r[0] == "bound_scale=0.6" && r[1] == "adrc")
        .expect("the bound_scale=0.6 row");
    assert_eq!(weak[ratio], "1.0");
}

#[test]
fn seeded_noise_runs_repeat_bit_for_bit() {
    let mut config = Config::default();
    config.robustness.gyro_noise_rad_s = 0.05;
    config.robustness.noise_seed = 7;
    let a = adrc_sim::simulate(&config, Law::Adrc).unwrap();
    let b = adrc_sim::simulate(&config, Law::Adrc).unwrap();
    assert_eq!(a.records, b.records);
    assert_eq!(a.summary.ise_beta.to_bits(), b.summary.ise_beta.to_bits());
    config.robustness.noise_seed = 8;
    let c = adrc_sim::simulate(&config, Law::Adrc).unwrap();
    assert_ne!(a.summary.ise_beta, c.summary.ise_beta);

    // The sweep: the same bytes on one worker and on two (the order runs finish in differs).
    let mut run = Run::new("sweep-seeded");
    let sweep = run.write_file(
        "noise.toml",
        "seed = 11\n[[parameter]]\nname = \"sigma\"\nkey = \"robustness.gyro_noise_rad_s\"\n\
         values = [0.01, 0.05]\n",
    );
    for (name, jobs) in [("one", "1"), ("two", "2")] {
        let out = run.path(name);
        sim(
            &mut run,
            name,
            os(&[
                &"sweep",
                &"--sweep",
                &sweep,
                &"--out",
                &out,
                &"--jobs",
                &jobs,
                &"--no-figures",
            ]),
            SWEEP_TIMEOUT,
        );
    }
    assert_same_bytes(&run.path("two/sweep.csv"), &run.path("one/sweep.csv"));
    assert_same_bytes(&run.path("two/sweep.md"), &run.path("one/sweep.md"));
    run.finish();
}

#[test]
fn a_sweep_of_two_cases_through_the_processes_equals_the_in_process_rows() {
    let _machine = machine_serial();
    let mut run = Run::new("sweep-proc");
    // The nominal case and one with every departure at once.
    let sweep = run.write_file(
        "two.toml",
        "seed = 5\n[[case]]\nname = \"everything\"\nset = { \
         \"robustness.gyro_noise_rad_s\" = 0.01, \"robustness.measurement_delay_ticks\" = 1, \
         \"robustness.inertia_error[2]\" = 0.15, \"robustness.actuator_bound_scale\" = 0.8, \
         \"robustness.gyro_bias_rad_s\" = 0.002, \"robustness.disturbance_scale\" = 1.2 }\n",
    );
    let in_process = run.path("in-process");
    sim(
        &mut run,
        "in-process",
        os(&[
            &"sweep",
            &"--sweep",
            &sweep,
            &"--out",
            &in_process,
            &"--no-figures",
        ]),
        SWEEP_TIMEOUT,
    );
    let processes = run.path("processes");
    let prefix = run.prefix.clone();
    let derived: Vec<String> = (0..2)
        .flat_map(|c| [Law::Adrc, Law::QuaternionPd].map(|l| format!("{prefix}-{}", run_tag(c, l))))
        .collect();
    let cleanup = DerivedPrefixes(derived.clone());
    sim(
        &mut run,
        "processes",
        os(&[
            &"sweep",
            &"--sweep",
            &sweep,
            &"--out",
            &processes,
            &"--no-figures",
            &"--via",
            &"processes",
            &"--bin-dir",
            &support::bin_dir(),
            &"--prefix",
            &prefix,
            &"--keep-runs",
        ]),
        PROCESS_SWEEP_TIMEOUT,
    );
    assert_same_bytes(&processes.join("sweep.csv"), &in_process.join("sweep.csv"));
    assert_same_bytes(&processes.join("sweep.md"), &in_process.join("sweep.md"));
    let (_, rows) = sweep_rows(&processes);
    assert_eq!(rows.len(), 4);

    // The noisy, delayed, weaker case's ticks.csv through the processes is sim's, byte for byte.
    for law in [Law::Adrc, Law::QuaternionPd] {
        let case_dir = processes.join("processes").join(run_tag(1, law));
        let reference = run.path(&format!("sim-{}", law.name()));
        sim(
            &mut run,
            &format!("sim-{}", law.name()),
            os(&[
                &"--config",
                &case_dir.join("config.toml"),
                &"--law",
                &law.name(),
                &"--out",
                &reference,
                &"--no-figures",
            ]),
            SWEEP_TIMEOUT,
        );
        assert_same_bytes(
            &case_dir.join("run/ticks.csv"),
            &reference.join("ticks.csv"),
        );
    }
    // The launcher removed each run's shared memory itself.
    for p in &derived {
        let left = leftover_files(p);
        assert!(left.is_empty(), "prefix {p} left {left:#?}");
    }
    drop(cleanup);
    run.finish();
}

/// Removes the iceoryx2 resources of the sweep's per-run prefixes, however the test ends.
struct DerivedPrefixes(Vec<String>);

impl Drop for DerivedPrefixes {
    fn drop(&mut self) {
        for p in &self.0 {
            if let Err(e) = adrc_ipc::service::cleanup_run(p) {
                eprintln!("cleanup_run({p}) failed: {e}");
            }
        }
    }
}

#[test]
fn the_new_config_keys_are_refused_by_the_binaries_with_the_field_named() {
    let mut run = Run::new("robust-refusals");
    for (i, (toml, field)) in [
        (
            "[robustness]\ngyro_noise_rad_s = -0.01\n",
            "robustness.gyro_noise_rad_s",
        ),
        (
            "[robustness]\ninertia_error = [0.0, -1.0, 0.0]\n",
            "robustness.inertia_error[1]",
        ),
        (
            "[robustness]\nactuator_bound_scale = 0.0\n",
            "robustness.actuator_bound_scale",
        ),
        (
            "[robustness]\nactuator_bound_scale = 1.5\n",
            "robustness.actuator_bound_scale",
        ),
        (
            "[robustness]\ndisturbance_scale = -2.0\n",
            "robustness.disturbance_scale",
        ),
        (
            "[robustness]\nmeasurement_delay_ticks = 20000\n",
            "robustness.measurement_delay_ticks",
        ),
    ]
    .into_iter()
    .enumerate()
    {
        let config = run.write_file(&format!("bad-{i}.toml"), toml);
        for (binary, args) in [
            (
                "sim",
                os(&[
                    &"--config",
                    &config,
                    &"--no-figures",
                    &"--out",
                    &run.path("never"),
                ]),
            ),
            ("plant", os(&[&"--config", &config, &"--check-config"])),
            ("controller", os(&[&"--config", &config, &"--check-config"])),
        ] {
            let name = format!("{binary}-{i}");
            let status = run.run_tool(&name, &bin(binary), args, SWEEP_TIMEOUT);
            assert_eq!(
                status.code(),
                Some(2),
                "{binary} on {toml:?}: {}",
                describe(status)
            );
            let stderr = run.stderr(&name);
            assert!(
                stderr.contains(&format!("`{field}`")),
                "{binary} on {toml:?}: {stderr}"
            );
        }
    }
    // A sweep value the configuration refuses names the case and the field.
    let sweep = run.write_file(
        "bad-sweep.toml",
        "[[parameter]]\nname = \"scale\"\nkey = \"robustness.actuator_bound_scale\"\n\
         values = [0.5, 1.2]\n",
    );
    let status = run.run_tool(
        "bad-sweep",
        &bin("sim"),
        os(&[&"sweep", &"--sweep", &sweep, &"--out", &run.path("never")]),
        SWEEP_TIMEOUT,
    );
    assert_eq!(status.code(), Some(2), "{}", describe(status));
    let stderr = run.stderr("bad-sweep");
    assert!(
        stderr.contains("sweep case `scale=1.2`")
            && stderr.contains("`robustness.actuator_bound_scale` must be in (0, 1]"),
        "{stderr}"
    );
    assert!(!run.path("never").exists());
    run.finish();
}
