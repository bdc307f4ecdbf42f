//! The command state c = [T_lss, T_rss, T_lds, T_rds, F_l, F_r, S_l, S_r, θ_l, θ_r] (method.md §3.2).
//!
//! A *step of leg L*: the other foot supports for `T_Lss` while L swings; L lands at
//! `(F_L, ±S_L, θ_L)` in the support foot's frame (+S for the left leg, −S for the right leg, so S is
//! the lateral distance between the ankles); then double support for `T_Lds`.
//! Everything is SI (s, m, rad); cm and degrees exist only at the user's edge.

use serde::{Deserialize, Serialize};

use super::geometry::Pose2;
use crate::Side;
use crate::display::{Cm, Deg};
use crate::validate::{Invalid, non_negative, ordered, positive};

/// The timing part of the command, s. Indexed by the *stepping* leg.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    /// `[T_lss, T_rss]`: single-support duration while that leg swings, s.
    pub single_support: [f64; 2],
    /// `[T_lds, T_rds]`: double-support duration after that leg lands, s.
    pub double_support: [f64; 2],
}

impl Timing {
    /// Single-support duration of a step of `leg`, s.
    #[must_use]
    pub fn ss(&self, leg: Side) -> f64 {
        self.single_support[leg.index()]
    }

    /// Double-support duration after `leg` lands, s.
    #[must_use]
    pub fn ds(&self, leg: Side) -> f64 {
        self.double_support[leg.index()]
    }
}

/// The placement part f = [F_l, F_r, S_l, S_r, θ_l, θ_r] (m, m, rad).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Placement {
    /// `[F_l, F_r]`: forward distance of the landing foot from the support foot, m.
    pub forward: [f64; 2],
    /// `[S_l, S_r]`: lateral distance between the ankles after landing, m (positive apart).
    pub side: [f64; 2],
    /// `[θ_l, θ_r]`: yaw of the landing foot relative to the support foot, rad (left positive).
    pub turn: [f64; 2],
}

impl Placement {
    /// Where `leg` lands, in the frame of the support foot (the other one).
    #[must_use]
    pub fn landing(&self, leg: Side) -> Pose2 {
        let i = leg.index();
        Pose2::new(self.forward[i], leg.outward() * self.side[i], self.turn[i])
    }

    /// `a + λ·(b − a)`, field by field.
    #[must_use]
    pub fn lerp(a: &Placement, b: &Placement, lambda: f64) -> Placement {
        let l = |x: [f64; 2], y: [f64; 2]| {
            [x[0] + lambda * (y[0] - x[0]), x[1] + lambda * (y[1] - x[1])]
        };
        Placement {
            forward: l(a.forward, b.forward),
            side: l(a.side, b.side),
            turn: l(a.turn, b.turn),
        }
    }

    /// Feet side by side `stance_width_m` apart: the placement of standing and stepping in place.
    #[must_use]
    pub fn in_place(stance_width_m: f64) -> Placement {
        Placement {
            forward: [0.0; 2],
            side: [stance_width_m; 2],
            turn: [0.0; 2],
        }
    }

    /// The field values in the order of method.md §3.2: `[F_l, F_r, S_l, S_r, θ_l, θ_r]`.
    #[must_use]
    pub fn to_array(&self) -> [f64; 6] {
        [
            self.forward[0],
            self.forward[1],
            self.side[0],
            self.side[1],
            self.turn[0],
            self.turn[1],
        ]
    }

    /// Field names in the order of [`Placement::to_array`].
    pub const NAMES: [&'static str; 6] = ["F_l", "F_r", "S_l", "S_r", "theta_l", "theta_r"];
}

/// The whole command c: timing and placement.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Command {
    pub timing: Timing,
    pub placement: Placement,
}

impl Command {
    /// The command from the ten numbers of method.md §3.2 in SI units:
    /// `[T_lss, T_rss, T_lds, T_rds, F_l, F_r, S_l, S_r, θ_l, θ_r]` (s, s, s, s, m, m, m, m, rad, rad).
    #[must_use]
    pub fn from_array(c: [f64; 10]) -> Command {
        Command {
            timing: Timing {
                single_support: [c[0], c[1]],
                double_support: [c[2], c[3]],
            },
            placement: Placement {
                forward: [c[4], c[5]],
                side: [c[6], c[7]],
                turn: [c[8], c[9]],
            },
        }
    }

    /// The command in the paper's units: lengths in cm, angles in degrees, times in s (method.md §7).
    #[must_use]
    pub fn from_paper_units(c: [f64; 10]) -> Command {
        let cm = 0.01;
        let deg = std::f64::consts::PI / 180.0;
        Command::from_array([
            c[0],
            c[1],
            c[2],
            c[3],
            c[4] * cm,
            c[5] * cm,
            c[6] * cm,
            c[7] * cm,
            c[8] * deg,
            c[9] * deg,
        ])
    }

    /// The names of [`Command::to_array`]'s fields (the last six are [`Placement::NAMES`]).
    pub const NAMES: [&'static str; 10] = [
        "T_lss", "T_rss", "T_lds", "T_rds", "F_l", "F_r", "S_l", "S_r", "theta_l", "theta_r",
    ];

    /// `a + λ·(b − a)`, all ten numbers (timing too).
    #[must_use]
    pub fn lerp(a: &Command, b: &Command, lambda: f64) -> Command {
        let (a, b) = (a.to_array(), b.to_array());
        Command::from_array(std::array::from_fn(|i| a[i] + lambda * (b[i] - a[i])))
    }

    /// The ten numbers of method.md §3.2 in SI units.
    #[must_use]
    pub fn to_array(&self) -> [f64; 10] {
        let t = &self.timing;
        let f = self.placement.to_array();
        [
            t.single_support[0],
            t.single_support[1],
            t.double_support[0],
            t.double_support[1],
            f[0],
            f[1],
            f[2],
            f[3],
            f[4],
            f[5],
        ]
    }

    /// Whether any of the ten numbers differs from `other`'s by more than 1e-9 (SI): what
    /// counts as a command change, in the run's figures and in the event log alike.
    #[must_use]
    pub fn differs(&self, other: &Command) -> bool {
        self.changed_fields(other).next().is_some()
    }

    /// The indices (into [`Command::to_array`]) of the numbers that differ from `other`'s by more
    /// than 1e-9 (SI).
    pub fn changed_fields(&self, other: &Command) -> impl Iterator<Item = usize> {
        let (a, b) = (self.to_array(), other.to_array());
        (0..10).filter(move |&i| (a[i] - b[i]).abs() > 1e-9)
    }

    /// This command with another placement.
    #[must_use]
    pub fn with_placement(&self, placement: Placement) -> Command {
        Command {
            timing: self.timing,
            placement,
        }
    }

    /// Whether every number is finite.
    #[must_use]
    pub fn is_finite(&self) -> bool {
        self.to_array().iter().all(|v| v.is_finite())
    }
}

impl Command {
    /// The drive a person reads (the leading leg's values, as the sticks set them): "F +2.0 cm
    /// S 7.4/7.4 cm  θ +0.0°  T 0.40 s" (cm, degrees, s; `crate::display`'s rounding).
    #[must_use]
    pub fn drive_text(&self) -> String {
        let p = &self.placement;
        format!(
            "F {:+} cm  S {}/{} cm  θ {:+}°  T {:.2} s",
            Cm(p.forward[0]),
            Cm(p.side[0]),
            Cm(p.side[1]),
            Deg(p.turn[0]),
            self.timing.single_support[0]
        )
    }
}

/// Which parts of a placement changed between two commands (for the reference CP, method.md §3.8).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Change {
    /// A forward step, a turn or a timing changed.
    pub sagittal: bool,
    /// The side step of the swinging leg (or a turn or a timing) changed.
    pub lateral_swing: bool,
    /// Only the side step of the other leg changed.
    pub lateral_other: bool,
}

impl Change {
    /// What changed from `before` to `after` for a step of `swing`.
    #[must_use]
    pub fn between(before: &Command, after: &Command, swing: Side) -> Change {
        let (b, a) = (&before.placement, &after.placement);
        let timing = before.timing != after.timing;
        let turn = b.turn != a.turn;
        let s = swing.index();
        let o = swing.other().index();
        let lateral_swing = timing || turn || b.side[s] != a.side[s];
        Change {
            sagittal: timing || turn || b.forward != a.forward,
            lateral_swing,
            lateral_other: !lateral_swing && b.side[o] != a.side[o],
        }
    }
}

/// This tick's request: walk or stand, and the desired command (SI).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WalkRequest {
    pub walk: bool,
    pub command: Command,
}

/// Limits of what a person may command (gamepad, keyboard, scenario).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CommandLimits {
    /// Largest |F|, m.
    pub max_forward: f64,
    /// S range, m (feet must not collide).
    pub min_side: f64,
    pub max_side: f64,
    /// Largest |θ|, rad.
    pub max_turn: f64,
    /// Single-support duration range, s.
    pub min_single_support: f64,
    pub max_single_support: f64,
    /// Double-support duration range, s.
    pub min_double_support: f64,
    pub max_double_support: f64,
    /// Largest |T_lss − T_rss|, s: how far the two legs' single supports may differ (a limping
    /// gait; docs/stress.md "Script-like drives").
    pub max_single_support_difference: f64,
}

impl CommandLimits {
    /// Checks every limit; the error names the key (`limits.…`).
    pub fn validate(&self) -> Result<(), Invalid> {
        let l = self;
        non_negative("limits.max_forward", l.max_forward)?;
        positive("limits.min_side", l.min_side)?;
        ordered("limits.max_side", l.min_side, l.max_side)?;
        non_negative("limits.max_turn", l.max_turn)?;
        positive("limits.min_single_support", l.min_single_support)?;
        ordered(
            "limits.max_single_support",
            l.min_single_support,
            l.max_single_support,
        )?;
        non_negative("limits.min_double_support", l.min_double_support)?;
        ordered(
            "limits.max_double_support",
            l.min_double_support,
            l.max_double_support,
        )?;
        non_negative(
            "limits.max_single_support_difference",
            l.max_single_support_difference,
        )?;
        Ok(())
    }

    /// The config key that bounds field `i` of [`Command::to_array`] (the maximum's, or the
    /// range's two keys).
    #[must_use]
    pub fn key_of(i: usize) -> &'static str {
        match i {
            0 | 1 => "limits.min_single_support / max_single_support",
            2 | 3 => "limits.min_double_support / max_double_support",
            4 | 5 => "limits.max_forward",
            6 | 7 => "limits.min_side / max_side",
            _ => "limits.max_turn",
        }
    }

    /// `(min, max)` of field `i` of [`Command::to_array`], SI.
    #[must_use]
    pub fn bounds(&self, i: usize) -> (f64, f64) {
        match i {
            0 | 1 => (self.min_single_support, self.max_single_support),
            2 | 3 => (self.min_double_support, self.max_double_support),
            4 | 5 => (-self.max_forward, self.max_forward),
            6 | 7 => (self.min_side, self.max_side),
            _ => (-self.max_turn, self.max_turn),
        }
    }

    /// The first field of `c` outside the limits (a non-finite one is): its index in
    /// [`Command::to_array`] and its value, SI.
    #[must_use]
    pub fn first_outside(&self, c: &Command) -> Option<(usize, f64)> {
        c.to_array().into_iter().enumerate().find(|&(i, v)| {
            let (lo, hi) = self.bounds(i);
            !(v.is_finite() && v >= lo - 1e-12 && v <= hi + 1e-12)
        })
    }

    /// How far apart T_lss and T_rss of `c` are when that is beyond
    /// `max_single_support_difference`, s (`None`: within it).
    #[must_use]
    pub fn single_support_gap(&self, c: &Command) -> Option<f64> {
        let [l, r] = c.timing.single_support;
        let gap = (l - r).abs();
        (gap > self.max_single_support_difference + 1e-12).then_some(gap)
    }

    /// Whether a command respects the limits; the reason names the field.
    pub fn check(&self, c: &Command) -> Result<(), String> {
        if let Some((i, v)) = self.first_outside(c) {
            let (lo, hi) = self.bounds(i);
            return Err(format!(
                "{} = {v} is outside [{lo}, {hi}] (SI units)",
                Command::NAMES[i]
            ));
        }
        match self.single_support_gap(c) {
            Some(gap) => Err(format!(
                "T_lss and T_rss differ by {gap}, more than {} (SI units)",
                self.max_single_support_difference
            )),
            None => Ok(()),
        }
    }

    /// The nearest command within the limits (a non-finite field becomes its minimum; T_rss is
    /// brought within `max_single_support_difference` of T_lss).
    #[must_use]
    pub fn clamp(&self, c: &Command) -> Command {
        let mut v = c.to_array();
        for (i, x) in v.iter_mut().enumerate() {
            let (lo, hi) = self.bounds(i);
            *x = if x.is_finite() { x.clamp(lo, hi) } else { lo };
        }
        let d = self.max_single_support_difference;
        v[1] = v[1].clamp(v[0] - d, v[0] + d);
        Command::from_array(v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A limping command is refused by `check` and clamped to the nearest one: T_rss within
    /// `max_single_support_difference` of T_lss, every other field as the box has it.
    #[test]
    fn the_two_single_supports_are_kept_within_their_difference() {
        let limits = CommandLimits {
            max_forward: 0.09,
            min_side: 0.06,
            max_side: 0.104,
            max_turn: 0.35,
            min_single_support: 0.15,
            max_single_support: 1.0,
            min_double_support: 0.1,
            max_double_support: 1.0,
            max_single_support_difference: 0.1,
        };
        assert!(limits.validate().is_ok());
        let limping =
            Command::from_array([0.15, 0.6, 0.4, 0.4, 0.05, 0.05, 0.074, 0.074, 0.0, 0.0]);
        assert!((limits.single_support_gap(&limping).expect("0.45 s apart") - 0.45).abs() < 1e-12);
        let err = limits.check(&limping).expect_err("limping");
        assert!(err.contains("T_lss and T_rss differ"), "{err}");
        let c = limits.clamp(&limping);
        assert_eq!(c.timing.single_support, [0.15, 0.25]);
        assert_eq!(c.placement, limping.placement);
        assert!(limits.check(&c).is_ok());
        // Within the difference nothing moves; a negative difference is refused.
        let even = Command::from_array([0.4, 0.45, 0.4, 0.4, 0.05, 0.05, 0.074, 0.074, 0.0, 0.0]);
        assert_eq!(limits.clamp(&even), even);
        let bad = CommandLimits {
            max_single_support_difference: -0.1,
            ..limits
        };
        assert!(bad.validate().is_err());
    }

    #[test]
    fn the_command_names_end_with_the_placement_names() {
        assert_eq!(Command::NAMES[4..], Placement::NAMES);
    }

    #[test]
    fn paper_units_convert() {
        let c = Command::from_paper_units([0.4, 0.4, 0.1, 0.1, 4.0, 4.0, 7.4, 7.4, 10.0, 0.0]);
        assert!((c.placement.forward[0] - 0.04).abs() < 1e-15);
        assert!((c.placement.side[1] - 0.074).abs() < 1e-15);
        assert!((c.placement.turn[0] - 10f64.to_radians()).abs() < 1e-15);
        let round = Command::from_array(c.to_array());
        assert_eq!(round, c);
    }

    #[test]
    fn landing_sign_follows_leg() {
        let f = Placement::in_place(0.074);
        assert!((f.landing(Side::Left).y - 0.074).abs() < 1e-15);
        assert!((f.landing(Side::Right).y + 0.074).abs() < 1e-15);
    }
}
