//! Synthetic records with known parameters: the torque a law would measure with a random factor
//! (h + H)² and white sensor noise, and records of the fitted state-space model itself (the
//! parametric bootstrap). Record i depends only on (seed, i).

use super::estimate::Fit;
use super::law::IdentificationLaw;
use super::observation::Observation;
use crate::process::Process;
use crate::rig::RigSignals;
use crate::rng::NoiseStream;

/// Streams of a synthetic record: H, then the measurement noise.
const PROCESS_STREAM: u32 = 0;
const NOISE_STREAM: u32 = 1;

/// H_k at the times and bit speeds of `signals`: stationary at the first sample (variance
/// 1 − h², which is σ²/(2κ) for both processes of Chapter 4), then the process's exact
/// transition with the bit speed held at each sample over the interval to the next (Itô).
pub fn process_path(
    signals: &RigSignals,
    process: &dyn Process,
    seed: u64,
    index: u64,
) -> Vec<f64> {
    let mut stream = NoiseStream::new(seed, index, PROCESS_STREAM);
    let n = signals.time.len();
    let mut path = Vec::with_capacity(n);
    let mut h = (1.0 - process.h().powi(2)).sqrt() * stream.next_normal();
    path.push(h);
    for k in 1..n {
        let dt = signals.time[k] - signals.time[k - 1];
        h = process.exact_step(h, signals.bit_speed[k - 1], dt, stream.next_normal());
        path.push(h);
    }
    path
}

/// The torque on bit `law` gives with the random factor (h + H_k)² — h of Eq (4.2) for
/// `process`, H from [`process_path`] — plus white noise of standard deviation `noise_std`
/// (N m); the signals' time, bit speed and WOB are kept. Returns the signals with that torque,
/// and the path H.
pub fn torque_record(
    signals: &RigSignals,
    law: &IdentificationLaw,
    process: &dyn Process,
    noise_std: f64,
    seed: u64,
    index: u64,
) -> (RigSignals, Vec<f64>) {
    let path = process_path(signals, process, seed, index);
    let h = process.h();
    let mut noise = NoiseStream::new(seed, index, NOISE_STREAM);
    let torque_on_bit = path
        .iter()
        .enumerate()
        .map(|(k, &hk)| {
            let (c, r) = law.split(signals.bit_speed[k], signals.weight_on_bit[k]);
            c * (h + hk).powi(2) + r + noise_std * noise.next_normal()
        })
        .collect();
    (
        RigSignals {
            torque_on_bit,
            ..signals.clone()
        },
        path,
    )
}

/// A record of z = √Y from the fitted model `fit` on the samples of `obs` (same times, bit
/// speeds, noise weights and observed samples): z_k = μ + H_k + s √ρ_k ξ_k with H by the exact
/// transition at the fitted rate and intensity (no validity constraint needed).
pub fn model_record(obs: &Observation, fit: &Fit, seed: u64, index: u64) -> Vec<f64> {
    let mut process = NoiseStream::new(seed, index, PROCESS_STREAM);
    let mut noise = NoiseStream::new(seed, index, NOISE_STREAM);
    let kind = fit.process;
    let (rate, sigma) = (fit.rate.estimate, fit.intensity.estimate);
    let mut h = sigma * kind.stationary_variance(rate).sqrt() * process.next_normal();
    let n = obs.time.len();
    let exposures: Vec<f64> = obs
        .time
        .windows(2)
        .zip(&obs.bit_speed)
        .map(|(t, &w)| kind.exposure(w, t[1] - t[0]))
        .collect();
    let mut steps = Vec::with_capacity(n);
    kind.steps(rate, &exposures, &mut steps);
    let mut z = vec![0.0; n];
    for k in 0..n {
        if k > 0 {
            let s = steps[k - 1];
            h = s.decay * h + sigma * s.variance.sqrt() * process.next_normal();
        }
        if obs.observed[k] {
            let e = fit.noise.estimate * obs.noise_weight[k].sqrt() * noise.next_normal();
            z[k] = fit.mean.estimate + h + e;
        }
    }
    z
}
