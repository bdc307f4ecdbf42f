//! Inputs: where the desired command comes from (method.md §5). One small trait, [`Input`], for the
//! gamepad (gilrs), the keyboard (crossterm) and a scenario script. An input knows nothing of the
//! backend or the viewer: once per control tick it is asked what the person (or the script) wants
//! now, given the controller's last output, and answers with an [`Intent`].

pub mod gamepad;
pub mod keyboard;
pub mod random_drive;
pub mod script;
pub mod teleop;

use arrayvec::ArrayVec;

use crate::Side;
use crate::controller::{TickOutput, WalkRequest};
use crate::walking::command::{Command, CommandLimits};
use crate::walking::feasibility::ZmpRegion;
pub use teleop::{Action, Teleop, TeleopConfig, TeleopState};

/// What the inputs take from the configuration: their own sections, the command limits and the
/// gait's defaults (the app's configuration file builds it, `Config::input`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InputConfig {
    /// What a person may drive and how fast it changes (`[teleop]`).
    pub teleop: TeleopConfig,
    /// Gamepad bindings (`[gamepad]`).
    pub gamepad: gamepad::GamepadConfig,
    /// What any command must respect (`[limits]`).
    pub limits: CommandLimits,
    /// The command while none is given (`gait.initial_command`), SI.
    pub initial_command: Command,
    /// Lateral distance between the ankles when standing (`posture.stance_width`), m.
    pub stance_width_m: f64,
    /// Which leg swings first (`gait.first_swing`): written into a drive's scenario file.
    pub first_swing: Side,
    /// The allowable ZMP region (`[region]`): written into a drive's scenario file.
    pub region: ZmpRegion,
}

/// What an input is asked with each tick.
#[derive(Debug, Clone, Copy)]
pub struct PollContext<'a> {
    /// Control period, s.
    pub dt_s: f64,
    /// The controller's last output (time, phase, step, what it applied).
    pub last: &'a TickOutput,
    /// Whether the posture is held (an e-stop, a fault): a resume press means something.
    pub held: bool,
}

/// What an input wants this tick.
#[derive(Debug, Clone, PartialEq)]
pub struct Intent {
    /// Walk or stand, and the desired command.
    pub request: WalkRequest,
    /// Discrete requests (e-stop, push, quit), in the order they came.
    pub actions: ArrayVec<Action, 8>,
    /// Something the person should be told (a gamepad came or went), for the status line and
    /// the event log.
    pub notice: Option<String>,
}

impl Intent {
    /// Just a request.
    #[must_use]
    pub fn request(request: WalkRequest) -> Intent {
        Intent {
            request,
            actions: ArrayVec::new(),
            notice: None,
        }
    }
}

/// A source of desired commands.
pub trait Input {
    /// Short name for the status line, recordings and file names (`gamepad`, `keyboard`, or the
    /// scenario's name).
    fn name(&self) -> &str;

    /// What is wanted for the next tick.
    fn poll(&mut self, ctx: &PollContext<'_>) -> Intent;

    /// Takes note of a tick's output. Returns `true` when the input has nothing more to ask (the
    /// end of a script); devices never end on their own (they send [`Action::Quit`]).
    fn observe(&mut self, out: &TickOutput) -> bool {
        let _ = out;
        false
    }

    /// One line on how to drive it (keys, buttons), for the status line.
    fn help(&self) -> String {
        String::new()
    }

    /// The key or button that resumes standing control after an e-stop (pressed twice), if the
    /// input has one: for the status panel while the posture is held.
    fn resume_key(&self) -> Option<String> {
        None
    }
}

#[cfg(test)]
mod tests;

/// A push the keyboard or gamepad aimed in the robot's frame, turned into the world frame by the
/// robot's heading (the mean yaw of its feet in `last`); other actions as they are.
#[must_use]
pub fn push_in_world(action: Action, last: &TickOutput) -> Action {
    match action {
        Action::Push(v) => {
            let [l, r] = last.footholds;
            let heading = crate::walking::geometry::lerp_angle(l.yaw, r.yaw, 0.5);
            Action::Push(teleop::PushAim::to_world(v, heading))
        }
        other => other,
    }
}
