//! The Kalman filter and smoother of a scalar linear Gaussian state-space model with missing
//! observations, and its exact likelihood with the mean and the noise scale concentrated out.
//!
//! Model (k = 0 … n−1, `observed[k]` says whether z_k exists):
//!
//! ```text
//! x_0 ~ N(0, σ² P₀),   x_{k+1} = a_k x_k + η_k,  η_k ~ N(0, σ² g_k)
//! z_k = μ + x_k + ε_k,  ε_k ~ N(0, σ² λ ρ_k)
//! ```
//!
//! Every variance is proportional to σ², so the filter runs at σ = 1: its gains and its
//! innovation variances F̃_k depend only on (a, g, λ). The innovations are linear in μ,
//! v_k(μ) = v_k − μ u_k, where v are the innovations of z and u those of the constant 1 through
//! the same filter. Hence, with n observed samples (Harvey, *Forecasting, structural time
//! series models and the Kalman filter*, 1989, §3.4),
//!
//! ```text
//! −2 ln L(μ, σ²) = n ln 2π + n ln σ² + Σ ln F̃_k + Σ (v_k − μ u_k)²/(σ² F̃_k)
//! μ̂ = Σ v u/F̃ / Σ u²/F̃,   σ̂² = Σ (v − μ̂ u)²/F̃ / n
//! ```
//!
//! exactly, and one pass gives the likelihood at every (μ, σ²).

/// One transition per unit σ²: x⁺ = decay · x + η, Var η = σ² · variance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    /// a_k.
    pub decay: f64,
    /// g_k.
    pub variance: f64,
}

/// The observations of the model and the noise settings that do not change the dynamics.
#[derive(Debug, Clone, Copy)]
pub struct Series<'a> {
    /// z_k (read only where observed).
    pub z: &'a [f64],
    /// ρ_k (read only where observed).
    pub weight: &'a [f64],
    /// Whether z_k exists.
    pub observed: &'a [bool],
    /// P₀: the variance of x_0 per unit σ².
    pub initial_variance: f64,
    /// λ: the measurement-noise variance is σ² λ ρ_k.
    pub noise_ratio: f64,
}

/// The innovation of one observed sample (at σ = 1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Innovation {
    /// v_k: innovation of z.
    pub data: f64,
    /// u_k: innovation of the constant 1.
    pub ones: f64,
    /// F̃_k: innovation variance per unit σ².
    pub variance: f64,
}

/// What one pass of the filter leaves for the likelihood.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Sums {
    /// n: observed samples.
    pub observed: usize,
    /// Σ ln F̃_k.
    pub log_det: f64,
    /// Σ v²/F̃.
    pub vv: f64,
    /// Σ v u/F̃.
    pub vu: f64,
    /// Σ u²/F̃.
    pub uu: f64,
}

impl Sums {
    /// The generalized-least-squares mean μ̂ = Σ v u/F̃ / Σ u²/F̃.
    pub fn mean(&self) -> f64 {
        self.vu / self.uu
    }

    /// Σ (v − μ u)²/F̃.
    pub fn quadratic(&self, mean: f64) -> f64 {
        (self.vv - 2.0 * mean * self.vu + mean * mean * self.uu).max(0.0)
    }

    /// σ̂² at `mean`: the quadratic form over n.
    pub fn scale(&self, mean: f64) -> f64 {
        self.quadratic(mean) / self.observed as f64
    }

    /// −2 ln L at (μ, σ²).
    pub fn deviance(&self, mean: f64, scale: f64) -> f64 {
        let n = self.observed as f64;
        n * (std::f64::consts::TAU.ln() + scale.ln()) + self.log_det + self.quadratic(mean) / scale
    }

    /// −2 ln L at (μ̂, σ̂²): the profile over the mean and the scale.
    pub fn profile_deviance(&self) -> f64 {
        let mean = self.mean();
        self.deviance(mean, self.scale(mean))
    }
}

/// Runs the filter; `step(k)` is the transition from sample k to k + 1, `each(k, innovation)`
/// sees every observed sample.
///
/// Once the filter is in its steady state — the same step and weight from sample to sample,
/// and the predicted variance repeating exactly — the gain and F̃ are constants and a run of
/// such samples takes a lean loop: the state's prediction x⁺ = a(1 − K)x + aK z is one
/// multiply-add, and the sums are scaled by 1/F̃ once at the end of the run. The results equal
/// the step-by-step form's to rounding.
pub fn filter(
    series: &Series<'_>,
    step: impl Fn(usize) -> Step,
    mut each: impl FnMut(usize, Innovation),
) -> Sums {
    let mut sums = Sums::default();
    // Σ ln F̃ as the logarithm of a running product, renormalized before it leaves the normal
    // range: one logarithm per few hundred samples instead of one per sample.
    let mut product = 1.0_f64;
    let mut add_log = |f: f64, sums: &mut Sums| {
        product *= f;
        if !(1e-150..=1e150).contains(&product) {
            sums.log_det += product.ln();
            product = 1.0;
        }
    };
    let n = series.observed.len();
    let (mut x, mut x1, mut p) = (0.0, 0.0, series.initial_variance);
    let mut previous: Option<(Step, f64, f64)> = None;
    let mut k = 0;
    while k < n {
        let s = (k > 0).then(|| step(k - 1));
        if let Some(s) = s {
            x *= s.decay;
            x1 *= s.decay;
            p = s.decay * s.decay * p + s.variance;
        }
        if !series.observed[k] {
            previous = None;
            k += 1;
            continue;
        }
        let weight = series.weight[k];
        let noise = series.noise_ratio * weight;
        let f = p + noise;
        let inv_f = 1.0 / f;
        let gain = p * inv_f;
        let v = series.z[k] - x;
        let u = 1.0 - x1;
        x += gain * v;
        x1 += gain * u;
        let steady = matches!((s, previous), (Some(s), Some((ps, pw, pp))) if s == ps && weight == pw && p == pp);
        previous = s.map(|s| (s, weight, p));
        p = noise * gain;
        sums.observed += 1;
        add_log(f, &mut sums);
        sums.vv += v * v * inv_f;
        sums.vu += v * u * inv_f;
        sums.uu += u * u * inv_f;
        each(
            k,
            Innovation {
                data: v,
                ones: u,
                variance: f,
            },
        );
        k += 1;
        if let (true, Some(s)) = (steady, s) {
            // Steady: the next samples repeat (s, weight, p) while they are observed with
            // the same step and weight.
            let (c1, c2) = (s.decay * (1.0 - gain), s.decay * gain);
            let (mut vv, mut vu, mut uu, mut run) = (0.0, 0.0, 0.0, 0usize);
            let (mut xp, mut x1p) = (s.decay * x, s.decay * x1);
            let (mut last_v, mut last_u) = (0.0, 0.0);
            while k < n && series.observed[k] && series.weight[k] == weight && step(k - 1) == s {
                let v = series.z[k] - xp;
                let u = 1.0 - x1p;
                (last_v, last_u) = (v, u);
                vv += v * v;
                vu += v * u;
                uu += u * u;
                each(
                    k,
                    Innovation {
                        data: v,
                        ones: u,
                        variance: f,
                    },
                );
                xp = c1 * xp + c2 * series.z[k];
                x1p = c1 * x1p + c2;
                run += 1;
                k += 1;
            }
            if run > 0 {
                sums.observed += run;
                sums.vv += vv * inv_f;
                sums.vu += vu * inv_f;
                sums.uu += uu * inv_f;
                sums.log_det += run as f64 * f.ln();
                // The posterior of the run's last sample, from its prediction z − v and v.
                x = series.z[k - 1] - last_v + gain * last_v;
                x1 = 1.0 - last_u + gain * last_u;
            }
        }
    }
    sums.log_det += product.ln();
    sums
}

/// [`filter`] at `L` parameter points at once, without the innovations: lane l has its own
/// initial variance, noise ratio and steps (`step(l, k)`). The lanes' variance recursions are
/// independent chains that the processor overlaps (and the compiler vectorizes), so L passes
/// cost about as much as one. Σ ln F̃ is taken as the logarithm of products of 16 samples.
pub fn filter_lanes<const L: usize>(
    series: &Series<'_>,
    initial_variance: [f64; L],
    noise_ratio: [f64; L],
    step: impl Fn(usize, usize) -> Step,
) -> [Sums; L] {
    let mut x = [0.0; L];
    let mut x1 = [0.0; L];
    let mut p = initial_variance;
    let mut product = [1.0; L];
    let mut log_det = [0.0; L];
    let (mut vv, mut vu, mut uu) = ([0.0; L], [0.0; L], [0.0; L]);
    let mut observed = 0usize;
    for k in 0..series.observed.len() {
        if k > 0 {
            for l in 0..L {
                let s = step(l, k - 1);
                x[l] *= s.decay;
                x1[l] *= s.decay;
                p[l] = s.decay * s.decay * p[l] + s.variance;
            }
        }
        if series.observed[k] {
            let (z, weight) = (series.z[k], series.weight[k]);
            for l in 0..L {
                let noise = noise_ratio[l] * weight;
                let f = p[l] + noise;
                let inv_f = 1.0 / f;
                let gain = p[l] * inv_f;
                let v = z - x[l];
                let u = 1.0 - x1[l];
                x[l] += gain * v;
                x1[l] += gain * u;
                p[l] = noise * gain;
                product[l] *= f;
                vv[l] += v * v * inv_f;
                vu[l] += v * u * inv_f;
                uu[l] += u * u * inv_f;
            }
            observed += 1;
            if observed.is_multiple_of(16) {
                for l in 0..L {
                    log_det[l] += product[l].ln();
                    product[l] = 1.0;
                }
            }
        }
    }
    std::array::from_fn(|l| Sums {
        observed,
        log_det: log_det[l] + product[l].ln(),
        vv: vv[l],
        vu: vu[l],
        uu: uu[l],
    })
}

/// The smoothed state E[x_k | all z] and its variance at every sample (Rauch–Tung–Striebel),
/// for the mean `mean` and scale `scale` (σ²).
pub fn smooth(
    series: &Series<'_>,
    step: impl Fn(usize) -> Step,
    mean: f64,
    scale: f64,
) -> (Vec<f64>, Vec<f64>) {
    let n = series.observed.len();
    let mut predicted = Vec::with_capacity(n);
    let mut filtered = Vec::with_capacity(n);
    let (mut x, mut p) = (0.0, series.initial_variance);
    for k in 0..n {
        if k > 0 {
            let s = step(k - 1);
            x *= s.decay;
            p = s.decay * s.decay * p + s.variance;
        }
        predicted.push((x, p));
        if series.observed[k] {
            let noise = series.noise_ratio * series.weight[k];
            let gain = p / (p + noise);
            x += gain * (series.z[k] - mean - x);
            p *= noise / (p + noise);
        }
        filtered.push((x, p));
    }
    let mut state = vec![0.0; n];
    let mut variance = vec![0.0; n];
    let (mut xs, mut ps) = filtered[n - 1];
    state[n - 1] = xs;
    variance[n - 1] = ps * scale;
    for k in (0..n - 1).rev() {
        let (xf, pf) = filtered[k];
        let (xp, pp) = predicted[k + 1];
        let j = pf * step(k).decay / pp;
        xs = xf + j * (xs - xp);
        ps = pf + j * j * (ps - pp);
        state[k] = xs;
        variance[k] = ps * scale;
    }
    (state, variance)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// −2 ln L of the Gaussian vector z (observed entries) by its dense covariance.
    /// `(a, g, p0)` the AR(1) of the state, `noise` the measurement variances per unit scale.
    fn dense_deviance(
        z: &[f64],
        observed: &[bool],
        (a, g, p0): (f64, f64, f64),
        noise: &[f64],
        mean: f64,
        scale: f64,
    ) -> f64 {
        let n = z.len();
        // Cov(x_i, x_j) for the AR(1) started at variance p0.
        let mut var = vec![p0; n];
        for k in 1..n {
            var[k] = a * a * var[k - 1] + g;
        }
        let idx: Vec<usize> = (0..n).filter(|&k| observed[k]).collect();
        let m = idx.len();
        let mut c = nalgebra::DMatrix::<f64>::zeros(m, m);
        for (r, &i) in idx.iter().enumerate() {
            for (s, &j) in idx.iter().enumerate() {
                let (lo, hi) = (i.min(j), i.max(j));
                c[(r, s)] = scale * var[lo] * a.powi((hi - lo) as i32);
                if i == j {
                    c[(r, s)] += scale * noise[i];
                }
            }
        }
        let y = nalgebra::DVector::from_iterator(m, idx.iter().map(|&k| z[k] - mean));
        let chol = c.cholesky().expect("positive definite");
        let logdet: f64 = 2.0 * chol.l().diagonal().iter().map(|d| d.ln()).sum::<f64>();
        let sol = chol.solve(&y);
        m as f64 * std::f64::consts::TAU.ln() + logdet + y.dot(&sol)
    }

    #[test]
    fn likelihood_equals_the_dense_gaussian_density() {
        let n = 40;
        let z: Vec<f64> = (0..n).map(|k| 1.0 + 0.3 * (k as f64 * 0.7).sin()).collect();
        let observed: Vec<bool> = (0..n).map(|k| k % 7 != 3 && k != 0).collect();
        let weight: Vec<f64> = (0..n).map(|k| 0.5 + 0.01 * k as f64).collect();
        let (a, g, p0, lambda) = (0.9, 0.19, 1.0, 0.3);
        let series = Series {
            z: &z,
            weight: &weight,
            observed: &observed,
            initial_variance: p0,
            noise_ratio: lambda,
        };
        let sums = filter(
            &series,
            |_| Step {
                decay: a,
                variance: g,
            },
            |_, _| {},
        );
        let noise: Vec<f64> = weight.iter().map(|w| lambda * w).collect();
        for (mean, scale) in [(0.8, 0.5), (1.1, 2.0)] {
            let kalman = sums.deviance(mean, scale);
            let dense = dense_deviance(&z, &observed, (a, g, p0), &noise, mean, scale);
            assert!(
                (kalman - dense).abs() < 1e-9 * dense.abs(),
                "{kalman} vs {dense}"
            );
        }
        // The concentrated mean and scale are the maximizers.
        let (m, s) = (sums.mean(), sums.scale(sums.mean()));
        let best = sums.deviance(m, s);
        for (dm, ds) in [(1e-3, 0.0), (-1e-3, 0.0), (0.0, 1e-3), (0.0, -1e-3)] {
            assert!(sums.deviance(m + dm, s * (1.0 + ds)) > best);
        }
    }

    /// The filter step by step, without the steady-state run.
    fn plain_filter(series: &Series<'_>, step: impl Fn(usize) -> Step) -> Sums {
        let mut sums = Sums::default();
        let (mut x, mut x1, mut p) = (0.0, 0.0, series.initial_variance);
        for k in 0..series.observed.len() {
            if k > 0 {
                let s = step(k - 1);
                x *= s.decay;
                x1 *= s.decay;
                p = s.decay * s.decay * p + s.variance;
            }
            if series.observed[k] {
                let noise = series.noise_ratio * series.weight[k];
                let f = p + noise;
                let (v, u) = (series.z[k] - x, 1.0 - x1);
                x += p / f * v;
                x1 += p / f * u;
                p *= noise / f;
                sums.observed += 1;
                sums.log_det += f.ln();
                sums.vv += v * v / f;
                sums.vu += v * u / f;
                sums.uu += u * u / f;
            }
        }
        sums
    }

    #[test]
    fn steady_state_runs_give_the_step_by_step_sums() {
        let n = 5000;
        let z: Vec<f64> = (0..n)
            .map(|k| 1.0 + 0.05 * (k as f64 * 0.013).sin() + 0.01 * (k as f64 * 1.7).cos())
            .collect();
        // Gaps and a change of weight break the steady state; it must pick up again.
        let observed: Vec<bool> = (0..n).map(|k| !(1200..1300).contains(&k)).collect();
        let weight: Vec<f64> = (0..n).map(|k| if k < 3000 { 2.0 } else { 3.0 }).collect();
        let series = Series {
            z: &z,
            weight: &weight,
            observed: &observed,
            initial_variance: 0.5,
            noise_ratio: 4e-3,
        };
        let step = |_| Step {
            decay: 0.999,
            variance: 1.0 - 0.999f64 * 0.999,
        };
        let mut count = 0;
        let fast = filter(&series, step, |_, _| count += 1);
        let plain = plain_filter(&series, step);
        assert_eq!(fast.observed, plain.observed);
        assert_eq!(count, plain.observed);
        for (a, b) in [
            (fast.log_det, plain.log_det),
            (fast.vv, plain.vv),
            (fast.vu, plain.vu),
            (fast.uu, plain.uu),
        ] {
            assert!((a - b).abs() <= 1e-10 * b.abs().max(1.0), "{a} vs {b}");
        }
    }

    #[test]
    fn lanes_give_each_points_sums() {
        let n = 3000;
        let z: Vec<f64> = (0..n)
            .map(|k| 1.0 + 0.05 * (k as f64 * 0.011).sin())
            .collect();
        let observed: Vec<bool> = (0..n).map(|k| k % 13 != 0).collect();
        let weight: Vec<f64> = (0..n)
            .map(|k| 1.0 + 0.5 * (k as f64 * 0.002).cos())
            .collect();
        let decays = [0.99, 0.995, 0.999];
        let ratios = [1e-3, 1e-2];
        let steps = |d: f64| Step {
            decay: d,
            variance: 1.0 - d * d,
        };
        let lanes: [Sums; 6] = filter_lanes(
            &Series {
                z: &z,
                weight: &weight,
                observed: &observed,
                initial_variance: 0.0,
                noise_ratio: 0.0,
            },
            [1.0; 6],
            std::array::from_fn(|l| ratios[l % 2]),
            |l, _| steps(decays[l / 2]),
        );
        for (l, got) in lanes.iter().enumerate() {
            let series = Series {
                z: &z,
                weight: &weight,
                observed: &observed,
                initial_variance: 1.0,
                noise_ratio: ratios[l % 2],
            };
            let one = plain_filter(&series, |_| steps(decays[l / 2]));
            assert_eq!(got.observed, one.observed);
            for (a, b) in [
                (got.log_det, one.log_det),
                (got.vv, one.vv),
                (got.uu, one.uu),
            ] {
                assert!(
                    (a - b).abs() <= 1e-10 * b.abs().max(1.0),
                    "lane {l}: {a} vs {b}"
                );
            }
        }
    }

    #[test]
    fn smoother_interpolates_a_gap_and_agrees_with_the_filter_at_the_end() {
        let n = 30;
        let z: Vec<f64> = (0..n)
            .map(|k| 2.0 + if k < 15 { 0.5 } else { -0.5 })
            .collect();
        let observed: Vec<bool> = (0..n).map(|k| !(10..20).contains(&k)).collect();
        let weight = vec![1.0; n];
        let series = Series {
            z: &z,
            weight: &weight,
            observed: &observed,
            initial_variance: 1.0,
            noise_ratio: 1e-6,
        };
        let step = |_| Step {
            decay: 0.95,
            variance: 1.0 - 0.95f64 * 0.95,
        };
        let (x, v) = smooth(&series, step, 2.0, 1.0);
        // Nearly noise-free: the smoothed state passes through the data and the gap's variance
        // peaks in its middle.
        assert!((x[5] - 0.5).abs() < 1e-4 && (x[25] + 0.5).abs() < 1e-4);
        assert!(v[15] > v[11] && v[15] > v[19] && v[5] < 1e-5);
        assert!(x[11] > x[18]);
    }
}
