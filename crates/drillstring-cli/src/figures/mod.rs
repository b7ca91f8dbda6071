//! Publication figures of the subcommands, built as declarative [`crate::plot::Figure`]s from
//! results the library has already computed. The figures only arrange and convert units
//! (kN, kN m, mm/rev) for display; they compute nothing the data files do not hold, except the
//! spectra, spectrogram and the law's static curve, which come from library functions, and the
//! per-speed-bin quantiles of TOB of the ensemble's bit–rock interaction graph.

mod ensemble;
mod identify;
mod modes;
mod simulation;
mod study;

pub use ensemble::render_ensemble_figures;
pub use identify::{FittedProcess, IdentifyFigures, render_identify_figures};
pub use modes::{ModalResults, render_modal_figures};
pub use simulation::render_simulation_figures;
pub use study::{MapData, SweepData, render_map_figures, render_sweep_figures};

use crate::plot::Series;

/// Upper end of the spectra, Hz: stick-slip and its first harmonics (Figs 3.21, 3.31, 4.25).
const PSD_MAX_HZ: f64 = 2.0;
/// Decades of PSD shown below the peak; deeper troughs carry no information at this scale.
const PSD_DECADES: f64 = 7.0;
/// Headroom above the data that keeps the top corners free for a legend or a label.
const HEADROOM: f64 = 1.2;

/// x label of every plot along the string.
fn depth_axis() -> String {
    "Depth (m)".into()
}

/// x label of every time history.
fn time_axis() -> String {
    "Time (s)".into()
}

fn bit_speed_axis() -> String {
    "Bit speed (rad/s)".into()
}

fn torque_axis() -> String {
    "Torque (kN m)".into()
}

/// A solid line in palette colour `color`; an empty `name` keeps it out of the legend.
fn line(name: &str, x: Vec<f64>, y: Vec<f64>, color: usize) -> Series {
    Series {
        name: name.into(),
        x,
        y,
        color: Some(color),
        ..Series::default()
    }
}

/// A range from 0 (a stuck bit, a slack string) to `headroom` times the largest value.
fn from_zero(values: impl Iterator<Item = f64>, headroom: f64) -> (f64, f64) {
    let top = values.filter(|v| v.is_finite()).fold(0.0, f64::max);
    (0.0, if top > 0.0 { headroom * top } else { 1.0 })
}

/// SI to kilo-units (N → kN, N m → kN m), the scale drillers read.
fn kilo(v: f64) -> f64 {
    v * 1e-3
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::commands::mc::{run_ensemble, selected_processes};
    use crate::commands::modes::{analyse, write_data};
    use crate::test_support::temp_dir;
    use drillstring::config::Case;
    use drillstring::simulate::{Model, simulate, summarize};
    use std::path::Path;

    /// Every stem has a PNG and an SVG of more than a blank canvas, and the SVG holds `label`.
    fn assert_figures(dir: &Path, stems: &[(&str, &str)]) {
        for (stem, label) in stems {
            let png = std::fs::read(dir.join(format!("{stem}.png"))).expect("PNG written");
            assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "{stem}.png");
            assert!(png.len() > 20_000, "{stem}.png is only {} bytes", png.len());
            let svg =
                std::fs::read_to_string(dir.join(format!("{stem}.svg"))).expect("SVG written");
            assert!(svg.len() > 5_000, "{stem}.svg is only {} bytes", svg.len());
            assert!(svg.contains(label), "{stem}.svg lacks {label:?}");
        }
    }

    #[test]
    fn simulate_writes_every_figure() {
        let case = Case::from_toml("[simulation]\nduration = 20\nwindow = 10\n").expect("case");
        let sim = simulate(&Model::new(&case), &mut |_| {}).expect("simulation");
        let summary = summarize(
            &sim.observations,
            case.operation.top_speed,
            case.simulation.window,
            case.simulation.stuck_speed,
        );
        let dir = temp_dir("sim-figures");
        render_simulation_figures(&case, &sim.observations, &summary, &dir).expect("figures");
        assert_figures(
            &dir,
            &[
                ("bit_speed", "Time (s)"),
                ("phase_portrait", "Twist"),
                ("torques", "Torque (kN m)"),
                ("bit_panel", "Depth of cut (mm/rev)"),
                ("tob_vs_speed", "f_bit = 0"),
                ("psd", "Frequency (Hz)"),
            ],
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn mc_writes_every_figure() {
        let case = Case::from_toml(
            "[stochastic]\nsamples = 3\nduration = 10\nwarmup = 20\npresimulation = 1\n",
        )
        .expect("case");
        let ensembles: Vec<_> = selected_processes(&case, "both")
            .expect("processes")
            .iter()
            .map(|(key, settings)| run_ensemble(&case, key, settings, true).expect("ensemble"))
            .collect();
        let dir = temp_dir("mc-figures");
        render_ensemble_figures(&ensembles, &dir).expect("figures");
        let mut stems = vec![
            ("severity_ecdf".to_string(), "deterministic"),
            ("convergence".to_string(), "Number of samples"),
            (
                "cutting_coefficient_spectrogram_cp".to_string(),
                "Frequency (Hz)",
            ),
        ];
        for p in ["ou", "cp"] {
            stems.extend([
                (format!("bit_speed_envelope_{p}"), "95 % envelope"),
                (format!("axial_speed_envelope_{p}"), "mm/s"),
                (format!("realization_{p}"), "Sample 0"),
                (format!("tob_vs_speed_envelope_{p}"), "Torque on bit (kN m)"),
                (format!("cutting_coefficient_{p}"), "a4m"),
                (format!("psd_envelope_{p}"), "Frequency (Hz)"),
            ]);
        }
        let stems: Vec<(&str, &str)> = stems.iter().map(|(s, l)| (s.as_str(), *l)).collect();
        assert_figures(&dir, &stems);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn modes_writes_every_figure() {
        let case = Case::default();
        let (fe, constrained, modes, _) = analyse(&case);
        let dir = temp_dir("mode-figures");
        write_data(&case, &fe, &constrained, &modes, &dir).expect("data and figures");
        assert_figures(
            &dir,
            &[
                ("mode_shapes_torsional", "mode 2 (0.78 Hz)"),
                ("mode_shapes_axial", "mode 3 (0.78 Hz)"),
                ("prestress_strain", "neutral point"),
                ("mesh_convergence", "Number of elements"),
            ],
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
