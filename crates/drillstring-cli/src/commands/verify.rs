//! `drillstring verify`: the checks of Appendix B and Section 4.1 (SDE convergence orders, Itô
//! versus Stratonovich, OU moments and spectrum, E[A4] = a4m) and the step-size convergence of
//! the default scheme on the drill-string case, as a table or JSON.

use crate::input::CaseArgs;
use crate::output::{OutputDir, SUMMARY, print_json, write_json};
use anyhow::{Result, bail};
use clap::Args;
use drillstring::config::Case;
use drillstring::ensemble::{ConvergenceRow, MonteCarlo, step_convergence};
use drillstring::stochastic::SchemeChoice;
use drillstring::verify::{CheckReport, run_all};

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

/// Runs the command.
pub fn run(args: &VerifyArgs) -> Result<()> {
    let out = args
        .out
        .as_deref()
        .map(|dir| OutputDir::prepare(dir, "verify", args.force))
        .transpose()?;
    let case = Case::from_table(args.case.table()?)?;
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
    println!(
        "Step-size convergence on the drill-string case (OU, {} samples × {} s, one Brownian path per sample;",
        args.samples, args.duration
    );
    println!("reference: modified Heun at Δ = {} s)", report.finest_dt_s);
    println!(
        "{:<22} {:>10} {:>14} {:>22} {:>7}",
        "scheme", "Δ (s)", "mean S_ss (%)", "mean |ΔS_ss| (points)", "failed"
    );
    println!(
        "(means over the samples that completed at both this Δ and the reference; failed \
         samples are counted, not averaged)"
    );
    for r in &report.step_convergence {
        println!(
            "{:<22} {:>10.2e} {:>14.3} {:>22.4} {:>7}",
            r.scheme, r.dt, r.mean_severity_pct, r.mean_abs_difference_pct, r.failed
        );
    }
}
