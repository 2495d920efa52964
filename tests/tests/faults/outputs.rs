//! Reading a fault run's outputs: the columns of `timing.csv`, the plant's tick of each fault
//! the launcher logged in `faults.log`, and the counts and episodes of `summary.json`. Readers
//! only: what the values must be is for the tests to say.

use std::path::Path;

use serde_json::Value;

use crate::judge::Episode;
use crate::plan::fault_config;
use crate::support::csv_rows;

/// `tick_lateness_ns` of `timing.csv` per tick (of the last plant run in the file).
pub fn lateness(out: &Path) -> Vec<(u64, u64)> {
    timing_column(out, "tick_lateness_ns")
}

/// (tick, value) of one column of `timing.csv`, for the last plant run; rows where it is empty
/// (no estimate used, say) are left out.
pub fn timing_column(out: &Path, name: &str) -> Vec<(u64, u64)> {
    let file = out.join("timing.csv");
    let (header, rows) = csv_rows(&file);
    let col = header
        .split(',')
        .position(|c| c == name)
        .unwrap_or_else(|| panic!("{} has no {name}: {header}", file.display()));
    let mut v: Vec<(u64, u64)> = Vec::new();
    let mut last_tick: Option<u64> = None;
    for r in rows {
        let Some(Ok(t)) = r.first().map(|t| t.parse::<u64>()) else {
            continue;
        };
        if last_tick.is_some_and(|p| t <= p) {
            v.clear(); // a new plant run: keep the last one
        }
        last_tick = Some(t);
        if let Some(Ok(x)) = r.get(col).map(|x| x.parse::<u64>()) {
            v.push((t, x));
        }
    }
    v
}

/// The largest value (a plant wake-up lateness, an estimate age) within ticks [from, to],
/// (tick, ms).
pub fn worst_lateness(late: &[(u64, u64)], from: u64, to: u64) -> Option<(u64, f64)> {
    late.iter()
        .filter(|(t, _)| (from..=to).contains(t))
        .max_by_key(|(_, l)| *l)
        .map(|&(t, l)| (t, l as f64 * 1e-6))
}

/// CLOCK_REALTIME − CLOCK_MONOTONIC now, ns (to place `faults.log`'s wall-clock stamps on the
/// plant's CLOCK_MONOTONIC time line).
fn realtime_minus_monotonic_ns() -> i128 {
    let mono = adrc_ipc::clock::monotonic_ns() as i128;
    let real = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as i128);
    real - mono
}

/// The plant's tick at which the launcher injected each fault: `(action, role, tick)` for the
/// `kill`, `freeze` and `restart` lines of `faults.log` (`<date +%s.%N> <action> <role> …`):
/// the tick whose State the plant published last before the stamp, plus the periods since
/// (for a stamp in a gap of the rows, or outside them).
///
/// The launcher sleeps T s from the plant's announcement of tick 0, so 1000·T is only an
/// estimate of the fault's tick; the log and the States' time stamps place it exactly. Not
/// k = (stamp − tick 0)/h: a plant that slipped its schedule (`catch_up_ticks`; dozens of
/// times on a loaded machine) is behind that by every slip.
pub fn logged_fault_ticks(out: &Path, period_s: f64) -> Vec<(String, String, i64)> {
    let (header, rows) = csv_rows(&out.join("timing.csv"));
    let col = header
        .split(',')
        .position(|c| c == "state_publish_ns")
        .expect("timing.csv has state_publish_ns");
    // (publish, tick) in the order written, which is the order published.
    let published: Vec<(i128, i128)> = rows
        .iter()
        .filter_map(|r| {
            let tick = r.first()?.parse::<i128>().ok()?;
            let publish = r.get(col)?.parse::<i128>().ok()?;
            Some((publish, tick))
        })
        .collect();
    let Some(&first) = published.first() else {
        return Vec::new();
    };
    let period_ns = (period_s * 1e9).round() as i128;
    let offset = realtime_minus_monotonic_ns();
    let log = std::fs::read_to_string(out.join("faults.log")).unwrap_or_default();
    log.lines()
        .filter_map(|l| {
            let mut f = l.split_whitespace();
            let stamp = f.next()?;
            let (action, role) = (f.next()?.to_string(), f.next()?.to_string());
            let (secs, frac) = stamp.split_once('.')?;
            let frac = format!("{frac:0<9}");
            let wall =
                secs.parse::<i128>().ok()? * 1_000_000_000 + frac[..9].parse::<i128>().ok()?;
            let mono = wall - offset;
            let n = published.partition_point(|&(p, _)| p <= mono);
            let (p, k) = if n == 0 { first } else { published[n - 1] };
            let tick = k + (mono - p).div_euclid(period_ns);
            Some((action, role, i64::try_from(tick).ok()?))
        })
        .collect()
}

/// The tick of the launcher's `action` on `role` ([`logged_fault_ticks`]), for a run of
/// [`fault_config`].
pub fn logged_fault_tick(out: &Path, action: &str, role: &str) -> u64 {
    let logged = logged_fault_ticks(out, fault_config().scenario.period_s);
    logged
        .iter()
        .find(|(a, r, _)| a == action && r == role)
        .map(|&(_, _, k)| u64::try_from(k).unwrap_or(0))
        .unwrap_or_else(|| panic!("faults.log has no {action} of {role}: {logged:?}"))
}

/// The episodes of `summary.json`'s `faults.<role>.episodes`, in order (none when the role
/// has no record).
pub fn episodes(faults: &Value, role: &str) -> Vec<Episode> {
    faults
        .get(role)
        .and_then(|r| r.get("episodes"))
        .and_then(Value::as_array)
        .map(|eps| {
            eps.iter()
                .filter_map(|e| {
                    Some(Episode {
                        lost: e.get("lost_tick")?.as_u64()?,
                        recovered: e.get("recovered_tick").and_then(Value::as_u64),
                    })
                })
                .collect()
        })
        .unwrap_or_default()
}

/// `faults.<role>.<key>`, which must be there: a record without its counts fails, it does not
/// read as zero.
pub fn role_count(faults: &Value, role: &str, key: &str) -> u64 {
    faults
        .get(role)
        .and_then(|r| r.get(key))
        .and_then(Value::as_u64)
        .unwrap_or_else(|| panic!("summary.json has no integer faults.{role}.{key}: {faults:#}"))
}

pub fn u64_of(summary: &Value, key: &str) -> u64 {
    summary
        .get(key)
        .and_then(Value::as_u64)
        .unwrap_or_else(|| panic!("summary.json has no integer `{key}`: {summary:#}"))
}
