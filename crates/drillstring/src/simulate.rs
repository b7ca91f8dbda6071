//! Deterministic runs of a case: build the model once, integrate it, summarize the response.
//!
//! [`Model`] holds everything derived from a [`Case`] before time integration (FE matrices,
//! prestress, modes, reduced basis, bit–rock law); [`simulate`] integrates it with the stiff
//! integrator and records an [`Observation`] at every output time; [`summarize`] computes the
//! quantities of Section 3.6 (stick-slip severity Eq 3.44, dominant frequency, rate of
//! penetration) over the steady-state window.

use crate::bit_rock::{BitRockLaw, law_from_settings};
use crate::config::{Case, ModelKind};
use crate::fe::{FeModel, Prestress};
use crate::integrate::{
    FirstOrder, IntegrationError, METHOD_NAME, SolverStats, StateSpan, Tolerances, solve,
};
use crate::modal::{Constrained, ModalAnalysis, ReducedBasis};
use crate::stats;
use crate::system::{DrillString, FullSystem, Observation, ReducedSystem};

/// Everything derived from a case before time integration.
#[derive(Debug)]
pub struct Model {
    /// The case it was built from.
    pub case: Case,
    /// FE matrices.
    pub fe: FeModel,
    /// Static prestressed configuration at the case's W̄ob.
    pub prestress: Prestress,
    /// Equations after the boundary conditions.
    pub constrained: Constrained,
    /// Modes of the constrained problem.
    pub modes: ModalAnalysis,
    /// The reduced basis with the case's n_TM, n_AM.
    pub basis: ReducedBasis,
    /// The bit–rock law at the case's W̄ob.
    pub law: Box<dyn BitRockLaw>,
}

impl Model {
    /// Builds the model of a validated case.
    pub fn new(case: &Case) -> Model {
        let fe = FeModel::new(case);
        let prestress = fe.prestress(case.operation.weight_on_bit);
        let law = law_from_settings(&case.bit_rock, case.operation.weight_on_bit);
        let constrained = Constrained::new(&fe, law.axially_locked());
        let modes = ModalAnalysis::new(&constrained);
        let basis = ReducedBasis::new(
            &constrained,
            &modes,
            case.model.torsional_modes,
            case.model.axial_modes,
        );
        Model {
            case: case.clone(),
            fe,
            prestress,
            constrained,
            modes,
            basis,
            law,
        }
    }

    /// The reduced system of Eq (3.42) with this model's law.
    pub fn reduced_system(&self) -> ReducedSystem<'_, dyn BitRockLaw> {
        ReducedSystem::new(
            &self.fe,
            &self.constrained,
            &self.basis,
            self.case.operation.top_speed,
            self.law.as_ref(),
        )
    }

    /// The full FE system, with K_g when the case asks for it.
    pub fn full_system(&self) -> FullSystem<'_, dyn BitRockLaw> {
        let prestress = self
            .case
            .model
            .geometric_stiffness
            .then(|| self.prestress.displacement.iter().copied().collect());
        FullSystem::new(
            &self.fe,
            &self.constrained,
            self.case.operation.top_speed,
            self.law.as_ref(),
            prestress,
        )
    }
}

/// A deterministic response.
#[derive(Debug, Clone)]
pub struct Simulation {
    /// One observation per output time, from t = 0 to the end.
    pub observations: Vec<Observation>,
    /// Integrator statistics.
    pub stats: SolverStats,
    /// The integrator's name.
    pub method: &'static str,
    /// The model's final state.
    pub final_state: Vec<f64>,
    /// Which model was integrated.
    pub model_kind: ModelKind,
}

/// Integrates the case's model for `case.simulation.duration`. `progress(t)` is called at every
/// output time.
pub fn simulate(
    model: &Model,
    progress: &mut dyn FnMut(f64),
) -> Result<Simulation, IntegrationError> {
    let case = &model.case;
    match case.model.kind {
        ModelKind::Reduced => run(
            &mut model.reduced_system(),
            case,
            ModelKind::Reduced,
            progress,
        ),
        ModelKind::Full => run(
            &mut FirstOrder::new(model.full_system()),
            case,
            ModelKind::Full,
            progress,
        ),
    }
}

/// The integrator tolerances of a case.
pub fn tolerances(case: &Case) -> Tolerances {
    Tolerances {
        relative: case.simulation.relative_tolerance,
        absolute: case.simulation.absolute_tolerance,
        max_step: case.simulation.output_interval.max(1e-3) * 5.0,
        ..Tolerances::default()
    }
}

fn run<S: DrillString + ?Sized>(
    system: &mut S,
    case: &Case,
    kind: ModelKind,
    progress: &mut dyn FnMut(f64),
) -> Result<Simulation, IntegrationError> {
    let y0 = system.initial_state(case.operation.initial_axial_speed);
    let dt = case.simulation.output_interval;
    let capacity = (case.simulation.duration / dt).ceil() as usize + 2;
    let mut records: Vec<(f64, Vec<f64>)> = Vec::with_capacity(capacity);
    let span = StateSpan {
        t0: 0.0,
        t_end: case.simulation.duration,
        dt_out: dt,
        y0: &y0,
    };
    let end = solve(system, span, &tolerances(case), &mut |t, y| {
        records.push((t, y.to_vec()));
        progress(t);
        true
    })?;
    let observations = records.iter().map(|(t, y)| system.observe(*t, y)).collect();
    Ok(Simulation {
        observations,
        stats: end.stats,
        method: METHOD_NAME,
        final_state: end.y,
        model_kind: kind,
    })
}

/// The quantities of Section 3.6 over a steady-state window.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ResponseSummary {
    /// Stick-slip severity S_ss, Eq (3.44), %.
    pub stick_slip_severity_pct: f64,
    /// Frequency of the largest peak of the bit-speed PSD above 0.02 Hz, Hz.
    pub dominant_frequency_hz: f64,
    /// Mean rate of penetration, m/h.
    pub rate_of_penetration_m_per_h: f64,
    /// max(bit speed)/Ω.
    pub max_bit_speed_over_top: f64,
    /// min(bit speed), rad/s.
    pub min_bit_speed_rad_s: f64,
    /// max(bit speed), rad/s.
    pub max_bit_speed_rad_s: f64,
    /// Fraction of the window with bit speed below the stuck threshold.
    pub stuck_fraction: f64,
    /// The threshold, rad/s.
    pub stuck_speed_rad_s: f64,
    /// Whether the bit axial speed went negative in the window.
    pub bit_reversed_axially: bool,
    /// Smallest bit axial speed in the window, m/s.
    pub min_bit_axial_speed_m_s: f64,
    /// Window start, s.
    pub window_start_s: f64,
    /// Window end, s.
    pub window_end_s: f64,
}

/// Lowest frequency considered for the dominant peak (excludes the mean and slow drift), Hz.
pub const MIN_DOMINANT_FREQUENCY_HZ: f64 = 0.02;

/// Summarizes the observations with t ≥ end − `window`.
pub fn summarize(
    observations: &[Observation],
    top_speed: f64,
    window: f64,
    stuck_speed: f64,
) -> ResponseSummary {
    let end = observations.last().map_or(0.0, |o| o.time);
    let start = end - window;
    let w: Vec<&Observation> = observations
        .iter()
        .filter(|o| o.time >= start - 1e-9)
        .collect();
    let bit_speed: Vec<f64> = w.iter().map(|o| o.bit_speed).collect();
    let time: Vec<f64> = w.iter().map(|o| o.time).collect();
    let axial: Vec<f64> = w.iter().map(|o| o.bit_axial_displacement).collect();
    let axial_speed_min = w
        .iter()
        .map(|o| o.bit_axial_speed)
        .fold(f64::INFINITY, f64::min);
    let fs = if time.len() > 1 {
        (time.len() - 1) as f64 / (time[time.len() - 1] - time[0])
    } else {
        1.0
    };
    let psd = stats::welch_psd(&bit_speed, fs, spectral_segment(bit_speed.len(), fs));
    let max = bit_speed.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let min = bit_speed.iter().copied().fold(f64::INFINITY, f64::min);
    ResponseSummary {
        stick_slip_severity_pct: stats::stick_slip_severity(&bit_speed, top_speed),
        dominant_frequency_hz: stats::dominant_frequency(&psd, MIN_DOMINANT_FREQUENCY_HZ),
        rate_of_penetration_m_per_h: stats::mean_rate_of_penetration_m_per_h(&time, &axial),
        max_bit_speed_over_top: max / top_speed,
        min_bit_speed_rad_s: min,
        max_bit_speed_rad_s: max,
        stuck_fraction: stats::fraction_below(&bit_speed, stuck_speed),
        stuck_speed_rad_s: stuck_speed,
        bit_reversed_axially: axial_speed_min < 0.0,
        min_bit_axial_speed_m_s: axial_speed_min,
        window_start_s: time.first().copied().unwrap_or(start),
        window_end_s: end,
    }
}

/// Welch segment length for spectra of a signal of `len` samples at `fs` Hz: 50 s segments
/// (0.02 Hz resolution), or the whole signal when shorter — stick-slip is a few tenths of a Hz.
pub fn spectral_segment(len: usize, fs: f64) -> usize {
    ((50.0 * fs) as usize).min(len).max(2)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run_case(toml: &str) -> (Simulation, ResponseSummary) {
        let case = Case::from_toml(toml).unwrap();
        let model = Model::new(&case);
        let sim = simulate(&model, &mut |_| {}).unwrap();
        let s = summarize(
            &sim.observations,
            case.operation.top_speed,
            case.simulation.window,
            case.simulation.stuck_speed,
        );
        (sim, s)
    }

    fn at(sim: &Simulation, t: f64) -> Observation {
        *sim.observations
            .iter()
            .find(|o| (o.time - t).abs() < 1e-9)
            .unwrap()
    }

    #[test]
    fn stick_slip_at_100_kn_matches_section_3_6_3() {
        let (sim, s) = run_case("");
        assert!((s.stick_slip_severity_pct - 112.0).abs() <= 2.0, "{s:?}");
        assert!((s.dominant_frequency_hz - 0.17).abs() <= 0.01, "{s:?}");
        assert!(!s.bit_reversed_axially, "{s:?}");
        // The bit drills: mean rate of penetration a little below the 15 m/h start.
        assert!(
            s.rate_of_penetration_m_per_h > 5.0 && s.rate_of_penetration_m_per_h < 15.0,
            "{s:?}"
        );
        // Output every 10 ms from 0 to 250 s.
        assert_eq!(sim.observations.len(), 25_001);
    }

    #[test]
    fn no_stick_slip_at_65_kn() {
        let (sim, s) = run_case("[operation]\nweight_on_bit = \"65 kN\"");
        assert!(s.stick_slip_severity_pct < 1.0, "{s:?}");
        assert!((s.dominant_frequency_hz - 0.19).abs() <= 0.01, "{s:?}");
        // Steady drilling: the bit turns at Ω and the top torque balances the bit torque plus
        // the Rayleigh drag α·I_total·Ω on the rigid rotation (SPEC §4 item 5).
        let last = sim.observations.last().unwrap();
        assert!((last.bit_speed / last.top_speed - 1.0).abs() < 1e-3);
        let case = Case::from_toml("[operation]\nweight_on_bit = \"65 kN\"").unwrap();
        let fe = crate::fe::FeModel::new(&case);
        let polar_inertia: f64 = fe
            .elements
            .iter()
            .map(|e| e.density * e.polar_moment * e.length)
            .sum();
        let drag = case.damping.alpha * polar_inertia * case.operation.top_speed;
        assert!(
            (last.top_torque - last.torque_on_bit - drag).abs() < 0.01 * last.top_torque,
            "{last:?}, drag {drag}"
        );
    }

    #[test]
    fn onset_of_stick_slip_lies_between_68_and_71_kn() {
        let (_, s68) = run_case("[operation]\nweight_on_bit = \"68 kN\"");
        let (_, s71) = run_case("[operation]\nweight_on_bit = \"71 kN\"");
        assert!(s68.stick_slip_severity_pct < 5.0, "{s68:?}");
        assert!(s71.stick_slip_severity_pct > 10.0, "{s71:?}");
    }

    #[test]
    fn full_and_reduced_models_agree_and_geometric_stiffness_is_negligible() {
        let (_, reduced) = run_case("");
        let (_, full) = run_case("[model]\nkind = \"full\"");
        let (_, nonlinear) = run_case("[model]\nkind = \"full\"\ngeometric_stiffness = true");
        let rel = |a: f64, b: f64| (a / b - 1.0).abs();
        assert!(
            rel(
                full.stick_slip_severity_pct,
                reduced.stick_slip_severity_pct
            ) < 0.02,
            "{full:?} vs {reduced:?}"
        );
        assert!(
            rel(
                nonlinear.stick_slip_severity_pct,
                full.stick_slip_severity_pct
            ) < 0.01,
            "{nonlinear:?} vs {full:?}"
        );
        assert!((full.dominant_frequency_hz - reduced.dominant_frequency_hz).abs() < 0.01);
    }

    #[test]
    fn tolerances_a_hundred_apart_agree_at_50_s() {
        let (loose, _) = run_case(
            "[simulation]\nduration = 60\nwindow = 10\nrelative_tolerance = 1e-5\nabsolute_tolerance = 1e-7",
        );
        let (tight, _) = run_case(
            "[simulation]\nduration = 60\nwindow = 10\nrelative_tolerance = 1e-7\nabsolute_tolerance = 1e-9",
        );
        let (a, b) = (at(&loose, 50.0).bit_speed, at(&tight, 50.0).bit_speed);
        assert!((a / b - 1.0).abs() < 1e-4, "{a} vs {b}");
    }

    #[test]
    fn model_2_runs_with_the_bit_axially_locked() {
        for wob in ["100 kN", "255 kN"] {
            for kg in [false, true] {
                let toml = format!(
                    "[bit_rock]\nlaw = \"model-2\"\n[operation]\nweight_on_bit = \"{wob}\"\n[model]\nkind = \"full\"\ngeometric_stiffness = {kg}\n[simulation]\nduration = 40\nwindow = 20"
                );
                let (sim, s) = run_case(&toml);
                assert!(
                    sim.observations
                        .iter()
                        .all(|o| o.bit_axial_displacement == 0.0 && o.bit_axial_speed == 0.0)
                );
                assert!(s.stick_slip_severity_pct.is_finite(), "{wob}: {s:?}");
                // The law has no axial force: the weight on bit stays W̄ob.
                assert!(
                    sim.observations
                        .iter()
                        .all(|o| o.weight_on_bit == sim.observations[0].weight_on_bit)
                );
            }
        }
    }
}
