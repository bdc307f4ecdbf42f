//! A software DARwIn-OP bus: a CM-730 (ID 200), 20 MX-28 (IDs 1..=20) and two FSR boards (111
//! right, 112 left) answering protocol 1.0 like the real ones (darwin-op.md §2.5–2.9), with
//! injectable [`Faults`]. [`Emulator`] is a pure state machine, instruction in, status bytes out;
//! [`pty`] serves it on a pseudo-terminal.
//!
//! Semantics:
//! - PING answers an empty status; READ the bytes (RANGE past the table); WRITE writes and
//!   answers (RANGE on a bad address, a read-only register or a value too large; ANGLE_LIMIT
//!   for a goal outside the angle limits, which is clamped to them; the rules are in
//!   [`device`]); REG_WRITE / ACTION hold and apply a write; RESET restores the factory table.
//!   A malformed or unknown instruction gets INSTRUCTION, a bad checksum CHECKSUM.
//! - Anything sent to the broadcast ID, and every SYNC_WRITE, is never answered. BULK_READ
//!   answers device by device in the listed order, each device waiting for the status packet of
//!   the one before it (e-manual, darwin-op.md §2.7): at the first device that does not answer
//!   (absent, dead, unpowered, status return level 0, or its answer dropped by the timeout
//!   fault) the chain stops, and the devices after it stay silent. A corrupted answer is still a
//!   packet on the wire: the next device answers after it.
//! - The status return level (register 16) is obeyed: 0 PING only, 1 also READ / BULK_READ.
//! - The CM-730's Dynamixel power (register 24) starts off: until the host writes 1, only the
//!   CM-730 answers. Servos and FSR boards hang on the powered Dynamixel ports; each power-on
//!   boots them (RAM back to defaults, torque off, goal = present position, Realtime Tick 0).
//! - Present position: with [`ServoModel::InstantGoal`] (no simulator behind) a servo with
//!   torque on is at its goal at once, and its Present Speed and Present Load read 0 (a servo
//!   without dynamics: it is never on its way, and nothing loads it); with
//!   [`ServoModel::External`] only the host API moves it ([`Emulator::set_plant_state`] gives
//!   position, speed and load from the simulated robot). Sensor registers (IMU, FSR) change only
//!   through the host API.
//! - MOVING (46) is 1 while a goal position command is in progress (e-manual): from the moment
//!   the goal changes (or the torque comes on) while the servo is more than [`ARRIVED_TICKS`]
//!   from it, until it is within [`ARRIVED_TICKS`] of it, or has stood still (Present Speed at
//!   most [`STILL_SPEED_UNITS`]) for [`SETTLE_S`] short of it (held by a load, a limit or an
//!   obstacle: it has done what it can). Torque off: 0. The e-manual gives no threshold for the
//!   MX-28 in protocol 1.0: these are the emulator's decision.
//! - Realtime Tick (50) counts the milliseconds of the emulator's clock since the servo powered
//!   up, wrapping from 32 767 to 0 (e-manual).
//! - Time is the emulator's own clock, in s: [`Emulator::advance`] / [`Emulator::advance_to`]
//!   (the pty server sets it from the wall clock in real time), and optionally
//!   [`EmulatorOptions::tick_period_s`] per SYNC_WRITE (lockstep: one SYNC_WRITE per control
//!   tick). Faults and Realtime Tick go by it. Random faults are drawn from a seeded xorshift,
//!   so a run is reproducible.
//! - A simulated robot behind the bus is driven by [`Emulator::drive_ticks`]: the goal of a
//!   servo with torque on; a servo with torque off (or unpowered) holds the position it had when
//!   its torque went off or it booted. The simulator has no limp servo, so the simulated robot
//!   stands as it was placed until a host takes over instead of collapsing before anyone
//!   connects (a documented limitation: torque off does not make it go limp).

pub mod device;
pub mod faults;
pub mod pty;

#[cfg(test)]
mod tests;

pub use device::Model;
pub use faults::{DeadFault, ErrorFault, FaultSpecError, Faults};
pub use pty::{
    EmulatorThread, NamedPty, Plant, ServeEnd, ServeError, ServeOptions, open_named_pty, serve_with,
};

/// A servo within this many ticks of its goal has arrived (0.18°; MOVING, module doc).
pub const ARRIVED_TICKS: u16 = 2;
/// A Present Speed magnitude at or below this (units of 0.114 rpm: 2.3 rpm, 0.24 rad/s) is
/// standing still for MOVING (module doc): the value of the Moving Threshold that ROBOTIS's
/// protocol-2.0 servos ship with (10 × 0.229 rpm).
pub const STILL_SPEED_UNITS: u16 = 20;
/// How long a servo short of its goal must stand still before MOVING reads 0, s: longer than
/// the two control periods (10 ms) a goal takes to show in the registers of a simulated robot.
pub const SETTLE_S: f64 = 0.05;

use self::device::Device;

/// Whether an instruction (by its code) starts a control tick: the host sends one SYNC_WRITE of
/// the goals per tick (`bus::cycle`). The emulator's clock and the pty server's plant both go by
/// it.
#[must_use]
pub fn starts_tick(code: u8) -> bool {
    code == super::protocol::instruction::SYNC_WRITE
}
use super::decoder::DecodeError;
use super::protocol::{BROADCAST_ID, ErrorBits, Frame, Instruction, StatusPacket};
use super::table::{Cm730Block, FsrBlock, cm730, fsr, mx28, slot};
use crate::Side;
use crate::model::{JointId, Joints};
use crate::rng::XorShift64;
use crate::sensors::SensorFrame;

/// What a simulated robot behind the bus reports at the end of a control period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantState {
    /// Encoders, FSRs and IMU in raw units.
    pub sensors: SensorFrame,
    /// Every joint's velocity, rad/s (positive = towards increasing ticks = CCW).
    pub joint_velocity: Joints<f64>,
    /// The torque each servo applied along its joint axis, averaged over the period, N·m
    /// (positive = CCW).
    pub servo_torque: Joints<f64>,
}

/// How a simulated robot behind the bus has kept up with the wall clock (real time only:
/// [`pty`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlantStats {
    /// Control periods run.
    pub periods: u64,
    /// Periods that started more than one period after their time on the wall clock.
    pub late: u64,
    /// Periods never run because the plant fell too far behind: the simulated world ran that
    /// much slower than the wall clock.
    pub dropped: u64,
    /// Largest delay of a period's start behind its time on the wall clock, s.
    pub max_lag_s: f64,
}

/// Per servo, what MOVING goes by (module doc).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Motion {
    /// The goal last seen, ticks.
    goal: u16,
    /// Torque was on when last seen.
    torque: bool,
    /// Last time the servo was given a new command or was seen moving, s.
    active_s: f64,
    /// Where a servo with torque off holds, ticks ([`Emulator::drive_ticks`]).
    held: u16,
}

/// How present positions move.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ServoModel {
    /// Simplified model for running without a simulator: a servo with torque on is at its goal
    /// position at once (no speed limit, no load, no dynamics).
    #[default]
    InstantGoal,
    /// A simulator sits behind the emulator: present positions change only through
    /// [`Emulator::set_present_positions`] / [`Emulator::set_sensors`].
    External,
}

/// How to build an [`Emulator`].
#[derive(Debug, Clone, PartialEq)]
pub struct EmulatorOptions {
    pub faults: Faults,
    /// Seed of the random faults.
    pub seed: u64,
    pub servo_model: ServoModel,
    /// If set, every SYNC_WRITE received advances the clock by this much, s (the host's control
    /// period: one SYNC_WRITE per tick).
    pub tick_period_s: Option<f64>,
}

impl Default for EmulatorOptions {
    /// No fault, seed 1, [`ServoModel::InstantGoal`], clock advanced by hand only.
    fn default() -> EmulatorOptions {
        EmulatorOptions {
            faults: Faults::none(),
            seed: 1,
            servo_model: ServoModel::InstantGoal,
            tick_period_s: None,
        }
    }
}

/// One status packet as it goes on the wire.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Reply {
    /// The answering device.
    pub id: u8,
    /// The packet (its checksum possibly corrupted by a fault).
    pub bytes: Vec<u8>,
    /// The device's return delay before sending, µs.
    pub return_delay_us: u32,
}

/// What the emulator has seen and done.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct EmulatorStats {
    /// Valid instructions handled.
    pub instructions: u64,
    pub sync_writes: u64,
    pub bulk_reads: u64,
    /// Packets with a bad checksum, or not a valid instruction.
    pub bad_packets: u64,
    /// Status packets sent.
    pub replies: u64,
    /// Status packets dropped by the timeout fault.
    pub dropped: u64,
    /// Status packets sent with a corrupted checksum (counted in `replies` too).
    pub corrupted: u64,
}

/// What one servo holds, as the host set it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ServoState {
    pub torque_enabled: bool,
    pub d_gain: u8,
    pub i_gain: u8,
    pub p_gain: u8,
    /// Goal position, ticks.
    pub goal_ticks: u16,
    /// Present position, ticks.
    pub present_ticks: u16,
    /// Moving speed, 0.114 rpm per unit, 0 = no limit.
    pub moving_speed: u16,
}

/// The emulated bus (module doc).
#[derive(Debug, Clone)]
pub struct Emulator {
    devices: Vec<Device>,
    options: EmulatorOptions,
    rng: XorShift64,
    time_s: f64,
    powered: bool,
    /// When the Dynamixel ports were last powered on, s (Realtime Tick counts from it).
    booted_at_s: f64,
    motion: Joints<Motion>,
    stats: EmulatorStats,
    plant: PlantStats,
}

impl Emulator {
    /// A bus with every device at its factory table, Dynamixel power off, the IMU at rest
    /// upright, no FSR load, every servo at 2048 ticks, time 0.
    #[must_use]
    pub fn new(options: EmulatorOptions) -> Emulator {
        // Devices in slot order (`table::slot`).
        let devices = (0..slot::COUNT)
            .map(|s| {
                let model = match s {
                    slot::CM730 => Model::Cm730,
                    slot::FSR_LEFT | slot::FSR_RIGHT => Model::Fsr,
                    _ => Model::Mx28,
                };
                Device::new(model, slot::id(s))
            })
            .collect();
        let mut e = Emulator {
            devices,
            rng: XorShift64::new(options.seed),
            options,
            time_s: 0.0,
            powered: false,
            booted_at_s: 0.0,
            motion: Joints::splat(Motion {
                goal: 2048,
                held: 2048,
                ..Motion::default()
            }),
            stats: EmulatorStats::default(),
            plant: PlantStats::default(),
        };
        e.refresh();
        e
    }

    /// Answers one instruction (module doc for the semantics). Nothing once unplugged.
    pub fn handle(&mut self, instruction: &Instruction) -> Vec<Reply> {
        if self.is_unplugged() {
            return Vec::new();
        }
        self.stats.instructions += 1;
        let mut replies = Vec::new();
        match instruction {
            Instruction::Ping { id } => {
                if let Some(slot) = self.target(*id) {
                    replies.extend(self.status(slot, ErrorBits::empty(), Vec::new()));
                }
            }
            Instruction::Read {
                id,
                address,
                length,
            } => {
                if let Some(slot) = self.target(*id) {
                    replies.extend(self.read_status(slot, *address, *length));
                }
            }
            Instruction::Write { id, address, data } => {
                self.unicast_or_broadcast(*id, &mut replies, |d| d.write(*address, data));
            }
            Instruction::RegWrite { id, address, data } => {
                self.unicast_or_broadcast(*id, &mut replies, |d| {
                    d.register_write(*address, data);
                    Ok(ErrorBits::empty())
                });
            }
            Instruction::Action { id } => {
                self.unicast_or_broadcast(*id, &mut replies, Device::action);
            }
            Instruction::Reset { id } => {
                self.unicast_or_broadcast(*id, &mut replies, |d| {
                    d.reset();
                    Ok(ErrorBits::empty())
                });
            }
            Instruction::SyncWrite(sync) => {
                self.stats.sync_writes += 1;
                for (id, data) in sync.entries() {
                    if let Some(slot) = self.target(id) {
                        // A SYNC_WRITE is never answered: a refused entry is lost, as on the bus.
                        let _ = self.devices[slot].write(sync.address(), data);
                    }
                }
            }
            Instruction::BulkRead(items) => {
                self.stats.bulk_reads += 1;
                // Each device waits for the status of the one before it: the first silent one
                // ends the chain (module doc).
                for item in items {
                    let Some(slot) = self.target(item.id) else {
                        break;
                    };
                    match self.read_status(slot, item.address, item.length) {
                        Some(reply) => replies.push(reply),
                        None => break,
                    }
                }
            }
        }
        self.refresh();
        if let (true, Some(period)) = (starts_tick(instruction.code()), self.options.tick_period_s)
        {
            self.advance(period);
        }
        replies
    }

    /// Answers a decoded frame: a valid instruction as [`Emulator::handle`], anything else with
    /// the INSTRUCTION error bit (if addressed to one answering device).
    pub fn handle_frame(&mut self, frame: &Frame) -> Vec<Reply> {
        match Instruction::try_from(frame) {
            Ok(instruction) => self.handle(&instruction),
            Err(_) => self.error_reply(frame.id, ErrorBits::INSTRUCTION),
        }
    }

    /// Answers a packet the decoder rejected: CHECKSUM error for a bad checksum (if addressed to
    /// one answering device), nothing for a bad length.
    pub fn handle_decode_error(&mut self, error: &DecodeError) -> Vec<Reply> {
        match error {
            DecodeError::Checksum { id, .. } => self.error_reply(*id, ErrorBits::CHECKSUM),
            DecodeError::Length { .. } => {
                if !self.is_unplugged() {
                    self.stats.bad_packets += 1;
                }
                Vec::new()
            }
        }
    }

    /// [`Emulator::handle_frame`] or [`Emulator::handle_decode_error`], as the decoder gave it.
    pub fn handle_decoded(&mut self, decoded: &Result<Frame, DecodeError>) -> Vec<Reply> {
        match decoded {
            Ok(frame) => self.handle_frame(frame),
            Err(e) => self.handle_decode_error(e),
        }
    }

    /// Moves the emulator's clock forward by `dt_s` (ignored unless finite and positive) and
    /// applies the faults due by then.
    pub fn advance(&mut self, dt_s: f64) {
        if dt_s.is_finite() && dt_s > 0.0 {
            self.time_s += dt_s;
        }
        self.refresh();
    }

    /// Moves the emulator's clock forward to `t_s` (never back: an earlier or non-finite time
    /// leaves it) and applies the faults due by then.
    pub fn advance_to(&mut self, t_s: f64) {
        if t_s.is_finite() && t_s > self.time_s {
            self.time_s = t_s;
        }
        self.refresh();
    }

    /// The emulator's clock, s.
    #[must_use]
    pub fn time_s(&self) -> f64 {
        self.time_s
    }

    /// The cable has been pulled ([`Faults::unplug_at_s`]): nothing answers any more.
    #[must_use]
    pub fn is_unplugged(&self) -> bool {
        self.options.faults.is_unplugged(self.time_s)
    }

    /// The CM-730 powers the Dynamixel ports.
    #[must_use]
    pub fn dxl_power(&self) -> bool {
        self.powered
    }

    /// The counts so far.
    #[must_use]
    pub fn stats(&self) -> EmulatorStats {
        self.stats
    }

    /// How the plant behind the bus has kept up with the wall clock (real time only).
    #[must_use]
    pub fn plant_stats(&self) -> PlantStats {
        self.plant
    }

    /// Counts one control period of the plant that started `lag_s` after its time on the wall
    /// clock, with `dropped` periods skipped before it.
    pub fn record_plant_period(&mut self, lag_s: f64, period_s: f64, dropped: u64) {
        self.plant.periods += 1;
        self.plant.dropped += dropped;
        if lag_s > period_s {
            self.plant.late += 1;
        }
        if lag_s.is_finite() {
            self.plant.max_lag_s = self.plant.max_lag_s.max(lag_s);
        }
    }

    /// SYNC_WRITEs received, answered or not.
    #[must_use]
    pub fn sync_writes_received(&self) -> u64 {
        self.stats.sync_writes
    }
    /// Replaces the faults (times stay on the emulator's clock).
    pub fn set_faults(&mut self, faults: Faults) {
        self.options.faults = faults;
        self.refresh();
    }

    /// What `joint`'s servo holds.
    #[must_use]
    pub fn servo(&self, joint: JointId) -> ServoState {
        let d = &self.devices[joint.index()];
        ServoState {
            torque_enabled: d.u8_at(mx28::TORQUE_ENABLE) != 0,
            d_gain: d.u8_at(mx28::D_GAIN),
            i_gain: d.u8_at(mx28::I_GAIN),
            p_gain: d.u8_at(mx28::P_GAIN),
            goal_ticks: d.u16_at(mx28::GOAL_POSITION),
            present_ticks: d.u16_at(mx28::PRESENT_POSITION),
            moving_speed: d.u16_at(mx28::MOVING_SPEED),
        }
    }

    /// Every servo's goal position, ticks.
    #[must_use]
    pub fn goal_ticks(&self) -> Joints<u16> {
        Joints::from_fn(|j| self.servo(j).goal_ticks)
    }

    /// Every servo's present position, ticks.
    #[must_use]
    pub fn present_ticks(&self) -> Joints<u16> {
        Joints::from_fn(|j| self.servo(j).present_ticks)
    }

    /// What drives each servo of a simulated robot behind the bus, ticks: its goal with torque
    /// on, else the position it holds (module doc).
    #[must_use]
    pub fn drive_ticks(&self) -> Joints<u16> {
        Joints::from_fn(|j| {
            let s = self.servo(j);
            if s.torque_enabled && self.powered {
                s.goal_ticks
            } else {
                self.motion[j].held
            }
        })
    }

    /// Every servo's MOVING flag (tests).
    #[cfg(test)]
    #[must_use]
    pub fn moving(&self) -> Joints<bool> {
        Joints::from_fn(|j| self.devices[j.index()].u8_at(mx28::MOVING) != 0)
    }

    /// Sets what a simulated robot reports ([`PlantState`]): the sensors as
    /// [`Emulator::set_sensors`], and every servo's Present Speed and Present Load
    /// ([`mx28::speed_register`], [`mx28::load_register`]), then MOVING from them.
    pub fn set_plant_state(&mut self, state: &PlantState) {
        self.set_sensors(&state.sensors);
        for j in JointId::ALL {
            let d = &mut self.devices[j.index()];
            d.set_u16(
                mx28::PRESENT_SPEED,
                mx28::speed_register(state.joint_velocity[j]),
            );
            d.set_u16(
                mx28::PRESENT_LOAD,
                mx28::load_register(state.servo_torque[j]),
            );
        }
        self.refresh();
    }
    /// Sets every servo's present position, ticks (clamped to 4095).
    pub fn set_present_positions(&mut self, ticks: &Joints<u16>) {
        for (j, &t) in ticks.iter() {
            self.devices[j.index()].set_u16(mx28::PRESENT_POSITION, t.min(mx28::MAX_TICKS));
        }
    }

    /// Sets the readings of `side`'s FSR board, our order `[front-outer, front-inner,
    /// rear-inner, rear-outer]`, mN; FSR_X / FSR_Y follow ([`FsrBlock::from_foot`]).
    pub fn set_fsr(&mut self, side: Side, foot: [u16; 4]) {
        let block = FsrBlock::from_foot(side, foot);
        self.devices[slot::fsr(side)].set_bytes(fsr::BULK_ADDRESS, &block.to_bytes());
    }

    /// Sets the CM-730's gyro and accelerometer `[x, y, z]`, 10-bit counts (clamped to 1023).
    pub fn set_imu(&mut self, gyro: [u16; 3], accel: [u16; 3]) {
        let clamp = |c: [u16; 3]| c.map(|v| v.min(1023));
        for (address, value) in Cm730Block::imu_registers(clamp(gyro), clamp(accel)) {
            self.devices[slot::CM730].set_u16(address, value);
        }
    }

    /// Sets the CM-730's button bits (bit 0 MODE, bit 1 START) (tests).
    #[cfg(test)]
    pub fn set_buttons(&mut self, buttons: u8) {
        self.devices[slot::CM730].set_u8(cm730::BUTTON, buttons);
    }

    /// Sets every sensor from a frame: present positions, both FSR boards, the IMU.
    pub fn set_sensors(&mut self, frame: &SensorFrame) {
        self.set_present_positions(&frame.encoders);
        for side in Side::BOTH {
            self.set_fsr(side, frame.fsr[side.index()]);
        }
        self.set_imu(frame.gyro, frame.accel);
    }

    /// What the devices report now, as a frame (read back through the same table conversions
    /// a driver uses).
    #[must_use]
    pub fn sensors(&self) -> SensorFrame {
        let cm = &self.devices[slot::CM730];
        let block = Cm730Block::from_bytes(
            cm.read(cm730::BULK_ADDRESS, cm730::BULK_LENGTH)
                .unwrap_or(&[]),
        )
        .ok();
        let fsr = Side::BOTH.map(|side| {
            self.devices[slot::fsr(side)]
                .read(fsr::BULK_ADDRESS, fsr::BULK_LENGTH)
                .ok()
                .and_then(|b| FsrBlock::from_bytes(b).ok())
                .map_or([0; 4], |b| b.to_foot(side))
        });
        SensorFrame {
            encoders: self.present_ticks(),
            fsr,
            gyro: block.map_or([512; 3], |b| b.gyro),
            accel: block.map_or([512; 3], |b| b.accel),
        }
    }

    /// The slot of `id` if it is one device (not broadcast) that answers now.
    fn target(&self, id: u8) -> Option<usize> {
        slot::of_id(id).filter(|&s| self.answers(s))
    }

    fn answers(&self, slot: usize) -> bool {
        !self.is_unplugged()
            && !self.options.faults.is_dead(slot::id(slot), self.time_s)
            && (slot == slot::CM730 || self.powered)
    }

    /// WRITE-like instructions: to one device (answered at status return level 2) or to all
    /// answering ones (never answered).
    fn unicast_or_broadcast(
        &mut self,
        id: u8,
        replies: &mut Vec<Reply>,
        mut apply: impl FnMut(&mut Device) -> Result<ErrorBits, ErrorBits>,
    ) {
        if id == BROADCAST_ID {
            for slot in 0..slot::COUNT {
                if self.answers(slot) {
                    // Broadcast: nobody answers, errors included.
                    let _ = apply(&mut self.devices[slot]);
                }
            }
        } else if let Some(slot) = self.target(id) {
            // The level in force when the instruction arrived decides (a write of the level
            // itself is answered under the old one).
            let level = self.devices[slot].status_return_level();
            let error = apply(&mut self.devices[slot]).unwrap_or_else(|refused| refused);
            if level >= 2 {
                replies.extend(self.status(slot, error, Vec::new()));
            }
        }
    }

    /// A READ's status (status return level ≥ 1): the bytes, or RANGE without data.
    fn read_status(&mut self, slot: usize, address: u8, length: u8) -> Option<Reply> {
        if self.devices[slot].status_return_level() < 1 {
            return None;
        }
        let (error, params) = match self.devices[slot].read(address, length) {
            Ok(bytes) => (ErrorBits::empty(), bytes.to_vec()),
            Err(e) => (e, Vec::new()),
        };
        self.status(slot, error, params)
    }

    /// The answer to a packet that was not understood.
    fn error_reply(&mut self, id: u8, error: ErrorBits) -> Vec<Reply> {
        if self.is_unplugged() {
            return Vec::new();
        }
        self.stats.bad_packets += 1;
        match self.target(id) {
            Some(slot) if self.devices[slot].status_return_level() >= 2 => {
                self.status(slot, error, Vec::new()).into_iter().collect()
            }
            _ => Vec::new(),
        }
    }

    /// A status packet from `slot`, with its fault error bits, through the random faults.
    fn status(&mut self, slot: usize, error: ErrorBits, params: Vec<u8>) -> Option<Reply> {
        let id = slot::id(slot);
        let packet = StatusPacket {
            id,
            error: error | self.options.faults.error_bits(id, self.time_s),
            params,
        };
        // Reads are bounded by the tables (≤ 81 bytes), far below the packet limit.
        let mut bytes = packet.encode().ok()?;
        if self.rng.chance(self.options.faults.timeout_probability) {
            self.stats.dropped += 1;
            return None;
        }
        if self.rng.chance(self.options.faults.checksum_probability) {
            if let Some(chk) = bytes.last_mut() {
                *chk = !*chk;
            }
            self.stats.corrupted += 1;
        }
        self.stats.replies += 1;
        Some(Reply {
            id,
            bytes,
            return_delay_us: self.devices[slot].return_delay_us(),
        })
    }

    /// Applies the state that follows from the clock, the faults and the registers: Dynamixel
    /// power (booting the servos and FSR boards when it comes on), servo shutdown on
    /// an error bit in SHUTDOWN, the instant-goal model, Realtime Tick and MOVING.
    fn refresh(&mut self) {
        let power = self.devices[slot::CM730].u8_at(cm730::DXL_POWER) != 0;
        let booting = power && !self.powered;
        let unpowering = !power && self.powered;
        if booting {
            self.booted_at_s = self.time_s;
            for slot in 0..slot::CM730 {
                let d = &mut self.devices[slot];
                d.power_cycle();
                if d.model() == Model::Mx28 {
                    let present = d.u16_at(mx28::PRESENT_POSITION);
                    d.set_u16(mx28::GOAL_POSITION, present);
                }
            }
        }
        self.powered = power;
        let since_boot_ms = ((self.time_s - self.booted_at_s) * 1e3).max(0.0).floor();
        // Below 32 768 after the modulo, so the cast is exact.
        let tick = (since_boot_ms % (f64::from(mx28::REALTIME_TICK_MAX) + 1.0)) as u16;
        for j in JointId::ALL {
            let errors = self
                .options
                .faults
                .error_bits(j.dynamixel_id(), self.time_s);
            let d = &mut self.devices[j.index()];
            if errors.intersects(ErrorBits::from_bits(d.u8_at(mx28::SHUTDOWN))) {
                d.set_u8(mx28::TORQUE_ENABLE, 0);
            }
            let torque = d.u8_at(mx28::TORQUE_ENABLE) != 0;
            if self.options.servo_model == ServoModel::InstantGoal && torque {
                let goal = d.u16_at(mx28::GOAL_POSITION);
                d.set_u16(mx28::PRESENT_POSITION, goal);
            }
            d.set_u16(mx28::REALTIME_TICK, tick);
            let goal = d.u16_at(mx28::GOAL_POSITION);
            let present = d.u16_at(mx28::PRESENT_POSITION);
            let speed = d.u16_at(mx28::PRESENT_SPEED) & mx28::MAX_MAGNITUDE;
            let m = &mut self.motion[j];
            // Torque off, power off or a boot: the servo holds where it is.
            if booting || unpowering || (m.torque && !torque) {
                m.held = present;
            }
            if goal != m.goal || (torque && !m.torque) || speed > STILL_SPEED_UNITS {
                m.active_s = self.time_s;
            }
            m.goal = goal;
            m.torque = torque;
            let moving = torque
                && goal.abs_diff(present) > ARRIVED_TICKS
                && self.time_s - m.active_s < SETTLE_S;
            d.set_u8(mx28::MOVING, u8::from(moving));
        }
    }
}
