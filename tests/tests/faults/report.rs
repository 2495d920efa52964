//! The wording of a fault run for its `measured:` line and its failure messages: the verdicts
//! on the clusters nobody injected and the monitor's episodes. Kept out of the checks, which
//! read long enough without it.

use serde_json::Value;

use crate::judge::{Cluster, Machine, Verdict};
use crate::outputs::{episodes, worst_lateness};
use crate::support::noise::Withheld;

/// The verdicts on the clusters nobody injected, for a message.
pub fn describe_verdicts(
    verdicts: &[(Cluster, Vec<Verdict>)],
    late: &[(u64, u64)],
    machine: &Machine,
) -> String {
    if verdicts.is_empty() {
        return String::new();
    }
    let list: Vec<String> = verdicts
        .iter()
        .map(|(c, v)| {
            let why: Vec<String> = v.iter().map(ToString::to_string).collect();
            let worst = worst_lateness(late, c.first.saturating_sub(60), c.last)
                .map_or("?".to_string(), |(k, ms)| format!("{ms:.1} ms at tick {k}"));
            let plant = machine
                .time_of(c.first.saturating_sub(60))
                .zip(machine.time_of(c.last))
                .map_or(Withheld::Unknown, |(a, b)| machine.withheld("plant", a, b));
            format!(
                "{}..={} ({} bad rows; {}; plant wake-up worst {worst}, plant {plant})",
                c.first,
                c.last,
                c.bad_rows,
                if why.is_empty() {
                    "blips only".to_string()
                } else {
                    why.join(", ")
                }
            )
        })
        .collect();
    format!(" | other clusters (not injected): {}", list.join("; "))
}

/// The episodes of every role in `faults`, as `role[lost-recovered,…]`, for the measured line.
pub fn describe_episodes(faults: Option<&Value>) -> Vec<String> {
    ["plant", "controller", "observer", "monitor"]
        .iter()
        .filter_map(|r| {
            let e = faults.map(|f| episodes(f, r)).unwrap_or_default();
            (!e.is_empty()).then(|| {
                let list: Vec<String> = e
                    .iter()
                    .map(|e| {
                        format!(
                            "{}-{}",
                            e.lost,
                            e.recovered.map_or("none".to_string(), |k| k.to_string())
                        )
                    })
                    .collect();
                format!("{r}[{}]", list.join(","))
            })
        })
        .collect()
}
