//! The HTML report of `drillstring run`: one self-contained `index.html` (figures inlined as SVG,
//! no scripts, no network) with a section per study, the model's parameters from the resolved
//! case, and the numbers of SPEC §5 beside the dissertation's.
//!
//! Every measured number is read back from the `summary.json` files the run wrote ([`Loaded`]),
//! never taken from memory, so the report shows exactly what the data files hold. The
//! dissertation's values are the constants of [`compare`].

mod compare;
mod html;
mod model;
mod record;

pub use record::{Loaded, RunRecord, StepRecord, StudyRecord, sample_note, severity_rows};

use crate::table::atomic_write;
use anyhow::{Context, Result};
use drillstring::config::Case;
use html::{Cell, escape, figure, inline_svg, section, table};
use serde_json::Value;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The sections of the report, in order: (id, title).
const SECTIONS: [(&str, &str); 12] = [
    ("overview", "Overview"),
    ("model", "Model and parameters"),
    ("modes", "Modes"),
    ("deterministic", "Deterministic responses"),
    ("map", "Stability map"),
    ("stability", "Linear stability"),
    ("mitigation", "Mitigation by top-drive control"),
    ("rgd", "RGD law"),
    ("processes", "Stochastic processes"),
    ("ensembles", "Ensembles"),
    ("ecdf", "Empirical CDFs"),
    ("comparison", "Comparison with the dissertation"),
];

/// The ids of the report's sections, for tests and the Chromium check.
#[cfg(test)]
pub const SECTION_IDS: [&str; 12] = {
    let mut ids = [""; 12];
    let mut i = 0;
    while i < 12 {
        ids[i] = SECTIONS[i].0;
        i += 1;
    }
    ids
};

/// A figure of a study folder: stem, caption (with the dissertation's figure numbers) and the
/// data files behind it.
struct FigureSpec {
    stem: String,
    caption: String,
    data: &'static [&'static str],
}

impl FigureSpec {
    fn new(
        stem: impl Into<String>,
        caption: impl Into<String>,
        data: &'static [&'static str],
    ) -> Self {
        FigureSpec {
            stem: stem.into(),
            caption: caption.into(),
            data,
        }
    }
}

/// The figures of a study that exist on disk, inlined with captions and links.
fn figures(l: &Loaded, study: &StudyRecord, specs: &[FigureSpec]) -> Result<String> {
    let mut out = String::new();
    for spec in specs {
        let svg_path = l
            .dir()
            .join(&study.folder)
            .join(format!("{}.svg", spec.stem));
        if !svg_path.is_file() {
            continue;
        }
        let svg = std::fs::read_to_string(&svg_path)
            .with_context(|| format!("cannot read {}", svg_path.display()))?;
        let mut files: Vec<String> = spec
            .data
            .iter()
            .map(|d| format!("{}/{d}", study.folder))
            .collect();
        for ext in ["png", "svg"] {
            files.push(format!("{}/{}.{ext}", study.folder, spec.stem));
        }
        out.push_str(&figure(
            &inline_svg(&svg, &spec.caption),
            &spec.caption,
            &files,
            &study.command,
        ));
    }
    Ok(out)
}

/// "Fig 3.20" or "Figs 3.22, 3.10": the dissertation's figure numbers, singular or plural.
fn figs(numbers: &str) -> String {
    if numbers.contains([',', '–']) {
        format!("Figs {numbers}")
    } else {
        format!("Fig {numbers}")
    }
}

fn fmt(v: Option<f64>, digits: usize) -> String {
    v.map_or("—".into(), |v| format!("{v:.digits$}"))
}

fn overview(l: &Loaded, case: &Case) -> String {
    let r = &l.record;
    let mut s = String::new();
    let _ = write!(
        s,
        "<p class=\"lead\">Case: {} · drillstring {} · started {} · {:.1} s wall on {} threads</p>",
        escape(
            r.case_file
                .as_deref()
                .unwrap_or("the default case (Table 3.1)")
        ),
        escape(&r.version),
        escape(&r.started_utc),
        r.wall_time_s,
        r.threads
    );
    let _ = write!(
        s,
        "<p>The study of Chapters 3 and 4 of the dissertation at Ω = {:.1} RPM: modes of the \
         string, deterministic responses at 65 and 100 kN, a deterministic stability map, and \
         Monte Carlo ensembles of the Ornstein–Uhlenbeck (OU) and coupled (CP) processes at 68 \
         and 100 kN. Each folder holds the data (Parquet, JSON) and figures (PNG, SVG) of one \
         study; <a href=\"run.json\">run.json</a> records how this report was made.</p>",
        case.operation.top_speed * 30.0 / std::f64::consts::PI
    );
    let _ = write!(s, "<p class=\"note\">{}</p>", html::prose(&sample_note(r)));
    let rows: Vec<Vec<Cell>> = r
        .studies
        .iter()
        .map(|st| {
            vec![
                Cell::Html(html::file_link(&format!("{}/summary.json", st.folder))),
                Cell::Html(html::command(&st.command)),
            ]
        })
        .collect();
    s.push_str(&table(&["study", "regenerate with"], &rows, &[]));
    let steps: Vec<Vec<Cell>> = r
        .steps
        .iter()
        .map(|st| {
            vec![
                Cell::Text(st.name.clone()),
                Cell::Num(format!("{:.2}", st.wall_time_s)),
            ]
        })
        .collect();
    s.push_str("<h3>Wall time per step</h3>");
    s.push_str(&table(&["step", "wall time (s)"], &steps, &[]));
    s
}

fn modes_section(l: &Loaded) -> Result<String> {
    let mut s = String::new();
    for st in l.studies("modes") {
        let f = &st.folder;
        let mut rows = Vec::new();
        if let Some(Value::Array(modes)) = l.get(f, "/modes") {
            for m in modes.iter().take(16) {
                let g = |k: &str| m.get(k).and_then(Value::as_f64);
                rows.push(vec![
                    Cell::Num(fmt(g("index"), 0)),
                    Cell::Text(m.get("type").and_then(Value::as_str).unwrap_or("?").into()),
                    Cell::Num(fmt(g("frequency_hz"), 4)),
                    Cell::Num(fmt(g("damping_ratio"), 5)),
                    Cell::Text(
                        if m.get("in_reduced_model").and_then(Value::as_bool) == Some(true) {
                            "yes"
                        } else {
                            ""
                        }
                        .into(),
                    ),
                ]);
            }
        }
        let _ = write!(
            s,
            "<p>Flexible modes of the constrained string (Table 3.2 numbering) and their damping \
             ratios (Eq 3.41). Neutral point {} m above the bit at WOB = {} kN.</p>",
            fmt(l.num(f, "/neutral_point_m"), 1),
            fmt(l.num(f, "/weight_on_bit_n").map(|w| w / 1e3), 1)
        );
        s.push_str(&table(
            &[
                "mode",
                "type",
                "frequency (Hz)",
                "damping ratio ξ",
                "in reduced model",
            ],
            &rows,
            &[],
        ));
        let data: &[&str] = &["mode_shapes.parquet"];
        s.push_str(&figures(
            l,
            st,
            &[
                FigureSpec::new("mode_shapes_torsional", "Torsional mode shapes along the string (Figs 3.13–3.16).", data),
                FigureSpec::new("mode_shapes_axial", "Axial mode shapes along the string (Figs 3.11–3.12).", data),
                FigureSpec::new("prestress_strain", "Axial strain du/dx of the prestressed string and the neutral point (Fig 3.18a).", &["prestress_strain.parquet"]),
                FigureSpec::new("mesh_convergence", "Convergence of the 20th natural frequency with the number of elements (Fig 3.5).", &["mesh_convergence.parquet"]),
            ],
        )?);
    }
    Ok(s)
}

fn deterministic_section(l: &Loaded) -> Result<String> {
    let mut s = String::from(
        "<p>Deterministic responses of the reduced model (Section 3.6.3); S_ss (Eq 3.44) and \
         spectra over the steady-state window at the end of each run. The full-model runs at \
         100 kN check the modal reduction and the geometric stiffness K_g (Section 3.6.1).</p>",
    );
    let mut rows = Vec::new();
    for st in l.studies("deterministic") {
        let f = &st.folder;
        rows.push(vec![
            Cell::Html(html::file_link(&format!("{f}/summary.json"))),
            Cell::Text(st.model.clone().unwrap_or_default()),
            Cell::Num(fmt(st.weight_on_bit_kn, 0)),
            Cell::Num(fmt(l.num(f, "/stick_slip_severity_pct"), 2)),
            Cell::Num(fmt(l.num(f, "/dominant_frequency_hz"), 4)),
            Cell::Num(fmt(l.num(f, "/rate_of_penetration_m_per_h"), 2)),
            Cell::Num(fmt(l.num(f, "/stuck_fraction"), 3)),
            Cell::Text(
                l.get(f, "/bit_reversed_axially")
                    .and_then(Value::as_bool)
                    .map_or("—", |b| if b { "yes" } else { "no" })
                    .into(),
            ),
            Cell::Num(fmt(l.num(f, "/wall_time_s"), 2)),
        ]);
    }
    s.push_str(&table(
        &[
            "run",
            "model",
            "WOB (kN)",
            "S_ss (%)",
            "dominant frequency (Hz)",
            "ROP (m/h)",
            "stuck fraction",
            "bit reverses axially",
            "solver wall time (s)",
        ],
        &rows,
        &[],
    ));
    let data: &[&str] = &["timeseries.parquet"];
    for st in l.studies("deterministic") {
        let wob = fmt(st.weight_on_bit_kn, 0);
        let model = st.model.clone().unwrap_or_default();
        let _ = write!(s, "<h3>WOB = {wob} kN, {} model</h3>", escape(&model));
        let (bit, doc, fft) = if wob == "65" {
            (figs("3.19"), figs("3.20"), figs("3.21"))
        } else {
            (figs("3.22, 3.10"), figs("3.29"), figs("3.31"))
        };
        let specs = if model == "reduced" {
            vec![
                FigureSpec::new(
                    "bit_speed",
                    format!("Rotational speed at the top and at the bit ({bit})."),
                    data,
                ),
                FigureSpec::new(
                    "phase_portrait",
                    "Phase portrait at the bit: twist against bit speed (Fig 3.26).",
                    data,
                ),
                FigureSpec::new(
                    "torques",
                    "Torque on bit and torque applied at the top (Figs 3.23, 3.28).",
                    data,
                ),
                FigureSpec::new(
                    "bit_panel",
                    format!(
                        "Bit speed, depth of cut, torque and weight on bit; dashed: the top \
                         speed Ω and the nominal WOB ({doc})."
                    ),
                    data,
                ),
                FigureSpec::new(
                    "tob_vs_speed",
                    "Bit–rock interaction: torque on bit against bit speed with the law's static curve (Fig 3.30).",
                    data,
                ),
                FigureSpec::new(
                    "psd",
                    format!("Power spectral density of the bit speeds ({fft})."),
                    data,
                ),
            ]
        } else {
            vec![FigureSpec::new(
                "bit_speed",
                format!(
                    "Rotational speed at the top and at the bit, {model} model (compare with the reduced model, Fig 3.10)."
                ),
                data,
            )]
        };
        s.push_str(&figures(l, st, &specs)?);
    }
    Ok(s)
}

fn map_section(l: &Loaded) -> Result<String> {
    let mut s = String::new();
    for st in l.studies("map") {
        let f = &st.folder;
        let wob = l
            .get(f, "/wob_kn")
            .and_then(Value::as_array)
            .map_or(0, Vec::len);
        let rpm = l
            .get(f, "/rpm")
            .and_then(Value::as_array)
            .cloned()
            .unwrap_or_default();
        let onset_pct = fmt(l.num(f, "/onset_pct"), 0);
        let severe_pct = fmt(l.num(f, "/severe_pct"), 0);
        let _ = write!(
            s,
            "<p>S_ss of one deterministic run (reduced model, steady-state window {} s) at each \
             of {} WOB × {} Ω points. Two levels: stick-slip <em>appears</em> where S_ss first \
             reaches {onset_pct} % (the onset the dissertation places between 68 and 70 kN), \
             and is <em>severe</em> from S_ss = {severe_pct} %, the map's contour (Fig 3.32). \
             The table reads both from the map: the onset as the grid values it lies between, \
             the severe level interpolated linearly between grid values, as the contour is \
             drawn.</p>",
            fmt(l.num(f, "/window_s"), 0),
            wob,
            rpm.len(),
        );
        let array = |key: &str| {
            l.get(f, key)
                .and_then(Value::as_array)
                .cloned()
                .unwrap_or_default()
        };
        let (onset, severe) = (array("/onset_kn"), array("/severe_kn"));
        let rows: Vec<Vec<Cell>> = rpm
            .iter()
            .enumerate()
            .map(|(j, r)| {
                let pair = onset
                    .get(j)
                    .and_then(Value::as_array)
                    .map(|p| (p[0].as_f64(), p[1].as_f64()));
                vec![
                    Cell::Num(fmt(r.as_f64(), 1)),
                    Cell::Text(match pair {
                        Some((Some(a), Some(b))) => format!("between {a} and {b} kN"),
                        _ => "not inside the grid".into(),
                    }),
                    Cell::Text(match severe.get(j).and_then(Value::as_f64) {
                        Some(w) => format!("{w:.1} kN"),
                        None => "not inside the grid".into(),
                    }),
                ]
            })
            .collect();
        s.push_str(&table(
            &[
                "Ω (RPM)",
                &format!("stick-slip appears (S_ss first ≥ {onset_pct} %)"),
                &format!("severe stick-slip (S_ss = {severe_pct} %, the contour)"),
            ],
            &rows,
            &[],
        ));
        let compared: Vec<String> = array("/compared_top_drives")
            .iter()
            .filter_map(|c| c.get("kind").and_then(Value::as_str).map(str::to_string))
            .collect();
        let caption = if compared.is_empty() {
            "Stability map: stick-slip severity over WOB and Ω, with the contour of severe \
             stick-slip (Fig 3.32a)."
                .to_string()
        } else {
            format!(
                "Stability map: stick-slip severity over WOB and Ω with the top speed prescribed, \
                 the contour of severe stick-slip (white, Fig 3.32a) and the linear onset of \
                 stick-slip of each top drive ({}): steady drilling is unstable right of each \
                 curve. A controller's curve lies where its own map would start to stick-slip; \
                 the colours are the prescribed top's.",
                compared.join(", ")
            )
        };
        s.push_str(&figures(
            l,
            st,
            &[FigureSpec::new("stability_map", &caption, &["map.parquet"])],
        )?);
    }
    Ok(s)
}

fn stability_section(l: &Loaded) -> Result<String> {
    let mut s = String::new();
    for st in l.studies("stability") {
        let f = &st.folder;
        s.push_str(
            "<p>Steady drilling — every node turning at Ω with the static twist of the steady \
             torque, the string advancing at the rate of penetration — linearized with the \
             law's exact derivatives (SPEC §8). Stick-slip starts where a complex pair of \
             eigenvalues crosses into Re λ > 0: WOB_crit(Ω), located to 10⁻⁶ by bisection \
             between 100 points from the law's threshold to the BHA's weight. The map's red \
             curve is this threshold.</p>",
        );
        let scans = l
            .get(f, "/scans")
            .and_then(Value::as_array)
            .cloned()
            .unwrap_or_default();
        let curve: Vec<&Value> = scans
            .iter()
            .filter(|v| v.get("fixed").and_then(Value::as_str) == Some("rpm"))
            .filter(|v| v.get("points").and_then(Value::as_u64) == Some(100))
            .collect();
        let rows: Vec<Vec<Cell>> = curve
            .iter()
            .step_by(3)
            .map(|v| {
                let first = v.pointer("/crossings/0");
                let text = |k: &str| first.and_then(|c| c.get(k)).and_then(Value::as_str);
                let num = |k: &str| first.and_then(|c| c.get(k)).and_then(Value::as_f64);
                let hidden = v
                    .get("hidden_instabilities")
                    .and_then(Value::as_array)
                    .map_or(0, Vec::len);
                vec![
                    Cell::Num(fmt(v.get("fixed_value").and_then(Value::as_f64), 1)),
                    Cell::Text(match v.get("onset").and_then(Value::as_f64) {
                        Some(w) => format!("{w:.2} kN"),
                        None => "none in range".into(),
                    }),
                    Cell::Num(fmt(v.get("onset_frequency_hz").and_then(Value::as_f64), 4)),
                    Cell::Text(format!(
                        "{} ({})",
                        first
                            .and_then(|c| c.get("mode_number"))
                            .and_then(Value::as_u64)
                            .map_or("—".into(), |n| n.to_string()),
                        text("mode_kind").unwrap_or("—")
                    )),
                    Cell::Num(fmt(num("natural_frequency_hz"), 4)),
                    Cell::Text(if hidden == 0 {
                        "none".into()
                    } else {
                        format!("{hidden} point(s): see stability.json")
                    }),
                ]
            })
            .collect();
        s.push_str(&table(
            &[
                "Ω (RPM)",
                "WOB_crit",
                "frequency at the crossing (Hz)",
                "mode (Table 3.2)",
                "its natural frequency (Hz)",
                "full-model instabilities outside the reduced basis",
            ],
            &rows,
            &[],
        ));
        if let Some(b) = l.get(f, "/branch") {
            let threshold = b.get("threshold").and_then(Value::as_f64);
            let ranges: Vec<String> = b
                .get("coexistence")
                .and_then(Value::as_array)
                .map(|a| {
                    a.iter()
                        .filter_map(|c| {
                            Some(format!(
                                "{:.1}–{:.1} kN",
                                c.get("from")?.as_f64()? / 1e3,
                                c.get("to")?.as_f64()? / 1e3
                            ))
                        })
                        .collect()
                })
                .unwrap_or_default();
            let _ = write!(
                s,
                "<p>Quasi-static sweeps at the case's Ω, each point 500 s from the previous \
                 point's end: linear threshold {} kN; two motions at {}; the bifurcation is \
                 <strong>{}</strong>.</p>",
                fmt(threshold.map(|t| t / 1e3), 2),
                if ranges.is_empty() {
                    "no grid point".to_string()
                } else {
                    ranges.join(", ")
                },
                b.get("criticality").and_then(Value::as_str).unwrap_or("—"),
            );
        }
        s.push_str(&figures(
            l,
            st,
            &[
                FigureSpec::new(
                    "hopf_curve",
                    "Hopf curve: WOB_crit(Ω) of the onset of stick-slip and the later crossings of other modes.",
                    &["stability.parquet"],
                ),
                FigureSpec::new(
                    "growth_rates",
                    "Growth rates Re λ of the leading modes against WOB at the speed nearest the case's.",
                    &["stability.json"],
                ),
                FigureSpec::new(
                    "branch",
                    "S_ss of the up- and down-sweeps in WOB beside the linear threshold.",
                    &["branch.parquet"],
                ),
            ],
        )?);
    }
    Ok(s)
}

/// Names the kinds whose ensembles in the comparison of folder `f` are the first samples of
/// the run's ensembles, if any.
fn shared_ensembles_note(l: &Loaded, f: &str) -> String {
    let mut kinds: Vec<&str> = l
        .get(f, "/rows")
        .and_then(Value::as_array)
        .into_iter()
        .flatten()
        .filter(|r| {
            r.get("ensembles")
                .and_then(Value::as_array)
                .is_some_and(|e| {
                    e.iter().any(|c| {
                        c.get("source")
                            .and_then(Value::as_str)
                            .is_some_and(|v| v != "run here")
                    })
                })
        })
        .filter_map(|r| r.get("kind").and_then(Value::as_str))
        .collect();
    kinds.dedup();
    if kinds.is_empty() {
        return String::new();
    }
    format!(
        " (the {} ensembles are the first samples of this run's ensembles at the same WOB: the \
         same samples, nothing recomputed)",
        kinds.join(", ")
    )
}

fn mitigation_section(l: &Loaded) -> Result<String> {
    let mut s = String::new();
    for st in l.studies("mitigation") {
        let f = &st.folder;
        let _ = write!(
            s,
            "<p>The string driven at the top by each top-drive controller (SPEC §9) instead of \
             the prescribed speed of Eq (3.35): a PI speed loop, SoftTorque (a PI tuned to act as \
             the drill pipe's impedance Z at the stick-slip frequency) and Z-Torque (the \
             set-point corrected by the string torque). S_ss is deterministic and the mean of \
             OU and CP ensembles of {} samples; P(S_ss &gt; {SEVERE:.0} %) is the share of \
             samples in severe stick-slip{}. Whether a controller helps at a load is read off \
             here, not assumed.</p>",
            l.num(f, "/samples")
                .map_or("—".into(), |n| format!("{n:.0}")),
            shared_ensembles_note(l, f),
            SEVERE = l.num(f, "/severe_pct").unwrap_or(50.0),
        );
        let kinds = l
            .get(f, "/kinds")
            .and_then(Value::as_array)
            .cloned()
            .unwrap_or_default();
        let onsets = l
            .get(f, "/onset_at_case_speed")
            .and_then(Value::as_array)
            .cloned()
            .unwrap_or_default();
        let gains: Vec<Vec<Cell>> = kinds
            .iter()
            .map(|k| {
                let name = k.get("kind").and_then(Value::as_str).unwrap_or("—");
                let num = |key: &str, digits: usize| {
                    Cell::Num(fmt(k.get(key).and_then(Value::as_f64), digits))
                };
                let onset = onsets
                    .iter()
                    .find(|o| o.get("kind").and_then(Value::as_str) == Some(name));
                let at = |key: &str| onset.and_then(|o| o.get(key)).and_then(Value::as_f64);
                vec![
                    Cell::Text(name.into()),
                    Cell::Text(
                        k.get("summary")
                            .and_then(Value::as_str)
                            .unwrap_or("")
                            .into(),
                    ),
                    num("inertia_kg_m2", 0),
                    num("kp", 1),
                    num("ki", 1),
                    Cell::Text(match at("onset_kn") {
                        Some(w) => format!("{w:.2} kN ({} Hz)", fmt(at("frequency_hz"), 3)),
                        None => "none in range".into(),
                    }),
                ]
            })
            .collect();
        s.push_str(&table(
            &[
                "kind",
                "what it is",
                "J_td (kg m²)",
                "k_p (N m s/rad)",
                "k_i (N m/rad)",
                "onset of stick-slip at the case's Ω",
            ],
            &gains,
            &[],
        ));
        let rows: Vec<Vec<Cell>> = l
            .get(f, "/rows")
            .and_then(Value::as_array)
            .cloned()
            .unwrap_or_default()
            .iter()
            .map(|r| {
                let num = |p: &str, digits: usize| {
                    Cell::Num(fmt(r.pointer(p).and_then(Value::as_f64), digits))
                };
                let kilo = |p: &str| {
                    Cell::Num(fmt(
                        r.pointer(p).and_then(Value::as_f64).map(|v| v / 1e3),
                        2,
                    ))
                };
                // One ensemble value of OU and of CP, as "OU / CP".
                let pair = |key: &str, unit: f64, digits: usize| {
                    let at = |e: usize| {
                        fmt(
                            r.pointer(&format!("/ensembles/{e}{key}"))
                                .and_then(Value::as_f64)
                                .map(|v| v / unit),
                            digits,
                        )
                    };
                    Cell::Text(format!("{} / {}", at(0), at(1)))
                };
                vec![
                    Cell::Text(r.get("kind").and_then(Value::as_str).unwrap_or("—").into()),
                    num("/wob_kn", 0),
                    num("/deterministic_pct", 1),
                    num("/top_speed_fluctuation_pct", 1),
                    kilo("/motor_torque_n_m/0"),
                    kilo("/motor_torque_n_m/1"),
                    num("/ensembles/0/mean_pct", 1),
                    num("/ensembles/0/p_severe", 2),
                    num("/ensembles/1/mean_pct", 1),
                    num("/ensembles/1/p_severe", 2),
                    pair("/top_speed_fluctuation_pct", 1.0, 1),
                    pair("/max_motor_torque_n_m", 1e3, 2),
                ]
            })
            .collect();
        s.push_str(&table(
            &[
                "kind",
                "WOB (kN)",
                "S_ss deterministic (%)",
                "top-speed fluctuation (%)",
                "motor torque min (kN m)",
                "max (kN m)",
                "OU mean S_ss (%)",
                "OU P(S_ss > 50 %)",
                "CP mean S_ss (%)",
                "CP P(S_ss > 50 %)",
                "mean top-speed fluctuation OU / CP (%)",
                "peak motor torque OU / CP (kN m)",
            ],
            &rows,
            &[],
        ));
        s.push_str(&figures(
            l,
            st,
            &[
                FigureSpec::new(
                    "mitigation_severity",
                    "S_ss by top-drive controller and WOB: deterministic, OU and CP ensemble means.",
                    &["mitigation.parquet"],
                ),
                FigureSpec::new(
                    "mitigation_hopf",
                    "The onset of stick-slip WOB_crit(Ω) of each controller (linear stability, reduced model); compare with the stability map above, made at constant speed.",
                    &["hopf.parquet"],
                ),
                FigureSpec::new(
                    "mitigation_bit_speed",
                    "Bit and top speed of each controller at each WOB, last 40 s of the deterministic runs.",
                    &["summary.json"],
                ),
            ],
        )?);
    }
    Ok(s)
}

fn rgd_section(l: &Loaded) -> Result<String> {
    let mut s = String::new();
    for st in l.studies("rgd") {
        let f = &st.folder;
        let _ = write!(
            s,
            "<p>The drag-bit law of Richard, Germay &amp; Detournay (Eqs 2.4–2.7 with the \
             regenerative depth of cut of Eqs 2.23–2.24, SPEC §10) beside Tucker–Wang, on the \
             same string at the same operating point (WOB = {} kN, Ω = {} RPM). The RGD bit \
             cuts the groove the previous blade left, so the depth of cut is a state-dependent \
             delay; its bit leaves the rock when the depth of cut falls to zero and sticks while \
             the string's torque is below the cutting and friction limit. Off bottom is the \
             share of the steady-state window with depth of cut ≤ 0.</p>",
            fmt(l.num(f, "/wob_kn"), 0),
            fmt(l.num(f, "/rpm"), 1),
        );
        let laws = l
            .get(f, "/laws")
            .and_then(Value::as_array)
            .cloned()
            .unwrap_or_default();
        let rows: Vec<Vec<Cell>> = laws
            .iter()
            .map(|r| {
                let num = |key: &str, digits: usize| {
                    Cell::Num(fmt(r.get(key).and_then(Value::as_f64), digits))
                };
                vec![
                    Cell::Text(r.get("law").and_then(Value::as_str).unwrap_or("—").into()),
                    num("stick_slip_severity_pct", 1),
                    num("rate_of_penetration_m_per_h", 1),
                    num("dominant_frequency_hz", 3),
                    num("max_bit_speed_over_top", 2),
                    num("stuck_fraction", 3),
                    num("off_bottom_fraction", 3),
                ]
            })
            .collect();
        s.push_str(&table(
            &[
                "law",
                "S_ss (%)",
                "ROP (m/h)",
                "dominant frequency (Hz)",
                "max bit speed / Ω",
                "stuck share",
                "off-bottom share",
            ],
            &rows,
            &[],
        ));
        s.push_str(&figures(
            l,
            st,
            &[
                FigureSpec::new(
                    "rgd_bit_speed",
                    "Bit speed under each law, last 40 s of the deterministic runs (compare Figs 3.22, 3.28).",
                    &["traces.parquet"],
                ),
                FigureSpec::new(
                    "rgd_tob_speed",
                    "Torque on bit against bit speed over the last 12 s: the loops each law traces (compare Fig 3.30; Germay et al. 2009 in Fig 2.8).",
                    &["traces.parquet"],
                ),
            ],
        )?);
        s.push_str(&rgd_ensembles(l, st)?);
        let two = |key: &str, digits: usize| fmt(l.num(f, &format!("/two_dof/{key}")), digits);
        let _ = write!(
            s,
            "<p>The lumped model of Richard, Germay &amp; Detournay (2007): a bit of mass M and \
             inertia I under a constant weight, turned at constant speed through a torsional \
             spring C, with the same law at the bit, in dimensionless form (τ = t/t*, \
             t* = √(I/C); lengths over L* = 2C/(ε a²); the groups are defined in \
             drillstring::test_models::RgdTwoDof). Here n = {}, ψ = {}, λ = {}, \
             β = {}, w₀ = {}, ω₀ = {}: steady drilling (δ₀ = {}) is linearly unstable, its \
             rightmost characteristic root s = {} + {} i per t*, and the motion settles on a stick–slip limit \
             cycle of period {} t*, the bit reaching {} ω₀, stuck {} and off bottom {} of the \
             time (τ ≥ {}). Shaded: the off-bottom phases. Its tests (steady state, \
             characteristic equation, growth rate and frequency of small perturbations, the \
             axial threshold, the cycle's balances) are beside it.</p>",
            two("blades", 0),
            two("psi", 1),
            two("lambda", 2),
            two("beta", 2),
            two("weight", 1),
            two("top_speed", 1),
            two("steady_depth", 1),
            two("root_re", 4),
            two("root_im", 4),
            two("period", 3),
            two("peak_speed_over_top", 2),
            two("stuck_fraction", 3),
            two("off_bottom_fraction", 3),
            two("window_start", 0),
        );
        s.push_str(&figures(
            l,
            st,
            &[
                FigureSpec::new(
                    "rgd_two_dof",
                    "2-DOF model of Richard et al. (2007): bit speed and depth of cut over four cycles of the limit cycle; shaded, the bit off bottom (d ≤ 0).",
                    &["two_dof.parquet"],
                ),
                FigureSpec::new(
                    "rgd_two_dof_phase",
                    "The same limit cycle in the (bit speed, depth of cut) plane.",
                    &["two_dof.parquet"],
                ),
            ],
        )?);
    }
    let maps: Vec<&StudyRecord> = l.studies("rgd-map").collect();
    for st in maps {
        let f = &st.folder;
        let threshold = l
            .get(f, "/linear_threshold_kn")
            .and_then(Value::as_array)
            .cloned()
            .unwrap_or_default();
        let speeds = l
            .get(f, "/rpm")
            .and_then(Value::as_array)
            .cloned()
            .unwrap_or_default();
        let onsets: Vec<String> = speeds
            .iter()
            .zip(&threshold)
            .map(|(r, w)| format!("{} kN at {} RPM", fmt(w.as_f64(), 1), fmt(r.as_f64(), 0)))
            .collect();
        let _ = write!(
            s,
            "<p>The stability map under the RGD law (deterministic, reduced model, constant top \
             speed): S_ss over WOB × Ω, with the linear onset of stick-slip of the delayed system \
             (red) at {}: above it steady drilling is linearly unstable. The RGD bit cuts only \
             above WOB = σ a ℓ, the wearflat contact force (Eq 2.7); an onset just above it means \
             steady drilling is unstable as soon as the bit cuts.</p>",
            onsets.join(", ")
        );
        s.push_str(&figures(
            l,
            st,
            &[FigureSpec::new(
                "stability_map",
                "Stability map under the RGD law: S_ss (%) of the deterministic runs over WOB × Ω; white, the 50 % contour; red, the linear onset of stick-slip of the delayed system at the map's speeds, joined by straight lines.",
                &["map.parquet", "summary.json"],
            )],
        )?);
    }
    Ok(s)
}

/// The RGD study's stochastic S_ss beside Tucker–Wang's: a table per process and law and the
/// ECDFs.
fn rgd_ensembles(l: &Loaded, st: &StudyRecord) -> Result<String> {
    let f = &st.folder;
    let mut s = String::new();
    let (samples, duration) = (
        l.num(f, "/ensembles/samples"),
        l.num(f, "/ensembles/duration_s"),
    );
    let reused = l
        .get(f, "/ensembles/tucker_wang_source")
        .and_then(Value::as_str)
        .is_some_and(|v| v != "run here");
    let _ = write!(
        s,
        "<p>Stochastic S_ss: under RGD the process drives the intrinsic specific energy, \
         ε(t) = ε_m (h + H(t))² (ε_m the case's ε), as it drives A4(t) = a4m (h + H(t))² under \
         Tucker–Wang (Eq 4.2). Ensembles of {} samples × {} s per process (Δ = {} s, seed {}, the \
         warm-up of the ensembles below); Tucker–Wang's samples of the same indices follow the \
         same Brownian paths{}. Lost: samples that failed.</p>",
        fmt(samples, 0),
        fmt(duration, 0),
        fmt(l.num(f, "/ensembles/dt_s"), 4),
        fmt(l.num(f, "/ensembles/seed"), 0),
        if reused {
            ", taken from this run's Tucker–Wang ensembles at this WOB (nothing recomputed)"
        } else {
            ", run here (this run has no Tucker–Wang ensemble at this WOB)"
        },
    );
    let mut rows = Vec::new();
    let processes = l
        .get(f, "/ensembles/processes")
        .and_then(Value::as_array)
        .cloned()
        .unwrap_or_default();
    for p in &processes {
        let name = p
            .get("process")
            .and_then(Value::as_str)
            .unwrap_or("—")
            .to_uppercase();
        for (key, label) in [
            ("rgd", "RGD"),
            ("tucker_wang", "Tucker–Wang, same paths"),
            ("tucker_wang_ensemble", "Tucker–Wang, whole ensemble"),
        ] {
            let Some(e) = p.get(key) else { continue };
            let num =
                |k: &str, digits: usize| Cell::Num(fmt(e.get(k).and_then(Value::as_f64), digits));
            rows.push(vec![
                Cell::Text(name.clone()),
                Cell::Text(label.into()),
                num("samples", 0),
                num("lost", 0),
                num("mean_pct", 1),
                num("std_pct", 1),
                num("p_severe", 2),
                num("deterministic_pct", 1),
            ]);
        }
    }
    s.push_str(&table(
        &[
            "process",
            "law",
            "samples",
            "lost",
            "mean S_ss (%)",
            "std S_ss (%)",
            "P(S_ss > 50 %)",
            "deterministic S_ss, same window (%)",
        ],
        &rows,
        &[],
    ));
    let whole = processes
        .iter()
        .any(|p| p.get("tucker_wang_ensemble").is_some());
    s.push_str(&figures(
        l,
        st,
        &[FigureSpec::new(
            "rgd_severity_ecdf",
            format!(
                "ECDF of the stochastic S_ss under RGD and Tucker–Wang, OU (top) and CP (bottom): {} samples × {} s per process and law, the same Brownian paths{}.",
                fmt(samples, 0),
                fmt(duration, 0),
                if whole {
                    "; dashed, the whole Tucker–Wang ensemble"
                } else {
                    ""
                }
            ),
            &["ensembles.parquet", "summary.json"],
        )],
    )?);
    Ok(s)
}

fn processes_section(l: &Loaded) -> Result<String> {
    let mut s = String::from(
        "<p>The cutting coefficient becomes A4(t) = a4m (h + H(t))² (Eq 4.2), with H the \
         Ornstein–Uhlenbeck process (Eq 4.9) or the coupled process driven by the bit speed \
         (Eq 4.17). H starts from a pre-simulation so that it is stationary.</p>",
    );
    let mut rows = Vec::new();
    for st in l.studies("ensembles") {
        for p in ["ou", "cp"] {
            let f = &st.folder;
            let params = l
                .get(f, &format!("/{p}/process/parameters"))
                .and_then(Value::as_object)
                .map(|o| {
                    o.iter()
                        .map(|(k, v)| {
                            format!(
                                "{k} = {}",
                                v.as_f64().map_or("?".into(), |v| format!("{v}"))
                            )
                        })
                        .collect::<Vec<_>>()
                        .join(", ")
                })
                .unwrap_or_default();
            let mean = l.num(f, &format!("/{p}/mean_cutting_coefficient_n_rad"));
            let a4m = l.num(f, &format!("/{p}/a4m_n_rad"));
            rows.push(vec![
                Cell::Num(fmt(st.weight_on_bit_kn, 0)),
                Cell::Text(p.to_uppercase()),
                Cell::Text(params),
                Cell::Num(fmt(l.num(f, &format!("/{p}/process/h")), 6)),
                Cell::Num(fmt(mean.zip(a4m).map(|(m, a)| m / a), 4)),
                Cell::Text(
                    l.get(f, &format!("/{p}/scheme/name"))
                        .and_then(Value::as_str)
                        .unwrap_or("?")
                        .into(),
                ),
                Cell::Num(fmt(l.num(f, &format!("/{p}/dt_s")), 5)),
            ]);
        }
    }
    s.push_str(&table(
        &[
            "WOB (kN)",
            "process",
            "parameters",
            "h",
            "E[A4]/a4m (window mean)",
            "scheme",
            "Δ (s)",
        ],
        &rows,
        &[],
    ));
    let both: &[&str] = &["envelopes.parquet", "realizations.parquet"];
    for st in l.studies("ensembles") {
        let _ = write!(s, "<h3>WOB = {} kN</h3>", fmt(st.weight_on_bit_kn, 0));
        s.push_str(&figures(
            l,
            st,
            &[
                FigureSpec::new("cutting_coefficient_ou", "Cutting coefficient A4 of the OU process: three realizations, mean and ±3σ envelope (Fig 4.8).", both),
                FigureSpec::new("cutting_coefficient_cp", "Cutting coefficient A4 of the coupled process: three realizations, mean and ±3σ envelope (Fig 4.13).", both),
                FigureSpec::new("cutting_coefficient_spectrogram_cp", "Spectrogram of A4 of the first realization of the coupled process (Figs 4.14, 4.18).", &["realizations.parquet"]),
            ],
        )?);
    }
    Ok(s)
}

fn ensembles_section(l: &Loaded) -> Result<String> {
    let mut s = String::new();
    let _ = write!(
        s,
        "<p class=\"note\">{}</p>",
        html::prose(&sample_note(&l.record))
    );
    let mut rows = Vec::new();
    for st in l.studies("ensembles") {
        let f = &st.folder;
        for p in ["ou", "cp"] {
            let n = |k: &str| l.num(f, &format!("/{p}/{k}"));
            rows.push(vec![
                Cell::Num(fmt(st.weight_on_bit_kn, 0)),
                Cell::Text(p.to_uppercase()),
                Cell::Num(fmt(n("samples"), 0)),
                Cell::Num(fmt(n("failed"), 0)),
                Cell::Num(fmt(n("stick_slip_severity_pct/mean"), 2)),
                Cell::Num(fmt(n("stick_slip_severity_pct/std"), 2)),
                Cell::Num(fmt(n("stick_slip_severity_pct/cov_pct"), 2)),
                Cell::Num(format!(
                    "[{}, {}]",
                    fmt(n("stick_slip_severity_pct/quantiles/q025"), 1),
                    fmt(n("stick_slip_severity_pct/quantiles/q975"), 1)
                )),
                Cell::Num(fmt(n("deterministic_stick_slip_severity_pct"), 2)),
                Cell::Num(fmt(n("samples_above_deterministic"), 0)),
                Cell::Num(fmt(n("sample_steps_per_s").map(|v| v / 1e6), 2)),
            ]);
        }
    }
    s.push_str(&table(
        &[
            "WOB (kN)",
            "process",
            "samples",
            "failed",
            "mean S_ss (%)",
            "std (%)",
            "CoV (%)",
            "95 % interval (%)",
            "deterministic S_ss (%)",
            "samples above deterministic",
            "10⁶ sample-steps/s",
        ],
        &rows,
        &[],
    ));
    let env: &[&str] = &["envelopes.parquet"];
    let smp: &[&str] = &["samples.parquet"];
    let one: &[&str] = &["realizations.parquet"];
    for st in l.studies("ensembles") {
        let _ = write!(s, "<h3>WOB = {} kN</h3>", fmt(st.weight_on_bit_kn, 0));
        let mut specs = Vec::new();
        for (p, name, real, env_fig, tob, psd) in [
            ("ou", "OU", "4.20", "4.21, 4.22", "4.24", "4.25"),
            ("cp", "CP", "4.26", "4.27", "4.28", "4.29"),
        ] {
            specs.push(FigureSpec::new(
                format!("realization_{p}"),
                format!(
                    "One realization of the bit speed, {name} process ({}).",
                    figs(real)
                ),
                one,
            ));
            specs.push(FigureSpec::new(
                format!("bit_speed_envelope_{p}"),
                format!(
                    "95 % envelope of the bit speed against the deterministic response, {name} \
                     process ({}).",
                    figs(env_fig)
                ),
                env,
            ));
            specs.push(FigureSpec::new(
                format!("axial_speed_envelope_{p}"),
                format!("95 % envelope of the bit axial speed, {name} process."),
                env,
            ));
            specs.push(FigureSpec::new(
                format!("tob_vs_speed_envelope_{p}"),
                format!(
                    "Stochastic bit–rock interaction: torque on bit against bit speed, median \
                     and 95 % band per speed bin over all samples, with 20 s of the first \
                     sample, {name} process ({}).",
                    figs(tob)
                ),
                &["torque_speed.parquet", "realizations.parquet"],
            ));
            specs.push(FigureSpec::new(
                format!("psd_envelope_{p}"),
                format!(
                    "Mean power spectral density of the bit speed with its envelope, {name} \
                     process ({}).",
                    figs(psd)
                ),
                &["spectra.parquet"],
            ));
        }
        specs.push(FigureSpec::new(
            "convergence",
            "Convergence function conv(n_s) of the ensembles (Eq 4.32, Fig 4.17).",
            smp,
        ));
        s.push_str(&figures(l, st, &specs)?);
    }
    Ok(s)
}

fn ecdf_section(l: &Loaded) -> Result<String> {
    let mut s = String::from(
        "<p>Empirical cumulative distribution of the stick-slip severity of the samples, with the \
         deterministic value (Fig 4.30).</p>",
    );
    for st in l.studies("ensembles") {
        let _ = write!(s, "<h3>WOB = {} kN</h3>", fmt(st.weight_on_bit_kn, 0));
        s.push_str(&figures(
            l,
            st,
            &[FigureSpec::new(
                "severity_ecdf",
                format!(
                    "ECDF of S_ss, OU and CP, WOB = {} kN (Fig 4.30).",
                    fmt(st.weight_on_bit_kn, 0)
                ),
                &["samples.parquet"],
            )],
        )?);
    }
    Ok(s)
}

/// Writes `index.html` into `dir` and returns its path.
pub fn write(dir: &Path, case: &Case, l: &Loaded) -> Result<PathBuf> {
    let mut body = String::from("<h1>drillstring — stick-slip study</h1>\n");
    let contents = [
        overview(l, case),
        model::parameters(case, l),
        modes_section(l)?,
        deterministic_section(l)?,
        map_section(l)?,
        stability_section(l)?,
        mitigation_section(l)?,
        rgd_section(l)?,
        processes_section(l)?,
        ensembles_section(l)?,
        ecdf_section(l)?,
        compare::section(l),
    ];
    for ((id, title), content) in SECTIONS.iter().zip(contents) {
        body.push_str(&section(id, title, &content));
    }
    let page = html::page("drillstring report", &SECTIONS, &body);
    let path = dir.join("index.html");
    atomic_write(&path, page.as_bytes())
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(path)
}

/// The local files a page links to (`href` values that are neither anchors nor URLs).
#[cfg(test)]
pub fn local_links(page: &str) -> Vec<String> {
    page.split("href=\"")
        .skip(1)
        .filter_map(|rest| rest.split('"').next())
        .filter(|h| !h.starts_with('#') && !h.starts_with("data:") && !h.contains("://"))
        .map(|h| h.replace("&amp;", "&"))
        .collect()
}
