//! Monte Carlo ensembles as three hooks (STYLE example 3): how to build and run sample i
//! ([`MonteCarlo::run_sample`]), what to keep from it ([`SampleResult`]), how to reduce
//! ([`EnsembleStatistics::new`]). Scheduling ([`run_samples`], rayon) never changes the numbers:
//! sample i's noise is a pure function of (seed, i) and every reduction runs in sample order, so
//! results are bit-identical for any thread count and any split of the sample range
//! ([`merge`]).
//!
//! Protocol of Section 4.3.2 (SPEC §2): a deterministic warm-up (run once, shared by all
//! samples) whose end state starts every sample; H starts from a pre-simulation at constant bit
//! speed Ω so it is already stationary; then the stochastic run, over which the stick-slip
//! severity of each sample is taken.

use crate::bit_rock::{BitHistory, BitRockLaw, LaneLaw, TuckerWang, law_from_settings};
use crate::coefficient::{CuttingCoefficient, CuttingCoefficientSummary};
use crate::columns::{Column, Columns};
use crate::config::{BitRockSettings, Case, ProcessSettings};
use crate::exact::{DecodeError, ExactMoments, take_u64};
use crate::integrate::{IntegrationError, StateSpan, solve};
use crate::lanes::{InstructionSet, Lanes, Mask, Vector};
#[cfg(target_arch = "x86_64")]
use crate::lanes::{avx, avx512};
use crate::process::{
    CoupledProcess, LaneProcess, OrnsteinUhlenbeck, Process, ProcessError, presimulate,
};
use crate::reduced::ReducedModel;
use crate::resources::{self, MemoryError};
use crate::rng::{LaneNoise, NoiseStream};
use crate::simulate::{Model, ModelError, ModelWarning, tolerances};
use crate::sketch::QuantileSketch;
use crate::stats::{self, Ecdf};
use crate::stochastic::{
    DelayedExplicitSample, DelayedLanes, ExplicitSample, ExplicitScheme, ExponentialLanes,
    LaneObservation, Lockstep, SampleState, SchemeChoice, StochasticDrillString, load_of,
};
use crate::system::DrillString;
use rayon::prelude::*;

/// Stream ids inside a sample's counter space.
const WIENER_STREAM: u32 = 0;
const PRESIMULATION_STREAM: u32 = 1;

/// Why an ensemble could not be set up.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EnsembleError {
    /// The deterministic warm-up failed.
    #[error("deterministic warm-up failed: {0}")]
    Warmup(#[from] IntegrationError),
    /// Bad process parameters.
    #[error(transparent)]
    Process(#[from] ProcessError),
    /// The case's scheme name is unknown.
    #[error("unknown SDE scheme \"{0}\"")]
    Scheme(String),
    /// The case cannot be modelled.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// The ensemble would not fit in the memory the case allows.
    #[error(transparent)]
    Memory(#[from] MemoryError),
}

impl EnsembleError {
    /// Whether the case is to blame (rather than a failed warm-up).
    pub fn is_bad_input(&self) -> bool {
        !matches!(self, EnsembleError::Warmup(_))
    }
}

/// How a sample ended.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[serde(tag = "status", rename_all = "snake_case")]
pub enum SampleStatus {
    /// Ran to the end.
    Completed,
    /// Stopped early; excluded from the statistics and listed with its reason.
    Failed {
        /// Time of failure, s.
        time: f64,
        /// Why.
        reason: String,
    },
}

/// Decimated signals of one sample, f32 to keep 1000 samples well inside memory.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Trace {
    /// Bit speed, rad/s.
    pub bit_speed: Vec<f32>,
    /// Bit axial speed, m/s.
    pub bit_axial_speed: Vec<f32>,
    /// Torque on bit, N m.
    pub torque_on_bit: Vec<f32>,
    /// The coefficient H drives ([`CuttingCoefficient`]): A4, N rad, or RGD's ε, Pa.
    pub cutting_coefficient: Vec<f32>,
}

/// What is kept of one sample.
#[derive(Debug, Clone, PartialEq)]
pub struct SampleResult {
    /// Sample index i.
    pub index: u64,
    /// Completed or failed.
    pub status: SampleStatus,
    /// S_ss over the stochastic window, Eq (3.44), % (over the part run if failed).
    pub stick_slip_severity_pct: f64,
    /// Extreme bit speeds at full resolution, rad/s.
    pub min_bit_speed: f64,
    /// Largest bit speed, rad/s.
    pub max_bit_speed: f64,
    /// Smallest bit axial speed, m/s.
    pub min_bit_axial_speed: f64,
    /// ∫ θ̇_bit² dt over the window (the integrand of conv(n_s), Eq 4.32), rad²/s.
    pub bit_speed_energy: f64,
    /// Top-speed fluctuation (max − min)/(2 Ω) over the window at the output interval, % (zero
    /// for a prescribed top).
    pub top_speed_fluctuation_pct: f64,
    /// Smallest torque applied at the top over the window at the output interval (a top
    /// drive's delivered motor torque, or the torque imposing a prescribed speed), N m.
    pub min_top_torque: f64,
    /// Largest torque applied at the top, as [`Self::min_top_torque`], N m.
    pub max_top_torque: f64,
    /// Initial H from the pre-simulation.
    pub initial_process_value: f64,
    /// Decimated signals.
    pub trace: Trace,
}

impl SampleResult {
    /// Whether the sample completed.
    pub fn completed(&self) -> bool {
        self.status == SampleStatus::Completed
    }
}

/// Which process drives A4.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AnyProcess {
    /// Ornstein–Uhlenbeck.
    Ou(OrnsteinUhlenbeck),
    /// Coupled process.
    Cp(CoupledProcess),
}

impl AnyProcess {
    /// Builds the process of `settings`.
    pub fn new(settings: &ProcessSettings) -> Result<AnyProcess, ProcessError> {
        Ok(match *settings {
            ProcessSettings::OrnsteinUhlenbeck { b1, b2 } => {
                AnyProcess::Ou(OrnsteinUhlenbeck::new(b1, b2)?)
            }
            ProcessSettings::Coupled { nu1, nu2 } => AnyProcess::Cp(CoupledProcess::new(nu1, nu2)?),
        })
    }

    /// The process as a trait object.
    pub fn as_process(&self) -> &(dyn Process + Sync) {
        match self {
            AnyProcess::Ou(p) => p,
            AnyProcess::Cp(p) => p,
        }
    }

    /// "ou" or "cp".
    pub fn key(&self) -> &'static str {
        match self {
            AnyProcess::Ou(_) => "ou",
            AnyProcess::Cp(_) => "cp",
        }
    }
}

/// A Monte Carlo study: everything shared by the samples.
#[derive(Debug)]
pub struct MonteCarlo {
    /// The case.
    pub case: Case,
    /// The reduced model.
    pub model: ReducedModel,
    /// Bit–rock law at the case's W̄ob.
    pub law: Box<dyn BitRockLaw>,
    /// The same law as a concrete type when it is Tucker–Wang (the fast path).
    tucker_wang: Option<TuckerWang>,
    /// The process.
    pub process: AnyProcess,
    /// The scheme.
    pub scheme: SchemeChoice,
    /// a4m / a4.
    pub cutting_ratio: f64,
    /// Warm-up end time, s.
    pub start_time: f64,
    /// Warm-up end state ξ.
    pub start_state: Vec<f64>,
    /// The bit's past at the end of the warm-up, for a law with memory: each sample starts
    /// from a copy and writes its own.
    pub start_history: Option<BitHistory>,
    /// Deterministic continuation over the stochastic window (A4 ≡ a4m): bit speed at every
    /// output time, rad/s.
    pub deterministic_bit_speed: Vec<f64>,
    /// S_ss of the deterministic continuation over the same window, %.
    pub deterministic_severity_pct: f64,
    /// States outside the model's validity that the case reaches.
    pub warnings: Vec<ModelWarning>,
    /// The vector instructions of the default scheme: the widest the CPU has unless
    /// [`Self::set_instruction_set`] chose another (the numbers are the same).
    instruction_set: InstructionSet,
}

/// An instruction set this CPU cannot run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("this CPU cannot run the {} instruction set (available: {available})", .requested.name())]
pub struct UnavailableInstructionSet {
    /// The set asked for.
    pub requested: InstructionSet,
    /// The widest set the CPU has.
    pub available: &'static str,
}

/// A batch of the default scheme on lane type `$lanes`, compiled with the target features
/// `$features` so that everything it inlines uses them. The batch runs as
/// [`BATCH_LANES`]/`$width` batches of `$width` lanes one after the other (`$width` is
/// [`BATCH_LANES`] unless given; a lane's numbers do not depend on it). Calling it is `unsafe`:
/// the caller checks that the CPU has the features. x86-64 only.
macro_rules! instruction_set_kernel {
    ($(#[$doc:meta])* $name:ident, $features:literal, $lanes:ty) => {
        instruction_set_kernel!($(#[$doc])* $name, $features, $lanes, BATCH_LANES);
    };
    ($(#[$doc:meta])* $name:ident, $features:literal, $lanes:ty, $width:expr) => {
        $(#[$doc])*
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $features)]
        fn $name<Law, P>(
            &self,
            law: &Law,
            process: &P,
            indices: [u64; BATCH_LANES],
            run: &RunSpec,
        ) -> [SampleResult; BATCH_LANES]
        where
            Law: BitRockLaw + LaneLaw + ?Sized,
            P: Process + LaneProcess,
        {
            let mut results = Vec::with_capacity(BATCH_LANES);
            for part in indices.chunks_exact($width) {
                let mut lanes = [0; $width];
                lanes.copy_from_slice(part);
                results.extend(
                    self.run_exponential_lanes::<_, _, { $width }, $lanes>(law, process, lanes, run),
                );
            }
            match results.try_into() {
                Ok(all) => all,
                Err(_) => unreachable!("{BATCH_LANES} is a multiple of {}", $width),
            }
        }
    };
}

impl MonteCarlo {
    /// Runs the deterministic warm-up and continuation once for `process`.
    pub fn new(case: &Case, process: &ProcessSettings) -> Result<MonteCarlo, EnsembleError> {
        MonteCarlo::holding(case, process, case.stochastic.samples as u64)
    }

    /// As [`MonteCarlo::new`] for a run that holds the traces of `held` samples at once (a
    /// streamed run or a shard holds one chunk, not the whole ensemble): the memory check is
    /// made for those.
    pub fn holding(
        case: &Case,
        process: &ProcessSettings,
        held: u64,
    ) -> Result<MonteCarlo, EnsembleError> {
        let process = AnyProcess::new(process)?;
        let st = &case.stochastic;
        let scheme = SchemeChoice::from_name(&st.scheme)
            .ok_or_else(|| EnsembleError::Scheme(st.scheme.clone()))?;
        resources::check_ensemble(case, held)?;
        let built = Model::new(case)?;
        let mut system = built.reduced_system();
        let model = system.model().clone();
        let y0 = system.initial_state(case.operation.initial_axial_speed);
        let tol = tolerances(case);
        let warm = solve(
            &mut system,
            StateSpan {
                t0: 0.0,
                t_end: st.warmup,
                dt_out: st.warmup.max(1e-3),
                y0: &y0,
            },
            &tol,
            &mut |_, _, _| true,
        )?;
        let cutting_ratio = match case.bit_rock {
            BitRockSettings::TuckerWang { a4, .. } if a4 != 0.0 => st.a4m / a4,
            _ => 1.0,
        };
        // A law with memory: every sample starts from the warm-up's past of the bit.
        let start_history = system.history().cloned();
        system.set_cutting_factor(cutting_ratio);
        let mut deterministic_bit_speed = Vec::new();
        let model_ref = &model;
        solve(
            &mut system,
            StateSpan {
                t0: warm.time,
                t_end: warm.time + st.duration,
                dt_out: st.output_interval,
                y0: &warm.y,
            },
            &tol,
            &mut |_, _, y| {
                deterministic_bit_speed.push(model_ref.bit_motion(y).angular_speed);
                true
            },
        )?;
        let deterministic_severity_pct =
            stats::stick_slip_severity(&deterministic_bit_speed, case.operation.top_speed);
        let start_state = warm.y;
        Ok(MonteCarlo {
            case: case.clone(),
            law: law_from_settings(&case.bit_rock, case.operation.weight_on_bit),
            tucker_wang: TuckerWang::from_settings(&case.bit_rock, case.operation.weight_on_bit),
            model,
            process,
            scheme,
            cutting_ratio,
            start_time: warm.time,
            start_state,
            start_history,
            deterministic_bit_speed,
            deterministic_severity_pct,
            warnings: built.warnings.clone(),
            instruction_set: InstructionSet::detect(),
        })
    }

    /// The vector instructions the default scheme runs on.
    pub fn instruction_set(&self) -> InstructionSet {
        self.instruction_set
    }

    /// Runs the default scheme on `set` (for benchmarks and comparisons; the numbers are the same
    /// on every set), if the CPU has it.
    pub fn set_instruction_set(
        &mut self,
        set: InstructionSet,
    ) -> Result<(), UnavailableInstructionSet> {
        if !set.is_available() {
            return Err(UnavailableInstructionSet {
                requested: set,
                available: InstructionSet::detect().name(),
            });
        }
        self.instruction_set = set;
        Ok(())
    }

    /// The SDE of this study.
    pub fn system(
        &self,
    ) -> StochasticDrillString<'_, dyn BitRockLaw + '_, dyn Process + Sync + '_> {
        StochasticDrillString {
            model: &self.model,
            law: self.law.as_ref(),
            process: self.process.as_process(),
            cutting_ratio: self.cutting_ratio,
            offset: self.process.as_process().h(),
        }
    }

    /// Steps per sample and steps between kept outputs.
    pub fn steps(&self) -> (u64, u64) {
        let st = &self.case.stochastic;
        let total = (st.duration / st.dt).round() as u64;
        let every = ((st.output_interval / st.dt).round() as u64).max(1);
        (total, every)
    }

    /// Output times of the kept traces, s.
    pub fn output_times(&self) -> Vec<f64> {
        let (total, every) = self.steps();
        let dt = self.case.stochastic.dt;
        (0..=total / every)
            .map(|k| self.start_time + (k * every) as f64 * dt)
            .collect()
    }

    /// Builds and runs sample `index`: a pure function of (seed, index).
    pub fn run_sample(&self, index: u64) -> SampleResult {
        let st = &self.case.stochastic;
        self.run_sample_with(index, self.scheme, st.dt, st.duration, 1)
    }

    /// Runs sample `index` with another scheme, step or duration. Each step's Wiener increment
    /// is the sum of `refinement` increments of the finer step dt/`refinement`, so runs at
    /// dt = Δ·k with refinement k all follow one Brownian path (for convergence studies).
    pub fn run_sample_with(
        &self,
        index: u64,
        scheme: SchemeChoice,
        dt: f64,
        duration: f64,
        refinement: u32,
    ) -> SampleResult {
        let run = RunSpec {
            scheme,
            dt,
            duration,
            refinement,
        };
        let mut results = self.run_batch(&[index], &run);
        results.swap_remove(0)
    }

    /// Runs the samples `indices` (in that order). The default scheme advances up to
    /// [`BATCH_LANES`] of them in lock-step; the result of each is the same as if it ran alone.
    fn run_batch(&self, indices: &[u64], run: &RunSpec) -> Vec<SampleResult> {
        match run.scheme {
            SchemeChoice::ExponentialImplicit => indices
                .chunks(BATCH_LANES)
                .flat_map(|chunk| {
                    // Pad a short batch with copies of its last sample; their results are dropped.
                    let lanes = std::array::from_fn(|l| chunk[l.min(chunk.len() - 1)]);
                    let mut results = Vec::from(self.run_exponential(lanes, run));
                    results.truncate(chunk.len());
                    results
                })
                .collect(),
            SchemeChoice::ModifiedHeun | SchemeChoice::EulerMaruyama => indices
                .iter()
                .map(|&index| self.run_explicit(index, run))
                .collect(),
        }
    }

    /// Monomorphizes the default scheme's hot loop for Tucker–Wang and each process: the same
    /// arithmetic as through the trait objects, without indirect calls.
    fn run_exponential(
        &self,
        indices: [u64; BATCH_LANES],
        run: &RunSpec,
    ) -> [SampleResult; BATCH_LANES] {
        match (&self.tucker_wang, &self.process) {
            (Some(law), AnyProcess::Ou(p)) => self.run_exponential_on(law, p, indices, run),
            (Some(law), AnyProcess::Cp(p)) => self.run_exponential_on(law, p, indices, run),
            (None, AnyProcess::Ou(p)) => {
                self.run_exponential_on(self.law.as_ref(), p, indices, run)
            }
            (None, AnyProcess::Cp(p)) => {
                self.run_exponential_on(self.law.as_ref(), p, indices, run)
            }
        }
    }

    /// Runs the lock-step kernel on the study's instruction set. The numbers are the same on
    /// every set (lane-wise IEEE arithmetic, see [`crate::lanes`]).
    fn run_exponential_on<Law, P>(
        &self,
        law: &Law,
        process: &P,
        indices: [u64; BATCH_LANES],
        run: &RunSpec,
    ) -> [SampleResult; BATCH_LANES]
    where
        Law: BitRockLaw + LaneLaw + ?Sized,
        P: Process + LaneProcess,
    {
        self.run_exponential_with(self.instruction_set, law, process, indices, run)
    }

    fn run_exponential_with<Law, P>(
        &self,
        isa: InstructionSet,
        law: &Law,
        process: &P,
        indices: [u64; BATCH_LANES],
        run: &RunSpec,
    ) -> [SampleResult; BATCH_LANES]
    where
        Law: BitRockLaw + LaneLaw + ?Sized,
        P: Process + LaneProcess,
    {
        // Checked where the set is chosen (`new`, `set_instruction_set`); an unavailable set
        // falls back to the portable lanes rather than executing instructions the CPU lacks.
        let isa = if isa.is_available() {
            isa
        } else {
            InstructionSet::Portable
        };
        match isa {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: the CPU has these AVX-512 subsets (checked above).
            InstructionSet::Avx512 => unsafe {
                self.run_exponential_avx512(law, process, indices, run)
            },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: the CPU has AVX2 and FMA (checked above).
            InstructionSet::Avx2 => unsafe {
                self.run_exponential_avx2(law, process, indices, run)
            },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: the CPU has AVX (checked above).
            InstructionSet::Avx => unsafe { self.run_exponential_avx(law, process, indices, run) },
            _ => self.run_exponential_lanes::<_, _, BATCH_LANES, Lanes<BATCH_LANES>>(
                law, process, indices, run,
            ),
        }
    }

    instruction_set_kernel!(
        /// The kernel on AVX-512 registers.
        run_exponential_avx512,
        "avx512f,avx512dq,avx512vl,avx512bw",
        avx512::F64x16
    );
    instruction_set_kernel!(
        /// The AVX2 kernel's lanes compiled for AVX alone (CPUs of 2011–2013): the same
        /// arithmetic; the noise generator's integer vectors are then 128 bits wide. One
        /// thread, Zen 3, 32 × 250 s: OU 3.28–3.32·10⁷ sample-steps/s and CP 2.87–2.95·10⁷,
        /// where the portable lanes compiled for AVX ran 2.61–2.71·10⁷ and 2.19–2.59·10⁷.
        run_exponential_avx,
        "avx",
        avx::F64x8,
        8
    );
    instruction_set_kernel!(
        /// The kernel on AVX2 registers, 8 lanes at a time: a value of 8 lanes fills two of the
        /// 16 registers, one of 16 lanes four, and the Newton solve's temporaries then spill to
        /// the stack. Measured on one thread (Zen 3, 32 × 250 s), 8 lanes run OU at
        /// 3.50–3.63·10⁷ sample-steps/s against 3.44–3.46·10⁷ for 16, CP at 3.36–3.44·10⁷
        /// against 3.10–3.12·10⁷, though they execute 17 % more instructions (the per-step
        /// bookkeeping is per batch); 4 lanes, 2.5·10⁷, lose to both.
        run_exponential_avx2,
        "avx2,fma",
        avx::F64x8,
        8
    );

    #[inline(always)]
    fn run_exponential_lanes<Law, P, const W: usize, V: Vector<W>>(
        &self,
        law: &Law,
        process: &P,
        indices: [u64; W],
        run: &RunSpec,
    ) -> [SampleResult; W]
    where
        Law: BitRockLaw + LaneLaw + ?Sized,
        P: Process + LaneProcess,
    {
        let sys = self.system_with(law, process);
        let h0 = indices.map(|i| self.initial_process_value(process, i));
        let (t0, start) = (self.start_time, &self.start_state);
        match &self.start_history {
            Some(history) => {
                let lanes =
                    DelayedLanes::<W, V, _, _>::new(sys, run.dt, t0, start, history, Lanes(h0));
                self.run_lockstep(lanes, indices, h0, run)
            }
            None => {
                let lanes = ExponentialLanes::<W, V, _, _>::new(sys, run.dt, t0, start, Lanes(h0));
                self.run_lockstep(lanes, indices, h0, run)
            }
        }
    }

    /// Sample `index` under an explicit scheme (one sample at a time).
    fn run_explicit(&self, index: u64, run: &RunSpec) -> SampleResult {
        let scheme = match run.scheme {
            SchemeChoice::EulerMaruyama => ExplicitScheme::EulerMaruyama,
            _ => ExplicitScheme::ModifiedHeun,
        };
        match (&self.tucker_wang, &self.process) {
            (Some(law), AnyProcess::Ou(p)) => self.run_explicit_on(law, p, scheme, index, run),
            (Some(law), AnyProcess::Cp(p)) => self.run_explicit_on(law, p, scheme, index, run),
            (None, AnyProcess::Ou(p)) => {
                self.run_explicit_on(self.law.as_ref(), p, scheme, index, run)
            }
            (None, AnyProcess::Cp(p)) => {
                self.run_explicit_on(self.law.as_ref(), p, scheme, index, run)
            }
        }
    }

    fn run_explicit_on<Law: BitRockLaw + ?Sized, P: Process>(
        &self,
        law: &Law,
        process: &P,
        scheme: ExplicitScheme,
        index: u64,
        run: &RunSpec,
    ) -> SampleResult {
        let sys = self.system_with(law, process);
        let h0 = self.initial_process_value(process, index);
        let mut x = self.start_state.clone();
        x.push(h0);
        if let Some(history) = &self.start_history {
            let sample = DelayedExplicitSample::new(
                sys,
                scheme,
                run.dt,
                self.start_time,
                x,
                history.clone(),
            );
            let [result] = self.run_lockstep(sample, [index], [h0], run);
            return result;
        }
        let (motion, load) = load_of(&sys, &x);
        let state = SampleState {
            time: self.start_time,
            x,
            motion,
            load,
        };
        let sample = ExplicitSample::new(sys, scheme, run.dt, state);
        let [result] = self.run_lockstep(sample, [index], [h0], run);
        result
    }

    fn system_with<'s, Law: BitRockLaw + ?Sized, P: Process>(
        &'s self,
        law: &'s Law,
        process: &'s P,
    ) -> StochasticDrillString<'s, Law, P> {
        StochasticDrillString {
            model: &self.model,
            law,
            process,
            cutting_ratio: self.cutting_ratio,
            offset: process.h(),
        }
    }

    /// H at the start of sample `index`: the pre-simulation of §4.3.2 from H = 0 over
    /// `presimulation` seconds at the constant bit speed Ω. With the bit speed constant the
    /// transition of H over the whole pre-simulation is Gaussian and known exactly, so it is
    /// taken in one step: the same law of H(15 s) as any number of smaller exact steps, from
    /// one normal of the sample's pre-simulation stream.
    fn initial_process_value<P: Process>(&self, process: &P, index: u64) -> f64 {
        let st = &self.case.stochastic;
        if st.presimulation == 0.0 {
            return 0.0;
        }
        let mut stream = NoiseStream::new(st.seed, index, PRESIMULATION_STREAM);
        let om = self.case.operation.top_speed;
        // The case is validated (finite Ω, positive finite duration): NaN here would make the
        // sample fail visibly rather than start from a wrong H.
        presimulate(process, om, st.presimulation, st.presimulation, &mut stream)
            .unwrap_or(f64::NAN)
    }

    /// The stochastic run of W samples advanced together by `scheme`, and what is kept of it.
    #[inline(always)]
    fn run_lockstep<const W: usize, S: Lockstep<W>>(
        &self,
        mut scheme: S,
        indices: [u64; W],
        h0: [f64; W],
        run: &RunSpec,
    ) -> [SampleResult; W] {
        let st = &self.case.stochastic;
        let RunSpec {
            dt,
            duration,
            refinement,
            ..
        } = *run;
        let om = self.case.operation.top_speed;
        let mut noise = LaneNoise::new(st.seed, indices, WIENER_STREAM);
        let total = (duration / dt).round() as u64;
        let every = ((st.output_interval / dt).round() as u64).max(1);
        let refinement = refinement.max(1);
        let normalization = 1.0 / f64::from(refinement).sqrt();
        let capacity = (total / every + 1) as usize;
        let mut traces: [Trace; W] = std::array::from_fn(|_| Trace {
            bit_speed: Vec::with_capacity(capacity),
            bit_axial_speed: Vec::with_capacity(capacity),
            torque_on_bit: Vec::with_capacity(capacity),
            cutting_coefficient: Vec::with_capacity(capacity),
        });
        let (coefficient, h) = (
            CuttingCoefficient::of(&self.case),
            self.process.as_process().h(),
        );
        let mut alive = Mask::<W>::splat(true);
        let record = |o: &LaneObservation<W>, alive: Mask<W>, traces: &mut [Trace; W]| {
            for (l, trace) in traces.iter_mut().enumerate() {
                if alive.0[l] {
                    let s = h + o.process_value.0[l];
                    trace.bit_speed.push(o.bit_speed.0[l] as f32);
                    trace.bit_axial_speed.push(o.bit_axial_speed.0[l] as f32);
                    trace.torque_on_bit.push(o.torque_on_bit.0[l] as f32);
                    trace.cutting_coefficient.push(coefficient.at(s) as f32);
                }
            }
        };
        let first = scheme.observe();
        record(&first, alive, &mut traces);
        let top = scheme.observe_top();
        let (mut min_top_w, mut max_top_w) = (top.speed, top.speed);
        let (mut min_top_t, mut max_top_t) = (top.torque, top.torque);
        let (mut min_w, mut max_w) = (first.bit_speed, first.bit_speed);
        let mut min_u = first.bit_axial_speed;
        let mut energy = Lanes::<W>::splat(0.0);
        let mut status: [SampleStatus; W] = std::array::from_fn(|_| SampleStatus::Completed);
        for step in 1..=total {
            let xi = if refinement == 1 {
                noise.next_normal()
            } else {
                let mut sum = Lanes::splat(0.0);
                for _ in 0..refinement {
                    sum += noise.next_normal();
                }
                sum * normalization
            };
            let failures = scheme.step(xi);
            for (l, failure) in failures.iter().enumerate() {
                if let Some(e) = failure {
                    alive.0[l] = false;
                    status[l] = SampleStatus::Failed {
                        time: scheme.time(),
                        reason: e.to_string(),
                    };
                }
            }
            if !alive.any() {
                break;
            }
            let o = scheme.observe();
            let (w, u) = (o.bit_speed, o.bit_axial_speed);
            min_w = Lanes::select(alive, min_w.min(w), min_w);
            max_w = Lanes::select(alive, max_w.max(w), max_w);
            min_u = Lanes::select(alive, min_u.min(u), min_u);
            energy = Lanes::select(alive, energy + w * w * dt, energy);
            if step % every == 0 {
                record(&o, alive, &mut traces);
                let top = scheme.observe_top();
                min_top_w = Lanes::select(alive, min_top_w.min(top.speed), min_top_w);
                max_top_w = Lanes::select(alive, max_top_w.max(top.speed), max_top_w);
                min_top_t = Lanes::select(alive, min_top_t.min(top.torque), min_top_t);
                max_top_t = Lanes::select(alive, max_top_t.max(top.torque), max_top_t);
            }
        }
        let mut traces = traces.into_iter();
        let mut status = status.into_iter();
        std::array::from_fn(|l| SampleResult {
            index: indices[l],
            status: status.next().unwrap_or(SampleStatus::Completed),
            stick_slip_severity_pct: (max_w.0[l] - min_w.0[l]) / (2.0 * om) * 100.0,
            min_bit_speed: min_w.0[l],
            max_bit_speed: max_w.0[l],
            min_bit_axial_speed: min_u.0[l],
            bit_speed_energy: energy.0[l],
            top_speed_fluctuation_pct: (max_top_w.0[l] - min_top_w.0[l]) / (2.0 * om) * 100.0,
            min_top_torque: min_top_t.0[l],
            max_top_torque: max_top_t.0[l],
            initial_process_value: h0[l],
            trace: traces.next().unwrap_or_default(),
        })
    }
}

/// Samples per lock-step batch of the default scheme: 16 `f64` lanes, two AVX-512 registers
/// per value. Any width gives the same numbers (each lane is computed as if alone); 16 was the
/// fastest measured (8 lanes: 2.5·10⁷, 16 lanes: 3.1·10⁷ sample-steps/s on one core).
pub const BATCH_LANES: usize = 16;

/// One run of samples: scheme, step, duration and noise refinement.
#[derive(Debug, Clone, Copy)]
struct RunSpec {
    scheme: SchemeChoice,
    dt: f64,
    duration: f64,
    refinement: u32,
}

/// One row of a step-size convergence study.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ConvergenceRow {
    /// Scheme name.
    pub scheme: &'static str,
    /// Step Δ, s.
    pub dt: f64,
    /// Mean S_ss of the completed samples, %.
    pub mean_severity_pct: f64,
    /// Mean |S_ss − S_ss(reference)| per sample against the reference run, percentage points.
    pub mean_abs_difference_pct: f64,
    /// Failed samples.
    pub failed: u64,
}

/// Step-size convergence of `schemes` on this study, at steps `finest_dt · k` for each `k` of
/// `factors`: every run of a sample follows the same Brownian path, sampled at `finest_dt`. The
/// reference is the first scheme at `finest_dt`.
pub fn step_convergence(
    mc: &MonteCarlo,
    schemes: &[SchemeChoice],
    finest_dt: f64,
    factors: &[u32],
    samples: u64,
    duration: f64,
) -> Vec<ConvergenceRow> {
    let run = |scheme: SchemeChoice, k: u32| -> Vec<SampleResult> {
        let spec = RunSpec {
            scheme,
            dt: finest_dt * f64::from(k),
            duration,
            refinement: k,
        };
        in_batches(mc, 0..samples, &spec, &|| {})
    };
    let reference = schemes.first().map(|&s| run(s, 1)).unwrap_or_default();
    let mut rows = Vec::new();
    for &scheme in schemes {
        for &k in factors {
            let results = run(scheme, k);
            let pairs: Vec<(f64, f64)> = results
                .iter()
                .zip(&reference)
                .filter(|(a, b)| a.completed() && b.completed())
                .map(|(a, b)| (a.stick_slip_severity_pct, b.stick_slip_severity_pct))
                .collect();
            // NaN (null in JSON) when every sample failed.
            let count = pairs.len() as f64;
            rows.push(ConvergenceRow {
                scheme: scheme.info().name,
                dt: finest_dt * f64::from(k),
                mean_severity_pct: pairs.iter().map(|p| p.0).sum::<f64>() / count,
                mean_abs_difference_pct: pairs.iter().map(|p| (p.0 - p.1).abs()).sum::<f64>()
                    / count,
                failed: results.iter().filter(|r| !r.completed()).count() as u64,
            });
        }
    }
    rows
}

/// Runs samples `range` in parallel (rayon's current pool), results in index order.
/// `done()` is called after each sample (for progress bars).
pub fn run_samples(
    mc: &MonteCarlo,
    range: std::ops::Range<u64>,
    done: &(dyn Fn() + Sync),
) -> Vec<SampleResult> {
    let st = &mc.case.stochastic;
    let spec = RunSpec {
        scheme: mc.scheme,
        dt: st.dt,
        duration: st.duration,
        refinement: 1,
    };
    in_batches(mc, range, &spec, done)
}

/// Runs samples `range` like [`run_samples`] with steps of `coarsening` × the case's Δ, each
/// step's Wiener increment the sum of the `coarsening` increments of the case's Δ it spans:
/// sample i follows the same Brownian path at any coarsening (see [`crate::step_size`]).
pub fn run_samples_coarsened(
    mc: &MonteCarlo,
    range: std::ops::Range<u64>,
    coarsening: u32,
    done: &(dyn Fn() + Sync),
) -> Vec<SampleResult> {
    let st = &mc.case.stochastic;
    let spec = RunSpec {
        scheme: mc.scheme,
        dt: st.dt * f64::from(coarsening),
        duration: st.duration,
        refinement: coarsening,
    };
    in_batches(mc, range, &spec, done)
}

/// Runs `range` as lock-step batches in parallel; results in index order.
fn in_batches(
    mc: &MonteCarlo,
    range: std::ops::Range<u64>,
    spec: &RunSpec,
    done: &(dyn Fn() + Sync),
) -> Vec<SampleResult> {
    let indices: Vec<u64> = range.collect();
    let width = match spec.scheme {
        SchemeChoice::ExponentialImplicit => BATCH_LANES,
        SchemeChoice::ModifiedHeun | SchemeChoice::EulerMaruyama => 1,
    };
    let batches: Vec<Vec<SampleResult>> = indices
        .par_chunks(width)
        .map(|chunk| {
            let results = mc.run_batch(chunk, spec);
            results.iter().for_each(|_| done());
            results
        })
        .collect();
    batches.into_iter().flatten().collect()
}

/// Combines partial ensembles (e.g. from several machines) into one, in sample order.
/// Duplicate indices keep the first occurrence.
pub fn merge(mut parts: Vec<Vec<SampleResult>>) -> Vec<SampleResult> {
    let mut all: Vec<SampleResult> = parts.drain(..).flatten().collect();
    all.sort_by_key(|s| s.index);
    all.dedup_by_key(|s| s.index);
    all
}

/// Mean, standard deviation and 95 % envelope of a signal at each output time.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Envelope {
    /// Mean.
    pub mean: Vec<f64>,
    /// Standard deviation (n − 1).
    pub std: Vec<f64>,
    /// 2.5 % quantile (R-7).
    pub q025: Vec<f64>,
    /// 97.5 % quantile (R-7).
    pub q975: Vec<f64>,
}

impl Envelope {
    /// The envelope of `columns` (one per sample, in sample order) at each of the first `len`
    /// times. Times are independent, so they are reduced in parallel; each one in sample order.
    fn new(columns: &[&[f32]], len: usize) -> Envelope {
        let rows: Vec<[f64; 4]> = (0..len)
            .into_par_iter()
            .map_init(
                || (Vec::with_capacity(columns.len()), Vec::new()),
                |(values, keys): &mut (Vec<f32>, Vec<i32>), k| {
                    values.clear();
                    values.extend(columns.iter().map(|c| c[k]));
                    let m = ExactMoments::from_f32(values);
                    let q025 = stats::quantile_select_f32(values, 0.025, keys);
                    let q975 = stats::quantile_select_f32(values, 0.975, keys);
                    [m.mean(), m.std(), q025, q975]
                },
            )
            .collect();
        Envelope {
            mean: rows.iter().map(|r| r[0]).collect(),
            std: rows.iter().map(|r| r[1]).collect(),
            q025: rows.iter().map(|r| r[2]).collect(),
            q975: rows.iter().map(|r| r[3]).collect(),
        }
    }
}

/// Summary statistics of a scalar over the completed samples.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ScalarStatistics {
    /// Number of values.
    pub count: u64,
    /// Mean.
    pub mean: f64,
    /// Standard deviation (n − 1).
    pub std: f64,
    /// Coefficient of variation, %.
    pub cov_pct: f64,
    /// Minimum.
    pub min: f64,
    /// Maximum.
    pub max: f64,
    /// Quantiles (R-7).
    pub quantiles: Quantiles,
}

/// Quantiles (R-7, numpy's default) of a sample.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Quantiles {
    /// 2.5 %.
    pub q025: f64,
    /// 25 %.
    pub q250: f64,
    /// 50 % (median).
    pub q500: f64,
    /// 75 %.
    pub q750: f64,
    /// 97.5 %.
    pub q975: f64,
}

impl ScalarStatistics {
    /// Statistics of `values` (in sample order).
    pub fn new(values: &[f64]) -> ScalarStatistics {
        let m = ExactMoments::from_slice(values);
        let mut sorted = values.to_vec();
        sorted.sort_by(f64::total_cmp);
        ScalarStatistics {
            count: m.count(),
            mean: m.mean(),
            std: m.std(),
            cov_pct: m.cov_pct(),
            min: m.min(),
            max: m.max(),
            quantiles: Quantiles {
                q025: stats::quantile_sorted(&sorted, 0.025),
                q250: stats::quantile_sorted(&sorted, 0.25),
                q500: stats::quantile_sorted(&sorted, 0.5),
                q750: stats::quantile_sorted(&sorted, 0.75),
                q975: stats::quantile_sorted(&sorted, 0.975),
            },
        }
    }
}

/// A failed sample, listed with its index.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Failure {
    /// Sample index.
    pub index: u64,
    /// Time of failure, s.
    pub time: f64,
    /// Why.
    pub reason: String,
}

/// The reduction of an ensemble: computed from the completed samples in index order.
#[derive(Debug, Clone, PartialEq)]
pub struct EnsembleStatistics {
    /// Samples run.
    pub samples: u64,
    /// Failed samples (never part of the statistics below).
    pub failures: Vec<Failure>,
    /// S_ss per completed sample, %.
    pub severity: ScalarStatistics,
    /// ECDF of S_ss.
    pub severity_ecdf: Ecdf,
    /// conv(n_s) of Eq (4.32) for n_s = 1 … completed samples, rad²/s.
    pub convergence: Vec<f64>,
    /// Output times, s.
    pub time: Vec<f64>,
    /// Bit speed envelope, rad/s.
    pub bit_speed: Envelope,
    /// Bit axial speed envelope, m/s.
    pub bit_axial_speed: Envelope,
    /// Torque-on-bit envelope, N m.
    pub torque_on_bit: Envelope,
    /// A4 envelope, N rad.
    pub cutting_coefficient: Envelope,
    /// Frequencies of the spectra, Hz.
    pub psd_frequency_hz: Vec<f64>,
    /// Mean and 95 % envelope of the bit-speed PSD, (rad/s)²/Hz.
    pub bit_speed_psd: Envelope,
    /// Mean and 95 % envelope of the bit axial-speed PSD, (m/s)²/Hz.
    pub bit_axial_speed_psd: Envelope,
    /// Whether any completed sample had a negative bit axial speed.
    pub any_axial_reversal: bool,
}

impl EnsembleStatistics {
    /// Reduces samples (any order; sorted here) with output times `time`.
    pub fn new(samples: &[SampleResult], time: &[f64]) -> EnsembleStatistics {
        let mut sorted: Vec<&SampleResult> = samples.iter().collect();
        sorted.sort_by_key(|s| s.index);
        let completed: Vec<&SampleResult> =
            sorted.iter().copied().filter(|s| s.completed()).collect();
        let failures = sorted
            .iter()
            .filter_map(|s| match &s.status {
                SampleStatus::Failed { time, reason } => Some(Failure {
                    index: s.index,
                    time: *time,
                    reason: reason.clone(),
                }),
                SampleStatus::Completed => None,
            })
            .collect();
        let severity: Vec<f64> = completed
            .iter()
            .map(|s| s.stick_slip_severity_pct)
            .collect();
        let mut convergence = Vec::with_capacity(completed.len());
        let mut sum = 0.0;
        for (k, s) in completed.iter().enumerate() {
            sum += s.bit_speed_energy;
            convergence.push(sum / (k + 1) as f64);
        }
        let len = completed
            .iter()
            .map(|s| s.trace.bit_speed.len())
            .min()
            .unwrap_or(0)
            .min(time.len());
        let column = |f: fn(&Trace) -> &Vec<f32>| {
            completed
                .iter()
                .map(|s| f(&s.trace).as_slice())
                .collect::<Vec<&[f32]>>()
        };
        let fs = if time.len() > 1 {
            1.0 / (time[1] - time[0])
        } else {
            1.0
        };
        let welch = stats::Welch::new(len, fs, crate::simulate::spectral_segment(len, fs));
        let spectra = |f: fn(&Trace) -> &Vec<f32>| {
            let psds: Vec<stats::Psd> = completed
                .par_iter()
                .map(|s| sample_psd(&f(&s.trace)[..len], &welch))
                .collect();
            let freq = psds
                .first()
                .map(|p| p.frequency_hz.clone())
                .unwrap_or_default();
            let cols: Vec<Vec<f32>> = psds
                .iter()
                .map(|p| p.power.iter().map(|&v| v as f32).collect())
                .collect();
            let refs: Vec<&[f32]> = cols.iter().map(|c| c.as_slice()).collect();
            (freq.clone(), Envelope::new(&refs, freq.len()))
        };
        let (psd_frequency_hz, bit_speed_psd) = spectra(|t| &t.bit_speed);
        let (_, bit_axial_speed_psd) = spectra(|t| &t.bit_axial_speed);
        EnsembleStatistics {
            samples: sorted.len() as u64,
            failures,
            severity_ecdf: Ecdf::new(&severity),
            severity: ScalarStatistics::new(&severity),
            convergence,
            time: time[..len].to_vec(),
            bit_speed: Envelope::new(&column(|t| &t.bit_speed), len),
            bit_axial_speed: Envelope::new(&column(|t| &t.bit_axial_speed), len),
            torque_on_bit: Envelope::new(&column(|t| &t.torque_on_bit), len),
            cutting_coefficient: Envelope::new(&column(|t| &t.cutting_coefficient), len),
            psd_frequency_hz,
            bit_speed_psd,
            bit_axial_speed_psd,
            any_axial_reversal: completed.iter().any(|s| s.min_bit_axial_speed < 0.0),
        }
    }
}

/// The samples [⌊K n/N⌋, ⌊(K + 1) n/N⌋) of shard K (0-based) of N of an n-sample ensemble: the
/// shards of any N are disjoint and cover 0..n in order. `None` unless K < N.
pub fn shard_range(samples: u64, shard: u64, shards: u64) -> Option<std::ops::Range<u64>> {
    if shard >= shards {
        return None;
    }
    let bound = |k: u64| (u128::from(k) * u128::from(samples) / u128::from(shards)) as u64;
    Some(bound(shard)..bound(shard + 1))
}

/// The PSD of the first samples of one decimated signal, as every ensemble spectrum is formed.
fn sample_psd(signal: &[f32], welch: &stats::Welch) -> stats::Psd {
    let x: Vec<f64> = signal.iter().map(|&v| f64::from(v)).collect();
    welch.psd(&x)
}

/// An [`Envelope`] built one sample at a time: exact moments (the same bits as
/// [`Envelope`]'s from all columns at once) and a [`QuantileSketch`] per point, so the samples
/// need not be kept and partial envelopes merge.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct EnvelopeSketch {
    moments: Vec<ExactMoments>,
    quantiles: Vec<QuantileSketch>,
}

impl EnvelopeSketch {
    /// An empty envelope of `len` points with sketches of `capacity` values per level.
    pub fn new(len: usize, capacity: usize) -> EnvelopeSketch {
        EnvelopeSketch {
            moments: vec![ExactMoments::new(); len],
            quantiles: vec![QuantileSketch::new(capacity); len],
        }
    }

    /// Adds one sample's column (its first `len` values).
    pub fn push(&mut self, column: &[f32]) {
        for ((m, q), &v) in self.moments.iter_mut().zip(&mut self.quantiles).zip(column) {
            m.push(f64::from(v));
            q.push(v);
        }
    }

    /// Adds another envelope of the same points.
    pub fn merge(&mut self, other: &EnvelopeSketch) {
        if self.moments.is_empty() {
            *self = other.clone();
            return;
        }
        for (m, o) in self.moments.iter_mut().zip(&other.moments) {
            m.merge(o);
        }
        for (q, o) in self.quantiles.iter_mut().zip(&other.quantiles) {
            q.merge(o);
        }
    }

    /// Mean and std (exact), 2.5 % and 97.5 % quantiles (within [`Self::rank_error_bound`]).
    pub fn envelope(&self) -> Envelope {
        let q: Vec<Vec<f64>> = self
            .quantiles
            .par_iter()
            .map(|s| s.quantiles(&[0.025, 0.975]))
            .collect();
        Envelope {
            mean: self.moments.iter().map(ExactMoments::mean).collect(),
            std: self.moments.iter().map(ExactMoments::std).collect(),
            q025: q.iter().map(|v| v[0]).collect(),
            q975: q.iter().map(|v| v[1]).collect(),
        }
    }

    /// The largest rank-error bound over the points, as a fraction of the samples (0 when every
    /// value is still held and the quantiles are exact).
    pub fn rank_error_bound(&self) -> f64 {
        self.quantiles
            .iter()
            .map(|q| q.rank_error_bound() as f64 / q.count().max(1) as f64)
            .fold(0.0, f64::max)
    }

    /// Appends the envelope to `out`.
    pub fn encode(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(&(self.moments.len() as u64).to_le_bytes());
        for (m, q) in self.moments.iter().zip(&self.quantiles) {
            m.encode(out);
            q.encode(out);
        }
    }

    /// Reads an envelope written by [`EnvelopeSketch::encode`] off the front of `bytes`.
    pub fn decode(bytes: &mut &[u8]) -> Result<EnvelopeSketch, DecodeError> {
        let len = take_u64(bytes)?;
        // Each point takes well over 8 bytes, so a length beyond the bytes left is corrupt.
        if len > bytes.len() as u64 / 8 {
            return Err(DecodeError::Invalid {
                field: "envelope length",
                value: len,
            });
        }
        let mut e = EnvelopeSketch::default();
        for _ in 0..len {
            e.moments.push(ExactMoments::decode(bytes)?);
            e.quantiles.push(QuantileSketch::decode(bytes)?);
        }
        Ok(e)
    }
}

/// The envelopes and spectra of an ensemble reduced as its samples stream by (`mc
/// --envelope-sketch`): per-sample values are kept by the caller, the traces are not.
#[derive(Debug, Clone, PartialEq)]
pub struct EnsembleSketch {
    capacity: usize,
    /// Output times a completed sample's trace covers.
    len: usize,
    fs: f64,
    segment: usize,
    psd_frequency_hz: Vec<f64>,
    /// Bit speed, bit axial speed, torque on bit, cutting coefficient.
    signals: [EnvelopeSketch; 4],
    /// Bit speed and bit axial speed PSDs (empty until a sample completes).
    spectra: [EnvelopeSketch; 2],
}

impl EnsembleSketch {
    /// An empty reduction for traces at `time` with sketches of `capacity` values per level.
    pub fn new(time: &[f64], capacity: usize) -> EnsembleSketch {
        let len = time.len();
        let fs = if len > 1 {
            1.0 / (time[1] - time[0])
        } else {
            1.0
        };
        EnsembleSketch {
            capacity,
            len,
            fs,
            segment: crate::simulate::spectral_segment(len, fs),
            psd_frequency_hz: Vec::new(),
            signals: std::array::from_fn(|_| EnvelopeSketch::new(len, capacity)),
            spectra: Default::default(),
        }
    }

    /// Adds a sample; failed samples are not part of the envelopes.
    pub fn push(&mut self, sample: &SampleResult) {
        if !sample.completed() {
            return;
        }
        let t = &sample.trace;
        let len = self.len.min(t.bit_speed.len());
        for (e, signal) in self.signals.iter_mut().zip([
            &t.bit_speed,
            &t.bit_axial_speed,
            &t.torque_on_bit,
            &t.cutting_coefficient,
        ]) {
            e.push(&signal[..len]);
        }
        let welch = stats::Welch::new(len, self.fs, self.segment);
        for (k, signal) in [&t.bit_speed, &t.bit_axial_speed].into_iter().enumerate() {
            let psd = sample_psd(&signal[..len], &welch);
            if self.spectra[k].moments.is_empty() {
                self.spectra[k] = EnvelopeSketch::new(psd.power.len(), self.capacity);
                self.psd_frequency_hz = psd.frequency_hz.clone();
            }
            let power: Vec<f32> = psd.power.iter().map(|&v| v as f32).collect();
            self.spectra[k].push(&power);
        }
    }

    /// Whether `other` reduces the same outputs as this one (capacity, output times, spectral
    /// segments, frequencies), so that [`EnsembleSketch::merge`] is defined: the check a merge
    /// of reductions read from files makes first.
    pub fn matches(&self, other: &EnsembleSketch) -> bool {
        let spectra = self.psd_frequency_hz.is_empty()
            || other.psd_frequency_hz.is_empty()
            || self.psd_frequency_hz == other.psd_frequency_hz;
        self.capacity == other.capacity
            && self.len == other.len
            && self.segment == other.segment
            && self.fs.to_bits() == other.fs.to_bits()
            && spectra
    }

    /// Adds another reduction of the same ensemble's other samples ([`EnsembleSketch::matches`]).
    pub fn merge(&mut self, other: &EnsembleSketch) {
        for (s, o) in self.signals.iter_mut().zip(&other.signals) {
            s.merge(o);
        }
        if self.psd_frequency_hz.is_empty() {
            self.psd_frequency_hz = other.psd_frequency_hz.clone();
        }
        for (s, o) in self.spectra.iter_mut().zip(&other.spectra) {
            s.merge(o);
        }
    }

    /// Values per level of its sketches.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// The largest rank-error bound of any envelope quantile, as a fraction of the samples.
    pub fn rank_error_bound(&self) -> f64 {
        self.signals
            .iter()
            .chain(&self.spectra)
            .map(EnvelopeSketch::rank_error_bound)
            .fold(0.0, f64::max)
    }

    /// Appends the reduction to `out`.
    pub fn encode(&self, out: &mut Vec<u8>) {
        for v in [self.capacity as u64, self.len as u64, self.segment as u64] {
            out.extend_from_slice(&v.to_le_bytes());
        }
        out.extend_from_slice(&self.fs.to_bits().to_le_bytes());
        out.extend_from_slice(&(self.psd_frequency_hz.len() as u64).to_le_bytes());
        for f in &self.psd_frequency_hz {
            out.extend_from_slice(&f.to_bits().to_le_bytes());
        }
        for e in self.signals.iter().chain(&self.spectra) {
            e.encode(out);
        }
    }

    /// Reads a reduction written by [`EnsembleSketch::encode`] off the front of `bytes`.
    pub fn decode(bytes: &mut &[u8]) -> Result<EnsembleSketch, DecodeError> {
        let capacity = take_u64(bytes)? as usize;
        let len = take_u64(bytes)? as usize;
        let segment = take_u64(bytes)? as usize;
        let fs = f64::from_bits(take_u64(bytes)?);
        let bins = take_u64(bytes)?;
        if bins > bytes.len() as u64 / 8 {
            return Err(DecodeError::Invalid {
                field: "spectrum length",
                value: bins,
            });
        }
        let psd_frequency_hz = (0..bins)
            .map(|_| take_u64(bytes).map(f64::from_bits))
            .collect::<Result<Vec<f64>, _>>()?;
        let mut parts = Vec::with_capacity(6);
        for _ in 0..6 {
            parts.push(EnvelopeSketch::decode(bytes)?);
        }
        // The envelopes must be the ones `new` and `push` make: a signal's envelope has a point
        // per output time, a spectrum's none (no sample yet) or one per frequency, and every
        // sketch has the reduction's capacity (merging sketches of two capacities is undefined).
        for (k, e) in parts.iter().enumerate() {
            let points = e.moments.len() as u64;
            let expected = if k < 4 { len as u64 } else { bins };
            if points != expected && !(k >= 4 && points == 0) {
                return Err(DecodeError::Invalid {
                    field: "envelope points",
                    value: points,
                });
            }
            if let Some(q) = e.quantiles.iter().find(|q| q.capacity() != capacity) {
                return Err(DecodeError::Invalid {
                    field: "sketch capacity (differs from the reduction's)",
                    value: q.capacity() as u64,
                });
            }
        }
        let mut parts = parts.into_iter();
        let mut next = || parts.next().unwrap_or_default();
        Ok(EnsembleSketch {
            capacity,
            len,
            fs,
            segment,
            psd_frequency_hz,
            signals: std::array::from_fn(|_| next()),
            spectra: std::array::from_fn(|_| next()),
        })
    }
}

impl EnsembleStatistics {
    /// The reduction of samples whose envelopes and spectra were streamed into `sketch`: the
    /// per-sample statistics as [`EnsembleStatistics::new`] forms them (exact), the envelopes'
    /// mean and std exact, their quantiles within the sketch's rank-error bound.
    pub fn with_sketch(
        samples: &[SampleResult],
        time: &[f64],
        sketch: &EnsembleSketch,
    ) -> EnsembleStatistics {
        let mut stats = EnsembleStatistics::new(samples, time);
        if !samples.iter().any(SampleResult::completed) {
            return stats;
        }
        let len = sketch.len.min(time.len());
        let [speed, axial, torque, cutting] = &sketch.signals;
        stats.time = time[..len].to_vec();
        stats.bit_speed = speed.envelope();
        stats.bit_axial_speed = axial.envelope();
        stats.torque_on_bit = torque.envelope();
        stats.cutting_coefficient = cutting.envelope();
        stats.psd_frequency_hz = sketch.psd_frequency_hz.clone();
        stats.bit_speed_psd = sketch.spectra[0].envelope();
        stats.bit_axial_speed_psd = sketch.spectra[1].envelope();
        stats
    }
}

/// What an ensemble of one process reports: S_ss statistics, failures, convergence, the
/// deterministic reference and the run's settings — one process's entry in `summary.json` of
/// `drillstring mc` and the `summary` of the Python package's `monte_carlo`.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct EnsembleSummary {
    /// "complete" when the ensemble ran to the end.
    pub status: &'static str,
    /// Samples run.
    pub samples: u64,
    /// Samples that failed (listed in `failures`).
    pub failed: u64,
    /// Failed samples with index, time and reason.
    pub failures: Vec<Failure>,
    /// S_ss over the stochastic window of the completed samples, %.
    pub stick_slip_severity_pct: ScalarStatistics,
    /// Deterministic S_ss over the same window (A4 ≡ a4m), %.
    pub deterministic_stick_slip_severity_pct: f64,
    /// Completed samples whose S_ss exceeds the deterministic one.
    pub samples_above_deterministic: u64,
    /// conv(n_s) of Eq (4.32) at n_s = 10, 100, 1000… and at the last sample, rad²/s.
    pub convergence: Vec<(u64, f64)>,
    /// Whether any completed sample's bit moved upward (negative axial speed).
    pub any_axial_reversal: bool,
    /// Top-speed fluctuation (max − min)/(2 Ω) of the completed samples, %
    /// ([`SampleResult::top_speed_fluctuation_pct`]); absent for a prescribed top, whose speed
    /// is Ω by construction.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub top_speed_fluctuation_pct: Option<ScalarStatistics>,
    /// The range [min, max] of the torque applied at the top over every completed sample's
    /// window (a top drive's delivered motor torque, or the torque imposing a prescribed
    /// speed), N m; NaN when no sample completed.
    pub top_torque_range_n_m: (f64, f64),
    /// The largest top torque of each completed sample, N m: how often the motor nears a
    /// limit.
    pub max_top_torque_n_m: ScalarStatistics,
    /// Time average of the ensemble mean of the driven coefficient over the window beside its
    /// mean value: A4 and a4m (Eq 4.2), or RGD's ε and ε_m, under the law's key names.
    #[serde(flatten)]
    pub cutting_coefficient: CuttingCoefficientSummary,
    /// The process and its parameters.
    pub process: ProcessParameters,
    /// Seed.
    pub seed: u64,
    /// SDE scheme.
    pub scheme: crate::sde::SchemeInfo,
    /// Time step Δ, s.
    pub dt_s: f64,
    /// How Δ was chosen for a tolerance (absent when the case's Δ was used as given).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub step_choice: Option<crate::step_size::StepChoice>,
    /// Deterministic warm-up, s.
    pub warmup_s: f64,
    /// Pre-simulation of H, s.
    pub presimulation_s: f64,
    /// Stochastic window [start, end], s.
    pub window_s: (f64, f64),
    /// Top speed Ω, RPM.
    pub top_speed_rpm: f64,
    /// W̄ob, N.
    pub weight_on_bit_n: f64,
    /// The bit–rock law (its case-file name).
    pub law: &'static str,
    /// Wall time (warm-up, samples, reduction), s.
    pub wall_time_s: f64,
    /// Wall time of the sample loop alone, s.
    pub sample_loop_wall_time_s: f64,
    /// Sample-steps per second of the sample loop.
    pub sample_steps_per_s: f64,
    /// How the envelopes' quantiles were formed.
    pub envelope_quantiles: EnvelopeQuantiles,
    /// Sample ranges [start, end) missing from a merge of some of a run's shards.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub missing_samples: Vec<(u64, u64)>,
}

/// Whether an ensemble's envelope quantiles are exact (from every trace) or sketched
/// ([`EnsembleSketch`]).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct EnvelopeQuantiles {
    /// "exact" or "sketch".
    pub method: &'static str,
    /// Values per level of the sketch.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sketch_capacity: Option<usize>,
    /// Largest rank-error bound of any envelope quantile, as a fraction of the samples (0 =
    /// exact).
    pub rank_error_bound: f64,
}

/// What an ensemble's summary takes from its study besides the samples: the process, the
/// scheme, the deterministic reference, the window and the steps per sample. Every shard of a
/// run has the same one, so a merge summarizes without running the warm-up again.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnsembleReference {
    /// "ou" or "cp".
    pub process: &'static str,
    /// h of Eq (4.2).
    pub h: f64,
    /// SDE scheme.
    pub scheme: crate::sde::SchemeInfo,
    /// Deterministic S_ss over the window (A4 ≡ a4m), %.
    pub deterministic_severity_pct: f64,
    /// Stochastic window [start, end], s.
    pub window_s: (f64, f64),
    /// Steps per sample at the case's Δ.
    pub steps: u64,
}

impl EnsembleReference {
    /// The reference of an ensemble of `case` with the process `settings`, whose deterministic
    /// continuation over `window_s` has S_ss `deterministic_severity_pct`.
    pub fn new(
        case: &Case,
        settings: &ProcessSettings,
        deterministic_severity_pct: f64,
        window_s: (f64, f64),
        steps: u64,
    ) -> Result<EnsembleReference, EnsembleError> {
        let process = AnyProcess::new(settings)?;
        let scheme = SchemeChoice::from_name(&case.stochastic.scheme)
            .ok_or_else(|| EnsembleError::Scheme(case.stochastic.scheme.clone()))?;
        Ok(EnsembleReference {
            process: process.key(),
            h: process.as_process().h(),
            scheme: scheme.info(),
            deterministic_severity_pct,
            window_s,
            steps,
        })
    }
}

impl MonteCarlo {
    /// What this study's summaries take from it.
    pub fn reference(&self) -> EnsembleReference {
        EnsembleReference {
            process: self.process.key(),
            h: self.process.as_process().h(),
            scheme: self.scheme.info(),
            deterministic_severity_pct: self.deterministic_severity_pct,
            window_s: (
                self.start_time,
                self.start_time + self.case.stochastic.duration,
            ),
            steps: self.steps().0,
        }
    }
}

/// Process name and parameters for the summary.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ProcessParameters {
    /// "ou" or "cp".
    pub name: &'static str,
    /// Parameter values by their case-file names.
    pub parameters: std::collections::BTreeMap<&'static str, f64>,
    /// h of Eq (4.2).
    pub h: f64,
}

/// Wall times of an ensemble run, measured by the caller, s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnsembleTiming {
    /// Warm-up, samples and reduction.
    pub wall_time_s: f64,
    /// The sample loop alone.
    pub sample_loop_wall_time_s: f64,
}

impl EnsembleSummary {
    /// The summary of `samples` (index order) of `mc`, run with the process `settings`,
    /// reduced into `stats`.
    pub fn new(
        mc: &MonteCarlo,
        settings: &ProcessSettings,
        samples: &[SampleResult],
        stats: &EnsembleStatistics,
        timing: EnsembleTiming,
    ) -> EnsembleSummary {
        EnsembleSummary::of(&mc.case, settings, &mc.reference(), samples, stats, timing)
    }

    /// The summary of `samples` (index order) of an ensemble of `case` with the process
    /// `settings` and the study `reference`, reduced into `stats`: as [`EnsembleSummary::new`]
    /// without the study itself (a merge of shards).
    pub fn of(
        case: &Case,
        settings: &ProcessSettings,
        reference: &EnsembleReference,
        samples: &[SampleResult],
        stats: &EnsembleStatistics,
        timing: EnsembleTiming,
    ) -> EnsembleSummary {
        let det = reference.deterministic_severity_pct;
        let conv = &stats.convergence;
        let mut marks: Vec<u64> = std::iter::successors(Some(10u64), |k| Some(k * 10))
            .take_while(|&k| k <= conv.len() as u64)
            .collect();
        if !conv.is_empty() {
            marks.push(conv.len() as u64);
        }
        marks.dedup();
        let parameters = match *settings {
            ProcessSettings::OrnsteinUhlenbeck { b1, b2 } => [("b1", b1), ("b2", b2)].into(),
            ProcessSettings::Coupled { nu1, nu2 } => [("nu1", nu1), ("nu2", nu2)].into(),
        };
        let loop_time = timing.sample_loop_wall_time_s.max(1e-9);
        let completed: Vec<&SampleResult> = samples.iter().filter(|s| s.completed()).collect();
        let of_completed =
            |f: fn(&SampleResult) -> f64| completed.iter().map(|s| f(s)).collect::<Vec<f64>>();
        let max_top_torque = ScalarStatistics::new(&of_completed(|s| s.max_top_torque));
        EnsembleSummary {
            status: "complete",
            samples: stats.samples,
            failed: stats.failures.len() as u64,
            failures: stats.failures.clone(),
            stick_slip_severity_pct: stats.severity.clone(),
            deterministic_stick_slip_severity_pct: det,
            samples_above_deterministic: samples
                .iter()
                .filter(|s| s.completed() && s.stick_slip_severity_pct > det)
                .count() as u64,
            convergence: marks.iter().map(|&k| (k, conv[k as usize - 1])).collect(),
            any_axial_reversal: stats.any_axial_reversal,
            top_speed_fluctuation_pct: (!case.top_drive.is_prescribed())
                .then(|| ScalarStatistics::new(&of_completed(|s| s.top_speed_fluctuation_pct))),
            top_torque_range_n_m: (
                completed
                    .iter()
                    .map(|s| s.min_top_torque)
                    .reduce(f64::min)
                    .unwrap_or(f64::NAN),
                max_top_torque.max,
            ),
            max_top_torque_n_m: max_top_torque,
            cutting_coefficient: CuttingCoefficient::of(case)
                .summary(stats::finite_mean(&stats.cutting_coefficient.mean)),
            process: ProcessParameters {
                name: reference.process,
                parameters,
                h: reference.h,
            },
            seed: case.stochastic.seed,
            scheme: reference.scheme,
            dt_s: case.stochastic.dt,
            step_choice: None,
            warmup_s: case.stochastic.warmup,
            presimulation_s: case.stochastic.presimulation,
            window_s: reference.window_s,
            top_speed_rpm: case.operation.top_speed * 30.0 / std::f64::consts::PI,
            law: case.bit_rock.name(),
            weight_on_bit_n: case.operation.weight_on_bit,
            wall_time_s: timing.wall_time_s,
            sample_loop_wall_time_s: timing.sample_loop_wall_time_s,
            sample_steps_per_s: (samples.len() as u64 * reference.steps) as f64 / loop_time,
            envelope_quantiles: EnvelopeQuantiles {
                method: "exact",
                sketch_capacity: None,
                rank_error_bound: 0.0,
            },
            missing_samples: Vec::new(),
        }
    }
}

impl EnsembleSummary {
    /// The summary of an ensemble run at the step `choice` picked: its Δ, its steps per sample
    /// (Δ₀/Δ as many as the case's) and the evidence.
    pub fn with_step_choice(mut self, choice: crate::step_size::StepChoice) -> EnsembleSummary {
        self.dt_s = choice.dt_s;
        self.sample_steps_per_s /= f64::from(choice.coarsening);
        self.step_choice = Some(choice);
        self
    }

    /// The summary of an ensemble whose envelopes were streamed into `sketch`
    /// ([`EnsembleStatistics::with_sketch`]): its quantiles' method and rank-error bound.
    pub fn with_sketch(mut self, sketch: &EnsembleSketch) -> EnsembleSummary {
        self.envelope_quantiles = EnvelopeQuantiles {
            method: "sketch",
            sketch_capacity: Some(sketch.capacity()),
            rank_error_bound: sketch.rank_error_bound(),
        };
        self
    }

    /// The summary of a merge lacking the sample ranges `missing` ([start, end)).
    pub fn with_missing_samples(mut self, missing: Vec<(u64, u64)>) -> EnsembleSummary {
        self.missing_samples = missing;
        self
    }
}

/// The per-sample results as columns (`samples.parquet` without its `process` column), one row
/// per sample in the order given: index, S_ss, status ("completed" or "failed: reason"),
/// failure time (NaN when completed), extreme speeds, ∫θ̇² dt, the top-speed fluctuation and
/// top-torque extremes, and the initial H.
pub fn sample_columns(samples: &[SampleResult]) -> Columns {
    let f64s = |f: fn(&SampleResult) -> f64| Column::F64(samples.iter().map(f).collect());
    let status = samples
        .iter()
        .map(|s| match &s.status {
            SampleStatus::Completed => "completed".to_string(),
            SampleStatus::Failed { reason, .. } => format!("failed: {reason}"),
        })
        .collect();
    [
        (
            "index",
            Column::I64(samples.iter().map(|s| s.index as i64).collect()),
        ),
        (
            "stick_slip_severity_pct",
            f64s(|s| s.stick_slip_severity_pct),
        ),
        ("status", Column::Str(status)),
        (
            "failure_time_s",
            f64s(|s| match s.status {
                SampleStatus::Failed { time, .. } => time,
                SampleStatus::Completed => f64::NAN,
            }),
        ),
        ("min_bit_speed_rad_s", f64s(|s| s.min_bit_speed)),
        ("max_bit_speed_rad_s", f64s(|s| s.max_bit_speed)),
        ("min_bit_axial_speed_m_s", f64s(|s| s.min_bit_axial_speed)),
        ("bit_speed_energy_rad2_s", f64s(|s| s.bit_speed_energy)),
        (
            "top_speed_fluctuation_pct",
            f64s(|s| s.top_speed_fluctuation_pct),
        ),
        ("min_top_torque_n_m", f64s(|s| s.min_top_torque)),
        ("max_top_torque_n_m", f64s(|s| s.max_top_torque)),
        ("initial_process_value", f64s(|s| s.initial_process_value)),
    ]
    .into_iter()
    .map(|(name, column)| (name.to_string(), column))
    .collect()
}

impl EnsembleStatistics {
    /// The envelopes as columns (`envelopes.parquet` without its `process` column), one row per
    /// output time: `t_s`, the deterministic bit speed (NaN past its end), then for bit speed,
    /// bit axial speed, TOB and the driven `coefficient` (named by [`CuttingCoefficient::column`])
    /// their mean, std, q025 and q975.
    pub fn envelope_columns(
        &self,
        deterministic_bit_speed: &[f64],
        coefficient: CuttingCoefficient,
    ) -> Columns {
        let n = self.time.len();
        let deterministic = (0..n)
            .map(|k| deterministic_bit_speed.get(k).copied().unwrap_or(f64::NAN))
            .collect();
        let mut columns = vec![
            ("t_s".to_string(), Column::F64(self.time.clone())),
            (
                "deterministic_bit_speed_rad_s".to_string(),
                Column::F64(deterministic),
            ),
        ];
        for (name, env) in [
            ("bit_speed_rad_s", &self.bit_speed),
            ("bit_axial_speed_m_s", &self.bit_axial_speed),
            ("torque_on_bit_n_m", &self.torque_on_bit),
            (coefficient.column(), &self.cutting_coefficient),
        ] {
            for (stat, values) in [
                ("mean", &env.mean),
                ("std", &env.std),
                ("q025", &env.q025),
                ("q975", &env.q975),
            ] {
                columns.push((format!("{name}_{stat}"), Column::F64(values.clone())));
            }
        }
        columns
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn study(toml: &str, process: &str) -> MonteCarlo {
        let case = Case::from_toml(toml).unwrap();
        let settings = if process == "cp" {
            case.stochastic.cp
        } else {
            case.stochastic.ou
        };
        MonteCarlo::new(&case, &settings).unwrap()
    }

    fn in_pool<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(f)
    }

    #[test]
    fn results_do_not_depend_on_thread_count_or_split() {
        let mc = study("[stochastic]\nduration = 20\nwarmup = 50", "cp");
        let one = in_pool(1, || run_samples(&mc, 0..6, &|| {}));
        let two = in_pool(2, || run_samples(&mc, 0..6, &|| {}));
        assert_eq!(one, two);
        let split = merge(vec![
            run_samples(&mc, 3..6, &|| {}),
            run_samples(&mc, 0..3, &|| {}),
        ]);
        assert_eq!(one, split);
        let time = mc.output_times();
        assert_eq!(
            EnsembleStatistics::new(&one, &time),
            EnsembleStatistics::new(&split, &time)
        );
        // Different samples see different noise.
        assert_ne!(
            one[0].stick_slip_severity_pct,
            one[1].stick_slip_severity_pct
        );
    }

    #[test]
    fn shards_cover_the_samples_once_in_order() {
        for (n, shards) in [(256, 4), (10, 7), (3, 7), (1_000_003, 7), (u64::MAX, 3)] {
            let ranges: Vec<_> = (0..shards)
                .map(|k| shard_range(n, k, shards).unwrap())
                .collect();
            assert_eq!(ranges[0].start, 0);
            assert_eq!(ranges.last().unwrap().end, n);
            assert!(ranges.windows(2).all(|w| w[0].end == w[1].start));
        }
        assert_eq!(shard_range(256, 1, 4), Some(64..128));
        assert_eq!(shard_range(10, 7, 7), None);
    }

    #[test]
    fn a_summary_from_the_reference_alone_is_the_studys() {
        for process in ["ou", "cp"] {
            let mc = study("[stochastic]\nduration = 10\nwarmup = 50", process);
            let settings = if process == "cp" {
                mc.case.stochastic.cp
            } else {
                mc.case.stochastic.ou
            };
            let time = mc.output_times();
            let samples = run_samples(&mc, 0..12, &|| {});
            let stats = EnsembleStatistics::new(&samples, &time);
            let timing = EnsembleTiming {
                wall_time_s: 2.0,
                sample_loop_wall_time_s: 1.0,
            };
            // What a merge rebuilds from a shard's part file, without the warm-up.
            let reference = EnsembleReference::new(
                &mc.case,
                &settings,
                mc.deterministic_severity_pct,
                (mc.start_time, mc.start_time + mc.case.stochastic.duration),
                mc.steps().0,
            )
            .unwrap();
            assert_eq!(reference, mc.reference());
            let summary = EnsembleSummary::new(&mc, &settings, &samples, &stats, timing);
            assert_eq!(
                EnsembleSummary::of(&mc.case, &settings, &reference, &samples, &stats, timing),
                summary
            );
            assert_eq!(summary.process.name, process);
            assert_eq!(summary.envelope_quantiles.method, "exact");
            // Capacity 4 < 12 samples: the sketch compacts, so its bound is positive.
            let mut sketch = EnsembleSketch::new(&time, 4);
            samples.iter().for_each(|s| sketch.push(s));
            let sketched = summary.with_sketch(&sketch);
            assert_eq!(sketched.envelope_quantiles.method, "sketch");
            assert_eq!(sketched.envelope_quantiles.sketch_capacity, Some(4));
            assert!(sketched.envelope_quantiles.rank_error_bound > 0.0);
            assert_eq!(
                sketched.envelope_quantiles.rank_error_bound,
                sketch.rank_error_bound()
            );
        }
    }

    #[test]
    fn sketches_of_other_outputs_or_capacities_are_refused_not_merged() {
        let mc = study("[stochastic]\nduration = 10\nwarmup = 50", "ou");
        let time = mc.output_times();
        let samples = run_samples(&mc, 0..2, &|| {});
        let reduce = |time: &[f64], capacity| {
            let mut sketch = EnsembleSketch::new(time, capacity);
            samples.iter().for_each(|s| sketch.push(s));
            sketch
        };
        let base = reduce(&time, 8);
        assert!(base.matches(&reduce(&time, 8)));
        assert!(!base.matches(&reduce(&time, 16)));
        assert!(!base.matches(&EnsembleSketch::new(&time[..time.len() - 1], 8)));
        // Inside one file: a sketch whose capacity is not the reduction's is corrupt. The
        // reduction's capacity is its first word; its sketches keep 8.
        let mut bytes = Vec::new();
        base.encode(&mut bytes);
        bytes[..8].copy_from_slice(&16_u64.to_le_bytes());
        let err = EnsembleSketch::decode(&mut bytes.as_slice()).unwrap_err();
        assert!(err.to_string().contains("sketch capacity"), "{err}");
    }

    #[test]
    fn merged_shards_give_the_same_statistics_for_any_number_of_shards() {
        for process in ["ou", "cp"] {
            let mc = study("[stochastic]\nduration = 10\nwarmup = 50", process);
            let time = mc.output_times();
            let n = 40;
            let all = run_samples(&mc, 0..n, &|| {});
            let exact = EnsembleStatistics::new(&all, &time);
            // Capacity 8 forces compactions, so the sketched quantiles are approximate.
            let capacity = 8;
            let mut reference: Option<EnsembleStatistics> = None;
            for shards in [1, 2, 3, 7] {
                let mut samples = Vec::new();
                let mut sketch = EnsembleSketch::new(&time, capacity);
                // Merged in reverse shard order: the result must not depend on it.
                for k in (0..shards).rev() {
                    let part = run_samples(&mc, shard_range(n, k, shards).unwrap(), &|| {});
                    let mut partial = EnsembleSketch::new(&time, capacity);
                    part.iter().for_each(|s| partial.push(s));
                    let mut bytes = Vec::new();
                    partial.encode(&mut bytes);
                    sketch.merge(&EnsembleSketch::decode(&mut bytes.as_slice()).unwrap());
                    samples.push(part);
                }
                let samples = merge(samples);
                assert_eq!(samples, all, "{process} {shards}");
                assert_eq!(EnsembleStatistics::new(&samples, &time), exact);
                let stripped: Vec<SampleResult> = samples
                    .iter()
                    .map(|s| SampleResult {
                        trace: Trace::default(),
                        ..s.clone()
                    })
                    .collect();
                let sketched = EnsembleStatistics::with_sketch(&stripped, &time, &sketch);
                assert_eq!(sketched.severity, exact.severity);
                assert_eq!(sketched.convergence, exact.convergence);
                for (a, b) in [
                    (&sketched.bit_speed, &exact.bit_speed),
                    (&sketched.torque_on_bit, &exact.torque_on_bit),
                    (&sketched.cutting_coefficient, &exact.cutting_coefficient),
                    (&sketched.bit_speed_psd, &exact.bit_speed_psd),
                ] {
                    // Mean and std: the same bits as from all traces at once.
                    assert_eq!(a.mean, b.mean, "{process} {shards}");
                    assert_eq!(a.std, b.std, "{process} {shards}");
                    assert_eq!(a.q025.len(), b.q025.len());
                }
                assert_eq!(sketched.psd_frequency_hz, exact.psd_frequency_hz);
                // Quantiles within the tracked bound: the sketched 2.5 % quantile of the bit
                // speed lies between the exact order statistics that far away in rank.
                let bound = sketch.rank_error_bound() * n as f64;
                assert!(bound > 0.0);
                for (k, &q) in sketched.bit_speed.q025.iter().enumerate() {
                    let mut column: Vec<f64> = all
                        .iter()
                        .filter(|s| s.completed())
                        .map(|s| f64::from(s.trace.bit_speed[k]))
                        .collect();
                    column.sort_by(f64::total_cmp);
                    let h = (column.len() - 1) as f64 * 0.025;
                    let lo = (h - bound).floor().max(0.0) as usize;
                    let hi = ((h + bound).ceil() as usize).min(column.len() - 1);
                    assert!(
                        column[lo] <= q && q <= column[hi],
                        "{process} {shards} t{k}"
                    );
                }
                if let Some(r) = &reference {
                    assert_eq!(r.severity, sketched.severity);
                    assert_eq!(r.bit_speed.mean, sketched.bit_speed.mean);
                    assert_eq!(r.bit_speed.std, sketched.bit_speed.std);
                }
                reference = Some(sketched);
            }
        }
    }

    #[test]
    fn a_sample_is_the_same_alone_in_any_batch_law_path_and_instruction_set() {
        for process in ["ou", "cp"] {
            let mc = study("[stochastic]\nduration = 10\nwarmup = 50", process);
            // 20 samples: one full batch and one padded batch of 4.
            let batch = run_samples(&mc, 0..20, &|| {});
            for i in [0, 7, 15, 16, 19] {
                assert_eq!(mc.run_sample(i as u64), batch[i], "{process} sample {i}");
            }
            let st = &mc.case.stochastic;
            let run = RunSpec {
                scheme: SchemeChoice::ExponentialImplicit,
                dt: st.dt,
                duration: st.duration,
                refinement: 1,
            };
            let indices = std::array::from_fn(|l| 3 + l as u64);
            let law = mc.tucker_wang.expect("the default law is Tucker–Wang");
            let dynamic = mc.law.as_ref();
            for isa in InstructionSet::available() {
                let (native, per_lane) = match &mc.process {
                    AnyProcess::Ou(p) => (
                        mc.run_exponential_with(isa, &law, p, indices, &run),
                        mc.run_exponential_with(isa, dynamic, p, indices, &run),
                    ),
                    AnyProcess::Cp(p) => (
                        mc.run_exponential_with(isa, &law, p, indices, &run),
                        mc.run_exponential_with(isa, dynamic, p, indices, &run),
                    ),
                };
                assert_eq!(
                    native.as_slice(),
                    &batch[3..3 + BATCH_LANES],
                    "{process} {isa:?}"
                );
                assert_eq!(
                    native, per_lane,
                    "{process} {isa:?}: lane law vs scalar law"
                );
            }
        }
    }

    /// The dissertation prints the ensemble numbers of Section 4.3.2 as integers (mean S_ss
    /// "123–128 %", CoV "2–3 %"): compare at that precision, over 512 samples per process, enough
    /// that the sampling error of the mean (≈ 0.14 points) and of the CoV (≈ 0.08 points) is small
    /// against the bands.
    const SAMPLES: u64 = 512;

    fn rounds_into(value: f64, band: std::ops::RangeInclusive<f64>) -> bool {
        band.contains(&value.round())
    }

    #[test]
    fn stochastic_stick_slip_at_100_kn_matches_section_4_3_2() {
        let ou = study("", "ou");
        let cp = study("", "cp");
        let (ou_s, cp_s) = (
            run_samples(&ou, 0..SAMPLES, &|| {}),
            run_samples(&cp, 0..SAMPLES, &|| {}),
        );
        let (a, b) = (
            EnsembleStatistics::new(&ou_s, &ou.output_times()),
            EnsembleStatistics::new(&cp_s, &cp.output_times()),
        );
        assert!(
            a.failures.is_empty() && b.failures.is_empty(),
            "{:?} {:?}",
            a.failures,
            b.failures
        );
        for s in [&a.severity, &b.severity] {
            assert!(rounds_into(s.mean, 123.0..=128.0), "{s:?}");
            assert!(rounds_into(s.cov_pct, 2.0..=3.0), "{s:?}");
            assert!(
                s.min > ou.deterministic_severity_pct,
                "{s:?} vs {}",
                ou.deterministic_severity_pct
            );
        }
        assert!(b.severity.mean > a.severity.mean, "CP above OU");
        assert!((ou.deterministic_severity_pct - 112.0).abs() < 2.0);
        assert!(!a.any_axial_reversal && !b.any_axial_reversal);
        // E[A4] = a4m along the run (Eq 4.3): the time-averaged ensemble mean of A4.
        let mean_a4 = a.cutting_coefficient.mean.iter().sum::<f64>()
            / a.cutting_coefficient.mean.len() as f64;
        assert!((mean_a4 / 9.537e6 - 1.0).abs() < 0.01, "{mean_a4}");
    }

    #[test]
    fn uncertainty_triggers_stick_slip_at_68_kn() {
        let toml = "[operation]\nweight_on_bit = \"68 kN\"";
        let (ou, cp) = (study(toml, "ou"), study(toml, "cp"));
        let a = EnsembleStatistics::new(&run_samples(&ou, 0..SAMPLES, &|| {}), &ou.output_times());
        let b = EnsembleStatistics::new(&run_samples(&cp, 0..SAMPLES, &|| {}), &cp.output_times());
        assert!(ou.deterministic_severity_pct < 5.0);
        for s in [&a.severity, &b.severity] {
            // "far above the deterministic ≈ 0", CoV "15–18 %".
            assert!(s.mean >= 30.0, "{s:?}");
            assert!(rounds_into(s.cov_pct, 15.0..=18.0), "{s:?}");
        }
        assert!(
            (a.severity.mean - b.severity.mean).abs() < 3.0,
            "OU ≈ CP: {:?} vs {:?}",
            a.severity,
            b.severity
        );
    }

    #[test]
    fn the_warm_up_integrates_with_the_bit_turning_backwards() {
        // At 360 kN the deterministic warm-up sticks and reverses in every cycle.
        let mc = study("[stochastic]\nduration = 20\nwarmup = 100", "cp");
        let heavy = study(
            "[operation]\nweight_on_bit = \"360 kN\"\n[stochastic]\nduration = 20\nwarmup = 100",
            "cp",
        );
        for m in [&mc, &heavy] {
            let samples = run_samples(m, 0..16, &|| {});
            assert!(samples.iter().all(SampleResult::completed));
        }
        assert!(heavy.deterministic_bit_speed.iter().any(|&w| w < 0.0));
    }

    #[test]
    fn modified_heun_loses_samples_and_reports_them_by_index() {
        let mut mc = study("", "cp");
        mc.scheme = SchemeChoice::ModifiedHeun;
        let samples = run_samples(&mc, 192..200, &|| {});
        let stats = EnsembleStatistics::new(&samples, &mc.output_times());
        // Sample 194 of seed 1 (CP) drives explicit Heun unstable when the bit nearly sticks.
        assert!(
            stats.failures.iter().any(|f| f.index == 194),
            "{:?}",
            stats.failures
        );
        assert_eq!(
            stats.severity.count as usize + stats.failures.len(),
            samples.len()
        );
        assert!(
            stats.severity.mean.is_finite() && stats.bit_speed.mean.iter().all(|v| v.is_finite())
        );
        // The default scheme runs the same sample to the end.
        mc.scheme = SchemeChoice::ExponentialImplicit;
        assert!(mc.run_sample(194).completed());
    }

    #[test]
    fn default_scheme_converges_to_modified_heun_as_the_step_shrinks() {
        let mc = study("[stochastic]\nduration = 30", "ou");
        let rows = step_convergence(
            &mc,
            &[
                SchemeChoice::ModifiedHeun,
                SchemeChoice::ExponentialImplicit,
            ],
            1.25e-4,
            &[16, 8, 4, 2, 1],
            4,
            30.0,
        );
        let exp: Vec<&ConvergenceRow> = rows
            .iter()
            .filter(|r| r.scheme == "exponential-implicit")
            .collect();
        assert!(exp.iter().all(|r| r.failed == 0));
        // Per-sample S_ss approaches the Heun reference on the same Brownian path.
        let errors: Vec<f64> = exp.iter().map(|r| r.mean_abs_difference_pct).collect();
        assert!(errors[4] < 0.2 * errors[0], "{rows:?}");
        assert!(errors[4] < 0.5, "{rows:?}");
        let slope =
            crate::verify::log_log_slope(&exp.iter().map(|r| r.dt).collect::<Vec<f64>>(), &errors);
        assert!(slope > 0.7, "slope {slope}: {rows:?}");
    }

    #[test]
    fn a_top_drive_s_ensemble_is_exact_on_its_linear_part_and_split_invariant() {
        // The exponential scheme's exact transition of the top drive's diagonalized blocks
        // against modified Heun on the same Brownian paths, and the same numbers on 1 or 2
        // threads and in any split.
        let mc = study(
            "[stochastic]\nduration = 30\n[top_drive]\nkind = \"soft-torque\"",
            "ou",
        );
        let rows = step_convergence(
            &mc,
            &[
                SchemeChoice::ModifiedHeun,
                SchemeChoice::ExponentialImplicit,
            ],
            1.25e-4,
            &[16, 8, 4, 2, 1],
            4,
            30.0,
        );
        let exp: Vec<&ConvergenceRow> = rows
            .iter()
            .filter(|r| r.scheme == "exponential-implicit")
            .collect();
        assert!(exp.iter().all(|r| r.failed == 0), "{rows:?}");
        let errors: Vec<f64> = exp.iter().map(|r| r.mean_abs_difference_pct).collect();
        assert!(errors[4] < 0.2 * errors[0], "{rows:?}");
        assert!(errors[4] < 0.5, "{rows:?}");
        let one = in_pool(1, || run_samples(&mc, 0..6, &|| {}));
        let two = in_pool(2, || run_samples(&mc, 0..6, &|| {}));
        assert_eq!(one, two);
        let split = merge(vec![
            run_samples(&mc, 3..6, &|| {}),
            run_samples(&mc, 0..3, &|| {}),
        ]);
        assert_eq!(one, split);
    }

    #[test]
    fn without_noise_an_ensemble_reports_the_deterministic_top_speed_and_top_torque() {
        // b2 = 10⁻¹² makes the sample integrate the deterministic model from the warm-up. Its
        // top-speed fluctuation and top-torque extremes over the window, read at the output
        // times, must converge as Δ falls to those of TR-BDF2 (tightened to 10⁻⁹) run through
        // the warm-up and the window at the same output times. For the prescribed top the
        // fluctuation is zero and the torque imposing Ω comes from ξ'; the PI limited to
        // 6 kN m delivers exactly T_max at its peak (100 kN needs 4.94 kN m steadily and the
        // unlimited motor peaks above 6).
        for top in [
            "",
            "[top_drive]\nkind = \"pi\"\ntorque_limit = \"6 kN m\"\n",
        ] {
            let toml = format!(
                "{top}[simulation]\nrelative_tolerance = 1e-9\nabsolute_tolerance = 1e-11\n\
                 output_interval = \"0.02 s\"\nduration = 110\n\
                 [stochastic]\nwarmup = 100\nduration = 10\n[stochastic.ou]\nb2 = 1e-12"
            );
            let mc = study(&toml, "ou");
            let model = Model::new(&mc.case).unwrap();
            let sim = crate::simulate::simulate(&model, &mut |_| {}).unwrap();
            let window: Vec<_> = sim
                .observations
                .iter()
                .filter(|o| o.time >= mc.start_time - 1e-9)
                .collect();
            assert_eq!(window.len(), 501, "{top}");
            let extreme = |f: fn(&crate::system::Observation) -> f64| {
                window
                    .iter()
                    .map(|o| f(o))
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                        (a.min(v), b.max(v))
                    })
            };
            let (w_min, w_max) = extreme(|o| o.top_speed);
            let om = mc.case.operation.top_speed;
            let fluctuation = (w_max - w_min) / (2.0 * om) * 100.0;
            let (t_min, t_max) = extreme(|o| o.top_torque);
            let finest = 5e-4 / 16.0;
            let errors: Vec<[f64; 3]> = [16, 4, 1]
                .iter()
                .map(|&k| {
                    let [sample] =
                        <[SampleResult; 1]>::try_from(on_one_path(&mc, finest, k, 1, 10.0))
                            .unwrap();
                    assert!(sample.completed(), "{top}");
                    [
                        (sample.top_speed_fluctuation_pct - fluctuation).abs(),
                        (sample.min_top_torque - t_min).abs(),
                        (sample.max_top_torque - t_max).abs(),
                    ]
                })
                .collect();
            let range = t_max - t_min;
            if top.is_empty() {
                assert_eq!(fluctuation, 0.0);
                assert!(errors.iter().all(|e| e[0] == 0.0), "{errors:?}");
                assert!(errors[2][2] < 0.2 * errors[0][2], "{errors:?}");
                assert!(errors[2][2] < 0.01 * range, "{errors:?} of {range}");
            } else {
                assert!(fluctuation > 1.0, "{fluctuation}");
                assert!((t_max - 6e3).abs() < 1e-9 * 6e3, "{t_max}");
                assert!(errors.iter().all(|e| e[2] < 1e-9 * 6e3), "{errors:?}");
                assert!(errors[2][0] < 0.2 * errors[0][0], "{errors:?}");
                assert!(
                    errors[2][0] < 0.01 * fluctuation,
                    "{errors:?} of {fluctuation}"
                );
            }
            assert!(range > 1e3, "{top}: {t_min} … {t_max} N m");
            assert!(errors[2][1] < 0.2 * errors[0][1], "{top}: {errors:?}");
            assert!(errors[2][1] < 0.01 * range, "{top}: {errors:?} of {range}");
        }
    }

    /// The samples `0..samples` at step `finest · k`, each step's Wiener increment the sum of
    /// the k increments of `finest` it spans: one Brownian path per sample at every k.
    fn on_one_path(
        mc: &MonteCarlo,
        finest: f64,
        k: u32,
        samples: u64,
        duration: f64,
    ) -> Vec<SampleResult> {
        let spec = RunSpec {
            scheme: mc.scheme,
            dt: finest * f64::from(k),
            duration,
            refinement: k,
        };
        in_batches(mc, 0..samples, &spec, &|| {})
    }

    /// The mean rate of penetration of a sample over its kept trace, m/h.
    fn rate_of_penetration(sample: &SampleResult) -> f64 {
        let v = &sample.trace.bit_axial_speed;
        v.iter().map(|&x| f64::from(x)).sum::<f64>() / v.len() as f64 * 3600.0
    }

    /// The largest |a − b| between two bit-speed traces, rad/s.
    fn largest_difference(a: &[f32], b: &[f32]) -> f64 {
        a.iter()
            .zip(b)
            .map(|(&x, &y)| (f64::from(x) - f64::from(y)).abs())
            .fold(0.0, f64::max)
    }

    const RGD: &str = "[bit_rock]\nlaw = \"rgd\"\n";

    #[test]
    fn an_rgd_ensemble_loses_no_sample_at_100_kn() {
        // The default case with the RGD law at 100 kN and Δ = 5·10⁻⁴ s: violent stick-slip with
        // the bit sticking and bouncing off bottom in every cycle.
        for process in ["ou", "cp"] {
            let mc = study(RGD, process);
            assert_eq!(mc.case.stochastic.dt, 5e-4);
            assert_eq!(mc.case.operation.weight_on_bit, 100e3);
            let samples = run_samples(&mc, 0..128, &|| {});
            let stats = EnsembleStatistics::new(&samples, &mc.output_times());
            assert!(stats.failures.is_empty(), "{process}: {:?}", stats.failures);
            assert_eq!(stats.severity.count, 128);
            assert!(stats.any_axial_reversal, "{process}: the bit bounces");
            assert!(
                samples.iter().all(|s| s.min_bit_speed < 0.05),
                "{process}: every sample sticks"
            );
        }
    }

    #[test]
    fn rgd_results_do_not_depend_on_thread_count_split_batch_or_instruction_set() {
        for process in ["ou", "cp"] {
            let mc = study(
                &format!("{RGD}[stochastic]\nduration = 10\nwarmup = 50"),
                process,
            );
            assert!(mc.start_history.is_some());
            let one = in_pool(1, || run_samples(&mc, 0..20, &|| {}));
            let two = in_pool(2, || run_samples(&mc, 0..20, &|| {}));
            assert_eq!(one, two, "{process}");
            let split = merge(vec![
                run_samples(&mc, 7..20, &|| {}),
                run_samples(&mc, 0..7, &|| {}),
            ]);
            assert_eq!(one, split, "{process}");
            for i in [0, 7, 15, 16, 19] {
                assert_eq!(
                    mc.run_sample(i as u64),
                    one[i],
                    "{process} sample {i} alone"
                );
            }
            let st = &mc.case.stochastic;
            let run = RunSpec {
                scheme: SchemeChoice::ExponentialImplicit,
                dt: st.dt,
                duration: st.duration,
                refinement: 1,
            };
            let indices = std::array::from_fn(|l| 3 + l as u64);
            for isa in InstructionSet::available() {
                let lanes = match &mc.process {
                    AnyProcess::Ou(p) => {
                        mc.run_exponential_with(isa, mc.law.as_ref(), p, indices, &run)
                    }
                    AnyProcess::Cp(p) => {
                        mc.run_exponential_with(isa, mc.law.as_ref(), p, indices, &run)
                    }
                };
                assert_eq!(
                    lanes.as_slice(),
                    &one[3..3 + BATCH_LANES],
                    "{process} {isa:?}"
                );
            }
            assert_ne!(
                one[0].stick_slip_severity_pct,
                one[1].stick_slip_severity_pct
            );
        }
    }

    #[test]
    fn merged_rgd_shards_give_the_same_samples_and_statistics_for_any_number_of_shards() {
        for process in ["ou", "cp"] {
            let mc = study(
                &format!("{RGD}[stochastic]\nduration = 5\nwarmup = 50"),
                process,
            );
            let time = mc.output_times();
            let n = 24;
            let all = run_samples(&mc, 0..n, &|| {});
            let exact = EnsembleStatistics::new(&all, &time);
            for shards in [2, 3, 7] {
                let parts = (0..shards)
                    .rev()
                    .map(|k| run_samples(&mc, shard_range(n, k, shards).unwrap(), &|| {}))
                    .collect();
                let merged = merge(parts);
                assert_eq!(merged, all, "{process} {shards}");
                assert_eq!(EnsembleStatistics::new(&merged, &time), exact);
            }
        }
    }

    #[test]
    fn without_noise_an_rgd_ensemble_converges_to_the_deterministic_integration() {
        // b2 = 10⁻¹² makes A4's relative fluctuation 10⁻¹²: the scheme then integrates the
        // deterministic RGD model, and its bit speed must converge at first order to the
        // study's deterministic continuation (TR-BDF2 from the same warm-up state and the same
        // history, tightened to 10⁻⁹ so that its own error is below the finest scheme's).
        let mc = study(
            &format!(
                "{RGD}[simulation]\nrelative_tolerance = 1e-9\nabsolute_tolerance = 1e-11\n\
                 [stochastic]\nduration = 1\n[stochastic.ou]\nb2 = 1e-12"
            ),
            "ou",
        );
        let deterministic: Vec<f32> = mc
            .deterministic_bit_speed
            .iter()
            .map(|&w| w as f32)
            .collect();
        let finest = 5e-4 / 32.0;
        let levels = [32, 16, 8, 4, 2, 1];
        let errors: Vec<f64> = levels
            .iter()
            .map(|&k| {
                let [sample] =
                    <[SampleResult; 1]>::try_from(on_one_path(&mc, finest, k, 1, 1.0)).unwrap();
                assert!(sample.completed());
                assert_eq!(sample.trace.bit_speed.len(), deterministic.len());
                largest_difference(&sample.trace.bit_speed, &deterministic)
            })
            .collect();
        let steps: Vec<f64> = levels.iter().map(|&k| finest * f64::from(k)).collect();
        let order = crate::verify::log_log_slope(&steps, &errors);
        assert!((0.8..=1.3).contains(&order), "order {order}: {errors:?}");
        let speed = mc
            .deterministic_bit_speed
            .iter()
            .fold(0.0_f64, |m, w| m.max(w.abs()));
        assert!(errors[5] < 1e-3 * speed, "{errors:?} against |w| ≤ {speed}");
    }

    #[test]
    fn an_rgd_ensemble_under_a_torque_limited_motor_agrees_with_modified_heun() {
        // RGD at 100 kN under the default PI: steady drilling needs 8.8 kN m at the top and the
        // unlimited motor peaks at 10.4 kN m, so T_max = 9.5 kN m clips the peaks. The
        // exponential scheme holds the motor's excess in closed form beside the delayed bit
        // load; modified Heun evaluates it in the drift. On the same Brownian paths over 2 s
        // (the stick-slip is chaotic beyond) the two agree as Δ falls, with no sample lost.
        let case = |limit: &str| {
            format!(
                "{RGD}[stochastic]\nduration = 2\n[top_drive]\nkind = \"pi\"\n\
                 torque_limit = \"{limit}\""
            )
        };
        let mc = study(&case("9.5 kN m"), "ou");
        let rows = step_convergence(
            &mc,
            &[
                SchemeChoice::ModifiedHeun,
                SchemeChoice::ExponentialImplicit,
            ],
            5e-4 / 32.0,
            &[32, 8, 2],
            8,
            2.0,
        );
        let exp: Vec<&ConvergenceRow> = rows
            .iter()
            .filter(|r| r.scheme == "exponential-implicit")
            .collect();
        assert!(exp.iter().all(|r| r.failed == 0), "{rows:?}");
        let errors: Vec<f64> = exp.iter().map(|r| r.mean_abs_difference_pct).collect();
        assert!(errors[2] < 0.25 * errors[0], "{rows:?}");
        // The limit acts, and one the motor never reaches changes no number.
        let samples = |toml: &str| run_samples(&study(toml, "ou"), 0..4, &|| {});
        let unlimited = samples(&format!(
            "{RGD}[stochastic]\nduration = 2\n[top_drive]\nkind = \"pi\""
        ));
        assert_ne!(samples(&case("9.5 kN m")), unlimited);
        assert_eq!(samples(&case("1e4 kN m")), unlimited);
    }

    #[test]
    fn rgd_ensembles_converge_in_the_step_strongly_and_weakly() {
        // Over 2 s the paths at different Δ stay close (the RGD stick-slip at 100 kN is chaotic:
        // beyond ≈ 5 s paths on one Brownian path decorrelate), so the strong error is the mean
        // over samples of the largest bit-speed difference against Δ_ref = 5·10⁻⁴/32 on the same
        // Brownian path; the weak errors are those of the mean S_ss and the mean ROP, each bounded
        // by the mean |difference| per sample, which must fall with Δ.
        let finest = 5e-4 / 32.0;
        let levels = [64, 32, 16, 8, 4];
        let n = 48;
        for process in ["ou", "cp"] {
            let mc = study(&format!("{RGD}[stochastic]\nduration = 2"), process);
            let reference = on_one_path(&mc, finest, 1, n, 2.0);
            let mut strong = Vec::new();
            let mut bounds = [Vec::new(), Vec::new()];
            for &k in &levels {
                let runs = on_one_path(&mc, finest, k, n, 2.0);
                assert!(runs.iter().all(SampleResult::completed), "{process} Δ·{k}");
                let pairs = || runs.iter().zip(&reference);
                strong.push(
                    pairs()
                        .map(|(a, b)| largest_difference(&a.trace.bit_speed, &b.trace.bit_speed))
                        .sum::<f64>()
                        / n as f64,
                );
                // Weak: the bias of each mean is within three standard errors of zero.
                for (bound, (what, f)) in bounds.iter_mut().zip([
                    (
                        "S_ss",
                        (|s: &SampleResult| s.stick_slip_severity_pct) as fn(&SampleResult) -> f64,
                    ),
                    ("ROP", rate_of_penetration),
                ]) {
                    let d: Vec<f64> = pairs().map(|(a, b)| f(a) - f(b)).collect();
                    bound.push(d.iter().map(|x| x.abs()).sum::<f64>() / n as f64);
                    let m = ExactMoments::from_slice(&d);
                    let se = m.std() / (n as f64).sqrt();
                    assert!(
                        m.mean().abs() <= 3.0 * se + 1e-12,
                        "{process} Δ·{k} {what}: bias {} ± {se}",
                        m.mean()
                    );
                }
            }
            let steps: Vec<f64> = levels.iter().map(|&k| finest * f64::from(k)).collect();
            let order = crate::verify::log_log_slope(&steps, &strong);
            assert!(
                (0.7..=1.6).contains(&order),
                "{process}: order {order}, {strong:?}"
            );
            assert!(strong[4] < 0.1 * strong[0], "{process}: {strong:?}");
            for bound in &bounds {
                let order = crate::verify::log_log_slope(&steps, bound);
                assert!(order > 0.6, "{process}: order {order} of {bound:?}");
            }
        }
    }
}
