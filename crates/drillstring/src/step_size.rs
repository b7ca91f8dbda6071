//! Choosing the SDE step Δ to an accuracy instead of by hand: the largest Δ whose error in the
//! mean stick-slip severity S_ss (Eq 3.44), estimated by step halving on a pilot subset of the
//! samples, is below a tolerance.
//!
//! Every candidate Δ is a power-of-two multiple k·Δ₀ of the case's step Δ₀, and a step of k·Δ₀
//! takes as its Wiener increment the sum of the k increments of Δ₀ it spans
//! ([`run_samples_coarsened`]). So sample i follows one Brownian path, a pure function of
//! (seed, i), at every Δ: the difference between two Δ on the same samples is discretization
//! error, not sampling noise.
//!
//! The estimate for Δ = k·Δ₀ compares the pilot's S_ss at k·Δ₀ and k·Δ₀/2 sample by sample. For a
//! scheme of weak order p the error of the coarser run is 2ᵖ/(2ᵖ − 1) times their difference
//! (Richardson); with the default scheme's weak order 1 that is twice the difference. Two standard
//! errors of the mean difference are added before doubling, so a pilot too small to resolve the
//! difference makes the estimate larger, never smaller. This module runs samples and compares
//! numbers; it does not know about files or flags.

use crate::ensemble::{MonteCarlo, SampleResult, run_samples_coarsened};
use crate::stats::Moments;

/// The largest coarsening tried: Δ up to 16 Δ₀ (8·10⁻³ s for the dissertation's Δ₀).
pub const MAX_COARSENING: u32 = 16;

/// Pilot samples used when the caller does not say: two lock-step batches.
pub const DEFAULT_PILOT_SAMPLES: u64 = 32;

/// Why no step could be chosen.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum StepChoiceError {
    /// The tolerance is not a positive finite number.
    #[error("tolerance {0} must be a positive finite number of S_ss percentage points")]
    Tolerance(f64),
    /// The pilot needs at least two samples (a standard error needs two).
    #[error("pilot of {0} samples: at least 2 are needed")]
    PilotSamples(u64),
}

/// One candidate step and its estimated error.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StepTrial {
    /// Δ, s.
    pub dt_s: f64,
    /// Mean S_ss of the pilot's completed samples at this Δ, %.
    pub mean_severity_pct: f64,
    /// Estimated error of the mean S_ss at this Δ, percentage points (see the module docs).
    pub error_estimate_pct: f64,
}

/// The step chosen for a tolerance, with the evidence.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StepChoice {
    /// The tolerance on the mean S_ss, percentage points.
    pub tolerance_pct: f64,
    /// Pilot samples (indices 0 … pilot_samples − 1).
    pub pilot_samples: u64,
    /// The case's Δ₀, s: the resolution of every sample's Brownian path.
    pub base_dt_s: f64,
    /// The chosen Δ = coarsening · Δ₀, s.
    pub dt_s: f64,
    /// Δ / Δ₀.
    pub coarsening: u32,
    /// Whether the chosen Δ meets the tolerance; when no coarser Δ does, Δ₀ itself is kept and
    /// this is its own estimate's verdict.
    pub within_tolerance: bool,
    /// The estimated error at the chosen Δ, percentage points.
    pub error_estimate_pct: f64,
    /// Every Δ tried, coarsest first.
    pub trials: Vec<StepTrial>,
    /// The pilot samples run at the chosen Δ (the same results a full run gives them).
    #[serde(skip)]
    pub pilot: Vec<SampleResult>,
}

/// The largest Δ = k·Δ₀ (k a power of two up to [`MAX_COARSENING`], a whole number of steps per
/// output interval and per run) whose estimated error of the mean S_ss is at most
/// `tolerance_pct` percentage points, from the first `pilot_samples` samples of `mc`.
pub fn choose_step(
    mc: &MonteCarlo,
    tolerance_pct: f64,
    pilot_samples: u64,
) -> Result<StepChoice, StepChoiceError> {
    if !(tolerance_pct.is_finite() && tolerance_pct > 0.0) {
        return Err(StepChoiceError::Tolerance(tolerance_pct));
    }
    if pilot_samples < 2 {
        return Err(StepChoiceError::PilotSamples(pilot_samples));
    }
    let st = &mc.case.stochastic;
    let pilot = 0..pilot_samples.min(st.samples as u64).max(2);
    let order = mc.scheme.info().weak_order;
    let richardson = 2f64.powf(order) / (2f64.powf(order) - 1.0);
    let mut runs: Vec<(u32, Vec<SampleResult>)> = Vec::new();
    let mut run = |k: u32| -> Vec<SampleResult> {
        if let Some((_, results)) = runs.iter().find(|(c, _)| *c == k) {
            return results.clone();
        }
        let results = run_samples_coarsened(mc, pilot.clone(), k, &|| {});
        runs.push((k, results.clone()));
        results
    };
    let mut trials = Vec::new();
    for k in candidates(st.dt, st.output_interval, st.duration) {
        let (coarse, fine) = (run(k), run(k / 2));
        let error = richardson * halving_difference(&coarse, &fine);
        trials.push(StepTrial {
            dt_s: st.dt * f64::from(k),
            mean_severity_pct: completed_mean(&coarse),
            error_estimate_pct: error,
        });
        if error <= tolerance_pct {
            return Ok(StepChoice {
                tolerance_pct,
                pilot_samples: pilot.end,
                base_dt_s: st.dt,
                dt_s: st.dt * f64::from(k),
                coarsening: k,
                within_tolerance: true,
                error_estimate_pct: error,
                trials,
                pilot: coarse,
            });
        }
    }
    // No coarser Δ meets the tolerance: keep Δ₀, whose error the finest halving estimates as
    // 1/(2ᵖ − 1) times the difference to 2Δ₀.
    let base = run(1);
    let error = match runs.iter().find(|(c, _)| *c == 2) {
        Some((_, twice)) => halving_difference(twice, &base) / (2f64.powf(order) - 1.0),
        None => f64::NAN,
    };
    trials.push(StepTrial {
        dt_s: st.dt,
        mean_severity_pct: completed_mean(&base),
        error_estimate_pct: error,
    });
    Ok(StepChoice {
        tolerance_pct,
        pilot_samples: pilot.end,
        base_dt_s: st.dt,
        dt_s: st.dt,
        coarsening: 1,
        within_tolerance: error <= tolerance_pct,
        error_estimate_pct: error,
        trials,
        pilot: base,
    })
}

/// Coarsenings 2, 4, … up to [`MAX_COARSENING`] for which k·Δ₀ divides the output interval and
/// the run's duration, largest first.
fn candidates(dt: f64, output_interval: f64, duration: f64) -> Vec<u32> {
    let whole = |span: f64, step: f64| {
        let n = span / step;
        n >= 1.0 && (n - n.round()).abs() < 1e-9 * n
    };
    let mut ks: Vec<u32> = std::iter::successors(Some(2u32), |k| Some(k * 2))
        .take_while(|&k| k <= MAX_COARSENING)
        .filter(|&k| {
            let step = dt * f64::from(k);
            whole(output_interval, step) && whole(duration, step)
        })
        .collect();
    ks.reverse();
    ks
}

/// |mean of (S_ss(coarse) − S_ss(fine))| plus two standard errors of that mean, over the samples
/// completed in both runs; +∞ when fewer than two are.
fn halving_difference(coarse: &[SampleResult], fine: &[SampleResult]) -> f64 {
    let differences: Vec<f64> = coarse
        .iter()
        .zip(fine)
        .filter(|(a, b)| a.completed() && b.completed())
        .map(|(a, b)| a.stick_slip_severity_pct - b.stick_slip_severity_pct)
        .collect();
    if differences.len() < 2 {
        return f64::INFINITY;
    }
    let m = Moments::from_slice(&differences);
    m.mean().abs() + 2.0 * m.std() / (differences.len() as f64).sqrt()
}

/// Mean S_ss of the completed samples, % (NaN if none completed).
fn completed_mean(results: &[SampleResult]) -> f64 {
    let values: Vec<f64> = results
        .iter()
        .filter(|r| r.completed())
        .map(|r| r.stick_slip_severity_pct)
        .collect();
    values.iter().sum::<f64>() / values.len() as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Case;
    use crate::ensemble::{run_samples, run_samples_coarsened};

    #[test]
    fn candidates_divide_the_output_interval_and_the_run() {
        // Δ₀ = 5·10⁻⁴ s, outputs every 0.02 s (40 Δ₀): 16 Δ₀ does not divide 40 Δ₀.
        assert_eq!(candidates(5e-4, 0.02, 250.0), vec![8, 4, 2]);
        assert_eq!(candidates(5e-4, 0.032, 256.0), vec![16, 8, 4, 2]);
        assert!(candidates(5e-4, 5e-4, 250.0).is_empty());
    }

    #[test]
    fn bad_tolerance_or_pilot_is_rejected_with_its_value() {
        let case = Case::from_toml("[stochastic]\nduration = 1\nwarmup = 5").unwrap();
        let mc = MonteCarlo::new(&case, &case.stochastic.process).unwrap();
        for bad in [0.0, -0.1, f64::NAN, f64::INFINITY] {
            let e = choose_step(&mc, bad, 32).unwrap_err();
            assert!(matches!(e, StepChoiceError::Tolerance(v) if v.to_bits() == bad.to_bits()));
        }
        assert_eq!(
            choose_step(&mc, 0.05, 1).unwrap_err(),
            StepChoiceError::PilotSamples(1)
        );
    }

    /// The step search on the default case at 100 kN (250 s windows): with a tolerance of half a
    /// point a coarser Δ than Δ₀ is chosen, and over samples beyond the pilot its mean S_ss is
    /// within the tolerance of the Δ₀ run on the same Brownian paths, and within the estimate.
    #[test]
    fn the_chosen_step_meets_the_tolerance_on_the_same_brownian_paths() {
        let case = Case::from_toml("").unwrap();
        let mc = MonteCarlo::new(&case, &case.stochastic.process).unwrap();
        let tolerance = 0.5;
        let choice = choose_step(&mc, tolerance, DEFAULT_PILOT_SAMPLES).unwrap();
        let trials = &choice.trials;
        assert!(choice.within_tolerance, "{trials:?}");
        assert!(choice.coarsening > 1, "{trials:?}");
        assert_eq!(
            choice.dt_s,
            case.stochastic.dt * f64::from(choice.coarsening)
        );
        // The pilot's results are those of a full run at the chosen Δ.
        let fresh = run_samples_coarsened(&mc, 0..4, choice.coarsening, &|| {});
        assert!(
            choice.pilot[..4] == fresh[..],
            "pilot differs from a fresh run"
        );
        let check = 32..96;
        let coarse = run_samples_coarsened(&mc, check.clone(), choice.coarsening, &|| {});
        let fine = run_samples(&mc, check, &|| {});
        let difference = completed_mean(&coarse) - completed_mean(&fine);
        assert!(
            difference.abs() <= tolerance,
            "mean S_ss at Δ = {} s differs by {difference} points: {trials:?}",
            choice.dt_s
        );
        assert!(
            difference.abs() <= choice.error_estimate_pct,
            "{difference} {trials:?}"
        );
    }
}
