//! Signal conditioning for comparing measured and simulated rig signals: a zero-phase low-pass
//! filter, time windows, and the turning direction of a hysteresis loop.

/// One second-order Butterworth low-pass section (bilinear transform with pre-warping), in
/// transposed direct form II.
#[derive(Debug, Clone, Copy)]
struct Biquad {
    b: [f64; 3],
    a: [f64; 2],
}

impl Biquad {
    fn butterworth_lowpass(cutoff_hz: f64, sample_rate_hz: f64) -> Self {
        // Pre-warped analogue cutoff K = tan(π fc/fs); H(s) = 1/(s² + √2 s + 1) at s = (1/K)(z−1)/(z+1).
        let k = (std::f64::consts::PI * cutoff_hz / sample_rate_hz).tan();
        let norm = 1.0 / (1.0 + std::f64::consts::SQRT_2 * k + k * k);
        let b0 = k * k * norm;
        Biquad {
            b: [b0, 2.0 * b0, b0],
            a: [
                2.0 * (k * k - 1.0) * norm,
                (1.0 - std::f64::consts::SQRT_2 * k + k * k) * norm,
            ],
        }
    }

    /// Filters `x` in place, starting from the steady state of its first value (unit DC gain),
    /// so a signal with an offset does not start with a step transient.
    fn filter_inplace(&self, x: &mut [f64]) {
        let Some(&first) = x.first() else { return };
        let [b0, b1, b2] = self.b;
        let [a1, a2] = self.a;
        let mut z2 = (b2 - a2) * first;
        let mut z1 = (b1 - a1) * first + z2;
        for v in x.iter_mut() {
            let input = *v;
            let y = b0 * input + z1;
            z1 = b1 * input - a1 * y + z2;
            z2 = b2 * input - a2 * y;
            *v = y;
        }
    }
}

/// Zero-phase low-pass filter: a second-order Butterworth section run forward and backward
/// (MATLAB/scipy `filtfilt`), so peaks are not shifted in time — the TOB-vs-speed loops would
/// otherwise turn because of the filter's delay. The result has |H(f)|² of a 2nd-order
/// Butterworth squared: a 4th-order roll-off, −6 dB at `cutoff_hz`, no phase shift.
///
/// The ends are extended by odd reflection over 3 time constants (3 fs/fc samples, at most the
/// signal's length − 1) before filtering and cut off afterwards, as `filtfilt` does, so that the
/// filter's start-up does not bend the first and last samples. A `cutoff_hz` at or above the
/// Nyquist frequency leaves `x` unchanged.
///
/// Reference: F. Gustafsson, "Determining the initial states in forward-backward filtering",
/// IEEE Trans. Signal Processing 44(4), 1996.
pub fn lowpass_zero_phase(x: &[f64], sample_rate_hz: f64, cutoff_hz: f64) -> Vec<f64> {
    if x.len() < 2 || cutoff_hz >= 0.5 * sample_rate_hz || cutoff_hz <= 0.0 {
        return x.to_vec();
    }
    let section = Biquad::butterworth_lowpass(cutoff_hz, sample_rate_hz);
    let pad = ((3.0 * sample_rate_hz / cutoff_hz).ceil() as usize).min(x.len() - 1);
    let (first, last) = (x[0], x[x.len() - 1]);
    let mut y: Vec<f64> = (1..=pad)
        .rev()
        .map(|i| 2.0 * first - x[i])
        .chain(x.iter().copied())
        .chain((1..=pad).map(|i| 2.0 * last - x[x.len() - 1 - i]))
        .collect();
    section.filter_inplace(&mut y);
    y.reverse();
    section.filter_inplace(&mut y);
    y.reverse();
    y[pad..pad + x.len()].to_vec()
}

/// Index range of the samples with `start ≤ t ≤ end` in increasing times `t` (a small tolerance
/// keeps a sample that lands on an edge up to round-off).
pub fn window_range(t: &[f64], start: f64, end: f64) -> std::ops::Range<usize> {
    let tol = 1e-9 * start.abs().max(end.abs()).max(1.0);
    let lo = t.partition_point(|&x| x < start - tol);
    let hi = t.partition_point(|&x| x <= end + tol);
    lo..hi.max(lo)
}

/// Signed area enclosed by the path (x_i, y_i), closed back to its first point (shoelace
/// formula, A = ½ Σ (x_i y_{i+1} − x_{i+1} y_i)): positive when the path turns
/// counter-clockwise in axes with x to the right and y up, in units of x times y. Several cycles
/// add up; loops of opposite direction cancel.
pub fn signed_loop_area(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len().min(y.len());
    if n < 3 {
        return 0.0;
    }
    let mut twice = 0.0;
    for i in 0..n {
        let j = (i + 1) % n;
        twice += x[i] * y[j] - x[j] * y[i];
    }
    0.5 * twice
}

/// Which way a hysteresis loop turns.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum LoopDirection {
    /// Positive signed area.
    CounterClockwise,
    /// Negative signed area.
    Clockwise,
    /// No enclosed area (e.g. a constant WOB).
    None,
}

impl LoopDirection {
    /// The direction of a loop of signed area `area`.
    pub fn of_area(area: f64) -> Self {
        if area > 0.0 {
            LoopDirection::CounterClockwise
        } else if area < 0.0 {
            LoopDirection::Clockwise
        } else {
            LoopDirection::None
        }
    }
}

/// Mean and (population) standard deviation; NaN for an empty slice.
pub fn mean_std(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    let var = x.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n;
    (mean, var.sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn tone(f: f64, fs: f64, n: usize) -> Vec<f64> {
        (0..n)
            .map(|i| (2.0 * PI * f * i as f64 / fs).sin())
            .collect()
    }

    #[test]
    fn lowpass_passes_slow_tones_without_delay_and_stops_fast_ones() {
        let fs = 1000.0;
        let slow = tone(3.0, fs, 4000);
        let filtered = lowpass_zero_phase(&slow, fs, 10.0);
        // Zero phase: a 3 Hz tone comes out in phase, with the gain |H|² of the two passes.
        let wc = (PI * 10.0 / fs).tan();
        let w = (PI * 3.0 / fs).tan();
        let gain = 1.0 / (1.0 + (w / wc).powi(4));
        for i in 500..3500 {
            assert!(
                (filtered[i] - gain * slow[i]).abs() < 2e-3,
                "{i}: {} vs {}",
                filtered[i],
                gain * slow[i]
            );
        }
        let fast = tone(100.0, fs, 4000);
        let out = lowpass_zero_phase(&fast, fs, 10.0);
        let peak = out[500..3500].iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        assert!(peak < 1e-3, "{peak}");
        // A constant goes through unchanged, ends included.
        let c = lowpass_zero_phase(&[2.5; 300], fs, 10.0);
        assert!(c.iter().all(|v| (v - 2.5).abs() < 1e-12));
    }

    #[test]
    fn loop_area_sign_gives_the_direction() {
        // The unit circle traversed counter-clockwise twice: area 2π.
        let n = 2000;
        let th: Vec<f64> = (0..n).map(|i| 4.0 * PI * i as f64 / n as f64).collect();
        let x: Vec<f64> = th.iter().map(|t| t.cos()).collect();
        let y: Vec<f64> = th.iter().map(|t| t.sin()).collect();
        let a = signed_loop_area(&x, &y);
        assert!((a - 2.0 * PI).abs() < 1e-4, "{a}");
        assert_eq!(LoopDirection::of_area(a), LoopDirection::CounterClockwise);
        let b = signed_loop_area(&y, &x);
        assert_eq!(LoopDirection::of_area(b), LoopDirection::Clockwise);
    }

    #[test]
    fn window_takes_both_edges() {
        let t: Vec<f64> = (0..100).map(|i| i as f64 * 0.1).collect();
        let r = window_range(&t, 3.7, 4.1);
        assert_eq!(r, 37..42);
    }
}
