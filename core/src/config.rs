//! The controller's own settings: the configuration file's `[control]`, `[posture]`,
//! `[region]`, `[feasibility]`, `[gait]`, `[zmp_control]`, `[ankle_damping]`,
//! `[ankle_levelling]`, `[step_adjustment]` and `[model]` sections (SI units: m, s, rad, kg).
//! The app's configuration file holds them beside the devices' sections and hands the
//! controller a [`ControllerConfig`]; nothing here reads a file.

use serde::{Deserialize, Serialize};

use crate::Side;
use crate::validate::{Invalid, non_negative, ordered, positive};
use crate::walking::ankle_damping::AnkleDampingGains;
use crate::walking::command::Command;
use crate::walking::cp_control::ZmpControlGains;
use crate::walking::feasibility::{
    Fallback, FeasibilityRule, Limits, PreviousCommand, TimeBound, ZmpRegion,
};
use crate::walking::reference_cp::{ReferenceAnchor, ReferenceMode, ReferenceZmp};
use crate::walking::step_adjustment::StepAdjustmentConfig;
use crate::walking::swing::SwingShape;

/// Which robot the configuration is for (`model.robot`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum RobotName {
    #[default]
    #[serde(rename = "darwin-op")]
    DarwinOp,
}

/// The controller's robot model and its calibration (`[model]`; `capwalk calibrate` writes it).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelConfig {
    /// The robot (only `"darwin-op"` is known).
    pub robot: RobotName,
    /// Added to the model's torso centre of mass, torso frame (x forward, y left, z up), m.
    pub torso_com_offset: [f64; 3],
}

/// The largest torso COM offset a configuration may state per axis, m: the published models
/// differ by 30 mm along x and 41 mm along z (darwin-op.md §2.10); more is not a calibration.
pub const MAX_TORSO_COM_OFFSET_M: f64 = 0.06;

impl ModelConfig {
    /// The controller's robot model: the shipped one with this calibration.
    ///
    /// # Errors
    /// Only if the shipped description is broken.
    pub fn robot_model(&self) -> Result<crate::model::RobotModel, crate::model::ModelError> {
        Ok(crate::model::RobotModel::darwin_op()?.with_torso_com_offset(self.torso_com_offset))
    }
}

/// The control loop.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControlConfig {
    /// Control period ΔT, s (the paper's 5 ms).
    pub dt: f64,
}

/// The walking posture: where the torso is over the feet. Zc follows from it through the model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PostureConfig {
    /// Torso origin above the sole plane while walking, m (straight legs: 0.3417).
    pub torso_height: f64,
    /// Lateral distance between the ankles when standing (S of stepping in place), m.
    pub stance_width: f64,
    /// Forward lean of the torso, rad.
    pub torso_pitch: f64,
    /// COM height Zc of the pendulum (method.md §2, Tc = sqrt(Zc/g)), m. With `zc_source = "model"`
    /// it is the model's COM height in this posture, stated so that people see it and checked
    /// against the model when the controller is built (must agree to 1 mm); with `"setting"` it
    /// is used as stated.
    pub zc: f64,
    /// Where the pendulum's Zc comes from.
    pub zc_source: ZcSource,
}

/// Where the pendulum's Zc comes from (`posture.zc_source`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ZcSource {
    /// The model's COM height in the walking posture; `posture.zc` must agree with it to 1 mm.
    #[default]
    Model,
    /// `posture.zc` as stated (a calibrated or published value). Only the pendulum (Tc, the ZMP
    /// controller's m·g/Zc) uses it; the body keeps its posture (the IK's COM target stays at
    /// the model's height).
    Setting,
}

/// Feasibility limits (method.md §3.5–3.6).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FeasibilityConfig {
    /// Shortest remaining single-support time a manipulation may produce, s.
    pub t_min: f64,
    /// Longest, s: of the whole single support or of its remaining time (`t_max_of`).
    pub t_max: f64,
    /// What `t_max` bounds: `"step"` (the whole single support, elapsed + remaining) or
    /// `"remaining"` (the time left after the manipulation).
    pub t_max_of: TimeBound,
    /// Bisection iterations N of Algorithm 1.
    pub bisection_iterations: u32,
    /// Which ZMP values of a plan must lie in the region: `"safe"` (P, Q and −Q) or `"paper"`
    /// (P and Q, the paper's test).
    pub rule: FeasibilityRule,
    /// Which command c_pre Algorithm 1 blends from: `"applied"` (the command in force),
    /// `"same_leg"` (the command of the swinging leg's last step) or `"before_change"`.
    pub previous: PreviousCommand,
    /// At the start of a single support where neither Algorithm 1's line nor the previous command
    /// is feasible: `"shorter_step"` (the largest feasible step from stepping in place at the
    /// desired timing) or `"previous"` (the previous command's plan, the paper's c_pre).
    pub fallback: Fallback,
    /// At the start of a single support where Algorithm 1 keeps the previous command, blend the
    /// timing (single and double support) towards the desired one too.
    pub blend_timing: bool,
    /// How much longer than the command's own single support a manipulation may make the whole
    /// single support, s (0: no bound but `t_max`).
    pub max_stretch: f64,
    /// Largest mean horizontal speed a plan may ask of the swing foot, m/s (0: no bound, the
    /// paper): a step whose swing foot would have to move faster is infeasible, and Algorithm 1
    /// shortens it.
    pub max_swing_speed: f64,
    /// Largest peak horizontal acceleration of the swing foot's quintic, m/s² (0: no bound).
    pub max_swing_acceleration: f64,
    /// Whether a plan's step must be in the legs' reach (the IK's, at the end of the swing and at
    /// the next swing's lift-off, the torso over the plan's COM; `leg_reach::walker_reach`): a
    /// step the legs cannot make is infeasible, and Algorithm 1 shortens it. false: the paper's
    /// checks alone (the IK clamps what it cannot reach).
    pub check_reach: bool,
    /// How far inside the robot's allowable region (`[region]`) a manipulation's ZMP must stay per
    /// second of single support it is held for, m/s (0: no margin, the paper's region alone).
    pub hold_margin: f64,
}

impl FeasibilityConfig {
    /// The feasibility check's limits (SI) in `region`, the allowable region a walk plans in, on
    /// a robot whose own region is `robot_region`.
    #[must_use]
    pub fn limits(&self, region: ZmpRegion, robot_region: ZmpRegion) -> Limits {
        Limits {
            region,
            robot_region,
            hold_margin_mps: self.hold_margin,
            t_min_s: self.t_min,
            t_max_s: self.t_max,
            t_max_of: self.t_max_of,
            bisection_iterations: self.bisection_iterations,
            rule: self.rule,
            previous: self.previous,
            fallback: self.fallback,
            blend_timing: self.blend_timing,
            max_stretch_s: self.max_stretch,
            max_swing_speed_mps: self.max_swing_speed,
            max_swing_acceleration_mps2: self.max_swing_acceleration,
        }
    }
}

/// Gait shape.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GaitConfig {
    /// Which leg swings first after standing (a scenario may override it).
    pub first_swing: Side,
    /// Start double support, s.
    pub start_duration: f64,
    /// Stop double support, s.
    pub stop_duration: f64,
    /// Swing foot height at mid-swing, m.
    pub lift_height: f64,
    /// Downward speed of the swing foot at landing, m/s (src/walking/swing.rs).
    pub landing_speed: f64,
    /// Upward speed of the swing foot at lift-off, m/s (src/walking/swing.rs).
    pub lift_off_speed: f64,
    /// Gain k = κ/Tc² of the swing legs' momentum feedforward, unitless; 0 = off
    /// (src/walking/swing_momentum.rs).
    pub swing_momentum_gain: f64,
    /// Single-support durations over which that gain ramps in from 0, s (src/walking/swing_momentum.rs).
    pub swing_momentum_ramp: [f64; 2],
    /// `"paper"` or `"exact"` reference CP (method.md §3.8).
    pub reference: ReferenceMode,
    /// Where the paper reference restarts at a mid-step change: `"nominal"` (the nominal CP,
    /// method.md §3.8) or `"reference"` (its own value).
    pub reference_anchor: ReferenceAnchor,
    /// How the paper reference's p_m is chosen: `"landing"` (it meets the nominal CP at the
    /// landing) or `"changed"` (the paper's P, Q or −Q by what changed, method.md §3.8).
    pub reference_zmp: ReferenceZmp,
    /// A command change that comes in the last this many seconds of a single support waits for
    /// the next step's start, where Algorithm 1 plans it from the beginning of a step; 0: at
    /// once, as the paper has it. s.
    pub late_change_s: f64,
    /// A change also waits when less than this share of its single support is left (the whole
    /// single support's duration; 0: `late_change_s` alone). In slow steps the last tenths of a
    /// second are more than `late_change_s`: a reversal there sends the swing foot up to 13 cm back
    /// in 0.2 s and it touches down early (docs/stress.md "Late changes in slow steps").
    pub late_change_share: f64,
    /// The command while none is given: `[T_lss, T_rss, T_lds, T_rds, F_l, F_r, S_l, S_r, θ_l, θ_r]`
    /// in s, m and rad.
    pub initial_command: [f64; 10],
}

/// Swing ankle levelling (an extension of method.md §3.10–3.11; [`crate::model::LegGeometry::levelled_ankle_pitch`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AnkleLevellingConfig {
    /// Re-solve the swing leg's ankle pitch from the measured hip and knee angles and torso
    /// attitude.
    pub enabled: bool,
    /// The correction fades in over this time from lift-off and out from landing, s.
    pub fade_time_s: f64,
}

/// Everything the controller is configured by; the configuration file's sections of the same
/// names.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ControllerConfig {
    pub control: ControlConfig,
    pub posture: PostureConfig,
    /// Allowable ZMP region (method.md §3.5), support foot frame, lateral measured outward, m.
    pub region: ZmpRegion,
    pub feasibility: FeasibilityConfig,
    pub gait: GaitConfig,
    /// ZMP controller (method.md §3.9).
    pub zmp_control: ZmpControlGains,
    /// Foot CoP control by ankle damping (an extension of method.md §3.9).
    pub ankle_damping: AnkleDampingGains,
    /// Swing ankle levelling (an extension of method.md §3.10–3.11).
    pub ankle_levelling: AnkleLevellingConfig,
    /// Capture-point step adjustment (an extension beyond the paper).
    pub step_adjustment: StepAdjustmentConfig,
    /// The robot model and its calibration.
    pub model: ModelConfig,
}

impl ControllerConfig {
    /// The initial command.
    #[must_use]
    pub fn initial_command(&self) -> Command {
        Command::from_array(self.gait.initial_command)
    }

    /// The swing foot's shape: lift height and landing speed.
    #[must_use]
    pub fn swing_shape(&self) -> SwingShape {
        SwingShape {
            lift_m: self.gait.lift_height,
            landing_speed_mps: self.gait.landing_speed,
            lift_off_speed_mps: self.gait.lift_off_speed,
        }
    }

    /// Checks every value; the error names the key (`section.key`).
    pub fn validate(&self) -> Result<(), Invalid> {
        positive("control.dt", self.control.dt)?;
        if self.control.dt > 0.05 {
            return Err(("control.dt", "must be at most 0.05 s".into()));
        }
        positive("posture.torso_height", self.posture.torso_height)?;
        positive("posture.stance_width", self.posture.stance_width)?;
        positive("posture.zc", self.posture.zc)?;
        if self.posture.zc > 0.5 {
            return Err((
                "posture.zc",
                "must be at most 0.5 m (the robot is 0.45 m tall)".into(),
            ));
        }
        if !self.posture.torso_pitch.is_finite() || self.posture.torso_pitch.abs() > 0.5 {
            return Err(("posture.torso_pitch", "must be within ±0.5 rad".into()));
        }
        self.region
            .validate()
            .map_err(|reason| ("region", reason))?;
        positive("feasibility.t_min", self.feasibility.t_min)?;
        positive("feasibility.t_max", self.feasibility.t_max)?;
        ordered(
            "feasibility.t_max",
            self.feasibility.t_min,
            self.feasibility.t_max,
        )?;
        non_negative(
            "feasibility.max_swing_speed",
            self.feasibility.max_swing_speed,
        )?;
        non_negative("feasibility.max_stretch", self.feasibility.max_stretch)?;
        non_negative("feasibility.hold_margin", self.feasibility.hold_margin)?;
        non_negative(
            "feasibility.max_swing_acceleration",
            self.feasibility.max_swing_acceleration,
        )?;
        if !(1..=52).contains(&self.feasibility.bisection_iterations) {
            return Err((
                "feasibility.bisection_iterations",
                "must be between 1 and 52".into(),
            ));
        }
        positive("gait.start_duration", self.gait.start_duration)?;
        positive("gait.stop_duration", self.gait.stop_duration)?;
        non_negative("gait.lift_height", self.gait.lift_height)?;
        if self.gait.lift_height > 0.1 {
            return Err(("gait.lift_height", "must be at most 0.1 m".into()));
        }
        non_negative("gait.late_change_s", self.gait.late_change_s)?;
        if !(0.0..=0.5).contains(&self.gait.late_change_share) {
            return Err(("gait.late_change_share", "must be between 0 and 0.5".into()));
        }
        if self.gait.late_change_s > 0.5 {
            return Err(("gait.late_change_s", "must be at most 0.5 s".into()));
        }
        non_negative("gait.landing_speed", self.gait.landing_speed)?;
        non_negative("gait.lift_off_speed", self.gait.lift_off_speed)?;
        non_negative("gait.swing_momentum_gain", self.gait.swing_momentum_gain)?;
        if self.gait.swing_momentum_gain > 1.0 {
            return Err(("gait.swing_momentum_gain", "must be at most 1".into()));
        }
        let [short, long] = self.gait.swing_momentum_ramp;
        non_negative("gait.swing_momentum_ramp", short)?;
        non_negative("gait.swing_momentum_ramp", long)?;
        ordered("gait.swing_momentum_ramp", short, long)?;
        if self.gait.lift_off_speed > 1.0 {
            return Err(("gait.lift_off_speed", "must be at most 1 m/s".into()));
        }
        if self.gait.landing_speed > 1.0 {
            return Err(("gait.landing_speed", "must be at most 1 m/s".into()));
        }
        positive("zmp_control.leak_time_s", self.zmp_control.leak_time_s)?;
        non_negative("zmp_control.kf_per_kg", self.zmp_control.kf_per_kg)?;
        non_negative("zmp_control.bound_m", self.zmp_control.bound_m)?;
        if !(0.0..=0.02).contains(&self.zmp_control.clip_margin_m) {
            return Err((
                "zmp_control.clip_margin_m",
                "must be between 0 and 0.02 m".into(),
            ));
        }
        if !(self.zmp_control.cp_horizon_s >= self.control.dt
            && self.zmp_control.cp_horizon_s <= 1.0)
        {
            return Err((
                "zmp_control.cp_horizon_s",
                "must be between control.dt and 1 s".into(),
            ));
        }
        positive(
            "ankle_levelling.fade_time_s",
            self.ankle_levelling.fade_time_s,
        )?;
        self.step_adjustment.validate()?;
        let a = &self.ankle_damping;
        non_negative("ankle_damping.damping_nms_per_rad", a.damping_nms_per_rad)?;
        positive("ankle_damping.leak_time_s", a.leak_time_s)?;
        positive("ankle_damping.return_time_s", a.return_time_s)?;
        non_negative("ankle_damping.bound_rad", a.bound_rad)?;
        if a.bound_rad > 0.3 {
            return Err(("ankle_damping.bound_rad", "must be at most 0.3 rad".into()));
        }
        non_negative("ankle_damping.margin_m", a.margin_m)?;
        non_negative(
            "ankle_damping.double_support_margin_m",
            a.double_support_margin_m,
        )?;
        let offset = self.model.torso_com_offset;
        if !offset
            .iter()
            .all(|v| v.is_finite() && v.abs() <= MAX_TORSO_COM_OFFSET_M)
        {
            return Err((
                "model.torso_com_offset",
                format!(
                    "must be within ±{MAX_TORSO_COM_OFFSET_M} m per axis (a calibration, not \
                     another robot), is {offset:?}"
                ),
            ));
        }
        Ok(())
    }
}

impl From<&ControllerConfig> for ControllerConfig {
    fn from(config: &ControllerConfig) -> Self {
        *config
    }
}
