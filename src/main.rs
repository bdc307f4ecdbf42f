//! The `capwalk` command line. Each subcommand is a function of `capwalk::app`; this file only
//! parses arguments, prints, and turns errors into messages and exit codes.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context as _;
use clap::{Parser, Subcommand, ValueEnum};

use capwalk::config::Config;
use capwalk::scenario::Scenario;
use capwalk::walking::reference_cp::ReferenceMode;

#[derive(Parser)]
#[command(
    name = "capwalk",
    version,
    about = "Capture-point walking for the DARwIn-OP"
)]
struct Cli {
    /// Configuration file (TOML); the shipped assets/config/default.toml if not given.
    #[arg(long, global = true)]
    config: Option<PathBuf>,
    #[command(subcommand)]
    command: Commands,
}

#[derive(Clone, Copy, ValueEnum)]
enum Reference {
    /// The paper's constant modifiable-ZMP reference CP (eq. 8–10).
    Paper,
    /// The CP of the nominal trajectory itself.
    Exact,
}

impl From<Reference> for ReferenceMode {
    fn from(r: Reference) -> Self {
        match r {
            Reference::Paper => ReferenceMode::Paper,
            Reference::Exact => ReferenceMode::Exact,
        }
    }
}

#[derive(Clone, Copy, ValueEnum)]
enum BackendKind {
    /// The rapier3d simulation.
    Sim,
}

#[derive(Clone, Copy, ValueEnum)]
enum StabilizerKind {
    Cp,
    None,
}

#[derive(Subcommand)]
enum Commands {
    /// Run the walking method on the ideal LIPM for a scenario and print its manipulations and
    /// landings.
    Plan {
        /// Scenario file (TOML), e.g. assets/scenarios/paper-1.toml.
        #[arg(long)]
        scenario: PathBuf,
        /// Print one JSON object (SI units) instead of text.
        #[arg(long)]
        json: bool,
        /// Reference CP; the configuration's if not given.
        #[arg(long, value_enum)]
        reference: Option<Reference>,
    },
    /// Run a scenario in closed loop on a backend (today: the simulator, headless).
    Run {
        /// The robot: `sim` (rapier3d).
        #[arg(long, value_enum, default_value = "sim")]
        backend: BackendKind,
        /// Scenario file (TOML).
        #[arg(long)]
        scenario: PathBuf,
        /// No viewer (the only mode so far; the flag is accepted for scripts).
        #[arg(long)]
        headless: bool,
        /// Save the recording (.rrd) here.
        #[arg(long)]
        save: Option<PathBuf>,
        /// `cp`: CP tracking and ZMP control; `none`: the nominal COM goes straight to the IK.
        #[arg(long, value_enum, default_value = "cp")]
        stabilizer: StabilizerKind,
        /// Reference CP; the configuration's if not given.
        #[arg(long, value_enum)]
        reference: Option<Reference>,
        /// Feed the controller the simulator's true CP and ZMP instead of the estimate.
        #[arg(long)]
        use_truth: bool,
        /// Friction coefficient of feet and ground (simulator; robustness studies).
        #[arg(long)]
        friction: Option<f64>,
        /// Multiply every link's mass by this (simulator; robustness studies).
        #[arg(long)]
        mass_scale: Option<f64>,
        /// Print the summary as one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Time the controller tick (steady walking, and Algorithm 1 at full N).
    Bench {
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
        /// Steady-walk ticks to time.
        #[arg(long, default_value_t = 20_000)]
        ticks: usize,
    },
}

fn load_config(path: Option<&PathBuf>) -> anyhow::Result<Config> {
    Ok(match path {
        Some(p) => Config::from_file(p)?,
        None => Config::default_config()?,
    })
}

fn run(cli: Cli) -> anyhow::Result<()> {
    let config = load_config(cli.config.as_ref())?;
    match cli.command {
        Commands::Plan {
            scenario,
            json,
            reference,
        } => {
            let scenario = Scenario::from_file(&scenario)?;
            let reference = reference.map_or(config.gait.reference, ReferenceMode::from);
            let (report, lines) = capwalk::app::plan::plan(&config, &scenario, reference)?;
            if json {
                println!(
                    "{}",
                    serde_json::to_string(&report).context("writing JSON")?
                );
            } else {
                println!(
                    "scenario {}: Zc = {:.4} m, Tc = {:.4} s, ΔT = {} s, reference {:?}",
                    report.scenario, report.zc, report.tc, report.dt, report.reference
                );
                for line in lines {
                    println!("{line}");
                }
                println!(
                    "{} steps, standing again at {:.3} s",
                    report.steps, report.duration
                );
            }
        }
        Commands::Run {
            backend: BackendKind::Sim,
            scenario,
            headless: _,
            save,
            stabilizer,
            reference,
            use_truth,
            friction,
            mass_scale,
            json,
        } => {
            let defaults = capwalk::backend::sim::SimParams::default();
            let sim = capwalk::backend::sim::SimParams {
                friction: friction.unwrap_or(defaults.friction),
                mass_scale: mass_scale.unwrap_or(defaults.mass_scale),
                ..defaults
            };
            let scenario = Scenario::from_file(&scenario)?;
            let options = capwalk::app::run::RunOptions {
                stabilizer: match stabilizer {
                    StabilizerKind::Cp => capwalk::controller::Stabilizer::Cp,
                    StabilizerKind::None => capwalk::controller::Stabilizer::None,
                },
                reference: reference.map_or(config.gait.reference, ReferenceMode::from),
                sim,
                save,
                use_truth,
            };
            let summary = capwalk::app::run::run_sim(&config, &scenario, &options, |_, _, _| {})?;
            if json {
                println!(
                    "{}",
                    serde_json::to_string(&summary).context("writing JSON")?
                );
            } else {
                let worst = summary
                    .landings
                    .iter()
                    .map(|l| l.error_m)
                    .fold(0.0, f64::max);
                println!(
                    "{}: {} steps in {:.2} s ({:.1}× real time); CP error RMS {:.1} mm, max {:.1} mm; \
                     ZMP in region {:.0} % of single support; support foot FSR unloaded on {} of {} \
                     ticks; worst landing error {:.1} mm; COM estimate error RMS {:.1} mm",
                    summary.scenario,
                    summary.steps,
                    summary.duration_s,
                    summary.real_time_factor,
                    1e3 * summary.cp_error_rms_m,
                    1e3 * summary.cp_error_max_m,
                    100.0 * summary.zmp_in_region_share,
                    summary.support_unloaded_ticks,
                    summary.single_support_ticks,
                    1e3 * worst,
                    1e3 * summary.com_estimate_error_rms_m,
                );
            }
            if let Some(e) = &summary.recording_error {
                eprintln!("capwalk: warning: the recording is incomplete: {e}");
            }
            if let Some((t, reason)) = &summary.fall {
                anyhow::bail!("the robot fell at {t:.2} s: {reason}");
            }
            if !summary.finished {
                anyhow::bail!("the scenario did not end within its max_duration");
            }
        }
        Commands::Bench { json, ticks } => {
            let bench = capwalk::app::bench::tick_bench(&config, ticks, ticks / 10)?;
            let sim = capwalk::app::bench::sim_bench(&config)?;
            if json {
                let all = serde_json::json!({
                    "tick_ns": bench.tick_ns,
                    "tick_infeasible_ns": bench.tick_infeasible_ns,
                    "bisection_iterations": bench.bisection_iterations,
                    "sim_rtf": sim.sim_rtf,
                    "sim_rtf_recording": sim.sim_rtf_recording,
                    "physics_dt": sim.physics_dt,
                    "solver_iterations": sim.solver_iterations,
                });
                println!("{all}");
            } else {
                let show = |name: &str, s: &capwalk::app::bench::Stats| {
                    println!(
                        "{name:<34} median {:>7} ns   p99 {:>7} ns   max {:>8} ns   ({} ticks)",
                        s.median, s.p99, s.max, s.samples
                    );
                };
                show("controller tick, steady walk", &bench.tick_ns);
                show(
                    &format!("tick with Algorithm 1, N = {}", bench.bisection_iterations),
                    &bench.tick_infeasible_ns,
                );
                println!(
                    "simulator, scenario 1 headless: {:.1}× real time, {:.1}× while recording \
                     (physics {} ms, {} solver iterations)",
                    sim.sim_rtf,
                    sim.sim_rtf_recording,
                    sim.physics_dt * 1e3,
                    sim.solver_iterations
                );
            }
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("capwalk: {e:#}");
            ExitCode::FAILURE
        }
    }
}
