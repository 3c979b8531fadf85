//! `orchestrator schema`: write the wire schema (an encoded protobuf FileDescriptorSet of
//! pac/v1/pac.proto), for tools in other languages.

use super::prelude::*;

#[derive(clap::Args)]
pub struct Args {
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
}

pub fn execute(args: Args) -> Result<(), OrchestratorError> {
    let Args { out } = args;
    std::fs::write(&out, protocol::wire::DESCRIPTOR_SET)
        .map_err(|source| OrchestratorError::Output { path: out, source })
}
