//! `plant`: the pantograph-catenary plant. Without a subcommand it joins a run as a participant.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use plant::spatial::generate::{GenerateOptions, LengthRange};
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
    /// Catenary stiffness maps (CSV `s,k` or structural TOML): generate and plot.
    Map {
        #[command(subcommand)]
        command: MapCommand,
    },
}

#[derive(Subcommand)]
enum MapCommand {
    /// Write a reproducible random map: structural TOML if OUT ends in .toml, dense CSV if .csv.
    Generate {
        /// Number of spans.
        #[arg(long)]
        spans: usize,
        /// Span lengths, m: uniform in MIN..MAX, or one length.
        #[arg(long, value_name = "MIN..MAX", default_value = "55..65")]
        span_length: LengthRange,
        /// Droppers per span.
        #[arg(long, default_value_t = 9)]
        droppers: usize,
        /// Seed of the ChaCha8 stream: the same options and seed write the same bytes.
        #[arg(long)]
        seed: u64,
        /// Sample spacing of a CSV output, m.
        #[arg(long, default_value_t = 0.1)]
        step: f64,
        /// Output file: `.toml` (structural) or `.csv` (dense samples of the same map).
        out: PathBuf,
    },
    /// Draw k(s) over one period of a map into a PNG.
    Plot {
        /// Map file: `.csv` or `.toml`.
        map: PathBuf,
        /// PNG to write.
        out: PathBuf,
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
            print!("{}", tools::describe_model(&s)?);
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
        Command::Map { command } => map_tool(command)?,
    }
    Ok(())
}

fn map_tool(command: MapCommand) -> anyhow::Result<()> {
    match command {
        MapCommand::Generate {
            spans,
            span_length,
            droppers,
            seed,
            step,
            out,
        } => {
            let options = GenerateOptions {
                spans,
                span_length,
                droppers,
                seed,
                csv_step: step,
            };
            plant::spatial::generate::generate_file(&options, &out)?;
        }
        MapCommand::Plot { map, out } => plant::spatial::plot::plot_file(&map, &out)?,
    }
    Ok(())
}
