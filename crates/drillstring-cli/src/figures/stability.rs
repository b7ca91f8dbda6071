//! Figures of linear stability: the Hopf curve WOB_crit(Ω) with every crossing, the growth
//! rates of the leading modes against WOB, and the S_ss of quasi-static up- and down-sweeps
//! beside the linear threshold.

use super::style::{line, rpm_axis, wob_axis};
use crate::plot::{Figure, Panel, Series, Style, render};
use anyhow::Result;
use std::path::Path;

/// The Hopf curve: per top speed, every crossing (WOB kN, mode number, frequency Hz) and
/// the onset.
pub struct HopfCurve {
    /// Top speeds, RPM.
    pub rpm: Vec<f64>,
    /// Crossings per speed.
    pub crossings: Vec<Vec<(f64, usize, f64)>>,
    /// The first destabilizing Hopf crossing per speed, kN (None: none in range).
    pub onset_kn: Vec<Option<f64>>,
    /// "reduced" or "full".
    pub model: &'static str,
}

/// Growth rates Re λ of the leading modes against WOB at one speed.
pub struct GrowthRates {
    /// Top speed, RPM.
    pub rpm: f64,
    /// WOB values, kN.
    pub wob_kn: Vec<f64>,
    /// (mode number, natural frequency Hz, Re λ per WOB — NaN where not among the leading).
    pub modes: Vec<(usize, f64, Vec<f64>)>,
    /// The onset, kN.
    pub onset_kn: Option<f64>,
}

/// S_ss of the up- and down-sweeps.
pub struct BranchFigure {
    /// Top speed, RPM.
    pub rpm: f64,
    /// WOB of each point, kN.
    pub wob_kn: Vec<f64>,
    /// S_ss of the up-sweep, %.
    pub up: Vec<f64>,
    /// S_ss of the down-sweep at the same WOB, %.
    pub down: Vec<f64>,
    /// The linear threshold, kN.
    pub threshold_kn: Option<f64>,
    /// Ranges with two motions, kN.
    pub coexistence_kn: Vec<(f64, f64)>,
}

/// hopf_curve: WOB_crit against Ω (the onset as a line) with the other crossings as markers,
/// one colour per mode.
pub fn render_hopf_curve(d: &HopfCurve, dir: &Path) -> Result<()> {
    let onset_y: Vec<f64> = d.onset_kn.iter().map(|o| o.unwrap_or(f64::NAN)).collect();
    let mut series = vec![line(
        "onset of stick-slip (first Hopf crossing)",
        onset_y,
        d.rpm.clone(),
        0,
    )];
    let mut modes: Vec<(usize, f64)> = d
        .crossings
        .iter()
        .flatten()
        .map(|&(_, m, f)| (m, f))
        .collect();
    modes.sort_by_key(|m| m.0);
    modes.dedup_by_key(|m| m.0);
    for (k, &(mode, freq)) in modes.iter().take(6).enumerate() {
        let (x, y): (Vec<f64>, Vec<f64>) = d
            .rpm
            .iter()
            .zip(&d.crossings)
            .flat_map(|(r, cs)| cs.iter().filter(|c| c.1 == mode).map(move |c| (c.0, *r)))
            .unzip();
        series.push(Series {
            name: format!("mode {mode} crosses (≈ {freq:.2} Hz)"),
            x,
            y,
            style: Style::Markers,
            color: Some(k + 1),
        });
    }
    let fig = Figure {
        title: format!(
            "Linear stability ({} model): steady drilling is unstable right of the onset",
            d.model
        ),
        panels: vec![Panel {
            x_label: wob_axis(),
            y_label: rpm_axis(),
            series,
            ..Panel::default()
        }],
        ..Figure::default()
    };
    render(&fig, dir, "hopf_curve")?;
    Ok(())
}

/// growth_rates: Re λ of the leading modes against WOB, zero line and onset marked.
pub fn render_growth_rates(d: &GrowthRates, dir: &Path) -> Result<()> {
    let series = d
        .modes
        .iter()
        .take(8)
        .enumerate()
        .map(|(k, (mode, freq, y))| {
            line(
                &format!("mode {mode} ({freq:.2} Hz)"),
                d.wob_kn.clone(),
                y.clone(),
                k,
            )
        })
        .collect();
    // Up to 2.5 times the onset: where the crossings are, not the far growth of mode 1.
    let lo = d.wob_kn.first().copied().unwrap_or(0.0);
    let hi = d.wob_kn.last().copied().unwrap_or(1.0);
    let right = d.onset_kn.map_or(hi, |o| (2.5 * o).min(hi));
    let shown = d.modes.iter().flat_map(|m| {
        m.2.iter()
            .zip(&d.wob_kn)
            .filter(|(_, w)| **w <= right)
            .map(|(g, _)| *g)
            .filter(|g| g.is_finite())
    });
    let (g_lo, g_hi) = shown.fold((0.0_f64, 0.0_f64), |(a, b), g| (a.min(g), b.max(g)));
    let pad = 0.1 * (g_hi - g_lo).max(1e-3);
    let title = match d.onset_kn {
        Some(o) => format!(
            "Growth rates of the leading modes at Ω = {:.1} RPM (onset at {o:.2} kN, dashed)",
            d.rpm
        ),
        None => format!("Growth rates of the leading modes at Ω = {:.1} RPM", d.rpm),
    };
    let fig = Figure {
        title,
        panels: vec![Panel {
            x_label: wob_axis(),
            y_label: "Growth rate Re λ (1/s)".into(),
            series,
            hlines: vec![(0.0, String::new())],
            vlines: d
                .onset_kn
                .map(|o| vec![(o, String::new())])
                .unwrap_or_default(),
            x_range: Some((lo, right)),
            y_range: Some((g_lo - pad, g_hi + 3.0 * pad)),
            ..Panel::default()
        }],
        ..Figure::default()
    };
    render(&fig, dir, "growth_rates")?;
    Ok(())
}

/// branch: S_ss of the up- and down-sweeps against WOB with the linear threshold.
pub fn render_branch(d: &BranchFigure, dir: &Path) -> Result<()> {
    let vlines: Vec<(f64, String)> = d
        .threshold_kn
        .map(|t| vec![(t, format!("linear threshold {t:.2} kN"))])
        .unwrap_or_default();
    let ranges: Vec<String> = d
        .coexistence_kn
        .iter()
        .map(|(a, b)| format!("{a:.1}–{b:.1} kN"))
        .collect();
    let title = if ranges.is_empty() {
        format!("Quasi-static sweeps at Ω = {:.1} RPM", d.rpm)
    } else {
        format!(
            "Quasi-static sweeps at Ω = {:.1} RPM: two motions at {}",
            d.rpm,
            ranges.join(", ")
        )
    };
    let fig = Figure {
        title,
        panels: vec![Panel {
            x_label: wob_axis(),
            y_label: "Stick-slip severity S_ss (%)".into(),
            series: vec![
                Series {
                    style: Style::LineWithArrows,
                    ..line("increasing WOB", d.wob_kn.clone(), d.up.clone(), 0)
                },
                Series {
                    style: Style::Dashed,
                    ..line("decreasing WOB", d.wob_kn.clone(), d.down.clone(), 1)
                },
            ],
            vlines,
            ..Panel::default()
        }],
        ..Figure::default()
    };
    render(&fig, dir, "branch")?;
    Ok(())
}
