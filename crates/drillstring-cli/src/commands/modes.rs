//! `drillstring modes`: the modal analysis of Section 3.6.2 — Table 3.2, the neutral point, and
//! with `--out` the mode shapes, the prestress strain and the mesh convergence as data and plots.

use crate::figures;
use crate::input::CaseArgs;
use crate::output::{OutputDir, SUMMARY, print_json, write_json};
use crate::table::Table;
use anyhow::Result;
use clap::Args;
use drillstring::config::Case;
use drillstring::fe::{FeModel, axial_dof, torsion_dof};
use drillstring::mesh::{FIG_3_5_MODE, frequency_convergence};
use drillstring::modal::{Constrained, ModalAnalysis, ModeKind, ModeTable};
use drillstring::simulate::ModalStudy;
use std::path::{Path, PathBuf};

/// `drillstring modes`.
#[derive(Debug, Args)]
pub struct ModesArgs {
    #[command(flatten)]
    pub case: CaseArgs,
    /// Print the modes as JSON on stdout.
    #[arg(long)]
    pub json: bool,
    /// Write summary.json, mode-shape, strain and convergence plots and their data here.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Write into DIR even if another command wrote it (its files are removed first).
    #[arg(long)]
    pub force: bool,
}

/// Examples shown by `--help`.
pub const EXAMPLES: &str = "Examples:
  drillstring modes
  drillstring modes --json
  drillstring modes my_case.toml --out modes/";

/// What `modes --json` prints and `summary.json` holds: the library's Table 3.2, marked
/// complete.
#[derive(Debug, serde::Serialize)]
pub struct ModesReport {
    /// "complete" when every output was written.
    pub status: &'static str,
    /// Table 3.2 and the neutral point.
    #[serde(flatten)]
    pub table: ModeTable,
}

/// The modal analysis of a case with the FE model it came from.
pub struct Analysis {
    /// The FE model, its constrained form, the modes and Table 3.2.
    study: ModalStudy,
    /// Table 3.2 and the neutral point.
    pub report: ModesReport,
}

/// The modal analysis of a case; a mesh the case's memory limit does not allow, or numbers
/// double precision cannot hold, are bad input.
pub fn analyse(case: &Case) -> Result<Analysis> {
    let study = ModalStudy::new(case)?;
    let report = ModesReport {
        status: "complete",
        table: study.table.clone(),
    };
    Ok(Analysis { study, report })
}

/// Prints the modes kept by the reduced model (and the next few) like Table 3.2.
pub fn print_table(report: &ModesReport) {
    println!("Flexible modes (Table 3.2 numbering; * = kept in the reduced model)");
    println!(
        "{:>5}  {:<10} {:>15} {:>14}",
        "mode", "type", "frequency (Hz)", "damping ratio"
    );
    let table = &report.table;
    let last_kept = table
        .modes
        .iter()
        .rposition(|m| m.in_reduced_model)
        .unwrap_or(0);
    for m in table.modes.iter().take(last_kept + 4) {
        println!(
            "{:>4}{} {:<10} {:>15.4} {:>14.5}",
            m.index,
            if m.in_reduced_model { "*" } else { " " },
            m.kind.to_string(),
            m.frequency_hz,
            m.damping_ratio
        );
    }
    println!(
        "Neutral point: {:.1} m above the bit at WOB = {:.1} kN",
        table.neutral_point_m,
        table.weight_on_bit_n / 1e3
    );
}

/// Runs the command.
pub fn run(args: &ModesArgs) -> Result<()> {
    let out = args
        .out
        .as_deref()
        .map(|dir| OutputDir::prepare(dir, "modes", args.force))
        .transpose()?;
    let case = Case::from_table(args.case.table()?)?;
    let analysis = analyse(&case)?;
    if let Some(dir) = &out {
        write_outputs(dir, &case, &analysis)?;
    }
    let report = &analysis.report;
    if args.json {
        print_json(report)
    } else {
        print_table(report);
        if let Some(dir) = &out {
            println!("Mode data written to {}", dir.path().display());
        }
        Ok(())
    }
}

/// Writes the mode data, figures and `summary.json` (last) into `dir`.
pub fn write_outputs(dir: &OutputDir, case: &Case, a: &Analysis) -> Result<()> {
    let staging = dir.stage()?;
    let s = &a.study;
    write_data(case, &s.fe, &s.constrained, &s.modes, staging.path())?;
    write_json(&staging.join(SUMMARY), &a.report)?;
    staging.commit()
}

/// Writes the mode shapes, the prestress strain and the mesh convergence into `dir` as Parquet
/// tables and as figures.
fn write_data(
    case: &Case,
    fe: &FeModel,
    c: &Constrained,
    modes: &ModalAnalysis,
    dir: &Path,
) -> Result<()> {
    // Mode shapes along the string: every node, normalized to a peak of 1.
    let depth = fe.node_depth.clone();
    let mut table = Table::new().f64("depth_m", depth.clone())?;
    let mut shapes = Vec::new();
    for (i, m) in modes.flexible.iter().take(12).enumerate() {
        let dof = |node: usize| match m.kind {
            ModeKind::Torsional => torsion_dof(node),
            ModeKind::Axial => axial_dof(node),
        };
        let values: Vec<f64> = (0..fe.nodes())
            .map(|node| {
                c.free
                    .iter()
                    .position(|&d| d == dof(node))
                    .map_or(0.0, |r| m.shape[r])
            })
            .collect();
        let peak = values
            .iter()
            .fold(0.0_f64, |a, &b| if b.abs() > a.abs() { b } else { a });
        let scale = if peak == 0.0 { 1.0 } else { 1.0 / peak };
        let shape: Vec<f64> = values.iter().map(|v| v * scale).collect();
        table = table.f64(format!("mode_{}_{}", i + 1, m.kind), shape.clone())?;
        shapes.push(shape);
    }
    table.write_parquet(&dir.join("mode_shapes.parquet"))?;

    let prestress = fe.prestress(case.operation.weight_on_bit)?;
    let mid: Vec<f64> = (0..fe.elements.len())
        .map(|e| 0.5 * (depth[e] + depth[e + 1]))
        .collect();
    let strain: Vec<f64> = fe
        .elements
        .iter()
        .zip(&prestress.axial_force)
        .map(|(el, f)| f / (el.youngs_modulus * el.area))
        .collect();
    Table::new()
        .f64("depth_m", mid.clone())?
        .f64("axial_strain", strain.clone())?
        .f64("axial_force_n", prestress.axial_force.clone())?
        .write_parquet(&dir.join("prestress_strain.parquet"))?;

    let conv = frequency_convergence(case, FIG_3_5_MODE)?;
    Table::new()
        .i64(
            "elements",
            conv.iter().map(|l| l.elements as i64).collect::<Vec<i64>>(),
        )?
        .f64(
            "frequency_20_hz",
            conv.iter().map(|l| l.frequency_hz).collect::<Vec<f64>>(),
        )?
        .f64(
            "relative_change",
            conv.iter().map(|l| l.relative_change).collect::<Vec<f64>>(),
        )?
        .write_parquet(&dir.join("mesh_convergence.parquet"))?;

    figures::render_modal_figures(
        &figures::ModalResults {
            case,
            fe,
            modes,
            shapes: &shapes,
            strain_depth_m: &mid,
            strain: &strain,
            neutral_point_m: prestress.neutral_point_above_bit,
            convergence: &conv,
        },
        dir,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::{assert_figures, temp_dir};

    #[test]
    fn modes_writes_every_figure_and_a_complete_summary() {
        let case = Case::default();
        let root = temp_dir("mode-figures");
        let dir = OutputDir::prepare(&root, "modes", false).expect("folder");
        write_outputs(&dir, &case, &analyse(&case).expect("modes")).expect("data and figures");
        assert_figures(
            &root,
            &[
                ("mode_shapes_torsional", "mode 2 (0.78 Hz)"),
                ("mode_shapes_axial", "mode 3 (0.78 Hz)"),
                ("prestress_strain", "neutral point"),
                ("mesh_convergence", "Number of elements"),
            ],
        );
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(root.join(SUMMARY)).expect("summary"))
                .expect("JSON");
        assert_eq!(summary["status"], "complete");
        assert_eq!(summary["modes"][0]["type"], "torsional");
        let _ = std::fs::remove_dir_all(&root);
    }
}
