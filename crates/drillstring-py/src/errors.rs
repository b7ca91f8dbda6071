//! The one place where the library's errors become Python exceptions: bad input (what the CLI
//! exits with code 2 for) is `ValueError` with the CLI's message, a run that failed (exit code 1)
//! is `drillstring.SimulationError`, and an exception raised by Python itself while the engine
//! ran (Ctrl-C, a progress callback's error) passes through unchanged.

use drillstring::config::ConfigError;
use drillstring::ensemble::EnsembleError;
use drillstring::simulate::{ModelError, SimulationError as RunError};
use drillstring::stability::StabilityError;
use drillstring::study::StudyError;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;

pyo3::create_exception!(
    drillstring,
    SimulationError,
    PyRuntimeError,
    "A run that failed (the integration diverged or could not continue), as opposed to bad \
     input, which raises ValueError."
);

/// An error of a call into the engine.
#[derive(Debug)]
pub enum Error {
    /// The user's input: raised as `ValueError`.
    BadInput(String),
    /// A run that failed: raised as `SimulationError`.
    Failed(String),
    /// An exception from Python (KeyboardInterrupt, a callback's error).
    Python(PyErr),
}

impl From<Error> for PyErr {
    fn from(e: Error) -> PyErr {
        match e {
            Error::BadInput(message) => PyValueError::new_err(message),
            Error::Failed(message) => SimulationError::new_err(message),
            Error::Python(err) => err,
        }
    }
}

impl From<PyErr> for Error {
    fn from(e: PyErr) -> Error {
        Error::Python(e)
    }
}

impl From<ConfigError> for Error {
    fn from(e: ConfigError) -> Error {
        Error::BadInput(e.to_string())
    }
}

impl From<StudyError> for Error {
    fn from(e: StudyError) -> Error {
        Error::BadInput(e.to_string())
    }
}

impl From<StabilityError> for Error {
    fn from(e: StabilityError) -> Error {
        Error::BadInput(e.to_string())
    }
}

impl From<ModelError> for Error {
    fn from(e: ModelError) -> Error {
        Error::BadInput(e.to_string())
    }
}

impl From<RunError> for Error {
    fn from(e: RunError) -> Error {
        if e.is_bad_input() {
            Error::BadInput(e.to_string())
        } else {
            Error::Failed(format!("the deterministic simulation failed: {e}"))
        }
    }
}

impl From<EnsembleError> for Error {
    fn from(e: EnsembleError) -> Error {
        if e.is_bad_input() {
            Error::BadInput(e.to_string())
        } else {
            Error::Failed(e.to_string())
        }
    }
}
