//! Shards and `drillstring merge`: the merged output of any number of shards is the unsharded
//! run's, file for file, and shards that do not belong together are refused with exit code 2.

use std::path::{Path, PathBuf};
use std::process::Command;

fn drillstring(args: &[&str]) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_drillstring"))
        .args(args)
        .output()
        .expect("binary runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn ok(args: &[&str]) {
    let (code, err) = drillstring(args);
    assert_eq!(code, 0, "{args:?}: {err}");
}

fn scratch(name: &str) -> PathBuf {
    let dir =
        std::env::temp_dir().join(format!("drillstring-shards-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// summary.json without the wall times (which differ between any two runs).
fn summary_without_timing(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("summary.json")).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    if let Some(top) = v.as_object_mut() {
        assert!(top.remove("timing").is_some(), "timing");
    }
    for process in ["ou", "cp"] {
        if let Some(p) = v.get_mut(process).and_then(|p| p.as_object_mut()) {
            for key in [
                "wall_time_s",
                "sample_loop_wall_time_s",
                "sample_steps_per_s",
            ] {
                assert!(p.remove(key).is_some(), "{key}");
            }
        }
    }
    v
}

const RUN: [&str; 7] = [
    "mc",
    "--samples",
    "40",
    "--duration",
    "5",
    "--quiet",
    "--force",
];

fn run_shards(root: &Path, shards: u64, extra: &[&str]) -> Vec<String> {
    (0..shards)
        .map(|k| {
            let dir = root.join(format!("shard-{k}-of-{shards}"));
            let spec = format!("{k}/{shards}");
            let dir_text = dir.to_str().unwrap().to_string();
            let mut args: Vec<&str> = RUN.to_vec();
            args.extend(extra);
            args.extend(["--shard", &spec, "--out", &dir_text]);
            ok(&args);
            dir_text
        })
        .collect()
}

#[test]
fn merged_shards_write_the_files_of_the_unsharded_run_for_any_split() {
    let root = scratch("split");
    // With --tolerance every shard runs the same pilot and so the same Δ.
    // A law with memory (rgd): every sample carries its own history from the same warm-up.
    for extra in [
        &[][..],
        &["--envelope-sketch"][..],
        &["--tolerance", "0.5"][..],
        &["--law", "rgd"][..],
    ] {
        let full = root.join("full");
        let mut args: Vec<&str> = RUN.to_vec();
        args.extend(extra);
        args.extend(["--out", full.to_str().unwrap()]);
        ok(&args);
        for shards in [1, 2, 7] {
            let dirs = run_shards(&root, shards, extra);
            let merged = root.join(format!("merged-{shards}"));
            let mut args = vec!["merge", "--quiet", "--force"];
            args.extend(dirs.iter().map(String::as_str));
            args.extend(["--out", merged.to_str().unwrap()]);
            ok(&args);
            for file in [
                "samples.parquet",
                "envelopes.parquet",
                "spectra.parquet",
                "realizations.parquet",
                "torque_speed.parquet",
                "bit_speed_envelope_ou.png",
            ] {
                let a = std::fs::read(full.join(file)).unwrap();
                let b = std::fs::read(merged.join(file)).unwrap();
                assert!(a == b, "{extra:?} N = {shards}: {file} differs");
            }
            let summary = summary_without_timing(&merged);
            assert_eq!(
                summary_without_timing(&full),
                summary,
                "{extra:?} N = {shards}"
            );
            let tolerance = extra.contains(&"--tolerance");
            assert_eq!(
                summary["ou"]["step_choice"]["tolerance_pct"].as_f64(),
                tolerance.then_some(0.5),
                "{extra:?} N = {shards}"
            );
        }
    }
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn merge_refuses_shards_that_do_not_belong_together() {
    let root = scratch("refuse");
    let dirs = run_shards(&root, 3, &[]);
    let out = root.join("out");
    let out = out.to_str().unwrap();
    let other_seed = root.join("seed-2");
    let mut args: Vec<&str> = RUN.to_vec();
    args.extend(["--seed", "2", "--shard", "1/3", "--out"]);
    args.push(other_seed.to_str().unwrap());
    ok(&args);
    let other_seed = other_seed.to_str().unwrap();
    let other_tolerance = root.join("tolerance");
    let mut args: Vec<&str> = RUN.to_vec();
    args.extend(["--tolerance", "0.5", "--shard", "1/3", "--out"]);
    args.push(other_tolerance.to_str().unwrap());
    ok(&args);
    let other_tolerance = other_tolerance.to_str().unwrap();
    let cases: [(Vec<&str>, &str); 4] = [
        (
            vec![&dirs[0], other_seed, &dirs[2]],
            "seed 2 differs from 1",
        ),
        (
            vec![&dirs[0], other_tolerance, &dirs[2]],
            "tolerance Some(0.5) differs from None",
        ),
        (vec![&dirs[0], &dirs[0], &dirs[1], &dirs[2]], "overlap"),
        (
            vec![&dirs[0], &dirs[2]],
            "items 13..26 of 40 are in no shard",
        ),
    ];
    for (shards, message) in cases {
        let mut args = vec!["merge"];
        args.extend(shards);
        args.extend(["--out", out]);
        let (code, err) = drillstring(&args);
        assert_eq!(code, 2, "{err}");
        assert!(err.contains(message), "{message}: {err}");
    }
    // A partial merge lists what is missing and does not call itself complete.
    ok(&["merge", &dirs[0], &dirs[2], "--partial", "--out", out]);
    let summary = std::fs::read_to_string(Path::new(out).join("summary.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&summary).unwrap();
    assert_eq!(v["status"], "partial");
    assert_eq!(v["ou"]["missing_samples"][0], serde_json::json!([13, 26]));
    assert_eq!(v["ou"]["samples"], 27);
    // A shard that did not finish is refused, naming it.
    let manifest = Path::new(&dirs[1]).join("shard.json");
    let text = std::fs::read_to_string(&manifest).unwrap();
    std::fs::write(&manifest, text.replace("\"complete\"", "\"running\"")).unwrap();
    let (code, err) = drillstring(&["merge", &dirs[0], &dirs[1], &dirs[2], "--out", out]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains(&dirs[1]) && err.contains("not \"complete\""),
        "{err}"
    );
    // Other versions are refused too.
    std::fs::write(
        &manifest,
        text.replace("\"version\": \"", "\"version\": \"9"),
    )
    .unwrap();
    let (code, err) = drillstring(&["merge", &dirs[0], &dirs[1], &dirs[2], "--out", out]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("version"), "{err}");
    // A range that runs backwards or past the run's items is refused, not subtracted.
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["range"] = serde_json::json!([26, 13]);
    std::fs::write(&manifest, v.to_string()).unwrap();
    let (code, err) = drillstring(&["merge", &dirs[0], &dirs[1], "--partial", "--out", out]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("range [26, 13) is not within"), "{err}");
    // A part file whose record claims more bytes than the file has is corrupt input.
    std::fs::write(&manifest, &text).unwrap();
    let part = Path::new(&dirs[1]).join("part-ou.bin");
    let mut bytes = std::fs::read(&part).unwrap();
    bytes.truncate(8);
    bytes.push(1);
    bytes.extend_from_slice(&u64::MAX.to_le_bytes());
    std::fs::write(&part, bytes).unwrap();
    let (code, err) = drillstring(&["merge", &dirs[0], &dirs[1], &dirs[2], "--out", out]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("corrupt part file"), "{err}");
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn a_map_in_shards_merges_into_the_unsharded_map() {
    let root = scratch("map");
    let grid = ["map", "--wob", "60,100", "--rpm", "60:140:3", "--quiet"];
    let full = root.join("full");
    let mut args = grid.to_vec();
    args.extend(["--out", full.to_str().unwrap()]);
    ok(&args);
    let dirs: Vec<String> = (0..4)
        .map(|k| {
            let dir = root
                .join(format!("shard-{k}"))
                .to_str()
                .unwrap()
                .to_string();
            let spec = format!("{k}/4");
            let mut args = grid.to_vec();
            args.extend(["--shard", &spec, "--out", &dir]);
            ok(&args);
            dir
        })
        .collect();
    let merged = root.join("merged");
    let mut args = vec!["merge", "--quiet"];
    args.extend(dirs.iter().map(String::as_str));
    args.extend(["--out", merged.to_str().unwrap()]);
    ok(&args);
    let read = |dir: &Path, file: &str| std::fs::read(dir.join(file)).unwrap();
    assert!(read(&full, "map.parquet") == read(&merged, "map.parquet"));
    assert!(read(&full, "stability_map.png") == read(&merged, "stability_map.png"));
    let summary = |dir: &Path| {
        let mut v: serde_json::Value = serde_json::from_slice(&read(dir, "summary.json")).unwrap();
        let o = v.as_object_mut().unwrap();
        // How the points were obtained and how fast: the merge reuses all of them.
        for key in [
            "ran_now",
            "reused",
            "wall_time_s",
            "points_per_s",
            "solver_steps_per_s",
        ] {
            assert!(o.remove(key).is_some(), "{key}");
        }
        v
    };
    assert_eq!(summary(&full), summary(&merged));
    // Without shard 1 (points 1..3 of 6) the merge computes nothing: it lists the missing
    // points and calls itself partial. Running the map there afterwards computes just those,
    // and then equals the unsharded map.
    let partial = root.join("partial");
    let partial_text = partial.to_str().unwrap();
    ok(&[
        "merge",
        "--quiet",
        &dirs[0],
        &dirs[2],
        &dirs[3],
        "--partial",
        "--out",
        partial_text,
    ]);
    let v: serde_json::Value = serde_json::from_slice(&read(&partial, "summary.json")).unwrap();
    assert_eq!(v["status"], "partial");
    assert_eq!(v["missing_points"], serde_json::json!([[1, 3]]));
    assert_eq!(
        (v["ran_now"].as_u64(), v["reused"].as_u64()),
        (Some(0), Some(4))
    );
    assert_eq!(v["failed_points"], 0);
    assert_eq!(
        std::fs::read_dir(partial.join("points")).unwrap().count(),
        4
    );
    let mut args = grid.to_vec();
    args.extend(["--out", partial_text]);
    ok(&args);
    let v: serde_json::Value = serde_json::from_slice(&read(&partial, "summary.json")).unwrap();
    assert_eq!(
        (v["ran_now"].as_u64(), v["status"].as_str()),
        (Some(2), Some("complete"))
    );
    assert!(read(&full, "map.parquet") == read(&partial, "map.parquet"));
    // Shards of another grid do not merge with these.
    let other = root.join("other");
    ok(&[
        "map",
        "--wob",
        "60,110",
        "--rpm",
        "60:140:3",
        "--quiet",
        "--shard",
        "1/4",
        "--out",
        other.to_str().unwrap(),
    ]);
    let (code, err) = drillstring(&[
        "merge",
        &dirs[0],
        other.to_str().unwrap(),
        &dirs[2],
        &dirs[3],
        "--out",
        root.join("x").to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("case (hash)"), "{err}");
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn a_sweep_merged_without_a_shard_lists_the_missing_cases() {
    let root = scratch("sweep");
    let sweep = [
        "sweep",
        "--set",
        "operation.weight_on_bit=60e3,80e3,100e3",
        "--quiet",
    ];
    let dirs: Vec<String> = (0..3)
        .map(|k| {
            let dir = root
                .join(format!("shard-{k}"))
                .to_str()
                .unwrap()
                .to_string();
            let spec = format!("{k}/3");
            let mut args = sweep.to_vec();
            args.extend(["--shard", &spec, "--out", &dir]);
            ok(&args);
            dir
        })
        .collect();
    let merged = root.join("merged");
    let merged_text = merged.to_str().unwrap();
    let (code, err) = drillstring(&["merge", &dirs[0], &dirs[2], "--out", merged_text]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("items 1..2 of 3 are in no shard"), "{err}");
    ok(&[
        "merge",
        "--quiet",
        &dirs[0],
        &dirs[2],
        "--partial",
        "--out",
        merged_text,
    ]);
    let text = std::fs::read_to_string(merged.join("summary.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(v["status"], "partial");
    assert_eq!(v["missing_cases"], serde_json::json!([[1, 2]]));
    assert_eq!(v["failed_cases"], 0);
    assert_eq!(v["cases"][1]["status"], "missing: in no shard given");
    assert!(v["cases"][1]["values"]["stick_slip_severity_pct"].is_null());
    assert_eq!(v["cases"][0]["status"], "complete");
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn a_stochastic_map_sharded_by_samples_merges_exactly_for_any_split() {
    let root = scratch("map-samples");
    // The default case with 10 s stochastic runs: every point's ensemble is cheap.
    let default = include_str!("../../drillstring/src/default_case.toml");
    let stochastic = default.find("[stochastic]").unwrap();
    let (head, tail) = default.split_at(stochastic);
    let case = root.join("short.toml");
    let short = tail.replacen("duration = \"250 s\"", "duration = \"10 s\"", 1);
    assert_ne!(short, tail);
    std::fs::write(&case, format!("{head}{short}")).unwrap();
    let case = case.to_str().unwrap();
    let map = [
        "map",
        case,
        "--wob",
        "60,100",
        "--rpm",
        "95.5",
        "--samples",
        "21",
        "--process",
        "both",
        "--quiet",
    ];
    let full = root.join("full");
    let mut args = map.to_vec();
    args.extend(["--out", full.to_str().unwrap()]);
    ok(&args);
    let read = |dir: &Path, file: &str| std::fs::read(dir.join(file)).unwrap();
    let summary = |dir: &Path| {
        let mut v: serde_json::Value = serde_json::from_slice(&read(dir, "summary.json")).unwrap();
        let o = v.as_object_mut().unwrap();
        for key in ["ran_now", "reused", "wall_time_s", "points_per_s"] {
            assert!(o.remove(key).is_some(), "{key}");
        }
        v
    };
    for shards in [1, 2, 3, 7] {
        let dirs: Vec<String> = (0..shards)
            .map(|k| {
                let dir = root
                    .join(format!("{shards}-{k}"))
                    .to_str()
                    .unwrap()
                    .to_string();
                let spec = format!("{k}/{shards}");
                let mut args = map.to_vec();
                args.extend(["--shard", &spec, "--shard-samples", "--out", &dir]);
                ok(&args);
                dir
            })
            .collect();
        let merged = root.join(format!("merged-{shards}"));
        let mut args = vec!["merge", "--quiet"];
        args.extend(dirs.iter().map(String::as_str));
        args.extend(["--out", merged.to_str().unwrap()]);
        ok(&args);
        assert!(
            read(&full, "map.parquet") == read(&merged, "map.parquet"),
            "N = {shards}: map.parquet differs"
        );
        assert_eq!(summary(&full), summary(&merged), "N = {shards}");
        if shards == 3 {
            // Shards of samples do not merge partially, nor with shards of points.
            let out = root.join("refused");
            let out = out.to_str().unwrap();
            let (code, err) =
                drillstring(&["merge", &dirs[0], &dirs[2], "--partial", "--out", out]);
            assert_eq!(code, 2, "{err}");
            assert!(err.contains("cannot be merged partially"), "{err}");
            let points = root.join("points-1-of-3");
            let mut args = map.to_vec();
            args.extend(["--shard", "1/3", "--out", points.to_str().unwrap()]);
            ok(&args);
            let (code, err) = drillstring(&[
                "merge",
                &dirs[0],
                points.to_str().unwrap(),
                &dirs[2],
                "--out",
                out,
            ]);
            assert_eq!(code, 2, "{err}");
            assert!(err.contains("differs"), "{err}");
        }
    }
    // --shard-samples needs --shard and a stochastic map.
    let (code, err) = drillstring(&["map", "--shard-samples", "--samples", "4"]);
    assert_eq!(code, 2, "{err}");
    let _ = std::fs::remove_dir_all(&root);
}
