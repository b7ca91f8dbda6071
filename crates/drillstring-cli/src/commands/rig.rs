//! `drillstring rig`: the laboratory rig of Appendix A — simulate the 1-DOF or 2-DOF model,
//! compare with a measured window (Figs A.7–A.13), optionally calibrate.

use crate::commands::identify::read_identified;
use crate::input::BadInput;
use crate::measured;
use crate::output::{OutputDir, SUMMARY, write_json};
use crate::plot::{Band, Figure, Panel, Series, Style, render};
use crate::progress;
use crate::table::Table;
use anyhow::{Context, Result};
use drillstring::identify::ProcessKind;
use drillstring::rig::calibrate::{Calibration, calibrate, simulated_summary, with_parameters};
use drillstring::rig::stochastic::{
    Comparison, PSD_MAX_HZ, StochasticOneDof, compare, ensemble, window_summary,
};
use drillstring::rig::{
    RigCase, RigModelKind, RigSignals, RigStructure, SignalSummary, law_name, parse_window,
    summarize,
};
use drillstring::stats::welch_psd;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// `drillstring rig`.
#[derive(Debug, clap::Args)]
pub struct RigArgs {
    /// Lumped model: 1dof (Eq A.1 + A.11) or 2dof (Eqs A.1–A.8).
    #[arg(long, value_name = "KIND")]
    pub model: Option<String>,
    /// Rig case file (TOML) merged over the default rig case (`drillstring config --rig`).
    #[arg(value_name = "CASE.toml")]
    pub case: Option<PathBuf>,
    /// The rig case file, as a flag (the same as the positional CASE.toml).
    #[arg(long, value_name = "FILE", conflicts_with = "case")]
    pub config: Option<PathBuf>,
    /// Measurement (.mat or .csv) to compare with.
    #[arg(long, value_name = "FILE")]
    pub data: Option<PathBuf>,
    /// Compared window START:END in seconds.
    #[arg(long, value_name = "START:END")]
    pub window: Option<String>,
    /// Fit the law's parameters (and H̄0, h for 2dof) to the measured window.
    #[arg(long)]
    pub calibrate: bool,
    /// Write summary.json, signals.csv, signals.parquet and plots here.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Write into DIR even if another command wrote it (its files are removed first).
    #[arg(long)]
    pub force: bool,
    /// Validate identified processes: ensembles of the 1-DOF rig with the processes of an
    /// identify.json (`drillstring identify --out`) against the measured window.
    #[arg(long, value_name = "FILE.json")]
    pub stochastic: Option<PathBuf>,
}

/// Examples shown by `--help`.
pub const EXAMPLES: &str = "Examples:
  drillstring rig --model 1dof --data data/lavi-rig-175/175_completo_1.mat \\
      --window 37:41 --out rig1
  drillstring rig --model 2dof --data 175_completo_1.mat --calibrate --out rig2
  drillstring rig my_rig.toml --data run.csv";

/// A simulated window with its summary.
#[derive(Debug, serde::Serialize)]
struct Simulated {
    parameters: Vec<(&'static str, f64)>,
    #[serde(flatten)]
    summary: SignalSummary,
    #[serde(skip)]
    signals: RigSignals,
}

/// Calibration report in summary.json.
#[derive(Debug, serde::Serialize)]
struct CalibrationReport {
    optimizer: &'static str,
    cost: &'static str,
    initial_cost: f64,
    fitted_cost: f64,
    evaluations: usize,
    iterations_per_start: Vec<u64>,
    best_cost_per_start: Vec<f64>,
    seed: u64,
    bounds: Vec<(&'static str, (f64, f64))>,
    /// Best cost after every 10 % of the evaluations.
    best_cost_history: Vec<(usize, f64)>,
    wall_time_s: f64,
}

/// What `summary.json` holds.
#[derive(Debug, serde::Serialize)]
struct RigReport {
    status: &'static str,
    model: RigModelKind,
    window_s: (f64, f64),
    lowpass_cutoff_hz: f64,
    top_speed_rad_s: f64,
    natural_frequency_hz: f64,
    data_file: Option<String>,
    measured: Option<SignalSummary>,
    simulated: Simulated,
    calibrated: Option<Simulated>,
    calibration: Option<CalibrationReport>,
    stochastic: Option<StochasticReport>,
}

/// The measurement against ensembles of the 1-DOF rig with identified processes.
#[derive(Debug, serde::Serialize)]
struct StochasticReport {
    identified: String,
    model: &'static str,
    law: Vec<(&'static str, f64)>,
    samples: usize,
    seed: u64,
    dt_s: f64,
    scheme: &'static str,
    processes: Vec<(ProcessKind, Comparison)>,
}

fn set(table: &mut toml::Table, section: &str, key: &str, value: toml::Value) {
    if let Some(toml::Value::Table(t)) = table.get_mut(section) {
        t.insert(key.to_string(), value);
    }
}

fn read_case(args: &RigArgs) -> Result<RigCase> {
    let file = args.case.as_ref().or(args.config.as_ref());
    let text = match file {
        Some(p) => std::fs::read_to_string(p)
            .map_err(|e| BadInput(format!("cannot read rig case file {}: {e}", p.display())))?,
        None => String::new(),
    };
    let in_file = |e: drillstring::config::ConfigError| match file {
        Some(p) => anyhow::Error::new(e).context(format!("in rig case file {}", p.display())),
        None => e.into(),
    };
    let mut table = RigCase::merged_table(&text).map_err(in_file)?;
    let s = toml::Value::String;
    if let Some(m) = &args.model {
        RigModelKind::from_name("--model", m)?;
        set(&mut table, "rig", "model", s(m.clone()));
    }
    if let Some(w) = &args.window {
        parse_window("--window", w)?;
        set(&mut table, "data", "window", s(w.clone()));
    }
    if let Some(d) = &args.data {
        set(&mut table, "data", "file", s(d.display().to_string()));
    }
    RigCase::from_table(table).map_err(in_file)
}

fn simulated(case: &RigCase, structure: RigStructure) -> Result<Simulated> {
    let (signals, summary) = simulated_summary(
        case,
        structure,
        case.data.window,
        case.data.lowpass_cutoff_hz,
    )
    .context("the rig simulation failed")?;
    let names = drillstring::rig::calibrate::parameter_names(case.model);
    let values = drillstring::rig::calibrate::parameters_of(case);
    Ok(Simulated {
        parameters: names.iter().copied().zip(values).collect(),
        summary,
        signals,
    })
}

/// Runs the command.
pub fn run(args: &RigArgs) -> Result<()> {
    let out = args
        .out
        .as_deref()
        .map(|dir| OutputDir::prepare(dir, "rig", args.force))
        .transpose()?;
    let case = read_case(args)?;
    let (start, end) = case.data.window;
    let measured = if case.data.file.is_empty() {
        None
    } else {
        let all = measured::read(Path::new(&case.data.file), &case.data)?;
        let (t0, t1) = (all.time[0], all.time[all.time.len() - 1]);
        if start < t0 || end > t1 {
            return Err(BadInput(format!(
                "--window {start}:{end} s is outside the data ({t0}–{t1} s in {})",
                case.data.file
            ))
            .into());
        }
        // Filtering the whole record before cutting keeps the filter's ends out of the window.
        Some(
            all.lowpassed(case.data.lowpass_cutoff_hz)
                .window(start, end),
        )
    };
    let measured_summary = measured.as_ref().map(summarize);
    let structure = case.resolve_top_speed(measured_summary.map(|s| s.mean_top_speed_rad_s))?;
    let sim = simulated(&case, structure)?;

    let mut calibrated = None;
    let mut calibration = None;
    if args.calibrate {
        let target = measured_summary.ok_or_else(|| {
            BadInput("--calibrate needs measured data (--data FILE or data.file)".into())
        })?;
        let bar = progress::bar(0, "calibrating", "evaluations", false);
        let clock = Instant::now();
        let fit = calibrate(&case, structure, &target, case.data.window, &|e| {
            bar.set_message(format!("{:.4}", e.best_so_far));
            bar.inc(1);
        })
        .context("the calibration failed")?;
        let wall = clock.elapsed().as_secs_f64();
        bar.finish_and_clear();
        let fitted_case = with_parameters(&case, &fit.fitted);
        calibrated = Some(simulated(&fitted_case, structure)?);
        calibration = Some(report(&fit, wall));
    }

    let stochastic = match &args.stochastic {
        Some(file) => Some(validate(&case, structure, measured.as_ref(), file)?),
        None => None,
    };

    let report = RigReport {
        status: "complete",
        model: case.model,
        window_s: case.data.window,
        lowpass_cutoff_hz: case.data.lowpass_cutoff_hz,
        top_speed_rad_s: structure.top_speed,
        natural_frequency_hz: structure.natural_frequency_hz(),
        data_file: (!case.data.file.is_empty()).then(|| case.data.file.clone()),
        measured: measured_summary,
        simulated: sim,
        calibrated,
        calibration,
        stochastic,
    };
    print_report(&report);
    if let Some(dir) = &out {
        let staging = dir.stage()?;
        write_outputs(staging.path(), &report, measured.as_ref())?;
        staging.commit()?;
        println!("results written to {}", dir.path().display());
    }
    Ok(())
}

/// Ensembles of the 1-DOF rig (Eq A.1 with A.11) with each process of the identify.json
/// `file`, b0 scaled by (μ + H)², the law's coefficients those Y was observed through, compared
/// with the measured window.
fn validate(
    case: &RigCase,
    structure: RigStructure,
    measured: Option<&RigSignals>,
    file: &Path,
) -> Result<StochasticReport> {
    let measured = measured.ok_or_else(|| {
        BadInput("--stochastic needs measured data (--data FILE or data.file)".into())
    })?;
    let identified = read_identified(file)?;
    let one_dof = law_name(RigModelKind::OneDof);
    if identified.law.0 != one_dof {
        return Err(BadInput(format!(
            "--stochastic {}: identified through law {}, but the ensemble is the 1-DOF rig, whose \
             law {one_dof} carries the factor on b0 (identify with --law {one_dof})",
            file.display(),
            identified.law.0
        ))
        .into());
    }
    let mut law = case.one_dof;
    for (name, value) in &identified.law.1 {
        let slot = match name.as_str() {
            "b0" => &mut law.b0,
            "b1" => &mut law.b1,
            "b2" => &mut law.b2,
            "b3" => &mut law.b3,
            _ => continue,
        };
        *slot = *value;
    }
    let target = window_summary(measured);
    let settings = case.stochastic;
    let mut processes = Vec::new();
    for (kind, rate, intensity, mean) in identified.processes {
        let process = kind.process(rate, intensity).map_err(|e| {
            BadInput(format!(
                "--stochastic {}: the identified {} process cannot be simulated: {e}",
                file.display(),
                kind.name()
            ))
        })?;
        let model = StochasticOneDof {
            structure,
            law,
            process: process.as_ref(),
            mean,
        };
        let samples = ensemble(
            &model,
            &case.simulation,
            case.data.window,
            case.data.lowpass_cutoff_hz,
            settings.dt,
            settings.samples,
            settings.seed,
        );
        processes.push((kind, compare(&target, &samples)));
    }
    Ok(StochasticReport {
        identified: file.display().to_string(),
        model: "1dof",
        law: vec![
            ("b0", law.b0),
            ("b1", law.b1),
            ("b2", law.b2),
            ("b3", law.b3),
        ],
        samples: settings.samples,
        seed: settings.seed,
        dt_s: settings.dt,
        scheme: "RK4 with the factor held over each step; H by its exact transition (Itô)",
        processes,
    })
}

fn report(fit: &Calibration, wall: f64) -> CalibrationReport {
    let n = fit.history.len();
    let best_cost_history = (1..=10)
        .map(|k| (k * n / 10).max(1).min(n))
        .filter(|&i| i > 0)
        .map(|i| (i, fit.history[i - 1].best_so_far))
        .collect();
    CalibrationReport {
        optimizer: "argmin Nelder–Mead, log-scaled box, multi-start",
        cost: "100 r_f² + 25 r_S² + r_T̄² + r_σT² + ι_T² (+ r_W̄² + r_σW² + ι_W² for 2dof)",
        initial_cost: fit.initial_cost,
        fitted_cost: fit.fitted_cost,
        evaluations: n,
        iterations_per_start: fit.iterations.clone(),
        best_cost_per_start: fit.start_costs.clone(),
        seed: fit.seed,
        bounds: fit
            .names
            .iter()
            .copied()
            .zip(fit.bounds.iter().copied())
            .collect(),
        best_cost_history,
        wall_time_s: wall,
    }
}

fn print_report(r: &RigReport) {
    println!(
        "{} rig model, Ω = {:.1} RPM, √(k_t/I)/2π = {:.3} Hz, window {}–{} s, low-pass {} Hz",
        r.model.name(),
        r.top_speed_rad_s * 30.0 / std::f64::consts::PI,
        r.natural_frequency_hz,
        r.window_s.0,
        r.window_s.1,
        r.lowpass_cutoff_hz
    );
    println!(
        "{:<12} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9}  loops TOB / WOB",
        "", "f (Hz)", "S_ss (%)", "TOB (Nm)", "σTOB", "WOB (N)", "σWOB"
    );
    let row = |name: &str, s: &SignalSummary| {
        println!(
            "{name:<12} {:>9.3} {:>9.1} {:>9.3} {:>9.3} {:>9.1} {:>9.1}  {:?} ({:+.2}) / {:?} ({:+.2})",
            s.dominant_frequency_hz,
            s.stick_slip_severity_pct,
            s.mean_torque_on_bit_n_m,
            s.std_torque_on_bit_n_m,
            s.mean_weight_on_bit_n,
            s.std_weight_on_bit_n,
            s.torque_loop_direction,
            s.torque_loop_index,
            s.weight_loop_direction,
            s.weight_loop_index
        );
    };
    if let Some(m) = &r.measured {
        row("measured", m);
    }
    row("simulated", &r.simulated.summary);
    if let Some(c) = &r.calibrated {
        row("calibrated", &c.summary);
    }
    if let (Some(c), Some(cal)) = (&r.calibrated, &r.calibration) {
        println!(
            "calibration: cost {:.4} → {:.4} in {} evaluations, {:.1} s",
            cal.initial_cost, cal.fitted_cost, cal.evaluations, cal.wall_time_s
        );
        for (name, v) in &c.parameters {
            println!("  {name:<16} {v:.6e}");
        }
    }
    if let Some(st) = &r.stochastic {
        println!(
            "stochastic validation: {} samples of the 1-DOF rig per process identified in {}",
            st.samples, st.identified
        );
        println!(
            "{:<8} {:<28} {:>10} {:>10} {:>23}  inside",
            "process", "quantity", "measured", "ens. mean", "ensemble 95 % band"
        );
        for (kind, c) in &st.processes {
            for b in &c.quantities {
                println!(
                    "{:<8} {:<28} {:>10.4} {:>10.4} [{:>10.4}, {:>10.4}]  {}",
                    kind.name(),
                    format!("{} ({})", b.quantity, b.unit),
                    b.measured,
                    b.mean,
                    b.q025,
                    b.q975,
                    if b.inside { "yes" } else { "NO" }
                );
            }
            println!(
                "{:<8} TOB PSD up to {PSD_MAX_HZ} Hz: the measurement lies inside the 95 % band at \
                 {:.0} % of the frequencies",
                kind.name(),
                100.0 * c.psd_inside_fraction
            );
        }
    }
}

fn series(name: &str, x: &[f64], y: &[f64], style: Style, color: usize) -> Series {
    Series {
        name: name.to_string(),
        x: x.to_vec(),
        y: y.to_vec(),
        style,
        color: Some(color),
    }
}

/// Every `step`-th sample, enough for a plot of a few seconds.
fn thin(x: &[f64], step: usize) -> Vec<f64> {
    x.iter().step_by(step).copied().collect()
}

/// Writes the files and figures into `dir` (a staging folder), `summary.json` last.
fn write_outputs(dir: &Path, r: &RigReport, measured: Option<&RigSignals>) -> Result<()> {
    let rpm = 30.0 / std::f64::consts::PI;
    let mut curves: Vec<(&str, &RigSignals, Style, usize)> = Vec::new();
    if let Some(m) = measured {
        curves.push(("measured", m, Style::Line, 0));
    }
    // The dashed configured-parameter curve is drawn last, so it stays visible where a
    // calibration barely moved it (1-DOF on run 175).
    if let Some(c) = &r.calibrated {
        curves.push(("calibrated", &c.signals, Style::Line, 2));
    }
    curves.push(("simulated", &r.simulated.signals, Style::Dashed, 1));
    let mut table = Table::new();
    for (name, s, _, _) in &curves {
        table = table
            .f64(format!("{name}_t_s"), s.time.clone())?
            .f64(format!("{name}_bit_speed_rad_s"), s.bit_speed.clone())?
            .f64(format!("{name}_torque_on_bit_n_m"), s.torque_on_bit.clone())?
            .f64(format!("{name}_weight_on_bit_n"), s.weight_on_bit.clone())?;
    }
    table.write_csv(&dir.join("signals.csv"))?;
    table.write_parquet(&dir.join("signals.parquet"))?;

    let step = 5;
    // One legend, in the top panel, which gets headroom above the data for it; the other panels
    // draw the same curves in the same colours and dashes (otherwise every corner of the WOB
    // panel has data and the legend covers some).
    let panel = |label: &str, legend: bool, f: &dyn Fn(&RigSignals) -> Vec<f64>| {
        let series: Vec<Series> = curves
            .iter()
            .map(|(n, s, st, c)| {
                let name = if legend { *n } else { "" };
                series(name, &thin(&s.time, step), &thin(&f(s), step), *st, *c)
            })
            .collect();
        let y_range = legend.then(|| {
            let (lo, hi) = series
                .iter()
                .flat_map(|s| s.y.iter().copied())
                .fold((f64::MAX, f64::MIN), |(lo, hi), v| (lo.min(v), hi.max(v)));
            let span = (hi - lo).max(1e-9);
            (lo - 0.05 * span, hi + 0.75 * span)
        });
        Panel {
            x_label: "Time t (s)".into(),
            y_label: label.into(),
            series,
            y_range,
            ..Panel::default()
        }
    };
    let history = Figure {
        panels: vec![
            panel("Bit speed (RPM)", true, &|s| {
                s.bit_speed.iter().map(|w| w * rpm).collect()
            }),
            panel("TOB (N m)", false, &|s| s.torque_on_bit.clone()),
            panel("WOB (N)", false, &|s| s.weight_on_bit.clone()),
        ],
        height: 900,
        ..Figure::default()
    };
    render(&history, dir, "timeseries")?;

    let lp = |label: &str, f: &dyn Fn(&RigSignals) -> Vec<f64>| Panel {
        x_label: "Bit speed (RPM)".into(),
        y_label: label.into(),
        series: curves
            .iter()
            .map(|(n, s, _, c)| {
                let w: Vec<f64> = s.bit_speed.iter().map(|w| w * rpm).collect();
                series(
                    n,
                    &thin(&w, step),
                    &thin(&f(s), step),
                    Style::LineWithArrows,
                    *c,
                )
            })
            .collect(),
        ..Panel::default()
    };
    let loops = Figure {
        panels: vec![
            lp("TOB (N m)", &|s| s.torque_on_bit.clone()),
            lp("WOB (N)", &|s| s.weight_on_bit.clone()),
        ],
        height: 900,
        width: 800,
        ..Figure::default()
    };
    render_separate(&loops, dir, "loops")?;

    let psd_series: Vec<Series> = curves
        .iter()
        .map(|(n, s, st, c)| {
            let p = welch_psd(&s.bit_speed, s.sample_rate_hz(), s.bit_speed.len());
            let keep = p.frequency_hz.iter().take_while(|&&f| f <= 15.0).count();
            series(n, &p.frequency_hz[..keep], &p.power[..keep], *st, *c)
        })
        .collect();
    // Eight decades below the highest peak: a noise-free simulation's floor would otherwise
    // stretch the axis over twenty and squash the measured spectrum.
    let peak = psd_series
        .iter()
        .flat_map(|s| s.y.iter().copied())
        .filter(|v| v.is_finite())
        .fold(0.0_f64, f64::max);
    let psd = Figure {
        panels: vec![Panel {
            x_label: "Frequency (Hz)".into(),
            y_label: "PSD of bit speed ((rad/s)²/Hz)".into(),
            series: psd_series,
            y_range: (peak > 0.0).then_some((peak * 1e-8, peak * 3.0)),
            log_y: true,
            ..Panel::default()
        }],
        ..Figure::default()
    };
    render(&psd, dir, "psd")?;
    if let Some(st) = &r.stochastic {
        write_stochastic(dir, st)?;
    }
    write_json(&dir.join(SUMMARY), r)
}

/// `stochastic.csv` (the bands of the quantities), `stochastic_psd.parquet` and the TOB PSD
/// figure, one panel per process.
fn write_stochastic(dir: &Path, st: &StochasticReport) -> Result<()> {
    let rows: Vec<(&ProcessKind, &drillstring::rig::stochastic::Band)> = st
        .processes
        .iter()
        .flat_map(|(k, c)| c.quantities.iter().map(move |b| (k, b)))
        .collect();
    Table::new()
        .str("process", rows.iter().map(|(k, _)| k.name()))?
        .str("quantity", rows.iter().map(|(_, b)| b.quantity))?
        .str("unit", rows.iter().map(|(_, b)| b.unit))?
        .f64(
            "measured",
            rows.iter().map(|(_, b)| b.measured).collect::<Vec<_>>(),
        )?
        .f64(
            "ensemble_mean",
            rows.iter().map(|(_, b)| b.mean).collect::<Vec<_>>(),
        )?
        .f64(
            "ensemble_q025",
            rows.iter().map(|(_, b)| b.q025).collect::<Vec<_>>(),
        )?
        .f64(
            "ensemble_q975",
            rows.iter().map(|(_, b)| b.q975).collect::<Vec<_>>(),
        )?
        .bool(
            "inside",
            rows.iter().map(|(_, b)| b.inside).collect::<Vec<_>>(),
        )?
        .write_csv(&dir.join("stochastic.csv"))?;
    let mut psd = Table::new();
    for (kind, c) in &st.processes {
        let p = kind.name();
        psd = psd
            .f64(format!("{p}_frequency_hz"), c.frequency_hz.clone())?
            .f64(format!("{p}_measured"), c.measured_psd.clone())?
            .f64(format!("{p}_median"), c.median_psd.clone())?
            .f64(format!("{p}_q025"), c.q025_psd.clone())?
            .f64(format!("{p}_q975"), c.q975_psd.clone())?;
    }
    psd.write_parquet(&dir.join("stochastic_psd.parquet"))?;
    let panels = st
        .processes
        .iter()
        .enumerate()
        .map(|(i, (kind, c))| {
            let skip = |v: &[f64]| v[1..].to_vec();
            let f = skip(&c.frequency_hz);
            Panel {
                x_label: "Frequency (Hz)".into(),
                y_label: "PSD of TOB ((N m)²/Hz)".into(),
                bands: vec![Band {
                    name: format!(
                        "{} ensemble, {} samples: 95 % band",
                        kind.name().to_uppercase(),
                        c.samples
                    ),
                    x: f.clone(),
                    lower: skip(&c.q025_psd),
                    upper: skip(&c.q975_psd),
                    color: Some(i),
                }],
                series: vec![
                    series(
                        &format!("{} ensemble median", kind.name().to_uppercase()),
                        &f,
                        &skip(&c.median_psd),
                        Style::Dashed,
                        i,
                    ),
                    series("measured", &f, &skip(&c.measured_psd), Style::Line, 6),
                ],
                log_y: true,
                y_range: psd_range(c),
                ..Panel::default()
            }
        })
        .collect();
    let figure = Figure {
        panels,
        height: 450 * st.processes.len() as u32 + 150,
        ..Figure::default()
    };
    render(&figure, dir, "stochastic_tob_psd")?;
    Ok(())
}

/// Seven decades below the highest of the measured PSD and the band, with headroom for the
/// legend.
fn psd_range(c: &Comparison) -> Option<(f64, f64)> {
    let peak = c
        .measured_psd
        .iter()
        .chain(&c.q975_psd)
        .copied()
        .filter(|v| v.is_finite())
        .fold(0.0_f64, f64::max);
    (peak > 0.0).then_some((peak * 1e-7, peak * 30.0))
}

/// Loops have different x data per panel: render each panel as its own figure.
fn render_separate(fig: &Figure, dir: &Path, stem: &str) -> Result<()> {
    for (panel, suffix) in fig.panels.iter().zip(["tob", "wob"]) {
        let one = Figure {
            panels: vec![panel.clone()],
            width: fig.width,
            height: fig.height / 2 + 150,
            ..Figure::default()
        };
        render(&one, dir, &format!("{stem}_{suffix}"))?;
    }
    Ok(())
}
