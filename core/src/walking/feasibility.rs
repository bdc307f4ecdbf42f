//! Allowable ZMP region, feasibility (method.md §3.5) and the infeasible-command search (method.md §3.6,
//! the paper's Algorithm 1).

use serde::{Deserialize, Serialize};

use super::command::{Command, Placement};
use super::desired_state::DesiredStates;
use super::lipm::{Lipm, PlanarState};
use super::manipulation::{StepFunction, ZmpPlan, manipulate};
use crate::Side;

/// Slack on the region's borders, m: a plan exactly on a border is inside.
const REGION_TOLERANCE_M: f64 = 1e-12;

/// The allowable ZMP region around a support foot, in that foot's frame (method.md §3.5). Sagittal
/// `[p_min, p_max]` along the foot; lateral `[q_min, q_max]` measured *outward* (mirrored for the
/// right foot). All m.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ZmpRegion {
    pub p_min: f64,
    pub p_max: f64,
    pub q_min: f64,
    pub q_max: f64,
}

impl ZmpRegion {
    /// The paper's region for DARwIn-OP: P ±3.0 cm, Q_max 2.5 cm, Q_min −1.5 cm.
    pub const PAPER: ZmpRegion = ZmpRegion {
        p_min: -0.03,
        p_max: 0.03,
        q_min: -0.015,
        q_max: 0.025,
    };

    /// The paper's reduced test region: P ±0.3 cm, Q_max 0.25 cm, Q_min −0.15 cm.
    pub const REDUCED: ZmpRegion = ZmpRegion {
        p_min: -0.003,
        p_max: 0.003,
        q_min: -0.0015,
        q_max: 0.0025,
    };

    /// Whether the ZMP `(p, q)` (support foot frame, y left) lies in the region of `support`.
    #[must_use]
    pub fn contains(&self, support: Side, p: f64, q: f64) -> bool {
        let outward = q * support.outward();
        p >= self.p_min - REGION_TOLERANCE_M
            && p <= self.p_max + REGION_TOLERANCE_M
            && outward >= self.q_min - REGION_TOLERANCE_M
            && outward <= self.q_max + REGION_TOLERANCE_M
    }

    /// Whether the ZMP values a plan uses lie in the region, as `rule` counts them (method.md §3.5):
    /// [`FeasibilityRule::Safe`] checks every value used (P, Q and −Q, and −P for a sagittal step
    /// function); [`FeasibilityRule::Paper`] only the value each axis uses first (P and Q). The
    /// region is a rectangle, so the axes are checked apart.
    #[must_use]
    pub fn contains_plan(&self, support: Side, plan: &ZmpPlan, rule: FeasibilityRule) -> bool {
        let used = |f: StepFunction| {
            let first = (f.switch_s > 0.0).then_some(f.centre + f.amplitude);
            let second = (f.switch_s < f.duration_s).then_some(f.centre - f.amplitude);
            let values = [first, second].into_iter().flatten();
            values.take(match rule {
                FeasibilityRule::Safe => 2,
                FeasibilityRule::Paper => 1,
            })
        };
        used(plan.sagittal()).all(|p| self.contains(support, p, 0.0))
            && used(plan.lateral()).all(|q| self.contains(support, 0.0, q))
    }

    /// The corners of the region in the frame of `support`, counter-clockwise, m.
    #[must_use]
    pub fn corners(&self, support: Side) -> [[f64; 2]; 4] {
        let s = support.outward();
        let (y0, y1) = (s * self.q_min, s * self.q_max);
        let (lo, hi) = (y0.min(y1), y0.max(y1));
        [
            [self.p_min, lo],
            [self.p_max, lo],
            [self.p_max, hi],
            [self.p_min, hi],
        ]
    }

    /// A readable reason when the region is malformed.
    pub fn validate(&self) -> Result<(), String> {
        let all = [self.p_min, self.p_max, self.q_min, self.q_max];
        if all.iter().any(|v| !v.is_finite()) {
            return Err("all bounds must be finite numbers".into());
        }
        if self.p_min >= self.p_max {
            return Err(format!(
                "p_min ({}) must be below p_max ({})",
                self.p_min, self.p_max
            ));
        }
        if self.q_min >= self.q_max {
            return Err(format!(
                "q_min ({}) must be below q_max ({})",
                self.q_min, self.q_max
            ));
        }
        if self.p_min > 0.0 || self.p_max < 0.0 || self.q_min > 0.0 || self.q_max < 0.0 {
            return Err("the region must contain the foot origin".into());
        }
        Ok(())
    }
}

/// Which ZMP values of a plan the feasibility test holds to the region (method.md §3.5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FeasibilityRule {
    /// Every value the rest of the single support uses: P, Q and −Q (and −P of a sagittal step
    /// function). −Q is a ZMP the robot is really asked for, so it must lie in the region too;
    /// with the paper's asymmetric region this means |Q| ≤ |Q_min| and Q_max never binds.
    #[default]
    Safe,
    /// The paper's test: only the value each axis uses first, P and Q (−Q if the lateral switch
    /// is at the manipulation instant, so that a value that is used is checked).
    Paper,
}

/// Which command c_pre Algorithm 1 blends from (method.md §3.6): where its line f_pre → f_d starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PreviousCommand {
    /// The command in force (the last applied one).
    #[default]
    Applied,
    /// The command the swinging leg's last step was applied with (in place before its first).
    SameLeg,
    /// The command in force before the applied command last changed.
    BeforeChange,
}

/// A plan may exceed t_max by this much (rounding of the closed forms: a command whose single
/// support is t_max itself must stay feasible), s.
const T_MAX_TOLERANCE_S: f64 = 1e-6;

/// What `feasibility.t_max` bounds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TimeBound {
    /// The whole single support: time spent plus time remaining after the manipulation. A
    /// mid-step change cannot make a step last longer than t_max: the longer the robot stands on
    /// one foot, the more a CP error grows (e^{t/Tc}) against a ZMP that can only reach the
    /// sole's edge; under random driving, stretched steps of 1.2–1.5 s were where the support
    /// foot tipped (docs/stress.md).
    #[default]
    Step,
    /// The time remaining after the manipulation (the paper's T bound).
    Remaining,
}

/// What a feasibility check needs besides the command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    pub region: ZmpRegion,
    /// Which ZMP values of a plan must lie in `region`.
    pub rule: FeasibilityRule,
    /// Bounds on the single-support time a manipulation may produce, s: `t_min_s` on the time
    /// remaining, `t_max_s` on what `t_max_of` says.
    pub t_min_s: f64,
    pub t_max_s: f64,
    pub t_max_of: TimeBound,
    /// Bisection iterations N of Algorithm 1.
    pub bisection_iterations: u32,
    /// Which command Algorithm 1 blends from.
    pub previous: PreviousCommand,
}

impl Limits {
    /// The longest remaining time a manipulation at `elapsed_s` into the step may produce, s.
    #[must_use]
    pub fn t_max_remaining(&self, elapsed_s: f64) -> f64 {
        match self.t_max_of {
            TimeBound::Step => self.t_max_s - elapsed_s + T_MAX_TOLERANCE_S,
            TimeBound::Remaining => self.t_max_s + T_MAX_TOLERANCE_S,
        }
    }
}

/// Where a manipulation starts: the nominal state now, which leg swings, and how long it has.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Situation {
    /// Current nominal state, in the support foot's frame.
    pub state: PlanarState,
    pub swing: Side,
    /// Single-support time already spent in this step, s.
    pub elapsed_s: f64,
    /// Where the step adjustment moved this step's landing from the command's, support foot
    /// frame, m: the desired end state moves with it (zero unless a push was caught).
    pub landing_offset: [f64; 2],
}

impl Situation {
    /// The supporting foot.
    #[must_use]
    pub fn support(&self) -> Side {
        self.swing.other()
    }
}

/// The plan for `command` from `situation` ignoring the region and time bounds, or `None` when
/// the manipulation has no solution.
#[must_use]
pub fn plan_for(lipm: &Lipm, situation: &Situation, command: &Command) -> Option<ZmpPlan> {
    let desired = DesiredStates::of(lipm, command)?;
    let remaining = command.timing.ss(situation.swing) - situation.elapsed_s;
    // The state the periodic gait has at the end of this single support, relative to the foot
    // where it lands: shifted with an adjusted landing.
    let mut end = desired.end_of_swing(situation.swing);
    end.x.x += situation.landing_offset[0];
    end.y.x += situation.landing_offset[1];
    manipulate(lipm, situation.state, end, remaining)
}

/// The plan for `command` if it is feasible (method.md §3.5): parameters exist, the ZMP values that
/// `limits.rule` counts (P, Q and −Q; or P and Q) lie in the region, and T lies in
/// `[t_min, t_max]`.
#[must_use]
pub fn feasible_plan(
    lipm: &Lipm,
    limits: &Limits,
    situation: &Situation,
    command: &Command,
) -> Option<ZmpPlan> {
    plan_for(lipm, situation, command).filter(|plan| {
        plan.duration_s >= limits.t_min_s
            && plan.duration_s <= limits.t_max_remaining(situation.elapsed_s)
            && limits
                .region
                .contains_plan(situation.support(), plan, limits.rule)
    })
}

/// The outcome of Algorithm 1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Decision {
    /// The desired command is feasible and applied unmodified (λ = 1).
    AsCommanded { plan: ZmpPlan },
    /// The placement was moved `lambda` of the way from the previous feasible placement towards the
    /// desired one (0 < λ < 1); timing comes from the desired command.
    Modified {
        command: Command,
        plan: ZmpPlan,
        lambda: f64,
    },
    /// No blend was feasible: the previous command stays.
    KeepPrevious,
}

/// Algorithm 1 (method.md §3.6): if `desired` is infeasible, bisect the placement along the line from
/// `previous.placement` (the last feasible one) to `desired.placement`, N times:
/// f_m = (f0 + f1)/2; feasible → f0 = f_m and remember it, else f1 = f_m.
#[must_use]
pub fn decide(
    lipm: &Lipm,
    limits: &Limits,
    situation: &Situation,
    previous: &Command,
    desired: &Command,
) -> Decision {
    if let Some(plan) = feasible_plan(lipm, limits, situation, desired) {
        return Decision::AsCommanded { plan };
    }
    let (mut lo, mut hi) = (0.0_f64, 1.0_f64);
    let mut best = None;
    for _ in 0..limits.bisection_iterations {
        let mid = 0.5 * (lo + hi);
        let candidate = desired.with_placement(Placement::lerp(
            &previous.placement,
            &desired.placement,
            mid,
        ));
        match feasible_plan(lipm, limits, situation, &candidate) {
            Some(plan) => {
                lo = mid;
                best = Some((candidate, plan, mid));
            }
            None => hi = mid,
        }
    }
    match best {
        Some((command, plan, lambda)) => Decision::Modified {
            command,
            plan,
            lambda,
        },
        None => Decision::KeepPrevious,
    }
}
