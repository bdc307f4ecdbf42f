//! What the estimation layer hands the controller each tick: the measured capture point, ZMP,
//! foot pressures and body posture. World frame, SI.

use crate::model::Joints;

/// What the estimation layer measured, world frame, m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    /// Measured capture point ξ_c.
    pub cp: [f64; 2],
    /// Measured ZMP p_c (`None` when no foot is loaded).
    pub zmp: Option<[f64; 2]>,
    /// Centre of pressure and load of each foot `[left, right]` (`None`: not measured, or the
    /// foot is unloaded); the ankle damping control uses the support foot's in single support
    /// and each loaded foot's in double support (its edge guard).
    pub feet: [Option<FootPressure>; 2],
    /// Encoder angles and the torso's attitude (`None`: not measured). The swing leg's ankle
    /// levelling uses them.
    pub body: Option<BodyMeasurement>,
}

/// The measured posture of the body: encoder angles (rad, servo convention) and the torso's roll
/// and pitch from the IMU (rad, world frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyMeasurement {
    pub joints: Joints<f64>,
    pub torso_roll_rad: f64,
    pub torso_pitch_rad: f64,
}

/// Centre of pressure of one foot and the load on it, N.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FootPressure {
    /// In the foot's own frame (sole origin, x forward), m: what the ankle damping controls, so
    /// that it does not depend on where the estimate puts a lightly loaded foot.
    pub cop: [f64; 2],
    pub load_n: f64,
}
