//! `orchestrator`: design, run, plot and benchmark PAC co-simulations.

use std::process::ExitCode;

use clap::{CommandFactory, Parser, Subcommand};
use orchestrator::OrchestratorError;

mod cmd;

#[derive(Parser)]
#[command(
    name = "orchestrator",
    version,
    about = "Active pantograph control in co-simulation"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Design, then run a scenario and print the contact-force summary. By default plant,
    /// observer and controller run as separate processes on loopback over Zenoh.
    Run(cmd::run::Args),
    /// Open a recording in rerun with the paper's figures laid out (the contact force against
    /// its target, x1, x1', x2, x2' with their estimates, u) beside the 3D view of the head
    /// under the line; `--web` serves it to a browser instead.
    View(cmd::view::Args),
    /// Print a recording's channels, message counts, time range and metadata.
    Inspect(cmd::inspect::Args),
    /// Replay a recording. By default the recorded scenario is run again and every step
    /// message compared with the recorded bytes (exit 1 with the first difference).
    Replay(cmd::replay::Args),
    /// Continue a recording from one of its checkpoints (`run --checkpoint-every N`), in the
    /// recorded mode: steps K..N, recorded as a run of their own.
    Resume(cmd::resume::Args),
    /// What the controller buys on each plant fidelity: every scenario in-process with its
    /// controller and with a passive pantograph (u = target_force), as a Markdown table.
    Compare(cmd::compare::Args),
    /// Print the EN 50318 validation table(s) of the finite-element catenary model, each
    /// figure beside the standard's range (a report: exit 0 whatever the verdict).
    Validate(cmd::validate::Args),
    /// Write the run CSV (one row per step) of a recording.
    Export(cmd::export::Args),
    /// Solve the controller and observer LMIs and print the design report.
    Design(cmd::design::Args),
    /// Draw the figures of a run CSV or of a recording (.mcap).
    Plot(cmd::plot::Args),
    /// Measure the socket ring, the raw Zenoh ring, the distributed run, the in-process engine
    /// and the design.
    Bench(cmd::bench::Args),
    /// Run a grid of train speeds × observer gammas concurrently against participant services
    /// (`plant serve`, `observer serve`, `controller serve`) and print a table.
    Sweep(cmd::sweep::Args),
    /// Write the wire schema (an encoded protobuf FileDescriptorSet of pac/v1/pac.proto), for
    /// tools in other languages.
    Schema(cmd::schema::Args),
    /// Generate test certificates (a CA, one key and certificate per role), a user/password
    /// dictionary and one Zenoh configuration per role (DIR/<role>.json5: TLS only, mutual TLS,
    /// user/password, access control) for distributed runs; see docs/SECURITY.md.
    Certs(cmd::certs::Args),
    /// A Zenoh router: for processes on networks that cannot reach each other directly, run
    /// it where all can reach it and start the orchestrator and the participants with
    /// `--mode client --connect <its endpoint>`.
    Router(cmd::router::Args),
    /// Write the command-line reference (docs/CLI.md) as Markdown.
    #[command(hide = true)]
    CliReference(cmd::cli_reference::Args),
    /// One node of the raw ring (started by `bench`).
    #[command(hide = true)]
    RingNode(cmd::ring_node::Args),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    // Before any Zenoh session: the runtime threads are read from the environment once.
    match cli.command {
        Command::Router(_) => runtime::configure_router_process(),
        // A node of the raw ring runs on the settings of a participant stepping a run.
        Command::RingNode(_) => runtime::configure_loop_process(),
        _ => runtime::configure_process(),
    }
    // The controller and observer are solved side by side: OpenBLAS must not add threads of its
    // own to theirs (docs/decisions/001-sampled-certificate.md).
    design::single_threaded_blas();
    match execute(cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // Every error's message already includes its cause.
            runtime::eprint_line(&format!("error: {e}"));
            ExitCode::from(e.exit_code())
        }
    }
}

fn execute(command: Command) -> Result<(), OrchestratorError> {
    match command {
        Command::Run(args) => cmd::run::execute(args),
        Command::View(args) => cmd::view::execute(args),
        Command::Inspect(args) => cmd::inspect::execute(args),
        Command::Replay(args) => cmd::replay::execute(args),
        Command::Resume(args) => cmd::resume::execute(args),
        Command::Compare(args) => cmd::compare::execute(args),
        Command::Validate(args) => cmd::validate::execute(args),
        Command::Export(args) => cmd::export::execute(args),
        Command::Design(args) => cmd::design::execute(args),
        Command::Plot(args) => cmd::plot::execute(args),
        Command::Bench(args) => cmd::bench::execute(args),
        Command::Sweep(args) => cmd::sweep::execute(args),
        Command::Schema(args) => cmd::schema::execute(args),
        Command::Certs(args) => cmd::certs::execute(args),
        Command::Router(args) => cmd::router::execute(args),
        Command::CliReference(args) => cmd::cli_reference::execute(args, &Cli::command()),
        Command::RingNode(args) => cmd::ring_node::execute(args),
    }
}
