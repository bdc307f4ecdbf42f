//! Whole-body posture (method.md §3.11): place the torso so that the whole-body COM, computed by
//! forward kinematics with all link masses, meets a target, with both feet where the walking
//! method wants them.
//!
//! The solver runs a few fixed-point iterations: IK both legs for the current torso position, FK,
//! COM, then move the torso by the COM error. The step is scaled per torso axis by the inverse of
//! how much the COM moves when the torso moves with the feet fixed (measured once on the model when
//! the solver is built: the COM moves ≈ 0.75–0.78 m per metre of torso motion on the DARwIn-OP),
//! which makes each iteration shrink the error by a factor of 20–40 instead of about 4 with the
//! plain step `torso += com_target − com`.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use super::description::RobotModel;
use super::joints::{JointId, Joints};
use super::kinematics::LinkPoses;
use super::leg_ik::LegClamp;
use crate::Side;

/// Arm and head angles, rad, servo convention.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UpperBody {
    /// Per arm, indexed by [`Side::index`]: shoulder pitch, shoulder roll, elbow.
    pub arms: [[f64; 3]; 2],
    /// Head pan, head tilt.
    pub head: [f64; 2],
}

impl UpperBody {
    /// The walk-ready pose of the ROBOTIS framework (darwin-op.md §2.4): shoulder pitch
    /// R/L −48.345°/41.313°, shoulder roll −17.873°/17.580°, elbow 29.300°/−29.593°, head pan 0°,
    /// head tilt 40°.
    #[must_use]
    pub fn walk_ready() -> UpperBody {
        let deg = f64::to_radians;
        let mut arms = [[0.0; 3]; 2];
        arms[Side::Left.index()] = [deg(41.313), deg(17.580), deg(-29.593)];
        arms[Side::Right.index()] = [deg(-48.345), deg(-17.873), deg(29.300)];
        UpperBody {
            arms,
            head: [0.0, deg(40.0)],
        }
    }

    /// Reads the arm and head angles out of a full joint set.
    #[must_use]
    pub fn from_joints(q: &Joints<f64>) -> UpperBody {
        UpperBody {
            arms: [
                JointId::arm(Side::Left).map(|j| q[j]),
                JointId::arm(Side::Right).map(|j| q[j]),
            ],
            head: JointId::HEAD.map(|j| q[j]),
        }
    }

    /// Writes the arm and head angles into a full joint set (legs untouched).
    pub fn write_to(&self, q: &mut Joints<f64>) {
        for side in Side::BOTH {
            for (j, angle) in JointId::arm(side).into_iter().zip(self.arms[side.index()]) {
                q[j] = angle;
            }
        }
        for (j, angle) in JointId::HEAD.into_iter().zip(self.head) {
            q[j] = angle;
        }
    }
}

impl Default for UpperBody {
    /// [`UpperBody::walk_ready`].
    fn default() -> Self {
        Self::walk_ready()
    }
}

/// What the whole body should do (world frame: x forward, y left, z up; m, rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyTarget {
    /// Desired whole-body centre of mass in the world frame, m.
    pub com_world: Vector3<f64>,
    /// Desired torso orientation in the world frame (rotation part of `world_from_torso`).
    pub torso_rotation: UnitQuaternion<f64>,
    /// Desired pose of the left foot frame (method.md §2) in the world frame.
    pub world_from_left_sole: Isometry3<f64>,
    /// Desired pose of the right foot frame (method.md §2) in the world frame.
    pub world_from_right_sole: Isometry3<f64>,
    /// Arm and head angles (clamped into their limits by the solver).
    pub upper_body: UpperBody,
}

impl BodyTarget {
    /// Desired pose of the foot frame of `side` in the world frame.
    #[must_use]
    pub fn world_from_sole(&self, side: Side) -> &Isometry3<f64> {
        match side {
            Side::Left => &self.world_from_left_sole,
            Side::Right => &self.world_from_right_sole,
        }
    }
}

/// The posture found by [`WholeBodySolver::solve`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WholeBodySolution {
    /// All 20 joint angles, rad, servo convention, within the joint limits.
    pub joints: Joints<f64>,
    /// Torso pose in the world frame.
    pub world_from_torso: Isometry3<f64>,
    /// Whole-body COM of this posture in the world frame, m.
    pub com_world: Vector3<f64>,
    /// Target minus achieved COM, m (only the solved axes for [`WholeBodySolver::standing_posture`]).
    pub com_error: Vector3<f64>,
    /// Forward-kinematics evaluations used (≥ 1).
    pub iterations: usize,
    /// `true` if `|com_error|` is below the solver tolerance.
    pub converged: bool,
    /// What the leg IK clamped, indexed by [`Side::index`].
    pub leg_clamp: [LegClamp; 2],
}

/// A standing posture with both feet flat on the ground (z = 0) and the COM above the middle of
/// the sole origins.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StandingPosture {
    /// The solved posture; the soles are at `(0, ±feet_spacing/2, 0)` in its world frame.
    pub solution: WholeBodySolution,
    /// Height of the COM above the sole plane, m (the LIPM height Zc of this posture).
    pub com_height_m: f64,
}

/// Finds the torso position that puts the whole-body COM on a target. Keeps its scratch pose
/// buffer, so [`WholeBodySolver::solve`] does not allocate.
#[derive(Debug, Clone)]
pub struct WholeBodySolver {
    model: RobotModel,
    poses: LinkPoses,
    /// Torso step per unit COM error along the torso axes, unitless.
    com_gain: Vector3<f64>,
    /// Maximum forward-kinematics evaluations per solve (≥ 1).
    pub max_iterations: usize,
    /// Stop when the COM error is below this, m.
    pub tolerance_m: f64,
}

impl WholeBodySolver {
    /// Default maximum number of iterations.
    pub const DEFAULT_MAX_ITERATIONS: usize = 8;
    /// Default COM tolerance, m.
    pub const DEFAULT_TOLERANCE_M: f64 = 1e-4;

    /// A solver for `model` (allocates its pose buffer and calibrates the step gain once).
    #[must_use]
    pub fn new(model: RobotModel) -> WholeBodySolver {
        let poses = model.link_poses();
        let mut solver = WholeBodySolver {
            model,
            poses,
            com_gain: Vector3::repeat(1.0),
            max_iterations: Self::DEFAULT_MAX_ITERATIONS,
            tolerance_m: Self::DEFAULT_TOLERANCE_M,
        };
        solver.com_gain = solver.measure_com_gain();
        solver
    }

    /// The robot model.
    #[must_use]
    pub fn model(&self) -> &RobotModel {
        &self.model
    }

    /// Link poses (world frame) of the last posture evaluated.
    #[must_use]
    pub fn link_poses(&self) -> &LinkPoses {
        &self.poses
    }

    /// Solves for the torso position (orientation from the target) that puts the whole-body COM on
    /// `target.com_world` with the feet at their targets, starting from `torso_position_guess`
    /// (world frame, m; the previous tick's torso position is a good guess). Does not allocate.
    pub fn solve(
        &mut self,
        target: &BodyTarget,
        torso_position_guess: &Vector3<f64>,
    ) -> WholeBodySolution {
        self.iterate(target, *torso_position_guess, Vector3::repeat(1.0))
    }

    /// The standing posture with the torso upright at `torso_height_m` above the sole plane (torso
    /// origin, m), the sole origins `feet_spacing_m` apart laterally (m), feet flat and parallel,
    /// and the torso shifted horizontally so the COM is above the middle of the sole origins.
    /// The walking method derives its LIPM height Zc from [`StandingPosture::com_height_m`].
    pub fn standing_posture(
        &mut self,
        torso_height_m: f64,
        feet_spacing_m: f64,
        upper_body: &UpperBody,
    ) -> StandingPosture {
        let sole =
            |side: Side| Isometry3::translation(0.0, side.outward() * feet_spacing_m / 2.0, 0.0);
        let solution = self.over_com(
            torso_height_m,
            Side::BOTH.map(sole),
            UnitQuaternion::identity(),
            upper_body,
        );
        StandingPosture {
            com_height_m: solution.com_world.z,
            solution,
        }
    }

    /// The posture with the soles at `world_from_sole` (`[left, right]`), the torso turned by
    /// `torso_rotation`, its origin at `torso_height_m` above the world's ground plane (m) and
    /// shifted horizontally so that the whole-body COM is above the world origin.
    pub fn over_com(
        &mut self,
        torso_height_m: f64,
        world_from_sole: [Isometry3<f64>; 2],
        torso_rotation: UnitQuaternion<f64>,
        upper_body: &UpperBody,
    ) -> WholeBodySolution {
        let target = BodyTarget {
            com_world: Vector3::zeros(),
            torso_rotation,
            world_from_left_sole: world_from_sole[0],
            world_from_right_sole: world_from_sole[1],
            upper_body: *upper_body,
        };
        let start = Vector3::new(0.0, 0.0, torso_height_m);
        self.iterate(&target, start, Vector3::new(1.0, 1.0, 0.0))
    }

    /// The fixed-point iteration; `free` is 1 for the world axes along which the torso may move
    /// (and the COM error counts), 0 otherwise.
    fn iterate(
        &mut self,
        target: &BodyTarget,
        start: Vector3<f64>,
        free: Vector3<f64>,
    ) -> WholeBodySolution {
        let rotation = target.torso_rotation;
        let mut position = start;
        let mut iterations = 0;
        loop {
            let world_from_torso = Isometry3::from_parts(Translation3::from(position), rotation);
            let (joints, leg_clamp, com_world) = self.evaluate(target, &world_from_torso);
            iterations += 1;
            let com_error = (target.com_world - com_world).component_mul(&free);
            let converged = com_error.norm() < self.tolerance_m;
            if converged || iterations >= self.max_iterations {
                return WholeBodySolution {
                    joints,
                    world_from_torso,
                    com_world,
                    com_error,
                    iterations,
                    converged,
                    leg_clamp,
                };
            }
            let step_in_torso = self
                .com_gain
                .component_mul(&(rotation.inverse() * com_error));
            position += (rotation * step_in_torso).component_mul(&free);
        }
    }

    /// IK both legs for the torso at `world_from_torso`, then FK and COM (world frame, m).
    fn evaluate(
        &mut self,
        target: &BodyTarget,
        world_from_torso: &Isometry3<f64>,
    ) -> (Joints<f64>, [LegClamp; 2], Vector3<f64>) {
        let mut joints = Joints::default();
        target.upper_body.write_to(&mut joints);
        for j in JointId::arm(Side::Left)
            .into_iter()
            .chain(JointId::arm(Side::Right))
            .chain(JointId::HEAD)
        {
            let (lower, upper) = self.model.joint_limits(j);
            joints[j] = joints[j].clamp(lower, upper);
        }
        let mut leg_clamp = [LegClamp::default(); 2];
        for side in Side::BOTH {
            let torso_from_sole = world_from_torso.inv_mul(target.world_from_sole(side));
            let leg = self.model.leg_ik(side, &torso_from_sole);
            joints.set_leg(side, leg.angles);
            leg_clamp[side.index()] = leg.clamp;
        }
        self.model
            .forward_kinematics(world_from_torso, &joints, &mut self.poses);
        (joints, leg_clamp, self.model.com(&self.poses))
    }

    /// How far the torso must move per metre of COM error, per torso axis: the inverse of the COM
    /// displacement caused by a small torso displacement with the feet fixed, at a mid-height
    /// stance (falls back to 1 if the measurement is implausible).
    fn measure_com_gain(&mut self) -> Vector3<f64> {
        const PROBE_M: f64 = 1e-3;
        let torso = Isometry3::identity();
        let sole = |leg: &super::leg_ik::LegGeometry| {
            let extension = 0.9 * (leg.thigh_length + leg.calf_length) + leg.ankle_height();
            Isometry3::translation(
                leg.hip_in_torso.x,
                leg.hip_in_torso.y,
                leg.hip_in_torso.z - extension,
            )
        };
        let target = BodyTarget {
            com_world: Vector3::zeros(),
            torso_rotation: UnitQuaternion::identity(),
            world_from_left_sole: sole(self.model.leg(Side::Left)),
            world_from_right_sole: sole(self.model.leg(Side::Right)),
            upper_body: UpperBody::walk_ready(),
        };
        let (_, _, com) = self.evaluate(&target, &torso);
        Vector3::from_fn(|axis, _| {
            let mut probe = Vector3::zeros();
            probe[axis] = PROBE_M;
            let moved = Isometry3::from_parts(Translation3::from(probe), torso.rotation);
            let (_, _, com_moved) = self.evaluate(&target, &moved);
            let ratio = (com_moved[axis] - com[axis]) / PROBE_M;
            if (0.2..=1.0).contains(&ratio) {
                1.0 / ratio
            } else {
                1.0
            }
        })
    }
}
