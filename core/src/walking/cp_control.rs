//! CP tracking and the ZMP controller (method.md §3.9, the paper's eq. 13–16).
//!
//! CP tracking: the ZMP that takes the measured CP ξ_c to the target ξ_t = ξ_ref(t + h) in a
//! horizon h: p_d = (ξ_t − e^{h/Tc}·ξ_c) / (1 − e^{h/Tc}). The paper uses h = ΔT (eq. 13–16): a
//! deadbeat law whose CP gain is e^{ΔT/Tc}/(e^{ΔT/Tc} − 1) ≈ Tc/ΔT ≈ 28, so a 1 mm CP error asks
//! the ZMP to move 2.8 cm. On a robot whose CP is estimated from 0.088° encoders and a 10-bit IMU
//! that turns measurement noise into ZMP commands at the sole's edge and the simulated robot rocks
//! until it falls. A longer horizon (config `zmp_control.cp_horizon_s`; the default, 0.25 s, was
//! chosen in the simulator, see `assets/config/default.toml`) lowers the CP gain. When
//! ξ_c is on the reference, p_d is the reference's own ZMP for every h. ξ_ref(t + h) is
//! extrapolated from ξ_ref(t + ΔT) along the reference's pendulum motion (its implied ZMP
//! p_ref = ξ_ref − Tc·ξ̇_ref held): [`target_ahead`].
//!
//! ZMP controller: a COM acceleration correction proportional to the ZMP error,
//! ẍ_corr = −K_f·(m·g/Zc)·(p_d − p_c), integrated twice and added to the nominal COM.
//! The sign is fixed by physics (the paper's was lost in print): from ẍ = (x − p)/Tc², the ZMP is
//! p = x − Tc²·ẍ, so moving the ZMP forward needs the COM to decelerate. The correction has a
//! leak (a critically damped pull back to zero with time constant τ) and a bound on its offset.

use serde::{Deserialize, Serialize};

use super::lipm::GRAVITY;

/// The ZMP that brings `xi_measured` to `xi_target` in `dt_s` (eq. 13–16), m, any frame.
#[must_use]
pub fn desired_zmp(xi_target: [f64; 2], xi_measured: [f64; 2], tc: f64, dt_s: f64) -> [f64; 2] {
    let e = (dt_s / tc).exp();
    [
        (xi_target[0] - e * xi_measured[0]) / (1.0 - e),
        (xi_target[1] - e * xi_measured[1]) / (1.0 - e),
    ]
}

/// ξ_ref `extra_s` later than `xi_ref`, following the reference's implied ZMP
/// p_ref = ξ_ref − Tc·ξ̇_ref: ξ = p_ref + e^{extra/Tc}(ξ_ref − p_ref), m.
#[must_use]
pub fn target_ahead(xi_ref: [f64; 2], rate: [f64; 2], tc: f64, extra_s: f64) -> [f64; 2] {
    let e = (extra_s / tc).exp();
    [0, 1].map(|i| {
        let p_ref = xi_ref[i] - tc * rate[i];
        p_ref + e * (xi_ref[i] - p_ref)
    })
}

/// Gains of the ZMP controller.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ZmpControlGains {
    /// K_f, 1/kg: COM acceleration per unit horizontal force m·g/Zc·(ZMP error).
    pub kf_per_kg: f64,
    /// Time constant of the leak that pulls the correction back to zero, s.
    pub leak_time_s: f64,
    /// Largest COM offset the correction may add, per axis, m.
    pub bound_m: f64,
    /// CP tracking horizon h, s (≥ ΔT; ΔT is the paper's deadbeat law).
    pub cp_horizon_s: f64,
    /// The desired ZMP is clipped to the support polygon of the soles shrunk by this much on
    /// every side, m (≥ 0; 0: the soles' own, the default and the paper's). The soles stand on
    /// their FSR bumps, 5–6 mm inside their edges: a desired ZMP out there is one no contact can
    /// give, and the ZMP and CoP controllers pushing for it roll the sole onto that edge.
    pub clip_margin_m: f64,
}

/// What the correction did this period.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Correction {
    /// COM offset added to the nominal COM, world frame, m.
    pub offset: [f64; 2],
    /// Its rate, m/s.
    pub rate: [f64; 2],
    /// The commanded correction acceleration, m/s².
    pub acceleration: [f64; 2],
    /// Whether the bound limited it this period.
    pub bounded: bool,
}

/// The ZMP controller's state: the doubly integrated correction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ZmpController {
    gains: ZmpControlGains,
    /// m·g/Zc, N/m.
    stiffness: f64,
    state: Correction,
}

impl ZmpController {
    /// A controller for a robot of `mass_kg` with its COM `zc_m` high.
    #[must_use]
    pub fn new(gains: ZmpControlGains, mass_kg: f64, zc_m: f64) -> Self {
        Self {
            gains,
            stiffness: mass_kg * GRAVITY / zc_m,
            state: Correction::default(),
        }
    }

    /// Drops the correction (e.g. when standing still or after an e-stop).
    pub fn reset(&mut self) {
        self.state = Correction::default();
    }

    /// One period: `zmp_error = p_d − p_c` (m, world). Returns the correction now in force.
    pub fn update(&mut self, zmp_error: [f64; 2], dt_s: f64) -> Correction {
        let tau = self.gains.leak_time_s.max(dt_s);
        let mut bounded = false;
        for (i, error) in zmp_error.into_iter().enumerate() {
            let accel = -self.gains.kf_per_kg * self.stiffness * error;
            let leak = -2.0 / tau * self.state.rate[i] - self.state.offset[i] / (tau * tau);
            let a = accel + leak;
            let mut rate = self.state.rate[i] + a * dt_s;
            let mut offset = self.state.offset[i] + rate * dt_s;
            let bound = self.gains.bound_m;
            if offset.abs() > bound {
                offset = offset.clamp(-bound, bound);
                if rate * offset > 0.0 {
                    rate = 0.0;
                }
                bounded = true;
            }
            self.state.acceleration[i] = accel;
            self.state.rate[i] = rate;
            self.state.offset[i] = offset;
        }
        self.state.bounded = bounded;
        self.state
    }

    /// The correction now in force.
    #[must_use]
    pub fn correction(&self) -> Correction {
        self.state
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn desired_zmp_brings_the_cp_to_the_target() {
        let (tc, dt) = (0.153, 0.005);
        let xi_c = [0.01, -0.02];
        let xi_t = [0.013, -0.018];
        let p = desired_zmp(xi_t, xi_c, tc, dt);
        let e = (dt / tc).exp();
        for i in 0..2 {
            let reached = p[i] + e * (xi_c[i] - p[i]);
            assert!((reached - xi_t[i]).abs() < 1e-14);
        }
    }

    #[test]
    fn on_the_reference_every_horizon_gives_the_reference_zmp() {
        let (tc, dt) = (0.139, 0.005);
        let (xi, rate) = ([0.02, -0.01], [0.3, -0.2]);
        let p_ref = [xi[0] - tc * rate[0], xi[1] - tc * rate[1]];
        // ξ_c one period behind on the reference: back-propagate ξ_ref by ΔT.
        let xi_c = target_ahead(xi, rate, tc, -dt);
        for h in [dt, 0.02, 0.05, 0.1] {
            let p = desired_zmp(target_ahead(xi, rate, tc, h - dt), xi_c, tc, h);
            assert!(
                (p[0] - p_ref[0]).abs() < 1e-12 && (p[1] - p_ref[1]).abs() < 1e-12,
                "h {h}"
            );
        }
    }

    #[test]
    fn a_zmp_ahead_of_the_measured_one_decelerates_the_com() {
        let gains = ZmpControlGains {
            kf_per_kg: 1.0,
            leak_time_s: 1.0,
            bound_m: 0.02,
            cp_horizon_s: 0.05,
            clip_margin_m: 0.0,
        };
        let mut c = ZmpController::new(gains, 2.9, 0.23);
        let out = c.update([0.01, -0.01], 0.005);
        assert!(out.acceleration[0] < 0.0 && out.acceleration[1] > 0.0);
    }

    #[test]
    fn the_correction_is_bounded_and_leaks_away() {
        let gains = ZmpControlGains {
            kf_per_kg: 5.0,
            leak_time_s: 0.3,
            bound_m: 0.01,
            cp_horizon_s: 0.05,
            clip_margin_m: 0.0,
        };
        let mut c = ZmpController::new(gains, 2.9, 0.23);
        let mut bounded = false;
        for _ in 0..400 {
            bounded |= c.update([0.05, 0.0], 0.005).bounded;
            assert!(c.correction().offset[0].abs() <= 0.01 + 1e-15);
        }
        assert!(bounded);
        for _ in 0..2000 {
            c.update([0.0, 0.0], 0.005);
        }
        assert!(c.correction().offset[0].abs() < 1e-4);
    }
}
