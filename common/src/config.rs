//! The configuration of a run: one TOML file, typed per component and validated once.
//!
//! Every section and key has a default equal to the paper scenario of DESIGN §6, so
//! `Config::default()` *is* `config/paper.toml`. Unknown keys are rejected (a misspelt key
//! silently falling back to a default is the classic way to run the wrong experiment).
//!
//! [`Config::validate`] returns the first violated constraint as a [`ConfigError::Invalid`]
//! naming the field; [`Config::warnings`] lists the paper's sufficient conditions that the
//! parameters do not meet (accepted, but worth knowing).

use std::fmt;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

/// Why a configuration could not be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read config file {path}: {reason}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The OS error (in the message, not chained, so it is printed once).
        reason: std::io::Error,
    },
    /// The file is not valid TOML for this schema (syntax, wrong type, unknown key).
    #[error("invalid config file {path}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// The TOML parser's message, which names the key and the line.
        message: String,
    },
    /// A value violates a constraint.
    #[error("invalid config: `{field}` {constraint}")]
    Invalid {
        /// Dotted path of the offending key, e.g. `vehicle.inertia_kg_m2[2]`.
        field: String,
        /// The constraint and the value found.
        constraint: String,
    },
}

/// Which control law the controller runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Law {
    /// The bounded ADRC law (16) with the ESO (13) feedforward.
    #[default]
    Adrc,
    /// The comparison quaternion tracking law (17), corrected per DESIGN §7.
    QuaternionPd,
}

impl Law {
    /// The id carried in `Torque::law`.
    #[must_use]
    pub const fn id(self) -> u32 {
        match self {
            Law::Adrc => 1,
            Law::QuaternionPd => 2,
        }
    }

    /// The inverse of [`Law::id`].
    #[must_use]
    pub const fn from_id(id: u32) -> Option<Law> {
        match id {
            1 => Some(Law::Adrc),
            2 => Some(Law::QuaternionPd),
            _ => None,
        }
    }

    /// The name used on the command line and in `summary.json`.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Law::Adrc => "adrc",
            Law::QuaternionPd => "quaternion-pd",
        }
    }
}

impl fmt::Display for Law {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The vehicle: Crazyflie 2.0 (Section 5.1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VehicleConfig {
    /// Diagonal of the inertia matrix J, kg·m².
    pub inertia_kg_m2: [f64; 3],
    /// Actuator torque limits Γ̄, N·m: the plant never applies more.
    pub torque_limit_nm: [f64; 3],
}

impl Default for VehicleConfig {
    fn default() -> Self {
        Self {
            inertia_kg_m2: [1.09e-5, 1.10e-5, 2.11e-5],
            torque_limit_nm: [9.6e-3, 9.6e-3, 4.9e-3],
        }
    }
}

/// Initial conditions, horizon and period (Section 5.1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ScenarioConfig {
    /// q(0), scalar first; normalised on use (the paper's printed value has norm 0.9898).
    pub q0: [f64; 4],
    /// ω(0), rad/s.
    pub omega0_rad_s: [f64; 3],
    /// q_d(0), scalar first; normalised on use.
    pub qd0: [f64; 4],
    /// Length of the run, s.
    pub horizon_s: f64,
    /// Control period h, s.
    pub period_s: f64,
}

impl Default for ScenarioConfig {
    fn default() -> Self {
        Self {
            q0: [-0.36, 0.56, -0.39, -0.62],
            omega0_rad_s: [0.0; 3],
            qd0: [1.0, 0.0, 0.0, 0.0],
            horizon_s: 10.0,
            period_s: 1e-3,
        }
    }
}

impl ScenarioConfig {
    /// Number of control periods in the horizon; the run logs ticks `0..=horizon_ticks()`.
    #[must_use]
    pub fn horizon_ticks(&self) -> u64 {
        (self.horizon_s / self.period_s).round() as u64
    }
}

/// The desired angular velocity ω_d,i(t) = amplitude_i · sin(frequency_i · t) (Section 5.1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReferenceConfig {
    /// Amplitudes, rad/s (the paper: 0.1·(1, 1, −1)).
    pub amplitude_rad_s: [f64; 3],
    /// Angular frequencies, rad/s (the paper: (2, 0.5, 0.2)).
    pub frequency_rad_s: [f64; 3],
}

impl Default for ReferenceConfig {
    fn default() -> Self {
        Self {
            amplitude_rad_s: [0.1, 0.1, -0.1],
            frequency_rad_s: [2.0, 0.5, 0.2],
        }
    }
}

impl ReferenceConfig {
    /// ω_d(t), rad/s.
    #[must_use]
    pub fn omega_d(&self, t_s: f64) -> [f64; 3] {
        std::array::from_fn(|i| self.amplitude_rad_s[i] * (self.frequency_rad_s[i] * t_s).sin())
    }

    /// ω̇_d(t), rad/s², differentiated analytically.
    #[must_use]
    pub fn omega_d_dot(&self, t_s: f64) -> [f64; 3] {
        std::array::from_fn(|i| {
            let w = self.frequency_rad_s[i];
            self.amplitude_rad_s[i] * w * (w * t_s).cos()
        })
    }
}

/// Shape of the unit pulse Ỹ (DESIGN §6).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum PulseShape {
    /// Raised cosine (Hann window) over the pulse width: smooth, differentiable, unit peak.
    #[default]
    Hann,
    /// A plateau of unit height with logistic edges of time constant `logistic_edge_s`.
    Logistic,
}

/// External disturbance Γ_d = slow + pulse (Section 5.1, DESIGN §6).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DisturbanceConfig {
    /// Scale of the slow term (1 = the paper's, 0 = off).
    pub slow_gain: f64,
    /// Pulse amplitude, N·m (the paper: 7e-3).
    pub pulse_amplitude_nm: f64,
    /// Sign of each axis' pulse (the paper: +, −, −).
    pub pulse_sign: [f64; 3],
    /// Start τ_i of each axis' pulse, s (the paper: 2.5, 5, 7.5).
    pub pulse_start_s: [f64; 3],
    /// Pulse width PW, s (the paper: 0.25).
    pub pulse_width_s: f64,
    /// Pulse shape.
    pub pulse_shape: PulseShape,
    /// Edge time constant of the logistic plateau, s (only with `pulse_shape = "logistic"`).
    pub logistic_edge_s: f64,
}

impl Default for DisturbanceConfig {
    fn default() -> Self {
        Self {
            slow_gain: 1.0,
            pulse_amplitude_nm: 7e-3,
            pulse_sign: [1.0, -1.0, -1.0],
            pulse_start_s: [2.5, 5.0, 7.5],
            pulse_width_s: 0.25,
            pulse_shape: PulseShape::Hann,
            logistic_edge_s: 0.01,
        }
    }
}

/// Gains and bounds of the control laws (16) and (17).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerConfig {
    /// The law run when no `--law` is given.
    pub law: Law,
    /// λ̄_i, N·m·s/rad (DESIGN: 40·J_i).
    pub lambda_nm_s_rad: [f64; 3],
    /// ρ_i, rad/s.
    pub rho_rad_s: [f64; 3],
    /// Inner saturation M_i1 of (16), N·m.
    pub m1_nm: [f64; 3],
    /// Outer saturation M_i2 of (16), N·m; must not exceed Γ̄_i.
    pub m2_nm: [f64; 3],
    /// Use sign(q̃₀)·q̃_v in the feedback (rotate the short way); off reproduces the paper.
    pub shortest_rotation: bool,
    /// Hysteresis on q̃₀ for the shortest-rotation switch: the sign flips only once
    /// s·q̃₀ < −hysteresis, so that noise around q̃₀ = 0 cannot chatter.
    pub shortest_rotation_hysteresis: f64,
    /// The feedforward is dropped when the newest estimate is older than this, ticks.
    pub max_estimate_age_ticks: u64,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self {
            law: Law::Adrc,
            // 40·J_i, written out so that the default equals the TOML literals bit for bit.
            lambda_nm_s_rad: [4.36e-4, 4.40e-4, 8.44e-4],
            rho_rad_s: [20.0; 3],
            m1_nm: [5.5e-3, 5.5e-3, 3.4e-3],
            m2_nm: [9.6e-3, 9.6e-3, 4.9e-3],
            shortest_rotation: false,
            shortest_rotation_hysteresis: 0.05,
            max_estimate_age_ticks: 20,
        }
    }
}

/// Discretisation of the ESO (13).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Discretisation {
    /// Exact zero-order-hold model in predictive form: error poles at e^{−ω_o h}.
    #[default]
    Zoh,
    /// Forward Euler: error poles at 1 − ω_o h, unstable for ω_o·h ≥ 2.
    Euler,
}

/// The extended state observer (13).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObserverConfig {
    /// Observer bandwidth ω_o, rad/s: all three error poles at −ω_o.
    pub bandwidth_rad_s: f64,
    /// Discretisation.
    pub discretisation: Discretisation,
    /// Measurements before the estimate is flagged warm and used as feedforward, ticks.
    pub warmup_ticks: u64,
}

impl Default for ObserverConfig {
    fn default() -> Self {
        Self {
            bandwidth_rad_s: 200.0,
            discretisation: Discretisation::Zoh,
            warmup_ticks: 0,
        }
    }
}

/// How the process set is driven (DESIGN §3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Mode {
    /// The plant is the clock: absolute-time ticks, deadlines, hold and failsafe.
    #[default]
    Realtime,
    /// Deterministic: every process waits for its inputs, no sleeping; bit-identical to `sim`.
    Lockstep,
}

/// How a process waits for its next input (DESIGN §4). Every wait is bounded by a timeout.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum WaitStrategy {
    /// Sleep on an iceoryx2 event with a timeout; the publisher notifies after each send.
    Block,
    /// Busy-poll. Only sensible with a core of its own.
    Spin,
    /// Poll, then `sched_yield`: cheap hand-off between processes sharing a core.
    #[default]
    Yield,
    /// Spin for `spin_budget_us`, then block.
    Hybrid,
}

impl WaitStrategy {
    /// True when the strategy sleeps on an event, so its publisher must notify.
    #[must_use]
    pub const fn needs_notification(self) -> bool {
        matches!(self, WaitStrategy::Block | WaitStrategy::Hybrid)
    }
}

/// Scheduling of one process.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ProcessConfig {
    /// How it waits for input.
    pub wait: WaitStrategy,
    /// Spin budget before blocking, with `wait = "hybrid"`, µs.
    pub spin_budget_us: u64,
    /// CPU to pin the process to (`core_affinity` index); none when absent.
    pub core: Option<usize>,
    /// SCHED_FIFO priority 1–99; none when absent (needs CAP_SYS_NICE, warns if refused).
    pub fifo_priority: Option<i32>,
    /// `mlockall` the process (warns if refused).
    pub lock_memory: bool,
}

impl ProcessConfig {
    fn with(wait: WaitStrategy, core: Option<usize>) -> ProcessConfig {
        ProcessConfig {
            wait,
            spin_budget_us: 20,
            core,
            fifo_priority: None,
            lock_memory: false,
        }
    }
}

impl Default for ProcessConfig {
    fn default() -> Self {
        ProcessConfig::with(WaitStrategy::Yield, None)
    }
}

/// The multi-process runtime: mode, deadlines, waiting and pinning per process.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RuntimeConfig {
    /// `realtime` or `lockstep`.
    pub mode: Mode,
    /// Realtime: the plant waits for `Torque(k)` until deadline_fraction·h after publishing `State(k)`.
    pub deadline_fraction: f64,
    /// Realtime: missed ticks during which the last torque is held before failsafe (zero torque).
    pub hold_ticks: u64,
    /// Realtime: the plant sleeps until this long before a tick and spins the rest, µs.
    pub spin_margin_us: u64,
    /// Realtime: a plant more than this many periods behind its schedule (it was stopped or
    /// descheduled) starts the late tick now and keeps the period from there, rather than
    /// running every missed tick back to back; the tick is flagged `SCHEDULE_SLIPPED`.
    pub catch_up_ticks: u64,
    /// How long the plant waits at start for the other processes to connect, s.
    pub startup_timeout_s: f64,
    /// Depth of the monitor's queues, samples: in realtime the monitor may fall this far behind
    /// before it loses ticks (it counts them); in lockstep the plant never runs further ahead
    /// of the monitor than this, so nothing is lost.
    pub monitor_buffer_ticks: u64,
    /// How often the monitor drains its queues, ms.
    pub monitor_poll_ms: u64,
    /// Period of the monitor's live status line, s.
    pub status_interval_s: f64,
    /// The plant.
    pub plant: ProcessConfig,
    /// The controller.
    pub controller: ProcessConfig,
    /// The observer.
    pub observer: ProcessConfig,
    /// The monitor (its `wait` is ignored: it drains on a timer and never slows the loop).
    pub monitor: ProcessConfig,
}

impl Default for RuntimeConfig {
    fn default() -> Self {
        RuntimeConfig {
            mode: Mode::Realtime,
            deadline_fraction: 0.5,
            hold_ticks: 20,
            spin_margin_us: 100,
            catch_up_ticks: 10,
            startup_timeout_s: 10.0,
            monitor_buffer_ticks: 4096,
            monitor_poll_ms: 2,
            status_interval_s: 1.0,
            plant: ProcessConfig::with(WaitStrategy::Yield, Some(0)),
            controller: ProcessConfig::with(WaitStrategy::Yield, Some(0)),
            observer: ProcessConfig::with(WaitStrategy::Yield, Some(1)),
            monitor: ProcessConfig::with(WaitStrategy::Block, Some(1)),
        }
    }
}

/// A whole run's configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    /// The vehicle.
    pub vehicle: VehicleConfig,
    /// Initial conditions and timing.
    pub scenario: ScenarioConfig,
    /// The desired trajectory.
    pub reference: ReferenceConfig,
    /// The external disturbance.
    pub disturbance: DisturbanceConfig,
    /// The control laws.
    pub controller: ControllerConfig,
    /// The ESO.
    pub observer: ObserverConfig,
    /// The multi-process runtime (ignored by `sim`).
    pub runtime: RuntimeConfig,
}

fn invalid(field: impl Into<String>, constraint: impl Into<String>) -> ConfigError {
    ConfigError::Invalid {
        field: field.into(),
        constraint: constraint.into(),
    }
}

fn check_finite(field: &str, values: &[f64]) -> Result<(), ConfigError> {
    for (i, v) in values.iter().enumerate() {
        if !v.is_finite() {
            let name = if values.len() > 1 {
                format!("{field}[{i}]")
            } else {
                field.to_string()
            };
            return Err(invalid(name, format!("must be finite (got {v})")));
        }
    }
    Ok(())
}

fn check_positive(field: &str, values: &[f64]) -> Result<(), ConfigError> {
    check_finite(field, values)?;
    for (i, v) in values.iter().enumerate() {
        if *v <= 0.0 {
            let name = if values.len() > 1 {
                format!("{field}[{i}]")
            } else {
                field.to_string()
            };
            return Err(invalid(name, format!("must be > 0 (got {v})")));
        }
    }
    Ok(())
}

fn check_unit_able(field: &str, q: &[f64; 4]) -> Result<(), ConfigError> {
    check_finite(field, q)?;
    let norm = q.iter().map(|x| x * x).sum::<f64>().sqrt();
    // Normalising a near-zero vector amplifies rounding into an arbitrary attitude.
    if norm < 1e-6 {
        return Err(invalid(
            field,
            format!("cannot be normalised to a unit quaternion (norm {norm:e})"),
        ));
    }
    Ok(())
}

impl Config {
    /// Reads, parses and validates a TOML file.
    pub fn load(path: &Path) -> Result<Config, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|reason| ConfigError::Read {
            path: path.to_path_buf(),
            reason,
        })?;
        Config::from_toml_str(&text).map_err(|e| match e {
            ConfigError::Parse { message, .. } => ConfigError::Parse {
                path: path.to_path_buf(),
                message,
            },
            other => other,
        })
    }

    /// Parses and validates TOML text.
    pub fn from_toml_str(text: &str) -> Result<Config, ConfigError> {
        let config: Config = toml::from_str(text).map_err(|e| ConfigError::Parse {
            path: PathBuf::from("<string>"),
            message: e.to_string(),
        })?;
        config.validate()?;
        Ok(config)
    }

    /// The configuration as TOML (the resolved config written into a run directory).
    #[must_use]
    pub fn to_toml_string(&self) -> String {
        toml::to_string(self).expect("a Config always serialises")
    }

    /// Checks every constraint; the first violation is returned.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let v = &self.vehicle;
        check_positive("vehicle.inertia_kg_m2", &v.inertia_kg_m2)?;
        check_positive("vehicle.torque_limit_nm", &v.torque_limit_nm)?;

        let s = &self.scenario;
        check_unit_able("scenario.q0", &s.q0)?;
        check_unit_able("scenario.qd0", &s.qd0)?;
        check_finite("scenario.omega0_rad_s", &s.omega0_rad_s)?;
        check_positive("scenario.period_s", &[s.period_s])?;
        check_positive("scenario.horizon_s", &[s.horizon_s])?;
        if s.horizon_s < s.period_s {
            return Err(invalid(
                "scenario.horizon_s",
                format!(
                    "must be at least one period (got {} < period_s {})",
                    s.horizon_s, s.period_s
                ),
            ));
        }

        let r = &self.reference;
        check_finite("reference.amplitude_rad_s", &r.amplitude_rad_s)?;
        check_finite("reference.frequency_rad_s", &r.frequency_rad_s)?;

        let d = &self.disturbance;
        check_finite("disturbance.slow_gain", &[d.slow_gain])?;
        check_finite("disturbance.pulse_amplitude_nm", &[d.pulse_amplitude_nm])?;
        check_finite("disturbance.pulse_sign", &d.pulse_sign)?;
        check_finite("disturbance.pulse_start_s", &d.pulse_start_s)?;
        check_positive("disturbance.pulse_width_s", &[d.pulse_width_s])?;
        check_positive("disturbance.logistic_edge_s", &[d.logistic_edge_s])?;

        let c = &self.controller;
        check_positive("controller.lambda_nm_s_rad", &c.lambda_nm_s_rad)?;
        check_positive("controller.rho_rad_s", &c.rho_rad_s)?;
        check_positive("controller.m1_nm", &c.m1_nm)?;
        check_positive("controller.m2_nm", &c.m2_nm)?;
        for i in 0..3 {
            if c.m1_nm[i] >= c.m2_nm[i] {
                return Err(invalid(
                    format!("controller.m1_nm[{i}]"),
                    format!(
                        "must be < controller.m2_nm[{i}] (got M{}1 = {} >= M{}2 = {})",
                        i + 1,
                        c.m1_nm[i],
                        i + 1,
                        c.m2_nm[i]
                    ),
                ));
            }
            if c.m2_nm[i] > v.torque_limit_nm[i] {
                return Err(invalid(
                    format!("controller.m2_nm[{i}]"),
                    format!(
                        "must not exceed vehicle.torque_limit_nm[{i}] (got M{}2 = {} > Γ̄{} = {})",
                        i + 1,
                        c.m2_nm[i],
                        i + 1,
                        v.torque_limit_nm[i]
                    ),
                ));
            }
        }
        check_finite(
            "controller.shortest_rotation_hysteresis",
            &[c.shortest_rotation_hysteresis],
        )?;
        if !(0.0..1.0).contains(&c.shortest_rotation_hysteresis) {
            return Err(invalid(
                "controller.shortest_rotation_hysteresis",
                format!("must be in [0, 1) (got {})", c.shortest_rotation_hysteresis),
            ));
        }

        let o = &self.observer;
        check_positive("observer.bandwidth_rad_s", &[o.bandwidth_rad_s])?;
        let wh = o.bandwidth_rad_s * s.period_s;
        if o.discretisation == Discretisation::Euler && wh >= 2.0 {
            return Err(invalid(
                "observer.bandwidth_rad_s",
                format!(
                    "with discretisation = \"euler\" needs bandwidth_rad_s * scenario.period_s < 2 \
                     (got {wh}): forward Euler puts the observer poles at 1 - ω_o·h, outside the unit circle"
                ),
            ));
        }

        let rt = &self.runtime;
        check_finite("runtime.deadline_fraction", &[rt.deadline_fraction])?;
        if !(rt.deadline_fraction > 0.0 && rt.deadline_fraction < 1.0) {
            return Err(invalid(
                "runtime.deadline_fraction",
                format!("must be in (0, 1) (got {})", rt.deadline_fraction),
            ));
        }
        check_positive("runtime.startup_timeout_s", &[rt.startup_timeout_s])?;
        check_positive("runtime.status_interval_s", &[rt.status_interval_s])?;
        if rt.monitor_buffer_ticks < 16 {
            return Err(invalid(
                "runtime.monitor_buffer_ticks",
                format!("must be at least 16 (got {})", rt.monitor_buffer_ticks),
            ));
        }
        if rt.catch_up_ticks == 0 {
            return Err(invalid(
                "runtime.catch_up_ticks",
                "must be at least 1 (got 0): with 0 every wake-up late by a microsecond would re-anchor the schedule",
            ));
        }
        if rt.monitor_poll_ms == 0 {
            return Err(invalid("runtime.monitor_poll_ms", "must be > 0 (got 0)"));
        }
        let margin_s = rt.spin_margin_us as f64 * 1e-6;
        if margin_s >= s.period_s {
            return Err(invalid(
                "runtime.spin_margin_us",
                format!(
                    "must be shorter than scenario.period_s (got {} µs >= {} µs)",
                    rt.spin_margin_us,
                    s.period_s * 1e6
                ),
            ));
        }
        // A core beyond this machine's is not an error here: the same config must run on a
        // 2-core CI box and a 16-core workstation, so the process warns and runs unpinned.
        for (name, p) in [
            ("plant", &rt.plant),
            ("controller", &rt.controller),
            ("observer", &rt.observer),
            ("monitor", &rt.monitor),
        ] {
            if let Some(prio) = p.fifo_priority {
                if !(1..=99).contains(&prio) {
                    return Err(invalid(
                        format!("runtime.{name}.fifo_priority"),
                        format!("must be in 1..=99 (got {prio})"),
                    ));
                }
            }
        }
        Ok(())
    }

    /// A bound K0_i on |Γ_d,i| from the disturbance model: the slow term's peak plus the pulse.
    ///
    /// The endogenous part of ζ (12) is orders of magnitude smaller for this vehicle
    /// (J ~ 1e-5 kg·m², |ω| ~ 0.1 rad/s) and is left out of this estimate.
    #[must_use]
    pub fn disturbance_bound_nm(&self) -> [f64; 3] {
        let d = &self.disturbance;
        let e = std::f64::consts::E;
        let slow = [(1.0 + e) * 1e-3, (1.0 + e) * 1e-3, 1e-3];
        std::array::from_fn(|i| d.slow_gain.abs() * slow[i] + d.pulse_amplitude_nm.abs())
    }

    /// The paper's sufficient conditions of Proposition 2 that these parameters do not meet.
    #[must_use]
    pub fn warnings(&self) -> Vec<String> {
        let c = &self.controller;
        let k0 = self.disturbance_bound_nm();
        let mut out = Vec::new();
        for i in 0..3 {
            let margin = c.m2_nm[i] - c.m1_nm[i];
            if k0[i] >= margin {
                out.push(format!(
                    "axis {}: sufficient condition K0 < M{}2 - M{}1 of Proposition 2 not met \
                     (disturbance bound {:.3e} N·m >= {:.3e} N·m): the law cannot reject the peak disturbance",
                    i + 1,
                    i + 1,
                    i + 1,
                    k0[i],
                    margin
                ));
            }
            let needed = 3.0 * c.lambda_nm_s_rad[i] * c.rho_rad_s[i];
            if c.m1_nm[i] < needed {
                out.push(format!(
                    "axis {}: sufficient condition M{}1 >= 3·λ̄{}·ρ{} of Proposition 2 not met \
                     ({:.3e} N·m < {:.3e} N·m)",
                    i + 1,
                    i + 1,
                    i + 1,
                    i + 1,
                    c.m1_nm[i],
                    needed
                ));
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err_of(toml: &str) -> String {
        Config::from_toml_str(toml).unwrap_err().to_string()
    }

    #[test]
    fn empty_file_is_the_paper_scenario() {
        assert_eq!(Config::from_toml_str("").unwrap(), Config::default());
    }

    #[test]
    fn resolved_config_round_trips_through_toml() {
        let c = Config::default();
        assert_eq!(Config::from_toml_str(&c.to_toml_string()).unwrap(), c);
    }

    #[test]
    fn unknown_key_is_named() {
        let e = err_of("[vehicle]\ninertia = [1.0, 1.0, 1.0]\n");
        assert!(e.contains("unknown field `inertia`"), "{e}");
    }

    #[test]
    fn unknown_section_is_named() {
        let e = err_of("[vehicel]\n");
        assert!(e.contains("unknown field `vehicel`"), "{e}");
    }

    #[test]
    fn non_positive_inertia_is_rejected() {
        let e = err_of("[vehicle]\ninertia_kg_m2 = [1e-5, 0.0, 2e-5]\n");
        assert!(
            e.contains("`vehicle.inertia_kg_m2[1]` must be > 0 (got 0)"),
            "{e}"
        );
    }

    #[test]
    fn non_positive_bound_is_rejected() {
        let e = err_of("[vehicle]\ntorque_limit_nm = [9.6e-3, 9.6e-3, -1.0]\n");
        assert!(
            e.contains("`vehicle.torque_limit_nm[2]` must be > 0"),
            "{e}"
        );
    }

    #[test]
    fn inner_saturation_must_be_below_outer() {
        let e = err_of("[controller]\nm1_nm = [9.6e-3, 5.5e-3, 3.4e-3]\n");
        assert!(
            e.contains("`controller.m1_nm[0]` must be < controller.m2_nm[0]"),
            "{e}"
        );
    }

    #[test]
    fn outer_saturation_must_not_exceed_actuator_limit() {
        let e = err_of("[controller]\nm2_nm = [9.6e-3, 9.6e-3, 5.0e-3]\n");
        assert!(
            e.contains("`controller.m2_nm[2]` must not exceed vehicle.torque_limit_nm[2]"),
            "{e}"
        );
    }

    #[test]
    fn zero_initial_quaternion_is_rejected() {
        let e = err_of("[scenario]\nq0 = [0.0, 0.0, 0.0, 0.0]\n");
        assert!(
            e.contains("`scenario.q0` cannot be normalised to a unit quaternion"),
            "{e}"
        );
    }

    #[test]
    fn nan_initial_quaternion_is_rejected() {
        let e = err_of("[scenario]\nq0 = [nan, 0.0, 0.0, 1.0]\n");
        assert!(e.contains("`scenario.q0[0]` must be finite"), "{e}");
    }

    #[test]
    fn unstable_euler_observer_is_rejected() {
        let e = err_of("[observer]\nbandwidth_rad_s = 2000.0\ndiscretisation = \"euler\"\n");
        assert!(
            e.contains("`observer.bandwidth_rad_s` with discretisation = \"euler\""),
            "{e}"
        );
        // The same bandwidth is fine with the exact discretisation.
        assert!(Config::from_toml_str("[observer]\nbandwidth_rad_s = 2000.0\n").is_ok());
    }

    #[test]
    fn non_positive_period_is_rejected() {
        let e = err_of("[scenario]\nperiod_s = 0.0\n");
        assert!(e.contains("`scenario.period_s` must be > 0 (got 0)"), "{e}");
        let e = err_of("[scenario]\nperiod_s = -1e-3\n");
        assert!(e.contains("`scenario.period_s` must be > 0"), "{e}");
    }

    #[test]
    fn wrong_type_names_the_key() {
        let e = err_of("[scenario]\nperiod_s = \"fast\"\n");
        assert!(e.contains("period_s"), "{e}");
    }

    #[test]
    fn missing_file_names_the_path() {
        let e = Config::load(Path::new("/nonexistent/adrc.toml"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("cannot read config file /nonexistent/adrc.toml"),
            "{e}"
        );
    }

    #[test]
    fn paper_parameters_warn_about_both_sufficient_conditions() {
        // DESIGN §6: with a response this fast neither condition can hold; validation accepts
        // the config but names the conditions.
        let w = Config::default().warnings();
        assert!(w.iter().any(|m| m.contains("K0 < M32 - M31")), "{w:?}");
        assert!(w.iter().any(|m| m.contains("M11 >= 3·λ̄1·ρ1")), "{w:?}");
    }

    #[test]
    fn paper_reference_matches_section_5_1() {
        let r = ReferenceConfig::default();
        let t = 0.7;
        let w = r.omega_d(t);
        assert_eq!(w[0], 0.1 * (2.0f64 * t).sin());
        assert_eq!(w[2], -0.1 * (0.2f64 * t).sin());
        // ω̇_d against a central difference.
        let h = 1e-6;
        let num = (r.omega_d(t + h)[1] - r.omega_d(t - h)[1]) / (2.0 * h);
        assert!((num - r.omega_d_dot(t)[1]).abs() < 1e-9);
    }

    #[test]
    fn runtime_values_are_checked() {
        let e = err_of("[runtime]\ndeadline_fraction = 1.5\n");
        assert!(
            e.contains("`runtime.deadline_fraction` must be in (0, 1)"),
            "{e}"
        );
        let e = err_of("[runtime.plant]\nfifo_priority = 0\n");
        assert!(
            e.contains("`runtime.plant.fifo_priority` must be in 1..=99"),
            "{e}"
        );
        let e = err_of("[runtime.controller]\nwait = \"sleepy\"\n");
        assert!(e.contains("unknown variant `sleepy`"), "{e}");
        let e = err_of("[runtime]\ncatch_up_ticks = 0\n");
        assert!(
            e.contains("`runtime.catch_up_ticks` must be at least 1"),
            "{e}"
        );
        let e = err_of("[runtime]\nspin_margin_us = 1000\n");
        assert!(
            e.contains("`runtime.spin_margin_us` must be shorter"),
            "{e}"
        );
    }

    #[test]
    fn horizon_ticks_rounds() {
        assert_eq!(ScenarioConfig::default().horizon_ticks(), 10_000);
    }
}
