//! Throughput benchmarks of SPEC §6, release build: `cargo bench -p drillstring`.
//!
//! Prints wall time and work per second (steps/s, sample-steps/s) and the peak resident memory,
//! so regressions show. `DRILLSTRING_BENCH_SAMPLES` sets the Monte Carlo sample count
//! (default 1000, the SPEC's target case); `DRILLSTRING_BENCH_REPEATS` the deterministic repeats.
//! `DRILLSTRING_BENCH_SKETCH_SAMPLES` (default 8192) sizes the sketch's rank-error measurement.
//! A plain argument keeps only the benchmarks whose name contains it:
//! `cargo bench -p drillstring -- "Monte Carlo ou"`.

use drillstring::config::Case;
use drillstring::ensemble::{
    EnsembleSketch, EnsembleStatistics, MonteCarlo, SampleResult, run_samples, shard_range,
};
use drillstring::simulate::{Model, simulate};
use drillstring::sketch::DEFAULT_SKETCH_CAPACITY;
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

/// Distance (in ranks) of `v` from the R-7 target position of `p` in the sorted `column`.
fn rank_error(sorted: &[f64], v: f64, p: f64) -> f64 {
    let h = (sorted.len() - 1) as f64 * p;
    let below = sorted.partition_point(|&x| x < v) as f64;
    let at_or_below = sorted.partition_point(|&x| x <= v) as f64;
    (below - h).max(h - (at_or_below - 1.0)).max(0.0)
}

/// The envelope quantiles of `--envelope-sketch` against the exact ones of the same samples:
/// the largest measured rank error over every output time, beside the sketch's own bound.
fn sketch_rank_error(samples: u64, shards: u64) {
    let case = Case::from_toml("[stochastic]\nprocess = \"ou\"\nduration = 20").expect("case");
    let mc = MonteCarlo::new(&case, &case.stochastic.process).expect("warm-up");
    let time = mc.output_times();
    let all = run_samples(&mc, 0..samples, &|| {});
    let exact = EnsembleStatistics::new(&all, &time);
    for capacity in [256, DEFAULT_SKETCH_CAPACITY] {
        let mut sketch = EnsembleSketch::new(&time, capacity);
        for k in 0..shards {
            let range = shard_range(samples, k, shards).expect("shard");
            let mut part = EnsembleSketch::new(&time, capacity);
            all[range.start as usize..range.end as usize]
                .iter()
                .for_each(|s| part.push(s));
            sketch.merge(&part);
        }
        let sketched = EnsembleStatistics::with_sketch(&all, &time, &sketch);
        let (mut worst, mut total, mut count) = (0.0f64, 0.0, 0usize);
        let completed: Vec<&SampleResult> = all.iter().filter(|s| s.completed()).collect();
        for k in 0..sketched.time.len() {
            let mut column: Vec<f64> = completed
                .iter()
                .map(|s| f64::from(s.trace.bit_speed[k]))
                .collect();
            column.sort_by(f64::total_cmp);
            for (p, q) in [
                (0.025, &sketched.bit_speed.q025),
                (0.975, &sketched.bit_speed.q975),
            ] {
                let e = rank_error(&column, q[k], p);
                worst = worst.max(e);
                total += e;
                count += 1;
            }
        }
        let n = completed.len() as f64;
        let same_moments = sketched.bit_speed.mean == exact.bit_speed.mean
            && sketched.bit_speed.std == exact.bit_speed.std;
        println!(
            "sketch rank error, OU {samples} × 20 s in {shards} shards, capacity {capacity:>4}: \
             bound {:.2e}, measured max {:.2e}, mean {:.2e} (fraction of samples, bit-speed \
             2.5/97.5 % at {} times); mean/std bit-identical: {same_moments}",
            sketch.rank_error_bound(),
            worst / n,
            total / count as f64 / n,
            sketched.time.len()
        );
    }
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
    if selected("sketch rank error") {
        sketch_rank_error(env_u64("DRILLSTRING_BENCH_SKETCH_SAMPLES", 8192), 8);
    }
    if let Some(mib) = peak_rss_mib() {
        println!("peak resident memory: {mib:.0} MiB");
    }
}
