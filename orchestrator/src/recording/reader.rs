//! Reading recordings back: the embedded scenario and design, the handshake and the per-step
//! messages, and the run's samples (for plots, CSV export and replay). Works on a finished file
//! and on the readable part of one whose writer was killed.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use protocol::wire::{self, pb};
use protocol::Scenario;

use crate::engine::Sample;
use crate::recording::topic;
use crate::recording::STEP_TOPICS;
use crate::OrchestratorError;

/// A recording as read back.
pub struct Recording {
    pub path: PathBuf,
    /// The scenario as parsed by the recording run (the single source of truth of the run).
    pub scenario: Scenario,
    /// The design report (JSON), when recorded.
    pub design_json: Option<String>,
    /// "in-process" or "distributed".
    pub mode: Option<String>,
    /// The OpenBLAS kernel of the machine that recorded it (files from before it was recorded
    /// do not say).
    pub blas_kernel: Option<String>,
    /// The first Instantiate message (the gains the participants ran with).
    pub instantiate: Option<Vec<u8>>,
    /// Per step topic, the messages in step order (index = step − `first_step`).
    pub steps: BTreeMap<&'static str, Vec<Vec<u8>>>,
    /// The first recorded step: 0, or the checkpoint a resumed run started from.
    pub first_step: u64,
    /// A resumed run's origin: the recording it continued (as named then) and the step.
    pub resumed_from: Option<(String, u64)>,
    /// Per `/checkpoint/<role>` topic, the Checkpoint messages in file order (undecoded).
    pub checkpoints: BTreeMap<String, Vec<Vec<u8>>>,
    /// Whether the file has its summary and indexes (the writer finished).
    pub complete: bool,
}

fn bad(path: &Path, message: String) -> OrchestratorError {
    OrchestratorError::Recording {
        path: path.to_path_buf(),
        message,
    }
}

impl Recording {
    pub fn open(path: &Path) -> Result<Recording, OrchestratorError> {
        let bytes = std::fs::read(path).map_err(|source| OrchestratorError::Input {
            path: path.to_path_buf(),
            source,
        })?;
        let mut metadata: BTreeMap<String, BTreeMap<String, String>> = BTreeMap::new();
        // Metadata records sit outside chunks: a linear scan finds them in unfinished files too.
        let options = mcap::read::Options::IgnoreEndMagic.into();
        let reader = mcap::read::LinearReader::new_with_options(&bytes, options)
            .map_err(|e| bad(path, format!("not an MCAP file: {e}")))?;
        for record in reader {
            match record {
                Ok(mcap::records::Record::Metadata(m)) => {
                    metadata.insert(m.name, m.metadata);
                }
                Ok(_) => {}
                Err(_) => break,
            }
        }
        let toml = metadata
            .get("scenario")
            .and_then(|m| m.get("toml"))
            .ok_or_else(|| bad(path, "no scenario metadata (not a pac recording?)".into()))?;
        let scenario = Scenario::from_toml_str(toml, path)?;
        let design_json = metadata.get("design").and_then(|m| m.get("json")).cloned();
        let mode = metadata.get("build").and_then(|m| m.get("mode")).cloned();
        let blas_kernel = metadata
            .get("build")
            .and_then(|m| m.get("blas_kernel"))
            .cloned();
        let resumed_from = match metadata.get("resume") {
            None => None,
            Some(m) => {
                let step = m.get("step").and_then(|s| s.parse::<u64>().ok());
                let from = m.get("from").cloned().unwrap_or_default();
                Some((
                    from,
                    step.ok_or_else(|| bad(path, "resume metadata without a valid step".into()))?,
                ))
            }
        };
        let first_step = resumed_from.as_ref().map_or(0, |(_, k)| *k);
        let mut checkpoints: BTreeMap<String, Vec<Vec<u8>>> = BTreeMap::new();

        let mut steps: BTreeMap<&'static str, Vec<Vec<u8>>> =
            STEP_TOPICS.iter().map(|t| (*t, Vec::new())).collect();
        let mut instantiate = None;
        let stream = mcap::MessageStream::new_with_options(&bytes, options)
            .map_err(|e| bad(path, format!("not an MCAP file: {e}")))?;
        for message in stream {
            // A killed writer leaves a truncated last chunk: keep what was readable.
            let Ok(message) = message else { break };
            let topic = message.channel.topic.as_str();
            if topic == topic::INSTANTIATE && instantiate.is_none() {
                instantiate = Some(message.data.to_vec());
            } else if topic.starts_with("/checkpoint/") {
                checkpoints
                    .entry(topic.to_string())
                    .or_default()
                    .push(message.data.to_vec());
            } else if let Some(list) = steps.iter_mut().find(|(t, _)| **t == topic) {
                let step = step_of(topic, &message.data)
                    .map_err(|e| bad(path, format!("{topic}: {e}")))?;
                let expected = first_step + list.1.len() as u64;
                if step != expected {
                    return Err(bad(
                        path,
                        format!("{topic}: step {step} where {expected} was expected"),
                    ));
                }
                list.1.push(message.data.to_vec());
            }
        }
        let complete = matches!(mcap::Summary::read(&bytes), Ok(Some(_)));
        Ok(Recording {
            path: path.to_path_buf(),
            scenario,
            design_json,
            mode,
            blas_kernel,
            instantiate,
            steps,
            first_step,
            resumed_from,
            checkpoints,
            complete,
        })
    }

    /// The recorded message of `topic` at step `step`, if any.
    pub fn step_message(&self, topic: &str, step: u64) -> Option<&[u8]> {
        let i = usize::try_from(step.checked_sub(self.first_step)?).ok()?;
        self.steps.get(topic)?.get(i).map(Vec::as_slice)
    }

    /// Steps present on every step channel.
    pub fn complete_steps(&self) -> usize {
        self.steps.values().map(Vec::len).min().unwrap_or(0)
    }

    /// The run's samples, decoded from the step messages.
    pub fn samples(&self) -> Result<Vec<Sample>, OrchestratorError> {
        let n = self.complete_steps();
        let get = |topic: &str| self.steps.get(topic).map(Vec::as_slice).unwrap_or(&[]);
        let (plant, observer, controller) = (
            get(topic::PLANT_OUT),
            get(topic::OBSERVER_OUT),
            get(topic::CONTROLLER_OUT),
        );
        let h = self.scenario.simulation.step;
        (0..n)
            .map(|i| {
                let k = self.first_step as usize + i;
                let e = |m: &str, err: wire::WireError| bad(&self.path, format!("{m}: {err}"));
                let p: pb::PlantOutput =
                    wire::decode(&plant[i]).map_err(|err| e(topic::PLANT_OUT, err))?;
                let o: pb::ObserverOutput =
                    wire::decode(&observer[i]).map_err(|err| e(topic::OBSERVER_OUT, err))?;
                let c: pb::ControllerOutput =
                    wire::decode(&controller[i]).map_err(|err| e(topic::CONTROLLER_OUT, err))?;
                Sample::from_messages(k as u64, h, &p, &o, &c)
                    .map_err(|err| bad(&self.path, err.to_string()))
            })
            .collect()
    }
}

/// The step number a step message carries.
pub fn step_of(topic: &str, bytes: &[u8]) -> Result<u64, wire::WireError> {
    Ok(match topic {
        topic::PLANT_OUT => wire::decode::<pb::PlantOutput>(bytes)?.step,
        topic::OBSERVER_OUT => wire::decode::<pb::ObserverOutput>(bytes)?.step,
        _ => wire::decode::<pb::ControllerOutput>(bytes)?.step,
    })
}

/// A readable description of a step message, for difference reports.
pub fn describe(topic: &str, bytes: &[u8]) -> String {
    let text = match topic {
        topic::PLANT_OUT => wire::decode::<pb::PlantOutput>(bytes).map(|m| format!("{m:?}")),
        topic::OBSERVER_OUT => wire::decode::<pb::ObserverOutput>(bytes).map(|m| format!("{m:?}")),
        topic::CONTROLLER_OUT => {
            wire::decode::<pb::ControllerOutput>(bytes).map(|m| format!("{m:?}"))
        }
        _ => Ok(format!("{} bytes", bytes.len())),
    };
    text.unwrap_or_else(|e| format!("undecodable: {e}"))
}
