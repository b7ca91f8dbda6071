//! Studies over many cases: a grid of parameter values (stability maps, parameter sweeps) turned
//! into one complete, validated case per point.
//!
//! A study is a base case table ([`Case::merged_table`]) and one or more [`Axis`]es, each a
//! dotted config key with a list of values, combined as their Cartesian product or element by
//! element ([`Combination`]). Every point gets its own full case table, validated once by
//! [`Case::from_table`] before anything runs, and a [`stable_key`] that names it for resuming an
//! interrupted study. This module is pure data and logic: running points, writing their results
//! and skipping finished ones belong to the caller.
//!
//! Keys are the case file's keys joined by dots, e.g. `damping.alpha`,
//! `operation.weight_on_bit`, `stochastic.ou.b2`; array tables take a 0-based index,
//! `string.section[1].elements` (the second section, the BHA of the default case). The
//! Tucker–Wang law also answers to `bit_rock.tucker_wang.b1` … `b5`, the coefficients of
//! Eqs (3.45)–(3.46) (see [`TUCKER_WANG_B_KEYS`]).

use crate::config::{Case, ConfigError};
use crate::ensemble::{EnsembleSummary, SampleResult};
use crate::integrate::SolverStats;
use crate::simulate::ResponseSummary;
use std::fmt::Write as _;

/// S_ss above which stick-slip counts as severe (Section 3.6.4): the contour of the stability
/// maps of Figs 3.32/3.33 and the event whose probability a stochastic map reports, %.
pub const SEVERE_STICK_SLIP_PCT: f64 = 50.0;

/// S_ss (%) from which a deterministic response counts as stick-slip, for the onset of
/// Section 3.6.4 ("between 68 and 70 kN"): without stick-slip the bit settles at Ω and S_ss ≈ 0
/// (0.02 % at 65 kN), so 10 % is clear of any residue of the transient.
pub const STICK_SLIP_ONSET_PCT: f64 = 10.0;

/// Scalars of a deterministic study point (the columns of a deterministic map), in order.
pub const DETERMINISTIC_SCALARS: [&str; 9] = [
    "stick_slip_severity_pct",
    "dominant_frequency_hz",
    "rop_m_per_h",
    "max_bit_speed_over_top",
    "stuck_fraction",
    "solver_steps",
    "top_speed_fluctuation_pct",
    "min_top_torque_n_m",
    "max_top_torque_n_m",
];

/// The scalars of a deterministic run at a study point, in the order of
/// [`DETERMINISTIC_SCALARS`].
pub fn deterministic_scalars(summary: &ResponseSummary, solver: &SolverStats) -> [f64; 9] {
    [
        summary.stick_slip_severity_pct,
        summary.dominant_frequency_hz,
        summary.rate_of_penetration_m_per_h,
        summary.max_bit_speed_over_top,
        summary.stuck_fraction,
        solver.steps as f64,
        summary.top_speed_fluctuation_pct,
        summary.min_top_torque_n_m,
        summary.max_top_torque_n_m,
    ]
}

/// Scalars of a stochastic study point (the columns of a stochastic map), in order.
pub const STOCHASTIC_SCALARS: [&str; 11] = [
    "stick_slip_severity_mean_pct",
    "stick_slip_severity_std_pct",
    "stick_slip_severity_q025_pct",
    "stick_slip_severity_q975_pct",
    "probability_severe",
    "deterministic_stick_slip_severity_pct",
    "samples",
    "failed_samples",
    "top_speed_fluctuation_mean_pct",
    "min_top_torque_n_m",
    "max_top_torque_n_m",
];

/// The scalars of an ensemble at a study point, in the order of [`STOCHASTIC_SCALARS`]: S_ss
/// statistics of the completed samples and the fraction of them whose S_ss exceeds
/// [`SEVERE_STICK_SLIP_PCT`] (Fig 4.31), then the mean top-speed fluctuation (zero for a
/// prescribed top) and the range of the top torque over every completed sample.
pub fn stochastic_scalars(samples: &[SampleResult], summary: &EnsembleSummary) -> [f64; 11] {
    let stats = &summary.stick_slip_severity_pct;
    [
        stats.mean,
        stats.std,
        stats.quantiles.q025,
        stats.quantiles.q975,
        severe_fraction(samples),
        summary.deterministic_stick_slip_severity_pct,
        summary.samples as f64,
        summary.failed as f64,
        summary
            .top_speed_fluctuation_pct
            .as_ref()
            .map_or(0.0, |f| f.mean),
        summary.top_torque_range_n_m.0,
        summary.top_torque_range_n_m.1,
    ]
}

/// The share of the completed samples whose S_ss exceeds [`SEVERE_STICK_SLIP_PCT`]:
/// P(S_ss > 50 %) of Fig 4.31 (0 when none completed).
pub fn severe_fraction(samples: &[SampleResult]) -> f64 {
    let completed = samples.iter().filter(|s| s.completed());
    let severe = completed
        .clone()
        .filter(|s| s.stick_slip_severity_pct > SEVERE_STICK_SLIP_PCT)
        .count();
    severe as f64 / completed.count().max(1) as f64
}

/// A study that cannot be built, with the offending text.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StudyError {
    /// A grid specification that is neither `start:end:count` nor a comma-separated list.
    #[error("grid \"{spec}\": {message}")]
    Spec {
        /// The text as given.
        spec: String,
        /// What is wrong.
        message: String,
    },
    /// An assignment that is not `KEY=V1,V2,…`.
    #[error("\"{text}\": {message}")]
    Assignment {
        /// The text as given.
        text: String,
        /// What is wrong.
        message: String,
    },
    /// A study with no axes or an axis with no values.
    #[error("the grid is empty: {0}")]
    EmptyGrid(String),
    /// A study with more points than [`MAX_STUDY_POINTS`].
    #[error("the grid is too large: {0}")]
    TooManyPoints(String),
    /// Axes combined element by element whose lengths differ.
    #[error(
        "`{key}` has {len} values but `{first}` has {expected}; paired values need equal counts"
    )]
    LengthMismatch {
        /// The axis whose length differs.
        key: String,
        /// Its number of values.
        len: usize,
        /// The first axis.
        first: String,
        /// The first axis's number of values.
        expected: usize,
    },
    /// A key or value the case file rejects.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A point whose case is invalid (e.g. b2 ≥ √(2 b1) for one combination).
    #[error("study point {index} ({label}): {error}")]
    Point {
        /// The point's index in grid order.
        index: usize,
        /// Its coordinates.
        label: String,
        /// Why its case is invalid (in the message, not a separate cause, so it prints once).
        error: ConfigError,
    },
}

/// Parses a grid of numbers: `start:end:count` is `count` evenly spaced values from `start` to
/// `end` inclusive (like `numpy.linspace`); `v1,v2,…` is a list; a single number is one value.
pub fn parse_grid(spec: &str) -> Result<Vec<f64>, StudyError> {
    let err = |message: String| StudyError::Spec {
        spec: spec.to_string(),
        message,
    };
    let number = |s: &str| -> Result<f64, StudyError> {
        let v: f64 = s
            .trim()
            .parse()
            .map_err(|_| err(format!("\"{}\" is not a number", s.trim())))?;
        if v.is_finite() {
            Ok(v)
        } else {
            Err(err(format!("\"{}\" is not finite", s.trim())))
        }
    };
    if spec.trim().is_empty() {
        return Err(StudyError::EmptyGrid(format!(
            "grid \"{spec}\" has no values"
        )));
    }
    let parts: Vec<&str> = spec.split(':').collect();
    match parts.as_slice() {
        [start, end, count] => {
            let (start, end) = (number(start)?, number(end)?);
            let count: usize = count.trim().parse().map_err(|_| {
                err(format!(
                    "count \"{}\" must be a whole number ≥ 1",
                    count.trim()
                ))
            })?;
            match count {
                0 => Err(StudyError::EmptyGrid(format!(
                    "grid \"{spec}\" asks for 0 points"
                ))),
                1 if start != end => Err(err(
                    "one point cannot span two different ends; use a single value".into(),
                )),
                n if n > MAX_STUDY_POINTS => Err(err(format!(
                    "count {n} is above the {MAX_STUDY_POINTS} points a study may have"
                ))),
                n => Ok(linspace(start, end, n)),
            }
        }
        [list] => list.split(',').map(number).collect(),
        _ => Err(err(
            "expected start:end:count (e.g. 60:120:13) or a list (e.g. 60,70,80)".into(),
        )),
    }
}

/// The most points a study (an axis, or the product of its axes) may have: each point is a
/// whole run, so a larger count is a typo (an extra zero or two), refused before anything is
/// allocated or run.
pub const MAX_STUDY_POINTS: usize = 100_000;

/// `n` points from `lo` to `hi` inclusive (`lo` alone when `n` is 1).
pub fn linspace(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    match n {
        0 => Vec::new(),
        1 => vec![lo],
        _ => (0..n)
            .map(|i| lo + (hi - lo) * i as f64 / (n - 1) as f64)
            .collect(),
    }
}

/// One dimension of a study: a dotted config key and the values it takes.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// The dotted key, e.g. `damping.alpha`.
    pub key: String,
    /// The values in order; numbers are in the key's SI unit unless they are unit strings.
    pub values: Vec<toml::Value>,
}

impl Axis {
    /// An axis of plain numbers (SI units of the key).
    pub fn numbers(key: &str, values: &[f64]) -> Axis {
        Axis {
            key: key.to_string(),
            values: values.iter().map(|&v| toml::Value::Float(v)).collect(),
        }
    }

    /// Parses `KEY=V1,V2,…` or `KEY=start:end:count`. List items are read as integers,
    /// floats, booleans or, otherwise, strings (unit quantities like `100 kN`, or names like
    /// `cp`); quotes around an item are removed.
    pub fn parse_assignment(text: &str) -> Result<Axis, StudyError> {
        let err = |message: &str| StudyError::Assignment {
            text: text.to_string(),
            message: message.to_string(),
        };
        let (key, values) = text
            .split_once('=')
            .ok_or_else(|| err("expected KEY=V1,V2,… (e.g. damping.alpha=0.1,0.4)"))?;
        let key = key.trim();
        if key.is_empty() {
            return Err(err("the key before '=' is empty"));
        }
        let values = values.trim();
        if values.is_empty() {
            return Err(StudyError::EmptyGrid(format!("`{key}` has no values")));
        }
        let is_range = values.split(':').count() == 3;
        let values = if is_range {
            parse_grid(values)?
                .into_iter()
                .map(toml::Value::Float)
                .collect()
        } else {
            values
                .split(',')
                .map(|item| {
                    let item = item.trim();
                    if item.is_empty() {
                        Err(err("a value in the list is empty"))
                    } else {
                        Ok(scalar_value(item))
                    }
                })
                .collect::<Result<Vec<_>, _>>()?
        };
        Ok(Axis {
            key: key.to_string(),
            values,
        })
    }
}

/// Reads one list item as the TOML scalar it looks like.
fn scalar_value(item: &str) -> toml::Value {
    if let Ok(i) = item.parse::<i64>() {
        return toml::Value::Integer(i);
    }
    if let Ok(x) = item.parse::<f64>() {
        return toml::Value::Float(x);
    }
    match item {
        "true" => return toml::Value::Boolean(true),
        "false" => return toml::Value::Boolean(false),
        _ => {}
    }
    let unquoted = item
        .strip_prefix('"')
        .and_then(|s| s.strip_suffix('"'))
        .unwrap_or(item);
    toml::Value::String(unquoted.to_string())
}

/// How the axes of a study combine into points.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Combination {
    /// Every combination of values; the first axis varies slowest (row-major).
    #[default]
    Product,
    /// The i-th values of all axes together (all axes the same length), e.g. the cases C1–C3
    /// of Figs 4.34/4.35 that change b1, b2, ν1 and ν2 at once.
    Zip,
}

/// One point of a study: its coordinates and its complete, validated case.
#[derive(Debug, Clone, PartialEq)]
pub struct StudyPoint {
    /// Position in grid order.
    pub index: usize,
    /// (key, value) of each axis at this point, in axis order.
    pub coordinates: Vec<(String, toml::Value)>,
    /// The point's full case table (base case with the coordinates applied).
    pub table: toml::Table,
    /// The validated case.
    pub case: Case,
}

impl StudyPoint {
    /// The coordinates as `key = value, …` for messages and legends.
    pub fn label(&self) -> String {
        self.coordinates
            .iter()
            .map(|(k, v)| format!("{k} = {}", value_label(v)))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// A grid of cases over a base case.
#[derive(Debug, Clone, PartialEq)]
pub struct Study {
    base: toml::Table,
    axes: Vec<Axis>,
    combination: Combination,
}

impl Study {
    /// Checks that the grid is not empty, that every key exists (an unknown key is an error
    /// naming the closest valid key), and for [`Combination::Zip`] that the axes match in length.
    pub fn new(
        base: toml::Table,
        axes: Vec<Axis>,
        combination: Combination,
    ) -> Result<Study, StudyError> {
        if axes.is_empty() {
            return Err(StudyError::EmptyGrid("no parameter to vary".into()));
        }
        for axis in &axes {
            let Some(first) = axis.values.first() else {
                return Err(StudyError::EmptyGrid(format!(
                    "`{}` has no values",
                    axis.key
                )));
            };
            set_key(&mut base.clone(), &axis.key, first.clone())?;
        }
        if combination == Combination::Product {
            let points = axes.iter().try_fold(1_usize, |n, a| {
                n.checked_mul(a.values.len())
                    .filter(|&n| n <= MAX_STUDY_POINTS)
            });
            if points.is_none() {
                let counts: Vec<String> = axes
                    .iter()
                    .map(|a| format!("{} × `{}`", a.values.len(), a.key))
                    .collect();
                return Err(StudyError::TooManyPoints(format!(
                    "{} is above the {MAX_STUDY_POINTS} points a study may have",
                    counts.join(" · ")
                )));
            }
        }
        if combination == Combination::Zip {
            let first = &axes[0];
            if let Some(bad) = axes.iter().find(|a| a.values.len() != first.values.len()) {
                return Err(StudyError::LengthMismatch {
                    key: bad.key.clone(),
                    len: bad.values.len(),
                    first: first.key.clone(),
                    expected: first.values.len(),
                });
            }
        }
        Ok(Study {
            base,
            axes,
            combination,
        })
    }

    /// The axes in order.
    pub fn axes(&self) -> &[Axis] {
        &self.axes
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        match self.combination {
            Combination::Product => self.axes.iter().map(|a| a.values.len()).product(),
            Combination::Zip => self.axes[0].values.len(),
        }
    }

    /// Whether the study has no points (never, once built; for API symmetry with `len`).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Every point in grid order, each case validated; the first invalid point is an error that
    /// names it.
    pub fn points(&self) -> Result<Vec<StudyPoint>, StudyError> {
        (0..self.len())
            .map(|index| {
                let coordinates = self.coordinates(index);
                let mut table = self.base.clone();
                for (key, value) in &coordinates {
                    set_key(&mut table, key, value.clone())?;
                }
                let mut point = StudyPoint {
                    index,
                    coordinates,
                    table,
                    case: Case::default(),
                };
                point.case =
                    Case::from_table(point.table.clone()).map_err(|error| StudyError::Point {
                        index,
                        label: point.label(),
                        error,
                    })?;
                Ok(point)
            })
            .collect()
    }

    fn coordinates(&self, index: usize) -> Vec<(String, toml::Value)> {
        let mut rest = index;
        let mut picks = vec![0; self.axes.len()];
        match self.combination {
            Combination::Zip => picks.fill(index),
            // Last axis fastest: peel indices from the back.
            Combination::Product => {
                for (pick, axis) in picks.iter_mut().zip(&self.axes).rev() {
                    *pick = rest % axis.values.len();
                    rest /= axis.values.len();
                }
            }
        }
        self.axes
            .iter()
            .zip(picks)
            .map(|(a, i)| (a.key.clone(), a.values[i].clone()))
            .collect()
    }
}

/// The Eq (3.45)–(3.46) coefficients accepted as aliases of the Tucker–Wang law:
/// b1 = a1/a2 (N), b2 = 1/a2 (N s/m), b3 = a3/a2 (N/rad), b4 = a4 (N rad), b5 = a5 (N m).
///
/// Setting one b changes only that b: the a's are rewritten so that the other four b's keep
/// their values (e.g. b2 alone rescales a1, a2 and a3). They need a1…a5 as plain numbers.
pub const TUCKER_WANG_B_KEYS: [&str; 5] = [
    "bit_rock.tucker_wang.b1",
    "bit_rock.tucker_wang.b2",
    "bit_rock.tucker_wang.b3",
    "bit_rock.tucker_wang.b4",
    "bit_rock.tucker_wang.b5",
];

/// Sets the dotted `key` of a case table to `value`.
///
/// The key must already exist in the table (a merged table holds every valid key), so a typo
/// is an [`ConfigError::UnknownKey`] with the closest valid key. A whole number given for a
/// float key, or an integral float for an integer key, takes the key's type. The value itself is
/// checked later by [`Case::from_table`].
pub fn set_key(table: &mut toml::Table, key: &str, value: toml::Value) -> Result<(), ConfigError> {
    if let Some(i) = TUCKER_WANG_B_KEYS.iter().position(|k| *k == key) {
        return set_tucker_wang_b(table, key, i, &value);
    }
    let unknown = |table: &toml::Table| ConfigError::UnknownKey {
        key: key.to_string(),
        suggestion: closest_key(table, key),
    };
    let segments: Vec<&str> = key.split('.').collect();
    let (last, parents) = segments.split_last().ok_or_else(|| unknown(table))?;
    let snapshot = table.clone();
    let mut current = table;
    let mut path = String::new();
    for segment in parents {
        let (name, index) = split_index(segment).ok_or_else(|| unknown(&snapshot))?;
        push_segment(&mut path, name);
        let next = current.get_mut(name).ok_or_else(|| unknown(&snapshot))?;
        current = match (next, index) {
            (toml::Value::Table(t), None) => t,
            (toml::Value::Array(items), Some(i)) => {
                let n = items.len();
                match items.get_mut(i) {
                    Some(toml::Value::Table(t)) => t,
                    _ => {
                        return Err(ConfigError::Range {
                            key: path,
                            value: format!("[{i}]"),
                            range: format!("index must lie in 0..{n} (0-based)"),
                        });
                    }
                }
            }
            _ => return Err(unknown(&snapshot)),
        };
        if let Some(i) = index {
            let _ = write!(path, "[{i}]");
        }
    }
    // The [top_drive] table holds only the keys a case gives: any kind's parameter may be added
    // (the case's validation then says whether the chosen kind takes it).
    if path == "top_drive"
        && !current.contains_key(*last)
        && crate::top_drive::all_keys().contains(last)
    {
        current.insert((*last).to_string(), value);
        return Ok(());
    }
    let slot = current.get_mut(*last).ok_or_else(|| unknown(&snapshot))?;
    if matches!(slot, toml::Value::Table(_) | toml::Value::Array(_)) {
        return Err(ConfigError::Type {
            key: key.to_string(),
            message: "is a table or list; set one of its keys".into(),
        });
    }
    *slot = coerce(slot, value);
    Ok(())
}

fn push_segment(path: &mut String, name: &str) {
    if !path.is_empty() {
        path.push('.');
    }
    path.push_str(name);
}

/// `section[1]` → ("section", Some(1)); `damping` → ("damping", None).
fn split_index(segment: &str) -> Option<(&str, Option<usize>)> {
    match segment.split_once('[') {
        None => Some((segment, None)),
        Some((name, rest)) => {
            let i = rest.strip_suffix(']')?.parse().ok()?;
            Some((name, Some(i)))
        }
    }
}

/// Keeps the key's numeric type where the value allows it.
fn coerce(existing: &toml::Value, value: toml::Value) -> toml::Value {
    match (existing, value) {
        (toml::Value::Integer(_), toml::Value::Float(x))
            if x.fract() == 0.0 && x.abs() < 9.0e15 =>
        {
            toml::Value::Integer(x as i64)
        }
        (toml::Value::Float(_), toml::Value::Integer(i)) => toml::Value::Float(i as f64),
        (_, value) => value,
    }
}

fn set_tucker_wang_b(
    table: &mut toml::Table,
    key: &str,
    which: usize,
    value: &toml::Value,
) -> Result<(), ConfigError> {
    let b_new = match value {
        toml::Value::Float(x) => *x,
        toml::Value::Integer(i) => *i as f64,
        other => {
            return Err(ConfigError::Type {
                key: key.to_string(),
                message: format!("{other} is not a plain number (SI units, Eq 3.45–3.46)"),
            });
        }
    };
    let law = table
        .get_mut("bit_rock")
        .and_then(|b| b.get_mut("tucker_wang"))
        .and_then(toml::Value::as_table_mut)
        .ok_or_else(|| ConfigError::UnknownKey {
            key: key.to_string(),
            suggestion: None,
        })?;
    let mut a = [0.0; 5];
    for (i, slot) in a.iter_mut().enumerate() {
        let name = format!("a{}", i + 1);
        *slot = match law.get(&name) {
            Some(toml::Value::Float(x)) => *x,
            Some(toml::Value::Integer(n)) => *n as f64,
            _ => {
                return Err(ConfigError::Type {
                    key: key.to_string(),
                    message: format!(
                        "needs bit_rock.tucker_wang.{name} as a plain number to translate b into a"
                    ),
                });
            }
        };
    }
    if a[1] == 0.0 || (which == 1 && b_new == 0.0) {
        return Err(ConfigError::Range {
            key: key.to_string(),
            value: b_new.to_string(),
            range: "b2 = 1/a2 must be non-zero".into(),
        });
    }
    let mut b = [a[0] / a[1], 1.0 / a[1], a[2] / a[1], a[3], a[4]];
    b[which] = b_new;
    let a2 = 1.0 / b[1];
    let a_new = [b[0] * a2, a2, b[2] * a2, b[3], b[4]];
    for (i, v) in a_new.iter().enumerate() {
        law.insert(format!("a{}", i + 1), toml::Value::Float(*v));
    }
    Ok(())
}

/// The valid key nearest to `key` by edit distance, if one is close.
fn closest_key(table: &toml::Table, key: &str) -> Option<String> {
    let mut keys = Vec::new();
    leaf_keys(table, "", &mut keys);
    keys.extend(TUCKER_WANG_B_KEYS.iter().map(|k| k.to_string()));
    keys.extend(
        crate::top_drive::all_keys()
            .iter()
            .map(|k| format!("top_drive.{k}")),
    );
    crate::config::closest_name(key, keys.iter().map(String::as_str)).map(str::to_string)
}

/// Every settable dotted key of a table.
fn leaf_keys(table: &toml::Table, prefix: &str, out: &mut Vec<String>) {
    for (name, value) in table {
        let mut key = prefix.to_string();
        push_segment(&mut key, name);
        match value {
            toml::Value::Table(t) => leaf_keys(t, &key, out),
            toml::Value::Array(items) if items.iter().all(toml::Value::is_table) => {
                for (i, item) in items.iter().enumerate() {
                    if let toml::Value::Table(t) = item {
                        leaf_keys(t, &format!("{key}[{i}]"), out);
                    }
                }
            }
            _ => out.push(key),
        }
    }
}

/// A value as it reads in a legend: numbers in shortest form (with an exponent when very large
/// or small, e.g. `7.6296e6`), strings bare.
pub fn value_label(value: &toml::Value) -> String {
    match value {
        toml::Value::String(s) => s.clone(),
        toml::Value::Float(x) if *x != 0.0 && (x.abs() >= 1e5 || x.abs() < 1e-3) => {
            format!("{x:e}")
        }
        toml::Value::Float(x) => format!("{x}"),
        other => other.to_string(),
    }
}

/// The table as TOML-like text with keys sorted at every level, so equal cases give equal text
/// whatever order their files listed keys in.
pub fn canonical_text(table: &toml::Table) -> String {
    let mut out = String::new();
    write_canonical(&toml::Value::Table(table.clone()), &mut out);
    out
}

fn write_canonical(value: &toml::Value, out: &mut String) {
    match value {
        toml::Value::Table(t) => {
            let mut keys: Vec<&String> = t.keys().collect();
            keys.sort();
            out.push('{');
            for k in keys {
                let _ = write!(out, "{k:?}=");
                write_canonical(&t[k.as_str()], out);
                out.push(';');
            }
            out.push('}');
        }
        toml::Value::Array(items) => {
            out.push('[');
            for item in items {
                write_canonical(item, out);
                out.push(',');
            }
            out.push(']');
        }
        // `{:?}` of f64 is the shortest text that reads back to the same bits.
        toml::Value::Float(x) => {
            let _ = write!(out, "{x:?}");
        }
        toml::Value::String(s) => {
            let _ = write!(out, "{s:?}");
        }
        other => {
            let _ = write!(out, "{other}");
        }
    }
}

/// A stable name for a point: 16 hex digits of the FNV-1a hash of `kind` (what is computed at
/// the point, e.g. "deterministic") and the point's [`canonical_text`]. The same case and kind
/// give the same key on every machine and run, so finished points can be recognised.
pub fn stable_key(kind: &str, table: &toml::Table) -> String {
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    for byte in kind
        .bytes()
        .chain(std::iter::once(0))
        .chain(canonical_text(table).bytes())
    {
        hash ^= u64::from(byte);
        hash = hash.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{hash:016x}")
}

/// The first pair of neighbouring grid values `(x[i-1], x[i])` between which `z` reaches
/// `level` from below (`z[i-1] < level ≤ z[i]`): on a stability map's row of constant Ω, where
/// S_ss first reaches [`STICK_SLIP_ONSET_PCT`] as W̄ob grows. `None` when `z` stays on one side.
pub fn first_reaching(x: &[f64], z: &[f64], level: f64) -> Option<(f64, f64)> {
    (1..x.len().min(z.len()))
        .find(|&i| z[i - 1] < level && z[i] >= level)
        .map(|i| (x[i - 1], x[i]))
}

/// Where `z` first reaches `level` from below along `x`, interpolated linearly between the
/// neighbouring grid values of [`first_reaching`]: on a stability map's row, where the contour
/// of `level` drawn by marching squares (which interpolates along the same edge) crosses it.
pub fn level_crossing(x: &[f64], z: &[f64], level: f64) -> Option<f64> {
    let i = (1..x.len().min(z.len())).find(|&i| z[i - 1] < level && z[i] >= level)?;
    let t = (level - z[i - 1]) / (z[i] - z[i - 1]);
    Some(x[i - 1] + t * (x[i] - x[i - 1]))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn base() -> toml::Table {
        Case::merged_table("").expect("default case")
    }

    #[test]
    fn grid_specs() {
        assert_eq!(parse_grid("60:120:13").unwrap().len(), 13);
        let g = parse_grid("60:120:13").unwrap();
        assert_eq!((g[0], g[1], g[12]), (60.0, 65.0, 120.0));
        assert_eq!(parse_grid("60, 70,80").unwrap(), vec![60.0, 70.0, 80.0]);
        assert_eq!(parse_grid("95.5").unwrap(), vec![95.5]);
        assert_eq!(parse_grid("5:5:1").unwrap(), vec![5.0]);
        assert!(matches!(
            parse_grid("60:120:0"),
            Err(StudyError::EmptyGrid(_))
        ));
        assert!(matches!(parse_grid(""), Err(StudyError::EmptyGrid(_))));
        // A count with extra zeros is refused before anything is allocated.
        for huge in ["60:120:100001", "60:120:18446744073709551615"] {
            let err = parse_grid(huge).unwrap_err();
            assert!(err.to_string().contains("100000 points"), "{err}");
        }
        assert_eq!(parse_grid("0:1:100000").unwrap().len(), MAX_STUDY_POINTS);
        for bad in ["60:120", "a,b", "60:120:x", "60:120:2.5", "1:2:1", "inf"] {
            assert!(
                matches!(parse_grid(bad), Err(StudyError::Spec { .. })),
                "{bad}"
            );
        }
    }

    #[test]
    fn assignments_read_numbers_units_and_names() {
        let a = Axis::parse_assignment("damping.alpha=0.1,0.4").unwrap();
        assert_eq!(a.key, "damping.alpha");
        assert_eq!(
            a.values,
            vec![toml::Value::Float(0.1), toml::Value::Float(0.4)]
        );
        let a = Axis::parse_assignment("operation.weight_on_bit=60 kN, \"80 kN\"").unwrap();
        assert_eq!(a.values[1], toml::Value::String("80 kN".into()));
        let a = Axis::parse_assignment("operation.weight_on_bit=60e3:80e3:3").unwrap();
        assert_eq!(a.values[1], toml::Value::Float(70e3));
        assert!(Axis::parse_assignment("damping.alpha").is_err());
        assert!(Axis::parse_assignment("=1").is_err());
        assert!(Axis::parse_assignment("damping.alpha=1,,2").is_err());
    }

    #[test]
    fn a_sweep_sets_top_drive_keys_the_default_case_leaves_out() {
        let study = Study::new(
            base(),
            vec![
                Axis::parse_assignment("top_drive.kind=pi").unwrap(),
                Axis::parse_assignment("top_drive.kp=500,8000").unwrap(),
            ],
            Combination::Product,
        )
        .unwrap();
        let points = study.points().unwrap();
        assert_eq!(points[1].case.top_drive.name(), "pi");
        assert_eq!(points[1].case.top_drive.values.get("kp"), Some(8000.0));
        let mut t = base();
        let err = set_key(&mut t, "top_drive.kpp", toml::Value::Float(1.0)).unwrap_err();
        assert!(err.to_string().contains("top_drive.kp"), "{err}");
    }

    #[test]
    fn unknown_keys_name_the_closest_valid_key() {
        let mut t = base();
        let err = set_key(&mut t, "damping.alpah", toml::Value::Float(0.2)).unwrap_err();
        assert_eq!(
            err,
            ConfigError::UnknownKey {
                key: "damping.alpah".into(),
                suggestion: Some("damping.alpha".into())
            }
        );
        assert!(err.to_string().contains("did you mean `damping.alpha`"));
        let err = set_key(&mut t, "stochastic.ou.b3", toml::Value::Float(1.0)).unwrap_err();
        assert!(matches!(err, ConfigError::UnknownKey { .. }), "{err}");
        let err = set_key(&mut t, "bit_rock.tucker_wang.b6", toml::Value::Float(1.0)).unwrap_err();
        assert!(err.to_string().contains("bit_rock.tucker_wang."), "{err}");
        let err = set_key(
            &mut t,
            "string.section[5].elements",
            toml::Value::Integer(3),
        );
        assert!(matches!(err, Err(ConfigError::Range { .. })));
        let err = set_key(&mut t, "damping", toml::Value::Float(1.0));
        assert!(matches!(err, Err(ConfigError::Type { .. })));
    }

    #[test]
    fn keys_take_the_existing_type() {
        let mut t = base();
        set_key(
            &mut t,
            "string.section[1].elements",
            toml::Value::Float(8.0),
        )
        .unwrap();
        set_key(&mut t, "damping.alpha", toml::Value::Integer(1)).unwrap();
        let case = Case::from_table(t).unwrap();
        assert_eq!(case.sections[1].elements, 8);
        assert_eq!(case.damping.alpha, 1.0);
    }

    #[test]
    fn b_aliases_change_one_coefficient_of_eq_3_46() {
        let mut t = base();
        let b = |t: &toml::Table| {
            let a = |n: &str| t["bit_rock"]["tucker_wang"][n].as_float().unwrap();
            [
                a("a1") / a("a2"),
                1.0 / a("a2"),
                a("a3") / a("a2"),
                a("a4"),
                a("a5"),
            ]
        };
        let before = b(&t);
        set_key(
            &mut t,
            "bit_rock.tucker_wang.b2",
            toml::Value::Float(before[1] * 1.2),
        )
        .unwrap();
        let after = b(&t);
        for i in [0, 2, 3, 4] {
            assert!((after[i] / before[i] - 1.0).abs() < 1e-12, "b{}", i + 1);
        }
        assert!((after[1] / before[1] - 1.2).abs() < 1e-12);
        assert!(set_key(&mut t, "bit_rock.tucker_wang.b1", "x".into()).is_err());
    }

    #[test]
    fn product_and_zip_points() {
        let axes = vec![
            Axis::numbers("operation.weight_on_bit", &[60e3, 80e3, 100e3]),
            Axis::numbers("operation.top_speed", &[8.0, 10.0]),
        ];
        let study = Study::new(base(), axes.clone(), Combination::Product).unwrap();
        let points = study.points().unwrap();
        assert_eq!(points.len(), 6);
        assert_eq!(points[1].case.operation.weight_on_bit, 60e3);
        assert_eq!(points[1].case.operation.top_speed, 10.0);
        assert_eq!(points[2].case.operation.weight_on_bit, 80e3);
        assert_eq!(
            points[5].label(),
            "operation.weight_on_bit = 1e5, operation.top_speed = 10"
        );
        let err = Study::new(base(), axes, Combination::Zip).unwrap_err();
        assert!(matches!(err, StudyError::LengthMismatch { .. }));
        let zip = Study::new(
            base(),
            vec![
                Axis::numbers("stochastic.ou.b1", &[1.0, 0.5]),
                Axis::numbers("stochastic.ou.b2", &[0.05, 0.1]),
            ],
            Combination::Zip,
        )
        .unwrap();
        assert_eq!(
            zip.points().unwrap()[1].case.stochastic.ou,
            crate::config::ProcessSettings::OrnsteinUhlenbeck { b1: 0.5, b2: 0.1 }
        );
    }

    #[test]
    fn invalid_points_and_empty_grids_are_errors() {
        let study = Study::new(
            base(),
            vec![Axis::numbers("stochastic.ou.b2", &[0.05, 2.0])],
            Combination::Product,
        )
        .unwrap();
        let err = study.points().unwrap_err();
        assert!(matches!(err, StudyError::Point { index: 1, .. }), "{err}");
        assert!(err.to_string().contains("stochastic.ou.b2"), "{err}");
        assert!(Study::new(base(), vec![], Combination::Product).is_err());
        // Axes whose product is above the limit (here it overflows usize on 64 bits) are
        // refused, naming each axis' count.
        let wide = linspace(0.0, 1.0, 65_536);
        let keys = [
            "damping.alpha",
            "damping.beta",
            "operation.weight_on_bit",
            "operation.top_speed",
        ];
        let axes: Vec<Axis> = keys.iter().map(|key| Axis::numbers(key, &wide)).collect();
        let err = Study::new(base(), axes, Combination::Product).unwrap_err();
        assert!(matches!(err, StudyError::TooManyPoints(_)), "{err}");
        assert!(err.to_string().contains("65536 × `damping.beta`"), "{err}");
        let err = Study::new(
            base(),
            vec![
                Axis::numbers("damping.alpha", &linspace(0.0, 1.0, 400)),
                Axis::numbers("damping.beta", &linspace(0.0, 1.0, 400)),
            ],
            Combination::Product,
        )
        .unwrap_err();
        assert!(err.to_string().contains("100000 points"), "{err}");
        assert!(
            Study::new(
                base(),
                vec![Axis::numbers("damping.alpha", &[])],
                Combination::Product
            )
            .is_err()
        );
    }

    #[test]
    fn stable_keys_ignore_key_order_and_see_every_value() {
        let a = base();
        let mut reordered = toml::Table::new();
        for (k, v) in a.iter().rev() {
            reordered.insert(k.clone(), v.clone());
        }
        assert_eq!(
            stable_key("deterministic", &a),
            stable_key("deterministic", &reordered)
        );
        assert_ne!(stable_key("deterministic", &a), stable_key("ou", &a));
        let mut b = a.clone();
        set_key(
            &mut b,
            "damping.beta",
            toml::Value::Float(8e-5 * (1.0 + f64::EPSILON)),
        )
        .unwrap();
        assert_ne!(
            stable_key("deterministic", &a),
            stable_key("deterministic", &b)
        );
        assert_eq!(stable_key("deterministic", &a).len(), 16);
    }
    #[test]
    fn crossings_of_a_level_along_a_row() {
        let wob = [60.0, 65.0, 70.0, 75.0];
        let severity = [0.0, 5.0, 45.0, 105.0];
        assert_eq!(first_reaching(&wob, &severity, 10.0), Some((65.0, 70.0)));
        assert_eq!(first_reaching(&wob, &severity, 45.0), Some((65.0, 70.0)));
        // 50 % lies 5/60 of the way from 70 to 75 kN.
        let at = level_crossing(&wob, &severity, 50.0).expect("crossing");
        assert!((at - (70.0 + 5.0 * 5.0 / 60.0)).abs() < 1e-12, "{at}");
        assert_eq!(level_crossing(&wob, &severity, 200.0), None);
        assert_eq!(first_reaching(&wob, &[20.0, 30.0, 40.0, 50.0], 10.0), None);
    }
}
