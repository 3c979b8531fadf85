//! The design on finite-element lines the project does not ship: the EN 50318 line with its
//! contact-wire and messenger tensions and its span length changed, at speeds from 200 to
//! 320 km/h, designed as `fe-active-300kmh.toml` designs (catenary-aware controller,
//! instrumented observer) at several observer rates. Every point designs, passing every
//! a-posteriori check, or is reported infeasible; none is rejected by a check failing by a
//! rounding margin (the 2.58e-7 rejection of `He(P(A − LC)) + 2γP < 0` on a stiffer line).

use plant_model::Polytope;
use protocol::Scenario;

use super::grid::{outcome, Outcome};

fn fe_active() -> Scenario {
    super::fe_active()
}

/// The shipped line's text with the tensions (N) and the span length (m) replaced; the dropper
/// positions scale with the span, rounded to the mesh's 0.5 m nodes.
fn line_text(base: &str, contact: f64, messenger: f64, span: f64) -> String {
    let mut line: toml::Table = base.parse().unwrap();
    let shipped_span = line["geometry"]["span_length"].as_float().unwrap();
    let geometry = line["geometry"].as_table_mut().unwrap();
    geometry.insert("span_length".into(), span.into());
    let droppers: Vec<toml::Value> = geometry["dropper_positions"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| ((x.as_float().unwrap() * span / shipped_span * 2.0).round() / 2.0).into())
        .collect();
    geometry.insert("dropper_positions".into(), droppers.into());
    for (wire, tension) in [("contact_wire", contact), ("messenger", messenger)] {
        line[wire]
            .as_table_mut()
            .unwrap()
            .insert("tension".into(), tension.into());
    }
    toml::to_string(&line).unwrap()
}

/// The fe-active scenario on a generated line at `kmh`, starting at the first interior support.
fn on_line(base: &Scenario, text: &str, span: f64, kmh: f64) -> Scenario {
    let mut s = base.clone();
    s.catenary.fe_data = Some(text.to_string());
    s.train.speed_points = Some(vec![[span, kmh]]);
    s
}

#[test]
fn generated_fe_lines_design_or_are_reported_infeasible_and_none_fails_by_rounding() {
    let base = fe_active();
    let shipped = base.catenary.fe_data.clone().unwrap();
    // (contact-wire tension N, messenger tension N, span m): the shipped line is 20 kN, 16 kN,
    // 60 m; the others are not shipped.
    let lines = [
        (20000.0, 16000.0, 60.0),
        (27000.0, 21000.0, 60.0),
        (15000.0, 13000.0, 60.0),
        (22000.0, 16000.0, 50.0),
        (20000.0, 18000.0, 65.0),
        (25000.0, 14000.0, 55.0),
    ];
    let (mut designed, mut infeasible) = (0, 0);
    let mut wrong: Vec<String> = Vec::new();
    for (contact, messenger, span) in lines {
        let text = line_text(&shipped, contact, messenger, span);
        for kmh in [200.0, 245.0, 285.0, 320.0] {
            let s = on_line(&base, &text, span, kmh);
            let name = format!("line T {contact}/{messenger} N, span {span} m, {kmh} km/h");
            let (lo, hi) = match plant_model::build::design_bounds(&s) {
                Ok(b) => b,
                Err(e) => panic!("{name}: bounds: {e}"),
            };
            for gamma in [10.0, 15.0, 20.0, 25.0, 30.0] {
                let mut s = s.clone();
                s.observer.gamma = gamma;
                let what = format!("{name}, gamma {gamma}");
                match outcome(&what, &s, Some(Polytope::new(lo, hi))) {
                    Outcome::Designed => designed += 1,
                    Outcome::Infeasible(_) => infeasible += 1,
                    Outcome::FalseRejection(m) => wrong.push(m),
                }
            }
        }
    }
    eprintln!(
        "FE design grid: {designed} designed, {infeasible} infeasible, {} false rejections",
        wrong.len()
    );
    for w in &wrong {
        eprintln!("  {w}");
    }
    assert!(wrong.is_empty(), "{} false rejections", wrong.len());
    assert!(designed >= 100, "{designed} designed");
}
