//! The finite-element plant: against catenary-fe's FeSystem stepped directly, its snapshot, its
//! state convention and its stiffness map.

use std::path::Path;

use catenary_fe::{FeSystem, LumpedPantograph};
use protocol::{CoSimulation, Scenario, Snapshot};

use super::*;
use crate::catenary::Catenary;
use crate::Plant;

fn scenario(duration: f64) -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/fe-en50318-300kmh.toml");
    let mut s = Scenario::load(&path).expect("shipped scenario loads");
    s.simulation.duration = duration;
    s.simulation.evaluate_from = 0.0;
    s
}

fn started(s: &Scenario) -> Plant {
    let mut plant = Plant::new(s).expect("FE plant builds");
    plant.initialize().expect("initialize");
    plant
}

/// A varying actuator force around the static uplift.
fn u_at(k: u64) -> f64 {
    120.0 + 30.0 * (k as f64 * 0.05).sin()
}

/// Data: 40 steps of the plant under u_k; reference: FeSystem::new on the same catenary file,
/// the paper's pantograph with the 120 N static uplift, stepped with u − 120 N directly;
/// tolerance: none (the plant must be that system, bit for bit).
#[test]
fn outputs_are_those_of_the_fe_system_stepped_directly() {
    let s = scenario(0.04);
    let mut plant = started(&s);
    let params = params(&s).expect("params");
    let p = &s.pantograph;
    let pan = LumpedPantograph::paper_2dof(p.m1, p.k1, p.b1, p.m2, p.b2, 120.0);
    let v = 300.0 / 3.6;
    let mut direct = FeSystem::new(&params, &pan, 60.0, 1e-3, 1).expect("direct system");
    for k in 0..40u64 {
        let out = plant.outputs();
        assert_eq!(
            out.force.to_bits(),
            direct.contact_force().to_bits(),
            "step {k}"
        );
        assert_eq!(out.position, 60.0 + v * (k as f64 * 1e-3));
        plant.set_inputs(&u_at(k));
        plant.do_step(k).expect("plant step");
        direct
            .step(k, |t| 60.0 + v * t, u_at(k) - 120.0)
            .expect("direct step");
    }
    assert!(direct.contact_force() > 0.0);
}

/// Data: the static state at t = 0; reference: the contact force (k·x1 = λ at a static
/// equilibrium under the map's force, s(0) a sample); tolerance 1e-9 relative (the map's k is
/// F/uplift, x1 the uplift from another solve of the same equilibrium). Also x2 − x1 = F/k1.
#[test]
fn static_state_satisfies_the_observers_output_equation() {
    let plant = started(&scenario(0.01));
    let out = plant.outputs();
    let [x1, x1dot, x2, x2dot] = out.state;
    assert!(
        (out.stiffness * x1 - out.force).abs() < 1e-9 * out.force,
        "{out:?}"
    );
    assert!((out.force - 120.0).abs() < 1e-9, "{}", out.force);
    assert!(((x2 - x1) - 120.0 / 10000.0).abs() < 1e-12);
    // The head is at rest; the reference w0(s) moves under it at −w0′(s)·v (small at a support).
    assert!(x1dot.abs() < 1e-6 && x2dot.abs() < 1e-6, "{x1dot} {x2dot}");
}

/// Data: a run of 50 steps; reference: the same plant restored from its snapshot at step 20 and
/// stepped again; tolerance: none (bit-exact round trip, FE state included).
#[test]
fn snapshot_round_trips_bit_for_bit() {
    let s = scenario(0.05);
    let mut plant = started(&s);
    let mut snapshot = Vec::new();
    let mut after = Vec::new();
    for k in 0..50u64 {
        if k == 20 {
            snapshot = plant.get_state();
        }
        if k >= 20 {
            after.push(plant.outputs());
        }
        plant.set_inputs(&u_at(k));
        plant.do_step(k).expect("step");
    }
    assert!(snapshot.len() > 6, "the FE state is in the snapshot");
    let mut again = started(&s);
    again.set_state(&snapshot).expect("restore");
    assert_eq!(again.get_state().len(), snapshot.len());
    for (i, expected) in after.iter().enumerate() {
        let k = 20 + i as u64;
        let out = again.outputs();
        assert_eq!(out.force.to_bits(), expected.force.to_bits(), "step {k}");
        assert_eq!(
            out.state.map(f64::to_bits),
            expected.state.map(f64::to_bits)
        );
        again.set_inputs(&u_at(k));
        again.do_step(k).expect("step");
    }
    assert!(
        again.set_state(&snapshot[..6]).is_err(),
        "a lumped snapshot is refused"
    );
}

/// The stiffness map: inside its samples, exact bounds over a route, constant outside.
#[test]
fn stiffness_interpolates_linearly_with_exact_bounds() {
    let m = FeStiffness::from_samples(&[(0.0, 2.0), (1.0, 4.0), (2.0, 3.0)]).expect("map");
    assert_eq!(m.stiffness(0.5), 3.0);
    assert_eq!(m.stiffness(1.5), 3.5);
    assert_eq!(m.stiffness(-1.0), 2.0);
    assert_eq!(m.stiffness(5.0), 3.0);
    assert_eq!(m.stiffness_bounds_over(0.25, 0.75), (2.5, 3.5));
    assert_eq!(m.stiffness_bounds_over(0.5, 2.0), (3.0, 4.0));
    assert!(FeStiffness::from_samples(&[(0.0, f64::INFINITY)]).is_err());
}

#[test]
fn a_route_off_the_line_is_refused_naming_the_key() {
    let mut s = scenario(0.01);
    s.simulation.duration = 10.0; // 60 m + 833 m: past the 600 m line
    let e = line(&s).expect_err("off the line").to_string();
    assert!(
        e.starts_with("catenary.fe:") && e.contains("strictly inside"),
        "{e}"
    );
    s.train.speed_points = Some(vec![[0.0, 300.0]]);
    s.simulation.duration = 1.0;
    let e = line(&s).expect_err("from the pinned end").to_string();
    assert!(e.contains("pinned"), "{e}");
}

/// `plant map from-fe`'s CSV reads back as a spatial map with the same samples (reference:
/// the FE static stiffness; tolerance: none) that repeats the evaluated spans.
#[test]
fn the_fe_map_loads_back_as_a_spatial_map() {
    let path = catenary_fe::en50318_dir().join("catenary.toml");
    let (csv, summary) = map_csv(&path, None).expect("map");
    assert_eq!(
        (summary.from, summary.to, summary.force),
        (240.0, 360.0, 100.0)
    );
    assert_eq!(summary.samples, 481);
    let map = crate::spatial::DenseMap::from_csv_str(&csv, Path::new("fe.csv")).expect("reads");
    assert_eq!(map.period(), 120.0);
    let params = catenary_fe::load_catenary(&path).expect("params");
    let model = catenary_fe::CatenaryModel::build(&params).expect("model");
    let direct = stiffness_samples(&model, 240.0, 360.0, 100.0).expect("samples");
    for ((s, k), (s_ref, k_ref)) in map.samples().zip(&direct).take(480) {
        assert_eq!((s, k), (*s_ref, *k_ref));
    }
    assert_eq!(map.bounds(), (summary.k_min, summary.k_max));
}

// ---------------------------------------------------------------------------------------------
// FE against the lumped model on the same static stiffness: open loop, frequency response and
// the designed loop at rest. Run with `--nocapture` to see the tables.
// ---------------------------------------------------------------------------------------------

/// "At rest": the position profile needs v > 0; 1e-6 km/h moves the contact < 3 µm in 10 s.
fn at_rest(s0: f64, duration: f64) -> Scenario {
    let mut s = scenario(duration);
    s.train.speed_points = Some(vec![[s0, 1e-6]]);
    s
}

/// One plant under test, stepped on the communication grid.
trait Rig {
    /// (y, k, [x1, ẋ1, x2, ẋ2]) at the current communication point.
    fn output(&self) -> (f64, f64, [f64; 4]);
    fn advance(&mut self, u: f64);
}

struct FeRig {
    plant: FePlant,
    line: std::sync::Arc<FeLine>,
    motion: crate::SpeedProfile,
    h: f64,
    k: u64,
}

impl FeRig {
    fn new(s: &Scenario) -> FeRig {
        let line = line(s).expect("line");
        let motion = crate::build::motion(s).expect("motion");
        let plant = FePlant::new(s, line.clone(), &motion, 0.0).expect("FE plant");
        FeRig {
            plant,
            line,
            motion,
            h: s.simulation.step,
            k: 0,
        }
    }

    /// The contact wire's uplift at the contact point (m, from the unloaded wire).
    fn wire(&self) -> f64 {
        let sys = &self.plant.system;
        sys.uplift_at(sys.contact_position()).expect("uplift")
    }
}

impl Rig for FeRig {
    fn output(&self) -> (f64, f64, [f64; 4]) {
        let t = self.k as f64 * self.h;
        let s = self.motion.position(t);
        let state = self.plant.state(s, self.motion.speed(t));
        (self.plant.force(), self.line.stiffness.stiffness(s), state)
    }
    fn advance(&mut self, u: f64) {
        self.plant
            .step(self.k, &self.motion, 0.0, u)
            .expect("FE step");
        self.k += 1;
    }
}

/// The lumped plant (eq. 1, bilateral) on the FE line's static stiffness k(s), started at its
/// own static equilibrium under F_s: x1 = F_s/k(s0), x2 = x1 + F_s/k1.
struct LumpedRig {
    plant: Plant,
    k: u64,
}

impl LumpedRig {
    fn new(s: &Scenario) -> LumpedRig {
        let line = line(s).expect("line");
        let motion = crate::build::motion(s).expect("motion");
        let f = s.controller.target_force;
        let x1 = f / line.stiffness.stiffness(motion.position(0.0));
        let mut s = s.clone();
        s.pantograph.initial_state = [x1, 0.0, x1 + f / s.pantograph.k1, 0.0];
        let mut plant = Plant::with_catenary(&s, Box::new(LineStiffness(line))).expect("lumped");
        plant.initialize().expect("initialize");
        LumpedRig { plant, k: 0 }
    }
}

impl Rig for LumpedRig {
    fn output(&self) -> (f64, f64, [f64; 4]) {
        let o = self.plant.outputs();
        (o.force, o.stiffness, o.state)
    }
    fn advance(&mut self, u: f64) {
        self.plant.set_inputs(&u);
        self.plant.do_step(self.k).expect("lumped step");
        self.k += 1;
    }
}

/// 0 → 1 with zero slope at both ends over [0, width].
fn smoothstep(t: f64, width: f64) -> f64 {
    let x = (t / width).clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

/// Means over the last `window` samples of a run.
fn tail_mean(v: &[f64], window: usize) -> f64 {
    v[v.len() - window..].iter().sum::<f64>() / window as f64
}

/// Experiment 1. Data: u raised by 10 N above F_s = 120 N along a 4 s smoothstep, held 4 s, at
/// rest at mid-span (s = 150 m) and at a support (s = 120 m); means over the last 2 s.
/// Reference: statics — the frame has no ground spring, so all of u reaches the head:
/// Δλ = Δu = 10 N, Δ(x2 − x1) = Δu/k1 = 1 mm, for FE and lumped alike; the lumped Δx1 is
/// Δu/k(s) (secant). Tolerances: 0.1 N and 2 µm for the statics (the FE oscillation left by the
/// ramp averages out to that); Δx1 of FE vs lumped 1 % (the FE tangent stiffness at 120 N need
/// not be the secant F_s/uplift; measured 0.04–0.1 %). Also: FE x1 is the wire's uplift at the
/// contact point (1e-12 m).
#[test]
fn a_slow_force_step_moves_fe_and_lumped_alike() {
    let (du, h) = (10.0, 1e-3);
    let steps = 8000u64;
    for s0 in [150.0, 120.0] {
        let s = at_rest(s0, 8.0);
        let mut fe = FeRig::new(&s);
        let mut lumped = LumpedRig::new(&s);
        let (y0, k0, z0) = fe.output();
        let (yl0, _, zl0) = lumped.output();
        let mut rows = [Vec::new(), Vec::new()];
        for k in 0..=steps {
            let u = 120.0 + du * smoothstep(k as f64 * h, 4.0);
            for (i, rig) in [&mut fe as &mut dyn Rig, &mut lumped]
                .into_iter()
                .enumerate()
            {
                let (y, _, z) = rig.output();
                rows[i].push([y, z[0], z[2] - z[0], z[1]]);
                if k < steps {
                    rig.advance(u);
                }
            }
            if k % 1000 == 0 {
                let x1 = fe.output().2[0];
                assert!(
                    (x1 - fe.wire()).abs() < 1e-12,
                    "x1 {x1} vs uplift at s0 {s0}"
                );
            }
        }
        let col = |i: usize, c: usize| rows[i].iter().map(|r| r[c]).collect::<Vec<_>>();
        let d = |i: usize, c: usize, base: f64| tail_mean(&col(i, c), 2000) - base;
        let (dy_fe, dy_l) = (d(0, 0, y0), d(1, 0, yl0));
        let (dx1_fe, dx1_l) = (d(0, 1, z0[0]), d(1, 1, zl0[0]));
        let (dd_fe, dd_l) = (d(0, 2, z0[2] - z0[0]), d(1, 2, zl0[2] - zl0[0]));
        println!(
            "s0 {s0} m, k(s0) {k0:.1} N/m: dy FE {dy_fe:.4} lumped {dy_l:.4} N; dx1 FE {:.4} \
             lumped {:.4} mm (FE tangent k {:.1} N/m); d(x2-x1) FE {:.4} lumped {:.4} mm",
            dx1_fe * 1e3,
            dx1_l * 1e3,
            dy_fe / dx1_fe,
            dd_fe * 1e3,
            dd_l * 1e3
        );
        for dy in [dy_fe, dy_l] {
            assert!((dy - du).abs() < 0.1, "Δy {dy} at s0 {s0}");
        }
        for dd in [dd_fe, dd_l] {
            assert!((dd - du / 1e4).abs() < 2e-6, "Δ(x2−x1) {dd} at s0 {s0}");
        }
        assert!((dx1_l - du / k0).abs() < 2e-6, "lumped Δx1 {dx1_l}");
        assert!(
            dx1_fe > 0.0 && (dx1_fe / dx1_l - 1.0).abs() < 0.01,
            "{dx1_fe} {dx1_l}"
        );
    }
}

/// Amplitude and phase (rad) of the component at `f` Hz of v (sampled every h from t = 0) over
/// its last `n` samples (a whole number of periods): v ≈ mean + R·sin(ωt + φ).
fn harmonic(v: &[f64], h: f64, f: f64, n: usize) -> (f64, f64) {
    let w = 2.0 * std::f64::consts::PI * f;
    let start = v.len() - n;
    let mean = v[start..].iter().sum::<f64>() / n as f64;
    let (mut a, mut b) = (0.0, 0.0);
    for (i, x) in v.iter().enumerate().skip(start) {
        let t = i as f64 * h;
        a += (x - mean) * (w * t).sin();
        b += (x - mean) * (w * t).cos();
    }
    let (a, b) = (2.0 * a / n as f64, 2.0 * b / n as f64);
    (a.hypot(b), b.atan2(a))
}

/// One frequency: u = F_s + A·e(t)·sin(2πft), e a smoothstep over max(2 s, 3/f), then a fit
/// over a whole number of periods ≥ 3 s. Returns (|y/u|, ∠y/u °) for FE and lumped, and the
/// FE wire's dynamic stiffness at the contact point λ/uplift (|·| N/m, ∠ °).
fn frequency_point(s: &Scenario, f: f64, amplitude: f64) -> [(f64, f64); 3] {
    let h = s.simulation.step;
    let ramp = (3.0 / f).max(2.0);
    let periods = (3.0 * f).ceil();
    let n = (periods / f / h).round() as usize;
    let steps = (ramp / h).round() as usize + n;
    let mut fe = FeRig::new(s);
    let mut lumped = LumpedRig::new(s);
    let (mut y_fe, mut y_l, mut wire) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..=steps {
        let t = k as f64 * h;
        y_fe.push(fe.output().0);
        wire.push(fe.wire());
        y_l.push(lumped.output().0);
        let u =
            120.0 + amplitude * smoothstep(t, ramp) * (2.0 * std::f64::consts::PI * f * t).sin();
        fe.advance(u);
        lumped.advance(u);
    }
    // Degrees in (−180°, 180°].
    let deg = |p: f64| {
        let d = p.to_degrees() % 360.0;
        if d > 180.0 {
            d - 360.0
        } else if d <= -180.0 {
            d + 360.0
        } else {
            d
        }
    };
    let (r_fe, p_fe) = harmonic(&y_fe, h, f, n);
    let (r_l, p_l) = harmonic(&y_l, h, f, n);
    let (r_w, p_w) = harmonic(&wire, h, f, n);
    [
        (r_fe / amplitude, deg(p_fe)),
        (r_l / amplitude, deg(p_l)),
        (r_fe / r_w, deg(p_fe - p_w)),
    ]
}

/// Experiment 2. Data: y/u of FE and lumped at rest at mid-span, 0.5–20 Hz, A = 5 N (the
/// droppers stay taut, contact is kept). Reference: at 0.5 Hz the two agree (the quasi-static
/// limit of experiment 1): 10 % in gain, 10° in phase. Above, the FE wire is no massless
/// spring: a tensioned wire loaded at a point resists motion at least like its wave impedance
/// iω·2√(Tρ) (the line's finite, lightly damped spans add standing-wave resonances on top), so
/// at 5–20 Hz |λ/uplift| is asserted above half of ω·2√(Tρ) and above 3·k(s0): the contact
/// point is dynamically several times stiffer than the static k the design uses.
#[test]
fn frequency_response_fe_against_lumped_at_mid_span() {
    let s = at_rest(150.0, 1.0);
    let p = params(&s).expect("params");
    let (t_cw, rho) = (p.contact_wire.tension, p.contact_wire.mass_per_length);
    let z_wave = 2.0 * (t_cw * rho).sqrt();
    let k0 = line(&s).expect("line").stiffness.stiffness(150.0);
    let freqs = [0.5, 1.0, 2.0, 5.0, 10.0, 20.0];
    let model = catenary_fe::CatenaryModel::build(&p).expect("model");
    let linear = catenary_fe::receptance::point_dynamic_stiffness(&model, 150.0, 120.0, &freqs)
        .expect("receptance");
    println!(
        "f Hz | FE |y/u| ∠° | lumped |y/u| ∠° | FE λ/uplift N/m ∠° | linearised N/m ∠° | ω·2√(Tρ) N/m"
    );
    for (&f, d) in freqs.iter().zip(&linear) {
        let [fe, lumped, wire] = frequency_point(&s, f, 5.0);
        let wave = 2.0 * std::f64::consts::PI * f * z_wave;
        println!(
            "{f:5.1} | {:.3} {:7.1} | {:.3} {:7.1} | {:8.0} {:6.1} | {:8.0} {:6.1} | {wave:6.0}",
            fe.0,
            fe.1,
            lumped.0,
            lumped.1,
            wire.0,
            wire.1,
            d.norm(),
            d.arg().to_degrees()
        );
        // The linearised dynamic stiffness (catenary_fe::receptance, frequency domain) is the
        // time integration's λ/uplift where |D| is smooth in f: 0.5, 10 and 20 Hz, 12 % and 5°
        // (measured 0.1 %, 6 %, 10 %; HHT's numerical damping grows with f). At 1–5 Hz |D|
        // swings 100× between standing-wave resonances 0.1 Hz apart, and a 3 s sine fit of a
        // lightly damped line is not yet in steady state there.
        if [0.5, 10.0, 20.0].contains(&f) {
            assert!(
                (wire.0 / d.norm() - 1.0).abs() < 0.12,
                "{f} Hz: {wire:?} vs {d}"
            );
            assert!(
                (wire.1 - d.arg().to_degrees()).abs() < 5.0,
                "{f} Hz: {wire:?} vs {d}"
            );
        }
        if f == 0.5 {
            assert!((fe.0 / lumped.0 - 1.0).abs() < 0.1, "{fe:?} {lumped:?}");
            assert!((fe.1 - lumped.1).abs() < 10.0, "{fe:?} {lumped:?}");
        }
        if f >= 5.0 {
            assert!(
                wire.0 > 0.5 * wave && wire.0 > 3.0 * k0,
                "{f} Hz: {wire:?} vs {wave}"
            );
        }
    }
}

/// The designed loop, written out as the engine steps it (orchestrator/src/engine.rs): the
/// observer of form "paper" (RK4, one substep, y and k linear over the step, u_k−1 held) and
/// u_k = −K·[ẑ_k; w_k] with the trapezoidal integrator. Gains: `orchestrator design` of the
/// scenario (printed to 7 digits; the lumped reference runs check they are the design's).
struct Gains {
    k_min: f64,
    k_max: f64,
    k: [f64; 5],
    l: [[f64; 4]; 2],
}

/// `orchestrator design` of the FE scenario at rest at s = 150 m (polytope k(150) ± 5 %).
const AT_REST_150: Gains = Gains {
    k_min: 2053.9647454504507,
    k_max: 2270.1734858914547,
    k: [1.828711e4, 7.076692e2, 2.411142e4, 7.501439e2, -2.404105e2],
    l: [
        [2.557646e-2, 8.319314e-1, 3.001359e-2, 2.186372e-1],
        [2.826874e-2, 9.195039e-1, 3.317294e-2, 2.416519e-1],
    ],
};

/// `orchestrator design scenarios/fe-en50318-300kmh.toml`.
const SHIPPED_300: Gains = Gains {
    k_min: 1931.430269024602,
    k_max: 4327.385724446379,
    k: [2.061460e4, 8.093444e2, 2.603731e4, 7.501439e2, -2.295103e2],
    l: [
        [2.731487e-2, 8.918724e-1, 3.191803e-2, 2.295912e-1],
        [6.119920e-2, 1.998247e0, 7.151262e-2, 5.144010e-1],
    ],
};

/// One loop run: per step (t, y, u, z, ẑ).
struct LoopRun {
    y: Vec<f64>,
    u: Vec<f64>,
    z: Vec<[f64; 4]>,
    zhat: Vec<[f64; 4]>,
}

/// Runs `steps` steps of the loop (or, `passive`, the observer alone with u ≡ F_s) from the
/// estimate ẑ_0 = the plant's true state and the integrator at the value that makes u_0 = F_s;
/// `kick(k)` is added to u_k (a disturbance).
fn run_loop(
    s: &Scenario,
    rig: &mut dyn Rig,
    g: &Gains,
    steps: u64,
    passive: bool,
    kick: impl Fn(u64) -> f64,
) -> LoopRun {
    use nalgebra::Vector4;
    let pan = crate::Pantograph::from_config(&s.pantograph);
    let poly = crate::Polytope::new(g.k_min, g.k_max);
    let (h, target) = (s.simulation.step, s.controller.target_force);
    let (y0, k0, z0) = rig.output();
    let mut zhat = Vector4::from(z0);
    let kz = |z: &Vector4<f64>| (0..4).map(|i| g.k[i] * z[i]).sum::<f64>();
    let mut w = -(target + kz(&zhat)) / g.k[4];
    let (mut y_prev, mut k_prev, mut u_prev) = (y0, k0, target);
    let mut run = LoopRun {
        y: Vec::new(),
        u: Vec::new(),
        z: Vec::new(),
        zhat: Vec::new(),
    };
    for k in 0..=steps {
        let (y, ks, z) = rig.output();
        if k > 0 {
            let f = |tau: f64, z: &Vector4<f64>| {
                let a = tau / h;
                let (yy, kk) = (y_prev + a * (y - y_prev), k_prev + a * (ks - k_prev));
                let (m1, m2) = poly.weights(kk);
                let l = Vector4::from_fn(|i, _| m1 * g.l[0][i] + m2 * g.l[1][i]);
                pan.derivative(z, kk, u_prev) + l * (yy - kk * z[0])
            };
            zhat = crate::integrator::rk4_step(f, 0.0, &zhat, h);
            w += h * (target - 0.5 * (y_prev + y));
        }
        let u = if passive {
            target
        } else {
            -kz(&zhat) - g.k[4] * w
        } + kick(k);
        run.y.push(y);
        run.u.push(u);
        run.z.push(z);
        run.zhat.push(zhat.into());
        if k < steps {
            rig.advance(u);
        }
        (y_prev, k_prev, u_prev) = (y, ks, u);
    }
    run
}

/// Largest |v − c| over samples [a, b).
fn peak(v: &[f64], c: f64, a: usize, b: usize) -> f64 {
    v[a..b].iter().map(|x| (x - c).abs()).fold(0.0, f64::max)
}

/// Experiment 3. Data: the designed loop (gains of the scenario at rest at s = 150 m) from its
/// exact equilibrium, kicked by 0.1 N on u for 10 ms; peaks of |y − F_s| per window.
/// Reference: the lumped plant on the same k, whose loop the LMIs place at Re λ ≤ −α = −10/s:
/// from [0.5, 1) s to [1.5, 2) s its peak must fall by more than e^−5 (half the guaranteed
/// rate, the observer's modes included). The FE loop is asserted to grow by more than e^2 from
/// [50, 100) ms to [150, 200) ms while still in contact (linear): at rest, with no moving
/// load at all, the loop the design proves stable on the lumped model is unstable on the FE
/// catenary (measured: ≈ 29/s at ≈ 15 Hz; contact is lost after ≈ 0.35 s).
#[test]
fn the_designed_loop_at_rest_is_unstable_on_the_fe_catenary() {
    let s = at_rest(150.0, 2.0);
    let kick = |k: u64| if k < 10 { 0.1 } else { 0.0 };
    let fe = run_loop(&s, &mut FeRig::new(&s), &AT_REST_150, 2000, false, kick);
    let lumped = run_loop(&s, &mut LumpedRig::new(&s), &AT_REST_150, 2000, false, kick);
    let growth = |r: &LoopRun, w1: usize, w2: usize, n: usize| {
        let (p1, p2) = (peak(&r.y, 120.0, w1, w1 + n), peak(&r.y, 120.0, w2, w2 + n));
        (p1, p2, (p2 / p1).ln() / ((w2 - w1) as f64 * 1e-3))
    };
    let fe_rate = growth(&fe, 50, 150, 50);
    let lumped_rate = growth(&lumped, 500, 1500, 500);
    let env: Vec<String> = (0..8)
        .map(|j| format!("{:.2e}", peak(&fe.y, 120.0, j * 50, j * 50 + 50)))
        .collect();
    // Frequency of the FE growth: mean spacing of the upward crossings of F_s in [50, 250) ms.
    let ups: Vec<usize> = (51..250)
        .filter(|&i| fe.y[i - 1] < 120.0 && fe.y[i] >= 120.0)
        .collect();
    let period = (ups[ups.len() - 1] - ups[0]) as f64 * 1e-3 / (ups.len() - 1) as f64;
    println!(
        "FE |y-Fs| per 50 ms: {}; growth (peak1, peak2, 1/s): FE {fe_rate:.3?} at {:.2} Hz, \
         lumped {lumped_rate:.3?}; max |u-Fs| FE {:.1} N, lumped {:.3} N",
        env.join(" "),
        1.0 / period,
        peak(&fe.u, 120.0, 0, 2001),
        peak(&lumped.u, 120.0, 0, 2001)
    );
    // Diagnostic only (not a parameter change): the same loop with a 10× stiffer penalty
    // contact, to see whether the growing mode is the head on the contact spring.
    let mut stiff = s.clone();
    stiff.catenary.fe_data = s.catenary.fe_data.as_ref().map(|t| {
        t.replace(
            "contact_stiffness = 50000.0",
            "contact_stiffness = 500000.0",
        )
    });
    assert_ne!(stiff.catenary.fe_data, s.catenary.fe_data);
    let fe_stiff = run_loop(
        &stiff,
        &mut FeRig::new(&stiff),
        &AT_REST_150,
        300,
        false,
        kick,
    );
    println!(
        "k_c x10: growth (peak1, peak2, 1/s) {:.3?}",
        growth(&fe_stiff, 50, 150, 50)
    );
    assert!(lumped_rate.2 < -5.0, "lumped {lumped_rate:?}");
    assert!(fe_rate.2 * 0.1 > 2.0, "FE {fe_rate:?}");
    assert!(
        fe.y[..200].iter().all(|&y| y > 0.0),
        "in contact over the windows"
    );
}

/// RMS of a − b over samples [from, ..).
fn rms_diff(a: &[f64], b: &[f64], from: usize) -> f64 {
    let n = (a.len() - from) as f64;
    (a[from..]
        .iter()
        .zip(&b[from..])
        .map(|(x, y)| (x - y).powi(2))
        .sum::<f64>()
        / n)
        .sqrt()
}

/// Experiment 4. Data: the shipped 300 km/h scenario, passive (u ≡ F_s), the observer run
/// open-loop on the plant's y and k from the true state; RMS over EN 50318's window
/// (t ≥ 2.16 s) of the estimation errors of x1 and ẋ1, of the innovation y − k·x̂1, against
/// the RMS of the true x1 − x̄1, ẋ1 and of y − F_s. Reference: on the lumped plant on the same
/// k(s) (the observer's own model) the errors are < 1e-4 of the signal (measured 1e-5: the
/// observer interpolates the sampled y and k, the plant evaluates k(s(t)) per stage). On the FE
/// plant the estimate stays bounded (innovation RMS below that of y − F_s) but does not track
/// x1: the FE x1 is the wire's true uplift at the contact point (experiment 1 checks the
/// identity), and in motion that is not λ/k(s), the output equation the observer relies on:
/// RMS(x1 − y/k) is asserted above RMS(x1 − x̄1) (measured 3.7×, mostly a 23 mm bias: mean
/// uplift 65.6 mm against mean y/k 42.7 mm, the moving-load amplification of a wire at
/// v/c = 83/122 ≈ 0.68 of its wave speed).
#[test]
fn the_observer_stays_bounded_on_the_moving_fe_line_where_y_is_not_k_x1() {
    let s = scenario(3.6);
    let steps = 3600u64;
    let from = 2160;
    for (name, rig) in [
        ("FE", &mut FeRig::new(&s) as &mut dyn Rig),
        ("lumped", &mut LumpedRig::new(&s)),
    ] {
        let r = run_loop(&s, rig, &SHIPPED_300, steps, true, |_| 0.0);
        let col = |v: &[[f64; 4]], i: usize| v.iter().map(|z| z[i]).collect::<Vec<_>>();
        let (x1, x1h) = (col(&r.z, 0), col(&r.zhat, 0));
        let (v1, v1h) = (col(&r.z, 1), col(&r.zhat, 1));
        let mean = tail_mean(&x1, x1.len() - from);
        let ks: Vec<f64> = (0..=steps)
            .map(|k| {
                line(&s)
                    .expect("line")
                    .stiffness
                    .stiffness(60.0 + 300.0 / 3.6 * k as f64 * 1e-3)
            })
            .collect();
        let predicted: Vec<f64> = ks.iter().zip(&x1h).map(|(k, x)| k * x).collect();
        let zero = vec![0.0; x1.len()];
        let quasi: Vec<f64> = r.y.iter().zip(&ks).map(|(y, k)| y / k).collect();
        let bias = tail_mean(&x1, x1.len() - from) - tail_mean(&x1h, x1.len() - from);
        println!(
            "{name}: mean x1 {:.2} mm, mean y/k {:.2} mm, mean x1 - x1hat {:.2} mm; \
             RMS(x1 - y/k) / RMS x1 {:.4}; RMS(x1hat - y/k) / RMS x1 {:.4}",
            mean * 1e3,
            tail_mean(&quasi, x1.len() - from) * 1e3,
            bias * 1e3,
            rms_diff(&x1, &quasi, from) / rms_diff(&x1, &vec![mean; x1.len()], from),
            rms_diff(&x1h, &quasi, from) / rms_diff(&x1, &vec![mean; x1.len()], from)
        );
        let x1_rms = rms_diff(&x1, &vec![mean; x1.len()], from);
        let rel = [
            rms_diff(&x1, &x1h, from) / x1_rms,
            rms_diff(&v1, &v1h, from) / rms_diff(&v1, &zero, from),
            rms_diff(&r.y, &predicted, from) / rms_diff(&r.y, &vec![120.0; x1.len()], from),
        ];
        println!(
            "{name}: RMS error / RMS signal: x1 {:.4}, x1dot {:.4}, innovation {:.4} \
             (x1 RMS {:.2} mm, y - Fs RMS {:.1} N)",
            rel[0],
            rel[1],
            rel[2],
            x1_rms * 1e3,
            rms_diff(&r.y, &vec![120.0; x1.len()], from)
        );
        if name == "FE" {
            // Bounded: the innovation stays below the force's own variation.
            assert!(rel[2] < 1.0, "{name}: {rel:?}");
            // The finding: in motion the wire's uplift at the contact point is not λ/k(s).
            assert!(rms_diff(&x1, &quasi, from) > x1_rms, "{name}");
        } else {
            assert!(rel.iter().all(|&e| e < 1e-4), "{name}: {rel:?}");
        }
    }
}

/// Data: every shipped scenario on the finite-element line. Reference: EN 50318's window, the
/// catenary file's `evaluated_spans` (the middle spans 5–6 of the reference line): the run ends
/// where the last evaluated span ends and the statistics start where the first one starts, at
/// the scenario's own speed (a scenario copied to another speed must have its duration and
/// `evaluate_from` recomputed). Tolerance: the travel of one step.
#[test]
fn every_shipped_fe_scenario_ends_with_the_evaluated_spans_and_evaluates_only_them() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios");
    let mut checked = 0;
    for entry in std::fs::read_dir(&dir).expect("scenarios") {
        let path = entry.expect("entry").path();
        if path.extension().and_then(|e| e.to_str()) != Some("toml") {
            continue;
        }
        let s = Scenario::load(&path).expect("shipped scenario loads");
        if s.catenary.model != protocol::scenario::CatenaryModel::FiniteElement {
            continue;
        }
        let p = params(&s).expect("params");
        let g = &p.geometry;
        let [first, last] = [g.evaluated_spans[0], g.evaluated_spans[1]];
        let (from, to) = (
            (first - 1) as f64 * g.span_length,
            last as f64 * g.span_length,
        );
        let motion = crate::build::motion(&s).expect("motion");
        let h = s.simulation.step;
        let tol = motion.speed(s.simulation.duration) * h;
        let end = motion.position(s.simulation.duration);
        let start = motion.position(s.simulation.evaluate_from);
        assert!(
            (end - to).abs() <= tol && (start - from).abs() <= tol,
            "{}: runs to s = {end} m and evaluates from s = {start} m; EN 50318's window is \
             {from}–{to} m",
            path.display()
        );
        checked += 1;
    }
    assert!(checked >= 4, "{checked} FE scenarios");
}
