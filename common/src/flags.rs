//! Bits of the `flags` field every sample carries (docs/design.md, Samples).
//!
//! One namespace for all three sample kinds so that the per-tick CSV can store
//! `state.flags | torque.flags` in one column without collisions.

/// State: the plant did not receive `Torque(k)` before its deadline (realtime mode).
pub const DEADLINE_MISSED: u32 = 1 << 0;
/// State: the torque applied over the previous interval was the held last torque.
pub const TORQUE_HELD: u32 = 1 << 1;
/// State: failsafe active, zero torque was applied over the previous interval.
pub const FAILSAFE: u32 = 1 << 2;
/// Torque: feedforward dropped (no fresh, warm estimate), the bounded law ran with ζ̂ = 0.
pub const DEGRADED: u32 = 1 << 3;
/// Torque: axis 1 command is at its bound.
pub const SATURATED_1: u32 = 1 << 4;
/// Torque: axis 2 command is at its bound.
pub const SATURATED_2: u32 = 1 << 5;
/// Torque: axis 3 command is at its bound.
pub const SATURATED_3: u32 = 1 << 6;
/// Estimate: the observer has seen enough measurements for its estimate to be used.
pub const WARM: u32 = 1 << 7;
/// Torque: the shortest-rotation switch currently flips the sign of q̃.
pub const ROTATION_FLIPPED: u32 = 1 << 8;
/// State: the plant applied a torque clipped at the actuator limit Γ̄.
pub const ACTUATOR_CLIPPED: u32 = 1 << 9;

/// State: the last tick of the run; nothing follows in this epoch.
pub const END_OF_RUN: u32 = 1 << 10;
/// State: the plant was more than `catch_up_ticks` periods behind its schedule at this tick
/// and re-anchored it here (its simulated time now lags the wall clock by the slip).
pub const SCHEDULE_SLIPPED: u32 = 1 << 11;

/// Torque, Estimate: published by replica B of its role, the standby started by `--standby`
/// (docs/design.md, Hot standby); clear for replica A and in runs without a standby.
pub const REPLICA_B: u32 = 1 << 12;
/// State: the torque applied over the previous interval came from controller replica B.
pub const SERVED_BY_B: u32 = 1 << 13;
/// Torque: the estimate fed forward came from observer replica B.
pub const ESTIMATE_FROM_B: u32 = 1 << 14;
/// Torque: its controller replica is the one whose torque the plant applied over the previous
/// tick (State(k)'s [`SERVED_BY_B`]): the copy the observers integrate. Set by replica A in
/// runs without a standby too.
pub const FROM_SERVING: u32 = 1 << 15;
/// The bits that say which replica published or served, not what was computed: `ticks.csv`
/// shows them in its `torque_from` and `estimate_from` columns (runs with a standby), not in
/// `flags`, so that a failover changes nothing else.
pub const REPLICA_BITS: u32 = REPLICA_B | SERVED_BY_B | ESTIMATE_FROM_B | FROM_SERVING;

/// The saturation bit of axis `i` (0-based).
#[must_use]
pub const fn saturated(i: usize) -> u32 {
    SATURATED_1 << i
}
