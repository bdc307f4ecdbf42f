//! Real-time ZMP manipulation in closed form (method.md §3.4, the paper's eq. 2–3).
//!
//! From the current nominal state w0 to the desired end state wd of the single support:
//! - sagittal: one constant ZMP `P` held for the remaining time `T`. The quantity (x − P)² − v²
//!   (v = Tc·ẋ) is conserved, so P = (xd² − x0² − vd² + v0²) / (2(xd − x0)) and
//!   T = Tc·ln((ξd − P)/(ξ0 − P)). T is an output: a change in mid-step lengthens or shortens it.
//!   When xd ≈ x0 the formula degenerates (and is ill-conditioned near it: stepping or turning
//!   in place); then T keeps the commanded remaining time and P = (ξd − E·ξ0)/(1 − E),
//!   E = e^{T/Tc} (0 when stepping in place), provided the conserved quantity agrees.
//! - lateral: a step function, q = Q for 0 ≤ t < Tsw and q = −Q for Tsw ≤ t < T. With
//!   E = e^{T/Tc} and z = e^{(T−Tsw)/Tc}: ξd − E·ξ0 = Q(2z − 1 − E) and ηd − η0/E = Q(2/z − 1 − 1/E).
//!   Eliminating Q: 2b·z² + (a(1 + 1/E) − b(1 + E))·z − 2a = 0 with a = ξd − E·ξ0, b = ηd − η0/E.
//!   Roots with 1 ≤ z ≤ E are kept and of those the one with the smallest |Q|.
//!
//! No solution means the command is infeasible from this state: the functions return `None`,
//! never NaN.

use super::lipm::{AxisState, Lipm, PlanarState};

/// Below this |xd − x0| (m) the sagittal formula is treated as degenerate.
const DEGENERATE_DX_M: f64 = 1e-9;
/// A solution must land on the desired state to this precision (m), or it is rejected.
const LANDING_TOLERANCE_M: f64 = 1e-7;

/// A ZMP step function on one axis: `centre + amplitude` for `0 ≤ t < switch_s`, then
/// `centre − amplitude` until `duration_s`. Times from the start of the function, s; positions m.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepFunction {
    pub centre: f64,
    pub amplitude: f64,
    pub switch_s: f64,
    pub duration_s: f64,
}

impl StepFunction {
    /// The ZMP at time `t_s` after the start, m.
    #[must_use]
    pub fn at(&self, t_s: f64) -> f64 {
        if t_s < self.switch_s {
            self.centre + self.amplitude
        } else {
            self.centre - self.amplitude
        }
    }

    /// A ZMP held at `value` for `duration_s`.
    #[must_use]
    pub fn constant(value: f64, duration_s: f64) -> Self {
        Self {
            centre: value,
            amplitude: 0.0,
            switch_s: duration_s,
            duration_s,
        }
    }

    /// The lowest and highest value it takes from `from_s` on, m.
    #[must_use]
    pub fn range_from(&self, from_s: f64) -> [f64; 2] {
        let first = (from_s < self.switch_s).then_some(self.centre + self.amplitude);
        let second = (self.switch_s < self.duration_s).then_some(self.centre - self.amplitude);
        match (first, second) {
            (Some(a), Some(b)) => [a.min(b), a.max(b)],
            (Some(v), None) | (None, Some(v)) => [v, v],
            (None, None) => [self.centre + self.amplitude; 2],
        }
    }

    /// The state after `t_s` seconds (exact, `t_s` may exceed the switch time).
    #[must_use]
    pub fn propagate(&self, lipm: &Lipm, w0: AxisState, t_s: f64) -> AxisState {
        let first = t_s.min(self.switch_s).max(0.0);
        let w = lipm.propagate(w0, self.centre + self.amplitude, first);
        let rest = (t_s - self.switch_s).max(0.0);
        lipm.propagate(w, self.centre - self.amplitude, rest)
    }
}

/// The ZMP functions of one single support in the support foot's frame (the paper's P, Q, T, Tsw).
///
/// The paper's sagittal ZMP is one constant P. A constant ZMP cannot take a COM from rest to rest
/// somewhere else (turning in place asks for exactly that: the periodic turning gait's sagittal
/// state differs from the in-place one by a fraction of a millimetre, both at rest), so when the
/// constant has no solution the sagittal axis uses the lateral kind of step function, P then −P
/// switching at `p_switch_s`, over the commanded remaining time (an extension, docs/decisions.md).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct ZmpPlan {
    /// Sagittal ZMP `P`, m: held for the whole remaining time (the paper), or until `p_switch_s`
    /// and then −P.
    pub p: f64,
    /// Time of the sagittal switch from the manipulation instant, s (= `duration_s` for the
    /// paper's constant P).
    pub p_switch_s: f64,
    /// Lateral ZMP amplitude `Q`, m (y left): `Q` first, then `−Q`.
    pub q: f64,
    /// Remaining single-support time `T`, s.
    pub duration_s: f64,
    /// Time of the lateral switch `Tsw` from the manipulation instant, s.
    pub switch_s: f64,
}

impl ZmpPlan {
    /// The sagittal function.
    #[must_use]
    pub fn sagittal(&self) -> StepFunction {
        StepFunction {
            centre: 0.0,
            amplitude: self.p,
            switch_s: self.p_switch_s,
            duration_s: self.duration_s,
        }
    }

    /// The lateral function.
    #[must_use]
    pub fn lateral(&self) -> StepFunction {
        StepFunction {
            centre: 0.0,
            amplitude: self.q,
            switch_s: self.switch_s,
            duration_s: self.duration_s,
        }
    }

    /// The rest of the plan from `tau0_s` after its manipulation instant, lasting `t_s`: its
    /// switch times counted from then (a switch already past at 0).
    #[must_use]
    pub fn rest_from(&self, tau0_s: f64, t_s: f64) -> ZmpPlan {
        ZmpPlan {
            p: self.p,
            p_switch_s: (self.p_switch_s - tau0_s).clamp(0.0, t_s),
            q: self.q,
            duration_s: t_s,
            switch_s: (self.switch_s - tau0_s).clamp(0.0, t_s),
        }
    }

    /// The ZMP `[x, y]` at `t_s` after the manipulation instant, m.
    #[must_use]
    pub fn zmp_at(&self, t_s: f64) -> [f64; 2] {
        [self.sagittal().at(t_s), self.lateral().at(t_s)]
    }

    /// The nominal state `t_s` after the manipulation instant, from `w0` there (exact).
    #[must_use]
    pub fn propagate(&self, lipm: &Lipm, w0: PlanarState, t_s: f64) -> PlanarState {
        PlanarState {
            x: self.sagittal().propagate(lipm, w0.x, t_s),
            y: self.lateral().propagate(lipm, w0.y, t_s),
        }
    }
}

/// Shortest single support the sagittal closed form may return, s: far below any control period
/// and `feasibility.t_min`, far above where its round-off dominates.
pub const MIN_CLOSED_FORM_T_S: f64 = 1e-3;

/// Sagittal manipulation: `(P, T)` from `w0` to `wd`, or `None` if there is none with `T > 0`.
///
/// The closed form is tried first. When it has no answer or does not land (xd ≈ x0, where it is
/// 0/0 and ill-conditioned: stepping or turning in place, whose sagittal states are millimetres),
/// T keeps `commanded_remaining_s` and P = (ξd − E·ξ0)/(1 − E), which lands exactly when the
/// conserved quantity agrees. Either candidate is used only if it lands on `wd`.
#[must_use]
pub fn solve_sagittal(
    lipm: &Lipm,
    w0: AxisState,
    wd: AxisState,
    commanded_remaining_s: f64,
) -> Option<(f64, f64)> {
    let lands = |p: f64, t: f64| {
        p.is_finite()
            && t.is_finite()
            && t > 0.0
            && StepFunction::constant(p, t)
                .propagate(lipm, w0, t)
                .distance(wd)
                < LANDING_TOLERANCE_M
    };
    let dx = wd.x - w0.x;
    if dx.abs() >= DEGENERATE_DX_M {
        let p = (wd.x * wd.x - w0.x * w0.x - wd.v * wd.v + w0.v * w0.v) / (2.0 * dx);
        let ratio = (wd.cp() - p) / (w0.cp() - p);
        if ratio.is_finite() && ratio > 1.0 {
            let t = lipm.tc() * ratio.ln();
            // A near-degenerate dx gives an exact but absurd answer (P of hundreds of metres for
            // microseconds); below a millisecond it is treated as the degenerate case below.
            if t >= MIN_CLOSED_FORM_T_S && lands(p, t) {
                return Some((p, t));
            }
        }
    }
    let t = commanded_remaining_s;
    if t.is_nan() || t <= 0.0 {
        return None;
    }
    let e = lipm.growth(t);
    let p = (wd.cp() - e * w0.cp()) / (1.0 - e);
    lands(p, t).then_some((p, t))
}

/// A step function of fixed `duration_s` around `centre` (amplitude `+A` then `−A`) that takes the
/// axis from `w0` to `wd`: `(A, switch_s)`, or `None`. The lateral manipulation is this with
/// centre 0; the start and stop double supports use it around the feet's midpoint.
#[must_use]
pub fn solve_step_function(
    lipm: &Lipm,
    w0: AxisState,
    wd: AxisState,
    centre: f64,
    duration_s: f64,
) -> Option<StepFunction> {
    if !(duration_s > 0.0 && duration_s.is_finite()) {
        return None;
    }
    let shift = AxisState::new(centre, 0.0);
    let (w0r, wdr) = (w0 - shift, wd - shift);
    let e = lipm.growth(duration_s);
    let a = wdr.cp() - e * w0r.cp();
    let b = wdr.eta() - w0r.eta() / e;
    let scale = 1e-12 * (1.0 + w0r.x.abs() + w0r.v.abs() + wdr.x.abs() + wdr.v.abs());
    let build = |amplitude: f64, z: f64| StepFunction {
        centre,
        amplitude,
        switch_s: (duration_s - lipm.tc() * z.ln()).clamp(0.0, duration_s),
        duration_s,
    };
    let candidate = if a.abs() < scale * e && b.abs() < scale {
        Some(build(0.0, e.sqrt()))
    } else {
        lateral_roots(a, b, e)
            .into_iter()
            .flatten()
            .filter_map(|z| amplitude_for(a, b, e, z).map(|q| (q, z)))
            .min_by(|l, r| l.0.abs().total_cmp(&r.0.abs()))
            .map(|(q, z)| build(q, z))
    }?;
    let lands = candidate.propagate(lipm, w0, duration_s);
    (lands.distance(wd) < LANDING_TOLERANCE_M).then_some(candidate)
}

/// Roots z in [1, E] of 2b·z² + (a(1 + 1/E) − b(1 + E))·z − 2a = 0.
fn lateral_roots(a: f64, b: f64, e: f64) -> [Option<f64>; 2] {
    let qa = 2.0 * b;
    let qb = a * (1.0 + 1.0 / e) - b * (1.0 + e);
    let qc = -2.0 * a;
    let in_range = |z: f64| {
        let tol = 1e-12 * e;
        (z.is_finite() && z >= 1.0 - tol && z <= e + tol).then(|| z.clamp(1.0, e))
    };
    if qa.abs() <= 1e-14 * qb.abs().max(qc.abs()) {
        return [(qb != 0.0).then(|| -qc / qb).and_then(in_range), None];
    }
    let disc = qb * qb - 4.0 * qa * qc;
    if disc < 0.0 {
        return [None, None];
    }
    // Numerically stable pair of roots.
    let k = -0.5 * (qb + qb.signum() * disc.sqrt());
    let z1 = if k != 0.0 { Some(k / qa) } else { None };
    let z2 = if k != 0.0 { Some(qc / k) } else { None };
    [z1.and_then(in_range), z2.and_then(in_range)]
}

/// Q from either equation, using the better-conditioned one.
fn amplitude_for(a: f64, b: f64, e: f64, z: f64) -> Option<f64> {
    let d1 = 2.0 * z - 1.0 - e;
    let d2 = 2.0 / z - 1.0 - 1.0 / e;
    let q = if d1.abs() / e >= d2.abs() {
        a / d1
    } else {
        b / d2
    };
    q.is_finite().then_some(q)
}

/// The whole manipulation: sagittal first (it fixes T), then lateral with that T. When no constant
/// P exists the sagittal axis takes a step function over the commanded remaining time.
#[must_use]
pub fn manipulate(
    lipm: &Lipm,
    w0: PlanarState,
    wd: PlanarState,
    commanded_remaining_s: f64,
) -> Option<ZmpPlan> {
    let (p, p_switch_s, duration_s) = match solve_sagittal(lipm, w0.x, wd.x, commanded_remaining_s)
    {
        Some((p, t)) => (p, t, t),
        None => {
            let f = solve_step_function(lipm, w0.x, wd.x, 0.0, commanded_remaining_s)?;
            (f.amplitude, f.switch_s, commanded_remaining_s)
        }
    };
    let lateral = solve_step_function(lipm, w0.y, wd.y, 0.0, duration_s)?;
    Some(ZmpPlan {
        p,
        p_switch_s,
        q: lateral.amplitude,
        duration_s,
        switch_s: lateral.switch_s,
    })
}
