//! What an operator watches (issue #14 item 6): `GET /healthz`, Prometheus `GET /metrics`
//! and `rb2 status --dir LAB`, on a running two-lab federation that has refused a record.

use std::time::Duration;

use rb2_protocol::task::Task;
use rb2_tests::{digest, eventually, federation, record_count, results, start, submission};

const BIN: &str = env!("CARGO_BIN_EXE_rb2-under-test");

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn an_operator_sees_peers_feeds_lag_and_rejections() {
    let tmp = tempfile::tempdir().unwrap();
    let labs = federation(tmp.path(), 2, 300);
    let (n1, n2) = (start(&labs[0]).await, start(&labs[1]).await);
    let r = results(Task::Pouring, "BC-Open", 0.6, 1, "c1");
    n2.author(submission(&n2, &r)).await.unwrap();
    let agreed = || {
        record_count(&n1) == record_count(&n2)
            && !digest(&n1).is_empty()
            && digest(&n1) == digest(&n2)
    };
    assert!(eventually(Duration::from_secs(30), agreed).await);
    // A peer sends bytes that are no record.
    rb2_node::daemon::ingest(&n1.shared, vec![b"not a record".to_vec()], "a test peer")
        .await
        .unwrap();
    let lab2 = n2.shared.me.to_hex();
    let dir1 = labs[0].0.to_str().unwrap().to_string();
    let status = || async {
        let (ok, out, err) = rb2_tests::cli(BIN, &["--json", "status", "--dir", &dir1]).await;
        assert!(ok, "rb2 status failed: {err}");
        serde_json::from_str::<serde_json::Value>(&out).unwrap_or_else(|e| panic!("{e}: {out}"))
    };
    // The next heads round shows lab 2's node as a peer.
    let mut s = status().await;
    for _ in 0..100 {
        if s["peers"].as_array().is_some_and(|p| !p.is_empty()) {
            break;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
        s = status().await;
    }
    assert_eq!(s["peers"][0]["node"], lab2.as_str(), "{s}");
    assert_eq!(s["peers"][0]["admitted"], true, "{s}");
    assert_eq!(s["records"], record_count(&n1), "{s}");
    assert_eq!(s["board"]["ready"], true, "{s}");
    assert_eq!(s["board"]["digest"], digest(&n1).as_str(), "{s}");
    let feed2 = s["feeds"]
        .as_array()
        .unwrap()
        .iter()
        .find(|f| f["lab"] == lab2.as_str())
        .unwrap_or_else(|| panic!("lab 2's feed is listed: {s}"));
    assert_eq!(feed2["head"], feed2["peer_head"], "{s}");
    assert_eq!(feed2["lag"], 0, "{s}");
    assert_eq!(s["rejections"]["undecodable"], 1, "{s}");
    let last = &s["recent_rejections"][0];
    assert_eq!(last["origin"], "a test peer", "{s}");
    assert_eq!(last["kind"], "undecodable", "{s}");

    let (ok, text, err) = rb2_tests::cli(BIN, &["status", "--dir", &dir1]).await;
    assert!(ok, "{err}");
    assert!(text.contains("peers: 1 answered"), "{text}");
    assert!(text.contains("undecodable ×1"), "{text}");
    assert!(text.contains(&lab2[..8]), "{text}");

    let addr = labs[0].load_config().unwrap().http.listen.unwrap();
    let (code, body) = rb2_tests::http_get(&addr, "/healthz");
    assert_eq!(code, 200, "{body}");
    let health: serde_json::Value = serde_json::from_str(&body).unwrap();
    assert_eq!(health["status"], "ok");
    assert_eq!(health["board"], "ready");
    let (code, metrics) = rb2_tests::http_get(&addr, "/metrics");
    assert_eq!(code, 200, "{metrics}");
    for want in [
        format!("rb2_records {}", record_count(&n1)),
        "rb2_peers 1".to_string(),
        "rb2_board_ready 1".to_string(),
        "rb2_rejections_total{reason=\"undecodable\"} 1".to_string(),
        format!("rb2_feed_lag_records{{lab=\"{lab2}\"}} 0"),
        format!(
            "rb2_feed_head_seq{{lab=\"{lab2}\"}} {}",
            feed2["counted_head"]
        ),
        "# TYPE rb2_board_derivations counter".to_string(),
    ] {
        assert!(
            metrics.contains(&want),
            "/metrics lacks {want:?}:\n{metrics}"
        );
    }
    assert!(metrics.trim_end().ends_with("# EOF"), "{metrics}");

    // No node: a clear refusal, not a hang or a stale answer.
    n1.shutdown().await;
    let (ok, _, err) = rb2_tests::cli(BIN, &["status", "--dir", &dir1]).await;
    assert!(!ok);
    assert!(err.contains("no node is running"), "{err}");
    n2.shutdown().await;
}
