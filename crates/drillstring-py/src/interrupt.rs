//! Long runs that stay responsive: the engine runs without the GIL and, between chunks of work,
//! the binding takes the GIL back for a moment to let Python handle signals (Ctrl-C raises
//! `KeyboardInterrupt`) and to report progress to a callable or a tqdm bar.

use pyo3::exceptions::{PyImportError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict};
use std::time::{Duration, Instant};

/// How often a run that cannot be cut into chunks (one integration) looks at signals: short
/// enough that Ctrl-C feels immediate, long enough that the GIL round trips cost nothing.
pub const CHECK_INTERVAL: Duration = Duration::from_millis(50);

/// Where a run reports how far it is.
enum Sink {
    /// Nowhere.
    Silent,
    /// `callback(done, total)`.
    Callback(Py<PyAny>),
    /// A tqdm bar (`tqdm.auto`, a widget in Jupyter), closed at the end.
    Bar(Py<PyAny>),
}

/// How far a run is, reported to where the caller asked.
pub struct Progress {
    sink: Sink,
    total: f64,
    /// Whether `done` and `total` count whole things (samples, points), given to Python as
    /// ints, rather than simulated seconds.
    counted: bool,
}

impl Progress {
    /// `progress` as given: None or False (silent), True (a tqdm bar) or a callable taking
    /// `(done, total)`; `total` is counted in `unit` ("s" for simulated seconds, otherwise whole
    /// things such as "samples").
    pub fn new(
        py: Python<'_>,
        progress: Option<&Bound<'_, PyAny>>,
        total: f64,
        unit: &str,
        description: &str,
    ) -> PyResult<Progress> {
        let counted = unit != "s";
        let with = |sink| Progress {
            sink,
            total,
            counted,
        };
        let Some(p) = progress.filter(|p| !p.is_none()) else {
            return Ok(with(Sink::Silent));
        };
        if p.is_instance_of::<PyBool>() {
            if !p.extract::<bool>()? {
                return Ok(with(Sink::Silent));
            }
            let tqdm = py.import("tqdm.auto").map_err(|_| {
                PyImportError::new_err("progress=True needs tqdm (pip install tqdm)")
            })?;
            let kwargs = PyDict::new(py);
            // A bar shows whole seconds: tqdm prints a float's every digit.
            kwargs.set_item("total", total.ceil() as u64)?;
            kwargs.set_item("unit", unit)?;
            kwargs.set_item("desc", description)?;
            let bar = tqdm.getattr("tqdm")?.call((), Some(&kwargs))?;
            return Ok(with(Sink::Bar(bar.unbind())));
        }
        if !p.is_callable() {
            return Err(PyValueError::new_err(format!(
                "progress must be None, True or a callable progress(done, total), not {}",
                p.repr()?
            )));
        }
        Ok(with(Sink::Callback(p.clone().unbind())))
    }

    /// Reports `done` units; an exception from the callback stops the run.
    pub fn update(&self, py: Python<'_>, done: f64) -> PyResult<()> {
        match &self.sink {
            Sink::Silent => Ok(()),
            Sink::Callback(f) => {
                let total = amount(py, self.total, self.counted);
                f.call1(py, (amount(py, done, self.counted), total))
                    .map(drop)
            }
            Sink::Bar(bar) => {
                let bar = bar.bind(py);
                bar.setattr("n", done.floor() as u64)?;
                bar.call_method0("refresh").map(drop)
            }
        }
    }

    /// Closes a bar (also after an error, so a notebook is not left with a stale one).
    pub fn close(&self, py: Python<'_>) -> PyResult<()> {
        match &self.sink {
            Sink::Bar(bar) => bar.call_method0(py, "close").map(drop),
            Sink::Silent | Sink::Callback(..) => Ok(()),
        }
    }
}

/// Checks for signals and reports progress from inside a run that holds no GIL: at most every
/// [`CHECK_INTERVAL`], takes the GIL, runs the signal handlers and updates `progress`. The first
/// exception is kept and the check answers `false` from then on, so the engine stops.
pub struct Watch<'a> {
    progress: &'a Progress,
    last: Instant,
    calls: u32,
    /// The exception that stopped the run.
    pub raised: Option<PyErr>,
}

impl<'a> Watch<'a> {
    /// A watch reporting to `progress`.
    pub fn new(progress: &'a Progress) -> Watch<'a> {
        Watch {
            progress,
            last: Instant::now(),
            calls: 0,
            raised: None,
        }
    }

    /// Whether the run goes on after `done` units.
    pub fn go_on(&mut self, done: f64) -> bool {
        if self.raised.is_some() {
            return false;
        }
        // Reading the clock at every output time would be measurable on a short run.
        self.calls = self.calls.wrapping_add(1);
        if !self.calls.is_multiple_of(64) || self.last.elapsed() < CHECK_INTERVAL {
            return true;
        }
        self.last = Instant::now();
        let checked = Python::attach(|py| {
            py.check_signals()?;
            self.progress.update(py, done)
        });
        match checked {
            Ok(()) => true,
            Err(e) => {
                self.raised = Some(e);
                false
            }
        }
    }
}

/// The rayon pool a call runs on: the global one, or one of `threads` threads for this call.
pub enum Pool {
    /// rayon's global pool (`RAYON_NUM_THREADS` or every core).
    Global,
    /// A pool of its own.
    Own(rayon::ThreadPool),
}

impl Pool {
    /// The pool for `threads` (None: the global pool).
    pub fn new(threads: Option<usize>) -> PyResult<Pool> {
        match threads {
            None => Ok(Pool::Global),
            Some(0) => Err(PyValueError::new_err(
                "threads must be ≥ 1 (or None for every core)",
            )),
            Some(n) => rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .map(Pool::Own)
                .map_err(|e| PyValueError::new_err(format!("threads={n}: {e}"))),
        }
    }

    /// Threads of the pool.
    pub fn threads(&self) -> usize {
        match self {
            Pool::Global => rayon::current_num_threads(),
            Pool::Own(pool) => pool.current_num_threads(),
        }
    }

    /// Runs `work` on the pool.
    pub fn install<T: Send>(&self, work: impl FnOnce() -> T + Send) -> T {
        match self {
            Pool::Global => work(),
            Pool::Own(pool) => pool.install(work),
        }
    }
}

/// `x` as a Python int when it counts whole things, else as a float.
fn amount(py: Python<'_>, x: f64, counted: bool) -> Bound<'_, PyAny> {
    match counted {
        true => (x.round() as u64).into_pyobject(py).map(Bound::into_any),
        false => x.into_pyobject(py).map(Bound::into_any),
    }
    .unwrap_or_else(|never| match never {})
}
