//! A software DARwIn-OP bus: a CM-730 (ID 200), 20 MX-28 (IDs 1..=20) and two FSR boards (111
//! right, 112 left) answering protocol 1.0 like the real ones (darwin-op.md §2.5–2.9), with
//! injectable [`Faults`]. [`Emulator`] is a pure state machine, instruction in, status bytes out;
//! [`pty`] serves it on a pseudo-terminal.
//!
//! Semantics:
//! - PING answers an empty status; READ the bytes (RANGE past the table); WRITE writes and
//!   answers (RANGE on a bad address, a read-only register or a value too large; the rules are
//!   in [`device`]); REG_WRITE / ACTION hold and apply a write; RESET restores the factory table.
//!   A malformed or unknown instruction gets INSTRUCTION, a bad checksum CHECKSUM.
//! - Anything sent to the broadcast ID, and every SYNC_WRITE, is never answered. BULK_READ
//!   answers device by device in the listed order, skipping devices that are absent, dead or
//!   unpowered.
//! - The status return level (register 16) is obeyed: 0 PING only, 1 also READ / BULK_READ.
//! - The CM-730's Dynamixel power (register 24) starts off: until the host writes 1, only the
//!   CM-730 answers. Servos and FSR boards hang on the powered Dynamixel ports; each power-on
//!   boots them (RAM back to defaults, torque off, goal = present position).
//! - Present position: with [`ServoModel::InstantGoal`] (no simulator behind) a servo with
//!   torque on is at its goal at once; with [`ServoModel::External`] only the host API moves it.
//!   Sensor registers (IMU, FSR) change only through the host API.
//! - Time is the emulator's own clock, in s: [`Emulator::advance`], and optionally
//!   [`EmulatorOptions::tick_period_s`] per SYNC_WRITE (one SYNC_WRITE per control tick).
//!   Random faults are drawn from a seeded xorshift, so a run is reproducible.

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
    stats: EmulatorStats,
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
            stats: EmulatorStats::default(),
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
                    Ok(())
                });
            }
            Instruction::Action { id } => {
                self.unicast_or_broadcast(*id, &mut replies, Device::action);
            }
            Instruction::Reset { id } => {
                self.unicast_or_broadcast(*id, &mut replies, |d| {
                    d.reset();
                    Ok(())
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
                for item in items {
                    if let Some(slot) = self.target(item.id) {
                        replies.extend(self.read_status(slot, item.address, item.length));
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

    /// The emulator's clock, s (tests).
    #[cfg(test)]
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
        mut apply: impl FnMut(&mut Device) -> Result<(), ErrorBits>,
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
            let error = apply(&mut self.devices[slot]).err().unwrap_or_default();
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
    /// an error bit in SHUTDOWN, and the instant-goal model.
    fn refresh(&mut self) {
        let power = self.devices[slot::CM730].u8_at(cm730::DXL_POWER) != 0;
        if power && !self.powered {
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
        for j in JointId::ALL {
            let errors = self
                .options
                .faults
                .error_bits(j.dynamixel_id(), self.time_s);
            let d = &mut self.devices[j.index()];
            if errors.intersects(ErrorBits::from_bits(d.u8_at(mx28::SHUTDOWN))) {
                d.set_u8(mx28::TORQUE_ENABLE, 0);
            }
            if self.options.servo_model == ServoModel::InstantGoal
                && d.u8_at(mx28::TORQUE_ENABLE) != 0
            {
                let goal = d.u16_at(mx28::GOAL_POSITION);
                d.set_u16(mx28::PRESENT_POSITION, goal);
            }
        }
    }
}
