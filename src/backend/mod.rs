//! Backends: where joint targets go and sensor frames come from. One small trait, the same for the
//! simulator, the real robot and the bus emulator (SPEC §4). A backend knows nothing of the
//! walking method: it gets joint angles and gives raw sensor readings.
//!
//! May use everything below the app: the model, sensors, rapier3d (simulator), serialport (robot).

pub mod sim;

use crate::model::Joints;
use crate::sensors::SensorFrame;

/// Why a backend stopped working.
#[derive(Debug, thiserror::Error)]
pub enum BackendError {
    #[error("simulator: {0}")]
    Sim(#[from] sim::SimError),
}

/// A robot, simulated or real, driven one control period at a time.
pub trait Backend {
    /// Sends the joint targets (servo convention, rad) for the next control period and lets the
    /// period pass (the simulator steps its physics; the real robot waits for its tick).
    fn write_targets(&mut self, targets: &Joints<f64>, period_s: f64) -> Result<(), BackendError>;

    /// The sensors at the end of the last period, raw units.
    fn read_sensors(&mut self) -> Result<SensorFrame, BackendError>;
}
