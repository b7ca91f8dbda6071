//! What every figure shares: axis labels, the spectra's range, headroom for legends, lines,
//! and the kilo-units drillers read.

use crate::plot::Series;

/// Upper end of the spectra, Hz: stick-slip and its first harmonics (Figs 3.21, 3.31, 4.25).
pub const PSD_MAX_HZ: f64 = 2.0;
/// Decades of PSD shown below the peak; deeper troughs carry no information at this scale.
pub const PSD_DECADES: f64 = 7.0;
/// Headroom above the data that keeps the top corners free for a legend or a label.
pub const HEADROOM: f64 = 1.2;

/// x label of every plot along the string.
pub fn depth_axis() -> String {
    "Depth (m)".into()
}

/// Label of every weight-on-bit axis.
pub fn wob_axis() -> String {
    "Weight on bit WOB (kN)".into()
}

/// Label of every top-speed axis.
pub fn rpm_axis() -> String {
    "Top speed Ω (RPM)".into()
}

/// x label of every time history.
pub fn time_axis() -> String {
    "Time (s)".into()
}

pub fn bit_speed_axis() -> String {
    "Bit speed (rad/s)".into()
}

pub fn torque_axis() -> String {
    "Torque (kN m)".into()
}

/// A solid line in palette colour `color`; an empty `name` keeps it out of the legend.
pub fn line(name: &str, x: Vec<f64>, y: Vec<f64>, color: usize) -> Series {
    Series {
        name: name.into(),
        x,
        y,
        color: Some(color),
        ..Series::default()
    }
}

/// A range from 0 (a stuck bit, a slack string) to `headroom` times the largest value.
pub fn from_zero(values: impl Iterator<Item = f64>, headroom: f64) -> (f64, f64) {
    let top = values.filter(|v| v.is_finite()).fold(0.0, f64::max);
    (0.0, if top > 0.0 { headroom * top } else { 1.0 })
}

/// SI to kilo-units (N → kN, N m → kN m), the scale drillers read.
pub fn kilo(v: f64) -> f64 {
    v * 1e-3
}
