//! Small allocation-free linear solvers for the integrators' iteration matrices: a dense LU with
//! partial pivoting (reduced models, tens of unknowns) and a banded LU (the full FE model, whose
//! matrices couple only neighbouring nodes).
//!
//! Both are sized once and refactored in place every step (STYLE: allocation-free hot loops).

/// The matrix could not be factored (a zero pivot).
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("singular iteration matrix (zero pivot in row {row})")]
pub struct Singular {
    /// The row whose pivot vanished.
    pub row: usize,
}

/// A dense n×n matrix, row-major, with an in-place LU factorization with partial pivoting.
#[derive(Debug, Clone)]
pub struct DenseLu {
    n: usize,
    a: Vec<f64>,
    pivot: Vec<usize>,
}

impl DenseLu {
    /// A zero n×n matrix.
    pub fn new(n: usize) -> Self {
        DenseLu {
            n,
            a: vec![0.0; n * n],
            pivot: vec![0; n],
        }
    }

    /// Order of the matrix.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Mutable row-major entries, to fill before [`DenseLu::factor_inplace`].
    pub fn entries_mut(&mut self) -> &mut [f64] {
        &mut self.a
    }

    /// Factors the entries in place (P A = L U).
    pub fn factor_inplace(&mut self) -> Result<(), Singular> {
        let n = self.n;
        let a = &mut self.a;
        for k in 0..n {
            let mut p = k;
            let mut max = a[k * n + k].abs();
            for i in k + 1..n {
                let v = a[i * n + k].abs();
                if v > max {
                    max = v;
                    p = i;
                }
            }
            if max == 0.0 || !max.is_finite() {
                return Err(Singular { row: k });
            }
            self.pivot[k] = p;
            if p != k {
                for j in 0..n {
                    a.swap(k * n + j, p * n + j);
                }
            }
            let inv = 1.0 / a[k * n + k];
            for i in k + 1..n {
                let l = a[i * n + k] * inv;
                a[i * n + k] = l;
                if l != 0.0 {
                    for j in k + 1..n {
                        a[i * n + j] -= l * a[k * n + j];
                    }
                }
            }
        }
        Ok(())
    }

    /// Solves A x = b in place (after a successful factorization).
    pub fn solve_inplace(&self, b: &mut [f64]) {
        let n = self.n;
        let a = &self.a;
        for k in 0..n {
            b.swap(k, self.pivot[k]);
        }
        for i in 0..n {
            let mut s = b[i];
            for j in 0..i {
                s -= a[i * n + j] * b[j];
            }
            b[i] = s;
        }
        for i in (0..n).rev() {
            let mut s = b[i];
            for j in i + 1..n {
                s -= a[i * n + j] * b[j];
            }
            b[i] = s / a[i * n + i];
        }
    }
}

/// A square band matrix with `kl` sub- and `ku` super-diagonals, stored by rows, factored in
/// place without pivoting.
///
/// The iteration matrices of the full model are M + cD + c²K plus the bit terms: symmetric
/// positive definite apart from the small bit-law coupling, for which Gaussian elimination
/// without pivoting is stable.
#[derive(Debug, Clone)]
pub struct BandLu {
    n: usize,
    kl: usize,
    ku: usize,
    a: Vec<f64>,
}

impl BandLu {
    /// A zero band matrix.
    pub fn new(n: usize, kl: usize, ku: usize) -> Self {
        BandLu {
            n,
            kl,
            ku,
            a: vec![0.0; n * (kl + ku + 1)],
        }
    }

    /// Order of the matrix.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Sets every entry to zero.
    pub fn clear(&mut self) {
        self.a.fill(0.0);
    }

    /// Whether (i, j) lies inside the band.
    pub fn in_band(&self, i: usize, j: usize) -> bool {
        j + self.kl >= i && j <= i + self.ku
    }

    fn index(&self, i: usize, j: usize) -> usize {
        i * (self.kl + self.ku + 1) + (j + self.kl - i)
    }

    /// Adds `v` to entry (i, j); (i, j) must lie in the band.
    pub fn add(&mut self, i: usize, j: usize, v: f64) {
        debug_assert!(self.in_band(i, j), "({i}, {j}) outside the band");
        let k = self.index(i, j);
        self.a[k] += v;
    }

    /// Entry (i, j), zero outside the band.
    pub fn get(&self, i: usize, j: usize) -> f64 {
        if self.in_band(i, j) {
            self.a[self.index(i, j)]
        } else {
            0.0
        }
    }

    /// y = A x (before factorization).
    pub fn mul_inplace(&self, x: &[f64], y: &mut [f64]) {
        let width = self.kl + self.ku + 1;
        for i in 0..self.n {
            let lo = i.saturating_sub(self.kl);
            let hi = (i + self.ku).min(self.n - 1);
            let row = &self.a[i * width + (lo + self.kl - i)..i * width + (hi + self.kl - i) + 1];
            y[i] = row.iter().zip(&x[lo..=hi]).map(|(a, b)| a * b).sum();
        }
    }

    /// Adds `c` times `other`, a band matrix of the same shape.
    pub fn add_scaled(&mut self, c: f64, other: &BandLu) {
        debug_assert_eq!((self.n, self.kl, self.ku), (other.n, other.kl, other.ku));
        for (a, b) in self.a.iter_mut().zip(&other.a) {
            *a += c * b;
        }
    }

    /// LU factorization in place, no pivoting.
    pub fn factor_inplace(&mut self) -> Result<(), Singular> {
        let n = self.n;
        for k in 0..n {
            let pivot = self.a[self.index(k, k)];
            if pivot == 0.0 || !pivot.is_finite() {
                return Err(Singular { row: k });
            }
            let inv = 1.0 / pivot;
            let i_hi = (k + self.kl).min(n - 1);
            let j_hi = (k + self.ku).min(n - 1);
            for i in k + 1..=i_hi {
                let ik = self.index(i, k);
                let l = self.a[ik] * inv;
                self.a[ik] = l;
                if l != 0.0 {
                    for j in k + 1..=j_hi {
                        let kj = self.a[self.index(k, j)];
                        let ij = self.index(i, j);
                        self.a[ij] -= l * kj;
                    }
                }
            }
        }
        Ok(())
    }

    /// Solves A x = b in place after [`BandLu::factor_inplace`].
    pub fn solve_inplace(&self, b: &mut [f64]) {
        let n = self.n;
        for i in 0..n {
            let lo = i.saturating_sub(self.kl);
            let mut s = b[i];
            for j in lo..i {
                s -= self.a[self.index(i, j)] * b[j];
            }
            b[i] = s;
        }
        for i in (0..n).rev() {
            let hi = (i + self.ku).min(n - 1);
            let mut s = b[i];
            for j in i + 1..=hi {
                s -= self.a[self.index(i, j)] * b[j];
            }
            b[i] = s / self.a[self.index(i, i)];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dense_lu_solves_a_pivoting_system() {
        let mut lu = DenseLu::new(3);
        lu.entries_mut()
            .copy_from_slice(&[0.0, 2.0, 1.0, 1.0, 1.0, 1.0, 2.0, 1.0, 3.0]);
        lu.factor_inplace().unwrap();
        // x = (1, 2, 3) → b = A x.
        let mut b = [7.0, 6.0, 13.0];
        lu.solve_inplace(&mut b);
        for (x, e) in b.iter().zip([1.0, 2.0, 3.0]) {
            assert!((x - e).abs() < 1e-14);
        }
    }

    #[test]
    fn band_lu_matches_the_dense_solution() {
        let n = 12;
        let mut band = BandLu::new(n, 2, 3);
        let mut dense = DenseLu::new(n);
        for i in 0..n {
            for j in 0..n {
                if band.in_band(i, j) {
                    let v = if i == j {
                        10.0 + i as f64
                    } else {
                        1.0 / (1.0 + (i + 2 * j) as f64)
                    };
                    band.add(i, j, v);
                    dense.entries_mut()[i * n + j] = v;
                }
            }
        }
        let x: Vec<f64> = (0..n).map(|i| (i as f64).sin()).collect();
        let mut b = vec![0.0; n];
        band.mul_inplace(&x, &mut b);
        let mut b2 = b.clone();
        band.factor_inplace().unwrap();
        band.solve_inplace(&mut b);
        dense.factor_inplace().unwrap();
        dense.solve_inplace(&mut b2);
        for i in 0..n {
            assert!((b[i] - x[i]).abs() < 1e-13);
            assert!((b2[i] - x[i]).abs() < 1e-13);
        }
    }
}
