//! The stochastic drill-string of Chapter 4: the reduced model of Eq (4.30) with the random
//! cutting coefficient A4(t) = a4m (h + H(t))² (Eqs 4.2, 4.12, 4.23), and the time-stepping
//! schemes that integrate it.
//!
//! The state is X = [ξ, H]: the block-diagonal state of the reduced model ([`ReducedModel`],
//! whose drift is the one definition of Eq 3.42 every scheme evaluates) and the process H. Three schemes are offered as values that declare their
//! properties ([`SchemeChoice::info`]):
//!
//! - `exponential-implicit` (default): the linear modal part is integrated exactly over each
//!   step (with the affine top-boundary forcing exact too), the bit forces are held at their
//!   end-of-step value and solved implicitly (a 3-unknown Newton iteration on the bit motion),
//!   and H advances by its exact Gaussian transition with the bit speed frozen at the start of
//!   the step (Itô). The 1/(a2 Z²) axial damper that makes explicit schemes unstable when the
//!   bit nearly sticks (SPEC §2) is therefore treated implicitly: the scheme is unconditionally
//!   stable for it. It advances many samples in lock-step, one per vector lane
//!   ([`ExponentialLanes`]), with the same numbers as one sample alone.
//! - `modified-heun`: the dissertation's Eq (D.3) on the whole state;
//! - `euler-maruyama`: Eq (B.81) on the whole state.
//!
//! Both kinds are driven through one interface, [`Lockstep`], by the ensemble runner. A law with
//! memory runs the same schemes with a history per sample ([`DelayedLanes`],
//! [`DelayedExplicitSample`]).

mod delayed;
mod exponential;

pub use delayed::{DelayedExplicitSample, DelayedLanes};
pub use exponential::ExponentialLanes;

use crate::bit_rock::{BitLoad, BitMotion, BitRockLaw};
use crate::lanes::{Lanes, Vector};
use crate::process::Process;
use crate::reduced::{LoadedReadout, Readout, ReducedModel};
use crate::sde::{
    EulerMaruyama, Interpretation, ModifiedHeun, NoiseKind, NoiseKinds, Scheme, SchemeInfo,
    SdeProblem, StageWorkspace,
};

/// The reduced drill-string with a stochastic cutting coefficient, as an Itô SDE
/// dX = f(t, X) dt + g(t, X) dW for the generic schemes.
#[derive(Debug, Clone, Copy)]
pub struct StochasticDrillString<'a, L: BitRockLaw + ?Sized, P: Process + ?Sized> {
    /// The reduced model.
    pub model: &'a ReducedModel,
    /// The bit–rock law; its cutting coefficient is scaled by A4(t)/a4.
    pub law: &'a L,
    /// The process H.
    pub process: &'a P,
    /// a4m divided by the law's own cutting coefficient (1 when a4 = a4m).
    pub cutting_ratio: f64,
    /// The offset h of Eq (4.2), `process.h()`.
    pub offset: f64,
}

impl<L: BitRockLaw + ?Sized, P: Process + ?Sized> StochasticDrillString<'_, L, P> {
    /// Number of entries of the model state ξ; the SDE state has one more (H).
    pub fn states(&self) -> usize {
        self.model.len()
    }

    /// The factor multiplying the law's cutting coefficient: A4/a4 = (a4m/a4)(h + H)².
    #[inline]
    pub fn cutting_factor(&self, h_value: f64) -> f64 {
        let s = self.offset + h_value;
        self.cutting_ratio * s * s
    }
}

impl<L: BitRockLaw + ?Sized, P: Process + ?Sized> SdeProblem for StochasticDrillString<'_, L, P> {
    fn dim(&self) -> usize {
        self.states() + 1
    }

    fn drift_inplace(&self, t: f64, x: &[f64], out: &mut [f64]) {
        let n = self.states();
        let (xi, h) = x.split_at(n);
        let motion = self.model.bit_motion(xi);
        let load = self.law.load(&motion, self.cutting_factor(h[0]));
        self.model.drift_inplace(t, xi, &load, &mut out[..n]);
        out[n] = self.process.drift(h[0], motion.angular_speed);
    }

    fn diffusion_inplace(&self, _t: f64, x: &[f64], out: &mut [f64]) {
        let n = self.states();
        out.fill(0.0);
        let w = self.model.bit_motion(&x[..n]).angular_speed;
        out[n] = self.process.diffusion(x[n], w);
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

/// One sample's evolving state: the SDE state X = [ξ, H] and the last bit load.
#[derive(Debug, Clone, PartialEq)]
pub struct SampleState {
    /// Time, s.
    pub time: f64,
    /// [ξ, H].
    pub x: Vec<f64>,
    /// The bit motion at `time`.
    pub motion: BitMotion,
    /// The bit load at `time` (needed as the predictor of the implicit solve and for output).
    pub load: BitLoad,
}

/// Why a step failed: the sample is recorded as failed with this reason.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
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

/// What the ensemble reads off W samples after a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LaneObservation<const W: usize> {
    /// Bit speed θ̇_bit, rad/s.
    pub bit_speed: Lanes<W>,
    /// Bit axial speed u̇_bit, m/s.
    pub bit_axial_speed: Lanes<W>,
    /// Torque on bit, N m.
    pub torque_on_bit: Lanes<W>,
    /// The process value H.
    pub process_value: Lanes<W>,
}

/// The top of W samples, read at output times ([`Lockstep::observe_top`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TopObservation<const W: usize> {
    /// Top speed θ̇_top, rad/s.
    pub speed: Lanes<W>,
    /// Torque applied at the top (a top drive's delivered motor torque, or the torque imposing
    /// a prescribed speed), N m.
    pub torque: Lanes<W>,
}

/// The top speed and the applied top torque as affine functions of the state, the time and the
/// bit load, to read every lane at once at output times.
#[derive(Debug, Clone)]
struct TopReadout {
    /// θ̇_top.
    speed: Readout,
    /// The demanded torque T_m ([`ReducedModel::top_torque_of_load`]).
    demand: LoadedReadout,
    /// The motor torque limit T_max: the delivered torque is T_m clipped to ±T_max.
    limit: Option<f64>,
}

impl TopReadout {
    fn new(model: &ReducedModel) -> TopReadout {
        TopReadout {
            speed: model.top_speed.clone(),
            demand: model.top_torque_of_load(),
            limit: model.motor_limit.as_ref().map(|m| m.limit),
        }
    }

    /// The top of W lanes at `time` whose state entry j is `xi[j]` and whose bit load is
    /// `load`.
    #[inline(always)]
    fn lanes<const W: usize, V: Vector<W>>(
        &self,
        time: f64,
        xi: &[V],
        load: &BitLoad<V>,
    ) -> TopObservation<W> {
        let speed = exponential::project(&self.speed.state, xi)
            + (self.speed.constant + self.speed.slope * time);
        let d = &self.demand;
        let demand = exponential::project(&d.row, xi) + (d.constant + d.slope * time)
            - load.axial_force * d.load[0]
            - load.torque * d.load[1];
        let torque = match self.limit {
            Some(limit) => {
                let (high, low) = (V::splat(limit), V::splat(-limit));
                V::select(
                    high.lt(demand),
                    high,
                    V::select(demand.lt(low), low, demand),
                )
            }
            None => demand,
        };
        TopObservation {
            speed: speed.to_lanes(),
            torque: torque.to_lanes(),
        }
    }

    /// The top of one sample whose state ξ is `x`.
    fn one(&self, time: f64, x: &[f64], load: &BitLoad) -> TopObservation<1> {
        let demand = self.demand.value(time, x, load);
        TopObservation {
            speed: self.speed.value(time, x, &[]).into(),
            torque: self
                .limit
                .map_or(demand, |limit| demand.clamp(-limit, limit))
                .into(),
        }
    }
}

/// W samples advanced together by one scheme, each lane driven by its own normal per step.
///
/// A lane that fails is reported once, by the step that finds the failure, and is never
/// advanced again in a way that could touch another lane: lanes do not interact.
pub trait Lockstep<const W: usize> {
    /// Time of the current state, s.
    fn time(&self) -> f64;

    /// Advances every live lane one step; `xi` holds the lanes' standard normals. Returns the
    /// lanes that failed in this step, with the reason.
    fn step(&mut self, xi: Lanes<W>) -> [Option<StepFailure>; W];

    /// The current bit motion, bit load and H of every lane.
    fn observe(&self) -> LaneObservation<W>;

    /// The current top speed and applied top torque of every lane: read at output times only,
    /// as it costs a pass over the state.
    fn observe_top(&mut self) -> TopObservation<W>;
}

/// The explicit schemes, which advance the whole state and run one sample at a time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExplicitScheme {
    /// Eq (B.81).
    EulerMaruyama,
    /// Eq (D.3).
    ModifiedHeun,
}

/// One sample under an explicit scheme, as a one-lane [`Lockstep`].
#[derive(Debug, Clone)]
pub struct ExplicitSample<'a, L: BitRockLaw + ?Sized, P: Process + ?Sized> {
    sys: StochasticDrillString<'a, L, P>,
    scheme: ExplicitScheme,
    dt: f64,
    state: SampleState,
    workspace: StageWorkspace,
    top: TopReadout,
}

impl<'a, L: BitRockLaw + ?Sized, P: Process + ?Sized> ExplicitSample<'a, L, P> {
    /// Starts `scheme` with steps of `dt` seconds from `state`.
    pub fn new(
        sys: StochasticDrillString<'a, L, P>,
        scheme: ExplicitScheme,
        dt: f64,
        state: SampleState,
    ) -> ExplicitSample<'a, L, P> {
        ExplicitSample {
            workspace: ModifiedHeun.workspace(sys.dim()),
            top: TopReadout::new(sys.model),
            sys,
            scheme,
            dt,
            state,
        }
    }
}

impl<L: BitRockLaw + ?Sized, P: Process + ?Sized> Lockstep<1> for ExplicitSample<'_, L, P> {
    fn time(&self) -> f64 {
        self.state.time
    }

    fn step(&mut self, xi: Lanes<1>) -> [Option<StepFailure>; 1] {
        let (sys, state, dt, xi) = (&self.sys, &mut self.state, self.dt, xi.get());
        match self.scheme {
            ExplicitScheme::ModifiedHeun => {
                explicit_step(&ModifiedHeun, sys, state, dt, xi, &mut self.workspace)
            }
            ExplicitScheme::EulerMaruyama => {
                explicit_step(&EulerMaruyama, sys, state, dt, xi, &mut self.workspace)
            }
        }
        let w = state.motion.angular_speed;
        let within = w.abs() <= MAX_BIT_SPEED;
        [(!within || !state.x.iter().all(|v| v.is_finite()))
            .then_some(StepFailure::Diverged { bit_speed: w })]
    }

    fn observe(&self) -> LaneObservation<1> {
        let state = &self.state;
        LaneObservation {
            bit_speed: state.motion.angular_speed.into(),
            bit_axial_speed: state.motion.axial_speed.into(),
            torque_on_bit: state.load.torque.into(),
            process_value: state.x[self.sys.states()].into(),
        }
    }

    fn observe_top(&mut self) -> TopObservation<1> {
        let state = &self.state;
        let x = &state.x[..self.sys.states()];
        self.top.one(state.time, x, &state.load)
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
    let n = sys.states();
    let motion = sys.model.bit_motion(&x[..n]);
    (motion, sys.law.load(&motion, sys.cutting_factor(x[n])))
}
