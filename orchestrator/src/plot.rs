//! Figures like the paper's Figs. 4-8 (and the actuator force), drawn from a run table.

use std::path::{Path, PathBuf};

use plant::figure::{finish, legend_line};
use plotters::prelude::*;

use crate::csv::RunTable;
use crate::OrchestratorError;

/// One figure: a column against time, optionally with a constant reference line.
struct Figure {
    file: &'static str,
    column: &'static str,
    title: &'static str,
    y_label: &'static str,
    scale: f64,
}

const FIGURES: [Figure; 6] = [
    Figure {
        file: "contact_force.png",
        column: "y",
        title: "Contact force (Fig. 4)",
        y_label: "y (N)",
        scale: 1.0,
    },
    Figure {
        file: "x1.png",
        column: "z1",
        title: "Head displacement x1 (Fig. 5)",
        y_label: "x1 (mm)",
        scale: 1e3,
    },
    Figure {
        file: "x1dot.png",
        column: "z2",
        title: "Head speed dx1/dt (Fig. 6)",
        y_label: "dx1/dt (m/s)",
        scale: 1.0,
    },
    Figure {
        file: "x2.png",
        column: "z3",
        title: "Frame displacement x2 (Fig. 7)",
        y_label: "x2 (mm)",
        scale: 1e3,
    },
    Figure {
        file: "x2dot.png",
        column: "z4",
        title: "Frame speed dx2/dt (Fig. 8)",
        y_label: "dx2/dt (m/s)",
        scale: 1.0,
    },
    Figure {
        file: "u.png",
        column: "u",
        title: "Actuator force u",
        y_label: "u (N)",
        scale: 1.0,
    },
];

/// Writes the figures into `dir`; `target` adds the desired force to the contact-force figure.
/// Returns the files written.
pub fn write_figures(
    table: &RunTable,
    target: Option<f64>,
    dir: &Path,
) -> Result<Vec<PathBuf>, OrchestratorError> {
    std::fs::create_dir_all(dir).map_err(|source| OrchestratorError::Output {
        path: dir.to_path_buf(),
        source,
    })?;
    let t = column(table, "t")?;
    let mut written = Vec::new();
    for fig in &FIGURES {
        let path = dir.join(fig.file);
        let values: Vec<f64> = column(table, fig.column)?
            .iter()
            .map(|v| v * fig.scale)
            .collect();
        let estimate = table
            .column(&format!("zhat{}", &fig.column[1..]))
            .filter(|_| fig.column.starts_with('z'))
            .map(|v| v.iter().map(|x| x * fig.scale).collect::<Vec<f64>>());
        let reference = (fig.column == "y").then_some(target).flatten();
        draw(&path, fig, &t, &values, estimate.as_deref(), reference).map_err(|e| {
            OrchestratorError::Plot {
                path: path.clone(),
                message: e.to_string(),
            }
        })?;
        written.push(path);
    }
    Ok(written)
}

fn column(table: &RunTable, name: &str) -> Result<Vec<f64>, OrchestratorError> {
    table.column(name).ok_or_else(|| OrchestratorError::Csv {
        path: PathBuf::from("<run table>"),
        line: 1,
        message: format!("missing column `{name}`"),
    })
}

fn draw(
    path: &Path,
    fig: &Figure,
    t: &[f64],
    values: &[f64],
    estimate: Option<&[f64]>,
    reference: Option<f64>,
) -> Result<(), Box<dyn std::error::Error>> {
    let root = BitMapBackend::new(path, (1000, 560)).into_drawing_area();
    root.fill(&WHITE)?;
    let (t0, t1) = (t[0], t[t.len() - 1].max(t[0] + f64::EPSILON));
    let mut all: Vec<f64> = values.to_vec();
    if let Some(e) = estimate {
        all.extend_from_slice(e);
    }
    if let Some(r) = reference {
        all.push(r);
    }
    let lo = all.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = all.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let pad = ((hi - lo) * 0.05).max(1e-9);
    let mut chart = ChartBuilder::on(&root)
        .caption(fig.title, ("sans-serif", 26))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(80)
        .build_cartesian_2d(t0..t1, (lo - pad)..(hi + pad))?;
    chart
        .configure_mesh()
        .x_desc("t (s)")
        .y_desc(fig.y_label)
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    let line = |v: &[f64]| t.iter().copied().zip(v.iter().copied()).collect::<Vec<_>>();
    chart
        .draw_series(LineSeries::new(line(values), BLUE.stroke_width(2)))?
        .label(if fig.column.starts_with('z') {
            "plant"
        } else {
            fig.y_label
        })
        .legend(legend_line(BLUE.stroke_width(2)));
    if let Some(e) = estimate {
        chart
            .draw_series(LineSeries::new(line(e), RED.stroke_width(1)))?
            .label("observer estimate")
            .legend(legend_line(RED));
    }
    if let Some(r) = reference {
        chart
            .draw_series(LineSeries::new(
                vec![(t0, r), (t1, r)],
                BLACK.stroke_width(1),
            ))?
            .label(format!("target {r} N"))
            .legend(legend_line(BLACK));
    }
    finish(&mut chart, &root)
}

/// `orchestrator compare --plot`: the contact force of the controlled and the passive
/// pantograph over the evaluation window against the position along the line, into
/// `dir/<scenario>-<speed>-compare.png` (e.g. `fe-active-300kmh-300kmh-compare.png`: the
/// scenario at its speed, or at each of `compare --speeds`). Returns the file written.
pub fn write_comparison(
    row: &crate::compare::CompareRow,
    dir: &Path,
) -> Result<PathBuf, OrchestratorError> {
    std::fs::create_dir_all(dir).map_err(|source| OrchestratorError::Output {
        path: dir.to_path_buf(),
        source,
    })?;
    let speed: String = row
        .speed
        .chars()
        .filter(|c| c.is_ascii_alphanumeric() || *c == '.' || *c == '–')
        .map(|c| if c == '–' { '-' } else { c })
        .collect();
    let path = dir.join(format!("{}-{speed}-compare.png", row.scenario));
    draw_comparison(&path, row).map_err(|e| OrchestratorError::Plot {
        path: path.clone(),
        message: e.to_string(),
    })?;
    Ok(path)
}

fn draw_comparison(
    path: &Path,
    row: &crate::compare::CompareRow,
) -> Result<(), Box<dyn std::error::Error>> {
    let tr = &row.traces;
    let (Some(&s0), Some(&s1)) = (tr.s.first(), tr.s.last()) else {
        return Err("the evaluation window holds no sample".into());
    };
    let s1 = s1.max(s0 + f64::EPSILON);
    let all = tr.controlled.iter().chain(&tr.passive).copied();
    let lo = all.clone().fold(tr.target_force, f64::min).min(0.0);
    let hi = all.fold(tr.target_force, f64::max);
    let pad = ((hi - lo) * 0.05).max(1e-9);
    let root = BitMapBackend::new(path, (1000, 560)).into_drawing_area();
    root.fill(&WHITE)?;
    let caption = format!(
        "{} ({}): contact force, σ {:.1} N controlled, {:.1} N passive",
        row.scenario, row.speed, row.controlled.std, row.passive.std
    );
    let mut chart = ChartBuilder::on(&root)
        .caption(caption, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(80)
        .build_cartesian_2d(s0..s1, (lo - pad)..(hi + pad))?;
    chart
        .configure_mesh()
        .x_desc("position along the line s (m)")
        .y_desc("contact force (N)")
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    let line = |v: &[f64]| {
        tr.s.iter()
            .copied()
            .zip(v.iter().copied())
            .collect::<Vec<_>>()
    };
    let grey = RGBColor(150, 150, 150);
    chart
        .draw_series(LineSeries::new(line(&tr.passive), grey.stroke_width(2)))?
        .label("passive (u held at the static uplift)")
        .legend(legend_line(grey.stroke_width(2)));
    chart
        .draw_series(LineSeries::new(line(&tr.controlled), BLUE.stroke_width(2)))?
        .label("controlled")
        .legend(legend_line(BLUE.stroke_width(2)));
    chart
        .draw_series(LineSeries::new(
            vec![(s0, tr.target_force), (s1, tr.target_force)],
            BLACK.stroke_width(1),
        ))?
        .label(format!("target {} N", tr.target_force))
        .legend(legend_line(BLACK));
    finish(&mut chart, &root)
}

/// `orchestrator validate en50318 --speeds … --plot FILE`: σ of the reference model's contact
/// force against the speed, with the standard's range of it where it gives one (250 and
/// 300 km/h) as a bar.
pub fn write_validation_sweep(
    tables: &[plant::fe::catenary_fe::validation::ValidationTable],
    path: &Path,
) -> Result<(), OrchestratorError> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|source| OrchestratorError::Output {
            path: dir.to_path_buf(),
            source,
        })?;
    }
    draw_validation_sweep(tables, path).map_err(|e| OrchestratorError::Plot {
        path: path.to_path_buf(),
        message: e.to_string(),
    })
}

fn draw_validation_sweep(
    tables: &[plant::fe::catenary_fe::validation::ValidationTable],
    path: &Path,
) -> Result<(), Box<dyn std::error::Error>> {
    let (Some(first), Some(last)) = (tables.first(), tables.last()) else {
        return Err("no speed to draw".into());
    };
    let (v0, v1) = (first.speed_kmh - 5.0, last.speed_kmh + 5.0);
    // Row 1 of `Figures::as_array` is σ.
    let rows = [(1, "σ computed", BLUE)];
    let mut values: Vec<f64> = tables
        .iter()
        .flat_map(|t| rows.map(|(i, ..)| t.figures.as_array()[i]))
        .collect();
    for t in tables {
        if let Some(r) = t.ranges {
            for (i, ..) in rows {
                values.extend([r[i].0, r[i].1]);
            }
        }
    }
    let lo = values
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min)
        .min(0.0);
    let hi = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let pad = ((hi - lo) * 0.05).max(1e-9);
    let root = BitMapBackend::new(path, (1000, 560)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "EN 50318 reference model: σ of the contact force against the speed",
            ("sans-serif", 22),
        )
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(80)
        .build_cartesian_2d(v0..v1, (lo - pad)..(hi + pad))?;
    chart
        .configure_mesh()
        .x_desc("train speed (km/h)")
        .y_desc("σ, contact force 0–20 Hz (N)")
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    for (i, label, color) in rows {
        let points: Vec<(f64, f64)> = tables
            .iter()
            .map(|t| (t.speed_kmh, t.figures.as_array()[i]))
            .collect();
        chart
            .draw_series(LineSeries::new(points.clone(), color.stroke_width(2)))?
            .label(label)
            .legend(legend_line(color.stroke_width(2)));
        chart.draw_series(points.iter().map(|&p| Circle::new(p, 3, color.filled())))?;
        for t in tables {
            if let Some(r) = t.ranges {
                let (a, b) = r[i];
                // The standard's range at this speed.
                chart.draw_series(std::iter::once(PathElement::new(
                    vec![(t.speed_kmh, a), (t.speed_kmh, b)],
                    BLACK.stroke_width(6),
                )))?;
            }
        }
    }
    chart
        .draw_series(std::iter::empty::<PathElement<(f64, f64)>>())?
        .label("EN 50318 range")
        .legend(legend_line(BLACK.stroke_width(6)));
    finish(&mut chart, &root)
}
