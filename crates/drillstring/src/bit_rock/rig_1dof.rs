//! The 1-DOF laboratory-rig law, Eq (A.11), at a constant weight on bit.

use super::{BitLoad, BitLoadJacobian, BitMotion, BitRockLaw};

/// t_bit = b0 𝒲ob tanh(b1 w) [1 + b2/(1 + b3 w²)], f_bit = 0 (Eq A.11, Appendix A.4).
///
/// Eq (A.11) is printed t_bit = b0 𝒲ob [tanh(b1 w) + b2/(1 + b3 w²)]. Its second term does not
/// change sign with w, so as printed the torque at rest is b0 𝒲ob b2 and, for a bit turning
/// backwards, drives it further backwards — not a friction law. The law is therefore made odd
/// by giving the velocity-weakening term the sign of the rotation through the same tanh(b1 w):
/// for b1 |w| ≫ 1 (above ~2 rad/s with b1 = 1.5 s/rad) it equals the printed law. Units: b0 m,
/// b1 s/rad, b2 dimensionless, b3 s²/rad²; 𝒲ob = 550 N in the dissertation. The cutting factor
/// multiplies b0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rig1Dof {
    /// b0, m.
    pub b0: f64,
    /// b1, s/rad.
    pub b1: f64,
    /// b2, dimensionless.
    pub b2: f64,
    /// b3, s²/rad².
    pub b3: f64,
    /// Constant 𝒲ob, N.
    pub weight_on_bit: f64,
}

impl BitRockLaw for Rig1Dof {
    fn name(&self) -> &'static str {
        "rig-1dof"
    }

    fn load(&self, m: &BitMotion, cutting_factor: f64) -> BitLoad {
        let w = m.angular_speed;
        BitLoad {
            axial_force: 0.0,
            torque: cutting_factor
                * self.b0
                * self.weight_on_bit
                * (self.b1 * w).tanh()
                * (1.0 + self.b2 / (1.0 + self.b3 * w * w)),
        }
    }

    fn load_and_jacobian(&self, m: &BitMotion, cutting_factor: f64) -> (BitLoad, BitLoadJacobian) {
        let w = m.angular_speed;
        let c = cutting_factor * self.b0 * self.weight_on_bit;
        let th = (self.b1 * w).tanh();
        let den = 1.0 + self.b3 * w * w;
        let bump = 1.0 + self.b2 / den;
        let dbump = -self.b2 * 2.0 * self.b3 * w / (den * den);
        (
            BitLoad {
                axial_force: 0.0,
                torque: c * th * bump,
            },
            BitLoadJacobian {
                torque_angular_speed: c * (self.b1 * (1.0 - th * th) * bump + th * dbump),
                ..BitLoadJacobian::default()
            },
        )
    }

    fn nominal_weight_on_bit(&self) -> f64 {
        self.weight_on_bit
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bit_rock::check_law;

    fn dissertation() -> Rig1Dof {
        Rig1Dof {
            b0: 0.0022,
            b1: 1.5,
            b2: 1.5,
            b3: 0.01,
            weight_on_bit: 550.0,
        }
    }

    #[test]
    fn passes_the_shared_law_checks() {
        check_law(&dissertation());
    }

    #[test]
    fn equals_the_printed_law_away_from_rest_and_weakens_with_speed() {
        let law = dissertation();
        for &w in &[4.0_f64, 8.6, 15.0] {
            let printed = 0.0022 * 550.0 * ((1.5 * w).tanh() + 1.5 / (1.0 + 0.01 * w * w));
            let t = law.torque_at_nominal_weight(w);
            assert!(
                (t / printed - 1.0).abs() < 0.01,
                "w = {w}: {t} vs printed {printed}"
            );
        }
        assert!(law.torque_at_nominal_weight(1.5) > law.torque_at_nominal_weight(8.6));
    }
}
