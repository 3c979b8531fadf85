//! The plant fidelity seam: everything the design and the orchestrator need to know of a
//! scenario's catenary model, answered by the model itself. A new fidelity implements
//! [`Fidelity`] here and is chosen in [`of`]; nothing outside this crate matches on
//! `catenary.model`.

use catenary_fe::CatenaryParams;
use protocol::scenario::{CatenaryModel, ContactModel};
use protocol::Scenario;

use crate::spatial::SpatialMap;
use crate::Contact;

/// Most droppers a line layout lists (a long route with a dropper every 6 m would list
/// thousands).
const MAX_DROPPERS: usize = 2000;

/// Where a line's supports and droppers stand along the track, m.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LineLayout {
    pub supports: Vec<f64>,
    pub droppers: Vec<f64>,
}

/// What a plant fidelity tells the rest of the tool.
pub trait Fidelity {
    /// Its name in tables ("two-stiffness", "spatial map", "finite element").
    fn label(&self) -> &'static str;

    /// The contact the plant runs.
    fn contact(&self) -> Contact;

    /// The span length the line's excitation repeats with, m, if the model has one.
    fn span(&self) -> Option<f64>;

    /// The line's own parameters, when the line has dynamics of its own (the finite-element
    /// line): the design model is then not the plant, and the checks at rest, the receptance
    /// and the actuator's reach apply. None for the lumped catenaries.
    fn line(&self) -> Option<&CatenaryParams>;

    /// The supports and droppers around the route [from, to] (a little beyond each end, so the
    /// first and last spans show whole).
    fn layout(&self, from: f64, to: f64) -> LineLayout;
}

/// The fidelity of scenario `s` (`catenary.model`).
pub fn of(s: &Scenario) -> Result<Box<dyn Fidelity>, crate::BuildError> {
    let contact = match s.catenary.contact {
        ContactModel::Bilateral => Contact::Bilateral,
        ContactModel::Unilateral => Contact::Unilateral,
    };
    Ok(match s.catenary.model {
        CatenaryModel::TwoStiffness => Box::new(LumpedLine {
            label: "two-stiffness",
            span: s.catenary.span,
            contact,
            map: None,
        }),
        CatenaryModel::SpatialMap => Box::new(LumpedLine {
            label: "spatial map",
            span: s.catenary.span,
            contact,
            map: Some(crate::build::spatial_map(s)?),
        }),
        CatenaryModel::FiniteElement => Box::new(FeLine {
            params: crate::fe::params(s)?,
        }),
    })
}

/// A lumped catenary: a stiffness under the head and nothing more (the two-stiffness model, or
/// a spatial map).
struct LumpedLine {
    label: &'static str,
    /// `catenary.span`, when the scenario gives one (a map's own spans may vary).
    span: Option<f64>,
    contact: Contact,
    map: Option<SpatialMap>,
}

/// How far beyond the route a map's layout reaches, m (about a span).
const MAP_LAYOUT_MARGIN: f64 = 70.0;

impl Fidelity for LumpedLine {
    fn label(&self) -> &'static str {
        self.label
    }

    fn contact(&self) -> Contact {
        self.contact
    }

    fn span(&self) -> Option<f64> {
        self.span
    }

    fn line(&self) -> Option<&CatenaryParams> {
        None
    }

    fn layout(&self, from: f64, to: f64) -> LineLayout {
        let (a, b) = (from - MAP_LAYOUT_MARGIN, to + MAP_LAYOUT_MARGIN);
        match &self.map {
            // The two-stiffness model: supports only, a span beyond each end.
            None => {
                let span = self.span.unwrap_or(0.0);
                LineLayout {
                    supports: periodic(0.0, span, &[0.0], from - span, to + span),
                    droppers: Vec::new(),
                }
            }
            Some(SpatialMap::Structural(m)) => {
                let mut droppers_in_period = Vec::new();
                for (spec, start) in m.specs().iter().zip(m.supports()) {
                    droppers_in_period.extend(spec.droppers.iter().map(|d| start + d));
                }
                let supports_in_period = &m.supports()[..m.supports().len() - 1];
                LineLayout {
                    supports: periodic(0.0, m.period(), supports_in_period, a, b),
                    droppers: periodic(0.0, m.period(), &droppers_in_period, a, b),
                }
            }
            // A dense (CSV) map: its period, supports only.
            Some(SpatialMap::Dense(m)) => LineLayout {
                supports: periodic(m.start(), m.period(), &[0.0], a, b),
                droppers: Vec::new(),
            },
        }
    }
}

struct FeLine {
    params: CatenaryParams,
}

impl Fidelity for FeLine {
    fn label(&self) -> &'static str {
        "finite element"
    }

    /// Its penalty contact is always unilateral (the scenario's key is refused for it).
    fn contact(&self) -> Contact {
        Contact::Unilateral
    }

    fn span(&self) -> Option<f64> {
        Some(self.params.geometry.span_length)
    }

    fn line(&self) -> Option<&CatenaryParams> {
        Some(&self.params)
    }

    fn layout(&self, _from: f64, _to: f64) -> LineLayout {
        // The whole line: it has an end, and `periodic` keeps only positions on [0, length].
        let g = &self.params.geometry;
        let length = g.span_length * g.spans as f64;
        LineLayout {
            supports: periodic(0.0, g.span_length, &[0.0], 0.0, length),
            droppers: periodic(0.0, g.span_length, &g.dropper_positions, 0.0, length),
        }
    }
}

/// Positions `start + n·period + offset` (n ≥ 0, offset each of `offsets`) within [from, to].
pub(crate) fn periodic(start: f64, period: f64, offsets: &[f64], from: f64, to: f64) -> Vec<f64> {
    let mut out = Vec::new();
    if !(period > 0.0) {
        return out;
    }
    let first = ((from - start) / period).floor().max(0.0) as u64;
    let last = ((to - start) / period).ceil().max(0.0) as u64;
    for n in first..=last {
        for o in offsets {
            let x = start + n as f64 * period + o;
            if (from..=to).contains(&x) && out.len() < MAX_DROPPERS {
                out.push(x);
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::periodic;

    #[test]
    fn periodic_positions_cover_the_range_and_no_more() {
        assert_eq!(
            periodic(0.0, 60.0, &[0.0], 50.0, 190.0),
            vec![60.0, 120.0, 180.0]
        );
        assert_eq!(
            periodic(0.0, 60.0, &[5.0, 55.0], 0.0, 120.0),
            vec![5.0, 55.0, 65.0, 115.0]
        );
        assert!(periodic(0.0, 0.0, &[0.0], 0.0, 10.0).is_empty());
    }
}
