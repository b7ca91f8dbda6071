//! What a run will need, known before it starts: memory estimates checked against the case's
//! `resources.memory_limit`, so that a mesh of 10⁵ elements or an output interval of 10⁻³⁰ s is
//! refused with a message instead of aborting in an allocation or running without end.
//!
//! The estimates count the large allocations only (dense FE matrices and eigenproblems, stored
//! outputs, kept Monte Carlo traces); they are upper bounds within a small factor.

use crate::config::{Case, ModelKind};
use crate::ensemble::SampleResult;

/// A run that would need more memory than the case allows.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "{what} needs about {}, above resources.memory_limit = {}: raise the limit in the case file \
     (e.g. memory_limit = \"16 GiB\") or make the run smaller",
    format_bytes(*needed),
    format_bytes(*limit)
)]
pub struct MemoryError {
    /// What was estimated, with the sizes that drive it.
    pub what: String,
    /// Estimated bytes.
    pub needed: f64,
    /// The limit, bytes.
    pub limit: f64,
}

/// Bytes as "3.2 GiB", "512.0 MiB" or "12.0 kiB".
pub fn format_bytes(bytes: f64) -> String {
    const UNITS: [(&str, f64); 4] = [
        ("TiB", 1_099_511_627_776.0),
        ("GiB", 1_073_741_824.0),
        ("MiB", 1_048_576.0),
        ("kiB", 1024.0),
    ];
    for (unit, size) in UNITS {
        if bytes >= size {
            let value = bytes / size;
            return if value < 1e4 {
                format!("{value:.1} {unit}")
            } else {
                format!("{value:.1e} {unit}")
            };
        }
    }
    format!("{bytes:.0} B")
}

/// Refuses `bytes` above the case's limit.
pub fn check(case: &Case, what: impl FnOnce() -> String, bytes: f64) -> Result<(), MemoryError> {
    let limit = case.resources.memory_limit;
    if bytes.is_finite() && bytes <= limit {
        Ok(())
    } else {
        Err(MemoryError {
            what: what(),
            needed: bytes,
            limit,
        })
    }
}

/// Number of FE degrees of freedom of the case's mesh.
fn dofs(case: &Case) -> f64 {
    let elements: f64 = case.sections.iter().map(|s| s.elements as f64).sum();
    2.0 * (elements + 1.0)
}

/// The FE model and its modal analysis: M, K_e, D and their constrained copies (dense), and the
/// two block eigenproblems with their factors and eigenvectors.
pub fn model_bytes(case: &Case) -> f64 {
    let n = dofs(case);
    8.0 * (6.0 * n * n + 6.0 * (n / 2.0) * (n / 2.0) * 2.0)
}

/// Checks the model of `case` against the limit.
pub fn check_model(case: &Case) -> Result<(), MemoryError> {
    check(
        case,
        || {
            format!(
                "the finite-element model of {} elements ({} DOFs, dense matrices)",
                case.elements(),
                dofs(case)
            )
        },
        model_bytes(case),
    )
}

/// Stored states of a deterministic run: one state vector and one observation per output time,
/// and the time series written from them.
pub fn simulation_bytes(case: &Case) -> f64 {
    let outputs = case.simulation.duration / case.simulation.output_interval + 2.0;
    let state = match case.model.kind {
        ModelKind::Reduced => {
            2.0 * (case.model.torsional_modes + case.model.axial_modes + 2) as f64
        }
        ModelKind::Full => 2.0 * dofs(case),
    };
    outputs * (8.0 * state + 24.0 + 2.0 * 8.0 * 16.0)
}

/// Checks a deterministic run of `case` against the limit.
pub fn check_simulation(case: &Case) -> Result<(), MemoryError> {
    check(
        case,
        || {
            format!(
                "a {} s run with output every {:e} s ({:.3e} outputs)",
                case.simulation.duration,
                case.simulation.output_interval,
                case.simulation.duration / case.simulation.output_interval
            )
        },
        simulation_bytes(case),
    )
}

/// What one kept sample costs besides its trace floats: the [`SampleResult`] itself and the
/// allocator's bookkeeping of its four signal buffers (counted as 32 B each).
const SAMPLE_OVERHEAD_BYTES: f64 = (std::mem::size_of::<SampleResult>() + 4 * 32) as f64;

/// Kept samples of a Monte Carlo ensemble of `samples` samples (four f32 signals per output
/// time, and each sample's record) and the envelopes and spectra reduced from them.
pub fn ensemble_bytes(case: &Case, samples: u64) -> f64 {
    let st = &case.stochastic;
    let outputs = st.duration / st.output_interval + 2.0;
    samples as f64 * (outputs * 4.0 * 4.0 * 1.5 + SAMPLE_OVERHEAD_BYTES) + outputs * 16.0 * 8.0
}

/// Checks an ensemble of `samples` samples of `case` against the limit.
pub fn check_ensemble(case: &Case, samples: u64) -> Result<(), MemoryError> {
    let st = &case.stochastic;
    check(
        case,
        || {
            format!(
                "an ensemble of {samples} samples of {} s kept every {} s",
                st.duration, st.output_interval
            )
        },
        ensemble_bytes(case, samples),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn huge_meshes_outputs_and_ensembles_are_refused_before_allocating() {
        let big_mesh = Case::from_toml("[[string.section]]\nlength = 1000\nouter_diameter = 0.1\ninner_diameter = 0.05\nyoungs_modulus = 2.1e11\ndensity = 7850\npoisson_ratio = 0.29\nelements = 100000").unwrap();
        let e = check_model(&big_mesh).unwrap_err();
        assert!(e.needed > 1e11, "{e}");
        assert!(e.to_string().contains("100000 elements"), "{e}");
        assert!(
            e.to_string().contains("resources.memory_limit = 4.0 GiB"),
            "{e}"
        );
        // Element counts that overflow a sum saturate and are refused, not wrapped.
        let section = "[[string.section]]\nlength = 1000\nouter_diameter = 0.1\ninner_diameter = 0.05\nyoungs_modulus = 2.1e11\ndensity = 7850\npoisson_ratio = 0.29\nelements = 9223372036854775807\n";
        let huge = Case::from_toml(&section.repeat(3)).unwrap();
        assert_eq!(huge.elements(), usize::MAX);
        let e = check_model(&huge).unwrap_err().to_string();
        assert!(e.contains(&format!("{} elements", usize::MAX)), "{e}");
        let fine = Case::from_toml("[simulation]\noutput_interval = \"1e-6 s\"").unwrap();
        assert!(check_simulation(&fine).is_err());
        let tiny = Case::from_toml("[simulation]\noutput_interval = \"1e-30 s\"").unwrap();
        assert!(check_simulation(&tiny).is_err());
        let default = Case::default();
        assert!(check_model(&default).is_ok() && check_simulation(&default).is_ok());
        assert!(check_ensemble(&default, 1000).is_ok());
        assert!(check_ensemble(&default, 1_000_000).is_err());
        // A sample kept at a single output time still costs its record: 10⁸ of them are far
        // above 4 GiB although their trace floats alone (≈ 4.8 GB) are near it.
        let one_output = Case::from_toml(
            "[stochastic]\nduration = \"0.01 s\"\noutput_interval = \"0.01 s\"\ndt = \"0.01 s\"",
        )
        .unwrap();
        let per_sample = ensemble_bytes(&one_output, 2) - ensemble_bytes(&one_output, 1);
        assert!(
            per_sample >= std::mem::size_of::<SampleResult>() as f64 + 3.0 * 4.0 * 4.0,
            "{per_sample}"
        );
        assert!(check_ensemble(&one_output, 60_000_000).is_err());
        // The limit is the user's to raise: 10⁷ outputs need ≈ 4.5 GiB.
        let short = "[simulation]\nduration = 10\nwindow = 5\noutput_interval = \"1e-6 s\"\n";
        assert!(check_simulation(&Case::from_toml(short).unwrap()).is_err());
        let raised = format!("{short}[resources]\nmemory_limit = \"16 GiB\"");
        assert!(check_simulation(&Case::from_toml(&raised).unwrap()).is_ok());
        // The guard cannot be switched off: a limit above 1 PiB (or infinite in SI units) is
        // bad input, not a licence to reserve 10²¹ bytes.
        for limit in ["\"1e30 B\"", "\"1e300 GiB\"", "\"2000000 GiB\""] {
            let toml = format!("[resources]\nmemory_limit = {limit}");
            let err = Case::from_toml(&toml).unwrap_err().to_string();
            assert!(err.contains("resources.memory_limit"), "{limit}: {err}");
        }
    }
}
