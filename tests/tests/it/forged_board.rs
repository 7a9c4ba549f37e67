//! A peer that answers board queries with a forged document (a digest that is not its
//! board's) is refused by name, while the honest node's board is kept: a leaderboard user
//! never sees a digest that the board it came with does not produce.

use std::time::Duration;

use rb2_node::daemon::{KeyExprs, zenoh_config};
use rb2_protocol::keys::PublicKey;
use rb2_tests::{federation, start};

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_forged_board_document_is_refused_and_the_honest_one_kept() {
    let tmp = tempfile::tempdir().unwrap();
    let labs = federation(tmp.path(), 2, 300);
    let honest = start(&labs[0]).await;
    let fed = rb2_store::lab::read_record(&labs[0].genesis())
        .unwrap()
        .federation();
    let keys = KeyExprs::new(&fed);

    // Mallory (lab 2's identity, no node) answers every board query with a forged digest.
    let mallory = PublicKey::from(&rb2_store::keyfile::read(&labs[1].key()).unwrap()).lab_id();
    let mut cfg = labs[1].load_config().unwrap();
    cfg.zenoh.listen.clear();
    cfg.zenoh.connect = labs[0].load_config().unwrap().zenoh.listen;
    let session = zenoh::open(zenoh_config(&cfg).unwrap()).await.unwrap();
    let queryable = session
        .declare_queryable(keys.board_queryable(&mallory))
        .await
        .unwrap();
    let key = keys.board_of(&mallory, "all");
    let forged = format!(
        "{{\"digest\":\"{}\",\"board\":{{\"tasks\":[]}}}}",
        "ab".repeat(32)
    );
    let answering = tokio::spawn(async move {
        while let Ok(q) = queryable.recv_async().await {
            let _ = q.reply(key.clone(), forged.clone()).await;
        }
    });

    // A client asking through the honest node's endpoint, as `rb2 leaderboard` does.
    let mut client = labs[0].load_config().unwrap();
    client.zenoh.mode = "client".into();
    client.zenoh.connect = client.zenoh.listen.clone();
    client.zenoh.listen.clear();
    let answers = rb2_node::query::boards(&client, &fed, Duration::from_secs(3))
        .await
        .unwrap();
    let me = honest.shared.me;
    assert!(
        answers.boards.iter().any(|b| b.node == me),
        "the honest board is missing: {:?}",
        answers.refused
    );
    assert!(answers.boards.iter().all(|b| b.node != mallory));
    assert!(
        answers
            .refused
            .iter()
            .any(|(n, why)| *n == mallory && why.contains("not the BLAKE3")),
        "{:?}",
        answers.refused
    );
    answering.abort();
    let _ = session.close().await;
    honest.shutdown().await;
}

/// Mallory answers in the honest node's name with a board whose digest is right for its
/// bytes: the node answered twice, so it counts once at most — here not at all, since the
/// two answers differ. (Its cut digest is not ASCII: `rb2 leaderboard` shortens peer strings
/// by character now, where a byte slice panicked.)
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_second_answer_in_a_nodes_name_does_not_count_as_another_peer() {
    let tmp = tempfile::tempdir().unwrap();
    let labs = federation(tmp.path(), 2, 300);
    let honest = start(&labs[0]).await;
    let fed = honest.shared.state.lock().unwrap().ledger.federation();
    let keys = KeyExprs::new(&fed);
    let me = honest.shared.me;

    let mut cfg = labs[1].load_config().unwrap();
    cfg.zenoh.listen.clear();
    cfg.zenoh.connect = labs[0].load_config().unwrap().zenoh.listen;
    let session = zenoh::open(zenoh_config(&cfg).unwrap()).await.unwrap();
    let queryable = session
        .declare_queryable(keys.board_queryable(&me))
        .await
        .unwrap();
    let key = keys.board_of(&me, "all");
    let board = format!(
        r#"{{"tasks":[],"cut":{{"digest":"{}","heads":[]}}}}"#,
        "é".repeat(20)
    );
    let spoof = rb2_protocol::board::document(board.as_bytes());
    let answering = tokio::spawn(async move {
        while let Ok(q) = queryable.recv_async().await {
            let _ = q.reply(key.clone(), spoof.clone()).await;
        }
    });

    let mut client = labs[0].load_config().unwrap();
    client.zenoh.mode = "client".into();
    client.zenoh.connect = client.zenoh.listen.clone();
    client.zenoh.listen.clear();
    let answers = rb2_node::query::boards(&client, &fed, Duration::from_secs(3))
        .await
        .unwrap();
    assert!(
        answers.boards.iter().filter(|b| b.node == me).count() <= 1,
        "one node counted twice"
    );
    assert!(answers.spoofed.contains(&me), "{:?}", answers.refused);
    answering.abort();
    let _ = session.close().await;
    honest.shutdown().await;
}
