//! `capwalk run --backend sim`: the closed loop on the simulated robot. Each control period:
//! sensors → estimation → controller → joint targets → simulator, with the scenario's commands and
//! pushes, fall detection, and a recording. Ground truth is only logged and measured against,
//! never fed back (unless `use_truth` asks for it, to separate estimation from control).

use std::path::PathBuf;

use nalgebra::Vector2;
use serde::Serialize;

use super::script::ScriptedRun;
use crate::Side;
use crate::backend::sim::{GroundTruth, SimError, SimParams, Simulator};
use crate::config::Config;
use crate::controller::{Controller, ControllerError, Measurement, Setup, Stabilizer, TickOutput};
use crate::estimation::com::ground_pose;
use crate::estimation::{Estimate, EstimationError, Estimator, EstimatorParams};
use crate::model::{ModelError, RobotModel};
use crate::scenario::{Progress, Scenario, ScriptPlayer};
use crate::viz::{Frame, Recorder, VizError};
use crate::walking::events::WalkEvent;
use crate::walking::geometry::Pose2;
use crate::walking::polygon::ConvexPolygon;
use crate::walking::reference_cp::ReferenceMode;
use crate::walking::walker::PhaseKind;

/// Torso tilt beyond which the robot has fallen, rad.
pub const FALL_TILT_RAD: f64 = 0.6;
/// Torso height below which it has fallen, as a share of the walking height.
pub const FALL_HEIGHT_SHARE: f64 = 0.6;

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

/// Why a run could not be made or went on.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(transparent)]
    Model(#[from] ModelError),
    #[error(transparent)]
    Controller(#[from] ControllerError),
    #[error(transparent)]
    Sim(#[from] SimError),
    #[error(transparent)]
    Estimation(#[from] EstimationError),
    #[error(transparent)]
    Viz(#[from] VizError),
}

/// Where a foot landed against where the plan put it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LandingError {
    pub step: u32,
    pub foot: Side,
    /// Horizontal distance between where the plan put the foot relative to the support foot and
    /// where it is relative to the real support foot, at the end of the next double support, m.
    pub error_m: f64,
    /// Horizontal distance between planned and real sole origin in the world (accumulates the
    /// slip of every earlier stance), m.
    pub drift_m: f64,
}

/// What a run did (the test criteria of the simulator issue).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunSummary {
    pub scenario: String,
    pub duration_s: f64,
    pub steps: u32,
    /// Time and reason of a fall.
    pub fall: Option<(f64, String)>,
    /// Whether the scenario ran to its end (standing again).
    pub finished: bool,
    /// ‖ξ_ref − ξ_c‖ over the walk, m.
    pub cp_error_rms_m: f64,
    pub cp_error_max_m: f64,
    /// Share of single-support ticks with the measured ZMP inside the allowable region.
    pub zmp_in_region_share: f64,
    /// Single-support ticks on which an FSR of the support foot read 0.
    pub support_unloaded_ticks: u32,
    pub single_support_ticks: u32,
    pub landings: Vec<LandingError>,
    /// ‖estimated − true COM‖ (horizontal) over the walk, each relative to the more loaded foot
    /// (the estimate stands on the planned feet, the truth on the real ones), m.
    pub com_estimate_error_rms_m: f64,
    /// Simulated seconds per wall-clock second.
    pub real_time_factor: f64,
    /// Why the recording stopped early or could not be written (the run itself went on).
    pub recording_error: Option<String>,
}

#[derive(Default)]
struct Stats {
    cp_sq: f64,
    cp_max: f64,
    cp_n: u32,
    ss: u32,
    ss_in_region: u32,
    unloaded: u32,
    com_sq: f64,
    com_n: u32,
}

/// Runs `scenario` on the simulator, calling `each` with every tick's output, estimate and truth.
pub fn run_sim(
    config: &Config,
    scenario: &Scenario,
    options: &RunOptions,
    mut each: impl FnMut(&TickOutput, &Estimate, &GroundTruth),
) -> Result<RunSummary, RunError> {
    let setup = Setup {
        first_swing: scenario.first_swing,
        region: scenario.region,
        reference: options.reference,
        stabilizer: options.stabilizer,
    };
    let mut controller = Controller::new(config, &setup)?;
    let model = RobotModel::darwin_op()?;
    let dt = controller.dt_s();
    let mut sim = Simulator::new(&model, options.sim, dt)?;
    let mut recorder = match &options.save {
        Some(path) => Recorder::to_file(path, &scenario.name)?,
        None => Recorder::disabled(),
    };
    let result = closed_loop(
        config,
        scenario,
        options,
        &mut controller,
        &model,
        &mut sim,
        &mut recorder,
        &mut each,
    );
    // The recording says why a run ended early and is flushed on every exit path.
    if let Err(e) = &result {
        recorder.event(sim.time_s(), &format!("aborted: {e}"), true);
    }
    let flushed = recorder.flush();
    let mut summary = result?;
    summary.recording_error = recorder
        .failure()
        .map(str::to_owned)
        .or_else(|| flushed.err().map(|e| e.to_string()));
    Ok(summary)
}

#[allow(clippy::too_many_arguments)]
fn closed_loop(
    config: &Config,
    scenario: &Scenario,
    options: &RunOptions,
    controller: &mut Controller,
    model: &RobotModel,
    sim: &mut Simulator,
    recorder: &mut Recorder,
    each: &mut impl FnMut(&TickOutput, &Estimate, &GroundTruth),
) -> Result<RunSummary, RunError> {
    let dt = controller.dt_s();
    let wall = std::time::Instant::now();
    sim.ramp_to(&controller.output().joints, 1.5, 0.5)?;
    let mut estimator = Estimator::new(model, controller.lipm().tc(), EstimatorParams::default())?;
    for _ in 0..100 {
        sim.step_period(&controller.output().joints)?;
        estimator.update(&sim.sensors(), &planned_feet(controller.output()), dt);
    }
    let t0 = sim.time_s();
    let mut run = ScriptedRun::new(scenario);
    let mut pushes = ScriptPlayer::new(scenario);
    let mut stats = Stats::default();
    let mut landings = Vec::new();
    let mut pending: Vec<(u32, Side, Pose2, Pose2)> = Vec::new();
    let mut steps = 0;
    let mut fall = None;
    let mut finished = false;
    let max_ticks = (scenario.max_duration / dt).ceil() as u64;
    for _ in 0..max_ticks {
        let frame = sim.sensors();
        let estimate = *estimator.update(&frame, &planned_feet(controller.output()), dt);
        let truth = sim.truth();
        let last = controller.output();
        let progress = Progress {
            t_s: last.t_s,
            landed: steps,
            single_support: (last.phase == PhaseKind::SingleSupport)
                .then_some((last.step, last.phase_elapsed_s)),
        };
        if let Some(impulse) = pushes.pushes_at(scenario, &progress) {
            sim.push(impulse);
            recorder.event(
                last.t_s,
                &format!(
                    "push: ({:.2}, {:.2}) N·s on the torso",
                    impulse[0], impulse[1]
                ),
                true,
            );
        }
        let request = run.request(scenario, last);
        let measurement = if options.use_truth {
            true_measurement(&truth, controller.lipm().tc(), &estimate)
        } else {
            estimate.measurement()
        };
        let out = controller.tick(&request, &measurement);
        sim.step_period(&out.joints)?;
        let walking = out.phase != PhaseKind::Standing;
        if walking {
            let e = Vector2::from(out.nominal.reference_cp) - Vector2::from(measurement.cp);
            stats.cp_sq += e.norm_squared();
            stats.cp_max = stats.cp_max.max(e.norm());
            stats.cp_n += 1;
            // The estimate is anchored on the planned feet, the truth stands on the real ones:
            // compare the COM relative to the more loaded foot in each.
            let side = if estimate.foot_load_n[0] >= estimate.foot_load_n[1] {
                Side::Left
            } else {
                Side::Right
            };
            let est = estimate.feet[side.index()]
                .inverse_transform_point([estimate.com[0], estimate.com[1]]);
            let real = ground_pose(&truth.soles[side.index()])
                .inverse_transform_point([truth.com[0], truth.com[1]]);
            stats.com_sq += (est[0] - real[0]).powi(2) + (est[1] - real[1]).powi(2);
            stats.com_n += 1;
        }
        if let (PhaseKind::SingleSupport, Some(swing)) = (out.phase, out.swing) {
            stats.ss += 1;
            let region = ConvexPolygon::hull(&out.region);
            if estimate.zmp.is_some_and(|z| region.contains(z)) {
                stats.ss_in_region += 1;
            }
            if frame.fsr[swing.other().index()].contains(&0) {
                stats.unloaded += 1;
            }
        }
        for e in out.events.iter() {
            if let WalkEvent::Landing {
                step, foot, pose, ..
            } = *e
            {
                steps = step;
                pending.push((step, foot, pose, out.footholds[foot.other().index()]));
            }
        }
        // A landing is judged once the foot has settled: at the end of the double support.
        if out.phase == PhaseKind::SingleSupport || out.phase == PhaseKind::Standing {
            for (step, foot, planned, planned_support) in pending.drain(..) {
                let real = ground_pose(&truth.soles[foot.index()]);
                let real_support = ground_pose(&truth.soles[foot.other().index()]);
                let rel_plan = planned_support.inverse().compose(&planned);
                let rel_real = real_support.inverse().compose(&real);
                landings.push(LandingError {
                    step,
                    foot,
                    error_m: (rel_plan.x - rel_real.x).hypot(rel_plan.y - rel_real.y),
                    drift_m: (planned.x - real.x).hypot(planned.y - real.y),
                });
            }
        }
        recorder.log(&Frame {
            out,
            estimate: &estimate,
            true_com: Some(truth.com),
        });
        each(out, &estimate, &truth);
        let height = config.posture.torso_height;
        let fallen = if estimate.torso_tilt_rad > FALL_TILT_RAD {
            Some(format!(
                "torso tilted {:.0}°",
                estimate.torso_tilt_rad.to_degrees()
            ))
        } else if estimate.torso_height_m < FALL_HEIGHT_SHARE * height {
            Some(format!("torso down to {:.2} m", estimate.torso_height_m))
        } else {
            None
        };
        if let Some(reason) = fallen {
            let t = out.t_s;
            recorder.event(t, &format!("fall: {reason}"), true);
            fall = Some((t, reason));
            break;
        }
        if run.observe(out) {
            finished = true;
            break;
        }
    }
    let sim_s = sim.time_s() - t0;
    let rms = |sq: f64, n: u32| {
        if n > 0 {
            (sq / f64::from(n)).sqrt()
        } else {
            0.0
        }
    };
    Ok(RunSummary {
        scenario: scenario.name.clone(),
        duration_s: sim_s,
        steps,
        fall,
        finished,
        cp_error_rms_m: rms(stats.cp_sq, stats.cp_n),
        cp_error_max_m: stats.cp_max,
        zmp_in_region_share: if stats.ss > 0 {
            f64::from(stats.ss_in_region) / f64::from(stats.ss)
        } else {
            1.0
        },
        support_unloaded_ticks: stats.unloaded,
        single_support_ticks: stats.ss,
        landings,
        com_estimate_error_rms_m: rms(stats.com_sq, stats.com_n),
        real_time_factor: sim.time_s() / wall.elapsed().as_secs_f64().max(1e-9),
        recording_error: None,
    })
}

/// Where the plan has the feet now (the swing foot on its trajectory): the estimator anchors a
/// loaded foot there, so a swing foot that touches down early is anchored near where it is.
fn planned_feet(out: &TickOutput) -> [crate::walking::geometry::Pose2; 2] {
    out.feet.map(|(pose, _)| pose)
}

/// The simulator's true CP (COM from truth, velocity from the estimate's filter of it is not
/// available, so the estimate's velocity is used) and true ZMP.
fn true_measurement(truth: &GroundTruth, tc: f64, estimate: &Estimate) -> Measurement {
    let v = estimate.com_velocity;
    Measurement {
        cp: [truth.com[0] + tc * v[0], truth.com[1] + tc * v[1]],
        zmp: truth.zmp,
    }
}
