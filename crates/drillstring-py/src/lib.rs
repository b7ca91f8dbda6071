//! The Python module `drillstring`: thin bindings over the library crate.
//!
//! A `#[pyclass]` wraps a library value (a validated case, a run's results); every long call runs
//! without the GIL (`Python::detach`); errors become Python exceptions in one place
//! ([`errors`]); result columns move into numpy arrays without a copy ([`convert`]). Nothing here
//! computes a number the library does not: the summaries, tables and spectra are the library's,
//! the same values the CLI writes.

mod case;
mod convert;
mod errors;
mod interrupt;
mod runs;

use pyo3::prelude::*;

/// The drill-string vibration engine: cases, modes, deterministic runs, Monte Carlo ensembles,
/// stability maps, linear stability and sweeps.
#[pymodule]
#[pyo3(name = "drillstring")]
fn drillstring_py(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add(
        "SimulationError",
        m.py().get_type::<errors::SimulationError>(),
    )?;
    m.add_class::<case::Case>()?;
    m.add_class::<runs::Modes>()?;
    m.add_class::<runs::Simulation>()?;
    m.add_class::<runs::MonteCarlo>()?;
    m.add_class::<runs::StabilityMap>()?;
    m.add_class::<runs::StabilityScans>()?;
    m.add_class::<runs::Sweep>()?;
    m.add_function(wrap_pyfunction!(runs::modes, m)?)?;
    m.add_function(wrap_pyfunction!(runs::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(runs::monte_carlo, m)?)?;
    m.add_function(wrap_pyfunction!(runs::map, m)?)?;
    m.add_function(wrap_pyfunction!(runs::stability, m)?)?;
    m.add_function(wrap_pyfunction!(runs::sweep, m)?)?;
    Ok(())
}
