//! The 3D view of a recording, derived from the step messages: Foxglove `SceneUpdate`s (the
//! contact wire over the current span, the pantograph frame and head as boxes, the contact
//! force as an arrow) placed by `FrameTransforms`, and a URDF of the same frames for rerun.
//!
//! Frames: `world` → `train` (x = s, the position along the line) → `pantograph_frame`
//! (z = FRAME_HEIGHT + SCALE·x2) → `pantograph_head` (z = HEAD_OFFSET + SCALE·(x1 − x2)).
//! Displacements are centimetres on a line of tens of metres, so they are drawn SCALE times
//! larger; the wire over the span is drawn at the static uplift y/k(s′) the current contact force
//! would give at each point s′ (equal to x1 at the contact point), which shows the soft mid-span.
//!
//! Derived, and written at a fixed rate (SCENE_RATE_HZ), so identical step messages give
//! identical scene messages: distributed and in-process recordings stay byte-identical.

use foxglove::messages::{
    line_primitive, ArrowPrimitive, Color, CubePrimitive, FrameTransform, FrameTransforms,
    KeyValuePair, LinePrimitive, Point3, Pose, Quaternion, SceneEntity, SceneUpdate, Timestamp,
    Vector3,
};
use foxglove::Encode;

use crate::engine::Sample;

/// Vertical exaggeration of the displacements in the 3D view.
pub const SCALE: f64 = 10.0;
/// Scene messages per simulated second (a 3D view needs no more).
pub const SCENE_RATE_HZ: f64 = 100.0;
/// Height of the pantograph frame's hinge above the rail, m.
pub const FRAME_HEIGHT: f64 = 4.5;
/// Height of the head above the frame at rest, m.
pub const HEAD_OFFSET: f64 = 0.8;
/// Points of the drawn wire per span.
const WIRE_POINTS: usize = 66;

pub const SCENE_TOPIC: &str = "/scene";
pub const TF_TOPIC: &str = "/tf";
pub const URDF_TOPIC: &str = "/robot_description";

/// Every how many steps a scene message is written.
pub fn scene_every(h: f64) -> u64 {
    ((1.0 / SCENE_RATE_HZ) / h).round().max(1.0) as u64
}

fn timestamp(step: u64, step_ns: u64) -> Option<Timestamp> {
    let ns = step.saturating_mul(step_ns);
    Timestamp::new_checked(
        u32::try_from(ns / 1_000_000_000).unwrap_or(u32::MAX),
        (ns % 1_000_000_000) as u32,
    )
}

fn encode<M: Encode>(m: &M) -> Vec<u8> {
    let mut buf = Vec::with_capacity(m.encoded_len().unwrap_or(256));
    // Encoding into a growable Vec cannot run out of space.
    let _ = m.encode(&mut buf);
    buf
}

fn vec3(x: f64, y: f64, z: f64) -> Option<Vector3> {
    Some(Vector3 { x, y, z })
}

fn identity() -> Option<Pose> {
    Some(Pose {
        position: vec3(0.0, 0.0, 0.0),
        orientation: Some(Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }),
    })
}

fn color(r: f64, g: f64, b: f64) -> Option<Color> {
    Some(Color { r, g, b, a: 1.0 })
}

/// The frame transforms of a sample.
pub fn transforms(s: &Sample, step_ns: u64) -> Vec<u8> {
    let stamp = timestamp(s.step, step_ns);
    let tf = |parent: &str, child: &str, z: f64, x: f64| FrameTransform {
        timestamp: stamp,
        parent_frame_id: parent.into(),
        child_frame_id: child.into(),
        translation: vec3(x, 0.0, z),
        rotation: identity().and_then(|p| p.orientation),
    };
    let (x1, x2) = (s.z[0], s.z[2]);
    encode(&FrameTransforms {
        transforms: vec![
            tf("world", "train", 0.0, s.s),
            tf("train", "pantograph_frame", FRAME_HEIGHT + SCALE * x2, 0.0),
            tf(
                "pantograph_frame",
                "pantograph_head",
                HEAD_OFFSET + SCALE * (x1 - x2),
                0.0,
            ),
        ],
    })
}

/// The scene of a sample: wire over the current span, frame, head, force arrow.
/// `stiffness(s)` is the catenary's k at position s; `span` the span length there.
pub fn scene(s: &Sample, step_ns: u64, stiffness: &dyn Fn(f64) -> f64, span: f64) -> Vec<u8> {
    let stamp = timestamp(s.step, step_ns);
    let entity = |id: &str, frame: &str| SceneEntity {
        timestamp: stamp,
        frame_id: frame.into(),
        id: id.into(),
        frame_locked: true,
        metadata: vec![KeyValuePair {
            key: "vertical_scale".into(),
            value: format!("{SCALE}"),
        }],
        ..SceneEntity::default()
    };
    let wire_z = FRAME_HEIGHT + HEAD_OFFSET + 0.05;
    let start = (s.s / span).floor() * span;
    let points = (0..=WIRE_POINTS)
        .map(|i| {
            let x = start + span * i as f64 / WIRE_POINTS as f64;
            let k = stiffness(x);
            let uplift = if k > 0.0 { s.y / k } else { 0.0 };
            Point3 {
                x,
                y: 0.0,
                z: wire_z + SCALE * uplift,
            }
        })
        .collect();
    let wire = SceneEntity {
        lines: vec![LinePrimitive {
            r#type: line_primitive::Type::LineStrip as i32,
            pose: identity(),
            thickness: 0.03,
            scale_invariant: false,
            points,
            color: color(0.85, 0.55, 0.1),
            ..LinePrimitive::default()
        }],
        ..entity("contact_wire", "world")
    };
    let cube = |size: (f64, f64, f64), c| CubePrimitive {
        pose: identity(),
        size: vec3(size.0, size.1, size.2),
        color: c,
    };
    let frame = SceneEntity {
        cubes: vec![cube((1.2, 0.3, 0.2), color(0.3, 0.3, 0.35))],
        ..entity("pantograph_frame", "pantograph_frame")
    };
    // The arrow points up from the head: 1 m per 200 N, at least a stub when y ≤ 0.
    let length = (s.y / 200.0).max(0.02);
    let head = SceneEntity {
        cubes: vec![cube((0.4, 1.8, 0.1), color(0.15, 0.35, 0.8))],
        arrows: vec![ArrowPrimitive {
            pose: Some(Pose {
                position: vec3(0.0, 0.0, 0.05),
                // Arrows point along +x: a quarter turn about y turns them up.
                orientation: Some(Quaternion {
                    x: 0.0,
                    y: -std::f64::consts::FRAC_1_SQRT_2,
                    z: 0.0,
                    w: std::f64::consts::FRAC_1_SQRT_2,
                }),
            }),
            shaft_length: length * 0.8,
            shaft_diameter: 0.04,
            head_length: length * 0.2,
            head_diameter: 0.1,
            color: color(0.85, 0.1, 0.1),
        }],
        ..entity("pantograph_head", "pantograph_head")
    };
    encode(&SceneUpdate {
        deletions: Vec::new(),
        entities: vec![wire, frame, head],
    })
}

/// A URDF of the pantograph with the frames above, for viewers that draw robots from
/// `/robot_description` and pose their links from the transforms.
pub fn urdf() -> String {
    format!(
        r#"<?xml version="1.0"?>
<robot name="pantograph">
  <link name="world"/>
  <link name="train">
    <visual><origin xyz="0 0 1.9"/><geometry><box size="20 3 3.8"/></geometry>
      <material name="car"><color rgba="0.7 0.7 0.72 1"/></material></visual>
  </link>
  <link name="pantograph_frame">
    <visual><geometry><box size="1.2 0.3 0.2"/></geometry>
      <material name="frame"><color rgba="0.3 0.3 0.35 1"/></material></visual>
  </link>
  <link name="pantograph_head">
    <visual><geometry><box size="0.4 1.8 0.1"/></geometry>
      <material name="head"><color rgba="0.15 0.35 0.8 1"/></material></visual>
  </link>
  <joint name="track" type="prismatic">
    <parent link="world"/><child link="train"/><axis xyz="1 0 0"/>
    <limit lower="0" upper="1e9" effort="0" velocity="1e3"/>
  </joint>
  <joint name="frame_lift" type="prismatic">
    <parent link="train"/><child link="pantograph_frame"/><origin xyz="0 0 {FRAME_HEIGHT}"/>
    <axis xyz="0 0 1"/><limit lower="-5" upper="5" effort="0" velocity="10"/>
  </joint>
  <joint name="head_lift" type="prismatic">
    <parent link="pantograph_frame"/><child link="pantograph_head"/><origin xyz="0 0 {HEAD_OFFSET}"/>
    <axis xyz="0 0 1"/><limit lower="-5" upper="5" effort="0" velocity="10"/>
  </joint>
</robot>
"#
    )
}

/// A ROS 2 `std_msgs/msg/String` in CDR (little-endian encapsulation): how viewers expect
/// `/robot_description`.
pub fn ros2_string(text: &str) -> Vec<u8> {
    let mut out = vec![0x00, 0x01, 0x00, 0x00];
    out.extend_from_slice(&((text.len() + 1) as u32).to_le_bytes());
    out.extend_from_slice(text.as_bytes());
    out.push(0);
    out
}

/// The schemas of the derived channels: (topic, schema name, encoding, data, message encoding).
pub fn channels() -> Vec<(&'static str, String, String, Vec<u8>, &'static str)> {
    let schema = |s: Option<foxglove::Schema>| {
        s.map(|s| (s.name, s.encoding, s.data.into_owned()))
            .unwrap_or_default()
    };
    let (sn, se, sd) = schema(SceneUpdate::get_schema());
    let (tn, te, td) = schema(FrameTransforms::get_schema());
    vec![
        (SCENE_TOPIC, sn, se, sd, "protobuf"),
        (TF_TOPIC, tn, te, td, "protobuf"),
        {
            let (name, encoding, data) = ros2_string_schema();
            (URDF_TOPIC, name, encoding, data, "cdr")
        },
    ]
}

/// The ROS 2 `std_msgs/msg/String` schema: (name, encoding, data).
pub fn ros2_string_schema() -> (String, String, Vec<u8>) {
    (
        "std_msgs/msg/String".into(),
        "ros2msg".into(),
        b"string data".to_vec(),
    )
}
