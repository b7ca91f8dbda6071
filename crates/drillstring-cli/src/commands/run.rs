//! `drillstring run`: the whole study of Chapters 3 and 4 for one case, in order — modes, the
//! deterministic runs at 65 and 100 kN (and the full-model checks at 100 kN), the deterministic
//! stability map, the OU and CP ensembles at 68 and 100 kN — each in its own folder with the data
//! and figures its subcommand writes, then the HTML report and a short terminal summary.
//!
//! This module owns the order of the study, the folder layout and the sample budget; the work
//! itself is the subcommands' functions, so `run` and the subcommands cannot drift apart.

use crate::args::CaseArgs;
use crate::args::{BadInput, RunArgs, case_table, set_key};
use crate::commands::map::{MapArgs, write_map};
use crate::commands::{mc, modes, simulate};
use crate::output::{ensure_dir, write_json};
use crate::report;
use anyhow::{Context, Result};
use drillstring::config::Case;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::{Instant, SystemTime, UNIX_EPOCH};

/// The dissertation's sample count per ensemble (§4.3.2), also the default: the four ensembles
/// of 1000 samples × 265 s at Δ = 5·10⁻⁴ s are 2.1·10⁹ sample-steps, about 30 s at the
/// 7–9·10⁷ sample-steps/s of two AVX-512 cores, and the whole default run took 41 s.
pub const DISSERTATION_SAMPLES: u64 = 1000;
/// Samples per ensemble with `--quick`: enough for an envelope and an ECDF to draw.
const QUICK_SAMPLES: u64 = 4;
/// Stochastic window with `--quick`, s: a few stick-slip periods.
const QUICK_STOCHASTIC_DURATION_S: f64 = 30.0;
/// W̄ob of the deterministic runs of §3.6.3 (Figs 3.19–3.31), kN.
pub const DETERMINISTIC_WOB_KN: [f64; 2] = [65.0, 100.0];
/// W̄ob of the ensembles of §4.3 (Figs 4.20–4.30), kN.
pub const STOCHASTIC_WOB_KN: [f64; 2] = [68.0, 100.0];

/// One folder of the report and how to regenerate it.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct StudyRecord {
    /// Folder relative to the report.
    pub folder: String,
    /// "modes", "deterministic", "map" or "ensembles".
    pub kind: String,
    /// W̄ob of the study, kN (none for modes and the map).
    pub weight_on_bit_kn: Option<f64>,
    /// "reduced", "full" or "full + K_g" for deterministic runs.
    pub model: Option<String>,
    /// The command that regenerates the folder's data and figures.
    pub command: String,
}

/// One step of the run and its wall time.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct StepRecord {
    /// What the step did.
    pub name: String,
    /// Wall time, s.
    pub wall_time_s: f64,
}

/// What `run.json` holds: how the report was made.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct RunRecord {
    /// "complete" once every study was written.
    pub status: String,
    /// drillstring version.
    pub version: String,
    /// The case file, or none for the default case.
    pub case_file: Option<String>,
    /// Start of the run, UTC, ISO 8601.
    pub started_utc: String,
    /// Whether `--quick` shortened the study.
    pub quick: bool,
    /// Samples per ensemble.
    pub samples: u64,
    /// Where the sample count came from: "default", "--samples" or "--quick".
    pub samples_from: String,
    /// The dissertation's sample count per ensemble.
    pub dissertation_samples: u64,
    /// Estimated wall time of the same study with the dissertation's sample count on this
    /// machine, s, from this run's own timings.
    pub full_study_estimate_s: f64,
    /// The studies, in order.
    pub studies: Vec<StudyRecord>,
    /// Steps with their wall times.
    pub steps: Vec<StepRecord>,
    /// Wall time of the whole run, s.
    pub wall_time_s: f64,
    /// Threads of the parallel steps.
    pub threads: usize,
}

/// The study settings that `--quick` and `--samples` change.
struct Plan {
    samples: u64,
    samples_from: &'static str,
    stochastic_duration: Option<f64>,
    /// W̄ob and Ω grids of the map (kN, RPM), as `drillstring map` takes them.
    map: (&'static str, &'static str),
    model_checks: bool,
}

impl Plan {
    fn new(args: &RunArgs) -> Plan {
        let (samples, samples_from) = match (args.samples, args.quick) {
            (Some(n), _) => (n, "--samples"),
            (None, true) => (QUICK_SAMPLES, "--quick"),
            (None, false) => (DISSERTATION_SAMPLES, "default"),
        };
        let map = if args.quick {
            ("60:80:3", "80,110")
        } else {
            // 2.5 kN steps resolve the onset the dissertation places between 68 and 70 kN.
            ("55:100:19", "70:130:5")
        };
        Plan {
            samples,
            samples_from,
            stochastic_duration: args.quick.then_some(QUICK_STOCHASTIC_DURATION_S),
            map,
            model_checks: !args.quick,
        }
    }
}

/// Steps with wall times and a one-line message each (on stderr, so the summary on stdout
/// stays clean).
struct Steps {
    records: Vec<StepRecord>,
    total: usize,
    quiet: bool,
}

impl Steps {
    fn run<T>(&mut self, name: &str, step: impl FnOnce() -> Result<T>) -> Result<T> {
        if !self.quiet {
            eprintln!("[{}/{}] {name}", self.records.len() + 1, self.total);
        }
        let start = Instant::now();
        let value = step().with_context(|| format!("step \"{name}\" failed"))?;
        self.records.push(StepRecord {
            name: name.to_string(),
            wall_time_s: start.elapsed().as_secs_f64(),
        });
        Ok(value)
    }
}

/// A case table at another W̄ob, validated.
fn case_at(table: &toml::Table, wob_kn: f64, edit: impl FnOnce(&mut toml::Table)) -> Result<Case> {
    let mut t = table.clone();
    set_key(
        &mut t,
        "operation",
        "weight_on_bit",
        toml::Value::Float(wob_kn * 1e3),
    );
    edit(&mut t);
    Ok(Case::from_table(t)?)
}

/// "65kN", "67.5kN": a W̄ob for folder names and flags.
fn kn(wob_kn: f64) -> String {
    format!("{wob_kn}kN")
}

/// Runs the command.
pub fn run(args: &RunArgs) -> Result<()> {
    let started = Instant::now();
    let started_utc = utc_timestamp(SystemTime::now(), true);
    let table = case_table(args.case.as_deref())?;
    let case = Case::from_table(table.clone())?;
    let plan = Plan::new(args);
    let (out, moved) = report_dir(&args.out, args.force)?;
    ensure_dir(&out)?;
    if let Some(previous) = &moved {
        eprintln!(
            "{} already holds a report; writing this one to {} (use --force to replace it)",
            previous.display(),
            out.display()
        );
    }
    // Bars only on an interactive terminal: a piped or logged run gets the summary alone.
    let bars_off = args.quiet || !std::io::stdout().is_terminal();
    let config_flag = args
        .case
        .as_ref()
        .map_or(String::new(), |p| format!(" --config {}", p.display()));
    let regenerate_dir = |folder: &str| out.join(folder).display().to_string();
    let deterministic: Vec<(f64, &str, &str)> = DETERMINISTIC_WOB_KN
        .iter()
        .map(|&w| (w, "reduced", ""))
        .chain(
            plan.model_checks
                .then_some([
                    (100.0, "full", " --model full"),
                    (100.0, "full + K_g", " --nonlinear"),
                ])
                .into_iter()
                .flatten(),
        )
        .collect();
    let mut steps = Steps {
        records: Vec::new(),
        total: 1 + deterministic.len() + 1 + STOCHASTIC_WOB_KN.len() + 1,
        quiet: args.quiet,
    };
    let mut studies = Vec::new();

    let modes_report = steps.run("modes (Table 3.2)", || {
        let (fe, constrained, modal, report) = modes::analyse(&case)?;
        let dir = out.join("modes");
        ensure_dir(&dir)?;
        modes::write_data(&case, &fe, &constrained, &modal, &dir)?;
        write_json(&dir.join("summary.json"), &report)?;
        Ok(report)
    })?;
    studies.push(StudyRecord {
        folder: "modes".into(),
        kind: "modes".into(),
        weight_on_bit_kn: None,
        model: None,
        command: format!(
            "drillstring modes{config_flag} --out {}",
            regenerate_dir("modes")
        ),
    });

    for &(wob, model, flags) in &deterministic {
        let folder = match model {
            "reduced" => format!("deterministic-{}", kn(wob)),
            "full" => format!("deterministic-{}-full", kn(wob)),
            _ => format!("deterministic-{}-full-kg", kn(wob)),
        };
        let c = case_at(&table, wob, |t| {
            if model != "reduced" {
                set_key(t, "model", "kind", toml::Value::String("full".into()));
            }
            if model == "full + K_g" {
                set_key(
                    t,
                    "model",
                    "geometric_stiffness",
                    toml::Value::Boolean(true),
                );
            }
        })?;
        steps.run(
            &format!("deterministic run, {model} model, W̄ob = {wob} kN"),
            || {
                let (sim, report) = simulate::run_case(&c, bars_off)?;
                simulate::write_outputs(&out.join(&folder), &c, &sim, &report)
            },
        )?;
        studies.push(StudyRecord {
            command: format!(
                "drillstring simulate{config_flag} --wob {}{flags} --out {}",
                kn(wob),
                regenerate_dir(&folder)
            ),
            folder,
            kind: "deterministic".into(),
            weight_on_bit_kn: Some(wob),
            model: Some(model.into()),
        });
    }

    let (map_wob, map_rpm) = plan.map;
    steps.run("stability map (Fig 3.32)", || {
        write_map(&MapArgs {
            case: CaseArgs {
                config: args.case.clone(),
            },
            wob: map_wob.into(),
            rpm: map_rpm.into(),
            samples: None,
            process: None,
            seed: None,
            quiet: bars_off,
            out: out.join("map"),
        })
    })?;
    studies.push(StudyRecord {
        folder: "map".into(),
        kind: "map".into(),
        weight_on_bit_kn: None,
        model: None,
        command: format!(
            "drillstring map{config_flag} --wob {map_wob} --rpm {map_rpm} --out {}",
            regenerate_dir("map")
        ),
    });

    let mut ensembles_wall = 0.0;
    for &wob in &STOCHASTIC_WOB_KN {
        let folder = format!("ensembles-{}", kn(wob));
        let c = case_at(&table, wob, |t| {
            set_key(
                t,
                "stochastic",
                "samples",
                toml::Value::Integer(i64::try_from(plan.samples).unwrap_or(i64::MAX)),
            );
            if let Some(d) = plan.stochastic_duration {
                set_key(t, "stochastic", "duration", toml::Value::Float(d));
            }
        })?;
        let start = Instant::now();
        steps.run(
            &format!(
                "ensembles OU and CP, W̄ob = {wob} kN, {} samples each",
                plan.samples
            ),
            || {
                let mut ensembles = Vec::new();
                for (key, settings) in mc::selected_processes(&c, "both")? {
                    ensembles.push(mc::run_ensemble(&c, key, &settings, bars_off)?);
                }
                mc::write_outputs(&out.join(&folder), &ensembles)
            },
        )?;
        ensembles_wall += start.elapsed().as_secs_f64();
        let duration_flag = plan
            .stochastic_duration
            .map_or(String::new(), |d| format!(" --duration {d}s"));
        studies.push(StudyRecord {
            command: format!(
                "drillstring mc{config_flag} --wob {} --samples {}{duration_flag} --out {}",
                kn(wob),
                plan.samples,
                regenerate_dir(&folder)
            ),
            folder,
            kind: "ensembles".into(),
            weight_on_bit_kn: Some(wob),
            model: None,
        });
    }

    let full_stochastic = case.stochastic.presimulation + case.stochastic.duration;
    let this_stochastic = case.stochastic.presimulation
        + plan.stochastic_duration.unwrap_or(case.stochastic.duration);
    let other_wall = started.elapsed().as_secs_f64() - ensembles_wall;
    let mut record = RunRecord {
        status: "complete".into(),
        version: env!("CARGO_PKG_VERSION").into(),
        case_file: args.case.as_ref().map(|p| p.display().to_string()),
        started_utc,
        quick: args.quick,
        samples: plan.samples,
        samples_from: plan.samples_from.into(),
        dissertation_samples: DISSERTATION_SAMPLES,
        full_study_estimate_s: other_wall
            + ensembles_wall
                * (DISSERTATION_SAMPLES as f64 / plan.samples as f64)
                * (full_stochastic / this_stochastic),
        studies,
        steps: Vec::new(),
        wall_time_s: 0.0,
        threads: rayon::current_num_threads(),
    };
    record.steps = steps.records;
    record.wall_time_s = started.elapsed().as_secs_f64();
    write_json(&out.join("run.json"), &record)?;
    let loaded = report::Loaded::load(&out, record)?;
    let index = report::write(&out, &case, &loaded)?;
    print_summary(&loaded, &modes_report, &index, moved.is_some());
    Ok(())
}

/// The terminal summary: the mode table, S_ss deterministic vs stochastic, where the report is.
fn print_summary(loaded: &report::Loaded, modes: &modes::ModesReport, index: &Path, moved: bool) {
    modes::print_table(modes);
    println!();
    println!(
        "Stick-slip severity S_ss (%) over the stochastic window, Ω = {:.1} RPM",
        loaded.top_speed_rpm()
    );
    println!(
        "{:>10}  {:>13}  {:>18}  {:>18}",
        "W̄ob", "deterministic", "OU mean ± std", "CP mean ± std"
    );
    let cell =
        |v: Option<(f64, f64)>| v.map_or("—".to_string(), |(m, s)| format!("{m:.1} ± {s:.1}"));
    for row in report::severity_rows(loaded) {
        println!(
            "{:>7} kN  {:>13}  {:>18}  {:>18}",
            row.weight_on_bit_kn,
            row.deterministic
                .map_or("—".to_string(), |d| format!("{d:.1}")),
            cell(row.ou),
            cell(row.cp)
        );
    }
    println!();
    println!("{}", report::sample_note(&loaded.record));
    println!(
        "Report{}: {}  ({:.1} s)",
        if moved {
            " (in a new folder, the previous report is kept)"
        } else {
            ""
        },
        index.display(),
        loaded.record.wall_time_s
    );
}

/// The folder to write into: `out` unless it holds files and `force` is off, then a new
/// `out-YYYYmmdd-HHMMSS` beside it. Returns the folder and, when moved, the occupied one.
fn report_dir(out: &Path, force: bool) -> Result<(PathBuf, Option<PathBuf>)> {
    if out.exists() && !out.is_dir() {
        return Err(BadInput(format!(
            "--out {}: exists and is not a folder",
            out.display()
        ))
        .into());
    }
    let occupied = out.is_dir()
        && std::fs::read_dir(out)
            .with_context(|| format!("cannot read folder {}", out.display()))?
            .next()
            .is_some();
    if !occupied || force {
        return Ok((out.to_path_buf(), None));
    }
    let stamp = utc_timestamp(SystemTime::now(), false);
    let name = out.file_name().map_or("drillstring-report".into(), |n| {
        n.to_string_lossy().into_owned()
    });
    let parent = out.parent().unwrap_or(Path::new(""));
    let mut candidate = parent.join(format!("{name}-{stamp}"));
    // Two runs within one second get -2, -3, … rather than sharing a folder.
    let mut k = 2;
    while candidate.exists() {
        candidate = parent.join(format!("{name}-{stamp}-{k}"));
        k += 1;
    }
    Ok((candidate, Some(out.to_path_buf())))
}

/// A UTC time as `2024-05-01T12:34:56Z` (`iso`) or `20240501-123456` (for folder names), from
/// the civil-from-days algorithm of H. Hinnant (std has no calendar).
fn utc_timestamp(time: SystemTime, iso: bool) -> String {
    let secs = time.duration_since(UNIX_EPOCH).map_or(0, |d| d.as_secs());
    let (days, rem) = ((secs / 86_400) as i64, secs % 86_400);
    let (hh, mm, ss) = (rem / 3600, rem % 3600 / 60, rem % 60);
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    if iso {
        format!("{y:04}-{m:02}-{d:02}T{hh:02}:{mm:02}:{ss:02}Z")
    } else {
        format!("{y:04}{m:02}{d:02}-{hh:02}{mm:02}{ss:02}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::temp_dir;
    use std::time::Duration;

    fn quick_args(out: &Path) -> RunArgs {
        RunArgs {
            case: None,
            out: out.to_path_buf(),
            force: false,
            quick: true,
            samples: None,
            quiet: true,
        }
    }

    #[test]
    fn timestamps_are_utc_calendar_dates() {
        let t = UNIX_EPOCH + Duration::from_secs(951_782_400 + 3_723); // 2000-02-29 01:02:03
        assert_eq!(utc_timestamp(t, true), "2000-02-29T01:02:03Z");
        assert_eq!(utc_timestamp(t, false), "20000229-010203");
        assert_eq!(utc_timestamp(UNIX_EPOCH, true), "1970-01-01T00:00:00Z");
    }

    /// One quick study exercises the whole pipeline: every section is filled, every local link
    /// resolves, and a second run into the same folder leaves the first report alone.
    #[test]
    fn quick_run_writes_a_complete_report_and_keeps_it() {
        let out = temp_dir("run");
        run(&quick_args(&out)).expect("quick run");
        let index = out.join("index.html");
        let html = std::fs::read_to_string(&index).expect("index.html");
        for id in report::SECTION_IDS {
            assert!(
                html.contains(&format!("id=\"{id}\"")),
                "section {id} missing"
            );
        }
        assert!(
            !html.contains("missing in"),
            "a number was not found in its summary.json"
        );
        for target in report::local_links(&html) {
            assert!(out.join(&target).is_file(), "link to missing file {target}");
        }
        assert!(html.contains("<svg"), "no embedded figure");

        let first = std::fs::metadata(&index)
            .and_then(|m| m.modified())
            .expect("mtime");
        run(&quick_args(&out)).expect("second quick run");
        let after = std::fs::metadata(&index)
            .and_then(|m| m.modified())
            .expect("mtime");
        assert_eq!(first, after, "the first report was overwritten");
        let parent = out.parent().expect("temp parent");
        let name = out
            .file_name()
            .expect("name")
            .to_string_lossy()
            .into_owned();
        let moved: Vec<PathBuf> = std::fs::read_dir(parent)
            .expect("list temp")
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| {
                p.file_name()
                    .is_some_and(|n| n.to_string_lossy().starts_with(&format!("{name}-")))
            })
            .collect();
        assert_eq!(moved.len(), 1, "expected one timestamped folder: {moved:?}");
        assert!(moved[0].join("index.html").is_file());
        let _ = std::fs::remove_dir_all(&out);
        let _ = std::fs::remove_dir_all(&moved[0]);
    }
}
