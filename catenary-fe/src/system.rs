//! [`FeSystem`]: catenary + lumped pantograph + penalty contact, stepped with HHT-α.
//!
//! The catenary's effective matrix holds the beams, supports, Rayleigh damping and the taut
//! droppers; it is factorised once and refactorised only when a dropper changes state, and
//! then only from the changed dropper's DOFs to where the factor's columns come out as before
//! ([`SpdSolver::refactor_changed`], exactly a fresh factorisation). The moving contact is kept
//! out of it: each substep solves once for the load-free response u* and once, locally
//! ([`SpdSolver::solve_local`]: it decays about tenfold per element), for the response
//! z to a unit load at the contact point, and the pantograph gives y* and the (constant) head
//! response hp. The unilateral penalty law λ = k_c·max(0, y_head − w(x)) is then a scalar
//! equation solved exactly:
//! p0 = y*_head − w0(x) − N·u*; λ = k_c·p0 / (1 + k_c(1+α)(hp_head + N·z)) if p0 > 0, else 0.
//!
//! Cost per substep (EN 50318 case, 4804 DOFs; perf): the u* solve ~37 %, the right-hand
//! side's M·p + K·q ~28 %, the rest of the substep and the HHT update ~20 %, z and the
//! refactorisations ~5 % each or less. All are O(n) passes over the whole line.

use nalgebra::DVector;

use crate::band::{BandPair, SymBand};
use crate::error::FeError;
use crate::hht::Hht;
use crate::model::{CatenaryModel, NDOF_NODE, WC, WM};
use crate::pantograph::PantographDyn;
use crate::params::{CatenaryParams, LumpedPantograph};
use crate::solver::SpdSolver;

/// Most dropper-state iterations within one substep before giving up.
const MAX_STATE_ITERATIONS: usize = 50;

/// Where the unit-load response z is cut ([`SpdSolver::solve_local`]): relative to its peak.
/// The contact force is O(100 N) and z's peak O(1e-7 m/N), so the dropped tail moves the
/// wire by < 1e-35 m, far below the rounding of any displacement in the run.
const Z_REL_TOL: f64 = 1e-30;

/// Catenary + lumped pantograph + contact, starting from their static equilibrium.
#[derive(Debug)]
pub struct FeSystem {
    model: CatenaryModel,
    pan: PantographDyn,
    hht: Hht,
    h: f64,
    substeps: u32,
    kc: f64,
    base_eff: SymBand,
    keff: SymBand,
    solver: SpdSolver,
    /// M and K_base side by side for the right-hand side's M·pm + K·pk.
    mk: BandPair,
    fixed_dofs: Vec<usize>,
    factored_taut: Vec<bool>,
    taut: Vec<bool>,
    new_taut: Vec<bool>,
    u: Vec<f64>,
    v: Vec<f64>,
    a: Vec<f64>,
    y: DVector<f64>,
    yd: DVector<f64>,
    ydd: DVector<f64>,
    pstate: Vec<f64>,
    lambda: f64,
    x: f64,
    refactorizations: u64,
    pm: Vec<f64>,
    pk: Vec<f64>,
    rhs0: Vec<f64>,
    ustar: Vec<f64>,
    z: Vec<f64>,
    /// z is zero outside this range.
    z_range: (usize, usize),
}

impl FeSystem {
    /// Builds the catenary, puts the pantograph (u = 0) in static contact at
    /// `start_position_m` and prepares the integrator for communication step `h` split into
    /// `substeps` equal substeps.
    pub fn new(
        catenary: &CatenaryParams,
        pantograph: &LumpedPantograph,
        start_position_m: f64,
        h: f64,
        substeps: u32,
    ) -> Result<Self, FeError> {
        let model = CatenaryModel::build(catenary)?;
        Self::from_model(model, pantograph, start_position_m, h, substeps)
    }

    /// As [`FeSystem::new`] with an already built catenary (the static-stiffness map and the
    /// sensitivity runs reuse one).
    pub fn from_model(
        model: CatenaryModel,
        pantograph: &LumpedPantograph,
        start_position_m: f64,
        h: f64,
        substeps: u32,
    ) -> Result<Self, FeError> {
        if !(h > 0.0 && h.is_finite()) || substeps == 0 {
            return Err(FeError::InvalidParameter {
                name: "h/substeps".into(),
                value: h,
                reason: "need h > 0 and substeps ≥ 1",
            });
        }
        let p = &model.params;
        let hs = h / substeps as f64;
        let hht = Hht::new(p.numerics.hht_alpha, hs);
        let op = hht.one_plus_alpha();
        let (ar, br) = (p.damping.alpha, p.damping.beta);
        let mut base_eff = SymBand::linear_combination(&[
            (hht.c0 + op * hht.c1 * ar, &model.mass),
            (op * (1.0 + hht.c1 * br), &model.k_base),
        ]);
        let all = vec![true; model.droppers.len()];
        model.add_dropper_stiffness(&mut base_eff, &all, op * hht.c1 * br);
        let pan = PantographDyn::new(pantograph, &hht)?;
        let taut = model.statics.taut.clone();
        let mut keff = base_eff.clone();
        model.add_dropper_stiffness(&mut keff, &taut, op);
        let solver = SpdSolver::factor(&keff, "catenary effective matrix")?;
        let n = model.ndof;
        let np = pantograph.masses.len();
        let mk = BandPair::new(&model.mass, &model.k_base);
        let fixed_dofs = (0..n).filter(|&i| model.fixed[i]).collect();
        let mut sys = Self {
            mk,
            fixed_dofs,
            new_taut: taut.clone(),
            pan,
            hht,
            h,
            substeps,
            kc: p.contact_stiffness,
            base_eff,
            keff,
            solver,
            factored_taut: taut.clone(),
            taut,
            u: vec![0.0; n],
            v: vec![0.0; n],
            a: vec![0.0; n],
            y: DVector::zeros(np),
            yd: DVector::zeros(np),
            ydd: DVector::zeros(np),
            pstate: vec![0.0; 2 * np],
            lambda: 0.0,
            x: start_position_m,
            refactorizations: 0,
            pm: vec![0.0; n],
            pk: vec![0.0; n],
            rhs0: vec![0.0; n],
            ustar: vec![0.0; n],
            z: vec![0.0; n],
            z_range: (0, 0),
            model,
        };
        sys.static_contact(start_position_m)?;
        Ok(sys)
    }

    /// Coupled static equilibrium at x0: catenary u = s + λ·z (z: unit-load response),
    /// pantograph on the series spring k_c/(1 + k_c·g); dropper states iterated.
    fn static_contact(&mut self, x0: f64) -> Result<(), FeError> {
        let m = &self.model;
        let (dofs, nsh) = m.contact_shape(x0)?;
        let w0 = m.static_height(x0)?;
        let mut taut = m.statics.taut.clone();
        for _ in 0..MAX_STATE_ITERATIONS {
            let mut k = m.k_base.clone();
            m.add_dropper_stiffness(&mut k, &taut, 1.0);
            let s = SpdSolver::factor(&k, "static stiffness")?;
            let mut z = vec![0.0; m.ndof];
            for i in 0..4 {
                z[dofs[i]] += nsh[i];
            }
            s.solve(&mut z);
            let mut sv = vec![0.0; m.ndof];
            slack_force(m, &taut, -1.0, &mut sv);
            s.solve(&mut sv);
            let g: f64 = (0..4).map(|i| nsh[i] * z[dofs[i]]).sum();
            let ws = w0 + (0..4).map(|i| nsh[i] * sv[dofs[i]]).sum::<f64>();
            let keff = self.kc / (1.0 + self.kc * g);
            let mut y = self.pan.static_position(0.0, keff, ws)?;
            let mut lam = keff * (y[0] - ws);
            if lam < 0.0 {
                lam = 0.0;
                y = self.pan.static_position(0.0, 0.0, 0.0)?;
            }
            let u: Vec<f64> = (0..m.ndof).map(|i| sv[i] + lam * z[i]).collect();
            let new = dropper_states(m, &u);
            if new == taut {
                self.u = u;
                self.y = y;
                self.lambda = lam;
                self.x = x0;
                self.taut = taut;
                self.sync_factorization()?;
                self.sync_pstate();
                return Ok(());
            }
            taut = new;
        }
        Err(FeError::DropperStatesNotConverged {
            iterations: MAX_STATE_ITERATIONS,
            context: "initial static contact",
        })
    }

    fn sync_factorization(&mut self) -> Result<(), FeError> {
        if self.taut != self.factored_taut {
            // Only the droppers that changed alter the matrix, in their own DOFs c..=m: their
            // entries are rewritten from the dropper-free matrix (the same single addition as
            // a rebuild from it, so the same bits), the rest of keff is already right.
            let kd = self.model.params.dropper.stiffness * self.hht.one_plus_alpha();
            let (mut first, mut last) = (usize::MAX, 0);
            let changed = self.taut.iter().zip(&self.factored_taut);
            for (d, (&taut, _)) in self
                .model
                .droppers
                .iter()
                .zip(changed)
                .filter(|(_, (a, b))| a != b)
            {
                let (c, m) = (d.node * NDOF_NODE + WC, d.node * NDOF_NODE + WM);
                for (i, j, v) in [(c, c, kd), (m, m, kd), (m, c, -kd)] {
                    let base = self.base_eff.get(i, j);
                    self.keff.set(i, j, if taut { base + v } else { base });
                }
                first = first.min(c.min(m));
                last = last.max(c.max(m));
            }
            self.solver
                .refactor_changed(&self.keff, first, last, "catenary effective matrix")?;
            self.factored_taut.copy_from_slice(&self.taut);
            self.refactorizations += 1;
        }
        Ok(())
    }

    fn sync_pstate(&mut self) {
        let np = self.y.len();
        self.pstate[..np].copy_from_slice(self.y.as_slice());
        self.pstate[np..].copy_from_slice(self.yd.as_slice());
    }

    /// Advances from t_k = k·h to t_{k+1} with the input force u held; `position_at(t)` is the
    /// contact position s(t) along the line (m). Substep times are k·h + j·h/substeps.
    pub fn step(
        &mut self,
        k: u64,
        position_at: impl Fn(f64) -> f64,
        u: f64,
    ) -> Result<(), FeError> {
        if !u.is_finite() {
            return Err(FeError::NonFinite {
                what: "input force u",
            });
        }
        let s = self.substeps as u64;
        for j in 0..s {
            let t = if j + 1 == s {
                (k + 1) as f64 * self.h
            } else {
                k as f64 * self.h + (j + 1) as f64 * self.hht.h
            };
            self.substep(position_at(t), u)?;
        }
        Ok(())
    }

    /// rhs0: the state-independent part of the catenary's right-hand side for the next
    /// substep (HHT terms of M and K_base, the droppers' damping and their α-weighted old
    /// forces, the old contact force's α share).
    fn catenary_rhs(&mut self) -> Result<(), FeError> {
        let al = self.hht.alpha;
        let (ar, br) = (
            self.model.params.damping.alpha,
            self.model.params.damping.beta,
        );
        self.hht.rhs_parts(
            ar,
            br,
            &self.u,
            &self.v,
            &self.a,
            &mut self.pm,
            &mut self.pk,
        );
        self.mk.apply(&self.pm, &self.pk, &mut self.rhs0);
        let kd = self.model.params.dropper.stiffness;
        for d in &self.model.droppers {
            let (c, m) = (d.node * NDOF_NODE + WC, d.node * NDOF_NODE + WM);
            // β_R·D·w with w = op·r + α·v, from pk = β_R·w + α·u.
            let w = |i: usize| self.pk[i] - al * self.u[i];
            let dw = kd * (w(m) - w(c));
            let de = self.u[m] - self.u[c];
            let dt = (d.static_tension + kd * de).max(0.0) - d.static_tension;
            self.rhs0[c] += -dw + al * (-dt);
            self.rhs0[m] += dw + al * dt;
        }
        if self.lambda != 0.0 {
            let (d_old, n_old) = self.model.contact_shape(self.x)?;
            for i in 0..4 {
                self.rhs0[d_old[i]] -= al * n_old[i] * self.lambda;
            }
        }
        Ok(())
    }

    fn substep(&mut self, x_new: f64, u_in: f64) -> Result<(), FeError> {
        let hht = self.hht;
        let op = hht.one_plus_alpha();
        let al = hht.alpha;
        let (dofs, nsh) = self.model.contact_shape(x_new)?;
        let w0 = self.model.static_height(x_new)?;
        self.catenary_rhs()?;
        // Pantograph rhs without the new contact force.
        let pan = &self.pan;
        let r = &self.y * hht.c1 - &self.yd * hht.c4 - &self.ydd * hht.c5;
        let mut rp = &pan.m * (&self.y * hht.c0 + &self.yd * hht.c2 + &self.ydd * hht.c3)
            + &pan.c * (&r * op + &self.yd * al)
            + &pan.k * (&self.y * al)
            + &pan.f_static;
        rp[pan.input] += u_in;
        rp[0] += al * self.lambda;
        let ystar = pan.solve(&rp)?;
        let hp0 = pan.hp[0];

        for _ in 0..MAX_STATE_ITERATIONS {
            self.ustar.copy_from_slice(&self.rhs0);
            slack_force(&self.model, &self.taut, -op, &mut self.ustar);
            for &d in &self.fixed_dofs {
                self.ustar[d] = 0.0;
            }
            self.solver.solve(&mut self.ustar);
            // z, the response to a unit load at the contact point, is local: computed (and
            // cleared) only where it is not negligible.
            let (lo, hi) = self.z_range;
            self.z[lo..hi].iter_mut().for_each(|v| *v = 0.0);
            self.z_range = self.solver.solve_local(&dofs, &nsh, &mut self.z, Z_REL_TOL);
            let g: f64 = (0..4).map(|i| nsh[i] * self.z[dofs[i]]).sum();
            let wstar = w0 + (0..4).map(|i| nsh[i] * self.ustar[dofs[i]]).sum::<f64>();
            let p0 = ystar[0] - wstar;
            let lam = if p0 > 0.0 {
                self.kc * p0 / (1.0 + self.kc * op * (hp0 + g))
            } else {
                0.0
            };
            let (lo, hi) = self.z_range;
            for (u, z) in self.ustar[lo..hi].iter_mut().zip(&self.z[lo..hi]) {
                *u += op * lam * z;
            }
            dropper_states_into(&self.model, &self.ustar, &mut self.new_taut);
            if self.new_taut != self.taut {
                std::mem::swap(&mut self.taut, &mut self.new_taut);
                self.sync_factorization()?;
                continue;
            }
            // A fold without early exit: it vectorises, and the answer is nearly always no.
            let bad = self.ustar.iter().fold(false, |b, v| b | !v.is_finite());
            if !lam.is_finite() || bad {
                return Err(FeError::NonFinite {
                    what: "catenary solution",
                });
            }
            let ynew = &ystar - &self.pan.hp * (op * lam);
            hht.update(&self.ustar, &mut self.u, &mut self.v, &mut self.a);
            hht.update(
                ynew.as_slice(),
                self.y.as_mut_slice(),
                self.yd.as_mut_slice(),
                self.ydd.as_mut_slice(),
            );
            self.lambda = lam;
            self.x = x_new;
            self.sync_pstate();
            return Ok(());
        }
        Err(FeError::DropperStatesNotConverged {
            iterations: MAX_STATE_ITERATIONS,
            context: "time step",
        })
    }

    /// Contact force at the end of the last step (N, ≥ 0).
    pub fn contact_force(&self) -> f64 {
        self.lambda
    }

    /// [y_1..y_N, ẏ_1..ẏ_N]: heights (m, relative to the contact wire's support level) and
    /// velocities of the lumped masses, head first.
    pub fn pantograph_state(&self) -> &[f64] {
        &self.pstate
    }

    /// Contact position along the line (m).
    pub fn contact_position(&self) -> f64 {
        self.x
    }

    /// The factorised effective matrix (tests of the local unit-load solve on it).
    #[cfg(test)]
    pub(crate) fn effective_solver(&self) -> &SpdSolver {
        &self.solver
    }

    /// Number of refactorisations of the effective matrix since construction (or restore).
    pub fn refactorizations(&self) -> u64 {
        self.refactorizations
    }

    /// The built catenary.
    pub fn model(&self) -> &CatenaryModel {
        &self.model
    }

    /// Contact-wire displacement from the static equilibrium under gravity at x (m, up).
    pub fn uplift_at(&self, x: f64) -> Result<f64, FeError> {
        self.model.contact_value(&self.u, x)
    }

    /// Contact-wire displacement from the static equilibrium at node i (m, up).
    pub fn uplift_at_node(&self, i: usize) -> f64 {
        self.u[i * NDOF_NODE + WC]
    }

    /// Dropper states (true = taut).
    pub fn dropper_states(&self) -> &[bool] {
        &self.taut
    }

    fn state_len(&self) -> usize {
        3 * self.u.len() + 3 * self.y.len() + 2 + self.taut.len()
    }

    /// Checkpoint: [u, v, a (catenary), y, ẏ, ÿ (pantograph), λ, x, dropper states (0/1)].
    pub fn get_state(&self) -> Vec<f64> {
        let mut s = Vec::with_capacity(self.state_len());
        s.extend_from_slice(&self.u);
        s.extend_from_slice(&self.v);
        s.extend_from_slice(&self.a);
        s.extend_from_slice(self.y.as_slice());
        s.extend_from_slice(self.yd.as_slice());
        s.extend_from_slice(self.ydd.as_slice());
        s.push(self.lambda);
        s.push(self.x);
        s.extend(self.taut.iter().map(|&t| if t { 1.0 } else { 0.0 }));
        s
    }

    /// Restores a checkpoint from [`FeSystem::get_state`]; continuing from it reproduces the
    /// original run bit for bit (the effective matrix is rebuilt from the dropper states).
    pub fn set_state(&mut self, s: &[f64]) -> Result<(), FeError> {
        let expected = self.state_len();
        if s.len() != expected {
            return Err(FeError::BadState {
                expected,
                got: s.len(),
                reason: "wrong length",
            });
        }
        if s.iter().any(|v| !v.is_finite()) {
            return Err(FeError::BadState {
                expected,
                got: s.len(),
                reason: "non-finite entry",
            });
        }
        let n = self.u.len();
        let np = self.y.len();
        let mut o = 0;
        let mut take = |len: usize| {
            let r = &s[o..o + len];
            o += len;
            r
        };
        let (u, v, a) = (take(n).to_vec(), take(n).to_vec(), take(n).to_vec());
        let (y, yd, ydd) = (take(np).to_vec(), take(np).to_vec(), take(np).to_vec());
        let lx = take(2);
        let (lam, x) = (lx[0], lx[1]);
        let flags = take(self.taut.len());
        let mut taut = Vec::with_capacity(flags.len());
        for &f in flags {
            taut.push(if f == 1.0 {
                true
            } else if f == 0.0 {
                false
            } else {
                return Err(FeError::BadState {
                    expected,
                    got: s.len(),
                    reason: "dropper state not 0 or 1",
                });
            });
        }
        if lam < 0.0 {
            return Err(FeError::BadState {
                expected,
                got: s.len(),
                reason: "negative contact force",
            });
        }
        self.model.contact_shape(x)?;
        self.u = u;
        self.v = v;
        self.a = a;
        self.y = DVector::from_vec(y);
        self.yd = DVector::from_vec(yd);
        self.ydd = DVector::from_vec(ydd);
        self.lambda = lam;
        self.x = x;
        self.taut = taut;
        self.sync_factorization()?;
        self.sync_pstate();
        Ok(())
    }
}

/// Adds scale·(slack-dropper incremental force) to f: a slack dropper has lost its static
/// tension T0, i.e. the internal force changes by (+T0 on the contact wire, −T0 on the
/// messenger); on the right-hand side this enters with scale −(1+α) (or −1 in statics).
fn slack_force(m: &CatenaryModel, taut: &[bool], scale: f64, f: &mut [f64]) {
    for (d, &t) in m.droppers.iter().zip(taut) {
        if !t {
            f[d.node * NDOF_NODE + WC] += scale * d.static_tension;
            f[d.node * NDOF_NODE + WM] -= scale * d.static_tension;
        }
    }
}

/// Dropper states implied by incremental displacements u (taut iff total tension > 0).
fn dropper_states(m: &CatenaryModel, u: &[f64]) -> Vec<bool> {
    let mut t = vec![false; m.droppers.len()];
    dropper_states_into(m, u, &mut t);
    t
}

/// [`dropper_states`] into a buffer (the substep's, to not allocate per iteration).
fn dropper_states_into(m: &CatenaryModel, u: &[f64], taut: &mut [bool]) {
    let kd = m.params.dropper.stiffness;
    for (d, t) in m.droppers.iter().zip(taut.iter_mut()) {
        let de = u[d.node * NDOF_NODE + WM] - u[d.node * NDOF_NODE + WC];
        *t = d.static_tension + kd * de > 0.0;
    }
}
