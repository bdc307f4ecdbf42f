//! The whole method for one control period: `Controller::tick(request, measurement)` →
//! joint targets and everything worth showing (method.md §3). Pure: no I/O, no clock, no allocation
//! per tick. Backends, inputs and the viewer only call it and read its output.
//!
//! One tick at time t (ΔT = `control.dt`):
//! 1. the request (walk/stand and the desired command) goes to the walker; a changed command in
//!    single support is manipulated at once (method.md §3.4, §3.6);
//! 2. the nominal trajectory advances to t + ΔT (method.md §3.7); ξ_t = ξ_ref(t + ΔT) (method.md §3.8);
//! 3. CP tracking: p_d from ξ_t and the measured CP ξ_c(t), clipped to the support polygon;
//!    the ZMP controller turns p_d − p_c into a COM correction (method.md §3.9);
//! 4. target COM = nominal COM + correction at height Zc; feet from the walker (method.md §3.10);
//!    whole-body IK places the torso so the model's COM meets the target (method.md §3.11);
//! 5. the swing leg's ankle pitch is re-solved for the measured hip and knee angles and torso
//!    attitude, so that the sole keeps its commanded pitch while the servos lag (ours,
//!    `ankle_levelling`).

use nalgebra::{Isometry3, Rotation3, UnitQuaternion, Vector3};

use crate::Side;
use crate::config::{AnkleLevellingConfig, ControllerConfig, ZcSource};
use crate::leg_reach;
use crate::model::leg_ik::Reach;
use crate::model::{
    BodyTarget, JointId, Joints, ModelError, RobotModel, UpperBody, WholeBodySolver,
};
use crate::walking::ankle_damping::{AnkleDamping, CopTracking, SoleTilt};
use crate::walking::command::Command;
use crate::walking::cp_control::{Correction, ZmpController, desired_zmp, target_ahead};
use crate::walking::events::{Events, Outcome, WalkEvent};
use crate::walking::feasibility::ZmpRegion;
use crate::walking::geometry::{Pose2, Rect};
use crate::walking::lipm::Lipm;
use crate::walking::manipulation::ZmpPlan;
use crate::walking::polygon::ConvexPolygon;
use crate::walking::reference_cp::ReferenceMode;
use crate::walking::swing::Kinematic;
use crate::walking::swing_momentum::SwingMomentum;
use crate::walking::walker::{Nominal, PhaseKind, Walker, WalkerParams};

pub use crate::measurement::{BodyMeasurement, FootPressure, Measurement};
pub use crate::walking::command::WalkRequest;

/// Samples of the reference-CP curve over the current phase in each output.
pub const REFERENCE_CURVE_SAMPLES: usize = 24;

/// Whether the robot stands on the support foot of a `swing` step: some foot reads a load (a ZMP
/// is measured) and the swing foot bears no more than the support foot. Otherwise (a push has put
/// the robot on a sole's rim or onto the other foot) a step adjustment would move a foot the robot
/// may stand on, for a CP measured over a foot that is not there.
fn stands_on_support(measurement: &Measurement, swing: Side) -> bool {
    let load = |side: Side| measurement.feet[side.index()].map_or(0.0, |f| f.load_n);
    measurement.zmp.is_some() && load(swing) <= load(swing.other())
}

/// Why a controller could not be built.
#[derive(Debug, thiserror::Error)]
pub enum ControllerError {
    #[error("robot model: {0}")]
    Model(#[from] ModelError),
    #[error(
        "config `posture.zc` = {stated:.4} m, but the model's COM in that posture is {derived:.4} m \
         high (torso_height {torso_height} m): set posture.zc = {derived:.4} (or posture.zc_source = \
         \"setting\" to use a Zc the model does not give)"
    )]
    ZcMismatch {
        stated: f64,
        derived: f64,
        torso_height: f64,
    },
    #[error("the model has no collision box under the {0} sole")]
    NoSole(Side),
    #[error("the walking posture is out of reach of the legs (torso_height too high or too low)")]
    PostureUnreachable,
}

/// Whether the CP stabilizer runs (method.md §3.9), for the paper's comparison.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Stabilizer {
    /// CP tracking and the ZMP controller correct the COM.
    #[default]
    Cp,
    /// The nominal MWPG COM goes straight to the IK (p_d is still computed and reported).
    None,
}

/// What a run sets beside the configuration (a scenario's choices, command-line flags).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunChoices {
    pub first_swing: Side,
    pub region: ZmpRegion,
    pub reference: ReferenceMode,
    pub stabilizer: Stabilizer,
}

impl RunChoices {
    /// The configuration's own choices.
    #[must_use]
    pub fn from_config(config: impl Into<ControllerConfig>) -> Self {
        let config = config.into();
        Self {
            first_swing: config.gait.first_swing,
            region: config.region,
            reference: config.gait.reference,
            stabilizer: Stabilizer::Cp,
        }
    }
}

/// Everything one tick decided, for backends, viewers and tests. World frame, SI.
#[derive(Debug, Clone)]
pub struct TickOutput {
    /// Tick number, from 0.
    pub tick: u64,
    /// Time this output is for (t + ΔT), s.
    pub t_s: f64,
    pub phase: PhaseKind,
    /// Current (or last) step, from 1; 0 before the first.
    pub step: u32,
    pub swing: Option<Side>,
    /// Which feet bear weight, `[left, right]`.
    pub contacts: [bool; 2],
    pub phase_elapsed_s: f64,
    pub phase_remaining_s: f64,
    /// Feet on the ground (world poses of the foot frames; the swing foot's is its lift-off pose).
    pub footholds: [Pose2; 2],
    /// Current foot poses (x, y, yaw) and heights z, m: the swing foot in the air.
    pub feet: [(Pose2, f64); 2],
    /// Where the swing foot lands now (after any step adjustment).
    pub swing_target: Option<Pose2>,
    /// Where the command puts it (before any step adjustment).
    pub commanded_target: Option<Pose2>,
    /// ZMP functions in force, support foot frame.
    pub plan: Option<ZmpPlan>,
    /// The feasibility blend of the last decision (1 = as commanded) and its outcome.
    pub lambda: f64,
    pub outcome: Outcome,
    /// Desired (after a stop request: in place) and applied commands.
    pub desired: Command,
    pub applied: Command,
    /// Nominal trajectory and reference CP at `t_s`.
    pub nominal: Nominal,
    /// ξ_t = ξ_ref(t + ΔT), the CP target of this tick, m.
    pub cp_target: [f64; 2],
    /// The measured CP this tick used, m.
    pub cp_measured: [f64; 2],
    /// p_d before and after clipping to the support polygon, m.
    pub desired_zmp_raw: [f64; 2],
    pub desired_zmp: [f64; 2],
    pub zmp_clipped: bool,
    /// The measured ZMP this tick used, m.
    pub zmp_measured: Option<[f64; 2]>,
    pub correction: Correction,
    /// Tilt of each commanded sole `[left, right]` by the ankle damping control, rad.
    pub sole_tilt: [SoleTilt; 2],
    /// Target COM (nominal + correction, at the posture's COM height: Zc unless a stated Zc
    /// differs from the model's), m.
    pub target_com: [f64; 3],
    /// Allowable ZMP region of the support foot (the frame foot in double support), world: the
    /// one the walk plans in (the scenario's).
    pub region: [[f64; 2]; 4],
    /// The robot's allowable region (config `[region]`) around the same foot, world: the one the
    /// sole carries. The same as `region` unless the scenario plans in another (the reduced one).
    pub robot_region: [[f64; 2]; 4],
    pub support_polygon: ConvexPolygon,
    /// ξ_ref over the current phase, world.
    pub reference_curve: [[f64; 2]; REFERENCE_CURVE_SAMPLES],
    /// Joint targets, servo convention, rad.
    pub joints: Joints<f64>,
    /// Torso pose of the IK solution.
    pub world_from_torso: Isometry3<f64>,
    /// COM of the IK solution minus the target, m.
    pub com_error: [f64; 3],
    pub events: Events,
}

/// The capture-point walking controller.
#[derive(Debug, Clone)]
pub struct Controller {
    walker: Walker,
    zmp_control: ZmpController,
    ankle: AnkleDamping,
    /// The swing legs' momentum feedforward (`gait.swing_momentum_gain`).
    swing_momentum: SwingMomentum,
    /// The rectangle of each foot's FSRs `[x_min, x_max, y_min, y_max]`, foot frame, m.
    fsr_rect: [[f64; 4]; 2],
    body: WholeBodySolver,
    upper_body: UpperBody,
    levelling: AnkleLevellingConfig,
    /// Weight of each leg's ankle levelling `[left, right]`: rising to 1 over `fade_time_s` while
    /// the leg swings, falling to 0 over the same time after it lands.
    levelling_weight: [f64; 2],
    /// The last full ankle pitch correction of each leg (before its weight), rad; held while there
    /// is no body measurement.
    levelling_offset: [f64; 2],
    lipm: Lipm,
    /// The model's COM height in the walking posture, m: the height of the IK's COM target (equal
    /// to the pendulum's Zc unless `posture.zc_source = "setting"` states another).
    com_height_m: f64,
    dt_s: f64,
    torso_pitch: f64,
    region: ZmpRegion,
    robot_region: ZmpRegion,
    stabilizer: Stabilizer,
    /// Torso origin above the soles in the walking posture, m (the step adjustment's IK check).
    torso_height_m: f64,
    cp_horizon_s: f64,
    /// `zmp_control.clip_margin_m`: how far inside the soles the desired ZMP is clipped, m.
    clip_margin_m: f64,
    torso_guess: Vector3<f64>,
    clipping: bool,
    ik_clamped: [bool; 2],
    measurement_rejected: bool,
    output: TickOutput,
}

impl Controller {
    /// A controller for the shipped DARwIn-OP model with the configuration's calibration
    /// (`[model]`).
    pub fn new(
        config: impl Into<ControllerConfig>,
        setup: &RunChoices,
    ) -> Result<Self, ControllerError> {
        let config = config.into();
        Self::with_model(config.model.robot_model()?, config, setup)
    }

    /// A controller for `model`. Derives the COM height of the walking posture from the model and,
    /// with `posture.zc_source = "model"`, checks `posture.zc` against it; with `"setting"` the
    /// pendulum uses `posture.zc` as stated.
    pub fn with_model(
        model: RobotModel,
        config: impl Into<ControllerConfig>,
        setup: &RunChoices,
    ) -> Result<Self, ControllerError> {
        let config = config.into();
        let sole = Side::BOTH.map(|s| sole_rect(&model, s));
        let sole_left = sole[0].ok_or(ControllerError::NoSole(Side::Left))?;
        let mut fsr_rect = [[0.0; 4]; 2];
        for side in Side::BOTH {
            fsr_rect[side.index()] =
                crate::sensors::fsr_rectangle(&model, side).ok_or(ControllerError::NoSole(side))?;
        }
        let mass = model.total_mass();
        let mut body = WholeBodySolver::new(model);
        let upper_body = UpperBody::walk_ready();
        let posture = body.standing_posture(
            config.posture.torso_height,
            config.posture.stance_width,
            &upper_body,
        );
        if posture.solution.leg_clamp.iter().any(|c| c.any()) {
            return Err(ControllerError::PostureUnreachable);
        }
        let derived = posture.com_height_m;
        let zc = match config.posture.zc_source {
            ZcSource::Model if (derived - config.posture.zc).abs() > 1e-3 => {
                return Err(ControllerError::ZcMismatch {
                    stated: config.posture.zc,
                    derived,
                    torso_height: config.posture.torso_height,
                });
            }
            ZcSource::Model => derived,
            ZcSource::Setting => config.posture.zc,
        };
        let lipm = Lipm::new(zc).ok_or(ControllerError::PostureUnreachable)?;
        let params = WalkerParams {
            lipm,
            limits: config.feasibility.limits(setup.region, config.region),
            stance_width_m: config.posture.stance_width,
            start_duration_s: config.gait.start_duration,
            stop_duration_s: config.gait.stop_duration,
            first_swing: setup.first_swing,
            reference: setup.reference,
            reference_anchor: config.gait.reference_anchor,
            reference_zmp: config.gait.reference_zmp,
            late_change_s: config.gait.late_change_s,
            late_change_share: config.gait.late_change_share,
            sole: sole_left,
            swing: config.swing_shape(),
            step_adjustment: config.step_adjustment,
        };
        let mut walker = Walker::new(params, config.initial_command());
        let torso_guess = posture.solution.world_from_torso.translation.vector;
        if config.feasibility.check_reach {
            walker.check_reach(leg_reach::walker_reach(
                &mut body,
                &upper_body,
                &config.posture,
                config.swing_shape(),
            ));
        }
        let mut controller = Self {
            walker,
            zmp_control: ZmpController::new(config.zmp_control, mass, zc),
            ankle: AnkleDamping::new(config.ankle_damping),
            swing_momentum: SwingMomentum::new(
                config.gait.swing_momentum_gain,
                config.gait.swing_momentum_ramp,
                lipm.tc(),
            ),
            fsr_rect,
            body,
            upper_body,
            levelling: config.ankle_levelling,
            levelling_weight: [0.0; 2],
            levelling_offset: [0.0; 2],
            lipm,
            com_height_m: derived,
            dt_s: config.control.dt,
            torso_pitch: config.posture.torso_pitch,
            region: setup.region,
            robot_region: config.region,
            stabilizer: setup.stabilizer,
            torso_height_m: config.posture.torso_height,
            cp_horizon_s: config.zmp_control.cp_horizon_s.max(config.control.dt),
            clip_margin_m: config.zmp_control.clip_margin_m,
            torso_guess,
            clipping: false,
            ik_clamped: [false; 2],
            measurement_rejected: false,
            output: TickOutput::placeholder(config.initial_command()),
        };
        controller.output_at_rest(0);
        Ok(controller)
    }

    /// The output of tick `tick` with no measurement: the walker's nominal state and the body
    /// solved for it (the standing posture before the first tick and after `stand_on`).
    fn output_at_rest(&mut self, tick: u64) {
        self.output = self.compose_output(tick, None, None, [0.0; 2], false);
        let mut events = Events::default();
        self.solve_body(&mut events);
        self.output.events = events;
    }

    /// Standing control again where the robot is: both feet on the ground at `feet` (world
    /// ground poses, `[left, right]`; a foot in the air is put down there), the COM at rest at
    /// `com` (world, m; clipped to the feet's support polygon), from time `t_s` and tick `tick`
    /// on (`Walker::stand_on`). Every feedback state starts from zero, and the output is the
    /// standing posture there. What resuming after an e-stop does (the app blends the held
    /// joints into it); the walk must be asked for again.
    pub fn stand_on(&mut self, feet: [Pose2; 2], com: [f64; 2], t_s: f64, tick: u64) {
        self.walker.stand_on(feet, com, t_s);
        self.zmp_control.reset();
        self.ankle.reset();
        self.swing_momentum.reset();
        self.levelling_weight = [0.0; 2];
        self.levelling_offset = [0.0; 2];
        self.clipping = false;
        self.ik_clamped = [false; 2];
        self.measurement_rejected = false;
        self.output_at_rest(tick);
    }

    /// The LIPM in use (Zc from the model, or as stated: `posture.zc_source`).
    #[must_use]
    pub fn lipm(&self) -> &Lipm {
        &self.lipm
    }

    /// The control period ΔT, s.
    #[must_use]
    pub fn dt_s(&self) -> f64 {
        self.dt_s
    }

    /// The walker (phases, footsteps, nominal trajectory).
    #[must_use]
    pub fn walker(&self) -> &Walker {
        &self.walker
    }

    /// The robot model.
    #[must_use]
    pub fn model(&self) -> &RobotModel {
        self.body.model()
    }

    /// Advances the swing legs' momentum feedforward by a period: the feet where the walker has
    /// them (the swing foot on its path, the others at rest) and the swings it previews, with
    /// the single support in progress, or the next one (none ahead: the whole gain, while the
    /// last swings' offset dies away).
    fn update_swing_momentum(&mut self) {
        let w = &self.walker;
        let swing_foot = *w.swing_foot();
        let feet = w.feet();
        let at = |s: Side| match w.swing() {
            Some(swing) if swing == s => [swing_foot.x, swing_foot.y],
            _ => [
                Kinematic::rest(feet[s.index()].x),
                Kinematic::rest(feet[s.index()].y),
            ],
        };
        let preview = w.swing_preview();
        let single_support_s = match w.phase() {
            PhaseKind::SingleSupport => w.phase_elapsed_s() + w.phase_remaining_s(),
            _ => preview[0].map_or(f64::INFINITY, |s| s.duration_s),
        };
        let feet = [at(Side::Left), at(Side::Right)];
        self.swing_momentum
            .update(feet, &preview, single_support_s, self.dt_s);
    }

    /// The last output (before the first tick: the standing posture).
    #[must_use]
    pub fn output(&self) -> &TickOutput {
        &self.output
    }

    /// The measurement a perfect robot would give now: the nominal CP and ZMP (for `plan` and
    /// tests of the method alone).
    #[must_use]
    pub fn ideal_measurement(&self) -> Measurement {
        let n = self.walker.nominal();
        Measurement {
            cp: n.cp,
            zmp: Some(n.zmp),
            feet: [None; 2],
            body: None,
        }
    }

    /// One control period.
    /// A measurement with a non-finite number is not used: the nominal CP stands in for it, the
    /// ZMP error counts as zero, and a `MeasurementRejected` event says so (once per bad spell).
    /// A non-finite number in the body measurement alone (encoders, torso attitude) drops only
    /// that (the ankle levelling holds its last correction), with the same event.
    pub fn tick(&mut self, request: &WalkRequest, measurement: &Measurement) -> &TickOutput {
        let mut events = Events::default();
        let finite = measurement.cp.iter().all(|v| v.is_finite())
            && measurement
                .zmp
                .is_none_or(|z| z.iter().all(|v| v.is_finite()))
            && measurement
                .feet
                .iter()
                .flatten()
                .all(|f| f.cop.iter().all(|v| v.is_finite()) && f.load_n.is_finite());
        // A non-finite body measurement is dropped alone (the CP, ZMP and feet are still used).
        let body_finite = measurement.body.is_none_or(|b| {
            b.joints.0.iter().all(|v| v.is_finite())
                && b.torso_roll_rad.is_finite()
                && b.torso_pitch_rad.is_finite()
        });
        let usable = finite && body_finite;
        if !usable && !self.measurement_rejected {
            events.push(WalkEvent::MeasurementRejected {
                t_s: self.walker.time_s(),
            });
        }
        self.measurement_rejected = !usable;
        let substitute;
        let measurement = if usable {
            measurement
        } else if finite {
            substitute = Measurement {
                body: None,
                ..*measurement
            };
            &substitute
        } else {
            substitute = Measurement {
                cp: self.walker.nominal().cp,
                zmp: None,
                feet: [None; 2],
                body: None,
            };
            &substitute
        };
        self.walker
            .request(request.walk, &request.command, &mut events);
        // Step adjustment is feedback: with `--stabilizer none` nothing measured reaches the
        // walker (the bare MWPG). Nor while the robot does not stand on the support foot.
        if let (Some(swing), Stabilizer::Cp) = (self.walker.swing(), self.stabilizer)
            && stands_on_support(measurement, swing)
        {
            let (model, height, pitch) = (self.body.model(), self.torso_height_m, self.torso_pitch);
            let mut reachable = |support: Pose2, landing: Pose2| {
                leg_reach::landing_reachable(model, height, pitch, swing, support, landing)
            };
            self.walker
                .adjust_step(measurement.cp, &mut reachable, &mut events);
        }
        self.walker.advance(self.dt_s, &mut events);
        let nominal = self.walker.nominal();
        let standing = self.walker.phase() == PhaseKind::Standing && !request.walk;
        // Standing and `--stabilizer none` (the bare MWPG) run none of the feedback and
        // feedforward on top of the method.
        let extensions_off = standing || self.stabilizer == Stabilizer::None;
        if extensions_off {
            self.swing_momentum.reset();
        } else {
            self.update_swing_momentum();
        }
        // The feedforward's COM offset is intended: the CP feedback sees the CP without it.
        let own = self.swing_momentum.cp_offset();
        let cp_measured = [measurement.cp[0] - own[0], measurement.cp[1] - own[1]];
        // ξ_t = ξ_ref(t + ΔT): the walker is now at t + ΔT.
        let cp_target = nominal.reference_cp;
        let tc = self.lipm.tc();
        let horizon = self.cp_horizon_s;
        let ahead = target_ahead(
            cp_target,
            nominal.reference_cp_rate,
            tc,
            horizon - self.dt_s,
        );
        let raw = desired_zmp(ahead, cp_measured, tc, horizon);
        let polygon = self.walker.support_polygon_within(self.clip_margin_m);
        let clipped = polygon.clip(raw);
        let by = ((clipped[0] - raw[0]).powi(2) + (clipped[1] - raw[1]).powi(2)).sqrt();
        let is_clipping = by > 1e-9;
        if is_clipping && !self.clipping {
            events.push(WalkEvent::ZmpClipped {
                t_s: self.walker.time_s(),
                by_m: by,
            });
        }
        self.clipping = is_clipping;
        let was_bounded = self.zmp_control.correction().bounded;
        let correction = if extensions_off {
            self.zmp_control.reset();
            self.zmp_control.correction()
        } else {
            let error = measurement
                .zmp
                .map_or([0.0; 2], |p| [clipped[0] - p[0], clipped[1] - p[1]]);
            self.zmp_control.update(error, self.dt_s)
        };
        if extensions_off {
            self.ankle.reset();
        } else {
            let single_support = self.walker.phase() == PhaseKind::SingleSupport;
            let footholds = self.walker.feet();
            let tracking = Side::BOTH.map(|side| {
                let foot = measurement.feet[side.index()]?;
                let measured = foot.cop;
                let rect = self.fsr_rect[side.index()];
                let desired = if !single_support {
                    self.ankle.guard_edges(measured, rect)
                } else if self.walker.swing() == Some(side.other()) {
                    let pose = footholds[side.index()];
                    self.ankle
                        .clip_desired(pose.inverse_transform_point(clipped), rect)
                } else {
                    return None;
                };
                Some(CopTracking {
                    desired,
                    measured,
                    load_n: foot.load_n,
                })
            });
            self.ankle.update(tracking, self.dt_s);
        }
        if correction.bounded && !was_bounded {
            events.push(WalkEvent::CorrectionBounded {
                t_s: self.walker.time_s(),
            });
        }
        let tick = self.output.tick + 1;
        self.output = self.compose_output(tick, Some(measurement), Some(raw), clipped, is_clipping);
        let previous = self.output.joints;
        self.solve_body(&mut events);
        if self.levelling.enabled && !standing && self.stabilizer == Stabilizer::Cp {
            self.level_swing_ankle(&previous, measurement.body.as_ref());
        } else {
            self.levelling_weight = [0.0; 2];
            self.levelling_offset = [0.0; 2];
        }
        self.output.events = events;
        &self.output
    }

    /// Fills everything but the body solution and the events.
    fn compose_output(
        &self,
        tick: u64,
        measurement: Option<&Measurement>,
        raw: Option<[f64; 2]>,
        clipped: [f64; 2],
        zmp_clipped: bool,
    ) -> TickOutput {
        let w = &self.walker;
        let nominal = w.nominal();
        let correction = self.zmp_control.correction();
        let momentum = self.swing_momentum.offset();
        let swing_foot = w.swing_foot();
        let footholds = w.feet();
        let feet = Side::BOTH.map(|s| {
            if w.swing() == Some(s) {
                (swing_foot.pose(), swing_foot.z.p)
            } else {
                (footholds[s.index()], 0.0)
            }
        });
        let frame_pose = w.frame_pose();
        let around_frame_foot = |r: &ZmpRegion| {
            r.corners(w.frame_foot())
                .map(|c| frame_pose.transform_point(c))
        };
        let region = around_frame_foot(&self.region);
        let robot_region = around_frame_foot(&self.robot_region);
        let mut reference_curve = [[0.0; 2]; REFERENCE_CURVE_SAMPLES];
        w.reference_curve(&mut reference_curve);
        let (lambda, outcome) = w.decision();
        let zc = self.com_height_m;
        TickOutput {
            tick,
            t_s: w.time_s(),
            phase: w.phase(),
            step: w.step(),
            swing: w.swing(),
            contacts: w.contacts(),
            phase_elapsed_s: w.phase_elapsed_s(),
            phase_remaining_s: w.phase_remaining_s(),
            footholds,
            feet,
            swing_target: w.swing_target(),
            commanded_target: w.commanded_target(),
            plan: w.plan(),
            lambda,
            outcome,
            desired: *w.desired(),
            applied: *w.applied(),
            nominal,
            cp_target: nominal.reference_cp,
            cp_measured: measurement.map_or(nominal.cp, |m| m.cp),
            desired_zmp_raw: raw.unwrap_or(nominal.zmp),
            desired_zmp: if raw.is_some() { clipped } else { nominal.zmp },
            zmp_clipped,
            zmp_measured: measurement.and_then(|m| m.zmp),
            correction,
            sole_tilt: self.ankle.tilt(),
            target_com: [
                nominal.com[0] + correction.offset[0] + momentum[0],
                nominal.com[1] + correction.offset[1] + momentum[1],
                zc,
            ],
            region,
            robot_region,
            support_polygon: w.support_polygon(),
            reference_curve,
            joints: self.output.joints,
            world_from_torso: self.output.world_from_torso,
            com_error: self.output.com_error,
            events: Events::default(),
        }
    }

    /// Swing ankle levelling ([`crate::model::LegGeometry::levelled_ankle_pitch`]): the swing
    /// leg's ankle pitch is re-solved for the hip and knee where they will be, assuming they lag
    /// their new goals as much as they lag the last ones (`previous`, what the servos were sent),
    /// and for the torso's measured attitude (roll and pitch), so that the sole's x axis keeps the
    /// slope the IK gave it. Each leg's correction fades in over `fade_time_s` from its lift-off
    /// and out over the same time from its landing (the hip and knee catch up, the ankle damping
    /// takes the foot over). A tick without a (valid) body measurement holds the last correction.
    fn level_swing_ankle(&mut self, previous: &Joints<f64>, body: Option<&BodyMeasurement>) {
        let step = self.dt_s / self.levelling.fade_time_s;
        let swing = self.walker.swing();
        for side in Side::BOTH {
            let w = &mut self.levelling_weight[side.index()];
            let towards = if swing == Some(side) { 1.0 } else { 0.0 };
            *w = (*w + (towards - *w).clamp(-step, step)).clamp(0.0, 1.0);
            let ids = JointId::leg(side);
            if *w == 0.0 {
                self.levelling_offset[side.index()] = 0.0;
                continue;
            }
            if let Some(body) = body {
                let commanded = self.output.joints.leg(side);
                let mut expected = commanded;
                for k in 0..4 {
                    expected[k] += body.joints[ids[k]] - previous[ids[k]];
                }
                let assumed = Rotation3::from_euler_angles(0.0, self.torso_pitch, 0.0);
                let measured =
                    Rotation3::from_euler_angles(body.torso_roll_rad, body.torso_pitch_rad, 0.0);
                let leg = self.body.model().leg(side);
                let levelled = leg.levelled_ankle_pitch(&commanded, &expected, &assumed, &measured);
                self.levelling_offset[side.index()] = levelled - commanded[4];
            }
            let (lower, upper) = self.body.model().joint_limits(ids[4]);
            let ankle = &mut self.output.joints[ids[4]];
            *ankle = (*ankle + *w * self.levelling_offset[side.index()]).clamp(lower, upper);
        }
    }

    /// Whole-body IK for the output's target COM and feet (method.md §3.11).
    fn solve_body(&mut self, events: &mut Events) {
        let out = &self.output;
        let foot = |s: Side| {
            let (pose, z) = out.feet[s.index()];
            let tilt = out.sole_tilt[s.index()];
            Isometry3::from_parts(
                Vector3::new(pose.x, pose.y, z).into(),
                UnitQuaternion::from_euler_angles(0.0, 0.0, pose.yaw)
                    * UnitQuaternion::from_euler_angles(tilt.roll, tilt.pitch, 0.0),
            )
        };
        let yaw = leg_reach::mean_angle(out.feet[0].0.yaw, out.feet[1].0.yaw);
        let torso_rotation = UnitQuaternion::from_euler_angles(0.0, self.torso_pitch, yaw);
        let target = BodyTarget {
            com_world: Vector3::from(out.target_com),
            torso_rotation,
            world_from_left_sole: foot(Side::Left),
            world_from_right_sole: foot(Side::Right),
            upper_body: self.upper_body,
        };
        let solution = self.body.solve(&target, &self.torso_guess);
        self.torso_guess = solution.world_from_torso.translation.vector;
        for side in Side::BOTH {
            let clamp = solution.leg_clamp[side.index()];
            let clamped = clamp.any();
            if clamped && !self.ik_clamped[side.index()] {
                events.push(WalkEvent::IkClamped {
                    t_s: self.walker.time_s(),
                    side,
                    out_of_reach: clamp.reach != Reach::Reachable,
                    joint: clamp.limited.iter().position(|&l| l).map(|j| j as u8),
                });
            }
            self.ik_clamped[side.index()] = clamped;
        }
        let out = &mut self.output;
        out.joints = solution.joints;
        out.world_from_torso = solution.world_from_torso;
        out.com_error = [
            -solution.com_error.x,
            -solution.com_error.y,
            -solution.com_error.z,
        ];
    }
}

impl TickOutput {
    fn placeholder(command: Command) -> Self {
        Self {
            tick: 0,
            t_s: 0.0,
            phase: PhaseKind::Standing,
            step: 0,
            swing: None,
            contacts: [true; 2],
            phase_elapsed_s: 0.0,
            phase_remaining_s: 0.0,
            footholds: [Pose2::default(); 2],
            feet: [(Pose2::default(), 0.0); 2],
            swing_target: None,
            commanded_target: None,
            plan: None,
            lambda: 1.0,
            outcome: Outcome::AsCommanded,
            desired: command,
            applied: command,
            nominal: Nominal::default(),
            cp_target: [0.0; 2],
            cp_measured: [0.0; 2],
            desired_zmp_raw: [0.0; 2],
            desired_zmp: [0.0; 2],
            zmp_clipped: false,
            zmp_measured: None,
            correction: Correction::default(),
            sole_tilt: [SoleTilt::default(); 2],
            target_com: [0.0; 3],
            region: [[0.0; 2]; 4],
            robot_region: [[0.0; 2]; 4],
            support_polygon: ConvexPolygon::hull(&[]),
            reference_curve: [[0.0; 2]; REFERENCE_CURVE_SAMPLES],
            joints: Joints::default(),
            world_from_torso: Isometry3::identity(),
            com_error: [0.0; 3],
            events: Events::default(),
        }
    }
}

/// The sole rectangle of `side` in its foot frame, from the model.
fn sole_rect(model: &RobotModel, side: Side) -> Option<Rect> {
    model.sole_footprint(side).map(|f| Rect {
        x_min: f.x_min,
        x_max: f.x_max,
        y_min: f.y_min,
        y_max: f.y_max,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sole_rectangles_come_from_the_foot_boxes() {
        let model = RobotModel::darwin_op().unwrap();
        let left = sole_rect(&model, Side::Left).unwrap();
        let right = sole_rect(&model, Side::Right).unwrap();
        // 105 mm long, 1 mm behind the ankle; 66 mm wide, 11 mm outboard (darwin-op.md §1.6).
        assert!((left.x_min + 0.0535).abs() < 1e-9 && (left.x_max - 0.0515).abs() < 1e-9);
        assert!((left.y_min + 0.022).abs() < 1e-9 && (left.y_max - 0.044).abs() < 1e-9);
        assert!((right.y_min + 0.044).abs() < 1e-9 && (right.y_max - 0.022).abs() < 1e-9);
    }
}
