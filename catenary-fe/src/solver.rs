//! Cholesky factorisation of the symmetric positive definite banded system matrices, in band
//! storage.
//!
//! The nodes are numbered along the line, so every matrix has a constant half-bandwidth bw (the
//! widest coupling actually present: 5 for the catenary) and its Cholesky factor L fits in the
//! same band: no fill outside it, and no ordering to compute. The factorisation costs
//! O(n·bw²) and a solve O(n·bw), on contiguous memory. A solve is a chain of dependent
//! unknowns, so its speed is the latency of one link: the layout below keeps each link to one
//! multiply and one subtraction, with the previous unknowns in registers.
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
    /// The solves use A = U·D·Uᵀ with U = L·diag(L)⁻¹ (unit lower triangular) and
    /// D = diag(L)²: a substitution then waits on the previous unknown for one multiply and one
    /// subtraction (with L itself, also for a multiply by 1 / L[j][j], or a division).
    /// U by columns, as `l`.
    ucol: Vec<f64>,
    /// U by rows, for the forward substitution: U[i][i − k] at `i·(bw + 1) + k`, 0 where
    /// i − k < 0.
    urow: Vec<f64>,
    /// 1 / D[j].
    inv_d: Vec<f64>,
}

impl SpdSolver {
    /// Factorises `a`; `what` names the matrix in the error when it is not positive definite.
    pub fn factor(a: &SymBand, what: &'static str) -> Result<Self, FeError> {
        let mut s = Self {
            n: a.n(),
            bw: a.occupied_bw(),
            l: Vec::new(),
            ucol: Vec::new(),
            urow: Vec::new(),
            inv_d: Vec::new(),
        };
        s.refactor(a, what)?;
        Ok(s)
    }

    /// Factorises new values of the same order in place.
    pub fn refactor(&mut self, a: &SymBand, what: &'static str) -> Result<(), FeError> {
        let n = a.n();
        self.refactor_changed(a, 0, n.saturating_sub(1), what)
            .map(|_| ())
    }

    /// As [`Self::refactor`] when `a` differs from the matrix factorised last only in columns
    /// `first..=last` (a dropper at DOFs c < m changes (c, c), (m, c), (m, m): c..=m), and bit
    /// for bit the same as a fresh factorisation. Returns the number of columns recomputed.
    ///
    /// Column j of L depends only on A's column j and L's bw columns before it. So columns
    /// before `first` are kept; and past `last`, once bw consecutive recomputed columns come
    /// out identical to the old ones (bits, and the pivots), every later column would too,
    /// and the rest is kept. In the mass-dominated effective matrix a change's effect on L
    /// decays geometrically: in the EN 50318 runs a refactorisation recomputes 64 of the 4804
    /// columns on average.
    pub fn refactor_changed(
        &mut self,
        a: &SymBand,
        first: usize,
        last: usize,
        what: &'static str,
    ) -> Result<usize, FeError> {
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
        self.inv_d.resize(n, 0.0);
        let (mut col, mut same, mut end) = (vec![0.0; w], 0usize, n);
        for j in first..n {
            let Some(inv_d) = self.column(a, j, &mut col) else {
                // Leave no half-updated factor that a later partial refactorisation could
                // build on.
                self.l.clear();
                return Err(FeError::NotPositiveDefinite { what });
            };
            let old = &mut self.l[j * w..j * w + w];
            same = if j > last && *old == col[..] && self.inv_d[j] == inv_d {
                same + 1
            } else {
                0
            };
            old.copy_from_slice(&col);
            self.inv_d[j] = inv_d;
            if same >= bw {
                end = j + 1;
                break;
            }
        }
        self.derive_unit_factor(first, end);
        Ok(end - first)
    }

    /// Column j of L into `col` (left-looking, from L's columns j − bw..j):
    /// L[i][j] = (A[i][j] − Σ_k L[i][k]·L[j][k]) / L[j][j], i = j..=j + bw, 0 past the end.
    /// Returns 1 / L[j][j]², or None when the pivot is not positive (not SPD, or NaN).
    fn column(&self, a: &SymBand, j: usize, col: &mut [f64]) -> Option<f64> {
        let (n, bw, w) = (self.n, self.bw, self.bw + 1);
        let l = &self.l;
        let last = (j + bw).min(n - 1);
        let mut inv_d = 0.0;
        for i in j..=last {
            let mut s = a.get(i, j);
            for k in i.saturating_sub(bw)..j {
                s -= l[k * w + (i - k)] * l[k * w + (j - k)];
            }
            if i == j {
                if s.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
                    return None;
                }
                col[0] = s.sqrt();
                inv_d = 1.0 / s;
            } else {
                col[i - j] = s / col[0];
            }
        }
        col[last - j + 1..].iter_mut().for_each(|v| *v = 0.0);
        Some(inv_d)
    }

    /// U's columns first..end from L's, and its rows that hold them.
    fn derive_unit_factor(&mut self, first: usize, end: usize) {
        let (n, w) = (self.n, self.bw + 1);
        self.ucol.resize(n * w, 0.0);
        for j in first..end {
            for k in 0..w {
                self.ucol[j * w + k] = self.l[j * w + k] / self.l[j * w];
            }
        }
        // Row i holds columns i − bw..=i.
        self.urow.resize(n * w, 0.0);
        for i in first..(end + w - 1).min(n) {
            for k in 0..w {
                self.urow[i * w + k] = if k <= i {
                    self.ucol[(i - k) * w + k]
                } else {
                    0.0
                };
            }
        }
    }

    /// Half-bandwidth of the factor.
    pub fn bw(&self) -> usize {
        self.bw
    }

    /// Solves A·x = b in place: U·z = b forward, then Uᵀ·x = D⁻¹·z backward. Each unknown is
    /// a dot product with the bw unknowns just before (after) it, farthest term first, so the
    /// chain from one unknown to the next is one multiply and one subtraction. The catenary's
    /// width (5) has a loop that keeps those unknowns in registers (an array window went
    /// through the stack and stalled on store forwarding); it does the same operations in the
    /// same order as the general loop (bit for bit).
    pub fn solve(&self, b: &mut [f64]) {
        match self.bw {
            5 => self.solve_bw5(b),
            _ => self.solve_any(b),
        }
    }

    /// [`Self::solve`] for bw = 5: z1..z5 (x1..x5) are the unknowns 1..5 places back (ahead).
    fn solve_bw5(&self, b: &mut [f64]) {
        let (mut z1, mut z2, mut z3, mut z4, mut z5) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for (r, bi) in self.urow.chunks_exact(6).zip(b.iter_mut()) {
            let z = *bi - r[5] * z5 - r[4] * z4 - r[3] * z3 - r[2] * z2 - r[1] * z1;
            *bi = z;
            (z5, z4, z3, z2, z1) = (z4, z3, z2, z1, z);
        }
        let (mut x1, mut x2, mut x3, mut x4, mut x5) = (0.0, 0.0, 0.0, 0.0, 0.0);
        let cols = self.ucol.chunks_exact(6).zip(b.iter_mut());
        for ((c, bj), inv) in cols.zip(&self.inv_d).rev() {
            let x = *bj * inv - c[5] * x5 - c[4] * x4 - c[3] * x3 - c[2] * x2 - c[1] * x1;
            *bj = x;
            (x5, x4, x3, x2, x1) = (x4, x3, x2, x1, x);
        }
    }

    /// [`Self::solve`] for any bw: the forward substitution column by column (each column's
    /// updates in the same order as the row form's sum).
    fn solve_any(&self, b: &mut [f64]) {
        let n = self.n;
        for j in 0..n {
            self.forward_column(b, j);
        }
        for j in (0..n).rev() {
            b[j] = self.backward_row(b, j);
        }
    }

    /// Forward substitution, column j: z_j = b[j] is final; pushes it into the rows below.
    fn forward_column(&self, b: &mut [f64], j: usize) {
        let (n, w) = (self.n, self.bw + 1);
        let zj = b[j];
        let last = (j + self.bw).min(n - 1);
        for (i, uij) in (j + 1..=last).zip(&self.ucol[j * w + 1..j * w + w]) {
            b[i] -= uij * zj;
        }
    }

    /// Backward substitution, unknown j, from z_j in b[j] and the unknowns after it.
    fn backward_row(&self, b: &[f64], j: usize) -> f64 {
        let (n, w) = (self.n, self.bw + 1);
        let col = &self.ucol[j * w..j * w + w];
        let last = (j + self.bw).min(n - 1);
        let mut s = b[j] * self.inv_d[j];
        for k in (1..=last - j).rev() {
            s -= col[k] * b[j + k];
        }
        s
    }

    /// Solves A·x = f for a load f on a few DOFs (`dofs`, weights `w`), computing x only where
    /// it is not negligible: the response of the stiff, mass-dominated effective matrix to a
    /// point load decays geometrically away from it, so past some tens of elements it is below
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
        // Forward: z is 0 before d0 (the load starts there).
        let (mut peak, mut quiet, mut hi) = (0.0f64, 0usize, n);
        for j in d0..n {
            self.forward_column(x, j);
            let zj = x[j].abs();
            peak = peak.max(zj);
            quiet = if zj <= rel_tol * peak { quiet + 1 } else { 0 };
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
            let xj = self.backward_row(x, j);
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
#[path = "tests/solver.rs"]
mod tests;
