//! The `exponential-implicit` scheme for a bit–rock law with memory (a delay law such as
//! [`crate::bit_rock::Rgd`]), advancing W samples in lock-step, each with its own past.
//!
//! The step is that of [`super::ExponentialLanes`]: over Δ the linear modal part is integrated
//! exactly (Φ = exp(AΔ) per block, exact response to the affine top-boundary forcing), the bit
//! load F = (f, t) is held at its end-of-step value, and H advances first by its exact Gaussian
//! transition with the bit speed at the start of the step (Itô). A law with memory also reads
//! the bit axial position u and its past [`BitHistory`], so the end-of-step bit state is
//! s = (u̇, w, θ, u) = s_free − G F with a fourth row of G for u, and the implicit equation is
//! solved for the load itself, F = F(s_free − G F, history), by Newton's method on its two
//! unknowns with the Jacobian I + (∂F/∂s) G, through [`BitRockLaw::load_with_history`].
//!
//! Each sample (lane) owns its history, begun from the deterministic warm-up's and written with
//! the sample's own state at the end of every step (every step of a fixed-step scheme is
//! accepted); it is bounded by [`BitHistory`]'s angle indexing whatever the bit does. The linear
//! part runs on the lanes; the law, its Newton iteration and the history run lane by lane in
//! scalar arithmetic, so lane l computes exactly what a one-lane run of the same sample
//! computes, and the batch width changes the speed, never the numbers.
//!
//! A top drive's motor torque limit enters as in [`super::exponential`]: the excess
//! e = sat(T_m) − T_m is held over the step in closed form from the held load, so the end-of-step
//! bit state is s = s_free − G F + g_m e(F) and the Newton iteration on F keeps its two unknowns.
//!
//! [`DelayedExplicitSample`] runs the explicit schemes (modified Heun, Euler–Maruyama) on a law
//! with memory, one sample at a time, with the drift read through the history in the same way.

use super::exponential::{
    ExponentialCoefficients, HeldLoad, HeldState, MotorHold, cutting_factor, dot, motor_excess,
    project,
};
use super::{
    ExplicitScheme, LaneObservation, Lockstep, MAX_BIT_SPEED, StepFailure, StochasticDrillString,
    TopObservation, TopReadout,
};
use crate::bit_rock::{BitHistory, BitLoad, BitLoadJacobian, BitMotion, BitRockLaw};
use crate::lanes::{Lanes, Vector};
use crate::process::{LaneProcess, Process, transition_factors};
use crate::sde::{
    EulerMaruyama, Interpretation, ModifiedHeun, NoiseKind, Scheme, SdeProblem, StageWorkspace,
};

/// Newton iterations allowed per step before the sample is declared failed.
pub const MAX_NEWTON_ITERATIONS: usize = 50;

/// Relative size of the residual F − F(s_free − G F), or of the last Newton correction, at
/// which the bit solve is converged (relative to W̄ob + |f| for the force and 1 N m + |t| for
/// the torque).
///
/// A delay law is piecewise smooth in the depth of cut (off bottom, contact engaging, full
/// contact; sticking and sliding), and within one piece Newton's method converges in a few
/// iterations, so the tolerance is set far below the scheme's own O(Δ) error rather than tuned
/// for one evaluation per step as [`super::exponential`]'s. It cannot be much smaller: the depth
/// of cut is the difference of two bit positions of metres, whose rounding the contact stiffness
/// σ a ℓ/d_r turns into ≈ 10⁻¹⁰ W̄ob of force.
pub const NEWTON_TOLERANCE: f64 = 1e-8;

/// A residual below this that no step reduces is taken as converged: for a bit barely touching
/// the rock the torque residual, relative to 1 N m + |t| with |t| of a few hundred N m, is the
/// rounding of the ≈ 10⁴ N m contact torques inside the law (≈ 2·10⁻⁸ measured).
const ROUNDING_FLOOR: f64 = 1e-6;

/// W samples under the exponential-implicit scheme with a law with memory.
#[derive(Debug, Clone)]
pub struct DelayedLanes<'a, const W: usize, V, L, P>
where
    V: Vector<W>,
    L: BitRockLaw + ?Sized,
    P: Process + LaneProcess + ?Sized,
{
    sys: StochasticDrillString<'a, L, P>,
    coefficients: ExponentialCoefficients,
    /// Response of the end-of-step bit axial position to the held load (f, t), m/N and m/(N m).
    position_gain: [f64; 2],
    /// Response of the end-of-step bit state (u̇, w, θ, u) to a held motor excess, for a top
    /// drive with a torque limit.
    motor_gain: [f64; 4],
    dt: f64,
    time: f64,
    /// The model state ξ, one vector of lanes per entry.
    xi: HeldState<V>,
    /// The process H.
    h: V,
    /// Bit motion at `time`, per lane.
    motion: [BitMotion; W],
    /// Bit axial position at `time`, per lane, m.
    position: [f64; W],
    /// Bit load at `time`, per lane (the Newton predictor of the next step).
    load: [BitLoad; W],
    /// Each lane's past.
    histories: [BitHistory; W],
    /// Lanes still running.
    alive: [bool; W],
    top: TopReadout,
}

impl<'a, const W: usize, V, L, P> DelayedLanes<'a, W, V, L, P>
where
    V: Vector<W>,
    L: BitRockLaw + ?Sized,
    P: Process + LaneProcess + ?Sized,
{
    /// Starts every lane at `time` from the model state `start` = ξ and the bit's past
    /// `history` (both from the deterministic warm-up), each with its own H (`process_value`),
    /// for steps of `dt` seconds.
    pub fn new(
        sys: StochasticDrillString<'a, L, P>,
        dt: f64,
        time: f64,
        start: &[f64],
        history: &BitHistory,
        process_value: Lanes<W>,
    ) -> DelayedLanes<'a, W, V, L, P> {
        let model = sys.model;
        let coefficients = ExponentialCoefficients::new(model, sys.process, dt);
        let position_gain = coefficients.step.load_response(&model.bit_axial_position);
        let motor_gain = coefficients.motor.as_ref().map_or([0.0; 4], |m| {
            [
                m.g[0],
                m.g[1],
                m.g[2],
                m.hold.dot(&model.bit_axial_position),
            ]
        });
        let xi = HeldState::new(&start[..sys.states()]);
        let motion = model.bit_motion(start);
        let position = dot(&model.bit_axial_position, start);
        let lanes = process_value.0;
        let load = std::array::from_fn(|l| {
            sys.law
                .load_with_history(&motion, position, history, sys.cutting_factor(lanes[l]))
                .0
        });
        DelayedLanes {
            sys,
            coefficients,
            position_gain,
            motor_gain,
            dt,
            time,
            xi,
            h: V::from_lanes(process_value),
            motion: [motion; W],
            position: [position; W],
            load,
            histories: std::array::from_fn(|_| history.clone()),
            alive: [true; W],
            top: TopReadout::new(model),
        }
    }

    /// Lane `l`'s past of the bit as it stands after the last step.
    pub fn history(&self, l: usize) -> &BitHistory {
        &self.histories[l]
    }
}

impl<const W: usize, V, L, P> Lockstep<W> for DelayedLanes<'_, W, V, L, P>
where
    V: Vector<W>,
    L: BitRockLaw + ?Sized,
    P: Process + LaneProcess + ?Sized,
{
    fn time(&self) -> f64 {
        self.time
    }

    #[inline(always)]
    fn step(&mut self, noise: Lanes<W>) -> [Option<StepFailure>; W] {
        let noise = V::from_lanes(noise);
        let (sys, c, dt) = (&self.sys, &self.coefficients, self.dt);
        let model = sys.model;
        let t0 = self.time;

        // H first: Itô, with the bit speed at the start of the step.
        self.h = match c.process_transition {
            Some((decay, scale)) => self.h * decay + noise * scale,
            None => {
                let speed = V::from_lanes(Lanes(self.motion.map(|m| m.angular_speed)));
                let (rate, intensity) = sys.process.coefficients_lanes(speed);
                let (decay, spread) = transition_factors(rate, dt);
                self.h * decay + intensity * spread * noise
            }
        };
        let cutting = cutting_factor(sys, self.h).to_lanes();

        // Free response (no bit load) with the exact top-boundary forcing.
        match c.motor {
            Some(_) => self.xi.advance::<true, W>(&c.step, t0),
            None => self.xi.advance::<false, W>(&c.step, t0),
        }
        let xi = self.xi.free();
        let free = [
            c.reads[0].project(xi).to_lanes().0,
            c.reads[1].project(xi).to_lanes().0,
            c.reads[2].project(xi).to_lanes().0,
            project(&model.bit_axial_position, xi).to_lanes().0,
        ];
        let gain = [c.g[0], c.g[1], c.g[2], self.position_gain];
        // The end-of-step motor demand without the held terms, per lane (a `match`, not a
        // closure, which may stay out of line without the kernel's target features).
        #[allow(clippy::manual_map)]
        let demand_free = match c.motor.as_ref() {
            Some(m) => Some(
                (m.row.project(xi) + V::splat(m.constant + m.slope * (t0 + dt)))
                    .to_lanes()
                    .0,
            ),
            None => None,
        };
        let mut excess = [0.0; W];

        let mut failures: [Option<StepFailure>; W] = [None; W];
        let mut force = [0.0; W];
        let mut torque = [0.0; W];
        for l in 0..W {
            if !self.alive[l] {
                continue;
            }
            let free = [free[0][l], free[1][l], free[2][l], free[3][l]];
            let held = match (c.motor.as_ref(), &demand_free) {
                (Some(motor), Some(d)) => Some(HeldExcess {
                    motor,
                    demand_free: d[l],
                    gain: self.motor_gain,
                }),
                _ => None,
            };
            let ends = EndState {
                free,
                gain,
                held: held.as_ref(),
            };
            let solved = solve_load(
                sys.law,
                &self.histories[l],
                &ends,
                self.load[l],
                cutting.0[l],
            );
            let Some(load) = solved else {
                failures[l] = Some(StepFailure::NoConvergence);
                self.alive[l] = false;
                continue;
            };
            excess[l] = held.as_ref().map_or(0.0, |h| h.excess(&load).0);
            let s = ends.at(&load);
            let motion = BitMotion {
                axial_speed: s[0],
                angular_speed: s[1],
                angle: s[2],
            };
            let finite = s.iter().all(|v| v.is_finite())
                && self.h.to_lanes().0[l].is_finite()
                && motion.angular_speed.abs() <= MAX_BIT_SPEED;
            if !finite {
                failures[l] = Some(StepFailure::Diverged {
                    bit_speed: motion.angular_speed,
                });
                self.alive[l] = false;
                continue;
            }
            self.histories[l].record(motion.angle, s[3], motion.angular_speed, motion.axial_speed);
            self.motion[l] = motion;
            self.position[l] = s[3];
            self.load[l] = load;
            force[l] = load.axial_force;
            torque[l] = load.torque;
        }
        self.xi.hold(HeldLoad {
            force: V::from_lanes(Lanes(force)),
            torque: V::from_lanes(Lanes(torque)),
            excess: V::from_lanes(Lanes(excess)),
        });
        self.time = t0 + dt;
        failures
    }

    #[inline(always)]
    fn observe(&self) -> LaneObservation<W> {
        LaneObservation {
            bit_speed: Lanes(self.motion.map(|m| m.angular_speed)),
            bit_axial_speed: Lanes(self.motion.map(|m| m.axial_speed)),
            torque_on_bit: Lanes(self.load.map(|l| l.torque)),
            process_value: self.h.to_lanes(),
        }
    }

    #[inline(always)]
    fn observe_top(&mut self) -> TopObservation<W> {
        let lanes = |f: fn(&BitLoad) -> f64| V::from_lanes(Lanes(self.load.each_ref().map(f)));
        let load = BitLoad {
            axial_force: lanes(|l| l.axial_force),
            torque: lanes(|l| l.torque),
        };
        let xi = self.xi.current(&self.coefficients.step);
        self.top.lanes(self.time, xi, &load)
    }
}

/// A motor torque limit's excess held over one lane's step.
struct HeldExcess<'m> {
    motor: &'m MotorHold,
    /// The end-of-step demand without the held terms, N m.
    demand_free: f64,
    /// Response of the end-of-step bit state (u̇, w, θ, u) to the held excess.
    gain: [f64; 4],
}

impl HeldExcess<'_> {
    /// The excess e for the held load, and −∂e/∂T_lin (1/(1 + h) at the limit, else 0):
    /// [`motor_excess`] on one lane.
    fn excess(&self, load: &BitLoad) -> (f64, f64) {
        let lane = Lanes::<1>::from;
        let (e, gain) = motor_excess::<1, Lanes<1>>(
            self.motor,
            lane(self.demand_free),
            &BitLoad {
                axial_force: lane(load.axial_force),
                torque: lane(load.torque),
            },
        );
        (e.get(), gain.get())
    }
}

/// The end-of-step bit state (u̇, w, θ, u) of one lane as a function of the held load F:
/// s = s_free − G F (+ g_m e(F) with a motor torque limit).
struct EndState<'h, 'm> {
    free: [f64; 4],
    gain: [[f64; 2]; 4],
    held: Option<&'h HeldExcess<'m>>,
}

impl EndState<'_, '_> {
    /// s at the held load `load`.
    #[inline(always)]
    fn at(&self, load: &BitLoad) -> [f64; 4] {
        let e = self.held.map_or(0.0, |h| h.excess(load).0);
        let motor = self.held.map_or([0.0; 4], |h| h.gain);
        std::array::from_fn(|k| {
            self.free[k] - (self.gain[k][0] * load.axial_force + self.gain[k][1] * load.torque)
                + motor[k] * e
        })
    }

    /// −∂s/∂F at `load`: G, less g_m ∂e/∂F while the motor is at its limit.
    #[inline(always)]
    fn sensitivity(&self, load: &BitLoad) -> [[f64; 2]; 4] {
        let Some(h) = self.held else {
            return self.gain;
        };
        let (_, gain) = h.excess(load);
        // ∂e/∂F = (∂e/∂T_lin)(∂T_lin/∂F), with ∂e/∂T_lin = −gain and ∂T_lin/∂F = −demand_load.
        let de = [gain * h.motor.demand_load[0], gain * h.motor.demand_load[1]];
        std::array::from_fn(|k| {
            [
                self.gain[k][0] - h.gain[k] * de[0],
                self.gain[k][1] - h.gain[k] * de[1],
            ]
        })
    }
}

/// Solves F = F(s_free − G F) for the held load F from `guess`: Newton's method with the
/// Jacobian I + (∂F/∂s) G, safeguarded by secant updates. `None` if it does not converge.
///
/// A law that saturates (the sticking regularization clamp(θ̇/ω_r, −1, 1)) has zero slope
/// outside its steep band, so from there the tangent step overshoots across the band and a plain
/// Newton iteration cycles between the two sides. A step that does not reduce the residual is
/// therefore not taken: the iteration stays and replaces its Jacobian by Broyden's update with the
/// secant along the rejected step, J ← J − R(F − δ) δᵀW/(δᵀWδ) (W the scaling of the norm), which
/// in one dimension is the regula falsi step between the two sides; an accepted step restores the
/// tangent.
fn solve_load<L: BitRockLaw + ?Sized>(
    law: &L,
    history: &BitHistory,
    ends: &EndState<'_, '_>,
    guess: BitLoad,
    cutting_factor: f64,
) -> Option<BitLoad> {
    let residual = |load: &BitLoad| -> ([f64; 2], BitLoadJacobian) {
        let s = ends.at(load);
        let motion = BitMotion {
            axial_speed: s[0],
            angular_speed: s[1],
            angle: s[2],
        };
        let (rock, jac) = law.load_with_history(&motion, s[3], history, cutting_factor);
        (
            [
                load.axial_force - rock.axial_force,
                load.torque - rock.torque,
            ],
            jac,
        )
    };
    // J = I + (∂F/∂s) G with ∂F/∂s as rows over (u̇, w, θ, u).
    let tangent = |jac: &BitLoadJacobian, load: &BitLoad| -> [[f64; 2]; 2] {
        let gain = ends.sensitivity(load);
        let rows = [
            [
                jac.force_axial_speed,
                jac.force_angular_speed,
                jac.force_angle,
                jac.force_axial_position,
            ],
            [
                jac.torque_axial_speed,
                jac.torque_angular_speed,
                jac.torque_angle,
                jac.torque_axial_position,
            ],
        ];
        let entry = |a: usize, b: usize| {
            rows[a][0] * gain[0][b]
                + rows[a][1] * gain[1][b]
                + rows[a][2] * gain[2][b]
                + rows[a][3] * gain[3][b]
        };
        [
            [1.0 + entry(0, 0), entry(0, 1)],
            [entry(1, 0), 1.0 + entry(1, 1)],
        ]
    };
    let force_scale = law.nominal_weight_on_bit().abs().max(1.0);
    let scales = |load: &BitLoad| {
        [
            force_scale + load.axial_force.abs(),
            1.0 + load.torque.abs(),
        ]
    };
    let size =
        |r: &[f64; 2], scale: &[f64; 2]| (r[0] / scale[0]).abs().max((r[1] / scale[1]).abs());
    let mut load = guess;
    let (mut r, jac) = residual(&load);
    let mut scale = scales(&load);
    let mut norm = size(&r, &scale);
    let mut j = tangent(&jac, &load);
    let mut converged = norm <= NEWTON_TOLERANCE;
    for _ in 0..MAX_NEWTON_ITERATIONS {
        if converged {
            break;
        }
        let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
        if det == 0.0 || !det.is_finite() {
            return None;
        }
        let delta = [
            (j[1][1] * r[0] - j[0][1] * r[1]) / det,
            (j[0][0] * r[1] - j[1][0] * r[0]) / det,
        ];
        let trial = BitLoad {
            axial_force: load.axial_force - delta[0],
            torque: load.torque - delta[1],
        };
        if size(&delta, &scale) <= NEWTON_TOLERANCE {
            load = trial;
            converged = true;
            break;
        }
        let (trial_r, trial_jac) = residual(&trial);
        let trial_norm = size(&trial_r, &scale);
        if trial_norm < norm {
            load = trial;
            r = trial_r;
            scale = scales(&load);
            norm = size(&r, &scale);
            converged = norm <= NEWTON_TOLERANCE;
            j = tangent(&trial_jac, &load);
        } else if norm <= ROUNDING_FLOOR {
            // The residual is as small as rounding lets it be: no step reduces it further.
            converged = true;
        } else {
            let weighted = [
                delta[0] / (scale[0] * scale[0]),
                delta[1] / (scale[1] * scale[1]),
            ];
            let length = delta[0] * weighted[0] + delta[1] * weighted[1];
            for (row, rt) in j.iter_mut().zip(trial_r) {
                row[0] -= rt * weighted[0] / length;
                row[1] -= rt * weighted[1] / length;
            }
        }
    }
    let finite = load.axial_force.is_finite() && load.torque.is_finite();
    (converged && finite).then_some(load)
}

/// The SDE of [`StochasticDrillString`] with the drift read through the bit's past.
struct WithHistory<'s, 'a, L: BitRockLaw + ?Sized, P: Process + ?Sized> {
    sys: &'s StochasticDrillString<'a, L, P>,
    history: &'s BitHistory,
}

impl<L: BitRockLaw + ?Sized, P: Process + ?Sized> WithHistory<'_, '_, L, P> {
    /// Bit motion, axial position and load at state x = [ξ, H].
    fn load(&self, x: &[f64]) -> (BitMotion, f64, BitLoad) {
        let n = self.sys.states();
        let model = self.sys.model;
        let motion = model.bit_motion(&x[..n]);
        let position = dot(&model.bit_axial_position, &x[..n]);
        let factor = self.sys.cutting_factor(x[n]);
        let load = self
            .sys
            .law
            .load_with_history(&motion, position, self.history, factor)
            .0;
        (motion, position, load)
    }
}

impl<L: BitRockLaw + ?Sized, P: Process + ?Sized> SdeProblem for WithHistory<'_, '_, L, P> {
    fn dim(&self) -> usize {
        self.sys.dim()
    }

    fn drift_inplace(&self, t: f64, x: &[f64], out: &mut [f64]) {
        let n = self.sys.states();
        let (motion, _, load) = self.load(x);
        self.sys
            .model
            .drift_inplace(t, &x[..n], &load, &mut out[..n]);
        out[n] = self.sys.process.drift(x[n], motion.angular_speed);
    }

    fn diffusion_inplace(&self, t: f64, x: &[f64], out: &mut [f64]) {
        self.sys.diffusion_inplace(t, x, out);
    }

    fn interpretation(&self) -> Interpretation {
        self.sys.interpretation()
    }

    fn noise_kind(&self) -> NoiseKind {
        self.sys.noise_kind()
    }
}

/// One sample of a law with memory under an explicit scheme, as a one-lane [`Lockstep`]: the
/// whole state [ξ, H] advanced by Eq (D.3) or (B.81), the drift's bit load read through the
/// sample's history, which is written at the end of every step.
#[derive(Debug, Clone)]
pub struct DelayedExplicitSample<'a, L: BitRockLaw + ?Sized, P: Process + ?Sized> {
    sys: StochasticDrillString<'a, L, P>,
    scheme: ExplicitScheme,
    dt: f64,
    time: f64,
    x: Vec<f64>,
    motion: BitMotion,
    load: BitLoad,
    history: BitHistory,
    workspace: StageWorkspace,
    top: TopReadout,
}

impl<'a, L: BitRockLaw + ?Sized, P: Process + ?Sized> DelayedExplicitSample<'a, L, P> {
    /// Starts `scheme` with steps of `dt` seconds at `time` from x = [ξ, H] and the bit's past
    /// `history`.
    pub fn new(
        sys: StochasticDrillString<'a, L, P>,
        scheme: ExplicitScheme,
        dt: f64,
        time: f64,
        x: Vec<f64>,
        history: BitHistory,
    ) -> DelayedExplicitSample<'a, L, P> {
        let (motion, _, load) = WithHistory {
            sys: &sys,
            history: &history,
        }
        .load(&x);
        DelayedExplicitSample {
            workspace: ModifiedHeun.workspace(sys.dim()),
            top: TopReadout::new(sys.model),
            sys,
            scheme,
            dt,
            time,
            x,
            motion,
            load,
            history,
        }
    }
}

impl<L: BitRockLaw + ?Sized, P: Process + ?Sized> Lockstep<1> for DelayedExplicitSample<'_, L, P> {
    fn time(&self) -> f64 {
        self.time
    }

    fn step(&mut self, noise: Lanes<1>) -> [Option<StepFailure>; 1] {
        let problem = WithHistory {
            sys: &self.sys,
            history: &self.history,
        };
        let (t, dt, dw) = (self.time, self.dt, self.dt.sqrt() * noise.get());
        match self.scheme {
            ExplicitScheme::ModifiedHeun => {
                ModifiedHeun.step_inplace(&problem, t, &mut self.x, dt, dw, &mut self.workspace)
            }
            ExplicitScheme::EulerMaruyama => {
                EulerMaruyama.step_inplace(&problem, t, &mut self.x, dt, dw, &mut self.workspace)
            }
        }
        self.time = t + dt;
        let (motion, position, load) = problem.load(&self.x);
        let w = motion.angular_speed;
        if w.abs() > MAX_BIT_SPEED || !self.x.iter().all(|v| v.is_finite()) {
            return [Some(StepFailure::Diverged { bit_speed: w })];
        }
        self.history
            .record(motion.angle, position, w, motion.axial_speed);
        (self.motion, self.load) = (motion, load);
        [None]
    }

    fn observe(&self) -> LaneObservation<1> {
        LaneObservation {
            bit_speed: self.motion.angular_speed.into(),
            bit_axial_speed: self.motion.axial_speed.into(),
            torque_on_bit: self.load.torque.into(),
            process_value: self.x[self.sys.states()].into(),
        }
    }

    fn observe_top(&mut self) -> TopObservation<1> {
        let x = &self.x[..self.sys.states()];
        self.top.one(self.time, x, &self.load)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Case;
    use crate::ensemble::{AnyProcess, MonteCarlo};
    use crate::rng::LaneNoise;

    #[test]
    fn each_sample_keeps_its_own_bounded_history_through_sticking_and_bouncing() {
        let case = Case::from_toml("[bit_rock]\nlaw = \"rgd\"\n[stochastic]\nwarmup = 50").unwrap();
        let mc = MonteCarlo::new(&case, &case.stochastic.cp).unwrap();
        let AnyProcess::Cp(process) = mc.process else {
            panic!("the coupled process")
        };
        let sys = StochasticDrillString {
            model: &mc.model,
            law: mc.law.as_ref(),
            process: &process,
            cutting_ratio: mc.cutting_ratio,
            offset: process.h(),
        };
        let start = mc.start_history.as_ref().expect("a law with memory");
        let mut lanes = DelayedLanes::<4, Lanes<4>, _, _>::new(
            sys,
            5e-4,
            mc.start_time,
            &mc.start_state,
            start,
            Lanes([0.0, 0.05, -0.05, 0.1]),
        );
        let mut noise = LaneNoise::new(1, [0, 1, 2, 3], 0);
        let bound = 2 * BitHistory::NODES_PER_WINDOW as usize + 2;
        let (mut stuck, mut off_bottom) = ([0usize; 4], [0usize; 4]);
        for _ in 0..100_000 {
            assert_eq!(lanes.step(noise.next_normal()), [None; 4]);
            let seen = lanes.observe();
            for l in 0..4 {
                assert!(lanes.history(l).len() <= bound);
                stuck[l] += usize::from(seen.bit_speed.0[l].abs() < 0.05);
                off_bottom[l] += usize::from(lanes.load[l].torque == 0.0);
            }
        }
        assert!(stuck.iter().all(|&n| n > 1000), "{stuck:?}");
        assert!(off_bottom.iter().all(|&n| n > 1000), "{off_bottom:?}");
        // Each lane wrote its own past: the histories differ.
        assert_ne!(lanes.history(0), lanes.history(1));
        assert_ne!(lanes.history(0), start);
    }
}
