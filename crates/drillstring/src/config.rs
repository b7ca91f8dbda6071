//! Case configuration: TOML text → raw settings → one validated [`Case`].
//!
//! Raw settings mirror the file (every quantity may carry a unit); [`Case::from_toml`] validates
//! them once, so everything downstream can trust a `Case` (STYLE: raw vs resolved settings).
//! A user file only needs the keys it changes: it is merged over the embedded default case,
//! [`DEFAULT_CASE_TOML`], which is the dissertation's case study. This module reads text, never
//! files.

use crate::top_drive::{self, ConstantSpeed, StringProperties, TopBoundary, TopDriveKind, Values};
use crate::units::{Dimension, convert, parse_quantity};
use serde::Deserialize;
use std::fmt;

/// The dissertation's case (Table 3.1, Sections 3.6 and 4.3) as a commented case file.
pub const DEFAULT_CASE_TOML: &str = include_str!("default_case.toml");

/// A configuration that cannot be used, with the key, the value and what would be valid.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// The text is not valid TOML; the message carries the line and column.
    #[error("{0}")]
    Syntax(String),
    /// A key that the case file does not know.
    #[error("unknown key `{key}`{}", suggestion.as_ref().map(|s| format!(" (did you mean `{s}`?)")).unwrap_or_default())]
    UnknownKey {
        /// The dotted key.
        key: String,
        /// The closest valid key, if one is close.
        suggestion: Option<String>,
    },
    /// A value of the wrong type or unreadable quantity.
    #[error("`{key}`: {message}")]
    Type {
        /// The dotted key.
        key: String,
        /// What is wrong.
        message: String,
    },
    /// A value outside its valid range.
    #[error("`{key}` = {value} is out of range: {range}")]
    Range {
        /// The dotted key.
        key: String,
        /// The value as read (SI unit shown).
        value: String,
        /// The valid range.
        range: String,
    },
}

/// A number, or a string with a unit.
#[derive(Debug, Clone)]
enum RawQuantity {
    Number(f64),
    Text(String),
}

impl<'de> Deserialize<'de> for RawQuantity {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct Quantity;
        impl serde::de::Visitor<'_> for Quantity {
            type Value = RawQuantity;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a number, or a string with a unit such as \"100 kN\"")
            }
            fn visit_f64<E>(self, v: f64) -> Result<RawQuantity, E> {
                Ok(RawQuantity::Number(v))
            }
            fn visit_i64<E>(self, v: i64) -> Result<RawQuantity, E> {
                Ok(RawQuantity::Number(v as f64))
            }
            fn visit_u64<E>(self, v: u64) -> Result<RawQuantity, E> {
                Ok(RawQuantity::Number(v as f64))
            }
            fn visit_str<E>(self, v: &str) -> Result<RawQuantity, E> {
                Ok(RawQuantity::Text(v.to_string()))
            }
        }
        deserializer.deserialize_any(Quantity)
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCase {
    string: RawString,
    damping: RawDamping,
    operation: RawOperation,
    model: RawModel,
    bit_rock: RawBitRock,
    top_drive: toml::Table,
    simulation: RawSimulation,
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
struct RawString {
    gravity: RawQuantity,
    section: Vec<RawSection>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSection {
    name: Option<String>,
    length: RawQuantity,
    outer_diameter: RawQuantity,
    inner_diameter: RawQuantity,
    youngs_modulus: RawQuantity,
    density: RawQuantity,
    poisson_ratio: RawQuantity,
    elements: i64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawDamping {
    alpha: RawQuantity,
    beta: RawQuantity,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawOperation {
    top_speed: RawQuantity,
    weight_on_bit: RawQuantity,
    initial_axial_speed: RawQuantity,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawModel {
    kind: String,
    torsional_modes: i64,
    axial_modes: i64,
    geometric_stiffness: bool,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawBitRock {
    law: String,
    tucker_wang: RawTuckerWang,
    model_2: RawModel2,
    rig_1dof: RawRig1Dof,
    rgd: RawRgd,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRgd {
    blades: RawQuantity,
    radius: RawQuantity,
    intrinsic_specific_energy: RawQuantity,
    cutting_ratio: RawQuantity,
    contact_strength: RawQuantity,
    wearflat_length: RawQuantity,
    friction_coefficient: RawQuantity,
    geometry_factor: RawQuantity,
    sticking_speed: RawQuantity,
    contact_depth: RawQuantity,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTuckerWang {
    a1: RawQuantity,
    a2: RawQuantity,
    a3: RawQuantity,
    a4: RawQuantity,
    a5: RawQuantity,
    epsilon: RawQuantity,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawModel2 {
    mu: RawQuantity,
    alpha1: RawQuantity,
    alpha2: RawQuantity,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRig1Dof {
    b0: RawQuantity,
    b1: RawQuantity,
    b2: RawQuantity,
    b3: RawQuantity,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSimulation {
    duration: RawQuantity,
    output_interval: RawQuantity,
    window: RawQuantity,
    stuck_speed: RawQuantity,
    relative_tolerance: RawQuantity,
    absolute_tolerance: RawQuantity,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawStochastic {
    process: String,
    samples: i64,
    seed: i64,
    dt: RawQuantity,
    scheme: String,
    output_interval: RawQuantity,
    warmup: RawQuantity,
    presimulation: RawQuantity,
    duration: RawQuantity,
    a4m: RawQuantity,
    ou: RawOu,
    cp: RawCp,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawOu {
    b1: RawQuantity,
    b2: RawQuantity,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCp {
    nu1: RawQuantity,
    nu2: RawQuantity,
}

/// One uniform section of the string (a row of Table 3.1), SI units.
#[derive(Debug, Clone, PartialEq)]
pub struct Section {
    /// A label for plots and tables.
    pub name: String,
    /// Length, m.
    pub length: f64,
    /// Outer diameter, m.
    pub outer_diameter: f64,
    /// Inner diameter, m.
    pub inner_diameter: f64,
    /// Young's modulus E, Pa.
    pub youngs_modulus: f64,
    /// Mass density ρ, kg/m³.
    pub density: f64,
    /// Poisson's ratio ν; the shear modulus is G = E/(2(1+ν)).
    pub poisson_ratio: f64,
    /// Number of finite elements.
    pub elements: usize,
}

/// Rayleigh damping coefficients of D = α M + β K_e.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Damping {
    /// α, 1/s.
    pub alpha: f64,
    /// β, s.
    pub beta: f64,
}

/// Operating point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Operation {
    /// Constant top speed Ω, rad/s.
    pub top_speed: f64,
    /// Desired weight on bit W̄ob, N.
    pub weight_on_bit: f64,
    /// Initial axial speed of every node, m/s.
    pub initial_axial_speed: f64,
}

/// Which equations of motion are integrated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ModelKind {
    /// Modal reduction of Section 3.5, Eq (3.42).
    Reduced,
    /// All finite-element degrees of freedom, Eq (3.35)/(3.36).
    Full,
}

impl ModelKind {
    /// The name used in case files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            ModelKind::Reduced => "reduced",
            ModelKind::Full => "full",
        }
    }
}

/// Model options.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModelOptions {
    /// Reduced or full.
    pub kind: ModelKind,
    /// Flexible torsional modes kept, n_TM.
    pub torsional_modes: usize,
    /// Flexible axial modes kept, n_AM.
    pub axial_modes: usize,
    /// Include K_g of Eq (3.24) (full model only).
    pub geometric_stiffness: bool,
}

/// The bit–rock law and its parameters, SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BitRockSettings {
    /// Tucker & Wang, Eqs (3.30)–(3.34).
    TuckerWang {
        /// a1, m/s.
        a1: f64,
        /// a2, m/(N s).
        a2: f64,
        /// a3, m/rad.
        a3: f64,
        /// a4, N rad.
        a4: f64,
        /// a5, N m.
        a5: f64,
        /// ε of Eq (3.32), rad/s.
        epsilon: f64,
    },
    /// "Model 2" of Section 3.6.1, Eq (3.43), with the bit axially locked.
    Model2 {
        /// μ, dimensionless.
        mu: f64,
        /// α1, s/rad.
        alpha1: f64,
        /// α2, s²/rad².
        alpha2: f64,
    },
    /// Richard, Germay & Detournay: cutting and friction, Eqs (2.4)–(2.7), with the
    /// regenerative depth of cut of Eqs (2.23)–(2.24).
    Rgd(RgdSettings),
    /// The 1-DOF rig law, Eq (A.11), with a constant weight on bit.
    Rig1Dof {
        /// b0, m.
        b0: f64,
        /// b1, s/rad.
        b1: f64,
        /// b2, dimensionless.
        b2: f64,
        /// b3, s²/rad².
        b3: f64,
    },
}

/// Parameters of the Richard–Germay–Detournay law, SI units (see `bit_rock::Rgd`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RgdSettings {
    /// Number of blades n, ≥ 1.
    pub blades: u32,
    /// Bit radius a, m.
    pub radius: f64,
    /// Intrinsic specific energy ε, Pa.
    pub intrinsic_specific_energy: f64,
    /// ζ, in (0, 1].
    pub cutting_ratio: f64,
    /// Wearflat contact strength σ, Pa.
    pub contact_strength: f64,
    /// Total wearflat length ℓ, m.
    pub wearflat_length: f64,
    /// Wearflat friction coefficient μ.
    pub friction_coefficient: f64,
    /// Bit geometry factor γ.
    pub geometry_factor: f64,
    /// Sticking speed ω_r of the torque regularization, rad/s.
    pub sticking_speed: f64,
    /// Depth d_r over which the wearflat contact engages, m.
    pub contact_depth: f64,
}

/// Samples a steady-state window must hold (window / output interval).
pub const MIN_WINDOW_SAMPLES: f64 = 64.0;

/// The law names accepted by `bit_rock.law`.
pub const LAW_NAMES: [&str; 4] = ["tucker-wang", "model-2", "rig-1dof", "rgd"];

impl BitRockSettings {
    /// The name used in case files.
    pub fn name(&self) -> &'static str {
        match self {
            BitRockSettings::TuckerWang { .. } => LAW_NAMES[0],
            BitRockSettings::Model2 { .. } => LAW_NAMES[1],
            BitRockSettings::Rig1Dof { .. } => LAW_NAMES[2],
            BitRockSettings::Rgd(_) => LAW_NAMES[3],
        }
    }
}

/// Deterministic run settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimulationOptions {
    /// Simulated time, s.
    pub duration: f64,
    /// Output interval, s.
    pub output_interval: f64,
    /// Steady-state window at the end of the run, s.
    pub window: f64,
    /// Bit speed below which the bit counts as stuck, rad/s.
    pub stuck_speed: f64,
    /// Relative error tolerance.
    pub relative_tolerance: f64,
    /// Absolute error tolerance.
    pub absolute_tolerance: f64,
}

/// The stochastic process driving the cutting coefficient.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ProcessSettings {
    /// Ornstein–Uhlenbeck, Eq (4.9): dY = −b1 Y dt + b2 dW.
    OrnsteinUhlenbeck {
        /// b1, 1/s.
        b1: f64,
        /// b2, 1/√s.
        b2: f64,
    },
    /// Coupled process, Eq (4.17): dG = −ν1 w² G dt + ν2 w dW.
    Coupled {
        /// ν1, s²/rad².
        nu1: f64,
        /// ν2, s/rad.
        nu2: f64,
    },
}

/// The SDE scheme names accepted by `stochastic.scheme` (see `stochastic::SchemeChoice`).
pub const SCHEME_NAMES: [&str; 3] = ["exponential-implicit", "modified-heun", "euler-maruyama"];

/// The process names accepted by `stochastic.process`.
pub const PROCESS_NAMES: [&str; 2] = ["ou", "cp"];

/// Stochastic (Monte Carlo) settings, Section 4.3.
#[derive(Debug, Clone, PartialEq)]
pub struct StochasticOptions {
    /// The selected process (`stochastic.process`).
    pub process: ProcessSettings,
    /// Both processes' parameters, so a run can compare them.
    pub ou: ProcessSettings,
    /// Coupled-process parameters.
    pub cp: ProcessSettings,
    /// Number of samples.
    pub samples: usize,
    /// Seed of the noise; sample i depends only on (seed, i).
    pub seed: u64,
    /// SDE time step Δ, s.
    pub dt: f64,
    /// SDE scheme name.
    pub scheme: String,
    /// Interval at which ensemble statistics are kept, s.
    pub output_interval: f64,
    /// Deterministic warm-up, s.
    pub warmup: f64,
    /// Pre-simulation of H at constant bit speed, s.
    pub presimulation: f64,
    /// Stochastic run length, s.
    pub duration: f64,
    /// Mean cutting coefficient a4m, N rad.
    pub a4m: f64,
}

/// A validated case: everything the library needs, in SI units.
#[derive(Debug, Clone, PartialEq)]
pub struct Case {
    /// Sections from top to bit.
    pub sections: Vec<Section>,
    /// g, m/s².
    pub gravity: f64,
    /// Rayleigh damping.
    pub damping: Damping,
    /// Operating point.
    pub operation: Operation,
    /// Model options.
    pub model: ModelOptions,
    /// Bit–rock law.
    pub bit_rock: BitRockSettings,
    /// What turns the top of the string.
    pub top_drive: TopDriveSettings,
    /// Deterministic run settings.
    pub simulation: SimulationOptions,
    /// Stochastic settings.
    pub stochastic: StochasticOptions,
    /// What a run may use.
    pub resources: Resources,
}

/// Limits on what a run may use.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Resources {
    /// Memory a run may allocate, bytes; larger runs are refused before they start.
    pub memory_limit: f64,
}

impl Resources {
    /// Limits with `memory_limit` bytes (> 0, read from `resources.memory_limit`), which may
    /// be at most 1 PiB: the guard it sets must keep every buffer a run reserves far below what
    /// an allocation can address.
    pub(crate) fn new(memory_limit: f64) -> Result<Resources, ConfigError> {
        if memory_limit <= MAX_MEMORY_LIMIT {
            Ok(Resources { memory_limit })
        } else {
            Err(ConfigError::Range {
                key: "resources.memory_limit".into(),
                value: format_value(memory_limit, "B"),
                range: format!("(0, {MAX_MEMORY_LIMIT} B] (1 PiB)"),
            })
        }
    }
}

impl Default for Case {
    fn default() -> Self {
        match Case::from_toml("") {
            Ok(case) => case,
            Err(e) => unreachable!("the embedded default case is valid: {e}"),
        }
    }
}

/// Refuses a `stochastic.dt` of `dt` seconds that takes more steps over `span` seconds (named
/// `over`) than a sample's noise stream holds normals ([`crate::rng::NORMALS_PER_STREAM`]):
/// such a run would panic when the stream runs out, hours in.
pub(crate) fn check_noise_steps(dt: f64, span: f64, over: &str) -> Result<(), ConfigError> {
    let steps = span / dt;
    if steps > crate::rng::NORMALS_PER_STREAM as f64 {
        return Err(ConfigError::Range {
            key: "stochastic.dt".to_string(),
            value: format_value(dt, "s"),
            range: format!(
                "must give at most 2^33 steps over {over} = {span} s (the normals a sample's \
                 noise stream holds; this is {steps:.3e} steps)"
            ),
        });
    }
    Ok(())
}

/// Finite elements of the mesh of `sections` (saturating: the memory check refuses a mesh
/// whose count would overflow long before it is built).
fn total_elements(sections: &[Section]) -> usize {
    sections
        .iter()
        .fold(0, |sum, s| sum.saturating_add(s.elements))
}

impl Case {
    /// Finite elements of the mesh, summed over the sections.
    pub fn elements(&self) -> usize {
        total_elements(&self.sections)
    }

    /// Reads a case from TOML text merged over the default case.
    pub fn from_toml(text: &str) -> Result<Case, ConfigError> {
        let table = Self::merged_table(text)?;
        Self::from_table(table)
    }

    /// The default case merged with `text`, as a TOML table (for tools that edit keys).
    pub fn merged_table(text: &str) -> Result<toml::Table, ConfigError> {
        let mut base: toml::Table = DEFAULT_CASE_TOML
            .parse()
            .map_err(|e: toml::de::Error| ConfigError::Syntax(e.to_string()))?;
        let user: toml::Table = text
            .parse()
            .map_err(|e: toml::de::Error| ConfigError::Syntax(e.to_string()))?;
        merge(&mut base, user);
        Ok(base)
    }

    /// Validates a complete case table.
    pub fn from_table(table: toml::Table) -> Result<Case, ConfigError> {
        let raw: RawCase =
            serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|e| {
                let key = e.path().to_string();
                let inner = e.into_inner().to_string();
                unknown_key_error(&key, &inner).unwrap_or(ConfigError::Type {
                    key,
                    message: inner.trim().to_string(),
                })
            })?;
        resolve(raw)
    }
}

/// Deep merge: tables merge key by key; any other value (arrays included) replaces.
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

/// serde reports unknown fields as "unknown field `x`, expected one of `a`, `b`": turn that
/// into an error naming the full key and the closest valid one.
fn unknown_key_error(path: &str, message: &str) -> Option<ConfigError> {
    let rest = message.strip_prefix("unknown field `")?;
    let (field, rest) = rest.split_once('`')?;
    let expected: Vec<&str> = rest.split('`').skip(1).step_by(2).collect();
    let suggestion =
        closest_name(field, expected.iter().copied()).map(|cand| join_key(parent_key(path), cand));
    Some(ConfigError::UnknownKey {
        key: join_key(parent_key(path), field),
        suggestion,
    })
}

/// The candidate closest to a mistyped `name`, if it is close enough to be what was meant
/// (edit distance at most max(3, a third of the candidate's length)).
pub(crate) fn closest_name<'a>(
    name: &str,
    candidates: impl IntoIterator<Item = &'a str>,
) -> Option<&'a str> {
    candidates
        .into_iter()
        .map(|cand| (strsim::levenshtein(name, cand), cand))
        .filter(|(d, cand)| *d <= 3.max(cand.len() / 3))
        .min()
        .map(|(_, cand)| cand)
}

fn parent_key(path: &str) -> &str {
    // serde_path_to_error reports the path of the unknown field itself.
    match path.rfind('.') {
        Some(i) => &path[..i],
        None if path == "." => "",
        None => "",
    }
}

fn join_key(parent: &str, field: &str) -> String {
    if parent.is_empty() {
        field.to_string()
    } else {
        format!("{parent}.{field}")
    }
}

/// The largest `resources.memory_limit`, 1 PiB ([`Resources::new`]).
const MAX_MEMORY_LIMIT: f64 = 1_125_899_906_842_624.0;

/// Reads one quantity; `default_unit` applies to plain numbers.
fn quantity(
    key: &str,
    raw: &RawQuantity,
    dim: Dimension,
    default_unit: &str,
) -> Result<f64, ConfigError> {
    match raw {
        RawQuantity::Number(x) if x.is_finite() => {
            convert(*x, dim, default_unit).map_err(|e| ConfigError::Type {
                key: key.to_string(),
                message: e.to_string(),
            })
        }
        RawQuantity::Number(x) => Err(ConfigError::Range {
            key: key.to_string(),
            value: x.to_string(),
            range: "a finite number".to_string(),
        }),
        RawQuantity::Text(s) => {
            parse_quantity(s, dim, default_unit).map_err(|e| ConfigError::Type {
                key: key.to_string(),
                message: e.to_string(),
            })
        }
    }
}

/// Range checks that name the key, the value (with SI unit) and the valid range.
struct Check<'a> {
    key: &'a str,
    value: f64,
    unit: &'static str,
}

impl Check<'_> {
    fn err(&self, range: impl Into<String>) -> ConfigError {
        ConfigError::Range {
            key: self.key.to_string(),
            value: format_value(self.value, self.unit),
            range: range.into(),
        }
    }
    fn positive(self) -> Result<f64, ConfigError> {
        if self.value > 0.0 {
            Ok(self.value)
        } else {
            Err(self.err(format!("must be > 0 {}", self.unit).trim_end().to_string()))
        }
    }
    fn non_negative(self) -> Result<f64, ConfigError> {
        if self.value >= 0.0 {
            Ok(self.value)
        } else {
            Err(self.err(format!("must be ≥ 0 {}", self.unit).trim_end().to_string()))
        }
    }
    fn open_range(self, lo: f64, hi: f64) -> Result<f64, ConfigError> {
        if self.value > lo && self.value < hi {
            Ok(self.value)
        } else {
            Err(self.err(format!("must lie in ({lo}, {hi})")))
        }
    }
}

fn format_value(value: f64, unit: &str) -> String {
    if unit.is_empty() {
        format!("{value}")
    } else {
        format!("{value} {unit}")
    }
}

fn count(key: &str, value: i64, min: i64) -> Result<usize, ConfigError> {
    if value >= min {
        usize::try_from(value).map_err(|_| ConfigError::Range {
            key: key.to_string(),
            value: value.to_string(),
            range: format!("an integer ≥ {min}"),
        })
    } else {
        Err(ConfigError::Range {
            key: key.to_string(),
            value: value.to_string(),
            range: format!("must be an integer ≥ {min}"),
        })
    }
}

fn resolve(raw: RawCase) -> Result<Case, ConfigError> {
    use Dimension as D;
    let q = |key: &str, raw: &RawQuantity, dim: D| quantity(key, raw, dim, dim.si_symbol());
    let pos = |key: &str, raw: &RawQuantity, dim: D| -> Result<f64, ConfigError> {
        Check {
            key,
            value: q(key, raw, dim)?,
            unit: dim.si_symbol(),
        }
        .positive()
    };

    if raw.string.section.is_empty() {
        return Err(ConfigError::Range {
            key: "string.section".to_string(),
            value: "[]".to_string(),
            range: "at least one section".to_string(),
        });
    }
    let mut sections = Vec::with_capacity(raw.string.section.len());
    for (i, s) in raw.string.section.iter().enumerate() {
        let k = |field: &str| format!("string.section[{i}].{field}");
        let outer_diameter = pos(&k("outer_diameter"), &s.outer_diameter, D::Length)?;
        let inner_key = k("inner_diameter");
        let inner_diameter = Check {
            key: &inner_key,
            value: q(&inner_key, &s.inner_diameter, D::Length)?,
            unit: "m",
        }
        .non_negative()?;
        if inner_diameter >= outer_diameter {
            return Err(ConfigError::Range {
                key: inner_key,
                value: format_value(inner_diameter, "m"),
                range: format!("must be smaller than outer_diameter = {outer_diameter} m"),
            });
        }
        let nu_key = k("poisson_ratio");
        let poisson_ratio = Check {
            key: &nu_key,
            value: q(&nu_key, &s.poisson_ratio, D::Dimensionless)?,
            unit: "",
        }
        .open_range(-1.0, 0.5)?;
        sections.push(Section {
            name: s
                .name
                .clone()
                .unwrap_or_else(|| format!("section {}", i + 1)),
            length: pos(&k("length"), &s.length, D::Length)?,
            outer_diameter,
            inner_diameter,
            youngs_modulus: pos(&k("youngs_modulus"), &s.youngs_modulus, D::Pressure)?,
            density: pos(&k("density"), &s.density, D::Density)?,
            poisson_ratio,
            elements: count(&k("elements"), s.elements, 1)?,
        });
    }
    let gravity = Check {
        key: "string.gravity",
        value: q("string.gravity", &raw.string.gravity, D::Acceleration)?,
        unit: "m/s^2",
    }
    .non_negative()?;

    let damping = Damping {
        alpha: Check {
            key: "damping.alpha",
            value: q("damping.alpha", &raw.damping.alpha, D::InverseTime)?,
            unit: "1/s",
        }
        .non_negative()?,
        beta: Check {
            key: "damping.beta",
            value: q("damping.beta", &raw.damping.beta, D::Time)?,
            unit: "s",
        }
        .non_negative()?,
    };

    let operation = Operation {
        top_speed: pos(
            "operation.top_speed",
            &raw.operation.top_speed,
            D::AngularSpeed,
        )?,
        weight_on_bit: Check {
            key: "operation.weight_on_bit",
            value: q(
                "operation.weight_on_bit",
                &raw.operation.weight_on_bit,
                D::Force,
            )?,
            unit: "N",
        }
        .non_negative()?,
        initial_axial_speed: q(
            "operation.initial_axial_speed",
            &raw.operation.initial_axial_speed,
            D::Speed,
        )?,
    };
    // The hook carries the string's weight less W̄ob: at or above the weight the hook would have
    // to push the string down, which no rig does and the prestress of Section 3.2 cannot hold.
    let weight: f64 = sections
        .iter()
        .map(|s| {
            let area =
                std::f64::consts::PI / 4.0 * (s.outer_diameter.powi(2) - s.inner_diameter.powi(2));
            s.density * gravity * area * s.length
        })
        .sum();
    if operation.weight_on_bit > 0.0 && operation.weight_on_bit >= weight {
        return Err(ConfigError::Range {
            key: "operation.weight_on_bit".to_string(),
            value: format!("{:.1} kN", operation.weight_on_bit / 1e3),
            range: format!(
                "must be below the string's weight, {:.1} kN (the hook load would be negative)",
                weight / 1e3
            ),
        });
    }

    let kind = match raw.model.kind.as_str() {
        "reduced" => ModelKind::Reduced,
        "full" => ModelKind::Full,
        other => return Err(name_error("model.kind", other, &["reduced", "full"])),
    };
    let model = ModelOptions {
        kind,
        torsional_modes: count("model.torsional_modes", raw.model.torsional_modes, 0)?,
        axial_modes: count("model.axial_modes", raw.model.axial_modes, 0)?,
        geometric_stiffness: raw.model.geometric_stiffness,
    };
    // Flexible modes available: torsional n−1 (top fixed), axial n−1 (one rigid mode) of the
    // n = elements + 1 nodes.
    let available = total_elements(&sections);
    for (key, wanted) in [
        ("model.torsional_modes", model.torsional_modes),
        ("model.axial_modes", model.axial_modes),
    ] {
        if wanted > available {
            return Err(ConfigError::Range {
                key: key.to_string(),
                value: wanted.to_string(),
                range: format!(
                    "the mesh has {available} flexible modes of this kind (0..={available})"
                ),
            });
        }
    }
    if model.geometric_stiffness && model.kind == ModelKind::Reduced {
        return Err(ConfigError::Range {
            key: "model.geometric_stiffness".to_string(),
            value: "true".to_string(),
            range: "requires model.kind = \"full\" (the reduced model of Section 3.5 neglects K_g)"
                .to_string(),
        });
    }

    let bit_rock = match raw.bit_rock.law.as_str() {
        "tucker-wang" => {
            let t = &raw.bit_rock.tucker_wang;
            let k = |f: &str| format!("bit_rock.tucker_wang.{f}");
            BitRockSettings::TuckerWang {
                a1: q(&k("a1"), &t.a1, D::Speed)?,
                a2: pos(&k("a2"), &t.a2, D::SpeedPerForce)?,
                a3: q(&k("a3"), &t.a3, D::LengthPerAngle)?,
                a4: q(&k("a4"), &t.a4, D::ForceAngle)?,
                a5: q(&k("a5"), &t.a5, D::Torque)?,
                epsilon: pos(&k("epsilon"), &t.epsilon, D::AngularSpeed)?,
            }
        }
        "model-2" => {
            let m = &raw.bit_rock.model_2;
            let k = |f: &str| format!("bit_rock.model_2.{f}");
            BitRockSettings::Model2 {
                mu: Check {
                    key: &k("mu"),
                    value: q(&k("mu"), &m.mu, D::Dimensionless)?,
                    unit: "",
                }
                .non_negative()?,
                alpha1: q(&k("alpha1"), &m.alpha1, D::TimePerAngle)?,
                alpha2: Check {
                    key: &k("alpha2"),
                    value: q(&k("alpha2"), &m.alpha2, D::TimeSquaredPerAngleSquared)?,
                    unit: "s^2/rad^2",
                }
                .non_negative()?,
            }
        }
        "rig-1dof" => {
            let r = &raw.bit_rock.rig_1dof;
            let k = |f: &str| format!("bit_rock.rig_1dof.{f}");
            BitRockSettings::Rig1Dof {
                b0: q(&k("b0"), &r.b0, D::Length)?,
                b1: pos(&k("b1"), &r.b1, D::TimePerAngle)?,
                b2: q(&k("b2"), &r.b2, D::Dimensionless)?,
                b3: Check {
                    key: &k("b3"),
                    value: q(&k("b3"), &r.b3, D::TimeSquaredPerAngleSquared)?,
                    unit: "s^2/rad^2",
                }
                .non_negative()?,
            }
        }
        "rgd" => {
            let r = &raw.bit_rock.rgd;
            let k = |f: &str| format!("bit_rock.rgd.{f}");
            let non_negative = |f: &str, raw: &RawQuantity, dim: D, unit| {
                Check {
                    key: &k(f),
                    value: q(&k(f), raw, dim)?,
                    unit,
                }
                .non_negative()
            };
            let blades = q(&k("blades"), &r.blades, D::Dimensionless)?;
            if !(blades >= 1.0 && blades.fract() == 0.0 && blades <= f64::from(u16::MAX)) {
                return Err(ConfigError::Range {
                    key: k("blades"),
                    value: blades.to_string(),
                    range: "must be an integer ≥ 1 (the number of blades)".to_string(),
                });
            }
            let cutting_ratio = q(&k("cutting_ratio"), &r.cutting_ratio, D::Dimensionless)?;
            if !(cutting_ratio > 0.0 && cutting_ratio <= 1.0) {
                return Err(ConfigError::Range {
                    key: k("cutting_ratio"),
                    value: cutting_ratio.to_string(),
                    range: "must lie in (0, 1] (0.5–1 typical for drag bits)".to_string(),
                });
            }
            BitRockSettings::Rgd(RgdSettings {
                blades: blades as u32,
                radius: pos(&k("radius"), &r.radius, D::Length)?,
                intrinsic_specific_energy: non_negative(
                    "intrinsic_specific_energy",
                    &r.intrinsic_specific_energy,
                    D::Pressure,
                    "Pa",
                )?,
                cutting_ratio,
                contact_strength: non_negative(
                    "contact_strength",
                    &r.contact_strength,
                    D::Pressure,
                    "Pa",
                )?,
                wearflat_length: non_negative(
                    "wearflat_length",
                    &r.wearflat_length,
                    D::Length,
                    "m",
                )?,
                friction_coefficient: non_negative(
                    "friction_coefficient",
                    &r.friction_coefficient,
                    D::Dimensionless,
                    "",
                )?,
                geometry_factor: non_negative(
                    "geometry_factor",
                    &r.geometry_factor,
                    D::Dimensionless,
                    "",
                )?,
                sticking_speed: pos(&k("sticking_speed"), &r.sticking_speed, D::AngularSpeed)?,
                contact_depth: pos(&k("contact_depth"), &r.contact_depth, D::Length)?,
            })
        }
        other => return Err(name_error("bit_rock.law", other, &LAW_NAMES)),
    };

    let s = &raw.simulation;
    let duration = pos("simulation.duration", &s.duration, D::Time)?;
    let output_interval = pos("simulation.output_interval", &s.output_interval, D::Time)?;
    let window = pos("simulation.window", &s.window, D::Time)?;
    if window > duration {
        return Err(ConfigError::Range {
            key: "simulation.window".to_string(),
            value: format_value(window, "s"),
            range: format!("must not exceed simulation.duration = {duration} s"),
        });
    }
    // Spectra and extremes of the window need samples: 64 per window at the least.
    if output_interval * MIN_WINDOW_SAMPLES > window * (1.0 + 1e-12) {
        return Err(ConfigError::Range {
            key: "simulation.output_interval".to_string(),
            value: format_value(output_interval, "s"),
            range: format!(
                "must be at most simulation.window / {MIN_WINDOW_SAMPLES} = {} s, so that the \
                 window holds {MIN_WINDOW_SAMPLES} samples for its spectrum",
                window / MIN_WINDOW_SAMPLES
            ),
        });
    }
    let simulation = SimulationOptions {
        duration,
        output_interval,
        window,
        stuck_speed: Check {
            key: "simulation.stuck_speed",
            value: q("simulation.stuck_speed", &s.stuck_speed, D::AngularSpeed)?,
            unit: "rad/s",
        }
        .non_negative()?,
        relative_tolerance: Check {
            key: "simulation.relative_tolerance",
            value: q(
                "simulation.relative_tolerance",
                &s.relative_tolerance,
                D::Dimensionless,
            )?,
            unit: "",
        }
        .open_range(0.0, 1.0)?,
        absolute_tolerance: pos(
            "simulation.absolute_tolerance",
            &s.absolute_tolerance,
            D::Dimensionless,
        )?,
    };

    let st = &raw.stochastic;
    let ou = {
        let b1 = pos("stochastic.ou.b1", &st.ou.b1, D::InverseTime)?;
        let b2 = q("stochastic.ou.b2", &st.ou.b2, D::InverseSqrtTime)?;
        let limit = (2.0 * b1).sqrt();
        if !(b2 > 0.0 && b2 < limit) {
            return Err(ConfigError::Range {
                key: "stochastic.ou.b2".to_string(),
                value: format!("{b2}"),
                range: format!("must lie in (0, √(2·b1)) = (0, {limit:.6}) by Eq (4.15)"),
            });
        }
        ProcessSettings::OrnsteinUhlenbeck { b1, b2 }
    };
    let cp = {
        let nu1 = pos(
            "stochastic.cp.nu1",
            &st.cp.nu1,
            D::TimeSquaredPerAngleSquared,
        )?;
        let nu2 = q("stochastic.cp.nu2", &st.cp.nu2, D::TimePerAngle)?;
        let limit = (2.0 * nu1).sqrt();
        if !(nu2 > 0.0 && nu2 < limit) {
            return Err(ConfigError::Range {
                key: "stochastic.cp.nu2".to_string(),
                value: format!("{nu2}"),
                range: format!("must lie in (0, √(2·nu1)) = (0, {limit:.6}) by Eq (4.25)"),
            });
        }
        ProcessSettings::Coupled { nu1, nu2 }
    };
    let process = match st.process.as_str() {
        "ou" => ou,
        "cp" => cp,
        other => return Err(name_error("stochastic.process", other, &PROCESS_NAMES)),
    };
    if !SCHEME_NAMES.contains(&st.scheme.as_str()) {
        return Err(name_error("stochastic.scheme", &st.scheme, &SCHEME_NAMES));
    }
    let dt = pos("stochastic.dt", &st.dt, D::Time)?;
    let sto_duration = pos("stochastic.duration", &st.duration, D::Time)?;
    let sto_output = pos("stochastic.output_interval", &st.output_interval, D::Time)?;
    if dt > sto_duration {
        return Err(ConfigError::Range {
            key: "stochastic.dt".to_string(),
            value: format_value(dt, "s"),
            range: format!("must be > 0 and ≤ stochastic.duration = {sto_duration} s"),
        });
    }
    if sto_output < dt || sto_output > sto_duration {
        return Err(ConfigError::Range {
            key: "stochastic.output_interval".to_string(),
            value: format_value(sto_output, "s"),
            range: format!(
                "must lie in [stochastic.dt, stochastic.duration] = [{dt}, {sto_duration}] s"
            ),
        });
    }
    check_noise_steps(dt, sto_duration, "stochastic.duration")?;
    // The SDE takes whole steps: a duration or output interval that is not a whole number of
    // steps would silently change the run's length or sampling.
    for (key, value) in [
        ("stochastic.duration", sto_duration),
        ("stochastic.output_interval", sto_output),
    ] {
        let steps = value / dt;
        if (steps - steps.round()).abs() > 1e-6 + 1e-9 * steps {
            return Err(ConfigError::Range {
                key: key.to_string(),
                value: format_value(value, "s"),
                range: format!(
                    "must be a whole number of steps stochastic.dt = {dt} s ({steps:.4} steps)"
                ),
            });
        }
    }
    let stochastic = StochasticOptions {
        process,
        ou,
        cp,
        samples: count("stochastic.samples", st.samples, 1)?,
        seed: u64::try_from(st.seed).map_err(|_| ConfigError::Range {
            key: "stochastic.seed".to_string(),
            value: st.seed.to_string(),
            range: "must be an integer ≥ 0".to_string(),
        })?,
        dt,
        scheme: st.scheme.clone(),
        output_interval: sto_output,
        warmup: Check {
            key: "stochastic.warmup",
            value: q("stochastic.warmup", &st.warmup, D::Time)?,
            unit: "s",
        }
        .non_negative()?,
        presimulation: Check {
            key: "stochastic.presimulation",
            value: q("stochastic.presimulation", &st.presimulation, D::Time)?,
            unit: "s",
        }
        .non_negative()?,
        duration: sto_duration,
        a4m: pos("stochastic.a4m", &st.a4m, D::ForceAngle)?,
    };

    if !matches!(bit_rock, BitRockSettings::TuckerWang { .. })
        && Some(stochastic.a4m) != default_quantity("stochastic", "a4m")
    {
        return Err(ConfigError::Range {
            key: "stochastic.a4m".to_string(),
            value: format_value(stochastic.a4m, "N rad"),
            range: format!(
                "is Tucker–Wang's mean a4 (Eq 4.2); with bit_rock.law = \"{}\" the random factor \
                 (h + H)² scales the law's own cutting coefficient: leave stochastic.a4m out",
                bit_rock.name()
            ),
        });
    }

    let resources = Resources::new(pos(
        "resources.memory_limit",
        &raw.resources.memory_limit,
        D::Memory,
    )?)?;

    let top_drive = top_drive_settings(&raw.top_drive)?;

    Ok(Case {
        resources,
        top_drive,
        sections,
        gravity,
        damping,
        operation,
        model,
        bit_rock,
        simulation,
        stochastic,
    })
}

/// The top boundary of a case: a kind and the values of its parameters (SPEC §9).
#[derive(Debug, Clone, PartialEq)]
pub struct TopDriveSettings {
    /// The kind.
    pub kind: &'static dyn TopDriveKind,
    /// Every parameter the case gives or whose default is a value, SI units.
    pub values: Values,
}

impl TopDriveSettings {
    /// The kind's name.
    pub fn name(&self) -> &'static str {
        self.kind.name()
    }

    /// Whether the top speed is prescribed (Eq 3.35).
    pub fn is_prescribed(&self) -> bool {
        self.name() == ConstantSpeed.name()
    }

    /// The boundary for a string with properties `string`.
    pub fn boundary(&self, string: &StringProperties) -> TopBoundary {
        self.kind.boundary(&self.values, string)
    }
}

/// Reads `[top_drive]`: the kind, then only that kind's parameters, each in its range.
fn top_drive_settings(table: &toml::Table) -> Result<TopDriveSettings, ConfigError> {
    let name = match table.get("kind") {
        Some(toml::Value::String(s)) => s.as_str(),
        Some(other) => {
            return Err(ConfigError::Type {
                key: "top_drive.kind".to_string(),
                message: format!("expected a string, found {}", other.type_str()),
            });
        }
        None => ConstantSpeed.name(),
    };
    let kind = top_drive::kind(name)
        .ok_or_else(|| name_error("top_drive.kind", name, &top_drive::kind_names()))?;
    let params = kind.parameters();
    for key in table.keys().filter(|k| *k != "kind") {
        if params.iter().any(|p| p.key == key) {
            continue;
        }
        let full = format!("top_drive.{key}");
        let owners: Vec<&str> = top_drive::KINDS
            .iter()
            .filter(|k| k.parameters().iter().any(|p| p.key == key))
            .map(|k| k.name())
            .collect();
        if owners.is_empty() {
            let mut keys = top_drive::all_keys();
            keys.push("kind");
            let suggestion =
                closest_name(key, keys.iter().copied()).map(|cand| format!("top_drive.{cand}"));
            return Err(ConfigError::UnknownKey {
                key: full,
                suggestion,
            });
        }
        let valid: Vec<&str> = params.iter().map(|p| p.key).collect();
        return Err(ConfigError::Type {
            key: full,
            message: format!(
                "belongs to top_drive.kind = {}, not to \"{name}\" (which takes {})",
                owners
                    .iter()
                    .map(|o| format!("\"{o}\""))
                    .collect::<Vec<_>>()
                    .join(" or "),
                if valid.is_empty() {
                    "no parameters".to_string()
                } else {
                    valid.join(", ")
                }
            ),
        });
    }
    let mut values = Vec::new();
    for p in params {
        let key = format!("top_drive.{}", p.key);
        let value = match table.get(p.key) {
            Some(v) => {
                let raw: RawQuantity =
                    v.clone()
                        .try_into()
                        .map_err(|e: toml::de::Error| ConfigError::Type {
                            key: key.clone(),
                            message: e.message().trim().to_string(),
                        })?;
                let x = quantity(&key, &raw, p.dimension, p.dimension.si_symbol())?;
                if !p.range.contains(x) {
                    return Err(ConfigError::Range {
                        key,
                        value: format_value(x, p.dimension.si_symbol()),
                        range: format!(
                            "must be {} {}",
                            p.range.describe(),
                            p.dimension.si_symbol()
                        )
                        .trim_end()
                        .to_string(),
                    });
                }
                x
            }
            None => match p.default {
                top_drive::Default::Value(x) => x,
                top_drive::Default::Derived(_) | top_drive::Default::Off => continue,
            },
        };
        values.push((p.key, value));
    }
    Ok(TopDriveSettings {
        kind,
        values: Values(values),
    })
}

/// A plain number of the embedded default case, `[section] key`.
fn default_quantity(section: &str, key: &str) -> Option<f64> {
    let table: toml::Table = DEFAULT_CASE_TOML.parse().ok()?;
    table.get(section)?.get(key)?.as_float()
}

/// An unknown name for a key that takes one of a few names.
pub fn name_error(key: &str, value: &str, valid: &[&str]) -> ConfigError {
    ConfigError::Range {
        key: key.to_string(),
        value: format!("\"{value}\""),
        range: format!(
            "must be one of {}",
            valid
                .iter()
                .map(|v| format!("\"{v}\""))
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

impl fmt::Display for ModelKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_case_is_table_3_1() {
        let case = Case::default();
        assert_eq!(case.sections.len(), 2);
        let dp = &case.sections[0];
        assert_eq!((dp.length, dp.elements), (2250.0, 32));
        assert!((dp.outer_diameter - 0.1143).abs() < 1e-12);
        assert!((dp.inner_diameter - 0.09718).abs() < 1e-12);
        let bha = &case.sections[1];
        assert_eq!((bha.length, bha.elements), (250.0, 16));
        assert!((case.operation.top_speed - 95.5 * std::f64::consts::PI / 30.0).abs() < 1e-12);
        assert_eq!(case.operation.weight_on_bit, 100e3);
        assert_eq!(
            case.damping,
            Damping {
                alpha: 0.1,
                beta: 8e-5
            }
        );
        assert_eq!(case.model.torsional_modes, 7);
        assert_eq!(case.model.axial_modes, 4);
    }

    #[test]
    fn user_keys_override_defaults_and_units_are_read() {
        let case =
            Case::from_toml("[operation]\nweight_on_bit = \"65 kN\"\ntop_speed = 120\n").unwrap();
        assert_eq!(case.operation.weight_on_bit, 65e3);
        assert_eq!(case.operation.top_speed, 120.0);
        assert_eq!(case.sections.len(), 2);
    }

    #[test]
    fn sections_replace_the_default_list() {
        let text = r#"
            [[string.section]]
            length = "1000 m"
            outer_diameter = "5 in"
            inner_diameter = "4.276 in"
            youngs_modulus = "210 GPa"
            density = 7850
            poisson_ratio = 0.3
            elements = 10
        "#;
        let case = Case::from_toml(text).unwrap();
        assert_eq!(case.sections.len(), 1);
        assert!((case.sections[0].outer_diameter - 0.127).abs() < 1e-12);
    }

    fn error_of(text: &str) -> String {
        Case::from_toml(text).unwrap_err().to_string()
    }

    fn section_with(field: &str, value: &str) -> String {
        let mut fields = vec![
            ("length", "\"100 m\""),
            ("outer_diameter", "\"0.1 m\""),
            ("inner_diameter", "\"0.05 m\""),
            ("youngs_modulus", "\"210 GPa\""),
            ("density", "7850"),
            ("poisson_ratio", "0.29"),
            ("elements", "4"),
        ];
        for f in &mut fields {
            if f.0 == field {
                f.1 = value;
            }
        }
        let body: String = fields.iter().map(|(k, v)| format!("{k} = {v}\n")).collect();
        format!("[[string.section]]\n{body}")
    }

    #[test]
    fn every_spec_error_names_the_key_the_value_and_the_range() {
        let cases = [
            (
                section_with("length", "-5"),
                "string.section[0].length",
                "-5",
            ),
            (
                section_with("elements", "0"),
                "string.section[0].elements",
                "≥ 1",
            ),
            (
                section_with("inner_diameter", "\"0.2 m\""),
                "string.section[0].inner_diameter",
                "smaller than outer_diameter",
            ),
            (
                section_with("density", "-1"),
                "string.section[0].density",
                "> 0",
            ),
            (
                section_with("youngs_modulus", "-1"),
                "string.section[0].youngs_modulus",
                "> 0",
            ),
            (
                section_with("poisson_ratio", "0.7"),
                "string.section[0].poisson_ratio",
                "(-1, 0.5)",
            ),
            (
                "[stochastic.ou]\nb2 = 1.5".to_string(),
                "stochastic.ou.b2",
                "Eq (4.15)",
            ),
            (
                "[stochastic.cp]\nnu2 = 0.2".to_string(),
                "stochastic.cp.nu2",
                "Eq (4.25)",
            ),
            ("[stochastic]\ndt = 0".to_string(), "stochastic.dt", "> 0"),
            (
                "[stochastic]\ndt = \"1e-9 s\"\nduration = \"10 s\"\noutput_interval = \"10 s\""
                    .to_string(),
                "stochastic.dt",
                "at most 2^33 steps",
            ),
            (
                "[model]\ntorsional_modes = 200".to_string(),
                "model.torsional_modes",
                "48 flexible modes",
            ),
            (
                "[bit_rock]\nlaw = \"coulomb\"".to_string(),
                "bit_rock.law",
                "tucker-wang",
            ),
            (
                "[stochastic]\nprocess = \"gbm\"".to_string(),
                "stochastic.process",
                "\"ou\", \"cp\"",
            ),
        ];
        for (text, key, range) in cases {
            let msg = error_of(&text);
            assert!(msg.contains(&format!("`{key}`")), "{msg} should name {key}");
            assert!(msg.contains(range), "{msg} should contain {range}");
        }
    }

    #[test]
    fn a_quantity_of_the_wrong_type_says_what_is_expected() {
        let msg = error_of("[operation]\nweight_on_bit = [1, 2]\n");
        assert!(msg.contains("`operation.weight_on_bit`"), "{msg}");
        assert!(msg.contains("a number, or a string with a unit"), "{msg}");
        assert!(!msg.contains("untagged"), "{msg}");
    }

    #[test]
    fn a_step_longer_than_the_run_blames_the_step() {
        let msg = error_of("[stochastic]\ndt = 300\nduration = 250");
        assert!(msg.contains("`stochastic.dt`"), "{msg}");
    }

    #[test]
    fn a_run_that_is_not_a_whole_number_of_steps_is_refused() {
        let msg = error_of("[stochastic]\ndt = 0.0003\nduration = 250");
        assert!(
            msg.contains("`stochastic.duration`") && msg.contains("whole number"),
            "{msg}"
        );
        let msg = error_of("[stochastic]\ndt = 0.0005\noutput_interval = 0.0012");
        assert!(msg.contains("`stochastic.output_interval`"), "{msg}");
    }

    #[test]
    fn dimensional_coefficients_accept_their_units() {
        let case = Case::from_toml(
            "[damping]\nalpha = \"0.1 1/s\"\nbeta = \"8e-5 s\"\n\
             [bit_rock.tucker_wang]\na2 = \"5.672e-8 m/(N s)\"\na3 = \"1.374e-4 m/rad\"\n\
             a4 = \"9.537e6 N rad\"\n[stochastic]\na4m = \"9.537 kN rad\"\n\
             [stochastic.ou]\nb1 = \"1 1/s\"\nb2 = \"0.05 1/sqrt(s)\"\n\
             [stochastic.cp]\nnu1 = \"0.01 s^2/rad^2\"\nnu2 = \"0.005 s/rad\"",
        )
        .unwrap();
        assert_eq!(case, {
            let mut d = Case::default();
            d.stochastic.a4m = 9537.0;
            d
        });
        let msg = error_of("[damping]\nalpha = \"0.1 s\"");
        assert!(
            msg.contains("`damping.alpha`") && msg.contains("1/s"),
            "{msg}"
        );
    }

    #[test]
    fn a_weight_on_bit_at_or_above_the_string_weight_is_refused_with_both_numbers() {
        // The default string weighs 855.5 kN in air.
        let msg = error_of("[operation]\nweight_on_bit = \"1300 kN\"");
        assert!(msg.contains("`operation.weight_on_bit`"), "{msg}");
        assert!(
            msg.contains("1300.0 kN") && msg.contains("855.5 kN"),
            "{msg}"
        );
        assert!(Case::from_toml("[operation]\nweight_on_bit = \"850 kN\"").is_ok());
    }

    #[test]
    fn rgd_parameters_outside_their_ranges_are_refused_naming_key_and_range() {
        let rgd = |key: &str, value: &str| {
            error_of(&format!(
                "[bit_rock]\nlaw = \"rgd\"\n[bit_rock.rgd]\n{key} = {value}"
            ))
        };
        for (key, value, range) in [
            ("blades", "0", "integer ≥ 1"),
            ("blades", "2.5", "integer ≥ 1"),
            ("radius", "0", "> 0"),
            ("intrinsic_specific_energy", "\"-60 MPa\"", "≥ 0"),
            ("contact_strength", "-1", "≥ 0"),
            ("wearflat_length", "\"-1 mm\"", "≥ 0"),
            ("friction_coefficient", "-0.1", "≥ 0"),
            ("geometry_factor", "-1", "≥ 0"),
            ("cutting_ratio", "0", "(0, 1]"),
            ("cutting_ratio", "1.5", "(0, 1]"),
            ("sticking_speed", "0", "> 0"),
            ("contact_depth", "0", "> 0"),
        ] {
            let msg = rgd(key, value);
            assert!(
                msg.contains(&format!("`bit_rock.rgd.{key}`")) && msg.contains(range),
                "{key} = {value}: {msg}"
            );
        }
        let case = Case::from_toml("[bit_rock]\nlaw = \"rgd\"").unwrap();
        assert_eq!(case.bit_rock.name(), "rgd");
    }

    #[test]
    fn a4m_with_another_law_is_refused() {
        let msg = error_of("[bit_rock]\nlaw = \"model-2\"\n[stochastic]\na4m = 5e6");
        assert!(
            msg.contains("`stochastic.a4m`") && msg.contains("model-2"),
            "{msg}"
        );
        assert!(Case::from_toml("[bit_rock]\nlaw = \"model-2\"").is_ok());
    }

    #[test]
    fn syntax_errors_give_line_and_column() {
        let msg = error_of("[operation]\nweight_on_bit = = 3\n");
        assert!(msg.contains("line 2"), "{msg}");
        assert!(msg.contains("column"), "{msg}");
    }

    #[test]
    fn unknown_keys_suggest_the_closest() {
        let msg = error_of("[operation]\nweigth_on_bit = 3\n");
        assert!(msg.contains("`operation.weigth_on_bit`"), "{msg}");
        assert!(
            msg.contains("did you mean `operation.weight_on_bit`"),
            "{msg}"
        );
    }

    #[test]
    fn bad_units_name_the_key() {
        let msg = error_of("[operation]\nweight_on_bit = \"100 kg\"\n");
        assert!(msg.contains("`operation.weight_on_bit`"), "{msg}");
        assert!(msg.contains("kN"), "{msg}");
        let msg = error_of("[operation]\nweight_on_bit = true\n");
        assert!(msg.contains("operation.weight_on_bit"), "{msg}");
    }
}
