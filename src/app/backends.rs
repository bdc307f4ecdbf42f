//! Which backend a run drives, and opening it (SPEC §4).

use super::run::RunError;
use crate::backend::Backend;
use crate::backend::sim::{SimParams, Simulator};
use crate::config::Config;
use crate::model::RobotModel;

/// The robot a run drives.
#[derive(Debug, Clone, PartialEq)]
pub enum BackendChoice {
    /// The rapier3d simulation.
    Sim(SimParams),
}

/// Opens the backend, ready for [`Backend::prepare`].
pub fn open(
    choice: &BackendChoice,
    model: &RobotModel,
    config: &Config,
) -> Result<Box<dyn Backend>, RunError> {
    match choice {
        BackendChoice::Sim(params) => {
            Ok(Box::new(Simulator::new(model, *params, config.control.dt)?))
        }
    }
}
