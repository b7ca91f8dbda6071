//! Whether a fitted process describes the record: its standardized innovations (white N(0, 1)
//! if the model is right), their autocorrelation and Ljung–Box test, QQ data, and the observed
//! spectrum of √Y against the fitted one.
//!
//! Everything is evaluated at the maximum of the likelihood (the rate before its bias
//! correction), the model whose innovations the filter computes.

use super::distributions::{chi_square_survival, normal_quantile};
use super::estimate::{Fit, Likelihood};
use super::observation::Observation;
use super::synthetic::model_record;
use crate::stats::{quantile, quantile_sorted, welch_psd};
use rayon::prelude::*;

/// Lags of the innovations' autocorrelation and of the Ljung–Box statistic.
pub const LAGS: usize = 20;
/// Parameters of the innovations' ARMA(1,1) structure (the rate and the noise ratio), which the
/// Ljung–Box degrees of freedom discount.
const ARMA_PARAMETERS: usize = 2;
/// Points of the QQ data.
const QQ_POINTS: usize = 401;

/// The Ljung–Box portmanteau test of the innovations.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct LjungBox {
    /// Lags summed.
    pub lags: usize,
    /// Q = n(n + 2) Σ ρ̂ₖ²/(n − k).
    pub statistic: f64,
    /// Degrees of freedom: lags − 2.
    pub dof: usize,
    /// P(χ²_dof > Q): small values reject white innovations.
    pub p_value: f64,
}

/// The diagnostics of one fit.
#[derive(Debug, Clone, PartialEq)]
pub struct Diagnostics {
    /// Times of the observed samples, s.
    pub time: Vec<f64>,
    /// The standardized innovations (v − μ̂u)/√(σ̂²F̃) at those samples.
    pub innovations: Vec<f64>,
    /// Their mean (0 if the model is right).
    pub mean: f64,
    /// Their variance (1 if the model is right).
    pub variance: f64,
    /// Their autocorrelation at lags 1 … [`LAGS`].
    pub autocorrelation: Vec<f64>,
    /// The Ljung–Box test over those lags.
    pub ljung_box: LjungBox,
    /// QQ data: (standard normal quantile, innovation quantile) at probabilities (i − ½)/m.
    pub qq: Vec<(f64, f64)>,
    /// Frequencies of the spectra, Hz.
    pub frequency_hz: Vec<f64>,
    /// Welch PSD of √Y − μ̂ on the fit grid (gaps interpolated linearly), 1/Hz.
    pub observed_psd: Vec<f64>,
    /// The fitted model's PSD: the mean of the same estimate over records of the model at its
    /// maximum on the same samples (gaps filled alike).
    pub fitted_psd: Vec<f64>,
    /// The 2.5 % quantile of those records' PSD at each frequency.
    pub fitted_psd_q025: Vec<f64>,
    /// The 97.5 % quantile.
    pub fitted_psd_q975: Vec<f64>,
    /// The smoothed H (Rauch–Tung–Striebel) at every sample.
    pub smoothed: Vec<f64>,
    /// Its standard deviation.
    pub smoothed_std: Vec<f64>,
}

/// The diagnostics of `fit` on `obs`.
pub fn diagnose(obs: &Observation, fit: &Fit) -> Diagnostics {
    let likelihood = Likelihood::new(obs, fit.process);
    let mean = fit.mean.estimate;
    let scale = fit.intensity.estimate.powi(2);
    let mut time = Vec::with_capacity(fit.observed);
    let mut innovations = Vec::with_capacity(fit.observed);
    likelihood.pass(fit.coordinates, |k, i| {
        time.push(obs.time[k]);
        innovations.push((i.data - mean * i.ones) / (scale * i.variance).sqrt());
    });
    let n = innovations.len() as f64;
    let m = innovations.iter().sum::<f64>() / n;
    let variance = innovations.iter().map(|e| (e - m).powi(2)).sum::<f64>() / n;
    let autocorrelation: Vec<f64> = (1..=LAGS)
        .map(|lag| {
            let c: f64 = innovations
                .windows(lag + 1)
                .map(|w| (w[0] - m) * (w[lag] - m))
                .sum::<f64>()
                / n;
            c / variance
        })
        .collect();
    let statistic = n
        * (n + 2.0)
        * autocorrelation
            .iter()
            .enumerate()
            .map(|(k, r)| r * r / (n - (k + 1) as f64))
            .sum::<f64>();
    let dof = LAGS - ARMA_PARAMETERS;
    let mut sorted = innovations.clone();
    sorted.sort_by(f64::total_cmp);
    let qq = (0..QQ_POINTS)
        .map(|i| {
            let p = (i as f64 + 0.5) / QQ_POINTS as f64;
            (normal_quantile(p), quantile_sorted(&sorted, p))
        })
        .collect();
    let psd = spectra(obs, fit);
    let (smoothed, variance_h) = likelihood.smoothed(fit);
    Diagnostics {
        time,
        innovations,
        mean: m,
        variance,
        autocorrelation,
        ljung_box: LjungBox {
            lags: LAGS,
            statistic,
            dof,
            p_value: chi_square_survival(statistic, dof as f64),
        },
        qq,
        frequency_hz: psd.frequency_hz,
        observed_psd: psd.observed,
        fitted_psd: psd.mean,
        fitted_psd_q025: psd.q025,
        fitted_psd_q975: psd.q975,
        smoothed,
        smoothed_std: variance_h.iter().map(|v| v.sqrt()).collect(),
    }
}

/// Records of the fitted model behind the fitted spectrum and its band.
const PSD_RECORDS: usize = 100;
/// Their seed: the diagnostics of a record are reproducible.
const PSD_SEED: u64 = 4_9;

/// The spectra of √Y − μ̂ on the fit grid: the observed one, and the mean and 95 % band of the
/// same estimate over [`PSD_RECORDS`] records of the fitted model (at its maximum) on the same
/// samples — the gaps of a stuck bit, filled by linear interpolation before the Welch estimate,
/// take power from the high frequencies, and the model's records go through the same filling.
struct Spectra {
    frequency_hz: Vec<f64>,
    observed: Vec<f64>,
    mean: Vec<f64>,
    q025: Vec<f64>,
    q975: Vec<f64>,
}

/// Welch PSD on the fit grid of `z − mean` with the unobserved grid points interpolated
/// linearly (nearest value beyond the ends); half the grid per segment, resolution 2/T.
fn grid_psd(obs: &Observation, z: &[f64], mean: f64) -> crate::stats::Psd {
    let stride = obs.settings.stride;
    let grid: Vec<usize> = (0..obs.time.len()).step_by(stride).collect();
    let seen: Vec<usize> = grid.iter().copied().filter(|&k| obs.observed[k]).collect();
    let value = |k: usize| z[k] - mean;
    let mut series = Vec::with_capacity(grid.len());
    let mut next = 0;
    for &k in &grid {
        while next < seen.len() && seen[next] < k {
            next += 1;
        }
        let v = match (
            next.checked_sub(1).map(|i| seen[i]),
            seen.get(next).copied(),
        ) {
            (_, Some(b)) if b == k => value(k),
            (Some(a), Some(b)) => {
                let w = (k - a) as f64 / (b - a) as f64;
                value(a) * (1.0 - w) + value(b) * w
            }
            (Some(a), None) => value(a),
            (None, Some(b)) => value(b),
            (None, None) => 0.0,
        };
        series.push(v);
    }
    let segment = ((series.len() / 2) & !1).max(16).min(series.len() & !1);
    welch_psd(&series, 1.0 / obs.fit_interval(), segment)
}

fn spectra(obs: &Observation, fit: &Fit) -> Spectra {
    let observed = grid_psd(obs, &obs.root_factor, fit.mean.estimate);
    let mut at_maximum = fit.clone();
    at_maximum.rate.estimate = fit.rate_mle;
    let records: Vec<Vec<f64>> = (0..PSD_RECORDS as u64)
        .into_par_iter()
        .map(|b| {
            grid_psd(
                obs,
                &model_record(obs, &at_maximum, PSD_SEED, b),
                fit.mean.estimate,
            )
            .power
        })
        .collect();
    let bins = observed.power.len();
    let at = |i: usize| -> Vec<f64> { records.iter().map(|r| r[i]).collect() };
    let mean = (0..bins)
        .map(|i| at(i).iter().sum::<f64>() / PSD_RECORDS as f64)
        .collect();
    let q025 = (0..bins).map(|i| quantile(&at(i), 0.025)).collect();
    let q975 = (0..bins).map(|i| quantile(&at(i), 0.975)).collect();
    Spectra {
        frequency_hz: observed.frequency_hz,
        observed: observed.power,
        mean,
        q025,
        q975,
    }
}

#[cfg(test)]
mod tests {
    use super::super::recovery_tests::{constant_speed, record, record_every};
    use super::*;
    use crate::identify::{ProcessKind, fit};
    use crate::process::OrnsteinUhlenbeck;

    #[test]
    fn a_right_model_has_white_gaussian_innovations_and_its_spectrum() {
        let ou = OrnsteinUhlenbeck::new(20.0, 0.3).unwrap();
        let obs = record(&constant_speed(40.0), &ou, 3);
        let d = diagnose(&obs, &fit(&obs, ProcessKind::Ou));
        assert!(
            d.mean.abs() < 0.03 && (d.variance - 1.0).abs() < 0.03,
            "{d:?}"
        );
        assert!(d.ljung_box.p_value > 0.01, "{:?}", d.ljung_box);
        assert!(d.autocorrelation.iter().all(|r| r.abs() < 0.03));
        for &(z, q) in &d.qq[20..381] {
            assert!((z - q).abs() < 0.1, "QQ at {z}: {q}");
        }
        // Observed over fitted PSD: a χ² scatter around 1, between 0.5 and 100 Hz.
        let mut ratios: Vec<f64> = d
            .frequency_hz
            .iter()
            .zip(d.observed_psd.iter().zip(&d.fitted_psd))
            .filter(|(f, _)| (0.5..100.0).contains(*f))
            .map(|(_, (o, m))| o / m)
            .collect();
        ratios.sort_by(f64::total_cmp);
        let median = ratios[ratios.len() / 2];
        assert!(
            (median - 1.0).abs() < 0.15,
            "median observed/fitted {median}"
        );
    }

    #[test]
    fn a_periodic_misfit_is_rejected_on_a_grid_that_spans_it() {
        // At a fit interval of 50 ms the 20 lags span one second, several periods of 2.7 Hz.
        let ou = OrnsteinUhlenbeck::new(20.0, 0.3).unwrap();
        let right = record_every(&constant_speed(40.0), &ou, 3, 50);
        let d = diagnose(&right, &fit(&right, ProcessKind::Ou));
        assert!(d.ljung_box.p_value > 0.01, "{:?}", d.ljung_box);
        // A 2.7 Hz error in √Y of 3 % (the size of H), as a law that misses the stick-slip
        // cycle leaves.
        let mut wrong = right.clone();
        for (z, t) in wrong.root_factor.iter_mut().zip(&wrong.time) {
            *z += 0.03 * (std::f64::consts::TAU * 2.7 * t).sin();
        }
        let d = diagnose(&wrong, &fit(&wrong, ProcessKind::Ou));
        assert!(d.ljung_box.p_value < 1e-6, "{:?}", d.ljung_box);
    }
}
