//! The default scheme, `exponential-implicit`, advancing W samples in lock-step.
//!
//! Over a step Δ from t₀ each block of the reduced model ([`ReducedModel`]) obeys
//! ξ' = A ξ + g₀ + g₁ t + u, with g₀ + g₁ t the top-boundary forcing and u the bit load held over
//! the step. The linear part is integrated exactly (Φ = exp(AΔ) per block, and the exact response
//! to the affine forcing); the bit load (f, t) is held at its end-of-step value, which makes the
//! end-of-step bit motion s = (u̇, w, θ) the solution of the 3-unknown system s = s_free − G·F(s),
//! solved by Newton's method. H advances first by its exact Gaussian transition with the bit speed
//! at the start of the step (Itô).
//!
//! The stiff 1/(a2 Z²) axial damper of Tucker–Wang (SPEC §2) is inside F and therefore implicit:
//! the scheme has no stability limit from it.
//!
//! A top drive's motor torque limit is the model's second nonlinear port
//! ([`crate::reduced::MotorLimit`]): the excess e = sat(T_m) − T_m is held at its end-of-step
//! value too. The end-of-step demand T_m is affine in the held load and in e, so e follows from
//! the load in closed form (piecewise linear), and the bit's 3-unknown Newton solve keeps its
//! size with e(F(s)) inside it. A model without a limit runs the kernel without these terms.
//!
//! Every sample is a lane of a [`Vector`]: the arithmetic is lane-wise only, and each lane's Newton
//! iteration stops when that lane has converged (later iterations are masked off), so lane l
//! computes exactly what a one-lane run of the same sample computes. The batch width changes the
//! speed, never the numbers.

use super::{
    LaneObservation, Lockstep, MAX_BIT_SPEED, StepFailure, StochasticDrillString, TopObservation,
    TopReadout,
};
use crate::bit_rock::{BitLoad, BitLoadJacobian, BitMotion, BitRockLaw, LaneLaw};
use crate::lanes::{LaneMask, Lanes, Vector};
use crate::process::{LaneProcess, Process, transition_factors};
use crate::reduced::{Block, ReducedModel};
use nalgebra::DMatrix;

/// The exact transition of the state over a step Δ from t₀, one pass over the state: each
/// entry first takes the loads held over the previous step (ξᵢ −= f h_f + t h_t, then += e h_m
/// for a motor excess), then each block its free response ξ ← Φ ξ + (constant + slope·t₀) with
/// the affine top-boundary forcing. Between steps the state is kept before its hold
/// ([`HeldState`]), so the hold of one step and the free response of the next read and write
/// the state once. Entry by entry the operations are those of two separate passes, so the
/// numbers are too. The blocks are split by size so that each kind is one loop (the blocks are
/// independent, so their order does not change a bit).
#[derive(Debug, Clone)]
pub(super) struct Transition {
    /// The 2×2 blocks.
    pairs: Vec<HeldBlock<2>>,
    /// The 1×1 blocks.
    singles: Vec<HeldBlock<1>>,
    /// How each state entry takes the held loads, by index.
    entries: Vec<EntryHold>,
}

/// One block of the state over a step.
#[derive(Debug, Clone, PartialEq)]
struct HeldBlock<const N: usize> {
    /// The block's first state entry.
    first: usize,
    /// Φ(Δ) = exp(AΔ), row-major.
    phi: [[f64; N]; N],
    /// Each entry's response to the forcing over a step from t₀: `constant + slope·t₀`, as
    /// (constant, slope).
    forcing: [(f64, f64); N],
    /// How each entry takes the loads held over the previous step.
    hold: [EntryHold; N],
}

/// How one state entry takes the loads held over a step.
#[derive(Debug, Clone, Copy, PartialEq)]
struct EntryHold {
    /// The bit load's term.
    load: LoadForm,
    /// The response to a unit motor excess (applied as +e), where it is not zero.
    motor: Option<f64>,
}

/// The bit load's term of one entry, ξᵢ −= f h_f + t h_t with its zero products left out: an
/// entry of an axial mode takes no torque, of a torsional mode no force ([`SparseVector`]).
#[derive(Debug, Clone, Copy, PartialEq)]
enum LoadForm {
    /// Neither.
    None,
    /// h_f only.
    Force(f64),
    /// h_t only.
    Torque(f64),
    /// (h_f, h_t).
    Both(f64, f64),
}

/// The loads held over the last step, which the state has yet to take.
#[derive(Debug, Clone, Copy)]
pub(super) struct HeldLoad<V> {
    /// Bit force f.
    pub(super) force: V,
    /// Bit torque t.
    pub(super) torque: V,
    /// Motor excess e (zero without a torque limit).
    pub(super) excess: V,
}

impl EntryHold {
    /// Which terms the entry takes, as a sort key.
    fn kind(&self) -> (u8, bool) {
        let load = match self.load {
            LoadForm::None => 0,
            LoadForm::Force(_) => 1,
            LoadForm::Torque(_) => 2,
            LoadForm::Both(..) => 3,
        };
        (load, self.motor.is_some())
    }

    /// `x` after the held loads `held` when `HELD` (else `x`); the motor's term only when
    /// `LIMITED`.
    #[inline(always)]
    fn apply<const HELD: bool, const LIMITED: bool, const W: usize, V: Vector<W>>(
        &self,
        x: V,
        held: &HeldLoad<V>,
    ) -> V {
        if !HELD {
            return x;
        }
        let x = match self.load {
            LoadForm::None => x,
            LoadForm::Force(f) => x - held.force * f,
            LoadForm::Torque(t) => x - held.torque * t,
            LoadForm::Both(f, t) => x - (held.force * f + held.torque * t),
        };
        match (LIMITED, self.motor) {
            (true, Some(m)) => x + held.excess * m,
            _ => x,
        }
    }
}

impl Transition {
    /// The transition of the `blocks` of [`exact_blocks`], whose entries take the bit load
    /// through `force` and `torque` and a motor excess through `motor`, each with its zeros
    /// left out.
    fn new(blocks: &[ExactBlock], force: &[f64], torque: &[f64], motor: &[f64]) -> Transition {
        let entries: Vec<EntryHold> = (0..force.len())
            .map(|i| EntryHold {
                load: match (force[i] != 0.0, torque[i] != 0.0) {
                    (false, false) => LoadForm::None,
                    (true, false) => LoadForm::Force(force[i]),
                    (false, true) => LoadForm::Torque(torque[i]),
                    (true, true) => LoadForm::Both(force[i], torque[i]),
                },
                motor: (motor[i] != 0.0).then_some(motor[i]),
            })
            .collect();
        let mut transition = Transition {
            pairs: Vec::new(),
            singles: Vec::new(),
            entries,
        };
        for b in blocks {
            let k = b.first;
            let forcing = |i: usize| (b.constant[i], b.slope[i]);
            match b.size {
                2 => transition.pairs.push(HeldBlock {
                    first: k,
                    phi: b.phi,
                    forcing: [forcing(0), forcing(1)],
                    hold: [transition.entries[k], transition.entries[k + 1]],
                }),
                _ => transition.singles.push(HeldBlock {
                    first: k,
                    phi: [[b.phi[0][0]]],
                    forcing: [forcing(0)],
                    hold: [transition.entries[k]],
                }),
            }
        }
        // Blocks that take the loads alike run one after another, so that the branch on how an
        // entry takes them goes the same way for long runs.
        transition.pairs.sort_by_key(|b| b.hold.map(|h| h.kind()));
        transition.singles.sort_by_key(|b| b.hold.map(|h| h.kind()));
        transition
    }

    /// One step from `t0` of the state `xi`, kept before the hold of the previous step:
    /// `held` is taken first when `HELD` (not on a run's first step), its motor excess when
    /// `LIMITED`; `xi` is left before the hold of this step.
    #[inline(always)]
    fn advance<const HELD: bool, const LIMITED: bool, const W: usize, V: Vector<W>>(
        &self,
        xi: &mut [V],
        t0: f64,
        held: &HeldLoad<V>,
    ) {
        for b in &self.pairs {
            let k = b.first;
            let (x0, x1) = (
                b.hold[0].apply::<HELD, LIMITED, W, V>(xi[k], held),
                b.hold[1].apply::<HELD, LIMITED, W, V>(xi[k + 1], held),
            );
            let (phi, f) = (&b.phi, &b.forcing);
            xi[k] = x0 * phi[0][0] + x1 * phi[0][1] + (f[0].0 + f[0].1 * t0);
            xi[k + 1] = x0 * phi[1][0] + x1 * phi[1][1] + (f[1].0 + f[1].1 * t0);
        }
        for b in &self.singles {
            let k = b.first;
            let f = b.forcing[0];
            xi[k] = b.hold[0].apply::<HELD, LIMITED, W, V>(xi[k], held) * b.phi[0][0]
                + (f.0 + f.1 * t0);
        }
    }

    /// (row · h_f, row · h_t): what the state entries read by `row` take from a unit bit force
    /// and torque held over a step.
    pub(super) fn load_response(&self, row: &[f64]) -> [f64; 2] {
        let mut out = [0.0; 2];
        for (h, r) in self.entries.iter().zip(row) {
            match h.load {
                LoadForm::Force(f) => out[0] += r * f,
                LoadForm::Torque(t) => out[1] += r * t,
                LoadForm::None | LoadForm::Both(..) => {}
            }
        }
        for (h, r) in self.entries.iter().zip(row) {
            if let LoadForm::Both(f, t) = h.load {
                out[0] += r * f;
                out[1] += r * t;
            }
        }
        out
    }

    /// The state `xi` after the held loads `held`, into `out`.
    #[inline(always)]
    fn settle<const W: usize, V: Vector<W>>(&self, xi: &[V], held: &HeldLoad<V>, out: &mut [V]) {
        for ((o, &x), h) in out.iter_mut().zip(xi).zip(&self.entries) {
            *o = h.apply::<true, true, W, V>(x, held);
        }
    }
}

/// A model state between steps: ξ before the loads held over the last step, which the next
/// step's [`Transition::advance`] applies in the same pass as its free response.
#[derive(Debug, Clone)]
pub(super) struct HeldState<V> {
    /// ξ, one vector of lanes per entry, before `held`.
    xi: Vec<V>,
    /// The loads of the last step (none before the first).
    held: Option<HeldLoad<V>>,
    /// ξ after `held`, when read between steps (scratch).
    settled: Vec<V>,
}

impl<V: Copy> HeldState<V> {
    /// The state ξ = `start` in every lane.
    pub(super) fn new<const W: usize>(start: &[f64]) -> HeldState<V>
    where
        V: Vector<W>,
    {
        HeldState {
            xi: start.iter().map(|&v| V::splat(v)).collect(),
            held: None,
            settled: vec![V::splat(0.0); start.len()],
        }
    }

    /// Takes the held loads and advances the free response over a step from `t0`; the state
    /// read by [`Self::free`] is then the end of the step without its own load.
    #[inline(always)]
    pub(super) fn advance<const LIMITED: bool, const W: usize>(
        &mut self,
        step: &Transition,
        t0: f64,
    ) where
        V: Vector<W>,
    {
        match self.held.take() {
            Some(held) => step.advance::<true, LIMITED, W, V>(&mut self.xi, t0, &held),
            None => {
                let zero = V::splat(0.0);
                let held = HeldLoad {
                    force: zero,
                    torque: zero,
                    excess: zero,
                };
                step.advance::<false, LIMITED, W, V>(&mut self.xi, t0, &held);
            }
        }
    }

    /// The free response of the step just advanced.
    pub(super) fn free(&self) -> &[V] {
        &self.xi
    }

    /// Holds `held` over the step just advanced: the state takes it at the start of the next.
    pub(super) fn hold(&mut self, held: HeldLoad<V>) {
        self.held = Some(held);
    }

    /// The state ξ now.
    #[inline(always)]
    pub(super) fn current<const W: usize>(&mut self, step: &Transition) -> &[V]
    where
        V: Vector<W>,
    {
        match &self.held {
            Some(held) => {
                step.settle(&self.xi, held, &mut self.settled);
                &self.settled
            }
            None => &self.xi,
        }
    }
}

/// A vector of the reduced model with its zeros left out. The modal coordinates of an axial
/// mode take no torque and read no bit rotation, those of a torsional mode take no force and
/// read no axial speed (once the eigen-solve's round-off is dropped, [`ROUND_OFF`]), so about
/// half of each input and readout vector is zero, and the kernels skip those products. A sum over the
/// entries in index order keeps the bits of the dense sum: a product with a zero is a signed
/// zero, and adding one to a partial sum that started at +0 never changes it.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct SparseVector(Vec<(usize, f64)>);

impl SparseVector {
    pub(super) fn new(dense: &[f64]) -> SparseVector {
        SparseVector(
            dense
                .iter()
                .enumerate()
                .filter(|&(_, &v)| v != 0.0)
                .map(|(i, &v)| (i, v))
                .collect(),
        )
    }

    /// Σᵢ vᵢ xᵢ lane by lane, in index order as [`project`].
    #[inline(always)]
    pub(super) fn project<const W: usize, V: Vector<W>>(&self, x: &[V]) -> V {
        let mut sum = V::splat(0.0);
        for &(i, v) in &self.0 {
            sum += x[i] * v;
        }
        sum
    }

    /// row · v.
    pub(super) fn dot(&self, row: &[f64]) -> f64 {
        self.0.iter().map(|&(i, v)| row[i] * v).sum()
    }
}

/// The exact transition of the whole model over one step Δ.
#[derive(Debug, Clone)]
pub(super) struct ExponentialCoefficients {
    /// The state's transition over the step: the held loads, then the free response.
    pub(super) step: Transition,
    /// The bit's axial speed, angular speed and angle read off the state.
    pub(super) reads: [SparseVector; 3],
    /// Sensitivity of the end-of-step bit motion (u̇, w, θ) to the held bit load (f, t).
    pub(super) g: [[f64; 2]; 3],
    /// (e^{−κΔ}, σ·spread) of [`transition_factors`] when the process does not depend on the
    /// bit speed (OU): the exact transition with its constants computed once.
    pub(super) process_transition: Option<(f64, f64)>,
    /// The motor torque limit's port, for a model with one.
    pub(super) motor: Option<MotorHold>,
}

/// The motor torque limit over one step: the excess e = sat(T_m) − T_m held over the step.
#[derive(Debug, Clone)]
pub(super) struct MotorHold {
    /// T_max, N m.
    pub(super) limit: f64,
    /// The demand T_m = row·ξ + constant + slope·t.
    pub(super) row: SparseVector,
    /// See `row`.
    pub(super) constant: f64,
    /// See `row`.
    pub(super) slope: f64,
    /// Response of the state to a unit excess held over the step (applied as +e).
    pub(super) hold: SparseVector,
    /// Sensitivity of the end-of-step bit motion (u̇, w, θ) to the held excess.
    pub(super) g: [f64; 3],
    /// Sensitivity of the end-of-step demand to the held bit load (f, t) (applied as −F).
    pub(super) demand_load: [f64; 2],
    /// 1 + the sensitivity of the end-of-step demand to the held excess: positive, since over
    /// an exact step a torque added at the top never reverses the demand that opposes it.
    pub(super) self_gain: f64,
}

impl ExponentialCoefficients {
    /// The transition of `model` over steps of `dt` seconds, with H driven by `process`.
    pub(super) fn new<P: Process + ?Sized>(
        model: &ReducedModel,
        process: &P,
        dt: f64,
    ) -> ExponentialCoefficients {
        let (blocks, [hold_force, hold_torque, hold_motor]) = exact_blocks(model, dt);
        let rows = [&model.bit_axial_speed, &model.bit_speed, &model.bit_angle]
            .map(|row| without_round_off(row));
        let rows = [&rows[0], &rows[1], &rows[2]];
        let (hold_force, hold_torque) = (
            without_round_off(&hold_force),
            without_round_off(&hold_torque),
        );
        let mut g = [[0.0; 2]; 3];
        for (o, row) in rows.iter().enumerate() {
            g[o] = [dot(row, &hold_force), dot(row, &hold_torque)];
        }
        let motor = model.motor_limit.as_ref().map(|m| {
            let demand = &model.top_torque;
            MotorHold {
                limit: m.limit,
                row: SparseVector::new(&demand.state),
                constant: demand.constant,
                slope: demand.slope,
                g: rows.map(|row| dot(row, &hold_motor)),
                demand_load: [
                    dot(&demand.state, &hold_force),
                    dot(&demand.state, &hold_torque),
                ],
                self_gain: 1.0 + dot(&demand.state, &hold_motor),
                hold: SparseVector::new(&hold_motor),
            }
        });
        ExponentialCoefficients {
            step: Transition::new(&blocks, &hold_force, &hold_torque, &hold_motor),
            reads: rows.map(|row| SparseVector::new(row)),
            g,
            process_transition: {
                let (slow, fast) = (process.coefficients(0.0), process.coefficients(1.0));
                (slow == fast).then(|| {
                    let (decay, spread) = transition_factors(Lanes::<1>::from(slow.rate), dt);
                    (decay.get(), slow.intensity * spread.get())
                })
            },
            motor,
        }
    }
}

/// The exact free response of `model` over steps of `dt` seconds, and the response of the
/// state to a unit bit force, bit torque and motor excess held over the step (as computed,
/// round-off included).
fn exact_blocks(model: &ReducedModel, dt: f64) -> (Vec<ExactBlock>, [Vec<f64>; 3]) {
    let n = model.len();
    let mut blocks = Vec::new();
    let mut hold_force = vec![0.0; n];
    let mut hold_torque = vec![0.0; n];
    let mut hold_motor = vec![0.0; n];
    let zero = vec![0.0; n];
    let motor_input = model.motor_limit.as_ref().map_or(&zero, |m| &m.input);
    let mut k = 0;
    for block in &model.blocks {
        let size = block.size();
        // z = [ξ, p, r] with ξ' = Aξ + p, p' = r, r' = 0 over the step: exp of
        // [[AΔ, IΔ, 0], [0, 0, IΔ], [0, 0, 0]] holds Φ(Δ), Γ₀ = ∫₀^Δ Φ(Δ−s) ds (input held)
        // and Γ₁ = ∫₀^Δ Φ(Δ−s) s ds (input growing like s).
        let mut m = DMatrix::zeros(3 * size, 3 * size);
        for i in 0..size {
            for j in 0..size {
                m[(i, j)] = match block {
                    Block::Pair(a) => a[i][j] * dt,
                    Block::Single(a) => a * dt,
                };
            }
            m[(i, size + i)] = dt;
            m[(size + i, 2 * size + i)] = dt;
        }
        let e = m.exp();
        let at = |r: usize, c: usize| e[(r, c)];
        let mut phi = [[0.0; 2]; 2];
        let mut gamma0 = [[0.0; 2]; 2];
        let mut gamma1 = [[0.0; 2]; 2];
        for i in 0..size {
            for j in 0..size {
                phi[i][j] = at(i, j);
                gamma0[i][j] = at(i, size + j);
                gamma1[i][j] = at(i, 2 * size + j);
            }
        }
        let apply = |g: &[[f64; 2]; 2], v: &[f64]| -> [f64; 2] {
            let mut out = [0.0; 2];
            for i in 0..size {
                out[i] = (0..size).map(|j| g[i][j] * v[k + j]).sum();
            }
            out
        };
        // g₀ + g₁ (t₀ + s): Γ₀ (g₀ + g₁ t₀) + Γ₁ g₁.
        let (g0, g1, ramp) = (
            apply(&gamma0, &model.forcing),
            apply(&gamma0, &model.forcing_rate),
            apply(&gamma1, &model.forcing_rate),
        );
        let (hf, ht, hm) = (
            apply(&gamma0, &model.bit_force),
            apply(&gamma0, &model.bit_torque),
            apply(&gamma0, motor_input),
        );
        hold_force[k..k + size].copy_from_slice(&hf[..size]);
        hold_torque[k..k + size].copy_from_slice(&ht[..size]);
        hold_motor[k..k + size].copy_from_slice(&hm[..size]);
        blocks.push(ExactBlock {
            first: k,
            size,
            phi,
            constant: [g0[0] + ramp[0], g0[1] + ramp[1]],
            slope: g1,
        });
        k += size;
    }
    (blocks, [hold_force, hold_torque, hold_motor])
}

/// One block's exact free response over a step (the entries past `size` are unused).
#[derive(Debug, Clone, PartialEq)]
struct ExactBlock {
    /// The block's first state entry.
    first: usize,
    /// 1 or 2.
    size: usize,
    /// Φ(Δ), row-major.
    phi: [[f64; 2]; 2],
    /// Response of each entry to the forcing over a step from t₀: `constant + slope·t₀`.
    constant: [f64; 2],
    /// See `constant`.
    slope: [f64; 2],
}

/// Entries of a readout or hold vector at most this fraction of its largest are round-off.
///
/// The linear part of the string has no axial–torsional coupling (the two fields meet only at
/// the bit), but the joint eigen-solve of the reduced model mixes axial and torsional modes of
/// nearly equal frequency at round-off: on the default case a torsional mode's coordinates
/// read the bit's axial speed, and take the bit force, with weights ≈ 1.5·10⁻¹⁴ of the
/// largest (64 ε), where the smallest weight of physical origin is 7·10⁻⁵ of it. The kernels
/// hold those entries at exactly zero, which makes the fields' readouts and holds disjoint and
/// lets them skip a fifth of their products; the change to a sample's S_ss is below 10⁻⁹
/// percentage points (a test checks the gap on the default case and with each top drive).
const ROUND_OFF: f64 = 1e-12;

/// `v` with the entries at round-off ([`ROUND_OFF`]) set to zero.
fn without_round_off(v: &[f64]) -> Vec<f64> {
    let largest = v.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
    v.iter()
        .map(|&x| {
            if x.abs() <= ROUND_OFF * largest {
                0.0
            } else {
                x
            }
        })
        .collect()
}

/// a · b.
#[inline]
pub(super) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// One sample's state in every lane: modal coordinates, H, and the bit motion and load at the
/// current time (the load is the Newton predictor of the next step).
#[derive(Debug, Clone)]
struct LaneState<const W: usize, V: Vector<W>> {
    /// Time, s (shared: the lanes step together).
    time: f64,
    /// The model state ξ, one vector of lanes per entry.
    xi: HeldState<V>,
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
    P: Process + LaneProcess + ?Sized,
> {
    sys: StochasticDrillString<'a, L, P>,
    coefficients: ExponentialCoefficients,
    dt: f64,
    state: LaneState<W, V>,
    top: TopReadout,
}

impl<'a, const W: usize, V, L, P> ExponentialLanes<'a, W, V, L, P>
where
    V: Vector<W>,
    L: BitRockLaw + LaneLaw + ?Sized,
    P: Process + LaneProcess + ?Sized,
{
    /// Starts every lane at `time` from the model state `start` = ξ with its own H
    /// (`process_value`), for steps of `dt` seconds.
    pub fn new(
        sys: StochasticDrillString<'a, L, P>,
        dt: f64,
        time: f64,
        start: &[f64],
        process_value: Lanes<W>,
    ) -> ExponentialLanes<'a, W, V, L, P> {
        let coefficients = ExponentialCoefficients::new(sys.model, sys.process, dt);
        let held = HeldState::new(&start[..sys.states()]);
        let xi: Vec<V> = start[..sys.states()].iter().map(|&v| V::splat(v)).collect();
        let process_value = V::from_lanes(process_value);
        let motion = BitMotion {
            axial_speed: project(&sys.model.bit_axial_speed, &xi),
            angular_speed: project(&sys.model.bit_speed, &xi),
            angle: project(&sys.model.bit_angle, &xi),
        };
        let (load, _) = sys
            .law
            .load_and_jacobian_lanes(&motion, cutting_factor(&sys, process_value));
        ExponentialLanes {
            top: TopReadout::new(sys.model),
            sys,
            coefficients,
            dt,
            state: LaneState {
                time,
                xi: held,
                h: process_value,
                motion,
                load,
                alive: V::Mask::splat(true),
            },
        }
    }
}

/// Σᵢ bᵢ xᵢ lane by lane, in index order. A loop, not `Iterator::fold`: the compiler may keep
/// the fold out of line, compiled without the kernel's target features, where every vector
/// operation becomes a call.
#[inline(always)]
pub(super) fn project<const W: usize, V: Vector<W>>(b: &[f64], x: &[V]) -> V {
    let mut acc = V::splat(0.0);
    for (&bi, &xi) in b.iter().zip(x) {
        acc += xi * bi;
    }
    acc
}

/// A4/a4 = (a4m/a4)(h + H)² lane by lane, as [`StochasticDrillString::cutting_factor`].
#[inline(always)]
pub(super) fn cutting_factor<
    L: BitRockLaw + ?Sized,
    P: Process + ?Sized,
    const W: usize,
    V: Vector<W>,
>(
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
    P: Process + LaneProcess + ?Sized,
{
    fn time(&self) -> f64 {
        self.state.time
    }

    #[inline(always)]
    fn step(&mut self, xi: Lanes<W>) -> [Option<StepFailure>; W] {
        match (
            self.coefficients.motor.is_some(),
            self.sys.law.reads_angle(),
        ) {
            (true, true) => self.advance::<true, true>(xi),
            (true, false) => self.advance::<true, false>(xi),
            (false, true) => self.advance::<false, true>(xi),
            (false, false) => self.advance::<false, false>(xi),
        }
    }

    #[inline(always)]
    fn observe(&self) -> LaneObservation<W> {
        let state = &self.state;
        LaneObservation {
            bit_speed: state.motion.angular_speed.to_lanes(),
            bit_axial_speed: state.motion.axial_speed.to_lanes(),
            torque_on_bit: state.load.torque.to_lanes(),
            process_value: state.h.to_lanes(),
        }
    }

    #[inline(always)]
    fn observe_top(&mut self) -> TopObservation<W> {
        let state = &mut self.state;
        let xi = state.xi.current(&self.coefficients.step);
        self.top.lanes(state.time, xi, &state.load)
    }
}

impl<const W: usize, V, L, P> ExponentialLanes<'_, W, V, L, P>
where
    V: Vector<W>,
    L: BitRockLaw + LaneLaw + ?Sized,
    P: Process + LaneProcess + ?Sized,
{
    /// One step; `LIMITED` says whether the model has a motor torque limit and `ANGLE`
    /// whether the law reads the bit angle ([`BitRockLaw::reads_angle`]): constants of the run,
    /// so each kernel is compiled with or without their terms.
    #[inline(always)]
    fn advance<const LIMITED: bool, const ANGLE: bool>(
        &mut self,
        xi: Lanes<W>,
    ) -> [Option<StepFailure>; W] {
        let xi = V::from_lanes(xi);
        let (sys, c, dt) = (&self.sys, &self.coefficients, self.dt);
        let motor = if LIMITED { c.motor.as_ref() } else { None };
        if motor.is_some_and(|m| m.self_gain <= 0.0) {
            // A step longer than the motor loop's own response time: the held excess has no
            // consistent value, and every sample fails rather than run on a wrong one.
            let alive = self.state.alive;
            self.state.alive = V::Mask::splat(false);
            return std::array::from_fn(|l| alive.test(l).then_some(StepFailure::NoConvergence));
        }
        let state = &mut self.state;
        let t0 = state.time;

        // H first: Itô, with the bit speed at the start of the step.
        state.h = match c.process_transition {
            Some((decay, scale)) => state.h * decay + xi * scale,
            None => {
                let (rate, intensity) = sys.process.coefficients_lanes(state.motion.angular_speed);
                let (decay, spread) = transition_factors(rate, dt);
                state.h * decay + intensity * spread * xi
            }
        };
        let cutting = cutting_factor(sys, state.h);

        // The load held over the last step, then the free response (no bit load) with the exact
        // top-boundary forcing.
        state.xi.advance::<LIMITED, W>(&c.step, t0);
        let xi = state.xi.free();
        let free = [
            c.reads[0].project(xi),
            c.reads[1].project(xi),
            c.reads[2].project(xi),
        ];

        // The end-of-step demand without the held terms (a `match`, not `Option::map`: a
        // closure may stay out of line, compiled without the kernel's target features).
        #[allow(clippy::manual_map)]
        let demand_free = match motor {
            Some(m) => Some(m.row.project(xi) + V::splat(m.constant + m.slope * (t0 + dt))),
            None => None,
        };

        // Solve s = free − G·F(s) + g_m e(F(s)) for the end-of-step bit motion s = (u̇, w, θ),
        // per lane.
        let g = &c.g;
        let start = apply(g, &state.load);
        let mut s = [free[0] - start[0], free[1] - start[1], free[2] - start[2]];
        let scale = [s[0].abs() + 1e-3, s[1].abs() + 1.0, s[2].abs() + 1.0];
        let mut failures: [Option<StepFailure>; W] = [None; W];
        let mut any_failed = false;
        let mut load = state.load;
        let mut active = state.alive;
        for _ in 0..MAX_NEWTON_ITERATIONS {
            let motion = BitMotion {
                axial_speed: s[0],
                angular_speed: s[1],
                angle: s[2],
            };
            let (l, j) = sys.law.load_and_jacobian_lanes(&motion, cutting);
            let gf = apply(g, &l);
            let mut r = [
                s[0] - free[0] + gf[0],
                s[1] - free[1] + gf[1],
                s[2] - free[2] + gf[2],
            ];
            let df = jacobian_rows(&j);
            let mut jac = newton_matrix(g, &df);
            if let (Some(m), Some(d)) = (motor, demand_free) {
                let (e, gain) = motor_excess(m, d, &l);
                for a in 0..3 {
                    r[a] -= e * m.g[a];
                    for b in 0..3 {
                        jac[a][b] -= (df[0][b] * m.demand_load[0] + df[1][b] * m.demand_load[1])
                            * gain
                            * m.g[a];
                    }
                }
            }
            let (delta, solvable) = if ANGLE {
                solve3(&jac, &r)
            } else {
                solve_angle_free(&jac, &r)
            };
            let singular = active.and_not(solvable);
            if singular.any() {
                any_failed = true;
                for (l, failure) in failures.iter_mut().enumerate() {
                    if singular.test(l) {
                        *failure = Some(StepFailure::NoConvergence);
                    }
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
            let mut converged = active;
            for k in 0..3 {
                converged = converged.and(delta[k].abs().le(scale[k] * NEWTON_TOLERANCE));
            }
            load.axial_force = V::select(
                converged,
                l.axial_force - dot3(&df[0], &delta),
                load.axial_force,
            );
            load.torque = V::select(converged, l.torque - dot3(&df[1], &delta), load.torque);
            active = active.and_not(converged);
            if !active.any() {
                break;
            }
        }
        if active.any() {
            any_failed = true;
            for (l, failure) in failures.iter_mut().enumerate() {
                if active.test(l) {
                    *failure = Some(StepFailure::NoConvergence);
                }
            }
        }

        // Within the branch the excess is linear in the load, so at the linearized load it is
        // consistent with s.
        let excess = match (motor, demand_free) {
            (Some(m), Some(d)) => motor_excess(m, d, &load).0,
            _ => V::splat(0.0),
        };
        state.xi.hold(HeldLoad {
            force: load.axial_force,
            torque: load.torque,
            excess,
        });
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
        // Lanes are checked one by one only in the rare step where one fails.
        if state.alive.and_not(finite).any() || any_failed {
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
        }
        failures
    }
}

/// The held excess e = sat(T_m) − T_m at the end of a step whose demand without the held terms
/// is `demand_free`, for the held bit load `load`, and −∂e/∂T_lin (1/(1 + h) at the limit, else
/// 0), T_lin = demand_free − (∂T_m/∂F)·F: T_m = T_lin + h e, so at the limit
/// e = (±T_max − T_lin)/(1 + h).
#[inline(always)]
pub(super) fn motor_excess<const W: usize, V: Vector<W>>(
    m: &MotorHold,
    demand_free: V,
    load: &BitLoad<V>,
) -> (V, V) {
    let linear = demand_free - load.axial_force * m.demand_load[0] - load.torque * m.demand_load[1];
    let limit = V::splat(m.limit);
    let inverse_gain = V::splat(1.0 / m.self_gain);
    let zero = V::splat(0.0);
    let above = limit.lt(linear);
    let below = linear.lt(V::splat(-m.limit));
    let e = V::select(
        above,
        (limit - linear) * inverse_gain,
        V::select(below, (zero - limit - linear) * inverse_gain, zero),
    );
    let gain = V::select(above, inverse_gain, V::select(below, inverse_gain, zero));
    (e, gain)
}

/// G·F: the response of the end-of-step bit motion (u̇, w, θ) to the held load F = (f, t).
///
/// This and the helpers below are functions, not closures, because they must inline into each
/// instruction set's kernel (see [`crate::lanes`]).
#[inline(always)]
fn apply<const W: usize, V: Vector<W>>(g: &[[f64; 2]; 3], f: &BitLoad<V>) -> [V; 3] {
    let mut out = [V::splat(0.0); 3];
    for (o, row) in out.iter_mut().zip(g) {
        *o = f.axial_force * row[0] + f.torque * row[1];
    }
    out
}

/// The Newton matrix J = I + G ∂F/∂s.
#[inline(always)]
fn newton_matrix<const W: usize, V: Vector<W>>(g: &[[f64; 2]; 3], df: &[[V; 3]; 2]) -> [[V; 3]; 3] {
    let mut jac = [[V::splat(0.0); 3]; 3];
    for (a, row) in jac.iter_mut().enumerate() {
        for (b, entry) in row.iter_mut().enumerate() {
            let identity = if a == b { 1.0 } else { 0.0 };
            *entry = df[0][b] * g[a][0] + df[1][b] * g[a][1] + identity;
        }
    }
    jac
}

/// row · δ.
#[inline(always)]
fn dot3<const W: usize, V: Vector<W>>(row: &[V; 3], delta: &[V; 3]) -> V {
    row[0] * delta[0] + row[1] * delta[1] + row[2] * delta[2]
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

/// Solves the Newton system of a law that does not read the bit angle: ∂F/∂θ = 0 makes the
/// third column of J = I + G ∂F/∂s the unit vector e₃ (the motor's excess, a function of the
/// load, keeps it so), so (δu̇, δw) solve the leading 2×2 block by Cramer's rule and
/// δθ = r₃ − J₃₁ δu̇ − J₃₂ δw. The mask says where the determinant is non-zero and finite.
#[inline(always)]
fn solve_angle_free<const W: usize, V: Vector<W>>(
    a: &[[V; 3]; 3],
    b: &[V; 3],
) -> ([V; 3], V::Mask) {
    let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
    let solvable = det.is_finite().and_not(det.equals(V::splat(0.0)));
    let inv = V::splat(1.0) / det;
    let x0 = (b[0] * a[1][1] - a[0][1] * b[1]) * inv;
    let x1 = (a[0][0] * b[1] - a[1][0] * b[0]) * inv;
    let x2 = b[2] - a[2][0] * x0 - a[2][1] * x1;
    ([x0, x1, x2], solvable)
}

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

#[cfg(test)]
mod tests {
    use super::*;

    /// The largest entry of `v` at or below `ROUND_OFF` of its largest and the smallest above
    /// it, both relative to the largest.
    fn gap(v: &[f64]) -> (f64, f64) {
        let largest = v.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
        let ratios = v.iter().map(|x| x.abs() / largest).filter(|&r| r > 0.0);
        ratios.fold((0.0_f64, 1.0_f64), |(dropped, kept), r| {
            if r <= ROUND_OFF {
                (dropped.max(r), kept)
            } else {
                (dropped, kept.min(r))
            }
        })
    }

    #[test]
    fn the_entries_dropped_as_round_off_are_orders_of_magnitude_below_every_physical_one() {
        for toml in [
            "",
            "[top_drive]\nkind = \"soft-torque\"",
            "[top_drive]\nkind = \"pi\"\ntorque_limit = \"6 kN m\"",
            "[top_drive]\nkind = \"z-torque\"",
        ] {
            let case = crate::config::Case::from_toml(toml).expect("case");
            let mc = crate::ensemble::MonteCarlo::new(&case, &case.stochastic.process)
                .expect("ensemble");
            let reduced = &mc.model;
            let (_, [force, torque, _]) = exact_blocks(reduced, 5e-4);
            let rows = [
                &reduced.bit_axial_speed,
                &reduced.bit_speed,
                &reduced.bit_angle,
            ];
            let names = ["axial speed", "speed", "angle", "force hold", "torque hold"];
            let mut any_dropped = false;
            for (v, name) in rows.into_iter().chain([&force, &torque]).zip(names) {
                // Round-off of the eigen-solve is 64 ε ≈ 1.5·10⁻¹⁴ of the largest entry; the
                // smallest physical entry is 1.3·10⁻⁶ of it (the soft-torque drive's speed row).
                let (dropped, kept) = gap(v);
                assert!(
                    dropped < ROUND_OFF / 10.0,
                    "{toml:?} {name}: dropped {dropped:e}"
                );
                assert!(kept > ROUND_OFF * 1e5, "{toml:?} {name}: kept {kept:e}");
                any_dropped |= dropped > 0.0;
            }
            // The prescribed top's joint solve mixes near-degenerate modes; the top drives'
            // models come out decoupled.
            assert_eq!(any_dropped, toml.is_empty(), "{toml:?}");
        }
    }

    /// A reproducible sequence of numbers uniform on [−2, 2) (a 64-bit LCG from `seed`).
    fn uniforms(mut seed: u64) -> impl FnMut() -> f64 {
        move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 4.0 - 2.0
        }
    }

    #[test]
    fn the_angle_free_newton_solve_is_the_full_solve_when_the_angle_column_is_a_unit_vector() {
        // Entries of the size a Newton matrix I + G ∂F/∂s has on the default case.
        let mut next = uniforms(7);
        for _ in 0..100 {
            let mut a = [[Lanes::<1>::splat(0.0); 3]; 3];
            for row in &mut a {
                row[0] = Lanes::splat(next());
                row[1] = Lanes::splat(next());
            }
            a[0][0] += Lanes::splat(3.0);
            a[1][1] += Lanes::splat(3.0);
            a[2][2] = Lanes::splat(1.0);
            let b = [next(), next(), next()].map(Lanes::<1>::splat);
            let (full, full_ok) = solve3(&a, &b);
            let (free, free_ok) = solve_angle_free(&a, &b);
            assert!(full_ok.test(0) && free_ok.test(0));
            for k in 0..3 {
                let (x, y) = (full[k].get(), free[k].get());
                assert!((x - y).abs() <= 1e-13 * (1.0 + x.abs()), "{k}: {x} vs {y}");
            }
        }
        let singular = [[Lanes::<1>::splat(1.0); 3]; 3];
        assert!(
            !solve_angle_free(&singular, &[Lanes::splat(1.0); 3])
                .1
                .test(0)
        );
    }

    #[test]
    fn the_fused_pass_computes_the_hold_and_the_free_response_bit_for_bit() {
        // Three pairs and two singles whose entries take every form of the held load, with
        // and without a motor term, in an order the pass sorts differently.
        let mut next = uniforms(11);
        let n = 8;
        let sizes = [2, 1, 2, 2, 1];
        let mut blocks = Vec::new();
        let mut first = 0;
        for size in sizes {
            blocks.push(ExactBlock {
                first,
                size,
                phi: [[next(), next()], [next(), next()]],
                constant: [next(), next()],
                slope: [next(), next()],
            });
            first += size;
        }
        // Entry i takes the force when bit 0 of `form[i]` is set, the torque when bit 1 is.
        let form = [1, 1, 2, 3, 0, 2, 2, 1];
        let force: Vec<f64> = (0..n)
            .map(|i| if form[i] & 1 != 0 { next() } else { 0.0 })
            .collect();
        let torque: Vec<f64> = (0..n)
            .map(|i| if form[i] & 2 != 0 { next() } else { 0.0 })
            .collect();
        let motor: Vec<f64> = (0..n)
            .map(|i| if i % 3 == 0 { 0.0 } else { next() })
            .collect();
        let step = Transition::new(&blocks, &force, &torque, &motor);
        assert_ne!(
            step.pairs.iter().map(|b| b.first).collect::<Vec<_>>(),
            [0, 3, 5],
            "the test should see the pairs reordered"
        );
        let x: Vec<Lanes<2>> = (0..n).map(|_| Lanes([next(), next()])).collect();
        let held = HeldLoad {
            force: Lanes([next() * 1e5, next() * 1e5]),
            torque: Lanes([next() * 1e4, next() * 1e4]),
            excess: Lanes([next() * 1e3, next() * 1e3]),
        };
        let t0 = 3.25;
        for limited in [false, true] {
            // The two passes the fused one replaces: ξ −= f h_f + t h_t over the entries that
            // take each, then += e h_m where h_m is not zero, then ξ ← Φ ξ + forcing.
            let mut settled = x.clone();
            for i in 0..n {
                let y = &mut settled[i];
                match (force[i] != 0.0, torque[i] != 0.0) {
                    (true, false) => *y -= held.force * force[i],
                    (false, true) => *y -= held.torque * torque[i],
                    (true, true) => *y -= held.force * force[i] + held.torque * torque[i],
                    (false, false) => {}
                }
                if limited && motor[i] != 0.0 {
                    *y += held.excess * motor[i];
                }
            }
            let mut expected = settled.clone();
            for b in &blocks {
                let k = b.first;
                let forcing = |i: usize| b.constant[i] + b.slope[i] * t0;
                if b.size == 2 {
                    let (x0, x1) = (settled[k], settled[k + 1]);
                    expected[k] = x0 * b.phi[0][0] + x1 * b.phi[0][1] + forcing(0);
                    expected[k + 1] = x0 * b.phi[1][0] + x1 * b.phi[1][1] + forcing(1);
                } else {
                    expected[k] = settled[k] * b.phi[0][0] + forcing(0);
                }
            }
            let mut fused = x.clone();
            if limited {
                step.advance::<true, true, 2, Lanes<2>>(&mut fused, t0, &held);
                let mut read = vec![Lanes::splat(0.0); n];
                step.settle(&x, &held, &mut read);
                let bits =
                    |v: &[Lanes<2>]| v.iter().map(|l| l.0.map(f64::to_bits)).collect::<Vec<_>>();
                assert_eq!(bits(&read), bits(&settled), "settled state");
            } else {
                step.advance::<true, false, 2, Lanes<2>>(&mut fused, t0, &held);
            }
            for i in 0..n {
                assert_eq!(
                    fused[i].0.map(f64::to_bits),
                    expected[i].0.map(f64::to_bits),
                    "entry {i}, limited {limited}"
                );
            }
        }
        // Before a run's first step nothing is held: the free response alone.
        let mut first_step = x.clone();
        step.advance::<false, true, 2, Lanes<2>>(&mut first_step, t0, &held);
        let free = blocks.iter().flat_map(|b| {
            let k = b.first;
            let forcing = |i: usize| b.constant[i] + b.slope[i] * t0;
            if b.size == 2 {
                vec![
                    x[k] * b.phi[0][0] + x[k + 1] * b.phi[0][1] + forcing(0),
                    x[k] * b.phi[1][0] + x[k + 1] * b.phi[1][1] + forcing(1),
                ]
            } else {
                vec![x[k] * b.phi[0][0] + forcing(0)]
            }
        });
        for (i, (got, want)) in first_step.iter().zip(free).enumerate() {
            assert_eq!(
                got.0.map(f64::to_bits),
                want.0.map(f64::to_bits),
                "entry {i}"
            );
        }
    }
}
