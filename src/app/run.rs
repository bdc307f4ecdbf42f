//! `capwalk run --input script`: a scenario on the simulated robot at full speed (see
//! [`super::session`] for the loop itself), and what a run reports.

use std::path::PathBuf;

use super::summary::{RunError, RunSummary};
use crate::backend::sim::SimParams;
use crate::config::Config;
use crate::controller::{RunChoices, Stabilizer};
use crate::input::script::ScriptInput;
use crate::scenario::Scenario;
use crate::walking::reference_cp::ReferenceMode;

/// How a run is made.
#[derive(Debug, Clone)]
pub struct RunOptions {
    pub stabilizer: Stabilizer,
    pub reference: ReferenceMode,
    pub sim: SimParams,
    /// Save the recording here.
    pub save: Option<PathBuf>,
    /// Feed the controller the simulator's true CP and ZMP instead of the estimate.
    pub use_truth: bool,
}

/// Runs `scenario` on the simulator at full speed (not paced), recording to `options.save`.
pub fn run_sim(
    config: &Config,
    scenario: &Scenario,
    options: &RunOptions,
) -> Result<RunSummary, RunError> {
    let live = super::live::LiveOptions {
        backend: super::backends::BackendChoice::Sim(options.sim),
        use_truth: options.use_truth,
        setup: RunChoices {
            first_swing: scenario.first_swing,
            region: scenario.region,
            reference: options.reference,
            stabilizer: options.stabilizer,
        },
        sinks: crate::viz::Sinks {
            save: options.save.clone(),
            ..crate::viz::Sinks::default()
        },
        paced: false,
        max_duration_s: Some(scenario.max_duration),
        status: false,
    };
    let never = std::sync::atomic::AtomicBool::new(false);
    let mut input = ScriptInput::new(scenario.clone());
    Ok(super::live::run_live(config, &live, &scenario.name, &mut input, &never)?.run)
}
