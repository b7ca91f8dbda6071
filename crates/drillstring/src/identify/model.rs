//! The two processes of Chapter 4 as state transitions of the likelihood, per unit intensity.

use super::kalman::Step;
use crate::process::{CoupledProcess, OrnsteinUhlenbeck, Process, ProcessError};

/// Which process H is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ProcessKind {
    /// dH = −b₁ H dt + b₂ dW, Eq (4.9).
    Ou,
    /// dH = −ν₁ w² H dt + ν₂ w dW with the measured bit speed w, Eq (4.17).
    Cp,
}

impl ProcessKind {
    /// "ou" or "cp", as in the drill-string case file.
    pub fn name(self) -> &'static str {
        match self {
            ProcessKind::Ou => "ou",
            ProcessKind::Cp => "cp",
        }
    }

    /// The case-file name of the mean-reversion parameter: "b1" or "nu1".
    pub fn rate_name(self) -> &'static str {
        match self {
            ProcessKind::Ou => "b1",
            ProcessKind::Cp => "nu1",
        }
    }

    /// The case-file name of the intensity: "b2" or "nu2".
    pub fn intensity_name(self) -> &'static str {
        match self {
            ProcessKind::Ou => "b2",
            ProcessKind::Cp => "nu2",
        }
    }

    /// The unit of the rate parameter.
    pub fn rate_unit(self) -> &'static str {
        match self {
            ProcessKind::Ou => "1/s",
            ProcessKind::Cp => "s²/rad²",
        }
    }

    /// The unit of the intensity.
    pub fn intensity_unit(self) -> &'static str {
        match self {
            ProcessKind::Ou => "1/√s",
            ProcessKind::Cp => "s/rad",
        }
    }

    /// How much the process advances from a sample at bit speed `bit_speed` (rad/s) over `dt`
    /// seconds per unit rate parameter: κΔ/rate, i.e. Δ for the OU process and w²Δ for the
    /// coupled process (its time change τ = ∫w² dt).
    #[inline]
    pub fn exposure(self, bit_speed: f64, dt: f64) -> f64 {
        match self {
            ProcessKind::Ou => dt,
            ProcessKind::Cp => bit_speed * bit_speed * dt,
        }
    }

    /// The transition from a sample at bit speed `bit_speed` (rad/s) over `dt` seconds, per unit
    /// intensity, for the rate parameter `rate` (b₁ or ν₁): the exact Gaussian transition with
    /// the bit speed frozen over the interval (see [`transition`]).
    #[inline]
    pub fn step(self, rate: f64, bit_speed: f64, dt: f64) -> Step {
        transition(rate, rate * self.exposure(bit_speed, dt))
    }

    /// [`Self::step`] for every interval of a record, from the exposures of
    /// [`Self::exposure`]: the polynomial branch of [`transition`] for all (a loop the compiler
    /// vectorizes), then the rare long intervals again through the library's `expm1`.
    pub fn steps(self, rate: f64, exposures: &[f64], out: &mut Vec<Step>) {
        out.clear();
        out.extend(exposures.iter().map(|&q| {
            let y = (rate * q).min(SERIES_LIMIT);
            from_expm1(rate, -y * horner(y))
        }));
        for (s, &q) in out.iter_mut().zip(exposures) {
            if rate * q >= SERIES_LIMIT {
                *s = transition(rate, rate * q);
            }
        }
    }

    /// The stationary variance of H per unit intensity², 1/(2·rate): b₂²/(2b₁) for the OU
    /// process (Eq 4.5), ν₂²/(2ν₁) for the coupled process at any constant speed (Eq 4.22).
    pub fn stationary_variance(self, rate: f64) -> f64 {
        0.5 / rate
    }

    /// The process with these parameters, validated by Eq (4.15) or Eq (4.25).
    pub fn process(
        self,
        rate: f64,
        intensity: f64,
    ) -> Result<Box<dyn Process + Send + Sync>, ProcessError> {
        Ok(match self {
            ProcessKind::Ou => Box::new(OrnsteinUhlenbeck::new(rate, intensity)?),
            ProcessKind::Cp => Box::new(CoupledProcess::new(rate, intensity)?),
        })
    }
}

/// Below this κΔ the transition's e^{−κΔ} − 1 is summed as a series.
const SERIES_LIMIT: f64 = 0.5;

/// (1 − e^{−y})/y = Σ (−y)ⁿ/(n + 1)! to n = 13: truncation below 10⁻¹⁵ for y < ½.
#[inline(always)]
fn horner(y: f64) -> f64 {
    SERIES.iter().rev().fold(0.0, |acc, &c| c - y * acc)
}

/// 1/(n + 1)! for n = 0 … 13.
const SERIES: [f64; 14] = [
    1.0,
    1.0 / 2.0,
    1.0 / 6.0,
    1.0 / 24.0,
    1.0 / 120.0,
    1.0 / 720.0,
    1.0 / 5040.0,
    1.0 / 40320.0,
    1.0 / 362880.0,
    1.0 / 3628800.0,
    1.0 / 39916800.0,
    1.0 / 479001600.0,
    1.0 / 6227020800.0,
    1.0 / 87178291200.0,
];

/// The exact transition over κΔ = `y` for the rate parameter `rate`: a = e^{−y} and
/// g = (1 − a²)/(2·rate), which is w²(1 − e^{−2κΔ})/(2κ) for the coupled process and equals
/// the simulator's [`crate::process::transition_factors`] to rounding. Both come from one
/// e = e^{−y} − 1 without cancellation: a = 1 + e, 1 − a² = −e(2 + e).
#[inline]
pub fn transition(rate: f64, y: f64) -> Step {
    from_expm1(rate, (-y).exp_m1())
}

#[inline(always)]
fn from_expm1(rate: f64, e: f64) -> Step {
    Step {
        decay: 1.0 + e,
        variance: -e * (2.0 + e) / (2.0 * rate),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steps_are_the_processes_exact_transitions() {
        let (dt, w) = (1e-3, 7.3);
        for (kind, rate, intensity) in [(ProcessKind::Ou, 3.0, 0.2), (ProcessKind::Cp, 0.02, 0.01)]
        {
            let p = kind.process(rate, intensity).unwrap();
            let s = kind.step(rate, w, dt);
            // exact_step(H, w, dt, ξ) = decay·H + σ·spread·ξ.
            let h = 0.04;
            assert!((p.exact_step(h, w, dt, 0.0) - s.decay * h).abs() < 1e-15);
            let spread = p.exact_step(0.0, w, dt, 1.0);
            assert!((spread * spread / (intensity * intensity) / s.variance - 1.0).abs() < 1e-12);
            let v = p.stationary_variance(w).unwrap();
            assert!(
                (v / (intensity * intensity * kind.stationary_variance(rate)) - 1.0).abs() < 1e-12
            );
        }
        // The vectorized steps agree with the single ones, on both sides of the series limit.
        let exposures = [0.0, 1e-7, 1e-3, 0.3, 0.49, 0.51, 3.0];
        let mut steps = Vec::new();
        ProcessKind::Ou.steps(1.0, &exposures, &mut steps);
        for (s, &q) in steps.iter().zip(&exposures) {
            let t = transition(1.0, q);
            assert!((s.decay - t.decay).abs() < 1e-15, "{q}");
            assert!(
                (s.variance / t.variance - 1.0).abs() < 1e-13 || t.variance == 0.0,
                "{q}"
            );
        }
        // A stuck bit freezes the coupled process.
        let s = ProcessKind::Cp.step(0.02, 0.0, dt);
        assert_eq!((s.decay, s.variance), (1.0, 0.0));
    }
}
