//! Cholesky factorisation of the symmetric positive definite banded system matrices, in band
//! storage.
//!
//! The nodes are numbered along the line, so every matrix has a constant half-bandwidth bw (7)
//! and its Cholesky factor L fits in the same band: no fill outside it, and no ordering to
//! compute. The factorisation costs O(n·bw²) and a solve O(n·bw), on contiguous memory.
//!
//! Why this is written here rather than taken from a crate:
//! - **Speed.** `nalgebra-sparse`'s `CscCholesky`, used before, is a general sparse code. Its
//!   triangular solves search each column for its diagonal and go through generic views. They
//!   took 62 % of an EN 50318 run (perf, `orchestrator validate en50318`), about 5× the cost
//!   of a band solve.
//! - **Reproducibility.** LAPACK's `dpbtrf`/`dpbtrs` from the OpenBLAS we link would be fast,
//!   but OpenBLAS picks its kernels by CPU, and with them their rounding. A plant whose results
//!   depend on the CPU could not be replayed bit for bit on another machine (the design's
//!   solver already cannot; see `lmi::blas_kernel`). These loops are plain IEEE arithmetic in a
//!   fixed order, the same on every x86-64 and in every process.

use crate::band::SymBand;
use crate::error::FeError;

/// A factorised SPD banded matrix A = L·Lᵀ.
#[derive(Debug, Clone)]
pub struct SpdSolver {
    n: usize,
    bw: usize,
    /// L's lower band column by column, as [`SymBand`] stores A: L[i][j] at
    /// `j·(bw + 1) + (i − j)` for j ≤ i ≤ j + bw.
    l: Vec<f64>,
}

impl SpdSolver {
    /// Factorises `a`; `what` names the matrix in the error when it is not positive definite.
    pub fn factor(a: &SymBand, what: &'static str) -> Result<Self, FeError> {
        let mut s = Self {
            n: a.n(),
            bw: a.bw(),
            l: Vec::new(),
        };
        s.refactor(a, what)?;
        Ok(s)
    }

    /// Factorises new values of the same shape in place (a dropper going slack or taut).
    pub fn refactor(&mut self, a: &SymBand, what: &'static str) -> Result<(), FeError> {
        let (n, bw) = (a.n(), a.bw());
        debug_assert_eq!((n, bw), (self.n, self.bw));
        let w = bw + 1;
        self.l.clear();
        self.l.resize(n * w, 0.0);
        let l = &mut self.l;
        // Left-looking, column j from the columns k ∈ [j − bw, j) already done:
        // L[i][j] = (A[i][j] − Σ_k L[i][k]·L[j][k]) / L[j][j], i = j..=j + bw.
        for j in 0..n {
            let last = (j + bw).min(n - 1);
            for i in j..=last {
                let mut s = a.get(i, j);
                for k in i.saturating_sub(bw)..j {
                    s -= l[k * w + (i - k)] * l[k * w + (j - k)];
                }
                if i == j {
                    // Not positive: not SPD (or NaN in the data).
                    if s.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
                        return Err(FeError::NotPositiveDefinite { what });
                    }
                    l[j * w] = s.sqrt();
                } else {
                    l[j * w + (i - j)] = s / l[j * w];
                }
            }
        }
        Ok(())
    }

    /// Solves A·x = b and A·x′ = b′ in place in one pass over L: the two substitutions'
    /// dependency chains interleave (a substitution waits on each division), so two
    /// right-hand sides cost little more than one. Bit for bit the same as two [`Self::solve`]s.
    pub fn solve_pair(&self, b: &mut [f64], b2: &mut [f64]) {
        let (n, w) = (self.n, self.bw + 1);
        let l = &self.l;
        for j in 0..n {
            let col = &l[j * w..j * w + w];
            let (yj, y2j) = (b[j] / col[0], b2[j] / col[0]);
            b[j] = yj;
            b2[j] = y2j;
            let last = (j + self.bw).min(n - 1);
            for (i, lij) in (j + 1..=last).zip(&col[1..]) {
                b[i] -= lij * yj;
                b2[i] -= lij * y2j;
            }
        }
        for j in (0..n).rev() {
            let col = &l[j * w..j * w + w];
            let last = (j + self.bw).min(n - 1);
            let (mut s, mut s2) = (b[j], b2[j]);
            for (i, lij) in (j + 1..=last).zip(&col[1..]) {
                s -= lij * b[i];
                s2 -= lij * b2[i];
            }
            b[j] = s / col[0];
            b2[j] = s2 / col[0];
        }
    }

    /// Solves A·x = b in place: L·y = b forward, then Lᵀ·x = y backward, each column of L read
    /// contiguously.
    pub fn solve(&self, b: &mut [f64]) {
        let (n, w) = (self.n, self.bw + 1);
        let l = &self.l;
        for j in 0..n {
            let col = &l[j * w..j * w + w];
            let yj = b[j] / col[0];
            b[j] = yj;
            let last = (j + self.bw).min(n - 1);
            for (i, lij) in (j + 1..=last).zip(&col[1..]) {
                b[i] -= lij * yj;
            }
        }
        for j in (0..n).rev() {
            let col = &l[j * w..j * w + w];
            let last = (j + self.bw).min(n - 1);
            let mut s = b[j];
            for (i, lij) in (j + 1..=last).zip(&col[1..]) {
                s -= lij * b[i];
            }
            b[j] = s / col[0];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};

    /// A random-looking SPD band matrix: diagonally dominant with band entries of both signs.
    fn band(n: usize, bw: usize, seed: u64) -> SymBand {
        let mut a = SymBand::zeros(n, bw);
        let mut x = seed;
        let mut next = || {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((x >> 11) as f64 / (1u64 << 53) as f64) - 0.5
        };
        for j in 0..n {
            for i in j + 1..(j + bw + 1).min(n) {
                a.add(i, j, next());
            }
            a.add(j, j, 2.0 * bw as f64 + 1.0 + next());
        }
        a
    }

    fn dense(a: &SymBand) -> DMatrix<f64> {
        DMatrix::from_fn(a.n(), a.n(), |i, j| a.get(i, j))
    }

    #[test]
    fn solves_like_a_dense_cholesky_of_the_same_matrix() {
        for (n, bw, seed) in [(1, 0, 1), (5, 1, 2), (40, 7, 3), (200, 7, 4), (30, 12, 5)] {
            let a = band(n, bw, seed);
            let b = DVector::from_fn(n, |i, _| (i as f64 * 0.37).sin());
            let mut x = b.as_slice().to_vec();
            SpdSolver::factor(&a, "test").unwrap().solve(&mut x);
            let reference = dense(&a).cholesky().unwrap().solve(&b);
            let err = (DVector::from_vec(x.clone()) - &reference).amax();
            assert!(
                err < 1e-12 * reference.amax().max(1.0),
                "n {n} bw {bw}: {err}"
            );
            // And the residual of the system itself.
            let r = dense(&a) * DVector::from_vec(x) - &b;
            assert!(r.amax() < 1e-12, "n {n} bw {bw}: residual {}", r.amax());
        }
    }

    #[test]
    fn a_pair_solve_is_two_solves_bit_for_bit() {
        let a = band(300, 7, 10);
        let s = SpdSolver::factor(&a, "test").unwrap();
        let mut x: Vec<f64> = (0..300).map(|i| (i as f64).cos()).collect();
        let mut y: Vec<f64> = (0..300).map(|i| (i as f64 * 0.1).sin()).collect();
        let (mut x1, mut y1) = (x.clone(), y.clone());
        s.solve(&mut x1);
        s.solve(&mut y1);
        s.solve_pair(&mut x, &mut y);
        assert_eq!((x, y), (x1, y1));
    }

    #[test]
    fn refactor_takes_the_new_values() {
        let (a, a2) = (band(50, 7, 6), band(50, 7, 7));
        let mut s = SpdSolver::factor(&a, "test").unwrap();
        s.refactor(&a2, "test").unwrap();
        let mut x = vec![1.0; 50];
        s.solve(&mut x);
        let mut y = vec![1.0; 50];
        SpdSolver::factor(&a2, "test").unwrap().solve(&mut y);
        assert_eq!(
            x, y,
            "a refactorisation is a fresh factorisation, bit for bit"
        );
    }

    #[test]
    fn a_matrix_that_is_not_positive_definite_is_refused_by_name() {
        let mut a = band(10, 2, 8);
        a.add(4, 4, -100.0);
        let e = SpdSolver::factor(&a, "static stiffness").unwrap_err();
        assert!(e.to_string().contains("static stiffness"), "{e}");
        let mut nan = band(10, 2, 9);
        nan.add(3, 3, f64::NAN);
        assert!(SpdSolver::factor(&nan, "mass").is_err());
    }
}
