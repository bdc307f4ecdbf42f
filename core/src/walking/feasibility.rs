//! Allowable ZMP region, feasibility (method.md §3.5) and the infeasible-command search (method.md §3.6,
//! the paper's Algorithm 1).

use std::fmt;
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use super::command::{Command, Placement};
use super::desired_state::DesiredStates;
use super::geometry::Pose2;
use super::lipm::{Lipm, PlanarState};
use super::manipulation::{StepFunction, ZmpPlan, manipulate};
use super::swing::{SwingShape, nominal_height, rest_to_rest_share};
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

    /// The region with each border moved `margin_m` towards the foot origin, but not past it.
    #[must_use]
    pub fn shrunk(&self, margin_m: f64) -> ZmpRegion {
        ZmpRegion {
            p_min: (self.p_min + margin_m).min(0.0),
            p_max: (self.p_max - margin_m).max(0.0),
            q_min: (self.q_min + margin_m).min(0.0),
            q_max: (self.q_max - margin_m).max(0.0),
        }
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

/// What the walker does at the start of a single support when nothing on Algorithm 1's line is
/// feasible and the previous command is not feasible either.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Fallback {
    /// A shorter step at the desired timing ([`shorter_step`]), then the previous command's.
    #[default]
    ShorterStep,
    /// The previous command's plan (its capture plan with step adjustment on, else as it comes,
    /// outside the region): the paper keeps c_pre.
    Previous,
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
    /// What the walker falls back on when nothing is feasible at the start of a single support.
    pub fallback: Fallback,
    /// At the start of a single support where Algorithm 1 kept the previous command, blend the
    /// timing towards the desired one too ([`blend_timing`]).
    pub blend_timing: bool,
    /// How much longer than the command's own single support a plan may make the whole single
    /// support (time spent plus T), s. 0: no bound but `t_max` (the paper).
    pub max_stretch_s: f64,
    /// Largest mean horizontal speed a plan may ask of the swing foot, m/s ([`swing_in_time`];
    /// method.md §3.5, "the swing foot must be able to get there"). 0: no bound (the paper).
    pub max_swing_speed_mps: f64,
    /// Largest horizontal acceleration a plan may ask of the swing foot, m/s²: the peak of the
    /// rest-to-rest quintic over the distance, 10/√3 · d/T² ([`swing_in_time`]). 0: no bound.
    pub max_swing_acceleration_mps2: f64,
    /// The robot's allowable region (config `[region]`, whatever region the walk plans in).
    pub robot_region: ZmpRegion,
    /// How far inside `robot_region` a plan's ZMP values must stay per second of the single
    /// support they are held for, m/s ([`holds_with_margin`]). 0: no margin (the paper).
    pub hold_margin_mps: f64,
}

impl Limits {
    /// How far the swing foot may travel in `t_s`, m: `max_swing_speed`·T and the distance of a
    /// quintic that peaks at `max_swing_acceleration`, √3/10 · a·T², the smaller (infinite
    /// with neither).
    #[must_use]
    pub fn swing_reach_m(&self, t_s: f64) -> f64 {
        let by_speed = if self.max_swing_speed_mps > 0.0 {
            self.max_swing_speed_mps * t_s
        } else {
            f64::INFINITY
        };
        let by_acceleration = if self.max_swing_acceleration_mps2 > 0.0 {
            QUINTIC_DISTANCE_PER_PEAK_ACCELERATION * self.max_swing_acceleration_mps2 * t_s * t_s
        } else {
            f64::INFINITY
        };
        by_speed.min(by_acceleration)
    }

    /// The longest remaining time a manipulation at `elapsed_s` into the step may produce, s.
    #[must_use]
    pub fn t_max_remaining(&self, elapsed_s: f64) -> f64 {
        match self.t_max_of {
            TimeBound::Step => self.t_max_s - elapsed_s + T_MAX_TOLERANCE_S,
            TimeBound::Remaining => self.t_max_s + T_MAX_TOLERANCE_S,
        }
    }
}

/// Whether the legs reach the feet: `reaches(swing, foot, z, com)` with the support foot at the
/// origin, the swing foot at `foot`, `z` above the ground, and the nominal COM at `com`
/// (horizontal), all in the support foot's frame (m, rad); and the swing foot's height profile
/// `shape`. The walker's reach check ([`check`], not the paper's); `leg_reach::walker_reach`
/// builds it from the legs' IK. Shared, so that a walker stays cheap to clone.
#[derive(Clone)]
pub struct LegReach {
    shape: SwingShape,
    reaches: Arc<ReachFn>,
}

/// [`LegReach`]'s predicate.
type ReachFn = dyn Fn(Side, Pose2, f64, [f64; 2]) -> bool + Send + Sync;

impl LegReach {
    /// A reach check from `reaches(swing, foot, z, com)`, for swings of height profile `shape`.
    pub fn new(
        shape: SwingShape,
        reaches: impl Fn(Side, Pose2, f64, [f64; 2]) -> bool + Send + Sync + 'static,
    ) -> Self {
        Self {
            shape,
            reaches: Arc::new(reaches),
        }
    }

    /// Whether the legs reach `swing`'s foot at `foot`, `z` up, with the COM at `com` (support
    /// foot frame).
    #[must_use]
    pub fn reaches(&self, swing: Side, foot: Pose2, z: f64, com: [f64; 2]) -> bool {
        (self.reaches)(swing, foot, z, com)
    }
}

impl fmt::Debug for LegReach {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("LegReach")
    }
}

/// Where a manipulation starts: the nominal state now, which leg swings, and how long it has.
#[derive(Debug, Clone, Copy)]
pub struct Situation<'a> {
    /// Current nominal state, in the support foot's frame.
    pub state: PlanarState,
    pub swing: Side,
    /// Single-support time already spent in this step, s.
    pub elapsed_s: f64,
    /// Where the step adjustment moved this step's landing from the command's, support foot
    /// frame, m: the desired end state moves with it (zero unless a push was caught).
    pub landing_offset: [f64; 2],
    /// Where the swing foot is now (horizontal), support foot frame, m: at the start of a single
    /// support, where it lifts off.
    pub swing_from: [f64; 2],
    /// The legs' reach, checked on every landing a plan is made for (`feasibility.check_reach`);
    /// `None`: no check (the paper).
    pub reach: Option<&'a LegReach>,
}

impl Situation<'_> {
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
    plan_towards(lipm, situation, command, &DesiredStates::of(lipm, command)?)
}

/// [`plan_for`] with `command`'s desired states already at hand.
fn plan_towards(
    lipm: &Lipm,
    situation: &Situation,
    command: &Command,
    desired: &DesiredStates,
) -> Option<ZmpPlan> {
    let remaining = command.timing.ss(situation.swing) - situation.elapsed_s;
    // The state the periodic gait has at the end of this single support, relative to the foot
    // where it lands: shifted with an adjusted landing.
    let mut end = desired.end_of_swing(situation.swing);
    end.x.x += situation.landing_offset[0];
    end.y.x += situation.landing_offset[1];
    manipulate(lipm, situation.state, end, remaining)
}

/// Why a command is infeasible (method.md §3.5): the first check its plan fails.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Infeasible {
    /// The manipulation has no solution from this state.
    NoSolution,
    /// T below `t_min`.
    TooShort,
    /// T above `t_max`, or the single support longer than the command's by more than
    /// `max_stretch`.
    TooLong,
    /// The swing foot would have to move faster than `max_swing_speed` or accelerate harder
    /// than `max_swing_acceleration`.
    SwingSpeed,
    /// A ZMP value the plan asks for lies outside the region, or less than the holding margin
    /// inside the robot's ([`holds_with_margin`]).
    Region,
    /// The legs' IK does not reach the end of the swing or the next swing's lift-off
    /// ([`Situation::reach`]).
    Reach,
}

impl Infeasible {
    /// A few words for the event log and the status panel.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::NoSolution => "no solution",
            Self::TooShort => "T < t_min",
            Self::TooLong => "T > t_max",
            Self::SwingSpeed => "swing speed",
            Self::Region => "ZMP region",
            Self::Reach => "out of reach",
        }
    }
}

/// The plan for `command` if it is feasible (method.md §3.5): parameters exist, T lies in
/// `[t_min, t_max]`, the ZMP values that `limits.rule` counts (P, Q and −Q; or P and Q) lie in
/// the region, the legs reach the landing ([`Situation::reach`]), and the swing foot can get to
/// it in T ([`swing_in_time`]); else the first check it fails, in that order (the paper's checks
/// first; the reach before the speed, so that a plan failing only the speed is one the legs can
/// land, [`nearest_landing`]).
pub fn check(
    lipm: &Lipm,
    limits: &Limits,
    situation: &Situation,
    command: &Command,
) -> Result<ZmpPlan, Infeasible> {
    let desired = DesiredStates::of(lipm, command).ok_or(Infeasible::NoSolution)?;
    let plan = plan_towards(lipm, situation, command, &desired).ok_or(Infeasible::NoSolution)?;
    if plan.duration_s < limits.t_min_s {
        Err(Infeasible::TooShort)
    } else if plan.duration_s > limits.t_max_remaining(situation.elapsed_s)
        || (limits.max_stretch_s > 0.0
            && situation.elapsed_s + plan.duration_s
                > command.timing.ss(situation.swing) + limits.max_stretch_s + T_MAX_TOLERANCE_S)
    {
        Err(Infeasible::TooLong)
    } else if !limits
        .region
        .contains_plan(situation.support(), &plan, limits.rule)
        || !holds_with_margin(limits, situation, &plan)
    {
        Err(Infeasible::Region)
    } else if !landing_in_reach(lipm, situation, command, &desired, &plan) {
        Err(Infeasible::Reach)
    } else if !swing_in_time(limits, situation, command, &plan) {
        Err(Infeasible::SwingSpeed)
    } else {
        Ok(plan)
    }
}

/// Whether the plan's ZMP values, as `limits.rule` counts them, stay `hold_margin`·T inside the
/// robot's region, T the single support left (not the paper's: a region check of its own).
///
/// A plan holds the ZMP at P, Q for the rest of the single support, and the CP feedback can only
/// correct a CP error by moving the ZMP between there and the region's border. A CP error grows
/// as e^{t/Tc} (method.md §3.3) while nothing corrects it, and what the model does not see (the
/// legs' sag, the swing leg's momentum, the sole rolling) adds to it for as long as the step
/// lasts: a plan near the border for a long single support leaves the feedback no room. Seen under
/// random driving: a mid-step slow-down from 0.4 to 0.82 s stepping in place planned Q −0.86 cm
/// for 0.6 s and the support foot rolled onto its inner edge (docs/stress.md "Holding margin").
#[must_use]
pub fn holds_with_margin(limits: &Limits, situation: &Situation, plan: &ZmpPlan) -> bool {
    limits.hold_margin_mps <= 0.0
        || limits
            .robot_region
            .shrunk(limits.hold_margin_mps * plan.duration_s)
            .contains_plan(situation.support(), plan, limits.rule)
}

/// The plan for `command` if it is feasible ([`check`]).
#[must_use]
pub fn feasible_plan(
    lipm: &Lipm,
    limits: &Limits,
    situation: &Situation,
    command: &Command,
) -> Option<ZmpPlan> {
    check(lipm, limits, situation, command).ok()
}

/// Whether the swing foot can travel `command`'s step in time ([`Limits::swing_reach_m`]: the
/// mean speed, and the peak acceleration of the quintic; its speed peaks at 1.875 times the
/// mean; always with neither bound), in two ways:
/// - from where it is to the command's landing (moved by the step adjustment's offset) in `plan`'s
///   remaining time;
/// - in the command's own periodic gait: from where the support foot's step left it to where this
///   one lands, in the command's single support. Without this a greedy step after a short one
///   (more room) and a short one after a long one alternate: a limp of 6 and 1.5 cm steps where
///   3.75 cm steps fit. Both legs, each in its own single support: with a shorter single support
///   on the other leg, a step this leg swings in time could not be swung by the other one next
///   (script-like drive 68: 6.2 cm backward steps taken at a 0.25 s single support, then nothing
///   feasible at the other leg's 0.15 s, and a fall; docs/stress.md "Out of reach").
///
/// A plan that asks a leg to move faster than its servos can leaves the foot behind its
/// trajectory: on the realistic simulator 6 cm backward steps in 0.15 s single supports (a 12 cm
/// swing) were 1.7 cm short at the landing and still 0.9 cm up 50 ms later, and the robot fell
/// back over the support heel (docs/stress.md "Swing speed").
#[must_use]
pub fn swing_in_time(
    limits: &Limits,
    situation: &Situation,
    command: &Command,
    plan: &ZmpPlan,
) -> bool {
    swing_travel_m(situation, command) <= limits.swing_reach_m(plan.duration_s) + SWING_TOLERANCE_M
        && Side::BOTH.iter().all(|&leg| {
            periodic_swing_m(command, leg)
                <= limits.swing_reach_m(command.timing.ss(leg)) + SWING_TOLERANCE_M
        })
}

/// How far `leg`'s foot travels in a step of `command`'s periodic gait, m: from its lift-off to
/// its landing, both in the support foot's frame (the support foot landed at
/// `landing(support)` from where the swing foot lifts off).
fn periodic_swing_m(command: &Command, leg: Side) -> f64 {
    let landing = command.placement.landing(leg);
    let lift_off = command.placement.landing(leg.other()).inverse();
    (landing.x - lift_off.x).hypot(landing.y - lift_off.y)
}

/// Whether the legs reach the feet around `command`'s landing (moved by the step adjustment's
/// offset); always without a reach check. Two ends of a step, where the feet are farthest from
/// the COM:
/// - this swing's end, at [`LANDING_SAMPLES`] of the rest of the single support: the foot on the
///   rest-to-rest quintic from where it is ([`swing_in_time`]'s model) at its nominal height
///   ([`nominal_height`]), facing the landing's yaw, the COM where `plan` has it;
/// - the next swing's start, at [`LIFT_OFF_SAMPLES`] of the other leg's single support: the
///   support foot rising where it stands, the COM from the periodic gait's state at that single
///   support's start on the ZMP at the landed foot's origin.
fn landing_in_reach(
    lipm: &Lipm,
    situation: &Situation,
    command: &Command,
    desired: &DesiredStates,
    plan: &ZmpPlan,
) -> bool {
    let Some(reach) = situation.reach else {
        return true;
    };
    let swing = situation.swing;
    let commanded = command.placement.landing(swing);
    let landing = Pose2::new(
        commanded.x + situation.landing_offset[0],
        commanded.y + situation.landing_offset[1],
        commanded.yaw,
    );
    let from = situation.swing_from;
    let single_support_s = situation.elapsed_s + plan.duration_s;
    let lands = LANDING_SAMPLES.iter().all(|&tau| {
        let s = rest_to_rest_share(tau);
        let com = plan.propagate(lipm, situation.state, tau * plan.duration_s);
        let foot = Pose2::new(
            from[0] + s * (landing.x - from[0]),
            from[1] + s * (landing.y - from[1]),
            landing.yaw,
        );
        let z = nominal_height(
            &reach.shape,
            single_support_s,
            situation.elapsed_s + tau * plan.duration_s,
        );
        let com = [com.x.x, com.y.x];
        reach.reaches(swing, within_tolerance(foot, com), z, com)
    });
    lands && {
        // The next single support, in the frame of the foot that lands now.
        let next = swing.other();
        let next_s = command.timing.ss(next);
        let start = desired.start_of_swing(lipm, command, next);
        let foot = landing.inverse();
        LIFT_OFF_SAMPLES.iter().all(|&tau| {
            let com = lipm.propagate_planar(start, [0.0; 2], tau * next_s);
            let z = nominal_height(&reach.shape, next_s, tau * next_s);
            let com = [com.x.x, com.y.x];
            reach.reaches(next, within_tolerance(foot, com), z, com)
        })
    }
}

/// `foot` moved [`REACH_TOLERANCE_M`] towards `com` (horizontally, same frame): what the reach
/// check asks the legs for.
fn within_tolerance(foot: Pose2, com: [f64; 2]) -> Pose2 {
    let d = [foot.x - com[0], foot.y - com[1]];
    let n = d[0].hypot(d[1]);
    let k = if n > REACH_TOLERANCE_M {
        1.0 - REACH_TOLERANCE_M / n
    } else {
        0.0
    };
    Pose2::new(com[0] + k * d[0], com[1] + k * d[1], foot.yaw)
}

/// How far beyond the legs' reach a foot may be, m: the IK clamps a target that much without a
/// landing error anyone sees (scenario 2's 9 cm backward steps, 4.6 mm beyond the hip pitch's
/// limit at the touchdown on the nominal trajectory, land within 3 mm on the realistic
/// simulator, which puts the COM elsewhere), and the model's legs are not known better.
const REACH_TOLERANCE_M: f64 = 0.005;

/// Where in the rest of the single support the landing is checked (fractions of it): the end of
/// the swing, the foot near its landing and the COM still on its way there. On 9 cm backward
/// steps 10.4 cm apart turning 20° the IK clamped the swing foot 75 ms before a 0.96 s touchdown
/// that was itself in reach (docs/stress.md "Out of reach").
const LANDING_SAMPLES: [f64; 3] = [0.8, 0.9, 1.0];

/// Where in the next single support its lift-off is checked (fractions of it): with the feet
/// 9 cm apart fore and aft at 1 s single supports, the foot behind was out of reach 75 ms after
/// it lifted off, the COM over the other one.
const LIFT_OFF_SAMPLES: [f64; 3] = [0.0, 0.1, 0.2];

/// How far the swing foot is from `command`'s landing (moved by the step adjustment's offset),
/// m: what it has to travel in the rest of the single support.
fn swing_travel_m(situation: &Situation, command: &Command) -> f64 {
    let landing = command.placement.landing(situation.swing);
    (landing.x + situation.landing_offset[0] - situation.swing_from[0])
        .hypot(landing.y + situation.landing_offset[1] - situation.swing_from[1])
}

/// A rest-to-rest quintic over distance d in time T peaks at 10/√3 · d/T² (at τ = T/2 ∓ T/(2√3)):
/// d = √3/10 · a·T².
const QUINTIC_DISTANCE_PER_PEAK_ACCELERATION: f64 = 0.173_205_080_756_887_73;

/// Slack on the swing foot's distance (rounding: a plan exactly at the speed bound passes), m.
const SWING_TOLERANCE_M: f64 = 1e-9;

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
        /// Why the desired command was not.
        why: Infeasible,
    },
    /// No blend was feasible: the previous command stays.
    KeepPrevious {
        /// Why the desired command was not feasible.
        why: Infeasible,
    },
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
    let why = match check(lipm, limits, situation, desired) {
        Ok(plan) => return Decision::AsCommanded { plan },
        Err(why) => why,
    };
    let best = bisect(lipm, limits, situation, |l| {
        desired.with_placement(Placement::lerp(&previous.placement, &desired.placement, l))
    });
    match best {
        Some((command, plan, lambda)) => Decision::Modified {
            command,
            plan,
            lambda,
            why,
        },
        None => Decision::KeepPrevious { why },
    }
}

/// Algorithm 1's bisection (method.md §3.6) along `blend(λ)`: N times λ_m = (λ0 + λ1)/2, feasible →
/// λ0 = λ_m and remember it, else λ1 = λ_m; the last feasible λ_m with its command and plan.
fn bisect(
    lipm: &Lipm,
    limits: &Limits,
    situation: &Situation,
    blend: impl Fn(f64) -> Command,
) -> Option<(Command, ZmpPlan, f64)> {
    let (mut lo, mut hi) = (0.0_f64, 1.0_f64);
    let mut best = None;
    for _ in 0..limits.bisection_iterations {
        let mid = 0.5 * (lo + hi);
        let candidate = blend(mid);
        match feasible_plan(lipm, limits, situation, &candidate) {
            Some(plan) => {
                lo = mid;
                best = Some((candidate, plan, mid));
            }
            None => hi = mid,
        }
    }
    best
}

/// With no feasible placement at the desired timing (Algorithm 1 kept the previous command), the
/// walker's blend of the timing too, not the paper's (Algorithm 1 takes the timing from c_d): the
/// largest feasible λ on the line from the whole previous command to the whole desired one. A
/// period the gait cannot change to in one step then moves towards the asked one step by step.
#[must_use]
pub fn blend_timing(
    lipm: &Lipm,
    limits: &Limits,
    situation: &Situation,
    previous: &Command,
    desired: &Command,
) -> Option<(Command, ZmpPlan, f64)> {
    bisect(lipm, limits, situation, |l| {
        Command::lerp(previous, desired, l)
    })
}

/// Of `candidates`, those whose plan fails nothing but the swing's speed bound ([`check`]'s last
/// check), the one whose landing is nearest the swing foot now, with its plan: the last resort
/// of the walker's fallback when nothing is feasible (the least the legs are asked for). `None`
/// when every candidate fails another check.
#[must_use]
pub fn nearest_landing(
    lipm: &Lipm,
    limits: &Limits,
    situation: &Situation,
    candidates: &[Command],
) -> Option<(Command, ZmpPlan)> {
    let mut best: Option<(f64, Command, ZmpPlan)> = None;
    for c in candidates {
        if check(lipm, limits, situation, c) != Err(Infeasible::SwingSpeed) {
            continue;
        }
        let Some(plan) = plan_for(lipm, situation, c) else {
            continue;
        };
        let d = swing_travel_m(situation, c);
        if best.as_ref().is_none_or(|b| d < b.0) {
            best = Some((d, *c, plan));
        }
    }
    best.map(|(_, c, plan)| (c, plan))
}

/// A shorter step, for the start of a single support where Algorithm 1 found nothing on its line
/// and the previous command is not feasible either (the walker's fallback, not the paper's): the
/// largest feasible blend on the line from stepping in place (`in_place`: the desired timing, no
/// forward step or turn, the stance width) to `desired`, by the same bisection; else stepping in
/// place itself (λ = 0). `None` when stepping in place is not feasible either. A swing that the
/// last step left farther from its landing than the gait's own, or a change of timing the
/// previous placement cannot be swung in, then takes the step the foot can make.
#[must_use]
pub fn shorter_step(
    lipm: &Lipm,
    limits: &Limits,
    situation: &Situation,
    in_place: &Command,
    desired: &Command,
) -> Option<(Command, ZmpPlan, f64)> {
    match decide(lipm, limits, situation, in_place, desired) {
        Decision::AsCommanded { plan } => Some((*desired, plan, 1.0)),
        Decision::Modified {
            command,
            plan,
            lambda,
            ..
        } => Some((command, plan, lambda)),
        Decision::KeepPrevious { .. } => {
            feasible_plan(lipm, limits, situation, in_place).map(|plan| (*in_place, plan, 0.0))
        }
    }
}
