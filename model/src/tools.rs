//! What the `plant` command offers before it joins a co-simulation: the model at the polytope's
//! vertices, and open-loop runs driven by a recorded actuator force.

use std::fmt::Write as _;
use std::path::Path;

use protocol::signals::PlantOutput;
use protocol::{CoSimulation, Scenario, StepError};

pub use crate::error::PlantError;
use crate::model::{Pantograph, Polytope};
use crate::Plant;

/// A(k), B, C(k) at both vertices with the open-loop eigenvalues.
pub fn describe_model(scenario: &Scenario) -> Result<String, PlantError> {
    let p = Pantograph::from_config(&scenario.pantograph);
    let (lo, hi) = crate::build::design_bounds(scenario).map_err(|e| StepError::Setup {
        participant: "plant",
        message: e.to_string(),
    })?;
    let poly = Polytope::new(lo, hi);
    let mut s = String::new();
    let _ = writeln!(s, "pantograph {p:?}");
    let _ = writeln!(s, "stiffness bounds K_min = {lo} N/m, K_max = {hi} N/m");
    let _ = writeln!(s, "B = {}", p.b().transpose());
    for i in 0..2 {
        let k = poly.vertex(i);
        let a = p.a(k);
        let mut eig: Vec<String> = a
            .complex_eigenvalues()
            .iter()
            .map(|l| format!("{:.3}{:+.3}i", l.re, l.im))
            .collect();
        eig.sort();
        let _ = writeln!(
            s,
            "vertex {} (k = {k} N/m): A = {a}C = {}",
            i + 1,
            Pantograph::c(k)
        );
        let _ = writeln!(s, "  open-loop eigenvalues {}", eig.join(", "));
    }
    Ok(s)
}

/// Reads an actuator series `t,u` (header line, one row per communication step from t = 0).
pub fn read_actuation(path: &Path, scenario: &Scenario) -> Result<Vec<f64>, PlantError> {
    let text = std::fs::read_to_string(path).map_err(|source| PlantError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let bad = |line: usize, message: String| PlantError::Input {
        path: path.to_path_buf(),
        line,
        message,
    };
    let mut lines = text.lines();
    match lines.next().map(str::trim) {
        Some("t,u") => {}
        other => return Err(bad(1, format!("header must be `t,u`, found {other:?}"))),
    }
    let h = scenario.simulation.step;
    let mut values = Vec::new();
    for (i, line) in lines.enumerate().filter(|(_, l)| !l.trim().is_empty()) {
        let mut fields = line.split(',').map(str::trim);
        let (Some(t), Some(u), None) = (fields.next(), fields.next(), fields.next()) else {
            return Err(bad(i + 2, "expected two values `t,u`".into()));
        };
        let t: f64 = t.parse().map_err(|e| bad(i + 2, format!("t: {e}")))?;
        let u: f64 = u.parse().map_err(|e| bad(i + 2, format!("u: {e}")))?;
        let expected = values.len() as f64 * h;
        if (t - expected).abs() > 1e-9 * expected.max(1.0) || !u.is_finite() {
            return Err(bad(
                i + 2,
                format!(
                    "t = {t} must be {expected} (row {} of step {h} s) and u finite",
                    values.len()
                ),
            ));
        }
        values.push(u);
    }
    Ok(values)
}

/// Runs the plant alone, u_k held on [t_k, t_k+1); returns the outputs at t_0 … t_n.
pub fn simulate_open_loop(
    scenario: &Scenario,
    actuation: &[f64],
) -> Result<Vec<PlantOutput>, PlantError> {
    let mut plant = Plant::new(scenario)?;
    plant.initialize()?;
    let mut out = Vec::with_capacity(actuation.len() + 1);
    out.push(plant.outputs());
    for (k, u) in actuation.iter().enumerate() {
        plant.set_inputs(u);
        plant.do_step(k as u64)?;
        out.push(plant.outputs());
    }
    Ok(out)
}

/// The outputs as CSV `t,s,k,y,z1,z2,z3,z4`.
pub fn outputs_csv(scenario: &Scenario, outputs: &[PlantOutput]) -> String {
    let mut s = String::from("t,s,k,y,z1,z2,z3,z4\n");
    for (k, o) in outputs.iter().enumerate() {
        let [z1, z2, z3, z4] = o.state;
        let t = k as f64 * scenario.simulation.step;
        let _ = writeln!(
            s,
            "{t},{},{},{},{z1},{z2},{z3},{z4}",
            o.position, o.stiffness, o.force
        );
    }
    s
}
