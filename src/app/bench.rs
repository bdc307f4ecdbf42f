//! `capwalk bench`: how long the controller tick takes. Figures are wall-clock nanoseconds on this
//! machine, so they are reported, never asserted in tests.

use super::summary::quantile;
use std::time::Instant;

use serde::Serialize;

use crate::config::Config;
use crate::controller::{Controller, ControllerError, RunChoices, WalkRequest};
use crate::walking::command::Command;
use crate::walking::events::Outcome;
use crate::walking::feasibility::ZmpRegion;
use crate::walking::walker::PhaseKind;

/// Summary of a set of timings, ns.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Stats {
    pub median: u64,
    pub p99: u64,
    pub max: u64,
    pub samples: usize,
}

impl Stats {
    /// Summarises `ns` (sorted in place).
    #[must_use]
    pub fn of(ns: &mut [u64]) -> Stats {
        ns.sort_unstable();
        let at = |q: f64| quantile(ns, q).unwrap_or(0);
        Stats {
            median: at(0.5),
            p99: at(0.99),
            max: at(1.0),
            samples: ns.len(),
        }
    }
}

/// The controller benchmark's result.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TickBench {
    /// A steady forward walk, every tick.
    pub tick_ns: Stats,
    /// Ticks on which Algorithm 1 runs all N bisection iterations (an infeasible command in
    /// the middle of a single support), IK included.
    pub tick_infeasible_ns: Stats,
    /// N.
    pub bisection_iterations: u32,
}

/// The simulator's speed on the paper's scenario 1, headless.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SimBench {
    /// Simulated seconds per wall-clock second, controller and estimation included.
    pub sim_rtf: f64,
    /// The same while recording to an `.rrd` file.
    pub sim_rtf_recording: f64,
    /// Headless with the fast physics preset ([`crate::backend::sim::SimParams::fast`]).
    pub sim_rtf_fast: f64,
    /// Headless with the accurate one ([`crate::backend::sim::SimParams::accurate`]).
    pub sim_rtf_accurate: f64,
    /// Headless on the ideal simulator (`--sim-model ideal`: no MX-28 model, exact sensors).
    pub sim_rtf_ideal: f64,
    /// Physics step, s, and solver iterations.
    pub physics_dt: f64,
    pub solver_iterations: usize,
}

/// The paper's scenario 1, as shipped.
fn paper_1() -> Result<crate::scenario::Scenario, BenchError> {
    Ok(crate::scenario::Scenario::paper_1()?)
}

/// Runs scenario 1 on the simulator: headless and recording (to a temporary file) with the
/// default physics, then headless with the fast and the accurate presets.
pub fn sim_bench(config: &Config) -> Result<SimBench, BenchError> {
    let scenario = paper_1()?;
    let sim = crate::backend::sim::SimParams::default();
    let mut options = super::run::RunOptions {
        stabilizer: crate::controller::Stabilizer::Cp,
        reference: config.gait.reference,
        sim,
        save: None,
        use_truth: false,
    };
    let rtf = |options: &super::run::RunOptions| -> Result<f64, BenchError> {
        let s = super::run::run_sim(config, &scenario, options)?;
        Ok(s.real_time_factor)
    };
    let sim_rtf = rtf(&options)?;
    let path = std::env::temp_dir().join(format!("capwalk-bench-{}.rrd", std::process::id()));
    options.save = Some(path.clone());
    let sim_rtf_recording = rtf(&options);
    let _ = std::fs::remove_file(&path);
    let headless_with = |sim| {
        rtf(&super::run::RunOptions {
            sim,
            save: None,
            ..options.clone()
        })
    };
    let sim_rtf_fast = headless_with(crate::backend::sim::SimParams::fast())?;
    let sim_rtf_accurate = headless_with(crate::backend::sim::SimParams::accurate())?;
    let sim_rtf_ideal = headless_with(sim.ideal())?;
    Ok(SimBench {
        sim_rtf_ideal,
        sim_rtf,
        sim_rtf_recording: sim_rtf_recording?,
        sim_rtf_fast,
        sim_rtf_accurate,
        physics_dt: sim.physics_dt,
        solver_iterations: sim.solver_iterations,
    })
}

/// Why the benchmark could not run.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    #[error(transparent)]
    Controller(#[from] ControllerError),
    #[error("the benchmark walk never reached {0}")]
    NotReached(&'static str),
    #[error("the infeasible-command tick did not run Algorithm 1 (outcome {0:?})")]
    NotInfeasible(Outcome),
    #[error("the benchmark scenario: {0}")]
    Scenario(#[from] crate::scenario::ScenarioError),
    #[error("simulator run: {0}")]
    Run(#[from] super::summary::RunError),
    #[error("the benchmark's recording: {0}")]
    Recording(#[source] std::io::Error),
}

/// A forward walk of 4 cm steps.
fn walking_command(config: &Config) -> Command {
    let mut c = config.initial_command();
    c.placement.forward = [0.04, 0.04];
    c
}

/// Times `ticks` steady walking ticks and `infeasible` ticks that run Algorithm 1 fully.
pub fn tick_bench(
    config: &Config,
    ticks: usize,
    infeasible: usize,
) -> Result<TickBench, BenchError> {
    let setup = RunChoices {
        region: ZmpRegion::REDUCED,
        ..RunChoices::from_config(config)
    };
    let steady_setup = RunChoices::from_config(config);
    let mut controller = Controller::new(config, &steady_setup)?;
    let walk = WalkRequest {
        walk: true,
        command: walking_command(config),
    };
    // Warm up: start and a few steps.
    for _ in 0..(3.0 / controller.dt_s()) as usize {
        let m = controller.ideal_measurement();
        controller.tick(&walk, &m);
    }
    let mut ns = Vec::with_capacity(ticks);
    for _ in 0..ticks {
        let m = controller.ideal_measurement();
        let start = Instant::now();
        controller.tick(&walk, &m);
        ns.push(start.elapsed().as_nanos() as u64);
    }
    let tick_ns = Stats::of(&mut ns);

    // In the middle of a single support, in the reduced region, ask for a long step: infeasible,
    // so Algorithm 1 bisects N times.
    let mut base = Controller::new(config, &setup)?;
    let gentle = WalkRequest {
        walk: true,
        command: config.initial_command(),
    };
    let mut reached = false;
    for _ in 0..(10.0 / base.dt_s()) as usize {
        let m = base.ideal_measurement();
        let out = base.tick(&gentle, &m);
        if out.phase == PhaseKind::SingleSupport && out.step >= 2 && out.phase_elapsed_s > 0.1 {
            reached = true;
            break;
        }
    }
    if !reached {
        return Err(BenchError::NotReached("the middle of a single support"));
    }
    let mut bad = walking_command(config);
    bad.placement.forward = [config.limits.max_forward; 2];
    let push = WalkRequest {
        walk: true,
        command: bad,
    };
    let mut ns = Vec::with_capacity(infeasible);
    for _ in 0..infeasible {
        let mut c = base.clone();
        let m = c.ideal_measurement();
        let start = Instant::now();
        let out = c.tick(&push, &m);
        ns.push(start.elapsed().as_nanos() as u64);
        if out.outcome == Outcome::AsCommanded {
            return Err(BenchError::NotInfeasible(out.outcome));
        }
    }
    Ok(TickBench {
        tick_ns,
        tick_infeasible_ns: Stats::of(&mut ns),
        bisection_iterations: config.feasibility.bisection_iterations,
    })
}

/// The real-time loop on the simulator with a recording, as a live run has it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LiveBench {
    /// Loop period, µs, and overruns (periods over 1.5 ΔT).
    pub loop_period_us: super::live::LoopStats,
    /// Logging work on the loop's thread per tick, µs.
    pub log_us_per_tick: super::summary::LoggingStats,
    /// Size of the recording (as written, merged per span: `viz::merging_sink`) per minute of
    /// walking, MB.
    pub recording_mb_per_min: f64,
}

/// Runs scenario 1 paced to real time (about 12 s of wall time), recording to a temporary file.
pub fn live_bench(config: &Config) -> Result<LiveBench, BenchError> {
    let scenario = paper_1()?;
    let path = std::env::temp_dir().join(format!("capwalk-live-bench-{}.rrd", std::process::id()));
    let options = super::live::LiveOptions {
        backend: super::backends::BackendChoice::Sim(crate::backend::sim::SimParams::default()),
        setup: RunChoices {
            first_swing: scenario.first_swing,
            region: scenario.region,
            ..RunChoices::from_config(config)
        },
        sinks: crate::viz::Sinks {
            save: Some(path.clone()),
            ..crate::viz::Sinks::default()
        },
        use_truth: false,
        paced: true,
        max_duration_s: Some(scenario.max_duration),
        status: false,
    };
    let never = std::sync::atomic::AtomicBool::new(false);
    let mut input = crate::input::script::ScriptInput::new(scenario.clone());
    let live = super::live::run_live(config, &options, "bench", &mut input, &never);
    let size = std::fs::metadata(&path).map(|m| m.len());
    let _ = std::fs::remove_file(&path);
    let live = live?;
    let bytes = size.map_err(BenchError::Recording)?;
    Ok(LiveBench {
        loop_period_us: live.loop_us.unwrap_or_default(),
        log_us_per_tick: live.run.logging_us,
        recording_mb_per_min: bytes as f64 / 1e6 / (live.run.duration_s / 60.0).max(1e-9),
    })
}
