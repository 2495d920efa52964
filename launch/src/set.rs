//! The process set of a run, described in TOML (`config/processes.toml`): which processes, in
//! which order, with which restart policy. Like a ROS 2 launch file or a dora dataflow, but
//! only what this loop needs: every role once, the plant last.
//!
//! ```toml
//! [[process]]
//! role = "monitor"
//!
//! [[process]]
//! role = "controller"
//! restart = "on-failure"   # this process only; the others follow --restart
//! max_restarts = 10
//! restart_delay_s = 0.05
//! ```

use std::path::{Path, PathBuf};

use adrc_common::replica::Replica;
use serde::{Deserialize, Serialize};

/// A role of the loop: what the process computes and which iceoryx2 node it brings up.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Role {
    /// Integrates the attitude dynamics (8)/(10), paces the ticks, publishes `State`.
    Plant,
    /// Law (16) or (17): `State` + `Estimate` → `Torque`.
    Controller,
    /// The ESO (13): `Torque` → `Estimate`.
    Observer,
    /// Records every sample, checks the bounds, writes the run's outputs.
    Monitor,
}

impl Role {
    /// Every role, in the default start order: the recorder first (it must hear tick 0), the
    /// plant last (its start is the run's start).
    pub const ALL: [Role; 4] = [Role::Monitor, Role::Observer, Role::Controller, Role::Plant];

    /// Its name: the binary's, the iceoryx2 node's, the one in `pids/` and `logs/`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Role::Plant => "plant",
            Role::Controller => "controller",
            Role::Observer => "observer",
            Role::Monitor => "monitor",
        }
    }

    /// The role called `name`.
    #[must_use]
    pub fn from_name(name: &str) -> Option<Role> {
        Role::ALL.into_iter().find(|r| r.name() == name)
    }

    /// Whether the role can have a hot standby (replica B): the controller and the observer,
    /// whose outputs are deterministic functions of the samples (docs/design.md, Hot standby).
    #[must_use]
    pub fn has_standby(self) -> bool {
        matches!(self, Role::Controller | Role::Observer)
    }

    /// The IPC crate's name for the role.
    #[must_use]
    pub fn ipc(self) -> adrc_ipc::Role {
        match self {
            Role::Plant => adrc_ipc::Role::Plant,
            Role::Controller => adrc_ipc::Role::Controller,
            Role::Observer => adrc_ipc::Role::Observer,
            Role::Monitor => adrc_ipc::Role::Monitor,
        }
    }
}

/// The name of replica `replica` of `role`: `controller`, `controller-b`; also its binary's
/// log, pid file and iceoryx2 node name.
#[must_use]
pub fn process_name(role: Role, replica: Replica) -> &'static str {
    match (role, replica) {
        (Role::Controller, Replica::B) => "controller-b",
        (Role::Observer, Replica::B) => "observer-b",
        (role, _) => role.name(),
    }
}

/// The role and replica a process name names (`observer-b`), if any.
#[must_use]
pub fn parse_process_name(name: &str) -> Option<(Role, Replica)> {
    Role::ALL
        .into_iter()
        .flat_map(|r| Replica::ALL.map(|x| (r, x)))
        .filter(|&(r, x)| x == Replica::A || r.has_standby())
        .find(|&(r, x)| process_name(r, x) == name)
}

/// What happens when a process ends with a failure (a non-zero status or a signal).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Restart {
    /// It stays down; the run goes on without it (the plant holds, then fails safe).
    Never,
    /// It is started again after the delay, up to the maximum number of restarts.
    OnFailure,
}

impl Restart {
    /// `never` or `on-failure`, as in the TOML and on the command line.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Restart::Never => "never",
            Restart::OnFailure => "on-failure",
        }
    }
}

/// A restart policy: what, how often, after how long.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RestartPolicy {
    /// Whether a failed process is restarted.
    pub restart: Restart,
    /// Restarts after failures at most (fault-injected restarts do not count).
    pub max_restarts: u32,
    /// Delay before a restart, s.
    pub restart_delay_s: f64,
}

impl Default for RestartPolicy {
    /// Never restart; when restarting, systemd's `RestartSec` default of 0.1 s (at 1 kHz that
    /// is 100 ticks without the process) and at most 5 restarts.
    fn default() -> RestartPolicy {
        RestartPolicy {
            restart: Restart::Never,
            max_restarts: 5,
            restart_delay_s: 0.1,
        }
    }
}

/// One process of the set, as written in the TOML.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProcessEntry {
    /// Its role.
    pub role: Role,
    /// Which replica of the role: `a` (the default), or `b` for the controller's or the
    /// observer's hot standby.
    #[serde(default, skip_serializing_if = "is_replica_a")]
    pub replica: Replica,
    /// Its binary, a file name in the binary directory or a path (default: the role's name).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub binary: Option<PathBuf>,
    /// Arguments after the common ones (`--config`, `--prefix`, `--mode`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub args: Vec<String>,
    /// This process's restart policy (default: the launcher's `--restart`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub restart: Option<Restart>,
    /// This process's maximum of restarts (default: `--max-restarts`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_restarts: Option<u32>,
    /// This process's restart delay, s (default: `--restart-delay`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub restart_delay_s: Option<f64>,
}

fn is_replica_a(r: &Replica) -> bool {
    *r == Replica::A
}

impl ProcessEntry {
    /// The entry of `role` with every default.
    #[must_use]
    pub fn of(role: Role) -> ProcessEntry {
        ProcessEntry {
            role,
            replica: Replica::A,
            binary: None,
            args: Vec::new(),
            restart: None,
            max_restarts: None,
            restart_delay_s: None,
        }
    }

    /// Its name: its role's, `-b` added for a standby ([`process_name`]).
    #[must_use]
    pub fn name(&self) -> &'static str {
        process_name(self.role, self.replica)
    }

    /// Its policy: its own fields, the launcher's `defaults` where it has none.
    #[must_use]
    pub fn policy(&self, defaults: RestartPolicy) -> RestartPolicy {
        RestartPolicy {
            restart: self.restart.unwrap_or(defaults.restart),
            max_restarts: self.max_restarts.unwrap_or(defaults.max_restarts),
            restart_delay_s: self.restart_delay_s.unwrap_or(defaults.restart_delay_s),
        }
    }

    /// Its program: `binary` (or the role's name) in `bin_dir`, or `binary` itself when it is
    /// a path with a directory.
    #[must_use]
    pub fn program(&self, bin_dir: &Path) -> PathBuf {
        match &self.binary {
            Some(b) if b.components().count() > 1 => b.clone(),
            Some(b) => bin_dir.join(b),
            None => bin_dir.join(self.role.name()),
        }
    }
}

/// A process set that cannot run, naming the field and the constraint.
#[derive(Debug, thiserror::Error)]
pub enum SetError {
    /// Not TOML, or a field of the wrong type or name.
    #[error("{path}: {message}")]
    Parse {
        /// The file.
        path: String,
        /// The parser's message (it names the field and the line).
        message: String,
    },
    /// Valid TOML, but not a set this loop can run.
    #[error("{path}: {message}")]
    Invalid {
        /// The file.
        path: String,
        /// Which field breaks which constraint.
        message: String,
    },
    /// The file cannot be read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// Why.
        source: std::io::Error,
    },
}

/// The process set: its processes in start order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProcessSet {
    /// The processes, in start order.
    pub process: Vec<ProcessEntry>,
}

impl Default for ProcessSet {
    /// Today's set (`config/processes.toml`): monitor, observer, controller, plant, each once,
    /// with the launcher's restart policy.
    fn default() -> ProcessSet {
        ProcessSet {
            process: Role::ALL.into_iter().map(ProcessEntry::of).collect(),
        }
    }
}

impl ProcessSet {
    /// Parses and validates the TOML `text` (`origin` names it in errors).
    pub fn from_toml(text: &str, origin: &str) -> Result<ProcessSet, SetError> {
        let set: ProcessSet = toml::from_str(text).map_err(|e| SetError::Parse {
            path: origin.to_string(),
            message: e.to_string(),
        })?;
        set.validate().map_err(|message| SetError::Invalid {
            path: origin.to_string(),
            message,
        })?;
        Ok(set)
    }

    /// Reads, parses and validates the file at `path`.
    pub fn load(path: &Path) -> Result<ProcessSet, SetError> {
        let text = std::fs::read_to_string(path).map_err(|source| SetError::Io {
            path: path.display().to_string(),
            source,
        })?;
        ProcessSet::from_toml(&text, &path.display().to_string())
    }

    /// Every role exactly once (and a standby of the controller or the observer at most
    /// once), the plant last, restart fields in range. The message names the field and the
    /// constraint.
    pub fn validate(&self) -> Result<(), String> {
        for role in Role::ALL {
            let n = self
                .process
                .iter()
                .filter(|p| p.role == role && p.replica == Replica::A)
                .count();
            if n != 1 {
                return Err(format!(
                    "process: the role `{}` must appear exactly once (found {n})",
                    role.name()
                ));
            }
            let standbys = self
                .process
                .iter()
                .filter(|p| p.role == role && p.replica == Replica::B)
                .count();
            if standbys > 0 && !role.has_standby() {
                return Err(format!(
                    "process: replica = \"b\" is for the controller and the observer only \
                     (found it for `{}`)",
                    role.name()
                ));
            }
            if standbys > 1 {
                return Err(format!(
                    "process: the standby of `{}` must appear at most once (found {standbys})",
                    role.name()
                ));
            }
        }
        if self.process.last().map(|p| p.role) != Some(Role::Plant) {
            return Err(
                "process: the plant must come last: its start is tick 0, and the others \
                        must be listening by then"
                    .to_string(),
            );
        }
        for (i, p) in self.process.iter().enumerate() {
            if let Some(d) = p.restart_delay_s {
                if !(d.is_finite() && (0.0..=60.0).contains(&d)) {
                    return Err(format!(
                        "process[{i}] ({}): restart_delay_s must be within 0..=60 s (got {d})",
                        p.name()
                    ));
                }
            }
            if p.binary.as_ref().is_some_and(|b| b.as_os_str().is_empty()) {
                return Err(format!(
                    "process[{i}] ({}): binary must not be empty",
                    p.name()
                ));
            }
        }
        Ok(())
    }

    /// The entry of `role` (replica A).
    #[must_use]
    pub fn entry(&self, role: Role) -> Option<&ProcessEntry> {
        self.process
            .iter()
            .find(|p| p.role == role && p.replica == Replica::A)
    }

    /// Adds a hot standby (replica B) of each role in `roles` that has none yet, right after
    /// its replica A and with A's binary, arguments and policy (`--standby`).
    ///
    /// # Errors
    /// A role that cannot have a standby (the plant, the monitor).
    pub fn with_standby(mut self, roles: &[Role]) -> Result<ProcessSet, String> {
        for &role in roles {
            if !role.has_standby() {
                return Err(format!(
                    "--standby: only the controller and the observer have a standby (got `{}`)",
                    role.name()
                ));
            }
            if self
                .process
                .iter()
                .any(|p| p.role == role && p.replica == Replica::B)
            {
                continue;
            }
            let Some(i) = self
                .process
                .iter()
                .position(|p| p.role == role && p.replica == Replica::A)
            else {
                continue;
            };
            let b = ProcessEntry {
                replica: Replica::B,
                ..self.process[i].clone()
            };
            self.process.insert(i + 1, b);
        }
        Ok(self)
    }

    /// Whether any process is a standby.
    #[must_use]
    pub fn has_standby(&self) -> bool {
        self.process.iter().any(|p| p.replica == Replica::B)
    }

    /// The set as TOML (what [`ProcessSet::from_toml`] reads back).
    #[must_use]
    pub fn to_toml_string(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }
}

/// What every process of one run is told: its configuration, prefix and mode, and the
/// monitor's and controller's own options.
#[derive(Debug, Clone)]
pub struct RunArgs {
    /// The configuration file (`None`: the built-in paper scenario).
    pub config: Option<PathBuf>,
    /// The run's iceoryx2 prefix.
    pub prefix: String,
    /// The mode every process runs in (the config's, or the launcher's `--mode`).
    pub mode: adrc_common::config::Mode,
    /// The run directory the monitor writes.
    pub out: PathBuf,
    /// The controller's law (`None`: the config's).
    pub law: Option<adrc_common::config::Law>,
    /// The monitor draws the figures at the end.
    pub figures: bool,
    /// The monitor exports the run log at the end (the benchmark exports after measuring).
    pub export: bool,
    /// The export writes `run.mcap` too.
    pub mcap: bool,
}

impl RunArgs {
    /// `--config FILE --prefix P --mode M`: what every process takes.
    #[must_use]
    pub fn common(&self) -> Vec<String> {
        let mut a = Vec::new();
        if let Some(c) = &self.config {
            a.extend(["--config".to_string(), c.display().to_string()]);
        }
        let mode = match self.mode {
            adrc_common::config::Mode::Realtime => "realtime",
            adrc_common::config::Mode::Lockstep => "lockstep",
        };
        a.extend([
            "--prefix".to_string(),
            self.prefix.clone(),
            "--mode".to_string(),
            mode.to_string(),
        ]);
        a
    }

    /// The arguments of `role`: the common ones, its own, then the entry's `args`.
    #[must_use]
    pub fn args_of(&self, entry: &ProcessEntry) -> Vec<String> {
        let mut a = self.common();
        match entry.role {
            Role::Monitor => {
                a.extend(["--out".to_string(), self.out.display().to_string()]);
                if !self.figures {
                    a.push("--no-figures".to_string());
                }
                if !self.export {
                    a.push("--no-export".to_string());
                }
                if self.mcap {
                    a.push("--mcap".to_string());
                }
            }
            Role::Controller => {
                if let Some(law) = self.law {
                    a.extend(["--law".to_string(), law.name().to_string()]);
                }
            }
            Role::Plant | Role::Observer => {}
        }
        if entry.replica != Replica::A {
            a.extend(["--replica".to_string(), entry.replica.letter().to_string()]);
        }
        a.extend(entry.args.iter().cloned());
        a
    }
}

impl ProcessSet {
    /// How to start each process of the set, in order, from the binaries in `bin_dir`, with
    /// `defaults` where an entry has no restart policy of its own.
    #[must_use]
    pub fn specs(
        &self,
        bin_dir: &Path,
        run: &RunArgs,
        defaults: RestartPolicy,
    ) -> Vec<crate::supervisor::Spec> {
        self.process
            .iter()
            .map(|e| crate::supervisor::Spec {
                name: e.name().to_string(),
                role: Some(e.role),
                replica: e.replica,
                program: e.program(bin_dir),
                args: run.args_of(e),
                policy: e.policy(defaults),
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_is_the_four_roles_plant_last() {
        let set = ProcessSet::default();
        let names: Vec<&str> = set.process.iter().map(ProcessEntry::name).collect();
        assert_eq!(names, ["monitor", "observer", "controller", "plant"]);
        set.validate().unwrap();
        let back = ProcessSet::from_toml(&set.to_toml_string(), "round trip").unwrap();
        assert_eq!(back, set);
    }

    #[test]
    fn the_shipped_file_is_the_default() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../config/processes.toml");
        let set = ProcessSet::load(Path::new(path)).unwrap();
        assert_eq!(set, ProcessSet::default());
    }

    #[test]
    fn per_process_policies_override_the_launcher_defaults() {
        let text = "[[process]]\nrole = \"monitor\"\n[[process]]\nrole = \"observer\"\n\
                    [[process]]\nrole = \"controller\"\nrestart = \"on-failure\"\n\
                    max_restarts = 9\nrestart_delay_s = 0.02\n[[process]]\nrole = \"plant\"\n";
        let set = ProcessSet::from_toml(text, "t").unwrap();
        let d = RestartPolicy::default();
        let c = set.entry(Role::Controller).unwrap().policy(d);
        assert_eq!(c.restart, Restart::OnFailure);
        assert_eq!(c.max_restarts, 9);
        assert_eq!(c.restart_delay_s, 0.02);
        assert_eq!(set.entry(Role::Observer).unwrap().policy(d), d);
    }

    fn refusal(text: &str) -> String {
        ProcessSet::from_toml(text, "set.toml")
            .expect_err(text)
            .to_string()
    }

    #[test]
    fn refusals_name_the_field_and_the_constraint() {
        let four = |extra: &str| {
            format!(
                "[[process]]\nrole = \"monitor\"\n[[process]]\nrole = \"observer\"\n\
                 [[process]]\nrole = \"controller\"\n{extra}[[process]]\nrole = \"plant\"\n"
            )
        };
        assert!(refusal(&four("[[process]]\nrole = \"observer\"\n"))
            .contains("`observer` must appear exactly once (found 2)"));
        assert!(refusal("[[process]]\nrole = \"plant\"\n")
            .contains("`monitor` must appear exactly once (found 0)"));
        let plant_first = "[[process]]\nrole = \"plant\"\n[[process]]\nrole = \"monitor\"\n\
                           [[process]]\nrole = \"observer\"\n[[process]]\nrole = \"controller\"\n";
        assert!(refusal(plant_first).contains("the plant must come last"));
        let delay = four("").replace(
            "role = \"controller\"\n",
            "role = \"controller\"\nrestart_delay_s = -1\n",
        );
        assert!(refusal(&delay).contains("(controller): restart_delay_s must be within 0..=60"));
        assert!(
            refusal(&four("").replace("role = \"plant\"", "role = \"pilot\""))
                .contains("unknown variant `pilot`")
        );
        assert!(
            refusal(&four("").replace("role = \"plant\"", "role = \"plant\"\nrestrat = 1"))
                .contains("unknown field `restrat`")
        );
        let policy = four("").replace("role = \"plant\"", "role = \"plant\"\nrestart = \"always\"");
        assert!(refusal(&policy).contains("unknown variant `always`"));
    }

    #[test]
    fn each_role_gets_the_common_arguments_and_its_own() {
        let run = RunArgs {
            config: Some("/c.toml".into()),
            prefix: "p1".into(),
            mode: adrc_common::config::Mode::Lockstep,
            out: "/runs/a".into(),
            law: Some(adrc_common::config::Law::QuaternionPd),
            figures: false,
            export: true,
            mcap: false,
        };
        let specs = ProcessSet::default().specs(Path::new("/bin"), &run, RestartPolicy::default());
        let common = "--config /c.toml --prefix p1 --mode lockstep";
        let line = |i: usize| specs[i].args.join(" ");
        assert_eq!(specs[0].program, Path::new("/bin/monitor"));
        assert_eq!(line(0), format!("{common} --out /runs/a --no-figures"));
        let with_mcap = RunArgs {
            mcap: true,
            ..run.clone()
        };
        let specs_mcap =
            ProcessSet::default().specs(Path::new("/bin"), &with_mcap, RestartPolicy::default());
        assert_eq!(
            specs_mcap[0].args.join(" "),
            format!("{common} --out /runs/a --no-figures --mcap")
        );
        assert_eq!(line(1), common);
        assert_eq!(line(2), format!("{common} --law quaternion-pd"));
        assert_eq!(specs[3].name, "plant");
        assert_eq!(line(3), common);
    }

    #[test]
    fn binaries_resolve_in_the_binary_directory_unless_a_path() {
        let dir = Path::new("/opt/adrc/bin");
        let mut e = ProcessEntry::of(Role::Observer);
        assert_eq!(e.program(dir), dir.join("observer"));
        e.binary = Some("observer-v2".into());
        assert_eq!(e.program(dir), dir.join("observer-v2"));
        e.binary = Some("/usr/local/bin/observer".into());
        assert_eq!(e.program(dir), PathBuf::from("/usr/local/bin/observer"));
    }
}
