//! The host's side of the bus: instructions out, the status packets they ask for back, within a
//! deadline. No policy here (retries, thresholds: [`crate::backend::robot`]); only what one
//! exchange did, and a port that is gone told apart from a reply that did not come.
//!
//! Timing: an exchange's deadline is the wire time at 1 Mbps of the request and of every expected
//! answer (10 µs per byte, darwin-op.md §2.7) plus a margin for the USB adapter's latency (the
//! framework allows `byte_time·len + 5 ms`, §2.5). Devices answer in the order asked (§2.7
//! BULK_READ), so once a later device has answered, an earlier one that has not never will: the
//! exchange stops waiting for it.
//!
//! In a BULK_READ each device waits for the status packet of the one before it (e-manual): a
//! device that does not answer (absent, dead, its answer lost) silences every device after it.
//! So when the answers of a BULK_READ stop, and the next one has not begun within its own wire
//! time plus the margin, that device is taken as silent and the exchange asks the devices after
//! it again, in a BULK_READ of the rest (the same blocks), within the same deadline: one silent
//! device costs its margin, not the answers of the others. Its slot stays open meanwhile: an
//! answer that was only late still fills it if it comes.

use std::io::{self, Read, Write};
use std::time::{Duration, Instant};

use serialport::{ClearBuffer, SerialPort, TTYPort};
use thiserror::Error;

use super::decoder::{DecodeError, Decoder};
use super::protocol::{
    BYTE_TIME_US_1MBPS, BulkReadItem, EncodeError, Instruction, OVERHEAD_BYTES, StatusPacket,
};

/// A byte stream to the bus: a serial port, or anything that reads and writes like one.
pub trait BusPort: Read + Write {
    /// How long one `read` may wait for the first byte, or one `write` for room in the output
    /// buffer. Ports that cannot change it keep their own (an exchange then overruns its
    /// deadline by at most that much).
    fn set_io_timeout(&mut self, timeout: Duration) -> io::Result<()> {
        let _ = timeout;
        Ok(())
    }

    /// Drops bytes received but not read yet (a late answer of an earlier exchange).
    fn discard_input(&mut self) -> io::Result<()> {
        Ok(())
    }

    /// The port's name for messages (`/dev/ttyUSB0`).
    fn port_name(&self) -> String {
        "the serial port".into()
    }

    /// Waits until everything written has left ([`Write::flush`]).
    fn drain(&mut self) -> io::Result<()> {
        self.flush()
    }
}

/// serialport 4.10's `flush` (`tcdrain`) reports every failure as `Other("flush failed")` and
/// drops the errno, so a pty or USB adapter that went away mid-flush (EIO) would not read as
/// gone: the errno `tcdrain` just set is still the thread's, so take it from there.
fn serial_drain(result: io::Result<()>) -> io::Result<()> {
    result.map_err(|e| {
        let os = io::Error::last_os_error();
        if e.raw_os_error().is_none() && os.raw_os_error().is_some_and(|n| n != 0) {
            os
        } else {
            e
        }
    })
}

impl BusPort for Box<dyn SerialPort> {
    fn set_io_timeout(&mut self, timeout: Duration) -> io::Result<()> {
        self.set_timeout(timeout).map_err(io::Error::from)
    }

    fn discard_input(&mut self) -> io::Result<()> {
        self.clear(ClearBuffer::Input).map_err(io::Error::from)
    }

    fn port_name(&self) -> String {
        self.name().unwrap_or_else(|| "the serial port".into())
    }

    fn drain(&mut self) -> io::Result<()> {
        serial_drain(self.flush())
    }
}

impl BusPort for TTYPort {
    fn set_io_timeout(&mut self, timeout: Duration) -> io::Result<()> {
        self.set_timeout(timeout).map_err(io::Error::from)
    }

    fn discard_input(&mut self) -> io::Result<()> {
        self.clear(ClearBuffer::Input).map_err(io::Error::from)
    }

    fn port_name(&self) -> String {
        self.name().unwrap_or_else(|| "the pseudo-terminal".into())
    }

    fn drain(&mut self) -> io::Result<()> {
        serial_drain(self.flush())
    }
}

/// The port failed: nothing more can be said on this bus.
#[derive(Debug, Error)]
pub enum LinkError {
    /// End of file, hang-up, `ENXIO`, `EIO`, `ENODEV`, broken pipe: the USB adapter is gone.
    #[error("{port} is gone ({source}): the USB cable was pulled or the adapter died")]
    Gone { port: String, source: io::Error },
    #[error("{port}: {source}")]
    Io { port: String, source: io::Error },
    #[error("cannot encode the instruction: {0}")]
    Encode(#[from] EncodeError),
}

/// How much longer than its wire time a write may take before the port counts as stuck.
pub const WRITE_SLACK: Duration = Duration::from_millis(50);

/// Linux errno values that mean the device behind the file is gone.
const GONE_ERRNO: [i32; 3] = [
    5,  // EIO: a pty whose other end closed, a USB serial adapter being removed
    6,  // ENXIO: the device was removed
    19, // ENODEV
];

/// A read that found nothing yet (timeout, would block, interrupted): not an error of the port.
pub(crate) fn is_idle(e: &io::Error) -> bool {
    matches!(
        e.kind(),
        io::ErrorKind::TimedOut | io::ErrorKind::WouldBlock | io::ErrorKind::Interrupted
    )
}

fn is_gone(e: &io::Error) -> bool {
    matches!(
        e.kind(),
        io::ErrorKind::BrokenPipe
            | io::ErrorKind::NotConnected
            | io::ErrorKind::UnexpectedEof
            | io::ErrorKind::ConnectionReset
    ) || e.raw_os_error().is_some_and(|n| GONE_ERRNO.contains(&n))
}

/// An answer that did not come back usable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReplyFault {
    /// Nothing from this device before the deadline (or after a later device answered).
    Timeout,
    /// A packet from this device whose checksum was wrong.
    Checksum,
}

impl ReplyFault {
    /// For messages.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            ReplyFault::Timeout => "timeout",
            ReplyFault::Checksum => "checksum error",
        }
    }
}

/// An answer an exchange waits for: a status packet from `id` with `params` data bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Expect {
    pub id: u8,
    pub params: usize,
}

/// What one exchange did.
#[derive(Debug, Clone, PartialEq)]
pub struct Exchange {
    /// One per [`Expect`], in order. A packet with the wrong number of data bytes is returned as
    /// it came: the caller checks the data.
    pub replies: Vec<Result<StatusPacket, ReplyFault>>,
    pub bytes_written: usize,
    pub bytes_read: usize,
    /// From the first byte written to the last answer (or the deadline).
    pub elapsed: Duration,
    /// Bytes that were no expected answer (garbage, strays, a malformed header).
    pub stray_bytes: usize,
}

/// The host end of the bus.
pub struct Host<P: BusPort> {
    port: P,
    decoder: Decoder,
    /// Added to every exchange's wire time.
    margin: Duration,
    name: String,
}

/// Wire time of `bytes` at 1 Mbps.
#[must_use]
pub fn wire_time(bytes: usize) -> Duration {
    Duration::from_secs_f64(bytes as f64 * BYTE_TIME_US_1MBPS * 1e-6)
}

impl<P: BusPort> Host<P> {
    /// A host on `port`, allowing `margin` beyond the wire time for every exchange.
    pub fn new(port: P, margin: Duration) -> Host<P> {
        let name = port.port_name();
        Host {
            port,
            decoder: Decoder::new(),
            margin,
            name,
        }
    }

    /// The port's name.
    #[must_use]
    pub fn port_name(&self) -> &str {
        &self.name
    }
    /// The port (tests, and closing it).
    pub fn into_port(self) -> P {
        self.port
    }

    fn fail(&self, source: io::Error) -> LinkError {
        let port = self.name.clone();
        if is_gone(&source) {
            LinkError::Gone { port, source }
        } else {
            LinkError::Io { port, source }
        }
    }

    /// Sends `instructions` back to back (one write) and waits for `expect`, at most until
    /// `limit` if given (else the wire time plus the margin).
    ///
    /// # Errors
    /// [`LinkError`] if the port fails or is gone; missing or bad answers are not errors (they
    /// are in [`Exchange::replies`]).
    pub fn exchange(
        &mut self,
        instructions: &[&Instruction],
        expect: &[Expect],
        limit: Option<Instant>,
    ) -> Result<Exchange, LinkError> {
        self.exchange_with(instructions, expect, Wait::Own { limit })
    }

    /// [`Host::exchange`], waiting for the answers until `until` or the wire time plus the
    /// margin, whichever is later: an answer that is only late is better waited for than asked
    /// again (asking again discards it).
    ///
    /// # Errors
    /// [`LinkError`] if the port fails or is gone.
    pub fn exchange_until(
        &mut self,
        instructions: &[&Instruction],
        expect: &[Expect],
        until: Instant,
    ) -> Result<Exchange, LinkError> {
        self.exchange_with(instructions, expect, Wait::AtLeastUntil(until))
    }

    fn exchange_with(
        &mut self,
        instructions: &[&Instruction],
        expect: &[Expect],
        wait: Wait,
    ) -> Result<Exchange, LinkError> {
        let mut bytes = Vec::new();
        for i in instructions {
            bytes.extend_from_slice(&i.encode()?);
        }
        let chain = bulk_chain(instructions, expect);
        let answer_bytes: usize = expect.iter().map(|e| OVERHEAD_BYTES + e.params).sum();
        // A late answer of an earlier exchange must not pass for this one's.
        self.port.discard_input().map_err(|e| self.fail(e))?;
        self.decoder.clear();
        let skipped_before = self.decoder.stats().skipped_bytes;
        let start = Instant::now();
        let own = start + wire_time(bytes.len() + answer_bytes) + self.margin;
        let mut deadline = wait.deadline(own);
        self.write(&bytes)?;
        let mut bytes_written = bytes.len();
        // From when the next answer is due to begin: the end of the request on the wire, then
        // the last byte received.
        let mut quiet_since = Instant::now().max(start + wire_time(bytes.len()));
        let mut replies: Vec<Option<Result<StatusPacket, ReplyFault>>> = vec![None; expect.len()];
        let mut next = 0usize;
        let mut bytes_read = 0usize;
        let mut stray_bytes = 0usize;
        let mut buf = [0u8; 512];
        while next < expect.len() {
            let now = Instant::now();
            let mut wait_until = deadline;
            if let Some(items) = chain {
                let silent_at =
                    quiet_since + wire_time(OVERHEAD_BYTES + expect[next].params) + self.margin;
                if now >= silent_at {
                    // The device at `next` is silent, and so are the ones after it (module doc).
                    if next + 1 >= expect.len() {
                        break;
                    }
                    let rest = Instruction::BulkRead(items[next + 1..].to_vec()).encode()?;
                    let rest_answers: usize = expect[next + 1..]
                        .iter()
                        .map(|e| OVERHEAD_BYTES + e.params)
                        .sum();
                    deadline = wait.extend(
                        deadline,
                        now + wire_time(rest.len() + rest_answers) + self.margin,
                    );
                    if now >= deadline {
                        break;
                    }
                    self.write(&rest)?;
                    bytes_written += rest.len();
                    quiet_since = Instant::now().max(now + wire_time(rest.len()));
                    next += 1;
                    continue;
                }
                // A chain still answering may take longer than the first estimate: each silent
                // device costs its margin (a caller's limit still applies).
                deadline = wait.extend(deadline, silent_at);
                wait_until = deadline.min(silent_at);
            }
            if now >= deadline {
                break;
            }
            self.port
                .set_io_timeout(wait_until - now)
                .map_err(|e| self.fail(e))?;
            let n = match self.port.read(&mut buf) {
                Ok(0) => {
                    return Err(
                        self.fail(io::Error::new(io::ErrorKind::UnexpectedEof, "end of file"))
                    );
                }
                Ok(n) => n,
                Err(e) if is_idle(&e) => continue,
                Err(e) => return Err(self.fail(e)),
            };
            bytes_read += n;
            quiet_since = Instant::now();
            self.decoder.push(&buf[..n]);
            while let Some(decoded) = self.decoder.pull() {
                let (id, result, len) = match decoded {
                    Ok(frame) => {
                        let len = frame.wire_len();
                        (frame.id, Ok(StatusPacket::from(frame)), len)
                    }
                    Err(e @ DecodeError::Checksum { .. }) => {
                        (e.id(), Err(ReplyFault::Checksum), e.wire_len())
                    }
                    Err(e @ DecodeError::Length { .. }) => {
                        stray_bytes += e.wire_len();
                        continue;
                    }
                };
                // Answers come in the order asked: the first open slot of this ID (one passed
                // over as silent stays open for a late answer).
                match (0..expect.len()).find(|&k| replies[k].is_none() && expect[k].id == id) {
                    Some(k) => {
                        replies[k] = Some(result);
                        next = next.max(k + 1);
                    }
                    None => stray_bytes += len,
                }
            }
        }
        let skipped = self.decoder.stats().skipped_bytes - skipped_before;
        let skipped = usize::try_from(skipped).unwrap_or(usize::MAX);
        Ok(Exchange {
            replies: replies
                .into_iter()
                .map(|r| r.unwrap_or(Err(ReplyFault::Timeout)))
                .collect(),
            bytes_written,
            bytes_read,
            elapsed: start.elapsed(),
            stray_bytes: stray_bytes + skipped,
        })
    }

    /// Writes `bytes`, allowing their wire time plus [`WRITE_SLACK`] (a port that takes longer is
    /// stuck: an error, not a fault to retry).
    fn write(&mut self, bytes: &[u8]) -> Result<(), LinkError> {
        let timeout = wire_time(bytes.len()) + WRITE_SLACK.max(self.margin);
        self.port
            .set_io_timeout(timeout)
            .and_then(|()| self.port.write_all(bytes))
            .and_then(|()| self.port.drain())
            .map_err(|e| self.fail(e))
    }

    /// Sends instructions nobody answers (SYNC_WRITE, broadcasts).
    ///
    /// # Errors
    /// [`LinkError`] if the port fails or is gone.
    pub fn send(&mut self, instructions: &[&Instruction]) -> Result<usize, LinkError> {
        let mut bytes = Vec::new();
        for i in instructions {
            bytes.extend_from_slice(&i.encode()?);
        }
        self.write(&bytes)?;
        Ok(bytes.len())
    }

    /// One instruction answered by one device, `params` data bytes expected.
    ///
    /// # Errors
    /// [`LinkError`] if the port fails or is gone.
    pub fn request(
        &mut self,
        instruction: &Instruction,
        params: usize,
    ) -> Result<Result<StatusPacket, ReplyFault>, LinkError> {
        let expect = [Expect {
            id: instruction.id(),
            params,
        }];
        let mut x = self.exchange(&[instruction], &expect, None)?;
        Ok(x.replies.pop().unwrap_or(Err(ReplyFault::Timeout)))
    }
}

/// How long an exchange waits for its answers.
#[derive(Debug, Clone, Copy)]
enum Wait {
    /// The wire time plus the margin, never past `limit`; a BULK_READ's chain extends it for
    /// each silent device (module doc).
    Own { limit: Option<Instant> },
    /// At least until then (or the wire time plus the margin if later), never extended.
    AtLeastUntil(Instant),
}

impl Wait {
    fn deadline(self, own: Instant) -> Instant {
        match self {
            Wait::Own { limit } => limit.map_or(own, |l| l.min(own)),
            Wait::AtLeastUntil(until) => until.max(own),
        }
    }

    /// `deadline` pushed to `to` where allowed.
    fn extend(self, deadline: Instant, to: Instant) -> Instant {
        match self {
            Wait::Own { .. } => deadline.max(self.deadline(to)),
            Wait::AtLeastUntil(_) => deadline,
        }
    }
}

/// The blocks of the BULK_READ that `instructions` end with, if `expect` is exactly its answers
/// in order (the exchange can then ask the rest again, module doc).
fn bulk_chain<'a>(
    instructions: &[&'a Instruction],
    expect: &[Expect],
) -> Option<&'a [BulkReadItem]> {
    match instructions.last() {
        Some(Instruction::BulkRead(items))
            if items.len() == expect.len()
                && items
                    .iter()
                    .zip(expect)
                    .all(|(i, e)| i.id == e.id && usize::from(i.length) == e.params) =>
        {
            Some(items.as_slice())
        }
        _ => None,
    }
}

#[cfg(test)]
mod drain_tests {
    use super::*;

    #[test]
    fn a_flush_failure_without_an_errno_takes_the_one_the_call_left() {
        // Any failing call leaves its errno for the thread, as tcdrain does inside flush.
        assert!(std::fs::File::open("/nonexistent/capwalk").is_err());
        let e = serial_drain(Err(io::Error::other("flush failed"))).unwrap_err();
        assert_eq!(e.raw_os_error(), Some(2), "{e}"); // ENOENT
        // An error that has its errno keeps it.
        let e = serial_drain(Err(io::Error::from_raw_os_error(5))).unwrap_err();
        assert!(is_gone(&e));
    }
}
