//! Scenario files (TOML): a command script with triggers, for `capwalk plan`, headless runs and
//! tests. The paper's two scenarios ship in `assets/scenarios/`.
//!
//! ```toml
//! name = "paper-1"
//! units = "paper"            # commands in cm, degrees and s ("si": m, rad, s)
//! first_swing = "right"
//! region = "paper"           # "paper", "reduced", or { p_min = …, p_max = …, q_min = …, q_max = … } in `units`
//! initial = [0.4, 0.4, 0.4, 0.4, 4, 4, 7.4, 7.4, 0, 0]
//! stop_after_step = 12       # request standing once step 12 has landed
//!
//! [[command]]
//! after_step = 2             # once step 2 has landed
//! c = [0.4, 0.4, 0.4, 0.4, 8, 8, 6.4, 7.4, 0, 0]
//!
//! [[command]]
//! step = 3                   # 0.2 s into step 3's single support
//! into_single_support = 0.2
//! c = [...]
//!
//! [[command]]
//! time = 4.0                 # at 4 s after the start
//! c = [...]
//!
//! [[push]]                   # an impulse on the torso (simulator), N·s, world x and y
//! step = 4                   # same triggers as commands
//! into_single_support = 0.1
//! impulse = [0.0, 0.5]
//!
//! [[stand]]                  # the start/stop button: finish the step and stand (same triggers)
//! time = 12.0
//!
//! [[walk]]                   # and walk again with the command in force
//! time = 14.0
//! ```
//! A malformed file fails with its path, line and reason; a command outside the configured
//! `[limits]` fails with the line of its `c =` and the field's name ([`Scenario::check_limits`]).
//!
//! A scenario starts walking at once. It is over once the robot stands again after walking while
//! the script asks to stand and no `[[walk]]` entry is left to fire.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::Side;
use crate::walking::command::Command;
use crate::walking::command::CommandLimits;
use crate::walking::feasibility::ZmpRegion;

/// Why a scenario could not be used.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    #[error("{path}: cannot read")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}:{line}: {reason}")]
    Invalid {
        path: PathBuf,
        line: usize,
        reason: String,
    },
}

/// When a scripted command takes effect.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Trigger {
    /// Once step `k` has landed.
    AfterStep(u32),
    /// `s` seconds into step `k`'s single support.
    IntoSingleSupport { step: u32, seconds: f64 },
    /// At this time after the run's start, s.
    Time(f64),
}

/// One scripted command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScriptedCommand {
    pub trigger: Trigger,
    /// SI.
    pub command: Command,
    /// Line of the entry in the file (for messages).
    pub line: usize,
}

/// A scripted push on the torso.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScriptedPush {
    pub trigger: Trigger,
    /// Impulse, world x and y, N·s.
    pub impulse: [f64; 2],
    pub line: usize,
}

/// A scripted press of the start/stop button: stand (`walk: false`) or walk again.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScriptedWalk {
    pub trigger: Trigger,
    /// Walk (`[[walk]]`) or stand (`[[stand]]`).
    pub walk: bool,
    pub line: usize,
}

/// The units a scenario file writes its commands in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Units {
    /// cm, degrees, s (the paper's).
    Paper,
    /// m, rad, s.
    Si,
}

/// A whole scenario, SI units.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    pub name: String,
    /// The file it came from (for messages).
    pub path: PathBuf,
    /// The units the file is written in (for messages).
    pub units: Units,
    pub first_swing: Side,
    pub region: ZmpRegion,
    pub initial: Command,
    pub commands: Vec<ScriptedCommand>,
    pub pushes: Vec<ScriptedPush>,
    /// `[[stand]]` and `[[walk]]` entries, in file order.
    pub walking: Vec<ScriptedWalk>,
    /// Line of `initial` in the file.
    pub initial_line: usize,
    /// Request standing once this step has landed.
    pub stop_after_step: Option<u32>,
    /// Longest the run may last, s (a safety net for scripted runs).
    pub max_duration: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScenario {
    name: String,
    units: toml::Spanned<String>,
    first_swing: Side,
    region: toml::Spanned<RawRegion>,
    initial: toml::Spanned<[f64; 10]>,
    #[serde(default)]
    stop_after_step: Option<u32>,
    #[serde(default = "default_max_duration")]
    max_duration: f64,
    #[serde(default)]
    command: Vec<toml::Spanned<RawEntry>>,
    #[serde(default)]
    push: Vec<toml::Spanned<RawEntry>>,
    #[serde(default)]
    stand: Vec<toml::Spanned<RawEntry>>,
    #[serde(default)]
    walk: Vec<toml::Spanned<RawEntry>>,
}

fn default_max_duration() -> f64 {
    120.0
}

#[derive(Deserialize)]
#[serde(untagged)]
enum RawRegion {
    Named(String),
    Bounds(ZmpRegion),
}

/// A `[[command]]` or `[[push]]` entry: one trigger and its payload.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawEntry {
    #[serde(default)]
    after_step: Option<u32>,
    #[serde(default)]
    step: Option<u32>,
    #[serde(default)]
    into_single_support: Option<f64>,
    #[serde(default)]
    time: Option<f64>,
    /// The command (`[[command]]`).
    #[serde(default)]
    c: Option<toml::Spanned<[f64; 10]>>,
    /// The impulse, N·s (`[[push]]`).
    #[serde(default)]
    impulse: Option<[f64; 2]>,
}

impl RawEntry {
    fn trigger(&self) -> Result<Trigger, String> {
        match (
            self.after_step,
            self.step,
            self.into_single_support,
            self.time,
        ) {
            (Some(k), None, None, None) => Ok(Trigger::AfterStep(k)),
            (None, Some(step), Some(seconds), None) if seconds.is_finite() && seconds >= 0.0 => {
                Ok(Trigger::IntoSingleSupport { step, seconds })
            }
            (None, None, None, Some(t)) if t.is_finite() && t >= 0.0 => Ok(Trigger::Time(t)),
            _ => Err("needs exactly one trigger: `after_step = k`, \
                      `step = k` with `into_single_support = s` (s ≥ 0), or `time = t` (t ≥ 0)"
                .into()),
        }
    }
}

/// Line number (from 1) of a byte offset.
fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}

impl Scenario {
    /// The paper's scenario 1 as shipped (`assets/scenarios/paper-1.toml`, compiled in: the
    /// demo and the benchmark run from anywhere).
    ///
    /// # Errors
    /// Only if the shipped file is broken.
    pub fn paper_1() -> Result<Scenario, ScenarioError> {
        Scenario::from_toml_str(
            include_str!("../assets/scenarios/paper-1.toml"),
            Path::new("assets/scenarios/paper-1.toml"),
        )
    }

    /// Reads a scenario file.
    pub fn from_file(path: &Path) -> Result<Scenario, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Read {
            path: path.to_owned(),
            source,
        })?;
        Scenario::from_toml_str(&text, path)
    }

    /// Parses scenario text; `path` only names it in errors.
    pub fn from_toml_str(text: &str, path: &Path) -> Result<Scenario, ScenarioError> {
        let invalid = |line: usize, reason: String| ScenarioError::Invalid {
            path: path.to_owned(),
            line,
            reason,
        };
        let raw: RawScenario = toml::from_str(text).map_err(|e| {
            let line = e.span().map_or(1, |s| line_of(text, s.start));
            invalid(line, e.message().to_owned())
        })?;
        let units_line = line_of(text, raw.units.span().start);
        let (units, to_si): (Units, fn([f64; 10]) -> Command) = match raw.units.get_ref().as_str() {
            "paper" => (Units::Paper, Command::from_paper_units),
            "si" => (Units::Si, Command::from_array),
            other => {
                return Err(invalid(
                    units_line,
                    format!(
                        "units must be \"paper\" (cm, deg, s) or \"si\" (m, rad, s), not {other:?}"
                    ),
                ));
            }
        };
        let length_scale = if raw.units.get_ref() == "paper" {
            0.01
        } else {
            1.0
        };
        let region_line = line_of(text, raw.region.span().start);
        let region = match raw.region.into_inner() {
            RawRegion::Named(n) if n == "paper" => ZmpRegion::PAPER,
            RawRegion::Named(n) if n == "reduced" => ZmpRegion::REDUCED,
            RawRegion::Named(n) => {
                return Err(invalid(
                    region_line,
                    format!(
                        "region must be \"paper\", \"reduced\" or a table of bounds, not {n:?}"
                    ),
                ));
            }
            RawRegion::Bounds(b) => ZmpRegion {
                p_min: b.p_min * length_scale,
                p_max: b.p_max * length_scale,
                q_min: b.q_min * length_scale,
                q_max: b.q_max * length_scale,
            },
        };
        region
            .validate()
            .map_err(|r| invalid(region_line, format!("region: {r}")))?;
        let initial_line = line_of(text, raw.initial.span().start);
        let initial = to_si(raw.initial.into_inner());
        check_command(&initial).map_err(|r| invalid(initial_line, format!("initial: {r}")))?;
        if !(raw.max_duration.is_finite() && raw.max_duration > 0.0) {
            return Err(invalid(
                1,
                "max_duration must be a positive number of seconds".into(),
            ));
        }
        let mut commands = Vec::with_capacity(raw.command.len());
        for entry in raw.command {
            let line = line_of(text, entry.span().start);
            let c = entry.into_inner();
            let trigger = c
                .trigger()
                .map_err(|r| invalid(line, format!("a command {r}")))?;
            let (Some(values), None) = (c.c, c.impulse) else {
                return Err(invalid(
                    line,
                    "a command needs `c = [...]` (and no `impulse`)".into(),
                ));
            };
            // Messages about the values point at the `c =` line, not the table's header.
            let line = line_of(text, values.span().start);
            let command = to_si(values.into_inner());
            check_command(&command).map_err(|r| invalid(line, r))?;
            commands.push(ScriptedCommand {
                trigger,
                command,
                line,
            });
        }
        let mut pushes = Vec::with_capacity(raw.push.len());
        for entry in raw.push {
            let line = line_of(text, entry.span().start);
            let p = entry.into_inner();
            let trigger = p
                .trigger()
                .map_err(|r| invalid(line, format!("a push {r}")))?;
            let (Some(impulse), None) = (p.impulse, p.c) else {
                return Err(invalid(
                    line,
                    "a push needs `impulse = [x, y]` (and no `c`)".into(),
                ));
            };
            if !impulse.iter().all(|v| v.is_finite() && v.abs() <= 10.0) {
                return Err(invalid(
                    line,
                    "a push impulse must be finite and within ±10 N·s".into(),
                ));
            }
            pushes.push(ScriptedPush {
                trigger,
                impulse,
                line,
            });
        }
        let mut walking = Vec::with_capacity(raw.stand.len() + raw.walk.len());
        for (entries, walk) in [(raw.stand, false), (raw.walk, true)] {
            let what = if walk { "a [[walk]]" } else { "a [[stand]]" };
            for entry in entries {
                let line = line_of(text, entry.span().start);
                let e = entry.into_inner();
                let trigger = e
                    .trigger()
                    .map_err(|r| invalid(line, format!("{what} {r}")))?;
                if e.c.is_some() || e.impulse.is_some() {
                    return Err(invalid(
                        line,
                        format!("{what} entry takes a trigger only (no `c`, no `impulse`)"),
                    ));
                }
                walking.push(ScriptedWalk {
                    trigger,
                    walk,
                    line,
                });
            }
        }
        walking.sort_by_key(|w| w.line);
        Ok(Scenario {
            name: raw.name,
            path: path.to_owned(),
            units,
            pushes,
            walking,
            initial_line,
            first_swing: raw.first_swing,
            region,
            initial,
            commands,
            stop_after_step: raw.stop_after_step,
            max_duration: raw.max_duration,
        })
    }
}

impl Scenario {
    /// Checks every command (and `initial`) against the configured limits: the error gives the
    /// line of its `c =` (or `initial =`), the field (`F_l`, …) and the limit's config key, in
    /// the file's units.
    pub fn check_limits(&self, limits: &CommandLimits) -> Result<(), ScenarioError> {
        let entries = std::iter::once((&self.initial, self.initial_line))
            .chain(self.commands.iter().map(|c| (&c.command, c.line)));
        for (command, line) in entries {
            if let Err(reason) = self.outside_limits(limits, command) {
                return Err(ScenarioError::Invalid {
                    path: self.path.clone(),
                    line,
                    reason,
                });
            }
        }
        Ok(())
    }

    fn outside_limits(&self, limits: &CommandLimits, c: &Command) -> Result<(), String> {
        let Some((i, v)) = limits.first_outside(c) else {
            return match limits.single_support_gap(c) {
                Some(gap) => {
                    let [l, r] = c.timing.single_support;
                    Err(format!(
                        "T_lss = {} s and T_rss = {} s differ by {} s, more than the limit {} s \
                         (config `limits.max_single_support_difference`)",
                        round6(l),
                        round6(r),
                        round6(gap),
                        round6(limits.max_single_support_difference)
                    ))
                }
                None => Ok(()),
            };
        };
        let (lo, hi) = limits.bounds(i);
        let (scale, unit) = match (self.units, i) {
            (_, 0..=3) => (1.0, "s"),
            (Units::Paper, 4..=7) => (100.0, "cm"),
            (Units::Si, 4..=7) => (1.0, "m"),
            (Units::Paper, _) => (180.0 / std::f64::consts::PI, "°"),
            (Units::Si, _) => (1.0, "rad"),
        };
        Err(format!(
            "{} = {} {unit} is outside the limits [{}, {}] {unit} (config `{}`)",
            Command::NAMES[i],
            round6(v * scale),
            round6(lo * scale),
            round6(hi * scale),
            CommandLimits::key_of(i)
        ))
    }
}

/// `v` rounded to 6 decimals (no 0.30000000000000004 in messages).
fn round6(v: f64) -> f64 {
    (v * 1e6).round() / 1e6
}

/// Basic sanity of a scripted command (the configured limits are checked where they are known).
fn check_command(c: &Command) -> Result<(), String> {
    if !c.is_finite() {
        return Err("every value of c must be a finite number".into());
    }
    if c.timing.single_support.iter().any(|&t| t <= 0.0) {
        return Err("single-support times (T_lss, T_rss) must be positive".into());
    }
    if c.timing.double_support.iter().any(|&t| t < 0.0) {
        return Err("double-support times (T_lds, T_rds) must not be negative".into());
    }
    if c.placement.side.iter().any(|&s| s <= 0.0) {
        return Err(
            "side steps (S_l, S_r) are distances between the ankles and must be positive".into(),
        );
    }
    Ok(())
}

/// Plays a scenario's commands against the walker's progress.
#[derive(Debug, Clone)]
pub struct ScriptPlayer {
    fired: Vec<bool>,
    pushes_fired: Vec<bool>,
    walking_fired: Vec<bool>,
    current: Command,
    /// What the `[[stand]]` / `[[walk]]` entries ask now (a scenario starts walking).
    walk: bool,
}

/// Where the walk is, as the script needs to know it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress {
    /// Time since the start, s.
    pub t_s: f64,
    /// Steps landed so far.
    pub landed: u32,
    /// The step in single support now and its elapsed time, s.
    pub single_support: Option<(u32, f64)>,
}

impl ScriptPlayer {
    /// A player for `scenario`, starting with its initial command.
    #[must_use]
    pub fn new(scenario: &Scenario) -> Self {
        Self {
            fired: vec![false; scenario.commands.len()],
            pushes_fired: vec![false; scenario.pushes.len()],
            walking_fired: vec![false; scenario.walking.len()],
            current: scenario.initial,
            walk: true,
        }
    }

    /// Whether the script asks to walk at `progress`: its `[[stand]]` and `[[walk]]` entries that
    /// have come due (in file order), and `stop_after_step`, which is final.
    pub fn walk_at(&mut self, scenario: &Scenario, progress: &Progress) -> bool {
        for (entry, fired) in scenario.walking.iter().zip(self.walking_fired.iter_mut()) {
            if *fired || !due(&entry.trigger, progress) {
                continue;
            }
            *fired = true;
            self.walk = entry.walk;
        }
        self.walk && !Self::wants_stop(scenario, progress)
    }

    /// Whether a `[[walk]]` entry has yet to fire (a scenario standing with one to come is not
    /// over).
    #[must_use]
    pub fn walk_pending(&self, scenario: &Scenario) -> bool {
        scenario
            .walking
            .iter()
            .zip(&self.walking_fired)
            .any(|(e, fired)| e.walk && !fired)
    }

    /// The command in force at `progress`, firing every trigger that has come due (in file order).
    pub fn command_at(&mut self, scenario: &Scenario, progress: &Progress) -> Command {
        for (entry, fired) in scenario.commands.iter().zip(self.fired.iter_mut()) {
            if *fired || !due(&entry.trigger, progress) {
                continue;
            }
            *fired = true;
            self.current = entry.command;
        }
        self.current
    }

    /// The pushes that come due at `progress` (each fires once), summed, N·s.
    pub fn pushes_at(&mut self, scenario: &Scenario, progress: &Progress) -> Option<[f64; 2]> {
        let mut total: Option<[f64; 2]> = None;
        for (p, fired) in scenario.pushes.iter().zip(self.pushes_fired.iter_mut()) {
            if *fired || !due(&p.trigger, progress) {
                continue;
            }
            *fired = true;
            let t = total.get_or_insert([0.0; 2]);
            t[0] += p.impulse[0];
            t[1] += p.impulse[1];
        }
        total
    }

    /// Whether the scenario asks to stand now.
    #[must_use]
    pub fn wants_stop(scenario: &Scenario, progress: &Progress) -> bool {
        scenario
            .stop_after_step
            .is_some_and(|k| progress.landed >= k)
    }
}

/// Whether a trigger has come due. Times compare with 1 µs slack so that "0.2 s in" fires on the
/// tick that is 0.2 s in, not one later because of rounding.
fn due(trigger: &Trigger, p: &Progress) -> bool {
    const SLACK_S: f64 = 1e-6;
    match *trigger {
        Trigger::AfterStep(k) => p.landed >= k,
        Trigger::IntoSingleSupport { step, seconds } => match p.single_support {
            Some((s, elapsed)) => s > step || (s == step && elapsed + SLACK_S >= seconds),
            None => p.landed >= step,
        },
        Trigger::Time(t) => p.t_s + SLACK_S >= t,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;

    const BASE: &str = "name = \"t\"\nunits = \"paper\"\nfirst_swing = \"right\"\nregion = \
                        \"paper\"\ninitial = [0.4, 0.4, 0.4, 0.4, 2, 2, 7.4, 7.4, 0, 0]\n";

    fn parse(text: &str) -> Result<Scenario, ScenarioError> {
        Scenario::from_toml_str(text, Path::new("s.toml"))
    }

    fn at(t_s: f64, landed: u32) -> Progress {
        Progress {
            t_s,
            landed,
            single_support: None,
        }
    }

    #[test]
    fn stand_and_walk_entries_press_the_start_button_in_file_order() {
        let s = parse(&format!(
            "{BASE}\n[[walk]]\ntime = 3.0\n\n[[stand]]\ntime = 1.0\n\n[[stand]]\nafter_step = 9\n"
        ))
        .expect("parses");
        assert_eq!(s.walking.len(), 3);
        assert!(s.walking.windows(2).all(|w| w[0].line < w[1].line));
        let mut player = ScriptPlayer::new(&s);
        assert!(player.walk_at(&s, &at(0.5, 0)));
        assert!(player.walk_pending(&s));
        assert!(!player.walk_at(&s, &at(1.0, 2)));
        assert!(player.walk_at(&s, &at(3.0, 2)));
        assert!(!player.walk_pending(&s));
        assert!(!player.walk_at(&s, &at(4.0, 9)));
    }

    #[test]
    fn stand_and_walk_entries_take_a_trigger_only() {
        for bad in [
            "\n[[stand]]\ntime = 1.0\nc = [0.4, 0.4, 0.4, 0.4, 2, 2, 7.4, 7.4, 0, 0]\n",
            "\n[[walk]]\ntime = 1.0\nimpulse = [0.1, 0.0]\n",
            "\n[[walk]]\n",
        ] {
            match parse(&format!("{BASE}{bad}")) {
                Err(ScenarioError::Invalid { line, reason, .. }) => {
                    assert_eq!(line, 7, "{reason}");
                }
                other => panic!("{bad:?} gave {other:?}"),
            }
        }
    }

    #[test]
    fn a_command_outside_the_limits_names_its_field_key_and_line() {
        let limits = Config::default_config().expect("config").limits;
        let s = parse(&format!(
            "{BASE}\n[[command]]\ntime = 1.0\n# too far\nc = [0.4, 0.4, 0.4, 0.4, 12, 2, 7.4, 7.4, 0, \
             0]\n"
        ))
        .expect("parses: the limits are the config's");
        let err = s.check_limits(&limits).expect_err("12 cm is beyond 9 cm");
        let text = err.to_string();
        assert!(text.starts_with("s.toml:10: F_l = 12 cm"), "{text}");
        assert!(text.contains("limits.max_forward"), "{text}");
        let s =
            parse(&BASE.replace("0.4, 0.4, 0.4, 0.4, 2", "0.1, 0.4, 0.4, 0.4, 2")).expect("parses");
        let text = s.check_limits(&limits).expect_err("0.1 s").to_string();
        assert!(text.starts_with("s.toml:5: T_lss = 0.1 s"), "{text}");
        // Each within its range, but a limping gait: the two legs' single supports too far apart.
        let s =
            parse(&BASE.replace("0.4, 0.4, 0.4, 0.4, 2", "0.7, 0.4, 0.4, 0.4, 2")).expect("parses");
        let text = s
            .check_limits(&limits)
            .expect_err("0.3 s apart")
            .to_string();
        assert!(
            text.starts_with("s.toml:5: T_lss = 0.7 s and T_rss = 0.4 s differ by 0.3 s"),
            "{text}"
        );
        assert!(
            text.contains("limits.max_single_support_difference"),
            "{text}"
        );
        assert!(parse(BASE).expect("parses").check_limits(&limits).is_ok());
    }
}
