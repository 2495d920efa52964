//! The monitor's fault record (`summary.json`'s `faults` section) against the data of the run:
//! the faulted role's episode where the data shows the fault, and no other episode the data
//! and the machine do not explain.

use serde_json::Value;

use crate::bounds::PLANT_SILENCE_NS;
use crate::judge::{explains, Cluster, Episode, Machine, EPISODE_JOIN_TICKS};
use crate::outputs::{episodes, role_count};
use crate::plan::Action;
use crate::support::TickRow;

/// What the data of a run shows, for judging the monitor's record of it.
pub struct Evidence<'a> {
    /// Every row of `ticks.csv`.
    pub rows: &'a [TickRow],
    /// The rows of the judged plant run.
    pub judged: &'a [TickRow],
    /// Clusters of bad rows in the judged plant run.
    pub found: &'a [Cluster],
    /// The clusters of `found` nobody injected that the machine explains.
    pub explained: &'a [Cluster],
    /// The fault's own cluster, where the data shows one.
    pub cluster: Option<Cluster>,
    /// The first row with fresh torque after the fault.
    pub fresh: u64,
    /// A killed monitor's last tick in the log and its successor's first (consecutive: the
    /// history fills the down time).
    pub monitor_gap: Option<(u64, u64)>,
    pub machine: &'a Machine<'a>,
}

/// The `faults` section agrees with the data: each faulted role has an episode matching the
/// fault, and every other episode of every role is one the data shows and the machine
/// explains (a stall it withheld the CPU for, or a plant it left unscheduled past the
/// monitor's silence threshold).
pub fn check_episodes(faults: &Value, name: &str, action: Action, roles: &[&str], data: &Evidence) {
    let (cluster, fresh, monitor_gap) = (data.cluster, data.fresh, data.monitor_gap);
    let last_tick = data.judged.last().map_or(0, |r| r.tick);
    let matching = |role: &str, e: &Episode| -> bool {
        if !roles.contains(&role) || (action == Action::Freeze && role == "monitor") {
            // A frozen monitor cannot see its own freeze.
            return false;
        }
        match (role, action) {
            ("plant", Action::Kill) => {
                let last_old = data
                    .rows
                    .iter()
                    .filter(|r| r.segment == 0)
                    .map(|r| r.tick)
                    .max()
                    .unwrap_or(0);
                e.lost.abs_diff(last_old + 1) <= 5 && e.recovered == Some(0)
            }
            ("monitor", Action::Kill) => {
                let (a, b) = monitor_gap.unwrap_or((0, 0));
                e.lost == a + 1 && e.recovered == Some(b)
            }
            ("plant", Action::Freeze) => {
                e.lost.abs_diff(fresh) <= 400 && e.recovered.is_some_and(|k| k <= fresh + 5)
            }
            _ => {
                let c = cluster.expect("the fault's episode in the data");
                explains(&c, e) && e.recovered.is_some()
            }
        }
    };
    // A plant the machine left unscheduled for the monitor's silence threshold: one late
    // wake-up (seen in CI: 70.9 ms at tick 465 of a monitor freeze), no bad row.
    let plant_unscheduled = |e: &Episode| -> bool {
        e.recovered.is_some()
            && data
                .machine
                .late
                .iter()
                .filter(|(k, ns)| {
                    (e.lost.saturating_sub(2)..=e.lost + 2).contains(k)
                        && 2 * *ns >= PLANT_SILENCE_NS
                })
                .any(|&(k, ns)| data.machine.explains_plant_lateness(k, ns).0)
    };
    for role in ["plant", "controller", "observer", "monitor"] {
        let eps = episodes(faults, role);
        for e in &eps {
            if matching(role, e) {
                continue;
            }
            if role == "plant" && plant_unscheduled(e) {
                continue;
            }
            let by_machine = data.explained.iter().find(|c| explains(c, e));
            let Some(c) = by_machine else {
                panic!(
                    "after the {name}, summary.json records a {role} episode {e:?} that is \
                     neither the injected fault nor a stall the data shows and the machine \
                     explains (clusters {:?}, the machine's {:?}):\n{faults:#}",
                    data.found, data.explained
                );
            };
            assert!(
                e.recovered.is_some() || c.last + EPISODE_JOIN_TICKS >= last_tick,
                "the {role} episode {e:?} was left open, but its bad rows end at {} of \
                 {last_tick}",
                c.last
            );
        }
        let recovered = eps.iter().filter(|e| e.recovered.is_some()).count() as u64;
        assert_eq!(
            role_count(faults, role, "recoveries"),
            recovered,
            "faults.{role}.recoveries against its recovered episodes {eps:?}"
        );
        if matching_expected(role, action, roles) {
            assert!(
                eps.iter().any(|e| matching(role, e)),
                "summary.json's faults.{role} does not record the {name} (loss and recovery) \
                 matching the data (episode in ticks.csv: {cluster:?}, fresh tick {fresh}, \
                 monitor gap {monitor_gap:?}): {eps:?}\n{faults:#}"
            );
        }
        if action == Action::Freeze && roles == ["monitor"] && role == "monitor" {
            assert!(
                eps.is_empty(),
                "a frozen monitor recorded episodes of itself {eps:?}"
            );
        }
    }
}

/// Whether the monitor must record an episode of `role` for this fault.
fn matching_expected(role: &str, action: Action, roles: &[&str]) -> bool {
    roles.contains(&role) && !(action == Action::Freeze && role == "monitor")
}
