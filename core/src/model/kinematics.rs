//! Forward kinematics, whole-body centre of mass and foot poses, without allocation.

use nalgebra::{Isometry3, UnitQuaternion, Vector3};

use super::description::RobotModel;
use super::joints::Joints;
use crate::Side;

/// World poses of all links of one model, in the order of [`RobotModel::links`]. Create it once
/// with [`RobotModel::link_poses`] (the only allocation) and refill it with
/// [`RobotModel::forward_kinematics`].
#[derive(Debug, Clone, PartialEq)]
pub struct LinkPoses {
    world_from_link: Vec<Isometry3<f64>>,
}

impl LinkPoses {
    /// Pose of link `link` (index into [`RobotModel::links`]) in the world frame.
    ///
    /// # Panics
    /// If `link` is not a link index of the model these poses were made for.
    #[must_use]
    pub fn world_from_link(&self, link: usize) -> &Isometry3<f64> {
        &self.world_from_link[link]
    }

    /// All link poses in the world frame, in the order of [`RobotModel::links`].
    #[must_use]
    pub fn as_slice(&self) -> &[Isometry3<f64>] {
        &self.world_from_link
    }

    /// Pose of the torso (the root link) in the world frame.
    #[must_use]
    pub fn world_from_torso(&self) -> &Isometry3<f64> {
        &self.world_from_link[0]
    }
}

impl RobotModel {
    /// A pose buffer for [`RobotModel::forward_kinematics`], all poses at identity.
    #[must_use]
    pub fn link_poses(&self) -> LinkPoses {
        LinkPoses {
            world_from_link: vec![Isometry3::identity(); self.links().len()],
        }
    }

    /// Computes the world pose of every link for joint angles `q` (rad, servo convention) with the
    /// torso at `world_from_torso`. Does not allocate.
    ///
    /// # Panics
    /// If `out` was not made by [`RobotModel::link_poses`] of a model with as many links (a bug).
    pub fn forward_kinematics(
        &self,
        world_from_torso: &Isometry3<f64>,
        q: &Joints<f64>,
        out: &mut LinkPoses,
    ) {
        let poses = &mut out.world_from_link;
        assert_eq!(
            poses.len(),
            self.links().len(),
            "LinkPoses made for another model"
        );
        for (i, link) in self.links().iter().enumerate() {
            let Some(parent) = link.parent else {
                poses[i] = *world_from_torso;
                continue;
            };
            let mut world_from_link = poses[parent] * link.parent_from_joint;
            if let Some(id) = link.joint {
                world_from_link *= UnitQuaternion::from_axis_angle(&self.joint(id).axis, q[id]);
            }
            poses[i] = world_from_link;
        }
    }

    /// Whole-body centre of mass in the world frame (all link masses), m.
    #[must_use]
    pub fn com(&self, poses: &LinkPoses) -> Vector3<f64> {
        let weighted: Vector3<f64> = self
            .links()
            .iter()
            .zip(poses.as_slice())
            .map(|(link, world_from_link)| (world_from_link * link.com).coords * link.mass)
            .sum();
        weighted / self.total_mass()
    }

    /// Pose of the foot frame of `side` (method.md §2) in the world frame: `world_from_sole`.
    #[must_use]
    pub fn sole_pose(&self, side: Side, poses: &LinkPoses) -> Isometry3<f64> {
        *poses.world_from_link(self.sole_link(side))
    }
}
