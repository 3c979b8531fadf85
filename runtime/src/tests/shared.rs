//! Links of several runs over one session (`Link::on_session`: a sweep's orchestrator).

use std::time::Duration;

use protocol::wire::Role;

use crate::{close_session, open_session, Link, RuntimeError, ZenohArgs};

#[test]
fn links_of_two_runs_share_a_session_and_closing_one_leaves_the_other() -> Result<(), RuntimeError>
{
    let port = super::tags::free_port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let args = |run: &str, listen: bool| ZenohArgs {
        run: run.into(),
        listen: if listen {
            vec![endpoint.clone()]
        } else {
            Vec::new()
        },
        connect: if listen {
            Vec::new()
        } else {
            vec![endpoint.clone()]
        },
        timeout: 10.0,
        ..ZenohArgs::default()
    };
    // The senders: a session of their own for run a, run b's over the same one.
    let mut send_a = Link::open(&args("a", true), Role::Plant)?;
    let mut send_b = Link::on_session(send_a.session(), &args("b", true), Role::Plant)?;
    // The receivers: runs a and b over one shared session.
    let shared = open_session(&args("-", false))?;
    let mut a = Link::on_session(&shared, &args("a", false), Role::Orchestrator)?;
    let mut b = Link::on_session(&shared, &args("b", false), Role::Orchestrator)?;
    let (key_a, key_b) = ("pac/a/x", "pac/b/x");
    a.subscribe(key_a)?;
    b.subscribe(key_b)?;
    send_a.wait_subscriber(key_a, Duration::from_secs(10))?;
    send_b.wait_subscriber(key_b, Duration::from_secs(10))?;
    send_a.put(key_a, b"1".to_vec())?;
    send_b.put(key_b, b"2".to_vec())?;
    assert_eq!(a.next(key_a, "run a's message")?, b"1");
    assert_eq!(b.next(key_b, "run b's message")?, b"2");
    // Run a ends: its declarations go, the session and run b stay.
    a.close();
    assert!(!shared.is_closed());
    send_b.put(key_b, b"3".to_vec())?;
    assert_eq!(b.next(key_b, "run b's message after run a closed")?, b"3");
    b.close();
    assert!(!shared.is_closed());
    close_session(shared);
    send_b.close();
    assert!(
        !send_a.session().is_closed(),
        "a link on a session closed it"
    );
    send_a.close();
    Ok(())
}
