//! Swing-leg momentum feedforward (an extension beyond the paper; config `gait.swing_momentum_gain`,
//! 0 = off).
//!
//! The method puts the whole-body COM on the LIPM's path (method.md §3.9–3.10), which makes the
//! ZMP the planned one only if the body's angular momentum about its COM stays constant. A swing
//! leg does not keep it: the foot accelerates low under the COM while the torso, to keep the COM
//! on its path, moves the other way high above it. With the swing foot's horizontal acceleration
//! a_s, the ground's centre of pressure moves by about κ·a_s (in the direction of a_s), with
//! κ = m_s·h/(M·g), m_s the leg mass that moves with the foot and h the height between it and
//! the torso's COM. On the DARwIn-OP that is 2–3 cm in the descent of an 8 cm step, where the
//! foot brakes: the measured ZMP reaches the support heel (docs/stress.md "Where the misses are").
//!
//! The feedforward moves the commanded COM by δ so that the ZMP of the LIPM plus the leg's share
//! is the planned one: δ − Tc²·δ̈ = −κ·a_s. Its bounded solution is a two-sided exponential
//! smoothing of the feet's paths u_f (world, m):
//!
//!   δ(t) = k · Σ_f (u_f(t) − ū_f(t)),  ū_f(t) = 1/(2Tc) ∫ e^{−|t−s|/Tc} u_f(s) ds,  k = κ/Tc²,
//!
//! (integrate κ·ü by parts against the kernel, whose Tc²·G″ = G − δ_Dirac). The past half of ū
//! is a first-order filter of the feet's positions; the future half follows the swing foot's
//! quintic to its target and holds it there (a foot at rest for ever has u − ū = 0). The next
//! swing, which the preview cannot know yet, is left out: it starts a double support later and
//! weighs e^{−T_ds/Tc}. This is the three-mass model's correction (Shimmyo, Sato and Ohnishi,
//! "Biped walking pattern generation by using preview control based on three-mass model",
//! IEEE Trans. Ind. Electron. 60(11), 2013) in the closed form of the LIPM's own kernel.
//!
//! δ is an intentional offset of the COM from the LIPM's: the CP feedback subtracts it (and its
//! rate, δ + Tc·δ̇) from the measured CP, so that it does not undo it. The step adjustment (off by
//! default) is given the measured CP as it is, which is how it was measured with this on.

use super::swing::{Kinematic, Quintic};
use crate::Side;

/// A swing in the walker's preview ([`super::walker::Walker::swing_preview`]): foot `side`
/// leaves its pose `start_s` from now and follows x(τ), y(τ) (world, m) for `duration_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SwingSegment {
    pub side: Side,
    pub start_s: f64,
    pub duration_s: f64,
    pub x: Quintic,
    pub y: Quintic,
}

impl SwingSegment {
    /// The horizontal position `tau_s` from now (before the segment: its start; after: its end).
    #[must_use]
    pub fn at(&self, tau_s: f64) -> [f64; 2] {
        let t = (tau_s - self.start_s).clamp(0.0, self.duration_s);
        [self.x.at(t).p, self.y.at(t).p]
    }
}

/// Sampling step of the preview integral, s.
const PREVIEW_STEP_S: f64 = 0.002;

/// The feedforward's state: the past half of each foot's smoothing, the ideal offset and what
/// absorbs its jumps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SwingMomentum {
    /// k = κ/Tc², unitless (0 turns it off).
    gain: f64,
    /// The single-support durations over which the gain ramps from 0 to k, s ([`Self::update`]).
    ramp_s: [f64; 2],
    /// Tc = √(Zc/g), s.
    tc: f64,
    /// 1/(2Tc) ∫_{−∞}^{t} e^{−(t−s)/Tc} u_f(s) ds per foot, world, m; `None` before the first
    /// update (then the feet are taken as at rest for ever before).
    past: Option<[[f64; 2]; 2]>,
    /// The feet's positions at the last update, world, m.
    last_feet: [[f64; 2]; 2],
    /// δ* and its first two derivatives at the last update (m, m/s, m/s²): the offset the
    /// preview asks for.
    ideal: [[f64; 3]; 2],
    /// j: where the commanded offset departs from δ* after a jump of the preview, m.
    jump: [f64; 2],
}

impl SwingMomentum {
    /// A feedforward with gain `gain` (k = κ/Tc²) for a LIPM of time constant `tc_s`, ramped in
    /// over the single-support durations `ramp_s` (`[0, 0]`: the whole gain for any step).
    #[must_use]
    pub fn new(gain: f64, ramp_s: [f64; 2], tc_s: f64) -> Self {
        Self {
            gain,
            ramp_s,
            tc: tc_s,
            past: None,
            last_feet: [[0.0; 2]; 2],
            ideal: [[0.0; 3]; 2],
            jump: [0.0; 2],
        }
    }

    /// Forgets the feet's past (the next update takes them as at rest before): at a start.
    pub fn reset(&mut self) {
        self.past = None;
        self.ideal = [[0.0; 3]; 2];
        self.jump = [0.0; 2];
    }

    /// δ = δ* + j, the COM offset, world, m.
    #[must_use]
    pub fn offset(&self) -> [f64; 2] {
        [0, 1].map(|i| self.ideal[i][0] + self.jump[i])
    }

    /// What the offset adds to the COM's capture point, δ* + Tc·δ̇*, world, m (j, the LIPM's
    /// stable mode, adds none).
    #[must_use]
    pub fn cp_offset(&self) -> [f64; 2] {
        [0, 1].map(|i| self.ideal[i][0] + self.tc * self.ideal[i][1])
    }

    /// Advances by `dt_s` with the feet now at `feet` (world, per [`Side::index`], per axis: the
    /// position, velocity and acceleration) and the swings ahead (at most one per foot), the
    /// first of which lasts `single_support_s` in all. Returns δ.
    ///
    /// The gain is k for single supports of `ramp_s[1]` and longer, 0 for `ramp_s[0]` and
    /// shorter, linear between: a named simplification of the legs' bandwidth. The MX-28 legs do
    /// not give a short swing the acceleration its quintic plans (a 0.15 s backward step plans
    /// 15 m/s², about 4 cm of ZMP by κ, and moves the measured ZMP far less), so the full
    /// feedforward over-corrects there (docs/stress.md "Swing legs' momentum").
    ///
    /// When the preview changes (a new target or time for the swing, a new command), δ* jumps.
    /// The commanded offset does not: the jump goes into j, which then decays as e^{−t/Tc}, the
    /// LIPM's stable mode, whose ZMP (j − Tc²·j̈) and CP (j + Tc·j̇) are both zero. So the
    /// cancellation holds from the jump on, and only the COM's path differs for a while.
    pub fn update(
        &mut self,
        feet: [[Kinematic; 2]; 2],
        swings: &[Option<SwingSegment>; 2],
        single_support_s: f64,
        dt_s: f64,
    ) -> [f64; 2] {
        if self.gain == 0.0 {
            return self.offset();
        }
        let [short, long] = self.ramp_s;
        let share = if long > short {
            ((single_support_s - short) / (long - short)).clamp(0.0, 1.0)
        } else {
            1.0
        };
        let (tc, k) = (self.tc, self.gain * share);
        let pos = feet.map(|f| f.map(|c| c.p));
        let past = match self.past {
            None => pos.map(|u| u.map(|c| 0.5 * c)),
            Some(past) => {
                // Exact for a foot moving linearly over the period.
                let a = (-dt_s / tc).exp();
                let w = 0.5 * (1.0 - a);
                let mut next = past;
                for f in 0..2 {
                    for i in 0..2 {
                        let mean = 0.5 * (self.last_feet[f][i] + pos[f][i]);
                        next[f][i] = a * past[f][i] + w * mean;
                    }
                }
                next
            }
        };
        let first = self.past.is_none();
        self.past = Some(past);
        self.last_feet = pos;
        // δ* = k Σ (u − P − F); δ̇* = k Σ (u̇ − (F − P)/Tc); δ̈* = (δ* + k·Tc²·Σ ü)/Tc².
        let mut ideal = [[0.0; 3]; 2];
        for side in Side::BOTH {
            let f = side.index();
            let future = match swings.iter().flatten().find(|s| s.side == side) {
                Some(s) => future_half(s, tc),
                None => pos[f].map(|c| 0.5 * c),
            };
            for i in 0..2 {
                ideal[i][0] += k * (pos[f][i] - past[f][i] - future[i]);
                ideal[i][1] += k * (feet[f][i].v - (future[i] - past[f][i]) / tc);
                ideal[i][2] += k * feet[f][i].a;
            }
        }
        for axis in &mut ideal {
            axis[2] = (axis[0] + tc * tc * axis[2]) / (tc * tc);
        }
        let decay = (-dt_s / tc).exp();
        for ((jump, [d, v, a]), now) in self.jump.iter_mut().zip(self.ideal).zip(ideal) {
            let predicted = d + v * dt_s + 0.5 * a * dt_s * dt_s;
            *jump = if first {
                0.0
            } else {
                decay * *jump + predicted - now[0]
            };
        }
        self.ideal = ideal;
        self.offset()
    }
}

/// 1/(2Tc) ∫_t^∞ e^{−(s−t)/Tc} u(s) ds for a foot that swings along `s` and rests before and
/// after it (trapezoids of [`PREVIEW_STEP_S`] at most), world, m.
fn future_half(s: &SwingSegment, tc: f64) -> [f64; 2] {
    let end = (s.start_s + s.duration_s).max(0.0);
    let n = ((end / PREVIEW_STEP_S).ceil() as usize).max(1);
    let h = end / n as f64;
    let mut sum = [0.0; 2];
    for k in 0..=n {
        let tau = k as f64 * h;
        let w = if k == 0 || k == n { 0.5 } else { 1.0 } * h * (-tau / tc).exp() / (2.0 * tc);
        let u = s.at(tau);
        sum[0] += w * u[0];
        sum[1] += w * u[1];
    }
    let tail = 0.5 * (-end / tc).exp();
    let last = s.at(end);
    [sum[0] + tail * last[0], sum[1] + tail * last[1]]
}

#[cfg(test)]
mod tests {
    use super::*;

    const TC: f64 = 0.139;
    const DT: f64 = 0.005;

    const fn rest(p: f64) -> Kinematic {
        Kinematic::rest(p)
    }

    fn at_rest(feet: [[f64; 2]; 2]) -> [[Kinematic; 2]; 2] {
        feet.map(|f| f.map(rest))
    }

    #[test]
    fn feet_at_rest_ask_for_no_offset() {
        let mut m = SwingMomentum::new(0.1, [0.0; 2], TC);
        for _ in 0..100 {
            let d = m.update(at_rest([[0.1, 0.04], [0.0, -0.04]]), &[None, None], 0.4, DT);
            assert!(d[0].abs() < 1e-12 && d[1].abs() < 1e-12, "{d:?}");
        }
        assert_eq!(
            SwingMomentum::new(0.0, [0.0; 2], TC).update(
                at_rest([[1.0; 2]; 2]),
                &[None, None],
                0.4,
                DT
            ),
            [0.0; 2]
        );
    }

    /// The gain ramps in with the single support's duration: none for a short swing, half of
    /// it halfway up the ramp (δ is linear in k), all of it past the ramp.
    #[test]
    fn short_swings_get_the_ramped_gain() {
        let seg = SwingSegment {
            side: Side::Left,
            start_s: 0.0,
            duration_s: 0.3,
            x: Quintic::new(rest(-0.05), rest(0.05), 0.3),
            y: Quintic::new(rest(0.05), rest(0.05), 0.3),
        };
        let feet = at_rest([[-0.05, 0.05], [0.0, -0.05]]);
        let offset = |single_support_s| {
            let mut m = SwingMomentum::new(0.2, [0.2, 0.4], TC);
            m.update(feet, &[Some(seg), None], single_support_s, DT)[0]
        };
        assert_eq!(offset(0.15), 0.0);
        let (half, full) = (offset(0.3), offset(0.5));
        assert!(full.abs() > 1e-4, "{full}");
        assert!((half - 0.5 * full).abs() < 1e-12, "{half} {full}");
        assert_eq!(full, offset(0.4));
    }

    /// Along a whole swing, δ − Tc²·δ̈ is −κ·a_s (k = κ/Tc²): the ZMP the offset adds cancels the
    /// swing foot's share, checked by finite differences of δ against the quintic's acceleration.
    #[test]
    fn the_offset_cancels_the_swing_feet_share_of_the_zmp() {
        let k = 0.1;
        let mut m = SwingMomentum::new(k, [0.0; 2], TC);
        let swing_s = 0.4;
        let path = Quintic::new(rest(-0.08), rest(0.08), swing_s);
        let mut deltas = Vec::new();
        let mut accel = Vec::new();
        // 1 s at rest, the swing, 1 s at rest.
        let n_swing = (swing_s / DT).round() as usize;
        for tick in 0..(400 + n_swing) {
            let t_swing = (tick as f64 - 200.0) * DT;
            // The walker previews a swing from a step before it (here 0.6 s, 4.3·Tc).
            let (x, preview) = if (0.0..swing_s).contains(&t_swing) {
                let rem = swing_s - t_swing;
                let now = path.at(t_swing);
                let p = SwingSegment {
                    side: Side::Left,
                    start_s: 0.0,
                    duration_s: rem,
                    x: Quintic::new(now, rest(0.08), rem),
                    y: Quintic::new(rest(0.05), rest(0.05), rem),
                };
                (now, Some(p))
            } else if (-0.6..0.0).contains(&t_swing) {
                let p = SwingSegment {
                    side: Side::Left,
                    start_s: -t_swing,
                    duration_s: swing_s,
                    x: path,
                    y: Quintic::new(rest(0.05), rest(0.05), swing_s),
                };
                (rest(-0.08), Some(p))
            } else if t_swing < 0.0 {
                (rest(-0.08), None)
            } else {
                (rest(0.08), None)
            };
            let feet = [[x, rest(0.05)], [rest(0.0), rest(-0.05)]];
            deltas.push(m.update(feet, &[preview, None], swing_s, DT)[0]);
            accel.push(x.a);
        }
        let mut worst: f64 = 0.0;
        let mut peak: f64 = 0.0;
        // The preview appears at tick 80: the offset bends there (new knowledge, absorbed in
        // position but not in slope) and the check starts after it.
        for i in (1..deltas.len() - 1).filter(|i| i.abs_diff(80) > 2) {
            let dd = (deltas[i + 1] - 2.0 * deltas[i] + deltas[i - 1]) / (DT * DT);
            let residual = deltas[i] - TC * TC * dd + k * TC * TC * accel[i];
            worst = worst.max(residual.abs());
            peak = peak.max((k * TC * TC * accel[i]).abs());
        }
        assert!(peak > 1e-3, "the swing asks for {peak} m");
        assert!(worst < 0.05 * peak, "residual {worst} m against {peak} m");
        // At rest again the offset dies away.
        assert!(deltas.last().is_some_and(|d| d.abs() < 1e-4 * 0.08));
    }

    /// A swing cut short in its middle (the remaining 0.2 s to 0.1 s, as a mid-step change
    /// does) makes the preview jump: the commanded offset stays continuous, and the cancellation
    /// holds again from the next periods on.
    #[test]
    fn a_swing_retimed_in_its_middle_moves_the_offset_smoothly() {
        let k = 0.15;
        let mut m = SwingMomentum::new(k, [0.0; 2], TC);
        let mut foot = rest(-0.06);
        let target = rest(0.06);
        let (mut deltas, mut accel) = (Vec::new(), Vec::new());
        // Landing time from the swing's start: 0.4 s, then 0.3 s from 0.2 s on.
        let land = |t: f64| if t < 0.2 { 0.4 } else { 0.3 };
        for tick in 0..400 {
            let t = (tick as f64 - 150.0) * DT;
            let preview = if t < 0.0 {
                Some(SwingSegment {
                    side: Side::Right,
                    start_s: -t,
                    duration_s: 0.4,
                    x: Quintic::new(foot, target, 0.4),
                    y: Quintic::new(rest(-0.05), rest(-0.05), 0.4),
                })
            } else if t < land(t) - 1e-9 {
                let rem = land(t) - t;
                Some(SwingSegment {
                    side: Side::Right,
                    start_s: 0.0,
                    duration_s: rem,
                    x: Quintic::new(foot, target, rem),
                    y: Quintic::new(rest(-0.05), rest(-0.05), rem),
                })
            } else {
                foot = target;
                None
            };
            let feet = [[rest(0.0), rest(0.05)], [foot, rest(-0.05)]];
            deltas.push(m.update(feet, &[None, preview], 0.4, DT)[0]);
            accel.push(foot.a);
            // The foot moves along the preview's quintic for the next period.
            if let Some(p) = preview.filter(|p| p.start_s == 0.0) {
                foot = p.x.at(DT);
            }
        }
        let jump_tick = 150 + 40;
        let steps: Vec<f64> = deltas.windows(2).map(|w| (w[1] - w[0]).abs()).collect();
        let smooth = steps[..jump_tick - 2]
            .iter()
            .chain(&steps[jump_tick + 2..])
            .fold(0.0_f64, |a, &b| a.max(b));
        assert!(
            steps[jump_tick - 1].max(steps[jump_tick]) < 2.0 * smooth,
            "the offset moved {} m at the change, {smooth} m at most elsewhere",
            steps[jump_tick - 1].max(steps[jump_tick])
        );
        let (mut worst, mut peak) = (0.0_f64, 0.0_f64);
        for i in (1..deltas.len() - 1).filter(|i| i.abs_diff(jump_tick) > 2) {
            let dd = (deltas[i + 1] - 2.0 * deltas[i] + deltas[i - 1]) / (DT * DT);
            worst = worst.max((deltas[i] - TC * TC * dd + k * TC * TC * accel[i]).abs());
            peak = peak.max((k * TC * TC * accel[i]).abs());
        }
        assert!(worst < 0.05 * peak, "residual {worst} m against {peak} m");
    }
}
