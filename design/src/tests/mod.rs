//! Design checks against independent computations from the returned gains.

use nalgebra::{Matrix4, Matrix5, RowVector5, Vector4};
use plant_model::Pantograph;
use protocol::scenario::ObserverForm;
use protocol::{ObserverGains, Scenario};

use crate::{design, design_for, Design, DesignError, DesignReport};
use plant_model::Polytope;

mod fe_grid;
mod grid;

fn paper() -> Scenario {
    Scenario::from_toml_str(
        include_str!("../../../scenarios/paper.toml"),
        std::path::Path::new("paper.toml"),
    )
    .unwrap()
}

/// Closed-loop augmented matrix built from scratch (not through the plant crate's helper).
fn closed_loop(s: &Scenario, k: f64, gain: &[f64; 5]) -> Matrix5<f64> {
    let p = &s.pantograph;
    let mut f = Matrix5::zeros();
    f[(0, 1)] = 1.0;
    f[(1, 0)] = -(p.k1 + k) / p.m1;
    f[(1, 1)] = -p.b1 / p.m1;
    f[(1, 2)] = p.k1 / p.m1;
    f[(1, 3)] = p.b1 / p.m1;
    f[(2, 3)] = 1.0;
    f[(3, 0)] = p.k1 / p.m2;
    f[(3, 1)] = p.b1 / p.m2;
    f[(3, 2)] = -p.k1 / p.m2;
    f[(3, 3)] = -(p.b1 + p.b2) / p.m2;
    f[(4, 0)] = -k;
    let g = nalgebra::Vector5::new(0.0, 0.0, 0.0, 1.0 / p.m2, 0.0);
    f - g * RowVector5::from_row_slice(gain)
}

fn real_parts(m: nalgebra::DMatrix<f64>) -> Vec<f64> {
    m.complex_eigenvalues().iter().map(|l| l.re).collect()
}

fn dynamic<const N: usize>(m: nalgebra::SMatrix<f64, N, N>) -> nalgebra::DMatrix<f64> {
    nalgebra::DMatrix::from_column_slice(N, N, m.as_slice())
}

fn stiffness_grid(s: &Scenario, n: usize) -> Vec<f64> {
    let (lo, hi) = s.stiffness_bounds().unwrap();
    (0..n)
        .map(|i| lo + (hi - lo) * i as f64 / (n - 1) as f64)
        .collect()
}

#[test]
fn controller_places_every_frozen_closed_loop_in_the_region() {
    let s = paper();
    let d = design(&s).unwrap();
    let (alpha, beta) = (s.controller.alpha, s.controller.beta);
    // Denser than the design's own grid, and computed independently.
    for k in stiffness_grid(&s, 1001) {
        for re in real_parts(dynamic(closed_loop(&s, k, &d.controller.gains.k))) {
            assert!(re <= -alpha && re >= -beta, "Re λ = {re} at k = {k}");
        }
    }
    let (lo, hi) = d.controller.grid_real_part;
    assert!(lo >= -beta && hi <= -alpha);
    assert_eq!(d.controller.vertex_eigenvalues[0].len(), 5);
}

#[test]
fn gain_is_half_g_transpose_x_inverse() {
    // Proposition 1: K = ½ Gᵀ X⁻¹, checked in original units.
    let s = paper();
    let d = design(&s).unwrap();
    let x = d.controller.x.clone();
    let g = nalgebra::DVector::from_vec(vec![0.0, 0.0, 0.0, 1.0 / s.pantograph.m2, 0.0]);
    let k = x.clone().lu().solve(&(g * 0.5)).unwrap();
    for i in 0..5 {
        let rel = (k[i] - d.controller.gains.k[i]).abs() / k[i].abs().max(1e-12);
        assert!(
            rel < 1e-6,
            "K[{i}]: {} vs {}",
            k[i],
            d.controller.gains.k[i]
        );
    }
}

fn observer_error_matrix(s: &Scenario, gains: &ObserverGains, k: f64) -> Matrix4<f64> {
    let p = Pantograph::from_config(&s.pantograph);
    let (lo, hi) = s.stiffness_bounds().unwrap();
    let e1 = nalgebra::RowVector4::new(1.0, 0.0, 0.0, 0.0);
    match gains {
        ObserverGains::Paper([l1, l2]) => {
            let mu1 = (hi - k) / (hi - lo);
            let l = Vector4::from(*l1) * mu1 + Vector4::from(*l2) * (1.0 - mu1);
            p.a(k) - l * e1 * k
        }
        ObserverGains::Normalized(l) => p.a(k) - Vector4::from(*l) * e1 * s.catenary.k0.unwrap(),
        ObserverGains::Instrumented(_) => unreachable!("the paper scenarios' forms only"),
    }
}

#[test]
fn paper_observer_decays_at_gamma_at_the_vertices() {
    let s = paper();
    let d = design(&s).unwrap();
    let (lo, hi) = s.stiffness_bounds().unwrap();
    for k in [lo, hi] {
        for re in real_parts(dynamic(observer_error_matrix(&s, &d.observer.gains, k))) {
            assert!(re <= -s.observer.gamma, "Re λ = {re} at vertex k = {k}");
        }
    }
    // Between the vertices the paper form is not guaranteed; for Table 1 it holds (ERRATA 7).
    assert!(
        d.observer.grid_certified(),
        "{}",
        d.observer.grid_lmi_margin
    );
}

#[test]
fn normalized_observer_is_certified_on_the_whole_polytope() {
    let mut s = paper();
    s.observer.form = ObserverForm::Normalized;
    let d = design(&s).unwrap();
    assert!(matches!(d.observer.gains, ObserverGains::Normalized(_)));
    assert!(d.observer.grid_certified());
    for k in stiffness_grid(&s, 1001) {
        for re in real_parts(dynamic(observer_error_matrix(&s, &d.observer.gains, k))) {
            assert!(re <= -s.observer.gamma, "Re λ = {re} at k = {k}");
        }
    }
}

#[test]
fn the_design_is_reproducible_bit_for_bit() {
    let s = paper();
    let (a, b) = (design(&s).unwrap(), design(&s).unwrap());
    assert_eq!(a.controller.gains, b.controller.gains);
    assert_eq!(a.observer.gains, b.observer.gains);
}

#[test]
fn unreachable_observer_rate_is_refused_not_returned() {
    // L = ½P⁻¹Cᵀ can place the modes arbitrarily far left, but γ = 5000 asks for modes near
    // −1.5e5 1/s: the solve or the check must refuse it, never hand out an unverified design.
    let mut s = paper();
    s.observer.gamma = 5000.0;
    match design(&s) {
        Err(DesignError::Solve { design, lmi, .. }) => {
            assert_eq!(design, "observer");
            assert!(lmi.contains("(14)"), "{lmi}");
        }
        Err(DesignError::Check(c)) => assert_eq!(c.design, "observer"),
        Err(e @ (DesignError::Scenario { .. } | DesignError::Build(_))) => panic!("{e}"),
        Ok(d) => panic!("expected a refusal, got {:?}", d.observer.gains),
    }
}

#[test]
fn fast_observers_report_their_fastest_mode() {
    let mut s = paper();
    s.observer.gamma = 200.0;
    let d = design(&s).unwrap();
    // Error modes reach about −6.4e3 1/s, where explicit RK4 at h = 1 ms would need ≥ 7 substeps.
    assert!(d.observer.fastest_mode > 5e3, "{}", d.observer.fastest_mode);
    assert!(design(&paper()).unwrap().observer.fastest_mode <= 1e3);
}

#[test]
fn infeasible_controller_region_is_reported_with_the_lmi() {
    // A region narrower than the stiffness variation allows cannot be met with one gain.
    let mut s = paper();
    s.controller.alpha = 49.0;
    s.controller.beta = 50.0;
    match design(&s) {
        Err(DesignError::Solve { design, lmi, .. }) => {
            assert_eq!(design, "controller");
            assert!(lmi.contains("(10)"), "{lmi}");
        }
        Err(DesignError::Check(c)) => assert_eq!(c.design, "controller"),
        Err(e @ (DesignError::Scenario { .. } | DesignError::Build(_))) => panic!("{e}"),
        Ok(_) => panic!("a one-wide region must not be met"),
    }
}

#[test]
fn report_json_has_the_documented_fields() {
    let s = paper();
    let d = design(&s).unwrap();
    let json: serde_json::Value =
        serde_json::from_str(&DesignReport::new("paper", &s, &d).to_json()).unwrap();
    assert_eq!(json["controller"]["K"].as_array().unwrap().len(), 5);
    assert_eq!(
        json["controller"]["vertex_eigenvalues"]
            .as_array()
            .unwrap()
            .len(),
        2
    );
    assert_eq!(
        json["controller"]["vertex_eigenvalues"][0][0]
            .as_array()
            .unwrap()
            .len(),
        2
    );
    assert!(json["controller"]["grid_real_part"]["min"].is_number());
    assert_eq!(json["observer"]["form"], "paper");
    let l = json["observer"]["L"].as_array().unwrap();
    assert_eq!(l.len(), 2);
    assert_eq!(l[0].as_array().unwrap().len(), 4);
    assert!(json["observer"]["grid_real_part"]["max"].is_number());
    assert!(json["solve_ms"].is_number());
}

#[test]
fn gamma_zero_reproduces_the_papers_weak_observer() {
    // ERRATA 6: with γ = 0 the trace-maximising observer is nearly open loop (slowest ≈ −1.9).
    let mut s = paper();
    s.observer.gamma = 0.0;
    let d = design(&s).unwrap();
    let slowest = d.observer.grid_real_part.1;
    assert!(
        slowest > -5.0 && slowest < 0.0,
        "slowest observer mode {slowest}"
    );
}

fn fe_active() -> Scenario {
    let path = std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenarios/fe-active-300kmh.toml"
    ));
    Scenario::load(path).unwrap()
}

#[test]
fn the_catenary_aware_design_is_verified_and_reproducible_bit_for_bit() {
    let s = fe_active();
    // The FE line's static stiffness range, as the orchestrator gets it (here: fixed bounds, so
    // the test does not build the FE line).
    let polytope = Polytope::new(2000.0, 4500.0);
    let a = design_for(&s, polytope).unwrap();
    let b = design_for(&s, polytope).unwrap();
    let bits = |d: &Design| {
        let mut v: Vec<u64> = d.controller.gains.k.iter().map(|x| x.to_bits()).collect();
        v.push(d.controller.gains.k_actuator.unwrap().to_bits());
        v.extend(d.observer.gains.flat().iter().map(|x| x.to_bits()));
        v
    };
    assert_eq!(bits(&a), bits(&b));
    let robust = a.controller.robust.as_ref().unwrap();
    assert!(robust.hinf_bound > 0.0 && robust.hinf_bound.is_finite());
    // The closed loop of the design model lies in the region at every grid point (checked by
    // the synthesis; its extremes are reported).
    let (lo, hi) = a.controller.grid_real_part;
    assert!(
        hi <= -s.controller.alpha && lo >= -s.controller.beta,
        "{lo} {hi}"
    );
    // The instrumented observer's error decays at least at gamma.
    assert!(a.observer.grid_real_part.1 <= -s.observer.gamma);
    assert!(matches!(
        a.observer.gains,
        protocol::ObserverGains::Instrumented(_)
    ));
}

/// The design model's closed loop (gains of `d`) at stiffness k: the transfer from the wire
/// height r to the contact force λ at the frequency ω (its magnitude), by the real form of
/// (jωI − A_cl)·x = B_w.
fn force_response(s: &Scenario, d: &Design, k: f64, omega: f64) -> f64 {
    let p = plant_model::Pantograph::from_config(&s.pantograph);
    let wire = crate::catenary_aware::WireModel::of(s).unwrap();
    let tau = s.actuator.as_ref().map_or(0.0, |a| a.time_constant);
    let g = &d.controller.gains;
    let omegas: Vec<f64> = g.resonators.as_slice().iter().map(|r| r.omega).collect();
    let spec = crate::catenary_aware::LoopSpec {
        wire: &wire,
        tau,
        omegas: &omegas,
        effort: d.controller.robust.as_ref().unwrap().effort_weight,
        alpha: s.controller.alpha,
        beta: s.controller.beta,
        force: s.controller.target_force,
    };
    let m = crate::catenary_aware::model(&p, &spec, k);
    let n = m.a.nrows();
    // u = k_full·x over [x1, x1', x2, x2', f_a, w, (r, r')...].
    let mut k_full = vec![
        -g.k[0],
        -g.k[1],
        -g.k[2],
        -g.k[3],
        -g.k_actuator.unwrap(),
        -g.k[4],
    ];
    for r in g.resonators.as_slice() {
        k_full.extend([-r.k[0], -r.k[1]]);
    }
    let k_row = nalgebra::DMatrix::from_row_slice(1, n, &k_full);
    let a = &m.a + &m.b * &k_row;
    let mut big = nalgebra::DMatrix::zeros(2 * n, 2 * n);
    big.view_mut((0, 0), (n, n)).copy_from(&-&a);
    big.view_mut((n, n), (n, n)).copy_from(&-&a);
    for i in 0..n {
        big[(i, n + i)] = -omega;
        big[(n + i, i)] = omega;
    }
    let mut rhs = nalgebra::DVector::zeros(2 * n);
    rhs.rows_mut(0, n).copy_from(&m.bw.column(0));
    let x = big.lu().solve(&rhs).unwrap();
    let c = (&m.cz + &m.dzu * &k_row).row(0).into_owned();
    let re = (&c * x.rows(0, n))[(0, 0)] + m.dzw[(0, 0)];
    let im = (&c * x.rows(n, n))[(0, 0)];
    re.hypot(im)
}

/// With `controller.span_harmonics`, the design model's contact force does not respond to the
/// wire at the harmonics' frequencies (each resonator is an internal model of its sinusoid),
/// at both vertices; without them it does; and the resonators' frequencies are n·v/L.
#[test]
fn span_harmonic_resonators_null_the_force_response_at_their_frequencies() {
    let mut plain = fe_active();
    plain.controller.span_harmonics = None;
    let mut s = plain.clone();
    s.controller.span_harmonics = Some(vec![1, 5]);
    let polytope = Polytope::new(2000.0, 4500.0);
    let with = design_for(&s, polytope).unwrap();
    let without = design_for(&plain, polytope).unwrap();
    let r = with.controller.gains.resonators;
    assert_eq!(r.len(), 2);
    let v = 300.0 / 3.6;
    let span = 60.0;
    for (resonator, n) in r.as_slice().iter().zip([1.0, 5.0]) {
        let omega = resonator.omega;
        assert!((omega - 2.0 * std::f64::consts::PI * n * v / span).abs() < 1e-12 * omega);
        for k in [polytope.k_min, polytope.k_max] {
            let (a, b) = (
                force_response(&s, &with, k, omega),
                force_response(&plain, &without, k, omega),
            );
            assert!(
                b > 0.1 && a < 1e-6 * b,
                "harmonic {n}, k {k}: {a} with, {b} without"
            );
        }
    }
    // Between the harmonics the loop responds (the resonators are narrow-band).
    let between = force_response(&s, &with, polytope.k_min, 1.5 * r.as_slice()[0].omega);
    assert!(between > 0.1, "{between}");
}

/// Data: the FE line of the shipped FE scenario, linearised at rest under the 120 N uplift,
/// its driving-point dynamic stiffness D(ω) at a support, a quarter span and mid-span of span
/// 5 (`catenary_fe::receptance`, checked against a string's closed form and against the time
/// integration); the design's reduced wire model (static k, the contact wire's wave impedance
/// as a damper). Reference: the geometric mean of |D| over each octave. Tolerance, stated and
/// measured: from 1 to 20 Hz the reduced model's level is within a factor 3 of the FE line's
/// (FE/reduced measured 0.37–2.03); at 0.5–1 Hz the standing waves of the whole line make it
/// up to 3.5× softer than the reduced model (measured 0.29–0.71), asserted within 0.2–2.2.
/// The level only: the FE line's resonances swing |D| by 100× inside an octave.
#[test]
fn the_reduced_wire_model_has_the_fe_lines_dynamic_stiffness_level_octave_by_octave() {
    let s = fe_active();
    let wire = crate::catenary_aware::WireModel::of(&s).unwrap();
    let levels = crate::receptance::against_fe(&s, &wire).unwrap();
    assert_eq!(levels.len(), 3 * crate::receptance::BANDS.len());
    for l in &levels {
        println!(
            "s {:5.1} m, {:4.1}-{:4.1} Hz: FE {:8.0} N/m, reduced {:8.0} N/m, ratio {:.2}",
            l.position,
            l.from_hz,
            l.to_hz,
            l.fe,
            l.reduced,
            l.ratio()
        );
        let r = l.ratio();
        if l.from_hz >= 1.0 {
            assert!((1.0 / 3.0..3.0).contains(&r), "{l:?}");
        } else {
            assert!((0.2..2.2).contains(&r), "{l:?}");
        }
    }
    // The massless spring (the lumped plants' catenary) misses the FE line's level above a few
    // hertz by far more: the comparison can tell the models apart.
    let spring = crate::catenary_aware::WireModel::spring();
    let worst = crate::receptance::against_fe(&s, &spring)
        .unwrap()
        .iter()
        .map(|l| l.ratio())
        .fold(0.0, f64::max);
    assert!(worst > 10.0, "{worst}");
}

#[test]
fn an_unreachable_pole_region_is_reported_as_infeasible_naming_the_keys() {
    let mut s = fe_active();
    s.controller.alpha = 25.0;
    s.controller.beta = 26.0;
    let e = design_for(&s, Polytope::new(2000.0, 4500.0))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("controller.alpha") && e.contains("infeasible"),
        "{e}"
    );
}

#[test]
fn the_observer_designs_at_gamma_10_and_on_a_fine_gamma_grid_with_both_forms() {
    // γ = 10 was rejected by the check `P > 0` (λmin(P_s) = −1.4e-9) while 9.9 and 10.1
    // designed: the LMI allowed a singular P. With P ⪰ ε·I every γ here designs, passing all
    // of design()'s a-posteriori checks (decay LMIs at the vertices and on the grid).
    for form in ["paper", "normalized"] {
        for tenths in (0..=400).step_by(25).chain([99, 100, 101]) {
            let gamma = tenths as f64 / 10.0;
            let mut s = paper();
            s.observer.gamma = gamma;
            s.observer.form = if form == "paper" {
                ObserverForm::Paper
            } else {
                ObserverForm::Normalized
            };
            let d = crate::design(&s).unwrap_or_else(|e| panic!("{form}, gamma {gamma}: {e}"));
            assert!(d.observer.p_scaled_eigen.0 > 0.0, "{form}, gamma {gamma}");
        }
    }
}
