//! Estimator tests on synthetic sensor frames made from the model itself: a posture solved by the
//! whole-body solver with a known torso pose, its joint angles as encoder ticks, the specific force
//! a still IMU would read, zero gyro, and FSR loads with a known centre of pressure.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use proptest::prelude::*;

use super::*;
use crate::model::{BodyTarget, UpperBody, WholeBodySolver};
use crate::sensors::{accel_to_counts, angle_to_ticks, force_to_fsr, gyro_to_counts};
use crate::walking::geometry::wrap_angle;

const DT: f64 = 0.005;
/// Tc of the default walking posture (Zc = 0.1896 m).
const TC: f64 = 0.139;
const DEG: f64 = std::f64::consts::PI / 180.0;

/// What a posture really is.
struct Truth {
    joints: Joints<f64>,
    world_from_torso: Isometry3<f64>,
    soles: [Isometry3<f64>; 2],
    com: Vector3<f64>,
}

impl Truth {
    fn foothold(&self, i: usize) -> Pose2 {
        ground_pose(&self.soles[i])
    }

    fn footholds(&self) -> [Pose2; 2] {
        [self.foothold(0), self.foothold(1)]
    }

    /// Moved by `d` in the world (the whole robot translated).
    fn shifted(&self, d: Vector3<f64>) -> Truth {
        let t = Translation3::from(d);
        Truth {
            joints: self.joints,
            world_from_torso: t * self.world_from_torso,
            soles: self.soles.map(|s| t * s),
            com: self.com + d,
        }
    }
}

fn model() -> RobotModel {
    RobotModel::darwin_op().unwrap()
}

fn flat(p: Pose2) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(p.x, p.y, 0.0),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), p.yaw),
    )
}

/// Feet flat at `feet`, torso at roll/pitch/yaw, COM `com_offset` from above the feet's middle.
fn posture(roll: f64, pitch: f64, yaw: f64, feet: [Pose2; 2], com_offset: [f64; 2]) -> Truth {
    let model = model();
    let mut solver = WholeBodySolver::new(model.clone());
    let com_world = Vector3::new(
        0.5 * (feet[0].x + feet[1].x) + com_offset[0],
        0.5 * (feet[0].y + feet[1].y) + com_offset[1],
        0.185,
    );
    let target = BodyTarget {
        com_world,
        torso_rotation: UnitQuaternion::from_euler_angles(roll, pitch, yaw),
        world_from_left_sole: flat(feet[0]),
        world_from_right_sole: flat(feet[1]),
        upper_body: UpperBody::walk_ready(),
    };
    let solution = solver.solve(&target, &(com_world + Vector3::new(0.0, 0.0, 0.12)));
    assert!(
        solution.leg_clamp.iter().all(|c| !c.any()),
        "posture out of reach"
    );
    let mut poses = model.link_poses();
    model.forward_kinematics(&solution.world_from_torso, &solution.joints, &mut poses);
    let soles = Side::BOTH.map(|s| model.sole_pose(s, &poses));
    for (s, f) in soles.iter().zip(feet) {
        assert!((s.translation.vector - flat(f).translation.vector).norm() < 1e-6);
    }
    Truth {
        joints: solution.joints,
        world_from_torso: solution.world_from_torso,
        soles,
        com: model.com(&poses),
    }
}

fn standing(roll: f64, pitch: f64) -> Truth {
    posture(
        roll,
        pitch,
        0.0,
        [Pose2::new(0.0, 0.037, 0.0), Pose2::new(0.0, -0.037, 0.0)],
        [0.0, 0.0],
    )
}

/// Four FSR readings carrying `load_n` with their centre of pressure at `cop` (foot frame):
/// bilinear shares of the sensor rectangle.
fn fsr_split(load_n: f64, cop: [f64; 2], pos: &[[f64; 2]; 4]) -> [u16; 4] {
    let cx = 0.25 * pos.iter().map(|p| p[0]).sum::<f64>();
    let cy = 0.25 * pos.iter().map(|p| p[1]).sum::<f64>();
    let a = (cop[0] - cx) / (pos[0][0] - cx); // +1 front
    let b = (cop[1] - cy) / (pos[0][1] - cy); // +1 outer
    let share = [
        (1.0 + a) * (1.0 + b),
        (1.0 + a) * (1.0 - b),
        (1.0 - a) * (1.0 - b),
        (1.0 - a) * (1.0 + b),
    ];
    share.map(|s| force_to_fsr(0.25 * s * load_n))
}

/// The frame a still robot in `truth` would give, foot loads `load_n` at `cop` (foot frames).
fn frame(truth: &Truth, load_n: [f64; 2], cop: [[f64; 2]; 2]) -> SensorFrame {
    let model = model();
    let g = truth.world_from_torso.rotation.inverse() * Vector3::new(0.0, 0.0, GRAVITY);
    let fsr = [0, 1].map(|i| {
        let pos = fsr_positions(&model, Side::BOTH[i]).unwrap();
        fsr_split(load_n[i], cop[i], &pos)
    });
    SensorFrame {
        encoders: truth.joints.map(angle_to_ticks),
        fsr,
        gyro: gyro_to_counts(Vector3::zeros()),
        accel: accel_to_counts(g),
    }
}

/// The frame of `truth` with the robot's weight on its feet and the ZMP right under the COM, as
/// for a COM at rest or moving at constant velocity (the LIPM: ẍ = 0 where p = x). Feet at yaw 0:
/// each carries the share that puts the ZMP's y under the COM, its CoP at the COM's x.
fn frame_over_com(truth: &Truth) -> SensorFrame {
    let [left, right] = truth.footholds();
    assert!(left.yaw.abs() < 1e-9 && right.yaw.abs() < 1e-9);
    let share = (truth.com.y - right.y) / (left.y - right.y);
    let load = [share * weight(), (1.0 - share) * weight()];
    let cop = [[truth.com.x - left.x, 0.0], [truth.com.x - right.x, 0.0]];
    frame(truth, load, cop)
}

fn weight() -> f64 {
    model().total_mass() * GRAVITY
}

fn estimator() -> Estimator {
    Estimator::new(&model(), TC, EstimatorParams::default()).unwrap()
}

fn err3(a: [f64; 3], b: Vector3<f64>) -> f64 {
    (Vector3::from(a) - b).norm()
}

fn all_finite(e: &Estimate) -> bool {
    let t = e.world_from_torso;
    let mut v: Vec<f64> = Vec::new();
    v.extend(e.com);
    v.extend(e.com_velocity);
    v.extend(e.cp);
    v.extend(e.zmp.iter().flatten());
    v.extend(e.foot_cop.iter().flatten().flatten());
    v.extend(e.foot_load_n);
    v.extend(e.anchor_weight);
    v.extend(e.feet.iter().flat_map(|f| [f.x, f.y, f.yaw]));
    v.extend(t.translation.vector.iter());
    v.extend(t.rotation.coords.iter());
    v.extend([
        e.total_load_n,
        e.roll_rad,
        e.pitch_rad,
        e.torso_tilt_rad,
        e.torso_height_m,
    ]);
    v.iter().all(|x| x.is_finite())
}

#[test]
fn zmp_is_the_known_centre_of_pressure() {
    let feet = [Pose2::new(0.02, 0.05, 0.3), Pose2::new(-0.01, -0.04, -0.2)];
    let truth = posture(0.0, 0.0, 0.05, feet, [0.0, 0.0]);
    let w = weight();
    let model = model();
    let centre = |side| {
        let f = model.sole_footprint(side).unwrap();
        [0.5 * (f.x_min + f.x_max), 0.5 * (f.y_min + f.y_max)]
    };
    let (cl, cr) = (centre(Side::Left), centre(Side::Right));
    let cop = [[cl[0] + 0.02, cl[1] + 0.01], [cr[0] - 0.02, cr[1] + 0.01]];
    let loads = [0.6 * w, 0.4 * w];
    let mut est = estimator();
    let e = *est.update(&frame(&truth, loads, cop), &truth.footholds(), DT);
    let world = [0, 1].map(|i| feet[i].transform_point(cop[i]));
    let expected = [0, 1].map(|k| (loads[0] * world[0][k] + loads[1] * world[1][k]) / w);
    let zmp = e.zmp.unwrap();
    // Every sensor carries more than the FSRs' 0.493 N floor here.
    // FSR resolution 1 mN over ~11 N per foot and ±5 cm arms: ~1e-5 m.
    assert!((zmp[0] - expected[0]).abs() < 2e-5 && (zmp[1] - expected[1]).abs() < 2e-5);
    for i in 0..2 {
        let c = e.feet[i].transform_point(e.foot_cop[i].unwrap());
        assert!((c[0] - world[i][0]).abs() < 2e-5 && (c[1] - world[i][1]).abs() < 2e-5);
        assert!((e.foot_load_n[i] - loads[i]).abs() < 4e-3);
    }
    assert!((e.total_load_n - w).abs() < 8e-3);
    assert_eq!(e.loaded, [true, true]);
    assert!(!e.airborne);
    assert_eq!(e.measurement().zmp, e.zmp);
    assert_eq!(e.measurement().cp, e.cp);
}

#[test]
fn attitude_converges_to_the_true_tilt() {
    let upright = standing(0.0, 0.0);
    let tilted = standing(6.0 * DEG, -8.0 * DEG);
    let (roll, pitch, _) = tilted.world_from_torso.rotation.euler_angles();
    let half = [0.5 * weight(); 2];
    let mut est = estimator();
    for _ in 0..10 {
        est.update(
            &frame(&upright, half, [[0.0; 2]; 2]),
            &upright.footholds(),
            DT,
        );
    }
    assert!(est.estimate().attitude_initialised);
    assert!(est.estimate().torso_tilt_rad < 0.3 * DEG);
    // The torso tilts while the gyro reads nothing: the accelerometer alone brings the tilt in,
    // with the filter's time constant (0.5 s). After 3τ: e^−3 ≈ 5 % of 10° left.
    let steps = (3.0 * 0.5 / DT) as usize;
    let f = frame(&tilted, half, [[0.0; 2]; 2]);
    for _ in 0..steps {
        est.update(&f, &tilted.footholds(), DT);
    }
    let e = est.estimate();
    assert!(
        (e.roll_rad - roll).abs() < 1.0 * DEG,
        "roll {}",
        e.roll_rad / DEG
    );
    assert!(
        (e.pitch_rad - pitch).abs() < 1.0 * DEG,
        "pitch {}",
        e.pitch_rad / DEG
    );
    for _ in 0..steps {
        est.update(&f, &tilted.footholds(), DT);
    }
    // Settled: only the accelerometer's 10-bit resolution (0.077 m/s², 0.45°) is left.
    let e = est.estimate();
    assert!((e.roll_rad - roll).abs() < 0.3 * DEG && (e.pitch_rad - pitch).abs() < 0.3 * DEG);
    let true_tilt = (tilted.world_from_torso.rotation * Vector3::z()).z.acos();
    assert!((e.torso_tilt_rad - true_tilt).abs() < 0.3 * DEG);
}

#[test]
fn attitude_starts_from_the_accelerometer_at_the_first_frame() {
    let tilted = standing(-5.0 * DEG, 7.0 * DEG);
    let (roll, pitch, _) = tilted.world_from_torso.rotation.euler_angles();
    let mut est = estimator();
    let e = est.update(
        &frame(&tilted, [0.5 * weight(); 2], [[0.0; 2]; 2]),
        &tilted.footholds(),
        DT,
    );
    assert!((e.roll_rad - roll).abs() < 0.3 * DEG && (e.pitch_rad - pitch).abs() < 0.3 * DEG);
}

/// The COM, torso pose and height match the truth for tilted, yawed postures, on either foot or
/// both, with footholds = the true sole poses. Error sources: the encoders' 0.088° ticks and,
/// mostly, the accelerometer's 0.45° counts (about 0.2° of tilt error at most per axis, times
/// the ≈ 0.19 m COM height above the ankles ≈ 0.7 mm).
#[test]
fn com_matches_the_truth_on_either_foot_and_both() {
    let cases = [
        (0.0, 0.0, 0.0, [0.0, 0.0]),
        (4.0, -6.0, 0.2, [0.01, -0.01]),
        (-7.0, 3.0, -0.4, [-0.005, 0.02]),
        (2.5, 8.0, 1.0, [0.015, 0.0]),
    ];
    let w = weight();
    let mut worst: f64 = 0.0;
    for (roll, pitch, yaw, offset) in cases {
        let feet = [
            Pose2::new(0.01, 0.04, yaw + 0.1),
            Pose2::new(-0.015, -0.038, yaw - 0.05),
        ];
        let rotated = feet.map(|f| {
            let [x, y] = Pose2::new(0.0, 0.0, yaw).rotate([f.x, f.y]);
            Pose2::new(x + 0.3, y - 0.2, f.yaw)
        });
        let truth = posture(roll * DEG, pitch * DEG, yaw, rotated, offset);
        for loads in [[0.5 * w, 0.5 * w], [w, 0.0], [0.0, w], [0.8 * w, 0.2 * w]] {
            let mut est = estimator();
            let e = *est.update(&frame(&truth, loads, [[0.0; 2]; 2]), &truth.footholds(), DT);
            let com_err = err3(e.com, truth.com);
            worst = worst.max(com_err);
            assert!(
                com_err < 1.5e-3,
                "com error {com_err} at {roll} {pitch} {yaw} {loads:?}"
            );
            let t = e.world_from_torso;
            let pos_err = (t.translation.vector - truth.world_from_torso.translation.vector).norm();
            assert!(pos_err < 2e-3, "torso position error {pos_err}");
            let angle_err = t.rotation.angle_to(&truth.world_from_torso.rotation);
            assert!(
                angle_err < 0.5 * DEG,
                "torso orientation error {}",
                angle_err / DEG
            );
            assert!((e.torso_height_m - truth.world_from_torso.translation.z).abs() < 2e-3);
            // Weights `load − 1.5 N`, normalised.
            let share =
                (loads[0] - 1.5).max(0.0) / ((loads[0] - 1.5).max(0.0) + (loads[1] - 1.5).max(0.0));
            assert!((e.anchor_weight[0] - share).abs() < 1e-3);
            assert!((e.anchor_weight[0] + e.anchor_weight[1] - 1.0).abs() < 1e-12);
            // The loaded feet are where the plan put them; an unloaded one where kinematics does.
            for i in 0..2 {
                let f = truth.foothold(i);
                assert!((e.feet[i].x - f.x).abs() < 2e-3 && (e.feet[i].y - f.y).abs() < 2e-3);
                assert!(wrap_angle(e.feet[i].yaw - f.yaw).abs() < 0.5 * DEG);
            }
        }
    }
    eprintln!("worst COM error over the cases: {:.3} mm", worst * 1e3);
}

/// One gyro count (3.1 °/s) of zero-rate offset tilts the estimate by offset·τ ≈ 1.6° at rest;
/// [`EstimatorParams::gyro_bias_rad_s`] takes it out.
#[test]
fn gyro_bias_is_subtracted() {
    let truth = standing(0.0, 0.0);
    let mut f = frame(&truth, [0.5 * weight(); 2], [[0.0; 2]; 2]);
    f.gyro[0] += 1;
    let lsb = crate::sensors::GYRO_FULL_SCALE_RAD_S / 512.0;
    let run = |bias: [f64; 3]| {
        let params = EstimatorParams {
            gyro_bias_rad_s: bias,
            ..EstimatorParams::default()
        };
        let mut est = Estimator::new(&model(), TC, params).unwrap();
        for _ in 0..1000 {
            est.update(&f, &truth.footholds(), DT);
        }
        est.estimate().roll_rad
    };
    let drifted = run([0.0; 3]);
    assert!((drifted - lsb * 0.5).abs() < 0.1 * DEG, "{}", drifted / DEG);
    assert!(run([lsb, 0.0, 0.0]).abs() < 0.05 * DEG);
}

#[test]
fn an_unloaded_foot_does_not_move_the_estimate() {
    let truth = standing(3.0 * DEG, -4.0 * DEG);
    let w = weight();
    for (loads, bad) in [([w, 0.0], 1), ([0.0, w], 0)] {
        let mut holds = truth.footholds();
        holds[bad].x += 0.5; // a stale or wrong foothold of the foot in the air
        holds[bad].yaw += 1.0;
        let mut est = estimator();
        let e = *est.update(&frame(&truth, loads, [[0.0; 2]; 2]), &holds, DT);
        assert!(!e.loaded[bad] && e.loaded[1 - bad]);
        assert_eq!(e.anchor_weight[bad], 0.0);
        assert!(err3(e.com, truth.com) < 1.5e-3);
        // The foot in the air is placed by kinematics, not by its wrong foothold.
        assert!((e.feet[bad].x - truth.foothold(bad).x).abs() < 2e-3);
    }
}

/// Weight moves from the left foot to the right over 0.5 s while the two footholds disagree by
/// 1 cm with the kinematics: the estimate slides from one anchor to the other without a jump.
#[test]
fn support_exchange_does_not_jump() {
    let truth = standing(0.0, 2.0 * DEG);
    let w = weight();
    let mut holds = truth.footholds();
    holds[1].x += 0.01;
    let mut est = estimator();
    let n = 100;
    let mut last: Option<[f64; 3]> = None;
    let mut largest_step: f64 = 0.0;
    for k in 0..=n + 10 {
        let s = (f64::from(k) / f64::from(n)).min(1.0);
        let e = *est.update(
            &frame(&truth, [(1.0 - s) * w, s * w], [[0.0; 2]; 2]),
            &holds,
            DT,
        );
        if let Some(l) = last {
            largest_step = largest_step.max(err3(l, Vector3::from(e.com)));
        }
        last = Some(e.com);
    }
    let end = last.unwrap();
    assert!((end[0] - truth.com.x - 0.01).abs() < 1.5e-3, "{end:?}");
    // Largest step: the right foot's weight (3 − 1.5 N of 28.7 N) entering at once, ≈ 0.5 mm.
    assert!(largest_step < 1e-3, "largest step {largest_step}");
}

/// The velocity is the COM's relative to the loaded feet, which the estimator takes as planted:
/// the whole robot carried along with its footholds (feet sliding, or a foothold the plan moves)
/// is not a velocity; the position follows the footholds and ξ = x + Tc·ẋ.
#[test]
fn a_robot_carried_with_its_footholds_has_no_velocity() {
    let truth = standing(2.0 * DEG, 3.0 * DEG);
    let v = Vector3::new(0.12, -0.05, 0.0);
    let loaded = frame_over_com(&truth);
    let mut est = estimator();
    let mut t = 0.0;
    for _ in 0..200 {
        t += DT;
        est.update(&loaded, &truth.shifted(v * t).footholds(), DT);
    }
    let e = *est.estimate();
    let moved = truth.shifted(v * t);
    // Not the 0.13 m/s the robot is carried at. What is left is the LIPM prediction reading the
    // estimated COM's offset from the ZMP (the encoders' 0.088° steps put it up to ~1 mm from the
    // true COM, over which the ZMP is) as an acceleration: about 1 mm/s, 0.2 mm of CP.
    assert!(
        Vector3::from(e.com_velocity).norm() < 3e-3,
        "{:?}",
        e.com_velocity
    );
    // Without the prediction, the differenced COM alone sees no velocity at all.
    let params = EstimatorParams {
        prediction_load_band: 0.0,
        ..EstimatorParams::default()
    };
    let mut plain = Estimator::new(&model(), TC, params).unwrap();
    for i in 1..=200 {
        let moved = truth.shifted(v * (DT * f64::from(i)));
        plain.update(&loaded, &moved.footholds(), DT);
    }
    let still = Vector3::from(plain.estimate().com_velocity).norm();
    assert!(still < 1e-9, "{still} m/s");
    assert!(err3(e.com, moved.com) < 1.5e-3);
    for k in 0..2 {
        assert!((e.cp[k] - (e.com[k] + TC * e.com_velocity[k])).abs() < 1e-12);
    }
}

/// The COM moving over planted feet (the legs' joints change, the footholds stay): the velocity
/// settles on the COM's and ξ = x + Tc·ẋ; then in the air the COM carries on at that velocity; at
/// touchdown the anchored estimate comes back without a velocity spike.
#[test]
fn cp_of_a_com_moving_over_planted_feet_and_flight() {
    let feet = [Pose2::new(0.0, 0.037, 0.0), Pose2::new(0.0, -0.037, 0.0)];
    let v = [0.05, -0.02];
    let at = |t: f64| posture(0.0, 0.0, 0.0, feet, [v[0] * t, v[1] * t]);
    let mut est = estimator();
    let mut t = 0.0;
    let mut truth = at(t);
    for _ in 0..100 {
        t += DT;
        truth = at(t);
        est.update(&frame_over_com(&truth), &feet, DT);
    }
    let e = *est.estimate();
    // Encoders are 0.088° steps: the velocity is the COM's to a few mm/s.
    let seen = Vector3::from(e.com_velocity);
    assert!(
        (seen - Vector3::new(v[0], v[1], 0.0)).norm() < 0.01,
        "{seen:?} against {v:?}"
    );
    for (k, vk) in v.iter().enumerate() {
        assert!((e.cp[k] - (e.com[k] + TC * e.com_velocity[k])).abs() < 1e-12);
        assert!((e.cp[k] - (truth.com[k] + TC * vk)).abs() < 3e-3);
    }

    // Lift off: nothing loaded.
    let air = frame(&truth, [0.0; 2], [[0.0; 2]; 2]);
    let mut com = e.com;
    for _ in 0..20 {
        let a = *est.update(&air, &feet, DT);
        assert!(a.airborne && a.zmp.is_none() && a.loaded == [false; 2]);
        assert_eq!(a.anchor_weight, [0.0; 2]);
        for k in 0..3 {
            assert!((a.com[k] - (com[k] + seen[k] * DT)).abs() < 1e-12);
        }
        assert!((Vector3::from(a.com_velocity) - seen).norm() < 1e-9);
        com = a.com;
    }
    // Touch down where it lifted off: the estimate snaps back to the anchor (the 5 mm the flight
    // carried it undone) and the velocity is not disturbed by the snap.
    let d = *est.update(&frame_over_com(&truth), &feet, DT);
    assert!(!d.airborne);
    assert!(err3(d.com, truth.com) < 1.5e-3);
    assert!((Vector3::from(d.com_velocity) - seen).norm() < 1e-9);
}

/// The LIPM prediction (`com` module doc): a COM held still with the ZMP 1 cm behind it reads as
/// the start of a fall forwards, a velocity bias of (x − p)·τ/Tc² once the filter settles, with
/// the sign of x − p; the load band scales the trust in it.
#[test]
fn the_lipm_prediction_reads_a_zmp_behind_the_com_as_falling_forwards() {
    let truth = standing(0.0, 0.0);
    let [left, right] = truth.footholds();
    for d in [0.01, -0.01] {
        // Half the weight on each foot, both CoPs `d` behind the COM.
        let cop = [
            [truth.com.x - left.x - d, 0.0],
            [truth.com.x - right.x - d, 0.0],
        ];
        let still = frame(&truth, [0.5 * weight(); 2], cop);
        let mut est = estimator();
        for _ in 0..400 {
            est.update(&still, &truth.footholds(), DT);
        }
        let e = *est.estimate();
        let p = e.zmp.unwrap();
        let tau = EstimatorParams::default().velocity_time_constant_s;
        let expected = (e.com[0] - p[0]) * tau / (TC * TC);
        assert!(expected.signum() == d.signum() && expected.abs() > 0.01);
        assert!(
            (e.com_velocity[0] - expected).abs() < 0.02 * expected.abs(),
            "ZMP {d} m behind: velocity {} m/s, expected {expected}",
            e.com_velocity[0]
        );
    }
    // Trust: full at the mean load, half at +10 % (the band is ±20 %), none at +25 % or −25 %.
    let est = estimator();
    let mean = est.mean_load_n;
    let mut last = *est.estimate();
    last.com = [0.01, 0.0, 0.19];
    last.zmp = Some([0.0, 0.0]);
    let full = 0.01 / (TC * TC);
    for (load, trust) in [(1.0, 1.0), (1.1, 0.5), (0.9, 0.5), (1.25, 0.0), (0.75, 0.0)] {
        last.total_load_n = load * mean;
        let a = est.lipm_acceleration(&last);
        assert!(
            (a.x - trust * full).abs() < 1e-9 * full,
            "load ×{load}: {a:?}"
        );
        assert!(a.y.abs() < 1e-12 && a.z == 0.0);
    }
    last.zmp = None;
    assert_eq!(est.lipm_acceleration(&last), Vector3::zeros());
}

#[test]
fn hanging_on_a_stand_stands_on_both_footholds() {
    let truth = standing(0.0, 0.0);
    let mut est = estimator();
    let e = *est.update(
        &frame(&truth, [0.0; 2], [[0.0; 2]; 2]),
        &truth.footholds(),
        DT,
    );
    assert!(e.airborne && e.zmp.is_none());
    assert!(err3(e.com, truth.com) < 1.5e-3);
    let e = *est.update(
        &frame(&truth, [0.0; 2], [[0.0; 2]; 2]),
        &truth.footholds(),
        DT,
    );
    assert!(Vector3::from(e.com_velocity).norm() < 1e-9);
}

#[test]
fn rejects_bad_parameters() {
    let m = model();
    assert!(matches!(
        Estimator::new(&m, 0.0, EstimatorParams::default()),
        Err(EstimationError::InvalidTc(_))
    ));
    assert!(Estimator::new(&m, f64::NAN, EstimatorParams::default()).is_err());
    let bad = [
        EstimatorParams {
            attitude_time_constant_s: 0.0,
            ..EstimatorParams::default()
        },
        EstimatorParams {
            contact_off_n: 5.0,
            ..EstimatorParams::default()
        },
        EstimatorParams {
            gyro_bias_rad_s: [0.0, f64::INFINITY, 0.0],
            ..EstimatorParams::default()
        },
        EstimatorParams {
            velocity_time_constant_s: f64::NAN,
            ..EstimatorParams::default()
        },
    ];
    for p in bad {
        assert!(matches!(
            Estimator::new(&m, TC, p),
            Err(EstimationError::InvalidParam { .. })
        ));
    }
}

#[test]
fn absurd_input_is_reported_and_never_gives_nan() {
    let truth = standing(0.0, 0.0);
    let good = frame(&truth, [0.5 * weight(); 2], [[0.0; 2]; 2]);
    let mut est = estimator();
    est.update(&good, &truth.footholds(), DT);
    let before = *est.estimate();

    let mut bad = good;
    bad.encoders.0[3] = 60000;
    bad.gyro[1] = 2000;
    bad.accel = [u16::MAX; 3];
    let nan = Pose2::new(f64::NAN, 0.0, 0.0);
    let e = *est.update(&bad, &[nan, truth.foothold(1)], f64::INFINITY);
    assert!(all_finite(&e));
    assert_eq!(e.faults.encoders, 1);
    assert!(e.faults.gyro && e.faults.accel && e.faults.dt && e.faults.footholds[0]);
    assert!(e.faults.any());
    // Bad values were replaced by the last good ones: the estimate did not move.
    assert!(err3(e.com, Vector3::from(before.com)) < 1e-9);

    let huge = Pose2::new(1e308, -1e308, 1e308);
    let e = *est.update(&good, &[huge, Pose2::new(-1e308, 1e308, -1e308)], DT);
    assert!(all_finite(&e));
    let e = *est.update(&good, &[Pose2::new(1e308, 1e308, 0.0); 2], 1e-300);
    assert!(all_finite(&e));
    let e = *est.update(&good, &truth.footholds(), -1.0);
    assert!(all_finite(&e) && e.faults.dt);
    let e = *est.update(&SensorFrame::default(), &truth.footholds(), DT);
    assert!(all_finite(&e));
    est.reset();
    assert_eq!(*est.estimate(), Estimate::initial());
}

fn any_frame() -> impl Strategy<Value = SensorFrame> {
    (
        prop::array::uniform20(prop_oneof![any::<u16>(), 0u16..4096]),
        prop::array::uniform2(prop::array::uniform4(any::<u16>())),
        prop::array::uniform3(prop_oneof![any::<u16>(), 0u16..1024]),
        prop::array::uniform3(prop_oneof![any::<u16>(), 0u16..1024]),
    )
        .prop_map(|(enc, fsr, gyro, accel)| SensorFrame {
            encoders: Joints(enc),
            fsr,
            gyro,
            accel,
        })
}

fn any_pose() -> impl Strategy<Value = Pose2> {
    let v = || prop_oneof![any::<f64>(), -1.0..1.0f64];
    (v(), v(), v()).prop_map(|(x, y, yaw)| Pose2::new(x, y, yaw))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    #[test]
    fn any_input_gives_a_finite_estimate(
        steps in prop::collection::vec(
            (any_frame(), prop::array::uniform2(any_pose()), prop_oneof![any::<f64>(), 0.0..0.02f64]),
            1..8,
        )
    ) {
        let mut est = estimator();
        for (frame, holds, dt) in &steps {
            let e = est.update(frame, holds, *dt);
            prop_assert!(all_finite(e), "{:?}", e);
        }
    }
}

#[test]
fn the_true_com_is_world_from_torso_times_com_in_torso() {
    // The identity the estimator relies on: FK at the origin, then moved.
    let truth = standing(4.0 * DEG, -2.0 * DEG);
    let m = model();
    let mut poses = m.link_poses();
    m.forward_kinematics(&Isometry3::identity(), &truth.joints, &mut poses);
    let c = truth.world_from_torso * Point3::from(m.com(&poses));
    assert!((c.coords - truth.com).norm() < 1e-12);
}

/// The accelerometer reads 2° of roll that is not there (walking, the body's sway is taken for
/// tilt): the IMU alone moves the COM estimate by millimetres. The kinematic tilt correction
/// takes it out while a sole is flat (its four FSRs read), and holds, here at zero, while none is.
#[test]
fn the_kinematic_tilt_corrects_a_lying_accelerometer_over_a_flat_sole() {
    let truth = standing(3.0 * DEG, -4.0 * DEG);
    let mut f = frame(&truth, [0.5 * weight(); 2], [[0.0; 2]; 2]);
    let g = truth.world_from_torso.rotation.inverse() * Vector3::new(0.0, 0.0, GRAVITY);
    let lie = UnitQuaternion::from_euler_angles(2.0 * DEG, 0.0, 0.0);
    f.accel = accel_to_counts(lie * g);
    let run = |tau: f64, frame: &SensorFrame| {
        let params = EstimatorParams {
            kinematic_tilt_time_constant_s: tau,
            ..EstimatorParams::default()
        };
        let mut est = Estimator::new(&model(), TC, params).unwrap();
        for _ in 0..1000 {
            est.update(frame, &truth.footholds(), DT);
        }
        err3(est.estimate().com, truth.com)
    };
    let imu_only = run(0.0, &f);
    assert!(imu_only > 4e-3, "the IMU alone: {:.2} mm", imu_only * 1e3);
    let corrected = run(0.03, &f);
    assert!(corrected < 1e-3, "corrected: {:.2} mm", corrected * 1e3);
    // No sole flat (a sensor of each foot reads 0): nothing to correct from.
    let mut tipped = f;
    tipped.fsr[0][0] = 0;
    tipped.fsr[1][0] = 0;
    assert!((run(0.03, &tipped) - run(0.0, &tipped)).abs() < 1e-9);
    let bad = EstimatorParams {
        kinematic_tilt_time_constant_s: -0.1,
        ..EstimatorParams::default()
    };
    assert!(Estimator::new(&model(), TC, bad).is_err());
}
