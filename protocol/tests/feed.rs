//! Feed validator rules: chaining, duplicates, gaps, equivocation proofs, foreign
//! federations, certificates, key rotation and revocation.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::disallowed_methods,
    clippy::disallowed_types
)] // tests and benches may panic on a broken fixture and read their fixture files

use rb2_protocol::author::{
    Author, BaselinePreset, CertRequest, genesis_body, key_from_seed, revoke,
};
use rb2_protocol::body::{Body, EquivocationProof, ProofError};
use rb2_protocol::feed::{FeedError, FeedValidator, Signature, Verdict};
use rb2_protocol::ids::RecordId;
use rb2_protocol::keys::PublicKey;
use rb2_protocol::record::SignedRecord;
use rb2_protocol::sample::{SampleFederation, T0, method};

fn validator(fed: &SampleFederation, author: &Author) -> FeedValidator {
    FeedValidator::new(fed.federation, fed.genesis.clone(), author.lab())
}

fn ingest(v: &mut FeedValidator, rec: &SignedRecord) -> Result<Verdict, FeedError> {
    let verdict = v.check(rec, Signature::Unchecked)?;
    if verdict == Verdict::Append {
        v.apply(rec);
    }
    Ok(verdict)
}

fn register(author: &mut Author, name: &str, t: u64) -> SignedRecord {
    author
        .append(Body::MethodRegister(method(name)), T0 + t)
        .unwrap()
}

#[test]
fn a_chain_appends_in_order_and_replays_are_duplicates() {
    let fed = SampleFederation::new();
    let (mut a, cert) = fed.lab(10, "org-a");
    let mut v = validator(&fed, &a);
    assert_eq!(ingest(&mut v, &cert), Ok(Verdict::Append));
    let r1 = register(&mut a, "m1", 2000);
    let r2 = register(&mut a, "m2", 3000);
    assert_eq!(ingest(&mut v, &r1), Ok(Verdict::Append));
    assert_eq!(ingest(&mut v, &r2), Ok(Verdict::Append));
    assert_eq!(ingest(&mut v, &r1), Ok(Verdict::Duplicate));
    assert_eq!(v.head(), Some((2, r2.id())));
}

#[test]
fn a_record_from_the_future_is_a_gap() {
    let fed = SampleFederation::new();
    let (mut a, cert) = fed.lab(10, "org-a");
    let mut v = validator(&fed, &a);
    ingest(&mut v, &cert).unwrap();
    let _r1 = register(&mut a, "m1", 2000);
    let r2 = register(&mut a, "m2", 3000);
    assert_eq!(ingest(&mut v, &r2), Ok(Verdict::Gap { next: 1, seq: 2 }));
}

#[test]
fn a_broken_prev_link_is_refused() {
    let fed = SampleFederation::new();
    let (a, cert) = fed.lab(10, "org-a");
    let mut v = validator(&fed, &a);
    ingest(&mut v, &cert).unwrap();
    let bad = a
        .sign_at(
            1,
            RecordId([7; 32]),
            Body::MethodRegister(method("m")),
            T0 + 2000,
        )
        .unwrap();
    assert!(matches!(
        ingest(&mut v, &bad),
        Err(FeedError::BrokenChain { seq: 1, .. })
    ));
}

#[test]
fn a_forged_signature_is_refused() {
    let fed = SampleFederation::new();
    let (a, cert) = fed.lab(10, "org-a");
    let mut v = validator(&fed, &a);
    ingest(&mut v, &cert).unwrap();
    // Lab 12 signs a record claiming to be lab 10's seq 1.
    let forger = Author::resume(
        fed.federation,
        a.lab(),
        key_from_seed(12),
        Some((0, cert.id())),
    );
    let forged = forger
        .sign_at(1, cert.id(), Body::MethodRegister(method("m")), T0 + 2000)
        .unwrap();
    assert_eq!(
        ingest(&mut v, &forged),
        Err(FeedError::BadSignature { seq: 1 })
    );
}

#[test]
fn equivocation_yields_a_proof_any_peer_can_check_alone() {
    let fed = SampleFederation::new();
    let (mut a, cert) = fed.lab(10, "org-a");
    let mut v = validator(&fed, &a);
    ingest(&mut v, &cert).unwrap();
    let honest = register(&mut a, "m1", 2000);
    ingest(&mut v, &honest).unwrap();
    let fork = a
        .sign_at(
            1,
            cert.id(),
            Body::MethodRegister(method("other")),
            T0 + 2000,
        )
        .unwrap();
    let Ok(Verdict::Equivocation {
        seq: 1,
        existing,
        key,
    }) = ingest(&mut v, &fork)
    else {
        panic!("no equivocation")
    };
    assert_eq!(existing, honest.id());
    let proof = EquivocationProof::new(*key, honest.bytes().to_vec(), fork.bytes().to_vec());
    // Standalone: only the federation id is needed, and the first key binds to the lab.
    let eq = proof.verify(&fed.federation).unwrap();
    assert_eq!((eq.lab, eq.seq), (a.lab(), 1));
    assert_eq!(proof.key.lab_id(), a.lab());
    // Survives the wire: as a record body, decoded strictly.
    let (reporter, _) = fed.lab(11, "org-b");
    let rec = reporter
        .sign_at(
            1,
            RecordId([5; 32]),
            Body::EquivocationProof(proof.clone()),
            T0 + 3000,
        )
        .unwrap();
    let Body::EquivocationProof(again) = SignedRecord::decode(rec.bytes()).unwrap().body().clone()
    else {
        panic!()
    };
    assert_eq!(again.verify(&fed.federation), Ok(eq));
    // The lab is frozen: no further appends.
    v.freeze(&proof).unwrap();
    let next = register(&mut a, "m2", 4000);
    assert_eq!(ingest(&mut v, &next), Err(FeedError::Frozen { seq: 1 }));
}

#[test]
fn a_proof_of_two_unrelated_records_proves_nothing() {
    let fed = SampleFederation::new();
    let (mut a, _cert) = fed.lab(10, "org-a");
    let r1 = register(&mut a, "m1", 2000);
    let r2 = register(&mut a, "m2", 3000);
    let proof = EquivocationProof::new(a.public_key(), r1.into_bytes(), r2.into_bytes());
    assert_eq!(proof.verify(&fed.federation), Err(ProofError::NotSameSlot));
    // Signed by another key: the signature check fails.
    let x = a
        .sign_at(4, RecordId([1; 32]), Body::MethodRegister(method("x")), 1)
        .unwrap();
    let y = a
        .sign_at(4, RecordId([1; 32]), Body::MethodRegister(method("y")), 1)
        .unwrap();
    let wrong_key = EquivocationProof::new(
        PublicKey::from(&key_from_seed(99)),
        x.into_bytes(),
        y.into_bytes(),
    );
    assert!(matches!(
        wrong_key.verify(&fed.federation),
        Err(ProofError::BadSignature(_))
    ));
}

#[test]
fn a_record_from_another_federation_is_rejected() {
    let fed = SampleFederation::new();
    // Same roots, different name: a different genesis, so a different federation id.
    let pubs: Vec<PublicKey> = fed.roots.iter().map(PublicKey::from).collect();
    let other = SignedRecord::genesis(
        genesis_body("elsewhere", &pubs, 2, BaselinePreset::Cpu),
        &fed.roots[0],
        T0,
    )
    .unwrap();
    assert_ne!(other.federation(), fed.federation);
    let (a, _) = fed.lab(10, "org-a");
    let mut v = FeedValidator::new(other.federation(), fed.genesis.clone(), a.lab());
    let (_, cert) = fed.lab(10, "org-a");
    assert!(matches!(
        ingest(&mut v, &cert),
        Err(FeedError::WrongFederation { .. })
    ));
    // The same body replayed under the other federation id has a different signed message,
    // so the old signature does not carry over.
    let mut bytes = cert.bytes().to_vec();
    bytes[9..41].copy_from_slice(other.federation().as_bytes());
    let replayed = SignedRecord::decode(&bytes).unwrap();
    assert!(replayed.verify_strict(&a.public_key()).is_err());
}

#[test]
fn a_feed_must_start_with_a_root_approved_certificate() {
    let fed = SampleFederation::new();
    let key = key_from_seed(10);
    let mut a = Author::new(fed.federation, key.clone());
    let mut v = FeedValidator::new(fed.federation, fed.genesis.clone(), a.lab());
    let first = register(&mut a, "m", 1000);
    assert!(matches!(
        ingest(&mut v, &first),
        Err(FeedError::FirstNotCert(_))
    ));

    // One root signature where the federation needs two.
    let req = CertRequest {
        lab_key: PublicKey::from(&key),
        lab_name: "lab".into(),
        org: "org".into(),
        robot: "panda".into(),
        valid_from_ms: T0,
        valid_until_ms: T0 + 1_000_000,
    };
    let weak = req.admit(&fed.federation, &fed.genesis, &[&fed.roots[2]]);
    let mut a = Author::new(fed.federation, key.clone());
    let rec = a.append(Body::LabCert(weak), T0 + 1).unwrap();
    assert!(
        matches!(ingest(&mut v, &rec), Err(FeedError::Cert(_))),
        "1-of-3 accepted with k = 2"
    );

    // Signed by two keys that are not roots of this federation.
    let fake = req.admit(
        &fed.federation,
        &fed.genesis,
        &[&key_from_seed(50), &key_from_seed(51)],
    );
    let mut a = Author::new(fed.federation, key.clone());
    let rec = a.append(Body::LabCert(fake), T0 + 1).unwrap();
    assert!(ingest(&mut v, &rec).is_err());

    // Two real roots: accepted.
    let good = req.admit(
        &fed.federation,
        &fed.genesis,
        &[&fed.roots[0], &fed.roots[2]],
    );
    let mut a = Author::new(fed.federation, key);
    let rec = a.append(Body::LabCert(good), T0 + 1).unwrap();
    assert_eq!(ingest(&mut v, &rec), Ok(Verdict::Append));
    // Records outside the certificate's validity are refused.
    let late = a
        .append(Body::MethodRegister(method("m")), T0 + 2_000_000)
        .unwrap();
    assert!(matches!(
        ingest(&mut v, &late),
        Err(FeedError::OutsideValidity { .. })
    ));
}

#[test]
fn time_never_goes_backwards_in_a_feed() {
    let fed = SampleFederation::new();
    let (mut a, cert) = fed.lab(10, "org-a");
    let mut v = validator(&fed, &a);
    ingest(&mut v, &cert).unwrap();
    let r = register(&mut a, "m", 10);
    assert!(matches!(
        ingest(&mut v, &r),
        Err(FeedError::TimeWentBackwards { .. })
    ));
}

#[test]
fn rotation_hands_over_to_the_new_key() {
    let fed = SampleFederation::new();
    let (mut a, cert) = fed.lab(10, "org-a");
    let old = a.clone();
    let mut v = validator(&fed, &a);
    ingest(&mut v, &cert).unwrap();
    let rot = a
        .rotate(
            &fed.genesis,
            &[&fed.roots[0], &fed.roots[1]],
            key_from_seed(20),
            T0 + 2000,
        )
        .unwrap();
    assert_eq!(ingest(&mut v, &rot), Ok(Verdict::Append));
    let after = register(&mut a, "m", 3000);
    assert_eq!(ingest(&mut v, &after), Ok(Verdict::Append));
    // The old key can no longer append.
    let stale = Author::resume(fed.federation, old.lab(), key_from_seed(10), v.head());
    let r = stale
        .sign_at(
            3,
            v.head().unwrap().1,
            Body::MethodRegister(method("x")),
            T0 + 4000,
        )
        .unwrap();
    assert_eq!(ingest(&mut v, &r), Err(FeedError::BadSignature { seq: 3 }));

    // A rotation approved by one root only is refused.
    let (mut b, cert_b) = fed.lab(11, "org-b");
    let mut vb = validator(&fed, &b);
    ingest(&mut vb, &cert_b).unwrap();
    let rot = b
        .rotate(&fed.genesis, &[&fed.roots[1]], key_from_seed(21), T0 + 2000)
        .unwrap();
    assert!(matches!(ingest(&mut vb, &rot), Err(FeedError::Cert(_))));
}

#[test]
fn a_revoked_key_cannot_sign_from_its_effective_seq() {
    let fed = SampleFederation::new();
    let (mut a, cert) = fed.lab(10, "org-a");
    let mut v = validator(&fed, &a);
    ingest(&mut v, &cert).unwrap();
    let r1 = register(&mut a, "m1", 2000);
    ingest(&mut v, &r1).unwrap();
    let rev = revoke(
        &fed.federation,
        &fed.genesis,
        &[&fed.roots[0], &fed.roots[1]],
        a.lab(),
        a.public_key(),
        2,
        "key leaked",
    );
    rev.verify(&fed.federation, &fed.genesis).unwrap();
    v.revoke(rev.key, rev.effective_seq);
    let r2 = register(&mut a, "m2", 3000);
    assert_eq!(
        ingest(&mut v, &r2),
        Err(FeedError::Revoked {
            seq: 2,
            effective_seq: 2
        })
    );
    assert!(!v.revoked_at(1));
    // Forged revocation (one root): does not verify.
    let forged = revoke(
        &fed.federation,
        &fed.genesis,
        &[&fed.roots[2]],
        a.lab(),
        a.public_key(),
        0,
        "",
    );
    assert!(forged.verify(&fed.federation, &fed.genesis).is_err());
}

#[test]
fn the_root_feed_starts_at_the_genesis() {
    let fed = SampleFederation::new();
    let mut v = FeedValidator::root(&fed.genesis_record).unwrap();
    assert_eq!(v.head(), Some((0, fed.genesis_record.id())));
    let mut root = Author::resume(
        fed.federation,
        fed.genesis_record.header().lab,
        fed.roots[0].clone(),
        v.head(),
    );
    let (a, _) = fed.lab(10, "org-a");
    let rev = revoke(
        &fed.federation,
        &fed.genesis,
        &[&fed.roots[0], &fed.roots[1]],
        a.lab(),
        a.public_key(),
        5,
        "x",
    );
    let rec = root.append(Body::Revoke(rev), T0 + 10).unwrap();
    assert_eq!(ingest(&mut v, &rec), Ok(Verdict::Append));
}
