//! The 2-DOF axial–torsional rig model, Eqs (A.1)–(A.8).
//!
//! Three printed typos are resolved here (the evidence is in the doc comments below and in the
//! tests): the regularization Z of Eq (A.8) takes θ̇_bit, not θ_bit; the depth of cut of Eq (A.7)
//! is U̇/(n_b θ̇_bit), not U/(n_b θ̇_bit); and the signs of Eq (A.6) are those of Eq (3.33).

use super::RigStructure;
use crate::bit_rock::{BitLoad, BitLoadJacobian, BitMotion, BitRockLaw, TuckerWang};
use crate::integrate::SecondOrderSystem;
use crate::linalg::{DenseLu, Singular};

/// The bit–rock and jack coefficients of the 2-DOF model (Eqs A.4–A.8), SI units.
///
/// Units: a1 m/s, a2 m/(N s), a3 m/rad, a4 N rad, a5 N m, ε rad/s, H̄0 N, h dimensionless.
///
/// **a2.** The captions of Figs A.9–A.13 print a2 = "5x10^6 m/s/N". The unit m/s/N is the unit
/// m/(N s) of a2 at full scale (5.672·10⁻⁸); the exponent has lost its minus sign. With
/// a2 = 5·10⁶ the WOB terms a1/a2 ≈ 5·10⁻¹⁰ N and a3 w/(a2 Z) ≈ 4·10⁻¹⁰ N vanish and the
/// axial damper 1/(a2 Z²) ≈ 2·10⁻⁷ N s/m cannot hold the test body: it accelerates into the
/// bit under the ≈ 500 N jack force without limit. With a2 = 5·10⁻⁶ m/(N s), a1/a2 = 520 N is
/// the level of the measured WOB (≈ 550 N) just as a1/a2 ≈ 60 kN is of W̄ob = 100 kN at full
/// scale, and the rate of penetration is ≈ 1.5 mm/s.
///
/// **ε.** The captions give "e = 1 rad²/s²" and "1.5 rad²/s²": ε enters as √(θ̇² + ε²), so it
/// is a speed; the printed unit is that of ε². We take ε in rad/s with the printed number.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TwoDofLaw {
    /// a1, m/s.
    pub a1: f64,
    /// a2, m/(N s).
    pub a2: f64,
    /// a3, m/rad.
    pub a3: f64,
    /// a4, N rad.
    pub a4: f64,
    /// a5, N m.
    pub a5: f64,
    /// ε, rad/s.
    pub epsilon: f64,
    /// Mean jack force H̄0, N (Eq A.4).
    pub mean_jack_force: f64,
    /// Relative amplitude h of the jack force (Eq A.4).
    pub jack_amplitude: f64,
}

impl TwoDofLaw {
    /// The calibration of Figs A.9–A.11, with H̄0 and h of Table A.1, and a2 = 5e-6
    /// m/(N s) rather than the printed 5e6 (see the type's docs).
    ///
    /// **What it gives** at Ω = 82 RPM over 37–41 s (10 Hz low-pass): a bit-speed oscillation
    /// at 2.73 Hz (run 175: 2.70 Hz) with S_ss ≈ 50 % (49.7 %), the bit slowing to about half
    /// of Ω and never stopping. That is not stick-slip by the dissertation's definition (severe
    /// for S_ss > 50 %, Section 3.5), and well below run 175's 117 %; the mean TOB (0.95 N m) is
    /// less than half the measured 2.11 N m. `--calibrate` reaches run 175's severity.
    pub fn fig_a9() -> Self {
        TwoDofLaw {
            a1: 0.0026,
            a2: 5e-6,
            a3: 2.0610e-4,
            a4: 8751.6,
            a5: 0.0875,
            epsilon: 1.0,
            mean_jack_force: 524.42,
            jack_amplitude: 0.17,
        }
    }

    /// The calibration of Figs A.12–A.13, with H̄0 and h of Table A.1: S_ss ≈ 69 % at 2.74 Hz
    /// (severe by the 50 % threshold, the bit still not stopping).
    pub fn fig_a12() -> Self {
        TwoDofLaw {
            a1: 0.0011,
            a3: 9.16e-5,
            a4: 6732.0,
            a5: 0.3471,
            epsilon: 1.5,
            ..Self::fig_a9()
        }
    }

    /// The law of Eqs (A.5)–(A.8) as a [`TuckerWang`] law whose axial force is the whole WOB.
    ///
    /// Eq (A.5) with d = U̇/(n_b θ̇) reads t_bit = (a4/n_b) Z² U̇/θ̇ + a5 Z, which is Eq (3.34)
    /// with a4 → a4/n_b. **Eq (A.7)** prints d = U/(n_b θ̇): then d has units m s/rad and
    /// a4 Z² d is N m s, not a torque, and d would grow with the drilled depth for ever; with
    /// the penetration speed U̇, d is m/rad (depth per radian per blade) and a4 d is N m.
    /// **Eq (A.8)** prints Z = θ/√(θ̇² + ε²), which is not dimensionless and grows with the
    /// accumulated angle; Z = θ̇/√(θ̇² + ε²) as in Eq (3.32). **Eq (A.6)** prints
    /// 𝒲ob = −U̇/(a2 Z²) + a3 θ̇/(a2 Z) − a1/a2: with U positive in the direction the jack
    /// lifts the body (Eq A.2), −U̇/(a2 Z²) in M Ü = … − 𝒲ob is a *negative* damper with time
    /// constant M a2 Z² ≈ 20 µs — the body would leave exponentially. The signs of Eq (3.33)
    /// (the same flip as Eq 4.29, SPEC §4.2) give a positive damper and a WOB that rises with
    /// the rate of penetration: 𝒲ob = U̇/(a2 Z²) − a3 θ̇/(a2 Z) + a1/a2.
    pub fn bit_rock(&self, blades: f64) -> TuckerWang {
        TuckerWang {
            a1: self.a1,
            a2: self.a2,
            a3: self.a3,
            a4: self.a4 / blades,
            a5: self.a5,
            epsilon: self.epsilon,
            weight_on_bit: 0.0,
        }
    }

    /// Rate of penetration U̇ (m/s) at which the WOB of Eq (A.6) equals `weight_on_bit` (N) at
    /// bit speed `w` (rad/s): U̇ = Z² (a2 𝒲ob − a1) + a3 θ̇ Z, floored at zero.
    pub fn rate_of_penetration(&self, w: f64, weight_on_bit: f64) -> f64 {
        let z = w / (w * w + self.epsilon * self.epsilon).sqrt();
        (z * z * (self.a2 * weight_on_bit - self.a1) + self.a3 * w * z).max(0.0)
    }
}

/// The 2-DOF rig (Fig A.3): torsion of the bar and disc, Eq (A.1), and the axial motion U of the
/// concrete test body lifted by the jack, Eq (A.2),
///
/// ```text
/// I θ̈ + c_t θ̇ + k_t θ = −t_bit + c_t Ω + k_t Ω t                (A.1)
/// M Ü = H̄0 (1 + h cos(n_b θ)) − M g − 𝒲ob                        (A.2), (A.4)
/// ```
///
/// with U positive upward (into the bit), so U̇ is the rate of penetration, and t_bit, 𝒲ob from
/// [`TwoDofLaw::bit_rock`]. State q = [θ_bit, U], v = [θ̇_bit, U̇].
#[derive(Debug, Clone)]
pub struct TwoDofRig {
    /// Inertia, damping, stiffness, body mass and top speed (Table A.1).
    pub structure: RigStructure,
    /// Bit–rock and jack coefficients.
    pub law: TwoDofLaw,
    bit_rock: TuckerWang,
    lu: DenseLu,
    r_q: [f64; 4],
}

impl TwoDofRig {
    /// The model for `structure` and `law`.
    pub fn new(structure: RigStructure, law: TwoDofLaw) -> Self {
        TwoDofRig {
            bit_rock: law.bit_rock(structure.blades),
            structure,
            law,
            lu: DenseLu::new(2),
            r_q: [0.0; 4],
        }
    }

    /// Jack force H0 = H̄0 (1 + h cos(n_b θ)), Eq (A.4), N.
    pub fn jack_force(&self, angle: f64) -> f64 {
        self.law.mean_jack_force
            * (1.0 + self.law.jack_amplitude * (self.structure.blades * angle).cos())
    }

    /// Torque on bit (N m, `torque`) and weight on bit (N, `axial_force`) for the bit motion.
    pub fn bit_load(&self, bit_speed: f64, penetration_rate: f64) -> BitLoad {
        self.bit_rock
            .load(&motion(bit_speed, penetration_rate), 1.0)
    }

    fn bit_load_and_jacobian(&self, v: &[f64]) -> (BitLoad, BitLoadJacobian) {
        self.bit_rock.load_and_jacobian(&motion(v[0], v[1]), 1.0)
    }

    /// Initial velocities: the bit turning at Ω and the body penetrating at the steady rate for
    /// 𝒲ob = H̄0 − M g.
    pub fn initial_velocity(&self) -> [f64; 2] {
        let s = &self.structure;
        let wob = self.law.mean_jack_force - s.body_mass * s.gravity;
        [s.top_speed, self.law.rate_of_penetration(s.top_speed, wob)]
    }
}

fn motion(bit_speed: f64, penetration_rate: f64) -> BitMotion {
    BitMotion {
        axial_speed: penetration_rate,
        angular_speed: bit_speed,
        angle: 0.0,
    }
}

impl SecondOrderSystem for TwoDofRig {
    fn dofs(&self) -> usize {
        2
    }

    fn mass_mul_inplace(&self, x: &[f64], out: &mut [f64]) {
        out[0] = self.structure.inertia * x[0];
        out[1] = self.structure.body_mass * x[1];
    }

    fn mass_solve_inplace(&self, x: &mut [f64]) {
        x[0] /= self.structure.inertia;
        x[1] /= self.structure.body_mass;
    }

    fn force_inplace(&mut self, t: f64, q: &[f64], v: &[f64], out: &mut [f64]) {
        let s = &self.structure;
        let omega = s.top_speed;
        let load = self.bit_load(v[0], v[1]);
        out[0] = s.torsional_damping * (omega - v[0]) + s.torsional_stiffness * (omega * t - q[0])
            - load.torque;
        out[1] = self.jack_force(q[0]) - s.body_mass * s.gravity - load.axial_force;
    }

    fn factor_inplace(&mut self, _t: f64, q: &[f64], v: &[f64], c: f64) -> Result<(), Singular> {
        let s = self.structure;
        let (_, jac) = self.bit_load_and_jacobian(v);
        let dh = -self.law.mean_jack_force
            * self.law.jack_amplitude
            * s.blades
            * (s.blades * q[0]).sin();
        self.r_q = [-s.torsional_stiffness, 0.0, dh, 0.0];
        let r_v = [
            -s.torsional_damping - jac.torque_angular_speed,
            -jac.torque_axial_speed,
            -jac.force_angular_speed,
            -jac.force_axial_speed,
        ];
        let mass = [s.inertia, 0.0, 0.0, s.body_mass];
        let a = self.lu.entries_mut();
        for i in 0..4 {
            a[i] = mass[i] - c * r_v[i] - c * c * self.r_q[i];
        }
        self.lu.factor_inplace()
    }

    fn force_q_jacobian_mul_inplace(&self, x: &[f64], out: &mut [f64]) {
        out[0] = self.r_q[0] * x[0] + self.r_q[1] * x[1];
        out[1] = self.r_q[2] * x[0] + self.r_q[3] * x[1];
    }

    fn solve_inplace(&self, x: &mut [f64]) {
        self.lu.solve_inplace(x);
    }
}
