//! The stochastic drill-string of Chapter 4: the reduced model of Eq (4.30) with the random
//! cutting coefficient A4(t) = a4m (h + H(t))² (Eqs 4.2, 4.12, 4.23), and the time-stepping
//! schemes that integrate it.
//!
//! The state is X = [η, η̇, H]: the decoupled modal coordinates of the reduced model
//! ([`Decoupled`]) and the process H. Three schemes are offered as values that declare their
//! properties ([`SchemeChoice::info`]):
//!
//! - `exponential-implicit` (default): the linear modal part is integrated exactly over each
//!   step (with the affine top-drive forcing exact too), the bit forces are held at their
//!   end-of-step value and solved implicitly (a 3-unknown Newton iteration on the bit motion),
//!   and H advances by its exact Gaussian transition with the bit speed frozen at the start of
//!   the step (Itô). The 1/(a2 Z²) axial damper that makes explicit schemes unstable when the
//!   bit nearly sticks (SPEC §2) is therefore treated implicitly: the scheme is unconditionally
//!   stable for it.
//! - `modified-heun`: the dissertation's Eq (D.3) on the whole state;
//! - `euler-maruyama`: Eq (B.81) on the whole state.

use crate::bit_rock::{BitLoad, BitMotion, BitRockLaw};
use crate::modal::Decoupled;
use crate::process::Process;
use crate::sde::{
    EulerMaruyama, Interpretation, ModifiedHeun, NoiseKind, NoiseKinds, Scheme, SchemeInfo,
    SdeProblem, StageWorkspace,
};

/// The reduced drill-string with a stochastic cutting coefficient, as an Itô SDE
/// dX = f(t, X) dt + g(t, X) dW for the generic schemes.
#[derive(Debug, Clone, Copy)]
pub struct StochasticDrillString<'a, L: BitRockLaw + ?Sized, P: Process + ?Sized> {
    /// The decoupled reduced model.
    pub model: &'a Decoupled,
    /// The bit–rock law; its cutting coefficient is scaled by A4(t)/a4.
    pub law: &'a L,
    /// The process H.
    pub process: &'a P,
    /// a4m divided by the law's own cutting coefficient (1 when a4 = a4m).
    pub cutting_ratio: f64,
    /// The offset h of Eq (4.2), `process.h()`.
    pub offset: f64,
    /// Top speed Ω, rad/s.
    pub top_speed: f64,
}

impl<L: BitRockLaw + ?Sized, P: Process + ?Sized> StochasticDrillString<'_, L, P> {
    /// Number of modes n; the state has 2n + 1 entries.
    pub fn modes(&self) -> usize {
        self.model.len()
    }

    /// The factor multiplying the law's cutting coefficient: A4/a4 = (a4m/a4)(h + H)².
    #[inline]
    pub fn cutting_factor(&self, h_value: f64) -> f64 {
        let s = self.offset + h_value;
        self.cutting_ratio * s * s
    }

    /// Bit motion from modal displacements and velocities.
    #[inline]
    pub fn motion(&self, eta: &[f64], eta_dot: &[f64]) -> BitMotion {
        BitMotion {
            axial_speed: dot(&self.model.bit_axial, eta_dot),
            angular_speed: dot(&self.model.bit_torsion, eta_dot),
            angle: dot(&self.model.bit_torsion, eta),
        }
    }
}

#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

impl<L: BitRockLaw + ?Sized, P: Process + ?Sized> SdeProblem for StochasticDrillString<'_, L, P> {
    fn dim(&self) -> usize {
        2 * self.modes() + 1
    }

    fn drift_inplace(&self, t: f64, x: &[f64], out: &mut [f64]) {
        let n = self.modes();
        let (eta, rest) = x.split_at(n);
        let (eta_dot, h) = rest.split_at(n);
        let motion = self.motion(eta, eta_dot);
        let load = self.law.load(&motion, self.cutting_factor(h[0]));
        let m = self.model;
        let om = self.top_speed;
        out[..n].copy_from_slice(eta_dot);
        for i in 0..n {
            out[n + i] = -m.damping[i] * eta_dot[i]
                - m.stiffness[i] * eta[i]
                - m.top_damping[i] * om
                - m.top_stiffness[i] * om * t
                - load.axial_force * m.bit_axial[i]
                - load.torque * m.bit_torsion[i];
        }
        out[2 * n] = self.process.drift(h[0], motion.angular_speed);
    }

    fn diffusion_inplace(&self, _t: f64, x: &[f64], out: &mut [f64]) {
        let n = self.modes();
        out.fill(0.0);
        let w = dot(&self.model.bit_torsion, &x[n..2 * n]);
        out[2 * n] = self.process.diffusion(x[2 * n], w);
    }

    fn interpretation(&self) -> Interpretation {
        Interpretation::Ito
    }

    fn noise_kind(&self) -> NoiseKind {
        // H's diffusion never depends on H, but for the coupled process it depends on the bit
        // speed, which is part of the state.
        if self.process.coefficients(0.0).intensity == self.process.coefficients(1.0).intensity {
            NoiseKind::Additive
        } else {
            NoiseKind::Multiplicative
        }
    }
}

/// The SDE scheme of a Monte Carlo run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SchemeChoice {
    /// Exact linear modal part, implicit bit forces, exact H transition (default).
    ExponentialImplicit,
    /// The dissertation's modified Heun, Eq (D.3).
    ModifiedHeun,
    /// Euler–Maruyama, Eq (B.81).
    EulerMaruyama,
}

pub use crate::config::SCHEME_NAMES;

impl SchemeChoice {
    /// Parses a scheme name.
    pub fn from_name(name: &str) -> Option<SchemeChoice> {
        match name {
            "exponential-implicit" => Some(SchemeChoice::ExponentialImplicit),
            "modified-heun" => Some(SchemeChoice::ModifiedHeun),
            "euler-maruyama" => Some(SchemeChoice::EulerMaruyama),
            _ => None,
        }
    }

    /// What the scheme converges to and how fast.
    pub fn info(self) -> SchemeInfo {
        match self {
            SchemeChoice::ExponentialImplicit => SchemeInfo {
                name: SCHEME_NAMES[0],
                interpretation: Interpretation::Ito,
                strong_order: 0.5,
                strong_order_additive: 1.0,
                weak_order: 1.0,
                noise: NoiseKinds::ALL,
                description: "exponential integrator for the linear modal part (exact, with the \
                    top-drive forcing), bit forces implicit at the end of the step (Newton on the \
                    bit motion), exact Gaussian transition of H with the bit speed frozen at the \
                    start of the step; stable for the stiff 1/(a2 Z²) axial damper",
            },
            SchemeChoice::ModifiedHeun => ModifiedHeun.info(),
            SchemeChoice::EulerMaruyama => EulerMaruyama.info(),
        }
    }
}

/// One sample's evolving state: the SDE state X = [η, η̇, H] and the last bit load.
#[derive(Debug, Clone, PartialEq)]
pub struct SampleState {
    /// Time, s.
    pub time: f64,
    /// [η, η̇, H].
    pub x: Vec<f64>,
    /// The bit motion at `time`.
    pub motion: BitMotion,
    /// The bit load at `time` (needed as the predictor of the implicit solve and for output).
    pub load: BitLoad,
}

/// Why a step failed: the sample is recorded as failed with this reason.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StepFailure {
    /// A state component became non-finite or the bit speed exceeded [`MAX_BIT_SPEED`].
    #[error("the state diverged (bit speed {bit_speed} rad/s)")]
    Diverged {
        /// The bit speed when it was detected, rad/s.
        bit_speed: f64,
    },
    /// The implicit bit solve did not converge.
    #[error("the implicit bit-force solve did not converge")]
    NoConvergence,
}

/// A bit spinning faster than this (rad/s, ≈ 10⁴ RPM) has left physics: the sample diverged.
pub const MAX_BIT_SPEED: f64 = 1e3;

/// Stepper for one scheme at one step size, with its precomputed coefficients and buffers.
#[derive(Debug, Clone)]
pub struct Stepper {
    choice: SchemeChoice,
    dt: f64,
    exp: Option<ExponentialCoefficients>,
    workspace: StageWorkspace,
}

/// Per-mode exact transition of η̈ + c η̇ + λ η = g(t) over one step Δ (see [`Stepper`]).
#[derive(Debug, Clone)]
struct ExponentialCoefficients {
    /// Φ(Δ) = exp(A Δ), row-major 2×2 per mode.
    phi: Vec<[f64; 4]>,
    /// Response to a unit g held over the step.
    gamma_hold: Vec<[f64; 2]>,
    /// Response to the top-drive forcing −Ω(d₂ + k₂ t) over a step from t₀: a + b t₀ (η, η̇).
    forcing: Vec<[f64; 4]>,
    /// Sensitivity of the end-of-step bit motion (u̇, w, θ) to the held bit load (f, t).
    g: [[f64; 2]; 3],
    /// (e^{−κΔ}, σ√((1 − e^{−2κΔ})/(2κ))) when the process does not depend on the bit speed (OU):
    /// the exact transition with its constants computed once, term for term as
    /// [`Process::exact_step`] computes them.
    process_transition: Option<(f64, f64)>,
}

impl Stepper {
    /// Prepares `choice` for steps of `dt` seconds on `sys`.
    pub fn new<L: BitRockLaw + ?Sized, P: Process + ?Sized>(
        choice: SchemeChoice,
        sys: &StochasticDrillString<'_, L, P>,
        dt: f64,
    ) -> Stepper {
        let model = sys.model;
        let exp = (choice == SchemeChoice::ExponentialImplicit).then(|| {
            let mut c = ExponentialCoefficients::new(model, dt, sys.top_speed);
            let (slow, fast) = (sys.process.coefficients(0.0), sys.process.coefficients(1.0));
            if slow == fast {
                let x = 2.0 * slow.rate * dt;
                let relative = if x == 0.0 { 1.0 } else { -(-x).exp_m1() / x };
                c.process_transition = Some((
                    (-slow.rate * dt).exp(),
                    slow.intensity * (dt * relative).sqrt(),
                ));
            }
            c
        });
        Stepper {
            choice,
            dt,
            exp,
            workspace: ModifiedHeun.workspace(2 * model.len() + 1),
        }
    }

    /// Step size, s.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Advances one step with the standard normal `xi` driving the Wiener increment.
    pub fn step<L: BitRockLaw + ?Sized, P: Process + ?Sized>(
        &mut self,
        sys: &StochasticDrillString<'_, L, P>,
        state: &mut SampleState,
        xi: f64,
    ) -> Result<(), StepFailure> {
        let dt = self.dt;
        match (self.choice, &self.exp) {
            (SchemeChoice::ExponentialImplicit, Some(c)) => c.step(sys, state, dt, xi)?,
            (SchemeChoice::ModifiedHeun, _) => {
                explicit_step(&ModifiedHeun, sys, state, dt, xi, &mut self.workspace)
            }
            _ => explicit_step(&EulerMaruyama, sys, state, dt, xi, &mut self.workspace),
        }
        let w = state.motion.angular_speed;
        let within = w.abs() <= MAX_BIT_SPEED;
        if !within || !state.x.iter().all(|v| v.is_finite()) {
            return Err(StepFailure::Diverged { bit_speed: w });
        }
        Ok(())
    }
}

/// One step of a generic explicit scheme on the whole state, then the bit motion and load.
fn explicit_step<S, L, P>(
    scheme: &S,
    sys: &StochasticDrillString<'_, L, P>,
    state: &mut SampleState,
    dt: f64,
    xi: f64,
    workspace: &mut StageWorkspace,
) where
    S: Scheme<Workspace = StageWorkspace>,
    L: BitRockLaw + ?Sized,
    P: Process + ?Sized,
{
    scheme.step_inplace(sys, state.time, &mut state.x, dt, dt.sqrt() * xi, workspace);
    state.time += dt;
    (state.motion, state.load) = load_of(sys, &state.x);
}

/// The bit motion and load at state x.
pub fn load_of<L: BitRockLaw + ?Sized, P: Process + ?Sized>(
    sys: &StochasticDrillString<'_, L, P>,
    x: &[f64],
) -> (BitMotion, BitLoad) {
    let n = sys.modes();
    let motion = sys.motion(&x[..n], &x[n..2 * n]);
    (motion, sys.law.load(&motion, sys.cutting_factor(x[2 * n])))
}

impl ExponentialCoefficients {
    fn new(model: &Decoupled, dt: f64, top_speed: f64) -> ExponentialCoefficients {
        let n = model.len();
        let mut phi = Vec::with_capacity(n);
        let mut gamma1 = Vec::with_capacity(n);
        let mut gamma_hold = Vec::with_capacity(n);
        for i in 0..n {
            // z = [η, η̇, g, ġ]: ż = [[0,1,0,0],[−λ,−c,1,0],[0,0,0,1],[0,0,0,0]] z, so exp(MΔ)
            // holds Φ(Δ), ∫₀^Δ Φ(Δ−s) B ds (g held) and ∫₀^Δ Φ(Δ−s) B s ds (unit ramp of g).
            let (lambda, c) = (model.stiffness[i], model.damping[i]);
            let m = [
                [0.0, dt, 0.0, 0.0],
                [-lambda * dt, -c * dt, dt, 0.0],
                [0.0, 0.0, 0.0, dt],
                [0.0, 0.0, 0.0, 0.0],
            ];
            let e = expm4(&m);
            phi.push([e[0][0], e[0][1], e[1][0], e[1][1]]);
            let hold = [e[0][2], e[1][2]];
            // g linear from g_n to g_{n+1}: ġ = (g_{n+1} − g_n)/Δ.
            let ramp = [e[0][3] / dt, e[1][3] / dt];
            gamma_hold.push(hold);
            gamma1.push(ramp);
        }
        // Held load (f, t) enters mode i as g_i = −f b_u,i − t b_θ,i.
        let mut g = [[0.0; 2]; 3];
        for i in 0..n {
            let (bu, bt) = (model.bit_axial[i], model.bit_torsion[i]);
            let [gh_eta, gh_vel] = gamma_hold[i];
            g[0][0] += bu * gh_vel * bu;
            g[0][1] += bu * gh_vel * bt;
            g[1][0] += bt * gh_vel * bu;
            g[1][1] += bt * gh_vel * bt;
            g[2][0] += bt * gh_eta * bu;
            g[2][1] += bt * gh_eta * bt;
        }
        let om = top_speed;
        let forcing = (0..n)
            .map(|i| {
                // γ0 a(t₀) + γ1 a(t₁) with a(t) = −Ω(d₂ᵢ + k₂ᵢ t), t₁ = t₀ + Δ, γ0 + γ1 = γ_hold.
                let (d2, k2) = (model.top_damping[i], model.top_stiffness[i]);
                let (h, r) = (gamma_hold[i], gamma1[i]);
                [
                    -om * (h[0] * d2 + r[0] * k2 * dt),
                    -om * h[0] * k2,
                    -om * (h[1] * d2 + r[1] * k2 * dt),
                    -om * h[1] * k2,
                ]
            })
            .collect();
        ExponentialCoefficients {
            phi,
            gamma_hold,
            forcing,
            g,
            process_transition: None,
        }
    }

    fn step<L: BitRockLaw + ?Sized, P: Process + ?Sized>(
        &self,
        sys: &StochasticDrillString<'_, L, P>,
        state: &mut SampleState,
        dt: f64,
        xi: f64,
    ) -> Result<(), StepFailure> {
        let m = sys.model;
        let n = m.len();
        let (t0, t1) = (state.time, state.time + dt);
        let (eta, rest) = state.x.split_at_mut(n);
        let (eta_dot, h) = rest.split_at_mut(n);
        // H first: Itô, with the bit speed at the start of the step.
        let w0 = dot(&m.bit_torsion, eta_dot);
        h[0] = match self.process_transition {
            Some((decay, scale)) => h[0] * decay + scale * xi,
            None => sys.process.exact_step(h[0], w0, dt, xi),
        };
        let cutting = sys.cutting_factor(h[0]);

        // Free response (no bit load) with the exact top-drive forcing.
        let mut pred = [0.0; 3];
        for i in 0..n {
            let p = &self.phi[i];
            let f = &self.forcing[i];
            let e = p[0] * eta[i] + p[1] * eta_dot[i] + f[0] + f[1] * t0;
            let v = p[2] * eta[i] + p[3] * eta_dot[i] + f[2] + f[3] * t0;
            eta[i] = e;
            eta_dot[i] = v;
            pred[0] += m.bit_axial[i] * v;
            pred[1] += m.bit_torsion[i] * v;
            pred[2] += m.bit_torsion[i] * e;
        }

        // Solve s = pred − G·F(s) for the end-of-step bit motion s = (u̇, w, θ).
        let g = &self.g;
        let apply = |f: &BitLoad| -> [f64; 3] {
            [
                g[0][0] * f.axial_force + g[0][1] * f.torque,
                g[1][0] * f.axial_force + g[1][1] * f.torque,
                g[2][0] * f.axial_force + g[2][1] * f.torque,
            ]
        };
        let start = apply(&state.load);
        let mut s = [pred[0] - start[0], pred[1] - start[1], pred[2] - start[2]];
        let scale = [1e-3 + s[0].abs(), 1.0 + s[1].abs(), 1.0 + s[2].abs()];
        let mut converged = None;
        for _ in 0..MAX_NEWTON_ITERATIONS {
            let motion = BitMotion {
                axial_speed: s[0],
                angular_speed: s[1],
                angle: s[2],
            };
            let (l, j) = sys.law.load_and_jacobian(&motion, cutting);
            let gf = apply(&l);
            let r = [
                s[0] - pred[0] + gf[0],
                s[1] - pred[1] + gf[1],
                s[2] - pred[2] + gf[2],
            ];
            // J = I + G ∂F/∂s, ∂F/∂s = [[f_u, f_w, f_θ], [t_u, t_w, t_θ]].
            let df = [
                [j.force_axial_speed, j.force_angular_speed, j.force_angle],
                [j.torque_axial_speed, j.torque_angular_speed, j.torque_angle],
            ];
            let mut jac = [[0.0; 3]; 3];
            for a in 0..3 {
                for b in 0..3 {
                    jac[a][b] =
                        f64::from(u8::from(a == b)) + g[a][0] * df[0][b] + g[a][1] * df[1][b];
                }
            }
            let Some(delta) = solve3(&jac, &r) else {
                return Err(StepFailure::NoConvergence);
            };
            for k in 0..3 {
                s[k] -= delta[k];
            }
            // Converged once the correction is below tolerance. The load is then linearized over
            // that last correction, F(s − δ) ≈ F(s) − ∂F/∂s δ, which makes (s, F) satisfy the
            // step's linear relation s = pred − G F exactly and differs from F(s) by O(|δ|²)
            // (~10⁻¹⁶ relative): one law evaluation saved per step.
            if (0..3).all(|k| delta[k].abs() <= NEWTON_TOLERANCE * scale[k]) {
                let dot3 =
                    |row: &[f64; 3]| row[0] * delta[0] + row[1] * delta[1] + row[2] * delta[2];
                converged = Some(BitLoad {
                    axial_force: l.axial_force - dot3(&df[0]),
                    torque: l.torque - dot3(&df[1]),
                });
                break;
            }
        }
        let Some(load) = converged else {
            return Err(StepFailure::NoConvergence);
        };
        if s.iter().any(|v| v.is_nan()) {
            return Err(StepFailure::Diverged { bit_speed: s[1] });
        }
        for i in 0..n {
            let gi = -load.axial_force * m.bit_axial[i] - load.torque * m.bit_torsion[i];
            eta[i] += self.gamma_hold[i][0] * gi;
            eta_dot[i] += self.gamma_hold[i][1] * gi;
        }
        state.time = t1;
        state.motion = BitMotion {
            axial_speed: s[0],
            angular_speed: s[1],
            angle: s[2],
        };
        state.load = load;
        Ok(())
    }
}

/// Newton iterations allowed per step before the sample is declared failed.
pub const MAX_NEWTON_ITERATIONS: usize = 30;

/// Relative size of the last Newton correction at which the bit solve is converged.
pub const NEWTON_TOLERANCE: f64 = 1e-8;

/// Solves a 3×3 system by Cramer's rule (the Newton matrix I + G ∂F/∂s is far from singular).
#[inline]
fn solve3(a: &[[f64; 3]; 3], b: &[f64; 3]) -> Option<[f64; 3]> {
    let c00 = a[1][1] * a[2][2] - a[1][2] * a[2][1];
    let c01 = a[1][2] * a[2][0] - a[1][0] * a[2][2];
    let c02 = a[1][0] * a[2][1] - a[1][1] * a[2][0];
    let det = a[0][0] * c00 + a[0][1] * c01 + a[0][2] * c02;
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    let inv = 1.0 / det;
    let x0 = (b[0] * c00
        + a[0][1] * (b[2] * a[1][2] - b[1] * a[2][2])
        + a[0][2] * (b[1] * a[2][1] - b[2] * a[1][1]))
        * inv;
    let x1 = (a[0][0] * (b[1] * a[2][2] - b[2] * a[1][2])
        + b[0] * c01
        + a[0][2] * (b[2] * a[1][0] - b[1] * a[2][0]))
        * inv;
    let x2 = (a[0][0] * (b[2] * a[1][1] - b[1] * a[2][1])
        + a[0][1] * (b[1] * a[2][0] - b[2] * a[1][0])
        + b[0] * c02)
        * inv;
    Some([x0, x1, x2])
}

/// exp(M) of a 4×4 matrix by scaling and squaring with a Taylor series.
fn expm4(m: &[[f64; 4]; 4]) -> [[f64; 4]; 4] {
    let norm = m
        .iter()
        .map(|r| r.iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max);
    let squarings = if norm > 0.5 {
        (norm / 0.5).log2().ceil() as i32
    } else {
        0
    };
    let scale = 0.5_f64.powi(squarings);
    let a: [[f64; 4]; 4] = std::array::from_fn(|i| std::array::from_fn(|j| m[i][j] * scale));
    let mul = |x: &[[f64; 4]; 4], y: &[[f64; 4]; 4]| -> [[f64; 4]; 4] {
        std::array::from_fn(|i| std::array::from_fn(|j| (0..4).map(|k| x[i][k] * y[k][j]).sum()))
    };
    let mut result: [[f64; 4]; 4] =
        std::array::from_fn(|i| std::array::from_fn(|j| f64::from(u8::from(i == j))));
    let mut term = result;
    for k in 1..=20 {
        term = mul(&term, &a);
        let inv = 1.0 / k as f64;
        for row in term.iter_mut() {
            for v in row.iter_mut() {
                *v *= inv;
            }
        }
        for i in 0..4 {
            for j in 0..4 {
                result[i][j] += term[i][j];
            }
        }
    }
    for _ in 0..squarings {
        result = mul(&result, &result);
    }
    result
}
