//! The catenary finite-element model: mesh, design of the dropper lengths from the pre-sag,
//! assembly of mass and stiffness, and the nonlinear static equilibrium under gravity.
//!
//! DOFs per node (nodes numbered along the line): [w_c, θ_c, w_m, θ_m] — contact wire and
//! messenger vertical displacement (up positive, from the support level of each wire) and
//! rotation. Both wires share the node positions, so a dropper joins DOFs 2 apart.

use crate::band::SymBand;
use crate::beam;
use crate::error::FeError;
use crate::params::{CatenaryParams, SupportKind};
use crate::solver::SpdSolver;

/// DOFs per node.
pub const NDOF_NODE: usize = 4;
/// Half-bandwidth of every system matrix (an element couples node i and i+1).
pub const BANDWIDTH: usize = 2 * NDOF_NODE - 1;

/// Offsets inside a node block.
pub const WC: usize = 0;
/// Contact-wire rotation.
pub const TC: usize = 1;
/// Messenger displacement.
pub const WM: usize = 2;
/// Messenger rotation.
pub const TM: usize = 3;

/// One dropper of the built model.
#[derive(Debug, Clone, PartialEq)]
pub struct DropperElem {
    /// Node index.
    pub node: usize,
    /// Position along the line (m).
    pub x: f64,
    /// Unstretched length from the design (m).
    pub unstretched_length: f64,
    /// Tension in the design (N).
    pub design_tension: f64,
    /// Tension in the static equilibrium under gravity (N).
    pub static_tension: f64,
}

/// Static solution in the total formulation.
#[derive(Debug, Clone)]
pub struct StaticSolution {
    /// Displacements of all DOFs from the wires' support levels (m, rad).
    pub disp: Vec<f64>,
    /// Dropper tensions (N), zero when slack.
    pub tension: Vec<f64>,
    /// Dropper states.
    pub taut: Vec<bool>,
    /// Iterations of the dropper-state loop.
    pub iterations: usize,
}

/// The assembled catenary.
#[derive(Debug, Clone)]
pub struct CatenaryModel {
    /// Parameters it was built from.
    pub params: CatenaryParams,
    /// Element length (m).
    pub le: f64,
    /// Number of nodes.
    pub n_nodes: usize,
    /// Number of DOFs.
    pub ndof: usize,
    /// Support node indices (including both ends).
    pub support_nodes: Vec<usize>,
    /// Droppers in line order.
    pub droppers: Vec<DropperElem>,
    /// Fixed DOFs (wire ends pinned, fixed messenger supports).
    pub fixed: Vec<bool>,
    /// Mass matrix (fixed DOFs: identity).
    pub mass: SymBand,
    /// Stiffness of beams and supports without droppers (fixed DOFs: identity).
    pub k_base: SymBand,
    /// Static loads without droppers: gravity and support preloads (N).
    pub f_static: Vec<f64>,
    /// Static equilibrium under gravity.
    pub statics: StaticSolution,
    /// Steady-arm preloads (N) at the interior supports, from the design.
    pub steady_arm_preload: Vec<f64>,
}

fn node_of(x: f64, le: f64) -> Result<usize, FeError> {
    let r = x / le;
    let n = r.round();
    if (r - n).abs() > 1e-6 || n < 0.0 {
        return Err(FeError::NotOnMesh {
            position: x,
            element_length: le,
        });
    }
    Ok(n as usize)
}

/// Solves K·d = f + r with d prescribed on some DOFs; returns d and the reactions r (zero on
/// free DOFs). Used by the design step, where wire heights are imposed at droppers/supports.
pub fn solve_prescribed(
    k: &SymBand,
    f: &[f64],
    prescribed: &[(usize, f64)],
) -> Result<(Vec<f64>, Vec<f64>), FeError> {
    let n = k.n();
    let bw = k.bw();
    let mut is_p = vec![false; n];
    for &(p, _) in prescribed {
        is_p[p] = true;
    }
    let mut rhs = f.to_vec();
    for &(p, val) in prescribed {
        for i in p.saturating_sub(bw)..=(p + bw).min(n - 1) {
            if !is_p[i] {
                rhs[i] -= k.get(i, p) * val;
            }
        }
    }
    let mut kk = k.clone();
    for &(p, val) in prescribed {
        kk.fix_dof(p);
        rhs[p] = val;
    }
    let solver = SpdSolver::factor(&kk, "design")?;
    solver.solve(&mut rhs);
    let d = rhs;
    let mut kd = vec![0.0; n];
    k.matvec(&d, &mut kd);
    let r: Vec<f64> = (0..n)
        .map(|i| if is_p[i] { kd[i] - f[i] } else { 0.0 })
        .collect();
    Ok((d, r))
}

/// The mesh: nodes along the line, supports and droppers on nodes.
struct Mesh {
    /// Element length (m), the exact one that divides a span.
    le: f64,
    n_el: usize,
    n_nodes: usize,
    ndof: usize,
    /// Support node indices (including both ends).
    support_nodes: Vec<usize>,
    /// The interior supports (steady arms).
    interior: Vec<usize>,
    /// (node, position along the line) of every dropper.
    dropper_nodes: Vec<(usize, f64)>,
}

impl Mesh {
    fn of(p: &CatenaryParams) -> Result<Mesh, FeError> {
        let g = &p.geometry;
        let le = p.numerics.element_length;
        let per_span = node_of(g.span_length, le)?;
        if per_span == 0 {
            return Err(FeError::NotOnMesh {
                position: g.span_length,
                element_length: le,
            });
        }
        // Use the exact element length that divides the span.
        let le = g.span_length / per_span as f64;
        let n_el = per_span * g.spans;
        let n_nodes = n_el + 1;
        let support_nodes: Vec<usize> = (0..=g.spans).map(|s| s * per_span).collect();
        let mut dropper_nodes = Vec::new();
        for s in 0..g.spans {
            for &x in &g.dropper_positions {
                let node = s * per_span + node_of(x, le)?;
                dropper_nodes.push((node, s as f64 * g.span_length + x));
            }
        }
        let interior = support_nodes[1..support_nodes.len() - 1].to_vec();
        Ok(Mesh {
            le,
            n_el,
            n_nodes,
            ndof: n_nodes * NDOF_NODE,
            support_nodes,
            interior,
            dropper_nodes,
        })
    }
}

/// Each wire's beam stiffness and gravity load, and the mass of the line with its point masses.
struct Wires {
    k_cw: SymBand,
    k_mw: SymBand,
    mass: SymBand,
    f_cw: Vec<f64>,
    f_mw: Vec<f64>,
}

impl Wires {
    fn assemble(p: &CatenaryParams, mesh: &Mesh) -> Wires {
        let (ndof, le) = (mesh.ndof, mesh.le);
        let gr = p.gravity;
        let (cw, mw) = (&p.contact_wire, &p.messenger);
        let mut k_cw = SymBand::zeros(ndof, BANDWIDTH);
        let mut k_mw = SymBand::zeros(ndof, BANDWIDTH);
        let mut mass = SymBand::zeros(ndof, BANDWIDTH);
        let mut f_cw = vec![0.0; ndof];
        let mut f_mw = vec![0.0; ndof];
        let kc_e = {
            let (b, t) = (
                beam::bending_stiffness(cw.bending_stiffness, le),
                beam::geometric_stiffness(cw.tension, le),
            );
            add4(&b, &t)
        };
        let km_e = {
            let (b, t) = (
                beam::bending_stiffness(mw.bending_stiffness, le),
                beam::geometric_stiffness(mw.tension, le),
            );
            add4(&b, &t)
        };
        let mc_e = beam::consistent_mass(cw.mass_per_length, le);
        let mm_e = beam::consistent_mass(mw.mass_per_length, le);
        let qc = beam::uniform_load(-cw.mass_per_length * gr, le);
        let qm = beam::uniform_load(-mw.mass_per_length * gr, le);
        for e in 0..mesh.n_el {
            let (a, b) = (e * NDOF_NODE, (e + 1) * NDOF_NODE);
            let dc = [a + WC, a + TC, b + WC, b + TC];
            let dm = [a + WM, a + TM, b + WM, b + TM];
            k_cw.add_elem(dc, &kc_e, 1.0);
            k_mw.add_elem(dm, &km_e, 1.0);
            mass.add_elem(dc, &mc_e, 1.0);
            mass.add_elem(dm, &mm_e, 1.0);
            for i in 0..4 {
                f_cw[dc[i]] += qc[i];
                f_mw[dm[i]] += qm[i];
            }
        }
        // Point masses at dropper nodes: clamps and half the dropper each end.
        let dm = &p.dropper;
        for &(node, _) in &mesh.dropper_nodes {
            let (c, m) = (node * NDOF_NODE + WC, node * NDOF_NODE + WM);
            let mc = dm.clamp_mass_contact + 0.5 * dm.mass;
            let mmm = dm.clamp_mass_messenger + 0.5 * dm.mass;
            mass.add(c, c, mc);
            mass.add(m, m, mmm);
            f_cw[c] -= mc * gr;
            f_mw[m] -= mmm * gr;
        }
        for &s in &mesh.interior {
            let c = s * NDOF_NODE + WC;
            mass.add(c, c, p.steady_arm.mass);
        }
        Wires {
            k_cw,
            k_mw,
            mass,
            f_cw,
            f_mw,
        }
    }
}

/// The design step: dropper lengths that put the contact wire through the pre-sag under
/// gravity, with the steady arms' preloads and the messenger's support reactions.
struct DropperDesign {
    droppers: Vec<DropperElem>,
    steady_arm_preload: Vec<f64>,
    /// Reactions of the messenger held level at its supports (N, by DOF).
    messenger_reactions: Vec<f64>,
}

impl DropperDesign {
    fn solve(p: &CatenaryParams, mesh: &Mesh, wires: &Wires) -> Result<DropperDesign, FeError> {
        let g = &p.geometry;
        let (n_nodes, dropper_nodes) = (mesh.n_nodes, &mesh.dropper_nodes);
        // Contact wire through the pre-sag at droppers, level at supports.
        let presag = |x: f64| {
            let xi = (x / g.span_length).fract();
            -4.0 * g.presag * xi * (1.0 - xi)
        };
        let mut presc: Vec<(usize, f64)> = mesh
            .support_nodes
            .iter()
            .map(|&s| (s * NDOF_NODE + WC, 0.0))
            .collect();
        presc.extend(
            dropper_nodes
                .iter()
                .map(|&(n, x)| (n * NDOF_NODE + WC, presag(x))),
        );
        let others: Vec<(usize, f64)> = (0..n_nodes)
            .flat_map(|n| [(n * NDOF_NODE + WM, 0.0), (n * NDOF_NODE + TM, 0.0)])
            .collect();
        let mut pc = presc.clone();
        pc.extend(others.iter().copied());
        let (dcw, rcw) = solve_prescribed(&wires.k_cw, &wires.f_cw, &pc)?;
        let tensions: Vec<f64> = dropper_nodes
            .iter()
            .map(|&(n, _)| rcw[n * NDOF_NODE + WC])
            .collect();
        for (i, (&t, &(_, x))) in tensions.iter().zip(dropper_nodes).enumerate() {
            if t.is_nan() || t <= 0.0 {
                return Err(FeError::DropperCompression {
                    index: i,
                    position: x,
                    tension: t,
                });
            }
        }
        let steady_arm_preload: Vec<f64> = mesh
            .interior
            .iter()
            .map(|&s| rcw[s * NDOF_NODE + WC])
            .collect();
        // Messenger: own weight plus the dropper tensions, level at the supports.
        let mut fm = wires.f_mw.clone();
        for (&(n, _), &t) in dropper_nodes.iter().zip(&tensions) {
            fm[n * NDOF_NODE + WM] -= t;
        }
        let mut pm: Vec<(usize, f64)> = mesh
            .support_nodes
            .iter()
            .map(|&s| (s * NDOF_NODE + WM, 0.0))
            .collect();
        pm.extend(
            (0..n_nodes).flat_map(|n| [(n * NDOF_NODE + WC, 0.0), (n * NDOF_NODE + TC, 0.0)]),
        );
        let (dmw, rmw) = solve_prescribed(&wires.k_mw, &fm, &pm)?;
        let (h, dm) = (g.system_height, &p.dropper);
        let droppers: Vec<DropperElem> = dropper_nodes
            .iter()
            .zip(&tensions)
            .map(|(&(n, x), &t)| {
                let wm = dmw[n * NDOF_NODE + WM];
                let wc = dcw[n * NDOF_NODE + WC];
                DropperElem {
                    node: n,
                    x,
                    unstretched_length: h + wm - wc - t / dm.stiffness,
                    design_tension: t,
                    static_tension: 0.0,
                }
            })
            .collect();
        Ok(DropperDesign {
            droppers,
            steady_arm_preload,
            messenger_reactions: rmw,
        })
    }
}

impl CatenaryModel {
    /// Builds the mesh, designs the dropper lengths for the pre-sag, assembles the matrices
    /// and computes the static equilibrium under gravity.
    pub fn build(params: &CatenaryParams) -> Result<Self, FeError> {
        params.validate()?;
        let p = params;
        let mesh = Mesh::of(p)?;
        let mut wires = Wires::assemble(p, &mesh);
        let design = DropperDesign::solve(p, &mesh, &wires)?;
        let ndof = mesh.ndof;
        // ---- Assembly of the full model (without droppers).
        let mut k_base = SymBand::linear_combination(&[(1.0, &wires.k_cw), (1.0, &wires.k_mw)]);
        let mut f_static: Vec<f64> = wires
            .f_cw
            .iter()
            .zip(&wires.f_mw)
            .map(|(a, b)| a + b)
            .collect();
        let support_nodes = mesh.support_nodes;
        let mut fixed = vec![false; ndof];
        for &s in &[support_nodes[0], support_nodes[support_nodes.len() - 1]] {
            fixed[s * NDOF_NODE + WC] = true;
            fixed[s * NDOF_NODE + WM] = true;
        }
        for (&s, &pre) in mesh.interior.iter().zip(&design.steady_arm_preload) {
            let c = s * NDOF_NODE + WC;
            k_base.add(c, c, p.steady_arm.stiffness);
            f_static[c] += pre;
            let m = s * NDOF_NODE + WM;
            match p.messenger_support.kind {
                SupportKind::Spring => {
                    k_base.add(m, m, p.messenger_support.stiffness);
                    f_static[m] += design.messenger_reactions[m];
                }
                SupportKind::Fixed => fixed[m] = true,
            }
        }
        for (d, &is_fixed) in fixed.iter().enumerate() {
            if is_fixed {
                k_base.fix_dof(d);
                wires.mass.fix_dof(d);
                f_static[d] = 0.0;
            }
        }
        let mut model = Self {
            params: p.clone(),
            le: mesh.le,
            n_nodes: mesh.n_nodes,
            ndof,
            support_nodes,
            droppers: design.droppers,
            fixed,
            mass: wires.mass,
            k_base,
            f_static,
            statics: StaticSolution {
                disp: vec![0.0; ndof],
                tension: Vec::new(),
                taut: Vec::new(),
                iterations: 0,
            },
            steady_arm_preload: design.steady_arm_preload,
        };
        let st = model.static_solve(None)?;
        for (d, &t) in model.droppers.iter_mut().zip(&st.tension) {
            d.static_tension = t;
        }
        model.statics = st;
        Ok(model)
    }

    /// Position of node i (m).
    pub fn node_x(&self, i: usize) -> f64 {
        i as f64 * self.le
    }

    /// Element index, local coordinate and Hermite weights on the contact wire's DOFs at x.
    pub fn contact_shape(&self, x: f64) -> Result<([usize; 4], [f64; 4]), FeError> {
        let len = self.le * (self.n_nodes - 1) as f64;
        if !(0.0..=len).contains(&x) || !x.is_finite() {
            return Err(FeError::PositionOutOfRange {
                position: x,
                min: 0.0,
                max: len,
            });
        }
        let r = x / self.le;
        let e = (r.floor() as usize).min(self.n_nodes - 2);
        let xi = r - e as f64;
        let (a, b) = (e * NDOF_NODE, (e + 1) * NDOF_NODE);
        let mut n = beam::shape(xi, self.le);
        let dofs = [a + WC, a + TC, b + WC, b + TC];
        for (w, &d) in n.iter_mut().zip(&dofs) {
            if self.fixed[d] {
                *w = 0.0;
            }
        }
        Ok((dofs, n))
    }

    /// Interpolated contact-wire value of a DOF vector at x.
    pub fn contact_value(&self, v: &[f64], x: f64) -> Result<f64, FeError> {
        let (d, n) = self.contact_shape(x)?;
        Ok((0..4).map(|i| n[i] * v[d[i]]).sum())
    }

    /// Static contact-wire height at x (m, relative to the support level).
    pub fn static_height(&self, x: f64) -> Result<f64, FeError> {
        self.contact_value(&self.statics.disp, x)
    }

    /// Adds the taut droppers' stiffness (scaled) to `k`.
    pub fn add_dropper_stiffness(&self, k: &mut SymBand, taut: &[bool], scale: f64) {
        let kd = self.params.dropper.stiffness * scale;
        for (d, &t) in self.droppers.iter().zip(taut) {
            if t {
                let (c, m) = (d.node * NDOF_NODE + WC, d.node * NDOF_NODE + WM);
                k.add(c, c, kd);
                k.add(m, m, kd);
                k.add(m, c, -kd);
            }
        }
    }

    /// Nonlinear static equilibrium in the total formulation, optionally with an upward point
    /// force (x, F) on the contact wire. Dropper states are iterated from all-taut until the
    /// solution's tensions agree with them.
    pub fn static_solve(&self, point: Option<(f64, f64)>) -> Result<StaticSolution, FeError> {
        let nd = self.droppers.len();
        let mut taut = vec![true; nd];
        let kd = self.params.dropper.stiffness;
        let h = self.params.geometry.system_height;
        let mut solver: Option<SpdSolver> = None;
        for iter in 1..=100 {
            let mut k = self.k_base.clone();
            self.add_dropper_stiffness(&mut k, &taut, 1.0);
            match solver.as_mut() {
                Some(s) => s.refactor(&k, "static stiffness")?,
                None => solver = Some(SpdSolver::factor(&k, "static stiffness")?),
            }
            let mut rhs = self.f_static.clone();
            for (d, &t) in self.droppers.iter().zip(&taut) {
                if t {
                    let pre = kd * (h - d.unstretched_length);
                    rhs[d.node * NDOF_NODE + WC] += pre;
                    rhs[d.node * NDOF_NODE + WM] -= pre;
                }
            }
            if let Some((x, f)) = point {
                let (dofs, n) = self.contact_shape(x)?;
                for i in 0..4 {
                    rhs[dofs[i]] += n[i] * f;
                }
            }
            if let Some(s) = solver.as_ref() {
                s.solve(&mut rhs);
            }
            let disp = rhs;
            let mut changed = false;
            let mut tension = vec![0.0; nd];
            for (j, d) in self.droppers.iter().enumerate() {
                let e = h + disp[d.node * NDOF_NODE + WM]
                    - disp[d.node * NDOF_NODE + WC]
                    - d.unstretched_length;
                let now = e > 0.0;
                if now != taut[j] {
                    taut[j] = now;
                    changed = true;
                }
                tension[j] = if now { kd * e } else { 0.0 };
            }
            if !changed {
                if disp.iter().any(|v| !v.is_finite()) {
                    return Err(FeError::NonFinite {
                        what: "static solution",
                    });
                }
                return Ok(StaticSolution {
                    disp,
                    tension,
                    taut,
                    iterations: iter,
                });
            }
        }
        Err(FeError::DropperStatesNotConverged {
            iterations: 100,
            context: "static equilibrium",
        })
    }

    /// Steady-arm (interior support) node indices.
    pub fn interior_supports(&self) -> &[usize] {
        &self.support_nodes[1..self.support_nodes.len() - 1]
    }
}

fn add4(a: &beam::Elem, b: &beam::Elem) -> beam::Elem {
    let mut c = *a;
    for i in 0..4 {
        for j in 0..4 {
            c[i][j] += b[i][j];
        }
    }
    c
}
