//! `orchestrator resume`: continue a recording from one of its checkpoints (`run --checkpoint-every
//! N`), in the recorded mode: steps K..N, recorded as a run of their own.

use super::prelude::*;

#[derive(clap::Args)]
pub struct Args {
    pub recording: PathBuf,
    /// The checkpoint step K to continue from.
    #[arg(long, value_name = "K")]
    pub from_step: u64,
    /// Run in-process whatever the recorded mode.
    #[arg(long)]
    pub in_process: bool,
    /// Record to this MCAP file (default recordings/<name>-<UTC time>.mcap).
    #[arg(long, value_name = "FILE")]
    pub record: Option<PathBuf>,
    /// Write one CSV row per communication step K..N.
    #[arg(long, value_name = "FILE")]
    pub csv: Option<PathBuf>,
    /// Step with the design solved again here instead of the recorded gains.
    #[arg(long)]
    pub resolved_design: bool,
    /// Print only errors.
    #[arg(long)]
    pub quiet: bool,
}

pub fn execute(args: Args) -> Result<(), OrchestratorError> {
    let Args {
        recording,
        from_step,
        in_process,
        record,
        csv,
        resolved_design,
        quiet,
    } = args;
    let rec = Recording::open(&recording)?;
    let options = orchestrator::resume::ResumeOptions {
        from_step,
        in_process,
        record,
        csv,
        design: if resolved_design {
            DesignSource::Resolved
        } else {
            DesignSource::Recorded
        },
    };
    let resumed = orchestrator::resume::resume(&rec, &options)?;
    if !quiet {
        print!("{}: {}", recording.display(), resumed.to_text());
    }
    Ok(())
}
