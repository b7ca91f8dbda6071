//! Maximum-likelihood estimates of a process's parameters from an [`Observation`], with
//! standard errors from the observed information and 95 % intervals.
//!
//! **Parameters.** The rate (b₁ or ν₁), the intensity σ (b₂ or ν₂), the mean μ of √Y and the
//! standard deviation s of white torque noise (N m); see the module docs of [`super`] for the
//! model. The likelihood is exact (the Kalman filter of [`super::kalman`]).
//!
//! **Search.** μ and σ² are concentrated out exactly, so the search is over two coordinates:
//! x₀ = ln κ with κ = b₁ (OU) or ν₁⟨w²⟩ (CP, ⟨w²⟩ the mean square bit speed of the observed
//! samples, so that κ is a rate in 1/s for both), and x₁ = ln λ', where λ' = s²ρ̄/(σ² ḡ) is
//! the measurement-noise variance over the process variance added per fit interval (ḡ = Δ or
//! ⟨w²⟩Δ). A 5 × 5 grid over κ ∈ [1/T, 1/(2Δ)] and λ' ∈ [e⁻¹², e⁸] gives the start of
//! Newton's method on the profile deviance inside the box κ ∈ [10⁻³/T, 10³/Δ],
//! λ' ∈ [e⁻³⁰, e³⁰] (derivatives by central differences, the nine points of a stencil filtered
//! together by [`super::kalman::filter_lanes`]), with Nelder–Mead (argmin) where Newton's
//! method fails (a Hessian that is not positive definite far from the maximum).
//!
//! **Uncertainty.** The observed information is the Hessian of −ln L at the maximum in
//! (ln κ, ln λ, μ, ln σ²): the (ln κ, ln λ) block by central differences of the likelihood
//! (step 2·10⁻³), the μ and σ² derivatives analytically from the same filter passes. Its
//! inverse, carried to (rate, σ, μ, s) by the Jacobian of the change of variables (exact at the
//! maximum, where the gradient vanishes), gives the standard errors. The 95 % intervals of σ
//! and s are Wald intervals on their logarithm, exp(ln θ̂ ± 1.96 se/θ̂), which stay positive;
//! μ's and the rate's are θ̂ ± 1.96 se. A coordinate that ends on its bound (no noise at all,
//! for instance) is held there: its standard error is NaN.
//!
//! **Bias of the rate.** The maximum-likelihood rate of a mean-reverting process observed over
//! a few correlation times is biased upward by about 4/T (T the record's length): 100 % for
//! b₁ = 1 s⁻¹ over 4 s, 10 % over 40 s (measured by the tests). The reported rate is corrected
//! by the first-order bias of Marriott & Pope (1954) for the AR(1) root with an unknown mean,
//! E[φ̂] − φ ≈ −(1 + 3φ)/n, carried to the rate κ = −ln φ/Δ with the second-order term of the
//! logarithm (Tang & Chen 2009; Yu 2012, J. Econometrics 169):
//!
//! ```text
//! bias(κ̂) ≈ [ (1 + 3φ)/φ + (1 − φ²)/(2φ²) ] / T,   φ = e^{−κ̂Δ}    (→ 4/T as κΔ → 0)
//! ```
//!
//! For the coupled process the same holds in the time τ = ∫w² dt, in which Eq (4.17) is an
//! Ornstein–Uhlenbeck process of rate ν₁ (dG = −ν₁ G dτ + ν₂ dW_τ): T is ∫w² dt over the window
//! and φ = e^{−ν̂₁⟨w²⟩Δ}. The correction leaves a window of only a few correlation times with a
//! skewed estimate whose Wald interval covers less than 95 % (89 % at b₁T = 4): the parametric
//! bootstrap ([`super::bootstrap`]) gives intervals from the estimator's simulated distribution.

use super::kalman::{Innovation, Series, Step, Sums, filter, filter_lanes, smooth};
use super::model::ProcessKind;
use super::observation::Observation;
use argmin::core::{CostFunction, Error as ArgminError, Executor, State};
use argmin::solver::neldermead::NelderMead;
use nalgebra::{DMatrix, Matrix4};

/// Parameters estimated per process: rate, intensity, mean and noise.
pub const PARAMETERS: usize = 4;
/// The standard normal's 97.5 % quantile.
pub const Z_975: f64 = 1.959_963_984_540_054;
/// Central-difference step of the information in the log coordinates.
const HESSIAN_STEP: f64 = 2e-3;
/// Box of x₁ = ln λ'.
const NOISE_BOUNDS: (f64, f64) = (-30.0, 30.0);

/// One parameter's estimate.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Estimate {
    /// The estimate: the maximum-likelihood value (bias-corrected for the rate, [`Fit::rate`]).
    pub estimate: f64,
    /// Its standard error from the observed information (NaN when held on a bound).
    pub std_error: f64,
    /// The 95 % interval.
    pub ci95: (f64, f64),
}

impl Estimate {
    /// A positive parameter: interval exp(ln θ̂ ± 1.96 se/θ̂).
    fn positive(estimate: f64, std_error: f64) -> Estimate {
        let spread = (Z_975 * std_error / estimate).exp();
        Estimate {
            estimate,
            std_error,
            ci95: (estimate / spread, estimate * spread),
        }
    }

    /// A real parameter: interval θ̂ ± 1.96 se.
    fn real(estimate: f64, std_error: f64) -> Estimate {
        Estimate {
            estimate,
            std_error,
            ci95: (estimate - Z_975 * std_error, estimate + Z_975 * std_error),
        }
    }
}

/// A fitted process.
#[derive(Debug, Clone, PartialEq)]
pub struct Fit {
    /// Which process.
    pub process: ProcessKind,
    /// b₁ (1/s) or ν₁ (s²/rad²): the maximum-likelihood value less its first-order bias
    /// ([`rate_bias`]), with the standard error of the maximum-likelihood value and the Wald
    /// interval around the corrected value.
    pub rate: Estimate,
    /// The maximum-likelihood value of the rate, before the bias correction.
    pub rate_mle: f64,
    /// The first-order bias subtracted from it (NaN where the correction does not apply,
    /// [`rate_bias`]; then the rate is the maximum-likelihood value).
    pub rate_bias: f64,
    /// b₂ (1/√s) or ν₂ (s/rad).
    pub intensity: Estimate,
    /// μ, the mean of √Y (h of Eq 4.2 when the law's coefficients are right).
    pub mean: Estimate,
    /// s, the standard deviation of white noise on the torque, N m.
    pub noise: Estimate,
    /// Covariance of (rate, intensity, mean, noise).
    pub covariance: [[f64; PARAMETERS]; PARAMETERS],
    /// ln L at the maximum.
    pub log_likelihood: f64,
    /// Observed samples.
    pub observed: usize,
    /// Likelihood evaluations (filter passes) spent.
    pub evaluations: usize,
    /// The optimizer's coordinates at the maximum, (ln κ, ln λ').
    pub coordinates: [f64; 2],
    /// Which coordinate ended on its bound, if one did: "rate" or "noise".
    pub at_bound: Option<&'static str>,
}

impl Fit {
    /// Akaike's information criterion −2 ln L + 2k.
    pub fn aic(&self) -> f64 {
        -2.0 * self.log_likelihood + 2.0 * PARAMETERS as f64
    }

    /// The Bayesian (Schwarz) information criterion −2 ln L + k ln n.
    pub fn bic(&self) -> f64 {
        -2.0 * self.log_likelihood + PARAMETERS as f64 * (self.observed as f64).ln()
    }

    /// h = √(1 − σ²/(2·rate)) of Eqs (4.14)/(4.24) for the estimated rate and intensity, or
    /// NaN where they violate Eq (4.15)/(4.25) (then no h makes E\[Y\] = 1).
    pub fn implied_h(&self) -> f64 {
        let v =
            self.intensity.estimate.powi(2) * self.process.stationary_variance(self.rate.estimate);
        if v < 1.0 { (1.0 - v).sqrt() } else { f64::NAN }
    }

    /// Whether the estimates satisfy Eq (4.15) (OU) or Eq (4.25) (CP); the error says which.
    pub fn constraint(&self) -> Result<(), crate::process::ProcessError> {
        self.process
            .process(self.rate.estimate, self.intensity.estimate)
            .map(|_| ())
    }
}

/// The likelihood of one process on one observation, in the search's coordinates.
#[derive(Debug, Clone)]
pub struct Likelihood<'a> {
    obs: &'a Observation,
    kind: ProcessKind,
    uniform_interval: Option<f64>,
    exposures: Vec<f64>,
    rate_scale: f64,
    noise_scale: f64,
}

impl<'a> Likelihood<'a> {
    /// The likelihood of `kind` on `obs`.
    pub fn new(obs: &'a Observation, kind: ProcessKind) -> Self {
        let dt = obs.sampling_interval();
        let uniform = obs
            .time
            .windows(2)
            .all(|t| ((t[1] - t[0]) / dt - 1.0).abs() < 1e-6);
        let rate_scale = match kind {
            ProcessKind::Ou => 1.0,
            ProcessKind::Cp => obs.mean_square_bit_speed(),
        };
        Likelihood {
            obs,
            kind,
            uniform_interval: uniform.then_some(dt),
            exposures: obs
                .time
                .windows(2)
                .zip(&obs.bit_speed)
                .map(|(t, &w)| kind.exposure(w, t[1] - t[0]))
                .collect(),
            rate_scale,
            noise_scale: rate_scale * obs.fit_interval() / obs.mean_noise_weight(),
        }
    }

    /// The process's rate parameter (b₁ or ν₁) at x₀ = ln κ.
    pub fn rate(&self, x0: f64) -> f64 {
        x0.exp() / self.rate_scale
    }

    /// x₀ = ln κ of a rate parameter.
    pub fn rate_coordinate(&self, rate: f64) -> f64 {
        (rate * self.rate_scale).ln()
    }

    /// The noise ratio λ = s²/σ² at x₁ = ln λ'.
    pub fn noise_ratio(&self, x1: f64) -> f64 {
        x1.exp() * self.noise_scale
    }

    /// The box of (x₀, x₁).
    pub fn bounds(&self) -> [(f64, f64); 2] {
        let t = self.obs.duration();
        let dt = self.obs.fit_interval();
        [((1e-3 / t).ln(), (1e3 / dt).ln()), NOISE_BOUNDS]
    }

    fn series(&self, x: [f64; 2]) -> Series<'a> {
        Series {
            z: &self.obs.root_factor,
            weight: &self.obs.noise_weight,
            observed: &self.obs.observed,
            initial_variance: self.kind.stationary_variance(self.rate(x[0])),
            noise_ratio: self.noise_ratio(x[1]),
        }
    }

    /// One filter pass at (x₀, x₁); `each` sees every observed sample's innovation.
    pub fn pass(&self, x: [f64; 2], each: impl FnMut(usize, Innovation)) -> Sums {
        let series = self.series(x);
        let rate = self.rate(x[0]);
        match (self.kind, self.uniform_interval) {
            (ProcessKind::Ou, Some(dt)) => {
                let s = self.kind.step(rate, 0.0, dt);
                filter(&series, |_| s, each)
            }
            _ => {
                let mut steps = Vec::new();
                self.kind.steps(rate, &self.exposures, &mut steps);
                filter(&series, |k| steps[k], each)
            }
        }
    }

    /// The sums at the nine points (x₀ + ih, x₁ + jh), i, j ∈ {−1, 0, 1}, h = [`HESSIAN_STEP`],
    /// in one lane-parallel pass (lane 3(i + 1) + (j + 1)).
    fn stencil_passes(&self, x: [f64; 2]) -> [Sums; 9] {
        let h = HESSIAN_STEP;
        let rates: [f64; 3] = std::array::from_fn(|i| self.rate(x[0] + h * (i as f64 - 1.0)));
        let initial = std::array::from_fn(|l| self.kind.stationary_variance(rates[l / 3]));
        let ratios = std::array::from_fn(|l| self.noise_ratio(x[1] + h * ((l % 3) as f64 - 1.0)));
        let series = self.series(x);
        match (self.kind, self.uniform_interval) {
            // A constant step lets each single pass take the filter's steady-state runs, which
            // are faster than nine lanes in step.
            (ProcessKind::Ou, Some(_)) => std::array::from_fn(|l| {
                let (i, j) = ((l / 3) as f64 - 1.0, (l % 3) as f64 - 1.0);
                self.pass([x[0] + h * i, x[1] + h * j], |_, _| {})
            }),
            _ => {
                let steps: [Vec<Step>; 3] = rates.map(|r| {
                    let mut out = Vec::new();
                    self.kind.steps(r, &self.exposures, &mut out);
                    out
                });
                filter_lanes(&series, initial, ratios, |l, k| steps[l / 3][k])
            }
        }
    }

    /// −2 ln L profiled over μ and σ² at (x₀, x₁).
    pub fn profile_deviance(&self, x: [f64; 2]) -> f64 {
        self.pass(x, |_, _| {}).profile_deviance()
    }

    /// The smoothed H_k and its variance at every sample, for the fitted `fit`.
    pub fn smoothed(&self, fit: &Fit) -> (Vec<f64>, Vec<f64>) {
        let x = fit.coordinates;
        let mut steps = Vec::new();
        self.kind
            .steps(self.rate(x[0]), &self.exposures, &mut steps);
        let scale = fit.intensity.estimate.powi(2);
        smooth(&self.series(x), |k| steps[k], fit.mean.estimate, scale)
    }
}

struct Search<'a, 'b> {
    likelihood: &'b Likelihood<'a>,
    bounds: [(f64, f64); 2],
    evaluations: &'b std::cell::Cell<usize>,
}

impl CostFunction for Search<'_, '_> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, x: &Vec<f64>) -> Result<f64, ArgminError> {
        let clamped = [
            x[0].clamp(self.bounds[0].0, self.bounds[0].1),
            x[1].clamp(self.bounds[1].0, self.bounds[1].1),
        ];
        let outside = (x[0] - clamped[0]).powi(2) + (x[1] - clamped[1]).powi(2);
        self.evaluations.set(self.evaluations.get() + 1);
        let d = self.likelihood.profile_deviance(clamped);
        Ok(if d.is_finite() {
            d + 100.0 * outside
        } else {
            f64::MAX
        })
    }
}

/// Fits `kind` to `obs` by maximum likelihood (module docs).
pub fn fit(obs: &Observation, kind: ProcessKind) -> Fit {
    let likelihood = Likelihood::new(obs, kind);
    let t = obs.duration();
    let dt = obs.fit_interval();
    let (k_lo, k_hi) = ((1.0 / t).ln(), (0.5 / dt).ln().max((1.0 / t).ln() + 1.0));
    let mut start = [k_lo, -12.0];
    let mut best = f64::INFINITY;
    for i in 0..5 {
        for j in 0..5 {
            let x = [
                k_lo + (k_hi - k_lo) * i as f64 / 4.0,
                -12.0 + 5.0 * j as f64,
            ];
            let d = likelihood.profile_deviance(x);
            if d < best {
                best = d;
                start = x;
            }
        }
    }
    newton(&likelihood, kind, start, 25)
        .unwrap_or_else(|spent| search(&likelihood, kind, start, spent))
}

/// Fits `kind` to `obs` from `start`, the coordinates of an earlier fit to a similar record
/// (the record a bootstrap record was simulated from), without the grid.
pub fn fit_from(obs: &Observation, kind: ProcessKind, start: [f64; 2]) -> Fit {
    let likelihood = Likelihood::new(obs, kind);
    newton(&likelihood, kind, start, 0)
        .unwrap_or_else(|spent| search(&likelihood, kind, start, spent))
}

/// The filter's sums at x and its eight neighbours ±h (h = [`HESSIAN_STEP`]) in each
/// coordinate: `sums[i + 1][j + 1]` is at (x₀ + ih, x₁ + jh).
struct Stencil {
    centre: [f64; 2],
    sums: [[Sums; 3]; 3],
}

impl Stencil {
    fn new(likelihood: &Likelihood<'_>, x: [f64; 2]) -> Self {
        let lanes = likelihood.stencil_passes(x);
        let sums = std::array::from_fn(|i| std::array::from_fn(|j| lanes[3 * i + j]));
        Stencil { centre: x, sums }
    }

    fn at(&self, i: i32, j: i32) -> &Sums {
        &self.sums[(i + 1) as usize][(j + 1) as usize]
    }

    /// The Newton step on the profile deviance, or `None` where its Hessian is not positive
    /// definite.
    fn newton_step(&self) -> Option<[f64; 2]> {
        let h = HESSIAN_STEP;
        let d = |i, j| self.at(i, j).profile_deviance();
        let f0 = d(0, 0);
        let g = [
            (d(1, 0) - d(-1, 0)) / (2.0 * h),
            (d(0, 1) - d(0, -1)) / (2.0 * h),
        ];
        let h00 = (d(1, 0) - 2.0 * f0 + d(-1, 0)) / (h * h);
        let h11 = (d(0, 1) - 2.0 * f0 + d(0, -1)) / (h * h);
        let h01 = (d(1, 1) - d(1, -1) - d(-1, 1) + d(-1, -1)) / (4.0 * h * h);
        let det = h00 * h11 - h01 * h01;
        (h00 > 0.0 && det > 0.0).then(|| {
            [
                -(h11 * g[0] - h01 * g[1]) / det,
                -(h00 * g[1] - h01 * g[0]) / det,
            ]
        })
    }
}

/// Newton's method on the profile deviance in (ln κ, ln λ') from `start`, derivatives by the
/// central differences of a [`Stencil`], each step halved until the deviance falls. Converged
/// when a step is below 10⁻³ in both log coordinates; the last stencil then gives the
/// information. `Err` (with the passes spent) where a Hessian is not positive definite, a step
/// does not lower the deviance, or ten iterations do not converge. The centre of the last
/// stencil is then within 10⁻³ of the maximum in the log coordinates (0.1 % of the rate, a
/// small fraction of its standard error).
fn newton(
    likelihood: &Likelihood<'_>,
    kind: ProcessKind,
    start: [f64; 2],
    spent: usize,
) -> Result<Fit, usize> {
    let bounds = likelihood.bounds();
    let mut x = start;
    let mut spent = spent;
    for _ in 0..10 {
        let stencil = Stencil::new(likelihood, x);
        spent += 9;
        let Some(mut step) = stencil.newton_step() else {
            return Err(spent);
        };
        if step[0].abs().max(step[1].abs()) < 1e-3 {
            return Ok(finish(likelihood, kind, stencil, spent));
        }
        let f0 = stencil.at(0, 0).profile_deviance();
        let mut accepted = false;
        for _ in 0..6 {
            let next = [
                (x[0] + step[0]).clamp(bounds[0].0, bounds[0].1),
                (x[1] + step[1]).clamp(bounds[1].0, bounds[1].1),
            ];
            spent += 1;
            if likelihood.profile_deviance(next) <= f0 {
                x = next;
                accepted = true;
                break;
            }
            step = [0.5 * step[0], 0.5 * step[1]];
        }
        if !accepted {
            return Err(spent);
        }
    }
    Err(spent)
}

/// Nelder–Mead (argmin) from `start`, for records where Newton's method fails.
fn search(likelihood: &Likelihood<'_>, kind: ProcessKind, start: [f64; 2], spent: usize) -> Fit {
    let bounds = likelihood.bounds();
    let evaluations = std::cell::Cell::new(spent);
    let simplex = vec![
        start.to_vec(),
        vec![start[0] + 0.7, start[1]],
        vec![start[0], start[1] + 1.5],
    ];
    let cost = Search {
        likelihood,
        bounds,
        evaluations: &evaluations,
    };
    let x = match NelderMead::new(simplex).with_sd_tolerance(1e-6) {
        Ok(solver) => Executor::new(cost, solver)
            .configure(|state| state.max_iters(400))
            .run()
            .ok()
            .and_then(|r| r.state().get_best_param().cloned())
            .map_or(start, |p| [p[0], p[1]]),
        Err(_) => start,
    };
    let x = [
        x[0].clamp(bounds[0].0, bounds[0].1),
        x[1].clamp(bounds[1].0, bounds[1].1),
    ];
    finish(
        likelihood,
        kind,
        Stencil::new(likelihood, x),
        evaluations.get() + 9,
    )
}

/// The estimates, their information and intervals at the maximizer, the centre of `stencil`.
fn finish(
    likelihood: &Likelihood<'_>,
    kind: ProcessKind,
    stencil: Stencil,
    evaluations: usize,
) -> Fit {
    let bounds = likelihood.bounds();
    let h = HESSIAN_STEP;
    let x = stencil.centre;
    let sums = |i: i32, j: i32| *stencil.at(i, j);
    let centre = sums(0, 0);
    let mean = centre.mean();
    let scale = centre.scale(mean);
    let n = centre.observed as f64;
    let f = |s: &Sums| s.deviance(mean, scale);
    let g_mean = |s: &Sums| (2.0 * mean * s.uu - 2.0 * s.vu) / scale;
    let g_scale = |s: &Sums| n - s.quadratic(mean) / scale;
    let (p0, m0, p1, m1) = (sums(1, 0), sums(-1, 0), sums(0, 1), sums(0, -1));
    let (pp, pm, mp, mm) = (sums(1, 1), sums(1, -1), sums(-1, 1), sums(-1, -1));
    let f0 = f(&centre);
    // Hessian of −2 ln L in φ = (ln κ, ln λ, μ, ln σ²).
    let mut hess = Matrix4::<f64>::zeros();
    hess[(0, 0)] = (f(&p0) - 2.0 * f0 + f(&m0)) / (h * h);
    hess[(1, 1)] = (f(&p1) - 2.0 * f0 + f(&m1)) / (h * h);
    hess[(0, 1)] = (f(&pp) - f(&pm) - f(&mp) + f(&mm)) / (4.0 * h * h);
    hess[(0, 2)] = (g_mean(&p0) - g_mean(&m0)) / (2.0 * h);
    hess[(1, 2)] = (g_mean(&p1) - g_mean(&m1)) / (2.0 * h);
    hess[(0, 3)] = (g_scale(&p0) - g_scale(&m0)) / (2.0 * h);
    hess[(1, 3)] = (g_scale(&p1) - g_scale(&m1)) / (2.0 * h);
    hess[(2, 2)] = 2.0 * centre.uu / scale;
    hess[(3, 3)] = centre.quadratic(mean) / scale;
    hess[(2, 3)] = -g_mean(&centre);
    for r in 0..4 {
        for c in 0..r {
            hess[(r, c)] = hess[(c, r)];
        }
    }
    let on_bound = |i: usize| x[i] <= bounds[i].0 + 1e-6 || x[i] >= bounds[i].1 - 1e-6;
    let at_bound = if on_bound(0) {
        Some("rate")
    } else if on_bound(1) {
        Some("noise")
    } else {
        None
    };
    let free: Vec<usize> = (0..4).filter(|&i| i >= 2 || !on_bound(i)).collect();
    // Information of ln L is half the Hessian of −2 ln L.
    let info = DMatrix::from_fn(free.len(), free.len(), |r, c| {
        0.5 * hess[(free[r], free[c])]
    });
    let inverse = info.clone().cholesky().map(|c| c.inverse());
    let mut cov_phi = Matrix4::<f64>::from_element(f64::NAN);
    if let Some(inv) = inverse {
        for (r, &i) in free.iter().enumerate() {
            for (c, &j) in free.iter().enumerate() {
                cov_phi[(i, j)] = inv[(r, c)];
            }
        }
    }
    let rate = likelihood.rate(x[0]);
    let intensity = scale.sqrt();
    let noise = (likelihood.noise_ratio(x[1]) * scale).sqrt();
    // Rows: (rate, σ, μ, s); columns: (ln κ, ln λ, μ, ln σ²).
    let mut jac = Matrix4::<f64>::zeros();
    jac[(0, 0)] = rate;
    jac[(1, 3)] = 0.5 * intensity;
    jac[(2, 2)] = 1.0;
    jac[(3, 1)] = 0.5 * noise;
    jac[(3, 3)] = 0.5 * noise;
    let mut covariance = [[f64::NAN; PARAMETERS]; PARAMETERS];
    for r in 0..4 {
        for c in 0..4 {
            let mut v = 0.0;
            for a in 0..4 {
                for b in 0..4 {
                    if jac[(r, a)] != 0.0 && jac[(c, b)] != 0.0 {
                        v += jac[(r, a)] * cov_phi[(a, b)] * jac[(c, b)];
                    }
                }
            }
            covariance[r][c] = v;
        }
    }
    let se = |i: usize| covariance[i][i].sqrt();
    let bias = rate_bias(likelihood.obs, kind, rate);
    Fit {
        process: kind,
        rate: Estimate::real(if bias.is_finite() { rate - bias } else { rate }, se(0)),
        rate_mle: rate,
        rate_bias: bias,
        intensity: Estimate::positive(intensity, se(1)),
        mean: Estimate::real(mean, se(2)),
        noise: Estimate::positive(noise, se(3)),
        covariance,
        log_likelihood: -0.5 * f0,
        observed: centre.observed,
        evaluations,
        coordinates: x,
        at_bound,
    }
}

/// The length of the record in the process's own time: T (s) for the OU process, ∫w² dt
/// (rad²/s) for the coupled process, whose time change τ = ∫w² dt makes it an OU process of
/// rate ν₁.
pub fn rate_bias_time(obs: &Observation, kind: ProcessKind) -> f64 {
    match kind {
        ProcessKind::Ou => obs.duration(),
        ProcessKind::Cp => obs
            .time
            .windows(2)
            .zip(&obs.bit_speed)
            .map(|(t, w)| w * w * (t[1] - t[0]))
            .sum(),
    }
}

/// The first-order bias of the maximum-likelihood rate `rate` (b₁ or ν₁) on `obs` (module
/// docs): [(1 + 3φ)/φ + (1 − φ²)/(2φ²)]/T with T from [`rate_bias_time`] and φ the root per
/// fit interval. NaN — no correction — where the expansion does not hold: it needs the AR(1)
/// root's sampling variance (1 − φ²)/n, n = T/Δ, to be small against φ², and at
/// (1 − φ²)/(nφ²) > 0.1 (a process that decorrelates within a few fit intervals, e.g. φ < 0.3
/// for 80 samples) its 1/φ terms would make the correction larger than the rate.
pub fn rate_bias(obs: &Observation, kind: ProcessKind, rate: f64) -> f64 {
    let scale = match kind {
        ProcessKind::Ou => 1.0,
        ProcessKind::Cp => obs.mean_square_bit_speed(),
    };
    let dt = obs.fit_interval();
    let phi = (-rate * scale * dt).exp();
    let samples = obs.duration() / dt;
    if (1.0 - phi * phi) / (samples * phi * phi) > MAX_ROOT_SPREAD {
        return f64::NAN;
    }
    ((1.0 + 3.0 * phi) / phi + (1.0 - phi * phi) / (2.0 * phi * phi)) / rate_bias_time(obs, kind)
}

/// Largest relative sampling variance of the AR(1) root for which the bias correction holds.
const MAX_ROOT_SPREAD: f64 = 0.1;

/// The profile log-likelihood of the rate parameter: for each rate in `rates`, ln L maximized
/// over the noise ratio, the mean and the intensity ([`Likelihood::conditional`]).
pub fn rate_profile(obs: &Observation, kind: ProcessKind, rates: &[f64]) -> Vec<f64> {
    let likelihood = Likelihood::new(obs, kind);
    rates
        .iter()
        .map(|&rate| {
            let x0 = likelihood.rate_coordinate(rate);
            -0.5 * likelihood.profile_deviance([x0, likelihood.conditional(x0)])
        })
        .collect()
}

impl Likelihood<'_> {
    /// The noise coordinate x₁ that maximizes the likelihood at the rate coordinate `x0`: a
    /// coarse scan of the box brackets it, Brent's method (argmin) refines it.
    pub fn conditional(&self, x0: f64) -> f64 {
        let [_, (lo, hi)] = self.bounds();
        let d = |x1: f64| self.profile_deviance([x0, x1]);
        let grid: Vec<f64> = (0..=24).map(|i| lo + (hi - lo) * i as f64 / 24.0).collect();
        let (ib, _) =
            grid.iter()
                .map(|&x1| d(x1))
                .enumerate()
                .fold(
                    (0, f64::INFINITY),
                    |b, (i, v)| if v < b.1 { (i, v) } else { b },
                );
        let (a, b) = (grid[ib.saturating_sub(1)], grid[(ib + 1).min(24)]);
        minimize_1d(&d, a, b)
    }
}

struct OneDim<'f> {
    f: &'f dyn Fn(f64) -> f64,
}

impl CostFunction for OneDim<'_> {
    type Param = f64;
    type Output = f64;
    fn cost(&self, x: &f64) -> Result<f64, ArgminError> {
        Ok((self.f)(*x))
    }
}

/// The minimizer of `f` on [a, b] by Brent's method (argmin), or the better end if it fails.
fn minimize_1d(f: &dyn Fn(f64) -> f64, a: f64, b: f64) -> f64 {
    let solver = argmin::solver::brent::BrentOpt::new(a, b);
    let best = Executor::new(OneDim { f }, solver)
        .configure(|s| s.max_iters(100))
        .run()
        .ok()
        .and_then(|r| r.state().get_best_param().copied());
    best.filter(|v| v.is_finite())
        .unwrap_or_else(|| if f(a) < f(b) { a } else { b })
}

#[cfg(test)]
mod tests {
    use super::super::recovery_tests::{constant_speed, record};
    use super::*;
    use crate::process::OrnsteinUhlenbeck;

    #[test]
    fn the_bias_correction_is_4_over_t_on_a_fine_grid_and_absent_where_it_fails() {
        let ou = OrnsteinUhlenbeck::new(1.0, 0.05).unwrap();
        let obs = record(&constant_speed(4.0), &ou, 1);
        // κΔ = 10⁻³: within 0.2 % of 4/T.
        let b = rate_bias(&obs, ProcessKind::Ou, 1.0);
        assert!((b / (4.0 / obs.duration()) - 1.0).abs() < 2e-3, "{b}");
        // κ = 8000 s⁻¹ decorrelates within a sample: φ = e⁻⁸, the expansion fails.
        assert!(rate_bias(&obs, ProcessKind::Ou, 8000.0).is_nan());
    }

    #[test]
    fn the_information_matches_the_spread_of_the_profile() {
        // Near the maximum the profile deviance is quadratic with curvature 1/se² of the rate.
        let ou = OrnsteinUhlenbeck::new(20.0, 0.3).unwrap();
        let obs = record(&constant_speed(40.0), &ou, 2);
        let f = fit(&obs, ProcessKind::Ou);
        let (mle, se) = (f.rate_mle, f.rate.std_error);
        let profile = rate_profile(&obs, ProcessKind::Ou, &[mle - se, mle, mle + se]);
        let drop = 0.5 * ((profile[1] - profile[0]) + (profile[1] - profile[2]));
        assert!(
            (drop - 0.5).abs() < 0.05,
            "ln L falls by {drop} one standard error away"
        );
    }
}
