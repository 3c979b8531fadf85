//! The command line of a participant binary (the observer and the controller; the plant adds
//! its own subcommands): without a subcommand it joins a run; `serve` hosts runs; `gains`
//! prints the law it would run from a design report.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};
use protocol::wire::Role;

use crate::{RuntimeError, ZenohArgs};

#[derive(Parser)]
#[command(version, args_conflicts_with_subcommands = true)]
struct Cli {
    #[command(flatten)]
    zenoh: ZenohArgs,
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    /// Stay up and host many runs at once, one instance per run id.
    Serve {
        #[command(flatten)]
        zenoh: ZenohArgs,
    },
    /// Read a design report (`orchestrator design --json`) and print the law this participant runs.
    Gains { design: PathBuf },
}

/// What a participant binary plugs into [`participant_main`].
pub struct Participant {
    pub role: Role,
    /// The `--help` line.
    pub about: &'static str,
    /// Joins a run and steps it to the end.
    pub run: fn(&ZenohArgs) -> Result<(), RuntimeError>,
    /// The law it runs, from a design report (`gains`); the error names the file.
    pub describe: fn(&Path) -> Result<String, String>,
}

/// The `main` of a participant binary: parses the command line and runs it; exit 0, or the
/// error on stderr with its code (2 for bad input).
pub fn participant_main(p: Participant) -> ExitCode {
    let name = p.role.name();
    let command = Cli::command().name(name).about(p.about);
    let cli = match Cli::from_arg_matches(&command.get_matches()) {
        Ok(cli) => cli,
        Err(e) => e.exit(),
    };
    // Before any Zenoh session: the runtime threads are read from the environment once.
    match cli.command {
        None => crate::configure_loop_process(),
        Some(_) => crate::configure_process(),
    }
    match cli.command {
        None => crate::finish(name, (p.run)(&cli.zenoh)),
        Some(Command::Serve { zenoh }) => crate::finish(name, crate::serve(&zenoh, p.role)),
        Some(Command::Gains { design }) => match (p.describe)(&design) {
            Ok(text) => {
                print!("{text}");
                ExitCode::SUCCESS
            }
            Err(e) => {
                crate::eprint_line(&format!("error: {e}"));
                ExitCode::from(2)
            }
        },
    }
}
