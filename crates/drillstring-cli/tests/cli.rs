//! The binary's contract: exit codes and error messages for bad input (SPEC §7), outputs that
//! mark completion.

use std::process::Command;

fn drillstring(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_drillstring"))
        .args(args)
        .output()
        .expect("binary runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn temp_case(name: &str, text: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("drillstring-cli-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("case.toml");
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn bad_flags_exit_2_naming_the_flag_and_the_valid_units() {
    let (code, _, err) = drillstring(&["simulate", "--wob", "100 kg"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--wob") && err.contains("kN"), "{err}");
    let (code, _, err) = drillstring(&["mc", "--process", "gbm"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--process") && err.contains("\"cp\""), "{err}");
    let (code, _, err) = drillstring(&["mc", "--scheme", "rk4"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("exponential-implicit"), "{err}");
    let (code, _, _) = drillstring(&["simulate", "--no-such-flag"]);
    assert_eq!(code, 2);
}

#[test]
fn bad_case_files_exit_2_naming_the_key_value_and_range() {
    let path = temp_case(
        "range",
        "[[string.section]]\nlength = \"100 m\"\nouter_diameter = \"0.1 m\"\ninner_diameter = \"0.2 m\"\nyoungs_modulus = \"210 GPa\"\ndensity = 7850\npoisson_ratio = 0.29\nelements = 4\n",
    );
    let (code, _, err) = drillstring(&["modes", "--config", path.to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("string.section[0].inner_diameter") && err.contains("0.2 m"),
        "{err}"
    );
    let path = temp_case("syntax", "[operation\nweight_on_bit = 3\n");
    let (code, _, err) = drillstring(&["simulate", "--config", path.to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("line 1") && err.contains("column"), "{err}");
    let path = temp_case("unknown", "[damping]\nalpah = 0.2\n");
    let (code, _, err) = drillstring(&["config", "--check", path.to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("damping.alpah") && err.contains("damping.alpha"),
        "{err}"
    );
    let (code, _, err) = drillstring(&["modes", "--config", "/no/such/case.toml"]);
    assert_eq!(code, 2, "{err}");
}

#[test]
fn config_prints_a_case_that_config_check_accepts() {
    let (code, default, _) = drillstring(&["config"]);
    assert_eq!(code, 0);
    let path = temp_case("roundtrip", &default);
    let (code, out, err) = drillstring(&["config", "--check", path.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("is valid") && out.contains("weight_on_bit"),
        "{out}"
    );
}

#[test]
fn modes_json_lists_table_3_2() {
    let (code, out, err) = drillstring(&["modes", "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let modes = v["modes"].as_array().unwrap();
    assert_eq!(modes[0]["index"], 1);
    assert_eq!(modes[0]["type"], "torsional");
    assert!((modes[0]["frequency_hz"].as_f64().unwrap() - 0.1959).abs() < 1e-3);
    assert_eq!(modes[2]["type"], "axial");
    assert!((v["neutral_point_m"].as_f64().unwrap() - 68.9).abs() < 0.5);
}

#[test]
fn simulate_writes_a_complete_run() {
    let dir = std::env::temp_dir().join(format!("drillstring-cli-{}-sim", std::process::id()));
    let (code, out, err) = drillstring(&[
        "simulate",
        "--wob",
        "100kN",
        "--duration",
        "30",
        "--json",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    for key in [
        "stick_slip_severity_pct",
        "dominant_frequency_hz",
        "rate_of_penetration_m_per_h",
        "max_bit_speed_over_top",
        "min_bit_speed_rad_s",
        "stuck_fraction",
        "bit_reversed_axially",
        "solver_stats",
        "wall_time_s",
    ] {
        assert!(v.get(key).is_some(), "summary lacks {key}: {out}");
    }
    assert_eq!(v["status"], "complete");
    for file in [
        "summary.json",
        "timeseries.parquet",
        "bit_speed.png",
        "bit_speed.svg",
        "phase_portrait.png",
        "psd.svg",
    ] {
        assert!(dir.join(file).exists(), "{file} missing");
    }
}
