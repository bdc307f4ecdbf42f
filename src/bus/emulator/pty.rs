//! Serving an [`Emulator`] on one end of a pseudo-terminal, so a host driver talks to it as it
//! would to the CM-730's `/dev/ttyUSB0`.
//!
//! Byte timing at 1 Mbps (10 µs per byte, darwin-op.md §2.7), simplified: a pty delivers a
//! request at once, so the emulator takes the moment it read the bytes as the moment the request
//! started on the wire. Requests and answers then follow one another on the half-duplex bus: each
//! answer is written when its last byte would have arrived, that is after the request's bytes,
//! the device's return delay and its own bytes (and after every earlier request and answer of the
//! same read). Answers are never early; they can be late by the scheduler's wake-up time.
//!
//! When the [`Faults`](super::Faults) pull the cable, [`serve_with`] returns and the port is dropped:
//! the host sees its end hang up, like a USB adapter that was unplugged.
//!
//! A [`Plant`] (a simulated robot) may sit behind the emulator, in lockstep with the host: the
//! goals of each SYNC_WRITE drive one control period of it, computed once the BULK_READ that
//! follows has been answered (or when the next SYNC_WRITE comes if none did), and its sensors
//! become the devices' registers when the next SYNC_WRITE arrives. So every read of a tick
//! (the BULK_READ and any retry) reports the robot as it was when the tick began, before the
//! goals just written act, as on the real bus where they have had no time to; the plant's
//! computing time falls between two ticks instead of delaying an answer; and a retried answer
//! carries the same data as the lost one. While the host is silent the simulated world stands
//! still.

use std::io::{self, Read, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::thread::{self, JoinHandle};
use std::time::{Duration, Instant};

use serialport::{SerialPort, TTYPort};
use thiserror::Error;

use super::super::decoder::{CAPACITY, Decoder};
use super::super::host::is_idle;
use super::super::protocol::{MAX_PACKET_BYTES, instruction};
use super::{Emulator, Reply, starts_tick};
use crate::model::Joints;
use crate::sensors::SensorFrame;

/// A robot behind the emulator (module doc), e.g. the rapier3d simulator.
pub trait Plant: Send {
    /// What its sensors read now.
    fn sensors(&self) -> SensorFrame;

    /// One control period with the servos driven to `goals`, ticks; the sensors at its end.
    ///
    /// # Errors
    /// The plant cannot go on (the message says why); serving ends.
    fn step(&mut self, goals: &Joints<u16>) -> Result<SensorFrame, String>;
}

/// Bytes read from the port at once; the decoder never overflows with it (pulled after each).
const READ_CHUNK: usize = 512;
const _: () = assert!(READ_CHUNK <= CAPACITY - MAX_PACKET_BYTES);

/// How [`serve_with`] runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ServeOptions {
    /// Wire time of one byte (10 µs at 1 Mbps; zero turns the timing model off).
    pub byte_time: Duration,
    /// How long one read waits before looking at the stop flag and the clock again.
    pub poll: Duration,
}

impl Default for ServeOptions {
    /// 1 Mbps, 5 ms poll.
    fn default() -> ServeOptions {
        ServeOptions {
            byte_time: Duration::from_micros(10),
            poll: Duration::from_millis(5),
        }
    }
}

/// Why [`serve_with`] returned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ServeEnd {
    /// The stop flag was set.
    Stopped,
    /// The cable-pull fault came due; the port has been closed.
    Unplugged,
    /// The other end of the pty was closed.
    HostClosed,
}

/// The port failed.
#[derive(Debug, Error)]
pub enum ServeError {
    #[error("emulator serial port: {0}")]
    Serial(#[from] serialport::Error),
    #[error("emulator serial port: {0}")]
    Io(#[from] io::Error),
    #[error("the emulator thread panicked")]
    Panicked,
    #[error("the robot behind the emulator: {0}")]
    Plant(String),
}

fn lock(emulator: &Mutex<Emulator>) -> MutexGuard<'_, Emulator> {
    // The emulator holds no invariant a panic half-way could break for the next caller.
    emulator.lock().unwrap_or_else(PoisonError::into_inner)
}

/// One control period of the plant with the emulator's goals; the sensors at its end.
fn step_plant(
    plant: &mut dyn Plant,
    emulator: &Mutex<Emulator>,
) -> Result<SensorFrame, ServeError> {
    let goals = lock(emulator).goal_ticks();
    plant.step(&goals).map_err(ServeError::Plant)
}

/// Answers requests read from `port` until `stop` is set, the cable is pulled or the other end
/// closes, with `plant` (if any) behind the emulator; module doc for the timing. `port` is dropped
/// on return.
///
/// # Errors
/// The port failed, or the plant could not go on.
pub fn serve_with(
    mut port: TTYPort,
    emulator: &Mutex<Emulator>,
    mut plant: Option<&mut dyn Plant>,
    stop: &AtomicBool,
    options: &ServeOptions,
) -> Result<ServeEnd, ServeError> {
    port.set_timeout(options.poll)?;
    if let Some(p) = plant.as_deref() {
        lock(emulator).set_sensors(&p.sensors());
    }
    // A SYNC_WRITE whose period the plant has not run yet.
    let mut pending = false;
    // The sensors at the end of the last period run, for the registers at the next SYNC_WRITE.
    let mut next_sensors: Option<SensorFrame> = None;
    let mut decoder = Decoder::new();
    let mut buf = [0u8; READ_CHUNK];
    loop {
        if stop.load(Ordering::Acquire) {
            return Ok(ServeEnd::Stopped);
        }
        if lock(emulator).is_unplugged() {
            return Ok(ServeEnd::Unplugged);
        }
        let n = match port.read(&mut buf) {
            Ok(0) => return Ok(ServeEnd::HostClosed),
            Ok(n) => n,
            Err(e) if is_idle(&e) => continue,
            Err(e) if e.kind() == io::ErrorKind::BrokenPipe => return Ok(ServeEnd::HostClosed),
            Err(e) => return Err(e.into()),
        };
        let mut due = Instant::now();
        decoder.push(&buf[..n]);
        while let Some(decoded) = decoder.pull() {
            let request_bytes = match &decoded {
                Ok(frame) => frame.wire_len(),
                Err(e) => e.wire_len(),
            };
            due += wire_time(options.byte_time, request_bytes);
            let code = decoded.as_ref().ok().map(|f| f.code);
            let tick = code.is_some_and(starts_tick);
            if tick && let Some(p) = plant.as_deref_mut() {
                if std::mem::take(&mut pending) {
                    next_sensors = Some(step_plant(p, emulator)?);
                }
                if let Some(frame) = next_sensors.take() {
                    lock(emulator).set_sensors(&frame);
                }
            }
            let (replies, unplugged) = {
                let mut e = lock(emulator);
                (e.handle_decoded(&decoded), e.is_unplugged())
            };
            if unplugged {
                return Ok(ServeEnd::Unplugged);
            }
            for reply in &replies {
                due += Duration::from_micros(u64::from(reply.return_delay_us))
                    + wire_time(options.byte_time, reply.bytes.len());
                if !send(&mut port, reply, due)? {
                    return Ok(ServeEnd::HostClosed);
                }
            }
            match code {
                _ if tick => pending = plant.is_some(),
                Some(instruction::BULK_READ) if std::mem::take(&mut pending) => {
                    if let Some(p) = plant.as_deref_mut() {
                        next_sensors = Some(step_plant(p, emulator)?);
                    }
                }
                _ => {}
            }
        }
    }
}

fn wire_time(byte_time: Duration, bytes: usize) -> Duration {
    byte_time.saturating_mul(u32::try_from(bytes).unwrap_or(u32::MAX))
}

/// Writes `reply` at `due`; `false` if the other end is gone. An answer the host does not read
/// within the write timeout is lost, as on a bus nobody listens to.
fn send(port: &mut TTYPort, reply: &Reply, due: Instant) -> Result<bool, ServeError> {
    let now = Instant::now();
    if due > now {
        thread::sleep(due - now);
    }
    match port.write_all(&reply.bytes) {
        Ok(()) => Ok(true),
        Err(e) if is_idle(&e) => Ok(true),
        Err(e) if e.kind() == io::ErrorKind::BrokenPipe => Ok(false),
        Err(e) => Err(e.into()),
    }
}

/// A pseudo-terminal whose host side has a path (`/dev/pts/N`) a driver can open, for
/// `capwalk emulate`.
///
/// Limitation: a host opening the path in serialport's default exclusive mode sets `TIOCEXCL`
/// on the terminal, and on a pty that flag outlives the host. serialport clears it when the host
/// closes its port normally (its `close` issues `TIOCNXCL`), so `capwalk run` can be run again and
/// again against one emulator; a host killed before it could close leaves it set, and without
/// root the next open then fails with "busy": restart the emulator.
#[derive(Debug)]
pub struct NamedPty {
    master: TTYPort,
    slave: TTYPort,
    path: String,
}

/// Opens a pseudo-terminal pair ([`TTYPort::pair`]); the emulator serves the master, the host
/// opens [`NamedPty::path`].
///
/// # Errors
/// No pty could be opened, or it has no name.
pub fn open_named_pty() -> Result<NamedPty, serialport::Error> {
    let (master, slave) = TTYPort::pair()?;
    let path = slave.name().ok_or_else(|| {
        serialport::Error::new(
            serialport::ErrorKind::Unknown,
            "the pseudo-terminal's host side has no name",
        )
    })?;
    Ok(NamedPty {
        master,
        slave,
        path,
    })
}

impl NamedPty {
    /// The path the host opens, e.g. `/dev/pts/3`.
    #[must_use]
    pub fn path(&self) -> &str {
        &self.path
    }
}

/// An emulator served on its own thread.
#[derive(Debug)]
pub struct EmulatorThread {
    emulator: Arc<Mutex<Emulator>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<Result<ServeEnd, ServeError>>>,
    /// For a named pty: the host side held open, so a host may close and reopen it.
    _host_side: Option<TTYPort>,
    path: Option<String>,
}

impl EmulatorThread {
    /// Serves `emulator` on `port` (the master of a [`TTYPort::pair`]; the host uses the other
    /// end, and closing it ends the thread with [`ServeEnd::HostClosed`]).
    ///
    /// # Errors
    /// The thread could not be started.
    pub fn spawn(
        port: TTYPort,
        emulator: Emulator,
        options: ServeOptions,
    ) -> io::Result<EmulatorThread> {
        Self::start(port, emulator, None, options, None, None)
    }

    /// Serves `emulator` on a named pty, with `plant` behind it if given; the host side stays
    /// open between connections, so the thread runs until stopped or unplugged.
    ///
    /// # Errors
    /// The thread could not be started.
    pub fn spawn_named(
        pty: NamedPty,
        emulator: Emulator,
        plant: Option<Box<dyn Plant>>,
        options: ServeOptions,
    ) -> io::Result<EmulatorThread> {
        Self::start(
            pty.master,
            emulator,
            plant,
            options,
            Some(pty.slave),
            Some(pty.path),
        )
    }

    fn start(
        port: TTYPort,
        emulator: Emulator,
        plant: Option<Box<dyn Plant>>,
        options: ServeOptions,
        host_side: Option<TTYPort>,
        path: Option<String>,
    ) -> io::Result<EmulatorThread> {
        let emulator = Arc::new(Mutex::new(emulator));
        let stop = Arc::new(AtomicBool::new(false));
        let thread = {
            let (emulator, stop) = (Arc::clone(&emulator), Arc::clone(&stop));
            thread::Builder::new()
                .name("bus-emulator".into())
                .spawn(move || {
                    let mut plant = plant;
                    let plant: Option<&mut dyn Plant> = match &mut plant {
                        Some(p) => Some(p.as_mut()),
                        None => None,
                    };
                    serve_with(port, &emulator, plant, &stop, &options)
                })?
        };
        Ok(EmulatorThread {
            emulator,
            stop,
            thread: Some(thread),
            _host_side: host_side,
            path,
        })
    }

    /// The host's path, for a named pty.
    #[must_use]
    pub fn path(&self) -> Option<&str> {
        self.path.as_deref()
    }

    /// Runs `f` on the emulator (between two requests).
    pub fn with_emulator<R>(&self, f: impl FnOnce(&mut Emulator) -> R) -> R {
        f(&mut lock(&self.emulator))
    }

    /// The serving thread has returned (unplugged, host closed, or an error).
    #[must_use]
    pub fn is_finished(&self) -> bool {
        self.thread.as_ref().is_none_or(JoinHandle::is_finished)
    }

    /// Stops serving (within one poll period) and says how it ended.
    ///
    /// # Errors
    /// The port failed, or the thread panicked.
    pub fn stop(mut self) -> Result<ServeEnd, ServeError> {
        self.stop.store(true, Ordering::Release);
        match self.thread.take() {
            Some(t) => t.join().map_err(|_| ServeError::Panicked)?,
            None => Ok(ServeEnd::Stopped),
        }
    }
}

impl Drop for EmulatorThread {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            // Dropping: how it ended is no longer anyone's question.
            let _ = t.join();
        }
    }
}
