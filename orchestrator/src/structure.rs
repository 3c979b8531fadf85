//! The overhead line drawn in rerun: the contact wire, the messenger wire, the supports and
//! the droppers over the route the run covers, as a second URDF (`/catenary/robot_description`)
//! whose visuals sit on the root link `world`. rerun 0.41 draws a URDF from an MCAP but not
//! Foxglove's `SceneUpdate`; Foxglove keeps drawing the wire from `/scene` (with its uplift)
//! and is not given this topic in its layout, so it draws the wire once.
//!
//! Where the structure comes from: the fidelity's own layout (`plant::fidelity::Fidelity::layout`).
//!
//! Static: the wire is drawn at rest. Its uplift under the head is in the `/scene` wire and in
//! the plots.

use crate::scene::{FRAME_HEIGHT, HEAD_OFFSET};

pub const CATENARY_URDF_TOPIC: &str = "/catenary/robot_description";

/// Height of the messenger wire above the contact wire, m (EN 50318's reference system height).
const SYSTEM_HEIGHT: f64 = 1.2;

/// Supports and droppers of the line over the route [from, to].
#[derive(Debug, Clone, PartialEq)]
pub struct LineStructure {
    pub from: f64,
    pub to: f64,
    pub supports: Vec<f64>,
    pub droppers: Vec<f64>,
}

impl LineStructure {
    /// The structure of the scenario's line over the positions the run visits.
    pub fn of(scenario: &protocol::Scenario) -> Result<LineStructure, plant::BuildError> {
        let (from, to) = plant::build::route(scenario)?;
        let layout = plant::fidelity::of(scenario)?.layout(from, to);
        let (supports, droppers) = (layout.supports, layout.droppers);
        let from = supports.first().copied().unwrap_or(from).min(from);
        let to = supports.last().copied().unwrap_or(to).max(to);
        Ok(LineStructure {
            from,
            to,
            supports,
            droppers,
        })
    }

    /// The URDF: one `world` link whose visuals are the wires, supports and droppers.
    pub fn urdf(&self) -> String {
        let wire_z = FRAME_HEIGHT + HEAD_OFFSET + 0.05;
        let messenger_z = wire_z + SYSTEM_HEIGHT;
        let length = (self.to - self.from).max(0.1);
        let middle = 0.5 * (self.from + self.to);
        let mut visuals = String::new();
        let mut visual = |x: f64, z: f64, size: (f64, f64, f64), material: &str| {
            visuals.push_str(&format!(
                "    <visual><origin xyz=\"{x:.3} 0 {z:.3}\"/><geometry><box size=\"{:.3} {:.3} {:.3}\"/></geometry><material name=\"{material}\"/></visual>\n",
                size.0, size.1, size.2
            ));
        };
        visual(middle, wire_z, (length, 0.03, 0.03), "contact_wire");
        visual(middle, messenger_z, (length, 0.03, 0.03), "messenger_wire");
        for &s in &self.droppers {
            visual(
                s,
                0.5 * (wire_z + messenger_z),
                (0.02, 0.02, SYSTEM_HEIGHT),
                "dropper",
            );
        }
        // Masts from the ground to just above the messenger wire, with a cantilever arm.
        for &s in &self.supports {
            let top = messenger_z + 0.3;
            visual(s, 0.5 * top, (0.2, 0.2, top), "mast");
            visual(s, messenger_z, (0.08, 2.2, 0.08), "mast");
        }
        format!(
            r#"<?xml version="1.0"?>
<robot name="catenary">
  <material name="contact_wire"><color rgba="0.85 0.55 0.1 1"/></material>
  <material name="messenger_wire"><color rgba="0.55 0.4 0.2 1"/></material>
  <material name="dropper"><color rgba="0.5 0.5 0.5 1"/></material>
  <material name="mast"><color rgba="0.35 0.35 0.38 1"/></material>
  <link name="world">
{visuals}  </link>
</robot>
"#
        )
    }
}
