//! The configuration of a run: one TOML file, typed per component and validated once.
//!
//! Every section and key has a default equal to the paper scenario of docs/configuration.md, so
//! `Config::default()` *is* `config/paper.toml`. Unknown keys are rejected (a misspelt key
//! silently falling back to a default is the classic way to run the wrong experiment).
//!
//! [`Config::validate`] returns the first violated constraint as a [`ConfigError::Invalid`]
//! naming the field; [`Config::warnings`] lists the paper's sufficient conditions that the
//! parameters do not meet (accepted, but worth knowing).

use std::fmt;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

mod runtime;

pub use runtime::{Mode, ProcessConfig, RuntimeConfig, WaitStrategy};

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
    /// The comparison quaternion tracking law (17), corrected per docs/design.md, The paper and its errata.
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

/// Shape of the unit pulse Ỹ (docs/configuration.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum PulseShape {
    /// Raised cosine (Hann window) over the pulse width: smooth, differentiable, unit peak.
    #[default]
    Hann,
    /// A plateau of unit height with logistic edges of time constant `logistic_edge_s`.
    Logistic,
}

/// External disturbance Γ_d = slow + pulse (Section 5.1, docs/configuration.md).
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
    /// λ̄_i, N·m·s/rad (default 40·J_i, docs/configuration.md).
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

/// How a run departs from the paper's exact scenario: the vehicle the controller and the ESO
/// assume (the config's `[vehicle]`) against the one the plant integrates, the gyro, the
/// actuators and the disturbance (docs/robustness.md). Every default is "no departure": with
/// them the run is the paper's, bit for bit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobustnessConfig {
    /// δ_i of the true inertia J_true = diag(1 + δ_i)·J the plant integrates (8); the law (16),
    /// (17) and the ESO (13) (ζ̂ = Jη₁) keep the nominal J. A fraction: 0.15 is +15 %.
    pub inertia_error: [f64; 3],
    /// Standard deviation σ of the white noise added to each component of the measured ω, rad/s.
    pub gyro_noise_rad_s: f64,
    /// Constant bias added to the measured ω, rad/s.
    pub gyro_bias_rad_s: [f64; 3],
    /// Seed of the gyro noise: the same seed draws the same noise, bit for bit.
    pub noise_seed: u64,
    /// Ticks between the plant's state and the measurement the controller receives: State(k)
    /// carries q and ω of tick max(k − d, 0).
    pub measurement_delay_ticks: u64,
    /// Scale of the actuator bound: Γ̄, M_i2 and M_i1 of (16) are all multiplied by it.
    pub actuator_bound_scale: f64,
    /// Scale of the external disturbance Γ_d (slow term and pulses together).
    pub disturbance_scale: f64,
}

impl Default for RobustnessConfig {
    fn default() -> Self {
        RobustnessConfig {
            inertia_error: [0.0; 3],
            gyro_noise_rad_s: 0.0,
            gyro_bias_rad_s: [0.0; 3],
            noise_seed: 0,
            measurement_delay_ticks: 0,
            actuator_bound_scale: 1.0,
            disturbance_scale: 1.0,
        }
    }
}

impl RobustnessConfig {
    /// True when the measured q and ω differ from the plant's: noise, bias or delay.
    #[must_use]
    pub fn sensor_is_ideal(&self) -> bool {
        self.gyro_noise_rad_s == 0.0
            && self.gyro_bias_rad_s == [0.0; 3]
            && self.measurement_delay_ticks == 0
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
    /// Model error, sensor and actuator departures from the paper's scenario (all off by default).
    pub robustness: RobustnessConfig,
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

        let m = &self.robustness;
        check_finite("robustness.inertia_error", &m.inertia_error)?;
        for i in 0..3 {
            if m.inertia_error[i] <= -1.0 {
                return Err(invalid(
                    format!("robustness.inertia_error[{i}]"),
                    format!(
                        "must be > -1 (J_true = (1 + δ)·J must stay positive; got {})",
                        m.inertia_error[i]
                    ),
                ));
            }
        }
        check_finite("robustness.gyro_noise_rad_s", &[m.gyro_noise_rad_s])?;
        if m.gyro_noise_rad_s < 0.0 {
            return Err(invalid(
                "robustness.gyro_noise_rad_s",
                format!(
                    "must be >= 0 (a standard deviation; got {})",
                    m.gyro_noise_rad_s
                ),
            ));
        }
        check_finite("robustness.gyro_bias_rad_s", &m.gyro_bias_rad_s)?;
        if m.measurement_delay_ticks >= s.horizon_ticks() {
            return Err(invalid(
                "robustness.measurement_delay_ticks",
                format!(
                    "must be shorter than the run (got {} >= its {} ticks)",
                    m.measurement_delay_ticks,
                    s.horizon_ticks()
                ),
            ));
        }
        check_finite("robustness.actuator_bound_scale", &[m.actuator_bound_scale])?;
        if !(m.actuator_bound_scale > 0.0 && m.actuator_bound_scale <= 1.0) {
            return Err(invalid(
                "robustness.actuator_bound_scale",
                format!(
                    "must be in (0, 1] (weaker actuators; got {})",
                    m.actuator_bound_scale
                ),
            ));
        }
        check_finite("robustness.disturbance_scale", &[m.disturbance_scale])?;
        if m.disturbance_scale < 0.0 {
            return Err(invalid(
                "robustness.disturbance_scale",
                format!("must be >= 0 (got {})", m.disturbance_scale),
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
        // Divided, not multiplied by 1e-6: n / 1e6 is the correctly rounded n µs, as is the
        // literal period, so a margin equal to the period compares equal (100 * 1e-6 rounds
        // below 1e-4, which let a 100 µs margin through with a 100 µs period).
        let margin_s = rt.spin_margin_us as f64 / 1e6;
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
            if p.standby_core.is_some() && matches!(name, "plant" | "monitor") {
                return Err(invalid(
                    format!("runtime.{name}.standby_core"),
                    "only the controller and the observer have a standby",
                ));
            }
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
        let scale = self.robustness.disturbance_scale;
        std::array::from_fn(|i| (d.slow_gain.abs() * slow[i] + d.pulse_amplitude_nm.abs()) * scale)
    }

    /// The actuator bound Γ̄ in force: `vehicle.torque_limit_nm` times
    /// `robustness.actuator_bound_scale` (exactly the configured one at the default scale 1).
    #[must_use]
    pub fn torque_limit_nm(&self) -> [f64; 3] {
        let s = self.robustness.actuator_bound_scale;
        self.vehicle.torque_limit_nm.map(|l| l * s)
    }

    /// The saturation levels (M_i1, M_i2) of law (16) in force: the configured ones times
    /// `robustness.actuator_bound_scale`, scaled with Γ̄ so that M_i1 < M_i2 ≤ Γ̄ still holds and
    /// the feedback keeps its share of the authority.
    #[must_use]
    pub fn saturation_levels_nm(&self) -> ([f64; 3], [f64; 3]) {
        let s = self.robustness.actuator_bound_scale;
        let c = &self.controller;
        (c.m1_nm.map(|m| m * s), c.m2_nm.map(|m| m * s))
    }

    /// The inertia the plant integrates: J_true = diag(1 + δ_i)·J, kg·m² (the controller and the
    /// ESO use the nominal `vehicle.inertia_kg_m2`).
    #[must_use]
    pub fn true_inertia_kg_m2(&self) -> [f64; 3] {
        let d = self.robustness.inertia_error;
        std::array::from_fn(|i| self.vehicle.inertia_kg_m2[i] * (1.0 + d[i]))
    }

    /// The paper's sufficient conditions of Proposition 2 that these parameters do not meet,
    /// one sentence each with both sides ([`crate::proposition2`]).
    #[must_use]
    pub fn warnings(&self) -> Vec<String> {
        crate::proposition2::not_met(self)
            .iter()
            .map(ToString::to_string)
            .collect()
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
        // docs/configuration.md: with a response this fast neither condition can hold; validation accepts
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
    fn robustness_defaults_leave_the_paper_scenario_exactly() {
        let c = Config::default();
        assert_eq!(c.torque_limit_nm(), c.vehicle.torque_limit_nm);
        assert_eq!(
            c.saturation_levels_nm(),
            (c.controller.m1_nm, c.controller.m2_nm)
        );
        assert_eq!(c.true_inertia_kg_m2(), c.vehicle.inertia_kg_m2);
        assert!(c.robustness.sensor_is_ideal());
        let mut bias = Config::default();
        bias.robustness.gyro_bias_rad_s[1] = 1e-3;
        assert!(!bias.robustness.sensor_is_ideal());
    }

    #[test]
    fn the_bound_scale_scales_the_actuator_and_both_saturation_levels() {
        let c = Config::from_toml_str(
            "[robustness]\nactuator_bound_scale = 0.5\ninertia_error = [0.1, -0.2, 0.0]\n\
             disturbance_scale = 2.0",
        )
        .unwrap();
        assert_eq!(c.torque_limit_nm(), [4.8e-3, 4.8e-3, 2.45e-3]);
        let (m1, m2) = c.saturation_levels_nm();
        assert_eq!(m2, [4.8e-3, 4.8e-3, 2.45e-3]);
        assert_eq!(m1, [2.75e-3, 2.75e-3, 1.7e-3]);
        let j = c.true_inertia_kg_m2();
        assert!((j[0] - 1.199e-5).abs() < 1e-18 && (j[1] - 0.88e-5).abs() < 1e-18);
        assert_eq!(j[2], c.vehicle.inertia_kg_m2[2]);
        let nominal = Config::default().disturbance_bound_nm();
        let k0 = c.disturbance_bound_nm();
        assert!((0..3).all(|i| (k0[i] - 2.0 * nominal[i]).abs() < 1e-15));
    }

    #[test]
    fn horizon_ticks_rounds() {
        assert_eq!(ScenarioConfig::default().horizon_ticks(), 10_000);
    }

    // -----------------------------------------------------------------------------------------
    // Every refusal of `validate()`, with the field it names.
    //
    // Each case is a TOML file that differs from the paper scenario in one place, the field the
    // refusal must name (the TOML key path a user would edit, with the index for arrays), and
    // words of the constraint including the value found. `every_refusal_site_has_a_case` reads
    // `validate()`'s own source and fails when a refusal is added without a case here.

    /// (TOML, field named, words of the constraint).
    const REFUSALS: &[(&str, &str, &str)] = &[
        // [vehicle]
        (
            "[vehicle]\ninertia_kg_m2 = [1e-5, 0.0, 2e-5]",
            "vehicle.inertia_kg_m2[1]",
            "must be > 0 (got 0)",
        ),
        (
            "[vehicle]\ninertia_kg_m2 = [nan, 1e-5, 2e-5]",
            "vehicle.inertia_kg_m2[0]",
            "must be finite (got NaN)",
        ),
        (
            "[vehicle]\ntorque_limit_nm = [9.6e-3, 9.6e-3, -1.0]",
            "vehicle.torque_limit_nm[2]",
            "must be > 0 (got -1)",
        ),
        (
            "[vehicle]\ntorque_limit_nm = [inf, 9.6e-3, 4.9e-3]",
            "vehicle.torque_limit_nm[0]",
            "must be finite (got inf)",
        ),
        // [scenario]
        (
            "[scenario]\nq0 = [0.0, 0.0, 0.0, 0.0]",
            "scenario.q0",
            "cannot be normalised to a unit quaternion (norm 0e0)",
        ),
        (
            "[scenario]\nq0 = [1e-7, 0.0, 0.0, 0.0]",
            "scenario.q0",
            "cannot be normalised to a unit quaternion (norm 1e-7)",
        ),
        (
            "[scenario]\nq0 = [nan, 0.0, 0.0, 1.0]",
            "scenario.q0[0]",
            "must be finite (got NaN)",
        ),
        (
            "[scenario]\nqd0 = [0.0, 0.0, 0.0, 0.0]",
            "scenario.qd0",
            "cannot be normalised to a unit quaternion (norm 0e0)",
        ),
        (
            "[scenario]\nqd0 = [1.0, inf, 0.0, 0.0]",
            "scenario.qd0[1]",
            "must be finite (got inf)",
        ),
        (
            "[scenario]\nomega0_rad_s = [0.0, 0.0, nan]",
            "scenario.omega0_rad_s[2]",
            "must be finite (got NaN)",
        ),
        (
            "[scenario]\nperiod_s = 0.0",
            "scenario.period_s",
            "must be > 0 (got 0)",
        ),
        (
            "[scenario]\nperiod_s = -1e-3",
            "scenario.period_s",
            "must be > 0 (got -0.001)",
        ),
        (
            "[scenario]\nperiod_s = nan",
            "scenario.period_s",
            "must be finite (got NaN)",
        ),
        (
            "[scenario]\nhorizon_s = 0.0",
            "scenario.horizon_s",
            "must be > 0 (got 0)",
        ),
        (
            "[scenario]\nhorizon_s = -inf",
            "scenario.horizon_s",
            "must be finite (got -inf)",
        ),
        (
            "[scenario]\nhorizon_s = 0.0005",
            "scenario.horizon_s",
            "must be at least one period (got 0.0005 < period_s 0.001)",
        ),
        // [reference]
        (
            "[reference]\namplitude_rad_s = [0.1, nan, -0.1]",
            "reference.amplitude_rad_s[1]",
            "must be finite (got NaN)",
        ),
        (
            "[reference]\nfrequency_rad_s = [inf, 0.5, 0.2]",
            "reference.frequency_rad_s[0]",
            "must be finite (got inf)",
        ),
        // [disturbance]
        (
            "[disturbance]\nslow_gain = nan",
            "disturbance.slow_gain",
            "must be finite (got NaN)",
        ),
        (
            "[disturbance]\npulse_amplitude_nm = inf",
            "disturbance.pulse_amplitude_nm",
            "must be finite (got inf)",
        ),
        (
            "[disturbance]\npulse_sign = [1.0, -1.0, nan]",
            "disturbance.pulse_sign[2]",
            "must be finite (got NaN)",
        ),
        (
            "[disturbance]\npulse_start_s = [2.5, -inf, 7.5]",
            "disturbance.pulse_start_s[1]",
            "must be finite (got -inf)",
        ),
        (
            "[disturbance]\npulse_width_s = 0.0",
            "disturbance.pulse_width_s",
            "must be > 0 (got 0)",
        ),
        (
            "[disturbance]\npulse_width_s = nan",
            "disturbance.pulse_width_s",
            "must be finite (got NaN)",
        ),
        (
            "[disturbance]\nlogistic_edge_s = -0.01",
            "disturbance.logistic_edge_s",
            "must be > 0 (got -0.01)",
        ),
        (
            "[disturbance]\nlogistic_edge_s = inf",
            "disturbance.logistic_edge_s",
            "must be finite (got inf)",
        ),
        // [controller]
        (
            "[controller]\nlambda_nm_s_rad = [4.36e-4, 0.0, 8.44e-4]",
            "controller.lambda_nm_s_rad[1]",
            "must be > 0 (got 0)",
        ),
        (
            "[controller]\nlambda_nm_s_rad = [nan, 4.40e-4, 8.44e-4]",
            "controller.lambda_nm_s_rad[0]",
            "must be finite (got NaN)",
        ),
        (
            "[controller]\nrho_rad_s = [20.0, 20.0, -20.0]",
            "controller.rho_rad_s[2]",
            "must be > 0 (got -20)",
        ),
        (
            "[controller]\nrho_rad_s = [20.0, inf, 20.0]",
            "controller.rho_rad_s[1]",
            "must be finite (got inf)",
        ),
        (
            "[controller]\nm1_nm = [0.0, 5.5e-3, 3.4e-3]",
            "controller.m1_nm[0]",
            "must be > 0 (got 0)",
        ),
        (
            "[controller]\nm1_nm = [5.5e-3, 5.5e-3, nan]",
            "controller.m1_nm[2]",
            "must be finite (got NaN)",
        ),
        (
            "[controller]\nm2_nm = [9.6e-3, 0.0, 4.9e-3]",
            "controller.m2_nm[1]",
            "must be > 0 (got 0)",
        ),
        (
            "[controller]\nm2_nm = [-inf, 9.6e-3, 4.9e-3]",
            "controller.m2_nm[0]",
            "must be finite (got -inf)",
        ),
        (
            "[controller]\nm1_nm = [9.6e-3, 5.5e-3, 3.4e-3]",
            "controller.m1_nm[0]",
            "must be < controller.m2_nm[0] (got M11 = 0.0096 >= M12 = 0.0096)",
        ),
        (
            "[controller]\nm1_nm = [5.5e-3, 5.5e-3, 5.0e-3]",
            "controller.m1_nm[2]",
            "must be < controller.m2_nm[2] (got M31 = 0.005 >= M32 = 0.0049)",
        ),
        (
            "[controller]\nm2_nm = [9.6e-3, 9.6e-3, 5.0e-3]",
            "controller.m2_nm[2]",
            "must not exceed vehicle.torque_limit_nm[2] (got M32 = 0.005 > Γ̄3 = 0.0049)",
        ),
        (
            "[controller]\nshortest_rotation_hysteresis = nan",
            "controller.shortest_rotation_hysteresis",
            "must be finite (got NaN)",
        ),
        (
            "[controller]\nshortest_rotation_hysteresis = 1.0",
            "controller.shortest_rotation_hysteresis",
            "must be in [0, 1) (got 1)",
        ),
        (
            "[controller]\nshortest_rotation_hysteresis = -0.01",
            "controller.shortest_rotation_hysteresis",
            "must be in [0, 1) (got -0.01)",
        ),
        // [observer]
        (
            "[observer]\nbandwidth_rad_s = 0.0",
            "observer.bandwidth_rad_s",
            "must be > 0 (got 0)",
        ),
        (
            "[observer]\nbandwidth_rad_s = inf",
            "observer.bandwidth_rad_s",
            "must be finite (got inf)",
        ),
        (
            "[observer]\nbandwidth_rad_s = 2000.0\ndiscretisation = \"euler\"",
            "observer.bandwidth_rad_s",
            "with discretisation = \"euler\" needs bandwidth_rad_s * scenario.period_s < 2 (got 2)",
        ),
        // [robustness]
        (
            "[robustness]\ninertia_error = [0.0, nan, 0.0]",
            "robustness.inertia_error[1]",
            "must be finite (got NaN)",
        ),
        (
            "[robustness]\ninertia_error = [0.0, 0.0, -1.0]",
            "robustness.inertia_error[2]",
            "must be > -1 (J_true = (1 + δ)·J must stay positive; got -1)",
        ),
        (
            "[robustness]\ninertia_error = [-1.5, 0.0, 0.0]",
            "robustness.inertia_error[0]",
            "must be > -1 (J_true = (1 + δ)·J must stay positive; got -1.5)",
        ),
        (
            "[robustness]\ngyro_noise_rad_s = -0.01",
            "robustness.gyro_noise_rad_s",
            "must be >= 0 (a standard deviation; got -0.01)",
        ),
        (
            "[robustness]\ngyro_noise_rad_s = inf",
            "robustness.gyro_noise_rad_s",
            "must be finite (got inf)",
        ),
        (
            "[robustness]\ngyro_bias_rad_s = [0.0, 0.0, nan]",
            "robustness.gyro_bias_rad_s[2]",
            "must be finite (got NaN)",
        ),
        (
            "[robustness]\nmeasurement_delay_ticks = 10000",
            "robustness.measurement_delay_ticks",
            "must be shorter than the run (got 10000 >= its 10000 ticks)",
        ),
        (
            "[robustness]\nactuator_bound_scale = 0.0",
            "robustness.actuator_bound_scale",
            "must be in (0, 1] (weaker actuators; got 0)",
        ),
        (
            "[robustness]\nactuator_bound_scale = -0.5",
            "robustness.actuator_bound_scale",
            "must be in (0, 1] (weaker actuators; got -0.5)",
        ),
        (
            "[robustness]\nactuator_bound_scale = 1.01",
            "robustness.actuator_bound_scale",
            "must be in (0, 1] (weaker actuators; got 1.01)",
        ),
        (
            "[robustness]\nactuator_bound_scale = nan",
            "robustness.actuator_bound_scale",
            "must be finite (got NaN)",
        ),
        (
            "[robustness]\ndisturbance_scale = -1.0",
            "robustness.disturbance_scale",
            "must be >= 0 (got -1)",
        ),
        (
            "[robustness]\ndisturbance_scale = inf",
            "robustness.disturbance_scale",
            "must be finite (got inf)",
        ),
        // [runtime]
        (
            "[runtime]\ndeadline_fraction = nan",
            "runtime.deadline_fraction",
            "must be finite (got NaN)",
        ),
        (
            "[runtime]\ndeadline_fraction = 1.5",
            "runtime.deadline_fraction",
            "must be in (0, 1) (got 1.5)",
        ),
        (
            "[runtime]\ndeadline_fraction = 1.0",
            "runtime.deadline_fraction",
            "must be in (0, 1) (got 1)",
        ),
        (
            "[runtime]\ndeadline_fraction = 0.0",
            "runtime.deadline_fraction",
            "must be in (0, 1) (got 0)",
        ),
        (
            "[runtime]\nstartup_timeout_s = 0.0",
            "runtime.startup_timeout_s",
            "must be > 0 (got 0)",
        ),
        (
            "[runtime]\nstartup_timeout_s = inf",
            "runtime.startup_timeout_s",
            "must be finite (got inf)",
        ),
        (
            "[runtime]\nstatus_interval_s = -1.0",
            "runtime.status_interval_s",
            "must be > 0 (got -1)",
        ),
        (
            "[runtime]\nstatus_interval_s = nan",
            "runtime.status_interval_s",
            "must be finite (got NaN)",
        ),
        (
            "[runtime]\nmonitor_buffer_ticks = 15",
            "runtime.monitor_buffer_ticks",
            "must be at least 16 (got 15)",
        ),
        (
            "[runtime]\nmonitor_buffer_ticks = 0",
            "runtime.monitor_buffer_ticks",
            "must be at least 16 (got 0)",
        ),
        (
            "[runtime.plant]\nstandby_core = 1",
            "runtime.plant.standby_core",
            "only the controller and the observer have a standby",
        ),
        (
            "[runtime.monitor]\nstandby_core = 0",
            "runtime.monitor.standby_core",
            "only the controller and the observer have a standby",
        ),
        (
            "[runtime]\ncatch_up_ticks = 0",
            "runtime.catch_up_ticks",
            "must be at least 1 (got 0)",
        ),
        (
            "[runtime]\nmonitor_poll_ms = 0",
            "runtime.monitor_poll_ms",
            "must be > 0 (got 0)",
        ),
        (
            "[runtime]\nspin_margin_us = 1000",
            "runtime.spin_margin_us",
            "must be shorter than scenario.period_s (got 1000 µs >= 1000 µs)",
        ),
        (
            "[scenario]\nperiod_s = 1e-4\n[runtime]\nspin_margin_us = 100",
            "runtime.spin_margin_us",
            "must be shorter than scenario.period_s (got 100 µs >= 100 µs)",
        ),
        (
            "[runtime.plant]\nfifo_priority = 0",
            "runtime.plant.fifo_priority",
            "must be in 1..=99 (got 0)",
        ),
        (
            "[runtime.controller]\nfifo_priority = 100",
            "runtime.controller.fifo_priority",
            "must be in 1..=99 (got 100)",
        ),
        (
            "[runtime.observer]\nfifo_priority = -1",
            "runtime.observer.fifo_priority",
            "must be in 1..=99 (got -1)",
        ),
        (
            "[runtime.monitor]\nfifo_priority = 100",
            "runtime.monitor.fifo_priority",
            "must be in 1..=99 (got 100)",
        ),
    ];

    /// The value at a dotted key path (`a.b.c`, `a.b[2]`) of a TOML table, if it is there.
    fn toml_value<'a>(table: &'a toml::Table, field: &str) -> Option<&'a toml::Value> {
        let (path, index) = match field.split_once('[') {
            Some((p, rest)) => (p, Some(rest.trim_end_matches(']').parse::<usize>().ok()?)),
            None => (field, None),
        };
        let mut keys = path.split('.');
        let mut value = table.get(keys.next()?)?;
        for key in keys {
            value = value.as_table()?.get(key)?;
        }
        match index {
            Some(i) => value.as_array()?.get(i),
            None => Some(value),
        }
    }

    /// The refusal of `toml`, as (field, constraint); panics unless it is a `ConfigError::Invalid`.
    fn refusal_of(toml: &str) -> (String, String) {
        match Config::from_toml_str(toml) {
            Err(ConfigError::Invalid { field, constraint }) => (field, constraint),
            Err(other) => panic!("{toml:?}: expected a refused value, got: {other}"),
            Ok(_) => panic!("{toml:?}: accepted, but it must be refused"),
        }
    }

    #[test]
    fn every_refusal_names_its_field_and_constraint() {
        let mut wrong = Vec::new();
        for &(toml, field, words) in REFUSALS {
            // The case itself must set the field it expects to be named (so that the name is a
            // key path the user can find in their file), and be valid TOML for the schema.
            let table: toml::Table = toml::from_str(toml).expect("the case is TOML");
            assert!(
                toml_value(&table, field).is_some(),
                "case {toml:?} does not set `{field}`"
            );
            let (got_field, constraint) = refusal_of(toml);
            let message = Config::from_toml_str(toml).unwrap_err().to_string();
            if got_field != field || !constraint.contains(words) {
                wrong.push(format!(
                    "{toml:?}\n    expected `{field}` {words}\n    got      `{got_field}` {constraint}"
                ));
            }
            // What the user reads: the field in backquotes, then the constraint.
            assert_eq!(
                message,
                format!("invalid config: `{got_field}` {constraint}")
            );
        }
        assert!(
            wrong.is_empty(),
            "refusals that name the wrong field or constraint:\n{}",
            wrong.join("\n")
        );
    }

    #[test]
    fn values_just_inside_each_bound_are_accepted() {
        // The other side of every bound with an edge, so that a check cannot pass its refusal
        // case by refusing too much.
        for toml in [
            "[scenario]\nhorizon_s = 0.001",
            "[scenario]\nq0 = [1e-5, 0.0, 0.0, 0.0]",
            "[controller]\nm1_nm = [9.5e-3, 5.5e-3, 3.4e-3]",
            "[controller]\nm2_nm = [9.6e-3, 9.6e-3, 4.9e-3]",
            "[controller]\nshortest_rotation_hysteresis = 0.0",
            "[controller]\nshortest_rotation_hysteresis = 0.999",
            "[observer]\nbandwidth_rad_s = 1999.0\ndiscretisation = \"euler\"",
            "[runtime]\ndeadline_fraction = 0.999",
            "[runtime]\ndeadline_fraction = 0.001",
            "[runtime]\nmonitor_buffer_ticks = 16",
            "[runtime]\ncatch_up_ticks = 1",
            "[runtime]\nmonitor_poll_ms = 1",
            "[runtime]\nspin_margin_us = 999",
            "[runtime.plant]\nfifo_priority = 1",
            "[runtime.monitor]\nfifo_priority = 99",
            "[disturbance]\nslow_gain = 0.0\npulse_amplitude_nm = 0.0\npulse_sign = [0.0, 0.0, 0.0]",
            "[reference]\namplitude_rad_s = [0.0, 0.0, 0.0]\nfrequency_rad_s = [0.0, 0.0, 0.0]",
            "[robustness]\ninertia_error = [-0.999, 5.0, 0.0]",
            "[robustness]\ngyro_noise_rad_s = 0.0\ngyro_bias_rad_s = [-1.0, 0.0, 1.0]",
            "[robustness]\nmeasurement_delay_ticks = 9999",
            "[robustness]\nactuator_bound_scale = 1.0",
            "[robustness]\nactuator_bound_scale = 0.001",
            "[robustness]\ndisturbance_scale = 0.0",
        ] {
            if let Err(e) = Config::from_toml_str(toml) {
                panic!("{toml:?} is inside the bounds but was refused: {e}");
            }
        }
    }

    /// One way `validate()` refuses: a call of a check helper or of `invalid`, with the field
    /// (a pattern: `{…}` stands for a formatted index or name) and what it must be shown to say.
    #[derive(Debug)]
    struct Site {
        field: String,
        /// Beginnings of the constraints this site produces, each needing a case.
        constraints: Vec<String>,
    }

    /// The string literal starting at `text[at..]` (after optional whitespace and an optional
    /// `format!(`), and the offset just past it.
    fn literal_at(text: &str, at: usize) -> (String, usize) {
        let mut rest = text[at..].trim_start();
        if let Some(r) = rest.strip_prefix("format!(") {
            rest = r.trim_start();
        }
        let rest = rest.strip_prefix('"').unwrap_or_else(|| {
            panic!(
                "validate(): expected a string literal at {:?}",
                &text[at..(at + 60).min(text.len())]
            )
        });
        let start = text.len() - rest.len();
        let mut end = start;
        let bytes = text.as_bytes();
        while bytes[end] != b'"' || bytes[end - 1] == b'\\' {
            end += 1;
        }
        (text[start..end].to_string(), end + 1)
    }

    /// The refusal sites of `validate()`, read from this file.
    fn refusal_sites() -> Vec<Site> {
        let source = include_str!("config.rs");
        let start = source
            .find("    pub fn validate(&self) -> Result<(), ConfigError> {\n")
            .expect("validate() is in config.rs");
        let body_start = source[start..].find('\n').unwrap() + start;
        let body_end = source[body_start..].find("\n    }\n").unwrap() + body_start;
        let body = &source[body_start..body_end];
        let helpers: [(&str, &[&str]); 3] = [
            ("check_finite(", &["must be finite"]),
            ("check_positive(", &["must be finite", "must be > 0"]),
            (
                "check_unit_able(",
                &["must be finite", "cannot be normalised"],
            ),
        ];
        let mut sites = Vec::new();
        for (call, constraints) in helpers {
            for (at, _) in body.match_indices(call) {
                let (field, _) = literal_at(body, at + call.len());
                sites.push(Site {
                    field,
                    constraints: constraints.iter().map(|c| c.to_string()).collect(),
                });
            }
        }
        let helper_sites = sites.len();
        let mut invalid_sites = 0;
        for (at, _) in body.match_indices("invalid(") {
            let (field, after_field) = literal_at(body, at + "invalid(".len());
            // Past the field's `)` of format!, if any, and the comma.
            let comma = body[after_field..].find(',').unwrap() + after_field;
            let (constraint, _) = literal_at(body, comma + 1);
            let prefix = constraint
                .split(['{', '\\'])
                .next()
                .unwrap()
                .trim_end()
                .to_string();
            sites.push(Site {
                field,
                constraints: vec![prefix],
            });
            invalid_sites += 1;
        }
        // Every way out with an error must be one of the sites above: each helper call ends in
        // `)?` and each `invalid(` is returned with `Err(`. A refusal written any other way (a new
        // helper, a `ConfigError` built in place) makes these counts differ.
        assert_eq!(
            body.matches(")?").count(),
            helper_sites,
            "validate() has a `?` that is not a check_finite/check_positive/check_unit_able call: \
             teach this test the new kind of refusal"
        );
        assert_eq!(
            body.matches("Err(").count(),
            invalid_sites,
            "validate() returns an error not made by invalid(): teach this test the new kind"
        );
        assert!(
            !body.contains("ConfigError"),
            "validate() builds a ConfigError in place"
        );
        sites
    }

    /// Whether `field` matches `pattern`, where `{…}` in the pattern stands for one or more
    /// characters of an index or a key.
    fn field_matches(pattern: &str, field: &str) -> bool {
        match pattern.find('{') {
            None => pattern == field,
            Some(open) => {
                let close = pattern[open..].find('}').unwrap() + open;
                let (head, tail) = (&pattern[..open], &pattern[close + 1..]);
                let Some(rest) = field.strip_prefix(head) else {
                    return false;
                };
                (1..=rest.len()).any(|n| {
                    rest[..n]
                        .chars()
                        .all(|c| c.is_ascii_alphanumeric() || c == '_')
                        && field_matches(tail, &rest[n..])
                })
            }
        }
    }

    #[test]
    fn every_refusal_site_has_a_case() {
        let produced: Vec<(String, String)> = REFUSALS
            .iter()
            .map(|&(toml, ..)| refusal_of(toml))
            .collect();
        let sites = refusal_sites();
        // validate() had 35 sites when this was written; fewer means the reader lost some.
        assert!(
            sites.len() >= 35,
            "only {} refusal sites found in validate()",
            sites.len()
        );
        let mut missing = Vec::new();
        for site in &sites {
            for constraint in &site.constraints {
                let covered = produced.iter().any(|(field, c)| {
                    // A helper names an array element `field[i]`.
                    let base = field.split('[').next().unwrap();
                    (field_matches(&site.field, field) || field_matches(&site.field, base))
                        && c.starts_with(constraint.as_str())
                });
                if !covered {
                    missing.push(format!("`{}` {constraint}…", site.field));
                }
            }
        }
        assert!(
            missing.is_empty(),
            "refusals of validate() without a case in REFUSALS:\n  {}",
            missing.join("\n  ")
        );
        // Two sites that no case could tell apart would let one case cover both.
        for (i, a) in sites.iter().enumerate() {
            for b in &sites[i + 1..] {
                assert!(
                    a.field != b.field || a.constraints.iter().all(|c| !b.constraints.contains(c)),
                    "two refusals of `{}` say the same thing: {:?} / {:?}",
                    a.field,
                    a.constraints,
                    b.constraints
                );
            }
        }
    }
}
