//! The moment estimate of a process, a cross-check of the likelihood that assumes nothing about
//! the noise but that it is white: the autocovariance of z = √Y at lags of one fit interval and
//! more carries H alone, that at lag 0 carries H and the noise.
//!
//! With γ(ℓ) the autocovariance of z over pairs of observed samples ℓ apart, and ℓ₁ the fit
//! interval, an OU process has γ(ℓ) = v e^{−κℓ} for ℓ > 0. The rate κ is the inverse of the
//! e-folding time of γ(ℓ)/γ(ℓ₁) beyond ℓ₁ (interpolated linearly between lags), the variance
//! v = γ(ℓ₁) e^{κℓ₁}, the intensity √(2κv), and the noise variance γ(0) − v. For the coupled
//! process these are the parameters of the OU process it equals at the record's mean square
//! bit speed ⟨w²⟩ (κ = ν₁⟨w²⟩, σ = ν₂√⟨w²⟩). Lags run to a quarter of the window; a rate
//! whose e-folding time is longer is NaN.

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

/// Number of lags at which the autocovariance is evaluated.
const LAGS: usize = 200;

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
    let last = (n / 4).max(2 * stride);
    let step = ((last - stride) / LAGS).max(stride) / stride * stride;
    let first = autocovariance(stride);
    let mut kappa = f64::NAN;
    let (mut previous_lag, mut previous_ratio) = (stride, 1.0);
    let mut lag = stride + step;
    while lag <= last {
        let ratio = autocovariance(lag) / first;
        if ratio < (-1.0f64).exp() {
            // Linear interpolation of the ratio to 1/e between the two lags.
            let target = (-1.0f64).exp();
            let fraction = (previous_ratio - target) / (previous_ratio - ratio);
            let crossing = previous_lag as f64 + fraction * (lag - previous_lag) as f64;
            kappa = 1.0 / ((crossing - stride as f64) * dt);
            break;
        }
        (previous_lag, previous_ratio) = (lag, ratio);
        lag += step;
    }
    let variance = first * (kappa * stride as f64 * dt).exp();
    let intensity = (2.0 * kappa * variance).sqrt();
    let noise_variance = (autocovariance(0) - variance).max(0.0);
    let noise = (noise_variance / obs.mean_noise_weight()).sqrt();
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
