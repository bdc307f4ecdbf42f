//! The parts a robot description is made of (links, revolute joints, collision boxes) and why a
//! description can fail to load: what the description and the leg IK's geometry share.

use std::path::PathBuf;

use nalgebra::{Isometry3, Matrix3, Point3, Unit, Vector3};

use super::joints::JointId;
use crate::Side;

/// Why a robot description could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// The URDF file could not be read.
    #[error("cannot read URDF file {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The text is not valid URDF.
    #[error("URDF parse error: {0}")]
    Parse(#[source] urdf_rs::UrdfError),
    /// One of the 20 DARwIn-OP joints is not in the URDF.
    #[error("URDF has no joint named `{0}`")]
    MissingJoint(&'static str),
    /// A link the model needs, or one a joint refers to, is not in the URDF.
    #[error("URDF has no link named `{0}`")]
    MissingLink(String),
    /// Two links or two joints share a name.
    #[error("URDF has two elements named `{0}`")]
    DuplicateName(String),
    /// A movable joint that is not one of the 20 DARwIn-OP joints.
    #[error("movable joint `{0}` is not one of the 20 DARwIn-OP joints")]
    UnknownJoint(String),
    /// A joint of a type the model does not support (only revolute and fixed are).
    #[error("joint `{joint}` has type {found}, expected {expected}")]
    JointType {
        joint: String,
        expected: &'static str,
        found: String,
    },
    /// A joint axis that is zero or not finite.
    #[error("joint `{joint}` has an invalid axis {axis:?}")]
    BadAxis { joint: String, axis: [f64; 3] },
    /// Joint limits that are not finite or not ordered.
    #[error("joint `{joint}` has invalid limits [{lower}, {upper}] rad")]
    BadLimits {
        joint: String,
        lower: f64,
        upper: f64,
    },
    /// The links and joints do not form one tree.
    #[error("URDF is not a tree: {0}")]
    NotATree(String),
    /// A link's inertial data is not finite or has a negative mass.
    #[error("link `{link}` has an invalid inertial: {reason}")]
    BadInertial { link: String, reason: String },
    /// A link has collision geometry that is not a box.
    #[error("link `{link}` has {kind} collision geometry; only boxes are supported")]
    UnsupportedGeometry { link: String, kind: &'static str },
    /// A leg violates an assumption of the closed-form leg IK.
    #[error("{side} leg does not fit the closed-form IK: {reason}")]
    LegGeometry { side: Side, reason: String },
}

/// The revolute joint that moves a link relative to its parent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RevoluteJoint {
    /// Which of the 20 joints.
    pub id: JointId,
    /// Unit rotation axis in the joint frame (= child link frame); positive angles turn right-handed
    /// about it (the servo-positive direction).
    pub axis: Unit<Vector3<f64>>,
    /// Lower position limit, rad.
    pub lower: f64,
    /// Upper position limit, rad.
    pub upper: f64,
    /// Maximum torque, N·m (URDF `effort`).
    pub effort: f64,
    /// Maximum speed, rad/s (URDF `velocity`).
    pub velocity: f64,
}

/// The rectangle a sole covers on the ground, in its foot frame, m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SoleFootprint {
    pub x_min: f64,
    pub x_max: f64,
    pub y_min: f64,
    pub y_max: f64,
}

/// A collision (and visual) box of a link.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CollisionBox {
    /// Half the box size along its own x, y, z, m.
    pub half_extents: Vector3<f64>,
    /// Pose of the box centre and axes in the link frame.
    pub link_from_box: Isometry3<f64>,
}

/// One rigid link.
#[derive(Debug, Clone, PartialEq)]
pub struct Link {
    /// URDF link name.
    pub name: String,
    /// Index of the parent link in [`RobotModel::links`]; `None` for the root (the torso).
    pub parent: Option<usize>,
    /// Fixed pose of the joint frame in the parent link frame (the URDF joint origin). With the
    /// joint at zero the link frame is the joint frame. Identity for the root.
    pub parent_from_joint: Isometry3<f64>,
    /// The joint that moves this link (see [`RobotModel::joint`]); `None` for the root and for
    /// fixed joints.
    pub joint: Option<JointId>,
    /// Mass, kg.
    pub mass: f64,
    /// Centre of mass in the link frame, m.
    pub com: Point3<f64>,
    /// Inertia tensor about the centre of mass, axes of the link frame, kg·m².
    pub inertia: Matrix3<f64>,
    /// Collision boxes in the link frame.
    pub collision_boxes: Vec<CollisionBox>,
}
