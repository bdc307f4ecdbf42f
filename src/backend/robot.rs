//! The real DARwIn-OP over its serial bus (method.md §4): Dynamixel protocol 1.0 at 1 Mbps to the
//! CM-730 (ID 200), 20 MX-28 (IDs 1..=20) and the FSR boards (111 right, 112 left).
//!
//! - [`Robot::connect`]: powers the Dynamixel ports (CM-730 register 24 = 1) and waits as the
//!   framework does (300 ms), pings and reads every servo's present position once, pings both FSR
//!   boards. A missing leg servo or FSR board refuses the connection, naming it; a missing arm or
//!   head servo is a warning and that joint is left out (the arms and head only hold a pose).
//!   Then goals = present positions, moving speed 0 (no limit: the driver ramps), torque on.
//! - [`Backend::prepare`]: a cosine ramp over `robot.ramp_s` (default 2 s) from the present
//!   positions to the start posture, then `robot.settle_s` (0.5 s) holding it, paced to real
//!   time.
//! - [`Backend::step`], one 5 ms tick: one SYNC_WRITE from address 26 (D, I, P, 0, goal L, goal H
//!   per servo, darwin-op.md §2.5), goals clamped to the model's joint limits, and one BULK_READ
//!   of the CM-730's block (24..=53), both FSR blocks (26..=35) and one servo's present position,
//!   round robin: the servo's status carries its error bits (overload, overheating, voltage),
//!   which no other packet of the tick would show.
//! - Encoders: the robot does not bulk-read all present positions (2.2 ms more a tick: 4.5 of the
//!   5 ms, no room for a retry). [`Backend::sensors`] reports the goals sent as the encoders, as
//!   the ROBOTIS framework's own walking does.
//! - Faults, each counted in [`BusStats`]: the tick's answers are awaited until
//!   `robot.tick_budget_ms` (a late answer is better than a retry, which would discard it); a
//!   device's answer that is missing (a later device answered, or the budget is over) or fails
//!   its checksum is retried with a READ while the tick's bus time stays under the budget
//!   (never for a device already given up on)
//!   (a notice [`Severity::Info`], at most one per kind per `robot.notice_interval_s`). A CM-730
//!   or FSR board unanswered `robot.board_fault_ticks` ticks in a row, or a servo that fails or
//!   reports an error bit in `robot.servo_fault_reads` reads in a row (a servo in trouble is read
//!   again on the next tick), gives [`Severity::Stop`]: the session holds the posture. A port
//!   that is gone (cable pulled) is a [`BackendError`].
//! - [`Backend::torque_off`] writes torque enable 0 to every servo and stops writing goals.
//!   Dropping a [`Robot`] writes nothing: the servos keep their torque and hold the last goal,
//!   never limp; the port is closed.

use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};
use serialport::SerialPort;
use thiserror::Error;

use super::mx28::ServoConfig;
use super::{Backend, BackendError, Notice, Severity};
use crate::Side;
use crate::bus::cycle::{ServoCommand, goal_sync_write, robot_bulk_items};
use crate::bus::host::{BusPort, Exchange, Expect, Host, LinkError, ReplyFault};
use crate::bus::protocol::{
    BulkReadItem, EncodeError, ErrorBits, Instruction, StatusPacket, SyncWrite,
};
use crate::bus::table::{Cm730Block, FsrBlock, id, mx28, slot};
use crate::model::{JointId, Joints, RobotModel};
use crate::sensors::{SensorFrame, angle_to_ticks, ticks_to_angle};

/// The `[robot]` section of the configuration (every key documented in
/// `assets/config/default.toml`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotConfig {
    /// Ramp from the present positions to the start posture, s.
    pub ramp_s: f64,
    /// Then hold the start posture this long for the robot to settle, s.
    pub settle_s: f64,
    /// Wait after powering the Dynamixel ports, s (the framework's 300 ms).
    pub power_on_wait_s: f64,
    /// Allowed beyond an exchange's wire time for the answers to arrive, ms (USB latency).
    pub reply_margin_ms: f64,
    /// Wait for each answer while connecting, ms beyond the wire time.
    pub connect_margin_ms: f64,
    /// Attempts per device while connecting.
    pub connect_attempts: u32,
    /// Retries of a device's failed answer within one tick.
    pub retries: u32,
    /// Retries are made only while the tick's bus time is below this, ms.
    pub tick_budget_ms: f64,
    /// Ticks in a row the CM-730 or an FSR board may go unanswered before walking stops.
    pub board_fault_ticks: u32,
    /// Reads in a row a servo may fail or report an error bit before walking stops.
    pub servo_fault_reads: u32,
    /// At most one info notice per kind of transient fault this often, s.
    pub notice_interval_s: f64,
}

impl Default for RobotConfig {
    /// The shipped defaults (the same as `assets/config/default.toml`).
    fn default() -> RobotConfig {
        RobotConfig {
            ramp_s: 2.0,
            settle_s: 0.5,
            power_on_wait_s: 0.3,
            reply_margin_ms: 2.0,
            connect_margin_ms: 20.0,
            connect_attempts: 3,
            retries: 2,
            tick_budget_ms: 4.5,
            board_fault_ticks: 20,
            servo_fault_reads: 3,
            notice_interval_s: 1.0,
        }
    }
}

impl RobotConfig {
    /// Checks every value; the error names the key.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        let non_negative = |key: &'static str, v: f64, max: f64| {
            if v.is_finite() && (0.0..=max).contains(&v) {
                Ok(())
            } else {
                Err((key, format!("must be between 0 and {max}, is {v}")))
            }
        };
        non_negative("robot.ramp_s", self.ramp_s, 60.0)?;
        non_negative("robot.settle_s", self.settle_s, 60.0)?;
        non_negative("robot.power_on_wait_s", self.power_on_wait_s, 10.0)?;
        non_negative("robot.reply_margin_ms", self.reply_margin_ms, 1000.0)?;
        non_negative("robot.connect_margin_ms", self.connect_margin_ms, 1000.0)?;
        non_negative("robot.tick_budget_ms", self.tick_budget_ms, 1000.0)?;
        non_negative("robot.notice_interval_s", self.notice_interval_s, 3600.0)?;
        for (key, n) in [
            ("robot.connect_attempts", self.connect_attempts),
            ("robot.board_fault_ticks", self.board_fault_ticks),
            ("robot.servo_fault_reads", self.servo_fault_reads),
        ] {
            if n == 0 {
                return Err((key, "must be at least 1".into()));
            }
        }
        if self.retries > 10 {
            return Err(("robot.retries", "must be at most 10".into()));
        }
        Ok(())
    }
}

/// Why the robot cannot be driven.
#[derive(Debug, Error)]
pub enum RobotError {
    #[error(transparent)]
    Link(#[from] LinkError),
    #[error(transparent)]
    Encode(#[from] EncodeError),
    #[error("{port}: cannot open: {reason}")]
    Open { port: String, reason: String },
    #[error(
        "{port}: nothing answers as the CM-730 (ID 200) at 1 Mbps: is the robot switched on, and \
         is this its USB port?"
    )]
    NoCm730 { port: String },
    #[error("{port}: the CM-730 did not switch the Dynamixel power on ({why})")]
    PowerOn { port: String, why: String },
    #[error(
        "{port}: servos not answering: {missing}; the robot cannot walk without every leg servo \
         (check the servo cables and the power switch)"
    )]
    MissingLegServos { port: String, missing: String },
    #[error("{port}: FSR board {board} does not answer; the controller needs both feet's FSRs")]
    MissingFsr { port: String, board: String },
}

/// Opens a serial port to the CM-730: 1 Mbps, 8N1, no flow control, exclusive.
///
/// # Errors
/// [`RobotError::Open`], saying whether the port is missing, not ours to open (the dialout
/// group) or busy.
pub fn open_port(path: &str) -> Result<Box<dyn SerialPort>, RobotError> {
    let opened = serialport::new(path, 1_000_000)
        .data_bits(serialport::DataBits::Eight)
        .parity(serialport::Parity::None)
        .stop_bits(serialport::StopBits::One)
        .flow_control(serialport::FlowControl::None)
        .timeout(Duration::from_millis(1))
        .open();
    opened.map_err(|e| {
        let reason = match e.kind() {
            serialport::ErrorKind::NoDevice => format!(
                "busy or not a serial device ({e}): another program (another capwalk, a serial \
                 console, ModemManager) may have it open"
            ),
            serialport::ErrorKind::Io(std::io::ErrorKind::NotFound) => format!(
                "no such port ({e}): is the robot's USB cable plugged in? `ls /dev/ttyUSB*` lists \
                 the candidates"
            ),
            serialport::ErrorKind::Io(std::io::ErrorKind::PermissionDenied) => format!(
                "permission denied ({e}): add yourself to the dialout group (`sudo usermod -aG \
                 dialout $USER`, then log in again) or install the udev rule of docs/robot.md"
            ),
            _ => e.to_string(),
        };
        RobotError::Open {
            port: path.to_owned(),
            reason,
        }
    })
}

pub use crate::bus::stats::BusStats;

/// Error bits that mean a servo (or board) is in trouble.
const TROUBLE: ErrorBits = ErrorBits::from_bits(
    ErrorBits::OVERLOAD.bits() | ErrorBits::OVERHEATING.bits() | ErrorBits::INPUT_VOLTAGE.bits(),
);

/// Kinds of transient fault, for rate-limited info notices.
const KIND_TIMEOUT: usize = 0;
const KIND_CHECKSUM: usize = 1;
const KIND_LOST: usize = 2;

/// What is known of one device's health.
#[derive(Debug, Clone, Copy, Default)]
struct Health {
    /// Reads in a row (servos) or ticks in a row (boards) without a usable answer.
    misses: u32,
    /// Answers in a row with a trouble bit.
    troubled: u32,
    /// A warning was given for the current trouble.
    warned: bool,
    /// A stop was given for this device.
    stopped: bool,
}

/// The real robot (module doc).
pub struct Robot<P: BusPort = Box<dyn SerialPort>> {
    host: Host<P>,
    config: RobotConfig,
    /// The gains written to the servos every tick.
    servo: ServoConfig,
    dt_s: f64,
    pace: bool,
    limits: Joints<(f64, f64)>,
    /// Servos that answered at connect (the others are left out of every packet).
    present: Joints<bool>,
    /// The sensors of the last tick. Its `encoders` are the goals last sent, ticks: the robot
    /// does not read present positions each tick (module doc), so they are the encoder estimate,
    /// and the goals of the next SYNC_WRITE.
    frame: SensorFrame,
    torque_on: bool,
    next_tick: Option<Instant>,
    /// Round robin of the servo read each tick.
    health_next: usize,
    /// A servo to read again next tick.
    recheck: Option<JointId>,
    health: [Health; slot::COUNT],
    stats: BusStats,
    notices: Vec<Notice>,
    /// Per transient kind: the tick of the last notice, and faults since.
    info_last: [Option<u64>; 3],
    info_since: [u64; 3],
}

fn slot_name(slot: usize) -> String {
    match slot {
        slot::CM730 => "the CM-730 (ID 200)".into(),
        slot::FSR_LEFT => format!("FSR board {} (left foot)", id::FSR_LEFT),
        slot::FSR_RIGHT => format!("FSR board {} (right foot)", id::FSR_RIGHT),
        s => JointId::ALL.get(s).map_or_else(
            || format!("device slot {s}"),
            |j| format!("servo {} (ID {})", j.urdf_name(), j.dynamixel_id()),
        ),
    }
}

fn ms(v: f64) -> Duration {
    Duration::from_secs_f64(v.max(0.0) * 1e-3)
}

impl<P: BusPort> Robot<P> {
    /// Connects to the robot on `port` (module doc). `dt_s` is the control period; `pace`
    /// makes every tick wait for its time (a real robot; an emulator in lockstep needs not).
    ///
    /// # Errors
    /// [`RobotError`] naming what does not answer.
    pub fn connect(
        port: P,
        config: &RobotConfig,
        servo: ServoConfig,
        model: &RobotModel,
        dt_s: f64,
        pace: bool,
    ) -> Result<Robot<P>, RobotError> {
        let mut host = Host::new(port, ms(config.connect_margin_ms));
        let name = host.port_name().to_owned();
        let attempts = config.connect_attempts.max(1);
        let ask = |host: &mut Host<P>, i: &Instruction, params: usize| {
            let mut last = Err(ReplyFault::Timeout);
            for _ in 0..attempts {
                last = host.request(i, params)?;
                if last.is_ok() {
                    break;
                }
            }
            Ok::<_, LinkError>(last)
        };
        if ask(&mut host, &Instruction::Ping { id: id::CM730 }, 0)?.is_err() {
            return Err(RobotError::NoCm730 { port: name });
        }
        match ask(&mut host, &crate::bus::cycle::dxl_power(true), 0)? {
            Ok(s) if s.error.is_empty() => {}
            Ok(s) => {
                return Err(RobotError::PowerOn {
                    port: name,
                    why: format!("error bits: {}", s.error),
                });
            }
            Err(f) => {
                return Err(RobotError::PowerOn {
                    port: name,
                    why: f.name().into(),
                });
            }
        }
        std::thread::sleep(Duration::from_secs_f64(config.power_on_wait_s));
        let mut present = Joints::splat(false);
        let mut goals = Joints::splat(2048u16);
        for joint in JointId::ALL {
            let servo = joint.dynamixel_id();
            if ask(&mut host, &Instruction::Ping { id: servo }, 0)?.is_err() {
                continue;
            }
            let read = Instruction::Read {
                id: servo,
                address: mx28::PRESENT_POSITION,
                length: 2,
            };
            if let Ok(s) = ask(&mut host, &read, 2)?
                && let [lo, hi] = s.params[..]
            {
                present[joint] = true;
                goals[joint] = u16::from_le_bytes([lo, hi]).min(mx28::MAX_TICKS);
            }
        }
        let missing = |legs: bool| -> Vec<String> {
            JointId::ALL
                .into_iter()
                .filter(|&j| !present[j] && j.is_leg() == legs)
                .map(|j| format!("{} (ID {})", j.urdf_name(), j.dynamixel_id()))
                .collect()
        };
        let legs = missing(true);
        if !legs.is_empty() {
            return Err(RobotError::MissingLegServos {
                port: name,
                missing: legs.join(", "),
            });
        }
        for side in Side::BOTH {
            let board = id::fsr(side);
            if ask(&mut host, &Instruction::Ping { id: board }, 0)?.is_err() {
                return Err(RobotError::MissingFsr {
                    port: name,
                    board: format!("{board} ({} foot)", side.name()),
                });
            }
        }
        let mut notices = Vec::new();
        let upper = missing(false);
        if !upper.is_empty() {
            notices.push(Notice {
                severity: Severity::Warning,
                text: format!(
                    "robot: arm/head servos not answering, left out: {}",
                    upper.join(", ")
                ),
            });
        }
        let mut robot = Robot {
            host: Host::new(host.into_port(), ms(config.reply_margin_ms)),
            config: *config,
            servo,
            dt_s,
            pace,
            limits: Joints::from_fn(|j| model.joint_limits(j)),
            present,
            frame: SensorFrame {
                encoders: goals,
                ..SensorFrame::default()
            },
            torque_on: false,
            next_tick: None,
            health_next: 0,
            recheck: None,
            health: [Health::default(); slot::COUNT],
            stats: BusStats::default(),
            notices,
            info_last: [None; 3],
            info_since: [0; 3],
        };
        // Hold where they are, no speed limit (the driver ramps), then torque on.
        let hold = robot.cycle_write();
        let speed = robot.register_write(mx28::MOVING_SPEED, &[0, 0])?;
        let torque = robot.register_write(mx28::TORQUE_ENABLE, &[1])?;
        robot.host.send(&[&hold, &speed, &torque])?;
        robot.torque_on = true;
        Ok(robot)
    }

    /// The counts so far.
    #[must_use]
    pub fn stats(&self) -> BusStats {
        self.stats
    }

    /// Servos that answered at connect.
    #[must_use]
    pub fn present(&self) -> Joints<bool> {
        self.present
    }

    /// The goals last sent, ticks.
    #[must_use]
    pub fn goals(&self) -> Joints<u16> {
        self.frame.encoders
    }
    /// A SYNC_WRITE of `data` at `address` to every present servo.
    fn register_write(&self, address: u8, data: &[u8]) -> Result<Instruction, EncodeError> {
        let length = u8::try_from(data.len()).unwrap_or(u8::MAX);
        let mut sync = SyncWrite::new(address, length);
        for j in JointId::ALL.into_iter().filter(|&j| self.present[j]) {
            sync.push(j.dynamixel_id(), data)?;
        }
        Ok(Instruction::SyncWrite(sync))
    }

    /// The cycle SYNC_WRITE of the current goals.
    fn cycle_write(&self) -> Instruction {
        let commands = Joints::from_fn(|j| {
            self.present[j].then(|| ServoCommand {
                goal_ticks: self.frame.encoders[j],
                p_gain: self.servo.gains(j).p,
                i_gain: self.servo.gains(j).i,
                d_gain: self.servo.gains(j).d,
            })
        });
        goal_sync_write(&commands)
    }

    /// Waits for the tick's time (paced robots).
    fn wait_for_tick(&mut self) {
        if !self.pace {
            return;
        }
        let period = Duration::from_secs_f64(self.dt_s);
        let now = Instant::now();
        if let Some(next) = self.next_tick
            && next > now
        {
            std::thread::sleep(next - now);
            self.next_tick = Some(next + period);
        } else {
            self.next_tick = Some(now + period);
        }
    }

    /// The servo read this tick: one in trouble again, else the next present one.
    fn health_servo(&mut self) -> Option<JointId> {
        // A servo already given up on is not read again: the others keep their turns.
        if let Some(j) = self
            .recheck
            .take()
            .filter(|j| !self.health[j.index()].stopped)
        {
            return Some(j);
        }
        for _ in 0..JointId::COUNT {
            let j = JointId::ALL[self.health_next % JointId::COUNT];
            self.health_next = (self.health_next + 1) % JointId::COUNT;
            if self.present[j] && !self.health[j.index()].stopped {
                return Some(j);
            }
        }
        None
    }

    fn info(&mut self, kind: usize, text: String) {
        let interval = (self.config.notice_interval_s / self.dt_s).round() as u64;
        let due = self.info_last[kind].is_none_or(|t| self.stats.ticks >= t + interval);
        if due {
            let more = std::mem::take(&mut self.info_since[kind]);
            let tail = if more > 0 {
                format!(" ({more} more since the last notice)")
            } else {
                String::new()
            };
            self.notices.push(Notice {
                severity: Severity::Info,
                text: format!("{text}{tail}"),
            });
            self.info_last[kind] = Some(self.stats.ticks);
        } else {
            self.info_since[kind] += 1;
        }
    }

    fn stop(&mut self, slot: usize, text: String) {
        if !self.health[slot].stopped {
            self.health[slot].stopped = true;
            self.notices.push(Notice {
                severity: Severity::Stop,
                text,
            });
        }
    }

    /// Takes note of a fault of one answer (counts it).
    fn count_fault(&mut self, fault: ReplyFault) {
        match fault {
            ReplyFault::Timeout => self.stats.timeouts += 1,
            ReplyFault::Checksum => self.stats.checksum_errors += 1,
        }
    }

    /// Uses an answer: `Ok(())` if its data was usable.
    fn accept(&mut self, slot: usize, status: &StatusPacket) -> Result<(), ReplyFault> {
        let usable = match slot {
            slot::CM730 => Cm730Block::from_bytes(&status.params)
                .map(|b| {
                    self.frame.gyro = b.gyro;
                    self.frame.accel = b.accel;
                    if !b.dxl_power {
                        self.stop(
                            slot::CM730,
                            "robot: the CM-730 reports the Dynamixel power off".into(),
                        );
                    }
                })
                .is_ok(),
            slot::FSR_LEFT | slot::FSR_RIGHT => {
                let side = slot::side(slot).unwrap_or(Side::Left);
                FsrBlock::from_bytes(&status.params)
                    .map(|b| self.frame.fsr[side.index()] = b.to_foot(side))
                    .is_ok()
            }
            _ => status.params.len() == 2,
        };
        if !usable {
            // The wrong number of data bytes: as bad as a corrupted packet.
            return Err(ReplyFault::Checksum);
        }
        let trouble = ErrorBits::from_bits(status.error.bits() & TROUBLE.bits());
        let h = &mut self.health[slot];
        if trouble.is_empty() {
            h.troubled = 0;
            h.warned = false;
            return Ok(());
        }
        self.stats.error_reports += 1;
        h.troubled += 1;
        let count = h.troubled;
        let (threshold, _) = self.fault_threshold(slot);
        if count >= threshold {
            self.stop(
                slot,
                format!(
                    "robot: {} reports {trouble} in {count} answers in a row",
                    slot_name(slot)
                ),
            );
        } else if !std::mem::replace(&mut self.health[slot].warned, true) {
            self.notices.push(Notice {
                severity: Severity::Warning,
                text: format!("robot: {} reports {trouble}", slot_name(slot)),
            });
        }
        // A servo in trouble is read again next tick (boards are read every tick anyway).
        self.recheck = slot::joint(slot);
        Ok(())
    }

    /// How many faults in a row stop walking for `slot`, and what they count: servos are read
    /// one a tick (reads), the boards every tick (ticks).
    fn fault_threshold(&self, slot: usize) -> (u32, &'static str) {
        if slot::joint(slot).is_some() {
            (self.config.servo_fault_reads, "reads")
        } else {
            (self.config.board_fault_ticks, "ticks")
        }
    }

    /// A device whose answer is still missing after the retries.
    fn missed(&mut self, slot: usize, fault: ReplyFault) {
        self.stats.lost += 1;
        self.health[slot].misses += 1;
        let count = self.health[slot].misses;
        let (threshold, unit) = self.fault_threshold(slot);
        if count >= threshold {
            self.stop(
                slot,
                format!(
                    "robot: {} has not answered for {count} {unit} in a row ({})",
                    slot_name(slot),
                    fault.name()
                ),
            );
        } else {
            self.info(
                KIND_LOST,
                format!(
                    "robot: {} not answering ({}), last data kept",
                    slot_name(slot),
                    fault.name()
                ),
            );
        }
        // A servo in trouble is read again next tick (boards are read every tick anyway).
        self.recheck = slot::joint(slot);
    }

    /// One tick on the bus: the goals (if torque is on), the sensors, retries (module doc).
    fn exchange_tick(&mut self) -> Result<(), RobotError> {
        self.wait_for_tick();
        let start = Instant::now();
        let budget_end = start + ms(self.config.tick_budget_ms);
        let servo = self.health_servo();
        let items = robot_bulk_items(servo.map(JointId::dynamixel_id));
        let bulk = Instruction::BulkRead(items.clone());
        let expect: Vec<Expect> = items
            .iter()
            .map(|i| Expect {
                id: i.id,
                params: usize::from(i.length),
            })
            .collect();
        let write = self.torque_on.then(|| self.cycle_write());
        let mut packets: Vec<&Instruction> = write.iter().collect();
        packets.push(&bulk);
        // Answers are awaited until the tick's budget: a late one is better than a retry.
        let x = self.host.exchange_until(&packets, &expect, budget_end)?;
        let mut bytes = self.count_bytes(&x);
        for (item, reply) in items.iter().zip(x.replies) {
            let Some(slot) = slot::of_id(item.id) else {
                continue;
            };
            let mut result = reply.and_then(|s| self.accept(slot, &s));
            let mut attempts = 0;
            while let Err(fault) = result {
                self.count_fault(fault);
                // A device already given up on is read but not retried (its wait would eat
                // every tick's budget while the posture is held).
                if attempts >= self.config.retries
                    || self.health[slot].stopped
                    || Instant::now() >= budget_end
                {
                    break;
                }
                attempts += 1;
                let (reply, retry_bytes) = self.retry(item, budget_end)?;
                bytes += retry_bytes;
                result = reply.and_then(|s| self.accept(slot, &s));
                if result.is_ok() {
                    self.stats.retries_ok += 1;
                    let kind = if fault == ReplyFault::Timeout {
                        KIND_TIMEOUT
                    } else {
                        KIND_CHECKSUM
                    };
                    self.info(
                        kind,
                        format!("robot: {} from {}, retried", fault.name(), slot_name(slot)),
                    );
                }
            }
            match result {
                Ok(()) => self.health[slot].misses = 0,
                Err(fault) => self.missed(slot, fault),
            }
        }
        let us = start.elapsed().as_secs_f64() * 1e6;
        self.stats.ticks += 1;
        self.stats.tick_bytes = bytes;
        self.stats.tick_us = us;
        self.stats.max_tick_us = self.stats.max_tick_us.max(us);
        Ok(())
    }

    /// Adds an exchange's bytes to the statistics; returns the bytes it put on the wire.
    fn count_bytes(&mut self, x: &Exchange) -> u64 {
        self.stats.bytes_written += x.bytes_written as u64;
        self.stats.bytes_read += x.bytes_read as u64;
        self.stats.stray_bytes += x.stray_bytes as u64;
        (x.bytes_written + x.bytes_read) as u64
    }

    /// One retry of a bulk-read block: a READ of the same registers, awaited until `budget_end`.
    /// Its answer (a timeout if none) and the bytes it cost.
    fn retry(
        &mut self,
        item: &BulkReadItem,
        budget_end: Instant,
    ) -> Result<(Result<StatusPacket, ReplyFault>, u64), RobotError> {
        self.stats.retries += 1;
        let read = Instruction::Read {
            id: item.id,
            address: item.address,
            length: item.length,
        };
        let expect = [Expect {
            id: item.id,
            params: usize::from(item.length),
        }];
        let r = self.host.exchange(&[&read], &expect, Some(budget_end))?;
        let bytes = self.count_bytes(&r);
        let reply = r
            .replies
            .into_iter()
            .next()
            .unwrap_or(Err(ReplyFault::Timeout));
        Ok((reply, bytes))
    }

    /// Sets the goals from joint targets (servo convention, rad), clamped to the joint limits;
    /// a target that is not a number keeps the last goal.
    fn set_goals(&mut self, targets: &Joints<f64>) {
        for j in JointId::ALL {
            if !self.present[j] || !targets[j].is_finite() {
                continue;
            }
            let (lower, upper) = self.limits[j];
            self.frame.encoders[j] = angle_to_ticks(targets[j].clamp(lower, upper));
        }
    }
}

impl<P: BusPort> Backend for Robot<P> {
    fn prepare(&mut self, start: &Joints<f64>) -> Result<(), BackendError> {
        let from = self.frame.encoders.map(ticks_to_angle);
        let timing = (self.config.ramp_s, self.config.settle_s, self.dt_s);
        crate::backend::ramp(&from, start, timing, |q| self.step(q))
    }

    fn step(&mut self, targets: &Joints<f64>) -> Result<(), BackendError> {
        if self.torque_on {
            self.set_goals(targets);
        }
        Ok(self.exchange_tick()?)
    }

    fn sensors(&self) -> SensorFrame {
        self.frame
    }

    fn take_notices(&mut self) -> Vec<Notice> {
        std::mem::take(&mut self.notices)
    }

    fn encoders_measured(&self) -> bool {
        false
    }

    fn name(&self) -> &str {
        "robot"
    }
}

impl<P: BusPort> super::RealRobot for Robot<P> {
    fn torque_off(&mut self) -> Result<(), BackendError> {
        let off = self
            .register_write(mx28::TORQUE_ENABLE, &[0])
            .map_err(RobotError::from)?;
        self.host.send(&[&off]).map_err(RobotError::from)?;
        self.torque_on = false;
        Ok(())
    }

    fn bus_stats(&self) -> BusStats {
        self.stats
    }
}
