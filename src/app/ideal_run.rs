//! Runs a controller through a scenario on the ideal LIPM plant: what `plan` walks on, and the
//! walking method's scenario tests.

use crate::controller::{Controller, TickOutput};
use crate::input::script::ScriptedRun;
use crate::scenario::Scenario;
#[cfg(test)]
use crate::walking::{events::WalkEvent, walker::PhaseKind};
use capwalk_core::ideal_lipm::IdealLipm;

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
    use crate::controller::RunChoices;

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
        let mut controller =
            Controller::new(&config, &RunChoices::from_config(&config)).expect("ok");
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
