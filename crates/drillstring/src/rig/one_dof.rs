//! The 1-DOF torsional rig model: Eq (A.1) with the law of Eq (A.11).

use super::RigStructure;
use crate::bit_rock::{BitMotion, BitRockLaw, Rig1Dof};
use crate::integrate::SecondOrderSystem;
use crate::linalg::{DenseLu, Singular};

/// I θ̈ + c_t θ̇ + k_t θ = −t_bit(θ̇) + c_t Ω + k_t Ω t, Eq (A.1), with θ = θ_bit (rad), the top
/// driven at the constant speed Ω and t_bit from [`Rig1Dof`] (Eq A.11) at a constant weight on
/// bit. The state is q = (θ_bit), v = (θ̇_bit).
#[derive(Debug, Clone)]
pub struct OneDofRig {
    /// Inertia, damping, stiffness and top speed (Table A.1).
    pub structure: RigStructure,
    /// The bit–rock law of Eq (A.11).
    pub law: Rig1Dof,
    lu: DenseLu,
}

impl OneDofRig {
    /// The model for `structure` and `law`.
    pub fn new(structure: RigStructure, law: Rig1Dof) -> Self {
        OneDofRig {
            structure,
            law,
            lu: DenseLu::new(1),
        }
    }

    /// Torque on bit at bit speed `w` (rad/s), N m.
    pub fn torque_on_bit(&self, w: f64) -> f64 {
        self.law
            .load(
                &BitMotion {
                    angular_speed: w,
                    ..BitMotion::default()
                },
                1.0,
            )
            .torque
    }
}

impl SecondOrderSystem for OneDofRig {
    fn dofs(&self) -> usize {
        1
    }

    fn mass_mul_inplace(&self, x: &[f64], out: &mut [f64]) {
        out[0] = self.structure.inertia * x[0];
    }

    fn mass_solve_inplace(&self, x: &mut [f64]) {
        x[0] /= self.structure.inertia;
    }

    fn force_inplace(&mut self, t: f64, q: &[f64], v: &[f64], out: &mut [f64]) {
        let s = &self.structure;
        let omega = s.top_speed;
        out[0] = s.torsional_damping * (omega - v[0]) + s.torsional_stiffness * (omega * t - q[0])
            - self.torque_on_bit(v[0]);
    }

    fn factor_inplace(&mut self, _t: f64, _q: &[f64], v: &[f64], c: f64) -> Result<(), Singular> {
        let s = &self.structure;
        let (_, jac) = self.law.load_and_jacobian(
            &BitMotion {
                angular_speed: v[0],
                ..BitMotion::default()
            },
            1.0,
        );
        let r_v = -s.torsional_damping - jac.torque_angular_speed;
        let r_q = -s.torsional_stiffness;
        self.lu.entries_mut()[0] = s.inertia - c * r_v - c * c * r_q;
        self.lu.factor_inplace()
    }

    fn force_q_jacobian_mul_inplace(&self, x: &[f64], out: &mut [f64]) {
        out[0] = -self.structure.torsional_stiffness * x[0];
    }

    fn solve_inplace(&self, x: &mut [f64]) {
        self.lu.solve_inplace(x);
    }
}
