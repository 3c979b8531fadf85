//! The design as JSON and as a readable report.

use std::fmt::Write as _;

use serde::Serialize;

use crate::{Design, LmiMargin, SolveInfo};

#[derive(Debug, Clone, Serialize)]
pub struct Range {
    pub min: f64,
    pub max: f64,
}

impl From<(f64, f64)> for Range {
    fn from((min, max): (f64, f64)) -> Self {
        Range { min, max }
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct ControllerReport {
    /// u = −K·[ẑ; w] (− K_actuator·f̂_a in the catenary-aware design): "K", "K_actuator".
    #[serde(flatten)]
    pub gains: protocol::ControllerGains,
    pub alpha: f64,
    pub beta: f64,
    #[serde(rename = "X")]
    pub x: Vec<Vec<f64>>,
    pub x_scaled_eigenvalues: Range,
    pub scaling: Vec<f64>,
    pub vertex_eigenvalues: [Vec<[f64; 2]>; 2],
    pub grid_real_part: Range,
    pub lmi_margins: Vec<LmiMargin>,
    pub solver: SolveInfo,
    /// The catenary-aware method's design model and H∞ bound (absent: the paper's method).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub robust: Option<crate::catenary_aware::RobustInfo>,
}

#[derive(Debug, Clone, Serialize)]
pub struct ObserverReport {
    pub form: &'static str,
    /// paper: [L1, L2] on (y − k·ẑ1), scheduled μ1·L1 + μ2·L2; normalized: L on K0·(y/k − ẑ1).
    #[serde(rename = "L")]
    pub l: protocol::ObserverGains,
    pub gamma: f64,
    #[serde(rename = "P")]
    pub p: Vec<Vec<f64>>,
    pub p_scaled_eigenvalues: Range,
    pub scaling: Vec<f64>,
    pub vertex_eigenvalues: [Vec<[f64; 2]>; 2],
    pub grid_real_part: Range,
    /// max over the grid of the decay LMI's largest eigenvalue (< 0: rate γ certified there).
    pub grid_lmi_margin: f64,
    pub grid_certified: bool,
    /// Largest |λ| of the error dynamics over the grid, 1/s.
    pub fastest_mode: f64,
    pub lmi_margins: Vec<LmiMargin>,
    pub solver: SolveInfo,
}

#[derive(Debug, Clone, Serialize)]
pub struct DesignReport {
    pub scenario: String,
    pub k_min: f64,
    pub k_max: f64,
    pub grid_points: usize,
    pub controller: ControllerReport,
    pub observer: ObserverReport,
    pub solve_ms: f64,
    /// The OpenBLAS kernel the LMIs were solved with: designs agree across kernels only to the
    /// solver's accuracy (about 1e-7 relative), not bit for bit.
    pub blas_kernel: String,
}

fn rows(m: &nalgebra::DMatrix<f64>) -> Vec<Vec<f64>> {
    m.row_iter().map(|r| r.iter().copied().collect()).collect()
}

impl DesignReport {
    pub fn new(scenario: &str, scenario_cfg: &protocol::Scenario, d: &Design) -> DesignReport {
        let c = &d.controller;
        let o = &d.observer;
        DesignReport {
            scenario: scenario.to_string(),
            k_min: d.polytope.k_min,
            k_max: d.polytope.k_max,
            grid_points: c.grid_points,
            controller: ControllerReport {
                gains: c.gains,
                alpha: scenario_cfg.controller.alpha,
                beta: scenario_cfg.controller.beta,
                x: rows(&c.x),
                x_scaled_eigenvalues: c.x_scaled_eigen.into(),
                scaling: c.scaling.clone(),
                vertex_eigenvalues: c.vertex_eigenvalues.clone(),
                grid_real_part: c.grid_real_part.into(),
                lmi_margins: c.lmi_margins.clone(),
                solver: c.solver.clone(),
                robust: c.robust.clone(),
            },
            observer: ObserverReport {
                form: o.form.as_str(),
                l: o.gains,
                gamma: scenario_cfg.observer.gamma,
                p: rows(&o.p),
                p_scaled_eigenvalues: o.p_scaled_eigen.into(),
                scaling: o.scaling.clone(),
                vertex_eigenvalues: o.vertex_eigenvalues.clone(),
                grid_real_part: o.grid_real_part.into(),
                grid_lmi_margin: o.grid_lmi_margin,
                grid_certified: o.grid_certified(),
                fastest_mode: o.fastest_mode,
                lmi_margins: o.lmi_margins.clone(),
                solver: o.solver.clone(),
            },
            solve_ms: d.solve_ms,
            blas_kernel: lmi::blas_kernel(),
        }
    }

    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    /// A readable report for the terminal.
    pub fn to_text(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "design of {} (OpenBLAS kernel {})",
            self.scenario, self.blas_kernel
        );
        let _ = writeln!(
            s,
            "  polytope       k in [{}, {}] N/m, checks on {} grid points",
            self.k_min, self.k_max, self.grid_points
        );
        self.controller_text(&mut s);
        self.observer_text(&mut s);
        let _ = writeln!(
            s,
            "solve time      {:.2} ms (both designs, with checks)",
            self.solve_ms
        );
        s
    }

    fn controller_text(&self, s: &mut String) {
        let c = &self.controller;
        let _ = writeln!(
            s,
            "controller (LMIs 10, alpha = {}, beta = {})",
            c.alpha, c.beta
        );
        if let Some(r) = &c.robust {
            let _ = writeln!(
                s,
                "  method         catenary-aware: state feedback on [x1, x1', x2, x2', f_a, w], min H-infinity bound from the wire height to [contact force, {} u] in the pole region (why: crate design, catenary_aware.rs)",
                r.effort_weight
            );
            let _ = writeln!(
                s,
                "  design model   wire: mass {} kg, damping {:.1} N s/m ({}); actuator lag {} s",
                r.wire.mass, r.wire.damping, r.wire.source, r.actuator_time_constant
            );
            let _ = writeln!(
                s,
                "  H-inf bound    {:.4} (wire height / (F/k_max) -> z / F)",
                r.hinf_bound
            );
        }
        let _ = writeln!(
            s,
            "  solver         {} in {} iterations, {:.2} ms",
            c.solver.status, c.solver.iterations, c.solver.solver_ms
        );
        let _ = writeln!(
            s,
            "  X_s eig range  [{:.4e}, {:.4e}] (scaled coordinates)",
            c.x_scaled_eigenvalues.min, c.x_scaled_eigenvalues.max
        );
        let _ = writeln!(
            s,
            "  K              [{}]   (u = -K [zhat; w])",
            c.gains
                .k
                .iter()
                .map(|x| format!("{x:.6e}"))
                .collect::<Vec<_>>()
                .join(", ")
        );
        if let Some(ka) = c.gains.k_actuator {
            let _ = writeln!(
                s,
                "  K_actuator     {ka:.6e}   (on the actuator force it replays)"
            );
        }
        for r in c.gains.resonators.as_slice() {
            let _ = writeln!(
                s,
                "  K_resonator    [{:.6e}, {:.6e}]   (on [r, dr/dt] of the resonator at {:.4} Hz)",
                r.k[0],
                r.k[1],
                r.omega / (2.0 * std::f64::consts::PI)
            );
        }
        for (i, v) in c.vertex_eigenvalues.iter().enumerate() {
            let _ = writeln!(s, "  eig @ vertex {} {}", i + 1, eigenvalue_list(v));
        }
        let _ = writeln!(
            s,
            "  grid Re(eig)   [{:.4}, {:.4}]  (required within [-{}, -{}])",
            c.grid_real_part.min, c.grid_real_part.max, c.beta, c.alpha
        );
        for m in &c.lmi_margins {
            let _ = writeln!(s, "  {:<44} {:+.3e}  ({})", m.name, m.value, m.required);
        }
    }

    fn observer_text(&self, s: &mut String) {
        let o = &self.observer;
        let _ = writeln!(
            s,
            "observer (LMIs 14, gamma = {}, form {})",
            o.gamma, o.form
        );
        let _ = writeln!(
            s,
            "  solver         {} in {} iterations, {:.2} ms",
            o.solver.status, o.solver.iterations, o.solver.solver_ms
        );
        let _ = writeln!(
            s,
            "  P_s eig range  [{:.4e}, {:.4e}] (scaled coordinates)",
            o.p_scaled_eigenvalues.min, o.p_scaled_eigenvalues.max
        );
        let vec4 = |l: &[f64; 4]| {
            l.iter()
                .map(|x| format!("{x:.6e}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        match &o.l {
            protocol::ObserverGains::Paper([l1, l2]) => {
                let _ = writeln!(s, "  L1 (K_min)     [{}]", vec4(l1));
                let _ = writeln!(s, "  L2 (K_max)     [{}]   on (y - k zhat1)", vec4(l2));
            }
            protocol::ObserverGains::Normalized(l) => {
                let _ = writeln!(s, "  L              [{}]   on K0 (y/k - zhat1)", vec4(l));
            }
            protocol::ObserverGains::Instrumented(cols) => {
                for (sensor, l) in protocol::scenario::Sensor::KINEMATIC.iter().zip(cols) {
                    let _ = writeln!(s, "  L {:<17} [{}]", sensor.as_str(), vec4(l));
                }
            }
        }
        for (i, v) in o.vertex_eigenvalues.iter().enumerate() {
            let _ = writeln!(s, "  eig @ vertex {} {}", i + 1, eigenvalue_list(v));
        }
        let _ = writeln!(
            s,
            "  grid Re(eig)   [{:.4}, {:.4}]  (decay rate >= {} required at the vertices)",
            o.grid_real_part.min, o.grid_real_part.max, o.gamma
        );
        let _ = writeln!(
            s,
            "  grid LMI       {:+.3e}  ({})",
            o.grid_lmi_margin,
            if o.grid_certified {
                "rate gamma certified on the whole grid"
            } else {
                "WARNING: rate gamma not certified between the vertices"
            }
        );
        let _ = writeln!(s, "  fastest mode   {:.1} 1/s", o.fastest_mode);
        for m in &o.lmi_margins {
            let _ = writeln!(s, "  {:<44} {:+.3e}  ({})", m.name, m.value, m.required);
        }
    }
}

/// Eigenvalues as `re` or `re±imi`, comma-separated.
fn eigenvalue_list(v: &[[f64; 2]]) -> String {
    v.iter()
        .map(|[re, im]| {
            if *im == 0.0 {
                format!("{re:.3}")
            } else {
                format!("{re:.3}{im:+.3}i")
            }
        })
        .collect::<Vec<_>>()
        .join(", ")
}
