//! Faults the emulator injects, and their text form (for `capwalk emulate --faults …`, configs
//! and tests).
//!
//! Syntax: comma-separated items, spaces around items ignored; `""` or `none` is no fault. Times
//! are seconds of the emulator's own clock (see [`super::Emulator::advance`]), probabilities are
//! per answer, `0..=1`.
//!
//! | item | effect |
//! |---|---|
//! | `timeout:P` | each status packet is dropped with probability P (the host times out) |
//! | `checksum:P` | each status packet's checksum is corrupted with probability P |
//! | `overload@ID:T` | from T on, device ID sets the overload bit in every status |
//! | `overheating@ID:T` | the same with the overheating bit |
//! | `voltage@ID:T` | the same with the input voltage bit |
//! | `dead@ID:T` | from T on, device ID never answers |
//! | `fsr_dead@ID:T` | `dead@ID:T` for an FSR board; ID must be 111 or 112 |
//! | `unplug:T` | at T the cable is pulled: nothing answers and the serving side closes |
//!
//! Example: `timeout:0.01,checksum:0.01,overload@5:2.0,fsr_dead@112:3.0,unplug:10.0`.
//! IDs must be on the emulated bus (1..=20, 111, 112, 200). An MX-28 whose error bit is in its
//! SHUTDOWN register (overload and overheating by default) also turns its torque off.

use std::fmt;
use std::str::FromStr;

use thiserror::Error;

use super::super::protocol::ErrorBits;
use super::super::table::id;

/// A malformed fault item.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[error("fault `{item}`: {reason}")]
pub struct FaultSpecError {
    /// The item as written.
    pub item: String,
    pub reason: String,
}

/// A device that reports an error bit from a time on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErrorFault {
    pub id: u8,
    pub error: ErrorBits,
    /// Emulator time it starts, s.
    pub from_s: f64,
}

/// A device that stops answering from a time on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeadFault {
    pub id: u8,
    /// Emulator time it starts, s.
    pub from_s: f64,
}

/// Every fault to inject (see the module doc). `Faults::default()` is none.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Faults {
    /// Probability that a status packet is dropped, 0..=1.
    pub timeout_probability: f64,
    /// Probability that a status packet's checksum is corrupted, 0..=1.
    pub checksum_probability: f64,
    pub errors: Vec<ErrorFault>,
    pub dead: Vec<DeadFault>,
    /// Emulator time the cable is pulled, s.
    pub unplug_at_s: Option<f64>,
}

/// The error-bit faults by name.
const ERROR_NAMES: [(&str, ErrorBits); 3] = [
    ("overload", ErrorBits::OVERLOAD),
    ("overheating", ErrorBits::OVERHEATING),
    ("voltage", ErrorBits::INPUT_VOLTAGE),
];

impl Faults {
    /// No fault.
    #[must_use]
    pub fn none() -> Faults {
        Faults::default()
    }

    /// Reads the text form (module doc).
    ///
    /// # Errors
    /// [`FaultSpecError`] naming the first bad item.
    pub fn parse(spec: &str) -> Result<Faults, FaultSpecError> {
        let mut faults = Faults::default();
        let trimmed = spec.trim();
        if trimmed.is_empty() || trimmed == "none" {
            return Ok(faults);
        }
        let mut seen_timeout = false;
        let mut seen_checksum = false;
        for raw in trimmed.split(',') {
            let item = raw.trim();
            let fail = |reason: String| FaultSpecError {
                item: item.to_string(),
                reason,
            };
            let (head, value) = item
                .rsplit_once(':')
                .ok_or_else(|| fail("expected `name:value` or `name@ID:time`".into()))?;
            let (name, device) = match head.split_once('@') {
                Some((name, device)) => (name, Some(device)),
                None => (head, None),
            };
            match (name, device) {
                ("timeout", None) => {
                    if std::mem::replace(&mut seen_timeout, true) {
                        return Err(fail("timeout given twice".into()));
                    }
                    faults.timeout_probability = probability(value).map_err(fail)?;
                }
                ("checksum", None) => {
                    if std::mem::replace(&mut seen_checksum, true) {
                        return Err(fail("checksum given twice".into()));
                    }
                    faults.checksum_probability = probability(value).map_err(fail)?;
                }
                ("unplug", None) => {
                    if faults.unplug_at_s.is_some() {
                        return Err(fail("unplug given twice".into()));
                    }
                    faults.unplug_at_s = Some(time(value).map_err(fail)?);
                }
                ("dead" | "fsr_dead", Some(device)) => {
                    let id = device_id(device).map_err(fail)?;
                    if name == "fsr_dead" && id != id::FSR_LEFT && id != id::FSR_RIGHT {
                        return Err(fail(format!(
                            "ID {id} is not an FSR board ({} or {})",
                            id::FSR_RIGHT,
                            id::FSR_LEFT
                        )));
                    }
                    if faults.dead.iter().any(|d| d.id == id) {
                        return Err(fail(format!("device {id} is already dead")));
                    }
                    let from_s = time(value).map_err(fail)?;
                    faults.dead.push(DeadFault { id, from_s });
                }
                ("timeout" | "checksum" | "unplug", Some(_)) => {
                    return Err(fail(format!("`{name}` takes no device: `{name}:value`")));
                }
                (name, Some(device)) => {
                    let error = ERROR_NAMES
                        .iter()
                        .find(|(n, _)| *n == name)
                        .map(|(_, bit)| *bit)
                        .ok_or_else(|| fail(unknown(name)))?;
                    let id = device_id(device).map_err(fail)?;
                    if faults.errors.iter().any(|e| e.id == id && e.error == error) {
                        return Err(fail(format!("{name} of device {id} given twice")));
                    }
                    let from_s = time(value).map_err(fail)?;
                    faults.errors.push(ErrorFault { id, error, from_s });
                }
                (name, None) => {
                    return Err(fail(
                        if ERROR_NAMES.iter().any(|(n, _)| *n == name)
                            || name == "dead"
                            || name == "fsr_dead"
                        {
                            format!("`{name}` needs a device: `{name}@ID:time`")
                        } else {
                            unknown(name)
                        },
                    ));
                }
            }
        }
        Ok(faults)
    }

    /// No fault at all.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        *self == Faults::default()
    }

    /// The error bits device `id` reports at time `t_s`.
    #[must_use]
    pub fn error_bits(&self, id: u8, t_s: f64) -> ErrorBits {
        self.errors
            .iter()
            .filter(|e| e.id == id && t_s >= e.from_s)
            .fold(ErrorBits::empty(), |acc, e| acc | e.error)
    }

    /// Device `id` has stopped answering at time `t_s`.
    #[must_use]
    pub fn is_dead(&self, id: u8, t_s: f64) -> bool {
        self.dead.iter().any(|d| d.id == id && t_s >= d.from_s)
    }

    /// The cable is out at time `t_s`.
    #[must_use]
    pub fn is_unplugged(&self, t_s: f64) -> bool {
        self.unplug_at_s.is_some_and(|t| t_s >= t)
    }
}

fn unknown(name: &str) -> String {
    format!(
        "unknown fault `{name}` (known: timeout, checksum, overload, overheating, voltage, dead, \
         fsr_dead, unplug)"
    )
}

fn number(text: &str, what: &str) -> Result<f64, String> {
    let v: f64 = text
        .trim()
        .parse()
        .map_err(|_| format!("`{text}` is not a {what}"))?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(format!("`{text}` is not a finite {what}"))
    }
}

fn probability(text: &str) -> Result<f64, String> {
    let p = number(text, "probability")?;
    if (0.0..=1.0).contains(&p) {
        Ok(p)
    } else {
        Err(format!("probability {p} is outside 0..=1"))
    }
}

fn time(text: &str) -> Result<f64, String> {
    let t = number(text, "time in s")?;
    if t >= 0.0 {
        Ok(t)
    } else {
        Err(format!("time {t} s is negative"))
    }
}

fn device_id(text: &str) -> Result<u8, String> {
    let id: u8 = text
        .trim()
        .parse()
        .map_err(|_| format!("`{text}` is not a device ID"))?;
    if id::SERVOS.contains(&id) || [id::FSR_LEFT, id::FSR_RIGHT, id::CM730].contains(&id) {
        Ok(id)
    } else {
        Err(format!(
            "no device with ID {id} on the emulated bus (1..=20, 111, 112, 200)"
        ))
    }
}

impl FromStr for Faults {
    type Err = FaultSpecError;

    fn from_str(s: &str) -> Result<Faults, FaultSpecError> {
        Faults::parse(s)
    }
}

impl fmt::Display for Faults {
    /// The canonical text form: `none`, or the items in the order timeout, checksum, error bits,
    /// dead devices, unplug (`dead@` for every dead device). Parsing it gives the same faults.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut items = Vec::new();
        if self.timeout_probability > 0.0 {
            items.push(format!("timeout:{}", self.timeout_probability));
        }
        if self.checksum_probability > 0.0 {
            items.push(format!("checksum:{}", self.checksum_probability));
        }
        for e in &self.errors {
            for (name, bit) in ERROR_NAMES {
                if e.error.contains(bit) {
                    items.push(format!("{name}@{}:{}", e.id, e.from_s));
                }
            }
        }
        for d in &self.dead {
            items.push(format!("dead@{}:{}", d.id, d.from_s));
        }
        if let Some(t) = self.unplug_at_s {
            items.push(format!("unplug:{t}"));
        }
        if items.is_empty() {
            f.write_str("none")
        } else {
            f.write_str(&items.join(","))
        }
    }
}
