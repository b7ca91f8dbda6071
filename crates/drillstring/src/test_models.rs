//! Reference problems with analytic answers, shared by tests and benchmarks (STYLE example 9).

use crate::config::{Case, Section};

/// A uniform steel bar of `length` metres in `elements` elements, otherwise the default case.
pub fn uniform_bar(length: f64, elements: usize) -> Case {
    Case {
        sections: vec![Section {
            name: "uniform bar".to_string(),
            length,
            outer_diameter: 0.1143,
            inner_diameter: 0.09718,
            youngs_modulus: 210e9,
            density: 7850.0,
            poisson_ratio: 0.29,
            elements,
        }],
        ..Case::default()
    }
}

/// n-th natural frequency (1-based) of a uniform bar fixed at one end and free at the other in
/// torsion: f_n = (2n − 1) c / (4 L), c = √(G/ρ), Hz.
pub fn fixed_free_torsion_hz(case: &Case, n: usize) -> f64 {
    let s = &case.sections[0];
    let g = s.youngs_modulus / (2.0 * (1.0 + s.poisson_ratio));
    (2 * n - 1) as f64 * (g / s.density).sqrt() / (4.0 * s.length)
}

/// n-th flexible natural frequency (1-based) of a free–free uniform bar in axial vibration:
/// f_n = n c / (2 L), c = √(E/ρ), Hz.
pub fn free_free_axial_hz(case: &Case, n: usize) -> f64 {
    let s = &case.sections[0];
    n as f64 * (s.youngs_modulus / s.density).sqrt() / (2.0 * s.length)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fe::FeModel;
    use crate::modal::{Constrained, ModalAnalysis, ModeKind};

    fn errors(kind: ModeKind, mode: usize, meshes: &[usize]) -> Vec<f64> {
        meshes
            .iter()
            .map(|&n| {
                let case = uniform_bar(1000.0, n);
                let exact = match kind {
                    ModeKind::Torsional => fixed_free_torsion_hz(&case, mode),
                    ModeKind::Axial => free_free_axial_hz(&case, mode),
                };
                let fe = FeModel::new(&case).expect("a uniform steel bar meshes");
                let modes = ModalAnalysis::new(&Constrained::new(&fe, false))
                    .expect("a uniform steel bar has modes");
                let fe = modes.first_of(kind, mode)[mode - 1].frequency_hz();
                (fe - exact).abs() / exact
            })
            .collect()
    }

    fn assert_second_order(errors: &[f64]) {
        for pair in errors.windows(2) {
            let order = (pair[0] / pair[1]).log2();
            assert!(
                (order - 2.0).abs() < 0.1,
                "observed order {order} from {errors:?}"
            );
        }
    }

    #[test]
    fn fixed_free_torsion_converges_at_second_order() {
        for mode in [1, 3] {
            let e = errors(ModeKind::Torsional, mode, &[16, 32, 64, 128]);
            assert!(e[3] < 1e-3, "{e:?}");
            assert_second_order(&e);
        }
    }

    #[test]
    fn free_free_axial_converges_at_second_order() {
        for mode in [1, 3] {
            let e = errors(ModeKind::Axial, mode, &[16, 32, 64, 128]);
            assert!(e[3] < 1e-3, "{e:?}");
            assert_second_order(&e);
        }
    }
}
