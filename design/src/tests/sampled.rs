//! Unit tests of `src/sampled.rs`.

use super::*;

fn rotation(r: f64, angle: f64) -> DMatrix<f64> {
    let (s, c) = angle.sin_cos();
    DMatrix::from_row_slice(2, 2, &[r * c, -r * s, r * s, r * c])
}

#[test]
fn a_contraction_is_certified_and_an_expansion_is_not() {
    let stable = vec![(1.0, rotation(0.9, 0.3)), (2.0, rotation(0.95, -0.2))];
    let maps = LoopMaps {
        nodes: &stable,
        between: &[],
        stiffness_step: 1.0,
    };
    let c = certify(&maps, &SDP_BOUND).unwrap();
    assert!(c.certified, "{c:?}");
    assert!(c.contraction < 1.0 && c.spectral_radius < 0.951, "{c:?}");
    let unstable = vec![(1.0, rotation(0.9, 0.3)), (2.0, rotation(1.01, 0.3))];
    let maps = LoopMaps {
        nodes: &unstable,
        between: &[],
        stiffness_step: 0.0,
    };
    let c = certify(&maps, &SDP_BOUND).unwrap();
    assert!(!c.certified && c.spectral_radius > 1.0 && c.worst_stiffness == 2.0);
}

#[test]
fn stable_maps_that_grow_when_switched_are_certified_frozen_only() {
    // Each is stable (spectral radius 0.5), but alternating them grows: their product has
    // spectral radius > 1, so no V decreases when k may jump from one to the other.
    let a = DMatrix::from_row_slice(2, 2, &[0.5, 4.0, 0.0, 0.5]);
    let b = DMatrix::from_row_slice(2, 2, &[0.5, 0.0, 4.0, 0.5]);
    assert!(spectral_radius(&(&a * &b)) > 1.0);
    let grid = vec![(1.0, a), (2.0, b)];
    let switching = LoopMaps {
        nodes: &grid,
        between: &[],
        stiffness_step: 1.0,
    };
    let c = certify(&switching, &SDP_BOUND).unwrap();
    assert!(!c.certified, "{c:?}");
    assert!(c.spectral_radius < 1.0);
    let frozen = LoopMaps {
        nodes: &grid,
        between: &[],
        stiffness_step: 0.0,
    };
    assert!(certify(&frozen, &SDP_BOUND).unwrap().certified);
}

#[test]
fn balancing_equalises_rows_and_columns_of_a_badly_scaled_map() {
    let m = DMatrix::from_row_slice(2, 2, &[0.5, 1e4, 1e-5, 0.5]);
    let d = balancing(&[&m]);
    let s = scaled(&m, &d);
    assert!((s[(0, 1)] / s[(1, 0)]).abs() < 10.0, "{s}");
}

#[test]
fn the_lyapunov_equation_gives_p_with_the_required_decay() {
    // Aᵀ P A − P = −I for a stable, non-normal A: the residual is rounding.
    let a = DMatrix::from_row_slice(3, 3, &[0.9, 5.0, 0.0, 0.0, 0.8, 2.0, 0.0, 0.0, 0.5]);
    assert!(spectral_radius(&a) < 1.0);
    let p = stein(&a).unwrap();
    let residual = a.transpose() * &p * &a - &p + DMatrix::identity(3, 3);
    assert!(residual.norm() < 1e-10 * p.norm(), "{residual}");
    assert!(p.symmetric_eigenvalues().min() >= 1.0 - 1e-12);
    let grown = &a * (1.01 / spectral_radius(&a));
    assert!(stein(&grown).is_none());
}

#[test]
fn a_slowly_varying_family_is_certified_by_the_lyapunov_equations() {
    let nodes: Vec<(f64, DMatrix<f64>)> = (0..9)
        .map(|i| {
            (
                i as f64,
                rotation(0.9 + 0.005 * i as f64, 0.3 + 0.02 * i as f64),
            )
        })
        .collect();
    let maps = LoopMaps {
        nodes: &nodes,
        between: &[],
        stiffness_step: 0.1,
    };
    let c = certify(&maps, &SDP_BOUND).unwrap();
    assert!(c.certified && c.method == Some(Method::Lyapunov), "{c:?}");
}
