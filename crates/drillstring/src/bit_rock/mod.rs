//! Bit–rock interaction laws behind one small trait (STYLE example 2).
//!
//! A law maps the bit's motion (axial speed u̇, angular speed w = θ̇, angle θ) to the axial force
//! fluctuation f_bit and the torque on bit t_bit, which enter the equations of motion as −f_bit on
//! the bit axial DOF and −t_bit on the bit rotation (Eq 3.26). The total weight on bit is
//! 𝒲ob = W̄ob + f_bit. A new law is one file in this folder plus one line in [`law_from_settings`].
//!
//! A law with memory (a delay law) declares the window of angle it reads back
//! ([`BitRockLaw::history_window`]); the system that integrates it then keeps a [`BitHistory`]
//! per trajectory, writes it on accepted steps and evaluates the law through
//! [`BitRockLaw::load_with_history`]. Nothing in a system or integrator names a particular law.

mod history;
mod model_2;
mod rgd;
mod rig_1dof;
mod tucker_wang;

pub use history::BitHistory;
pub use model_2::Model2;
pub use rgd::{Rgd, SteadyCut};
pub use rig_1dof::Rig1Dof;
pub use tucker_wang::TuckerWang;

use crate::config::BitRockSettings;
use crate::lanes::{Lanes, Vector};

/// The bit's motion, SI units; `T` is `f64`, or [`Lanes`] for samples advanced in lock-step.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct BitMotion<T = f64> {
    /// Axial speed u̇_bit, m/s (positive downward, i.e. drilling).
    pub axial_speed: T,
    /// Angular speed θ̇_bit, rad/s (positive in the drilling direction).
    pub angular_speed: T,
    /// Angle θ_bit, rad.
    pub angle: T,
}

/// What the rock does to the bit.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct BitLoad<T = f64> {
    /// Axial force fluctuation f_bit around W̄ob, N (applied as −f_bit, i.e. upward when positive).
    pub axial_force: T,
    /// Torque on bit t_bit, N m (applied as −t_bit, i.e. opposing positive rotation).
    pub torque: T,
}

/// Partial derivatives of a [`BitLoad`] with respect to the [`BitMotion`].
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct BitLoadJacobian<T = f64> {
    /// ∂f_bit/∂u̇, N s/m.
    pub force_axial_speed: T,
    /// ∂f_bit/∂θ̇, N s/rad.
    pub force_angular_speed: T,
    /// ∂f_bit/∂θ, N/rad.
    pub force_angle: T,
    /// ∂t_bit/∂u̇, N s.
    pub torque_axial_speed: T,
    /// ∂t_bit/∂θ̇, N m s/rad.
    pub torque_angular_speed: T,
    /// ∂t_bit/∂θ, N m/rad.
    pub torque_angle: T,
    /// ∂f_bit/∂u, N/m (a law with memory: the depth of cut depends on the bit's position).
    pub force_axial_position: T,
    /// ∂t_bit/∂u, N.
    pub torque_axial_position: T,
}

impl<const W: usize> BitMotion<Lanes<W>> {
    /// Lane `l`'s motion.
    #[inline(always)]
    pub fn lane(&self, l: usize) -> BitMotion {
        BitMotion {
            axial_speed: self.axial_speed.0[l],
            angular_speed: self.angular_speed.0[l],
            angle: self.angle.0[l],
        }
    }
}

/// A law evaluated on W samples at once (the lock-step Monte Carlo kernel).
///
/// Lane l of the result must be what the law gives for lane l alone, whatever W is, so that
/// grouping samples never changes their numbers. [`TuckerWang`] evaluates its formulas on the
/// lanes directly; any other law is evaluated lane by lane through its [`BitRockLaw`] methods.
pub trait LaneLaw {
    /// Load and Jacobian per lane, as [`BitRockLaw::load_and_jacobian`].
    fn load_and_jacobian_lanes<const W: usize, V: Vector<W>>(
        &self,
        motion: &BitMotion<V>,
        cutting_factor: V,
    ) -> (BitLoad<V>, BitLoadJacobian<V>);
}

impl LaneLaw for dyn BitRockLaw + '_ {
    #[inline(always)]
    fn load_and_jacobian_lanes<const W: usize, V: Vector<W>>(
        &self,
        motion: &BitMotion<V>,
        cutting_factor: V,
    ) -> (BitLoad<V>, BitLoadJacobian<V>) {
        let motion = BitMotion {
            axial_speed: motion.axial_speed.to_lanes(),
            angular_speed: motion.angular_speed.to_lanes(),
            angle: motion.angle.to_lanes(),
        };
        let cutting_factor = cutting_factor.to_lanes();
        let each: [(BitLoad, BitLoadJacobian); W] =
            std::array::from_fn(|l| self.load_and_jacobian(&motion.lane(l), cutting_factor.0[l]));
        let lanes = |f: fn(&(BitLoad, BitLoadJacobian)) -> f64| {
            V::from_lanes(Lanes(each.each_ref().map(f)))
        };
        (
            BitLoad {
                axial_force: lanes(|e| e.0.axial_force),
                torque: lanes(|e| e.0.torque),
            },
            BitLoadJacobian {
                force_axial_speed: lanes(|e| e.1.force_axial_speed),
                force_angular_speed: lanes(|e| e.1.force_angular_speed),
                force_angle: lanes(|e| e.1.force_angle),
                torque_axial_speed: lanes(|e| e.1.torque_axial_speed),
                torque_angular_speed: lanes(|e| e.1.torque_angular_speed),
                torque_angle: lanes(|e| e.1.torque_angle),
                force_axial_position: lanes(|e| e.1.force_axial_position),
                torque_axial_position: lanes(|e| e.1.torque_axial_position),
            },
        )
    }
}

/// A bit–rock interaction law at a fixed operating point (its W̄ob is part of the law).
pub trait BitRockLaw: Send + Sync + std::fmt::Debug {
    /// The law's name as used in case files.
    fn name(&self) -> &'static str;

    /// Force and torque for the bit motion. `cutting_factor` multiplies the law's rock-strength
    /// (cutting) coefficient — 1 for the deterministic law, (h + H(t))² for the stochastic
    /// cutting coefficient A4(t) = a4m (h + H)² of Eq (4.2).
    fn load(&self, motion: &BitMotion, cutting_factor: f64) -> BitLoad;

    /// Load and its Jacobian; the default uses central differences, laws override it with the
    /// analytic derivatives.
    fn load_and_jacobian(
        &self,
        motion: &BitMotion,
        cutting_factor: f64,
    ) -> (BitLoad, BitLoadJacobian) {
        let at = |du: f64, dw: f64, dth: f64| {
            self.load(
                &BitMotion {
                    axial_speed: motion.axial_speed + du,
                    angular_speed: motion.angular_speed + dw,
                    angle: motion.angle + dth,
                },
                cutting_factor,
            )
        };
        let step = |x: f64, scale: f64| 1e-6 * x.abs().max(scale);
        let (hu, hw, ht) = (
            step(motion.axial_speed, 1e-3),
            step(motion.angular_speed, 1.0),
            step(motion.angle, 1.0),
        );
        let d = |a: BitLoad, b: BitLoad, h: f64| {
            (
                (a.axial_force - b.axial_force) / (2.0 * h),
                (a.torque - b.torque) / (2.0 * h),
            )
        };
        let (fu, tu) = d(at(hu, 0.0, 0.0), at(-hu, 0.0, 0.0), hu);
        let (fw, tw) = d(at(0.0, hw, 0.0), at(0.0, -hw, 0.0), hw);
        let (ft, tt) = d(at(0.0, 0.0, ht), at(0.0, 0.0, -ht), ht);
        (
            self.load(motion, cutting_factor),
            BitLoadJacobian {
                force_axial_speed: fu,
                force_angular_speed: fw,
                force_angle: ft,
                torque_axial_speed: tu,
                torque_angular_speed: tw,
                torque_angle: tt,
                ..BitLoadJacobian::default()
            },
        )
    }

    /// Depth of cut per radian δ_c = u̇/θ̇, Eq (2.15), as the law sees it, m/rad. The default is
    /// Eq (2.15) as printed (zero when the bit has no axial motion); laws that regularize their
    /// torque at θ̇ = 0 regularize it the same way.
    fn depth_of_cut(&self, motion: &BitMotion) -> f64 {
        if motion.axial_speed == 0.0 {
            0.0
        } else {
            motion.axial_speed / motion.angular_speed
        }
    }

    /// Whether the law requires the bit to be axially locked (no axial bit dynamics).
    fn axially_locked(&self) -> bool {
        false
    }

    /// Whether the load may depend on the bit angle θ. A law whose ∂F/∂θ is identically zero
    /// says `false`, and the exponential Monte Carlo kernel then solves its Newton step for
    /// (u̇, w) alone ([`crate::stochastic::ExponentialLanes`]).
    fn reads_angle(&self) -> bool {
        true
    }

    /// Weight on bit W̄ob the law was built for, N.
    fn nominal_weight_on_bit(&self) -> f64;

    /// The classical TOB-versus-bit-speed curve (Fig 3.4): the torque at angular speed `w` when
    /// the total weight on bit equals W̄ob (f_bit = 0), solving f_bit(u̇, w) = 0 for u̇.
    fn torque_at_nominal_weight(&self, w: f64) -> f64 {
        let motion = self.nominal_weight_motion(w);
        self.load(&motion, 1.0).torque
    }

    /// The bit motion at angular speed `w` with the total weight on bit equal to W̄ob
    /// (f_bit(u̇, w) = 0 solved for u̇; u̇ = 0 if the force does not depend on u̇).
    fn nominal_weight_motion(&self, w: f64) -> BitMotion {
        self.axial_balance(w, 0.0)
    }

    /// The bit motion at angular speed `w` whose axial speed u̇ balances the axial force against
    /// a linear drag: f_bit(u̇, w) + `drag` u̇ = 0, by Newton's method from u̇ = 0 (u̇ stays 0 if
    /// the force does not depend on u̇).
    fn axial_balance(&self, w: f64, drag: f64) -> BitMotion {
        let mut motion = BitMotion {
            angular_speed: w,
            ..BitMotion::default()
        };
        for _ in 0..50 {
            let (load, jac) = self.load_and_jacobian(&motion, 1.0);
            let slope = jac.force_axial_speed + drag;
            if jac.force_axial_speed == 0.0 || slope == 0.0 || !slope.is_finite() {
                break;
            }
            let step = (load.axial_force + drag * motion.axial_speed) / slope;
            motion.axial_speed -= step;
            if step.abs() <= 1e-15 * motion.axial_speed.abs().max(1e-12) {
                break;
            }
        }
        motion
    }

    /// Steady drilling at top speed `speed` (SPEC §8): the bit turning at `speed` and advancing
    /// at the constant axial speed u̇ at which the rock's axial force balances the string's
    /// axial drag, f_bit(u̇, Ω) + `axial_drag` u̇ = 0 (`axial_drag` is the damping force of the
    /// whole string translating at 1 m/s; 0 gives SPEC §8's f_bit = 0), or why there is none. A
    /// law whose load depends on the bit angle (model 2's f(θ)) has a periodic steady motion,
    /// not an equilibrium of the rotating frame.
    fn steady_drilling(&self, speed: f64, axial_drag: f64) -> Result<BitMotion, NoSteadyState> {
        let motion = self.axial_balance(speed, axial_drag);
        let (load, jac) = self.load_and_jacobian(&motion, 1.0);
        let turned = |angle: f64| self.load(&BitMotion { angle, ..motion }, 1.0);
        let locked = self.axially_locked();
        if [1.0, 2.5]
            .into_iter()
            .map(turned)
            .any(|l| l.torque != load.torque || (!locked && l.axial_force != load.axial_force))
        {
            return Err(NoSteadyState::AngleDependent { law: self.name() });
        }
        if !locked {
            if jac.force_axial_speed == 0.0 {
                return Err(NoSteadyState::NoAxialBalance { law: self.name() });
            }
            let residual = load.axial_force + axial_drag * motion.axial_speed;
            let balanced = residual.abs() <= 1e-9 * self.nominal_weight_on_bit().max(1.0);
            if !balanced || motion.axial_speed <= 0.0 {
                return Err(NoSteadyState::NoPenetration {
                    axial_speed: motion.axial_speed,
                });
            }
        }
        Ok(motion)
    }

    /// The window of angle of past bit motion the law reads, rad, if it has memory (a delay
    /// law); `None` (the default) for a memoryless law.
    fn history_window(&self) -> Option<f64> {
        None
    }

    /// Load and Jacobian of a law with memory at the bit motion `motion`, the bit axial
    /// position `axial_position` (m) and the bit's past `history`; the Jacobian includes
    /// ∂/∂u. The default, for a memoryless law, is [`Self::load_and_jacobian`].
    fn load_with_history(
        &self,
        motion: &BitMotion,
        axial_position: f64,
        history: &BitHistory,
        cutting_factor: f64,
    ) -> (BitLoad, BitLoadJacobian) {
        let _ = (axial_position, history);
        self.load_and_jacobian(motion, cutting_factor)
    }

    /// Depth of cut per radian as a law with memory sees it, m/rad; the default, for a
    /// memoryless law, is [`Self::depth_of_cut`].
    fn history_depth_of_cut(
        &self,
        motion: &BitMotion,
        axial_position: f64,
        history: &BitHistory,
    ) -> f64 {
        let _ = (axial_position, history);
        self.depth_of_cut(motion)
    }

    /// The law linearized about a steady motion: its Jacobian there, and for a law with memory
    /// the Jacobians with respect to delayed states ([`LawLinearization`]). The default is the
    /// memoryless law's Jacobian.
    fn linearization(&self, steady: &BitMotion, cutting_factor: f64) -> LawLinearization {
        LawLinearization {
            current: self.load_and_jacobian(steady, cutting_factor).1,
            delayed: Vec::new(),
        }
    }
}

/// A bit–rock law linearized about steady drilling: δF(t) = J₀ δs(t) + Σ_k J_k δs(t − τ_k).
#[derive(Debug, Clone, PartialEq)]
pub struct LawLinearization {
    /// Jacobian with respect to the current bit motion.
    pub current: BitLoadJacobian,
    /// (τ_k, J_k): Jacobians with respect to the bit motion τ_k seconds ago.
    pub delayed: Vec<(f64, BitLoadJacobian)>,
}

/// Why there is no steady drilling state at an operating point.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum NoSteadyState {
    /// The load depends on the bit angle.
    #[error(
        "the {law} law depends on the bit angle: its steady motion is periodic, not an \
         equilibrium, so it has no linear stability in this sense"
    )]
    AngleDependent {
        /// The law.
        law: &'static str,
    },
    /// The axial force does not depend on the axial speed.
    #[error("the {law} law has no axial force balance that fixes a rate of penetration")]
    NoAxialBalance {
        /// The law.
        law: &'static str,
    },
    /// f_bit = 0 needs a non-positive axial speed: the bit does not drill at this W̄ob.
    #[error(
        "the bit does not drill at this weight on bit and speed: f_bit = 0 needs an axial speed \
         of {axial_speed:.3e} m/s (W̄ob below the law's threshold)"
    )]
    NoPenetration {
        /// The axial speed that balances the force, m/s.
        axial_speed: f64,
    },
    /// The top drive's motor cannot supply the torque steady drilling needs.
    #[error(
        "steady drilling needs {steady:.1} N m at the top, above the motor's torque limit of \
         {limit:.1} N m"
    )]
    MotorTorqueLimit {
        /// The steady torque at the top, N m.
        steady: f64,
        /// T_max, N m.
        limit: f64,
    },
}

/// Builds the configured law for the weight on bit `weight_on_bit` (N).
pub fn law_from_settings(settings: &BitRockSettings, weight_on_bit: f64) -> Box<dyn BitRockLaw> {
    match *settings {
        BitRockSettings::TuckerWang { .. } => {
            match TuckerWang::from_settings(settings, weight_on_bit) {
                Some(law) => Box::new(law),
                None => unreachable!("Tucker–Wang settings build a Tucker–Wang law"),
            }
        }
        BitRockSettings::Model2 { mu, alpha1, alpha2 } => Box::new(Model2 {
            mu,
            alpha1,
            alpha2,
            weight_on_bit,
        }),
        BitRockSettings::Rgd(settings) => Box::new(Rgd::from_settings(&settings, weight_on_bit)),
        BitRockSettings::Rig1Dof { b0, b1, b2, b3 } => Box::new(Rig1Dof {
            b0,
            b1,
            b2,
            b3,
            weight_on_bit,
        }),
    }
}

/// The checks every law must pass (STYLE example 11).
#[cfg(test)]
pub(crate) fn check_law(law: &dyn BitRockLaw) {
    let name = law.name();
    // Finite everywhere, including a bit at rest.
    for &w in &[0.0, 1e-9, -1e-9, 0.5, -0.5, 10.0, -3.0, 40.0] {
        for &v in &[0.0, 1e-3, -1e-3, 5e-3] {
            let m = BitMotion {
                axial_speed: v,
                angular_speed: w,
                angle: 0.3,
            };
            let (load, jac) = law.load_and_jacobian(&m, 1.0);
            assert!(
                load.axial_force.is_finite() && load.torque.is_finite(),
                "{name}: load at w={w}, v={v}"
            );
            for d in [
                jac.force_axial_speed,
                jac.force_angular_speed,
                jac.force_angle,
                jac.torque_axial_speed,
                jac.torque_angular_speed,
                jac.torque_angle,
                jac.force_axial_position,
                jac.torque_axial_position,
            ] {
                assert!(d.is_finite(), "{name}: Jacobian at w={w}, v={v}");
            }
        }
    }
    // Torque opposes rotation at the nominal weight on bit.
    for &w in &[0.05, 0.5, 2.0, 10.0, 30.0] {
        let t = law.torque_at_nominal_weight(w);
        assert!(
            t > 0.0,
            "{name}: torque {t} at w = {w} does not oppose rotation"
        );
        let t = law.torque_at_nominal_weight(-w);
        assert!(
            t < 0.0,
            "{name}: torque {t} at w = {} does not oppose rotation",
            -w
        );
    }
    // Continuity: the largest jump between neighbouring speeds halves with the spacing (a
    // discontinuity would not shrink). The axial speed vanishes like w² at rest, as it does on
    // the drilling curve, since an axial damper that stiffens without bound as w → 0 is part of
    // Tucker–Wang. The grid is offset from w = 0 itself, where Tucker–Wang's damper is floored
    // (see [`TuckerWang::MIN_SPEED`]).
    let max_jump = |steps: usize| {
        let at = |i: usize| {
            let w = -5.0 + 1.234e-4 + 10.0 * i as f64 / steps as f64;
            law.load(
                &BitMotion {
                    axial_speed: 1e-3 * w * w / (1.0 + w * w),
                    angular_speed: w,
                    angle: 0.0,
                },
                1.0,
            )
        };
        (1..=steps).fold(0.0_f64, |m, i| {
            let (a, b) = (at(i - 1), at(i));
            m.max((a.torque - b.torque).abs())
                .max((a.axial_force - b.axial_force).abs() * 1e-3)
        })
    };
    let (coarse, fine) = (max_jump(10_000), max_jump(20_000));
    assert!(
        fine < 0.6 * coarse,
        "{name}: jumps {coarse} → {fine} do not shrink with the spacing"
    );
    // The analytic Jacobian, where given, agrees with central differences.
    let m = BitMotion {
        axial_speed: 2e-3,
        angular_speed: 3.0,
        angle: 0.7,
    };
    let (_, jac) = law.load_and_jacobian(&m, 1.0);
    let h = 1e-6;
    let at = |du: f64, dw: f64, dth: f64| {
        law.load(
            &BitMotion {
                axial_speed: m.axial_speed + du,
                angular_speed: m.angular_speed + dw,
                angle: m.angle + dth,
            },
            1.0,
        )
    };
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-5 * (a.abs() + b.abs()) + 1e-6;
    let (p, q) = (at(h * 1e-3, 0.0, 0.0), at(-h * 1e-3, 0.0, 0.0));
    assert!(
        close(
            jac.force_axial_speed,
            (p.axial_force - q.axial_force) / (2e-3 * h)
        ),
        "{name}: ∂f/∂u̇"
    );
    assert!(
        close(jac.torque_axial_speed, (p.torque - q.torque) / (2e-3 * h)),
        "{name}: ∂t/∂u̇"
    );
    let (p, q) = (at(0.0, h, 0.0), at(0.0, -h, 0.0));
    assert!(
        close(
            jac.force_angular_speed,
            (p.axial_force - q.axial_force) / (2.0 * h)
        ),
        "{name}: ∂f/∂w"
    );
    assert!(
        close(jac.torque_angular_speed, (p.torque - q.torque) / (2.0 * h)),
        "{name}: ∂t/∂w"
    );
    let (p, q) = (at(0.0, 0.0, h), at(0.0, 0.0, -h));
    assert!(
        close(jac.torque_angle, (p.torque - q.torque) / (2.0 * h)),
        "{name}: ∂t/∂θ"
    );
}
