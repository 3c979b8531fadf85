//! The controller as a Zenoh participant: its unit in the runtime's host
//! (`runtime::host::step_to_end`, which waits for what the schedule says the controller needs
//! at step k: ẑ_k and y_k), publishing u_k.

use protocol::schedule;
use protocol::wire::{self, pb, Role};
use protocol::CoSimulation;
use runtime::host::{Fault, NativeUnit, Received};
use runtime::{RuntimeError, ZenohArgs};

use crate::Controller;

/// The controller unit with what it reads from the plant's message.
struct Hosted {
    controller: Controller,
    force_sensor: Option<usize>,
    sensors: usize,
}

impl NativeUnit for Hosted {
    type Unit = Controller;

    fn unit(&self) -> &Controller {
        &self.controller
    }

    fn unit_mut(&mut self) -> &mut Controller {
        &mut self.controller
    }

    fn output(&mut self, k: u64, t: f64, received: &Received) -> Result<Vec<u8>, Fault> {
        let e = received.observer()?;
        let estimate: [f64; 4] =
            e.estimate
                .as_slice()
                .try_into()
                .map_err(|_| wire::WireError::Invalid {
                    message: "ObserverOutput",
                    reason: format!("{} estimate values, expected 4", e.estimate.len()),
                })?;
        let plant = wire::plant_output(received.plant()?, self.sensors)?;
        self.controller.set_inputs(&schedule::controller_input(
            &plant,
            estimate,
            self.force_sensor,
        ));
        let o = self.controller.outputs();
        Ok(wire::encode(&pb::ControllerOutput {
            step: k,
            t,
            actuation: o.actuation,
            integral: o.integral,
        }))
    }
}

/// Joins a run as the controller and steps it to the end.
pub fn run(args: &ZenohArgs) -> Result<(), RuntimeError> {
    let (link, inst, controller) = runtime::host::join(args, Role::Controller, |inst| {
        Controller::new(&inst.scenario, inst.controller)
    })?;
    let mut hosted = Hosted {
        controller,
        force_sensor: inst.scenario.force_sensor_index(),
        sensors: inst.scenario.sensor_list().len(),
    };
    runtime::host::step_to_end(link, &inst, &mut hosted)
}
