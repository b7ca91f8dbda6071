//! `drillstring mc`: Monte Carlo ensembles of the stochastic drill-string (Section 4.3) for the
//! OU and/or coupled process — summary, envelopes, per-sample results.

use crate::args::{BadInput, CaseArgs, case_table, quantity_flag, set_key};
use crate::figures;
use crate::output::{ensure_dir, print_json, write_json};
use crate::progress;
use crate::table::Table;
use anyhow::Result;
use clap::Args;
use drillstring::config::{Case, ProcessSettings};
use drillstring::ensemble::{
    EnsembleStatistics, Failure, MonteCarlo, SampleResult, SampleStatus, ScalarStatistics,
    run_samples,
};
use drillstring::sde::SchemeInfo;
use drillstring::stochastic::{SCHEME_NAMES, SchemeChoice};
use drillstring::units::Dimension;
use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

/// `drillstring mc`.
#[derive(Debug, Args)]
pub struct McArgs {
    #[command(flatten)]
    pub case: CaseArgs,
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
    /// Weight on bit W̄ob (plain number: kN).
    #[arg(long, value_name = "FORCE")]
    pub wob: Option<String>,
    /// Length of the stochastic run (plain number: s).
    #[arg(long, value_name = "TIME")]
    pub duration: Option<String>,
    /// Print the summary as JSON on stdout.
    #[arg(long)]
    pub json: bool,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Write summary.json, envelopes.parquet, samples.parquet and figures (PNG and SVG) here.
    #[arg(long, value_name = "DIR")]
    pub out: Option<std::path::PathBuf>,
}

/// The summary of one process's ensemble.
#[derive(Debug, serde::Serialize)]
pub struct ProcessSummary {
    /// "complete" when the ensemble ran to the end.
    pub status: &'static str,
    /// Samples run.
    pub samples: u64,
    /// Samples that failed (listed in `failures`).
    pub failed: u64,
    /// Failed samples with index, time and reason.
    pub failures: Vec<Failure>,
    /// S_ss over the stochastic window of the completed samples, %.
    pub stick_slip_severity_pct: ScalarStatistics,
    /// Deterministic S_ss over the same window (A4 ≡ a4m), %.
    pub deterministic_stick_slip_severity_pct: f64,
    /// Completed samples whose S_ss exceeds the deterministic one.
    pub samples_above_deterministic: u64,
    /// conv(n_s) of Eq (4.32) at n_s = 10, 100, 1000… and at the last sample, rad²/s.
    pub convergence: Vec<(u64, f64)>,
    /// Whether any completed sample's bit moved upward (negative axial speed).
    pub any_axial_reversal: bool,
    /// Time average of the ensemble mean of the cutting coefficient A4 over the window, N rad;
    /// a stationary H gives E[A4] = a4m (Eq 4.2).
    pub mean_cutting_coefficient_n_rad: f64,
    /// a4m, N rad.
    pub a4m_n_rad: f64,
    /// The process and its parameters.
    pub process: ProcessParameters,
    /// Seed.
    pub seed: u64,
    /// SDE scheme.
    pub scheme: SchemeInfo,
    /// Time step Δ, s.
    pub dt_s: f64,
    /// Warm-up, pre-simulation and stochastic window, s.
    pub warmup_s: f64,
    /// Pre-simulation of H, s.
    pub presimulation_s: f64,
    /// Stochastic window [start, end], s.
    pub window_s: (f64, f64),
    /// Operating point.
    pub top_speed_rpm: f64,
    /// W̄ob, N.
    pub weight_on_bit_n: f64,
    /// Wall time (warm-up, samples, reduction), s.
    pub wall_time_s: f64,
    /// Sample-steps per second of the sample loop.
    pub sample_steps_per_s: f64,
}

/// Process name and parameters for the summary.
#[derive(Debug, serde::Serialize)]
pub struct ProcessParameters {
    /// "ou" or "cp".
    pub name: &'static str,
    /// Parameter values by name.
    pub parameters: BTreeMap<&'static str, f64>,
    /// h of Eq (4.2).
    pub h: f64,
}

/// Applies flags to the case table.
fn apply_flags(table: &mut toml::Table, args: &McArgs) -> Result<()> {
    let float = toml::Value::Float;
    if let Some(rpm) = &args.rpm {
        set_key(
            table,
            "operation",
            "top_speed",
            float(quantity_flag("rpm", rpm, Dimension::AngularSpeed, "rpm")?),
        );
    }
    if let Some(wob) = &args.wob {
        set_key(
            table,
            "operation",
            "weight_on_bit",
            float(quantity_flag("wob", wob, Dimension::Force, "kN")?),
        );
    }
    if let Some(dt) = &args.dt {
        set_key(
            table,
            "stochastic",
            "dt",
            float(quantity_flag("dt", dt, Dimension::Time, "s")?),
        );
    }
    if let Some(d) = &args.duration {
        set_key(
            table,
            "stochastic",
            "duration",
            float(quantity_flag("duration", d, Dimension::Time, "s")?),
        );
    }
    if let Some(n) = args.samples {
        set_key(
            table,
            "stochastic",
            "samples",
            toml::Value::Integer(i64::try_from(n).unwrap_or(i64::MAX)),
        );
    }
    if let Some(seed) = args.seed {
        let seed = i64::try_from(seed)
            .map_err(|_| BadInput(format!("--seed {seed}: must be below 2^63")))?;
        set_key(table, "stochastic", "seed", toml::Value::Integer(seed));
    }
    if let Some(s) = &args.scheme {
        if SchemeChoice::from_name(s).is_none() {
            return Err(BadInput(format!(
                "--scheme \"{s}\": must be one of {}",
                SCHEME_NAMES.join(", ")
            ))
            .into());
        }
        set_key(
            table,
            "stochastic",
            "scheme",
            toml::Value::String(s.clone()),
        );
    }
    Ok(())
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
    pub summary: ProcessSummary,
    /// Output times of the traces, s (a failed sample's trace covers a prefix of them).
    pub time: Vec<f64>,
    /// Bit speed of the deterministic continuation (A4 ≡ a4m) at `time`, rad/s.
    pub deterministic_bit_speed: Vec<f64>,
    /// Mean cutting coefficient a4m of Eq (4.2), N rad.
    pub mean_cutting_coefficient: f64,
}

/// Runs one process's ensemble with a progress bar.
pub fn run_ensemble(
    case: &Case,
    key: &'static str,
    settings: &ProcessSettings,
    quiet: bool,
) -> Result<Ensemble> {
    let start = Instant::now();
    let mc = MonteCarlo::new(case, settings)?;
    for w in &mc.warnings {
        eprintln!("warning: {w}");
    }
    let n = case.stochastic.samples as u64;
    let bar = progress::bar(n, &format!("{key} ensemble"), "samples", quiet);
    let loop_start = Instant::now();
    let samples = run_samples(&mc, 0..n, &|| bar.inc(1));
    let loop_time = loop_start.elapsed().as_secs_f64();
    bar.finish_and_clear();
    let time = mc.output_times();
    let stats = EnsembleStatistics::new(&samples, &time);
    let (steps, _) = mc.steps();
    let det = mc.deterministic_severity_pct;
    let conv = &stats.convergence;
    let mut marks: Vec<u64> = std::iter::successors(Some(10u64), |k| Some(k * 10))
        .take_while(|&k| k <= conv.len() as u64)
        .collect();
    if !conv.is_empty() {
        marks.push(conv.len() as u64);
    }
    marks.dedup();
    let process = mc.process.as_process();
    let parameters = match *settings {
        ProcessSettings::OrnsteinUhlenbeck { b1, b2 } => BTreeMap::from([("b1", b1), ("b2", b2)]),
        ProcessSettings::Coupled { nu1, nu2 } => BTreeMap::from([("nu1", nu1), ("nu2", nu2)]),
    };
    let summary = ProcessSummary {
        status: "complete",
        samples: stats.samples,
        failed: stats.failures.len() as u64,
        failures: stats.failures.clone(),
        stick_slip_severity_pct: stats.severity.clone(),
        deterministic_stick_slip_severity_pct: det,
        samples_above_deterministic: samples
            .iter()
            .filter(|s| s.completed() && s.stick_slip_severity_pct > det)
            .count() as u64,
        convergence: marks.iter().map(|&k| (k, conv[k as usize - 1])).collect(),
        any_axial_reversal: stats.any_axial_reversal,
        mean_cutting_coefficient_n_rad: time_average(&stats.cutting_coefficient.mean),
        a4m_n_rad: case.stochastic.a4m,
        process: ProcessParameters {
            name: key,
            parameters,
            h: process.h(),
        },
        seed: case.stochastic.seed,
        scheme: mc.scheme.info(),
        dt_s: case.stochastic.dt,
        warmup_s: case.stochastic.warmup,
        presimulation_s: case.stochastic.presimulation,
        window_s: (mc.start_time, mc.start_time + case.stochastic.duration),
        top_speed_rpm: case.operation.top_speed * 30.0 / std::f64::consts::PI,
        weight_on_bit_n: case.operation.weight_on_bit,
        wall_time_s: start.elapsed().as_secs_f64(),
        sample_steps_per_s: (n * steps) as f64 / loop_time.max(1e-9),
    };
    Ok(Ensemble {
        samples,
        stats,
        summary,
        time,
        deterministic_bit_speed: mc.deterministic_bit_speed,
        mean_cutting_coefficient: case.stochastic.a4m,
    })
}

/// Mean of a signal's finite values (NaN when there are none).
fn time_average(values: &[f64]) -> f64 {
    let (sum, n) = values
        .iter()
        .filter(|v| v.is_finite())
        .fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    if n == 0 { f64::NAN } else { sum / n as f64 }
}

/// Envelopes of every ensemble in one long table.
fn envelopes_table(ensembles: &[Ensemble]) -> Result<Table> {
    let mut process = Vec::new();
    let mut t = Vec::new();
    let mut cols: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    for e in ensembles {
        let s = &e.stats;
        process.extend(std::iter::repeat_n(
            e.summary.process.name.to_string(),
            s.time.len(),
        ));
        t.extend_from_slice(&s.time);
        for (name, env) in [
            ("bit_speed_rad_s", &s.bit_speed),
            ("bit_axial_speed_m_s", &s.bit_axial_speed),
            ("torque_on_bit_n_m", &s.torque_on_bit),
            ("cutting_coefficient_n_rad", &s.cutting_coefficient),
        ] {
            for (stat, values) in [
                ("mean", &env.mean),
                ("std", &env.std),
                ("q025", &env.q025),
                ("q975", &env.q975),
            ] {
                cols.entry(format!("{name}_{stat}"))
                    .or_default()
                    .extend_from_slice(values);
            }
        }
    }
    let mut table = Table::new().str("process", process)?.f64("t_s", t)?;
    // Fixed column order: signal by signal, statistic by statistic.
    for name in [
        "bit_speed_rad_s",
        "bit_axial_speed_m_s",
        "torque_on_bit_n_m",
        "cutting_coefficient_n_rad",
    ] {
        for stat in ["mean", "std", "q025", "q975"] {
            let key = format!("{name}_{stat}");
            table = table.f64(key.clone(), cols.remove(&key).unwrap_or_default())?;
        }
    }
    Ok(table)
}

/// Per-sample results of every ensemble.
fn samples_table(ensembles: &[Ensemble]) -> Result<Table> {
    let rows: Vec<(&str, &SampleResult)> = ensembles
        .iter()
        .flat_map(|e| e.samples.iter().map(move |s| (e.summary.process.name, s)))
        .collect();
    let status = |s: &SampleResult| match &s.status {
        SampleStatus::Completed => "completed".to_string(),
        SampleStatus::Failed { reason, .. } => format!("failed: {reason}"),
    };
    Table::new()
        .str("process", rows.iter().map(|r| r.0.to_string()))?
        .i64(
            "index",
            rows.iter().map(|r| r.1.index as i64).collect::<Vec<i64>>(),
        )?
        .f64(
            "stick_slip_severity_pct",
            rows.iter()
                .map(|r| r.1.stick_slip_severity_pct)
                .collect::<Vec<f64>>(),
        )?
        .str("status", rows.iter().map(|r| status(r.1)))?
        .f64(
            "failure_time_s",
            rows.iter()
                .map(|r| match r.1.status {
                    SampleStatus::Failed { time, .. } => time,
                    SampleStatus::Completed => f64::NAN,
                })
                .collect::<Vec<f64>>(),
        )?
        .f64(
            "min_bit_speed_rad_s",
            rows.iter().map(|r| r.1.min_bit_speed).collect::<Vec<f64>>(),
        )?
        .f64(
            "max_bit_speed_rad_s",
            rows.iter().map(|r| r.1.max_bit_speed).collect::<Vec<f64>>(),
        )?
        .f64(
            "min_bit_axial_speed_m_s",
            rows.iter()
                .map(|r| r.1.min_bit_axial_speed)
                .collect::<Vec<f64>>(),
        )?
        .f64(
            "bit_speed_energy_rad2_s",
            rows.iter()
                .map(|r| r.1.bit_speed_energy)
                .collect::<Vec<f64>>(),
        )?
        .f64(
            "initial_process_value",
            rows.iter()
                .map(|r| r.1.initial_process_value)
                .collect::<Vec<f64>>(),
        )
}

/// Writes the ensembles' files; summary.json last, so its presence marks a complete run.
pub fn write_outputs(dir: &Path, ensembles: &[Ensemble]) -> Result<()> {
    ensure_dir(dir)?;
    let summary_path = dir.join("summary.json");
    if summary_path.exists() {
        std::fs::remove_file(&summary_path)?;
    }
    envelopes_table(ensembles)?.write_parquet(&dir.join("envelopes.parquet"))?;
    samples_table(ensembles)?.write_parquet(&dir.join("samples.parquet"))?;
    figures::render_ensemble_figures(ensembles, dir)?;
    write_json(&summary_path, &summary_map(ensembles))
}

fn summary_map(ensembles: &[Ensemble]) -> BTreeMap<&'static str, &ProcessSummary> {
    ensembles
        .iter()
        .map(|e| (e.summary.process.name, &e.summary))
        .collect()
}

/// Runs the command.
pub fn run(args: &McArgs) -> Result<()> {
    let mut table = case_table(args.case.config.as_deref())?;
    apply_flags(&mut table, args)?;
    let case = Case::from_table(table)?;
    let mut ensembles = Vec::new();
    for (key, settings) in selected_processes(&case, &args.process)? {
        ensembles.push(run_ensemble(
            &case,
            key,
            &settings,
            args.quiet || args.json,
        )?);
    }
    if let Some(dir) = &args.out {
        write_outputs(dir, &ensembles)?;
    }
    if args.json {
        return print_json(&summary_map(&ensembles));
    }
    for e in &ensembles {
        let s = &e.summary;
        let q = &s.stick_slip_severity_pct.quantiles;
        println!(
            "{}: {} samples ({} failed), Ω = {:.1} RPM, W̄ob = {:.1} kN, scheme {}, Δ = {} s",
            s.process.name,
            s.samples,
            s.failed,
            s.top_speed_rpm,
            s.weight_on_bit_n / 1e3,
            s.scheme.name,
            s.dt_s
        );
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
        println!("results written to {}", dir.display());
    }
    Ok(())
}
