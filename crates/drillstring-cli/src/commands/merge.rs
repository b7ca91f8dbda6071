//! `drillstring merge`: the shards of one run (`mc`, `map` or `sweep` with `--shard K/N`) into the
//! output the unsharded run writes.
//!
//! The shards must belong together — the same command, drillstring version, case, seed and
//! number of items — and finished (`shard.json` with status "complete"); their ranges must not
//! overlap and must cover the run, unless `--partial` (then the missing ranges are listed). Any
//! mismatch is bad input (exit code 2) naming the shard and what differs.

use crate::commands::grid_runner::{self, Absent};
use crate::commands::{map, mc, sweep};
use crate::input::BadInput;
use crate::output::OutputDir;
use crate::shard::{self, Manifest};
use anyhow::{Context, Result};
use clap::{Args, FromArgMatches};
use drillstring::config::Case;
use drillstring::ensemble::EnsembleSketch;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// `drillstring merge`.
#[derive(Debug, Args)]
pub struct MergeArgs {
    /// The shard folders (e.g. `shards/*`).
    #[arg(value_name = "DIR", required = true)]
    pub shards: Vec<PathBuf>,
    /// Write the merged output here.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Merge the shards there are, listing the missing samples, points or cases in
    /// summary.json (whose status is then "partial").
    #[arg(long)]
    pub partial: bool,
    /// Write into DIR even if another command wrote it.
    #[arg(long)]
    pub force: bool,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// Examples shown by `--help`.
pub const EXAMPLES: &str = "Examples:
  for k in 0 1 2 3; do drillstring mc --samples 256 --shard $k/4 --out shards/$k; done
  drillstring merge shards/* --out mc256
  drillstring merge shards/0 shards/2 --partial --out mc-half";

/// A shard folder and its manifest.
struct Shard {
    dir: PathBuf,
    manifest: Manifest,
}

/// Item ranges [start, end) no shard covers.
type Missing = Vec<(u64, u64)>;

/// Reads and checks the shards: one run, finished, disjoint. Returns them in range order and
/// the ranges no shard covers.
fn check_shards(dirs: &[PathBuf], partial: bool) -> Result<(Vec<Shard>, Missing)> {
    let mut shards = Vec::with_capacity(dirs.len());
    for dir in dirs {
        let manifest = shard::read_manifest(dir)?;
        if manifest.status != "complete" {
            return Err(BadInput(format!(
                "shard {}: status is \"{}\", not \"complete\" (it did not finish)",
                dir.display(),
                manifest.status
            ))
            .into());
        }
        let (start, end) = manifest.range;
        if start > end || end > manifest.items {
            return Err(BadInput(format!(
                "shard {}: range [{start}, {end}) is not within the run's {} items",
                dir.display(),
                manifest.items
            ))
            .into());
        }
        shards.push(Shard {
            dir: dir.clone(),
            manifest,
        });
    }
    let first = &shards[0];
    let a = &first.manifest;
    for s in &shards[1..] {
        let b = &s.manifest;
        let fields: [(&str, String, String); 10] = [
            ("command", a.command.clone(), b.command.clone()),
            ("version", a.version.clone(), b.version.clone()),
            ("seed", a.seed.to_string(), b.seed.to_string()),
            ("number of items", a.items.to_string(), b.items.to_string()),
            (
                "number of shards",
                a.shards.to_string(),
                b.shards.to_string(),
            ),
            ("processes", a.processes.join(","), b.processes.join(",")),
            (
                "envelope sketch",
                format!("{:?}", a.envelope_sketch),
                format!("{:?}", b.envelope_sketch),
            ),
            (
                "tolerance",
                format!("{:?}", a.tolerance),
                format!("{:?}", b.tolerance),
            ),
            (
                "split (samples or points)",
                a.samples_split.to_string(),
                b.samples_split.to_string(),
            ),
            ("case (hash)", a.case_hash.clone(), b.case_hash.clone()),
        ];
        if let Some((field, want, got)) = fields.iter().find(|(_, x, y)| x != y) {
            return Err(BadInput(format!(
                "shard {}: {field} {got} differs from {want} of shard {}",
                s.dir.display(),
                first.dir.display()
            ))
            .into());
        }
    }
    let items = a.items;
    shards.sort_by_key(|s| s.manifest.range);
    let mut missing = Vec::new();
    let mut covered = 0;
    for pair in shards.windows(2) {
        let (x, y) = (&pair[0], &pair[1]);
        if y.manifest.range.0 < x.manifest.range.1 {
            return Err(BadInput(format!(
                "shards {} (items {}..{}) and {} (items {}..{}) overlap",
                x.dir.display(),
                x.manifest.range.0,
                x.manifest.range.1,
                y.dir.display(),
                y.manifest.range.0,
                y.manifest.range.1
            ))
            .into());
        }
    }
    for s in &shards {
        if s.manifest.range.0 > covered {
            missing.push((covered, s.manifest.range.0));
        }
        covered = s.manifest.range.1;
    }
    if covered < items {
        missing.push((covered, items));
    }
    if !missing.is_empty() && !partial {
        let list: Vec<String> = missing.iter().map(|(x, y)| format!("{x}..{y}")).collect();
        return Err(BadInput(format!(
            "items {} of {} are in no shard given; add their shards or pass --partial",
            list.join(", "),
            items
        ))
        .into());
    }
    Ok((shards, missing))
}

/// Runs the command.
pub fn run(args: &MergeArgs) -> Result<()> {
    let (shards, missing) = check_shards(&args.shards, args.partial)?;
    match shards[0].manifest.command.as_str() {
        "mc" => merge_mc(args, &shards, missing),
        command @ ("map" | "sweep") => {
            if shards[0].manifest.samples_split && !missing.is_empty() {
                return Err(BadInput(format!(
                    "{command} shards of samples (--shard-samples) cannot be merged partially: \
                     samples {missing:?} of every point are missing"
                ))
                .into());
            }
            merge_grid(args, command, &shards)
        }
        other => Err(BadInput(format!(
            "shard {}: unknown command \"{other}\"",
            shards[0].dir.display()
        ))
        .into()),
    }
}

/// Merges `mc` shards: every sample (and, exact mode, its trace) in index order, the envelope
/// sketches in range order, then the files of an unsharded run.
fn merge_mc(args: &MergeArgs, shards: &[Shard], missing: Missing) -> Result<()> {
    let start = Instant::now();
    let out = OutputDir::prepare(&args.out, "mc", args.force)?;
    let case_path = shards[0].dir.join(mc::SHARD_CASE);
    let text = std::fs::read_to_string(&case_path)
        .with_context(|| format!("cannot read {}", case_path.display()))?;
    let case = Case::from_toml(&text)?;
    let sketched = shards[0].manifest.envelope_sketch.is_some();
    // Exact envelopes need every trace in memory; sketched ones the first TRACED_SAMPLES.
    let covered: u64 = shards
        .iter()
        .map(|s| s.manifest.range.1 - s.manifest.range.0)
        .sum();
    let held = if sketched {
        covered.min(mc::TRACED_SAMPLES as u64 + mc::CHUNK)
    } else {
        covered
    };
    drillstring::resources::check_ensemble(&case, held)?;
    let mut ensembles = Vec::new();
    for name in &shards[0].manifest.processes {
        for (key, settings) in mc::selected_processes(&case, name)? {
            let mut traced = 0;
            let mut parts = Vec::with_capacity(shards.len());
            // Each shard's sketch is merged as it is read, so one is in memory besides the total.
            let mut sketch: Option<EnsembleSketch> = None;
            for s in shards {
                // A sketched merge keeps the traces of the first TRACED_SAMPLES completed
                // samples of the whole run: the shards come in range order.
                let mut part = shard::read_part(&s.dir.join(mc::part_file(key)), &mut |sample| {
                    if sketched && sample.completed() && !sample.trace.bit_speed.is_empty() {
                        if traced < mc::TRACED_SAMPLES {
                            traced += 1;
                        } else {
                            sample.trace = Default::default();
                        }
                    }
                    true
                })?;
                if let Some(part_sketch) = part.sketch.take() {
                    match &mut sketch {
                        Some(total) if !total.matches(&part_sketch) => {
                            return Err(BadInput(format!(
                                "{}: its envelope sketch does not match the first shard's \
                                 (capacity, output times or spectra differ)",
                                s.dir.display()
                            ))
                            .into());
                        }
                        Some(total) => total.merge(&part_sketch),
                        None => sketch = Some(part_sketch),
                    }
                }
                parts.push(part);
            }
            if let Some(first) = parts.first_mut() {
                first.sketch = sketch;
            }
            ensembles.push(mc::assemble(&case, key, &settings, parts, missing.clone())?);
        }
    }
    mc::write_outputs(&out, &ensembles, start.elapsed().as_secs_f64())?;
    if !args.quiet {
        let samples: u64 = ensembles.iter().map(|e| e.summary.samples).sum();
        println!(
            "merged {} shards ({samples} samples) into {}",
            shards.len(),
            args.out.display()
        );
    }
    Ok(())
}

/// Merges `map` or `sweep` shards: their finished points are copied into the output's
/// `points/` (shards of samples: each point's samples reduced there) and the command runs again
/// there, reusing every point and computing none; the points of a partial merge's missing
/// shards are NaN, and listed in summary.json.
fn merge_grid(args: &MergeArgs, command: &str, shards: &[Shard]) -> Result<()> {
    let owner = if command == "map" { "map" } else { "sweep" };
    OutputDir::prepare(&args.out, owner, args.force)?;
    let points = args.out.join("points");
    std::fs::create_dir_all(&points)
        .with_context(|| format!("cannot create folder {}", points.display()))?;
    if shards[0].manifest.samples_split {
        let dirs: Vec<PathBuf> = shards.iter().map(|s| s.dir.clone()).collect();
        grid_runner::merge_sample_points(&dirs, &points)?;
    } else {
        for s in shards {
            copy_points(&s.dir.join("points"), &points)?;
        }
    }
    let mut argv = vec![command.to_string()];
    argv.extend(shards[0].manifest.args.iter().skip(1).cloned());
    argv.push("--out".into());
    argv.push(args.out.display().to_string());
    if args.force {
        argv.push("--force".into());
    }
    if args.quiet && !argv.iter().any(|a| a == "--quiet") {
        argv.push("--quiet".into());
    }
    let parse = |augment: fn(clap::Command) -> clap::Command| {
        augment(clap::Command::new(owner))
            .try_get_matches_from(&argv)
            .map_err(|e| BadInput(format!("shard arguments {argv:?}: {e}")))
    };
    match command {
        "map" => {
            let matches = parse(<map::MapArgs as Args>::augment_args)?;
            map::finish(&map::MapArgs::from_arg_matches(&matches)?, Absent::Missing)
        }
        _ => {
            let matches = parse(<sweep::SweepArgs as Args>::augment_args)?;
            sweep::finish(
                &sweep::SweepArgs::from_arg_matches(&matches)?,
                Absent::Missing,
            )
        }
    }
}

/// Copies every point file of a shard.
fn copy_points(from: &Path, to: &Path) -> Result<()> {
    let entries =
        std::fs::read_dir(from).map_err(|e| BadInput(format!("{}: {e}", from.display())))?;
    for entry in entries {
        let path = entry?.path();
        if path.extension().is_some_and(|e| e == "json") {
            let name = path.file_name().unwrap_or_default();
            std::fs::copy(&path, to.join(name))
                .with_context(|| format!("cannot copy {}", path.display()))?;
        }
    }
    Ok(())
}
