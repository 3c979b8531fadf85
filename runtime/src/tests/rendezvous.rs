//! Whether a sweep's runs may meet at a rendezvous: every participant service must say it
//! hosts runs there (`service::services_take_rendezvous`), over real sessions on loopback.

use std::time::Duration;

use protocol::wire::Role;
use zenoh::Wait;

use crate::service::services_take_rendezvous;
use crate::{close_session, open_session, RuntimeError, ZenohArgs};

fn args(listen: &[String], connect: &[String]) -> ZenohArgs {
    ZenohArgs {
        run: "rendezvous-test".into(),
        listen: listen.to_vec(),
        connect: connect.to_vec(),
        ..ZenohArgs::default()
    }
}

#[test]
fn a_sweep_takes_a_rendezvous_only_when_every_service_declares_it() -> Result<(), RuntimeError> {
    let hub = vec![format!("tcp/127.0.0.1:{}", super::tags::free_port())];
    let services = open_session(&args(&hub, &[]))?;
    let token = |key: String| {
        services
            .liveliness()
            .declare_token(key)
            .wait()
            .map_err(RuntimeError::Zenoh)
    };
    let mut tokens = Vec::new();
    // No service yet: the wait ends without one.
    let sweep = open_session(&args(&[], &hub))?;
    assert!(!services_take_rendezvous(
        &sweep,
        Duration::from_millis(300)
    ));
    close_session(sweep);
    for role in Role::PARTICIPANTS {
        tokens.push(token(format!("pac/rendezvous/{}/host-1", role.name()))?);
        tokens.push(token(format!("pac/services/{}/host-1", role.name()))?);
    }
    let sweep = open_session(&args(&[], &hub))?;
    assert!(services_take_rendezvous(&sweep, Duration::from_secs(10)));
    close_session(sweep);
    // A second observer service that hosts its runs in the services' mesh (a configuration
    // file of its own, client mode, or an older build): no rendezvous for anyone.
    tokens.push(token("pac/services/observer/host-2".into())?);
    let sweep = open_session(&args(&[], &hub))?;
    assert!(!services_take_rendezvous(&sweep, Duration::from_secs(10)));
    close_session(sweep);
    drop(tokens);
    close_session(services);
    Ok(())
}
