//! Where a run's rows go, the same for an in-process and a distributed run: the summary, the
//! CSV, the recording's scene and the progress. The step messages themselves are recorded by
//! the caller before the row: the engine's encoded outputs in-process, the participants'
//! verbatim bytes distributed (the same bytes, as the byte-identity tests prove).

use std::path::Path;

use protocol::Scenario;

use crate::csv::CsvWriter;
use crate::engine::{Gains, Sample};
use crate::recording::Recorder;
use crate::summary::{Summary, SummaryBuilder};
use crate::OrchestratorError;

/// The progress is reported every this many steps.
pub const PROGRESS_EVERY: u64 = 1024;

pub struct RowSink<'r, P: FnMut(u64)> {
    /// The run's recording (the caller records its step messages into it).
    pub recorder: Option<&'r mut Recorder>,
    writer: Option<CsvWriter>,
    summary: SummaryBuilder,
    progress: P,
    /// The rows kept for [`crate::plan::Plan::keep_rows`], handed over by `finish`.
    kept: Option<(crate::plan::KeptRows, Vec<Vec<f64>>)>,
}

impl<'r, P: FnMut(u64)> RowSink<'r, P> {
    /// Opens the CSV (refused by name, exit 2, before anything runs).
    pub fn new(
        scenario: &Scenario,
        gains: &Gains,
        csv: Option<&Path>,
        recorder: Option<&'r mut Recorder>,
        progress: P,
    ) -> Result<Self, OrchestratorError> {
        Ok(RowSink {
            recorder,
            writer: csv.map(CsvWriter::create).transpose()?,
            summary: SummaryBuilder::new(scenario)
                .with_design_bounds(gains.polytope.k_min, gains.polytope.k_max),
            progress,
            kept: None,
        })
    }

    /// Also keeps the rows, for `keep` when the run completes.
    pub fn keeping(mut self, keep: Option<crate::plan::KeptRows>) -> Self {
        self.kept = keep.map(|k| (k, Vec::new()));
        self
    }

    /// Row k into the summary, the CSV and the recording's scene; the progress every
    /// [`PROGRESS_EVERY`] steps.
    pub fn row(&mut self, sample: &Sample) -> Result<(), OrchestratorError> {
        self.summary.add(sample);
        if let Some(w) = self.writer.as_mut() {
            w.write(sample)?;
        }
        if let Some(r) = self.recorder.as_mut() {
            r.scene(sample)?;
        }
        if let Some((_, rows)) = self.kept.as_mut() {
            rows.push(crate::csv::RunTable::row_of(sample));
        }
        if sample.step.is_multiple_of(PROGRESS_EVERY) {
            (self.progress)(sample.step);
        }
        Ok(())
    }

    /// Closes the CSV; the run's summary.
    pub fn finish(self) -> Result<Summary, OrchestratorError> {
        if let Some(w) = self.writer {
            w.finish()?;
        }
        if let Some((keep, rows)) = self.kept {
            keep.hand_over(rows);
        }
        Ok(self.summary.finish())
    }
}
