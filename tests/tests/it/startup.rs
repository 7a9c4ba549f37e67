//! What an operator sees when a node starts normally: `rb2 node` with its default log
//! filter, its peers not up yet (the first lab of a federation to start), stderr not a
//! terminal. The log must hold no warning and no ANSI colour codes.

use std::time::Duration;

use rb2_tests::{federation, federation_with};

#[test]
fn a_normal_node_start_logs_no_warning_and_no_colour() {
    let tmp = tempfile::tempdir().unwrap();
    let labs = federation(tmp.path(), 2, 1000);
    let child = crate::node_with_log(&labs[0]);
    // Past zenoh's scouting delay, where the spurious warning used to appear.
    std::thread::sleep(Duration::from_millis(1500));
    let log = crate::kill_and_read_log(child);
    assert!(log.contains("node started"), "{log}");
    assert!(!log.contains("WARN"), "a normal start warned:\n{log}");
    assert!(
        !log.contains('\x1b'),
        "colour codes in a log that is not a terminal:\n{log}"
    );
}

/// A log whose board takes minutes to derive (ranking version 2 fits every method of a
/// 400-method campaign for its suggested baselines, tied 400 deep): the node must open Zenoh
/// and HTTP at once, answer heads and say the board is coming, not sit silent until it is
/// derived (issue #13 item 8: a node with such a log needed ~55 s to start).
#[test]
fn a_node_serves_while_its_first_board_is_derived() {
    use rb2_protocol::body::{Body, MethodRegister};
    let tmp = tempfile::tempdir().unwrap();
    let labs = federation_with(tmp.path(), 1, 1000, |a| a.rules.ranking_version = Some(2));
    let (store, mut state) = rb2_store::lab::open_lab(&labs[0]).unwrap().into_state();
    let bodies: Vec<Body> = (0..400)
        .flat_map(|i| {
            let m = rb2_protocol::sample::method(&format!("method-{i:03}")).method;
            let run = rb2_protocol::sample::eval_run(&m, i);
            [
                Body::MethodRegister(MethodRegister { method: m }),
                Body::EvalRun(run),
            ]
        })
        .collect();
    state.author(&store, bodies).unwrap();
    drop((store, state));

    let addr = labs[0].load_config().unwrap().http.listen.unwrap();
    let child = crate::node_with_log(&labs[0]);
    let (heads, body) = rb2_tests::http_get(&addr, "/api/heads");
    assert_eq!(heads, 200, "{body}");
    let heads: serde_json::Value = serde_json::from_str(&body).unwrap();
    assert!(
        heads.as_object().unwrap().values().any(|h| h[0] == 800),
        "the lab's 800 records are served: {heads}"
    );
    let (board, body) = rb2_tests::http_get(&addr, "/api/board");
    let (page, html) = rb2_tests::http_get(&addr, "/");
    let log = crate::kill_and_read_log(child);
    assert_eq!(board, 503, "{body}\n{log}");
    assert!(body.contains("deriving its first board"), "{body}");
    assert_eq!(page, 503);
    assert!(html.contains("deriving its first board"), "{html}");
    assert!(log.contains("node started"), "{log}");
}
