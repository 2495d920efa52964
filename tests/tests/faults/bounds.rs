//! The suite's own bounds on a fault and its aftermath: how long the fault's episode may last,
//! where it may start, how soon |q̃_v| must recover, and how late the plant may wake while the
//! monitor is faulted. The test's own copies, each with its justification, so that loosening
//! the code under test does not loosen the test.

/// Ticks from the fresh tick (the first tick after the fault's episode: torque back, warm
/// estimate, no hold or failsafe) until |q̃_v| < 1e-2 for good.
///
/// Justification. Once fresh torque and a warm estimate are back, the loop is the nominal
/// closed loop again, started from wherever the vehicle tumbled to. Its worst case is the
/// unwinding of law (16) from q̃₀ ≈ −1 (a 360° error: |q̃_v| is small there, but the equilibrium
/// is unstable and the law turns the long way): in-process (`sim`, this scenario) from
/// q̃ = (−0.99999, 0.003, 0.002, 0.002) at rest it takes 1123 ticks, from −0.9999999 1172;
/// a 222.7° error (the paper's start) takes 447, 90°–120° with 15–20 rad/s of spin 325–477
/// (braking 20 rad/s at Γ̄/J ≥ 232 rad/s² takes < 90 ticks). 1500 = 1172 plus ~30 % for the
/// realtime jitter. Measured on this 2-vCPU VM with nothing else running (kill or freeze of the
/// controller or the observer, or both, at 1.5–3 s; a frozen plant): 235–524
/// ticks; a restarted plant's new run settles like the scenario's start, at tick 448.
pub const RECOVERY_BOUND_TICKS: u64 = 1500;

/// The longest the fault's own episode may last: from its first bad row to the end of its last
/// stall longer than a blip.
/// The longest measured: a 300 ms SIGSTOP of the controller, 302–304 ticks without torque and
/// 42–43 degraded after (the observer re-warms on fresh torque); a kill is ~115 ticks (0.1 s
/// restart delay and the restarted process's start-up). 600 leaves a slow machine's start-up
/// twice the room, and fails a restarted process that keeps falling behind (each stall closer
/// than [`EPISODE_JOIN_TICKS`](crate::judge::EPISODE_JOIN_TICKS) joins the episode).
pub const FAULT_EPISODE_MAX_TICKS: u64 = 600;

/// Where the fault's episode may start, relative to the tick at which the launcher injected the
/// fault (from `faults.log`): the controller's last answer is at most a tick before; a killed
/// observer shows once its last estimate is older than `max_estimate_age_ticks` (20), later on
/// a loaded machine.
pub const ONSET_EARLY_TICKS: u64 = 30;
pub const ONSET_LATE_TICKS: u64 = 250;

/// A plant wake-up later than this needs the machine's evidence while a monitor fault is on:
/// the plant sleeps to 100 µs before its tick and spins the rest, and its wake-ups here are
/// ~40 µs late at p50 and rarely past 1 ms; 5 ms is five periods, where the plant would start
/// replaying missed ticks. A monitor that blocked the plant shows as hundreds of ms.
pub const PLANT_LATE_MAX_NS: u64 = 5_000_000;

/// The monitor's plant-silence rule records a plant episode after this long without a State,
/// ns (the design's figure, 50 ms; the test's own copy, so that loosening the monitor's does
/// not loosen the test).
pub const PLANT_SILENCE_NS: u64 = 50_000_000;
