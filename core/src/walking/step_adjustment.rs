//! Capture-point step adjustment: where the swing foot must land (and how soon) when the measured
//! CP leaves what the support sole can hold. An extension beyond the paper, which only moves the
//! ZMP within the sole (docs/stepping.md has the design history and the measurements).
//!
//! Each tick of single support (support foot frame, x forward, y left, m):
//! 1. the CP error e = ξ_c − ξ_nom (measured minus nominal CP) grows as e^{t/Tc} (method.md §3.1);
//! 2. as long as e lies within the room the sole leaves around the nominal ZMP, the robot can be
//!    stopped without a step (0-step capturability: the CP inside the support polygon, Koolen et
//!    al., "Capturability-based analysis and control of legged locomotion, Part 1", IJRR 2012;
//!    the instantaneous capture point of Englsberger et al., "Bipedal walking control based on
//!    Capture Point dynamics", IROS 2011). Only `sole_share` of the room between the nominal
//!    ZMP's extremes over the rest of the plan and the edge of `hold_within` is counted on: the
//!    robot's allowable region (the default; on the support foot's outer edge, which no step
//!    can catch, the sole less `sole_margin` still), or the sole's edge less `sole_margin`. A ZMP
//!    held at the sole's edge rolls the foot onto it; the region is where the measured ZMP stays
//!    without that;
//! 3. the rest, s = e − clamp(e, room), cannot be held: the landing moves to where it takes the
//!    CP, Δ = ξ_nom(T') + s·E' − ξ_periodic (E' = e^{T'/Tc}), so that at touchdown the CP stands
//!    off the new foot as the command's periodic gait has it (its DCM offset is kept; a plan that
//!    misses the periodic state, [`super::events::Outcome::Recovering`], counts too). The nominal
//!    is not re-seeded in the single support (on a position-controlled robot the nominal COM is
//!    where the IK holds the body); the double support after an adjusted landing
//!    (`Phase::Catching` in the walker) brings the COM onto the new foothold's gait, from the
//!    measured CP with `reseed`;
//! 4. step timing (`timing`; Khadiv et al., "Walking control based on step timing adaptation",
//!    IEEE T-RO 2020, whose variable is τ = e^{T/Tc}): landing sooner lets the error grow less.
//!    The remaining time is tried from T down to `min_single_support`; the longest whose landing
//!    is reachable is kept, a shorter one only if it leaves the landing a `trigger` closer to
//!    where it is wanted;
//! 5. the landing must be reachable: within a box around the support foot (|x| ≤ `max_forward`,
//!    lateral distance in [`min_side`, `max_side`]: no crossing), reachable by the legs' IK (a
//!    check the caller gives), and no farther from the swing foot than `max_foot_speed` × T'. A
//!    landing out of reach is clamped to the nearest reachable one on the way (the event says what
//!    limited it); the CP error it leaves is the next step's to take (N-step capturability).
//!
//! An adjustment begins when the CP error the sole cannot hold exceeds `trigger`; from then on the
//! landing follows the measured CP until touchdown (an event when it begins and whenever the
//! landing has moved by more than `trigger` since the last one). A single support that no command
//! fits after a push plans the CP, not the whole state ([`super::events::Outcome::Recovering`]).

use serde::{Deserialize, Serialize};

use super::geometry::Rect;
use crate::Side;

/// What the support foot is counted on to hold the CP with (`step_adjustment.hold_within`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HoldWithin {
    /// The robot's allowable ZMP region (config `[region]`): where the measured ZMP can be held
    /// without the foot rolling onto an edge; on the support foot's outer edge the sole less
    /// `sole_margin` (no step of the swing foot catches a CP there: it would cross, so the CP
    /// controller gets the whole sole before the step gives up the command).
    Region,
    /// The sole's rectangle less `sole_margin`: the whole foot, edges the foot tips over on.
    Sole,
}

/// The step adjustment's settings (config `[step_adjustment]`), SI.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StepAdjustmentConfig {
    /// Adjust footsteps at all (`--step-adjustment on|off`); off is the paper's method.
    pub enabled: bool,
    /// The catching double support starts from the measured CP (the nominal COM with the
    /// velocity that puts its CP there), so that it brakes what the push left; else from the
    /// nominal state.
    pub reseed: bool,
    /// Also shorten the remaining single support when that helps (step timing adaptation).
    pub timing: bool,
    /// With `timing` off, the timing adaptation still applies in single supports at least this
    /// long, s (a push early in a slow step has the longest time to run away); 0: nowhere.
    pub timing_long_s: f64,
    /// What the support foot is counted on to hold the CP with: the robot's allowable region or
    /// the sole's rectangle less `sole_margin`.
    pub hold_within: HoldWithin,
    /// Share of the room between the nominal ZMP and the edge of `hold_within` that the CP
    /// controller is counted on to use (0–1; the rest is left for the estimate's noise and the
    /// model's errors).
    pub sole_share: f64,
    /// Distance from the sole's edge the ZMP is never counted on to reach, m (with
    /// `hold_within = "region"`, on the support foot's outer edge only).
    pub sole_margin: f64,
    /// Begin adjusting a step when the CP error the sole cannot hold exceeds this, m (or when no
    /// plan reaches the periodic gait); once begun, the landing follows the CP until it lands.
    pub trigger: f64,
    /// No adjustment when less single support than this remains, s (the foot is about to land).
    pub min_remaining: f64,
    /// Shortest remaining single support the timing adaptation may set, s.
    pub min_single_support: f64,
    /// Shortest double support after an adjusted landing, s (the command's if longer): a
    /// step-function ZMP within both feet brings the COM onto the command's periodic gait of the
    /// new foothold in it (lengthened ×1.5 up to three times while that ZMP would leave the feet).
    pub double_support: f64,
    /// Largest |forward| distance of the landing foot from the support foot, m.
    pub max_forward: f64,
    /// Lateral distance range of the landing foot from the support foot, m (no crossing).
    pub min_side: f64,
    pub max_side: f64,
    /// Largest mean horizontal speed the rest of the swing may ask of the foot, m/s.
    pub max_foot_speed: f64,
}

impl StepAdjustmentConfig {
    /// A readable reason when a value is out of its range, with the key.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        let check = |key: &'static str, v: f64, lo: f64, hi: f64| {
            if v.is_finite() && v >= lo && v <= hi {
                Ok(())
            } else {
                Err((key, format!("must be a number in [{lo}, {hi}], is {v}")))
            }
        };
        check("step_adjustment.sole_share", self.sole_share, 0.0, 1.0)?;
        check(
            "step_adjustment.timing_long_s",
            self.timing_long_s,
            0.0,
            2.0,
        )?;
        check("step_adjustment.sole_margin", self.sole_margin, 0.0, 0.05)?;
        check("step_adjustment.trigger", self.trigger, 0.0, 0.1)?;
        check(
            "step_adjustment.min_remaining",
            self.min_remaining,
            0.0,
            1.0,
        )?;
        check(
            "step_adjustment.min_single_support",
            self.min_single_support,
            0.02,
            1.0,
        )?;
        check(
            "step_adjustment.double_support",
            self.double_support,
            0.0,
            1.0,
        )?;
        check("step_adjustment.max_forward", self.max_forward, 0.0, 0.3)?;
        check("step_adjustment.min_side", self.min_side, 0.0, 0.3)?;
        check(
            "step_adjustment.max_side",
            self.max_side,
            self.min_side,
            0.4,
        )?;
        check(
            "step_adjustment.max_foot_speed",
            self.max_foot_speed,
            0.01,
            5.0,
        )?;
        Ok(())
    }
}

/// What limited an adjusted landing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AdjustLimit {
    /// The box around the support foot (`max_forward`, `min_side`, `max_side`).
    Reach,
    /// The swing foot cannot get there in the time left (`max_foot_speed`).
    FootSpeed,
    /// The legs' IK cannot reach it.
    Ik,
}

impl AdjustLimit {
    /// Lower-case name.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            AdjustLimit::Reach => "reach",
            AdjustLimit::FootSpeed => "foot_speed",
            AdjustLimit::Ik => "ik",
        }
    }
}

/// The part of the CP error `e` (one axis, m) that the sole cannot hold: `e` minus its clamp to
/// the ZMP offsets `[lo, hi]` (m, around the nominal ZMP) the sole allows (module doc, step 2).
#[must_use]
pub fn excess_error(e: f64, offsets: [f64; 2]) -> f64 {
    let (mut lo, mut hi) = (offsets[0], offsets[1]);
    if lo > hi {
        // The nominal ZMP already leaves the sole: the best the ZMP can do is its middle.
        let mid = 0.5 * (lo + hi);
        (lo, hi) = (mid, mid);
    }
    e - e.clamp(lo, hi)
}

/// The ZMP offsets from the nominal ZMP range `[lo, hi]` (one axis, m) that stay `margin_m` inside
/// the sole's `[min, max]`, scaled by `share` (module doc, step 2).
#[must_use]
pub fn sole_offsets(zmp_range: [f64; 2], sole: [f64; 2], margin_m: f64, share: f64) -> [f64; 2] {
    [
        share * (sole[0] + margin_m - zmp_range[0]),
        share * (sole[1] - margin_m - zmp_range[1]),
    ]
}

/// The sole rectangle's extent on each axis, `[[x_min, x_max], [y_min, y_max]]`, m.
#[must_use]
pub fn sole_extent(sole: &Rect) -> [[f64; 2]; 2] {
    [[sole.x_min, sole.x_max], [sole.y_min, sole.y_max]]
}

/// Clamps a landing position of `swing` (support foot frame, m) to the reach box; returns it and
/// whether it moved.
#[must_use]
pub fn clamp_to_box(config: &StepAdjustmentConfig, swing: Side, p: [f64; 2]) -> ([f64; 2], bool) {
    let x = p[0].clamp(-config.max_forward, config.max_forward);
    let outward = swing.outward() * p[1];
    let y = swing.outward() * outward.clamp(config.min_side, config.max_side);
    let moved = (x - p[0]).abs() > 1e-12 || (y - p[1]).abs() > 1e-12;
    ([x, y], moved)
}

/// Pulls `p` towards `from` so that it lies within `radius_m` of it (m); returns it and whether it
/// moved.
#[must_use]
pub fn within_radius(from: [f64; 2], p: [f64; 2], radius_m: f64) -> ([f64; 2], bool) {
    let d = [p[0] - from[0], p[1] - from[1]];
    let n = d[0].hypot(d[1]);
    if n <= radius_m {
        return (p, false);
    }
    let k = radius_m / n;
    ([from[0] + k * d[0], from[1] + k * d[1]], true)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config() -> StepAdjustmentConfig {
        StepAdjustmentConfig {
            enabled: true,
            timing: true,
            timing_long_s: 0.0,
            reseed: true,
            hold_within: HoldWithin::Sole,
            sole_share: 0.5,
            sole_margin: 0.005,
            trigger: 0.01,
            min_remaining: 0.06,
            min_single_support: 0.12,
            double_support: 0.3,
            max_forward: 0.1,
            min_side: 0.05,
            max_side: 0.14,
            max_foot_speed: 0.5,
        }
    }

    #[test]
    fn the_sole_holds_small_errors_and_passes_on_the_rest() {
        let offsets = [-0.02, 0.015];
        assert_eq!(excess_error(0.01, offsets), 0.0);
        assert!((excess_error(0.025, offsets) - 0.01).abs() < 1e-15);
        assert!((excess_error(-0.025, offsets) + 0.005).abs() < 1e-15);
    }

    #[test]
    fn a_nominal_zmp_outside_the_sole_is_an_error_already() {
        // The nominal ZMP 1 cm beyond the sole's front edge: even no error needs a step.
        let offsets = sole_offsets([0.06, 0.06], [-0.05, 0.05], 0.0, 1.0);
        assert!(offsets[1] < 0.0);
        assert!(excess_error(0.0, offsets) > 0.0);
        // Wider than the sole on both sides: the middle is the best.
        let both = sole_offsets([-0.07, 0.07], [-0.05, 0.05], 0.0, 1.0);
        assert_eq!(excess_error(0.0, both), 0.0);
    }

    #[test]
    fn the_box_forbids_crossing_and_overreach() {
        let c = config();
        let (p, moved) = clamp_to_box(&c, Side::Left, [0.2, 0.01]);
        assert!(moved);
        assert_eq!(p, [0.1, 0.05]);
        let (p, moved) = clamp_to_box(&c, Side::Right, [-0.03, -0.08]);
        assert!(!moved);
        assert_eq!(p, [-0.03, -0.08]);
        // A right foot asked to land left of the left foot lands min_side to its right.
        let (p, _) = clamp_to_box(&c, Side::Right, [0.0, 0.04]);
        assert!((p[1] + 0.05).abs() < 1e-15);
    }

    #[test]
    fn the_foot_goes_no_farther_than_its_speed_allows() {
        let (p, moved) = within_radius([0.0, 0.0], [0.3, 0.4], 0.25);
        assert!(moved);
        assert!((p[0] - 0.15).abs() < 1e-15 && (p[1] - 0.2).abs() < 1e-15);
        assert_eq!(
            within_radius([0.0, 0.0], [0.1, 0.0], 0.25),
            ([0.1, 0.0], false)
        );
    }

    #[test]
    fn bad_settings_name_their_key() {
        let mut c = config();
        c.sole_share = 1.5;
        assert_eq!(c.validate().unwrap_err().0, "step_adjustment.sole_share");
        let mut c = config();
        c.max_side = 0.01;
        assert_eq!(c.validate().unwrap_err().0, "step_adjustment.max_side");
        assert!(config().validate().is_ok());
    }
}
