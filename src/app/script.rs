//! Drives a controller from a scenario script: the scripted input shared by `plan` and the
//! backends' scripted runs.

use crate::controller::{Controller, Measurement, TickOutput, WalkRequest};
use crate::scenario::{Progress, Scenario, ScriptPlayer};
use crate::walking::events::WalkEvent;
use crate::walking::walker::PhaseKind;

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

/// The ideal LIPM as a plant: its ZMP is exactly the desired ZMP p_d the controller asks for, held
/// over the period, and its CP moves as the pendulum says, ξ ← p_d + e^{ΔT/Tc}(ξ − p_d).
///
/// This is what `capwalk plan` walks on. It starts on the nominal CP and, with the exact reference,
/// stays on it (p_d is then the nominal ZMP). With the paper's reference it follows ξ_ref, which
/// differs from the nominal CP by the approximation; copying the nominal CP into the measurement
/// instead would turn that difference into p_d amplified by Tc/ΔT ≈ 28 (SPEC §3.9), a plant no
/// robot is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IdealLipm {
    cp: [f64; 2],
    zmp: [f64; 2],
}

impl IdealLipm {
    /// The plant at the controller's nominal state.
    #[must_use]
    pub fn new(controller: &Controller) -> Self {
        let m = controller.ideal_measurement();
        Self {
            cp: m.cp,
            zmp: m.zmp.unwrap_or(m.cp),
        }
    }

    /// What the plant's sensors read now.
    #[must_use]
    pub fn measurement(&self) -> Measurement {
        Measurement {
            cp: self.cp,
            zmp: Some(self.zmp),
            feet: [None; 2],
            body: None,
        }
    }

    /// One period under the controller's output.
    pub fn step(&mut self, out: &TickOutput, tc: f64, dt_s: f64) {
        let e = (dt_s / tc).exp();
        let p = out.desired_zmp;
        self.cp = [
            p[0] + e * (self.cp[0] - p[0]),
            p[1] + e * (self.cp[1] - p[1]),
        ];
        self.zmp = p;
    }
}

/// Runs a controller through a whole scenario on the [`IdealLipm`], calling `each` with every
/// output. Returns the number of ticks, or `None` if the scenario did not end within its
/// `max_duration`.
pub fn run_ideal(
    controller: &mut Controller,
    scenario: &Scenario,
    mut each: impl FnMut(&TickOutput),
) -> Option<u64> {
    let mut run = ScriptedRun::new(scenario);
    let mut plant = IdealLipm::new(controller);
    let (tc, dt) = (controller.lipm().tc(), controller.dt_s());
    let max_ticks = (scenario.max_duration / dt).ceil() as u64;
    for tick in 1..=max_ticks {
        let request = run.request(scenario, controller.output());
        let out = controller.tick(&request, &plant.measurement());
        plant.step(out, tc, dt);
        each(out);
        if run.observe(out) {
            return Some(tick);
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::controller::Setup;

    /// A scenario that stands in the middle (the start/stop button) and walks again: the robot
    /// comes to rest, starts again, and the scenario ends only at its final stand.
    #[test]
    fn a_scripted_stand_and_walk_stops_and_starts_the_robot() {
        let config = Config::default_config().expect("config");
        let scenario = Scenario::from_toml_str(
            "name = \"stand-walk\"\nunits = \"paper\"\nfirst_swing = \"right\"\nregion = \
             \"paper\"\ninitial = [0.4, 0.4, 0.4, 0.4, 3, 3, 7.4, 7.4, 0, 0]\nmax_duration = \
             30\n\n[[stand]]\ntime = 3.0\n\n[[walk]]\ntime = 7.0\n\n[[stand]]\ntime = 10.0\n",
            std::path::Path::new("stand-walk.toml"),
        )
        .expect("parses");
        let mut controller = Controller::new(&config, &Setup::from_config(&config)).expect("ok");
        let (mut starts, mut stops, mut standing_between) = (0, 0, false);
        let ticks = run_ideal(&mut controller, &scenario, |out| {
            for e in out.events.iter() {
                match e {
                    WalkEvent::Started { .. } => starts += 1,
                    WalkEvent::Stopped { .. } => stops += 1,
                    _ => {}
                }
            }
            if (6.0..7.0).contains(&out.t_s) {
                standing_between |= out.phase == PhaseKind::Standing;
            }
        })
        .expect("the scenario ends");
        assert_eq!((starts, stops), (2, 2));
        assert!(standing_between, "standing before the [[walk]]");
        assert!(ticks as f64 * controller.dt_s() > 10.0);
    }
}
