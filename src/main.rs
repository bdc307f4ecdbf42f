//! The `capwalk` command line. Each subcommand is a function of `capwalk::app`; this file only
//! parses arguments, prints, and turns errors into messages and exit codes.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context as _;
use clap::{Args as _, FromArgMatches as _, Parser, Subcommand, ValueEnum};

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
    command: Option<Commands>,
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

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum BackendKind {
    /// The rapier3d simulation.
    Sim,
    /// The real robot on its serial port (`--port`), or the bus emulator's pseudo-terminal.
    Robot,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum InputKind {
    /// A gamepad (gilrs); waits for one to connect.
    Gamepad,
    /// The keyboard in this terminal.
    Keyboard,
    /// A scenario file (`--scenario`, the paper's scenario 1 if not given).
    Script,
}

#[derive(clap::Args)]
struct RunArgs {
    /// The robot: `sim` (rapier3d) or `robot` (the real one on `--port`, docs/robot.md).
    #[arg(long, value_enum, default_value = "sim")]
    backend: BackendKind,
    /// The CM-730's serial port for `--backend robot` (`capwalk emulate` prints one to use).
    #[arg(long, default_value = "/dev/ttyUSB0")]
    port: String,
    /// Where commands come from. Default: a gamepad if one is connected, else the keyboard on a
    /// terminal, else the demo scenario; `--scenario` alone means `script`.
    #[arg(long, value_enum)]
    input: Option<InputKind>,
    /// Scenario file (TOML) for `--input script`.
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Run as fast as it goes instead of in real time (scripts, CI).
    #[arg(long)]
    fast: bool,
    /// Never start a viewer.
    #[arg(long)]
    headless: bool,
    /// Start a viewer (`rerun` on PATH). Default when a display and `rerun` are there and
    /// `--headless` is not given.
    #[arg(long)]
    spawn: bool,
    /// Stream to a running viewer, e.g. rerun+http://127.0.0.1:9876/proxy.
    #[arg(long)]
    connect: Option<String>,
    /// Save the recording (.rrd) here; default recordings/<date-time>-<input or scenario>.rrd.
    #[arg(long)]
    save: Option<PathBuf>,
    /// Serve the viewer in the browser on localhost (http://127.0.0.1:9090, the URL is
    /// printed; opened where there is a display): no Python or native viewer needed.
    #[arg(long)]
    web: bool,
    /// Do not save a recording.
    #[arg(long, conflicts_with = "save")]
    no_save: bool,
    /// End after this many seconds of simulated time.
    #[arg(long, value_parser = positive_seconds)]
    max_duration: Option<f64>,
    /// `cp`: CP tracking and ZMP control; `none`: the nominal COM goes straight to the IK.
    #[arg(long, value_enum, default_value = "cp")]
    stabilizer: StabilizerKind,
    #[command(flatten)]
    step_adjustment: StepAdjustmentArg,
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
    /// Physics of the simulator: `standard` (2.5 ms steps, 3 solver iterations), `accurate`
    /// (1 ms, 2 iterations, about half as fast, much the same tracking) or `fast` (5 ms, 3
    /// iterations, about 1.8× faster, worse on long steps); `ideal` is `standard` with the ideal
    /// robot (`--sim-model ideal`).
    #[arg(long, value_enum, default_value = "standard")]
    physics: PhysicsKind,
    #[command(flatten)]
    robot: SimRobotArgs,
    /// Print the summary as one JSON object.
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args)]
struct StressArgs {
    /// Number of drives.
    #[arg(long, default_value_t = 24, value_parser = clap::value_parser!(u32).range(1..))]
    drives: u32,
    /// Seed of the first drive; drive i has seed S + i (run one alone with `--drives 1 --seed
    /// S+i`).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Length of each drive, s of simulated time.
    #[arg(long, default_value_t = 30.0, value_parser = positive_seconds)]
    duration: f64,
    /// Which commands the drives draw: `teleop`, a gamepad's (within the teleop maxima);
    /// `limits`, a script's (every field of the command anywhere in `[limits]`).
    #[arg(long, value_enum, default_value = "teleop")]
    commands: DriveCommands,
    /// Size of the drives' pushes (0–3 per drive, any direction), uniform between MIN and MAX
    /// N·s; default 0.2,0.4: up to half the smallest limit of the README's push table.
    #[arg(long, value_name = "MIN,MAX", value_parser = push_range)]
    push_impulse: Option<[f64; 2]>,
    /// Drives run at once (threads); default: the number of cores.
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=64))]
    jobs: Option<u32>,
    /// Run each drive that fell or missed a per-drive target (CP error max, tipping) again with
    /// a recording, and save DIR/drive-SEED.rrd and the scenario that replays it,
    /// DIR/drive-SEED.toml.
    #[arg(long, value_name = "DIR")]
    save_failures: Option<PathBuf>,
    /// `cp`: CP tracking and ZMP control; `none`: the nominal COM goes straight to the IK.
    #[arg(long, value_enum, default_value = "cp")]
    stabilizer: StabilizerKind,
    #[command(flatten)]
    step_adjustment: StepAdjustmentArg,
    /// Reference CP; the configuration's if not given.
    #[arg(long, value_enum)]
    reference: Option<Reference>,
    /// Physics of the simulator (see `run --help`).
    #[arg(long, value_enum, default_value = "standard")]
    physics: PhysicsKind,
    #[command(flatten)]
    robot: SimRobotArgs,
    /// Print the report as one JSON object (every drive's figures included).
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args)]
struct CalibrateArgs {
    /// The robot: `sim` (rapier3d) or `robot` (the real one on `--port`).
    #[arg(long, value_enum, default_value = "sim")]
    backend: BackendKind,
    /// The CM-730's serial port for `--backend robot` (`capwalk emulate --sim` prints one).
    #[arg(long, default_value = "/dev/ttyUSB0")]
    port: String,
    /// The configuration to write: the one in use (`--config`, or a preset over the shipped
    /// default) with the measured `[model] torso_com_offset`.
    #[arg(long, default_value = "calibration.toml")]
    output: PathBuf,
    /// Replace `--output` if it exists.
    #[arg(long)]
    force: bool,
    /// How long the robot is measured standing still, s (after 1 s of settling).
    #[arg(long, default_value_t = 2.0, value_parser = positive_seconds)]
    duration: f64,
    #[command(flatten)]
    robot: SimRobotArgs,
    /// Print the result as one JSON object (SI units).
    #[arg(long)]
    json: bool,
}

/// Which simulated robot: its model and how it differs from the controller's.
#[derive(clap::Args)]
struct SimRobotArgs {
    /// The simulated robot: `realistic` (MX-28 servos running the `[servo]` gains, imperfect
    /// sensors, the bus's goal delay) or `ideal` (stiff ideal servos, exact sensors, no delay:
    /// the older simulator, for comparison).
    #[arg(long, value_enum, default_value = "realistic")]
    sim_model: SimModelKind,
    /// Displace the simulated torso's centre of mass from the model's by X,Y,Z cm (torso frame:
    /// x forward, y left, z up), e.g. `2,0,0`: a robot the model does not know exactly
    /// (`capwalk calibrate` measures it).
    #[arg(long, value_name = "X,Y,Z", value_parser = cm_triple, allow_hyphen_values = true)]
    torso_com_offset: Option<[f64; 3]>,
    /// The physics step, ms, instead of the `--physics` preset's (it must divide the 5 ms
    /// control period; docs/physics-speed.md measures the choices).
    #[arg(long, value_name = "MS")]
    physics_step: Option<f64>,
    /// Solver iterations (rapier's substeps) per physics step, instead of the preset's (1–16).
    #[arg(long, value_name = "N")]
    solver_iterations: Option<usize>,
}

impl SimRobotArgs {
    /// The simulator's parameters: `physics` with this robot.
    fn params(&self, physics: PhysicsKind) -> capwalk::backend::sim::SimParams {
        let mut params = physics.params(self.sim_model);
        if let Some(offset) = self.torso_com_offset {
            params.mismatch.torso_com_offset_m = offset;
        }
        if let Some(ms) = self.physics_step {
            params.physics_dt = ms / 1000.0;
        }
        if let Some(n) = self.solver_iterations {
            params.solver_iterations = n;
        }
        params
    }
}

/// `X,Y,Z` in cm → m (clap value parser).
fn cm_triple(s: &str) -> Result<[f64; 3], String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    let [x, y, z] = parts[..] else {
        return Err(format!("expected X,Y,Z in cm, e.g. 2,0,0; got {s:?}"));
    };
    let cm = |v: &str| {
        v.parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| format!("{v:?} is not a number of cm"))
    };
    Ok([cm(x)? / 100.0, cm(y)? / 100.0, cm(z)? / 100.0])
}

/// A count of at least 1 (clap value parser).
fn at_least_one(s: &str) -> Result<usize, String> {
    match s.parse::<usize>() {
        Ok(n) if n >= 1 => Ok(n),
        _ => Err(format!("must be a whole number of at least 1, not {s}")),
    }
}

/// A positive, finite number of seconds (clap value parser).
/// `MIN,MAX` in N·s, for `stress --push-impulse` (the bounds are checked with the drive's).
fn push_range(s: &str) -> Result<[f64; 2], String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    let [lo, hi] = parts.as_slice() else {
        return Err(format!("must be MIN,MAX in N·s (e.g. 0.2,0.4), not {s}"));
    };
    let parse = |v: &str| {
        v.parse::<f64>()
            .map_err(|e| format!("{v} is not a number of N·s: {e}"))
    };
    Ok([parse(lo)?, parse(hi)?])
}

fn positive_seconds(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|e| format!("{e}"))?;
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(format!("must be a positive number of seconds, not {s}"))
    }
}

impl PhysicsKind {
    /// The physics preset with the robot `model`.
    fn params(self, model: SimModelKind) -> capwalk::backend::sim::SimParams {
        let params = match self {
            PhysicsKind::Standard => capwalk::backend::sim::SimParams::default(),
            PhysicsKind::Accurate => capwalk::backend::sim::SimParams::accurate(),
            PhysicsKind::Fast => capwalk::backend::sim::SimParams::fast(),
            PhysicsKind::Ideal => return capwalk::backend::sim::SimParams::default().ideal(),
        };
        match model {
            SimModelKind::Realistic => params,
            SimModelKind::Ideal => params.ideal(),
        }
    }
}

impl From<StabilizerKind> for capwalk::controller::Stabilizer {
    fn from(s: StabilizerKind) -> Self {
        match s {
            StabilizerKind::Cp => capwalk::controller::Stabilizer::Cp,
            StabilizerKind::None => capwalk::controller::Stabilizer::None,
        }
    }
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum SimModelKind {
    Realistic,
    Ideal,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum PhysicsKind {
    Standard,
    Accurate,
    Fast,
    /// The standard steps with the ideal robot: the same as `--sim-model ideal`.
    Ideal,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum OnOff {
    On,
    Off,
}

/// `--step-adjustment` of `run` and `stress`.
#[derive(clap::Args)]
struct StepAdjustmentArg {
    /// Capture-point step adjustment: `on` moves the landing (and its time) when the sole cannot
    /// hold the CP, `off` keeps the commanded footsteps (the paper); the configuration's
    /// `step_adjustment.enabled` if not given.
    #[arg(long, value_enum)]
    step_adjustment: Option<OnOff>,
}

impl StepAdjustmentArg {
    /// The configuration with this flag laid over it.
    fn over(&self, config: &Config) -> Config {
        let mut config = *config;
        if let Some(flag) = self.step_adjustment {
            config.step_adjustment.enabled = flag == OnOff::On;
        }
        config
    }
}

#[derive(Clone, Copy, ValueEnum)]
enum StabilizerKind {
    Cp,
    None,
}

/// Which commands `capwalk stress` draws.
#[derive(Clone, Copy, ValueEnum)]
enum DriveCommands {
    Teleop,
    Limits,
}

impl From<DriveCommands> for capwalk::input::random_drive::DriveRange {
    fn from(c: DriveCommands) -> Self {
        match c {
            DriveCommands::Teleop => Self::Teleop,
            DriveCommands::Limits => Self::Limits,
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
    /// Drive the robot (the default command): live from a gamepad or the keyboard, or from a
    /// scenario script, paced to real time, with a Rerun recording.
    Run(RunArgs),
    /// Summarise a recording (.rrd) from its entities alone.
    Inspect {
        /// The recording.
        file: PathBuf,
        /// Print one JSON object (SI units).
        #[arg(long)]
        json: bool,
        /// Also print every event of the log with its time.
        #[arg(long)]
        events: bool,
    },
    /// Show a recording (.rrd) in the browser: serves the web viewer and the recording on
    /// localhost (the URL is printed; opened where there is a display) until Ctrl-C. No Python
    /// or native viewer needed (with one: `rerun FILE`).
    View {
        /// The recording.
        file: PathBuf,
        /// The page's port.
        #[arg(long, default_value_t = 9090)]
        port: u16,
        /// The data's port (gRPC).
        #[arg(long, default_value_t = 9877)]
        data_port: u16,
        /// Do not open a browser (print the URL only).
        #[arg(long)]
        no_browser: bool,
    },
    /// Answer as the robot's bus (CM-730, 20 MX-28, 2 FSR boards) on a pseudo-terminal until
    /// Ctrl-C; prints the path for `run --backend robot --port <path>` (or any Dynamixel
    /// protocol-1.0 client at 1 Mbps) on one line. Runs in real time unless `--lockstep`.
    Emulate {
        /// The simulated robot behind the bus (goals drive it; its positions, speeds, loads,
        /// FSRs and IMU are read). In real time its physics advances every control period by
        /// the wall clock, whether or not anyone writes.
        #[arg(long)]
        sim: bool,
        /// Lockstep instead of real time: the emulator's clock (and with `--sim` the simulated
        /// robot) advances one control period per SYNC_WRITE received and stands still without
        /// them. Needed by `run --fast`; reproducible.
        #[arg(long)]
        lockstep: bool,
        /// Faults to inject, e.g. `timeout:0.01,overload@13:6.0,fsr_dead@112:8.0,unplug:20`
        /// (docs/robot.md; times in s of the emulator's clock: wall time since start, or with
        /// `--lockstep` one control period per SYNC_WRITE).
        #[arg(long, default_value = "none")]
        faults: String,
        /// Seed of the random faults.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// The simulated robot behind the bus (with `--sim`; see `run --help`).
        #[command(flatten)]
        robot: SimRobotArgs,
    },
    /// Run many randomized, gamepad-like drives on the simulator (headless, in parallel) and
    /// print a robustness report; exits non-zero if a drive fell.
    Stress(StressArgs),
    /// Stand the robot still, measure where its centre of mass is against the model (FSR centre
    /// of pressure), and write the model's torso COM offset into a configuration for `run
    /// --config`.
    Calibrate(CalibrateArgs),
    /// Time the controller tick (steady walking, and Algorithm 1 at full N).
    Bench {
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
        /// Steady-walk ticks to time.
        #[arg(long, default_value_t = 20_000, value_parser = at_least_one)]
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
    let command = cli.command.unwrap_or_else(|| {
        Commands::Run(
            RunArgs::from_arg_matches(
                &RunArgs::augment_args(clap::Command::new("run")).get_matches_from(["run"]),
            )
            .unwrap_or_else(|e| e.exit()),
        )
    });
    match command {
        Commands::Plan {
            scenario,
            json,
            reference,
        } => {
            let scenario = Scenario::from_file(&scenario)?;
            scenario.check_limits(&config.limits)?;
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
                if report.finished {
                    println!(
                        "{} steps, standing again at {:.3} s",
                        report.steps, report.duration
                    );
                } else {
                    println!(
                        "{} steps; still walking at max_duration = {:.3} s",
                        report.steps, report.duration
                    );
                }
            }
        }
        Commands::Run(args) => {
            run_command(&args.step_adjustment.over(&config), args)?;
        }
        Commands::Emulate {
            sim,
            lockstep,
            faults,
            seed,
            robot,
        } => emulate_command(
            &config,
            sim.then(|| robot.params(PhysicsKind::Standard)),
            lockstep,
            &faults,
            seed,
        )?,
        Commands::Stress(args) => {
            stress_command(&args.step_adjustment.over(&config), &args)?;
        }
        Commands::Calibrate(args) => calibrate_command(&config, cli.config.as_deref(), &args)?,
        Commands::Inspect { file, json, events } => {
            let report = capwalk::app::inspect::inspect(&file)?;
            if json {
                println!(
                    "{}",
                    serde_json::to_string(&report).context("writing JSON")?
                );
            } else {
                print!("{}", report.to_text());
                if events {
                    print!("{}", report.events_text());
                }
            }
            for w in &report.warnings {
                eprintln!("capwalk: warning: {w}");
            }
        }
        Commands::View {
            file,
            port,
            data_port,
            no_browser,
        } => view_command(&file, port, data_port, no_browser)?,
        Commands::Bench { json, ticks } => {
            let bench = capwalk::app::bench::tick_bench(&config, ticks, ticks / 10)?;
            let sim = capwalk::app::bench::sim_bench(&config)?;
            let live = capwalk::app::bench::live_bench(&config)?;
            let bus = capwalk::bus::cycle::robot_cycle_budget();
            let all_positions = capwalk::bus::cycle::all_positions_cycle_budget();
            let roundtrip = capwalk::app::emulate::roundtrip_bench(&config, 400)?;
            if json {
                let all = serde_json::json!({
                    "tick_ns": bench.tick_ns,
                    "tick_infeasible_ns": bench.tick_infeasible_ns,
                    "bisection_iterations": bench.bisection_iterations,
                    "sim_rtf": sim.sim_rtf,
                    "sim_rtf_recording": sim.sim_rtf_recording,
                    "sim_rtf_fast": sim.sim_rtf_fast,
                    "sim_rtf_accurate": sim.sim_rtf_accurate,
                    "sim_rtf_ideal": sim.sim_rtf_ideal,
                    "physics_dt": sim.physics_dt,
                    "solver_iterations": sim.solver_iterations,
                    "loop_period_us": live.loop_period_us,
                    "log_us_per_tick": live.log_us_per_tick,
                    "recording_mb_per_min": live.recording_mb_per_min,
                    "bus_us_per_tick": bus.total_us,
                    "bus_bytes_per_tick": bus.bytes_written + bus.bytes_read,
                    "bus_us_per_tick_all_positions": all_positions.total_us,
                    "bus_roundtrip_us": roundtrip.median_us,
                    "bus_roundtrip_p99_us": roundtrip.p99_us,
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
                     (physics {} ms, {} solver iterations); {:.1}× with --physics fast, {:.1}× \
                     with --physics accurate, {:.1}× with --sim-model ideal",
                    sim.sim_rtf,
                    sim.sim_rtf_recording,
                    sim.physics_dt * 1e3,
                    sim.solver_iterations,
                    sim.sim_rtf_fast,
                    sim.sim_rtf_accurate,
                    sim.sim_rtf_ideal
                );
                let l = &live.loop_period_us;
                println!(
                    "real-time loop, simulator + recording: period p50 {:.0} µs, p99 {:.0} µs, max \
                     {:.0} µs, {} overruns in {} ticks",
                    l.p50, l.p99, l.max, l.overruns, l.ticks
                );
                let g = &live.log_us_per_tick;
                println!(
                    "logging per tick: mean {:.1} µs, p50 {:.1} µs, p99 {:.1} µs; recording {:.1} MB \
                     per minute",
                    g.mean, g.p50, g.p99, live.recording_mb_per_min
                );
                println!(
                    "bus at 1 Mbps: {} bytes per tick, {:.0} µs of the {:.0} µs period ({:.0} µs if \
                     every present position were read too)",
                    bus.bytes_written + bus.bytes_read,
                    bus.total_us,
                    config.control.dt * 1e6,
                    all_positions.total_us
                );
                println!(
                    "bus round trip through the emulator on a pty (SYNC_WRITE + BULK_READ, emulated \
                     1 Mbps timing): median {:.0} µs, p99 {:.0} µs over {} ticks",
                    roundtrip.median_us, roundtrip.p99_us, roundtrip.ticks
                );
            }
        }
    }
    Ok(())
}

fn run_command(config: &Config, args: RunArgs) -> anyhow::Result<()> {
    use capwalk::app::launch::{self, BackendRequest, InputKind as Kind, RunRequest};
    use std::io::IsTerminal as _;
    let defaults = args.robot.params(args.physics);
    let request = RunRequest {
        backend: match args.backend {
            BackendKind::Sim => BackendRequest::Sim(capwalk::backend::sim::SimParams {
                friction: args.friction.unwrap_or(defaults.friction),
                mass_scale: args.mass_scale.unwrap_or(defaults.mass_scale),
                ..defaults
            }),
            BackendKind::Robot => BackendRequest::Robot(args.port.clone()),
        },
        input: args.input.map(|k| match k {
            InputKind::Gamepad => Kind::Gamepad,
            InputKind::Keyboard => Kind::Keyboard,
            InputKind::Script => Kind::Script,
        }),
        scenario: args.scenario.clone(),
        fast: args.fast,
        headless: args.headless,
        spawn: args.spawn,
        connect: args.connect.clone(),
        save: args.save.clone(),
        no_save: args.no_save,
        max_duration_s: args.max_duration,
        stabilizer: args.stabilizer.into(),
        reference: args.reference.map(ReferenceMode::from),
        use_truth: args.use_truth,
        web: args.web,
        status: !args.json && std::io::stderr().is_terminal(),
    };
    launch::check_fast(&request)?;
    let kind = launch::choose_input(
        &request,
        || capwalk::input::gamepad::GamepadInput::open(&config.input(), true).is_ok(),
        std::io::stdin().is_terminal() && std::io::stderr().is_terminal(),
    )?;
    let scenario = launch::scenario_for(&request, kind, config)?;
    // Said before the keyboard takes the terminal.
    let spawn = launch::spawn_viewer(&request, launch::viewer_available());
    if !spawn && args.connect.is_none() && !args.headless && !args.fast && !args.web {
        eprintln!(
            "capwalk: no viewer (none on PATH or no display): headless; `--web` serves one in \
             the browser, or `pip install rerun-sdk==0.36.3` for a native one"
        );
    }
    // The keyboard owns the terminal (raw mode) until `input` is dropped, on every exit path.
    let (mut input, note) = launch::open_input(kind, config, scenario.as_ref())?;
    if let Some(note) = note {
        eprintln!("capwalk: {note}");
    }
    let name = input.name().to_owned();
    let (options, config) = launch::live_options(&request, config, scenario.as_ref(), &name, spawn);
    let save = options.sinks.save.clone();
    let stop = capwalk::app::live::interrupt_flag()?;
    let result = capwalk::app::live::run_live(&config, &options, &name, input.as_mut(), &stop);
    drop(input);
    // The hints (a viewer left out) were said when the run started.
    let live = result?;
    let summary = &live.run;
    if args.json {
        println!("{}", serde_json::to_string(&live).context("writing JSON")?);
    } else {
        let worst = summary
            .landings
            .iter()
            .map(|l| l.error_m)
            .fold(0.0, f64::max);
        println!(
            "{}: {} steps in {:.2} s ({:.1}× real time), ended: {}; CP error RMS {:.1} mm, max {:.1} mm; \
             ZMP in region {:.0} % of single support{}; {} command changes, {} modified by \
             Algorithm 1; worst landing error {:.1} mm; COM estimate error RMS {:.1} mm",
            summary.scenario,
            summary.steps,
            summary.duration_s,
            summary.real_time_factor,
            live.ended,
            1e3 * summary.cp_error_rms_m,
            1e3 * summary.cp_error_max_m,
            100.0 * summary.zmp_in_region_share,
            if summary.region_is_the_robots {
                String::new()
            } else {
                format!(
                    " (in the robot's region {:.0} %, nominal ZMP in region {:.0} %)",
                    100.0 * summary.zmp_in_robot_region_share,
                    100.0 * summary.nominal_zmp_in_region_share
                )
            },
            summary.command_changes,
            summary.modifications.len(),
            1e3 * worst,
            1e3 * summary.com_estimate_error_rms_m,
        );
        let tipped = match (summary.support_lifted_ticks, summary.support_lift_max_m) {
            (Some(n), Some(h)) => format!(
                "; tipped (a corner over {:.0} mm off the ground) in {n}, highest corner {:.1} mm",
                1e3 * capwalk::app::metrics::SOLE_LIFTED_M,
                1e3 * h
            ),
            _ => String::new(),
        };
        println!(
            "support foot: an FSR at 0 in {} of {} single-support ticks{tipped}",
            summary.support_unloaded_ticks, summary.single_support_ticks
        );
        if let Some(l) = &live.loop_us {
            println!(
                "real-time loop: period p50 {:.0} µs, p99 {:.0} µs, max {:.0} µs, {} overruns in {} ticks",
                l.p50, l.p99, l.max, l.overruns, l.ticks
            );
        }
        if let Some(b) = &live.bus {
            println!(
                "bus: {} ticks, {:.0} µs last tick, {:.0} µs longest; {} timeouts, {} checksum \
                 errors, {} error-bit reports, {} retries ({} ok), {} reads lost",
                b.ticks,
                b.tick_us,
                b.max_tick_us,
                b.timeouts,
                b.checksum_errors,
                b.error_reports,
                b.retries,
                b.retries_ok,
                b.lost
            );
        }
        if let Some(path) = &save {
            println!(
                "recording: {} (in a browser: `capwalk view {}`; with the native viewer: \
                 `rerun {}`)",
                path.display(),
                path.display(),
                path.display()
            );
        }
    }
    if let Some(e) = &summary.recording_error {
        eprintln!("capwalk: warning: the recording is incomplete: {e}");
    }
    if let Some((t, reason)) = &summary.fall {
        anyhow::bail!("the robot fell at {t:.2} s: {reason}");
    }
    if kind == Kind::Script
        && live.ended != capwalk::app::summary::RunEnd::Finished
        && live.ended != capwalk::app::summary::RunEnd::Interrupted
    {
        anyhow::bail!("the scenario did not end within its max_duration");
    }
    Ok(())
}

fn stress_command(config: &Config, args: &StressArgs) -> anyhow::Result<()> {
    use std::io::{IsTerminal as _, Write as _};
    let params = capwalk::input::random_drive::DriveParams {
        duration_s: args.duration,
        range: args.commands.into(),
        push_impulse_ns: args
            .push_impulse
            .unwrap_or(capwalk::input::random_drive::DEFAULT_PUSH_IMPULSE_NS),
        ..Default::default()
    };
    params.validate().map_err(anyhow::Error::msg)?;
    let jobs = args.jobs.map_or_else(
        || std::thread::available_parallelism().map_or(1, std::num::NonZero::get),
        |j| j as usize,
    );
    let setup = capwalk::controller::RunChoices {
        reference: args
            .reference
            .map_or(config.gait.reference, ReferenceMode::from),
        stabilizer: args.stabilizer.into(),
        ..capwalk::controller::RunChoices::from_config(config)
    };
    let options = capwalk::app::stress::StressOptions {
        drives: args.drives,
        seed: args.seed,
        params,
        jobs,
        setup,
        sim: args.robot.params(args.physics),
        save_failures: args.save_failures.clone(),
    };
    let stop = capwalk::app::live::interrupt_flag()?;
    let show = std::io::stderr().is_terminal();
    let start = std::time::Instant::now();
    let report = capwalk::app::stress::stress(config, &options, &stop, |done, total, falls| {
        if show {
            let width = 30;
            let filled = (width * done as usize) / total.max(1) as usize;
            eprint!(
                "\r  [{}{}] {done}/{total} drives, {falls} fell, {:.0} s ",
                "#".repeat(filled),
                ".".repeat(width - filled),
                start.elapsed().as_secs_f64()
            );
            let _ = std::io::stderr().flush();
        }
    })?;
    if show {
        eprintln!();
    }
    if args.json {
        println!(
            "{}",
            serde_json::to_string(&report).context("writing JSON")?
        );
    } else {
        print!("{}", report.to_text());
    }
    let failed = report.falls + report.errors;
    if failed > 0 {
        anyhow::bail!("{failed} of {} drives fell or failed", report.completed);
    }
    Ok(())
}

fn emulate_command(
    config: &Config,
    sim: Option<capwalk::backend::sim::SimParams>,
    lockstep: bool,
    faults: &str,
    seed: u64,
) -> anyhow::Result<()> {
    use std::io::Write as _;
    let faults = capwalk::bus::emulator::Faults::parse(faults)?;
    let options = capwalk::app::emulate::EmulateOptions {
        sim,
        faults: faults.clone(),
        seed,
        timing: true,
        lockstep,
    };
    let stop = capwalk::app::live::interrupt_flag()?;
    let emulator = capwalk::app::emulate::start(config, &options)?;
    let path = emulator.path().unwrap_or("?").to_owned();
    println!("{path}");
    std::io::stdout().flush().context("writing the path")?;
    eprintln!(
        "capwalk: emulating the DARwIn-OP bus{} on {path} at 1 Mbps (faults: {faults}); {}; \
         drive it with `capwalk run --backend robot --port {path}{}`; Ctrl-C ends",
        if sim.is_some() {
            " with the simulated robot behind it"
        } else {
            ""
        },
        options.mode_text(),
        if lockstep { " [--fast]" } else { "" },
    );
    // In real time, say when the physics cannot keep up (at most every 5 s).
    let mut reported = capwalk::bus::emulator::PlantStats::default();
    let mut last_report = std::time::Instant::now();
    while !stop.load(std::sync::atomic::Ordering::SeqCst) && !emulator.is_finished() {
        std::thread::sleep(std::time::Duration::from_millis(50));
        let plant = emulator.with_emulator(|e| e.plant_stats());
        let behind = plant.late > reported.late || plant.dropped > reported.dropped;
        if behind && last_report.elapsed() >= std::time::Duration::from_secs(5) {
            eprintln!(
                "capwalk: the simulated robot is behind real time: {} of {} periods started more \
                 than a period late (then caught up), {} dropped (the simulated world ran that \
                 much slower than the wall clock); a release build or a quieter machine helps",
                plant.late, plant.periods, plant.dropped
            );
            reported = plant;
            last_report = std::time::Instant::now();
        }
    }
    let (stats, plant) = emulator.with_emulator(|e| (e.stats(), e.plant_stats()));
    let end = emulator.stop()?;
    eprintln!(
        "capwalk: emulator ended ({end:?}): {} instructions ({} SYNC_WRITE, {} BULK_READ), {} \
         answers, {} dropped and {} corrupted by faults, {} bad packets",
        stats.instructions,
        stats.sync_writes,
        stats.bulk_reads,
        stats.replies,
        stats.dropped,
        stats.corrupted,
        stats.bad_packets
    );
    if sim.is_some() && !lockstep {
        eprintln!(
            "capwalk: simulated robot: {} periods in real time, {} late, {} dropped, largest lag \
             {:.1} ms",
            plant.periods,
            plant.late,
            plant.dropped,
            1e3 * plant.max_lag_s
        );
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

fn calibrate_command(
    config: &Config,
    config_path: Option<&std::path::Path>,
    args: &CalibrateArgs,
) -> anyhow::Result<()> {
    use capwalk::app::backends::{BackendChoice, RobotPort};
    let backend = match args.backend {
        BackendKind::Sim => BackendChoice::Sim(args.robot.params(PhysicsKind::Standard)),
        BackendKind::Robot => BackendChoice::Robot(RobotPort {
            path: args.port.clone(),
            pace: true,
        }),
    };
    let c = capwalk::app::calibrate::calibrate(config, &backend, args.duration)?;
    let mm = |v: f64| v * 1e3;
    let summary = format!(
        "Written by `capwalk calibrate` ({} backend): standing still for {:.1} s, the FSRs' centre \
         of pressure was\n({:.1}, {:.1}) mm from the model's COM ({:.1} N on the feet of {:.1} N), so \
         the torso COM offset is\n({:.1}, {:.1}, {:.1}) mm (it was ({:.1}, {:.1}, {:.1}) mm). Use it with \
         `capwalk run --config <this file>`.\n",
        match args.backend {
            BackendKind::Sim => "sim",
            BackendKind::Robot => "robot",
        },
        args.duration,
        mm(c.com_error_m[0]),
        mm(c.com_error_m[1]),
        c.load_n,
        c.weight_n,
        mm(c.offset_m[0]),
        mm(c.offset_m[1]),
        mm(c.offset_m[2]),
        mm(c.previous_offset_m[0]),
        mm(c.previous_offset_m[1]),
        mm(c.previous_offset_m[2]),
    );
    // The file starts with the same summary, as TOML comments.
    let note: String = summary.lines().map(|l| format!("# {l}\n")).collect();
    capwalk::app::calibrate::write(&c, config_path, &args.output, args.force, &note)?;
    if args.json {
        println!("{}", serde_json::to_string(&c)?);
    } else {
        print!("{summary}");
        println!("wrote {}", args.output.display());
    }
    Ok(())
}

/// `capwalk view`: the recording in the browser until Ctrl-C.
fn view_command(
    file: &std::path::Path,
    port: u16,
    data_port: u16,
    no_browser: bool,
) -> anyhow::Result<()> {
    let web = capwalk::viz::WebViewer {
        page_port: port,
        data_port,
        open_browser: !no_browser && capwalk::app::launch::display_available(),
    };
    let served = capwalk::viz::sinks::serve_recording(file, &web)?;
    for problem in &served.status.problems {
        eprintln!("capwalk: warning: {}: {problem}", file.display());
    }
    if !served.status.closed {
        eprintln!(
            "capwalk: warning: {} is truncated (no footer): shown up to where it ends",
            file.display()
        );
    }
    eprintln!(
        "capwalk: {} ({} messages) in the browser: {}\ncapwalk: serving until Ctrl-C",
        file.display(),
        served.messages,
        served.page.url
    );
    let stop = capwalk::app::live::interrupt_flag().context("installing the Ctrl-C handler")?;
    while !stop.load(std::sync::atomic::Ordering::SeqCst) {
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    Ok(())
}
