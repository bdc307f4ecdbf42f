//! Foot CoP control by ankle damping (an extension of method.md §3.9; Kajita et al., "Biped walking
//! stabilization based on linear inverted pendulum tracking", IROS 2010, §III-C "foot damping
//! control").
//!
//! The ZMP controller of method.md §3.9 moves the ZMP through the COM, which is slow: the COM is heavy
//! and the servos are soft. Under a position-controlled ankle on flat ground a small tilt of the
//! commanded sole turns into ankle torque (the ground keeps the sole flat, the servo pushes), and
//! ankle torque is what moves the centre of pressure under a foot, within one control period.
//! So the support foot's commanded sole is tilted by δ so that its measured CoP c follows the
//! desired ZMP p_d (clipped to a rectangle inside the FSRs, so that no corner of the sole is
//! asked to lift):
//!
//!   δ̇_pitch =  F_z·(p_d,x − c_x)/D − δ_pitch/T_a,
//!   δ̇_roll  = −F_z·(p_d,y − c_y)/D − δ_roll/T_a,
//!
//! foot frame (x along the foot, y left; the tilt is a rotation of the sole about its own y and x
//! axes: positive pitch presses the toe, positive roll presses the right edge), F_z the foot's
//! load (N), D a damping (N·m·s/rad): a torque error F_z·e of 1 N·m tilts the sole at 1/D rad/s.
//! The CoP then settles with a time constant of about D/K, K the ankle servo's stiffness
//! (N·m/rad). The swing foot returns its tilt to zero with time constant T_r, so that it lands
//! flat; standing (and `--stabilizer none`) sets both tilts to zero at once
//! ([`AnkleDamping::reset`]). The tilt is bounded.
//!
//! In double support (and while starting and stopping) the total ZMP is the COM's business
//! (the load moves between the feet), but each foot can still be tipped by the other: with both
//! feet held by friction, the legs press them apart, and the foot that is about to support
//! stands on its outer edge when its single support begins (measured on scenario 1: 30–35
//! single-support ticks with an FSR at 0, all in the first 15 ms of a single support). So each
//! loaded foot runs the same law with `desired` = its own CoP clipped `double_support_margin_m`
//! inside its FSR rectangle ([`AnkleDamping::guard_edges`]): no error while the CoP is inside,
//! so the tilt only leaks (T_a: a single-support tilt carries over smoothly instead of snapping
//! back at T_r, which measured 0.1 mm worse in CP RMS and 1.7 mm in CP max on scenario 1), and
//! a tilt that walks the CoP back when it reaches an edge. An extension of ours, not in Kajita
//! et al.

use serde::{Deserialize, Serialize};

/// Gains of the ankle damping control.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AnkleDampingGains {
    /// D, N·m·s/rad; 0 turns the control off.
    pub damping_nms_per_rad: f64,
    /// T_a: leak of the tilt while it is active, s.
    pub leak_time_s: f64,
    /// T_r: return of the tilt to zero while inactive, s.
    pub return_time_s: f64,
    /// Largest tilt about each axis, rad.
    pub bound_rad: f64,
    /// The desired CoP is kept this far inside the rectangle of the foot's FSRs, m.
    pub margin_m: f64,
    /// In double support each loaded foot's CoP is kept this far inside its FSR rectangle (and
    /// left alone within it), m; see the module doc.
    pub double_support_margin_m: f64,
}

/// The tilt of one sole, rad: rotation about the sole's x axis (roll) and y axis (pitch).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SoleTilt {
    pub roll: f64,
    pub pitch: f64,
}

/// What the active foot's control is given this period, foot frame, m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CopTracking {
    /// Desired CoP (p_d in the foot frame), m.
    pub desired: [f64; 2],
    /// Measured CoP, m.
    pub measured: [f64; 2],
    /// Load on the foot, N.
    pub load_n: f64,
}

/// The tilt of each sole `[left, right]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AnkleDamping {
    gains: AnkleDampingGains,
    tilt: [SoleTilt; 2],
}

impl AnkleDamping {
    #[must_use]
    pub fn new(gains: AnkleDampingGains) -> Self {
        Self {
            gains,
            tilt: [SoleTilt::default(); 2],
        }
    }

    /// The desired CoP for a foot whose FSRs span `fsr_rect` `[x_min, x_max, y_min, y_max]`
    /// (foot frame, m): `desired` kept `margin_m` inside it.
    #[must_use]
    pub fn clip_desired(&self, desired: [f64; 2], fsr_rect: [f64; 4]) -> [f64; 2] {
        clip_inside(desired, fsr_rect, self.gains.margin_m)
    }

    /// The desired CoP of a loaded foot in double support (the edge guard): its `measured` CoP
    /// kept `double_support_margin_m` inside `fsr_rect` (foot frame, m).
    #[must_use]
    pub fn guard_edges(&self, measured: [f64; 2], fsr_rect: [f64; 4]) -> [f64; 2] {
        clip_inside(measured, fsr_rect, self.gains.double_support_margin_m)
    }

    /// One period: `tracking[i]` is `Some` for a foot whose CoP is controlled (the single
    /// support foot, or a loaded foot in double support, with a measured CoP), `None` for a foot
    /// whose tilt returns to zero.
    pub fn update(&mut self, tracking: [Option<CopTracking>; 2], dt_s: f64) -> [SoleTilt; 2] {
        let g = self.gains;
        for (tilt, track) in self.tilt.iter_mut().zip(tracking) {
            match track {
                Some(t) if g.damping_nms_per_rad > 0.0 => {
                    let ex = t.desired[0] - t.measured[0];
                    let ey = t.desired[1] - t.measured[1];
                    let leak = g.leak_time_s.max(dt_s);
                    let pitch_rate = t.load_n * ex / g.damping_nms_per_rad - tilt.pitch / leak;
                    let roll_rate = -t.load_n * ey / g.damping_nms_per_rad - tilt.roll / leak;
                    tilt.pitch = (tilt.pitch + pitch_rate * dt_s).clamp(-g.bound_rad, g.bound_rad);
                    tilt.roll = (tilt.roll + roll_rate * dt_s).clamp(-g.bound_rad, g.bound_rad);
                }
                _ => {
                    let k = (-dt_s / g.return_time_s.max(dt_s)).exp();
                    tilt.pitch *= k;
                    tilt.roll *= k;
                }
            }
        }
        self.tilt
    }

    /// Both tilts to zero at once.
    pub fn reset(&mut self) {
        self.tilt = [SoleTilt::default(); 2];
    }

    /// The tilts now in force.
    #[must_use]
    pub fn tilt(&self) -> [SoleTilt; 2] {
        self.tilt
    }
}

/// `p` clamped `margin` inside `rect` `[x_min, x_max, y_min, y_max]` per axis (the rectangle's
/// middle on an axis too short for the margin).
fn clip_inside(p: [f64; 2], rect: [f64; 4], margin: f64) -> [f64; 2] {
    let m = margin;
    let clamp = |v: f64, lo: f64, hi: f64| {
        if lo + m <= hi - m {
            v.clamp(lo + m, hi - m)
        } else {
            0.5 * (lo + hi)
        }
    };
    [clamp(p[0], rect[0], rect[1]), clamp(p[1], rect[2], rect[3])]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gains() -> AnkleDampingGains {
        AnkleDampingGains {
            damping_nms_per_rad: 1.0,
            leak_time_s: 1.0,
            return_time_s: 0.1,
            bound_rad: 0.1,
            margin_m: 0.005,
            double_support_margin_m: 0.002,
        }
    }

    #[test]
    fn a_cop_behind_the_desired_one_presses_the_toe_and_a_cop_left_of_it_the_right_edge() {
        let mut a = AnkleDamping::new(gains());
        let track = CopTracking {
            desired: [0.01, 0.0],
            measured: [0.0, 0.01],
            load_n: 20.0,
        };
        let t = a.update([Some(track), None], 0.005);
        // 20 N · 1 cm / 1 N·m·s/rad = 0.2 rad/s for 5 ms.
        assert!((t[0].pitch - 0.001).abs() < 1e-12, "{t:?}");
        assert!((t[0].roll - 0.001).abs() < 1e-12, "{t:?}");
        assert_eq!(t[1], SoleTilt::default());
    }

    #[test]
    fn the_tilt_is_bounded_and_returns_to_zero_when_released() {
        let mut a = AnkleDamping::new(gains());
        let track = CopTracking {
            desired: [0.03, -0.03],
            measured: [-0.03, 0.03],
            load_n: 30.0,
        };
        for _ in 0..200 {
            a.update([None, Some(track)], 0.005);
        }
        let t = a.tilt()[1];
        assert!((t.pitch - 0.1).abs() < 1e-12 && (t.roll - 0.1).abs() < 1e-12);
        // 0.5 s at a 0.1 s return: e^-5 of it is left.
        for _ in 0..100 {
            a.update([None, None], 0.005);
        }
        let t = a.tilt()[1];
        assert!(t.pitch.abs() < 0.1 * 0.0068 && t.pitch > 0.0, "{t:?}");
    }

    #[test]
    fn the_edge_guard_leaves_a_cop_inside_alone_and_walks_one_at_an_edge_back() {
        let mut a = AnkleDamping::new(gains());
        let rect = [-0.047, 0.045, -0.016, 0.038];
        let inside = [0.01, 0.03];
        assert_eq!(a.guard_edges(inside, rect), inside);
        let track = |measured| CopTracking {
            desired: a.guard_edges(measured, rect),
            measured,
            load_n: 20.0,
        };
        // On the outer (left, +y) edge of a left foot and at its heel: 2 mm inside each.
        let edge = [-0.047, 0.038];
        assert_eq!(track(edge).desired, [-0.045, 0.036]);
        let t = a.update([Some(track(edge)), Some(track(inside))], 0.005);
        // The CoP is behind and left of where it should be: press the toe and the right edge.
        assert!(t[0].pitch > 0.0 && t[0].roll > 0.0, "{t:?}");
        assert_eq!(t[1], SoleTilt::default());
    }

    #[test]
    fn the_desired_cop_stays_inside_the_fsrs() {
        let a = AnkleDamping::new(gains());
        let rect = [-0.047, 0.045, -0.016, 0.038];
        assert_eq!(a.clip_desired([0.1, -0.1], rect), [0.04, -0.011]);
        assert_eq!(a.clip_desired([0.0, 0.01], rect), [0.0, 0.01]);
    }
}
