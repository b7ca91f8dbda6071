//! `drillstring mc`: Monte Carlo ensembles of the stochastic drill-string (Section 4.3) for the
//! OU and/or coupled process — summary, envelopes, per-sample results.

use crate::figures::{self, EnsembleData};
use crate::input::{BadInput, CaseArgs, LawArg, Overrides};
use crate::output::{OutputDir, SUMMARY, print_json, write_json};
use crate::progress;
use crate::shard::{self, Manifest, Part, PartWriter, ShardSpec};
use crate::table::Table;
use anyhow::Result;
use clap::Args;
use drillstring::coefficient::CuttingCoefficient;
use drillstring::columns::{Column, Columns};
use drillstring::config::{Case, ProcessSettings};
use drillstring::ensemble::{
    EnsembleReference, EnsembleSketch, EnsembleStatistics, EnsembleSummary, EnsembleTiming,
    Envelope, MonteCarlo, SampleResult, Trace, run_samples_coarsened, sample_columns, shard_range,
};
use drillstring::sketch::DEFAULT_SKETCH_CAPACITY;
use drillstring::stats::{BinnedQuantiles, torque_speed_envelope};
use drillstring::step_size::{DEFAULT_PILOT_SAMPLES, StepChoice, choose_step};
use drillstring::stochastic::{SCHEME_NAMES, SchemeChoice};
use drillstring::units::Dimension;
use std::collections::BTreeMap;
use std::time::Instant;

/// `drillstring mc`.
#[derive(Debug, Args)]
pub struct McArgs {
    #[command(flatten)]
    pub case: CaseArgs,
    #[command(flatten)]
    pub law: LawArg,
    /// Process driving the cutting coefficient: ou, cp or both.
    #[arg(long, value_name = "NAME", default_value = "both")]
    pub process: String,
    /// Number of samples per process.
    #[arg(long, value_name = "N")]
    pub samples: Option<u64>,
    /// Seed: sample i depends only on (seed, i).
    #[arg(long, value_name = "S")]
    pub seed: Option<u64>,
    /// SDE scheme: exponential-implicit (default), modified-heun or euler-maruyama.
    #[arg(long, value_name = "NAME")]
    pub scheme: Option<String>,
    /// SDE time step Δ (plain number: s).
    #[arg(long, value_name = "TIME")]
    pub dt: Option<String>,
    /// Top speed Ω (plain number: RPM).
    #[arg(long, value_name = "SPEED")]
    pub rpm: Option<String>,
    /// Weight on bit WOB (plain number: kN).
    #[arg(long, value_name = "FORCE")]
    pub wob: Option<String>,
    /// Length of the stochastic run (plain number: s).
    #[arg(long, value_name = "TIME")]
    pub duration: Option<String>,
    #[command(flatten)]
    pub top_drive: crate::input::TopDriveArgs,
    /// Largest error of the mean S_ss allowed, percentage points: runs at the largest Δ = 2ᵏ·dt
    /// whose step-halving estimate on a pilot of 32 samples is below it (same Brownian paths;
    /// reported in summary.json). Without it, Δ = dt.
    #[arg(long, value_name = "POINTS")]
    pub tolerance: Option<f64>,
    /// Print the summary as JSON on stdout.
    #[arg(long)]
    pub json: bool,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Write summary.json, envelopes.parquet, samples.parquet, realizations.parquet and
    /// figures (PNG and SVG) here.
    #[arg(long, value_name = "DIR")]
    pub out: Option<std::path::PathBuf>,
    /// Write into DIR even if another command wrote it (its files are removed first).
    #[arg(long)]
    pub force: bool,
    /// Run only shard K of N (K from 0): samples [⌊K n/N⌋, ⌊(K+1) n/N⌋), written to --out for
    /// `drillstring merge`.
    #[arg(long, value_name = "K/N", value_parser = shard::parse_spec)]
    pub shard: Option<ShardSpec>,
    /// Envelope quantiles from a mergeable sketch (rank error bounded, reported in
    /// summary.json) instead of every trace: memory independent of the number of samples.
    #[arg(long)]
    pub envelope_sketch: bool,
}

/// Examples shown by `--help`.
pub const EXAMPLES: &str = "Examples:
  drillstring mc --samples 200 --out mc100
  drillstring mc --process cp --wob 68 --samples 1000 --seed 7
  drillstring mc my_case.toml --scheme modified-heun --json
  drillstring mc --tolerance 0.2 --out mc-fast
  drillstring mc --samples 100000 --envelope-sketch --shard 3/8 --out shards/3";

/// Completed samples per process whose traces a sketched run (`--envelope-sketch`) keeps: the
/// realizations drawn and the torque–speed graph pool them (the first ones in index order, so
/// the same ones for any split).
pub const TRACED_SAMPLES: usize = 200;

/// Samples run between reductions: a shard streams its samples, so its memory does not grow
/// with their number.
pub const CHUNK: u64 = 512;

/// Completed samples per process whose traces are drawn (and exported) one by one: Fig 4.8b
/// shows five realizations of A4, Fig 4.13 three; the bit-speed figures show the first.
const DRAWN_SAMPLES: usize = 3;

/// Applies the flags to the case table and validates the case; a value the case rejects is
/// reported under its flag.
fn case_with_flags(mut table: toml::Table, args: &McArgs) -> Result<(Case, toml::Table)> {
    let mut flags = Overrides::default();
    let t = &mut table;
    if let Some(rpm) = &args.rpm {
        let unit = "rpm";
        flags.quantity(
            t,
            "rpm",
            rpm,
            Dimension::AngularSpeed,
            unit,
            "operation",
            "top_speed",
        )?;
    }
    if let Some(wob) = &args.wob {
        let unit = "kN";
        flags.quantity(
            t,
            "wob",
            wob,
            Dimension::Force,
            unit,
            "operation",
            "weight_on_bit",
        )?;
    }
    if let Some(dt) = &args.dt {
        flags.quantity(t, "dt", dt, Dimension::Time, "s", "stochastic", "dt")?;
    }
    if let Some(d) = &args.duration {
        flags.quantity(
            t,
            "duration",
            d,
            Dimension::Time,
            "s",
            "stochastic",
            "duration",
        )?;
    }
    if let Some(n) = args.samples {
        let count = toml::Value::Integer(i64::try_from(n).unwrap_or(i64::MAX));
        flags.set(t, "samples", &n.to_string(), "stochastic", "samples", count);
    }
    if let Some(seed) = args.seed {
        let value = i64::try_from(seed)
            .map_err(|_| BadInput(format!("--seed {seed}: must be below 2^63")))?;
        let seed_text = seed.to_string();
        flags.set(
            t,
            "seed",
            &seed_text,
            "stochastic",
            "seed",
            toml::Value::Integer(value),
        );
    }
    if let Some(s) = &args.scheme {
        if SchemeChoice::from_name(s).is_none() {
            return Err(BadInput(format!(
                "--scheme \"{s}\": must be one of {}",
                SCHEME_NAMES.join(", ")
            ))
            .into());
        }
        let name = toml::Value::String(s.clone());
        flags.set(t, "scheme", s, "stochastic", "scheme", name);
    }
    args.top_drive.apply(&mut flags, t);
    Ok((flags.case(table.clone())?, table))
}

/// The processes selected by `--process`.
pub fn selected_processes(case: &Case, name: &str) -> Result<Vec<(&'static str, ProcessSettings)>> {
    match name {
        "ou" => Ok(vec![("ou", case.stochastic.ou)]),
        "cp" => Ok(vec![("cp", case.stochastic.cp)]),
        "both" => Ok(vec![("ou", case.stochastic.ou), ("cp", case.stochastic.cp)]),
        other => Err(BadInput(format!(
            "--process \"{other}\": must be one of \"ou\", \"cp\", \"both\""
        ))
        .into()),
    }
}

/// One process's ensemble: its samples and statistics.
pub struct Ensemble {
    /// Samples in index order.
    pub samples: Vec<SampleResult>,
    /// The reduction.
    pub stats: EnsembleStatistics,
    /// The summary written to summary.json.
    pub summary: EnsembleSummary,
    /// Output times of the traces, s (a failed sample's trace covers a prefix of them).
    pub time: Vec<f64>,
    /// Bit speed of the deterministic continuation (A4 ≡ a4m) at `time`, rad/s.
    pub deterministic_bit_speed: Vec<f64>,
    /// The coefficient H drives: A4 = a4m (h + H)² (Eq 4.2), or RGD's ε = ε_m (h + H)².
    pub coefficient: CuttingCoefficient,
    /// Whether the envelopes were sketched (only the first [`TRACED_SAMPLES`] traces kept).
    pub sketched: bool,
}

/// Runs one process's ensemble with a progress bar, at the case's Δ.
pub fn run_ensemble(
    case: &Case,
    key: &str,
    settings: &ProcessSettings,
    quiet: bool,
) -> Result<Ensemble> {
    let n = case.stochastic.samples as u64;
    let part = run_part(case, key, settings, 0..n, None, None, n, quiet, &mut |_| {
        Ok(true)
    })?;
    assemble(case, key, settings, vec![part], Vec::new())
}

/// Whether sample i of `a` and sample i of `b` are the same sample: the cases differ at most
/// in how many samples they run (sample i is a function of the case, the process and i
/// alone).
pub fn same_samples(a: &Case, b: &Case) -> bool {
    let mut b = b.clone();
    b.stochastic.samples = a.stochastic.samples;
    *a == b
}

/// Samples 0..k of `ensemble`, if it holds them all, traced, at the case's Δ: what a run of
/// the case's first k samples returns.
pub fn first_samples(ensemble: &Ensemble, k: u64) -> Option<&[SampleResult]> {
    let held = ensemble.samples.get(..usize::try_from(k).ok()?)?;
    let whole = ensemble.summary.step_choice.is_none()
        && !ensemble.sketched
        && held.iter().enumerate().all(|(i, s)| s.index == i as u64);
    whole.then_some(held)
}

/// Runs samples `range` of one process in chunks, streaming each into the sketch (if any) and
/// into `sink`, which says whether to keep it in the returned part. A sketched run keeps the
/// traces of its first [`TRACED_SAMPLES`] completed samples only. Given a `tolerance` on the
/// mean S_ss (percentage points), the samples run at the largest Δ that meets it
/// ([`choose_step`], from the run's first pilot samples, so every shard chooses the same Δ).
/// `held` is how many samples' traces are in memory at once (checked against
/// `resources.memory_limit`).
#[allow(clippy::too_many_arguments)] // what to run, how to reduce it, where it goes
pub fn run_part(
    case: &Case,
    key: &str,
    settings: &ProcessSettings,
    range: std::ops::Range<u64>,
    sketch_capacity: Option<usize>,
    tolerance: Option<f64>,
    held: u64,
    quiet: bool,
    sink: &mut dyn FnMut(&SampleResult) -> Result<bool>,
) -> Result<Part> {
    let start = Instant::now();
    let mc = MonteCarlo::holding(case, settings, held)?;
    for w in &mc.warnings {
        eprintln!("warning: {w}");
    }
    let bar = progress::bar(
        range.end - range.start,
        &format!("{key} ensemble"),
        "samples",
        quiet,
    );
    let time = mc.output_times();
    let mut sketch = sketch_capacity.map(|c| EnsembleSketch::new(&time, c));
    let mut samples = Vec::new();
    let mut traced = 0;
    let loop_start = Instant::now();
    let step_choice = tolerance
        .map(|t| choose_step(&mc, t, DEFAULT_PILOT_SAMPLES))
        .transpose()
        .map_err(|e| BadInput(format!("--tolerance: {e}")))?;
    let coarsening = step_choice.as_ref().map_or(1, |c| c.coarsening);
    // The pilot samples (0, 1, …) already ran at the chosen Δ: those in the range are reused.
    let pilot = step_choice.as_ref().map_or(&[][..], |c| c.pilot.as_slice());
    let mut first = range.start;
    while first < range.end {
        let last = range.end.min(first.saturating_add(CHUNK));
        let reused = (pilot.len() as u64).clamp(first, last);
        let mut chunk: Vec<SampleResult> = pilot
            .get(first as usize..reused as usize)
            .unwrap_or_default()
            .to_vec();
        bar.inc(reused - first);
        chunk.extend(run_samples_coarsened(
            &mc,
            reused..last,
            coarsening,
            &|| bar.inc(1),
        ));
        for mut sample in chunk {
            if let Some(sketch) = &mut sketch {
                sketch.push(&sample);
                if sample.completed() && traced < TRACED_SAMPLES {
                    traced += 1;
                } else {
                    sample.trace = Trace::default();
                }
            }
            if sink(&sample)? {
                samples.push(sample);
            }
        }
        first = last;
    }
    let loop_time = loop_start.elapsed().as_secs_f64();
    bar.finish_and_clear();
    let reference = mc.reference();
    Ok(Part {
        range,
        samples,
        sketch,
        time,
        deterministic_bit_speed: mc.deterministic_bit_speed,
        deterministic_severity_pct: reference.deterministic_severity_pct,
        window_s: reference.window_s,
        steps: reference.steps,
        step_choice: step_choice.map(|c| StepChoice {
            pilot: Vec::new(),
            ..c
        }),
        wall_time_s: start.elapsed().as_secs_f64(),
        sample_loop_wall_time_s: loop_time,
    })
}

/// One process's ensemble from its parts (one for an unsharded run, one per shard for a
/// merge): the samples in index order, the sketches merged in range order, and the reduction —
/// the same function of the same samples however they were split. `missing` lists the sample
/// ranges a partial merge lacks.
pub fn assemble(
    case: &Case,
    key: &str,
    settings: &ProcessSettings,
    mut parts: Vec<Part>,
    missing: Vec<(u64, u64)>,
) -> Result<Ensemble> {
    let start = Instant::now();
    parts.sort_by_key(|p| p.range.start);
    let first = parts
        .first()
        .ok_or_else(|| BadInput(format!("no samples of process {key} to reduce")))?;
    let time = first.time.clone();
    let deterministic_bit_speed = first.deterministic_bit_speed.clone();
    let reference = EnsembleReference::new(
        case,
        settings,
        first.deterministic_severity_pct,
        first.window_s,
        first.steps,
    )?;
    let step_choice = first.step_choice.clone();
    let mut sketch: Option<EnsembleSketch> = None;
    let (mut wall, mut loop_time) = (0.0, 0.0);
    let mut pieces = Vec::with_capacity(parts.len());
    for part in parts {
        if let Some(s) = &part.sketch {
            match &mut sketch {
                Some(total) => total.merge(s),
                None => sketch = Some(s.clone()),
            }
        }
        wall += part.wall_time_s;
        loop_time += part.sample_loop_wall_time_s;
        pieces.push(part.samples);
    }
    let samples = drillstring::ensemble::merge(pieces);
    let stats = match &sketch {
        Some(s) => EnsembleStatistics::with_sketch(&samples, &time, s),
        None => EnsembleStatistics::new(&samples, &time),
    };
    let timing = EnsembleTiming {
        wall_time_s: wall + start.elapsed().as_secs_f64(),
        sample_loop_wall_time_s: loop_time,
    };
    let mut summary = EnsembleSummary::of(case, settings, &reference, &samples, &stats, timing)
        .with_missing_samples(missing);
    if let Some(choice) = step_choice {
        summary = summary.with_step_choice(choice);
    }
    if let Some(s) = &sketch {
        summary = summary.with_sketch(s);
    }
    Ok(Ensemble {
        samples,
        stats,
        summary,
        time,
        deterministic_bit_speed,
        coefficient: CuttingCoefficient::of(case),
        sketched: sketch.is_some(),
    })
}

impl Ensemble {
    /// The completed samples whose traces are drawn and exported one by one.
    fn drawn(&self) -> Vec<&SampleResult> {
        self.samples
            .iter()
            .filter(|s| s.completed())
            .take(DRAWN_SAMPLES)
            .collect()
    }

    /// The stochastic bit–rock interaction graph over every completed sample's trace.
    fn torque_speed(&self) -> BinnedQuantiles {
        let pooled = if self.sketched {
            TRACED_SAMPLES
        } else {
            usize::MAX
        };
        let traced: Vec<&SampleResult> = self
            .samples
            .iter()
            .filter(|s| s.completed())
            .take(pooled)
            .collect();
        torque_speed_envelope(&traced, |s| {
            s.trace
                .bit_speed
                .iter()
                .zip(&s.trace.torque_on_bit)
                .map(|(&w, &t)| (f64::from(w), f64::from(t)))
        })
    }

    /// What the figures of this ensemble are drawn from.
    fn figure_data<'a>(
        &'a self,
        drawn: &'a [&'a SampleResult],
        torque_speed: &'a BinnedQuantiles,
    ) -> EnsembleData<'a> {
        let s = &self.summary;
        EnsembleData {
            key: s.process.name,
            drawn,
            stats: &self.stats,
            torque_speed,
            time: &self.time,
            deterministic_bit_speed: &self.deterministic_bit_speed,
            deterministic_severity_pct: s.deterministic_stick_slip_severity_pct,
            coefficient: self.coefficient,
            top_speed_rpm: s.top_speed_rpm,
            weight_on_bit_n: s.weight_on_bit_n,
        }
    }
}

/// Envelopes of every ensemble in one long table.
fn envelopes_table(ensembles: &[Ensemble]) -> Result<Table> {
    long_table(ensembles, |e| {
        e.stats
            .envelope_columns(&e.deterministic_bit_speed, e.coefficient)
    })
}

/// The columns of every ensemble stacked, after a `process` column naming each row's ensemble.
fn long_table(ensembles: &[Ensemble], columns: impl Fn(&Ensemble) -> Columns) -> Result<Table> {
    let mut process = Vec::new();
    let mut stacked: Columns = Vec::new();
    for e in ensembles {
        let part = columns(e);
        let rows = part.first().map_or(0, |(_, c)| c.len());
        process.extend(std::iter::repeat_n(
            e.summary.process.name.to_string(),
            rows,
        ));
        if stacked.is_empty() {
            stacked = part;
            continue;
        }
        for ((_, all), (_, more)) in stacked.iter_mut().zip(part) {
            match (all, more) {
                (Column::F64(a), Column::F64(b)) => a.extend(b),
                (Column::I64(a), Column::I64(b)) => a.extend(b),
                (Column::Str(a), Column::Str(b)) => a.extend(b),
                (Column::Bool(a), Column::Bool(b)) => a.extend(b),
                _ => unreachable!("every ensemble's columns have the same types"),
            }
        }
    }
    Table::new().str("process", process)?.with_columns(stacked)
}

/// Per-sample results of every ensemble.
fn samples_table(ensembles: &[Ensemble]) -> Result<Table> {
    long_table(ensembles, |e| sample_columns(&e.samples))
}

/// The traces of the samples drawn one by one, in one long table.
fn realizations_table(ensembles: &[Ensemble]) -> Result<Table> {
    let mut process = Vec::new();
    let mut index = Vec::new();
    let mut t = Vec::new();
    let mut cols: [Vec<f64>; 4] = Default::default();
    for e in ensembles {
        for sample in e.drawn() {
            let tr = &sample.trace;
            let n = tr.bit_speed.len().min(e.time.len());
            process.extend(std::iter::repeat_n(e.summary.process.name.to_string(), n));
            index.extend(std::iter::repeat_n(sample.index as i64, n));
            t.extend_from_slice(&e.time[..n]);
            for (col, signal) in cols.iter_mut().zip([
                &tr.bit_speed,
                &tr.bit_axial_speed,
                &tr.torque_on_bit,
                &tr.cutting_coefficient,
            ]) {
                col.extend(signal[..n].iter().map(|&v| f64::from(v)));
            }
        }
    }
    let [speed, axial, tob, a4] = cols;
    // One case per run: every ensemble drives the same coefficient.
    let coefficient = ensembles
        .first()
        .map_or("cutting_coefficient_n_rad", |e| e.coefficient.column());
    Table::new()
        .str("process", process)?
        .i64("index", index)?
        .f64("t_s", t)?
        .f64("bit_speed_rad_s", speed)?
        .f64("bit_axial_speed_m_s", axial)?
        .f64("torque_on_bit_n_m", tob)?
        .f64(coefficient, a4)
}

/// The stochastic bit–rock interaction graphs: TOB quantiles per bit-speed bin.
fn torque_speed_table(ensembles: &[Ensemble], graphs: &[BinnedQuantiles]) -> Result<Table> {
    let mut process = Vec::new();
    let mut cols: [Vec<f64>; 4] = Default::default();
    let mut count = Vec::new();
    for (e, g) in ensembles.iter().zip(graphs) {
        process.extend(std::iter::repeat_n(
            e.summary.process.name.to_string(),
            g.centre.len(),
        ));
        count.extend(g.count.iter().map(|&c| c as i64));
        cols[0].extend_from_slice(&g.centre);
        for (col, q) in cols[1..].iter_mut().zip(&g.quantiles) {
            col.extend_from_slice(q);
        }
    }
    let [speed, median, q025, q975] = cols;
    Table::new()
        .str("process", process)?
        .f64("bit_speed_rad_s", speed)?
        .i64("values", count)?
        .f64("torque_on_bit_median_n_m", median)?
        .f64("torque_on_bit_q025_n_m", q025)?
        .f64("torque_on_bit_q975_n_m", q975)
}

/// The mean spectra of every ensemble with their 95 % envelopes.
fn spectra_table(ensembles: &[Ensemble]) -> Result<Table> {
    let mut process = Vec::new();
    let mut f = Vec::new();
    let mut cols: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    let names = [
        "bit_speed_psd_rad2_s2_per_hz",
        "bit_axial_speed_psd_m2_s2_per_hz",
    ];
    for e in ensembles {
        let s = &e.stats;
        process.extend(std::iter::repeat_n(
            e.summary.process.name.to_string(),
            s.psd_frequency_hz.len(),
        ));
        f.extend_from_slice(&s.psd_frequency_hz);
        for (name, env) in names.iter().zip([&s.bit_speed_psd, &s.bit_axial_speed_psd]) {
            for (stat, values) in envelope_columns(env) {
                cols.entry(format!("{name}_{stat}"))
                    .or_default()
                    .extend_from_slice(values);
            }
        }
    }
    let mut table = Table::new()
        .str("process", process)?
        .f64("frequency_hz", f)?;
    for name in names {
        for stat in ["mean", "q025", "q975"] {
            let key = format!("{name}_{stat}");
            table = table.f64(key.clone(), cols.remove(&key).unwrap_or_default())?;
        }
    }
    Ok(table)
}

/// The mean and 95 % band of an envelope of spectra.
fn envelope_columns(env: &Envelope) -> [(&'static str, &[f64]); 3] {
    [
        ("mean", &env.mean),
        ("q025", &env.q025),
        ("q975", &env.q975),
    ]
}

/// Writes the ensembles' files and figures into `dir`, `summary.json` last (see
/// [`OutputDir`]), with the wall time split between `compute_s` (given: what came before) and
/// the writing. The tables, the bit–rock graph and the figures are made in parallel. Returns the
/// output's wall time, s.
pub fn write_outputs(dir: &OutputDir, ensembles: &[Ensemble], compute_s: f64) -> Result<f64> {
    let start = Instant::now();
    let staging = dir.stage()?;
    let path = |name: &str| staging.join(name);
    let (tables, graphs) = rayon::join(
        || -> Result<()> {
            envelopes_table(ensembles)?.write_parquet(&path("envelopes.parquet"))?;
            samples_table(ensembles)?.write_parquet(&path("samples.parquet"))?;
            realizations_table(ensembles)?.write_parquet(&path("realizations.parquet"))?;
            spectra_table(ensembles)?.write_parquet(&path("spectra.parquet"))
        },
        || -> Vec<BinnedQuantiles> { ensembles.iter().map(Ensemble::torque_speed).collect() },
    );
    tables?;
    let drawn: Vec<Vec<&SampleResult>> = ensembles.iter().map(Ensemble::drawn).collect();
    let data: Vec<EnsembleData> = ensembles
        .iter()
        .zip(&drawn)
        .zip(&graphs)
        .map(|((e, d), g)| e.figure_data(d, g))
        .collect();
    let (table, figures) = rayon::join(
        || torque_speed_table(ensembles, &graphs)?.write_parquet(&path("torque_speed.parquet")),
        || figures::render_ensemble_figures(&data, staging.path()),
    );
    table?;
    figures?;
    let timing = WallTimeSplit {
        compute_s,
        output_s: start.elapsed().as_secs_f64(),
    };
    write_json(&path(SUMMARY), &summary_map(ensembles, timing))?;
    staging.commit()?;
    Ok(timing.output_s)
}

/// Wall time of a command split between computing and writing its files and figures.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct WallTimeSplit {
    /// Computing: the samples and their reduction (a merge: reading and reducing the shards), s.
    pub compute_s: f64,
    /// Writing the data files and figures (up to `summary.json`), s.
    pub output_s: f64,
}

/// What `summary.json` holds: each process's summary under its name ("ou", "cp").
#[derive(Debug, serde::Serialize)]
struct McSummary<'a> {
    /// "complete" when every process's ensemble ran and every output was written; "partial"
    /// for a `merge --partial` with samples missing.
    status: &'static str,
    /// Where the command's wall time went.
    timing: WallTimeSplit,
    #[serde(flatten)]
    processes: BTreeMap<&'static str, &'a EnsembleSummary>,
}

fn summary_map(ensembles: &[Ensemble], timing: WallTimeSplit) -> McSummary<'_> {
    let partial = ensembles
        .iter()
        .any(|e| !e.summary.missing_samples.is_empty());
    McSummary {
        status: if partial { "partial" } else { "complete" },
        timing,
        processes: ensembles
            .iter()
            .map(|e| (e.summary.process.name, &e.summary))
            .collect(),
    }
}

/// The part file of a process in a shard folder.
pub fn part_file(process: &str) -> String {
    format!("part-{process}.bin")
}

/// The resolved case a shard ran, as TOML.
pub const SHARD_CASE: &str = "case.toml";

/// Runs shard `spec` of every selected process into `dir` as `args` ask (`--envelope-sketch`,
/// `--tolerance`): a part file per process (streamed, sample by sample), the resolved case, and
/// `shard.json` last.
fn run_shard(
    dir: &OutputDir,
    case: &Case,
    table: &toml::Table,
    spec: ShardSpec,
    args: &McArgs,
) -> Result<()> {
    let sketch = args.envelope_sketch.then_some(DEFAULT_SKETCH_CAPACITY);
    let quiet = args.quiet || args.json;
    let n = case.stochastic.samples as u64;
    let range = shard_range(n, spec.index, spec.count).ok_or_else(|| {
        BadInput(format!(
            "--shard {}/{}: K must be below N",
            spec.index, spec.count
        ))
    })?;
    let staging = dir.stage()?;
    let processes = selected_processes(case, &args.process)?;
    for (key, settings) in &processes {
        let mut writer = PartWriter::create(&staging.join(&part_file(key)))?;
        // The shard writes each sample as it comes: one chunk is in memory at a time.
        let held = CHUNK.min(range.end - range.start);
        let part = run_part(
            case,
            key,
            settings,
            range.clone(),
            sketch,
            args.tolerance,
            held,
            quiet,
            &mut |s| writer.sample(s).map(|()| false),
        )?;
        writer.finish(&part)?;
    }
    let text = toml::to_string(table)?;
    crate::table::atomic_write(&staging.join(SHARD_CASE), text.as_bytes())?;
    let manifest = Manifest {
        status: "complete".into(),
        command: "mc".into(),
        version: env!("CARGO_PKG_VERSION").into(),
        case_hash: shard::case_hash(&text),
        seed: case.stochastic.seed,
        items: n,
        shard: spec.index,
        shards: spec.count,
        range: (range.start, range.end),
        processes: processes.iter().map(|(k, _)| k.to_string()).collect(),
        envelope_sketch: sketch,
        tolerance: args.tolerance,
        samples_split: false,
        args: shard::args_without_placement(),
    };
    write_json(&staging.join(shard::MANIFEST), &manifest)?;
    staging.commit()?;
    if !quiet {
        println!(
            "shard {}/{}: samples {}..{} of {n} written to {}",
            spec.index,
            spec.count,
            range.start,
            range.end,
            dir.path().display()
        );
    }
    Ok(())
}

/// Runs the command.
pub fn run(args: &McArgs) -> Result<()> {
    let out = args
        .out
        .as_deref()
        .map(|dir| OutputDir::prepare(dir, "mc", args.force))
        .transpose()?;
    let mut table = args.case.table()?;
    args.law.apply(&mut table)?;
    let (case, table) = case_with_flags(table, args)?;
    if let Some(t) = args.tolerance
        && !(t.is_finite() && t > 0.0)
    {
        return Err(BadInput(format!(
            "--tolerance {t}: must be a positive number of S_ss percentage points"
        ))
        .into());
    }
    let sketch = args.envelope_sketch.then_some(DEFAULT_SKETCH_CAPACITY);
    let quiet = args.quiet || args.json;
    if let Some(spec) = args.shard {
        let dir = out.as_ref().ok_or_else(|| {
            BadInput("--shard writes a shard for `drillstring merge`: it needs --out DIR".into())
        })?;
        return run_shard(dir, &case, &table, spec, args);
    }
    let n = case.stochastic.samples as u64;
    let held = if sketch.is_some() {
        n.min(CHUNK + TRACED_SAMPLES as u64)
    } else {
        n
    };
    let start = Instant::now();
    let mut ensembles = Vec::new();
    for (key, settings) in selected_processes(&case, &args.process)? {
        let part = run_part(
            &case,
            key,
            &settings,
            0..n,
            sketch,
            args.tolerance,
            held,
            quiet,
            &mut |_| Ok(true),
        )?;
        ensembles.push(assemble(&case, key, &settings, vec![part], Vec::new())?);
    }
    let compute_s = start.elapsed().as_secs_f64();
    let output_s = match &out {
        Some(dir) => write_outputs(dir, &ensembles, compute_s)?,
        None => 0.0,
    };
    if args.json {
        let timing = WallTimeSplit {
            compute_s,
            output_s,
        };
        return print_json(&summary_map(&ensembles, timing));
    }
    for e in &ensembles {
        let s = &e.summary;
        let q = &s.stick_slip_severity_pct.quantiles;
        println!(
            "{}: {} samples ({} failed), Ω = {:.1} RPM, WOB = {:.1} kN, scheme {}, Δ = {} s",
            s.process.name,
            s.samples,
            s.failed,
            s.top_speed_rpm,
            s.weight_on_bit_n / 1e3,
            s.scheme.name,
            s.dt_s
        );
        if let Some(c) = &s.step_choice {
            println!(
                "  Δ = {} s chosen for a tolerance of {} points on the mean S_ss: estimated error {:.3} points ({} pilot samples{})",
                c.dt_s,
                c.tolerance_pct,
                c.error_estimate_pct,
                c.pilot_samples,
                if c.within_tolerance {
                    ""
                } else {
                    "; no Δ meets the tolerance, the case's Δ is kept"
                }
            );
        }
        println!(
            "  S_ss mean {:.2} %, std {:.2}, CoV {:.2} %, min {:.2}, 95 % [{:.2}, {:.2}]; deterministic {:.2} % ({} of {} samples above)",
            s.stick_slip_severity_pct.mean,
            s.stick_slip_severity_pct.std,
            s.stick_slip_severity_pct.cov_pct,
            s.stick_slip_severity_pct.min,
            q.q025,
            q.q975,
            s.deterministic_stick_slip_severity_pct,
            s.samples_above_deterministic,
            s.samples - s.failed
        );
        if let Some(top) = &s.top_speed_fluctuation_pct {
            println!(
                "  top speed fluctuation mean {:.2} %, 95 % [{:.2}, {:.2}]; motor torque {:.2} … {:.2} kN m",
                top.mean,
                top.quantiles.q025,
                top.quantiles.q975,
                s.top_torque_range_n_m.0 / 1e3,
                s.top_torque_range_n_m.1 / 1e3
            );
        }
        for f in s.failures.iter().take(10) {
            println!(
                "  sample {} failed at t = {:.3} s: {}",
                f.index, f.time, f.reason
            );
        }
        println!(
            "  {:.1} s wall, {:.3e} sample-steps/s",
            s.wall_time_s, s.sample_steps_per_s
        );
    }
    if let Some(dir) = &args.out {
        println!(
            "results written to {} ({compute_s:.1} s computing, {output_s:.2} s writing)",
            dir.display()
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::{assert_figures, parquet_column, temp_dir};

    fn small_ensembles() -> (Case, Vec<Ensemble>) {
        let case = Case::from_toml(
            "[stochastic]\nsamples = 3\nduration = 10\nwarmup = 20\npresimulation = 1\n",
        )
        .expect("case");
        let ensembles = selected_processes(&case, "both")
            .expect("processes")
            .iter()
            .map(|(key, settings)| run_ensemble(&case, key, settings, true).expect("ensemble"))
            .collect();
        (case, ensembles)
    }

    #[test]
    fn mc_writes_every_figure_and_the_traces_it_draws() {
        let (_, ensembles) = small_ensembles();
        let root = temp_dir("mc-figures");
        let dir = OutputDir::prepare(&root, "mc", false).expect("folder");
        let output_s = write_outputs(&dir, &ensembles, 1.5).expect("outputs");
        // summary.json splits the wall time: the computing given, the writing measured.
        let text = std::fs::read_to_string(root.join(SUMMARY)).expect("summary");
        let summary: serde_json::Value = serde_json::from_str(&text).expect("json");
        assert_eq!(summary["timing"]["compute_s"], 1.5);
        assert_eq!(summary["timing"]["output_s"], output_s);
        assert!(output_s > 0.0);
        let mut stems = vec![
            ("severity_ecdf".to_string(), "deterministic"),
            ("convergence".to_string(), "Number of samples"),
            (
                "cutting_coefficient_spectrogram_cp".to_string(),
                "Frequency (Hz)",
            ),
        ];
        for p in ["ou", "cp"] {
            stems.extend([
                (format!("bit_speed_envelope_{p}"), "95 % envelope"),
                (format!("axial_speed_envelope_{p}"), "mm/s"),
                (format!("realization_{p}"), "Sample 0"),
                (format!("tob_vs_speed_envelope_{p}"), "Torque on bit (kN m)"),
                (format!("cutting_coefficient_{p}"), "a4m"),
                (format!("psd_envelope_{p}"), "Frequency (Hz)"),
            ]);
        }
        let stems: Vec<(&str, &str)> = stems.iter().map(|(s, l)| (s.as_str(), *l)).collect();
        assert_figures(&root, &stems);
        // The single realizations drawn (samples 0–2 of each process) are in
        // realizations.parquet, every output time of each.
        let index = parquet_column(&root.join("realizations.parquet"), "index");
        let n = ensembles[0].time.len();
        assert_eq!(index.len(), 2 * DRAWN_SAMPLES * n);
        for (k, chunk) in index.chunks(n).enumerate() {
            assert!(chunk.iter().all(|&i| i == (k % DRAWN_SAMPLES) as f64));
        }
        let drawn = &ensembles[0].drawn()[0].trace.bit_speed;
        let exported = parquet_column(&root.join("realizations.parquet"), "bit_speed_rad_s");
        assert!(
            drawn
                .iter()
                .zip(&exported)
                .all(|(a, b)| f64::from(*a) == *b)
        );
        // The deterministic line, the spectra and the TOB bins are exported too.
        let det = parquet_column(
            &root.join("envelopes.parquet"),
            "deterministic_bit_speed_rad_s",
        );
        assert_eq!(det[..n], ensembles[0].deterministic_bit_speed[..n]);
        let bins = parquet_column(&root.join("torque_speed.parquet"), "bit_speed_rad_s");
        assert_eq!(bins.len(), 2 * drillstring::stats::TORQUE_SPEED_BINS);
        assert!(!parquet_column(&root.join("spectra.parquet"), "frequency_hz").is_empty());
        // Tucker–Wang's A4 keeps its column names.
        let a4 = parquet_column(
            &root.join("realizations.parquet"),
            "cutting_coefficient_n_rad",
        );
        assert_eq!(a4.len(), index.len());
        assert_eq!(summary["ou"]["a4m_n_rad"], 9.537e6);
        let _ = std::fs::remove_dir_all(&root);
    }

    /// The first samples of a larger ensemble are the samples of the smaller ensemble of the
    /// same case, traces and all.
    #[test]
    fn an_ensembles_first_samples_are_the_smaller_ensemble_of_the_same_case() {
        let large = Case::from_toml(
            "[stochastic]\nsamples = 5\nduration = 8\nwarmup = 20\npresimulation = 1\n",
        )
        .expect("case");
        let mut small = large.clone();
        small.stochastic.samples = 2;
        assert!(same_samples(&large, &small));
        let mut other_wob = small.clone();
        other_wob.operation.weight_on_bit *= 0.9;
        assert!(!same_samples(&small, &other_wob));
        let settings = large.stochastic.ou;
        let whole = run_ensemble(&large, "ou", &settings, true).expect("ensemble");
        assert!(
            first_samples(&whole, 6).is_none(),
            "only samples the ensemble holds"
        );
        let first = first_samples(&whole, 2).expect("the first two samples");
        let run = run_ensemble(&small, "ou", &settings, true).expect("ensemble");
        assert!(first.iter().all(|s| !s.trace.bit_speed.is_empty()));
        assert_eq!(first, run.samples.as_slice());
    }

    /// Under RGD the outputs carry the intrinsic specific energy ε(t) = ε_m (h + H(t))² in Pa,
    /// under its own names: the column of each drawn sample is its trace, the summary names
    /// ε_m, and the figure is labelled in MPa.
    #[test]
    fn rgd_outputs_name_the_intrinsic_specific_energy() {
        let case = Case::from_toml(
            "[bit_rock]\nlaw = \"rgd\"\n[stochastic]\nsamples = 3\nduration = 5\nwarmup = 20\n\
             presimulation = 1\n",
        )
        .expect("case");
        let ensembles: Vec<Ensemble> = selected_processes(&case, "both")
            .expect("processes")
            .iter()
            .map(|(key, settings)| run_ensemble(&case, key, settings, true).expect("ensemble"))
            .collect();
        let root = temp_dir("mc-rgd");
        let dir = OutputDir::prepare(&root, "mc", false).expect("folder");
        write_outputs(&dir, &ensembles, 1.0).expect("outputs");
        let text = std::fs::read_to_string(root.join(SUMMARY)).expect("summary");
        let summary: serde_json::Value = serde_json::from_str(&text).expect("json");
        for p in ["ou", "cp"] {
            assert_eq!(summary[p]["failed"], 0);
            assert_eq!(summary[p]["intrinsic_specific_energy_pa"], 60e6);
            let mean = summary[p]["mean_intrinsic_specific_energy_pa"]
                .as_f64()
                .expect("mean ε");
            assert!((mean / 60e6 - 1.0).abs() < 0.1, "{p}: {mean}");
            assert!(summary[p].get("a4m_n_rad").is_none());
        }
        let realizations = root.join("realizations.parquet");
        let stored = parquet_column(&realizations, "intrinsic_specific_energy_pa");
        let drawn: Vec<f64> = ensembles
            .iter()
            .flat_map(|e| e.drawn())
            .flat_map(|s| s.trace.cutting_coefficient.iter().map(|&v| f64::from(v)))
            .collect();
        assert_eq!(stored, drawn);
        let mean = parquet_column(
            &root.join("envelopes.parquet"),
            "intrinsic_specific_energy_pa_mean",
        );
        assert_eq!(mean.len(), 2 * ensembles[0].time.len());
        assert_figures(
            &root,
            &[
                (
                    "cutting_coefficient_ou",
                    "Intrinsic specific energy ε (MPa)",
                ),
                ("cutting_coefficient_spectrogram_cp", "Pa²/Hz"),
            ],
        );
        let _ = std::fs::remove_dir_all(&root);
    }
}
