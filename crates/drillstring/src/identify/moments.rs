//! The moment estimate of a process, a cross-check of the likelihood that assumes nothing about
//! the noise but that it is white: the autocovariance of z = √Y at lags of one fit interval and
//! more carries H alone, that at lag 0 carries H and the noise.
//!
//! With γ(ℓ) the autocovariance of z over pairs of observed samples ℓ apart, an OU process has
//! γ(ℓ) = v e^{−κℓ} for ℓ > 0, so two lags ℓ and 2ℓ give e^{−κℓ} = γ(2ℓ)/γ(ℓ) and
//! v = γ(ℓ)²/γ(2ℓ) (the moment estimator of an ARMA(1,1), at lags where the decay is
//! measurable): ℓ is the first multiple of the fit interval at which γ(ℓ)/γ(fit interval) has
//! fallen to 0.6 or below (searched to a quarter of the window). The intensity is √(2κv) and the
//! noise variance γ(0) − v. For the coupled process these are the parameters of the OU process
//! it equals at the record's mean square bit speed ⟨w²⟩ (κ = ν₁⟨w²⟩, σ = ν₂√⟨w²⟩). NaN where
//! the autocovariance does not decay over the search, or not monotonically from ℓ to 2ℓ.

use super::model::ProcessKind;
use super::observation::Observation;

/// The moment estimate of one process.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct MomentEstimate {
    /// b₁ or ν₁.
    pub rate: f64,
    /// b₂ or ν₂.
    pub intensity: f64,
    /// The mean of √Y.
    pub mean: f64,
    /// The torque noise's standard deviation, N m.
    pub noise: f64,
}

/// The search for the lag ℓ steps by one fit interval up to this many, then by 1/LAGS of
/// the lag reached.
const LAGS: usize = 100;

/// The moment estimate of `kind` on `obs` (module docs).
pub fn moment_estimate(obs: &Observation, kind: ProcessKind) -> MomentEstimate {
    let n = obs.time.len();
    let z = &obs.root_factor;
    let seen = &obs.observed;
    let count = obs.observed_count() as f64;
    let mean = z
        .iter()
        .zip(seen)
        .filter(|(_, o)| **o)
        .map(|(v, _)| v)
        .sum::<f64>()
        / count;
    let autocovariance = |lag: usize| {
        let (mut sum, mut pairs) = (0.0, 0usize);
        for k in 0..n - lag {
            if seen[k] && seen[k + lag] {
                sum += (z[k] - mean) * (z[k + lag] - mean);
                pairs += 1;
            }
        }
        if pairs > 0 {
            sum / pairs as f64
        } else {
            f64::NAN
        }
    };
    let stride = obs.settings.stride;
    let dt = obs.sampling_interval();
    let first = autocovariance(stride);
    let mut lag = stride;
    while lag * 2 <= n / 2 && autocovariance(lag) / first > 0.6 {
        lag += stride * (lag / (LAGS * stride)).max(1);
    }
    let (g1, g2) = (autocovariance(lag), autocovariance(2 * lag));
    let decay = g2 / g1;
    let (kappa, variance) = if decay > 0.0 && decay < 1.0 && lag * 2 <= n / 2 {
        (-decay.ln() / (lag as f64 * dt), g1 * g1 / g2)
    } else {
        (f64::NAN, f64::NAN)
    };
    let intensity = (2.0 * kappa * variance).sqrt();
    // Sampling error can make γ(0) − v slightly negative when the noise is small.
    let noise_variance = autocovariance(0) - variance;
    let noise = (noise_variance.max(0.0) / obs.mean_noise_weight()).sqrt();
    let noise = if noise_variance.is_nan() {
        f64::NAN
    } else {
        noise
    };
    let (rate, intensity) = match kind {
        ProcessKind::Ou => (kappa, intensity),
        ProcessKind::Cp => {
            let w2 = obs.mean_square_bit_speed();
            (kappa / w2, intensity / w2.sqrt())
        }
    };
    MomentEstimate {
        rate,
        intensity,
        mean,
        noise,
    }
}

#[cfg(test)]
mod tests {
    use super::super::recovery_tests::{constant_speed, record};
    use super::*;
    use crate::process::OrnsteinUhlenbeck;

    #[test]
    fn recovers_a_fast_process_over_a_long_record() {
        let ou = OrnsteinUhlenbeck::new(20.0, 0.3).unwrap();
        let obs = record(&constant_speed(40.0), &ou, 9);
        let m = moment_estimate(&obs, ProcessKind::Ou);
        assert!((m.rate / 20.0 - 1.0).abs() < 0.3, "{m:?}");
        assert!((m.intensity / 0.3 - 1.0).abs() < 0.15, "{m:?}");
        assert!((m.mean - ou_h()).abs() < 0.01, "{m:?}");
        // The torque noise of the record is 1 % of the mean torque. Its variance in √Y is 1 % of
        // γ(0), which the estimate differences with v: only its order of magnitude is reliable.
        let c = obs.cutting_torque.iter().sum::<f64>() / obs.cutting_torque.len() as f64;
        let ratio = m.noise / (0.01 * c);
        assert!(ratio > 0.67 && ratio < 1.5, "{m:?} vs {}", 0.01 * c);
    }

    fn ou_h() -> f64 {
        (1.0 - 0.09 / 40.0f64).sqrt()
    }
}
