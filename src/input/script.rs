//! The scripted input: a scenario file's commands and pushes (SPEC §5, §7), through the same
//! [`Input`] trait as the devices.

use super::{Action, Input, Intent, PollContext};
use crate::app::script::ScriptedRun;
use crate::controller::TickOutput;
use crate::scenario::{Scenario, ScriptPlayer};

/// Plays a scenario: its commands at their triggers, its pushes, its stop.
#[derive(Debug, Clone)]
pub struct ScriptInput {
    scenario: Scenario,
    run: ScriptedRun,
    pushes: ScriptPlayer,
}

impl ScriptInput {
    /// The scenario from its start.
    #[must_use]
    pub fn new(scenario: Scenario) -> Self {
        Self {
            run: ScriptedRun::new(&scenario),
            pushes: ScriptPlayer::new(&scenario),
            scenario,
        }
    }

    /// The scenario played.
    #[must_use]
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }
}

impl Input for ScriptInput {
    fn name(&self) -> &str {
        &self.scenario.name
    }

    fn poll(&mut self, ctx: &PollContext<'_>) -> Intent {
        let progress = self.run.progress(ctx.last);
        let mut intent = Intent::request(self.run.request(&self.scenario, ctx.last));
        if let Some(impulse) = self.pushes.pushes_at(&self.scenario, &progress) {
            intent.actions.push(Action::Push(impulse));
        }
        intent
    }

    fn observe(&mut self, out: &TickOutput) -> bool {
        self.run.observe(out)
    }

    fn help(&self) -> String {
        format!("scenario {} (Ctrl-C ends the run)", self.scenario.name)
    }
}
