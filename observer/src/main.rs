//! `observer`: the observer participant. Without a subcommand it joins a run over Zenoh.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "observer",
    version,
    about = "The observer participant of the PAC co-simulation"
)]
#[command(args_conflicts_with_subcommands = true)]
struct Cli {
    #[command(flatten)]
    zenoh: runtime::ZenohArgs,
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    /// Stay up and host many runs at once, one instance per run id.
    Serve {
        #[command(flatten)]
        zenoh: runtime::ZenohArgs,
    },
    /// Read a design report (`orchestrator design --json`) and print the law this participant runs.
    Gains { design: PathBuf },
}

fn main() -> ExitCode {
    runtime::configure_process();
    let cli = Cli::parse();
    match cli.command {
        None => runtime::finish("observer", observer::host::run(&cli.zenoh)),
        Some(Command::Serve { zenoh }) => runtime::finish(
            "observer",
            runtime::serve(&zenoh, protocol::wire::Role::Observer),
        ),
        Some(Command::Gains { design }) => match observer::describe_design_file(&design) {
            Ok(text) => {
                print!("{text}");
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::from(2)
            }
        },
    }
}
