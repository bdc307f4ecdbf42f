//! Dynamixel protocol 1.0 packets as bytes, no I/O (darwin-op.md §2.7).
//!
//! Instruction packet `FF FF ID LEN INST P1..PN CHK`, status packet `FF FF ID LEN ERR P1..PN CHK`,
//! `LEN = N + 2`, `CHK = ~(ID + LEN + INST/ERR + ΣP) & 0xFF`. Both directions share one frame
//! layout ([`Frame`]); [`Instruction`] and [`StatusPacket`] give it its meaning. The streaming
//! decoder is in [`super::decoder`].

use std::fmt;
use std::ops::{BitOr, BitOrAssign};

use thiserror::Error;

/// The two bytes every packet starts with.
pub const HEADER: [u8; 2] = [0xFF, 0xFF];
/// The ID every device listens to; a packet sent to it is never answered (§2.7).
pub const BROADCAST_ID: u8 = 0xFE;
/// Most parameter bytes one packet carries: LEN is one byte and also counts the instruction (or
/// error) byte and the checksum.
pub const MAX_PARAMS: usize = 253;
/// Bytes of a packet around its parameters: header (2), ID, LEN, instruction or error, checksum.
pub const OVERHEAD_BYTES: usize = 6;
/// Longest packet on the wire, bytes.
pub const MAX_PACKET_BYTES: usize = OVERHEAD_BYTES + MAX_PARAMS;
/// Time one byte takes on the wire at 1 Mbps, µs: 8N1 is 10 bits per byte (§2.7).
pub const BYTE_TIME_US_1MBPS: f64 = 10.0;

/// Instruction codes (§2.7; the ROBOTIS framework defines the same).
pub mod instruction {
    /// Is the device there? Answered with an empty status.
    pub const PING: u8 = 0x01;
    /// Read `length` bytes from `address`.
    pub const READ: u8 = 0x02;
    /// Write bytes from `address`.
    pub const WRITE: u8 = 0x03;
    /// Like WRITE, but held until ACTION.
    pub const REG_WRITE: u8 = 0x04;
    /// Apply the held REG_WRITE.
    pub const ACTION: u8 = 0x05;
    /// Restore the factory control table.
    pub const RESET: u8 = 0x06;
    /// One packet writing the same registers of many devices; never answered.
    pub const SYNC_WRITE: u8 = 0x83;
    /// One packet reading a block of each listed device; answered device by device, in order.
    pub const BULK_READ: u8 = 0x92;

    /// The instruction's name, for messages.
    #[must_use]
    pub fn name(code: u8) -> Option<&'static str> {
        Some(match code {
            PING => "PING",
            READ => "READ",
            WRITE => "WRITE",
            REG_WRITE => "REG_WRITE",
            ACTION => "ACTION",
            RESET => "RESET",
            SYNC_WRITE => "SYNC_WRITE",
            BULK_READ => "BULK_READ",
            _ => return None,
        })
    }
}

/// The protocol 1.0 checksum: `~(ID + LEN + code + ΣP) & 0xFF`, `code` being the instruction of
/// an instruction packet or the error byte of a status packet.
#[must_use]
pub fn checksum(id: u8, len: u8, code: u8, params: &[u8]) -> u8 {
    let sum = params
        .iter()
        .fold(id.wrapping_add(len).wrapping_add(code), |s, &p| {
            s.wrapping_add(p)
        });
    !sum
}

/// Why a packet cannot be put on the wire.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum EncodeError {
    #[error("a packet carries at most {MAX_PARAMS} parameter bytes, this one has {params}")]
    TooLong { params: usize },
    #[error("SYNC_WRITE data for ID {id} has {got} bytes, the packet's data length is {expected}")]
    SyncWriteLength { id: u8, expected: u8, got: usize },
}

/// One packet of either direction: `code` is the instruction (host → device) or the error byte
/// (device → host).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Frame {
    pub id: u8,
    pub code: u8,
    pub params: Vec<u8>,
}

impl Frame {
    /// Bytes this packet takes on the wire.
    #[must_use]
    pub fn wire_len(&self) -> usize {
        OVERHEAD_BYTES + self.params.len()
    }

    /// Appends the packet's bytes to `out`.
    ///
    /// # Errors
    /// [`EncodeError::TooLong`] with more than [`MAX_PARAMS`] parameters (nothing is appended).
    pub fn encode_into(&self, out: &mut Vec<u8>) -> Result<(), EncodeError> {
        let len = u8::try_from(self.params.len() + 2).map_err(|_| EncodeError::TooLong {
            params: self.params.len(),
        })?;
        out.reserve(self.wire_len());
        out.extend_from_slice(&HEADER);
        out.extend_from_slice(&[self.id, len, self.code]);
        out.extend_from_slice(&self.params);
        out.push(checksum(self.id, len, self.code, &self.params));
        Ok(())
    }

    /// The packet's bytes.
    ///
    /// # Errors
    /// [`EncodeError::TooLong`] with more than [`MAX_PARAMS`] parameters.
    pub fn encode(&self) -> Result<Vec<u8>, EncodeError> {
        let mut out = Vec::with_capacity(self.wire_len());
        self.encode_into(&mut out)?;
        Ok(out)
    }
}

/// The error byte of a status packet (§2.7), a set of named bits. Bit 7 has no meaning in
/// protocol 1.0 but is kept as received.
#[derive(Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct ErrorBits(u8);

impl ErrorBits {
    /// Bit 0: the supply is outside the voltage limits.
    pub const INPUT_VOLTAGE: ErrorBits = ErrorBits(1 << 0);
    /// Bit 1: a goal position outside the CW/CCW angle limits.
    pub const ANGLE_LIMIT: ErrorBits = ErrorBits(1 << 1);
    /// Bit 2: the internal temperature is above its limit.
    pub const OVERHEATING: ErrorBits = ErrorBits(1 << 2);
    /// Bit 3: an instruction or value out of range.
    pub const RANGE: ErrorBits = ErrorBits(1 << 3);
    /// Bit 4: the instruction packet's checksum was wrong.
    pub const CHECKSUM: ErrorBits = ErrorBits(1 << 4);
    /// Bit 5: the load cannot be held with the set maximum torque.
    pub const OVERLOAD: ErrorBits = ErrorBits(1 << 5);
    /// Bit 6: an undefined instruction, or ACTION without REG_WRITE.
    pub const INSTRUCTION: ErrorBits = ErrorBits(1 << 6);

    const NAMED: [(ErrorBits, &'static str); 7] = [
        (Self::INPUT_VOLTAGE, "input voltage"),
        (Self::ANGLE_LIMIT, "angle limit"),
        (Self::OVERHEATING, "overheating"),
        (Self::RANGE, "range"),
        (Self::CHECKSUM, "checksum"),
        (Self::OVERLOAD, "overload"),
        (Self::INSTRUCTION, "instruction"),
    ];

    /// No error.
    #[must_use]
    pub const fn empty() -> ErrorBits {
        ErrorBits(0)
    }

    /// The set of the error byte `bits`, every bit kept.
    #[must_use]
    pub const fn from_bits(bits: u8) -> ErrorBits {
        ErrorBits(bits)
    }

    /// The error byte.
    #[must_use]
    pub const fn bits(self) -> u8 {
        self.0
    }

    /// No bit set.
    #[must_use]
    pub const fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// Every bit of `other` is set in `self`.
    #[must_use]
    pub const fn contains(self, other: ErrorBits) -> bool {
        self.0 & other.0 == other.0
    }

    /// Any bit of `other` is set in `self`.
    #[must_use]
    pub const fn intersects(self, other: ErrorBits) -> bool {
        self.0 & other.0 != 0
    }

    /// Sets the bits of `other`.
    pub fn insert(&mut self, other: ErrorBits) {
        self.0 |= other.0;
    }

    /// Clears the bits of `other`.
    pub fn remove(&mut self, other: ErrorBits) {
        self.0 &= !other.0;
    }

    /// The names of the set bits, bit 0 first ("bit 7" for the undefined one).
    pub fn names(self) -> impl Iterator<Item = &'static str> {
        let undefined = (self.0 & 0x80 != 0).then_some("bit 7");
        Self::NAMED
            .into_iter()
            .filter(move |(bit, _)| self.contains(*bit))
            .map(|(_, name)| name)
            .chain(undefined)
    }
}

impl BitOr for ErrorBits {
    type Output = ErrorBits;

    fn bitor(self, rhs: ErrorBits) -> ErrorBits {
        ErrorBits(self.0 | rhs.0)
    }
}

impl BitOrAssign for ErrorBits {
    fn bitor_assign(&mut self, rhs: ErrorBits) {
        self.0 |= rhs.0;
    }
}

impl fmt::Display for ErrorBits {
    /// `none`, or the names of the set bits joined by `, `.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.is_empty() {
            return f.write_str("none");
        }
        for (i, name) in self.names().enumerate() {
            if i > 0 {
                f.write_str(", ")?;
            }
            f.write_str(name)?;
        }
        Ok(())
    }
}

impl fmt::Debug for ErrorBits {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "ErrorBits({self})")
    }
}

/// The data of a SYNC_WRITE: from `address`, `length` bytes for each listed device. Built with
/// [`SyncWrite::push`], so every entry has the same length and the packet fits.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SyncWrite {
    address: u8,
    length: u8,
    /// N × (ID, `length` data bytes), as on the wire.
    data: Vec<u8>,
}

impl SyncWrite {
    /// An empty SYNC_WRITE of `length` bytes from `address`.
    #[must_use]
    pub fn new(address: u8, length: u8) -> SyncWrite {
        SyncWrite {
            address,
            length,
            data: Vec::new(),
        }
    }

    /// Adds the data for device `id`.
    ///
    /// # Errors
    /// `data` is not `length` bytes long, or the packet would not fit [`MAX_PARAMS`].
    pub fn push(&mut self, id: u8, data: &[u8]) -> Result<(), EncodeError> {
        if data.len() != usize::from(self.length) {
            return Err(EncodeError::SyncWriteLength {
                id,
                expected: self.length,
                got: data.len(),
            });
        }
        let params = 2 + self.data.len() + 1 + data.len();
        if params > MAX_PARAMS {
            return Err(EncodeError::TooLong { params });
        }
        self.push_unchecked(id, data);
        Ok(())
    }

    /// [`SyncWrite::push`] for callers that know the entry fits (a bounded, fixed-size build).
    pub(super) fn push_unchecked(&mut self, id: u8, data: &[u8]) {
        debug_assert_eq!(data.len(), usize::from(self.length));
        self.data.push(id);
        self.data.extend_from_slice(data);
    }

    /// First register written.
    #[must_use]
    pub fn address(&self) -> u8 {
        self.address
    }
    /// `(id, data)` of every device, in packet order.
    pub fn entries(&self) -> impl Iterator<Item = (u8, &[u8])> {
        self.data
            .chunks_exact(1 + usize::from(self.length))
            .filter_map(|c| c.split_first().map(|(id, data)| (*id, data)))
    }

    /// Number of devices.
    #[must_use]
    pub fn len(&self) -> usize {
        self.data.len() / (1 + usize::from(self.length))
    }

    /// No device listed.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }
}

/// One device of a BULK_READ: `length` bytes from `address` of device `id`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BulkReadItem {
    pub length: u8,
    pub id: u8,
    pub address: u8,
}

/// A host → device packet with its meaning (§2.7).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Instruction {
    Ping {
        id: u8,
    },
    Read {
        id: u8,
        address: u8,
        length: u8,
    },
    Write {
        id: u8,
        address: u8,
        data: Vec<u8>,
    },
    RegWrite {
        id: u8,
        address: u8,
        data: Vec<u8>,
    },
    Action {
        id: u8,
    },
    Reset {
        id: u8,
    },
    /// Always sent to [`BROADCAST_ID`].
    SyncWrite(SyncWrite),
    /// Always sent to [`BROADCAST_ID`]; parameter 1 is `0x00`, then `(length, id, address)` per
    /// device.
    BulkRead(Vec<BulkReadItem>),
}

/// Why a well-formed frame is not a valid instruction.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum InstructionError {
    #[error("unknown instruction 0x{code:02X}")]
    Unknown { code: u8 },
    #[error("{instruction} with {count} parameter bytes: {reason}")]
    Parameters {
        instruction: &'static str,
        count: usize,
        reason: &'static str,
    },
}

impl Instruction {
    /// The ID the packet is sent to.
    #[must_use]
    pub fn id(&self) -> u8 {
        match self {
            Instruction::Ping { id }
            | Instruction::Read { id, .. }
            | Instruction::Write { id, .. }
            | Instruction::RegWrite { id, .. }
            | Instruction::Action { id }
            | Instruction::Reset { id } => *id,
            Instruction::SyncWrite(_) | Instruction::BulkRead(_) => BROADCAST_ID,
        }
    }

    /// The instruction code ([`instruction`]).
    #[must_use]
    pub fn code(&self) -> u8 {
        match self {
            Instruction::Ping { .. } => instruction::PING,
            Instruction::Read { .. } => instruction::READ,
            Instruction::Write { .. } => instruction::WRITE,
            Instruction::RegWrite { .. } => instruction::REG_WRITE,
            Instruction::Action { .. } => instruction::ACTION,
            Instruction::Reset { .. } => instruction::RESET,
            Instruction::SyncWrite(_) => instruction::SYNC_WRITE,
            Instruction::BulkRead(_) => instruction::BULK_READ,
        }
    }

    /// The parameter bytes.
    #[must_use]
    pub fn params(&self) -> Vec<u8> {
        match self {
            Instruction::Ping { .. } | Instruction::Action { .. } | Instruction::Reset { .. } => {
                Vec::new()
            }
            Instruction::Read {
                address, length, ..
            } => vec![*address, *length],
            Instruction::Write { address, data, .. }
            | Instruction::RegWrite { address, data, .. } => {
                let mut p = Vec::with_capacity(1 + data.len());
                p.push(*address);
                p.extend_from_slice(data);
                p
            }
            Instruction::SyncWrite(s) => {
                let mut p = Vec::with_capacity(2 + s.data.len());
                p.extend_from_slice(&[s.address, s.length]);
                p.extend_from_slice(&s.data);
                p
            }
            Instruction::BulkRead(items) => {
                let mut p = Vec::with_capacity(1 + 3 * items.len());
                p.push(0x00);
                for i in items {
                    p.extend_from_slice(&[i.length, i.id, i.address]);
                }
                p
            }
        }
    }

    /// The packet as a frame.
    #[must_use]
    pub fn to_frame(&self) -> Frame {
        Frame {
            id: self.id(),
            code: self.code(),
            params: self.params(),
        }
    }

    /// Bytes the packet takes on the wire.
    #[must_use]
    pub fn wire_len(&self) -> usize {
        OVERHEAD_BYTES
            + match self {
                Instruction::Ping { .. }
                | Instruction::Action { .. }
                | Instruction::Reset { .. } => 0,
                Instruction::Read { .. } => 2,
                Instruction::Write { data, .. } | Instruction::RegWrite { data, .. } => {
                    1 + data.len()
                }
                Instruction::SyncWrite(s) => 2 + s.data.len(),
                Instruction::BulkRead(items) => 1 + 3 * items.len(),
            }
    }

    /// The packet's bytes.
    ///
    /// # Errors
    /// [`EncodeError::TooLong`] if it has more than [`MAX_PARAMS`] parameter bytes.
    pub fn encode(&self) -> Result<Vec<u8>, EncodeError> {
        self.to_frame().encode()
    }
}

impl TryFrom<&Frame> for Instruction {
    type Error = InstructionError;

    /// Reads an instruction packet. Parameter counts must match the instruction exactly (a WRITE
    /// needs at least one data byte, a SYNC_WRITE whole entries — possibly none — and a data
    /// length of at least 1, a BULK_READ `0x00` and whole triples).
    fn try_from(frame: &Frame) -> Result<Instruction, InstructionError> {
        let p = frame.params.as_slice();
        let id = frame.id;
        let bad = |reason| InstructionError::Parameters {
            instruction: instruction::name(frame.code).unwrap_or("?"),
            count: p.len(),
            reason,
        };
        Ok(match frame.code {
            instruction::PING | instruction::ACTION | instruction::RESET => {
                if !p.is_empty() {
                    return Err(bad("takes none"));
                }
                match frame.code {
                    instruction::PING => Instruction::Ping { id },
                    instruction::ACTION => Instruction::Action { id },
                    _ => Instruction::Reset { id },
                }
            }
            instruction::READ => match *p {
                [address, length] => Instruction::Read {
                    id,
                    address,
                    length,
                },
                _ => return Err(bad("takes an address and a length")),
            },
            instruction::WRITE | instruction::REG_WRITE => match p.split_first() {
                Some((&address, data)) if !data.is_empty() => {
                    let data = data.to_vec();
                    if frame.code == instruction::WRITE {
                        Instruction::Write { id, address, data }
                    } else {
                        Instruction::RegWrite { id, address, data }
                    }
                }
                _ => return Err(bad("takes an address and at least one data byte")),
            },
            instruction::SYNC_WRITE => match *p {
                [address, length, ref rest @ ..] => {
                    if length == 0 {
                        return Err(bad("data length 0"));
                    }
                    if rest.len() % (1 + usize::from(length)) != 0 {
                        return Err(bad("not a whole number of (ID, data) entries"));
                    }
                    Instruction::SyncWrite(SyncWrite {
                        address,
                        length,
                        data: rest.to_vec(),
                    })
                }
                _ => return Err(bad("takes an address, a length and entries")),
            },
            instruction::BULK_READ => match p.split_first() {
                Some((0x00, rest)) if rest.len() % 3 == 0 => {
                    let items = rest
                        .chunks_exact(3)
                        .map(|c| BulkReadItem {
                            length: c[0],
                            id: c[1],
                            address: c[2],
                        })
                        .collect();
                    Instruction::BulkRead(items)
                }
                _ => return Err(bad("takes 0x00 and (length, ID, address) triples")),
            },
            code => return Err(InstructionError::Unknown { code }),
        })
    }
}

/// A device → host packet: the device's error bits and the data read (empty for anything but
/// READ and BULK_READ).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StatusPacket {
    pub id: u8,
    pub error: ErrorBits,
    pub params: Vec<u8>,
}

impl StatusPacket {
    /// The packet as a frame.
    #[must_use]
    pub fn to_frame(&self) -> Frame {
        Frame {
            id: self.id,
            code: self.error.bits(),
            params: self.params.clone(),
        }
    }

    /// Bytes the packet takes on the wire.
    #[must_use]
    pub fn wire_len(&self) -> usize {
        OVERHEAD_BYTES + self.params.len()
    }

    /// The packet's bytes.
    ///
    /// # Errors
    /// [`EncodeError::TooLong`] with more than [`MAX_PARAMS`] parameter bytes.
    pub fn encode(&self) -> Result<Vec<u8>, EncodeError> {
        self.to_frame().encode()
    }
}

impl From<Frame> for StatusPacket {
    /// Any frame read on the host side is a status packet: its code is the error byte.
    fn from(frame: Frame) -> StatusPacket {
        StatusPacket {
            id: frame.id,
            error: ErrorBits::from_bits(frame.code),
            params: frame.params,
        }
    }
}
