//! A certificate for the sampled loop: the one-step maps M(k) of the loop as it is executed
//! (plant under zero-order hold with its integrator, the observer's RK4 substeps, the
//! controller's integrator) on a stiffness grid, and a Lyapunov function for them.
//!
//! The LMI finds V(x, k) = xᵀ P(k) x with P affine in k, P ⪰ I, and
//! M(k)ᵀ P(k') M(k) ⪯ r² P(k) for every stiffness k' one step can reach from k (|k' − k| ≤ Δ,
//! Δ the fastest change of k over one step of the run), where r² = 1 − ½(1 − ρ²) keeps half
//! of the spectral margin of the worst map (ρ its spectral radius) as a strict decay. The
//! a-posteriori check computes, on a denser grid, the contraction of V over one step,
//! c(k) = max over k' of λmax(P(k)^−½ M(k)ᵀ P(k') M(k) P(k)^−½), and certifies only if every
//! c(k) < 1 (V is affine in k', so the worst k' is an end of [k − Δ, k + Δ]). Then V decreases
//! along any run whose stiffness moves at most Δ per step through the grid's points. A common P
//! (arbitrary switching between K̲ and K̄ every step) is the case Δ ≥ K̄ − K̲; the paper loop
//! has none even at h = 0.01 s, which is why the rate of change is used. Between grid points
//! it rests on c(k) being continuous in k; it says nothing about saturation, contact loss, or a
//! plant other than the design model.

use nalgebra::DMatrix;

use crate::DesignError;

/// Share of the worst map's spectral margin 1 − ρ² the LMI demands as decay (see above).
const MARGIN_SHARE: f64 = 0.5;

/// The sampled loop's certificate at one step size.
#[derive(Debug, Clone, PartialEq)]
pub struct SampledCertificate {
    /// A common P was found and contracts on every grid map.
    pub certified: bool,
    /// Largest P-norm contraction factor over the grid (< 1 certified; NaN without a P).
    pub contraction: f64,
    /// Largest spectral radius over the grid, and the stiffness where it is.
    pub spectral_radius: f64,
    pub worst_stiffness: f64,
    /// Whether the LMI was solved (false: spectral radius only, see [`spectral_only`]).
    pub attempted: bool,
    /// Dimension of the loop state.
    pub states: usize,
}

/// Diagonal similarity that balances the rows and columns of Σ|Mᵢ| (states in m, m/s and N
/// differ by orders of magnitude; the LMI is solved in the balanced coordinates).
fn balancing(maps: &[DMatrix<f64>]) -> Vec<f64> {
    let n = maps[0].nrows();
    let mut sum = DMatrix::<f64>::zeros(n, n);
    for m in maps {
        sum += m.abs();
    }
    let mut d = vec![1.0; n];
    for _ in 0..50 {
        let mut changed = false;
        for j in 0..n {
            let (mut row, mut col) = (0.0, 0.0);
            for i in 0..n {
                if i != j {
                    col += sum[(i, j)] * d[i] / d[j];
                    row += sum[(j, i)] * d[j] / d[i];
                }
            }
            if row > 0.0 && col > 0.0 {
                let f = (col / row).sqrt();
                if !(0.9..=1.1).contains(&f) {
                    d[j] *= f;
                    changed = true;
                }
            }
        }
        if !changed {
            break;
        }
    }
    d
}

fn scaled(m: &DMatrix<f64>, d: &[f64]) -> DMatrix<f64> {
    DMatrix::from_fn(m.nrows(), m.ncols(), |i, j| m[(i, j)] * d[i] / d[j])
}

/// Spectral radius of a real square matrix.
pub fn spectral_radius(m: &DMatrix<f64>) -> f64 {
    m.clone()
        .complex_eigenvalues()
        .iter()
        .fold(0.0_f64, |r, l| r.max(l.norm()))
}

/// One-step maps of the loop on a stiffness grid, and how far k may move in one step.
pub struct LoopMaps<'a> {
    /// (k, M(k)) for the LMI, k ascending from K̲ to K̄.
    pub lmi: &'a [(f64, DMatrix<f64>)],
    /// (k, M(k)) for the a-posteriori check and the spectral radius (denser).
    pub grid: &'a [(f64, DMatrix<f64>)],
    /// Largest change of k over one step, N/m (0: frozen stiffness).
    pub stiffness_step: f64,
}

/// P(k) = P0 + θ(k)·P1, θ from −1 at K̲ to 1 at K̄.
struct Affine {
    p0: DMatrix<f64>,
    p1: DMatrix<f64>,
    k_min: f64,
    k_max: f64,
}

impl Affine {
    fn theta(&self, k: f64) -> f64 {
        if self.k_max > self.k_min {
            (2.0 * k - self.k_min - self.k_max) / (self.k_max - self.k_min)
        } else {
            0.0
        }
    }

    fn at(&self, k: f64) -> DMatrix<f64> {
        &self.p0 + &self.p1 * self.theta(k)
    }
}

/// The stiffnesses one step may reach from k: k ± Δ within [K̲, K̄] (V is affine in k', so
/// the worst k' of the interval is an end).
fn reachable(k: f64, delta: f64, k_min: f64, k_max: f64) -> [f64; 3] {
    [(k - delta).max(k_min), k, (k + delta).min(k_max)]
}

/// Solves for V(x, k) = xᵀ P(k) x, P affine in k, with M(k)ᵀ P(k') M(k) ⪯ r² P(k) for every k'
/// one step can reach, on the LMI's maps; then checks it on the grid.
pub fn certify(maps: &LoopMaps) -> Result<SampledCertificate, DesignError> {
    certify_with_share(maps, MARGIN_SHARE)
}

/// The grid's largest spectral radius only (no LMI): never certified.
pub fn spectral_only(grid: &[(f64, DMatrix<f64>)]) -> SampledCertificate {
    let (mut spectral, mut worst) = (0.0_f64, f64::NAN);
    for (k, m) in grid {
        let r = spectral_radius(m);
        if !(r <= spectral) {
            spectral = r;
            worst = *k;
        }
    }
    SampledCertificate {
        certified: false,
        contraction: f64::NAN,
        spectral_radius: spectral,
        worst_stiffness: worst,
        attempted: false,
        states: grid.first().map_or(0, |(_, m)| m.nrows()),
    }
}

pub fn certify_with_share(maps: &LoopMaps, share: f64) -> Result<SampledCertificate, DesignError> {
    let mut out = spectral_only(maps.grid);
    let spectral = out.spectral_radius;
    if maps.lmi.is_empty() || !spectral.is_finite() || spectral >= 1.0 {
        return Ok(out);
    }
    out.attempted = true;
    let (k_min, k_max) = (maps.lmi[0].0, maps.lmi[maps.lmi.len() - 1].0);
    let delta = maps.stiffness_step.max(0.0);
    let lmi_maps: Vec<DMatrix<f64>> = maps.lmi.iter().map(|(_, m)| m.clone()).collect();
    let d = balancing(&lmi_maps);
    let n = lmi_maps[0].nrows();
    let mut p = lmi::Problem::new();
    let x0 = p.sym_var(n);
    let x1 = p.sym_var(n);
    let shape = Affine {
        p0: DMatrix::zeros(n, n),
        p1: DMatrix::zeros(n, n),
        k_min,
        k_max,
    };
    let at = |k: f64| lmi::SymExpr::var(&x0).plus(&lmi::SymExpr::var(&x1).scale(shape.theta(k)));
    let identity = DMatrix::<f64>::identity(n, n);
    let solve_err = |source| DesignError::Solve {
        design: "sampled loop",
        lmi: "M(k)ᵀ P(k') M(k) ⪯ r² P(k)".into(),
        source,
        hint: String::new(),
    };
    for k in [k_min, k_max] {
        p.psd(format!("P({k}) >= I"), at(k).plus_constant(&(-&identity)))
            .map_err(solve_err)?;
    }
    let rate = 1.0 - share * (1.0 - spectral * spectral);
    for (k, m) in maps.lmi {
        let ms = scaled(m, &d);
        for k_next in reachable(*k, delta, k_min, k_max) {
            p.nsd(
                format!("k {k} -> {k_next}"),
                at(k_next)
                    .congruence(&ms.transpose())
                    .minus(&at(*k).scale(rate)),
            )
            .map_err(solve_err)?;
        }
    }
    for i in 0..n {
        p.add_objective(x0.index(i, i), 1.0);
    }
    // Solved ones take ~20 iterations; one that needs many more is a near-infeasible case that
    // would cost seconds (~40 ms per iteration at 14 states) and is treated as not certified.
    p.max_iterations(60);
    let Ok(solution) = p.solve() else {
        return Ok(out);
    };
    let v = Affine {
        p0: x0.value(&solution.x),
        p1: x1.value(&solution.x),
        k_min,
        k_max,
    };
    // c(k) = max over k' of λmax(L⁻¹ Mᵀ P(k') M L⁻ᵀ), P(k) = L Lᵀ (balanced coordinates).
    let mut contraction = 0.0_f64;
    for (k, m) in maps.grid {
        let Some(chol) = v.at(*k).cholesky() else {
            return Ok(out);
        };
        let Some(l_inv) = chol.l().try_inverse() else {
            return Ok(out);
        };
        let ms = scaled(m, &d);
        for k_next in reachable(*k, delta, k_min, k_max) {
            let q = &l_inv * ms.transpose() * v.at(k_next) * &ms * l_inv.transpose();
            let top = q.symmetric_eigenvalues().max();
            contraction = contraction.max(top);
        }
    }
    out.contraction = contraction;
    out.certified = contraction < 1.0;
    Ok(out)
}

#[cfg(test)]
#[path = "tests/sampled.rs"]
mod tests;
