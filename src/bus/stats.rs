//! What the host saw of the bus: bytes, timings, timeouts, retries, counted since connect. The
//! robot backend counts them; the viewer and the run summary show them.

use serde::Serialize;

/// The bus as the robot backend saw it, counted since connect.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct BusStats {
    /// Control ticks exchanged (ramp included).
    pub ticks: u64,
    pub bytes_written: u64,
    pub bytes_read: u64,
    /// Bytes written and read in the last tick.
    pub tick_bytes: u64,
    /// Wall time of the last tick's exchanges (SYNC_WRITE, BULK_READ, retries), µs.
    pub tick_us: f64,
    /// The longest tick so far, µs.
    pub max_tick_us: f64,
    /// Answers that did not come in time.
    pub timeouts: u64,
    /// Answers with a bad checksum or the wrong number of data bytes.
    pub checksum_errors: u64,
    /// Status packets with an error bit set (overload, overheating, voltage, …).
    pub error_reports: u64,
    /// Retries made, and how many of them succeeded.
    pub retries: u64,
    pub retries_ok: u64,
    /// Device reads that still failed after the retries (the tick went on with the last data).
    pub lost: u64,
    /// Bytes that were no expected answer.
    pub stray_bytes: u64,
}
