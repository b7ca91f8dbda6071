//! `drillstring.Case`: a validated case with the complete case-file table it came from.

use crate::errors::Error;
use drillstring::config::Case as EngineCase;
use drillstring::study::set_key;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyString, PyTuple};

/// A drill-string case: the case file merged over the default case (the dissertation's case
/// study) and validated exactly as the CLI validates it. Immutable: `with_` returns a new case.
#[pyclass(frozen, module = "drillstring")]
pub struct Case {
    /// The complete case file (every key), as set.
    pub table: toml::Table,
    /// The validated case.
    pub case: EngineCase,
}

impl Case {
    fn from_table(table: toml::Table) -> Result<Case, Error> {
        let case = EngineCase::from_table(table.clone())?;
        Ok(Case { table, case })
    }
}

#[pymethods]
impl Case {
    /// The default case: the dissertation's case study (Table 3.1, Sections 3.6 and 4.3).
    #[staticmethod]
    fn default() -> Result<Case, Error> {
        Case::from_toml("")
    }

    /// A case from case-file text (TOML) merged over the default case.
    #[staticmethod]
    fn from_toml(text: &str) -> Result<Case, Error> {
        Case::from_table(EngineCase::merged_table(text)?)
    }

    /// A case from a case file merged over the default case. As in the CLI, an error in the
    /// file's TOML names the file, and a value the case rejects names its key.
    #[staticmethod]
    fn load(path: std::path::PathBuf) -> Result<Case, Error> {
        let text = std::fs::read_to_string(&path).map_err(PyErr::from)?;
        let table = EngineCase::merged_table(&text)
            .map_err(|e| Error::BadInput(format!("in case file {}: {e}", path.display())))?;
        Case::from_table(table)
    }

    /// The complete case file (every key, units as given); `Case.from_toml` reads it back to
    /// the same case.
    fn to_toml(&self) -> Result<String, Error> {
        toml::to_string(&self.table).map_err(|e| Error::Failed(e.to_string()))
    }

    /// A copy with the given case-file keys set, e.g.
    /// `case.with_(**{"operation.weight_on_bit": "68 kN", "damping.alpha": 0.4})`.
    ///
    /// Keys are the case file's dotted keys (`string.section[1].elements` is 0-based, and
    /// `bit_rock.tucker_wang.b1`…`b5` are accepted); values are numbers in SI units, strings with
    /// a unit ("95.5 rpm"), booleans or names. Validated like the CLI: a bad key, unit or
    /// out-of-range value raises ValueError naming the key.
    #[pyo3(signature = (**keys))]
    fn with_(&self, keys: Option<&Bound<'_, PyDict>>) -> Result<Case, Error> {
        let mut table = self.table.clone();
        for (key, value) in keys.into_iter().flatten() {
            let key: String = key.extract()?;
            set_key(&mut table, &key, toml_value(&key, &value)?)?;
        }
        Case::from_table(table)
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other
            .cast::<Case>()
            .is_ok_and(|o| o.get().case == self.case)
    }

    fn __repr__(&self) -> String {
        let c = &self.case;
        format!(
            "Case(weight_on_bit={:.6} kN, top_speed={:.6} rpm, model=\"{}\", law=\"{}\", \
             sections={})",
            c.operation.weight_on_bit / 1e3,
            c.operation.top_speed * 30.0 / std::f64::consts::PI,
            c.model.kind.name(),
            c.bit_rock.name(),
            c.sections.len()
        )
    }

    /// Pickles as its case file, so cases travel to Dask or Ray workers.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> Result<Bound<'py, PyTuple>, Error> {
        let py = slf.py();
        let from_toml = py.get_type::<Case>().getattr("from_toml")?;
        let text = slf.get().to_toml()?;
        Ok(PyTuple::new(
            py,
            [from_toml, PyTuple::new(py, [text])?.into_any()],
        )?)
    }
}

/// A Python value as a case-file value; anything else is bad input naming the key.
pub fn toml_value(key: &str, value: &Bound<'_, PyAny>) -> Result<toml::Value, Error> {
    if value.is_instance_of::<PyBool>() {
        Ok(toml::Value::Boolean(value.extract()?))
    } else if value.is_instance_of::<PyInt>() {
        let n: i64 = value
            .extract()
            .map_err(|_| Error::BadInput(format!("`{key}`: {value} does not fit in 64 bits")))?;
        Ok(toml::Value::Integer(n))
    } else if value.is_instance_of::<PyFloat>() {
        Ok(toml::Value::Float(value.extract()?))
    } else if value.is_instance_of::<PyString>() {
        Ok(toml::Value::String(value.extract()?))
    } else {
        Err(Error::BadInput(format!(
            "`{key}`: {} is not a number, a string or a boolean",
            value.repr()?
        )))
    }
}
