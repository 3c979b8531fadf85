//! Unit tests of `src/receptance.rs`.

use super::*;
use crate::beam;

/// Data: a pinned string (EI = 0, the contact wire's T = 20 kN and ρ = 1.35 kg/m, 60 m in
/// 240 elements, no damping), driven at mid-span. Reference: each half is a string fixed at
/// its far end, so D(ω) = 2·T·κ·cot(κL/2) with κ = ω/√(T/ρ) (4T/L at ω = 0); frequencies
/// away from the modes (odd modes at n·1.014 Hz make D zero, even ones infinite), 0–10 Hz.
/// Tolerance 1.5 %: the C¹ Hermite elements cannot follow the kink of the string's
/// deflection under a point load, so the element at the load is stiffer than the string
/// (0.1 % at rest, 1.3 % at 9.6 Hz measured). The contact wire has EI, and no kink.
#[test]
fn a_pinned_string_has_the_closed_form_driving_point_stiffness() {
    let (t, rho, len, n_el) = (2.0e4, 1.35, 60.0, 240);
    let le = len / n_el as f64;
    let n = 2 * (n_el + 1);
    let (mut m, mut k) = (SymBand::zeros(n, 3), SymBand::zeros(n, 3));
    for e in 0..n_el {
        let d = [2 * e, 2 * e + 1, 2 * e + 2, 2 * e + 3];
        k.add_elem(d, &beam::geometric_stiffness(t, le), 1.0);
        m.add_elem(d, &beam::consistent_mass(rho, le), 1.0);
    }
    let mut fixed = vec![false; n];
    for d in [0, n - 2] {
        k.fix_dof(d);
        m.fix_dof(d);
        fixed[d] = true;
    }
    let none = crate::params::Damping {
        alpha: 0.0,
        beta: 0.0,
    };
    let lines = Lines {
        k: &k,
        m: &m,
        k_all: &k,
        damping: &none,
        fixed: &fixed,
    };
    let mut phi = vec![C64::new(0.0, 0.0); n];
    phi[2 * (n_el / 2)] = C64::new(1.0, 0.0);
    let c = (t / rho).sqrt();
    for f in [0.0, 0.3, 1.5, 2.5, 5.6, 9.6] {
        let w = 2.0 * std::f64::consts::PI * f;
        let d = lines.dynamic_stiffness(&phi, w).unwrap();
        let exact = if f == 0.0 {
            4.0 * t / len
        } else {
            let kappa = w / c;
            2.0 * t * kappa / (kappa * len / 2.0).tan()
        };
        assert!(d.im.abs() < 1e-9 * d.re.abs(), "{f} Hz: {d}");
        assert!((d.re / exact - 1.0).abs() < 0.015, "{f} Hz: {d} vs {exact}");
    }
}

/// A random complex symmetric band matrix with a dominant diagonal: L·D·Lᵀ solves it to
/// rounding (residual against the dense product).
#[test]
fn the_band_ldlt_solves_a_complex_symmetric_system() {
    let (n, bw) = (40, 7);
    let mut data = vec![C64::new(0.0, 0.0); n * (bw + 1)];
    let mut seed = 1u64;
    let mut next = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    for j in 0..n {
        for i in j..=(j + bw).min(n - 1) {
            let v = C64::new(next(), next());
            data[j * (bw + 1) + (i - j)] = if i == j { v + 10.0 } else { v };
        }
    }
    let a = ComplexBand { n, bw, data };
    let get = |a: &ComplexBand, i: usize, j: usize| {
        let (i, j) = if i >= j { (i, j) } else { (j, i) };
        if i - j > bw {
            C64::new(0.0, 0.0)
        } else {
            a.data[j * (bw + 1) + (i - j)]
        }
    };
    let x: Vec<C64> = (0..n).map(|_| C64::new(next(), next())).collect();
    let b: Vec<C64> = (0..n)
        .map(|i| (0..n).map(|j| get(&a, i, j) * x[j]).sum())
        .collect();
    let mut solved = b.clone();
    a.factor().unwrap().solve(&mut solved);
    let err = solved
        .iter()
        .zip(&x)
        .map(|(s, x)| (s - x).norm())
        .fold(0.0, f64::max);
    assert!(err < 1e-12, "{err}");
}
