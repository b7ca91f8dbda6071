//! `drillstring modes`: the modal analysis of Section 3.6.2 — Table 3.2, the neutral point, and
//! with `--out` the mode shapes, the prestress strain and the mesh convergence as data and plots.

use crate::args::{ModesArgs, case_table};
use crate::figures;
use crate::output::{ensure_dir, print_json};
use crate::table::Table;
use anyhow::Result;
use drillstring::config::Case;
use drillstring::fe::{FeModel, axial_dof, torsion_dof};
use drillstring::modal::{Constrained, ModalAnalysis, ModeKind};
use std::path::Path;

/// One row of Table 3.2.
#[derive(Debug, serde::Serialize)]
pub struct ModeRow {
    /// Table 3.2 number (flexible modes only, ascending frequency).
    pub index: usize,
    /// "torsional" or "axial".
    #[serde(rename = "type")]
    pub kind: ModeKind,
    /// Natural frequency, Hz.
    pub frequency_hz: f64,
    /// Damping ratio, Eq (3.41).
    pub damping_ratio: f64,
    /// Whether the reduced model of the case keeps this mode.
    pub in_reduced_model: bool,
}

/// What `modes --json` prints.
#[derive(Debug, serde::Serialize)]
pub struct ModesReport {
    /// Flexible modes, Table 3.2 numbering.
    pub modes: Vec<ModeRow>,
    /// Distance above the bit where the prestressed string goes from tension to compression, m.
    pub neutral_point_m: f64,
    /// W̄ob used for the prestress, N.
    pub weight_on_bit_n: f64,
    /// Flexible torsional and axial modes kept by the reduced model.
    pub reduced_model_modes: (usize, usize),
}

/// The modal analysis of a case.
pub fn analyse(case: &Case) -> Result<(FeModel, Constrained, ModalAnalysis, ModesReport)> {
    drillstring::resources::check_model(case)?;
    let fe = FeModel::new(case)?;
    let constrained = Constrained::new(&fe, false);
    let modes = ModalAnalysis::new(&constrained)?;
    let (nt, na) = (case.model.torsional_modes, case.model.axial_modes);
    let mut seen = (0, 0);
    let rows = modes
        .flexible
        .iter()
        .enumerate()
        .map(|(i, m)| {
            let kept = match m.kind {
                ModeKind::Torsional => {
                    seen.0 += 1;
                    seen.0 <= nt
                }
                ModeKind::Axial => {
                    seen.1 += 1;
                    seen.1 <= na
                }
            };
            ModeRow {
                index: i + 1,
                kind: m.kind,
                frequency_hz: m.frequency_hz(),
                damping_ratio: m.damping_ratio,
                in_reduced_model: kept,
            }
        })
        .collect();
    let prestress = fe.prestress(case.operation.weight_on_bit)?;
    let report = ModesReport {
        modes: rows,
        neutral_point_m: prestress.neutral_point_above_bit,
        weight_on_bit_n: case.operation.weight_on_bit,
        reduced_model_modes: (nt, na),
    };
    Ok((fe, constrained, modes, report))
}

/// Prints the modes kept by the reduced model (and the next few) like Table 3.2.
pub fn print_table(report: &ModesReport) {
    println!("Flexible modes (Table 3.2 numbering; * = kept in the reduced model)");
    println!(
        "{:>5}  {:<10} {:>15} {:>14}",
        "mode", "type", "frequency (Hz)", "damping ratio"
    );
    let last_kept = report
        .modes
        .iter()
        .rposition(|m| m.in_reduced_model)
        .unwrap_or(0);
    for m in report.modes.iter().take(last_kept + 4) {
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
        "Neutral point: {:.1} m above the bit at W̄ob = {:.1} kN",
        report.neutral_point_m,
        report.weight_on_bit_n / 1e3
    );
}

/// Runs the command.
pub fn run(args: &ModesArgs) -> Result<()> {
    let case = Case::from_table(case_table(args.case.config.as_deref())?)?;
    let (fe, constrained, modes, report) = analyse(&case)?;
    if let Some(dir) = &args.out {
        ensure_dir(dir)?;
        write_data(&case, &fe, &constrained, &modes, dir)?;
    }
    if args.json {
        print_json(&report)
    } else {
        print_table(&report);
        if let Some(dir) = &args.out {
            println!("Mode data written to {}", dir.display());
        }
        Ok(())
    }
}

/// Mesh refinement levels of the convergence study of Fig 3.5: level k gives every section
/// round(n·k/16) elements (n its element count in the case), so level 16 is the case's own mesh
/// (32 + 16 elements by default) and consecutive levels differ by one BHA element.
pub const CONVERGENCE_LEVELS: std::ops::RangeInclusive<usize> = 10..=32;

/// The 20th flexible natural frequency for each level of [`CONVERGENCE_LEVELS`] (Fig 3.5), with
/// the relative change from the previous level, as the dissertation measures it.
pub fn mesh_convergence(case: &Case) -> Result<Vec<(usize, f64, f64)>> {
    let mut rows: Vec<(usize, f64, f64)> = Vec::new();
    for k in CONVERGENCE_LEVELS {
        let mut c = case.clone();
        for s in &mut c.sections {
            s.elements = ((s.elements * k) as f64 / 16.0).round().max(1.0) as usize;
        }
        let fe = FeModel::new(&c)?;
        let modes = ModalAnalysis::new(&Constrained::new(&fe, false))?;
        let Some(f20) = modes.flexible.get(19).map(|m| m.frequency_hz()) else {
            continue;
        };
        let change = rows.last().map_or(f64::NAN, |p| (f20 - p.1).abs() / f20);
        rows.push((c.sections.iter().map(|s| s.elements).sum(), f20, change));
    }
    Ok(rows)
}

/// Writes the mode shapes, the prestress strain and the mesh convergence into `dir` as Parquet
/// tables and as figures.
pub fn write_data(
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

    let conv = mesh_convergence(case)?;
    Table::new()
        .i64(
            "elements",
            conv.iter().map(|r| r.0 as i64).collect::<Vec<i64>>(),
        )?
        .f64(
            "frequency_20_hz",
            conv.iter().map(|r| r.1).collect::<Vec<f64>>(),
        )?
        .f64(
            "relative_change",
            conv.iter().map(|r| r.2).collect::<Vec<f64>>(),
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

    #[test]
    fn the_20th_frequency_converges_like_fig_3_5() {
        let rows = mesh_convergence(&Case::default()).unwrap();
        let at_48 = rows
            .iter()
            .find(|r| r.0 == 48)
            .expect("the case mesh is a level");
        // The dissertation reports a relative change of about 0.5 % at 48 elements.
        assert!(at_48.2 < 0.01, "{at_48:?}");
        // Refinement keeps lowering the (over-estimated) frequency, ever more slowly.
        for pair in rows.windows(2).skip(1) {
            assert!(pair[1].1 < pair[0].1, "{pair:?}");
            assert!(pair[1].2 < pair[0].2 * 1.01, "{pair:?}");
        }
    }
}
