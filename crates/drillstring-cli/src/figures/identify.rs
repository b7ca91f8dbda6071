//! Figures of `drillstring identify --out`: the observed random factor Y(t) with the fitted
//! processes' smoothed (μ + H)², the observed and fitted spectra of √Y, QQ plots of the
//! standardized innovations, and the likelihood profile of each process's rate.

use crate::plot::{Band, Figure, Panel, Series, Style, render};
use anyhow::Result;
use std::path::Path;

/// One fitted process, as the figures need it.
pub struct FittedProcess<'a> {
    /// "OU (Eq 4.9)" or "CP (Eq 4.17)".
    pub label: &'a str,
    /// The rate parameter's name and unit, e.g. "b1 (1/s)".
    pub rate_label: &'a str,
    /// File-name suffix: "b1" or "nu1".
    pub rate_name: &'a str,
    /// μ̂.
    pub mean: f64,
    /// Smoothed H at every sample, and its standard deviation.
    pub smoothed: &'a [f64],
    /// Standard deviation of the smoothed H.
    pub smoothed_std: &'a [f64],
    /// Spectra: frequencies (Hz), observed and fitted PSD of √Y − μ̂.
    pub frequency_hz: &'a [f64],
    /// Observed PSD.
    pub observed_psd: &'a [f64],
    /// Fitted PSD: the mean over records of the fitted model.
    pub fitted_psd: &'a [f64],
    /// Its 95 % band.
    pub fitted_psd_band: (&'a [f64], &'a [f64]),
    /// QQ data (normal quantile, innovation quantile).
    pub qq: &'a [(f64, f64)],
    /// Profile: rates and ln L_p − ln L_max.
    pub profile_rates: &'a [f64],
    /// The profile values.
    pub profile: &'a [f64],
    /// The maximum-likelihood rate.
    pub rate_mle: f64,
    /// The bias-corrected rate.
    pub rate_estimate: f64,
    /// The reported 95 % interval of the rate.
    pub rate_ci95: (f64, f64),
}

/// What the figures show.
pub struct IdentifyFigures<'a> {
    /// Time, s.
    pub time: &'a [f64],
    /// Y at every sample (NaN where the law's cutting torque vanishes).
    pub factor: &'a [f64],
    /// Whether the likelihood saw the sample.
    pub observed: &'a [bool],
    /// Bit speed, rad/s.
    pub bit_speed: &'a [f64],
    /// The threshold below which samples are not observed, rad/s.
    pub min_bit_speed: f64,
    /// The fitted processes.
    pub fits: Vec<FittedProcess<'a>>,
}

/// Renders `factor`, `psd_h`, `qq` and `profile_<rate>` (PNG and SVG) into `dir`.
pub fn render_identify_figures(d: &IdentifyFigures<'_>, dir: &Path) -> Result<()> {
    render(&factor(d), dir, "factor")?;
    render(&spectra(d), dir, "psd_h")?;
    render(&qq(d), dir, "qq")?;
    for f in &d.fits {
        render(&profile(f), dir, &format!("profile_{}", f.rate_name))?;
    }
    Ok(())
}

const RPM: f64 = 30.0 / std::f64::consts::PI;

/// Y(t) at every turning sample (gaps where the bit is stuck), the samples the likelihood saw,
/// the smoothed fits (with the first one's 95 % band), and the bit speed.
fn factor(d: &IdentifyFigures<'_>) -> Figure {
    let turning: Vec<f64> = d
        .factor
        .iter()
        .zip(d.bit_speed)
        .map(|(&y, &w)| if w >= d.min_bit_speed { y } else { f64::NAN })
        .collect();
    let seen = d.observed.iter().filter(|&&o| o).count();
    let mut top = Panel {
        x_label: "Time t (s)".into(),
        y_label: "Random factor Y = (h + H)²".into(),
        ..Panel::default()
    };
    top.series.push(Series {
        name: "Y = (TOB − R)/C".into(),
        x: d.time.to_vec(),
        y: turning,
        style: Style::Thin,
        color: Some(6),
    });
    if seen < d.time.len() / 4 {
        // A decimated fit: mark the samples the likelihood saw.
        let (t, y): (Vec<f64>, Vec<f64>) = d
            .time
            .iter()
            .zip(d.factor)
            .zip(d.observed)
            .filter(|(_, o)| **o)
            .map(|((t, y), _)| (*t, *y))
            .unzip();
        top.series.push(Series {
            name: format!("the {seen} samples of the likelihood"),
            x: t,
            y,
            style: Style::Markers,
            color: Some(6),
        });
    }
    let n = d.time.len();
    for (i, f) in d.fits.iter().enumerate() {
        let y = |k: usize, s: f64| (f.mean + f.smoothed[k] + s * f.smoothed_std[k]).powi(2);
        if i == 0 {
            top.bands.push(Band {
                name: String::new(),
                x: d.time.to_vec(),
                lower: (0..n).map(|k| y(k, -1.96)).collect(),
                upper: (0..n).map(|k| y(k, 1.96)).collect(),
                color: Some(i),
            });
        }
        let band = if i == 0 { ", 95 % band" } else { "" };
        top.series.push(Series {
            name: format!("{}: smoothed (μ + H)²{band}", f.label),
            x: d.time.to_vec(),
            y: (0..n).map(|k| y(k, 0.0)).collect(),
            style: if i == 0 { Style::Line } else { Style::Dashed },
            color: Some(i),
        });
    }
    top.y_range = headroom(top.series.iter().flat_map(|s| s.y.iter().copied()), 0.6);
    let bottom = Panel {
        x_label: "Time t (s)".into(),
        y_label: "Bit speed (RPM)".into(),
        series: vec![Series {
            name: String::new(),
            x: d.time.to_vec(),
            y: d.bit_speed.iter().map(|w| w * RPM).collect(),
            style: Style::Line,
            color: Some(6),
        }],
        hlines: vec![(
            d.min_bit_speed * RPM,
            format!("observed above {:.1} RPM", d.min_bit_speed * RPM),
        )],
        ..Panel::default()
    };
    Figure {
        panels: vec![top, bottom],
        height: 800,
        ..Figure::default()
    }
}

/// A range with `top` of the span as headroom above the finite values (room for the legend).
fn headroom(values: impl Iterator<Item = f64>, top: f64) -> Option<(f64, f64)> {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    (lo < hi).then(|| {
        let span = hi - lo;
        (lo - 0.05 * span, hi + top * span)
    })
}

/// Observed and fitted PSD of √Y − μ̂, log scale, from the first bin above 0.
fn spectra(d: &IdentifyFigures<'_>) -> Figure {
    let mut panel = Panel {
        x_label: "Frequency (Hz)".into(),
        y_label: "PSD of √Y − μ (1/Hz)".into(),
        log_y: true,
        ..Panel::default()
    };
    if let Some(f) = d.fits.first() {
        panel.series.push(Series {
            name: "observed (Welch, Hann)".into(),
            x: f.frequency_hz[1..].to_vec(),
            y: f.observed_psd[1..].to_vec(),
            style: Style::Line,
            color: Some(6),
        });
    }
    for (i, f) in d.fits.iter().enumerate() {
        if i == 0 {
            panel.bands.push(Band {
                name: format!("{}: 95 % of the model's records", f.label),
                x: f.frequency_hz[1..].to_vec(),
                lower: f.fitted_psd_band.0[1..].to_vec(),
                upper: f.fitted_psd_band.1[1..].to_vec(),
                color: Some(i),
            });
        }
        panel.series.push(Series {
            name: format!("{}: fitted H + white noise (mean)", f.label),
            x: f.frequency_hz[1..].to_vec(),
            y: f.fitted_psd[1..].to_vec(),
            style: Style::Dashed,
            color: Some(i),
        });
    }
    let values: Vec<f64> = panel
        .series
        .iter()
        .flat_map(|s| s.y.iter().copied())
        .filter(|v| v.is_finite() && *v > 0.0)
        .collect();
    let (lo, hi) = values
        .iter()
        .fold((f64::INFINITY, 0.0_f64), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        });
    if hi > 0.0 {
        panel.y_range = Some((lo.max(hi * 1e-8) / 2.0, hi * 30.0));
    }
    Figure {
        panels: vec![panel],
        ..Figure::default()
    }
}

/// QQ plot of the standardized innovations against N(0, 1), with the line y = x.
fn qq(d: &IdentifyFigures<'_>) -> Figure {
    let mut panel = Panel {
        x_label: "Standard normal quantile".into(),
        y_label: "Standardized innovation quantile".into(),
        ..Panel::default()
    };
    let extent = d
        .fits
        .iter()
        .flat_map(|f| f.qq.iter().map(|(x, y)| x.abs().max(y.abs())))
        .filter(|v| v.is_finite())
        .fold(3.0_f64, f64::max)
        .min(12.0);
    panel.series.push(Series {
        name: "N(0, 1): y = x".into(),
        x: vec![-extent, extent],
        y: vec![-extent, extent],
        style: Style::Dashed,
        color: Some(6),
    });
    for (i, f) in d.fits.iter().enumerate() {
        panel.series.push(Series {
            name: f.label.to_string(),
            x: f.qq.iter().map(|p| p.0).collect(),
            y: f.qq.iter().map(|p| p.1).collect(),
            style: Style::Markers,
            color: Some(i),
        });
    }
    panel.x_range = Some((-extent, extent));
    panel.y_range = Some((-extent, extent * 1.5));
    Figure {
        panels: vec![panel],
        width: 800,
        height: 700,
        ..Figure::default()
    }
}

/// ln L_p(rate) − ln L_max with the χ²₁ 95 % level and the estimates.
fn profile(f: &FittedProcess<'_>) -> Figure {
    let level = -0.5 * 3.841_458_820_694_124;
    let lowest = f
        .profile
        .iter()
        .copied()
        .filter(|v| v.is_finite())
        .fold(level, f64::min);
    let panel = Panel {
        x_label: f.rate_label.to_string(),
        y_label: "Profile ln L − ln L_max".into(),
        series: vec![Series {
            name: format!("{}: profile over the other parameters", f.label),
            x: f.profile_rates.to_vec(),
            y: f.profile.to_vec(),
            style: Style::Line,
            color: Some(0),
        }],
        bands: vec![Band {
            name: "reported 95 % interval".into(),
            x: vec![f.rate_ci95.0, f.rate_ci95.1],
            lower: vec![lowest * 1.1; 2],
            upper: vec![0.0; 2],
            color: Some(2),
        }],
        hlines: vec![(level, "χ²₁ 95 % level (−1.92)".into())],
        vlines: if f.rate_estimate == f.rate_mle {
            vec![(f.rate_mle, "maximum likelihood (not bias-corrected)".into())]
        } else {
            vec![
                (f.rate_mle, "maximum likelihood".into()),
                (f.rate_estimate, "bias-corrected".into()),
            ]
        },
        y_range: Some((lowest * 1.1, 0.6 * lowest.abs().max(1.0))),
        ..Panel::default()
    };
    Figure {
        panels: vec![panel],
        ..Figure::default()
    }
}
