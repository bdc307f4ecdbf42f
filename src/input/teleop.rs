//! What a person drives, in the units of the gait, and how it becomes the command c of method.md §3.2.
//!
//! A person thinks in "step this far, sideways this much, turn this much, this fast"; the walking
//! method wants ten numbers per step pair. [`Teleop`] is the former, [`Teleop::command`] the
//! mapping. Gamepad, keyboard and (for tests) scripted key sequences all change a `Teleop` through
//! [`TeleopState`], so every device drives the same code.

use serde::{Deserialize, Serialize};

use super::InputConfig;
use crate::display::{Cm, Deg};
use crate::walking::command::Command;
use crate::walking::command::CommandLimits;

/// The drive command, SI, robot frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Teleop {
    /// Forward step F of each leg, m (negative: backwards).
    pub forward_m: f64,
    /// Side step per step pair, m, left positive: the leading leg lands this much further out.
    pub side_m: f64,
    /// Turn per step θ of each leg, rad, left positive.
    pub turn_rad: f64,
    /// Single-support duration T_ss of both legs, s.
    pub single_support_s: f64,
}

/// How far a person may drive (config `[teleop]`): maxima, stick rates, key increments.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TeleopConfig {
    /// Largest |F|, m.
    pub max_forward: f64,
    /// Largest |side step|, m.
    pub max_side_step: f64,
    /// Largest |θ| per step, rad.
    pub max_turn: f64,
    /// How fast a held stick may change F, side step and θ: m/s, m/s, rad/s.
    pub forward_rate: f64,
    pub side_rate: f64,
    pub turn_rate: f64,
    /// What one key press (or shoulder-button press) changes: m, m, rad, s.
    pub forward_increment: f64,
    pub side_increment: f64,
    pub turn_increment: f64,
    pub period_increment: f64,
    /// The push of the push key/button (simulator only), horizontal impulse on the torso, N·s,
    /// world x, y.
    pub push_impulse: [f64; 2],
}

impl TeleopConfig {
    /// Checks the values; the error names the key.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        let fields: [(&'static str, f64); 10] = [
            ("teleop.max_forward", self.max_forward),
            ("teleop.max_side_step", self.max_side_step),
            ("teleop.max_turn", self.max_turn),
            ("teleop.forward_rate", self.forward_rate),
            ("teleop.side_rate", self.side_rate),
            ("teleop.turn_rate", self.turn_rate),
            ("teleop.forward_increment", self.forward_increment),
            ("teleop.side_increment", self.side_increment),
            ("teleop.turn_increment", self.turn_increment),
            ("teleop.period_increment", self.period_increment),
        ];
        for (key, v) in fields {
            if !(v.is_finite() && v > 0.0) {
                return Err((key, format!("must be a positive number, is {v}")));
            }
        }
        if !self
            .push_impulse
            .iter()
            .all(|v| v.is_finite() && v.abs() < 20.0)
        {
            return Err((
                "teleop.push_impulse",
                "must be finite and below 20 N·s".into(),
            ));
        }
        Ok(())
    }
}

impl Teleop {
    /// Stepping in place at the initial command's single-support duration.
    #[must_use]
    pub fn in_place(config: &InputConfig) -> Teleop {
        Teleop {
            forward_m: 0.0,
            side_m: 0.0,
            turn_rad: 0.0,
            single_support_s: config.initial_command.timing.single_support[0],
        }
    }

    /// This drive within the teleop maxima and the command limits.
    #[must_use]
    pub fn clamped(&self, teleop: &TeleopConfig, limits: &CommandLimits) -> Teleop {
        let sym = |v: f64, max: f64| {
            if v.is_finite() {
                v.clamp(-max, max)
            } else {
                0.0
            }
        };
        Teleop {
            forward_m: sym(self.forward_m, teleop.max_forward.min(limits.max_forward)),
            side_m: sym(self.side_m, teleop.max_side_step),
            turn_rad: sym(self.turn_rad, teleop.max_turn.min(limits.max_turn)),
            single_support_s: if self.single_support_s.is_finite() {
                self.single_support_s
                    .clamp(limits.min_single_support, limits.max_single_support)
            } else {
                limits.min_single_support
            },
        }
    }

    /// What [`Teleop::clamped`] held back, for the status line: `None` if `self` was within the
    /// limits. A plain value, so a stick held past a limit every period costs no allocation;
    /// its `Display` is e.g. "forward step held at its limit, 6.0 cm".
    #[must_use]
    pub fn limit_notice(&self, teleop: &TeleopConfig, limits: &CommandLimits) -> Option<LimitHeld> {
        let c = self.clamped(teleop, limits);
        // Increments that add up to a limit land on it within rounding: that is not past it.
        // (A non-finite drive is reset by `clamped`: that counts as held back.)
        let past = |a: f64, b: f64| (a - b).abs() > 1e-9 || !b.is_finite();
        let held = |field, value| Some(LimitHeld { field, value });
        if past(c.forward_m, self.forward_m) {
            held(DriveField::Forward, c.forward_m)
        } else if past(c.side_m, self.side_m) {
            held(DriveField::Side, c.side_m)
        } else if past(c.turn_rad, self.turn_rad) {
            held(DriveField::Turn, c.turn_rad)
        } else if past(c.single_support_s, self.single_support_s) {
            held(DriveField::SingleSupport, c.single_support_s)
        } else {
            None
        }
    }

    /// The command c (method.md §3.2) of this drive:
    /// - F_l = F_r = F, θ_l = θ_r = θ (every step moves and turns the same);
    /// - a side step s > 0 (left) widens the left leg's step, S_l = w + s, S_r = w; s < 0 widens
    ///   the right leg's, S_r = w + |s|, S_l = w (w: `posture.stance_width`), so each step pair
    ///   moves the robot |s| sideways and the feet never cross;
    /// - T_lss = T_rss = T_ss; the double-support durations are the initial command's.
    ///
    /// The result is clamped to `config.limits`.
    #[must_use]
    pub fn command(&self, config: &InputConfig) -> Command {
        let t = self.clamped(&config.teleop, &config.limits);
        let w = config.stance_width_m;
        let ds = config.initial_command.timing.double_support;
        let (s_l, s_r) = if t.side_m >= 0.0 {
            (w + t.side_m, w)
        } else {
            (w, w - t.side_m)
        };
        config.limits.clamp(&Command::from_array([
            t.single_support_s,
            t.single_support_s,
            ds[0],
            ds[1],
            t.forward_m,
            t.forward_m,
            s_l,
            s_r,
            t.turn_rad,
            t.turn_rad,
        ]))
    }
}

/// A discrete request of a person, beside the drive itself.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Action {
    /// Hold the posture at once and stop walking (until a confirmed [`Action::Resume`]).
    EStop,
    /// Resume standing control after an e-stop: the session asks for a second press within
    /// `app::session::RESUME_CONFIRM_S` before it does. The device that sends it stops asking
    /// to walk (the walk must be asked for again).
    Resume,
    /// Push the (simulated) torso: horizontal impulse, world, N·s (the keyboard's and gamepad's
    /// `handle`/`update` give it in the robot's frame; their `poll` turns it, [`super::push_in_world`]).
    Push([f64; 2]),
    /// Switch the servos' torque off (after holding): deliberate, never part of an exit.
    TorqueOff,
    /// End the run (the walk is stopped first where possible).
    Quit,
}

/// The drive a device keeps: what the person asked for so far.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TeleopState {
    /// The drive in force.
    pub teleop: Teleop,
    /// Walking (true) or standing.
    pub walk: bool,
}

impl TeleopState {
    /// Standing, stepping in place once started.
    #[must_use]
    pub fn new(config: &InputConfig) -> TeleopState {
        TeleopState {
            teleop: Teleop::in_place(config),
            walk: false,
        }
    }

    /// A resume press (`Action::Resume`): while the posture is held, the resumed robot is to
    /// stand, so the walk must be asked for again.
    pub fn resume_pressed(&mut self, held: bool) {
        if held {
            self.walk = false;
        }
    }

    /// Moves `value` towards `target` by at most `rate · dt` (a rate limit).
    #[must_use]
    pub fn approach(value: f64, target: f64, rate: f64, dt_s: f64) -> f64 {
        let step = rate * dt_s;
        value + (target - value).clamp(-step, step)
    }
}

/// Which part of a drive a limit held back.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DriveField {
    Forward,
    Side,
    Turn,
    SingleSupport,
}

/// A drive held at a limit ([`Teleop::limit_notice`]): the field and the value it is held at, SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LimitHeld {
    pub field: DriveField,
    pub value: f64,
}

impl std::fmt::Display for LimitHeld {
    /// In the user's units: cm, degrees, s.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let v = self.value;
        match self.field {
            DriveField::Forward => write!(f, "forward step held at its limit, {} cm", Cm(v)),
            DriveField::Side => write!(f, "side step held at its limit, {} cm", Cm(v)),
            DriveField::Turn => write!(f, "turn held at its limit, {}°", Deg(v)),
            DriveField::SingleSupport => write!(f, "single support held at its limit, {v:.2} s"),
        }
    }
}

/// Where the push key/button pushes (simulator): the configured impulse's size, in a direction of
/// the robot's frame that follows the arrow last pressed (keyboard) or the left stick (gamepad);
/// the configured direction until then.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PushAim {
    /// Unit direction, robot frame (x forward, y left).
    direction: [f64; 2],
    /// Size of the impulse, N·s.
    impulse_ns: f64,
}

impl PushAim {
    /// Aimed as `teleop.push_impulse` is (sideways to the left by default).
    #[must_use]
    pub fn new(config: &TeleopConfig) -> Self {
        let [x, y] = config.push_impulse;
        let n = x.hypot(y);
        Self {
            direction: if n > 0.0 { [x / n, y / n] } else { [0.0, 1.0] },
            impulse_ns: n,
        }
    }

    /// Aims along `v` (robot frame; a zero vector keeps the aim).
    pub fn aim(&mut self, v: [f64; 2]) {
        let n = v[0].hypot(v[1]);
        if n > 1e-9 {
            self.direction = [v[0] / n, v[1] / n];
        }
    }

    /// The impulse in the robot frame, N·s.
    #[must_use]
    pub fn impulse(&self) -> [f64; 2] {
        [
            self.impulse_ns * self.direction[0],
            self.impulse_ns * self.direction[1],
        ]
    }

    /// A robot-frame impulse turned into the world frame for a robot heading `heading_rad`.
    #[must_use]
    pub fn to_world(impulse: [f64; 2], heading_rad: f64) -> [f64; 2] {
        crate::walking::geometry::Pose2::new(0.0, 0.0, heading_rad).rotate(impulse)
    }
}
