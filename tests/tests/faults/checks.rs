//! Checks of a fault run that stand on their own, apart from the recovery and the machine's
//! evidence: the plant kept ticking, a monitor fault went unnoticed by the loop, a restarted
//! plant's peers resynced, a thawed plant re-anchored its schedule. Split out of
//! [`crate::matrix::fault_test`] so that it reads as the sequence of its checks.

use std::ops::RangeInclusive;

use serde_json::Value;

use crate::bounds::PLANT_LATE_MAX_NS;
use crate::judge::{resynced, Cluster, Machine, STARTUP_TICKS};
use crate::outputs::{episodes, u64_of};
use crate::plan::FREEZE_S;
use crate::support::{flag, TickRow};

/// The plant kept ticking: `ticks.csv` holds every tick of the horizon, in order, in one plant
/// run, or in two when the plant was killed (the first without gaps up to the kill, the second
/// complete); a killed monitor loses no tick. Returns the number of plant runs and a killed
/// monitor's gap (its predecessor's last tick and its own first).
pub fn assert_plant_kept_ticking(
    rows: &[TickRow],
    summary: &Value,
    n: u64,
    plant_killed: bool,
    monitor_killed: bool,
) -> (usize, Option<(u64, u64)>) {
    let segments = rows.last().map_or(0, |r| r.segment + 1);
    let ticks_of = |seg: usize| -> Vec<u64> {
        rows.iter()
            .filter(|r| r.segment == seg)
            .map(|r| r.tick)
            .collect()
    };
    let all: Vec<u64> = (0..=n).collect();
    let mut monitor_gap: Option<(u64, u64)> = None;
    if plant_killed {
        assert_eq!(
            segments, 2,
            "a killed plant restarts once with a new run from tick 0: {segments} runs in \
             ticks.csv"
        );
        let first = ticks_of(0);
        let k = *first.last().expect("rows before the kill");
        assert_eq!(
            first,
            (0..=k).collect::<Vec<_>>(),
            "the first plant run has gaps"
        );
        assert_eq!(
            ticks_of(1),
            all,
            "the restarted plant's run must have every tick"
        );
    } else {
        assert_eq!(
            segments, 1,
            "the plant restarted although it was not killed"
        );
        let ticks = ticks_of(0);
        if monitor_killed {
            // The publishers' history covers a monitor's down time (issue 9): the restarted
            // monitor appends what its predecessor had not recorded, so nothing is lost.
            assert_eq!(
                ticks, all,
                "a killed and restarted monitor must lose no tick: ticks.csv must hold every \
                 tick 0..={n} once, in order"
            );
            assert_eq!(
                u64_of(summary, "lost_ticks"),
                0,
                "lost_ticks of a killed and restarted monitor"
            );
            // Its episode runs from the first tick after the log's last to the first the
            // restarted one recorded: the same tick, as nothing was missed.
            let eps = summary
                .get("faults")
                .map(|f| episodes(f, "monitor"))
                .unwrap_or_default();
            let e = eps
                .first()
                .unwrap_or_else(|| panic!("no monitor episode in summary.json: {summary:#}"));
            assert_eq!(
                e.recovered,
                Some(e.lost),
                "the restarted monitor's first recorded tick must follow its predecessor's \
                 last: {eps:?}"
            );
            monitor_gap = Some((e.lost - 1, e.lost));
        } else {
            assert_eq!(
                ticks, all,
                "ticks.csv must hold every tick 0..={n} in order"
            );
            assert_eq!(u64_of(summary, "lost_ticks"), 0, "lost_ticks");
        }
    }
    (segments, monitor_gap)
}

/// "Nothing else notices" a monitor fault (see the call): within `window`, no cluster the
/// machine does not explain, and no schedule slip or late plant wake-up it does not explain.
pub fn assert_monitor_fault_unnoticed(
    name: &str,
    window: &RangeInclusive<u64>,
    found: &[Cluster],
    explained: &[Cluster],
    judged: &[TickRow],
    late: &[(u64, u64)],
    machine: &Machine,
) {
    let noticed: Vec<Cluster> = found
        .iter()
        .filter(|c| window.contains(&c.first) || window.contains(&c.last))
        .filter(|c| !explained.contains(c))
        .copied()
        .collect();
    assert!(
        noticed.is_empty(),
        "a {name} must change nothing for the loop, yet it shows clusters {noticed:?} \
         within ticks {window:?} that the machine does not explain"
    );
    let slipped: Vec<u64> = judged
        .iter()
        .filter(|r| window.contains(&r.tick) && r.flags & flag::SCHEDULE_SLIPPED != 0)
        .map(|r| r.tick)
        .collect();
    let late_wakeups: Vec<(u64, u64)> = late
        .iter()
        .filter(|(k, ns)| window.contains(k) && (*ns > PLANT_LATE_MAX_NS || slipped.contains(k)))
        .copied()
        .collect();
    for &(k, ns) in &late_wakeups {
        let (ok, w) = machine.explains_plant_lateness(k, ns);
        assert!(
            ok,
            "during the {name} the plant woke {:.1} ms late at tick {k} (schedule slips in \
             the window: {slipped:?}), and the machine withheld it only {w}: a monitor \
             fault must not hold the plant up",
            ns as f64 * 1e-6
        );
    }
    for &k in &slipped {
        assert!(
            late_wakeups.iter().any(|&(t, _)| t == k),
            "the plant slipped its schedule at tick {k} during the {name} and timing.csv has \
             no lateness for it"
        );
    }
}

/// A restarted plant: the controller and the observer resynced on its new epoch.
pub fn assert_plant_resynced(judged: &[TickRow]) {
    // Controller and observer resynced on the new epoch: a torque on every row and the
    // feedforward from the first ticks on. (Later, a stall of this VM may lose a torque or
    // an estimate; the evidence rule above judges those.)
    let start = |r: &&TickRow| r.tick < STARTUP_TICKS;
    let without: Vec<u64> = judged
        .iter()
        .filter(start)
        .filter(|r| !r.has_torque())
        .map(|r| r.tick)
        .collect();
    let degraded: Vec<u64> = judged
        .iter()
        .filter(start)
        .filter(|r| r.flags & flag::DEGRADED != 0)
        .map(|r| r.tick)
        .collect();
    assert!(
        resynced(&without),
        "the restarted plant's first {STARTUP_TICKS} ticks have rows without torque \
         {without:?} (the controller did not resync)"
    );
    // The ESO's first estimates may be a few ticks behind the plant's first States.
    let late: Vec<u64> = degraded.iter().copied().filter(|&k| k >= 5).collect();
    assert!(
        resynced(&late),
        "the restarted plant's run has degraded ticks {degraded:?} (the observer did not \
         resync)"
    );
}

/// A thawed plant re-anchored its schedule at the tick it `resume`d at (or the next).
pub fn assert_plant_reanchored(judged: &[TickRow], resume: u64, summary: &Value) {
    // Back from the freeze, FREEZE_S behind (≫ catch_up_ticks periods): the plant started
    // the late tick at once and kept the period from there, flagging that tick. Stopped
    // while it slept for tick k, it wakes into k already late (its slot was computed before
    // the sleep) and re-anchors at k + 1; stopped anywhere else, at k.
    let slipped: Vec<u64> = judged
        .iter()
        .filter(|r| r.flags & flag::SCHEDULE_SLIPPED != 0)
        .map(|r| r.tick)
        .collect();
    assert!(
        slipped.contains(&resume) || slipped.contains(&(resume + 1)),
        "the plant resumed {:.0} ms late at tick {resume} but did not re-anchor its schedule \
         there or at the next tick (SCHEDULE_SLIPPED at {slipped:?})",
        FREEZE_S * 1e3
    );
    assert_eq!(
        u64_of(summary, "schedule_slips"),
        slipped.len() as u64,
        "schedule_slips of summary.json against the flags of ticks.csv"
    );
}
