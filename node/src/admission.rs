//! Lab admission as a file that travels between people: the lab's certificate request.
//!
//! A lab writes the request (`rb2 lab init`); each root key holder, on their own offline
//! machine, checks the institution and adds their cosignature (`rb2 federation admit`); once k
//! of the n root keys have signed, the lab turns it into record 0 of its feed
//! (`rb2 lab install-cert`). The same JSON carries the request and the accumulated
//! cosignatures, so the roots can sign one after another in any order and no one needs more
//! than their own key. Every step re-verifies what the earlier steps added.
//!
//! ```json
//! {"kind": "rb2-cert-request", "federation_id": "<hex>", "lab_id": "<hex>",
//!  "lab_key": "<hex>", "lab_name": "…", "org": "…", "robot": "…",
//!  "valid_from_ms": 0, "valid_until_ms": 0,
//!  "cosignatures": [{"root_index": 0, "signature": "<hex>"}]}
//! ```

use ed25519_dalek::{Signature, SigningKey};
use rb2_protocol::author::{Author, CertRequest, cosign, root_index};
use rb2_protocol::body::{Body, CertError, Cosignature, Genesis, LabCert, check_name};
use rb2_protocol::ids::{FederationId, LabId};
use rb2_protocol::keys::PublicKey;
use rb2_protocol::record::{BuildError, SignedRecord};
use serde::{Deserialize, Serialize};

/// The `kind` field of a request file.
pub const KIND: &str = "rb2-cert-request";

/// Why a request cannot be signed or installed.
#[derive(Debug, thiserror::Error)]
pub enum AdmissionError {
    #[error("not a certificate request: {0}")]
    Format(String),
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
    #[error("the certificate is not yet approved: {0}")]
    NotApproved(CertError),
    #[error(
        "the certificate is valid from {from_ms} to {until_ms} (ms since epoch), not now ({now_ms})"
    )]
    NotValidNow {
        from_ms: u64,
        until_ms: u64,
        now_ms: u64,
    },
    #[error("cannot sign the certificate record: {0}")]
    Build(#[from] BuildError),
}

#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct CosignatureJson {
    root_index: u8,
    signature: String,
}

/// The request file's contents, as written and read.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RequestFile {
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

/// A parsed request: the certificate it asks for, with the cosignatures gathered so far.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Request {
    pub federation: FederationId,
    pub cert: LabCert,
}

/// How far a request is along: which roots signed, and whether that is enough.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Approval {
    pub lab_id: LabId,
    pub lab_name: String,
    pub org: String,
    pub robot: String,
    pub valid_from_ms: u64,
    pub valid_until_ms: u64,
    /// Root indexes (into the genesis's root keys) that have signed.
    pub signed_by: Vec<u8>,
    pub threshold: u8,
    pub root_keys: usize,
    pub complete: bool,
}

impl Request {
    /// A new, unsigned request of `lab_key` to join `federation`.
    pub fn new(federation: FederationId, req: &CertRequest) -> Result<Request, AdmissionError> {
        let r = Request {
            federation,
            cert: req.unsigned(),
        };
        r.check_fields()?;
        Ok(r)
    }

    pub fn lab_id(&self) -> LabId {
        self.cert.lab_id()
    }

    /// Parses a request file and checks everything that does not need the genesis.
    pub fn from_json(text: &str) -> Result<Request, AdmissionError> {
        let f: RequestFile =
            serde_json::from_str(text).map_err(|e| AdmissionError::Format(e.to_string()))?;
        if f.kind != KIND {
            return Err(AdmissionError::Format(format!(
                "kind is {:?}, expected {KIND:?}",
                f.kind
            )));
        }
        if f.lab_key.lab_id() != f.lab_id {
            return Err(AdmissionError::LabIdMismatch {
                claimed: f.lab_id.to_hex(),
                derived: f.lab_key.lab_id().to_hex(),
            });
        }
        let mut cosignatures = Vec::with_capacity(f.cosignatures.len());
        for (index, c) in f.cosignatures.iter().enumerate() {
            let bytes: [u8; 64] = hex::decode(&c.signature)
                .ok()
                .and_then(|b| b.try_into().ok())
                .ok_or_else(|| AdmissionError::BadCosignature {
                    index,
                    why: "signature is not 64 bytes of hex".into(),
                })?;
            cosignatures.push(Cosignature {
                root_index: c.root_index,
                signature: Signature::from_bytes(&bytes),
            });
        }
        if cosignatures
            .windows(2)
            .any(|w| w[0].root_index >= w[1].root_index)
        {
            return Err(AdmissionError::Format(
                "cosignatures must be sorted by root_index, one per root".into(),
            ));
        }
        let r = Request {
            federation: f.federation_id,
            cert: LabCert {
                lab_key: f.lab_key,
                lab_name: f.lab_name,
                org: f.org,
                robot: f.robot,
                valid_from_ms: f.valid_from_ms,
                valid_until_ms: f.valid_until_ms,
                cosignatures,
            },
        };
        r.check_fields()?;
        Ok(r)
    }

    pub fn to_json(&self) -> String {
        let c = &self.cert;
        let f = RequestFile {
            kind: KIND.into(),
            federation_id: self.federation,
            lab_id: c.lab_id(),
            lab_key: c.lab_key,
            lab_name: c.lab_name.clone(),
            org: c.org.clone(),
            robot: c.robot.clone(),
            valid_from_ms: c.valid_from_ms,
            valid_until_ms: c.valid_until_ms,
            cosignatures: c
                .cosignatures
                .iter()
                .map(|s| CosignatureJson {
                    root_index: s.root_index,
                    signature: hex::encode(s.signature.to_bytes()),
                })
                .collect(),
        };
        serde_json::to_string_pretty(&f).expect("a request serialises") + "\n"
    }

    fn check_fields(&self) -> Result<(), AdmissionError> {
        let c = &self.cert;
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
        let message = self.cert.signing_message(&self.federation);
        for (index, c) in self.cert.cosignatures.iter().enumerate() {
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
        let c = &self.cert;
        let signed_by: Vec<u8> = c.cosignatures.iter().map(|s| s.root_index).collect();
        Ok(Approval {
            lab_id: c.lab_id(),
            lab_name: c.lab_name.clone(),
            org: c.org.clone(),
            robot: c.robot.clone(),
            valid_from_ms: c.valid_from_ms,
            valid_until_ms: c.valid_until_ms,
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
        let message = self.cert.signing_message(&self.federation);
        let mut all = self.cert.cosignatures.clone();
        all.extend(cosign(g, &refs, &message));
        all.sort_by_key(|c| c.root_index);
        all.dedup_by_key(|c| c.root_index);
        self.cert.cosignatures = all;
        self.approval(genesis)
    }

    /// Lab side: the approved certificate as record 0 of the lab's feed, signed by `key`
    /// at `now_ms` (which the certificate must cover).
    pub fn install(
        &self,
        genesis: &SignedRecord,
        key: &SigningKey,
        now_ms: u64,
    ) -> Result<SignedRecord, AdmissionError> {
        let approval = self.approval(genesis)?;
        if PublicKey::from(key) != self.cert.lab_key {
            return Err(AdmissionError::OtherKey {
                request: hex::encode(self.cert.lab_key.as_bytes()),
                lab: hex::encode(PublicKey::from(key).as_bytes()),
            });
        }
        self.cert
            .verify(&self.federation, genesis_of(genesis)?)
            .map_err(AdmissionError::NotApproved)?;
        debug_assert!(approval.complete);
        if !self.cert.valid_at(now_ms) {
            return Err(AdmissionError::NotValidNow {
                from_ms: self.cert.valid_from_ms,
                until_ms: self.cert.valid_until_ms,
                now_ms,
            });
        }
        let rec = Author::new(self.federation, key.clone())
            .append(Body::LabCert(self.cert.clone()), now_ms)?;
        Ok(rec)
    }
}

fn genesis_of(rec: &SignedRecord) -> Result<&Genesis, AdmissionError> {
    match rec.body() {
        Body::Genesis(g) => Ok(g),
        other => Err(AdmissionError::Format(format!(
            "the genesis file holds a {:?} record, not a genesis",
            other.kind()
        ))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rb2_protocol::author::{genesis_body, key_from_seed};

    fn fixture() -> (SignedRecord, Vec<SigningKey>, SigningKey, Request) {
        let roots: Vec<SigningKey> = (1..=3).map(key_from_seed).collect();
        let pubs: Vec<PublicKey> = roots.iter().map(PublicKey::from).collect();
        let genesis = SignedRecord::genesis(genesis_body("t", &pubs, 2), &roots[0], 1).unwrap();
        let lab = key_from_seed(9);
        let req = Request::new(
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
            r.install(&genesis, &lab, 100),
            Err(AdmissionError::NotApproved(_))
        ));
        // The second holder receives the file, not the first holder's key.
        let mut r = Request::from_json(&r.to_json()).unwrap();
        let a = r.admit(&genesis, &roots[0..1]).unwrap();
        assert_eq!((a.signed_by, a.complete), (both.clone(), true));
        // Signing again is harmless.
        assert_eq!(r.admit(&genesis, &roots[0..1]).unwrap().signed_by, both);
        let rec = r.install(&genesis, &lab, 100).unwrap();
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
            genesis_body("u", &[PublicKey::from(&roots[0])], 1),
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
            req.install(&genesis, &roots[0], 100),
            Err(AdmissionError::OtherKey { .. })
        ));
        assert!(matches!(
            req.install(&genesis, &lab, 5),
            Err(AdmissionError::NotValidNow { .. })
        ));
        assert!(Request::from_json("{}").is_err());
        assert!(Request::from_json(&req.to_json().replace(KIND, "x")).is_err());
    }
}
