//! The controller as a Zenoh participant. Per step k: wait for ẑ_k and y_k, publish u_k, commit.

use protocol::schedule;
use protocol::wire::{self, keys, pb, Role};
use protocol::{CoSimulation, Snapshot};
use runtime::{Link, RuntimeError, ZenohArgs};

use crate::Controller;

/// Joins a run as the controller and steps it to the end.
pub fn run(args: &ZenohArgs) -> Result<(), RuntimeError> {
    let mut link = Link::open(args, Role::Controller)?;
    link.announce()?;
    let inst = link.instantiation()?;
    let scenario = &inst.scenario;
    let mut controller = Controller::new(scenario, inst.controller);
    controller.initialize()?;
    if let Some(r) = &inst.resume {
        if let Err(e) = controller.set_state(&r.state) {
            return Err(link.refuse(&e.to_string()));
        }
    }
    let run = link.run_id().to_string();
    let stage = schedule::stage(Role::Controller).ok_or(RuntimeError::Refused {
        role: "controller",
        reason: "the schedule has no controller stage".into(),
    })?;
    let observer_key = keys::output(&run, Role::Observer);
    let plant_key = keys::output(&run, Role::Plant);
    let output = keys::output(&run, Role::Controller);
    for from in schedule::inputs_of(Role::Controller) {
        link.subscribe(&keys::output(&run, from))?;
    }
    link.ready(stage.consumers)?;
    link.wait_start()?;
    let (n, h) = (scenario.steps(), scenario.simulation.step);
    let (force_sensor, sensors) = (scenario.force_sensor_index(), scenario.sensor_list().len());
    for k in inst.start_step()..=n {
        link.step_reached(k);
        // The schedule's needs, both of step k: ẑ_k, y_k.
        let e: pb::ObserverOutput = link.next_step(
            &observer_key,
            "the observer's zhat_k",
            k,
            |m: &pb::ObserverOutput| m.step,
        )?;
        let p: pb::PlantOutput =
            link.next_step(&plant_key, "the plant's y_k", k, |m: &pb::PlantOutput| {
                m.step
            })?;
        let estimate: [f64; 4] = e.estimate.as_slice().try_into().map_err(|_| {
            RuntimeError::Wire(protocol::wire::WireError::Invalid {
                message: "ObserverOutput",
                reason: format!("{} estimate values, expected 4", e.estimate.len()),
            })
        })?;
        let plant = wire::plant_output(&p, sensors)?;
        controller.set_inputs(&schedule::controller_input(&plant, estimate, force_sensor));
        let o = controller.outputs();
        let message = pb::ControllerOutput {
            step: k,
            t: k as f64 * h,
            actuation: o.actuation,
            integral: o.integral,
        };
        link.put(&output, wire::encode(&message))?;
        if k == n {
            break;
        }
        if wire::is_checkpoint(inst.checkpoint_every, k, n) {
            link.publish_checkpoint(k, &controller.get_state())?;
        }
        if let Err(e) = controller.do_step(k) {
            link.report_failure(k, &e.to_string());
            return Err(e.into());
        }
    }
    link.wait_terminate()?;
    controller.terminate()?;
    link.close();
    Ok(())
}
