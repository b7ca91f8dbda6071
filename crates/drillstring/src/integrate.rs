//! Stiff time integration with error control for mechanical systems M q̈ = r(t, q, q̇).
//!
//! The method is the L-stable Rosenbrock pair of Shampine & Reichelt ("The MATLAB ODE suite",
//! SIAM J. Sci. Comput. 18, 1997) — MATLAB's ode23s — for the first-order form
//! M̂ y' = F(t, y), y = (q, v), M̂ = diag(I, M): second order, with a third-order error estimate,
//! its own continuous extension for output at fixed times, and one exact Jacobian per step. The
//! problem is stiff exactly when the bit sticks (the Tucker–Wang axial damper 1/(a2 Z²) grows
//! without bound), which is where explicit methods fail and where an L-stable method pays off.
//!
//! The linear systems with W = M̂ − h d J are reduced to the DOF-sized S = M − c R_v − c² R_q
//! (c = h d, R_q = ∂r/∂q, R_v = ∂r/∂v), which the system factors in whatever structure it has
//! (dense for the reduced model, banded for the full one).

use crate::linalg::Singular;

/// A mechanical system M q̈ = r(t, q, v) in the form the Rosenbrock method needs.
pub trait SecondOrderSystem {
    /// Number of generalized coordinates (the state has twice as many entries).
    fn dofs(&self) -> usize;
    /// out = M x.
    fn mass_mul_inplace(&self, x: &[f64], out: &mut [f64]);
    /// out = M⁻¹ x.
    fn mass_solve_inplace(&self, x: &mut [f64]);
    /// out = r(t, q, v): every force except inertia.
    fn force_inplace(&mut self, t: f64, q: &[f64], v: &[f64], out: &mut [f64]);
    /// out = ∂r/∂t at (t, q, v).
    fn force_time_derivative_inplace(&mut self, t: f64, q: &[f64], v: &[f64], out: &mut [f64]);
    /// Evaluates the Jacobian at (t, q, v) and factors S = M − c ∂r/∂v − c² ∂r/∂q.
    fn factor_inplace(&mut self, t: f64, q: &[f64], v: &[f64], c: f64) -> Result<(), Singular>;
    /// out = ∂r/∂q x with the Jacobian of the last factorization.
    fn force_q_jacobian_mul_inplace(&self, x: &[f64], out: &mut [f64]);
    /// x ← S⁻¹ x with the last factorization.
    fn solve_inplace(&self, x: &mut [f64]);
}

/// Tolerances and limits of the integrator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerances {
    /// Relative tolerance.
    pub relative: f64,
    /// Absolute tolerance per state component.
    pub absolute: f64,
    /// Largest step, s.
    pub max_step: f64,
    /// Initial step, s.
    pub initial_step: f64,
    /// Step count after which the integration gives up.
    pub max_steps: u64,
}

impl Default for Tolerances {
    fn default() -> Self {
        Tolerances {
            relative: 1e-6,
            absolute: 1e-8,
            max_step: 0.05,
            initial_step: 1e-5,
            max_steps: 50_000_000,
        }
    }
}

/// Work done by one integration.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct SolverStats {
    /// Accepted steps.
    pub steps: u64,
    /// Rejected steps.
    pub rejected_steps: u64,
    /// Jacobian evaluations (one factorization each).
    pub jacobian_evaluations: u64,
    /// Right-hand-side evaluations.
    pub force_evaluations: u64,
}

/// Why an integration stopped before its end time.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IntegrationError {
    /// The step size fell below round-off.
    #[error("step size {step:e} s too small at t = {time} s")]
    StepTooSmall {
        /// Time reached, s.
        time: f64,
        /// Step that failed, s.
        step: f64,
    },
    /// The iteration matrix could not be factored.
    #[error("singular iteration matrix at t = {time} s: {source}")]
    Singular {
        /// Time reached, s.
        time: f64,
        /// The factorization failure.
        source: Singular,
    },
    /// A non-finite state.
    #[error("the state became non-finite at t = {time} s")]
    NonFinite {
        /// Time reached, s.
        time: f64,
    },
    /// Too many steps.
    #[error("more than {max_steps} steps before t = {time} s")]
    TooManySteps {
        /// Time reached, s.
        time: f64,
        /// The limit.
        max_steps: u64,
    },
}

/// The method's name, for reports.
pub const METHOD_NAME: &str = "rosenbrock-23 (ode23s, L-stable, dense output)";

/// Called with (t, q, v) at every output time; returns `false` to stop early.
pub type Observer<'a> = dyn FnMut(f64, &[f64], &[f64]) -> bool + 'a;

/// Where an integration starts and how often it reports.
#[derive(Debug, Clone, Copy)]
pub struct Span<'a> {
    /// Start time, s.
    pub t0: f64,
    /// End time, s.
    pub t_end: f64,
    /// Output interval, s.
    pub dt_out: f64,
    /// Initial generalized displacements.
    pub q0: &'a [f64],
    /// Initial generalized velocities.
    pub v0: &'a [f64],
}

/// The state where an integration stopped.
#[derive(Debug, Clone, PartialEq)]
pub struct Finish {
    /// Time reached, s.
    pub time: f64,
    /// Generalized displacements.
    pub q: Vec<f64>,
    /// Generalized velocities.
    pub v: Vec<f64>,
    /// Work done.
    pub stats: SolverStats,
}

/// Integrates over `span`, calling `observe(t, q, v)` at t0 + k·dt_out (k ≥ 0, through t_end)
/// with values from the method's continuous extension. `observe` returns `false` to stop early
/// (a stop reason, not an error).
pub fn integrate<S: SecondOrderSystem + ?Sized>(
    system: &mut S,
    span: Span<'_>,
    tol: &Tolerances,
    observe: &mut Observer<'_>,
) -> Result<Finish, IntegrationError> {
    let Span {
        t0,
        t_end,
        dt_out,
        q0,
        v0,
    } = span;
    let n = system.dofs();
    let nn = 2 * n;
    let d = 1.0 / (2.0 + std::f64::consts::SQRT_2);
    let e32 = 6.0 + std::f64::consts::SQRT_2;
    let mut stats = SolverStats::default();

    let mut y = vec![0.0; nn];
    y[..n].copy_from_slice(q0);
    y[n..].copy_from_slice(v0);
    let mut ynew = vec![0.0; nn];
    let mut f0 = vec![0.0; nn];
    let mut f1 = vec![0.0; nn];
    let mut f2 = vec![0.0; nn];
    let mut tdot = vec![0.0; nn];
    let mut k1 = vec![0.0; nn];
    let mut k2 = vec![0.0; nn];
    let mut k3 = vec![0.0; nn];
    let mut tmp = vec![0.0; nn];
    let mut work = vec![0.0; n];
    let mut yout = vec![0.0; nn];

    let rhs = |system: &mut S, t: f64, y: &[f64], out: &mut [f64], stats: &mut SolverStats| {
        out[..n].copy_from_slice(&y[n..]);
        let (q, v) = y.split_at(n);
        system.force_inplace(t, q, v, &mut out[n..]);
        stats.force_evaluations += 1;
    };

    let mut t = t0;
    rhs(system, t, &y, &mut f0, &mut stats);
    let mut h = tol.initial_step.min(tol.max_step).min(t_end - t0);
    let mut next_out = 0u64;
    let out_time = |k: u64| t0 + k as f64 * dt_out;
    // Emit the initial point.
    if !observe(t0, &y[..n], &y[n..]) {
        return Ok(finish(t0, &y, n, stats));
    }
    next_out += 1;

    while t < t_end {
        if stats.steps + stats.rejected_steps >= tol.max_steps {
            return Err(IntegrationError::TooManySteps {
                time: t,
                max_steps: tol.max_steps,
            });
        }
        if t + 1.1 * h >= t_end {
            h = t_end - t;
        }
        let min_step = 16.0 * f64::EPSILON * t.abs().max(1.0);
        if h < min_step {
            return Err(IntegrationError::StepTooSmall { time: t, step: h });
        }
        let c = h * d;
        {
            let (q, v) = y.split_at(n);
            system
                .factor_inplace(t, q, v, c)
                .map_err(|source| IntegrationError::Singular { time: t, source })?;
            tdot[..n].fill(0.0);
            system.force_time_derivative_inplace(t, q, v, &mut tdot[n..]);
        }
        stats.jacobian_evaluations += 1;

        // k1 = W⁻¹ (F0 + h d T)
        for i in 0..nn {
            tmp[i] = f0[i] + c * tdot[i];
        }
        solve_w(system, c, &mut tmp, &mut work);
        k1.copy_from_slice(&tmp);

        // F1 = F(t + h/2, y + h/2 k1)
        for i in 0..nn {
            ynew[i] = y[i] + 0.5 * h * k1[i];
        }
        rhs(system, t + 0.5 * h, &ynew, &mut f1, &mut stats);

        // k2 = W⁻¹ (F1 − M̂ k1) + k1
        mass_big_mul(system, &k1, &mut tmp, &mut work);
        for i in 0..nn {
            tmp[i] = f1[i] - tmp[i];
        }
        solve_w(system, c, &mut tmp, &mut work);
        for i in 0..nn {
            k2[i] = tmp[i] + k1[i];
            ynew[i] = y[i] + h * k2[i];
        }
        let tnew = t + h;
        rhs(system, tnew, &ynew, &mut f2, &mut stats);

        // k3 = W⁻¹ (F2 − e32 (M̂ k2 − F1) − 2 (M̂ k1 − F0) + h d T)
        mass_big_mul(system, &k2, &mut tmp, &mut work);
        mass_big_mul(system, &k1, &mut k3, &mut work);
        for i in 0..nn {
            tmp[i] = f2[i] - e32 * (tmp[i] - f1[i]) - 2.0 * (k3[i] - f0[i]) + c * tdot[i];
        }
        solve_w(system, c, &mut tmp, &mut work);
        k3.copy_from_slice(&tmp);

        let mut err = 0.0_f64;
        let mut finite = true;
        for i in 0..nn {
            let e = h / 6.0 * (k1[i] - 2.0 * k2[i] + k3[i]);
            let scale = tol.absolute + tol.relative * y[i].abs().max(ynew[i].abs());
            let r = e.abs() / scale;
            finite &= ynew[i].is_finite() && e.is_finite();
            err = err.max(r);
        }
        if !finite {
            // Treat as a very large error: shrink hard and retry.
            stats.rejected_steps += 1;
            h *= 0.1;
            continue;
        }
        if err > 1.0 {
            stats.rejected_steps += 1;
            h *= (0.8 * err.powf(-1.0 / 3.0)).max(0.1);
            continue;
        }

        // Accepted: output through the continuous extension on (t, tnew].
        while out_time(next_out) <= tnew * (1.0 + 1e-14) {
            let to = out_time(next_out).min(tnew);
            let s = (to - t) / h;
            let a1 = s * (1.0 - s) / (1.0 - 2.0 * d);
            let a2 = s * (s - 2.0 * d) / (1.0 - 2.0 * d);
            for i in 0..nn {
                yout[i] = y[i] + h * (a1 * k1[i] + a2 * k2[i]);
            }
            next_out += 1;
            if !observe(to, &yout[..n], &yout[n..]) {
                stats.steps += 1;
                return Ok(finish(to, &yout, n, stats));
            }
        }
        stats.steps += 1;
        t = tnew;
        std::mem::swap(&mut y, &mut ynew);
        std::mem::swap(&mut f0, &mut f2);
        if y.iter().any(|x| !x.is_finite()) {
            return Err(IntegrationError::NonFinite { time: t });
        }
        let grow = if err == 0.0 {
            5.0
        } else {
            (0.8 * err.powf(-1.0 / 3.0)).min(5.0)
        };
        h = (h * grow).min(tol.max_step);
    }
    Ok(finish(t, &y, n, stats))
}

fn finish(time: f64, y: &[f64], n: usize, stats: SolverStats) -> Finish {
    Finish {
        time,
        q: y[..n].to_vec(),
        v: y[n..].to_vec(),
        stats,
    }
}

/// out = M̂ x with M̂ = diag(I, M).
fn mass_big_mul<S: SecondOrderSystem + ?Sized>(
    system: &S,
    x: &[f64],
    out: &mut [f64],
    _work: &mut [f64],
) {
    let n = system.dofs();
    out[..n].copy_from_slice(&x[..n]);
    system.mass_mul_inplace(&x[n..], &mut out[n..]);
}

/// Solves W z = b in place, W = M̂ − c J, J = [[0, I], [R_q, R_v]]:
/// z_v = S⁻¹ (b_v + c R_q b_q), z_q = b_q + c z_v.
fn solve_w<S: SecondOrderSystem + ?Sized>(system: &S, c: f64, b: &mut [f64], work: &mut [f64]) {
    let n = system.dofs();
    let (bq, bv) = b.split_at_mut(n);
    system.force_q_jacobian_mul_inplace(bq, work);
    for i in 0..n {
        bv[i] += c * work[i];
    }
    system.solve_inplace(bv);
    for i in 0..n {
        bq[i] += c * bv[i];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linalg::DenseLu;

    /// m q̈ + c q̇ + k q = F sin(ω t): a damped oscillator with a known steady state, and a stiff
    /// variant (c huge) that explicit methods cannot take at large steps.
    struct Oscillator {
        m: f64,
        c: f64,
        k: f64,
        force: f64,
        omega: f64,
        lu: DenseLu,
        jq: f64,
    }

    impl Oscillator {
        fn new(m: f64, c: f64, k: f64, force: f64, omega: f64) -> Self {
            Oscillator {
                m,
                c,
                k,
                force,
                omega,
                lu: DenseLu::new(1),
                jq: 0.0,
            }
        }
    }

    impl SecondOrderSystem for Oscillator {
        fn dofs(&self) -> usize {
            1
        }
        fn mass_mul_inplace(&self, x: &[f64], out: &mut [f64]) {
            out[0] = self.m * x[0];
        }
        fn mass_solve_inplace(&self, x: &mut [f64]) {
            x[0] /= self.m;
        }
        fn force_inplace(&mut self, t: f64, q: &[f64], v: &[f64], out: &mut [f64]) {
            out[0] = self.force * (self.omega * t).sin() - self.c * v[0] - self.k * q[0];
        }
        fn force_time_derivative_inplace(
            &mut self,
            t: f64,
            _q: &[f64],
            _v: &[f64],
            out: &mut [f64],
        ) {
            out[0] = self.force * self.omega * (self.omega * t).cos();
        }
        fn factor_inplace(
            &mut self,
            _t: f64,
            _q: &[f64],
            _v: &[f64],
            c: f64,
        ) -> Result<(), Singular> {
            self.jq = -self.k;
            self.lu.entries_mut()[0] = self.m + c * self.c + c * c * self.k;
            self.lu.factor_inplace()
        }
        fn force_q_jacobian_mul_inplace(&self, x: &[f64], out: &mut [f64]) {
            out[0] = self.jq * x[0];
        }
        fn solve_inplace(&self, x: &mut [f64]) {
            self.lu.solve_inplace(x);
        }
    }

    fn steady_amplitude(o: &Oscillator) -> f64 {
        o.force / ((o.k - o.m * o.omega * o.omega).powi(2) + (o.c * o.omega).powi(2)).sqrt()
    }

    fn run(o: &mut Oscillator, rtol: f64, t_end: f64) -> (f64, SolverStats, Vec<(f64, f64)>) {
        let mut trace = Vec::new();
        let tol = Tolerances {
            relative: rtol,
            absolute: rtol * 1e-2,
            ..Tolerances::default()
        };
        let span = Span {
            t0: 0.0,
            t_end,
            dt_out: 0.01,
            q0: &[0.0],
            v0: &[0.0],
        };
        let end = integrate(o, span, &tol, &mut |t, q, _| {
            trace.push((t, q[0]));
            true
        })
        .unwrap();
        (end.q[0], end.stats, trace)
    }

    #[test]
    fn damped_oscillator_reaches_its_analytic_steady_state() {
        let mut o = Oscillator::new(1.0, 0.4, 4.0, 1.0, 1.5);
        let amplitude = steady_amplitude(&o);
        let (_, _, trace) = run(&mut o, 1e-8, 60.0);
        let late: Vec<f64> = trace
            .iter()
            .filter(|(t, _)| *t > 50.0)
            .map(|p| p.1)
            .collect();
        let max = late.iter().fold(f64::MIN, |a, &b| a.max(b));
        assert!((max / amplitude - 1.0).abs() < 1e-3, "{max} vs {amplitude}");
        // Output arrives exactly on the requested grid.
        for (k, (t, _)) in trace.iter().enumerate() {
            assert!((t - 0.01 * k as f64).abs() < 1e-9);
        }
        assert!((trace.last().unwrap().0 - 60.0).abs() < 1e-9);
    }

    #[test]
    fn global_error_falls_with_the_tolerance() {
        let exact = {
            let mut o = Oscillator::new(1.0, 0.4, 4.0, 1.0, 1.5);
            run(&mut o, 1e-11, 10.0).0
        };
        let err = |rtol: f64| {
            let mut o = Oscillator::new(1.0, 0.4, 4.0, 1.0, 1.5);
            (run(&mut o, rtol, 10.0).0 - exact).abs()
        };
        let (e1, e2) = (err(1e-5), err(1e-7));
        assert!(e2 < e1 / 20.0, "{e1} → {e2}");
    }

    #[test]
    fn stiff_damper_takes_large_steps() {
        // Time constant m/c = 1e-7 s: an explicit method needs ~10⁸ steps for 10 s.
        let mut o = Oscillator::new(1.0, 1e7, 1.0, 1.0, 1.0);
        let (q, stats, _) = run(&mut o, 1e-6, 10.0);
        // Quasi-static: c q̇ ≈ F sin t → q ≈ (1 − cos t)/c.
        let expected = (1.0 - 10.0_f64.cos()) / 1e7;
        assert!(
            (q - expected).abs() < 1e-3 * expected.abs(),
            "{q} vs {expected}"
        );
        assert!(stats.steps < 5_000, "{stats:?}");
    }
}
