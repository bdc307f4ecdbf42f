//! The status panel of a live run: a few lines on stderr, redrawn at 10 Hz, that fit the
//! terminal's width (80 columns and up; narrower terminals get the lines cut).
//!
//! ```text
//! single support · step 7 · 12.3 s                                   sim, keyboard
//! asked    F +3.0 cm  S 7.4/7.4 cm  θ +0.0°  T 0.40 s  walk
//! applied  F +3.0 cm  S 7.4/7.4 cm  θ +0.0°  T 0.40 s  as commanded
//!  2.1 s ago  desired ZMP clipped (4.0 mm)
//! loop     worst 5.2 ms in the last second (ΔT 5 ms): on time
//! keys     ↑↓ forward  ←→ side  q/e turn  [ ] period  0 in place  space walk/stop …
//! ```
//!
//! The asked command is the input's (it moves the moment a key or stick does, in double support
//! too); the applied one is the controller's. Events and warnings stay a few seconds with their
//! age and never take the key line's place. Rendering ([`Panel::render`]) is pure, so that tests
//! check it at any width.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use crate::bus::stats::BusStats;
use crate::controller::TickOutput;
use crate::viz::records::EventRecord;
use crate::walking::command::Command;
use crate::walking::events::{Manipulation, Outcome, WalkEvent};

/// Events shown at most at once.
const MAX_SHOWN: usize = 3;
/// How long an event stays, s; it is dimmed after half of it.
const SHOWN_S: f64 = 8.0;

/// One line of the event list: what, and when (wall clock).
#[derive(Debug, Clone)]
struct Shown {
    /// What it is about: a newer line on the topic replaces it.
    topic: String,
    text: String,
    warning: bool,
    at: Instant,
}

/// What the panel remembers between draws.
#[derive(Debug, Clone)]
pub struct Panel {
    /// What the run drives and with what: `sim, keyboard`.
    title: String,
    help: String,
    /// What the panel says while the posture is held: how to resume, how to end.
    held_help: String,
    last_decision: String,
    recent: VecDeque<Shown>,
    last_draw: Option<Instant>,
    /// Lines drawn last time (to move back over them).
    drawn: usize,
}

/// What one draw shows.
#[derive(Debug, Clone, Copy)]
pub struct View<'a> {
    pub out: &'a TickOutput,
    /// The command the input asks for now.
    pub asked: &'a Command,
    pub walk: bool,
    pub estopped: bool,
    /// The longest loop period of the last second, s, and the control period.
    pub worst_period_s: f64,
    pub dt_s: f64,
    pub bus: Option<BusStats>,
}

impl Panel {
    /// A panel for a run on `backend` driven by `input`, with the input's key help and its
    /// resume key (`Input::resume_key`).
    #[must_use]
    pub fn new(backend: &str, input: &str, help: String, resume_key: Option<&str>) -> Self {
        let end = "Esc or Ctrl-C ends the run";
        let held_help = match resume_key {
            Some(key) => format!(
                "{key} twice within {:.0} s resumes standing control  {end}",
                super::session::RESUME_CONFIRM_S
            ),
            None => format!("the controller is stopped and the servos hold  {end}"),
        };
        Self {
            title: format!("{backend}, {input}"),
            help,
            held_help,
            last_decision: "as commanded".into(),
            recent: VecDeque::new(),
            last_draw: None,
            drawn: 0,
        }
    }

    /// Adds a line to the event list (a warning, a push, a notice). A line on the same `topic`
    /// as one shown (`EventRecord::topic`: the next ZMP clip, the same step's adjustment made
    /// again) takes that one's place.
    pub fn note(&mut self, topic: &str, text: &str, warning: bool, at: Instant) {
        self.recent.retain(|s| s.topic != topic);
        self.recent.push_back(Shown {
            topic: topic.to_owned(),
            text: text.to_owned(),
            warning,
            at,
        });
        while self.recent.len() > MAX_SHOWN {
            self.recent.pop_front();
        }
    }

    /// Takes note of a tick's events: the decision on the last change, and the warnings.
    pub fn observe(&mut self, out: &TickOutput, at: Instant) {
        for e in out.events.iter() {
            match e {
                WalkEvent::Manipulation(m) => {
                    let why = m
                        .infeasible
                        .map_or(String::new(), |w| format!(", {}", w.name()));
                    self.last_decision = match m.outcome {
                        Outcome::AsCommanded => "as commanded".into(),
                        Outcome::Modified => format!("modified (λ {:.2}{why})", m.lambda),
                        Outcome::KeptPrevious => match m.infeasible {
                            Some(w) => format!("infeasible ({}): previous kept", w.name()),
                            None => "infeasible: previous kept".into(),
                        },
                        Outcome::NothingFeasible => "infeasible: nothing feasible".into(),
                        Outcome::NoSolution => "no solution".into(),
                        Outcome::Recovering => "recovering: the landing follows the CP".into(),
                    };
                    if m.outcome != Outcome::AsCommanded {
                        self.note("decision", &decision_line(m), true, at);
                    }
                }
                e if e.is_warning() => self.note_walk(e, at),
                _ => {}
            }
        }
    }

    /// A walking event's line, on its topic.
    fn note_walk(&mut self, event: &WalkEvent, at: Instant) {
        let record = EventRecord::Walk { event: *event };
        self.note(&record.topic(), &record.to_string(), true, at);
    }

    /// The panel's lines at `width` columns (each at most `width` characters), at `now`.
    #[must_use]
    pub fn render(&self, v: &View<'_>, width: usize, now: Instant) -> Vec<String> {
        let width = width.max(20);
        self.lines(v, width, now)
            .into_iter()
            .map(|l| l.chars().take(width).collect())
            .collect()
    }

    /// The panel's lines as laid out for `width` columns (at least 20), before the cut to the
    /// terminal's width that [`Panel::render`] makes.
    fn lines(&self, v: &View<'_>, width: usize, now: Instant) -> Vec<String> {
        let out = v.out;
        let mut lines = Vec::new();
        let state = if v.estopped {
            "E-STOP: posture held, walking stopped".to_owned()
        } else {
            format!(
                "{} · step {} · {:.1} s",
                out.phase.name().replace('_', " "),
                out.step,
                out.t_s
            )
        };
        lines.push(two_sides(&state, &self.title, width));
        let command = Command::drive_text;
        let walk = if v.walk { "walk" } else { "stand" };
        lines.push(format!("asked    {}  {walk}", command(v.asked)));
        // The decision beside the applied command, or under it when both do not fit.
        let applied = format!("applied  {}", command(&out.applied));
        if applied.chars().count() + 2 + self.last_decision.chars().count() <= width {
            lines.push(format!("{applied}  {}", self.last_decision));
        } else {
            lines.push(applied);
            lines.push(format!("         {}", self.last_decision));
        }
        for s in &self.recent {
            let age = now.saturating_duration_since(s.at).as_secs_f64();
            if age > SHOWN_S {
                continue;
            }
            let mark = if s.warning { "!" } else { " " };
            lines.push(format!("{mark}{age:4.1} s ago  {}", s.text));
        }
        let worst_ms = 1e3 * v.worst_period_s;
        let verdict = if v.worst_period_s <= 1.5 * v.dt_s {
            "on time"
        } else {
            "late: wall clock slips only"
        };
        let mut loop_line = format!(
            "loop     worst {worst_ms:.1} ms in the last second (ΔT {:.0} ms): {verdict}",
            1e3 * v.dt_s
        );
        if let Some(b) = v.bus {
            loop_line.push_str(&format!(
                "; bus {:.1} ms, {} timeouts, {} lost",
                1e-3 * b.tick_us,
                b.timeouts,
                b.lost
            ));
        }
        lines.push(loop_line);
        let help = if v.estopped {
            &self.held_help
        } else {
            &self.help
        };
        lines.extend(wrap("keys     ", help, width));
        lines
    }

    /// Draws the panel on stderr at most every 100 ms, over the last draw.
    pub fn draw(&mut self, v: &View<'_>) {
        use std::io::Write as _;
        let now = Instant::now();
        if self
            .last_draw
            .is_some_and(|t| now.duration_since(t) < Duration::from_millis(100))
        {
            return;
        }
        self.last_draw = Some(now);
        // A pseudo-terminal may report no size at all.
        let width = crossterm::terminal::size()
            .ok()
            .map(|(w, _)| usize::from(w))
            .filter(|&w| w >= 20)
            .unwrap_or(80);
        // One column short: a full last column makes some terminals wrap.
        let lines = self.render(v, width.saturating_sub(1), now);
        let mut s = String::new();
        if self.drawn > 1 {
            s.push_str(&format!("\r\x1b[{}A", self.drawn - 1));
        } else {
            s.push('\r');
        }
        for (i, l) in lines.iter().enumerate() {
            if i > 0 {
                s.push_str("\r\n");
            }
            s.push_str("\x1b[2K");
            s.push_str(l);
        }
        // Lines left over from a longer panel are cleared.
        for _ in lines.len()..self.drawn {
            s.push_str("\r\n\x1b[2K");
        }
        if self.drawn > lines.len() {
            s.push_str(&format!("\x1b[{}A", self.drawn - lines.len()));
        }
        self.drawn = lines.len();
        let mut err = std::io::stderr();
        // The panel is best effort: a closed stderr does not stop the robot.
        let _ = write!(err, "{s}");
        let _ = err.flush();
    }

    /// Leaves the panel where it is and moves below it.
    pub fn close(&mut self) {
        use std::io::Write as _;
        if self.drawn > 0 {
            let _ = write!(std::io::stderr(), "\r\n");
            self.drawn = 0;
        }
    }
}

impl Drop for Panel {
    fn drop(&mut self) {
        self.close();
    }
}

/// `left` and `right` on one line of `width`, `right` against the right edge when both fit.
fn two_sides(left: &str, right: &str, width: usize) -> String {
    let (l, r) = (left.chars().count(), right.chars().count());
    if l + 2 + r <= width {
        format!("{left}{}{right}", " ".repeat(width - l - r))
    } else {
        left.to_owned()
    }
}

/// `text` (items separated by two spaces) on lines of `width` after `label`, breaking between
/// items.
fn wrap(label: &str, text: &str, width: usize) -> Vec<String> {
    let indent = " ".repeat(label.chars().count());
    let mut lines = Vec::new();
    let mut line = label.to_owned();
    let mut empty = true;
    for item in text.split("  ").map(str::trim).filter(|s| !s.is_empty()) {
        let sep = if empty { "" } else { "  " };
        if !empty && line.chars().count() + sep.len() + item.chars().count() > width {
            lines.push(std::mem::replace(&mut line, indent.clone()));
            empty = true;
        }
        if !empty {
            line.push_str("  ");
        }
        line.push_str(item);
        empty = false;
    }
    lines.push(line);
    lines
}

/// A decision's line in the panel: the step, and what the event log says of the decision
/// ([`Manipulation::decision`]: the plan's P, Q, T and Tsw left out, so that the reason and the
/// changes fit 80 columns). One topic for every decision: a command refused at step after step
/// takes one line, the newest.
fn decision_line(m: &Manipulation) -> String {
    format!("step {} ({}): {}", m.step, m.swing, m.decision())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::controller::{Controller, RunChoices};

    const KEYS: &str = "↑↓ forward  ←→ side  q/e turn  [ ] period  0 in place  space walk/stop  \
                        x e-stop  T torque off  p push (along the last arrow)  Esc quit";

    fn output() -> (TickOutput, Command) {
        let config = Config::default_config().expect("config");
        let c = Controller::new(&config, &RunChoices::from_config(&config)).expect("controller");
        let mut asked = config.initial_command();
        asked.placement.forward = [-0.000_01, -0.000_01];
        asked.placement.turn = [15f64.to_radians(); 2];
        (c.output().clone(), asked)
    }

    fn view<'a>(out: &'a TickOutput, asked: &'a Command, estopped: bool) -> View<'a> {
        View {
            out,
            asked,
            walk: true,
            estopped,
            worst_period_s: 0.0052,
            dt_s: 0.005,
            bus: None,
        }
    }

    #[test]
    fn the_panel_fits_80_and_160_columns_and_keeps_every_key() {
        let (out, asked) = output();
        let mut panel = Panel::new("sim", "keyboard", KEYS.into(), Some("r"));
        let now = Instant::now();
        panel.note("zmp clipped", "desired ZMP clipped (4.0 mm)", true, now);
        panel.note("push", "push: (1.00, 0.00) N·s on the torso", true, now);
        for width in [80, 160] {
            // Laid out to fit, not cut to fit.
            let lines = panel.lines(&view(&out, &asked, false), width, now);
            assert!(
                lines.iter().all(|l| l.chars().count() <= width),
                "{lines:#?}"
            );
            let text = lines.join("\n");
            for key in [
                "↑↓", "←→", "q/e", "[ ]", "space", "x e-stop", "p push", "Esc quit",
            ] {
                assert!(text.contains(key), "{width}: {key} missing:\n{text}");
            }
            assert!(text.contains("asked    F +0.0 cm"), "{text}");
            assert!(text.contains("θ +15.0°"), "{text}");
            assert!(text.contains("push: (1.00"), "{text}");
            assert!(text.contains("on time"), "{text}");
            assert!(!text.contains("-0.0"), "{text}");
        }
        // A late loop is said within 80 columns too.
        let late = View {
            worst_period_s: 0.0182,
            ..view(&out, &asked, false)
        };
        let lines = panel.render(&late, 80, now).join("\n");
        assert!(lines.contains("late: wall clock slips only"), "{lines}");
        // At 160 columns the keys take one line, at 80 two.
        let keys = |w| {
            panel
                .render(&view(&out, &asked, false), w, now)
                .iter()
                .filter(|l| l.starts_with("keys") || l.starts_with("         "))
                .count()
        };
        assert_eq!(keys(160), 1);
        assert_eq!(keys(80), 2);
        // A decision's event line: the step and the decision, without the plan's numbers.
        let m = Manipulation {
            t_s: 1.0,
            step: 7,
            swing: crate::Side::Right,
            reason: crate::walking::events::ManipulationReason::SsStart,
            remaining_before_s: 0.15,
            plan: crate::walking::manipulation::ZmpPlan {
                p: 0.0,
                p_switch_s: 0.15,
                q: 0.0,
                duration_s: 0.15,
                switch_s: 0.075,
            },
            lambda: 0.0,
            outcome: Outcome::KeptPrevious,
            commanded: asked.placement,
            applied: out.applied.placement,
            infeasible: Some(crate::walking::feasibility::Infeasible::SwingSpeed),
        };
        assert_eq!(
            decision_line(&m),
            "step 7 (right): infeasible (swing speed): previous command kept"
        );
        // With its age, within 80 columns.
        assert!(13 + decision_line(&m).chars().count() <= 80);
        // A long decision goes under the applied command at 80 columns, beside it at 160.
        panel.last_decision = "infeasible (swing speed): previous kept".into();
        for (width, lines_for_it) in [(80, 2), (160, 1)] {
            let lines = panel.lines(&view(&out, &asked, false), width, now);
            assert!(
                lines.iter().all(|l| l.chars().count() <= width),
                "{lines:#?}"
            );
            let at = lines
                .iter()
                .position(|l| l.starts_with("applied"))
                .expect("applied line");
            let text = lines[at..at + lines_for_it].join("\n");
            assert!(
                text.contains("infeasible (swing speed): previous kept"),
                "{text}"
            );
        }
    }

    #[test]
    fn a_repeated_event_takes_its_own_place_not_the_others() {
        let (out, asked) = output();
        let mut panel = Panel::new("sim", "keyboard", KEYS.into(), Some("r"));
        let now = Instant::now();
        let push = EventRecord::Push {
            t_s: 1.0,
            impulse_ns: [1.0, 0.0],
            applied: true,
        };
        panel.note(&push.topic(), &push.to_string(), true, now);
        // Clips of every size, one after the other: one line, the newest.
        for by_m in [0.0014, 0.0003, 0.0021, 0.0009] {
            let clip = WalkEvent::ZmpClipped { t_s: 1.2, by_m };
            panel.note_walk(&clip, now);
        }
        for dx in ["-1.3", "-1.2", "-1.2", "-1.1"] {
            let text = format!("step 9 adjusted (right swing): landing moved {dx} cm x");
            panel.note("adjustment of step 9", &text, true, now);
        }
        let lines = panel.render(&view(&out, &asked, false), 80, now).join("\n");
        assert!(lines.contains("push: (1.00"), "{lines}");
        assert_eq!(lines.matches("desired ZMP clipped").count(), 1, "{lines}");
        assert!(lines.contains("by 0.09 cm"), "{lines}");
        assert_eq!(lines.matches("step 9 adjusted").count(), 1, "{lines}");
        assert!(lines.contains("-1.1 cm x"), "{lines}");
    }

    #[test]
    fn old_events_go_and_an_estop_says_what_holds_and_how_to_end() {
        let (out, asked) = output();
        let mut panel = Panel::new("sim", "keyboard", KEYS.into(), Some("r"));
        let then = Instant::now();
        panel.note("push", "push: (1.00, 0.00) N·s on the torso", true, then);
        let later = then + Duration::from_secs_f64(SHOWN_S + 1.0);
        let lines = panel
            .render(&view(&out, &asked, true), 80, later)
            .join("\n");
        assert!(!lines.contains("push"), "{lines}");
        assert!(lines.contains("E-STOP"), "{lines}");
        assert!(lines.contains("Esc or Ctrl-C ends the run"), "{lines}");
        assert!(lines.contains("r twice within 3 s resumes"), "{lines}");
    }
}
