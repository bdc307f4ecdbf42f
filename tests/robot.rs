//! The real-robot backend against the bus emulator on a pseudo-terminal (headless, in CI): connect,
//! ramp, walk with the simulator behind the bus, the goals on the wire, and every injected fault
//! with its event and its safe behaviour.
//!
//! The simulator behind the emulator costs ~3 ms per period in a debug build, so the tests run the
//! host unpaced (the emulator is in lockstep: one simulated period per SYNC_WRITE) with a reply
//! margin wide enough for that on a loaded machine (`reply_margin_ms` 100 instead of 2, answers
//! awaited for `tick_budget_ms` 200 instead of 4.5): an answer that is only late is then retried within its
//! tick, and the lockstep emulator answers a retry with the same data, so runs are reproducible.

#![allow(clippy::unwrap_used)]

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use capwalk::app::backends::{BackendChoice, RobotPort};
use capwalk::app::emulate::{EmulateOptions, start};
use capwalk::app::live::{LiveOptions, run_live};
use capwalk::app::session::{End, Session};
use capwalk::app::summary::RunError;
use capwalk::backend::robot::{Robot, RobotError, open_port};
use capwalk::backend::{Backend, BackendError, RealRobot, Severity};
use capwalk::bus::emulator::{EmulatorThread, Faults, ServeEnd};
use capwalk::bus::protocol::{ErrorBits, Instruction, StatusPacket};
use capwalk::bus::table::{cm730, mx28};
use capwalk::config::Config;
use capwalk::controller::RunChoices;
use capwalk::input::script::ScriptInput;
use capwalk::model::{JointId, Joints, RobotModel};
use capwalk::scenario::Scenario;
use capwalk::sensors::{angle_to_ticks, fsr_to_force};
use capwalk::viz::Recorder;

/// The Python SDK check runs a debug emulator with its own physics thread beside a client that
/// polls its port in a busy loop: it takes this lock alone, every other test shares it, so the
/// check never competes with a simulated walk for the two cores (an answer the scheduler holds
/// back past the SDK's timeout would be the machine's fault, not the emulator's).
static EXCLUSIVE: std::sync::RwLock<()> = std::sync::RwLock::new(());

fn shared() -> std::sync::RwLockReadGuard<'static, ()> {
    EXCLUSIVE
        .read()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

fn config() -> Config {
    let mut c = Config::default_config().unwrap();
    c.robot.reply_margin_ms = 100.0;
    c.robot.tick_budget_ms = 200.0;
    c.robot.power_on_wait_s = 0.05;
    c
}

fn scenario() -> Scenario {
    Scenario::from_file(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenarios/paper-1.toml"),
    )
    .unwrap()
}

/// A lockstep emulator (`capwalk emulate --lockstep`): the unpaced host of these tests runs
/// faster than real time.
fn emulator(faults: &str, sim: bool) -> EmulatorThread {
    let options = EmulateOptions {
        sim: sim.then(capwalk::backend::sim::SimParams::default),
        faults: Faults::parse(faults).unwrap(),
        seed: 7,
        timing: true,
        lockstep: true,
    };
    start(&config(), &options).unwrap()
}

/// The robot backend on `emu`'s port with `config` (`pace`: wait for each tick's time).
fn connect(
    emu: &EmulatorThread,
    config: &Config,
    model: &RobotModel,
    pace: bool,
) -> Result<Robot<Box<dyn serialport::SerialPort>>, RobotError> {
    let port = open_port(emu.path().unwrap()).unwrap();
    Robot::connect(
        port,
        &config.robot,
        config.servo,
        model,
        config.control.dt,
        pace,
    )
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("capwalk-robot-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// A lockstep run of `s` through the emulator `emu`, recorded to `rrd`, for at most `max_s`.
fn robot_options(emu: &EmulatorThread, s: &Scenario, rrd: &Path, max_s: f64) -> LiveOptions {
    LiveOptions {
        backend: BackendChoice::Robot(RobotPort {
            path: emu.path().unwrap().to_owned(),
            pace: false,
        }),
        use_truth: false,
        setup: setup(s),
        sinks: capwalk::viz::Sinks {
            save: Some(rrd.to_owned()),
            ..Default::default()
        },
        paced: false,
        max_duration_s: Some(max_s),
        status: false,
    }
}

fn setup(s: &Scenario) -> RunChoices {
    RunChoices {
        first_swing: s.first_swing,
        region: s.region,
        ..RunChoices::from_config(&config())
    }
}

/// The `events` of a recording, text only.
fn events(path: &Path) -> Vec<String> {
    use capwalk::viz::readback;
    let mut out = Vec::new();
    readback::for_each_chunk(path, |chunk| {
        if readback::entity(chunk) == "events" {
            out.extend(readback::text_rows(chunk).into_iter().map(|(_, t)| t));
        }
    })
    .unwrap();
    out
}

/// The timelines and entity paths with data in a recording.
fn timelines_and_paths(path: &Path) -> (BTreeSet<String>, BTreeSet<String>) {
    use capwalk::viz::readback;
    let (mut timelines, mut paths) = (BTreeSet::new(), BTreeSet::new());
    readback::for_each_chunk(path, |chunk| {
        if chunk.is_static() {
            return;
        }
        paths.insert(readback::entity(chunk));
        timelines.extend(chunk.timelines().keys().map(ToString::to_string));
    })
    .unwrap();
    (timelines, paths)
}

/// Scenario 1 through the real protocol with the simulator behind the emulator: the robot connects,
/// ramps, walks all 13 steps and stands again without falling, and every tick the goals the
/// emulated servos hold are exactly the controller's joints in ticks.
#[test]
fn scenario_1_walks_through_the_emulator_and_the_servos_get_what_the_controller_commands() {
    let _shared = shared();
    let config = config();
    let model = RobotModel::darwin_op().unwrap();
    let emu = emulator("none", true);
    let robot = connect(&emu, &config, &model, false).unwrap();
    assert!(JointId::ALL.iter().all(|&j| robot.present()[j]));
    let s = scenario();
    let rrd = temp("walk.rrd");
    let recorder = Recorder::to_file(&rrd, "robot-walk", &model).unwrap();
    let mut session = Session::new(
        &config,
        &setup(&s),
        false,
        capwalk::backend::AnyBackend::Real(Box::new(robot)),
        recorder,
        "robot-walk",
    )
    .unwrap();
    // Directions (darwin-op.md §2.1-2.2): in the walking posture the knees are bent, right knee
    // positive (ticks above 2048), left knee its mirror (4096 − v), hips flexed the other way.
    let goals = emu.with_emulator(|e| e.goal_ticks());
    let (rk, lk) = (goals[JointId::RKnee], goals[JointId::LKnee]);
    assert!(rk > 2048 + 200 && lk < 2048 - 200, "knees {rk} {lk}");
    assert!(
        (i32::from(rk) + i32::from(lk) - 4096).abs() <= 2,
        "knees {rk} {lk}"
    );
    assert!(goals[JointId::RHipPitch] < 2048 && goals[JointId::LHipPitch] > 2048);
    let mut input = ScriptInput::new(s.clone());
    let max_ticks = (s.max_duration / config.control.dt) as usize;
    let mut end = None;
    let mut compared = 0;
    for _ in 0..max_ticks {
        let e = session.tick(&mut input, None).unwrap();
        let commanded = model.clamp_to_limits(&session.output().joints);
        let goals = emu.with_emulator(|e| e.goal_ticks());
        for j in JointId::ALL {
            assert_eq!(
                goals[j],
                angle_to_ticks(commanded[j]),
                "{} at t = {:.3} s",
                j.urdf_name(),
                session.output().t_s
            );
        }
        compared += 1;
        if e.is_some() {
            end = e;
            break;
        }
    }
    assert_eq!(
        end,
        Some(End::Finished),
        "after {compared} ticks; bus {:?}",
        session.bus_stats()
    );
    let summary = session.finish(true);
    assert!(summary.fall.is_none() && summary.steps >= 13, "{summary:?}");
    // The simulated robot behind the bus stands on its feet at the end: upright, its weight on
    // the FSRs.
    let sensors = emu.with_emulator(|e| e.sensors());
    let load: f64 = sensors.fsr.iter().flatten().map(|&r| fsr_to_force(r)).sum();
    assert!(
        (load - 2.9 * 9.81).abs() < 0.25 * 2.9 * 9.81,
        "FSR load {load} N"
    );
    assert!(
        (i32::from(sensors.accel[2]) - 640).abs() < 20,
        "{:?}",
        sensors.accel
    );
    let report = capwalk::app::inspect::inspect(&rrd).unwrap();
    assert!(report.warnings.is_empty(), "{:?}", report.warnings);
    assert!(report.falls.is_empty() && report.steps >= 13, "{report:?}");
    println!(
        "scenario 1 through the bus: {} ticks compared, {} steps, CP error RMS {:.1} mm",
        compared,
        summary.steps,
        1e3 * summary.cp_error_rms_m
    );
}

/// Goals outside the joint limits are sent as the limits, never beyond; a target that is not a
/// number keeps the last goal.
#[test]
fn goals_never_leave_the_joint_limits() {
    let _shared = shared();
    let config = config();
    let model = RobotModel::darwin_op().unwrap();
    let emu = emulator("none", false);
    let mut robot = connect(&emu, &config, &model, false).unwrap();
    for wild in [10.0, -10.0] {
        robot.step(&Joints::splat(wild)).unwrap();
        let goals = emu.with_emulator(|e| e.goal_ticks());
        for j in JointId::ALL {
            let (lower, upper) = model.joint_limits(j);
            let limit = if wild > 0.0 { upper } else { lower };
            assert_eq!(goals[j], angle_to_ticks(limit), "{}", j.urdf_name());
        }
    }
    let before = emu.with_emulator(|e| e.goal_ticks());
    robot.step(&Joints::splat(f64::NAN)).unwrap();
    assert_eq!(emu.with_emulator(|e| e.goal_ticks()), before);
    // The encoder estimate is the goal sent, and the backend says it is no measurement (the
    // swing ankle levelling must not take it for one).
    assert_eq!(robot.sensors().encoders, before);
    assert!(!robot.encoders_measured());
}

/// A missing leg servo refuses the connection by joint name; a missing arm servo is a warning and
/// its joint is left out of every packet; a silent CM-730 or a missing port says so.
#[test]
fn missing_devices_are_named() {
    let _shared = shared();
    let config = config();
    let model = RobotModel::darwin_op().unwrap();
    let connect = |faults: &str| {
        let emu = emulator(faults, false);
        let port = open_port(emu.path().unwrap()).unwrap();
        (
            Robot::connect(
                port,
                &config.robot,
                config.servo,
                &model,
                config.control.dt,
                false,
            ),
            emu,
        )
    };
    let (r, _emu) = connect("dead@13:0,dead@18:0");
    let e = r.err().unwrap();
    assert!(matches!(e, RobotError::MissingLegServos { .. }), "{e}");
    let text = e.to_string();
    assert!(
        text.contains("r_knee (ID 13)") && text.contains("l_ank_roll (ID 18)"),
        "{text}"
    );

    let (r, emu) = connect("dead@5:0");
    let mut robot = r.unwrap();
    let notices = robot.take_notices();
    assert!(
        notices
            .iter()
            .any(|n| n.severity == Severity::Warning && n.text.contains("r_el (ID 5)")),
        "{notices:?}"
    );
    assert!(!robot.present()[JointId::RElbow]);
    let boot = emu.with_emulator(|e| e.servo(JointId::RElbow).goal_ticks);
    robot.step(&Joints::splat(0.3)).unwrap();
    assert_eq!(
        emu.with_emulator(|e| e.servo(JointId::RElbow).goal_ticks),
        boot
    );
    assert_eq!(
        emu.with_emulator(|e| e.servo(JointId::LElbow).goal_ticks),
        angle_to_ticks(0.3)
    );

    let (r, _emu) = connect("dead@200:0");
    assert!(matches!(r.err().unwrap(), RobotError::NoCm730 { .. }));
    let (r, _emu) = connect("fsr_dead@112:0");
    let text = r.err().unwrap().to_string();
    assert!(text.contains("112 (left foot)"), "{text}");

    let e = open_port("/dev/capwalk-no-such-port")
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("/dev/capwalk-no-such-port") && e.contains("plugged"),
        "{e}"
    );
}

/// What a faulty run did.
struct Faulty {
    result: Result<capwalk::app::live::LiveSummary, RunError>,
    events: Vec<String>,
    end: Option<Result<ServeEnd, String>>,
}

/// Scenario 1 under `faults` through `run_live` (what `capwalk run --backend robot` does), at
/// most `max_s` of control time after the settling, recorded; the recording must be complete.
fn faulty_run(name: &str, faults: &str, max_s: f64) -> Faulty {
    let emu = emulator(faults, true);
    let s = scenario();
    let rrd = temp(&format!("{name}.rrd"));
    let options = robot_options(&emu, &s, &rrd, max_s);
    let mut input = ScriptInput::new(s);
    let never = AtomicBool::new(false);
    let result = run_live(&config(), &options, name, &mut input, &never);
    let report = capwalk::app::inspect::inspect(&rrd).unwrap();
    assert!(report.warnings.is_empty(), "{name}: {:?}", report.warnings);
    assert!(report.falls.is_empty(), "{name}: {report:?}");
    let (timelines, paths) = timelines_and_paths(&rrd);
    assert!(timelines.contains("wall_time"), "{timelines:?}");
    assert!(paths.contains("plots/bus/tick_us"), "{paths:?}");
    let end = emu
        .is_finished()
        .then(|| emu.stop().map_err(|e| e.to_string()));
    Faulty {
        result,
        events: events(&rrd),
        end,
    }
}

fn has(events: &[String], needle: &str) -> bool {
    events.iter().any(|e| e.contains(needle))
}

/// Dropped and corrupted answers are retried within the tick: the walk goes on (4 s of it, a
/// third of scenario 1), each kind is in the event log, and the bus counts them.
#[test]
fn timeouts_and_checksum_errors_are_retried_and_the_walk_goes_on() {
    let _shared = shared();
    let f = faulty_run("transient", "timeout:0.005,checksum:0.02", 4.0);
    let live = f.result.unwrap();
    assert_eq!(
        live.ended,
        capwalk::app::summary::RunEnd::MaxDuration,
        "{:?}",
        f.events
    );
    assert!(live.run.fall.is_none());
    assert!(live.run.steps >= 4, "{} steps", live.run.steps);
    let bus = live.bus.unwrap();
    assert!(bus.timeouts > 0 && bus.checksum_errors > 0, "{bus:?}");
    assert!(bus.retries_ok > 0, "{bus:?}");
    assert!(has(&f.events, "timeout from"), "{:?}", f.events);
    assert!(has(&f.events, "checksum error from"), "{:?}", f.events);
    assert!(!has(&f.events, "posture held"), "{:?}", f.events);
}

/// Walking starts at about 3 s of emulator time (connect, 2 s ramp, 0.5 s settle, 0.5 s of
/// estimator settling): the persistent faults come at 4 s, in the middle of the walk.
const FAULT_AT: &str = "4.0";

fn assert_held(name: &str, f: &Faulty, fault_text: &str) {
    let live = f.result.as_ref().unwrap();
    assert_eq!(
        live.ended,
        capwalk::app::summary::RunEnd::MaxDuration,
        "{name}: {:?}",
        f.events
    );
    assert!(live.run.fall.is_none(), "{name}");
    assert!(has(&f.events, fault_text), "{name}: {:?}", f.events);
    assert!(
        f.events
            .iter()
            .any(|e| e.starts_with("fault (") && e.contains("posture held")),
        "{name}: {:?}",
        f.events
    );
    // Held, not walked to the end.
    assert!(live.run.steps < 13, "{name}: {} steps", live.run.steps);
}

/// A servo reporting overload (or overheating) stops walking and holds the posture.
#[test]
fn servo_error_bits_stop_walking_and_hold() {
    let _shared = shared();
    for (name, faults, text) in [
        (
            "overload",
            format!("overload@13:{FAULT_AT}"),
            "servo r_knee (ID 13) reports overload",
        ),
        (
            "overheating",
            format!("overheating@3:{FAULT_AT}"),
            "servo r_sho_roll (ID 3) reports overheating",
        ),
    ] {
        let f = faulty_run(name, &faults, 2.0);
        assert_held(name, &f, text);
        assert!(has(&f.events, "answers in a row"), "{name}: {:?}", f.events);
    }
}

/// The CM-730 reporting input voltage, or an FSR board going silent, stops walking and holds.
#[test]
fn a_low_voltage_or_a_dead_fsr_board_stops_walking_and_holds() {
    let _shared = shared();
    let f = faulty_run("voltage", &format!("voltage@200:{FAULT_AT}"), 2.0);
    assert_held("voltage", &f, "the CM-730 (ID 200) reports input voltage");
    let f = faulty_run("fsr_dead", &format!("fsr_dead@112:{FAULT_AT}"), 2.0);
    assert_held("fsr_dead", &f, "FSR board 112 (left foot) not answering");
    assert!(
        has(&f.events, "has not answered for 20 ticks"),
        "{:?}",
        f.events
    );
    // The devices after it in the BULK_READ wait for its status and stay silent too; the host
    // asks them again, so none of them is reported.
    assert!(!has(&f.events, "FSR board 111"), "{:?}", f.events);
    assert!(
        !has(&f.events, "has not answered for 3 reads"),
        "{:?}",
        f.events
    );
}

/// Pulling the cable ends the run with an error naming the port, the recording closed and
/// complete; the emulator saw the cable go.
#[test]
fn pulling_the_cable_ends_the_run_cleanly() {
    let _shared = shared();
    let f = faulty_run("unplug", &format!("unplug:{FAULT_AT}"), 5.0);
    let e = f.result.err().unwrap();
    let text = e.to_string();
    assert!(
        matches!(e, RunError::Backend(BackendError::Robot(_))) && text.contains("is gone"),
        "{text}"
    );
    assert!(has(&f.events, "aborted: robot:"), "{:?}", f.events);
    assert!(
        matches!(f.end, Some(Ok(ServeEnd::Unplugged))),
        "{:?}",
        f.end.is_some()
    );
}

/// Torque off writes torque enable 0 to every servo and no goal after it; dropping the robot
/// leaves the torque on and the last goal held.
#[test]
fn torque_off_is_deliberate_and_dropping_never_goes_limp() {
    let _shared = shared();
    let config = config();
    let model = RobotModel::darwin_op().unwrap();
    let emu = emulator("none", false);
    let mut robot = connect(&emu, &config, &model, false).unwrap();
    robot.step(&Joints::splat(0.2)).unwrap();
    drop(robot);
    std::thread::sleep(std::time::Duration::from_millis(20));
    let held = model.clamp_to_limits(&Joints::splat(0.2));
    for j in JointId::ALL {
        let s = emu.with_emulator(|e| e.servo(j));
        assert!(s.torque_enabled, "{}", j.urdf_name());
        assert_eq!(s.goal_ticks, angle_to_ticks(held[j]), "{}", j.urdf_name());
    }
    // The emulator serves a named pty: the port can be opened again (it was released).
    let mut robot = connect(&emu, &config, &model, false).unwrap();
    robot.torque_off().unwrap();
    robot.step(&Joints::splat(-0.2)).unwrap();
    for j in JointId::ALL {
        let s = emu.with_emulator(|e| e.servo(j));
        assert!(!s.torque_enabled, "{}", j.urdf_name());
        assert_eq!(s.goal_ticks, angle_to_ticks(held[j]), "{}", j.urdf_name());
    }
}

/// One tick's SYNC_WRITE + BULK_READ fits the 5 ms period with margin on the wire, and the
/// emulator's answers on a pty keep the wire's timing.
#[test]
fn a_tick_fits_the_bus_budget() {
    let _shared = shared();
    let budget = capwalk::bus::cycle::robot_cycle_budget();
    assert_eq!(budget.bytes_written, 148 + 19);
    assert_eq!(budget.bytes_read, 36 + 16 + 16 + 8);
    assert!(budget.total_us < 0.6 * 5000.0, "{budget:?}");
    let all = capwalk::bus::cycle::all_positions_cycle_budget();
    assert!(all.total_us > 0.85 * 5000.0, "{all:?}");
    let rt =
        capwalk::app::emulate::roundtrip_bench(&Config::default_config().unwrap(), 200).unwrap();
    // Never faster than the wire (the emulator keeps the 1 Mbps clock). How far inside the
    // period it stays is a speed figure of a shared machine: `capwalk bench` measures it
    // (`bus_roundtrip_us`), not this test.
    assert!(rt.median_us >= budget.total_us, "{rt:?}");
    println!(
        "bus: {} bytes per tick, {:.0} µs on the wire, measured round trip median {:.0} µs, p99 {:.0} µs",
        budget.bytes_written + budget.bytes_read,
        budget.total_us,
        rt.median_us,
        rt.p99_us
    );
}

/// A persistent fault holds the posture on the wire: once the session has taken the stop, every
/// tick's SYNC_WRITE carries the same goals (the robot stands where it was), and the bus is still
/// read.
#[test]
fn a_stop_holds_the_same_goals_on_the_wire() {
    let _shared = shared();
    let config = config();
    let model = RobotModel::darwin_op().unwrap();
    let emu = emulator("overload@13:3.3", true);
    let robot = connect(&emu, &config, &model, false).unwrap();
    let s = scenario();
    let mut session = Session::new(
        &config,
        &setup(&s),
        false,
        capwalk::backend::AnyBackend::Real(Box::new(robot)),
        Recorder::disabled(),
        "robot-hold",
    )
    .unwrap();
    let mut input = ScriptInput::new(s);
    let mut held_at = None;
    for tick in 0..400 {
        assert_eq!(session.tick(&mut input, None).unwrap(), None);
        if session.estopped() {
            held_at = Some(tick);
            break;
        }
    }
    let held_at = held_at.expect("the overload stopped walking");
    assert!(held_at > 20, "walking had started: {held_at}");
    let held = emu.with_emulator(|e| (e.goal_ticks(), e.sync_writes_received()));
    let reads = session.bus_stats().unwrap().ticks;
    for _ in 0..40 {
        assert_eq!(session.tick(&mut input, None).unwrap(), None);
    }
    let after = emu.with_emulator(|e| (e.goal_ticks(), e.sync_writes_received()));
    assert_eq!(after.0, held.0);
    assert_eq!(after.1, held.1 + 40);
    assert_eq!(session.bus_stats().unwrap().ticks, reads + 40);
    assert!(session.last_notice().unwrap().contains("r_knee"));
}

/// A script that the person quits after `after` ticks, in the middle of a step.
struct QuitAfter {
    script: ScriptInput,
    polls: usize,
    after: usize,
}

impl capwalk::input::Input for QuitAfter {
    fn name(&self) -> &str {
        "quit-after"
    }

    fn poll(&mut self, ctx: &capwalk::input::PollContext<'_>) -> capwalk::input::Intent {
        self.polls += 1;
        let mut intent = self.script.poll(ctx);
        if self.polls == self.after {
            intent.actions.push(capwalk::input::Action::Quit);
        }
        intent
    }

    fn observe(&mut self, out: &capwalk::controller::TickOutput) -> bool {
        self.script.observe(out)
    }
}

/// On the robot a quit does not end the run mid-stride: the step in progress is finished and the
/// robot stands before the recording closes.
#[test]
fn quitting_on_the_robot_finishes_the_step_and_stands_first() {
    let _shared = shared();
    let emu = emulator("", true);
    let s = scenario();
    let rrd = temp("quit.rrd");
    let options = robot_options(&emu, &s, &rrd, 20.0);
    // 3.5 s in: walking, 8 cm steps.
    let mut input = QuitAfter {
        script: ScriptInput::new(s),
        polls: 0,
        after: 700,
    };
    let live = run_live(
        &config(),
        &options,
        "quit",
        &mut input,
        &AtomicBool::new(false),
    )
    .unwrap();
    assert_eq!(live.ended, capwalk::app::summary::RunEnd::Quit);
    assert!(live.run.fall.is_none());
    let ev = events(&rrd);
    let asked = ev
        .iter()
        .position(|e| e.starts_with("quit: stopping walking"))
        .expect("the quit is in the event log");
    let stood = ev
        .iter()
        .position(|e| e.starts_with("quit: standing"))
        .expect("the robot stood before the run ended");
    assert!(asked < stood);
    assert!(
        ev[asked..stood].iter().any(|e| e.contains("foot lands")),
        "{ev:?}"
    );
    let report = capwalk::app::inspect::inspect(&rrd).unwrap();
    assert!(report.warnings.is_empty(), "{:?}", report.warnings);
}

/// `capwalk emulate --sim` in its default mode, real time.
fn real_time_emulator(faults: &str) -> EmulatorThread {
    let options = EmulateOptions {
        sim: Some(capwalk::backend::sim::SimParams::default()),
        faults: Faults::parse(faults).unwrap(),
        seed: 7,
        timing: true,
        lockstep: false,
    };
    start(&config(), &options).unwrap()
}

/// What a generic Dynamixel client does (the SDK's read/write example), one request at a time.
struct Client(capwalk::bus::host::Host<Box<dyn serialport::SerialPort>>);

impl Client {
    fn open(emu: &EmulatorThread) -> Client {
        let port = open_port(emu.path().unwrap()).unwrap();
        Client(capwalk::bus::host::Host::new(
            port,
            std::time::Duration::from_millis(50),
        ))
    }

    fn ask(&mut self, i: &Instruction, params: usize) -> StatusPacket {
        self.0.request(i, params).unwrap().unwrap()
    }

    fn read(&mut self, id: u8, address: u8, length: u8) -> u16 {
        let s = self.ask(
            &Instruction::Read {
                id,
                address,
                length,
            },
            usize::from(length),
        );
        match s.params[..] {
            [lo] => u16::from(lo),
            [lo, hi] => u16::from_le_bytes([lo, hi]),
            _ => panic!("{s:?}"),
        }
    }

    fn write(&mut self, id: u8, address: u8, data: &[u8]) -> ErrorBits {
        self.ask(
            &Instruction::Write {
                id,
                address,
                data: data.to_vec(),
            },
            0,
        )
        .error
    }
}

/// With the simulated robot free-running in real time, a client that never sends a SYNC_WRITE
/// writes a goal and polls the present position until the servo is there (the SDK's loop, which
/// never ended in lockstep); meanwhile MOVING and Present Speed say it moves, the standing
/// robot's legs report load, and Realtime Tick counts wall-clock milliseconds.
#[test]
fn a_client_polling_the_free_running_simulated_robot_sees_it_move_and_carry_its_weight() {
    let _shared = shared();
    let emu = real_time_emulator("none");
    let mut c = Client::open(&emu);
    assert!(c.write(200, cm730::DXL_POWER, &[1]).is_empty());
    std::thread::sleep(std::time::Duration::from_millis(50));
    for id in 1..=20 {
        assert!(c.write(id, mx28::TORQUE_ENABLE, &[1]).is_empty(), "ID {id}");
    }
    std::thread::sleep(std::time::Duration::from_millis(300));
    // Standing: the legs carry the robot's weight, so their servos are loaded.
    let legs: Vec<f64> = (7..=18)
        .map(|id| mx28::load_from_register(c.read(id, mx28::PRESENT_LOAD, 2)))
        .collect();
    let total: f64 = legs.iter().map(|t| t.abs()).sum();
    assert!(total > 0.02, "leg loads {legs:?} N·m");
    let tick0 = c.read(1, mx28::REALTIME_TICK, 2);
    // The head pan (a vertical axis: no gravity to fight) 300 ticks (26°) on, polled until within
    // 20 ticks (the SDK examples' threshold: the simulated MX-28 at the head's P 8 stops a few
    // ticks short, held by its gearbox friction).
    let head = JointId::HeadPan.dynamixel_id();
    let goal = c.read(head, mx28::PRESENT_POSITION, 2) + 300;
    assert!(
        c.write(head, mx28::GOAL_POSITION, &goal.to_le_bytes())
            .is_empty()
    );
    let started = std::time::Instant::now();
    let (mut moving, mut fastest) = (false, 0.0f64);
    loop {
        let present = c.read(head, mx28::PRESENT_POSITION, 2);
        moving |= c.read(head, mx28::MOVING, 1) == 1;
        fastest = fastest.max(mx28::speed_from_register(c.read(
            head,
            mx28::PRESENT_SPEED,
            2,
        )));
        if present.abs_diff(goal) <= 20 {
            break;
        }
        assert!(
            started.elapsed().as_secs_f64() < 20.0,
            "the head pan stays at {present}, goal {goal}"
        );
    }
    assert!(moving, "MOVING never read 1");
    assert!(fastest > 0.1, "Present Speed at most {fastest} rad/s (CCW)");
    let waited_s = started.elapsed().as_secs_f64();
    let tick1 = c.read(1, mx28::REALTIME_TICK, 2);
    // Whole milliseconds of the wall clock: at least the time waited (less the flooring).
    let elapsed_ms = f64::from((tick1 + 32_768 - tick0) % 32_768);
    assert!(
        elapsed_ms >= 1e3 * waited_s - 2.0,
        "Realtime Tick {tick0} → {tick1} in {waited_s} s"
    );
    // A goal beyond the CCW angle limit answers the Angle Limit bit and stops at the limit.
    assert!(
        c.write(head, mx28::CCW_ANGLE_LIMIT, &3000u16.to_le_bytes())
            .is_empty()
    );
    assert_eq!(
        c.write(head, mx28::GOAL_POSITION, &3500u16.to_le_bytes()),
        ErrorBits::ANGLE_LIMIT
    );
    assert_eq!(c.read(head, mx28::GOAL_POSITION, 2), 3000);
    let plant = emu.with_emulator(|e| e.plant_stats());
    assert!(plant.periods > 100, "{plant:?}");
    println!("free-running simulated robot: {plant:?}");
}

/// `capwalk run --backend robot` (paced, real time) against the default, free-running emulator:
/// it connects, ramps, and the simulated robot follows the goals in wall-clock time.
#[test]
fn the_paced_robot_backend_drives_the_free_running_emulator() {
    let _shared = shared();
    let mut config = config();
    config.robot.ramp_s = 0.5;
    config.robot.settle_s = 0.3;
    let model = RobotModel::darwin_op().unwrap();
    let emu = real_time_emulator("none");
    let mut robot = connect(&emu, &config, &model, true).unwrap();
    // Knees bent by 0.4 rad (right positive, left its mirror), the rest straight.
    let mut posture = Joints::splat(0.0);
    posture[JointId::RKnee] = 0.4;
    posture[JointId::LKnee] = -0.4;
    robot.prepare(&posture).unwrap();
    let present = emu.with_emulator(|e| e.present_ticks());
    let bent = |j: JointId| (i32::from(present[j]) - 2048).abs();
    let commanded = i32::from(angle_to_ticks(0.4)) - 2048;
    for knee in [JointId::RKnee, JointId::LKnee] {
        assert!(
            bent(knee) > commanded / 2,
            "{} at {} ticks, commanded ±{commanded}",
            knee.urdf_name(),
            present[knee]
        );
    }
    let bus = robot.bus_stats();
    assert!(bus.ticks >= 150, "{bus:?}");
}

/// ROBOTIS's own Dynamixel SDK (Python) against `capwalk emulate` and `capwalk emulate --sim`:
/// `scripts/sdk_check.py` (docs/robot.md). Needs python3 with the `dynamixel_sdk` package
/// (`pip install dynamixel-sdk`), so it runs on request:
/// `cargo test --test robot -- --ignored the_python_dynamixel_sdk`.
#[test]
#[ignore = "needs python3 with dynamixel_sdk (pip install dynamixel-sdk)"]
fn the_python_dynamixel_sdk_gets_the_answers_of_the_e_manual() {
    let has_sdk = std::process::Command::new("python3")
        .args(["-c", "import dynamixel_sdk"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    assert!(
        has_sdk,
        "python3 with dynamixel_sdk is not installed (pip install dynamixel-sdk)"
    );
    let _alone = EXCLUSIVE
        .write()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/sdk_check.py");
    // The SDK waits 34 ms for an answer (its 16 ms USB latency timer twice, plus 2 ms); a debug
    // build under `cargo test` gets 100 ms.
    let out = std::process::Command::new("python3")
        .arg(&script)
        .args([
            "--capwalk",
            env!("CARGO_BIN_EXE_capwalk"),
            "--latency-ms",
            "50",
        ])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    println!("{stdout}");
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// `capwalk calibrate` through the bus (issue 12): with the simulated robot behind the emulator
/// it stands the robot, measures and finds a plausible offset (on the robot the encoders are
/// the goals sent, so the legs' sag under load is part of what it finds; measured: a few mm);
/// with nothing behind the bus (the FSR boards read no load) it refuses, naming why, and writes
/// nothing.
#[test]
fn calibration_through_the_bus_stands_measures_and_refuses_a_robot_that_is_not_standing() {
    let _shared = shared();
    let cfg = config();
    let choice = |emu: &EmulatorThread| {
        BackendChoice::Robot(RobotPort {
            path: emu.path().unwrap().to_owned(),
            pace: false,
        })
    };
    let emu = emulator("none", false);
    let err = capwalk::app::calibrate::calibrate(&cfg, &choice(&emu), 0.5).unwrap_err();
    let text = err.to_string();
    assert!(
        text.contains("not standing") && text.contains("nothing written"),
        "{text}"
    );
    drop(emu);
    let emu = emulator("none", true);
    let c = capwalk::app::calibrate::calibrate(&cfg, &choice(&emu), 1.0).unwrap();
    assert!(c.load_n > 0.8 * c.weight_n, "{c:?}");
    assert!(c.cop_sd_m < 0.003, "{c:?}");
    for v in &c.offset_m[..2] {
        assert!(v.abs() < 0.03, "{c:?}");
    }
}
