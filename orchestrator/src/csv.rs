//! The run CSV: one row per communication step, full-precision floats.
//!
//! Floats are written with Rust's shortest round-trip formatting, so parsing a value gives back
//! the exact f64 and two runs with identical numbers give byte-identical files. The file is
//! written under a temporary name and renamed when the run completes: a failed run leaves
//! nothing half-written. A path that exists and is not a regular file (`/dev/stdout`, a FIFO)
//! is written directly: renaming onto it would replace the device node or the pipe.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::engine::Sample;
use crate::OrchestratorError;

pub const HEADER: &str = "t,s,k,y,u,z1,z2,z3,z4,zhat1,zhat2,zhat3,zhat4,w";

/// The unit of each [`HEADER`] column (docs/MODELS.md, "Run summary").
pub const UNITS: [&str; 14] = [
    "s", "m", "N/m", "N", "N", "m", "m/s", "m", "m/s", "m", "m/s", "m", "m/s", "N s",
];

/// Writes samples to `path` via a temporary file in the same directory (None: directly).
pub struct CsvWriter {
    path: PathBuf,
    temp: Option<PathBuf>,
    out: Option<BufWriter<File>>,
}

fn io_error(path: &Path, source: std::io::Error) -> OrchestratorError {
    OrchestratorError::Output {
        path: path.to_path_buf(),
        source,
    }
}

impl CsvWriter {
    pub fn create(path: &Path) -> Result<CsvWriter, OrchestratorError> {
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "run.csv".into());
        let special = std::fs::metadata(path).is_ok_and(|m| !m.is_file());
        let temp = (!special).then(|| path.with_file_name(format!(".{name}.partial")));
        let file = File::create(temp.as_deref().unwrap_or(path)).map_err(|e| io_error(path, e))?;
        let mut out = BufWriter::new(file);
        writeln!(out, "{HEADER}").map_err(|e| io_error(path, e))?;
        Ok(CsvWriter {
            path: path.to_path_buf(),
            temp,
            out: Some(out),
        })
    }

    pub fn write(&mut self, s: &Sample) -> Result<(), OrchestratorError> {
        let Some(out) = self.out.as_mut() else {
            return Ok(());
        };
        let [z1, z2, z3, z4] = s.z;
        let [e1, e2, e3, e4] = s.zhat;
        writeln!(
            out,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            s.t, s.s, s.k, s.y, s.u, z1, z2, z3, z4, e1, e2, e3, e4, s.w
        )
        .map_err(|e| io_error(&self.path, e))
    }

    /// Flushes and moves the file into place.
    pub fn finish(mut self) -> Result<(), OrchestratorError> {
        if let Some(out) = self.out.take() {
            let file = out
                .into_inner()
                .map_err(|e| io_error(&self.path, e.into_error()))?;
            if let Some(temp) = &self.temp {
                file.sync_all().map_err(|e| io_error(&self.path, e))?;
                std::fs::rename(temp, &self.path).map_err(|e| io_error(&self.path, e))?;
            }
        }
        Ok(())
    }
}

impl Drop for CsvWriter {
    fn drop(&mut self) {
        // Not finished: the run failed; remove the partial file.
        if let (Some(_), Some(temp)) = (self.out.take(), &self.temp) {
            let _ = std::fs::remove_file(temp);
        }
    }
}

/// A run CSV read back: column name → values.
#[derive(Debug, Clone)]
pub struct RunTable {
    pub columns: Vec<String>,
    pub rows: Vec<Vec<f64>>,
}

impl RunTable {
    /// The table the CSV of these samples would give.
    pub fn from_samples(samples: &[Sample]) -> RunTable {
        RunTable {
            columns: HEADER.split(',').map(str::to_string).collect(),
            rows: samples.iter().map(RunTable::row_of).collect(),
        }
    }

    /// One sample's row, in [`HEADER`]'s order.
    pub fn row_of(s: &Sample) -> Vec<f64> {
        let mut row = vec![s.t, s.s, s.k, s.y, s.u];
        row.extend(s.z);
        row.extend(s.zhat);
        row.push(s.w);
        row
    }

    pub fn read(path: &Path) -> Result<RunTable, OrchestratorError> {
        let text = std::fs::read_to_string(path).map_err(|source| OrchestratorError::Input {
            path: path.to_path_buf(),
            source,
        })?;
        let bad = |line: usize, message: String| OrchestratorError::Csv {
            path: path.to_path_buf(),
            line,
            message,
        };
        let mut lines = text.lines();
        let header = lines.next().ok_or_else(|| bad(1, "empty file".into()))?;
        let columns: Vec<String> = header.split(',').map(|c| c.trim().to_string()).collect();
        for required in HEADER.split(',') {
            if !columns.iter().any(|c| c == required) {
                return Err(bad(
                    1,
                    format!("missing column `{required}` (expected {HEADER})"),
                ));
            }
        }
        let mut rows = Vec::new();
        for (i, line) in lines.enumerate() {
            if line.trim().is_empty() {
                continue;
            }
            let row: Result<Vec<f64>, _> = line.split(',').map(|v| v.trim().parse()).collect();
            let row = row.map_err(|e| bad(i + 2, format!("not a number: {e}")))?;
            if row.len() != columns.len() {
                return Err(bad(
                    i + 2,
                    format!("{} values, expected {}", row.len(), columns.len()),
                ));
            }
            rows.push(row);
        }
        if rows.is_empty() {
            return Err(bad(2, "no data rows".into()));
        }
        Ok(RunTable { columns, rows })
    }

    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let i = self.columns.iter().position(|c| c == name)?;
        Some(self.rows.iter().map(|r| r[i]).collect())
    }
}
