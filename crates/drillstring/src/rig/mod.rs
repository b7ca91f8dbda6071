//! The laboratory drilling rig of Appendix A: its case file, the lumped 1-DOF and 2-DOF models,
//! the comparison of simulated and measured signals, and the calibration cost.
//!
//! This module owns the rig's numerics only. Reading measurement files (`.mat`, CSV) and
//! plotting belong to the command-line program, which hands measured signals over as
//! [`RigSignals`] in SI units. The case file is TOML merged over [`RIG_DEFAULT_TOML`] and
//! validated once into a [`RigCase`] (STYLE: raw vs resolved settings).

pub mod calibrate;
mod one_dof;
pub mod signal;
pub mod stochastic;
mod two_dof;

pub use one_dof::OneDofRig;
pub use two_dof::{TwoDofLaw, TwoDofRig};

use crate::bit_rock::Rig1Dof;
use crate::config::{ConfigError, Resources, check_noise_steps, name_error};
use crate::integrate::{IntegrationError, SolverStats, Span, Tolerances, integrate};
use crate::resources::format_bytes;
use crate::stats;
use crate::units::{Dimension, convert, parse_quantity};
use serde::Deserialize;
use signal::{LoopDirection, lowpass_zero_phase, mean_std, signed_loop_area, window_range};

/// The rig case of Appendix A (Table A.1, Figs A.7–A.13, run 175's file layout) as a commented
/// case file.
pub const RIG_DEFAULT_TOML: &str = include_str!("rig_default.toml");

/// Which lumped model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum RigModelKind {
    /// Torsion only, Eq (A.1) with the law of Eq (A.11).
    #[serde(rename = "1dof")]
    OneDof,
    /// Torsion and the axial motion of the test body, Eqs (A.1)–(A.8).
    #[serde(rename = "2dof")]
    TwoDof,
}

impl RigModelKind {
    /// The name used in case files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            RigModelKind::OneDof => "1dof",
            RigModelKind::TwoDof => "2dof",
        }
    }

    /// Reads a model name (`key` names the setting in errors).
    pub fn from_name(key: &str, name: &str) -> Result<Self, ConfigError> {
        match name {
            "1dof" => Ok(RigModelKind::OneDof),
            "2dof" => Ok(RigModelKind::TwoDof),
            _ => Err(name_error(key, name, &["1dof", "2dof"])),
        }
    }
}

/// The rig's lumped properties (Table A.1), SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigStructure {
    /// I, kg m².
    pub inertia: f64,
    /// c_t, N m s/rad.
    pub torsional_damping: f64,
    /// k_t, N m/rad.
    pub torsional_stiffness: f64,
    /// M, kg.
    pub body_mass: f64,
    /// g, m/s².
    pub gravity: f64,
    /// n_b, number of blades (a count held as a float for the formulas).
    pub blades: f64,
    /// Ω, rad/s.
    pub top_speed: f64,
}

impl RigStructure {
    /// Undamped natural frequency of the torsional pendulum √(k_t/I)/(2π), Hz.
    pub fn natural_frequency_hz(&self) -> f64 {
        (self.torsional_stiffness / self.inertia).sqrt() / (2.0 * std::f64::consts::PI)
    }
}

/// Where the top speed Ω comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TopSpeed {
    /// A given value, rad/s.
    Fixed(f64),
    /// The mean of the measured top speed over the compared window.
    MeasuredMean,
}

/// Where one signal is in a measurement file, and its unit.
#[derive(Debug, Clone, PartialEq)]
pub struct SignalMapping {
    /// Variable or column names to look for; the first one present is used.
    pub names: Vec<String>,
    /// The unit as written (e.g. "rpm").
    pub unit: String,
    /// Factor from the unit to SI.
    pub to_si: f64,
}

/// The measurement file, its layout and how it is conditioned.
#[derive(Debug, Clone, PartialEq)]
pub struct DataSettings {
    /// The file ("" for none).
    pub file: String,
    /// Compared window (start, end), s.
    pub window: (f64, f64),
    /// Zero-phase low-pass cut-off, Hz; 0 for none.
    pub lowpass_cutoff_hz: f64,
    /// Time.
    pub time: SignalMapping,
    /// Bit speed.
    pub bit_speed: SignalMapping,
    /// Top speed.
    pub top_speed: SignalMapping,
    /// Torque on bit.
    pub torque_on_bit: SignalMapping,
    /// Weight on bit.
    pub weight_on_bit: SignalMapping,
}

/// How a rig model is integrated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigSimulation {
    /// Simulated time before the compared window, s.
    pub settle: f64,
    /// Output interval, s.
    pub output_interval: f64,
    /// Relative tolerance.
    pub relative_tolerance: f64,
    /// Absolute tolerance.
    pub absolute_tolerance: f64,
}

/// Settings of `--calibrate`.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationSettings {
    /// Nelder–Mead iterations per start.
    pub max_iterations: u64,
    /// Number of starts (the configured parameters first).
    pub starts: usize,
    /// Seed of the further starting points.
    pub seed: u64,
    /// Search box of each parameter by name, SI units.
    pub bounds: Vec<(&'static str, (f64, f64))>,
}

impl CalibrationSettings {
    /// The search box of parameter `name`.
    pub fn bounds_of(&self, name: &str) -> Option<(f64, f64)> {
        self.bounds.iter().find(|(n, _)| *n == name).map(|b| b.1)
    }
}

/// Which processes `drillstring identify` fits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ProcessSelection {
    /// The Ornstein–Uhlenbeck process, Eq (4.9).
    Ou,
    /// The coupled process, Eq (4.17).
    Cp,
    /// Both, and the choice between them.
    Both,
}

impl ProcessSelection {
    /// Reads "ou", "cp" or "both" (`key` names the setting in errors).
    pub fn from_name(key: &str, name: &str) -> Result<Self, ConfigError> {
        match name {
            "ou" => Ok(ProcessSelection::Ou),
            "cp" => Ok(ProcessSelection::Cp),
            "both" => Ok(ProcessSelection::Both),
            _ => Err(name_error(key, name, &["ou", "cp", "both"])),
        }
    }
}

/// The name of the law of a rig model as `identify` spells it: "rig-1dof" (Eq A.11) or
/// "rig-2dof" (Eqs A.5–A.8).
pub fn law_name(kind: RigModelKind) -> &'static str {
    match kind {
        RigModelKind::OneDof => "rig-1dof",
        RigModelKind::TwoDof => "rig-2dof",
    }
}

/// Reads a law name for `identify` (`key` names the setting in errors). The drill-string laws
/// are refused with the reason: their coefficients are those of the full-scale string, not of
/// the rig whose signals are identified.
pub fn law_from_name(key: &str, name: &str) -> Result<RigModelKind, ConfigError> {
    match name {
        "rig-1dof" => Ok(RigModelKind::OneDof),
        "rig-2dof" => Ok(RigModelKind::TwoDof),
        "tucker-wang" | "model-2" => Err(ConfigError::Range {
            key: key.to_string(),
            value: format!("\"{name}\""),
            range: "is a law of the drill-string case, not of the rig whose signals are read; \
                    must be \"rig-1dof\" (Y multiplies b0 of Eq A.11) or \"rig-2dof\" (Y \
                    multiplies a4 of Eq A.5)"
                .into(),
        }),
        _ => Err(name_error(key, name, &["rig-1dof", "rig-2dof"])),
    }
}

/// Settings of `drillstring identify` (the rig case's `[identify]`).
#[derive(Debug, Clone, PartialEq)]
pub struct IdentifySettings {
    /// The model whose law carries the random factor Y = (h + H)²: the 1-DOF law (Eq A.11, Y on
    /// b0) or the 2-DOF law (Eqs A.5–A.8, Y on a4).
    pub law: RigModelKind,
    /// Which processes to fit.
    pub processes: ProcessSelection,
    /// Bit speed below which a sample is not observed, rad/s.
    pub min_bit_speed: f64,
    /// Spacing of the samples the likelihood sees, s; `None` chooses it from the data.
    pub fit_interval: Option<f64>,
    /// Parametric-bootstrap replications; 0 for none.
    pub bootstrap: usize,
    /// Seed of the bootstrap's synthetic records.
    pub seed: u64,
}

/// Settings of the rig's stochastic ensemble (`drillstring rig --stochastic`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StochasticRigSettings {
    /// Ensemble size.
    pub samples: usize,
    /// Seed: sample i depends only on (seed, i).
    pub seed: u64,
    /// Time step, s.
    pub dt: f64,
}

/// A validated rig case.
#[derive(Debug, Clone, PartialEq)]
pub struct RigCase {
    /// Which model.
    pub model: RigModelKind,
    /// Lumped properties; `structure.top_speed` holds the fixed Ω or, for
    /// [`TopSpeed::MeasuredMean`], a placeholder replaced by [`RigCase::resolve_top_speed`].
    pub structure: RigStructure,
    /// Where Ω comes from.
    pub top_speed: TopSpeed,
    /// The 1-DOF law, Eq (A.11).
    pub one_dof: Rig1Dof,
    /// The 2-DOF coefficients, Eqs (A.4)–(A.8).
    pub two_dof: TwoDofLaw,
    /// Integration settings.
    pub simulation: RigSimulation,
    /// The measurement.
    pub data: DataSettings,
    /// Calibration settings.
    pub calibration: CalibrationSettings,
    /// Identification settings.
    pub identify: IdentifySettings,
    /// Stochastic-ensemble settings.
    pub stochastic: StochasticRigSettings,
    /// What a run may use.
    pub resources: Resources,
}

impl Default for RigCase {
    fn default() -> Self {
        match RigCase::from_toml("") {
            Ok(case) => case,
            Err(e) => unreachable!("the embedded rig case is valid: {e}"),
        }
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
enum RawQuantity {
    Number(f64),
    Text(String),
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRigCase {
    rig: RawRig,
    one_dof: RawOneDof,
    two_dof: RawTwoDof,
    simulation: RawSimulation,
    data: RawData,
    calibration: RawCalibration,
    identify: RawIdentify,
    stochastic: RawStochastic,
    resources: RawResources,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawResources {
    memory_limit: RawQuantity,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawIdentify {
    law: String,
    process: String,
    min_bit_speed: RawQuantity,
    fit_interval: RawQuantity,
    bootstrap: i64,
    seed: i64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawStochastic {
    samples: i64,
    seed: i64,
    dt: RawQuantity,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRig {
    model: String,
    inertia: RawQuantity,
    torsional_damping: RawQuantity,
    torsional_stiffness: RawQuantity,
    body_mass: RawQuantity,
    gravity: RawQuantity,
    blades: i64,
    top_speed: RawQuantity,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawOneDof {
    weight_on_bit: RawQuantity,
    b0: RawQuantity,
    b1: RawQuantity,
    b2: RawQuantity,
    b3: RawQuantity,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTwoDof {
    preset: String,
    a1: Option<RawQuantity>,
    a2: Option<RawQuantity>,
    a3: Option<RawQuantity>,
    a4: Option<RawQuantity>,
    a5: Option<RawQuantity>,
    epsilon: Option<RawQuantity>,
    mean_jack_force: Option<RawQuantity>,
    jack_amplitude: Option<RawQuantity>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSimulation {
    settle: RawQuantity,
    output_interval: RawQuantity,
    relative_tolerance: RawQuantity,
    absolute_tolerance: RawQuantity,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawData {
    file: String,
    window: String,
    lowpass_cutoff_hz: RawQuantity,
    time: RawSignal,
    bit_speed: RawSignal,
    top_speed: RawSignal,
    torque_on_bit: RawSignal,
    weight_on_bit: RawSignal,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSignal {
    names: Vec<String>,
    unit: String,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCalibration {
    max_iterations: i64,
    starts: i64,
    seed: i64,
    bounds: RawBounds,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawBounds {
    b0: [f64; 2],
    b1: [f64; 2],
    b2: [f64; 2],
    b3: [f64; 2],
    a1: [f64; 2],
    a2: [f64; 2],
    a3: [f64; 2],
    a4: [f64; 2],
    a5: [f64; 2],
    epsilon: [f64; 2],
    mean_jack_force: [f64; 2],
    jack_amplitude: [f64; 2],
}

impl RigCase {
    /// Reads a rig case from TOML text merged over [`RIG_DEFAULT_TOML`].
    pub fn from_toml(text: &str) -> Result<RigCase, ConfigError> {
        Self::from_table(Self::merged_table(text)?)
    }

    /// The default rig case merged with `text`, as a TOML table (for tools that edit keys).
    pub fn merged_table(text: &str) -> Result<toml::Table, ConfigError> {
        let syntax = |e: toml::de::Error| ConfigError::Syntax(e.to_string());
        let mut base: toml::Table = RIG_DEFAULT_TOML.parse().map_err(syntax)?;
        let user: toml::Table = text.parse().map_err(syntax)?;
        merge(&mut base, user);
        Ok(base)
    }

    /// Validates a complete rig case table.
    pub fn from_table(table: toml::Table) -> Result<RigCase, ConfigError> {
        let raw: RawRigCase =
            serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|e| {
                ConfigError::Type {
                    key: e.path().to_string(),
                    message: e.into_inner().to_string().trim().to_string(),
                }
            })?;
        resolve(raw)
    }

    /// The structure with Ω resolved: the fixed value, or `measured_mean` (rad/s) for
    /// [`TopSpeed::MeasuredMean`].
    pub fn resolve_top_speed(
        &self,
        measured_mean: Option<f64>,
    ) -> Result<RigStructure, ConfigError> {
        let top_speed = match (self.top_speed, measured_mean) {
            (TopSpeed::Fixed(w), _) => w,
            (TopSpeed::MeasuredMean, Some(w)) if w > 0.0 => w,
            (TopSpeed::MeasuredMean, other) => {
                return Err(ConfigError::Range {
                    key: "rig.top_speed".into(),
                    value: format!(
                        "\"measured\" (mean measured top speed {})",
                        other.map_or("unavailable".into(), |w| format!("{w} rad/s"))
                    ),
                    range: "needs a measured top speed > 0 in the window".into(),
                });
            }
        };
        Ok(RigStructure {
            top_speed,
            ..self.structure
        })
    }
}

fn merge(base: &mut toml::Table, user: toml::Table) {
    for (key, value) in user {
        match (base.get_mut(&key), value) {
            (Some(toml::Value::Table(b)), toml::Value::Table(u)) => merge(b, u),
            (_, value) => {
                base.insert(key, value);
            }
        }
    }
}

fn quantity(key: &str, raw: &RawQuantity, dim: Dimension) -> Result<f64, ConfigError> {
    let type_error = |e: crate::units::UnitError| ConfigError::Type {
        key: key.to_string(),
        message: e.to_string(),
    };
    let value = match raw {
        RawQuantity::Number(x) => convert(*x, dim, dim.si_symbol()).map_err(type_error)?,
        RawQuantity::Text(s) => parse_quantity(s, dim, dim.si_symbol()).map_err(type_error)?,
    };
    if value.is_finite() {
        Ok(value)
    } else {
        Err(ConfigError::Range {
            key: key.to_string(),
            value: value.to_string(),
            range: "a finite number".into(),
        })
    }
}

fn positive(key: &str, raw: &RawQuantity, dim: Dimension) -> Result<f64, ConfigError> {
    let v = quantity(key, raw, dim)?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(ConfigError::Range {
            key: key.to_string(),
            value: format!("{v} {}", dim.si_symbol()).trim_end().to_string(),
            range: format!("must be > 0 {}", dim.si_symbol())
                .trim_end()
                .to_string(),
        })
    }
}

fn integer(key: &str, value: i64, min: i64) -> Result<u64, ConfigError> {
    u64::try_from(value)
        .ok()
        .filter(|_| value >= min)
        .ok_or_else(|| ConfigError::Range {
            key: key.to_string(),
            value: value.to_string(),
            range: format!("must be an integer ≥ {min}"),
        })
}

/// Reads "start:end" in seconds, start < end.
pub fn parse_window(key: &str, text: &str) -> Result<(f64, f64), ConfigError> {
    let err = |why: &str| ConfigError::Range {
        key: key.to_string(),
        value: format!("\"{text}\""),
        range: why.to_string(),
    };
    let (a, b) = text
        .split_once(':')
        .ok_or_else(|| err("must be START:END in seconds, e.g. 37:41"))?;
    let read = |s: &str| parse_quantity(s, Dimension::Time, "s").ok();
    match (read(a), read(b)) {
        (Some(a), Some(b)) if a >= 0.0 && b > a => Ok((a, b)),
        (Some(_), Some(_)) => Err(err("needs 0 ≤ START < END")),
        _ => Err(err("must be START:END in seconds, e.g. 37:41")),
    }
}

fn signal(key: &str, raw: RawSignal, dim: Dimension) -> Result<SignalMapping, ConfigError> {
    if raw.names.is_empty() || raw.names.iter().any(|n| n.trim().is_empty()) {
        return Err(ConfigError::Range {
            key: format!("{key}.names"),
            value: format!("{:?}", raw.names),
            range: "must list at least one non-empty name".into(),
        });
    }
    let to_si = convert(1.0, dim, raw.unit.trim()).map_err(|_| ConfigError::Range {
        key: format!("{key}.unit"),
        value: format!("\"{}\"", raw.unit),
        range: format!("must be one of {}", dim.accepted()),
    })?;
    Ok(SignalMapping {
        names: raw.names,
        unit: raw.unit,
        to_si,
    })
}

fn resolve(raw: RawRigCase) -> Result<RigCase, ConfigError> {
    use Dimension as D;
    let r = &raw.rig;
    let model = RigModelKind::from_name("rig.model", &r.model)?;
    let top_speed = match &r.top_speed {
        RawQuantity::Text(s) if s.trim() == "measured" => TopSpeed::MeasuredMean,
        q => TopSpeed::Fixed(positive("rig.top_speed", q, D::AngularSpeed)?),
    };
    let structure = RigStructure {
        inertia: positive("rig.inertia", &r.inertia, D::MomentOfInertia)?,
        torsional_damping: {
            let c = quantity(
                "rig.torsional_damping",
                &r.torsional_damping,
                D::Dimensionless,
            )?;
            if c < 0.0 {
                return Err(ConfigError::Range {
                    key: "rig.torsional_damping".into(),
                    value: c.to_string(),
                    range: "must be ≥ 0 N m s/rad".into(),
                });
            }
            c
        },
        torsional_stiffness: positive(
            "rig.torsional_stiffness",
            &r.torsional_stiffness,
            D::Dimensionless,
        )?,
        body_mass: positive("rig.body_mass", &r.body_mass, D::Mass)?,
        gravity: quantity("rig.gravity", &r.gravity, D::Acceleration)?,
        blades: integer("rig.blades", r.blades, 1)? as f64,
        top_speed: match top_speed {
            TopSpeed::Fixed(w) => w,
            TopSpeed::MeasuredMean => f64::NAN,
        },
    };
    let o = &raw.one_dof;
    let one_dof = Rig1Dof {
        b0: positive("one_dof.b0", &o.b0, D::Length)?,
        b1: positive("one_dof.b1", &o.b1, D::Dimensionless)?,
        b2: {
            let b2 = quantity("one_dof.b2", &o.b2, D::Dimensionless)?;
            if b2 < 0.0 {
                return Err(ConfigError::Range {
                    key: "one_dof.b2".into(),
                    value: b2.to_string(),
                    range: "must be ≥ 0".into(),
                });
            }
            b2
        },
        b3: positive("one_dof.b3", &o.b3, D::Dimensionless)?,
        weight_on_bit: positive("one_dof.weight_on_bit", &o.weight_on_bit, D::Force)?,
    };
    let t = &raw.two_dof;
    let mut two_dof = match t.preset.as_str() {
        "fig-a9" => TwoDofLaw::fig_a9(),
        "fig-a12" => TwoDofLaw::fig_a12(),
        other => return Err(name_error("two_dof.preset", other, &["fig-a9", "fig-a12"])),
    };
    let overrides: [(&str, &Option<RawQuantity>, D, &mut f64); 8] = [
        ("two_dof.a1", &t.a1, D::Speed, &mut two_dof.a1),
        ("two_dof.a2", &t.a2, D::Dimensionless, &mut two_dof.a2),
        ("two_dof.a3", &t.a3, D::Length, &mut two_dof.a3),
        ("two_dof.a4", &t.a4, D::Dimensionless, &mut two_dof.a4),
        ("two_dof.a5", &t.a5, D::Torque, &mut two_dof.a5),
        (
            "two_dof.epsilon",
            &t.epsilon,
            D::AngularSpeed,
            &mut two_dof.epsilon,
        ),
        (
            "two_dof.mean_jack_force",
            &t.mean_jack_force,
            D::Force,
            &mut two_dof.mean_jack_force,
        ),
        (
            "two_dof.jack_amplitude",
            &t.jack_amplitude,
            D::Dimensionless,
            &mut two_dof.jack_amplitude,
        ),
    ];
    for (key, value, dim, slot) in overrides {
        if let Some(v) = value {
            *slot = positive(key, v, dim)?;
        }
    }
    if two_dof.jack_amplitude >= 1.0 {
        return Err(ConfigError::Range {
            key: "two_dof.jack_amplitude".into(),
            value: two_dof.jack_amplitude.to_string(),
            range: "must lie in (0, 1): the jack pushes, H0 > 0".into(),
        });
    }
    let s = &raw.simulation;
    let simulation = RigSimulation {
        settle: quantity("simulation.settle", &s.settle, D::Time).and_then(|v| {
            if v >= 0.0 {
                Ok(v)
            } else {
                Err(ConfigError::Range {
                    key: "simulation.settle".into(),
                    value: format!("{v} s"),
                    range: "must be ≥ 0 s".into(),
                })
            }
        })?,
        output_interval: positive("simulation.output_interval", &s.output_interval, D::Time)?,
        relative_tolerance: positive(
            "simulation.relative_tolerance",
            &s.relative_tolerance,
            D::Dimensionless,
        )?,
        absolute_tolerance: positive(
            "simulation.absolute_tolerance",
            &s.absolute_tolerance,
            D::Dimensionless,
        )?,
    };
    let d = raw.data;
    let lowpass_cutoff_hz = quantity(
        "data.lowpass_cutoff_hz",
        &d.lowpass_cutoff_hz,
        D::Dimensionless,
    )?;
    if lowpass_cutoff_hz < 0.0 {
        return Err(ConfigError::Range {
            key: "data.lowpass_cutoff_hz".into(),
            value: lowpass_cutoff_hz.to_string(),
            range: "must be ≥ 0 Hz (0 = no filter)".into(),
        });
    }
    let data = DataSettings {
        file: d.file,
        window: parse_window("data.window", &d.window)?,
        lowpass_cutoff_hz,
        time: signal("data.time", d.time, D::Time)?,
        bit_speed: signal("data.bit_speed", d.bit_speed, D::AngularSpeed)?,
        top_speed: signal("data.top_speed", d.top_speed, D::AngularSpeed)?,
        torque_on_bit: signal("data.torque_on_bit", d.torque_on_bit, D::Torque)?,
        weight_on_bit: signal("data.weight_on_bit", d.weight_on_bit, D::Force)?,
    };
    let c = raw.calibration;
    let b = c.bounds;
    let named = [
        ("b0", b.b0),
        ("b1", b.b1),
        ("b2", b.b2),
        ("b3", b.b3),
        ("a1", b.a1),
        ("a2", b.a2),
        ("a3", b.a3),
        ("a4", b.a4),
        ("a5", b.a5),
        ("epsilon", b.epsilon),
        ("mean_jack_force", b.mean_jack_force),
        ("jack_amplitude", b.jack_amplitude),
    ];
    let mut bounds = Vec::with_capacity(named.len());
    for (name, [lo, hi]) in named {
        if !(lo > 0.0 && hi > lo && hi.is_finite()) {
            return Err(ConfigError::Range {
                key: format!("calibration.bounds.{name}"),
                value: format!("[{lo}, {hi}]"),
                range: "must be [lower, upper] with 0 < lower < upper (searched on a log scale)"
                    .into(),
            });
        }
        bounds.push((name, (lo, hi)));
    }
    let calibration = CalibrationSettings {
        max_iterations: integer("calibration.max_iterations", c.max_iterations, 1)?,
        starts: integer("calibration.starts", c.starts, 1)? as usize,
        seed: integer("calibration.seed", c.seed, 0)?,
        bounds,
    };
    let i = raw.identify;
    let min_bit_speed = quantity("identify.min_bit_speed", &i.min_bit_speed, D::AngularSpeed)?;
    if min_bit_speed < 0.0 {
        return Err(ConfigError::Range {
            key: "identify.min_bit_speed".into(),
            value: format!("{min_bit_speed} rad/s"),
            range: "must be ≥ 0 rad/s".into(),
        });
    }
    let fit_interval = match &i.fit_interval {
        RawQuantity::Text(t) if t.trim() == "auto" => None,
        q => Some(positive("identify.fit_interval", q, D::Time)?),
    };
    let identify = IdentifySettings {
        law: law_from_name("identify.law", &i.law)?,
        processes: ProcessSelection::from_name("identify.process", &i.process)?,
        min_bit_speed,
        fit_interval,
        bootstrap: bootstrap_count(i.bootstrap)?,
        seed: integer("identify.seed", i.seed, 0)?,
    };
    let st = raw.stochastic;
    let stochastic = StochasticRigSettings {
        samples: integer("stochastic.samples", st.samples, 2)? as usize,
        seed: integer("stochastic.seed", st.seed, 0)?,
        dt: positive("stochastic.dt", &st.dt, D::Time)?,
    };
    let resources = Resources::new(positive(
        "resources.memory_limit",
        &raw.resources.memory_limit,
        D::Memory,
    )?)?;
    check_run_size(&simulation, data.window, &stochastic, &resources)?;
    Ok(RigCase {
        model,
        structure,
        top_speed,
        one_dof,
        two_dof,
        simulation,
        data,
        calibration,
        identify,
        stochastic,
        resources,
    })
}

/// The most parametric-bootstrap records `identify.bootstrap` may ask for: each is a full
/// maximum-likelihood refit, and a bootstrap-t interval is settled by a few thousand.
pub const MAX_BOOTSTRAP: i64 = 100_000;

fn bootstrap_count(value: i64) -> Result<usize, ConfigError> {
    if (0..=MAX_BOOTSTRAP).contains(&value) {
        Ok(value as usize)
    } else {
        Err(ConfigError::Range {
            key: "identify.bootstrap".into(),
            value: value.to_string(),
            range: format!("must be an integer in [0, {MAX_BOOTSTRAP}]"),
        })
    }
}

/// Bytes a rig run holds per output time: its six signals, their low-passed copies and the
/// compared window cut from them (f64 each).
const RIG_BYTES_PER_OUTPUT: f64 = 16.0 * 8.0;

/// Bytes a stochastic rig sample keeps per output time of the window: its TOB spectrum's
/// frequencies and powers, one bin per two outputs.
const RIG_SAMPLE_BYTES_PER_OUTPUT: f64 = 8.0;

/// Bytes a stochastic rig sample keeps besides its spectrum: the window's summary and the two
/// spectrum buffers' headers, rounded up.
const RIG_SAMPLE_SUMMARY_BYTES: f64 = 256.0;

/// Refuses a case whose runs over `settle` + the window would not fit: more outputs than
/// `resources.memory_limit` holds (each running calibration start or stochastic sample holds
/// one run), an ensemble whose kept spectra exceed it, or a stochastic sample needing more
/// normals than its noise stream has.
fn check_run_size(
    sim: &RigSimulation,
    window: (f64, f64),
    stochastic: &StochasticRigSettings,
    resources: &Resources,
) -> Result<(), ConfigError> {
    let span = sim.settle + (window.1 - window.0);
    let outputs = span / sim.output_interval + 2.0;
    let limit = resources.memory_limit;
    if outputs * RIG_BYTES_PER_OUTPUT > limit {
        return Err(ConfigError::Range {
            key: "simulation.output_interval".into(),
            value: format!("{:e} s", sim.output_interval),
            range: format!(
                "gives {outputs:.3e} outputs over settle + window = {span} s, about {} per \
                 run, above resources.memory_limit = {}: raise the interval or the limit",
                format_bytes(outputs * RIG_BYTES_PER_OUTPUT),
                format_bytes(limit)
            ),
        });
    }
    let window_outputs = (window.1 - window.0) / sim.output_interval + 2.0;
    let kept = stochastic.samples as f64
        * (window_outputs * RIG_SAMPLE_BYTES_PER_OUTPUT + RIG_SAMPLE_SUMMARY_BYTES);
    if kept > limit {
        return Err(ConfigError::Range {
            key: "stochastic.samples".into(),
            value: stochastic.samples.to_string(),
            range: format!(
                "keeps about {} of spectra, above resources.memory_limit = {}: use fewer \
                 samples or raise the limit",
                format_bytes(kept),
                format_bytes(limit)
            ),
        });
    }
    check_noise_steps(stochastic.dt, span, "settle + window")
}

/// Measured or simulated rig signals on one time grid, SI units.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RigSignals {
    /// Time, s, strictly increasing.
    pub time: Vec<f64>,
    /// Bit speed θ̇_bit, rad/s.
    pub bit_speed: Vec<f64>,
    /// Top speed, rad/s (the constant Ω for a simulation).
    pub top_speed: Vec<f64>,
    /// Torque on bit, N m.
    pub torque_on_bit: Vec<f64>,
    /// Weight on bit, N.
    pub weight_on_bit: Vec<f64>,
}

impl RigSignals {
    /// Mean sampling rate, Hz.
    pub fn sample_rate_hz(&self) -> f64 {
        let n = self.time.len();
        if n < 2 {
            return f64::NAN;
        }
        (n - 1) as f64 / (self.time[n - 1] - self.time[0])
    }

    /// The samples with start ≤ t ≤ end.
    pub fn window(&self, start: f64, end: f64) -> RigSignals {
        let r = window_range(&self.time, start, end);
        let cut = |x: &[f64]| x.get(r.clone()).map(<[f64]>::to_vec).unwrap_or_default();
        RigSignals {
            time: cut(&self.time),
            bit_speed: cut(&self.bit_speed),
            top_speed: cut(&self.top_speed),
            torque_on_bit: cut(&self.torque_on_bit),
            weight_on_bit: cut(&self.weight_on_bit),
        }
    }

    /// Every signal through [`lowpass_zero_phase`] at `cutoff_hz` (0: unchanged).
    pub fn lowpassed(&self, cutoff_hz: f64) -> RigSignals {
        if cutoff_hz <= 0.0 {
            return self.clone();
        }
        let fs = self.sample_rate_hz();
        let f = |x: &[f64]| lowpass_zero_phase(x, fs, cutoff_hz);
        RigSignals {
            time: self.time.clone(),
            bit_speed: f(&self.bit_speed),
            top_speed: f(&self.top_speed),
            torque_on_bit: f(&self.torque_on_bit),
            weight_on_bit: f(&self.weight_on_bit),
        }
    }
}

/// The quantities compared between measurement and simulation over one window.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SignalSummary {
    /// Peak of the bit-speed PSD above [`MIN_STICK_SLIP_HZ`] (one Hann-windowed segment over
    /// the window, peak refined by a Gaussian fit), Hz.
    pub dominant_frequency_hz: f64,
    /// Stick-slip severity S_ss, Eq (3.44), with Ω the mean top speed, %.
    pub stick_slip_severity_pct: f64,
    /// Mean top speed, rad/s.
    pub mean_top_speed_rad_s: f64,
    /// Mean bit speed, rad/s.
    pub mean_bit_speed_rad_s: f64,
    /// Mean torque on bit, N m.
    pub mean_torque_on_bit_n_m: f64,
    /// Standard deviation of the torque on bit, N m.
    pub std_torque_on_bit_n_m: f64,
    /// Mean weight on bit, N.
    pub mean_weight_on_bit_n: f64,
    /// Standard deviation of the weight on bit, N.
    pub std_weight_on_bit_n: f64,
    /// Loop-shape index of TOB vs bit speed: signed shoelace area per stick-slip cycle over
    /// 2π σ_w σ_TOB (for an elliptical loop, the sine of the phase lag of TOB behind speed);
    /// positive counter-clockwise.
    pub torque_loop_index: f64,
    /// The same for WOB vs bit speed (0 when the WOB does not vary).
    pub weight_loop_index: f64,
    /// Direction of the TOB-vs-bit-speed loop.
    pub torque_loop_direction: LoopDirection,
    /// Direction of the WOB-vs-bit-speed loop.
    pub weight_loop_direction: LoopDirection,
}

/// Lowest frequency taken for the stick-slip peak, Hz: excludes the mean and the slow drift of
/// the jack (Section A.3) in a window of a few seconds.
pub const MIN_STICK_SLIP_HZ: f64 = 0.75;

/// Summarizes signals (already windowed and filtered).
pub fn summarize(s: &RigSignals) -> SignalSummary {
    let fs = s.sample_rate_hz();
    let psd = stats::welch_psd(&s.bit_speed, fs, s.bit_speed.len());
    let f = stats::dominant_frequency(&psd, MIN_STICK_SLIP_HZ);
    let (mean_top, _) = mean_std(&s.top_speed);
    let (mean_w, std_w) = mean_std(&s.bit_speed);
    let (mean_t, std_t) = mean_std(&s.torque_on_bit);
    let (mean_f, std_f) = mean_std(&s.weight_on_bit);
    let duration = s.time.last().copied().unwrap_or(0.0) - s.time.first().copied().unwrap_or(0.0);
    let cycles = (f * duration).max(1.0);
    let index = |y: &[f64], sy: f64| {
        // A signal that varies by less than round-off of its mean encloses no loop.
        let (mean_y, _) = mean_std(y);
        if sy > 1e-9 * mean_y.abs().max(1.0) && std_w > 0.0 {
            signed_loop_area(&s.bit_speed, y) / (cycles * 2.0 * std::f64::consts::PI * std_w * sy)
        } else {
            0.0
        }
    };
    let torque_loop_index = index(&s.torque_on_bit, std_t);
    let weight_loop_index = index(&s.weight_on_bit, std_f);
    SignalSummary {
        dominant_frequency_hz: f,
        stick_slip_severity_pct: stats::stick_slip_severity(&s.bit_speed, mean_top),
        mean_top_speed_rad_s: mean_top,
        mean_bit_speed_rad_s: mean_w,
        mean_torque_on_bit_n_m: mean_t,
        std_torque_on_bit_n_m: std_t,
        mean_weight_on_bit_n: mean_f,
        std_weight_on_bit_n: std_f,
        torque_loop_index,
        weight_loop_index,
        torque_loop_direction: LoopDirection::of_area(torque_loop_index),
        weight_loop_direction: LoopDirection::of_area(weight_loop_index),
    }
}

/// A rig model ready to run.
#[derive(Debug, Clone)]
pub enum RigModel {
    /// Eq (A.1) + (A.11).
    OneDof(OneDofRig),
    /// Eqs (A.1)–(A.8).
    TwoDof(TwoDofRig),
}

impl RigModel {
    /// The case's model with the resolved `structure`.
    pub fn new(case: &RigCase, structure: RigStructure) -> Self {
        match case.model {
            RigModelKind::OneDof => RigModel::OneDof(OneDofRig::new(structure, case.one_dof)),
            RigModelKind::TwoDof => RigModel::TwoDof(TwoDofRig::new(structure, case.two_dof)),
        }
    }

    /// The lumped properties.
    pub fn structure(&self) -> &RigStructure {
        match self {
            RigModel::OneDof(m) => &m.structure,
            RigModel::TwoDof(m) => &m.structure,
        }
    }
}

/// A simulated window.
#[derive(Debug, Clone, PartialEq)]
pub struct RigRun {
    /// Signals on the window's time axis (t_sim − settle + window start).
    pub signals: RigSignals,
    /// Rate of penetration U̇ (2-DOF; zeros for 1-DOF), m/s.
    pub penetration_rate: Vec<f64>,
    /// Integrator work.
    pub stats: SolverStats,
}

/// Runs `model` from zero twist with θ̇ = Ω for `sim.settle` + (end − start) seconds and returns
/// the last (end − start) seconds placed on the time axis [start, end] of `window`, so they can
/// be drawn over the measurement. The bit starts at θ = 0 turning at Ω (2-DOF: penetrating at the
/// steady rate, [`TwoDofRig::initial_velocity`]).
pub fn simulate(
    model: &RigModel,
    sim: &RigSimulation,
    window: (f64, f64),
) -> Result<RigRun, IntegrationError> {
    let length = window.1 - window.0;
    let t_end = sim.settle + length;
    let tol = Tolerances {
        relative: sim.relative_tolerance,
        absolute: sim.absolute_tolerance,
        max_step: (0.25 * sim.output_interval).max(1e-4),
        initial_step: 1e-5,
        max_steps: 20_000_000,
    };
    let omega = model.structure().top_speed;
    let mut run = RigRun {
        signals: RigSignals::default(),
        penetration_rate: Vec::new(),
        stats: SolverStats::default(),
    };
    let start_index = (sim.settle / sim.output_interval - 1e-6).ceil().max(0.0) as u64;
    let mut k = 0u64;
    let mut record = |t: f64, w: f64, torque: f64, wob: f64, rop: f64| {
        if k >= start_index {
            let s = &mut run.signals;
            s.time.push(t - sim.settle + window.0);
            s.bit_speed.push(w);
            s.top_speed.push(omega);
            s.torque_on_bit.push(torque);
            s.weight_on_bit.push(wob);
            run.penetration_rate.push(rop);
        }
        k += 1;
        true
    };
    let end = match model {
        RigModel::OneDof(m) => {
            let mut system = m.clone();
            let span = Span {
                t0: 0.0,
                t_end,
                dt_out: sim.output_interval,
                q0: &[0.0],
                v0: &[omega],
            };
            let law = m.clone();
            integrate(&mut system, span, &tol, &mut |t, _q, v| {
                record(t, v[0], law.torque_on_bit(v[0]), law.law.weight_on_bit, 0.0)
            })?
        }
        RigModel::TwoDof(m) => {
            let mut system = m.clone();
            let v0 = m.initial_velocity();
            let span = Span {
                t0: 0.0,
                t_end,
                dt_out: sim.output_interval,
                q0: &[0.0, 0.0],
                v0: &v0,
            };
            integrate(&mut system, span, &tol, &mut |t, _q, v| {
                let load = m.bit_load(v[0], v[1]);
                record(t, v[0], load.torque, load.axial_force, v[1])
            })?
        }
    };
    run.stats = end.stats;
    Ok(run)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(toml: &str) -> (RigRun, SignalSummary) {
        let case = RigCase::from_toml(toml).unwrap();
        let structure = case.resolve_top_speed(None).unwrap();
        let run = simulate(
            &RigModel::new(&case, structure),
            &case.simulation,
            (37.0, 41.0),
        )
        .unwrap();
        let s = summarize(&run.signals.lowpassed(10.0));
        (run, s)
    }

    #[test]
    fn linear_pendulum_rings_at_the_analytic_natural_frequency() {
        // No bit torque and no damping: θ − Ω t oscillates at √(k_t/I)/(2π) ≈ 2.94 Hz.
        let case = RigCase::from_toml(
            "[rig]\nmodel = \"1dof\"\ntorsional_damping = 0\n[one_dof]\nb0 = 1e-12",
        )
        .unwrap();
        let mut structure = case.resolve_top_speed(None).unwrap();
        assert!((structure.natural_frequency_hz() - 2.94).abs() < 0.005);
        structure.top_speed = 1.0;
        let sim = RigSimulation {
            settle: 0.0,
            ..case.simulation
        };
        let run = simulate(&RigModel::new(&case, structure), &sim, (0.0, 10.0)).unwrap();
        let x: Vec<f64> = run.signals.bit_speed.iter().map(|w| w - 1.0).collect();
        let t = &run.signals.time;
        let ups: Vec<f64> = (1..x.len())
            .filter(|&i| x[i - 1] < 0.0 && x[i] >= 0.0)
            .map(|i| t[i - 1] + (t[i] - t[i - 1]) * x[i - 1] / (x[i - 1] - x[i]))
            .collect();
        let f = (ups.len() - 1) as f64 / (ups[ups.len() - 1] - ups[0]);
        assert!(
            (f / structure.natural_frequency_hz() - 1.0).abs() < 1e-4,
            "{f} Hz vs {}",
            structure.natural_frequency_hz()
        );
    }

    /// Minimum bit speed over Ω in a simulated window.
    fn min_speed_ratio(run: &RigRun) -> f64 {
        let min = run
            .signals
            .bit_speed
            .iter()
            .copied()
            .fold(f64::MAX, f64::min);
        min / run.signals.top_speed[0]
    }

    /// The dissertation's parameters near the rig's frequency (√(k_t/I)/2π ≈ 2.94 Hz, run 175
    /// 2.70 Hz). Stick-slip is "severe" in the dissertation for S_ss > 50 % (Section 3.5).
    ///
    /// - 1-DOF, Fig A.7: S_ss ≈ 117 % and the bit stops once per cycle: stick-slip.
    /// - 2-DOF, Fig A.12: S_ss ≈ 69 %, severe by that definition, though the bit does not stop.
    /// - 2-DOF, Fig A.9: S_ss ≈ 50 % (49.7 % here), the bit slowing to about half of Ω and never
    ///   sticking: a torsional oscillation at the stick-slip frequency, **not** stick-slip by the
    ///   dissertation's own threshold, although Appendix A calls its amplitude "compatible with
    ///   experimental results" (run 105's severity is not given; run 175's is 117 %). This test
    ///   pins that rather than pass it off as stick-slip.
    #[test]
    fn both_models_stick_slip_near_the_rig_frequency_with_the_dissertation_parameters() {
        let near_3_hz = |s: &SignalSummary, what: &str| {
            assert!(
                s.dominant_frequency_hz > 2.5 && s.dominant_frequency_hz < 3.1,
                "{what}: {s:?}"
            );
        };
        let (one, s) = run("[rig]\nmodel = \"1dof\"");
        near_3_hz(&s, "1dof");
        assert!(s.stick_slip_severity_pct > 100.0, "1dof: {s:?}");
        assert!(
            min_speed_ratio(&one) < 0.1,
            "1dof: {}",
            min_speed_ratio(&one)
        );

        let (_, s) = run("[rig]\nmodel = \"2dof\"\n[two_dof]\npreset = \"fig-a12\"");
        near_3_hz(&s, "2dof fig-a12");
        assert!(s.stick_slip_severity_pct > 60.0, "2dof fig-a12: {s:?}");

        let (one, s) = run("[rig]\nmodel = \"2dof\"");
        near_3_hz(&s, "2dof fig-a9");
        assert!(
            s.stick_slip_severity_pct > 45.0 && s.stick_slip_severity_pct < 52.0,
            "2dof fig-a9: {s:?}"
        );
        let ratio = min_speed_ratio(&one);
        assert!(ratio > 0.3 && ratio < 0.7, "2dof fig-a9: min/Ω = {ratio}");
    }

    #[test]
    fn two_dof_wob_balances_the_jack_and_the_body_penetrates() {
        let (run, s) = run("[rig]\nmodel = \"2dof\"");
        // Quasi-static axial balance: mean WOB ≈ H̄0 − M g, the jack's harmonic on top.
        let expected = 524.42 - 4.419 * 9.81;
        assert!(
            (s.mean_weight_on_bit_n / expected - 1.0).abs() < 0.05,
            "{s:?}"
        );
        assert!(
            s.std_weight_on_bit_n > 0.5 * 0.17 * 524.42 / 2f64.sqrt(),
            "{s:?}"
        );
        // Drilling, never backing out by more than round-off; mm/s as a lab rig would.
        let (rop, _) = signal::mean_std(&run.penetration_rate);
        assert!(rop > 2e-4 && rop < 5e-3, "{rop} m/s");
        assert!(run.penetration_rate.iter().all(|&v| v > -1e-9));
    }

    #[test]
    fn a2_as_printed_cannot_hold_the_test_body() {
        // The WOB of Eq (A.6) at Ω and 1.5 mm/s: ~1e-9 N with a2 = 5e6 as printed (the jack's
        // ≈ 480 N net force would accelerate the body without limit), hundreds of N with 5e-6.
        let wob = |a2: f64| {
            let law = TwoDofLaw {
                a2,
                ..TwoDofLaw::fig_a9()
            };
            let structure = RigCase::default().resolve_top_speed(None).unwrap();
            TwoDofRig::new(structure, law)
                .bit_load(8.59, 1.5e-3)
                .axial_force
        };
        assert!(wob(5e6).abs() < 1e-6, "{}", wob(5e6));
        assert!(wob(5e-6) > 300.0 && wob(5e-6) < 800.0, "{}", wob(5e-6));
    }

    #[test]
    fn bad_settings_name_the_key() {
        let err = |t: &str| RigCase::from_toml(t).unwrap_err().to_string();
        assert!(err("[rig]\nmodel = \"3dof\"").contains("rig.model"));
        assert!(err("[two_dof]\npreset = \"x\"").contains("two_dof.preset"));
        assert!(err("[data]\nwindow = \"41:37\"").contains("data.window"));
        assert!(err("[data.bit_speed]\nunit = \"furlong\"").contains("data.bit_speed.unit"));
        assert!(err("[calibration.bounds]\na1 = [1.0, 0.5]").contains("calibration.bounds.a1"));
        assert!(err("[two_dof]\njack_amplitude = 1.5").contains("two_dof.jack_amplitude"));
        assert!(err("[identify]\nlaw = \"model-2\"").contains("drill-string case"));
        assert!(err("[identify]\nprocess = \"gbm\"").contains("identify.process"));
        assert!(err("[identify]\nfit_interval = -1").contains("identify.fit_interval"));
        assert!(err("[stochastic]\nsamples = 1").contains("stochastic.samples"));
        let c = RigCase::from_toml("[rig]\ntop_speed = \"measured\"").unwrap();
        assert!(c.resolve_top_speed(None).is_err());
        assert_eq!(c.resolve_top_speed(Some(8.7)).unwrap().top_speed, 8.7);
    }

    #[test]
    fn runs_too_big_to_hold_or_to_draw_noise_for_are_refused() {
        let err = |t: &str| RigCase::from_toml(t).unwrap_err().to_string();
        // 14 s at 1 ps: 1.4·10¹³ outputs, about 1.6 PiB, would have grown until memory ran out.
        let fine = err("[simulation]\noutput_interval = \"1e-12 s\"");
        assert!(
            fine.contains("simulation.output_interval") && fine.contains("1.400e13 outputs"),
            "{fine}"
        );
        // 14 s at 1 µs is 1.4·10⁷ outputs, about 1.7 GiB: it fits the default limit, not 1 GiB
        // (two samples, whose spectra are small beside it).
        let micro = "[simulation]\noutput_interval = \"1e-6 s\"\n[stochastic]\nsamples = 2\n";
        assert!(RigCase::from_toml(micro).is_ok());
        let small = format!("{micro}[resources]\nmemory_limit = \"1 GiB\"");
        assert!(err(&small).contains("resources.memory_limit = 1.0 GiB"));
        // 14 s at 1 ns is 1.4·10¹⁰ RK4 steps, above the 2³³ normals of a sample's stream.
        let noise = err("[stochastic]\ndt = \"1e-9 s\"");
        assert!(
            noise.contains("stochastic.dt") && noise.contains("1.400e10 steps"),
            "{noise}"
        );
        // The window counts (`--window` sets it in the case): 10 s settle + 10⁴ s at 1 µs.
        let long = "[data]\nwindow = \"0:10000\"\n[stochastic]\ndt = \"1e-6 s\"\nsamples = 2";
        assert!(err(long).contains("2^33"), "{}", err(long));
        assert!(err("[resources]\nmemory_limit = \"1e30 B\"").contains("resources.memory_limit"));
        // 10⁸ samples keep 4-s spectra of 2001 bins each: about 3 TiB.
        assert!(err("[stochastic]\nsamples = 100000000").contains("stochastic.samples"));
        assert!(RigCase::from_toml("[stochastic]\nsamples = 10000").is_ok());
        for b in [-1, MAX_BOOTSTRAP + 1] {
            let e = err(&format!("[identify]\nbootstrap = {b}"));
            assert!(
                e.contains("identify.bootstrap") && e.contains("[0, 100000]"),
                "{e}"
            );
        }
        assert!(RigCase::from_toml("").unwrap().resources.memory_limit == 4.0 * 1024f64.powi(3));
    }
}
