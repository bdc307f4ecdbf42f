//! The scripted input: a scenario file's commands and pushes (method.md §5, §7), through the same
//! [`Input`] trait as the devices.

use super::{Action, Input, Intent, PollContext};
use crate::controller::{TickOutput, WalkRequest};
use crate::scenario::{Progress, Scenario, ScriptPlayer};
use crate::walking::events::WalkEvent;
use crate::walking::walker::PhaseKind;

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

/// Where a scripted run is: the script player and what it has seen of the walk.
#[derive(Debug, Clone)]
pub struct ScriptedRun {
    player: ScriptPlayer,
    landed: u32,
    walked: bool,
    /// The last request asked to stand.
    asks_to_stand: bool,
    /// A `[[walk]]` entry has yet to fire.
    walk_pending: bool,
}

impl ScriptedRun {
    /// A run of `scenario` from its start.
    #[must_use]
    pub fn new(scenario: &Scenario) -> Self {
        Self {
            player: ScriptPlayer::new(scenario),
            landed: 0,
            walked: false,
            asks_to_stand: false,
            walk_pending: false,
        }
    }

    /// Where the walk stands for the script's triggers, given the last output.
    #[must_use]
    pub fn progress(&self, last: &TickOutput) -> Progress {
        Progress {
            t_s: last.t_s,
            landed: self.landed,
            single_support: (last.phase == PhaseKind::SingleSupport)
                .then_some((last.step, last.phase_elapsed_s)),
        }
    }

    /// The request for the next tick, given the last output.
    pub fn request(&mut self, scenario: &Scenario, last: &TickOutput) -> WalkRequest {
        let progress = self.progress(last);
        let command = self.player.command_at(scenario, &progress);
        let walk = self.player.walk_at(scenario, &progress);
        self.asks_to_stand = !walk;
        self.walk_pending = self.player.walk_pending(scenario);
        WalkRequest { walk, command }
    }

    /// Takes note of a tick's output. Returns `true` once the scenario is over: the robot stands
    /// again after having walked, the script asks to stand, and no `[[walk]]` is left to come.
    pub fn observe(&mut self, out: &TickOutput) -> bool {
        for e in out.events.iter() {
            if matches!(e, WalkEvent::Landing { .. }) {
                self.landed += 1;
            }
        }
        if out.phase != PhaseKind::Standing {
            self.walked = true;
        }
        self.walked && out.phase == PhaseKind::Standing && self.asks_to_stand && !self.walk_pending
    }
}
