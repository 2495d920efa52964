//! The latency percentile chart's panels, from the report's entries.

use std::path::Path;

use crate::plan::HIGH_RATE_HZ;
use crate::plot::{Curve, Panel};
use crate::report::{group, Entry};

/// The chart's panels from the entries.
#[must_use]
pub fn panels(entries: &[Entry], out: &Path) -> Vec<Panel> {
    let hgrm = |e: &Entry| out.join(e.hgrm.clone().unwrap_or_default());
    let wait_color = |w: &str| match w {
        "block" => 0,
        "spin" => 3,
        "yield" => 2,
        "hybrid" => 1,
        "spin/spin/block" => 4,
        "scheduled" => 6,
        _ => 9,
    };
    let mut panels = Vec::new();
    // Per realtime rate: the best layout of each wait strategy, plus the long runs.
    for (g, rate, title) in [
        (
            group::SWEEP_1K,
            1000.0,
            "Realtime 1 kHz, four processes: best layout per wait strategy",
        ),
        (
            group::SWEEP_HI,
            HIGH_RATE_HZ,
            "Realtime 5 kHz, four processes: best layout per wait strategy",
        ),
    ] {
        let mut curves = Vec::new();
        let mut waits: Vec<&str> = Vec::new();
        // The loop's rows; its floor's are in the tables and, for the long runs, below.
        for e in entries.iter().filter(|e| e.group == g && e.kind == "adrc") {
            if !waits.contains(&e.wait.as_str()) {
                waits.push(&e.wait);
            }
        }
        for w in waits {
            // The lowest p99.9 of the strategy, pathological layouts only if nothing else.
            let best = entries
                .iter()
                .filter(|e| {
                    e.group == g && e.kind == "adrc" && e.wait == w && e.latency_ns.is_some()
                })
                .min_by_key(|e| {
                    let pathological = e
                        .note
                        .as_deref()
                        .is_some_and(|n| n.contains("pathological"));
                    (pathological, e.latency_ns.map(|l| l.p999))
                });
            if let Some(e) = best {
                curves.push(Curve {
                    label: format!("{} pin={} ({:.0} s)", e.wait, e.pinning, e.duration_s),
                    hgrm: hgrm(e),
                    dashed: false,
                    color: wait_color(&e.wait),
                });
            }
        }
        for (j, e) in entries
            .iter()
            .filter(|e| e.group == group::LONG && e.rate_hz == Some(rate))
            .enumerate()
        {
            curves.push(Curve {
                label: format!(
                    "{}{} pin={} ({:.0} s, {})",
                    if e.kind == "floor" { "floor: " } else { "" },
                    e.wait,
                    e.pinning,
                    e.duration_s,
                    e.note.as_deref().unwrap_or("")
                ),
                hgrm: hgrm(e),
                dashed: true,
                color: 5 + j,
            });
        }
        // The in-process floor is a computation time per tick, not a latency: it is a row of
        // the tables, never a curve here.
        if !curves.is_empty() {
            panels.push(Panel {
                title: title.into(),
                curves,
            });
        }
    }
    // Lockstep: the fastest layout per wait strategy.
    let mut curves = Vec::new();
    for w in ["block", "spin", "yield", "hybrid", "scheduled"] {
        if let Some(e) = entries
            .iter()
            .filter(|e| {
                e.group == group::LOCKSTEP
                    && e.kind == "adrc"
                    && e.wait == w
                    && e.latency_ns.is_some()
            })
            .max_by(|a, b| a.tick_rate_hz.total_cmp(&b.tick_rate_hz))
        {
            curves.push(Curve {
                label: format!("{w} pin={} ({:.0} ticks/s)", e.pinning, e.tick_rate_hz),
                hgrm: hgrm(e),
                dashed: false,
                color: wait_color(w),
            });
        }
    }
    if !curves.is_empty() {
        panels.push(Panel {
            title: "Lockstep (free-running), four processes: fastest layout per wait strategy"
                .into(),
            curves,
        });
    }
    // Transports, paced at 1 kHz.
    let mut curves = Vec::new();
    for e in entries
        .iter()
        .filter(|e| e.group == group::TRANSPORT && e.rate_hz.is_some())
    {
        // One layout per wait strategy: split if measured, else what there is.
        let has_split = entries.iter().any(|o| {
            o.group == group::TRANSPORT
                && o.rate_hz.is_some()
                && o.wait == e.wait
                && o.pinning == "split"
        });
        if has_split && e.pinning != "split" {
            continue;
        }
        curves.push(Curve {
            label: format!(
                "{} {} pin={}",
                if e.transport == "uds" {
                    "UDS"
                } else {
                    "iceoryx2"
                },
                e.wait,
                e.pinning
            ),
            hgrm: hgrm(e),
            dashed: e.transport == "uds",
            color: wait_color(&e.wait),
        });
    }
    if !curves.is_empty() {
        panels.push(Panel {
            title: "Two processes, 1 kHz: iceoryx2 (solid) vs Unix sockets (dashed)".into(),
            curves,
        });
    }
    panels
}
