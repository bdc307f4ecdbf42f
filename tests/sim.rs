//! The simulated DARwIn-OP (headless, in CI): physics, servos and sensors.

#![allow(clippy::unwrap_used)]

use capwalk::Side;
use capwalk::backend::sim::{SimParams, Simulator};
use capwalk::config::Config;
use capwalk::controller::{Controller, Setup};
use capwalk::model::{JointId, Joints, RobotModel};
use capwalk::sensors::fsr_to_force;
use capwalk::walking::lipm::GRAVITY;

/// The controller's standing posture, and a simulated robot ramped into it.
fn standing() -> (Controller, Simulator) {
    let config = Config::default_config().unwrap();
    let controller = Controller::new(&config, &Setup::from_config(&config)).unwrap();
    let model = RobotModel::darwin_op().unwrap();
    let mut sim = Simulator::new(&model, SimParams::default(), config.control.dt).unwrap();
    sim.ramp_to(&controller.output().joints, 1.5, 1.0).unwrap();
    (controller, sim)
}

#[test]
fn the_robot_stands_on_its_fsrs() {
    let (controller, mut sim) = standing();
    let weight = sim.mass() * GRAVITY;
    let targets = controller.output().joints;
    let start = sim.truth();
    let ticks = 1000; // 5 s
    let (mut mean_sum, mut worst_sum, mut worst_zmp) = (0.0f64, 0.0f64, 0.0f64);
    for _ in 0..ticks {
        sim.step_period(&targets).unwrap();
        let sum: f64 = sim
            .sensors()
            .fsr
            .iter()
            .flatten()
            .map(|&r| fsr_to_force(r))
            .sum();
        mean_sum += sum / f64::from(ticks);
        worst_sum = worst_sum.max((sum - weight).abs() / weight);
        let truth = sim.truth();
        let zmp = truth.zmp.unwrap();
        let d = ((zmp[0] - truth.com[0]).powi(2) + (zmp[1] - truth.com[1]).powi(2)).sqrt();
        worst_zmp = worst_zmp.max(d);
        assert!(
            truth.unsensed_force_n.abs() < 0.01 * weight,
            "the foot boxes carry load"
        );
    }
    let end = sim.truth();
    let yaw = |t: &capwalk::backend::sim::GroundTruth| t.world_from_torso.rotation.euler_angles().2;
    let drift = (end.world_from_torso.translation.vector
        - start.world_from_torso.translation.vector)
        .norm();
    println!(
        "standing 5 s: mean ΣFSR {:.2} % of m·g (worst tick {:.2} %), worst |ZMP − COM| {:.2} mm, \
         torso drift {:.1} mm, yaw drift {:.3} rad",
        100.0 * mean_sum / weight,
        100.0 * worst_sum,
        1000.0 * worst_zmp,
        1000.0 * drift,
        yaw(&end) - yaw(&start)
    );
    assert!(
        (mean_sum - weight).abs() < 0.02 * weight,
        "mean Σ FSR {mean_sum} N vs m·g {weight} N"
    );
    assert!(
        worst_sum < 0.05,
        "Σ FSR off by {:.1} % on some tick",
        100.0 * worst_sum
    );
    assert!(
        worst_zmp < 0.005,
        "ZMP {worst_zmp} m from the COM projection"
    );
    assert!(
        (end.world_from_torso.translation.z - 0.31).abs() < 0.005,
        "torso height {}",
        end.world_from_torso.translation.z
    );
    assert!(drift < 0.01, "the robot crept {drift} m");
}

#[test]
fn simulator_and_model_agree_on_the_kinematics() {
    let config = Config::default_config().unwrap();
    let model = RobotModel::darwin_op().unwrap();
    let mut sim = Simulator::new(&model, SimParams::default(), config.control.dt).unwrap();
    let mut q = Joints::default();
    q[JointId::LKnee] = -0.4;
    q[JointId::LHipPitch] = 0.2;
    q[JointId::LAnkleRoll] = 0.1;
    q[JointId::RHipRoll] = -0.1;
    sim.ramp_to(&q, 0.2, 0.0).unwrap();
    let truth = sim.truth();
    let mut poses = model.link_poses();
    model.forward_kinematics(&truth.world_from_torso, &truth.joints, &mut poses);
    for side in Side::BOTH {
        let fk = model.sole_pose(side, &poses);
        let simulated = truth.soles[side.index()];
        let d = (fk.translation.vector - simulated.translation.vector).norm();
        let a = fk.rotation.angle_to(&simulated.rotation);
        assert!(d < 1e-4 && a < 1e-3, "{side}: {d} m, {a} rad");
    }
    // The encoders report the joint angles to their resolution.
    let frame = sim.sensors();
    for id in JointId::ALL {
        let read = capwalk::sensors::ticks_to_angle(frame.encoders[id]);
        assert!((read - truth.joints[id]).abs() <= 0.5 / capwalk::sensors::TICKS_PER_RAD + 1e-6);
    }
}

#[test]
fn bad_parameters_are_named() {
    let model = RobotModel::darwin_op().unwrap();
    let params = SimParams {
        physics_dt: 0.003,
        ..SimParams::default()
    };
    let err = Simulator::new(&model, params, 0.005).err().unwrap();
    assert!(err.to_string().contains("physics_dt"), "{err}");
    let params = SimParams {
        friction: -1.0,
        ..SimParams::default()
    };
    let err = Simulator::new(&model, params, 0.005).err().unwrap();
    assert!(err.to_string().contains("friction"), "{err}");
}
