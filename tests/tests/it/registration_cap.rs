//! A genesis registration cap (issue #13 item 8): a lab's own node refuses to sign more new
//! methods in a period than the board would count, and says when the next period starts.

use rb2_protocol::body::{Body, MethodRegister};
use rb2_store::error::LabError;
use rb2_tests::federation_with;

fn register(name: &str) -> Body {
    Body::MethodRegister(MethodRegister {
        method: rb2_protocol::sample::method(name).method,
    })
}

#[test]
fn a_lab_cannot_sign_registrations_beyond_the_genesis_cap() {
    let tmp = tempfile::tempdir().unwrap();
    let labs = federation_with(tmp.path(), 1, 1000, |a| {
        a.rules.registration_cap = Some("2/day".parse().unwrap());
    });
    let (store, mut state) = rb2_store::lab::open_lab(&labs[0]).unwrap().into_state();
    // Two in one batch fill the allowance.
    state
        .author(&store, vec![register("first"), register("second")])
        .unwrap();
    let err = state.author(&store, vec![register("third")]).unwrap_err();
    match &err {
        LabError::RegistrationCap {
            registered,
            asked,
            cap,
            period_s,
            next_period_ms,
        } => {
            assert_eq!((*registered, *asked, *cap, *period_s), (2, 1, 2, 86_400));
            assert!(*next_period_ms > rb2_store::clock::now_ms());
        }
        other => panic!("{other}"),
    }
    assert!(err.to_string().contains("would not be counted"), "{err}");
    // Nothing was signed for the refused batch: the feed is where the two left it.
    let head = state
        .ledger
        .feed(&state.author.lab())
        .and_then(|f| f.head());
    assert_eq!(
        head.map(|h| h.0),
        Some(2),
        "the certificate and two registrations"
    );
}
