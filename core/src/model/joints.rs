//! The 20 joints of the DARwIn-OP and a typed per-joint container.
//!
//! Joint angles are in rad in the **servo convention** everywhere: the right-handed rotation about
//! the joint's URDF axis, which is the servo-positive direction (darwin-op.md §1.2, §2.2). On the
//! real robot the goal is `2048 + q·4096/(2π)` ticks with no extra sign; Dynamixel IDs belong in
//! the bus code and are only listed here so that it has one place to look them up.

use std::ops::{Index, IndexMut};

use serde::{Deserialize, Serialize};

use crate::Side;

/// One of the 20 joints, in Dynamixel ID order (ID 1 = [`JointId::RShoulderPitch`] … ID 20 =
/// [`JointId::HeadTilt`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum JointId {
    RShoulderPitch,
    LShoulderPitch,
    RShoulderRoll,
    LShoulderRoll,
    RElbow,
    LElbow,
    RHipYaw,
    LHipYaw,
    RHipRoll,
    LHipRoll,
    RHipPitch,
    LHipPitch,
    RKnee,
    LKnee,
    RAnklePitch,
    LAnklePitch,
    RAnkleRoll,
    LAnkleRoll,
    HeadPan,
    HeadTilt,
}

impl JointId {
    /// Number of joints.
    pub const COUNT: usize = 20;

    /// All joints in Dynamixel ID order; `ALL[i].index() == i`.
    pub const ALL: [JointId; 20] = [
        JointId::RShoulderPitch,
        JointId::LShoulderPitch,
        JointId::RShoulderRoll,
        JointId::LShoulderRoll,
        JointId::RElbow,
        JointId::LElbow,
        JointId::RHipYaw,
        JointId::LHipYaw,
        JointId::RHipRoll,
        JointId::LHipRoll,
        JointId::RHipPitch,
        JointId::LHipPitch,
        JointId::RKnee,
        JointId::LKnee,
        JointId::RAnklePitch,
        JointId::LAnklePitch,
        JointId::RAnkleRoll,
        JointId::LAnkleRoll,
        JointId::HeadPan,
        JointId::HeadTilt,
    ];

    /// The head joints: pan, tilt.
    pub const HEAD: [JointId; 2] = [JointId::HeadPan, JointId::HeadTilt];

    /// Position in [`JointId::ALL`] and in [`Joints`], `0..20`.
    #[must_use]
    pub fn index(self) -> usize {
        self as usize
    }

    /// The Dynamixel ID of the joint's servo, `1..=20`.
    #[must_use]
    pub fn dynamixel_id(self) -> u8 {
        self as u8 + 1
    }

    /// The joint with this Dynamixel ID, if it is one of `1..=20`.
    #[must_use]
    pub fn from_dynamixel_id(id: u8) -> Option<JointId> {
        Self::ALL.get(usize::from(id).checked_sub(1)?).copied()
    }

    /// The ROBOTIS-OP2 joint name, as used in the URDF.
    #[must_use]
    pub fn urdf_name(self) -> &'static str {
        match self {
            JointId::RShoulderPitch => "r_sho_pitch",
            JointId::LShoulderPitch => "l_sho_pitch",
            JointId::RShoulderRoll => "r_sho_roll",
            JointId::LShoulderRoll => "l_sho_roll",
            JointId::RElbow => "r_el",
            JointId::LElbow => "l_el",
            JointId::RHipYaw => "r_hip_yaw",
            JointId::LHipYaw => "l_hip_yaw",
            JointId::RHipRoll => "r_hip_roll",
            JointId::LHipRoll => "l_hip_roll",
            JointId::RHipPitch => "r_hip_pitch",
            JointId::LHipPitch => "l_hip_pitch",
            JointId::RKnee => "r_knee",
            JointId::LKnee => "l_knee",
            JointId::RAnklePitch => "r_ank_pitch",
            JointId::LAnklePitch => "l_ank_pitch",
            JointId::RAnkleRoll => "r_ank_roll",
            JointId::LAnkleRoll => "l_ank_roll",
            JointId::HeadPan => "head_pan",
            JointId::HeadTilt => "head_tilt",
        }
    }

    /// The joint with this URDF name, if any.
    #[must_use]
    pub fn from_urdf_name(name: &str) -> Option<JointId> {
        Self::ALL.into_iter().find(|j| j.urdf_name() == name)
    }

    /// Whether this is a leg joint (hip, knee or ankle).
    #[must_use]
    pub fn is_leg(self) -> bool {
        Side::BOTH.iter().any(|&s| JointId::leg(s).contains(&self))
    }

    /// The six joints of one leg in chain order: hip yaw, hip roll, hip pitch, knee, ankle pitch,
    /// ankle roll.
    #[must_use]
    pub fn leg(side: Side) -> [JointId; 6] {
        match side {
            Side::Left => [
                JointId::LHipYaw,
                JointId::LHipRoll,
                JointId::LHipPitch,
                JointId::LKnee,
                JointId::LAnklePitch,
                JointId::LAnkleRoll,
            ],
            Side::Right => [
                JointId::RHipYaw,
                JointId::RHipRoll,
                JointId::RHipPitch,
                JointId::RKnee,
                JointId::RAnklePitch,
                JointId::RAnkleRoll,
            ],
        }
    }

    /// The three joints of one arm in chain order: shoulder pitch, shoulder roll, elbow.
    #[must_use]
    pub fn arm(side: Side) -> [JointId; 3] {
        match side {
            Side::Left => [
                JointId::LShoulderPitch,
                JointId::LShoulderRoll,
                JointId::LElbow,
            ],
            Side::Right => [
                JointId::RShoulderPitch,
                JointId::RShoulderRoll,
                JointId::RElbow,
            ],
        }
    }
}

impl std::fmt::Display for JointId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.urdf_name())
    }
}

/// One value per joint, indexed by [`JointId`] (ID order). For angles: rad, servo convention.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Joints<T>(pub [T; 20]);

impl<T> Joints<T> {
    /// Builds the set by calling `f` for every joint in ID order.
    #[must_use]
    pub fn from_fn(mut f: impl FnMut(JointId) -> T) -> Self {
        Joints(std::array::from_fn(|i| f(JointId::ALL[i])))
    }

    /// Applies `f` to every value.
    #[must_use]
    pub fn map<U>(self, f: impl FnMut(T) -> U) -> Joints<U> {
        Joints(self.0.map(f))
    }

    /// `(joint, &value)` pairs in ID order.
    pub fn iter(&self) -> impl Iterator<Item = (JointId, &T)> {
        JointId::ALL.into_iter().zip(self.0.iter())
    }

    /// `(joint, &mut value)` pairs in ID order.
    pub fn iter_mut(&mut self) -> impl Iterator<Item = (JointId, &mut T)> {
        JointId::ALL.into_iter().zip(self.0.iter_mut())
    }
}

impl<T: Copy> Joints<T> {
    /// The same value for every joint.
    #[must_use]
    pub fn splat(value: T) -> Self {
        Joints([value; 20])
    }

    /// The six leg values of `side` in chain order (see [`JointId::leg`]).
    #[must_use]
    pub fn leg(&self, side: Side) -> [T; 6] {
        JointId::leg(side).map(|j| self[j])
    }

    /// Sets the six leg values of `side`, given in chain order (see [`JointId::leg`]).
    pub fn set_leg(&mut self, side: Side, values: [T; 6]) {
        for (j, v) in JointId::leg(side).into_iter().zip(values) {
            self[j] = v;
        }
    }
}

impl<T> Index<JointId> for Joints<T> {
    type Output = T;

    fn index(&self, joint: JointId) -> &T {
        &self.0[joint.index()]
    }
}

impl<T> IndexMut<JointId> for Joints<T> {
    fn index_mut(&mut self, joint: JointId) -> &mut T {
        &mut self.0[joint.index()]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_names_and_indices_round_trip() {
        for (i, j) in JointId::ALL.into_iter().enumerate() {
            assert_eq!(j.index(), i);
            assert_eq!(usize::from(j.dynamixel_id()), i + 1);
            assert_eq!(JointId::from_dynamixel_id(j.dynamixel_id()), Some(j));
            assert_eq!(JointId::from_urdf_name(j.urdf_name()), Some(j));
        }
        assert_eq!(JointId::from_dynamixel_id(0), None);
        assert_eq!(JointId::from_dynamixel_id(21), None);
        assert_eq!(JointId::from_urdf_name("r_wrist"), None);
    }

    #[test]
    fn legs_and_arms_are_on_their_side() {
        for side in Side::BOTH {
            let prefix = if side == Side::Left { "l_" } else { "r_" };
            let all = JointId::leg(side).into_iter().chain(JointId::arm(side));
            assert!(all.into_iter().all(|j| j.urdf_name().starts_with(prefix)));
        }
        assert_eq!(JointId::leg(Side::Right)[3], JointId::RKnee);
    }

    #[test]
    fn container_indexing_and_legs() {
        let mut q = Joints::from_fn(|j| j.index() as f64);
        assert_eq!(q[JointId::HeadTilt], 19.0);
        q.set_leg(Side::Left, [1.0; 6]);
        assert_eq!(q.leg(Side::Left), [1.0; 6]);
        assert_eq!(q[JointId::LKnee], 1.0);
        assert_eq!(q[JointId::RKnee], 12.0);
        let doubled = q.map(|v| 2.0 * v);
        assert_eq!(doubled[JointId::RKnee], 24.0);
        assert_eq!(q.iter().count(), 20);
        assert_eq!(Joints::<f64>::default(), Joints::splat(0.0));
    }
}
