//! Foot loads, contact state and the ZMP from the eight FSRs (method.md §3.12, the paper's eq. 17).
//!
//! The ZMP is the centre of pressure of all vertical sensor forces:
//! `p = Σ f_i·p_i / Σ f_i` over the four FSRs of both feet, `p_i` the sensor positions
//! ([`crate::sensors::fsr_positions`], foot frame) mapped into the world by each foot's world pose,
//! the feet taken flat on the ground (the FSRs measure the normal force only).

use crate::sensors::fsr_to_force;
use crate::walking::geometry::Pose2;

/// The sensor forces of both feet, N.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FootForces {
    /// `[left, right]` × `[front-outer, front-inner, rear-inner, rear-outer]`, N.
    pub sensor_n: [[f64; 4]; 2],
    /// Sum per foot, N.
    pub load_n: [f64; 2],
}

impl FootForces {
    /// The forces of raw readings (mN).
    #[must_use]
    pub fn from_readings(fsr: &[[u16; 4]; 2]) -> Self {
        let sensor_n = fsr.map(|foot| foot.map(fsr_to_force));
        let load_n = sensor_n.map(|foot| foot.iter().sum());
        Self { sensor_n, load_n }
    }

    /// Both feet together, N.
    #[must_use]
    pub fn total_n(&self) -> f64 {
        self.load_n[0] + self.load_n[1]
    }

    /// Centre of pressure of foot `foot` (0 left, 1 right) in its foot frame, given the sensor
    /// positions in that frame; `None` when the foot carries less than `min_load_n`.
    #[must_use]
    pub fn cop_in_foot(
        &self,
        foot: usize,
        positions: &[[f64; 2]; 4],
        min_load_n: f64,
    ) -> Option<[f64; 2]> {
        let load = self.load_n[foot];
        if !(load >= min_load_n && load > 0.0) {
            return None;
        }
        let mut p = [0.0; 2];
        for (f, q) in self.sensor_n[foot].iter().zip(positions) {
            p[0] += f * q[0];
            p[1] += f * q[1];
        }
        Some([p[0] / load, p[1] / load])
    }

    /// The ZMP (eq. 17) in the world: `positions` per foot in the foot frame, `world_from_foot` the
    /// feet on the ground. `None` when both feet together carry less than `min_total_n`.
    #[must_use]
    pub fn zmp(
        &self,
        positions: &[[[f64; 2]; 4]; 2],
        world_from_foot: &[Pose2; 2],
        min_total_n: f64,
    ) -> Option<[f64; 2]> {
        let total = self.total_n();
        if !(total >= min_total_n && total > 0.0) {
            return None;
        }
        let mut p = [0.0; 2];
        for foot in 0..2 {
            for (f, q) in self.sensor_n[foot].iter().zip(&positions[foot]) {
                let w = world_from_foot[foot].transform_point(*q);
                p[0] += f * w[0];
                p[1] += f * w[1];
            }
        }
        let zmp = [p[0] / total, p[1] / total];
        zmp.iter().all(|v| v.is_finite()).then_some(zmp)
    }
}

/// Which feet bear weight, with hysteresis: a foot becomes loaded when its load reaches `on_n`
/// and unloaded when it falls below `off_n` (`off_n ≤ on_n`), so a foot rolling at the threshold
/// does not chatter.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ContactHysteresis {
    loaded: [bool; 2],
}

impl ContactHysteresis {
    /// Updates and returns the contact state `[left, right]`.
    pub fn update(&mut self, load_n: [f64; 2], on_n: f64, off_n: f64) -> [bool; 2] {
        for (loaded, load) in self.loaded.iter_mut().zip(load_n) {
            *loaded = if *loaded { load >= off_n } else { load >= on_n };
        }
        self.loaded
    }

    /// The current state `[left, right]`.
    #[must_use]
    pub fn loaded(&self) -> [bool; 2] {
        self.loaded
    }

    /// Both feet unloaded.
    pub fn reset(&mut self) {
        self.loaded = [false; 2];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const POS: [[f64; 2]; 4] = [[0.05, 0.03], [0.05, -0.02], [-0.04, -0.02], [-0.04, 0.03]];

    #[test]
    fn cop_and_zmp_are_force_weighted() {
        let f = FootForces::from_readings(&[[1000, 1000, 1000, 1000], [0, 0, 3000, 1000]]);
        assert_eq!(f.load_n, [4.0, 4.0]);
        let cop = f.cop_in_foot(0, &POS, 1.0).unwrap();
        assert!((cop[0] - 0.005).abs() < 1e-12 && (cop[1] - 0.005).abs() < 1e-12);
        assert!(f.cop_in_foot(1, &POS, 5.0).is_none());
        let feet = [
            Pose2::new(0.0, 0.05, 0.0),
            Pose2::new(0.1, -0.05, 0.5 * std::f64::consts::PI),
        ];
        let z = f.zmp(&[POS; 2], &feet, 2.0).unwrap();
        // right foot COP in its frame: (-0.04, -0.0075); rotated by 90°: (0.0075, -0.04).
        let right = [0.1 + 0.0075, -0.05 - 0.04];
        let left = [0.005, 0.05 + 0.005];
        assert!((z[0] - 0.5 * (left[0] + right[0])).abs() < 1e-12);
        assert!((z[1] - 0.5 * (left[1] + right[1])).abs() < 1e-12);
        assert!(FootForces::default().zmp(&[POS; 2], &feet, 2.0).is_none());
    }

    #[test]
    fn hysteresis_holds_between_thresholds() {
        let mut c = ContactHysteresis::default();
        assert_eq!(c.update([2.0, 3.5], 3.0, 1.5), [false, true]);
        assert_eq!(c.update([2.0, 2.0], 3.0, 1.5), [false, true]);
        assert_eq!(c.update([3.0, 1.0], 3.0, 1.5), [true, false]);
        assert_eq!(c.update([f64::NAN, 1.0], 3.0, 1.5), [false, false]);
    }
}
