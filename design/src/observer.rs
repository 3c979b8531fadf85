//! Observer LMIs (14) with decay rate γ, in the paper's form or the normalised form (ERRATA 7).
//!
//! Find P ≻ 0 with Aᵢᵀ P + P Aᵢ − CᵢᵀCᵢ ≺ −2γ P at both vertices; then Lᵢ = ½·P⁻¹ Cᵢᵀ makes
//! (Aᵢ − LᵢCᵢ)ᵀP + P(Aᵢ − LᵢCᵢ) ≺ −2γP: the estimation error decays at rate ≥ γ at each vertex.
//! - paper: Cᵢ = [Kᵢ 0 0 0]. Between the vertices L(μ)C(k) = ½P⁻¹k²e1e1ᵀ is quadratic in k, so
//!   the vertices do not certify the interior; it is checked on the grid and reported.
//! - normalized: measurement K0·y/k, C = [K0 0 0 0] at both vertices. The LMIs are then affine
//!   in k and certify every k(t) in [K̲, K̄], however fast it varies.
//!
//! Objective: maximise tr(P_s) in scaled coordinates: the smallest gains that certify γ.
//! Strictness: the rate is tightened to γ + RATE_MARGIN·max(γ, 1).

use nalgebra::{DMatrix, DVector, Matrix4, RowVector4, Vector4};
use plant_model::{Pantograph, Polytope};
use protocol::scenario::ObserverForm;
use protocol::ObserverGains;

use crate::linalg::{dyn_of, eigenvalues, real_range, spd_inverse, sym_eig_range};
use crate::scaling::{balance, diag};
use crate::{largest_feasible, Check, DesignError, LmiMargin, SolveInfo, RATE_MARGIN};

#[derive(Debug, Clone)]
pub struct ObserverDesign {
    pub form: ObserverForm,
    pub gains: ObserverGains,
    /// P in original units.
    pub p: DMatrix<f64>,
    pub scaling: Vec<f64>,
    pub p_scaled_eigen: (f64, f64),
    pub solver: SolveInfo,
    pub lmi_margins: Vec<LmiMargin>,
    /// Error-dynamics eigenvalues at K̲ and K̄.
    pub vertex_eigenvalues: [Vec<[f64; 2]>; 2],
    /// (min, max) real part of the error-dynamics eigenvalues over the grid.
    pub grid_real_part: (f64, f64),
    /// max over the grid of λ_max((A−LC)ᵀP + P(A−LC) + 2γP) in scaled coordinates: < 0 certifies
    /// decay rate γ at every frozen k of the grid.
    pub grid_lmi_margin: f64,
    /// Largest eigenvalue modulus of the error dynamics over the grid, 1/s (how stiff the
    /// observer's ODE is: explicit RK4 would need h·|λ|max substeps per step).
    pub fastest_mode: f64,
    pub grid_points: usize,
}

impl ObserverDesign {
    /// Whether the decay rate γ holds on the whole grid (always true for the normalised form).
    pub fn grid_certified(&self) -> bool {
        self.grid_lmi_margin < 0.0
    }
}

/// Output row C used by the error dynamics at stiffness k.
fn c_row(form: ObserverForm, k: f64, k0: f64) -> RowVector4<f64> {
    match form {
        ObserverForm::Paper => Pantograph::c(k),
        ObserverForm::Normalized => Pantograph::c(k0),
        // Designed by `catenary_aware::synthesize_observer`, never here.
        ObserverForm::Instrumented => Pantograph::c(k),
    }
}

pub fn synthesize(
    pantograph: &Pantograph,
    polytope: &Polytope,
    k0: f64,
    gamma: f64,
    form: ObserverForm,
    grid_points: usize,
) -> Result<ObserverDesign, DesignError> {
    // A solution that fails an a-posteriori check by a rounding margin, or a solve that stopped
    // numerically, is solved again with the LMI's strictness margins ×10 (rate) and ×100 (P),
    // up to STRICTNESS_RETRIES times:
    // the accepted design is strictly inside by a margin the checks see, never a looser check.
    // (Seen: a 6 kg head on a 2 000 N/m line, γ = 2: the decay LMI came back at +3.3e-5.)
    crate::with_rising_strictness(|strictness| {
        synthesize_with(
            pantograph,
            polytope,
            k0,
            gamma,
            form,
            grid_points,
            strictness,
        )
    })
}

fn synthesize_with(
    pantograph: &Pantograph,
    polytope: &Polytope,
    k0: f64,
    gamma: f64,
    form: ObserverForm,
    grid_points: usize,
    strictness: i32,
) -> Result<ObserverDesign, DesignError> {
    let a = [0, 1].map(|i| dyn_of(&pantograph.a(polytope.vertex(i))));
    let c = [0, 1].map(|i| dyn_of(&c_row(form, polytope.vertex(i), k0)));

    let t = scaling(pantograph, polytope, &c, gamma);
    let (p_s, solver) = solve_scaled(&a, &c, &t, gamma, strictness)?;

    // e_s = T e: P = T P_s T, L = T⁻¹ L_s with L_s = ½ P_s⁻¹ C_sᵀ and C_s = C T⁻¹.
    let (tm, ti) = (diag(&t), diag(&t.map(|x| 1.0 / x)));
    let p_s_inv = spd_inverse(&p_s).ok_or_else(|| {
        DesignError::Check(Check {
            design: "observer",
            check: "P > 0".into(),
            at: "scaled coordinates".into(),
            value: sym_eig_range(&p_s).0,
            allowed: "> 0".into(),
        })
    })?;
    let gain_of = |c: &DMatrix<f64>| -> [f64; 4] {
        let c_s = c * &ti;
        let l = &ti * (&p_s_inv * c_s.transpose() * 0.5);
        [l[0], l[1], l[2], l[3]]
    };
    let gains = match form {
        ObserverForm::Paper => ObserverGains::Paper([gain_of(&c[0]), gain_of(&c[1])]),
        ObserverForm::Normalized | ObserverForm::Instrumented => {
            ObserverGains::Normalized(gain_of(&c[0]))
        }
    };
    let p = &tm * &p_s * &tm;

    // Error dynamics at frozen k: A(k) − L(k)·C(k), with the scheduled gain of the paper form.
    // Fixed-size arithmetic: these run on every grid point.
    let error_matrix = |k: f64| -> Matrix4<f64> {
        let (l, c) = match &gains {
            ObserverGains::Paper([l1, l2]) => {
                let (mu1, mu2) = polytope.weights(k);
                (
                    Vector4::from(*l1) * mu1 + Vector4::from(*l2) * mu2,
                    Pantograph::c(k),
                )
            }
            ObserverGains::Normalized(l) => (Vector4::from(*l), Pantograph::c(k0)),
            ObserverGains::Instrumented(_) => (Vector4::zeros(), Pantograph::c(k0)),
        };
        pantograph.a(k) - l * c
    };
    // The Lyapunov decay LMI of the error dynamics in scaled coordinates.
    let t4 = Vector4::new(t[0], t[1], t[2], t[3]);
    let p_s4 = Matrix4::from_fn(|i, j| p_s[(i, j)]);
    let decay_lmi = |k: f64| -> f64 {
        let e = error_matrix(k);
        let acl_s = Matrix4::from_fn(|i, j| e[(i, j)] * t4[i] / t4[j]);
        let m = acl_s.transpose() * p_s4 + p_s4 * acl_s + p_s4 * (2.0 * gamma);
        (m + m.transpose()).scale(0.5).symmetric_eigenvalues().max()
    };
    let eigenvalues_at = |k: f64| eigenvalues(&dyn_of(&error_matrix(k)));

    let p_scaled_eigen = sym_eig_range(&p_s);
    let lmi_margins = vertex_margins(p_scaled_eigen.0, &decay_lmi, polytope);
    for m in &lmi_margins {
        m.require("observer")?;
    }

    let vertex_eigenvalues = [0, 1].map(|i| eigenvalues_at(polytope.vertex(i)));
    check_vertex_decay(&vertex_eigenvalues, polytope, gamma)?;
    let grid = check_grid(
        &error_matrix,
        &decay_lmi,
        polytope,
        grid_points,
        form,
        gamma,
    )?;
    let GridCheck {
        real_part: grid_real_part,
        lmi_margin: grid_lmi_margin,
        fastest_mode,
    } = grid;
    if form == ObserverForm::Normalized && grid_lmi_margin >= 0.0 {
        return Err(DesignError::Check(Check {
            design: "observer",
            check: "decay LMI on the grid (normalized form)".into(),
            at: format!("{grid_points} points of [K_min, K_max]"),
            value: grid_lmi_margin,
            allowed: "< 0".into(),
        }));
    }

    Ok(ObserverDesign {
        form,
        gains,
        p,
        scaling: t.iter().copied().collect(),
        p_scaled_eigen,
        solver,
        lmi_margins,
        vertex_eigenvalues,
        grid_real_part,
        grid_lmi_margin,
        fastest_mode,
        grid_points: grid_points.max(2),
    })
}

/// The state scaling T (e_s = T e): A balanced at the mean stiffness, with an overall size that
/// makes P_s of order one (P_s scales with 1/c² and P ~ CᵀC/(2γ); a common factor leaves the
/// design unchanged).
fn scaling(
    pantograph: &Pantograph,
    polytope: &Polytope,
    c: &[DMatrix<f64>; 2],
    gamma: f64,
) -> DVector<f64> {
    let k_mid = 0.5 * (polytope.k_min + polytope.k_max);
    let shape = balance(&dyn_of(&pantograph.a(k_mid))).map(|x| 1.0 / x);
    let c_s = (0..2)
        .map(|i| c[i].component_div(&shape.transpose()).norm())
        .fold(0.0, f64::max);
    shape * (c_s / (2.0 * gamma.max(1.0)).sqrt())
}

/// P_s > 0 and the decay LMI (14) at both vertices, each with the sign it must have.
fn vertex_margins(
    p_scaled_min: f64,
    decay_lmi: &dyn Fn(f64) -> f64,
    polytope: &Polytope,
) -> Vec<LmiMargin> {
    let mut margins = vec![LmiMargin {
        name: "P > 0 (scaled)".into(),
        stiffness: None,
        value: p_scaled_min,
        required: "> 0",
    }];
    for i in 0..2 {
        let k = polytope.vertex(i);
        margins.push(LmiMargin {
            name: format!("(14) (A-LC)'P+P(A-LC)+2gP < 0, vertex {}", i + 1),
            stiffness: Some(k),
            value: decay_lmi(k),
            required: "< 0",
        });
    }
    margins
}

/// The error dynamics' extremes on the stiffness grid.
struct GridCheck {
    /// (most negative, least negative) real part of the eigenvalues.
    real_part: (f64, f64),
    /// Largest eigenvalue of the decay LMI (< 0: the rate γ holds there).
    lmi_margin: f64,
    /// Largest eigenvalue modulus, 1/s.
    fastest_mode: f64,
}

/// The error dynamics A(k) − L(k)·C(k) on `grid_points` of the polytope: the normalised and
/// instrumented forms must decay at γ everywhere, the paper form at least be stable between
/// its vertices (its LMI margin is reported).
fn check_grid(
    error_matrix: &dyn Fn(f64) -> Matrix4<f64>,
    decay_lmi: &dyn Fn(f64) -> f64,
    polytope: &Polytope,
    grid_points: usize,
    form: ObserverForm,
    gamma: f64,
) -> Result<GridCheck, DesignError> {
    let mut real_part = (f64::INFINITY, f64::NEG_INFINITY);
    let mut lmi_margin = f64::NEG_INFINITY;
    let mut fastest_mode = 0.0f64;
    for k in polytope.grid(grid_points) {
        let eigs = error_matrix(k).complex_eigenvalues();
        fastest_mode = eigs.iter().map(|l| l.norm()).fold(fastest_mode, f64::max);
        let (lo, hi) = eigs
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), l| {
                (lo.min(l.re), hi.max(l.re))
            });
        real_part = (real_part.0.min(lo), real_part.1.max(hi));
        lmi_margin = lmi_margin.max(decay_lmi(k));
        // Between the vertices only the normalised form is guaranteed the rate γ; the paper form
        // must at least be stable there, and its grid margin is reported.
        let (ok, allowed) = match form {
            ObserverForm::Normalized | ObserverForm::Instrumented => {
                (hi <= -gamma, format!("real part <= -{gamma}"))
            }
            ObserverForm::Paper => (hi < 0.0, "real part < 0".to_string()),
        };
        if !ok {
            return Err(DesignError::Check(Check {
                design: "observer",
                check: "error dynamics on the grid".into(),
                at: format!("k = {k} N/m"),
                value: hi,
                allowed,
            }));
        }
    }
    Ok(GridCheck {
        real_part,
        lmi_margin,
        fastest_mode,
    })
}

/// Every error eigenvalue at the two vertices decays at least at γ.
fn check_vertex_decay(
    vertex_eigenvalues: &[Vec<[f64; 2]>; 2],
    polytope: &Polytope,
    gamma: f64,
) -> Result<(), DesignError> {
    for (i, eigs) in vertex_eigenvalues.iter().enumerate() {
        let hi = real_range(eigs).1;
        if hi > -gamma {
            return Err(DesignError::Check(Check {
                design: "observer",
                check: "error decay rate at the vertex".into(),
                at: format!("vertex {} (k = {} N/m)", i + 1, polytope.vertex(i)),
                value: hi,
                allowed: format!("real part <= -{gamma}"),
            }));
        }
    }
    Ok(())
}

/// Smallest eigenvalue the observer LMI demands of P_s (scaled coordinates, where P_s is of
/// order one): at γ = 10 the bare P ⪰ 0 let the solver return λmin(P_s) = −1.4e-9, which the
/// check rightly refused; with the margin the solution is strictly inside. 1e-6 was too much:
/// it cut the largest feasible γ of the paper scenario from above 200 to 158.8.
///
/// The solver meets P ⪰ ε·I only to its accuracy, which depends on the BLAS kernel: the paper
/// scenario at γ = 10.1 came back with λmin(P_s) = −1.9e-6 under OpenBLAS's Zen and Haswell
/// kernels (and > 0 under Sandybridge and Nehalem). A solution whose λmin(P_s) is not positive
/// is solved again with the margin ×100 ([`P_MARGIN_RETRIES`] times): only such γ pay for the
/// larger margin, and every accepted P still passes the a-posteriori checks.
const P_MARGIN: f64 = 1e-8;
const P_MARGIN_RETRIES: i32 = 2;

/// Scaled problem data of (14).
struct Scaled {
    a: [DMatrix<f64>; 2],
    c: [DMatrix<f64>; 2],
}

/// Bound on P_s when (14) is unbounded: for a γ below the plant's own decay rate (e.g. γ = 0
/// with a 6 kg head on a 2 000 N/m line) a common Lyapunov P of A + γI exists, every multiple
/// of it satisfies (14), and maximising trace P has no solution (Clarabel: DualInfeasible,
/// which would read as "infeasible even for gamma = 0"). Shrinking a solution keeps (14), so
/// the bound loses no feasible rate; P_s is of order one where the problem is bounded.
const P_BOUND_WHEN_UNBOUNDED: f64 = 1.0;

/// Problem (14) in scaled coordinates with the vertex LMIs `which`, P_s ⪯ `bound`·I if given.
fn problem(
    d: &Scaled,
    gamma: f64,
    which: &[usize],
    margin: f64,
    bound: Option<f64>,
    strictness: i32,
) -> Result<(lmi::Problem, lmi::SymVar), lmi::LmiError> {
    // Strictness as a rate margin γ + δ (homogeneous in (P, CᵀC), unlike an absolute ε·I).
    let delta = RATE_MARGIN * gamma.max(1.0) * 10f64.powi(strictness);
    let mut p = lmi::Problem::new();
    let x = p.sym_var(4);
    let pe = lmi::SymExpr::var(&x);
    // P ⪰ ε·I, not P ⪰ 0: an accepted P is strictly positive by a margin the a-posteriori
    // check can see (P_s is of order one by the scaling, so ε is relative).
    let n = x.dim();
    p.psd(
        "P > 0",
        pe.plus_constant(&(-DMatrix::<f64>::identity(n, n) * margin)),
    )?;
    if let Some(bound) = bound {
        p.nsd(
            "P bounded",
            pe.plus_constant(&(-DMatrix::<f64>::identity(n, n) * bound)),
        )?;
    }
    for &i in which {
        let ctc = d.c[i].transpose() * &d.c[i];
        p.nsd(
            CONSTRAINTS[i],
            pe.lyapunov(&d.a[i].transpose())
                .plus(&pe.scale(2.0 * (gamma + delta)))
                .plus_constant(&(-ctc)),
        )?;
    }
    p.maximize_trace(&x);
    Ok((p, x))
}

/// One solve of (14) in scaled coordinates: returns P_s. On failure, names the vertex LMI that
/// cannot hold alone and the largest feasible γ.
fn solve_scaled(
    a: &[DMatrix<f64>; 2],
    c: &[DMatrix<f64>; 2],
    t: &DVector<f64>,
    gamma: f64,
    strictness: i32,
) -> Result<(DMatrix<f64>, SolveInfo), DesignError> {
    let (tm, ti) = (diag(t), diag(&t.map(|x| 1.0 / x)));
    let d = Scaled {
        a: [&tm * &a[0] * &ti, &tm * &a[1] * &ti],
        c: [&c[0] * &ti, &c[1] * &ti],
    };
    let (mut retry, mut bound) = (strictness, None);
    let source = loop {
        let margin = P_MARGIN * 100f64.powi(retry);
        let (p, x) = problem(&d, gamma, &[0, 1], margin, bound, strictness).map_err(|source| {
            DesignError::Solve {
                design: "observer",
                lmi: "(14)".into(),
                source,
                hint: String::new(),
            }
        })?;
        match p.solve() {
            Ok(sol) => {
                let p_s = x.value(&sol.x);
                // Strictly positive, or the last margin: the caller's checks judge it.
                if sym_eig_range(&p_s).0 > 0.0 || retry >= P_MARGIN_RETRIES {
                    return Ok((p_s, SolveInfo::from(&sol)));
                }
                retry += 1;
            }
            // Feasible, with P unbounded: solve again with P bounded.
            Err(lmi::LmiError::Unbounded { .. }) if bound.is_none() => {
                bound = Some(P_BOUND_WHEN_UNBOUNDED);
            }
            // A larger margin cannot make an infeasible problem feasible.
            Err(source) => break source,
        }
    };
    let solves = |gamma: f64, which: &[usize]| {
        problem(&d, gamma, which, P_MARGIN, Some(P_BOUND_WHEN_UNBOUNDED), 0)
            .is_ok_and(|(p, _)| p.solve().is_ok())
    };
    let lmi = [0, 1]
        .iter()
        .find(|&&i| !solves(gamma, &[i]))
        .map(|&i| CONSTRAINTS[i].to_string())
        .unwrap_or_else(|| "(14), both vertex LMIs jointly".to_string());
    let hint = match largest_feasible(0.0, gamma, |g| solves(g, &[0, 1])) {
        Some(g) => format!("; the largest feasible gamma is about {g:.4}"),
        None => "; infeasible even for gamma = 0".to_string(),
    };
    Err(DesignError::Solve {
        design: "observer",
        lmi,
        source,
        hint,
    })
}

const CONSTRAINTS: [&str; 2] = [
    "(14) A1'P+PA1-C1'C1 < -2gP at vertex 1 (K_min)",
    "(14) A2'P+PA2-C2'C2 < -2gP at vertex 2 (K_max)",
];
