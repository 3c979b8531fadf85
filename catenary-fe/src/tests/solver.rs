//! Unit tests of `src/solver.rs`.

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
    let a = stiff_band(3000, 5, 0.01);
    let mut s = SpdSolver::factor(&a, "test").unwrap();
    let mut a2 = a.clone();
    a2.add(1200, 1200, 0.5);
    a2.add(1202, 1200, -0.25);
    a2.add(1202, 1202, 0.5);
    let done = s.refactor_changed(&a2, 1200, 1202, "test").unwrap();
    let fresh = SpdSolver::factor(&a2, "test").unwrap();
    assert_eq!(s.l, fresh.l);
    assert_eq!((&s.ucol, &s.urow), (&fresh.ucol, &fresh.urow));
    assert_eq!(s.inv_d, fresh.inv_d);
    assert!(
        done < 200,
        "stops once the columns repeat: {done} recomputed"
    );
    // Starting too late would keep stale columns: the check can fail.
    let mut late = SpdSolver::factor(&a, "test").unwrap();
    late.refactor_changed(&a2, 1201, 1202, "test").unwrap();
    assert_ne!(late.l, fresh.l);
    // With slow decay it runs on to the end, still exact.
    let b = stiff_band(300, 5, 0.07);
    let mut b2 = b.clone();
    b2.add(100, 100, 0.5);
    let mut s = SpdSolver::factor(&b, "test").unwrap();
    s.refactor_changed(&b2, 100, 100, "test").unwrap();
    assert_eq!(s.l, SpdSolver::factor(&b2, "test").unwrap().l);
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
