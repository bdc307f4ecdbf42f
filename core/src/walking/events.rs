//! What the walking method reports as it goes: plain `Copy` values, formatted for people only at
//! the edge (the [`std::fmt::Display`] impls use cm and degrees).

use arrayvec::ArrayVec;
use serde::{Deserialize, Serialize};

use super::command::Placement;
use super::feasibility::Infeasible;
use super::geometry::Pose2;
use super::manipulation::ZmpPlan;
use super::step_adjustment::AdjustLimit;
use crate::Side;
use crate::display::{Cm, Deg};

/// Why a manipulation happened.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ManipulationReason {
    /// At the start of a single support.
    SsStart,
    /// The desired command changed during a single support.
    CommandChange,
}

impl ManipulationReason {
    /// `"ss_start"` or `"command_change"`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            ManipulationReason::SsStart => "ss_start",
            ManipulationReason::CommandChange => "command_change",
        }
    }
}

/// What Algorithm 1 did with the desired command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// Applied as commanded (λ = 1).
    AsCommanded,
    /// Placement modified (0 < λ < 1).
    Modified,
    /// No blend feasible: the previous command stays (λ = 0).
    KeptPrevious,
    /// Nothing is feasible from this state, not even the previous command (its ZMP outside the
    /// region, its single support outside [t_min, t_max], or its swing faster than the legs):
    /// the step the swing foot is nearest among those too fast only for the legs, else the
    /// previous command's plan, is applied anyway (`Walker::fallback`). Most of these are swings
    /// too fast (docs/stress.md "Script-like drives"). Serialized under its earlier name.
    #[serde(rename = "previous_outside_region")]
    NothingFeasible,
    /// The manipulation has no solution at all; the ZMP stays at the foot origin for T_ss.
    NoSolution,
    /// Step adjustment on and no command fits: the ZMP is held, inside the region, where it takes
    /// the CP closest to the command's periodic one at the landing, and the landing follows the
    /// CP (a capture-point plan; src/walking/step_adjustment.rs).
    Recovering,
}

/// One manipulation (method.md §3.4) and the feasibility decision behind it (method.md §3.6).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Manipulation {
    pub t_s: f64,
    pub step: u32,
    pub swing: Side,
    pub reason: ManipulationReason,
    /// Remaining single-support time of the plan in force before, s.
    pub remaining_before_s: f64,
    /// The plan in force after (the previous one if the command was kept).
    pub plan: ZmpPlan,
    /// How far along f_pre → f_d the applied placement is (1 = as commanded); when the walker
    /// took a shorter step ([`super::feasibility::shorter_step`]), along stepping in place → f_d,
    /// and when it blended the period too ([`super::feasibility::blend_timing`]), along the whole
    /// command's line.
    pub lambda: f64,
    pub outcome: Outcome,
    pub commanded: Placement,
    pub applied: Placement,
    /// Why the desired command was infeasible (none when it was applied as commanded). Absent
    /// in recordings made before it was logged, which read as none.
    #[serde(default)]
    pub infeasible: Option<Infeasible>,
}

impl Manipulation {
    /// Whether the desired command was applied unmodified.
    #[must_use]
    pub fn feasible(&self) -> bool {
        self.outcome == Outcome::AsCommanded
    }
}

/// A step adjustment ([`super::step_adjustment`]): the landing moved (and the single support
/// perhaps shortened) because the sole could not hold the CP. World frame, m and s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StepAdjustment {
    pub t_s: f64,
    pub step: u32,
    pub swing: Side,
    /// Measured minus nominal CP when it was decided (world axes), m.
    pub cp_error: [f64; 2],
    /// The landing before and after.
    pub before: Pose2,
    pub after: Pose2,
    /// Where the landing would have gone with nothing limiting it.
    pub wanted: [f64; 2],
    /// Single-support time left before and after, s.
    pub remaining_before_s: f64,
    pub remaining_after_s: f64,
    /// What kept the landing short of `wanted` (none: it lands where it was wanted).
    pub limit: Option<AdjustLimit>,
}

impl std::fmt::Display for StepAdjustment {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (dx, dy) = (self.after.x - self.before.x, self.after.y - self.before.y);
        write!(
            f,
            "step {} adjusted ({} swing): landing moved {:+.1} cm x, {:+.1} cm y (CP {:.1} cm off)",
            self.step,
            self.swing,
            Cm(dx),
            Cm(dy),
            Cm(self.cp_error[0].hypot(self.cp_error[1]))
        )?;
        if (self.remaining_after_s - self.remaining_before_s).abs() > 1e-9 {
            write!(
                f,
                "; single support left {:.2} → {:.2} s",
                self.remaining_before_s, self.remaining_after_s
            )?;
        }
        if let Some(limit) = self.limit {
            let short = (self.wanted[0] - self.after.x).hypot(self.wanted[1] - self.after.y);
            let why = match limit {
                AdjustLimit::Reach => "the reach box",
                AdjustLimit::FootSpeed => "the swing foot's speed",
                AdjustLimit::Ik => "the IK (refused: next best foothold)",
            };
            write!(f, "; {:.1} cm short, limited by {why}", Cm(short))?;
        }
        Ok(())
    }
}

/// An event of the walking method. Serialised with its `type` (snake case) and its fields, SI.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum WalkEvent {
    /// Walking started: the COM shifts onto the first support foot.
    Started {
        t_s: f64,
        first_swing: Side,
    },
    Manipulation(Manipulation),
    /// The landing moved to catch the CP (step adjustment).
    StepAdjusted(StepAdjustment),
    /// A foot landed (world pose of the foot frame).
    Landing {
        t_s: f64,
        step: u32,
        foot: Side,
        pose: Pose2,
    },
    /// The final double support towards standing began.
    Stopping {
        t_s: f64,
    },
    /// The robot stands still again.
    Stopped {
        t_s: f64,
    },
    /// A stop was requested but the COM cannot be brought to rest in this double support: one more
    /// step in place.
    StopDeferred {
        t_s: f64,
    },
    /// Walking could not start from standing (no start double support fits the feet).
    StartImpossible {
        t_s: f64,
    },
    /// A desired command with a non-finite number or a non-positive duration was ignored.
    CommandRejected {
        t_s: f64,
    },
    /// A measurement with a non-finite number was not used (logged when it begins).
    MeasurementRejected {
        t_s: f64,
    },
    /// The desired ZMP left the support polygon and was clipped (logged when clipping begins).
    ZmpClipped {
        t_s: f64,
        by_m: f64,
    },
    /// The ZMP correction reached its bound (logged when it begins).
    CorrectionBounded {
        t_s: f64,
    },
    /// A leg target was clamped by the IK (logged when it begins): beyond the leg's reach, or a
    /// joint (chain index 0 = hip yaw … 5 = ankle roll) at its limit.
    IkClamped {
        t_s: f64,
        side: Side,
        out_of_reach: bool,
        joint: Option<u8>,
    },
}

impl WalkEvent {
    /// When it happened, s.
    #[must_use]
    pub fn t_s(&self) -> f64 {
        match *self {
            WalkEvent::Manipulation(m) => m.t_s,
            WalkEvent::StepAdjusted(a) => a.t_s,
            WalkEvent::Started { t_s, .. }
            | WalkEvent::Landing { t_s, .. }
            | WalkEvent::Stopping { t_s }
            | WalkEvent::Stopped { t_s }
            | WalkEvent::StopDeferred { t_s }
            | WalkEvent::StartImpossible { t_s }
            | WalkEvent::CommandRejected { t_s }
            | WalkEvent::MeasurementRejected { t_s }
            | WalkEvent::ZmpClipped { t_s, .. }
            | WalkEvent::CorrectionBounded { t_s }
            | WalkEvent::IkClamped { t_s, .. } => t_s,
        }
    }
}

impl WalkEvent {
    /// Whether a person should see it as a warning: something was modified, clipped, clamped,
    /// rejected or deferred.
    #[must_use]
    pub fn is_warning(&self) -> bool {
        match self {
            WalkEvent::Manipulation(m) => !m.feasible(),
            WalkEvent::StepAdjusted(_)
            | WalkEvent::StartImpossible { .. }
            | WalkEvent::CommandRejected { .. }
            | WalkEvent::MeasurementRejected { .. }
            | WalkEvent::ZmpClipped { .. }
            | WalkEvent::CorrectionBounded { .. }
            | WalkEvent::IkClamped { .. }
            | WalkEvent::StopDeferred { .. } => true,
            WalkEvent::Started { .. }
            | WalkEvent::Landing { .. }
            | WalkEvent::Stopping { .. }
            | WalkEvent::Stopped { .. } => false,
        }
    }
}

/// Most events one tick can produce.
pub const MAX_EVENTS_PER_TICK: usize = 16;

/// The events of one tick (fixed capacity: no allocation; overflow is counted, not lost silently).
#[derive(Debug, Clone, Default)]
pub struct Events {
    items: ArrayVec<WalkEvent, MAX_EVENTS_PER_TICK>,
    dropped: u32,
}

impl Events {
    /// Adds an event (counted as dropped if the tick is full).
    pub fn push(&mut self, e: WalkEvent) {
        if self.items.try_push(e).is_err() {
            self.dropped += 1;
        }
    }

    /// Empties the buffer.
    pub fn clear(&mut self) {
        self.items.clear();
        self.dropped = 0;
    }

    /// The events, in order.
    pub fn iter(&self) -> impl Iterator<Item = &WalkEvent> {
        self.items.iter()
    }

    /// The events, in order.
    #[must_use]
    pub fn as_slice(&self) -> &[WalkEvent] {
        &self.items
    }

    /// How many did not fit.
    #[must_use]
    pub fn dropped(&self) -> u32 {
        self.dropped
    }
}

impl std::fmt::Display for WalkEvent {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            WalkEvent::Started { first_swing, .. } => {
                write!(f, "walking starts: {first_swing} leg swings first")
            }
            WalkEvent::Manipulation(m) => write!(f, "{m}"),
            WalkEvent::StepAdjusted(a) => write!(f, "{a}"),
            WalkEvent::Landing {
                step, foot, pose, ..
            } => write!(
                f,
                "step {step}: {foot} foot lands at ({:.1}, {:.1}) cm, yaw {:.1}°",
                Cm(pose.x),
                Cm(pose.y),
                Deg(pose.yaw)
            ),
            WalkEvent::Stopping { .. } => write!(f, "stopping: COM back between the feet"),
            WalkEvent::Stopped { .. } => write!(f, "standing"),
            WalkEvent::StopDeferred { .. } => {
                write!(f, "stop deferred: one more step in place to slow the COM")
            }
            WalkEvent::StartImpossible { .. } => {
                write!(f, "cannot start: no start double support fits the feet")
            }
            WalkEvent::CommandRejected { .. } => {
                write!(
                    f,
                    "command rejected: non-finite value or non-positive duration"
                )
            }
            WalkEvent::MeasurementRejected { .. } => {
                write!(f, "measurement rejected: non-finite CP or ZMP")
            }
            WalkEvent::ZmpClipped { by_m, .. } => write!(
                f,
                "desired ZMP clipped to the support polygon (by {:.2} cm)",
                Cm(*by_m)
            ),
            WalkEvent::CorrectionBounded { .. } => write!(f, "ZMP correction at its bound"),
            WalkEvent::IkClamped {
                side,
                out_of_reach,
                joint,
                ..
            } => {
                const CHAIN: [&str; 6] = [
                    "hip yaw",
                    "hip roll",
                    "hip pitch",
                    "knee",
                    "ankle pitch",
                    "ankle roll",
                ];
                if *out_of_reach {
                    write!(f, "{side} foot target out of reach: clamped")
                } else {
                    let name = joint
                        .and_then(|j| CHAIN.get(j as usize))
                        .unwrap_or(&"joint");
                    write!(f, "{side} {name} at its limit: foot target clamped")
                }
            }
        }
    }
}

impl std::fmt::Display for Manipulation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "step {} ({} swing, {}): P {:.2} cm, Q {:.2} cm, T {:.3} s, Tsw {:.3} s",
            self.step,
            self.swing,
            self.reason.name(),
            Cm(self.plan.p),
            Cm(self.plan.q),
            self.plan.duration_s,
            self.plan.switch_s
        )?;
        if self.outcome == Outcome::AsCommanded {
            Ok(())
        } else {
            write!(f, "; {}", self.decision())
        }
    }
}

impl Manipulation {
    /// What Algorithm 1 decided, in words, without the step and the plan's numbers (e.g.
    /// "infeasible (swing speed): previous command kept"); empty when applied as commanded.
    #[must_use]
    pub fn decision(&self) -> DecisionText<'_> {
        DecisionText(self)
    }
}

/// [`Manipulation::decision`]'s text.
pub struct DecisionText<'a>(&'a Manipulation);

impl std::fmt::Display for DecisionText<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let m = self.0;
        match m.outcome {
            Outcome::AsCommanded => Ok(()),
            Outcome::Modified => {
                write!(f, "infeasible (λ = {:.3}{}):", m.lambda, Why(m.infeasible))?;
                write_changes(f, &m.commanded, &m.applied)
            }
            Outcome::KeptPrevious => match m.infeasible {
                Some(why) => write!(f, "infeasible ({}): previous command kept", why.name()),
                None => write!(f, "infeasible: previous command kept"),
            },
            Outcome::NothingFeasible => {
                write!(f, "infeasible: nothing feasible, applied anyway")?;
                if m.commanded == m.applied {
                    Ok(())
                } else {
                    write!(f, ":")?;
                    write_changes(f, &m.commanded, &m.applied)
                }
            }
            Outcome::NoSolution => write!(f, "no solution: ZMP held at the foot origin"),
            Outcome::Recovering => write!(
                f,
                "infeasible: ZMP held in the region towards the CP, the landing follows it"
            ),
        }
    }
}

/// ", swing speed" after λ when the reason is known.
struct Why(Option<Infeasible>);

impl std::fmt::Display for Why {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.0 {
            Some(why) => write!(f, ", {}", why.name()),
            None => Ok(()),
        }
    }
}

/// Writes " F 6.0 → 3.1 cm, S_r 10.4 → 9.6 cm" for the fields that differ.
fn write_changes(
    f: &mut std::fmt::Formatter<'_>,
    commanded: &Placement,
    applied: &Placement,
) -> std::fmt::Result {
    let (c, a) = (commanded.to_array(), applied.to_array());
    let mut first = true;
    for i in 0..6 {
        if (c[i] - a[i]).abs() < 1e-12 {
            continue;
        }
        let sep = if first { " " } else { ", " };
        first = false;
        if i >= 4 {
            write!(
                f,
                "{sep}{} {:.1} → {:.1}°",
                Placement::NAMES[i],
                Deg(c[i]),
                Deg(a[i])
            )?;
        } else {
            write!(
                f,
                "{sep}{} {:.1} → {:.1} cm",
                Placement::NAMES[i],
                Cm(c[i]),
                Cm(a[i])
            )?;
        }
    }
    Ok(())
}
