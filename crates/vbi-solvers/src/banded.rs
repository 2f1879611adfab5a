//! Symmetric banded matrices (lower-band storage) with a banded Cholesky factorization.
//!
//! Storage and work are O(n·kd) and O(n·kd²), so a beam of 1000 elements (kd = 3) costs little.

use vbi_core::{Error, Result};

/// A symmetric n×n matrix with half-bandwidth `kd` (A(i,j) = 0 for |i − j| > kd), lower band stored.
#[derive(Clone, Debug, PartialEq)]
pub struct SymBanded {
    n: usize,
    kd: usize,
    /// data[i·(kd+1) + k] = A(i, i − k), k = 0..=kd.
    data: Vec<f64>,
}

impl SymBanded {
    /// The zero matrix.
    pub fn zeros(n: usize, kd: usize) -> Self {
        SymBanded {
            n,
            kd,
            data: vec![0.0; n * (kd + 1)],
        }
    }
    pub fn dim(&self) -> usize {
        self.n
    }
    pub fn bandwidth(&self) -> usize {
        self.kd
    }
    fn slot(&self, i: usize, j: usize) -> Option<usize> {
        let (r, c) = if i >= j { (i, j) } else { (j, i) };
        (r < self.n && r - c <= self.kd).then(|| r * (self.kd + 1) + (r - c))
    }
    /// A(i, j) (zero outside the band).
    pub fn get(&self, i: usize, j: usize) -> f64 {
        self.slot(i, j).map_or(0.0, |s| self.data[s])
    }
    /// A(i, j) += v (and so A(j, i)). Errors when (i, j) lies outside the band.
    pub fn add(&mut self, i: usize, j: usize, v: f64) -> Result<()> {
        let s = self.slot(i, j).ok_or_else(|| {
            Error::Solver(format!(
                "entry ({i}, {j}) outside the band (n = {}, kd = {})",
                self.n, self.kd
            ))
        })?;
        self.data[s] += v;
        Ok(())
    }
    /// out = A x.
    pub fn mul(&self, x: &[f64], out: &mut [f64]) {
        out[..self.n].fill(0.0);
        self.mul_add(1.0, x, out);
    }
    /// out += s · A x.
    pub fn mul_add(&self, s: f64, x: &[f64], out: &mut [f64]) {
        let w = self.kd + 1;
        for i in 0..self.n {
            let row = &self.data[i * w..(i + 1) * w];
            let mut acc = row[0] * x[i];
            for (k, r) in row.iter().enumerate().take(self.kd.min(i) + 1).skip(1) {
                let j = i - k;
                acc += r * x[j];
                out[j] += s * r * x[i];
            }
            out[i] += s * acc;
        }
    }
    /// a·A + b·B + c·C for matrices of the same shape.
    pub fn combine(a: f64, ma: &Self, b: f64, mb: &Self, c: f64, mc: &Self) -> Result<Self> {
        if ma.n != mb.n || ma.n != mc.n || ma.kd != mb.kd || ma.kd != mc.kd {
            return Err(Error::Solver("banded matrices of different shapes".into()));
        }
        let data = (0..ma.data.len())
            .map(|i| a * ma.data[i] + b * mb.data[i] + c * mc.data[i])
            .collect();
        Ok(SymBanded {
            n: ma.n,
            kd: ma.kd,
            data,
        })
    }
    /// Dense copy (tests and small eigenproblems).
    pub fn to_dense(&self) -> nalgebra::DMatrix<f64> {
        nalgebra::DMatrix::from_fn(self.n, self.n, |i, j| self.get(i, j))
    }
    /// Cholesky factor L (A = L Lᵀ); errors when A is not positive definite.
    pub fn cholesky(&self) -> Result<BandedCholesky> {
        let (n, kd) = (self.n, self.kd);
        let w = kd + 1;
        let mut l = self.data.clone();
        let scale = self
            .data
            .iter()
            .step_by(w)
            .fold(0.0_f64, |m, d| m.max(d.abs()));
        for j in 0..n {
            // Diagonal.
            let mut s = l[j * w];
            for k in 1..=kd.min(j) {
                s -= l[j * w + k] * l[j * w + k];
            }
            if !s.is_finite() || s <= 1e-14 * scale {
                return Err(Error::Solver(format!(
                    "banded matrix is not positive definite (pivot {j} = {s:e})"
                )));
            }
            let d = s.sqrt();
            l[j * w] = d;
            // Column j below the diagonal: rows i = j+1 ..= j+kd.
            for i in j + 1..n.min(j + kd + 1) {
                let mut s = l[i * w + (i - j)];
                // Σ_{k} L(i,k) L(j,k) for k in max(i−kd, 0) .. j.
                for k in i.saturating_sub(kd)..j {
                    s -= l[i * w + (i - k)] * l[j * w + (j - k)];
                }
                l[i * w + (i - j)] = s / d;
            }
        }
        Ok(BandedCholesky { n, kd, l })
    }
}

/// The banded Cholesky factor of a [`SymBanded`] matrix.
#[derive(Clone, Debug, PartialEq)]
pub struct BandedCholesky {
    n: usize,
    kd: usize,
    l: Vec<f64>,
}

impl BandedCholesky {
    pub fn dim(&self) -> usize {
        self.n
    }
    /// Solves A x = b in place (b becomes x).
    pub fn solve_in_place(&self, b: &mut [f64]) {
        self.forward_in_place(b);
        self.backward_in_place(b);
    }
    /// Solves L y = b in place.
    pub fn forward_in_place(&self, b: &mut [f64]) {
        let (n, kd) = (self.n, self.kd);
        let w = kd + 1;
        for i in 0..n {
            let mut s = b[i];
            for (k, bk) in b.iter().enumerate().take(i).skip(i.saturating_sub(kd)) {
                s -= self.l[i * w + (i - k)] * bk;
            }
            b[i] = s / self.l[i * w];
        }
    }
    /// Solves Lᵀ x = y in place.
    pub fn backward_in_place(&self, b: &mut [f64]) {
        let (n, kd) = (self.n, self.kd);
        let w = kd + 1;
        for i in (0..n).rev() {
            let mut s = b[i];
            for (k, bk) in b.iter().enumerate().take(n.min(i + kd + 1)).skip(i + 1) {
                s -= self.l[k * w + (k - i)] * bk;
            }
            b[i] = s / self.l[i * w];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DVector;

    fn sample(n: usize, kd: usize) -> SymBanded {
        let mut a = SymBanded::zeros(n, kd);
        for i in 0..n {
            a.add(i, i, 10.0 + i as f64).unwrap();
            for k in 1..=kd.min(i) {
                a.add(i, i - k, 1.0 / (1.0 + k as f64 + 0.1 * i as f64))
                    .unwrap();
            }
        }
        a
    }

    #[test]
    fn cholesky_solve_and_product_match_dense() {
        for (n, kd) in [(1, 0), (7, 1), (20, 3), (9, 8)] {
            let a = sample(n, kd);
            let d = a.to_dense();
            let x: Vec<f64> = (0..n).map(|i| (i as f64 * 0.7).sin() + 0.2).collect();
            let mut ax = vec![0.0; n];
            a.mul(&x, &mut ax);
            let dx = &d * DVector::from_column_slice(&x);
            for i in 0..n {
                assert!((ax[i] - dx[i]).abs() < 1e-12 * (1.0 + dx[i].abs()));
            }
            let mut b = ax.clone();
            a.cholesky().unwrap().solve_in_place(&mut b);
            for i in 0..n {
                assert!((b[i] - x[i]).abs() < 1e-12, "n={n} kd={kd} i={i}");
            }
        }
    }

    #[test]
    fn indefinite_and_out_of_band_are_errors() {
        let mut a = SymBanded::zeros(3, 1);
        a.add(0, 0, 1.0).unwrap();
        a.add(1, 1, 1.0).unwrap();
        a.add(1, 0, 2.0).unwrap();
        a.add(2, 2, 1.0).unwrap();
        assert!(a.cholesky().is_err());
        assert!(a.add(2, 0, 1.0).is_err());
        assert_eq!(a.get(0, 2), 0.0);
    }
}
