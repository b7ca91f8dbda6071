//! A mergeable quantile sketch with a deterministic, tracked rank-error bound, for envelopes of
//! ensembles too large to keep every trace (STYLE example 17).
//!
//! [`QuantileSketch`] is a hierarchy of compactors (Manku, Rajagopalan & Lindsay 1998; the
//! deterministic core of KLL): level h holds values of weight 2ʰ in a buffer of `capacity`
//! values; a full buffer is sorted and every other value is promoted to level h + 1 with twice
//! the weight, the start alternating between 0 and 1 from one compaction to the next. A compaction
//! at weight w moves the weighted rank of any point by at most w, and nothing else (adding,
//! merging, holding back an odd value) moves it at all, so the sketch carries the exact sum of
//! its compactions' weights as a bound: for every y, |rank_sketch(y) − rank(y)| ≤
//! [`QuantileSketch::rank_error_bound`]. Each compaction at level h consumes at least
//! `capacity` values of weight 2ʰ out of n, so the bound never exceeds n·H/capacity, H the
//! number of levels (⌈log₂(n/capacity)⌉ + 1), for any sequence of pushes and merges.
//!
//! Until the first compaction the sketch holds every value and its quantiles are exactly those
//! of [`crate::stats::quantile_sorted`]. After it, results depend on how the values were
//! split and merged, always within the bound.
//!
//! References: G. S. Manku, S. Rajagopalan, B. G. Lindsay, "Approximate medians and other
//! quantiles in one pass and with limited memory", SIGMOD 1998; Z. Karnin, K. Lang, E. Liberty,
//! "Optimal quantile approximation in streams", FOCS 2016.

use crate::exact::{DecodeError, take, take_u64};

/// Values per level buffer used by `--envelope-sketch`: a worst-case rank error of H/2048 of the
/// samples (0.34 % at 10⁵ samples, H = 7) for ≤ 57 kB per envelope point.
pub const DEFAULT_SKETCH_CAPACITY: usize = 2048;

/// The most values a decoded sketch may stand for, 2⁵³: more than any ensemble pushes, and small
/// enough that level weights and merged counts stay far from `u64` overflow.
const MAX_COUNT: u64 = 1 << 53;

/// A mergeable quantile sketch of `f32` values (module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct QuantileSketch {
    capacity: usize,
    /// `levels[h]`: values of weight 2ʰ, unsorted.
    levels: Vec<Vec<f32>>,
    /// Compactions done at each level (their parity chooses the next start).
    compactions: Vec<u64>,
    count: u64,
    rank_error_bound: u64,
}

impl QuantileSketch {
    /// An empty sketch with level buffers of `capacity` values (rounded up to an even number ≥ 2).
    pub fn new(capacity: usize) -> QuantileSketch {
        QuantileSketch {
            capacity: capacity.max(2).next_multiple_of(2),
            levels: Vec::new(),
            compactions: Vec::new(),
            count: 0,
            rank_error_bound: 0,
        }
    }

    /// Values per level buffer.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Number of values pushed (over all merged sketches).
    pub fn count(&self) -> u64 {
        self.count
    }

    /// Bound on the rank error of any query: the sum of the weights of every compaction.
    pub fn rank_error_bound(&self) -> u64 {
        self.rank_error_bound
    }

    /// Values held (the memory the sketch uses is about 4 bytes each).
    pub fn retained(&self) -> usize {
        self.levels.iter().map(Vec::len).sum()
    }

    /// Adds one value.
    pub fn push(&mut self, x: f32) {
        if self.levels.is_empty() {
            self.levels.push(Vec::with_capacity(self.capacity));
            self.compactions.push(0);
        }
        self.levels[0].push(x);
        self.count += 1;
        if self.levels[0].len() >= self.capacity {
            self.compact_from(0);
        }
    }

    /// Adds every value of another sketch of the same capacity.
    ///
    /// # Panics
    /// If the capacities differ (a programming error: sketches of one run share a capacity).
    pub fn merge(&mut self, other: &QuantileSketch) {
        assert_eq!(self.capacity, other.capacity, "sketch capacities differ");
        while self.levels.len() < other.levels.len() {
            self.levels.push(Vec::new());
            self.compactions.push(0);
        }
        for (h, level) in other.levels.iter().enumerate() {
            self.levels[h].extend_from_slice(level);
            self.compactions[h] += other.compactions[h];
        }
        self.count += other.count;
        self.rank_error_bound += other.rank_error_bound;
        self.compact_from(0);
    }

    /// Compacts every full level from `first` upwards.
    fn compact_from(&mut self, first: usize) {
        let mut h = first;
        while h < self.levels.len() {
            if self.levels[h].len() >= self.capacity {
                self.compact(h);
            }
            h += 1;
        }
    }

    /// Promotes every other value of level h (sorted) to level h + 1; an odd value out stays.
    fn compact(&mut self, h: usize) {
        if h + 1 == self.levels.len() {
            self.levels.push(Vec::with_capacity(self.capacity));
            self.compactions.push(0);
        }
        let mut buffer = std::mem::take(&mut self.levels[h]);
        buffer.sort_unstable_by(f32::total_cmp);
        let held = (buffer.len() % 2 == 1).then(|| buffer.pop()).flatten();
        let start = (self.compactions[h] % 2) as usize;
        let (lower, upper) = self.levels.split_at_mut(h + 1);
        upper[0].extend(buffer.iter().skip(start).step_by(2));
        buffer.clear();
        buffer.extend(held);
        // A merge may have grown the buffer past its capacity: give the excess back, so merged
        // sketches stay as small as pushed ones.
        buffer.shrink_to(self.capacity);
        lower[h] = buffer;
        self.compactions[h] += 1;
        self.rank_error_bound += 1 << h;
    }

    /// Quantile `p` ∈ [0, 1] of the sketched values by the R-7 definition over the weighted
    /// values (positions 0 … n − 1, a value of weight w covering w consecutive positions). NaN
    /// when empty or for `p` outside [0, 1].
    pub fn quantile(&self, p: f64) -> f64 {
        self.quantiles(&[p])[0]
    }

    /// Several quantiles from one sort; see [`QuantileSketch::quantile`].
    pub fn quantiles(&self, probabilities: &[f64]) -> Vec<f64> {
        let mut weighted: Vec<(f32, u64)> = self
            .levels
            .iter()
            .enumerate()
            .flat_map(|(h, level)| level.iter().map(move |&x| (x, 1u64 << h)))
            .collect();
        weighted.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
        // Position k lies in the value whose cumulative weight first exceeds k.
        let at = |k: u64| -> f64 {
            let mut cumulative = 0;
            for &(x, w) in &weighted {
                cumulative += w;
                if cumulative > k {
                    return f64::from(x);
                }
            }
            weighted.last().map_or(f64::NAN, |&(x, _)| f64::from(x))
        };
        probabilities
            .iter()
            .map(|&p| {
                if self.count == 0 || !(0.0..=1.0).contains(&p) {
                    return f64::NAN;
                }
                let h = (self.count - 1) as f64 * p;
                let lo = h.floor();
                let frac = h - lo;
                let low = at(lo as u64);
                if frac > 0.0 {
                    low + frac * (at(lo as u64 + 1) - low)
                } else {
                    low
                }
            })
            .collect()
    }

    /// Appends the sketch to `out`.
    pub fn encode(&self, out: &mut Vec<u8>) {
        for v in [
            self.capacity as u64,
            self.count,
            self.rank_error_bound,
            self.levels.len() as u64,
        ] {
            out.extend_from_slice(&v.to_le_bytes());
        }
        for (level, &compactions) in self.levels.iter().zip(&self.compactions) {
            out.extend_from_slice(&compactions.to_le_bytes());
            out.extend_from_slice(&(level.len() as u64).to_le_bytes());
            for x in level {
                out.extend_from_slice(&x.to_le_bytes());
            }
        }
    }

    /// Reads a sketch written by [`QuantileSketch::encode`] off the front of `bytes`.
    pub fn decode(bytes: &mut &[u8]) -> Result<QuantileSketch, DecodeError> {
        let capacity = take_u64(bytes)?;
        if capacity < 2 || capacity % 2 == 1 || capacity > 1 << 32 {
            return Err(DecodeError::Invalid {
                field: "sketch capacity",
                value: capacity,
            });
        }
        let mut sketch = QuantileSketch::new(capacity as usize);
        sketch.count = take_u64(bytes)?;
        sketch.rank_error_bound = take_u64(bytes)?;
        let levels = take_u64(bytes)?;
        if levels > 64 {
            return Err(DecodeError::Invalid {
                field: "sketch levels",
                value: levels,
            });
        }
        for _ in 0..levels {
            sketch.compactions.push(take_u64(bytes)?);
            let len = take_u64(bytes)?;
            if len > 2 * capacity {
                return Err(DecodeError::Invalid {
                    field: "sketch level length",
                    value: len,
                });
            }
            let raw = take(bytes, 4 * len as usize)?;
            sketch.levels.push(
                raw.chunks_exact(4)
                    .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                    .collect(),
            );
        }
        // Every value of level h stands for 2ʰ pushed ones: the weights sum to the count.
        let weight = sketch
            .levels
            .iter()
            .enumerate()
            .try_fold(0u64, |sum, (h, level)| {
                (level.len() as u64)
                    .checked_mul(1u64.checked_shl(h as u32)?)
                    .and_then(|w| sum.checked_add(w))
            });
        if sketch.count > MAX_COUNT || weight != Some(sketch.count) {
            return Err(DecodeError::Invalid {
                field: "sketch count",
                value: sketch.count,
            });
        }
        Ok(sketch)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::NoiseStream;
    use crate::stats;

    fn normals(seed: u64, n: usize) -> Vec<f32> {
        let mut s = NoiseStream::new(seed, 0, 0);
        (0..n).map(|_| s.next_normal() as f32).collect()
    }

    /// Distance of `v`'s rank range in the sorted data from the target position h.
    fn rank_error(sorted: &[f64], v: f64, p: f64) -> f64 {
        let h = (sorted.len() - 1) as f64 * p;
        let below = sorted.partition_point(|&x| x < v) as f64;
        let at_or_below = sorted.partition_point(|&x| x <= v) as f64;
        if h < below {
            below - h
        } else if h > at_or_below - 1.0 {
            h - (at_or_below - 1.0)
        } else {
            0.0
        }
    }

    #[test]
    fn an_uncompacted_sketch_gives_the_r7_quantiles() {
        let values = normals(1, 1000);
        let mut sketch = QuantileSketch::new(2048);
        values.iter().for_each(|&x| sketch.push(x));
        assert_eq!(sketch.rank_error_bound(), 0);
        let exact: Vec<f64> = values.iter().map(|&x| f64::from(x)).collect();
        for p in [0.0, 0.025, 0.5, 0.975, 1.0] {
            assert_eq!(sketch.quantile(p), stats::quantile(&exact, p), "{p}");
        }
        assert!(QuantileSketch::new(8).quantile(0.5).is_nan());
    }

    #[test]
    fn rank_errors_stay_within_the_tracked_bound_for_any_split() {
        let n = 100_000;
        let values = normals(2, n);
        let mut sorted: Vec<f64> = values.iter().map(|&x| f64::from(x)).collect();
        sorted.sort_by(f64::total_cmp);
        let capacity = 256;
        for pieces in [1, 2, 7, 64] {
            let mut merged = QuantileSketch::new(capacity);
            for chunk in values.chunks(n.div_ceil(pieces)) {
                let mut part = QuantileSketch::new(capacity);
                chunk.iter().for_each(|&x| part.push(x));
                merged.merge(&part);
            }
            assert_eq!(merged.count(), n as u64);
            let bound = merged.rank_error_bound() as f64;
            // The a-priori bound n·H/capacity with H = ⌈log₂(n/capacity)⌉ + 1 levels.
            let levels = ((n as f64 / capacity as f64).log2().ceil() + 1.0).max(1.0);
            assert!(
                bound <= n as f64 * levels / capacity as f64,
                "{pieces}: {bound}"
            );
            assert!(bound > 0.0);
            let mut worst: f64 = 0.0;
            for k in 0..=200 {
                let p = k as f64 / 200.0;
                worst = worst.max(rank_error(&sorted, merged.quantile(p), p));
            }
            assert!(
                worst <= bound,
                "{pieces} pieces: error {worst} > bound {bound}"
            );
            // Memory stays bounded by the levels, not by n.
            assert!(merged.retained() <= capacity * levels as usize);
        }
    }

    #[test]
    fn sketches_read_back_equal() {
        let mut sketch = QuantileSketch::new(16);
        normals(3, 1000).iter().for_each(|&x| sketch.push(x));
        let mut bytes = Vec::new();
        sketch.encode(&mut bytes);
        let mut view = bytes.as_slice();
        assert_eq!(QuantileSketch::decode(&mut view), Ok(sketch));
        assert!(view.is_empty());
        let mut bad = bytes.clone();
        bad[0] = 3;
        assert!(QuantileSketch::decode(&mut bad.as_slice()).is_err());
        // A count that its levels' weights do not add up to (here one more) is refused.
        let mut miscounted = bytes.clone();
        miscounted[8..16].copy_from_slice(&1001u64.to_le_bytes());
        assert!(matches!(
            QuantileSketch::decode(&mut miscounted.as_slice()),
            Err(DecodeError::Invalid {
                field: "sketch count",
                value: 1001
            })
        ));
    }
}
