//! One tick's time stamps and durations, [`TimingRow`]: a row of `timing.csv` (written by
//! `adrc-log`), its columns and its text form.

use std::io::{self, Write};

/// `timing.csv` in a run directory.
pub const TIMING_FILE: &str = "timing.csv";

/// The columns of `timing.csv` (CLOCK_MONOTONIC time stamps and durations, ns; empty when
/// unknown).
pub const TIMING_HEADER: &str = "tick,state_publish_ns,controller_receive_ns,compute_ns,\
torque_publish_ns,plant_receive_ns,loop_latency_ns,state_hop_ns,torque_hop_ns,estimate_age_ns,\
tick_lateness_ns";

/// One tick's time stamps and durations, ns (`None`: unknown). Serialised (the MCAP export's
/// `/timing`) with the names of its `timing.csv` columns, `null` where unknown.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct TimingRow {
    /// k.
    pub tick: u64,
    /// When the plant published `State(k)`.
    pub state_publish_ns: u64,
    /// When the controller received `State(k)`.
    pub controller_receive_ns: Option<u64>,
    /// The controller's compute time for tick k.
    pub compute_ns: Option<u64>,
    /// When the controller published `Torque(k)`.
    pub torque_publish_ns: Option<u64>,
    /// When the plant received `Torque(k)` (state publish + loop latency).
    pub plant_receive_ns: Option<u64>,
    /// `State(k)` published → `Torque(k)` received by the plant (from `State(k+1)`).
    pub loop_latency_ns: Option<u64>,
    /// `State(k)` published → received by the controller.
    pub state_hop_ns: Option<u64>,
    /// `Torque(k)` published → received by the plant.
    pub torque_hop_ns: Option<u64>,
    /// Age of the estimate used at tick k when the controller received `State(k)`.
    pub estimate_age_ns: Option<u64>,
    /// How late the plant woke for tick k.
    pub tick_lateness_ns: u64,
}

impl TimingRow {
    /// Writes the row as one CSV line (with the newline).
    pub fn write_csv<W: Write>(&self, w: &mut W) -> io::Result<()> {
        let opt = |v: Option<u64>| v.map(|v| v.to_string()).unwrap_or_default();
        writeln!(
            w,
            "{},{},{},{},{},{},{},{},{},{},{}",
            self.tick,
            self.state_publish_ns,
            opt(self.controller_receive_ns),
            opt(self.compute_ns),
            opt(self.torque_publish_ns),
            opt(self.plant_receive_ns),
            opt(self.loop_latency_ns),
            opt(self.state_hop_ns),
            opt(self.torque_hop_ns),
            opt(self.estimate_age_ns),
            self.tick_lateness_ns
        )
    }

    /// Reads back one line written by [`TimingRow::write_csv`]; `None` if it is not one.
    #[must_use]
    pub fn parse_csv(line: &str) -> Option<TimingRow> {
        let cols: Vec<&str> = line.split(',').collect();
        if cols.len() != 11 {
            return None;
        }
        let opt = |i: usize| -> Option<Option<u64>> {
            match cols[i] {
                "" => Some(None),
                v => v.parse().ok().map(Some),
            }
        };
        Some(TimingRow {
            tick: cols[0].parse().ok()?,
            state_publish_ns: cols[1].parse().ok()?,
            controller_receive_ns: opt(2)?,
            compute_ns: opt(3)?,
            torque_publish_ns: opt(4)?,
            plant_receive_ns: opt(5)?,
            loop_latency_ns: opt(6)?,
            state_hop_ns: opt(7)?,
            torque_hop_ns: opt(8)?,
            estimate_age_ns: opt(9)?,
            tick_lateness_ns: cols[10].parse().ok()?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timing_rows_leave_unknown_fields_empty() {
        let row = TimingRow {
            tick: 3,
            state_publish_ns: 100,
            loop_latency_ns: Some(7),
            tick_lateness_ns: 0,
            ..TimingRow::default()
        };
        let mut buf = Vec::new();
        row.write_csv(&mut buf).unwrap();
        assert_eq!(TIMING_HEADER.split(',').count(), 11);
        assert_eq!(String::from_utf8(buf).unwrap(), "3,100,,,,,7,,,,0\n");
        assert_eq!(TimingRow::parse_csv("3,100,,,,,7,,,,0"), Some(row));
    }
}
