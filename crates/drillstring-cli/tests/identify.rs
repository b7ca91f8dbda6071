//! `drillstring identify` and `drillstring rig --stochastic` end to end: recovery of a known
//! process through the whole chain (a 1-DOF rig simulation written as a measured CSV), run 175,
//! and bad input rejected with exit code 2 naming the problem.

use drillstring::process::OrnsteinUhlenbeck;
use drillstring::rig::stochastic::StochasticOneDof;
use drillstring::rig::{RigCase, RigSimulation};
use drillstring::rng::NoiseStream;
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
    let dir = std::env::temp_dir().join(format!(
        "drillstring-identify-{}-{name}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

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

const HEADER: &str = "time_s,bit_speed_rpm,top_speed_rpm,torque_on_bit_n_m,weight_on_bit_n\n";
const RPM: f64 = 30.0 / std::f64::consts::PI;

/// The truth of the whole-chain record: b1 = 2 s⁻¹ (a correlation time of 0.5 s, 100 of them
/// in the 50 s window), b2 = 0.1.
const B1: f64 = 2.0;
const B2: f64 = 0.1;

/// 60 s of the 1-DOF rig (dissertation law, Ω = 82 RPM) whose b0 is scaled by (h + H)² with H
/// the OU process (B1, B2), at 1 kHz, with white noise of 1 % of the mean torque on TOB, written
/// in the columns and units of run 175's CSV.
fn whole_chain_csv(dir: &Path) -> PathBuf {
    let case = RigCase::from_toml("[rig]\nmodel = \"1dof\"").unwrap();
    let structure = case.resolve_top_speed(None).unwrap();
    let ou = OrnsteinUhlenbeck::new(B1, B2).unwrap();
    let model = StochasticOneDof {
        structure,
        law: case.one_dof,
        process: &ou,
        mean: drillstring::process::Process::h(&ou),
    };
    let sim = RigSimulation {
        settle: 1.0,
        ..case.simulation
    };
    let s = model.sample(&sim, (0.0, 59.0), 1e-4, 2017, 0);
    let mean_torque = s.torque_on_bit.iter().sum::<f64>() / s.torque_on_bit.len() as f64;
    let mut noise = NoiseStream::new(2017, 0, 7);
    let mut text = String::from(HEADER);
    for k in 0..s.time.len() {
        let t = s.time[k] + 1.0;
        let tob = s.torque_on_bit[k] + 0.01 * mean_torque * noise.next_normal();
        text.push_str(&format!(
            "{t:.4},{:.6},{:.6},{tob:.7},{:.3}\n",
            s.bit_speed[k] * RPM,
            s.top_speed[k] * RPM,
            s.weight_on_bit[k]
        ));
    }
    let path = dir.join("simulated_rig.csv");
    std::fs::write(&path, text).unwrap();
    path
}

fn json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn covers(p: &Value, truth: f64) -> bool {
    let lo = p["ci95"][0].as_f64().unwrap();
    let hi = p["ci95"][1].as_f64().unwrap();
    lo <= truth && truth <= hi
}

#[test]
fn a_simulated_rig_record_is_identified_and_validated_through_the_cli() {
    let dir = scratch("chain");
    let csv = whole_chain_csv(&dir);
    let out = dir.join("identified");
    let o = drillstring(&[
        "identify",
        "--data",
        csv.to_str().unwrap(),
        "--window",
        "5:55",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let printed = String::from_utf8_lossy(&o.stdout);
    println!("{printed}");
    let v = json(&out.join("identify.json"));
    assert_eq!(v["status"], "complete");
    let ou = &v["processes"]["ou"];
    assert!(covers(&ou["b1"], B1), "b1 {}", ou["b1"]);
    assert!(covers(&ou["b2"], B2), "b2 {}", ou["b2"]);
    let h = drillstring::process::Process::h(&OrnsteinUhlenbeck::new(B1, B2).unwrap());
    assert!(covers(&ou["h"], h), "h {} vs {h}", ou["h"]);
    // Data from the OU process, through a bit speed in stick-slip: the OU process wins.
    assert_eq!(
        v["model_choice"]["preferred_aic"], "ou",
        "{}",
        v["model_choice"]
    );
    for file in [
        "h.parquet",
        "factor.png",
        "factor.svg",
        "psd_h.png",
        "qq.svg",
        "profile_b1.png",
        "profile_nu1.svg",
    ] {
        assert!(out.join(file).is_file(), "{file} missing");
    }

    // The identified process in the rig model reproduces the record it came from.
    let config = dir.join("ensemble.toml");
    std::fs::write(&config, "[stochastic]\nsamples = 40\n").unwrap();
    let validated = dir.join("validated");
    let o = drillstring(&[
        "rig",
        "--model",
        "1dof",
        "--config",
        config.to_str().unwrap(),
        "--data",
        csv.to_str().unwrap(),
        "--window",
        "5:55",
        "--stochastic",
        out.join("identify.json").to_str().unwrap(),
        "--out",
        validated.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    println!("{}", String::from_utf8_lossy(&o.stdout));
    let summary = json(&validated.join("summary.json"));
    assert_eq!(summary["status"], "complete");
    let processes = summary["stochastic"]["processes"].as_array().unwrap();
    let (_, ou) = (&processes[0][0], &processes[0][1]);
    for band in ou["quantities"].as_array().unwrap() {
        assert!(
            band["inside"].as_bool().unwrap(),
            "measured outside the OU ensemble: {band}"
        );
    }
    assert!(validated.join("stochastic_tob_psd.png").is_file());
    assert!(validated.join("stochastic.csv").is_file());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn run_175_is_identified_and_the_diagnostics_reject_both_processes() {
    let dir = scratch("175");
    let o = drillstring(&[
        "identify",
        "--data",
        run_175().to_str().unwrap(),
        "--window",
        "37:41",
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    for p in ["ou", "cp"] {
        let q = &v["processes"][p];
        // Y on this window follows the stick-slip cycle (the law's misfit), not a Markov
        // process: the innovations are correlated.
        let pv = q["diagnostics"]["ljung_box"]["p_value"].as_f64().unwrap();
        assert!(pv < 1e-3, "{p}: Ljung–Box p = {pv}");
        let h = q["h"]["estimate"].as_f64().unwrap();
        assert!(h > 0.9 && h < 1.0, "{p}: mean √Y {h}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

fn rejected(args: &[&str]) -> String {
    let o = drillstring(args);
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    err
}

fn csv(dir: &Path, name: &str, row: impl Fn(usize) -> String) -> PathBuf {
    let mut text = String::from(HEADER);
    for k in 0..2000 {
        text.push_str(&row(k));
    }
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn bad_input_exits_2_naming_the_problem() {
    let dir = scratch("bad");
    let mat = run_175();
    let mat = mat.to_str().unwrap();
    let e = rejected(&["identify", "--data", mat, "--window", "37:37.05"]);
    assert!(
        e.contains("51 samples") && e.contains("at least 100"),
        "{e}"
    );
    // A count beyond i64 used to wrap to a negative one in the message.
    for count in ["100001", "18446744073709551615"] {
        let e = rejected(&["identify", "--data", mat, "--bootstrap", count]);
        assert!(
            e.contains(&format!("--bootstrap {count}")) && e.contains("[0, 100000]"),
            "{e}"
        );
    }

    let flat = csv(&dir, "flat.csv", |k| {
        format!("{},80,82,2.1,550\n", k as f64 * 1e-3)
    });
    let e = rejected(&[
        "identify",
        "--data",
        flat.to_str().unwrap(),
        "--window",
        "0:1.9",
    ]);
    assert!(e.contains("torque on bit is constant"), "{e}");

    let nan = csv(&dir, "nan.csv", |k| {
        let tob = if k == 700 {
            "NaN".to_string()
        } else {
            "2.1".to_string()
        };
        format!("{},80,82,{tob},550\n", k as f64 * 1e-3)
    });
    let e = rejected(&[
        "identify",
        "--data",
        nan.to_str().unwrap(),
        "--window",
        "0:1.9",
    ]);
    assert!(
        e.contains("torque on bit") && e.contains("non-finite"),
        "{e}"
    );

    let e = rejected(&["identify", "--data", mat, "--law", "model-2"]);
    assert!(
        e.contains("--law") && e.contains("drill-string case"),
        "{e}"
    );

    // The 2-DOF law cuts only where (a1 − a3 θ̇/Z)/a2 < WOB, about 170 N at 80 RPM: at 100 N
    // its random term vanishes.
    let light = csv(&dir, "light.csv", |k| {
        let t = k as f64 * 1e-3;
        format!(
            "{t},{},82,{},100\n",
            80.0 + 10.0 * (7.0 * t).sin(),
            1.0 + 0.1 * (5.0 * t).cos()
        )
    });
    let e = rejected(&[
        "identify",
        "--data",
        light.to_str().unwrap(),
        "--window",
        "0:1.9",
        "--law",
        "rig-2dof",
    ]);
    assert!(
        e.contains("no random coefficient") && e.contains("a1/a2"),
        "{e}"
    );

    let e = rejected(&["identify", "--data", mat, "--fit-interval", "soon"]);
    assert!(e.contains("--fit-interval"), "{e}");

    let not_identify = dir.join("other.json");
    std::fs::write(&not_identify, "{\"status\": \"complete\"}").unwrap();
    let e = rejected(&[
        "rig",
        "--data",
        mat,
        "--stochastic",
        not_identify.to_str().unwrap(),
    ]);
    assert!(e.contains("not an identify.json"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}
