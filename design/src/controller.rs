//! State feedback with integral action: LMIs (10) on the augmented system (9).
//!
//! Find X ≻ 0 with, at both vertices i, α-stability and β-boundedness of the closed loop:
//!   F_i X + X F_iᵀ − G Gᵀ ≺ −2α X   and   F_i X + X F_iᵀ − G Gᵀ ≻ −2β X,
//! then K = ½·Gᵀ X⁻¹ and u = −K·[z; w] (Proposition 1). The LMIs are affine in k, so the vertices
//! certify every frozen k in [K̲, K̄] and, through the common X, any variation of k(t) (ERRATA 8).
//!
//! Objective: maximise tr(X_s) in the scaled coordinates (see `scaling`), i.e. the smallest
//! gain that meets the region. Strictness: the region is tightened by δ = RATE_MARGIN·(β − α) on
//! both sides, so the non-strict solver constraints imply the strict LMIs for X ≻ 0.

use nalgebra::{DMatrix, DVector, RowVector5};
use plant_model::{Pantograph, Polytope};
use protocol::ControllerGains;

use crate::linalg::{dyn_of, eigenvalues, spd_inverse, sym_eig_range};
use crate::scaling::{balance, diag, spectral_radius};
use crate::{largest_feasible, Check, DesignError, LmiMargin, SolveInfo, RATE_MARGIN};

/// Result of the controller synthesis, with its verification.
#[derive(Debug, Clone)]
pub struct ControllerDesign {
    pub gains: ControllerGains,
    /// X in original units.
    pub x: DMatrix<f64>,
    /// Diagonal of the final scaling T (z_s = T·z).
    pub scaling: Vec<f64>,
    /// Eigenvalue range of the scaled X_s = T X T.
    pub x_scaled_eigen: (f64, f64),
    pub solver: SolveInfo,
    pub lmi_margins: Vec<LmiMargin>,
    /// Closed-loop eigenvalues at K̲ and K̄.
    pub vertex_eigenvalues: [Vec<[f64; 2]>; 2],
    /// (min, max) real part of the closed-loop eigenvalues over the grid.
    pub grid_real_part: (f64, f64),
    pub grid_points: usize,
    /// The catenary-aware design's model and H∞ bound (None: the paper's design).
    pub robust: Option<crate::wire::RobustInfo>,
}

struct Data {
    f: [DMatrix<f64>; 2],
    g: DMatrix<f64>,
}

impl Data {
    fn scaled(&self, t: &DVector<f64>) -> Data {
        let (tm, ti) = (diag(t), diag(&t.map(|x| 1.0 / x)));
        Data {
            f: [&tm * &self.f[0] * &ti, &tm * &self.f[1] * &ti],
            g: &tm * &self.g,
        }
    }
}

pub fn synthesize(
    pantograph: &Pantograph,
    polytope: &Polytope,
    alpha: f64,
    beta: f64,
    grid_points: usize,
) -> Result<ControllerDesign, DesignError> {
    // As the observer's: a solution failing a check by a rounding margin, or a solve that
    // stopped numerically, is solved again with the region's strictness margin ×10 (twice at
    // most). Seen: m1 = 11 kg, K0 = 2 000 N/m, α = 5: the vertex LMI came back at +5.3e-4.
    crate::with_rising_strictness(|strictness| {
        synthesize_with(pantograph, polytope, alpha, beta, grid_points, strictness)
    })
}

/// X_s > 0 and LMI (10) at both vertices at the solution, each with the sign it must have.
fn region_margins(
    scaled: &Data,
    x_s: &DMatrix<f64>,
    x_scaled_min: f64,
    polytope: &Polytope,
    alpha: f64,
    beta: f64,
) -> Vec<LmiMargin> {
    let mut margins = vec![LmiMargin {
        name: "X > 0 (scaled)".into(),
        stiffness: None,
        value: x_scaled_min,
        required: "> 0",
    }];
    for (i, f) in scaled.f.iter().enumerate() {
        let m = f * x_s + x_s * f.transpose() - &scaled.g * scaled.g.transpose();
        let upper = sym_eig_range(&(&m + x_s * (2.0 * alpha))).1;
        let lower = sym_eig_range(&(&m + x_s * (2.0 * beta))).0;
        let k = polytope.vertex(i);
        margins.push(LmiMargin {
            name: format!("(10) FX+XF'-GG'+2aX < 0, vertex {}", i + 1),
            stiffness: Some(k),
            value: upper,
            required: "< 0",
        });
        margins.push(LmiMargin {
            name: format!("(10) FX+XF'-GG'+2bX > 0, vertex {}", i + 1),
            stiffness: Some(k),
            value: lower,
            required: "> 0",
        });
    }
    margins
}

fn synthesize_with(
    pantograph: &Pantograph,
    polytope: &Polytope,
    alpha: f64,
    beta: f64,
    grid_points: usize,
    strictness: i32,
) -> Result<ControllerDesign, DesignError> {
    let data = Data {
        f: [0, 1].map(|i| dyn_of(&pantograph.augmented_a(polytope.vertex(i)))),
        g: dyn_of(&pantograph.augmented_b()),
    };
    let k_mid = 0.5 * (polytope.k_min + polytope.k_max);

    // Stage 1: balance A at the mean stiffness; scale w so its row (−k·x1) has the size of the
    // dynamics' spectral radius.
    let a_mid = dyn_of(&pantograph.a(k_mid));
    let d = balance(&a_mid);
    let a_bal = diag(&d.map(|x| 1.0 / x)) * &a_mid * diag(&d);
    let rho = spectral_radius(&a_bal).max(f64::MIN_POSITIVE);
    let t_x1 = 1.0 / d[0];
    let shape = DVector::from_vec(vec![
        t_x1,
        1.0 / d[1],
        1.0 / d[2],
        1.0 / d[3],
        rho * t_x1 / k_mid,
    ]);
    // Overall size: X_s scales with c² and, at the α bound, X ~ GGᵀ/(2α); pick c so that X_s is
    // of order one. A common factor does not change the design (tr(c²X_s) has the same argmax).
    let g_s = data.g.component_mul(&shape).norm();
    let t = shape * ((2.0 * alpha.max(1.0)).sqrt() / g_s);

    let (x_s, solver) = solve_scaled(&data.scaled(&t), alpha, beta, strictness)?;

    // Back to original units: X = T⁻¹ X_s T⁻¹, K = ½ Gᵀ X⁻¹ = ½ G_sᵀ X_s⁻¹ T.
    let scaled = data.scaled(&t);
    let x_s_inv = spd_inverse(&x_s).ok_or_else(|| {
        DesignError::Check(Check {
            design: "controller",
            check: "X > 0".into(),
            at: "scaled coordinates".into(),
            value: sym_eig_range(&x_s).0,
            allowed: "> 0".into(),
        })
    })?;
    let k_s = scaled.g.transpose() * &x_s_inv * 0.5;
    let k_row = k_s * diag(&t);
    let gain = RowVector5::from_iterator(k_row.iter().copied());
    let t_inv = diag(&t.map(|x| 1.0 / x));
    let x = &t_inv * &x_s * &t_inv;

    // A-posteriori verification, independent of the solver's status word (ERRATA 11).
    let x_scaled_eigen = sym_eig_range(&x_s);
    let lmi_margins = region_margins(&scaled, &x_s, x_scaled_eigen.0, polytope, alpha, beta);
    for m in &lmi_margins {
        m.require("controller")?;
    }

    let region = |k: f64| eigenvalues(&dyn_of(&pantograph.closed_loop(k, &gain)));
    let vertex_eigenvalues = [region(polytope.k_min), region(polytope.k_max)];
    let mut grid_real_part = (f64::INFINITY, f64::NEG_INFINITY);
    for k in polytope.grid(grid_points) {
        let (lo, hi) = pantograph
            .closed_loop(k, &gain)
            .complex_eigenvalues()
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), l| {
                (lo.min(l.re), hi.max(l.re))
            });
        for (value, ok) in [(hi, hi <= -alpha), (lo, lo >= -beta)] {
            if !ok {
                return Err(DesignError::Check(Check {
                    design: "controller",
                    check: "closed-loop eigenvalue region".into(),
                    at: format!("k = {k} N/m"),
                    value,
                    allowed: format!("real part in [-{beta}, -{alpha}]"),
                }));
            }
        }
        grid_real_part = (grid_real_part.0.min(lo), grid_real_part.1.max(hi));
    }

    Ok(ControllerDesign {
        gains: ControllerGains {
            k: [gain[0], gain[1], gain[2], gain[3], gain[4]],
            k_actuator: None,
            resonators: Default::default(),
        },
        x,
        scaling: t.iter().copied().collect(),
        x_scaled_eigen,
        solver,
        lmi_margins,
        vertex_eigenvalues,
        grid_real_part,
        grid_points: grid_points.max(2),
        robust: None,
    })
}

/// Problem (10) in scaled coordinates with the vertex LMIs `which` (indices into CONSTRAINTS).
/// Bound on X_s when (10) is unbounded (a region the open loop already meets leaves every
/// multiple of a solution a solution, and trace X has no maximum: Clarabel reports
/// DualInfeasible, which would read as "no alpha is feasible"). Shrinking a
/// solution keeps (10), so the bound loses no feasible region.
const X_BOUND_WHEN_UNBOUNDED: f64 = 1.0;

fn problem(
    d: &Data,
    alpha: f64,
    beta: f64,
    which: &[usize],
    bound: Option<f64>,
    strictness: i32,
) -> Result<(lmi::Problem, lmi::SymVar), lmi::LmiError> {
    let n = 5;
    // Strictness as a rate margin (α + δ, β − δ) rather than an absolute ε·I: the LMIs are
    // homogeneous in (X, GGᵀ), so an absolute margin would depend on the solution's size.
    let delta = RATE_MARGIN * (beta - alpha) * 10f64.powi(strictness);
    let ggt = &d.g * d.g.transpose();
    let mut p = lmi::Problem::new();
    let x = p.sym_var(n);
    let xe = lmi::SymExpr::var(&x);
    // X ⪰ 0 needs no cone of its own when both bounds are present: lower − upper = 2(β−α)X ⪰ 0.
    // (X ≻ 0 is still verified afterwards.) A single-LMI problem keeps it explicitly.
    if which.len() < 4 {
        p.psd("X > 0", xe.clone())?;
    }
    for &c in which {
        let (i, upper) = (c / 2, c % 2 == 0);
        let m = xe.lyapunov(&d.f[i]).plus_constant(&(-&ggt));
        if upper {
            p.nsd(CONSTRAINTS[c], m.plus(&xe.scale(2.0 * (alpha + delta))))?;
        } else {
            p.psd(CONSTRAINTS[c], m.plus(&xe.scale(2.0 * (beta - delta))))?;
        }
    }
    if let Some(bound) = bound {
        p.nsd(
            "X bounded",
            xe.plus_constant(&(-DMatrix::<f64>::identity(n, n) * bound)),
        )?;
    }
    p.maximize_trace(&x);
    Ok((p, x))
}

/// One solve of (10) in scaled coordinates: returns X_s. On failure, names the first vertex LMI
/// that cannot hold even alone, and the largest α that is feasible with this β.
fn solve_scaled(
    d: &Data,
    alpha: f64,
    beta: f64,
    strictness: i32,
) -> Result<(DMatrix<f64>, SolveInfo), DesignError> {
    let all = [0, 1, 2, 3];
    let mut bound = None;
    let source = loop {
        let (p, x) = problem(d, alpha, beta, &all, bound, strictness).map_err(|source| {
            DesignError::Solve {
                design: "controller",
                lmi: "(10)".into(),
                source,
                hint: String::new(),
            }
        })?;
        match p.solve() {
            Ok(sol) => return Ok((x.value(&sol.x), SolveInfo::from(&sol))),
            // Feasible, with X unbounded: solve again with X bounded.
            Err(lmi::LmiError::Unbounded { .. }) if bound.is_none() => {
                bound = Some(X_BOUND_WHEN_UNBOUNDED);
            }
            Err(source) => break source,
        }
    };
    // The direct solve stopped without a verdict: the margin problem, always strictly
    // feasible and bounded, says on which side of the boundary this region lies.
    let verdict = match &source {
        lmi::LmiError::NumericalFailure { status, iterations } => {
            match margin(d, alpha, beta, &all) {
                Ok((t, x_s, info)) if t > MARGIN_TOLERANCE => return Ok((x_s, info)),
                Ok((t, _, _)) => lmi::LmiError::Infeasible {
                    status: *status,
                    detail: Some(format!(
                        " after {iterations} iterations; {} by the margin problem, \
                         whose best margin is {t:.3e}",
                        if t < -MARGIN_TOLERANCE {
                            "certified"
                        } else {
                            "on the boundary within the solver's accuracy"
                        }
                    )),
                },
                Err(_) => source,
            }
        }
        _ => source,
    };
    let feasible = |alpha: f64, which: &[usize]| {
        margin(d, alpha, beta, which).is_ok_and(|(t, _, _)| t > MARGIN_TOLERANCE)
    };
    let lmi = all
        .iter()
        .find(|&&c| !feasible(alpha, &[c]))
        .map(|&c| CONSTRAINTS[c].to_string())
        .unwrap_or_else(|| "(10), the four vertex LMIs jointly".to_string());
    let hint = match largest_feasible(0.0, alpha, |a| feasible(a, &all)) {
        Some(a) => format!("; the largest feasible alpha with beta = {beta} is about {a:.4}"),
        None => format!("; no alpha >= 0 is feasible with beta = {beta}"),
    };
    Err(DesignError::Solve {
        design: "controller",
        lmi,
        source: verdict,
        hint,
    })
}

/// Margins below this (in the scaled coordinates, where X_s is of order one) are within the
/// solver's accuracy (its tolerances are 1e-7): neither side of the boundary is certified.
const MARGIN_TOLERANCE: f64 = 1e-6;

/// Bound on X_s in the margin problem. The LMIs are not homogeneous (−GGᵀ), so the bound could
/// cut off solutions; X_s is scaled to order one, and this leaves three decades of room.
const MARGIN_X_BOUND: f64 = 1e3;

/// The margin problem of (10) with the vertex LMIs `which`: maximise t subject to
/// F X + X Fᵀ − G Gᵀ + 2αX ⪯ −t·I, F X + X Fᵀ − G Gᵀ + 2βX ⪰ t·I, X ⪰ t·I, X ⪯ R·I, t ≤ 1. It is
/// strictly feasible (X = I/2, t very negative) and bounded, so the interior-point solver reaches
/// its optimum where the design problem, near the boundary of its feasible set, can stop
/// numerically; t* > 0 is a solution of (10) with margin t*, t* < 0 certifies that none exists
/// (with X ⪯ R·I). Returns t*, X_s and the solve's figures.
fn margin(
    d: &Data,
    alpha: f64,
    beta: f64,
    which: &[usize],
) -> Result<(f64, DMatrix<f64>, SolveInfo), lmi::LmiError> {
    let n = 5;
    let eye = DMatrix::<f64>::identity(n, n);
    let ggt = &d.g * d.g.transpose();
    let mut p = lmi::Problem::new();
    let x = p.sym_var(n);
    let t = p.scalar_var();
    let xe = lmi::SymExpr::var(&x);
    let te = lmi::SymExpr::scalar(t, eye.clone());
    p.psd("X > tI", xe.minus(&te))?;
    p.nsd("X bounded", xe.plus_constant(&(-&eye * MARGIN_X_BOUND)))?;
    p.psd(
        "t <= 1",
        lmi::SymExpr::scalar(t, -DMatrix::<f64>::identity(1, 1))
            .plus_constant(&DMatrix::<f64>::identity(1, 1)),
    )?;
    for &c in which {
        let (i, upper) = (c / 2, c % 2 == 0);
        let m = xe.lyapunov(&d.f[i]).plus_constant(&(-&ggt));
        if upper {
            p.nsd(CONSTRAINTS[c], m.plus(&xe.scale(2.0 * alpha)).plus(&te))?;
        } else {
            p.psd(CONSTRAINTS[c], m.plus(&xe.scale(2.0 * beta)).minus(&te))?;
        }
    }
    p.add_objective(t, -1.0);
    let sol = p.solve()?;
    Ok((sol.x[t], x.value(&sol.x), SolveInfo::from(&sol)))
}

const CONSTRAINTS: [&str; 4] = [
    "(10) F1X+XF1'-GG' < -2aX at vertex 1 (K_min)",
    "(10) F1X+XF1'-GG' > -2bX at vertex 1 (K_min)",
    "(10) F2X+XF2'-GG' < -2aX at vertex 2 (K_max)",
    "(10) F2X+XF2'-GG' > -2bX at vertex 2 (K_max)",
];
