//! The scripted input: a scenario file's commands and pushes (SPEC §5, §7), through the same
//! [`Input`] trait as the devices.

use super::{Action, Input, Intent, PollContext};
use crate::app::script::ScriptedRun;
use crate::controller::TickOutput;
use crate::scenario::{Progress, Scenario, ScriptPlayer};
use crate::walking::walker::PhaseKind;

/// Plays a scenario: its commands at their triggers, its pushes, its stop.
#[derive(Debug, Clone)]
pub struct ScriptInput {
    scenario: Scenario,
    run: ScriptedRun,
    pushes: ScriptPlayer,
    landed: u32,
}

impl ScriptInput {
    /// The scenario from its start.
    #[must_use]
    pub fn new(scenario: Scenario) -> Self {
        Self {
            run: ScriptedRun::new(&scenario),
            pushes: ScriptPlayer::new(&scenario),
            scenario,
            landed: 0,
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
        let last = ctx.last;
        let progress = Progress {
            t_s: last.t_s,
            landed: self.landed,
            single_support: (last.phase == PhaseKind::SingleSupport)
                .then_some((last.step, last.phase_elapsed_s)),
        };
        let mut intent = Intent::request(self.run.request(&self.scenario, last));
        if let Some(impulse) = self.pushes.pushes_at(&self.scenario, &progress) {
            intent.actions.push(Action::Push(impulse));
        }
        intent
    }

    fn observe(&mut self, out: &TickOutput) -> bool {
        self.landed += out
            .events
            .iter()
            .filter(|e| matches!(e, crate::walking::events::WalkEvent::Landing { .. }))
            .count() as u32;
        self.run.observe(out)
    }

    fn help(&self) -> String {
        format!("scenario {} (Ctrl-C ends the run)", self.scenario.name)
    }
}
