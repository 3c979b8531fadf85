//! Symmetric banded storage for assembly and matrix–vector products. Nodes are numbered along
//! the line and both wires' DOFs of one node are adjacent, so every element, dropper and support
//! couples DOFs at most 7 apart: the half-bandwidth is small and constant.

/// Symmetric matrix with half-bandwidth `bw`; stores the lower band column by column.
#[derive(Debug, Clone, PartialEq)]
pub struct SymBand {
    n: usize,
    bw: usize,
    data: Vec<f64>,
}

impl SymBand {
    /// Zero matrix of order n and half-bandwidth bw.
    pub fn zeros(n: usize, bw: usize) -> Self {
        Self {
            n,
            bw,
            data: vec![0.0; n * (bw + 1)],
        }
    }

    /// Order of the matrix.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Half-bandwidth.
    pub fn bw(&self) -> usize {
        self.bw
    }

    fn idx(&self, i: usize, j: usize) -> usize {
        let (i, j) = if i >= j { (i, j) } else { (j, i) };
        debug_assert!(i - j <= self.bw && i < self.n);
        j * (self.bw + 1) + (i - j)
    }

    /// The widest coupling actually present: the largest i − j with a nonzero (i, j). The
    /// catenary's matrices are stored with bw = 7 but couple DOFs at most 5 apart, and a
    /// Cholesky factor has no fill outside that, so solvers can skip the two empty diagonals.
    pub fn occupied_bw(&self) -> usize {
        let w = self.bw + 1;
        (0..w)
            .rev()
            .find(|&k| (0..self.n).any(|j| self.data[j * w + k] != 0.0))
            .unwrap_or(0)
    }

    /// Entry (i, j); zero outside the band.
    pub fn get(&self, i: usize, j: usize) -> f64 {
        if i.abs_diff(j) > self.bw || i >= self.n || j >= self.n {
            return 0.0;
        }
        self.data[self.idx(i, j)]
    }

    /// Sets (i, j) and, by symmetry, (j, i) to v.
    pub fn set(&mut self, i: usize, j: usize, v: f64) {
        let k = self.idx(i, j);
        self.data[k] = v;
    }

    /// Adds v to (i, j) and, by symmetry, (j, i).
    pub fn add(&mut self, i: usize, j: usize, v: f64) {
        let k = self.idx(i, j);
        self.data[k] += v;
    }

    /// Adds a 4×4 element matrix on the given global DOFs.
    pub fn add_elem(&mut self, dofs: [usize; 4], e: &[[f64; 4]; 4], scale: f64) {
        for a in 0..4 {
            for b in 0..=a {
                let (i, j) = (dofs[a], dofs[b]);
                let (i, j) = if i >= j { (i, j) } else { (j, i) };
                self.add(i, j, scale * e[a][b]);
            }
        }
    }

    /// Replaces row and column d by the identity (zero–one method for a fixed DOF).
    pub fn fix_dof(&mut self, d: usize) {
        let lo = d.saturating_sub(self.bw);
        let hi = (d + self.bw).min(self.n - 1);
        for i in lo..=hi {
            let k = self.idx(i, d);
            self.data[k] = 0.0;
        }
        let k = self.idx(d, d);
        self.data[k] = 1.0;
    }

    /// self = Σ cᵢ·Aᵢ over matrices of identical shape.
    pub fn linear_combination(terms: &[(f64, &SymBand)]) -> Self {
        let first = terms[0].1;
        let mut out = Self::zeros(first.n, first.bw);
        for (c, m) in terms {
            debug_assert_eq!((m.n, m.bw), (first.n, first.bw));
            for (o, v) in out.data.iter_mut().zip(&m.data) {
                *o += c * v;
            }
        }
        out
    }

    /// y = A·x (fixed summation order: deterministic).
    pub fn matvec(&self, x: &[f64], y: &mut [f64]) {
        y.iter_mut().for_each(|v| *v = 0.0);
        let w = self.bw + 1;
        for j in 0..self.n {
            let col = &self.data[j * w..(j + 1) * w];
            let xj = x[j];
            let mut acc = col[0] * xj;
            let kmax = self.bw.min(self.n - 1 - j);
            for k in 1..=kmax {
                let a = col[k];
                y[j + k] += a * xj;
                acc += a * x[j + k];
            }
            y[j] += acc;
        }
    }
}

/// Two symmetric band matrices of the same order applied together, y = A·p + B·q, by
/// diagonals: each occupied diagonal is a contiguous array, and a pass over it is a streaming
/// loop that the compiler vectorises (elementwise: every row's sum keeps one fixed order, so
/// the result does not depend on the vector width).
///
/// Why: the HHT right-hand side needs M·p + K·q every substep. The column-wise
/// [`SymBand::matvec`] updates each `y[i]` from 8 columns (a chain of read–modify–writes) and
/// multiplies all the band's zeros: the two wires are coupled only by the droppers, which are
/// in neither M nor K, so sub-diagonals 2, 6 and 7 are empty and skipped here. Rows go in
/// blocks that keep y, p and q in the L1 cache across the passes.
#[derive(Debug, Clone)]
pub struct BandPair {
    n: usize,
    /// Occupied diagonals d (0 first): A[j + d][j] at `a[k][j]`, j < n − d; B likewise.
    offsets: Vec<usize>,
    a: Vec<Vec<f64>>,
    b: Vec<Vec<f64>>,
}

/// Rows per block of [`BandPair::apply`]: 5 arrays of 512 doubles, 20 KiB.
const BLOCK: usize = 512;

impl BandPair {
    /// The occupied diagonals of A and B (same order).
    pub fn new(a: &SymBand, b: &SymBand) -> Self {
        assert_eq!(a.n, b.n, "BandPair of matrices of different order");
        let n = a.n;
        let bw = a.bw.max(b.bw).min(n.saturating_sub(1));
        let diag =
            |m: &SymBand, d: usize| -> Vec<f64> { (0..n - d).map(|j| m.get(j + d, j)).collect() };
        let mut pair = Self {
            n,
            offsets: Vec::new(),
            a: Vec::new(),
            b: Vec::new(),
        };
        for d in 0..=bw {
            let (da, db) = (diag(a, d), diag(b, d));
            if d == 0 || da.iter().chain(&db).any(|&v| v != 0.0) {
                pair.offsets.push(d);
                pair.a.push(da);
                pair.b.push(db);
            }
        }
        pair
    }

    /// y = A·p + B·q. Row i sums the diagonal term, then for each occupied d the terms at
    /// columns i − d and i + d.
    pub fn apply(&self, p: &[f64], q: &[f64], y: &mut [f64]) {
        let n = self.n;
        for lo in (0..n).step_by(BLOCK) {
            let hi = (lo + BLOCK).min(n);
            for (k, &d) in self.offsets.iter().enumerate() {
                let (a, b) = (&self.a[k], &self.b[k]);
                if d == 0 {
                    let r = lo..hi;
                    for (((yi, a), p), (b, q)) in y[r.clone()]
                        .iter_mut()
                        .zip(&a[r.clone()])
                        .zip(&p[r.clone()])
                        .zip(b[r.clone()].iter().zip(&q[r]))
                    {
                        *yi = a * p + b * q;
                    }
                    continue;
                }
                // Below the diagonal: row i, column i − d, value at index i − d.
                let s = lo.max(d).min(hi);
                let r = s - d..hi - d;
                accumulate(
                    &mut y[s..hi],
                    &a[r.clone()],
                    &p[r.clone()],
                    &b[r.clone()],
                    &q[r],
                );
                // Above: row i, column i + d, value at index i.
                let e = hi.min(n - d).max(lo);
                accumulate(
                    &mut y[lo..e],
                    &a[lo..e],
                    &p[lo + d..e + d],
                    &b[lo..e],
                    &q[lo + d..e + d],
                );
            }
        }
    }
}

/// y += a·p + b·q elementwise (all the same length).
fn accumulate(y: &mut [f64], a: &[f64], p: &[f64], b: &[f64], q: &[f64]) {
    for (((yi, a), p), (b, q)) in y.iter_mut().zip(a).zip(p).zip(b.iter().zip(q)) {
        *yi += a * p + b * q;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(n: usize, bw: usize, seed: f64) -> SymBand {
        let mut a = SymBand::zeros(n, bw);
        for j in 0..n {
            for i in j..(j + bw + 1).min(n) {
                // Leave some entries zero, as the wires' blocks do.
                if (i + 2 * j) % 3 != 1 {
                    a.add(i, j, ((i * 7 + j) as f64 * seed).sin());
                }
            }
        }
        a
    }

    #[test]
    fn a_pair_product_is_the_sum_of_the_two_products() {
        let (n, bw) = (37, 5);
        let (a, b) = (sample(n, bw, 0.3), sample(n, 3, 0.71));
        let p: Vec<f64> = (0..n).map(|i| (i as f64 * 0.9).cos()).collect();
        let q: Vec<f64> = (0..n).map(|i| 1.0 / (1.0 + i as f64)).collect();
        let mut y = vec![f64::NAN; n];
        BandPair::new(&a, &b).apply(&p, &q, &mut y);
        for (i, yi) in y.iter().enumerate() {
            // Dense reference straight from the entries.
            let r: f64 = (0..n)
                .map(|j| a.get(i, j) * p[j] + b.get(i, j) * q[j])
                .sum();
            assert!((yi - r).abs() < 1e-13, "row {i}: {yi} vs {r}");
        }
    }

    #[test]
    fn the_occupied_bandwidth_ignores_empty_diagonals() {
        let mut a = SymBand::zeros(10, 7);
        assert_eq!(a.occupied_bw(), 0);
        a.add(8, 3, 1.0);
        a.add(2, 2, 1.0);
        assert_eq!(a.occupied_bw(), 5);
    }
}
