//! The bit–rock laws through which the random factor Y(t) is observed: a law is read as
//! t_bit = Y · C(w, 𝒲ob) + R(w, 𝒲ob), affine in Y because Y multiplies one coefficient.

use crate::bit_rock::{BitMotion, BitRockLaw, Rig1Dof};
use crate::rig::{RigCase, RigModelKind, TwoDofLaw, law_name};

/// A rig law split into the part the random factor scales and the part it does not.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum IdentificationLaw {
    /// Eq (A.11) with the measured weight on bit in place of the constant 𝒲ob: Y multiplies b0,
    /// so C is the whole law and R = 0.
    OneDof(Rig1Dof),
    /// Eqs (A.5)–(A.8), t_bit = (a4/n_b) Z² U̇/θ̇ + a5 Z: Y multiplies a4, R = a5 Z. The rate of
    /// penetration U̇ was not measured; it follows from the measured WOB by inverting Eq (A.6)
    /// ([`TwoDofLaw::rate_of_penetration`]).
    TwoDof {
        /// The coefficients.
        law: TwoDofLaw,
        /// Number of blades n_b.
        blades: f64,
    },
}

impl IdentificationLaw {
    /// The law of the case's model `kind` with the case's coefficients.
    pub fn from_case(case: &RigCase, kind: RigModelKind) -> Self {
        match kind {
            RigModelKind::OneDof => IdentificationLaw::OneDof(case.one_dof),
            RigModelKind::TwoDof => IdentificationLaw::TwoDof {
                law: case.two_dof,
                blades: case.structure.blades,
            },
        }
    }

    /// The model whose law this is.
    pub fn kind(&self) -> RigModelKind {
        match self {
            IdentificationLaw::OneDof(_) => RigModelKind::OneDof,
            IdentificationLaw::TwoDof { .. } => RigModelKind::TwoDof,
        }
    }

    /// Its name: "rig-1dof" or "rig-2dof".
    pub fn name(&self) -> &'static str {
        law_name(self.kind())
    }

    /// The coefficient that Y multiplies.
    pub fn random_coefficient(&self) -> &'static str {
        match self {
            IdentificationLaw::OneDof(_) => "b0",
            IdentificationLaw::TwoDof { .. } => "a4",
        }
    }

    /// The coefficients, SI units, by their case-file names.
    pub fn parameters(&self) -> Vec<(&'static str, f64)> {
        match self {
            IdentificationLaw::OneDof(l) => {
                vec![("b0", l.b0), ("b1", l.b1), ("b2", l.b2), ("b3", l.b3)]
            }
            IdentificationLaw::TwoDof { law, blades } => vec![
                ("a1", law.a1),
                ("a2", law.a2),
                ("a3", law.a3),
                ("a4", law.a4),
                ("a5", law.a5),
                ("epsilon", law.epsilon),
                ("blades", *blades),
            ],
        }
    }

    /// (C, R) at bit speed `bit_speed` (rad/s) and weight on bit `weight_on_bit` (N), N m:
    /// C = t_bit at Y = 1 minus t_bit at Y = 0, R = t_bit at Y = 0.
    pub fn split(&self, bit_speed: f64, weight_on_bit: f64) -> (f64, f64) {
        match *self {
            IdentificationLaw::OneDof(l) => split(
                &Rig1Dof { weight_on_bit, ..l },
                BitMotion {
                    angular_speed: bit_speed,
                    ..BitMotion::default()
                },
            ),
            IdentificationLaw::TwoDof { law, blades } => split(
                &law.bit_rock(blades),
                BitMotion {
                    axial_speed: law.rate_of_penetration(bit_speed, weight_on_bit),
                    angular_speed: bit_speed,
                    angle: 0.0,
                },
            ),
        }
    }

    /// Why the cutting term vanishes on every turning sample, for the error that says so.
    pub fn vanishing_reason(&self) -> String {
        match self {
            IdentificationLaw::OneDof(l) => format!(
                "t_bit = b0 𝒲ob tanh(b1 w)(1 + b2/(1 + b3 w²)) (Eq A.11) is zero wherever the \
                 bit turns (b0 = {} m, is the weight on bit zero?)",
                l.b0
            ),
            IdentificationLaw::TwoDof { law, .. } => format!(
                "its cutting term (a4/n_b) Z² U̇/θ̇ (Eq A.5) is zero on every sample: the rate of \
                 penetration U̇ = Z²(a2 𝒲ob − a1) + a3 θ̇ Z that Eq (A.6) gives for the measured \
                 WOB is zero (the WOB stays below (a1 − a3 θ̇/Z)/a2, at most a1/a2 = {:.1} N)",
                law.a1 / law.a2
            ),
        }
    }
}

/// (t_bit(Y = 1) − t_bit(Y = 0), t_bit(Y = 0)) of `law` for `motion`.
fn split(law: &impl BitRockLaw, motion: BitMotion) -> (f64, f64) {
    let rest = law.load(&motion, 0.0).torque;
    (law.load(&motion, 1.0).torque - rest, rest)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_dof_split_is_the_whole_law_at_the_measured_weight() {
        let case = RigCase::default();
        let law = IdentificationLaw::from_case(&case, RigModelKind::OneDof);
        let (c, r) = law.split(8.6, 600.0);
        let l = case.one_dof;
        let expected =
            l.b0 * 600.0 * (l.b1 * 8.6f64).tanh() * (1.0 + l.b2 / (1.0 + l.b3 * 8.6 * 8.6));
        assert!((c / expected - 1.0).abs() < 1e-12, "{c} vs {expected}");
        assert_eq!(r, 0.0);
        assert_eq!(law.random_coefficient(), "b0");
    }

    #[test]
    fn two_dof_split_separates_cutting_from_friction() {
        let case = RigCase::default();
        let law = IdentificationLaw::from_case(&case, RigModelKind::TwoDof);
        let t = case.two_dof;
        let (w, wob) = (8.6, 554.0);
        let (c, r) = law.split(w, wob);
        let z = w / (w * w + t.epsilon * t.epsilon).sqrt();
        let rop = t.rate_of_penetration(w, wob);
        assert!(rop > 0.0);
        let cutting = t.a4 / case.structure.blades * z * z * rop / w;
        assert!((c / cutting - 1.0).abs() < 1e-9, "{c} vs {cutting}");
        assert!((r / (t.a5 * z) - 1.0).abs() < 1e-12);
        // Below a1/a2 the body does not penetrate and nothing is cut.
        assert_eq!(law.split(w, 100.0).0, 0.0);
    }
}
