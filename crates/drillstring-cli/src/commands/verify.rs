//! `drillstring verify`: the checks of Appendix B and Section 4.1 (SDE convergence orders, Itô
//! versus Stratonovich, OU moments and spectrum, E[A4] = a4m) and the step-size convergence of
//! the default scheme on the drill-string case, as a table or JSON.

use crate::input::{BadInput, CaseArgs};
use crate::output::{OutputDir, SUMMARY, print_json, write_json};
use anyhow::{Result, bail};
use clap::Args;
use drillstring::config::Case;
use drillstring::ensemble::{ConvergenceRow, MonteCarlo, step_convergence};
use drillstring::stochastic::SchemeChoice;
use drillstring::verify::{CheckReport, run_all};
use std::fmt::Write as _;

/// `drillstring verify`.
#[derive(Debug, Args)]
pub struct VerifyArgs {
    #[command(flatten)]
    pub case: CaseArgs,
    /// Seed of the checks.
    #[arg(long, default_value_t = 2019)]
    pub seed: u64,
    /// Samples of the drill-string step-size study.
    #[arg(long, default_value_t = 8)]
    pub samples: u64,
    /// Stochastic duration of the drill-string step-size study, s.
    #[arg(long, default_value_t = 50.0)]
    pub duration: f64,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
    /// Also write the report as summary.json here.
    #[arg(long, value_name = "DIR")]
    pub out: Option<std::path::PathBuf>,
    /// Write into DIR even if another command wrote it (its files are removed first).
    #[arg(long)]
    pub force: bool,
}

/// Examples shown by `--help`.
pub const EXAMPLES: &str = "Examples:
  drillstring verify
  drillstring verify --json --out verification/";

/// The whole report.
#[derive(Debug, serde::Serialize)]
pub struct VerifyReport {
    /// "complete" once every check ran (whether or not it passed: see `passed`).
    pub status: &'static str,
    /// Appendix B and Chapter 4 checks.
    pub checks: Vec<CheckReport>,
    /// Δ-convergence of the schemes on the drill-string case (Section 4.3 protocol, OU).
    pub step_convergence: Vec<ConvergenceRow>,
    /// Finest step of the study, s; the reference is modified Heun there.
    pub finest_dt_s: f64,
    /// Whether every check passed.
    pub passed: bool,
}

/// Step multiples of the finest step 1.25e-4 s: Δ = 2e-3 … 1.25e-4 s.
const FACTORS: [u32; 5] = [16, 8, 4, 2, 1];
const FINEST_DT: f64 = 1.25e-4;

/// Refuses `--samples` and `--duration` that the step-size study cannot run: the samples must
/// fit the case's memory limit, and the reference run (Δ = 1.25·10⁻⁴ s) must take whole steps
/// within a noise stream.
fn check_study_flags(case: &Case, args: &VerifyArgs) -> Result<()> {
    if args.samples == 0 {
        return Err(BadInput("--samples 0: must be ≥ 1".into()).into());
    }
    let longest = drillstring::rng::NORMALS_PER_STREAM as f64 * FINEST_DT;
    if !(args.duration > 0.0 && args.duration <= longest) {
        return Err(BadInput(format!(
            "--duration {}: must lie in (0, {longest:.4e}] s (at most 2^33 steps of {FINEST_DT} s)",
            args.duration
        ))
        .into());
    }
    let mut study = case.clone();
    study.stochastic.duration = args.duration;
    drillstring::resources::check_ensemble(&study, args.samples)?;
    Ok(())
}

/// Runs the command.
pub fn run(args: &VerifyArgs) -> Result<()> {
    let out = args
        .out
        .as_deref()
        .map(|dir| OutputDir::prepare(dir, "verify", args.force))
        .transpose()?;
    let case = Case::from_table(args.case.table()?)?;
    check_study_flags(&case, args)?;
    let checks = run_all(args.seed);
    let mc = MonteCarlo::new(&case, &case.stochastic.ou)?;
    let rows = step_convergence(
        &mc,
        &[
            SchemeChoice::ModifiedHeun,
            SchemeChoice::ExponentialImplicit,
        ],
        FINEST_DT,
        &FACTORS,
        args.samples,
        args.duration,
    );
    let passed = checks.iter().all(|c| c.passed);
    let report = VerifyReport {
        status: "complete",
        checks,
        step_convergence: rows,
        finest_dt_s: FINEST_DT,
        passed,
    };
    if let Some(dir) = &out {
        let staging = dir.stage()?;
        write_json(&staging.join(SUMMARY), &report)?;
        staging.commit()?;
    }
    if args.json {
        print_json(&report)?;
    } else {
        print_report(&report, args);
    }
    if !report.passed {
        bail!(
            "{} check(s) failed",
            report.checks.iter().filter(|c| !c.passed).count()
        );
    }
    Ok(())
}

fn print_report(report: &VerifyReport, args: &VerifyArgs) {
    println!(
        "{:<70} {:<28} {:>9} {:>9} {:>18}  result",
        "check", "reference", "measured", "expected", "band"
    );
    for c in &report.checks {
        println!(
            "{:<70} {:<28} {:>9.4} {:>9.4} {:>18}  {}",
            c.name,
            c.equation_ref,
            c.measured,
            c.expected,
            format!("[{:.3}, {:.3}]", c.band.0, c.band.1),
            if c.passed { "pass" } else { "FAIL" }
        );
    }
    println!();
    print!("{}", step_table(report, args));
}

/// The step-size study as text; its mean S_ss is over the samples that completed, which it
/// says under the table.
fn step_table(report: &VerifyReport, args: &VerifyArgs) -> String {
    let mut out = format!(
        "Step-size convergence on the drill-string case (OU, {} samples × {} s, one Brownian \
         path per sample;\nreference: modified Heun at Δ = {} s)\n",
        args.samples, args.duration, report.finest_dt_s
    );
    let _ = writeln!(
        out,
        "{:<22} {:>10} {:>15} {:>23} {:>7}",
        "scheme", "Δ (s)", "mean S_ss* (%)", "mean |ΔS_ss|* (points)", "failed"
    );
    for r in &report.step_convergence {
        let _ = writeln!(
            out,
            "{:<22} {:>10.2e} {:>15.3} {:>23.4} {:>7}",
            r.scheme, r.dt, r.mean_severity_pct, r.mean_abs_difference_pct, r.failed
        );
    }
    out.push_str(
        "* over the samples that completed at this Δ and in the reference; the failed ones are \
         counted in the last column, not averaged\n",
    );
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_step_table_says_its_means_are_over_completed_samples() {
        let report = VerifyReport {
            status: "complete",
            checks: Vec::new(),
            step_convergence: vec![ConvergenceRow {
                scheme: "modified-heun",
                dt: 2e-3,
                mean_severity_pct: 110.9,
                mean_abs_difference_pct: 0.01,
                failed: 3,
            }],
            finest_dt_s: FINEST_DT,
            passed: true,
        };
        let args = VerifyArgs {
            case: CaseArgs::default(),
            seed: 1,
            samples: 8,
            duration: 50.0,
            json: false,
            out: None,
            force: false,
        };
        let text = step_table(&report, &args);
        assert!(text.contains("mean S_ss* (%)"), "{text}");
        assert!(text.contains("* over the samples that completed"), "{text}");
    }

    #[test]
    fn study_flags_out_of_range_are_bad_input_naming_the_flag() {
        let case = Case::default();
        let args = |samples, duration| VerifyArgs {
            case: CaseArgs::default(),
            seed: 1,
            samples,
            duration,
            json: false,
            out: None,
            force: false,
        };
        assert!(check_study_flags(&case, &args(8, 50.0)).is_ok());
        for (samples, duration, flag) in [
            (0, 50.0, "--samples"),
            (8, 0.0, "--duration"),
            (8, -1.0, "--duration"),
            (8, f64::NAN, "--duration"),
            (8, f64::INFINITY, "--duration"),
            (8, 2e6, "--duration"),
        ] {
            let err = check_study_flags(&case, &args(samples, duration)).unwrap_err();
            assert!(crate::input::is_bad_input(&err), "{err}");
            assert!(err.to_string().contains(flag), "{err}");
        }
        // More samples than the memory limit holds: refused before anything is allocated.
        let err = check_study_flags(&case, &args(u64::MAX, 50.0)).unwrap_err();
        assert!(crate::input::is_bad_input(&err), "{err}");
        assert!(err.to_string().contains("resources.memory_limit"), "{err}");
    }
}
