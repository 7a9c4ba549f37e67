//! Property tests of the envelope and every body kind: round trips, single-bit and
//! single-byte damage, non-canonical encodings, and hostile bytes.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::disallowed_methods,
    clippy::disallowed_types
)] // tests and benches may panic on a broken fixture and read their fixture files

use proptest::prelude::*;
use rb2_protocol::author::key_from_seed;
use rb2_protocol::body::{
    Attestation, Body, Cosignature, EquivocationProof, EvalRun, Head, KeyRotate, LabCert,
    MethodDescriptor, MethodRegister, Param, Revoke, Trial, Witness,
};
use rb2_protocol::feed::{FeedValidator, Signature};
use rb2_protocol::ids::{Digest, LabId, MethodId, RecordId};
use rb2_protocol::keys::PublicKey;
use rb2_protocol::record::{Header, SignedRecord};
use rb2_protocol::sample::SampleFederation;
use rb2_protocol::task::{Split, Task};

fn name() -> impl Strategy<Value = String> {
    "[A-Za-z0-9][A-Za-z0-9 _./-]{0,30}"
}
fn text() -> impl Strategy<Value = String> {
    "[ -~]{0,60}"
}
fn digest() -> impl Strategy<Value = [u8; 32]> {
    any::<[u8; 32]>()
}
fn key() -> impl Strategy<Value = PublicKey> {
    (1u8..=40).prop_map(|s| PublicKey::from(&key_from_seed(s)))
}
fn sig() -> impl Strategy<Value = ed25519_dalek::Signature> {
    (any::<[u8; 32]>(), any::<[u8; 32]>()).prop_map(|(a, b)| {
        let mut s = [0u8; 64];
        s[..32].copy_from_slice(&a);
        s[32..].copy_from_slice(&b);
        ed25519_dalek::Signature::from_bytes(&s)
    })
}
fn cosigs() -> impl Strategy<Value = Vec<Cosignature>> {
    prop::collection::btree_map(any::<u8>(), sig(), 0..4).prop_map(|m| {
        m.into_iter()
            .map(|(root_index, signature)| Cosignature {
                root_index,
                signature,
            })
            .collect()
    })
}
fn descriptor() -> impl Strategy<Value = MethodDescriptor> {
    (name(), name(), digest(), digest(), digest()).prop_map(|(name, version, a, b, c)| {
        MethodDescriptor {
            name,
            version,
            code_hash: Digest(a),
            config_hash: Digest(b),
            weights_hash: Digest(c),
        }
    })
}
fn trial() -> impl Strategy<Value = Trial> {
    (
        any::<u16>(),
        any::<u16>(),
        any::<bool>(),
        0u32..=1_000_000,
        any::<bool>(),
    )
        .prop_map(|(o, p, test, m, s)| Trial {
            object: o,
            position: p,
            split: if test { Split::Test } else { Split::Train },
            metric_ppm: m,
            success: s,
        })
}

/// Every kind except Genesis (which lives only at the root) and proofs (built separately).
fn body() -> impl Strategy<Value = Body> {
    prop_oneof![
        (
            key(),
            name(),
            name(),
            text(),
            any::<u64>(),
            any::<u64>(),
            cosigs()
        )
            .prop_map(|(k, n, o, r, a, b, c)| {
                Body::LabCert(LabCert {
                    lab_key: k,
                    lab_name: n,
                    org: o,
                    robot: r,
                    valid_from_ms: a,
                    valid_until_ms: b,
                    cosignatures: c,
                })
            }),
        (key(), sig(), cosigs()).prop_map(|(k, s, c)| Body::KeyRotate(KeyRotate {
            new_key: k,
            new_key_signature: s,
            cosignatures: c
        })),
        (digest(), key(), any::<u64>(), text(), cosigs()).prop_map(|(l, k, e, r, c)| Body::Revoke(
            Revoke {
                lab: LabId(l),
                key: k,
                effective_seq: e,
                reason: r,
                cosignatures: c
            }
        )),
        descriptor().prop_map(|m| Body::MethodRegister(MethodRegister { method: m })),
        (
            0u8..4,
            any::<u32>(),
            digest(),
            name(),
            digest(),
            prop::collection::btree_map(name(), text(), 0..4),
            any::<u64>(),
            prop::collection::vec(trial(), 0..40)
        )
            .prop_map(
                |(t, v, m, c, s, params, seed, trials)| Body::EvalRun(EvalRun {
                    task: Task::from_code(t).unwrap(),
                    protocol_version: v,
                    method: MethodId(m),
                    campaign: c,
                    setup_hash: Digest(s),
                    params: params
                        .into_iter()
                        .map(|(key, value)| Param { key, value })
                        .collect(),
                    seed,
                    trials,
                })
            ),
        (
            digest(),
            prop::collection::btree_set(digest(), 0..5),
            text()
        )
            .prop_map(|(m, runs, s)| Body::Attestation(Attestation {
                method: MethodId(m),
                runs: runs.into_iter().map(RecordId).collect(),
                statement: s
            })),
        prop::collection::btree_map(digest(), (any::<u64>(), digest()), 0..5).prop_map(|m| {
            Body::Witness(Witness {
                heads: m
                    .into_iter()
                    .map(|(l, (seq, id))| Head {
                        lab: LabId(l),
                        seq,
                        id: RecordId(id),
                    })
                    .collect(),
            })
        }),
    ]
}

fn header_for(fed: &SampleFederation, seq: u64, prev: [u8; 32], time_ms: u64) -> Header {
    Header {
        federation: fed.federation,
        lab: PublicKey::from(&key_from_seed(10)).lab_id(),
        seq,
        prev: if seq == 0 {
            RecordId::ZERO
        } else {
            RecordId(prev)
        },
        time_ms,
    }
}

fn signed(body: Body, seq: u64, prev: [u8; 32], time_ms: u64) -> SignedRecord {
    let fed = SampleFederation::new();
    SignedRecord::sign(
        header_for(&fed, seq, prev, time_ms),
        body,
        &key_from_seed(10),
    )
    .expect("valid body signs")
}

fn proof_record() -> SignedRecord {
    let fed = SampleFederation::new();
    let (author, _) = fed.lab(10, "org-a");
    let a = author
        .sign_at(
            5,
            RecordId([1; 32]),
            Body::MethodRegister(rb2_protocol::sample::method("x")),
            1,
        )
        .unwrap();
    let b = author
        .sign_at(
            5,
            RecordId([1; 32]),
            Body::MethodRegister(rb2_protocol::sample::method("y")),
            1,
        )
        .unwrap();
    let proof = EquivocationProof::new(author.public_key(), a.into_bytes(), b.into_bytes());
    let (reporter, _) = fed.lab(11, "org-b");
    reporter
        .sign_at(1, RecordId([2; 32]), Body::EquivocationProof(proof), 2)
        .unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 128, ..ProptestConfig::default() })]

    #[test]
    fn every_kind_round_trips(body in body(), seq in 0u64..1000, prev in digest(), t in any::<u64>()) {
        let rec = signed(body.clone(), seq, prev, t);
        let again = SignedRecord::decode(rec.bytes()).unwrap();
        prop_assert_eq!(again.body(), &body);
        prop_assert_eq!(again.bytes(), rec.bytes());
        prop_assert_eq!(again.id(), rec.id());
        prop_assert!(again.verify_strict(&PublicKey::from(&key_from_seed(10))).is_ok());
        // The body's bytes read in place are its canonical encoding.
        let mut w = rb2_protocol::codec::Writer::with_capacity(64);
        body.encode(&mut w);
        prop_assert_eq!(again.body_bytes(), &w.into_bytes()[..]);
    }

    #[test]
    fn any_flipped_bit_is_rejected(body in body(), bit in any::<prop::sample::Index>()) {
        let rec = signed(body, 3, [9; 32], 77);
        let key = PublicKey::from(&key_from_seed(10));
        let mut bytes = rec.bytes().to_vec();
        let i = bit.index(bytes.len() * 8);
        bytes[i / 8] ^= 1 << (i % 8);
        match SignedRecord::decode(&bytes) {
            Err(_) => {}
            Ok(damaged) => prop_assert!(damaged.verify_strict(&key).is_err(), "bit {} flipped still verifies", i),
        }
    }

    #[test]
    fn any_changed_byte_is_rejected(body in body(), at in any::<prop::sample::Index>(), to in any::<u8>()) {
        let rec = signed(body, 3, [9; 32], 77);
        let key = PublicKey::from(&key_from_seed(10));
        let mut bytes = rec.bytes().to_vec();
        let i = at.index(bytes.len());
        prop_assume!(bytes[i] != to);
        bytes[i] = to;
        if let Ok(damaged) = SignedRecord::decode(&bytes) {
            prop_assert!(damaged.verify_strict(&key).is_err());
        }
    }

    #[test]
    fn truncated_or_extended_bytes_are_rejected(body in body(), cut in any::<prop::sample::Index>(), extra in prop::collection::vec(any::<u8>(), 1..8)) {
        let rec = signed(body, 3, [9; 32], 77);
        let n = cut.index(rec.bytes().len());
        prop_assert!(SignedRecord::decode(&rec.bytes()[..n]).is_err());
        let mut longer = rec.bytes().to_vec();
        longer.extend_from_slice(&extra);
        prop_assert!(SignedRecord::decode(&longer).is_err());
    }

    #[test]
    fn arbitrary_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..600)) {
        let fed = SampleFederation::new();
        let v = FeedValidator::new(fed.federation, fed.genesis.clone(), PublicKey::from(&key_from_seed(10)).lab_id());
        if let Ok(rec) = SignedRecord::decode(&bytes) {
            let _ = v.check(&rec, Signature::Unchecked);
        }
    }

    #[test]
    fn hostile_edits_of_a_valid_record_never_panic(body in body(), edits in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..6)) {
        let fed = SampleFederation::new();
        let mut bytes = signed(body, 0, [0; 32], 5).into_bytes();
        for (at, b) in edits {
            let i = at.index(bytes.len());
            bytes[i] = b;
        }
        let v = FeedValidator::new(fed.federation, fed.genesis.clone(), PublicKey::from(&key_from_seed(10)).lab_id());
        if let Ok(rec) = SignedRecord::decode(&bytes) {
            let _ = v.check(&rec, Signature::Unchecked);
        }
    }
}

#[test]
fn equivocation_proof_round_trips_and_rejects_damage() {
    let rec = proof_record();
    assert_eq!(SignedRecord::decode(rec.bytes()).unwrap(), rec);
    let mut bytes = rec.bytes().to_vec();
    for i in (0..bytes.len()).step_by(97) {
        bytes[i] ^= 0x10;
        if let Ok(d) = SignedRecord::decode(&bytes) {
            assert!(
                d.verify_strict(&PublicKey::from(&key_from_seed(11)))
                    .is_err(),
                "byte {i}"
            );
        }
        bytes[i] ^= 0x10;
    }
}

#[test]
fn non_canonical_encodings_are_rejected() {
    // An EvalRun whose parameters are out of order has no canonical encoding: signing refuses it.
    let fed = SampleFederation::new();
    let mut run = rb2_protocol::sample::eval_run(&rb2_protocol::sample::method("m").method, 1);
    run.params.reverse();
    let err = SignedRecord::sign(
        header_for(&fed, 0, [0; 32], 1),
        Body::EvalRun(run.clone()),
        &key_from_seed(10),
    );
    assert!(err.is_err());
    // ... and hand-made bytes with that order are refused by the decoder, naming the offset.
    run.params.reverse();
    let good = SignedRecord::sign(
        header_for(&fed, 0, [0; 32], 1),
        Body::EvalRun(run),
        &key_from_seed(10),
    )
    .unwrap();
    let bytes = good.bytes().to_vec();
    let (a, b) = (b"camera".as_slice(), b"lighting".as_slice());
    let pa = bytes.windows(a.len()).position(|w| w == a).unwrap();
    let pb = bytes.windows(b.len()).position(|w| w == b).unwrap();
    // Swap the two parameter entries in place (the camera entry precedes lighting).
    let entry_a_len = 4
        + a.len()
        + 4
        + u32::from_le_bytes(bytes[pa + a.len()..pa + a.len() + 4].try_into().unwrap()) as usize;
    let entry_b_len = 4
        + b.len()
        + 4
        + u32::from_le_bytes(bytes[pb + b.len()..pb + b.len() + 4].try_into().unwrap()) as usize;
    let (sa, sb) = (pa - 4, pb - 4);
    let mut swapped = bytes[..sa].to_vec();
    swapped.extend_from_slice(&bytes[sb..sb + entry_b_len]);
    swapped.extend_from_slice(&bytes[sa..sa + entry_a_len]);
    swapped.extend_from_slice(&bytes[sb + entry_b_len..]);
    assert_eq!(swapped.len(), bytes.len());
    let err = SignedRecord::decode(&swapped).unwrap_err();
    assert!(err.to_string().contains("not canonical"), "{err}");
    assert_eq!(err.offset, sa + entry_b_len);
}

#[test]
fn unknown_version_and_kind_are_typed_errors() {
    let rec = signed(
        Body::MethodRegister(rb2_protocol::sample::method("m")),
        1,
        [3; 32],
        1,
    );
    let mut v = rec.bytes().to_vec();
    v[7] = 2;
    let err = SignedRecord::decode(&v).unwrap_err();
    assert_eq!(err.offset, 7);
    assert!(err.to_string().contains("unknown version 2"), "{err}");
    let mut k = rec.bytes().to_vec();
    let kind_at = 7 + 2 + 32 + 32 + 8 + 32 + 8;
    k[kind_at] = 200;
    let err = SignedRecord::decode(&k).unwrap_err();
    assert_eq!(err.offset, kind_at);
    assert!(err.to_string().contains("unknown kind 200"), "{err}");
}

#[test]
fn overlong_lengths_are_rejected_with_their_offset() {
    let rec = signed(
        Body::MethodRegister(rb2_protocol::sample::method("m")),
        1,
        [3; 32],
        1,
    );
    let mut v = rec.bytes().to_vec();
    let len_at = 7 + 2 + 32 + 32 + 8 + 32 + 8 + 1;
    v[len_at..len_at + 4].copy_from_slice(&u32::MAX.to_le_bytes());
    let err = SignedRecord::decode(&v).unwrap_err();
    assert_eq!(err.offset, len_at);
    // A body length one too long runs into the signature and leaves it short.
    let mut w = rec.bytes().to_vec();
    let n = u32::from_le_bytes(w[len_at..len_at + 4].try_into().unwrap());
    w[len_at..len_at + 4].copy_from_slice(&(n + 1).to_le_bytes());
    assert!(SignedRecord::decode(&w).is_err());
}
