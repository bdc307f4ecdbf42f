//! Typed records of what happened in a run. Each line of the `events` log carries one beside its
//! text (component [`RECORD_COMPONENT`], JSON), so that `capwalk inspect` and people's own
//! analyses read fields in SI units, not prose. The text a person reads is the record's
//! [`std::fmt::Display`].

use rerun::{AnyValues, AsComponents, RecordingStream, TextLog};
use serde::{Deserialize, Serialize};

use super::{VizError, log_err, paths};

use crate::walking::command::Command;
use crate::walking::events::WalkEvent;

/// The component of an `events` row that holds its record (JSON text).
pub const RECORD_COMPONENT: &str = "capwalk:record";

/// Why the posture is held.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HoldReason {
    EStop,
    TorqueOff,
    /// A persistent fault (its notice).
    Fault(String),
}

impl std::fmt::Display for HoldReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            HoldReason::EStop => write!(f, "e-stop"),
            HoldReason::TorqueOff => write!(f, "torque off"),
            HoldReason::Fault(notice) => write!(f, "fault ({notice})"),
        }
    }
}

/// One event of a run, SI units, world frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum EventRecord {
    /// The walking method's own (landing, manipulation, step adjustment, clipping, …).
    Walk { event: WalkEvent },
    /// The desired command changed (method.md §3.2 order: s, m, rad).
    CommandChange {
        t_s: f64,
        before: [f64; 10],
        after: [f64; 10],
    },
    /// A push on the torso, N·s, world; `applied: false` on a backend that cannot push.
    Push {
        t_s: f64,
        impulse_ns: [f64; 2],
        applied: bool,
    },
    /// The controller stopped and the servos hold the last targets.
    Held { t_s: f64, why: HoldReason },
    /// Standing control again after an e-stop (confirmed): the held targets blend into the
    /// standing posture on the feet where they are.
    Resumed { t_s: f64 },
    /// Torque off: `limp` on a real robot; the simulator does not model it.
    TorqueOff { t_s: f64, limp: bool },
    /// The robot fell.
    Fall { t_s: f64, reason: String },
    /// Anything else a person should read: a notice of the input or the backend, how the run
    /// ended, a hint.
    Notice {
        t_s: f64,
        text: String,
        warning: bool,
    },
}

impl EventRecord {
    /// The command change from `before` to `after` at `t_s`.
    #[must_use]
    pub fn command_change(t_s: f64, before: &Command, after: &Command) -> Self {
        EventRecord::CommandChange {
            t_s,
            before: before.to_array(),
            after: after.to_array(),
        }
    }

    /// When it happened, s.
    #[must_use]
    pub fn t_s(&self) -> f64 {
        match self {
            EventRecord::Walk { event } => event.t_s(),
            EventRecord::CommandChange { t_s, .. }
            | EventRecord::Push { t_s, .. }
            | EventRecord::Held { t_s, .. }
            | EventRecord::Resumed { t_s }
            | EventRecord::TorqueOff { t_s, .. }
            | EventRecord::Fall { t_s, .. }
            | EventRecord::Notice { t_s, .. } => *t_s,
        }
    }

    /// Whether a person should see it as a warning.
    #[must_use]
    pub fn is_warning(&self) -> bool {
        match self {
            EventRecord::Walk { event } => event.is_warning(),
            EventRecord::CommandChange { .. } => false,
            EventRecord::Notice { warning, .. } => *warning,
            EventRecord::Push { .. }
            | EventRecord::Held { .. }
            | EventRecord::Resumed { .. }
            | EventRecord::TorqueOff { .. }
            | EventRecord::Fall { .. } => true,
        }
    }

    /// Its level in the event log: `WARN` for a warning; [`super::blueprint::CHANGE_LEVEL`] for
    /// a command change and a step Algorithm 1 modified (what the controller did with a change),
    /// which the log shows by default with the warnings; `INFO` for the rest (the per-step
    /// lines, a step as commanded among them).
    #[must_use]
    pub fn level(&self) -> &'static str {
        match self {
            r if r.is_warning() => rerun::TextLogLevel::WARN,
            EventRecord::CommandChange { .. } => super::blueprint::CHANGE_LEVEL,
            EventRecord::Walk {
                event: WalkEvent::Manipulation(m),
            } if m.outcome != crate::walking::events::Outcome::AsCommanded => {
                super::blueprint::CHANGE_LEVEL
            }
            _ => rerun::TextLogLevel::INFO,
        }
    }

    /// What the record is about, for the status panel: a newer record on the same topic takes
    /// the place of an older one (the next ZMP clip, the same step's adjustment made again, the
    /// next command change), so that one kind of event cannot crowd out the others.
    #[must_use]
    pub fn topic(&self) -> String {
        let walk = |event: &WalkEvent| match event {
            WalkEvent::Started { .. } | WalkEvent::Stopping { .. } | WalkEvent::Stopped { .. } => {
                "walk".to_owned()
            }
            WalkEvent::Manipulation(m) => format!("decision on step {}", m.step),
            WalkEvent::StepAdjusted(a) => format!("adjustment of step {}", a.step),
            WalkEvent::Landing { .. } => "landing".to_owned(),
            WalkEvent::StopDeferred { .. } => "stop deferred".to_owned(),
            WalkEvent::StartImpossible { .. } => "start impossible".to_owned(),
            WalkEvent::CommandRejected { .. } => "command rejected".to_owned(),
            WalkEvent::MeasurementRejected { .. } => "measurement rejected".to_owned(),
            WalkEvent::ZmpClipped { .. } => "zmp clipped".to_owned(),
            WalkEvent::CorrectionBounded { .. } => "correction bounded".to_owned(),
            WalkEvent::IkClamped { side, .. } => format!("ik clamped {side}"),
        };
        match self {
            EventRecord::Walk { event } => walk(event),
            EventRecord::CommandChange { .. } => "command".to_owned(),
            EventRecord::Push { .. } => "push".to_owned(),
            EventRecord::Held { .. } | EventRecord::Resumed { .. } => "hold".to_owned(),
            EventRecord::TorqueOff { .. } => "torque off".to_owned(),
            EventRecord::Fall { .. } => "fall".to_owned(),
            // A notice's own words up to its first `:` ("resume: …", "gamepad connected: …").
            EventRecord::Notice { text, .. } => {
                format!("notice {}", text.split(':').next().unwrap_or(text))
            }
        }
    }

    /// The record as JSON (what the recording holds).
    #[must_use]
    pub fn to_json(&self) -> String {
        // A record holds only numbers, strings and enums: serialising cannot fail.
        serde_json::to_string(self).unwrap_or_default()
    }
}

impl std::fmt::Display for EventRecord {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            EventRecord::Walk { event } => write!(f, "{event}"),
            EventRecord::CommandChange { before, after, .. } => {
                let change = super::command_change(
                    &Command::from_array(*before),
                    &Command::from_array(*after),
                );
                write!(f, "command: {}", change.as_deref().unwrap_or("unchanged"))
            }
            EventRecord::Push {
                impulse_ns,
                applied: true,
                ..
            } => write!(
                f,
                "push: ({:.2}, {:.2}) N·s on the torso",
                impulse_ns[0], impulse_ns[1]
            ),
            EventRecord::Push { applied: false, .. } => {
                write!(f, "push: not available on this backend")
            }
            EventRecord::Held { why, .. } => write!(f, "{why}: posture held, walking stopped"),
            EventRecord::Resumed { .. } => {
                write!(f, "resumed: standing control again where the robot stands")
            }
            EventRecord::TorqueOff { limp: true, .. } => {
                write!(f, "torque off: the servos are limp")
            }
            EventRecord::TorqueOff { limp: false, .. } => {
                write!(f, "torque off: not simulated, the servos keep holding")
            }
            EventRecord::Fall { reason, .. } => write!(f, "fall: {reason}"),
            EventRecord::Notice { text, .. } => write!(f, "{text}"),
        }
    }
}

/// Logs `record` on `events` at the stream's current time: its text (a warning or info line) and,
/// in the same row, the record itself.
pub(super) fn log_record(rec: &RecordingStream, record: &EventRecord) -> Result<(), VizError> {
    let text = TextLog::new(record.to_string()).with_level(record.level());
    let data = AnyValues::default()
        .with_component::<rerun::components::Text>(RECORD_COMPONENT, [record.to_json()]);
    rec.log(
        paths::EVENTS,
        &[&text as &dyn AsComponents, &data as &dyn AsComponents],
    )
    .map_err(log_err)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Side;
    use crate::walking::geometry::Pose2;

    #[test]
    fn records_survive_json_and_read_as_before() {
        let landing = WalkEvent::Landing {
            t_s: 2.73,
            step: 3,
            foot: Side::Right,
            pose: Pose2::new(0.1178, -0.037, 0.0),
        };
        let before = Command::from_paper_units([0.4, 0.4, 0.4, 0.4, 8.0, 8.0, 6.4, 7.4, 0.0, 0.0]);
        let after = Command::from_paper_units([0.4, 0.4, 0.4, 0.4, 3.0, 3.0, 6.4, 7.4, 0.0, 0.0]);
        let records = [
            EventRecord::Walk { event: landing },
            EventRecord::command_change(2.6, &before, &after),
            EventRecord::Push {
                t_s: 1.0,
                impulse_ns: [0.5, -0.25],
                applied: true,
            },
            EventRecord::Held {
                t_s: 1.5,
                why: HoldReason::Fault("servo 7 overheating".into()),
            },
            EventRecord::TorqueOff {
                t_s: 1.6,
                limp: true,
            },
            EventRecord::Fall {
                t_s: 3.0,
                reason: "torso tilted 40°".into(),
            },
            EventRecord::Notice {
                t_s: 4.0,
                text: "quit: standing; recording closed".into(),
                warning: false,
            },
            EventRecord::Resumed { t_s: 4.5 },
        ];
        for r in &records {
            let back: EventRecord = serde_json::from_str(&r.to_json()).expect("parses");
            assert_eq!(&back, r);
        }
        assert!(records[0].to_json().contains(r#""kind":"walk""#));
        assert!(records[0].to_json().contains(r#""type":"landing""#));
        assert_eq!(records[0].to_string(), landing.to_string());
        assert_eq!(
            records[1].to_string(),
            "command: F_l 8.0 → 3.0 cm, F_r 8.0 → 3.0 cm"
        );
        assert_eq!(
            records[2].to_string(),
            "push: (0.50, -0.25) N·s on the torso"
        );
        assert_eq!(
            records[3].to_string(),
            "fault (servo 7 overheating): posture held, walking stopped"
        );
        assert_eq!(records[5].to_string(), "fall: torso tilted 40°");
        assert!(records[5].is_warning() && !records[6].is_warning());
        assert_eq!(records[1].t_s(), 2.6);
        // The event log's default filter shows warnings and changes, not the per-step lines.
        let levels: Vec<_> = records.iter().map(EventRecord::level).collect();
        assert_eq!(
            levels,
            [
                "INFO", "CHANGE", "WARN", "WARN", "WARN", "WARN", "INFO", "WARN"
            ]
        );
        assert!(
            levels
                .iter()
                .all(|l| *l == "INFO" || crate::viz::blueprint::EVENT_LEVELS.contains(l))
        );
    }
}
