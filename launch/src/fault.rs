//! Fault injection: `kill:NAME@WHEN`, `freeze:NAME@WHEN+D`, `restart:NAME@WHEN`.
//!
//! WHEN is `T` (seconds after the plant's tick 0 on the wall clock) or `kN` (N periods after
//! it: tick N while the plant keeps its schedule). The launcher places the fault on the wall
//! clock from the plant's announcement of tick 0 (`plant: epoch …, realtime T0 ns`), not from
//! when it read the announcement, and writes one `faults.log` line per fault, stamped just
//! before the signal.

use std::fmt;
use std::str::FromStr;

use adrc_common::replica::Replica;

use crate::set::{parse_process_name, process_name, Role};

/// What a fault does to its process.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Action {
    /// SIGKILL: a crash, restarted only under `--restart on-failure`.
    Kill,
    /// SIGSTOP, then SIGCONT after `duration_s`: a process that hangs and comes back.
    Freeze {
        /// How long it stays stopped, s.
        duration_s: f64,
    },
    /// SIGTERM and an immediate restart, whatever the policy: an operator's restart.
    Restart,
    /// SIGUSR1: a controller or observer publishes NaN from then on (a test fault).
    Corrupt,
}

impl Action {
    /// `kill`, `freeze`, `restart`: the word in the spec and in `faults.log`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Action::Kill => "kill",
            Action::Freeze { .. } => "freeze",
            Action::Restart => "restart",
            Action::Corrupt => "corrupt",
        }
    }
}

/// When a fault happens, from the plant's tick 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum When {
    /// Seconds.
    Seconds(f64),
    /// Periods of the plant.
    Ticks(u64),
}

impl When {
    /// Its offset from tick 0, ns, for a plant of period `period_s`.
    #[must_use]
    pub fn offset_ns(self, period_s: f64) -> u64 {
        let s = match self {
            When::Seconds(s) => s,
            When::Ticks(n) => n as f64 * period_s,
        };
        (s * 1e9).round().max(0.0) as u64
    }
}

/// One `--fault`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fault {
    /// What.
    pub action: Action,
    /// To which process: its role,
    pub role: Role,
    /// and which replica of it (B: the standby, `controller-b`).
    pub replica: Replica,
    /// When.
    pub when: When,
}

impl Fault {
    /// The process it targets: `controller`, `observer-b`.
    #[must_use]
    pub fn process(&self) -> &'static str {
        process_name(self.role, self.replica)
    }
}

/// A `--fault` that does not parse.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "bad --fault '{0}': use kill:NAME@WHEN, freeze:NAME@WHEN+D, restart:NAME@WHEN or \
     corrupt:NAME@WHEN (NAME: \
     plant, controller, observer, monitor, controller-b, observer-b; WHEN: T seconds or kN for tick N; D in s)"
)]
pub struct FaultParseError(pub String);

fn seconds(s: &str) -> Option<f64> {
    // Plain decimals only (no sign, exponent, inf or nan), as the old launcher accepted.
    let ok = !s.is_empty()
        && s.chars().all(|c| c.is_ascii_digit() || c == '.')
        && s.matches('.').count() <= 1
        && !s.starts_with('.')
        && !s.ends_with('.');
    ok.then(|| s.parse().ok()).flatten()
}

impl FromStr for Fault {
    type Err = FaultParseError;

    fn from_str(spec: &str) -> Result<Fault, FaultParseError> {
        let bad = || FaultParseError(spec.to_string());
        let (action, rest) = spec.split_once(':').ok_or_else(bad)?;
        let (name, when) = rest.split_once('@').ok_or_else(bad)?;
        let (role, replica) = parse_process_name(name).ok_or_else(bad)?;
        let (when, action) = match action {
            "kill" => (when, Action::Kill),
            "restart" => (when, Action::Restart),
            "corrupt" if role.has_standby() => (when, Action::Corrupt),
            "freeze" => {
                let (when, d) = when.split_once('+').ok_or_else(bad)?;
                let duration_s = seconds(d).ok_or_else(bad)?;
                (when, Action::Freeze { duration_s })
            }
            _ => return Err(bad()),
        };
        let when = match when.strip_prefix('k') {
            Some(n) if !n.is_empty() && n.chars().all(|c| c.is_ascii_digit()) => {
                When::Ticks(n.parse().map_err(|_| bad())?)
            }
            Some(_) => return Err(bad()),
            None => When::Seconds(seconds(when).ok_or_else(bad)?),
        };
        Ok(Fault {
            action,
            role,
            replica,
            when,
        })
    }
}

impl fmt::Display for Fault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}@", self.action.name(), self.process())?;
        match self.when {
            When::Seconds(s) => write!(f, "{s}")?,
            When::Ticks(n) => write!(f, "k{n}")?,
        }
        if let Action::Freeze { duration_s } = self.action {
            write!(f, "+{duration_s}")?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_form_parses() {
        let f: Fault = "kill:controller@2.5".parse().unwrap();
        assert_eq!(
            f,
            Fault {
                action: Action::Kill,
                role: Role::Controller,
                replica: Replica::A,
                when: When::Seconds(2.5)
            }
        );
        let f: Fault = "kill:observer-b@k10".parse().unwrap();
        assert_eq!((f.role, f.replica), (Role::Observer, Replica::B));
        assert_eq!(f.to_string(), "kill:observer-b@k10");
        assert!(
            "kill:plant-b@1".parse::<Fault>().is_err(),
            "the plant has no standby"
        );
        let f: Fault = "corrupt:controller@k200".parse().unwrap();
        assert_eq!(f.action, Action::Corrupt);
        assert_eq!(f.to_string(), "corrupt:controller@k200");
        assert!(
            "corrupt:plant@1".parse::<Fault>().is_err(),
            "only a replicated role can be corrupted"
        );
        let f: Fault = "freeze:observer@k3000+0.3".parse().unwrap();
        assert_eq!(f.action, Action::Freeze { duration_s: 0.3 });
        assert_eq!(f.when, When::Ticks(3000));
        assert_eq!(f.when.offset_ns(0.001), 3_000_000_000);
        let f: Fault = "restart:monitor@4".parse().unwrap();
        assert_eq!(f.action, Action::Restart);
        assert_eq!(f.to_string(), "restart:monitor@4");
        assert_eq!(
            "freeze:plant@k10+1".parse::<Fault>().unwrap().to_string(),
            "freeze:plant@k10+1"
        );
    }

    #[test]
    fn malformed_specs_are_refused_with_the_forms() {
        for spec in [
            "kill",
            "kill:controller",
            "kill:pilot@1",
            "stop:plant@1",
            "kill:plant@-1",
            "kill:plant@1e3",
            "kill:plant@inf",
            "kill:plant@k",
            "kill:plant@k1.5",
            "freeze:plant@1",
            "freeze:plant@1+",
            "freeze:plant@1+nan",
            "kill:plant@.5",
        ] {
            let e = spec.parse::<Fault>().expect_err(spec);
            assert!(e.to_string().contains("use kill:NAME@WHEN"), "{spec}: {e}");
        }
    }
}
