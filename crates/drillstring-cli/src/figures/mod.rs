//! Publication figures of the subcommands, built as declarative [`crate::plot::Figure`]s from
//! results the library has already computed. The figures only arrange and convert units
//! (kN, kN m, mm/rev) for display; they compute nothing the data files do not hold, except the
//! spectra and the law's static curve, which come from library functions.

mod modes;
mod simulation;
mod study;

pub use modes::{ModalResults, render_modal_figures};
pub use simulation::render_simulation_figures;
pub use study::{MapData, SweepData, render_map_figures, render_sweep_figures};

/// x label of every plot along the string.
fn depth_axis() -> String {
    "Depth (m)".into()
}

/// x label of every time history.
fn time_axis() -> String {
    "Time (s)".into()
}

/// SI to kilo-units (N → kN, N m → kN m), the scale drillers read.
fn kilo(v: f64) -> f64 {
    v * 1e-3
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::commands::modes::{analyse, write_data};
    use drillstring::config::Case;
    use drillstring::simulate::{Model, simulate, summarize};
    use std::path::{Path, PathBuf};
    use std::time::{SystemTime, UNIX_EPOCH};

    fn temp_dir(tag: &str) -> PathBuf {
        let nanos = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos());
        let dir =
            std::env::temp_dir().join(format!("drillstring-{tag}-{}-{nanos}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("create test directory");
        dir
    }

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
