//! Driving from the keyboard in the terminal (crossterm, raw mode). Terminals rarely report key
//! release, so every key *changes* the drive by one increment (press-to-change) and the drive stays
//! until changed again:
//!
//! | key | does |
//! |---|---|
//! | ↑ / `w`, ↓ / `s` | forward step ± `teleop.forward_increment` |
//! | ← / `a`, → / `d` | side step left / right ± `teleop.side_increment` |
//! | `q`, `e` | turn left / right ± `teleop.turn_increment` per step |
//! | `[`, `]` | single support shorter / longer by `teleop.period_increment` (faster / slower) |
//! | `0` | back to stepping in place |
//! | space | start / stop walking |
//! | `x` | e-stop: hold the posture at once |
//! | `r`, `r` | after an e-stop: resume standing control (the second press within 3 s confirms) |
//! | `T` (shift-t) | torque off: the servos go limp (after holding; deliberate, robot only) |
//! | `p` | push the torso (simulator) |
//! | Esc, Ctrl-C | quit (in raw mode Ctrl-C is a key, not a signal) |
//!
//! The key mapping ([`KeyboardInput::handle`]) is separate from where keys come from
//! ([`KeySource`]): the terminal, or a list of keys in tests.

use std::collections::VecDeque;
use std::io::Write as _;
use std::time::Duration;

use crossterm::event::{Event, KeyCode, KeyEvent, KeyEventKind, KeyModifiers};

use super::InputConfig;
use super::{Action, Input, Intent, PollContext, TeleopState};
use crate::controller::WalkRequest;

/// Where keys come from.
pub trait KeySource {
    /// The next key press, without waiting (`None`: nothing pressed).
    fn next_key(&mut self) -> Option<KeyEvent>;
}

/// Keys given in advance (tests, demos): one key per poll.
#[derive(Debug, Clone, Default)]
pub struct QueuedKeys(pub VecDeque<KeyEvent>);

impl QueuedKeys {
    /// Plain key presses of these codes.
    #[must_use]
    pub fn of(codes: &[KeyCode]) -> Self {
        QueuedKeys(
            codes
                .iter()
                .map(|c| KeyEvent::new(*c, KeyModifiers::NONE))
                .collect(),
        )
    }
}

impl KeySource for QueuedKeys {
    fn next_key(&mut self) -> Option<KeyEvent> {
        self.0.pop_front()
    }
}

/// The terminal in raw mode. Restored when dropped, and by a panic hook installed when it is
/// opened, so the terminal is usable again on every exit path, panics included.
pub struct Terminal {
    _private: (),
}

/// Why the terminal cannot be used for driving.
#[derive(Debug, thiserror::Error)]
pub enum KeyboardError {
    #[error("the keyboard needs a terminal (stdin is not one)")]
    NotATerminal,
    #[error("cannot put the terminal in raw mode: {0}")]
    RawMode(std::io::Error),
}

impl Terminal {
    /// Puts the terminal in raw mode.
    pub fn open() -> Result<Terminal, KeyboardError> {
        use std::io::IsTerminal as _;
        if !std::io::stdin().is_terminal() {
            return Err(KeyboardError::NotATerminal);
        }
        install_restoring_panic_hook();
        crossterm::terminal::enable_raw_mode().map_err(KeyboardError::RawMode)?;
        Ok(Terminal { _private: () })
    }
}

impl Drop for Terminal {
    fn drop(&mut self) {
        restore_terminal();
    }
}

fn restore_terminal() {
    // Best effort: there is nothing left to do if the terminal cannot be restored.
    let _ = crossterm::terminal::disable_raw_mode();
    let _ = writeln!(std::io::stderr());
}

fn install_restoring_panic_hook() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            restore_terminal();
            previous(info);
        }));
    });
}

impl KeySource for Terminal {
    fn next_key(&mut self) -> Option<KeyEvent> {
        // A read error (terminal gone) reads as no key; the run goes on and can be stopped with
        // a signal.
        while crossterm::event::poll(Duration::ZERO).unwrap_or(false) {
            match crossterm::event::read() {
                Ok(Event::Key(k)) if k.kind != KeyEventKind::Release => return Some(k),
                Ok(_) => {}
                Err(_) => return None,
            }
        }
        None
    }
}

/// The keyboard as an [`Input`].
pub struct KeyboardInput<S: KeySource> {
    keys: S,
    config: InputConfig,
    state: TeleopState,
    /// A key pressed past a limit since the last poll: what was held back.
    notice: Option<String>,
    /// Where the push key pushes: along the arrow last pressed.
    aim: super::teleop::PushAim,
}

impl<S: KeySource> KeyboardInput<S> {
    /// Standing until space is pressed.
    pub fn new(keys: S, config: &InputConfig) -> Self {
        Self {
            keys,
            config: *config,
            state: TeleopState::new(config),
            notice: None,
            aim: super::teleop::PushAim::new(&config.teleop),
        }
    }

    /// The drive in force.
    pub fn state(&self) -> &TeleopState {
        &self.state
    }

    /// What one key press does (the mapping, independent of the terminal).
    pub fn handle(&mut self, key: KeyEvent) -> Option<Action> {
        let c = &self.config.teleop;
        let t = &mut self.state.teleop;
        let ctrl = key.modifiers.contains(KeyModifiers::CONTROL);
        match key.code {
            KeyCode::Char('c') if ctrl => return Some(Action::Quit),
            KeyCode::Esc => return Some(Action::Quit),
            KeyCode::Up | KeyCode::Char('w') => {
                t.forward_m += c.forward_increment;
                self.aim.aim([1.0, 0.0]);
            }
            KeyCode::Down | KeyCode::Char('s') => {
                t.forward_m -= c.forward_increment;
                self.aim.aim([-1.0, 0.0]);
            }
            KeyCode::Left | KeyCode::Char('a') => {
                t.side_m += c.side_increment;
                self.aim.aim([0.0, 1.0]);
            }
            KeyCode::Right | KeyCode::Char('d') => {
                t.side_m -= c.side_increment;
                self.aim.aim([0.0, -1.0]);
            }
            KeyCode::Char('q') => t.turn_rad += c.turn_increment,
            KeyCode::Char('e') => t.turn_rad -= c.turn_increment,
            KeyCode::Char('[') => t.single_support_s -= c.period_increment,
            KeyCode::Char(']') => t.single_support_s += c.period_increment,
            KeyCode::Char('0') => {
                *t = super::Teleop {
                    single_support_s: t.single_support_s,
                    ..super::Teleop::in_place(&self.config)
                };
            }
            KeyCode::Char(' ') => self.state.walk = !self.state.walk,
            KeyCode::Char('x') => return Some(Action::EStop),
            KeyCode::Char('r') => return Some(Action::Resume),
            KeyCode::Char('T') => return Some(Action::TorqueOff),
            // Robot frame here; `poll` turns it into the world's.
            KeyCode::Char('p') => return Some(Action::Push(self.aim.impulse())),
            _ => {}
        }
        // Keep the drive where the command will be: pressing past a limit does nothing but say so.
        if let Some(notice) = t.limit_notice(c, &self.config.limits) {
            self.notice = Some(notice.to_string());
        }
        *t = t.clamped(c, &self.config.limits);
        None
    }
}

impl<S: KeySource> Input for KeyboardInput<S> {
    fn name(&self) -> &str {
        "keyboard"
    }

    fn poll(&mut self, ctx: &PollContext<'_>) -> Intent {
        let mut actions = arrayvec::ArrayVec::new();
        while let Some(key) = self.keys.next_key() {
            let Some(a) = self.handle(key) else {
                continue;
            };
            if a == Action::Resume {
                self.state.resume_pressed(ctx.held);
            }
            if actions.try_push(super::push_in_world(a, ctx.last)).is_err() {
                break;
            }
        }
        Intent {
            request: WalkRequest {
                walk: self.state.walk,
                command: self.state.teleop.command(&self.config),
            },
            actions,
            notice: self.notice.take(),
        }
    }

    fn help(&self) -> String {
        "↑↓ forward  ←→ side  q/e turn  [ ] period  0 in place  space walk/stop  x e-stop  r r: resume  T torque off  p push (along the last \
         arrow)  Esc quit"
            .into()
    }

    fn resume_key(&self) -> Option<String> {
        Some("r".into())
    }
}
