//! Torso roll and pitch from the IMU: a complementary filter of gyro integration and accelerometer
//! tilt (method.md §3.12).
//!
//! The state is `up_in_torso`, the world's +z axis seen in the torso frame (unit vector). Standing
//! still, the accelerometer reads the specific force `torso_from_world·(0, 0, g)`, i.e. `g` along
//! `up_in_torso`. Each update:
//! 1. gyro: the torso turns by `ω·dt` (body frame), so the world's up turns by `−ω·dt` in it:
//!    `u ← exp(−[ω·dt]×)·u` (exact for a constant rate over the period);
//! 2. accelerometer: if `| |a| − g |` is within a gate (the torso is not accelerating much),
//!    `u ← normalise(u + k·(a/|a| − u))` with `k = dt/(τ + dt)`: a first-order low-pass of the
//!    accelerometer direction with time constant τ, the gyro feeding the fast part.
//!
//! Yaw is not observable from gravity; this filter neither has nor needs it (the up vector is the
//! same for every yaw). The caller takes yaw from kinematics.
//!
//! Until the first accepted accelerometer reading the filter is not initialised and assumes upright;
//! the first accepted reading sets `u` directly (no convergence transient).

use nalgebra::{UnitQuaternion, Vector3};

/// The complementary attitude filter (roll, pitch).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeFilter {
    up_in_torso: Vector3<f64>,
    initialised: bool,
}

impl Default for AttitudeFilter {
    fn default() -> Self {
        Self::new()
    }
}

impl AttitudeFilter {
    /// Upright, not initialised.
    #[must_use]
    pub fn new() -> Self {
        Self {
            up_in_torso: Vector3::z(),
            initialised: false,
        }
    }

    /// Back to [`AttitudeFilter::new`].
    pub fn reset(&mut self) {
        *self = Self::new();
    }

    /// Whether an accelerometer reading has been accepted since construction or reset.
    #[must_use]
    pub fn initialised(&self) -> bool {
        self.initialised
    }

    /// One filter step. `gyro_rad_s`: body angular rate (bias removed), `None` if the reading is
    /// invalid; `specific_force_mps2`: accelerometer, body frame, `None` if invalid; `dt_s` ≥ 0
    /// (0: no time passed, only initialisation can happen); `time_constant_s` > 0;
    /// the accelerometer is used only while `| |a| − gravity | ≤ gate_mps2`.
    /// Returns whether the accelerometer was used.
    pub fn update(
        &mut self,
        gyro_rad_s: Option<Vector3<f64>>,
        specific_force_mps2: Option<Vector3<f64>>,
        dt_s: f64,
        time_constant_s: f64,
        gravity_mps2: f64,
        gate_mps2: f64,
    ) -> bool {
        let accel_dir = specific_force_mps2.and_then(|a| {
            let n = a.norm();
            (n.is_finite() && n > 0.0 && (n - gravity_mps2).abs() <= gate_mps2).then(|| a / n)
        });
        if !self.initialised {
            if let Some(a) = accel_dir {
                self.up_in_torso = a;
                self.initialised = true;
                return true;
            }
            return false;
        }
        if !(dt_s > 0.0 && dt_s.is_finite()) {
            return false;
        }
        if let Some(w) = gyro_rad_s.filter(|w| w.iter().all(|v| v.is_finite())) {
            let turn = UnitQuaternion::from_scaled_axis(-w * dt_s);
            self.up_in_torso = turn * self.up_in_torso;
        }
        let used = if let Some(a) = accel_dir {
            let k = dt_s / (time_constant_s + dt_s);
            self.up_in_torso += k * (a - self.up_in_torso);
            true
        } else {
            false
        };
        self.up_in_torso = self
            .up_in_torso
            .try_normalize(1e-9)
            .unwrap_or_else(Vector3::z);
        used
    }

    /// The world's up direction in the torso frame (unit).
    #[must_use]
    pub fn up_in_torso(&self) -> Vector3<f64> {
        self.up_in_torso
    }

    /// `(roll, pitch)`, rad, of the Z-Y-X (yaw-pitch-roll) Euler angles of `world_from_torso`
    /// (the yaw does not change them): with `u = up_in_torso`, `u = (−sin p, sin r·cos p,
    /// cos r·cos p)`.
    #[must_use]
    pub fn roll_pitch(&self) -> (f64, f64) {
        let u = self.up_in_torso;
        let roll = u.y.atan2(u.z);
        let pitch = (-u.x).atan2(u.y.hypot(u.z));
        (roll, pitch)
    }

    /// The torso orientation with zero yaw: `Ry(pitch)·Rx(roll)`.
    #[must_use]
    pub fn tilt_rotation(&self) -> UnitQuaternion<f64> {
        let (roll, pitch) = self.roll_pitch();
        UnitQuaternion::from_euler_angles(roll, pitch, 0.0)
    }

    /// Angle of the torso z axis from the vertical, rad, in `[0, π]`.
    #[must_use]
    pub fn tilt_rad(&self) -> f64 {
        let u = self.up_in_torso;
        u.x.hypot(u.y).atan2(u.z)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const G: f64 = 9.81;

    fn reading(roll: f64, pitch: f64) -> Vector3<f64> {
        let r = UnitQuaternion::from_euler_angles(roll, pitch, 0.7);
        r.inverse() * Vector3::new(0.0, 0.0, G)
    }

    #[test]
    fn first_reading_sets_the_tilt_and_angles_round_trip() {
        let mut f = AttitudeFilter::new();
        assert!(!f.initialised());
        assert!(f.update(None, Some(reading(0.2, -0.3)), 0.0, 0.5, G, 2.0));
        let (r, p) = f.roll_pitch();
        assert!((r - 0.2).abs() < 1e-12 && (p + 0.3).abs() < 1e-12);
        let tilt = f.tilt_rotation();
        let (r2, p2, y2) = tilt.euler_angles();
        assert!((r2 - 0.2).abs() < 1e-12 && (p2 + 0.3).abs() < 1e-12 && y2.abs() < 1e-12);
        let z = tilt * Vector3::z();
        assert!((z.z.acos() - f.tilt_rad()).abs() < 1e-12);
    }

    #[test]
    fn gyro_integration_follows_a_rotation() {
        let mut f = AttitudeFilter::new();
        f.update(None, Some(reading(0.0, 0.0)), 0.0, 0.5, G, 2.0);
        // Roll at 0.5 rad/s for 0.4 s, no accelerometer: roll 0.2 rad.
        for _ in 0..80 {
            f.update(Some(Vector3::new(0.5, 0.0, 0.0)), None, 0.005, 0.5, G, 2.0);
        }
        let (r, p) = f.roll_pitch();
        assert!((r - 0.2).abs() < 1e-9 && p.abs() < 1e-9, "{r} {p}");
    }

    #[test]
    fn accelerometer_outside_the_gate_is_ignored() {
        let mut f = AttitudeFilter::new();
        assert!(!f.update(
            None,
            Some(Vector3::new(0.0, 0.0, 3.0 * G)),
            0.0,
            0.5,
            G,
            2.0
        ));
        assert!(!f.initialised());
        assert!(!f.update(None, Some(Vector3::zeros()), 0.005, 0.5, G, 2.0));
        assert!(f.update(None, Some(reading(0.1, 0.0)), 0.005, 0.5, G, 2.0));
        assert!(!f.update(None, Some(Vector3::new(8.0, 0.0, G)), 0.005, 0.5, G, 2.0));
        assert!((f.roll_pitch().0 - 0.1).abs() < 1e-12);
    }
}
