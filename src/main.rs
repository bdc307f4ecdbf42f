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
        Commands::Bench { json, ticks } => {
            let bench = capwalk::app::bench::tick_bench(&config, ticks, ticks / 10)?;
            if json {
                println!("{}", serde_json::to_string(&bench).context("writing JSON")?);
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
