//! The Tucker & Wang bit–rock law with regularization, Eqs (3.30)–(3.34).

use super::{BitLoad, BitLoadJacobian, BitMotion, BitRockLaw};
use crate::config::BitRockSettings;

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

    /// Axial damper coefficient 1/(a2 Z²) and its derivative with respect to w.
    #[inline]
    fn damper(&self, w: f64) -> (f64, f64) {
        let e2 = self.epsilon * self.epsilon;
        let w2 = w * w;
        if w2 > Self::MIN_SPEED * Self::MIN_SPEED {
            ((w2 + e2) / (self.a2 * w2), -2.0 * e2 / (self.a2 * w2 * w))
        } else {
            let f2 = Self::MIN_SPEED * Self::MIN_SPEED;
            ((w2 + e2) / (self.a2 * f2), 2.0 * w / (self.a2 * f2))
        }
    }
}

impl BitRockLaw for TuckerWang {
    fn name(&self) -> &'static str {
        "tucker-wang"
    }

    #[inline]
    fn load(&self, m: &BitMotion, cutting_factor: f64) -> BitLoad {
        let (w, v) = (m.angular_speed, m.axial_speed);
        let s = w * w + self.epsilon * self.epsilon;
        let root = s.sqrt();
        let (c, _) = self.damper(w);
        BitLoad {
            axial_force: v * c - self.a3 * root / self.a2 + self.a1 / self.a2 - self.weight_on_bit,
            torque: cutting_factor * self.a4 * v * w / s + self.a5 * w / root,
        }
    }

    #[inline]
    fn load_and_jacobian(&self, m: &BitMotion, cutting_factor: f64) -> (BitLoad, BitLoadJacobian) {
        let (w, v) = (m.angular_speed, m.axial_speed);
        let e2 = self.epsilon * self.epsilon;
        let s = w * w + e2;
        let root = s.sqrt();
        let (c, dc) = self.damper(w);
        let a4 = cutting_factor * self.a4;
        let load = BitLoad {
            axial_force: v * c - self.a3 * root / self.a2 + self.a1 / self.a2 - self.weight_on_bit,
            torque: a4 * v * w / s + self.a5 * w / root,
        };
        let jac = BitLoadJacobian {
            force_axial_speed: c,
            force_angular_speed: v * dc - self.a3 * w / (self.a2 * root),
            force_angle: 0.0,
            torque_axial_speed: a4 * w / s,
            torque_angular_speed: a4 * v * (e2 - w * w) / (s * s) + self.a5 * e2 / (s * root),
            torque_angle: 0.0,
        };
        (load, jac)
    }

    fn nominal_weight_on_bit(&self) -> f64 {
        self.weight_on_bit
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
