//! The default scheme, `exponential-implicit`, advancing W samples in lock-step.
//!
//! Over a step Δ from t₀ the decoupled modes obey η̈ᵢ + cᵢ η̇ᵢ + λᵢ ηᵢ = gᵢ(t), with gᵢ the
//! top-drive forcing (affine in t) and the bit load. The linear part is integrated exactly
//! (Φ = exp(AΔ) per mode, and the exact response to the affine forcing); the bit load (f, t) is
//! held at its end-of-step value, which makes the end-of-step bit motion s = (u̇, w, θ) the
//! solution of the 3-unknown system s = s_free − G·F(s), solved by Newton's method. H advances
//! first by its exact Gaussian transition with the bit speed at the start of the step (Itô).
//!
//! The stiff 1/(a2 Z²) axial damper of Tucker–Wang (SPEC §2) is inside F and therefore implicit:
//! the scheme has no stability limit from it.
//!
//! Every sample is a lane of a [`Vector`]: the arithmetic is lane-wise only, and each lane's Newton
//! iteration stops when that lane has converged (later iterations are masked off), so lane l
//! computes exactly what a one-lane run of the same sample computes. The batch width changes the
//! speed, never the numbers.

use super::{LaneObservation, Lockstep, MAX_BIT_SPEED, StepFailure, StochasticDrillString};
use crate::bit_rock::{BitLoad, BitLoadJacobian, BitMotion, BitRockLaw, LaneLaw};
use crate::lanes::{LaneMask, Lanes, Vector};
use crate::modal::Decoupled;
use crate::process::{Process, transition_factors};

/// Per-mode exact transition of η̈ + c η̇ + λ η = g(t) over one step Δ.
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
    /// (e^{−κΔ}, σ·spread) of [`transition_factors`] when the process does not depend on the
    /// bit speed (OU): the exact transition with its constants computed once.
    process_transition: Option<(f64, f64)>,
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
}

/// One sample's state in every lane: modal coordinates, H, and the bit motion and load at the
/// current time (the load is the Newton predictor of the next step).
#[derive(Debug, Clone)]
struct LaneState<const W: usize, V: Vector<W>> {
    /// Time, s (shared: the lanes step together).
    time: f64,
    /// Modal displacements η, one vector of lanes per mode.
    eta: Vec<V>,
    /// Modal velocities η̇.
    eta_dot: Vec<V>,
    /// The process H.
    h: V,
    /// Bit motion.
    motion: BitMotion<V>,
    /// Bit load.
    load: BitLoad<V>,
    /// Lanes still running.
    alive: V::Mask,
}

/// W samples under the exponential-implicit scheme.
#[derive(Debug, Clone)]
pub struct ExponentialLanes<
    'a,
    const W: usize,
    V: Vector<W>,
    L: BitRockLaw + LaneLaw + ?Sized,
    P: Process + ?Sized,
> {
    sys: StochasticDrillString<'a, L, P>,
    coefficients: ExponentialCoefficients,
    dt: f64,
    state: LaneState<W, V>,
}

impl<'a, const W: usize, V, L, P> ExponentialLanes<'a, W, V, L, P>
where
    V: Vector<W>,
    L: BitRockLaw + LaneLaw + ?Sized,
    P: Process + ?Sized,
{
    /// Starts every lane at `time` from the modal state `start` = [η, η̇] with its own H
    /// (`process_value`), for steps of `dt` seconds.
    pub fn new(
        sys: StochasticDrillString<'a, L, P>,
        dt: f64,
        time: f64,
        start: &[f64],
        process_value: Lanes<W>,
    ) -> ExponentialLanes<'a, W, V, L, P> {
        let mut coefficients = ExponentialCoefficients::new(sys.model, dt, sys.top_speed);
        let (slow, fast) = (sys.process.coefficients(0.0), sys.process.coefficients(1.0));
        if slow == fast {
            let (decay, spread) = transition_factors(Lanes::<1>::from(slow.rate), dt);
            coefficients.process_transition = Some((decay.get(), slow.intensity * spread.get()));
        }
        let n = sys.modes();
        let eta: Vec<V> = start[..n].iter().map(|&v| V::splat(v)).collect();
        let eta_dot: Vec<V> = start[n..2 * n].iter().map(|&v| V::splat(v)).collect();
        let process_value = V::from_lanes(process_value);
        let motion = BitMotion {
            axial_speed: project(&sys.model.bit_axial, &eta_dot),
            angular_speed: project(&sys.model.bit_torsion, &eta_dot),
            angle: project(&sys.model.bit_torsion, &eta),
        };
        let (load, _) = sys
            .law
            .load_and_jacobian_lanes(&motion, cutting_factor(&sys, process_value));
        ExponentialLanes {
            sys,
            coefficients,
            dt,
            state: LaneState {
                time,
                eta,
                eta_dot,
                h: process_value,
                motion,
                load,
                alive: V::Mask::splat(true),
            },
        }
    }
}

/// Σᵢ bᵢ xᵢ lane by lane.
#[inline(always)]
fn project<const W: usize, V: Vector<W>>(b: &[f64], x: &[V]) -> V {
    b.iter()
        .zip(x)
        .fold(V::splat(0.0), |acc, (&bi, &xi)| acc + xi * bi)
}

/// A4/a4 = (a4m/a4)(h + H)² lane by lane, as [`StochasticDrillString::cutting_factor`].
#[inline(always)]
fn cutting_factor<L: BitRockLaw + ?Sized, P: Process + ?Sized, const W: usize, V: Vector<W>>(
    sys: &StochasticDrillString<'_, L, P>,
    h: V,
) -> V {
    let s = h + sys.offset;
    s * sys.cutting_ratio * s
}

impl<const W: usize, V, L, P> Lockstep<W> for ExponentialLanes<'_, W, V, L, P>
where
    V: Vector<W>,
    L: BitRockLaw + LaneLaw + ?Sized,
    P: Process + ?Sized,
{
    fn time(&self) -> f64 {
        self.state.time
    }

    #[inline(always)]
    fn step(&mut self, xi: Lanes<W>) -> [Option<StepFailure>; W] {
        let xi = V::from_lanes(xi);
        let (sys, c, dt) = (&self.sys, &self.coefficients, self.dt);
        let state = &mut self.state;
        let model = sys.model;
        let n = model.len();
        let t0 = state.time;

        // H first: Itô, with the bit speed at the start of the step.
        state.h = match c.process_transition {
            Some((decay, scale)) => state.h * decay + xi * scale,
            None => {
                let w0 = state.motion.angular_speed.to_lanes();
                let mut rate = [0.0; W];
                let mut intensity = [0.0; W];
                for l in 0..W {
                    let k = sys.process.coefficients(w0.0[l]);
                    (rate[l], intensity[l]) = (k.rate, k.intensity);
                }
                let (decay, spread) = transition_factors(Lanes(rate), dt);
                state.h * V::from_lanes(decay)
                    + V::from_lanes(Lanes(intensity)) * V::from_lanes(spread) * xi
            }
        };
        let cutting = cutting_factor(sys, state.h);

        // Free response (no bit load) with the exact top-drive forcing.
        let mut free = [V::splat(0.0); 3];
        for i in 0..n {
            let (p, f) = (&c.phi[i], &c.forcing[i]);
            let (eta, eta_dot) = (state.eta[i], state.eta_dot[i]);
            let e = eta * p[0] + eta_dot * p[1] + (f[0] + f[1] * t0);
            let v = eta * p[2] + eta_dot * p[3] + (f[2] + f[3] * t0);
            state.eta[i] = e;
            state.eta_dot[i] = v;
            free[0] += v * model.bit_axial[i];
            free[1] += v * model.bit_torsion[i];
            free[2] += e * model.bit_torsion[i];
        }

        // Solve s = free − G·F(s) for the end-of-step bit motion s = (u̇, w, θ), per lane.
        let g = &c.g;
        let apply = |f: &BitLoad<V>| -> [V; 3] {
            let row = |a: usize| f.axial_force * g[a][0] + f.torque * g[a][1];
            [row(0), row(1), row(2)]
        };
        let start = apply(&state.load);
        let mut s = [free[0] - start[0], free[1] - start[1], free[2] - start[2]];
        let scale = [s[0].abs() + 1e-3, s[1].abs() + 1.0, s[2].abs() + 1.0];
        let mut failures: [Option<StepFailure>; W] = [None; W];
        let mut load = state.load;
        let mut active = state.alive;
        for _ in 0..MAX_NEWTON_ITERATIONS {
            let motion = BitMotion {
                axial_speed: s[0],
                angular_speed: s[1],
                angle: s[2],
            };
            let (l, j) = sys.law.load_and_jacobian_lanes(&motion, cutting);
            let gf = apply(&l);
            let r = [
                s[0] - free[0] + gf[0],
                s[1] - free[1] + gf[1],
                s[2] - free[2] + gf[2],
            ];
            let df = jacobian_rows(&j);
            // J = I + G ∂F/∂s.
            let entry = |a: usize, b: usize| {
                let identity = if a == b { 1.0 } else { 0.0 };
                df[0][b] * g[a][0] + df[1][b] * g[a][1] + identity
            };
            let jac = [
                [entry(0, 0), entry(0, 1), entry(0, 2)],
                [entry(1, 0), entry(1, 1), entry(1, 2)],
                [entry(2, 0), entry(2, 1), entry(2, 2)],
            ];
            let (delta, solvable) = solve3(&jac, &r);
            for l in 0..W {
                if active.test(l) && !solvable.test(l) {
                    failures[l] = Some(StepFailure::NoConvergence);
                }
            }
            active = active.and(solvable);
            for k in 0..3 {
                s[k] = V::select(active, s[k] - delta[k], s[k]);
            }
            // Converged once the correction is below tolerance. The load is then linearized over
            // that last correction, F(s − δ) ≈ F(s) − ∂F/∂s δ, which makes (s, F) satisfy the
            // step's linear relation s = free − G F exactly and differs from F(s) by O(|δ|²):
            // the law is evaluated once per step whenever the first correction is below
            // tolerance (see NEWTON_TOLERANCE).
            let converged = (0..3).fold(active, |m, k| {
                m.and(delta[k].abs().le(scale[k] * NEWTON_TOLERANCE))
            });
            let dot3 = |row: &[V; 3]| row[0] * delta[0] + row[1] * delta[1] + row[2] * delta[2];
            load.axial_force = V::select(converged, l.axial_force - dot3(&df[0]), load.axial_force);
            load.torque = V::select(converged, l.torque - dot3(&df[1]), load.torque);
            active = active.and_not(converged);
            if !active.any() {
                break;
            }
        }
        for l in 0..W {
            if active.test(l) {
                failures[l] = Some(StepFailure::NoConvergence);
            }
        }

        for i in 0..n {
            let gi = -load.axial_force * model.bit_axial[i] - load.torque * model.bit_torsion[i];
            state.eta[i] += gi * c.gamma_hold[i][0];
            state.eta_dot[i] += gi * c.gamma_hold[i][1];
        }
        state.time = t0 + dt;
        state.motion = BitMotion {
            axial_speed: s[0],
            angular_speed: s[1],
            angle: s[2],
        };
        state.load = load;
        let finite = s[0]
            .is_finite()
            .and(s[2].is_finite())
            .and(state.h.is_finite())
            .and(s[1].abs().le(V::splat(MAX_BIT_SPEED)));
        for l in 0..W {
            if state.alive.test(l) && failures[l].is_none() && !finite.test(l) {
                failures[l] = Some(StepFailure::Diverged {
                    bit_speed: s[1].to_lanes().0[l],
                });
            }
            if failures[l].is_some() {
                state.alive.clear(l);
            }
        }
        failures
    }

    fn observe(&self) -> LaneObservation<W> {
        let state = &self.state;
        LaneObservation {
            bit_speed: state.motion.angular_speed.to_lanes(),
            bit_axial_speed: state.motion.axial_speed.to_lanes(),
            torque_on_bit: state.load.torque.to_lanes(),
            process_value: state.h.to_lanes(),
        }
    }
}

/// ∂F/∂s as rows [[f_u, f_w, f_θ], [t_u, t_w, t_θ]].
#[inline(always)]
fn jacobian_rows<V: Copy>(j: &BitLoadJacobian<V>) -> [[V; 3]; 2] {
    [
        [j.force_axial_speed, j.force_angular_speed, j.force_angle],
        [j.torque_axial_speed, j.torque_angular_speed, j.torque_angle],
    ]
}

/// Newton iterations allowed per step before the sample is declared failed.
pub const MAX_NEWTON_ITERATIONS: usize = 30;

/// Relative size of the last Newton correction at which the bit solve is converged.
///
/// Newton converges quadratically, so the accepted iterate (with the load linearized over the
/// last correction δ) is off by O(|δ|²) ≲ 10⁻⁸ relative, far below the scheme's own O(Δ²) local
/// error. From the previous step's load the first correction is always below 10⁻⁴ on the
/// default case, so every step costs one law evaluation. Measured against 10⁻⁸ (two evaluations
/// per step) over 16 samples at 100 kN (OU) and 68 kN (CP): per-sample S_ss differs by at most
/// 1.6·10⁻⁷ percentage points.
pub const NEWTON_TOLERANCE: f64 = 1e-4;

/// Solves a 3×3 system per lane by Cramer's rule (the Newton matrix I + G ∂F/∂s is far from
/// singular); the mask says where the determinant is non-zero and finite.
#[inline(always)]
fn solve3<const W: usize, V: Vector<W>>(a: &[[V; 3]; 3], b: &[V; 3]) -> ([V; 3], V::Mask) {
    let c00 = a[1][1] * a[2][2] - a[1][2] * a[2][1];
    let c01 = a[1][2] * a[2][0] - a[1][0] * a[2][2];
    let c02 = a[1][0] * a[2][1] - a[1][1] * a[2][0];
    let det = a[0][0] * c00 + a[0][1] * c01 + a[0][2] * c02;
    let solvable = det.is_finite().and_not(det.equals(V::splat(0.0)));
    let inv = V::splat(1.0) / det;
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
    ([x0, x1, x2], solvable)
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
