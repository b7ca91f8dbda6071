//! Reproducible randomness by construction: a counter-based generator whose output for
//! Monte Carlo sample `i` is a pure function of `(seed, i, stream)`.
//!
//! This module owns the raw random bits and their transformation into uniform and standard
//! normal variates. It must not know what the numbers are used for: which stream drives the
//! pre-simulation, which drives the stochastic run, and how many samples there are is decided
//! by the callers. Because jumping to sample `i` costs O(1), an ensemble gives bit-identical
//! results for 1, 2 or 64 threads and for any split of the samples across machines.
//!
//! Reference: J. K. Salmon, M. A. Moraes, R. O. Dror, D. E. Shaw, "Parallel random numbers:
//! as easy as 1, 2, 3", Proc. SC11 (2011), and the Random123 library (`philox.h`).

use crate::lanes::Lanes;

/// Philox multipliers and Weyl key increments (Random123 `PHILOX_M4x32_0/1`, `PHILOX_W32_0/1`).
const PHILOX_M0: u32 = 0xD251_1F53;
const PHILOX_M1: u32 = 0xCD9E_8D57;
const PHILOX_W0: u32 = 0x9E37_79B9;
const PHILOX_W1: u32 = 0xBB67_AE85;

/// The Philox4x32-10 block function: ten rounds of the Philox S-P network on a 128-bit counter
/// under a 64-bit key (Salmon et al. 2011, §4.2; Random123 `philox4x32_R(10, ctr, key)`).
///
/// Each round multiplies words 0 and 2 by the Philox constants, swaps the halves and mixes in
/// the key; the key is bumped by the Weyl constants between rounds. The output is a bijection
/// of the counter for a fixed key, so distinct counters never collide. Checked against the
/// Random123 known-answer vectors in this module's tests.
pub fn philox4x32_10(counter: [u32; 4], key: [u32; 2]) -> [u32; 4] {
    philox4x32_10_lanes(counter.map(|word| [word]), key).map(|[word]| word)
}

/// [`philox4x32_10`] on L counters at once (word-major: `counter[w][l]` is word w of lane l),
/// in integer arithmetic the compiler vectorizes across lanes.
#[inline(always)]
pub fn philox4x32_10_lanes<const L: usize>(counter: [[u32; L]; 4], key: [u32; 2]) -> [[u32; L]; 4] {
    let out = philox_wide(counter.map(|word| word.map(u64::from)), key);
    out.map(|word| word.map(|w| w as u32))
}

/// The standard normals one `(seed, sample, stream)` holds: 2³² Philox blocks of two. A run
/// that would draw more is refused before it starts (the generators panic rather than repeat).
pub const NORMALS_PER_STREAM: u64 = 1 << 33;

/// The low 32 bits of a `u64`.
const LOW_HALF: u64 = 0xFFFF_FFFF;

/// [`philox4x32_10_lanes`] with each 32-bit word in the low half of a 64-bit lane, the layout
/// in which the vector units multiply 32 × 32 → 64 bits. The high halves are left unspecified
/// (inputs and outputs alike): a round only reads the low half of a word it multiplies, its
/// product's high half is taken by a shift, and an exclusive or keeps the low halves apart from
/// the high ones, so no lane ever needs packing or masking between rounds. The caller keeps the
/// low halves of the result.
#[inline(always)]
fn philox_wide<const L: usize>(counter: [[u64; L]; 4], key: [u32; 2]) -> [[u64; L]; 4] {
    let mut c = counter;
    let mut k = key;
    for round in 0..10 {
        if round > 0 {
            k[0] = k[0].wrapping_add(PHILOX_W0);
            k[1] = k[1].wrapping_add(PHILOX_W1);
        }
        let (k0, k1) = (u64::from(k[0]), u64::from(k[1]));
        let mut next = [[0u64; L]; 4];
        for l in 0..L {
            let p0 = u64::from(PHILOX_M0) * (c[0][l] & LOW_HALF);
            let p1 = u64::from(PHILOX_M1) * (c[2][l] & LOW_HALF);
            next[0][l] = (p1 >> 32) ^ c[1][l] ^ k0;
            next[1][l] = p1;
            next[2][l] = (p0 >> 32) ^ c[3][l] ^ k1;
            next[3][l] = p0;
        }
        c = next;
    }
    c
}

/// 2⁻⁵³: the spacing of the 53-bit uniform grid returned by [`NoiseStream::next_f64`].
const INV_2_POW_53: f64 = 1.0 / (1u64 << 53) as f64;

/// The random numbers of one Monte Carlo sample: Philox4x32-10 keyed by the ensemble `seed`,
/// with the 128-bit counter laid out as `[block, stream, sample_index_lo, sample_index_hi]`.
///
/// * `seed` (the key) selects the ensemble;
/// * `sample_index` (counter words 2–3) selects the sample, so sample `i`'s noise does not
///   depend on how many samples precede it or which thread draws it (O(1) jump);
/// * `stream` (counter word 1) separates independent uses within one sample (for example the
///   15 s pre-simulation of H and the stochastic run) without any seed arithmetic;
/// * `block` (counter word 0) advances as numbers are drawn: 2³² blocks of two `u64` each,
///   i.e. 2³³ normals per `(seed, sample_index, stream)` — at Δ = 5·10⁻⁴ s that is 4·10⁶ s of
///   simulated time.
///
/// # Panics
/// Drawing past the 2³² blocks of one stream panics rather than silently repeating numbers.
#[derive(Debug, Clone)]
pub struct NoiseStream {
    key: [u32; 2],
    counter: [u32; 4],
    /// The two 64-bit words of the current block and how many have been handed out.
    words: [u64; 2],
    used: usize,
    /// Box–Muller yields normals in pairs; the second one is kept for the next call.
    spare_normal: Option<f64>,
    /// False once the last block (word 0 = u32::MAX) has been generated.
    blocks_left: bool,
}

impl NoiseStream {
    /// The stream `stream` of sample `sample_index` in the ensemble keyed by `seed`.
    ///
    /// Costs one array initialisation whatever `sample_index` is; no number is generated until
    /// the first draw.
    pub fn new(seed: u64, sample_index: u64, stream: u32) -> NoiseStream {
        NoiseStream {
            key: [seed as u32, (seed >> 32) as u32],
            counter: [0, stream, sample_index as u32, (sample_index >> 32) as u32],
            words: [0; 2],
            used: 2,
            spare_normal: None,
            blocks_left: true,
        }
    }

    /// Generates the block at the current counter and advances the block word.
    fn refill(&mut self) {
        assert!(
            self.blocks_left,
            "NoiseStream exhausted: all 2^32 blocks of (sample {}, stream {}) were used",
            u64::from(self.counter[2]) | (u64::from(self.counter[3]) << 32),
            self.counter[1]
        );
        let out = philox4x32_10(self.counter, self.key);
        self.words = [
            u64::from(out[0]) | (u64::from(out[1]) << 32),
            u64::from(out[2]) | (u64::from(out[3]) << 32),
        ];
        self.used = 0;
        match self.counter[0].checked_add(1) {
            Some(next) => self.counter[0] = next,
            None => self.blocks_left = false,
        }
    }

    /// The next 64 raw bits: output words `2j` (low half) and `2j+1` (high half) of the
    /// current Philox block.
    pub fn next_u64(&mut self) -> u64 {
        if self.used == 2 {
            self.refill();
        }
        let word = self.words[self.used];
        self.used += 1;
        word
    }

    /// A uniform variate on the open interval (0, 1): the top 53 bits of [`Self::next_u64`]
    /// placed at the centre of their 2⁻⁵³-wide cell, `(⌊u/2¹¹⌋ + ½)·2⁻⁵³`.
    ///
    /// Never returns 0 (so `ln u` is finite in Box–Muller) nor 1, and is symmetric about ½.
    pub fn next_f64(&mut self) -> f64 {
        open_unit(self.next_u64())
    }

    /// A standard normal variate N(0, 1) by the Box–Muller transform of one Philox block
    /// ([`box_muller`]): the first call of a pair returns z₁ = r cos φ and keeps z₂ = r sin φ
    /// for the second, so each pair of calls consumes exactly one block.
    pub fn next_normal(&mut self) -> f64 {
        if let Some(z) = self.spare_normal.take() {
            return z;
        }
        let first = self.next_u64();
        let second = self.next_u64();
        let (cos, sin) = box_muller::<1>([first], [second]);
        self.spare_normal = Some(sin.get());
        cos.get()
    }
}

/// The uniform on the open interval (0, 1) of 64 raw bits: the top 53 bits placed at the
/// centre of their 2⁻⁵³-wide cell, `(⌊u/2¹¹⌋ + ½)·2⁻⁵³`. Never 0 (so ln u is finite in
/// Box–Muller) nor 1, and symmetric about ½.
#[inline(always)]
fn open_unit(bits: u64) -> f64 {
    ((bits >> 11) as f64 + 0.5) * INV_2_POW_53
}

/// Two standard normals per lane by the Box–Muller transform (G. E. P. Box, M. E. Muller,
/// Ann. Math. Stat. 29(2), 1958): with u₁, u₂ the open uniforms of `first` and `second`,
/// r = √(−2 ln u₁), φ = 2π u₂, it returns (r cos φ, r sin φ).
///
/// ln, sin and cos come from [`crate::lanes`], not the platform's math library, so the normals
/// of a (seed, sample, stream) are the same on every machine, and lane l of an L-wide call is the
/// one-lane result.
#[inline(always)]
pub fn box_muller<const L: usize>(first: [u64; L], second: [u64; L]) -> (Lanes<L>, Lanes<L>) {
    let mut u1 = [0.0; L];
    let mut u2 = [0.0; L];
    for l in 0..L {
        u1[l] = open_unit(first[l]);
        u2[l] = open_unit(second[l]);
    }
    let (u1, u2) = (Lanes(u1), Lanes(u2));
    let r = (u1.ln() * -2.0).sqrt();
    let (sin, cos) = u2.sin_cos_turns();
    (r * cos, r * sin)
}

/// The Wiener streams of L samples drawn in lock-step: lane l yields exactly the normals of
/// `NoiseStream::new(seed, sample_indices[l], stream)`, a whole Philox block per lane every
/// second draw.
#[derive(Debug, Clone)]
pub struct LaneNoise<const L: usize> {
    key: [u32; 2],
    /// The Philox counters, one 32-bit word in each `u64` (see [`philox_wide`]).
    counter: [[u64; L]; 4],
    spare: Option<Lanes<L>>,
    blocks_left: bool,
}

impl<const L: usize> LaneNoise<L> {
    /// The stream `stream` of each sample in `sample_indices`, in the ensemble keyed by `seed`.
    pub fn new(seed: u64, sample_indices: [u64; L], stream: u32) -> LaneNoise<L> {
        LaneNoise {
            key: [seed as u32, (seed >> 32) as u32],
            counter: [
                [0; L],
                [u64::from(stream); L],
                sample_indices.map(|i| i & LOW_HALF),
                sample_indices.map(|i| i >> 32),
            ],
            spare: None,
            blocks_left: true,
        }
    }

    /// One standard normal per lane.
    ///
    /// # Panics
    /// After 2³³ draws, like [`NoiseStream`].
    #[inline(always)]
    pub fn next_normal(&mut self) -> Lanes<L> {
        if let Some(z) = self.spare.take() {
            return z;
        }
        assert!(
            self.blocks_left,
            "LaneNoise exhausted: all 2^32 blocks of stream {} were used",
            self.counter[1][0]
        );
        let out = philox_wide(self.counter, self.key);
        let mut first = [0u64; L];
        let mut second = [0u64; L];
        for l in 0..L {
            first[l] = (out[0][l] & LOW_HALF) | (out[1][l] << 32);
            second[l] = (out[2][l] & LOW_HALF) | (out[3][l] << 32);
        }
        let block = self.counter[0][0];
        if block < LOW_HALF {
            self.counter[0] = [block + 1; L];
        } else {
            self.blocks_left = false;
        }
        let (cos, sin) = box_muller(first, second);
        self.spare = Some(sin);
        cos
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Random123 `kat_vectors`, lines `philox4x32 10 …` (counter, key, expected output).
    #[test]
    fn philox_matches_random123_known_answers() {
        let cases: [([u32; 4], [u32; 2], [u32; 4]); 3] = [
            (
                [0, 0, 0, 0],
                [0, 0],
                [0x6627e8d5, 0xe169c58d, 0xbc57ac4c, 0x9b00dbd8],
            ),
            (
                [u32::MAX; 4],
                [u32::MAX; 2],
                [0x408f276d, 0x41c83b0e, 0xa20bc7c6, 0x6d5451fd],
            ),
            (
                [0x243f6a88, 0x85a308d3, 0x13198a2e, 0x03707344],
                [0xa4093822, 0x299f31d0],
                [0xd16cfe09, 0x94fdcceb, 0x5001e420, 0x24126ea1],
            ),
        ];
        for (counter, key, expected) in cases {
            assert_eq!(
                philox4x32_10(counter, key),
                expected,
                "counter {counter:08x?}"
            );
        }
    }

    /// The counter layout, checked against an independent Python implementation of
    /// Philox4x32-10 (seed 42 → key [42, 0]; sample 7, stream 1 → counter [block, 1, 7, 0]).
    #[test]
    fn stream_words_follow_documented_counter_layout() {
        let mut s = NoiseStream::new(42, 7, 1);
        assert_eq!(s.next_u64(), 0xa7f156b9_ffad12c7);
        assert_eq!(s.next_u64(), 0x9d2facd9_f7ca9584);
        assert_eq!(s.next_u64(), 0xeb759a92_0655bf9d);
    }

    fn normals(seed: u64, sample: u64, stream: u32, n: usize) -> Vec<f64> {
        let mut s = NoiseStream::new(seed, sample, stream);
        (0..n).map(|_| s.next_normal()).collect()
    }

    #[test]
    fn normal_moments_are_within_statistical_bands() {
        let n = 1_000_000;
        let z = normals(20_240_601, 0, 0, n);
        let nf = n as f64;
        let mean = z.iter().sum::<f64>() / nf;
        let m = |p: i32| z.iter().map(|x| (x - mean).powi(p)).sum::<f64>() / nf;
        let (var, skew, kurt) = (m(2), m(3) / m(2).powf(1.5), m(4) / (m(2) * m(2)));
        // Standard errors of the sample moments of N(0,1): 1/√n, √(2/n), √(6/n), √(24/n);
        // the bands are 4 standard errors.
        assert!(mean.abs() < 4.0 / nf.sqrt(), "mean {mean}");
        assert!(
            (var - 1.0).abs() < 4.0 * (2.0 / nf).sqrt(),
            "variance {var}"
        );
        assert!(skew.abs() < 4.0 * (6.0 / nf).sqrt(), "skewness {skew}");
        assert!(
            (kurt - 3.0).abs() < 4.0 * (24.0 / nf).sqrt(),
            "kurtosis {kurt}"
        );
    }

    /// Φ(x) = ½ erfc(−x/√2), with erfc from the Chebyshev fit `erfcc` of Numerical Recipes in C
    /// (2nd ed., §6.2; fractional error < 1.2·10⁻⁷, far below the KS critical value used here).
    fn std_normal_cdf(x: f64) -> f64 {
        let z = (x / std::f64::consts::SQRT_2).abs();
        let t = 1.0 / (1.0 + 0.5 * z);
        let poly = -z * z - 1.265_512_23
            + t * (1.000_023_68
                + t * (0.374_091_96
                    + t * (0.096_784_18
                        + t * (-0.186_288_06
                            + t * (0.278_868_07
                                + t * (-1.135_203_98
                                    + t * (1.488_515_87
                                        + t * (-0.822_152_23 + t * 0.170_872_77))))))));
        let erfc = t * poly.exp();
        if x >= 0.0 {
            1.0 - 0.5 * erfc
        } else {
            0.5 * erfc
        }
    }

    #[test]
    fn normals_pass_kolmogorov_smirnov_against_phi() {
        let n = 200_000;
        let mut z = normals(7, 3, 2, n);
        z.sort_by(f64::total_cmp);
        let nf = n as f64;
        let d = z
            .iter()
            .enumerate()
            .map(|(k, &x)| {
                let f = std_normal_cdf(x);
                (f - k as f64 / nf).abs().max((k as f64 + 1.0) / nf - f)
            })
            .fold(0.0, f64::max);
        // Asymptotic KS critical value at the 1 % level: 1.628 / √n.
        assert!(d < 1.628 / nf.sqrt(), "KS statistic {d}");
    }

    fn correlation(a: &[f64], b: &[f64]) -> f64 {
        let n = a.len() as f64;
        let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
        let cov: f64 = a.iter().zip(b).map(|(x, y)| (x - ma) * (y - mb)).sum();
        let va: f64 = a.iter().map(|x| (x - ma).powi(2)).sum();
        let vb: f64 = b.iter().map(|y| (y - mb).powi(2)).sum();
        cov / (va * vb).sqrt()
    }

    #[test]
    fn different_seed_sample_or_stream_gives_uncorrelated_noise() {
        let n = 100_000;
        let base = normals(11, 5, 0, n);
        // Neighbours in every coordinate of the (seed, sample, stream) triple, including a
        // sample index that differs only in the high counter word.
        let others = [
            normals(12, 5, 0, n),
            normals(11, 6, 0, n),
            normals(11, 5, 1, n),
            normals(11, 5 + (1 << 32), 0, n),
        ];
        for other in &others {
            assert_ne!(&base[..4], &other[..4]);
            let r = correlation(&base, other);
            // Under independence r ~ N(0, 1/n): 4 standard errors.
            assert!(r.abs() < 4.0 / (n as f64).sqrt(), "correlation {r}");
        }
        let lagged = correlation(&base[1..], &base[..n - 1]);
        assert!(
            lagged.abs() < 4.0 / (n as f64).sqrt(),
            "lag-1 correlation {lagged}"
        );
    }

    #[test]
    fn lane_noise_draws_each_lane_s_own_stream() {
        let indices = [0, 1, 7, 1 << 32, 5, 123_456_789_012, 2, 3];
        let mut lanes = LaneNoise::new(77, indices, 4);
        let mut scalar: Vec<NoiseStream> = indices
            .iter()
            .map(|&i| NoiseStream::new(77, i, 4))
            .collect();
        for _ in 0..1001 {
            let z = lanes.next_normal();
            for (l, stream) in scalar.iter_mut().enumerate() {
                assert_eq!(z.0[l], stream.next_normal());
            }
        }
    }

    #[test]
    fn box_muller_uses_the_platform_independent_functions_accurately() {
        // Against the math library's ln, sin and cos: the same normals to a few ulp.
        let mut s = NoiseStream::new(5, 6, 7);
        for _ in 0..10_000 {
            let (a, b) = (s.next_u64(), s.next_u64());
            let (cos, sin) = box_muller::<1>([a], [b]);
            let r = (-2.0 * open_unit(a).ln()).sqrt();
            let (rs, rc) = (std::f64::consts::TAU * open_unit(b)).sin_cos();
            assert!((cos.get() - r * rc).abs() <= 1e-14 * r.max(1.0));
            assert!((sin.get() - r * rs).abs() <= 1e-14 * r.max(1.0));
        }
    }

    #[test]
    fn same_triple_reproduces_exactly_and_uniforms_are_open() {
        let a = normals(99, 123_456_789_012, 3, 1000);
        let b = normals(99, 123_456_789_012, 3, 1000);
        assert_eq!(a, b);
        let mut s = NoiseStream::new(1, 2, 3);
        let u: Vec<f64> = (0..10_000).map(|_| s.next_f64()).collect();
        assert!(u.iter().all(|&x| x > 0.0 && x < 1.0));
    }
}
