//! A scenario's plant fidelity: which catenary, how the train moves, how the head meets the
//! wire, and the stiffness bounds the design must cover on the run's route.

use std::path::Path;

use protocol::scenario::{CatenaryModel, ContactModel, DEFAULT_BOUNDS_MARGIN};
use protocol::Scenario;

use crate::catenary::{Catenary, TwoStiffness};
pub use crate::motion::{motion, route};
use crate::spatial::{MapFormat, SpatialMap};
use crate::{BuildError, Contact};

/// The catenary the scenario selects (`catenary.model`).
pub fn catenary(s: &Scenario) -> Result<Box<dyn Catenary>, BuildError> {
    let c = &s.catenary;
    match c.model {
        CatenaryModel::TwoStiffness => match TwoStiffness::from_config(c) {
            Some(t) => Ok(Box::new(t)),
            None => Err(BuildError::Missing {
                key: "catenary",
                message: "K0, v and span are required for two-stiffness".into(),
            }),
        },
        CatenaryModel::SpatialMap => Ok(Box::new(spatial_map(s)?)),
        CatenaryModel::FiniteElement => Ok(Box::new(crate::fe::LineStiffness(crate::fe::line(s)?))),
    }
}

/// The stiffness map of a spatial-map scenario, from the map text the scenario carries.
pub fn spatial_map(s: &Scenario) -> Result<SpatialMap, BuildError> {
    let c = &s.catenary;
    let name = c.map.as_deref().unwrap_or("map");
    let text = c.map_data.as_deref().ok_or_else(|| BuildError::Missing {
        key: "catenary.map",
        message: format!("the map {name} was not loaded with the scenario"),
    })?;
    let path = Path::new(name);
    let format = MapFormat::of(path)?;
    Ok(SpatialMap::from_text(text, format, path)?)
}

pub fn contact(s: &Scenario) -> Contact {
    match s.catenary.contact {
        ContactModel::Bilateral => Contact::Bilateral,
        ContactModel::Unilateral => Contact::Unilateral,
    }
}

/// The stiffness bounds [K̲, K̄] the design must cover: eq. (2)'s for two-stiffness; for a map
/// or the finite-element catenary (its static stiffness under the static uplift), the range
/// over the route widened by `catenary.bounds_margin` on both sides.
pub fn design_bounds(s: &Scenario) -> Result<(f64, f64), BuildError> {
    if let Some(bounds) = s.stiffness_bounds() {
        return Ok(bounds);
    }
    let (s0, s1) = route(s)?;
    let (lo, hi) = catenary(s)?.stiffness_bounds_over(s0, s1);
    let m = s.catenary.bounds_margin.unwrap_or(DEFAULT_BOUNDS_MARGIN);
    Ok((lo * (1.0 - m), hi * (1.0 + m)))
}
