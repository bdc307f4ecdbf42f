//! The linear inverted pendulum model (method.md §3.1) and the per-axis walking state.
//!
//! ẍ = (x − p)/Tc², Tc = sqrt(Zc/g). The walking state of one axis is w = [x, Tc·ẋ] (method.md §2):
//! both components in metres. For a ZMP p held constant over a duration τ,
//! w(τ) = A(τ)·(w0 − [p, 0]) + [p, 0] with A(τ) = [[cosh, sinh], [sinh, cosh]](τ/Tc).
//! The capture point ξ = x + Tc·ẋ and the convergent part η = x − Tc·ẋ evolve as
//! ξ(τ) − p = e^{τ/Tc}(ξ0 − p) and η(τ) − p = e^{−τ/Tc}(η0 − p).

use std::ops::{Add, Mul, Sub};

/// Standard gravity used by the pendulum, m/s².
pub const GRAVITY: f64 = 9.81;

/// The pendulum: COM height and its time constant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lipm {
    zc: f64,
    tc: f64,
}

impl Lipm {
    /// A pendulum whose COM is `zc_m` above the ground (m). `None` unless `zc_m` is finite and > 0.
    #[must_use]
    pub fn new(zc_m: f64) -> Option<Self> {
        (zc_m.is_finite() && zc_m > 0.0).then(|| Self {
            zc: zc_m,
            tc: (zc_m / GRAVITY).sqrt(),
        })
    }

    /// COM height Zc, m.
    #[must_use]
    pub fn zc(&self) -> f64 {
        self.zc
    }

    /// Time constant Tc = sqrt(Zc/g), s.
    #[must_use]
    pub fn tc(&self) -> f64 {
        self.tc
    }

    /// Propagates one axis for `tau_s` seconds with the ZMP held at `zmp_m` (method.md §3.1, exact).
    #[must_use]
    pub fn propagate(&self, w: AxisState, zmp_m: f64, tau_s: f64) -> AxisState {
        let r = tau_s / self.tc;
        let (s, c) = (r.sinh(), r.cosh());
        let x = w.x - zmp_m;
        AxisState {
            x: c * x + s * w.v + zmp_m,
            v: s * x + c * w.v,
        }
    }

    /// Propagates both axes with the ZMP `(zmp_x, zmp_y)` held for `tau_s` seconds.
    #[must_use]
    pub fn propagate_planar(&self, w: PlanarState, zmp: [f64; 2], tau_s: f64) -> PlanarState {
        PlanarState {
            x: self.propagate(w.x, zmp[0], tau_s),
            y: self.propagate(w.y, zmp[1], tau_s),
        }
    }

    /// e^{τ/Tc}.
    #[must_use]
    pub fn growth(&self, tau_s: f64) -> f64 {
        (tau_s / self.tc).exp()
    }

    /// Velocity in m/s from the state's `Tc·ẋ` component.
    #[must_use]
    pub fn velocity(&self, w: AxisState) -> f64 {
        w.v / self.tc
    }

    /// The state of an axis at position `x_m` moving at `xdot_mps`.
    #[must_use]
    pub fn state(&self, x_m: f64, xdot_mps: f64) -> AxisState {
        AxisState {
            x: x_m,
            v: self.tc * xdot_mps,
        }
    }
}

/// One axis of the walking state, w = [x, Tc·ẋ] (the paper's x_ws, y_ws). Both in m.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AxisState {
    /// COM position, m.
    pub x: f64,
    /// Tc times the COM velocity, m.
    pub v: f64,
}

impl AxisState {
    /// A state from position and `Tc·velocity`, both m.
    #[must_use]
    pub const fn new(x: f64, v: f64) -> Self {
        Self { x, v }
    }

    /// Capture point ξ = x + Tc·ẋ, m.
    #[must_use]
    pub fn cp(self) -> f64 {
        self.x + self.v
    }

    /// Convergent part η = x − Tc·ẋ, m.
    #[must_use]
    pub fn eta(self) -> f64 {
        self.x - self.v
    }

    /// The state with capture point `xi` and convergent part `eta`.
    #[must_use]
    pub fn from_cp_eta(xi: f64, eta: f64) -> Self {
        Self {
            x: 0.5 * (xi + eta),
            v: 0.5 * (xi - eta),
        }
    }

    /// Largest absolute difference of the components, m.
    #[must_use]
    pub fn distance(self, other: Self) -> f64 {
        (self.x - other.x).abs().max((self.v - other.v).abs())
    }
}

/// The walking state of both horizontal axes in one frame (x sagittal, y lateral), m.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlanarState {
    pub x: AxisState,
    pub y: AxisState,
}

impl PlanarState {
    /// COM position `[x, y]`, m.
    #[must_use]
    pub fn position(&self) -> [f64; 2] {
        [self.x.x, self.y.x]
    }

    /// `Tc·[ẋ, ẏ]`, m.
    #[must_use]
    pub fn tc_velocity(&self) -> [f64; 2] {
        [self.x.v, self.y.v]
    }

    /// Capture point `[ξx, ξy]`, m.
    #[must_use]
    pub fn cp(&self) -> [f64; 2] {
        [self.x.cp(), self.y.cp()]
    }

    /// As the vector X = [x, Tc·ẋ, y, Tc·ẏ] of method.md §3.3.
    #[must_use]
    pub fn to_array(&self) -> [f64; 4] {
        [self.x.x, self.x.v, self.y.x, self.y.v]
    }

    /// From X = [x, Tc·ẋ, y, Tc·ẏ].
    #[must_use]
    pub fn from_array(a: [f64; 4]) -> Self {
        Self {
            x: AxisState::new(a[0], a[1]),
            y: AxisState::new(a[2], a[3]),
        }
    }

    /// Largest absolute difference of the components, m.
    #[must_use]
    pub fn distance(&self, other: &Self) -> f64 {
        self.x.distance(other.x).max(self.y.distance(other.y))
    }
}

impl Add for AxisState {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self::new(self.x + o.x, self.v + o.v)
    }
}

impl Sub for AxisState {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        Self::new(self.x - o.x, self.v - o.v)
    }
}

impl Mul<f64> for AxisState {
    type Output = Self;
    fn mul(self, k: f64) -> Self {
        Self::new(self.x * k, self.v * k)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Integrates ẍ = (x − p)/Tc² with RK4: an independent check of the closed form.
    fn rk4(lipm: &Lipm, w: AxisState, p: f64, tau: f64, n: usize) -> AxisState {
        let tc = lipm.tc();
        let h = tau / n as f64;
        let (mut x, mut xd) = (w.x, w.v / tc);
        let f = |x: f64, xd: f64| (xd, (x - p) / (tc * tc));
        for _ in 0..n {
            let k1 = f(x, xd);
            let k2 = f(x + 0.5 * h * k1.0, xd + 0.5 * h * k1.1);
            let k3 = f(x + 0.5 * h * k2.0, xd + 0.5 * h * k2.1);
            let k4 = f(x + h * k3.0, xd + h * k3.1);
            x += h / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0);
            xd += h / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1);
        }
        AxisState::new(x, xd * tc)
    }

    #[test]
    fn closed_form_matches_numerical_integration() {
        let lipm = Lipm::new(0.23).unwrap();
        let w0 = AxisState::new(0.012, -0.03);
        for &(p, tau) in &[(0.0, 0.4), (0.02, 0.13), (-0.015, 0.7)] {
            let exact = lipm.propagate(w0, p, tau);
            let numeric = rk4(&lipm, w0, p, tau, 20_000);
            assert!(exact.distance(numeric) < 1e-10, "{exact:?} vs {numeric:?}");
        }
    }

    #[test]
    fn cp_and_eta_evolve_exponentially() {
        let lipm = Lipm::new(0.25).unwrap();
        let (w0, p, tau) = (AxisState::new(0.01, 0.02), 0.005, 0.3);
        let w = lipm.propagate(w0, p, tau);
        let e = lipm.growth(tau);
        assert!((w.cp() - p - e * (w0.cp() - p)).abs() < 1e-12);
        assert!((w.eta() - p - (w0.eta() - p) / e).abs() < 1e-12);
    }

    #[test]
    fn rejects_bad_height() {
        assert!(Lipm::new(0.0).is_none());
        assert!(Lipm::new(f64::NAN).is_none());
        assert!(Lipm::new(-1.0).is_none());
    }
}
