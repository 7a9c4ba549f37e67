//! Issue 5, admission at the node: records from a key without a valid certificate never get
//! in — a self-made certificate, one cosigned by too few roots, one cosigned by keys that are
//! not the federation's roots — while a properly admitted newcomer does.

use rb2_protocol::admission::Request;
use rb2_protocol::author::{Author, CertRequest};
use rb2_protocol::body::{Body, Cosignature};
use rb2_protocol::keys::PublicKey;
use rb2_protocol::record::SignedRecord;
use rb2_store::keyfile;
use rb2_store::keyfile::generate as generate_signing_key;
use rb2_tests::{federation, record_count, start};

const BIN: &str = env!("CARGO_BIN_EXE_rb2-under-test");

/// `rb2 publish` of one record at `lab`; returns (accepted, stderr).
async fn publish(
    lab: &rb2_store::lab::LabDir,
    rec: &SignedRecord,
    dir: &std::path::Path,
) -> (bool, String) {
    let path = dir.join(format!("{}.rec", rec.id().short()));
    std::fs::write(&path, rec.bytes()).unwrap();
    let (ok, _, err) = rb2_tests::cli(
        BIN,
        &[
            "publish",
            "--dir",
            lab.0.to_str().unwrap(),
            path.to_str().unwrap(),
        ],
    )
    .await;
    (ok, err)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_key_without_a_valid_certificate_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let labs = federation(tmp.path(), 1, 1000);
    let node = start(&labs[0]).await;
    let root = tmp.path().join("root");
    let roots: Vec<_> = (1..=3)
        .map(|i| keyfile::read(&root.join(format!("root-{i}.key"))).unwrap())
        .collect();
    let genesis = node
        .shared
        .state
        .lock()
        .unwrap()
        .ledger
        .genesis_record()
        .clone();
    let fed = genesis.federation();
    let now = rb2_store::clock::now_ms();
    let ask = |key: &ed25519_dalek::SigningKey| {
        Request::cert(
            fed,
            &CertRequest {
                lab_key: PublicKey::from(key),
                lab_name: "newcomer".into(),
                org: "org-new".into(),
                robot: "Franka Panda".into(),
                valid_from_ms: now - 1000,
                valid_until_ms: now + 3_600_000,
            },
        )
        .unwrap()
    };
    let stranger = generate_signing_key();

    // Self-made: no root signed it.
    let mut req = ask(&stranger);
    let lone = req.clone();
    let (ok, err) = publish(&labs[0], &self_signed(&lone, &stranger, now), tmp.path()).await;
    assert!(!ok && err.contains("requires 2"), "{err}");

    // One root of the two required.
    req.admit(&genesis, &roots[..1]).unwrap();
    let (ok, err) = publish(&labs[0], &self_signed(&req, &stranger, now), tmp.path()).await;
    assert!(!ok && err.contains("requires 2"), "{err}");

    // Two keys that are not the federation's roots, claiming root indexes 0 and 1.
    let impostors = [generate_signing_key(), generate_signing_key()];
    let mut forged = ask(&stranger);
    let message = match &forged.subject {
        rb2_protocol::admission::Subject::Cert(c) => c.signing_message(&fed),
        _ => unreachable!(),
    };
    forged.cosignatures = impostors
        .iter()
        .enumerate()
        .map(|(i, k)| Cosignature::sign(i as u8, k, &message))
        .collect();
    let (ok, err) = publish(&labs[0], &self_signed(&forged, &stranger, now), tmp.path()).await;
    assert!(!ok && err.contains("does not verify"), "{err}");
    assert_eq!(record_count(&node), 1, "only lab 1's own certificate");

    // The control: the same stranger, properly admitted by two roots, gets in.
    req.admit(&genesis, &roots[2..3]).unwrap();
    let cert = req.install_cert(&genesis, &stranger, now).unwrap();
    let (ok, err) = publish(&labs[0], &cert, tmp.path()).await;
    assert!(ok, "{err}");
    assert_eq!(record_count(&node), 2);
    node.shutdown().await;
}

/// The request's certificate with whatever cosignatures it has, signed into record 0 by the
/// lab key: what a stranger would send without waiting for approval.
fn self_signed(req: &Request, key: &ed25519_dalek::SigningKey, now: u64) -> SignedRecord {
    let rb2_protocol::admission::Subject::Cert(cert) = &req.subject else {
        unreachable!()
    };
    let mut cert = cert.clone();
    cert.cosignatures = req.cosignatures.clone();
    Author::new(req.federation, key.clone())
        .append(Body::LabCert(cert), now)
        .unwrap()
}
