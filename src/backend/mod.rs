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
    /// The robot or its bus (which device and what).
    #[error("robot: {0}")]
    Robot(#[from] robot::RobotError),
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

/// A robot, simulated or real, driven one control period at a time: what every backend does.
/// What only a simulator or only a real robot can do is in [`SimulatedRobot`] and [`RealRobot`],
/// and a run holds its backend as an [`AnyBackend`] that says which it is.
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
    fn encoders_measured(&self) -> bool;

    /// Notices since the last call (faults, retries), oldest first.
    fn take_notices(&mut self) -> Vec<Notice> {
        Vec::new()
    }

    /// Short name for recordings and the status line.
    fn name(&self) -> &str;
}

/// What only a simulator can do.
pub trait SimulatedRobot: Backend {
    /// What really happened, for the viewer, the metrics and tests; never for control (except
    /// `--use-truth`, which says so).
    fn truth(&self) -> GroundTruth;

    /// Pushes the torso: a horizontal impulse, world frame, N·s.
    fn push(&mut self, impulse: [f64; 2]);
}

/// What only a real robot (or the bus emulator standing in for one) can do.
pub trait RealRobot: Backend {
    /// Switches every servo's torque off: a deliberate act, never an exit path.
    fn torque_off(&mut self) -> Result<(), BackendError>;

    /// The bus's counts since connect, for the status line and the recording.
    fn bus_stats(&self) -> robot::BusStats;
}

/// A backend, and which kind it is: what a run may ask of it follows from the kind.
pub enum AnyBackend {
    Simulated(Box<dyn SimulatedRobot>),
    Real(Box<dyn RealRobot>),
}

impl AnyBackend {
    /// The part every backend has.
    #[must_use]
    pub fn common(&self) -> &dyn Backend {
        match self {
            AnyBackend::Simulated(b) => b.as_ref(),
            AnyBackend::Real(b) => b.as_ref(),
        }
    }

    /// The part every backend has, to drive it.
    pub fn common_mut(&mut self) -> &mut dyn Backend {
        match self {
            AnyBackend::Simulated(b) => b.as_mut(),
            AnyBackend::Real(b) => b.as_mut(),
        }
    }

    /// The simulator's truth; a real robot has none.
    #[must_use]
    pub fn truth(&self) -> Option<GroundTruth> {
        match self {
            AnyBackend::Simulated(b) => Some(b.truth()),
            AnyBackend::Real(_) => None,
        }
    }

    /// The bus's counts; a simulator has no bus.
    #[must_use]
    pub fn bus_stats(&self) -> Option<robot::BusStats> {
        match self {
            AnyBackend::Simulated(_) => None,
            AnyBackend::Real(b) => Some(b.bus_stats()),
        }
    }
}
