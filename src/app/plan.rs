//! `capwalk plan`: the whole method on the ideal LIPM for a scenario, reporting every
//! manipulation and landing (SI units, support foot frame for P and Q).

use serde::Serialize;

use crate::Side;
use crate::config::Config;
use crate::controller::{Controller, ControllerError, RunChoices};
use crate::scenario::Scenario;
use crate::walking::command::Placement;
use crate::walking::events::{Outcome, WalkEvent};
use crate::walking::feasibility::ZmpRegion;
use crate::walking::reference_cp::ReferenceMode;

/// Why a plan could not be made.
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    #[error(transparent)]
    Controller(#[from] ControllerError),
}

/// A placement with the field names of method.md §3.2, SI.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[allow(non_snake_case)]
pub struct PlacementJson {
    pub F_l: f64,
    pub F_r: f64,
    pub S_l: f64,
    pub S_r: f64,
    pub theta_l: f64,
    pub theta_r: f64,
}

impl From<&Placement> for PlacementJson {
    fn from(p: &Placement) -> Self {
        let [f_l, f_r, s_l, s_r, t_l, t_r] = p.to_array();
        Self {
            F_l: f_l,
            F_r: f_r,
            S_l: s_l,
            S_r: s_r,
            theta_l: t_l,
            theta_r: t_r,
        }
    }
}

/// One reported event.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
#[allow(non_snake_case)]
pub enum PlanEvent {
    Start {
        t: f64,
        first_swing: Side,
    },
    Manipulation {
        t: f64,
        step: u32,
        swing: Side,
        reason: &'static str,
        remaining_before: f64,
        P: f64,
        /// Sagittal switch time (= T for the paper's constant P), s.
        Psw: f64,
        Q: f64,
        T: f64,
        Tsw: f64,
        lambda: f64,
        feasible: bool,
        outcome: &'static str,
        commanded: PlacementJson,
        applied: PlacementJson,
    },
    Landing {
        t: f64,
        step: u32,
        foot: Side,
        x: f64,
        y: f64,
        yaw: f64,
    },
    Stop {
        t: f64,
    },
}

/// The whole report (`--json` prints it as one object).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PlanReport {
    pub scenario: String,
    pub zc: f64,
    pub tc: f64,
    pub dt: f64,
    pub first_swing: Side,
    pub reference: ReferenceMode,
    pub region: ZmpRegion,
    /// Steps landed.
    pub steps: u32,
    /// Time until standing again (or until `max_duration`), s.
    pub duration: f64,
    /// Whether the scenario ended standing within its `max_duration` (a random drive's scenario
    /// may end walking: its plan is shown up to `max_duration`).
    pub finished: bool,
    pub events: Vec<PlanEvent>,
}

fn outcome_name(o: Outcome) -> &'static str {
    match o {
        Outcome::AsCommanded => "as_commanded",
        Outcome::Modified => "modified",
        Outcome::KeptPrevious => "kept_previous",
        Outcome::NothingFeasible => "previous_outside_region",
        Outcome::NoSolution => "no_solution",
        Outcome::Recovering => "recovering",
    }
}

impl PlanEvent {
    /// The report's form of a walking event, if it is one the plan reports.
    #[must_use]
    pub fn from_walk_event(e: &WalkEvent) -> Option<PlanEvent> {
        Some(match *e {
            WalkEvent::Started { t_s, first_swing } => PlanEvent::Start {
                t: t_s,
                first_swing,
            },
            WalkEvent::Manipulation(m) => PlanEvent::Manipulation {
                t: m.t_s,
                step: m.step,
                swing: m.swing,
                reason: m.reason.name(),
                remaining_before: m.remaining_before_s,
                P: m.plan.p,
                Psw: m.plan.p_switch_s,
                Q: m.plan.q,
                T: m.plan.duration_s,
                Tsw: m.plan.switch_s,
                lambda: m.lambda,
                feasible: m.feasible(),
                outcome: outcome_name(m.outcome),
                commanded: (&m.commanded).into(),
                applied: (&m.applied).into(),
            },
            WalkEvent::Landing {
                t_s,
                step,
                foot,
                pose,
            } => PlanEvent::Landing {
                t: t_s,
                step,
                foot,
                x: pose.x,
                y: pose.y,
                yaw: pose.yaw,
            },
            WalkEvent::Stopped { t_s } => PlanEvent::Stop { t: t_s },
            _ => return None,
        })
    }
}

/// Runs the plan of `scenario` with `config` (the scenario's region and first leg win over the
/// configuration's), and also returns every event as people read them.
pub fn plan(
    config: &Config,
    scenario: &Scenario,
    reference: ReferenceMode,
) -> Result<(PlanReport, Vec<String>), PlanError> {
    let setup = RunChoices {
        first_swing: scenario.first_swing,
        region: scenario.region,
        reference,
        stabilizer: crate::controller::Stabilizer::Cp,
    };
    let mut controller = Controller::new(config, &setup)?;
    let mut events = Vec::new();
    let mut lines = Vec::new();
    let mut steps = 0;
    let mut end = 0.0;
    let finished = super::ideal_run::run_ideal(&mut controller, scenario, |out| {
        for e in out.events.iter() {
            lines.push(format!("{:8.3} s  {e}", e.t_s()));
            if let WalkEvent::Landing { step, .. } = e {
                steps = *step;
            }
            events.extend(PlanEvent::from_walk_event(e));
        }
        end = out.t_s;
    });
    let lipm = controller.lipm();
    Ok((
        PlanReport {
            scenario: scenario.name.clone(),
            zc: lipm.zc(),
            tc: lipm.tc(),
            dt: controller.dt_s(),
            first_swing: scenario.first_swing,
            reference,
            region: scenario.region,
            steps,
            duration: end,
            finished: finished.is_some(),
            events,
        },
        lines,
    ))
}
