//! `orchestrator replay`: replay a recording. By default the recorded scenario is run again and
//! every step message compared with the recorded bytes (exit 1 with the first difference).

use super::prelude::*;

#[derive(clap::Args)]
pub struct Args {
    pub recording: PathBuf,
    /// Run this participant live (its real binary over Zenoh) against the other two
    /// participants' recorded messages, and compare its outputs with the recorded ones.
    #[arg(long, value_name = "ROLE", value_parser = ["plant", "observer", "controller"])]
    pub replace: Option<String>,
    /// With --replace: the participant program to run (default: the workspace binary).
    #[arg(long, value_name = "FILE", requires = "replace")]
    pub program: Option<PathBuf>,
    /// With --replace: instantiate the live participant with the gains of this design
    /// report (`orchestrator design --json`) instead of the recorded ones.
    #[arg(long, value_name = "DESIGN.json", requires = "replace")]
    pub gains: Option<PathBuf>,
    /// Re-run in-process whatever the recorded mode.
    #[arg(long, conflicts_with_all = ["replace", "publish"])]
    pub in_process: bool,
    /// Keep the re-run's own recording here.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["replace", "publish"])]
    pub record: Option<PathBuf>,
    /// Step with the scenario's design solved again on this machine instead of the
    /// recorded gains (to see what a re-solve changes; differs in the last digits across
    /// BLAS kernels).
    #[arg(long, conflicts_with_all = ["replace", "publish"])]
    pub resolved_design: bool,
    /// Publish the recorded step messages on Zenoh (run id --run) for live tools.
    #[arg(long, conflicts_with = "replace")]
    pub publish: bool,
    /// With --publish: playback speed, × simulation time (0: as fast as possible).
    #[arg(long, default_value_t = 1.0, requires = "publish")]
    pub speed: f64,
    #[command(flatten)]
    pub zenoh: runtime::ZenohArgs,
}

pub fn execute(args: Args) -> Result<(), OrchestratorError> {
    let Args {
        recording,
        replace,
        program,
        gains,
        in_process,
        record,
        resolved_design,
        publish,
        speed,
        zenoh,
    } = args;
    let rec = Recording::open(&recording)?;
    if publish {
        if !(speed.is_finite() && speed >= 0.0) {
            return Err(OrchestratorError::Recording {
                path: PathBuf::from("--speed"),
                message: format!("{speed} is out of range: need a finite speed >= 0"),
            });
        }
        let n = replay::publish(&rec, &zenoh, speed)?;
        println!("published {n} step messages on pac/{}/*/out", zenoh.run);
        return Ok(());
    }
    let comparison = match replace {
        Some(role) => with_live(&rec, &recording, &role, program, gains, &zenoh)?,
        None => {
            println!(
                "{}: re-running the recorded scenario ({})",
                recording.display(),
                if in_process {
                    "in-process"
                } else {
                    rec.mode.as_deref().unwrap_or("distributed")
                }
            );
            let source = if resolved_design {
                DesignSource::Resolved
            } else {
                DesignSource::Recorded
            };
            let (comparison, check) =
                replay::rerun(&rec, in_process, None, record.as_deref(), source)?;
            print!("{}", check.to_text());
            if !check.within_tolerance() {
                print!("{}", comparison.to_text());
                return Err(OrchestratorError::Resolve {
                    path: recording,
                    summary: check.to_text().trim().to_string(),
                });
            }
            comparison
        }
    };
    print!("{}", comparison.to_text());
    match comparison.first {
        None => Ok(()),
        Some(d) => Err(OrchestratorError::Differs {
            path: recording,
            topic: d.topic,
            step: d.step,
        }),
    }
}

/// `--replace ROLE`: that participant live against the other two's recorded messages.
fn with_live(
    rec: &Recording,
    recording: &Path,
    role: &str,
    program: Option<PathBuf>,
    gains: Option<PathBuf>,
    zenoh: &runtime::ZenohArgs,
) -> Result<replay::Comparison, OrchestratorError> {
    let role = match role {
        "plant" => Role::Plant,
        "observer" => Role::Observer,
        _ => Role::Controller,
    };
    let gains_json = gains
        .map(|p| {
            std::fs::read_to_string(&p)
                .map_err(|source| OrchestratorError::Input { path: p, source })
        })
        .transpose()?;
    let replacement = replay::Replacement {
        role,
        program: program.unwrap_or_else(|| distributed::default_bin_dir().join(role.name())),
        gains_json,
        timeout: zenoh.timeout,
    };
    println!(
        "{}: {} live against the recorded {}",
        recording.display(),
        role.name(),
        Role::PARTICIPANTS
            .iter()
            .filter(|r| **r != role)
            .map(|r| r.name())
            .collect::<Vec<_>>()
            .join(" and ")
    );
    replay::replace(rec, &replacement)
}
