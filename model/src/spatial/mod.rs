//! Spatial catenary: the stiffness k(s) along a line of many spans, from a map file.
//!
//! Two forms, chosen by the file's extension:
//!
//! - `.csv`, dense samples `s,k` ([`dense`]): monotone piecewise-cubic Hermite interpolation
//!   (Fritsch–Carlson), C¹ and without overshoot;
//! - `.toml`, structural ([`structural`]): spans with their own length, support and mid-span
//!   stiffness and dropper peaks, a closed form that is C¹.
//!
//! Both repeat periodically beyond their end (and before their start), so any route has a
//! stiffness; [`SpatialMap::period`] is the repetition length, to compare with a run's route.
//! [`generate`] writes reproducible maps (`plant::spatial::plot` draws them).

pub mod dense;
pub mod error;
pub mod generate;
pub mod structural;

use std::path::Path;

pub use dense::DenseMap;
pub use error::{MapError, SpecError};
pub use structural::{SpanSpec, StructuralMap};

use crate::catenary::Catenary;

/// A stiffness map of either form.
#[derive(Debug, Clone, PartialEq)]
pub enum SpatialMap {
    Dense(DenseMap),
    Structural(StructuralMap),
}

impl SpatialMap {
    /// Reads a map: `.csv` dense, `.toml` structural. Errors name the file and the line or key.
    pub fn from_file(path: &Path) -> Result<SpatialMap, MapError> {
        let format = MapFormat::of(path)?;
        let text = std::fs::read_to_string(path).map_err(|cause| MapError::Read {
            path: path.to_path_buf(),
            cause,
        })?;
        SpatialMap::from_text(&text, format, path)
    }

    /// Parses map text of a given format; `path` names the file in errors.
    pub fn from_text(text: &str, format: MapFormat, path: &Path) -> Result<SpatialMap, MapError> {
        Ok(match format {
            MapFormat::Csv => SpatialMap::Dense(DenseMap::from_csv_str(text, path)?),
            MapFormat::Toml => SpatialMap::Structural(StructuralMap::from_toml_str(text, path)?),
        })
    }

    /// First position of the map, m (0 for a structural map).
    pub fn start(&self) -> f64 {
        match self {
            SpatialMap::Dense(m) => m.start(),
            SpatialMap::Structural(_) => 0.0,
        }
    }

    /// Length after which the map repeats, m.
    pub fn period(&self) -> f64 {
        match self {
            SpatialMap::Dense(m) => m.period(),
            SpatialMap::Structural(m) => m.period(),
        }
    }
}

impl Catenary for SpatialMap {
    #[inline]
    fn stiffness(&self, s: f64) -> f64 {
        match self {
            SpatialMap::Dense(m) => m.stiffness(s),
            SpatialMap::Structural(m) => m.stiffness(s),
        }
    }

    /// Over one period, i.e. over any route at least that long.
    fn stiffness_bounds(&self) -> (f64, f64) {
        match self {
            SpatialMap::Dense(m) => m.bounds(),
            SpatialMap::Structural(m) => m.bounds(),
        }
    }

    /// Exact for a dense map; for a structural map the attained extremes found by a fine grid
    /// refined by golden-section search (to round-off).
    fn stiffness_bounds_over(&self, s0: f64, s1: f64) -> (f64, f64) {
        match self {
            SpatialMap::Dense(m) => m.bounds_over(s0, s1),
            SpatialMap::Structural(m) => m.bounds_over(s0, s1),
        }
    }
}

/// The two map file formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MapFormat {
    Csv,
    Toml,
}

impl MapFormat {
    /// From the extension: `.csv` or `.toml` (any case).
    pub fn of(path: &Path) -> Result<MapFormat, MapError> {
        let extension = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        match extension.as_deref() {
            Some("csv") => Ok(MapFormat::Csv),
            Some("toml") => Ok(MapFormat::Toml),
            _ => Err(MapError::UnknownFormat {
                path: path.to_path_buf(),
            }),
        }
    }
}

#[cfg(test)]
#[path = "../tests/spatial/mod.rs"]
mod tests;

/// The pieces of one period [first, first + period] that a route [a, b] (either order) covers
/// once `start` has wrapped a into it: one piece, or two when the route runs over the period's
/// end. None when the route is a whole period or more (every k of the map is on it).
pub(crate) fn route_pieces(
    a: f64,
    b: f64,
    first: f64,
    period: f64,
    start: impl Fn(f64) -> f64,
) -> Option<Vec<(f64, f64)>> {
    let (a, b) = if a <= b { (a, b) } else { (b, a) };
    if !(b - a < period) {
        return None;
    }
    let from = start(a);
    let to = from + (b - a);
    let last = first + period;
    Some(if to <= last {
        vec![(from, to)]
    } else {
        vec![(from, last), (first, to - period)]
    })
}
