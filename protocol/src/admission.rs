//! Root approvals as files that travel between people: a lab's certificate request, and a
//! lab's request to replace its key.
//!
//! A lab writes the request (`rb2 lab init`, `rb2 lab rotate-key`); each root key holder, on
//! their own offline machine, checks it and adds their cosignature (`rb2 federation admit`);
//! once k of the n root keys have signed, the lab turns it into a record of its feed
//! (`rb2 lab install-cert`: record 0; `rb2 lab install-key`: a `KeyRotate`). The same JSON
//! carries the request and the accumulated cosignatures, so the roots can sign one after
//! another in any order and no one needs more than their own key. Every step re-verifies what
//! the earlier steps added.
//!
//! ```json
//! {"kind": "rb2-cert-request", "federation_id": "<hex>", "lab_id": "<hex>",
//!  "lab_key": "<hex>", "lab_name": "…", "org": "…", "robot": "…",
//!  "valid_from_ms": 0, "valid_until_ms": 0,
//!  "cosignatures": [{"root_index": 0, "signature": "<hex>"}]}
//! {"kind": "rb2-rotate-request", "federation_id": "<hex>", "lab_id": "<hex>",
//!  "new_key": "<hex>", "new_key_signature": "<hex>", "cosignatures": […]}
//! ```

// Parses input a peer, a web page or a file controls: no index or slice may panic.
#![deny(clippy::indexing_slicing, clippy::string_slice)]

use crate::author::{Author, CertRequest, cosign, root_index};
use crate::body::{Body, CertError, Cosignature, Genesis, KeyRotate, LabCert, check_name};
use crate::ids::{FederationId, LabId};
use crate::keys::PublicKey;
use crate::record::{BuildError, SignedRecord};
use ed25519_dalek::{Signature, Signer, SigningKey};
use serde::{Deserialize, Serialize};

/// The `kind` of a certificate request file.
pub const CERT_KIND: &str = "rb2-cert-request";
/// The `kind` of a key rotation request file.
pub const ROTATE_KIND: &str = "rb2-rotate-request";

/// Why a request cannot be signed or installed.
#[derive(Debug, thiserror::Error)]
pub enum AdmissionError {
    #[error("not an approval request: {0}")]
    Format(String),
    #[error("the genesis file holds a {0} record, not a genesis")]
    NotGenesis(String),
    #[error("the request is for federation {request}, the genesis is of {genesis}")]
    OtherFederation { request: String, genesis: String },
    #[error("lab_id {claimed} is not derived from lab_key (that would be {derived})")]
    LabIdMismatch { claimed: String, derived: String },
    #[error("invalid {field}: {why}")]
    Field { field: &'static str, why: String },
    #[error("cosignature #{index}: {why}")]
    BadCosignature { index: usize, why: String },
    #[error("the key {0} is not a root key of this federation")]
    NotRoot(String),
    #[error("the request is for lab key {request}, this lab's key is {lab}")]
    OtherKey { request: String, lab: String },
    #[error("the request is for lab {request}, this is lab {lab}")]
    OtherLab { request: String, lab: String },
    #[error("this is a {found}, not a {expected}")]
    WrongKind {
        found: &'static str,
        expected: &'static str,
    },
    #[error("not yet approved: {0}")]
    NotApproved(CertError),
    #[error(
        "the certificate is valid from {from_ms} to {until_ms} (ms since epoch), not now ({now_ms})"
    )]
    NotValidNow {
        from_ms: u64,
        until_ms: u64,
        now_ms: u64,
    },
    #[error("cannot sign the record: {0}")]
    Build(#[from] BuildError),
}

#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct CosignatureJson {
    root_index: u8,
    signature: String,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct CertFile {
    kind: String,
    federation_id: FederationId,
    lab_id: LabId,
    lab_key: PublicKey,
    lab_name: String,
    org: String,
    robot: String,
    valid_from_ms: u64,
    valid_until_ms: u64,
    #[serde(default)]
    cosignatures: Vec<CosignatureJson>,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RotateFile {
    kind: String,
    federation_id: FederationId,
    lab_id: LabId,
    new_key: PublicKey,
    new_key_signature: String,
    #[serde(default)]
    cosignatures: Vec<CosignatureJson>,
}

/// What the roots are asked to approve.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Subject {
    /// Admission of a lab (the certificate; its cosignatures are the request's).
    Cert(LabCert),
    /// A lab's new signing key, which proves possession by signing the rotation message.
    Rotation {
        lab: LabId,
        new_key: PublicKey,
        new_key_signature: Signature,
    },
}

/// A request and the cosignatures gathered so far (sorted by root index, one per root).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Request {
    pub federation: FederationId,
    pub subject: Subject,
    pub cosignatures: Vec<Cosignature>,
}

/// How far a request is along: which roots signed, and whether that is enough.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Approval {
    pub kind: &'static str,
    pub lab_id: LabId,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lab_name: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub org: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub robot: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub valid_from_ms: Option<u64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub valid_until_ms: Option<u64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub new_key: Option<PublicKey>,
    /// Root indexes (into the genesis's root keys) that have signed.
    pub signed_by: Vec<u8>,
    pub threshold: u8,
    pub root_keys: usize,
    pub complete: bool,
}

impl Approval {
    /// One line for the person about to sign: what they approve.
    pub fn describe(&self) -> String {
        match self.kind {
            CERT_KIND => format!(
                "admission of lab {} ({}) of org {:?}, robot {:?}",
                self.lab_name.as_deref().unwrap_or("?"),
                self.lab_id,
                self.org.as_deref().unwrap_or("?"),
                self.robot.as_deref().unwrap_or("?"),
            ),
            _ => format!(
                "new signing key {} for lab {}",
                self.new_key
                    .map(|k| hex::encode(k.as_bytes()))
                    .unwrap_or_default(),
                self.lab_id
            ),
        }
    }
}

fn parse_cosignatures(list: &[CosignatureJson]) -> Result<Vec<Cosignature>, AdmissionError> {
    let mut out = Vec::with_capacity(list.len());
    for (index, c) in list.iter().enumerate() {
        out.push(Cosignature {
            root_index: c.root_index,
            signature: parse_signature(&c.signature).ok_or_else(|| {
                AdmissionError::BadCosignature {
                    index,
                    why: "signature is not 64 bytes of hex".into(),
                }
            })?,
        });
    }
    if !crate::codec::strictly_increasing(&out, |c| c.root_index) {
        return Err(AdmissionError::Format(
            "cosignatures must be sorted by root_index, one per root".into(),
        ));
    }
    Ok(out)
}

fn parse_signature(text: &str) -> Option<Signature> {
    let bytes: [u8; 64] = hex::decode(text).ok()?.try_into().ok()?;
    Some(Signature::from_bytes(&bytes))
}

fn cosignatures_json(list: &[Cosignature]) -> Vec<CosignatureJson> {
    list.iter()
        .map(|s| CosignatureJson {
            root_index: s.root_index,
            signature: hex::encode(s.signature.to_bytes()),
        })
        .collect()
}

fn format_err(e: serde_json::Error) -> AdmissionError {
    AdmissionError::Format(e.to_string())
}

impl Request {
    /// A new, unsigned request of `req.lab_key` to join `federation`.
    pub fn cert(federation: FederationId, req: &CertRequest) -> Result<Request, AdmissionError> {
        let r = Request {
            federation,
            subject: Subject::Cert(req.unsigned()),
            cosignatures: Vec::new(),
        };
        r.check_fields()?;
        Ok(r)
    }

    /// A new, unsigned request to make `new_key` the signing key of `lab`.
    pub fn rotation(federation: FederationId, lab: LabId, new_key: &SigningKey) -> Request {
        let public = PublicKey::from(new_key);
        let message = KeyRotate::signing_message(&federation, &lab, &public);
        Request {
            federation,
            subject: Subject::Rotation {
                lab,
                new_key: public,
                new_key_signature: new_key.sign(&message),
            },
            cosignatures: Vec::new(),
        }
    }

    pub fn kind(&self) -> &'static str {
        match self.subject {
            Subject::Cert(_) => CERT_KIND,
            Subject::Rotation { .. } => ROTATE_KIND,
        }
    }

    pub fn lab_id(&self) -> LabId {
        match &self.subject {
            Subject::Cert(c) => c.lab_id(),
            Subject::Rotation { lab, .. } => *lab,
        }
    }

    /// What each root signs.
    fn message(&self) -> Vec<u8> {
        match &self.subject {
            Subject::Cert(c) => c.signing_message(&self.federation),
            Subject::Rotation { lab, new_key, .. } => {
                KeyRotate::signing_message(&self.federation, lab, new_key)
            }
        }
    }

    /// Parses a request file and checks everything that does not need the genesis.
    pub fn from_json(text: &str) -> Result<Request, AdmissionError> {
        let v: serde_json::Value = serde_json::from_str(text).map_err(format_err)?;
        let r = match v.get("kind").and_then(|k| k.as_str()) {
            Some(CERT_KIND) => {
                let f: CertFile = serde_json::from_value(v).map_err(format_err)?;
                if f.lab_key.lab_id() != f.lab_id {
                    return Err(AdmissionError::LabIdMismatch {
                        claimed: f.lab_id.to_hex(),
                        derived: f.lab_key.lab_id().to_hex(),
                    });
                }
                Request {
                    federation: f.federation_id,
                    cosignatures: parse_cosignatures(&f.cosignatures)?,
                    subject: Subject::Cert(LabCert {
                        lab_key: f.lab_key,
                        lab_name: f.lab_name,
                        org: f.org,
                        robot: f.robot,
                        valid_from_ms: f.valid_from_ms,
                        valid_until_ms: f.valid_until_ms,
                        cosignatures: Vec::new(),
                    }),
                }
            }
            Some(ROTATE_KIND) => {
                let f: RotateFile = serde_json::from_value(v).map_err(format_err)?;
                Request {
                    federation: f.federation_id,
                    cosignatures: parse_cosignatures(&f.cosignatures)?,
                    subject: Subject::Rotation {
                        lab: f.lab_id,
                        new_key: f.new_key,
                        new_key_signature: parse_signature(&f.new_key_signature).ok_or(
                            AdmissionError::Field {
                                field: "new_key_signature",
                                why: "not 64 bytes of hex".into(),
                            },
                        )?,
                    },
                }
            }
            other => {
                return Err(AdmissionError::Format(format!(
                    "kind is {other:?}, expected {CERT_KIND:?} or {ROTATE_KIND:?}"
                )));
            }
        };
        r.check_fields()?;
        Ok(r)
    }

    pub fn to_json(&self) -> String {
        let cosignatures = cosignatures_json(&self.cosignatures);
        let text = match &self.subject {
            Subject::Cert(c) => serde_json::to_string_pretty(&CertFile {
                kind: CERT_KIND.into(),
                federation_id: self.federation,
                lab_id: c.lab_id(),
                lab_key: c.lab_key,
                lab_name: c.lab_name.clone(),
                org: c.org.clone(),
                robot: c.robot.clone(),
                valid_from_ms: c.valid_from_ms,
                valid_until_ms: c.valid_until_ms,
                cosignatures,
            }),
            Subject::Rotation {
                lab,
                new_key,
                new_key_signature,
            } => serde_json::to_string_pretty(&RotateFile {
                kind: ROTATE_KIND.into(),
                federation_id: self.federation,
                lab_id: *lab,
                new_key: *new_key,
                new_key_signature: hex::encode(new_key_signature.to_bytes()),
                cosignatures,
            }),
        };
        // These structs hold only strings, integers and hex; serde_json cannot fail on them.
        text.unwrap_or_default() + "\n"
    }

    fn check_fields(&self) -> Result<(), AdmissionError> {
        match &self.subject {
            Subject::Cert(c) => {
                for (field, v) in [("lab_name", &c.lab_name), ("org", &c.org)] {
                    check_name(v).map_err(|why| AdmissionError::Field { field, why })?;
                }
                if c.robot.chars().any(char::is_control) || c.robot.len() > 4096 {
                    return Err(AdmissionError::Field {
                        field: "robot",
                        why: "at most 4096 bytes, no control characters".into(),
                    });
                }
                if c.valid_until_ms <= c.valid_from_ms {
                    return Err(AdmissionError::Field {
                        field: "valid_until_ms",
                        why: format!(
                            "{} is not after valid_from_ms {}",
                            c.valid_until_ms, c.valid_from_ms
                        ),
                    });
                }
            }
            Subject::Rotation {
                new_key,
                new_key_signature,
                ..
            } => {
                // The new key must prove possession before any root spends a signature on it.
                new_key
                    .verify_strict(&self.message(), new_key_signature)
                    .map_err(|_| AdmissionError::Field {
                        field: "new_key_signature",
                        why: "the new key's signature of the rotation does not verify".into(),
                    })?;
            }
        }
        Ok(())
    }

    /// Checks the request belongs to `genesis`'s federation and every cosignature on it
    /// verifies; returns how far the approval is.
    pub fn approval(&self, genesis: &SignedRecord) -> Result<Approval, AdmissionError> {
        let g = genesis_of(genesis)?;
        if self.federation != genesis.federation() {
            return Err(AdmissionError::OtherFederation {
                request: self.federation.to_hex(),
                genesis: genesis.federation().to_hex(),
            });
        }
        let message = self.message();
        for (index, c) in self.cosignatures.iter().enumerate() {
            let key = g.root_keys.get(usize::from(c.root_index)).ok_or_else(|| {
                AdmissionError::BadCosignature {
                    index,
                    why: format!(
                        "root #{} does not exist ({} root keys)",
                        c.root_index,
                        g.root_keys.len()
                    ),
                }
            })?;
            key.verify_strict(&message, &c.signature).map_err(|_| {
                AdmissionError::BadCosignature {
                    index,
                    why: format!("root #{}'s signature does not verify", c.root_index),
                }
            })?;
        }
        let signed_by: Vec<u8> = self.cosignatures.iter().map(|s| s.root_index).collect();
        let cert = match &self.subject {
            Subject::Cert(c) => Some(c),
            Subject::Rotation { .. } => None,
        };
        Ok(Approval {
            kind: self.kind(),
            lab_id: self.lab_id(),
            lab_name: cert.map(|c| c.lab_name.clone()),
            org: cert.map(|c| c.org.clone()),
            robot: cert.map(|c| c.robot.clone()),
            valid_from_ms: cert.map(|c| c.valid_from_ms),
            valid_until_ms: cert.map(|c| c.valid_until_ms),
            new_key: match &self.subject {
                Subject::Rotation { new_key, .. } => Some(*new_key),
                Subject::Cert(_) => None,
            },
            complete: signed_by.len() >= usize::from(g.threshold),
            signed_by,
            threshold: g.threshold,
            root_keys: g.root_keys.len(),
        })
    }

    /// Root side: adds the cosignature of each of `roots` (after checking the ones already
    /// there). Signing twice with the same key changes nothing.
    pub fn admit(
        &mut self,
        genesis: &SignedRecord,
        roots: &[SigningKey],
    ) -> Result<Approval, AdmissionError> {
        self.approval(genesis)?;
        let g = genesis_of(genesis)?;
        for k in roots {
            if root_index(g, &PublicKey::from(k)).is_none() {
                return Err(AdmissionError::NotRoot(hex::encode(
                    PublicKey::from(k).as_bytes(),
                )));
            }
        }
        let refs: Vec<&SigningKey> = roots.iter().collect();
        let mut all = self.cosignatures.clone();
        all.extend(cosign(g, &refs, &self.message()));
        all.sort_by_key(|c| c.root_index);
        all.dedup_by_key(|c| c.root_index);
        self.cosignatures = all;
        self.approval(genesis)
    }

    /// k valid cosignatures, or why not.
    fn approved(&self, genesis: &SignedRecord) -> Result<(), AdmissionError> {
        let a = self.approval(genesis)?;
        if a.complete {
            return Ok(());
        }
        Err(AdmissionError::NotApproved(CertError::BelowThreshold {
            got: a.signed_by.len(),
            need: usize::from(a.threshold),
        }))
    }

    /// Lab side of admission: the approved certificate as record 0 of the lab's feed,
    /// signed by `key` at `now_ms` (which the certificate must cover).
    pub fn install_cert(
        &self,
        genesis: &SignedRecord,
        key: &SigningKey,
        now_ms: u64,
    ) -> Result<SignedRecord, AdmissionError> {
        let Subject::Cert(cert) = &self.subject else {
            return Err(AdmissionError::WrongKind {
                found: self.kind(),
                expected: CERT_KIND,
            });
        };
        self.approved(genesis)?;
        if PublicKey::from(key) != cert.lab_key {
            return Err(AdmissionError::OtherKey {
                request: hex::encode(cert.lab_key.as_bytes()),
                lab: hex::encode(PublicKey::from(key).as_bytes()),
            });
        }
        if !cert.valid_at(now_ms) {
            return Err(AdmissionError::NotValidNow {
                from_ms: cert.valid_from_ms,
                until_ms: cert.valid_until_ms,
                now_ms,
            });
        }
        let mut cert = cert.clone();
        cert.cosignatures = self.cosignatures.clone();
        Ok(Author::new(self.federation, key.clone()).append(Body::LabCert(cert), now_ms)?)
    }

    /// Lab side of rotation: the approved `KeyRotate` body for `lab`'s feed (the caller signs
    /// it with the key in force and switches to the new key after it).
    pub fn key_rotate(
        &self,
        genesis: &SignedRecord,
        lab: &LabId,
    ) -> Result<(KeyRotate, PublicKey), AdmissionError> {
        let Subject::Rotation {
            lab: for_lab,
            new_key,
            new_key_signature,
        } = &self.subject
        else {
            return Err(AdmissionError::WrongKind {
                found: self.kind(),
                expected: ROTATE_KIND,
            });
        };
        if for_lab != lab {
            return Err(AdmissionError::OtherLab {
                request: for_lab.to_hex(),
                lab: lab.to_hex(),
            });
        }
        self.approved(genesis)?;
        Ok((
            KeyRotate {
                new_key: *new_key,
                new_key_signature: *new_key_signature,
                cosignatures: self.cosignatures.clone(),
            },
            *new_key,
        ))
    }
}

fn genesis_of(rec: &SignedRecord) -> Result<&Genesis, AdmissionError> {
    match rec.body() {
        Body::Genesis(g) => Ok(g),
        other => Err(AdmissionError::NotGenesis(format!("{:?}", other.kind()))),
    }
}

#[cfg(test)]
#[allow(clippy::indexing_slicing)]
mod tests {
    use super::*;
    use crate::author::{BaselinePreset, genesis_body, key_from_seed};

    fn fixture() -> (SignedRecord, Vec<SigningKey>, SigningKey, Request) {
        let roots: Vec<SigningKey> = (1..=3).map(key_from_seed).collect();
        let pubs: Vec<PublicKey> = roots.iter().map(PublicKey::from).collect();
        let genesis = SignedRecord::genesis(
            genesis_body("t", &pubs, 2, BaselinePreset::Cpu),
            &roots[0],
            1,
        )
        .unwrap();
        let lab = key_from_seed(9);
        let req = Request::cert(
            genesis.federation(),
            &CertRequest {
                lab_key: PublicKey::from(&lab),
                lab_name: "lab-x".into(),
                org: "org-x".into(),
                robot: "Franka Panda".into(),
                valid_from_ms: 10,
                valid_until_ms: 1_000_000,
            },
        )
        .unwrap();
        (genesis, roots, lab, req)
    }

    #[test]
    fn roots_sign_one_after_another_through_the_file() {
        let (genesis, roots, lab, req) = fixture();
        let g = genesis_of(&genesis).unwrap();
        let index = |k: &SigningKey| root_index(g, &PublicKey::from(k)).unwrap();
        let mut both = vec![index(&roots[0]), index(&roots[2])];
        both.sort();
        let mut r = Request::from_json(&req.to_json()).unwrap();
        assert_eq!(r, req);
        let a = r.admit(&genesis, &roots[2..3]).unwrap();
        assert_eq!(
            (a.signed_by.clone(), a.complete),
            (vec![index(&roots[2])], false)
        );
        assert!(matches!(
            r.install_cert(&genesis, &lab, 100),
            Err(AdmissionError::NotApproved(_))
        ));
        // The second holder receives the file, not the first holder's key.
        let mut r = Request::from_json(&r.to_json()).unwrap();
        let a = r.admit(&genesis, &roots[0..1]).unwrap();
        assert_eq!((a.signed_by, a.complete), (both.clone(), true));
        // Signing again is harmless.
        assert_eq!(r.admit(&genesis, &roots[0..1]).unwrap().signed_by, both);
        let rec = r.install_cert(&genesis, &lab, 100).unwrap();
        assert_eq!(rec.header().seq, 0);
        assert!(
            matches!(rec.body(), Body::LabCert(c) if c.verify(&genesis.federation(), g).is_ok())
        );
    }

    #[test]
    fn tampering_and_strangers_are_refused() {
        let (genesis, roots, lab, mut req) = fixture();
        req.admit(&genesis, &roots[..1]).unwrap();
        // The org changed after a root signed: that signature no longer verifies.
        let tampered = req.to_json().replace("org-x", "org-y");
        let r = Request::from_json(&tampered).unwrap();
        assert!(matches!(
            r.approval(&genesis),
            Err(AdmissionError::BadCosignature { index: 0, .. })
        ));
        // A key that is not a root's.
        let mut r = req.clone();
        assert!(matches!(
            r.admit(&genesis, &[key_from_seed(7)]),
            Err(AdmissionError::NotRoot(_))
        ));
        // Another federation's genesis.
        let other = SignedRecord::genesis(
            genesis_body("u", &[PublicKey::from(&roots[0])], 1, BaselinePreset::Cpu),
            &roots[0],
            1,
        )
        .unwrap();
        assert!(matches!(
            req.clone().admit(&other, &roots[..1]),
            Err(AdmissionError::OtherFederation { .. })
        ));
        // A lab_id that does not belong to the key.
        let wrong = req.to_json().replace(
            &req.lab_id().to_hex(),
            &PublicKey::from(&roots[0]).lab_id().to_hex(),
        );
        assert!(matches!(
            Request::from_json(&wrong),
            Err(AdmissionError::LabIdMismatch { .. })
        ));
        // Installing with someone else's key, or outside the validity window.
        req.admit(&genesis, &roots[1..2]).unwrap();
        assert!(matches!(
            req.install_cert(&genesis, &roots[0], 100),
            Err(AdmissionError::OtherKey { .. })
        ));
        assert!(matches!(
            req.install_cert(&genesis, &lab, 5),
            Err(AdmissionError::NotValidNow { .. })
        ));
        assert!(Request::from_json("{}").is_err());
        assert!(Request::from_json(&req.to_json().replace(CERT_KIND, "x")).is_err());
    }

    #[test]
    fn a_rotation_request_proves_the_new_key_and_needs_k_roots() {
        let (genesis, roots, lab, _) = fixture();
        let id = PublicKey::from(&lab).lab_id();
        let next = key_from_seed(30);
        let mut r =
            Request::from_json(&Request::rotation(genesis.federation(), id, &next).to_json())
                .unwrap();
        assert!(!r.admit(&genesis, &roots[..1]).unwrap().complete);
        assert!(matches!(
            r.key_rotate(&genesis, &id),
            Err(AdmissionError::NotApproved(_))
        ));
        let a = r.admit(&genesis, &roots[1..2]).unwrap();
        assert!(a.complete && a.describe().contains("new signing key"));
        let (body, key) = r.key_rotate(&genesis, &id).unwrap();
        assert_eq!(key, PublicKey::from(&next));
        assert!(
            body.verify(&genesis.federation(), genesis_of(&genesis).unwrap(), &id)
                .is_ok()
        );
        // Not for another lab, and not as a certificate.
        let other = PublicKey::from(&roots[0]).lab_id();
        assert!(matches!(
            r.key_rotate(&genesis, &other),
            Err(AdmissionError::OtherLab { .. })
        ));
        assert!(matches!(
            r.install_cert(&genesis, &lab, 100),
            Err(AdmissionError::WrongKind { .. })
        ));
        // A new-key signature made for another lab does not prove possession for this one.
        let forged = Request::rotation(genesis.federation(), other, &next).to_json();
        let forged = forged.replace(&other.to_hex(), &id.to_hex());
        assert!(matches!(
            Request::from_json(&forged),
            Err(AdmissionError::Field {
                field: "new_key_signature",
                ..
            })
        ));
    }
}
