//! The simulated DARwIn-OP (method.md §4): rapier3d multibodies (reduced coordinates) built from the
//! same URDF as the kinematics model, 20 MX-28-like position servos, box feet with four FSR balls
//! each, an IMU on the torso and 12-bit encoders. Nothing holds it up but its feet.
//!
//! Physics (see `../shared/reference/rerun-rapier.md` §5–§11 for the measurements behind these):
//! - the legs are one multibody with a floating torso root, `can_sleep(false)`; each arm and the
//!   head are small multibodies of their own, hung from the torso by an impulse joint at the
//!   shoulder pitch and head pan servos ([`insert_robot`]: a named simplification for speed);
//!   robot colliders touch only the ground;
//! - 2.5 ms physics steps with 3 solver iterations (substeps of 0.83 ms, 6 per 5 ms control
//!   period; [`SimParams::accurate`] and [`SimParams::fast`] are the other presets); friction is
//!   solved in the bias (position-correction) pass of each substep too: rapier leaves it out by
//!   default, and then a robot standing still creeps on its feet under the legs' steady internal
//!   force (26 mm and 0.16 rad of yaw in 5 s at this step, 5 mm and 0.05 rad at 1 ms; with it,
//!   none);
//! - servos ([`ServoKind`]): by default the MX-28 model of [`super::mx28`] running the gains of
//!   `[servo]` (the ones the robot backend writes): firmware PID on whole encoder ticks with
//!   backlash, the torque–speed line at the battery voltage, gearbox friction and rotor inertia,
//!   and goals that act one control period after the sensors they were computed from, as on the
//!   bus ([`SimParams::goal_delay_ticks`]). [`ServoKind::Ideal`] is the older ideal servo, for
//!   comparison: `MotorModel::ForceBased` PD of [`SimParams::legs`] / [`SimParams::upper_body`]
//!   clamped at 2.5 N·m, with the speed limit applied to the goal;
//! - sensors: [`super::sensor_model`] (FSR offset, scale and noise; IMU bias and noise), ideal
//!   with [`SimParams::ideal`];
//! - the robot may differ from the controller's model ([`ModelMismatch`]: torso COM offset, joint
//!   zero offsets; [`SimParams::mass_scale`]);
//! - FSR: balls of 4 mm radius at the sole corners protruding 1 mm below the foot box; each is its
//!   own contact pair with the ground (F_i = normal impulse / dt, averaged over the control
//!   period). Four contacts under one rigid foot are statically indeterminate: the solver's split
//!   of the load among them wanders (one ball at 0 N, its neighbour at 12 N, while the robot
//!   stands still), although their sum and centre of pressure are fixed by the foot's dynamics.
//!   The simulated sensors therefore report the bilinear split of each foot's total force at its
//!   centre of pressure onto the four sensor positions (a named simplification: it keeps Σ F and
//!   the CoP exact and the individual readings smooth), in mN with the sensor's range;
//! - contacts stiffened ×3 over rapier's defaults so the balls, not the foot box, carry the load.
//!
//! Ground truth (COM, torso pose, contact forces) is available beside the sensors for logging and
//! tests only ([`Simulator::truth`]).

use std::path::Path;

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use rapier3d::prelude::*;
use rapier3d_urdf::{UrdfLoaderOptions, UrdfRobot};
use serde::{Deserialize, Serialize};

use super::mx28::{LoopState, MotorSetting, Mx28Model, ServoConfig};
use super::sensor_model::{SensorErrors, SensorModel};
use super::{Backend, BackendError};
use crate::Side;
use crate::model::{DARWIN_OP_URDF, JointId, Joints, RobotModel};
use crate::sensors::{
    SensorFrame, accel_to_counts, angle_to_ticks, force_to_fsr, fsr_positions, gyro_to_counts,
};

/// Radius of an FSR ball, m.
const FSR_RADIUS_M: f64 = 0.004;
/// How far an FSR ball reaches below the sole plane, m.
const FSR_PROTRUSION_M: f64 = 0.001;
/// Speeds above this mean the simulation blew up, m/s.
const BLOW_UP_SPEED_MPS: f64 = 50.0;

/// Why the simulator cannot go on.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error("cannot load the robot description: {0}")]
    Urdf(String),
    #[error("the robot description has no joint {0:?} that the simulator can drive")]
    MissingJoint(&'static str),
    #[error("the robot description has no link {0:?}")]
    MissingLink(String),
    #[error("bad simulator parameter `{key}`: {reason}")]
    Parameter { key: &'static str, reason: String },
    #[error("physics blew up at t = {t_s:.3} s: {what}")]
    BlowUp { t_s: f64, what: String },
}

/// The MX-28-like servo model, physical units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ServoParams {
    /// Position stiffness, N·m/rad (the MX-28 model gives P its stiffness: [`Mx28Model::stiffness`]).
    pub stiffness: f64,
    /// Damping, N·m·s/rad.
    pub damping: f64,
    /// Torque limit, N·m (MX-28 stall torque at 12 V).
    pub max_torque: f64,
    /// Speed limit of the goal the servo tracks, rad/s (MX-28 no-load speed 55 rpm).
    pub max_speed: f64,
}

/// Which servo model the simulator runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ServoKind {
    /// The MX-28 model ([`super::mx28::Mx28Model`]) with the `[servo]` gains.
    Mx28,
    /// Ideal PD servos ([`SimParams::legs`], [`SimParams::upper_body`]).
    Ideal,
}

/// How the simulated robot differs from the controller's model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelMismatch {
    /// Added to the torso's centre of mass, torso frame (x forward, y left, z up), m.
    pub torso_com_offset_m: [f64; 3],
    /// Each joint's zero is off by a normal draw of this standard deviation, rad (the encoder
    /// reads it, the servo holds the goal in its own reading).
    pub joint_offset_rad: f64,
}

impl Default for ModelMismatch {
    /// None.
    fn default() -> ModelMismatch {
        ModelMismatch {
            torso_com_offset_m: [0.0; 3],
            joint_offset_rad: 0.0,
        }
    }
}

/// Simulator parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimParams {
    /// Physics step, s (must divide the control period).
    pub physics_dt: f64,
    /// Solver iterations per step (each is a substep in rapier 0.36).
    pub solver_iterations: usize,
    /// The servo model.
    pub servos: ServoKind,
    /// The MX-28 ([`ServoKind::Mx28`]).
    pub mx28: Mx28Model,
    /// Ideal leg servos ([`ServoKind::Ideal`]).
    pub legs: ServoParams,
    /// Ideal arm and head servos ([`ServoKind::Ideal`]).
    pub upper_body: ServoParams,
    /// How far the sensors are from the truth.
    pub sensors: SensorModel,
    /// Control periods between the sensors a goal was computed from and the goal acting, beyond
    /// the one the control loop itself takes (1: the bus, where a tick's goals go out with the
    /// next tick's SYNC_WRITE; behind the bus emulator the bus makes it, [`Simulator::step_period`]
    /// adds none).
    pub goal_delay_ticks: u32,
    /// How the robot differs from the model.
    pub mismatch: ModelMismatch,
    /// Seed of the sensor errors and the joint offsets.
    pub seed: u64,
    /// Friction coefficient of feet and ground.
    pub friction: f64,
    /// Contact natural frequencies relative to rapier's defaults.
    pub contact_stiffening: f64,
    /// Every link's mass is multiplied by this (robustness studies).
    pub mass_scale: f64,
}

impl Default for SimParams {
    /// The realistic model: MX-28 servos, imperfect sensors, the bus's goal delay; no mismatch.
    fn default() -> Self {
        let servo = ServoParams {
            stiffness: 30.0,
            damping: 0.5,
            max_torque: 2.5,
            max_speed: 5.76,
        };
        Self {
            physics_dt: 0.0025,
            solver_iterations: 3,
            servos: ServoKind::Mx28,
            mx28: Mx28Model::default(),
            legs: servo,
            upper_body: ServoParams {
                stiffness: 10.0,
                ..servo
            },
            sensors: SensorModel::default(),
            goal_delay_ticks: 1,
            mismatch: ModelMismatch::default(),
            seed: 1,
            friction: 0.9,
            contact_stiffening: 3.0,
            mass_scale: 1.0,
        }
    }
}

impl SimParams {
    /// The ideal model (`--sim-model ideal`) on the same physics steps: ideal PD servos, exact
    /// sensors, goals acting at once: the simulator as it was before the MX-28 model, for
    /// comparison.
    #[must_use]
    pub fn ideal(self) -> Self {
        Self {
            servos: ServoKind::Ideal,
            sensors: SensorModel::ideal(),
            goal_delay_ticks: 0,
            ..self
        }
    }

    /// The accurate physics preset (`--physics accurate`): five 1 ms steps per control period
    /// with 2 solver iterations (10 substeps of 0.5 ms) instead of the default's two 2.5 ms steps
    /// with 3 (6 substeps of 0.83 ms). About half as fast; it tracks much the same
    /// (docs/simulator.md: the default is where the figures stop improving with finer steps).
    #[must_use]
    pub fn accurate() -> Self {
        Self {
            physics_dt: 0.001,
            solver_iterations: 2,
            ..Self::default()
        }
    }

    /// The fast physics preset (`--physics fast`): one 5 ms step per control period with 3
    /// solver iterations (3 substeps, one collision detection per control period). About 1.8×
    /// the default's speed, with worse tracking on long steps (docs/simulator.md).
    #[must_use]
    pub fn fast() -> Self {
        Self {
            physics_dt: 0.005,
            solver_iterations: 3,
            ..Self::default()
        }
    }

    /// Checks every value; the error names the key.
    pub fn validate(&self, control_dt: f64) -> Result<(), SimError> {
        let bad = |key, reason: &str| {
            Err(SimError::Parameter {
                key,
                reason: reason.into(),
            })
        };
        if !(self.physics_dt > 0.0 && self.physics_dt <= 0.01) {
            return bad("physics_dt", "must be in (0, 0.01] s");
        }
        let steps = control_dt / self.physics_dt;
        if !(steps.is_finite() && steps >= 0.5 && (steps - steps.round()).abs() <= 1e-6) {
            return bad(
                "physics_dt",
                "must divide the control period (a whole number of physics steps per period)",
            );
        }
        if !(1..=16).contains(&self.solver_iterations) {
            return bad("solver_iterations", "must be 1..=16");
        }
        if let Err((key, reason)) = self.mx28.validate().and(self.sensors.validate()) {
            return Err(SimError::Parameter { key, reason });
        }
        if self.goal_delay_ticks > 10 {
            return bad("goal_delay_ticks", "must be at most 10");
        }
        let m = self.mismatch;
        if !m
            .torso_com_offset_m
            .iter()
            .all(|v| v.is_finite() && v.abs() <= 0.1)
        {
            return bad(
                "torso_com_offset",
                "must be finite and within ±0.1 m per axis",
            );
        }
        if !(m.joint_offset_rad.is_finite() && (0.0..=0.2).contains(&m.joint_offset_rad)) {
            return bad("joint_offset", "must be between 0 and 0.2 rad");
        }
        for (key, s) in [("legs", self.legs), ("upper_body", self.upper_body)] {
            let ok = [s.stiffness, s.damping, s.max_torque, s.max_speed]
                .iter()
                .all(|v| v.is_finite() && *v >= 0.0);
            if !ok || s.max_torque == 0.0 || s.max_speed == 0.0 {
                return bad(
                    key,
                    "servo values must be finite, ≥ 0, with max_torque and max_speed > 0",
                );
            }
        }
        if !(self.friction.is_finite() && self.friction > 0.0) {
            return bad("friction", "must be > 0");
        }
        if !(self.contact_stiffening.is_finite() && self.contact_stiffening > 0.0) {
            return bad("contact_stiffening", "must be > 0");
        }
        if !(self.mass_scale.is_finite() && self.mass_scale > 0.1 && self.mass_scale < 10.0) {
            return bad("mass_scale", "must be in (0.1, 10)");
        }
        Ok(())
    }
}

/// What really happened (simulator only): for logging and tests, never for control.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GroundTruth {
    /// Simulated time, s.
    pub t_s: f64,
    /// Whole-body COM, world, m.
    pub com: [f64; 3],
    /// Torso pose, world.
    pub world_from_torso: Isometry3<f64>,
    /// Vertical force on each FSR ball, `[left, right] × 4`, N (period average).
    pub fsr_force_n: [[f64; 4]; 2],
    /// What exact FSRs would read, N: each foot's total at its centre of pressure split
    /// bilinearly onto the four sensors (see the module doc), before any sensor error.
    pub fsr_exact_n: [[f64; 4]; 2],
    /// Height of each FSR ball's lowest point above the ground plane (z = 0), `[left, right] ×
    /// 4`, m; negative while it sinks into the contact. A support sole tips when its corners rise
    /// off the ground (`metrics::SOLE_LIFTED_M`), whatever its FSRs read.
    pub fsr_ball_height_m: [[f64; 4]; 2],
    /// Vertical ground force on robot colliders other than the FSR balls (foot boxes, shins,
    /// hands…), period average, N: what the sensors do not see.
    pub unsensed_force_n: f64,
    /// The ZMP of the ball forces (centre of pressure on flat ground), world, m.
    pub zmp: Option<[f64; 2]>,
    /// Joint angles, rad.
    pub joints: Joints<f64>,
    /// World pose of each sole frame.
    pub soles: [Isometry3<f64>; 2],
}

impl GroundTruth {
    /// How high each sole's highest corner (its highest FSR ball's lowest point) is above the
    /// ground, `[left, right]`, m.
    #[must_use]
    pub fn sole_lift_m(&self) -> [f64; 2] {
        self.fsr_ball_height_m
            .map(|balls| balls.into_iter().fold(f64::NEG_INFINITY, f64::max))
    }
}

/// Where a servo's joint lives in the physics world: in a multibody, or an impulse joint (the
/// shoulder pitch and head pan servos; see [`insert_robot`]).
#[derive(Debug, Clone, Copy)]
enum ServoJoint {
    Multibody(MultibodyJointHandle),
    Impulse(ImpulseJointHandle),
}

/// The simulated robot.
pub struct Simulator {
    world: PhysicsWorld,
    params: SimParams,
    joints: Joints<ServoJoint>,
    /// Rigid bodies with their model link index, for truth and viewers.
    bodies: Vec<(usize, RigidBodyHandle)>,
    torso: RigidBodyHandle,
    ankle: [RigidBodyHandle; 2],
    ground: ColliderHandle,
    fsr: [[ColliderHandle; 4]; 2],
    /// FSR ball centres in the ankle-roll link frame, m.
    fsr_local: [[[f64; 3]; 4]; 2],
    /// The goal each servo tracks now (speed-limited), rad.
    goals: Joints<f64>,
    fsr_impulse: [[f64; 4]; 2],
    unsensed_impulse: f64,
    period_s: f64,
    torso_velocity: Vector3<f64>,
    specific_force: Vector3<f64>,
    t_s: f64,
    sole_from_ankle_z: f64,
    /// A push to apply at the next physics step, N·s.
    pending_push: [f64; 2],
    /// Servo torques averaged over the last control period, N·m.
    servo_torque: Joints<f64>,
    /// The gains the MX-28 servos run, and the battery voltage.
    servo: ServoConfig,
    /// Each MX-28's firmware state.
    loops: Joints<LoopState>,
    /// Each servo's motor setting in the physics step just taken (in true joint angles).
    settings: Joints<MotorSetting>,
    /// Each joint's zero offset: the encoder reads the true angle plus this, rad.
    joint_offset: Joints<f64>,
    sensor_errors: SensorErrors,
    /// What the sensors read at the end of the last period.
    frame: SensorFrame,
    /// Goals waiting for their period ([`SimParams::goal_delay_ticks`]).
    delayed: std::collections::VecDeque<Joints<f64>>,
}

fn to_na(v: Vector) -> Vector3<f64> {
    Vector3::new(f64::from(v.x), f64::from(v.y), f64::from(v.z))
}

fn pose_to_na(p: &Pose) -> Isometry3<f64> {
    let t = p.translation;
    let q = p.rotation;
    Isometry3::from_parts(
        Translation3::new(f64::from(t.x), f64::from(t.y), f64::from(t.z)),
        UnitQuaternion::from_quaternion(Quaternion::new(
            f64::from(q.w),
            f64::from(q.x),
            f64::from(q.y),
            f64::from(q.z),
        )),
    )
}

impl Simulator {
    /// The robot standing straight-legged (all joints at 0) with its soles on the ground around the
    /// world origin, arms and head at 0, ready to be ramped to a posture with
    /// [`Simulator::ramp_to`].
    ///
    /// The MX-28 servos run `servo`'s gains at its battery voltage (the ideal ones ignore it).
    pub fn new(
        model: &RobotModel,
        params: SimParams,
        servo: ServoConfig,
        control_dt: f64,
    ) -> Result<Self, SimError> {
        params.validate(control_dt)?;
        servo
            .validate()
            .map_err(|(key, reason)| SimError::Parameter { key, reason })?;
        let options = UrdfLoaderOptions {
            collider_blueprint: ColliderBuilder::default()
                .density(0.0)
                .friction(params.friction as f32),
            rigid_body_blueprint: RigidBodyBuilder::dynamic().can_sleep(false),
            ..Default::default()
        };
        let mut raw =
            urdf_rs::read_from_string(DARWIN_OP_URDF).map_err(|e| SimError::Urdf(e.to_string()))?;
        let k = params.mass_scale;
        for link in &mut raw.links {
            if link.name == "body_link" {
                let xyz = &mut link.inertial.origin.xyz;
                for (v, d) in xyz.0.iter_mut().zip(params.mismatch.torso_com_offset_m) {
                    *v += d;
                }
            }
            let i = &mut link.inertial;
            i.mass.value *= k;
            for v in [
                &mut i.inertia.ixx,
                &mut i.inertia.ixy,
                &mut i.inertia.ixz,
                &mut i.inertia.iyy,
                &mut i.inertia.iyz,
                &mut i.inertia.izz,
            ] {
                *v *= k;
            }
        }
        let mut robot = UrdfRobot::from_robot(&raw, options, Path::new("."));
        // Straight legs: the soles are 0.3417 m below the torso origin; stand them on the ground
        // with the FSR balls touching.
        let zero = RobotModel::darwin_op().map_err(|e| SimError::Urdf(e.to_string()))?;
        let mut poses = zero.link_poses();
        zero.forward_kinematics(&Isometry3::identity(), &Joints::default(), &mut poses);
        // …and put the midpoint of the soles on the world origin, where the controller's plan
        // has it, so that simulated and planned frames start as one.
        let sole = zero.sole_pose(Side::Left, &poses).translation.vector;
        let lift = Vector::new(-sole.x as f32, 0.0, (FSR_PROTRUSION_M - sole.z) as f32);
        robot.append_transform(&Pose::from_translation(lift));
        let link_names: Vec<String> = robot
            .links
            .iter()
            .map(|l| raw.links[l.urdf_link_index].name.clone())
            .collect();
        let joint_names: Vec<String> = robot
            .joints
            .iter()
            .map(|j| raw.joints[j.source_urdf_joint_index()].name.clone())
            .collect();
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::new(0.0, 0.0, -crate::walking::lipm::GRAVITY as f32);
        let ip = &mut world.integration_parameters;
        ip.dt = params.physics_dt as f32;
        ip.num_solver_iterations = params.solver_iterations;
        // Static friction that holds (see the module doc): no creep of a standing robot.
        ip.friction_in_bias_pass = true;
        let k = params.contact_stiffening as f32;
        ip.contact_softness.natural_frequency *= k;
        ip.static_contact_softness.natural_frequency *= k;
        // The upper-body servos on the torso (shoulder pitch, head pan) hang the arms and the
        // head from it by impulse joints (see `insert_robot`).
        let torso_link = link_names.iter().position(|n| n == "body_link");
        let impulse: Vec<bool> = joint_names
            .iter()
            .zip(&robot.joints)
            .map(|(n, j)| {
                let upper = JointId::from_urdf_name(n).is_some_and(|id| !id.is_leg());
                upper && Some(j.link1) == torso_link
            })
            .collect();
        let (links, handles) = insert_robot(robot, &mut world, &impulse, &joint_names)?;
        let body_of = |name: &str| {
            link_names
                .iter()
                .position(|n| n == name)
                .map(|i| links[i])
                .ok_or_else(|| SimError::MissingLink(name.to_owned()))
        };
        let torso = body_of("body_link")?;
        world.bodies[torso].set_body_type(RigidBodyType::Dynamic, true);
        let mut joints = Joints([ServoJoint::Multibody(MultibodyJointHandle::invalid()); 20]);
        for id in JointId::ALL {
            let i = joint_names
                .iter()
                .position(|n| n == id.urdf_name())
                .ok_or(SimError::MissingJoint(id.urdf_name()))?;
            joints[id] = handles[i];
        }
        let bodies = link_names
            .iter()
            .zip(&links)
            .filter_map(|(name, h)| model.link_index(name).map(|i| (i, *h)))
            .collect();
        let mut ankle = [torso; 2];
        for (side, id) in [
            (Side::Left, JointId::LAnkleRoll),
            (Side::Right, JointId::RAnkleRoll),
        ] {
            ankle[side.index()] = body_of(&model.links()[model.joint_link(id)].name)?;
        }
        let ground_body = world.insert_body(RigidBodyBuilder::fixed());
        let ground = world.insert_collider(
            ColliderBuilder::cuboid(20.0, 20.0, 0.5)
                .collision_groups(GROUND_GROUPS)
                .translation(Vector::new(0.0, 0.0, -0.5))
                .friction(params.friction as f32),
            Some(ground_body),
        );
        // FSR balls: in the ankle-roll link frame the sole is `sole_from_ankle_z` below the origin.
        let sole_link = &model.links()[model.sole_link(Side::Left)];
        let sole_from_ankle_z = sole_link.parent_from_joint.translation.vector.z;
        let mut fsr = [[ground; 4]; 2];
        let mut fsr_local = [[[0.0; 3]; 4]; 2];
        for side in Side::BOTH {
            let positions = fsr_positions(model, side).ok_or_else(|| {
                SimError::MissingLink(format!("{side} sole (no foot collision box)"))
            })?;
            for (k, p) in positions.iter().enumerate() {
                let centre = [
                    p[0],
                    p[1],
                    sole_from_ankle_z + FSR_RADIUS_M - FSR_PROTRUSION_M,
                ];
                fsr_local[side.index()][k] = centre;
                fsr[side.index()][k] = world.insert_collider(
                    ColliderBuilder::ball(FSR_RADIUS_M as f32)
                        .collision_groups(ROBOT_GROUPS)
                        .translation(Vector::new(
                            centre[0] as f32,
                            centre[1] as f32,
                            centre[2] as f32,
                        ))
                        .density(0.0)
                        .friction(params.friction as f32),
                    Some(ankle[side.index()]),
                );
            }
        }
        let mut sim = Self {
            world,
            params,
            joints,
            bodies,
            torso,
            ankle,
            ground,
            fsr,
            fsr_local,
            goals: Joints::default(),
            fsr_impulse: [[0.0; 4]; 2],
            unsensed_impulse: 0.0,
            period_s: control_dt,
            torso_velocity: Vector3::zeros(),
            specific_force: Vector3::new(0.0, 0.0, crate::walking::lipm::GRAVITY),
            t_s: 0.0,
            sole_from_ankle_z,
            pending_push: [0.0; 2],
            servo_torque: Joints::default(),
            servo,
            loops: Joints::default(),
            settings: Joints::from_fn(|_| MotorSetting {
                target_rad: 0.0,
                stiffness: 0.0,
                damping: 0.0,
                max_torque: 0.0,
            }),
            joint_offset: Joints::default(),
            sensor_errors: SensorErrors::new(params.sensors, params.seed),
            frame: SensorFrame::default(),
            delayed: std::collections::VecDeque::new(),
        };
        let mut rng = crate::rng::XorShift64::new(params.seed ^ 0x00FF_5E75);
        sim.joint_offset = Joints::from_fn(|_| rng.gaussian(params.mismatch.joint_offset_rad));
        sim.set_joint_dynamics();
        for id in JointId::ALL {
            let setting = sim.motor_setting(id, sim.goals[id]);
            sim.apply_motor(id, setting);
        }
        sim.frame = sim.read_sensors();
        Ok(sim)
    }

    fn servo_of(&self, id: JointId) -> ServoParams {
        if id.is_leg() {
            self.params.legs
        } else {
            self.params.upper_body
        }
    }

    /// The joints' own dynamics: for the MX-28, the back-EMF damping, the gearbox friction and
    /// the rotor inertia on every multibody joint's degree of freedom, and no damping on the
    /// floating torso's rotation (rapier's default 0.1 N·m·s/rad would brake the whole robot's
    /// rotation; its translation keeps rapier's default). Runs once, at build.
    /// The ideal servos keep rapier's defaults.
    fn set_joint_dynamics(&mut self) {
        if self.params.servos != ServoKind::Mx28 {
            return;
        }
        let m = self.params.mx28;
        for id in JointId::ALL {
            let ServoJoint::Multibody(h) = self.joints[id] else {
                continue;
            };
            if let Some((mb, link)) = self.world.multibody_joints.get_mut(h) {
                let Some(dof) = mb.link(link).map(|l| l.assembly_id()) else {
                    continue;
                };
                mb.damping_mut()[dof] = m.back_emf_damping() as f32;
                mb.frictions_mut()[dof] = m.friction_nm as f32;
                mb.armature_mut()[dof] = m.armature_kg_m2 as f32;
                // The root of this multibody: a free joint whose 3 angular dofs follow its 3
                // linear ones.
                let root_ndofs = mb.link(0).map_or(0, |l| l.joint().ndofs());
                if root_ndofs == 6 {
                    for i in 3..6 {
                        mb.damping_mut()[i] = 0.0;
                    }
                }
            }
        }
    }

    /// The motor setting of `id` for the next physics step with goal `goal` (rad, the servo's
    /// own reading), in true joint angles.
    fn motor_setting(&mut self, id: JointId, goal: f64) -> MotorSetting {
        let offset = self.joint_offset[id];
        let mut setting = match self.params.servos {
            ServoKind::Ideal => {
                let s = self.servo_of(id);
                MotorSetting {
                    target_rad: goal,
                    stiffness: s.stiffness,
                    damping: s.damping,
                    max_torque: s.max_torque,
                }
            }
            ServoKind::Mx28 => {
                let present = self.joint_angle(id) + offset;
                let mut set = self.params.mx28.drive(
                    self.servo.gains(id),
                    self.servo.battery_voltage,
                    angle_to_ticks(goal),
                    present,
                    &mut self.loops[id],
                    self.params.physics_dt,
                );
                // The impulse joints have no per-joint damping: the back-EMF rides on the motor.
                if matches!(self.joints[id], ServoJoint::Impulse(_)) {
                    set.damping += self.params.mx28.back_emf_damping();
                }
                set
            }
        };
        setting.target_rad -= offset;
        setting
    }

    /// The torque `id`'s servo applies now with its last setting, N·m.
    fn motor_torque(&self, id: JointId) -> f64 {
        let set = &self.settings[id];
        let (q, qd) = (self.joint_angle(id), self.joint_velocity(id));
        match (self.params.servos, self.joints[id]) {
            (ServoKind::Mx28, ServoJoint::Multibody(_)) => {
                self.params.mx28.motor_torque(set, q, qd)
            }
            _ => (set.stiffness * (set.target_rad - q) - set.damping * qd)
                .clamp(-set.max_torque, set.max_torque),
        }
    }

    fn apply_motor(&mut self, id: JointId, setting: MotorSetting) {
        self.settings[id] = setting;
        let data = match self.joints[id] {
            ServoJoint::Multibody(h) => self
                .world
                .multibody_joints
                .get_mut(h)
                .and_then(|(mb, link)| mb.link_mut(link))
                .map(|link| &mut link.joint.data),
            ServoJoint::Impulse(h) => self
                .world
                .impulse_joints
                .get_mut(h, false)
                .map(|j| &mut j.data),
        };
        if let Some(data) = data {
            data.set_motor_model(JointAxis::AngX, MotorModel::ForceBased);
            data.set_motor_position(
                JointAxis::AngX,
                setting.target_rad as f32,
                setting.stiffness as f32,
                setting.damping as f32,
            );
            data.set_motor_max_force(JointAxis::AngX, setting.max_torque as f32);
        }
    }

    /// Present joint angle, rad.
    fn joint_angle(&self, id: JointId) -> f64 {
        match self.joints[id] {
            ServoJoint::Multibody(h) => self
                .world
                .multibody_joints
                .get(h)
                .and_then(|(mb, link)| mb.link(link))
                .map_or(0.0, |l| f64::from(l.joint().coords()[3])),
            // The rotation of the child's joint frame in the parent's, about the joint's x axis
            // (its only free one).
            ServoJoint::Impulse(h) => self.world.impulse_joints.get(h).map_or(0.0, |j| {
                let frame = |body: RigidBodyHandle, local: &Pose| {
                    self.world.bodies[body].position().rotation * local.rotation
                };
                let r = frame(j.body1(), &j.data.local_frame1).inverse()
                    * frame(j.body2(), &j.data.local_frame2);
                // q and −q are the same rotation: take w ≥ 0 so the angle is in (−π, π].
                let sign = if r.w < 0.0 { -1.0 } else { 1.0 };
                2.0 * f64::from(sign * r.x).atan2(f64::from(sign * r.w))
            }),
        }
    }

    /// Present joint velocity, rad/s.
    fn joint_velocity(&self, id: JointId) -> f64 {
        match self.joints[id] {
            ServoJoint::Multibody(h) => self
                .world
                .multibody_joints
                .get(h)
                .and_then(|(mb, link)| mb.link(link).map(|l| mb.joint_velocity(l)))
                .map_or(0.0, |v| v.get(0).copied().map_or(0.0, f64::from)),
            // The child's angular velocity relative to the parent, about the joint's x axis.
            ServoJoint::Impulse(h) => self.world.impulse_joints.get(h).map_or(0.0, |j| {
                let b1 = &self.world.bodies[j.body1()];
                let b2 = &self.world.bodies[j.body2()];
                let axis = b1.position().rotation * j.data.local_frame1.rotation * Vector::X;
                f64::from((b2.angvel() - b1.angvel()).dot(axis))
            }),
        }
    }

    /// Every joint's velocity now, rad/s.
    #[must_use]
    pub fn joint_velocities(&self) -> Joints<f64> {
        Joints::from_fn(|id| self.joint_velocity(id))
    }

    /// The torque each servo applied to its joint, averaged over the last control period, N·m
    /// (positive along the joint axis): what the MX-28's Present Load reports.
    #[must_use]
    pub fn servo_torques(&self) -> Joints<f64> {
        self.servo_torque
    }

    /// The control period each [`Simulator::step_period`] simulates, s.
    #[must_use]
    pub fn period_s(&self) -> f64 {
        self.period_s
    }

    /// Simulated time, s.
    #[must_use]
    pub fn time_s(&self) -> f64 {
        self.t_s
    }

    /// Moves every servo goal from where it is to `targets` over `duration_s` (cosine ramp), then
    /// holds for `hold_s`: how a robot gets from power-on to its start posture.
    pub fn ramp_to(
        &mut self,
        targets: &Joints<f64>,
        duration_s: f64,
        hold_s: f64,
    ) -> Result<(), SimError> {
        let start = self.goals;
        let timing = (duration_s, hold_s, self.period_s);
        super::ramp(&start, targets, timing, |q| self.step_period(q))
    }

    /// One control period of physics with these joint targets.
    pub fn step_period(&mut self, targets: &Joints<f64>) -> Result<(), SimError> {
        let steps = (self.period_s / self.params.physics_dt).round().max(1.0) as usize;
        let dt = self.params.physics_dt;
        self.fsr_impulse = [[0.0; 4]; 2];
        self.unsensed_impulse = 0.0;
        let v_before = self.torso_linvel();
        let mut torque_sum = Joints::<f64>::default();
        for _ in 0..steps {
            for id in JointId::ALL {
                let target = if targets[id].is_finite() {
                    targets[id]
                } else {
                    self.goals[id]
                };
                self.goals[id] = match self.params.servos {
                    // The MX-28 runs at Moving Speed 0 (no limit, as the robot backend sets it):
                    // its torque–speed line is the limit.
                    ServoKind::Mx28 => target,
                    ServoKind::Ideal => {
                        let max_step = self.servo_of(id).max_speed * dt;
                        self.goals[id] + (target - self.goals[id]).clamp(-max_step, max_step)
                    }
                };
                let setting = self.motor_setting(id, self.goals[id]);
                self.apply_motor(id, setting);
            }
            let push = std::mem::take(&mut self.pending_push);
            if !push.iter().all(|v| v.is_finite()) {
                // Rapier would panic on it (or the state turn to NaN): refuse it by name.
                return Err(SimError::Parameter {
                    key: "push",
                    reason: format!("the impulse {push:?} N·s is not finite"),
                });
            }
            let pushing = push != [0.0; 2];
            if pushing {
                let f = Vector::new((push[0] / dt) as f32, (push[1] / dt) as f32, 0.0);
                self.world.bodies[self.torso].add_force(f, true);
            }
            self.world.step();
            for id in JointId::ALL {
                torque_sum[id] += self.motor_torque(id);
            }
            if pushing {
                self.world.bodies[self.torso].reset_forces(true);
            }
            self.t_s += dt;
            self.accumulate_fsr();
        }
        let v_after = self.torso_linvel();
        self.servo_torque = torque_sum.map(|t| t / steps as f64);
        self.check_sane()?;
        let accel = (v_after - v_before) / self.period_s;
        let rot = self.torso_pose().rotation;
        let g = Vector3::new(0.0, 0.0, crate::walking::lipm::GRAVITY);
        self.specific_force = rot.inverse() * (accel + g);
        self.torso_velocity = v_after;
        self.frame = self.read_sensors();
        Ok(())
    }

    fn accumulate_fsr(&mut self) {
        for pair in self.world.narrow_phase.contact_pairs() {
            let other = if pair.collider1 == self.ground {
                pair.collider2
            } else if pair.collider2 == self.ground {
                pair.collider1
            } else {
                continue;
            };
            if self.fsr.iter().flatten().any(|&b| b == other) {
                continue;
            }
            let z = f64::from(pair.total_impulse().z);
            self.unsensed_impulse += if pair.collider1 == other { -z } else { z };
        }
        for side in Side::BOTH {
            for k in 0..4 {
                let ball = self.fsr[side.index()][k];
                if let Some(pair) = self.world.narrow_phase.contact_pair(self.ground, ball) {
                    let z = f64::from(pair.total_impulse().z);
                    let on_ball = if pair.collider1 == ball { -z } else { z };
                    self.fsr_impulse[side.index()][k] += on_ball.max(0.0);
                }
            }
        }
    }

    fn torso_linvel(&self) -> Vector3<f64> {
        to_na(self.world.bodies[self.torso].linvel())
    }

    fn torso_pose(&self) -> Isometry3<f64> {
        pose_to_na(self.world.bodies[self.torso].position())
    }

    fn check_sane(&self) -> Result<(), SimError> {
        for (_, h) in &self.bodies {
            let b = &self.world.bodies[*h];
            let p = to_na(b.position().translation);
            let v = to_na(b.linvel());
            if !p.iter().all(|x| x.is_finite()) || !v.iter().all(|x| x.is_finite()) {
                return Err(SimError::BlowUp {
                    t_s: self.t_s,
                    what: "a body's position or velocity is not finite".into(),
                });
            }
            if v.norm() > BLOW_UP_SPEED_MPS {
                return Err(SimError::BlowUp {
                    t_s: self.t_s,
                    what: format!("a body moves at {:.0} m/s", v.norm()),
                });
            }
        }
        Ok(())
    }

    /// An impulse on the torso, N·s (world x, y): a push. It acts as a force of impulse/dt during
    /// the first physics step of the next period (a velocity change written straight into a
    /// multibody link would be overwritten by the multibody's own state).
    pub fn push(&mut self, impulse: [f64; 2]) {
        self.pending_push[0] += impulse[0];
        self.pending_push[1] += impulse[1];
    }

    /// The sensors in raw units, as read at the end of the last period.
    #[must_use]
    pub fn sensors(&self) -> SensorFrame {
        self.frame
    }

    /// Reads the sensors now, through their errors.
    fn read_sensors(&mut self) -> SensorFrame {
        let period = self.period_s;
        let mut fsr = [[0u16; 4]; 2];
        for (s, row) in fsr.iter_mut().enumerate() {
            let forces = self.fsr_impulse[s].map(|i| i / period);
            let split = bilinear_split(&self.fsr_local[s], &forces);
            for (k, (r, f)) in row.iter_mut().zip(split).enumerate() {
                *r = force_to_fsr(self.sensor_errors.fsr(s, k, f));
            }
        }
        let b = &self.world.bodies[self.torso];
        let rot = self.torso_pose().rotation;
        let rate = rot.inverse() * to_na(b.angvel());
        let gyro = self.sensor_errors.gyro([rate.x, rate.y, rate.z]);
        let f = self.specific_force;
        let accel = self.sensor_errors.accel([f.x, f.y, f.z]);
        SensorFrame {
            encoders: Joints::from_fn(|id| {
                angle_to_ticks(self.joint_angle(id) + self.joint_offset[id])
            }),
            fsr,
            gyro: gyro_to_counts(Vector3::from(gyro)),
            accel: accel_to_counts(Vector3::from(accel)),
        }
    }

    /// What really happened (for logging and tests only).
    #[must_use]
    pub fn truth(&self) -> GroundTruth {
        let mut mass = 0.0;
        let mut com = Vector3::zeros();
        for (_, h) in &self.bodies {
            let b = &self.world.bodies[*h];
            let m = f64::from(b.mass());
            mass += m;
            com += to_na(b.center_of_mass()) * m;
        }
        let com = if mass > 0.0 { com / mass } else { com };
        let fsr_force_n = self.fsr_impulse.map(|row| row.map(|i| i / self.period_s));
        let mut total = 0.0;
        let mut moment = [0.0; 2];
        let mut soles = [Isometry3::identity(); 2];
        let mut fsr_ball_height_m = [[0.0; 4]; 2];
        for side in Side::BOTH {
            let ankle = pose_to_na(self.world.bodies[self.ankle[side.index()]].position());
            soles[side.index()] = ankle * Isometry3::translation(0.0, 0.0, self.sole_from_ankle_z);
            let row = fsr_force_n[side.index()].iter();
            for (k, (c, f)) in self.fsr_local[side.index()].iter().zip(row).enumerate() {
                let p = ankle * nalgebra::Point3::new(c[0], c[1], c[2]);
                total += f;
                moment[0] += f * p.x;
                moment[1] += f * p.y;
                // A ball's lowest point is its centre less the radius, however the foot turns.
                fsr_ball_height_m[side.index()][k] = p.z - FSR_RADIUS_M;
            }
        }
        let fsr_exact_n = [0, 1].map(|s| bilinear_split(&self.fsr_local[s], &fsr_force_n[s]));
        GroundTruth {
            t_s: self.t_s,
            fsr_exact_n,
            com: [com.x, com.y, com.z],
            world_from_torso: self.torso_pose(),
            fsr_force_n,
            unsensed_force_n: self.unsensed_impulse / self.period_s,
            fsr_ball_height_m,
            zmp: (total > 1.0).then(|| [moment[0] / total, moment[1] / total]),
            joints: Joints::from_fn(|id| self.joint_angle(id)),
            soles,
        }
    }

    /// Total mass of the simulated bodies, kg (rapier computes it on the first physics step).
    #[must_use]
    pub fn mass(&self) -> f64 {
        self.bodies
            .iter()
            .map(|(_, h)| f64::from(self.world.bodies[*h].mass()))
            .sum()
    }

    /// World poses of every simulated link, with its index in the model (for viewers).
    pub fn link_poses(&self) -> impl Iterator<Item = (usize, Isometry3<f64>)> + '_ {
        self.bodies
            .iter()
            .map(|(i, h)| (*i, pose_to_na(self.world.bodies[*h].position())))
    }
}

/// Robot colliders touch the ground only: no self-contacts, within a multibody or across the
/// impulse joints (so the multibodies' own self-contact switch is not needed).
const ROBOT_GROUPS: InteractionGroups =
    InteractionGroups::new(Group::GROUP_1, Group::GROUP_2, InteractionTestMode::And);
/// The ground touches everything.
const GROUND_GROUPS: InteractionGroups =
    InteractionGroups::new(Group::GROUP_2, Group::ALL, InteractionTestMode::And);

/// Puts the robot's links into `world` and returns their bodies (in `robot.links` order) and, per
/// joint of `robot.joints`, its handle; `names[i]` names joint `i` for the error if rapier refuses
/// one (a loop in the tree).
///
/// Joints with `impulse[i]` (the shoulder pitch and head pan servos, which hang the arms and the
/// head from the torso) become impulse joints; every other joint is a multibody joint, so the
/// legs make one multibody rooted at the torso (reduced coordinates: stiff, no drift, where the
/// robot's weight goes) and each arm and the head one small multibody of its own, rooted at its
/// first link. All of them carry the same servo model. A named simplification for speed: rapier
/// rebuilds and LU-factors a multibody's dense mass matrix every substep, at a cost between the
/// square and the cube of its degrees of freedom, and one multibody of all 20 joints has 26
/// instead of 18; the split makes a physics step about 1.7× faster. What it changes: the shoulder
/// and head pan joints are held by an iterative (PGS) constraint between a 1 kg torso and 25 g
/// links, so they droop more under load: an arm held out 0.6 rad forward sits 0.035 rad below
/// its goal instead of 0.012 rad (`tests/sim.rs`).
/// (Impulse joints on every upper-body joint were faster still but let the shoulders sag by
/// 0.07 rad and swing, which disturbed the walk.)
fn insert_robot(
    robot: UrdfRobot,
    world: &mut PhysicsWorld,
    impulse: &[bool],
    names: &[String],
) -> Result<(Vec<RigidBodyHandle>, Vec<ServoJoint>), SimError> {
    let bodies: Vec<RigidBodyHandle> = robot
        .links
        .into_iter()
        .map(|link| {
            let body = world.bodies.insert(link.body);
            for c in link.colliders {
                let mut collider = c.collider;
                collider.set_collision_groups(ROBOT_GROUPS);
                world
                    .colliders
                    .insert_with_parent(collider, body, &mut world.bodies);
            }
            body
        })
        .collect();
    let joints = robot
        .joints
        .into_iter()
        .zip(impulse.iter().zip(names))
        .map(|(j, (&impulse, name))| {
            let (parent, child) = (bodies[j.link1], bodies[j.link2]);
            if impulse {
                let h = world.impulse_joints.insert(parent, child, j.joint, false);
                return Ok(ServoJoint::Impulse(h));
            }
            let h = world
                .multibody_joints
                .insert(parent, child, j.joint, false)
                .ok_or_else(|| {
                    SimError::Urdf(format!(
                        "joint {name:?} would close a loop in the multibody (rapier refused it)"
                    ))
                })?;
            Ok(ServoJoint::Multibody(h))
        })
        .collect::<Result<_, _>>()?;
    Ok((bodies, joints))
}

/// Spreads the total of `forces` (N, at the ball centres `positions`, foot-fixed frame, order of
/// [`fsr_positions`]: front-outer, front-inner, rear-inner, rear-outer) over the same four points
/// bilinearly at their centre of pressure: the sum and the CoP stay, the split is smooth.
fn bilinear_split(positions: &[[f64; 3]; 4], forces: &[f64; 4]) -> [f64; 4] {
    let total: f64 = forces.iter().sum();
    if total <= 0.0 {
        return [0.0; 4];
    }
    let cop = |axis: usize| {
        forces
            .iter()
            .zip(positions)
            .map(|(f, p)| f * p[axis])
            .sum::<f64>()
            / total
    };
    let (cx, cy) = (cop(0), cop(1));
    let (front, rear) = (positions[0][0], positions[2][0]);
    let (outer, inner) = (positions[0][1], positions[1][1]);
    let wf = ((cx - rear) / (front - rear)).clamp(0.0, 1.0);
    let wo = ((cy - inner) / (outer - inner)).clamp(0.0, 1.0);
    [
        total * wf * wo,
        total * wf * (1.0 - wo),
        total * (1.0 - wf) * (1.0 - wo),
        total * (1.0 - wf) * wo,
    ]
}

impl Backend for Simulator {
    fn prepare(&mut self, start: &Joints<f64>) -> Result<(), BackendError> {
        Ok(self.ramp_to(start, 1.5, 0.5)?)
    }

    /// One period with the goals of [`SimParams::goal_delay_ticks`] periods ago (the ones in
    /// force before, until there are that many).
    fn step(&mut self, targets: &Joints<f64>) -> Result<(), BackendError> {
        self.delayed.push_back(*targets);
        let due = if self.delayed.len() > self.params.goal_delay_ticks as usize {
            self.delayed.pop_front()
        } else {
            None
        };
        let goals = due.unwrap_or(self.goals);
        Ok(self.step_period(&goals)?)
    }

    fn sensors(&self) -> SensorFrame {
        Simulator::sensors(self)
    }

    fn encoders_measured(&self) -> bool {
        true
    }

    fn name(&self) -> &str {
        "sim"
    }
}

impl super::SimulatedRobot for Simulator {
    fn truth(&self) -> GroundTruth {
        Simulator::truth(self)
    }

    fn push(&mut self, impulse: [f64; 2]) {
        Simulator::push(self, impulse);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bilinear_split_keeps_sum_and_centre_of_pressure() {
        let p = [
            [0.045, 0.038, 0.0],
            [0.045, -0.016, 0.0],
            [-0.047, -0.016, 0.0],
            [-0.047, 0.038, 0.0],
        ];
        let f = [12.0, 0.0, 3.0, 0.5];
        let s = bilinear_split(&p, &f);
        let total: f64 = f.iter().sum();
        assert!((s.iter().sum::<f64>() - total).abs() < 1e-12);
        for axis in 0..2 {
            let cop =
                |g: &[f64; 4]| g.iter().zip(&p).map(|(f, q)| f * q[axis]).sum::<f64>() / total;
            assert!((cop(&s) - cop(&f)).abs() < 1e-12);
        }
        assert_eq!(bilinear_split(&p, &[0.0; 4]), [0.0; 4]);
    }
}
