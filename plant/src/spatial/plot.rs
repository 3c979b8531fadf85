//! `plant map plot`: k(s) over one period of a map, supports marked for a structural map.

use std::path::Path;

use plotters::prelude::*;

use crate::figure::{finish, legend_line};

use super::error::MapError;
use super::SpatialMap;
use crate::catenary::Catenary;

/// Most points drawn; a 1200 m line is then sampled every 6 cm, finer than a dropper bump.
const MAX_POINTS: usize = 20_000;

/// Reads the map at `map_path` and draws it into the PNG `out`.
pub fn plot_file(map_path: &Path, out: &Path) -> Result<(), MapError> {
    let map = SpatialMap::from_file(map_path)?;
    let name = map_path.file_name().map_or_else(
        || map_path.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    );
    plot(&map, &name, out)
}

/// Draws k(s) of `map` into the PNG `out`, titled with `name`.
pub fn plot(map: &SpatialMap, name: &str, out: &Path) -> Result<(), MapError> {
    draw(map, name, out).map_err(|e| MapError::Plot {
        path: out.to_path_buf(),
        message: e.to_string(),
    })
}

fn draw(map: &SpatialMap, name: &str, out: &Path) -> Result<(), Box<dyn std::error::Error>> {
    let (start, period) = (map.start(), map.period());
    let n = MAX_POINTS.min((period / 0.01).ceil() as usize).max(2);
    let points: Vec<(f64, f64)> = (0..=n)
        .map(|i| {
            let s = start + period * i as f64 / n as f64;
            (s, map.stiffness(s))
        })
        .collect();
    let (lo, hi) = map.stiffness_bounds();
    let pad = ((hi - lo) * 0.05).max(1e-9);
    // Room below the curve for the legend.
    let floor = lo - 5.0 * pad;
    let root = BitMapBackend::new(out, (1400, 520)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("Catenary stiffness k(s): {name}"),
            ("sans-serif", 26),
        )
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(80)
        .build_cartesian_2d(start..start + period, floor..(hi + pad))?;
    chart
        .configure_mesh()
        .x_desc("s (m)")
        .y_desc("k (N/m)")
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    if let SpatialMap::Structural(structural) = map {
        let support_colour = RGBColor(230, 140, 60);
        chart
            .draw_series(structural.supports().iter().map(|&s| {
                PathElement::new(
                    vec![(s, floor), (s, hi + pad)],
                    support_colour.stroke_width(1),
                )
            }))?
            .label("supports")
            .legend(legend_line(support_colour));
    }
    chart
        .draw_series(LineSeries::new(points, BLUE.stroke_width(1)))?
        .label(format!("k(s), {lo:.0} to {hi:.0} N/m"))
        .legend(legend_line(BLUE.stroke_width(2)));
    finish(&mut chart, &root)
}

#[cfg(test)]
#[path = "tests/plot.rs"]
mod tests;
