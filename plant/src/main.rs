//! `plant`: the pantograph-catenary plant. Without a subcommand it joins a run as a participant.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use plant::fmi::description::FmiVersion;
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
    /// Host this co-simulation FMU (FMI 3.0 or 2.0) as the plant instead of the native one;
    /// its variables u, s, k, y, x1, x1dot, x2, x2dot are mapped by name.
    #[arg(long, value_name = "FMU")]
    fmu: Option<PathBuf>,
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
    /// Write the scenario's plant as a co-simulation FMU (the plant-fmu library, the model
    /// description and the self-contained scenario).
    ExportFmu {
        /// FMI version: 2 or 3.
        #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u8).range(2..=3))]
        fmi: u8,
        /// Scenario whose plant the FMU is.
        #[arg(long, value_name = "FILE", default_value = "scenarios/paper.toml")]
        scenario: PathBuf,
        /// The plant-fmu shared library; default libplant_fmu.so next to this executable.
        #[arg(long, value_name = "PATH")]
        library: Option<PathBuf>,
        /// The .fmu to write.
        out: PathBuf,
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
    /// The static stiffness of a finite-element catenary (a finite-element scenario or a
    /// catenary-fe catenary TOML) over its evaluated spans, as a dense `s,k` map the
    /// spatial-map model reads.
    FromFe {
        /// A scenario with catenary.model = "finite-element", or a catenary TOML.
        input: PathBuf,
        /// The CSV to write.
        out: PathBuf,
        /// The upward force the secant stiffness is taken at, N (default: the scenario's
        /// target force, or 100 N for a catenary TOML).
        #[arg(long)]
        force: Option<f64>,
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
    let cli = Cli::parse();
    // Before any Zenoh session: the runtime threads are read from the environment once.
    match cli.command {
        None => runtime::configure_loop_process(),
        Some(_) => runtime::configure_process(),
    }
    let Some(command) = cli.command else {
        let hosted = match cli.fmu {
            Some(path) => plant::host::Hosted::fmu(path),
            None => plant::host::Hosted::Native,
        };
        return runtime::finish("plant", plant::host::run_hosting(&cli.zenoh, &hosted));
    };
    if let Command::Serve { zenoh } = &command {
        return runtime::finish("plant", runtime::serve(zenoh, protocol::wire::Role::Plant));
    }
    match tool(command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            runtime::eprint_line(&format!("error: {e:#}"));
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
        Command::ExportFmu {
            fmi,
            scenario,
            library,
            out,
        } => {
            let s = protocol::Scenario::load(&scenario)?;
            let version = if fmi == 2 {
                FmiVersion::Fmi2
            } else {
                FmiVersion::Fmi3
            };
            let library = library.unwrap_or_else(plant::fmi::export::default_library);
            plant::fmi::export::export_fmu(version, &s, &library, &out)?;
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
        MapCommand::FromFe { input, out, force } => {
            let (csv, m) = plant::fe::map_csv(&input, force)?;
            std::fs::write(&out, csv)
                .map_err(|e| anyhow::anyhow!("{}: cannot write: {e}", out.display()))?;
            println!(
                "{}: {} samples over [{}, {}] m under {} N: k {:.0}-{:.0} N/m",
                out.display(),
                m.samples,
                m.from,
                m.to,
                m.force,
                m.k_min,
                m.k_max
            );
        }
    }
    Ok(())
}
