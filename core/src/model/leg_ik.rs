//! Closed-form 6-DOF leg inverse kinematics (method.md §3.11).
//!
//! # Geometry (checked when the model loads, see [`LegGeometry`])
//! With all joints at zero the leg is straight and, in the torso frame, the joint axes are
//! `ω = s·(z, x, y, y, y, x)` for hip yaw, hip roll, hip pitch, knee, ankle pitch, ankle roll, with
//! servo signs `s = ±1`. The hip axes meet in the hip centre `H`, the ankle axes in the ankle centre
//! `A`, the knee axis crosses the vertical through `H` at `K`, and `H`, `K`, `A` lie on one vertical
//! line: thigh `L1 = |HK|`, calf `L2 = |KA|`. The sole frame sits below `A`: `A = sole + R·a`, with
//! `a = (0, 0, ankle height)` in the sole frame.
//!
//! # Derivation
//! Write `θ = s·q` (rotation about +z, +x, +y), `R0` the sole rotation at zero and `Rf = R·R0ᵀ` for
//! a target sole rotation `R`. Products of exponentials give
//! `Rf = Rz(θ1)·Rx(θ2)·Ry(θ3 + θ4 + θ5)·Rx(θ6)` and
//! `H − A = Rz(θ1)·Rx(θ2)·Ry(θ3)·((0, 0, L1) + Ry(θ4)·(0, 0, L2))`.
//! The hip seen from the ankle in foot axes, `u = Rfᵀ·(H − A)`, is then
//! `u = Rx(−θ6)·w` with `w = Ry(−θ5)·(−L1·sin θ4, 0, L2 + L1·cos θ4)` in the foot's x–z plane, so
//! 1. knee: `|u|² = L1² + L2² + 2·L1·L2·cos θ4`; the knee-forward (human) branch is `θ4 ≥ 0`;
//! 2. ankle roll: `θ6 = atan2(u_y, u_z)` (the branch with the hip above the ankle);
//! 3. ankle pitch: `θ5 = atan2(−L1·sin θ4, L2 + L1·cos θ4) − atan2(u_x, √(u_y² + u_z²))`;
//! 4. hip: `Rz(θ1)·Rx(θ2)·Ry(θ3) = Rf·Rx(−θ6)·Ry(−θ4 − θ5)` is a z-x-y Euler decomposition
//!    (`cos θ2 ≥ 0`, the branch inside the hip roll limits).
//!
//! # Clamping
//! - Reach: if `|u|` is outside what the knee limits allow, the ankle is moved along the line to
//!   the hip onto the nearest reachable distance (the nearest reachable ankle position).
//! - Hip yaw beyond its limits: the target is turned about the vertical through the sole origin
//!   until the yaw is at its limit (a few re-solves), so the foot still lands where asked.
//! - Any remaining angle outside its limits is clamped to the nearer limit.
//!
//! Every case is reported in [`LegClamp`]; the output is always finite and within the limits.

use std::f64::consts::PI;

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, UnitQuaternion, Vector3};

use super::joints::{JointId, Joints};
use super::parts::{Link, ModelError, RevoluteJoint};
use crate::Side;

/// Geometric tolerance of the load-time checks, m (and unitless for axis directions).
const GEOMETRY_TOLERANCE: f64 = 1e-9;

/// Targets farther than this from the torso origin are treated as invalid, m.
const MAX_TARGET_DISTANCE_M: f64 = 1e3;

/// Re-solves allowed to bring the hip yaw onto its limit.
const YAW_PASSES: usize = 3;

/// Whether the ankle target was reachable.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Reach {
    /// Within reach: the ankle lands exactly on target.
    #[default]
    Reachable,
    /// Beyond the straight leg: the ankle was pulled in towards the hip.
    TooFar,
    /// Closer to the hip than the most bent knee allows: the ankle was pushed away from the hip.
    TooClose,
    /// The target was not finite (or absurdly far): the straight leg is returned.
    InvalidTarget,
}

/// What the IK had to change to stay within reach and joint limits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LegClamp {
    /// Reach clamping of the ankle position.
    pub reach: Reach,
    /// Per joint in chain order (hip yaw … ankle roll): the joint hit a limit.
    pub limited: [bool; 6],
}

impl LegClamp {
    /// `true` if anything was clamped, i.e. forward kinematics will not reproduce the target.
    #[must_use]
    pub fn any(&self) -> bool {
        self.reach != Reach::Reachable || self.limited.contains(&true)
    }
}

/// The six leg angles and what was clamped.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LegSolution {
    /// Joint angles in chain order (hip yaw, hip roll, hip pitch, knee, ankle pitch, ankle roll),
    /// rad, servo convention, always within the joint limits.
    pub angles: [f64; 6],
    /// What was clamped to get there.
    pub clamp: LegClamp,
}

/// The leg dimensions and axis data of the closed-form IK, extracted from a [`RobotModel`](super::RobotModel)
/// (frames and lengths at the zero pose; torso frame unless stated).
#[derive(Debug, Clone, PartialEq)]
pub struct LegGeometry {
    /// Which leg.
    pub side: Side,
    /// The leg joints in chain order.
    pub joints: [JointId; 6],
    /// Hip centre (hip yaw, roll and pitch axes intersect here) in the torso frame, m.
    pub hip_in_torso: Point3<f64>,
    /// Hip centre to knee axis, m.
    pub thigh_length: f64,
    /// Knee axis to ankle centre, m.
    pub calf_length: f64,
    /// Ankle centre (ankle pitch and roll axes intersect here) in the sole frame, m; `(0, 0, h)`.
    pub ankle_in_sole: Vector3<f64>,
    /// Rotation of the sole frame in the torso frame with all leg joints at zero.
    pub torso_from_sole_rotation_at_zero: UnitQuaternion<f64>,
    /// `±1` per joint: the zero-pose axis is `sign · (z, x, y, y, y, x)`.
    pub axis_signs: [f64; 6],
    /// `(lower, upper)` limits per joint in chain order, rad.
    pub limits: [(f64, f64); 6],
    /// Knee bend `θ4 = sign·q` allowed by the limits on the knee-forward branch, rad, in `[0, π]`.
    pub knee_bend_range: (f64, f64),
}

impl LegGeometry {
    /// Extracts and checks the leg of `side` from the links of a model.
    pub(crate) fn from_chain(
        side: Side,
        links: &[Link],
        joints: &Joints<RevoluteJoint>,
        joint_links: &Joints<usize>,
        sole_link: usize,
    ) -> Result<LegGeometry, ModelError> {
        let ids = JointId::leg(side);
        let fail = |reason: String| ModelError::LegGeometry { side, reason };
        let mut torso_from_joint = [Isometry3::identity(); 6];
        let mut parent = 0;
        let mut torso_from_parent = Isometry3::identity();
        for (k, id) in ids.into_iter().enumerate() {
            let link = joint_links[id];
            if links[link].parent != Some(parent) {
                return Err(fail(format!(
                    "joint `{id}` must move a child of `{}`",
                    links[parent].name
                )));
            }
            torso_from_joint[k] = torso_from_parent * links[link].parent_from_joint;
            torso_from_parent = torso_from_joint[k];
            parent = link;
        }
        let sole = &links[sole_link];
        if sole.parent != Some(parent) || sole.joint.is_some() {
            return Err(fail(format!(
                "`{}` must be fixed to `{}`",
                sole.name, links[parent].name
            )));
        }
        let torso_from_sole = torso_from_parent * sole.parent_from_joint;

        let expected = [
            Vector3::z(),
            Vector3::x(),
            Vector3::y(),
            Vector3::y(),
            Vector3::y(),
            Vector3::x(),
        ];
        let mut axis_signs = [0.0; 6];
        for k in 0..6 {
            let axis = torso_from_joint[k].rotation * joints[ids[k]].axis.into_inner();
            let sign = axis.dot(&expected[k]).signum();
            if (axis - sign * expected[k]).norm() > GEOMETRY_TOLERANCE {
                return Err(fail(format!(
                    "joint `{}` has the zero-pose axis {:?} in the torso frame; expected ±{:?} \
                     (hip yaw z, hip roll x, hip pitch y, knee y, ankle pitch y, ankle roll x)",
                    ids[k],
                    axis.as_slice(),
                    expected[k].as_slice()
                )));
            }
            axis_signs[k] = sign;
        }

        let point = |k: usize| Point3::from(torso_from_joint[k].translation.vector);
        let hip = intersect_lines(&point(1), &Vector3::x(), &point(2), &Vector3::y())
            .ok_or_else(|| fail("the hip roll and hip pitch axes do not intersect".to_owned()))?;
        if distance_to_line(&hip, &point(0), &Vector3::z()) > GEOMETRY_TOLERANCE {
            return Err(fail(
                "the hip yaw axis does not pass through the hip roll/pitch intersection".to_owned(),
            ));
        }
        let ankle = intersect_lines(&point(4), &Vector3::y(), &point(5), &Vector3::x())
            .ok_or_else(|| {
                fail("the ankle pitch and ankle roll axes do not intersect".to_owned())
            })?;
        let knee = point(3) + (hip.y - point(3).y) * Vector3::y();
        let off_vertical = [knee.x - hip.x, ankle.x - hip.x, ankle.y - hip.y];
        if off_vertical.iter().any(|d| d.abs() > GEOMETRY_TOLERANCE) {
            return Err(fail(
                "hip centre, knee axis and ankle centre must lie on one vertical line at the zero pose"
                    .to_owned(),
            ));
        }
        let thigh_length = hip.z - knee.z;
        let calf_length = knee.z - ankle.z;
        if thigh_length <= GEOMETRY_TOLERANCE || calf_length <= GEOMETRY_TOLERANCE {
            return Err(fail("the knee must lie between hip and ankle".to_owned()));
        }

        let rotation_at_zero = torso_from_sole.rotation;
        let ankle_in_sole =
            rotation_at_zero.inverse() * (ankle - Point3::from(torso_from_sole.translation.vector));
        if ankle_in_sole.x.abs() > GEOMETRY_TOLERANCE
            || ankle_in_sole.y.abs() > GEOMETRY_TOLERANCE
            || ankle_in_sole.z <= 0.0
        {
            return Err(fail(format!(
                "`{}` must lie directly below the ankle centre (method.md §2 foot frame)",
                sole.name
            )));
        }

        let limits = ids.map(|j| (joints[j].lower, joints[j].upper));
        let (a, b) = (axis_signs[3] * limits[3].0, axis_signs[3] * limits[3].1);
        let knee_bend_range = (a.min(b).max(0.0), a.max(b).min(PI));
        if knee_bend_range.0 >= knee_bend_range.1 {
            return Err(fail(
                "the knee limits allow no forward knee bend".to_owned(),
            ));
        }
        Ok(LegGeometry {
            side,
            joints: ids,
            hip_in_torso: hip,
            thigh_length,
            calf_length,
            ankle_in_sole,
            torso_from_sole_rotation_at_zero: rotation_at_zero,
            axis_signs,
            limits,
            knee_bend_range,
        })
    }

    /// Height of the ankle centre above the sole, m.
    #[must_use]
    pub fn ankle_height(&self) -> f64 {
        self.ankle_in_sole.z
    }

    /// `(min, max)` distance between hip centre and ankle centre the knee limits allow, m.
    #[must_use]
    pub fn reach_range(&self) -> (f64, f64) {
        let (l1, l2) = (self.thigh_length, self.calf_length);
        let distance = |bend: f64| (l1 * l1 + l2 * l2 + 2.0 * l1 * l2 * bend.cos()).sqrt();
        (
            distance(self.knee_bend_range.1),
            distance(self.knee_bend_range.0),
        )
    }

    /// Solves the leg for the desired pose of the sole frame in the torso frame.
    ///
    /// Returns the angles (rad, servo convention, chain order) within the joint limits and what had
    /// to be clamped (see the module doc). Never panics, never returns NaN, does not allocate.
    #[must_use]
    pub fn solve(&self, torso_from_sole: &Isometry3<f64>) -> LegSolution {
        let position = torso_from_sole.translation.vector;
        let mut coordinates = position
            .iter()
            .chain(torso_from_sole.rotation.coords.iter());
        let valid = coordinates.all(|c| c.is_finite()) && position.norm() < MAX_TARGET_DISTANCE_M;
        if !valid {
            return self.invalid_target();
        }
        let mut rotation = *torso_from_sole.rotation.to_rotation_matrix().matrix();
        let mut limited = [false; 6];
        let (mut theta, mut reach) = self.solve_unlimited(&rotation, &position);
        for _ in 0..YAW_PASSES {
            let (lower, upper) = self.limits[0];
            let yaw = self.axis_signs[0] * theta[0];
            let clamped = clamp_circular(yaw, lower, upper);
            if clamped == yaw {
                break;
            }
            limited[0] = true;
            let turn = self.axis_signs[0] * wrap_angle(clamped - yaw);
            rotation = rotation_z(turn) * rotation;
            (theta, reach) = self.solve_unlimited(&rotation, &position);
        }
        let mut angles = [0.0; 6];
        for k in 0..6 {
            let raw = self.axis_signs[k] * theta[k];
            angles[k] = clamp_circular(raw, self.limits[k].0, self.limits[k].1);
            limited[k] |= angles[k] != raw;
        }
        LegSolution {
            angles,
            clamp: LegClamp { reach, limited },
        }
    }

    /// Ankle levelling: the ankle pitch (servo convention, rad, within its limits) that gives the
    /// sole's x axis the slope `commanded` (chain order, rad) gives it, when the hip yaw, hip roll,
    /// hip pitch and knee are at `actual` instead and the torso has the attitude `measured` where
    /// the command assumed `assumed` (torso-to-world rotations; their yaw drops out).
    ///
    /// From the module doc's `Rf = Rz(θ1)·Rx(θ2)·Ry(θ3 + θ4 + θ5)·Rx(θ6)` and the sole rotation
    /// `R = Rf·R0`: the sole's x axis is `R_torso·Rz(θ1)·Rx(θ2)·Ry(β)·v`, `β = θ3 + θ4 + θ5`,
    /// `v = Rx(θ6)·R0·x̂`. Its slope (world z component) with the actual hip and torso is
    /// `g·Ry(β)·v`, `g = (R_measured·Rz(θ1')·Rx(θ2'))ᵀ·ẑ` the up direction in the hip's frame, which
    /// is `A·cos β + B·sin β + g_y·v_y` with `A = g_x·v_x + g_z·v_z`, `B = g_x·v_z − g_z·v_x`.
    /// Setting it to the commanded slope `C` gives `β = φ ± acos((C − g_y·v_y)/ρ)`,
    /// `φ = atan2(B, A)`, `ρ = √(A² + B²)`; the root nearer the commanded `β` is kept (a slope out
    /// of reach takes the nearest), and `θ5 = β − θ3' − θ4'`. The roll of the sole is the ankle
    /// roll's business and is left as commanded.
    #[must_use]
    pub fn levelled_ankle_pitch(
        &self,
        commanded: &[f64; 6],
        actual: &[f64; 6],
        assumed: &Rotation3<f64>,
        measured: &Rotation3<f64>,
    ) -> f64 {
        let theta = |q: &[f64; 6], k: usize| self.axis_signs[k] * q[k];
        let beta_commanded = theta(commanded, 2) + theta(commanded, 3) + theta(commanded, 4);
        let r0 = self.torso_from_sole_rotation_at_zero.to_rotation_matrix();
        let x_at_zero = r0.matrix() * Vector3::x();
        let sole_x = rotation_z(theta(commanded, 0))
            * rotation_x(theta(commanded, 1))
            * rotation_y(beta_commanded)
            * rotation_x(theta(commanded, 5))
            * x_at_zero;
        let slope = (assumed.matrix() * sole_x).z;
        let hip = rotation_z(theta(actual, 0)) * rotation_x(theta(actual, 1));
        let g = hip.transpose() * measured.matrix().transpose() * Vector3::z();
        let v = rotation_x(theta(commanded, 5)) * x_at_zero;
        let a = g.x * v.x + g.z * v.z;
        let b = g.x * v.z - g.z * v.x;
        let rho = a.hypot(b);
        let beta = if rho > 1e-12 {
            let phi = b.atan2(a);
            let spread = ((slope - g.y * v.y) / rho).clamp(-1.0, 1.0).acos();
            let (plus, minus) = (phi + spread, phi - spread);
            let near = |x: f64| wrap_angle(x - beta_commanded).abs();
            if near(plus) <= near(minus) {
                plus
            } else {
                minus
            }
        } else {
            beta_commanded
        };
        let ankle = wrap_angle(beta - theta(actual, 2) - theta(actual, 3));
        let (lower, upper) = self.limits[4];
        clamp_circular(self.axis_signs[4] * ankle, lower, upper)
    }

    /// The straight leg (clamped into the limits), flagged as an invalid target.
    fn invalid_target(&self) -> LegSolution {
        LegSolution {
            angles: self
                .limits
                .map(|(lower, upper)| 0.0_f64.clamp(lower, upper)),
            clamp: LegClamp {
                reach: Reach::InvalidTarget,
                limited: [false; 6],
            },
        }
    }

    /// The closed-form solution without joint limits (only the knee range limits the reach):
    /// `θ = sign·q` per joint in chain order, and the reach clamping applied.
    fn solve_unlimited(
        &self,
        rotation: &Matrix3<f64>,
        position: &Vector3<f64>,
    ) -> ([f64; 6], Reach) {
        let foot_axes = rotation
            * self
                .torso_from_sole_rotation_at_zero
                .to_rotation_matrix()
                .matrix()
                .transpose();
        let ankle = position + rotation * self.ankle_in_sole;
        let (u, reach) =
            self.clamp_reach(foot_axes.transpose() * (self.hip_in_torso.coords - ankle));
        let (l1, l2) = (self.thigh_length, self.calf_length);
        let cos_knee = (u.norm_squared() - l1 * l1 - l2 * l2) / (2.0 * l1 * l2);
        let knee = cos_knee
            .clamp(-1.0, 1.0)
            .acos()
            .clamp(self.knee_bend_range.0, self.knee_bend_range.1);
        let ankle_roll = u.y.atan2(u.z);
        let ankle_pitch =
            wrap_angle((-l1 * knee.sin()).atan2(l2 + l1 * knee.cos()) - u.x.atan2(u.y.hypot(u.z)));
        let hip = foot_axes * rotation_x(-ankle_roll) * rotation_y(-knee - ankle_pitch);
        let hip_yaw = (-hip[(0, 1)]).atan2(hip[(1, 1)]);
        let hip_roll = hip[(2, 1)].atan2(hip[(0, 1)].hypot(hip[(1, 1)]));
        let hip_pitch = (-hip[(2, 0)]).atan2(hip[(2, 2)]);
        (
            [hip_yaw, hip_roll, hip_pitch, knee, ankle_pitch, ankle_roll],
            reach,
        )
    }

    /// Moves the hip-from-ankle vector `u` (foot axes, m) radially into the reach range.
    fn clamp_reach(&self, u: Vector3<f64>) -> (Vector3<f64>, Reach) {
        let (min, max) = self.reach_range();
        let distance = u.norm();
        if distance > max {
            (u * (max / distance), Reach::TooFar)
        } else if distance >= min {
            (u, Reach::Reachable)
        } else if distance > 1e-12 {
            (u * (min / distance), Reach::TooClose)
        } else {
            (Vector3::new(0.0, 0.0, min), Reach::TooClose)
        }
    }
}

/// Wraps an angle into `(−π, π]`, rad.
fn wrap_angle(angle: f64) -> f64 {
    let wrapped = (angle + PI).rem_euclid(2.0 * PI) - PI;
    if wrapped == -PI { PI } else { wrapped }
}

/// Clamps `angle` into `[lower, upper]`, choosing the limit nearer on the circle, rad.
fn clamp_circular(angle: f64, lower: f64, upper: f64) -> f64 {
    if (lower..=upper).contains(&angle) {
        angle
    } else if wrap_angle(angle - lower).abs() <= wrap_angle(angle - upper).abs() {
        lower
    } else {
        upper
    }
}

fn rotation_x(angle: f64) -> Matrix3<f64> {
    *Rotation3::from_axis_angle(&Vector3::x_axis(), angle).matrix()
}

fn rotation_y(angle: f64) -> Matrix3<f64> {
    *Rotation3::from_axis_angle(&Vector3::y_axis(), angle).matrix()
}

fn rotation_z(angle: f64) -> Matrix3<f64> {
    *Rotation3::from_axis_angle(&Vector3::z_axis(), angle).matrix()
}

/// Intersection of the lines `p1 + t·d1` and `p2 + s·d2` (unit, non-parallel directions), if they
/// pass within [`GEOMETRY_TOLERANCE`] of each other.
fn intersect_lines(
    p1: &Point3<f64>,
    d1: &Vector3<f64>,
    p2: &Point3<f64>,
    d2: &Vector3<f64>,
) -> Option<Point3<f64>> {
    let w = p1 - p2;
    let b = d1.dot(d2);
    let denominator = 1.0 - b * b;
    if denominator < GEOMETRY_TOLERANCE {
        return None;
    }
    let (d, e) = (d1.dot(&w), d2.dot(&w));
    let on_1 = p1 + d1 * ((b * e - d) / denominator);
    let on_2 = p2 + d2 * ((e - b * d) / denominator);
    ((on_1 - on_2).norm() <= GEOMETRY_TOLERANCE).then(|| nalgebra::center(&on_1, &on_2))
}

/// Distance of `point` from the line `origin + t·direction` (unit direction), m.
fn distance_to_line(point: &Point3<f64>, origin: &Point3<f64>, direction: &Vector3<f64>) -> f64 {
    let offset = point - origin;
    (offset - direction * direction.dot(&offset)).norm()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_and_circular_clamp() {
        assert!((wrap_angle(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(-0.5) + 0.5).abs() < 1e-15);
        assert_eq!(clamp_circular(0.2, -1.0, 1.0), 0.2);
        assert_eq!(clamp_circular(1.5, -1.0, 1.0), 1.0);
        // −3.0 rad is 2.28 rad from 1.0 across ±π but 2.0 rad from −1.0.
        assert_eq!(clamp_circular(-3.0, -1.0, 1.0), -1.0);
        // 3.0 rad: 2.0 from 1.0, 2.28 from −1.0 across ±π.
        assert_eq!(clamp_circular(3.0, -1.0, 1.0), 1.0);
        // Nearer across ±π: −3.0 is 1.28 from 2.0 (via π), 2.5 from −0.5.
        assert_eq!(clamp_circular(-3.0, -0.5, 2.0), 2.0);
    }

    #[test]
    fn line_intersection() {
        let hit = intersect_lines(
            &Point3::new(0.0, 1.0, 2.0),
            &Vector3::x(),
            &Point3::new(3.0, 0.0, 2.0),
            &Vector3::y(),
        );
        assert_eq!(hit, Some(Point3::new(3.0, 1.0, 2.0)));
        let miss = intersect_lines(
            &Point3::new(0.0, 1.0, 2.0),
            &Vector3::x(),
            &Point3::new(3.0, 0.0, 2.1),
            &Vector3::y(),
        );
        assert_eq!(miss, None);
        let d = distance_to_line(
            &Point3::new(1.0, 2.0, 3.0),
            &Point3::origin(),
            &Vector3::z(),
        );
        assert!((d - 5.0_f64.sqrt()).abs() < 1e-15);
    }
}
