//! Physical quantities written with units, as users type them in case files and on the command
//! line ("114.3 mm", "4.5 in", "100 kN", "95.5 rpm", "210 GPa"), converted to SI.
//!
//! This module owns the unit table and nothing else: which quantity a key holds is decided by
//! the configuration that asks for it.

use std::fmt;

/// The physical dimension a configuration key expects; it decides which unit symbols are accepted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dimension {
    /// Metres.
    Length,
    /// Newtons.
    Force,
    /// Radians per second.
    AngularSpeed,
    /// Pascals (elastic moduli).
    Pressure,
    /// Kilograms per cubic metre.
    Density,
    /// Seconds.
    Time,
    /// Metres per second.
    Speed,
    /// Metres per second squared.
    Acceleration,
    /// Newton metres.
    Torque,
    /// Kilograms.
    Mass,
    /// Kilogram square metres.
    MomentOfInertia,
    /// Per second (a rate: Rayleigh's α, the OU rate b1).
    InverseTime,
    /// Per square root of second (the OU intensity b2).
    InverseSqrtTime,
    /// Seconds per radian (ν2, Eq 4.17's s/rad coefficients).
    TimePerAngle,
    /// Square seconds per square radian (ν1, α2, b3).
    TimeSquaredPerAngleSquared,
    /// Newton radians (Tucker–Wang's a4).
    ForceAngle,
    /// Metres per newton second (Tucker–Wang's a2).
    SpeedPerForce,
    /// Metres per radian (Tucker–Wang's a3).
    LengthPerAngle,
    /// Newton metre seconds per radian (a torsional damper or impedance).
    TorsionalDamping,
    /// Newton metres per radian (a torsional spring or integral gain).
    TorsionalStiffness,
    /// Bytes of memory.
    Memory,
    /// A pure number: no unit symbol allowed.
    Dimensionless,
}

impl Dimension {
    /// The SI unit in which values of this dimension are held inside the library.
    pub fn si_symbol(self) -> &'static str {
        match self {
            Dimension::Length => "m",
            Dimension::Force => "N",
            Dimension::AngularSpeed => "rad/s",
            Dimension::Pressure => "Pa",
            Dimension::Density => "kg/m^3",
            Dimension::Time => "s",
            Dimension::Speed => "m/s",
            Dimension::Acceleration => "m/s^2",
            Dimension::Torque => "N m",
            Dimension::Mass => "kg",
            Dimension::MomentOfInertia => "kg m^2",
            Dimension::InverseTime => "1/s",
            Dimension::InverseSqrtTime => "1/sqrt(s)",
            Dimension::TimePerAngle => "s/rad",
            Dimension::TimeSquaredPerAngleSquared => "s^2/rad^2",
            Dimension::ForceAngle => "N rad",
            Dimension::SpeedPerForce => "m/(N s)",
            Dimension::LengthPerAngle => "m/rad",
            Dimension::TorsionalDamping => "N m s/rad",
            Dimension::TorsionalStiffness => "N m/rad",
            Dimension::Memory => "B",
            Dimension::Dimensionless => "",
        }
    }

    /// Unit symbols accepted for this dimension with their factor to SI.
    fn units(self) -> &'static [(&'static str, f64)] {
        const INCH: f64 = 0.0254;
        const FOOT: f64 = 0.3048;
        const POUND_FORCE: f64 = 4.448_221_615_260_5;
        const RPM: f64 = std::f64::consts::PI / 30.0;
        match self {
            Dimension::Length => &[
                ("m", 1.0),
                ("mm", 1e-3),
                ("cm", 1e-2),
                ("km", 1e3),
                ("in", INCH),
                ("ft", FOOT),
            ],
            Dimension::Force => &[
                ("N", 1.0),
                ("kN", 1e3),
                ("MN", 1e6),
                ("lbf", POUND_FORCE),
                ("klbf", 1e3 * POUND_FORCE),
            ],
            Dimension::AngularSpeed => &[
                ("rad/s", 1.0),
                ("rpm", RPM),
                ("RPM", RPM),
                ("rev/min", RPM),
                ("rev/s", 2.0 * std::f64::consts::PI),
                ("deg/s", std::f64::consts::PI / 180.0),
            ],
            Dimension::Pressure => &[
                ("Pa", 1.0),
                ("kPa", 1e3),
                ("MPa", 1e6),
                ("GPa", 1e9),
                ("psi", POUND_FORCE / (INCH * INCH)),
            ],
            Dimension::Density => &[
                ("kg/m3", 1.0),
                ("kg/m^3", 1.0),
                ("g/cm3", 1e3),
                ("g/cm^3", 1e3),
            ],
            Dimension::Time => &[
                ("s", 1.0),
                ("ms", 1e-3),
                ("us", 1e-6),
                ("min", 60.0),
                ("h", 3600.0),
            ],
            Dimension::Speed => &[
                ("m/s", 1.0),
                ("mm/s", 1e-3),
                ("m/h", 1.0 / 3600.0),
                ("m/hr", 1.0 / 3600.0),
                ("ft/h", FOOT / 3600.0),
                ("ft/hr", FOOT / 3600.0),
            ],
            Dimension::Acceleration => &[("m/s2", 1.0), ("m/s^2", 1.0)],
            Dimension::Torque => &[
                ("N m", 1.0),
                ("N*m", 1.0),
                ("Nm", 1.0),
                ("kN m", 1e3),
                ("kN*m", 1e3),
                ("kNm", 1e3),
                ("ft lbf", FOOT * POUND_FORCE),
            ],
            Dimension::Mass => &[("kg", 1.0), ("g", 1e-3), ("t", 1e3)],
            Dimension::MomentOfInertia => &[("kg m2", 1.0), ("kg m^2", 1.0), ("kg*m^2", 1.0)],
            Dimension::InverseTime => &[("1/s", 1.0), ("s^-1", 1.0), ("Hz", 1.0)],
            Dimension::InverseSqrtTime => &[
                ("1/sqrt(s)", 1.0),
                ("1/√s", 1.0),
                ("s^-1/2", 1.0),
                ("s^-0.5", 1.0),
            ],
            Dimension::TimePerAngle => &[("s/rad", 1.0)],
            Dimension::TimeSquaredPerAngleSquared => &[("s^2/rad^2", 1.0), ("s2/rad2", 1.0)],
            Dimension::ForceAngle => &[("N rad", 1.0), ("N*rad", 1.0), ("kN rad", 1e3)],
            Dimension::SpeedPerForce => &[("m/(N s)", 1.0), ("m/(N*s)", 1.0), ("m/N/s", 1.0)],
            Dimension::LengthPerAngle => &[("m/rad", 1.0), ("mm/rad", 1e-3)],
            Dimension::TorsionalDamping => {
                &[("N m s/rad", 1.0), ("N*m*s/rad", 1.0), ("kN m s/rad", 1e3)]
            }
            Dimension::TorsionalStiffness => {
                &[("N m/rad", 1.0), ("N*m/rad", 1.0), ("kN m/rad", 1e3)]
            }
            Dimension::Memory => &[
                ("B", 1.0),
                ("kB", 1e3),
                ("MB", 1e6),
                ("GB", 1e9),
                ("KiB", 1024.0),
                ("MiB", 1048576.0),
                ("GiB", 1073741824.0),
            ],
            Dimension::Dimensionless => &[],
        }
    }

    /// The accepted unit symbols, for error messages.
    pub fn accepted(self) -> String {
        let symbols: Vec<&str> = self.units().iter().map(|(s, _)| *s).collect();
        if symbols.is_empty() {
            "a plain number".to_string()
        } else {
            symbols.join(", ")
        }
    }
}

/// A quantity string that could not be read.
#[derive(Debug, Clone, PartialEq)]
pub struct UnitError {
    /// The text as given.
    pub text: String,
    /// What was expected.
    pub reason: String,
}

impl fmt::Display for UnitError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "cannot read \"{}\": {}", self.text, self.reason)
    }
}

impl std::error::Error for UnitError {}

/// Reads "`<number> [unit]`" as a value of `dimension` in SI units.
///
/// With no unit the number is taken to be already in `default_unit` (which must be one of the
/// dimension's symbols, or the SI symbol). White space between number and unit is optional.
pub fn parse_quantity(
    text: &str,
    dimension: Dimension,
    default_unit: &str,
) -> Result<f64, UnitError> {
    let trimmed = text.trim();
    let split = trimmed
        .char_indices()
        .find(|&(i, c)| {
            !(c.is_ascii_digit()
                || c == '.'
                || c == '+'
                || c == '-'
                || ((c == 'e' || c == 'E') && is_exponent(trimmed, i)))
        })
        .map_or(trimmed.len(), |(i, _)| i);
    let (number, unit) = trimmed.split_at(split);
    let value: f64 = number.parse().map_err(|_| UnitError {
        text: text.to_string(),
        reason: "expected a number optionally followed by a unit, e.g. \"100 kN\"".to_string(),
    })?;
    if !value.is_finite() {
        return Err(UnitError {
            text: text.to_string(),
            reason: "the number is not finite".to_string(),
        });
    }
    let unit = unit.trim();
    let unit = if unit.is_empty() { default_unit } else { unit };
    let si = value
        * unit_factor(unit, dimension).ok_or_else(|| UnitError {
            text: text.to_string(),
            reason: format!(
                "unknown unit \"{unit}\" for a {}; accepted: {}",
                dimension_noun(dimension),
                dimension.accepted()
            ),
        })?;
    finite_si(si, || text.to_string())
}

/// Converts a plain number given in `unit` (a symbol of `dimension`, or its SI symbol) to SI.
pub fn convert(value: f64, dimension: Dimension, unit: &str) -> Result<f64, UnitError> {
    let si = unit_factor(unit, dimension)
        .map(|f| value * f)
        .ok_or_else(|| UnitError {
            text: value.to_string(),
            reason: format!(
                "unknown unit \"{unit}\" for a {}",
                dimension_noun(dimension)
            ),
        })?;
    finite_si(si, || format!("{value} {unit}"))
}

/// `si`, or the error for a quantity finite as written whose SI value is not (`text` names it).
fn finite_si(si: f64, text: impl FnOnce() -> String) -> Result<f64, UnitError> {
    if si.is_finite() {
        Ok(si)
    } else {
        Err(UnitError {
            text: text(),
            reason: "the value is too large to represent in SI units".to_string(),
        })
    }
}

/// An exponent marker is an 'e' followed by a digit or a sign and a digit, after a digit.
fn is_exponent(text: &str, i: usize) -> bool {
    let bytes = text.as_bytes();
    let before = i > 0 && (bytes[i - 1].is_ascii_digit() || bytes[i - 1] == b'.');
    let after = match bytes.get(i + 1) {
        Some(b'+' | b'-') => bytes.get(i + 2).is_some_and(u8::is_ascii_digit),
        Some(b) => b.is_ascii_digit(),
        None => false,
    };
    before && after
}

fn unit_factor(unit: &str, dimension: Dimension) -> Option<f64> {
    if unit.is_empty() || unit == dimension.si_symbol() {
        return Some(1.0);
    }
    let normalized: String = unit.split_whitespace().collect::<Vec<_>>().join(" ");
    dimension
        .units()
        .iter()
        .find(|(s, _)| *s == normalized)
        .map(|(_, f)| *f)
}

fn dimension_noun(dimension: Dimension) -> &'static str {
    match dimension {
        Dimension::Length => "length",
        Dimension::Force => "force",
        Dimension::AngularSpeed => "angular speed",
        Dimension::Pressure => "modulus",
        Dimension::Density => "density",
        Dimension::Time => "time",
        Dimension::Speed => "speed",
        Dimension::Acceleration => "acceleration",
        Dimension::Torque => "torque",
        Dimension::Mass => "mass",
        Dimension::MomentOfInertia => "moment of inertia",
        Dimension::InverseTime => "rate (1/s)",
        Dimension::InverseSqrtTime => "noise intensity (1/√s)",
        Dimension::TimePerAngle => "coefficient in s/rad",
        Dimension::TimeSquaredPerAngleSquared => "coefficient in s²/rad²",
        Dimension::ForceAngle => "coefficient in N rad",
        Dimension::SpeedPerForce => "coefficient in m/(N s)",
        Dimension::LengthPerAngle => "coefficient in m/rad",
        Dimension::TorsionalDamping => "torsional damping",
        Dimension::TorsionalStiffness => "torsional stiffness",
        Dimension::Memory => "memory size",
        Dimension::Dimensionless => "pure number",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn q(text: &str, d: Dimension) -> f64 {
        parse_quantity(text, d, d.si_symbol()).expect(text)
    }

    #[test]
    fn reads_the_units_engineers_write() {
        assert!((q("114.3 mm", Dimension::Length) - 0.1143).abs() < 1e-15);
        assert!((q("4.5 in", Dimension::Length) - 0.1143).abs() < 1e-15);
        assert_eq!(q("100 kN", Dimension::Force), 100e3);
        assert_eq!(q("100kN", Dimension::Force), 100e3);
        assert!((q("95.5 rpm", Dimension::AngularSpeed) - 10.000_736).abs() < 1e-5);
        assert_eq!(q("2250 m", Dimension::Length), 2250.0);
        assert_eq!(q("210 GPa", Dimension::Pressure), 210e9);
        assert!((q("15 m/h", Dimension::Speed) - 15.0 / 3600.0).abs() < 1e-18);
        assert_eq!(q("5e-4 s", Dimension::Time), 5e-4);
        assert_eq!(q("5E-4", Dimension::Time), 5e-4);
        assert_eq!(q("1.475e3 N m", Dimension::Torque), 1475.0);
        assert_eq!(q("7850 kg/m^3", Dimension::Density), 7850.0);
    }

    #[test]
    fn a_plain_number_takes_the_default_unit() {
        assert_eq!(
            parse_quantity("100", Dimension::Force, "kN").unwrap(),
            100e3
        );
        assert!(
            (parse_quantity("95.5", Dimension::AngularSpeed, "rpm").unwrap() - 10.000_736).abs()
                < 1e-5
        );
    }

    #[test]
    fn bad_text_names_what_is_wrong() {
        let err = parse_quantity("100 kg", Dimension::Force, "N").unwrap_err();
        assert!(err.to_string().contains("unknown unit \"kg\""), "{err}");
        assert!(err.to_string().contains("kN"), "{err}");
        let err = parse_quantity("fast", Dimension::AngularSpeed, "rpm").unwrap_err();
        assert!(err.to_string().contains("expected a number"), "{err}");
        assert!(parse_quantity("1e999", Dimension::Length, "m").is_err());
        // Finite as written, infinite in SI units.
        for text in ["1e300 GiB", "1e308"] {
            let err = parse_quantity(text, Dimension::Memory, "GiB").unwrap_err();
            assert!(err.to_string().contains("too large"), "{err}");
        }
        let err = convert(1e308, Dimension::AngularSpeed, "rev/s").unwrap_err();
        assert!(err.to_string().contains("too large"), "{err}");
    }
}
