//! The parametric bootstrap: records simulated from the fitted model on the same samples,
//! refitted by the same estimator, give the estimator's distribution — its bias, its spread and
//! bootstrap-t intervals that follow the skew of a rate estimated from a few correlation times.
//!
//! Record b depends only on (seed, b), so the result does not depend on the number of threads.
//! Each record is simulated by [`super::synthetic::model_record`] from the fitted parameters,
//! with the rate at its bias-corrected estimate floored at one correlation time per window
//! (1/T, or 1/∫w²dt for the coupled process: a corrected rate at or below zero says the window
//! shows no mean reversion, and the process must revert to be simulated). It is fitted from the
//! original maximum (no grid search), and
//!
//! ```text
//! t*_b = (θ*_b − θ₀)/se*_b,   CI = [θ̂ − q₀.₉₇₅(t*) se, θ̂ − q₀.₀₂₅(t*) se]
//! ```
//!
//! with θ₀ the value the records were simulated with, θ̂ and se the original estimate and
//! standard error, and q the R-7 quantiles (Efron & Tibshirani, *An Introduction to the
//! Bootstrap*, 1993, §12.5). Because t* compares each refitted value with the simulated one,
//! the interval carries the estimator's remaining bias and skew with it. The intensity and the
//! noise are studentized on their logarithm (se(ln θ) = se/θ), so that their intervals stay
//! positive; the bias-corrected rate, which may be ≤ 0, and μ as they are (the rate's bias of
//! about 4/T does not depend on the rate, its logarithm's does). Records whose fit ends on a
//! bound of the search or has no finite standard error are counted and left out. An interval's
//! end more than 10⁶ times the estimate away is reported as ±∞ (null in JSON): the record does
//! not bound the parameter.

use super::estimate::{Fit, PARAMETERS, fit_from};
use super::observation::Observation;
use super::synthetic::model_record;
use crate::stats::quantile;
use rayon::prelude::*;

/// The bootstrap distribution of one parameter.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Distribution {
    /// The value the records were simulated with.
    pub simulated_with: f64,
    /// Mean of the refitted estimates.
    pub mean: f64,
    /// Their standard deviation.
    pub std: f64,
    /// Mean minus the simulated value: the estimator's remaining bias.
    pub bias: f64,
    /// The bootstrap-t 95 % interval around the original estimate.
    pub ci95: (f64, f64),
}

/// What the bootstrap found.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Bootstrap {
    /// Records simulated.
    pub replications: usize,
    /// Records left out (no finite standard error).
    pub failed: usize,
    /// The seed.
    pub seed: u64,
    /// Rate (b₁ or ν₁), intensity, mean and noise, in that order.
    pub parameters: [Distribution; PARAMETERS],
}

/// Whether a parameter is studentized on its logarithm (module docs).
const LOGARITHMIC: [bool; PARAMETERS] = [false, true, false, true];

/// Per parameter of `fit`, in the order of [`Bootstrap::parameters`]: (estimate, std error).
fn values(fit: &Fit) -> [(f64, f64); PARAMETERS] {
    [fit.rate, fit.intensity, fit.mean, fit.noise].map(|e| (e.estimate, e.std_error))
}

/// How far from the estimate an interval's end may lie before it is reported as unbounded.
const UNBOUNDED: f64 = 1e6;

/// The interval with an end more than [`UNBOUNDED`] times |estimate| away replaced by ±∞: a
/// studentized quantile of a record that does not bound the parameter (a process that is white
/// at the fit interval, whose rate and intensity then trade off against the noise) can land
/// anywhere up to the overflow of the exponential, and no such number means anything.
fn unbounded_beyond((lo, hi): (f64, f64), estimate: f64) -> (f64, f64) {
    let reach = UNBOUNDED * estimate.abs();
    (
        if lo < estimate - reach {
            f64::NEG_INFINITY
        } else {
            lo
        },
        if hi > estimate + reach {
            f64::INFINITY
        } else {
            hi
        },
    )
}

/// Runs `replications` bootstrap records of `fit` on the samples of `obs` (module docs).
pub fn bootstrap(obs: &Observation, fit: &Fit, replications: usize, seed: u64) -> Bootstrap {
    let floor = 1.0 / super::estimate::rate_bias_time(obs, fit.process);
    let mut generating = fit.clone();
    generating.rate.estimate = fit.rate.estimate.max(floor);
    let refits: Vec<Option<[(f64, f64); PARAMETERS]>> = (0..replications as u64)
        .into_par_iter()
        .map(|b| {
            let record = obs.with_root_factor(model_record(obs, &generating, seed, b));
            let refit = fit_from(&record, fit.process, fit.coordinates);
            let v = values(&refit);
            let usable =
                refit.at_bound.is_none() && v.iter().all(|(e, s)| e.is_finite() && *s > 0.0);
            usable.then_some(v)
        })
        .collect();
    let kept: Vec<[(f64, f64); PARAMETERS]> = refits.iter().flatten().copied().collect();
    let original = values(fit);
    let truth = values(&generating);
    let parameters = std::array::from_fn(|i| {
        let estimates: Vec<f64> = kept.iter().map(|v| v[i].0).collect();
        let n = estimates.len() as f64;
        let mean = estimates.iter().sum::<f64>() / n;
        let std = (estimates.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        let simulated = truth[i].0;
        let (centre, se) = original[i];
        let ci95 = if LOGARITHMIC[i] {
            let t: Vec<f64> = kept
                .iter()
                .map(|v| (v[i].0 / simulated).ln() / (v[i].1 / v[i].0))
                .collect();
            let s = se / centre;
            (
                centre * (-quantile(&t, 0.975) * s).exp(),
                centre * (-quantile(&t, 0.025) * s).exp(),
            )
        } else {
            let t: Vec<f64> = kept.iter().map(|v| (v[i].0 - simulated) / v[i].1).collect();
            (
                centre - quantile(&t, 0.975) * se,
                centre - quantile(&t, 0.025) * se,
            )
        };
        Distribution {
            simulated_with: simulated,
            mean,
            std,
            bias: mean - simulated,
            ci95: unbounded_beyond(ci95, centre),
        }
    });
    Bootstrap {
        replications,
        failed: replications - kept.len(),
        seed,
        parameters,
    }
}
