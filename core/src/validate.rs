//! Checks of configuration values; each error names the key (`section.key`) and says why.

/// A key and why its value is refused.
pub type Invalid = (&'static str, String);

/// `v` is finite and > 0.
pub fn positive(key: &'static str, v: f64) -> Result<(), Invalid> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err((key, format!("must be a positive number, is {v}")))
    }
}

/// `v` is finite and ≥ 0.
pub fn non_negative(key: &'static str, v: f64) -> Result<(), Invalid> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err((key, format!("must be a number ≥ 0, is {v}")))
    }
}

/// `hi` (the value of `key`) is not below its minimum `lo`.
pub fn ordered(key: &'static str, lo: f64, hi: f64) -> Result<(), Invalid> {
    if lo <= hi {
        Ok(())
    } else {
        Err((key, format!("({hi}) must not be below its minimum ({lo})")))
    }
}
