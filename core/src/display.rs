//! Numbers for people, with one rule for every line capwalk prints or logs (the status panel,
//! the event log, `inspect`): lengths in cm and angles in degrees, one decimal unless the format
//! asks for another, rounded once, never `-0.0`, angles wrapped to (−180°, 180°]. Inside, every
//! value stays SI; these wrap a value only where it is written (`format!("{:+}", Cm(0.03))` is
//! `+3.0`).

use std::fmt;

/// A length in m, written in cm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cm(pub f64);

/// An angle in rad, written in degrees, wrapped to (−180°, 180°].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Deg(pub f64);

/// `v` rounded to `decimals`, with a rounded zero written as `0` (not `-0`).
#[must_use]
pub fn tidy(v: f64, decimals: usize) -> f64 {
    let scale = 10f64.powi(i32::try_from(decimals).unwrap_or(9).min(9));
    let r = (v * scale).round() / scale;
    if r == 0.0 { 0.0 } else { r }
}

fn write_number(f: &mut fmt::Formatter<'_>, v: f64) -> fmt::Result {
    let decimals = f.precision().unwrap_or(1);
    let v = tidy(v, decimals);
    if f.sign_plus() {
        write!(f, "{v:+.decimals$}")
    } else {
        write!(f, "{v:.decimals$}")
    }
}

impl fmt::Display for Cm {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write_number(f, 100.0 * self.0)
    }
}

impl fmt::Display for Deg {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let d = self.0.to_degrees();
        let wrapped = (d + 180.0).rem_euclid(360.0) - 180.0;
        let wrapped = if wrapped <= -180.0 {
            wrapped + 360.0
        } else {
            wrapped
        };
        // 179.96° rounds to 180.0°, −179.96° to −180.0°: write both as 180.0°.
        let decimals = f.precision().unwrap_or(1);
        let r = tidy(wrapped, decimals);
        write_number(f, if r <= -180.0 { 180.0 } else { r })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_decimal_no_negative_zero_angles_wrapped() {
        assert_eq!(format!("{}", Cm(0.03)), "3.0");
        assert_eq!(format!("{:+}", Cm(-0.0001)), "+0.0");
        assert_eq!(format!("{}", Cm(-0.0004)), "0.0");
        assert_eq!(format!("{:+}", Cm(-0.0006)), "-0.1");
        assert_eq!(format!("{:.2}", Cm(0.012_345)), "1.23");
        assert_eq!(format!("{}", Deg(15f64.to_radians())), "15.0");
        assert_eq!(format!("{:+}", Deg(14.96f64.to_radians())), "+15.0");
        assert_eq!(format!("{}", Deg(223.5f64.to_radians())), "-136.5");
        assert_eq!(format!("{}", Deg(-0.01f64.to_radians())), "0.0");
        assert_eq!(format!("{}", Deg(std::f64::consts::PI)), "180.0");
        assert_eq!(format!("{}", Deg(-std::f64::consts::PI)), "180.0");
        assert_eq!(format!("{:.0}", Deg(-179.6f64.to_radians())), "180");
    }
}
