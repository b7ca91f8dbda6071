//! Calibration of a rig model to a measured window: the cost function (a pure function of the
//! parameters and the measured summary) and its minimization by Nelder–Mead (argmin) from
//! several starts inside a box.
//!
//! **Cost.** Both signals are low-passed alike (zero phase, the case's cut-off) and summarized
//! by [`summarize`]; the cost is the weighted sum of squared misfits
//!
//! ```text
//! J = (r_f/0.1)² + (r_S/0.2)² + r_T̄² + r_σT² + ι_T²           (both models)
//!   + r_W̄² + r_σW² + ι_W²                                       (2-DOF only)
//! r_x = (x_sim − x_meas)/x_meas,   ι = ι_sim − ι_meas
//! ```
//!
//! with f the dominant stick-slip frequency, S the stick-slip severity (Eq 3.44), T̄/σT and
//! W̄/σW the mean and standard deviation of TOB and WOB, and ι the loop-shape indices of
//! [`super::SignalSummary`] (signed loop area per cycle over 2π σ_w σ_y, in [−1, 1] for an
//! ellipse), so that a loop turning the wrong way costs up to 4. Frequency and severity are what
//! Appendix A compares first (Figs A.8b, A.10) and what the acceptance of a calibration judges
//! (f within 5 %, S within 10 %): each is scaled by twice its tolerance, so a frequency 10 % off
//! costs as much as a TOB spread 100 % off. A lumped model cannot match every feature at once
//! (the 1-DOF model's TOB spread stays below the rig's at the rig's frequency); with the weights
//! at 4 the fit of run 175 gave away 4.6 % of frequency for a better σT, too near the 5 % edge.
//! The
//! misfit of features rather than of time histories is deliberate: the model and the rig start
//! from different states, so their stick-slip cycles are not in phase, and a point-by-point
//! misfit would reward a model that does not oscillate at all.
//!
//! **Search.** Every parameter p has bounds [lo, hi] (0 < lo < hi) and is searched on a log
//! scale through s ∈ [0, 1], p = lo (hi/lo)^s, because the coefficients span decades. Nelder–
//! Mead is unconstrained: a vertex outside the unit box is evaluated at its projection onto the
//! box plus a penalty 10·(distance to the box)². The first start is the case's parameters
//! (projected into the box); the others are drawn uniformly in the box from the Philox stream
//! keyed by the seed, so a calibration is reproducible. A simulation that fails counts as
//! [`FAILED_RUN_COST`].

use super::{
    RigCase, RigModel, RigModelKind, RigSignals, RigStructure, SignalSummary, simulate, summarize,
};
use crate::rng::NoiseStream;
use argmin::core::{CostFunction, Error as ArgminError, Executor, State};
use argmin::solver::neldermead::NelderMead;
use std::sync::Mutex;

/// Cost of a parameter set whose simulation failed.
pub const FAILED_RUN_COST: f64 = 1e3;

/// Names of the calibrated parameters of a model, in the order of parameter vectors.
pub fn parameter_names(kind: RigModelKind) -> &'static [&'static str] {
    match kind {
        RigModelKind::OneDof => &["b0", "b1", "b2", "b3"],
        RigModelKind::TwoDof => &[
            "a1",
            "a2",
            "a3",
            "a4",
            "a5",
            "epsilon",
            "mean_jack_force",
            "jack_amplitude",
        ],
    }
}

/// The calibrated parameters of the case's model, in the order of [`parameter_names`]: the one
/// list that both reading and setting parameter vectors go through.
fn parameter_fields(case: &mut RigCase) -> Vec<&mut f64> {
    match case.model {
        RigModelKind::OneDof => {
            let l = &mut case.one_dof;
            vec![&mut l.b0, &mut l.b1, &mut l.b2, &mut l.b3]
        }
        RigModelKind::TwoDof => {
            let l = &mut case.two_dof;
            vec![
                &mut l.a1,
                &mut l.a2,
                &mut l.a3,
                &mut l.a4,
                &mut l.a5,
                &mut l.epsilon,
                &mut l.mean_jack_force,
                &mut l.jack_amplitude,
            ]
        }
    }
}

/// The case's values of the calibrated parameters (SI units).
pub fn parameters_of(case: &RigCase) -> Vec<f64> {
    parameter_fields(&mut case.clone())
        .into_iter()
        .map(|v| *v)
        .collect()
}

/// The case with the calibrated parameters set to `p` (order of [`parameter_names`]).
pub fn with_parameters(case: &RigCase, p: &[f64]) -> RigCase {
    let mut c = case.clone();
    let fields = parameter_fields(&mut c);
    debug_assert_eq!(fields.len(), p.len(), "one value per calibrated parameter");
    for (field, &value) in fields.into_iter().zip(p) {
        *field = value;
    }
    c
}

/// Weight of the squared relative frequency misfit, 1/(2 × 5 %)² (module docs).
pub const FREQUENCY_WEIGHT: f64 = 100.0;
/// Weight of the squared relative stick-slip severity misfit, 1/(2 × 10 %)² (module docs).
pub const SEVERITY_WEIGHT: f64 = 25.0;

/// The misfit J of the module docs between a simulated and a measured summary.
pub fn misfit(kind: RigModelKind, sim: &SignalSummary, meas: &SignalSummary) -> f64 {
    let rel = |s: f64, m: f64| (s - m) / m;
    let mut j = FREQUENCY_WEIGHT
        * rel(sim.dominant_frequency_hz, meas.dominant_frequency_hz).powi(2)
        + SEVERITY_WEIGHT * rel(sim.stick_slip_severity_pct, meas.stick_slip_severity_pct).powi(2)
        + rel(sim.mean_torque_on_bit_n_m, meas.mean_torque_on_bit_n_m).powi(2)
        + rel(sim.std_torque_on_bit_n_m, meas.std_torque_on_bit_n_m).powi(2)
        + (sim.torque_loop_index - meas.torque_loop_index).powi(2);
    if kind == RigModelKind::TwoDof {
        j += rel(sim.mean_weight_on_bit_n, meas.mean_weight_on_bit_n).powi(2)
            + rel(sim.std_weight_on_bit_n, meas.std_weight_on_bit_n).powi(2)
            + (sim.weight_loop_index - meas.weight_loop_index).powi(2);
    }
    if j.is_finite() { j } else { FAILED_RUN_COST }
}

/// Seconds simulated before the window and filtered with it, so that the zero-phase filter's
/// ends fall outside the compared window, as for the measured record.
const FILTER_MARGIN_S: f64 = 1.0;

/// Simulates `case` with `structure` over `window`, low-passes the result at `cutoff_hz` and
/// summarizes it; `None` if the integration failed.
pub fn simulated_summary(
    case: &RigCase,
    structure: RigStructure,
    window: (f64, f64),
    cutoff_hz: f64,
) -> Option<(RigSignals, SignalSummary)> {
    let margin = FILTER_MARGIN_S.min(case.simulation.settle);
    let sim = super::RigSimulation {
        settle: case.simulation.settle - margin,
        ..case.simulation
    };
    let run = simulate(
        &RigModel::new(case, structure),
        &sim,
        (window.0 - margin, window.1),
    )
    .ok()?;
    let filtered = run.signals.lowpassed(cutoff_hz).window(window.0, window.1);
    let summary = summarize(&filtered);
    Some((filtered, summary))
}

/// The cost J of the parameters `p` (SI, order of [`parameter_names`]) against `measured`.
pub fn cost(
    case: &RigCase,
    structure: RigStructure,
    p: &[f64],
    measured: &SignalSummary,
    window: (f64, f64),
    cutoff_hz: f64,
) -> f64 {
    match simulated_summary(&with_parameters(case, p), structure, window, cutoff_hz) {
        Some((_, s)) => misfit(case.model, &s, measured),
        None => FAILED_RUN_COST,
    }
}

/// One cost evaluation of the search.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Evaluation {
    /// Start it belongs to (0 = the case's parameters).
    pub start: usize,
    /// Cost J.
    pub cost: f64,
    /// Lowest cost found so far over all starts.
    pub best_so_far: f64,
}

/// What a calibration found.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Calibration {
    /// Parameter names.
    pub names: Vec<&'static str>,
    /// Parameters before, SI.
    pub initial: Vec<f64>,
    /// Fitted parameters, SI.
    pub fitted: Vec<f64>,
    /// Cost of the initial parameters.
    pub initial_cost: f64,
    /// Cost of the fitted parameters.
    pub fitted_cost: f64,
    /// Bounds used, SI.
    pub bounds: Vec<(f64, f64)>,
    /// Best cost at the end of each start.
    pub start_costs: Vec<f64>,
    /// Nelder–Mead iterations per start.
    pub iterations: Vec<u64>,
    /// Every evaluation in order.
    pub history: Vec<Evaluation>,
    /// The seed of the extra starts.
    pub seed: u64,
}

/// Calibration failures that are not a bad fit.
#[derive(Debug, thiserror::Error)]
pub enum CalibrationError {
    /// A parameter has no bounds in the case.
    #[error("calibration.bounds.{0} is missing")]
    MissingBounds(&'static str),
    /// The optimizer stopped with an error.
    #[error("the optimizer failed: {0}")]
    Optimizer(String),
}

struct Problem<'a> {
    case: &'a RigCase,
    structure: RigStructure,
    measured: &'a SignalSummary,
    window: (f64, f64),
    cutoff_hz: f64,
    bounds: &'a [(f64, f64)],
    start: usize,
    history: &'a Mutex<Vec<Evaluation>>,
    progress: &'a (dyn Fn(&Evaluation) + Sync),
}

impl Problem<'_> {
    fn to_physical(&self, s: &[f64]) -> Vec<f64> {
        s.iter()
            .zip(self.bounds)
            .map(|(&s, &(lo, hi))| lo * (hi / lo).powf(s.clamp(0.0, 1.0)))
            .collect()
    }
}

impl CostFunction for Problem<'_> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, s: &Vec<f64>) -> Result<f64, ArgminError> {
        let outside: f64 = s.iter().map(|&v| (v - v.clamp(0.0, 1.0)).powi(2)).sum();
        let p = self.to_physical(s);
        let j = cost(
            self.case,
            self.structure,
            &p,
            self.measured,
            self.window,
            self.cutoff_hz,
        ) + 10.0 * outside;
        let mut history = self
            .history
            .lock()
            .map_err(|e| ArgminError::msg(e.to_string()))?;
        let best = history.last().map_or(j, |e| e.best_so_far.min(j));
        let e = Evaluation {
            start: self.start,
            cost: j,
            best_so_far: best,
        };
        history.push(e);
        drop(history);
        (self.progress)(&e);
        Ok(j)
    }
}

/// Fits the case's model parameters to the `measured` summary over `window` (module docs).
/// `progress` sees every evaluation.
pub fn calibrate(
    case: &RigCase,
    structure: RigStructure,
    measured: &SignalSummary,
    window: (f64, f64),
    progress: &(dyn Fn(&Evaluation) + Sync),
) -> Result<Calibration, CalibrationError> {
    let names = parameter_names(case.model);
    let bounds: Vec<(f64, f64)> = names
        .iter()
        .map(|n| {
            case.calibration
                .bounds_of(n)
                .ok_or(CalibrationError::MissingBounds(n))
        })
        .collect::<Result<_, _>>()?;
    let cutoff = case.data.lowpass_cutoff_hz;
    let initial = parameters_of(case);
    let initial_cost = cost(case, structure, &initial, measured, window, cutoff);
    let to_unit = |p: &[f64]| -> Vec<f64> {
        p.iter()
            .zip(&bounds)
            .map(|(&p, &(lo, hi))| ((p / lo).ln() / (hi / lo).ln()).clamp(0.0, 1.0))
            .collect()
    };
    let history = Mutex::new(Vec::new());
    let mut best: Option<(f64, Vec<f64>)> = None;
    let mut start_costs = Vec::new();
    let mut iterations = Vec::new();
    let mut rng = NoiseStream::new(case.calibration.seed, 0, 0);
    for start in 0..case.calibration.starts {
        let s0 = if start == 0 {
            to_unit(&initial)
        } else {
            (0..names.len()).map(|_| rng.next_f64()).collect()
        };
        // Edges of 0.15 in the unit box: a factor (hi/lo)^0.15 per parameter, ≈ 2 for a decade
        // and a half, stepping inward from a face of the box.
        let mut simplex = vec![s0.clone()];
        for i in 0..names.len() {
            let mut v = s0.clone();
            v[i] += if v[i] > 0.85 { -0.15 } else { 0.15 };
            simplex.push(v);
        }
        let problem = Problem {
            case,
            structure,
            measured,
            window,
            cutoff_hz: cutoff,
            bounds: &bounds,
            start,
            history: &history,
            progress,
        };
        let solver = NelderMead::new(simplex)
            .with_sd_tolerance(1e-4)
            .map_err(|e| CalibrationError::Optimizer(e.to_string()))?;
        let result = Executor::new(problem, solver)
            .configure(|state| state.max_iters(case.calibration.max_iterations))
            .run()
            .map_err(|e| CalibrationError::Optimizer(e.to_string()))?;
        let state = result.state();
        let j = state.get_best_cost();
        let s = state.get_best_param().cloned().unwrap_or(s0);
        start_costs.push(j);
        iterations.push(state.get_iter());
        if best.as_ref().is_none_or(|(b, _)| j < *b) {
            best = Some((j, s));
        }
    }
    let (fitted_cost, s) = best.ok_or(CalibrationError::Optimizer("no start ran".into()))?;
    let fitted = s
        .iter()
        .zip(&bounds)
        .map(|(&s, &(lo, hi))| lo * (hi / lo).powf(s.clamp(0.0, 1.0)))
        .collect();
    let history = history.into_inner().unwrap_or_default();
    Ok(Calibration {
        names: names.to_vec(),
        initial,
        fitted,
        initial_cost,
        fitted_cost,
        bounds,
        start_costs,
        iterations,
        history,
        seed: case.calibration.seed,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rig::signal::LoopDirection;

    fn summary(f: f64, loop_index: f64) -> SignalSummary {
        SignalSummary {
            dominant_frequency_hz: f,
            stick_slip_severity_pct: 117.0,
            mean_top_speed_rad_s: 8.7,
            mean_bit_speed_rad_s: 8.7,
            mean_torque_on_bit_n_m: 2.1,
            std_torque_on_bit_n_m: 0.64,
            mean_weight_on_bit_n: 554.0,
            std_weight_on_bit_n: 58.0,
            torque_loop_index: loop_index,
            weight_loop_index: -0.7,
            torque_loop_direction: LoopDirection::of_area(loop_index),
            weight_loop_direction: LoopDirection::Clockwise,
        }
    }

    #[test]
    fn misfit_vanishes_at_the_measurement_and_punishes_a_reversed_loop() {
        let m = summary(2.7, -0.3);
        assert_eq!(misfit(RigModelKind::TwoDof, &m, &m), 0.0);
        // 5 % off in frequency costs 100 × 0.05²; the loop turning the other way costs 0.6².
        let f = misfit(RigModelKind::TwoDof, &summary(2.835, -0.3), &m);
        assert!((f - 0.25).abs() < 1e-12, "{f}");
        let l = misfit(RigModelKind::OneDof, &summary(2.7, 0.3), &m);
        assert!((l - 0.36).abs() < 1e-12, "{l}");
        let nan = misfit(RigModelKind::OneDof, &summary(f64::NAN, 0.3), &m);
        assert_eq!(nan, FAILED_RUN_COST);
    }

    #[test]
    fn parameters_round_trip_through_the_case() {
        for kind in ["1dof", "2dof"] {
            let case = RigCase::from_toml(&format!("[rig]\nmodel = \"{kind}\"")).unwrap();
            let p: Vec<f64> = parameters_of(&case).iter().map(|v| v * 1.5).collect();
            assert_eq!(parameters_of(&with_parameters(&case, &p)), p);
            assert_eq!(parameter_names(case.model).len(), p.len());
            for n in parameter_names(case.model) {
                assert!(case.calibration.bounds_of(n).is_some(), "{n}");
            }
        }
    }
}
