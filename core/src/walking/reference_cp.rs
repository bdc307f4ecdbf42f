//! The reference capture point (method.md §3.8).
//!
//! Single support (the paper's eq. 8–10): from a manipulation instant t_m,
//! ξ_ref(t) = e^{(t−t_m)/Tc}·ξ0 + (1 − e^{(t−t_m)/Tc})·p_m with the modifiable ZMP p_m.
//! Double support (eq. 11–12): a cubic from (ξ_ref, ξ̇_ref) at the end of single support to the CP
//! of the nominal COM at the end of double support, where ξ̇ = ẋ (constant velocity).
//! The *exact* reference is the CP of the nominal trajectory itself, step function included.
//!
//! Decisions where the paper is silent (also in docs/decisions.md):
//! - ξ0 is the nominal CP at the start of a single support (where the double-support cubic ends
//!   on it, so the reference is continuous). At a mid-step manipulation ξ0 is the nominal CP too
//!   ([`ReferenceAnchor::Nominal`], method.md §3.8's text): the reference is open loop from ξ0, so any
//!   offset from the nominal CP at t_m grows by e^{T/Tc} over the remaining time T, 50–1000× for
//!   the 0.55–1.0 s a mid-step change can re-plan; anchored on its own current value
//!   ([`ReferenceAnchor::Reference`], this project's earlier choice) the reference has no jump at
//!   t_m but carries the approximation's error of every earlier manipulation of the step into
//!   the next, and with the paper's p_m driving with sudden changes made the robot fall
//!   (docs/stress.md; with the landing p_m below both anchors measure the same).
//! - p_m ([`ReferenceZmp::Landing`], the default): the one constant ZMP that takes ξ0 to the
//!   nominal CP at the landing, p_m = (ξ_nom(T) − E·ξ0)/(1 − E), E = e^{T/Tc}: eq. 8's form with
//!   p_m chosen so that the reference meets the plan where the swing foot lands. On the sagittal
//!   axis it is P itself (the nominal ZMP is the constant P); laterally it is the constant that
//!   has the step function Q, −Q's effect at T. The paper's choice, [`ReferenceZmp::Changed`]:
//! - p_m = (P, ·) if a forward step, a turn or a timing changed from the previously applied
//!   command, else 0; p_m = (·, Q) if the swinging leg's side step (or a turn or a timing) changed
//!   — Q is the ZMP that acts first, the one that moves this step's CP — or (·, −Q) if only the
//!   other leg's side step changed — −Q is the ZMP that acts last, the one that prepares the next
//!   step — else 0.

use serde::{Deserialize, Serialize};

use super::command::Change;
use super::manipulation::ZmpPlan;

/// Which reference CP the tracker follows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ReferenceMode {
    /// The paper's constant-p_m approximation in single support (eq. 8–10).
    #[default]
    Paper,
    /// The CP of the nominal trajectory itself.
    Exact,
}

/// Where the paper reference restarts at a mid-step manipulation (`gait.reference_anchor`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ReferenceAnchor {
    /// ξ0 = the nominal CP at t_m (method.md §3.8): the reference may jump by the approximation's
    /// error at t_m, and it never drifts from the plan by more than one manipulation's error.
    #[default]
    Nominal,
    /// ξ0 = the reference's own value at t_m: continuous. With the paper's p_m the open-loop
    /// errors of every manipulation accumulate; with [`ReferenceZmp::Landing`] the start error
    /// decays to 0 by the landing, as (e^{t/Tc} − E)/(1 − E).
    Reference,
}

/// How p_m is chosen (`gait.reference_zmp`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ReferenceZmp {
    /// The constant ZMP that takes ξ0 to the nominal CP at the landing.
    #[default]
    Landing,
    /// The paper's: P, Q or −Q by what changed from the previous command, else 0 (method.md §3.8).
    /// After a change the next single supports start off the periodic gait with P, Q ≠ 0 and
    /// p_m = 0, so the reference leaves the plan by P·(e^{T/Tc} − 1) at the landing.
    Changed,
}

/// The p_m of [`ReferenceZmp::Landing`]: the constant ZMP that takes ξ0 to `xi_end` in `t_s`
/// (eq. 8 solved for p_m), m. For `t_s` → 0 (no time left) it is `zmp_now`.
#[must_use]
pub fn landing_zmp(
    tc: f64,
    xi0: [f64; 2],
    xi_end: [f64; 2],
    t_s: f64,
    zmp_now: [f64; 2],
) -> [f64; 2] {
    let e = (t_s / tc).exp();
    if e - 1.0 < 1e-9 {
        return zmp_now;
    }
    [
        (xi_end[0] - e * xi0[0]) / (1.0 - e),
        (xi_end[1] - e * xi0[1]) / (1.0 - e),
    ]
}

/// The modifiable ZMP p_m of method.md §3.8 for a plan and what changed, support foot frame, m.
#[must_use]
pub fn modifiable_zmp(plan: &ZmpPlan, change: &Change) -> [f64; 2] {
    let x = if change.sagittal { plan.p } else { 0.0 };
    let y = if change.lateral_swing {
        plan.q
    } else if change.lateral_other {
        -plan.q
    } else {
        0.0
    };
    [x, y]
}

/// The single-support reference from one manipulation instant, in the support foot's frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ExponentialReference {
    /// ξ0 at the manipulation instant, m.
    pub xi0: [f64; 2],
    /// p_m, m.
    pub p_m: [f64; 2],
}

impl ExponentialReference {
    /// ξ_ref and ξ̇_ref (m, m/s) `tau_s` after the manipulation instant.
    #[must_use]
    pub fn at(&self, tc: f64, tau_s: f64) -> ([f64; 2], [f64; 2]) {
        let e = (tau_s / tc).exp();
        let xi = [
            e * self.xi0[0] + (1.0 - e) * self.p_m[0],
            e * self.xi0[1] + (1.0 - e) * self.p_m[1],
        ];
        let rate = [(xi[0] - self.p_m[0]) / tc, (xi[1] - self.p_m[1]) / tc];
        (xi, rate)
    }
}

/// A cubic Hermite curve per axis on `[0, duration_s]` between two positions and velocities.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CubicReference {
    /// Coefficients `[c0, c1, c2, c3]` per axis: ξ(τ) = c0 + c1·τ + c2·τ² + c3·τ³.
    pub coefficients: [[f64; 4]; 2],
    pub duration_s: f64,
}

impl CubicReference {
    /// The cubic from `(xi0, rate0)` at τ = 0 to `(xi1, rate1)` at τ = `duration_s` (m, m/s).
    #[must_use]
    pub fn new(
        xi0: [f64; 2],
        rate0: [f64; 2],
        xi1: [f64; 2],
        rate1: [f64; 2],
        duration_s: f64,
    ) -> Self {
        let t = duration_s.max(1e-9);
        let axis = |p0: f64, v0: f64, p1: f64, v1: f64| {
            let d = p1 - p0;
            [
                p0,
                v0,
                (3.0 * d - (2.0 * v0 + v1) * t) / (t * t),
                (-2.0 * d + (v0 + v1) * t) / (t * t * t),
            ]
        };
        Self {
            coefficients: [
                axis(xi0[0], rate0[0], xi1[0], rate1[0]),
                axis(xi0[1], rate0[1], xi1[1], rate1[1]),
            ],
            duration_s,
        }
    }

    /// ξ and ξ̇ at `tau_s` (m, m/s). Beyond the end the cubic is extrapolated.
    #[must_use]
    pub fn at(&self, tau_s: f64) -> ([f64; 2], [f64; 2]) {
        let eval = |c: [f64; 4]| {
            let t = tau_s;
            (
                c[0] + t * (c[1] + t * (c[2] + t * c[3])),
                c[1] + t * (2.0 * c[2] + 3.0 * t * c[3]),
            )
        };
        let (x, vx) = eval(self.coefficients[0]);
        let (y, vy) = eval(self.coefficients[1]);
        ([x, y], [vx, vy])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cubic_meets_its_end_conditions() {
        let c = CubicReference::new([0.01, -0.02], [0.1, 0.3], [0.05, 0.01], [-0.2, 0.05], 0.4);
        let (p0, v0) = c.at(0.0);
        let (p1, v1) = c.at(0.4);
        let close =
            |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).abs() < 1e-12 && (a[1] - b[1]).abs() < 1e-12;
        assert!(close(p0, [0.01, -0.02]) && close(v0, [0.1, 0.3]));
        assert!(close(p1, [0.05, 0.01]) && close(v1, [-0.2, 0.05]));
    }

    #[test]
    fn the_landing_zmp_takes_the_reference_to_the_landing_cp() {
        let tc = 0.139;
        let (xi0, end) = ([0.012, -0.004], [0.031, 0.019]);
        let p_m = landing_zmp(tc, xi0, end, 0.55, [0.0; 2]);
        let (xi, _) = ExponentialReference { xi0, p_m }.at(tc, 0.55);
        assert!((xi[0] - end[0]).abs() < 1e-12 && (xi[1] - end[1]).abs() < 1e-12);
        assert_eq!(landing_zmp(tc, xi0, end, 0.0, [0.5, 0.25]), [0.5, 0.25]);
    }

    #[test]
    fn exponential_reference_is_the_lipm_cp() {
        let r = ExponentialReference {
            xi0: [0.02, -0.01],
            p_m: [0.005, 0.0],
        };
        let tc = 0.153;
        let (xi, rate) = r.at(tc, 0.2);
        let e = (0.2_f64 / tc).exp();
        assert!((xi[0] - (0.005 + e * (0.02 - 0.005))).abs() < 1e-15);
        assert!((rate[1] - xi[1] / tc).abs() < 1e-15);
    }
}
