//! The packets of one DARwIn-OP control cycle (darwin-op.md §2.5) and what they cost on the wire.
//!
//! Each cycle the host sends one SYNC_WRITE of D, I, P, 0, goal to the servos and one BULK_READ of
//! the CM-730's sensor block and both FSR blocks; at connect it powers the Dynamixel ports.

use super::protocol::{BYTE_TIME_US_1MBPS, BulkReadItem, Instruction, OVERHEAD_BYTES, SyncWrite};
use super::table::{cm730, fsr, id, mx28};
use crate::model::{JointId, Joints};

/// What one servo gets each cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ServoCommand {
    /// Goal position, ticks (clamped to 0..=4095 when encoded).
    pub goal_ticks: u16,
    /// MX-28 P gain, `Kp = P/8` (clamped to 0..=254).
    pub p_gain: u8,
    /// MX-28 I gain, `Ki = I·1000/2048` (clamped to 0..=254).
    pub i_gain: u8,
    /// MX-28 D gain, `Kd = D·4/1000` (clamped to 0..=254).
    pub d_gain: u8,
}

/// The cycle's SYNC_WRITE from address 26 with 6 bytes per servo: D, I, P, 0, goal low, goal
/// high (§2.5), for every joint whose command is `Some`, in ID order. Out-of-range values are
/// clamped so the servos never see a RANGE error.
#[must_use]
pub fn goal_sync_write(commands: &Joints<Option<ServoCommand>>) -> Instruction {
    let mut sync = SyncWrite::new(mx28::CYCLE_WRITE_ADDRESS, mx28::CYCLE_WRITE_LENGTH);
    for (joint, command) in commands.iter() {
        if let Some(c) = command {
            let [goal_l, goal_h] = c.goal_ticks.min(mx28::MAX_TICKS).to_le_bytes();
            let gain = |g: u8| g.min(mx28::MAX_GAIN);
            let data = [
                gain(c.d_gain),
                gain(c.i_gain),
                gain(c.p_gain),
                0,
                goal_l,
                goal_h,
            ];
            // 20 entries of 7 bytes + 2 = 142 parameter bytes, within the packet limit.
            sync.push_unchecked(joint.dynamixel_id(), &data);
        }
    }
    Instruction::SyncWrite(sync)
}

/// The cycle's BULK_READ (§2.5): 30 bytes of the CM-730 from 24, 10 bytes of the left FSR board
/// from 26, 10 bytes of the right one from 26 — `FF FF FE 0C 92 00 1E C8 18 0A 70 1A 0A 6F 1A 3E`.
#[must_use]
pub fn sensor_bulk_read() -> Instruction {
    Instruction::BulkRead(sensor_bulk_items())
}

/// The blocks of [`sensor_bulk_read`].
#[must_use]
pub fn sensor_bulk_items() -> Vec<BulkReadItem> {
    vec![
        BulkReadItem {
            length: cm730::BULK_LENGTH,
            id: id::CM730,
            address: cm730::BULK_ADDRESS,
        },
        BulkReadItem {
            length: fsr::BULK_LENGTH,
            id: id::FSR_LEFT,
            address: fsr::BULK_ADDRESS,
        },
        BulkReadItem {
            length: fsr::BULK_LENGTH,
            id: id::FSR_RIGHT,
            address: fsr::BULK_ADDRESS,
        },
    ]
}

/// WRITE of the CM-730's Dynamixel power register (§2.6): `on` powers the servos and FSR boards.
/// Power on is `FF FF C8 04 03 18 01 17`.
#[must_use]
pub fn dxl_power(on: bool) -> Instruction {
    Instruction::Write {
        id: id::CM730,
        address: cm730::DXL_POWER,
        data: vec![u8::from(on)],
    }
}

/// WRITE of the CM-730's head LED colour, BGR555 (§2.6). Not used by the driver yet; its bytes
/// are checked against the framework's.
#[cfg(test)]
#[must_use]
pub fn head_led(bgr555: u16) -> Instruction {
    Instruction::Write {
        id: id::CM730,
        address: cm730::LED_HEAD,
        data: bgr555.to_le_bytes().to_vec(),
    }
}

/// The 20-servo cycle SYNC_WRITE with every servo at `command`.
#[must_use]
pub fn uniform_goal_sync_write(command: ServoCommand) -> Instruction {
    goal_sync_write(&Joints::from_fn(|_: JointId| Some(command)))
}

/// The wire time of one control cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BusBudget {
    /// Bytes the host sends: the SYNC_WRITE and the BULK_READ request.
    pub bytes_written: usize,
    /// Bytes the devices send back: one status packet per bulk-read item.
    pub bytes_read: usize,
    /// Sum of the answering devices' return delays, µs.
    pub return_delay_us: f64,
    /// `(bytes_written + bytes_read) × 10 µs + return_delay_us`, µs.
    pub total_us: f64,
}

/// The budget of a cycle made of `sync_write` and a BULK_READ of `items` at 1 Mbps, each
/// answering device waiting `return_delay_us` before its status (MX-28/CM-730 return delay
/// register × 2 µs, §2.8). Counts wire time only, not the host's or the devices' processing.
#[must_use]
pub fn cycle_budget(
    sync_write: &Instruction,
    items: &[BulkReadItem],
    return_delay_us: f64,
) -> BusBudget {
    let bulk_read = Instruction::BulkRead(items.to_vec());
    let bytes_written = sync_write.wire_len() + bulk_read.wire_len();
    let bytes_read = items
        .iter()
        .map(|i| OVERHEAD_BYTES + usize::from(i.length))
        .sum();
    let return_delay_us = return_delay_us.max(0.0) * items.len() as f64;
    BusBudget {
        bytes_written,
        bytes_read,
        return_delay_us,
        total_us: (bytes_written + bytes_read) as f64 * BYTE_TIME_US_1MBPS + return_delay_us,
    }
}

/// The budget of the ROBOTIS framework's cycle: the 20-servo SYNC_WRITE and the 3-device
/// BULK_READ, return delay 0 as the DARwIn-OP sets it (§2.6, §2.8). Our robot's cycle also reads
/// one servo a tick ([`robot_cycle_budget`], what `capwalk bench` reports as `bus_us_per_tick`).
#[must_use]
pub fn darwin_cycle_budget() -> BusBudget {
    let all = uniform_goal_sync_write(ServoCommand {
        goal_ticks: 2048,
        p_gain: 32,
        i_gain: 0,
        d_gain: 0,
    });
    cycle_budget(&all, &sensor_bulk_items(), 0.0)
}

/// The robot backend's per-tick BULK_READ: [`sensor_bulk_read`]'s three blocks, then, if
/// `servo` is given, that servo's present position (2 bytes from 36). Reading one servo per
/// tick, round robin, is how the driver sees servo error bits (a SYNC_WRITE is never answered)
/// at 110 µs a tick instead of the 2.2 ms all twenty would cost.
#[must_use]
pub fn robot_bulk_read(servo: Option<u8>) -> Instruction {
    Instruction::BulkRead(robot_bulk_items(servo))
}

/// The blocks of [`robot_bulk_read`].
#[must_use]
pub fn robot_bulk_items(servo: Option<u8>) -> Vec<BulkReadItem> {
    let mut items = sensor_bulk_items();
    if let Some(id) = servo {
        items.push(BulkReadItem {
            length: 2,
            id,
            address: mx28::PRESENT_POSITION,
        });
    }
    items
}

/// The robot backend's cycle: the 20-servo SYNC_WRITE and [`robot_bulk_read`] with one servo,
/// return delay 0. For `capwalk bench`'s `bus_us_per_tick`.
#[must_use]
pub fn robot_cycle_budget() -> BusBudget {
    let all = uniform_goal_sync_write(ServoCommand {
        goal_ticks: 2048,
        p_gain: 32,
        i_gain: 0,
        d_gain: 0,
    });
    cycle_budget(&all, &robot_bulk_items(Some(1)), 0.0)
}

/// The cycle if every servo's present position were bulk-read too (2 bytes from 36 of IDs
/// 1..=20, like the framework's Webots variant, §2.5): the alternative the robot backend does
/// not take (docs/robot.md, "Encoders").
#[must_use]
pub fn all_positions_cycle_budget() -> BusBudget {
    let all = uniform_goal_sync_write(ServoCommand {
        goal_ticks: 2048,
        p_gain: 32,
        i_gain: 0,
        d_gain: 0,
    });
    let mut items = sensor_bulk_items();
    items.extend(JointId::ALL.map(|j| BulkReadItem {
        length: 2,
        id: j.dynamixel_id(),
        address: mx28::PRESENT_POSITION,
    }));
    cycle_budget(&all, &items, 0.0)
}
