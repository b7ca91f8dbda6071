//! Throughput benchmarks of SPEC §6, release build: `cargo bench -p drillstring`.
//!
//! Prints wall time and work per second (steps/s, sample-steps/s) and the peak resident memory,
//! so regressions show. `DRILLSTRING_BENCH_SAMPLES` sets the Monte Carlo sample count
//! (default 1000, the SPEC's target case); `DRILLSTRING_BENCH_REPEATS` the repeats (the best,
//! or for the deterministic runs the median, is printed). `DRILLSTRING_BENCH_SKETCH_SAMPLES`
//! (default 8192) sizes the sketch's rank-error measurement. A plain argument keeps only the
//! benchmarks whose name contains it: `cargo bench -p drillstring -- "Monte Carlo ou"`.
//!
//! The lock-step kernel is measured on every instruction set the CPU has (`DRILLSTRING_ISA`,
//! e.g. `avx2,avx,portable`, picks some), on one thread over `DRILLSTRING_BENCH_LANE_SAMPLES`
//! samples (default 32), with its fraction of the compute floor: the kernel's floating-point
//! operations per sample-step (+, −, ×, ÷, √, counted once by running one sample on a counting
//! lane type) over the core's peak without fused multiply–adds (two vector operations per cycle
//! at the clock of /proc/cpuinfo). The noise generator (Philox and Box–Muller) is not counted.

use drillstring::bit_rock::TuckerWang;
use drillstring::config::{Case, ProcessSettings};
use drillstring::ensemble::{
    EnsembleSketch, EnsembleStatistics, MonteCarlo, SampleResult, run_samples, shard_range,
};
use drillstring::lanes::{InstructionSet, Lanes, Mask, Vector};
use drillstring::process::{CoupledProcess, LaneProcess, OrnsteinUhlenbeck, Process};
use drillstring::rng::NoiseStream;
use drillstring::simulate::{Model, simulate};
use drillstring::sketch::DEFAULT_SKETCH_CAPACITY;
use drillstring::stochastic::{ExponentialLanes, Lockstep, StochasticDrillString};
use std::cell::Cell;
use std::ops::{Add, AddAssign, Div, Mul, Neg, Sub, SubAssign};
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

/// The core clock, Hz, as /proc/cpuinfo reports it (Linux; None elsewhere).
fn clock_hz() -> Option<f64> {
    let info = std::fs::read_to_string("/proc/cpuinfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("cpu MHz"))?;
    let mhz: f64 = line.split(':').nth(1)?.trim().parse().ok()?;
    Some(mhz * 1e6)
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

thread_local! {
    static FLOPS: Cell<u64> = const { Cell::new(0) };
}

fn count(n: u64) {
    FLOPS.with(|f| f.set(f.get() + n));
}

/// One lane that counts its floating-point operations.
#[derive(Debug, Clone, Copy)]
struct Counted(f64);

macro_rules! counted_operator {
    ($trait:ident, $method:ident, $op:tt) => {
        impl $trait for Counted {
            type Output = Counted;
            fn $method(self, rhs: Counted) -> Counted {
                count(1);
                Counted(self.0 $op rhs.0)
            }
        }
        impl $trait<f64> for Counted {
            type Output = Counted;
            fn $method(self, rhs: f64) -> Counted {
                count(1);
                Counted(self.0 $op rhs)
            }
        }
    };
}

counted_operator!(Add, add, +);
counted_operator!(Sub, sub, -);
counted_operator!(Mul, mul, *);
counted_operator!(Div, div, /);

impl AddAssign for Counted {
    fn add_assign(&mut self, rhs: Counted) {
        *self = *self + rhs;
    }
}

impl SubAssign for Counted {
    fn sub_assign(&mut self, rhs: Counted) {
        *self = *self - rhs;
    }
}

impl Neg for Counted {
    type Output = Counted;
    fn neg(self) -> Counted {
        Counted(-self.0)
    }
}

impl Vector<1> for Counted {
    type Mask = Mask<1>;
    fn splat(value: f64) -> Self {
        Counted(value)
    }
    fn from_lanes(lanes: Lanes<1>) -> Self {
        Counted(lanes.get())
    }
    fn to_lanes(self) -> Lanes<1> {
        Lanes([self.0])
    }
    fn sqrt(self) -> Self {
        count(1);
        Counted(self.0.sqrt())
    }
    fn abs(self) -> Self {
        Counted(self.0.abs())
    }
    fn lt(self, other: Self) -> Mask<1> {
        Mask([self.0 < other.0])
    }
    fn le(self, other: Self) -> Mask<1> {
        Mask([self.0 <= other.0])
    }
    fn equals(self, other: Self) -> Mask<1> {
        Mask([self.0 == other.0])
    }
    fn is_finite(self) -> Mask<1> {
        Mask([self.0.is_finite()])
    }
    fn select(mask: Mask<1>, yes: Self, no: Self) -> Self {
        if mask.0[0] { yes } else { no }
    }
    fn power_of_two(k: Self) -> Self {
        Counted(Lanes::<1>::power_of_two(Lanes([k.0])).get())
    }
}

/// Floating-point operations of one step of the default scheme, averaged over `steps` steps of
/// sample 0 of `mc`.
fn flops_per_step<P: Process + LaneProcess>(mc: &MonteCarlo, process: &P, steps: u64) -> f64 {
    let case = &mc.case;
    let law = TuckerWang::from_settings(&case.bit_rock, case.operation.weight_on_bit)
        .expect("the default law is Tucker–Wang");
    let sys = StochasticDrillString {
        model: &mc.model,
        law: &law,
        process,
        cutting_ratio: mc.cutting_ratio,
        offset: process.h(),
    };
    let dt = case.stochastic.dt;
    let mut lanes = ExponentialLanes::<1, Counted, _, _>::new(
        sys,
        dt,
        mc.start_time,
        &mc.start_state,
        Lanes([0.0]),
    );
    let mut noise = NoiseStream::new(case.stochastic.seed, 0, 0);
    FLOPS.with(|f| f.set(0));
    for _ in 0..steps {
        lanes.step(Lanes([noise.next_normal()]));
    }
    FLOPS.with(Cell::get) as f64 / steps as f64
}

/// The lock-step kernel on one thread and one instruction set: the best of `repeats` runs.
fn lane_throughput(mc: &mut MonteCarlo, set: InstructionSet, samples: u64, repeats: u64) -> f64 {
    mc.set_instruction_set(set).expect("an available set");
    let (steps, _) = mc.steps();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("one thread");
    (0..repeats)
        .map(|_| {
            let start = Instant::now();
            pool.install(|| run_samples(mc, 0..samples, &|| {}));
            (samples * steps) as f64 / start.elapsed().as_secs_f64()
        })
        .fold(0.0, f64::max)
}

fn instruction_sets() -> Vec<InstructionSet> {
    match std::env::var("DRILLSTRING_ISA") {
        Ok(list) => list
            .split(',')
            .map(|name| {
                InstructionSet::from_name(name.trim())
                    .filter(|set| set.is_available())
                    .unwrap_or_else(|| {
                        panic!("DRILLSTRING_ISA: \"{name}\" is not a set this CPU has (avx512, avx2, avx, portable)")
                    })
            })
            .collect(),
        Err(_) => InstructionSet::available(),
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
    let soft = "reduced model, soft-torque, 250 s, 100 kN";
    if selected(soft) {
        deterministic(soft, "[top_drive]\nkind = \"soft-torque\"", repeats);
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

    let sets = instruction_sets();
    let lane_samples = env_u64("DRILLSTRING_BENCH_LANE_SAMPLES", 32);
    for process in ["ou", "cp"] {
        if !selected(&format!("lock-step kernel {process}")) {
            continue;
        }
        let case = Case::from_toml(&format!("[stochastic]\nprocess = \"{process}\""))
            .expect("benchmark case");
        let mut mc = MonteCarlo::new(&case, &case.stochastic.process).expect("warm-up");
        let flops = match case.stochastic.process {
            ProcessSettings::OrnsteinUhlenbeck { b1, b2 } => {
                flops_per_step(&mc, &OrnsteinUhlenbeck::new(b1, b2).expect("OU"), 20_000)
            }
            ProcessSettings::Coupled { nu1, nu2 } => {
                flops_per_step(&mc, &CoupledProcess::new(nu1, nu2).expect("CP"), 20_000)
            }
        };
        println!(
            "lock-step kernel {process}: {flops:.0} flops per sample-step; one thread, \
             {lane_samples} × 250 s, best of {repeats}"
        );
        for &set in &sets {
            let rate = lane_throughput(&mut mc, set, lane_samples, repeats);
            let width = set.register_lanes() as f64;
            let floor = clock_hz().map(|hz| rate * flops / (2.0 * width * hz));
            println!(
                "  {:<9} {rate:>10.3e} sample-steps/s  {:>10.3e} per f64 register lane  \
                 compute floor {}",
                set.name(),
                rate / width,
                floor.map_or("unknown".into(), |f| format!("{:.1} %", 100.0 * f))
            );
        }
    }

    let samples = env_u64("DRILLSTRING_BENCH_SAMPLES", 1000);
    // The top drive's [top_drive] keys after its kind.
    let limited = "torque_limit = \"6 kN m\"";
    for (process, drive, keys, law) in [
        ("ou", "constant-speed", "", "tucker-wang"),
        ("cp", "constant-speed", "", "tucker-wang"),
        ("ou", "soft-torque", "", "tucker-wang"),
        ("cp", "soft-torque", "", "tucker-wang"),
        ("ou", "pi", limited, "tucker-wang"),
        ("ou", "constant-speed", "", "rgd"),
        ("cp", "constant-speed", "", "rgd"),
    ] {
        let label = match (drive, keys.is_empty(), law) {
            ("constant-speed", _, "tucker-wang") => format!("Monte Carlo {process}"),
            (_, true, "tucker-wang") => format!("Monte Carlo {process} {drive}"),
            (_, false, _) => format!("Monte Carlo {process} {drive} {keys}"),
            _ => format!("Monte Carlo {process} {law}"),
        };
        if !selected(&label) {
            continue;
        }
        let case = Case::from_toml(&format!(
            "[stochastic]\nprocess = \"{process}\"\nsamples = {samples}\n\
             [top_drive]\nkind = \"{drive}\"\n{keys}\n[bit_rock]\nlaw = \"{law}\""
        ))
        .expect("benchmark case");
        // The top drive's and the RGD law's runs on the fastest set only: the kernel is the same
        // per set (the RGD law and its history are evaluated lane by lane).
        let sets = if drive == "constant-speed" && law == "tucker-wang" {
            &sets[..]
        } else {
            &sets[..1]
        };
        for &set in sets {
            let start = Instant::now();
            let mut mc = MonteCarlo::new(&case, &case.stochastic.process).expect("warm-up");
            mc.set_instruction_set(set).expect("an available set");
            let warm = start.elapsed().as_secs_f64();
            let loop_start = Instant::now();
            let results = run_samples(&mc, 0..samples, &|| {});
            let sample_loop = loop_start.elapsed().as_secs_f64();
            let stats = EnsembleStatistics::new(&results, &mc.output_times());
            let total = start.elapsed().as_secs_f64();
            let (steps, _) = mc.steps();
            println!(
                "{label} {}, {samples} × 250 s, Δ = 5e-4: {total:>7.2} s (warm-up {warm:.2} s, \
                 samples {sample_loop:.2} s, statistics {:.2} s)  {:>10.3e} sample-steps/s  \
                 S_ss mean {:.2} %  failed {}",
                set.name(),
                total - warm - sample_loop,
                (samples * steps) as f64 / sample_loop,
                stats.severity.mean,
                stats.failures.len()
            );
        }
    }
    if selected("sketch rank error") {
        sketch_rank_error(env_u64("DRILLSTRING_BENCH_SKETCH_SAMPLES", 8192), 8);
    }
    if let Some(mib) = peak_rss_mib() {
        println!("peak resident memory: {mib:.0} MiB");
    }
}
