//! The wire's driving-point dynamic stiffness at a contact position: what a pantograph head
//! pressing on the contact wire there feels, frequency by frequency.
//!
//! The line is linearised at its static equilibrium under the uplift `force` at `x` (the
//! droppers that this equilibrium leaves slack stay slack), with the same matrices the time
//! integration uses: K = K_base + the taut droppers, M, and Rayleigh damping C = α·M + β·K_all
//! (β on every dropper, as [`crate::FeSystem`] assembles it). For each ω the complex symmetric
//! banded system (K − ω²M + iωC)·u = φ is solved, φ the Hermite contact shape at x, and the
//! receptance is H(ω) = φᵀu (m/N); the dynamic stiffness is D(ω) = 1/H(ω) (N/m). At ω = 0 it
//! is the line's tangent stiffness at x.
//!
//! The factorisation is LDLᵀ without pivoting (complex symmetric, not Hermitian). K − ω²M is
//! indefinite above the first modes, but iωC keeps every pivot off zero for ω > 0, and the
//! band (7) bounds the growth; the tests check the result against the time integration.

use nalgebra::Complex;

use crate::band::SymBand;
use crate::error::FeError;
use crate::model::CatenaryModel;

type C64 = Complex<f64>;

/// The driving-point dynamic stiffness D(ω) (N/m) of `model` at `x` (m), linearised under the
/// static uplift `force` (N) there, at each frequency of `freqs_hz` (Hz, ≥ 0).
pub fn point_dynamic_stiffness(
    model: &CatenaryModel,
    x: f64,
    force: f64,
    freqs_hz: &[f64],
) -> Result<Vec<C64>, FeError> {
    let statics = model.static_solve(Some((x, force)))?;
    let p = &model.params;
    let mut k = model.k_base.clone();
    model.add_dropper_stiffness(&mut k, &statics.taut, 1.0);
    let mut k_all = model.k_base.clone();
    model.add_dropper_stiffness(&mut k_all, &vec![true; model.droppers.len()], 1.0);
    let (dofs, shape) = model.contact_shape(x)?;
    let mut phi = vec![C64::new(0.0, 0.0); model.ndof];
    for (d, w) in dofs.iter().zip(shape) {
        phi[*d] += w;
    }
    let lines = Lines {
        k: &k,
        m: &model.mass,
        k_all: &k_all,
        damping: &p.damping,
        fixed: &model.fixed,
    };
    freqs_hz
        .iter()
        .map(|&f| {
            if !(f >= 0.0 && f.is_finite()) {
                return Err(FeError::InvalidParameter {
                    name: "frequency".into(),
                    value: f,
                    reason: "need a finite frequency ≥ 0 Hz",
                });
            }
            lines.dynamic_stiffness(&phi, 2.0 * std::f64::consts::PI * f)
        })
        .collect()
}

/// The linearised line: stiffness, mass, the stiffness the damping is proportional to, and the
/// fixed DOFs.
struct Lines<'a> {
    k: &'a SymBand,
    m: &'a SymBand,
    k_all: &'a SymBand,
    damping: &'a crate::params::Damping,
    fixed: &'a [bool],
}

impl Lines<'_> {
    /// 1/(φᵀ(K − ω²M + iωC)⁻¹φ) at ω (rad/s).
    fn dynamic_stiffness(&self, phi: &[C64], w: f64) -> Result<C64, FeError> {
        let a = ComplexBand::dynamic(self, w);
        let mut u = phi.to_vec();
        a.factor()?.solve(&mut u);
        let h: C64 = phi.iter().zip(&u).map(|(p, u)| p * u).sum();
        if !(h.norm() > 0.0 && h.norm().is_finite()) {
            return Err(FeError::NotPositiveDefinite {
                what: "dynamic stiffness matrix (no receptance at the contact point)",
            });
        }
        Ok(h.inv())
    }
}

/// A complex symmetric banded matrix, lower band column by column as [`SymBand`] stores.
struct ComplexBand {
    n: usize,
    bw: usize,
    data: Vec<C64>,
}

impl ComplexBand {
    /// K − ω²M + iω(α·M + β·K_all), with the fixed DOFs' rows and columns the identity.
    fn dynamic(l: &Lines, w: f64) -> ComplexBand {
        let (n, bw) = (l.k.n(), l.k.bw());
        let (alpha, beta) = (l.damping.alpha, l.damping.beta);
        let mut data = vec![C64::new(0.0, 0.0); n * (bw + 1)];
        for j in 0..n {
            for i in j..=(j + bw).min(n - 1) {
                let v = if l.fixed[i] || l.fixed[j] {
                    C64::new(if i == j { 1.0 } else { 0.0 }, 0.0)
                } else {
                    let m = l.m.get(i, j);
                    let c = alpha * m + beta * l.k_all.get(i, j);
                    C64::new(l.k.get(i, j) - w * w * m, w * c)
                };
                data[j * (bw + 1) + (i - j)] = v;
            }
        }
        ComplexBand { n, bw, data }
    }

    /// In place: L (unit lower, below the diagonal) and D (on the diagonal), A = L·D·Lᵀ.
    fn factor(mut self) -> Result<ComplexBand, FeError> {
        let (n, bw, w) = (self.n, self.bw, self.bw + 1);
        let a = &mut self.data;
        for j in 0..n {
            let lo = j.saturating_sub(bw);
            let mut d = a[j * w];
            for k in lo..j {
                let l = a[k * w + (j - k)];
                d -= l * l * a[k * w];
            }
            if !(d.norm() > 0.0 && d.norm().is_finite()) {
                return Err(FeError::NotPositiveDefinite {
                    what: "dynamic stiffness matrix (a zero pivot)",
                });
            }
            a[j * w] = d;
            for i in (j + 1)..=(j + bw).min(n - 1) {
                let mut s = a[j * w + (i - j)];
                for k in i.saturating_sub(bw)..j {
                    s -= a[k * w + (i - k)] * a[k * w + (j - k)] * a[k * w];
                }
                a[j * w + (i - j)] = s / d;
            }
        }
        Ok(self)
    }

    /// Solves L·D·Lᵀ·x = b in place (after [`ComplexBand::factor`]).
    fn solve(&self, b: &mut [C64]) {
        let (n, bw, w) = (self.n, self.bw, self.bw + 1);
        let a = &self.data;
        for j in 0..n {
            let bj = b[j];
            for i in (j + 1)..=(j + bw).min(n - 1) {
                b[i] -= a[j * w + (i - j)] * bj;
            }
        }
        for j in 0..n {
            b[j] /= a[j * w];
        }
        for j in (0..n).rev() {
            let mut s = b[j];
            for i in (j + 1)..=(j + bw).min(n - 1) {
                s -= a[j * w + (i - j)] * b[i];
            }
            b[j] = s;
        }
    }
}

#[cfg(test)]
#[path = "tests/receptance.rs"]
mod tests;
