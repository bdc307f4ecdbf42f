//! What a DARwIn-OP's sensors report, in their raw units: MX-28 encoder ticks, FSR millinewtons and
//! the CM-730's 10-bit IMU. Every backend (simulator, real robot, bus emulator) produces a
//! [`SensorFrame`]; estimation turns it into SI. Converting here, once, keeps the control path the
//! same on every backend (STYLE.md: the simulator speaks the robot's raw units).
//!
//! Conventions (decided here; the real-robot driver maps the CM-730 registers onto them):
//! - Encoders: `ticks = 2048 + angle·4096/2π`, angle in the servo convention of
//!   [`crate::model::Joints`] (right-handed about the URDF axis), clamped to 0..=4095.
//! - FSR: four per foot, `[front-outer, front-inner, rear-inner, rear-outer]` (see
//!   [`fsr_positions`]), in mN, 1 mN resolution; a load below 493 mN reads 0 and above 65.535 N
//!   saturates (darwin-op.md §2.9).
//! - IMU, body (torso) frame x forward, y left, z up, 10 bits centred on 512: gyro ±1600 °/s full
//!   scale (what the ROBOTIS software stacks assume, darwin-op.md §2.6), accelerometer ±4 g of
//!   specific force (standing upright reads +1 g on z).

use nalgebra::Vector3;

use crate::Side;
use crate::model::{Joints, RobotModel};

/// Encoder ticks per radian (MX-28: 4096 per turn).
pub const TICKS_PER_RAD: f64 = 4096.0 / std::f64::consts::TAU;
/// The tick of angle 0.
pub const TICK_CENTRE: f64 = 2048.0;
/// Smallest load an FSR reports, N.
pub const FSR_MIN_N: f64 = 0.493;
/// Largest, N.
pub const FSR_MAX_N: f64 = 65.535;
/// Gyro full scale, rad/s (±1600 °/s over ±512 counts).
pub const GYRO_FULL_SCALE_RAD_S: f64 = 1600.0 * std::f64::consts::PI / 180.0;
/// Accelerometer full scale, m/s² (±4 g over ±512 counts).
pub const ACCEL_FULL_SCALE_MPS2: f64 = 4.0 * 9.81;
/// Centre of the 10-bit IMU readings.
pub const IMU_CENTRE: f64 = 512.0;
/// FSR offsets from the sole's centre, m: fore-aft and lateral (darwin-op.md §1.6 foot box).
pub const FSR_OFFSET_X_M: f64 = 0.046;
pub const FSR_OFFSET_Y_M: f64 = 0.027;

/// One reading of every sensor, raw units.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SensorFrame {
    /// Present position of every joint, ticks.
    pub encoders: Joints<u16>,
    /// `[left, right]` × four FSRs, mN.
    pub fsr: [[u16; 4]; 2],
    /// Gyro x, y, z, 10-bit counts.
    pub gyro: [u16; 3],
    /// Accelerometer x, y, z, 10-bit counts.
    pub accel: [u16; 3],
}

/// Angle (rad) → encoder ticks.
#[must_use]
pub fn angle_to_ticks(angle_rad: f64) -> u16 {
    let t = (TICK_CENTRE + angle_rad * TICKS_PER_RAD).round();
    if t.is_finite() {
        t.clamp(0.0, 4095.0) as u16
    } else {
        TICK_CENTRE as u16
    }
}

/// Encoder ticks → angle, rad.
#[must_use]
pub fn ticks_to_angle(ticks: u16) -> f64 {
    (f64::from(ticks) - TICK_CENTRE) / TICKS_PER_RAD
}

/// Force (N) → FSR reading (mN), with the sensor's range.
#[must_use]
pub fn force_to_fsr(force_n: f64) -> u16 {
    if force_n.is_nan() || force_n < FSR_MIN_N {
        return 0;
    }
    (force_n * 1000.0).round().min(65535.0) as u16
}

/// FSR reading (mN) → force, N.
#[must_use]
pub fn fsr_to_force(reading: u16) -> f64 {
    f64::from(reading) / 1000.0
}

fn to_counts(value: f64, full_scale: f64) -> u16 {
    let c = (IMU_CENTRE + value / full_scale * IMU_CENTRE).round();
    if c.is_finite() {
        c.clamp(0.0, 1023.0) as u16
    } else {
        IMU_CENTRE as u16
    }
}

fn from_counts(counts: u16, full_scale: f64) -> f64 {
    (f64::from(counts) - IMU_CENTRE) / IMU_CENTRE * full_scale
}

/// Angular rate (rad/s, body frame) → gyro counts.
#[must_use]
pub fn gyro_to_counts(rate: Vector3<f64>) -> [u16; 3] {
    [0, 1, 2].map(|i| to_counts(rate[i], GYRO_FULL_SCALE_RAD_S))
}

/// Gyro counts → angular rate, rad/s, body frame.
#[must_use]
pub fn counts_to_gyro(c: [u16; 3]) -> Vector3<f64> {
    Vector3::new(
        from_counts(c[0], GYRO_FULL_SCALE_RAD_S),
        from_counts(c[1], GYRO_FULL_SCALE_RAD_S),
        from_counts(c[2], GYRO_FULL_SCALE_RAD_S),
    )
}

/// Specific force (m/s², body frame) → accelerometer counts.
#[must_use]
pub fn accel_to_counts(f: Vector3<f64>) -> [u16; 3] {
    [0, 1, 2].map(|i| to_counts(f[i], ACCEL_FULL_SCALE_MPS2))
}

/// Accelerometer counts → specific force, m/s², body frame.
#[must_use]
pub fn counts_to_accel(c: [u16; 3]) -> Vector3<f64> {
    Vector3::new(
        from_counts(c[0], ACCEL_FULL_SCALE_MPS2),
        from_counts(c[1], ACCEL_FULL_SCALE_MPS2),
        from_counts(c[2], ACCEL_FULL_SCALE_MPS2),
    )
}

/// Where the four FSRs of `side` sit in its foot frame (x, y; on the sole plane), m, in the order
/// `[front-outer, front-inner, rear-inner, rear-outer]`: ±46 mm fore-aft and ±27 mm across around
/// the centre of the sole. `None` if the model has no sole.
#[must_use]
pub fn fsr_positions(model: &RobotModel, side: Side) -> Option<[[f64; 2]; 4]> {
    let f = model.sole_footprint(side)?;
    let cx = 0.5 * (f.x_min + f.x_max);
    let cy = 0.5 * (f.y_min + f.y_max);
    let out = side.outward();
    let (dx, dy) = (FSR_OFFSET_X_M, FSR_OFFSET_Y_M * out);
    Some([
        [cx + dx, cy + dy],
        [cx + dx, cy - dy],
        [cx - dx, cy - dy],
        [cx - dx, cy + dy],
    ])
}

/// The rectangle the four FSRs of `side` span, `[x_min, x_max, y_min, y_max]`, foot frame, m.
#[must_use]
pub fn fsr_rectangle(model: &RobotModel, side: Side) -> Option<[f64; 4]> {
    Some(crate::walking::polygon::bounding_box(&fsr_positions(
        model, side,
    )?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn conversions_round_trip_within_resolution() {
        for a in [-1.0, -0.3, 0.0, 0.5, 2.0] {
            assert!((ticks_to_angle(angle_to_ticks(a)) - a).abs() <= 0.5 / TICKS_PER_RAD + 1e-12);
        }
        assert_eq!(angle_to_ticks(100.0), 4095);
        assert_eq!(force_to_fsr(0.4), 0);
        assert_eq!(force_to_fsr(f64::NAN), 0);
        assert_eq!(force_to_fsr(100.0), 65535);
        assert_eq!(force_to_fsr(9.8), 9800);
        let g = Vector3::new(0.3, -1.0, 2.0);
        let back = counts_to_gyro(gyro_to_counts(g));
        assert!((back - g).abs().max() <= GYRO_FULL_SCALE_RAD_S / 1024.0 + 1e-12);
        let f = Vector3::new(0.0, 0.0, 9.81);
        assert!(
            (counts_to_accel(accel_to_counts(f)).z - 9.81).abs() < ACCEL_FULL_SCALE_MPS2 / 1024.0
        );
    }

    #[test]
    fn fsrs_sit_inside_the_sole() {
        let model = RobotModel::darwin_op().unwrap();
        for side in Side::BOTH {
            let f = model.sole_footprint(side).unwrap();
            let p = fsr_positions(&model, side).unwrap();
            for q in p {
                assert!(q[0] > f.x_min && q[0] < f.x_max && q[1] > f.y_min && q[1] < f.y_max);
            }
            // front-outer is outward of front-inner
            assert!((p[0][1] - p[1][1]) * side.outward() > 0.0);
            // The rectangle is the one the four span.
            let r = fsr_rectangle(&model, side).unwrap();
            for q in p {
                assert!(
                    [r[0], r[1]].iter().any(|x| (q[0] - x).abs() < 1e-12)
                        && [r[2], r[3]].iter().any(|y| (q[1] - y).abs() < 1e-12)
                );
            }
        }
    }
}
