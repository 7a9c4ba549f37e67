//! The record bodies (DESIGN §3): one module per kind, each with its canonical encoding.
//!
//! Every body decodes strictly (the `Canonical` trait): values outside their allowed range,
//! unsorted sets and trailing bytes are typed errors, never a silently different value.

mod attestation;
mod cert;
mod equivocation;
mod eval;
mod genesis;
mod method;
mod witness;

pub use attestation::Attestation;
pub use cert::{CertError, Cosignature, KeyRotate, LabCert, Revoke, verify_cosignatures};
pub use equivocation::{Equivocation, EquivocationProof, ProofError};
pub use eval::{EvalRun, Param, Trial};
pub use genesis::{Genesis, ReducedTestSet, RegistrationCap};
pub use method::{MethodDescriptor, MethodRegister};
pub use witness::{Head, Witness};

use serde::Serialize;

use crate::codec::{DecodeError, Problem, Reader, Writer};
use crate::ids::Digest;
use crate::keys::PublicKey;

/// Longest name-like string (method, org, lab, campaign, parameter key): 256 bytes.
pub const MAX_NAME: usize = 256;
/// Longest free-text string (robot description, reasons, statements): 16 KiB.
pub const MAX_TEXT: usize = 16 * 1024;
/// Most trials in one EvalRun.
pub const MAX_TRIALS: usize = 65_536;
/// Most elements in any other sequence.
pub const MAX_ITEMS: usize = 4_096;

/// A value with exactly one canonical byte string.
pub trait Canonical: Sized {
    fn encode(&self, w: &mut Writer);
    fn decode(r: &mut Reader<'_>) -> Result<Self, DecodeError>;

    fn to_bytes(&self) -> Vec<u8> {
        let mut w = Writer::new();
        self.encode(&mut w);
        w.into_bytes()
    }
}

/// The kind byte of an envelope.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
pub enum Kind {
    Genesis = 1,
    LabCert = 2,
    KeyRotate = 3,
    Revoke = 4,
    MethodRegister = 5,
    EvalRun = 6,
    Attestation = 7,
    Witness = 8,
    EquivocationProof = 9,
}

impl Kind {
    pub const ALL: [Kind; 9] = [
        Kind::Genesis,
        Kind::LabCert,
        Kind::KeyRotate,
        Kind::Revoke,
        Kind::MethodRegister,
        Kind::EvalRun,
        Kind::Attestation,
        Kind::Witness,
        Kind::EquivocationProof,
    ];

    pub fn from_code(code: u8) -> Option<Kind> {
        Kind::ALL.into_iter().find(|k| *k as u8 == code)
    }
}

/// A decoded record body.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
#[serde(tag = "kind", content = "body")]
pub enum Body {
    Genesis(Genesis),
    LabCert(LabCert),
    KeyRotate(KeyRotate),
    Revoke(Revoke),
    MethodRegister(MethodRegister),
    EvalRun(EvalRun),
    Attestation(Attestation),
    Witness(Witness),
    EquivocationProof(EquivocationProof),
}

impl Body {
    pub fn kind(&self) -> Kind {
        match self {
            Body::Genesis(_) => Kind::Genesis,
            Body::LabCert(_) => Kind::LabCert,
            Body::KeyRotate(_) => Kind::KeyRotate,
            Body::Revoke(_) => Kind::Revoke,
            Body::MethodRegister(_) => Kind::MethodRegister,
            Body::EvalRun(_) => Kind::EvalRun,
            Body::Attestation(_) => Kind::Attestation,
            Body::Witness(_) => Kind::Witness,
            Body::EquivocationProof(_) => Kind::EquivocationProof,
        }
    }

    pub fn encode(&self, w: &mut Writer) {
        match self {
            Body::Genesis(b) => b.encode(w),
            Body::LabCert(b) => b.encode(w),
            Body::KeyRotate(b) => b.encode(w),
            Body::Revoke(b) => b.encode(w),
            Body::MethodRegister(b) => b.encode(w),
            Body::EvalRun(b) => b.encode(w),
            Body::Attestation(b) => b.encode(w),
            Body::Witness(b) => b.encode(w),
            Body::EquivocationProof(b) => b.encode(w),
        }
    }

    /// Decodes a body of `kind` that must fill `r` exactly.
    pub fn decode(kind: Kind, r: &mut Reader<'_>) -> Result<Body, DecodeError> {
        let body = match kind {
            Kind::Genesis => Body::Genesis(Genesis::decode(r)?),
            Kind::LabCert => Body::LabCert(LabCert::decode(r)?),
            Kind::KeyRotate => Body::KeyRotate(KeyRotate::decode(r)?),
            Kind::Revoke => Body::Revoke(Revoke::decode(r)?),
            Kind::MethodRegister => Body::MethodRegister(MethodRegister::decode(r)?),
            Kind::EvalRun => Body::EvalRun(EvalRun::decode(r)?),
            Kind::Attestation => Body::Attestation(Attestation::decode(r)?),
            Kind::Witness => Body::Witness(Witness::decode(r)?),
            Kind::EquivocationProof => Body::EquivocationProof(EquivocationProof::decode(r)?),
        };
        r.finish("the end of the record body")?;
        Ok(body)
    }
}

pub(crate) fn put_key(w: &mut Writer, key: &PublicKey) {
    w.raw(key.as_bytes());
}

pub(crate) fn get_key(
    r: &mut Reader<'_>,
    expected: &'static str,
) -> Result<PublicKey, DecodeError> {
    let at = r.offset();
    let bytes = r.array::<32>(expected)?;
    PublicKey::from_bytes(&bytes)
        .map_err(|e| r.error_at(at, expected, Problem::Invalid(e.to_string())))
}

pub(crate) fn get_digest(
    r: &mut Reader<'_>,
    expected: &'static str,
) -> Result<Digest, DecodeError> {
    Ok(Digest(r.array::<32>(expected)?))
}

pub(crate) fn put_sig(w: &mut Writer, sig: &ed25519_dalek::Signature) {
    w.raw(&sig.to_bytes());
}

pub(crate) fn get_sig(
    r: &mut Reader<'_>,
    expected: &'static str,
) -> Result<ed25519_dalek::Signature, DecodeError> {
    Ok(ed25519_dalek::Signature::from_bytes(
        &r.array::<64>(expected)?,
    ))
}

/// A name-like string: non-empty, at most `MAX_NAME` bytes, no control characters.
pub(crate) fn get_name(r: &mut Reader<'_>, expected: &'static str) -> Result<String, DecodeError> {
    let at = r.offset();
    let s = r.string(MAX_NAME, expected)?;
    if let Err(why) = check_name(&s) {
        return Err(r.error_at(at, expected, Problem::Invalid(why)));
    }
    Ok(s)
}

/// The rule for name-like strings, shared by the decoder and by builders that validate
/// user input before signing.
pub fn check_name(s: &str) -> Result<(), String> {
    if s.is_empty() {
        return Err("an empty name".into());
    }
    if s.len() > MAX_NAME {
        return Err(format!("a name of {} bytes (at most {MAX_NAME})", s.len()));
    }
    if s.chars().any(char::is_control) {
        return Err(format!("a name with control characters: {s:?}"));
    }
    if let Some(c) = s.chars().find(|c| is_format_or_separator(*c)) {
        return Err(format!(
            "a name with the invisible character U+{:04X} (format, bidi and line-separator \
             characters are refused, so a name reads as what it is): {s:?}",
            u32::from(c)
        ));
    }
    Ok(())
}

/// Unicode's format characters (general category Cf, Unicode 15: bidi embeddings, overrides
/// and isolates, zero-width spaces and joiners, the BOM, invisible operators, tag
/// characters…) and the line and paragraph separators (Zl, Zp): characters that change how
/// the text around them is shown, or show nothing, so a name holding one can pass for
/// another (`"BC-Open\u{202E}"`).
pub fn is_format_or_separator(c: char) -> bool {
    matches!(
        u32::from(c),
        0x00AD
            | 0x0600..=0x0605
            | 0x061C
            | 0x06DD
            | 0x070F
            | 0x0890..=0x0891
            | 0x08E2
            | 0x180E
            | 0x200B..=0x200F
            | 0x2028..=0x202E
            | 0x2060..=0x2064
            | 0x2066..=0x206F
            | 0xFEFF
            | 0xFFF9..=0xFFFB
            | 0x110BD
            | 0x110CD
            | 0x13430..=0x1343F
            | 0x1BCA0..=0x1BCA3
            | 0x1D173..=0x1D17A
            | 0xE0001
            | 0xE0020..=0xE007F
    )
}

pub(crate) mod hex_bytes {
    use serde::Serializer;
    pub fn serialize<S: Serializer>(b: &[u8], s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&hex::encode(b))
    }
}

#[cfg(test)]
mod name_tests {
    use super::check_name;

    #[test]
    fn names_with_invisible_or_reordering_characters_are_refused() {
        for bad in [
            "BC-Open\u{202E}nepO",
            "a\u{200B}b",
            "x\u{2028}y",
            "\u{FEFF}bom",
            "tag\u{E0041}",
            "iso\u{2067}late",
            "soft\u{00AD}hyphen",
        ] {
            let why = check_name(bad).unwrap_err();
            assert!(why.contains("invisible character"), "{bad:?}: {why}");
        }
        for good in [
            "BC-Open",
            "Université de Montréal",
            "東京大学",
            "MOReL v2 (α=0.1)",
        ] {
            assert!(check_name(good).is_ok(), "{good:?}");
        }
    }
}

#[cfg(test)]
mod genesis_tests {
    use super::{Body, Genesis, ReducedTestSet, RegistrationCap};
    use crate::author::{BaselinePreset, genesis_body, key_from_seed};
    use crate::codec::{Reader, Writer};
    use crate::keys::PublicKey;
    use crate::task::Task;

    fn genesis() -> Genesis {
        let keys: Vec<PublicKey> = (0..2u8)
            .map(|i| PublicKey::from(&key_from_seed(i)))
            .collect();
        genesis_body("t", &keys, 2, BaselinePreset::Cpu)
    }

    fn encode(g: &Genesis) -> Vec<u8> {
        let mut w = Writer::new();
        super::Canonical::encode(g, &mut w);
        w.into_bytes()
    }

    fn decode(bytes: &[u8]) -> Result<Genesis, crate::codec::DecodeError> {
        let mut r = Reader::new(bytes);
        let g = <Genesis as super::Canonical>::decode(&mut r)?;
        r.finish("the end")?;
        Ok(g)
    }

    #[test]
    fn a_reduced_protocol_round_trips_and_an_rb2_genesis_keeps_its_bytes() {
        let full = genesis();
        let full_bytes = encode(&full);
        let mut reduced = full.clone();
        reduced.reduced_protocol = vec![
            ReducedTestSet {
                task: Task::Pouring,
                test_instances: 12,
            },
            ReducedTestSet {
                task: Task::Zipping,
                test_instances: 9,
            },
        ];
        reduced.validate().unwrap();
        let bytes = encode(&reduced);
        // The field is appended: the full protocol's bytes are a prefix, unchanged.
        assert_eq!(&bytes[..full_bytes.len()], &full_bytes[..]);
        assert_eq!(decode(&bytes).unwrap(), reduced);
        assert_eq!(decode(&full_bytes).unwrap(), full);
        assert_eq!(reduced.protocol(Task::Pouring).test_trials(), 12);
        assert_eq!(reduced.protocol(Task::Pouring).min_test_trials, 6);
        assert_eq!(reduced.protocol(Task::Scooping), Task::Scooping.protocol());
        let _ = Body::Genesis(reduced);
    }

    #[test]
    fn a_bad_reduced_protocol_is_refused_by_name() {
        let full_bytes = encode(&genesis());
        let with = |tail: &[u8]| {
            let mut b = full_bytes.clone();
            b.extend_from_slice(tail);
            decode(&b).map(|_| ()).unwrap_err().to_string()
        };
        let entry = |task: u8, n: u32| {
            let mut v = vec![task];
            v.extend_from_slice(&n.to_le_bytes());
            v
        };
        let list = |entries: &[Vec<u8>]| {
            let mut v = (entries.len() as u32).to_le_bytes().to_vec();
            entries.iter().for_each(|e| v.extend_from_slice(e));
            v
        };
        // Present but empty: a second encoding of "full protocol".
        let e = with(&list(&[]));
        assert!(e.contains("present but empty"), "{e}");
        let e = with(&list(&[entry(9, 5)]));
        assert!(e.contains("task code"), "{e}");
        // The whole pouring set (120), and nothing.
        for n in [120, 0] {
            let e = with(&list(&[entry(0, n)]));
            assert!(e.contains("reduced test set"), "{e}");
        }
        let e = with(&list(&[entry(2, 9), entry(0, 9)]));
        assert!(e.contains("strictly increasing"), "{e}");
        let mut g = genesis();
        g.reduced_protocol = vec![ReducedTestSet {
            task: Task::Insertion,
            test_instances: 60,
        }];
        assert!(g.validate().unwrap_err().contains("insertion"));
    }

    #[test]
    fn a_registration_cap_round_trips_after_the_reduced_sets_and_is_checked() {
        let full = genesis();
        let full_bytes = encode(&full);
        let cap = RegistrationCap {
            methods: 20,
            period_ms: 86_400_000,
        };
        // Without reduced test sets: an empty list, then the cap.
        let mut capped = full.clone();
        capped.registration_cap = Some(cap);
        capped.validate().unwrap();
        let bytes = encode(&capped);
        assert_eq!(&bytes[..full_bytes.len()], &full_bytes[..]);
        assert_eq!(bytes.len(), full_bytes.len() + 4 + 4 + 8);
        assert_eq!(decode(&bytes).unwrap(), capped);
        // With them.
        capped.reduced_protocol = vec![ReducedTestSet {
            task: Task::Pouring,
            test_instances: 12,
        }];
        assert_eq!(decode(&encode(&capped)).unwrap(), capped);
        // A zero cap, a period under a second, and a truncated cap are refused by name.
        for (methods, period_ms) in [(0u32, 86_400_000u64), (5, 999)] {
            let mut b = full_bytes.clone();
            b.extend_from_slice(&0u32.to_le_bytes());
            b.extend_from_slice(&methods.to_le_bytes());
            b.extend_from_slice(&period_ms.to_le_bytes());
            let e = decode(&b).unwrap_err().to_string();
            assert!(e.contains("registration cap"), "{e}");
        }
        let mut b = full_bytes.clone();
        b.extend_from_slice(&0u32.to_le_bytes());
        b.extend_from_slice(&5u32.to_le_bytes());
        let e = decode(&b).unwrap_err().to_string();
        assert!(e.contains("registration cap's period"), "{e}");
        // The command line's spelling.
        assert_eq!("20/day".parse::<RegistrationCap>(), Ok(cap));
        assert_eq!(
            "5/2h"
                .parse::<RegistrationCap>()
                .map(|c| (c.methods, c.period_ms)),
            Ok((5, 7_200_000))
        );
        for bad in ["20", "x/day", "20/fortnight", "0/day", "3/0s", "5/"] {
            assert!(bad.parse::<RegistrationCap>().is_err(), "{bad}");
        }
    }
}
