//! The configurations the tests run: the paper scenario in either mode, its `--mode`
//! spelling, and the shipped standby runtime; one place, so that every suite runs the same
//! scenario.

use adrc_common::config::{Config, Mode};

use super::workspace_dir;

/// The paper scenario with `horizon_s` and the runtime `mode`.
#[must_use]
pub fn scenario(horizon_s: f64, mode: Mode) -> Config {
    let mut c = Config::default();
    c.scenario.horizon_s = horizon_s;
    c.runtime.mode = mode;
    c
}

/// The `--mode` / `--law` spellings.
#[must_use]
pub fn mode_arg(mode: Mode) -> &'static str {
    match mode {
        Mode::Realtime => "realtime",
        Mode::Lockstep => "lockstep",
    }
}

/// The paper scenario in realtime with the runtime of `config/standby.toml` (every loop
/// process `scheduled` under SCHED_FIFO, each standby on the other CPU from its primary).
#[must_use]
pub fn realtime_standby_config() -> Config {
    let shipped = Config::load(&workspace_dir().join("config/standby.toml"))
        .expect("config/standby.toml loads");
    let mut c = scenario(10.0, Mode::Realtime);
    c.runtime = shipped.runtime;
    c.runtime.mode = Mode::Realtime;
    c
}
