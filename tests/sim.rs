//! The simulated DARwIn-OP (headless, in CI): physics, servos and sensors.

#![allow(clippy::unwrap_used)]

use capwalk::Side;
use capwalk::backend::mx28::ServoConfig;
use capwalk::backend::sensor_model::SensorModel;
use capwalk::backend::sim::{ModelMismatch, SimParams, Simulator};
use capwalk::config::Config;
use capwalk::controller::{Controller, RunChoices};
use capwalk::model::{JointId, Joints, RobotModel};
use capwalk::sensors::fsr_to_force;
use capwalk::walking::lipm::GRAVITY;

/// The controller's standing posture, and a simulated robot ramped into it: the realistic MX-28
/// servos, with exact sensors (these tests check the physics through them).
fn standing() -> (Controller, Simulator) {
    standing_with(SimParams {
        sensors: SensorModel::ideal(),
        ..SimParams::default()
    })
}

fn standing_with(params: SimParams) -> (Controller, Simulator) {
    let config = Config::default_config().unwrap();
    let controller = Controller::new(&config, &RunChoices::from_config(&config)).unwrap();
    let model = RobotModel::darwin_op().unwrap();
    let mut sim = Simulator::new(&model, params, config.servo, config.control.dt).unwrap();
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
    // Friction that holds (src/backend/sim.rs): without friction in rapier's bias pass the robot
    // turned 0.16 rad on its feet in these 5 s.
    let yaw_drift = (yaw(&end) - yaw(&start)).abs();
    assert!(yaw_drift < 0.01, "the robot turned {yaw_drift} rad");
}

#[test]
fn simulator_and_model_agree_on_the_kinematics() {
    let config = Config::default_config().unwrap();
    let model = RobotModel::darwin_op().unwrap();
    let mut sim = Simulator::new(
        &model,
        SimParams::default(),
        ServoConfig::default(),
        config.control.dt,
    )
    .unwrap();
    assert!(
        capwalk::backend::Backend::encoders_measured(&sim),
        "the simulator's encoders measure the joints (the swing ankle levelling uses them)"
    );
    let mut q = Joints::default();
    q[JointId::LKnee] = -0.4;
    q[JointId::LHipPitch] = 0.2;
    q[JointId::LAnkleRoll] = 0.1;
    q[JointId::RHipRoll] = -0.1;
    // The arms and the head hang from the torso by impulse joints (src/backend/sim.rs
    // `insert_robot`): their encoders and links must agree with the model too.
    q[JointId::RShoulderPitch] = 0.6;
    q[JointId::LShoulderRoll] = 0.4;
    q[JointId::RElbow] = -0.7;
    q[JointId::HeadPan] = 0.3;
    q[JointId::HeadTilt] = 0.2;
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
    let mut links = 0;
    for (i, simulated) in sim.link_poses() {
        let fk = *poses.world_from_link(i);
        let d = (fk.translation.vector - simulated.translation.vector).norm();
        let a = fk.rotation.angle_to(&simulated.rotation);
        let name = &model.links()[i].name;
        assert!(d < 1e-3 && a < 3e-3, "{name}: {d} m, {a} rad");
        links += 1;
    }
    assert_eq!(links, 21, "the torso and a link per joint");
    // The encoders report the joint angles to their resolution.
    let frame = sim.sensors();
    for id in JointId::ALL {
        let read = capwalk::sensors::ticks_to_angle(frame.encoders[id]);
        assert!((read - truth.joints[id]).abs() <= 0.5 / capwalk::sensors::TICKS_PER_RAD + 1e-6);
    }
}

/// The arms and the head hang from the torso by impulse joints (src/backend/sim.rs
/// `insert_robot`): on a standing robot their servos still reach their goals. Measured on the
/// ideal servos (10 N·m/rad, the simplification alone): with the right arm held out 0.6 rad
/// forward its shoulder pitch droops 0.035 rad (0.012 rad when the whole robot was one
/// multibody), the other joints stay within 0.006 rad. (The MX-28 at the arms' P 8 is a
/// 2.9 N·m/rad spring: that arm droops 0.13 rad on the realistic model, as a real one would.)
#[test]
fn the_arms_and_head_follow_their_servos() {
    let (controller, mut sim) = standing_with(SimParams::default().ideal());
    let mut targets = controller.output().joints;
    let goals = [
        (JointId::RShoulderPitch, 0.6),
        (JointId::LShoulderRoll, 0.4),
        (JointId::RElbow, -0.7),
        (JointId::HeadPan, 0.3),
        (JointId::HeadTilt, 0.2),
    ];
    for (id, q) in goals {
        targets[id] = q;
    }
    for _ in 0..200 {
        sim.step_period(&targets).unwrap();
    }
    let truth = sim.truth();
    for (id, q) in goals {
        let e = truth.joints[id] - q;
        let bound = if id == JointId::RShoulderPitch {
            0.05
        } else {
            0.01
        };
        assert!(e.abs() < bound, "{id:?} {e} rad off its goal");
    }
    assert!(truth.world_from_torso.translation.z > 0.3, "the robot fell");
}

/// A physics blow-up (here a push no scenario may ask for: scenarios stop at 10 N·s) is an error
/// that says so and when, not a robot flying off, and a push that is not a number is refused by
/// name instead of reaching rapier; a run ends on these like on any backend error,
/// with the recording closed (`Session::abort`, the path `tests/robot.rs` checks for a bus that
/// dies).
#[test]
fn a_physics_blow_up_is_an_error_that_names_it() {
    let (controller, mut sim) = standing();
    sim.push([2000.0, 0.0]);
    let err = sim.step_period(&controller.output().joints).unwrap_err();
    let text = err.to_string();
    assert!(
        text.contains("physics blew up at t = ") && text.contains("m/s"),
        "{text}"
    );
    // A push that is not a number is refused by name before rapier sees it (it would panic).
    let (controller, mut sim) = standing();
    sim.push([f64::NAN, 0.0]);
    let err = sim.step_period(&controller.output().joints).unwrap_err();
    let text = err.to_string();
    assert!(
        text.contains("push") && text.contains("not finite"),
        "{text}"
    );
}

#[test]
fn bad_parameters_are_named() {
    let model = RobotModel::darwin_op().unwrap();
    // The error a simulator refuses to be built with, as text.
    let refused = |params: SimParams, servo: ServoConfig, period: f64| {
        Simulator::new(&model, params, servo, period)
            .err()
            .unwrap()
            .to_string()
    };
    let servo = ServoConfig::default();
    let err = refused(
        SimParams {
            physics_dt: 0.003,
            ..SimParams::default()
        },
        servo,
        0.005,
    );
    assert!(err.contains("physics_dt"), "{err}");
    let params = SimParams {
        mass_scale: 1.2,
        ..SimParams::default()
    };
    let mut heavy = Simulator::new(&model, params, servo, 0.005).unwrap();
    heavy.step_period(&Joints::default()).unwrap(); // rapier computes masses on the first step
    assert!(
        (heavy.mass() - 1.2 * model.total_mass()).abs() < 1e-3,
        "{}",
        heavy.mass()
    );
    let mut frozen = SimParams::default();
    frozen.legs.max_speed = 0.0;
    let err = refused(frozen, servo, 0.005);
    assert!(err.contains("legs"), "{err}");
    // A control period that is not whole physics steps is refused.
    for bad in [0.0, 0.0043, f64::NAN] {
        let err = refused(SimParams::default(), servo, bad);
        assert!(err.contains("period") || err.contains("dt"), "{err}");
    }
    let err = refused(
        SimParams {
            friction: -1.0,
            ..SimParams::default()
        },
        servo,
        0.005,
    );
    assert!(err.contains("friction"), "{err}");
    let mut params = SimParams::default();
    params.mx28.backlash_rad = f64::NAN;
    let err = refused(params, servo, 0.005);
    assert!(err.contains("backlash_rad"), "{err}");
    let params = SimParams {
        mismatch: ModelMismatch {
            torso_com_offset_m: [0.5, 0.0, 0.0],
            ..ModelMismatch::default()
        },
        ..SimParams::default()
    };
    let err = refused(params, servo, 0.005);
    assert!(err.contains("torso_com_offset"), "{err}");
    let flat = ServoConfig {
        battery_voltage: 0.0,
        ..ServoConfig::default()
    };
    let err = refused(SimParams::default(), flat, 0.005);
    assert!(err.contains("battery_voltage"), "{err}");
}

/// `capwalk calibrate` on the simulator finds a displaced torso COM: the offsets it finds with
/// the torso COM moved by 2 cm forward, and by 2 cm back and 1 cm left, differ from the one it
/// finds on the undisplaced robot (which absorbs the sensors' own static errors) by those moves
/// to within 3 mm; on exact sensors the undisplaced robot needs under 2 mm.
#[test]
fn calibration_finds_a_displaced_torso_com() {
    use capwalk::app::backends::BackendChoice;
    use capwalk::app::calibrate::calibrate;
    let config = Config::default_config().unwrap();
    let cal = |offset: [f64; 3], params: SimParams| {
        let sim = SimParams {
            mismatch: ModelMismatch {
                torso_com_offset_m: offset,
                ..ModelMismatch::default()
            },
            ..params
        };
        calibrate(&config, &BackendChoice::Sim(sim), 1.0).unwrap()
    };
    let exact = cal([0.0; 3], SimParams::default().ideal());
    assert!(
        exact.offset_m[0].hypot(exact.offset_m[1]) < 0.002,
        "{exact:?}"
    );
    let base = cal([0.0; 3], SimParams::default());
    for moved in [[0.02, 0.0, 0.0], [-0.02, 0.01, 0.0]] {
        let c = cal(moved, SimParams::default());
        for i in 0..2 {
            let found = c.offset_m[i] - base.offset_m[i];
            assert!(
                (found - moved[i]).abs() < 0.003,
                "{moved:?}: {c:?} vs {base:?}"
            );
        }
        assert_eq!(c.offset_m[2], 0.0);
    }
}

/// Runs a scenario on the simulator, saving the recording to `save`.
fn run(
    scenario: &capwalk::scenario::Scenario,
    stabilizer: capwalk::controller::Stabilizer,
    save: Option<std::path::PathBuf>,
) -> capwalk::app::summary::RunSummary {
    run_with(scenario, &options(stabilizer, save))
}

/// `scenario` with the CP controller on `config` instead of the shipped configuration.
fn run_on(
    config: &Config,
    scenario: &capwalk::scenario::Scenario,
) -> capwalk::app::summary::RunSummary {
    capwalk::app::run::run_sim(
        config,
        scenario,
        &options(capwalk::controller::Stabilizer::Cp, None),
    )
    .unwrap()
}

/// The default run options (shipped configuration, accurate physics, on the estimate).
fn options(
    stabilizer: capwalk::controller::Stabilizer,
    save: Option<std::path::PathBuf>,
) -> capwalk::app::run::RunOptions {
    capwalk::app::run::RunOptions {
        stabilizer,
        reference: Config::default_config().unwrap().gait.reference,
        sim: SimParams::default(),
        save,
        use_truth: false,
    }
}

fn run_with(
    scenario: &capwalk::scenario::Scenario,
    options: &capwalk::app::run::RunOptions,
) -> capwalk::app::summary::RunSummary {
    let config = Config::default_config().unwrap();
    capwalk::app::run::run_sim(&config, scenario, options).unwrap()
}

/// The issue's calibration target: with the simulated torso COM 2 cm forward of the model's, or 2
/// cm back, and the offset `calibrate` finds written into the configuration, scenario 1 meets its
/// targets (CP error RMS < 10 mm, max < 30 mm, ZMP in the region ≥ 95 %, the support sole never
/// tipped). Measured (`scripts/calibration-table.sh`, 2026-12-21): 8.6 / 24.7 mm, 97.0 % forward
/// and 8.8 / 28.2 mm, 95.5 % back (before calibrating 8.6 / 27.6 mm, 97.3 % and 10.3 / 28.8 mm,
/// 90.2 %; docs/simulator.md "`capwalk calibrate`").
#[test]
fn after_calibrating_a_displaced_torso_com_scenario_1_meets_its_targets() {
    use capwalk::app::backends::BackendChoice;
    let base = Config::default_config().unwrap();
    for x in [0.02, -0.02] {
        let sim = SimParams {
            mismatch: ModelMismatch {
                torso_com_offset_m: [x, 0.0, 0.0],
                ..ModelMismatch::default()
            },
            ..SimParams::default()
        };
        let c = capwalk::app::calibrate::calibrate(&base, &BackendChoice::Sim(sim), 2.0).unwrap();
        let dir = std::env::temp_dir().join(format!("capwalk-cal-{}-{x}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("cal.toml");
        capwalk::app::calibrate::write(&c, None, &file, false, "# test\n").unwrap();
        // Never replaced without being asked.
        let again = capwalk::app::calibrate::write(&c, None, &file, false, "");
        assert!(again.unwrap_err().to_string().contains("--force"));
        let config = Config::from_file(&file).unwrap();
        assert_eq!(config.model.torso_com_offset[2], 0.0);
        assert!((config.model.torso_com_offset[0] - c.offset_m[0]).abs() < 1e-4);
        let options = capwalk::app::run::RunOptions {
            sim,
            ..options(capwalk::controller::Stabilizer::Cp, None)
        };
        let s =
            capwalk::app::run::run_sim(&config, &scenario_file("paper-1.toml"), &options).unwrap();
        std::fs::remove_dir_all(&dir).ok();
        assert!(s.fall.is_none() && s.finished, "{x}: fell: {:?}", s.fall);
        assert!(
            s.cp_error_rms_m < 0.01,
            "{x}: CP error RMS {}",
            s.cp_error_rms_m
        );
        assert!(
            s.cp_error_max_m < 0.03,
            "{x}: CP error max {}",
            s.cp_error_max_m
        );
        assert!(
            s.zmp_in_region_share >= 0.95,
            "{x}: ZMP {}",
            s.zmp_in_region_share
        );
        assert_eq!(s.support_lifted_ticks, Some(0), "{x}: the sole tipped");
    }
}

/// `--physics fast` (one 5 ms step per control period, 3 solver iterations) still walks scenario 1
/// with every landing within 1 cm; its tracking is a little worse (docs/simulator.md). With
/// `--use-truth` too: the truth is fed in the plan's frame (the robot drifts ~8 cm in the world
/// over the walk), so the controller tracks as well as on its estimate.
#[test]
fn the_fast_physics_preset_walks_scenario_1_on_the_estimate_and_on_the_truth() {
    for use_truth in [false, true] {
        let options = capwalk::app::run::RunOptions {
            sim: SimParams::fast(),
            use_truth,
            ..options(capwalk::controller::Stabilizer::Cp, None)
        };
        let s = run_with(&scenario_file("paper-1.toml"), &options);
        assert!(
            s.fall.is_none() && s.finished,
            "{use_truth}: fell: {:?}",
            s.fall
        );
        assert_landings_within_1_cm(&s);
        assert!(
            s.cp_error_rms_m < 0.0125,
            "{use_truth}: CP error RMS {}",
            s.cp_error_rms_m
        );
        assert!(
            s.zmp_in_region_share > 0.9,
            "{use_truth}: ZMP in region {}",
            s.zmp_in_region_share
        );
    }
}

/// Stepping in place, standing again after `steps`, with one push at `trigger` (TOML lines).
fn stepping_in_place_with_a_push(
    trigger: &str,
    impulse: [f64; 2],
    steps: u32,
) -> capwalk::scenario::Scenario {
    let text = format!(
        "name = \"push\"\nunits = \"paper\"\nfirst_swing = \"right\"\nregion = \"paper\"\n\
         initial = [0.4, 0.4, 0.4, 0.4, 0, 0, 7.4, 7.4, 0, 0]\nstop_after_step = {steps}\n\
         max_duration = 20\n\n[[push]]\n{trigger}\nimpulse = [{}, {}]\n",
        impulse[0], impulse[1]
    );
    capwalk::scenario::Scenario::from_toml_str(&text, std::path::Path::new("push.toml")).unwrap()
}

fn scenario_file(name: &str) -> capwalk::scenario::Scenario {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assets/scenarios")
        .join(name);
    capwalk::scenario::Scenario::from_file(&path).unwrap()
}

/// The support sole never tips (no corner more than 1 mm off the ground outside touchdowns and
/// lift-offs, on the simulator's truth: `metrics::SOLE_LIFTED_M`); few support-foot FSRs at 0 in
/// single support (the CoP within about 2 mm of the FSR lines), and the ticks excused as an early
/// touchdown (the swing foot loaded in its landing before the planned one, docs/decisions.md)
/// few: landings at most 50 ms early on average. On the realistic simulator (backlash in the
/// ankles: the sole rocks by ±10 arcmin) a corner's FSR reads 0 for a period or two now and then
/// while the sole stays within 0.5 mm of the ground: 9 of 1107 single-support ticks on scenario 1,
/// 9 of 801 on scenario 2, 46 of 1840 on the 8 cm steps, 59 of 1841 turning in place, 50 of 2754
/// on the slow steps of stretch-to-t-max (docs/simulator.md). Bound: 3 % of single support.
fn assert_no_tipping(s: &capwalk::app::summary::RunSummary) {
    assert_no_tipping_within(s, 0.03);
}

/// [`assert_no_tipping`] with the support-foot FSRs at 0 on at most `share` of single support.
fn assert_no_tipping_within(s: &capwalk::app::summary::RunSummary, share: f64) {
    assert_eq!(
        s.support_lifted_ticks,
        Some(0),
        "{}: the support sole tipped (its highest corner {:?} m off the ground)",
        s.scenario,
        s.support_lift_max_m
    );
    assert!(
        f64::from(s.support_unloaded_ticks) <= share * f64::from(s.single_support_ticks),
        "{}: support foot FSR at 0 in {} of {} single-support ticks",
        s.scenario,
        s.support_unloaded_ticks,
        s.single_support_ticks
    );
    assert!(
        s.touchdown_ticks <= 10 * s.steps,
        "{}: {} early-touchdown ticks in {} steps",
        s.scenario,
        s.touchdown_ticks,
        s.steps
    );
    // The sorted counts cover what they sort: each tipping tick has one kind, and the ZMP misses
    // are the ticks the robot region's share leaves out.
    let k = s.tipping_kinds;
    let kinds = k.onto_inner_edge + k.onto_outer_edge + k.onto_heel + k.onto_toe;
    assert_eq!(kinds + k.one_corner + k.other, s.support_unloaded_ticks);
    assert!(k.second_half <= s.support_unloaded_ticks);
    let outside = (1.0 - s.zmp_in_robot_region_share) * f64::from(s.single_support_ticks);
    assert_eq!(
        f64::from(s.zmp_misses.ticks),
        outside.round(),
        "{}",
        s.scenario
    );
    assert!(s.zmp_misses.swing_loaded + s.zmp_misses.no_zmp <= s.zmp_misses.ticks);
}

fn assert_landings_within_1_cm(s: &capwalk::app::summary::RunSummary) {
    for l in &s.landings {
        assert!(
            l.error_m < 0.01,
            "step {} landed {} m off",
            l.step,
            l.error_m
        );
    }
}

#[test]
fn a_hard_push_is_a_fall_and_the_recording_is_flushed() {
    let scenario = stepping_in_place_with_a_push("time = 0.3", [0.0, 3.0], 6);
    let dir = std::env::temp_dir().join(format!("capwalk-push-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let rrd = dir.join("push.rrd");
    let s = run(
        &scenario,
        capwalk::controller::Stabilizer::Cp,
        Some(rrd.clone()),
    );
    let (t, reason) = s
        .fall
        .clone()
        .expect("a 3 N·s sideways push topples a 2.9 kg robot");
    assert!(t > 0.3 && t < 3.0, "fall at {t} s ({reason})");
    assert!(!s.finished);
    let r = read_back(&rrd);
    assert!(r.timed.contains("plots/robot/torso_tilt"));
    assert!(r.events.iter().any(|(_, e)| e.starts_with("fall: ")));
    std::fs::remove_dir_all(&dir).ok();
}

/// method.md/issue: a push the CP controller survives and the open-loop MWPG does not. Measured
/// (docs/simulator.md, `scripts/push-table.sh`): sideways towards the swing foot, during step
/// 4's single support, on the realistic simulator the CP controller survives 1.0 N·s (0.7 with the
/// step adjustment off), the bare MWPG 0.5 (on the ideal one 2.2 and 2.0, before the clip inside
/// the sole).
#[test]
fn the_cp_controller_survives_a_push_the_bare_mwpg_does_not() {
    let scenario =
        stepping_in_place_with_a_push("step = 4\ninto_single_support = 0.1", [0.0, 0.7], 8);
    let cp = run(&scenario, capwalk::controller::Stabilizer::Cp, None);
    let none = run(&scenario, capwalk::controller::Stabilizer::None, None);
    assert!(
        cp.fall.is_none() && cp.finished,
        "CP controller: {:?}",
        cp.fall
    );
    assert!(none.fall.is_some(), "the bare MWPG survived a 0.7 N·s push");
}

/// Issue 13: a push towards the swing foot harder than the sole alone catches (0.7 N·s with the
/// step adjustment off, 1.0 N·s with it on, the default: `scripts/push-table.sh
/// [--step-adjustment off]`, 2026-12-22) is caught by stepping out; without a push no step is
/// adjusted. The fall without the step is a tip on the simulator's truth first: the sole's corners
/// rise millimetres, which the scenarios that are not pushed never do (`assert_no_tipping`), so
/// the measure can fire.
#[test]
fn a_push_the_sole_does_not_catch_is_caught_by_a_step() {
    let scenario =
        stepping_in_place_with_a_push("step = 4\ninto_single_support = 0.1", [0.0, 1.0], 8);
    let on = Config::default_config().unwrap();
    assert!(on.step_adjustment.enabled, "on by default");
    let mut off = on;
    off.step_adjustment.enabled = false;
    let dir = std::env::temp_dir().join(format!("capwalk-step-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let rrd = dir.join("step.rrd");
    let recorded = options(capwalk::controller::Stabilizer::Cp, Some(rrd.clone()));
    let caught = capwalk::app::run::run_sim(&on, &scenario, &recorded).unwrap();
    let options = options(capwalk::controller::Stabilizer::Cp, None);
    let fell = capwalk::app::run::run_sim(&off, &scenario, &options).unwrap();
    assert!(
        caught.fall.is_none() && caught.finished,
        "with step adjustment: {:?}",
        caught.fall
    );
    assert!(caught.adjusted_steps >= 1);
    // The recording has it: the events `inspect` lists, the commanded and adjusted footholds.
    let report = capwalk::app::inspect::inspect(&rrd).unwrap();
    assert!(!report.step_adjustments.is_empty());
    assert!(
        report.step_adjustments[0]
            .text
            .starts_with("step 4 adjusted (left swing)")
    );
    assert_eq!(report.pushes.len(), 1);
    let r = read_back(&rrd);
    for path in [
        "world/footsteps/commanded",
        "world/footsteps/adjusted",
        "top/footsteps/commanded",
        "top/footsteps/adjusted",
    ] {
        assert!(r.timed.contains(path), "{path} not in the recording");
    }
    let _ = std::fs::remove_dir_all(&dir);
    assert!(fell.fall.is_some(), "the sole alone caught 1.0 N·s");
    assert_eq!(fell.adjusted_steps, 0);
    let lifted = fell.support_lifted_ticks.unwrap_or(0);
    let lift_max = fell.support_lift_max_m.unwrap_or(0.0);
    assert!(
        lifted >= 5 && lift_max > 0.005,
        "the sole tipped in {lifted} ticks, {lift_max} m up"
    );
    let quiet = stepping_in_place_with_a_push("step = 4\ninto_single_support = 0.1", [0.0, 0.0], 8);
    let walked = capwalk::app::run::run_sim(&on, &quiet, &options).unwrap();
    assert!(walked.finished && walked.fall.is_none());
    assert_eq!(
        walked.adjusted_steps, 0,
        "it must not step when nothing pushes"
    );
}

/// method.md §3.9: the ZMP controller's sign, proven in the simulator. A standing robot is driven by
/// the ZMP controller alone towards a desired ZMP 1 cm ahead of (or behind) where it stands; the
/// measured ZMP must move the same way.
#[test]
fn a_commanded_zmp_shift_moves_the_measured_zmp_the_same_way() {
    use capwalk::estimation::{Estimator, EstimatorParams};
    use capwalk::model::{BodyTarget, UpperBody, WholeBodySolver};
    use capwalk::walking::cp_control::ZmpController;
    use nalgebra::{Isometry3, UnitQuaternion, Vector3};

    let config = Config::default_config().unwrap();
    let model = RobotModel::darwin_op().unwrap();
    for shift in [0.01, -0.01] {
        let mut body = WholeBodySolver::new(model.clone());
        let upper = UpperBody::walk_ready();
        let posture = body.standing_posture(
            config.posture.torso_height,
            config.posture.stance_width,
            &upper,
        );
        // The sign of the ZMP controller, on the ideal simulator: on the realistic one the
        // response is buried in the standing robot's ±5 mm ZMP jitter and starts the wrong way
        // (the rotors' inertia: 10 mm back, then 16 mm forward within 0.07 s).
        let mut sim = Simulator::new(
            &model,
            SimParams::default().ideal(),
            ServoConfig::default(),
            config.control.dt,
        )
        .unwrap();
        sim.ramp_to(&posture.solution.joints, 1.5, 1.0).unwrap();
        let tc = (posture.com_height_m / GRAVITY).sqrt();
        let mut estimator = Estimator::new(&model, tc, EstimatorParams::default()).unwrap();
        let half = config.posture.stance_width / 2.0;
        let feet = [
            capwalk::walking::geometry::Pose2::new(0.0, half, 0.0),
            capwalk::walking::geometry::Pose2::new(0.0, -half, 0.0),
        ];
        for _ in 0..50 {
            sim.step_period(&posture.solution.joints).unwrap();
            estimator.update(&sim.sensors(), &feet, config.control.dt);
        }
        let start = estimator.estimate().zmp.unwrap();
        let desired = [start[0] + shift, start[1]];
        let mut zmp_control =
            ZmpController::new(config.zmp_control, model.total_mass(), posture.com_height_m);
        let com0 = posture.solution.com_world;
        let mut torso = posture.solution.world_from_torso.translation.vector;
        let mut moved = 0.0;
        let ticks = 40; // 0.2 s
        for _ in 0..ticks {
            let measured = estimator.estimate().zmp.unwrap();
            let c = zmp_control.update(
                [desired[0] - measured[0], desired[1] - measured[1]],
                config.control.dt,
            );
            let sole = |s: f64| Isometry3::translation(0.0, s * half, 0.0);
            let target = BodyTarget {
                com_world: Vector3::new(com0.x + c.offset[0], com0.y + c.offset[1], com0.z),
                torso_rotation: UnitQuaternion::identity(),
                world_from_left_sole: sole(1.0),
                world_from_right_sole: sole(-1.0),
                upper_body: upper,
            };
            let solution = body.solve(&target, &torso);
            torso = solution.world_from_torso.translation.vector;
            sim.step_period(&solution.joints).unwrap();
            let z = estimator
                .update(&sim.sensors(), &feet, config.control.dt)
                .zmp
                .unwrap();
            moved += (z[0] - start[0]) / f64::from(ticks);
        }
        println!(
            "commanded ZMP shift {shift:+} m: measured ZMP moved {moved:+.4} m on average over 0.2 s"
        );
        assert!(
            moved * shift > 0.0,
            "shift {shift}: measured ZMP moved {moved}"
        );
        assert!(
            moved.abs() > 0.1 * shift.abs(),
            "shift {shift}: measured ZMP hardly moved ({moved})"
        );
    }
}

/// The issue's limit walks: the longest forward step that walks cleanly (8 cm; 9 and 10 cm do not
/// fall but the swing foot drags, docs/simulator.md), turning in place at 20° per step, and
/// stepping sideways; no fall over 20 steps, and no foot slipping or stumbling (each lands within
/// 1 cm of its plan).
#[test]
fn long_steps_turning_and_sideways_walk_twenty_steps_without_a_fall() {
    for name in ["forward-8.toml", "turn-in-place.toml", "sideways.toml"] {
        let s = run(
            &scenario_file(name),
            capwalk::controller::Stabilizer::Cp,
            None,
        );
        assert!(s.fall.is_none(), "{name}: fell: {:?}", s.fall);
        assert!(s.finished && s.steps >= 20, "{name}: {} steps", s.steps);
        assert_landings_within_1_cm(&s);
        // Turning in place counts 44–69 tipping ticks of 1841 (2.4–3.7 %) when the mass is
        // scaled by 1 ± 0.0001…0.0003 or rapier rounds differently (docs/physics-speed.md): one
        // sample of that spread is no figure to hold at 3 %.
        let share = if name == "turn-in-place.toml" {
            0.04
        } else {
            0.03
        };
        assert_no_tipping_within(&s, share);
    }
}

/// What a recording holds, read back as any reader would (independently of `capwalk inspect`).
struct ReadBack {
    /// Entity paths (without the leading `/`) with data on `sim_time`.
    timed: std::collections::BTreeSet<String>,
    /// Scalars per path: (sim_time s, value), in time order.
    series: std::collections::BTreeMap<String, Vec<(f64, f64)>>,
    /// Event log: (sim_time s, text), in time order.
    events: Vec<(f64, String)>,
}

fn read_back(path: &std::path::Path) -> ReadBack {
    use capwalk::viz::readback;
    let mut r = ReadBack {
        timed: Default::default(),
        series: Default::default(),
        events: Vec::new(),
    };
    fn secs<T>(rows: Vec<(i64, T)>) -> impl Iterator<Item = (f64, T)> {
        rows.into_iter().map(|(t, v)| (t as f64 * 1e-9, v))
    }
    readback::for_each_chunk(path, |chunk| {
        if readback::sim_times_ns(chunk).is_empty() {
            return;
        }
        let path = readback::entity(chunk);
        r.timed.insert(path.clone());
        if path.starts_with("plots/") {
            let rows = secs(readback::scalar_rows(chunk));
            r.series.entry(path).or_default().extend(rows);
        } else if path == "events" {
            r.events.extend(secs(readback::text_rows(chunk)));
        }
    })
    .unwrap();
    for s in r.series.values_mut() {
        s.sort_by(|a, b| a.0.total_cmp(&b.0));
    }
    r.events.sort_by(|a, b| a.0.total_cmp(&b.0));
    r
}

/// The value of a stepped series at `t` (latest at or before).
fn value_at(series: &[(f64, f64)], t: f64) -> f64 {
    let i = series.partition_point(|(rt, _)| *rt <= t + 1e-9);
    series[i - 1].1
}

/// The run's own figures and `capwalk inspect`'s, from the recording alone, agree.
fn assert_inspect_matches(rrd: &std::path::Path, s: &capwalk::app::summary::RunSummary) {
    let report = capwalk::app::inspect::inspect(rrd).unwrap();
    assert!(report.warnings.is_empty(), "{:?}", report.warnings);
    assert_eq!(report.steps, s.steps);
    assert_eq!(report.falls.len(), usize::from(s.fall.is_some()));
    assert!((report.duration_s - s.recorded_span_s).abs() < 1e-6);
    assert!((report.cp_error_rms_m - s.cp_error_rms_m).abs() < 1e-9);
    assert!((report.cp_error_max_m - s.cp_error_max_m).abs() < 1e-9);
    assert_eq!(report.single_support_ticks as u32, s.single_support_ticks);
    // The regions are stored in f32: a ZMP within a µm of an edge may count differently.
    for (what, read, ran) in [
        ("region", report.zmp_in_region_share, s.zmp_in_region_share),
        (
            "robot region",
            report.zmp_in_robot_region_share,
            s.zmp_in_robot_region_share,
        ),
    ] {
        let ticks = (read - ran).abs() * f64::from(s.single_support_ticks);
        assert!(ticks <= 1.0 + 1e-9, "ZMP in the {what}: {read} vs {ran}");
    }
    assert_eq!(report.region_is_the_robots, s.region_is_the_robots);
    assert_eq!(report.command_changes, s.command_changes);
    let texts: Vec<&str> = report
        .modifications
        .iter()
        .map(|m| m.text.as_str())
        .collect();
    let ran: Vec<&str> = s.modifications.iter().map(String::as_str).collect();
    assert_eq!(texts, ran);
    // Every line has its typed record, and the modifications are read from their fields.
    assert!(report.events.iter().all(|e| e.record.is_some()));
    for m in &report.modifications {
        assert!((0.0..1.0).contains(&m.lambda), "{m:?}");
        assert!(m.text.starts_with(&format!("step {} ", m.step)), "{m:?}");
        assert_ne!(m.commanded, m.applied, "{m:?}");
    }
}

#[test]
fn paper_scenarios_walk_and_their_recordings_hold_the_whole_contract_that_inspect_reads() {
    let dir = std::env::temp_dir().join(format!("capwalk-contract-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // Scenario 1: every path, the mid-step change of T in step 3.
    let rrd = dir.join("paper-1.rrd");
    let s = run(
        &scenario_file("paper-1.toml"),
        capwalk::controller::Stabilizer::Cp,
        Some(rrd.clone()),
    );
    assert!(s.recording_error.is_none(), "{:?}", s.recording_error);
    assert!(s.fall.is_none(), "fell: {:?}", s.fall);
    assert!(s.finished && s.steps >= 14);
    // The issue's targets: CP error RMS below 1 cm and max below 3 cm; the support foot never
    // tips (no corner of its sole off the ground in single support); the measured ZMP in the allowable region in
    // at least 95 % of single-support ticks; every foot lands within 1 cm of where the plan put it
    // (relative to the support foot); the COM estimate within 1 cm RMS of the truth. docs/simulator.md
    // has the figures.
    assert!(s.cp_error_rms_m < 0.01, "CP error RMS {}", s.cp_error_rms_m);
    assert_no_tipping(&s);
    assert!(s.cp_error_max_m < 0.03, "CP error max {}", s.cp_error_max_m);
    assert!(
        s.zmp_in_region_share >= 0.95,
        "ZMP in region {}",
        s.zmp_in_region_share
    );
    // Most misses are the first periods of a single support, the swing foot still loaded: on
    // one foot the share is higher.
    assert!(
        s.zmp_in_robot_region_on_one_foot_share > s.zmp_in_robot_region_share,
        "on one foot {}, by the plan {}",
        s.zmp_in_robot_region_on_one_foot_share,
        s.zmp_in_robot_region_share
    );
    assert_eq!(s.landings.len(), 14);
    assert_landings_within_1_cm(&s);
    assert!(
        s.com_estimate_error_rms_m < 0.01,
        "COM estimate error RMS {}",
        s.com_estimate_error_rms_m
    );
    let r = read_back(&rrd);
    let model = capwalk::model::RobotModel::darwin_op().unwrap();
    let links: Vec<String> = model.link_names().map(capwalk::viz::paths::link).collect();
    for p in capwalk::viz::paths::METHOD_PATHS
        .iter()
        .copied()
        .chain(["world/com/true", "events"])
        .chain(capwalk::viz::paths::SOLE_TILT)
        .chain(capwalk::viz::paths::SOLE_LIFT)
        .chain(links.iter().map(String::as_str))
    {
        assert!(r.timed.contains(p), "{p} has no data on sim_time");
    }
    let (t_change, text) = r
        .events
        .iter()
        .find(|(_, e)| e.starts_with("step 3 ") && e.contains("command_change"))
        .expect("the change 0.2 s into step 3 is manipulated at once");
    let t_series = &r.series["plots/mwpg/T"];
    let before = value_at(t_series, t_change - 0.005);
    let after = value_at(t_series, *t_change);
    // T of the plan in force: the 0.4 s single support, then, 0.2 s into it, the manipulated
    // plan's 0.134 s remaining (method.md §3.4; 0.130 s without the holding margin, `capwalk
    // plan`'s figures in docs/plan.md).
    assert!(
        (before - 0.4).abs() < 1e-3 && (after - 0.134).abs() < 2e-3,
        "T {before} → {after} ({text})"
    );
    let lambda = value_at(&r.series["plots/mwpg/lambda"], *t_change);
    assert!((lambda - 0.811).abs() < 0.01, "λ {lambda}");
    assert_inspect_matches(&rrd, &s);
    // Cut short, it is called truncated; something else is not a recording.
    let bytes = std::fs::read(&rrd).unwrap();
    for (n, what) in [(0, "truncated"), (3, "truncated"), (100, "truncated")] {
        let cut = dir.join(format!("cut-{n}.rrd"));
        std::fs::write(&cut, &bytes[..n]).unwrap();
        let e = capwalk::app::inspect::inspect(&cut)
            .unwrap_err()
            .to_string();
        assert!(e.contains(what), "{n} bytes: {e}");
    }
    let other = dir.join("other.rrd");
    std::fs::write(&other, b"name = \"not a recording\"\n").unwrap();
    let e = capwalk::app::inspect::inspect(&other)
        .unwrap_err()
        .to_string();
    assert!(e.contains("not a readable Rerun recording"), "{e}");
    // A file cut short is summarised as far as it goes, with a warning; garbage is refused.
    let bytes = std::fs::read(&rrd).unwrap();
    let cut = dir.join("cut.rrd");
    std::fs::write(&cut, &bytes[..bytes.len() * 6 / 10]).unwrap();
    match capwalk::app::inspect::inspect(&cut) {
        Ok(report) => {
            assert!(!report.warnings.is_empty(), "no warning for a cut file");
            assert!(
                report.warnings[0].contains("footer"),
                "{:?}",
                report.warnings
            );
            assert!(report.duration_s <= s.recorded_span_s + 1e-9);
        }
        Err(e) => assert!(e.to_string().contains("cut.rrd"), "{e}"),
    }
    let garbage = dir.join("garbage.rrd");
    std::fs::write(&garbage, b"this is not a recording at all").unwrap();
    let err = capwalk::app::inspect::inspect(&garbage).unwrap_err();
    assert!(err.to_string().contains("garbage.rrd"), "{err}");
    assert!(capwalk::app::inspect::inspect(&dir.join("missing.rrd")).is_err());
    // A minute of walking fits in 20 MB (docs/benchmarks.md).
    let mb_per_min = std::fs::metadata(&rrd).unwrap().len() as f64 / 1e6 / (s.duration_s / 60.0);
    assert!(mb_per_min < 20.0, "{mb_per_min:.1} MB/min");

    // Scenario 2: the infeasible third step in the events and in λ.
    let rrd2 = dir.join("paper-2.rrd");
    let s2 = run(
        &scenario_file("paper-2.toml"),
        capwalk::controller::Stabilizer::Cp,
        Some(rrd2.clone()),
    );
    assert!(s2.fall.is_none(), "fell: {:?}", s2.fall);
    assert!(s2.finished && s2.steps >= 10);
    assert_landings_within_1_cm(&s2);
    // The same targets. The reduced region (P ±3 mm, Q 2.5 / −1.5 mm) is a planning constraint
    // (method.md §3.5): the MWPG's nominal ZMP stays in it throughout (that is what makes step 3
    // infeasible), while the measured ZMP, which the CP feedback moves by several mm, is held to
    // the robot's allowable region, the one the sole can carry (docs/decisions.md).
    assert!(
        s2.cp_error_rms_m < 0.01,
        "CP error RMS {}",
        s2.cp_error_rms_m
    );
    assert!(
        s2.cp_error_max_m < 0.03,
        "CP error max {}",
        s2.cp_error_max_m
    );
    assert_no_tipping(&s2);
    assert_eq!(
        s2.nominal_zmp_in_region_share, 1.0,
        "nominal ZMP out of the reduced region"
    );
    assert!(
        s2.zmp_in_robot_region_share >= 0.95,
        "ZMP in the robot's region {}",
        s2.zmp_in_robot_region_share
    );
    assert!(
        s2.com_estimate_error_rms_m < 0.01,
        "COM estimate error RMS {}",
        s2.com_estimate_error_rms_m
    );
    let r2 = read_back(&rrd2);
    let (t_mod, _) = r2
        .events
        .iter()
        .find(|(_, e)| e.starts_with("step 3 ") && e.contains("infeasible (λ = 0.885"))
        .expect("step 3 of scenario 2 is modified by Algorithm 1");
    let lambda = value_at(&r2.series["plots/mwpg/lambda"], *t_mod);
    assert!((lambda - 0.885).abs() < 1e-3, "λ {lambda}");
    assert_eq!(s2.modifications.len(), 1);
    assert_inspect_matches(&rrd2, &s2);
    std::fs::remove_dir_all(&dir).ok();
}

/// A live (paced) run killed with SIGINT closes its recording, and `inspect` reads it whole.
#[test]
fn a_run_interrupted_with_sigint_leaves_a_whole_recording() {
    let dir = std::env::temp_dir().join(format!("capwalk-sigint-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let rrd = dir.join("interrupted.rrd");
    let scenario =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenarios/paper-1.toml");
    let child = std::process::Command::new(env!("CARGO_BIN_EXE_capwalk"))
        .args(["run", "--headless", "--json", "--scenario"])
        .arg(&scenario)
        .arg("--save")
        .arg(&rrd)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Settling takes a few seconds of wall time; then it walks in real time.
    std::thread::sleep(std::time::Duration::from_secs(6));
    let killed = std::process::Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let out = child.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("\"ended\":\"interrupted\""), "{stdout}");
    let report = capwalk::app::inspect::inspect(&rrd).unwrap();
    assert!(report.warnings.is_empty(), "{:?}", report.warnings);
    assert!(report.ticks > 100 && report.duration_s < 12.0, "{report:?}");
    let r = read_back(&rrd);
    assert!(r.events.iter().any(|(_, e)| e.starts_with("interrupted")));
    std::fs::remove_dir_all(&dir).ok();
}

/// Keys pressed at given polls (one poll per control tick).
struct TimedKeys {
    poll: usize,
    keys: Vec<(usize, crossterm::event::KeyCode)>,
}

impl capwalk::input::keyboard::KeySource for TimedKeys {
    fn next_key(&mut self) -> Option<crossterm::event::KeyEvent> {
        // Called until it returns None once per poll: count polls on the None.
        match self.keys.first() {
            Some(&(at, code)) if at <= self.poll => {
                self.keys.remove(0);
                Some(crossterm::event::KeyEvent::new(
                    code,
                    crossterm::event::KeyModifiers::NONE,
                ))
            }
            _ => {
                self.poll += 1;
                None
            }
        }
    }
}

/// The keyboard drives the same loop as a script: start, two presses of ↑ (2 cm steps), a push,
/// an e-stop (the posture is held: the joint targets stop changing), a resume (two presses of
/// `r`: the first only arms it), walking again, Esc. The recording says so.
#[test]
fn the_keyboard_drives_the_simulated_robot_and_the_e_stop_holds_the_posture() {
    use crossterm::event::KeyCode;
    let config = Config::default_config().unwrap();
    let dir = std::env::temp_dir().join(format!("capwalk-keys-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let rrd = dir.join("keys.rrd");
    let keys = TimedKeys {
        poll: 0,
        keys: vec![
            (10, KeyCode::Char(' ')),
            (300, KeyCode::Up),
            (300, KeyCode::Up),
            (900, KeyCode::Char('p')),
            // In the double support after step 7 (an e-stop in single support leaves the robot
            // on one foot, and it tips).
            (1220, KeyCode::Char('x')),
            (1400, KeyCode::Char('r')),
            (1500, KeyCode::Char('r')),
            (1800, KeyCode::Char(' ')),
            (2600, KeyCode::Char(' ')),
            (3000, KeyCode::Esc),
        ],
    };
    let mut input = capwalk::input::keyboard::KeyboardInput::new(keys, &config.input());
    let options = capwalk::app::live::LiveOptions {
        backend: capwalk::app::backends::BackendChoice::Sim(SimParams::default()),
        use_truth: false,
        setup: capwalk::controller::RunChoices::from_config(&config),
        sinks: capwalk::viz::Sinks {
            save: Some(rrd.clone()),
            ..Default::default()
        },
        paced: false,
        max_duration_s: Some(20.0),
        status: false,
    };
    let never = std::sync::atomic::AtomicBool::new(false);
    let live =
        capwalk::app::live::run_live(&config, &options, "keyboard", &mut input, &never).unwrap();
    assert_eq!(live.ended, capwalk::app::summary::RunEnd::Quit);
    assert!(live.run.fall.is_none(), "{:?}", live.run.fall);
    assert!(live.run.steps >= 4, "{} steps", live.run.steps);
    // The two presses of ↑ (one poll), walking again after the resume (a resumed walker
    // stands in place, as after a stop), the stop.
    assert_eq!(live.run.command_changes, 3);
    let r = read_back(&rrd);
    let forward = &r.series["plots/command/F_r"];
    assert!(
        forward.iter().any(|(_, v)| (v - 0.02).abs() < 1e-9),
        "2 cm steps applied"
    );
    let e_stop = r
        .events
        .iter()
        .find(|(_, e)| e.starts_with("e-stop"))
        .expect("the e-stop is in the event log")
        .0;
    // The push goes along the arrow last pressed: ↑, forward (the robot faces the world's +x).
    assert!(
        r.events
            .iter()
            .any(|(_, e)| e.starts_with("push: (1.00, 0.00)"))
    );
    let at = |prefix: &str| {
        r.events
            .iter()
            .filter(|(_, e)| e.starts_with(prefix))
            .map(|(t, _)| *t)
            .collect::<Vec<_>>()
    };
    // The first `r` only arms the resume; the second resumes.
    let armed = at("resume: press again");
    let resumed = at("resumed:");
    assert_eq!(armed.len(), 1, "{armed:?}");
    assert_eq!(resumed.len(), 1, "{resumed:?}");
    let resumed = resumed[0];
    assert!(
        e_stop + 0.8 < armed[0] && armed[0] + 0.4 < resumed,
        "{e_stop} {armed:?} {resumed}"
    );
    // Held: no controller tick between the e-stop and the resume (the plots pause there), and
    // the robot is up…
    let cp = &r.series["plots/cp/error"];
    assert!(
        !cp.iter()
            .any(|(t, _)| *t > e_stop + 1e-9 && *t < resumed - 1e-9),
        "plots go on after the e-stop"
    );
    // …but time goes on: the held robot and its torso are logged while held.
    let tilt = &r.series["plots/robot/torso_tilt"];
    assert!(
        tilt.iter().any(|(t, _)| *t > e_stop + 0.4 && *t < resumed),
        "nothing logged while held"
    );
    // Standing control again, then walking again on space: steps land after the resume.
    let landings_after = r
        .events
        .iter()
        .filter(|(t, e)| *t > resumed && e.contains("foot lands at"))
        .count();
    assert!(
        landings_after >= 4,
        "{landings_after} landings after the resume"
    );
    assert!(
        cp.last().unwrap().0 > resumed + 5.0,
        "the controller runs after the resume"
    );
    let report = capwalk::app::inspect::inspect(&rrd).unwrap();
    assert!(report.warnings.is_empty(), "{:?}", report.warnings);
    // The recording covers the whole run, the held part too.
    assert!(
        (report.duration_s - live.run.recorded_span_s).abs() < 1e-6,
        "{} vs {}",
        report.duration_s,
        live.run.recorded_span_s
    );
    assert!(
        report.duration_s > e_stop + 0.4 - 0.01,
        "{}",
        report.duration_s
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// The fall mechanisms of sudden driving (issue 11), as named scenarios: a full reversal in the
/// middle of a single support, a change that stretches a slow step to t_max, full forward with
/// short steps from standing, the shortest single support with 6 cm steps changed to from slow
/// steps (no placement at it is feasible from them: the walker takes a shorter step at the new
/// period, `feasibility.blend_timing`, and then the fast steps) and from standing backwards
/// (shortened to what the swing foot can travel, `feasibility.max_swing_speed`; without it the
/// robot falls). Each walks to its end with no fall, no support-foot tipping (but for a few early
/// touchdowns of the slow steps), the CP within 40 mm of the reference and every landing within
/// 1 cm of its plan.
#[test]
fn the_fall_mechanisms_of_sudden_driving_walk() {
    for name in [
        "reversal-mid-step.toml",
        "stretch-to-t-max.toml",
        "full-forward-from-standing.toml",
        "fast-long-steps.toml",
        "fast-backward-steps.toml",
    ] {
        let s = run(
            &scenario_file(name),
            capwalk::controller::Stabilizer::Cp,
            None,
        );
        assert!(s.fall.is_none() && s.finished, "{name}: fell: {:?}", s.fall);
        assert_no_tipping(&s);
        assert!(
            s.cp_error_max_m < 0.04,
            "{name}: CP error max {} m at {} s",
            s.cp_error_max_m,
            s.cp_error_max_t_s
        );
        assert_landings_within_1_cm(&s);
        if name == "fast-long-steps.toml" {
            // The fast steps are taken: 16 steps of 0.6 s single support would be 1920 ticks.
            assert!(
                s.single_support_ticks < 1000,
                "{name}: {} single-support ticks",
                s.single_support_ticks
            );
        }
    }
    // The fast backward steps as the gait plans them, with no bound on the swing and no step
    // adjustment: a fall. (The step adjustment, counting on the allowable region, keeps the
    // unbounded robot up, CP error 11 cm at most: docs/stress.md "Swing speed".)
    let mut unbounded = Config::default_config().unwrap();
    unbounded.feasibility.max_swing_speed = 0.0;
    unbounded.feasibility.max_swing_acceleration = 0.0;
    unbounded.step_adjustment.enabled = false;
    let s = run_on(&unbounded, &scenario_file("fast-backward-steps.toml"));
    assert!(s.fall.is_some(), "fast-backward-steps walked unbounded");
}

/// A script at the corners of `[limits]` (assets/scenarios/limits-corners.toml; issue 11: no
/// legal command sequence may make it fall): each corner given in the middle of a single support
/// and held for five steps. It walks to its end with the CP within 60 mm of the reference
/// (29 mm on the release build with the reach check, 43 mm before, 2026-12-21). Its commands are
/// checked against the shipped limits first, so it cannot drift outside them.
#[test]
fn a_script_at_the_corners_of_the_limits_walks() {
    let file = scenario_file("limits-corners.toml");
    file.check_limits(&Config::default_config().unwrap().limits)
        .unwrap();
    let s = run(&file, capwalk::controller::Stabilizer::Cp, None);
    assert!(s.fall.is_none() && s.finished, "fell: {:?}", s.fall);
    assert!(
        s.cp_error_max_m < 0.06,
        "CP error max {} m at {} s",
        s.cp_error_max_m,
        s.cp_error_max_t_s
    );
}

/// A corner of `[limits]` out of the legs' reach (assets/scenarios/out-of-reach.toml: 9 cm
/// backward steps 10.4 cm apart turning 20°, at 1 s single and double supports): Algorithm 1's
/// reach check (`feasibility.check_reach`) shortens the steps, and the robot walks to its stop, its
/// IK clamping at most once a step (the last ticks of a landing: 5 in 10 steps with the kinematic
/// tilt correction, 0 before it); without the check the IK clamps the swing foot and the robot
/// falls (at 5.8 s on the release build, 2026-12-22).
#[test]
fn a_command_out_of_reach_is_shortened_to_what_the_legs_land() {
    let file = scenario_file("out-of-reach.toml");
    file.check_limits(&Config::default_config().unwrap().limits)
        .unwrap();
    let s = run(&file, capwalk::controller::Stabilizer::Cp, None);
    assert!(s.fall.is_none() && s.finished, "fell: {:?}", s.fall);
    assert!(
        (s.ik_clamps as usize) <= s.landings.len(),
        "{} IK clamps in {} steps with the reach check",
        s.ik_clamps,
        s.landings.len()
    );
    assert!(
        s.outcomes.modified >= 1,
        "nothing shortened: {:?}",
        s.outcomes
    );
    let mut unchecked = Config::default_config().unwrap();
    unchecked.feasibility.check_reach = false;
    let s = run_on(&unchecked, &file);
    assert!(s.ik_clamps > 0, "no IK clamp without the reach check");
    assert!(s.fall.is_some(), "walked without the reach check");
}

/// The fall of a push while walking (issue 11, random drive 193): 0.53 N·s backwards and towards
/// the swing foot into a slow forward step rolls the support foot onto its heel. The default walks
/// on to its stop, every landing within 1 cm of its plan; so do the step adjustment off and the
/// step adjustment counting on the allowable region (`hold_within = "region"`). Counting on the
/// whole sole (now the sole less 8 mm, the default) it fell in the step after until the kinematic
/// tilt correction (2026-12-22). Since `gait.late_change_share` the scenario walks 9 steps instead
/// of 10 (a change late in a slow step waits for the next one) and the sole catches the push
/// without a step (8 adjustment events before, none now; stepping out is
/// `a_push_the_sole_does_not_catch_is_caught_by_a_step`'s).
#[test]
fn a_push_while_walking_is_caught_by_the_step() {
    use capwalk::walking::step_adjustment::HoldWithin;
    let file = scenario_file("push-while-walking.toml");
    let s = run(&file, capwalk::controller::Stabilizer::Cp, None);
    assert!(s.fall.is_none() && s.finished, "fell: {:?}", s.fall);
    assert_eq!(s.adjusted_steps, 0);
    assert_landings_within_1_cm(&s);
    let default = Config::default_config().unwrap();
    assert_eq!(default.step_adjustment.hold_within, HoldWithin::Sole);
    for (name, config) in [
        ("off", {
            let mut c = default;
            c.step_adjustment.enabled = false;
            c
        }),
        ("region", {
            let mut c = default;
            c.step_adjustment.hold_within = HoldWithin::Region;
            c
        }),
    ] {
        let s = run_on(&config, &file);
        assert!(s.fall.is_none() && s.finished, "{name} fell: {:?}", s.fall);
        assert_landings_within_1_cm(&s);
    }
}

/// Seeded random gamepad-like drives (`capwalk stress`'s generator: mid-step changes, reversals,
/// period changes, stick release, stand and walk again, pushes) do not make the robot fall, and
/// keep the CP near the reference and the ZMP in the region. A few 20 s drives; `capwalk stress
/// --drives 200` is the full measure (docs/stress.md).
#[test]
fn seeded_random_drives_do_not_make_it_fall() {
    use capwalk::app::stress::{StressOptions, stress};
    let config = Config::default_config().unwrap();
    let options = StressOptions {
        drives: 4,
        seed: 9000,
        params: capwalk::input::random_drive::DriveParams {
            duration_s: 20.0,
            ..Default::default()
        },
        jobs: 2,
        setup: RunChoices::from_config(&config),
        sim: SimParams::default(),
        save_failures: None,
    };
    let stop = std::sync::atomic::AtomicBool::new(false);
    let report = stress(&config, &options, &stop, |_, _, _| {}).unwrap();
    assert_eq!(report.completed, 4);
    assert_eq!(report.falls + report.errors, 0, "{}", report.to_text());
    // What every drive keeps (the targets proper are `capwalk stress`'s, docs/stress.md): before
    // the reference was fixed the same kind of drives had CP errors of 136 mm (median) and fell
    // in 4 of 24.
    for d in &report.per_drive {
        // On the realistic simulator with the kinematic tilt correction and pushes of 0.2–0.4
        // N·s (2026-12-22): CP RMS 6.4–9.2 mm, max 22–43 mm, ZMP in the region 90.5–95.0 %, no
        // sole tipping (before them: 11.4–12.8 mm, max to 65 mm, 87 %).
        assert!(d.cp_error_rms_m < 0.012, "{}", report.to_text());
        assert!(d.cp_error_max_m < 0.06, "{}", report.to_text());
        assert!(d.zmp_in_region_share > 0.85, "{}", report.to_text());
        assert_eq!(d.support_lifted_ticks, 0, "{}", report.to_text());
    }
}

/// A small WebDriver client (W3C protocol, JSON over HTTP/1.1) for Debian's chromedriver.
mod webdriver {
    use std::io::{Read as _, Write as _};

    /// One request; the `value` of the answer.
    pub fn call(port: u16, method: &str, path: &str, body: &str) -> serde_json::Value {
        let mut s = std::net::TcpStream::connect(("127.0.0.1", port)).expect("chromedriver");
        s.set_read_timeout(Some(std::time::Duration::from_secs(120)))
            .expect("timeout");
        write!(
            s,
            "{method} {path} HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n\
             Content-Length: {}\r\nConnection: close\r\n\r\n{body}",
            body.len()
        )
        .expect("request");
        // The answer: headers, then `Content-Length` bytes (the driver may keep the connection).
        let mut answer = Vec::new();
        let mut chunk = [0u8; 65536];
        let body_len = loop {
            let n = s
                .read(&mut chunk)
                .unwrap_or_else(|e| panic!("{method} {path}: {e}"));
            assert!(n > 0, "{method} {path}: the driver closed the connection");
            answer.extend_from_slice(&chunk[..n]);
            let Some(end) = answer.windows(4).position(|w| w == b"\r\n\r\n") else {
                continue;
            };
            let head = String::from_utf8_lossy(&answer[..end]).to_ascii_lowercase();
            let len = head
                .lines()
                .find_map(|l| l.strip_prefix("content-length:"))
                .and_then(|v| v.trim().parse::<usize>().ok())
                .expect("Content-Length");
            answer.drain(..end + 4);
            break len;
        };
        while answer.len() < body_len {
            let n = s
                .read(&mut chunk)
                .unwrap_or_else(|e| panic!("{method} {path}: {e}"));
            assert!(n > 0, "{method} {path}: the answer was cut short");
            answer.extend_from_slice(&chunk[..n]);
        }
        let v: serde_json::Value = serde_json::from_slice(&answer[..body_len]).expect("JSON");
        v["value"].clone()
    }

    pub fn free_port() -> u16 {
        std::net::TcpListener::bind("127.0.0.1:0")
            .and_then(|l| l.local_addr())
            .map(|a| a.port())
            .expect("a free port")
    }
}

/// How many pixels of `png` are within 40 (per channel) of `rgb`.
fn pixels_near(png: &[u8], rgb: [u8; 3]) -> usize {
    let decoder = png::Decoder::new(std::io::Cursor::new(png));
    let mut reader = decoder.read_info().expect("a PNG");
    let mut buf = vec![0; reader.output_buffer_size().expect("size")];
    let info = reader.next_frame(&mut buf).expect("a frame");
    let channels = info.color_type.samples();
    buf[..info.buffer_size()]
        .chunks(channels)
        .filter(|p| {
            p.len() >= 3 && (0..3).all(|i| (i32::from(p[i]) - i32::from(rgb[i])).abs() <= 40)
        })
        .count()
}

/// `capwalk run --web`: the app serves the web viewer and its data; headless Chromium (Debian's,
/// installed by `make test`'s set-up) loads the page and shows the robot's plots: its screenshot
/// holds the reference CP's green and the measured CP's blue lines.
#[test]
fn the_web_viewer_shows_the_run_in_a_browser() {
    use base64::Engine as _;
    const LIVE_LEAST: usize = 120;
    const REVIEW_LEAST: usize = 300;
    let config = Config::default_config().unwrap();
    let driver_port = webdriver::free_port();
    let mut driver = std::process::Command::new("chromedriver")
        .arg(format!("--port={driver_port}"))
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("chromedriver (installed by scripts/system-deps.sh test)");
    let web = capwalk::viz::WebViewer {
        page_port: webdriver::free_port(),
        data_port: webdriver::free_port(),
        open_browser: false,
    };
    let rrd = std::env::temp_dir().join(format!("capwalk-web-{}.rrd", std::process::id()));
    let sinks = capwalk::viz::Sinks {
        web: Some(web),
        save: Some(rrd.clone()),
        ..Default::default()
    };
    let model = config.model.robot_model().unwrap();
    let (recorder, hints) = capwalk::viz::Recorder::open(
        &sinks,
        "web",
        &model,
        capwalk::viz::RecorderParams::default(),
    )
    .unwrap();
    assert!(
        hints
            .iter()
            .any(|h| h.starts_with("web viewer: http://127.0.0.1:")),
        "{hints:?}"
    );
    let url = recorder.web_url().expect("a web viewer").to_owned();
    let scenario = scenario_file("paper-1.toml");
    let backend = capwalk::backend::AnyBackend::Simulated(Box::new(
        Simulator::new(
            &model,
            SimParams::default(),
            config.servo,
            config.control.dt,
        )
        .unwrap(),
    ));
    let mut session = capwalk::app::session::Session::new(
        &config,
        &RunChoices::from_config(&config),
        false,
        backend,
        recorder,
        "web",
    )
    .unwrap();
    let mut input = capwalk::input::script::ScriptInput::new(scenario);
    for _ in 0..800 {
        session.tick(&mut input, None).unwrap();
    }
    session.recorder().flush().unwrap();
    // The driver listens within a few seconds.
    let start = std::time::Instant::now();
    while std::net::TcpStream::connect(("127.0.0.1", driver_port)).is_err() {
        assert!(start.elapsed().as_secs() < 20, "chromedriver did not start");
        std::thread::sleep(std::time::Duration::from_millis(200));
    }
    // No waiting for the page's "load": the viewer streams from the data server for as long as
    // it is open.
    let caps = r#"{"capabilities":{"alwaysMatch":{"browserName":"chrome","pageLoadStrategy":"none","goog:chromeOptions":
        {"binary":"/usr/bin/chromium","args":["--headless=new","--no-sandbox",
        "--use-angle=swiftshader","--enable-unsafe-swiftshader","--ignore-gpu-blocklist",
        "--window-size=1400,900"]}}}}"#;
    let id = webdriver::call(driver_port, "POST", "/session", caps)["sessionId"]
        .as_str()
        .expect("a browser session")
        .to_owned();
    // The viewer's Wasm compiles in software (tens of seconds here): look until the plots show.
    // `least`: pixels of each colour that count as the plots shown. Live, the plots span the
    // last 20 s and the 4 s run fills a fifth of them; a recording's span its whole run.
    let shows_the_cp_plots = |url: &str, name: &str, least: usize| {
        let body = serde_json::json!({ "url": url }).to_string();
        webdriver::call(driver_port, "POST", &format!("/session/{id}/url"), &body);
        let (mut green, mut blue) = (0, 0);
        let start = std::time::Instant::now();
        while start.elapsed().as_secs() < 150 && (green < least || blue < least) {
            std::thread::sleep(std::time::Duration::from_secs(5));
            let shot =
                webdriver::call(driver_port, "GET", &format!("/session/{id}/screenshot"), "");
            let png = base64::engine::general_purpose::STANDARD
                .decode(shot.as_str().expect("base64 PNG"))
                .expect("a PNG");
            std::fs::write(std::env::temp_dir().join(name), &png).ok();
            green = pixels_near(&png, [30, 190, 60]);
            blue = pixels_near(&png, [40, 110, 255]);
        }
        (green, blue)
    };
    let (green, blue) = shows_the_cp_plots(&url, "capwalk-web.png", LIVE_LEAST);
    let summary = session.finish(false);
    assert!(summary.fall.is_none());
    // `capwalk view`: the saved recording, served on its own, in the same browser.
    let served = capwalk::viz::sinks::serve_recording(
        &rrd,
        &capwalk::viz::WebViewer {
            page_port: webdriver::free_port(),
            data_port: webdriver::free_port(),
            open_browser: false,
        },
    )
    .unwrap();
    assert!(served.status.closed && served.status.problems.is_empty());
    let (view_green, view_blue) =
        shows_the_cp_plots(&served.page.url, "capwalk-view.png", REVIEW_LEAST);
    webdriver::call(driver_port, "DELETE", &format!("/session/{id}"), "");
    let _ = driver.kill();
    let _ = driver.wait();
    std::fs::remove_file(&rrd).ok();
    assert!(
        green >= LIVE_LEAST && blue >= LIVE_LEAST,
        "the page shows no CP plots ({green} green, {blue} blue pixels; screenshot in \
         {}/capwalk-web.png)",
        std::env::temp_dir().display()
    );
    assert!(
        view_green >= REVIEW_LEAST && view_blue >= REVIEW_LEAST,
        "the served recording shows no CP plots ({view_green} green, {view_blue} blue pixels; \
         screenshot in {}/capwalk-view.png)",
        std::env::temp_dir().display()
    );
    // A file that is no recording is refused before any port is bound.
    let not_rrd = std::env::temp_dir().join(format!("capwalk-not-{}.rrd", std::process::id()));
    std::fs::write(&not_rrd, "name = \"x\"\n").unwrap();
    let refused =
        capwalk::viz::sinks::serve_recording(&not_rrd, &capwalk::viz::WebViewer::default());
    std::fs::remove_file(&not_rrd).ok();
    let Err(e) = refused else {
        panic!("served a file that is no recording");
    };
    assert!(
        e.to_string().contains("not a readable Rerun recording"),
        "{e}"
    );
}

/// The swing legs' momentum feedforward (`gait.swing_momentum_gain`) on the simulated robot: on
/// the 8 cm steps, where the swing foot's braking puts the measured ZMP on the support heel, it
/// takes the heel's ZMP misses and the CP error's peak down and the ZMP into the region more often
/// (measured with the kinematic tilt correction, 2026-12-22: 26 → 3 ticks beyond the heel, CP
/// error 8.96 / 31.1 → 9.33 / 28.4 mm RMS / max, ZMP in the region 95.0 → 95.9 %; before it,
/// 13.7 / 35.1 → 9.3 / 25.0 mm); on the 0.15 s backward steps, whose swings the legs cannot follow, the
/// gain's ramp over the single support's duration leaves them as they were (without the ramp the
/// ZMP was in the region 63 % instead of 89 %). docs/stress.md "Swing legs' momentum".
#[test]
fn the_swing_momentum_feedforward_steadies_long_steps_and_leaves_fast_ones() {
    let options = options(capwalk::controller::Stabilizer::Cp, None);
    let with_gain = |name: &str, gain: f64| {
        let mut config = Config::default_config().unwrap();
        config.gait.swing_momentum_gain = gain;
        capwalk::app::run::run_sim(&config, &scenario_file(name), &options).unwrap()
    };
    let (off, on) = (
        with_gain("forward-8.toml", 0.0),
        with_gain("forward-8.toml", 0.15),
    );
    for s in [&off, &on] {
        assert!(s.fall.is_none() && s.finished, "fell: {:?}", s.fall);
    }
    assert!(
        on.cp_error_max_m < off.cp_error_max_m - 0.002
            && on.cp_error_rms_m < off.cp_error_rms_m + 0.001,
        "CP error {} / {} m with it, {} / {} m without",
        on.cp_error_rms_m,
        on.cp_error_max_m,
        off.cp_error_rms_m,
        off.cp_error_max_m
    );
    assert!(on.zmp_in_robot_region_share > off.zmp_in_robot_region_share);
    assert!(
        3 * on.zmp_misses.beyond_heel < off.zmp_misses.beyond_heel,
        "{} ticks beyond the heel with it, {} without",
        on.zmp_misses.beyond_heel,
        off.zmp_misses.beyond_heel
    );
    let (off, on) = (
        with_gain("fast-backward-steps.toml", 0.0),
        with_gain("fast-backward-steps.toml", 0.15),
    );
    assert!(on.fall.is_none() && on.finished, "fell: {:?}", on.fall);
    assert!(
        on.zmp_in_robot_region_share > off.zmp_in_robot_region_share - 0.02,
        "ZMP in the region {} with it, {} without",
        on.zmp_in_robot_region_share,
        off.zmp_in_robot_region_share
    );
    assert_no_tipping(&on);
}
