//! Mesh convergence of the finite-element model (Section 3.6.2, Fig 3.5): how a natural
//! frequency changes as every section is refined in proportion.
//!
//! The dissertation chooses its mesh by the relative change of the 20th natural frequency
//! between consecutive meshes (about 0.5 % at its 48 elements). This module computes that
//! study for any case; plotting and files belong to the caller.

use crate::config::Case;
use crate::fe::FeModel;
use crate::modal::{Constrained, ModalAnalysis};
use crate::simulate::ModelError;
use std::ops::RangeInclusive;

/// Refinement levels of the study: level k gives every section round(n·k/16) elements (at least
/// one), n its element count in the case, so level 16 is the case's own mesh and, for the
/// default 32 + 16 elements, consecutive levels differ by one BHA element.
pub const CONVERGENCE_LEVELS: RangeInclusive<usize> = 10..=32;

/// The case mesh's level in [`CONVERGENCE_LEVELS`].
const CASE_LEVEL: usize = 16;

/// The mode whose frequency Fig 3.5 follows, in Table 3.2's numbering (flexible modes from 1).
pub const FIG_3_5_MODE: usize = 20;

/// One mesh of the convergence study.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct MeshLevel {
    /// Elements of the whole string.
    pub elements: usize,
    /// The followed natural frequency, Hz.
    pub frequency_hz: f64,
    /// |f − f_previous| / f against the previous (coarser) mesh; NaN for the first.
    pub relative_change: f64,
}

/// The `mode`-th flexible natural frequency (Table 3.2 numbering) at every level of
/// [`CONVERGENCE_LEVELS`] (Fig 3.5 with `mode` = [`FIG_3_5_MODE`]). A mesh too coarse to have
/// that many flexible modes is left out. Fails like [`crate::simulate::Model::new`] on a mesh the
/// case's memory limit does not allow or numbers it cannot hold.
pub fn frequency_convergence(case: &Case, mode: usize) -> Result<Vec<MeshLevel>, ModelError> {
    let mut levels: Vec<MeshLevel> = Vec::new();
    for k in CONVERGENCE_LEVELS {
        let mut c = case.clone();
        for s in &mut c.sections {
            s.elements = ((s.elements * k) as f64 / CASE_LEVEL as f64)
                .round()
                .max(1.0) as usize;
        }
        crate::resources::check_model(&c)?;
        let fe = FeModel::new(&c)?;
        let modes = ModalAnalysis::new(&Constrained::new(&fe, false))?;
        let Some(frequency_hz) = mode
            .checked_sub(1)
            .and_then(|i| modes.flexible.get(i))
            .map(|m| m.frequency_hz())
        else {
            continue;
        };
        let relative_change = levels.last().map_or(f64::NAN, |p| {
            (frequency_hz - p.frequency_hz).abs() / frequency_hz
        });
        levels.push(MeshLevel {
            elements: c.elements(),
            frequency_hz,
            relative_change,
        });
    }
    Ok(levels)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_20th_frequency_converges_like_fig_3_5() {
        let levels = frequency_convergence(&Case::default(), FIG_3_5_MODE).unwrap();
        let at_48 = levels
            .iter()
            .find(|l| l.elements == 48)
            .expect("the case mesh is a level");
        // The dissertation reports a relative change of about 0.5 % at 48 elements.
        assert!(at_48.relative_change < 0.01, "{at_48:?}");
        // Refinement keeps lowering the (over-estimated) frequency, ever more slowly.
        for pair in levels.windows(2).skip(1) {
            assert!(pair[1].frequency_hz < pair[0].frequency_hz, "{pair:?}");
            assert!(
                pair[1].relative_change < pair[0].relative_change * 1.01,
                "{pair:?}"
            );
        }
    }

    #[test]
    fn a_bar_frequency_converges_to_the_analytic_one() {
        // A single uniform section: the fixed–free torsional bar has f_n = (2n − 1) c / (4L),
        // c = √(G/ρ); the finer meshes of the study approach it from above.
        let case = Case::from_toml(
            "[[string.section]]\nname = \"bar\"\nlength = 1000\nouter_diameter = 0.1\n\
             inner_diameter = 0.05\nyoungs_modulus = 210e9\ndensity = 7850\n\
             poisson_ratio = 0.3\nelements = 16\n",
        )
        .expect("case");
        let levels = frequency_convergence(&case, 1).unwrap();
        let g = 210e9 / (2.0 * 1.3);
        let exact = (g / 7850.0_f64).sqrt() / 4000.0;
        let errors: Vec<f64> = levels
            .iter()
            .map(|l| (l.frequency_hz - exact) / exact)
            .collect();
        assert!(errors.iter().all(|e| *e >= -1e-9), "{errors:?}");
        assert!(errors.windows(2).all(|w| w[1] <= w[0]), "{errors:?}");
        assert!(*errors.last().expect("levels") < 1e-3, "{errors:?}");
    }
}
