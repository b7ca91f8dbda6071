//! Figures of `drillstring modes --out`: mode shapes (Figs 3.11–3.16), the prestress strain
//! (Fig 3.18) and the mesh convergence of the 20th natural frequency (Fig 3.5).

use super::style::depth_axis;
use crate::plot::{Figure, Panel, Series, Style, render};
use anyhow::Result;
use drillstring::config::Case;
use drillstring::fe::FeModel;
use drillstring::mesh::MeshLevel;
use drillstring::modal::{ModalAnalysis, ModeKind};
use std::path::Path;

/// Flexible modes of each type drawn in a mode-shape figure: enough to see the pattern of
/// nodes, few enough that the curves stay distinguishable.
const SHAPES_PER_FIGURE: usize = 4;

/// What the modal figures are drawn from: the results `drillstring modes` has computed.
#[derive(Debug, Clone, Copy)]
pub struct ModalResults<'a> {
    /// The case (section names and lengths, WOB).
    pub case: &'a Case,
    /// The FE model (node depths, element sections).
    pub fe: &'a FeModel,
    /// The modal analysis; `shapes[i]` belongs to `modes.flexible[i]`.
    pub modes: &'a ModalAnalysis,
    /// Shapes of the first flexible modes at every node, normalized to a peak of 1.
    pub shapes: &'a [Vec<f64>],
    /// Element mid-point depths of the prestress strain, m.
    pub strain_depth_m: &'a [f64],
    /// Prestress axial strain du/dx per element (tension positive).
    pub strain: &'a [f64],
    /// Height of the neutral point above the bit, m.
    pub neutral_point_m: f64,
    /// The mesh convergence of the 20th natural frequency (Fig 3.5).
    pub convergence: &'a [MeshLevel],
}

/// Renders `mode_shapes_torsional`, `mode_shapes_axial`, `prestress_strain` and
/// `mesh_convergence` (PNG and SVG) into `dir`.
pub fn render_modal_figures(r: &ModalResults<'_>, dir: &Path) -> Result<()> {
    for (kind, stem) in [
        (ModeKind::Torsional, "mode_shapes_torsional"),
        (ModeKind::Axial, "mode_shapes_axial"),
    ] {
        render(&mode_shapes(r, kind), dir, stem)?;
    }
    render(&prestress_strain(r), dir, "prestress_strain")?;
    let case_mesh = r.case.sections.iter().map(|s| s.elements).sum();
    render(
        &mesh_convergence(r.convergence, case_mesh),
        dir,
        "mesh_convergence",
    )?;
    Ok(())
}

/// Section boundaries as vertical reference lines, each labelled with the section below it.
fn section_boundaries(case: &Case) -> Vec<(f64, String)> {
    let mut depth = 0.0;
    let mut lines = Vec::new();
    for pair in case.sections.windows(2) {
        depth += pair[0].length;
        lines.push((depth, pair[1].name.clone()));
    }
    lines
}

fn string_length(case: &Case) -> f64 {
    case.sections.iter().map(|s| s.length).sum()
}

fn mode_shapes(r: &ModalResults<'_>, kind: ModeKind) -> Figure {
    let series = r
        .modes
        .flexible
        .iter()
        .zip(r.shapes)
        .enumerate()
        .filter(|(_, (m, _))| m.kind == kind)
        .take(SHAPES_PER_FIGURE)
        .enumerate()
        .map(|(k, (i, (m, shape)))| Series {
            // Table 3.2 numbers the flexible modes of both types together.
            name: format!("mode {} ({:.2} Hz)", i + 1, m.frequency_hz()),
            x: r.fe.node_depth.clone(),
            y: shape.clone(),
            style: if k % 2 == 0 {
                Style::Line
            } else {
                Style::Dashed
            },
            color: Some(k),
        })
        .collect();
    let title = match kind {
        ModeKind::Torsional => "Torsional mode shapes",
        ModeKind::Axial => "Axial mode shapes",
    };
    Figure {
        title: title.into(),
        panels: vec![Panel {
            x_label: depth_axis(),
            y_label: match kind {
                ModeKind::Torsional => "Normalized rotation".into(),
                ModeKind::Axial => "Normalized axial displacement".into(),
            },
            series,
            x_range: Some((0.0, string_length(r.case))),
            // Headroom above the peak leaves the legend a corner free of curves.
            y_range: Some((-1.1, 1.6)),
            hlines: vec![(0.0, String::new())],
            vlines: section_boundaries(r.case),
            ..Panel::default()
        }],
        ..Figure::default()
    }
}

fn prestress_strain(r: &ModalResults<'_>) -> Figure {
    let length = string_length(r.case);
    let neutral_depth = length - r.neutral_point_m;
    // Microstrain keeps the tick labels free of powers of ten. A NaN at each section boundary
    // leaves the jump in stiffness as a gap between two lines, as in Fig 3.18.
    let (mut x, mut y) = (Vec::new(), Vec::new());
    let mut section = None;
    for ((&depth, &strain), element) in r.strain_depth_m.iter().zip(r.strain).zip(&r.fe.elements) {
        if section.is_some_and(|s| s != element.section) {
            x.push(depth);
            y.push(f64::NAN);
        }
        section = Some(element.section);
        x.push(depth);
        y.push(strain * 1e6);
    }
    Figure {
        title: format!(
            "Axial strain at prestress, WOB = {:.0} kN",
            r.case.operation.weight_on_bit / 1e3
        ),
        panels: vec![Panel {
            x_label: depth_axis(),
            y_label: "Axial strain du/dx (10⁻⁶)".into(),
            series: vec![
                Series {
                    name: "strain (tension positive)".into(),
                    x,
                    y,
                    color: Some(0),
                    ..Series::default()
                },
                Series {
                    name: format!("neutral point {:.1} m above bit", r.neutral_point_m),
                    x: vec![neutral_depth],
                    y: vec![0.0],
                    style: Style::Markers,
                    color: Some(1),
                },
            ],
            x_range: Some((0.0, length)),
            hlines: vec![(0.0, String::new())],
            vlines: section_boundaries(r.case),
            ..Panel::default()
        }],
        ..Figure::default()
    }
}

fn mesh_convergence(levels: &[MeshLevel], case_mesh: usize) -> Figure {
    let x: Vec<f64> = levels.iter().map(|l| l.elements as f64).collect();
    let y: Vec<f64> = levels.iter().map(|l| 100.0 * l.relative_change).collect();
    Figure {
        title: "Mesh convergence of the 20th natural frequency".into(),
        panels: vec![Panel {
            x_label: "Number of elements".into(),
            y_label: "Relative change of f₂₀ (%)".into(),
            series: vec![
                Series {
                    x: x.clone(),
                    y: y.clone(),
                    color: Some(0),
                    ..Series::default()
                },
                Series {
                    x,
                    y,
                    style: Style::Markers,
                    color: Some(0),
                    ..Series::default()
                },
            ],
            log_y: true,
            vlines: vec![(case_mesh as f64, format!("case: {case_mesh} elements"))],
            ..Panel::default()
        }],
        ..Figure::default()
    }
}
