//! The estimation layer (method.md §3.12): raw sensor frame → measured ZMP, COM, CP and torso pose in
//! the controller's world frame. The same code runs on every backend (simulator, real robot, bus
//! emulator): it sees only what the real robot has, a [`SensorFrame`] of encoder ticks, FSR
//! millinewtons and 10-bit IMU counts, plus where the controller planned the feet.
//!
//! May use: std, nalgebra, thiserror, [`crate::model`], [`crate::sensors`],
//! [`crate::walking::geometry`], [`crate::walking::lipm::GRAVITY`] and the
//! [`crate::controller::Measurement`] it produces. No I/O, no clock (`dt` is an input), no
//! allocation per update: [`Estimator::new`] allocates its scratch once.
//!
//! | module | what |
//! |---|---|
//! | [`zmp`] | foot loads, contact hysteresis, ZMP = Σ f_i·p_i / Σ f_i (eq. 17) |
//! | [`attitude`] | torso roll and pitch: complementary filter of gyro and accelerometer |
//! | [`com`] | torso pose anchored on a foothold, COM velocity filter |
//!
//! One [`Estimator::update`]:
//! 1. joint angles from the encoders; FK with the torso at the origin gives `torso_from_sole` of
//!    each foot and the whole-body COM in the torso frame;
//! 2. FSR loads per foot; a foot is *loaded* with hysteresis ([`EstimatorParams::contact_on_n`],
//!    [`EstimatorParams::contact_off_n`]);
//! 3. roll and pitch from the IMU ([`attitude`]), pulled towards the legs' kinematics over a flat
//!    loaded sole where the encoders are measured
//!    ([`EstimatorParams::kinematic_tilt_time_constant_s`]); yaw is not observable from the IMU;
//! 4. the world frame is the frame of the footstep plan: each loaded foot is taken flat on the
//!    ground at its foothold, which with the IMU tilt fixes the torso's world pose, yaw included
//!    ([`com::world_from_torso_on_foot`]). With both feet loaded the two torso poses are blended
//!    with weights `load − contact_off_n` (so a foot's weight goes to zero continuously as it
//!    unloads and the estimate does not jump at a support exchange). COM = `world_from_torso ·
//!    com_in_torso`;
//! 5. no foot loaded (in the air, falling): the COM keeps moving at the last velocity, the torso
//!    with it, and [`Estimate::airborne`] says so. At touchdown the estimate returns to the
//!    anchored one; the velocity filter restarts its difference there (no spike). Before any foot
//!    has ever been loaded (a robot hanging on a stand) the estimate stands on both footholds with
//!    equal weights, still flagged airborne;
//! 6. COM velocity: the LIPM acceleration (x − p)/Tc² of the last estimate predicts it, and the
//!    COM seen from each loaded foot, differenced in that foot's frame and blended by the anchor
//!    weights, corrects it ([`com::VelocityFilter`], a complementary filter; its lag and bias in
//!    the `com` module doc); CP ξ = x + Tc·ẋ;
//! 7. ZMP from all eight FSRs, each foot placed at its foothold if loaded, else where the
//!    kinematics put it.
//!
//! Bad input never panics and never gives a NaN: an encoder above 4095 ticks keeps that joint's
//! last angle, an IMU axis above 1023 counts drops that sensor for the frame, a non-finite foothold
//! keeps that foot's last one, a non-finite or negative `dt` counts as 0 and one above
//! [`MAX_DT_S`] as [`MAX_DT_S`]; a result that still is not finite keeps the last estimate and
//! stops the velocity. [`Estimate::faults`] reports each.

pub mod attitude;
pub mod com;
pub mod zmp;

#[cfg(test)]
mod tests;

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

use crate::Side;
use crate::measurement::{BodyMeasurement, FootPressure, Measurement};
use crate::model::{Joints, LinkPoses, RobotModel};
use crate::sensors::{SensorFrame, counts_to_accel, counts_to_gyro, fsr_positions, ticks_to_angle};
use crate::walking::geometry::Pose2;
use crate::walking::lipm::GRAVITY;

use attitude::AttitudeFilter;
use com::{
    FootView, VelocityFilter, blend_torso_poses, com_on_foot, ground_pose, world_from_torso_on_foot,
};
use zmp::{ContactHysteresis, FootForces};

/// Longest time step an update integrates, s; a longer `dt` (a stalled loop) counts as this.
pub const MAX_DT_S: f64 = 0.1;
/// Largest valid encoder reading, ticks.
const MAX_TICKS: u16 = 4095;
/// Largest valid IMU reading, counts.
const MAX_IMU_COUNTS: u16 = 1023;

/// Tuning of the estimator. SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimatorParams {
    /// Time constant τ of the attitude complementary filter, s: the accelerometer corrects the
    /// gyro-integrated tilt with this time constant (> 0).
    pub attitude_time_constant_s: f64,
    /// The accelerometer corrects the tilt only while `| |a| − g |` is at most this, m/s² (> 0):
    /// impacts and free fall are ignored.
    pub accel_gate_mps2: f64,
    /// Gyro zero-rate offset subtracted from every reading, rad/s, body frame (from a calibration
    /// at rest; the estimator does not calibrate).
    pub gyro_bias_rad_s: [f64; 3],
    /// Time constant τ of the COM velocity filter, s (≥ 0; 0 = raw finite difference): how fast
    /// the differenced COM corrects the LIPM prediction ([`com`] module doc).
    pub velocity_time_constant_s: f64,
    /// Trust in the LIPM prediction of the COM velocity: full while the FSRs carry the robot's
    /// mean load (a 1 s low-pass of their total), none beyond ± this share of it, linear in
    /// between (≥ 0; 0 turns the prediction off). Impacts and bounces, when the ZMP says little
    /// about the COM's acceleration, move the load far from its mean.
    pub prediction_load_band: f64,
    /// Largest COM speed a finite difference may report, m/s (> 0): a jump of the anchor (a
    /// foothold that moved) is not taken for a velocity.
    pub max_com_speed_mps: f64,
    /// Below this total load, N, nothing is loaded and the ZMP is `None` (≥ 0). Also the least load
    /// of a foot for its own centre of pressure.
    pub zmp_min_load_n: f64,
    /// A foot becomes loaded when its load reaches this, N (> 0).
    pub contact_on_n: f64,
    /// A loaded foot becomes unloaded when its load falls below this, N (0 ≤ off ≤ on).
    pub contact_off_n: f64,
    /// Time constant of the kinematic tilt correction, s (≥ 0; 0 = off, the IMU's tilt alone).
    /// While a loaded foot's four FSRs all read (the sole flat on the ground), the legs' forward
    /// kinematics give the torso's roll and pitch over that foot exactly (the encoders measure
    /// the joints); the IMU's complementary filter is pulled towards them with this time
    /// constant, and the correction is held while no foot is flat (a tipping sole, a heel strike,
    /// flight). Walking, the accelerometer sees the body's sway (1–2 m/s² sideways) as tilt: 1° of
    /// roll moves the COM estimate 4 mm at the DARwIn-OP's 0.25 m. Only where the encoders are
    /// measured angles (the app's `Backend::encoders_measured`): on a backend that reports the goals
    /// sent as the encoders the kinematics would report the commanded posture. docs/stress.md
    /// "The tilt from the legs".
    pub kinematic_tilt_time_constant_s: f64,
}

impl Default for EstimatorParams {
    /// τ 0.5 s, gate 2.5 m/s², no gyro bias, velocity τ 30 ms with the LIPM prediction trusted
    /// within ±20 % of the mean load, 2 m/s, ZMP from 2 N, contact on at 3 N and off below 1.5 N
    /// (the DARwIn-OP weighs 28.7 N), no kinematic tilt correction. docs/simulator.md has what
    /// the prediction and τ changed.
    fn default() -> Self {
        Self {
            attitude_time_constant_s: 0.5,
            accel_gate_mps2: 2.5,
            gyro_bias_rad_s: [0.0; 3],
            velocity_time_constant_s: 0.03,
            prediction_load_band: 0.2,
            max_com_speed_mps: 2.0,
            zmp_min_load_n: 2.0,
            contact_on_n: 3.0,
            contact_off_n: 1.5,
            kinematic_tilt_time_constant_s: 0.0,
        }
    }
}

/// Why an estimator could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EstimationError {
    #[error("Tc must be finite and > 0 s, got {0}")]
    InvalidTc(f64),
    #[error("estimator parameter `{name}` = {value}: {reason}")]
    InvalidParam {
        name: &'static str,
        value: f64,
        reason: &'static str,
    },
    #[error("the model has no collision box under the {0} sole, so no FSR positions")]
    NoSole(Side),
}

/// What was wrong with this update's input (each replaced as the [module doc](self) says).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct InputFaults {
    /// Encoders above 4095 ticks (their joints kept the last angle).
    pub encoders: u8,
    /// A gyro axis above 1023 counts (no gyro this frame).
    pub gyro: bool,
    /// An accelerometer axis above 1023 counts (no accelerometer this frame).
    pub accel: bool,
    /// A non-finite foothold `[left, right]` (the last one kept).
    pub footholds: [bool; 2],
    /// `dt` non-finite, negative or above [`MAX_DT_S`].
    pub dt: bool,
    /// The result was not finite: the last estimate was kept and the velocity zeroed.
    pub numeric: bool,
}

impl InputFaults {
    /// Whether anything was wrong.
    #[must_use]
    pub fn any(&self) -> bool {
        *self != Self::default()
    }
}

/// The estimate after one update. World frame (the footstep plan's), SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// Whole-body COM, m.
    pub com: [f64; 3],
    /// COM velocity (filtered, see [`com::VelocityFilter`]), m/s.
    pub com_velocity: [f64; 3],
    /// Capture point ξ = x + Tc·ẋ (horizontal), m.
    pub cp: [f64; 2],
    /// ZMP from the FSRs (eq. 17); `None` when less than [`EstimatorParams::zmp_min_load_n`] is
    /// on the feet.
    pub zmp: Option<[f64; 2]>,
    /// Centre of pressure of each foot `[left, right]` in that foot's own frame (sole origin,
    /// x forward), m: where on the sole the load is, whatever the estimate takes the foot's pose
    /// to be (`feet[i]` puts it in the world); `None` below [`EstimatorParams::zmp_min_load_n`]
    /// on that foot.
    pub foot_cop: [Option<[f64; 2]>; 2],
    /// Load on each foot `[left, right]`, N.
    pub foot_load_n: [f64; 2],
    /// Load on both feet, N.
    pub total_load_n: f64,
    /// Which feet bear weight `[left, right]` (with hysteresis).
    pub loaded: [bool; 2],
    /// Share of each foot in the anchoring of the torso pose, summing to 1; both 0 while the
    /// estimate is integrated through the air.
    pub anchor_weight: [f64; 2],
    /// Ground poses of the feet used for the ZMP: a loaded foot's foothold, else where the
    /// kinematics put the foot.
    pub feet: [Pose2; 2],
    /// Estimated torso pose.
    pub world_from_torso: Isometry3<f64>,
    /// Torso roll (Z-Y-X Euler angles of `world_from_torso`), rad.
    pub roll_rad: f64,
    /// Torso pitch (Z-Y-X Euler angles of `world_from_torso`), rad.
    pub pitch_rad: f64,
    /// Angle of the torso z axis from the vertical, rad.
    pub torso_tilt_rad: f64,
    /// Height of the torso origin above the ground, m.
    pub torso_height_m: f64,
    /// No foot loaded: the COM is being integrated at its last velocity.
    pub airborne: bool,
    /// The attitude filter has had an accelerometer reading (before: upright assumed).
    pub attitude_initialised: bool,
    /// Joint angles from the encoders (the last valid reading of each), rad.
    pub joints: Joints<f64>,
    /// What was wrong with the input of this update.
    pub faults: InputFaults,
}

impl Estimate {
    /// The measurement the controller takes: measured CP and ZMP.
    #[must_use]
    pub fn measurement(&self) -> Measurement {
        Measurement {
            cp: self.cp,
            zmp: self.zmp,
            feet: [0, 1].map(|i| {
                self.foot_cop[i].map(|cop| FootPressure {
                    cop,
                    load_n: self.foot_load_n[i],
                })
            }),
            // Only with every encoder read this update (a joint that kept its last angle, or never
            // had one, would read as a lag of the servo).
            body: (self.attitude_initialised && self.faults.encoders == 0).then_some(
                BodyMeasurement {
                    joints: self.joints,
                    torso_roll_rad: self.roll_rad,
                    torso_pitch_rad: self.pitch_rad,
                },
            ),
        }
    }

    fn initial() -> Self {
        Self {
            com: [0.0; 3],
            com_velocity: [0.0; 3],
            cp: [0.0; 2],
            zmp: None,
            foot_cop: [None; 2],
            foot_load_n: [0.0; 2],
            total_load_n: 0.0,
            loaded: [false; 2],
            anchor_weight: [0.0; 2],
            feet: [Pose2::default(); 2],
            world_from_torso: Isometry3::identity(),
            roll_rad: 0.0,
            pitch_rad: 0.0,
            torso_tilt_rad: 0.0,
            torso_height_m: 0.0,
            airborne: true,
            attitude_initialised: false,
            joints: Joints::default(),
            faults: InputFaults::default(),
        }
    }
}

/// Where the anchoring stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Support {
    /// No foot has been loaded yet.
    Never,
    /// A foot was loaded at the last update.
    Ground,
    /// No foot is loaded now, but one was before.
    Flight,
}

/// The state estimator. Build once, then [`Estimator::update`] every control period.
#[derive(Debug, Clone)]
pub struct Estimator {
    model: RobotModel,
    params: EstimatorParams,
    tc_s: f64,
    fsr_in_foot: [[[f64; 2]; 4]; 2],
    poses: LinkPoses,
    joints: Joints<f64>,
    footholds: [Pose2; 2],
    attitude: AttitudeFilter,
    contact: ContactHysteresis,
    velocity: VelocityFilter,
    /// Low-passed total FSR load while on the ground, N (starts at the model's weight).
    mean_load_n: f64,
    torso_yaw: f64,
    support: Support,
    estimate: Estimate,
    /// The kinematic tilt correction added to the IMU's roll and pitch, rad
    /// ([`EstimatorParams::kinematic_tilt_time_constant_s`]).
    tilt_correction: [f64; 2],
}

impl Estimator {
    /// An estimator for `model`, with the LIPM time constant `tc_s` (s) for the CP.
    ///
    /// # Errors
    /// A non-positive or non-finite `tc_s` or parameter, or a model without soles.
    pub fn new(
        model: &RobotModel,
        tc_s: f64,
        params: EstimatorParams,
    ) -> Result<Estimator, EstimationError> {
        if !(tc_s.is_finite() && tc_s > 0.0) {
            return Err(EstimationError::InvalidTc(tc_s));
        }
        check_params(&params)?;
        let fsr = |side| fsr_positions(model, side).ok_or(EstimationError::NoSole(side));
        let fsr_in_foot = [fsr(Side::Left)?, fsr(Side::Right)?];
        Ok(Estimator {
            model: model.clone(),
            params,
            tc_s,
            fsr_in_foot,
            poses: model.link_poses(),
            joints: Joints::splat(0.0),
            footholds: [Pose2::default(); 2],
            attitude: AttitudeFilter::new(),
            contact: ContactHysteresis::default(),
            velocity: VelocityFilter::default(),
            mean_load_n: model.total_mass() * GRAVITY,
            torso_yaw: 0.0,
            support: Support::Never,
            estimate: Estimate::initial(),
            tilt_correction: [0.0; 2],
        })
    }

    /// The parameters.
    #[must_use]
    pub fn params(&self) -> &EstimatorParams {
        &self.params
    }

    /// Sets the gyro's zero-rate offset, rad/s, body frame (from [`GyroCalibration`] at rest);
    /// a value that is not finite is ignored.
    pub fn set_gyro_bias(&mut self, bias_rad_s: [f64; 3]) {
        if bias_rad_s.iter().all(|b| b.is_finite()) {
            self.params.gyro_bias_rad_s = bias_rad_s;
        }
    }

    /// The LIPM time constant used for the CP, s.
    #[must_use]
    pub fn tc_s(&self) -> f64 {
        self.tc_s
    }

    /// The last estimate (before the first update: all zero, nothing loaded).
    #[must_use]
    pub fn estimate(&self) -> &Estimate {
        &self.estimate
    }

    /// Forgets everything measured (after the robot was picked up and set down, say).
    pub fn reset(&mut self) {
        self.joints = Joints::splat(0.0);
        self.footholds = [Pose2::default(); 2];
        self.attitude.reset();
        self.contact.reset();
        self.velocity.reset();
        self.mean_load_n = self.model.total_mass() * GRAVITY;
        self.torso_yaw = 0.0;
        self.support = Support::Never;
        self.estimate = Estimate::initial();
        self.tilt_correction = [0.0; 2];
    }

    /// One estimation step: `frame` read now, `footholds` the world poses of the feet on the
    /// ground from the controller's last output (for a foot that may touch down before the plan
    /// says so, its planned current pose is the better guess), `dt_s` since the last update.
    /// Does not allocate.
    pub fn update(&mut self, frame: &SensorFrame, footholds: &[Pose2; 2], dt_s: f64) -> &Estimate {
        let p = self.params;
        let mut faults = InputFaults::default();
        let dt = if !(dt_s.is_finite() && dt_s >= 0.0) {
            faults.dt = true;
            0.0
        } else if dt_s > MAX_DT_S {
            faults.dt = true;
            MAX_DT_S
        } else {
            dt_s
        };

        for ((_, angle), &ticks) in self.joints.iter_mut().zip(frame.encoders.0.iter()) {
            if ticks <= MAX_TICKS {
                *angle = ticks_to_angle(ticks);
            } else {
                faults.encoders = faults.encoders.saturating_add(1);
            }
        }
        for (i, f) in footholds.iter().enumerate() {
            if f.x.is_finite() && f.y.is_finite() && f.yaw.is_finite() {
                self.footholds[i] = *f;
            } else {
                faults.footholds[i] = true;
            }
        }

        // Attitude.
        let imu_ok = |c: &[u16; 3]| c.iter().all(|&v| v <= MAX_IMU_COUNTS);
        faults.gyro = !imu_ok(&frame.gyro);
        faults.accel = !imu_ok(&frame.accel);
        let bias = Vector3::from(p.gyro_bias_rad_s);
        let gyro = (!faults.gyro).then(|| counts_to_gyro(frame.gyro) - bias);
        let accel = (!faults.accel).then(|| counts_to_accel(frame.accel));
        self.attitude.update(
            gyro,
            accel,
            dt,
            p.attitude_time_constant_s,
            GRAVITY,
            p.accel_gate_mps2,
        );
        let tilt = self.attitude.tilt_rotation();

        // Loads and contacts.
        let forces = FootForces::from_readings(&frame.fsr);
        let loaded = self
            .contact
            .update(forces.load_n, p.contact_on_n, p.contact_off_n);
        let airborne = !loaded[0] && !loaded[1];
        if !airborne && forces.total_n().is_finite() {
            self.mean_load_n +=
                (forces.total_n() - self.mean_load_n) * dt / (MEAN_LOAD_TIME_S + dt);
        }

        // Kinematics with the torso at the origin.
        self.model
            .forward_kinematics(&Isometry3::identity(), &self.joints, &mut self.poses);
        let com_in_torso = self.model.com(&self.poses);
        let torso_from_sole = Side::BOTH.map(|s| self.model.sole_pose(s, &self.poses));

        let last = self.estimate;
        let mut anchor_weight = [0.0; 2];
        let (world_from_torso, torso_yaw, com) = if airborne && self.support != Support::Never {
            // Flight: carry on at the last velocity.
            let v = self.velocity.velocity();
            let com = Vector3::from(last.com) + v * dt;
            let position = last.world_from_torso.translation.vector + v * dt;
            let rotation =
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), self.torso_yaw) * tilt;
            self.velocity.rebase();
            (
                Isometry3::from_parts(Translation3::from(position), rotation),
                self.torso_yaw,
                com,
            )
        } else {
            let weights = if airborne {
                [1.0, 1.0]
            } else {
                anchor_weights(loaded, forces.load_n, p.contact_off_n)
            };
            let tilt = if airborne {
                tilt
            } else {
                let flat = [0, 1].map(|i| weights[i] > 0.0 && frame.fsr[i].iter().all(|&f| f > 0));
                self.corrected_tilt(&tilt, &torso_from_sole, weights, flat, dt)
            };
            let per_foot = [0, 1]
                .map(|i| world_from_torso_on_foot(&tilt, &torso_from_sole[i], &self.footholds[i]));
            let (world_from_torso, yaw) = blend_torso_poses(&tilt, &per_foot, weights);
            let com = world_from_torso * Point3::from(com_in_torso);
            let sum = weights[0] + weights[1];
            anchor_weight = if airborne {
                [0.0; 2]
            } else {
                [weights[0] / sum, weights[1] / sum]
            };
            if !airborne && self.support != Support::Ground {
                // Touchdown (or the first loaded frame after the virtual stance): the anchor
                // jumps on purpose; differentiate from here on.
                self.velocity.rebase();
            } else {
                let views = [0, 1].map(|i| FootView {
                    com: com_on_foot(
                        &(per_foot[i].0 * Point3::from(com_in_torso)).coords,
                        &self.footholds[i],
                    ),
                    yaw: self.footholds[i].yaw,
                    weight: weights[i],
                });
                let acceleration = self.lipm_acceleration(&last);
                self.velocity.update_on_feet(
                    views,
                    acceleration,
                    dt,
                    p.velocity_time_constant_s,
                    p.max_com_speed_mps,
                );
            }
            (world_from_torso, yaw, com.coords)
        };
        let velocity = self.velocity.velocity();

        let finite = com.iter().chain(velocity.iter()).all(|v| v.is_finite())
            && world_from_torso
                .translation
                .vector
                .iter()
                .chain(world_from_torso.rotation.coords.iter())
                .all(|v| v.is_finite())
            && torso_yaw.is_finite();
        let (world_from_torso, com, velocity) = if finite {
            self.torso_yaw = torso_yaw;
            self.support = if airborne {
                match self.support {
                    Support::Never => Support::Never,
                    _ => Support::Flight,
                }
            } else {
                Support::Ground
            };
            (world_from_torso, com, velocity)
        } else {
            faults.numeric = true;
            self.velocity.reset();
            let com = Vector3::from(last.com);
            self.velocity.rebase();
            (last.world_from_torso, com, Vector3::zeros())
        };

        // Feet and ZMP.
        let feet = [0, 1].map(|i| {
            if loaded[i] {
                self.footholds[i]
            } else {
                ground_pose(&(world_from_torso * torso_from_sole[i]))
            }
        });
        let zmp = forces.zmp(&self.fsr_in_foot, &feet, p.zmp_min_load_n);
        let foot_cop = [0, 1].map(|i| {
            forces
                .cop_in_foot(i, &self.fsr_in_foot[i], p.zmp_min_load_n)
                .filter(|c| c.iter().all(|v| v.is_finite()))
        });

        let (roll_rad, pitch_rad) = self.attitude.roll_pitch();
        self.estimate = Estimate {
            com: com.into(),
            com_velocity: velocity.into(),
            cp: [
                com.x + self.tc_s * velocity.x,
                com.y + self.tc_s * velocity.y,
            ],
            zmp,
            foot_cop,
            foot_load_n: forces.load_n,
            total_load_n: forces.total_n(),
            loaded,
            anchor_weight: if faults.numeric {
                [0.0; 2]
            } else {
                anchor_weight
            },
            feet,
            world_from_torso,
            roll_rad,
            pitch_rad,
            torso_tilt_rad: self.attitude.tilt_rad(),
            torso_height_m: world_from_torso.translation.z,
            airborne,
            attitude_initialised: self.attitude.initialised(),
            joints: self.joints,
            faults,
        };
        &self.estimate
    }

    /// The IMU's `tilt` with the kinematic correction
    /// ([`EstimatorParams::kinematic_tilt_time_constant_s`]): the correction follows the roll
    /// and pitch of the torso over the `flat` feet (blended by `weights`) minus the IMU's, with
    /// that time constant, and is held while no foot is flat. Off (0) it is the IMU's tilt.
    fn corrected_tilt(
        &mut self,
        tilt: &UnitQuaternion<f64>,
        torso_from_sole: &[Isometry3<f64>; 2],
        weights: [f64; 2],
        flat: [bool; 2],
        dt: f64,
    ) -> UnitQuaternion<f64> {
        let tau = self.params.kinematic_tilt_time_constant_s;
        if tau <= 0.0 {
            return *tilt;
        }
        let (roll, pitch, _) = tilt.euler_angles();
        let sum: f64 = (0..2).filter(|&i| flat[i]).map(|i| weights[i]).sum();
        if sum > 0.0 {
            let mut kinematic = [0.0; 2];
            for i in (0..2).filter(|&i| flat[i]) {
                // The torso's orientation over a flat sole with no yaw: R_tilt = Ry(pitch)·Rx(roll).
                let (r, p, _) = torso_from_sole[i].rotation.inverse().euler_angles();
                kinematic[0] += weights[i] / sum * r;
                kinematic[1] += weights[i] / sum * p;
            }
            let k = dt / (tau + dt);
            self.tilt_correction[0] += k * (kinematic[0] - roll - self.tilt_correction[0]);
            self.tilt_correction[1] += k * (kinematic[1] - pitch - self.tilt_correction[1]);
        }
        UnitQuaternion::from_euler_angles(
            roll + self.tilt_correction[0],
            pitch + self.tilt_correction[1],
            0.0,
        )
    }

    /// The LIPM's COM acceleration `(x − p)/Tc²` from the last estimate's COM and ZMP
    /// (horizontal, m/s²), weighted by the trust [`EstimatorParams::prediction_load_band`] gives it
    /// at that estimate's load; zero without a ZMP.
    fn lipm_acceleration(&self, last: &Estimate) -> Vector3<f64> {
        let band = self.params.prediction_load_band;
        let Some(zmp) = last.zmp else {
            return Vector3::zeros();
        };
        if band <= 0.0 || self.mean_load_n <= 0.0 {
            return Vector3::zeros();
        }
        let trust = (1.0 - (last.total_load_n / self.mean_load_n - 1.0).abs() / band).max(0.0);
        let k = trust / (self.tc_s * self.tc_s);
        Vector3::new(k * (last.com[0] - zmp[0]), k * (last.com[1] - zmp[1]), 0.0)
    }
}

/// Low-pass time constant of the mean FSR load, s.
const MEAN_LOAD_TIME_S: f64 = 1.0;

/// Anchoring weights of the feet: `load − off` for a loaded foot, 0 otherwise; equal over the
/// loaded feet if that sums to zero. At least one foot must be loaded.
fn anchor_weights(loaded: [bool; 2], load_n: [f64; 2], off_n: f64) -> [f64; 2] {
    let w = [0, 1].map(|i| {
        if loaded[i] {
            (load_n[i] - off_n).max(0.0)
        } else {
            0.0
        }
    });
    if w[0] + w[1] > 0.0 {
        w
    } else {
        loaded.map(|l| if l { 1.0 } else { 0.0 })
    }
}

fn check_params(p: &EstimatorParams) -> Result<(), EstimationError> {
    let check = |name: &'static str, value: f64, ok: bool, reason: &'static str| {
        if value.is_finite() && ok {
            Ok(())
        } else {
            Err(EstimationError::InvalidParam {
                name,
                value,
                reason,
            })
        }
    };
    check(
        "attitude_time_constant_s",
        p.attitude_time_constant_s,
        p.attitude_time_constant_s > 0.0,
        "must be > 0",
    )?;
    check(
        "accel_gate_mps2",
        p.accel_gate_mps2,
        p.accel_gate_mps2 > 0.0,
        "must be > 0",
    )?;
    for b in p.gyro_bias_rad_s {
        check("gyro_bias_rad_s", b, true, "must be finite")?;
    }
    check(
        "kinematic_tilt_time_constant_s",
        p.kinematic_tilt_time_constant_s,
        (0.0..=1.0).contains(&p.kinematic_tilt_time_constant_s),
        "must be between 0 and 1 s",
    )?;
    check(
        "velocity_time_constant_s",
        p.velocity_time_constant_s,
        p.velocity_time_constant_s >= 0.0,
        "must be ≥ 0",
    )?;
    check(
        "prediction_load_band",
        p.prediction_load_band,
        p.prediction_load_band >= 0.0,
        "must be ≥ 0",
    )?;
    check(
        "max_com_speed_mps",
        p.max_com_speed_mps,
        p.max_com_speed_mps > 0.0,
        "must be > 0",
    )?;
    check(
        "zmp_min_load_n",
        p.zmp_min_load_n,
        p.zmp_min_load_n >= 0.0,
        "must be ≥ 0",
    )?;
    check(
        "contact_on_n",
        p.contact_on_n,
        p.contact_on_n > 0.0,
        "must be > 0",
    )?;
    check(
        "contact_off_n",
        p.contact_off_n,
        p.contact_off_n >= 0.0 && p.contact_off_n <= p.contact_on_n,
        "must be in [0, contact_on_n]",
    )
}

/// The gyro's zero-rate offset, averaged while the robot stands still (the ROBOTIS framework
/// calibrates its gyro the same way at start). Noise of about one count dithers the 10-bit
/// readings, so the mean resolves a fraction of a count.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GyroCalibration {
    sum: Vector3<f64>,
    n: u32,
}

impl GyroCalibration {
    /// Adds one frame's reading (ignored if out of range).
    pub fn add(&mut self, frame: &SensorFrame) {
        if frame.gyro.iter().all(|&v| v <= MAX_IMU_COUNTS) {
            self.sum += counts_to_gyro(frame.gyro);
            self.n += 1;
        }
    }

    /// The mean rate so far, rad/s, body frame (`None` before any reading).
    #[must_use]
    pub fn bias(&self) -> Option<[f64; 3]> {
        (self.n > 0).then(|| {
            let m = self.sum / f64::from(self.n);
            [m.x, m.y, m.z]
        })
    }
}
