//! Serving an [`Emulator`] on one end of a pseudo-terminal, so a host driver talks to it as it
//! would to the CM-730's `/dev/ttyUSB0`.
//!
//! Byte timing at 1 Mbps (10 µs per byte, darwin-op.md §2.7), simplified: a pty delivers a
//! request at once, so the emulator takes the moment it read the bytes as the moment the request
//! started on the wire, unless the bus was still busy then with an earlier request or answer:
//! the server keeps the time the bus is busy until across reads, so requests written
//! separately but back to back queue up as on the half-duplex wire. Requests and answers then
//! follow one another: each answer is written when its last byte would have arrived, that is
//! after the request's bytes, the device's return delay and its own bytes (and after every
//! earlier request and answer still on the wire). Answers are never early; they can be late by
//! the scheduler's wake-up time.
//!
//! When the [`Faults`](super::Faults) pull the cable, [`serve_with`] returns and the port is dropped:
//! the host sees its end hang up, like a USB adapter that was unplugged.
//!
//! Two ways to run, [`ServeOptions::real_time`]:
//!
//! - **Real time** (`capwalk emulate`'s default): the emulator's clock is the wall clock since
//!   serving began (set before every request and at every poll), and a [`Plant`] behind the
//!   emulator runs on its own thread, one control period per period of wall time whether or not
//!   anyone writes: period k covers `[k·T, (k+1)·T)`; the servo drives in force at `k·T`
//!   ([`Emulator::drive_ticks`]) drive it, and its sensors, speeds and loads become the
//!   registers at `(k+1)·T` (sample and hold: a read at time t reports the robot at the last
//!   period boundary). Any client can poll. A plant slower than real time falls behind: its
//!   periods then run back to back to catch up, and once it is more than
//!   [`MAX_LAG_PERIODS`] periods behind, the backlog is dropped (the simulated world runs
//!   slower than the wall clock); both are counted in [`Emulator::plant_stats`], which
//!   `capwalk emulate` reports.
//! - **Lockstep**: the emulator's own clock ([`super::EmulatorOptions::tick_period_s`] per
//!   SYNC_WRITE), and a plant in lockstep with the host: the goals of each SYNC_WRITE drive one
//!   control period of it, computed once the BULK_READ that follows has been answered (or when
//!   the next SYNC_WRITE comes if none did), and its sensors become the devices' registers when
//!   the next SYNC_WRITE arrives. So every read of a tick (the BULK_READ and any retry) reports
//!   the robot as it was when the tick began, before the goals just written act, as on the real
//!   bus where they have had no time to; the plant's computing time falls between two ticks
//!   instead of delaying an answer; and a retried answer carries the same data as the lost one.
//!   While the host sends no SYNC_WRITE the simulated world stands still: for hosts that run
//!   faster than real time (`capwalk run --fast`) and reproducible tests.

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
use super::{Emulator, PlantState, Reply, starts_tick};
use crate::model::Joints;

/// A robot behind the emulator (module doc), e.g. the rapier3d simulator.
pub trait Plant: Send {
    /// What it reports now.
    fn state(&self) -> PlantState;

    /// The control period one [`Plant::step`] covers, s.
    fn period_s(&self) -> f64;

    /// One control period with the servos driven to `drive`, ticks; what it reports at its end.
    ///
    /// # Errors
    /// The plant cannot go on (the message says why); serving ends.
    fn step(&mut self, drive: &Joints<u16>) -> Result<PlantState, String>;
}

/// In real time, a plant more than this many periods behind the wall clock drops the backlog
/// instead of catching up (module doc).
pub const MAX_LAG_PERIODS: u32 = 5;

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
    /// Real time (the wall clock, a free-running plant) rather than lockstep (module doc). The
    /// emulator should then have no [`super::EmulatorOptions::tick_period_s`]: the wall clock
    /// is its clock.
    pub real_time: bool,
}

impl Default for ServeOptions {
    /// 1 Mbps, 5 ms poll, lockstep.
    fn default() -> ServeOptions {
        ServeOptions {
            byte_time: Duration::from_micros(10),
            poll: Duration::from_millis(5),
            real_time: false,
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

/// One control period of the plant with the emulator's servo drives; what it reports at its end.
fn step_plant(plant: &mut dyn Plant, emulator: &Mutex<Emulator>) -> Result<PlantState, ServeError> {
    let drive = lock(emulator).drive_ticks();
    plant.step(&drive).map_err(ServeError::Plant)
}

/// Answers requests read from `port` until `stop` is set, the cable is pulled or the other end
/// closes, with `plant` (if any) behind the emulator, in real time or lockstep
/// ([`ServeOptions::real_time`]); module doc for the timing. `port` is dropped on return.
///
/// # Errors
/// The port failed, or the plant could not go on.
pub fn serve_with(
    port: TTYPort,
    emulator: &Mutex<Emulator>,
    plant: Option<&mut dyn Plant>,
    stop: &AtomicBool,
    options: &ServeOptions,
) -> Result<ServeEnd, ServeError> {
    let epoch = Instant::now();
    if let Some(p) = plant.as_deref() {
        lock(emulator).set_plant_state(&p.state());
    }
    let clock = options.real_time.then_some(epoch);
    match plant {
        Some(p) if options.real_time => {
            let failed: Mutex<Option<String>> = Mutex::new(None);
            let done = AtomicBool::new(false);
            let (failed_ref, done_ref, poll) = (&failed, &done, options.poll);
            thread::scope(|scope| {
                let runner = thread::Builder::new()
                    .name("bus-plant".into())
                    .spawn_scoped(scope, move || {
                        let result = free_run(p, emulator, epoch, stop, done_ref, poll);
                        if let Err(e) = result {
                            *failed_ref.lock().unwrap_or_else(PoisonError::into_inner) = Some(e);
                        }
                    })?;
                let end = serve_loop(port, emulator, None, stop, options, clock, Some(&failed));
                done.store(true, Ordering::Release);
                let joined = runner.join();
                let failure = failed.lock().unwrap_or_else(PoisonError::into_inner).take();
                match (end, joined, failure) {
                    (_, Err(_), _) => Err(ServeError::Panicked),
                    (Ok(_), Ok(()), Some(e)) => Err(ServeError::Plant(e)),
                    (end, Ok(()), _) => end,
                }
            })
        }
        lockstep => serve_loop(port, emulator, lockstep, stop, options, clock, None),
    }
}

/// Runs `plant` one period per period of wall time since `epoch` until `stop` or `done`
/// (module doc: real time).
fn free_run(
    plant: &mut dyn Plant,
    emulator: &Mutex<Emulator>,
    epoch: Instant,
    stop: &AtomicBool,
    done: &AtomicBool,
    poll: Duration,
) -> Result<(), String> {
    let period_s = plant.period_s();
    let period = Duration::try_from_secs_f64(period_s)
        .ok()
        .filter(|p| !p.is_zero())
        .ok_or_else(|| format!("its control period {period_s} s is not a positive duration"))?;
    let max_lag = period.saturating_mul(MAX_LAG_PERIODS);
    let quit = || stop.load(Ordering::Acquire) || done.load(Ordering::Acquire);
    // When the period to run next starts on the wall clock.
    let mut start = epoch;
    while !quit() {
        let mut lag = Instant::now().saturating_duration_since(start);
        let mut dropped = 0u32;
        if lag > max_lag {
            // Whole periods behind: never run, the world slows down by them.
            let behind = (lag.as_secs_f64() / period_s).floor();
            dropped = if behind < f64::from(u32::MAX) {
                behind as u32
            } else {
                u32::MAX
            };
            start += period.saturating_mul(dropped);
            lag = Instant::now().saturating_duration_since(start);
        }
        let state = step_plant(plant, emulator).map_err(|e| match e {
            ServeError::Plant(text) => text,
            other => other.to_string(),
        })?;
        let end = start + period;
        // Sample and hold: the period's end is published when it comes.
        loop {
            if quit() {
                return Ok(());
            }
            let now = Instant::now();
            if now >= end {
                break;
            }
            thread::sleep((end - now).min(poll));
        }
        let mut e = lock(emulator);
        e.advance_to(epoch.elapsed().as_secs_f64());
        e.set_plant_state(&state);
        e.record_plant_period(lag.as_secs_f64(), period_s, u64::from(dropped));
        drop(e);
        start = end;
        if Instant::now() >= start {
            // Catching up: periods back to back, but let the serving thread answer in between.
            thread::yield_now();
        }
    }
    Ok(())
}

/// The serving loop of [`serve_with`]: `plant` in lockstep if given, the emulator's clock set
/// from `clock` (the wall clock's epoch) if given, ending with the plant's error if `failed`
/// holds one.
fn serve_loop(
    mut port: TTYPort,
    emulator: &Mutex<Emulator>,
    mut plant: Option<&mut dyn Plant>,
    stop: &AtomicBool,
    options: &ServeOptions,
    clock: Option<Instant>,
    failed: Option<&Mutex<Option<String>>>,
) -> Result<ServeEnd, ServeError> {
    port.set_timeout(options.poll)?;
    let now_s = || clock.map(|epoch| epoch.elapsed().as_secs_f64());
    // A SYNC_WRITE whose period the plant has not run yet.
    let mut pending = false;
    // What the plant reported at the end of the last period run, for the registers at the next
    // SYNC_WRITE.
    let mut next_state: Option<PlantState> = None;
    // Until when the bus carries bytes already sent or answered (the wire clock).
    let mut bus_free = Instant::now();
    let mut decoder = Decoder::new();
    let mut buf = [0u8; READ_CHUNK];
    loop {
        if stop.load(Ordering::Acquire) {
            return Ok(ServeEnd::Stopped);
        }
        if let Some(failed) = failed
            && let Some(e) = failed.lock().unwrap_or_else(PoisonError::into_inner).take()
        {
            return Err(ServeError::Plant(e));
        }
        {
            let mut e = lock(emulator);
            if let Some(t) = now_s() {
                e.advance_to(t);
            }
            if e.is_unplugged() {
                return Ok(ServeEnd::Unplugged);
            }
        }
        let n = match port.read(&mut buf) {
            Ok(0) => return Ok(ServeEnd::HostClosed),
            Ok(n) => n,
            Err(e) if is_idle(&e) => continue,
            Err(e) if e.kind() == io::ErrorKind::BrokenPipe => return Ok(ServeEnd::HostClosed),
            Err(e) => return Err(e.into()),
        };
        let mut due = Instant::now().max(bus_free);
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
                    next_state = Some(step_plant(p, emulator)?);
                }
                if let Some(state) = next_state.take() {
                    lock(emulator).set_plant_state(&state);
                }
            }
            let (replies, unplugged) = {
                let mut e = lock(emulator);
                if let Some(t) = now_s() {
                    e.advance_to(t);
                }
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
                        next_state = Some(step_plant(p, emulator)?);
                    }
                }
                _ => {}
            }
        }
        bus_free = due;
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
