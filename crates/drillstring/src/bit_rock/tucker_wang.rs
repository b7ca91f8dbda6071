//! The Tucker & Wang bit–rock law with regularization, Eqs (3.30)–(3.34).

use super::{BitLoad, BitLoadJacobian, BitMotion, BitRockLaw, LaneLaw};
use crate::config::BitRockSettings;
use crate::lanes::{Lanes, Vector};

/// Tucker & Wang (1999), regularized as in the dissertation, Eqs (3.32)–(3.34):
///
/// ```text
/// Z(w)  = w / √(w² + ε²)                                   (3.32)
/// f_bit = u̇/(a2 Z²) − a3 w/(a2 Z) + a1/a2 − W̄ob            (3.33)
/// t_bit = a4 Z² u̇/w + a5 Z                                  (3.34)
/// ```
///
/// with w = θ̇_bit. Units: a1 m/s, a2 m/(N s), a3 m/rad, a4 N rad, a5 N m, ε rad/s.
/// Z²/w = w/(w² + ε²) and w/Z = √(w² + ε²) are evaluated in these finite forms. The axial term is a
/// damper of coefficient 1/(a2 Z²) = (w² + ε²)/(a2 w²), unbounded as w → 0: it is evaluated with
/// w² floored at [`TuckerWang::MIN_SPEED`]², which changes nothing physical (the damper is then
/// ~10¹⁹ N s/m) and keeps the law finite for a bit exactly at rest. The stochastic cutting
/// coefficient of Eq (4.2) multiplies a4.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TuckerWang {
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
    /// W̄ob, N.
    pub weight_on_bit: f64,
}

impl TuckerWang {
    /// Floor of |w| in the axial damper coefficient, rad/s.
    pub const MIN_SPEED: f64 = 1e-6;

    /// The law of `settings` at weight on bit `weight_on_bit` (N), if they are Tucker–Wang's.
    pub fn from_settings(settings: &BitRockSettings, weight_on_bit: f64) -> Option<TuckerWang> {
        match *settings {
            BitRockSettings::TuckerWang {
                a1,
                a2,
                a3,
                a4,
                a5,
                epsilon,
            } => Some(TuckerWang {
                a1,
                a2,
                a3,
                a4,
                a5,
                epsilon,
                weight_on_bit,
            }),
            _ => None,
        }
    }

    /// The dissertation's coefficients (Section 3.3) at weight on bit `weight_on_bit` (N).
    pub fn dissertation(weight_on_bit: f64) -> TuckerWang {
        TuckerWang {
            a1: 3.429e-3,
            a2: 5.672e-8,
            a3: 1.374e-4,
            a4: 9.537e6,
            a5: 1.475e3,
            epsilon: 2.0,
            weight_on_bit,
        }
    }

    /// The pieces of Eqs (3.33)–(3.34) shared by the load and its Jacobian, with two divisions
    /// per lane: 1/s for s = w² + ε² and 1/w² (floored at [`Self::MIN_SPEED`]²).
    #[inline(always)]
    fn terms<const W: usize, V: Vector<W>>(&self, w: V) -> Terms<V> {
        let e2 = self.epsilon * self.epsilon;
        let floor = Self::MIN_SPEED * Self::MIN_SPEED;
        let inv_a2 = 1.0 / self.a2;
        let w2 = w * w;
        let s = w2 + e2;
        let inv_s = V::splat(1.0) / s;
        let root = s.sqrt();
        let above = V::splat(floor).lt(w2);
        let inv_w2 = V::splat(1.0) / V::select(above, w2, V::splat(floor));
        // d/dw of (w² + ε²)/(a2 w²) is −2ε²/(a2 w³), with 1/w = w·(1/w²); below the floor the
        // denominator is constant and the derivative is 2w/(a2·floor).
        let slope = V::select(
            above,
            inv_w2 * (-2.0 * e2 * inv_a2) * (w * inv_w2),
            w * (2.0 * inv_a2 / floor),
        );
        Terms {
            w2,
            inv_s,
            root,
            inv_root: root * inv_s,
            damper: s * inv_w2 * inv_a2,
            damper_slope: slope,
        }
    }

    /// f_bit and t_bit of Eqs (3.33)–(3.34) on each lane, given the shared terms.
    #[inline(always)]
    fn load_from<const W: usize, V: Vector<W>>(
        &self,
        m: &BitMotion<V>,
        cutting: V,
        t: &Terms<V>,
    ) -> BitLoad<V> {
        let (w, v) = (m.angular_speed, m.axial_speed);
        BitLoad {
            axial_force: v * t.damper - t.root * (self.a3 / self.a2)
                + (self.a1 / self.a2 - self.weight_on_bit),
            torque: cutting * self.a4 * v * w * t.inv_s + w * self.a5 * t.inv_root,
        }
    }
}

/// Shared terms of the Tucker–Wang law at one bit speed w (per lane).
struct Terms<V> {
    /// w².
    w2: V,
    /// 1/(w² + ε²) = Z²/w².
    inv_s: V,
    /// √(w² + ε²) = w/Z.
    root: V,
    /// 1/√(w² + ε²) = Z/w.
    inv_root: V,
    /// The axial damper 1/(a2 Z²).
    damper: V,
    /// Its derivative with respect to w.
    damper_slope: V,
}

impl LaneLaw for TuckerWang {
    #[inline(always)]
    fn load_and_jacobian_lanes<const W: usize, V: Vector<W>>(
        &self,
        m: &BitMotion<V>,
        cutting: V,
    ) -> (BitLoad<V>, BitLoadJacobian<V>) {
        let (w, v) = (m.angular_speed, m.axial_speed);
        let e2 = self.epsilon * self.epsilon;
        let t = self.terms(w);
        let load = self.load_from(m, cutting, &t);
        let a4 = cutting * self.a4;
        let zero = V::splat(0.0);
        let jac = BitLoadJacobian {
            force_axial_speed: t.damper,
            force_angular_speed: v * t.damper_slope - w * (self.a3 / self.a2) * t.inv_root,
            force_angle: zero,
            torque_axial_speed: a4 * w * t.inv_s,
            torque_angular_speed: a4 * v * (V::splat(e2) - t.w2) * t.inv_s * t.inv_s
                + t.inv_s * t.inv_root * (self.a5 * e2),
            torque_angle: zero,
            force_axial_position: zero,
            torque_axial_position: zero,
        };
        (load, jac)
    }
}

impl BitRockLaw for TuckerWang {
    fn name(&self) -> &'static str {
        "tucker-wang"
    }

    #[inline]
    fn load(&self, m: &BitMotion, cutting_factor: f64) -> BitLoad {
        let motion = one_lane(m);
        let l = self.load_from(
            &motion,
            cutting_factor.into(),
            &self.terms::<1, Lanes<1>>(motion.angular_speed),
        );
        BitLoad {
            axial_force: l.axial_force.get(),
            torque: l.torque.get(),
        }
    }

    #[inline]
    fn load_and_jacobian(&self, m: &BitMotion, cutting_factor: f64) -> (BitLoad, BitLoadJacobian) {
        let (l, j) = self.load_and_jacobian_lanes(&one_lane(m), cutting_factor.into());
        (
            BitLoad {
                axial_force: l.axial_force.get(),
                torque: l.torque.get(),
            },
            BitLoadJacobian {
                force_axial_speed: j.force_axial_speed.get(),
                force_angular_speed: j.force_angular_speed.get(),
                force_angle: j.force_angle.get(),
                torque_axial_speed: j.torque_axial_speed.get(),
                torque_angular_speed: j.torque_angular_speed.get(),
                torque_angle: j.torque_angle.get(),
                ..BitLoadJacobian::default()
            },
        )
    }

    fn nominal_weight_on_bit(&self) -> f64 {
        self.weight_on_bit
    }

    /// Eqs (3.33)–(3.34) read the bit's speeds only.
    fn reads_angle(&self) -> bool {
        false
    }

    /// δ_c = u̇/θ̇ regularized like t_bit's a4 Z² u̇/w: u̇ w/(w² + ε²), with this law's ε.
    fn depth_of_cut(&self, motion: &BitMotion) -> f64 {
        let w = motion.angular_speed;
        motion.axial_speed * w / (w * w + self.epsilon * self.epsilon)
    }
}

fn one_lane(m: &BitMotion) -> BitMotion<Lanes<1>> {
    BitMotion {
        axial_speed: m.axial_speed.into(),
        angular_speed: m.angular_speed.into(),
        angle: m.angle.into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bit_rock::check_law;

    #[test]
    fn passes_the_shared_law_checks() {
        check_law(&TuckerWang::dissertation(100e3));
        check_law(&TuckerWang::dissertation(65e3));
    }

    #[test]
    fn fig_3_4_curve_at_100_kn() {
        let law = TuckerWang::dissertation(100e3);
        // With f_bit = 0, Eq (3.30) gives u̇ = Z²(a2 W̄ob − a1) + a3 w Z: check the curve against it.
        for &w in &[0.2, 1.0, 2.0, 5.0, 10.0, 20.0] {
            let z = w / (w * w + 4.0_f64).sqrt();
            let v = z * z * (law.a2 * 100e3 - law.a1) + law.a3 * w * z;
            let expected = law.a4 * z * z * v / w + law.a5 * z;
            let t = law.torque_at_nominal_weight(w);
            assert!(
                (t / expected - 1.0).abs() < 1e-9,
                "w = {w}: {t} vs {expected}"
            );
        }
        // Velocity weakening beyond the peak: the torque at Ω = 10 rad/s is below the peak, and
        // the peak sits at a few rad/s (not at zero, because of the regularization).
        let curve: Vec<(f64, f64)> = (1..=400)
            .map(|i| {
                let w = 0.05 * i as f64;
                (w, law.torque_at_nominal_weight(w))
            })
            .collect();
        let (w_peak, t_peak) = curve
            .iter()
            .copied()
            .fold((0.0, f64::MIN), |a, b| if b.1 > a.1 { b } else { a });
        assert!(w_peak > 0.5 && w_peak < 5.0, "peak at {w_peak} rad/s");
        let t10 = law.torque_at_nominal_weight(10.0);
        assert!(t10 < 0.9 * t_peak, "t(10) = {t10} N m, peak {t_peak} N m");
        assert!(t_peak > 4e3 && t_peak < 8e3, "peak torque {t_peak} N m");
    }

    #[test]
    fn steady_drilling_has_no_force_fluctuation() {
        let law = TuckerWang::dissertation(100e3);
        let w = 10.0;
        let z = w / (w * w + 4.0_f64).sqrt();
        let v = z * z * (law.a2 * 100e3 - law.a1) + law.a3 * w * z;
        let load = law.load(
            &BitMotion {
                axial_speed: v,
                angular_speed: w,
                angle: 0.0,
            },
            1.0,
        );
        assert!(load.axial_force.abs() < 1e-6);
        // Rate of penetration ≈ 12.6 m/h at 100 kN and 10 rad/s.
        assert!((v * 3600.0 - 12.6).abs() < 0.1, "{} m/h", v * 3600.0);
    }
}
