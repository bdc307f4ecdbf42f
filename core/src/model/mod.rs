//! The robot model and kinematics layer: the DARwIn-OP description parsed from URDF, typed joint
//! sets, forward kinematics and whole-body COM, closed-form leg IK and the whole-body posture
//! solver (method.md §2, §3.11).
//!
//! May use: std, nalgebra, serde, urdf-rs (and thiserror for its errors). No I/O except reading
//! the URDF ([`RobotModel::from_urdf_file`]); the shipped model is compiled in
//! ([`RobotModel::darwin_op`]). Nothing here reads a clock, and the per-tick calls
//! ([`RobotModel::forward_kinematics`], [`RobotModel::com`], [`RobotModel::leg_ik`],
//! [`WholeBodySolver::solve`]) do not allocate.
//!
//! Frames: world and foot frames x forward, y left, z up (method.md §2); link frames are the
//! ROBOTIS-OP2 joint frames; transforms are named `a_from_b`. Units: m, rad, kg. Joint angles are
//! in the servo convention: the right-handed rotation about the joint's URDF axis (= the servo's
//! positive direction), so on the real robot goal ticks = 2048 + q·4096/(2π).

mod description;
mod joints;
mod kinematics;
pub mod leg_ik;
mod parts;
mod whole_body;

pub use description::{DARWIN_OP_URDF, RobotModel, SOLE_LINK_NAMES};
pub use joints::{JointId, Joints};
pub use kinematics::LinkPoses;
pub use leg_ik::{LegClamp, LegGeometry, LegSolution, Reach};
pub use parts::{CollisionBox, Link, ModelError, RevoluteJoint, SoleFootprint};
pub use whole_body::{BodyTarget, StandingPosture, UpperBody, WholeBodySolution, WholeBodySolver};
