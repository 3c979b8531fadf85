//! The plant as a Zenoh participant: an FMI co-simulation unit (the native [`PlantUnit`],
//! whose steps are the in-process engine's `Plant` steps, or an external FMU) in the runtime's
//! host (`runtime::host::step_to_end`). Per step k: publish the outputs at t_k, wait for u_k
//! (the schedule's need before the plant's step), advance.
//!
//! A run that checkpoints or resumes hosts the native [`Plant`] itself instead of its FMI unit:
//! the host needs the complete state, and [`FmiUnit`] has no get/set state (the native plant's
//! [`Snapshot`] has). Both step the same `Plant` code, so the outputs are the same bits.

use std::path::PathBuf;

use protocol::wire::{self, pb, Role};
use protocol::{CoSimulation, Scenario, Snapshot};
use runtime::host::{Fault, HostedUnit, Received};
use runtime::{Link, RuntimeError, ZenohArgs};

use crate::fmi::{FmiUnit, PlantUnit};
use crate::{Plant, PlantError};

/// The unit's variables the host reads each step, in the order of the output message:
/// position, stiffness, force, state.
pub const OUTPUT_NAMES: [&str; 7] = ["s", "k", "y", "x1", "x1dot", "x2", "x2dot"];
/// The unit's actuator-force input.
pub const INPUT_NAME: &str = "u";

/// Which plant the participant hosts.
#[derive(Debug, Clone, Default)]
pub enum Hosted {
    /// The native plant of the run's scenario.
    #[default]
    Native,
    /// A co-simulation FMU; variables mapped by name (defaults [`INPUT_NAME`], [`OUTPUT_NAMES`]).
    Fmu {
        path: PathBuf,
        input: String,
        outputs: Box<[String; 7]>,
    },
}

impl Hosted {
    pub fn fmu(path: PathBuf) -> Hosted {
        Hosted::Fmu {
            path,
            input: INPUT_NAME.to_string(),
            outputs: Box::new(OUTPUT_NAMES.map(str::to_string)),
        }
    }
}

/// Value references of the mapped variables, looked up once before stepping.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Bindings {
    pub input: u32,
    pub outputs: [u32; 7],
}

impl Bindings {
    pub fn of(
        unit: &dyn FmiUnit,
        input: &str,
        outputs: &[String; 7],
        source: &std::path::Path,
    ) -> Result<Bindings, PlantError> {
        let find = |name: &str, needed: &'static str| {
            unit.reference(name)
                .ok_or_else(|| PlantError::MissingVariable {
                    path: source.to_path_buf(),
                    name: name.to_string(),
                    needed,
                })
        };
        let mut refs = [0; 7];
        for (r, name) in refs.iter_mut().zip(outputs) {
            *r = find(name, "a plant output")?;
        }
        Ok(Bindings {
            input: find(input, "the actuator-force input")?,
            outputs: refs,
        })
    }
}

/// The native plant of a run's scenario, with its bindings.
pub fn native(scenario: &Scenario) -> Result<(Box<dyn FmiUnit>, Bindings), PlantError> {
    let unit = PlantUnit::new(scenario.clone())?;
    let names = OUTPUT_NAMES.map(str::to_string);
    let b = Bindings::of(&unit, INPUT_NAME, &names, std::path::Path::new("plant"))?;
    Ok((Box::new(unit), b))
}

/// An FMU loaded and instantiated, with its bindings (before joining a run, so a bad FMU is
/// refused at once).
pub fn load_fmu(
    path: &std::path::Path,
    input: &str,
    outputs: &[String; 7],
) -> Result<(Box<dyn FmiUnit>, Bindings), PlantError> {
    let unit = crate::fmi::external::ExternalFmu::load(path)?;
    let b = Bindings::of(&unit, input, outputs, path)?;
    Ok((Box::new(unit), b))
}

/// A unit's error as the participant reports it: the native plant's step errors keep their
/// own type (and text); the rest are a refusal before stepping or a failure at step k.
fn runtime_error(e: PlantError, step: Option<u64>) -> RuntimeError {
    match (e, step) {
        (PlantError::Step(e), _) => RuntimeError::Step(e),
        (e, Some(step)) => RuntimeError::Failure {
            role: Role::Plant,
            step,
            message: e.to_string(),
        },
        (e, None) => RuntimeError::Refused {
            role: Role::Plant,
            reason: e.to_string(),
        },
    }
}

/// A unit that cannot start after the Instantiate: the orchestrator is told why (a Ready
/// carrying the reason, which it reports by name), and the participant exits with the error.
fn refusal(link: &mut Link, e: PlantError) -> RuntimeError {
    let _ = link.refuse(&e.to_string());
    runtime_error(e, None)
}

/// What the host steps: an FMI unit through its bindings, or the native plant directly.
enum Stepped {
    Fmi(Box<dyn FmiUnit>, Bindings),
    Native(Box<Plant>),
}

impl Stepped {
    /// The outputs at the current communication point, in [`OUTPUT_NAMES`] order, and the
    /// native plant's sensor readings and actuator force (none from an FMU).
    fn outputs(&mut self, o: &mut [f64; 7]) -> Result<(Vec<f64>, Option<f64>), PlantError> {
        match self {
            Stepped::Fmi(unit, b) => unit.get_float64(&b.outputs, o).map(|()| (Vec::new(), None)),
            Stepped::Native(plant) => {
                let p = plant.outputs();
                let [x1, x1dot, x2, x2dot] = p.state;
                *o = [p.position, p.stiffness, p.force, x1, x1dot, x2, x2dot];
                Ok((p.readings.as_slice().to_vec(), p.actuator_force))
            }
        }
    }

    /// u_k held over [t_k, t_k+1), then the step from communication point k.
    fn step(&mut self, k: u64, t: f64, h: f64, u: f64) -> Result<(), PlantError> {
        match self {
            Stepped::Fmi(unit, b) => unit
                .set_float64(&[b.input], &[u])
                .and_then(|()| unit.do_step(t, h)),
            Stepped::Native(plant) => {
                plant.set_inputs(&u);
                Ok(plant.do_step(k)?)
            }
        }
    }

    fn terminate(&mut self) -> Result<(), PlantError> {
        match self {
            Stepped::Fmi(unit, _) => unit.terminate(),
            Stepped::Native(plant) => Ok(plant.terminate()?),
        }
    }
}

/// The native plant of a checkpointing or resumed run, in step mode at the run's first step.
fn native_stateful(inst: &wire::Instantiation) -> Result<Box<Plant>, protocol::StepError> {
    let mut plant = Plant::new(&inst.scenario)?;
    plant.initialize()?;
    if let Some(r) = &inst.resume {
        plant.set_state(&r.state)?;
    }
    Ok(Box::new(plant))
}

/// Joins a run as the native plant and steps it to the end.
pub fn run(args: &ZenohArgs) -> Result<(), RuntimeError> {
    run_hosting(args, &Hosted::Native)
}

/// Joins a run hosting `hosted` and steps it to the end.
pub fn run_hosting(args: &ZenohArgs, hosted: &Hosted) -> Result<(), RuntimeError> {
    let loaded = match hosted {
        Hosted::Native => None,
        Hosted::Fmu {
            path,
            input,
            outputs,
        } => Some(load_fmu(path, input, outputs).map_err(|e| runtime_error(e, None))?),
    };
    let mut link = Link::open(args, Role::Plant)?;
    link.announce()?;
    let inst = link.instantiation()?;
    let scenario = &inst.scenario;
    let (n, h) = (scenario.steps(), scenario.simulation.step);
    let stateful = inst.checkpoint_every != 0 || inst.resume.is_some();
    // The sensors and the actuator are the native plant's; an FMU has only y and the state.
    let instrumented = scenario.actuator.is_some() || scenario.sensors.is_some();
    let external = loaded.is_some() || scenario.plant.is_some();
    if stateful && external {
        return Err(link.refuse(
            "checkpoint and resume need the native plant: an FMU's state cannot be taken here",
        ));
    }
    if instrumented && external {
        return Err(link.refuse(
            "[actuator] and [sensors] need the native plant: a hosted FMU outputs only y and the state",
        ));
    }
    let unit = if stateful || instrumented {
        Stepped::Native(native_stateful(&inst).map_err(|e| link.refuse(&e.to_string()))?)
    } else {
        // `--fmu` wins over the scenario's `plant.fmu`.
        let (mut unit, b) = match (loaded, &scenario.plant) {
            (Some(loaded), _) => Ok(loaded),
            (None, Some(p)) => load_fmu(
                std::path::Path::new(&p.fmu),
                INPUT_NAME,
                &OUTPUT_NAMES.map(str::to_string),
            ),
            (None, None) => native(scenario),
        }
        .map_err(|e| refusal(&mut link, e))?;
        unit.enter_initialization_mode(0.0, None)
            .and_then(|()| unit.exit_initialization_mode())
            .map_err(|e| refusal(&mut link, e))?;
        Stepped::Fmi(unit, b)
    };
    runtime::host::step_to_end(link, &inst, &mut PlantHost { unit, steps: n, h })
}

/// The hosted plant, the run's last step (which its terminate errors name) and the step size.
struct PlantHost {
    unit: Stepped,
    steps: u64,
    h: f64,
}

impl HostedUnit for PlantHost {
    fn output(&mut self, k: u64, t: f64, _received: &Received) -> Result<Vec<u8>, Fault> {
        let mut o = [0.0; 7];
        let (measurement, actuator_force) =
            self.unit.outputs(&mut o).map_err(|e| unit_fault(e, k))?;
        Ok(wire::encode(&pb::PlantOutput {
            step: k,
            t,
            position: o[0],
            stiffness: o[1],
            force: o[2],
            state: o[3..].to_vec(),
            measurement,
            actuator_force,
        }))
    }

    fn step(&mut self, k: u64, t: f64, received: &Received) -> Result<(), Fault> {
        let u = received.controller()?.actuation;
        self.unit
            .step(k, t, self.h, u)
            .map_err(|e| unit_fault(e, k))
    }

    fn checkpoint(&self) -> Option<Vec<f64>> {
        match &self.unit {
            Stepped::Native(plant) => Some(plant.get_state()),
            Stepped::Fmi(..) => None,
        }
    }

    fn terminate(&mut self) -> Result<(), RuntimeError> {
        self.unit
            .terminate()
            .map_err(|e| runtime_error(e, Some(self.steps)))
    }
}

/// A unit's failure at step k, reported to the run with the unit's own text.
fn unit_fault(e: PlantError, k: u64) -> Fault {
    Fault::Unit {
        message: e.to_string(),
        error: runtime_error(e, Some(k)),
    }
}
