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
    /// Half-bandwidth of L: A's occupied bandwidth ([`SymBand::occupied_bw`]), which L does not
    /// exceed (no fill outside the band).
    bw: usize,
    /// L's lower band column by column, as [`SymBand`] stores A: L[i][j] at
    /// `j·(bw + 1) + (i − j)` for j ≤ i ≤ j + bw.
    l: Vec<f64>,
    /// 1 / L[j][j]: the substitutions multiply instead of divide, which takes the division's
    /// latency off their dependency chain (each unknown waits on the previous one).
    inv_diag: Vec<f64>,
    /// L again row by row, for the forward substitution: L[i][i − k] at `i·(bw + 1) + k`,
    /// 0 where i − k < 0.
    lrow: Vec<f64>,
}

impl SpdSolver {
    /// Factorises `a`; `what` names the matrix in the error when it is not positive definite.
    pub fn factor(a: &SymBand, what: &'static str) -> Result<Self, FeError> {
        let mut s = Self {
            n: a.n(),
            bw: a.occupied_bw(),
            l: Vec::new(),
            inv_diag: Vec::new(),
            lrow: Vec::new(),
        };
        s.refactor(a, what)?;
        Ok(s)
    }

    /// Factorises new values of the same order in place (a dropper going slack or taut).
    pub fn refactor(&mut self, a: &SymBand, what: &'static str) -> Result<(), FeError> {
        self.refactor_from(a, 0, what)
    }

    /// As [`Self::refactor`] when `a` differs from the matrix factorised last only in entries
    /// (i, j) with i, j ≥ `first`: column j of L depends only on A's columns ≤ j, so columns
    /// before `first` are kept, and the result is bit for bit a fresh factorisation. (A dropper
    /// at DOFs c < m changes (c, c), (m, c), (m, m): `first` = c.)
    pub fn refactor_from(
        &mut self,
        a: &SymBand,
        first: usize,
        what: &'static str,
    ) -> Result<(), FeError> {
        let (n, bw) = (a.n(), a.occupied_bw());
        let w = bw + 1;
        let first = if (n, bw) == (self.n, self.bw) && self.l.len() == n * w {
            first.min(n)
        } else {
            0
        };
        self.n = n;
        self.bw = bw;
        self.l.resize(n * w, 0.0);
        self.inv_diag.resize(n, 0.0);
        let l = &mut self.l;
        // Left-looking, column j from the columns k ∈ [j − bw, j) already done:
        // L[i][j] = (A[i][j] − Σ_k L[i][k]·L[j][k]) / L[j][j], i = j..=j + bw.
        for j in first..n {
            let last = (j + bw).min(n - 1);
            for i in j..=last {
                let mut s = a.get(i, j);
                for k in i.saturating_sub(bw)..j {
                    s -= l[k * w + (i - k)] * l[k * w + (j - k)];
                }
                if i == j {
                    // Not positive: not SPD (or NaN in the data).
                    if s.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
                        // Leave no half-updated factor that a later partial refactorisation
                        // could build on.
                        self.l.clear();
                        return Err(FeError::NotPositiveDefinite { what });
                    }
                    l[j * w] = s.sqrt();
                    self.inv_diag[j] = 1.0 / l[j * w];
                } else {
                    l[j * w + (i - j)] = s / l[j * w];
                }
            }
            for i in last + 1..j + w {
                l[j * w + (i - j)] = 0.0;
            }
        }
        // Rows before `first` hold only columns before it: unchanged.
        self.lrow.resize(n * w, 0.0);
        for i in first..n {
            for k in 0..w {
                self.lrow[i * w + k] = if k <= i { l[(i - k) * w + k] } else { 0.0 };
            }
        }
        Ok(())
    }

    /// Half-bandwidth of the factor.
    pub fn bw(&self) -> usize {
        self.bw
    }

    /// Solves A·x = b in place: L·y = b forward, then Lᵀ·x = y backward. Each unknown is a
    /// dot product with the bw unknowns just before (after) it, farthest term first, so the
    /// chain from one unknown to the next is one multiply–subtract–multiply. The catenary's
    /// width (5) has a loop that keeps those unknowns in registers (an array window went
    /// through the stack and stalled on store forwarding); it does the same operations in the
    /// same order as the general loop (bit for bit).
    pub fn solve(&self, b: &mut [f64]) {
        match self.bw {
            5 => self.solve_bw5(b),
            _ => self.solve_any(b),
        }
    }

    /// [`Self::solve`] for bw = 5: y1..y5 are the unknowns 1..5 places back (ahead).
    fn solve_bw5(&self, b: &mut [f64]) {
        let (mut y1, mut y2, mut y3, mut y4, mut y5) = (0.0, 0.0, 0.0, 0.0, 0.0);
        let rows = self.lrow.chunks_exact(6).zip(b.iter_mut());
        for ((r, bi), inv) in rows.zip(&self.inv_diag) {
            let s = *bi - r[5] * y5 - r[4] * y4 - r[3] * y3 - r[2] * y2 - r[1] * y1;
            let y = s * inv;
            *bi = y;
            (y5, y4, y3, y2, y1) = (y4, y3, y2, y1, y);
        }
        let (mut x1, mut x2, mut x3, mut x4, mut x5) = (0.0, 0.0, 0.0, 0.0, 0.0);
        let cols = self.l.chunks_exact(6).zip(b.iter_mut());
        for ((c, bj), inv) in cols.zip(&self.inv_diag).rev() {
            let s = *bj - c[5] * x5 - c[4] * x4 - c[3] * x3 - c[2] * x2 - c[1] * x1;
            let x = s * inv;
            *bj = x;
            (x5, x4, x3, x2, x1) = (x4, x3, x2, x1, x);
        }
    }

    /// [`Self::solve`] for any bw: the forward substitution column by column (each column's
    /// updates in the same order as the row form's sum).
    fn solve_any(&self, b: &mut [f64]) {
        let (n, w) = (self.n, self.bw + 1);
        let l = &self.l;
        for j in 0..n {
            let col = &l[j * w..j * w + w];
            let yj = b[j] * self.inv_diag[j];
            b[j] = yj;
            let last = (j + self.bw).min(n - 1);
            for (i, lij) in (j + 1..=last).zip(&col[1..]) {
                b[i] -= lij * yj;
            }
        }
        self.backward(b, 0, n);
    }

    /// Lᵀ·x = y for the unknowns j ∈ [lo, hi), the ones from hi on taken as they are in b.
    fn backward(&self, b: &mut [f64], lo: usize, hi: usize) {
        let (n, w) = (self.n, self.bw + 1);
        for j in (lo..hi).rev() {
            let col = &self.l[j * w..j * w + w];
            let last = (j + self.bw).min(n - 1);
            let mut s = b[j];
            for k in (1..=last - j).rev() {
                s -= col[k] * b[j + k];
            }
            b[j] = s * self.inv_diag[j];
        }
    }

    /// Solves A·x = f for a load f on a few DOFs (`dofs`, weights `w`), computing x only where
    /// it is not negligible: the response of the stiff, mass-dominated effective matrix to a
    /// point load decays geometrically away from it, so past a few elements it is below
    /// `rel_tol` of its peak and is taken as 0. `x` must be all zero on entry; returns the
    /// range [lo, hi) written, x is zero outside it.
    ///
    /// Where the decay is slow the substitutions simply run on to the ends (then exact).
    /// A run of bw + 1 negligible values stops each substitution: the next value is a
    /// combination of those bw + 1 and the (zero) load, so it is negligible too.
    pub fn solve_local(
        &self,
        dofs: &[usize],
        w: &[f64],
        x: &mut [f64],
        rel_tol: f64,
    ) -> (usize, usize) {
        let (n, bw) = (self.n, self.bw);
        let (Some(&d0), Some(&d1)) = (dofs.iter().min(), dofs.iter().max()) else {
            return (0, 0);
        };
        for (&d, &v) in dofs.iter().zip(w) {
            x[d] += v;
        }
        let width = self.bw + 1;
        // Forward: y is 0 before d0 (the load starts there).
        let (mut peak, mut quiet, mut hi) = (0.0f64, 0usize, n);
        for j in d0..n {
            let col = &self.l[j * width..j * width + width];
            let yj = x[j] * self.inv_diag[j];
            x[j] = yj;
            let last = (j + bw).min(n - 1);
            for (i, lij) in (j + 1..=last).zip(&col[1..]) {
                x[i] -= lij * yj;
            }
            peak = peak.max(yj.abs());
            quiet = if yj.abs() <= rel_tol * peak {
                quiet + 1
            } else {
                0
            };
            if j >= d1 && quiet > bw {
                hi = j + 1;
                // Drop the partial sums already pushed past the cut.
                for v in &mut x[hi..(hi + bw).min(n)] {
                    *v = 0.0;
                }
                break;
            }
        }
        // Backward: down from the cut, on below d0 until the values are negligible.
        let (mut peak, mut quiet, mut lo) = (0.0f64, 0usize, 0);
        for j in (0..hi).rev() {
            let col = &self.l[j * width..j * width + width];
            let last = (j + bw).min(n - 1);
            let mut s = x[j];
            for k in (1..=last - j).rev() {
                s -= col[k] * x[j + k];
            }
            let xj = s * self.inv_diag[j];
            x[j] = xj;
            peak = peak.max(xj.abs());
            quiet = if xj.abs() <= rel_tol * peak {
                quiet + 1
            } else {
                0
            };
            if j < d0 && quiet > bw {
                lo = j;
                break;
            }
        }
        (lo, hi)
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

    /// A mass-dominated matrix like the catenary's effective one: a large diagonal and weak
    /// couplings, so the point-load response decays by orders of magnitude per band.
    fn stiff_band(n: usize, bw: usize, coupling: f64) -> SymBand {
        let mut a = SymBand::zeros(n, bw);
        for j in 0..n {
            for i in j + 1..(j + bw + 1).min(n) {
                a.add(i, j, -coupling * (1.0 + 0.3 * ((i + j) as f64).sin()));
            }
            a.add(j, j, 1.0);
        }
        a
    }

    #[test]
    fn a_local_point_load_solve_matches_the_full_solve() {
        // Fast decay (truncated well inside) and slow decay (runs to the ends).
        for (coupling, n, expect_truncated) in [(0.01, 2000, true), (0.07, 200, false)] {
            let bw = 5;
            let a = stiff_band(n, bw, coupling);
            let s = SpdSolver::factor(&a, "test").unwrap();
            let m = n / 2;
            let dofs = [m, m + 1, m + 4, m + 5];
            let w = [0.3, -0.02, 0.7, 0.05];
            let mut full = vec![0.0; n];
            for (&d, &v) in dofs.iter().zip(&w) {
                full[d] += v;
            }
            s.solve(&mut full);
            let mut x = vec![0.0; n];
            let (lo, hi) = s.solve_local(&dofs, &w, &mut x, 1e-30);
            assert!(x[..lo].iter().chain(&x[hi..]).all(|&v| v == 0.0));
            let peak = full.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let err = full
                .iter()
                .zip(&x)
                .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
            assert!(err <= 1e-15 * peak, "coupling {coupling}: error {err}");
            assert_eq!(
                hi - lo < n / 2,
                expect_truncated,
                "coupling {coupling}: [{lo}, {hi})"
            );
        }
    }

    #[test]
    fn a_partial_refactorisation_is_a_fresh_one_bit_for_bit() {
        let a = stiff_band(300, 5, 0.05);
        let mut s = SpdSolver::factor(&a, "test").unwrap();
        let mut a2 = a.clone();
        a2.add(120, 120, 0.5);
        a2.add(122, 120, -0.25);
        a2.add(122, 122, 0.5);
        s.refactor_from(&a2, 120, "test").unwrap();
        let fresh = SpdSolver::factor(&a2, "test").unwrap();
        assert_eq!(s.l, fresh.l);
        assert_eq!(s.inv_diag, fresh.inv_diag);
        // Starting too late would keep stale columns: the check can fail.
        let mut late = SpdSolver::factor(&a, "test").unwrap();
        late.refactor_from(&a2, 121, "test").unwrap();
        assert_ne!(late.l, fresh.l);
    }

    #[test]
    fn the_factor_uses_the_occupied_bandwidth() {
        let mut a = SymBand::zeros(20, 7);
        for j in 0..20 {
            a.add(j, j, 4.0);
            if j + 3 < 20 {
                a.add(j + 3, j, 1.0);
            }
        }
        let s = SpdSolver::factor(&a, "test").unwrap();
        assert_eq!(s.bw(), 3);
        let mut x = vec![1.0; 20];
        s.solve(&mut x);
        let dense = DMatrix::from_fn(20, 20, |i, j| a.get(i, j));
        let r = dense * DVector::from_vec(x) - DVector::from_element(20, 1.0);
        assert!(r.amax() < 1e-14, "residual {}", r.amax());
    }

    #[test]
    fn the_width_5_solve_is_the_general_one_bit_for_bit() {
        let s = SpdSolver::factor(&band(300, 5, 16), "test").unwrap();
        let b: Vec<f64> = (0..300).map(|i| (i as f64 * 0.3).cos()).collect();
        let (mut x, mut y) = (b.clone(), b);
        s.solve(&mut x);
        s.solve_any(&mut y);
        assert_eq!(x, y);
    }
}
