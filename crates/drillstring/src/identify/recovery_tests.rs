//! Recovery of known processes from synthetic records (the acceptance of `drillstring
//! identify`): H by the OU process (b₁ = 1, b₂ = 0.05 and b₁ = 20, b₂ = 0.3) and by the coupled
//! process (ν₁ = 0.01, ν₂ = 0.005 and ν₁ = 0.2, ν₂ = 0.03: the same processes at 10 rad/s) driven
//! by the bit speed of a stick-slip simulation of the 1-DOF rig, at 1 kHz over 4 s and 40 s, the
//! torque of the 1-DOF law scaled by (h + H)² plus white noise of 1 % of the mean torque.
//! 200 records each: the estimates must be unbiased within 3 Monte Carlo standard errors, and
//! the 95 % intervals must cover the true values in 180–198 of 200 (the binomial band of
//! 90–99 %).
//!
//! Intervals: where the window holds many correlation times (κT ≥ 40) the information's Wald
//! intervals; where it holds four or five (b₁T = 4, ν₁∫w²dt = 5) those intervals cover only
//! 84–89 % (the estimate's distribution is skewed), and the bootstrap-t intervals of
//! [`super::bootstrap`] are checked instead, with 100 bootstrap records each (the command uses
//! 200; fewer only make the quantiles noisier). Records and bootstrap records are independent
//! streams of one seed, fitted in parallel.

use super::bootstrap::bootstrap;
use super::law::IdentificationLaw;
use super::model::ProcessKind;
use super::observation::{ObservationSettings, observe};
use super::synthetic::torque_record;
use super::{Fit, fit};
use crate::process::{CoupledProcess, OrnsteinUhlenbeck, Process};
use crate::rig::{RigCase, RigModel, RigModelKind, RigSignals, simulate};
use rayon::prelude::*;

const RECORDS: u64 = 200;
const SEED: u64 = 16;
const BOOTSTRAP: usize = 100;

/// How the intervals of a design are made.
#[derive(Clone, Copy)]
enum Intervals {
    Information,
    Bootstrap,
}

/// A constant bit speed of 8.6 rad/s (run 175's mean) and a WOB of 550 N, at 1 kHz.
pub(super) fn constant_speed(duration: f64) -> RigSignals {
    let n = (duration * 1e3).round() as usize + 1;
    RigSignals {
        time: (0..n).map(|k| k as f64 * 1e-3).collect(),
        bit_speed: vec![8.6; n],
        top_speed: vec![8.6; n],
        torque_on_bit: vec![0.0; n],
        weight_on_bit: vec![550.0; n],
    }
}

/// The bit speed of the 1-DOF rig in stick-slip (S_ss ≈ 117 %, 2.7 Hz) after 10 s of settling.
pub(super) fn stick_slip(duration: f64) -> RigSignals {
    let case = RigCase::from_toml("[rig]\nmodel = \"1dof\"").expect("rig case");
    let structure = case.resolve_top_speed(None).expect("top speed");
    let run = simulate(
        &RigModel::new(&case, structure),
        &case.simulation,
        (0.0, duration),
    )
    .expect("simulation");
    run.signals
}

/// The 1-DOF law of the default rig case, through which every synthetic record is observed.
pub(super) fn law() -> IdentificationLaw {
    IdentificationLaw::from_case(&RigCase::default(), RigModelKind::OneDof)
}

/// Record `index` of `process` on the bit speed of `base`, with white torque noise of 1 % of
/// the mean torque, observed at every sample above 1 rad/s.
pub(super) fn record(base: &RigSignals, process: &dyn Process, index: u64) -> super::Observation {
    record_every(base, process, index, 1)
}

/// [`record`] with the likelihood seeing every `stride`-th sample.
pub(super) fn record_every(
    base: &RigSignals,
    process: &dyn Process,
    index: u64,
    stride: usize,
) -> super::Observation {
    let law = law();
    let mean_torque = base
        .bit_speed
        .iter()
        .zip(&base.weight_on_bit)
        .map(|(&w, &f)| law.split(w, f).0)
        .sum::<f64>()
        / base.time.len() as f64;
    let (signals, _) = torque_record(base, &law, process, 0.01 * mean_torque, SEED, index);
    let settings = ObservationSettings {
        min_bit_speed: 1.0,
        stride,
    };
    observe(&signals, law, settings).expect("observable record")
}

/// Replicates a design and checks bias and coverage of the rate and the intensity.
fn check(
    base: &RigSignals,
    process: &(dyn Process + Sync),
    kind: ProcessKind,
    truth: (f64, f64),
    intervals: Intervals,
) {
    let results: Vec<(Fit, [(f64, f64); 2])> = (0..RECORDS)
        .into_par_iter()
        .map(|i| {
            let obs = record(base, process, i);
            let f = fit(&obs, kind);
            let ci = match intervals {
                Intervals::Information => [f.rate.ci95, f.intensity.ci95],
                Intervals::Bootstrap => {
                    let b = bootstrap(&obs, &f, BOOTSTRAP, SEED + 1 + i);
                    [b.parameters[0].ci95, b.parameters[1].ci95]
                }
            };
            (f, ci)
        })
        .collect();
    let n = RECORDS as f64;
    let label = format!(
        "{} {truth:?}, T = {} s",
        kind.name(),
        base.time[base.time.len() - 1]
    );
    for (j, (name, value)) in [("rate", truth.0), ("intensity", truth.1)]
        .into_iter()
        .enumerate()
    {
        let estimates: Vec<f64> = results
            .iter()
            .map(|(f, _)| [f.rate.estimate, f.intensity.estimate][j])
            .collect();
        let mean = estimates.iter().sum::<f64>() / n;
        let sd = (estimates.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        let mc = sd / n.sqrt();
        let covered = results
            .iter()
            .filter(|(_, ci)| ci[j].0 <= value && value <= ci[j].1)
            .count();
        println!(
            "{label}: {name} mean {mean:.5} (truth {value}, bias {:+.2} Monte Carlo errors), \
             95 % interval covers {covered}/{RECORDS}",
            (mean - value) / mc
        );
        assert!(
            (mean - value).abs() <= 3.0 * mc,
            "{label}: {name} mean {mean} vs {value} (Monte Carlo error {mc})"
        );
        assert!(
            (180..=198).contains(&covered),
            "{label}: {name} covered {covered}/{RECORDS}"
        );
    }
}

#[test]
fn ou_slow_over_4_s_with_bootstrap_intervals() {
    let ou = OrnsteinUhlenbeck::new(1.0, 0.05).expect("valid");
    check(
        &constant_speed(4.0),
        &ou,
        ProcessKind::Ou,
        (1.0, 0.05),
        Intervals::Bootstrap,
    );
}

#[test]
fn ou_slow_over_40_s() {
    let ou = OrnsteinUhlenbeck::new(1.0, 0.05).expect("valid");
    check(
        &constant_speed(40.0),
        &ou,
        ProcessKind::Ou,
        (1.0, 0.05),
        Intervals::Information,
    );
}

#[test]
fn ou_fast_over_4_s() {
    let ou = OrnsteinUhlenbeck::new(20.0, 0.3).expect("valid");
    check(
        &constant_speed(4.0),
        &ou,
        ProcessKind::Ou,
        (20.0, 0.3),
        Intervals::Information,
    );
}

#[test]
fn ou_fast_over_40_s() {
    let ou = OrnsteinUhlenbeck::new(20.0, 0.3).expect("valid");
    check(
        &constant_speed(40.0),
        &ou,
        ProcessKind::Ou,
        (20.0, 0.3),
        Intervals::Information,
    );
}

#[test]
fn cp_slow_over_4_s_with_bootstrap_intervals() {
    let cp = CoupledProcess::new(0.01, 0.005).expect("valid");
    check(
        &stick_slip(4.0),
        &cp,
        ProcessKind::Cp,
        (0.01, 0.005),
        Intervals::Bootstrap,
    );
}

#[test]
fn cp_slow_over_40_s() {
    let cp = CoupledProcess::new(0.01, 0.005).expect("valid");
    check(
        &stick_slip(40.0),
        &cp,
        ProcessKind::Cp,
        (0.01, 0.005),
        Intervals::Information,
    );
}

#[test]
fn cp_fast_over_4_s() {
    let cp = CoupledProcess::new(0.2, 0.03).expect("valid");
    check(
        &stick_slip(4.0),
        &cp,
        ProcessKind::Cp,
        (0.2, 0.03),
        Intervals::Information,
    );
}

#[test]
fn cp_fast_over_40_s() {
    let cp = CoupledProcess::new(0.2, 0.03).expect("valid");
    check(
        &stick_slip(40.0),
        &cp,
        ProcessKind::Cp,
        (0.2, 0.03),
        Intervals::Information,
    );
}
