//! Mutual TLS through a federation's router (issue #14 items 1 and 4, on loopback): two labs
//! that reach each other only through `rb2 router`, every link mutual TLS with certificates
//! from the federation's link CA (made by `deploy/tls/*.sh`, as an admin would), sync and
//! agree; a client whose certificate comes from another CA gets no answer at all, while one
//! with a certificate of the federation's CA gets both nodes' heads. The keyless commands
//! (`rb2 sync`, `rb2 leaderboard --genesis`) reach it with `--tls-ca/--tls-cert/--tls-key`.
//! The same story across hosts, with a cut link and the router down, is `netns`.

use std::time::Duration;

use rb2_node::daemon::{KeyExprs, zenoh_config};
use rb2_node::router::{Router, router_config};
use rb2_protocol::task::Task;
use rb2_store::lab::{Config, TlsSection};
use rb2_tests::pki::{openssl_available, pki};
use rb2_tests::{cli, digest, eventually, federation, record_count, results, start, submission};

const BIN: &str = env!("CARGO_BIN_EXE_rb2-under-test");

fn free_tls_endpoint() -> String {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    format!("tls/127.0.0.1:{port}")
}

fn free_quic_endpoint() -> String {
    let port = std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    format!("quic/127.0.0.1:{port}")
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

/// Two labs in client mode behind a router listening on `endpoint` (tls/ or quic/), every
/// link mutual TLS with the federation CA's certificates, one submission made and agreed
/// on; the CA also issued `reader`, another CA `intruder`.
struct Story {
    certs: Vec<TlsSection>,
    foreign: Vec<TlsSection>,
    router: Router,
    labs: Vec<rb2_store::lab::LabDir>,
    n1: rb2_node::daemon::NodeHandle,
    n2: rb2_node::daemon::NodeHandle,
}

async fn two_labs_through_a_router(tmp: &std::path::Path, endpoint: &str) -> Story {
    let pki_dir = tmp.join("pki");
    let certs = pki(&pki_dir, "fed", &["router", "lab1", "lab2", "reader"]);
    let foreign = pki(&pki_dir, "other", &["intruder"]);
    let router =
        Router::start(router_config(&[endpoint.to_owned()], &[], Some(certs[0].clone())).unwrap())
            .await
            .unwrap();
    let labs = federation(&tmp.join("fed"), 2, 300);
    for (lab, tls) in labs.iter().zip(&certs[1..3]) {
        let mut cfg = lab.load_config().unwrap();
        cfg.zenoh.mode = "client".into();
        cfg.zenoh.listen.clear();
        cfg.zenoh.connect = vec![endpoint.to_owned()];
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
    // Generous: under a loaded suite (the crash rounds beside it) 60 s was not always enough.
    assert!(
        eventually(Duration::from_secs(180), agreed).await,
        "the labs did not converge through the {endpoint} router: {} vs {} records",
        record_count(&n1),
        record_count(&n2)
    );
    Story {
        certs,
        foreign,
        router,
        labs,
        n1,
        n2,
    }
}

impl Story {
    async fn close(self) {
        self.n1.shutdown().await;
        self.n2.shutdown().await;
        self.router.close().await;
    }
}

/// A client that trusts the federation's CA but presents another CA's certificate: the
/// router must refuse it (the client side alone would accept the link).
fn impostor(s: &Story) -> TlsSection {
    TlsSection {
        ca: s.certs[3].ca.clone(),
        ..s.foreign[0].clone()
    }
}

#[cfg_attr(
    rb2_no_openssl,
    ignore = "no openssl found at build time (deploy/tls/*.sh need it)"
)]
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn labs_behind_a_router_sync_over_mutual_tls_and_a_foreign_ca_is_shut_out() {
    assert!(openssl_available(), "openssl is needed for deploy/tls/*.sh");
    let tmp = tempfile::tempdir().unwrap();
    let endpoint = free_tls_endpoint();
    let story = two_labs_through_a_router(tmp.path(), &endpoint).await;
    let Story {
        certs,
        foreign,
        labs,
        n1,
        ..
    } = &story;

    let fed = n1.shared.state.lock().unwrap().ledger.federation();
    let client = |tls: &TlsSection| {
        rb2_node::sync_client::client_config(std::slice::from_ref(&endpoint), Some(tls.clone()))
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
    assert_eq!(
        heads_answers(&client(&impostor(&story)), &fed).await,
        0,
        "the router took a client certificate from another CA"
    );

    // The keyless commands reach the TLS-only federation with link certificates of its CA
    // (`--tls-ca/--tls-cert/--tls-key`), and with another CA's get nothing.
    let genesis = labs[0].genesis();
    let keyless = |cmd: &'static str, tls: &TlsSection, state: &str| {
        let mut args: Vec<String> = vec!["--json".into(), cmd.into()];
        args.extend(
            [
                "--genesis",
                genesis.to_str().unwrap(),
                "--connect",
                &endpoint,
                "--tls-ca",
                tls.ca.to_str().unwrap(),
                "--tls-cert",
                tls.certificate.to_str().unwrap(),
                "--tls-key",
                tls.key.to_str().unwrap(),
                "--state",
                tmp.path().join(state).to_str().unwrap(),
            ]
            .map(str::to_owned),
        );
        if cmd == "sync" {
            let out = tmp.path().join(format!("{state}.rb2"));
            args.extend(["--out".into(), out.to_str().unwrap().into()]);
            args.extend(["--timeout".into(), "10".into()]);
        }
        args
    };
    let json = |(ok, out, err): (bool, String, String)| -> serde_json::Value {
        assert!(ok, "{err}");
        serde_json::from_str(&out).unwrap()
    };
    let synced = json(cli(BIN, &keyless("sync", &certs[3], "reader")).await);
    assert_eq!(synced["records"], record_count(n1), "{synced}");
    assert_eq!(synced["caught_up"], true, "{synced}");
    assert_eq!(synced["digest"].as_str(), Some(digest(n1).as_str()));
    let lb = json(cli(BIN, &keyless("leaderboard", &certs[3], "lb")).await);
    assert_eq!(lb["agree"], true, "{lb}");
    assert_eq!(lb["peers"].as_array().map(Vec::len), Some(2), "{lb}");
    assert_eq!(lb["digest"].as_str(), Some(digest(n1).as_str()));
    // Another CA's certificate opens no link: the sync fails at its limit, naming where it
    // tried, and writes no export.
    let (ok, _, err) = cli(BIN, &keyless("sync", &foreign[0], "intruder")).await;
    assert!(!ok, "a sync with another CA's certificate succeeded");
    assert!(err.contains(&format!("reaching {endpoint}")), "{err}");
    assert!(!tmp.path().join("intruder.rb2").exists());
    // Half the TLS files is refused by the argument parser.
    let (ok, _, err) = cli(
        BIN,
        &[
            "sync",
            "--genesis",
            genesis.to_str().unwrap(),
            "--connect",
            &endpoint,
            "--out",
            "x",
            "--tls-ca",
            certs[3].ca.to_str().unwrap(),
        ],
    )
    .await;
    assert!(!ok && err.contains("--tls-cert"), "{err}");

    // A node configured for TLS with a plain TCP endpoint is refused before it opens anything.
    let mut bad = labs[0].load_config().unwrap();
    bad.zenoh.connect = vec!["tcp/127.0.0.1:1".into()];
    let e = zenoh_config(&bad).unwrap_err().to_string();
    assert!(e.contains("not a tls/ or quic/ endpoint"), "{e}");
    let mut missing = labs[0].load_config().unwrap();
    missing.zenoh.tls.as_mut().unwrap().key = tmp.path().join("no-such.key");
    let e = zenoh_config(&missing).unwrap_err().to_string();
    assert!(e.contains("[zenoh.tls] key"), "{e}");

    story.close().await;
}

/// The same federation over QUIC (TLS 1.3 inside UDP): one `[zenoh.tls]` section, `quic/`
/// endpoints, the router and both labs on QUIC only; the labs converge through it, a client
/// with a federation certificate hears both, one from another CA opens no link.
#[cfg_attr(
    rb2_no_openssl,
    ignore = "no openssl found at build time (deploy/tls/*.sh need it)"
)]
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn labs_sync_over_mutual_tls_quic_and_a_foreign_ca_is_shut_out() {
    assert!(openssl_available(), "openssl is needed for deploy/tls/*.sh");
    let tmp = tempfile::tempdir().unwrap();
    let endpoint = free_quic_endpoint();
    let story = two_labs_through_a_router(tmp.path(), &endpoint).await;
    let Story {
        certs, foreign, n1, ..
    } = &story;
    let fed = n1.shared.state.lock().unwrap().ledger.federation();
    let client = |tls: &TlsSection| {
        rb2_node::sync_client::client_config(std::slice::from_ref(&endpoint), Some(tls.clone()))
    };
    assert_eq!(heads_answers(&client(&certs[3]), &fed).await, 2);
    assert_eq!(
        heads_answers(&client(&foreign[0]), &fed).await,
        0,
        "a certificate from another CA opened a QUIC link"
    );
    // The router checks the client too (mutual TLS): trusting the federation's CA but
    // presenting another CA's certificate opens no link either.
    assert_eq!(
        heads_answers(&client(&impostor(&story)), &fed).await,
        0,
        "the router took a client certificate from another CA over QUIC"
    );
    story.close().await;
}
