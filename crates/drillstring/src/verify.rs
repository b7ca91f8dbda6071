//! The numerical checks of Appendix B and §4.1 as library functions returning data: convergence
//! orders of the SDE schemes (Figs B.5/B.6), Itô versus Stratonovich integrals (Eqs B.17/B.18),
//! the Ornstein–Uhlenbeck moments (Eq 4.11) and spectrum (Eq 4.4), and E\[A₄\] = a₄ₘ (Eq 4.3).
//!
//! Each check is deterministic for a given seed: path `i` draws its noise from
//! `NoiseStream::new(seed, i, stream)` with a stream id owned by the check, and per-path results
//! are reduced in path order, so the numbers do not depend on the number of rayon threads. Each
//! runs in well under 2 s in a release build. This module prints nothing: the CLI formats the
//! [`CheckReport`]s and the tests assert them.

use rayon::prelude::*;

use crate::process::{
    CoupledProcess, MEAN_CUTTING_COEFFICIENT, OrnsteinUhlenbeck, Process, cutting_coefficient,
    presimulate,
};
use crate::rng::NoiseStream;
use crate::sde::test_models::{
    BrownianIntegral, GeometricBrownianMotion, LinearAdditive, ProcessAtConstantSpeed,
};
use crate::sde::{
    EulerMaruyama, Interpretation, ModifiedHeun, Scheme, SdeProblem, StratonovichHeun,
    coarsen_increments_inplace, solve, solve_with_increments,
};
use crate::stats::welch_psd;

/// The outcome of one check.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct CheckReport {
    /// What is checked.
    pub name: String,
    /// Where the expected value comes from.
    pub equation_ref: String,
    /// The measured quantity (a slope, an error, a ratio, as `name` says).
    pub measured: f64,
    /// Its theoretical value.
    pub expected: f64,
    /// Closed interval `measured` must lie in.
    pub band: (f64, f64),
    /// Whether `measured` lies in `band` (and any side condition listed in `details` holds).
    pub passed: bool,
    /// Supporting numbers, e.g. the error at each step size.
    pub details: Vec<(String, f64)>,
}

impl CheckReport {
    fn new(
        name: &str,
        equation_ref: &str,
        measured: f64,
        expected: f64,
        band: (f64, f64),
        details: Vec<(String, f64)>,
    ) -> CheckReport {
        CheckReport {
            name: name.to_owned(),
            equation_ref: equation_ref.to_owned(),
            measured,
            expected,
            band,
            passed: measured >= band.0 && measured <= band.1,
            details,
        }
    }
}

/// Runs every check with `seed`.
pub fn run_all(seed: u64) -> Vec<CheckReport> {
    vec![
        euler_maruyama_strong_order(seed),
        euler_maruyama_weak_order(seed),
        modified_heun_strong_order_additive(seed),
        modified_heun_strong_order_multiplicative(seed),
        ito_versus_stratonovich(seed),
        ou_moments(seed),
        ou_power_spectral_density(seed),
        mean_cutting_coefficient(seed),
    ]
}

/// Stream ids, one per check, so that no two checks share random numbers.
mod stream {
    pub const EM_STRONG: u32 = 100;
    pub const EM_WEAK: u32 = 101;
    pub const HEUN_ADDITIVE: u32 = 102;
    pub const HEUN_MULTIPLICATIVE: u32 = 103;
    pub const ITO_STRATONOVICH: u32 = 104;
    pub const OU_MOMENTS: u32 = 105;
    pub const OU_PSD: u32 = 106;
    pub const A4_OU: u32 = 107;
    pub const A4_CP: u32 = 108;
}

/// Finest grid of the convergence studies: 2⁹ steps on [0, 1], as in Listing B.8.
const FINE_STEPS: usize = 512;
/// Coarsening factors 1…16: Δ = 2⁻⁹ … 2⁻⁵.
const FACTORS: [usize; 5] = [1, 2, 4, 8, 16];

/// Least-squares slope of log y against log x (Listing B.8, lines 42–43).
pub fn log_log_slope(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    let (lx, ly): (Vec<f64>, Vec<f64>) = x.iter().zip(y).map(|(a, b)| (a.ln(), b.ln())).unzip();
    let (mx, my) = (lx.iter().sum::<f64>() / n, ly.iter().sum::<f64>() / n);
    let sxy: f64 = lx.iter().zip(&ly).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = lx.iter().map(|a| (a - mx).powi(2)).sum();
    sxy / sxx
}

/// Per-level results of a nested-grid study, summed over paths.
struct NestedGrid {
    /// Step sizes, finest first.
    dt: Vec<f64>,
    /// Σ |X_T^Δ − X_T| per level.
    abs_error_sum: Vec<f64>,
    /// Σ (X_T^Δ − X_T) per level.
    error_sum: Vec<f64>,
    /// Σ X_T (exact).
    exact_sum: f64,
    paths: usize,
}

/// Which noise a Monte Carlo study draws: paths `0..count` of streams `(seed, i, stream)`.
#[derive(Clone, Copy)]
struct Paths {
    count: usize,
    seed: u64,
    stream: u32,
}

/// Solves `problem` with `scheme` on the nested grids Δ = T/[`FINE_STEPS`] × [`FACTORS`] along
/// the same Brownian path for each of the `paths`, and compares with the exact terminal value.
///
/// `sample_path(stream, fine_increments) -> X_T` fills the fine increments and returns the exact
/// solution on that path. This is the one convergence harness all schemes go through.
fn nested_grid_study<P, S, F>(
    problem: &P,
    scheme: &S,
    x0: f64,
    t_end: f64,
    paths: Paths,
    sample_path: F,
) -> NestedGrid
where
    P: SdeProblem + Sync,
    S: Scheme + Sync,
    F: Fn(&mut NoiseStream, &mut Vec<f64>) -> f64 + Sync,
{
    let fine_dt = t_end / FINE_STEPS as f64;
    let per_path: Vec<([f64; FACTORS.len()], f64)> = (0..paths.count)
        .into_par_iter()
        .map(|path| {
            let mut noise = NoiseStream::new(paths.seed, path as u64, paths.stream);
            let mut fine = Vec::with_capacity(FINE_STEPS);
            let exact = sample_path(&mut noise, &mut fine);
            let mut coarse = Vec::with_capacity(FINE_STEPS);
            let mut errors = [0.0; FACTORS.len()];
            for (error, &factor) in errors.iter_mut().zip(&FACTORS) {
                coarsen_increments_inplace(&fine, factor, &mut coarse);
                let dt = fine_dt * factor as f64;
                // The problems and schemes here are compatible by construction; a mismatch would
                // be a bug in this module, reported as a NaN error that fails the check.
                *error =
                    solve_with_increments(problem, scheme, &[x0], 0.0, dt, &coarse, |_, _, _| {
                        std::ops::ControlFlow::Continue(())
                    })
                    .map_or(f64::NAN, |s| s.state[0] - exact);
            }
            (errors, exact)
        })
        .collect();
    let mut study = NestedGrid {
        dt: FACTORS.iter().map(|&f| fine_dt * f as f64).collect(),
        abs_error_sum: vec![0.0; FACTORS.len()],
        error_sum: vec![0.0; FACTORS.len()],
        exact_sum: 0.0,
        paths: paths.count,
    };
    for (errors, exact) in &per_path {
        for (k, e) in errors.iter().enumerate() {
            study.abs_error_sum[k] += e.abs();
            study.error_sum[k] += e;
        }
        study.exact_sum += exact;
    }
    study
}

/// Fills `fine` with [`FINE_STEPS`] increments N(0, dt) and returns W(T).
fn brownian_increments(noise: &mut NoiseStream, dt: f64, fine: &mut Vec<f64>) -> f64 {
    fine.clear();
    fine.extend((0..FINE_STEPS).map(|_| dt.sqrt() * noise.next_normal()));
    fine.iter().sum()
}

fn per_dt_details(prefix: &str, dt: &[f64], values: &[f64]) -> Vec<(String, f64)> {
    dt.iter()
        .zip(values)
        .map(|(d, v)| (format!("{prefix} at dt=2^{}", d.log2().round()), *v))
        .collect()
}

/// Strong convergence study on GBM for `scheme`; returns (slope, details).
fn strong_order_gbm<S: Scheme + Sync>(
    scheme: &S,
    seed: u64,
    stream_id: u32,
) -> (f64, Vec<(String, f64)>) {
    let gbm = GeometricBrownianMotion {
        lambda: 2.0,
        mu: 1.0,
    };
    let (x0, t_end, paths) = (1.0, 1.0, 10_000);
    let fine_dt = t_end / FINE_STEPS as f64;
    let study = nested_grid_study(
        &gbm,
        scheme,
        x0,
        t_end,
        Paths {
            count: paths,
            seed,
            stream: stream_id,
        },
        |noise, fine| {
            let w_t = brownian_increments(noise, fine_dt, fine);
            gbm.exact(x0, t_end, w_t)
        },
    );
    let strong: Vec<f64> = study
        .abs_error_sum
        .iter()
        .map(|s| s / paths as f64)
        .collect();
    let slope = log_log_slope(&study.dt, &strong);
    (slope, per_dt_details("E|X_T^dt - X_T|", &study.dt, &strong))
}

/// Euler–Maruyama strong order on GBM (Fig B.6a, Listing B.8): λ = 2, μ = 1, X₀ = 1, T = 1,
/// Δ = 2⁻⁹…2⁻⁵ on nested grids of the same 10⁴ Brownian paths; the least-squares slope of
/// log E|X_T^Δ − X_T| against log Δ must lie in [0.4, 0.6].
pub fn euler_maruyama_strong_order(seed: u64) -> CheckReport {
    let (slope, details) = strong_order_gbm(&EulerMaruyama, seed, stream::EM_STRONG);
    CheckReport::new(
        "Euler-Maruyama strong order on GBM (lambda=2, mu=1)",
        "Eq. (B.83), Fig. B.6a",
        slope,
        0.5,
        (0.4, 0.6),
        details,
    )
}

/// Modified Heun (Eq D.3) strong order on GBM, multiplicative noise: ½ like Euler–Maruyama,
/// because the diffusion is taken at the left point without a Milstein correction. Band
/// [0.4, 0.6].
pub fn modified_heun_strong_order_multiplicative(seed: u64) -> CheckReport {
    let (slope, details) = strong_order_gbm(&ModifiedHeun, seed, stream::HEUN_MULTIPLICATIVE);
    CheckReport::new(
        "modified Heun strong order on GBM (multiplicative noise)",
        "Eq. (D.3), Eq. (B.83)",
        slope,
        0.5,
        (0.4, 0.6),
        details,
    )
}

/// Euler–Maruyama weak order on GBM (Fig B.6b, Listing B.9): λ = 2, μ = 0.11, X₀ = 1, T = 1,
/// 5·10⁴ paths, Δ = 2⁻⁹…2⁻⁵; the slope of log |E X_T^Δ − E X_T| against log Δ must lie in
/// [0.8, 1.2].
///
/// The weak error is estimated as |mean(X_T^Δ − X_T)| over paths, with X_T the exact solution on
/// the same path: the same expectation as |mean(X_T^Δ) − e^{λT}| (Eq B.85) but with the
/// Monte Carlo noise of X_T cancelled (a control variate). The plain estimates are in `details`.
pub fn euler_maruyama_weak_order(seed: u64) -> CheckReport {
    let gbm = GeometricBrownianMotion {
        lambda: 2.0,
        mu: 0.11,
    };
    let (x0, t_end, paths) = (1.0, 1.0, 50_000);
    let fine_dt = t_end / FINE_STEPS as f64;
    let study = nested_grid_study(
        &gbm,
        &EulerMaruyama,
        x0,
        t_end,
        Paths {
            count: paths,
            seed,
            stream: stream::EM_WEAK,
        },
        |noise, fine| {
            let w_t = brownian_increments(noise, fine_dt, fine);
            gbm.exact(x0, t_end, w_t)
        },
    );
    let n = paths as f64;
    let weak: Vec<f64> = study.error_sum.iter().map(|s| (s / n).abs()).collect();
    let exact_mean = gbm.exact_mean(x0, t_end);
    let plain: Vec<f64> = study
        .error_sum
        .iter()
        .map(|s| ((s + study.exact_sum) / n - exact_mean).abs())
        .collect();
    let slope = log_log_slope(&study.dt, &weak);
    let mut details = per_dt_details("|mean(X_T^dt - X_T)|", &study.dt, &weak);
    details.extend(per_dt_details(
        "|mean(X_T^dt) - e^(lambda T)|",
        &study.dt,
        &plain,
    ));
    details.push((
        "slope of plain estimate".into(),
        log_log_slope(&study.dt, &plain),
    ));
    CheckReport::new(
        "Euler-Maruyama weak order on GBM (lambda=2, mu=0.11)",
        "Eq. (B.85), Fig. B.6b",
        slope,
        1.0,
        (0.8, 1.2),
        details,
    )
}

/// Modified Heun (Eq D.3) strong order on the additive-noise linear SDE dX = −X dt + dW,
/// X₀ = 1, T = 1, 10⁴ paths, Δ = 2⁻⁹…2⁻⁵; slope must lie in [0.85, 1.15].
///
/// The exact solution is advanced on the finest grid with the jointly sampled
/// (ΔW, ∫e^{λ(Δ−s)}dW) of [`LinearAdditive::sample_increment`], so it is exact on the very
/// Brownian path the scheme sees — no fine-grid reference solution is involved.
pub fn modified_heun_strong_order_additive(seed: u64) -> CheckReport {
    let problem = LinearAdditive {
        lambda: -1.0,
        sigma: 1.0,
    };
    let (x0, t_end, paths) = (1.0, 1.0, 10_000);
    let fine_dt = t_end / FINE_STEPS as f64;
    let study = nested_grid_study(
        &problem,
        &ModifiedHeun,
        x0,
        t_end,
        Paths {
            count: paths,
            seed,
            stream: stream::HEUN_ADDITIVE,
        },
        |noise, fine| {
            fine.clear();
            let mut exact = x0;
            for _ in 0..FINE_STEPS {
                let (dw, integral) = problem.sample_increment(fine_dt, noise);
                fine.push(dw);
                exact = problem.exact_step(exact, fine_dt, integral);
            }
            exact
        },
    );
    let strong: Vec<f64> = study
        .abs_error_sum
        .iter()
        .map(|s| s / study.paths as f64)
        .collect();
    CheckReport::new(
        "modified Heun strong order on dX = -X dt + dW (additive noise)",
        "Eq. (D.3), Eq. (B.83)",
        log_log_slope(&study.dt, &strong),
        1.0,
        (0.85, 1.15),
        per_dt_details("E|X_T^dt - X_T|", &study.dt, &strong),
    )
}

/// ∫₀ᵀ W dW with T = 1, 2¹⁰ steps, 2000 paths: Euler–Maruyama on the Itô problem (left-point
/// sums) against (W_T² − T)/2 (Eq B.17), Stratonovich Heun on the Stratonovich problem
/// (trapezoidal sums) against W_T²/2 (Eq B.18).
///
/// `measured` is the mean difference of the two numerical integrals, which Eq. (B.16) predicts
/// to be (½ − 0)·T = 0.5; band ±0.01 (20 standard errors of ½ΣΔW²). The check also requires
/// the mean absolute error of EM against B.17 to be below 0.05 (it is O(√Δ)), that of Heun
/// against B.18 below 10⁻¹², and [`solve`] to refuse the crossed pairings.
pub fn ito_versus_stratonovich(seed: u64) -> CheckReport {
    let ito = BrownianIntegral {
        interpretation: Interpretation::Ito,
    };
    let stratonovich = BrownianIntegral {
        interpretation: Interpretation::Stratonovich,
    };
    let (t_end, steps, paths) = (1.0, 1024usize, 2000usize);
    let dt = t_end / steps as f64;
    let continue_ = |_: usize, _: f64, _: &[f64]| std::ops::ControlFlow::Continue(());
    let per_path: Vec<[f64; 3]> = (0..paths)
        .into_par_iter()
        .map(|path| {
            let mut noise = NoiseStream::new(seed, path as u64, stream::ITO_STRATONOVICH);
            let increments: Vec<f64> = (0..steps)
                .map(|_| dt.sqrt() * noise.next_normal())
                .collect();
            let w_t: f64 = increments.iter().sum();
            let em = solve_with_increments(
                &ito,
                &EulerMaruyama,
                &[0.0, 0.0],
                0.0,
                dt,
                &increments,
                continue_,
            )
            .map_or(f64::NAN, |s| s.state[1]);
            let heun = solve_with_increments(
                &stratonovich,
                &StratonovichHeun,
                &[0.0, 0.0],
                0.0,
                dt,
                &increments,
                continue_,
            )
            .map_or(f64::NAN, |s| s.state[1]);
            [
                (em - ito.exact(t_end, w_t)).abs(),
                (heun - stratonovich.exact(t_end, w_t)).abs(),
                heun - em,
            ]
        })
        .collect();
    let n = paths as f64;
    let mean = |k: usize| per_path.iter().map(|r| r[k]).sum::<f64>() / n;
    let (em_error, heun_error, difference) = (mean(0), mean(1), mean(2));
    let mut noise = NoiseStream::new(seed, 0, stream::ITO_STRATONOVICH);
    let crossed_rejected = solve(
        &ito,
        &StratonovichHeun,
        &[0.0, 0.0],
        0.0,
        dt,
        1,
        &mut noise,
        continue_,
    )
    .is_err()
        && solve(
            &stratonovich,
            &EulerMaruyama,
            &[0.0, 0.0],
            0.0,
            dt,
            1,
            &mut noise,
            continue_,
        )
        .is_err();
    let mut report = CheckReport::new(
        "Ito vs Stratonovich integral of W dW: mean(Heun - EM)",
        "Eqs. (B.16)-(B.18)",
        difference,
        0.5 * t_end,
        (0.49, 0.51),
        vec![
            ("mean |EM - (W_T^2 - T)/2| (B.17)".into(), em_error),
            ("mean |Heun - W_T^2/2| (B.18)".into(), heun_error),
            (
                "crossed pairings rejected by solve (1 = yes)".into(),
                f64::from(u8::from(crossed_rejected)),
            ),
        ],
    );
    report.passed &= em_error < 0.05 && heun_error < 1e-12 && crossed_rejected;
    report
}

/// OU mean and variance against Eq. (4.11) at t = 0.5, 1, 2, 3 s: modified Heun (Eq D.3) at the
/// dissertation's Δ = 5·10⁻⁴ s on dY = −b₁Y dt + b₂dW (b₁ = 1, b₂ = 0.05), 8000 paths from Y = 0.
///
/// `measured` is the largest standardised deviation over times and both moments: |mean|/SE and
/// |var − exact|/SE with SE = √(var/M) and var·√(2/M). Band [0, 4].
pub fn ou_moments(seed: u64) -> CheckReport {
    let ou = OrnsteinUhlenbeck::default();
    let problem = ProcessAtConstantSpeed {
        process: ou,
        bit_speed: 10.0,
    };
    let (dt, paths) = (5e-4f64, 8000usize);
    let times = [0.5f64, 1.0, 2.0, 3.0];
    let observe: Vec<usize> = times.iter().map(|t| (t / dt).round() as usize).collect();
    let last = observe[observe.len() - 1];
    let per_path: Vec<Vec<f64>> = (0..paths)
        .into_par_iter()
        .map(|path| {
            let mut noise = NoiseStream::new(seed, path as u64, stream::OU_MOMENTS);
            let mut values = Vec::with_capacity(observe.len());
            let outcome = solve(
                &problem,
                &ModifiedHeun,
                &[0.0],
                0.0,
                dt,
                last,
                &mut noise,
                |k, _, x| {
                    if observe.contains(&k) {
                        values.push(x[0]);
                    }
                    std::ops::ControlFlow::Continue(())
                },
            );
            if outcome.is_err() {
                values = vec![f64::NAN; observe.len()];
            }
            values
        })
        .collect();
    let m = paths as f64;
    let mut worst: f64 = 0.0;
    let mut details = Vec::new();
    for (k, &t) in times.iter().enumerate() {
        let mean = per_path.iter().map(|v| v[k]).sum::<f64>() / m;
        let var = per_path.iter().map(|v| (v[k] - mean).powi(2)).sum::<f64>() / (m - 1.0);
        let (exact_mean, exact_var) = ou.moments(t);
        let z_mean = (mean - exact_mean).abs() / (exact_var / m).sqrt();
        let z_var = (var - exact_var).abs() / (exact_var * (2.0 / m).sqrt());
        // f64::max ignores NaN; a failed path must fail the check instead.
        worst = if z_mean.is_nan() || z_var.is_nan() {
            f64::INFINITY
        } else {
            worst.max(z_mean).max(z_var)
        };
        details.push((format!("mean at t={t} s"), mean));
        details.push((format!("variance at t={t} s"), var));
        details.push((format!("Eq. 4.11 variance at t={t} s"), exact_var));
    }
    CheckReport::new(
        "OU mean and variance vs Eq. 4.11 (modified Heun, dt=5e-4 s): max |z|",
        "Eq. (4.11)",
        worst,
        0.0,
        (0.0, 4.0),
        details,
    )
}

/// OU power spectral density against Eq. (4.4): Welch estimate ([`welch_psd`], Hann, 100 s
/// segments) of a 20 000 s stationary path sampled at 50 Hz (exact transitions, after the 15 s
/// pre-simulation), against the one-sided per-Hz Lorentzian G(f) = 2b₂²/(b₁² + (2πf)²)
/// ([`OrnsteinUhlenbeck::one_sided_psd`]).
///
/// The factor 2 over b₂²/(b₁² + (2πf)²): Eq. (4.4) is two-sided per rad/s, so per Hz it gains
/// 2π and one-sided a further 2; ∫₀^∞ G df = b₂²/(2b₁), the variance (Eq 4.5). The 0.05–2 Hz
/// band is split into 12 log-spaced bins; in each, the ratio of summed estimated to summed
/// analytic power is formed, and `measured` is the mean of |ratio − 1| over the bins. Band
/// [0, 0.1]. 50 Hz keeps aliasing of the Lorentzian below 1 % at 2 Hz.
pub fn ou_power_spectral_density(seed: u64) -> CheckReport {
    let ou = OrnsteinUhlenbeck::default();
    let (sample_rate, duration, segment_seconds) = (50.0, 20_000.0, 100.0);
    let dt = 1.0 / sample_rate;
    let samples = (duration * sample_rate) as usize;
    let mut noise = NoiseStream::new(seed, 0, stream::OU_PSD);
    let mut y = presimulate(&ou, 10.0, 15.0, dt, &mut noise).unwrap_or(f64::NAN);
    let path: Vec<f64> = (0..samples)
        .map(|_| {
            y = ou.exact_step(y, 10.0, dt, noise.next_normal());
            y
        })
        .collect();
    let psd = welch_psd(&path, sample_rate, (segment_seconds * sample_rate) as usize);
    let (f_lo, f_hi, bins) = (0.05f64, 2.0f64, 12);
    let edges: Vec<f64> = (0..=bins)
        .map(|k| f_lo * (f_hi / f_lo).powf(k as f64 / bins as f64))
        .collect();
    let mut details = Vec::new();
    let mut deviation_sum = 0.0;
    for window in edges.windows(2) {
        let (mut estimated, mut analytic) = (0.0, 0.0);
        for (f, p) in psd.frequency_hz.iter().zip(&psd.power) {
            if *f >= window[0] && *f < window[1] {
                estimated += p;
                analytic += ou.one_sided_psd(*f);
            }
        }
        let ratio = estimated / analytic;
        deviation_sum += (ratio - 1.0).abs();
        details.push((format!("ratio {:.3}-{:.3} Hz", window[0], window[1]), ratio));
    }
    let variance = path.iter().map(|v| v * v).sum::<f64>() / samples as f64;
    details.push(("path variance".into(), variance));
    details.push((
        "b2^2/(2 b1) (Eq. 4.5)".into(),
        ou.b2().powi(2) / (2.0 * ou.b1()),
    ));
    let measured = deviation_sum / bins as f64;
    CheckReport::new(
        "OU one-sided PSD vs 2 b2^2/(b1^2+(2 pi f)^2), 0.05-2 Hz: mean |ratio-1|",
        "Eqs. (4.4), (4.5)",
        if measured.is_nan() {
            f64::INFINITY
        } else {
            measured
        },
        0.0,
        (0.0, 0.1),
        details,
    )
}

/// E\[A₄\] = a₄ₘ (Eq 4.3): mean of a₄ₘ(h + H)² over 10⁴ pre-simulated (15 s at w = 10 rad/s) OU
/// and CP samples with the default parameters. `measured` is the larger |E\[A₄\]/a₄ₘ − 1|; band
/// [0, 0.005].
pub fn mean_cutting_coefficient(seed: u64) -> CheckReport {
    let paths = 10_000u64;
    let ratio = |process: &(dyn Process + Sync), stream_id: u32| -> f64 {
        let h = process.h();
        let sum: f64 = (0..paths)
            .into_par_iter()
            .map(|path| {
                let mut noise = NoiseStream::new(seed, path, stream_id);
                presimulate(process, 10.0, 15.0, 0.05, &mut noise).map_or(f64::NAN, |value| {
                    cutting_coefficient(MEAN_CUTTING_COEFFICIENT, h, value)
                })
            })
            .collect::<Vec<f64>>()
            .iter()
            .sum();
        sum / paths as f64 / MEAN_CUTTING_COEFFICIENT
    };
    let ou = ratio(&OrnsteinUhlenbeck::default(), stream::A4_OU);
    let cp = ratio(&CoupledProcess::default(), stream::A4_CP);
    let measured = (ou - 1.0).abs().max((cp - 1.0).abs());
    CheckReport::new(
        "E[A4]/a4m after the 15 s pre-simulation (OU and CP): max |ratio-1|",
        "Eqs. (4.3), (4.14), (4.24)",
        if measured.is_nan() {
            f64::INFINITY
        } else {
            measured
        },
        0.0,
        (0.0, 0.005),
        vec![("E[A4]/a4m, OU".into(), ou), ("E[A4]/a4m, CP".into(), cp)],
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    const SEED: u64 = 2019;

    fn detail(report: &CheckReport, key: &str) -> f64 {
        report
            .details
            .iter()
            .find(|(k, _)| k == key)
            .map_or(f64::NAN, |(_, v)| *v)
    }

    #[test]
    fn slope_of_a_power_law_is_its_exponent() {
        let x = [0.1, 0.2, 0.4];
        let y: Vec<f64> = x.iter().map(|v: &f64| 3.0 * v.powf(0.7)).collect();
        assert!((log_log_slope(&x, &y) - 0.7).abs() < 1e-12);
    }

    #[test]
    fn euler_maruyama_converges_strongly_with_order_one_half() {
        let r = euler_maruyama_strong_order(SEED);
        assert!(r.passed && (0.4..=0.6).contains(&r.measured), "{r:#?}");
    }

    #[test]
    fn euler_maruyama_converges_weakly_with_order_one() {
        let r = euler_maruyama_weak_order(SEED);
        assert!(r.passed && (0.8..=1.2).contains(&r.measured), "{r:#?}");
        // E X_N = (1 + λΔ)^N exactly for EM on GBM: the estimate must be close to it.
        let bias = (2.0f64).exp() - (1.0 + 2.0 / 512.0f64).powi(512);
        let estimate = detail(&r, "|mean(X_T^dt - X_T)| at dt=2^-9");
        assert!((estimate / bias - 1.0).abs() < 0.1, "{estimate} vs {bias}");
    }

    #[test]
    fn modified_heun_converges_strongly_with_order_one_for_additive_noise() {
        let r = modified_heun_strong_order_additive(SEED);
        assert!(r.passed && (0.85..=1.15).contains(&r.measured), "{r:#?}");
    }

    #[test]
    fn modified_heun_converges_strongly_with_order_one_half_for_multiplicative_noise() {
        let r = modified_heun_strong_order_multiplicative(SEED);
        assert!(r.passed && (0.4..=0.6).contains(&r.measured), "{r:#?}");
    }

    #[test]
    fn ito_and_stratonovich_integrals_differ_by_half_t() {
        let r = ito_versus_stratonovich(SEED);
        assert!(r.passed, "{r:#?}");
        assert!(detail(&r, "mean |EM - (W_T^2 - T)/2| (B.17)") < 0.05);
        assert!(detail(&r, "mean |Heun - W_T^2/2| (B.18)") < 1e-12);
    }

    #[test]
    fn ou_moments_match_eq_4_11() {
        let r = ou_moments(SEED);
        assert!(r.passed && r.measured <= 4.0, "{r:#?}");
    }

    #[test]
    fn ou_spectrum_matches_the_one_sided_lorentzian() {
        let r = ou_power_spectral_density(SEED);
        assert!(r.passed && r.measured <= 0.1, "{r:#?}");
        let variance = detail(&r, "path variance");
        assert!((variance / 0.00125 - 1.0).abs() < 0.05, "{variance}");
    }

    #[test]
    fn mean_cutting_coefficient_is_a4m() {
        let r = mean_cutting_coefficient(SEED);
        assert!(r.passed && r.measured <= 0.005, "{r:#?}");
    }

    #[test]
    fn results_do_not_depend_on_the_thread_count() {
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .map(|pool| pool.install(|| euler_maruyama_strong_order(SEED)));
        let two = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .map(|pool| pool.install(|| euler_maruyama_strong_order(SEED)));
        assert_eq!(one.ok(), two.ok());
    }

    #[test]
    fn run_all_reports_every_check_passed() {
        let reports = run_all(7);
        assert_eq!(reports.len(), 8);
        for r in &reports {
            assert!(r.passed, "{r:#?}");
        }
    }
}
