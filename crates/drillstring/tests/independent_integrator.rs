//! The drill-string's results must not depend on the solver (SPEC §1): the project's TR-BDF2
//! integrator against an independent one, the Radau IIA method of order 5 (Hairer & Wanner's
//! RADAU5 as implemented by `russell_ode`), on the same reduced model. Stick-slip severity and
//! dominant frequency agree to 1e-4 relative — at 65 and 100 kN (the dissertation's cases) and at
//! 300 kN, where the bit turns backwards in every cycle and the Tucker–Wang axial damper
//! 1/(a2 Z²) passes through its singularity at zero bit speed.

#![allow(clippy::needless_range_loop)] // the Jacobian is assembled entry by entry

use drillstring::bit_rock::BitRockLaw;
use drillstring::config::Case;
use drillstring::reduced::{Block, ReducedModel};
use drillstring::simulate::{Model, ResponseSummary, simulate, summarize};
use drillstring::system::{DrillString, Observation, ReducedSystem};
use russell_lab::Vector;
use russell_ode::prelude::*;
use russell_sparse::{CooMatrix, Sym};

/// What the dense-output callback records at every output time, with the system that observes.
struct Recorder<'a> {
    observer: ReducedSystem<'a, dyn BitRockLaw>,
    observations: Vec<Observation>,
}

/// Integrates the reduced model of `case` with Radau5 at relative tolerance `rtol` and
/// summarizes the result like `simulate` does.
fn radau5(case: &Case, rtol: f64) -> ResponseSummary {
    let built = Model::new(case).expect("the case models");
    let system = built.reduced_system();
    let model: ReducedModel = system.model().clone();
    let law: &dyn BitRockLaw = built.law.as_ref();
    let n = model.len();
    let m = &model;
    let mut ode = System::new(
        n,
        move |f: &mut Vector, t: f64, y: &Vector, _: &mut Recorder| {
            let load = law.load(&m.bit_motion(y.as_data()), 1.0);
            m.drift_inplace(t, y.as_data(), &load, f.as_mut_data());
            Ok(())
        },
    );
    // ∂F/∂ξ = A − B J C: the blocks of A plus the bit terms.
    ode.set_jacobian(
        None,
        Sym::No,
        move |jj: &mut CooMatrix, alpha: f64, _t: f64, y: &Vector, _: &mut Recorder| {
            jj.reset();
            let (_, j) = law.load_and_jacobian(&m.bit_motion(y.as_data()), 1.0);
            let mut dense = vec![vec![0.0; n]; n];
            let mut k = 0;
            for block in &m.blocks {
                match block {
                    Block::Pair(a) => {
                        for r in 0..2 {
                            for c in 0..2 {
                                dense[k + r][k + c] = a[r][c];
                            }
                        }
                        k += 2;
                    }
                    Block::Single(a) => {
                        dense[k][k] = *a;
                        k += 1;
                    }
                }
            }
            for r in 0..n {
                for c in 0..n {
                    let force = j.force_axial_speed * m.bit_axial_speed[c]
                        + j.force_angular_speed * m.bit_speed[c]
                        + j.force_angle * m.bit_angle[c];
                    let torque = j.torque_axial_speed * m.bit_axial_speed[c]
                        + j.torque_angular_speed * m.bit_speed[c]
                        + j.torque_angle * m.bit_angle[c];
                    let v = dense[r][c] - m.bit_force[r] * force - m.bit_torque[r] * torque;
                    if v != 0.0 {
                        jj.put(r, c, alpha * v)?;
                    }
                }
            }
            Ok(())
        },
    )
    .expect("the Jacobian callback is accepted");
    let mut params = Params::new(Method::Radau5);
    params
        .set_tolerances(rtol * 1e-2, rtol, None)
        .expect("valid tolerances");
    params.step.n_step_max = 10_000_000;
    params.step.h_ini = 1e-6;
    let mut solver = OdeSolver::new(params, ode).expect("Radau5 solver");
    let observer = built.reduced_system();
    let y0 = observer.initial_state(case.operation.initial_axial_speed);
    let mut y = Vector::from(&y0);
    let mut out = Output::new();
    out.set_dense_h_out(case.simulation.output_interval)
        .expect("output interval")
        .set_dense_callback(|_, _, t, y: &Vector, rec: &mut Recorder| {
            let o = rec.observer.observe(t, y.as_data());
            rec.observations.push(o);
            Ok(false)
        });
    let mut recorder = Recorder {
        observer,
        observations: Vec::new(),
    };
    solver
        .solve(
            &mut y,
            0.0,
            case.simulation.duration,
            None,
            &mut recorder,
            Some(&mut out),
        )
        .expect("Radau5 integrates the case");
    summarize(
        &recorder.observations,
        case.operation.top_speed,
        case.simulation.window,
        case.simulation.stuck_speed,
    )
}

fn ours(case: &Case) -> ResponseSummary {
    let sim = simulate(&Model::new(case).expect("the case models"), &mut |_| {})
        .expect("TR-BDF2 integrates the case");
    summarize(
        &sim.observations,
        case.operation.top_speed,
        case.simulation.window,
        case.simulation.stuck_speed,
    )
}

/// Both integrators on the default case at `wob_kn`, ours at relative tolerance `rtol` (absolute
/// `rtol`/100), Radau5 at 1e-8.
fn check(wob_kn: f64, duration: f64, rtol: f64) -> (ResponseSummary, ResponseSummary) {
    let case = Case::from_toml(&format!(
        "[operation]\nweight_on_bit = \"{wob_kn} kN\"\n[simulation]\nduration = {duration}\n\
         window = 100\nrelative_tolerance = {rtol:e}\nabsolute_tolerance = {:e}",
        rtol * 1e-2
    ))
    .expect("valid case");
    let (a, b) = (ours(&case), radau5(&case, 1e-8));
    let rel = |x: f64, y: f64| ((x - y) / y).abs();
    assert!(
        rel(a.stick_slip_severity_pct, b.stick_slip_severity_pct) < 1e-4,
        "{wob_kn} kN: S_ss {a:?} vs {b:?}"
    );
    assert!(
        rel(a.dominant_frequency_hz, b.dominant_frequency_hz) < 1e-4,
        "{wob_kn} kN: frequency {a:?} vs {b:?}"
    );
    (a, b)
}

#[test]
fn no_stick_slip_at_65_kn_by_both_integrators() {
    // What is left of the start-up transient at 65 kN is an oscillation of 2·10⁻⁴ Ω (S_ss ≈ 0.02 %),
    // which the default tolerance 1e-5 resolves to 1 % of itself (0.0209 % against 0.0211 %) and
    // 1e-7 to 2.4·10⁻⁴: the comparison to 1e-4 runs at 1e-8.
    let (a, _) = check(65.0, 250.0, 1e-8);
    assert!(a.stick_slip_severity_pct < 1.0, "{a:?}");
}

#[test]
fn stick_slip_at_100_kn_by_both_integrators() {
    let (a, _) = check(100.0, 250.0, 1e-5);
    assert!(a.stick_slip_severity_pct > 100.0, "{a:?}");
}

#[test]
fn backward_rotation_at_300_kn_by_both_integrators() {
    let (a, b) = check(300.0, 250.0, 1e-5);
    // The bit turns backwards in every cycle (≈ −1.6 rad/s).
    assert!(
        a.min_bit_speed_rad_s < -1.0 && b.min_bit_speed_rad_s < -1.0,
        "{a:?} {b:?}"
    );
    assert!(
        (a.min_bit_speed_rad_s - b.min_bit_speed_rad_s).abs() < 1e-3,
        "{a:?} vs {b:?}"
    );
}
