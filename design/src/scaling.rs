//! State scaling for the LMI solves (ERRATA 9).
//!
//! In raw units the entries of the PAC matrices span 1e-2 … 1e4 and the LMIs are numerically
//! unsolvable. We solve in coordinates z_s = T·z with a diagonal T derived from the data in two
//! stages: (1) an Osborne balancing of A(K0) in powers of two (the integrator state, which has an
//! empty column, is scaled so that its row has the size of A's spectral radius); (2) after a first
//! solve, T is refined by the square roots of the solution's diagonal so that the final solve sees
//! a unit-diagonal matrix variable. Congruence preserves definiteness, so mapping back is exact.

use nalgebra::{DMatrix, DVector};

/// Diagonal d (powers of two) such that diag(d)⁻¹·A·diag(d) has balanced row and column norms
/// (Osborne's iteration, as LAPACK's xGEBAL without permutations). States whose off-diagonal row
/// or column is empty keep d = 1.
pub fn balance(a: &DMatrix<f64>) -> DVector<f64> {
    let n = a.nrows();
    let mut b = a.clone();
    let mut d = DVector::from_element(n, 1.0);
    for _sweep in 0..100 {
        let mut changed = false;
        for i in 0..n {
            let c: f64 = (0..n).filter(|&j| j != i).map(|j| b[(j, i)].abs()).sum();
            let r: f64 = (0..n).filter(|&j| j != i).map(|j| b[(i, j)].abs()).sum();
            if c == 0.0 || r == 0.0 {
                continue;
            }
            // Scaling column i by f and row i by 1/f balances them when f = sqrt(r / c).
            let f = 2f64.powi((0.5 * (r / c).log2()).round() as i32);
            if f != 1.0 && c * f + r / f < 0.95 * (c + r) {
                for j in 0..n {
                    b[(j, i)] *= f;
                    b[(i, j)] /= f;
                }
                d[i] *= f;
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
    d
}

/// Largest eigenvalue modulus of a square matrix.
pub fn spectral_radius(a: &DMatrix<f64>) -> f64 {
    a.complex_eigenvalues()
        .iter()
        .map(|l| l.norm())
        .fold(0.0, f64::max)
}

/// Diagonal matrix from a vector.
pub fn diag(v: &DVector<f64>) -> DMatrix<f64> {
    DMatrix::from_diagonal(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn balancing_equalises_row_and_column_norms() {
        let a = DMatrix::from_row_slice(3, 3, &[1.0, 1e4, 0.0, 1e-4, 1.0, 1e3, 0.0, 1e-3, 1.0]);
        let d = balance(&a);
        let b = DMatrix::from_diagonal(&d.map(|x| 1.0 / x)) * &a * DMatrix::from_diagonal(&d);
        for i in 0..3 {
            let c: f64 = (0..3).filter(|&j| j != i).map(|j| b[(j, i)].abs()).sum();
            let r: f64 = (0..3).filter(|&j| j != i).map(|j| b[(i, j)].abs()).sum();
            assert!(r / c < 4.0 && c / r < 4.0, "row {r} column {c}");
        }
        // Similarity: eigenvalues unchanged.
        let (ea, eb) = (spectral_radius(&a), spectral_radius(&b));
        assert!((ea - eb).abs() < 1e-9 * ea);
        // Powers of two only: exact in floating point.
        assert!(d.iter().all(|x| x.log2().fract() == 0.0));
    }
}
