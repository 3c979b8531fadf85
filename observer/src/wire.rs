//! The observer as a Zenoh participant. Per step k: wait for the plant's y_k (and, from k = 1,
//! the controller's u_k−1), publish ẑ_k, commit. A resumed run starts at the checkpoint's step
//! K with the checkpoint's u_K−1 (the controller starts at K too and never sends it).

use plant_model::Polytope;
use protocol::schedule;
use protocol::wire::{self, keys, pb, Role};
use protocol::{CoSimulation, Snapshot};
use runtime::{Link, RuntimeError, ZenohArgs};

use crate::Observer;

/// Joins a run as the observer and steps it to the end.
pub fn run(args: &ZenohArgs) -> Result<(), RuntimeError> {
    let mut link = Link::open(args, Role::Observer)?;
    link.announce()?;
    let inst = link.instantiation()?;
    let scenario = &inst.scenario;
    let polytope = Polytope::new(inst.k_min, inst.k_max);
    let mut observer = Observer::new(scenario, polytope, inst.observer, inst.observer_substeps);
    observer.initialize()?;
    if let Some(r) = &inst.resume {
        if let Err(e) = observer.set_state(&r.state) {
            return Err(link.refuse(&e.to_string()));
        }
    }
    let start = inst.start_step();
    let run = link.run_id().to_string();
    let stage = schedule::stage(Role::Observer).ok_or(RuntimeError::Refused {
        role: "observer",
        reason: "the schedule has no observer stage".into(),
    })?;
    let plant_key = keys::output(&run, Role::Plant);
    let controller_key = keys::output(&run, Role::Controller);
    let output = keys::output(&run, Role::Observer);
    for from in schedule::inputs_of(Role::Observer) {
        link.subscribe(&keys::output(&run, from))?;
    }
    link.ready(stage.consumers)?;
    link.wait_start()?;
    let (n, h) = (scenario.steps(), scenario.simulation.step);
    let (force_sensor, sensors) = (scenario.force_sensor_index(), scenario.sensor_list().len());
    // The schedule's needs: y_k, and u_k-1 once the run has published one.
    let held = stage.before_outputs[1];
    for k in start..=n {
        link.step_reached(k);
        let p: pb::PlantOutput =
            link.next_step(&plant_key, "the plant's y_k", k, |m: &pb::PlantOutput| {
                m.step
            })?;
        let previous_actuation = if schedule::exists_at(&held, k, start) {
            let c: pb::ControllerOutput = link.next_step(
                &controller_key,
                "the controller's u_k-1",
                k - held.lag,
                |m: &pb::ControllerOutput| m.step,
            )?;
            c.actuation
        } else if k == 0 {
            0.0
        } else {
            // A resumed run: the checkpoint's u_K-1.
            observer.previous_actuation()
        };
        let plant = wire::plant_output(&p, sensors)?;
        observer.set_inputs(&schedule::observer_input(
            &plant,
            previous_actuation,
            force_sensor,
        ));
        let message = pb::ObserverOutput {
            step: k,
            t: k as f64 * h,
            estimate: observer.outputs().to_vec(),
        };
        link.put(&output, wire::encode(&message))?;
        if k == n {
            break;
        }
        if wire::is_checkpoint(inst.checkpoint_every, k, n) {
            link.publish_checkpoint(k, &observer.get_state())?;
        }
        if let Err(e) = observer.do_step(k) {
            link.report_failure(k, &e.to_string());
            return Err(e.into());
        }
    }
    link.wait_terminate()?;
    observer.terminate()?;
    link.close();
    Ok(())
}
