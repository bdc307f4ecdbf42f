//! Imperfect sensors for the simulator: what a real DARwIn-OP's FSRs and IMU add to the truth.
//!
//! - FSR (Interlink FSR 402 through the foot boards, darwin-op.md §2.9, §2.10): each sensor has
//!   its own offset and scale (drawn once per run), white noise on every reading, and reads 0
//!   below 0.493 N (the board's floor, a dead band: [`crate::sensors::force_to_fsr`]);
//! - IMU (CM-730, 10-bit): gyro and accelerometer each get a constant bias per axis (drawn once)
//!   and white noise per reading, before the 10-bit quantization.
//!
//! The magnitudes are named assumptions, not measurements of one robot: FSR scale ±10 % and
//! offset ±0.1 N (1σ) are the part-to-part spread the FSR 402's datasheet gives (±6–25 %), noise
//! 0.05 N; gyro bias 0.02 rad/s and noise 0.05 rad/s (about one count of ±1600 °/s over 10
//! bits); accelerometer bias 0.1 m/s² (0.6° of apparent tilt) and noise 0.1 m/s² (a count and a
//! half). All are drawn from the run's seed, so a run repeats; [`SensorModel::ideal`] turns them
//! off.

use serde::{Deserialize, Serialize};

use crate::rng::XorShift64;

/// How far the simulated sensors are from the truth, 1σ (module doc).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorModel {
    /// Per-sensor FSR offset, N.
    pub fsr_offset_n: f64,
    /// Per-sensor FSR scale error, fraction.
    pub fsr_scale: f64,
    /// FSR noise per reading, N.
    pub fsr_noise_n: f64,
    /// Gyro bias per axis, rad/s.
    pub gyro_bias_rad_s: f64,
    /// Gyro noise per reading, rad/s.
    pub gyro_noise_rad_s: f64,
    /// Accelerometer bias per axis, m/s².
    pub accel_bias_mps2: f64,
    /// Accelerometer noise per reading, m/s².
    pub accel_noise_mps2: f64,
}

impl Default for SensorModel {
    fn default() -> SensorModel {
        SensorModel {
            fsr_offset_n: 0.1,
            fsr_scale: 0.1,
            fsr_noise_n: 0.05,
            gyro_bias_rad_s: 0.02,
            gyro_noise_rad_s: 0.05,
            accel_bias_mps2: 0.1,
            accel_noise_mps2: 0.1,
        }
    }
}

impl SensorModel {
    /// Exact sensors (the truth through the sensors' units and ranges only).
    #[must_use]
    pub fn ideal() -> SensorModel {
        SensorModel {
            fsr_offset_n: 0.0,
            fsr_scale: 0.0,
            fsr_noise_n: 0.0,
            gyro_bias_rad_s: 0.0,
            gyro_noise_rad_s: 0.0,
            accel_bias_mps2: 0.0,
            accel_noise_mps2: 0.0,
        }
    }

    /// Checks every value; the error names the key.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        for (key, v, max) in [
            ("sensors.fsr_offset_n", self.fsr_offset_n, 5.0),
            ("sensors.fsr_scale", self.fsr_scale, 0.5),
            ("sensors.fsr_noise_n", self.fsr_noise_n, 5.0),
            ("sensors.gyro_bias_rad_s", self.gyro_bias_rad_s, 1.0),
            ("sensors.gyro_noise_rad_s", self.gyro_noise_rad_s, 1.0),
            ("sensors.accel_bias_mps2", self.accel_bias_mps2, 5.0),
            ("sensors.accel_noise_mps2", self.accel_noise_mps2, 5.0),
        ] {
            if !(v.is_finite() && (0.0..=max).contains(&v)) {
                return Err((key, format!("must be between 0 and {max}, is {v}")));
            }
        }
        Ok(())
    }
}

/// One run's sensor errors: the constant parts drawn, the generator for the noise.
#[derive(Debug, Clone)]
pub struct SensorErrors {
    model: SensorModel,
    rng: XorShift64,
    /// `[left, right] × 4` FSR offsets (N) and scales.
    fsr_offset: [[f64; 4]; 2],
    fsr_scale: [[f64; 4]; 2],
    gyro_bias: [f64; 3],
    accel_bias: [f64; 3],
}

impl SensorErrors {
    /// Draws the constant errors of `model` from `seed`.
    #[must_use]
    pub fn new(model: SensorModel, seed: u64) -> SensorErrors {
        let mut rng = XorShift64::new(seed ^ 0x5E75_0125);
        let mut draw4 =
            |sigma: f64, mean: f64| [0; 2].map(|_| [0; 4].map(|_| mean + rng.gaussian(sigma)));
        let fsr_offset = draw4(model.fsr_offset_n, 0.0);
        // A scale stays positive whatever the draw.
        let fsr_scale = draw4(model.fsr_scale, 1.0).map(|r| r.map(|s| s.max(0.2)));
        let gyro_bias = [0; 3].map(|_| rng.gaussian(model.gyro_bias_rad_s));
        let accel_bias = [0; 3].map(|_| rng.gaussian(model.accel_bias_mps2));
        SensorErrors {
            model,
            rng,
            fsr_offset,
            fsr_scale,
            gyro_bias,
            accel_bias,
        }
    }

    /// What FSR `k` of foot `side_index` (0 left) reads for a true force `f`, N (≥ 0; the
    /// board's floor and range apply later).
    pub fn fsr(&mut self, side_index: usize, k: usize, f: f64) -> f64 {
        let noisy = self.fsr_scale[side_index][k] * f
            + self.fsr_offset[side_index][k]
            + self.rng.gaussian(self.model.fsr_noise_n);
        noisy.max(0.0)
    }

    /// What the gyro reads for a true rate, rad/s, body frame.
    pub fn gyro(&mut self, rate: [f64; 3]) -> [f64; 3] {
        let noise = self.model.gyro_noise_rad_s;
        [0, 1, 2].map(|i| rate[i] + self.gyro_bias[i] + self.rng.gaussian(noise))
    }

    /// What the accelerometer reads for a true specific force, m/s², body frame.
    pub fn accel(&mut self, specific_force: [f64; 3]) -> [f64; 3] {
        let noise = self.model.accel_noise_mps2;
        [0, 1, 2].map(|i| specific_force[i] + self.accel_bias[i] + self.rng.gaussian(noise))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ideal_sensors_read_the_truth() {
        let mut e = SensorErrors::new(SensorModel::ideal(), 3);
        assert_eq!(e.fsr(1, 2, 7.5), 7.5);
        assert_eq!(e.gyro([0.1, -0.2, 0.3]), [0.1, -0.2, 0.3]);
        assert_eq!(e.accel([0.0, 0.0, 9.81]), [0.0, 0.0, 9.81]);
    }

    #[test]
    fn real_sensors_are_off_by_a_constant_and_noise_and_repeat_per_seed() {
        let model = SensorModel::default();
        let mut a = SensorErrors::new(model, 7);
        let mut b = SensorErrors::new(model, 7);
        let mut c = SensorErrors::new(model, 8);
        let n = 20_000;
        let readings: Vec<f64> = (0..n).map(|_| a.fsr(0, 0, 10.0)).collect();
        let again: Vec<f64> = (0..n).map(|_| b.fsr(0, 0, 10.0)).collect();
        assert_eq!(readings, again);
        let mean = readings.iter().sum::<f64>() / f64::from(n);
        let sd = (readings.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / f64::from(n)).sqrt();
        // The constant part: scale and offset of this sensor.
        let expected = a.fsr_scale[0][0] * 10.0 + a.fsr_offset[0][0];
        assert!((mean - expected).abs() < 0.005, "{mean} vs {expected}");
        assert!((sd - model.fsr_noise_n).abs() < 0.005, "{sd}");
        assert_ne!(a.fsr_scale, c.fsr_scale);
        assert!(a.fsr_scale != [[1.0; 4]; 2]);
        let g = (0..n).map(|_| c.gyro([0.0; 3])[2]).sum::<f64>() / f64::from(n);
        assert!((g - c.gyro_bias[2]).abs() < 0.002);
    }
}
