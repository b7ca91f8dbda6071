//! The engine's calls — `modes`, `simulate`, `monte_carlo`, `map`, `stability`, `sweep` — and the result classes they
//! return. Each call validates like the CLI, runs without the GIL, stops on Ctrl-C between
//! chunks, and returns the library's own summaries and columns.

use crate::case::{Case, toml_value};
use crate::convert::{columns_dict, pandas_frame, polars_frame, to_python};
use crate::errors::Error;
use crate::interrupt::{Pool, Progress, Watch};
use drillstring::coefficient::CuttingCoefficient;
use drillstring::columns::{Column, Columns};
use drillstring::config::{Case as EngineCase, ProcessSettings};
use drillstring::ensemble::{
    BATCH_LANES, EnsembleStatistics, EnsembleSummary, EnsembleTiming, MonteCarlo as Ensemble,
    SampleResult, run_samples, sample_columns,
};
use drillstring::simulate::{
    ModalStudy, Model, SimulationError as RunError, SimulationReport, bit_spectra, simulate_until,
};
use drillstring::stability::scan_weight_on_bit;
use drillstring::study::{
    Axis, Combination, DETERMINISTIC_SCALARS, STOCHASTIC_SCALARS, Study, StudyPoint,
    deterministic_scalars, set_key, stochastic_scalars, value_label,
};
use drillstring::system::Observation;
use drillstring::units::{Dimension, parse_quantity};
use numpy::PyArray2;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyFloat, PyInt, PyString};
use rayon::prelude::*;
use std::f64::consts::PI;
use std::time::Instant;

/// Chunks of Monte Carlo work per thread between two checks for Ctrl-C: each chunk is whole
/// lock-step batches, and two per thread keep both cores busy to the end of a chunk.
const BATCHES_PER_THREAD: usize = 2;

// ---------------------------------------------------------------------------------------------
// modes

/// The modal analysis of a case (Section 3.6.2): Table 3.2 and the neutral point.
#[pyclass(frozen, module = "drillstring")]
pub struct Modes {
    table: Py<PyDict>,
    summary: Py<PyAny>,
    neutral_point_m: f64,
}

#[pymethods]
impl Modes {
    /// Table 3.2 as columns: `index`, `type` ("torsional"/"axial"), `frequency_hz`,
    /// `damping_ratio` (Eq 3.41), `in_reduced_model`.
    #[getter]
    fn table(&self, py: Python<'_>) -> Py<PyDict> {
        self.table.clone_ref(py)
    }

    /// What `drillstring modes --json` prints (without its status): the modes, the neutral
    /// point, W̄ob and the modes the reduced model keeps.
    #[getter]
    fn summary(&self, py: Python<'_>) -> Py<PyAny> {
        self.summary.clone_ref(py)
    }

    /// Distance above the bit where the prestressed string turns from tension to compression, m.
    #[getter]
    fn neutral_point_m(&self) -> f64 {
        self.neutral_point_m
    }

    /// The table as a polars DataFrame (needs polars).
    fn to_polars<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        polars_frame(py, &self.table)
    }

    /// The table as a pandas DataFrame (needs pandas).
    fn to_pandas<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        pandas_frame(py, &self.table)
    }
}

/// The modal analysis of `case`: natural frequencies, types and damping ratios of the flexible
/// modes (Table 3.2) and the neutral point.
#[pyfunction]
pub fn modes(py: Python<'_>, case: &Case) -> Result<Modes, Error> {
    let study = py.detach(|| ModalStudy::new(&case.case))?;
    let t = &study.table;
    let columns: Columns = vec![
        (
            "index".into(),
            Column::I64(t.modes.iter().map(|m| m.index as i64).collect()),
        ),
        (
            "type".into(),
            Column::Str(t.modes.iter().map(|m| m.kind.name().to_string()).collect()),
        ),
        (
            "frequency_hz".into(),
            Column::F64(t.modes.iter().map(|m| m.frequency_hz).collect()),
        ),
        (
            "damping_ratio".into(),
            Column::F64(t.modes.iter().map(|m| m.damping_ratio).collect()),
        ),
        (
            "in_reduced_model".into(),
            Column::Bool(t.modes.iter().map(|m| m.in_reduced_model).collect()),
        ),
    ];
    Ok(Modes {
        table: columns_dict(py, columns)?,
        summary: to_python(py, t)?,
        neutral_point_m: t.neutral_point_m,
    })
}

// ---------------------------------------------------------------------------------------------
// simulate

/// One deterministic run (Section 3.6): its summary and time series.
#[pyclass(frozen, module = "drillstring")]
pub struct Simulation {
    summary: Py<PyAny>,
    timeseries: Py<PyDict>,
    observations: Vec<Observation>,
    window_start_s: f64,
}

#[pymethods]
impl Simulation {
    /// The keys of `summary.json` of `drillstring simulate` (without its status): S_ss,
    /// dominant frequency, ROP, extreme bit speeds, stuck fraction, window, operating point,
    /// solver statistics, warnings, wall time.
    #[getter]
    fn summary(&self, py: Python<'_>) -> Py<PyAny> {
        self.summary.clone_ref(py)
    }

    /// The columns of `timeseries.parquet`, one numpy array each: `t_s`, top and bit angle and
    /// speed, twist, bit axial displacement and speed, TOB, WOB, depth of cut, top torque.
    #[getter]
    fn timeseries(&self, py: Python<'_>) -> Py<PyDict> {
        self.timeseries.clone_ref(py)
    }

    /// Welch PSDs over the steady-state window (Figs 3.21, 3.31): `frequency_hz`,
    /// `bit_speed_psd_rad2_s2_per_hz`, `bit_axial_speed_psd_m2_s2_per_hz`.
    fn spectra(&self, py: Python<'_>) -> PyResult<Py<PyDict>> {
        let (speed, axial) = py.detach(|| bit_spectra(&self.observations, self.window_start_s));
        columns_dict(
            py,
            vec![
                ("frequency_hz".into(), Column::F64(speed.frequency_hz)),
                (
                    "bit_speed_psd_rad2_s2_per_hz".into(),
                    Column::F64(speed.power),
                ),
                (
                    "bit_axial_speed_psd_m2_s2_per_hz".into(),
                    Column::F64(axial.power),
                ),
            ],
        )
    }

    /// The time series as a polars DataFrame (needs polars).
    fn to_polars<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        polars_frame(py, &self.timeseries)
    }

    /// The time series as a pandas DataFrame (needs pandas).
    fn to_pandas<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        pandas_frame(py, &self.timeseries)
    }
}

/// Integrates `case` for `simulation.duration` (its model, law and operating point); the same
/// run as `drillstring simulate`. `progress` is None, True (a tqdm bar) or a callable
/// `progress(seconds_simulated, duration)`.
#[pyfunction]
#[pyo3(signature = (case, *, progress = None))]
pub fn simulate(
    py: Python<'_>,
    case: &Case,
    progress: Option<&Bound<'_, PyAny>>,
) -> Result<Simulation, Error> {
    let case = &case.case;
    let model = py.detach(|| Model::new(case))?;
    let progress = Progress::new(py, progress, case.simulation.duration, "s", "simulating")?;
    let (run, wall) = py.detach(|| {
        let mut watch = Watch::new(&progress);
        let start = Instant::now();
        let run = simulate_until(&model, &mut |t| watch.go_on(t));
        let wall = start.elapsed().as_secs_f64();
        (run.map_err(|e| stopped_by(e, watch.raised)), wall)
    });
    let sim = run.and_then(|sim| {
        progress.update(py, case.simulation.duration)?;
        Ok(sim)
    });
    progress.close(py)?;
    let sim = sim?;
    let (report, timeseries) = py.detach(|| {
        (
            SimulationReport::new(&model, &sim, wall),
            drillstring::simulate::timeseries_columns(&sim.observations),
        )
    });
    Ok(Simulation {
        summary: to_python(py, &report)?,
        timeseries: columns_dict(py, timeseries)?,
        window_start_s: report.summary.window_start_s,
        observations: sim.observations,
    })
}

/// The exception that stopped a run, if Python raised one; else the run's own error.
fn stopped_by(e: RunError, raised: Option<PyErr>) -> Error {
    match (e, raised) {
        (RunError::Stopped { .. }, Some(err)) => Error::Python(err),
        (e, _) => e.into(),
    }
}

// ---------------------------------------------------------------------------------------------
// monte_carlo

/// A Monte Carlo ensemble of one process (Section 4.3).
#[pyclass(frozen, module = "drillstring")]
pub struct MonteCarlo {
    summary: Py<PyAny>,
    samples: Py<PyDict>,
    envelopes: Py<PyDict>,
    ecdf: Py<PyDict>,
}

#[pymethods]
impl MonteCarlo {
    /// The process's entry of `summary.json` of `drillstring mc`: S_ss statistics, failures,
    /// conv(n_s), the deterministic S_ss, process, scheme, Δ, window, wall times.
    #[getter]
    fn summary(&self, py: Python<'_>) -> Py<PyAny> {
        self.summary.clone_ref(py)
    }

    /// The per-sample table of `samples.parquet` (without `process`): `index`,
    /// `stick_slip_severity_pct`, `status`, `failure_time_s`, extreme speeds, ∫θ̇² dt, initial H.
    #[getter]
    fn samples(&self, py: Python<'_>) -> Py<PyDict> {
        self.samples.clone_ref(py)
    }

    /// The envelopes of `envelopes.parquet` (without `process`): `t_s`, the deterministic bit
    /// speed, and mean/std/q025/q975 of bit speed, bit axial speed, TOB and A4.
    #[getter]
    fn envelopes(&self, py: Python<'_>) -> Py<PyDict> {
        self.envelopes.clone_ref(py)
    }

    /// The ECDF of S_ss over the completed samples (Fig 4.30): `stick_slip_severity_pct`
    /// (sorted) and `probability` (i/n).
    #[getter]
    fn ecdf(&self, py: Python<'_>) -> Py<PyDict> {
        self.ecdf.clone_ref(py)
    }

    /// The per-sample table as a polars DataFrame (needs polars).
    fn to_polars<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        polars_frame(py, &self.samples)
    }

    /// The per-sample table as a pandas DataFrame (needs pandas).
    fn to_pandas<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        pandas_frame(py, &self.samples)
    }
}

/// A Monte Carlo ensemble of `case` with the process `"ou"` (Eq 4.9) or `"cp"` (Eq 4.17): the
/// same run as `drillstring mc --process ou|cp`. `samples` and `seed` override the case's
/// `stochastic.samples` and `stochastic.seed`; sample i depends only on (seed, i), so any
/// `threads` gives the same numbers. `progress` is None, True (a tqdm bar) or a callable
/// `progress(samples_done, samples)`.
#[pyfunction]
#[pyo3(signature = (case, process = "ou", samples = None, seed = None, threads = None, progress = None))]
pub fn monte_carlo(
    py: Python<'_>,
    case: &Case,
    process: &str,
    samples: Option<u64>,
    seed: Option<u64>,
    threads: Option<usize>,
    progress: Option<&Bound<'_, PyAny>>,
) -> Result<MonteCarlo, Error> {
    let mut table = case.table.clone();
    if let Some(n) = samples {
        set_key(&mut table, "stochastic.samples", integer("samples", n)?)?;
    }
    if let Some(s) = seed {
        set_key(&mut table, "stochastic.seed", integer("seed", s)?)?;
    }
    let case = EngineCase::from_table(table)?;
    let settings = match process {
        "ou" => case.stochastic.ou,
        "cp" => case.stochastic.cp,
        other => {
            return Err(Error::BadInput(format!(
                "process \"{other}\": must be one of \"ou\", \"cp\""
            )));
        }
    };
    let pool = Pool::new(threads)?;
    let total = case.stochastic.samples as f64;
    let progress = Progress::new(
        py,
        progress,
        total,
        "samples",
        &format!("{process} ensemble"),
    )?;
    let run = run_ensemble(py, &case, &settings, &pool, &progress, 0.0);
    progress.close(py)?;
    let run = run?;
    let (x, f) = run.stats.severity_ecdf.points();
    Ok(MonteCarlo {
        summary: to_python(py, &run.summary)?,
        samples: columns_dict(py, sample_columns(&run.samples))?,
        envelopes: columns_dict(
            py,
            run.stats
                .envelope_columns(&run.ensemble.deterministic_bit_speed, CuttingCoefficient::of(&case)),
        )?,
        ecdf: columns_dict(
            py,
            vec![
                ("stick_slip_severity_pct".into(), Column::F64(x)),
                ("probability".into(), Column::F64(f)),
            ],
        )?,
    })
}

/// A whole number for a case key that the TOML integer holds.
fn integer(name: &str, n: u64) -> Result<toml::Value, Error> {
    i64::try_from(n)
        .map(toml::Value::Integer)
        .map_err(|_| Error::BadInput(format!("{name}={n}: must be below 2^63")))
}

/// An ensemble with its samples, statistics and summary.
struct EnsembleRun {
    ensemble: Ensemble,
    samples: Vec<SampleResult>,
    stats: EnsembleStatistics,
    summary: EnsembleSummary,
}

/// Runs the ensemble of `case` with `settings` in chunks of whole lock-step batches, without
/// the GIL; between chunks, Ctrl-C raises KeyboardInterrupt and `progress` hears of
/// `done_before` + the samples done. Chunks never change the numbers: sample i is a pure
/// function of (seed, i) in any batch.
fn run_ensemble(
    py: Python<'_>,
    case: &EngineCase,
    settings: &ProcessSettings,
    pool: &Pool,
    progress: &Progress,
    done_before: f64,
) -> Result<EnsembleRun, Error> {
    let start = Instant::now();
    let ensemble = py.detach(|| pool.install(|| Ensemble::new(case, settings)))?;
    py.check_signals()?;
    let n = case.stochastic.samples as u64;
    let chunk = (BATCH_LANES * BATCHES_PER_THREAD * pool.threads()) as u64;
    let mut samples = Vec::with_capacity(n as usize);
    let mut loop_time = 0.0;
    let mut next = 0;
    while next < n {
        let range = next..(next + chunk).min(n);
        next = range.end;
        let loop_start = Instant::now();
        let part = py.detach(|| pool.install(|| run_samples(&ensemble, range, &|| {})));
        loop_time += loop_start.elapsed().as_secs_f64();
        samples.extend(part);
        py.check_signals()?;
        progress.update(py, done_before + next as f64)?;
    }
    let time = ensemble.output_times();
    let stats = py.detach(|| pool.install(|| EnsembleStatistics::new(&samples, &time)));
    let timing = EnsembleTiming {
        wall_time_s: start.elapsed().as_secs_f64(),
        sample_loop_wall_time_s: loop_time,
    };
    let summary = EnsembleSummary::new(&ensemble, settings, &samples, &stats, timing);
    Ok(EnsembleRun {
        ensemble,
        samples,
        stats,
        summary,
    })
}

// ---------------------------------------------------------------------------------------------
// map

/// A stability map: S_ss over a WOB × Ω grid (Figs 3.32/3.33), or with samples an ensemble at
/// every point (Fig 4.31).
#[pyclass(frozen, module = "drillstring")]
pub struct StabilityMap {
    table: Py<PyDict>,
    severity: Py<PyAny>,
    wob_kn: Vec<f64>,
    rpm: Vec<f64>,
}

#[pymethods]
impl StabilityMap {
    /// One row per point, WOB-major: `wob_kn`, `rpm`, the point's scalars (the columns of
    /// `map.parquet`: for a deterministic map S_ss, dominant frequency, ROP, max bit speed/Ω,
    /// stuck fraction, solver steps; for a stochastic one S_ss mean/std/q025/q975, probability
    /// of severe stick-slip, the deterministic S_ss, samples, failed samples) and `status`.
    #[getter]
    fn table(&self, py: Python<'_>) -> Py<PyDict> {
        self.table.clone_ref(py)
    }

    /// S_ss (%; the ensemble mean for a stochastic map) as a 2-D array, rows Ω (`rpm`),
    /// columns WOB (`wob_kn`), ready for `matplotlib.pyplot.contourf(wob_kn, rpm, severity)`.
    #[getter]
    fn severity(&self, py: Python<'_>) -> Py<PyAny> {
        self.severity.clone_ref(py)
    }

    /// The WOB grid, kN.
    #[getter]
    fn wob_kn(&self) -> Vec<f64> {
        self.wob_kn.clone()
    }

    /// The Ω grid, RPM.
    #[getter]
    fn rpm(&self) -> Vec<f64> {
        self.rpm.clone()
    }

    /// The table as a polars DataFrame (needs polars).
    fn to_polars<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        polars_frame(py, &self.table)
    }

    /// The table as a pandas DataFrame (needs pandas).
    fn to_pandas<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        pandas_frame(py, &self.table)
    }
}

/// The stability map of `case` over `wob` (plain numbers in kN, or strings with a unit) × `rpm`
/// (RPM, or strings with a unit): the same points as `drillstring map`. Deterministic without
/// `samples`; with `samples`, an ensemble of `process` ("ou" or "cp") at every point.
/// `progress` is None, True or a callable `progress(done, total)` (points, or samples for a
/// stochastic map).
#[pyfunction]
#[pyo3(signature = (case, wob, rpm, samples = None, process = "ou", seed = None, threads = None, progress = None))]
#[allow(clippy::too_many_arguments)] // the keyword arguments of the Python function
pub fn map(
    py: Python<'_>,
    case: &Case,
    wob: Vec<Bound<'_, PyAny>>,
    rpm: Vec<Bound<'_, PyAny>>,
    samples: Option<u64>,
    process: &str,
    seed: Option<u64>,
    threads: Option<usize>,
    progress: Option<&Bound<'_, PyAny>>,
) -> Result<StabilityMap, Error> {
    let wob_kn = grid("wob", &wob, Dimension::Force, "kN", 1e3)?;
    let rpm_values = grid("rpm", &rpm, Dimension::AngularSpeed, "rpm", PI / 30.0)?;
    let mut table = case.table.clone();
    let stochastic = samples.is_some();
    if let Some(n) = samples {
        if !matches!(process, "ou" | "cp") {
            return Err(Error::BadInput(format!(
                "process \"{process}\": must be one of \"ou\", \"cp\""
            )));
        }
        set_key(&mut table, "stochastic.samples", integer("samples", n)?)?;
        set_key(
            &mut table,
            "stochastic.process",
            toml::Value::String(process.into()),
        )?;
    }
    if let Some(s) = seed {
        set_key(&mut table, "stochastic.seed", integer("seed", s)?)?;
    }
    let newtons: Vec<f64> = wob_kn.iter().map(|w| w * 1e3).collect();
    let rad_s: Vec<f64> = rpm_values.iter().map(|r| r * PI / 30.0).collect();
    let axes = vec![
        Axis::numbers("operation.weight_on_bit", &newtons),
        Axis::numbers("operation.top_speed", &rad_s),
    ];
    let points = Study::new(table, axes, Combination::Product)?.points()?;
    let pool = Pool::new(threads)?;
    let (names, rows): (&[&str], Vec<(Vec<f64>, String)>) = if stochastic {
        let per_point = samples.unwrap_or(0) as f64;
        let total = per_point * points.len() as f64;
        let progress = Progress::new(py, progress, total, "samples", "stochastic map")?;
        let rows = stochastic_points(py, &points, &pool, &progress, per_point);
        progress.close(py)?;
        (&STOCHASTIC_SCALARS, rows?)
    } else {
        let total = points.len() as f64;
        let progress = Progress::new(py, progress, total, "points", "map")?;
        let rows = deterministic_points(py, &points, &pool, &progress);
        progress.close(py)?;
        (&DETERMINISTIC_SCALARS, rows?)
    };
    let coordinates: Vec<(f64, f64)> = wob_kn
        .iter()
        .flat_map(|&w| rpm_values.iter().map(move |&r| (w, r)))
        .collect();
    let mut columns: Columns = Vec::new();
    if stochastic {
        let p = vec![process.to_string(); rows.len()];
        columns.push(("process".into(), Column::Str(p)));
    }
    columns.push((
        "wob_kn".into(),
        Column::F64(coordinates.iter().map(|c| c.0).collect()),
    ));
    columns.push((
        "rpm".into(),
        Column::F64(coordinates.iter().map(|c| c.1).collect()),
    ));
    for (k, name) in names.iter().enumerate() {
        columns.push((
            name.to_string(),
            Column::F64(rows.iter().map(|r| r.0[k]).collect()),
        ));
    }
    columns.push((
        "status".into(),
        Column::Str(rows.iter().map(|r| r.1.clone()).collect()),
    ));
    let severity: Vec<Vec<f64>> = (0..rpm_values.len())
        .map(|j| {
            (0..wob_kn.len())
                .map(|i| rows[i * rpm_values.len() + j].0[0])
                .collect()
        })
        .collect();
    let severity = PyArray2::from_vec2(py, &severity)
        .map_err(|e| Error::Failed(e.to_string()))?
        .into_any()
        .unbind();
    Ok(StabilityMap {
        table: columns_dict(py, columns)?,
        severity,
        wob_kn,
        rpm: rpm_values,
    })
}

// ---------------------------------------------------------------------------------------------
// stability

/// Linear stability of steady drilling (SPEC §8): for each top speed, a scan of W̄ob with every
/// crossing of the imaginary axis and the onset of stick-slip (the first destabilizing Hopf
/// crossing).
#[pyclass(frozen, name = "Stability", module = "drillstring")]
pub struct StabilityScans {
    table: Py<PyDict>,
    scans: Py<PyAny>,
}

#[pymethods]
impl StabilityScans {
    /// One row per top speed: `rpm`, the onset `onset_wob_kn` (NaN when the range has none),
    /// the frequency `onset_frequency_hz` and Table 3.2 number `onset_mode` of the crossing
    /// pair (0 without an onset), and `hidden_instabilities`, the full-model instabilities a
    /// reduced analysis misses.
    #[getter]
    fn table(&self, py: Python<'_>) -> Py<PyDict> {
        self.table.clone_ref(py)
    }

    /// Every scan in full: per top speed its points (unstable count, leading eigenvalues),
    /// skipped values, crossings with their modes, and the hidden instabilities.
    #[getter]
    fn scans(&self, py: Python<'_>) -> Py<PyAny> {
        self.scans.clone_ref(py)
    }

    /// The table as a polars DataFrame (needs polars).
    fn to_polars<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        polars_frame(py, &self.table)
    }

    /// The table as a pandas DataFrame (needs pandas).
    fn to_pandas<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        pandas_frame(py, &self.table)
    }
}

/// Linear stability of `case`'s model (its `model.kind`) at each top speed of `rpm` (RPM, or
/// strings with a unit): a scan of W̄ob from the law's drilling threshold to the weight of the
/// bottom section with the onset of stick-slip, as `drillstring stability --rpm …` scans it.
/// Speeds run in parallel, a few between checks for Ctrl-C.
#[pyfunction]
pub fn stability(
    py: Python<'_>,
    case: &Case,
    rpm: Vec<Bound<'_, PyAny>>,
) -> Result<StabilityScans, Error> {
    let rpm_values = grid("rpm", &rpm, Dimension::AngularSpeed, "rpm", PI / 30.0)?;
    let case = &case.case;
    let model = py.detach(|| Model::new(case))?;
    let speeds: Vec<f64> = rpm_values.iter().map(|r| r * PI / 30.0).collect();
    let mut scans = Vec::with_capacity(speeds.len());
    for chunk in speeds.chunks(rayon::current_num_threads()) {
        let part = py.detach(|| scan_weight_on_bit(&model, case.model.kind, chunk, None))?;
        scans.extend(part);
        py.check_signals()?;
    }
    let onsets: Vec<_> = scans.iter().map(|s| s.scan.onset()).collect();
    let columns: Columns = vec![
        ("rpm".into(), Column::F64(rpm_values)),
        (
            "onset_wob_kn".into(),
            Column::F64(
                onsets
                    .iter()
                    .map(|c| c.map_or(f64::NAN, |c| c.at / 1e3))
                    .collect(),
            ),
        ),
        (
            "onset_frequency_hz".into(),
            Column::F64(
                onsets
                    .iter()
                    .map(|c| c.map_or(f64::NAN, |c| c.eigenpair.frequency_hz))
                    .collect(),
            ),
        ),
        (
            "onset_mode".into(),
            Column::I64(
                onsets
                    .iter()
                    .map(|c| c.map_or(0, |c| c.eigenpair.mode.mode_number as i64))
                    .collect(),
            ),
        ),
        (
            "hidden_instabilities".into(),
            Column::I64(scans.iter().map(|s| s.hidden.len() as i64).collect()),
        ),
    ];
    Ok(StabilityScans {
        table: columns_dict(py, columns)?,
        scans: to_python(py, &scans)?,
    })
}

// ---------------------------------------------------------------------------------------------
// sweep

/// A parameter sweep: the scalars of a run (or an ensemble) of each case of the sweep.
#[pyclass(frozen, module = "drillstring")]
pub struct Sweep {
    table: Py<PyDict>,
}

#[pymethods]
impl Sweep {
    /// One row per case, in sweep order: `case`, each swept key (its value as text), the
    /// case's scalars (the columns of `sweep.parquet`, plus the stuck fraction and solver steps
    /// of a deterministic sweep) and `status`.
    #[getter]
    fn table(&self, py: Python<'_>) -> Py<PyDict> {
        self.table.clone_ref(py)
    }

    /// The table as a polars DataFrame (needs polars).
    fn to_polars<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        polars_frame(py, &self.table)
    }

    /// The table as a pandas DataFrame (needs pandas).
    fn to_pandas<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        pandas_frame(py, &self.table)
    }
}

/// A sweep of `case` over case-file keys, e.g. `sweep(case, {"damping.alpha": [0.1, 0.4]})`:
/// the same cases as `drillstring sweep --set damping.alpha=0.1,0.4`. Several keys run their
/// product, or with `zip=True` their i-th values together. Deterministic without `samples`;
/// with `samples`, an ensemble of each case's `stochastic.process`.
#[pyfunction]
#[pyo3(signature = (case, set, zip = false, samples = None, seed = None, threads = None, progress = None))]
#[allow(clippy::too_many_arguments)] // the keyword arguments of the Python function
pub fn sweep(
    py: Python<'_>,
    case: &Case,
    set: &Bound<'_, PyDict>,
    zip: bool,
    samples: Option<u64>,
    seed: Option<u64>,
    threads: Option<usize>,
    progress: Option<&Bound<'_, PyAny>>,
) -> Result<Sweep, Error> {
    let mut table = case.table.clone();
    if let Some(n) = samples {
        set_key(&mut table, "stochastic.samples", integer("samples", n)?)?;
    }
    if let Some(s) = seed {
        set_key(&mut table, "stochastic.seed", integer("seed", s)?)?;
    }
    let axes = set
        .iter()
        .map(|(key, values)| {
            let key: String = key.extract()?;
            let values: Vec<Bound<'_, PyAny>> = values.extract().map_err(|_| {
                Error::BadInput(format!(
                    "`{key}`: the values must be a list, e.g. [0.1, 0.4]"
                ))
            })?;
            let values = values
                .iter()
                .map(|v| toml_value(&key, v))
                .collect::<Result<_, _>>()?;
            Ok(Axis { key, values })
        })
        .collect::<Result<Vec<_>, Error>>()?;
    let combination = if zip {
        Combination::Zip
    } else {
        Combination::Product
    };
    let keys: Vec<String> = axes.iter().map(|a| a.key.clone()).collect();
    let points = Study::new(table, axes, combination)?.points()?;
    let pool = Pool::new(threads)?;
    let (names, rows): (&[&str], _) = match samples {
        Some(n) => {
            let total = n as f64 * points.len() as f64;
            let progress = Progress::new(py, progress, total, "samples", "stochastic sweep")?;
            let rows = stochastic_points(py, &points, &pool, &progress, n as f64);
            progress.close(py)?;
            (&STOCHASTIC_SCALARS, rows?)
        }
        None => {
            let total = points.len() as f64;
            let progress = Progress::new(py, progress, total, "cases", "sweep")?;
            let rows = deterministic_points(py, &points, &pool, &progress);
            progress.close(py)?;
            (&DETERMINISTIC_SCALARS, rows?)
        }
    };
    let mut columns: Columns = vec![(
        "case".into(),
        Column::I64(points.iter().map(|p| p.index as i64).collect()),
    )];
    for (k, key) in keys.into_iter().enumerate() {
        let labels = points
            .iter()
            .map(|p| value_label(&p.coordinates[k].1))
            .collect();
        columns.push((key, Column::Str(labels)));
    }
    for (k, name) in names.iter().enumerate() {
        let values = rows.iter().map(|r: &(Vec<f64>, String)| r.0[k]).collect();
        columns.push((name.to_string(), Column::F64(values)));
    }
    columns.push((
        "status".into(),
        Column::Str(rows.iter().map(|r| r.1.clone()).collect()),
    ));
    Ok(Sweep {
        table: columns_dict(py, columns)?,
    })
}

/// A grid of the map in the unit of its argument (kN, RPM): numbers as they are, strings with
/// a unit converted; every value > 0. `si_per_unit` turns the unit into SI.
fn grid(
    name: &str,
    values: &[Bound<'_, PyAny>],
    dimension: Dimension,
    unit: &str,
    si_per_unit: f64,
) -> Result<Vec<f64>, Error> {
    if values.is_empty() {
        return Err(Error::BadInput(format!("{name}: the grid has no values")));
    }
    values
        .iter()
        .map(|v| {
            let x = if v.is_instance_of::<PyString>() {
                let text: String = v.extract()?;
                parse_quantity(&text, dimension, unit).map_err(|e| {
                    Error::BadInput(format!("{name}: {e} (a plain number is in {unit})"))
                })? / si_per_unit
            } else if v.is_instance_of::<PyFloat>() || v.is_instance_of::<PyInt>() {
                v.extract::<f64>()?
            } else {
                return Err(Error::BadInput(format!(
                    "{name}: {} is not a number or a string with a unit",
                    v.repr()?
                )));
            };
            if x.is_finite() && x > 0.0 {
                Ok(x)
            } else {
                Err(Error::BadInput(format!("{name}: {x} must be > 0")))
            }
        })
        .collect()
}

/// The deterministic points in parallel, a few per thread between checks for Ctrl-C; a point
/// whose run fails gets NaN scalars and its reason, as in `drillstring map`.
fn deterministic_points(
    py: Python<'_>,
    points: &[StudyPoint],
    pool: &Pool,
    progress: &Progress,
) -> Result<Vec<(Vec<f64>, String)>, Error> {
    let one = |p: &StudyPoint| -> (Vec<f64>, String) {
        let run = Model::new(&p.case)
            .map_err(RunError::from)
            .and_then(|model| drillstring::simulate::simulate(&model, &mut |_| {}));
        match run {
            Ok(sim) => {
                let c = &p.case;
                let s = drillstring::simulate::summarize(
                    &sim.observations,
                    c.operation.top_speed,
                    c.simulation.window,
                    c.simulation.stuck_speed,
                );
                (
                    deterministic_scalars(&s, &sim.stats).to_vec(),
                    "complete".into(),
                )
            }
            Err(e) => failed(&e.to_string(), DETERMINISTIC_SCALARS.len()),
        }
    };
    let mut rows = Vec::with_capacity(points.len());
    for chunk in points.chunks(BATCHES_PER_THREAD * pool.threads()) {
        let part: Vec<_> = py.detach(|| pool.install(|| chunk.par_iter().map(one).collect()));
        rows.extend(part);
        py.check_signals()?;
        progress.update(py, rows.len() as f64)?;
    }
    Ok(rows)
}

/// The stochastic points one after another, each ensemble in chunks; a point whose ensemble
/// cannot run gets NaN scalars and its reason, as in `drillstring map --samples`.
fn stochastic_points(
    py: Python<'_>,
    points: &[StudyPoint],
    pool: &Pool,
    progress: &Progress,
    per_point: f64,
) -> Result<Vec<(Vec<f64>, String)>, Error> {
    let mut rows = Vec::with_capacity(points.len());
    for (k, p) in points.iter().enumerate() {
        let settings = p.case.stochastic.process;
        let done = k as f64 * per_point;
        match run_ensemble(py, &p.case, &settings, pool, progress, done) {
            Ok(run) => rows.push((
                stochastic_scalars(&run.samples, &run.summary).to_vec(),
                "complete".into(),
            )),
            Err(Error::Python(e)) => return Err(Error::Python(e)),
            Err(Error::BadInput(m) | Error::Failed(m)) => {
                rows.push(failed(&m, STOCHASTIC_SCALARS.len()));
            }
        }
    }
    Ok(rows)
}

/// A failed point: every scalar NaN, the status naming the reason.
fn failed(reason: &str, scalars: usize) -> (Vec<f64>, String) {
    (vec![f64::NAN; scalars], format!("failed: {reason}"))
}
