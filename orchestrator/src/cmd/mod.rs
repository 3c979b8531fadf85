//! One module per subcommand: its clap arguments and its `execute`.

pub mod bench;
pub mod certs;
pub mod cli_reference;
pub mod compare;
pub mod design;
pub mod export;
pub mod inspect;
pub mod plot;
pub mod replay;
pub mod resume;
pub mod ring_node;
pub mod router;
pub mod run;
pub mod schema;
pub mod sweep;
pub mod validate;
pub mod view;

/// What every command module uses.
pub mod prelude {
    pub use super::{write_file, write_json};
    pub use orchestrator::recorded::DesignSource;
    pub use orchestrator::recording::Recording;
    pub use orchestrator::{
        bench, csv::RunTable, distributed, plot, replay, sweep, OrchestratorError,
    };
    pub use protocol::wire::Role;
    pub use std::path::{Path, PathBuf};
}

use orchestrator::OrchestratorError;
use std::path::Path;

pub fn write_file(path: &Path, text: &str) -> Result<(), OrchestratorError> {
    std::fs::write(path, text).map_err(|source| OrchestratorError::Output {
        path: path.to_path_buf(),
        source,
    })
}

/// Writes `value` as pretty JSON to `path`, when one was asked for.
pub fn write_json(
    path: Option<&Path>,
    value: &impl serde::Serialize,
) -> Result<(), OrchestratorError> {
    match path {
        Some(path) => write_file(
            path,
            &serde_json::to_string_pretty(value).unwrap_or_default(),
        ),
        None => Ok(()),
    }
}
