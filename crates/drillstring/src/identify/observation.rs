//! The random factor Y(t) observed from measured signals: Y_k = (TOB_k − R_k)/C_k with the law's
//! split of [`IdentificationLaw::split`] at the measured bit speed and WOB, and which samples the
//! likelihood sees.
//!
//! The signals should not be low-passed first: C and R are nonlinear in the bit speed, so
//! filtering TOB and w separately before the division turns the stick-slip cycle's harmonics
//! into a periodic error in Y. Subsampling (the stride) is the way to a coarser grid.

use super::IdentifyError;
use super::law::IdentificationLaw;
use crate::rig::RigSignals;

/// Fewest samples a window may hold.
pub const MIN_SAMPLES: usize = 100;
/// Fewest observed samples a likelihood may rest on: with four parameters, fewer leave the
/// estimates and their intervals meaningless.
pub const MIN_OBSERVED: usize = 40;

/// How samples are chosen for the likelihood.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObservationSettings {
    /// Samples with a slower bit (rad/s) are not observed: the laws do not describe a stuck
    /// bit, whose torque is whatever holds it.
    pub min_bit_speed: f64,
    /// The likelihood sees every `stride`-th sample (1: all).
    pub stride: usize,
}

/// The every-how-many samples the likelihood sees for a fit interval.
///
/// `None` chooses from the bandwidth `cutoff_hz` the measurement is trusted to (the rig case's
/// low-pass cut-off): the largest stride whose interval does not exceed 1/(2 f_c), at which the
/// noise of a record smoothed above f_c (by its acquisition) is about independent from sample
/// to sample, as the likelihood's white noise is, rather than a thousand samples per second of
/// a smooth curve; every sample when `cutoff_hz` is 0. The process's transition is exact at any
/// interval, so subsampling loses information but adds no bias. A given interval is rounded to
/// whole samples.
pub fn stride(
    sampling_interval: f64,
    window_length: f64,
    cutoff_hz: f64,
    fit_interval: Option<f64>,
) -> Result<usize, IdentifyError> {
    let interval = match fit_interval {
        Some(i) => i,
        None if cutoff_hz > 0.0 => (0.5 / cutoff_hz).max(sampling_interval),
        None => sampling_interval,
    };
    let too_short = interval < sampling_interval * (1.0 - 1e-6);
    if too_short || !interval.is_finite() || interval > 0.1 * window_length {
        return Err(IdentifyError::FitInterval {
            interval,
            sampling: sampling_interval,
            window: 0.1 * window_length,
        });
    }
    Ok(((interval / sampling_interval) * (1.0 + 1e-9))
        .floor()
        .max(1.0) as usize)
}

/// Y(t) and what the likelihood needs of every sample of a window.
#[derive(Debug, Clone, PartialEq)]
pub struct Observation {
    /// The law Y was observed through.
    pub law: IdentificationLaw,
    /// Time, s.
    pub time: Vec<f64>,
    /// Bit speed, rad/s (drives the coupled process).
    pub bit_speed: Vec<f64>,
    /// Y_k = (TOB_k − R_k)/C_k; NaN where the law's cutting torque is not positive.
    pub factor: Vec<f64>,
    /// The cutting torque C_k at Y = 1, N m.
    pub cutting_torque: Vec<f64>,
    /// Whether the likelihood sees sample k.
    pub observed: Vec<bool>,
    /// z_k = √Y_k at observed samples (0 elsewhere).
    pub root_factor: Vec<f64>,
    /// ρ_k = 1/(4 C_k² Ȳ): the variance of z_k per unit variance of white torque noise,
    /// 1/(N m)² (0 where not observed). Ȳ is the mean of Y over the observed samples.
    pub noise_weight: Vec<f64>,
    /// The settings used.
    pub settings: ObservationSettings,
}

impl Observation {
    /// Number of observed samples.
    pub fn observed_count(&self) -> usize {
        self.observed.iter().filter(|&&o| o).count()
    }

    /// The length of the window, s.
    pub fn duration(&self) -> f64 {
        self.time[self.time.len() - 1] - self.time[0]
    }

    /// The mean sampling interval, s.
    pub fn sampling_interval(&self) -> f64 {
        self.duration() / (self.time.len() - 1) as f64
    }

    /// The interval between the samples the likelihood sees, s.
    pub fn fit_interval(&self) -> f64 {
        self.sampling_interval() * self.settings.stride as f64
    }

    /// Mean of w² over the observed samples, (rad/s)²: the scale that turns the coupled
    /// process's ν₁ into a rate (κ = ν₁ w²).
    pub fn mean_square_bit_speed(&self) -> f64 {
        let (sum, n) = self
            .bit_speed
            .iter()
            .zip(&self.observed)
            .filter(|(_, o)| **o)
            .fold((0.0, 0usize), |(s, n), (w, _)| (s + w * w, n + 1));
        sum / n as f64
    }

    /// Mean noise weight ρ̄ over the observed samples, 1/(N m)².
    pub fn mean_noise_weight(&self) -> f64 {
        let (sum, n) = self
            .noise_weight
            .iter()
            .zip(&self.observed)
            .filter(|(_, o)| **o)
            .fold((0.0, 0usize), |(s, n), (r, _)| (s + r, n + 1));
        sum / n as f64
    }

    /// The same samples with z replaced by `root_factor` (a synthetic record of the fitted
    /// model, for the bootstrap).
    pub fn with_root_factor(&self, root_factor: Vec<f64>) -> Observation {
        Observation {
            root_factor,
            ..self.clone()
        }
    }
}

/// Observes Y over the (unfiltered) signals of one window.
///
/// Refuses a window of fewer than [`MIN_SAMPLES`] samples, non-finite or non-increasing
/// samples, a constant torque, a law whose cutting term vanishes wherever the bit turns, a
/// constant Y, and fewer than [`MIN_OBSERVED`] observed samples.
pub fn observe(
    signals: &RigSignals,
    law: IdentificationLaw,
    settings: ObservationSettings,
) -> Result<Observation, IdentifyError> {
    let n = signals.time.len();
    if n < MIN_SAMPLES {
        return Err(IdentifyError::TooFewSamples {
            samples: n,
            minimum: MIN_SAMPLES,
        });
    }
    for (signal, x) in [
        ("time", &signals.time),
        ("bit speed", &signals.bit_speed),
        ("torque on bit", &signals.torque_on_bit),
        ("weight on bit", &signals.weight_on_bit),
    ] {
        if x.len() != n {
            return Err(IdentifyError::TooFewSamples {
                samples: x.len().min(n),
                minimum: MIN_SAMPLES.max(n),
            });
        }
        if let Some(index) = x.iter().position(|v| !v.is_finite()) {
            return Err(IdentifyError::NonFinite {
                signal,
                index,
                value: x[index],
            });
        }
    }
    if let Some(index) = (1..n).find(|&i| signals.time[i] <= signals.time[i - 1]) {
        return Err(IdentifyError::TimeNotIncreasing {
            index,
            time: signals.time[index],
        });
    }
    let torque = &signals.torque_on_bit;
    if torque.iter().all(|&v| v == torque[0]) {
        return Err(IdentifyError::Constant {
            signal: "torque on bit",
            value: torque[0],
        });
    }
    let mut cutting_torque = Vec::with_capacity(n);
    let mut factor = Vec::with_capacity(n);
    let mut observed = Vec::with_capacity(n);
    let (mut turning, mut cutting) = (0usize, 0usize);
    for k in 0..n {
        let w = signals.bit_speed[k];
        let (c, r) = law.split(w, signals.weight_on_bit[k]);
        let y = if c > 0.0 {
            (torque[k] - r) / c
        } else {
            f64::NAN
        };
        let is_turning = w >= settings.min_bit_speed;
        turning += usize::from(is_turning);
        cutting += usize::from(is_turning && c > 0.0);
        observed.push(is_turning && k % settings.stride == 0 && y > 0.0);
        cutting_torque.push(c);
        factor.push(y);
    }
    if turning > 0 && cutting == 0 {
        return Err(IdentifyError::NoRandomCoefficient {
            law: law.name(),
            reason: law.vanishing_reason(),
        });
    }
    let count = observed.iter().filter(|&&o| o).count();
    if count < MIN_OBSERVED {
        return Err(IdentifyError::TooFewObserved {
            observed: count,
            minimum: MIN_OBSERVED,
            min_bit_speed: settings.min_bit_speed,
            stride: settings.stride,
        });
    }
    let seen = || {
        factor
            .iter()
            .zip(&observed)
            .filter(|(_, o)| **o)
            .map(|(y, _)| *y)
    };
    let first = seen().next().unwrap_or(f64::NAN);
    if seen().all(|y| y == first) {
        return Err(IdentifyError::Constant {
            signal: "the random factor Y = (TOB − R)/C",
            value: first,
        });
    }
    let mean_factor = seen().sum::<f64>() / count as f64;
    let root_factor = factor
        .iter()
        .zip(&observed)
        .map(|(y, &o)| if o { y.sqrt() } else { 0.0 })
        .collect();
    let noise_weight = cutting_torque
        .iter()
        .zip(&observed)
        .map(|(c, &o)| {
            if o {
                1.0 / (4.0 * c * c * mean_factor)
            } else {
                0.0
            }
        })
        .collect();
    Ok(Observation {
        law,
        time: signals.time.clone(),
        bit_speed: signals.bit_speed.clone(),
        factor,
        cutting_torque,
        observed,
        root_factor,
        noise_weight,
        settings,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rig::{RigCase, RigModelKind};

    fn signals(n: usize, tob: impl Fn(usize) -> f64) -> RigSignals {
        RigSignals {
            time: (0..n).map(|k| k as f64 * 1e-3).collect(),
            bit_speed: (0..n).map(|k| 5.0 + (k as f64 * 0.01).sin()).collect(),
            top_speed: vec![8.6; n],
            torque_on_bit: (0..n).map(tob).collect(),
            weight_on_bit: vec![550.0; n],
        }
    }

    fn law() -> IdentificationLaw {
        IdentificationLaw::from_case(&RigCase::default(), RigModelKind::OneDof)
    }

    const ALL: ObservationSettings = ObservationSettings {
        min_bit_speed: 1.0,
        stride: 1,
    };

    #[test]
    fn recovers_the_factor_that_scaled_the_law() {
        let law = law();
        let y = |k: usize| 1.0 + 0.1 * (k as f64 * 0.003).cos();
        let mut s = signals(500, |_| 0.0);
        for k in 0..500 {
            s.torque_on_bit[k] = y(k) * law.split(s.bit_speed[k], 550.0).0;
        }
        let o = observe(&s, law, ALL).unwrap();
        assert_eq!(o.observed_count(), 500);
        for k in 0..500 {
            assert!((o.factor[k] - y(k)).abs() < 1e-12);
            assert!((o.root_factor[k] - y(k).sqrt()).abs() < 1e-12);
        }
    }

    #[test]
    fn slow_samples_and_the_stride_are_not_observed() {
        let law = law();
        let mut s = signals(400, |k| 2.0 + 1e-3 * k as f64);
        s.bit_speed[10] = 0.5;
        let o = observe(&s, law, ObservationSettings { stride: 5, ..ALL }).unwrap();
        assert!(!o.observed[10] && !o.observed[11] && o.observed[15]);
        assert_eq!(o.observed_count(), 79);
        assert!((o.fit_interval() - 5e-3).abs() < 1e-12);
    }

    #[test]
    fn bad_windows_name_the_problem() {
        let law = law();
        let e = observe(&signals(99, |_| 2.0), law, ALL).unwrap_err();
        assert_eq!(
            e,
            IdentifyError::TooFewSamples {
                samples: 99,
                minimum: 100
            }
        );
        let e = observe(&signals(300, |_| 2.0), law, ALL).unwrap_err();
        assert!(
            e.to_string().contains("torque on bit is constant (2)"),
            "{e}"
        );
        let mut s = signals(300, |k| 2.0 + 1e-3 * k as f64);
        s.bit_speed[7] = f64::NAN;
        let e = observe(&s, law, ALL).unwrap_err();
        assert!(matches!(
            e,
            IdentifyError::NonFinite {
                signal: "bit speed",
                index: 7,
                ..
            }
        ));
        let mut s = signals(300, |k| 2.0 + 1e-3 * k as f64);
        s.bit_speed.iter_mut().for_each(|w| *w = 0.2);
        let e = observe(&s, law, ALL).unwrap_err();
        assert!(e.to_string().contains("only 0 samples"), "{e}");
    }

    #[test]
    fn the_automatic_stride_reaches_the_filters_nyquist_interval() {
        assert_eq!(stride(1e-3, 4.0, 0.0, None), Ok(1));
        assert_eq!(stride(1e-3, 4.0, 10.0, None), Ok(50));
        assert_eq!(stride(1e-3, 4.0, 0.0, Some(0.02)), Ok(20));
        assert!(stride(1e-3, 4.0, 0.0, Some(1e-4)).is_err());
        assert!(stride(1e-3, 4.0, 0.0, Some(1.0)).is_err());
    }
}
