//! The DARwIn-OP's serial bus: Dynamixel protocol 1.0 (darwin-op.md §2.7), the control tables of
//! the CM-730, MX-28 and FSR boards (§2.6, §2.8, §2.9), and a software bus that answers like the
//! real one (method.md §4, the bus emulator).
//!
//! May use: std, thiserror, serialport (the pty, the host's port), [`crate::model::JointId`] and
//! [`crate::sensors::SensorFrame`]. Dynamixel IDs live here and nowhere else (STYLE.md 5).
//!
//! | module | what |
//! |---|---|
//! | [`protocol`] | packets as bytes: instructions, status, checksum, error bits |
//! | [`decoder`] | the streaming decoder: push bytes, pull packets, resynchronise on garbage |
//! | [`table`] | control-table addresses, bus IDs, the bulk-read blocks ↔ raw sensor values |
//! | [`cycle`] | the packets of one control cycle and their wire time ([`cycle::darwin_cycle_budget`]) |
//! | [`emulator`] | the software CM-730 + 20 MX-28 + 2 FSR boards, faults, the pty server |
//! | [`host`] | the host's end: instructions out, the answers they ask for back within a deadline |
//! | [`stats`] | what the host saw of the bus: bytes, timings, timeouts, retries |

pub mod cycle;
pub mod decoder;
pub mod emulator;
pub mod host;
pub mod protocol;
pub mod stats;
pub mod table;

#[cfg(test)]
mod tests;
