//! `capwalk emulate`: the bus emulator (a CM-730, 20 MX-28 and two FSR boards, [`crate::bus::emulator`])
//! on a named pseudo-terminal, so that `capwalk run --backend robot --port <path>`, or any
//! Dynamixel protocol-1.0 client, drives it through the real protocol. With `--sim` the rapier3d
//! robot stands behind it: the servo drives move the simulated servos, and its encoders, joint
//! speeds, servo torques (Present Load), FSRs and IMU become the devices' registers.
//!
//! Two modes ([`crate::bus::emulator::pty`] has the details):
//! - real time (the default): the emulator's clock is the wall clock since it started; with
//!   `--sim` the physics advances one control period per period of wall time whether or not a
//!   host writes, so a client that writes a goal and polls the present position sees the servo
//!   get there. A physics slower than real time is counted and reported (periods late, dropped).
//! - lockstep (`--lockstep`): the emulator's clock advances one control period per SYNC_WRITE
//!   received, and so does the simulated robot: a fault comes at the same moment of a run
//!   however fast the host goes, and `capwalk run --fast` (faster than real time) walks
//!   reproducibly. Without SYNC_WRITEs the world stands still.
//!
//! Fault times are on the emulator's clock of the mode.
//!
//! Limitation: the simulated servos run the `[servo]` gains of the configuration (what the robot
//! backend writes every tick), fixed when the simulator is built; the P/I/D registers a client
//! writes do not change them.

use crate::backend::mx28::ServoConfig;
use crate::backend::sim::{SimError, SimParams, Simulator};
use crate::bus::emulator::PlantState;
use crate::bus::emulator::{
    Emulator, EmulatorOptions, EmulatorThread, Faults, Plant, ServeOptions, ServoModel,
    open_named_pty,
};
use crate::config::Config;
use crate::model::{Joints, ModelError, RobotModel};
use crate::sensors::ticks_to_angle;

/// Why the emulator cannot start.
#[derive(Debug, thiserror::Error)]
pub enum EmulateError {
    #[error("cannot open a pseudo-terminal: {0}")]
    Pty(#[from] serialport::Error),
    #[error("cannot start the emulator thread: {0}")]
    Thread(#[from] std::io::Error),
    #[error(transparent)]
    Sim(#[from] SimError),
    #[error(transparent)]
    Model(#[from] ModelError),
}

/// How the emulator runs.
#[derive(Debug, Clone, PartialEq)]
pub struct EmulateOptions {
    /// The simulated robot behind the bus (`None`: servos reach their goals at once, the sensors
    /// read a robot at rest with no load on its feet).
    pub sim: Option<SimParams>,
    pub faults: Faults,
    /// Seed of the random faults.
    pub seed: u64,
    /// Byte timing at 1 Mbps (`false`: answers as soon as possible).
    pub timing: bool,
    /// Lockstep (one control period per SYNC_WRITE) instead of real time (module doc).
    pub lockstep: bool,
}

impl EmulateOptions {
    /// The mode in words, for the startup message.
    #[must_use]
    pub fn mode_text(&self) -> &'static str {
        match (self.lockstep, self.sim.is_some()) {
            (false, true) => {
                "real time: the simulated robot advances one control period per period of wall \
                 time, with or without writes"
            }
            (false, false) => "real time: the emulator's clock is the wall clock",
            (true, true) => {
                "lockstep: the simulated robot and the emulator's clock advance one control \
                 period per SYNC_WRITE received (the world stands still without them)"
            }
            (true, false) => {
                "lockstep: the emulator's clock advances one control period per SYNC_WRITE \
                 received"
            }
        }
    }
}

/// The simulator as the robot behind the bus.
pub struct SimPlant {
    sim: Simulator,
}

impl SimPlant {
    /// A simulated robot as [`crate::backend::sim`] builds it, stepped every `control_dt` s.
    ///
    /// # Errors
    /// The model or the simulator parameters are not usable.
    pub fn new(
        params: SimParams,
        servo: ServoConfig,
        control_dt: f64,
    ) -> Result<SimPlant, EmulateError> {
        let model = RobotModel::darwin_op()?;
        Ok(SimPlant {
            sim: Simulator::new(&model, params, servo, control_dt)?,
        })
    }
}

impl Plant for SimPlant {
    /// The sensors, the joint velocities (rad/s, positive towards increasing ticks: the URDF
    /// axes are the servos' positive directions) and the torque each servo applied along its
    /// axis over the last period (N·m), for Present Speed and Present Load.
    fn state(&self) -> PlantState {
        PlantState {
            sensors: self.sim.sensors(),
            joint_velocity: self.sim.joint_velocities(),
            servo_torque: self.sim.servo_torques(),
        }
    }

    fn period_s(&self) -> f64 {
        self.sim.period_s()
    }

    fn step(&mut self, drive: &Joints<u16>) -> Result<PlantState, String> {
        let targets = drive.map(ticks_to_angle);
        self.sim.step_period(&targets).map_err(|e| e.to_string())?;
        Ok(self.state())
    }
}

/// The emulator options for `options` under `config`: the servo model and the clock.
#[must_use]
pub fn emulator_options(config: &Config, options: &EmulateOptions) -> EmulatorOptions {
    EmulatorOptions {
        faults: options.faults.clone(),
        seed: options.seed,
        servo_model: if options.sim.is_some() {
            ServoModel::External
        } else {
            ServoModel::InstantGoal
        },
        tick_period_s: options.lockstep.then_some(config.control.dt),
    }
}

/// Opens a named pseudo-terminal and serves the emulator on it until the thread is stopped
/// (or the cable-pull fault comes). Its path is [`EmulatorThread::path`].
///
/// # Errors
/// [`EmulateError`].
pub fn start(config: &Config, options: &EmulateOptions) -> Result<EmulatorThread, EmulateError> {
    let pty = open_named_pty()?;
    let emulator = Emulator::new(emulator_options(config, options));
    let plant: Option<Box<dyn Plant>> = match options.sim {
        Some(params) => Some(Box::new(SimPlant::new(
            params,
            config.servo,
            config.control.dt,
        )?)),
        None => None,
    };
    let serve = ServeOptions {
        byte_time: if options.timing {
            ServeOptions::default().byte_time
        } else {
            std::time::Duration::ZERO
        },
        real_time: !options.lockstep,
        ..ServeOptions::default()
    };
    Ok(EmulatorThread::spawn_named(pty, emulator, plant, serve)?)
}

/// A measured bus round trip.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct RoundTrip {
    /// One tick's SYNC_WRITE + BULK_READ through the emulator on a pty, µs.
    pub median_us: f64,
    pub p99_us: f64,
    pub ticks: usize,
}

/// Why the round trip could not be measured.
#[derive(Debug, thiserror::Error)]
pub enum RoundTripError {
    #[error(transparent)]
    Emulate(#[from] EmulateError),
    #[error(transparent)]
    Robot(#[from] crate::backend::robot::RobotError),
    #[error(transparent)]
    Backend(#[from] crate::backend::BackendError),
}

/// Drives the robot backend against the emulator (no simulator, 1 Mbps timing) on a
/// pseudo-terminal pair for `ticks` unpaced ticks and times each tick's exchange: the wire time
/// the emulator models plus what the pty and both threads add. For `capwalk bench`.
///
/// # Errors
/// [`RoundTripError`].
pub fn roundtrip_bench(config: &Config, ticks: usize) -> Result<RoundTrip, RoundTripError> {
    use crate::backend::Backend as _;
    let (master, host) = serialport::TTYPort::pair().map_err(EmulateError::from)?;
    let options = EmulateOptions {
        sim: None,
        faults: Faults::none(),
        seed: 1,
        timing: true,
        lockstep: true,
    };
    let emulator = Emulator::new(emulator_options(config, &options));
    let thread = EmulatorThread::spawn(master, emulator, ServeOptions::default())
        .map_err(EmulateError::from)?;
    let model = RobotModel::darwin_op().map_err(EmulateError::from)?;
    let robot_config = crate::backend::robot::RobotConfig {
        power_on_wait_s: 0.0,
        ..config.robot
    };
    let mut robot = crate::backend::robot::Robot::connect(
        host,
        &robot_config,
        config.servo,
        &model,
        config.control.dt,
        false,
    )?;
    let hold = robot.goals().map(ticks_to_angle);
    let mut us = Vec::with_capacity(ticks);
    for _ in 0..ticks {
        robot.step(&hold)?;
        us.push(robot.stats().tick_us);
    }
    drop(robot);
    // The host has closed its end: the thread ends by itself.
    drop(thread);
    us.sort_by(f64::total_cmp);
    let at = |q: f64| super::summary::quantile(&us, q).unwrap_or(0.0);
    Ok(RoundTrip {
        median_us: at(0.5),
        p99_us: at(0.99),
        ticks: us.len(),
    })
}
