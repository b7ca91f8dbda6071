//! `drillstring simulate`: one deterministic run (Section 3.6.3) — summary, time series, plots.

use crate::args::{SimulateArgs, case_table, quantity_flag, set_key};
use crate::figures;
use crate::output::{ensure_dir, print_json, write_json};
use crate::progress;
use crate::table::Table;
use anyhow::Result;
use drillstring::config::Case;
use drillstring::integrate::SolverStats;
use drillstring::simulate::{
    Model, ModelWarning, ResponseSummary, Simulation, simulate, summarize,
};
use drillstring::system::Observation;
use drillstring::units::Dimension;
use std::path::Path;
use std::time::Instant;

/// What `summary.json` holds.
#[derive(Debug, serde::Serialize)]
pub struct SimulationReport {
    /// "complete" when every output was written.
    pub status: &'static str,
    /// The response summary over the window.
    #[serde(flatten)]
    pub summary: ResponseSummary,
    /// Window length, s.
    pub window_s: f64,
    /// Operating point.
    pub top_speed_rad_s: f64,
    /// Top speed, RPM.
    pub top_speed_rpm: f64,
    /// W̄ob, N.
    pub weight_on_bit_n: f64,
    /// Simulated time, s.
    pub duration_s: f64,
    /// "reduced" or "full".
    pub model: String,
    /// Whether K_g was included.
    pub geometric_stiffness: bool,
    /// Bit–rock law name.
    pub law: String,
    /// Integrator name.
    pub solver: &'static str,
    /// Relative and absolute tolerances.
    pub relative_tolerance: f64,
    /// Absolute tolerance.
    pub absolute_tolerance: f64,
    /// Integrator work.
    pub solver_stats: SolverStats,
    /// States outside the model's validity that the case reaches (also printed on stderr).
    pub warnings: Vec<ModelWarning>,
    /// Wall time of the integration, s.
    pub wall_time_s: f64,
}

/// Applies the operating-point flags to a case table.
pub fn apply_flags(table: &mut toml::Table, args: &SimulateArgs) -> Result<()> {
    let float = toml::Value::Float;
    if let Some(rpm) = &args.rpm {
        let v = quantity_flag("rpm", rpm, Dimension::AngularSpeed, "rpm")?;
        set_key(table, "operation", "top_speed", float(v));
    }
    if let Some(wob) = &args.wob {
        let v = quantity_flag("wob", wob, Dimension::Force, "kN")?;
        set_key(table, "operation", "weight_on_bit", float(v));
    }
    if let Some(d) = &args.duration {
        let v = quantity_flag("duration", d, Dimension::Time, "s")?;
        set_key(table, "simulation", "duration", float(v));
        // A shorter run keeps a window that fits in it.
        let window = table
            .get("simulation")
            .and_then(|s| s.get("window"))
            .and_then(|w| w.as_float().or_else(|| w.as_integer().map(|i| i as f64)));
        if window.is_none_or(|w| w > v) {
            set_key(table, "simulation", "window", float((v * 0.4).min(100.0)));
        }
    }
    if let Some(dt) = &args.dt {
        let v = quantity_flag("dt", dt, Dimension::Time, "s")?;
        set_key(table, "simulation", "output_interval", float(v));
    }
    if let Some(kind) = &args.model {
        set_key(table, "model", "kind", toml::Value::String(kind.clone()));
    } else if args.nonlinear {
        set_key(table, "model", "kind", toml::Value::String("full".into()));
    }
    if args.nonlinear {
        set_key(
            table,
            "model",
            "geometric_stiffness",
            toml::Value::Boolean(true),
        );
    }
    if let Some(law) = &args.law {
        set_key(table, "bit_rock", "law", toml::Value::String(law.clone()));
    }
    Ok(())
}

/// Runs one deterministic simulation with a progress bar.
pub fn run_case(case: &Case, quiet: bool) -> Result<(Simulation, SimulationReport)> {
    let model = Model::new(case)?;
    for w in &model.warnings {
        eprintln!("warning: {w}");
    }
    let bar = progress::bar(
        case.simulation.duration.ceil() as u64,
        "simulating",
        "s",
        quiet,
    );
    let start = Instant::now();
    let sim = simulate(&model, &mut |t| bar.set_position(t as u64))
        .map_err(|e| anyhow::Error::new(e).context("the deterministic simulation failed"))?;
    let wall = start.elapsed().as_secs_f64();
    bar.finish_and_clear();
    let summary = summarize(
        &sim.observations,
        case.operation.top_speed,
        case.simulation.window,
        case.simulation.stuck_speed,
    );
    let report = SimulationReport {
        status: "complete",
        summary,
        window_s: case.simulation.window,
        top_speed_rad_s: case.operation.top_speed,
        top_speed_rpm: case.operation.top_speed * 30.0 / std::f64::consts::PI,
        weight_on_bit_n: case.operation.weight_on_bit,
        duration_s: case.simulation.duration,
        model: case.model.kind.name().to_string(),
        geometric_stiffness: case.model.geometric_stiffness,
        law: case.bit_rock.name().to_string(),
        solver: sim.method,
        warnings: model.warnings.clone(),
        relative_tolerance: case.simulation.relative_tolerance,
        absolute_tolerance: case.simulation.absolute_tolerance,
        solver_stats: sim.stats,
        wall_time_s: wall,
    };
    Ok((sim, report))
}

/// The time series as a table with SI units in the column names.
pub fn timeseries_table(obs: &[Observation]) -> Result<Table> {
    let col = |f: fn(&Observation) -> f64| obs.iter().map(f).collect::<Vec<f64>>();
    Table::new()
        .f64("t_s", col(|o| o.time))?
        .f64("top_angle_rad", col(|o| o.top_angle))?
        .f64("top_speed_rad_s", col(|o| o.top_speed))?
        .f64("bit_angle_rad", col(|o| o.bit_angle))?
        .f64("bit_speed_rad_s", col(|o| o.bit_speed))?
        .f64("twist_rad", col(|o| o.top_angle - o.bit_angle))?
        .f64(
            "bit_axial_displacement_m",
            col(|o| o.bit_axial_displacement),
        )?
        .f64("bit_axial_speed_m_s", col(|o| o.bit_axial_speed))?
        .f64("torque_on_bit_n_m", col(|o| o.torque_on_bit))?
        .f64("weight_on_bit_n", col(|o| o.weight_on_bit))?
        .f64("depth_of_cut_m_per_rad", col(|o| o.depth_of_cut))?
        .f64("top_torque_n_m", col(|o| o.top_torque))
}

/// Writes the run's files and figures into `dir`; summary.json last, so its presence marks a
/// complete run.
pub fn write_outputs(
    dir: &Path,
    case: &Case,
    sim: &Simulation,
    report: &SimulationReport,
) -> Result<()> {
    ensure_dir(dir)?;
    let summary_path = dir.join("summary.json");
    if summary_path.exists() {
        std::fs::remove_file(&summary_path)?;
    }
    timeseries_table(&sim.observations)?.write_parquet(&dir.join("timeseries.parquet"))?;
    figures::render_simulation_figures(case, &sim.observations, &report.summary, dir)?;
    write_json(&summary_path, report)
}

/// Runs the command.
pub fn run(args: &SimulateArgs) -> Result<()> {
    let mut table = case_table(args.case.config.as_deref())?;
    apply_flags(&mut table, args)?;
    let case = Case::from_table(table)?;
    let (sim, report) = run_case(&case, args.json)?;
    if let Some(dir) = &args.out {
        write_outputs(dir, &case, &sim, &report)?;
    }
    if args.json {
        return print_json(&report);
    }
    let s = &report.summary;
    println!(
        "{} model, {} law, Ω = {:.1} RPM, W̄ob = {:.1} kN, {} s",
        report.model,
        report.law,
        report.top_speed_rpm,
        report.weight_on_bit_n / 1e3,
        report.duration_s
    );
    println!("window {:.0}–{:.0} s:", s.window_start_s, s.window_end_s);
    println!(
        "  stick-slip severity   {:8.2} %",
        s.stick_slip_severity_pct
    );
    println!("  dominant frequency    {:8.4} Hz", s.dominant_frequency_hz);
    println!(
        "  bit speed             {:8.3} … {:.3} rad/s (max/Ω = {:.3})",
        s.min_bit_speed_rad_s, s.max_bit_speed_rad_s, s.max_bit_speed_over_top
    );
    println!(
        "  stuck fraction        {:8.3} (bit speed < {} rad/s)",
        s.stuck_fraction, s.stuck_speed_rad_s
    );
    println!(
        "  rate of penetration   {:8.2} m/h",
        s.rate_of_penetration_m_per_h
    );
    println!("  bit reversed axially  {:>8}", s.bit_reversed_axially);
    println!(
        "solver: {} — {} steps, {} rejected, {} Jacobians, {:.3} s",
        report.solver,
        report.solver_stats.steps,
        report.solver_stats.rejected_steps,
        report.solver_stats.jacobian_evaluations,
        report.wall_time_s
    );
    if let Some(dir) = &args.out {
        println!("results written to {}", dir.display());
    }
    Ok(())
}
