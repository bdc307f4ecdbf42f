//! The legs' reach, from the model's leg IK: the step adjustment's check of a landing
//! ([`landing_reachable`]) and the walker's Algorithm 1 reach check ([`walker_reach`],
//! `feasibility.check_reach`; `walking::feasibility::LegReach`). Named approximations of where
//! the whole-body IK (method.md §3.11) puts the torso: no I/O, and no allocation per call.

use nalgebra::{Isometry3, UnitQuaternion, Vector3};

use crate::Side;
use crate::config::PostureConfig;
use crate::model::{RobotModel, UpperBody, WholeBodySolver};
use crate::walking::feasibility::LegReach;
use crate::walking::geometry::Pose2;
use crate::walking::swing::SwingShape;

/// Algorithm 1's reach check for the walking posture `posture` and swings of `shape`: both feet,
/// the support foot at the origin and the swing foot at `foot`, `z` up, with the torso over the
/// nominal COM `com` (support foot frame) as [`TorsoOverCom`] places it.
pub fn walker_reach(
    body: &mut WholeBodySolver,
    upper_body: &UpperBody,
    posture: &PostureConfig,
    shape: SwingShape,
) -> LegReach {
    let torso = TorsoOverCom::measure(
        body,
        upper_body,
        posture.torso_height,
        posture.torso_pitch,
        posture.stance_width,
    );
    let model = body.model().clone();
    LegReach::new(shape, move |swing, foot, z, com| {
        feet_reachable(
            &model,
            torso.height_m,
            torso.pitch_rad,
            swing,
            (Pose2::default(), 0.0),
            (foot, z),
            torso.origin(swing, foot, com),
        )
    })
}

/// Whether the legs' IK reaches both feet, `support` and the `swing` foot's `landing` (world, or
/// any common frame), with the torso at `torso_height_m` over their midpoint and over three
/// quarters of the way to the landing, facing their mean yaw: the postures around the touchdown of
/// an adjusted step (the step adjustment's IK check, a named approximation of where the
/// whole-body IK will put the torso).
pub fn landing_reachable(
    model: &RobotModel,
    torso_height_m: f64,
    torso_pitch: f64,
    swing: Side,
    support: Pose2,
    landing: Pose2,
) -> bool {
    // Over the midpoint, and three quarters of the way to the landing (where the double support
    // after it takes the COM), both feet must be in reach.
    [0.5, 0.75].iter().all(|&k| {
        let torso = [
            support.x + k * (landing.x - support.x),
            support.y + k * (landing.y - support.y),
        ];
        feet_reachable(
            model,
            torso_height_m,
            torso_pitch,
            swing,
            (support, 0.0),
            (landing, 0.0),
            torso,
        )
    })
}

/// Whether the legs' IK reaches both feet, `support` and the `swing` foot's `landing` (each a
/// ground pose and the sole's height, m), with the torso origin at `torso` (horizontal, same
/// frame) and `torso_height_m` high, pitched by `torso_pitch` and facing the feet's mean yaw (as
/// the controller's whole-body IK faces it).
fn feet_reachable(
    model: &RobotModel,
    torso_height_m: f64,
    torso_pitch: f64,
    swing: Side,
    support: (Pose2, f64),
    landing: (Pose2, f64),
    torso: [f64; 2],
) -> bool {
    let yaw = mean_angle(support.0.yaw, landing.0.yaw);
    let torso = Isometry3::from_parts(
        Vector3::new(torso[0], torso[1], torso_height_m).into(),
        UnitQuaternion::from_euler_angles(0.0, torso_pitch, yaw),
    );
    [(swing.other(), support), (swing, landing)]
        .iter()
        .all(|(side, (pose, z))| {
            let sole = Isometry3::from_parts(
                Vector3::new(pose.x, pose.y, *z).into(),
                UnitQuaternion::from_euler_angles(0.0, 0.0, pose.yaw),
            );
            !model.leg_ik(*side, &(torso.inverse() * sole)).clamp.any()
        })
}

/// Where the whole-body IK puts the torso origin relative to the COM, horizontally, for
/// Algorithm 1's reach check (`feasibility.check_reach`, [`LegReach`]): `offset` (m, in the feet's
/// heading frame) with the feet where they stand, moved by `per_foot` (per axis, unitless) times
/// each foot's displacement from there: the legs' mass follows the feet, and the torso goes the
/// other way. A linear approximation, measured on the model once ([`TorsoOverCom::measure`]).
#[derive(Debug, Clone, Copy)]
struct TorsoOverCom {
    /// Torso origin above the soles, m, and its pitch, rad (the walking posture's).
    height_m: f64,
    pitch_rad: f64,
    /// Lateral distance between the ankles standing, m.
    stance_width_m: f64,
    offset: [f64; 2],
    per_foot: [f64; 2],
}

impl TorsoOverCom {
    /// How far one foot is moved to measure `per_foot`, m.
    const PROBE_M: f64 = 0.04;

    /// Measures the offset standing, and `per_foot` with the left foot moved by
    /// [`Self::PROBE_M`] forward and outward.
    fn measure(
        body: &mut WholeBodySolver,
        upper_body: &UpperBody,
        height_m: f64,
        pitch_rad: f64,
        stance_width_m: f64,
    ) -> Self {
        let rotation = UnitQuaternion::from_euler_angles(0.0, pitch_rad, 0.0);
        let half = 0.5 * stance_width_m;
        let mut torso = |left: [f64; 2]| {
            let soles = [
                Isometry3::translation(left[0], half + left[1], 0.0),
                Isometry3::translation(0.0, -half, 0.0),
            ];
            let t = body
                .over_com(height_m, soles, rotation, upper_body)
                .world_from_torso
                .translation;
            [t.x, t.y]
        };
        let d = Self::PROBE_M;
        let (base, forward, outward) = (torso([0.0; 2]), torso([d, 0.0]), torso([0.0, d]));
        Self {
            height_m,
            pitch_rad,
            stance_width_m,
            offset: base,
            per_foot: [(forward[0] - base[0]) / d, (outward[1] - base[1]) / d],
        }
    }

    /// The torso origin (horizontal, support foot frame) with the support foot at the origin,
    /// the `swing` foot at `foot` and the COM at `com`.
    fn origin(&self, swing: Side, foot: Pose2, com: [f64; 2]) -> [f64; 2] {
        let (sin, cos) = mean_angle(0.0, foot.yaw).sin_cos();
        // Each foot's displacement from where it stands, in the heading frame around the COM.
        let moved = |p: [f64; 2], side: Side| {
            let d = [p[0] - com[0], p[1] - com[1]];
            [
                cos * d[0] + sin * d[1],
                -sin * d[0] + cos * d[1] - side.outward() * 0.5 * self.stance_width_m,
            ]
        };
        let (s, f) = (
            moved([0.0; 2], swing.other()),
            moved([foot.x, foot.y], swing),
        );
        let rel = [
            self.offset[0] + self.per_foot[0] * (s[0] + f[0]),
            self.offset[1] + self.per_foot[1] * (s[1] + f[1]),
        ];
        [
            com[0] + cos * rel[0] - sin * rel[1],
            com[1] + sin * rel[0] + cos * rel[1],
        ]
    }
}

/// The mean of two angles, rad (the torso faces between the feet).
pub fn mean_angle(a: f64, b: f64) -> f64 {
    crate::walking::geometry::lerp_angle(a, b, 0.5)
}
