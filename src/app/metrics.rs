//! The figures of a run, defined once. [`Tracking`] (CP error, ZMP in the region) is what both
//! the live session and `capwalk inspect` compute, through the same [`Tracking::observe`]: the
//! session from each tick, `inspect` from a recording's entities. [`RunMetrics`] adds what only
//! the session can see (the FSRs for tipping, the truth for the COM estimate, the events as they
//! happen).

use nalgebra::Vector2;

use super::summary::{OutcomeCounts, TippingEpisode, TippingKinds, ZmpMisses};
use crate::walking::events::{Outcome, WalkEvent};
use crate::walking::polygon::ConvexPolygon;
use crate::walking::walker::PhaseKind;

/// At most this many tipping episodes are reported (the tick count covers them all).
pub const MAX_TIPPING_EPISODES: usize = 32;

/// A swing foot that bears load in its descent below this planned sole height is landing, m.
const TOUCHDOWN_HEIGHT_M: f64 = 0.01;

/// What one tick shows of the tracking.
#[derive(Debug, Clone, Copy)]
pub struct TrackingSample<'a> {
    /// Time of the tick, s.
    pub t_s: f64,
    pub phase: PhaseKind,
    /// ‖ξ_ref − ξ_c‖, m (`plots/cp/error`).
    pub cp_error_m: f64,
    /// The measured ZMP, world, m (`None`: no foot loaded).
    pub measured_zmp: Option<[f64; 2]>,
    /// The allowable region in force (the scenario's), world.
    pub region: Option<&'a ConvexPolygon>,
    /// The robot's own allowable region (the scenario's where it plans in the robot's).
    pub robot_region: Option<&'a ConvexPolygon>,
}

/// CP tracking error over the walking ticks, and the measured ZMP's share inside the regions
/// over the single-support ticks.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Tracking {
    walking_ticks: u32,
    cp_sq: f64,
    cp_max: f64,
    cp_max_t: f64,
    single_support_ticks: u32,
    in_region: u32,
    in_robot_region: u32,
}

impl Tracking {
    /// Counts one tick: a walking tick (not standing) adds its CP error; a single-support tick
    /// counts whether its measured ZMP is inside each region.
    pub fn observe(&mut self, s: &TrackingSample<'_>) {
        if s.phase == PhaseKind::Standing {
            return;
        }
        self.walking_ticks += 1;
        self.cp_sq += s.cp_error_m * s.cp_error_m;
        if s.cp_error_m > self.cp_max {
            self.cp_max = s.cp_error_m;
            self.cp_max_t = s.t_s;
        }
        if s.phase == PhaseKind::SingleSupport {
            self.single_support_ticks += 1;
            let inside = |r: Option<&ConvexPolygon>| {
                u32::from(r.zip(s.measured_zmp).is_some_and(|(r, z)| r.contains(z)))
            };
            self.in_region += inside(s.region);
            self.in_robot_region += inside(s.robot_region);
        }
    }

    #[must_use]
    pub fn walking_ticks(&self) -> u32 {
        self.walking_ticks
    }

    #[must_use]
    pub fn single_support_ticks(&self) -> u32 {
        self.single_support_ticks
    }

    /// CP error RMS over the walking ticks, m (0 with none).
    #[must_use]
    pub fn cp_error_rms_m(&self) -> f64 {
        rms(self.cp_sq, self.walking_ticks)
    }

    /// The largest CP error, m, and when, s.
    #[must_use]
    pub fn cp_error_max(&self) -> (f64, f64) {
        (self.cp_max, self.cp_max_t)
    }

    /// The share of single-support ticks with the measured ZMP in the region (1 with none).
    #[must_use]
    pub fn zmp_in_region_share(&self) -> f64 {
        share(self.in_region, self.single_support_ticks)
    }

    /// The same in the robot's own region.
    #[must_use]
    pub fn zmp_in_robot_region_share(&self) -> f64 {
        share(self.in_robot_region, self.single_support_ticks)
    }
}

/// √(sum of squares / n), 0 for n = 0.
#[must_use]
pub fn rms(sum_sq: f64, n: u32) -> f64 {
    if n > 0 {
        (sum_sq / f64::from(n)).sqrt()
    } else {
        0.0
    }
}

/// The share of the ZMP in the region over the single-support ticks with the swing foot
/// unloaded: of `single_support_ticks`, `swing_loaded_ticks` bore load on the swing foot (in the
/// region or not), and the misses among the others are `misses` less those with the swing foot
/// loaded. 1 with no such tick.
#[must_use]
pub fn zmp_share_on_one_foot(
    misses: &ZmpMisses,
    single_support_ticks: u32,
    swing_loaded_ticks: u32,
) -> f64 {
    let on_one_foot = single_support_ticks.saturating_sub(swing_loaded_ticks);
    let missed = misses.ticks.saturating_sub(misses.swing_loaded);
    share(on_one_foot.saturating_sub(missed), on_one_foot)
}

/// k / n, 1 for n = 0 (nothing to miss).
#[must_use]
pub fn share(k: u32, n: u32) -> f64 {
    if n > 0 {
        f64::from(k) / f64::from(n)
    } else {
        1.0
    }
}

/// What the session sees of one single-support tick's feet, for tipping.
#[derive(Debug, Clone, Copy)]
pub struct FeetSample {
    /// The step in progress.
    pub step: u32,
    /// Time into and left of the plan's single support, s.
    pub elapsed_s: f64,
    pub remaining_s: f64,
    /// The swing foot's planned sole height, m.
    pub swing_height_m: f64,
    /// The swing foot bears load (the estimator's contact).
    pub swing_loaded: bool,
    /// Which support FSRs read 0 (on exact FSRs on the simulator), in the order of
    /// `capwalk_core::sensors::fsr_positions`.
    pub support_zero: [bool; 4],
    /// How high the support sole's highest FSR ball is above the ground, m (simulator truth;
    /// `None` on a robot).
    pub support_lift_m: Option<f64>,
    /// The control period, s.
    pub dt_s: f64,
}

/// A support sole whose highest corner (FSR ball) is more than this above the ground has tipped,
/// m: it has turned about an edge by some 0.6–1.1° (the FSR lines are 92 mm apart fore and aft,
/// 54 mm across). A flat foot's corners stay within 0.5 mm of the ground in single support on the
/// realistic simulator's shipped scenarios (the contacts' own give, and a corner unloading as the
/// CoP reaches the FSR line), and a sole that tips lifts them by millimetres (1–34 mm in the
/// random drives that tip, most after a push; docs/decisions.md, "The support foot never tips").
pub const SOLE_LIFTED_M: f64 = 0.001;

/// Every figure the live session counts beyond [`Tracking`].
#[derive(Debug, Clone, Default)]
pub struct RunMetrics {
    pub tracking: Tracking,
    /// A single support planned in a region other than the robot's was seen.
    pub other_region: bool,
    pub nominal_in_region: u32,
    pub unloaded: u32,
    /// Single-support ticks, but for touchdowns and lift-offs, with the support sole lifted
    /// ([`SOLE_LIFTED_M`]; simulator truth, `None` without it), and its highest lift over those
    /// ticks, m.
    pub lifted: Option<u32>,
    pub lift_max_m: Option<f64>,
    /// When the support sole first tipped, s.
    pub first_lifted_s: Option<f64>,
    /// Tipping episodes: runs of consecutive single-support ticks with a support FSR at 0.
    pub tipping: Vec<TippingEpisode>,
    /// The tipping ticks by what lifted.
    pub tipping_kinds: TippingKinds,
    /// The single-support ticks with the measured ZMP outside the robot's region, by why.
    pub zmp_misses: ZmpMisses,
    /// Single-support ticks (by the plan) on which the swing foot bore load (the estimator's
    /// contact): the robot was physically on both feet.
    pub swing_loaded_ticks: u32,
    tipping_now: bool,
    pub touchdown: u32,
    pub lift_off: u32,
    /// The step whose swing foot has been seen off the ground (FSR load below contact).
    lifted_step: Option<u32>,
    com_sq: f64,
    com_n: u32,
    pub first_t: Option<f64>,
    pub last_t: f64,
    pub command_changes: u32,
    pub modifications: Vec<String>,
    pub outcomes: OutcomeCounts,
    pub ik_clamps: u32,
    /// The last step the step adjustment moved, and how many it moved.
    last_adjusted_step: Option<u32>,
    pub adjusted_steps: u32,
    pub zmp_clips: u32,
    pub tilt_max: f64,
}

impl RunMetrics {
    /// Counts a tick's time, whether its command changed, and its events.
    pub fn observe_events(&mut self, t_s: f64, command_changed: bool, events: &[WalkEvent]) {
        self.first_t.get_or_insert(t_s);
        self.last_t = t_s;
        if command_changed {
            self.command_changes += 1;
        }
        for e in events {
            match e {
                WalkEvent::Manipulation(m) => {
                    self.outcomes.add(m.outcome);
                    if m.outcome != Outcome::AsCommanded {
                        self.modifications.push(m.to_string());
                    }
                }
                WalkEvent::IkClamped { .. } => self.ik_clamps += 1,
                WalkEvent::StepAdjusted(a) if self.last_adjusted_step != Some(a.step) => {
                    self.last_adjusted_step = Some(a.step);
                    self.adjusted_steps += 1;
                }
                WalkEvent::ZmpClipped { .. } => self.zmp_clips += 1,
                _ => {}
            }
        }
    }

    /// Counts the COM estimate's error against the truth on a walking tick, m (foot-relative,
    /// world axes).
    pub fn observe_com_error(&mut self, error: [f64; 2]) {
        self.com_sq += Vector2::from(error).norm_squared();
        self.com_n += 1;
    }

    /// The COM estimate's error RMS, m.
    #[must_use]
    pub fn com_error_rms_m(&self) -> f64 {
        rms(self.com_sq, self.com_n)
    }

    /// Counts a single-support tick's feet. A support FSR at 0 is a tipping foot, unless the
    /// swing foot is still on the ground at lift-off (within the first two periods), or, after
    /// it had lifted off, has touched down again and taken load in its landing: within the last
    /// two periods of the plan's single support, or in the second half of the swing with its
    /// planned sole height under 1 cm (a landing a few ticks early). A swing foot that touches
    /// down anywhere else is a stumble, and counts (docs/decisions.md).
    pub fn observe_feet(&mut self, t_s: f64, f: &FeetSample) {
        if !f.swing_loaded {
            self.lifted_step = Some(f.step);
        }
        let descending = f.elapsed_s > f.remaining_s;
        let landing = f.remaining_s <= 2.0 * f.dt_s + 1e-9
            || (descending && f.swing_height_m <= TOUCHDOWN_HEIGHT_M);
        let lifted = self.lifted_step == Some(f.step);
        let lifting_off = !lifted && f.elapsed_s <= 2.0 * f.dt_s + 1e-9;
        let excused = if f.swing_loaded && lifting_off {
            self.lift_off += 1;
            true
        } else if f.swing_loaded && landing && lifted {
            self.touchdown += 1;
            true
        } else {
            false
        };
        if !excused && let Some(h) = f.support_lift_m {
            self.lift_max_m = Some(self.lift_max_m.map_or(h, |m| m.max(h)));
            let lifted = self.lifted.get_or_insert(0);
            if h > SOLE_LIFTED_M {
                *lifted += 1;
                self.first_lifted_s.get_or_insert(t_s);
            }
        }
        let mut tipping = false;
        if !excused && f.support_zero.contains(&true) {
            self.unloaded += 1;
            self.tipping_kinds.add(f.support_zero, descending);
            if !self.tipping_now {
                self.tipping.push(TippingEpisode {
                    t_s,
                    step: f.step,
                    ticks: 0,
                });
            }
            if let Some(last) = self.tipping.last_mut() {
                last.ticks += 1;
            }
            tipping = true;
        }
        self.tipping_now = tipping;
    }

    /// A tick that is not a single support ends any tipping episode.
    pub fn not_single_support(&mut self) {
        self.tipping_now = false;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square() -> ConvexPolygon {
        ConvexPolygon::hull(&[[-0.01, -0.01], [0.01, -0.01], [0.01, 0.01], [-0.01, 0.01]])
    }

    #[test]
    fn tracking_counts_walking_ticks_and_single_support_zmp() {
        let r = square();
        let mut t = Tracking::default();
        let mut sample = |t_s, phase, e, z: Option<[f64; 2]>| {
            t.observe(&TrackingSample {
                t_s,
                phase,
                cp_error_m: e,
                measured_zmp: z,
                region: Some(&r),
                robot_region: None,
            });
        };
        sample(0.0, PhaseKind::Standing, 1.0, None);
        sample(0.1, PhaseKind::DoubleSupport, 0.003, Some([0.0, 0.0]));
        sample(0.2, PhaseKind::SingleSupport, 0.004, Some([0.0, 0.0]));
        sample(0.3, PhaseKind::SingleSupport, 0.002, Some([0.05, 0.0]));
        sample(0.4, PhaseKind::SingleSupport, 0.0, None);
        assert_eq!(t.walking_ticks(), 4);
        assert_eq!(t.single_support_ticks(), 3);
        assert!((t.cp_error_rms_m() - (29e-6f64 / 4.0).sqrt()).abs() < 1e-15);
        assert_eq!(t.cp_error_max(), (0.004, 0.2));
        assert!((t.zmp_in_region_share() - 1.0 / 3.0).abs() < 1e-15);
        assert_eq!(t.zmp_in_robot_region_share(), 0.0);
        assert_eq!(Tracking::default().zmp_in_region_share(), 1.0);
    }

    #[test]
    fn a_support_fsr_at_zero_or_a_lifted_sole_counts_unless_the_swing_foot_is_landing_or_lifting() {
        let mut m = RunMetrics::default();
        let feet = |elapsed_s, remaining_s, swing_loaded, lift_m| FeetSample {
            step: 3,
            elapsed_s,
            remaining_s,
            swing_height_m: 0.03,
            swing_loaded,
            support_zero: [true, false, false, true],
            support_lift_m: Some(lift_m),
            dt_s: 0.005,
        };
        // Not yet lifted: lift-off, whatever the support sole does.
        m.observe_feet(0.0, &feet(0.0, 0.4, true, 0.004));
        // Lifted, unloaded swing: FSRs at 0 count; the sole flat, then 1.5 mm up.
        m.observe_feet(0.1, &feet(0.1, 0.3, false, 0.0002));
        m.observe_feet(0.105, &feet(0.105, 0.295, false, 0.0015));
        // Landing: excused.
        m.observe_feet(0.395, &feet(0.395, 0.005, true, 0.003));
        m.not_single_support();
        assert_eq!((m.lift_off, m.touchdown, m.unloaded), (1, 1, 2));
        assert_eq!((m.lifted, m.lift_max_m), (Some(1), Some(0.0015)));
        assert_eq!(m.first_lifted_s, Some(0.105));
        assert_eq!(m.tipping.len(), 1);
        assert_eq!(m.tipping[0].ticks, 2);
        assert_eq!(m.tipping_kinds.onto_inner_edge, 2);
        assert_eq!(m.tipping_kinds.second_half, 0);
    }

    #[test]
    fn tipping_is_sorted_by_the_edge_that_lifted() {
        let mut k = TippingKinds::default();
        k.add([true, false, false, true], true);
        k.add([false, true, true, false], false);
        k.add([true, true, false, false], false);
        k.add([false, false, true, true], false);
        k.add([false, false, true, false], true);
        k.add([true, false, true, false], false);
        k.add([true, true, true, false], false);
        let expected = TippingKinds {
            onto_inner_edge: 1,
            onto_outer_edge: 1,
            onto_heel: 1,
            onto_toe: 1,
            one_corner: 1,
            other: 2,
            second_half: 2,
        };
        assert_eq!(k, expected);
    }

    #[test]
    fn zmp_misses_are_sorted_by_the_edge_they_are_beyond() {
        let b = [-0.03, 0.03, -0.015, 0.025];
        let mut z = ZmpMisses::default();
        z.add(Some([0.0, -0.02]), b, true); // the swing foot still loaded
        z.add(Some([-0.04, -0.02]), b, false); // beyond the heel and the inner edge
        z.add(Some([0.04, 0.0]), b, false);
        z.add(Some([0.0, 0.03]), b, false);
        z.add(None, b, false);
        assert_eq!(
            (
                z.ticks,
                z.swing_loaded,
                z.beyond_heel,
                z.beyond_toe,
                z.beyond_inner,
                z.beyond_outer,
                z.no_zmp
            ),
            (5, 1, 1, 1, 1, 1, 1)
        );
        // Of 20 single-support ticks, 3 had the swing foot loaded (one of them a miss): on one
        // foot 17 ticks, 4 misses among them.
        assert!((zmp_share_on_one_foot(&z, 20, 3) - 13.0 / 17.0).abs() < 1e-15);
        assert_eq!(zmp_share_on_one_foot(&z, 3, 3), 1.0);
    }
}
