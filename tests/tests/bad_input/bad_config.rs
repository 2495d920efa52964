//! Unreadable, malformed and out-of-range config files: every process and the launcher give one
//! clear error each and leave nothing behind. Together because each bad file is tried on all of
//! them with the same expectations ([`BadConfig`]).

use std::ffi::OsString;
use std::path::{Path, PathBuf};

use super::harness::{process_args, QUICK_TIMEOUT};
use crate::support::{self, bin, describe, files_below, leftover_files, machine_serial, Run};

/// A config the processes must refuse: the case, the file, what the message must contain.
pub(crate) struct BadConfig {
    case: &'static str,
    path: PathBuf,
    needles: Vec<String>,
}

impl BadConfig {
    /// `who` refused the file: exit 2, and its stderr names what is wrong (every needle).
    fn assert_refused(&self, who: &str, status: std::process::ExitStatus, stderr: &str) {
        assert_eq!(
            status.code(),
            Some(2),
            "{who} with {} config: expected exit 2, got {}; stderr:\n{stderr}",
            self.case,
            describe(status)
        );
        for n in &self.needles {
            assert!(
                stderr.contains(n.as_str()),
                "{who} with {} config: the error does not contain {n:?}:\n{stderr}",
                self.case
            );
        }
    }

    /// `who`, refusing the file, left no iceoryx2 file of `prefix` and did not create `out`.
    fn assert_left_nothing(&self, who: &str, prefix: &str, out: &Path) {
        let left = leftover_files(prefix);
        assert!(
            left.is_empty(),
            "{who} refused a {} config but left iceoryx2 files: {left:#?}",
            self.case
        );
        assert!(
            !out.exists(),
            "{who} refused a {} config but created {}",
            self.case,
            out.display()
        );
    }
}

/// Each of plant, controller, observer, monitor refuses `bad`: exit 2, exactly one
/// `<binary>: error:` naming the problem, no iceoryx2 file of the prefix, no new file in the
/// run directory, no monitor output directory.
fn refused_leaving_nothing_behind(run: &mut Run, bad: &BadConfig) {
    let prefix = run.prefix.clone();
    for binary in ["plant", "controller", "observer", "monitor"] {
        let before = files_below(&run.dir);
        let out = run.path(&format!("out-{}-{binary}", bad.case));
        let args = process_args(binary, &bad.path, &prefix, &out);
        let name = format!("{}-{binary}", bad.case);
        let status = run.run_tool(&name, &bin(binary), args, QUICK_TIMEOUT);
        let stderr = run.stderr(&name);
        bad.assert_refused(binary, status, &stderr);
        let head = format!("{binary}: error: ");
        assert!(
            stderr.starts_with(&head) && stderr.matches(&head).count() == 1,
            "{binary} with {} config: expected exactly one `{head}...`, got:\n{stderr}",
            bad.case
        );
        assert!(
            !stderr.contains("warning"),
            "{binary} with {} config: warnings besides the error:\n{stderr}",
            bad.case
        );
        if binary == "plant" {
            eprintln!("{} config -> {}", bad.case, stderr.trim_end());
        }
        bad.assert_left_nothing(binary, &prefix, &out);
        let after = files_below(&run.dir);
        assert_eq!(
            after, before,
            "{binary} refused a {} config but changed the run directory",
            bad.case
        );
    }
}

#[test]
fn bad_config_files_give_one_clear_error_and_leave_nothing_behind() {
    let _serial = machine_serial();
    let mut run = Run::new("bad-config");
    // Unreadable: the tests run as root, so a chmod 000 file would still be readable; a
    // directory is not.
    let dir = run.path("config-is-a-directory.toml");
    std::fs::create_dir_all(&dir).expect("create the directory");
    let malformed = run.write_file(
        "malformed.toml",
        "[vehicle]\ninertia_kg_m2 = [1.09e-5, 1.10e-5, 2.11e-5]\n\
         torque_limit_nm = [9.6e-3, 9.6e-3 4.9e-3]\n",
    );
    let fraction = run.write_file(
        "deadline-fraction.toml",
        "[runtime]\ndeadline_fraction = 2\n",
    );
    let priority = run.write_file(
        "fifo-priority.toml",
        "[runtime.controller]\nfifo_priority = 100\n",
    );
    let cases = [
        BadConfig {
            case: "unreadable",
            needles: vec![
                format!("cannot read config file {}", dir.display()),
                "Is a directory".to_string(),
            ],
            path: dir,
        },
        BadConfig {
            case: "malformed",
            needles: vec![
                format!("invalid config file {}", malformed.display()),
                "line 3".to_string(),
            ],
            path: malformed,
        },
        BadConfig {
            case: "out-of-range",
            needles: vec!["`runtime.deadline_fraction` must be in (0, 1) (got 2)".to_string()],
            path: fraction,
        },
        BadConfig {
            case: "bad-priority",
            needles: vec![
                "`runtime.controller.fifo_priority` must be in 1..=99 (got 100)".to_string(),
            ],
            path: priority,
        },
    ];
    for bad in &cases {
        refused_leaving_nothing_behind(&mut run, bad);
        launcher_refuses_leaving_nothing_behind(&mut run, bad);
    }
    run.finish();
}

/// `scripts/launch.sh` with `bad` validates it once, before starting anything: exit 2, one
/// error line naming the field, no run directory, no iceoryx2 file.
fn launcher_refuses_leaving_nothing_behind(run: &mut Run, bad: &BadConfig) {
    let prefix = run.prefix.clone();
    let out = run.path(&format!("launch-{}", bad.case));
    let args: Vec<OsString> = vec![
        "--config".into(),
        bad.path.clone().into(),
        "--out".into(),
        out.clone().into(),
        "--prefix".into(),
        prefix.clone().into(),
        "--bin-dir".into(),
        support::bin_dir().into(),
        "--no-figures".into(),
    ];
    let name = format!("launch-{}", bad.case);
    let script = support::workspace_dir().join("scripts/launch.sh");
    let status = run.run_tool(&name, &script, args, QUICK_TIMEOUT);
    let stderr = run.stderr(&name);
    bad.assert_refused("launch.sh", status, &stderr);
    let errors: Vec<&str> = stderr.lines().filter(|l| l.contains("error")).collect();
    assert!(
        errors.len() == 1
            && errors[0].starts_with("launch: error: invalid configuration, nothing was started: "),
        "launch.sh with {} config: expected one line naming the field, got:\n{stderr}",
        bad.case
    );
    bad.assert_left_nothing("launch.sh", &prefix, &out);
}
