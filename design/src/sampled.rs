//! A certificate for the sampled loop: the one-step maps M(k) of the loop as it is executed
//! (`loop_map`: the plant under zero-order hold, the observer's step, the controller's
//! integrator and resonators) on a stiffness grid, and a Lyapunov function for them.
//!
//! V(x, k) = xᵀ P(k) x, P piecewise linear in k through the grid's nodes. It is certified when,
//! at every node and at every midpoint between nodes, the contraction of V over one step,
//! c(k) = max over k' of λmax(P(k)^−½ M(k)ᵀ P(k') M(k) P(k)^−½), is below 1, for every stiffness
//! k' one step can reach from k (|k' − k| ≤ Δ, Δ the fastest change of k over one step of the
//! run; P is linear in k' between nodes, so the worst k' is an end of [k − Δ, k + Δ] or a node
//! inside it). Then V decreases along any run whose stiffness moves at most Δ per step. Between
//! the checked points it rests on c(k) being continuous in k; it says nothing about saturation,
//! contact loss, or a plant other than the design model.
//!
//! How P is found does not enter the certificate, only the check above. It is found in two
//! ways, the first one first:
//! 1. **Lyapunov equations**: at each node, P solves (M/r)ᵀ P (M/r) − P = −I (a Stein
//!    equation, by the doubling iteration), with r² = 1 − ½(1 − ρ²) for the node's spectral
//!    radius ρ: M contracts that P by r² at its own k, keeping half of the spectral margin for
//!    the variation of k. A handful of n × n products per node, at any loop size.
//! 2. **An SDP** when that fails (fast stiffness variation): P(k) affine in k with
//!    M(k)ᵀ P(k') M(k) ⪯ r² P(k) on a few nodes, solved by Clarabel, with an iteration and a
//!    time bound ([`SdpBound`]).
//!
//! A common P (arbitrary switching between K̲ and K̄ every step) is the case Δ ≥ K̄ − K̲; the
//! paper loop has none even at h = 0.01 s, which is why the rate of change is used.

use nalgebra::DMatrix;

use crate::DesignError;

/// Share of a map's spectral margin 1 − ρ² that P must keep as decay (see above).
const MARGIN_SHARE: f64 = 0.5;
/// The shares the SDP is solved with, in turn, while it stops without an answer (measured: the
/// paper loop at γ = 40 stops numerically at 0.5 and is certified at 0.25, contraction 0.9958).
const SDP_SHARES: [f64; 2] = [MARGIN_SHARE, 0.25];

/// How the certificate's P was found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// Lyapunov (Stein) equations at the nodes, interpolated.
    Lyapunov,
    /// The SDP, P affine in k.
    Sdp,
}

/// The sampled loop's certificate at one step size.
#[derive(Debug, Clone, PartialEq)]
pub struct SampledCertificate {
    /// A P was found and V contracts at every checked point.
    pub certified: bool,
    /// Largest P-norm contraction factor over the checked points (< 1 certified; NaN without
    /// a P).
    pub contraction: f64,
    /// Largest spectral radius over the grid, and the stiffness where it is.
    pub spectral_radius: f64,
    pub worst_stiffness: f64,
    /// Whether a Lyapunov function was looked for (false: some frozen loop is unstable).
    pub attempted: bool,
    /// How the P that was checked was found (None without one).
    pub method: Option<Method>,
    /// The Lyapunov equations did not certify and the loop is larger than the SDP's bound, so
    /// the SDP was not tried.
    pub beyond_sdp: bool,
    /// The SDP stopped at its work bound ([`SdpBound`]) without an answer: the solver's status
    /// and the bound, for the refusal to name.
    pub sdp_stopped: Option<String>,
    /// Dimension of the loop state.
    pub states: usize,
}

/// Diagonal similarity that balances the rows and columns of Σ|Mᵢ| (states in m, m/s and N
/// differ by orders of magnitude; P is found and checked in the balanced coordinates).
fn balancing(maps: &[&DMatrix<f64>]) -> Vec<f64> {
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
    /// (k, M(k)) at the nodes, k ascending from K̲ to K̄ (at least one).
    pub nodes: &'a [(f64, DMatrix<f64>)],
    /// (k, M(k)) between consecutive nodes (checked too; may be empty).
    pub between: &'a [(f64, DMatrix<f64>)],
    /// Largest change of k over one step, N/m (0: frozen stiffness).
    pub stiffness_step: f64,
}

impl LoopMaps<'_> {
    fn k_range(&self) -> (f64, f64) {
        (self.nodes[0].0, self.nodes[self.nodes.len() - 1].0)
    }

    fn all(&self) -> impl Iterator<Item = &(f64, DMatrix<f64>)> {
        self.nodes.iter().chain(self.between)
    }
}

/// The work bound of the SDP fallback: past it, the loop is reported not certified.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SdpBound {
    /// Largest loop state it is tried for (its cost grows like n⁶).
    pub max_states: usize,
    pub max_iterations: u32,
    /// Wall time, s.
    pub max_seconds: f64,
}

/// The bound `orchestrator` uses: a paper-size loop (11 states) solves in about 20
/// iterations.
pub const SDP_BOUND: SdpBound = SdpBound {
    max_states: 16,
    max_iterations: 60,
    max_seconds: 2.0,
};

/// A Lyapunov function V(x, k) = xᵀ P(k) x in balanced coordinates, P piecewise linear in k
/// through its nodes.
struct Lyapunov {
    nodes: Vec<(f64, DMatrix<f64>)>,
}

impl Lyapunov {
    /// P(k), clamped to the ends.
    fn at(&self, k: f64) -> DMatrix<f64> {
        let n = &self.nodes;
        if n.len() == 1 || k <= n[0].0 {
            return n[0].1.clone();
        }
        let i = n.partition_point(|(x, _)| *x <= k);
        if i >= n.len() {
            return n[n.len() - 1].1.clone();
        }
        let ((k0, p0), (k1, p1)) = (&n[i - 1], &n[i]);
        let t = (k - k0) / (k1 - k0);
        p0 * (1.0 - t) + p1 * t
    }

    /// The stiffnesses one step may reach from k where V(·, k') is largest: the ends of
    /// [k − Δ, k + Δ] within the grid, k itself and every node strictly inside.
    fn reachable(&self, k: f64, delta: f64) -> Vec<f64> {
        let (lo, hi) = (self.nodes[0].0, self.nodes[self.nodes.len() - 1].0);
        let (a, b) = ((k - delta).max(lo), (k + delta).min(hi));
        let mut v = vec![a, k, b];
        v.extend(
            self.nodes
                .iter()
                .map(|(x, _)| *x)
                .filter(|x| *x > a && *x < b),
        );
        v
    }

    /// The largest contraction factor over the checked maps (∞ where P(k) is not positive
    /// definite).
    fn contraction(&self, maps: &LoopMaps, d: &[f64]) -> f64 {
        let delta = maps.stiffness_step.max(0.0);
        let mut worst = 0.0_f64;
        for (k, m) in maps.all() {
            let Some(chol) = self.at(*k).cholesky() else {
                return f64::INFINITY;
            };
            let Some(l_inv) = chol.l().try_inverse() else {
                return f64::INFINITY;
            };
            let ms = scaled(m, d);
            let left = &l_inv * ms.transpose();
            for k_next in self.reachable(*k, delta) {
                let q = &left * self.at(k_next) * left.transpose();
                let q = (&q + q.transpose()) * 0.5;
                worst = worst.max(q.symmetric_eigenvalues().max());
            }
        }
        worst
    }
}

/// P ⪰ I with Aᵀ P A − P = −I (Stein's equation), by the doubling iteration
/// P ← P + Aⱼᵀ P Aⱼ, Aⱼ₊₁ = Aⱼ²: P = Σ (Aᵀ)ⁱ Aⁱ after 2ʲ terms. None if it does not converge in
/// 64 doublings (ρ(A) ≥ 1, or too close to 1 for f64).
fn stein(a: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let n = a.nrows();
    let mut p = DMatrix::<f64>::identity(n, n);
    let mut power = a.clone();
    for _ in 0..64 {
        let term = power.transpose() * &p * &power;
        let (t, total) = (term.norm(), p.norm());
        p += &term;
        p = (&p + p.transpose()) * 0.5;
        if !p.iter().all(|x| x.is_finite()) {
            return None;
        }
        if t <= 1e-15 * total {
            return Some(p);
        }
        power = &power * &power;
    }
    None
}

/// The grid's largest spectral radius only: never certified.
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
        method: None,
        beyond_sdp: false,
        sdp_stopped: None,
        states: grid.first().map_or(0, |(_, m)| m.nrows()),
    }
}

/// Looks for V with the Lyapunov equations, then (within `bound`) with the SDP, and checks it.
pub fn certify(maps: &LoopMaps, bound: &SdpBound) -> Result<SampledCertificate, DesignError> {
    let all: Vec<(f64, DMatrix<f64>)> = maps.all().cloned().collect();
    let mut out = spectral_only(&all);
    let spectral = out.spectral_radius;
    if maps.nodes.is_empty() || !spectral.is_finite() || spectral >= 1.0 {
        return Ok(out);
    }
    out.attempted = true;
    let refs: Vec<&DMatrix<f64>> = all.iter().map(|(_, m)| m).collect();
    let d = balancing(&refs);
    if let Some(v) = lyapunov_equations(maps, &d) {
        let c = v.contraction(maps, &d);
        out.contraction = c;
        out.method = Some(Method::Lyapunov);
        if c < 1.0 {
            out.certified = true;
            return Ok(out);
        }
    }
    if out.states > bound.max_states {
        out.beyond_sdp = true;
        return Ok(out);
    }
    // A numerical stop is not an answer: solved again demanding less decay (a smaller share of
    // the spectral margin) before the loop is reported not certified.
    for share in SDP_SHARES {
        let v = match sdp(maps, &d, spectral, share, bound)? {
            Sdp::Solved(v) => v,
            Sdp::Failed => continue,
            Sdp::AtBound(why) => {
                out.sdp_stopped = Some(why);
                break;
            }
        };
        let c = v.contraction(maps, &d);
        if out.contraction.is_nan() || c < out.contraction {
            out.contraction = c;
            out.method = Some(Method::Sdp);
            out.certified = c < 1.0;
        }
        if out.certified {
            break;
        }
    }
    Ok(out)
}

/// P at every node from its Stein equation for M/r, r² = 1 − MARGIN_SHARE·(1 − ρ²).
fn lyapunov_equations(maps: &LoopMaps, d: &[f64]) -> Option<Lyapunov> {
    let mut nodes = Vec::with_capacity(maps.nodes.len());
    for (k, m) in maps.nodes {
        let ms = scaled(m, d);
        let rho = spectral_radius(&ms);
        let rate = (1.0 - MARGIN_SHARE * (1.0 - rho * rho)).sqrt();
        nodes.push((*k, stein(&(ms / rate))?));
    }
    Some(Lyapunov { nodes })
}

/// What one solve of the SDP gave.
enum Sdp {
    Solved(Lyapunov),
    /// Stopped without a solution (numerically, or certified infeasible at this share).
    Failed,
    /// Stopped at its work bound: the status and the bound.
    AtBound(String),
}

/// Nodes of the SDP: the grid's ends and three interior nodes, evenly spaced.
const SDP_NODES: usize = 5;

/// P(k) = P0 + θ(k)·P1 (θ from −1 at K̲ to 1 at K̄) with P ⪰ I and
/// M(k)ᵀ P(k') M(k) ⪯ r² P(k) at [`SDP_NODES`] nodes, r² = 1 − share·(1 − ρ²) for the grid's
/// worst ρ.
fn sdp(
    maps: &LoopMaps,
    d: &[f64],
    spectral: f64,
    share: f64,
    bound: &SdpBound,
) -> Result<Sdp, DesignError> {
    let (k_min, k_max) = maps.k_range();
    let theta = |k: f64| {
        if k_max > k_min {
            (2.0 * k - k_min - k_max) / (k_max - k_min)
        } else {
            0.0
        }
    };
    let count = maps.nodes.len();
    let picked: Vec<&(f64, DMatrix<f64>)> = if count <= SDP_NODES {
        maps.nodes.iter().collect()
    } else {
        (0..SDP_NODES)
            .map(|i| &maps.nodes[i * (count - 1) / (SDP_NODES - 1)])
            .collect()
    };
    let n = picked[0].1.nrows();
    let mut p = lmi::Problem::new();
    let x0 = p.sym_var(n);
    let x1 = p.sym_var(n);
    let at = |k: f64| lmi::SymExpr::var(&x0).plus(&lmi::SymExpr::var(&x1).scale(theta(k)));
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
    let delta = maps.stiffness_step.max(0.0);
    for (k, m) in picked {
        let ms = scaled(m, d);
        // V(·, k') is affine in k': the ends of the reachable interval cover it.
        let mut ends = vec![(k - delta).max(k_min), (k + delta).min(k_max)];
        ends.dedup();
        for k_next in ends {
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
    p.max_iterations(bound.max_iterations);
    p.time_limit(bound.max_seconds);
    p.dense_kkt();
    let solution = match p.solve() {
        Ok(solution) => solution,
        Err(lmi::LmiError::NumericalFailure { status, iterations }) if status.at_work_bound() => {
            return Ok(Sdp::AtBound(format!(
                "{status} after {iterations} iterations (bound: {} iterations, {} s)",
                bound.max_iterations, bound.max_seconds
            )));
        }
        Err(_) => return Ok(Sdp::Failed),
    };
    let (p0, p1) = (x0.value(&solution.x), x1.value(&solution.x));
    // Affine in k: its values at the two ends, interpolated, are the same function.
    Ok(Sdp::Solved(Lyapunov {
        nodes: vec![(k_min, &p0 - &p1), (k_max, &p0 + &p1)],
    }))
}

#[cfg(test)]
#[path = "tests/sampled.rs"]
mod tests;
