//! `drillstring rig` end to end: the acceptance of the calibration against run 175, the files
//! it writes, and bad measurement files rejected as bad input (exit code 2).

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn drillstring(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_drillstring"))
        .args(args)
        .output()
        .expect("the drillstring binary runs")
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("drillstring-rig-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Run 175, shipped with the repository in `data/lavi-rig-175/` (see its README).
fn run_175() -> PathBuf {
    let mat =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/lavi-rig-175/175_completo_1.mat");
    assert!(
        mat.is_file(),
        "run 175 is part of the repository: {} is missing",
        mat.display()
    );
    mat
}

/// `rig --calibrate` on run 175, 37–41 s, with one Nelder–Mead start of 120 iterations from
/// the configured parameters (the default searches three starts, ≈ 3× the time). For 2-DOF this
/// start is the one that wins the default search, with the same fit; for 1-DOF the default ends
/// at f = 2.673 Hz, S_ss = 118.1 % against 2.675 Hz, 118.4 % here. Returns summary.json.
fn calibrate_run_175(model: &str, data: &Path) -> Value {
    let dir = scratch(&format!("accept-{model}"));
    let case = dir.join("fast.toml");
    std::fs::write(&case, "[calibration]\nstarts = 1\nmax_iterations = 120\n").unwrap();
    let out = dir.join("out");
    let o = drillstring(&[
        "rig",
        "--model",
        model,
        "--config",
        case.to_str().unwrap(),
        "--data",
        data.to_str().unwrap(),
        "--window",
        "37:41",
        "--calibrate",
        "--out",
        out.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    println!("{stdout}");
    for f in [
        "summary.json",
        "signals.csv",
        "signals.parquet",
        "timeseries.png",
        "loops_tob.png",
        "loops_wob.png",
        "psd.png",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
}

fn num(v: &Value, key: &str) -> f64 {
    v[key].as_f64().unwrap_or_else(|| panic!("{key} in {v}"))
}

/// The frequency and severity parts of the acceptance; returns (Δf, ΔS) relative.
fn assert_frequency_and_severity(model: &str, s: &Value) -> (f64, f64) {
    let (m, c) = (&s["measured"], &s["calibrated"]);
    let df = num(c, "dominant_frequency_hz") / num(m, "dominant_frequency_hz") - 1.0;
    let ds = num(c, "stick_slip_severity_pct") / num(m, "stick_slip_severity_pct") - 1.0;
    println!(
        "{model}: Δf = {:+.2} %, ΔS_ss = {:+.2} %",
        100.0 * df,
        100.0 * ds
    );
    assert!(df.abs() < 0.05, "{model}: frequency off by {df}: {s}");
    assert!(ds.abs() < 0.10, "{model}: severity off by {ds}: {s}");
    (df, ds)
}

/// The acceptance: against run 175, window 37–41 s, after `--calibrate` the simulated
/// dominant stick-slip frequency is within 5 % and S_ss within 10 % of the measured ones, and
/// the 2-DOF model's TOB-vs-speed loop turns in the same direction as the measurement.
#[test]
fn two_dof_calibration_meets_the_acceptance_on_run_175() {
    let s = calibrate_run_175("2dof", &run_175());
    assert_frequency_and_severity("2dof", &s);
    let measured = &s["measured"]["torque_loop_direction"];
    assert_eq!(measured, "clockwise", "{s}");
    assert_eq!(&s["calibrated"]["torque_loop_direction"], measured, "{s}");
}

/// The same frequency and severity acceptance for the 1-DOF model.
#[test]
fn one_dof_calibration_meets_the_acceptance_on_run_175() {
    let s = calibrate_run_175("1dof", &run_175());
    assert_frequency_and_severity("1dof", &s);
}

const HEADER: &str = "time_s,bit_speed_rpm,top_speed_rpm,torque_on_bit_n_m,weight_on_bit_n\n";

/// Runs `rig` on a CSV with `body` under `header` and returns stderr, asserting exit code 2.
fn rejected(name: &str, header: &str, body: &str) -> String {
    let dir = scratch(&format!("bad-{name}"));
    let file = dir.join(format!("{name}.csv"));
    std::fs::write(&file, format!("{header}{body}")).unwrap();
    let o = drillstring(&[
        "rig",
        "--model",
        "1dof",
        "--data",
        file.to_str().unwrap(),
        "--window",
        "0:0.002",
    ]);
    let stderr = String::from_utf8_lossy(&o.stderr).to_string();
    assert_eq!(o.status.code(), Some(2), "{name}: {stderr}");
    assert!(
        stderr.contains(name),
        "{name}: the message names the file: {stderr}"
    );
    stderr
}

#[test]
fn a_missing_variable_is_bad_input_naming_the_signal_and_the_column() {
    let e = rejected(
        "missing",
        "time_s,bit_speed_rpm,torque_on_bit_n_m,weight_on_bit_n\n",
        "0,1,1,1\n0.001,1,1,1\n0.002,1,1,1\n",
    );
    assert!(
        e.contains("top speed") && e.contains("top_speed_rpm"),
        "{e}"
    );
}

#[test]
fn a_row_of_the_wrong_length_is_bad_input_naming_the_line_and_column() {
    let e = rejected("short", HEADER, "0,1,1,1,1\n0.001,1,1,1\n0.002,1,1,1,1\n");
    assert!(e.contains("line 3") && e.contains("weight_on_bit_n"), "{e}");
    let e = rejected("long", HEADER, "0,1,1,1,1\n0.001,1,1,1,1,7\n");
    assert!(e.contains("line 3") && e.contains("more values"), "{e}");
}

#[test]
fn a_time_that_goes_back_is_bad_input_naming_the_sample() {
    let e = rejected(
        "backwards",
        HEADER,
        "0,1,1,1,1\n0.002,1,1,1,1\n0.001,1,1,1,1\n",
    );
    assert!(e.contains("time is not increasing at sample 2"), "{e}");
    let e = rejected("repeated", HEADER, "0,1,1,1,1\n0,1,1,1,1\n0.002,1,1,1,1\n");
    assert!(e.contains("time is not increasing at sample 1"), "{e}");
}

#[test]
fn a_nan_is_bad_input_naming_the_signal_and_the_sample() {
    let e = rejected("nan", HEADER, "0,1,1,1,1\n0.001,1,1,NaN,1\n0.002,1,1,1,1\n");
    assert!(
        e.contains("torque on bit") && e.contains("non-finite") && e.contains("sample 1"),
        "{e}"
    );
}
