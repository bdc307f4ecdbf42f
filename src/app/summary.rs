//! What a run reports and how it can fail: the summary every tool prints (`run --json`, `bench`,
//! the live session's last line), the fall thresholds, and the quantile all figures use.

use serde::Serialize;

use crate::Side;
use crate::backend::sim::SimError;
use crate::controller::ControllerError;
use crate::estimation::EstimationError;
use crate::model::ModelError;
use crate::viz::VizError;
use crate::walking::events::Outcome;

/// The `q` quantile (0..=1) of sorted samples, nearest rank; `None` when there are none. Every
/// figure `capwalk bench` and the run summaries report (p50, p99, max) is this.
#[must_use]
pub fn quantile<T: Copy>(sorted: &[T], q: f64) -> Option<T> {
    let last = sorted.len().checked_sub(1)?;
    sorted
        .get((last as f64 * q.clamp(0.0, 1.0)).round() as usize)
        .copied()
}

/// Torso tilt beyond which the robot has fallen, rad.
pub const FALL_TILT_RAD: f64 = 0.6;
/// Torso height below which it has fallen, as a share of the walking height.
pub const FALL_HEIGHT_SHARE: f64 = 0.6;

/// Why a run could not be made or went on.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(transparent)]
    Model(#[from] ModelError),
    #[error(transparent)]
    Controller(#[from] ControllerError),
    #[error(transparent)]
    Sim(#[from] SimError),
    #[error(transparent)]
    Backend(#[from] crate::backend::BackendError),
    #[error(transparent)]
    Estimation(#[from] EstimationError),
    #[error(transparent)]
    Viz(#[from] VizError),
}

/// Where a foot landed against where the plan put it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LandingError {
    pub step: u32,
    pub foot: Side,
    /// Horizontal distance between where the plan put the foot relative to the support foot and
    /// where it is relative to the real support foot, at the end of the next double support, m.
    pub error_m: f64,
    /// Horizontal distance between planned and real sole origin in the world (accumulates the
    /// slip of every earlier stance), m.
    pub drift_m: f64,
}

/// How often Algorithm 1 (method.md §3.6) decided each way over a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct OutcomeCounts {
    pub as_commanded: u32,
    pub modified: u32,
    pub kept_previous: u32,
    /// [`Outcome::NothingFeasible`] (the JSON key keeps its earlier name).
    pub previous_outside_region: u32,
    pub no_solution: u32,
    /// Capture-point plans of the step adjustment ([`Outcome::Recovering`]).
    pub recovering: u32,
}

impl OutcomeCounts {
    /// Counts one decision.
    pub fn add(&mut self, outcome: Outcome) {
        *match outcome {
            Outcome::AsCommanded => &mut self.as_commanded,
            Outcome::Modified => &mut self.modified,
            Outcome::KeptPrevious => &mut self.kept_previous,
            Outcome::NothingFeasible => &mut self.previous_outside_region,
            Outcome::NoSolution => &mut self.no_solution,
            Outcome::Recovering => &mut self.recovering,
        } += 1;
    }

    /// Adds another run's counts.
    pub fn merge(&mut self, other: &OutcomeCounts) {
        self.as_commanded += other.as_commanded;
        self.modified += other.modified;
        self.kept_previous += other.kept_previous;
        self.previous_outside_region += other.previous_outside_region;
        self.no_solution += other.no_solution;
        self.recovering += other.recovering;
    }
}

/// The tipping ticks sorted by what lifted. The FSRs sit at the sole's corners; a lifted edge is
/// both of its corners at 0, the foot rolling onto the opposite one (docs/stress.md "Where the
/// misses are").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct TippingKinds {
    /// Both outer corners at 0: the foot rolled onto its inner edge (towards the swing foot).
    pub onto_inner_edge: u32,
    /// Both inner corners at 0: onto its outer edge.
    pub onto_outer_edge: u32,
    /// Both front corners at 0: onto its heel.
    pub onto_heel: u32,
    /// Both rear corners at 0: onto its toe.
    pub onto_toe: u32,
    /// One corner at 0 (the CoP within a few mm of the FSR line beside it, carried by the
    /// other three).
    pub one_corner: u32,
    /// Three or four corners, or two diagonal ones, at 0.
    pub other: u32,
    /// Of all of them, the ticks in the second half of the single support (the swing foot
    /// descending).
    pub second_half: u32,
}

impl TippingKinds {
    /// Counts one tipping tick from which support FSRs read 0 (order of
    /// `capwalk_core::sensors::fsr_positions`: front-outer, front-inner, rear-inner, rear-outer).
    pub fn add(&mut self, zero: [bool; 4], second_half: bool) {
        *match zero {
            [true, false, false, true] => &mut self.onto_inner_edge,
            [false, true, true, false] => &mut self.onto_outer_edge,
            [true, true, false, false] => &mut self.onto_heel,
            [false, false, true, true] => &mut self.onto_toe,
            z if z.iter().filter(|&&c| c).count() == 1 => &mut self.one_corner,
            _ => &mut self.other,
        } += 1;
        self.second_half += u32::from(second_half);
    }

    /// Adds another run's counts.
    pub fn merge(&mut self, o: &TippingKinds) {
        self.onto_inner_edge += o.onto_inner_edge;
        self.onto_outer_edge += o.onto_outer_edge;
        self.onto_heel += o.onto_heel;
        self.onto_toe += o.onto_toe;
        self.one_corner += o.one_corner;
        self.other += o.other;
        self.second_half += o.second_half;
    }
}

/// The single-support ticks with the measured ZMP outside the robot's allowable region, sorted
/// by why (docs/stress.md "Where the misses are").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct ZmpMisses {
    /// All of them.
    pub ticks: u32,
    /// Of those, the swing foot still bore load (the estimator's contact): not yet lifted off,
    /// or down again. Both feet carry the robot, so the ZMP lies between them.
    pub swing_loaded: u32,
    /// The others by the region's edge the ZMP is beyond, in the support foot's frame (a tick
    /// beyond a corner counts at both edges).
    pub beyond_toe: u32,
    pub beyond_heel: u32,
    /// Towards the swing foot.
    pub beyond_inner: u32,
    pub beyond_outer: u32,
    /// Outside with no measured ZMP (no foot loaded).
    pub no_zmp: u32,
}

impl ZmpMisses {
    /// Counts one single-support tick outside the region. `zmp` is the measured ZMP in the
    /// support foot's frame, y outward, m; `bounds` the region's `[p_min, p_max, q_min, q_max]`
    /// in that frame.
    pub fn add(&mut self, zmp: Option<[f64; 2]>, bounds: [f64; 4], swing_loaded: bool) {
        self.ticks += 1;
        let Some(z) = zmp else {
            self.no_zmp += 1;
            return;
        };
        if swing_loaded {
            self.swing_loaded += 1;
            return;
        }
        self.beyond_heel += u32::from(z[0] < bounds[0]);
        self.beyond_toe += u32::from(z[0] > bounds[1]);
        self.beyond_inner += u32::from(z[1] < bounds[2]);
        self.beyond_outer += u32::from(z[1] > bounds[3]);
    }

    /// Adds another run's counts.
    pub fn merge(&mut self, o: &ZmpMisses) {
        self.ticks += o.ticks;
        self.swing_loaded += o.swing_loaded;
        self.beyond_toe += o.beyond_toe;
        self.beyond_heel += o.beyond_heel;
        self.beyond_inner += o.beyond_inner;
        self.beyond_outer += o.beyond_outer;
        self.no_zmp += o.no_zmp;
    }
}

/// A support foot tipping: consecutive single-support ticks with one of its FSRs at 0.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TippingEpisode {
    /// The first tick, s.
    pub t_s: f64,
    pub step: u32,
    pub ticks: u32,
}

/// What a run did (the test criteria of the simulator issue).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunSummary {
    pub scenario: String,
    /// Simulated time from the first tick to the end, s.
    pub duration_s: f64,
    /// From the first to the last logged tick (what a recording spans), s.
    pub recorded_span_s: f64,
    pub steps: u32,
    /// Time and reason of a fall.
    pub fall: Option<(f64, String)>,
    /// Whether the scenario ran to its end (standing again).
    pub finished: bool,
    /// ‖ξ_ref − ξ_c‖ over the walk, m.
    pub cp_error_rms_m: f64,
    pub cp_error_max_m: f64,
    /// When it was largest, s.
    pub cp_error_max_t_s: f64,
    /// Share of single-support ticks with the measured ZMP inside the allowable region (the
    /// scenario's: the reduced one in scenario 2).
    pub zmp_in_region_share: f64,
    /// The same in the robot's allowable region (config `[region]`, the paper's DARwIn-OP
    /// values): the region the sole can carry, whatever region the scenario plans in.
    pub zmp_in_robot_region_share: f64,
    /// Whether the scenario planned in the robot's own region (then the two shares are one).
    pub region_is_the_robots: bool,
    /// Share of single-support ticks with the MWPG's nominal ZMP inside the scenario's region
    /// (the planning constraint of method.md §3.5).
    pub nominal_zmp_in_region_share: f64,
    /// Single-support ticks on which an FSR of the support foot read 0 (the CoP within about
    /// 2 mm of the FSR lines, where the sole can start to tip), but for the touchdown ticks.
    pub support_unloaded_ticks: u32,
    /// Single-support ticks, but for the touchdown and lift-off ones, on which the support sole
    /// had tipped: a corner more than `metrics::SOLE_LIFTED_M` (1 mm) off the ground (simulator
    /// truth; `None` on a robot).
    pub support_lifted_ticks: Option<u32>,
    /// The support sole's highest corner above the ground over those ticks, m (simulator truth).
    pub support_lift_max_m: Option<f64>,
    /// When the support sole first tipped, s.
    pub first_lifted_s: Option<f64>,
    /// Those ticks as episodes (runs of consecutive ticks), the first 32 of them.
    pub tipping: Vec<TippingEpisode>,
    /// Those ticks by what lifted.
    pub tipping_kinds: TippingKinds,
    /// The single-support ticks with the measured ZMP outside the robot's region, by why.
    pub zmp_misses: ZmpMisses,
    /// The robot region's share over the single-support ticks on which the swing foot bore no
    /// load, the robot physically on one foot (`metrics::zmp_share_on_one_foot`). The issue's
    /// target is read on the plan's single support (`zmp_in_robot_region_share`); this one
    /// leaves out the ticks on which both feet still carry the robot (docs/decisions.md).
    pub zmp_in_robot_region_on_one_foot_share: f64,
    /// Single-support ticks (by the plan) on which the swing foot, after lifting off, had touched
    /// down again and borne load (the estimator's contact) in its landing: within two periods of
    /// the planned landing, or descending with its planned sole height under 1 cm
    /// (docs/decisions.md). The real single support had ended; a support FSR at 0 there is not counted.
    pub touchdown_ticks: u32,
    /// Single-support ticks in the first two periods on which the swing foot had not yet left
    /// the ground (still the double support's weight transfer): a support FSR at 0 there is not
    /// counted either.
    pub lift_off_ticks: u32,
    pub single_support_ticks: u32,
    pub landings: Vec<LandingError>,
    /// ‖estimated − true COM‖ (horizontal) over the walk, each relative to the more loaded foot
    /// (the estimate stands on the planned feet, the truth on the real ones), m.
    pub com_estimate_error_rms_m: f64,
    /// Changes of the desired command.
    pub command_changes: u32,
    /// Every manipulation Algorithm 1 did not apply as commanded, as the event log says it.
    pub modifications: Vec<String>,
    /// Every manipulation's outcome, counted.
    pub outcomes: OutcomeCounts,
    /// Times the IK clamped a leg target (beyond reach or a joint at its limit; each episode once).
    pub ik_clamps: u32,
    /// Steps whose landing the step adjustment moved.
    pub adjusted_steps: u32,
    /// Times the desired ZMP left the support polygon and was clipped (each episode once).
    pub zmp_clips: u32,
    /// Largest torso tilt from upright over the run (the estimate's), rad.
    pub torso_tilt_max_rad: f64,
    /// Simulated seconds per wall-clock second.
    pub real_time_factor: f64,
    /// Logging work per tick (recording on), µs.
    pub logging_us: LoggingStats,
    /// Why the recording stopped early or could not be written (the run itself went on).
    pub recording_error: Option<String>,
}

/// Logging work per tick, µs.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct LoggingStats {
    pub mean: f64,
    pub p50: f64,
    pub p99: f64,
    pub max: f64,
}

impl LoggingStats {
    /// From per-tick durations, ns.
    #[must_use]
    pub fn of(ns: &[u32]) -> Self {
        if ns.is_empty() {
            return Self::default();
        }
        let mut v: Vec<u32> = ns.to_vec();
        v.sort_unstable();
        let at = |q: f64| f64::from(quantile(&v, q).unwrap_or(0)) / 1e3;
        Self {
            mean: v.iter().map(|&x| f64::from(x)).sum::<f64>() / v.len() as f64 / 1e3,
            p50: at(0.5),
            p99: at(0.99),
            max: at(1.0),
        }
    }
}

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RunEnd {
    /// The scenario or the input had nothing more to ask, and the robot stands.
    Finished,
    /// The robot fell.
    Fell,
    /// The person quit.
    Quit,
    /// A signal (Ctrl-C, SIGTERM, SIGHUP).
    Interrupted,
    /// `--max-duration` was reached.
    MaxDuration,
}

impl std::fmt::Display for RunEnd {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            RunEnd::Finished => "finished",
            RunEnd::Fell => "fell",
            RunEnd::Quit => "quit",
            RunEnd::Interrupted => "interrupted",
            RunEnd::MaxDuration => "max_duration",
        })
    }
}
