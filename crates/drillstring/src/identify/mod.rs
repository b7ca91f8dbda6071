//! Identification of the stochastic rock model from measured signals — the dissertation's first
//! item of future work: "identification of the parameters used in the stochastic process
//! simulation with experimental data in order to validate the stochastic model proposed".
//!
//! This module owns the statistics: how the random factor Y(t) = (h + H(t))² of Eq (4.2) is
//! observed through a bit–rock law, the likelihood of the processes H of Chapter 4, the
//! estimates with their uncertainty, the diagnostics and the choice between the processes. It
//! reads no files and draws no figures; the command-line program hands it windowed, unfiltered
//! [`crate::rig::RigSignals`] and writes what it returns. (Low-passing TOB and bit speed before
//! the division by the nonlinear law would put the stick-slip cycle into Y; the likelihood
//! instead sees every `stride`-th sample, [`observation::stride`].)
//!
//! **Flow.** Signals + a law → [`observation::observe`]: Y_k, its square root z_k = √Y_k and the
//! variance weight of each sample → [`estimate::fit`] for the Ornstein–Uhlenbeck process
//! (Eq 4.9) and the coupled process (Eq 4.17) → [`diagnostics::diagnose`], [`choice::choose`],
//! [`bootstrap::bootstrap`].
//!
//! **The statistical model.** With z_k = √Y_k at the observed samples,
//!
//! ```text
//! z_k = μ + H_k + ε_k,      ε_k ~ N(0, s² ρ_k)  white,  ρ_k = 1/(4 C_k² Ȳ)
//! H_{k+1} = a_k H_k + η_k,  η_k ~ N(0, σ² g_k)
//! ```
//!
//! where C_k is the law's cutting torque at unit factor, so that s is the standard deviation
//! of white sensor noise on the torque (N m) carried to √Y to first order; μ is the mean of
//! √Y (h of Eq 4.2 when the law's coefficients are right). The transition is exact: for the OU
//! process a = e^{−b₁Δ}, g = (1 − a²)/(2b₁), σ = b₂ (the Gaussian AR(1) of Eq 4.9 at the interval
//! Δ); for the coupled process the bit speed is held at its sample over each sampling interval
//! (Itô: the start of the interval), a_k = e^{−ν₁w_k²Δ}, g_k = w_k²(1 − a_k²)/(2ν₁w_k²), σ = ν₂ —
//! the exact transition of Eq (4.17) for a piecewise-constant bit speed, the same formula the
//! simulator steps ([`crate::process::Process::exact_step`]). H₀ is stationary. The likelihood
//! is that of this linear Gaussian state-space model, evaluated exactly by a Kalman filter
//! ([`kalman`]); samples where the bit turns slower than a threshold (the laws do not describe
//! a stuck bit), and those between the samples one fit interval apart, are missing data, across
//! which the filter only predicts. [`estimate`] says how the maximum is found, how the rate's
//! small-sample bias is corrected and where the intervals come from.

pub mod bootstrap;
pub mod choice;
pub mod diagnostics;
pub mod distributions;
pub mod estimate;
pub mod kalman;
pub mod law;
pub mod model;
pub mod moments;
pub mod observation;
pub mod synthetic;

pub use choice::{ModelChoice, choose};
pub use diagnostics::{Diagnostics, diagnose};
pub use estimate::{Estimate, Fit, fit};
pub use law::IdentificationLaw;
pub use model::ProcessKind;
pub use observation::{Observation, ObservationSettings, observe};

/// Why a record cannot be identified. Every variant carries the offending value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IdentifyError {
    /// Fewer samples in the window than [`observation::MIN_SAMPLES`].
    #[error(
        "the window holds {samples} samples; identification needs at least {minimum} (widen --window)"
    )]
    TooFewSamples {
        /// Samples in the window.
        samples: usize,
        /// The minimum.
        minimum: usize,
    },
    /// A NaN or infinite sample.
    #[error("{signal} has a non-finite value ({value}) at sample {index} of the window")]
    NonFinite {
        /// Which signal.
        signal: &'static str,
        /// Index in the window.
        index: usize,
        /// The value.
        value: f64,
    },
    /// A signal that does not vary over the window.
    #[error("{signal} is constant ({value}) over the window: there is no fluctuation to identify")]
    Constant {
        /// Which signal.
        signal: &'static str,
        /// Its value.
        value: f64,
    },
    /// Times that do not increase.
    #[error("time does not increase at sample {index} of the window ({time} s)")]
    TimeNotIncreasing {
        /// Index in the window.
        index: usize,
        /// The time there, s.
        time: f64,
    },
    /// The law's random term is zero wherever the bit turns: Y cannot be observed.
    #[error("law {law} has no random coefficient on this window: {reason}")]
    NoRandomCoefficient {
        /// The law's name.
        law: &'static str,
        /// Why its cutting term vanishes.
        reason: String,
    },
    /// Too few samples left after the stuck samples and the thinning to the fit interval.
    #[error(
        "only {observed} samples are observed (bit speed ≥ {min_bit_speed} rad/s, every \
         {stride}th sample); identification needs at least {minimum}"
    )]
    TooFewObserved {
        /// Observed samples.
        observed: usize,
        /// The minimum.
        minimum: usize,
        /// The bit-speed threshold, rad/s.
        min_bit_speed: f64,
        /// Every how many samples the likelihood sees.
        stride: usize,
    },
    /// A fit interval shorter than the data's sampling interval or longer than the window.
    #[error(
        "fit interval {interval:.4e} s must lie between the sampling interval {sampling:.4e} s \
         and a tenth of the window ({window:.4e} s)"
    )]
    FitInterval {
        /// The requested interval, s.
        interval: f64,
        /// The data's sampling interval, s.
        sampling: f64,
        /// A tenth of the window's length, s.
        window: f64,
    },
}
#[cfg(test)]
mod recovery_tests;
