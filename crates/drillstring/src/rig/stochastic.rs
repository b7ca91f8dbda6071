//! The 1-DOF rig with a random cutting factor — Eq (A.1) with the law of Eq (A.11) whose b0 is
//! scaled by (μ + H(t))², H an identified process — as an ensemble, and its comparison with a
//! measurement: is the measured window one of the ensemble's?
//!
//! **Scheme.** H follows its exact transition over each step Δ with the bit speed frozen at the
//! step's start (Itô), as in the drill-string's ensembles ([`Process::exact_step`]); the
//! mechanics are integrated by the classical fourth-order Runge–Kutta method with the factor
//! held over the step. The law's stiffness at rest, b0 𝒲ob b1 (1 + b2)/I ≈ 560 s⁻¹ with the
//! dissertation's coefficients, is well inside RK4's stability limit (2.78/Δ) at the default
//! Δ = 10⁻⁴ s. Each sample starts as the deterministic run does (zero twist, θ̇ = Ω) with H
//! drawn from its stationary law at Ω, is simulated for the settling time and the window, and
//! its last window (plus one second on which the zero-phase filter runs in) is filtered and
//! summarized like the measurement. Sample i depends only on (seed, i).

use super::signal::window_range;
use super::{RigSignals, RigSimulation, RigStructure, SignalSummary, summarize};
use crate::bit_rock::{BitMotion, BitRockLaw, Rig1Dof};
use crate::process::Process;
use crate::rng::NoiseStream;
use crate::stats::{Psd, quantile, welch_psd};
use rayon::prelude::*;

/// Seconds simulated before the window and filtered with it (the zero-phase filter's start-up
/// falls outside the window, as for the measured record).
const FILTER_MARGIN_S: f64 = 1.0;
/// Upper end of the compared TOB spectrum, Hz: the stick-slip peak (2.7 Hz) and its harmonics.
pub const PSD_MAX_HZ: f64 = 15.0;

/// The rig model of Eq (A.1) with the factor (μ + H)² on b0 of Eq (A.11).
pub struct StochasticOneDof<'a> {
    /// Inertia, damping, stiffness, top speed.
    pub structure: RigStructure,
    /// The law at the constant weight on bit.
    pub law: Rig1Dof,
    /// The process H.
    pub process: &'a (dyn Process + Sync),
    /// μ: the factor is (μ + H)².
    pub mean: f64,
}

impl StochasticOneDof<'_> {
    /// θ̈ for twist-free state (θ, θ̇) at time t with the factor `factor`.
    fn acceleration(&self, t: f64, angle: f64, speed: f64, factor: f64) -> f64 {
        let s = &self.structure;
        let motion = BitMotion {
            angular_speed: speed,
            ..BitMotion::default()
        };
        let torque = self.law.load(&motion, factor).torque;
        (s.torsional_damping * (s.top_speed - speed)
            + s.torsional_stiffness * (s.top_speed * t - angle)
            - torque)
            / s.inertia
    }

    /// Sample `index` of the ensemble keyed by `seed`: the signals over `window` (on the
    /// window's time axis) with one second (the filter margin) before it, every
    /// `sim.output_interval`.
    pub fn sample(
        &self,
        sim: &RigSimulation,
        window: (f64, f64),
        dt: f64,
        seed: u64,
        index: u64,
    ) -> RigSignals {
        let omega = self.structure.top_speed;
        let margin = FILTER_MARGIN_S.min(sim.settle);
        let start = sim.settle - margin;
        let t_end = sim.settle + (window.1 - window.0);
        let per_output = (sim.output_interval / dt).round().max(1.0) as u64;
        let steps = (t_end / dt).round() as u64;
        let mut stream = NoiseStream::new(seed, index, 0);
        let spread = self
            .process
            .stationary_variance(omega)
            .unwrap_or(0.0)
            .sqrt();
        let mut h = spread * stream.next_normal();
        let (mut angle, mut speed) = (0.0, omega);
        let mut out = RigSignals::default();
        for k in 0..=steps {
            let t = k as f64 * dt;
            let factor = (self.mean + h).powi(2);
            if k % per_output == 0 && t >= start - 1e-9 {
                let motion = BitMotion {
                    angular_speed: speed,
                    ..BitMotion::default()
                };
                out.time.push(t - sim.settle + window.0);
                out.bit_speed.push(speed);
                out.top_speed.push(omega);
                out.torque_on_bit
                    .push(self.law.load(&motion, factor).torque);
                out.weight_on_bit.push(self.law.weight_on_bit);
            }
            if k == steps {
                break;
            }
            // RK4 on (θ, θ̇) with the factor held over the step.
            let a = |t: f64, q: f64, v: f64| self.acceleration(t, q, v, factor);
            let (q1, v1) = (speed, a(t, angle, speed));
            let (q2, v2) = (
                speed + 0.5 * dt * v1,
                a(t + 0.5 * dt, angle + 0.5 * dt * q1, speed + 0.5 * dt * v1),
            );
            let (q3, v3) = (
                speed + 0.5 * dt * v2,
                a(t + 0.5 * dt, angle + 0.5 * dt * q2, speed + 0.5 * dt * v2),
            );
            let (q4, v4) = (speed + dt * v3, a(t + dt, angle + dt * q3, speed + dt * v3));
            h = self.process.exact_step(h, speed, dt, stream.next_normal());
            angle += dt / 6.0 * (q1 + 2.0 * q2 + 2.0 * q3 + q4);
            speed += dt / 6.0 * (v1 + 2.0 * v2 + 2.0 * v3 + v4);
        }
        out
    }
}

/// One sample's summary and torque-on-bit spectrum over the window.
#[derive(Debug, Clone, PartialEq)]
pub struct SampleSummary {
    /// The quantities compared.
    pub summary: SignalSummary,
    /// Welch PSD of TOB (one Hann segment over the window), (N m)²/Hz.
    pub torque_psd: Psd,
}

/// The window's summary and TOB spectrum of filtered signals (the measurement's or a sample's).
pub fn window_summary(signals: &RigSignals) -> SampleSummary {
    let n = signals.torque_on_bit.len();
    SampleSummary {
        summary: summarize(signals),
        torque_psd: welch_psd(&signals.torque_on_bit, signals.sample_rate_hz(), n),
    }
}

/// `samples` samples of `model` (module docs), each low-passed at `cutoff_hz` and summarized
/// over `window`, in sample order.
pub fn ensemble(
    model: &StochasticOneDof<'_>,
    sim: &RigSimulation,
    window: (f64, f64),
    cutoff_hz: f64,
    dt: f64,
    samples: usize,
    seed: u64,
) -> Vec<SampleSummary> {
    (0..samples as u64)
        .into_par_iter()
        .map(|i| {
            let run = model.sample(sim, window, dt, seed, i);
            let filtered = run.lowpassed(cutoff_hz);
            let r = window_range(&filtered.time, window.0, window.1);
            let cut = |x: &[f64]| x[r.clone()].to_vec();
            window_summary(&RigSignals {
                time: cut(&filtered.time),
                bit_speed: cut(&filtered.bit_speed),
                top_speed: cut(&filtered.top_speed),
                torque_on_bit: cut(&filtered.torque_on_bit),
                weight_on_bit: cut(&filtered.weight_on_bit),
            })
        })
        .collect()
}

/// A measured quantity against the ensemble's distribution of it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Band {
    /// What it is.
    pub quantity: &'static str,
    /// Its unit.
    pub unit: &'static str,
    /// The measured value.
    pub measured: f64,
    /// The ensemble's mean.
    pub mean: f64,
    /// The ensemble's 2.5 % quantile.
    pub q025: f64,
    /// The ensemble's 97.5 % quantile.
    pub q975: f64,
    /// Whether the measured value lies in [q025, q975].
    pub inside: bool,
}

/// The measurement against an ensemble.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Comparison {
    /// Samples in the ensemble.
    pub samples: usize,
    /// S_ss, dominant frequency, TOB mean and standard deviation.
    pub quantities: Vec<Band>,
    /// Frequencies of the TOB spectra up to [`PSD_MAX_HZ`], Hz.
    pub frequency_hz: Vec<f64>,
    /// Measured TOB PSD, (N m)²/Hz.
    pub measured_psd: Vec<f64>,
    /// The ensemble's median TOB PSD.
    pub median_psd: Vec<f64>,
    /// Its 2.5 % quantile at each frequency.
    pub q025_psd: Vec<f64>,
    /// Its 97.5 % quantile at each frequency.
    pub q975_psd: Vec<f64>,
    /// Fraction of those frequencies (above 0) where the measured PSD lies inside the band.
    pub psd_inside_fraction: f64,
}

/// Compares the measured window with the ensemble's 95 % bands.
pub fn compare(measured: &SampleSummary, ensemble: &[SampleSummary]) -> Comparison {
    let band = |quantity, unit, f: fn(&SignalSummary) -> f64| {
        let values: Vec<f64> = ensemble.iter().map(|s| f(&s.summary)).collect();
        let m = f(&measured.summary);
        let (q025, q975) = (quantile(&values, 0.025), quantile(&values, 0.975));
        Band {
            quantity,
            unit,
            measured: m,
            mean: values.iter().sum::<f64>() / values.len() as f64,
            q025,
            q975,
            inside: q025 <= m && m <= q975,
        }
    };
    let quantities = vec![
        band("stick-slip severity", "%", |s| s.stick_slip_severity_pct),
        band("dominant frequency", "Hz", |s| s.dominant_frequency_hz),
        band("TOB mean", "N m", |s| s.mean_torque_on_bit_n_m),
        band("TOB standard deviation", "N m", |s| s.std_torque_on_bit_n_m),
    ];
    let freq = &measured.torque_psd.frequency_hz;
    let keep = freq.iter().take_while(|&&f| f <= PSD_MAX_HZ).count();
    let at = |q: f64| -> Vec<f64> {
        (0..keep)
            .map(|i| {
                let v: Vec<f64> = ensemble
                    .iter()
                    .filter_map(|s| s.torque_psd.power.get(i).copied())
                    .collect();
                quantile(&v, q)
            })
            .collect()
    };
    let (q025_psd, median_psd, q975_psd) = (at(0.025), at(0.5), at(0.975));
    let measured_psd = measured.torque_psd.power[..keep].to_vec();
    let inside = (1..keep)
        .filter(|&i| q025_psd[i] <= measured_psd[i] && measured_psd[i] <= q975_psd[i])
        .count();
    Comparison {
        samples: ensemble.len(),
        quantities,
        frequency_hz: freq[..keep].to_vec(),
        measured_psd,
        median_psd,
        q025_psd,
        q975_psd,
        psd_inside_fraction: inside as f64 / (keep.max(2) - 1) as f64,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::process::OrnsteinUhlenbeck;
    use crate::rig::{RigCase, RigModel, calibrate::simulated_summary, simulate};

    fn case() -> RigCase {
        RigCase::from_toml("[rig]\nmodel = \"1dof\"").unwrap()
    }

    #[test]
    fn a_frozen_factor_reproduces_the_deterministic_rig() {
        // b2 = 1e-14: H stays within 1e-14 of zero, so the factor is μ² = 1.
        let case = case();
        let structure = case.resolve_top_speed(None).unwrap();
        let ou = OrnsteinUhlenbeck::new(1.0, 1e-14).unwrap();
        let model = StochasticOneDof {
            structure,
            law: case.one_dof,
            process: &ou,
            mean: 1.0,
        };
        let sim = RigSimulation {
            settle: 2.0,
            ..case.simulation
        };
        let max_difference = |a: &[f64], b: &[f64]| {
            assert_eq!(a.len(), b.len());
            a.iter()
                .zip(b)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0, f64::max)
        };
        let coarse = model.sample(&sim, (0.0, 2.0), 2e-4, 1, 0);
        let default = model.sample(&sim, (0.0, 2.0), 1e-4, 1, 0);
        let fine = model.sample(&sim, (0.0, 2.0), 5e-5, 1, 0);
        // Fourth order: halving the step divides the difference by about 16.
        let (e1, e2) = (
            max_difference(&coarse.bit_speed, &fine.bit_speed),
            max_difference(&default.bit_speed, &fine.bit_speed),
        );
        assert!(
            e1 / e2 > 12.0 && e2 < 1e-6,
            "RK4 differences {e1}, {e2} rad/s"
        );
        // The stiff integrator converges towards it: at tolerance 1e-10 it is nearer to RK4
        // than to itself at 1e-8 (it is second order; RK4 here is converged to 1e-7). The
        // sample starts recording FILTER_MARGIN_S before the window, at t = 1 s.
        let stiff = |rtol: f64| {
            let s = RigSimulation {
                settle: 1.0,
                relative_tolerance: rtol,
                absolute_tolerance: rtol * 1e-2,
                ..sim
            };
            simulate(&RigModel::new(&case, structure), &s, (-1.0, 2.0))
                .unwrap()
                .signals
                .bit_speed
        };
        let (tight, loose) = (stiff(1e-10), stiff(1e-8));
        let to_rk4 = max_difference(&default.bit_speed, &tight);
        let to_itself = max_difference(&loose, &tight);
        assert!(
            to_rk4 < 0.25 * to_itself && to_rk4 < 1e-4,
            "stiff integrator at 1e-10: {to_rk4} rad/s from RK4, {to_itself} from itself at 1e-8"
        );
    }

    #[test]
    fn a_deterministic_ensemble_brackets_its_own_run_and_a_noisy_one_spreads() {
        let case = case();
        let structure = case.resolve_top_speed(None).unwrap();
        let window = (37.0, 41.0);
        let cutoff = case.data.lowpass_cutoff_hz;
        let (signals, _) = simulated_summary(&case, structure, window, cutoff).unwrap();
        let measured = window_summary(&signals);
        let frozen = OrnsteinUhlenbeck::new(1.0, 1e-14).unwrap();
        let run = |p: &(dyn Process + Sync), samples| {
            let model = StochasticOneDof {
                structure,
                law: case.one_dof,
                process: p,
                mean: 1.0,
            };
            ensemble(&model, &case.simulation, window, cutoff, 1e-4, samples, 7)
        };
        let same = run(&frozen, 4);
        for s in &same {
            let (a, b) = (&s.summary, &measured.summary);
            assert!((a.stick_slip_severity_pct / b.stick_slip_severity_pct - 1.0).abs() < 1e-3);
            assert!((a.std_torque_on_bit_n_m / b.std_torque_on_bit_n_m - 1.0).abs() < 1e-3);
        }
        let noisy = OrnsteinUhlenbeck::new(20.0, 0.6).unwrap();
        let spread = run(&noisy, 16);
        let c = compare(&measured, &spread);
        let tob = &c.quantities[2];
        assert!(tob.q975 > tob.q025 && c.samples == 16, "{c:?}");
        // Samples are a function of (seed, index) only.
        let again = run(&noisy, 3);
        assert_eq!(again[2], spread[2]);
    }
}
