//! The robot description: links, joints, masses and collision boxes parsed from URDF.
//!
//! [`RobotModel`] keeps the links in topological order (root first, every parent before its
//! children), each with its parent index, the fixed pose of its joint frame in the parent link
//! frame, the joint axis and limits, and the inertial data. At load time it also extracts the leg
//! dimensions of the closed-form leg IK and checks the IK's geometric assumptions (see
//! [`LegGeometry`]), so a model that loads can always be solved in closed form.

use std::collections::HashMap;
use std::path::Path;

use nalgebra::{Isometry3, Matrix3, Point3, Translation3, Unit, UnitQuaternion, Vector3};

use super::joints::{JointId, Joints};
use super::leg_ik::{LegGeometry, LegSolution};
use super::parts::{CollisionBox, Link, ModelError, RevoluteJoint, SoleFootprint};
use crate::Side;

/// The shipped DARwIn-OP description (`assets/robot/darwin-op.urdf`), compiled in.
pub const DARWIN_OP_URDF: &str = include_str!("../../../assets/robot/darwin-op.urdf");

/// Name of the foot-frame link of each side (method.md §2: origin at the ankle axis projected onto the
/// sole, x along the foot, z up), indexed by [`Side::index`].
pub const SOLE_LINK_NAMES: [&str; 2] = ["l_sole", "r_sole"];

/// A parsed, checked robot description.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotModel {
    name: String,
    links: Vec<Link>,
    joints: Joints<RevoluteJoint>,
    joint_links: Joints<usize>,
    sole_links: [usize; 2],
    legs: [LegGeometry; 2],
    total_mass: f64,
}

impl RobotModel {
    /// The shipped DARwIn-OP model (parsed from the compiled-in [`DARWIN_OP_URDF`], so it does not
    /// depend on the working directory).
    ///
    /// # Errors
    /// Only if the shipped file is broken (a test makes sure it is not).
    pub fn darwin_op() -> Result<RobotModel, ModelError> {
        Self::from_urdf_str(DARWIN_OP_URDF)
    }

    /// This model with the torso's (root link's) centre of mass moved by `offset`, torso frame,
    /// m: a calibration ([`crate::config::ModelConfig`]).
    #[must_use]
    pub fn with_torso_com_offset(mut self, offset: [f64; 3]) -> RobotModel {
        if let Some(torso) = self.links.iter_mut().find(|l| l.parent.is_none()) {
            torso.com += nalgebra::Vector3::from(offset);
        }
        self
    }

    /// Reads and parses a URDF file.
    ///
    /// # Errors
    /// [`ModelError::Io`] if the file cannot be read, else as [`RobotModel::from_urdf_str`].
    pub fn from_urdf_file(path: impl AsRef<Path>) -> Result<RobotModel, ModelError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| ModelError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_urdf_str(&text)
    }

    /// Parses URDF text and checks it: one tree of links, the 20 DARwIn-OP revolute joints with
    /// valid axes and limits (other joints must be fixed), box-only collision geometry, the
    /// `l_sole`/`r_sole` foot frames, and legs that fit the closed-form IK.
    ///
    /// # Errors
    /// A [`ModelError`] naming the first problem found.
    pub fn from_urdf_str(urdf: &str) -> Result<RobotModel, ModelError> {
        let robot = urdf_rs::read_from_string(urdf).map_err(ModelError::Parse)?;
        Self::from_urdf_robot(&robot)
    }

    fn from_urdf_robot(robot: &urdf_rs::Robot) -> Result<RobotModel, ModelError> {
        let tree = Tree::new(robot)?;
        let mut new_index = vec![0; robot.links.len()];
        for (new, &old) in tree.order.iter().enumerate() {
            new_index[old] = new;
        }
        let mut links = Vec::with_capacity(tree.order.len());
        let mut revolute: Vec<(RevoluteJoint, usize)> = Vec::with_capacity(JointId::COUNT);
        for &old in &tree.order {
            let (parent, parent_from_joint, joint) = match tree.parent_joint[old] {
                None => (None, Isometry3::identity(), None),
                Some((joint, parent)) => {
                    let joint = &robot.joints[joint];
                    let origin = isometry_from_urdf(&joint.origin);
                    (Some(new_index[parent]), origin, revolute_joint(joint)?)
                }
            };
            if let Some(joint) = joint {
                revolute.push((joint, links.len()));
            }
            let urdf_link = &robot.links[old];
            let (mass, com, inertia) = inertial(urdf_link)?;
            let collision_boxes = urdf_link
                .collision
                .iter()
                .map(|c| collision_box(&urdf_link.name, c))
                .collect::<Result<_, _>>()?;
            links.push(Link {
                name: urdf_link.name.clone(),
                parent,
                parent_from_joint,
                joint: joint.map(|j| j.id),
                mass,
                com,
                inertia,
                collision_boxes,
            });
        }
        // Joint names are unique (checked by `Tree`), so sorted by ID every joint sits at its index.
        revolute.sort_by_key(|(joint, _)| joint.id);
        for j in JointId::ALL {
            if revolute.get(j.index()).map(|(joint, _)| joint.id) != Some(j) {
                return Err(ModelError::MissingJoint(j.urdf_name()));
            }
        }
        let joints = Joints::from_fn(|j| revolute[j.index()].0);
        let joint_links = Joints::from_fn(|j| revolute[j.index()].1);
        let find = |name: &str| {
            links
                .iter()
                .position(|l: &Link| l.name == name)
                .ok_or_else(|| ModelError::MissingLink(name.to_owned()))
        };
        let sole_links = [find(SOLE_LINK_NAMES[0])?, find(SOLE_LINK_NAMES[1])?];
        let total_mass: f64 = links.iter().map(|l| l.mass).sum();
        if total_mass <= 0.0 {
            return Err(ModelError::BadInertial {
                link: links[0].name.clone(),
                reason: "the robot has no mass".to_owned(),
            });
        }
        let leg = |side: Side| {
            LegGeometry::from_chain(
                side,
                &links,
                &joints,
                &joint_links,
                sole_links[side.index()],
            )
        };
        let legs = [leg(Side::Left)?, leg(Side::Right)?];
        Ok(RobotModel {
            name: robot.name.clone(),
            links,
            joint_links,
            sole_links,
            joints,
            legs,
            total_mass,
        })
    }

    /// The URDF robot name.
    #[must_use]
    pub fn name(&self) -> &str {
        &self.name
    }

    /// All links in topological order; index 0 is the root (the torso, `body_link`).
    #[must_use]
    pub fn links(&self) -> &[Link] {
        &self.links
    }

    /// Link names in the order of [`RobotModel::links`].
    pub fn link_names(&self) -> impl Iterator<Item = &str> {
        self.links.iter().map(|l| l.name.as_str())
    }

    /// Index in [`RobotModel::links`] of the link with this name.
    #[must_use]
    pub fn link_index(&self, name: &str) -> Option<usize> {
        self.links.iter().position(|l| l.name == name)
    }

    /// Index in [`RobotModel::links`] of the link that `joint` moves.
    #[must_use]
    pub fn joint_link(&self, joint: JointId) -> usize {
        self.joint_links[joint]
    }

    /// Index in [`RobotModel::links`] of the foot frame (`l_sole` / `r_sole`) of `side`.
    #[must_use]
    pub fn sole_link(&self, side: Side) -> usize {
        self.sole_links[side.index()]
    }

    /// The outline of `side`'s sole in its foot frame: the footprint (x and y extent) of the
    /// collision boxes of the link that carries the sole frame (the ankle-roll link). `None` if
    /// that link has no box.
    #[must_use]
    pub fn sole_footprint(&self, side: Side) -> Option<SoleFootprint> {
        let sole = &self.links[self.sole_link(side)];
        let parent = &self.links[sole.parent?];
        let sole_from_parent = sole.parent_from_joint.inverse();
        let mut outline: Option<SoleFootprint> = None;
        for b in &parent.collision_boxes {
            let h = b.half_extents;
            for corner in 0..8 {
                let sx = if corner & 1 == 0 { -h.x } else { h.x };
                let sy = if corner & 2 == 0 { -h.y } else { h.y };
                let sz = if corner & 4 == 0 { -h.z } else { h.z };
                let p = sole_from_parent * b.link_from_box * Point3::new(sx, sy, sz);
                let o = outline.get_or_insert(SoleFootprint {
                    x_min: p.x,
                    x_max: p.x,
                    y_min: p.y,
                    y_max: p.y,
                });
                o.x_min = o.x_min.min(p.x);
                o.x_max = o.x_max.max(p.x);
                o.y_min = o.y_min.min(p.y);
                o.y_max = o.y_max.max(p.y);
            }
        }
        outline
    }

    /// The revolute joint data of `joint`.
    #[must_use]
    pub fn joint(&self, joint: JointId) -> &RevoluteJoint {
        &self.joints[joint]
    }

    /// `(lower, upper)` position limits of `joint`, rad.
    #[must_use]
    pub fn joint_limits(&self, joint: JointId) -> (f64, f64) {
        let j = self.joint(joint);
        (j.lower, j.upper)
    }

    /// Sum of all link masses, kg.
    #[must_use]
    pub fn total_mass(&self) -> f64 {
        self.total_mass
    }

    /// The leg dimensions and IK data of `side`, extracted from the links.
    #[must_use]
    pub fn leg(&self, side: Side) -> &LegGeometry {
        &self.legs[side.index()]
    }

    /// Clamps every angle of `q` into its joint limits (rad).
    #[must_use]
    pub fn clamp_to_limits(&self, q: &Joints<f64>) -> Joints<f64> {
        Joints::from_fn(|j| {
            let (lower, upper) = self.joint_limits(j);
            q[j].clamp(lower, upper)
        })
    }
}

/// The link tree of a URDF, in `robot.links` / `robot.joints` indices.
struct Tree {
    /// Link indices root first, every parent before its children.
    order: Vec<usize>,
    /// For every link, its parent joint and parent link (`None` for the root).
    parent_joint: Vec<Option<(usize, usize)>>,
}

impl Tree {
    fn new(robot: &urdf_rs::Robot) -> Result<Tree, ModelError> {
        let index = link_name_index(robot)?;
        let mut joint_names = HashMap::with_capacity(robot.joints.len());
        let mut children: Vec<Vec<usize>> = vec![Vec::new(); robot.links.len()];
        let mut parent_joint = vec![None; robot.links.len()];
        for (j, joint) in robot.joints.iter().enumerate() {
            if joint_names.insert(joint.name.as_str(), j).is_some() {
                return Err(ModelError::DuplicateName(joint.name.clone()));
            }
            let parent = lookup(&index, &joint.parent.link)?;
            let child = lookup(&index, &joint.child.link)?;
            if parent_joint[child].replace((j, parent)).is_some() {
                return Err(ModelError::NotATree(format!(
                    "link `{}` is the child of more than one joint",
                    joint.child.link
                )));
            }
            children[parent].push(child);
        }
        let roots: Vec<usize> = (0..robot.links.len())
            .filter(|&i| parent_joint[i].is_none())
            .collect();
        let &[root] = roots.as_slice() else {
            let names: Vec<&str> = roots
                .iter()
                .map(|&i| robot.links[i].name.as_str())
                .collect();
            return Err(ModelError::NotATree(format!(
                "expected exactly one root link, found {names:?}"
            )));
        };
        let mut order = vec![root];
        let mut next = 0;
        while next < order.len() {
            order.extend_from_slice(&children[order[next]]);
            next += 1;
        }
        if order.len() != robot.links.len() {
            return Err(ModelError::NotATree(
                "some links are not connected to the root (a cycle of joints)".to_owned(),
            ));
        }
        Ok(Tree {
            order,
            parent_joint,
        })
    }
}

fn link_name_index(robot: &urdf_rs::Robot) -> Result<HashMap<&str, usize>, ModelError> {
    let mut index = HashMap::with_capacity(robot.links.len());
    for (i, link) in robot.links.iter().enumerate() {
        if index.insert(link.name.as_str(), i).is_some() {
            return Err(ModelError::DuplicateName(link.name.clone()));
        }
    }
    Ok(index)
}

fn lookup(index: &HashMap<&str, usize>, name: &str) -> Result<usize, ModelError> {
    index
        .get(name)
        .copied()
        .ok_or_else(|| ModelError::MissingLink(name.to_owned()))
}

/// The URDF pose (xyz, fixed-axis rpy: R = Rz(yaw)·Ry(pitch)·Rx(roll)) as an isometry.
fn isometry_from_urdf(pose: &urdf_rs::Pose) -> Isometry3<f64> {
    let [x, y, z] = pose.xyz.0;
    let [roll, pitch, yaw] = pose.rpy.0;
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(roll, pitch, yaw),
    )
}

/// `Some` for one of the 20 revolute joints, `None` for a fixed joint, an error otherwise.
fn revolute_joint(joint: &urdf_rs::Joint) -> Result<Option<RevoluteJoint>, ModelError> {
    match joint.joint_type {
        urdf_rs::JointType::Fixed => return Ok(None),
        urdf_rs::JointType::Revolute => {}
        ref other => {
            return Err(ModelError::JointType {
                joint: joint.name.clone(),
                expected: "revolute or fixed",
                found: format!("{other:?}").to_lowercase(),
            });
        }
    }
    let id = JointId::from_urdf_name(&joint.name)
        .ok_or_else(|| ModelError::UnknownJoint(joint.name.clone()))?;
    let xyz = joint.axis.xyz.0;
    let axis = Vector3::from(xyz);
    let axis = Unit::try_new(axis, 1e-9)
        .filter(|_| axis.iter().all(|c| c.is_finite()))
        .ok_or_else(|| ModelError::BadAxis {
            joint: joint.name.clone(),
            axis: xyz,
        })?;
    let limit = &joint.limit;
    if !(limit.lower.is_finite() && limit.upper.is_finite() && limit.lower <= limit.upper) {
        return Err(ModelError::BadLimits {
            joint: joint.name.clone(),
            lower: limit.lower,
            upper: limit.upper,
        });
    }
    Ok(Some(RevoluteJoint {
        id,
        axis,
        lower: limit.lower,
        upper: limit.upper,
        effort: limit.effort,
        velocity: limit.velocity,
    }))
}

/// Mass (kg), CoM in the link frame (m) and inertia about the CoM in link-frame axes (kg·m²).
fn inertial(link: &urdf_rs::Link) -> Result<(f64, Point3<f64>, Matrix3<f64>), ModelError> {
    let inertial = &link.inertial;
    let link_from_inertial = isometry_from_urdf(&inertial.origin);
    let i = &inertial.inertia;
    let in_inertial_axes = Matrix3::new(
        i.ixx, i.ixy, i.ixz, //
        i.ixy, i.iyy, i.iyz, //
        i.ixz, i.iyz, i.izz,
    );
    let rotation = link_from_inertial.rotation.to_rotation_matrix();
    let inertia = rotation.matrix() * in_inertial_axes * rotation.matrix().transpose();
    let com = Point3::from(link_from_inertial.translation.vector);
    let mass = inertial.mass.value;
    let bad = |reason: &str| ModelError::BadInertial {
        link: link.name.clone(),
        reason: reason.to_owned(),
    };
    if !(mass.is_finite() && mass >= 0.0) {
        return Err(bad("mass must be finite and not negative"));
    }
    if !(com.iter().all(|c| c.is_finite()) && inertia.iter().all(|c| c.is_finite())) {
        return Err(bad("origin and inertia must be finite"));
    }
    Ok((mass, com, inertia))
}

fn collision_box(link: &str, collision: &urdf_rs::Collision) -> Result<CollisionBox, ModelError> {
    let unsupported = |kind| ModelError::UnsupportedGeometry {
        link: link.to_owned(),
        kind,
    };
    match &collision.geometry {
        urdf_rs::Geometry::Box { size } => Ok(CollisionBox {
            half_extents: Vector3::from(size.0) / 2.0,
            link_from_box: isometry_from_urdf(&collision.origin),
        }),
        urdf_rs::Geometry::Cylinder { .. } => Err(unsupported("cylinder")),
        urdf_rs::Geometry::Capsule { .. } => Err(unsupported("capsule")),
        urdf_rs::Geometry::Sphere { .. } => Err(unsupported("sphere")),
        urdf_rs::Geometry::Mesh { .. } => Err(unsupported("mesh")),
    }
}

impl RobotModel {
    /// Closed-form leg IK for `side`: the angles (chain order, rad, servo convention) that put the
    /// sole frame at `torso_from_sole`, clamped as described in the [module doc](self).
    #[must_use]
    pub fn leg_ik(&self, side: Side, torso_from_sole: &Isometry3<f64>) -> LegSolution {
        self.leg(side).solve(torso_from_sole)
    }
}
