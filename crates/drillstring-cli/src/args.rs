//! Command-line arguments: the subcommands, their flags, and quantity flags that accept units
//! ("--wob 100kN", "--wob '100 kN'", or a plain number in the flag's documented unit).

use anyhow::Result;
use clap::{Args, Parser, Subcommand};
use drillstring::config::{Case, ConfigError};
use drillstring::study::StudyError;
use drillstring::units::{Dimension, parse_quantity};
use std::path::{Path, PathBuf};

/// Bad input from the user: a flag, a file, a value. Exit code 2.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct BadInput(pub String);

/// Whether an error is the user's input (exit code 2) rather than a failed run (exit code 1).
pub fn is_bad_input(err: &anyhow::Error) -> bool {
    err.chain()
        .any(|e| e.is::<BadInput>() || e.is::<ConfigError>() || e.is::<StudyError>())
}

/// Simulate the coupled axial–torsional vibration of a drill-string (stick-slip),
/// deterministically and under uncertainty in the rock.
#[derive(Debug, Parser)]
#[command(name = "drillstring", version, about, long_about = None, propagate_version = true)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// The whole study of Chapters 3 and 4 — modes, deterministic runs, stability map, Monte
    /// Carlo ensembles — written as a self-contained HTML report with its data.
    #[command(
        after_help = "Examples:\n  drillstring run\n  drillstring run my_case.toml --out my-report\n  drillstring run --samples 1000 --out full-study\n  drillstring run --quick --quiet"
    )]
    Run(RunArgs),
    /// Print the default case file, or validate and print a resolved case file.
    #[command(
        after_help = "Examples:\n  drillstring config > my_case.toml\n  drillstring config --check my_case.toml"
    )]
    Config(ConfigArgs),
    /// Natural frequencies, damping ratios and mode shapes (Table 3.2, Figs 3.5, 3.11–3.18).
    #[command(
        after_help = "Examples:\n  drillstring modes\n  drillstring modes --json\n  drillstring modes --config my_case.toml --out modes/"
    )]
    Modes(ModesArgs),
    /// Deterministic time response: stick-slip severity, spectra, plots (Section 3.6).
    #[command(
        after_help = "Examples:\n  drillstring simulate --wob 100kN --out sim100\n  drillstring simulate --wob 65 --rpm 95.5 --json\n  drillstring simulate --model full --nonlinear --duration 100"
    )]
    Simulate(SimulateArgs),
    /// Monte Carlo ensembles with a stochastic cutting coefficient (Section 4.3).
    #[command(
        after_help = "Examples:\n  drillstring mc --samples 200 --out mc100\n  drillstring mc --process cp --wob 68 --samples 1000 --seed 7\n  drillstring mc --scheme modified-heun --json"
    )]
    Mc(crate::commands::mc::McArgs),
    /// The SDE checks of Appendix B and the step-size convergence of the schemes.
    #[command(
        after_help = "Examples:\n  drillstring verify\n  drillstring verify --json --out verification/"
    )]
    Verify(crate::commands::verify::VerifyArgs),
    /// Laboratory rig of Appendix A: 1-DOF/2-DOF models against measured data, calibration.
    #[command(
        after_help = "Examples:\n  drillstring rig --model 1dof --data data/lavi-rig-175/175_completo_1.mat --window 37:41 --out rig1\n  drillstring rig --model 2dof --data 175_completo_1.mat --calibrate --out rig2\n  drillstring rig --model 1dof --data 175_completo_1.mat --stochastic id175/identify.json --out rig-stochastic"
    )]
    Rig(crate::commands::rig::RigArgs),
    /// Identify the stochastic rock process from measured signals: Y(t) through a rig law, the
    /// OU and coupled processes by exact likelihood, intervals, diagnostics, model choice.
    #[command(
        after_help = "Examples:\n  drillstring identify --data data/lavi-rig-175/175_completo_1.mat --window 37:41 --out id175\n  drillstring identify --data run.csv --law rig-1dof --process ou --bootstrap 0 --json\n  drillstring identify --data 175_completo_1.mat --calibrate --out id175-calibrated"
    )]
    Identify(crate::commands::identify::IdentifyArgs),
    /// Stability map: stick-slip severity over a W̄ob × Ω grid (Figs 3.32/3.33); with
    /// --samples an ensemble at every point (Fig 4.31). Rerun into the same --out to resume.
    #[command(
        after_help = "Examples:\n  drillstring map --wob 60:120:13 --rpm 60:140:9 --out map\n  drillstring map --config damped.toml --out map-damped\n  drillstring map --wob 60:110:11 --rpm 95.5 --samples 100 --process both --out map-mc"
    )]
    Map(crate::commands::map::MapArgs),
    /// Parameter sweep: the case for each value (or the product of values) of any config keys,
    /// with comparison plots (Figs 3.35–3.41, 4.33–4.35).
    #[command(
        after_help = "Examples:\n  drillstring sweep --set damping.alpha=0.1,0.4 --set damping.beta=8e-5,0.008 --zip\n  drillstring sweep --set bit_rock.tucker_wang.b4=7.63e6,9.537e6,11.44e6 --out sweep-b4\n  drillstring sweep --set stochastic.process=ou,cp --set operation.weight_on_bit=68kN,100kN --samples 200"
    )]
    Sweep(crate::commands::sweep::SweepArgs),
}

/// Flags shared by every command that reads a case.
#[derive(Debug, Args, Clone)]
pub struct CaseArgs {
    /// Case file (TOML) merged over the default case.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
}

/// `drillstring run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// Case file (TOML) merged over the default case.
    #[arg(value_name = "CASE.toml")]
    pub case: Option<PathBuf>,
    /// Report folder. An existing non-empty folder is kept: the report goes to DIR-<UTC time>
    /// instead, unless --force.
    #[arg(long, value_name = "DIR", default_value = "drillstring-report")]
    pub out: PathBuf,
    /// Write into DIR even if it holds a previous report (its files are replaced).
    #[arg(long)]
    pub force: bool,
    /// A light smoke-test study: few samples, short stochastic runs, a coarse map.
    #[arg(long)]
    pub quick: bool,
    /// Samples per ensemble (the dissertation used 1000).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(2..))]
    pub samples: Option<u64>,
    /// No progress bars or step messages; only the final summary.
    #[arg(long)]
    pub quiet: bool,
}

/// `drillstring config`.
#[derive(Debug, Args)]
pub struct ConfigArgs {
    /// Validate this case file and print it resolved (SI units).
    #[arg(long, value_name = "FILE")]
    pub check: Option<PathBuf>,
    /// The laboratory rig case of Appendix A instead of the drill-string case.
    #[arg(long)]
    pub rig: bool,
}

/// `drillstring modes`.
#[derive(Debug, Args)]
pub struct ModesArgs {
    #[command(flatten)]
    pub case: CaseArgs,
    /// Print the modes as JSON on stdout.
    #[arg(long)]
    pub json: bool,
    /// Write mode-shape, strain and convergence plots and their data here.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

/// `drillstring simulate`.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    #[command(flatten)]
    pub case: CaseArgs,
    /// Top speed Ω (plain number: RPM), e.g. 95.5 or "10 rad/s".
    #[arg(long, value_name = "SPEED")]
    pub rpm: Option<String>,
    /// Weight on bit W̄ob (plain number: kN), e.g. 100, 100kN or "22 klbf".
    #[arg(long, value_name = "FORCE")]
    pub wob: Option<String>,
    /// Simulated time (plain number: s).
    #[arg(long, value_name = "TIME")]
    pub duration: Option<String>,
    /// Output interval (plain number: s).
    #[arg(long, value_name = "TIME")]
    pub dt: Option<String>,
    /// Reduced (modal) or full FE model.
    #[arg(long, value_name = "KIND")]
    pub model: Option<String>,
    /// Include the geometric nonlinear stiffness K_g (full model only).
    #[arg(long)]
    pub nonlinear: bool,
    /// Bit–rock law: tucker-wang, model-2 or rig-1dof.
    #[arg(long, value_name = "NAME")]
    pub law: Option<String>,
    /// Print the summary as JSON on stdout.
    #[arg(long)]
    pub json: bool,
    /// Write summary.json, timeseries.parquet and plots here.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

/// Reads a quantity flag: a plain number is in `default_unit`.
pub fn quantity_flag(
    flag: &str,
    text: &str,
    dimension: Dimension,
    default_unit: &str,
) -> Result<f64> {
    parse_quantity(text, dimension, default_unit).map_err(|e| {
        BadInput(format!(
            "--{flag}: {e} (a plain number is in {default_unit})"
        ))
        .into()
    })
}

/// Reads the case file (if any) merged over the default case, as a TOML table.
pub fn case_table(path: Option<&Path>) -> Result<toml::Table> {
    let text = match path {
        Some(p) => std::fs::read_to_string(p)
            .map_err(|e| BadInput(format!("cannot read case file {}: {e}", p.display())))?,
        None => String::new(),
    };
    Case::merged_table(&text).map_err(|e| match path {
        Some(p) => anyhow::Error::new(e).context(format!("in case file {}", p.display())),
        None => e.into(),
    })
}

/// Sets `section.key = value` in a case table (flags override the case file).
pub fn set_key(table: &mut toml::Table, section: &str, key: &str, value: toml::Value) {
    if let Some(toml::Value::Table(t)) = table.get_mut(section) {
        t.insert(key.to_string(), value);
    }
}
