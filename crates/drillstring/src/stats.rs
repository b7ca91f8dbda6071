//! Statistics of simulated responses: stick-slip indicators, spectra, quantiles, ECDFs and
//! streaming moments.
//!
//! This module owns the reductions applied to time histories and ensembles. It does no I/O and
//! knows nothing about how the samples were produced. Conventions follow the tools readers
//! compare against: spectra match `scipy.signal.welch` / `scipy.signal.spectrogram` defaults and
//! quantiles match `numpy.quantile` (R-7, `method='linear'`).

use rayon::prelude::*;
use std::cmp::Ordering;
use std::sync::Arc;

use realfft::num_complex::Complex;
use realfft::{RealFftPlanner, RealToComplex};

/// Stick-slip severity, Eq. (3.44): `(max ω_bit − min ω_bit) / (2 Ω) · 100`, in percent.
///
/// `bit_speed` is the bit angular speed history (rad/s) and `top_speed` the imposed rotary-table
/// speed Ω (rad/s). A value of 100 % means the bit oscillates between rest and twice the
/// table speed, the classic full stick-slip cycle. The input is assumed free of NaN; an empty
/// history gives NaN.
pub fn stick_slip_severity(bit_speed: &[f64], top_speed: f64) -> f64 {
    if bit_speed.is_empty() {
        return f64::NAN;
    }
    let (min, max) = bit_speed
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &w| {
            (lo.min(w), hi.max(w))
        });
    (max - min) / (2.0 * top_speed) * 100.0
}

/// A one-sided power spectral density.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Psd {
    /// Bin frequencies in Hz, from 0 up to the Nyquist frequency, uniformly spaced.
    pub frequency_hz: Vec<f64>,
    /// Power per Hz at each frequency, in (unit of the signal)²/Hz.
    pub power: Vec<f64>,
}

/// Computes the one-sided density spectrum of fixed-length segments with a periodic Hann window.
///
/// Plans the FFT and sizes every buffer once, so the per-segment work allocates nothing; a
/// clone shares the plan.
#[derive(Clone)]
struct SegmentSpectrum {
    fft: Arc<dyn RealToComplex<f64>>,
    window: Vec<f64>,
    input: Vec<f64>,
    output: Vec<Complex<f64>>,
    scratch: Vec<Complex<f64>>,
    /// Turns |X_k|² into a density: `1 / (fs Σ w²)` (scipy's `scaling='density'`).
    scale: f64,
}

impl SegmentSpectrum {
    fn new(segment_len: usize, sample_rate_hz: f64) -> Self {
        let fft = RealFftPlanner::<f64>::new().plan_fft_forward(segment_len);
        // Periodic (DFT-even) Hann, as scipy's get_window('hann', n) returns for spectral work.
        let window: Vec<f64> = (0..segment_len)
            .map(|k| 0.5 - 0.5 * (2.0 * std::f64::consts::PI * k as f64 / segment_len as f64).cos())
            .collect();
        let window_energy: f64 = window.iter().map(|w| w * w).sum();
        Self {
            input: fft.make_input_vec(),
            output: fft.make_output_vec(),
            scratch: fft.make_scratch_vec(),
            scale: 1.0 / (sample_rate_hz * window_energy),
            fft,
            window,
        }
    }

    fn bin_count(&self) -> usize {
        self.output.len()
    }

    /// Adds the density spectrum of `segment` (length = segment length) to `acc_inplace`.
    fn accumulate_inplace(&mut self, segment: &[f64], acc_inplace: &mut [f64]) {
        let n = self.window.len();
        let mean = segment.iter().sum::<f64>() / n as f64;
        for ((dst, &x), &w) in self.input.iter_mut().zip(segment).zip(&self.window) {
            *dst = (x - mean) * w;
        }
        self.fft
            .process_with_scratch(&mut self.input, &mut self.output, &mut self.scratch)
            .expect("FFT buffers are created by the plan itself, so their lengths match");
        let last = self.output.len() - 1;
        let has_nyquist = n.is_multiple_of(2);
        for (k, (dst, c)) in acc_inplace.iter_mut().zip(&self.output).enumerate() {
            // One-sided: fold negative frequencies onto positive ones, except the bins that
            // have no mirror image (DC, and Nyquist for even lengths).
            let fold = if k == 0 || (k == last && has_nyquist) {
                1.0
            } else {
                2.0
            };
            *dst += fold * self.scale * c.norm_sqr();
        }
    }

    fn frequencies(&self, sample_rate_hz: f64) -> Vec<f64> {
        let n = self.window.len() as f64;
        (0..self.bin_count())
            .map(|k| k as f64 * sample_rate_hz / n)
            .collect()
    }
}

/// The segment length actually used: the requested one, or the whole (even-truncated) signal
/// when the signal is shorter, as scipy does. `None` when no spectrum can be formed.
fn effective_segment_len(signal_len: usize, segment_len: usize) -> Option<usize> {
    let len = if signal_len < segment_len {
        signal_len - signal_len % 2
    } else {
        segment_len
    };
    (len >= 2).then_some(len)
}

/// Welch's averaged-periodogram estimate of the one-sided power spectral density.
///
/// Matches `scipy.signal.welch(x, fs, window='hann', nperseg=segment_len)` with its defaults:
/// periodic Hann window, 50 % overlap (`noverlap = segment_len / 2`), the mean removed from
/// each segment (`detrend='constant'`), `scaling='density'` and a plain mean over segments.
/// `sample_rate_hz` is in Hz and the result is in (unit of `x`)²/Hz, so that Σ power·Δf is the
/// variance of `x`. If `x` is shorter than `segment_len`, one segment of `x.len()` samples
/// (rounded down to even) is used. Fewer than two samples give an empty [`Psd`].
///
/// Reference: P. D. Welch, "The use of fast Fourier transform for the estimation of power
/// spectra", IEEE Trans. Audio Electroacoust. 15(2), 1967.
pub fn welch_psd(x: &[f64], sample_rate_hz: f64, segment_len: usize) -> Psd {
    Welch::new(x.len(), sample_rate_hz, segment_len).psd(x)
}

/// [`welch_psd`] for many signals of one length: the FFT is planned and the window built once
/// and shared (planning computes the transform's twiddle factors, which for the short signals
/// of an ensemble costs as much as the transforms), with the same numbers.
#[derive(Clone)]
pub struct Welch {
    sample_rate_hz: f64,
    segment_len: usize,
    /// The spectrum of the segments of a signal of the length this was made for (`None` when
    /// that length gives no spectrum).
    planned: Option<SegmentSpectrum>,
}

impl Welch {
    /// The estimate for signals of `signal_len` samples at `sample_rate_hz` (Hz) in segments
    /// of `segment_len`, as [`welch_psd`].
    pub fn new(signal_len: usize, sample_rate_hz: f64, segment_len: usize) -> Welch {
        Welch {
            sample_rate_hz,
            segment_len,
            planned: effective_segment_len(signal_len, segment_len)
                .map(|n| SegmentSpectrum::new(n, sample_rate_hz)),
        }
    }

    /// [`welch_psd`] of `x`, with the shared plan when `x` has the planned length.
    pub fn psd(&self, x: &[f64]) -> Psd {
        let Some(n) = effective_segment_len(x.len(), self.segment_len) else {
            return Psd::default();
        };
        let mut spectrum = match &self.planned {
            Some(planned) if planned.window.len() == n => planned.clone(),
            _ => SegmentSpectrum::new(n, self.sample_rate_hz),
        };
        welch_with(&mut spectrum, x, self.sample_rate_hz)
    }
}

/// Welch's average over the segments of `x` of `spectrum`'s length.
fn welch_with(spectrum: &mut SegmentSpectrum, x: &[f64], sample_rate_hz: f64) -> Psd {
    let n = spectrum.window.len();
    let step = n - n / 2;
    let mut power = vec![0.0; spectrum.bin_count()];
    let mut segments = 0usize;
    for start in (0..=x.len() - n).step_by(step) {
        spectrum.accumulate_inplace(&x[start..start + n], &mut power);
        segments += 1;
    }
    for p in &mut power {
        *p /= segments as f64;
    }
    Psd {
        frequency_hz: spectrum.frequencies(sample_rate_hz),
        power,
    }
}

/// Frequency (Hz) of the spectral peak at or above `min_hz`.
///
/// The largest bin is refined by fitting a parabola through the logarithm of its power and its
/// two neighbours (a Gaussian fit to the peak), which locates a Hann-windowed tone to a small
/// fraction of a bin. `min_hz` lets callers skip the DC region. Returns NaN if no bin lies at
/// or above `min_hz`; at the ends of the spectrum or next to zero power the bin frequency is
/// returned unrefined.
pub fn dominant_frequency(psd: &Psd, min_hz: f64) -> f64 {
    let candidates = psd
        .frequency_hz
        .iter()
        .zip(&psd.power)
        .enumerate()
        .filter(|(_, (f, _))| **f >= min_hz);
    let Some((peak, _)) = candidates.max_by(|(_, (_, a)), (_, (_, b))| a.total_cmp(b)) else {
        return f64::NAN;
    };
    let f_peak = psd.frequency_hz[peak];
    if peak == 0 || peak + 1 >= psd.power.len().min(psd.frequency_hz.len()) {
        return f_peak;
    }
    let (a, b, c) = (psd.power[peak - 1], psd.power[peak], psd.power[peak + 1]);
    if a <= 0.0 || b <= 0.0 || c <= 0.0 {
        return f_peak;
    }
    let (la, lb, lc) = (a.ln(), b.ln(), c.ln());
    let curvature = la - 2.0 * lb + lc;
    if curvature >= 0.0 {
        return f_peak;
    }
    let offset_bins = 0.5 * (la - lc) / curvature;
    let bin_width = psd.frequency_hz[peak + 1] - f_peak;
    f_peak + offset_bins * bin_width
}

/// Quantile `p` ∈ [0, 1] of already sorted (ascending) values, by the R-7 definition.
///
/// R-7 (Hyndman & Fan 1996, definition 7) is numpy's default (`np.quantile(..., method='linear')`)
/// and Excel's `PERCENTILE.INC`: with `h = (n − 1) p`, the result interpolates linearly between
/// the order statistics `x[⌊h⌋]` and `x[⌊h⌋ + 1]` (0-based). Returns NaN for an empty slice or
/// a `p` outside [0, 1] (including NaN). The caller guarantees the order; see [`quantile`].
///
/// Reference: R. J. Hyndman, Y. Fan, "Sample quantiles in statistical packages",
/// The American Statistician 50(4), 1996.
pub fn quantile_sorted(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() || !(0.0..=1.0).contains(&p) {
        return f64::NAN;
    }
    let h = (sorted.len() - 1) as f64 * p;
    let lo = h.floor() as usize;
    let frac = h - lo as f64;
    match sorted.get(lo + 1) {
        Some(&hi) if frac > 0.0 => sorted[lo] + frac * (hi - sorted[lo]),
        _ => sorted[lo],
    }
}

/// Quantile `p` ∈ [0, 1] of unsorted values by the R-7 definition (numpy's default); see
/// [`quantile_sorted`].
///
/// Sorts a copy with [`f64::total_cmp`], so NaNs sort to the ends instead of corrupting the order.
/// To take several quantiles of one data set, sort once and call [`quantile_sorted`].
pub fn quantile(values: &[f64], p: f64) -> f64 {
    quantile_sorted(&sorted_copy(values), p)
}

/// Quantile `p` ∈ [0, 1] by the R-7 definition, found by selection instead of a full sort: the
/// same value as [`quantile_sorted`] on the sorted values (order statistics do not depend on
/// how they are found), in O(n). Reorders `values`; NaNs order as [`f64::total_cmp`] puts them.
pub fn quantile_select(values: &mut [f64], p: f64) -> f64 {
    select_r7(values, p, f64::total_cmp, |v| v)
}

/// [`quantile_select`] of `f32` values (the kept traces): the same value as on the values
/// widened to `f64`. The selection runs on integer keys in the order of [`f32::total_cmp`],
/// written to `keys` (scratch, reused between calls): 2.5 times fewer instructions than comparing
/// floats by total order.
pub fn quantile_select_f32(values: &[f32], p: f64, keys: &mut Vec<i32>) -> f64 {
    // The bits as a signed integer with the magnitude bits of negative values flipped, ordered
    // as f32::total_cmp orders the values; the map is its own inverse.
    let key = |bits: i32| bits ^ ((((bits >> 31) as u32) >> 1) as i32);
    keys.clear();
    keys.extend(values.iter().map(|v| key(v.to_bits() as i32)));
    select_r7(keys, p, Ord::cmp, |k| {
        f64::from(f32::from_bits(key(k) as u32))
    })
}

/// The R-7 quantile `p` of `values` in the order `compare`, as `f64` by `value`.
fn select_r7<T: Copy>(
    values: &mut [T],
    p: f64,
    compare: impl Fn(&T, &T) -> std::cmp::Ordering + Copy,
    value: impl Fn(T) -> f64,
) -> f64 {
    if values.is_empty() || !(0.0..=1.0).contains(&p) {
        return f64::NAN;
    }
    let h = (values.len() - 1) as f64 * p;
    let lo = h.floor() as usize;
    let frac = h - lo as f64;
    if frac == 0.0 {
        return value(*values.select_nth_unstable_by(lo, compare).1);
    }
    // Order statistics lo and lo + 1 (frac > 0 puts lo + 1 in range): select the one whose far
    // side is the shorter and take the other as the extreme of that side.
    let (low, high) = if lo < values.len() - lo - 1 {
        let (lower, &mut high, _) = values.select_nth_unstable_by(lo + 1, compare);
        (lower.iter().copied().max_by(compare).unwrap_or(high), high)
    } else {
        let (_, &mut low, upper) = values.select_nth_unstable_by(lo, compare);
        (low, upper.iter().copied().min_by(compare).unwrap_or(low))
    };
    let (low, high) = (value(low), value(high));
    low + frac * (high - low)
}

fn sorted_copy(values: &[f64]) -> Vec<f64> {
    let mut sorted = values.to_vec();
    sorted.sort_unstable_by(f64::total_cmp);
    sorted
}

/// Empirical cumulative distribution function `F(x) = #{x_i ≤ x} / n` of a sample.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Ecdf {
    sorted: Vec<f64>,
}

impl Ecdf {
    /// Builds the ECDF of `values` (any order; sorted internally with [`f64::total_cmp`]).
    pub fn new(values: &[f64]) -> Ecdf {
        Ecdf {
            sorted: sorted_copy(values),
        }
    }

    /// The step points for plotting: the sorted sample `x_i` and `F_i = i / n`, i = 1..=n.
    ///
    /// Tied values appear once per occurrence, so the last of a tied run carries its full height.
    pub fn points(&self) -> (Vec<f64>, Vec<f64>) {
        let n = self.sorted.len() as f64;
        let heights = (1..=self.sorted.len()).map(|i| i as f64 / n).collect();
        (self.sorted.clone(), heights)
    }

    /// `F(x)`: the fraction of the sample that is ≤ `x`, in [0, 1]; NaN for an empty sample.
    pub fn eval(&self, x: f64) -> f64 {
        if self.sorted.is_empty() {
            return f64::NAN;
        }
        let at_or_below = self
            .sorted
            .partition_point(|v| v.total_cmp(&x) != Ordering::Greater);
        at_or_below as f64 / self.sorted.len() as f64
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.sorted.len()
    }

    /// True if the sample is empty.
    pub fn is_empty(&self) -> bool {
        self.sorted.is_empty()
    }
}

/// Streaming count, mean, sum of squared deviations (M2), minimum and maximum of a sample.
///
/// Updated one value at a time with Welford's algorithm and combined across threads or
/// machines with the parallel formula of Chan, Golub & LeVeque, so an ensemble can be reduced
/// in any split without keeping the samples. Merging in a fixed order gives bit-identical
/// results regardless of scheduling.
///
/// References: B. P. Welford, Technometrics 4(3), 1962; T. F. Chan, G. H. Golub,
/// R. J. LeVeque, "Updating formulae and a pairwise algorithm for computing sample
/// variances", Stanford CS report STAN-CS-79-773, 1979.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Moments {
    count: u64,
    mean: f64,
    m2: f64,
    min: f64,
    max: f64,
}

impl Default for Moments {
    fn default() -> Self {
        Self::new()
    }
}

impl Moments {
    /// An empty accumulator.
    pub fn new() -> Moments {
        Moments {
            count: 0,
            mean: 0.0,
            m2: 0.0,
            min: f64::INFINITY,
            max: f64::NEG_INFINITY,
        }
    }

    /// Accumulates every value of a slice.
    pub fn from_slice(values: &[f64]) -> Moments {
        let mut m = Moments::new();
        for &x in values {
            m.push(x);
        }
        m
    }

    /// Adds one observation (Welford's update).
    pub fn push(&mut self, x: f64) {
        self.count += 1;
        let delta = x - self.mean;
        self.mean += delta / self.count as f64;
        self.m2 += delta * (x - self.mean);
        self.min = self.min.min(x);
        self.max = self.max.max(x);
    }

    /// Combines another accumulator into this one (Chan et al. parallel formula), as if all of
    /// its observations had been pushed here.
    pub fn merge(&mut self, other: &Moments) {
        if other.count == 0 {
            return;
        }
        if self.count == 0 {
            *self = *other;
            return;
        }
        let (na, nb) = (self.count as f64, other.count as f64);
        let n = na + nb;
        let delta = other.mean - self.mean;
        self.mean += delta * nb / n;
        self.m2 += other.m2 + delta * delta * na * nb / n;
        self.count += other.count;
        self.min = self.min.min(other.min);
        self.max = self.max.max(other.max);
    }

    /// Number of observations.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// Sample mean; NaN when empty.
    pub fn mean(&self) -> f64 {
        if self.count == 0 { f64::NAN } else { self.mean }
    }

    /// Unbiased sample variance `M2 / (n − 1)`; NaN for fewer than two observations.
    pub fn variance(&self) -> f64 {
        if self.count < 2 {
            f64::NAN
        } else {
            self.m2 / (self.count - 1) as f64
        }
    }

    /// Sample standard deviation, the square root of [`Moments::variance`].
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
}

/// A short-time power spectral density: one one-sided density spectrum per time slice.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Spectrogram {
    /// Centre time of each segment in s, measured from the first sample.
    pub time_s: Vec<f64>,
    /// Bin frequencies in Hz, from 0 to the Nyquist frequency.
    pub frequency_hz: Vec<f64>,
    /// Power per Hz, indexed `[time][frequency]`, in (unit of the signal)²/Hz.
    pub power: Vec<Vec<f64>>,
}

/// Short-time Fourier power spectrum of `x`, one segment every `hop` samples.
///
/// Each segment of `segment_len` samples has its mean removed, a periodic Hann window applied
/// and is scaled as a one-sided density, like `scipy.signal.spectrogram(x, fs, window='hann',
/// nperseg=segment_len, noverlap=segment_len - hop, mode='psd')`. Times are segment centres
/// in s. A signal shorter than `segment_len` gives one segment of `x.len()` samples (rounded
/// down to even); fewer than two samples or `hop == 0` give an empty [`Spectrogram`].
pub fn spectrogram(x: &[f64], sample_rate_hz: f64, segment_len: usize, hop: usize) -> Spectrogram {
    let Some(n) = effective_segment_len(x.len(), segment_len) else {
        return Spectrogram::default();
    };
    if hop == 0 {
        return Spectrogram::default();
    }
    let mut spectrum = SegmentSpectrum::new(n, sample_rate_hz);
    let mut time_s = Vec::new();
    let mut power = Vec::new();
    for start in (0..=x.len() - n).step_by(hop) {
        let mut slice = vec![0.0; spectrum.bin_count()];
        spectrum.accumulate_inplace(&x[start..start + n], &mut slice);
        power.push(slice);
        time_s.push((start as f64 + n as f64 / 2.0) / sample_rate_hz);
    }
    Spectrogram {
        time_s,
        frequency_hz: spectrum.frequencies(sample_rate_hz),
        power,
    }
}

/// Mean rate of penetration in m/h: `(u_end − u_start) / (t_end − t_start) · 3600`.
///
/// `t_s` are times in s and `bit_axial_displacement_m` the bit's axial displacement in m
/// (positive downhole). Returns NaN if the slices differ in length, hold fewer than two
/// samples, or span no time.
pub fn mean_rate_of_penetration_m_per_h(t_s: &[f64], bit_axial_displacement_m: &[f64]) -> f64 {
    let (Some(t0), Some(t1), Some(u0), Some(u1)) = (
        t_s.first(),
        t_s.last(),
        bit_axial_displacement_m.first(),
        bit_axial_displacement_m.last(),
    ) else {
        return f64::NAN;
    };
    let span = t1 - t0;
    if t_s.len() != bit_axial_displacement_m.len() || t_s.len() < 2 || span == 0.0 {
        return f64::NAN;
    }
    (u1 - u0) / span * 3600.0
}

/// Fraction in [0, 1] of samples strictly below `threshold`; NaN for an empty slice.
///
/// Applied to the bit speed with a small threshold it gives the fraction of time the bit is
/// stuck (for uniformly sampled histories).
pub fn fraction_below(x: &[f64], threshold: f64) -> f64 {
    if x.is_empty() {
        return f64::NAN;
    }
    x.iter().filter(|&&v| v < threshold).count() as f64 / x.len() as f64
}

/// Mean of the finite values of `x` (a time average of a signal with gaps); NaN when there are
/// none.
pub fn finite_mean(x: &[f64]) -> f64 {
    let (sum, n) = x
        .iter()
        .filter(|v| v.is_finite())
        .fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    if n == 0 { f64::NAN } else { sum / n as f64 }
}

/// Segment of a spectrogram of a slowly varying signal next to stick-slip (the cutting
/// coefficient A4 of Figs 4.14 and 4.18), s: 0.05 Hz resolution, enough to place stick-slip
/// (about 0.17 Hz) and its harmonics.
pub const STICK_SLIP_SPECTROGRAM_SEGMENT_S: f64 = 20.0;
/// Hop between the segments of [`stick_slip_spectrogram`], s.
pub const STICK_SLIP_SPECTROGRAM_HOP_S: f64 = 1.0;

/// The spectrogram of Figs 4.14/4.18: [`spectrogram`] of `x` (sampled at `sample_rate_hz`)
/// with segments of [`STICK_SLIP_SPECTROGRAM_SEGMENT_S`] every [`STICK_SLIP_SPECTROGRAM_HOP_S`].
pub fn stick_slip_spectrogram(x: &[f64], sample_rate_hz: f64) -> Spectrogram {
    let segment = ((STICK_SLIP_SPECTROGRAM_SEGMENT_S * sample_rate_hz).round() as usize).max(2);
    let hop = ((STICK_SLIP_SPECTROGRAM_HOP_S * sample_rate_hz).round() as usize).max(1);
    spectrogram(x, sample_rate_hz, segment, hop)
}

/// Quantiles of y in equal-width bins of x.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BinnedQuantiles {
    /// Bin centres, in the unit of x.
    pub centre: Vec<f64>,
    /// Number of (x, y) pairs in each bin.
    pub count: Vec<usize>,
    /// `quantiles[j][k]`: the `probabilities[j]` quantile of the y of bin k; NaN in a bin
    /// with fewer values than the minimum asked for.
    pub quantiles: Vec<Vec<f64>>,
}

/// Quantiles of y in `bins` equal-width bins spanning the x range of the pairs of every
/// source (`pairs(source)`); pairs with a non-finite value are skipped, bins with fewer than
/// `min_per_bin` values get NaN. Empty when the pairs span no x range.
///
/// An ensemble pools millions of pairs, so they are never gathered: the sources are read three
/// times, each pass in parallel over them. The first finds the x and y ranges, the second counts
/// each x bin's values in [`Y_CELLS`] equal y cells, which tells in which cell each wanted order
/// statistic lies, and the third gathers only the values of those cells, where the order
/// statistics are selected. The cells order the values as y does, so the quantiles are exactly
/// those of sorting each bin, whatever order the pairs come in.
pub fn binned_quantiles<S: Sync, I: Iterator<Item = (f64, f64)>>(
    sources: &[S],
    pairs: impl Fn(&S) -> I + Sync,
    bins: usize,
    min_per_bin: usize,
    probabilities: &[f64],
) -> BinnedQuantiles {
    // A few chunks per thread: each pass's accumulator is made once per chunk.
    let chunk = sources
        .len()
        .div_ceil(4 * rayon::current_num_threads())
        .max(1);
    let finite = |source: &S| pairs(source).filter(|(x, y)| x.is_finite() && y.is_finite());
    let empty = [
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    ];
    let [x_lo, x_hi, y_lo, y_hi] = sources
        .par_chunks(chunk)
        .map(|c| {
            c.iter()
                .flat_map(finite)
                .fold(empty, |[a, b, c, d], (x, y)| {
                    [a.min(x), b.max(x), c.min(y), d.max(y)]
                })
        })
        .reduce(
            || empty,
            |[a, b, c, d], [e, f, g, h]| [a.min(e), b.max(f), c.min(g), d.max(h)],
        );
    if bins == 0 || x_hi <= x_lo {
        return BinnedQuantiles::default();
    }
    let x_width = (x_hi - x_lo) / bins as f64;
    let bin = |x: f64| (((x - x_lo) / x_width) as usize).min(bins - 1);
    let y_width = (y_hi - y_lo) / Y_CELLS as f64;
    // Monotone in y (and 0 for every y when all y are equal), so cells keep the order of y.
    let cell = |y: f64| {
        if y_width > 0.0 {
            (((y - y_lo) / y_width) as usize).min(Y_CELLS - 1)
        } else {
            0
        }
    };
    let histogram = sources
        .par_chunks(chunk)
        .map(|c| {
            let mut h = vec![0usize; bins * Y_CELLS];
            for (x, y) in c.iter().flat_map(finite) {
                h[bin(x) * Y_CELLS + cell(y)] += 1;
            }
            h
        })
        .reduce_with(|mut a, b| {
            a.iter_mut().zip(b).for_each(|(a, b)| *a += b);
            a
        })
        .unwrap_or_default();
    let count: Vec<usize> = histogram
        .chunks(Y_CELLS)
        .map(|cells| cells.iter().sum())
        .collect();
    // Each wanted order statistic (0-based rank in its bin) with its cell and rank in the cell.
    let wanted: Vec<Vec<OrderStatistic>> = histogram
        .chunks(Y_CELLS)
        .zip(&count)
        .map(|(cells, &n)| {
            if n < min_per_bin.max(1) {
                return Vec::new();
            }
            let mut ranks: Vec<usize> = probabilities
                .iter()
                .filter(|p| (0.0..=1.0).contains(*p))
                .flat_map(|&p| {
                    let lo = ((n - 1) as f64 * p).floor() as usize;
                    [lo, (lo + 1).min(n - 1)]
                })
                .collect();
            ranks.sort_unstable();
            ranks.dedup();
            ranks.into_iter().map(|rank| locate(cells, rank)).collect()
        })
        .collect();
    // The gathered values of each wanted order statistic's cell, by its slot in `wanted`.
    let first_slot: Vec<usize> = wanted
        .iter()
        .scan(0, |next, w| {
            let first = *next;
            *next += w.len();
            Some(first)
        })
        .collect();
    let slots = wanted.iter().map(Vec::len).sum();
    let gathered = sources
        .par_chunks(chunk)
        .map(|c| {
            let mut g: Vec<Vec<f64>> = vec![Vec::new(); slots];
            for (x, y) in c.iter().flat_map(finite) {
                let (k, cell_y) = (bin(x), cell(y));
                for (j, w) in wanted[k].iter().enumerate() {
                    if w.cell == cell_y {
                        g[first_slot[k] + j].push(y);
                    }
                }
            }
            g
        })
        .reduce_with(|mut a, b| {
            a.iter_mut().zip(b).for_each(|(a, b)| a.extend(b));
            a
        })
        .unwrap_or_default();
    let quantiles = probabilities
        .iter()
        .map(|&p| {
            (0..bins)
                .map(|k| {
                    let n = count[k];
                    if n < min_per_bin.max(1) || !(0.0..=1.0).contains(&p) {
                        return f64::NAN;
                    }
                    let order = |rank: usize| {
                        let j = wanted[k].iter().position(|w| w.rank == rank);
                        j.map_or(f64::NAN, |j| {
                            let mut values = gathered[first_slot[k] + j].clone();
                            *values
                                .select_nth_unstable_by(wanted[k][j].rank_in_cell, f64::total_cmp)
                                .1
                        })
                    };
                    let h = (n - 1) as f64 * p;
                    let lo = h.floor() as usize;
                    let frac = h - lo as f64;
                    let low = order(lo);
                    if frac > 0.0 && lo + 1 < n {
                        low + frac * (order(lo + 1) - low)
                    } else {
                        low
                    }
                })
                .collect()
        })
        .collect();
    BinnedQuantiles {
        centre: (0..bins)
            .map(|k| x_lo + (k as f64 + 0.5) * x_width)
            .collect(),
        count,
        quantiles,
    }
}

/// Equal y cells per x bin in [`binned_quantiles`]' count: enough that the cells holding the
/// wanted order statistics are a small part of a bin.
const Y_CELLS: usize = 1024;

/// Where the order statistic of 0-based `rank` of one bin lies: its y cell and its rank there.
#[derive(Debug, Clone, Copy)]
struct OrderStatistic {
    rank: usize,
    cell: usize,
    rank_in_cell: usize,
}

/// The cell of the value of `rank` among the values counted in `cells` (in y order).
fn locate(cells: &[usize], rank: usize) -> OrderStatistic {
    let mut below = 0;
    for (cell, &n) in cells.iter().enumerate() {
        if rank < below + n {
            return OrderStatistic {
                rank,
                cell,
                rank_in_cell: rank - below,
            };
        }
        below += n;
    }
    unreachable!("rank {rank} is below the bin's count {below}")
}

/// Bit-speed bins of the stochastic bit–rock interaction graph (Figs 4.24, 4.28).
pub const TORQUE_SPEED_BINS: usize = 60;
/// Fewest values for a bin of that graph; sparser bins (the rare fastest speeds) are left out.
pub const TORQUE_SPEED_MIN_PER_BIN: usize = 20;
/// The quantiles of that graph: the median and the 95 % band.
pub const TORQUE_SPEED_PROBABILITIES: [f64; 3] = [0.5, 0.025, 0.975];

/// The stochastic bit–rock interaction graph of Figs 4.24/4.28: the median and 95 % band of the
/// torque on bit per bit-speed bin over the `(bit speed, torque on bit)` pairs of every sample
/// (`pairs(sample)`; quantiles in the order of [`TORQUE_SPEED_PROBABILITIES`]).
pub fn torque_speed_envelope<S: Sync, I: Iterator<Item = (f64, f64)>>(
    sources: &[S],
    pairs: impl Fn(&S) -> I + Sync,
) -> BinnedQuantiles {
    binned_quantiles(
        sources,
        pairs,
        TORQUE_SPEED_BINS,
        TORQUE_SPEED_MIN_PER_BIN,
        &TORQUE_SPEED_PROBABILITIES,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantile_by_selection_equals_quantile_of_the_sorted_values() {
        let all: Vec<f64> = (0..1001)
            .map(|k| ((k * 7919) % 1009) as f64 * 0.37 - 50.0)
            .collect();
        // With ties, and sizes where h = (n − 1)p falls between order statistics on either
        // side of the median.
        let tied: Vec<f64> = all.iter().map(|v| (v / 10.0).round()).collect();
        for values in [
            &all[..],
            &all[..1000],
            &all[..3],
            &all[..2],
            &all[..1],
            &tied[..],
        ] {
            let sorted = sorted_copy(values);
            // The f32 selection against the f64 one of the same values, with both zeros and
            // negative values whose keys are flipped.
            let singles: Vec<f32> = values
                .iter()
                .enumerate()
                .map(|(k, &v)| if k % 97 == 0 { -0.0 } else { v as f32 * 1.7 })
                .collect();
            let widened = sorted_copy(&singles.iter().map(|&v| f64::from(v)).collect::<Vec<_>>());
            let mut keys = Vec::new();
            for &p in &[0.0, 0.025, 0.25, 0.5, 0.75, 0.975, 1.0, 0.3333, 0.9999] {
                let mut scratch = values.to_vec();
                assert_eq!(
                    quantile_select(&mut scratch, p).to_bits(),
                    quantile_sorted(&sorted, p).to_bits(),
                    "n = {}, p = {p}",
                    values.len()
                );
                assert_eq!(
                    quantile_select_f32(&singles, p, &mut keys).to_bits(),
                    quantile_sorted(&widened, p).to_bits(),
                    "f32, n = {}, p = {p}",
                    values.len()
                );
            }
        }
        assert!(quantile_select(&mut [], 0.5).is_nan());
        assert!(quantile_select_f32(&[], 0.5, &mut Vec::new()).is_nan());
        assert!(quantile_select(&mut [1.0], 1.5).is_nan());
    }
    use std::f64::consts::PI;

    /// SplitMix64 + Box–Muller: a fixed, dependency-free normal stream for the noise tests.
    struct Normals(u64);

    impl Normals {
        fn uniform(&mut self) -> f64 {
            self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^= z >> 31;
            ((z >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        }

        fn normal(&mut self) -> f64 {
            let (u1, u2) = (self.uniform(), self.uniform());
            (-2.0 * u1.ln()).sqrt() * (2.0 * PI * u2).cos()
        }
    }

    fn assert_rel(actual: f64, expected: f64, tol: f64) {
        let rel = ((actual - expected) / expected).abs();
        assert!(
            rel <= tol,
            "actual {actual}, expected {expected}, relative error {rel:e} > {tol:e}"
        );
    }

    #[test]
    fn severity_of_full_stick_slip_is_100_percent() {
        let top = 10.0;
        let bit: Vec<f64> = (0..1000)
            .map(|i| top * (1.0 + (i as f64 * 0.01).sin()))
            .collect();
        assert_rel(stick_slip_severity(&bit, top), 100.0, 1e-4);
        assert!(stick_slip_severity(&[], top).is_nan());
        assert_eq!(stick_slip_severity(&[3.0, 3.0], top), 0.0);
    }

    #[test]
    fn welch_sine_power_and_peak() {
        let (fs, amplitude, f0, seg) = (1000.0, 3.0, 50.3, 1024);
        let x: Vec<f64> = (0..20_000)
            .map(|i| amplitude * (2.0 * PI * f0 * i as f64 / fs).sin())
            .collect();
        let psd = welch_psd(&x, fs, seg);
        assert_eq!(psd.frequency_hz.len(), seg / 2 + 1);
        assert_eq!(psd.power.len(), seg / 2 + 1);
        let df = psd.frequency_hz[1] - psd.frequency_hz[0];
        assert_rel(df, fs / seg as f64, 1e-12);
        assert_eq!(*psd.frequency_hz.last().unwrap_or(&0.0), fs / 2.0);
        let total: f64 = psd.power.iter().sum::<f64>() * df;
        assert_rel(total, amplitude * amplitude / 2.0, 0.01);
        let f_peak = dominant_frequency(&psd, 1.0);
        assert!((f_peak - f0).abs() < 0.1 * df, "peak at {f_peak} Hz");
    }

    #[test]
    fn welch_white_noise_density() {
        let (fs, sigma) = (200.0, 1.7);
        let mut rng = Normals(42);
        let x: Vec<f64> = (0..1 << 17).map(|_| sigma * rng.normal()).collect();
        let psd = welch_psd(&x, fs, 256);
        // DC is removed by the detrend and Nyquist is a half-width bin: average the interior.
        let interior = &psd.power[1..psd.power.len() - 1];
        let mean = interior.iter().sum::<f64>() / interior.len() as f64;
        assert_rel(mean, 2.0 * sigma * sigma / fs, 0.05);
    }

    #[test]
    fn welch_matches_hand_computed_periodogram() {
        // One 4-sample segment: x - mean = [-1.5, -0.5, 0.5, 1.5], Hann = [0, .5, 1, .5],
        // windowed [0, -0.25, 0.5, 0.75]; X = [1, -0.5+j, 0, -0.5-j]; Σw² = 1.5, fs = 2.
        let psd = welch_psd(&[1.0, 2.0, 3.0, 4.0], 2.0, 8);
        assert_eq!(psd.frequency_hz, vec![0.0, 0.5, 1.0]);
        let scale = 1.0 / (2.0 * 1.5);
        let expected = [scale * 1.0, 2.0 * scale * 1.25, 0.0];
        for (p, e) in psd.power.iter().zip(expected) {
            assert!((p - e).abs() < 1e-15, "{p} vs {e}");
        }
        assert!(welch_psd(&[1.0], 1.0, 8).power.is_empty());
    }

    #[test]
    fn dominant_frequency_respects_min_hz_and_empty() {
        let psd = Psd {
            frequency_hz: vec![0.0, 1.0, 2.0, 3.0, 4.0],
            power: vec![100.0, 1.0, 2.0, 4.0, 2.0],
        };
        let f = dominant_frequency(&psd, 0.5);
        assert!((f - 3.0).abs() < 1e-12, "{f}");
        assert_eq!(dominant_frequency(&psd, 0.0), 0.0);
        assert!(dominant_frequency(&psd, 10.0).is_nan());
        assert!(dominant_frequency(&Psd::default(), 0.0).is_nan());
    }

    #[test]
    fn quantiles_match_numpy_linear() {
        // np.quantile([1, 2, 3, 4], [0, .25, .5, 1]) = [1, 1.75, 2.5, 4]
        let a = [4.0, 1.0, 3.0, 2.0];
        assert_eq!(quantile(&a, 0.0), 1.0);
        assert_eq!(quantile(&a, 0.25), 1.75);
        assert_eq!(quantile(&a, 0.5), 2.5);
        assert_eq!(quantile(&a, 1.0), 4.0);
        // np.quantile([1, 2, 3, 4, 5, 10], [.9, .95]) = [7.5, 8.75]
        let b = [1.0, 2.0, 3.0, 4.0, 5.0, 10.0];
        assert!((quantile_sorted(&b, 0.9) - 7.5).abs() < 1e-12);
        assert!((quantile_sorted(&b, 0.95) - 8.75).abs() < 1e-12);
        assert_eq!(quantile(&[7.0], 0.3), 7.0);
        assert!(quantile(&[], 0.5).is_nan());
        assert!(quantile(&a, 1.5).is_nan());
        assert!(quantile(&a, f64::NAN).is_nan());
    }

    #[test]
    fn ecdf_steps_and_evaluation() {
        let e = Ecdf::new(&[3.0, 1.0, 2.0, 2.0]);
        let (x, f) = e.points();
        assert_eq!(x, vec![1.0, 2.0, 2.0, 3.0]);
        assert_eq!(f, vec![0.25, 0.5, 0.75, 1.0]);
        assert_eq!(e.eval(0.5), 0.0);
        assert_eq!(e.eval(1.0), 0.25);
        assert_eq!(e.eval(2.0), 0.75);
        assert_eq!(e.eval(2.5), 0.75);
        assert_eq!(e.eval(3.0), 1.0);
        assert!(Ecdf::new(&[]).eval(0.0).is_nan());
    }

    #[test]
    fn moments_merge_equals_single_pass() {
        let mut rng = Normals(7);
        let x: Vec<f64> = (0..10_001).map(|_| 5.0 + 2.0 * rng.normal()).collect();
        let whole = Moments::from_slice(&x);
        let (left, right) = x.split_at(3_333);
        let mut merged = Moments::from_slice(left);
        merged.merge(&Moments::from_slice(right));
        assert_eq!(merged.count(), whole.count());
        assert_rel(merged.mean(), whole.mean(), 1e-12);
        assert_rel(merged.variance(), whole.variance(), 1e-12);
        assert_eq!(merged.min(), whole.min());
        assert_eq!(merged.max(), whole.max());

        let two_pass_mean = x.iter().sum::<f64>() / x.len() as f64;
        let two_pass_var =
            x.iter().map(|v| (v - two_pass_mean).powi(2)).sum::<f64>() / (x.len() - 1) as f64;
        assert_rel(whole.mean(), two_pass_mean, 1e-12);
        assert_rel(whole.variance(), two_pass_var, 1e-10);
        assert_rel(
            whole.cov_pct(),
            100.0 * two_pass_var.sqrt() / two_pass_mean,
            1e-10,
        );

        let mut empty = Moments::new();
        empty.merge(&whole);
        assert_eq!(empty, whole);
        assert!(Moments::new().mean().is_nan());
        assert!(Moments::from_slice(&[1.0]).variance().is_nan());
    }

    #[test]
    fn chirp_peak_frequency_rises() {
        let (fs, duration, f_start, f_end) = (1000.0, 4.0, 20.0, 300.0);
        let rate = (f_end - f_start) / duration;
        let x: Vec<f64> = (0..(fs * duration) as usize)
            .map(|i| {
                let t = i as f64 / fs;
                (2.0 * PI * (f_start * t + 0.5 * rate * t * t)).sin()
            })
            .collect();
        let s = spectrogram(&x, fs, 256, 128);
        assert_eq!(s.time_s.len(), s.power.len());
        assert!(s.time_s.len() > 20);
        let peaks: Vec<f64> = s
            .power
            .iter()
            .map(|slice| {
                let psd = Psd {
                    frequency_hz: s.frequency_hz.clone(),
                    power: slice.clone(),
                };
                dominant_frequency(&psd, 1.0)
            })
            .collect();
        let df = s.frequency_hz[1];
        for (w, t) in peaks.windows(2).zip(&s.time_s) {
            assert!(w[1] >= w[0] - 0.5 * df, "peak fell at t = {t} s: {w:?}");
        }
        for (f, t) in peaks.iter().zip(&s.time_s) {
            let expected = f_start + rate * t;
            assert!((f - expected).abs() < 2.0 * df, "{f} Hz vs {expected} Hz");
        }
        assert!(spectrogram(&x, fs, 256, 0).power.is_empty());
    }

    #[test]
    fn rate_of_penetration_and_stuck_fraction() {
        let t = [0.0, 1800.0, 3600.0];
        let u = [1.0, 1.5, 3.0];
        assert_rel(mean_rate_of_penetration_m_per_h(&t, &u), 2.0, 1e-15);
        assert!(mean_rate_of_penetration_m_per_h(&t, &u[..2]).is_nan());
        assert!(mean_rate_of_penetration_m_per_h(&[1.0], &[1.0]).is_nan());
        assert_eq!(fraction_below(&[0.0, 0.05, 1.0, 2.0], 0.1), 0.5);
        assert!(fraction_below(&[], 0.1).is_nan());
    }
    #[test]
    fn binned_quantiles_of_a_known_relation() {
        // y = 2x on x = 0, 0.01, …, 9.99 plus a spread of ±1 that alternates: each unit-wide
        // bin holds 100 values whose median is 2 × the bin centre (to within the bin's slope).
        let xs: Vec<f64> = (0..1000).map(|i| i as f64 * 0.01).collect();
        let pairs = |&i: &usize| {
            let spread = if i % 2 == 0 { 1.0 } else { -1.0 };
            std::iter::once((xs[i], 2.0 * xs[i] + spread)).chain(std::iter::once((f64::NAN, 1.0)))
        };
        let sources: Vec<usize> = (0..xs.len()).collect();
        let b = binned_quantiles(&sources, pairs, 10, 50, &[0.5, 0.0, 1.0]);
        assert_eq!(b.count, vec![100; 10]);
        for (k, &c) in b.centre.iter().enumerate() {
            assert!((c - (k as f64 + 0.5) * 0.999).abs() < 1e-9, "{c}");
            assert!((b.quantiles[0][k] - 2.0 * c).abs() < 0.05, "{k}: {b:?}");
            assert!(b.quantiles[1][k] < b.quantiles[0][k] && b.quantiles[0][k] < b.quantiles[2][k]);
        }
        // Too few values per bin: NaN, not a quantile of three points.
        let sparse = binned_quantiles(&sources, pairs, 10, 101, &[0.5]);
        assert!(sparse.quantiles[0].iter().all(|q| q.is_nan()));
        assert_eq!(
            binned_quantiles(&[()], |_| std::iter::once((1.0, 1.0)), 10, 1, &[0.5]),
            BinnedQuantiles::default()
        );
    }

    #[test]
    fn binned_quantiles_are_those_of_sorting_each_bin() {
        // Many sources of pairs with ties, a heavy tail and values at both y ends: the counted
        // cells must find exactly the order statistics a sort of each bin finds.
        let mut normals = Normals(7);
        let sources: Vec<Vec<(f64, f64)>> = (0..300)
            .map(|_| {
                (0..200)
                    .map(|_| {
                        let x = normals.normal();
                        let y = (x * 3.0 + normals.normal().powi(3)).round() / 4.0;
                        (x, y)
                    })
                    .collect()
            })
            .collect();
        let probabilities = [0.5, 0.025, 0.975, 0.0, 1.0, 0.3];
        let refs: Vec<&Vec<(f64, f64)>> = sources.iter().collect();
        let b = binned_quantiles(&refs, |s| s.iter().copied(), 25, 5, &probabilities);
        let pooled: Vec<(f64, f64)> = sources.iter().flatten().copied().collect();
        let (lo, hi) = pooled
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), p| {
                (l.min(p.0), h.max(p.0))
            });
        let width = (hi - lo) / 25.0;
        for k in 0..25 {
            let mut bin: Vec<f64> = pooled
                .iter()
                .filter(|p| (((p.0 - lo) / width) as usize).min(24) == k)
                .map(|p| p.1)
                .collect();
            bin.sort_by(f64::total_cmp);
            assert_eq!(b.count[k], bin.len());
            for (j, &p) in probabilities.iter().enumerate() {
                let expected = if bin.len() >= 5 {
                    quantile_sorted(&bin, p)
                } else {
                    f64::NAN
                };
                assert_eq!(
                    b.quantiles[j][k].to_bits(),
                    expected.to_bits(),
                    "bin {k}, p = {p}"
                );
            }
        }
    }

    #[test]
    fn the_stick_slip_spectrogram_resolves_0_05_hz_every_second() {
        let fs = 50.0;
        let x: Vec<f64> = (0..(120.0 * fs) as usize)
            .map(|i| (2.0 * PI * 0.5 * i as f64 / fs).sin())
            .collect();
        let sg = stick_slip_spectrogram(&x, fs);
        assert!((sg.frequency_hz[1] - 0.05).abs() < 1e-12);
        assert!((sg.time_s[1] - sg.time_s[0] - 1.0).abs() < 1e-12);
        assert_eq!(sg.time_s.len(), 101);
        let peak = sg.power[0]
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .map(|(k, _)| sg.frequency_hz[k]);
        assert_eq!(peak, Some(0.5));
        assert!((finite_mean(&[1.0, f64::NAN, 3.0]) - 2.0).abs() < 1e-15);
        assert!(finite_mean(&[f64::NAN]).is_nan());
    }
}
