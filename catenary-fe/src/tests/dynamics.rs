//! Integrator and coupled-system tests: wave speed, energy, snapshot, contact separation.

use crate::band::SymBand;
use crate::beam;
use crate::hht::LinearHht;
use crate::params::{load_pantograph, LumpedPantograph};
use crate::system::FeSystem;
use crate::tests_statics::reference;

/// A pinned tensioned beam (2 DOF/node) of `n_el` elements.
fn wire(n_el: usize, le: f64, t: f64, rho: f64, ei: f64) -> (SymBand, SymBand) {
    let n = 2 * (n_el + 1);
    let mut m = SymBand::zeros(n, 3);
    let mut k = SymBand::zeros(n, 3);
    let ke = beam::geometric_stiffness(t, le);
    let kb = beam::bending_stiffness(ei, le);
    let me = beam::consistent_mass(rho, le);
    for e in 0..n_el {
        let d = [2 * e, 2 * e + 1, 2 * e + 2, 2 * e + 3];
        k.add_elem(d, &ke, 1.0);
        k.add_elem(d, &kb, 1.0);
        m.add_elem(d, &me, 1.0);
    }
    for d in [0, n - 2] {
        k.fix_dof(d);
        m.fix_dof(d);
    }
    (m, k)
}

/// A Gaussian pulse on a tensioned wire (EI = 0: the string whose speed is √(T/ρA)) splits and
/// travels at 121.7 m/s. Reference: x0 + c·t; tolerance 1 % of the distance: Newmark period
/// elongation (ωh)²/12 < 0.1 %, consistent-mass dispersion at 4 elements per σ < 0.1 %, and
/// the parabolic peak fit is good to a few cm. (With the contact wire's EI = 195 N m² the pulse
/// runs ≈ 1 % faster, the group velocity of bending–tension waves at k ≈ 1/σ.)
#[test]
fn pulse_travels_at_wave_speed() {
    let (t, rho, ei, le) = (2.0e4, 1.35, 0.0, 0.25);
    let n_el = 800; // 200 m
    let (m, k) = wire(n_el, le, t, rho, ei);
    let x0 = 100.0;
    let sigma = 1.0;
    let mut u0 = vec![0.0; m.n()];
    for i in 1..n_el {
        let x = i as f64 * le;
        let g = (-(x - x0).powi(2) / (2.0 * sigma * sigma)).exp();
        u0[2 * i] = 0.01 * g;
        u0[2 * i + 1] = -0.01 * g * (x - x0) / (sigma * sigma);
    }
    let h = 2e-4;
    let steps = 2000; // 0.4 s
    let mut sim =
        LinearHht::new(m.clone(), k, 0.0, 0.0, 0.0, h, u0, vec![0.0; m.n()]).expect("integrator");
    for _ in 0..steps {
        sim.step();
    }
    let c = (t / rho).sqrt();
    let expected = x0 + c * steps as f64 * h;
    let (mut best, mut bi) = (f64::NEG_INFINITY, 0);
    for i in (x0 / le) as usize + 4..n_el {
        if sim.u[2 * i] > best {
            best = sim.u[2 * i];
            bi = i;
        }
    }
    let (a, b, cc) = (sim.u[2 * bi - 2], sim.u[2 * bi], sim.u[2 * bi + 2]);
    let x_peak = (bi as f64 + 0.5 * (a - cc) / (a - 2.0 * b + cc)) * le;
    let dist = expected - x0;
    assert!(
        (x_peak - expected).abs() < 0.01 * dist,
        "peak at {x_peak:.3} m, expected {expected:.3} m (c = {c:.2} m/s)"
    );
    assert!(
        (best - 0.005).abs() < 0.0005,
        "half amplitude each way: {best}"
    );
}

/// `pattern(i, x)` gives (w, θ) at node i.
fn mode_energy_ratio(alpha: f64, pattern: impl Fn(usize, f64) -> (f64, f64), steps: usize) -> f64 {
    let (le, n_el) = (0.5, 120);
    let (m, k) = wire(n_el, le, 2.0e4, 1.35, 195.0);
    let mut u0 = vec![0.0; m.n()];
    for i in 1..n_el {
        let (w, th) = pattern(i, i as f64 * le);
        u0[2 * i] = w;
        u0[2 * i + 1] = th;
    }
    let mut sim = LinearHht::new(m.clone(), k, 0.0, 0.0, alpha, 1e-3, u0, vec![0.0; m.n()])
        .expect("integrator");
    let e0 = sim.energy();
    for _ in 0..steps {
        sim.step();
    }
    sim.energy() / e0
}

/// First string mode sin(πx/L) with its slope as the rotation (a smooth field, so it holds
/// almost no mesh-scale content).
fn low_mode(_: usize, x: f64) -> (f64, f64) {
    let k = std::f64::consts::PI / 60.0;
    ((k * x).sin(), k * (k * x).cos())
}

/// Node-alternating displacement: the highest mesh frequencies.
fn zigzag(i: usize, _: f64) -> (f64, f64) {
    (0.3 * if i.is_multiple_of(2) { 1.0 } else { -1.0 }, 0.0)
}

/// Newmark average acceleration (α = 0) conserves the energy of the linear undamped system to
/// round-off (reference: E(0); tolerance 1e-9 over 3000 steps, round-off is ~1e-13 per step).
#[test]
fn newmark_conserves_energy() {
    let r = mode_energy_ratio(
        0.0,
        |i, x| (low_mode(i, x).0 + zigzag(i, x).0, low_mode(i, x).1),
        3000,
    );
    assert!((r - 1.0).abs() < 1e-9, "energy ratio {r}");
}

/// HHT-α (α = −0.1, h = 1 ms) barely damps the first span mode and removes the mesh-scale
/// zig-zag. Reference for the low mode: HHT's first-order algorithmic damping ξ ≈ −α·ωh/2,
/// so E(t)/E0 ≈ exp(α·ω²·h·t) = 0.992 for ω = 2π·1.01 Hz, t = 2 s; tolerance ±0.007 (the
/// O((ωh)³) terms and bending shift it slightly). High mode: ωh ≫ 1, spectral radius ≈ 0.82
/// per step, so < 1 % of the energy is left after 2000 steps.
#[test]
fn hht_dissipates_only_high_frequencies() {
    let low = mode_energy_ratio(-0.1, low_mode, 2000);
    let high = mode_energy_ratio(-0.1, zigzag, 2000);
    let omega = std::f64::consts::PI * (2.0e4_f64 / 1.35).sqrt() / 60.0;
    let expect = (-0.1 * omega * omega * 1e-3 * 2.0).exp();
    assert!(
        (low - expect).abs() < 0.007,
        "low mode kept: {low} vs {expect}"
    );
    assert!(high < 0.01, "high mode removed: {high}");
}

fn short_line() -> crate::params::CatenaryParams {
    let mut p = reference();
    p.geometry.spans = 4;
    p.geometry.evaluated_spans = [2, 3];
    p
}

fn en_pantograph() -> LumpedPantograph {
    load_pantograph(&crate::en50318_dir().join("pantograph.toml")).expect("shipped file parses")
}

/// The static start: at rest the contact force balances the uplift (λ = F0 − k3·y3 with
/// k3 = 0.1 N/m, so within 0.01 N of F0).
#[test]
fn static_contact_at_start() {
    let pan = en_pantograph();
    let sys = FeSystem::new(&short_line(), &pan, 30.0, 1e-3, 1).expect("system");
    assert!(
        (sys.contact_force() - pan.static_force).abs() < 0.01,
        "{}",
        sys.contact_force()
    );
}

/// Checkpoint round trip: restoring a snapshot and re-running gives bit-identical forces and
/// final state.
#[test]
fn snapshot_round_trip_is_bit_exact() {
    let pan = en_pantograph();
    let v = 300.0 / 3.6;
    let mut sys = FeSystem::new(&short_line(), &pan, 0.0, 1e-3, 2).expect("system");
    let pos = |t: f64| v * t;
    for k in 0..300 {
        sys.step(k, pos, 0.0).expect("step");
    }
    let snap = sys.get_state();
    let mut first = Vec::new();
    for k in 300..600 {
        sys.step(k, pos, 5.0).expect("step");
        first.push(sys.contact_force().to_bits());
    }
    let end1 = sys.get_state();
    sys.set_state(&snap).expect("restore");
    assert_eq!(sys.get_state(), snap, "get after set");
    let mut second = Vec::new();
    for k in 300..600 {
        sys.step(k, pos, 5.0).expect("step");
        second.push(sys.contact_force().to_bits());
    }
    assert_eq!(first, second);
    let end2 = sys.get_state();
    assert!(end1
        .iter()
        .zip(&end2)
        .all(|(a, b)| a.to_bits() == b.to_bits()));
    assert!(sys.set_state(&snap[1..]).is_err(), "wrong length rejected");
}

/// Pulling the pantograph down (u = −600 N on the last mass, beyond the 120 N uplift) makes
/// the head leave the wire: the force drops to exactly 0, is never negative, and while it is
/// 0 the head is below the wire.
#[test]
fn penalty_contact_separates() {
    let pan = en_pantograph();
    let v = 250.0 / 3.6;
    let mut sys = FeSystem::new(&short_line(), &pan, 0.0, 1e-3, 1).expect("system");
    let mut zeros = 0;
    for k in 0..400u64 {
        let u = if k >= 100 { -600.0 } else { 0.0 };
        sys.step(k, |t| v * t, u).expect("step");
        let f = sys.contact_force();
        assert!(f >= 0.0, "negative force {f}");
        if f == 0.0 {
            zeros += 1;
            let x = sys.contact_position();
            let w = sys.model().static_height(x).expect("x") + sys.uplift_at(x).expect("x");
            assert!(
                sys.pantograph_state()[0] < w,
                "head below the wire when separated"
            );
        }
    }
    assert!(zeros > 100, "separated for {zeros} steps");
}

/// The paper's 2-DOF pantograph couples too: with a damper-only frame the static contact force
/// equals the uplift exactly, and a short run stays bounded and in contact.
#[test]
fn paper_pantograph_couples() {
    let pan = LumpedPantograph::paper_2dof(8.0, 10_000.0, 120.0, 12.0, 30.0, 100.0);
    let v = 300.0 / 3.6;
    let mut sys = FeSystem::new(&short_line(), &pan, 0.0, 1e-3, 1).expect("system");
    assert!((sys.contact_force() - 100.0).abs() < 1e-9);
    let mut sum = 0.0;
    for k in 0..1500u64 {
        sys.step(k, |t| v * t, 0.0).expect("step");
        sum += sys.contact_force();
    }
    let mean = sum / 1500.0;
    assert!(mean > 50.0 && mean < 150.0, "mean {mean}");
}

/// The unit-load response z of a substep, solved only where it is not negligible
/// ([`crate::solver::SpdSolver::solve_local`]), against the full solve on the EN 50318 line's
/// effective matrix, at contact points all along it (ends, supports, droppers, mid-element):
/// the same to 1e-15 of its peak, and local (≤ 266 DOFs were measured, not the 4804).
#[test]
fn the_local_unit_load_response_is_the_full_one_on_the_reference_line() {
    let cat = reference();
    let sys = FeSystem::new(&cat, &en_pantograph(), 30.0, 1e-3, 1).expect("system");
    let (m, solver) = (sys.model(), sys.effective_solver());
    let len = cat.line_length();
    let mut widest = 0;
    for i in 0..=300 {
        let x = len * i as f64 / 300.0;
        let (dofs, nsh) = m.contact_shape(x).expect("on the line");
        let mut full = vec![0.0; m.ndof];
        for (&d, &w) in dofs.iter().zip(&nsh) {
            full[d] += w;
        }
        solver.solve(&mut full);
        let mut z = vec![0.0; m.ndof];
        let (lo, hi) = solver.solve_local(&dofs, &nsh, &mut z, 1e-30);
        widest = widest.max(hi - lo);
        let peak = full.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let err = full
            .iter()
            .zip(&z)
            .fold(0.0f64, |a, (f, l)| a.max((f - l).abs()));
        assert!(err <= 1e-15 * peak, "x = {x}: error {err}, peak {peak}");
    }
    assert!(widest < 400, "z spans up to {widest} DOFs");
}
