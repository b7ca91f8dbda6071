//! Exact, order-independent sums (STYLE example 17): reductions that give the same bits however
//! the values were cut into pieces, so an ensemble reduced in shards on several machines has the
//! statistics of the same ensemble reduced at once.
//!
//! [`ExactSum`] is a fixed-point superaccumulator in the manner of Kulisch: every finite `f64` is
//! an integer multiple of 2⁻¹⁰⁷⁴, so a wide enough integer holds any sum of them without
//! rounding. Adding is integer addition (associative and commutative), merging two accumulators
//! adds their digits, and [`ExactSum::value`] rounds the exact sum once, to nearest with ties to
//! even — the correctly rounded sum, whatever the order (like Python's `math.fsum`).
//! [`ExactMoments`] builds count, mean, variance, minimum and maximum on it.
//!
//! References: U. Kulisch, "Computer Arithmetic and Validity", de Gruyter 2008, ch. 7 (the
//! exact scalar product); R. M. Neal, "Fast exact summation using small and large
//! superaccumulators", arXiv:1505.05571, 2015.

/// Bits per digit of the accumulator; digits are kept in `i64` so that 2³⁰ additions fit between
/// carry propagations.
const DIGIT_BITS: u32 = 32;
const DIGIT_MASK: i64 = (1 << DIGIT_BITS) - 1;
/// Digits covering 2⁻¹⁰⁷⁴ … 2¹⁰²⁴ (2098 bits) and headroom for sums beyond `f64::MAX`.
const DIGITS: usize = 68;
/// Additions after which carries are propagated, far below the 2³¹ an `i64` digit allows.
const CARRY_EVERY: u32 = 1 << 30;

/// The largest magnitude of a normalized top digit that decoding accepts. The top digit weighs
/// 2¹⁰⁷⁰, so a sum of 2⁶⁴ values of `f64::MAX` puts about 2¹⁸ there; 2⁴⁰ leaves room to merge
/// millions of such sums, and keeps negation and merging far from `i64` overflow.
const TOP_DIGIT_BOUND: u64 = 1 << 40;

/// Why encoded accumulator bytes could not be read back.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DecodeError {
    /// The bytes end before the value does.
    #[error("truncated: {needed} more bytes needed, {available} left")]
    Truncated {
        /// Bytes the next field needs.
        needed: usize,
        /// Bytes left.
        available: usize,
    },
    /// A field holds a value no encoder writes.
    #[error("invalid {field}: {value}")]
    Invalid {
        /// The field.
        field: &'static str,
        /// Its value.
        value: u64,
    },
}

/// Takes `n` bytes off the front of `bytes`.
pub(crate) fn take<'a>(bytes: &mut &'a [u8], n: usize) -> Result<&'a [u8], DecodeError> {
    if bytes.len() < n {
        return Err(DecodeError::Truncated {
            needed: n,
            available: bytes.len(),
        });
    }
    let (head, tail) = bytes.split_at(n);
    *bytes = tail;
    Ok(head)
}

/// Reads a little-endian `u64`.
pub(crate) fn take_u64(bytes: &mut &[u8]) -> Result<u64, DecodeError> {
    let head = take(bytes, 8)?;
    Ok(u64::from_le_bytes(head.try_into().unwrap_or([0; 8])))
}

/// The exact sum of any number of `f64` values, rounded once when read.
///
/// Infinities and NaN are counted apart: a sum with a NaN, or with both infinities, is NaN; with
/// one kind of infinity it is that infinity; a finite exact sum beyond `f64::MAX` rounds to ±∞.
#[derive(Debug, Clone)]
pub struct ExactSum {
    /// Digit j holds a multiple of 2^(32 j − 1074); not normalized between carry propagations.
    digits: [i64; DIGITS],
    /// Additions since the last carry propagation.
    pending: u32,
    positive_infinities: u64,
    negative_infinities: u64,
    nans: u64,
}

/// Equal when the exact sums (and the counts of infinities and NaNs) are equal, however the
/// digits are carried.
impl PartialEq for ExactSum {
    fn eq(&self, other: &ExactSum) -> bool {
        let (mut a, mut b) = (self.digits, other.digits);
        normalize(&mut a);
        normalize(&mut b);
        a == b
            && self.positive_infinities == other.positive_infinities
            && self.negative_infinities == other.negative_infinities
            && self.nans == other.nans
    }
}

impl Eq for ExactSum {}

impl Default for ExactSum {
    fn default() -> Self {
        Self::new()
    }
}

impl ExactSum {
    /// The empty sum (zero).
    pub fn new() -> ExactSum {
        ExactSum {
            digits: [0; DIGITS],
            pending: 0,
            positive_infinities: 0,
            negative_infinities: 0,
            nans: 0,
        }
    }

    /// Adds `x` exactly.
    pub fn add(&mut self, x: f64) {
        if !x.is_finite() {
            if x.is_nan() {
                self.nans += 1;
            } else if x > 0.0 {
                self.positive_infinities += 1;
            } else {
                self.negative_infinities += 1;
            }
            return;
        }
        let bits = x.to_bits();
        let biased = ((bits >> 52) & 0x7ff) as i64;
        let fraction = (bits & ((1 << 52) - 1)) as i64;
        // x = mantissa · 2^(position − 1074) with an integer mantissa < 2⁵³.
        let (mantissa, position) = if biased == 0 {
            (fraction, 0)
        } else {
            (fraction | (1 << 52), biased - 1)
        };
        if mantissa == 0 {
            return;
        }
        self.add_integer(mantissa as u64, bits >> 63 == 1, position);
    }

    /// Adds ±`magnitude` · 2^(`position` − 1074) exactly, `position` ≥ 0.
    fn add_integer(&mut self, magnitude: u64, negative: bool, position: i64) {
        let digit = (position / i64::from(DIGIT_BITS)) as usize;
        let shifted = i128::from(magnitude) << (position % i64::from(DIGIT_BITS));
        let signed = if negative { -shifted } else { shifted };
        // The shifted magnitude spans at most 95 bits: two full digits and the signed rest.
        let mut rest = signed;
        for d in &mut self.digits[digit..digit + 2] {
            *d += (rest & i128::from(DIGIT_MASK)) as i64;
            rest >>= DIGIT_BITS;
        }
        self.digits[digit + 2] += rest as i64;
        self.pending += 1;
        if self.pending >= CARRY_EVERY {
            self.propagate_carries();
        }
    }

    /// Adds ±`magnitude` · 2^(`position` − 1074) exactly for a magnitude of up to 128 bits, as
    /// its two 64-bit halves.
    fn add_wide_integer(&mut self, magnitude: u128, negative: bool, position: i64) {
        self.add_integer(magnitude as u64, negative, position);
        self.add_integer((magnitude >> 64) as u64, negative, position + 64);
    }

    /// Adds the exact product `a · b` (as the rounded product and its rounding error, which
    /// `mul_add` gives exactly unless it underflows below 2⁻¹⁰⁷⁴).
    pub fn add_product(&mut self, a: f64, b: f64) {
        let p = a * b;
        self.add(p);
        if p.is_finite() {
            self.add(a.mul_add(b, -p));
        }
    }

    /// Adds every value of another sum, as if they had been added here.
    pub fn merge(&mut self, other: &ExactSum) {
        self.propagate_carries();
        let mut other = other.clone();
        other.propagate_carries();
        for (d, o) in self.digits.iter_mut().zip(&other.digits) {
            *d += o;
        }
        self.positive_infinities += other.positive_infinities;
        self.negative_infinities += other.negative_infinities;
        self.nans += other.nans;
        self.propagate_carries();
    }

    /// Brings every digit but the last into [0, 2³²); the last carries the sign.
    fn propagate_carries(&mut self) {
        let mut carry = 0i64;
        for d in &mut self.digits[..DIGITS - 1] {
            let v = *d + carry;
            carry = v >> DIGIT_BITS;
            *d = v & DIGIT_MASK;
        }
        self.digits[DIGITS - 1] += carry;
        self.pending = 0;
    }

    /// The exact sum rounded to the nearest `f64` (ties to even).
    pub fn value(&self) -> f64 {
        if self.nans > 0 || (self.positive_infinities > 0 && self.negative_infinities > 0) {
            return f64::NAN;
        }
        if self.positive_infinities > 0 {
            return f64::INFINITY;
        }
        if self.negative_infinities > 0 {
            return f64::NEG_INFINITY;
        }
        let mut digits = self.digits;
        normalize(&mut digits);
        let negative = digits[DIGITS - 1] < 0;
        if negative {
            for d in &mut digits {
                *d = -*d;
            }
            normalize(&mut digits);
        }
        let magnitude = round_magnitude(&digits);
        if negative { -magnitude } else { magnitude }
    }

    /// Appends the sum to `out` (carries propagated, so equal sums encode to equal bytes).
    pub fn encode(&self, out: &mut Vec<u8>) {
        let mut digits = self.digits;
        normalize(&mut digits);
        for count in [
            self.positive_infinities,
            self.negative_infinities,
            self.nans,
        ] {
            out.extend_from_slice(&count.to_le_bytes());
        }
        for d in digits {
            out.extend_from_slice(&d.to_le_bytes());
        }
    }

    /// Reads a sum written by [`ExactSum::encode`] off the front of `bytes`.
    pub fn decode(bytes: &mut &[u8]) -> Result<ExactSum, DecodeError> {
        let mut sum = ExactSum::new();
        sum.positive_infinities = take_u64(bytes)?;
        sum.negative_infinities = take_u64(bytes)?;
        sum.nans = take_u64(bytes)?;
        for (j, d) in sum.digits.iter_mut().enumerate() {
            let v = take_u64(bytes)? as i64;
            let valid = if j < DIGITS - 1 {
                (0..=DIGIT_MASK).contains(&v)
            } else {
                v.abs_diff(0) <= TOP_DIGIT_BOUND
            };
            if !valid {
                return Err(DecodeError::Invalid {
                    field: "accumulator digit",
                    value: v as u64,
                });
            }
            *d = v;
        }
        Ok(sum)
    }
}

/// Propagates carries in a copy of the digits.
fn normalize(digits: &mut [i64; DIGITS]) {
    let mut carry = 0i64;
    for d in &mut digits[..DIGITS - 1] {
        let v = *d + carry;
        carry = v >> DIGIT_BITS;
        *d = v & DIGIT_MASK;
    }
    digits[DIGITS - 1] += carry;
}

/// Rounds a non-negative normalized number (digits in [0, 2³²)) to the nearest `f64`.
fn round_magnitude(digits: &[i64; DIGITS]) -> f64 {
    let Some(top) = digits.iter().rposition(|&d| d != 0) else {
        return 0.0;
    };
    // The top three digits (up to 96 bits) and whether anything below them is non-zero.
    let base = top.saturating_sub(2);
    let mut head: u128 = 0;
    for &d in digits[base..=top].iter().rev() {
        head = (head << DIGIT_BITS) | d as u128;
    }
    let sticky = digits[..base].iter().any(|&d| d != 0);
    let length = 128 - head.leading_zeros();
    // The value is head · 2^(32 base − 1074) plus the sticky part below.
    let scale = DIGIT_BITS as i32 * base as i32 - 1074;
    if length <= 53 {
        // Fewer than 54 significant bits: exact (base = 0 here, so nothing is below).
        return head as f64 * pow2(scale);
    }
    let shift = length - 53;
    let mut kept = head >> shift;
    let remainder = head & ((1u128 << shift) - 1);
    let half = 1u128 << (shift - 1);
    if remainder > half || (remainder == half && (sticky || kept & 1 == 1)) {
        kept += 1;
    }
    // kept ≤ 2⁵³ is exact as f64; scaling by a power of two in two normal steps is exact
    // unless the result overflows, which IEEE arithmetic turns into ∞.
    let exponent = scale + shift as i32;
    let half_exponent = exponent / 2;
    kept as f64 * pow2(half_exponent) * pow2(exponent - half_exponent)
}

/// 2^e for e in the normal range, built from its bits.
fn pow2(e: i32) -> f64 {
    if e < -1022 {
        // Only reached for the exact small case: 2^e = 2^(e + 600) · 2^−600, both normal, and the
        // product is exactly representable there.
        return pow2(e + 600) * pow2(-600);
    }
    f64::from_bits(((e + 1023) as u64) << 52)
}

/// The later of two values in IEEE total order, so that −0 and +0 (and NaNs) give the same
/// minimum and maximum in any order.
fn total_max(a: f64, b: f64) -> f64 {
    if b.total_cmp(&a).is_gt() { b } else { a }
}

fn total_min(a: f64, b: f64) -> f64 {
    if b.total_cmp(&a).is_lt() { b } else { a }
}

/// Σx and Σx² of finite `f32` values as exact integer sums in units of their smallest non-zero
/// exponent (see [`ExactMoments::from_f32`]).
#[derive(Debug, PartialEq)]
struct IntegerSums {
    /// Σ M·2^(E − E_min).
    sum: i128,
    /// Σ M²·2^(2(E − E_min)).
    squares: u128,
    /// E_min; `None` when every value is zero.
    lowest: Option<i32>,
}

impl IntegerSums {
    /// The sums, or `None` where a value is not finite or the exponents spread too far for them.
    fn of(values: &[f32]) -> Option<IntegerSums> {
        // v = mantissa · 2^exponent with |mantissa| < 2²⁴.
        let decompose = |v: f32| {
            let bits = v.to_bits();
            let biased = ((bits >> 23) & 0xff) as i32;
            let fraction = i64::from(bits & 0x7f_ffff);
            let (mantissa, exponent) = if biased == 0 {
                (fraction, -149)
            } else {
                (fraction | 0x80_0000, biased - 150)
            };
            (if bits >> 31 == 1 { -mantissa } else { mantissa }, exponent)
        };
        let (mut lowest, mut highest) = (i32::MAX, i32::MIN);
        for &v in values {
            if !v.is_finite() {
                return None;
            }
            let (mantissa, exponent) = decompose(v);
            if mantissa != 0 {
                lowest = lowest.min(exponent);
                highest = highest.max(exponent);
            }
        }
        if lowest > highest {
            return Some(IntegerSums {
                sum: 0,
                squares: 0,
                lowest: None,
            });
        }
        // n values of |M| < 2²⁴ shifted by up to `spread` bits: the squares' sum is below
        // 2^(bits(n) + 48 + 2 spread), which must stay within 127 bits (the plain sum's
        // 2^(bits(n) + 24 + spread) then stays within 126).
        let count_bits = 64 - (values.len() as u64).leading_zeros() as i32;
        if 2 * (highest - lowest) > 127 - 48 - count_bits {
            return None;
        }
        let (mut sum, mut squares) = (0i128, 0u128);
        for &v in values {
            let (mantissa, exponent) = decompose(v);
            let shift = (exponent - lowest) as u32;
            sum += i128::from(mantissa) << shift;
            squares += ((mantissa * mantissa) as u128) << (2 * shift);
        }
        Some(IntegerSums {
            sum,
            squares,
            lowest: Some(lowest),
        })
    }
}

/// Count, mean, variance, minimum and maximum of a sample from exact sums of x and x², so the
/// results are the same bits for any order and any split of the sample.
///
/// The mean is the correctly rounded Σx divided by n. The sum of squared deviations about that
/// mean, M2 = Σx² − 2 m Σx + n m², is formed inside the accumulator from exact products (Σx
/// enters as three non-overlapping doubles), so it does not suffer the cancellation of the
/// textbook one-pass formula: M2 is rounded once at the end.
#[derive(Debug, Clone, PartialEq)]
pub struct ExactMoments {
    count: u64,
    sum: ExactSum,
    sum_of_squares: ExactSum,
    min: f64,
    max: f64,
}

impl Default for ExactMoments {
    fn default() -> Self {
        Self::new()
    }
}

impl ExactMoments {
    /// An empty accumulator.
    pub fn new() -> ExactMoments {
        ExactMoments {
            count: 0,
            sum: ExactSum::new(),
            sum_of_squares: ExactSum::new(),
            min: f64::INFINITY,
            max: f64::NEG_INFINITY,
        }
    }

    /// Accumulates every value of a slice.
    pub fn from_slice(values: &[f64]) -> ExactMoments {
        let mut m = ExactMoments::new();
        for &x in values {
            m.push(x);
        }
        m
    }

    /// Accumulates every value of an `f32` slice: the same accumulator as [`Self::from_slice`]
    /// of the values widened to `f64`, in a third fewer instructions on trace columns.
    ///
    /// A finite `f32` is M·2ᴱ with an integer |M| < 2²⁴. Where the exponents of the non-zero
    /// values span a few dozen binades (every trace column of an ensemble does), Σ M·2^(E − E_min)
    /// fits an `i128` and Σ M²·2^(2(E − E_min)) a `u128`, so both sums are exact integer sums,
    /// added to the accumulators once. A wider spread, an infinity or a NaN takes the general
    /// path.
    pub fn from_f32(values: &[f32]) -> ExactMoments {
        let Some(sums) = IntegerSums::of(values) else {
            let mut m = ExactMoments::new();
            for &v in values {
                m.push(f64::from(v));
            }
            return m;
        };
        let mut m = ExactMoments::new();
        for &v in values {
            let x = f64::from(v);
            m.min = total_min(m.min, x);
            m.max = total_max(m.max, x);
        }
        m.count = values.len() as u64;
        if let Some(lowest) = sums.lowest {
            let position = i64::from(lowest) + 1074;
            m.sum
                .add_wide_integer(sums.sum.unsigned_abs(), sums.sum < 0, position);
            m.sum_of_squares
                .add_wide_integer(sums.squares, false, i64::from(lowest) + position);
        }
        m
    }

    /// Adds one observation.
    pub fn push(&mut self, x: f64) {
        self.count += 1;
        self.sum.add(x);
        if f64::from(x as f32) == x {
            // An `f32` value (every trace sample is one) has 24 significant bits, so its square
            // is exact in `f64` and the rounding error `add_product` would add is zero.
            self.sum_of_squares.add(x * x);
        } else {
            self.sum_of_squares.add_product(x, x);
        }
        self.min = total_min(self.min, x);
        self.max = total_max(self.max, x);
    }

    /// Combines another accumulator into this one, as if its observations had been pushed here.
    pub fn merge(&mut self, other: &ExactMoments) {
        self.count += other.count;
        self.sum.merge(&other.sum);
        self.sum_of_squares.merge(&other.sum_of_squares);
        self.min = total_min(self.min, other.min);
        self.max = total_max(self.max, other.max);
    }

    /// Number of observations.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// The correctly rounded Σx.
    pub fn sum(&self) -> f64 {
        self.sum.value()
    }

    /// Sample mean, round(Σx) / n; NaN when empty.
    pub fn mean(&self) -> f64 {
        if self.count == 0 {
            f64::NAN
        } else {
            self.sum.value() / self.count as f64
        }
    }

    /// Unbiased sample variance M2 / (n − 1); NaN for fewer than two observations.
    pub fn variance(&self) -> f64 {
        if self.count < 2 {
            return f64::NAN;
        }
        let m = self.mean();
        let mut m2 = self.sum_of_squares.clone();
        let mut rest = self.sum.clone();
        for _ in 0..3 {
            let part = rest.value();
            if !part.is_finite() {
                return f64::NAN;
            }
            m2.add_product(-2.0 * m, part);
            rest.add(-part);
        }
        let (square, error) = (m * m, m.mul_add(m, -(m * m)));
        let n = self.count as f64;
        m2.add_product(n, square);
        m2.add_product(n, error);
        m2.value().max(0.0) / (self.count - 1) as f64
    }

    /// Sample standard deviation, the square root of [`ExactMoments::variance`].
    pub fn std(&self) -> f64 {
        self.variance().sqrt()
    }

    /// Coefficient of variation in percent, `100 · std / |mean|`.
    pub fn cov_pct(&self) -> f64 {
        100.0 * self.std() / self.mean().abs()
    }

    /// Smallest observation; NaN when empty.
    pub fn min(&self) -> f64 {
        if self.count == 0 { f64::NAN } else { self.min }
    }

    /// Largest observation; NaN when empty.
    pub fn max(&self) -> f64 {
        if self.count == 0 { f64::NAN } else { self.max }
    }

    /// Appends the accumulator to `out`.
    pub fn encode(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.count.to_le_bytes());
        out.extend_from_slice(&self.min.to_bits().to_le_bytes());
        out.extend_from_slice(&self.max.to_bits().to_le_bytes());
        self.sum.encode(out);
        self.sum_of_squares.encode(out);
    }

    /// Reads an accumulator written by [`ExactMoments::encode`] off the front of `bytes`.
    pub fn decode(bytes: &mut &[u8]) -> Result<ExactMoments, DecodeError> {
        Ok(ExactMoments {
            count: take_u64(bytes)?,
            min: f64::from_bits(take_u64(bytes)?),
            max: f64::from_bits(take_u64(bytes)?),
            sum: ExactSum::decode(bytes)?,
            sum_of_squares: ExactSum::decode(bytes)?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::NoiseStream;

    fn sum_of(values: &[f64]) -> f64 {
        let mut s = ExactSum::new();
        values.iter().for_each(|&x| s.add(x));
        s.value()
    }

    /// Values over many magnitudes and both signs, from a fixed stream.
    fn wild_values(n: usize) -> Vec<f64> {
        let mut stream = NoiseStream::new(11, 0, 0);
        (0..n)
            .map(|_| {
                let a = stream.next_normal();
                let b = stream.next_normal();
                a * 10f64.powi((b * 4.0) as i32)
            })
            .collect()
    }

    #[test]
    fn sums_are_correctly_rounded_where_naive_sums_are_not() {
        // 2⁵³ + 1 + 2⁻⁶⁰: the exact sum lies just above the midpoint 2⁵³ + 1, so it rounds up
        // to 2⁵³ + 2; left-to-right addition loses both small terms.
        let big = 2f64.powi(53);
        let values = [big, 1.0, 2f64.powi(-60)];
        assert_eq!(values.iter().sum::<f64>(), big);
        assert_eq!(sum_of(&values), big + 2.0);
        // A tie without the tiny term rounds to even (2⁵³).
        assert_eq!(sum_of(&[big, 1.0]), big);
        assert_eq!(sum_of(&[big, 3.0]), big + 4.0);
        // Total cancellation keeps what is left, however small.
        assert_eq!(sum_of(&[1e300, 1e-300, -1e300]), 1e-300);
        assert_eq!(sum_of(&[f64::MAX, f64::MAX, -f64::MAX]), f64::MAX);
        assert_eq!(sum_of(&[f64::MAX, f64::MAX]), f64::INFINITY);
        assert_eq!(sum_of(&[5e-324, 5e-324]), 1e-323);
        assert_eq!(sum_of(&[-0.1, 0.1]), 0.0);
        assert_eq!(sum_of(&[]), 0.0);
        // 0.1 · 10: the exact sum of ten copies of the double nearest 0.1 rounds to 1.
        assert_eq!(sum_of(&[0.1; 10]), 1.0);
        assert!(sum_of(&[1.0, f64::NAN]).is_nan());
        assert!(sum_of(&[f64::INFINITY, f64::NEG_INFINITY]).is_nan());
        assert_eq!(sum_of(&[f64::INFINITY, -1e308]), f64::INFINITY);
    }

    #[test]
    fn sums_of_integers_and_halves_are_exact() {
        // Integers below 2⁵³ and their sums are exact in f64 when partial sums stay small: the
        // accumulator must agree with integer arithmetic for any mix of signs.
        let mut stream = NoiseStream::new(3, 0, 0);
        let ints: Vec<i64> = (0..5000)
            .map(|_| (stream.next_normal() * 1e12) as i64)
            .collect();
        let exact: i64 = ints.iter().sum();
        let values: Vec<f64> = ints.iter().map(|&i| i as f64 * 0.5).collect();
        assert_eq!(sum_of(&values), exact as f64 * 0.5);
    }

    #[test]
    fn the_sum_is_the_same_bits_for_any_order_and_split() {
        let values = wild_values(4000);
        let reference = sum_of(&values);
        let mut reversed = values.clone();
        reversed.reverse();
        assert_eq!(sum_of(&reversed).to_bits(), reference.to_bits());
        let mut sorted = values.clone();
        sorted.sort_by(f64::total_cmp);
        assert_eq!(sum_of(&sorted).to_bits(), reference.to_bits());
        for pieces in [2, 3, 7, 64] {
            let mut total = ExactSum::new();
            for chunk in values.chunks(values.len().div_ceil(pieces)).rev() {
                let mut part = ExactSum::new();
                chunk.iter().for_each(|&x| part.add(x));
                total.merge(&part);
            }
            assert_eq!(total.value().to_bits(), reference.to_bits(), "{pieces}");
        }
        // The naive sum of the same values depends on the order.
        let naive: f64 = values.iter().sum();
        let naive_sorted: f64 = sorted.iter().sum();
        assert_ne!(naive.to_bits(), naive_sorted.to_bits());
    }

    #[test]
    fn moments_match_two_pass_formulas_and_do_not_depend_on_the_split() {
        // Large mean, small spread: the textbook Σx² − (Σx)²/n loses every digit here.
        let mut stream = NoiseStream::new(5, 0, 0);
        let values: Vec<f64> = (0..10_000)
            .map(|_| 1e8 + stream.next_normal() * 1e-3)
            .collect();
        let m = ExactMoments::from_slice(&values);
        // Reference from the deviations x − 10⁸, which are exact (Sterbenz) and small.
        let deviations: Vec<f64> = values.iter().map(|x| x - 1e8).collect();
        let mean_deviation = deviations.iter().sum::<f64>() / deviations.len() as f64;
        let two_pass = deviations
            .iter()
            .map(|d| (d - mean_deviation).powi(2))
            .sum::<f64>()
            / 9999.0;
        assert!(
            (m.mean() - (1e8 + mean_deviation)).abs() <= 3e-8,
            "{} vs {}",
            m.mean(),
            1e8 + mean_deviation
        );
        // The variance about the rounded mean differs from the exact one by n (δm)² / (n − 1),
        // δm ≤ half an ulp of 10⁸: a relative 6e-11 of this variance.
        assert!(
            (m.variance() / two_pass - 1.0).abs() < 1e-9,
            "{} vs {two_pass}",
            m.variance()
        );
        assert!((m.std() - 1e-3).abs() < 3e-5);
        for pieces in [1, 2, 3, 7] {
            let mut merged = ExactMoments::new();
            for chunk in values.chunks(values.len().div_ceil(pieces)).rev() {
                merged.merge(&ExactMoments::from_slice(chunk));
            }
            assert_eq!(merged, m, "{pieces}");
            assert_eq!(merged.std().to_bits(), m.std().to_bits());
            assert_eq!(merged.cov_pct().to_bits(), m.cov_pct().to_bits());
        }
        let signed = ExactMoments::from_slice(&[0.0, -0.0]);
        assert_eq!(signed, ExactMoments::from_slice(&[-0.0, 0.0]));
        assert!(signed.min().is_sign_negative() && signed.max().is_sign_positive());
        assert!(ExactMoments::new().mean().is_nan());
        assert!(ExactMoments::from_slice(&[1.0]).variance().is_nan());
        assert_eq!(ExactMoments::from_slice(&[1.0, 3.0]).variance(), 2.0);
    }

    #[test]
    fn f32_moments_are_the_accumulator_of_the_widened_values() {
        let widened = |v: &[f32]| {
            let x: Vec<f64> = v.iter().map(|&x| f64::from(x)).collect();
            ExactMoments::from_slice(&x)
        };
        let check = |v: &[f32]| {
            let (fast, general) = (ExactMoments::from_f32(v), widened(v));
            // (A NaN maximum is not equal to itself; the bits are compared below.)
            if !v.iter().any(|x| x.is_nan()) {
                assert_eq!(fast, general, "{v:?}");
            }
            for (a, b) in [
                (fast.mean(), general.mean()),
                (fast.std(), general.std()),
                (fast.min(), general.min()),
                (fast.max(), general.max()),
            ] {
                assert_eq!(a.to_bits(), b.to_bits(), "{v:?}");
            }
        };
        // Trace-like columns: a signal and its near-zero values over ~25 binades.
        let wild: Vec<f32> = wild_values(4000).iter().map(|&x| x as f32).collect();
        for chunk in wild.chunks(1000) {
            let column: Vec<f32> = chunk.iter().map(|x| x.abs().clamp(1e-6, 30.0)).collect();
            let signed: Vec<f32> = chunk.iter().map(|x| x.clamp(-3e4, 3e4) * 1e-3).collect();
            let signed: Vec<f32> = signed
                .iter()
                .map(|&x| if x.abs() < 1e-5 { 0.0 } else { x })
                .collect();
            for c in [&column, &signed] {
                assert!(IntegerSums::of(c).is_some());
                check(c);
            }
        }
        // The general path: a spread beyond the integer sums, infinities, NaN.
        for v in [
            &wild[..],
            &[1e-40, 3e38],
            &[1.0, f32::INFINITY],
            &[f32::NAN, 2.0],
        ] {
            assert_eq!(IntegerSums::of(v), None);
        }
        check(&wild);
        check(&[1e-40, 3e38, -2.5, 0.0]);
        check(&[f32::MIN_POSITIVE, -f32::MAX, f32::MAX, 1.0]);
        check(&[1.0, f32::INFINITY]);
        check(&[f32::NAN, 2.0]);
        // Subnormals together, exact cancellation, zeros of both signs, one value, none.
        check(&[1e-45, 3e-45, -2e-45, 1e-44]);
        check(&[0.1, -0.1, 7.25, -7.25]);
        check(&[0.0, -0.0, 0.0]);
        check(&[-0.0]);
        check(&[123.456]);
        check(&[]);
        // Many equal values: the sums' bound in the count.
        check(&vec![16_777_215.0; 70_000]);
    }

    #[test]
    fn encoded_accumulators_read_back_equal() {
        let values = wild_values(300);
        let m = ExactMoments::from_slice(&values);
        let mut bytes = Vec::new();
        m.encode(&mut bytes);
        let mut view = bytes.as_slice();
        assert_eq!(ExactMoments::decode(&mut view), Ok(m));
        assert!(view.is_empty());
        let mut short = &bytes[..bytes.len() - 1];
        assert!(matches!(
            ExactMoments::decode(&mut short),
            Err(DecodeError::Truncated { .. })
        ));
    }

    #[test]
    fn a_top_digit_no_sum_can_reach_is_refused() {
        // Sums far beyond f64::MAX (10⁶ values of ±f64::MAX) read back.
        let mut big = ExactSum::new();
        let mut negative = ExactSum::new();
        for _ in 0..1_000_000 {
            big.add(f64::MAX);
            negative.add(-f64::MAX);
        }
        for sum in [&big, &negative] {
            let mut bytes = Vec::new();
            sum.encode(&mut bytes);
            assert_eq!(ExactSum::decode(&mut bytes.as_slice()).as_ref(), Ok(sum));
        }
        // A crafted top digit of i64::MIN would overflow on negation when read.
        let mut bytes = Vec::new();
        ExactSum::new().encode(&mut bytes);
        let top = bytes.len() - 8;
        bytes[top..].copy_from_slice(&i64::MIN.to_le_bytes());
        assert!(matches!(
            ExactSum::decode(&mut bytes.as_slice()),
            Err(DecodeError::Invalid {
                field: "accumulator digit",
                ..
            })
        ));
    }
}
