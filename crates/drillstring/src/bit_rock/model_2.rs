//! "Model 2" of Section 3.6.1, Eq (3.43): a torque-only law with the bit axially locked.

use super::{BitLoad, BitLoadJacobian, BitMotion, BitRockLaw};

/// t_bit = μ W̄ob f(θ) [tanh(w) + α1 w/(1 + α2 w²)], f(θ) = (1 + cos θ)/2, f_bit = 0 (Eq 3.43).
///
/// The harmonic factor is printed "f(θ) = 1/1 (1 + cos θ)"; it is read as (1 + cos θ)/2 (SPEC §4
/// item 8), which keeps the mean factor at one half and the peak at one. The bit is axially
/// locked. Units: μ dimensionless, α1 s/rad, α2 s²/rad². The cutting factor multiplies μ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Model2 {
    /// μ, dimensionless.
    pub mu: f64,
    /// α1, s/rad.
    pub alpha1: f64,
    /// α2, s²/rad².
    pub alpha2: f64,
    /// W̄ob, N.
    pub weight_on_bit: f64,
}

impl BitRockLaw for Model2 {
    fn name(&self) -> &'static str {
        "model-2"
    }

    fn load(&self, m: &BitMotion, cutting_factor: f64) -> BitLoad {
        let w = m.angular_speed;
        let harmonic = 0.5 * (1.0 + m.angle.cos());
        BitLoad {
            axial_force: 0.0,
            torque: cutting_factor
                * self.mu
                * self.weight_on_bit
                * harmonic
                * (w.tanh() + self.alpha1 * w / (1.0 + self.alpha2 * w * w)),
        }
    }

    fn load_and_jacobian(&self, m: &BitMotion, cutting_factor: f64) -> (BitLoad, BitLoadJacobian) {
        let w = m.angular_speed;
        let c = cutting_factor * self.mu * self.weight_on_bit;
        let harmonic = 0.5 * (1.0 + m.angle.cos());
        let den = 1.0 + self.alpha2 * w * w;
        let shape = w.tanh() + self.alpha1 * w / den;
        let dshape =
            1.0 - w.tanh().powi(2) + self.alpha1 * (1.0 - self.alpha2 * w * w) / (den * den);
        (
            BitLoad {
                axial_force: 0.0,
                torque: c * harmonic * shape,
            },
            BitLoadJacobian {
                torque_angular_speed: c * harmonic * dshape,
                torque_angle: -0.5 * c * m.angle.sin() * shape,
                ..BitLoadJacobian::default()
            },
        )
    }

    fn axially_locked(&self) -> bool {
        true
    }

    fn nominal_weight_on_bit(&self) -> f64 {
        self.weight_on_bit
    }

    /// f(θ) is taken at θ = 0 (its peak) for the curve.
    fn torque_at_nominal_weight(&self, w: f64) -> f64 {
        self.load(
            &BitMotion {
                angular_speed: w,
                ..BitMotion::default()
            },
            1.0,
        )
        .torque
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bit_rock::check_law;

    #[test]
    fn passes_the_shared_law_checks() {
        check_law(&Model2 {
            mu: 0.04,
            alpha1: 1.0,
            alpha2: 1.0,
            weight_on_bit: 100e3,
        });
    }

    #[test]
    fn torque_follows_eq_3_43() {
        let law = Model2 {
            mu: 0.04,
            alpha1: 1.0,
            alpha2: 1.0,
            weight_on_bit: 255e3,
        };
        let t = law.load(
            &BitMotion {
                axial_speed: 0.0,
                angular_speed: 1.0,
                angle: std::f64::consts::PI / 2.0,
            },
            1.0,
        );
        let expected = 0.04 * 255e3 * 0.5 * (1.0_f64.tanh() + 0.5);
        assert!((t.torque - expected).abs() < 1e-9 * expected);
        assert_eq!(t.axial_force, 0.0);
    }
}
