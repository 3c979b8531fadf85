//! `observer`: the observer participant. Without a subcommand it joins a run over Zenoh
//! (`runtime::cli`: also `serve` and `gains`).

fn main() -> std::process::ExitCode {
    runtime::cli::participant_main(runtime::cli::Participant {
        role: protocol::wire::Role::Observer,
        about: "The observer participant of the PAC co-simulation",
        run: observer::host::run,
        describe: observer::describe_design_file,
    })
}
