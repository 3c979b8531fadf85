//! Small dense helpers shared by the syntheses and their checks.

use nalgebra::{DMatrix, SMatrix};

/// Converts a fixed-size matrix to a dynamic one.
pub fn dyn_of<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> DMatrix<f64> {
    DMatrix::from_column_slice(R, C, m.as_slice())
}

/// (min, max) eigenvalue of a symmetric matrix.
pub fn sym_eig_range(m: &DMatrix<f64>) -> (f64, f64) {
    let sym = (m + m.transpose()) * 0.5;
    let e = sym.symmetric_eigen().eigenvalues;
    (e.min(), e.max())
}

/// Eigenvalues of a general square matrix as [re, im], sorted by real part then imaginary part
/// so that reports are reproducible.
pub fn eigenvalues(m: &DMatrix<f64>) -> Vec<[f64; 2]> {
    let mut v: Vec<[f64; 2]> = m
        .complex_eigenvalues()
        .iter()
        .map(|l| [l.re, l.im])
        .collect();
    v.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    v
}

/// (min, max) real part of a set of eigenvalues.
pub fn real_range(eigs: &[[f64; 2]]) -> (f64, f64) {
    eigs.iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), e| {
            (lo.min(e[0]), hi.max(e[0]))
        })
}

/// Inverse of a symmetric positive definite matrix by Cholesky; None when not positive definite.
pub fn spd_inverse(m: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let sym = (m + m.transpose()) * 0.5;
    sym.cholesky().map(|c| c.inverse())
}
