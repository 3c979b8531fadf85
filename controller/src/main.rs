//! `controller`: the controller participant. Without a subcommand it joins a run over Zenoh
//! (`runtime::cli`: also `serve` and `gains`).

fn main() -> std::process::ExitCode {
    runtime::cli::participant_main(runtime::cli::Participant {
        role: protocol::wire::Role::Controller,
        about: "The controller participant of the PAC co-simulation",
        run: controller::host::run,
        describe: controller::describe_design_file,
    })
}
