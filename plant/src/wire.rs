//! The plant as a Zenoh participant: the same `Plant` the in-process engine steps, fed by the
//! controller's messages. Per step k: publish the outputs at t_k, wait for u_k, advance.

use protocol::wire::{self, keys, pb, Role};
use protocol::CoSimulation;
use runtime::{expect_step, Link, RuntimeError, ZenohArgs};

use crate::Plant;

/// Joins a run as the plant and steps it to the end.
pub fn run(args: &ZenohArgs) -> Result<(), RuntimeError> {
    let mut link = Link::open(args, Role::Plant)?;
    link.announce()?;
    let inst = link.instantiation()?;
    let scenario = &inst.scenario;
    let mut plant = Plant::new(scenario)?;
    plant.initialize()?;
    let run = link.run_id().to_string();
    let (input, output) = (
        keys::output(&run, Role::Controller),
        keys::output(&run, Role::Plant),
    );
    link.subscribe(&input)?;
    link.ready(&[Role::Observer, Role::Controller, Role::Orchestrator])?;
    link.wait_start()?;
    link.declare_token(&keys::started(&run))?;
    let (n, h) = (scenario.steps(), scenario.simulation.step);
    for k in 0..=n {
        link.step_reached(k);
        let o = plant.outputs();
        let message = pb::PlantOutput {
            step: k,
            t: k as f64 * h,
            position: o.position,
            stiffness: o.stiffness,
            force: o.force,
            state: o.state.to_vec(),
        };
        link.put(&output, wire::encode(&message))?;
        if k == n {
            break;
        }
        let bytes = link.next(&input, "the controller's u_k")?;
        let c: pb::ControllerOutput = expect_step(
            &bytes,
            Role::Controller,
            &input,
            k,
            |m: &pb::ControllerOutput| m.step,
        )?;
        plant.set_inputs(&c.actuation);
        if let Err(e) = plant.do_step(k) {
            link.report_failure(k, &e.to_string());
            return Err(e.into());
        }
    }
    link.wait_terminate()?;
    plant.terminate()?;
    link.close();
    Ok(())
}
