//! `plant`: the pantograph-catenary plant. Without a subcommand it joins a run as a participant.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use plant::tools;

#[derive(Parser)]
#[command(
    name = "plant",
    version,
    about = "Pantograph-catenary plant of the PAC co-simulation"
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
    /// Print A(k), B, C(k) at the polytope's vertices and the open-loop eigenvalues.
    Model { scenario: PathBuf },
    /// Run the plant alone under a recorded actuator force (CSV `t,u`, u_k held on each step).
    Simulate {
        scenario: PathBuf,
        #[arg(long, value_name = "FILE")]
        input: PathBuf,
        /// Output CSV (`t,s,k,y,z1..z4`); standard output when absent.
        #[arg(long, value_name = "FILE")]
        csv: Option<PathBuf>,
    },
}

fn main() -> ExitCode {
    runtime::configure_process();
    let cli = Cli::parse();
    let Some(command) = cli.command else {
        return runtime::finish("plant", plant::wire::run(&cli.zenoh));
    };
    if let Command::Serve { zenoh } = &command {
        return runtime::finish(
            "plant",
            runtime::serve(zenoh, protocol::wire::Role::Plant, plant::wire::run),
        );
    }
    match tool(command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}

fn tool(command: Command) -> anyhow::Result<()> {
    match command {
        Command::Serve { .. } => {}
        Command::Model { scenario } => {
            let s = protocol::Scenario::load(&scenario)?;
            print!("{}", tools::describe_model(&s));
        }
        Command::Simulate {
            scenario,
            input,
            csv,
        } => {
            let s = protocol::Scenario::load(&scenario)?;
            let u = tools::read_actuation(&input, &s)?;
            let text = tools::outputs_csv(&s, &tools::simulate_open_loop(&s, &u)?);
            match csv {
                Some(path) => std::fs::write(&path, text)
                    .map_err(|e| anyhow::anyhow!("{}: cannot write: {e}", path.display()))?,
                None => print!("{text}"),
            }
        }
    }
    Ok(())
}
