//! modelDescription.xml for FMI 2.0 and FMI 3.0, written from the variable table.

use std::fmt::Write as _;

use protocol::scenario::CatenaryModel;
use protocol::Scenario;

use super::variables::{self, Causality, Model, Variable, UNITS};

/// The FMU's model identifier: the shared library's file name (without `.so`).
pub const MODEL_IDENTIFIER: &str = "pac_plant";

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FmiVersion {
    Fmi2,
    Fmi3,
}

impl FmiVersion {
    /// The `binaries/` folder of the shared library on this platform.
    pub fn platform_folder(self) -> &'static str {
        match self {
            FmiVersion::Fmi2 => "linux64",
            FmiVersion::Fmi3 => "x86_64-linux",
        }
    }
}

/// The instantiation token (FMI 2.0 GUID) of a scenario resource: FNV-1a (128 bit) of its
/// text, so an FMU whose resources were changed refuses to instantiate.
pub fn token(scenario_text: &str) -> String {
    const OFFSET: u128 = 0x6c62272e07bb014262b821756295c58d;
    const PRIME: u128 = 0x0000000001000000000000000000013B;
    let h = scenario_text
        .bytes()
        .fold(OFFSET, |h, b| (h ^ b as u128).wrapping_mul(PRIME));
    let hex = format!("{h:032x}");
    format!(
        "{{{}-{}-{}-{}-{}}}",
        &hex[..8],
        &hex[8..12],
        &hex[12..16],
        &hex[16..20],
        &hex[20..]
    )
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn model_name(s: &Scenario) -> &'static str {
    match s.catenary.model {
        CatenaryModel::TwoStiffness => "PAC pantograph plant, two-stiffness catenary",
        CatenaryModel::SpatialMap => "PAC pantograph plant, spatial stiffness map",
        CatenaryModel::FiniteElement => "PAC pantograph plant, finite-element catenary",
    }
}

/// Writes the modelDescription.xml of a scenario's plant. `scenario_text` is the resource
/// (its token goes into the description).
pub fn model_description(version: FmiVersion, scenario: &Scenario, scenario_text: &str) -> String {
    let model = Model::of(scenario);
    let mut x = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    let (fmi_version, token_key, state_word) = match version {
        FmiVersion::Fmi2 => ("2.0", "guid", "FMUstate"),
        FmiVersion::Fmi3 => ("3.0", "instantiationToken", "FMUState"),
    };
    let _ = writeln!(
        x,
        "<fmiModelDescription fmiVersion=\"{fmi_version}\" modelName=\"{}\" {token_key}=\"{}\" \
         description=\"2-DOF pantograph under a catenary (Rachid, eq. 1); the scenario is in \
         resources/scenario.toml\" generationTool=\"plant export-fmu {}\" \
         variableNamingConvention=\"flat\"{}>",
        model_name(scenario),
        token(scenario_text),
        env!("CARGO_PKG_VERSION"),
        if version == FmiVersion::Fmi2 {
            " numberOfEventIndicators=\"0\""
        } else {
            ""
        },
    );
    let extra = match version {
        FmiVersion::Fmi2 => {
            " canInterpolateInputs=\"false\" canNotUseMemoryManagementFunctions=\"true\""
        }
        FmiVersion::Fmi3 => {
            " hasEventMode=\"false\" providesIntermediateUpdate=\"false\" \
             canReturnEarlyAfterIntermediateUpdate=\"false\""
        }
    };
    let _ = writeln!(
        x,
        "  <CoSimulation modelIdentifier=\"{MODEL_IDENTIFIER}\" \
         canHandleVariableCommunicationStepSize=\"false\" canGetAndSet{state_word}=\"true\" \
         canSerialize{state_word}=\"true\"{extra}/>"
    );
    x.push_str("  <UnitDefinitions>\n");
    for (name, [kg, m, s], factor) in UNITS {
        let mut base = String::new();
        for (unit, e) in [("kg", kg), ("m", m), ("s", s)] {
            if e != 0 {
                let _ = write!(base, " {unit}=\"{e}\"");
            }
        }
        if factor != 1.0 {
            let _ = write!(base, " factor=\"{factor}\"");
        }
        let _ = writeln!(
            x,
            "    <Unit name=\"{}\"><BaseUnit{base}/></Unit>",
            escape(name)
        );
    }
    x.push_str("  </UnitDefinitions>\n");
    let _ = writeln!(
        x,
        "  <DefaultExperiment startTime=\"0\" stopTime=\"{}\" stepSize=\"{}\"/>",
        scenario.simulation.duration, scenario.simulation.step
    );
    x.push_str("  <ModelVariables>\n");
    let listed: Vec<&Variable> = model.variables().collect();
    for v in &listed {
        let start = variables::start(v, scenario);
        match version {
            FmiVersion::Fmi2 => fmi2_variable(&mut x, v, start),
            FmiVersion::Fmi3 => fmi3_variable(&mut x, v, start),
        }
    }
    x.push_str("  </ModelVariables>\n  <ModelStructure>\n");
    let outputs: Vec<(usize, &Variable)> = listed
        .iter()
        .enumerate()
        .filter(|(_, v)| v.causality == Causality::Output)
        .map(|(i, v)| (i + 1, *v))
        .collect();
    match version {
        FmiVersion::Fmi2 => {
            // FMI 2.0 refers to variables by their 1-based position in ModelVariables.
            for section in ["Outputs", "InitialUnknowns"] {
                let _ = writeln!(x, "    <{section}>");
                for (index, _) in &outputs {
                    let _ = writeln!(x, "      <Unknown index=\"{index}\"/>");
                }
                let _ = writeln!(x, "    </{section}>");
            }
        }
        FmiVersion::Fmi3 => {
            for element in ["Output", "InitialUnknown"] {
                for (_, v) in &outputs {
                    let _ = writeln!(x, "    <{element} valueReference=\"{}\"/>", v.reference);
                }
            }
        }
    }
    x.push_str("  </ModelStructure>\n</fmiModelDescription>\n");
    x
}

/// `initial` where it is not the default-free independent variable or an input.
fn initial(v: &Variable) -> &'static str {
    match v.causality {
        Causality::Parameter => " initial=\"exact\"",
        Causality::Output => " initial=\"calculated\"",
        Causality::Independent | Causality::Input => "",
    }
}

fn attributes(v: &Variable) -> String {
    format!(
        "name=\"{}\" valueReference=\"{}\" description=\"{}\" causality=\"{}\" variability=\"{}\"{}",
        escape(v.name),
        v.reference,
        escape(v.description),
        v.causality.name(),
        v.variability.name(),
        initial(v)
    )
}

fn typed(v: &Variable, start: Option<f64>) -> String {
    let mut s = String::new();
    if let Some(unit) = v.unit {
        let _ = write!(s, " unit=\"{}\"", escape(unit));
    }
    // Display of f64 is the shortest text that parses back to the same bits.
    if let Some(start) = start {
        let _ = write!(s, " start=\"{start}\"");
    }
    s
}

fn fmi2_variable(x: &mut String, v: &Variable, start: Option<f64>) {
    let _ = writeln!(
        x,
        "    <ScalarVariable {}><Real{}/></ScalarVariable>",
        attributes(v),
        typed(v, start)
    );
}

fn fmi3_variable(x: &mut String, v: &Variable, start: Option<f64>) {
    let _ = writeln!(x, "    <Float64 {}{}/>", attributes(v), typed(v, start));
}

#[cfg(test)]
#[path = "tests/description.rs"]
mod tests;
