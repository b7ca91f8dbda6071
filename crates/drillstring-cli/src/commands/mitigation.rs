//! `drillstring mitigation`: the question a drilling engineer asks after "do I have
//! stick-slip?" — which top-drive controller removes it, and how reliably when the rock varies.
//! For each top-drive kind (SPEC §9) at each WOB: the deterministic S_ss with the top-speed
//! fluctuation and the motor-torque range, the OU and CP ensembles' mean S_ss and P(S_ss > 50 %),
//! and the linear onset of stick-slip WOB_crit(Ω) — all from the case, the kind switched by
//! `top_drive.kind`, each kind with its `[top_drive]` parameters or their defaults.

use crate::commands::mc;
use crate::commands::simulate;
use crate::figures::mitigation::{
    self as figures, ControllerHopf, ControllerTrace, MitigationFigures, SeverityPoint,
};
use crate::input::{BadInput, CaseArgs, positive_grid_flag, set_key};
use crate::output::{OutputDir, SUMMARY, print_json, write_json};
use crate::progress;
use crate::table::Table;
use anyhow::{Context, Result};
use clap::Args;
use drillstring::config::{Case, ModelKind};
use drillstring::ensemble::{SampleResult, ScalarStatistics};
use drillstring::simulate::Model;
use drillstring::stability::scan_weight_on_bit;
use drillstring::study::{SEVERE_STICK_SLIP_PCT, severe_fraction};
use drillstring::top_drive::{self, TopBoundary};
use rayon::prelude::*;
use std::f64::consts::PI;
use std::path::PathBuf;

/// `drillstring mitigation`.
#[derive(Debug, Args, Clone)]
pub struct MitigationArgs {
    #[command(flatten)]
    pub case: CaseArgs,
    /// WOB values in kN (a list or start:end:count).
    #[arg(long, value_name = "GRID", default_value = "68,100")]
    pub wob: String,
    /// Top-drive kinds compared, comma-separated.
    #[arg(long, value_name = "KINDS", default_value = ALL_KINDS)]
    pub kinds: String,
    /// Samples per ensemble (OU and CP at every kind and WOB).
    #[arg(long, value_name = "N", default_value_t = 200, value_parser = clap::value_parser!(u64).range(2..))]
    pub samples: u64,
    /// Length of the stochastic runs (plain number: s); default the case's.
    #[arg(long, value_name = "TIME")]
    pub duration: Option<String>,
    /// Top speeds of the Hopf curves in RPM (a list or start:end:count).
    #[arg(long, value_name = "GRID", default_value = "40:160:13")]
    pub rpm: String,
    /// No progress bars.
    #[arg(long)]
    pub quiet: bool,
    /// Print the summary as JSON on stdout.
    #[arg(long)]
    pub json: bool,
    /// Write summary.json, mitigation.parquet, hopf.parquet and figures here.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Write into DIR even if another command wrote it (its files are removed first).
    #[arg(long)]
    pub force: bool,
}

/// Examples shown by `--help`.
pub const EXAMPLES: &str = "Examples:
  drillstring mitigation --out mitigation
  drillstring mitigation --kinds constant-speed,soft-torque --wob 60:120:7 --samples 100
  drillstring mitigation my_case.toml --json";

/// Every top-drive kind, as `--kinds` takes them.
pub const ALL_KINDS: &str = "constant-speed,pi,soft-torque,z-torque";

/// Seconds of bit speed drawn per run in the side-by-side figure.
const TRACE_SECONDS: f64 = 40.0;
/// S_ss above which a sample counts as severe stick-slip.
pub const SEVERE_PCT: f64 = SEVERE_STICK_SLIP_PCT;

/// One kind at one WOB.
#[derive(Debug, Clone, serde::Serialize)]
pub struct MitigationRow {
    /// `top_drive.kind`.
    pub kind: String,
    /// WOB, kN.
    pub wob_kn: f64,
    /// Deterministic S_ss, %.
    pub deterministic_pct: f64,
    /// Top-speed fluctuation (max − min)/(2Ω), %.
    pub top_speed_fluctuation_pct: f64,
    /// Smallest and largest motor torque, N m.
    pub motor_torque_n_m: (f64, f64),
    /// Per process ("ou", "cp"): the ensemble's mean S_ss, P(S_ss > 50 %) and lost samples.
    pub ensembles: Vec<EnsembleCell>,
}

/// One ensemble of a row.
#[derive(Debug, Clone, serde::Serialize)]
pub struct EnsembleCell {
    /// "ou" or "cp".
    pub process: String,
    /// Mean S_ss over completed samples, %.
    pub mean_pct: f64,
    /// Share of completed samples with S_ss > 50 %.
    pub p_severe: f64,
    /// Mean top-speed fluctuation (max − min)/(2Ω) over completed samples, %.
    pub top_speed_fluctuation_pct: f64,
    /// Largest motor torque of any completed sample, N m.
    pub max_motor_torque_n_m: f64,
    /// Samples that did not complete.
    pub failed: u64,
    /// Samples run.
    pub samples: u64,
    /// Where the samples come from: [`RUN_HERE`] or [`SHARED`].
    pub source: &'static str,
}

impl EnsembleCell {
    /// The cell of process `key` from its samples in index order (their scalars only): the
    /// statistics of `mc`'s summary (Eq 3.44's S_ss over the completed samples) and
    /// P(S_ss > 50 %). A prescribed top has no speed fluctuation.
    fn of(
        key: &str,
        samples: &[SampleResult],
        prescribed: bool,
        source: &'static str,
    ) -> EnsembleCell {
        let completed: Vec<&SampleResult> = samples.iter().filter(|s| s.completed()).collect();
        let over_completed = |f: fn(&SampleResult) -> f64| {
            ScalarStatistics::new(&completed.iter().map(|s| f(s)).collect::<Vec<f64>>())
        };
        EnsembleCell {
            process: key.to_string(),
            mean_pct: over_completed(|s| s.stick_slip_severity_pct).mean,
            p_severe: severe_fraction(samples),
            top_speed_fluctuation_pct: if prescribed {
                0.0
            } else {
                over_completed(|s| s.top_speed_fluctuation_pct).mean
            },
            max_motor_torque_n_m: over_completed(|s| s.max_top_torque).max,
            failed: (samples.len() - completed.len()) as u64,
            samples: samples.len() as u64,
            source,
        }
    }
}

/// An ensemble of the comparison that its caller has already run: the cell of one process of a
/// stochastic case.
pub struct KnownCell {
    /// The case, with the cell's number of samples.
    pub case: Case,
    /// The cell, its source [`SHARED`].
    pub cell: EnsembleCell,
}

impl KnownCell {
    /// The cell of process `key` of `case` from the case's first samples, `samples`, in index
    /// order (see [`mc::first_samples`]).
    pub fn of(case: &Case, key: &str, samples: &[SampleResult]) -> KnownCell {
        let mut case = case.clone();
        case.stochastic.samples = samples.len();
        let prescribed = case.top_drive.is_prescribed();
        KnownCell {
            cell: EnsembleCell::of(key, samples, prescribed, SHARED),
            case,
        }
    }
}

/// The cell of process `key` of stochastic case `case` that `known` holds: one of the same
/// samples (see [`mc::same_samples`]) and as many of them.
pub fn known_cell(known: &[KnownCell], case: &Case, key: &str) -> Option<EnsembleCell> {
    known
        .iter()
        .find(|k| {
            k.cell.process == key
                && k.case.stochastic.samples == case.stochastic.samples
                && mc::same_samples(&k.case, case)
        })
        .map(|k| k.cell.clone())
}

/// [`EnsembleCell::source`] of an ensemble this study ran.
pub const RUN_HERE: &str = "run here";
/// [`EnsembleCell::source`] of an ensemble whose samples are the first of the ensembles of
/// `drillstring run` at the same case (the same samples: nothing recomputed).
pub const SHARED: &str = "the run's ensembles at this WOB";

/// A kind's linear onset of stick-slip at one speed.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Onset {
    /// `top_drive.kind`.
    pub kind: String,
    /// Top speed, RPM.
    pub rpm: f64,
    /// WOB_crit, kN (None: none in range).
    pub onset_kn: Option<f64>,
    /// Frequency at the crossing, Hz.
    pub frequency_hz: Option<f64>,
    /// The crossing's mode family.
    pub family: Option<&'static str>,
}

/// A kind's resolved top drive.
#[derive(Debug, Clone, serde::Serialize)]
pub struct KindParameters {
    /// `top_drive.kind`.
    pub kind: String,
    /// What it is.
    pub summary: &'static str,
    /// J_td, kg m² (None for a prescribed top).
    pub inertia_kg_m2: Option<f64>,
    /// Speed-error gain on the top-drive speed, N m s/rad.
    pub kp: Option<f64>,
    /// Angle-error gain, N m/rad.
    pub ki: Option<f64>,
    /// The drill pipe's characteristic impedance Z, N m s/rad.
    pub impedance: f64,
}

/// `summary.json`.
#[derive(Debug, Clone, serde::Serialize)]
pub struct MitigationSummary {
    /// "complete" when every output was written.
    pub status: &'static str,
    /// The case's Ω, RPM.
    pub top_speed_rpm: f64,
    /// Samples per ensemble.
    pub samples: u64,
    /// S_ss threshold of P(S_ss > …), %.
    pub severe_pct: f64,
    /// Each kind's resolved parameters.
    pub kinds: Vec<KindParameters>,
    /// Every kind at every WOB.
    pub rows: Vec<MitigationRow>,
    /// The onset at the case's Ω per kind.
    pub onset_at_case_speed: Vec<Onset>,
    /// WOB_crit(Ω) per kind.
    pub hopf: Vec<Onset>,
}

/// The case table with `top_drive.kind = kind` (the case's other [top_drive] keys kept only
/// when the case names that kind).
pub fn case_of_kind(table: &toml::Table, kind: &str, wob_kn: f64) -> Result<Case> {
    let mut t = table.clone();
    let same = t
        .get("top_drive")
        .and_then(|d| d.get("kind"))
        .and_then(toml::Value::as_str)
        == Some(kind);
    if !same {
        let mut fresh = toml::Table::new();
        fresh.insert("kind".into(), toml::Value::String(kind.into()));
        t.insert("top_drive".into(), toml::Value::Table(fresh));
    }
    set_key(
        &mut t,
        "operation",
        "weight_on_bit",
        toml::Value::Float(wob_kn * 1e3),
    );
    Ok(Case::from_table(t)?)
}

/// The top-drive kinds of `--flag`'s comma-separated `text`.
pub fn parse_kinds(flag: &str, text: &str) -> Result<Vec<String>> {
    let kinds: Vec<String> = text.split(',').map(|k| k.trim().to_string()).collect();
    for k in &kinds {
        if top_drive::kind(k).is_none() {
            return Err(BadInput(format!(
                "--{flag}: \"{k}\" is not a top-drive kind (one of {})",
                top_drive::kind_names().join(", ")
            ))
            .into());
        }
    }
    Ok(kinds)
}

/// Runs the study and writes it into `out` (if any); returns the summary and the seconds spent
/// computing (the rest is output). An ensemble of a cell that `known` holds is taken from there
/// instead of run (see [`known_cell`]).
pub fn execute(
    args: &MitigationArgs,
    out: Option<&OutputDir>,
    known: &[KnownCell],
) -> Result<(MitigationSummary, f64)> {
    let start = std::time::Instant::now();
    let table = args.case.table()?;
    let kinds = parse_kinds("kinds", &args.kinds)?;
    let wobs = positive_grid_flag("wob", &args.wob)?;
    let rpms = positive_grid_flag("rpm", &args.rpm)?;
    let samples = i64::try_from(args.samples)
        .map_err(|_| BadInput(format!("--samples {}: too large", args.samples)))?;
    let mut stochastic = table.clone();
    set_key(
        &mut stochastic,
        "stochastic",
        "samples",
        toml::Value::Integer(samples),
    );
    if let Some(d) = &args.duration {
        let seconds =
            crate::input::quantity_flag("duration", d, drillstring::units::Dimension::Time, "s")?;
        set_key(
            &mut stochastic,
            "stochastic",
            "duration",
            toml::Value::Float(seconds),
        );
    }
    let base = Case::from_table(table.clone())?;
    let om = base.operation.top_speed;
    let speeds: Vec<f64> = rpms.iter().map(|r| r * PI / 30.0).collect();
    let mut parameters = Vec::new();
    let mut hopf = Vec::new();
    let mut at_speed = Vec::new();
    for kind in &kinds {
        let case = case_of_kind(&table, kind, wobs[0])?;
        let model = Model::new(&case)?;
        parameters.push(kind_parameters(kind, &model));
        // The Hopf curve's speeds and the case's, in one analysis (one linearization and one
        // full-model check per kind).
        let mut scanned = speeds.clone();
        scanned.push(om);
        let scans = scan_weight_on_bit(&model, ModelKind::Reduced, &scanned, None)
            .with_context(|| format!("linear stability with top_drive.kind = \"{kind}\""))?;
        for (rpm, scan) in rpms.iter().zip(&scans) {
            hopf.push(onset_of(kind, *rpm, &scan.scan));
        }
        if let Some(here) = scans.last() {
            at_speed.push(onset_of(kind, om * 30.0 / PI, &here.scan));
        }
    }
    // The cells (kind × W̄ob: a deterministic run and the two ensembles) are independent: run
    // together, they keep both cores busy through each one's serial deterministic run and its
    // ensembles' last, partly filled batches. Every sample is a function of its (seed, index),
    // so the order changes no number; the results keep the cells' order.
    let cells: Vec<(&str, f64)> = kinds
        .iter()
        .flat_map(|kind| wobs.iter().map(move |&wob| (kind.as_str(), wob)))
        .collect();
    let bar = progress::bar(cells.len() as u64, "top-drive cells", "cells", args.quiet);
    let done: Vec<(ControllerTrace, MitigationRow)> = cells
        .par_iter()
        .map(|&(kind, wob)| {
            let cell = run_cell(&table, &stochastic, kind, wob, known);
            bar.inc(1);
            cell
        })
        .collect::<Result<_>>()?;
    bar.finish_and_clear();
    let (traces, rows): (Vec<_>, Vec<_>) = done.into_iter().unzip();
    let summary = MitigationSummary {
        status: "complete",
        top_speed_rpm: om * 30.0 / PI,
        samples: args.samples,
        severe_pct: SEVERE_PCT,
        kinds: parameters,
        rows,
        onset_at_case_speed: at_speed,
        hopf,
    };
    let compute = start.elapsed().as_secs_f64();
    if let Some(dir) = out {
        let staging = dir.stage()?;
        rows_table(&summary)?.write_parquet(&staging.join("mitigation.parquet"))?;
        hopf_table(&summary.hopf)?.write_parquet(&staging.join("hopf.parquet"))?;
        let severity: Vec<SeverityPoint> = summary
            .rows
            .iter()
            .map(|r| SeverityPoint {
                kind: r.kind.clone(),
                wob_kn: r.wob_kn,
                deterministic: r.deterministic_pct,
                ou: r.ensembles.first().map_or(f64::NAN, |c| c.mean_pct),
                cp: r.ensembles.get(1).map_or(f64::NAN, |c| c.mean_pct),
            })
            .collect();
        let curves: Vec<ControllerHopf> = kinds
            .iter()
            .map(|k| {
                let of_kind = summary.hopf.iter().filter(|o| &o.kind == k);
                ControllerHopf {
                    kind: k.clone(),
                    rpm: of_kind.clone().map(|o| o.rpm).collect(),
                    onset_kn: of_kind.map(|o| o.onset_kn.unwrap_or(f64::NAN)).collect(),
                }
            })
            .collect();
        figures::render(
            &MitigationFigures {
                kinds: &kinds,
                severity: &severity,
                hopf: &curves,
                traces: &traces,
                top_speed: om,
            },
            staging.path(),
        )?;
        write_json(&staging.join(SUMMARY), &summary)?;
        staging.commit()?;
    }
    Ok((summary, compute))
}

/// One cell of the comparison: the deterministic run of top-drive `kind` at `wob` kN (its
/// summary and the trace drawn) and its OU and CP ensembles, taken from `known` when it holds
/// them. Its progress bars are off: the cells run concurrently under one bar.
fn run_cell(
    table: &toml::Table,
    stochastic: &toml::Table,
    kind: &str,
    wob: f64,
    known: &[KnownCell],
) -> Result<(ControllerTrace, MitigationRow)> {
    let case = case_of_kind(table, kind, wob)?;
    let (sim, report) = simulate::run_case(&case, true)?;
    let s = &report.report.summary;
    let end = sim.observations.last().map_or(0.0, |o| o.time);
    let shown: Vec<_> = sim
        .observations
        .iter()
        .filter(|o| o.time >= end - TRACE_SECONDS)
        .collect();
    let trace = ControllerTrace {
        kind: kind.to_string(),
        wob_kn: wob,
        time: shown.iter().map(|o| o.time).collect(),
        bit_speed: shown.iter().map(|o| o.bit_speed).collect(),
        top_speed: shown.iter().map(|o| o.top_speed).collect(),
    };
    let sc = case_of_kind(stochastic, kind, wob)?;
    let n = sc.stochastic.samples as u64;
    let prescribed = sc.top_drive.is_prescribed();
    let mut ensembles = Vec::new();
    for (key, settings) in mc::selected_processes(&sc, "both")? {
        ensembles.push(match known_cell(known, &sc, key) {
            Some(cell) => cell,
            None => {
                let part =
                    mc::run_part(&sc, key, &settings, 0..n, None, None, n, true, &mut |_| {
                        Ok(true)
                    })?;
                EnsembleCell::of(key, &part.samples, prescribed, RUN_HERE)
            }
        });
    }
    let row = MitigationRow {
        kind: kind.to_string(),
        wob_kn: wob,
        deterministic_pct: s.stick_slip_severity_pct,
        top_speed_fluctuation_pct: s.top_speed_fluctuation_pct,
        motor_torque_n_m: (s.min_top_torque_n_m, s.max_top_torque_n_m),
        ensembles,
    };
    Ok((trace, row))
}

fn onset_of(kind: &str, rpm: f64, scan: &drillstring::stability::Scan) -> Onset {
    let c = scan.onset();
    Onset {
        kind: kind.to_string(),
        rpm,
        onset_kn: c.map(|c| c.at / 1e3),
        frequency_hz: c.map(|c| c.eigenpair.frequency_hz),
        family: c.map(|c| c.eigenpair.mode.family.name()),
    }
}

fn kind_parameters(kind: &str, model: &Model) -> KindParameters {
    let summary = top_drive::kind(kind).map_or("", |k| k.summary());
    let impedance = model.string_properties.impedance;
    match &model.top {
        TopBoundary::Prescribed => KindParameters {
            kind: kind.into(),
            summary,
            inertia_kg_m2: None,
            kp: None,
            ki: None,
            impedance,
        },
        TopBoundary::Driven(d) => KindParameters {
            kind: kind.into(),
            summary,
            inertia_kg_m2: Some(d.inertia),
            kp: Some(d.controller.d[top_drive::input::SPEED_ERROR]),
            ki: Some(d.controller.d[top_drive::input::ANGLE_ERROR]),
            impedance,
        },
    }
}

fn rows_table(s: &MitigationSummary) -> Result<Table> {
    let col = |f: &dyn Fn(&MitigationRow) -> f64| s.rows.iter().map(f).collect::<Vec<f64>>();
    let cell = |p: usize, f: &dyn Fn(&EnsembleCell) -> f64| {
        s.rows
            .iter()
            .map(|r| r.ensembles.get(p).map_or(f64::NAN, f))
            .collect::<Vec<f64>>()
    };
    Table::new()
        .str(
            "kind",
            s.rows.iter().map(|r| r.kind.clone()).collect::<Vec<_>>(),
        )?
        .f64("wob_kn", col(&|r| r.wob_kn))?
        .f64("deterministic_s_ss_pct", col(&|r| r.deterministic_pct))?
        .f64(
            "top_speed_fluctuation_pct",
            col(&|r| r.top_speed_fluctuation_pct),
        )?
        .f64("min_motor_torque_n_m", col(&|r| r.motor_torque_n_m.0))?
        .f64("max_motor_torque_n_m", col(&|r| r.motor_torque_n_m.1))?
        .f64("ou_mean_s_ss_pct", cell(0, &|c| c.mean_pct))?
        .f64("ou_p_s_ss_above_50", cell(0, &|c| c.p_severe))?
        .f64(
            "ou_mean_top_speed_fluctuation_pct",
            cell(0, &|c| c.top_speed_fluctuation_pct),
        )?
        .f64(
            "ou_max_motor_torque_n_m",
            cell(0, &|c| c.max_motor_torque_n_m),
        )?
        .f64("cp_mean_s_ss_pct", cell(1, &|c| c.mean_pct))?
        .f64("cp_p_s_ss_above_50", cell(1, &|c| c.p_severe))?
        .f64(
            "cp_mean_top_speed_fluctuation_pct",
            cell(1, &|c| c.top_speed_fluctuation_pct),
        )?
        .f64(
            "cp_max_motor_torque_n_m",
            cell(1, &|c| c.max_motor_torque_n_m),
        )
}

fn hopf_table(onsets: &[Onset]) -> Result<Table> {
    Table::new()
        .str(
            "kind",
            onsets.iter().map(|o| o.kind.clone()).collect::<Vec<_>>(),
        )?
        .f64("rpm", onsets.iter().map(|o| o.rpm).collect::<Vec<_>>())?
        .f64(
            "onset_wob_kn",
            onsets
                .iter()
                .map(|o| o.onset_kn.unwrap_or(f64::NAN))
                .collect::<Vec<_>>(),
        )?
        .f64(
            "onset_frequency_hz",
            onsets
                .iter()
                .map(|o| o.frequency_hz.unwrap_or(f64::NAN))
                .collect::<Vec<_>>(),
        )
}

/// Runs the command.
pub fn run(args: &MitigationArgs) -> Result<()> {
    let out = args
        .out
        .as_deref()
        .map(|dir| OutputDir::prepare(dir, "mitigation", args.force))
        .transpose()?;
    let (summary, _) = execute(args, out.as_ref(), &[])?;
    if args.json {
        return print_json(&summary);
    }
    println!(
        "Top-drive controllers at Ω = {:.1} RPM ({} samples per ensemble)",
        summary.top_speed_rpm, summary.samples
    );
    println!(
        "{:>15} {:>8} {:>10} {:>10} {:>12} {:>12} {:>12}",
        "kind", "WOB kN", "S_ss det", "top fluct", "OU mean", "CP mean", "P(>50 %) OU/CP"
    );
    for r in &summary.rows {
        let e = |p: usize| r.ensembles.get(p);
        println!(
            "{:>15} {:>8.1} {:>9.1}% {:>9.1}% {:>11.1}% {:>11.1}% {:>7.2}/{:.2}",
            r.kind,
            r.wob_kn,
            r.deterministic_pct,
            r.top_speed_fluctuation_pct,
            e(0).map_or(f64::NAN, |c| c.mean_pct),
            e(1).map_or(f64::NAN, |c| c.mean_pct),
            e(0).map_or(f64::NAN, |c| c.p_severe),
            e(1).map_or(f64::NAN, |c| c.p_severe),
        );
    }
    println!("onset of stick-slip at the case's Ω (linear stability, reduced model):");
    for o in &summary.onset_at_case_speed {
        println!(
            "{:>15}: {}",
            o.kind,
            o.onset_kn.map_or("none in range".into(), |w| format!(
                "{w:.2} kN ({:.3} Hz, {})",
                o.frequency_hz.unwrap_or(f64::NAN),
                o.family.unwrap_or("—")
            ))
        );
    }
    if let Some(dir) = &args.out {
        println!("results written to {}", dir.display());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A cell's statistics from its samples' scalars are the numbers of `mc`'s summary of the
    /// same samples, to the bit: for a prescribed top and for a PI drive, whose top speed
    /// fluctuates.
    #[test]
    fn a_cell_from_its_samples_is_the_ensembles_summary() {
        for kind in ["constant-speed", "pi"] {
            let case = Case::from_toml(&format!(
                "[top_drive]\nkind = \"{kind}\"\n[stochastic]\nsamples = 3\nduration = 8\n\
                 warmup = 20\npresimulation = 1\n"
            ))
            .expect("case");
            for (key, settings) in mc::selected_processes(&case, "both").expect("processes") {
                let e = mc::run_ensemble(&case, key, &settings, true).expect("ensemble");
                let prescribed = case.top_drive.is_prescribed();
                let cell = EnsembleCell::of(key, &e.samples, prescribed, RUN_HERE);
                let s = &e.summary;
                let fluctuation = s.top_speed_fluctuation_pct.as_ref().map_or(0.0, |f| f.mean);
                assert_eq!(prescribed, kind == "constant-speed");
                assert!(prescribed || fluctuation > 0.0, "{kind}: {fluctuation}");
                assert_eq!(cell.process, key);
                assert_eq!(
                    cell.mean_pct.to_bits(),
                    s.stick_slip_severity_pct.mean.to_bits(),
                    "{kind} {key}"
                );
                assert_eq!(cell.p_severe, severe_fraction(&e.samples));
                assert_eq!(
                    cell.top_speed_fluctuation_pct.to_bits(),
                    fluctuation.to_bits(),
                    "{kind} {key}"
                );
                assert_eq!(
                    cell.max_motor_torque_n_m.to_bits(),
                    s.top_torque_range_n_m.1.to_bits(),
                    "{kind} {key}"
                );
                assert_eq!((cell.failed, cell.samples), (s.failed, s.samples));
            }
        }
    }

    /// A cell known from the first samples of a larger ensemble is the cell a run of those
    /// samples gives, its source aside; it answers only for its process, its sample count and
    /// a case of the same samples.
    #[test]
    fn a_known_cell_is_the_cell_of_the_same_samples() {
        let large = Case::from_toml(
            "[stochastic]\nsamples = 4\nduration = 8\nwarmup = 20\npresimulation = 1\n",
        )
        .expect("case");
        let settings = large.stochastic.cp;
        let whole = mc::run_ensemble(&large, "cp", &settings, true).expect("ensemble");
        let first = mc::first_samples(&whole, 2).expect("the first two");
        let known = [KnownCell::of(&large, "cp", first)];
        let mut small = large.clone();
        small.stochastic.samples = 2;
        let cell = known_cell(&known, &small, "cp").expect("known");
        assert_eq!(cell.source, SHARED);
        let run = mc::run_part(
            &small,
            "cp",
            &settings,
            0..2,
            None,
            None,
            2,
            true,
            &mut |_| Ok(true),
        )
        .expect("part");
        let here = EnsembleCell::of("cp", &run.samples, true, RUN_HERE);
        assert_eq!(
            serde_json::to_value(EnsembleCell {
                source: RUN_HERE,
                ..cell
            })
            .expect("json"),
            serde_json::to_value(here).expect("json")
        );
        assert!(known_cell(&known, &small, "ou").is_none());
        assert!(known_cell(&known, &large, "cp").is_none());
        let mut other_wob = small.clone();
        other_wob.operation.weight_on_bit *= 0.9;
        assert!(known_cell(&known, &other_wob, "cp").is_none());
    }

    #[test]
    fn the_default_kinds_are_every_registered_kind() {
        assert_eq!(ALL_KINDS, top_drive::kind_names().join(","));
    }

    #[test]
    fn an_unknown_kind_is_refused_with_the_valid_ones() {
        let err = parse_kinds("kinds", "pi,pid").unwrap_err();
        assert!(crate::input::is_bad_input(&err));
        let text = err.to_string();
        assert!(
            text.contains("\"pid\"") && text.contains("soft-torque"),
            "{text}"
        );
    }
}
