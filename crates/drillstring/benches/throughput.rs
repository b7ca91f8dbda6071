//! Throughput benchmarks of SPEC §6, release build: `cargo bench -p drillstring`.
//!
//! Prints wall time and work per second (steps/s, sample-steps/s) and the peak resident memory,
//! so regressions show. `DRILLSTRING_BENCH_SAMPLES` sets the Monte Carlo sample count
//! (default 1000, the SPEC's target case); `DRILLSTRING_BENCH_REPEATS` the deterministic repeats.
//! A plain argument keeps only the benchmarks whose name contains it:
//! `cargo bench -p drillstring -- "Monte Carlo ou"`.

use drillstring::config::Case;
use drillstring::ensemble::{EnsembleStatistics, MonteCarlo, run_samples};
use drillstring::simulate::{Model, simulate};
use std::time::Instant;

fn env_u64(key: &str, default: u64) -> u64 {
    std::env::var(key)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// Peak resident set size of this process, MiB (Linux; None elsewhere).
fn peak_rss_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}

fn deterministic(label: &str, toml: &str, repeats: u64) {
    let case = Case::from_toml(toml).expect("benchmark case");
    let model = Model::new(&case).unwrap();
    let mut times = Vec::new();
    let mut steps = 0;
    for _ in 0..repeats {
        let start = Instant::now();
        let sim = simulate(&model, &mut |_| {}).expect("benchmark run");
        times.push(start.elapsed().as_secs_f64());
        steps = sim.stats.steps;
    }
    times.sort_by(f64::total_cmp);
    let median = times[times.len() / 2];
    println!(
        "{label:<34} {:>8.3} s (median of {repeats})  {:>9} steps  {:>10.3e} steps/s",
        median,
        steps,
        steps as f64 / median
    );
}

fn main() {
    // `cargo bench` passes `--bench`; any other argument is a name filter.
    let filter = std::env::args()
        .skip(1)
        .find(|a| !a.starts_with("--"))
        .unwrap_or_default();
    let selected = |name: &str| name.contains(filter.as_str());
    let repeats = env_u64("DRILLSTRING_BENCH_REPEATS", 5);
    println!("threads: {}", rayon::current_num_threads());
    let reduced = "reduced model, 250 s, 100 kN";
    if selected(reduced) {
        deterministic(reduced, "", repeats);
    }
    let full = "full 98-DOF model, 250 s, 100 kN";
    if selected(full) {
        deterministic(full, "[model]\nkind = \"full\"", repeats.min(3));
    }

    let stability = "stability, 25 speeds × 100 W̄ob";
    if selected(stability) {
        let model = Model::new(&Case::default()).expect("default case");
        let speeds: Vec<f64> = (0..25)
            .map(|i| (40.0 + 5.0 * i as f64) * std::f64::consts::PI / 30.0)
            .collect();
        let mut times = Vec::new();
        let mut eigenproblems = 0;
        for _ in 0..repeats {
            let start = Instant::now();
            let scans = drillstring::stability::scan_weight_on_bit(
                &model,
                drillstring::config::ModelKind::Reduced,
                &speeds,
                None,
            )
            .expect("stability scan");
            times.push(start.elapsed().as_secs_f64());
            eigenproblems = scans
                .iter()
                .map(|s| s.scan.points.len() + 20 * s.scan.crossings.len())
                .sum::<usize>();
        }
        times.sort_by(f64::total_cmp);
        let median = times[times.len() / 2];
        println!(
            "{stability:<34} {median:>8.3} s (median of {repeats})  ≈ {eigenproblems} reduced \
             spectra + 50 full-model checks"
        );
    }

    let samples = env_u64("DRILLSTRING_BENCH_SAMPLES", 1000);
    for process in ["ou", "cp"] {
        if !selected(&format!("Monte Carlo {process}")) {
            continue;
        }
        let case = Case::from_toml(&format!(
            "[stochastic]\nprocess = \"{process}\"\nsamples = {samples}"
        ))
        .expect("benchmark case");
        let start = Instant::now();
        let mc = MonteCarlo::new(&case, &case.stochastic.process).expect("warm-up");
        let warm = start.elapsed().as_secs_f64();
        let loop_start = Instant::now();
        let results = run_samples(&mc, 0..samples, &|| {});
        let sample_loop = loop_start.elapsed().as_secs_f64();
        let stats = EnsembleStatistics::new(&results, &mc.output_times());
        let total = start.elapsed().as_secs_f64();
        let (steps, _) = mc.steps();
        println!(
            "Monte Carlo {process}, {samples} × 250 s, Δ = 5e-4: {total:>7.2} s (warm-up {warm:.2} s, samples {sample_loop:.2} s, \
             statistics {:.2} s)  {:>10.3e} sample-steps/s  S_ss mean {:.2} %  failed {}",
            total - warm - sample_loop,
            (samples * steps) as f64 / sample_loop,
            stats.severity.mean,
            stats.failures.len()
        );
    }
    if let Some(mib) = peak_rss_mib() {
        println!("peak resident memory: {mib:.0} MiB");
    }
}
