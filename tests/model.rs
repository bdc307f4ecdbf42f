//! The robot model layer against the facts of `reference/darwin-op.md`: the shipped URDF, forward
//! kinematics, the closed-form leg IK and the whole-body COM solver.

use std::f64::consts::PI;

use capwalk::Side;
use capwalk::model::{
    BodyTarget, DARWIN_OP_URDF, JointId, Joints, ModelError, Reach, RobotModel, UpperBody,
    WholeBodySolver,
};
use nalgebra::{Isometry3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use proptest::prelude::*;

fn model() -> RobotModel {
    RobotModel::darwin_op().expect("the shipped URDF loads")
}

/// Pose from a position (m) and fixed-axis roll, pitch, yaw (rad).
fn pose(x: f64, y: f64, z: f64, roll: f64, pitch: f64, yaw: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(roll, pitch, yaw),
    )
}

/// Largest position (m) and rotation-matrix entry difference of two poses.
fn pose_error(a: &Isometry3<f64>, b: &Isometry3<f64>) -> (f64, f64) {
    let position = (a.translation.vector - b.translation.vector).norm();
    let rotation = (a.rotation.to_rotation_matrix().matrix()
        - b.rotation.to_rotation_matrix().matrix())
    .amax();
    (position, rotation)
}

/// Forward kinematics of one leg from the torso (at the origin): `torso_from_sole`.
fn leg_fk(model: &RobotModel, side: Side, angles: [f64; 6]) -> Isometry3<f64> {
    let mut q = Joints::default();
    q.set_leg(side, angles);
    let mut poses = model.link_poses();
    model.forward_kinematics(&Isometry3::identity(), &q, &mut poses);
    model.sole_pose(side, &poses)
}

fn assert_within_limits(model: &RobotModel, side: Side, angles: &[f64; 6]) {
    for (j, q) in JointId::leg(side).into_iter().zip(angles) {
        let (lower, upper) = model.joint_limits(j);
        assert!(q.is_finite(), "{j}: {q}");
        assert!(
            (lower..=upper).contains(q),
            "{j}: {q} outside [{lower}, {upper}]"
        );
    }
}

// ---------------------------------------------------------------------------------------------
// The description

/// darwin-op.md §1.4: (joint, URDF name, Dynamixel ID, FW limits in degrees; none = ±180).
const JOINT_TABLE: [(JointId, &str, u8, f64, f64); 20] = [
    (JointId::RShoulderPitch, "r_sho_pitch", 1, -180.0, 180.0),
    (JointId::LShoulderPitch, "l_sho_pitch", 2, -180.0, 180.0),
    (JointId::RShoulderRoll, "r_sho_roll", 3, -75.0, 135.0),
    (JointId::LShoulderRoll, "l_sho_roll", 4, -135.0, 75.0),
    (JointId::RElbow, "r_el", 5, -95.0, 70.0),
    (JointId::LElbow, "l_el", 6, -70.0, 95.0),
    (JointId::RHipYaw, "r_hip_yaw", 7, -123.0, 53.0),
    (JointId::LHipYaw, "l_hip_yaw", 8, -53.0, 123.0),
    (JointId::RHipRoll, "r_hip_roll", 9, -45.0, 59.0),
    (JointId::LHipRoll, "l_hip_roll", 10, -59.0, 45.0),
    (JointId::RHipPitch, "r_hip_pitch", 11, -100.0, 29.0),
    (JointId::LHipPitch, "l_hip_pitch", 12, -29.0, 100.0),
    (JointId::RKnee, "r_knee", 13, -6.0, 130.0),
    (JointId::LKnee, "l_knee", 14, -130.0, 6.0),
    (JointId::RAnklePitch, "r_ank_pitch", 15, -72.0, 80.0),
    (JointId::LAnklePitch, "l_ank_pitch", 16, -80.0, 72.0),
    (JointId::RAnkleRoll, "r_ank_roll", 17, -44.0, 63.0),
    (JointId::LAnkleRoll, "l_ank_roll", 18, -63.0, 44.0),
    (JointId::HeadPan, "head_pan", 19, -90.0, 90.0),
    (JointId::HeadTilt, "head_tilt", 20, -25.0, 55.0),
];

#[test]
fn shipped_urdf_parses_with_the_webots_total_mass() {
    let model = model();
    assert_eq!(model.name(), "darwin-op");
    assert_eq!(model.links()[0].name, "body_link");
    // darwin-op.md §1.5: 2.9253 kg in total.
    assert!(
        (model.total_mass() - 2.9253).abs() < 1e-4,
        "{}",
        model.total_mass()
    );
    let mass_of = |name: &str| model.links()[model.link_index(name).unwrap()].mass;
    assert!((mass_of("body_link") - 0.975599).abs() < 1e-12);
    assert!((mass_of("r_ank_roll_link") - 0.0794462).abs() < 1e-12);
}

#[test]
fn joints_have_the_robotis_names_ids_and_firmware_limits() {
    let model = model();
    for (i, (joint, name, id, lower_deg, upper_deg)) in JOINT_TABLE.into_iter().enumerate() {
        assert_eq!(JointId::ALL[i], joint);
        assert_eq!(joint.urdf_name(), name);
        assert_eq!(joint.dynamixel_id(), id);
        let (lower, upper) = model.joint_limits(joint);
        assert!(
            (lower - lower_deg.to_radians()).abs() < 1e-12,
            "{name} lower {lower}"
        );
        assert!(
            (upper - upper_deg.to_radians()).abs() < 1e-12,
            "{name} upper {upper}"
        );
        let revolute = model.joint(joint);
        assert_eq!(revolute.effort, 2.5);
        assert_eq!(revolute.velocity, 5.65);
        let link = &model.links()[model.joint_link(joint)];
        assert_eq!(link.joint, Some(joint));
    }
    let movable = model.links().iter().filter(|l| l.joint.is_some()).count();
    assert_eq!(movable, 20);
}

#[test]
fn joint_axes_are_the_servo_directions_of_the_reference() {
    // darwin-op.md §1.2, axis column (= servo + direction), in each joint's own frame.
    let expected: [(JointId, [f64; 3]); 20] = [
        (JointId::RShoulderPitch, [0.0, -1.0, 0.0]),
        (JointId::LShoulderPitch, [0.0, 1.0, 0.0]),
        (JointId::RShoulderRoll, [-1.0, 0.0, 0.0]),
        (JointId::LShoulderRoll, [-1.0, 0.0, 0.0]),
        (JointId::RElbow, [0.0, -1.0, 0.0]),
        (JointId::LElbow, [0.0, 1.0, 0.0]),
        (JointId::RHipYaw, [0.0, 0.0, -1.0]),
        (JointId::LHipYaw, [0.0, 0.0, -1.0]),
        (JointId::RHipRoll, [-1.0, 0.0, 0.0]),
        (JointId::LHipRoll, [-1.0, 0.0, 0.0]),
        (JointId::RHipPitch, [0.0, 1.0, 0.0]),
        (JointId::LHipPitch, [0.0, -1.0, 0.0]),
        (JointId::RKnee, [0.0, 1.0, 0.0]),
        (JointId::LKnee, [0.0, -1.0, 0.0]),
        (JointId::RAnklePitch, [0.0, -1.0, 0.0]),
        (JointId::LAnklePitch, [0.0, 1.0, 0.0]),
        (JointId::RAnkleRoll, [1.0, 0.0, 0.0]),
        (JointId::LAnkleRoll, [1.0, 0.0, 0.0]),
        (JointId::HeadPan, [0.0, 0.0, 1.0]),
        (JointId::HeadTilt, [0.0, -1.0, 0.0]),
    ];
    let model = model();
    for (joint, axis) in expected {
        assert_eq!(
            model.joint(joint).axis.into_inner(),
            Vector3::from(axis),
            "{joint}"
        );
    }
    // darwin-op.md §2.2: the framework's leg `dir` signs are the signs of these axes, in the
    // order R hip yaw … R ankle roll, L hip yaw … L ankle roll.
    let dir = [
        -1.0, -1.0, 1.0, 1.0, -1.0, 1.0, -1.0, -1.0, -1.0, -1.0, 1.0, 1.0,
    ];
    let legs = JointId::leg(Side::Right)
        .into_iter()
        .chain(JointId::leg(Side::Left));
    for (joint, sign) in legs.zip(dir) {
        assert_eq!(model.joint(joint).axis.sum(), sign, "{joint}");
    }
}

#[test]
fn every_body_link_has_a_physical_inertia_and_the_soles_are_frames_only() {
    let model = model();
    for link in model.links() {
        if link.name.ends_with("_sole") {
            assert_eq!(link.mass, 0.0);
            assert!(link.collision_boxes.is_empty());
            continue;
        }
        assert!(link.mass > 0.0, "{}", link.name);
        assert!(!link.collision_boxes.is_empty(), "{}", link.name);
        assert!((link.inertia - link.inertia.transpose()).amax() == 0.0);
        let moments = link.inertia.symmetric_eigenvalues();
        let (a, b, c) = (moments[0], moments[1], moments[2]);
        assert!(a > 0.0 && b > 0.0 && c > 0.0, "{}: {moments:?}", link.name);
        assert!(
            a + b >= c && b + c >= a && a + c >= b,
            "{}: {moments:?}",
            link.name
        );
    }
    assert_eq!(model.links().len(), 23);
}

#[test]
fn feet_are_the_reference_boxes_and_the_soles_sit_on_their_bottom() {
    let model = model();
    for side in Side::BOTH {
        let foot = &model.links()[model.joint_link(JointId::leg(side)[5])];
        let [plate] = foot.collision_boxes.as_slice() else {
            panic!("one box per foot");
        };
        assert_eq!(plate.half_extents, Vector3::new(0.0525, 0.033, 0.0065));
        let centre = plate.link_from_box.translation.vector;
        let expected = Vector3::new(-0.001, side.outward() * 0.011, -0.027);
        assert!((centre - expected).norm() < 1e-15, "{centre:?}");
        let sole = &model.links()[model.sole_link(side)];
        assert_eq!(sole.parent, Some(model.joint_link(JointId::leg(side)[5])));
        assert_eq!(
            sole.parent_from_joint,
            Isometry3::translation(0.0, 0.0, -0.0335)
        );
        // The sole plane is the bottom face of the plate.
        assert!((centre.z - plate.half_extents.z - -0.0335).abs() < 1e-15);
    }
}

#[test]
fn urdf_is_plain_for_rapier() {
    assert!(!DARWIN_OP_URDF.contains("<xacro:"));
    assert!(!DARWIN_OP_URDF.contains("<mesh"));
    assert!(!DARWIN_OP_URDF.contains("package://"));
}

#[test]
fn leg_dimensions_are_extracted_from_the_urdf() {
    let model = model();
    for side in Side::BOTH {
        let leg = model.leg(side);
        assert_eq!(leg.joints, JointId::leg(side));
        // darwin-op.md §1.3: hips at y ±37 mm, 122.2 mm below and 5 mm behind the torso origin;
        // thigh and calf 93 mm, ankle 33.5 mm.
        let hip = Vector3::new(-0.005, side.outward() * 0.037, -0.1222);
        assert!((leg.hip_in_torso.coords - hip).norm() < 1e-12);
        assert!((leg.thigh_length - 0.093).abs() < 1e-12);
        assert!((leg.calf_length - 0.093).abs() < 1e-12);
        assert!((leg.ankle_height() - 0.0335).abs() < 1e-12);
        let (min, max) = leg.reach_range();
        assert!((max - 0.186).abs() < 1e-12);
        let expected_min = 2.0 * 0.093 * (130.0_f64.to_radians() / 2.0).cos();
        assert!((min - expected_min).abs() < 1e-12);
    }
}

// ---------------------------------------------------------------------------------------------
// Forward kinematics

#[test]
fn zero_pose_puts_the_soles_straight_below_the_hips() {
    let model = model();
    for side in Side::BOTH {
        let sole = leg_fk(&model, side, [0.0; 6]);
        // darwin-op.md §1.3: torso origin to sole with straight legs 341.7 mm.
        let expected = Vector3::new(-0.005, side.outward() * 0.037, -0.3417);
        assert!(
            (sole.translation.vector - expected).norm() < 1e-12,
            "{sole:?}"
        );
        assert!(sole.rotation.angle() < 1e-12);
    }
}

#[test]
fn fk_follows_the_torso_pose() {
    let model = model();
    let q = Joints::from_fn(|j| 0.01 * j.index() as f64);
    let mut at_origin = model.link_poses();
    model.forward_kinematics(&Isometry3::identity(), &q, &mut at_origin);
    let world_from_torso = pose(0.3, -0.2, 0.33, 0.1, -0.2, 1.0);
    let mut moved = model.link_poses();
    model.forward_kinematics(&world_from_torso, &q, &mut moved);
    for (a, b) in at_origin.as_slice().iter().zip(moved.as_slice()) {
        let (dp, dr) = pose_error(&(world_from_torso * a), b);
        assert!(dp < 1e-12 && dr < 1e-12);
    }
    let com_at_origin = Point3::from(model.com(&at_origin));
    let com_shift = model.com(&moved) - (world_from_torso * com_at_origin).coords;
    assert!(com_shift.norm() < 1e-12);
    assert_eq!(moved.world_from_torso(), &world_from_torso);
}

#[test]
fn com_of_the_zero_pose_is_behind_and_below_the_torso_origin() {
    let model = model();
    let mut poses = model.link_poses();
    model.forward_kinematics(&Isometry3::identity(), &Joints::default(), &mut poses);
    let com = model.com(&poses);
    // Independent sum over the links' CoMs.
    let expected: Vector3<f64> = model
        .links()
        .iter()
        .zip(poses.as_slice())
        .map(|(l, p)| (p * l.com).coords * l.mass)
        .sum::<Vector3<f64>>()
        / 2.9253241;
    assert!((com - expected).norm() < 1e-12);
    assert!(com.x < 0.0 && com.z < -0.1 && com.z > -0.2, "{com:?}");
    assert!(com.y.abs() < 1e-3, "{com:?}");
}

#[test]
fn positive_right_knee_and_negative_left_knee_bend_the_knee_forward() {
    let model = model();
    for (side, knee) in [(Side::Right, 0.5), (Side::Left, -0.5)] {
        let straight = leg_fk(&model, side, [0.0; 6]);
        let bent = leg_fk(&model, side, [0.0, 0.0, 0.0, knee, 0.0, 0.0]);
        let knee_point = {
            let mut q = Joints::default();
            q[JointId::leg(side)[3]] = knee;
            let mut poses = model.link_poses();
            model.forward_kinematics(&Isometry3::identity(), &q, &mut poses);
            poses
                .world_from_link(model.joint_link(JointId::leg(side)[3]))
                .translation
                .vector
        };
        // With the thigh vertical, the foot swings back and up, i.e. the knee points forward of
        // the hip-ankle line.
        assert!(bent.translation.x < straight.translation.x - 0.04, "{side}");
        assert!(bent.translation.z > straight.translation.z, "{side}");
        let ankle = bent * Point3::new(0.0, 0.0, 0.0335);
        assert!(knee_point.x > (ankle.x + -0.005) / 2.0, "{side}");
        // …and that direction is the one the firmware limits allow widely (up to 130°).
        let (lower, upper) = model.joint_limits(JointId::leg(side)[3]);
        assert!((lower..=upper).contains(&(2.2 * knee.signum())), "{side}");
    }
}

// ---------------------------------------------------------------------------------------------
// Leg IK

/// A reachable target for `side`: sole offset from the hip centre (m) and roll/pitch/yaw (rad).
fn reachable_target(
    model: &RobotModel,
    side: Side,
    (dx, dy, depth): (f64, f64, f64),
    (roll, pitch, yaw): (f64, f64, f64),
) -> Isometry3<f64> {
    let hip = model.leg(side).hip_in_torso;
    pose(
        hip.x + dx,
        hip.y + side.outward() * dy,
        hip.z - depth,
        side.outward() * roll,
        pitch,
        side.outward() * yaw,
    )
}

proptest! {
    #[test]
    fn ik_then_fk_reproduces_reachable_poses(
        right in any::<bool>(),
        offset in (-0.05..0.05, -0.02..0.04, 0.175..0.20),
        angles in (-0.2..0.2, -0.3..0.3, -0.4..0.4),
    ) {
        let model = model();
        let side = if right { Side::Right } else { Side::Left };
        let target = reachable_target(&model, side, offset, angles);
        let solution = model.leg_ik(side, &target);
        prop_assert!(!solution.clamp.any(), "{:?}", solution.clamp);
        assert_within_limits(&model, side, &solution.angles);
        // The knee-forward branch: right knee positive, left knee negative.
        prop_assert!(-side.outward() * solution.angles[3] > 0.0);
        let (dp, dr) = pose_error(&leg_fk(&model, side, solution.angles), &target);
        prop_assert!(dp < 1e-9 && dr < 1e-9, "position {dp}, rotation {dr}");
    }

    #[test]
    fn ik_outputs_are_finite_and_within_limits_anywhere(
        right in any::<bool>(),
        position in (-0.6..0.6, -0.6..0.6, -0.8..0.4),
        angles in (-PI..PI, -PI..PI, -PI..PI),
    ) {
        let model = model();
        let side = if right { Side::Right } else { Side::Left };
        let target = pose(position.0, position.1, position.2, angles.0, angles.1, angles.2);
        let solution = model.leg_ik(side, &target);
        assert_within_limits(&model, side, &solution.angles);
    }

    /// Around the hip about a quarter of the targets are exactly reachable and the rest clamped:
    /// whatever is not flagged must be exact.
    #[test]
    fn ik_is_exact_unless_flagged(
        right in any::<bool>(),
        offset in (-0.12..0.12, -0.10..0.14, 0.03..0.25),
        angles in (-0.8..0.8, -0.8..0.8, -1.0..1.0),
    ) {
        let model = model();
        let side = if right { Side::Right } else { Side::Left };
        let target = reachable_target(&model, side, offset, angles);
        let solution = model.leg_ik(side, &target);
        assert_within_limits(&model, side, &solution.angles);
        if !solution.clamp.any() {
            let (dp, dr) = pose_error(&leg_fk(&model, side, solution.angles), &target);
            prop_assert!(dp < 1e-9 && dr < 1e-9, "unflagged miss: position {dp}, rotation {dr}");
        }
    }
}

#[test]
fn unreachable_targets_are_clamped_and_flagged() {
    let model = model();
    for side in Side::BOTH {
        let hip = model.leg(side).hip_in_torso;
        let flat = |x: f64, y: f64, z: f64| pose(x, y, z, 0.0, 0.0, 0.0);
        let cases = [
            ("far below", flat(hip.x, hip.y, -0.6), Reach::TooFar),
            (
                "far sideways",
                flat(hip.x, hip.y + side.outward() * 0.4, hip.z - 0.1),
                Reach::TooFar,
            ),
            (
                "at the hip",
                flat(hip.x, hip.y, hip.z - 0.0335),
                Reach::TooClose,
            ),
            (
                "close to the hip",
                flat(hip.x + 0.01, hip.y, hip.z - 0.08),
                Reach::TooClose,
            ),
        ];
        for (what, target, reach) in cases {
            let solution = model.leg_ik(side, &target);
            assert_eq!(solution.clamp.reach, reach, "{side} {what}");
            assert_within_limits(&model, side, &solution.angles);
        }
        // Far below: the straight leg, pointing at the target.
        let straight = model.leg_ik(side, &flat(hip.x, hip.y, -0.6)).angles;
        assert!(straight[3].abs() < 1e-12);
        let reached = leg_fk(&model, side, straight);
        assert!((reached.translation.vector - Vector3::new(hip.x, hip.y, -0.3417)).norm() < 1e-9);
    }
    let invalid = model.leg_ik(Side::Left, &pose(f64::NAN, 0.0, -0.2, 0.0, 0.0, 0.0));
    assert_eq!(invalid.clamp.reach, Reach::InvalidTarget);
    assert!(invalid.angles.iter().all(|q| q.is_finite()));
}

#[test]
fn yaw_beyond_the_hip_yaw_limit_is_clamped_but_the_foot_position_kept() {
    let model = model();
    for side in Side::BOTH {
        let hip = model.leg(side).hip_in_torso;
        // Toe-out of 80°: beyond the 53° the hip yaw allows outwards on either side (inwards it
        // allows 123°).
        let toe_out = side.outward() * 80_f64.to_radians();
        let target = pose(hip.x + 0.01, hip.y, hip.z - 0.19, 0.0, 0.0, toe_out);
        let solution = model.leg_ik(side, &target);
        assert_eq!(solution.clamp.reach, Reach::Reachable);
        assert_eq!(
            solution.clamp.limited,
            [true, false, false, false, false, false],
            "{side}"
        );
        let (lower, upper) = model.joint_limits(JointId::leg(side)[0]);
        let yaw = solution.angles[0];
        assert!(
            (yaw - lower).abs() < 1e-12 || (yaw - upper).abs() < 1e-12,
            "{side}: {yaw}"
        );
        let reached = leg_fk(&model, side, solution.angles);
        let (dp, _) = pose_error(&reached, &target);
        assert!(dp < 1e-9, "{side}: foot moved by {dp} m");
        let reached_yaw = reached.rotation.euler_angles().2;
        assert!(
            (reached_yaw.abs() - 53_f64.to_radians()).abs() < 1e-9,
            "{side}: {reached_yaw}"
        );
    }
}

#[test]
fn the_levelled_ankle_keeps_the_sole_pitch_when_hip_knee_and_torso_lag() {
    let model = model();
    // Pitch of a sole (rad, about the world y axis): from its x axis.
    let pitch = |r: &UnitQuaternion<f64>| {
        let x = r * Vector3::x();
        (-x.z).atan2(x.x.hypot(x.y))
    };
    for side in Side::BOTH {
        let hip = model.leg(side).hip_in_torso;
        // A swing foot behind the hip, lifted and turned a little.
        let target = pose(hip.x - 0.06, hip.y, hip.z - 0.16, 0.0, 0.0, 0.1);
        let commanded = model.leg_ik(side, &target).angles;
        let leg = model.leg(side);
        let upright = Rotation3::identity();
        let ankle = leg.levelled_ankle_pitch(&commanded, &commanded, &upright, &upright);
        assert!(
            (ankle - commanded[4]).abs() < 1e-12,
            "{side}: no lag, no change"
        );

        // The hip yaw lags by 0.05 rad, the hip roll by 0.03 rad, the hip pitch by 0.25 rad and the
        // knee by 0.1 rad (the yaw's and roll's lags turn the axis the ankle works about); the
        // torso, meant to lean 0.05 rad forwards, leans 0.06 rad back, then also 0.02 rad
        // sideways. The slope of the sole's x axis comes back exactly.
        let s = leg.axis_signs;
        let mut actual = commanded;
        actual[0] += s[0] * 0.05;
        actual[1] += s[1] * 0.03;
        actual[2] += s[2] * 0.25;
        actual[3] -= s[3] * 0.1;
        let assumed = UnitQuaternion::from_euler_angles(0.0, 0.05, 0.0);
        for roll in [0.0, 0.02] {
            let measured = UnitQuaternion::from_euler_angles(roll, -0.06, 0.0);
            let mut levelled = actual;
            levelled[4] = leg.levelled_ankle_pitch(
                &commanded,
                &actual,
                &assumed.to_rotation_matrix(),
                &measured.to_rotation_matrix(),
            );
            let wanted = pitch(&(assumed * leg_fk(&model, side, commanded).rotation));
            let lagging = pitch(&(measured * leg_fk(&model, side, actual).rotation));
            let got = pitch(&(measured * leg_fk(&model, side, levelled).rotation));
            assert!(
                (lagging - wanted).abs() > 0.02,
                "{side}: the lag tilts the sole"
            );
            assert!(
                (got - wanted).abs() < 1e-9,
                "{side}, roll {roll}: sole pitch {got} rad, commanded {wanted} rad"
            );
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Whole body

/// Walking posture used by these tests: hip centre 0.20 m above the sole, feet at the hip spacing.
fn walking_posture(solver: &mut WholeBodySolver) -> (f64, f64) {
    let hip_height = 0.20;
    let torso_height = hip_height - solver.model().leg(Side::Left).hip_in_torso.z;
    let standing = solver.standing_posture(torso_height, 0.074, &UpperBody::walk_ready());
    (torso_height, standing.com_height_m)
}

#[test]
fn standing_posture_puts_the_com_over_the_feet_with_bent_knees() {
    let mut solver = WholeBodySolver::new(model());
    let (torso_height, com_height) = walking_posture(&mut solver);
    let standing = solver.standing_posture(torso_height, 0.074, &UpperBody::walk_ready());
    let solution = standing.solution;
    assert!(solution.converged, "{solution:?}");
    assert!(solution.com_world.xy().norm() < 1e-4);
    assert_eq!(solution.world_from_torso.translation.z, torso_height);
    assert!(!solution.leg_clamp[0].any() && !solution.leg_clamp[1].any());
    // The knees are bent forward on both legs (right positive, left negative).
    assert!(solution.joints[JointId::RKnee] > 0.5 && solution.joints[JointId::LKnee] < -0.5);
    assert!((0.15..0.30).contains(&com_height), "Zc = {com_height}");
    // Feet where asked.
    let model = solver.model();
    let mut poses = model.link_poses();
    model.forward_kinematics(&solution.world_from_torso, &solution.joints, &mut poses);
    for side in Side::BOTH {
        let sole = model.sole_pose(side, &poses);
        let expected = Isometry3::translation(0.0, side.outward() * 0.037, 0.0);
        let (dp, dr) = pose_error(&sole, &expected);
        assert!(dp < 1e-9 && dr < 1e-9);
    }
    eprintln!(
        "walking posture: torso {torso_height:.4} m, torso x {:.4} m, COM height {com_height:.4} m, \
         knee {:.3} rad, iterations {}",
        solution.world_from_torso.translation.x,
        solution.joints[JointId::RKnee],
        solution.iterations
    );
}

proptest! {
    /// The envelope is what the walker asks for (±2.5 cm fore-aft per foot, ±0.3 rad yaw, COM within
    /// 1 cm of the feet's midpoint, torso pitch ±0.1 rad). It was once wider (COM ±1.5 cm, pitch
    /// ±0.15 rad): a foot 3.4 cm behind the COM under a 0.15 rad back-pitched torso is genuinely out
    /// of the leg's reach, so that corner was never a feasible target. 20 000 cases pass at this size.
    #[test]
    fn whole_body_com_meets_feasible_targets(
        left in (-0.025..0.025, 0.03..0.06, -0.3..0.3),
        right in (-0.025..0.025, 0.03..0.06, -0.3..0.3),
        com_offset in (-0.01..0.01, -0.01..0.01, -0.01..0.0),
        torso_pitch in -0.1..0.1,
    ) {
        let mut solver = WholeBodySolver::new(model());
        let (torso_height, com_height) = walking_posture(&mut solver);
        let sole = |(x, y, yaw): (f64, f64, f64), side: Side| pose(x, side.outward() * y, 0.0, 0.0, 0.0, yaw);
        let target = BodyTarget {
            com_world: Vector3::new(
                (left.0 + right.0) / 2.0 + com_offset.0,
                side_mid(left.1, right.1) + com_offset.1,
                com_height + com_offset.2,
            ),
            torso_rotation: UnitQuaternion::from_euler_angles(0.0, torso_pitch, (left.2 + right.2) / 2.0),
            world_from_left_sole: sole(left, Side::Left),
            world_from_right_sole: sole(right, Side::Right),
            upper_body: UpperBody::walk_ready(),
        };
        let guess = Vector3::new(target.com_world.x, target.com_world.y, torso_height);
        let solution = solver.solve(&target, &guess);
        prop_assert!(!solution.leg_clamp[0].any() && !solution.leg_clamp[1].any(), "{:?}", solution.leg_clamp);
        prop_assert!(solution.converged);
        // Check with an independent FK of the returned posture.
        let model = solver.model();
        let mut poses = model.link_poses();
        model.forward_kinematics(&solution.world_from_torso, &solution.joints, &mut poses);
        let com = model.com(&poses);
        prop_assert!((com - target.com_world).norm() < 1e-3, "COM error {}", (com - target.com_world).norm());
        prop_assert!((com - solution.com_world).norm() < 1e-12);
        for side in Side::BOTH {
            let (dp, dr) = pose_error(&model.sole_pose(side, &poses), target.world_from_sole(side));
            prop_assert!(dp < 1e-9 && dr < 1e-9);
        }
        prop_assert_eq!(solution.world_from_torso.rotation, target.torso_rotation);
    }
}

/// Lateral midpoint of a left sole at `+left_y` and a right sole at `−right_y`, m.
fn side_mid(left_y: f64, right_y: f64) -> f64 {
    (left_y - right_y) / 2.0
}

#[test]
fn whole_body_solver_converges_in_a_few_iterations() {
    let mut solver = WholeBodySolver::new(model());
    let (torso_height, com_height) = walking_posture(&mut solver);
    let target = BodyTarget {
        com_world: Vector3::new(0.01, 0.02, com_height),
        torso_rotation: UnitQuaternion::identity(),
        world_from_left_sole: Isometry3::translation(0.02, 0.037, 0.0),
        world_from_right_sole: Isometry3::translation(-0.02, -0.037, 0.0),
        upper_body: UpperBody::walk_ready(),
    };
    let solution = solver.solve(&target, &Vector3::new(0.0, 0.0, torso_height));
    assert!(solution.converged);
    assert!(solution.iterations <= 4, "{}", solution.iterations);
}

// ---------------------------------------------------------------------------------------------
// Errors

#[test]
fn malformed_urdf_is_a_parse_error() {
    let error =
        RobotModel::from_urdf_str("<robot name=\"x\"><link name=\"a\"></robot>").unwrap_err();
    assert!(matches!(error, ModelError::Parse(_)), "{error:?}");
    assert!(
        error.to_string().starts_with("URDF parse error: "),
        "{error}"
    );
}

#[test]
fn a_missing_joint_is_named() {
    let urdf = DARWIN_OP_URDF.replace(
        r#"<joint name="r_knee" type="revolute">"#,
        r#"<joint name="r_knee" type="fixed">"#,
    );
    let error = RobotModel::from_urdf_str(&urdf).unwrap_err();
    assert!(
        matches!(error, ModelError::MissingJoint("r_knee")),
        "{error:?}"
    );
    assert_eq!(error.to_string(), "URDF has no joint named `r_knee`");
}

#[test]
fn a_removed_joint_leaves_a_second_root() {
    let start = DARWIN_OP_URDF.find(r#"<joint name="l_el""#).unwrap();
    let end = start + DARWIN_OP_URDF[start..].find("</joint>").unwrap() + "</joint>".len();
    let urdf = format!("{}{}", &DARWIN_OP_URDF[..start], &DARWIN_OP_URDF[end..]);
    let error = RobotModel::from_urdf_str(&urdf).unwrap_err();
    assert!(matches!(error, ModelError::NotATree(_)), "{error:?}");
    assert!(error.to_string().contains("l_el_link"), "{error}");
}

#[test]
fn bad_axes_and_broken_leg_geometry_are_reported() {
    let hip_roll = r#"<child link="l_hip_roll_link"/>
    <origin xyz="0.0 0.0 -0.0315" rpy="0.0 0.0 0.0"/>
    <axis xyz="-1.0 0.0 0.0"/>"#;
    assert!(DARWIN_OP_URDF.contains(hip_roll));
    let zero_axis = DARWIN_OP_URDF.replace(hip_roll, &hip_roll.replace("-1.0 0.0 0.0", "0 0 0"));
    let error = RobotModel::from_urdf_str(&zero_axis).unwrap_err();
    assert!(
        matches!(&error, ModelError::BadAxis { joint, .. } if joint == "l_hip_roll"),
        "{error:?}"
    );

    let swapped = DARWIN_OP_URDF.replace(hip_roll, &hip_roll.replace("-1.0 0.0 0.0", "0 1 0"));
    let error = RobotModel::from_urdf_str(&swapped).unwrap_err();
    assert!(
        matches!(
            error,
            ModelError::LegGeometry {
                side: Side::Left,
                ..
            }
        ),
        "{error:?}"
    );
    assert!(error.to_string().contains("l_hip_roll"), "{error}");

    let ankle_roll = r#"<child link="r_ank_roll_link"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>"#;
    assert!(DARWIN_OP_URDF.contains(ankle_roll));
    let offset = DARWIN_OP_URDF.replace(
        ankle_roll,
        &ankle_roll.replace("0.0 0.0 0.0\" rpy", "0.0 0.0 -0.01\" rpy"),
    );
    let error = RobotModel::from_urdf_str(&offset).unwrap_err();
    assert!(
        matches!(
            error,
            ModelError::LegGeometry {
                side: Side::Right,
                ..
            }
        ),
        "{error:?}"
    );
    assert!(
        error
            .to_string()
            .contains("ankle pitch and ankle roll axes do not intersect"),
        "{error}"
    );
}

#[test]
fn missing_file_names_the_path() {
    let error = RobotModel::from_urdf_file("/nonexistent/robot.urdf").unwrap_err();
    assert!(matches!(error, ModelError::Io { .. }));
    assert!(
        error.to_string().contains("/nonexistent/robot.urdf"),
        "{error}"
    );
}

#[test]
fn shipped_file_on_disk_matches_the_compiled_in_copy() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/robot/darwin-op.urdf");
    assert_eq!(RobotModel::from_urdf_file(path).unwrap(), model());
}
