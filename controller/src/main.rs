//! `controller`: the controller participant of the PAC co-simulation.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "controller",
    version,
    about = "The controller participant of the PAC co-simulation"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Read a design report (`orchestrator design --json`) and print the law this participant runs.
    Gains { design: PathBuf },
}

fn main() -> ExitCode {
    let Command::Gains { design } = Cli::parse().command;
    match controller::describe_design_file(&design) {
        Ok(text) => {
            print!("{text}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}
