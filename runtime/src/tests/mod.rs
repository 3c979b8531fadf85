mod rendezvous;
mod shared;
mod tags;

use crate::{default_listen, run_args, SessionMode, ZenohArgs};

fn strings(items: &[&str]) -> Vec<String> {
    items.iter().map(|s| s.to_string()).collect()
}

#[test]
fn a_session_that_only_dials_listens_where_it_can_be_reached() {
    assert_eq!(
        default_listen(&strings(&["tcp/127.0.0.1:7447"])),
        ["tcp/127.0.0.1:0"]
    );
    assert_eq!(
        default_listen(&strings(&["tcp/localhost:7447"])),
        ["tcp/127.0.0.1:0"]
    );
    assert_eq!(
        default_listen(&strings(&["tcp/127.0.0.1:7447", "tcp/10.231.0.1:7447"])),
        ["tcp/0.0.0.0:0"]
    );
}

#[test]
fn a_dialling_session_gets_a_listener_in_its_config() {
    let args = ZenohArgs {
        connect: strings(&["tcp/127.0.0.1:7447"]),
        ..ZenohArgs::default()
    };
    let config = args.config().unwrap();
    let listen = config.get_json("listen/endpoints").unwrap();
    assert!(listen.contains("tcp/127.0.0.1:0"), "{listen}");
    let lowlatency = config.get_json("transport/unicast/lowlatency").unwrap();
    assert_eq!(lowlatency, "false");
    let low_latency = ZenohArgs {
        low_latency: true,
        ..args.clone()
    };
    let config = low_latency.config().unwrap();
    assert_eq!(
        config.get_json("transport/unicast/lowlatency").unwrap(),
        "true"
    );
}

#[test]
fn hosted_runs_do_not_dial_a_port_zero_listener() {
    let service = ZenohArgs {
        connect: strings(&["tcp/127.0.0.1:7447"]),
        listen: strings(&["tcp/127.0.0.1:0"]),
        ..ZenohArgs::default()
    };
    let hosted = run_args(&service, "r1", &[]);
    assert_eq!(hosted.run, "r1");
    assert_eq!(hosted.connect, ["tcp/127.0.0.1:7447"]);
    assert_eq!(hosted.listen, ["tcp/127.0.0.1:0"]);
    let hub = ZenohArgs {
        listen: strings(&["tcp/127.0.0.1:7447"]),
        ..ZenohArgs::default()
    };
    assert_eq!(run_args(&hub, "r2", &[]).connect, ["tcp/127.0.0.1:7447"]);
}

#[test]
fn a_rendezvous_replaces_the_services_mesh_unless_the_service_has_its_own_transport() {
    let rendezvous = strings(&["tcp/127.0.0.1:40001"]);
    let service = ZenohArgs {
        connect: strings(&["tcp/127.0.0.1:7447"]),
        listen: strings(&["tcp/127.0.0.1:0"]),
        ..ZenohArgs::default()
    };
    let hosted = run_args(&service, "r1", &rendezvous);
    assert_eq!(hosted.connect, rendezvous);
    assert_eq!(hosted.listen, ["tcp/127.0.0.1:0"]);
    let configured = ZenohArgs {
        zenoh_config: Some("secure.json5".into()),
        ..service.clone()
    };
    assert_eq!(
        run_args(&configured, "r1", &rendezvous).connect,
        ["tcp/127.0.0.1:7447"]
    );
    let client = ZenohArgs {
        mode: SessionMode::Client,
        listen: Vec::new(),
        ..service
    };
    assert_eq!(
        run_args(&client, "r1", &rendezvous).connect,
        ["tcp/127.0.0.1:7447"]
    );
}

/// What a service hands its child participant parses back to the same options.
#[test]
fn connection_options_survive_the_trip_through_a_command_line() {
    #[derive(clap::Parser)]
    struct Cli {
        #[command(flatten)]
        zenoh: ZenohArgs,
    }
    let given = ZenohArgs {
        run: "r7".into(),
        connect: strings(&["tcp/127.0.0.1:7447", "tcp/10.0.0.2:7447"]),
        listen: strings(&["tcp/127.0.0.1:0"]),
        mode: SessionMode::Client,
        zenoh_config: Some("/etc/pac/plant.json5".into()),
        timeout: 12.5,
        step_timeout: 0.25,
        low_latency: true,
        queued_transport: false,
        kill_self_at_step: Some(300),
        stall_at_step: Some((40, 0.5)),
        protocol_version: 99,
        open_before_scouted: false,
        loop_slot: None,
        rendezvous: Vec::new(),
    };
    let mut argv = vec!["plant".to_string()];
    argv.extend(given.to_args());
    let parsed = <Cli as clap::Parser>::try_parse_from(&argv).unwrap().zenoh;
    assert_eq!(format!("{parsed:?}"), format!("{given:?}"));
    let plain = ZenohArgs::default();
    let mut argv = vec!["plant".to_string()];
    argv.extend(plain.to_args());
    let parsed = <Cli as clap::Parser>::try_parse_from(&argv).unwrap().zenoh;
    assert_eq!(format!("{parsed:?}"), format!("{plain:?}"));
}
