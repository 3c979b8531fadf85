//! The design over a grid (issue 16): the paper's controller and observer synthesis on many
//! plants, the pole region (α, β) and the observer rate γ in fine steps up to past the largest
//! feasible value. Every point either designs, passing every a-posteriori check, or is reported
//! infeasible with the largest feasible value; none is rejected by a check failing by a rounding
//! margin (the γ = 10 defect), none fails numerically, and feasibility is monotone (a rate or a
//! region that designs stays designable when made less demanding).

use protocol::scenario::ObserverForm;
use protocol::Scenario;

use plant_model::Polytope;

use crate::{design, design_for, DesignError};

fn paper() -> Scenario {
    super::paper()
}

/// The plants of the grid: the paper's with other head masses, mean stiffnesses and stiffness
/// variations, and the bounds of the spatial map and of the FE line as the shipped scenarios
/// derive them.
fn plants() -> Vec<(String, Scenario)> {
    let mut out = Vec::new();
    for m1 in [6.0, 8.0, 11.0] {
        for k0 in [2000.0, 3600.0, 6000.0] {
            for v in [0.1, 0.3] {
                let mut s = paper();
                s.pantograph.m1 = m1;
                s.catenary.k0 = Some(k0);
                s.catenary.v = Some(v);
                out.push((format!("m1 {m1}, K0 {k0}, v {v}"), s));
            }
        }
    }
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios");
    for shipped in ["spatial-300kmh.toml", "fe-en50318-300kmh.toml"] {
        let s = Scenario::load(&root.join(shipped)).unwrap();
        out.push((shipped.to_string(), s));
    }
    out
}

#[derive(Debug, PartialEq)]
pub(super) enum Outcome {
    Designed,
    /// With the largest feasible value the design reports, when there is one.
    Infeasible(Option<f64>),
    /// Neither: a check failed, or the solver failed (the message).
    FalseRejection(String),
}

/// Designs `s`: designed (every check passed) or reported infeasible with the largest feasible
/// value; anything else is a false rejection and fails the test.
pub(super) fn outcome(what: &str, s: &Scenario, polytope: Option<Polytope>) -> Outcome {
    let designed = match polytope {
        Some(p) => design_for(s, p),
        None => design(s),
    };
    match designed {
        Ok(_) => Outcome::Designed,
        Err(DesignError::Solve {
            source: lmi::LmiError::Infeasible { .. },
            hint,
            ..
        }) => {
            let largest = limit(&hint);
            assert!(
                largest.is_some() || hint.contains("infeasible even") || hint.contains("no alpha"),
                "{what}: infeasible without the largest feasible value: {hint:?}"
            );
            Outcome::Infeasible(largest)
        }
        Err(e) => Outcome::FalseRejection(format!("{what}: {e}")),
    }
}

/// The largest feasible value a design error's hint names.
fn limit(hint: &str) -> Option<f64> {
    hint.split_once("is about ")
        .and_then(|(_, v)| v.trim().parse::<f64>().ok())
}

#[test]
fn every_grid_point_designs_or_is_reported_infeasible_and_none_fails_by_rounding() {
    let (mut designed, mut infeasible) = (0, 0);
    let mut wrong: Vec<String> = Vec::new();
    let mut count = |o: &Outcome, wrong: &mut Vec<String>| match o {
        Outcome::Designed => designed += 1,
        Outcome::Infeasible(_) => infeasible += 1,
        Outcome::FalseRejection(m) => wrong.push(m.clone()),
    };
    for (name, base) in plants() {
        // The observer: γ in steps of 1 to 20, then 2 to 200 (and the tenths around 10), until
        // two rates are infeasible.
        for form in [ObserverForm::Paper, ObserverForm::Normalized] {
            let mut gammas: Vec<f64> = (0..20).map(f64::from).collect();
            gammas.extend((10..=100).map(|g| 2.0 * f64::from(g)));
            gammas.extend([9.8, 9.9, 10.1, 10.2]);
            gammas.sort_by(f64::total_cmp);
            let (mut failed, mut last_designed) = (0, 0.0);
            for gamma in gammas {
                let mut s = base.clone();
                s.observer.gamma = gamma;
                s.observer.form = form;
                let what = format!("{name}, {form:?} observer, gamma {gamma}");
                let o = outcome(&what, &s, None);
                count(&o, &mut wrong);
                match o {
                    Outcome::Designed => {
                        if failed > 0 {
                            wrong.push(format!("{what}: designs above an infeasible rate"));
                        }
                        last_designed = gamma;
                    }
                    Outcome::FalseRejection(_) => {}
                    Outcome::Infeasible(largest) => {
                        // The reported limit lies between the last rate that designed and
                        // this one (to the bisection's resolution).
                        if let Some(g) = largest {
                            if !(g < gamma && g >= last_designed - 0.05 * gamma.max(1.0)) {
                                wrong.push(format!(
                                    "{what}: largest feasible {g}, last designed {last_designed}"
                                ));
                            }
                        }
                        failed += 1;
                        if failed == 2 {
                            break;
                        }
                    }
                }
            }
        }
        // The controller: the pole region -β ≤ Re s ≤ -α, α up to past feasibility per β.
        for beta in [30.0, 50.0, 80.0] {
            let mut failed = 0;
            for alpha in [0.5, 1.0, 2.0, 5.0, 10.0, 15.0, 20.0, 25.0, 28.0, 29.5] {
                if alpha >= beta {
                    break;
                }
                let mut s = base.clone();
                s.controller.alpha = alpha;
                s.controller.beta = beta;
                let o = outcome(&format!("{name}, alpha {alpha}, beta {beta}"), &s, None);
                count(&o, &mut wrong);
                if o != Outcome::Designed {
                    failed += 1;
                } else if failed > 0 {
                    wrong.push(format!(
                        "{name}: alpha {alpha} designs above an infeasible one"
                    ));
                }
            }
        }
    }
    eprintln!(
        "design grid: {designed} designed, {infeasible} infeasible, {} false rejections",
        wrong.len()
    );
    for w in &wrong {
        eprintln!("  {w}");
    }
    assert!(wrong.is_empty(), "{} false rejections", wrong.len());
    assert!(
        designed > 1000 && infeasible > 40,
        "{designed} / {infeasible}"
    );
}

/// Regions past the largest feasible α where Clarabel stopped numerically on (10) (the grid's
/// last 27 false rejections, among them wrong "no alpha >= 0 is feasible" hints): the margin
/// problem now certifies them infeasible, and names a largest feasible α that designs.
#[test]
fn a_region_where_the_solver_stops_numerically_is_certified_infeasible_with_a_limit_that_designs() {
    let mut paper_like = paper();
    paper_like.pantograph.m1 = 6.0;
    paper_like.catenary.k0 = Some(3600.0);
    paper_like.catenary.v = Some(0.1);
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios");
    let spatial = Scenario::load(&root.join("spatial-300kmh.toml")).unwrap();
    for (name, base, alpha, beta) in [
        ("m1 6, K0 3600, v 0.1", paper_like, 28.0, 30.0),
        ("spatial-300kmh", spatial, 20.0, 80.0),
    ] {
        let mut s = base.clone();
        s.controller.alpha = alpha;
        s.controller.beta = beta;
        let err = match design(&s) {
            Err(e) => e,
            Ok(_) => panic!("{name}: alpha {alpha} beta {beta} designed"),
        };
        let text = err.to_string();
        eprintln!("{name}: {text}");
        let DesignError::Solve {
            source: lmi::LmiError::Infeasible { .. },
            hint,
            ..
        } = err
        else {
            panic!("{name}: not reported infeasible: {text}");
        };
        let largest = limit(&hint).unwrap_or_else(|| panic!("{name}: no limit: {hint}"));
        assert!(largest > 0.0 && largest < alpha, "{name}: {largest}");
        // Just inside the named limit, the region designs (the bisection's resolution is
        // alpha/4096).
        s.controller.alpha = largest * 0.99;
        if let Err(e) = design(&s) {
            panic!(
                "{name}: alpha {} inside the named limit: {e}",
                s.controller.alpha
            );
        }
    }
}
