//! The observer as a Zenoh participant: its unit in the runtime's host
//! (`runtime::host::step_to_end`, which waits for what the schedule says the observer needs at
//! step k: y_k and, once the run has published one, u_k−1). A resumed run starts at the
//! checkpoint's step K with the checkpoint's u_K−1 (the controller starts at K too and never
//! sends it).

use plant_model::Polytope;
use protocol::schedule;
use protocol::wire::{self, pb, Role};
use protocol::CoSimulation;
use runtime::host::{Fault, NativeUnit, Received};
use runtime::{RuntimeError, ZenohArgs};

use crate::Observer;

/// The observer unit with what it reads from the plant's message.
struct Hosted {
    observer: Observer,
    force_sensor: Option<usize>,
    sensors: usize,
}

impl NativeUnit for Hosted {
    type Unit = Observer;

    fn unit(&self) -> &Observer {
        &self.observer
    }

    fn unit_mut(&mut self) -> &mut Observer {
        &mut self.observer
    }

    fn output(&mut self, k: u64, t: f64, received: &Received) -> Result<Vec<u8>, Fault> {
        let previous_actuation = match (&received.controller, k) {
            (Some(c), _) => c.actuation,
            (None, 0) => 0.0,
            // A resumed run: the checkpoint's u_K-1.
            (None, _) => self.observer.previous_actuation(),
        };
        let plant = wire::plant_output(received.plant()?, self.sensors)?;
        self.observer.set_inputs(&schedule::observer_input(
            &plant,
            previous_actuation,
            self.force_sensor,
        ));
        Ok(wire::encode(&pb::ObserverOutput {
            step: k,
            t,
            estimate: self.observer.outputs().to_vec(),
        }))
    }
}

/// Joins a run as the observer and steps it to the end.
pub fn run(args: &ZenohArgs) -> Result<(), RuntimeError> {
    let (link, inst, observer) = runtime::host::join(args, Role::Observer, |inst| {
        let polytope = Polytope::new(inst.k_min, inst.k_max);
        Observer::new(
            &inst.scenario,
            polytope,
            inst.observer,
            inst.observer_integration,
        )
    })?;
    let mut hosted = Hosted {
        observer,
        force_sensor: inst.scenario.force_sensor_index(),
        sensors: inst.scenario.sensor_list().len(),
    };
    runtime::host::step_to_end(link, &inst, &mut hosted)
}
