//! Unit tests of `src/socket_ring.rs`.

use super::*;

/// Three nodes on threads of this process: the message goes round (node 0 gets its own
/// rounds back in order, or read_exact would fail on a short ring) and a rate comes out.
#[test]
fn three_nodes_pass_the_message_round() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path();
    let timeout = Duration::from_secs(20);
    let rate = std::thread::scope(|scope| {
        let others: Vec<_> = (1..3)
            .map(|i| scope.spawn(move || node(path, i, 3, 10, 200, timeout)))
            .collect();
        let rate = node(path, 0, 3, 10, 200, timeout).unwrap();
        for o in others {
            assert_eq!(o.join().unwrap().unwrap(), None);
        }
        rate
    });
    assert!(rate.is_some_and(|r| r > 0.0 && r.is_finite()), "{rate:?}");
}
