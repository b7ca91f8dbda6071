//! Figures of `drillstring simulate --out`: time histories at the bit and the top (Figs 3.22,
//! 3.23, 3.28, 3.29), the phase portrait (Fig 3.26), the bit–rock interaction graph (Fig 3.30)
//! and the spectra of the bit speeds (Figs 3.21, 3.31).

use super::style::{
    HEADROOM, PSD_DECADES, PSD_MAX_HZ, bit_speed_axis, from_zero, kilo, line, time_axis,
    torque_axis,
};
use crate::plot::{Figure, Panel, Series, Style, render};
use anyhow::Result;
use drillstring::bit_rock::{BitRockLaw, law_from_settings};
use drillstring::config::Case;
use drillstring::simulate::{MIN_DOMINANT_FREQUENCY_HZ, ResponseSummary, bit_spectra};
use drillstring::stats::{Psd, dominant_frequency};
use drillstring::system::Observation;
use std::f64::consts::PI;
use std::path::Path;

/// Length of the time histories, s: the end of the run, where the response is steady, and short
/// enough that each stick-slip cycle (about 6 s at 100 kN) stays readable.
pub const HISTORY_S: f64 = 40.0;
/// Points of the law's static TOB curve.
const STATIC_CURVE_POINTS: usize = 200;
/// Smallest upper end of the static TOB curve, in multiples of the top speed Ω.
const STATIC_CURVE_SPAN: f64 = 2.5;

/// Renders `bit_speed`, `phase_portrait`, `torques`, `bit_panel`, `tob_vs_speed` and `psd`
/// (PNG and SVG) into `dir` from the observations of a run of `case`; `summary` gives the
/// steady-state window of the spectra.
pub fn render_simulation_figures(
    case: &Case,
    observations: &[Observation],
    summary: &ResponseSummary,
    dir: &Path,
) -> Result<()> {
    let end = observations.last().map_or(0.0, |o| o.time);
    let history = History::new(case, observations, end - HISTORY_S);
    render(&bit_speed(&history), dir, "bit_speed")?;
    render(&phase_portrait(&history), dir, "phase_portrait")?;
    render(&torques(&history), dir, "torques")?;
    render(&bit_panel(&history), dir, "bit_panel")?;
    let law = law_from_settings(&case.bit_rock, case.operation.weight_on_bit);
    render(&tob_vs_speed(&history, law.as_ref()), dir, "tob_vs_speed")?;
    let steady = History::new(case, observations, summary.window_start_s);
    render(&psd(&steady), dir, "psd")?;
    Ok(())
}

/// The observations from a start time on, with the operating point for titles.
struct History<'a> {
    obs: &'a [Observation],
    top_speed: f64,
    weight_on_bit: f64,
}

impl<'a> History<'a> {
    fn new(case: &Case, observations: &'a [Observation], start: f64) -> History<'a> {
        let first = observations.partition_point(|o| o.time < start - 1e-9);
        History {
            obs: &observations[first..],
            top_speed: case.operation.top_speed,
            weight_on_bit: case.operation.weight_on_bit,
        }
    }

    fn column(&self, f: impl Fn(&Observation) -> f64) -> Vec<f64> {
        self.obs.iter().map(f).collect()
    }

    fn time(&self) -> Vec<f64> {
        self.column(|o| o.time)
    }

    /// "WOB = 100 kN, Ω = 95.5 RPM, t = 210–250 s": WOB is the mean weight on bit (the
    /// dissertation's W with a bar, which fonts set over the wrong letter).
    fn title(&self, what: &str) -> String {
        let (t0, t1) = self.span();
        format!(
            "{what}: WOB = {:.0} kN, Ω = {:.1} RPM, t = {t0:.0}–{t1:.0} s",
            self.weight_on_bit / 1e3,
            self.top_speed * 30.0 / PI
        )
    }

    fn span(&self) -> (f64, f64) {
        match (self.obs.first(), self.obs.last()) {
            (Some(a), Some(b)) => (a.time, b.time),
            _ => (0.0, 0.0),
        }
    }
}

/// Headroom above the data of a panel without a legend.
const MARGIN: f64 = 1.05;
/// Smallest half-range, relative to the mean, of an axis that does not start at 0: a signal
/// that is steady to many digits shows as a flat line rather than magnified round-off.
const MIN_RELATIVE_HALF_RANGE: f64 = 0.02;

/// The data range with 5 % padding, widened to ±[`MIN_RELATIVE_HALF_RANGE`] of the mean when
/// narrower; `None` (fit by the plot) for a signal that is 0 throughout, such as the depth of
/// cut of model 2, whose bit is axially locked.
fn at_least_relative(values: &[f64]) -> Option<(f64, f64)> {
    let finite = || values.iter().copied().filter(|v| v.is_finite());
    let count = finite().count();
    if count == 0 {
        return None;
    }
    let (lo, hi) = finite().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    let mean = finite().sum::<f64>() / count as f64;
    let pad = 0.05 * (hi - lo);
    let floor = MIN_RELATIVE_HALF_RANGE * mean.abs();
    if hi > lo && hi - lo + 2.0 * pad >= 2.0 * floor {
        Some((lo - pad, hi + pad))
    } else if floor > 0.0 {
        Some((mean - floor, mean + floor))
    } else {
        None
    }
}

fn bit_speed(h: &History<'_>) -> Figure {
    let t = h.time();
    Figure {
        title: h.title("Rotational speed"),
        panels: vec![Panel {
            x_label: time_axis(),
            x_range: Some(h.span()),
            y_label: "Rotational speed (rad/s)".into(),
            // The top dashed over the bit: where the bit turns at the top's speed (no
            // stick-slip) both stay visible.
            series: vec![
                line("bit", t.clone(), h.column(|o| o.bit_speed), 0),
                Series {
                    style: Style::Dashed,
                    ..line("top", t, h.column(|o| o.top_speed), 1)
                },
            ],
            y_range: Some(from_zero(
                h.obs.iter().map(|o| o.bit_speed.max(o.top_speed)),
                HEADROOM,
            )),
            ..Panel::default()
        }],
        ..Figure::default()
    }
}

fn phase_portrait(h: &History<'_>) -> Figure {
    let twist = h.column(|o| o.top_angle - o.bit_angle);
    let speed = h.column(|o| o.bit_speed);
    Figure {
        title: h.title("Phase portrait at the bit"),
        panels: vec![Panel {
            x_label: "Twist Δθ = top angle − bit angle (rad)".into(),
            y_label: bit_speed_axis(),
            x_range: at_least_relative(&twist),
            y_range: Some(from_zero(speed.iter().copied(), HEADROOM)),
            series: vec![Series {
                x: twist,
                y: speed,
                style: Style::LineWithArrows,
                color: Some(0),
                ..Series::default()
            }],
            hlines: vec![(h.top_speed, "top speed Ω".into())],
            ..Panel::default()
        }],
        ..Figure::default()
    }
}

fn torques(h: &History<'_>) -> Figure {
    let t = h.time();
    Figure {
        title: h.title("Torques"),
        panels: vec![Panel {
            x_label: time_axis(),
            x_range: Some(h.span()),
            y_label: torque_axis(),
            series: vec![
                line(
                    "on bit (TOB)",
                    t.clone(),
                    h.column(|o| kilo(o.torque_on_bit)),
                    0,
                ),
                Series {
                    style: Style::Dashed,
                    ..line("top drive", t, h.column(|o| kilo(o.top_torque)), 1)
                },
            ],
            y_range: Some(from_zero(
                h.obs
                    .iter()
                    .map(|o| kilo(o.top_torque.max(o.torque_on_bit))),
                HEADROOM,
            )),
            ..Panel::default()
        }],
        ..Figure::default()
    }
}

fn bit_panel(h: &History<'_>) -> Figure {
    let t = h.time();
    let panel = |y_label: &str, y: Vec<f64>, color: usize| Panel {
        x_label: time_axis(),
        x_range: Some(h.span()),
        y_label: y_label.into(),
        y_range: at_least_relative(&y),
        series: vec![line("", t.clone(), y, color)],
        ..Panel::default()
    };
    let mut speed = panel(bit_speed_axis().as_str(), h.column(|o| o.bit_speed), 0);
    speed.y_range = Some(from_zero(h.obs.iter().map(|o| o.bit_speed), MARGIN));
    speed.hlines = vec![(h.top_speed, "Ω".into())];
    // m/rad × 2π rad/rev × 1000 mm/m: drillers quote the depth of cut per revolution.
    let doc = panel(
        "Depth of cut (mm/rev)",
        h.column(|o| o.depth_of_cut * 2.0 * PI * 1e3),
        1,
    );
    let tob = panel("TOB (kN m)", h.column(|o| kilo(o.torque_on_bit)), 2);
    let mut wob = panel("WOB (kN)", h.column(|o| kilo(o.weight_on_bit)), 4);
    // Unlabelled (the caption names it): the WOB oscillates about it across the whole panel.
    wob.hlines = vec![(kilo(h.weight_on_bit), String::new())];
    Figure {
        title: h.title("Bit dynamics"),
        panels: vec![speed, doc, tob, wob],
        height: 1000,
        ..Figure::default()
    }
}

fn tob_vs_speed(h: &History<'_>, law: &dyn BitRockLaw) -> Figure {
    let speed = h.column(|o| o.bit_speed);
    // At least 2.5 Ω, so runs with and without stick-slip show the law over the same speeds.
    let top = speed
        .iter()
        .map(|w| MARGIN * w)
        .fold(STATIC_CURVE_SPAN * h.top_speed, f64::max);
    let (w, tob): (Vec<f64>, Vec<f64>) = (0..STATIC_CURVE_POINTS)
        .map(|i| top * i as f64 / (STATIC_CURVE_POINTS - 1) as f64)
        .map(|w| (w, kilo(law.torque_at_nominal_weight(w))))
        .filter(|(_, t)| t.is_finite())
        .unzip();
    let mut series = vec![line(
        "simulated",
        speed,
        h.column(|o| kilo(o.torque_on_bit)),
        0,
    )];
    if !tob.is_empty() {
        series.push(Series {
            name: format!(
                "static law, WOB = {:.0} kN (f_bit = 0)",
                kilo(h.weight_on_bit)
            ),
            x: w,
            y: tob,
            style: Style::Dashed,
            color: Some(1),
        });
    }
    Figure {
        title: h.title("Bit–rock interaction"),
        panels: vec![Panel {
            x_label: bit_speed_axis(),
            y_label: "Torque on bit (kN m)".into(),
            series,
            ..Panel::default()
        }],
        ..Figure::default()
    }
}

/// A PSD panel of one signal with its dominant frequency marked.
fn psd_panel(psd: &Psd, y_label: &str, color: usize) -> Panel {
    let dominant = dominant_frequency(psd, MIN_DOMINANT_FREQUENCY_HZ);
    let peak = psd
        .frequency_hz
        .iter()
        .zip(&psd.power)
        .filter(|(f, p)| **f <= PSD_MAX_HZ && p.is_finite())
        .map(|(_, p)| *p)
        .fold(0.0, f64::max);
    let (x, y) = psd
        .frequency_hz
        .iter()
        .zip(&psd.power)
        .filter(|(f, _)| **f <= PSD_MAX_HZ)
        .map(|(f, p)| (*f, *p))
        .unzip();
    Panel {
        x_label: "Frequency (Hz)".into(),
        y_label: y_label.into(),
        series: vec![line("", x, y, color)],
        x_range: Some((0.0, PSD_MAX_HZ)),
        y_range: (peak > 0.0).then(|| (peak * 10f64.powf(-PSD_DECADES), peak * 5.0)),
        log_y: true,
        vlines: if dominant.is_finite() {
            vec![(dominant, format!("dominant {dominant:.3} Hz"))]
        } else {
            Vec::new()
        },
        ..Panel::default()
    }
}

fn psd(h: &History<'_>) -> Figure {
    let (rotation, axial) = bit_spectra(h.obs, f64::NEG_INFINITY);
    Figure {
        title: h.title("Power spectral density"),
        panels: vec![
            psd_panel(&rotation, "Bit speed PSD ((rad/s)²/Hz)", 0),
            psd_panel(&axial, "Bit axial speed PSD ((m/s)²/Hz)", 2),
        ],
        height: 800,
        ..Figure::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::{assert_figures, temp_dir};
    use drillstring::simulate::{Model, simulate, summarize};

    #[test]
    fn simulate_writes_every_figure() {
        let case = Case::from_toml("[simulation]\nduration = 20\nwindow = 10\n").expect("case");
        let sim = simulate(&Model::new(&case).expect("model"), &mut |_| {}).expect("simulation");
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
}
