//! `drillstring run`: the whole study of Chapters 3 and 4 for one case, in order — modes, the
//! deterministic runs at 65 and 100 kN (and the full-model checks at 100 kN), the deterministic
//! stability map, the OU and CP ensembles at 68 and 100 kN — each in its own folder with the data
//! and figures its subcommand writes, then the HTML report and a short terminal summary.
//!
//! This module owns the order of the study, the folder layout and the sample budget; the work
//! itself is the subcommands' functions, so `run` and the subcommands cannot drift apart.

use crate::commands::map::{self, MapArgs};
use crate::commands::mitigation::{self, MitigationArgs};
use crate::commands::stability::{self, StabilityArgs};
use crate::commands::{mc, modes, rgd_study, simulate};
use crate::input::{BadInput, CaseArgs, LawArg, set_key};
use crate::output::{OutputDir, write_json};
use crate::report::{self, RunRecord, StepRecord, StudyRecord};
use anyhow::{Context, Result};
use clap::Args;
use drillstring::config::Case;
use drillstring::ensemble::BATCH_LANES;
use drillstring::stochastic::SchemeChoice;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::{Instant, SystemTime, UNIX_EPOCH};

/// `drillstring run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    #[command(flatten)]
    pub case: CaseArgs,
    /// Report folder. An existing non-empty folder is kept: the report goes to DIR-<UTC time>
    /// instead, unless --force.
    #[arg(long, value_name = "DIR", default_value = "drillstring-report")]
    pub out: PathBuf,
    /// Write into DIR even if it holds a previous report (the previous report is removed).
    #[arg(long)]
    pub force: bool,
    /// A light smoke-test study: few samples, short stochastic runs, a coarse map.
    #[arg(long)]
    pub quick: bool,
    /// Samples per ensemble (the default is the dissertation's 1000).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(2..))]
    pub samples: Option<u64>,
    /// No progress bars or step messages; only the final summary.
    #[arg(long)]
    pub quiet: bool,
}

/// Examples shown by `--help`.
pub const EXAMPLES: &str = "Examples:
  drillstring run
  drillstring run my_case.toml --out my-report
  drillstring run --samples 200 --out smaller-study
  drillstring run --quick --quiet";

/// The dissertation's sample count per ensemble (§4.3.2), also the default: the four ensembles
/// of 1000 samples × 265 s at Δ = 5·10⁻⁴ s are 2.1·10⁹ sample-steps, about 30 s at the
/// 7–9·10⁷ sample-steps/s of two AVX-512 cores, and the whole default run took 41 s.
pub const DISSERTATION_SAMPLES: u64 = 1000;
/// Samples per ensemble with `--quick`: enough for an envelope and an ECDF to draw.
const QUICK_SAMPLES: u64 = 4;
/// Stochastic window with `--quick`, s: a few stick-slip periods.
const QUICK_STOCHASTIC_DURATION_S: f64 = 30.0;
/// WOB of the deterministic runs of §3.6.3 (Figs 3.19–3.31), kN.
pub const DETERMINISTIC_WOB_KN: [f64; 2] = [65.0, 100.0];
/// WOB of the ensembles of §4.3 (Figs 4.20–4.30), kN.
pub const STOCHASTIC_WOB_KN: [f64; 2] = [68.0, 100.0];

/// Samples per ensemble of the top-drive comparison: 16 ensembles (4 kinds × 2 WOB × OU/CP)
/// at the dissertation's 1000 would triple the study's time; 200 give P(S_ss > 50 %) to ±0.035.
/// The four of the case's own top-drive kind (constant-speed by default) are the first samples
/// of the run's ensembles, which therefore run before the comparison.
const MITIGATION_SAMPLES: u64 = 200;
/// The top drives whose linear onset the stability map draws over the constant-speed map.
const MAP_COMPARED_TOP_DRIVES: &str = "pi,soft-torque,z-torque";
/// WOB and Ω grids (kN, RPM) of the RGD map: 21 deterministic runs (≈ 0.6 s of CPU each, in
/// parallel) and the delayed linear threshold at three speeds (≈ 1.9 s of CPU each, in
/// parallel): 13.2 s of CPU, 7.7 s of wall on two idle cores.
const RGD_MAP: (&str, &str) = ("40:160:7", "60,100,140");
/// The RGD map with `--quick`: four runs and two speeds (a map needs two of each).
const QUICK_RGD_MAP: (&str, &str) = ("60,100", "80,110");

/// The study settings that `--quick` and `--samples` change.
struct Plan {
    samples: u64,
    samples_from: &'static str,
    stochastic_duration: Option<f64>,
    /// WOB and Ω grids of the map (kN, RPM), as `drillstring map` takes them.
    map: (&'static str, &'static str),
    model_checks: bool,
    /// W̄ob grid (kN) of the quasi-static sweeps at the case's Ω; none with `--quick`.
    branch: Option<&'static str>,
    /// Samples per ensemble of the top-drive comparison.
    mitigation_samples: u64,
    /// Speeds (RPM) of the top-drive comparison's Hopf curves.
    mitigation_rpm: &'static str,
    /// WOB and Ω grids of the RGD map.
    rgd_map: (&'static str, &'static str),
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
            // 2 kN steps on either side of the onset (69.7 kN at 95.5 RPM), none within 0.7 kN
            // of it, where 500 s runs have not settled: the jump or the gradual growth shows.
            branch: (!args.quick).then_some("61:79:10"),
            mitigation_samples: samples.min(MITIGATION_SAMPLES),
            mitigation_rpm: if args.quick { "80,110" } else { "40:160:13" },
            rgd_map: if args.quick { QUICK_RGD_MAP } else { RGD_MAP },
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
    /// Runs `step`, which returns its value and how long it computed (s); the rest of its wall
    /// time is recorded as writing.
    fn run<T>(&mut self, name: &str, step: impl FnOnce() -> Result<(T, f64)>) -> Result<T> {
        if !self.quiet {
            eprintln!("[{}/{}] {name}", self.records.len() + 1, self.total);
        }
        let start = Instant::now();
        let (value, compute) = step().with_context(|| format!("step \"{name}\" failed"))?;
        let wall = start.elapsed().as_secs_f64();
        self.records.push(StepRecord {
            name: name.to_string(),
            wall_time_s: wall,
            compute_time_s: compute,
            output_time_s: (wall - compute).max(0.0),
        });
        Ok(value)
    }
}

/// A case table at another WOB, validated.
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

/// "65kN", "67.5kN": a WOB for folder names and flags.
fn kn(wob_kn: f64) -> String {
    format!("{wob_kn}kN")
}

/// The number of steps of a plan: modes, the deterministic runs, the map, the linear
/// stability, the top-drive comparison, the RGD law's study and its map, the ensembles and
/// the report.
fn planned_steps(deterministic_runs: usize) -> usize {
    1 + deterministic_runs + 4 + 1 + STOCHASTIC_WOB_KN.len() + 1
}

/// Samples an ensemble's sample loop runs side by side: lock-step batches of the default
/// scheme, one sample per batch otherwise, `threads` batches at a time.
fn samples_per_round(scheme: &str, threads: usize) -> u64 {
    let width = match SchemeChoice::from_name(scheme) {
        Some(SchemeChoice::ExponentialImplicit) => BATCH_LANES,
        _ => 1,
    };
    (width * threads.max(1)) as u64
}

/// The wall time of this study with `target` samples per ensemble, s, from this run's timings:
/// everything but the ensembles' sample loops as measured, and each sample loop scaled by its
/// number of rounds of samples run side by side (a loop over fewer samples than a round costs
/// one round).
fn full_study_estimate(
    wall_s: f64,
    sample_loops_s: &[f64],
    samples: u64,
    target: u64,
    per_round: u64,
) -> f64 {
    let rounds = |n: u64| n.div_ceil(per_round).max(1) as f64;
    let loops: f64 = sample_loops_s.iter().sum();
    wall_s - loops + loops * rounds(target) / rounds(samples)
}

/// Runs the command.
pub fn run(args: &RunArgs) -> Result<()> {
    let started = Instant::now();
    let started_utc = utc_timestamp(SystemTime::now(), true);
    let table = args.case.table()?;
    let case = Case::from_table(table.clone())?;
    let plan = Plan::new(args);
    let (out_path, moved) = report_dir(&args.out, args.force)?;
    let out = OutputDir::prepare(&out_path, "run", args.force)?;
    // --force over a previous report of this command: its files go, not only those rewritten.
    out.clear()?;
    if let Some(previous) = &moved {
        eprintln!(
            "{} already holds a report; writing this one to {} (use --force to replace it)",
            previous.display(),
            out_path.display()
        );
    }
    // Bars only on an interactive terminal: a piped or logged run gets the summary alone.
    let bars_off = args.quiet || !std::io::stdout().is_terminal();
    let config_flag = args
        .case
        .path()
        .map_or(String::new(), |p| format!(" --config {}", p.display()));
    let regenerate_dir = |folder: &str| out_path.join(folder).display().to_string();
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
        total: planned_steps(deterministic.len()),
        quiet: args.quiet,
    };
    let mut studies = Vec::new();

    let modes_report = steps.run("modes (Table 3.2)", || {
        let start = Instant::now();
        let analysis = modes::analyse(&case)?;
        let compute = start.elapsed().as_secs_f64();
        modes::write_outputs(&out.sub("modes", "modes")?, &case, &analysis)?;
        Ok((analysis.report, compute))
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
            &format!("deterministic run, {model} model, WOB = {wob} kN"),
            || {
                let start = Instant::now();
                let (sim, report) = simulate::run_case(&c, bars_off)?;
                let compute = start.elapsed().as_secs_f64();
                simulate::write_outputs(&out.sub(&folder, "simulate")?, &c, &sim, &report)?;
                Ok(((), compute))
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
        map::write_map(
            &MapArgs {
                compare_top_drives: Some(MAP_COMPARED_TOP_DRIVES.into()),
                ..MapArgs::deterministic(
                    args.case.clone(),
                    LawArg::default(),
                    plan.map,
                    bars_off,
                    out_path.join("map"),
                )
            },
            &out.sub("map", "map")?,
        )
        .map(|compute| ((), compute))
    })?;
    studies.push(StudyRecord {
        folder: "map".into(),
        kind: "map".into(),
        weight_on_bit_kn: None,
        model: None,
        command: format!(
            "drillstring map{config_flag} --wob {map_wob} --rpm {map_rpm} \
             --compare-top-drives {MAP_COMPARED_TOP_DRIVES} --out {}",
            regenerate_dir("map")
        ),
    });

    steps.run("linear stability (Hopf curve, sweeps)", || {
        stability::write_stability(
            &StabilityArgs {
                case: args.case.clone(),
                law: LawArg::default(),
                rpm: stability::DEFAULT_RPM.into(),
                wob: plan.branch.map(Into::into),
                model: None,
                top_drive: Default::default(),
                branch: plan.branch.is_some(),
                duration: 500.0,
                window: 100.0,
                json: bars_off,
                out: None,
                force: false,
            },
            &out.sub("stability", "stability")?,
        )
        .map(|compute| ((), compute))
    })?;
    studies.push(StudyRecord {
        folder: "stability".into(),
        kind: "stability".into(),
        weight_on_bit_kn: None,
        model: None,
        command: match plan.branch {
            Some(w) => format!(
                "drillstring stability{config_flag} --branch --wob {w} --out {}",
                regenerate_dir("stability")
            ),
            None => format!(
                "drillstring stability{config_flag} --out {}",
                regenerate_dir("stability")
            ),
        },
    });

    let duration_flag = plan
        .stochastic_duration
        .map_or(String::new(), |d| format!(" --duration {d}s"));
    let mut sample_loops = Vec::new();
    // The Tucker–Wang ensembles at the case's W̄ob: the RGD study compares its own ensembles
    // with their samples on the same Brownian paths.
    let mut tucker_wang = None;
    // The top-drive comparison's cells of the ensembles' first samples: its cells of the case's
    // own top-drive kind at these W̄ob are these samples, taken instead of recomputed.
    let mut known = Vec::with_capacity(2 * STOCHASTIC_WOB_KN.len());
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
        let (loops, severities) = steps.run(
            &format!(
                "ensembles OU and CP, WOB = {wob} kN, {} samples each",
                plan.samples
            ),
            || {
                let start = Instant::now();
                let mut ensembles = Vec::new();
                for (key, settings) in mc::selected_processes(&c, "both")? {
                    let e = mc::run_ensemble(&c, key, &settings, bars_off)?;
                    if let Some(first) = mc::first_samples(&e, plan.mitigation_samples) {
                        known.push(mitigation::KnownCell::of(&c, key, first));
                    }
                    ensembles.push(e);
                }
                let compute = start.elapsed().as_secs_f64();
                mc::write_outputs(&out.sub(&folder, "mc")?, &ensembles, compute)?;
                let loops = ensembles
                    .iter()
                    .map(|e| e.summary.sample_loop_wall_time_s)
                    .collect::<Vec<f64>>();
                let severities = (wob * 1e3 == case.operation.weight_on_bit).then(|| {
                    ensembles
                        .iter()
                        .map(rgd_study::Severities::of)
                        .collect::<Vec<_>>()
                });
                Ok(((loops, severities), compute))
            },
        )?;
        sample_loops.extend(loops);
        tucker_wang = tucker_wang.or(severities);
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

    let mitigation_wob = STOCHASTIC_WOB_KN.map(|w| w.to_string()).join(",");
    steps.run("top-drive controllers (mitigation)", || {
        mitigation::execute(
            &MitigationArgs {
                case: args.case.clone(),
                wob: mitigation_wob.clone(),
                kinds: mitigation::ALL_KINDS.into(),
                samples: plan.mitigation_samples,
                duration: plan.stochastic_duration.map(|d| format!("{d}")),
                rpm: plan.mitigation_rpm.into(),
                quiet: bars_off,
                json: false,
                out: None,
                force: false,
            },
            Some(&out.sub("mitigation", "mitigation")?),
            &known,
        )
        .map(|(_, compute)| ((), compute))
    })?;
    studies.push(StudyRecord {
        folder: "mitigation".into(),
        kind: "mitigation".into(),
        weight_on_bit_kn: None,
        model: None,
        command: format!(
            "drillstring mitigation{config_flag} --wob {mitigation_wob} --samples {}{duration_flag} \
             --rpm {} --out {}",
            plan.mitigation_samples,
            plan.mitigation_rpm,
            regenerate_dir("mitigation")
        ),
    });

    let rgd_plan = rgd_study::EnsemblePlan {
        samples: plan.samples.min(rgd_study::ENSEMBLE_SAMPLES),
        duration: plan.stochastic_duration,
    };
    steps.run(
        "RGD law beside Tucker–Wang, and the Richard–Germay–Detournay 2-DOF model",
        || {
            rgd_study::execute(
                &table,
                &out.sub("rgd", "run")?,
                bars_off,
                rgd_plan,
                tucker_wang.as_deref(),
            )
            .map(|compute| ((), compute))
        },
    )?;
    studies.push(StudyRecord {
        folder: "rgd".into(),
        kind: "rgd".into(),
        weight_on_bit_kn: Some(case.operation.weight_on_bit / 1e3),
        model: None,
        // A step of the study, not a command of its own: the whole run regenerates it.
        command: format!("drillstring run{config_flag}"),
    });
    steps.run("stability map under the RGD law", || {
        let law = LawArg {
            law: Some("rgd".into()),
        };
        map::write_map(
            &MapArgs::deterministic(
                args.case.clone(),
                law,
                plan.rgd_map,
                bars_off,
                out_path.join("rgd-map"),
            ),
            &out.sub("rgd-map", "map")?,
        )
        .map(|compute| ((), compute))
    })?;
    let (rgd_wob, rgd_rpm) = plan.rgd_map;
    studies.push(StudyRecord {
        folder: "rgd-map".into(),
        kind: "rgd-map".into(),
        weight_on_bit_kn: None,
        model: None,
        command: format!(
            "drillstring map{config_flag} --law rgd --wob {rgd_wob} --rpm {rgd_rpm} --out {}",
            regenerate_dir("rgd-map")
        ),
    });

    let wall = started.elapsed().as_secs_f64();
    // Only a run of the whole study at fewer samples can be scaled up; a quick run has another
    // map, shorter runs and no full-model checks.
    let estimate = (!args.quick && plan.samples < DISSERTATION_SAMPLES).then(|| {
        full_study_estimate(
            wall,
            &sample_loops,
            plan.samples,
            DISSERTATION_SAMPLES,
            samples_per_round(&case.stochastic.scheme, rayon::current_num_threads()),
        )
    });
    let mut record = RunRecord {
        status: "complete".into(),
        version: env!("CARGO_PKG_VERSION").into(),
        case_file: args.case.path().map(|p| p.display().to_string()),
        started_utc,
        quick: args.quick,
        samples: plan.samples,
        samples_from: plan.samples_from.into(),
        stochastic_duration_s: plan.stochastic_duration.unwrap_or(case.stochastic.duration),
        dissertation_samples: DISSERTATION_SAMPLES,
        full_study_estimate_s: estimate,
        studies,
        steps: Vec::new(),
        wall_time_s: wall,
        threads: rayon::current_num_threads(),
    };
    record.steps = steps.records.clone();
    let (loaded, index) = steps.run("HTML report", || {
        write_json(&out.join("run.json"), &record)?;
        let loaded = report::Loaded::load(out.path(), record.clone())?;
        let index = report::write(out.path(), &case, &loaded)?;
        Ok(((loaded, index), 0.0))
    })?;
    // run.json, complete: every step with the report's, and the whole wall time.
    record.steps = steps.records.clone();
    record.wall_time_s = started.elapsed().as_secs_f64();
    write_json(&out.join("run.json"), &record)?;
    out.claim_contents()?;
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
        "WOB", "deterministic", "OU mean ± std", "CP mean ± std"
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
            case: CaseArgs::default(),
            out: out.to_path_buf(),
            force: false,
            quick: true,
            samples: None,
            quiet: true,
        }
    }

    #[test]
    fn the_full_study_estimate_scales_sample_loops_by_rounds_of_lanes() {
        // Two ensembles of 16 samples, 2 s of sample loop each, in a 10 s run; 32 samples run
        // side by side (16 lanes × 2 threads): 1000 samples are 32 rounds of one.
        let per_round = samples_per_round("exponential-implicit", 2);
        assert_eq!(per_round, 32);
        let estimate = full_study_estimate(10.0, &[2.0, 2.0], 16, 1000, per_round);
        assert!((estimate - (6.0 + 4.0 * 32.0)).abs() < 1e-12, "{estimate}");
        // One sample per round with a scalar scheme: linear in the samples.
        let per_round = samples_per_round("modified-heun", 1);
        let estimate = full_study_estimate(10.0, &[2.0], 100, 1000, per_round);
        assert!((estimate - (8.0 + 20.0)).abs() < 1e-12, "{estimate}");
    }

    /// The whole study at full length (the map, the full-model checks, 250 s ensembles) with
    /// one lock-step batch per ensemble instead of 1000 samples: every figure draws as much
    /// data as in the default run (whose report is the same size to within 1 %), in a fraction
    /// of its time.
    #[test]
    fn the_full_length_report_fits_in_2_mb() {
        let out = temp_dir("run-size");
        run(&RunArgs {
            samples: Some(BATCH_LANES as u64),
            quick: false,
            ..quick_args(&out)
        })
        .expect("run");
        let bytes = std::fs::metadata(out.join("index.html"))
            .expect("index.html")
            .len();
        assert!(bytes <= 2_000_000, "the report is {bytes} bytes");
        // The RGD ensembles at full length: 16 samples × 250 s per process, none lost.
        let rgd = rgd_ensembles(&out);
        assert_eq!(rgd["samples"], rgd_study::ENSEMBLE_SAMPLES);
        assert_eq!(rgd["duration_s"], 250.0);
        for p in rgd["processes"].as_array().expect("processes") {
            assert_eq!(p["rgd"]["samples"], rgd_study::ENSEMBLE_SAMPLES, "{p}");
            assert_eq!(p["rgd"]["lost"], 0, "{p}");
        }
        let _ = std::fs::remove_dir_all(&out);
    }

    /// The `ensembles` of the RGD study's summary.json in the report `out`.
    fn rgd_ensembles(out: &Path) -> serde_json::Value {
        let text = std::fs::read_to_string(out.join("rgd").join("summary.json")).expect("rgd");
        let summary: serde_json::Value = serde_json::from_str(&text).expect("JSON");
        summary["ensembles"].clone()
    }

    /// The RGD study's stochastic comparison: its RGD ensembles lost no sample and have finite
    /// statistics, and its Tucker–Wang side is the run's own ensemble at the case's W̄ob (the
    /// same samples, so the same mean and P(S_ss > 50 %)), with the ECDF figure in the report.
    fn check_rgd_ensembles(out: &Path, html: &str) {
        let rgd = rgd_ensembles(out);
        assert_eq!(rgd["samples"], QUICK_SAMPLES);
        assert_eq!(rgd["duration_s"], QUICK_STOCHASTIC_DURATION_S);
        assert_eq!(rgd["tucker_wang_source"], "the run's ensembles at this WOB");
        let text = std::fs::read_to_string(out.join("ensembles-100kN").join("summary.json"))
            .expect("ensembles");
        let tw: serde_json::Value = serde_json::from_str(&text).expect("JSON");
        let processes = rgd["processes"].as_array().expect("processes");
        assert_eq!(processes.len(), 2);
        for p in processes {
            let key = p["process"].as_str().expect("process");
            let stats = &p["rgd"];
            assert_eq!(stats["lost"], 0, "{p}");
            for field in ["mean_pct", "std_pct", "p_severe", "deterministic_pct"] {
                assert!(
                    stats[field].as_f64().is_some_and(f64::is_finite),
                    "{field}: {p}"
                );
            }
            assert!((0.0..=1.0).contains(&stats["p_severe"].as_f64().expect("P")));
            let mean = p["tucker_wang"]["mean_pct"].as_f64().expect("mean");
            let whole = tw[key]["stick_slip_severity_pct"]["mean"]
                .as_f64()
                .expect("mean");
            assert!(
                (mean - whole).abs() <= 1e-9 * whole,
                "{key}: {mean} vs {whole}"
            );
            assert_eq!(
                p["tucker_wang"]["deterministic_pct"],
                tw[key]["deterministic_stick_slip_severity_pct"]
            );
            // All the ensemble's samples are the paired ones: no separate whole-ensemble entry.
            assert!(p.get("tucker_wang_ensemble").is_none());
        }
        assert!(
            html.contains("rgd/rgd_severity_ecdf.png"),
            "no RGD S_ss figure"
        );
        assert!(
            html.contains("4 samples × 30 s per process"),
            "no ensemble size"
        );
    }

    /// The top-drive comparison's constant-speed cells (the default case's top drive) are the run's
    /// ensembles at the same W̄ob (a quick run's comparison has their sample count): their
    /// means are the ensembles' means, and the report says they were not recomputed. The other
    /// kinds' ensembles ran in the comparison.
    fn check_shared_mitigation(out: &Path, html: &str) {
        let text = std::fs::read_to_string(out.join("mitigation").join("summary.json"))
            .expect("mitigation");
        let summary: serde_json::Value = serde_json::from_str(&text).expect("JSON");
        let rows = summary["rows"].as_array().expect("rows");
        assert_eq!(rows.len(), 4 * STOCHASTIC_WOB_KN.len());
        for row in rows {
            let shared = row["kind"] == "constant-speed";
            for cell in row["ensembles"].as_array().expect("ensembles") {
                let source = if shared {
                    mitigation::SHARED
                } else {
                    mitigation::RUN_HERE
                };
                assert_eq!(cell["source"], source, "{row}");
                if !shared {
                    continue;
                }
                let wob = row["wob_kn"].as_f64().expect("WOB");
                let folder = out.join(format!("ensembles-{}", kn(wob)));
                let text = std::fs::read_to_string(folder.join("summary.json")).expect("mc");
                let mc: serde_json::Value = serde_json::from_str(&text).expect("JSON");
                let key = cell["process"].as_str().expect("process");
                assert_eq!(cell["samples"], QUICK_SAMPLES);
                assert_eq!(
                    cell["mean_pct"], mc[key]["stick_slip_severity_pct"]["mean"],
                    "{row}"
                );
            }
        }
        assert!(
            html.contains("the constant-speed ensembles are the first samples of this run"),
            "no note on the shared ensembles"
        );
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
        check_rgd_ensembles(&out, &html);
        check_shared_mitigation(&out, &html);
        // The RGD map, with the delayed linear onset at each of its speeds.
        let text = std::fs::read_to_string(out.join("rgd-map").join("summary.json")).expect("map");
        let map: serde_json::Value = serde_json::from_str(&text).expect("JSON");
        assert_eq!(map["status"], "complete");
        assert_eq!(map["points"], 4);
        for onset in map["linear_threshold_kn"].as_array().expect("onsets") {
            let onset = onset.as_f64().expect("an onset");
            assert!(onset.is_finite() && onset > 0.0, "{onset}");
        }
        assert!(html.contains("rgd-map/stability_map.png"), "no RGD map");
        // Every study folder is complete, the modes too, and every step was counted.
        let json = |p: PathBuf| -> serde_json::Value {
            serde_json::from_str(&std::fs::read_to_string(&p).expect("JSON file")).expect("JSON")
        };
        let record = json(out.join("run.json"));
        let studies = record["studies"].as_array().expect("studies");
        for study in studies {
            let folder = study["folder"].as_str().expect("folder");
            let summary = json(out.join(folder).join("summary.json"));
            assert_eq!(summary["status"], "complete", "{folder}");
        }
        let steps = record["steps"].as_array().expect("steps");
        assert_eq!(steps.len(), planned_steps(DETERMINISTIC_WOB_KN.len()));
        // Each step's wall time splits into computing and writing; every study writes files.
        for step in steps {
            let time = |key: &str| step[key].as_f64().expect("a step time");
            let (compute, output) = (time("compute_time_s"), time("output_time_s"));
            assert!(compute >= 0.0 && output > 0.0, "{step}");
            assert!(
                (compute + output - time("wall_time_s")).abs() < 1e-9,
                "{step}"
            );
        }
        assert_eq!(
            steps.last().and_then(|s| s["name"].as_str()),
            Some("HTML report")
        );
        // A quick run is a smoke test: no estimate from its timings, no advice to pass the
        // default sample count.
        assert!(record["full_study_estimate_s"].is_null());
        assert!(html.contains("A smoke test"), "the quick note is missing");
        assert!(!html.contains("--samples 1000"), "advises the default");
        // The bar of W̄ob would be set over the "o" (U+0304 combining macron).
        assert!(
            !html.contains('\u{304}'),
            "a combining macron in the report"
        );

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
