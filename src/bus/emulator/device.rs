//! One emulated device: its control-table memory, which registers exist, which are writable and
//! their ranges, and READ/WRITE on it with the protocol's RANGE error.
//!
//! Rules (a documented simplification of the firmware):
//! - READ and WRITE must stay inside the table, a READ must ask for at least one byte;
//! - a WRITE touching a read-only register, or giving a register a value above its maximum, is
//!   refused whole with RANGE; bytes of reserved addresses are accepted and ignored (the
//!   framework's cycle SYNC_WRITE writes reserved address 29);
//! - ID and baud rate are read-only here: the emulated wiring is fixed;
//! - EEPROM writes are accepted with torque on (no lock);
//! - an MX-28 goal position outside [CW Angle Limit, CCW Angle Limit] (joint mode: the limits
//!   are not both 0, wheel mode, nor both 4095, multi-turn mode) is stored clamped to the nearest
//!   limit, so the servo goes there and no further, and the write answers with the ANGLE_LIMIT
//!   bit (e-manual, Goal Position: "the Status Packet transmits Angle Limit Error Bit"). If
//!   SHUTDOWN holds that bit the torque goes off ("the motor's output will be 0 %"). The e-manual
//!   does not say what becomes of the goal: clamping it is this emulator's decision. Limits
//!   given in the other order (CW > CCW) are taken as the interval between them.

use super::super::protocol::ErrorBits;
use super::super::table::{cm730, fsr, mx28};

/// The kind of device, which fixes its control table.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Model {
    Cm730,
    Mx28,
    Fsr,
}

/// One register: `size` bytes from `address`.
#[derive(Debug, Clone, Copy)]
struct Register {
    address: u8,
    size: u8,
    writable: bool,
    default: u16,
    max: u16,
}

const fn rw(address: u8, size: u8, default: u16, max: u16) -> Register {
    Register {
        address,
        size,
        writable: true,
        default,
        max,
    }
}

const fn ro(address: u8, size: u8, default: u16) -> Register {
    Register {
        address,
        size,
        writable: false,
        default,
        max: u16::MAX,
    }
}

/// Firmware version the emulated MX-28s report (the emulator's choice; ≥ 40 has REALTIME_TICK).
pub const MX28_FIRMWARE: u16 = 40;
/// Supply voltage every device reports, 0.1 V per unit (12.0 V).
pub const SUPPLY_DECIVOLTS: u16 = 120;
/// Temperature the MX-28s report, °C (the emulator's choice).
pub const SERVO_TEMPERATURE_C: u16 = 40;
/// Accelerometer z of a robot standing still: +1 g = 512 + 512/4 counts (sensors.rs).
pub const ACCEL_Z_UPRIGHT: u16 = 640;

/// MX-28, darwin-op.md §2.8; defaults are the e-manual's, the ID and 1 Mbps the DARwIn-OP's.
const MX28: &[Register] = &[
    ro(mx28::MODEL_NUMBER, 2, mx28::MODEL),
    ro(mx28::FIRMWARE_VERSION, 1, MX28_FIRMWARE),
    ro(mx28::ID, 1, 0),
    ro(mx28::BAUD_RATE, 1, 1),
    rw(mx28::RETURN_DELAY_TIME, 1, 0, 254),
    rw(mx28::CW_ANGLE_LIMIT, 2, 0, 4095),
    rw(mx28::CCW_ANGLE_LIMIT, 2, 4095, 4095),
    rw(mx28::TEMPERATURE_LIMIT, 1, 80, 99),
    rw(mx28::MIN_VOLTAGE_LIMIT, 1, 60, 250),
    rw(mx28::MAX_VOLTAGE_LIMIT, 1, 160, 250),
    rw(mx28::MAX_TORQUE, 2, 1023, 1023),
    rw(mx28::STATUS_RETURN_LEVEL, 1, 2, 2),
    rw(mx28::ALARM_LED, 1, 36, 127),
    rw(mx28::SHUTDOWN, 1, 36, 127),
    rw(mx28::MULTI_TURN_OFFSET, 2, 0, u16::MAX),
    rw(mx28::RESOLUTION_DIVIDER, 1, 1, 4),
    rw(mx28::TORQUE_ENABLE, 1, 0, 1),
    rw(mx28::LED, 1, 0, 1),
    rw(mx28::D_GAIN, 1, 0, 254),
    rw(mx28::I_GAIN, 1, 0, 254),
    rw(mx28::P_GAIN, 1, 32, 254),
    rw(mx28::GOAL_POSITION, 2, 2048, 4095),
    rw(mx28::MOVING_SPEED, 2, 0, 1023),
    rw(mx28::TORQUE_LIMIT, 2, 1023, 1023),
    ro(mx28::PRESENT_POSITION, 2, 2048),
    ro(mx28::PRESENT_SPEED, 2, 0),
    ro(mx28::PRESENT_LOAD, 2, 0),
    ro(mx28::PRESENT_VOLTAGE, 1, SUPPLY_DECIVOLTS),
    ro(mx28::PRESENT_TEMPERATURE, 1, SERVO_TEMPERATURE_C),
    ro(mx28::REGISTERED, 1, 0),
    ro(mx28::MOVING, 1, 0),
    rw(mx28::LOCK, 1, 0, 1),
    rw(mx28::PUNCH, 2, 0, 1023),
    ro(mx28::REALTIME_TICK, 2, 0),
    rw(mx28::GOAL_ACCELERATION, 1, 0, 254),
];

/// CM-730, darwin-op.md §2.6: the IMU at rest upright, Dynamixel power off until the host
/// switches it on.
const CM730: &[Register] = &[
    ro(cm730::MODEL_NUMBER, 2, cm730::MODEL),
    ro(cm730::FIRMWARE_VERSION, 1, 0),
    ro(cm730::ID, 1, 0),
    ro(cm730::BAUD_RATE, 1, 1),
    rw(cm730::RETURN_DELAY_TIME, 1, 0, 254),
    rw(cm730::STATUS_RETURN_LEVEL, 1, 2, 2),
    rw(cm730::DXL_POWER, 1, 0, 1),
    rw(cm730::LED_PANEL, 1, 0, 7),
    rw(cm730::LED_HEAD, 2, 0, 0x7FFF),
    rw(cm730::LED_EYE, 2, 0, 0x7FFF),
    ro(cm730::BUTTON, 1, 0),
    ro(cm730::GYRO_Z, 2, 512),
    ro(cm730::GYRO_Y, 2, 512),
    ro(cm730::GYRO_X, 2, 512),
    ro(cm730::ACCEL_X, 2, 512),
    ro(cm730::ACCEL_Y, 2, 512),
    ro(cm730::ACCEL_Z, 2, ACCEL_Z_UPRIGHT),
    ro(cm730::VOLTAGE, 1, SUPPLY_DECIVOLTS),
    ro(cm730::MIC1, 2, 0),
    ro(cm730::ADC2, 2, 0),
    ro(cm730::ADC2 + 2, 2, 0),
    ro(cm730::ADC2 + 4, 2, 0),
    ro(cm730::ADC2 + 6, 2, 0),
    ro(cm730::ADC2 + 8, 2, 0),
    ro(cm730::ADC2 + 10, 2, 0),
    ro(cm730::ADC2 + 12, 2, 0),
    ro(cm730::MIC2, 2, 0),
    ro(cm730::ADC10, 2, 0),
    ro(cm730::ADC10 + 2, 2, 0),
    ro(cm730::ADC10 + 4, 2, 0),
    ro(cm730::ADC10 + 6, 2, 0),
    ro(cm730::ADC10 + 8, 2, 0),
    ro(cm730::ADC10 + 10, 2, 0),
];

/// FSR board, darwin-op.md §2.9: no load until told otherwise.
const FSR: &[Register] = &[
    ro(fsr::MODEL_NUMBER, 2, fsr::MODEL),
    ro(fsr::VERSION, 1, 0),
    ro(fsr::ID, 1, 0),
    ro(fsr::BAUD_RATE, 1, 1),
    rw(fsr::RETURN_DELAY_TIME, 1, 0, 254),
    rw(fsr::STATUS_RETURN_LEVEL, 1, 2, 2),
    rw(fsr::OPERATING_MODE, 1, 0, 255),
    rw(fsr::LED, 1, 0, 255),
    ro(fsr::FSR1, 2, 0),
    ro(fsr::FSR2, 2, 0),
    ro(fsr::FSR3, 2, 0),
    ro(fsr::FSR4, 2, 0),
    ro(fsr::FSR_X, 1, fsr::NO_LOAD as u16),
    ro(fsr::FSR_Y, 1, fsr::NO_LOAD as u16),
    ro(fsr::PRESENT_VOLTAGE, 1, SUPPLY_DECIVOLTS),
    ro(fsr::REGISTERED, 1, 0),
    rw(fsr::LOCK, 1, 0, 1),
];

impl Model {
    fn registers(self) -> &'static [Register] {
        match self {
            Model::Cm730 => CM730,
            Model::Mx28 => MX28,
            Model::Fsr => FSR,
        }
    }

    /// Bytes in the control table.
    #[must_use]
    pub fn table_bytes(self) -> usize {
        match self {
            Model::Cm730 => cm730::TABLE_BYTES,
            Model::Mx28 => mx28::TABLE_BYTES,
            Model::Fsr => fsr::TABLE_BYTES,
        }
    }

    /// Address of the ID register (3 on every model).
    const ID_ADDRESS: u8 = 3;
    /// Address of the return delay register (5 on every model).
    const RETURN_DELAY_ADDRESS: u8 = 5;
    /// Address of the status return level register (16 on every model).
    const STATUS_RETURN_LEVEL_ADDRESS: u8 = 16;
    /// Address of the REGISTERED flag (44 on the MX-28 and the FSR board).
    const REGISTERED_ADDRESS: u8 = 44;
}

/// A device's memory and its held REG_WRITE.
#[derive(Debug, Clone)]
pub struct Device {
    model: Model,
    memory: Vec<u8>,
    registered: Option<(u8, Vec<u8>)>,
}

impl Device {
    /// A device of `model` at `id` with the factory table.
    #[must_use]
    pub fn new(model: Model, id: u8) -> Device {
        let mut d = Device {
            model,
            memory: vec![0; model.table_bytes()],
            registered: None,
        };
        for r in model.registers() {
            d.store(r.address, r.size, r.default);
        }
        d.memory[usize::from(Model::ID_ADDRESS)] = id;
        d
    }

    /// The device's model.
    #[must_use]
    pub fn model(&self) -> Model {
        self.model
    }

    /// The whole control table.
    #[must_use]
    pub fn memory(&self) -> &[u8] {
        &self.memory
    }

    /// `length` bytes from `address`.
    ///
    /// # Errors
    /// [`ErrorBits::RANGE`] for an empty read or one past the table.
    pub fn read(&self, address: u8, length: u8) -> Result<&[u8], ErrorBits> {
        let start = usize::from(address);
        let end = start + usize::from(length);
        if length == 0 {
            return Err(ErrorBits::RANGE);
        }
        self.memory.get(start..end).ok_or(ErrorBits::RANGE)
    }

    /// Writes `data` from `address` under the rules of the module doc; the status bits the
    /// write answers with (ANGLE_LIMIT for a clamped goal, else none).
    ///
    /// # Errors
    /// [`ErrorBits::RANGE`]; nothing is written then.
    pub fn write(&mut self, address: u8, data: &[u8]) -> Result<ErrorBits, ErrorBits> {
        let start = usize::from(address);
        let end = start + data.len();
        if data.is_empty() || end > self.memory.len() {
            return Err(ErrorBits::RANGE);
        }
        let mut next = self.memory.clone();
        next[start..end].copy_from_slice(data);
        let touched = self.model.registers().iter().filter(|r| {
            let (a, b) = (usize::from(r.address), usize::from(r.address + r.size));
            a < end && start < b
        });
        for r in touched.clone() {
            if !r.writable {
                return Err(ErrorBits::RANGE);
            }
            if load(&next, r.address, r.size) > r.max {
                return Err(ErrorBits::RANGE);
            }
        }
        for r in touched {
            let a = usize::from(r.address);
            let b = a + usize::from(r.size);
            self.memory[a..b].copy_from_slice(&next[a..b]);
        }
        let goal = usize::from(mx28::GOAL_POSITION);
        if self.model == Model::Mx28 && start < goal + 2 && goal < end {
            return Ok(self.enforce_angle_limits());
        }
        Ok(ErrorBits::empty())
    }

    /// Clamps an MX-28's goal into its angle limits in joint mode (module doc); ANGLE_LIMIT if
    /// it had to.
    fn enforce_angle_limits(&mut self) -> ErrorBits {
        let (cw, ccw) = (
            self.u16_at(mx28::CW_ANGLE_LIMIT),
            self.u16_at(mx28::CCW_ANGLE_LIMIT),
        );
        let wheel = cw == 0 && ccw == 0;
        let multi_turn = cw == mx28::MAX_TICKS && ccw == mx28::MAX_TICKS;
        if wheel || multi_turn {
            return ErrorBits::empty();
        }
        let goal = self.u16_at(mx28::GOAL_POSITION);
        let clamped = goal.clamp(cw.min(ccw), cw.max(ccw));
        if clamped == goal {
            return ErrorBits::empty();
        }
        self.set_u16(mx28::GOAL_POSITION, clamped);
        if ErrorBits::from_bits(self.u8_at(mx28::SHUTDOWN)).contains(ErrorBits::ANGLE_LIMIT) {
            self.set_u8(mx28::TORQUE_ENABLE, 0);
        }
        ErrorBits::ANGLE_LIMIT
    }

    /// Holds a REG_WRITE until ACTION (the MX-28's REGISTERED flag shows it).
    pub fn register_write(&mut self, address: u8, data: &[u8]) {
        self.registered = Some((address, data.to_vec()));
        self.set_registered_flag(true);
    }

    /// Applies the held REG_WRITE; the write's status bits.
    ///
    /// # Errors
    /// [`ErrorBits::INSTRUCTION`] if none is held, or the write's RANGE error.
    pub fn action(&mut self) -> Result<ErrorBits, ErrorBits> {
        let (address, data) = self.registered.take().ok_or(ErrorBits::INSTRUCTION)?;
        self.set_registered_flag(false);
        self.write(address, &data)
    }

    fn set_registered_flag(&mut self, on: bool) {
        if self.model != Model::Cm730 {
            self.memory[usize::from(Model::REGISTERED_ADDRESS)] = u8::from(on);
        }
    }

    /// Restores the factory value of every writable register (RESET; the ID stays, see the
    /// module doc) and drops a held REG_WRITE.
    pub fn reset(&mut self) {
        self.restore(|_| true);
    }

    /// What a power cycle does: RAM registers (address ≥ 24) back to their defaults, EEPROM
    /// kept. Read-only registers (sensor readings, present position) stay as they are.
    pub fn power_cycle(&mut self) {
        self.restore(|r| r.address >= 24);
    }

    fn restore(&mut self, which: impl Fn(&Register) -> bool) {
        for r in self.model.registers() {
            if r.writable && which(r) {
                self.store(r.address, r.size, r.default);
            }
        }
        self.registered = None;
        self.set_registered_flag(false);
    }

    /// Return delay, µs (register 5 × 2 µs, §2.8).
    #[must_use]
    pub fn return_delay_us(&self) -> u32 {
        2 * u32::from(self.memory[usize::from(Model::RETURN_DELAY_ADDRESS)])
    }

    /// Status return level: 0 PING only, 1 PING and reads, 2 everything.
    #[must_use]
    pub fn status_return_level(&self) -> u8 {
        self.memory[usize::from(Model::STATUS_RETURN_LEVEL_ADDRESS)]
    }

    /// The byte at `address` (0 past the table).
    #[must_use]
    pub fn u8_at(&self, address: u8) -> u8 {
        self.memory.get(usize::from(address)).copied().unwrap_or(0)
    }

    /// The little-endian u16 at `address` (0 past the table).
    #[must_use]
    pub fn u16_at(&self, address: u8) -> u16 {
        if usize::from(address) + 2 > self.memory.len() {
            return 0;
        }
        load(&self.memory, address, 2)
    }

    /// Sets a byte, bypassing the access rules (the device's own side: sensors, firmware).
    pub fn set_u8(&mut self, address: u8, value: u8) {
        if let Some(b) = self.memory.get_mut(usize::from(address)) {
            *b = value;
        }
    }

    /// Sets a little-endian u16, bypassing the access rules.
    pub fn set_u16(&mut self, address: u8, value: u16) {
        if usize::from(address) + 2 <= self.memory.len() {
            self.store(address, 2, value);
        }
    }

    /// Sets `bytes` from `address`, bypassing the access rules (nothing past the table).
    pub fn set_bytes(&mut self, address: u8, bytes: &[u8]) {
        let start = usize::from(address);
        if let Some(dst) = self.memory.get_mut(start..start + bytes.len()) {
            dst.copy_from_slice(bytes);
        }
    }

    fn store(&mut self, address: u8, size: u8, value: u16) {
        let a = usize::from(address);
        match size {
            1 => self.memory[a] = value.to_le_bytes()[0],
            _ => self.memory[a..a + 2].copy_from_slice(&value.to_le_bytes()),
        }
    }
}

fn load(memory: &[u8], address: u8, size: u8) -> u16 {
    let a = usize::from(address);
    match size {
        1 => u16::from(memory[a]),
        _ => u16::from_le_bytes([memory[a], memory[a + 1]]),
    }
}
