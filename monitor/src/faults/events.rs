//! The loss and recovery events the monitor prints on stderr as they happen.

use std::fmt;

use super::{How, Process, Subject};

/// What the monitor prints on stderr when it happens.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FaultEvent {
    /// A role was lost.
    Lost {
        /// The role, or the replica.
        who: Subject,
        /// First tick it failed.
        tick: u64,
        /// t of that tick, s.
        t_s: f64,
        /// How it was seen.
        how: How,
    },
    /// A lost role's node was found dead after it had gone silent.
    NodeGone {
        /// The role, or the replica.
        who: Subject,
        /// The tick it was lost at.
        since_tick: u64,
    },
    /// A lost role works again.
    Recovered {
        /// The role, or the replica.
        who: Subject,
        /// First tick it worked again.
        tick: u64,
        /// t of that tick, s.
        t_s: f64,
        /// Ticks since the loss (`None` across a plant restart).
        after_ticks: Option<u64>,
        /// Wall time of the outage, s, when known.
        outage_s: Option<f64>,
    },
}

impl fmt::Display for FaultEvent {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            FaultEvent::Lost {
                who,
                tick,
                t_s,
                how,
            } => write!(f, "{who} lost at tick {tick} (t={t_s:.3}s, {})", how.name()),
            FaultEvent::NodeGone { who, since_tick } => {
                write!(f, "{who} node is gone (lost since tick {since_tick})")
            }
            FaultEvent::Recovered {
                who,
                tick,
                t_s,
                after_ticks,
                outage_s,
            } => {
                write!(f, "{who} recovered at tick {tick} (t={t_s:.3}s)")?;
                match (after_ticks, outage_s) {
                    (Some(n), Some(s)) if who == Subject::Role(Process::Plant) => {
                        write!(f, " after {n} ticks, {s:.3} s without a State")
                    }
                    (Some(n), _) => write!(f, " after {n} ticks"),
                    (None, Some(s)) => write!(f, " on a new plant epoch, after {s:.3} s"),
                    (None, None) => write!(f, " on a new plant epoch"),
                }
            }
        }
    }
}
