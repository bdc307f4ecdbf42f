//! The control tables of the DARwIn-OP's bus devices as named addresses, the bus IDs, and the
//! conversion of the blocks read each cycle into raw sensor values and back.
//!
//! Multi-byte registers are little-endian (low byte at the lower address). Sensor values stay in
//! the units of [`crate::sensors::SensorFrame`]: 10-bit counts and millinewtons.

use thiserror::Error;

use crate::Side;

/// Bus IDs (darwin-op.md §2.5, §2.6, §2.9).
pub mod id {
    /// The CM-730 sub-controller.
    pub const CM730: u8 = 200;
    /// The left foot's FSR board.
    pub const FSR_LEFT: u8 = 112;
    /// The right foot's FSR board.
    pub const FSR_RIGHT: u8 = 111;
    /// Every device (§2.6 `ID_BROADCAST`).
    pub const BROADCAST: u8 = super::super::protocol::BROADCAST_ID;
    /// The servos are IDs 1..=20 in [`crate::model::JointId`] order.
    pub const SERVOS: std::ops::RangeInclusive<u8> = 1..=20;

    /// The FSR board under `side`'s foot.
    #[must_use]
    pub fn fsr(side: crate::Side) -> u8 {
        match side {
            crate::Side::Left => FSR_LEFT,
            crate::Side::Right => FSR_RIGHT,
        }
    }
}

/// One index per device on the bus, for per-device state on both sides of it (the host's health
/// counters, the emulator's devices): the servos first (joint index, ID − 1), then the left and
/// right FSR boards, then the CM-730.
pub mod slot {
    use crate::Side;
    use crate::model::JointId;

    pub const FSR_LEFT: usize = 20;
    pub const FSR_RIGHT: usize = 21;
    pub const CM730: usize = 22;
    /// Number of slots.
    pub const COUNT: usize = 23;

    /// The slot of Dynamixel ID `device`, if it is one of the robot's.
    #[must_use]
    pub fn of_id(device: u8) -> Option<usize> {
        match device {
            super::id::CM730 => Some(CM730),
            super::id::FSR_LEFT => Some(FSR_LEFT),
            super::id::FSR_RIGHT => Some(FSR_RIGHT),
            d => JointId::from_dynamixel_id(d).map(JointId::index),
        }
    }

    /// The Dynamixel ID of `slot` (`slot < COUNT`).
    #[must_use]
    pub fn id(slot: usize) -> u8 {
        match slot {
            CM730 => super::id::CM730,
            FSR_LEFT => super::id::FSR_LEFT,
            FSR_RIGHT => super::id::FSR_RIGHT,
            s => joint(s).map_or(super::id::BROADCAST, JointId::dynamixel_id),
        }
    }

    /// The joint whose servo `slot` is (`None` for the boards).
    #[must_use]
    pub fn joint(slot: usize) -> Option<JointId> {
        JointId::ALL.get(slot).copied()
    }

    /// The foot whose FSR board `slot` is (`None` for the others).
    #[must_use]
    pub fn side(slot: usize) -> Option<Side> {
        match slot {
            FSR_LEFT => Some(Side::Left),
            FSR_RIGHT => Some(Side::Right),
            _ => None,
        }
    }

    /// The slot of the FSR board under `side`'s foot.
    #[must_use]
    pub fn fsr(side: Side) -> usize {
        match side {
            Side::Left => FSR_LEFT,
            Side::Right => FSR_RIGHT,
        }
    }
}

/// CM-730 control table (darwin-op.md §2.6).
pub mod cm730 {
    /// Model number of the CM-730.
    pub const MODEL: u16 = 0x7300;
    /// Bytes in the table (0..=80).
    pub const TABLE_BYTES: usize = 81;

    pub const MODEL_NUMBER: u8 = 0;
    pub const FIRMWARE_VERSION: u8 = 2;
    pub const ID: u8 = 3;
    /// `bps = 2 000 000 / (value + 1)`; 1 = 1 Mbps.
    pub const BAUD_RATE: u8 = 4;
    /// 2 µs per unit.
    pub const RETURN_DELAY_TIME: u8 = 5;
    /// 0: answer PING only, 1: PING and reads, 2: everything.
    pub const STATUS_RETURN_LEVEL: u8 = 16;
    /// 1 = the Dynamixel ports (servos and FSR boards) are powered.
    pub const DXL_POWER: u8 = 24;
    /// Bits 0..2 = LED2..4.
    pub const LED_PANEL: u8 = 25;
    /// u16, BGR555.
    pub const LED_HEAD: u8 = 26;
    /// u16, BGR555.
    pub const LED_EYE: u8 = 28;
    /// Bit 0 MODE, bit 1 START.
    pub const BUTTON: u8 = 30;
    /// u16, 10-bit counts, centre 512.
    pub const GYRO_Z: u8 = 38;
    pub const GYRO_Y: u8 = 40;
    pub const GYRO_X: u8 = 42;
    /// u16, 10-bit counts, centre 512.
    pub const ACCEL_X: u8 = 44;
    pub const ACCEL_Y: u8 = 46;
    pub const ACCEL_Z: u8 = 48;
    /// Supply voltage, 0.1 V per unit.
    pub const VOLTAGE: u8 = 50;
    /// u16, left microphone.
    pub const MIC1: u8 = 51;
    /// u16 ×7: ADC2..ADC8 at 53, 55, … 65.
    pub const ADC2: u8 = 53;
    /// u16, right microphone.
    pub const MIC2: u8 = 67;
    /// u16 ×6: ADC10..ADC15 at 69, 71, … 79.
    pub const ADC10: u8 = 69;

    /// First register of the block bulk-read each cycle (§2.5).
    pub const BULK_ADDRESS: u8 = DXL_POWER;
    /// Bytes of that block: addresses 24..=53.
    pub const BULK_LENGTH: u8 = 30;
}

/// MX-28 control table, protocol 1.0 (darwin-op.md §2.8).
pub mod mx28 {
    /// Model number of the MX-28.
    pub const MODEL: u16 = 29;
    /// Bytes in the table (0..=73).
    pub const TABLE_BYTES: usize = 74;

    pub const MODEL_NUMBER: u8 = 0;
    pub const FIRMWARE_VERSION: u8 = 2;
    pub const ID: u8 = 3;
    /// `bps = 2 000 000 / (value + 1)`; 1 = 1 Mbps on the DARwIn-OP.
    pub const BAUD_RATE: u8 = 4;
    /// 2 µs per unit.
    pub const RETURN_DELAY_TIME: u8 = 5;
    /// u16, ticks.
    pub const CW_ANGLE_LIMIT: u8 = 6;
    /// u16, ticks.
    pub const CCW_ANGLE_LIMIT: u8 = 8;
    /// °C.
    pub const TEMPERATURE_LIMIT: u8 = 11;
    /// 0.1 V per unit.
    pub const MIN_VOLTAGE_LIMIT: u8 = 12;
    pub const MAX_VOLTAGE_LIMIT: u8 = 13;
    /// u16, 0..=1023.
    pub const MAX_TORQUE: u8 = 14;
    pub const STATUS_RETURN_LEVEL: u8 = 16;
    /// Error bits that light the LED.
    pub const ALARM_LED: u8 = 17;
    /// Error bits that turn the torque off.
    pub const SHUTDOWN: u8 = 18;
    /// u16.
    pub const MULTI_TURN_OFFSET: u8 = 20;
    pub const RESOLUTION_DIVIDER: u8 = 22;
    pub const TORQUE_ENABLE: u8 = 24;
    pub const LED: u8 = 25;
    /// The gains are D, I, P in this order (§0: not P, I, D).
    pub const D_GAIN: u8 = 26;
    pub const I_GAIN: u8 = 27;
    pub const P_GAIN: u8 = 28;
    /// u16, ticks 0..=4095.
    pub const GOAL_POSITION: u8 = 30;
    /// u16, 0.114 rpm per unit, 0 = no limit.
    pub const MOVING_SPEED: u8 = 32;
    /// u16, 0..=1023.
    pub const TORQUE_LIMIT: u8 = 34;
    /// u16, ticks 0..=4095.
    pub const PRESENT_POSITION: u8 = 36;
    /// u16: magnitude 0..=1023 in [`SPEED_UNIT_RPM`], [`DIRECTION_BIT`] set for CW
    /// ([`speed_register`]).
    pub const PRESENT_SPEED: u8 = 38;
    /// u16: magnitude 0..=1023 in 0.1 % of [`STALL_TORQUE_NM`], [`DIRECTION_BIT`] set for CW
    /// ([`load_register`]).
    pub const PRESENT_LOAD: u8 = 40;
    /// 0.1 V per unit.
    pub const PRESENT_VOLTAGE: u8 = 42;
    /// °C.
    pub const PRESENT_TEMPERATURE: u8 = 43;
    pub const REGISTERED: u8 = 44;
    /// 1 while a goal position command is being carried out, 0 once it is done.
    pub const MOVING: u8 = 46;
    pub const LOCK: u8 = 47;
    /// u16.
    pub const PUNCH: u8 = 48;
    /// u16, ms since the servo powered up, 0..=[`REALTIME_TICK_MAX`] then back to 0
    /// (firmware ≥ 40).
    pub const REALTIME_TICK: u8 = 50;
    pub const GOAL_ACCELERATION: u8 = 73;

    /// Highest Realtime Tick value; the next millisecond reads 0 (e-manual: "resets to 0 when it
    /// exceeds 32,767").
    pub const REALTIME_TICK_MAX: u16 = 32_767;
    /// Highest goal or present position, ticks.
    pub const MAX_TICKS: u16 = 4095;
    /// Bit 10 of Present Speed and Present Load: the direction. Clear = CCW, set = CW (e-manual).
    /// CCW is the direction of increasing position ticks, which is the positive joint angle of
    /// [`crate::sensors::angle_to_ticks`] (the URDF axes are the servos' positive directions).
    pub const DIRECTION_BIT: u16 = 1 << 10;
    /// Largest magnitude of Present Speed and Present Load.
    pub const MAX_MAGNITUDE: u16 = 1023;
    /// Present Speed unit, rpm (the e-manual's "about 0.11 rpm", the same unit as Moving Speed's
    /// 0.114 rpm: 1023 ≈ 116.6 rpm).
    pub const SPEED_UNIT_RPM: f64 = 0.114;
    /// What 100 % Present Load (1000 units of 0.1 %) means in this project: the MX-28's stall
    /// torque at 12 V, N·m (darwin-op.md §2.10). The e-manual calls it "% of the maximum torque"
    /// and warns the value is inferred from the motor's output, not measured; the emulator
    /// reports the torque the simulated servo applied on that scale.
    pub const STALL_TORQUE_NM: f64 = 2.5;

    /// `magnitude` (rounded, at most [`MAX_MAGNITUDE`]) with [`DIRECTION_BIT`] set when
    /// `signed` is negative (CW); 0 for zero, NaN or a magnitude that rounds to 0 (the e-manual:
    /// "0 and 1024 are equal").
    fn directional(signed: f64) -> u16 {
        let magnitude = signed.abs().round();
        if magnitude.is_nan() || magnitude < 1.0 {
            return 0;
        }
        // In 1..=1023 after the clamp, so the cast is exact.
        let m = magnitude.min(f64::from(MAX_MAGNITUDE)) as u16;
        if signed < 0.0 { m | DIRECTION_BIT } else { m }
    }

    /// The signed value of a Present Speed / Present Load register: CCW positive.
    #[must_use]
    pub fn directional_value(raw: u16) -> i16 {
        // At most 1023: fits.
        let m = (raw & MAX_MAGNITUDE) as i16;
        if raw & DIRECTION_BIT != 0 { -m } else { m }
    }

    /// Present Speed for a joint velocity, rad/s (positive = ticks increasing = CCW).
    #[must_use]
    pub fn speed_register(velocity_rad_s: f64) -> u16 {
        let rpm = velocity_rad_s * 60.0 / std::f64::consts::TAU;
        directional(rpm / SPEED_UNIT_RPM)
    }

    /// The joint velocity a Present Speed register reports, rad/s.
    #[must_use]
    pub fn speed_from_register(raw: u16) -> f64 {
        f64::from(directional_value(raw)) * SPEED_UNIT_RPM * std::f64::consts::TAU / 60.0
    }

    /// Present Load for the torque the servo applies along its joint axis, N·m (positive =
    /// towards increasing ticks = CCW): 0.1 % of [`STALL_TORQUE_NM`] per unit, at most 102.3 %.
    #[must_use]
    pub fn load_register(torque_nm: f64) -> u16 {
        directional(torque_nm / STALL_TORQUE_NM * 1000.0)
    }

    /// The torque a Present Load register reports, N·m.
    #[must_use]
    pub fn load_from_register(raw: u16) -> f64 {
        f64::from(directional_value(raw)) * STALL_TORQUE_NM / 1000.0
    }
    /// Highest gain value.
    pub const MAX_GAIN: u8 = 254;
    /// First register of the per-cycle SYNC_WRITE (§2.5): D, I, P, reserved, goal L, goal H.
    pub const CYCLE_WRITE_ADDRESS: u8 = D_GAIN;
    /// Bytes per servo of that SYNC_WRITE.
    pub const CYCLE_WRITE_LENGTH: u8 = 6;
}

/// FSR foot-board control table (darwin-op.md §2.9).
pub mod fsr {
    /// Model number of the FSR board.
    pub const MODEL: u16 = 0x0154;
    /// Bytes in the table (0..=47).
    pub const TABLE_BYTES: usize = 48;

    pub const MODEL_NUMBER: u8 = 0;
    pub const VERSION: u8 = 2;
    pub const ID: u8 = 3;
    pub const BAUD_RATE: u8 = 4;
    /// 2 µs per unit.
    pub const RETURN_DELAY_TIME: u8 = 5;
    pub const STATUS_RETURN_LEVEL: u8 = 16;
    pub const OPERATING_MODE: u8 = 19;
    pub const LED: u8 = 25;
    /// u16, mN (1 mN per unit).
    pub const FSR1: u8 = 26;
    pub const FSR2: u8 = 28;
    pub const FSR3: u8 = 30;
    pub const FSR4: u8 = 32;
    /// Centre of pressure across the foot, 0..=254, [`NO_LOAD`] without load.
    pub const FSR_X: u8 = 34;
    /// Centre of pressure along the foot, 0..=254, [`NO_LOAD`] without load.
    pub const FSR_Y: u8 = 35;
    /// 0.1 V per unit.
    pub const PRESENT_VOLTAGE: u8 = 42;
    pub const REGISTERED: u8 = 44;
    pub const LOCK: u8 = 47;

    /// FSR_X / FSR_Y value meaning "no load".
    pub const NO_LOAD: u8 = 255;
    /// First register of the block bulk-read each cycle (§2.5).
    pub const BULK_ADDRESS: u8 = FSR1;
    /// Bytes of that block: addresses 26..=35.
    pub const BULK_LENGTH: u8 = 10;
}

/// A block read from a device has the wrong size.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[error("{device} block: {got} bytes, expected {expected}")]
pub struct BlockError {
    pub device: &'static str,
    pub expected: usize,
    pub got: usize,
}

fn u16_at(block: &[u8], offset: usize) -> u16 {
    u16::from_le_bytes([block[offset], block[offset + 1]])
}

fn put_u16(block: &mut [u8], offset: usize, value: u16) {
    block[offset..offset + 2].copy_from_slice(&value.to_le_bytes());
}

/// The CM-730 block of the cycle's bulk read: addresses 24..=53 ([`cm730::BULK_ADDRESS`],
/// [`cm730::BULK_LENGTH`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Cm730Block {
    /// The Dynamixel ports are powered.
    pub dxl_power: bool,
    /// Button bits: bit 0 MODE, bit 1 START.
    pub buttons: u8,
    /// Gyro `[x, y, z]`, 10-bit counts (on the table z comes first: 38 z, 40 y, 42 x).
    pub gyro: [u16; 3],
    /// Accelerometer `[x, y, z]`, 10-bit counts.
    pub accel: [u16; 3],
    /// Supply voltage, 0.1 V per unit.
    pub voltage_decivolts: u8,
}

impl Cm730Block {
    const BYTES: usize = cm730::BULK_LENGTH as usize;

    fn offset(address: u8) -> usize {
        usize::from(address - cm730::BULK_ADDRESS)
    }

    /// Reads the block.
    ///
    /// # Errors
    /// The block is not [`cm730::BULK_LENGTH`] bytes long.
    pub fn from_bytes(block: &[u8]) -> Result<Cm730Block, BlockError> {
        if block.len() != Self::BYTES {
            return Err(BlockError {
                device: "CM-730",
                expected: Self::BYTES,
                got: block.len(),
            });
        }
        let at = |address| u16_at(block, Self::offset(address));
        Ok(Cm730Block {
            dxl_power: block[Self::offset(cm730::DXL_POWER)] != 0,
            buttons: block[Self::offset(cm730::BUTTON)],
            gyro: [at(cm730::GYRO_X), at(cm730::GYRO_Y), at(cm730::GYRO_Z)],
            accel: [at(cm730::ACCEL_X), at(cm730::ACCEL_Y), at(cm730::ACCEL_Z)],
            voltage_decivolts: block[Self::offset(cm730::VOLTAGE)],
        })
    }

    /// The block's bytes; the registers it does not hold (LEDs, microphone) read 0.
    #[must_use]
    pub fn to_bytes(&self) -> [u8; 30] {
        let mut b = [0u8; Self::BYTES];
        b[Self::offset(cm730::DXL_POWER)] = u8::from(self.dxl_power);
        b[Self::offset(cm730::BUTTON)] = self.buttons;
        for (address, value) in Self::imu_registers(self.gyro, self.accel) {
            put_u16(&mut b, Self::offset(address), value);
        }
        b[Self::offset(cm730::VOLTAGE)] = self.voltage_decivolts;
        b
    }

    /// `(address, value)` of the six IMU registers for gyro and accelerometer `[x, y, z]`
    /// counts: where a device writes them in its table.
    #[must_use]
    pub fn imu_registers(gyro: [u16; 3], accel: [u16; 3]) -> [(u8, u16); 6] {
        [
            (cm730::GYRO_X, gyro[0]),
            (cm730::GYRO_Y, gyro[1]),
            (cm730::GYRO_Z, gyro[2]),
            (cm730::ACCEL_X, accel[0]),
            (cm730::ACCEL_Y, accel[1]),
            (cm730::ACCEL_Z, accel[2]),
        ]
    }
}

/// Where each FSR register of a foot board sits in our per-foot order
/// `[front-outer, front-inner, rear-inner, rear-outer]` ([`crate::sensors::fsr_positions`]):
/// `fsr_register_corners(side)[k]` is the corner of register FSR(k+1).
///
/// **Decision (inference; darwin-op.md §2.9 and §5: the true positions are only in an image).**
/// The board is a 2×2 grid with FSR1 at (X low, Y low), FSR2 (X high, Y low), FSR3 (X low,
/// Y high), FSR4 (X high, Y high), as in `X = 254·(F2+F4)/ΣF`, `Y = 254·(F3+F4)/ΣF`; X runs
/// across the foot and Y along it. The framework's FSR tutorial draws the left foot on the right
/// of its picture with `x ∝ LX`, `y ∝ LY` (picture y downwards) and the right foot on the left
/// with both axes reversed: a view of the soles from below, toes up, the right board turned by
/// 180°. So on the left foot X grows outward and Y rearward, on the right foot X grows outward
/// and Y forward:
///
/// | register | left foot | right foot |
/// |---|---|---|
/// | FSR1 | front-inner (1) | rear-inner (2) |
/// | FSR2 | front-outer (0) | rear-outer (3) |
/// | FSR3 | rear-inner (2) | front-inner (1) |
/// | FSR4 | rear-outer (3) | front-outer (0) |
///
/// Both the emulator and the real-robot driver go through [`FsrBlock::to_foot`] /
/// [`FsrBlock::from_foot`], so they agree whatever the truth turns out to be; fixing it on
/// hardware means changing this table only.
#[must_use]
pub fn fsr_register_corners(side: Side) -> [usize; 4] {
    match side {
        Side::Left => [1, 0, 2, 3],
        Side::Right => [2, 3, 1, 0],
    }
}

/// The FSR block of the cycle's bulk read: addresses 26..=35 ([`fsr::BULK_ADDRESS`],
/// [`fsr::BULK_LENGTH`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FsrBlock {
    /// FSR1..FSR4 in register order, mN.
    pub fsr: [u16; 4],
    /// Centre of pressure across the foot, 0..=254, [`fsr::NO_LOAD`] without load.
    pub x: u8,
    /// Centre of pressure along the foot, 0..=254, [`fsr::NO_LOAD`] without load.
    pub y: u8,
}

impl FsrBlock {
    const BYTES: usize = fsr::BULK_LENGTH as usize;

    /// Reads the block.
    ///
    /// # Errors
    /// The block is not [`fsr::BULK_LENGTH`] bytes long.
    pub fn from_bytes(block: &[u8]) -> Result<FsrBlock, BlockError> {
        if block.len() != Self::BYTES {
            return Err(BlockError {
                device: "FSR",
                expected: Self::BYTES,
                got: block.len(),
            });
        }
        Ok(FsrBlock {
            fsr: [0, 1, 2, 3].map(|k| u16_at(block, 2 * k)),
            x: block[8],
            y: block[9],
        })
    }

    /// The block's bytes.
    #[must_use]
    pub fn to_bytes(&self) -> [u8; 10] {
        let mut b = [0u8; 10];
        for (k, v) in self.fsr.iter().enumerate() {
            put_u16(&mut b, 2 * k, *v);
        }
        b[8] = self.x;
        b[9] = self.y;
        b
    }

    /// The four readings of `side`'s foot in our order `[front-outer, front-inner, rear-inner,
    /// rear-outer]`, mN ([`fsr_register_corners`]).
    #[must_use]
    pub fn to_foot(&self, side: Side) -> [u16; 4] {
        let mut foot = [0u16; 4];
        for (k, corner) in fsr_register_corners(side).into_iter().enumerate() {
            foot[corner] = self.fsr[k];
        }
        foot
    }

    /// The block a board under `side`'s foot reports for readings `foot` (our order, mN), with
    /// FSR_X / FSR_Y computed as the board does (modelled: `X = 254·(F2+F4)/ΣF`,
    /// `Y = 254·(F3+F4)/ΣF`, rounded; 255 when ΣF = 0).
    #[must_use]
    pub fn from_foot(side: Side, foot: [u16; 4]) -> FsrBlock {
        let fsr = fsr_register_corners(side).map(|corner| foot[corner]);
        let total: u32 = fsr.iter().map(|&f| u32::from(f)).sum();
        let (x, y) = if total == 0 {
            (fsr::NO_LOAD, fsr::NO_LOAD)
        } else {
            let share = |a: u16, b: u16| {
                let part = u32::from(a) + u32::from(b);
                // part ≤ total, so the quotient is at most 254.
                u8::try_from((254 * part + total / 2) / total).unwrap_or(254)
            };
            (share(fsr[1], fsr[3]), share(fsr[2], fsr[3]))
        };
        FsrBlock { fsr, x, y }
    }
}
