//! What the plant applies when the controller's torque does not arrive (docs/design.md, Modes and Faults).
//!
//! Realtime mode never stalls the plant: a missing `Torque(k)` is a deadline miss, the last
//! torque is held for `hold_ticks` ticks, then zero torque is applied (failsafe) until a fresh
//! torque for the current tick arrives.

use adrc_common::flags;
use nalgebra::Vector3;

/// The hold-then-failsafe policy, as a small state machine over ticks.
#[derive(Debug, Clone)]
pub struct TorqueHold {
    hold_ticks: u64,
    last_nm: Vector3<f64>,
    missed_in_a_row: u64,
}

/// The torque to apply this tick and why.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Actuation {
    /// Torque to apply (before actuator saturation), N·m.
    pub torque_nm: Vector3<f64>,
    /// [`flags::DEADLINE_MISSED`], [`flags::TORQUE_HELD`], [`flags::FAILSAFE`] as applicable.
    pub flags: u32,
}

impl TorqueHold {
    /// A policy that holds the last torque for `hold_ticks` missed ticks.
    #[must_use]
    pub fn new(hold_ticks: u64) -> TorqueHold {
        TorqueHold {
            hold_ticks,
            last_nm: Vector3::zeros(),
            missed_in_a_row: 0,
        }
    }

    /// Decides the torque for a tick given the fresh torque, if one arrived in time.
    pub fn next(&mut self, fresh_nm: Option<Vector3<f64>>) -> Actuation {
        match fresh_nm {
            Some(t) => {
                self.last_nm = t;
                self.missed_in_a_row = 0;
                Actuation {
                    torque_nm: t,
                    flags: 0,
                }
            }
            None => {
                self.missed_in_a_row += 1;
                if self.missed_in_a_row <= self.hold_ticks {
                    Actuation {
                        torque_nm: self.last_nm,
                        flags: flags::DEADLINE_MISSED | flags::TORQUE_HELD,
                    }
                } else {
                    Actuation {
                        torque_nm: Vector3::zeros(),
                        flags: flags::DEADLINE_MISSED | flags::FAILSAFE,
                    }
                }
            }
        }
    }

    /// Ticks missed in a row so far.
    #[must_use]
    pub fn missed_in_a_row(&self) -> u64 {
        self.missed_in_a_row
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn holds_then_zeroes_then_resumes_on_fresh_torque() {
        let mut h = TorqueHold::new(2);
        let t = Vector3::new(1e-3, 2e-3, 3e-3);
        assert_eq!(h.next(Some(t)).torque_nm, t);
        let a = h.next(None);
        assert_eq!(
            (a.torque_nm, a.flags),
            (t, flags::DEADLINE_MISSED | flags::TORQUE_HELD)
        );
        assert_eq!(h.next(None).torque_nm, t);
        let a = h.next(None);
        assert_eq!(
            (a.torque_nm, a.flags),
            (Vector3::zeros(), flags::DEADLINE_MISSED | flags::FAILSAFE)
        );
        assert_eq!(h.next(None).flags & flags::FAILSAFE, flags::FAILSAFE);
        let t2 = Vector3::new(-1e-3, 0.0, 0.0);
        assert_eq!(
            h.next(Some(t2)),
            Actuation {
                torque_nm: t2,
                flags: 0
            }
        );
    }

    #[test]
    fn zero_hold_goes_straight_to_failsafe() {
        let mut h = TorqueHold::new(0);
        h.next(Some(Vector3::new(1.0, 1.0, 1.0)));
        assert_eq!(h.next(None).torque_nm, Vector3::zeros());
    }
}
