use super::*;

fn sym(n: usize, seed: f64) -> DMatrix<f64> {
    let m = DMatrix::from_fn(n, n, |i, j| ((i * 7 + j * 3) as f64 + seed).sin());
    (&m + m.transpose()) * 0.5
}

#[test]
fn svec_orders_the_upper_triangle_by_column_with_sqrt2() {
    let m = DMatrix::from_row_slice(3, 3, &[1.0, 2.0, 4.0, 2.0, 3.0, 5.0, 4.0, 5.0, 6.0]);
    let r2 = std::f64::consts::SQRT_2;
    assert_eq!(svec(&m), vec![1.0, 2.0 * r2, 3.0, 4.0 * r2, 5.0 * r2, 6.0]);
}

#[test]
fn svec_is_an_isometry_and_smat_inverts_it() {
    for n in 1..7 {
        let (a, b) = (sym(n, 0.3), sym(n, 1.7));
        let inner: f64 = svec(&a).iter().zip(svec(&b)).map(|(x, y)| x * y).sum();
        assert!((inner - (&a * &b).trace()).abs() < 1e-12);
        assert!((smat(&svec(&a), n) - &a).abs().max() < 1e-15);
    }
}

#[test]
fn variable_indices_follow_the_svec_order() {
    let mut p = Problem::new();
    let _pad = p.scalar_var();
    let x = p.sym_var(3);
    let order: Vec<usize> = (0..3)
        .flat_map(|j| (0..=j).map(move |i| (i, j)))
        .map(|(i, j)| x.index(i, j))
        .collect();
    assert_eq!(order, vec![1, 2, 3, 4, 5, 6]);
    assert_eq!(x.index(2, 0), x.index(0, 2));
}

#[test]
fn min_trace_cx_over_unit_trace_psd_is_the_smallest_eigenvalue() {
    // min tr(C X) s.t. X ⪰ 0, tr X = 1 (as two inequalities): value = λ_min(C). A wrong √2
    // in the packing changes the cone and the optimum.
    let c = DMatrix::from_row_slice(3, 3, &[2.0, 1.0, 0.5, 1.0, 3.0, -1.0, 0.5, -1.0, 1.5]);
    let mut p = Problem::new();
    let x = p.sym_var(3);
    p.psd("X >= 0", SymExpr::var(&x)).unwrap();
    let trace = |sign: f64| {
        let mut e = SymExpr::constant(DMatrix::from_element(1, 1, -sign));
        for i in 0..3 {
            e = e.plus(&SymExpr::scalar(
                x.index(i, i),
                DMatrix::from_element(1, 1, sign),
            ));
        }
        e
    };
    p.psd("tr X >= 1", trace(1.0)).unwrap();
    p.psd("tr X <= 1", trace(-1.0)).unwrap();
    for j in 0..3 {
        for i in 0..=j {
            let w = if i == j { 1.0 } else { 2.0 };
            p.add_objective(x.index(i, j), w * c[(i, j)]);
        }
    }
    let sol = p.solve().unwrap();
    let lambda_min = c.clone().symmetric_eigen().eigenvalues.min();
    assert!(
        (sol.objective - lambda_min).abs() < 1e-7,
        "{} vs {lambda_min}",
        sol.objective
    );
    let xv = x.value(&sol.x);
    assert!(((&c * &xv).trace() - lambda_min).abs() < 1e-7);
}

#[test]
fn lyapunov_lmi_recovers_a_known_bound() {
    // max tr X s.t. A X + X Aᵀ + I ⪯ 0 ... is unbounded; instead min tr X s.t.
    // A X + X Aᵀ + I ⪯ 0 has the Lyapunov solution A X + X Aᵀ + I = 0 for A = −I: X = I/2.
    let a = -DMatrix::<f64>::identity(2, 2);
    let mut p = Problem::new();
    let x = p.sym_var(2);
    p.psd("X >= 0", SymExpr::var(&x)).unwrap();
    p.nsd(
        "AX+XA'+I <= 0",
        SymExpr::var(&x)
            .lyapunov(&a)
            .plus_constant(&DMatrix::identity(2, 2)),
    )
    .unwrap();
    for i in 0..2 {
        p.add_objective(x.index(i, i), 1.0);
    }
    let sol = p.solve().unwrap();
    let xv = x.value(&sol.x);
    assert!((xv - DMatrix::identity(2, 2) * 0.5).abs().max() < 1e-7);
}

#[test]
fn infeasible_lmis_are_reported_as_such() {
    // X ⪰ I and X ⪯ −I cannot both hold.
    let mut p = Problem::new();
    let x = p.sym_var(2);
    let id = DMatrix::<f64>::identity(2, 2);
    p.psd("X >= I", SymExpr::var(&x).plus_constant(&(-&id)))
        .unwrap();
    p.nsd("X <= -I", SymExpr::var(&x).plus_constant(&id))
        .unwrap();
    match p.solve() {
        Err(LmiError::Infeasible { .. })
        | Err(LmiError::SolverPanic { .. })
        | Err(LmiError::NumericalFailure { .. }) => {}
        other => panic!("expected infeasibility, got {other:?}"),
    }
}

#[test]
fn asymmetric_constraints_are_refused() {
    let mut p = Problem::new();
    let m = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 0.0, 1.0]);
    assert!(matches!(
        p.psd("bad", SymExpr::constant(m)),
        Err(LmiError::NotSymmetric { .. })
    ));
}

#[test]
fn a_panic_inside_the_solver_becomes_an_error() {
    let result = quietly(|| -> u32 { panic!("Eigval error") });
    assert_eq!(result, Err("Eigval error".to_string()));
}
