//! MCAP recordings of runs: the writer (`writer.rs`: every message of a run verbatim, with the
//! scenario, design and build as metadata) and the reader (`reader.rs`: the embedded scenario
//! and design, the handshake, the per-step messages and the run's samples), and the topics
//! they share (`topic`).

mod reader;
mod writer;

pub use reader::*;
pub use writer::*;
