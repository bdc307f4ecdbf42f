//! Driving from a gamepad (gilrs). The left stick sets the forward and side step, the right stick
//! X (or the analog triggers) the turn; buttons start/stop, e-stop, push, and change the period.
//! Every binding, the dead zone and the rates are in config `[gamepad]` and `[teleop]`.
//!
//! The mapping ([`GamepadMapping`]: axis and button values → drive) is pure and tested without a
//! device; [`GamepadInput`] feeds it from gilrs and handles hot-plug: a pad that disconnects stops
//! the walk (the app says so), one that connects later is picked up.

use serde::{Deserialize, Serialize};

use super::InputConfig;
use super::{Action, Input, Intent, PollContext, Teleop, TeleopConfig, TeleopState};
use crate::controller::WalkRequest;

/// A stick axis, by its gilrs name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum PadAxis {
    LeftStickX,
    LeftStickY,
    RightStickX,
    RightStickY,
}

impl PadAxis {
    const ALL: [PadAxis; 4] = [
        PadAxis::LeftStickX,
        PadAxis::LeftStickY,
        PadAxis::RightStickX,
        PadAxis::RightStickY,
    ];
}

/// A button, by its gilrs name (`South` is A on an Xbox pad, × on a PlayStation pad).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum PadButton {
    South,
    East,
    North,
    West,
    LeftTrigger,
    LeftTrigger2,
    RightTrigger,
    RightTrigger2,
    Select,
    Start,
    Mode,
    LeftThumb,
    RightThumb,
    DPadUp,
    DPadDown,
    DPadLeft,
    DPadRight,
}

impl PadButton {
    const COUNT: usize = 17;
    const ALL: [PadButton; PadButton::COUNT] = [
        PadButton::South,
        PadButton::East,
        PadButton::North,
        PadButton::West,
        PadButton::LeftTrigger,
        PadButton::LeftTrigger2,
        PadButton::RightTrigger,
        PadButton::RightTrigger2,
        PadButton::Select,
        PadButton::Start,
        PadButton::Mode,
        PadButton::LeftThumb,
        PadButton::RightThumb,
        PadButton::DPadUp,
        PadButton::DPadDown,
        PadButton::DPadLeft,
        PadButton::DPadRight,
    ];

    fn index(self) -> usize {
        self as usize
    }
}

/// The bindings (config `[gamepad]`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GamepadConfig {
    /// Stick values below this (0..1) read as 0; above it the range is rescaled to start at 0.
    pub dead_zone: f64,
    /// Forward step (up = forward).
    pub forward_axis: PadAxis,
    /// Side step (left = left).
    pub side_axis: PadAxis,
    /// Turn (left = turn left).
    pub turn_axis: PadAxis,
    /// Analog buttons that also turn left / right.
    pub turn_left: PadButton,
    pub turn_right: PadButton,
    /// Start / stop walking.
    pub start_stop: PadButton,
    /// E-stop: hold the posture at once.
    pub estop: PadButton,
    /// After an e-stop, pressed twice within 3 s: resume standing control.
    #[serde(default = "default_resume")]
    pub resume: PadButton,
    /// Push the torso (simulator).
    pub push: PadButton,
    /// Torque off (robot): the servos go limp. Deliberate: never bind it next to e-stop.
    pub torque_off: PadButton,
    /// Single support shorter / longer by `teleop.period_increment`.
    pub period_down: PadButton,
    pub period_up: PadButton,
}

impl GamepadConfig {
    /// Checks the values; the error names the key.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        if !(0.0..0.9).contains(&self.dead_zone) {
            return Err(("gamepad.dead_zone", "must be in [0, 0.9)".into()));
        }
        let buttons = [
            self.start_stop,
            self.estop,
            self.resume,
            self.push,
            self.torque_off,
            self.period_down,
            self.period_up,
        ];
        for (i, a) in buttons.iter().enumerate() {
            if buttons[i + 1..].contains(a) {
                return Err(("gamepad", format!("button {a:?} is bound twice")));
            }
        }
        Ok(())
    }
}

/// The resume button of a configuration that names none: Start, free in the default bindings.
fn default_resume() -> PadButton {
    PadButton::Start
}

/// Axis values (−1..1, up and right positive as gilrs reports them) and button values (0..1) of
/// one pad at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PadState {
    pub axes: [f64; 4],
    pub buttons: [f64; PadButton::COUNT],
}

impl PadState {
    #[must_use]
    pub fn axis(&self, a: PadAxis) -> f64 {
        self.axes[a as usize]
    }

    #[must_use]
    pub fn button(&self, b: PadButton) -> f64 {
        self.buttons[b.index()]
    }

    /// Whether a button is down (value above one half).
    #[must_use]
    pub fn pressed(&self, b: PadButton) -> bool {
        self.button(b) > 0.5
    }

    /// With an axis set (tests, demos).
    #[must_use]
    pub fn with_axis(mut self, a: PadAxis, v: f64) -> Self {
        self.axes[a as usize] = v;
        self
    }

    /// With a button set.
    #[must_use]
    pub fn with_button(mut self, b: PadButton, v: f64) -> Self {
        self.buttons[b.index()] = v;
        self
    }
}

/// Axis value with the dead zone removed: 0 inside, rescaled to reach ±1 at full deflection.
#[must_use]
pub fn dead_zone(v: f64, zone: f64) -> f64 {
    if !v.is_finite() {
        return 0.0;
    }
    let v = v.clamp(-1.0, 1.0);
    if v.abs() <= zone {
        0.0
    } else {
        v.signum() * (v.abs() - zone) / (1.0 - zone)
    }
}

/// Pad states → drive: targets from the sticks, rate-limited; actions on button presses.
#[derive(Debug, Clone)]
pub struct GamepadMapping {
    pad: GamepadConfig,
    teleop: TeleopConfig,
    config: InputConfig,
    previous: PadState,
    /// The drive in force.
    pub state: TeleopState,
    /// A button pressed (or a stick held) past a limit since the last [`GamepadMapping::take_notice`].
    notice: Option<String>,
    /// The limit the drive is held at now, if any.
    held: Option<super::teleop::LimitHeld>,
    /// Where the push button pushes: along the left stick's last deflection.
    aim: super::teleop::PushAim,
}

impl GamepadMapping {
    #[must_use]
    pub fn new(config: &InputConfig) -> Self {
        Self {
            pad: config.gamepad,
            teleop: config.teleop,
            config: *config,
            previous: PadState::default(),
            state: TeleopState::new(config),
            notice: None,
            held: None,
            aim: super::teleop::PushAim::new(&config.teleop),
        }
    }

    /// What was held back at a limit since the last call (for the status line).
    pub fn take_notice(&mut self) -> Option<String> {
        self.notice.take()
    }

    /// Where the sticks ask the drive to be (before the rate limit): forward, side, turn.
    #[must_use]
    pub fn targets(&self, s: &PadState) -> (f64, f64, f64) {
        let (p, t) = (&self.pad, &self.teleop);
        let axis = |a| dead_zone(s.axis(a), p.dead_zone);
        let trigger = |b| dead_zone(s.button(b), p.dead_zone).max(0.0);
        let turn =
            (-axis(p.turn_axis) + trigger(p.turn_left) - trigger(p.turn_right)).clamp(-1.0, 1.0);
        (
            axis(p.forward_axis) * t.max_forward,
            -axis(p.side_axis) * t.max_side_step,
            turn * t.max_turn,
        )
    }

    /// One period of a pad's state: moves the drive towards the stick targets at the configured
    /// rates and turns button presses (not holds) into actions.
    pub fn update(&mut self, s: &PadState, dt_s: f64) -> arrayvec::ArrayVec<Action, 8> {
        let (forward, side, turn) = self.targets(s);
        // The push follows the stick's own direction (not the drive's, whose axes scale apart).
        let axis = |a| dead_zone(s.axis(a), self.pad.dead_zone);
        self.aim
            .aim([axis(self.pad.forward_axis), -axis(self.pad.side_axis)]);
        let t = &self.teleop;
        let d = &mut self.state.teleop;
        d.forward_m = TeleopState::approach(d.forward_m, forward, t.forward_rate, dt_s);
        d.side_m = TeleopState::approach(d.side_m, side, t.side_rate, dt_s);
        d.turn_rad = TeleopState::approach(d.turn_rad, turn, t.turn_rate, dt_s);
        let mut actions = arrayvec::ArrayVec::new();
        let p = self.pad;
        for b in PadButton::ALL {
            if !s.pressed(b) || self.previous.pressed(b) {
                continue;
            }
            if b == p.start_stop {
                self.state.walk = !self.state.walk;
            } else if b == p.estop {
                actions.push(Action::EStop);
            } else if b == p.resume {
                actions.push(Action::Resume);
            } else if b == p.push {
                // Robot frame here; `poll` turns it into the world's.
                actions.push(Action::Push(self.aim.impulse()));
            } else if b == p.torque_off {
                actions.push(Action::TorqueOff);
            } else if b == p.period_down {
                d.single_support_s -= t.period_increment;
            } else if b == p.period_up {
                d.single_support_s += t.period_increment;
            }
        }
        // Said once per limit reached (a stick held there would say it every period).
        let held = d.limit_notice(t, &self.config.limits);
        if held.is_some() && held != self.held {
            self.notice = held.map(|h| h.to_string());
        }
        self.held = held;
        *d = d.clamped(t, &self.config.limits);
        self.previous = *s;
        actions
    }

    /// The pad is gone: stop walking and drop the drive back to stepping in place.
    pub fn lost(&mut self) {
        self.state.walk = false;
        self.state.teleop = Teleop {
            single_support_s: self.state.teleop.single_support_s,
            ..Teleop::in_place(&self.config)
        };
        self.previous = PadState::default();
    }

    /// The request of the drive in force.
    #[must_use]
    pub fn request(&self) -> WalkRequest {
        WalkRequest {
            walk: self.state.walk,
            command: self.state.teleop.command(&self.config),
        }
    }
}

/// Why no gamepad can be used.
#[derive(Debug, thiserror::Error)]
pub enum GamepadError {
    #[error("gamepad support unavailable: {0}")]
    Init(String),
    #[error("no gamepad connected")]
    NoGamepad,
}

/// A gilrs gamepad as an [`Input`].
pub struct GamepadInput {
    gilrs: gilrs::Gilrs,
    active: Option<gilrs::GamepadId>,
    mapping: GamepadMapping,
}

fn to_gilrs_axis(a: PadAxis) -> gilrs::Axis {
    match a {
        PadAxis::LeftStickX => gilrs::Axis::LeftStickX,
        PadAxis::LeftStickY => gilrs::Axis::LeftStickY,
        PadAxis::RightStickX => gilrs::Axis::RightStickX,
        PadAxis::RightStickY => gilrs::Axis::RightStickY,
    }
}

fn to_gilrs_button(b: PadButton) -> gilrs::Button {
    use gilrs::Button as G;
    match b {
        PadButton::South => G::South,
        PadButton::East => G::East,
        PadButton::North => G::North,
        PadButton::West => G::West,
        PadButton::LeftTrigger => G::LeftTrigger,
        PadButton::LeftTrigger2 => G::LeftTrigger2,
        PadButton::RightTrigger => G::RightTrigger,
        PadButton::RightTrigger2 => G::RightTrigger2,
        PadButton::Select => G::Select,
        PadButton::Start => G::Start,
        PadButton::Mode => G::Mode,
        PadButton::LeftThumb => G::LeftThumb,
        PadButton::RightThumb => G::RightThumb,
        PadButton::DPadUp => G::DPadUp,
        PadButton::DPadDown => G::DPadDown,
        PadButton::DPadLeft => G::DPadLeft,
        PadButton::DPadRight => G::DPadRight,
    }
}

impl GamepadInput {
    /// Opens gilrs. `require_pad`: fail unless a pad is connected now (the automatic input choice
    /// uses this; `--input gamepad` waits for one to connect).
    pub fn open(config: &InputConfig, require_pad: bool) -> Result<Self, GamepadError> {
        let gilrs = gilrs::Gilrs::new().map_err(|e| GamepadError::Init(e.to_string()))?;
        let active = gilrs
            .gamepads()
            .find(|(_, g)| g.is_connected())
            .map(|(id, _)| id);
        if require_pad && active.is_none() {
            return Err(GamepadError::NoGamepad);
        }
        Ok(Self {
            gilrs,
            active,
            mapping: GamepadMapping::new(config),
        })
    }

    /// The name of the pad in use.
    #[must_use]
    pub fn pad_name(&self) -> Option<String> {
        self.active
            .map(|id| self.gilrs.gamepad(id).name().to_owned())
    }

    fn read_state(&self, id: gilrs::GamepadId) -> PadState {
        let pad = self.gilrs.gamepad(id);
        let mut s = PadState::default();
        for a in PadAxis::ALL {
            s.axes[a as usize] = f64::from(pad.value(to_gilrs_axis(a)));
        }
        for b in PadButton::ALL {
            s.buttons[b.index()] = pad
                .button_data(to_gilrs_button(b))
                .map_or(0.0, |d| f64::from(d.value()));
        }
        s
    }
}

impl Input for GamepadInput {
    fn name(&self) -> &str {
        "gamepad"
    }

    fn poll(&mut self, ctx: &PollContext<'_>) -> Intent {
        let mut notice = None;
        while let Some(gilrs::Event { id, event, .. }) = self.gilrs.next_event() {
            match event {
                gilrs::EventType::Connected if self.active.is_none() => {
                    self.active = Some(id);
                    notice = Some(format!(
                        "gamepad connected: {} (press {:?} to walk)",
                        self.gilrs.gamepad(id).name(),
                        self.mapping.pad.start_stop
                    ));
                }
                gilrs::EventType::Disconnected if self.active == Some(id) => {
                    self.mapping.lost();
                    // Another pad still connected takes over.
                    self.active = self
                        .gilrs
                        .gamepads()
                        .find(|(other, g)| *other != id && g.is_connected())
                        .map(|(other, _)| other);
                    notice = Some("gamepad disconnected: walking stops".into());
                }
                _ => {}
            }
        }
        let actions = match self.active {
            Some(id) => {
                let state = self.read_state(id);
                let actions = self.mapping.update(&state, ctx.dt_s);
                if actions.contains(&Action::Resume) {
                    self.mapping.state.resume_pressed(ctx.held);
                }
                actions
                    .into_iter()
                    .map(|a| super::push_in_world(a, ctx.last))
                    .collect()
            }
            None => arrayvec::ArrayVec::new(),
        };
        Intent {
            request: self.mapping.request(),
            actions,
            notice: notice.or_else(|| self.mapping.take_notice()),
        }
    }

    fn help(&self) -> String {
        let p = &self.mapping.pad;
        format!(
            "left stick step  right stick turn  {:?} walk/stop  {:?} e-stop  {:?} {:?}: resume  \
             {:?} push  {:?}/{:?} period  {:?} torque off  (Ctrl-C quits)",
            p.start_stop,
            p.estop,
            p.resume,
            p.resume,
            p.push,
            p.period_down,
            p.period_up,
            p.torque_off
        )
    }

    fn resume_key(&self) -> Option<String> {
        Some(format!("{:?}", self.mapping.pad.resume))
    }
}
