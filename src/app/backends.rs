//! Which backend a run drives, and opening it (method.md §4).

use super::summary::RunError;
use crate::backend::AnyBackend;
use crate::backend::robot::{Robot, open_port};
use crate::backend::sim::{SimParams, Simulator};
use crate::config::Config;
use crate::model::RobotModel;

/// The robot a run drives.
// Made once per run: the simulator's parameters need no box.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
pub enum BackendChoice {
    /// The rapier3d simulation.
    Sim(SimParams),
    /// The real robot (or the bus emulator) on a serial port.
    Robot(RobotPort),
}

/// Where the real robot is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RobotPort {
    /// The serial port of the CM-730, e.g. `/dev/ttyUSB0` (or an emulator's `/dev/pts/N`).
    pub path: String,
    /// Every bus tick waits for its time (ramp included). Off only for an emulator in lockstep
    /// (`capwalk emulate`, tests): a real robot driven faster than real time would jerk.
    pub pace: bool,
}

/// Opens the backend, ready for [`crate::backend::Backend::prepare`]. For the robot: opens the port, powers
/// the servos and reads them (see [`Robot::connect`]).
pub fn open(
    choice: &BackendChoice,
    model: &RobotModel,
    config: &Config,
) -> Result<AnyBackend, RunError> {
    match choice {
        BackendChoice::Sim(params) => Ok(AnyBackend::Simulated(Box::new(Simulator::new(
            model,
            *params,
            config.servo,
            config.control.dt,
        )?))),
        BackendChoice::Robot(port) => {
            let serial = open_port(&port.path).map_err(crate::backend::BackendError::from)?;
            let robot = Robot::connect(
                serial,
                &config.robot,
                config.servo,
                model,
                config.control.dt,
                port.pace,
            )
            .map_err(crate::backend::BackendError::from)?;
            Ok(AnyBackend::Real(Box::new(robot)))
        }
    }
}
