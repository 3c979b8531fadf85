//! Unit tests of `src/sampled.rs`.

use super::*;

fn paper() -> crate::Prepared {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/paper.toml");
    crate::prepare(&path).unwrap()
}

#[test]
fn the_one_step_map_is_the_step_the_engine_takes() {
    // F(a) − F(b) = M (a − b) for the engine's own step F at a fixed stiffness: the map is
    // affine and M is its matrix (a parameter wrongly taken as state would break this).
    let p = paper();
    let (k, h) = (4000.0, 0.001);
    let m = one_step_map(&p.scenario, &p.gains, k, h).unwrap();
    let plant = design_plant(&p.scenario, k, h);
    let mut engine = Engine::with_plant_of(&plant, &p.scenario, &p.gains).unwrap();
    let base = engine.advance_from_start().unwrap();
    let index = state_indices(&base);
    let shifted = |scale: f64| {
        let mut s = base.clone();
        for (n, &(role, i)) in index.iter().enumerate() {
            s[role][i] += scale * 1e-2 * (1.0 + s[role][i].abs()) * (1.0 + n as f64).sin();
        }
        s
    };
    let (a, b) = (shifted(1.0), shifted(-2.0));
    let (fa, fb) = (
        engine.advance(1, &a).unwrap(),
        engine.advance(1, &b).unwrap(),
    );
    let da = nalgebra::DVector::from_iterator(
        index.len(),
        index.iter().map(|&(r, i)| a[r][i] - b[r][i]),
    );
    let predicted = &m * da;
    for (row, &(r, i)) in index.iter().enumerate() {
        let actual = fa[r][i] - fb[r][i];
        let scale = actual.abs().max(predicted[row].abs()).max(1e-12);
        assert!(
            (actual - predicted[row]).abs() <= 1e-6 * scale + 1e-12,
            "state ({r}, {i}): engine {actual:e}, map {:e}",
            predicted[row]
        );
    }
}

#[test]
fn the_paper_loop_is_certified_at_1_and_20_ms_and_not_at_40_ms() {
    let p = paper();
    let rate = stiffness_rate(&p.scenario).unwrap();
    let at = |h| certify_at(&p.path, &p.scenario, &p.gains, p.design.as_ref(), h, rate).unwrap();
    assert!(at(0.001).certified);
    assert!(at(0.02).certified);
    let coarse = at(0.04);
    assert!(
        !coarse.certified && coarse.spectral_radius > 1.0,
        "{coarse:?}"
    );
}
