//! The input mappings, without devices: pad states and key sequences → drive → command.
#![allow(clippy::unwrap_used)]

use crossterm::event::{KeyCode, KeyEvent, KeyModifiers};

use super::gamepad::{GamepadMapping, PadAxis, PadButton, PadState, dead_zone};
use super::keyboard::{KeyboardInput, QueuedKeys};
use super::script::ScriptInput;
use super::{Action, Input, PollContext, Teleop};
use crate::config::Config;
use crate::controller::{Controller, RunChoices};

fn config() -> Config {
    Config::default_config().unwrap()
}

const DT: f64 = 0.005;

#[test]
fn dead_zone_removes_small_deflections_and_keeps_full_range() {
    assert_eq!(dead_zone(0.1, 0.15), 0.0);
    assert_eq!(dead_zone(-0.15, 0.15), 0.0);
    assert!((dead_zone(1.0, 0.15) - 1.0).abs() < 1e-12);
    assert!((dead_zone(-1.0, 0.15) + 1.0).abs() < 1e-12);
    assert!((dead_zone(0.575, 0.15) - 0.5).abs() < 1e-12);
    assert_eq!(dead_zone(f64::NAN, 0.15), 0.0);
    assert!(
        (dead_zone(7.0, 0.15) - 1.0).abs() < 1e-12,
        "clamped to the stick range"
    );
}

#[test]
fn stick_targets_have_the_robot_signs_and_maxima() {
    let c = config();
    let m = GamepadMapping::new(&c.input());
    let s = PadState::default()
        .with_axis(PadAxis::LeftStickY, 1.0)
        .with_axis(PadAxis::LeftStickX, -1.0)
        .with_axis(PadAxis::RightStickX, 1.0);
    let (f, side, turn) = m.targets(&s);
    assert!(
        (f - c.teleop.max_forward).abs() < 1e-12,
        "stick up is forward"
    );
    assert!(
        (side - c.teleop.max_side_step).abs() < 1e-12,
        "stick left is a left step"
    );
    assert!(
        (turn + c.teleop.max_turn).abs() < 1e-12,
        "right stick right turns right"
    );
    let trigger = PadState::default().with_button(PadButton::LeftTrigger2, 1.0);
    assert!(m.targets(&trigger).2 > 0.0, "the left trigger turns left");
    let small = PadState::default().with_axis(PadAxis::LeftStickY, 0.1);
    assert_eq!(m.targets(&small).0, 0.0, "inside the dead zone");
}

#[test]
fn a_held_stick_moves_the_drive_at_the_configured_rate() {
    let c = config();
    let mut m = GamepadMapping::new(&c.input());
    let full = PadState::default().with_axis(PadAxis::LeftStickY, 1.0);
    m.update(&full, DT);
    let first = m.state.teleop.forward_m;
    assert!(
        (first - c.teleop.forward_rate * DT).abs() < 1e-12,
        "{first}"
    );
    let ticks_to_max = (c.teleop.max_forward / (c.teleop.forward_rate * DT)).ceil() as usize;
    for _ in 0..ticks_to_max + 10 {
        m.update(&full, DT);
    }
    assert!((m.state.teleop.forward_m - c.teleop.max_forward).abs() < 1e-12);
    // Let go: back to zero at the same rate, not at once.
    m.update(&PadState::default(), DT);
    assert!(m.state.teleop.forward_m > 0.0);
}

#[test]
fn buttons_act_on_press_not_while_held() {
    let c = config();
    let mut m = GamepadMapping::new(&c.input());
    let start = PadState::default().with_button(c.gamepad.start_stop, 1.0);
    m.update(&start, DT);
    assert!(m.state.walk);
    m.update(&start, DT);
    assert!(m.state.walk, "held: no second toggle");
    m.update(&PadState::default(), DT);
    m.update(&start, DT);
    assert!(!m.state.walk, "pressed again: stop");
    let estop = PadState::default().with_button(c.gamepad.estop, 1.0);
    assert_eq!(m.update(&estop, DT).as_slice(), &[Action::EStop]);
    assert!(m.update(&estop, DT).is_empty());
    let resume = PadState::default().with_button(c.gamepad.resume, 1.0);
    assert_eq!(m.update(&resume, DT).as_slice(), &[Action::Resume]);
    assert!(m.update(&resume, DT).is_empty());
    let push = PadState::default().with_button(c.gamepad.push, 1.0);
    assert_eq!(
        m.update(&push, DT).as_slice(),
        &[Action::Push(c.teleop.push_impulse)]
    );
    let t0 = m.state.teleop.single_support_s;
    m.update(
        &PadState::default().with_button(c.gamepad.period_up, 1.0),
        DT,
    );
    assert!((m.state.teleop.single_support_s - t0 - c.teleop.period_increment).abs() < 1e-12);
}

#[test]
fn a_lost_pad_stops_the_walk_and_drops_the_drive() {
    let c = config();
    let mut m = GamepadMapping::new(&c.input());
    m.update(
        &PadState::default().with_button(c.gamepad.start_stop, 1.0),
        DT,
    );
    for _ in 0..200 {
        m.update(&PadState::default().with_axis(PadAxis::LeftStickY, 1.0), DT);
    }
    assert!(m.state.walk && m.state.teleop.forward_m > 0.0);
    m.lost();
    let r = m.request();
    assert!(!r.walk);
    assert_eq!(r.command.placement.forward, [0.0, 0.0]);
}

#[test]
fn drive_maps_to_the_ten_numbers_and_respects_limits() {
    let c = config();
    let w = c.posture.stance_width;
    let left = Teleop {
        forward_m: 0.04,
        side_m: 0.02,
        turn_rad: 0.1,
        single_support_s: 0.35,
    }
    .command(&c.input());
    assert_eq!(left.placement.forward, [0.04, 0.04]);
    assert!((left.placement.side[0] - (w + 0.02)).abs() < 1e-12 && left.placement.side[1] == w);
    assert_eq!(left.placement.turn, [0.1, 0.1]);
    assert_eq!(left.timing.single_support, [0.35, 0.35]);
    let right = Teleop {
        side_m: -0.02,
        ..Teleop::in_place(&c.input())
    }
    .command(&c.input());
    assert!((right.placement.side[1] - (w + 0.02)).abs() < 1e-12 && right.placement.side[0] == w);
    let wild = Teleop {
        forward_m: 5.0,
        side_m: -3.0,
        turn_rad: f64::NAN,
        single_support_s: 0.0,
    }
    .command(&c.input());
    c.limits.check(&wild).unwrap();
    assert!((wild.placement.forward[0] - c.teleop.max_forward).abs() < 1e-12);
    assert_eq!(wild.placement.turn, [0.0, 0.0]);
}

fn key(c: KeyCode) -> KeyEvent {
    KeyEvent::new(c, KeyModifiers::NONE)
}

#[test]
fn key_presses_change_the_drive_one_increment_each() {
    let c = config();
    let mut k = KeyboardInput::new(QueuedKeys::default(), &c.input());
    for code in [KeyCode::Up, KeyCode::Up, KeyCode::Char('w'), KeyCode::Down] {
        assert_eq!(k.handle(key(code)), None);
    }
    assert!((k.state().teleop.forward_m - 2.0 * c.teleop.forward_increment).abs() < 1e-12);
    k.handle(key(KeyCode::Left));
    k.handle(key(KeyCode::Char('q')));
    k.handle(key(KeyCode::Char(']')));
    let t = k.state().teleop;
    assert!((t.side_m - c.teleop.side_increment).abs() < 1e-12);
    assert!((t.turn_rad - c.teleop.turn_increment).abs() < 1e-12);
    assert!((t.single_support_s - 0.4 - c.teleop.period_increment).abs() < 1e-12);
    for _ in 0..100 {
        k.handle(key(KeyCode::Up));
    }
    assert!(
        (k.state().teleop.forward_m - c.teleop.max_forward).abs() < 1e-12,
        "capped"
    );
    k.handle(key(KeyCode::Char('0')));
    assert_eq!(k.state().teleop.forward_m, 0.0);
    assert_eq!(k.state().teleop.side_m, 0.0);
    assert!(
        (k.state().teleop.single_support_s - 0.45).abs() < 1e-12,
        "period kept"
    );
    assert!(!k.state().walk);
    k.handle(key(KeyCode::Char(' ')));
    assert!(k.state().walk);
    assert_eq!(k.handle(key(KeyCode::Char('x'))), Some(Action::EStop));
    // The push goes along the arrow last pressed (here ↑: forward), at the configured size.
    let size = c.teleop.push_impulse[0].hypot(c.teleop.push_impulse[1]);
    assert_eq!(
        k.handle(key(KeyCode::Char('p'))),
        Some(Action::Push([size, 0.0]))
    );
    assert_eq!(k.handle(key(KeyCode::Esc)), Some(Action::Quit));
    assert_eq!(
        k.handle(KeyEvent::new(KeyCode::Char('c'), KeyModifiers::CONTROL)),
        Some(Action::Quit),
        "raw mode: Ctrl-C is a key"
    );
}

#[test]
fn keyboard_and_script_inputs_speak_the_same_intent() {
    let c = config();
    let controller = Controller::new(&c, &RunChoices::from_config(&c)).unwrap();
    let ctx = PollContext {
        dt_s: DT,
        last: controller.output(),
        held: false,
    };
    let mut keys = KeyboardInput::new(
        QueuedKeys::of(&[
            KeyCode::Char(' '),
            KeyCode::Up,
            KeyCode::Up,
            KeyCode::Char('p'),
        ]),
        &c.input(),
    );
    let mut intents = Vec::new();
    for _ in 0..4 {
        intents.push(keys.poll(&ctx));
    }
    // A poll takes every key pressed since the last one; the push goes along the last arrow (↑:
    // forward; the robot faces the world's +x).
    let size = c.teleop.push_impulse[0].hypot(c.teleop.push_impulse[1]);
    assert_eq!(intents[0].actions.as_slice(), &[Action::Push([size, 0.0])]);
    assert!(intents[1..].iter().all(|i| i.actions.is_empty()));
    let last = intents.last().unwrap();
    assert!(last.request.walk);
    assert!((last.request.command.placement.forward[0] - 0.02).abs() < 1e-12);
    // The same walk from a script: a scenario that asks for 2 cm steps.
    let scenario = crate::scenario::Scenario::from_toml_str(
        "name = \"k\"\nunits = \"si\"\nfirst_swing = \"right\"\nregion = \"paper\"\n\
         initial = [0.4, 0.4, 0.4, 0.4, 0.02, 0.02, 0.074, 0.074, 0, 0]\nstop_after_step = 4\n",
        std::path::Path::new("k.toml"),
    )
    .unwrap();
    let mut script = ScriptInput::new(scenario);
    let from_script = script.poll(&ctx);
    assert_eq!(from_script.request, last.request);
}

/// Driving past a limit holds the drive there and says so on the status line (once per press on
/// the keyboard, once per limit reached on the pad), never silently.
#[test]
fn driving_past_a_limit_is_held_with_a_notice() {
    let c = config();
    let controller = Controller::new(&c, &RunChoices::from_config(&c)).unwrap();
    let ctx = PollContext {
        dt_s: DT,
        last: controller.output(),
        held: false,
    };
    let mut keys = KeyboardInput::new(QueuedKeys::of(&[KeyCode::Up; 6]), &c.input());
    assert_eq!(keys.poll(&ctx).notice, None, "6 cm is within the limit");
    let mut keys = KeyboardInput::new(QueuedKeys::of(&[KeyCode::Up; 7]), &c.input());
    let intent = keys.poll(&ctx);
    assert_eq!(
        intent.notice.as_deref(),
        Some("forward step held at its limit, 6.0 cm")
    );
    assert!((intent.request.command.placement.forward[0] - 0.06).abs() < 1e-12);
    assert_eq!(keys.poll(&ctx).notice, None, "said once");
    let mut keys = KeyboardInput::new(QueuedKeys::of(&[KeyCode::Char('['); 6]), &c.input());
    assert_eq!(
        keys.poll(&ctx).notice.as_deref(),
        Some("single support held at its limit, 0.15 s"),
        "0.4 s − 6 × 0.05 s is below the 0.15 s minimum"
    );
    let mut m = GamepadMapping::new(&c.input());
    let down = PadState::default().with_button(c.gamepad.period_down, 1.0);
    for _ in 0..5 {
        m.update(&down, DT);
        assert_eq!(m.take_notice(), None);
        m.update(&PadState::default(), DT);
    }
    m.update(&down, DT);
    assert!(
        m.take_notice()
            .is_some_and(|n| n.starts_with("single support held"))
    );
    assert!((m.state.teleop.single_support_s - c.limits.min_single_support).abs() < 1e-12);
}

#[test]
fn the_push_follows_the_arrow_last_pressed_and_the_stick() {
    let c = config();
    let size = c.teleop.push_impulse[0].hypot(c.teleop.push_impulse[1]);
    let mut k = KeyboardInput::new(QueuedKeys::of(&[]), &c.input());
    for (code, dir) in [
        (KeyCode::Up, [1.0, 0.0]),
        (KeyCode::Down, [-1.0, 0.0]),
        (KeyCode::Left, [0.0, 1.0]),
        (KeyCode::Right, [0.0, -1.0]),
    ] {
        k.handle(key(code));
        let Some(Action::Push(v)) = k.handle(key(KeyCode::Char('p'))) else {
            panic!("p pushes");
        };
        assert!((v[0] - size * dir[0]).abs() < 1e-12 && (v[1] - size * dir[1]).abs() < 1e-12);
    }
    // The gamepad: along the left stick (forward and to the right here), kept after release.
    let mut m = GamepadMapping::new(&c.input());
    let stick = PadState::default()
        .with_axis(c.gamepad.forward_axis, 1.0)
        .with_axis(c.gamepad.side_axis, 1.0);
    m.update(&stick, DT);
    m.update(&PadState::default(), DT);
    let push = PadState::default().with_button(c.gamepad.push, 1.0);
    let actions = m.update(&push, DT);
    let [Action::Push(v)] = actions.as_slice() else {
        panic!("the push button pushes");
    };
    assert!(v[0] > 0.0 && v[1] < 0.0, "forward and right: {v:?}");
    assert!((v[0] + v[1]).abs() < 1e-12, "along the stick, 45°: {v:?}");
    assert!((v[0].hypot(v[1]) - size).abs() < 1e-12);
    // A robot turned 90° left: its forward is the world's +y.
    let controller = Controller::new(&c, &RunChoices::from_config(&c)).unwrap();
    let mut last = controller.output().clone();
    for f in &mut last.footholds {
        f.yaw = std::f64::consts::FRAC_PI_2;
    }
    let Action::Push(w) = crate::input::push_in_world(Action::Push([1.0, 0.0]), &last) else {
        panic!("a push stays a push");
    };
    assert!(w[0].abs() < 1e-12 && (w[1] - 1.0).abs() < 1e-12);
}

/// `r` asks to resume; while the posture is held it also drops the walk, so that the resumed
/// robot stands until space asks again. Not held, the walk is left as it is (the session says
/// there is nothing to resume).
#[test]
fn a_resume_press_while_held_stops_asking_to_walk() {
    let c = config();
    let controller = Controller::new(&c, &RunChoices::from_config(&c)).unwrap();
    let ctx = |held| PollContext {
        dt_s: DT,
        last: controller.output(),
        held,
    };
    let mut keys = KeyboardInput::new(
        QueuedKeys::of(&[KeyCode::Char(' '), KeyCode::Char('r'), KeyCode::Char('r')]),
        &c.input(),
    );
    let intent = keys.poll(&ctx(false));
    assert_eq!(intent.actions.as_slice(), &[Action::Resume, Action::Resume]);
    assert!(intent.request.walk, "not held: the walk stays asked for");
    let mut keys = KeyboardInput::new(
        QueuedKeys::of(&[KeyCode::Char(' '), KeyCode::Char('r')]),
        &c.input(),
    );
    let intent = keys.poll(&ctx(true));
    assert_eq!(intent.actions.as_slice(), &[Action::Resume]);
    assert!(!intent.request.walk, "held: a resume stands");
    assert_eq!(keys.resume_key().as_deref(), Some("r"));
}
