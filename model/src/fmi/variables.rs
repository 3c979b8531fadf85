//! The variable table: the one definition of the FMU's model (both modelDescription.xml files,
//! the unit's get/set and the start values come from it).
//!
//! Value references are dense (the table's index), so a get or set is an array index, not a
//! lookup. A model carries the rows that apply to its scenario: K0, v and span only for the
//! two-stiffness catenary (a map is read from the scenario resource), speed_kmh only for a
//! constant speed (a profile too comes from the resource).

use protocol::scenario::CatenaryModel;
use protocol::Scenario;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality {
    Independent,
    Input,
    Output,
    Parameter,
}

impl Causality {
    pub fn name(self) -> &'static str {
        match self {
            Causality::Independent => "independent",
            Causality::Input => "input",
            Causality::Output => "output",
            Causality::Parameter => "parameter",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Variability {
    Fixed,
    Continuous,
}

impl Variability {
    pub fn name(self) -> &'static str {
        match self {
            Variability::Fixed => "fixed",
            Variability::Continuous => "continuous",
        }
    }
}

/// What a variable is in the plant.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quantity {
    Time,
    /// The actuator force u.
    Actuation,
    Force,
    Position,
    Stiffness,
    /// State z\[i\] = x1, ẋ1, x2, ẋ2.
    State(usize),
    /// Index into [`Parameters`].
    Parameter(usize),
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Variable {
    pub name: &'static str,
    pub reference: u32,
    pub causality: Causality,
    pub variability: Variability,
    pub unit: Option<&'static str>,
    pub description: &'static str,
    pub quantity: Quantity,
}

/// Parameter values, indexed as `Quantity::Parameter`.
pub type Parameters = [f64; PARAMETERS];
pub const PARAMETERS: usize = 13;

const P_K0: usize = 5;
const P_V: usize = 6;
const P_SPAN: usize = 7;
const P_SPEED: usize = 8;
const P_INITIAL: usize = 9;

const fn row(
    reference: u32,
    name: &'static str,
    causality: Causality,
    unit: Option<&'static str>,
    quantity: Quantity,
    description: &'static str,
) -> Variable {
    let variability = match causality {
        Causality::Parameter => Variability::Fixed,
        _ => Variability::Continuous,
    };
    Variable {
        name,
        reference,
        causality,
        variability,
        unit,
        description,
        quantity,
    }
}

use Causality::{Independent, Input, Output, Parameter};
use Quantity as Q;

/// Every variable any plant model has; `TABLE[r].reference == r`.
pub const TABLE: [Variable; 22] = [
    row(
        0,
        "time",
        Independent,
        Some("s"),
        Q::Time,
        "Simulation time",
    ),
    row(
        1,
        "u",
        Input,
        Some("N"),
        Q::Actuation,
        "Actuator force on the frame, held over a step",
    ),
    row(
        2,
        "y",
        Output,
        Some("N"),
        Q::Force,
        "Contact force k·x1 (0 out of unilateral contact)",
    ),
    row(
        3,
        "s",
        Output,
        Some("m"),
        Q::Position,
        "Position of the train along the line",
    ),
    row(
        4,
        "k",
        Output,
        Some("N/m"),
        Q::Stiffness,
        "Catenary stiffness at s",
    ),
    row(5, "x1", Output, Some("m"), Q::State(0), "Head displacement"),
    row(6, "x1dot", Output, Some("m/s"), Q::State(1), "Head speed"),
    row(
        7,
        "x2",
        Output,
        Some("m"),
        Q::State(2),
        "Frame displacement",
    ),
    row(8, "x2dot", Output, Some("m/s"), Q::State(3), "Frame speed"),
    row(9, "m1", Parameter, Some("kg"), Q::Parameter(0), "Head mass"),
    row(
        10,
        "b1",
        Parameter,
        Some("N.s/m"),
        Q::Parameter(1),
        "Head damping",
    ),
    row(
        11,
        "k1",
        Parameter,
        Some("N/m"),
        Q::Parameter(2),
        "Head suspension stiffness",
    ),
    row(
        12,
        "m2",
        Parameter,
        Some("kg"),
        Q::Parameter(3),
        "Frame mass",
    ),
    row(
        13,
        "b2",
        Parameter,
        Some("N.s/m"),
        Q::Parameter(4),
        "Frame damping",
    ),
    row(
        14,
        "K0",
        Parameter,
        Some("N/m"),
        Q::Parameter(P_K0),
        "Mean catenary stiffness (two-stiffness)",
    ),
    row(
        15,
        "v",
        Parameter,
        None,
        Q::Parameter(P_V),
        "Stiffness variation coefficient (two-stiffness)",
    ),
    row(
        16,
        "span",
        Parameter,
        Some("m"),
        Q::Parameter(P_SPAN),
        "Span length (two-stiffness)",
    ),
    row(
        17,
        "speed_kmh",
        Parameter,
        Some("km/h"),
        Q::Parameter(P_SPEED),
        "Constant train speed",
    ),
    row(
        18,
        "x1_0",
        Parameter,
        Some("m"),
        Q::Parameter(P_INITIAL),
        "Initial head displacement",
    ),
    row(
        19,
        "x1dot_0",
        Parameter,
        Some("m/s"),
        Q::Parameter(P_INITIAL + 1),
        "Initial head speed",
    ),
    row(
        20,
        "x2_0",
        Parameter,
        Some("m"),
        Q::Parameter(P_INITIAL + 2),
        "Initial frame displacement",
    ),
    row(
        21,
        "x2dot_0",
        Parameter,
        Some("m/s"),
        Q::Parameter(P_INITIAL + 3),
        "Initial frame speed",
    ),
];

/// Units the table uses with their SI base-unit exponents (kg, m, s) and factor, for
/// `<UnitDefinitions>`.
pub const UNITS: [(&str, [i32; 3], f64); 8] = [
    ("N", [1, 1, -2], 1.0),
    ("N.s/m", [1, 0, -1], 1.0),
    ("N/m", [1, 0, -2], 1.0),
    ("kg", [1, 0, 0], 1.0),
    ("km/h", [0, 1, -1], 1.0 / 3.6),
    ("m", [0, 1, 0], 1.0),
    ("m/s", [0, 1, -1], 1.0),
    ("s", [0, 0, 1], 1.0),
];

/// The variable with value reference `reference`, if `model` has it.
#[inline]
pub fn lookup(model: &Model, reference: u32) -> Option<&'static Variable> {
    let v = TABLE.get(reference as usize)?;
    model.present[reference as usize].then_some(v)
}

/// Which rows of the table a scenario's model has.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Model {
    present: [bool; TABLE.len()],
}

impl Model {
    pub fn of(scenario: &Scenario) -> Model {
        let two_stiffness = scenario.catenary.model == CatenaryModel::TwoStiffness;
        let constant_speed = scenario.train.speed_kmh.is_some();
        let mut present = [true; TABLE.len()];
        for (i, v) in TABLE.iter().enumerate() {
            present[i] = match v.quantity {
                Q::Parameter(P_K0 | P_V | P_SPAN) => two_stiffness,
                Q::Parameter(P_SPEED) => constant_speed,
                _ => true,
            };
        }
        Model { present }
    }

    /// The model's variables in value-reference order.
    pub fn variables(&self) -> impl Iterator<Item = &'static Variable> + '_ {
        TABLE.iter().filter(|v| self.present[v.reference as usize])
    }

    /// A variable of this model by name.
    pub fn by_name(&self, name: &str) -> Option<&'static Variable> {
        self.variables().find(|v| v.name == name)
    }
}

/// The parameter values a scenario gives (0 for rows its model does not have).
pub fn parameters_of(s: &Scenario) -> Parameters {
    let p = &s.pantograph;
    let c = &s.catenary;
    let [x1, x1dot, x2, x2dot] = p.initial_state;
    [
        p.m1,
        p.b1,
        p.k1,
        p.m2,
        p.b2,
        c.k0.unwrap_or(0.0),
        c.v.unwrap_or(0.0),
        c.span.unwrap_or(0.0),
        s.train.speed_kmh.unwrap_or(0.0),
        x1,
        x1dot,
        x2,
        x2dot,
    ]
}

/// The scenario with the parameter values written back (rows the model lacks are left alone).
pub fn with_parameters(s: &Scenario, values: &Parameters) -> Scenario {
    let mut s = s.clone();
    let model = Model::of(&s);
    let p = &mut s.pantograph;
    [p.m1, p.b1, p.k1, p.m2, p.b2] = [values[0], values[1], values[2], values[3], values[4]];
    p.initial_state
        .copy_from_slice(&values[P_INITIAL..P_INITIAL + 4]);
    if model.present[14] {
        s.catenary.k0 = Some(values[P_K0]);
        s.catenary.v = Some(values[P_V]);
        s.catenary.span = Some(values[P_SPAN]);
    }
    if model.present[17] {
        s.train.speed_kmh = Some(values[P_SPEED]);
    }
    s
}

/// The start value of a variable in a scenario's model: parameters from the scenario, u = 0;
/// outputs and time have none (they are calculated).
pub fn start(v: &Variable, s: &Scenario) -> Option<f64> {
    match v.quantity {
        Q::Actuation => Some(0.0),
        Q::Parameter(i) => Some(parameters_of(s)[i]),
        _ => None,
    }
}

#[cfg(test)]
#[path = "tests/variables.rs"]
mod tests;
