//! `drillstring identify`: the stochastic rock process from a measured window — the random
//! factor Y(t) observed through a rig law, the OU and coupled processes fitted by exact
//! likelihood, their uncertainty, diagnostics and the choice between them.

use crate::figures::{FittedProcess, IdentifyFigures, render_identify_figures};
use crate::input::{BadInput, quantity_flag};
use crate::measured;
use crate::output::{OutputDir, SUMMARY, print_json, write_json};
use crate::table::Table;
use anyhow::{Context, Result};
use drillstring::identify::IdentifyError;
use drillstring::identify::bootstrap::{Bootstrap, bootstrap};
use drillstring::identify::estimate::rate_profile;
use drillstring::identify::moments::{MomentEstimate, moment_estimate};
use drillstring::identify::observation::{MIN_SAMPLES, stride};
use drillstring::identify::{
    Diagnostics, Estimate, Fit, IdentificationLaw, ModelChoice, Observation, ObservationSettings,
    ProcessKind, choose, diagnose, fit, observe,
};
use drillstring::rig::calibrate::{calibrate, with_parameters};
use drillstring::rig::{
    MAX_BOOTSTRAP, ProcessSelection, RigCase, RigSignals, law_from_name, parse_window, summarize,
};
use drillstring::units::Dimension;
use serde_json::{Value, json};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Examples for `--help`.
pub const EXAMPLES: &str = "Examples:
  drillstring identify --data data/lavi-rig-175/175_completo_1.mat --window 37:41 \\
      --out id175
  drillstring identify --data run.csv --law rig-1dof --process ou --bootstrap 0 --json
  drillstring identify --data 175_completo_1.mat --calibrate --out id175-calibrated";

/// `drillstring identify`.
#[derive(Debug, clap::Args)]
pub struct IdentifyArgs {
    /// Measurement (.mat or .csv) with the column mapping of the rig case (as `rig --data`).
    #[arg(long, value_name = "FILE")]
    pub data: Option<PathBuf>,
    /// Window START:END in seconds.
    #[arg(long, value_name = "START:END")]
    pub window: Option<String>,
    /// Law whose cutting term carries Y = (h + H)²: rig-1dof (Y on b0 of Eq A.11) or rig-2dof
    /// (Y on a4 of Eq A.5).
    #[arg(long, value_name = "NAME")]
    pub law: Option<String>,
    /// Processes to fit: ou (Eq 4.9), cp (Eq 4.17) or both (and choose between them).
    #[arg(long, value_name = "KIND")]
    pub process: Option<String>,
    /// Rig case file (TOML) merged over the default rig case (`drillstring config --rig`).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Calibrate the law's deterministic coefficients on the window first (as `rig
    /// --calibrate`), then identify Y through the calibrated law.
    #[arg(long)]
    pub calibrate: bool,
    /// Parametric-bootstrap records for the intervals (0: from the observed information only).
    #[arg(long, value_name = "N")]
    pub bootstrap: Option<usize>,
    /// Spacing of the samples the likelihood sees (plain number: s), e.g. "20 ms"; "auto" is
    /// 1/(2 × data.lowpass_cutoff_hz).
    #[arg(long, value_name = "TIME")]
    pub fit_interval: Option<String>,
    /// Write identify.json, h.parquet and the figures here.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Write into DIR even if another command wrote it (its files are removed first).
    #[arg(long)]
    pub force: bool,
    /// Print identify.json on stdout instead of the table.
    #[arg(long)]
    pub json: bool,
}

fn set(table: &mut toml::Table, section: &str, key: &str, value: toml::Value) {
    if let Some(toml::Value::Table(t)) = table.get_mut(section) {
        t.insert(key.to_string(), value);
    }
}

fn read_case(args: &IdentifyArgs) -> Result<RigCase> {
    let text = match &args.config {
        Some(p) => std::fs::read_to_string(p)
            .map_err(|e| BadInput(format!("cannot read rig case file {}: {e}", p.display())))?,
        None => String::new(),
    };
    let in_file = |e: drillstring::config::ConfigError| match &args.config {
        Some(p) => anyhow::Error::new(e).context(format!("in rig case file {}", p.display())),
        None => e.into(),
    };
    let mut table = RigCase::merged_table(&text).map_err(in_file)?;
    let s = toml::Value::String;
    if let Some(w) = &args.window {
        parse_window("--window", w)?;
        set(&mut table, "data", "window", s(w.clone()));
    }
    if let Some(d) = &args.data {
        set(&mut table, "data", "file", s(d.display().to_string()));
    }
    if let Some(l) = &args.law {
        law_from_name("--law", l)?;
        set(&mut table, "identify", "law", s(l.clone()));
    }
    if let Some(p) = &args.process {
        ProcessSelection::from_name("--process", p)?;
        set(&mut table, "identify", "process", s(p.clone()));
    }
    if let Some(f) = &args.fit_interval {
        if f.trim() != "auto" {
            quantity_flag("fit-interval", f, Dimension::Time, "s")?;
        }
        set(&mut table, "identify", "fit_interval", s(f.clone()));
    }
    if let Some(b) = args.bootstrap {
        let count = i64::try_from(b)
            .ok()
            .filter(|b| *b <= MAX_BOOTSTRAP)
            .ok_or_else(|| {
                BadInput(format!("--bootstrap {b}: must lie in [0, {MAX_BOOTSTRAP}]"))
            })?;
        set(
            &mut table,
            "identify",
            "bootstrap",
            toml::Value::Integer(count),
        );
    }
    RigCase::from_table(table).map_err(in_file)
}

/// The measured record (checked to contain the window).
fn measured_record(case: &RigCase) -> Result<RigSignals> {
    if case.data.file.is_empty() {
        return Err(
            BadInput("identify needs measured data: --data FILE (or data.file)".into()).into(),
        );
    }
    let all = measured::read(Path::new(&case.data.file), &case.data)?;
    let (start, end) = case.data.window;
    let (t0, t1) = (all.time[0], all.time[all.time.len() - 1]);
    if start < t0 || end > t1 {
        return Err(BadInput(format!(
            "--window {start}:{end} s is outside the data ({t0}–{t1} s in {})",
            case.data.file
        ))
        .into());
    }
    Ok(all)
}

/// One process's results.
struct Identified {
    fit: Fit,
    moments: MomentEstimate,
    bootstrap: Option<Bootstrap>,
    diagnostics: Diagnostics,
    profile_rates: Vec<f64>,
    profile: Vec<f64>,
}

impl Identified {
    /// The reported intervals: the bootstrap-t ones if bootstrapped, else the information's.
    fn interval(&self, i: usize) -> (f64, f64) {
        match &self.bootstrap {
            Some(b) => b.parameters[i].ci95,
            None => self.estimates()[i].ci95,
        }
    }

    fn estimates(&self) -> [Estimate; 4] {
        let f = &self.fit;
        [f.rate, f.intensity, f.mean, f.noise]
    }
}

/// Rates at which the profile likelihood is drawn: 61 points over the reported interval and
/// the maximum, widened by half the interval's width on each side, above 1 % of the maximum.
fn profile_grid(fit: &Fit, ci: (f64, f64)) -> Vec<f64> {
    let lo_end = ci.0.min(fit.rate.estimate);
    let hi_end = ci.1.max(fit.rate_mle);
    let width = (hi_end - lo_end).max(0.1 * fit.rate_mle);
    let lo = (lo_end - 0.5 * width).max(0.01 * fit.rate_mle);
    let hi = hi_end + 0.5 * width;
    (0..61).map(|i| lo + (hi - lo) * i as f64 / 60.0).collect()
}

fn identify_one(
    obs: &Observation,
    kind: ProcessKind,
    replications: usize,
    seed: u64,
) -> Identified {
    let f = fit(obs, kind);
    let b = (replications > 0).then(|| bootstrap(obs, &f, replications, seed));
    let ci = b.as_ref().map_or(f.rate.ci95, |b| b.parameters[0].ci95);
    let profile_rates = profile_grid(&f, ci);
    let profile = rate_profile(obs, kind, &profile_rates)
        .into_iter()
        .map(|l| l - f.log_likelihood)
        .collect();
    Identified {
        moments: moment_estimate(obs, kind),
        diagnostics: diagnose(obs, &f),
        bootstrap: b,
        fit: f,
        profile_rates,
        profile,
    }
}

/// Runs the command.
pub fn run(args: &IdentifyArgs) -> Result<()> {
    let clock = Instant::now();
    let out = args
        .out
        .as_deref()
        .map(|dir| OutputDir::prepare(dir, "identify", args.force))
        .transpose()?;
    let mut case = read_case(args)?;
    let record = measured_record(&case)?;
    let (start, end) = case.data.window;
    // Y from the unfiltered window: Y = (TOB − R(w))/C(w) is nonlinear in the bit speed, and
    // low-passing TOB and w before the division (as `rig` does to compare signals) mixes their
    // sharp stick-slip harmonics into a periodic artifact in Y — on a simulated record with
    // b₁ = 2 s⁻¹ the rig's 10 Hz filter made the estimate 18 s⁻¹ (tests/identify.rs). The
    // likelihood sees samples one fit interval apart instead.
    let signals = record.window(start, end);
    let settings = &case.identify;
    let mut calibrated = false;
    if args.calibrate {
        // The calibration compares filtered signals, as `rig --calibrate` does.
        let filtered = record
            .lowpassed(case.data.lowpass_cutoff_hz)
            .window(start, end);
        let measured = summarize(&filtered);
        let structure = case.resolve_top_speed(Some(measured.mean_top_speed_rad_s))?;
        let target = RigCase {
            model: settings.law,
            ..case.clone()
        };
        let fitted = calibrate(&target, structure, &measured, case.data.window, &|_| {})
            .context("the calibration failed")?;
        case = with_parameters(&target, &fitted.fitted);
        calibrated = true;
    }
    let settings = case.identify.clone();
    let law = IdentificationLaw::from_case(&case, settings.law);
    let n = signals.time.len();
    if n < MIN_SAMPLES {
        let e = IdentifyError::TooFewSamples {
            samples: n,
            minimum: MIN_SAMPLES,
        };
        return Err(BadInput(format!("{}: {e}", case.data.file)).into());
    }
    let window_length = case.data.window.1 - case.data.window.0;
    let sampling = if n > 1 {
        window_length / (n - 1) as f64
    } else {
        window_length
    };
    let stride = stride(
        sampling,
        window_length,
        case.data.lowpass_cutoff_hz,
        settings.fit_interval,
    )
    .map_err(|e| BadInput(format!("identify.fit_interval: {e}")))?;
    let obs = observe(
        &signals,
        law,
        ObservationSettings {
            min_bit_speed: settings.min_bit_speed,
            stride,
        },
    )
    .map_err(|e| BadInput(format!("{}: {e}", case.data.file)))?;
    let kinds: &[ProcessKind] = match settings.processes {
        ProcessSelection::Ou => &[ProcessKind::Ou],
        ProcessSelection::Cp => &[ProcessKind::Cp],
        ProcessSelection::Both => &[ProcessKind::Ou, ProcessKind::Cp],
    };
    let results: Vec<Identified> = kinds
        .iter()
        .map(|&k| identify_one(&obs, k, settings.bootstrap, settings.seed))
        .collect();
    let fits: Vec<Fit> = results.iter().map(|r| r.fit.clone()).collect();
    let choice = choose(&fits);
    let report = report(
        &case,
        &obs,
        &results,
        choice.as_ref(),
        calibrated,
        clock.elapsed().as_secs_f64(),
    );
    if args.json {
        print_json(&report)?;
    } else {
        print_table(&case, &obs, &results, choice.as_ref());
    }
    if let Some(dir) = &out {
        let staging = dir.stage()?;
        write_outputs(staging.path(), &obs, &results, choice.as_ref(), &report)?;
        staging.commit()?;
        if !args.json {
            println!("results written to {}", dir.path().display());
        }
    }
    Ok(())
}

/// Display names of the four parameters of a process.
fn names(kind: ProcessKind) -> [String; 4] {
    [
        kind.rate_name().to_string(),
        kind.intensity_name().to_string(),
        "h".to_string(),
        "noise_std_n_m".to_string(),
    ]
}

fn units(kind: ProcessKind) -> [&'static str; 4] {
    [kind.rate_unit(), kind.intensity_unit(), "", "N m"]
}

fn label(kind: ProcessKind) -> &'static str {
    match kind {
        ProcessKind::Ou => "OU (Eq 4.9)",
        ProcessKind::Cp => "CP (Eq 4.17)",
    }
}

fn intervals_label(results: &[Identified]) -> String {
    match results.first().and_then(|r| r.bootstrap.as_ref()) {
        Some(b) => format!(
            "bootstrap-t, {} parametric-bootstrap records (seed {})",
            b.replications, b.seed
        ),
        None => "Wald, from the observed information".into(),
    }
}

fn report(
    case: &RigCase,
    obs: &Observation,
    results: &[Identified],
    choice: Option<&ModelChoice>,
    calibrated: bool,
    wall: f64,
) -> Value {
    let observed_factor: Vec<f64> = obs
        .factor
        .iter()
        .zip(&obs.observed)
        .filter(|(_, o)| **o)
        .map(|(y, _)| *y)
        .collect();
    let m = observed_factor.iter().sum::<f64>() / observed_factor.len() as f64;
    let sd = (observed_factor.iter().map(|y| (y - m).powi(2)).sum::<f64>()
        / observed_factor.len() as f64)
        .sqrt();
    let mut processes = serde_json::Map::new();
    for r in results {
        let kind = r.fit.process;
        let mut p = serde_json::Map::new();
        for (i, (name, unit)) in names(kind).iter().zip(units(kind)).enumerate() {
            let e = r.estimates()[i];
            let mut entry = json!({
                "estimate": e.estimate,
                "std_error": e.std_error,
                "ci95": r.interval(i),
                "ci95_information": e.ci95,
                "unit": unit,
            });
            if i == 0 {
                entry["mle"] = json!(r.fit.rate_mle);
                entry["bias_correction"] = json!(r.fit.rate_bias);
            }
            if let Some(b) = &r.bootstrap {
                let d = b.parameters[i];
                entry["bootstrap"] = json!({"mean": d.mean, "std": d.std, "bias": d.bias, "simulated_with": d.simulated_with});
            }
            p.insert(name.clone(), entry);
        }
        let d = &r.diagnostics;
        p.insert("h_from_eq_4_14".into(), json!(r.fit.implied_h()));
        p.insert(
            "valid".into(),
            json!(match r.fit.constraint() {
                Ok(()) => Value::Bool(true),
                Err(e) => Value::String(e.to_string()),
            }),
        );
        p.insert("log_likelihood".into(), json!(r.fit.log_likelihood));
        p.insert("aic".into(), json!(r.fit.aic()));
        p.insert("bic".into(), json!(r.fit.bic()));
        p.insert("observed".into(), json!(r.fit.observed));
        p.insert("at_bound".into(), json!(r.fit.at_bound));
        p.insert("likelihood_evaluations".into(), json!(r.fit.evaluations));
        p.insert(
            "moment_estimate".into(),
            json!({
                kind.rate_name(): r.moments.rate,
                kind.intensity_name(): r.moments.intensity,
                "h": r.moments.mean,
                "noise_std_n_m": r.moments.noise,
            }),
        );
        p.insert(
            "bootstrap".into(),
            json!(r.bootstrap.as_ref().map(
                |b| json!({"replications": b.replications, "failed": b.failed, "seed": b.seed})
            )),
        );
        p.insert(
            "diagnostics".into(),
            json!({
                "innovation_mean": d.mean,
                "innovation_variance": d.variance,
                "autocorrelation_lags_1_to_20": d.autocorrelation,
                "ljung_box": d.ljung_box,
            }),
        );
        processes.insert(kind.name().into(), Value::Object(p));
    }
    json!({
        "status": "complete",
        "data_file": case.data.file,
        "window_s": case.data.window,
        "signals": "unfiltered (Y is nonlinear in the bit speed); the likelihood sees every stride-th sample",
        "law": {
            "name": obs.law.name(),
            "random_coefficient": obs.law.random_coefficient(),
            "parameters": obs
                .law
                .parameters()
                .into_iter()
                .map(|(k, v)| (k.to_string(), json!(v)))
                .collect::<serde_json::Map<String, Value>>(),
            "calibrated_first": calibrated,
        },
        "samples": obs.time.len(),
        "observed": obs.observed_count(),
        "min_bit_speed_rad_s": obs.settings.min_bit_speed,
        "stride": obs.settings.stride,
        "fit_interval_s": obs.fit_interval(),
        "factor": {"mean": m, "std": sd},
        "likelihood": "exact Gaussian state-space likelihood (Kalman filter): the process's exact transition over each sampling interval (bit speed held at its sample for CP), white torque noise estimated, stuck samples missing",
        "intervals": intervals_label(results),
        "processes": processes,
        "model_choice": choice,
        "wall_time_s": wall,
    })
}

fn print_table(
    case: &RigCase,
    obs: &Observation,
    results: &[Identified],
    choice: Option<&ModelChoice>,
) {
    println!(
        "{} law (Y multiplies {}), window {}–{} s: {} samples, {} observed (bit speed ≥ {} \
         rad/s, every {} → fit interval {:.4} s)",
        obs.law.name(),
        obs.law.random_coefficient(),
        case.data.window.0,
        case.data.window.1,
        obs.time.len(),
        obs.observed_count(),
        obs.settings.min_bit_speed,
        obs.settings.stride,
        obs.fit_interval()
    );
    println!("intervals: {}", intervals_label(results));
    println!(
        "{:<8} {:<20} {:>12} {:>11} {:>27} {:>12} {:>12}",
        "process", "parameter", "estimate", "std error", "95 % interval", "MLE", "moments"
    );
    for r in results {
        let kind = r.fit.process;
        let moments = [
            r.moments.rate,
            r.moments.intensity,
            r.moments.mean,
            r.moments.noise,
        ];
        for (i, name) in names(kind).iter().enumerate() {
            let e = r.estimates()[i];
            let (lo, hi) = r.interval(i);
            let unit = units(kind)[i];
            let shown = if unit.is_empty() {
                name.clone()
            } else {
                format!("{name} ({unit})")
            };
            let mle = if i == 0 {
                format!("{:.5e}", r.fit.rate_mle)
            } else {
                String::new()
            };
            println!(
                "{:<8} {:<20} {:>12.5e} {:>11.3e} [{:>11.4e}, {:>11.4e}] {:>12} {:>12.4e}",
                if i == 0 { kind.name() } else { "" },
                shown,
                e.estimate,
                e.std_error,
                lo,
                hi,
                mle,
                moments[i]
            );
        }
    }
    println!(
        "{:<8} {:>12} {:>12} {:>12} {:>10} {:>10} {:>9} {:>14}",
        "process", "ln L", "AIC", "BIC", "innov mean", "innov var", "ρ₁", "Ljung–Box p"
    );
    for r in results {
        let d = &r.diagnostics;
        println!(
            "{:<8} {:>12.2} {:>12.2} {:>12.2} {:>10.3} {:>10.3} {:>9.3} {:>14.3e}",
            r.fit.process.name(),
            r.fit.log_likelihood,
            r.fit.aic(),
            r.fit.bic(),
            d.mean,
            d.variance,
            d.autocorrelation[0],
            d.ljung_box.p_value
        );
        let name = r.fit.process.name();
        if let Some(b) = r.fit.at_bound {
            println!(
                "         {name}: the search ended on the bound of its {b} coordinate (the window \
                 does not bound it): no standard error for it"
            );
        } else if r.estimates().iter().any(|e| e.std_error.is_nan()) {
            println!(
                "         {name}: the observed information is not positive definite at the \
                 maximum: the window does not determine all four parameters"
            );
        }
        if let Err(e) = r.fit.constraint() {
            println!(
                "         {}: the estimates violate the model's constraint: {e}",
                r.fit.process.name()
            );
        }
    }
    if let Some(c) = choice.filter(|c| c.criteria.len() > 1) {
        let other = c.criteria.iter().map(|k| k.delta_aic).fold(0.0, f64::max);
        println!(
            "model choice: {} preferred by AIC and {} by BIC (the other is {:.2} higher; Akaike weight of {} {:.3})",
            c.preferred_aic.name(),
            c.preferred_bic.name(),
            other,
            c.preferred_aic.name(),
            c.criteria
                .iter()
                .find(|k| k.process == c.preferred_aic)
                .map_or(f64::NAN, |k| k.akaike_weight)
        );
    }
}

fn write_outputs(
    dir: &Path,
    obs: &Observation,
    results: &[Identified],
    choice: Option<&ModelChoice>,
    report: &Value,
) -> Result<()> {
    let preferred = choice.map(|c| c.preferred_aic);
    let mean = results
        .iter()
        .find(|r| Some(r.fit.process) == preferred)
        .or(results.first())
        .map_or(f64::NAN, |r| r.fit.mean.estimate);
    let mut table = Table::new()
        .f64("t_s", obs.time.clone())?
        .f64("y", obs.factor.clone())?
        .f64(
            "h",
            obs.factor
                .iter()
                .map(|y| y.sqrt() - mean)
                .collect::<Vec<_>>(),
        )?
        .bool("observed", obs.observed.clone())?
        .f64("bit_speed_rad_s", obs.bit_speed.clone())?;
    for r in results {
        table = table.f64(
            format!("h_smoothed_{}", r.fit.process.name()),
            r.diagnostics.smoothed.clone(),
        )?;
    }
    table.write_parquet(&dir.join("h.parquet"))?;
    let rate_labels: Vec<String> = results
        .iter()
        .map(|r| {
            format!(
                "{} ({})",
                r.fit.process.rate_name(),
                r.fit.process.rate_unit()
            )
        })
        .collect();
    let figures = IdentifyFigures {
        time: &obs.time,
        factor: &obs.factor,
        observed: &obs.observed,
        bit_speed: &obs.bit_speed,
        min_bit_speed: obs.settings.min_bit_speed,
        fits: results
            .iter()
            .zip(&rate_labels)
            .map(|(r, rate_label)| FittedProcess {
                label: label(r.fit.process),
                rate_label,
                rate_name: r.fit.process.rate_name(),
                mean: r.fit.mean.estimate,
                smoothed: &r.diagnostics.smoothed,
                smoothed_std: &r.diagnostics.smoothed_std,
                frequency_hz: &r.diagnostics.frequency_hz,
                observed_psd: &r.diagnostics.observed_psd,
                fitted_psd: &r.diagnostics.fitted_psd,
                fitted_psd_band: (
                    &r.diagnostics.fitted_psd_q025,
                    &r.diagnostics.fitted_psd_q975,
                ),
                qq: &r.diagnostics.qq,
                profile_rates: &r.profile_rates,
                profile: &r.profile,
                rate_mle: r.fit.rate_mle,
                rate_estimate: r.fit.rate.estimate,
                rate_ci95: r.interval(0),
            })
            .collect(),
    };
    render_identify_figures(&figures, dir)?;
    write_json(&dir.join("identify.json"), report)?;
    let mut summary = report.clone();
    if let Value::Object(fields) = &mut summary {
        fields.insert("status".into(), Value::from("complete"));
    }
    write_json(&dir.join(SUMMARY), &summary)
}

/// The identified processes of an `identify.json`, for `rig --stochastic`: per process its
/// kind, rate, intensity and mean, and the law's coefficients Y was observed through.
pub struct IdentifiedFile {
    /// The law's name and coefficients.
    pub law: (String, Vec<(String, f64)>),
    /// (kind, rate, intensity, μ) per process.
    pub processes: Vec<(ProcessKind, f64, f64, f64)>,
}

/// Reads an `identify.json` (bad input if it is not one).
pub fn read_identified(path: &Path) -> Result<IdentifiedFile> {
    let shown = path.display();
    let text =
        std::fs::read_to_string(path).map_err(|e| BadInput(format!("cannot read {shown}: {e}")))?;
    let v: Value =
        serde_json::from_str(&text).map_err(|e| BadInput(format!("{shown}: not JSON ({e})")))?;
    let bad = |what: &str| {
        BadInput(format!(
            "{shown}: not an identify.json of `drillstring identify` ({what})"
        ))
    };
    if v["status"] != "complete" {
        return Err(bad("no \"status\": \"complete\"").into());
    }
    let law_name = v["law"]["name"]
        .as_str()
        .ok_or_else(|| bad("no law.name"))?
        .to_string();
    let parameters = v["law"]["parameters"]
        .as_object()
        .ok_or_else(|| bad("no law.parameters"))?
        .iter()
        .filter_map(|(k, x)| x.as_f64().map(|x| (k.clone(), x)))
        .collect();
    let mut processes = Vec::new();
    for kind in [ProcessKind::Ou, ProcessKind::Cp] {
        let p = &v["processes"][kind.name()];
        if p.is_null() {
            continue;
        }
        let get = |name: &str| {
            p[name]["estimate"]
                .as_f64()
                .ok_or_else(|| bad(&format!("no processes.{}.{name}.estimate", kind.name())))
        };
        processes.push((
            kind,
            get(kind.rate_name())?,
            get(kind.intensity_name())?,
            get("h")?,
        ));
    }
    if processes.is_empty() {
        return Err(bad("no identified process").into());
    }
    Ok(IdentifiedFile {
        law: (law_name, parameters),
        processes,
    })
}
