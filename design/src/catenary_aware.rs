//! The catenary-aware design (`controller.method = "catenary-aware"`, `observer.form =
//! "instrumented"`): what the pantograph head feels on a flexible wire, the declared actuator,
//! and the sensors an instrumented pantograph has.
//!
//! # Design model
//!
//! State x = [x1, ẋ1, x2, ẋ2, f_a, w] (f_a only with a lagged actuator). The head meets the wire
//! as the reduced contact-point model of [`WireModel`]: the static stiffness k (the polytope's
//! vertices, as the paper's design), an equivalent wire mass m_w moving with the head, and a
//! wave damping c_w (a tensioned wire loaded at a point radiates waves: its impedance is a
//! damper). On the FE line c_w is the contact wire's 2·√(T·ρ) and m_w = 0 ([`WireModel::of`]). A wire-height disturbance r (the irregularity the moving contact sees) enters the
//! contact force λ = k(x1 − r) + c_w·ẋ1 + m_w·ẍ1. The actuator is f_a' = (u − f_a)/τ; the
//! integrator ẇ = y_d − λ. With `controller.span_harmonics`, each harmonic n adds a resonator
//! [r, ṙ], r̈ = −ω²·r + (y_d − λ) at ω = 2π·n·v/L ([`span_harmonic_omegas`]): an internal model
//! of the line's span-periodic excitation, so the closed loop's force response is zero at ω.
//!
//! # Synthesis (one LMI problem on Clarabel, common X for both vertices)
//!
//! State feedback u = K·x with K = Y·X⁻¹, minimising μ = γ² of the bounded-real lemma from r to
//! the performance output z = [λ, ρ·u] (in units of the static uplift), subject to a pole region
//! at both vertices: −β ≤ Re s ≤ −α (He(AX + BY) + 2αX ≺ 0 and He(AX + BY) + 2βX ≻ 0, the
//! paper's region (10)). The H∞ objective is what the user wants (a small contact-
//! force response to the wire's irregularity, with the actuator's effort weighted); the lower
//! bound −β keeps the loop slow, which is the robustness the reduced model needs: what it leaves
//! out (the span modes, the waves' reflections) lies beyond it, where the loop gain has
//! rolled off. Affine in k with one X, the LMIs hold for every k in [K̲, K̄] and any variation of
//! k(t) (ERRATA 8). Accepted only after the a-posteriori checks: every LMI's eigenvalues with
//! the required sign at the solution, the closed-loop eigenvalues in the region at the vertices
//! and on the grid.
//!
//! # Observer
//!
//! The pantograph alone (A(0)), driven by the measured contact force and the replayed actuator
//! force, corrected by the kinematic sensors: find P ⪰ I, W with He(P·A − W·C) + 2γP ≺ 0,
//! minimising a bound on ‖W‖ (the smallest gain with decay γ), L = P⁻¹W. No catenary enters, so
//! there is no polytope: one LTI error dynamics A − LC, certified for every k(t).

use nalgebra::{DMatrix, DVector};
use plant_model::{Pantograph, Polytope};
use protocol::scenario::{ObserverForm, Sensor};
use protocol::{ControllerGains, ObserverGains, Resonator, Resonators};

use crate::controller::ControllerDesign;
use crate::linalg::{eigenvalues, real_range, spd_inverse, sym_eig_range};
use crate::observer::ObserverDesign;
use crate::scaling::diag;
pub use crate::wire::{RobustInfo, WireModel};
use crate::{Check, DesignError, LmiMargin, SolveInfo};

/// Weight ρ of the actuator's force in the H∞ performance output z = [λ, ρ·u]: a newton of
/// actuator force costs 0.35 N of contact-force deviation. A design choice, measured on the FE
/// scenarios (docs/decisions/006-fe-controller-design.md): 0.5 lets the head lose contact at
/// 300 km/h, 0.2 asks the actuator for forces below its range at 250 km/h; 0.35 keeps both
/// inside at 250, 275 and 300 km/h.
pub const EFFORT_WEIGHT: f64 = 0.35;

/// Margin of the strict LMIs in scaled coordinates (data of order one): each "≺ 0" is solved as
/// "⪯ −ε·I", so the accepted design is strictly inside, not on the boundary.
pub const LMI_MARGIN: f64 = 1e-6;

/// The strictness margin of a solve at `strictness` (see `crate::with_rising_strictness`).
fn margin(strictness: i32) -> f64 {
    LMI_MARGIN * 10f64.powi(strictness)
}

/// The resonators' frequencies of `controller.span_harmonics`: ω_n = 2π·n·v/L, v the constant
/// speed and L the span (the two-stiffness line's `catenary.span`, the FE line's span length).
/// Empty without the key. The scenario's validation has checked the key's conditions.
pub fn span_harmonic_omegas(scenario: &protocol::Scenario) -> Result<Vec<f64>, DesignError> {
    let Some(harmonics) = &scenario.controller.span_harmonics else {
        return Ok(Vec::new());
    };
    let invalid = |message: &str| DesignError::Scenario {
        message: format!("controller.span_harmonics: {message}"),
    };
    let v = scenario
        .constant_speed_mps()
        .ok_or_else(|| invalid("needs a constant speed"))?;
    let span = plant_model::fidelity::of(scenario)?
        .span()
        .ok_or_else(|| invalid("needs catenary.span"))?;
    Ok(harmonics
        .iter()
        .map(|&n| 2.0 * std::f64::consts::PI * n as f64 * v / span)
        .collect())
}

/// The design model at stiffness k: (A, B, B_w, C_z, D_zu, D_zw), original units, with z = [λ, u].
pub(crate) struct Model {
    pub(crate) a: DMatrix<f64>,
    pub(crate) b: DMatrix<f64>,
    pub(crate) bw: DMatrix<f64>,
    pub(crate) cz: DMatrix<f64>,
    pub(crate) dzu: DMatrix<f64>,
    pub(crate) dzw: DMatrix<f64>,
}

/// What the catenary-aware synthesis designs for, beyond the pantograph and the polytope.
#[derive(Debug, Clone, Copy)]
pub struct LoopSpec<'a> {
    pub wire: &'a WireModel,
    /// Actuator time constant, s (0: ideal).
    pub tau: f64,
    /// The resonators' frequencies, rad/s ([`span_harmonic_omegas`]).
    pub omegas: &'a [f64],
    /// ρ of the performance output [λ, ρ·u] ([`EFFORT_WEIGHT`] unless the scenario says).
    pub effort: f64,
    /// The pole region −beta ≤ Re s ≤ −alpha.
    pub alpha: f64,
    pub beta: f64,
    /// The static uplift (target force), N: the data's scale.
    pub force: f64,
}

pub(crate) fn model(p: &Pantograph, spec: &LoopSpec, k: f64) -> Model {
    let (wire, tau, omegas) = (spec.wire, spec.tau, spec.omegas);
    let lag = tau > 0.0;
    let w = if lag { 5 } else { 4 };
    let n = w + 1 + 2 * omegas.len();
    let fa = 4;
    let mh = p.m1 + wire.mass;
    let mut a = DMatrix::zeros(n, n);
    let mut b = DMatrix::zeros(n, 1);
    a[(0, 1)] = 1.0;
    a[(1, 0)] = -(p.k1 + k) / mh;
    a[(1, 1)] = -(p.b1 + wire.damping) / mh;
    a[(1, 2)] = p.k1 / mh;
    a[(1, 3)] = p.b1 / mh;
    a[(2, 3)] = 1.0;
    a[(3, 0)] = p.k1 / p.m2;
    a[(3, 1)] = p.b1 / p.m2;
    a[(3, 2)] = -p.k1 / p.m2;
    a[(3, 3)] = -(p.b1 + p.b2) / p.m2;
    if lag {
        a[(3, fa)] = 1.0 / p.m2;
        a[(fa, fa)] = -1.0 / tau;
        b[(fa, 0)] = 1.0 / tau;
    } else {
        b[(3, 0)] = 1.0 / p.m2;
    }
    let mut bw = DMatrix::zeros(n, 1);
    bw[(1, 0)] = k / mh;
    // λ = k(x1 − r) + c ẋ1 + m_w ẍ1 (ẍ1 from the head row).
    let mut c_lambda = DMatrix::zeros(1, n);
    for j in 0..n {
        c_lambda[(0, j)] = wire.mass * a[(1, j)];
    }
    c_lambda[(0, 0)] += k;
    c_lambda[(0, 1)] += wire.damping;
    let d_lambda = -k + wire.mass * k / mh;
    // The integrator ẇ = y_d − λ, and each resonator r̈ = −ω²·r + (y_d − λ) in [r, ṙ].
    let mut error_rows = vec![w];
    for (j, omega) in omegas.iter().enumerate() {
        let r = w + 1 + 2 * j;
        a[(r, r + 1)] = 1.0;
        a[(r + 1, r)] = -omega * omega;
        error_rows.push(r + 1);
    }
    for row in error_rows {
        for j in 0..n {
            a[(row, j)] -= c_lambda[(0, j)];
        }
        bw[(row, 0)] = -d_lambda;
    }
    let mut cz = DMatrix::zeros(2, n);
    cz.row_mut(0).copy_from(&c_lambda.row(0));
    let mut dzu = DMatrix::zeros(2, 1);
    dzu[(1, 0)] = spec.effort;
    let mut dzw = DMatrix::zeros(2, 1);
    dzw[(0, 0)] = d_lambda;
    Model {
        a,
        b,
        bw,
        cz,
        dzu,
        dzw,
    }
}

/// Typical magnitudes of the states, from the data: x1 under the static uplift F at the mean
/// stiffness, velocities at the head's natural frequency, forces F, the integral F/α.
/// A resonator [r, ṙ] at ω: F/(α·ω) and F/α, as an integrator's F/α spread over its cycle.
fn state_scale(
    p: &Pantograph,
    polytope: &Polytope,
    force: f64,
    alpha: f64,
    lag: bool,
    omegas: &[f64],
) -> DVector<f64> {
    let k_mid = 0.5 * (polytope.k_min + polytope.k_max);
    let f = force.abs().max(1.0);
    let x = f / k_mid;
    let omega = ((p.k1 + k_mid) / p.m1).sqrt();
    let mut typ = vec![x, x * omega, x, x * omega];
    if lag {
        typ.push(f);
    }
    let integral = f / alpha.max(1.0);
    typ.push(integral);
    for w in omegas {
        typ.extend([integral / w, integral]);
    }
    DVector::from_vec(typ.iter().map(|t| 1.0 / t).collect())
}

fn he(m: &DMatrix<f64>) -> DMatrix<f64> {
    m + m.transpose()
}

/// The controller of the catenary-aware method.
pub fn synthesize_controller(
    p: &Pantograph,
    polytope: &Polytope,
    spec: &LoopSpec,
    grid_points: usize,
) -> Result<ControllerDesign, DesignError> {
    crate::with_rising_strictness(|strictness| {
        synthesize_controller_with(p, polytope, spec, grid_points, margin(strictness))
    })
}

fn synthesize_controller_with(
    p: &Pantograph,
    polytope: &Polytope,
    spec: &LoopSpec,
    grid_points: usize,
    lmi_margin: f64,
) -> Result<ControllerDesign, DesignError> {
    let LoopSpec {
        wire,
        tau,
        omegas,
        alpha,
        beta,
        force,
        ..
    } = *spec;
    let vertices = [0, 1].map(|i| model(p, spec, polytope.vertex(i)));
    let n = vertices[0].a.nrows();
    let t = state_scale(p, polytope, force, alpha, tau > 0.0, omegas);
    let (tm, ti) = (diag(&t), diag(&t.map(|x| 1.0 / x)));
    let f = force.abs().max(1.0);
    let r_typ = f / polytope.k_max;
    // Scaled data: x_s = T x, u_s = u/F, r_s = r/r_typ, z_s = z/F.
    let scaled: Vec<Model> = vertices
        .iter()
        .map(|m| Model {
            a: &tm * &m.a * &ti,
            b: &tm * &m.b * f,
            bw: &tm * &m.bw * r_typ,
            cz: &m.cz * &ti / f,
            dzu: m.dzu.clone(),
            dzw: &m.dzw * (r_typ / f),
        })
        .collect();

    let mut prob = lmi::Problem::new();
    let x = prob.sym_var(n);
    let y: Vec<usize> = (0..n).map(|_| prob.scalar_var()).collect();
    let mu = prob.scalar_var();
    let vars = Vars {
        x,
        y,
        mu,
        count: prob.var_count(),
    };
    let eps = DMatrix::identity(n, n) * lmi_margin;
    lmi_error(
        prob.psd("X > 0", lmi::SymExpr::var(&x).plus_constant(&-&eps)),
        "X > 0",
    )?;
    let mut names = vec!["X > 0".to_string()];
    for (i, m) in scaled.iter().enumerate() {
        names.extend(add_vertex_lmis(
            &mut prob,
            &vars,
            m,
            i,
            (alpha, beta),
            lmi_margin,
        )?);
    }
    prob.add_objective(mu, 1.0);
    let sol = prob.solve().map_err(|source| DesignError::Solve {
        design: "controller",
        lmi: "catenary-aware (H-infinity with pole region)".into(),
        source,
        hint: format!(
            "; the pole region -{beta} <= Re s <= -{alpha} may be out of reach of this pantograph and actuator: lower controller.alpha or raise controller.beta"
        ),
    })?;
    let (xs, ys) = (vars.x(&sol.x), vars.y(&sol.x));
    let xs_inv = spd_inverse(&xs).ok_or_else(|| {
        DesignError::Check(Check {
            design: "controller",
            check: "X > 0".into(),
            at: "scaled coordinates".into(),
            value: sym_eig_range(&xs).0,
            allowed: "> 0".into(),
        })
    })?;
    let k_s = &ys * &xs_inv;
    // u = F·K_s·T·x.
    let k_full = &k_s * &tm * f;

    // A-posteriori checks in scaled coordinates, each LMI with its sign (ERRATA 11).
    let margins = region_margins(&scaled, &xs, &ys, &names, polytope, alpha, beta);
    for m in &margins {
        m.require("controller")?;
    }
    let (vertex_eigenvalues, grid_real_part) = closed_loop_region(
        |k| model(p, spec, k),
        &k_full,
        polytope,
        grid_points,
        alpha,
        beta,
    )?;
    let w = if tau > 0.0 { 5 } else { 4 };
    let resonators: Vec<Resonator> = omegas
        .iter()
        .enumerate()
        .map(|(j, &omega)| {
            let r = w + 1 + 2 * j;
            Resonator {
                omega,
                k: [-k_full[(0, r)], -k_full[(0, r + 1)]],
            }
        })
        .collect();
    let gains = ControllerGains {
        // u = −K·[z; w] − K_a·f_a with u = k_full·x.
        k: [
            -k_full[(0, 0)],
            -k_full[(0, 1)],
            -k_full[(0, 2)],
            -k_full[(0, 3)],
            -k_full[(0, w)],
        ],
        k_actuator: Some(if tau > 0.0 { -k_full[(0, 4)] } else { 0.0 }),
        resonators: Resonators::new(&resonators).ok_or(DesignError::Scenario {
            message: format!(
                "controller.span_harmonics: {} resonators, at most {}",
                resonators.len(),
                protocol::gains::MAX_RESONATORS
            ),
        })?,
    };
    Ok(ControllerDesign {
        gains,
        x: &ti * &xs * &ti,
        scaling: t.iter().copied().collect(),
        x_scaled_eigen: sym_eig_range(&xs),
        solver: SolveInfo::from(&sol),
        lmi_margins: margins,
        vertex_eigenvalues,
        grid_real_part,
        grid_points: grid_points.max(2),
        robust: Some(RobustInfo {
            wire: wire.clone(),
            actuator_time_constant: tau,
            hinf_bound: sol.x[mu].max(0.0).sqrt(),
            effort_weight: spec.effort,
            alpha,
            beta,
        }),
    })
}

/// The synthesis' decision variables: X, the row Y (K = Y·X⁻¹), μ = γ².
struct Vars {
    x: lmi::SymVar,
    y: Vec<usize>,
    mu: usize,
    /// How many scalar variables the problem has.
    count: usize,
}

impl Vars {
    fn x(&self, v: &[f64]) -> DMatrix<f64> {
        self.x.value(v)
    }

    fn y(&self, v: &[f64]) -> DMatrix<f64> {
        DMatrix::from_fn(1, self.y.len(), |_, j| v[self.y[j]])
    }
}

fn lmi_error(e: Result<(), lmi::LmiError>, name: &str) -> Result<(), DesignError> {
    e.map_err(|source| DesignError::Solve {
        design: "controller",
        lmi: name.to_string(),
        source,
        hint: String::new(),
    })
}

/// Vertex `i`'s three LMIs, each strict by [`LMI_MARGIN`]: the decay bound
/// He(AX + BY) + 2αX ≺ 0, the strip He(AX + BY) + 2βX ≻ 0 and the bounded-real lemma from r
/// to z. Returns their names in that order.
fn add_vertex_lmis(
    prob: &mut lmi::Problem,
    vars: &Vars,
    m: &Model,
    i: usize,
    (alpha, beta): (f64, f64),
    lmi_margin: f64,
) -> Result<[String; 3], DesignError> {
    let (nv, n) = (vars.count, m.a.nrows());
    let eps = DMatrix::identity(n, n) * lmi_margin;
    let closed = |v: &[f64]| &m.a * vars.x(v) + &m.b * vars.y(v);
    let decay = lmi::SymExpr::affine(nv, |v| -(he(&closed(v)) + vars.x(v) * (2.0 * alpha)));
    let decay_name = format!("He(AX+BY) + 2aX < 0, vertex {}", i + 1);
    lmi_error(
        prob.psd(decay_name.clone(), decay.plus_constant(&-&eps)),
        &decay_name,
    )?;
    let strip = lmi::SymExpr::affine(nv, |v| he(&closed(v)) + vars.x(v) * (2.0 * beta));
    let strip_name = format!("He(AX+BY) + 2bX > 0, vertex {}", i + 1);
    lmi_error(
        prob.psd(strip_name.clone(), strip.plus_constant(&-&eps)),
        &strip_name,
    )?;
    let brl = lmi::SymExpr::affine(nv, |v| {
        let z = &m.cz * vars.x(v) + &m.dzu * vars.y(v);
        -bounded_real(&he(&closed(v)), &m.bw, &z, &m.dzw, v[vars.mu])
    });
    let brl_name = format!("bounded real lemma r -> [lambda, rho u], vertex {}", i + 1);
    let d = n + 1 + m.cz.nrows();
    let eps_brl = DMatrix::identity(d, d) * lmi_margin;
    lmi_error(
        prob.psd(brl_name.clone(), brl.plus_constant(&-eps_brl)),
        &brl_name,
    )?;
    Ok([decay_name, strip_name, brl_name])
}

/// The region LMIs' margins at the solution, each with the sign it must have: X > 0, then per
/// vertex the decay (< 0) and the strip (> 0) bound. `names` are the problem's, in that order
/// (each vertex also has its bounded-real LMI, the third of its names).
fn region_margins(
    scaled: &[Model],
    xs: &DMatrix<f64>,
    ys: &DMatrix<f64>,
    names: &[String],
    polytope: &Polytope,
    alpha: f64,
    beta: f64,
) -> Vec<LmiMargin> {
    let mut margins = vec![LmiMargin {
        name: names[0].clone(),
        stiffness: None,
        value: sym_eig_range(xs).0,
        required: "> 0",
    }];
    for (i, m) in scaled.iter().enumerate() {
        let k = polytope.vertex(i);
        let cl = &m.a * xs + &m.b * ys;
        margins.push(LmiMargin {
            name: names[1 + 3 * i].clone(),
            stiffness: Some(k),
            value: sym_eig_range(&(he(&cl) + xs * (2.0 * alpha))).1,
            required: "< 0",
        });
        margins.push(LmiMargin {
            name: names[2 + 3 * i].clone(),
            stiffness: Some(k),
            value: sym_eig_range(&(he(&cl) + xs * (2.0 * beta))).0,
            required: "> 0",
        });
    }
    margins
}

/// Closed-loop eigenvalues (re, im) at the polytope's two vertices.
type VertexEigenvalues = [Vec<[f64; 2]>; 2];

/// The closed loop A + B·K of the design model (`model_at` k) in original units: its
/// eigenvalues at the two vertices, and its real parts on the grid, each required within
/// −β ≤ Re s ≤ −α.
fn closed_loop_region(
    model_at: impl Fn(f64) -> Model,
    k_full: &DMatrix<f64>,
    polytope: &Polytope,
    grid_points: usize,
    alpha: f64,
    beta: f64,
) -> Result<(VertexEigenvalues, (f64, f64)), DesignError> {
    let closed_at = |k: f64| {
        let m = model_at(k);
        eigenvalues(&(&m.a + &m.b * k_full))
    };
    let vertex_eigenvalues = [closed_at(polytope.k_min), closed_at(polytope.k_max)];
    let mut grid_real_part = (f64::INFINITY, f64::NEG_INFINITY);
    for k in polytope.grid(grid_points) {
        let (lo, hi) = real_range(&closed_at(k));
        for (value, ok, allowed) in [
            (hi, hi <= -alpha, format!("real part <= -{alpha}")),
            (lo, lo >= -beta, format!("real part >= -{beta}")),
        ] {
            if !ok {
                return Err(DesignError::Check(Check {
                    design: "controller",
                    check: "closed-loop eigenvalue region (catenary-aware model)".into(),
                    at: format!("k = {k} N/m"),
                    value,
                    allowed,
                }));
            }
        }
        grid_real_part = (grid_real_part.0.min(lo), grid_real_part.1.max(hi));
    }
    Ok((vertex_eigenvalues, grid_real_part))
}

/// The bounded-real lemma's matrix for r → z at γ² = `mu` (≺ 0 when the bound holds):
/// [He(A_cl X), B_w, (C_z X + D_zu Y)ᵀ; B_wᵀ, −1, D_zwᵀ; C_z X + D_zu Y, D_zw, −μ I].
fn bounded_real(
    he_closed: &DMatrix<f64>,
    bw: &DMatrix<f64>,
    z: &DMatrix<f64>,
    dzw: &DMatrix<f64>,
    mu: f64,
) -> DMatrix<f64> {
    let (n, nz) = (he_closed.nrows(), z.nrows());
    let d = n + 1 + nz;
    let mut m = DMatrix::zeros(d, d);
    m.view_mut((0, 0), (n, n)).copy_from(he_closed);
    m.view_mut((0, n), (n, 1)).copy_from(bw);
    m.view_mut((n, 0), (1, n)).copy_from(&bw.transpose());
    m[(n, n)] = -1.0;
    m.view_mut((0, n + 1), (n, nz)).copy_from(&z.transpose());
    m.view_mut((n + 1, 0), (nz, n)).copy_from(z);
    m.view_mut((n, n + 1), (1, nz)).copy_from(&dzw.transpose());
    m.view_mut((n + 1, n), (nz, 1)).copy_from(dzw);
    for i in 0..nz {
        m[(n + 1 + i, n + 1 + i)] = -mu;
    }
    m
}

/// The instrumented observer's LMIs in scaled coordinates: P ⪰ I, He(P·A − W·C) + 2γP ≺ 0
/// (strict by [`LMI_MARGIN`]), minimising t with ‖W‖ ≤ t. Returns P, W and the solution.
fn solve_instrumented(
    a_s: &DMatrix<f64>,
    c_s: &DMatrix<f64>,
    gamma: f64,
    lmi_margin: f64,
) -> Result<(DMatrix<f64>, DMatrix<f64>, lmi::Solution), DesignError> {
    let m = c_s.nrows();
    let mut prob = lmi::Problem::new();
    let pv = prob.sym_var(4);
    let wv: Vec<usize> = (0..4 * m).map(|_| prob.scalar_var()).collect();
    let bound = prob.scalar_var();
    let nv = prob.var_count();
    let wmat = move |v: &[f64]| DMatrix::from_fn(4, m, |i, j| v[wv[i * m + j]]);
    let eps = DMatrix::identity(4, 4) * lmi_margin;
    let solve_err = |source: lmi::LmiError, name: &str| DesignError::Solve {
        design: "observer",
        lmi: name.into(),
        source,
        hint: String::new(),
    };
    let (a1, c1, w1) = (a_s.clone(), c_s.clone(), wmat.clone());
    let decay = lmi::SymExpr::affine(nv, move |v| {
        let pm = pv.value(v);
        -(he(&(&pm * &a1 - w1(v) * &c1)) + &pm * (2.0 * gamma))
    });
    prob.psd("He(PA - WC) + 2gP < 0", decay.plus_constant(&-&eps))
        .map_err(|e| solve_err(e, "He(PA - WC) + 2gP < 0"))?;
    prob.psd(
        "P >= I",
        lmi::SymExpr::var(&pv).plus_constant(&-DMatrix::identity(4, 4)),
    )
    .map_err(|e| solve_err(e, "P >= I"))?;
    let w2 = wmat.clone();
    let norm = lmi::SymExpr::affine(nv, move |v| {
        let w = w2(v);
        let mut b = DMatrix::zeros(4 + m, 4 + m);
        for i in 0..4 + m {
            b[(i, i)] = v[bound];
        }
        b.view_mut((0, 4), (4, m)).copy_from(&w);
        b.view_mut((4, 0), (m, 4)).copy_from(&w.transpose());
        b
    });
    prob.psd("[tI, W; W', tI] >= 0", norm)
        .map_err(|e| solve_err(e, "||W|| <= t"))?;
    prob.add_objective(bound, 1.0);
    let sol = prob.solve().map_err(|e| DesignError::Solve {
        design: "observer",
        lmi: "instrumented: He(PA - WC) + 2gP < 0".into(),
        source: e,
        hint: "; the kinematic sensors must make the pantograph observable (measure head_displacement)".into(),
    })?;
    let (ps, w) = (pv.value(&sol.x), wmat(&sol.x));
    Ok((ps, w, sol))
}

/// The kinematic output row of `sensor` for the pantograph-alone model (state x1, ẋ1, x2, ẋ2).
fn output_row(p: &Pantograph, sensor: Sensor) -> [f64; 4] {
    match sensor {
        Sensor::HeadDisplacement => [1.0, 0.0, 0.0, 0.0],
        Sensor::HeadVelocity => [0.0, 1.0, 0.0, 0.0],
        Sensor::HeadAcceleration => [-p.k1 / p.m1, -p.b1 / p.m1, p.k1 / p.m1, p.b1 / p.m1],
        Sensor::FrameDisplacement => [0.0, 0.0, 1.0, 0.0],
        Sensor::FrameVelocity => [0.0, 0.0, 0.0, 1.0],
        Sensor::Force => [0.0; 4],
    }
}

/// The instrumented observer for the kinematic sensors of `sensors`, decay rate `gamma`.
pub fn synthesize_observer(
    p: &Pantograph,
    polytope: &Polytope,
    sensors: &[Sensor],
    gamma: f64,
    force: f64,
) -> Result<ObserverDesign, DesignError> {
    crate::with_rising_strictness(|strictness| {
        synthesize_observer_with(p, polytope, sensors, gamma, force, margin(strictness))
    })
}

fn synthesize_observer_with(
    p: &Pantograph,
    polytope: &Polytope,
    sensors: &[Sensor],
    gamma: f64,
    force: f64,
    lmi_margin: f64,
) -> Result<ObserverDesign, DesignError> {
    let kin: Vec<Sensor> = sensors
        .iter()
        .copied()
        .filter(|s| s.kinematic_index().is_some())
        .collect();
    let m = kin.len();
    let a = crate::linalg::dyn_of(&p.a(0.0));
    let c = DMatrix::from_fn(m, 4, |i, j| output_row(p, kin[i])[j]);
    let t = state_scale(p, polytope, force, 1.0, false, &[])
        .rows(0, 4)
        .into_owned();
    let (tm, ti) = (diag(&t), diag(&t.map(|x| 1.0 / x)));
    // Each channel in units of its typical size (the scaled state's rows of C).
    let cs_raw = &c * &ti;
    let s = DVector::from_fn(m, |i, _| 1.0 / cs_raw.row(i).norm().max(f64::MIN_POSITIVE));
    let (a_s, c_s) = (&tm * &a * &ti, diag(&s) * &cs_raw);
    let (ps, w, sol) = solve_instrumented(&a_s, &c_s, gamma, lmi_margin)?;
    let ps_inv = spd_inverse(&ps).ok_or_else(|| {
        DesignError::Check(Check {
            design: "observer",
            check: "P > 0".into(),
            at: "scaled coordinates".into(),
            value: sym_eig_range(&ps).0,
            allowed: "> 0".into(),
        })
    })?;
    let ls = &ps_inv * w;
    let l = &ti * &ls * diag(&s);
    let margin = sym_eig_range(&(he(&(&ps * &a_s - &ps * &ls * &c_s)) + &ps * (2.0 * gamma))).1;
    let margins = vec![
        LmiMargin {
            name: "P > 0 (scaled)".into(),
            stiffness: None,
            value: sym_eig_range(&ps).0,
            required: "> 0",
        },
        LmiMargin {
            name: "He(P(A - LC)) + 2gP < 0".into(),
            stiffness: None,
            value: margin,
            required: "< 0",
        },
    ];
    for m in &margins {
        m.require("observer")?;
    }
    let err = &a - &l * &c;
    let eig = eigenvalues(&err);
    let (lo, hi) = real_range(&eig);
    if hi > -gamma {
        return Err(DesignError::Check(Check {
            design: "observer",
            check: "error-dynamics eigenvalues".into(),
            at: "A(0) - LC".into(),
            value: hi,
            allowed: format!("real part <= -{gamma}"),
        }));
    }
    let fastest = eig.iter().map(|e| e[0].hypot(e[1])).fold(0.0, f64::max);
    let mut cols = [[0.0; 4]; 5];
    for (i, sensor) in kin.iter().enumerate() {
        if let Some(j) = sensor.kinematic_index() {
            for r in 0..4 {
                cols[j][r] = l[(r, i)];
            }
        }
    }
    Ok(ObserverDesign {
        form: ObserverForm::Instrumented,
        gains: ObserverGains::Instrumented(cols),
        p: &tm * &ps * &tm,
        scaling: t.iter().copied().collect(),
        p_scaled_eigen: sym_eig_range(&ps),
        solver: SolveInfo::from(&sol),
        lmi_margins: margins,
        vertex_eigenvalues: [eig.clone(), eig],
        grid_real_part: (lo, hi),
        grid_lmi_margin: margin,
        fastest_mode: fastest,
        grid_points: 1,
    })
}
