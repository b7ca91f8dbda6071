use drillstring::config::Case;
use drillstring::ensemble::*;
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let toml = format!(
        "[operation]\nweight_on_bit = \"{} kN\"\n[stochastic]\nscheme = \"{}\"\nprocess = \"{}\"\ndt = {}\n",
        args[1], args[2], args[3], args[5]
    );
    let case = Case::from_toml(&toml).unwrap();
    let n: u64 = args[4].parse().unwrap();
    let t = std::time::Instant::now();
    let mc = MonteCarlo::new(&case, &case.stochastic.process).unwrap();
    let tw = t.elapsed().as_secs_f64();
    let t = std::time::Instant::now();
    let samples = run_samples(&mc, 0..n, &|| {});
    let el = t.elapsed().as_secs_f64();
    let stats = EnsembleStatistics::new(&samples, &mc.output_times());
    let el2 = t.elapsed().as_secs_f64() - el;
    let (total, _) = mc.steps();
    println!(
        "warmup {:.2}s det Sss {:.2}; {} samples {:.2}s ({:.3e} sample-steps/s), reduce {:.2}s; Sss mean {:.2} std {:.2} cov {:.2}% min {:.2} failed {} rev {}",
        tw,
        mc.deterministic_severity_pct,
        n,
        el,
        (n * total) as f64 / el,
        el2,
        stats.severity.mean,
        stats.severity.std,
        stats.severity.cov_pct,
        stats.severity.min,
        stats.failures.len(),
        stats.any_axial_reversal
    );
    for f in stats.failures.iter().take(5) {
        println!("  fail {:?}", f);
    }
}
