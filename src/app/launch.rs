//! How `capwalk run` turns what a person asked for into a run: which input, which scenario,
//! which sinks, which setup, and the guards that keep a real robot safe. `main.rs` only parses
//! the arguments into a [`RunRequest`] and prints what comes back.

use std::path::PathBuf;

use super::backends::{BackendChoice, RobotPort};
use super::live::{LiveOptions, default_recording_path};
use crate::backend::sim::SimParams;
use crate::config::Config;
use crate::controller::{RunChoices, Stabilizer};
use crate::input::Input;
use crate::input::gamepad::{GamepadError, GamepadInput};
use crate::input::keyboard::{KeyboardError, KeyboardInput, Terminal};
use crate::input::script::ScriptInput;
use crate::scenario::{Scenario, ScenarioError};
use crate::viz::{Sinks, WebViewer};
use crate::walking::reference_cp::ReferenceMode;

/// `run --backend robot --fast` (the emulator's pty only): how long answers are awaited, ms.
const FAST_REPLY_MARGIN_MS: f64 = 100.0;
const FAST_TICK_BUDGET_MS: f64 = 200.0;

/// Where commands come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InputKind {
    Gamepad,
    Keyboard,
    Script,
}

/// The robot a run drives, as asked.
// Made once per run: the simulator's parameters need no box.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
pub enum BackendRequest {
    Sim(SimParams),
    /// The real robot (or the emulator) on this serial port.
    Robot(String),
}

/// What a person asked `capwalk run` for.
#[derive(Debug, Clone, PartialEq)]
pub struct RunRequest {
    pub backend: BackendRequest,
    pub input: Option<InputKind>,
    pub scenario: Option<PathBuf>,
    pub fast: bool,
    pub headless: bool,
    pub spawn: bool,
    pub connect: Option<String>,
    pub save: Option<PathBuf>,
    pub no_save: bool,
    pub max_duration_s: Option<f64>,
    pub stabilizer: Stabilizer,
    pub reference: Option<ReferenceMode>,
    pub use_truth: bool,
    /// Serve the web viewer on localhost (`--web`).
    pub web: bool,
    /// Show the status line (not with `--json`, and only on a terminal).
    pub status: bool,
}

/// Why a run cannot be made as asked.
#[derive(Debug, thiserror::Error)]
pub enum LaunchError {
    #[error(
        "--fast drives the robot faster than real time: only for the emulator's pseudo-terminal \
         (/dev/pts/N), never for {0}"
    )]
    FastOnRealPort(String),
    #[error(
        "--backend robot needs --input gamepad|keyboard|script (the robot never walks a demo on \
         its own)"
    )]
    RobotNeedsInput,
    #[error("--scenario needs --input script")]
    ScenarioWithoutScript,
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    #[error("a script input needs a scenario")]
    NoScenario,
    #[error(transparent)]
    Gamepad(#[from] GamepadError),
    #[error(transparent)]
    Keyboard(#[from] KeyboardError),
}

/// The input a run takes: the one asked for; else a script when a scenario is given; else a
/// gamepad if one is connected, the keyboard on a terminal, the demo scenario otherwise. A real
/// robot never picks by itself.
///
/// # Errors
/// A real robot with no input named.
pub fn choose_input(
    request: &RunRequest,
    gamepad_connected: impl FnOnce() -> bool,
    on_terminal: bool,
) -> Result<InputKind, LaunchError> {
    match (request.input, &request.scenario, &request.backend) {
        (Some(k), _, _) => Ok(k),
        (None, Some(_), _) => Ok(InputKind::Script),
        (None, None, BackendRequest::Robot(_)) => Err(LaunchError::RobotNeedsInput),
        (None, None, BackendRequest::Sim(_)) => Ok(if gamepad_connected() {
            InputKind::Gamepad
        } else if on_terminal {
            InputKind::Keyboard
        } else {
            InputKind::Script
        }),
    }
}

/// `--fast` on a real robot's port is refused: only the emulator's pseudo-terminal may be driven
/// faster than real time.
///
/// # Errors
/// `--fast` with a port that is not `/dev/pts/N`.
pub fn check_fast(request: &RunRequest) -> Result<(), LaunchError> {
    match &request.backend {
        BackendRequest::Robot(port) if request.fast && !port.starts_with("/dev/pts/") => {
            Err(LaunchError::FastOnRealPort(port.clone()))
        }
        _ => Ok(()),
    }
}

/// The scenario a script input plays: the file asked for (checked against `[limits]`), or the
/// demo.
///
/// # Errors
/// A scenario file that cannot be read, parsed or followed; `--scenario` without a script.
pub fn scenario_for(
    request: &RunRequest,
    kind: InputKind,
    config: &Config,
) -> Result<Option<Scenario>, LaunchError> {
    match (&request.scenario, kind) {
        (Some(path), InputKind::Script) => {
            let s = Scenario::from_file(path)?;
            s.check_limits(&config.limits)?;
            Ok(Some(s))
        }
        // The demo: the paper's scenario 1.
        (None, InputKind::Script) => Ok(Some(Scenario::paper_1()?)),
        (Some(_), _) => Err(LaunchError::ScenarioWithoutScript),
        (None, _) => Ok(None),
    }
}

/// Whether there is a display to show a window on.
#[must_use]
pub fn display_available() -> bool {
    std::env::var_os("DISPLAY").is_some() || std::env::var_os("WAYLAND_DISPLAY").is_some()
}

/// Whether a viewer can be started here: `rerun` on PATH and a display to show it on.
#[must_use]
pub fn viewer_available() -> bool {
    let on_path = std::env::var_os("PATH")
        .is_some_and(|p| std::env::split_paths(&p).any(|d| d.join("rerun").is_file()));
    display_available() && on_path
}

/// Whether to start a native viewer: when asked, or by default where one can run (never with
/// `--fast`, `--headless` or `--web`).
#[must_use]
pub fn spawn_viewer(request: &RunRequest, available: bool) -> bool {
    request.spawn || (!request.headless && !request.fast && !request.web && available)
}

/// Opens the input: the gamepad, the keyboard (which takes the terminal in raw mode until the
/// input is dropped), or the scenario; and, for a gamepad, a line saying which (or that none is
/// connected yet).
///
/// # Errors
/// The gamepad subsystem or the terminal cannot be opened.
pub fn open_input(
    kind: InputKind,
    config: &Config,
    scenario: Option<&Scenario>,
) -> Result<(Box<dyn Input>, Option<String>), LaunchError> {
    Ok(match kind {
        InputKind::Gamepad => {
            let pad = GamepadInput::open(&config.input(), false)?;
            let note = match pad.pad_name() {
                Some(name) => format!("gamepad: {name}"),
                None => "no gamepad yet: connect one (walking starts on its start button)".into(),
            };
            (Box::new(pad), Some(note))
        }
        InputKind::Keyboard => {
            let terminal = Terminal::open()?;
            (
                Box::new(KeyboardInput::new(terminal, &config.input())),
                None,
            )
        }
        InputKind::Script => match scenario {
            Some(s) => (Box::new(ScriptInput::new(s.clone())), None),
            None => return Err(LaunchError::NoScenario),
        },
    })
}

/// The live run's options, and the configuration it runs with (on the emulator in lockstep,
/// answers are awaited as long as the tests do, so that a late answer is not a lost one).
#[must_use]
pub fn live_options(
    request: &RunRequest,
    config: &Config,
    scenario: Option<&Scenario>,
    name: &str,
    spawn: bool,
) -> (LiveOptions, Config) {
    let mut setup = RunChoices::from_config(config);
    if let Some(s) = scenario {
        setup.first_swing = s.first_swing;
        setup.region = s.region;
    }
    setup.reference = request.reference.unwrap_or(config.gait.reference);
    setup.stabilizer = request.stabilizer;
    let save = match (&request.save, request.no_save) {
        (_, true) => None,
        (Some(p), false) => Some(p.clone()),
        (None, false) => Some(default_recording_path(name)),
    };
    let backend = match &request.backend {
        BackendRequest::Sim(params) => BackendChoice::Sim(*params),
        BackendRequest::Robot(port) => BackendChoice::Robot(RobotPort {
            path: port.clone(),
            pace: !request.fast,
        }),
    };
    let mut config = *config;
    if matches!(request.backend, BackendRequest::Robot(_)) && request.fast {
        config.robot.reply_margin_ms = config.robot.reply_margin_ms.max(FAST_REPLY_MARGIN_MS);
        config.robot.tick_budget_ms = config.robot.tick_budget_ms.max(FAST_TICK_BUDGET_MS);
    }
    let options = LiveOptions {
        backend,
        use_truth: request.use_truth,
        setup,
        sinks: Sinks {
            save,
            spawn,
            connect: request.connect.clone(),
            web: request.web.then(|| WebViewer {
                open_browser: display_available(),
                ..WebViewer::default()
            }),
        },
        paced: !request.fast,
        max_duration_s: request.max_duration_s.or(scenario.map(|s| s.max_duration)),
        status: request.status,
    };
    (options, config)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn request(backend: BackendRequest) -> RunRequest {
        RunRequest {
            backend,
            input: None,
            scenario: None,
            fast: false,
            headless: false,
            spawn: false,
            connect: None,
            save: None,
            no_save: true,
            max_duration_s: None,
            stabilizer: Stabilizer::Cp,
            reference: None,
            use_truth: false,
            web: false,
            status: false,
        }
    }

    #[test]
    fn the_input_follows_what_is_there_and_a_robot_never_picks() {
        let sim = request(BackendRequest::Sim(SimParams::default()));
        let pick = |r: &RunRequest, pad, tty| choose_input(r, || pad, tty).ok();
        assert_eq!(pick(&sim, true, true), Some(InputKind::Gamepad));
        assert_eq!(pick(&sim, false, true), Some(InputKind::Keyboard));
        assert_eq!(pick(&sim, false, false), Some(InputKind::Script));
        let scripted = RunRequest {
            scenario: Some("x.toml".into()),
            ..sim.clone()
        };
        assert_eq!(pick(&scripted, true, true), Some(InputKind::Script));
        let robot = request(BackendRequest::Robot("/dev/ttyUSB0".into()));
        assert!(matches!(
            choose_input(&robot, || true, true),
            Err(LaunchError::RobotNeedsInput)
        ));
        let keyboard = RunRequest {
            input: Some(InputKind::Keyboard),
            ..robot
        };
        assert_eq!(pick(&keyboard, true, true), Some(InputKind::Keyboard));
    }

    #[test]
    fn fast_is_for_the_emulator_only() {
        let fast = |port: &str| RunRequest {
            fast: true,
            ..request(BackendRequest::Robot(port.into()))
        };
        assert!(matches!(
            check_fast(&fast("/dev/ttyUSB0")),
            Err(LaunchError::FastOnRealPort(_))
        ));
        assert!(check_fast(&fast("/dev/pts/3")).is_ok());
        let config = Config::default_config().expect("shipped config");
        let (options, lockstep) = live_options(&fast("/dev/pts/3"), &config, None, "t", false);
        assert!(!options.paced);
        assert!(lockstep.robot.reply_margin_ms >= FAST_REPLY_MARGIN_MS);
    }

    #[test]
    fn a_scenario_sets_the_first_swing_and_region_and_its_max_duration() {
        let config = Config::default_config().expect("shipped config");
        let r = request(BackendRequest::Sim(SimParams::default()));
        let scenario = scenario_for(&r, InputKind::Script, &config)
            .expect("the demo")
            .expect("a scenario");
        let (options, _) = live_options(&r, &config, Some(&scenario), "paper-1", false);
        assert_eq!(options.max_duration_s, Some(scenario.max_duration));
        // Both differ from the shipped configuration's (right swing first, the paper's region).
        let other = Scenario::from_toml_str(
            "name = \"left\"\nunits = \"paper\"\nfirst_swing = \"left\"\nregion = \"reduced\"\n\
             initial = [0.4, 0.4, 0.4, 0.4, 0, 0, 7.4, 7.4, 0, 0]\nstop_after_step = 2\n",
            std::path::Path::new("left.toml"),
        )
        .expect("a scenario");
        let defaults = RunChoices::from_config(&config);
        assert_ne!(other.first_swing, defaults.first_swing);
        assert_ne!(other.region, defaults.region);
        let (options, _) = live_options(&r, &config, Some(&other), "left", false);
        assert_eq!(options.setup.first_swing, other.first_swing);
        assert_eq!(options.setup.region, other.region);
        assert!(options.sinks.save.is_none());
        assert!(matches!(
            scenario_for(
                &RunRequest {
                    scenario: Some("x.toml".into()),
                    ..r
                },
                InputKind::Keyboard,
                &config
            ),
            Err(LaunchError::ScenarioWithoutScript)
        ));
        assert!(!spawn_viewer(
            &RunRequest {
                fast: true,
                ..request(BackendRequest::Sim(SimParams::default()))
            },
            true
        ));
    }
}
