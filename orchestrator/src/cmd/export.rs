//! `orchestrator export`: write the run CSV (one row per step) of a recording.

use super::prelude::*;

#[derive(clap::Args)]
pub struct Args {
    pub recording: PathBuf,
    #[arg(long, value_name = "FILE")]
    pub csv: PathBuf,
}

pub fn execute(args: Args) -> Result<(), OrchestratorError> {
    let Args { recording, csv } = args;
    let rec = Recording::open(&recording)?;
    let samples = rec.samples()?;
    let mut writer = orchestrator::csv::CsvWriter::create(&csv)?;
    for s in &samples {
        writer.write(s)?;
    }
    writer.finish()?;
    println!("{}: {} rows", csv.display(), samples.len());
    Ok(())
}
