//! Library values as Python values: named columns as a dict of numpy arrays (each `Vec` moved
//! into its array, not copied), summaries through their serde form as dicts, and the optional
//! polars and pandas frames.

use drillstring::columns::{Column, Columns};
use numpy::IntoPyArray;
use pyo3::exceptions::PyImportError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// `{name: numpy array}` in column order; strings become a list of `str`.
pub fn columns_dict(py: Python<'_>, columns: Columns) -> PyResult<Py<PyDict>> {
    let dict = PyDict::new(py);
    for (name, column) in columns {
        match column {
            Column::F64(v) => dict.set_item(name, v.into_pyarray(py))?,
            Column::I64(v) => dict.set_item(name, v.into_pyarray(py))?,
            Column::Bool(v) => dict.set_item(name, v.into_pyarray(py))?,
            Column::Str(v) => dict.set_item(name, v)?,
        }
    }
    Ok(dict.unbind())
}

/// A serde value (a summary) as Python dicts, lists, floats, ints, strings and booleans.
pub fn to_python<T: serde::Serialize>(py: Python<'_>, value: &T) -> PyResult<Py<PyAny>> {
    Ok(pythonize::pythonize(py, value)?.unbind())
}

/// `polars.DataFrame(columns)`, or ImportError saying how to get polars.
pub fn polars_frame<'py>(py: Python<'py>, columns: &Py<PyDict>) -> PyResult<Bound<'py, PyAny>> {
    frame(py, "polars", columns)
}

/// `pandas.DataFrame(columns)`, or ImportError saying how to get pandas.
pub fn pandas_frame<'py>(py: Python<'py>, columns: &Py<PyDict>) -> PyResult<Bound<'py, PyAny>> {
    frame(py, "pandas", columns)
}

fn frame<'py>(py: Python<'py>, package: &str, columns: &Py<PyDict>) -> PyResult<Bound<'py, PyAny>> {
    let module = py.import(package).map_err(|_| {
        PyImportError::new_err(format!(
            "this needs {package}, which is not installed (pip install {package})"
        ))
    })?;
    module.getattr("DataFrame")?.call1((columns.bind(py),))
}
