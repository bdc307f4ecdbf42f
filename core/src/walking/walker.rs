//! The walking pattern generator's phases (method.md §3.7): the nominal COM trajectory, the footsteps,
//! the manipulations and the reference CP, advanced in exact closed form.
//!
//! Standing → Starting (double support: the COM shifts onto the first support foot) →
//! SingleSupport (nominal ZMP from the manipulation, remaining time T) → DoubleSupport (constant
//! COM velocity, ZMP = COM, T_ds) → support exchange → SingleSupport … → Stopping (double support:
//! the COM comes to rest between the feet) → Standing.
//!
//! Start and stop (designed here, the method leaves them open): both are double supports of fixed
//! duration whose ZMP is a step function around the feet's midpoint (the same closed form as the
//! lateral manipulation, [`solve_step_function`]), so the nominal trajectory stays an exact LIPM
//! solution. Starting aims at the state the in-place gait has at the start of the first single
//! support; the first step then manipulates from there and Algorithm 1 shortens a first step that
//! is too ambitious from near rest. A stop request makes the desired placement "in place"; once a
//! foot lands in place beside the other, the stopping double support brings the COM to rest
//! between them (or, if its ZMP would leave the feet, one more step in place is taken).
//!
//! Phase boundaries fall between ticks: [`Walker::advance`] splits a period at every boundary, so
//! each single support ends exactly at its T.

use super::command::{Change, Command, Placement};
use super::desired_state::{DesiredStates, change_frame, double_support};
use super::events::StepAdjustment;
use super::events::{Events, Manipulation, ManipulationReason, Outcome, WalkEvent};
use super::feasibility::{
    Decision, Fallback, LegReach, Limits, PreviousCommand, Situation, blend_timing, decide,
    feasible_plan, nearest_landing, plan_for, shorter_step,
};
use super::geometry::{Pose2, Rect};
use super::lipm::{AxisState, Lipm, PlanarState};
use super::manipulation::{StepFunction, ZmpPlan, solve_step_function};
use super::polygon::ConvexPolygon;
use super::reference_cp::{
    CubicReference, ExponentialReference, ReferenceAnchor, ReferenceMode, ReferenceZmp,
    landing_zmp, modifiable_zmp,
};
use super::step_adjustment::{
    AdjustLimit, HoldWithin, StepAdjustmentConfig, clamp_to_box, excess_error, sole_extent,
    sole_offsets, within_radius,
};
use super::swing::{Kinematic, MIN_PLAN_TIME_S, Quintic, SwingFoot, SwingShape};
use super::swing_momentum::SwingSegment;
use crate::Side;

/// Margin inside the feet's hull that the start and stop ZMP must keep, m.
const DS_MARGIN_M: f64 = 0.005;
/// Times below this are treated as elapsed, s.
const TIME_EPS_S: f64 = 1e-12;
/// How many times a start or catching double support is lengthened (×1.5) before giving up.
const START_ATTEMPTS: u32 = 4;
/// Remaining single-support times the step timing adaptation tries, from T down.
const TIMING_CANDIDATES: usize = 8;
/// A landing time changed by less than this is kept, s.
const MIN_RETIME_S: f64 = 0.005;
/// Bisections towards the current landing when the IK cannot reach an adjusted one.
const IK_BISECTIONS: u32 = 8;

/// Everything the walker needs to know that does not change while walking.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WalkerParams {
    pub lipm: Lipm,
    pub limits: Limits,
    /// Lateral distance between the ankles when standing and stepping in place, m.
    pub stance_width_m: f64,
    /// Duration of the start double support, s.
    pub start_duration_s: f64,
    /// Duration of the stop double support, s.
    pub stop_duration_s: f64,
    /// Which leg swings first after standing.
    pub first_swing: Side,
    pub reference: ReferenceMode,
    /// Where the paper reference restarts at a mid-step manipulation.
    pub reference_anchor: ReferenceAnchor,
    /// How the paper reference's p_m is chosen.
    pub reference_zmp: ReferenceZmp,
    /// A change with less single support left than this waits for the next step's start, s
    /// (`gait.late_change_s`; 0: at once).
    pub late_change_s: f64,
    /// A change with less than this share of its single support left waits too
    /// (`gait.late_change_share`; 0: `late_change_s` alone).
    pub late_change_share: f64,
    /// The left sole's rectangle in its foot frame (the right one is its mirror image), m.
    pub sole: Rect,
    /// Swing foot height at mid-swing and speed at landing.
    pub swing: SwingShape,
    /// Capture-point step adjustment ([`Walker::adjust_step`]).
    pub step_adjustment: StepAdjustmentConfig,
}

impl WalkerParams {
    /// The sole rectangle of `side` in its foot frame.
    #[must_use]
    pub fn sole_of(&self, side: Side) -> Rect {
        match side {
            Side::Left => self.sole,
            Side::Right => Rect {
                x_min: self.sole.x_min,
                x_max: self.sole.x_max,
                y_min: -self.sole.y_max,
                y_max: -self.sole.y_min,
            },
        }
    }
}

/// The kind of phase, for people and plots.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PhaseKind {
    Standing,
    Starting,
    SingleSupport,
    DoubleSupport,
    Stopping,
}

impl PhaseKind {
    /// Lower-case name.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            PhaseKind::Standing => "standing",
            PhaseKind::Starting => "starting",
            PhaseKind::SingleSupport => "single_support",
            PhaseKind::DoubleSupport => "double_support",
            PhaseKind::Stopping => "stopping",
        }
    }
}

/// A double support whose ZMP is a step function per axis (start and stop).
#[derive(Debug, Clone, Copy, PartialEq)]
struct ShiftPlan {
    x: StepFunction,
    y: StepFunction,
    w0: PlanarState,
    reference: CubicReference,
}

impl ShiftPlan {
    fn duration(&self) -> f64 {
        self.x.duration_s
    }

    fn state_at(&self, lipm: &Lipm, t: f64) -> PlanarState {
        PlanarState {
            x: self.x.propagate(lipm, self.w0.x, t),
            y: self.y.propagate(lipm, self.w0.y, t),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    Standing,
    Starting {
        elapsed: f64,
        shift: ShiftPlan,
    },
    Single {
        swing: Side,
        elapsed: f64,
        /// `elapsed` at the last manipulation instant t_m.
        since: f64,
        /// Nominal state at t_m.
        w_m: PlanarState,
        plan: ZmpPlan,
        reference: ExponentialReference,
    },
    Double {
        landed: Side,
        elapsed: f64,
        duration: f64,
        w0: PlanarState,
        reference: CubicReference,
    },
    Stopping {
        elapsed: f64,
        shift: ShiftPlan,
    },
    /// The double support after an adjusted landing (step adjustment): a step-function ZMP
    /// within both feet brings the COM from where it is onto the command's periodic gait of the
    /// new foothold, so that the next single support starts on it.
    Catching {
        landed: Side,
        elapsed: f64,
        shift: ShiftPlan,
    },
}

/// The walking pattern generator.
#[derive(Debug, Clone)]
pub struct Walker {
    params: WalkerParams,
    phase: Phase,
    /// World poses of both feet's last ground placement (the swing foot's lift-off pose in SS).
    feet: [Pose2; 2],
    swing_foot: SwingFoot,
    /// How far the step adjustment moved this step's landing from the command's, support foot
    /// frame, m (zero outside single support and while nothing pushed).
    landing_offset: [f64; 2],
    /// The measured CP the step adjustment saw last, support foot frame, m (the catching double
    /// support starts from it with `step_adjustment.reseed`).
    measured_cp: Option<[f64; 2]>,
    /// The landing the last step-adjustment event reported (world); `Some` while this step's
    /// landing is adjusted.
    reported_landing: Option<Pose2>,
    /// The foot whose frame the nominal state is expressed in.
    frame: Side,
    /// Nominal state while standing (the other phases carry their own), frame `frame`.
    rest: PlanarState,
    /// Last feasible (applied) command, c_pre.
    applied: Command,
    /// The command each leg's last step was applied with, `[left, right]`: Algorithm 1's c_pre
    /// under [`PreviousCommand::SameLeg`].
    stepped: [Command; 2],
    before_change: Command,
    /// The desired command of the previous request (to detect changes).
    desired: Command,
    /// The last valid desired command as requested (before a stop turned it in place).
    valid_desired: Command,
    /// The last rejected command (to report each bad command once).
    rejected: Option<Command>,
    walk_requested: bool,
    time_s: f64,
    step: u32,
    lambda: f64,
    outcome: Outcome,
    /// The legs' reach Algorithm 1 and its fallbacks check every landing against
    /// ([`Walker::check_reach`]); `None`: no check (the paper's Algorithm 1).
    reach: Option<LegReach>,
}

/// A snapshot of the nominal trajectory and the reference, world frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Nominal {
    /// Nominal COM `[x, y]`, m.
    pub com: [f64; 2],
    /// Nominal COM velocity, m/s.
    pub com_velocity: [f64; 2],
    /// Nominal CP, m.
    pub cp: [f64; 2],
    /// Nominal ZMP, m.
    pub zmp: [f64; 2],
    /// Reference CP ξ_ref, m.
    pub reference_cp: [f64; 2],
    /// Its rate ξ̇_ref, m/s.
    pub reference_cp_rate: [f64; 2],
    /// Modifiable ZMP p_m (single support; the nominal ZMP otherwise), m.
    pub modifiable_zmp: [f64; 2],
}

impl Walker {
    /// A robot standing with its feet `stance_width_m` apart around the world origin, facing +x.
    #[must_use]
    pub fn new(params: WalkerParams, initial: Command) -> Self {
        let half = 0.5 * params.stance_width_m;
        let feet = [Pose2::new(0.0, half, 0.0), Pose2::new(0.0, -half, 0.0)];
        Self::standing_on(params, initial, feet)
    }

    /// Stands again on `feet` (world ground poses `[left, right]`) with the nominal COM at rest
    /// at `com` (world, m; clipped to the feet's support polygon), from `time_s` on (s): what
    /// resuming after an e-stop starts from, where the e-stop caught the robot. The step count
    /// and the desired command go on; the walk must be asked for again (the start shifts the
    /// COM from there).
    pub fn stand_on(&mut self, feet: [Pose2; 2], com: [f64; 2], time_s: f64) {
        let step = self.step;
        let reach = self.reach.take();
        *self = Self::standing_on(self.params, self.valid_desired, feet);
        self.time_s = time_s;
        self.step = step;
        self.reach = reach;
        let com = self.support_polygon().clip(com);
        let local = feet[self.frame.index()].inverse_transform_point(com);
        self.rest = PlanarState::from_array([local[0], 0.0, local[1], 0.0]);
    }

    /// Standing on `feet` (world, `[left, right]`) at time 0, the nominal COM at rest midway
    /// between the ankles.
    fn standing_on(params: WalkerParams, initial: Command, feet: [Pose2; 2]) -> Self {
        let frame = params.first_swing.other();
        let between = [0.5 * (feet[0].x + feet[1].x), 0.5 * (feet[0].y + feet[1].y)];
        let mid = feet[frame.index()].inverse_transform_point(between);
        let applied = initial.with_placement(Placement::in_place(params.stance_width_m));
        Self {
            params,
            phase: Phase::Standing,
            feet,
            swing_foot: SwingFoot::at_rest(feet[params.first_swing.index()]),
            landing_offset: [0.0; 2],
            measured_cp: None,
            reported_landing: None,
            frame,
            rest: PlanarState::from_array([mid[0], 0.0, mid[1], 0.0]),
            applied,
            stepped: [applied; 2],
            before_change: applied,
            desired: applied,
            valid_desired: initial,
            rejected: None,
            walk_requested: false,
            time_s: 0.0,
            step: 0,
            lambda: 1.0,
            outcome: Outcome::AsCommanded,
            reach: None,
        }
    }

    /// Checks every landing Algorithm 1 and its fallbacks plan for against the legs' `reach`
    /// (`feasibility.check_reach`; [`super::feasibility::Infeasible::Reach`]): a command the legs
    /// cannot land is shortened like one the region cannot hold. Without it (the paper) a landing
    /// out of reach is planned as asked and the IK clamps it.
    pub fn check_reach(&mut self, reach: LegReach) {
        self.reach = Some(reach);
    }

    /// Time since the walker was created, s.
    #[must_use]
    pub fn time_s(&self) -> f64 {
        self.time_s
    }

    /// Number of the current (or last) step; steps count from 1.
    #[must_use]
    pub fn step(&self) -> u32 {
        self.step
    }

    /// The command in force (c_pre).
    #[must_use]
    pub fn applied(&self) -> &Command {
        &self.applied
    }

    /// The desired command of the last request, after a stop request turned it in place.
    #[must_use]
    pub fn desired(&self) -> &Command {
        &self.desired
    }

    /// λ and the outcome of the last feasibility decision.
    #[must_use]
    pub fn decision(&self) -> (f64, Outcome) {
        (self.lambda, self.outcome)
    }

    /// The phase kind.
    #[must_use]
    pub fn phase(&self) -> PhaseKind {
        match self.phase {
            Phase::Standing => PhaseKind::Standing,
            Phase::Starting { .. } => PhaseKind::Starting,
            Phase::Single { .. } => PhaseKind::SingleSupport,
            Phase::Double { .. } => PhaseKind::DoubleSupport,
            Phase::Stopping { .. } => PhaseKind::Stopping,
            Phase::Catching { .. } => PhaseKind::DoubleSupport,
        }
    }

    /// The swinging leg in single support.
    #[must_use]
    pub fn swing(&self) -> Option<Side> {
        match self.phase {
            Phase::Single { swing, .. } => Some(swing),
            _ => None,
        }
    }

    /// Time spent in the current phase, s.
    #[must_use]
    pub fn phase_elapsed_s(&self) -> f64 {
        match self.phase {
            Phase::Standing => 0.0,
            Phase::Starting { elapsed, .. }
            | Phase::Single { elapsed, .. }
            | Phase::Double { elapsed, .. }
            | Phase::Stopping { elapsed, .. }
            | Phase::Catching { elapsed, .. } => elapsed,
        }
    }

    /// Time left in the current phase, s (0 while standing).
    #[must_use]
    pub fn phase_remaining_s(&self) -> f64 {
        match self.phase {
            Phase::Standing => 0.0,
            Phase::Starting { elapsed, shift }
            | Phase::Stopping { elapsed, shift }
            | Phase::Catching { elapsed, shift, .. } => shift.duration() - elapsed,
            Phase::Single {
                elapsed,
                since,
                plan,
                ..
            } => plan.duration_s - (elapsed - since),
            Phase::Double {
                elapsed, duration, ..
            } => duration - elapsed,
        }
    }

    /// The ZMP functions in force in single support.
    #[must_use]
    pub fn plan(&self) -> Option<ZmpPlan> {
        match self.phase {
            Phase::Single { plan, .. } => Some(plan),
            _ => None,
        }
    }

    /// World poses of the feet on the ground (the swing foot's is its lift-off pose).
    #[must_use]
    pub fn feet(&self) -> [Pose2; 2] {
        self.feet
    }

    /// The swing foot (at rest on its ground pose outside single support).
    #[must_use]
    pub fn swing_foot(&self) -> &SwingFoot {
        &self.swing_foot
    }

    /// Which feet bear weight: `[left, right]`.
    #[must_use]
    pub fn contacts(&self) -> [bool; 2] {
        match self.phase {
            Phase::Single { swing, .. } => {
                let mut c = [true; 2];
                c[swing.index()] = false;
                c
            }
            _ => [true; 2],
        }
    }

    /// The support foot's world pose (the frame of the nominal state).
    #[must_use]
    pub fn frame_pose(&self) -> Pose2 {
        self.feet[self.frame.index()]
    }

    /// The support foot whose frame the state is in.
    #[must_use]
    pub fn frame_foot(&self) -> Side {
        self.frame
    }

    /// Where the swing foot lands now (world), in single support.
    #[must_use]
    pub fn swing_target(&self) -> Option<Pose2> {
        self.swing().map(|swing| self.landing_target(swing))
    }

    /// The swings ahead on the applied command, at most one per foot (world): in single support
    /// the one in progress (its quintic from now to the landing) and the other foot's after the
    /// double support; in a double support or the start, the next two. Each future one is a
    /// quintic from rest to rest over its single support ([`super::swing_momentum`]).
    #[must_use]
    pub fn swing_preview(&self) -> [Option<SwingSegment>; 2] {
        let a = &self.applied;
        let ahead = |side: Side, start_s: f64, from: Pose2, to: Pose2| {
            let d = a.timing.ss(side).max(MIN_PLAN_TIME_S);
            SwingSegment {
                side,
                start_s,
                duration_s: d,
                x: Quintic::new(Kinematic::rest(from.x), Kinematic::rest(to.x), d),
                y: Quintic::new(Kinematic::rest(from.y), Kinematic::rest(to.y), d),
            }
        };
        let r = self.phase_remaining_s().max(0.0);
        let two_from = |next: Side, start_s: f64| {
            let other = next.other();
            let t1 = self.feet[other.index()].compose(&a.placement.landing(next));
            let s1 = ahead(next, start_s, self.feet[next.index()], t1);
            let t2 = t1.compose(&a.placement.landing(other));
            let start2 = start_s + a.timing.ss(next) + a.timing.ds(next);
            [
                Some(s1),
                Some(ahead(other, start2, self.feet[other.index()], t2)),
            ]
        };
        match self.phase {
            Phase::Single { swing, .. } => {
                let target = self.landing_target(swing);
                let [x, y] = self.swing_foot.horizontal_path(target, r);
                let now = SwingSegment {
                    side: swing,
                    start_s: 0.0,
                    duration_s: r.max(MIN_PLAN_TIME_S),
                    x,
                    y,
                };
                let o = swing.other();
                let next_target = target.compose(&a.placement.landing(o));
                let next = ahead(o, r + a.timing.ds(swing), self.feet[o.index()], next_target);
                [Some(now), Some(next)]
            }
            Phase::Double { landed, .. } => two_from(landed.other(), r),
            Phase::Starting { .. } => two_from(self.params.first_swing, r),
            Phase::Standing | Phase::Stopping { .. } | Phase::Catching { .. } => [None, None],
        }
    }

    /// Where the command puts the swing foot (world), in single support: the landing before any
    /// step adjustment.
    #[must_use]
    pub fn commanded_target(&self) -> Option<Pose2> {
        self.swing().map(|swing| {
            self.feet[swing.other().index()].compose(&self.applied.placement.landing(swing))
        })
    }

    /// Where `swing` lands, support foot frame: the command's landing moved by the step
    /// adjustment's offset.
    fn landing_local(&self, swing: Side) -> Pose2 {
        let mut landing = self.applied.placement.landing(swing);
        landing.x += self.landing_offset[0];
        landing.y += self.landing_offset[1];
        landing
    }

    /// Where the swing foot is now (horizontal), support foot frame, m.
    fn swing_from_local(&self) -> [f64; 2] {
        let p = self.swing_foot.pose();
        self.frame_pose().inverse_transform_point([p.x, p.y])
    }

    fn landing_target(&self, swing: Side) -> Pose2 {
        self.feet[swing.other().index()].compose(&self.landing_local(swing))
    }

    /// The support polygon now (world): the support sole, or the hull of both.
    #[must_use]
    pub fn support_polygon(&self) -> ConvexPolygon {
        self.support_polygon_within(0.0)
    }

    /// [`Walker::support_polygon`] with each sole shrunk by `margin_m` on every side
    /// ([`Rect::shrunk`], m).
    #[must_use]
    pub fn support_polygon_within(&self, margin_m: f64) -> ConvexPolygon {
        let mut pts = [[0.0; 2]; 8];
        let mut n = 0;
        for side in Side::BOTH {
            if !self.contacts()[side.index()] {
                continue;
            }
            let pose = self.feet[side.index()];
            for c in self.params.sole_of(side).shrunk(margin_m).corners() {
                pts[n] = pose.transform_point(c);
                n += 1;
            }
        }
        ConvexPolygon::hull(&pts[..n])
    }

    /// The nominal state now, in the frame of [`Walker::frame_foot`].
    #[must_use]
    pub fn state(&self) -> PlanarState {
        let lipm = &self.params.lipm;
        match self.phase {
            Phase::Standing => self.rest,
            Phase::Starting { elapsed, shift }
            | Phase::Stopping { elapsed, shift }
            | Phase::Catching { elapsed, shift, .. } => shift.state_at(lipm, elapsed),
            Phase::Single {
                elapsed,
                since,
                w_m,
                plan,
                ..
            } => plan.propagate(lipm, w_m, elapsed - since),
            Phase::Double { elapsed, w0, .. } => double_support(lipm, w0, elapsed),
        }
    }

    /// The nominal ZMP now, in the frame of [`Walker::frame_foot`].
    fn zmp_local(&self) -> [f64; 2] {
        match self.phase {
            Phase::Standing | Phase::Double { .. } => self.state().position(),
            Phase::Starting { elapsed, shift }
            | Phase::Stopping { elapsed, shift }
            | Phase::Catching { elapsed, shift, .. } => [shift.x.at(elapsed), shift.y.at(elapsed)],
            Phase::Single {
                elapsed,
                since,
                plan,
                ..
            } => plan.zmp_at(elapsed - since),
        }
    }

    /// Reference CP and its rate now, frame of [`Walker::frame_foot`] (m, m/s).
    fn reference_local(&self) -> ([f64; 2], [f64; 2]) {
        let lipm = &self.params.lipm;
        let exact = || {
            let w = self.state();
            let zmp = self.zmp_local();
            let rate = [
                (w.x.cp() - zmp[0]) / lipm.tc(),
                (w.y.cp() - zmp[1]) / lipm.tc(),
            ];
            (w.cp(), rate)
        };
        match (self.phase, self.params.reference) {
            (Phase::Standing, _) | (_, ReferenceMode::Exact) => exact(),
            (
                Phase::Single {
                    elapsed,
                    since,
                    reference,
                    ..
                },
                ReferenceMode::Paper,
            ) => reference.at(lipm.tc(), elapsed - since),
            (
                Phase::Double {
                    elapsed, reference, ..
                },
                _,
            ) => reference.at(elapsed),
            (
                Phase::Starting { elapsed, shift }
                | Phase::Stopping { elapsed, shift }
                | Phase::Catching { elapsed, shift, .. },
                _,
            ) => shift.reference.at(elapsed),
        }
    }

    /// The nominal trajectory and the reference now, world frame.
    #[must_use]
    pub fn nominal(&self) -> Nominal {
        let pose = self.frame_pose();
        let w = self.state();
        let tc = self.params.lipm.tc();
        let v = pose.rotate(w.tc_velocity());
        let zmp = pose.transform_point(self.zmp_local());
        let reference = self.reference_local();
        let p_m = match self.phase {
            Phase::Single { reference, .. } => pose.transform_point(reference.p_m),
            _ => zmp,
        };
        Nominal {
            com: pose.transform_point(w.position()),
            com_velocity: [v[0] / tc, v[1] / tc],
            cp: pose.transform_point(w.cp()),
            zmp,
            reference_cp: pose.transform_point(reference.0),
            reference_cp_rate: pose.rotate(reference.1),
            modifiable_zmp: p_m,
        }
    }

    /// Samples ξ_ref (world) over the current phase into `out`, from its start to its end.
    pub fn reference_curve(&self, out: &mut [[f64; 2]]) {
        let n = out.len();
        if n == 0 {
            return;
        }
        let pose = self.frame_pose();
        let mut probe = self.clone();
        let (start, end) = (-self.phase_elapsed_s(), self.phase_remaining_s().max(0.0));
        for (i, slot) in out.iter_mut().enumerate() {
            let frac = if n > 1 {
                i as f64 / (n - 1) as f64
            } else {
                1.0
            };
            probe.set_phase_elapsed(self.phase_elapsed_s() + start + frac * (end - start));
            *slot = pose.transform_point(probe.reference_local().0);
        }
    }

    fn set_phase_elapsed(&mut self, t: f64) {
        match &mut self.phase {
            Phase::Standing => {}
            Phase::Starting { elapsed, .. }
            | Phase::Single { elapsed, .. }
            | Phase::Double { elapsed, .. }
            | Phase::Stopping { elapsed, .. }
            | Phase::Catching { elapsed, .. } => *elapsed = t,
        }
    }

    /// The walking request of this tick: walk or stand, and the desired command. Applies at once:
    /// a changed command in single support is manipulated now (method.md §3.4).
    /// A command with a non-finite number or a non-positive duration is rejected (one event per
    /// new bad command) and the last valid one stays; the walk/stand request still applies.
    pub fn request(&mut self, walk: bool, desired: &Command, events: &mut Events) {
        let desired = if valid(desired) {
            self.rejected = None;
            self.valid_desired = *desired;
            desired
        } else {
            if self.rejected.is_none_or(|r| !same_bits(&r, desired)) {
                events.push(WalkEvent::CommandRejected { t_s: self.time_s });
            }
            self.rejected = Some(*desired);
            &self.valid_desired
        };
        let mut effective = *desired;
        if !walk {
            effective.placement = Placement::in_place(self.params.stance_width_m);
        }
        let changed = effective != self.desired;
        self.desired = effective;
        self.walk_requested = walk;
        match self.phase {
            Phase::Standing if walk => self.begin_start(events),
            Phase::Starting { .. } if !walk && changed => self.begin_stop_now(events),
            // A late change waits: the next single support's start plans it (`desired` holds it).
            Phase::Single { elapsed, .. }
                if changed && self.phase_remaining_s() >= self.late_change_limit_s(elapsed) =>
            {
                self.manipulate(ManipulationReason::CommandChange, events);
            }
            _ => {}
        }
    }

    /// How much single support must be left for a change to apply at once, s: `late_change_s`, or
    /// `late_change_share` of the whole single support (`elapsed_s` of it gone) if that is more.
    fn late_change_limit_s(&self, elapsed_s: f64) -> f64 {
        let whole = elapsed_s + self.phase_remaining_s();
        self.params
            .late_change_s
            .max(self.params.late_change_share * whole)
    }

    /// Advances the nominal trajectory by `dt_s`, through any phase boundaries on the way.
    pub fn advance(&mut self, dt_s: f64, events: &mut Events) {
        let mut left = dt_s;
        // Each pass either consumes `left` or reaches a boundary; bound the passes for safety.
        for _ in 0..16 {
            let to_end = match self.phase {
                Phase::Standing => {
                    self.time_s += left;
                    return;
                }
                _ => self.phase_remaining_s().max(0.0),
            };
            let h = left.min(to_end);
            self.advance_within(h);
            self.time_s += h;
            left -= h;
            if to_end - h <= TIME_EPS_S {
                self.finish_phase(events);
            }
            if left <= TIME_EPS_S {
                return;
            }
        }
        self.time_s += left;
    }

    fn advance_within(&mut self, h: f64) {
        if let Phase::Single { swing, .. } = self.phase {
            let target = self.landing_target(swing);
            let (elapsed, remaining) = (self.phase_elapsed_s(), self.phase_remaining_s());
            self.swing_foot
                .advance(target, elapsed, remaining, h, &self.params.swing);
        }
        let t = self.phase_elapsed_s() + h;
        self.set_phase_elapsed(t);
    }

    fn finish_phase(&mut self, events: &mut Events) {
        let lipm = self.params.lipm;
        match self.phase {
            Phase::Standing => {}
            Phase::Starting { shift, .. } => {
                let w = shift.state_at(&lipm, shift.duration());
                self.begin_single(self.params.first_swing, w, events);
            }
            Phase::Single { swing, .. } => self.land(swing, events),
            Phase::Double {
                landed,
                duration,
                w0,
                ..
            } => self.exchange_support(landed, double_support(&lipm, w0, duration), events),
            Phase::Catching { landed, shift, .. } => {
                let w = shift.state_at(&lipm, shift.duration());
                self.exchange_support(landed, w, events);
            }
            Phase::Stopping { shift, .. } => {
                self.rest = shift.state_at(&lipm, shift.duration());
                self.rest.x.v = 0.0;
                self.rest.y.v = 0.0;
                self.phase = Phase::Standing;
                events.push(WalkEvent::Stopped { t_s: self.time_s });
                if self.walk_requested {
                    self.begin_start(events);
                }
            }
        }
    }

    /// The end of a double support: the state `w` (frame `self.frame`) moves into the frame of
    /// the foot that `landed`, which becomes the support of the other leg's single support.
    fn exchange_support(&mut self, landed: Side, w: PlanarState, events: &mut Events) {
        let landing = self
            .frame_pose()
            .inverse()
            .compose(&self.feet[landed.index()]);
        let w = change_frame(w, &landing);
        self.frame = landed;
        self.begin_single(landed.other(), w, events);
    }

    /// The start double support: from standing to the in-place gait's state at the start of the
    /// first single support.
    fn begin_start(&mut self, events: &mut Events) {
        let lipm = self.params.lipm;
        let first = self.params.first_swing;
        let support = first.other();
        // Express the resting state in the first support foot's frame.
        let rel = self.feet[self.frame.index()]
            .inverse()
            .compose(&self.feet[support.index()]);
        let w0 = change_frame(self.state(), &rel);
        let in_place = self
            .desired
            .with_placement(Placement::in_place(self.params.stance_width_m));
        let Some(target) =
            DesiredStates::of(&lipm, &in_place).map(|d| d.start_of_swing(&lipm, &in_place, first))
        else {
            events.push(WalkEvent::StartImpossible { t_s: self.time_s });
            return;
        };
        let old_frame = self.frame;
        self.frame = support;
        if let Some(shift) =
            self.lengthened_shift_plan(w0, target, self.params.start_duration_s, None)
        {
            self.applied = in_place;
            self.stepped = [in_place; 2];
            self.before_change = in_place;
            self.phase = Phase::Starting {
                elapsed: 0.0,
                shift,
            };
            events.push(WalkEvent::Started {
                t_s: self.time_s,
                first_swing: first,
            });
            return;
        }
        self.frame = old_frame;
        events.push(WalkEvent::StartImpossible { t_s: self.time_s });
    }

    /// [`Walker::shift_plan`] of at least `duration`, lengthened ×1.5 up to [`START_ATTEMPTS`]
    /// times while its ZMP would leave the feet.
    fn lengthened_shift_plan(
        &self,
        w0: PlanarState,
        target: PlanarState,
        duration: f64,
        reference_start: Option<([f64; 2], [f64; 2])>,
    ) -> Option<ShiftPlan> {
        let mut duration = duration;
        for _ in 0..START_ATTEMPTS {
            if let Some(shift) = self.shift_plan(w0, target, duration, reference_start) {
                return Some(shift);
            }
            duration *= 1.5;
        }
        None
    }

    /// A double support from `w0` to `target` (frame `self.frame`) with a step-function ZMP around
    /// the feet's midpoint that stays inside both soles' hull. `reference_start` is the reference
    /// CP and rate at its beginning (the nominal CP at rest if `None`).
    fn shift_plan(
        &self,
        w0: PlanarState,
        target: PlanarState,
        duration: f64,
        reference_start: Option<([f64; 2], [f64; 2])>,
    ) -> Option<ShiftPlan> {
        let lipm = &self.params.lipm;
        let frame = self.frame_pose();
        let other = frame
            .inverse()
            .compose(&self.feet[self.frame.other().index()]);
        let mid = [0.5 * other.x, 0.5 * other.y];
        let x = solve_step_function(lipm, w0.x, target.x, mid[0], duration)?;
        let y = solve_step_function(lipm, w0.y, target.y, mid[1], duration)?;
        let hull = self.both_soles_local();
        for zx in [x.centre + x.amplitude, x.centre - x.amplitude] {
            for zy in [y.centre + y.amplitude, y.centre - y.amplitude] {
                if !deep_inside(&hull, [zx, zy]) {
                    return None;
                }
            }
        }
        let end = PlanarState {
            x: x.propagate(lipm, w0.x, duration),
            y: y.propagate(lipm, w0.y, duration),
        };
        let rate_end = [lipm.velocity(end.x), lipm.velocity(end.y)];
        let (xi0, rate0) = reference_start.unwrap_or((w0.cp(), [0.0, 0.0]));
        Some(ShiftPlan {
            x,
            y,
            w0,
            reference: CubicReference::new(xi0, rate0, end.cp(), rate_end, duration),
        })
    }

    /// The hull of both soles in the frame of `self.frame`.
    fn both_soles_local(&self) -> ConvexPolygon {
        let frame = self.frame_pose();
        let mut pts = [[0.0; 2]; 8];
        for (k, side) in Side::BOTH.into_iter().enumerate() {
            let rel = frame.inverse().compose(&self.feet[side.index()]);
            for (j, c) in self.params.sole_of(side).corners().into_iter().enumerate() {
                pts[4 * k + j] = rel.transform_point(c);
            }
        }
        ConvexPolygon::hull(&pts)
    }

    /// Stops from wherever the COM is now (used when a stop comes during the start).
    fn begin_stop_now(&mut self, events: &mut Events) {
        let (w0, reference) = (self.state(), self.reference_local());
        if !self.try_begin_stop(w0, reference, events) {
            // The start keeps going; the stop happens after the first in-place step.
            events.push(WalkEvent::StopDeferred { t_s: self.time_s });
        }
    }

    /// The stop double support, if its ZMP fits the feet. Returns whether it began.
    fn try_begin_stop(
        &mut self,
        w0: PlanarState,
        reference_start: ([f64; 2], [f64; 2]),
        events: &mut Events,
    ) -> bool {
        let frame = self.frame_pose();
        let other = frame
            .inverse()
            .compose(&self.feet[self.frame.other().index()]);
        let rest = PlanarState {
            x: AxisState::new(0.5 * other.x, 0.0),
            y: AxisState::new(0.5 * other.y, 0.0),
        };
        let duration = self.params.stop_duration_s;
        match self.shift_plan(w0, rest, duration, Some(reference_start)) {
            Some(shift) => {
                self.phase = Phase::Stopping {
                    elapsed: 0.0,
                    shift,
                };
                events.push(WalkEvent::Stopping { t_s: self.time_s });
                true
            }
            None => false,
        }
    }

    /// The swing foot lands: footprint, event, then double support (or the stop).
    fn land(&mut self, swing: Side, events: &mut Events) {
        let target = self.landing_target(swing);
        self.feet[swing.index()] = target;
        self.stepped[swing.index()] = self.applied;
        self.swing_foot = SwingFoot::at_rest(target);
        events.push(WalkEvent::Landing {
            t_s: self.time_s,
            step: self.step,
            foot: swing,
            pose: target,
        });
        let in_place = Placement::in_place(self.params.stance_width_m).landing(swing);
        let landed_in_place =
            self.applied.placement.landing(swing) == in_place && self.landing_offset == [0.0; 2];
        let (reference, rate) = self.reference_local();
        let w0 = self.state();
        if !self.walk_requested && landed_in_place {
            // The state stays in the old support frame, between the feet.
            if self.try_begin_stop(w0, (reference, rate), events) {
                return;
            }
            events.push(WalkEvent::StopDeferred { t_s: self.time_s });
        }
        if self.reported_landing.is_some() && self.try_begin_catching(swing, w0, (reference, rate))
        {
            return;
        }
        let lipm = self.params.lipm;
        let duration = self.applied.timing.ds(swing);
        let end = double_support(&lipm, w0, duration);
        let rate_end = [lipm.velocity(end.x), lipm.velocity(end.y)];
        self.phase = Phase::Double {
            landed: swing,
            elapsed: 0.0,
            duration,
            w0,
            reference: CubicReference::new(reference, rate, end.cp(), rate_end, duration),
        };
    }

    /// After an adjusted landing of `landed`: the double support that brings the COM from `w0`
    /// (frame `self.frame`) onto the command's periodic gait of the new foothold, at least
    /// `step_adjustment.double_support` long (×1.5 up to [`START_ATTEMPTS`] times while its ZMP
    /// would leave the feet). Returns whether it began.
    fn try_begin_catching(
        &mut self,
        landed: Side,
        w0: PlanarState,
        reference_start: ([f64; 2], [f64; 2]),
    ) -> bool {
        let lipm = self.params.lipm;
        let Some(desired) = DesiredStates::of(&lipm, &self.applied) else {
            return false;
        };
        // The periodic state at the start of the next single support, in the new foot's frame,
        // then in the frame of the support foot the state is in.
        let target_new = desired.start_of_swing(&lipm, &self.applied, landed.other());
        let new_from_old = self.feet[landed.index()]
            .inverse()
            .compose(&self.frame_pose());
        let target = change_frame(target_new, &new_from_old);
        // From the measured CP (the COM where the nominal has it, its velocity the push's): the
        // double support then brakes what the push left.
        let mut w0 = w0;
        if let (true, Some(xi)) = (self.params.step_adjustment.reseed, self.measured_cp) {
            w0.x.v = xi[0] - w0.x.x;
            w0.y.v = xi[1] - w0.y.x;
        }
        let duration = self
            .params
            .step_adjustment
            .double_support
            .max(self.applied.timing.ds(landed));
        match self.lengthened_shift_plan(w0, target, duration, Some(reference_start)) {
            Some(shift) => {
                self.phase = Phase::Catching {
                    landed,
                    elapsed: 0.0,
                    shift,
                };
                true
            }
            None => false,
        }
    }

    /// A new single support of `swing` from state `w` (frame `self.frame`, the support foot).
    fn begin_single(&mut self, swing: Side, w: PlanarState, events: &mut Events) {
        self.step += 1;
        self.swing_foot = SwingFoot::lifting_off(
            self.feet[swing.index()],
            self.applied.timing.ss(swing),
            &self.params.swing,
        );
        self.landing_offset = [0.0; 2];
        self.measured_cp = None;
        self.reported_landing = None;
        let plan = ZmpPlan {
            p: 0.0,
            p_switch_s: self.applied.timing.ss(swing),
            q: 0.0,
            duration_s: self.applied.timing.ss(swing),
            switch_s: 0.5 * self.applied.timing.ss(swing),
        };
        self.phase = Phase::Single {
            swing,
            elapsed: 0.0,
            since: 0.0,
            w_m: w,
            plan,
            reference: ExponentialReference {
                xi0: w.cp(),
                p_m: [0.0; 2],
            },
        };
        self.manipulate(ManipulationReason::SsStart, events);
    }

    /// Manipulation now (method.md §3.4) with the feasibility decision (method.md §3.6).
    fn manipulate(&mut self, reason: ManipulationReason, events: &mut Events) {
        let Phase::Single {
            swing,
            elapsed,
            plan: old_plan,
            ..
        } = self.phase
        else {
            return;
        };
        let lipm = self.params.lipm;
        let limits = self.params.limits;
        let w = self.state();
        let situation = Situation {
            state: w,
            swing,
            elapsed_s: elapsed,
            landing_offset: self.landing_offset,
            swing_from: self.swing_from_local(),
            reach: self.reach.as_ref(),
        };
        let remaining_before = self.phase_remaining_s();
        let previous = self.applied;
        // Where Algorithm 1's line starts (method.md §3.6, `feasibility.previous`); an infeasible
        // command still keeps the command in force.
        let blend_from = match limits.previous {
            PreviousCommand::Applied => previous,
            PreviousCommand::SameLeg => self.stepped[swing.index()],
            PreviousCommand::BeforeChange => self.before_change,
        };
        let decision = decide(&lipm, &limits, &situation, &blend_from, &self.desired);
        let infeasible = match decision {
            Decision::AsCommanded { .. } => None,
            Decision::Modified { why, .. } | Decision::KeepPrevious { why } => Some(why),
        };
        let (command, plan, lambda, outcome) = match decision {
            Decision::AsCommanded { plan } => (self.desired, plan, 1.0, Outcome::AsCommanded),
            Decision::Modified {
                command,
                plan,
                lambda,
                ..
            } => (command, plan, lambda, Outcome::Modified),
            Decision::KeepPrevious { .. } => match reason {
                ManipulationReason::CommandChange => {
                    (previous, old_plan, 0.0, Outcome::KeptPrevious)
                }
                ManipulationReason::SsStart => self.fallback(&situation, &previous),
            },
        };
        if command.placement != previous.placement {
            self.before_change = previous;
        }
        self.applied = command;
        self.lambda = lambda;
        self.outcome = outcome;
        // Mid-step, keeping the previous command keeps its plan; at the start of a single support
        // the fallback's plan is new and must be used.
        let replanned = reason == ManipulationReason::SsStart || outcome != Outcome::KeptPrevious;
        if replanned {
            let xi0 = match (reason, self.params.reference_anchor) {
                (ManipulationReason::SsStart, _) | (_, ReferenceAnchor::Nominal) => w.cp(),
                (ManipulationReason::CommandChange, ReferenceAnchor::Reference) => {
                    self.reference_local().0
                }
            };
            let p_m = match self.params.reference_zmp {
                ReferenceZmp::Changed => {
                    modifiable_zmp(&plan, &Change::between(&previous, &command, swing))
                }
                ReferenceZmp::Landing => {
                    let end = plan.propagate(&lipm, w, plan.duration_s).cp();
                    landing_zmp(lipm.tc(), xi0, end, plan.duration_s, plan.zmp_at(0.0))
                }
            };
            self.phase = Phase::Single {
                swing,
                elapsed,
                since: elapsed,
                w_m: w,
                plan,
                reference: ExponentialReference { xi0, p_m },
            };
        }
        events.push(WalkEvent::Manipulation(Manipulation {
            t_s: self.time_s,
            step: self.step,
            swing,
            reason,
            remaining_before_s: remaining_before,
            plan,
            lambda,
            outcome,
            commanded: self.desired.placement,
            applied: command.placement,
            infeasible,
        }));
    }

    /// Capture-point step adjustment ([`super::step_adjustment`], module doc): in single support,
    /// once the measured CP `measured_cp` (world, m) leaves the room `step_adjustment.sole_share`
    /// of what the foot holds (`hold_within`: the robot's region or the sole) leaves around the
    /// nominal ZMP, this step's landing follows where the CP goes (and, with
    /// `step_adjustment.timing`, the foot lands sooner when that leaves less to reach); the
    /// double support after the landing then brings the COM onto the new foothold's gait
    /// (`Phase::Catching`, from the measured CP with `step_adjustment.reseed`).
    /// `reachable(support, landing)` (world poses) says whether the legs' IK reaches a landing.
    /// Call it before [`Walker::advance`], with the measurement of the same instant.
    pub fn adjust_step(
        &mut self,
        measured_cp: [f64; 2],
        reachable: &mut dyn FnMut(Pose2, Pose2) -> bool,
        events: &mut Events,
    ) {
        let Phase::Single {
            swing,
            elapsed,
            since,
            plan,
            ..
        } = self.phase
        else {
            return;
        };
        let config = self.params.step_adjustment;
        if !config.enabled || !measured_cp.iter().all(|v| v.is_finite()) {
            return;
        }
        let support = self.frame_pose();
        let xi_c = support.inverse_transform_point(measured_cp);
        self.measured_cp = Some(xi_c);
        let remaining = self.phase_remaining_s();
        if remaining < config.min_remaining {
            return;
        }
        let lipm = self.params.lipm;
        let tc = lipm.tc();
        let w = self.state();
        let e = [xi_c[0] - w.x.cp(), xi_c[1] - w.y.cp()];
        let tau0 = elapsed - since;
        let zmp = [
            plan.sagittal().range_from(tau0),
            plan.lateral().range_from(tau0),
        ];
        // What the support foot holds (support foot frame, m): the sole less a margin, and with
        // `hold_within = "region"` the robot's allowable region on every side but the support
        // foot's outer edge, the one side no step of the swing foot can catch (it would cross).
        let support_side = swing.other();
        let mut hold = sole_extent(&self.params.sole_of(support_side));
        for axis in &mut hold {
            *axis = [axis[0] + config.sole_margin, axis[1] - config.sole_margin];
        }
        if config.hold_within == HoldWithin::Region {
            let region = &self.params.limits.robot_region;
            hold[0] = [region.p_min, region.p_max];
            // The inner edge: q_min, measured outward (method.md §3.5).
            let inner = support_side.outward() * region.q_min;
            if support_side.outward() > 0.0 {
                hold[1][0] = inner;
            } else {
                hold[1][1] = inner;
            }
        }
        let offsets = [0, 1].map(|i| sole_offsets(zmp[i], hold[i], 0.0, config.sole_share));
        // The CP error the sole cannot hold.
        let s = [0, 1].map(|i| excess_error(e[i], offsets[i]));
        // How far the landing must move from the command's if the foot lands in t, and the
        // nominal CP error the plan itself leaves (a fallback plan may not reach the periodic
        // state).
        let Some(desired) = DesiredStates::of(&lipm, &self.applied) else {
            return;
        };
        let periodic_cp = desired.end_of_swing(swing).cp();
        let commanded = self.applied.placement.landing(swing);
        let offset_for = |t: f64| {
            let growth = lipm.growth(t);
            let end = plan.rest_from(tau0, t).propagate(&lipm, w, t).cp();
            [0, 1].map(|i| end[i] + s[i] * growth - periodic_cp[i])
        };
        // Begin when the CP error the sole cannot hold exceeds the trigger, or when the plan itself
        // cannot reach the periodic gait (a capture plan: the landing must follow the CP).
        let adjusting = self.reported_landing.is_some();
        let excess = s[0].hypot(s[1]);
        if !excess.is_finite()
            || (!adjusting && excess <= config.trigger && self.outcome != Outcome::Recovering)
        {
            return;
        }
        let current = self.landing_local(swing);
        let current = [current.x, current.y];
        let swing_now = self.swing_from_local();
        let shortest = config.min_single_support.min(remaining);
        let long = config.timing_long_s > 0.0 && elapsed + remaining >= config.timing_long_s;
        let n = if (config.timing || long) && remaining - shortest > 1e-3 {
            TIMING_CANDIDATES
        } else {
            1
        };
        let mut best: Option<Candidate> = None;
        for k in 0..n {
            let t = remaining - (remaining - shortest) * k as f64 / (n - 1).max(1) as f64;
            // A landing time within MIN_RETIME_S of the planned one is the planned one.
            let t = if remaining - t <= MIN_RETIME_S {
                remaining
            } else {
                t
            };
            let d = offset_for(t);
            let wanted = [commanded.x + d[0], commanded.y + d[1]];
            let (landing, limit) = self.reachable_landing(
                &config,
                swing,
                current,
                wanted,
                swing_now,
                t,
                commanded.yaw,
                reachable,
            );
            let residual = (landing[0] - wanted[0]).hypot(landing[1] - wanted[1]);
            // A sooner landing only if it leaves the CP a trigger's worth closer to where it
            // should be (else every tick shortens a little more, down to the shortest).
            if best.is_none_or(|b| residual < b.residual - config.trigger.max(1e-3)) {
                best = Some(Candidate {
                    t,
                    wanted,
                    landing,
                    limit,
                    residual,
                });
            }
            if limit.is_none() {
                break;
            }
        }
        let Some(Candidate {
            t,
            wanted,
            landing,
            limit,
            ..
        }) = best
        else {
            return;
        };
        let before = self.landing_target(swing);
        self.landing_offset = [landing[0] - commanded.x, landing[1] - commanded.y];
        if t < remaining {
            // Land sooner: the rest of the plan, cut to t, from now.
            let rest = plan.rest_from(tau0, t);
            let xi0 = w.cp();
            let end = rest.propagate(&lipm, w, t).cp();
            let p_m = landing_zmp(tc, xi0, end, t, rest.zmp_at(0.0));
            self.phase = Phase::Single {
                swing,
                elapsed,
                since: elapsed,
                w_m: w,
                plan: rest,
                reference: ExponentialReference { xi0, p_m },
            };
        }
        // One event when the adjustment begins and one whenever the landing has moved by more
        // than the trigger since the last one (it follows the measured CP every tick).
        let after = self.landing_target(swing);
        let reported = self.reported_landing.unwrap_or(before);
        if self.reported_landing.is_none()
            || (after.x - reported.x).hypot(after.y - reported.y) > config.trigger
            || t < remaining
        {
            self.reported_landing = Some(after);
            events.push(WalkEvent::StepAdjusted(StepAdjustment {
                t_s: self.time_s,
                step: self.step,
                swing,
                cp_error: support.rotate(e),
                before: reported,
                after,
                wanted: support.transform_point(wanted),
                remaining_before_s: remaining,
                remaining_after_s: t,
                limit,
            }));
        }
    }

    /// The landing nearest `wanted` (support foot frame, m) on the way from `current` that the box,
    /// the swing foot's speed over `t_s` from `swing_now` and the IK allow, and what limited it.
    #[allow(clippy::too_many_arguments)]
    fn reachable_landing(
        &self,
        config: &StepAdjustmentConfig,
        swing: Side,
        current: [f64; 2],
        wanted: [f64; 2],
        swing_now: [f64; 2],
        t_s: f64,
        yaw: f64,
        reachable: &mut dyn FnMut(Pose2, Pose2) -> bool,
    ) -> ([f64; 2], Option<AdjustLimit>) {
        let (p, boxed) = clamp_to_box(config, swing, wanted);
        let (p, slow) = within_radius(swing_now, p, config.max_foot_speed * t_s);
        let (p, reboxed) = clamp_to_box(config, swing, p);
        let support = self.frame_pose();
        let mut ik_ok =
            |q: [f64; 2]| reachable(support, support.compose(&Pose2::new(q[0], q[1], yaw)));
        let mut limit = if slow {
            Some(AdjustLimit::FootSpeed)
        } else if boxed || reboxed {
            Some(AdjustLimit::Reach)
        } else {
            None
        };
        if ik_ok(p) {
            return (p, limit);
        }
        let along = |k: f64| {
            [
                current[0] + k * (p[0] - current[0]),
                current[1] + k * (p[1] - current[1]),
            ]
        };
        let (mut lo, mut hi) = (0.0, 1.0);
        for _ in 0..IK_BISECTIONS {
            let mid = 0.5 * (lo + hi);
            if ik_ok(along(mid)) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        limit = Some(AdjustLimit::Ik);
        (along(lo), limit)
    }

    /// The step adjustment's plan for a single support that no command fits (after a push):
    /// each axis holds a constant ZMP, clamped into the region, that takes the CP from where it
    /// is to the command's periodic CP at the landing in the commanded time (method.md §3.8's eq. 8
    /// solved for the ZMP, [`landing_zmp`]). Unlike the manipulation it leaves the COM free: the
    /// CP is what diverges, the COM follows it. What the region cannot do, the landing does
    /// ([`Walker::adjust_step`] compares the CP with the periodic one).
    fn capture_plan(&self, situation: &Situation, previous: &Command) -> Option<ZmpPlan> {
        let lipm = &self.params.lipm;
        let desired = DesiredStates::of(lipm, previous)?;
        let t = previous.timing.ss(situation.swing) - situation.elapsed_s;
        if t <= TIME_EPS_S {
            return None;
        }
        // At the start of a single support: no landing offset yet.
        let end = desired.end_of_swing(situation.swing).cp();
        let p = landing_zmp(lipm.tc(), situation.state.cp(), end, t, [0.0; 2]);
        let corners = self.params.limits.region.corners(situation.support());
        let (lo, hi) = (corners[0], corners[2]);
        let plan = ZmpPlan {
            p: p[0].clamp(lo[0], hi[0]),
            p_switch_s: t,
            q: p[1].clamp(lo[1], hi[1]),
            duration_s: t,
            switch_s: t,
        };
        (plan.p.is_finite() && plan.q.is_finite()).then_some(plan)
    }

    /// At the start of a single support where Algorithm 1 kept the previous command, in this
    /// order:
    /// - with a new period (`feasibility.blend_timing`): a shorter step at it ([`shorter_step`]),
    ///   else the whole command blended towards the desired one ([`blend_timing`]);
    /// - the previous command, inside the region;
    /// - (`feasibility.fallback = "shorter_step"`) a shorter step at the desired timing;
    /// - (step adjustment on) the previous command's capture plan;
    /// - (`"shorter_step"`) of the previous command, stepping in place and the desired one,
    ///   those that fail only the swing's speed, the one whose landing is nearest the swing foot
    ///   ([`nearest_landing`]);
    /// - the previous command as it comes, else the ZMP at the foot origin.
    ///
    /// The desired command itself is infeasible here, so a shorter step is always a modification.
    fn fallback(
        &self,
        situation: &Situation,
        previous: &Command,
    ) -> (Command, ZmpPlan, f64, Outcome) {
        let lipm = &self.params.lipm;
        let limits = &self.params.limits;
        let in_place = self
            .desired
            .with_placement(Placement::in_place(self.params.stance_width_m));
        let shorter = || shorter_step(lipm, limits, situation, &in_place, &self.desired);
        // A new period no placement on Algorithm 1's line can be walked at: a shorter step at it,
        // else the period blended towards it.
        let new_period = limits.blend_timing && previous.timing != self.desired.timing;
        if new_period {
            if let Some((command, plan, lambda)) = shorter() {
                return (command, plan, lambda, Outcome::Modified);
            }
            if let Some((command, plan, lambda)) =
                blend_timing(lipm, limits, situation, previous, &self.desired)
            {
                return (command, plan, lambda, Outcome::Modified);
            }
        }
        if let Some(plan) = feasible_plan(lipm, limits, situation, previous) {
            return (*previous, plan, 0.0, Outcome::KeptPrevious);
        }
        // (With a new period the shorter step was tried above.)
        if limits.fallback == Fallback::ShorterStep
            && !new_period
            && let Some((command, plan, lambda)) = shorter()
        {
            return (command, plan, lambda, Outcome::Modified);
        }
        if self.params.step_adjustment.enabled
            && let Some(plan) = self.capture_plan(situation, previous)
        {
            return (*previous, plan, 0.0, Outcome::Recovering);
        }
        // Nothing feasible: of the previous command, stepping in place and the desired one,
        // those too fast only for the legs, the one the swing foot is nearest (docs/stress.md
        // "Script-like drives": 12 → 9 falls in 200); else the previous command as it comes.
        if limits.fallback == Fallback::ShorterStep
            && let Some((command, plan)) = nearest_landing(
                lipm,
                limits,
                situation,
                &[in_place, *previous, self.desired],
            )
        {
            return (command, plan, 0.0, Outcome::NothingFeasible);
        }
        if let Some(plan) = plan_for(lipm, situation, previous) {
            return (*previous, plan, 0.0, Outcome::NothingFeasible);
        }
        let t = previous.timing.ss(situation.swing);
        let plan = ZmpPlan {
            p: 0.0,
            p_switch_s: t,
            q: 0.0,
            duration_s: t,
            switch_s: 0.5 * t,
        };
        (*previous, plan, 0.0, Outcome::NoSolution)
    }
}

/// A landing the step adjustment considered (support foot frame).
#[derive(Debug, Clone, Copy)]
struct Candidate {
    /// Single-support time left until it, s.
    t: f64,
    /// The landing wanted and the one reachable, m.
    wanted: [f64; 2],
    landing: [f64; 2],
    /// What kept it short of `wanted`.
    limit: Option<AdjustLimit>,
    /// How far short, m.
    residual: f64,
}

/// Whether `p` keeps [`DS_MARGIN_M`] from every edge of `hull`.
fn deep_inside(hull: &ConvexPolygon, p: [f64; 2]) -> bool {
    let v = hull.vertices();
    (0..v.len()).all(|i| {
        let (a, b) = (v[i], v[(i + 1) % v.len()]);
        let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
        let len = (ex * ex + ey * ey).sqrt();
        len == 0.0 || (ex * (p[1] - a[1]) - ey * (p[0] - a[0])) / len >= DS_MARGIN_M
    })
}

/// Bitwise equality (NaN equals NaN), to recognise a repeated bad command.
fn same_bits(a: &Command, b: &Command) -> bool {
    a.to_array()
        .iter()
        .zip(b.to_array())
        .all(|(x, y)| x.to_bits() == y.to_bits())
}

/// A command the walker can use: finite, positive single supports, non-negative double supports.
fn valid(c: &Command) -> bool {
    c.is_finite()
        && c.timing.single_support.iter().all(|&t| t > 0.0)
        && c.timing.double_support.iter().all(|&t| t >= 0.0)
}
