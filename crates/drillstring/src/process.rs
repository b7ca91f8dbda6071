//! The stochastic cutting coefficient A₄(t) = a₄ₘ (h + H(t))² of Chapter 4 (Eqs 4.2, 4.12, 4.23)
//! and the scalar processes H that drive it.
//!
//! This module owns the laws of H — the Ornstein–Uhlenbeck process (Eq 4.9) and the coupled
//! process (Eq 4.17) — their parameter constraints (Eqs 4.15, 4.25), their exact transitions at a
//! frozen bit speed and the 15 s pre-simulation that starts H in stationarity (§4.3.2). It does
//! not integrate the drill-string: the system assembles drift and diffusion from [`Process`]
//! and hands them to a scheme in [`crate::sde`].
//!
//! Units: time in s, bit speed w in rad/s, H and h dimensionless, a₄ₘ in N rad.

use crate::lanes::{EXP_SERIES, LaneMask, Lanes, Vector, horner};
use crate::rng::NoiseStream;

/// Mean cutting coefficient a₄ₘ of the Tucker–Wang law used in §4.3 (N rad).
pub const MEAN_CUTTING_COEFFICIENT: f64 = 9.537e6;

/// A parameter outside the range the dissertation requires.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ProcessError {
    /// A process parameter violates Eq. (4.15) or Eq. (4.25).
    #[error(
        "{parameter} = {value} is outside ({lower}, {upper:.4}) = {range} required by Eq. ({equation})"
    )]
    OutOfRange {
        /// Parameter name as in the dissertation (`b1`, `b2`, `nu1`, `nu2`).
        parameter: &'static str,
        /// The rejected value.
        value: f64,
        /// Exclusive lower bound.
        lower: f64,
        /// Exclusive upper bound (may be +∞).
        upper: f64,
        /// The range written symbolically, e.g. `(0, √(2·b1))`.
        range: &'static str,
        /// Equation that imposes the constraint.
        equation: &'static str,
    },
    /// A time step that is not positive and finite.
    #[error("time step dt = {dt} s must be positive and finite")]
    TimeStep {
        /// The rejected step (s).
        dt: f64,
    },
    /// A pre-simulation duration that is negative or not finite.
    #[error("pre-simulation duration = {duration} s must be non-negative and finite")]
    Duration {
        /// The rejected duration (s).
        duration: f64,
    },
    /// A bit speed that is not finite.
    #[error("bit speed w = {bit_speed} rad/s must be finite")]
    BitSpeed {
        /// The rejected bit speed (rad/s).
        bit_speed: f64,
    },
}

/// Checks `lower < value < upper`, rejecting NaN as well.
fn check_open_range(
    parameter: &'static str,
    value: f64,
    (lower, upper): (f64, f64),
    range: &'static str,
    equation: &'static str,
) -> Result<f64, ProcessError> {
    if value > lower && value < upper {
        Ok(value)
    } else {
        Err(ProcessError::OutOfRange {
            parameter,
            value,
            lower,
            upper,
            range,
            equation,
        })
    }
}

/// Coefficients of a process that is linear in H, dH = −κ(w) H dt + σ(w) dW (Itô), at one bit
/// speed w.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearCoefficients {
    /// Mean-reversion rate κ (1/s).
    pub rate: f64,
    /// Noise intensity σ (1/√s).
    pub intensity: f64,
}

/// A scalar process H driven by one Wiener process, whose coefficients may depend on the live
/// bit speed w (rad/s): dH = −κ(w) H dt + σ(w) dW, Itô.
///
/// Both processes of Chapter 4 have this form, and for them the law of H over a step with w
/// frozen is Gaussian and known exactly. An implementation provides its coefficients and a name;
/// drift, diffusion, the exact transition, the stationary variance and the offset h follow.
///
/// Contract: σ(w)²/(2κ(w)) must be the same at every bit speed with κ(w) > 0 (true for Eqs 4.9
/// and 4.17). Otherwise E\[A₄\] = a₄ₘ (Eq 4.3) could not hold with one constant h.
pub trait Process {
    /// Short identifier, used by the configuration and in reports.
    fn name(&self) -> &'static str;

    /// κ(w) and σ(w) at bit speed `bit_speed` (rad/s).
    fn coefficients(&self, bit_speed: f64) -> LinearCoefficients;

    /// Itô drift a(H, w) = −κ(w) H (1/s).
    fn drift(&self, h_value: f64, bit_speed: f64) -> f64 {
        -self.coefficients(bit_speed).rate * h_value
    }

    /// Itô diffusion b(H, w) = σ(w) (1/√s); independent of H for these processes, which is why
    /// an ensemble with the OU process has additive noise.
    fn diffusion(&self, _h_value: f64, bit_speed: f64) -> f64 {
        self.coefficients(bit_speed).intensity
    }

    /// Exact transition over `dt` seconds with w frozen, driven by `xi` ~ N(0, 1):
    /// H⁺ = H e^{−κ dt} + σ √((1 − e^{−2κ dt})/(2κ)) ξ.
    ///
    /// For the coupled process κ = ν₁w², σ = ν₂w, which is the brief's
    /// G⁺ = G e^{−ν₁w²dt} + ν₂w √((1 − e^{−2ν₁w²dt})/(2ν₁w²)) ξ. The variance factor is evaluated
    /// as dt·(−expm1(−2κdt))/(2κdt), which tends to dt without a 0/0 as κ → 0 (bit at rest, where
    /// the coupled process freezes: σ = 0 too); see [`transition_factors`].
    fn exact_step(&self, h_value: f64, bit_speed: f64, dt: f64, xi: f64) -> f64 {
        let LinearCoefficients { rate, intensity } = self.coefficients(bit_speed);
        let (decay, spread) = transition_factors(Lanes::<1>::from(rate), dt);
        h_value * decay.get() + intensity * spread.get() * xi
    }

    /// Stationary variance σ(w)²/(2κ(w)) of H at a constant bit speed (Eqs 4.5, 4.22), or `None`
    /// where the process does not revert (κ(w) ≤ 0, e.g. the coupled process at w = 0).
    fn stationary_variance(&self, bit_speed: f64) -> Option<f64> {
        let c = self.coefficients(bit_speed);
        (c.rate > 0.0).then(|| c.intensity * c.intensity / (2.0 * c.rate))
    }

    /// The offset h of Eq. (4.2), chosen so that E\[(h + H)²\] = h² + E\[H²\] = 1 in stationarity
    /// (Eqs 4.3, 4.13–4.14, 4.24), hence E\[A₄\] = a₄ₘ: h = √(1 − σ²/(2κ)).
    ///
    /// By the trait's contract the stationary variance does not depend on w, so it is taken at
    /// w = 1 rad/s. NaN if the process does not revert there.
    fn h(&self) -> f64 {
        self.stationary_variance(1.0)
            .map_or(f64::NAN, |variance| (1.0 - variance).sqrt())
    }
}

/// Ornstein–Uhlenbeck process, Eq. (4.9): dY = −b₁ Y dt + b₂ dW, Y(0) = 0.
///
/// Its stationary spectrum is the Lorentzian of Eq. (4.4) and its moments are Eq. (4.11):
/// E\[Y\] = 0, E\[Y²\] = b₂²/(2b₁)(1 − e^{−2b₁t}). Defaults b₁ = 1.0 s⁻¹, b₂ = 0.05 s^{−1/2} (§4.3).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrnsteinUhlenbeck {
    b1: f64,
    b2: f64,
}

impl OrnsteinUhlenbeck {
    /// Validates Eq. (4.15): b₁ > 0 and 0 < b₂ < √(2b₁), which makes h² = 1 − b₂²/(2b₁)
    /// positive (Eq 4.14).
    pub fn new(b1: f64, b2: f64) -> Result<OrnsteinUhlenbeck, ProcessError> {
        let b1 = check_open_range("b1", b1, (0.0, f64::INFINITY), "(0, ∞)", "4.15")?;
        let b2 = check_open_range("b2", b2, (0.0, (2.0 * b1).sqrt()), "(0, √(2·b1))", "4.15")?;
        Ok(OrnsteinUhlenbeck { b1, b2 })
    }

    /// Mean-reversion rate b₁ (1/s).
    pub fn b1(&self) -> f64 {
        self.b1
    }

    /// Noise intensity b₂ (1/√s).
    pub fn b2(&self) -> f64 {
        self.b2
    }

    /// E\[Y(t)\] and E\[Y²(t)\] from Y(0) = 0, Eq. (4.11).
    pub fn moments(&self, t: f64) -> (f64, f64) {
        let variance = self.b2 * self.b2 / (2.0 * self.b1) * -(-2.0 * self.b1 * t).exp_m1();
        (0.0, variance)
    }

    /// One-sided power spectral density per Hz of the stationary process at `frequency_hz`:
    /// G(f) = 2·2π·S_P(2πf) = 2 b₂²/(b₁² + (2πf)²) (Eq 4.4).
    ///
    /// Eq. (4.4) is two-sided per rad/s (∫_{−∞}^{∞} S_P dω = b₂²/(2b₁), Eq 4.5). Converting to per
    /// Hz multiplies by 2π; folding negative frequencies onto positive ones multiplies by 2. Then
    /// ∫₀^∞ G df = b₂²/(2b₁), the convention of [`crate::stats::welch_psd`].
    pub fn one_sided_psd(&self, frequency_hz: f64) -> f64 {
        let omega = std::f64::consts::TAU * frequency_hz;
        2.0 * self.b2 * self.b2 / (self.b1 * self.b1 + omega * omega)
    }
}

impl Default for OrnsteinUhlenbeck {
    /// b₁ = 1.0 s⁻¹, b₂ = 0.05 (§4.3).
    fn default() -> Self {
        OrnsteinUhlenbeck { b1: 1.0, b2: 0.05 }
    }
}

impl Process for OrnsteinUhlenbeck {
    fn name(&self) -> &'static str {
        "ou"
    }

    fn coefficients(&self, _bit_speed: f64) -> LinearCoefficients {
        LinearCoefficients {
            rate: self.b1,
            intensity: self.b2,
        }
    }
}

/// The coupled process, Eq. (4.17): dG = −ν₁ w² G dt + ν₂ w dW (Itô), G(0) = 0, with w the live
/// bit speed.
///
/// At w = Ω it is the OU process with b₁ = ν₁Ω², b₂ = ν₂Ω; as the bit sticks it freezes. At any
/// constant w ≠ 0 its stationary variance is ν₂²/(2ν₁) (Eq 4.22). Defaults ν₁ = 0.01 s²/rad²,
/// ν₂ = 0.005 s/rad (§4.3), i.e. the default OU process at Ω = 10 rad/s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoupledProcess {
    nu1: f64,
    nu2: f64,
}

impl CoupledProcess {
    /// Validates Eq. (4.25): ν₁ > 0 and 0 < ν₂ < √(2ν₁).
    pub fn new(nu1: f64, nu2: f64) -> Result<CoupledProcess, ProcessError> {
        let nu1 = check_open_range("nu1", nu1, (0.0, f64::INFINITY), "(0, ∞)", "4.25")?;
        let nu2 = check_open_range(
            "nu2",
            nu2,
            (0.0, (2.0 * nu1).sqrt()),
            "(0, √(2·nu1))",
            "4.25",
        )?;
        Ok(CoupledProcess { nu1, nu2 })
    }

    /// ν₁ (s²/rad²).
    pub fn nu1(&self) -> f64 {
        self.nu1
    }

    /// ν₂ (s/rad).
    pub fn nu2(&self) -> f64 {
        self.nu2
    }
}

impl Default for CoupledProcess {
    /// ν₁ = 0.01 s²/rad², ν₂ = 0.005 s/rad (§4.3).
    fn default() -> Self {
        CoupledProcess {
            nu1: 0.01,
            nu2: 0.005,
        }
    }
}

impl Process for CoupledProcess {
    fn name(&self) -> &'static str {
        "cp"
    }

    fn coefficients(&self, bit_speed: f64) -> LinearCoefficients {
        LinearCoefficients {
            rate: self.nu1 * bit_speed * bit_speed,
            intensity: self.nu2 * bit_speed,
        }
    }
}

/// A process whose coefficients are evaluated on W samples at once (the lock-step Monte Carlo
/// kernel): lane l is [`Process::coefficients`] at lane l's bit speed, bit for bit.
pub trait LaneProcess {
    /// (κ(w), σ(w)) per lane.
    fn coefficients_lanes<const W: usize, V: Vector<W>>(&self, bit_speed: V) -> (V, V);
}

impl LaneProcess for OrnsteinUhlenbeck {
    #[inline(always)]
    fn coefficients_lanes<const W: usize, V: Vector<W>>(&self, _bit_speed: V) -> (V, V) {
        (V::splat(self.b1), V::splat(self.b2))
    }
}

impl LaneProcess for CoupledProcess {
    #[inline(always)]
    fn coefficients_lanes<const W: usize, V: Vector<W>>(&self, bit_speed: V) -> (V, V) {
        // ν₁ w w and ν₂ w in the scalar order: (w ν₁) w = (ν₁ w) w exactly.
        (bit_speed * self.nu1 * bit_speed, bit_speed * self.nu2)
    }
}

/// The cutting coefficient A₄ = a₄ₘ (h + H)² (Eqs 4.2, 4.12, 4.23), in the units of `a4m`
/// (N rad). Non-negative by construction.
pub fn cutting_coefficient(a4m: f64, h: f64, h_value: f64) -> f64 {
    let s = h + h_value;
    a4m * s * s
}

/// The factors of the exact transition over `dt` seconds at rate κ, lane by lane:
/// (e^{−κ dt}, √(dt·(1 − e^{−2κ dt})/(2κ dt))), so that H⁺ = H·decay + σ·spread·ξ.
///
/// The variance factor (1 − e^{−x})/x is continuous at x = 2κ dt = 0 (a bit at rest freezes the
/// coupled process), and both factors use the machine-independent functions of
/// [`crate::lanes`], so an ensemble's numbers do not depend on the platform's math library.
///
/// Where |κ dt| < 2⁻⁷ (every step of an ensemble: κ dt ≈ 10⁻³) both factors are short series:
/// e^{−y} to y⁶ and √((1 − e^{−x})/x) (its own series, x = 2y) to x⁶ times √dt, whose
/// truncations are below 4·10⁻¹⁹; this spares the range reduction of the exponential and the
/// square root. A lane's factors depend on its own rate only.
#[inline(always)]
pub fn transition_factors<const W: usize, V: Vector<W>>(rate: V, dt: f64) -> (V, V) {
    let y = rate * dt;
    let short = (
        horner(-y, &DECAY_SERIES),
        horner(y * 2.0, &SPREAD_SERIES) * dt.sqrt(),
    );
    let small = y.abs().lt(V::splat(SHORT_SERIES_BELOW));
    if small.all() {
        return short;
    }
    let decay = (-y).exp();
    let spread = ((y * 2.0).one_minus_exp_neg_over() * dt).sqrt();
    (
        V::select(small, short.0, decay),
        V::select(small, short.1, spread),
    )
}

/// |κ dt| below which [`transition_factors`] sums its short series.
const SHORT_SERIES_BELOW: f64 = 1.0 / 128.0;

/// e^{−y} = Σ (−y)ᵏ/k!, k = 0..6: the head of the exponential's series.
const DECAY_SERIES: [f64; 7] = {
    let mut head = [0.0; 7];
    let mut k = 0;
    while k < head.len() {
        head[k] = EXP_SERIES[k];
        k += 1;
    }
    head
};

/// √((1 − e⁻ˣ)/x) = 1 − x/4 + 5x²/96 − x³/128 + 79x⁴/92160 − 3x⁵/40960 + 71x⁶/12386304 − …,
/// the square root of Σ (−x)ᵏ/(k + 1)! as a power series (g² = f term by term).
const SPREAD_SERIES: [f64; 7] = [
    1.0,
    -1.0 / 4.0,
    5.0 / 96.0,
    -1.0 / 128.0,
    79.0 / 92160.0,
    -3.0 / 40960.0,
    71.0 / 12_386_304.0,
];

/// Pre-simulates H from H = 0 for `duration` seconds at the constant bit speed `bit_speed`
/// (rad/s), so that the stochastic run starts from a (nearly) stationary H (§4.3.2 uses 15 s at
/// w = Ω; Appendix E).
///
/// Uses [`Process::exact_step`], which is exact at any step: `dt` only sets how the normals of
/// `stream` are consumed (one per step, plus one for a final partial step when `duration` is not
/// a multiple of `dt`).
pub fn presimulate<P: Process + ?Sized>(
    process: &P,
    bit_speed: f64,
    duration: f64,
    dt: f64,
    stream: &mut NoiseStream,
) -> Result<f64, ProcessError> {
    if !(dt > 0.0 && dt.is_finite()) {
        return Err(ProcessError::TimeStep { dt });
    }
    if !(duration >= 0.0 && duration.is_finite()) {
        return Err(ProcessError::Duration { duration });
    }
    if !bit_speed.is_finite() {
        return Err(ProcessError::BitSpeed { bit_speed });
    }
    let full_steps = (duration / dt).floor();
    let mut h_value = 0.0;
    for _ in 0..full_steps as u64 {
        h_value = process.exact_step(h_value, bit_speed, dt, stream.next_normal());
    }
    let remainder = duration - full_steps * dt;
    if remainder > 0.0 {
        h_value = process.exact_step(h_value, bit_speed, remainder, stream.next_normal());
    }
    Ok(h_value)
}

#[cfg(test)]
mod tests {
    use super::*;

    const SEED: u64 = 4_2017;
    const PATHS: u64 = 10_000;

    /// Ensemble of exact-step paths from H = 0, observed at the given step counts.
    fn ensemble<P: Process>(
        process: &P,
        bit_speed: f64,
        dt: f64,
        observe_at: &[usize],
    ) -> Vec<Vec<f64>> {
        let mut values = vec![Vec::with_capacity(PATHS as usize); observe_at.len()];
        for path in 0..PATHS {
            let mut stream = NoiseStream::new(SEED, path, 0);
            let mut h_value = 0.0;
            let mut next = 0;
            for step in 1..=*observe_at.last().unwrap_or(&0) {
                h_value = process.exact_step(h_value, bit_speed, dt, stream.next_normal());
                if step == observe_at[next] {
                    values[next].push(h_value);
                    next += 1;
                }
            }
        }
        values
    }

    fn mean_var(x: &[f64]) -> (f64, f64) {
        let n = x.len() as f64;
        let mean = x.iter().sum::<f64>() / n;
        (
            mean,
            x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0),
        )
    }

    #[test]
    fn ou_second_moment_reaches_stationary_value_after_3_s() {
        let ou = OrnsteinUhlenbeck::default();
        let y = &ensemble(&ou, 10.0, 0.01, &[300])[0];
        let second = y.iter().map(|v| v * v).sum::<f64>() / y.len() as f64;
        let target = 0.05f64.powi(2) / 2.0;
        assert!((second / target - 1.0).abs() < 0.03, "E[Y²] = {second}");
    }

    #[test]
    fn ou_moments_follow_eq_4_11_at_several_times() {
        let ou = OrnsteinUhlenbeck::new(1.0, 0.05).expect("valid parameters");
        let dt = 0.01;
        let steps = [25, 50, 100, 200, 300];
        for (values, &n) in ensemble(&ou, 0.0, dt, &steps).iter().zip(&steps) {
            let (mean, var) = mean_var(values);
            let (exact_mean, exact_var) = ou.moments(n as f64 * dt);
            let m = PATHS as f64;
            // 4 standard errors of the sample mean and of the sample variance of a Gaussian.
            assert!(
                (mean - exact_mean).abs() < 4.0 * (exact_var / m).sqrt(),
                "t = {n}: {mean}"
            );
            assert!(
                (var - exact_var).abs() < 4.0 * exact_var * (2.0 / m).sqrt(),
                "t = {n}: {var} vs {exact_var}"
            );
        }
    }

    #[test]
    fn h_makes_mean_cutting_coefficient_equal_a4m_analytically() {
        let processes: [&dyn Process; 4] = [
            &OrnsteinUhlenbeck::default(),
            &OrnsteinUhlenbeck::new(0.5, 0.9).expect("valid"),
            &CoupledProcess::default(),
            &CoupledProcess::new(0.02, 0.15).expect("valid"),
        ];
        for p in processes {
            let v = p.stationary_variance(10.0).expect("reverting at 10 rad/s");
            // E[(h + H)²] = h² + 2h·E[H] + E[H²] with E[H] = 0 (Eq 4.13).
            assert!((p.h().powi(2) + v - 1.0).abs() < 1e-15, "{}", p.name());
        }
        let ou = OrnsteinUhlenbeck::default();
        assert_eq!(ou.h(), (1.0 - 0.05f64.powi(2) / 2.0).sqrt());
        let cp = CoupledProcess::default();
        assert!((cp.h() - (1.0 - 0.005f64.powi(2) / 0.02).sqrt()).abs() < 1e-16);
    }

    #[test]
    fn mean_cutting_coefficient_is_a4m_in_stationarity() {
        let processes: [&dyn Process; 2] =
            [&OrnsteinUhlenbeck::default(), &CoupledProcess::default()];
        for p in processes {
            let mut sum = 0.0;
            for path in 0..PATHS {
                let mut stream = NoiseStream::new(SEED, path, 1);
                let h_value = presimulate(p, 10.0, 15.0, 5e-3, &mut stream).expect("valid");
                sum += cutting_coefficient(MEAN_CUTTING_COEFFICIENT, p.h(), h_value);
            }
            let ratio = sum / PATHS as f64 / MEAN_CUTTING_COEFFICIENT;
            assert!(
                (ratio - 1.0).abs() < 0.005,
                "{}: E[A4]/a4m = {ratio}",
                p.name()
            );
        }
    }

    #[test]
    fn coupled_process_at_constant_speed_has_speed_independent_variance() {
        let cp = CoupledProcess::default();
        let target = 0.005f64.powi(2) / (2.0 * 0.01);
        for w in [2.0, 4.0, 10.0, 25.0] {
            let v = cp.stationary_variance(w).expect("w ≠ 0");
            assert!((v / target - 1.0).abs() < 1e-14);
        }
        assert_eq!(cp.stationary_variance(0.0), None);
        // Statistically at w = 4 rad/s, where κ = 0.16 s⁻¹: 100 s is 32 relaxation times.
        let g = &ensemble(&cp, 4.0, 0.05, &[2000])[0];
        let (_, var) = mean_var(g);
        assert!(
            (var - target).abs() < 4.0 * target * (2.0 / PATHS as f64).sqrt(),
            "{var}"
        );
    }

    #[test]
    fn the_short_series_of_the_transition_agree_with_the_exponential_to_an_ulp() {
        let dt = 5e-4;
        for i in 0..=4096 {
            // κ dt over (−2⁻⁷, 2⁻⁷), both signs, ending just inside the bound.
            let y = (f64::from(i) / 4096.0 * 2.0 - 1.0) * (SHORT_SERIES_BELOW * (1.0 - 1e-12));
            let rate = y / dt;
            let (decay, spread) = transition_factors(Lanes::<1>::from(rate), dt);
            let exact_decay = (-rate * dt).exp();
            let x = 2.0 * rate * dt;
            let exact_spread = if x == 0.0 {
                dt.sqrt()
            } else {
                (-(-x).exp_m1() / x * dt).sqrt()
            };
            for (got, want) in [(decay.get(), exact_decay), (spread.get(), exact_spread)] {
                assert!(
                    (got - want).abs() <= 2.0 * f64::EPSILON * want,
                    "y = {y:e}: {got:e} against {want:e}"
                );
            }
        }
        // Lanes on either side of the bound take their own branch, as they would alone.
        let rates = Lanes([1e-3 / dt, 0.5 / dt, 2e-3 / dt, 3.0 / dt]);
        let (decay, spread) = transition_factors(rates, dt);
        for l in 0..4 {
            let (d, s) = transition_factors(Lanes::<1>::from(rates.0[l]), dt);
            assert_eq!(
                (decay.0[l].to_bits(), spread.0[l].to_bits()),
                (d.get().to_bits(), s.get().to_bits())
            );
        }
    }

    #[test]
    fn exact_step_has_no_zero_over_zero_when_bit_stops() {
        let cp = CoupledProcess::default();
        assert_eq!(cp.exact_step(0.3, 0.0, 5e-4, 1.7), 0.3);
        let tiny = cp.exact_step(0.3, 1e-200, 5e-4, 1.7);
        assert!(tiny.is_finite() && (tiny - 0.3).abs() < 1e-190);
        // Small κ·dt: the variance factor tends to dt (Brownian limit).
        let ou = OrnsteinUhlenbeck::new(1e-12, 1e-7).expect("valid");
        let step = ou.exact_step(0.0, 0.0, 1e-3, 1.0);
        assert!((step / (1e-7 * 1e-3f64.sqrt()) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn invalid_parameters_are_rejected_with_the_documented_message() {
        let err = OrnsteinUhlenbeck::new(1.0, 1.5).expect_err("b2 too large");
        assert_eq!(
            err.to_string(),
            "b2 = 1.5 is outside (0, 1.4142) = (0, √(2·b1)) required by Eq. (4.15)"
        );
        assert!(matches!(
            OrnsteinUhlenbeck::new(-1.0, 0.05),
            Err(ProcessError::OutOfRange {
                parameter: "b1",
                value: -1.0,
                ..
            })
        ));
        assert!(OrnsteinUhlenbeck::new(f64::NAN, 0.05).is_err());
        assert!(OrnsteinUhlenbeck::new(1.0, 0.0).is_err());
        assert!(matches!(
            CoupledProcess::new(0.01, 0.2),
            Err(ProcessError::OutOfRange {
                parameter: "nu2",
                value: 0.2,
                equation: "4.25",
                ..
            })
        ));
        assert!(matches!(
            CoupledProcess::new(0.0, 0.005),
            Err(ProcessError::OutOfRange {
                parameter: "nu1",
                ..
            })
        ));
        let mut s = NoiseStream::new(0, 0, 0);
        let ou = OrnsteinUhlenbeck::default();
        assert_eq!(
            presimulate(&ou, 10.0, 15.0, 0.0, &mut s),
            Err(ProcessError::TimeStep { dt: 0.0 })
        );
        assert_eq!(
            presimulate(&ou, 10.0, -1.0, 1e-3, &mut s),
            Err(ProcessError::Duration { duration: -1.0 })
        );
    }
}
