//! `orchestrator sweep`: run a grid of train speeds × observer gammas concurrently against
//! participant services (`plant serve`, `observer serve`, `controller serve`) and print a table.

use super::prelude::*;

#[derive(clap::Args)]
pub struct Args {
    pub scenario: PathBuf,
    /// Train speeds, km/h: `100:350:50` or `120,250`.
    #[arg(long, default_value = "100:350:50")]
    pub speeds: String,
    /// Observer decay rates: `20` or `10,20,40`.
    #[arg(long)]
    pub gammas: Option<String>,
    /// Runs at a time.
    #[arg(long, default_value_t = 2)]
    pub jobs: usize,
    /// Also write the rows (with --bench: the bench report) as JSON.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// Instead of the table: time the grid against the services at 1, 2 and 4 runs at a time
    /// and as runs spawned one after the other, in alternating rounds (runs/s and ratios).
    #[arg(long)]
    pub bench: bool,
    /// Rounds of the bench (medians are reported).
    #[arg(long, default_value_t = 3, requires = "bench")]
    pub rounds: usize,
    #[command(flatten)]
    pub zenoh: runtime::ZenohArgs,
}

pub fn execute(args: Args) -> Result<(), OrchestratorError> {
    let Args {
        scenario,
        speeds,
        gammas,
        jobs,
        json,
        bench,
        rounds,
        zenoh,
    } = args;
    let loaded = protocol::Scenario::load(&scenario)?;
    let grid_error = |message: String| OrchestratorError::Usage { message };
    let speeds = sweep::parse_grid(&speeds, "speeds").map_err(grid_error)?;
    let gammas = match gammas {
        Some(g) => sweep::parse_grid(&g, "gammas").map_err(grid_error)?,
        None => vec![loaded.observer.gamma],
    };
    if bench {
        let cases = sweep::cases(&scenario, &loaded, &speeds, &gammas)?;
        let report = orchestrator::sweep_bench::bench(&cases, &zenoh, rounds)?;
        print!("{}", orchestrator::sweep_bench::report(&report));
        return write_json(json.as_deref(), &report);
    }
    let rows = sweep::run(&scenario, &loaded, &speeds, &gammas, jobs, &zenoh)?;
    print!("{}", sweep::table(&rows));
    write_json(json.as_deref(), &rows)?;
    Ok(())
}
