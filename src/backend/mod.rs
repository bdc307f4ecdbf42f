//! Backends: where joint targets go and sensor frames come from. One small trait, the same for the
//! simulator, the real robot over its bus and the bus emulator (method.md §4). A backend knows nothing
//! of the walking method: it gets joint angles and gives raw sensor readings.
//!
//! May use everything below the app: the model, sensors, rapier3d (simulator), the bus
//! (robot).

pub mod mx28;
pub mod robot;
pub mod sensor_model;
pub mod sim;

use crate::model::Joints;
use crate::sensors::SensorFrame;

pub use sim::GroundTruth;

/// Why a backend stopped working.
#[derive(Debug, thiserror::Error)]
pub enum BackendError {
    #[error("simulator: {0}")]
    Sim(#[from] sim::SimError),
    /// The robot or its bus (the message says which device and what).
    #[error("robot: {0}")]
    Robot(String),
}

/// How serious a backend's notice is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Severity {
    /// Worth knowing (a retried timeout).
    Info,
    /// Something is wrong but walking may go on (a servo running hot).
    Warning,
    /// Walking must stop: hold the posture (a servo gone, an FSR board silent).
    Stop,
}

/// Something a backend wants the person (status line, event log) and the loop to know.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Notice {
    pub severity: Severity,
    pub text: String,
}

/// How every backend gets from power-on to its start posture: the joint targets go from `from`
/// to `to` on a cosine ramp over `ramp_s`, then hold `to` for `hold_s`, one `step` per control
/// period `dt_s`.
pub fn ramp<E>(
    from: &Joints<f64>,
    to: &Joints<f64>,
    (ramp_s, hold_s, dt_s): (f64, f64, f64),
    mut step: impl FnMut(&Joints<f64>) -> Result<(), E>,
) -> Result<(), E> {
    let ticks = (ramp_s / dt_s).ceil().max(1.0) as usize;
    for k in 1..=ticks {
        let s = 0.5 - 0.5 * (std::f64::consts::PI * k as f64 / ticks as f64).cos();
        step(&Joints::from_fn(|j| from[j] + s * (to[j] - from[j])))?;
    }
    for _ in 0..(hold_s / dt_s).round() as usize {
        step(to)?;
    }
    Ok(())
}

/// A robot, simulated or real, driven one control period at a time.
pub trait Backend {
    /// Brings the robot from wherever it is to `start` (servo convention, rad), slowly, and lets
    /// it settle there.
    fn prepare(&mut self, start: &Joints<f64>) -> Result<(), BackendError>;

    /// Sends the joint targets (servo convention, rad) for the next control period and lets the
    /// period pass (the simulator steps its physics; the robot exchanges one cycle on its bus).
    fn step(&mut self, targets: &Joints<f64>) -> Result<(), BackendError>;

    /// The sensors at the end of the last period, raw units.
    fn sensors(&self) -> SensorFrame;

    /// Whether the encoders of [`Backend::sensors`] are measured angles. `false` for the real
    /// robot, whose bus reports the goals sent (there is no time to read 20 present positions
    /// every 5 ms): then nothing that needs a measured joint angle (the swing ankle levelling)
    /// may use them.
    fn encoders_measured(&self) -> bool {
        true
    }

    /// What really happened (simulator only), for the viewer and tests, never for control.
    fn truth(&self) -> Option<GroundTruth> {
        None
    }

    /// Pushes the torso (simulator only): horizontal impulse, world, N·s. `false`: this backend
    /// cannot.
    fn push(&mut self, impulse: [f64; 2]) -> bool {
        let _ = impulse;
        false
    }

    /// Switches every servo's torque off: a deliberate act, never an exit path.
    fn torque_off(&mut self) -> Result<(), BackendError> {
        Ok(())
    }

    /// Notices since the last call (faults, retries), oldest first.
    fn take_notices(&mut self) -> Vec<Notice> {
        Vec::new()
    }

    /// The bus's counts (real robot only), for the status line and the recording.
    fn bus_stats(&self) -> Option<robot::BusStats> {
        None
    }

    /// Short name for recordings and the status line.
    fn name(&self) -> &str;
}
