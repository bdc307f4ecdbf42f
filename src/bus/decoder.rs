//! A streaming protocol 1.0 decoder for either direction: push the bytes read, pull the packets.
//!
//! It never panics and holds at most [`CAPACITY`] bytes. Resynchronisation:
//! - bytes before the next `FF FF` are skipped (counted in [`DecoderStats::skipped_bytes`]);
//! - `FF FF FF` is read as a stray `FF` before a header (ID `0xFF` is not allowed, §2.7);
//! - a header with `LEN < 2` or a packet whose checksum is wrong gives one [`DecodeError`] and
//!   decoding resumes right after that header's `FF FF`, so a valid packet that started inside
//!   the bytes the bad header claimed is still found.
//!
//! A garbage header claiming a long packet delays the packets behind it until that many bytes
//! (at most [`MAX_PACKET_BYTES`]) have arrived and its checksum has failed.

use thiserror::Error;

use super::protocol::{Frame, MAX_PACKET_BYTES, checksum};

/// Most bytes the decoder holds. Pushing at most `CAPACITY − MAX_PACKET_BYTES` bytes between
/// pulls that drain it (pull until `None`) never loses a byte; beyond that the oldest bytes are
/// dropped and counted in [`DecoderStats::overflowed_bytes`].
pub const CAPACITY: usize = 4 * MAX_PACKET_BYTES;

/// A header that did not start a valid packet.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Error)]
pub enum DecodeError {
    #[error("packet for ID {id}: checksum 0x{found:02X}, expected 0x{expected:02X}")]
    Checksum {
        id: u8,
        /// The packet's LEN byte (it took `LEN + 4` bytes on the wire).
        len: u8,
        expected: u8,
        found: u8,
    },
    #[error("packet for ID {id}: length {len} is below the minimum of 2")]
    Length { id: u8, len: u8 },
}

impl DecodeError {
    /// The ID the bad packet was for.
    #[must_use]
    pub fn id(&self) -> u8 {
        match self {
            DecodeError::Checksum { id, .. } | DecodeError::Length { id, .. } => *id,
        }
    }

    /// Bytes the bad packet claimed on the wire (4 for a bad length: the header only).
    #[must_use]
    pub fn wire_len(&self) -> usize {
        match self {
            DecodeError::Checksum { len, .. } => 4 + usize::from(*len),
            DecodeError::Length { .. } => 4,
        }
    }
}

/// What the decoder has seen, counted since it was made.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DecoderStats {
    /// Valid packets returned.
    pub frames: u64,
    /// Bytes that were not part of a valid packet: garbage before a header, stray `FF`s and the
    /// `FF FF` of bad headers.
    pub skipped_bytes: u64,
    /// Packets with a wrong checksum.
    pub checksum_errors: u64,
    /// Headers with `LEN < 2`.
    pub length_errors: u64,
    /// Bytes dropped because more than [`CAPACITY`] were pushed without pulling.
    pub overflowed_bytes: u64,
}

/// The streaming decoder (see the module doc).
#[derive(Debug, Clone, Default)]
pub struct Decoder {
    buf: Vec<u8>,
    stats: DecoderStats,
}

impl Decoder {
    /// An empty decoder.
    #[must_use]
    pub fn new() -> Decoder {
        Decoder {
            buf: Vec::with_capacity(CAPACITY),
            stats: DecoderStats::default(),
        }
    }

    /// Adds received bytes. If more than [`CAPACITY`] would be held, the oldest are dropped.
    pub fn push(&mut self, bytes: &[u8]) {
        let total = self.buf.len() + bytes.len();
        if total > CAPACITY {
            let excess = total - CAPACITY;
            self.stats.overflowed_bytes += excess as u64;
            if excess >= self.buf.len() {
                self.buf.clear();
                let from = bytes.len() - CAPACITY;
                self.buf.extend_from_slice(&bytes[from..]);
                return;
            }
            self.buf.drain(..excess);
        }
        self.buf.extend_from_slice(bytes);
    }

    /// The next packet, a bad header, or `None` when more bytes are needed.
    pub fn pull(&mut self) -> Option<Result<Frame, DecodeError>> {
        loop {
            self.skip_to_header();
            let &[_, _, id, ref rest @ ..] = self.buf.as_slice() else {
                return None;
            };
            if id == 0xFF {
                self.discard(1);
                continue;
            }
            let &[len, ..] = rest else {
                return None;
            };
            if len < 2 {
                self.stats.length_errors += 1;
                self.discard(2);
                return Some(Err(DecodeError::Length { id, len }));
            }
            let total = 4 + usize::from(len);
            let packet = self.buf.get(..total)?;
            let (code, params, found) = match packet {
                [_, _, _, _, code, params @ .., found] => (*code, params, *found),
                _ => return None,
            };
            let expected = checksum(id, len, code, params);
            if found != expected {
                self.stats.checksum_errors += 1;
                self.discard(2);
                return Some(Err(DecodeError::Checksum {
                    id,
                    len,
                    expected,
                    found,
                }));
            }
            let frame = Frame {
                id,
                code,
                params: params.to_vec(),
            };
            self.buf.drain(..total);
            self.stats.frames += 1;
            return Some(Ok(frame));
        }
    }

    /// Bytes held, waiting for the rest of a packet (tests).
    #[cfg(test)]
    #[must_use]
    pub fn buffered(&self) -> usize {
        self.buf.len()
    }

    /// The counts so far.
    #[must_use]
    pub fn stats(&self) -> DecoderStats {
        self.stats
    }

    /// Forgets the bytes held (the counts stay).
    pub fn clear(&mut self) {
        self.buf.clear();
    }

    /// Drops bytes up to the next `FF FF`; a lone trailing `FF` is kept.
    fn skip_to_header(&mut self) {
        let start = self
            .buf
            .windows(2)
            .position(|w| w == [0xFF, 0xFF])
            .unwrap_or_else(|| {
                let keep = usize::from(self.buf.last() == Some(&0xFF));
                self.buf.len() - keep
            });
        self.discard(start);
    }

    fn discard(&mut self, n: usize) {
        let n = n.min(self.buf.len());
        self.stats.skipped_bytes += n as u64;
        self.buf.drain(..n);
    }
}
