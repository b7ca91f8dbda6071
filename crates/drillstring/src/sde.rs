//! Stochastic differential equations dX = f(t, X) dt + g(t, X) dW driven by one scalar Wiener
//! process, and fixed-step schemes for them (Appendix B, Appendix D).
//!
//! Problem, scheme and solve are separate values: an [`SdeProblem`] is plain data that states
//! its interpretation (Itô or Stratonovich) and its kind of noise; a [`Scheme`] declares in its
//! [`SchemeInfo`] what it converges to and for which noise; [`solve`] and
//! [`solve_with_increments`] reject a mismatch with an [`SdeError`] instead of silently
//! producing the other calculus' answer. Schemes step in place on workspaces sized once.
//! This module knows nothing about drill-strings; reference problems with analytic answers are
//! in [`test_models`].

use std::ops::ControlFlow;

use crate::rng::NoiseStream;

/// How the stochastic integral ∫ g dW is read (Appendix B.2.1, Eqs B.14–B.18).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum Interpretation {
    /// Left-point Riemann sums, λ = 0 in Eq. (B.14); non-anticipating (Eq B.19).
    Ito,
    /// Mid-point sums, λ = ½ in Eq. (B.14); obeys the ordinary chain rule.
    Stratonovich,
}

/// The kind of noise of a problem with one scalar Wiener process.
///
/// With a single Wiener process the noise is always commutative, so the usual further
/// distinctions (diagonal, general matrix noise) do not arise here.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum NoiseKind {
    /// g depends on t only. Itô and Stratonovich readings then coincide.
    Additive,
    /// g depends on the state.
    Multiplicative,
}

/// The set of noise kinds a scheme supports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct NoiseKinds {
    /// Supports [`NoiseKind::Additive`].
    pub additive: bool,
    /// Supports [`NoiseKind::Multiplicative`].
    pub multiplicative: bool,
}

impl NoiseKinds {
    /// Both kinds of scalar noise.
    pub const ALL: NoiseKinds = NoiseKinds {
        additive: true,
        multiplicative: true,
    };

    /// Whether `kind` is in the set.
    pub fn contains(&self, kind: NoiseKind) -> bool {
        match kind {
            NoiseKind::Additive => self.additive,
            NoiseKind::Multiplicative => self.multiplicative,
        }
    }
}

/// What a scheme converges to and how fast, as declared by the scheme.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SchemeInfo {
    /// Short name, e.g. `"euler-maruyama"`.
    pub name: &'static str,
    /// The calculus whose solution the scheme approximates.
    pub interpretation: Interpretation,
    /// Strong order γ (E|X_N − X(T)| ≤ CΔ^γ, Eq B.83) for multiplicative noise.
    pub strong_order: f64,
    /// Strong order for additive noise.
    pub strong_order_additive: f64,
    /// Weak order (|E p(X_N) − E p(X(T))| ≤ CΔ^γ, Eq B.84) for smooth p.
    pub weak_order: f64,
    /// Noise kinds the scheme supports.
    pub noise: NoiseKinds,
    /// One line on the method and its reference.
    pub description: &'static str,
}

impl SchemeInfo {
    /// The strong order that applies to problems with noise of `kind`.
    pub fn strong_order_for(&self, kind: NoiseKind) -> f64 {
        match kind {
            NoiseKind::Additive => self.strong_order_additive,
            NoiseKind::Multiplicative => self.strong_order,
        }
    }
}

/// dX = f(t, X) dt + g(t, X) dW with one scalar Wiener process W; X and g have `dim()`
/// components. Time in s; the units of X are the problem's.
pub trait SdeProblem {
    /// Number of state components.
    fn dim(&self) -> usize;
    /// Writes the drift f(t, x) into `out` (length `dim()`).
    fn drift_inplace(&self, t: f64, x: &[f64], out: &mut [f64]);
    /// Writes the diffusion g(t, x) into `out` (length `dim()`).
    fn diffusion_inplace(&self, t: f64, x: &[f64], out: &mut [f64]);
    /// Whether g dW is an Itô or a Stratonovich differential.
    fn interpretation(&self) -> Interpretation;
    /// Whether g depends on the state.
    fn noise_kind(&self) -> NoiseKind;
}

/// A one-step method for [`SdeProblem`]s.
pub trait Scheme {
    /// Buffers the scheme needs, sized once per problem dimension so stepping allocates nothing.
    type Workspace;
    /// Capabilities, checked by [`solve`].
    fn info(&self) -> SchemeInfo;
    /// A workspace for problems of dimension `dim`.
    fn workspace(&self, dim: usize) -> Self::Workspace;
    /// Advances `x` from t to t + dt in place, with Brownian increment `dw` ~ N(0, dt).
    fn step_inplace<P: SdeProblem + ?Sized>(
        &self,
        problem: &P,
        t: f64,
        x: &mut [f64],
        dt: f64,
        dw: f64,
        workspace: &mut Self::Workspace,
    );
}

/// Drift and diffusion at the start of the step, plus one predictor stage.
#[derive(Debug, Clone)]
pub struct StageWorkspace {
    drift: Vec<f64>,
    diffusion: Vec<f64>,
    predictor: Vec<f64>,
    stage_values: Vec<f64>,
}

impl StageWorkspace {
    fn new(dim: usize) -> StageWorkspace {
        StageWorkspace {
            drift: vec![0.0; dim],
            diffusion: vec![0.0; dim],
            predictor: vec![0.0; dim],
            stage_values: vec![0.0; dim],
        }
    }
}

/// Euler–Maruyama, Eq. (B.81): X⁺ = X + f(t, X)Δ + g(t, X)ΔW.
///
/// Itô (coefficients at the left point). Strong order ½ for multiplicative noise and 1 for
/// additive noise, weak order 1 (Kloeden & Platen, *Numerical Solution of SDEs*, 1992,
/// §§10.2, 14.1). [`crate::verify`] checks strong ½ and weak 1 on geometric Brownian motion
/// (Fig B.6).
#[derive(Debug, Clone, Copy, Default)]
pub struct EulerMaruyama;

impl Scheme for EulerMaruyama {
    type Workspace = StageWorkspace;

    fn info(&self) -> SchemeInfo {
        SchemeInfo {
            name: "euler-maruyama",
            interpretation: Interpretation::Ito,
            strong_order: 0.5,
            strong_order_additive: 1.0,
            weak_order: 1.0,
            noise: NoiseKinds::ALL,
            description: "Euler–Maruyama, Eq. (B.81); Kloeden & Platen (1992) §10.2",
        }
    }

    fn workspace(&self, dim: usize) -> StageWorkspace {
        StageWorkspace::new(dim)
    }

    fn step_inplace<P: SdeProblem + ?Sized>(
        &self,
        problem: &P,
        t: f64,
        x: &mut [f64],
        dt: f64,
        dw: f64,
        ws: &mut StageWorkspace,
    ) {
        problem.drift_inplace(t, x, &mut ws.drift);
        problem.diffusion_inplace(t, x, &mut ws.diffusion);
        for ((xi, f), g) in x.iter_mut().zip(&ws.drift).zip(&ws.diffusion) {
            *xi += f * dt + g * dw;
        }
    }
}

/// The dissertation's modified Heun method, Eq. (D.3):
/// X̄ = X + f(tᵢ, X)Δ + g(tᵢ, X)ΔW,
/// X⁺ = X + ½[f(tᵢ, X) + f(tᵢ₊₁, X̄)]Δ + g(tᵢ, X)ΔW.
///
/// The drift is averaged as in Heun's ODE method, the diffusion is taken at the left point only,
/// so the scheme is Itô-consistent for any noise (the formal Heun generalisation, Eq D.2, is
/// not). The corrector drift is evaluated at tᵢ₊₁ (SPEC §4 item 4; D.3 prints tᵢ). Orders:
/// strong ½ for multiplicative noise, strong 1 for additive noise, weak 1
/// (Gard, *Introduction to Stochastic Differential Equations*, 1988, dissertation ref. \[85\]; Kloeden & Platen
/// 1992 §15.1). [`crate::verify`] checks strong order 1 on the additive linear test problem.
#[derive(Debug, Clone, Copy, Default)]
pub struct ModifiedHeun;

impl Scheme for ModifiedHeun {
    type Workspace = StageWorkspace;

    fn info(&self) -> SchemeInfo {
        SchemeInfo {
            name: "modified-heun",
            interpretation: Interpretation::Ito,
            strong_order: 0.5,
            strong_order_additive: 1.0,
            weak_order: 1.0,
            noise: NoiseKinds::ALL,
            description: "modified Heun (Itô predictor–corrector on the drift), Eq. (D.3); Gard (1988)",
        }
    }

    fn workspace(&self, dim: usize) -> StageWorkspace {
        StageWorkspace::new(dim)
    }

    fn step_inplace<P: SdeProblem + ?Sized>(
        &self,
        problem: &P,
        t: f64,
        x: &mut [f64],
        dt: f64,
        dw: f64,
        ws: &mut StageWorkspace,
    ) {
        problem.drift_inplace(t, x, &mut ws.drift);
        problem.diffusion_inplace(t, x, &mut ws.diffusion);
        for (((p, xi), f), g) in ws
            .predictor
            .iter_mut()
            .zip(&*x)
            .zip(&ws.drift)
            .zip(&ws.diffusion)
        {
            *p = xi + f * dt + g * dw;
        }
        problem.drift_inplace(t + dt, &ws.predictor, &mut ws.stage_values);
        for (((xi, f0), f1), g) in x
            .iter_mut()
            .zip(&ws.drift)
            .zip(&ws.stage_values)
            .zip(&ws.diffusion)
        {
            *xi += 0.5 * (f0 + f1) * dt + g * dw;
        }
    }
}

/// Heun's method for Stratonovich SDEs (the formal generalisation, Eq. D.2):
/// X̄ = X + fΔ + gΔW, X⁺ = X + ½[f(X) + f(X̄)]Δ + ½[g(X) + g(X̄)]ΔW, stages at tᵢ and tᵢ₊₁.
///
/// Averaging g over the step reads the integral at the mid-point, so it converges to the
/// Stratonovich solution (Eq B.18), not the Itô one; for scalar noise it has strong order 1
/// (W. Rümelin, SIAM J. Numer. Anal. 19(3), 1982) and weak order 1. [`crate::verify`] shows it
/// reproduces ∫W∘dW = W²/2 exactly, against EM's (W² − T)/2.
#[derive(Debug, Clone, Copy, Default)]
pub struct StratonovichHeun;

impl Scheme for StratonovichHeun {
    type Workspace = StageWorkspace;

    fn info(&self) -> SchemeInfo {
        SchemeInfo {
            name: "stratonovich-heun",
            interpretation: Interpretation::Stratonovich,
            strong_order: 1.0,
            strong_order_additive: 1.0,
            weak_order: 1.0,
            noise: NoiseKinds::ALL,
            description: "Heun for Stratonovich SDEs, Eq. (D.2); Rümelin (1982)",
        }
    }

    fn workspace(&self, dim: usize) -> StageWorkspace {
        StageWorkspace::new(dim)
    }

    fn step_inplace<P: SdeProblem + ?Sized>(
        &self,
        problem: &P,
        t: f64,
        x: &mut [f64],
        dt: f64,
        dw: f64,
        ws: &mut StageWorkspace,
    ) {
        problem.drift_inplace(t, x, &mut ws.drift);
        problem.diffusion_inplace(t, x, &mut ws.diffusion);
        for (((p, xi), f), g) in ws
            .predictor
            .iter_mut()
            .zip(&*x)
            .zip(&ws.drift)
            .zip(&ws.diffusion)
        {
            *p = xi + f * dt + g * dw;
        }
        // The predictor's drift is accumulated into the start-of-step buffers before its
        // diffusion overwrites the stage buffer, so one stage buffer suffices.
        problem.drift_inplace(t + dt, &ws.predictor, &mut ws.stage_values);
        for (f0, f1) in ws.drift.iter_mut().zip(&ws.stage_values) {
            *f0 += f1;
        }
        problem.diffusion_inplace(t + dt, &ws.predictor, &mut ws.stage_values);
        for (((xi, f), g0), g1) in x
            .iter_mut()
            .zip(&ws.drift)
            .zip(&ws.diffusion)
            .zip(&ws.stage_values)
        {
            *xi += 0.5 * (f * dt + (g0 + g1) * dw);
        }
    }
}

/// Why [`solve`] refused to run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SdeError {
    /// The scheme approximates the other calculus, and the noise is not additive (for additive
    /// noise Itô and Stratonovich solutions coincide).
    #[error(
        "scheme {scheme} is {scheme_interpretation:?} but the problem is {problem_interpretation:?} with multiplicative noise: it would converge to the other calculus' solution"
    )]
    InterpretationMismatch {
        /// Scheme name.
        scheme: &'static str,
        /// What the scheme approximates.
        scheme_interpretation: Interpretation,
        /// What the problem states.
        problem_interpretation: Interpretation,
    },
    /// The scheme does not support the problem's noise.
    #[error("scheme {scheme} does not support {noise:?} noise")]
    UnsupportedNoise {
        /// Scheme name.
        scheme: &'static str,
        /// The problem's noise kind.
        noise: NoiseKind,
    },
    /// The initial state does not have `dim()` components.
    #[error("initial state has {found} components, the problem has {expected}")]
    Dimension {
        /// `problem.dim()`.
        expected: usize,
        /// `x0.len()`.
        found: usize,
    },
    /// A step that is not positive and finite.
    #[error("time step dt = {dt} s must be positive and finite")]
    TimeStep {
        /// The rejected step (s).
        dt: f64,
    },
}

/// How a solve ended. Both are expected outcomes, not errors.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum StopReason {
    /// All requested steps were taken.
    Completed,
    /// The observer returned [`ControlFlow::Break`].
    Observer,
    /// A state component became NaN or infinite (the sample diverged); the state is the first
    /// non-finite one.
    NonFinite,
}

/// The state where a solve stopped.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution {
    /// Final state.
    pub state: Vec<f64>,
    /// Final time (s).
    pub time: f64,
    /// Steps taken.
    pub steps: usize,
    /// Why it stopped.
    pub stop: StopReason,
}

/// Checks that `scheme` may solve `problem` from `x0` with step `dt`.
fn check_compatible<P: SdeProblem + ?Sized, S: Scheme>(
    problem: &P,
    scheme: &S,
    x0: &[f64],
    dt: f64,
) -> Result<(), SdeError> {
    let info = scheme.info();
    let noise = problem.noise_kind();
    if !info.noise.contains(noise) {
        return Err(SdeError::UnsupportedNoise {
            scheme: info.name,
            noise,
        });
    }
    if info.interpretation != problem.interpretation() && noise != NoiseKind::Additive {
        return Err(SdeError::InterpretationMismatch {
            scheme: info.name,
            scheme_interpretation: info.interpretation,
            problem_interpretation: problem.interpretation(),
        });
    }
    if x0.len() != problem.dim() {
        return Err(SdeError::Dimension {
            expected: problem.dim(),
            found: x0.len(),
        });
    }
    if !(dt > 0.0 && dt.is_finite()) {
        return Err(SdeError::TimeStep { dt });
    }
    Ok(())
}

/// Integrates `problem` with `scheme` from `x0` at `t0` over `n_steps` steps of `dt` seconds,
/// drawing ΔW = √dt·ξ from `noise` (one normal per step).
///
/// `observer(step, t, x)` sees the initial state (step 0) and the state after every step and may
/// stop the run with [`ControlFlow::Break`]. The run also stops at the first non-finite state.
/// Fails before stepping if the scheme does not fit the problem (see [`SdeError`]).
#[allow(clippy::too_many_arguments)] // the brief's signature: problem, scheme, grid, noise, observer
pub fn solve<P, S, O>(
    problem: &P,
    scheme: &S,
    x0: &[f64],
    t0: f64,
    dt: f64,
    n_steps: usize,
    noise: &mut NoiseStream,
    observer: O,
) -> Result<Solution, SdeError>
where
    P: SdeProblem + ?Sized,
    S: Scheme,
    O: FnMut(usize, f64, &[f64]) -> ControlFlow<()>,
{
    check_compatible(problem, scheme, x0, dt)?;
    let sqrt_dt = dt.sqrt();
    Ok(integrate(
        problem,
        scheme,
        x0,
        t0,
        dt,
        (0..n_steps).map(|_| sqrt_dt * noise.next_normal()),
        observer,
    ))
}

/// Like [`solve`], with the Brownian increments given: one step per element of `increments`.
///
/// Convergence studies use this to run nested grids on the same Brownian path, the coarse
/// increments being sums of the fine ones ([`coarsen_increments_inplace`]).
pub fn solve_with_increments<P, S, O>(
    problem: &P,
    scheme: &S,
    x0: &[f64],
    t0: f64,
    dt: f64,
    increments: &[f64],
    observer: O,
) -> Result<Solution, SdeError>
where
    P: SdeProblem + ?Sized,
    S: Scheme,
    O: FnMut(usize, f64, &[f64]) -> ControlFlow<()>,
{
    check_compatible(problem, scheme, x0, dt)?;
    Ok(integrate(
        problem,
        scheme,
        x0,
        t0,
        dt,
        increments.iter().copied(),
        observer,
    ))
}

/// The stepping loop shared by both entry points; arguments already checked.
fn integrate<P, S, O>(
    problem: &P,
    scheme: &S,
    x0: &[f64],
    t0: f64,
    dt: f64,
    increments: impl Iterator<Item = f64>,
    mut observer: O,
) -> Solution
where
    P: SdeProblem + ?Sized,
    S: Scheme,
    O: FnMut(usize, f64, &[f64]) -> ControlFlow<()>,
{
    let mut x = x0.to_vec();
    let mut workspace = scheme.workspace(problem.dim());
    let mut time = t0;
    let mut steps = 0;
    if observer(0, time, &x).is_break() {
        return Solution {
            state: x,
            time,
            steps,
            stop: StopReason::Observer,
        };
    }
    for dw in increments {
        scheme.step_inplace(problem, time, &mut x, dt, dw, &mut workspace);
        steps += 1;
        // t0 + k·dt rather than repeated addition, so long runs do not drift off the grid.
        time = t0 + steps as f64 * dt;
        if x.iter().any(|v| !v.is_finite()) {
            return Solution {
                state: x,
                time,
                steps,
                stop: StopReason::NonFinite,
            };
        }
        if observer(steps, time, &x).is_break() {
            return Solution {
                state: x,
                time,
                steps,
                stop: StopReason::Observer,
            };
        }
    }
    Solution {
        state: x,
        time,
        steps,
        stop: StopReason::Completed,
    }
}

/// Writes into `coarse` the increments of the grid `factor` times coarser: each is the sum of
/// `factor` consecutive fine increments, so both grids follow the same Brownian path. A trailing
/// partial group is dropped.
pub fn coarsen_increments_inplace(fine: &[f64], factor: usize, coarse: &mut Vec<f64>) {
    coarse.clear();
    if factor == 0 {
        return;
    }
    coarse.extend(fine.chunks_exact(factor).map(|c| c.iter().sum::<f64>()));
}

/// Reference problems with analytic answers, shared by tests and [`crate::verify`].
pub mod test_models {
    use super::{Interpretation, NoiseKind, SdeProblem};
    use crate::process::Process;
    use crate::rng::NoiseStream;

    /// Geometric Brownian motion, Eq. (B.82): dX = λX dt + μX dW (Itô).
    ///
    /// X(T) = X₀ exp((λ − μ²/2)T + μW(T)) and E X(T) = X₀ e^{λT} (Eq B.67). Appendix B uses
    /// λ = 2, μ = 1 (strong test) and μ = 0.11 (weak test), X₀ = 1, T = 1.
    #[derive(Debug, Clone, Copy, PartialEq)]
    pub struct GeometricBrownianMotion {
        /// Growth rate λ (1/s).
        pub lambda: f64,
        /// Volatility μ (1/√s).
        pub mu: f64,
    }

    impl GeometricBrownianMotion {
        /// Exact solution at time `t` given W(t) = `w_t`.
        pub fn exact(&self, x0: f64, t: f64, w_t: f64) -> f64 {
            x0 * ((self.lambda - 0.5 * self.mu * self.mu) * t + self.mu * w_t).exp()
        }

        /// E X(t) = X₀ e^{λt}.
        pub fn exact_mean(&self, x0: f64, t: f64) -> f64 {
            x0 * (self.lambda * t).exp()
        }
    }

    impl SdeProblem for GeometricBrownianMotion {
        fn dim(&self) -> usize {
            1
        }
        fn drift_inplace(&self, _t: f64, x: &[f64], out: &mut [f64]) {
            out[0] = self.lambda * x[0];
        }
        fn diffusion_inplace(&self, _t: f64, x: &[f64], out: &mut [f64]) {
            out[0] = self.mu * x[0];
        }
        fn interpretation(&self) -> Interpretation {
            Interpretation::Ito
        }
        fn noise_kind(&self) -> NoiseKind {
            NoiseKind::Multiplicative
        }
    }

    /// Linear SDE with additive noise: dX = λX dt + σ dW. With λ = −b₁, σ = b₂ it is the
    /// OU process of Eq. (4.9).
    #[derive(Debug, Clone, Copy, PartialEq)]
    pub struct LinearAdditive {
        /// Rate λ (1/s).
        pub lambda: f64,
        /// Noise intensity σ (units of X per √s).
        pub sigma: f64,
    }

    impl LinearAdditive {
        /// E X(t) = X₀ e^{λt}.
        pub fn exact_mean(&self, x0: f64, t: f64) -> f64 {
            x0 * (self.lambda * t).exp()
        }

        /// Var X(t) = σ²(e^{2λt} − 1)/(2λ); for λ = −b₁ this is Eq. (4.11).
        pub fn exact_variance(&self, t: f64) -> f64 {
            let x = 2.0 * self.lambda * t;
            let relative = if x == 0.0 { 1.0 } else { x.exp_m1() / x };
            self.sigma * self.sigma * t * relative
        }

        /// Draws, for one step of `dt`, the Brownian increment ΔW and the stochastic integral
        /// I = ∫₀^{dt} e^{λ(dt−s)} dW(s) jointly (they are correlated Gaussians), so that the
        /// exact solution can be advanced by [`Self::exact_step`] on the same Brownian path
        /// the schemes see: Var ΔW = dt, Var I = (e^{2λdt} − 1)/(2λ), Cov = (e^{λdt} − 1)/λ.
        pub fn sample_increment(&self, dt: f64, stream: &mut NoiseStream) -> (f64, f64) {
            let ratio = |x: f64| if x == 0.0 { 1.0 } else { x.exp_m1() / x };
            let var_i = dt * ratio(2.0 * self.lambda * dt);
            let cov = dt * ratio(self.lambda * dt);
            // Cholesky factor of [[dt, cov], [cov, var_i]].
            let l21 = cov / dt.sqrt();
            let l22 = (var_i - l21 * l21).max(0.0).sqrt();
            let (z1, z2) = (stream.next_normal(), stream.next_normal());
            (dt.sqrt() * z1, l21 * z1 + l22 * z2)
        }

        /// Exact transition X⁺ = e^{λdt} X + σ I, with I from [`Self::sample_increment`].
        pub fn exact_step(&self, x: f64, dt: f64, integral: f64) -> f64 {
            (self.lambda * dt).exp() * x + self.sigma * integral
        }
    }

    impl SdeProblem for LinearAdditive {
        fn dim(&self) -> usize {
            1
        }
        fn drift_inplace(&self, _t: f64, x: &[f64], out: &mut [f64]) {
            out[0] = self.lambda * x[0];
        }
        fn diffusion_inplace(&self, _t: f64, _x: &[f64], out: &mut [f64]) {
            out[0] = self.sigma;
        }
        fn interpretation(&self) -> Interpretation {
            Interpretation::Ito
        }
        fn noise_kind(&self) -> NoiseKind {
            NoiseKind::Additive
        }
    }

    /// The pair X = (W, ∫₀ᵗ W dW): dX₁ = dW, dX₂ = X₁ dW, read in the stated calculus.
    ///
    /// From X(0) = 0: X₂(T) = (W(T)² − T)/2 for Itô (Eq B.17) and W(T)²/2 for Stratonovich
    /// (Eq B.18).
    #[derive(Debug, Clone, Copy, PartialEq)]
    pub struct BrownianIntegral {
        /// Which calculus the integral is read in.
        pub interpretation: Interpretation,
    }

    impl BrownianIntegral {
        /// ∫₀ᵀ W dW for W(T) = `w_t`, Eq. (B.17) or (B.18).
        pub fn exact(&self, t: f64, w_t: f64) -> f64 {
            match self.interpretation {
                Interpretation::Ito => 0.5 * (w_t * w_t - t),
                Interpretation::Stratonovich => 0.5 * w_t * w_t,
            }
        }
    }

    impl SdeProblem for BrownianIntegral {
        fn dim(&self) -> usize {
            2
        }
        fn drift_inplace(&self, _t: f64, _x: &[f64], out: &mut [f64]) {
            out.fill(0.0);
        }
        fn diffusion_inplace(&self, _t: f64, x: &[f64], out: &mut [f64]) {
            out[0] = 1.0;
            out[1] = x[0];
        }
        fn interpretation(&self) -> Interpretation {
            self.interpretation
        }
        fn noise_kind(&self) -> NoiseKind {
            NoiseKind::Multiplicative
        }
    }

    /// A [`Process`] at a constant bit speed as a one-dimensional Itô SDE, so the schemes can be
    /// checked against the process' exact moments (Eq 4.11) and spectrum (Eq 4.4).
    #[derive(Debug, Clone, Copy, PartialEq)]
    pub struct ProcessAtConstantSpeed<P> {
        /// The process.
        pub process: P,
        /// Frozen bit speed w (rad/s).
        pub bit_speed: f64,
    }

    impl<P: Process> SdeProblem for ProcessAtConstantSpeed<P> {
        fn dim(&self) -> usize {
            1
        }
        fn drift_inplace(&self, _t: f64, x: &[f64], out: &mut [f64]) {
            out[0] = self.process.drift(x[0], self.bit_speed);
        }
        fn diffusion_inplace(&self, _t: f64, x: &[f64], out: &mut [f64]) {
            out[0] = self.process.diffusion(x[0], self.bit_speed);
        }
        fn interpretation(&self) -> Interpretation {
            Interpretation::Ito
        }
        fn noise_kind(&self) -> NoiseKind {
            // σ(w) does not depend on H for linear processes (Process::diffusion).
            NoiseKind::Additive
        }
    }
}

#[cfg(test)]
mod tests {
    use super::test_models::*;
    use super::*;

    fn no_observer(_: usize, _: f64, _: &[f64]) -> ControlFlow<()> {
        ControlFlow::Continue(())
    }

    /// The shared checks every scheme must pass: declared capabilities are consistent, the
    /// deterministic limit is at least first order, pure additive noise is added exactly, and
    /// the same noise stream reproduces the same path.
    fn check_scheme<S: Scheme>(scheme: &S) {
        let info = scheme.info();
        assert!(info.strong_order > 0.0 && info.weak_order >= info.strong_order);
        assert!(info.strong_order_additive >= info.strong_order);
        assert_eq!(
            info.strong_order_for(NoiseKind::Additive),
            info.strong_order_additive
        );
        // Deterministic limit: dX = λX dt, one step must be at least first order.
        let p = LinearAdditive {
            lambda: -1.0,
            sigma: 0.0,
        };
        let mut x = [1.0];
        let mut ws = scheme.workspace(1);
        scheme.step_inplace(&p, 0.0, &mut x, 1e-3, 0.0, &mut ws);
        assert!(
            (x[0] - (-1e-3f64).exp()).abs() < 1e-6,
            "{}: {}",
            info.name,
            x[0]
        );
        // Pure noise, additive: X⁺ = X + σΔW exactly, for either calculus.
        let p = LinearAdditive {
            lambda: 0.0,
            sigma: 2.0,
        };
        let mut x = [0.5];
        scheme.step_inplace(&p, 0.0, &mut x, 1e-2, 0.3, &mut ws);
        assert!((x[0] - 1.1).abs() < 1e-15, "{}: {}", info.name, x[0]);
        // Reproducible: the same stream gives the same path.
        let gbm = GeometricBrownianMotion {
            lambda: 2.0,
            mu: 1.0,
        };
        if info.interpretation == Interpretation::Ito {
            let run = || {
                let mut s = NoiseStream::new(3, 1, 0);
                solve(&gbm, scheme, &[1.0], 0.0, 1e-3, 1000, &mut s, no_observer)
            };
            assert_eq!(run(), run());
        }
    }

    #[test]
    fn every_scheme_passes_the_shared_checks() {
        check_scheme(&EulerMaruyama);
        check_scheme(&ModifiedHeun);
        check_scheme(&StratonovichHeun);
    }

    #[test]
    fn modified_heun_is_eq_d3() {
        // One step on GBM by hand: X̄ = X + λXΔ + μXΔW; X⁺ = X + ½(λX + λX̄)Δ + μXΔW.
        let (lambda, mu, x0, dt, dw) = (2.0, 1.0, 1.5, 0.01, 0.07);
        let gbm = GeometricBrownianMotion { lambda, mu };
        let mut x = [x0];
        ModifiedHeun.step_inplace(&gbm, 0.0, &mut x, dt, dw, &mut ModifiedHeun.workspace(1));
        let predictor = x0 + lambda * x0 * dt + mu * x0 * dw;
        let expected = x0 + 0.5 * (lambda * x0 + lambda * predictor) * dt + mu * x0 * dw;
        assert_eq!(x[0], expected);
    }

    #[test]
    fn solve_rejects_mismatched_scheme_and_problem() {
        let ito = BrownianIntegral {
            interpretation: Interpretation::Ito,
        };
        let strat = BrownianIntegral {
            interpretation: Interpretation::Stratonovich,
        };
        let mut s = NoiseStream::new(0, 0, 0);
        assert_eq!(
            solve(
                &ito,
                &StratonovichHeun,
                &[0.0, 0.0],
                0.0,
                0.01,
                10,
                &mut s,
                no_observer
            ),
            Err(SdeError::InterpretationMismatch {
                scheme: "stratonovich-heun",
                scheme_interpretation: Interpretation::Stratonovich,
                problem_interpretation: Interpretation::Ito,
            })
        );
        for err in [
            solve_with_increments(
                &strat,
                &EulerMaruyama,
                &[0.0; 2],
                0.0,
                0.1,
                &[0.1],
                no_observer,
            ),
            solve_with_increments(
                &strat,
                &ModifiedHeun,
                &[0.0; 2],
                0.0,
                0.1,
                &[0.1],
                no_observer,
            ),
        ] {
            assert!(matches!(err, Err(SdeError::InterpretationMismatch { .. })));
        }
        // Additive noise: both calculi agree, so any scheme may solve it.
        let ou = LinearAdditive {
            lambda: -1.0,
            sigma: 0.05,
        };
        assert!(
            solve_with_increments(
                &ou,
                &StratonovichHeun,
                &[0.0],
                0.0,
                0.1,
                &[0.1],
                no_observer
            )
            .is_ok()
        );
        assert_eq!(
            solve_with_increments(
                &ou,
                &EulerMaruyama,
                &[0.0, 1.0],
                0.0,
                0.1,
                &[0.1],
                no_observer
            ),
            Err(SdeError::Dimension {
                expected: 1,
                found: 2
            })
        );
        assert_eq!(
            solve_with_increments(&ou, &EulerMaruyama, &[0.0], 0.0, -0.1, &[0.1], no_observer),
            Err(SdeError::TimeStep { dt: -0.1 })
        );
    }

    /// A scheme that declares additive noise only, to show the noise-kind check.
    struct AdditiveOnly;
    impl Scheme for AdditiveOnly {
        type Workspace = StageWorkspace;
        fn info(&self) -> SchemeInfo {
            SchemeInfo {
                noise: NoiseKinds {
                    additive: true,
                    multiplicative: false,
                },
                name: "additive-only",
                ..EulerMaruyama.info()
            }
        }
        fn workspace(&self, dim: usize) -> StageWorkspace {
            StageWorkspace::new(dim)
        }
        fn step_inplace<P: SdeProblem + ?Sized>(
            &self,
            problem: &P,
            t: f64,
            x: &mut [f64],
            dt: f64,
            dw: f64,
            ws: &mut StageWorkspace,
        ) {
            EulerMaruyama.step_inplace(problem, t, x, dt, dw, ws);
        }
    }

    #[test]
    fn solve_rejects_unsupported_noise() {
        let gbm = GeometricBrownianMotion {
            lambda: 1.0,
            mu: 1.0,
        };
        assert_eq!(
            solve_with_increments(&gbm, &AdditiveOnly, &[1.0], 0.0, 0.1, &[0.1], no_observer),
            Err(SdeError::UnsupportedNoise {
                scheme: "additive-only",
                noise: NoiseKind::Multiplicative,
            })
        );
    }

    #[test]
    fn observer_and_divergence_stop_the_run() {
        let gbm = GeometricBrownianMotion {
            lambda: 1.0,
            mu: 1.0,
        };
        let mut seen = Vec::new();
        let sol = solve_with_increments(
            &gbm,
            &EulerMaruyama,
            &[1.0],
            2.0,
            0.5,
            &[0.0; 10],
            |k, t, _| {
                seen.push((k, t));
                if k == 3 {
                    ControlFlow::Break(())
                } else {
                    ControlFlow::Continue(())
                }
            },
        )
        .expect("compatible");
        assert_eq!(sol.stop, StopReason::Observer);
        assert_eq!(seen, vec![(0, 2.0), (1, 2.5), (2, 3.0), (3, 3.5)]);
        let blow_up = GeometricBrownianMotion {
            lambda: 1e300,
            mu: 0.0,
        };
        let sol = solve_with_increments(
            &blow_up,
            &EulerMaruyama,
            &[1.0],
            0.0,
            10.0,
            &[0.0; 5],
            no_observer,
        )
        .expect("compatible");
        // Step 1 reaches 1e301; step 2 overflows to +∞.
        assert_eq!((sol.stop, sol.steps), (StopReason::NonFinite, 2));
    }

    #[test]
    fn coarse_increments_are_sums_of_fine_ones() {
        let fine = [1.0, 2.0, 3.0, 4.0, 5.0];
        let mut coarse = Vec::new();
        coarsen_increments_inplace(&fine, 2, &mut coarse);
        assert_eq!(coarse, vec![3.0, 7.0]);
    }

    #[test]
    fn linear_additive_exact_increments_have_the_right_covariance() {
        let p = LinearAdditive {
            lambda: -1.0,
            sigma: 1.0,
        };
        let dt = 0.1;
        let n = 200_000;
        let mut s = NoiseStream::new(5, 0, 0);
        let (mut vw, mut vi, mut c) = (0.0, 0.0, 0.0);
        for _ in 0..n {
            let (w, i) = p.sample_increment(dt, &mut s);
            vw += w * w;
            vi += i * i;
            c += w * i;
        }
        let nf = n as f64;
        let expected_vi = -(-0.2f64).exp_m1() / 2.0;
        let expected_c = -(-0.1f64).exp_m1();
        assert!((vw / nf / dt - 1.0).abs() < 0.02);
        assert!((vi / nf / expected_vi - 1.0).abs() < 0.02);
        assert!((c / nf / expected_c - 1.0).abs() < 0.02);
        assert!((p.exact_variance(3.0) - (1.0 - (-6.0f64).exp()) / 2.0).abs() < 1e-15);
    }
}
