//! The ideal linear inverted pendulum as a plant, for planning and tests of the method without
//! physics.

use crate::controller::{Controller, TickOutput};
use crate::measurement::Measurement;

/// The ideal LIPM as a plant: its ZMP is exactly the desired ZMP p_d the controller asks for, held
/// over the period, and its CP moves as the pendulum says, ξ ← p_d + e^{ΔT/Tc}(ξ − p_d).
///
/// This is what `capwalk plan` walks on. It starts on the nominal CP and, with the exact reference,
/// stays on it (p_d is then the nominal ZMP). With the paper's reference it follows ξ_ref, which
/// differs from the nominal CP by the approximation; copying the nominal CP into the measurement
/// instead would turn that difference into p_d amplified by Tc/ΔT ≈ 28 (method.md §3.9), a plant no
/// robot is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IdealLipm {
    cp: [f64; 2],
    zmp: [f64; 2],
}

impl IdealLipm {
    /// The plant at the controller's nominal state.
    #[must_use]
    pub fn new(controller: &Controller) -> Self {
        let m = controller.ideal_measurement();
        Self {
            cp: m.cp,
            zmp: m.zmp.unwrap_or(m.cp),
        }
    }

    /// What the plant's sensors read now.
    #[must_use]
    pub fn measurement(&self) -> Measurement {
        Measurement {
            cp: self.cp,
            zmp: Some(self.zmp),
            feet: [None; 2],
            body: None,
        }
    }

    /// One period under the controller's output.
    pub fn step(&mut self, out: &TickOutput, tc: f64, dt_s: f64) {
        let e = (dt_s / tc).exp();
        let p = out.desired_zmp;
        self.cp = [
            p[0] + e * (self.cp[0] - p[0]),
            p[1] + e * (self.cp[1] - p[1]),
        ];
        self.zmp = p;
    }
}
