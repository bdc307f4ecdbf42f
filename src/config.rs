//! The configuration file (TOML, SI units: m, s, rad, kg). `assets/config/default.toml` is the
//! shipped one; every key is documented there. Bad values are rejected with a message that names
//! the key.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::validate::Invalid;
use crate::walking::command::Command;
use crate::walking::cp_control::ZmpControlGains;
use crate::walking::feasibility::ZmpRegion;

// The controller's sections are the core's; the file holds them beside the devices' sections.
pub use crate::walking::command::CommandLimits;
pub use capwalk_core::config::{
    AnkleLevellingConfig, ControlConfig, ControllerConfig, FeasibilityConfig, GaitConfig,
    MAX_TORSO_COM_OFFSET_M, ModelConfig, PostureConfig, RobotName, ZcSource,
};

/// The shipped default configuration.
pub const DEFAULT_TOML: &str = include_str!("../assets/config/default.toml");

/// Why a configuration could not be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("{path}: cannot read")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {message}")]
    Parse { path: PathBuf, message: String },
    #[error("{path}: `{key}` {reason}")]
    Invalid {
        path: PathBuf,
        key: &'static str,
        reason: String,
    },
}

/// Lays `preset` over `base`, table by table; a key `base` lacks is an error naming it.
fn overlay(base: &mut toml::Table, preset: toml::Table, prefix: &str) -> Result<(), String> {
    for (key, value) in preset {
        let name = format!("{prefix}{key}");
        match (base.get_mut(&key), value) {
            (None, _) => return Err(format!("unknown key `{name}`")),
            (Some(toml::Value::Table(b)), toml::Value::Table(p)) => {
                overlay(b, p, &format!("{name}."))?;
            }
            (Some(toml::Value::Table(_)), _) => {
                return Err(format!("`{name}` must be a table"));
            }
            (Some(slot), v) => *slot = v,
        }
    }
    Ok(())
}

/// The whole configuration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    pub control: ControlConfig,
    pub posture: PostureConfig,
    /// Allowable ZMP region (method.md §3.5), support foot frame, lateral measured outward, m.
    pub region: ZmpRegion,
    pub feasibility: FeasibilityConfig,
    pub gait: GaitConfig,
    /// ZMP controller (method.md §3.9).
    pub zmp_control: ZmpControlGains,
    /// Foot CoP control by ankle damping (an extension of method.md §3.9).
    pub ankle_damping: crate::walking::ankle_damping::AnkleDampingGains,
    /// Swing ankle levelling (an extension of method.md §3.10–3.11).
    pub ankle_levelling: AnkleLevellingConfig,
    /// Capture-point step adjustment (an extension beyond the paper).
    pub step_adjustment: crate::walking::step_adjustment::StepAdjustmentConfig,
    pub limits: CommandLimits,
    /// What a person may drive and how fast it changes (gamepad, keyboard).
    pub teleop: crate::input::TeleopConfig,
    /// Gamepad bindings.
    pub gamepad: crate::input::gamepad::GamepadConfig,
    /// The robot model and its calibration.
    pub model: ModelConfig,
    /// The servos' gains and supply: written to the robot's MX-28s, run by the simulated ones.
    pub servo: crate::backend::mx28::ServoConfig,
    /// The real robot's bus: ramp, timeouts, retries, fault thresholds.
    pub robot: crate::backend::robot::RobotConfig,
    /// The estimator's settings (absent from a file: the defaults).
    #[serde(default)]
    pub estimation: EstimationConfig,
}

/// `[estimation]`: what the estimator (core/src/estimation) is configured by.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EstimationConfig {
    /// Time constant of the kinematic tilt correction, s (0 = off): the torso's roll and pitch
    /// over a flat support foot from the legs' kinematics correct the IMU's
    /// ([`crate::estimation::EstimatorParams::kinematic_tilt_time_constant_s`]). Used only
    /// where the encoders are measured (the simulator), never on a robot whose bus reports the
    /// goals sent.
    pub kinematic_tilt_s: f64,
}

impl Default for EstimationConfig {
    /// The shipped default's: the kinematic tilt correction at 0.03 s.
    fn default() -> Self {
        Self {
            kinematic_tilt_s: 0.03,
        }
    }
}

impl EstimationConfig {
    /// The estimator's parameters on a backend whose encoders are (`true`) or are not measured
    /// angles.
    #[must_use]
    pub fn params(&self, encoders_measured: bool) -> crate::estimation::EstimatorParams {
        crate::estimation::EstimatorParams {
            kinematic_tilt_time_constant_s: if encoders_measured {
                self.kinematic_tilt_s
            } else {
                0.0
            },
            ..Default::default()
        }
    }
}

impl Config {
    /// The shipped default.
    pub fn default_config() -> Result<Config, ConfigError> {
        Config::from_toml_str(DEFAULT_TOML, Path::new("assets/config/default.toml"))
    }

    /// Reads and validates a file.
    pub fn from_file(path: &Path) -> Result<Config, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            path: path.to_owned(),
            source,
        })?;
        Config::from_toml_str(&text, path)
    }

    /// Parses and validates TOML text; `path` only names it in errors.
    ///
    /// A file with the top-level key `base = "default"` is a preset: it holds only the keys it
    /// changes, laid over the shipped default (each must be one of the default's keys). Any other
    /// file must hold every key.
    pub fn from_toml_str(text: &str, path: &Path) -> Result<Config, ConfigError> {
        let parse = |message: String| ConfigError::Parse {
            path: path.to_owned(),
            message,
        };
        let mut table: toml::Table = toml::from_str(text).map_err(|e| parse(e.to_string()))?;
        if let Some(base) = table.remove("base") {
            if base.as_str() != Some("default") {
                return Err(parse(format!(
                    "`base` must be \"default\" (the shipped configuration), not {base}"
                )));
            }
            let mut merged: toml::Table = toml::from_str(DEFAULT_TOML)
                .map_err(|e| parse(format!("the shipped default: {e}")))?;
            overlay(&mut merged, table, "").map_err(parse)?;
            table = merged;
        }
        let config: Config = toml::Value::Table(table)
            .try_into()
            .map_err(|e: toml::de::Error| parse(e.to_string()))?;
        config
            .validate()
            .map_err(|(key, reason)| ConfigError::Invalid {
                path: path.to_owned(),
                key,
                reason,
            })?;
        Ok(config)
    }

    /// The controller's sections (what [`crate::controller::Controller`] is built from).
    #[must_use]
    pub fn controller(&self) -> ControllerConfig {
        ControllerConfig {
            control: self.control,
            posture: self.posture,
            region: self.region,
            feasibility: self.feasibility,
            gait: self.gait,
            zmp_control: self.zmp_control,
            ankle_damping: self.ankle_damping,
            ankle_levelling: self.ankle_levelling,
            step_adjustment: self.step_adjustment,
            model: self.model,
        }
    }

    /// What the inputs (keyboard, gamepad, scripts, random drives) are built from.
    #[must_use]
    pub fn input(&self) -> crate::input::InputConfig {
        crate::input::InputConfig {
            teleop: self.teleop,
            gamepad: self.gamepad,
            limits: self.limits,
            initial_command: self.initial_command(),
            stance_width_m: self.posture.stance_width,
            first_swing: self.gait.first_swing,
            region: self.region,
        }
    }

    /// The initial command.
    #[must_use]
    pub fn initial_command(&self) -> Command {
        self.controller().initial_command()
    }

    /// Checks every value; the error names the key.
    pub fn validate(&self) -> Result<(), Invalid> {
        self.controller().validate()?;
        self.limits.validate()?;
        let c = self.initial_command();
        if let Err(reason) = self.limits.check(&c) {
            return Err(("gait.initial_command", reason));
        }
        self.teleop.validate()?;
        self.gamepad.validate()?;
        self.servo.validate()?;
        self.robot.validate()?;
        let tilt = self.estimation.kinematic_tilt_s;
        if !(tilt.is_finite() && (0.0..=1.0).contains(&tilt)) {
            return Err((
                "estimation.kinematic_tilt_s",
                format!("must be between 0 and 1 s (0 = off), is {tilt}"),
            ));
        }
        Ok(())
    }
}

impl From<&Config> for ControllerConfig {
    fn from(config: &Config) -> Self {
        config.controller()
    }
}
