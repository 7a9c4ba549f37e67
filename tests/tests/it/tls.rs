//! Mutual TLS through a federation's router (issue #14 items 1 and 4, on loopback): two labs
//! that reach each other only through `rb2 router`, every link mutual TLS with certificates
//! from the federation's link CA (made by `deploy/tls/*.sh`, as an admin would), sync and
//! agree; a client whose certificate comes from another CA gets no answer at all, while one
//! with a certificate of the federation's CA gets both nodes' heads.

use std::path::Path;
use std::time::Duration;

use rb2_node::daemon::{KeyExprs, zenoh_config};
use rb2_node::router::{Router, router_config};
use rb2_protocol::task::Task;
use rb2_store::lab::{Config, TlsSection};
use rb2_tests::{digest, eventually, federation, record_count, results, start, submission};

fn script(name: &str, args: &[&str]) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../deploy/tls")
        .join(name);
    let out = std::process::Command::new("bash")
        .arg(&path)
        .args(args)
        .output()
        .expect("bash runs");
    assert!(
        out.status.success(),
        "{name} {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// A CA under `dir/NAME-ca` and a 127.0.0.1 link certificate for each of `nodes`.
fn pki(dir: &Path, name: &str, nodes: &[&str]) -> Vec<TlsSection> {
    let ca = dir.join(format!("{name}-ca"));
    script("link-ca.sh", &[ca.to_str().unwrap(), "30"]);
    let out = dir.join(format!("{name}-certs"));
    nodes
        .iter()
        .map(|n| {
            script(
                "link-cert.sh",
                &[
                    ca.to_str().unwrap(),
                    out.to_str().unwrap(),
                    n,
                    "IP:127.0.0.1",
                    "--days",
                    "30",
                ],
            );
            TlsSection {
                ca: ca.join("ca.pem"),
                certificate: out.join(format!("{n}.pem")),
                key: out.join(format!("{n}.key")),
            }
        })
        .collect()
}

fn free_tls_endpoint() -> String {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    format!("tls/127.0.0.1:{port}")
}

/// The nodes that answer a heads query from a client session configured by `cfg` (0 when
/// it cannot open a link at all).
async fn heads_answers(cfg: &Config, fed: &rb2_protocol::ids::FederationId) -> usize {
    let mut z = zenoh_config(cfg).unwrap();
    // A client that cannot open any link fails after 5 s instead of retrying for ever.
    z.insert_json5("connect/timeout_ms", "5000").unwrap();
    z.insert_json5("connect/exit_on_failure", "true").unwrap();
    let Ok(session) = zenoh::open(z).await else {
        return 0;
    };
    let mut n = 0;
    for _ in 0..3 {
        let replies = session
            .get(KeyExprs::new(fed).all_heads())
            .timeout(Duration::from_secs(2))
            .await
            .unwrap();
        n = 0;
        while let Ok(r) = replies.recv_async().await {
            n += usize::from(r.result().is_ok());
        }
        if n > 0 {
            break;
        }
        tokio::time::sleep(Duration::from_millis(500)).await;
    }
    let _ = session.close().await;
    n
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn labs_behind_a_router_sync_over_mutual_tls_and_a_foreign_ca_is_shut_out() {
    if std::process::Command::new("openssl")
        .arg("version")
        .output()
        .is_err()
    {
        eprintln!("SKIPPED: openssl is not installed (deploy/tls/*.sh need it)");
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let pki_dir = tmp.path().join("pki");
    let certs = pki(&pki_dir, "fed", &["router", "lab1", "lab2", "reader"]);
    let foreign = pki(&pki_dir, "other", &["intruder"]);
    let endpoint = free_tls_endpoint();
    let router = Router::start(
        router_config(std::slice::from_ref(&endpoint), &[], Some(certs[0].clone())).unwrap(),
    )
    .await
    .unwrap();

    let labs = federation(&tmp.path().join("fed"), 2, 300);
    for (lab, tls) in labs.iter().zip(&certs[1..3]) {
        let mut cfg = lab.load_config().unwrap();
        cfg.zenoh.mode = "client".into();
        cfg.zenoh.listen.clear();
        cfg.zenoh.connect = vec![endpoint.clone()];
        cfg.zenoh.tls = Some(tls.clone());
        lab.write_config(&cfg).unwrap();
    }
    let (n1, n2) = (start(&labs[0]).await, start(&labs[1]).await);
    let r = results(Task::Pouring, "BC-Open", 0.6, 1, "c1");
    n1.author(submission(&n1, &r)).await.unwrap();
    // Two certificates and the EvalRun.
    let agreed = || {
        record_count(&n1) == record_count(&n2)
            && record_count(&n1) == 3
            && !digest(&n1).is_empty()
            && digest(&n1) == digest(&n2)
    };
    assert!(
        eventually(Duration::from_secs(60), agreed).await,
        "the labs did not converge through the TLS router: {} vs {} records",
        record_count(&n1),
        record_count(&n2)
    );

    let fed = n1.shared.state.lock().unwrap().ledger.federation();
    let client = |tls: &TlsSection| {
        let mut cfg = rb2_node::sync_client::client_config(std::slice::from_ref(&endpoint));
        cfg.zenoh.tls = Some(tls.clone());
        cfg
    };
    assert_eq!(
        heads_answers(&client(&certs[3]), &fed).await,
        2,
        "a client holding a federation link certificate hears both nodes"
    );
    assert_eq!(
        heads_answers(&client(&foreign[0]), &fed).await,
        0,
        "a certificate from another CA opened a link"
    );

    // A node configured for TLS with a plain TCP endpoint is refused before it opens anything.
    let mut bad = labs[0].load_config().unwrap();
    bad.zenoh.connect = vec!["tcp/127.0.0.1:1".into()];
    let e = zenoh_config(&bad).unwrap_err().to_string();
    assert!(e.contains("not a tls/ endpoint"), "{e}");
    let mut missing = labs[0].load_config().unwrap();
    missing.zenoh.tls.as_mut().unwrap().key = tmp.path().join("no-such.key");
    let e = zenoh_config(&missing).unwrap_err().to_string();
    assert!(e.contains("[zenoh.tls] key"), "{e}");

    n1.shutdown().await;
    n2.shutdown().await;
    router.close().await;
}
