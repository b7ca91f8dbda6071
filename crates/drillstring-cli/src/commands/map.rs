//! `drillstring map`: stick-slip severity over a WOB × Ω grid — deterministic stability maps
//! (Figs 3.32/3.33) or, with `--samples`, an ensemble at every point (Fig 4.31).

use crate::commands::grid_runner::{
    Absent, DETERMINISTIC_SCALARS, GridRun, STOCHASTIC_SCALARS, Schedule, deterministic_outcome,
    missing_ranges, run_grid, run_grid_shard, run_sample_shard, stochastic_outcome,
};
use crate::commands::mitigation;
use crate::figures;
use crate::input::{BadInput, CaseArgs, LawArg, positive_grid_flag, set_key};
use crate::outcome::Outcome;
use crate::output::{OutputDir, SUMMARY, write_json};
use crate::table::Table;
use anyhow::Result;
use clap::Args;
use drillstring::study::{
    Axis, Combination, SEVERE_STICK_SLIP_PCT, STICK_SLIP_ONSET_PCT, Study, first_reaching,
    level_crossing,
};
use std::f64::consts::PI;
use std::path::{Path, PathBuf};

/// `drillstring map`.
#[derive(Debug, Args)]
pub struct MapArgs {
    #[command(flatten)]
    pub case: CaseArgs,
    #[command(flatten)]
    pub law: LawArg,
    /// WOB grid in kN: start:end:count (inclusive ends) or a list, e.g. 60:120:13 or 60,70,80.
    #[arg(long, value_name = "GRID", default_value = "60:120:13")]
    pub wob: String,
    /// Ω grid in RPM, written like --wob.
    #[arg(long, value_name = "GRID", default_value = "60:140:9")]
    pub rpm: String,
    /// Samples per point: makes a stochastic map (an ensemble at every point).
    #[arg(long, value_name = "N")]
    pub samples: Option<u64>,
    /// Process of a stochastic map: ou (default), cp or both.
    #[arg(long, value_name = "NAME")]
    pub process: Option<String>,
    /// Seed of a stochastic map (sample i depends only on (seed, i)).
    #[arg(long, value_name = "S")]
    pub seed: Option<u64>,
    #[command(flatten)]
    pub top_drive: crate::input::TopDriveArgs,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Folder for map.parquet, summary.json, plots and points/. Rerunning the same command
    /// into it resumes: finished points are not run again.
    #[arg(long, value_name = "DIR", default_value = "map")]
    pub out: PathBuf,
    /// Write into DIR even if another command wrote it (its files are removed first).
    #[arg(long)]
    pub force: bool,
    /// Run only shard K of N (K from 0) of the points, for `drillstring merge`.
    #[arg(long, value_name = "K/N", value_parser = crate::shard::parse_spec)]
    pub shard: Option<crate::shard::ShardSpec>,
    /// With --shard on a stochastic map, shard K runs its share of the samples of every point
    /// instead of a share of the points: for maps of fewer points than shards, or points of
    /// very unequal cost. The merge is exact either way.
    #[arg(long, requires = "shard", requires = "samples")]
    pub shard_samples: bool,
    /// Also draw the linear onset of stick-slip (Hopf threshold) of these top-drive kinds over
    /// the map, comma-separated (e.g. pi,soft-torque,z-torque); each takes the case's
    /// [top_drive] keys only when the case names that kind.
    #[arg(long, value_name = "KINDS")]
    pub compare_top_drives: Option<String>,
}

impl MapArgs {
    /// A deterministic map of `case` under `law` over the (WOB, Ω) grid, written to `out`, with
    /// every other flag at its default (progress bars unless `quiet`).
    pub fn deterministic(
        case: CaseArgs,
        law: LawArg,
        (wob, rpm): (&str, &str),
        quiet: bool,
        out: PathBuf,
    ) -> MapArgs {
        MapArgs {
            case,
            law,
            wob: wob.into(),
            rpm: rpm.into(),
            samples: None,
            process: None,
            seed: None,
            top_drive: Default::default(),
            quiet,
            out,
            force: false,
            shard: None,
            shard_samples: false,
            compare_top_drives: None,
        }
    }
}

/// Examples shown by `--help`.
pub const EXAMPLES: &str = "Examples:
  drillstring map --wob 60:120:13 --rpm 60:140:9 --out map
  drillstring map damped.toml --out map-damped
  drillstring map --wob 60:110:11 --rpm 95.5 --samples 100 --process both \\
      --out map-mc
  drillstring map --wob 60,100 --rpm 95.5 --samples 8000 --shard 3/8 \\
      --shard-samples --out shards/3
  drillstring map --compare-top-drives pi,soft-torque,z-torque \\
      --out map-controllers";

/// The grid of a map in the units of its flags.
struct Grid {
    processes: Vec<&'static str>,
    wob_kn: Vec<f64>,
    rpm: Vec<f64>,
}

impl Grid {
    /// (process, WOB, Ω) of every point in the study's row-major order.
    fn coordinates(&self) -> Vec<(&'static str, f64, f64)> {
        let mut out = Vec::new();
        for &p in &self.processes {
            for &w in &self.wob_kn {
                for &r in &self.rpm {
                    out.push((p, w, r));
                }
            }
        }
        out
    }
}

/// What `summary.json` holds.
#[derive(Debug, serde::Serialize)]
struct MapReport {
    /// "complete", or "complete with failed points" when some runs failed (their rows are NaN),
    /// or "partial" for a merge lacking the shards of some points (their rows are NaN too).
    status: &'static str,
    /// The ranges [start, end) of point indices (grid order) a partial merge lacks.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    missing_points: Vec<(u64, u64)>,
    /// "deterministic" or "stochastic".
    kind: &'static str,
    points: usize,
    failed_points: usize,
    ran_now: usize,
    reused: usize,
    wob_kn: Vec<f64>,
    rpm: Vec<f64>,
    processes: Vec<&'static str>,
    samples_per_point: Option<u64>,
    /// Wall time of the points run in this invocation, s (the linear thresholds run beside
    /// them, on the same cores).
    wall_time_s: f64,
    /// Points run per second of wall time in this invocation.
    points_per_s: f64,
    /// Integrator steps per second of wall time (deterministic maps).
    solver_steps_per_s: Option<f64>,
    /// Steady-state window of each deterministic run, s.
    window_s: f64,
    /// Deterministic maps, per Ω of `rpm`: the neighbouring WOB values (kN) between which S_ss
    /// first reaches `onset_pct` (stick-slip appears), or null when it stays on one side.
    onset_kn: Vec<Option<(f64, f64)>>,
    /// The S_ss level of the onset, %.
    onset_pct: f64,
    /// Deterministic maps, per Ω of `rpm`: the WOB (kN) where S_ss first reaches `severe_pct`,
    /// interpolated linearly between grid values — where the map's contour crosses that Ω —
    /// or null when it stays on one side.
    severe_kn: Vec<Option<f64>>,
    /// The severe level of §3.6.4 (the map's contour), %.
    severe_pct: f64,
    /// Per Ω of `rpm`: the linear Hopf threshold W̄ob_crit of `drillstring stability` (kN,
    /// null when none lies between the law's threshold and the bottom section's weight).
    linear_threshold_kn: Vec<Option<f64>>,
    /// Why the linear threshold is missing, when the case has no linear analysis.
    #[serde(skip_serializing_if = "Option::is_none")]
    linear_threshold_note: Option<String>,
    /// `--compare-top-drives`: each kind's linear Hopf threshold per Ω of `rpm` (kN).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    compared_top_drives: Vec<figures::ComparedThreshold>,
}

/// Runs the command.
pub fn run(args: &MapArgs) -> Result<()> {
    finish(args, Absent::Run)
}

/// Runs the command over the points in `args.out/points/`, with `absent` points run or marked
/// missing (`drillstring merge`, which lists the missing ones in summary.json).
pub fn finish(args: &MapArgs, absent: Absent) -> Result<()> {
    let dir = OutputDir::prepare(&args.out, "map", args.force)?;
    let Some((grid, result, report, _)) = execute(args, &dir, absent)? else {
        return Ok(());
    };
    print_summary(&grid, &result, &report, &args.out, args.samples.is_some());
    Ok(())
}

/// Runs (or resumes) the map into `dir` and writes its files without the terminal summary, for
/// `drillstring run`, which reads the map back from its summary.json. Returns the computing
/// time, s: the wall time of its points and of the linear thresholds (the rest is writing).
pub fn write_map(args: &MapArgs, dir: &OutputDir) -> Result<f64> {
    execute(args, dir, Absent::Run)
        .map(|done| done.map_or(0.0, |(_, _, _, computing_s)| computing_s))
}

/// Runs (or resumes) the map and writes its files; with `--shard`, runs only the shard's points
/// and writes the shard (`None`). The last value is the wall time of the computing: the points
/// and the linear thresholds, which run together, s.
fn execute(
    args: &MapArgs,
    dir: &OutputDir,
    absent: Absent,
) -> Result<Option<(Grid, GridRun, MapReport, f64)>> {
    let mut table = args.case.table()?;
    args.top_drive
        .apply(&mut crate::input::Overrides::default(), &mut table);
    args.law.apply(&mut table)?;
    let compared_kinds = match &args.compare_top_drives {
        Some(text) => mitigation::parse_kinds("compare-top-drives", text)?,
        None => Vec::new(),
    };
    let case_table = table.clone();
    let stochastic = args.samples.is_some();
    if let Some(n) = args.samples {
        let n = i64::try_from(n).map_err(|_| BadInput(format!("--samples {n}: too large")))?;
        set_key(&mut table, "stochastic", "samples", toml::Value::Integer(n));
    }
    if let Some(seed) = args.seed {
        let seed = i64::try_from(seed)
            .map_err(|_| BadInput(format!("--seed {seed}: must be below 2^63")))?;
        set_key(&mut table, "stochastic", "seed", toml::Value::Integer(seed));
    }
    let grid = Grid {
        processes: match (stochastic, args.process.as_deref().unwrap_or("ou")) {
            (false, _) if args.process.is_some() => {
                return Err(BadInput("--process needs --samples (a stochastic map)".into()).into());
            }
            (false, _) => vec!["deterministic"],
            (true, "ou") => vec!["ou"],
            (true, "cp") => vec!["cp"],
            (true, "both") => vec!["ou", "cp"],
            (true, other) => {
                return Err(BadInput(format!(
                    "--process \"{other}\": must be one of \"ou\", \"cp\", \"both\""
                ))
                .into());
            }
        },
        wob_kn: positive_grid_flag("wob", &args.wob)?,
        rpm: positive_grid_flag("rpm", &args.rpm)?,
    };
    let mut axes = Vec::new();
    if stochastic {
        axes.push(Axis {
            key: "stochastic.process".into(),
            values: grid.processes.iter().map(|p| (*p).into()).collect(),
        });
    }
    let newtons: Vec<f64> = grid.wob_kn.iter().map(|w| w * 1e3).collect();
    let rad_s: Vec<f64> = grid.rpm.iter().map(|r| r * PI / 30.0).collect();
    axes.push(Axis::numbers("operation.weight_on_bit", &newtons));
    axes.push(Axis::numbers("operation.top_speed", &rad_s));
    let study = Study::new(table, axes, Combination::Product)?;
    let points = study.points()?;
    let window = points.first().map_or(0.0, |p| p.case.simulation.window);

    let (kind, schedule) = if stochastic {
        ("map-stochastic", Schedule::Sequential)
    } else {
        ("map-deterministic", Schedule::Parallel)
    };
    let run_point = |p: &drillstring::study::StudyPoint| match (absent, stochastic) {
        (Absent::Missing, true) => Outcome::missing(&STOCHASTIC_SCALARS),
        (Absent::Missing, false) => Outcome::missing(&DETERMINISTIC_SCALARS),
        (Absent::Run, true) => stochastic_outcome(&p.case, false),
        (Absent::Run, false) => deterministic_outcome(&p.case, false),
    };
    // summary.json marks a complete map; remove a stale one before anything else is written.
    dir.retract_summary()?;
    if let Some(spec) = args.shard
        && args.shard_samples
    {
        return run_sample_shard(dir, "map", kind, &points, spec, args.quiet).map(|()| None);
    }
    if let Some(spec) = args.shard {
        return run_grid_shard(
            dir, "map", kind, &points, spec, schedule, args.quiet, &run_point,
        )
        .map(|()| None);
    }
    // The linear thresholds need no point of the map: computed beside the points, they fill the
    // cores the points' last round leaves idle.
    let started = std::time::Instant::now();
    let (result, thresholds) = rayon::join(
        || run_grid(dir, kind, &points, schedule, args.quiet, &run_point),
        || {
            let threshold = linear_threshold(points.first().map(|p| &p.case), &rad_s);
            let compared = compared_kinds
                .iter()
                .map(|kind| {
                    let case = mitigation::case_of_kind(&case_table, kind, grid.wob_kn[0])?;
                    let threshold_kn = linear_threshold(Some(&case), &rad_s).map_err(|why| {
                        BadInput(format!(
                            "--compare-top-drives {kind}: no linear stability analysis: {why}"
                        ))
                    })?;
                    Ok(figures::ComparedThreshold {
                        kind: kind.clone(),
                        threshold_kn,
                    })
                })
                .collect::<Result<Vec<_>>>()?;
            Ok::<_, anyhow::Error>((threshold, compared))
        },
    );
    let computing_s = started.elapsed().as_secs_f64();
    let result = result?;
    let (threshold, compared) = thresholds?;
    let coords = grid.coordinates();
    let table = if stochastic {
        stochastic_table(&coords, &result.outcomes)?
    } else {
        deterministic_table(&coords, &result.outcomes)?
    };
    table.write_parquet(&dir.join("map.parquet"))?;
    let top_drive = points
        .first()
        .map_or("constant-speed", |p| p.case.top_drive.name());
    figures::render_map_figures(
        &figures::MapData {
            processes: &grid.processes,
            wob_kn: &grid.wob_kn,
            rpm: &grid.rpm,
            outcomes: &result.outcomes,
            stochastic,
            threshold_kn: &threshold
                .as_ref()
                .map_or(vec![None; rad_s.len()], |t| t.clone()),
            top_drive,
            compared: &compared,
        },
        dir.path(),
    )?;
    let mut report = report(&grid, &result, stochastic, args.samples, window);
    report.missing_points = missing_ranges(&points, &result.outcomes);
    if !report.missing_points.is_empty() {
        report.status = "partial";
    }
    match threshold {
        Ok(t) => report.linear_threshold_kn = t,
        Err(why) => report.linear_threshold_note = Some(why),
    }
    report.compared_top_drives = compared;
    dir.claim_contents()?;
    write_json(&dir.join(SUMMARY), &report)?;
    Ok(Some((grid, result, report, computing_s)))
}

/// The linear Hopf threshold W̄ob_crit (kN) at each top speed (rad/s) of the map, from the
/// map's case; why there is none when the case has no linear analysis.
fn linear_threshold(
    case: Option<&drillstring::config::Case>,
    speeds: &[f64],
) -> std::result::Result<Vec<Option<f64>>, String> {
    let case = case.ok_or_else(|| "the map has no points".to_string())?;
    let model = drillstring::simulate::Model::new(case).map_err(|e| e.to_string())?;
    let scans = drillstring::stability::scan_weight_on_bit(&model, case.model.kind, speeds, None)
        .map_err(|e| e.to_string())?;
    Ok(scans
        .iter()
        .map(|s| s.scan.onset().map(|c| c.at / 1e3))
        .collect())
}

fn report(
    grid: &Grid,
    result: &GridRun,
    stochastic: bool,
    samples: Option<u64>,
    window: f64,
) -> MapReport {
    let failed = result
        .outcomes
        .iter()
        .filter(|o| !o.is_complete() && !o.is_missing())
        .count();
    let wall = result.wall_time_s.max(1e-9);
    // Steps of the points run now; reused points were timed by the run that made them.
    let steps: f64 = if result.ran == result.outcomes.len() {
        result
            .outcomes
            .iter()
            .map(|o| o.scalar("solver_steps"))
            .sum()
    } else {
        f64::NAN
    };
    MapReport {
        status: if failed == 0 {
            "complete"
        } else {
            "complete with failed points"
        },
        missing_points: Vec::new(),
        kind: if stochastic {
            "stochastic"
        } else {
            "deterministic"
        },
        points: result.outcomes.len(),
        failed_points: failed,
        ran_now: result.ran,
        reused: result.reused,
        wob_kn: grid.wob_kn.clone(),
        rpm: grid.rpm.clone(),
        processes: if stochastic {
            grid.processes.clone()
        } else {
            Vec::new()
        },
        samples_per_point: samples,
        wall_time_s: result.wall_time_s,
        points_per_s: result.ran as f64 / wall,
        solver_steps_per_s: (!stochastic && steps.is_finite()).then(|| steps / wall),
        window_s: window,
        onset_kn: if stochastic {
            Vec::new()
        } else {
            (0..grid.rpm.len())
                .map(|j| {
                    first_reaching(
                        &grid.wob_kn,
                        &row(grid, &result.outcomes, j),
                        STICK_SLIP_ONSET_PCT,
                    )
                })
                .collect()
        },
        onset_pct: STICK_SLIP_ONSET_PCT,
        severe_kn: if stochastic {
            Vec::new()
        } else {
            (0..grid.rpm.len())
                .map(|j| {
                    level_crossing(
                        &grid.wob_kn,
                        &row(grid, &result.outcomes, j),
                        SEVERE_STICK_SLIP_PCT,
                    )
                })
                .collect()
        },
        severe_pct: SEVERE_STICK_SLIP_PCT,
        linear_threshold_kn: Vec::new(),
        linear_threshold_note: None,
        compared_top_drives: Vec::new(),
    }
}

/// The deterministic S_ss along the WOB axis at the `j`-th Ω (outcomes are WOB-major, see
/// [`Grid::coordinates`]).
fn row(grid: &Grid, outcomes: &[Outcome], j: usize) -> Vec<f64> {
    let n = grid.rpm.len();
    (0..grid.wob_kn.len())
        .map(|i| outcomes[i * n + j].scalar("stick_slip_severity_pct"))
        .collect()
}

fn column(outcomes: &[Outcome], name: &str) -> Vec<f64> {
    outcomes.iter().map(|o| o.scalar(name)).collect()
}

fn deterministic_table(coords: &[(&str, f64, f64)], outcomes: &[Outcome]) -> Result<Table> {
    Table::new()
        .f64("wob_kn", coords.iter().map(|c| c.1).collect::<Vec<_>>())?
        .f64("rpm", coords.iter().map(|c| c.2).collect::<Vec<_>>())?
        .f64(
            "stick_slip_severity_pct",
            column(outcomes, "stick_slip_severity_pct"),
        )?
        .f64(
            "dominant_frequency_hz",
            column(outcomes, "dominant_frequency_hz"),
        )?
        .f64("rop_m_per_h", column(outcomes, "rop_m_per_h"))?
        .f64(
            "max_bit_speed_over_top",
            column(outcomes, "max_bit_speed_over_top"),
        )?
        .f64(
            "top_speed_fluctuation_pct",
            column(outcomes, "top_speed_fluctuation_pct"),
        )?
        .f64("min_top_torque_n_m", column(outcomes, "min_top_torque_n_m"))?
        .f64("max_top_torque_n_m", column(outcomes, "max_top_torque_n_m"))?
        .str("status", outcomes.iter().map(|o| o.status.clone()))
}

fn stochastic_table(coords: &[(&str, f64, f64)], outcomes: &[Outcome]) -> Result<Table> {
    let mut table = Table::new()
        .str("process", coords.iter().map(|c| c.0.to_string()))?
        .f64("wob_kn", coords.iter().map(|c| c.1).collect::<Vec<_>>())?
        .f64("rpm", coords.iter().map(|c| c.2).collect::<Vec<_>>())?;
    for name in STOCHASTIC_SCALARS {
        table = table.f64(name, column(outcomes, name))?;
    }
    table.str("status", outcomes.iter().map(|o| o.status.clone()))
}

fn print_summary(grid: &Grid, result: &GridRun, report: &MapReport, dir: &Path, stochastic: bool) {
    let value = if stochastic {
        "stick_slip_severity_mean_pct"
    } else {
        "stick_slip_severity_pct"
    };
    let per_process = grid.wob_kn.len() * grid.rpm.len();
    for (k, process) in grid.processes.iter().enumerate() {
        let label = if stochastic {
            format!("mean S_ss (%), {process}")
        } else {
            "S_ss (%)".to_string()
        };
        println!("{label}: rows Ω (RPM), columns WOB (kN)");
        print!("{:>8}", "");
        for w in &grid.wob_kn {
            print!("{w:>7.1}");
        }
        println!();
        for (j, r) in grid.rpm.iter().enumerate() {
            print!("{r:>8.1}");
            for i in 0..grid.wob_kn.len() {
                let o = &result.outcomes[k * per_process + i * grid.rpm.len() + j];
                print!("{:>7.1}", o.scalar(value));
            }
            println!();
        }
    }
    let missing: u64 = report.missing_points.iter().map(|(a, b)| b - a).sum();
    println!(
        "{} points: {} run now, {} reused, {} failed{}; {:.2} s, {:.1} points/s",
        report.points,
        report.ran_now,
        report.reused,
        report.failed_points,
        if missing > 0 {
            format!(", {missing} missing (no shard given)")
        } else {
            String::new()
        },
        report.wall_time_s,
        report.points_per_s
    );
    println!("results written to {}", dir.display());
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::temp_dir;

    fn args(config: Option<PathBuf>, wob: &str, rpm: &str, out: &Path) -> MapArgs {
        MapArgs::deterministic(
            CaseArgs { case: None, config },
            LawArg::default(),
            (wob, rpm),
            true,
            out.to_path_buf(),
        )
    }

    fn execute_into(a: &MapArgs) -> Result<(Grid, GridRun, MapReport)> {
        execute(a, &OutputDir::prepare(&a.out, "map", false)?, Absent::Run)?
            .map(|(grid, result, report, _)| (grid, result, report))
            .ok_or_else(|| anyhow::anyhow!("a shard, not a map"))
    }

    fn point_files(dir: &Path) -> Vec<PathBuf> {
        let mut files: Vec<PathBuf> = std::fs::read_dir(dir.join("points"))
            .expect("points folder")
            .map(|e| e.expect("entry").path())
            .collect();
        files.sort();
        files
    }

    #[test]
    fn an_interrupted_map_resumes_and_ends_identical() {
        let dir = temp_dir("map-resume");
        std::fs::create_dir_all(&dir).expect("dir");
        let config = dir.join("short.toml");
        std::fs::write(&config, "[simulation]\nduration = 10\nwindow = 5\n").expect("config");
        let a = args(Some(config), "60,100", "80,120", &dir.join("map"));
        execute_into(&a).expect("first run");
        let first = std::fs::read(dir.join("map/map.parquet")).expect("parquet");
        let files = point_files(&a.out);
        assert_eq!(files.len(), 4);
        let stamps: Vec<_> = files
            .iter()
            .map(|f| {
                std::fs::metadata(f)
                    .and_then(|m| m.modified())
                    .expect("mtime")
            })
            .collect();
        std::fs::remove_file(&files[2]).expect("delete one point");
        std::fs::remove_file(a.out.join("map.parquet")).expect("delete parquet");
        let (_, resumed, _) = execute_into(&a).expect("resumed run");
        assert_eq!((resumed.ran, resumed.reused), (1, 3));
        for (i, f) in point_files(&a.out).iter().enumerate() {
            let t = std::fs::metadata(f)
                .and_then(|m| m.modified())
                .expect("mtime");
            assert_eq!(t == stamps[i], i != 2, "only the deleted point reran");
        }
        let second = std::fs::read(a.out.join("map.parquet")).expect("parquet");
        assert_eq!(first, second);
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// S_ss by (WOB kN, Ω RPM) of a coarse 250 s map.
    fn coarse_map(tag: &str, case: Option<&str>) -> Vec<((f64, f64), f64)> {
        let dir = temp_dir(tag);
        std::fs::create_dir_all(&dir).expect("dir");
        let config = case.map(|text| {
            let p = dir.join("case.toml");
            std::fs::write(&p, text).expect("config");
            p
        });
        let a = args(config, "60,100", "80,120", &dir.join("map"));
        let (grid, result, report) = execute_into(&a).expect("map");
        assert_eq!((report.status, report.points), ("complete", 4));
        let _ = std::fs::remove_dir_all(&dir);
        grid.coordinates()
            .iter()
            .zip(&result.outcomes)
            .map(|(c, o)| ((c.1, c.2), o.scalar("stick_slip_severity_pct")))
            .collect()
    }

    #[test]
    fn compared_top_drives_get_their_own_linear_onset() {
        // The onsets at 95.5 RPM of `drillstring stability --top-drive K`: 69.69 kN prescribed,
        // 76.78 kN pi, 116.3 kN z-torque.
        let dir = temp_dir("map-compare");
        let config = dir.join("short.toml");
        std::fs::write(&config, "[simulation]\nduration = 10\nwindow = 5\n").expect("config");
        let mut a = args(Some(config), "60,100", "95.5", &dir.join("map"));
        a.compare_top_drives = Some("pi,z-torque".into());
        let (_, _, report) = execute_into(&a).expect("map");
        let onset = |t: &[Option<f64>]| t[0].expect("an onset in range");
        assert!((onset(&report.linear_threshold_kn) - 69.69).abs() < 0.01);
        let compared = &report.compared_top_drives;
        assert_eq!(compared.len(), 2);
        assert_eq!(
            (compared[0].kind.as_str(), compared[1].kind.as_str()),
            ("pi", "z-torque")
        );
        assert!((onset(&compared[0].threshold_kn) - 76.78).abs() < 0.01);
        assert!((onset(&compared[1].threshold_kn) - 116.3).abs() < 0.1);
        a.compare_top_drives = Some("pi,pid".into());
        let Err(error) = execute_into(&a) else {
            panic!("pid is no top-drive kind");
        };
        assert!(
            error.to_string().contains("--compare-top-drives: \"pid\""),
            "{error}"
        );
    }

    #[test]
    fn the_table_and_the_contour_place_severe_stick_slip_alike() {
        let dir = temp_dir("map-contour");
        let config = dir.join("short.toml");
        std::fs::write(&config, "[simulation]\nduration = 100\nwindow = 50\n").expect("config");
        let a = args(Some(config), "60,70,80,90", "80,120", &dir.join("map"));
        let (grid, result, report) = execute_into(&a).expect("map");
        // The map's z as its figure draws it: rows of Ω, columns of WOB.
        let z: Vec<Vec<f64>> = (0..grid.rpm.len())
            .map(|j| row(&grid, &result.outcomes, j))
            .collect();
        let contour =
            crate::plot::contour_lines(&grid.wob_kn, &grid.rpm, &z, SEVERE_STICK_SLIP_PCT);
        for (j, &rpm) in grid.rpm.iter().enumerate() {
            let on_row = contour
                .iter()
                .flatten()
                .filter(|p| p.1 == rpm)
                .map(|p| p.0)
                .fold(f64::INFINITY, f64::min);
            let table = report.severe_kn[j].expect("severe stick-slip inside the grid");
            assert!(
                (table - on_row).abs() < 1e-9,
                "Ω {rpm}: table {table}, contour {on_row}"
            );
            // The 10 % onset lies at or before the severe level.
            let (_, hi) = report.onset_kn[j].expect("onset inside the grid");
            assert!(hi <= table.ceil(), "{:?} vs {table}", report.onset_kn[j]);
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn stability_map_physics_and_damping() {
        let default = coarse_map("map-default", None);
        for ((wob, rpm), s) in &default {
            if *wob == 60.0 {
                assert!(*s < 5.0, "S_ss({wob} kN, {rpm} RPM) = {s}");
            } else {
                assert!(*s >= 50.0, "S_ss({wob} kN, {rpm} RPM) = {s}");
            }
        }
        let damped = coarse_map("map-damped", Some("[damping]\nalpha = 0.4\nbeta = 0.008\n"));
        let max = |m: &[((f64, f64), f64)]| m.iter().map(|p| p.1).fold(f64::MIN, f64::max);
        assert!(max(&damped) < max(&default), "{damped:?} vs {default:?}");
    }
}
