//! The comparison table: the numbers of SPEC §5 (the dissertation's values, constants here)
//! beside this run's values, each read from a study's summary.json, with the difference.

use super::html::{Cell, file_link, table};
use super::record::Loaded;

/// Flexible modes of Table 3.2 used by the reduced model: frequency (Hz) and type.
const MODES_HZ: [(f64, &str); 11] = [
    (0.20, "torsional"),
    (0.78, "torsional"),
    (0.78, "axial"),
    (1.46, "torsional"),
    (1.81, "axial"),
    (2.17, "torsional"),
    (2.89, "torsional"),
    (2.93, "axial"),
    (3.61, "torsional"),
    (4.06, "axial"),
    (4.34, "torsional"),
];
/// Deterministic S_ss at 100 kN (§3.6.4), %.
const SEVERITY_100_PCT: f64 = 112.0;
/// Dominant frequency of the bit speed at 65 and 100 kN (Figs 3.21, 3.31), Hz.
const FREQUENCY_65_HZ: f64 = 0.19;
const FREQUENCY_100_HZ: f64 = 0.17;
/// Onset of stick-slip (§3.6.4), kN.
const ONSET_KN: (f64, f64) = (68.0, 70.0);
/// Mean stochastic S_ss at 100 kN (§4.3.3), %.
const STOCHASTIC_100_PCT: (f64, f64) = (123.0, 128.0);
/// CoV of S_ss at 100 kN and at 68 kN, %.
const COV_100_PCT: (f64, f64) = (2.0, 3.0);
const COV_68_PCT: (f64, f64) = (15.0, 18.0);
/// Tolerance of "same amplitude" (full vs reduced, K_g on/off), points of S_ss.
const SAME_SEVERITY_PCT: f64 = 5.0;
/// Tolerance of a frequency read off a spectrum, Hz.
const FREQUENCY_TOL_HZ: f64 = 0.02;

/// One row: quantity, dissertation, drillstring, difference, agreement and the source file.
struct Row {
    quantity: String,
    dissertation: String,
    measured: String,
    difference: String,
    agrees: Option<bool>,
    source: String,
}

const MISSING: &str = "missing in summary.json";

/// Three decimals, or three significant digits for small values (variances of H).
fn number(x: f64, signed: bool) -> String {
    match (x != 0.0 && x.abs() < 0.01, signed) {
        (true, true) => format!("{x:+.3e}"),
        (true, false) => format!("{x:.3e}"),
        (false, true) => format!("{x:+.3}"),
        (false, false) => format!("{x:.3}"),
    }
}

/// A measured value against a reference with a tolerance.
fn value_row(
    q: &str,
    reference: f64,
    unit: &str,
    measured: Option<f64>,
    tol: f64,
    source: &str,
) -> Row {
    Row {
        quantity: q.into(),
        dissertation: format!("{} {unit}", (reference * 1e6).round() / 1e6),
        measured: measured.map_or(MISSING.into(), |m| format!("{} {unit}", number(m, false))),
        difference: measured.map_or("—".into(), |m| {
            format!("{} {unit}", number(m - reference, true))
        }),
        agrees: measured.map(|m| (m - reference).abs() <= tol),
        source: source.into(),
    }
}

/// Decimals of the ranges as the dissertation prints them (whole per cent: "123–128 %",
/// "2–3 %"); a value is compared with them rounded to that precision, so 128.05 % is 128 %.
const PRINTED_DECIMALS: i32 = 0;

/// A measured value against a range printed with [`PRINTED_DECIMALS`] decimals.
fn range_row(
    q: &str,
    (lo, hi): (f64, f64),
    unit: &str,
    measured: Option<f64>,
    source: &str,
) -> Row {
    let scale = 10f64.powi(PRINTED_DECIMALS);
    let printed = |m: f64| (m * scale).round() / scale;
    let outside = |m: f64| {
        let m = printed(m);
        if m < lo {
            m - lo
        } else if m > hi {
            m - hi
        } else {
            0.0
        }
    };
    let digits = PRINTED_DECIMALS.max(0) as usize;
    Row {
        quantity: q.into(),
        dissertation: format!("{lo}–{hi} {unit}"),
        measured: measured.map_or(MISSING.into(), |m| {
            format!("{m:.2} {unit} ({:.digits$} rounded)", printed(m))
        }),
        difference: measured.map_or("—".into(), |m| match outside(m) {
            0.0 => "within the range".into(),
            d => format!("{d:+.digits$} {unit} outside"),
        }),
        agrees: measured.map(|m| outside(m) == 0.0),
        source: source.into(),
    }
}

/// A yes/no statement.
fn claim_row(q: &str, dissertation: &str, measured: Option<(bool, String)>, source: &str) -> Row {
    Row {
        quantity: q.into(),
        dissertation: dissertation.into(),
        measured: measured.as_ref().map_or(MISSING.into(), |m| m.1.clone()),
        difference: measured.as_ref().map_or("—".into(), |m| {
            if m.0 { "agrees" } else { "differs" }.into()
        }),
        agrees: measured.map(|m| m.0),
        source: source.into(),
    }
}

fn rows(l: &Loaded) -> Vec<Row> {
    let mut rows = Vec::new();
    let summary = |f: &str| format!("{f}/summary.json");
    if let Some(study) = l.studies("modes").next() {
        let f = study.folder.as_str();
        for (i, (hz, kind)) in MODES_HZ.iter().enumerate() {
            let p = format!("/modes/{i}");
            let measured = l.num(f, &format!("{p}/frequency_hz"));
            let same_kind = l.get(f, &format!("{p}/type")).and_then(|v| v.as_str()) == Some(kind);
            let mut r = value_row(
                &format!("mode {} ({kind}) frequency", i + 1),
                *hz,
                "Hz",
                measured,
                0.005 + 0.01 * hz,
                &summary(f),
            );
            if !same_kind {
                r.agrees = Some(false);
                r.difference.push_str(" (type differs)");
            }
            rows.push(r);
        }
    }
    if let Some(f) = l.folder_at("deterministic", 65.0, Some("reduced")) {
        let s = summary(f);
        rows.push(value_row(
            "S_ss, deterministic, 65 kN",
            0.0,
            "%",
            l.num(f, "/stick_slip_severity_pct"),
            1.0,
            &s,
        ));
        rows.push(value_row(
            "dominant frequency, 65 kN",
            FREQUENCY_65_HZ,
            "Hz",
            l.num(f, "/dominant_frequency_hz"),
            FREQUENCY_TOL_HZ,
            &s,
        ));
    }
    let reduced_100 = l.folder_at("deterministic", 100.0, Some("reduced"));
    if let Some(f) = reduced_100 {
        let s = summary(f);
        rows.push(value_row(
            "S_ss, deterministic, 100 kN",
            SEVERITY_100_PCT,
            "%",
            l.num(f, "/stick_slip_severity_pct"),
            3.0,
            &s,
        ));
        rows.push(value_row(
            "dominant frequency, 100 kN",
            FREQUENCY_100_HZ,
            "Hz",
            l.num(f, "/dominant_frequency_hz"),
            FREQUENCY_TOL_HZ,
            &s,
        ));
        let reversed = l.get(f, "/bit_reversed_axially").and_then(|v| v.as_bool());
        rows.push(claim_row(
            "bit reverses axially, 100 kN",
            "never",
            reversed.map(|r| (!r, if r { "yes".into() } else { "never".into() })),
            &s,
        ));
    }
    if let Some(study) = l.studies("map").next() {
        let f = study.folder.as_str();
        let onsets: Vec<(f64, f64)> = l
            .get(f, "/onset_kn")
            .and_then(|v| v.as_array())
            .map(|a| {
                a.iter()
                    .filter_map(|o| Some((o.get(0)?.as_f64()?, o.get(1)?.as_f64()?)))
                    .collect()
            })
            .unwrap_or_default();
        let lo = onsets.iter().map(|o| o.0).fold(f64::INFINITY, f64::min);
        let hi = onsets.iter().map(|o| o.1).fold(f64::NEG_INFINITY, f64::max);
        rows.push(claim_row(
            &format!(
                "onset of stick-slip (S_ss ≥ {} %) over the map's Ω",
                drillstring::study::STICK_SLIP_ONSET_PCT
            ),
            &format!(
                "between {} and {} kN, almost independent of Ω",
                ONSET_KN.0, ONSET_KN.1
            ),
            (!onsets.is_empty()).then(|| {
                (
                    lo <= ONSET_KN.1 && hi >= ONSET_KN.0,
                    format!(
                        "between {lo} and {hi} kN ({} of the map's speeds)",
                        onsets.len()
                    ),
                )
            }),
            &summary(f),
        ));
    }
    if let Some(study) = l.studies("stability").next() {
        let f = study.folder.as_str();
        let threshold = l
            .num(f, "/branch/threshold")
            .map(|w| (w / 1e3, "the case's Ω".to_string()))
            .or_else(|| {
                l.get(f, "/scans")
                    .and_then(|v| v.as_array())
                    .and_then(|scans| {
                        scans
                            .iter()
                            .filter_map(|s| {
                                Some((s.get("fixed_value")?.as_f64()?, s.get("onset")?.as_f64()?))
                            })
                            .min_by(|a, b| (a.0 - 95.5).abs().total_cmp(&(b.0 - 95.5).abs()))
                    })
                    .map(|(rpm, w)| (w, format!("{rpm:.1} RPM")))
            });
        rows.push(claim_row(
            "onset of stick-slip, linear Hopf threshold WOB_crit",
            &format!("between {} and {} kN", ONSET_KN.0, ONSET_KN.1),
            threshold.map(|(w, at)| {
                (
                    (ONSET_KN.0..=ONSET_KN.1).contains(&w),
                    format!("{w:.2} kN at {at}"),
                )
            }),
            &summary(f),
        ));
    }
    let severity = |f: &str| l.num(f, "/stick_slip_severity_pct");
    if let (Some(r), Some(full)) = (
        reduced_100,
        l.folder_at("deterministic", 100.0, Some("full")),
    ) {
        let (a, b) = (severity(r), severity(full));
        rows.push(claim_row(
            "full vs reduced model, 100 kN",
            "same amplitude and frequency of stick-slip",
            a.zip(b).map(|(a, b)| {
                (
                    (a - b).abs() <= SAME_SEVERITY_PCT,
                    format!("S_ss {b:.2} % (full) vs {a:.2} % (reduced)"),
                )
            }),
            &summary(full),
        ));
        if let Some(kg) = l.folder_at("deterministic", 100.0, Some("full + K_g")) {
            let c = severity(kg);
            rows.push(claim_row(
                "K_g on/off, 100 kN",
                "negligible difference",
                b.zip(c).map(|(b, c)| {
                    (
                        (b - c).abs() <= SAME_SEVERITY_PCT,
                        format!("S_ss {c:.2} % (K_g) vs {b:.2} % (no K_g)"),
                    )
                }),
                &summary(kg),
            ));
        }
    }
    if let Some(f) = l.folder_at("ensembles", 100.0, None) {
        let s = summary(f);
        let e_a4 = l.num(f, "/ou/mean_cutting_coefficient_n_rad");
        let a4m = l.num(f, "/ou/a4m_n_rad");
        rows.push(value_row(
            "OU: E[A4]/a4m over the window",
            1.0,
            "",
            e_a4.zip(a4m).map(|(m, a)| m / a),
            0.01,
            &s,
        ));
        let mean = |p: &str| l.num(f, &format!("/{p}/stick_slip_severity_pct/mean"));
        rows.push(range_row(
            "mean S_ss, OU, 100 kN",
            STOCHASTIC_100_PCT,
            "%",
            mean("ou"),
            &s,
        ));
        rows.push(range_row(
            "mean S_ss, CP, 100 kN",
            STOCHASTIC_100_PCT,
            "%",
            mean("cp"),
            &s,
        ));
        rows.push(range_row(
            "CoV of S_ss, OU, 100 kN",
            COV_100_PCT,
            "%",
            l.num(f, "/ou/stick_slip_severity_pct/cov_pct"),
            &s,
        ));
        rows.push(range_row(
            "CoV of S_ss, CP, 100 kN",
            COV_100_PCT,
            "%",
            l.num(f, "/cp/stick_slip_severity_pct/cov_pct"),
            &s,
        ));
        rows.push(claim_row(
            "CP above OU, 100 kN",
            "mean S_ss of CP above OU",
            mean("ou")
                .zip(mean("cp"))
                .map(|(o, c)| (c > o, format!("CP {c:.2} % vs OU {o:.2} %"))),
            &s,
        ));
        for p in ["ou", "cp"] {
            let above = l.num(f, &format!("/{p}/samples_above_deterministic"));
            let n = l.num(f, &format!("/{p}/samples"));
            let failed = l.num(f, &format!("/{p}/failed"));
            rows.push(claim_row(
                &format!(
                    "every sample above the deterministic S_ss, {}, 100 kN",
                    p.to_uppercase()
                ),
                "every sample",
                above.zip(n).zip(failed).map(|((a, n), fl)| {
                    (
                        a == n - fl,
                        format!("{a:.0} of {:.0} completed samples", n - fl),
                    )
                }),
                &s,
            ));
        }
    }
    if let Some(f) = l.folder_at("ensembles", 68.0, None) {
        let s = summary(f);
        let mean = |p: &str| l.num(f, &format!("/{p}/stick_slip_severity_pct/mean"));
        let det = l.num(f, "/ou/deterministic_stick_slip_severity_pct");
        rows.push(claim_row(
            "mean S_ss vs deterministic, 68 kN",
            "mean far above the deterministic ≈ 0",
            mean("ou").zip(det).map(|(m, d)| {
                (
                    d < 5.0 && m > d + 20.0,
                    format!("OU mean {m:.2} % vs deterministic {d:.2} %"),
                )
            }),
            &s,
        ));
        rows.push(range_row(
            "CoV of S_ss, OU, 68 kN",
            COV_68_PCT,
            "%",
            l.num(f, "/ou/stick_slip_severity_pct/cov_pct"),
            &s,
        ));
        rows.push(range_row(
            "CoV of S_ss, CP, 68 kN",
            COV_68_PCT,
            "%",
            l.num(f, "/cp/stick_slip_severity_pct/cov_pct"),
            &s,
        ));
        rows.push(claim_row(
            "OU ≈ CP, 68 kN",
            "mean S_ss of OU ≈ CP",
            mean("ou").zip(mean("cp")).map(|(o, c)| {
                (
                    (o - c).abs() <= 0.1 * o.abs().max(c.abs()),
                    format!("OU {o:.2} % vs CP {c:.2} %"),
                )
            }),
            &s,
        ));
    }
    rows
}

/// The comparison section.
pub fn section(l: &Loaded) -> String {
    let rows = rows(l);
    let agree = rows.iter().filter(|r| r.agrees == Some(true)).count();
    let mut s = format!(
        "<p>The numbers of the dissertation (SPEC §5; default case, Ω = 95.5 RPM) beside this \
         run's, each read from the summary.json linked in the last column. {agree} of {} agree \
         within the stated tolerance; ranges are compared at the precision the dissertation \
         prints them (whole per cent), so a mean of 128.05 % is 128 %, inside 123–128 %. \
         {}</p>",
        rows.len(),
        super::html::prose(&super::record::sample_note(&l.record))
    );
    let classes: Vec<&str> = rows
        .iter()
        .map(|r| match r.agrees {
            Some(true) => "ok",
            Some(false) => "off",
            None => "",
        })
        .collect();
    let cells: Vec<Vec<Cell>> = rows
        .into_iter()
        .map(|r| {
            vec![
                Cell::Text(r.quantity),
                Cell::Text(r.dissertation),
                Cell::Text(r.measured),
                Cell::Html(format!(
                    "<span class=\"diff\">{}</span>",
                    super::html::escape(&r.difference)
                )),
                Cell::Html(file_link(&r.source)),
            ]
        })
        .collect();
    s.push_str(&table(
        &[
            "quantity",
            "dissertation",
            "drillstring",
            "difference",
            "read from",
        ],
        &cells,
        &classes,
    ));
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_compare_at_the_printed_precision() {
        let row = |m: f64| range_row("mean S_ss", STOCHASTIC_100_PCT, "%", Some(m), "x");
        assert_eq!(row(128.05).agrees, Some(true));
        assert_eq!(row(128.49).agrees, Some(true));
        assert_eq!(row(128.5).agrees, Some(false));
        assert_eq!(row(122.4).difference, "-1 % outside");
        assert!(row(128.05).measured.contains("128 rounded"));
    }
}
