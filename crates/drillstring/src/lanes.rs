//! Fixed-width lanes of `f64`: the arithmetic of L independent Monte Carlo samples advanced in
//! lock-step, written so the compiler turns it into SIMD instructions.
//!
//! Every operation acts on each lane separately, and only with IEEE-754 operations that are
//! correctly rounded (+, −, ×, ÷, √, comparisons, selections, exact bit manipulation). Rust never
//! fuses a multiply and an add on its own, so lane l of an L-wide computation is bit for bit the
//! scalar computation on lane l's inputs, whatever L is and whichever instruction set runs it.
//! That is what lets the ensemble group samples into batches of any width without changing a
//! single number (STYLE example 4).
//!
//! The elementary functions here ([`Lanes::ln`], [`Lanes::exp`], [`Lanes::sin_cos_turns`],
//! [`Lanes::one_minus_exp_neg_over`]) are evaluated with polynomials and exact range
//! reductions instead of the platform's math library, for the same reason: their results do not
//! depend on the machine. They are accurate to a few units in the last place on the domains they
//! document. This module must not know about drill-strings; it is arithmetic only.

use std::ops::{Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Sub, SubAssign};

/// L values of `f64`, one per sample.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(transparent)]
pub struct Lanes<const L: usize>(pub [f64; L]);

/// One boolean per lane.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(transparent)]
pub struct Mask<const L: usize>(pub [bool; L]);

impl<const L: usize> Mask<L> {
    /// The same value in every lane.
    #[inline(always)]
    pub fn splat(value: bool) -> Mask<L> {
        Mask([value; L])
    }

    /// Whether every lane is set.
    #[inline(always)]
    pub fn all(self) -> bool {
        self.0.iter().all(|&b| b)
    }

    /// Whether any lane is set.
    #[inline(always)]
    pub fn any(self) -> bool {
        self.0.iter().any(|&b| b)
    }

    /// Lane-wise `self && other`.
    #[inline(always)]
    pub fn and(self, other: Mask<L>) -> Mask<L> {
        let mut out = self.0;
        for l in 0..L {
            out[l] &= other.0[l];
        }
        Mask(out)
    }

    /// Lane-wise `self && !other`.
    #[inline(always)]
    pub fn and_not(self, other: Mask<L>) -> Mask<L> {
        let mut out = self.0;
        for l in 0..L {
            out[l] &= !other.0[l];
        }
        Mask(out)
    }
}

/// The operations the lock-step kernel needs from a lane mask.
pub trait LaneMask: Copy + std::fmt::Debug {
    /// The same value in every lane.
    fn splat(value: bool) -> Self;
    /// Lane-wise `self && other`.
    fn and(self, other: Self) -> Self;
    /// Lane-wise `self && !other`.
    fn and_not(self, other: Self) -> Self;
    /// Whether any lane is set.
    fn any(self) -> bool;
    /// Whether every lane is set.
    fn all(self) -> bool;
    /// Whether lane `lane` is set.
    fn test(self, lane: usize) -> bool;
    /// Unsets lane `lane`.
    fn clear(&mut self, lane: usize);
}

impl<const L: usize> LaneMask for Mask<L> {
    #[inline(always)]
    fn splat(value: bool) -> Self {
        Mask::splat(value)
    }
    #[inline(always)]
    fn and(self, other: Self) -> Self {
        Mask::and(self, other)
    }
    #[inline(always)]
    fn and_not(self, other: Self) -> Self {
        Mask::and_not(self, other)
    }
    #[inline(always)]
    fn any(self) -> bool {
        Mask::any(self)
    }
    #[inline(always)]
    fn all(self) -> bool {
        Mask::all(self)
    }
    #[inline(always)]
    fn test(self, lane: usize) -> bool {
        self.0[lane]
    }
    #[inline(always)]
    fn clear(&mut self, lane: usize) {
        self.0[lane] = false;
    }
}

/// W lanes of `f64` as the lock-step kernel uses them: [`Lanes`] on any machine, or a type
/// built on one instruction set's vector registers. Every implementation must compute lane l
/// exactly as [`Lanes`] does (the same IEEE-754 operation per lane), so that the choice never
/// changes a number; the ensemble's tests compare them.
pub trait Vector<const W: usize>:
    Copy
    + std::fmt::Debug
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + Add<f64, Output = Self>
    + Sub<f64, Output = Self>
    + Mul<f64, Output = Self>
    + Div<f64, Output = Self>
    + AddAssign
    + SubAssign
{
    /// The lane mask type.
    type Mask: LaneMask;
    /// The same value in every lane.
    fn splat(value: f64) -> Self;
    /// From portable lanes.
    fn from_lanes(lanes: Lanes<W>) -> Self;
    /// To portable lanes.
    fn to_lanes(self) -> Lanes<W>;
    /// Lane-wise √.
    fn sqrt(self) -> Self;
    /// Lane-wise |x|.
    fn abs(self) -> Self;
    /// Lane-wise `self < other`.
    fn lt(self, other: Self) -> Self::Mask;
    /// Lane-wise `self <= other`.
    fn le(self, other: Self) -> Self::Mask;
    /// Lane-wise `self == other`.
    fn equals(self, other: Self) -> Self::Mask;
    /// Lanes whose value is finite.
    fn is_finite(self) -> Self::Mask;
    /// Lane-wise `if mask { yes } else { no }`.
    fn select(mask: Self::Mask, yes: Self, no: Self) -> Self;
    /// 2ᵏ for lanes holding an integer k ∈ [−1022, 1023], built from its exponent bits.
    fn power_of_two(k: Self) -> Self;

    /// Lane-wise eˣ, as [`Lanes::exp`].
    #[inline(always)]
    fn exp(self) -> Self {
        exp(self)
    }

    /// Lane-wise (1 − e⁻ˣ)/x, as [`Lanes::one_minus_exp_neg_over`].
    #[inline(always)]
    fn one_minus_exp_neg_over(self) -> Self {
        one_minus_exp_neg_over(self)
    }
}

/// eˣ for −708 ≤ x ≤ 709 (0 below −708, +∞ above 709, NaN for NaN).
///
/// x = k ln 2 + r with k = round(x / ln 2) and |r| ≤ ½ ln 2 (Cody–Waite), eʳ by its Taylor
/// series to r¹³ (truncation < 10⁻¹⁷), then scaled by 2ᵏ exactly. Written with whole-vector
/// operations only, so every instruction set keeps it in its vector registers.
#[inline(always)]
fn exp<const W: usize, V: Vector<W>>(x: V) -> V {
    let (lowest, highest) = (V::splat(-708.0), V::splat(709.0));
    // f64::clamp's order: NaN stays NaN.
    let below = x.lt(lowest);
    let above = highest.lt(x);
    let clamped = V::select(below, lowest, V::select(above, highest, x));
    let k = (clamped * std::f64::consts::LOG2_E + ROUNDING_SHIFT) - ROUNDING_SHIFT;
    let r = (clamped - k * LN2_HI) - k * LN2_LO;
    // k ∈ [−1021, 1023]: 2ᵏ is a normal number; for k = 1023 the product may overflow to +∞,
    // as eˣ does.
    let value = horner(r, &EXP_SERIES) * V::power_of_two(k);
    V::select(
        below,
        V::splat(0.0),
        V::select(above, V::splat(f64::INFINITY), value),
    )
}

/// (1 − e⁻ˣ)/x, continuous at x = 0 where it is 1: the variance factor of an exact
/// Ornstein–Uhlenbeck transition. Taylor series to x¹⁶ for |x| < ½ (where the direct form
/// cancels), the direct form through [`exp`] elsewhere.
#[inline(always)]
fn one_minus_exp_neg_over<const W: usize, V: Vector<W>>(x: V) -> V {
    let series = horner(-x, &ONE_MINUS_EXP_SERIES);
    let small = x.abs().lt(V::splat(0.5));
    if small.all() {
        // The common case of short steps, and the same per-lane result as the select below.
        return series;
    }
    let direct = (V::splat(1.0) - exp(-x)) / x;
    V::select(small, series, direct)
}

impl<const L: usize> Vector<L> for Lanes<L> {
    type Mask = Mask<L>;
    #[inline(always)]
    fn splat(value: f64) -> Self {
        Lanes::splat(value)
    }
    #[inline(always)]
    fn from_lanes(lanes: Lanes<L>) -> Self {
        lanes
    }
    #[inline(always)]
    fn to_lanes(self) -> Lanes<L> {
        self
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        Lanes::sqrt(self)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        Lanes::abs(self)
    }
    #[inline(always)]
    fn lt(self, other: Self) -> Mask<L> {
        Lanes::lt(self, other)
    }
    #[inline(always)]
    fn le(self, other: Self) -> Mask<L> {
        Lanes::le(self, other)
    }
    #[inline(always)]
    fn equals(self, other: Self) -> Mask<L> {
        self.compare(other, |a, b| a == b)
    }
    #[inline(always)]
    fn is_finite(self) -> Mask<L> {
        Lanes::is_finite(self)
    }
    #[inline(always)]
    fn select(mask: Mask<L>, yes: Self, no: Self) -> Self {
        Lanes::select(mask, yes, no)
    }
    #[inline(always)]
    fn power_of_two(k: Self) -> Self {
        // k + 2⁵² + 1023 holds k + 1023 in its low mantissa bits; shifted into the exponent
        // field they make 2ᵏ (no float-to-integer conversion, which SSE2 lacks for vectors).
        k.map(|k| f64::from_bits((k + POWER_OF_TWO_SHIFT).to_bits() << 52))
    }
}

/// 2⁵² + 1023: see [`Vector::power_of_two`].
const POWER_OF_TWO_SHIFT: f64 = 4_503_599_627_371_519.0;

impl<const L: usize> Default for Lanes<L> {
    fn default() -> Lanes<L> {
        Lanes([0.0; L])
    }
}

impl<const L: usize> Lanes<L> {
    /// The same value in every lane.
    #[inline(always)]
    pub fn splat(value: f64) -> Lanes<L> {
        Lanes([value; L])
    }

    /// Applies `f` to each lane.
    #[inline(always)]
    pub fn map(self, f: impl Fn(f64) -> f64) -> Lanes<L> {
        let mut out = self.0;
        for x in out.iter_mut() {
            *x = f(*x);
        }
        Lanes(out)
    }

    /// Combines two lane sets lane by lane.
    #[inline(always)]
    pub fn zip(self, other: Lanes<L>, f: impl Fn(f64, f64) -> f64) -> Lanes<L> {
        let mut out = self.0;
        for (x, &y) in out.iter_mut().zip(&other.0) {
            *x = f(*x, y);
        }
        Lanes(out)
    }

    /// Lane-wise `if mask { self } else { other }`.
    #[inline(always)]
    pub fn select(mask: Mask<L>, yes: Lanes<L>, no: Lanes<L>) -> Lanes<L> {
        let mut out = no.0;
        for l in 0..L {
            if mask.0[l] {
                out[l] = yes.0[l];
            }
        }
        Lanes(out)
    }

    /// Lane-wise comparison `self < other`.
    #[inline(always)]
    pub fn lt(self, other: Lanes<L>) -> Mask<L> {
        self.compare(other, |a, b| a < b)
    }

    /// Lane-wise comparison `self <= other`.
    #[inline(always)]
    pub fn le(self, other: Lanes<L>) -> Mask<L> {
        self.compare(other, |a, b| a <= b)
    }

    /// Lanes whose value is finite.
    #[inline(always)]
    pub fn is_finite(self) -> Mask<L> {
        self.compare(self, |a, _| a.is_finite())
    }

    #[inline(always)]
    fn compare(self, other: Lanes<L>, f: impl Fn(f64, f64) -> bool) -> Mask<L> {
        let mut out = [false; L];
        for l in 0..L {
            out[l] = f(self.0[l], other.0[l]);
        }
        Mask(out)
    }

    /// Lane-wise √ (correctly rounded).
    #[inline(always)]
    pub fn sqrt(self) -> Lanes<L> {
        self.map(f64::sqrt)
    }

    /// Lane-wise |x|.
    #[inline(always)]
    pub fn abs(self) -> Lanes<L> {
        self.map(f64::abs)
    }

    /// Lane-wise minimum (the non-NaN operand if one is NaN).
    #[inline(always)]
    pub fn min(self, other: Lanes<L>) -> Lanes<L> {
        self.zip(other, f64::min)
    }

    /// Lane-wise maximum (the non-NaN operand if one is NaN).
    #[inline(always)]
    pub fn max(self, other: Lanes<L>) -> Lanes<L> {
        self.zip(other, f64::max)
    }

    /// Natural logarithm of positive normal numbers (all uniforms of [`crate::rng`] are).
    ///
    /// x = 2ᵉ m with m ∈ [√½, √2), ln m = 2 artanh s with s = (m − 1)/(m + 1), |s| < 0.172,
    /// summed to s²¹ (truncation < 10⁻¹⁷), and e ln 2 added in two parts (Cody–Waite). The
    /// exponent becomes a double by the same bit trick as [`Vector::power_of_two`], so the loop
    /// has no scalar conversion and stays vectorized.
    #[inline(always)]
    pub fn ln(self) -> Lanes<L> {
        self.map(|x| {
            let bits = x.to_bits();
            let biased =
                f64::from_bits(((bits >> 52) & 0x7ff) | EXPONENT_SHIFT.to_bits()) - EXPONENT_SHIFT;
            let mantissa = f64::from_bits((bits & 0x000f_ffff_ffff_ffff) | 0x3ff0_0000_0000_0000);
            let high = mantissa > std::f64::consts::SQRT_2;
            let m = if high { mantissa * 0.5 } else { mantissa };
            let e = (biased - 1023.0) + if high { 1.0 } else { 0.0 };
            let s = (m - 1.0) / (m + 1.0);
            let s2 = s * s;
            let series = horner_scalar(s2, &ATANH_SERIES);
            let ln_m = 2.0 * s + 2.0 * s * s2 * series;
            e * LN2_HI + (ln_m + e * LN2_LO)
        })
    }

    /// eˣ for −708 ≤ x ≤ 709 (0 below −708, +∞ above 709).
    ///
    /// x = k ln 2 + r with k = round(x / ln 2) and |r| ≤ ½ ln 2 (Cody–Waite), eʳ by its Taylor
    /// series to r¹³ (truncation < 10⁻¹⁷), then scaled by 2ᵏ exactly.
    #[inline(always)]
    pub fn exp(self) -> Lanes<L> {
        exp(self)
    }

    /// (1 − e⁻ˣ)/x, continuous at x = 0 where it is 1: the variance factor of an exact
    /// Ornstein–Uhlenbeck transition. Taylor series to x¹⁶ for |x| < ½ (where the direct form
    /// cancels), the direct form through [`Self::exp`] elsewhere.
    #[inline(always)]
    pub fn one_minus_exp_neg_over(self) -> Lanes<L> {
        one_minus_exp_neg_over(self)
    }

    /// (sin 2πu, cos 2πu) for u ∈ [0, 1], u a multiple of 2⁻⁵⁵ (the uniforms of
    /// [`crate::rng`]).
    ///
    /// The reduction is exact: k = round(4u) and r = u − k/4 ∈ [−⅛, ⅛] need no rounding for such
    /// u, then x = 2πr ∈ [−π/4, π/4] gets sin and cos by their Taylor series (to x¹⁷ and x¹⁶,
    /// truncation < 10⁻¹⁶), rotated by the quadrant k. The quadrant is chosen by comparing k
    /// with 1, 2 and 3 (not by converting it to an integer), so the loop stays vectorized.
    #[inline(always)]
    pub fn sin_cos_turns(self) -> (Lanes<L>, Lanes<L>) {
        let mut sin = [0.0; L];
        let mut cos = [0.0; L];
        for l in 0..L {
            let u = self.0[l];
            let k = round_half_even(4.0 * u);
            let x = std::f64::consts::TAU * (u - 0.25 * k);
            let x2 = x * x;
            let s = x + x * x2 * horner_scalar(x2, &SIN_SERIES);
            let c = 1.0 + x2 * horner_scalar(x2, &COS_SERIES);
            // Quadrants 0..3 give (s, c), (c, −s), (−s, −c), (−c, s); k = 4 is quadrant 0.
            let (q1, q2, q3) = (k == 1.0, k == 2.0, k == 3.0);
            let (a, b) = if q1 || q3 { (c, s) } else { (s, c) };
            sin[l] = if q2 || q3 { -a } else { a };
            cos[l] = if q1 || q2 { -b } else { b };
        }
        (Lanes(sin), Lanes(cos))
    }
}

/// 2⁵²: a double in [2⁵², 2⁵³) holds an integer below 2⁵² in its mantissa bits.
const EXPONENT_SHIFT: f64 = 4_503_599_627_370_496.0;

/// ln 2 split for Cody–Waite reduction (fdlibm's constants): `LN2_HI` has 32 significant bits,
/// so k·`LN2_HI` is exact for |k| < 2²⁰, and `LN2_HI + LN2_LO` is ln 2 to 2⁻⁸⁵.
const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);

/// 2⁵² + 2⁵¹: adding and subtracting it rounds a double of magnitude < 2⁵¹ to an integer,
/// ties to even, with plain additions.
const ROUNDING_SHIFT: f64 = 6_755_399_441_055_744.0;

#[inline(always)]
fn round_half_even(x: f64) -> f64 {
    (x + ROUNDING_SHIFT) - ROUNDING_SHIFT
}

/// Σ cₖ xᵏ by Horner's rule, c₀ first.
#[inline(always)]
fn horner_scalar<const N: usize>(x: f64, coefficients: &[f64; N]) -> f64 {
    coefficients.iter().rev().fold(0.0, |acc, &c| acc * x + c)
}

/// [`horner_scalar`] on every lane.
#[inline(always)]
pub(crate) fn horner<const W: usize, V: Vector<W>, const N: usize>(
    x: V,
    coefficients: &[f64; N],
) -> V {
    // An index loop, not an iterator fold: it must inline into the instruction-set kernels,
    // whose size defeats the inliner's heuristics for anything not `inline(always)`.
    let mut acc = V::splat(0.0);
    let mut k = N;
    while k > 0 {
        k -= 1;
        acc = acc * x + coefficients[k];
    }
    acc
}

/// artanh(s) = s + s³ Σₖ s²ᵏ/(2k + 3): the coefficients 1/(2k + 3), k = 0..9.
const ATANH_SERIES: [f64; 10] = [
    1.0 / 3.0,
    1.0 / 5.0,
    1.0 / 7.0,
    1.0 / 9.0,
    1.0 / 11.0,
    1.0 / 13.0,
    1.0 / 15.0,
    1.0 / 17.0,
    1.0 / 19.0,
    1.0 / 21.0,
];

/// eʳ = Σ rᵏ/k!, k = 0..13.
pub(crate) const EXP_SERIES: [f64; 14] = [
    1.0,
    1.0,
    1.0 / 2.0,
    1.0 / 6.0,
    1.0 / 24.0,
    1.0 / 120.0,
    1.0 / 720.0,
    1.0 / 5040.0,
    1.0 / 40320.0,
    1.0 / 362_880.0,
    1.0 / 3_628_800.0,
    1.0 / 39_916_800.0,
    1.0 / 479_001_600.0,
    1.0 / 6_227_020_800.0,
];

/// (1 − e⁻ˣ)/x = Σ (−x)ᵏ/(k + 1)!, k = 0..16.
const ONE_MINUS_EXP_SERIES: [f64; 17] = [
    1.0,
    1.0 / 2.0,
    1.0 / 6.0,
    1.0 / 24.0,
    1.0 / 120.0,
    1.0 / 720.0,
    1.0 / 5040.0,
    1.0 / 40320.0,
    1.0 / 362_880.0,
    1.0 / 3_628_800.0,
    1.0 / 39_916_800.0,
    1.0 / 479_001_600.0,
    1.0 / 6_227_020_800.0,
    1.0 / 87_178_291_200.0,
    1.0 / 1_307_674_368_000.0,
    1.0 / 20_922_789_888_000.0,
    1.0 / 355_687_428_096_000.0,
];

/// sin x = x + x³ Σₖ (−1)ᵏ⁺¹ x²ᵏ/(2k + 3)!, k = 0..7.
const SIN_SERIES: [f64; 8] = [
    -1.0 / 6.0,
    1.0 / 120.0,
    -1.0 / 5040.0,
    1.0 / 362_880.0,
    -1.0 / 39_916_800.0,
    1.0 / 6_227_020_800.0,
    -1.0 / 1_307_674_368_000.0,
    1.0 / 355_687_428_096_000.0,
];

/// cos x = 1 + x² Σₖ (−1)ᵏ⁺¹ x²ᵏ/(2k + 2)!, k = 0..7.
const COS_SERIES: [f64; 8] = [
    -1.0 / 2.0,
    1.0 / 24.0,
    -1.0 / 720.0,
    1.0 / 40320.0,
    -1.0 / 3_628_800.0,
    1.0 / 479_001_600.0,
    -1.0 / 87_178_291_200.0,
    1.0 / 20_922_789_888_000.0,
];

macro_rules! lane_operator {
    ($trait:ident, $method:ident, $assign_trait:ident, $assign:ident, $op:tt) => {
        impl<const L: usize> $trait for Lanes<L> {
            type Output = Lanes<L>;
            #[inline(always)]
            fn $method(self, rhs: Lanes<L>) -> Lanes<L> {
                self.zip(rhs, |a, b| a $op b)
            }
        }
        impl<const L: usize> $trait<f64> for Lanes<L> {
            type Output = Lanes<L>;
            #[inline(always)]
            fn $method(self, rhs: f64) -> Lanes<L> {
                self.map(|x| x $op rhs)
            }
        }
        impl<const L: usize> $trait<Lanes<L>> for f64 {
            type Output = Lanes<L>;
            #[inline(always)]
            fn $method(self, rhs: Lanes<L>) -> Lanes<L> {
                rhs.map(|x| self $op x)
            }
        }
        impl<const L: usize> $assign_trait for Lanes<L> {
            #[inline(always)]
            fn $assign(&mut self, rhs: Lanes<L>) {
                *self = *self $op rhs;
            }
        }
    };
}

lane_operator!(Add, add, AddAssign, add_assign, +);
lane_operator!(Sub, sub, SubAssign, sub_assign, -);
lane_operator!(Mul, mul, MulAssign, mul_assign, *);
lane_operator!(Div, div, DivAssign, div_assign, /);

impl<const L: usize> Neg for Lanes<L> {
    type Output = Lanes<L>;
    #[inline(always)]
    fn neg(self) -> Lanes<L> {
        self.map(|x| -x)
    }
}

/// Scalar access to one-lane values, for the scalar paths that share these formulas.
impl From<f64> for Lanes<1> {
    #[inline(always)]
    fn from(value: f64) -> Lanes<1> {
        Lanes([value])
    }
}

impl Lanes<1> {
    /// The single lane's value.
    #[inline(always)]
    pub fn get(self) -> f64 {
        self.0[0]
    }
}

/// 16 lanes in two AVX-512 registers, for the lock-step kernel on CPUs that have AVX-512.
///
/// Every operation is the AVX-512 instruction for the same IEEE-754 operation [`Lanes`] does per
/// lane (negation flips the sign bit, |x| clears it, comparisons are ordered and quiet), so
/// results are identical to the portable path.
///
/// Soundness: values of [`F64x16`] execute AVX-512 F/DQ instructions when created and used. The
/// type is crate-private and only used by code the ensemble runs after checking at run time that
/// the CPU has AVX-512 F, DQ, VL and BW (its `InstructionSet::Avx512`); that check is what makes
/// the `unsafe` intrinsic calls here sound.
#[cfg(target_arch = "x86_64")]
pub(crate) mod avx512 {
    use super::{LaneMask, Lanes, Vector};
    use std::arch::x86_64::*;
    use std::ops::{Add, AddAssign, Div, Mul, Neg, Sub, SubAssign};

    /// 16 `f64` lanes: lanes 0–7 in the first register, 8–15 in the second.
    #[derive(Debug, Clone, Copy)]
    pub(crate) struct F64x16(__m512d, __m512d);

    /// One bit per lane.
    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    pub(crate) struct Mask16(u16);

    impl LaneMask for Mask16 {
        #[inline(always)]
        fn splat(value: bool) -> Self {
            Mask16(if value { u16::MAX } else { 0 })
        }
        #[inline(always)]
        fn and(self, other: Self) -> Self {
            Mask16(self.0 & other.0)
        }
        #[inline(always)]
        fn and_not(self, other: Self) -> Self {
            Mask16(self.0 & !other.0)
        }
        #[inline(always)]
        fn any(self) -> bool {
            self.0 != 0
        }
        #[inline(always)]
        fn all(self) -> bool {
            self.0 == u16::MAX
        }
        #[inline(always)]
        fn test(self, lane: usize) -> bool {
            self.0 & (1 << lane) != 0
        }
        #[inline(always)]
        fn clear(&mut self, lane: usize) {
            self.0 &= !(1 << lane);
        }
    }

    macro_rules! binary {
        ($trait:ident, $method:ident, $intrinsic:ident) => {
            impl $trait for F64x16 {
                type Output = F64x16;
                #[inline(always)]
                fn $method(self, rhs: F64x16) -> F64x16 {
                    // SAFETY: see the module documentation.
                    unsafe { F64x16($intrinsic(self.0, rhs.0), $intrinsic(self.1, rhs.1)) }
                }
            }
            impl $trait<f64> for F64x16 {
                type Output = F64x16;
                #[inline(always)]
                fn $method(self, rhs: f64) -> F64x16 {
                    self.$method(F64x16::splat(rhs))
                }
            }
        };
    }

    binary!(Add, add, _mm512_add_pd);
    binary!(Sub, sub, _mm512_sub_pd);
    binary!(Mul, mul, _mm512_mul_pd);
    binary!(Div, div, _mm512_div_pd);

    impl AddAssign for F64x16 {
        #[inline(always)]
        fn add_assign(&mut self, rhs: F64x16) {
            *self = *self + rhs;
        }
    }

    impl SubAssign for F64x16 {
        #[inline(always)]
        fn sub_assign(&mut self, rhs: F64x16) {
            *self = *self - rhs;
        }
    }

    impl Neg for F64x16 {
        type Output = F64x16;
        #[inline(always)]
        fn neg(self) -> F64x16 {
            // SAFETY: see the module documentation.
            unsafe {
                let sign = _mm512_set1_pd(-0.0);
                F64x16(_mm512_xor_pd(self.0, sign), _mm512_xor_pd(self.1, sign))
            }
        }
    }

    impl F64x16 {
        #[inline(always)]
        fn compare<const PREDICATE: i32>(self, other: F64x16) -> Mask16 {
            // SAFETY: see the module documentation.
            unsafe {
                let low = _mm512_cmp_pd_mask::<PREDICATE>(self.0, other.0);
                let high = _mm512_cmp_pd_mask::<PREDICATE>(self.1, other.1);
                Mask16(u16::from(low) | (u16::from(high) << 8))
            }
        }
    }

    impl Vector<16> for F64x16 {
        type Mask = Mask16;
        #[inline(always)]
        fn splat(value: f64) -> Self {
            // SAFETY: see the module documentation.
            unsafe { F64x16(_mm512_set1_pd(value), _mm512_set1_pd(value)) }
        }
        #[inline(always)]
        fn from_lanes(lanes: Lanes<16>) -> Self {
            let p = lanes.0.as_ptr();
            // SAFETY: see the module documentation; `p` points at 16 initialized f64 and the
            // loads are unaligned loads of 8 each.
            unsafe { F64x16(_mm512_loadu_pd(p), _mm512_loadu_pd(p.add(8))) }
        }
        #[inline(always)]
        fn to_lanes(self) -> Lanes<16> {
            let mut out = [0.0; 16];
            let p = out.as_mut_ptr();
            // SAFETY: see the module documentation; `p` points at 16 writable f64.
            unsafe {
                _mm512_storeu_pd(p, self.0);
                _mm512_storeu_pd(p.add(8), self.1);
            }
            Lanes(out)
        }
        #[inline(always)]
        fn sqrt(self) -> Self {
            // SAFETY: see the module documentation.
            unsafe { F64x16(_mm512_sqrt_pd(self.0), _mm512_sqrt_pd(self.1)) }
        }
        #[inline(always)]
        fn abs(self) -> Self {
            // SAFETY: see the module documentation.
            unsafe { F64x16(_mm512_abs_pd(self.0), _mm512_abs_pd(self.1)) }
        }
        #[inline(always)]
        fn lt(self, other: Self) -> Mask16 {
            self.compare::<_CMP_LT_OQ>(other)
        }
        #[inline(always)]
        fn le(self, other: Self) -> Mask16 {
            self.compare::<_CMP_LE_OQ>(other)
        }
        #[inline(always)]
        fn equals(self, other: Self) -> Mask16 {
            self.compare::<_CMP_EQ_OQ>(other)
        }
        #[inline(always)]
        fn is_finite(self) -> Mask16 {
            // |x| < ∞ is false for ±∞ and (ordered comparison) for NaN: f64::is_finite.
            self.abs().lt(F64x16::splat(f64::INFINITY))
        }
        #[inline(always)]
        fn select(mask: Mask16, yes: Self, no: Self) -> Self {
            // SAFETY: see the module documentation.
            unsafe {
                F64x16(
                    _mm512_mask_blend_pd(mask.0 as u8, no.0, yes.0),
                    _mm512_mask_blend_pd((mask.0 >> 8) as u8, no.1, yes.1),
                )
            }
        }
        #[inline(always)]
        fn power_of_two(k: Self) -> Self {
            // SAFETY: see the module documentation.
            unsafe {
                let shift = _mm512_set1_pd(super::POWER_OF_TWO_SHIFT);
                let bits = |k: __m512d| {
                    let biased = _mm512_castpd_si512(_mm512_add_pd(k, shift));
                    _mm512_castsi512_pd(_mm512_slli_epi64::<52>(biased))
                };
                F64x16(bits(k.0), bits(k.1))
            }
        }
    }
}

/// Lanes in 256-bit AVX registers, for the lock-step kernel on x86-64 CPUs without AVX-512
/// (most desktops and laptops): the AVX2 and the AVX kernels both run this type, compiled for
/// their set. [`F64s`](avx::F64s) holds 4R lanes in R registers; the kernels run
/// [`F64x8`](avx::F64x8), 8 lanes in two (the AVX2 kernel's documentation in the ensemble gives
/// the measurements behind that width).
///
/// Every operation is the AVX instruction for the same IEEE-754 operation [`Lanes`] does per
/// lane (no fused multiply–add: it would round once where [`Lanes`] rounds twice), so results
/// are identical to the portable and AVX-512 paths.
///
/// Soundness: values of [`F64s`](avx::F64s) execute AVX instructions (and SSE2's, which every
/// x86-64 CPU has) when created and used. The type is crate-private and only used by code the
/// ensemble runs after checking at run time that the CPU has AVX ([`InstructionSet::Avx`], which
/// [`InstructionSet::Avx2`] implies); that check is what makes the `unsafe` intrinsic calls here
/// sound.
#[cfg(target_arch = "x86_64")]
pub(crate) mod avx {
    use super::{LaneMask, Lanes, Vector};
    use std::arch::x86_64::*;
    use std::ops::{Add, AddAssign, Div, Mul, Neg, Sub, SubAssign};

    /// 4R `f64` lanes: lanes 4r … 4r + 3 in register r.
    #[derive(Debug, Clone, Copy)]
    pub(crate) struct F64s<const R: usize>([__m256d; R]);

    /// 8 lanes in two registers.
    pub(crate) type F64x8 = F64s<2>;

    /// All bits of a lane set where the lane is true, as the comparisons leave them, so that a
    /// selection is one blend.
    #[derive(Debug, Clone, Copy)]
    pub(crate) struct MaskOf<const R: usize>([__m256d; R]);

    /// `$f` applied to each of the `R` registers of its operands (a loop the compiler unrolls,
    /// not a closure: everything here must inline into the kernels, see [`super::horner`]).
    macro_rules! each {
        ($f:ident$(::<$p:ident>)?($($a:ident),+)) => {{
            // SAFETY: see the module documentation.
            let mut out = [unsafe { _mm256_setzero_pd() }; R];
            for r in 0..R {
                // SAFETY: see the module documentation.
                out[r] = unsafe { $f$(::<$p>)?($($a[r]),+) };
            }
            out
        }};
    }

    impl<const R: usize> MaskOf<R> {
        /// One bit per lane, lane 0 lowest.
        #[inline(always)]
        fn bits(self) -> u32 {
            let mut bits = 0;
            for r in 0..R {
                // SAFETY: see the module documentation.
                bits |= (unsafe { _mm256_movemask_pd(self.0[r]) } as u32) << (4 * r);
            }
            bits
        }
    }

    impl<const R: usize> LaneMask for MaskOf<R> {
        #[inline(always)]
        fn splat(value: bool) -> Self {
            let bits = if value { u64::MAX } else { 0 };
            MaskOf(F64s::<R>::splat_bits(f64::from_bits(bits)).0)
        }
        #[inline(always)]
        fn and(self, other: Self) -> Self {
            let (a, b) = (self.0, other.0);
            MaskOf(each!(_mm256_and_pd(a, b)))
        }
        #[inline(always)]
        fn and_not(self, other: Self) -> Self {
            // andnot(b, a) = !b & a.
            let (a, b) = (self.0, other.0);
            MaskOf(each!(_mm256_andnot_pd(b, a)))
        }
        #[inline(always)]
        fn any(self) -> bool {
            self.bits() != 0
        }
        #[inline(always)]
        fn all(self) -> bool {
            self.bits() == (1 << (4 * R)) - 1
        }
        #[inline(always)]
        fn test(self, lane: usize) -> bool {
            self.bits() & (1 << lane) != 0
        }
        #[inline(always)]
        fn clear(&mut self, lane: usize) {
            const { assert!(4 * R <= 16) };
            let mut all = [0.0; 16];
            for r in 0..R {
                // SAFETY: see the module documentation; `all` has 16 ≥ 4R writable f64.
                unsafe { _mm256_storeu_pd(all.as_mut_ptr().add(4 * r), self.0[r]) };
            }
            all[lane] = 0.0;
            for r in 0..R {
                // SAFETY: as above.
                self.0[r] = unsafe { _mm256_loadu_pd(all.as_ptr().add(4 * r)) };
            }
        }
    }

    impl<const R: usize> F64s<R> {
        /// `value` in every lane.
        #[inline(always)]
        fn splat_bits(value: f64) -> Self {
            // SAFETY: see the module documentation.
            F64s([unsafe { _mm256_set1_pd(value) }; R])
        }

        #[inline(always)]
        fn compare<const PREDICATE: i32>(self, other: Self) -> MaskOf<R> {
            let (a, b) = (self.0, other.0);
            MaskOf(each!(_mm256_cmp_pd::<PREDICATE>(a, b)))
        }
    }

    macro_rules! binary {
        ($trait:ident, $method:ident, $intrinsic:ident) => {
            impl<const R: usize> $trait for F64s<R> {
                type Output = F64s<R>;
                #[inline(always)]
                fn $method(self, rhs: F64s<R>) -> F64s<R> {
                    let (a, b) = (self.0, rhs.0);
                    F64s(each!($intrinsic(a, b)))
                }
            }
            impl<const R: usize> $trait<f64> for F64s<R> {
                type Output = F64s<R>;
                #[inline(always)]
                fn $method(self, rhs: f64) -> F64s<R> {
                    self.$method(F64s::splat_bits(rhs))
                }
            }
        };
    }

    binary!(Add, add, _mm256_add_pd);
    binary!(Sub, sub, _mm256_sub_pd);
    binary!(Mul, mul, _mm256_mul_pd);
    binary!(Div, div, _mm256_div_pd);

    impl<const R: usize> AddAssign for F64s<R> {
        #[inline(always)]
        fn add_assign(&mut self, rhs: F64s<R>) {
            *self = *self + rhs;
        }
    }

    impl<const R: usize> SubAssign for F64s<R> {
        #[inline(always)]
        fn sub_assign(&mut self, rhs: F64s<R>) {
            *self = *self - rhs;
        }
    }

    impl<const R: usize> Neg for F64s<R> {
        type Output = F64s<R>;
        #[inline(always)]
        fn neg(self) -> F64s<R> {
            let (a, sign) = (self.0, F64s::<R>::splat_bits(-0.0).0);
            F64s(each!(_mm256_xor_pd(a, sign)))
        }
    }

    /// 2ᵏ from k + 2⁵² + 1023, see [`Vector::power_of_two`].
    #[inline(always)]
    unsafe fn power_of_two(k: __m256d, shift: __m256d) -> __m256d {
        // SAFETY: see the module documentation.
        unsafe {
            // AVX has no 256-bit integer shift: the two 128-bit halves are shifted by SSE2's.
            // eˣ, its only user, is off the kernel's common path.
            let biased = _mm256_castpd_si256(_mm256_add_pd(k, shift));
            let low = _mm_slli_epi64::<52>(_mm256_castsi256_si128(biased));
            let high = _mm_slli_epi64::<52>(_mm256_extractf128_si256::<1>(biased));
            _mm256_castsi256_pd(_mm256_insertf128_si256::<1>(
                _mm256_castsi128_si256(low),
                high,
            ))
        }
    }

    /// `Vector<$width>` for `F64s<$registers>` ($width = 4 · $registers).
    macro_rules! vector {
        ($registers:literal, $width:literal) => {
            impl Vector<$width> for F64s<$registers> {
                type Mask = MaskOf<$registers>;
                #[inline(always)]
                fn splat(value: f64) -> Self {
                    F64s::splat_bits(value)
                }
                #[inline(always)]
                fn from_lanes(lanes: Lanes<$width>) -> Self {
                    const R: usize = $registers;
                    let p = lanes.0.as_ptr();
                    let mut out = F64s::splat_bits(0.0);
                    for r in 0..R {
                        // SAFETY: see the module documentation; `p` points at 4R initialized
                        // f64 and each load is an unaligned load of 4.
                        out.0[r] = unsafe { _mm256_loadu_pd(p.add(4 * r)) };
                    }
                    out
                }
                #[inline(always)]
                fn to_lanes(self) -> Lanes<$width> {
                    const R: usize = $registers;
                    let mut out = [0.0; $width];
                    let p = out.as_mut_ptr();
                    for r in 0..R {
                        // SAFETY: see the module documentation; `p` points at 4R writable f64.
                        unsafe { _mm256_storeu_pd(p.add(4 * r), self.0[r]) };
                    }
                    Lanes(out)
                }
                #[inline(always)]
                fn sqrt(self) -> Self {
                    const R: usize = $registers;
                    let a = self.0;
                    F64s(each!(_mm256_sqrt_pd(a)))
                }
                #[inline(always)]
                fn abs(self) -> Self {
                    const R: usize = $registers;
                    let (a, magnitude) = (
                        self.0,
                        F64s::<R>::splat_bits(f64::from_bits(!(1u64 << 63))).0,
                    );
                    F64s(each!(_mm256_and_pd(a, magnitude)))
                }
                #[inline(always)]
                fn lt(self, other: Self) -> Self::Mask {
                    self.compare::<_CMP_LT_OQ>(other)
                }
                #[inline(always)]
                fn le(self, other: Self) -> Self::Mask {
                    self.compare::<_CMP_LE_OQ>(other)
                }
                #[inline(always)]
                fn equals(self, other: Self) -> Self::Mask {
                    self.compare::<_CMP_EQ_OQ>(other)
                }
                #[inline(always)]
                fn is_finite(self) -> Self::Mask {
                    // |x| < ∞ is false for ±∞ and (ordered comparison) for NaN: f64::is_finite.
                    self.abs().lt(F64s::splat_bits(f64::INFINITY))
                }
                #[inline(always)]
                fn select(mask: Self::Mask, yes: Self, no: Self) -> Self {
                    const R: usize = $registers;
                    let (m, y, n) = (mask.0, yes.0, no.0);
                    F64s(each!(_mm256_blendv_pd(n, y, m)))
                }
                #[inline(always)]
                fn power_of_two(k: Self) -> Self {
                    const R: usize = $registers;
                    let (k, shift) = (k.0, F64s::<R>::splat_bits(super::POWER_OF_TWO_SHIFT).0);
                    F64s(each!(power_of_two(k, shift)))
                }
            }
        };
    }

    vector!(2, 8);
}

/// The instruction sets the lock-step kernel is compiled for, chosen at run time. Every set
/// computes the same numbers (lane-wise IEEE-754 arithmetic, see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InstructionSet {
    /// AVX-512 F, DQ, VL and BW: 16 lanes in two registers.
    Avx512,
    /// AVX2 (with FMA, which the kernel does not use for its numbers): 8 lanes in two
    /// registers.
    Avx2,
    /// AVX without AVX2 (Sandy Bridge and Ivy Bridge, 2011–2013, still in older clusters): the
    /// AVX2 kernel's 8 lanes in two registers, with 128-bit integer vectors.
    Avx,
    /// Whatever the build targets (SSE2 on x86-64, NEON on aarch64): [`Lanes`].
    Portable,
}

impl InstructionSet {
    /// Every set, widest first.
    pub const ALL: [InstructionSet; 4] = [
        InstructionSet::Avx512,
        InstructionSet::Avx2,
        InstructionSet::Avx,
        InstructionSet::Portable,
    ];

    /// The widest set this CPU supports.
    pub fn detect() -> InstructionSet {
        InstructionSet::ALL
            .into_iter()
            .find(|set| set.is_available())
            .unwrap_or(InstructionSet::Portable)
    }

    /// Whether this CPU can run the set.
    pub fn is_available(self) -> bool {
        match self {
            #[cfg(target_arch = "x86_64")]
            InstructionSet::Avx512 => {
                use std::arch::is_x86_feature_detected as has;
                has!("avx512f") && has!("avx512dq") && has!("avx512vl") && has!("avx512bw")
            }
            #[cfg(target_arch = "x86_64")]
            InstructionSet::Avx2 => {
                use std::arch::is_x86_feature_detected as has;
                has!("avx2") && has!("fma")
            }
            #[cfg(target_arch = "x86_64")]
            InstructionSet::Avx => std::arch::is_x86_feature_detected!("avx"),
            #[cfg(not(target_arch = "x86_64"))]
            InstructionSet::Avx512 | InstructionSet::Avx2 | InstructionSet::Avx => false,
            InstructionSet::Portable => true,
        }
    }

    /// The sets this CPU can run, widest first.
    pub fn available() -> Vec<InstructionSet> {
        InstructionSet::ALL
            .into_iter()
            .filter(|set| set.is_available())
            .collect()
    }

    /// "avx512", "avx2", "avx" or "portable".
    pub fn name(self) -> &'static str {
        match self {
            InstructionSet::Avx512 => "avx512",
            InstructionSet::Avx2 => "avx2",
            InstructionSet::Avx => "avx",
            InstructionSet::Portable => "portable",
        }
    }

    /// The set called `name` (see [`Self::name`]).
    pub fn from_name(name: &str) -> Option<InstructionSet> {
        InstructionSet::ALL
            .into_iter()
            .find(|set| set.name() == name)
    }

    /// f64 lanes per vector register.
    pub fn register_lanes(self) -> usize {
        match self {
            InstructionSet::Avx512 => 8,
            InstructionSet::Avx2 | InstructionSet::Avx => 4,
            InstructionSet::Portable => 2,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn relative_error(a: f64, b: f64) -> f64 {
        ((a - b) / b).abs()
    }

    /// Points spread over the domain, including the ends the callers use.
    fn unit_grid() -> Vec<f64> {
        let mut u: Vec<f64> = (0..=20_000).map(|k| (k as f64 + 0.5) / 20_001.0).collect();
        u.extend([
            2f64.powi(-54),
            1.0 - 2f64.powi(-53),
            0.5,
            0.25,
            0.125,
            0.875,
        ]);
        u
    }

    #[test]
    fn ln_matches_the_math_library_to_a_few_ulp() {
        let mut worst = 0.0f64;
        for u in unit_grid().into_iter().chain([1.0, 2.0, 1e10, 1e-300]) {
            let ours = Lanes::<1>::from(u).ln().get();
            let reference = u.ln();
            let err = if reference == 0.0 {
                ours.abs()
            } else {
                relative_error(ours, reference)
            };
            worst = worst.max(err);
        }
        assert!(worst < 4.0 * f64::EPSILON, "worst relative error {worst:e}");
        // Exactly 0 at 1 and exactly −ln 2 ⋅ k at powers of two up to rounding of ln 2.
        assert_eq!(Lanes::<1>::from(1.0).ln().get(), 0.0);
    }

    #[test]
    fn ln2_split_adds_up_to_ln2() {
        assert_eq!(LN2_HI + LN2_LO, std::f64::consts::LN_2);
        // The low 21 mantissa bits are zero: 32 significant bits.
        assert_eq!(LN2_HI.to_bits() & 0x1f_ffff, 0);
    }

    #[test]
    fn exp_matches_the_math_library_to_a_few_ulp() {
        let mut worst = 0.0f64;
        for k in -6989..=6989 {
            let x = k as f64 * 0.1013;
            let err = relative_error(Lanes::<1>::from(x).exp().get(), x.exp());
            worst = worst.max(err);
        }
        assert!(worst < 4.0 * f64::EPSILON, "worst relative error {worst:e}");
        assert_eq!(Lanes::<1>::from(0.0).exp().get(), 1.0);
        assert_eq!(Lanes::<1>::from(-800.0).exp().get(), 0.0);
        assert_eq!(Lanes::<1>::from(800.0).exp().get(), f64::INFINITY);
    }

    #[test]
    fn variance_factor_is_smooth_across_the_series_switch() {
        for &x in &[0.0, 1e-200, 1e-9, 1e-3, 0.1, 0.4999, 0.5, 0.7, 3.0, 50.0] {
            let ours = Lanes::<1>::from(x).one_minus_exp_neg_over().get();
            let reference = if x == 0.0 { 1.0 } else { -(-x).exp_m1() / x };
            assert!(
                relative_error(ours, reference) < 4.0 * f64::EPSILON,
                "x = {x}: {ours} vs {reference}"
            );
        }
    }

    #[test]
    fn sin_cos_of_turns_match_the_math_library() {
        let mut worst = 0.0f64;
        for u in unit_grid() {
            let (s, c) = Lanes::<1>::from(u).sin_cos_turns();
            let (rs, rc) = (std::f64::consts::TAU * u).sin_cos();
            worst = worst.max((s.get() - rs).abs()).max((c.get() - rc).abs());
            assert!((s.get() * s.get() + c.get() * c.get() - 1.0).abs() < 4.0 * f64::EPSILON);
        }
        // Absolute error: 2πu itself carries a rounding error of ~2π·2⁻⁵³.
        assert!(worst < 8.0 * f64::EPSILON, "worst absolute error {worst:e}");
    }

    #[test]
    fn every_lane_computes_what_one_lane_computes() {
        let inputs: [f64; 8] = [1e-9, 0.01, 0.3, 0.49, 0.51, 0.75, 0.999, 0.123_456];
        let wide = Lanes(inputs);
        let (ws, wc) = wide.sin_cos_turns();
        for (l, &x) in inputs.iter().enumerate() {
            let one = Lanes::<1>::from(x);
            assert_eq!(wide.ln().0[l], one.ln().get());
            assert_eq!(wide.exp().0[l], one.exp().get());
            assert_eq!(
                wide.one_minus_exp_neg_over().0[l],
                one.one_minus_exp_neg_over().get()
            );
            let (s, c) = one.sin_cos_turns();
            assert_eq!((ws.0[l], wc.0[l]), (s.get(), c.get()));
        }
    }
}
