//! The in-process engine: plant, observer and controller stepped as one sampled-data loop.
//!
//! # Step semantics (the contract the distributed run reproduces bit for bit)
//!
//! Communication points t_k = t0 + k·h, k = 0..N with N = duration/h. At each k, in this order
//! (each arrow is a message in a distributed run; the needs, the order and the input assembly
//! are declared once in `protocol::schedule`, which the participant hosts follow too):
//!
//! 1. plant → s_k, k_k, y_k = k_k·x1(t_k)                           (`Plant::outputs`)
//! 2. observer ← (y_k, k_k, u_k−1); it completes [t_k−1, t_k] with u_k−1 held and (y, k)
//!    interpolated linearly between the samples → ẑ_k                  (`Observer::outputs`)
//! 3. controller ← (ẑ_k, y_k); w_k = w_k−1 + h·(y_d − (y_k−1 + y_k)/2),
//!    u_k = −K·[ẑ_k; w_k]                                            (`Controller::outputs`)
//! 4. the sample k is emitted (t_k, s_k, k_k, y_k, u_k, z_k, ẑ_k, w_k)
//! 5. if k = N, stop
//! 6. plant ← u_k, held on [t_k, t_k+1); every participant commits step k (`do_step(k)`): the
//!    plant integrates to t_k+1 with RK4 (`plant_substeps` per step, stiffness k(s(t)) at every
//!    stage), observer and controller store ẑ_k, w_k and the measurement of step k. The observer
//!    integrates each interval exactly (a matrix exponential of its frozen-stiffness ODE,
//!    `observer/src/lib.rs`), so a fast observer costs what a slow one does.
//!
//! At k = 0 the observer outputs its initial estimate and the controller w_0 = 0. Nothing at step
//! k uses a value of step k+1, and no participant runs ahead of the others.
//!
//! A checkpoint of step k (docs/CHECKPOINT.md) is taken between 4 and 6: every participant
//! has its step-k inputs and none has committed the step. A resumed engine starts at such a k.

use plant::{Plant, Polytope};
use protocol::schedule;
use protocol::wire::{pb, WireError};
use protocol::{CoSimulation, ControllerGains, ObserverGains, Scenario, Snapshot, StepError};

/// One row of a run: the values at communication point k.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    pub step: u64,
    pub t: f64,
    pub s: f64,
    pub k: f64,
    pub y: f64,
    pub u: f64,
    pub z: [f64; 4],
    pub zhat: [f64; 4],
    pub w: f64,
    /// The sensor readings (empty without `[sensors]`).
    pub readings: protocol::signals::Readings,
    /// The actuator's applied force (None: ideal actuator).
    pub actuator_force: Option<f64>,
}

impl Sample {
    /// The row of step k from the participants' three messages of that step, as a distributed
    /// run receives them and a recording holds them: the one row assembly outside the engine.
    pub fn from_messages(
        k: u64,
        h: f64,
        p: &pb::PlantOutput,
        o: &pb::ObserverOutput,
        c: &pb::ControllerOutput,
    ) -> Result<Sample, WireError> {
        let invalid =
            |message: &'static str, reason: String| WireError::Invalid { message, reason };
        let four = |v: &[f64], message: &'static str, what: &str| -> Result<[f64; 4], WireError> {
            v.try_into().map_err(|_| {
                invalid(
                    message,
                    format!("{what} at step {k}: {} values, expected 4", v.len()),
                )
            })
        };
        Ok(Sample {
            step: k,
            t: protocol::signals::time_of_step(0.0, h, k),
            s: p.position,
            k: p.stiffness,
            y: p.force,
            u: c.actuation,
            z: four(&p.state, "PlantOutput", "state")?,
            zhat: four(&o.estimate, "ObserverOutput", "estimate")?,
            w: c.integral,
            readings: protocol::signals::Readings::from_slice(&p.measurement).ok_or_else(|| {
                invalid(
                    "PlantOutput",
                    format!("{} measurements at step {k}", p.measurement.len()),
                )
            })?,
            actuator_force: p.actuator_force,
        })
    }
}

/// What the participants need from the design: the polytope and the gains.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gains {
    pub polytope: Polytope,
    pub controller: ControllerGains,
    pub observer: ObserverGains,
    /// How the observer integrates a step (exact for a new design; a recording's own).
    pub observer_integration: protocol::ObserverIntegration,
}

impl Gains {
    pub fn of(design: &design::Design) -> Gains {
        Gains {
            polytope: design.polytope,
            controller: design.controller.gains,
            observer: design.observer.gains,
            observer_integration: protocol::ObserverIntegration::Exact,
        }
    }
}

pub struct Engine {
    plant: Plant,
    observer: observer::Observer,
    controller: controller::Controller,
    steps: u64,
    h: f64,
    /// A passive pantograph: u held at this constant force instead of the controller's.
    passive: Option<f64>,
    /// The first communication point (0 unless resumed) and u of the one before it.
    start: u64,
    last_actuation: f64,
    /// Where the force sensor is among the readings (None: the true force is measured).
    force_sensor: Option<usize>,
}

/// The three participants' snapshots, in [`protocol::wire::Role::PARTICIPANTS`] order.
pub type States = [Vec<f64>; 3];

impl Engine {
    /// Instantiates and initialises the three participants.
    pub fn new(scenario: &Scenario, gains: &Gains) -> Result<Engine, StepError> {
        Engine::with_plant_of(scenario, scenario, gains)
    }

    /// The plant of `plant_scenario` in the loop of `scenario` (the observer's and controller's
    /// settings): how the sampled-loop certificate puts the design model in the loop.
    pub fn with_plant_of(
        plant_scenario: &Scenario,
        scenario: &Scenario,
        gains: &Gains,
    ) -> Result<Engine, StepError> {
        let mut plant = Plant::new(plant_scenario)?;
        let mut observer = observer::Observer::new(
            scenario,
            gains.polytope,
            gains.observer,
            gains.observer_integration,
        );
        let mut controller = controller::Controller::new(scenario, gains.controller);
        plant.initialize()?;
        observer.initialize()?;
        controller.initialize()?;
        Ok(Engine {
            plant,
            observer,
            controller,
            steps: scenario.steps(),
            h: scenario.simulation.step,
            passive: None,
            start: 0,
            last_actuation: 0.0,
            force_sensor: scenario.force_sensor_index(),
        })
    }

    /// Continues from a checkpoint of step `step`: each participant set to its snapshot, the
    /// held u_k−1 taken from the observer's (the input it was given at that step).
    pub fn resume_at(&mut self, step: u64, states: &States) -> Result<(), StepError> {
        let [plant, observer, controller] = states;
        self.plant.set_state(plant)?;
        self.observer.set_state(observer)?;
        self.controller.set_state(controller)?;
        self.start = step;
        self.last_actuation = self.observer.previous_actuation();
        Ok(())
    }

    /// Replaces the controller by a constant uplift `force` (a passive pantograph pressed up
    /// with its static force): the baseline the controller is compared with.
    pub fn passive(mut self, force: f64) -> Engine {
        self.passive = Some(force);
        self
    }

    /// Number of communication steps N (the run emits N + 1 samples).
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The three participants' snapshots at the current communication point.
    pub fn states(&self) -> States {
        [
            self.plant.get_state(),
            self.observer.get_state(),
            self.controller.get_state(),
        ]
    }

    /// One communication step from the snapshots of point `k` as a checkpoint takes them (its
    /// inputs exchanged) to those of point k + 1: the exact map the run executes, which the
    /// sampled-loop certificate differentiates.
    pub fn advance(&mut self, k: u64, states: &States) -> Result<States, StepError> {
        self.resume_at(k, states)?;
        let (_, actuation) = self.communicate(k, self.last_actuation);
        self.commit(k, actuation)?;
        self.communicate(k + 1, actuation);
        Ok(self.states())
    }

    /// The first step of a fresh run: the snapshots of point 1 as a checkpoint takes them.
    pub fn advance_from_start(&mut self) -> Result<States, StepError> {
        let (_, actuation) = self.communicate(self.start, self.last_actuation);
        self.commit(self.start, actuation)?;
        self.communicate(self.start + 1, actuation);
        Ok(self.states())
    }

    /// Communication point k: outputs exchanged in the schedule's order (plant, observer,
    /// controller); returns the sample and the actuation the plant will hold over the step.
    fn communicate(&mut self, k: u64, last_actuation: f64) -> (Sample, f64) {
        // The schedule's order (protocol::schedule::ORDER) and its input assembly.
        let out = self.plant.outputs();
        let fs = self.force_sensor;
        self.observer
            .set_inputs(&schedule::observer_input(&out, last_actuation, fs));
        let zhat = self.observer.outputs();
        self.controller
            .set_inputs(&schedule::controller_input(&out, zhat, fs));
        let mut ctrl = self.controller.outputs();
        if let Some(u) = self.passive {
            ctrl.actuation = u;
        }
        let sample = Sample {
            step: k,
            t: protocol::signals::time_of_step(0.0, self.h, k),
            s: out.position,
            k: out.stiffness,
            y: out.force,
            u: ctrl.actuation,
            z: out.state,
            zhat,
            w: ctrl.integral,
            readings: out.readings,
            actuator_force: out.actuator_force,
        };
        (sample, ctrl.actuation)
    }

    /// Steps every participant from point k to k + 1 with the plant holding `actuation`.
    fn commit(&mut self, k: u64, actuation: f64) -> Result<(), StepError> {
        self.plant.set_inputs(&actuation);
        self.plant.do_step(k)?;
        self.observer.do_step(k)?;
        self.controller.do_step(k)
    }

    /// Runs k = 0..=N, handing every sample to `on_sample`.
    pub fn run(&mut self, mut on_sample: impl FnMut(&Sample)) -> Result<(), StepError> {
        self.run_checkpointed(
            0,
            |sample| {
                on_sample(sample);
                std::ops::ControlFlow::Continue(())
            },
            |_, _| {},
        )
    }

    /// Runs from the first communication point to N; at every checkpoint of `every`
    /// (see [`protocol::wire::is_checkpoint`]) hands the step and the snapshots to `on_checkpoint`.
    /// A sample answered with `Break` ends the run there (the units are still terminated).
    pub fn run_checkpointed(
        &mut self,
        every: u64,
        mut on_sample: impl FnMut(&Sample) -> std::ops::ControlFlow<()>,
        mut on_checkpoint: impl FnMut(u64, States),
    ) -> Result<(), StepError> {
        let mut last_actuation = self.last_actuation;
        for k in self.start..=self.steps {
            let (sample, actuation) = self.communicate(k, last_actuation);
            if on_sample(&sample).is_break() || k == self.steps {
                break;
            }
            if protocol::wire::is_checkpoint(every, k, self.steps) {
                on_checkpoint(k, self.states());
            }
            self.commit(k, actuation)?;
            last_actuation = actuation;
        }
        self.plant.terminate()?;
        self.observer.terminate()?;
        self.controller.terminate()
    }
}
