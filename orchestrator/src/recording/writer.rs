//! MCAP recordings: every message of a run, verbatim (its protobuf bytes), one channel per
//! topic, the schema as a protobuf FileDescriptorSet. `log_time` and `publish_time` are both
//! simulation time in ns (k·h from the integer step); the wall-clock start is the `run`
//! metadata. Chunked and zstd-compressed; the scenario, the design report, the build, the run's
//! start and the participants' hosts are metadata records, the scenario file an attachment.
//!
//! Crash safety: chunks are small (32 KiB of messages), so a killed writer loses at most the
//! open chunk; a finished file has its summary and indexes.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::path::{Path, PathBuf};

use protocol::wire::DESCRIPTOR_SET;

use crate::OrchestratorError;

/// The recording's topics, each defined here once (docs/RECORDINGS.md describes
/// them).
pub mod topic {
    pub const PLANT_OUT: &str = "/plant/out";
    pub const OBSERVER_OUT: &str = "/observer/out";
    pub const CONTROLLER_OUT: &str = "/controller/out";
    pub const INSTANTIATE: &str = "/instantiate";
    pub const READY: &str = "/ready";
    pub const CONTROL: &str = "/control";
    pub const REFERENCE: &str = "/reference";
    pub const CHECKPOINT_PLANT: &str = "/checkpoint/plant";
    pub const CHECKPOINT_OBSERVER: &str = "/checkpoint/observer";
    pub const CHECKPOINT_CONTROLLER: &str = "/checkpoint/controller";
}

/// Topics and their protobuf message types.
pub const TOPICS: [(&str, &str); 10] = [
    (topic::PLANT_OUT, "pac.v1.PlantOutput"),
    (topic::OBSERVER_OUT, "pac.v1.ObserverOutput"),
    (topic::CONTROLLER_OUT, "pac.v1.ControllerOutput"),
    (topic::INSTANTIATE, "pac.v1.Instantiate"),
    (topic::READY, "pac.v1.Ready"),
    (topic::CONTROL, "pac.v1.Control"),
    (topic::REFERENCE, "pac.v1.Reference"),
    (topic::CHECKPOINT_PLANT, "pac.v1.Checkpoint"),
    (topic::CHECKPOINT_OBSERVER, "pac.v1.Checkpoint"),
    (topic::CHECKPOINT_CONTROLLER, "pac.v1.Checkpoint"),
];

/// The checkpoint channel of a participant (docs/CHECKPOINT.md).
pub fn checkpoint_topic(role: protocol::wire::Role) -> &'static str {
    match role {
        protocol::wire::Role::Plant => topic::CHECKPOINT_PLANT,
        protocol::wire::Role::Observer => topic::CHECKPOINT_OBSERVER,
        _ => topic::CHECKPOINT_CONTROLLER,
    }
}

/// The per-step channels (the same bytes in-process and distributed).
pub const STEP_TOPICS: [&str; 3] = [topic::PLANT_OUT, topic::OBSERVER_OUT, topic::CONTROLLER_OUT];

/// Uncompressed bytes per chunk: the bound on what a killed writer loses.
pub const CHUNK_BYTES: u64 = 32 * 1024;

/// What a recording says about its run besides the messages.
pub struct RecordingInfo<'a> {
    pub scenario_file: &'a Path,
    /// The scenario as parsed (recorded as TOML: the single source of truth of the run).
    pub scenario: &'a protocol::Scenario,
    pub design_json: String,
    pub mode: &'a str,
}

/// Length of line the 3D view draws when spans vary (a stiffness map), m.
const WIRE_WINDOW: f64 = 60.0;

/// The Foxglove layout shipped in recordings/, attached to every recording.
pub const FOXGLOVE_LAYOUT: &str = include_str!("../../../recordings/foxglove-layout.json");

pub struct Recorder {
    // Unbuffered on purpose: the writer already gathers a chunk in memory and writes it whole,
    // so the file holds every finished chunk at all times (a BufWriter could hold one back).
    writer: mcap::Writer<File>,
    channels: HashMap<&'static str, u16>,
    sequence: u32,
    step_ns: u64,
    path: PathBuf,
    /// The catenary of the run, for the wire drawn in the 3D view.
    catenary: Box<dyn plant::catenary::Catenary>,
    /// Length of line the 3D view draws the wire over.
    window: f64,
    scene_every: u64,
    target_force: f64,
}

fn mcap_error(path: &Path, e: mcap::McapError) -> OrchestratorError {
    OrchestratorError::Output {
        path: path.to_path_buf(),
        source: std::io::Error::other(e.to_string()),
    }
}

fn now_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
}

/// `recordings/<scenario>-<UTC timestamp>.mcap`, with `-2`, `-3`, … when runs start within
/// the same second.
pub fn default_path(scenario: &Path) -> PathBuf {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    let stem = format!("{}-{}", crate::scenario_name(scenario), utc_stamp(secs));
    let dir = PathBuf::from("recordings");
    (1..)
        .map(|i| match i {
            1 => dir.join(format!("{stem}.mcap")),
            n => dir.join(format!("{stem}-{n}.mcap")),
        })
        .find(|p| !p.exists())
        .unwrap_or_else(|| dir.join(format!("{stem}.mcap")))
}

/// `YYYYMMDDTHHMMSSZ` for seconds since the epoch (proleptic Gregorian calendar).
pub fn utc_stamp(secs: u64) -> String {
    let days = (secs / 86_400) as i64;
    let rem = secs % 86_400;
    // Civil date from days since 1970-01-01 (Howard Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}{month:02}{day:02}T{:02}{:02}{:02}Z",
        rem / 3600,
        (rem % 3600) / 60,
        rem % 60
    )
}

impl Recorder {
    pub fn create(path: &Path, info: &RecordingInfo<'_>) -> Result<Recorder, OrchestratorError> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|source| OrchestratorError::Output {
                path: dir.to_path_buf(),
                source,
            })?;
        }
        let file = File::create(path).map_err(|source| OrchestratorError::Output {
            path: path.to_path_buf(),
            source,
        })?;
        let e = |err| mcap_error(path, err);
        let mut writer = open_writer(file).map_err(e)?;
        let started = write_metadata(&mut writer, info).map_err(e)?;
        write_attachments(&mut writer, info, started).map_err(e)?;
        // Schemas and channels after the metadata and attachments: the writer puts them in the
        // open chunk, and a metadata record closes it, which would leave a chunk without
        // messages. They are added after the first message too (the URDF): once a chunk holds
        // more than CHUNK_BYTES the writer closes it before the next message, and the ten
        // schemas alone are more than that.
        let h = info.scenario.simulation.step;
        let mut recorder = Recorder {
            writer,
            channels: HashMap::new(),
            sequence: 0,
            step_ns: (h * 1e9).round() as u64,
            path: path.to_path_buf(),
            catenary: plant::build::catenary(info.scenario).map_err(|e| {
                OrchestratorError::Recording {
                    path: path.to_path_buf(),
                    message: e.to_string(),
                }
            })?,
            window: info.scenario.catenary.span.unwrap_or(WIRE_WINDOW),
            scene_every: crate::scene::scene_every(h),
            target_force: info.scenario.controller.target_force,
        };
        recorder.write_channels(info)?;
        Ok(recorder)
    }

    /// The schemas and channels, with the two URDF messages: the robot's URDF first (its
    /// message keeps the chunk that holds the schemas from being empty), the line's, then the
    /// step topics and the derived 3-D view topics.
    fn write_channels(&mut self, info: &RecordingInfo<'_>) -> Result<(), OrchestratorError> {
        let path = self.path.clone();
        let derived = crate::scene::channels();
        let (urdf_channel, others): (Vec<_>, Vec<_>) = derived
            .into_iter()
            .partition(|(topic, ..)| *topic == crate::scene::URDF_TOPIC);
        for (topic, name, encoding, data, message_encoding) in urdf_channel {
            self.add_channel(topic, &name, &encoding, &data, message_encoding)?;
        }
        let urdf = crate::scene::ros2_string(&crate::scene::urdf());
        self.message(crate::scene::URDF_TOPIC, 0, &urdf)?;
        let line = crate::structure::LineStructure::of(info.scenario).map_err(|e| {
            OrchestratorError::Recording {
                path: path.clone(),
                message: e.to_string(),
            }
        })?;
        let (name, encoding, data) = crate::scene::ros2_string_schema();
        self.add_channel(
            crate::structure::CATENARY_URDF_TOPIC,
            &name,
            &encoding,
            &data,
            "cdr",
        )?;
        self.message(
            crate::structure::CATENARY_URDF_TOPIC,
            0,
            &crate::scene::ros2_string(&line.urdf()),
        )?;
        for (topic, message) in TOPICS {
            self.add_channel(topic, message, "protobuf", DESCRIPTOR_SET, "protobuf")?;
        }
        for (topic, name, encoding, data, message_encoding) in others {
            self.add_channel(topic, &name, &encoding, &data, message_encoding)?;
        }
        Ok(())
    }

    fn add_channel(
        &mut self,
        topic: &'static str,
        schema_name: &str,
        schema_encoding: &str,
        schema: &[u8],
        message_encoding: &str,
    ) -> Result<(), OrchestratorError> {
        let e = |err| mcap_error(&self.path, err);
        let schema = self
            .writer
            .add_schema(schema_name, schema_encoding, schema)
            .map_err(e)?;
        let channel = self
            .writer
            .add_channel(schema, topic, message_encoding, &BTreeMap::new())
            .map_err(e)?;
        self.channels.insert(topic, channel);
        Ok(())
    }
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Records one message of step `step` on `topic`.
    pub fn message(
        &mut self,
        topic: &str,
        step: u64,
        bytes: &[u8],
    ) -> Result<(), OrchestratorError> {
        let Some(&channel_id) = self.channels.get(topic) else {
            return Err(mcap_error(
                &self.path,
                mcap::McapError::UnknownChannel(0, 0),
            ));
        };
        self.sequence += 1;
        let log_time = step * self.step_ns;
        let header = mcap::records::MessageHeader {
            channel_id,
            sequence: self.sequence,
            log_time,
            // The run publishes each message at its simulated time: publish_time = log_time
            // (the wall-clock start is the "run" metadata). Deterministic, and never after
            // log_time, which the MCAP tools check.
            publish_time: log_time,
        };
        self.writer
            .write_to_known_channel(&header, bytes)
            .map_err(|e| mcap_error(&self.path, e))
    }

    /// Records the 3D view of a sample (every `scene_every` steps): scene and transforms.
    pub fn scene(&mut self, s: &crate::engine::Sample) -> Result<(), OrchestratorError> {
        if !s.step.is_multiple_of(self.scene_every) {
            return Ok(());
        }
        let c = &self.catenary;
        let stiffness = |x: f64| c.stiffness(x);
        let scene = crate::scene::scene(s, self.step_ns, &stiffness, self.window);
        let tf = crate::scene::transforms(s, self.step_ns);
        let reference = protocol::wire::encode(&protocol::wire::pb::Reference {
            step: s.step,
            t: s.t,
            target_force: self.target_force,
        });
        self.message(crate::scene::SCENE_TOPIC, s.step, &scene)?;
        self.message(crate::scene::TF_TOPIC, s.step, &tf)?;
        self.message(topic::REFERENCE, s.step, &reference)
    }

    /// Says that this run continues `recording` from its checkpoint of step `step`.
    pub fn resumed_from(&mut self, recording: &Path, step: u64) -> Result<(), OrchestratorError> {
        let m = mcap::records::Metadata {
            name: "resume".into(),
            metadata: [
                ("from".to_string(), recording.display().to_string()),
                ("step".to_string(), step.to_string()),
            ]
            .into_iter()
            .collect(),
        };
        self.writer
            .write_metadata(&m)
            .map_err(|e| mcap_error(&self.path, e))
    }

    /// Records the participants' hosts.
    pub fn hosts(&mut self, hosts: &[(String, String)]) -> Result<(), OrchestratorError> {
        let m = mcap::records::Metadata {
            name: "participants".into(),
            metadata: hosts.iter().cloned().collect(),
        };
        self.writer
            .write_metadata(&m)
            .map_err(|e| mcap_error(&self.path, e))
    }

    /// Writes the summary and indexes: the file is complete.
    pub fn finish(mut self) -> Result<PathBuf, OrchestratorError> {
        self.writer
            .finish()
            .map_err(|e| mcap_error(&self.path, e))?;
        Ok(self.path)
    }
}

/// The step messages of a sample, encoded exactly as the participants encode them.
pub fn step_messages(s: &crate::engine::Sample, h: f64) -> [(&'static str, Vec<u8>); 3] {
    use protocol::wire::{encode, pb};
    let t = protocol::signals::time_of_step(0.0, h, s.step);
    [
        (
            topic::PLANT_OUT,
            encode(&pb::PlantOutput {
                step: s.step,
                t,
                position: s.s,
                stiffness: s.k,
                force: s.y,
                state: s.z.to_vec(),
                measurement: s.readings.as_slice().to_vec(),
                actuator_force: s.actuator_force,
            }),
        ),
        (
            topic::OBSERVER_OUT,
            encode(&pb::ObserverOutput {
                step: s.step,
                t,
                estimate: s.zhat.to_vec(),
            }),
        ),
        (
            topic::CONTROLLER_OUT,
            encode(&pb::ControllerOutput {
                step: s.step,
                t,
                actuation: s.u,
                integral: s.w,
            }),
        ),
    ]
}

/// `orchestrator inspect`: channels, counts, time range and metadata of a recording.
pub fn inspect(path: &Path) -> Result<String, OrchestratorError> {
    let bytes = std::fs::read(path).map_err(|source| OrchestratorError::Input {
        path: path.to_path_buf(),
        source,
    })?;
    let bad = |message: String| OrchestratorError::Csv {
        path: path.to_path_buf(),
        line: 0,
        message,
    };
    let mut counts: BTreeMap<String, (u64, u64, u64)> = BTreeMap::new();
    let mut read_error = None;
    for m in mcap::MessageStream::new(&bytes).map_err(|e| bad(e.to_string()))? {
        match m {
            Ok(m) => {
                let e = counts
                    .entry(m.channel.topic.clone())
                    .or_insert((0, u64::MAX, 0));
                e.0 += 1;
                e.1 = e.1.min(m.log_time);
                e.2 = e.2.max(m.log_time);
            }
            Err(e) => {
                // A truncated file (a killed writer): report what is readable.
                read_error = Some(e.to_string());
                break;
            }
        }
    }
    let mut s = format!("{}\n", path.display());
    for (topic, (n, lo, hi)) in &counts {
        s.push_str(&format!(
            "  {topic:<18} {n:>8} messages  t = {:.3} .. {:.3} s\n",
            *lo as f64 * 1e-9,
            *hi as f64 * 1e-9
        ));
    }
    match mcap::Summary::read(&bytes) {
        Ok(Some(summary)) => {
            for index in &summary.metadata_indexes {
                if let Ok(m) = mcap::read::metadata(&bytes, index) {
                    let keys: Vec<&str> = m.metadata.keys().map(String::as_str).collect();
                    s.push_str(&format!("  metadata {:<12} {}\n", m.name, keys.join(", ")));
                }
            }
            s.push_str(&format!(
                "  attachments {}\n  complete, indexed\n",
                summary.attachment_indexes.len()
            ));
        }
        _ => s.push_str("  no summary: the writer did not finish (crash or kill)\n"),
    }
    if let Some(e) = read_error {
        s.push_str(&format!("  stopped reading at: {e}\n"));
    }
    Ok(s)
}

/// The MCAP writer: zstd chunks of CHUNK_BYTES, the library named.
fn open_writer(file: File) -> Result<mcap::Writer<File>, mcap::McapError> {
    mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .chunk_size(Some(CHUNK_BYTES))
        .profile("")
        .library(format!(
            "pac-cosim orchestrator {}",
            env!("CARGO_PKG_VERSION")
        ))
        .create(file)
}

/// The metadata records: the scenario, the design, the build, the run's wall-clock start
/// (returned, ns since the epoch).
fn write_metadata(
    writer: &mut mcap::Writer<File>,
    info: &RecordingInfo<'_>,
) -> Result<u64, mcap::McapError> {
    let meta = |name: &str, pairs: &[(&str, String)]| mcap::records::Metadata {
        name: name.to_string(),
        metadata: pairs
            .iter()
            .map(|(k, v)| (k.to_string(), v.clone()))
            .collect(),
    };
    writer.write_metadata(&meta(
        "scenario",
        &[("toml", info.scenario.to_toml_string())],
    ))?;
    writer.write_metadata(&meta("design", &[("json", info.design_json.clone())]))?;
    writer.write_metadata(&meta(
        "build",
        &[
            ("version", env!("CARGO_PKG_VERSION").to_string()),
            ("git_commit", env!("PAC_GIT_COMMIT").to_string()),
            (
                "protocol_version",
                protocol::wire::PROTOCOL_VERSION.to_string(),
            ),
            ("mode", info.mode.to_string()),
            ("blas_kernel", design::blas_kernel()),
        ],
    ))?;
    let started = now_ns();
    writer.write_metadata(&meta(
        "run",
        &[
            ("wall_clock_start_ns", started.to_string()),
            ("wall_clock_start_utc", utc_stamp(started / 1_000_000_000)),
        ],
    ))?;
    Ok(started)
}

/// The attachments: the scenario file as given, the stiffness map it names, the Foxglove
/// layout.
fn write_attachments(
    writer: &mut mcap::Writer<File>,
    info: &RecordingInfo<'_>,
    started: u64,
) -> Result<(), mcap::McapError> {
    if let Ok(data) = std::fs::read(info.scenario_file) {
        writer.attach(&mcap::Attachment {
            log_time: 0,
            create_time: started,
            name: info
                .scenario_file
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_else(|| "scenario.toml".into()),
            media_type: "application/toml".into(),
            data: data.into(),
        })?;
    }
    if let (Some(name), Some(data)) = (
        &info.scenario.catenary.map,
        &info.scenario.catenary.map_data,
    ) {
        writer.attach(&mcap::Attachment {
            log_time: 0,
            create_time: 0,
            name: name.clone(),
            media_type: if name.ends_with(".csv") {
                "text/csv".into()
            } else {
                "application/toml".into()
            },
            data: data.as_bytes().into(),
        })?;
    }
    writer.attach(&mcap::Attachment {
        log_time: 0,
        create_time: 0,
        name: "foxglove-layout.json".into(),
        media_type: "application/json".into(),
        data: FOXGLOVE_LAYOUT.as_bytes().into(),
    })?;
    Ok(())
}

#[cfg(test)]
mod tests {
    #[test]
    fn utc_stamps() {
        assert_eq!(super::utc_stamp(0), "19700101T000000Z");
        assert_eq!(super::utc_stamp(1_781_322_225), "20260613T034345Z");
        assert_eq!(super::utc_stamp(951_782_400), "20000229T000000Z");
    }
}
