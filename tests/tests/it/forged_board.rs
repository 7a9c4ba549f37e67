//! A peer that answers board queries with a forged document (a digest that is not its
//! board's) is refused by name, while the honest node's board is kept: a leaderboard user
//! never sees a digest that the board it came with does not produce. And a reply counts only
//! if it is signed, for the query's nonce, by the key of the lab it claims to come from.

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
    // She holds lab 2's key, so her reply is authentic; only its digest is false.
    let mallory_key = rb2_store::keyfile::read(&labs[1].key()).unwrap();
    let answering = tokio::spawn(async move {
        while let Ok(q) = queryable.recv_async().await {
            let nonce = q.parameters().get("nonce").unwrap_or("").to_owned();
            let block = sign(
                &mallory_key,
                &fed,
                &mallory,
                nonce.as_bytes(),
                forged.as_bytes(),
            );
            let _ = q.reply(key.clone(), forged.clone()).attachment(block).await;
        }
    });

    // A client asking through the honest node's endpoint, as `rb2 leaderboard` does, with
    // the keys the honest node knows (and lab 2's).
    let mut client = labs[0].load_config().unwrap();
    client.zenoh.mode = "client".into();
    client.zenoh.connect = client.zenoh.listen.clone();
    client.zenoh.listen.clear();
    let mut keys_known = rb2_node::query::lab_keys(&honest.shared.state.lock().unwrap().ledger);
    keys_known.insert(
        mallory,
        PublicKey::from(&rb2_store::keyfile::read(&labs[1].key()).unwrap()),
    );
    let answers = rb2_node::query::boards(&client, &fed, Duration::from_secs(3), &keys_known)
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
/// bytes, but she has not the honest lab's key: her answer is refused and the honest one
/// counts. (Its cut digest is not ASCII: `rb2 leaderboard` shortens peer strings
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
    let keys_known = rb2_node::query::lab_keys(&honest.shared.state.lock().unwrap().ledger);
    let answers = rb2_node::query::boards(&client, &fed, Duration::from_secs(3), &keys_known)
        .await
        .unwrap();
    // The spoof carries no signature of the honest lab's key: it is refused, and the honest
    // node's own answer counts, once.
    assert_eq!(
        answers.boards.iter().filter(|b| b.node == me).count(),
        1,
        "{:?}",
        answers.refused
    );
    assert!(
        answers
            .refused
            .iter()
            .any(|(n, why)| *n == me && why.contains("not authenticated")),
        "{:?}",
        answers.refused
    );
    answering.abort();
    let _ = session.close().await;
    honest.shutdown().await;
}

fn sign(
    key: &ed25519_dalek::SigningKey,
    fed: &rb2_protocol::ids::FederationId,
    node: &rb2_protocol::ids::LabId,
    nonce: &[u8],
    doc: &[u8],
) -> Vec<u8> {
    use ed25519_dalek::Signer;
    let msg = rb2_protocol::board::reply_message(fed, node, nonce, doc);
    let mut block = PublicKey::from(key).as_bytes().to_vec();
    block.extend_from_slice(&key.sign(&msg).to_bytes());
    block
}

/// A keyless peer answers in another admitted lab's name with a copy of the honest node's
/// real board (a valid digest): before replies were signed, that counted as a second peer
/// agreeing. Now only the node that holds its lab's key counts.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn copies_of_a_real_board_in_other_labs_names_add_no_peer() {
    let tmp = tempfile::tempdir().unwrap();
    let labs = federation(tmp.path(), 3, 300);
    let honest = start(&labs[0]).await;
    let other = start(&labs[1]).await;
    let fed = honest.shared.state.lock().unwrap().ledger.federation();
    let keys = KeyExprs::new(&fed);
    let (me, lab2) = (honest.shared.me, other.shared.me);
    assert!(
        rb2_tests::eventually(Duration::from_secs(20), || {
            let k = rb2_node::query::lab_keys(&honest.shared.state.lock().unwrap().ledger);
            k.contains_key(&lab2) && !rb2_tests::digest(&honest).is_empty()
        })
        .await
    );
    other.shutdown().await;
    let real = honest.shared.board.read().unwrap().reply_for("all");
    let lab3 = PublicKey::from(&rb2_store::keyfile::read(&labs[2].key()).unwrap()).lab_id();

    // A keyless client: random key, answering as lab 2 and as lab 3 (lab 3's node never ran)
    // with the real board, signed with its own key.
    let mut cfg = labs[2].load_config().unwrap();
    cfg.zenoh.listen.clear();
    cfg.zenoh.connect = labs[0].load_config().unwrap().zenoh.listen;
    let session = zenoh::open(zenoh_config(&cfg).unwrap()).await.unwrap();
    let stranger = rb2_protocol::author::key_from_seed(200);
    let mut answering = Vec::new();
    for node in [lab2, lab3] {
        let queryable = session
            .declare_queryable(keys.board_queryable(&node))
            .await
            .unwrap();
        let (key, real, stranger) = (keys.board_of(&node, "all"), real.clone(), stranger.clone());
        answering.push(tokio::spawn(async move {
            while let Ok(q) = queryable.recv_async().await {
                let nonce = q.parameters().get("nonce").unwrap_or("").to_owned();
                let block = sign(&stranger, &fed, &node, nonce.as_bytes(), &real);
                let _ = q.reply(key.clone(), real.clone()).attachment(block).await;
            }
        }));
    }

    let mut client = labs[0].load_config().unwrap();
    client.zenoh.mode = "client".into();
    client.zenoh.connect = client.zenoh.listen.clone();
    client.zenoh.listen.clear();
    let known = rb2_node::query::lab_keys(&honest.shared.state.lock().unwrap().ledger);
    let answers = rb2_node::query::boards(&client, &fed, Duration::from_secs(3), &known)
        .await
        .unwrap();
    let counted: Vec<_> = answers.boards.iter().map(|b| b.node).collect();
    assert_eq!(counted, vec![me], "{:?}", answers.refused);
    for node in [lab2, lab3] {
        assert!(
            answers
                .refused
                .iter()
                .any(|(n, why)| *n == node && why.contains("not authenticated")),
            "{:?}",
            answers.refused
        );
    }
    for a in answering {
        a.abort();
    }
    let _ = session.close().await;
    honest.shutdown().await;
}
