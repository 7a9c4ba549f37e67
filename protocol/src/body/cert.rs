//! Root-approved key material: `LabCert` (admission), `KeyRotate`, `Revoke`.
//!
//! Each carries k-of-n *cosignatures* by the federation's root keys over a domain-separated
//! message that includes the federation id, so an approval can never be replayed into another
//! federation or taken for a different kind of approval.

use ed25519_dalek::{Signature, Signer, SigningKey};
use serde::Serialize;

use super::{
    Canonical, Genesis, MAX_ITEMS, MAX_TEXT, get_key, get_name, get_sig, put_key, put_sig,
};
use crate::codec::{DecodeError, Reader, Writer};
use crate::ids::{FederationId, LabId, domain};
use crate::keys::{PublicKey, sig_hex};

/// One root key's signature; `root_index` indexes `Genesis::root_keys`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Cosignature {
    pub root_index: u8,
    #[serde(with = "sig_hex")]
    pub signature: Signature,
}

impl Cosignature {
    pub fn sign(root_index: u8, key: &SigningKey, message: &[u8]) -> Cosignature {
        Cosignature {
            root_index,
            signature: key.sign(message),
        }
    }
}

/// Why a set of cosignatures does not approve a message.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CertError {
    #[error("cosignature by root #{0}, but the federation has only {1} root keys")]
    UnknownRoot(u8, usize),
    #[error("cosignature by root #{0} does not verify")]
    BadCosignature(u8),
    #[error("{got} valid root signature(s), the federation requires {need}")]
    BelowThreshold { got: usize, need: usize },
    #[error("the key is not the lab's: lab id {lab} is not derived from it")]
    KeyNotLab { lab: LabId },
    #[error("the new key's own signature does not verify")]
    BadNewKeySignature,
    #[error("certificate validity is empty: from {from} ms to {until} ms")]
    EmptyValidity { from: u64, until: u64 },
}

/// Every cosignature must verify (strictly) and at least k distinct roots must sign.
pub fn verify_cosignatures(
    genesis: &Genesis,
    message: &[u8],
    cosigs: &[Cosignature],
) -> Result<(), CertError> {
    for c in cosigs {
        let key =
            genesis
                .root_keys
                .get(usize::from(c.root_index))
                .ok_or(CertError::UnknownRoot(
                    c.root_index,
                    genesis.root_keys.len(),
                ))?;
        key.verify_strict(message, &c.signature)
            .map_err(|_| CertError::BadCosignature(c.root_index))?;
    }
    // The decoder guarantees the indexes are distinct (strictly increasing).
    if cosigs.len() < usize::from(genesis.threshold) {
        return Err(CertError::BelowThreshold {
            got: cosigs.len(),
            need: usize::from(genesis.threshold),
        });
    }
    Ok(())
}

fn put_cosigs(w: &mut Writer, cosigs: &[Cosignature]) {
    w.seq(cosigs, |w, c| {
        w.u8(c.root_index);
        put_sig(w, &c.signature);
    });
}

fn get_cosigs(r: &mut Reader<'_>) -> Result<Vec<Cosignature>, DecodeError> {
    r.sorted_seq(
        255,
        65,
        "the root cosignatures (by increasing root index)",
        |r| {
            Ok(Cosignature {
                root_index: r.u8("a root index")?,
                signature: get_sig(r, "a root signature")?,
            })
        },
        |c| c.root_index,
    )
}

fn message(tag: &[u8], federation: &FederationId, content: &[u8]) -> Vec<u8> {
    let mut m = Vec::with_capacity(tag.len() + 32 + content.len());
    m.extend_from_slice(tag);
    m.extend_from_slice(federation.as_bytes());
    m.extend_from_slice(content);
    m
}

/// A lab's admission: root-approved binding of a key to an institution and a robot.
/// Published as record 0 of the lab's own feed, signed by that key.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct LabCert {
    pub lab_key: PublicKey,
    pub lab_name: String,
    /// The institution. Independence rules compare orgs, so the root checks it on admission.
    pub org: String,
    pub robot: String,
    pub valid_from_ms: u64,
    pub valid_until_ms: u64,
    pub cosignatures: Vec<Cosignature>,
}

impl LabCert {
    /// The lab this certificate admits (derived from its first key).
    pub fn lab_id(&self) -> LabId {
        self.lab_key.lab_id()
    }

    fn content(&self) -> Vec<u8> {
        let mut w = Writer::new();
        put_key(&mut w, &self.lab_key);
        w.str(&self.lab_name);
        w.str(&self.org);
        w.str(&self.robot);
        w.u64(self.valid_from_ms);
        w.u64(self.valid_until_ms);
        w.into_bytes()
    }

    /// What each root signs to admit the lab.
    pub fn signing_message(&self, federation: &FederationId) -> Vec<u8> {
        message(domain::CERT, federation, &self.content())
    }

    /// k-of-n root approval and a non-empty validity window.
    pub fn verify(&self, federation: &FederationId, genesis: &Genesis) -> Result<(), CertError> {
        if self.valid_until_ms <= self.valid_from_ms {
            return Err(CertError::EmptyValidity {
                from: self.valid_from_ms,
                until: self.valid_until_ms,
            });
        }
        verify_cosignatures(
            genesis,
            &self.signing_message(federation),
            &self.cosignatures,
        )
    }

    pub fn valid_at(&self, time_ms: u64) -> bool {
        (self.valid_from_ms..self.valid_until_ms).contains(&time_ms)
    }
}

impl Canonical for LabCert {
    fn encode(&self, w: &mut Writer) {
        w.raw(&self.content());
        put_cosigs(w, &self.cosignatures);
    }
    fn decode(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        Ok(LabCert {
            lab_key: get_key(r, "the lab's public key")?,
            lab_name: get_name(r, "the lab name")?,
            org: get_name(r, "the lab's organisation")?,
            robot: r.string(MAX_TEXT, "the robot description")?,
            valid_from_ms: r.u64("the start of validity (ms)")?,
            valid_until_ms: r.u64("the end of validity (ms)")?,
            cosignatures: get_cosigs(r)?,
        })
    }
}

/// Replaces a lab's signing key. The envelope is signed by the old key; the new key proves
/// possession by signing too; the roots approve the new key. Records after this one's
/// sequence number are signed with the new key.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct KeyRotate {
    pub new_key: PublicKey,
    #[serde(with = "sig_hex")]
    pub new_key_signature: Signature,
    pub cosignatures: Vec<Cosignature>,
}

impl KeyRotate {
    /// What the new key and the roots sign.
    pub fn signing_message(federation: &FederationId, lab: &LabId, new_key: &PublicKey) -> Vec<u8> {
        let mut content = lab.as_bytes().to_vec();
        content.extend_from_slice(new_key.as_bytes());
        message(domain::ROTATE, federation, &content)
    }

    pub fn verify(
        &self,
        federation: &FederationId,
        genesis: &Genesis,
        lab: &LabId,
    ) -> Result<(), CertError> {
        let m = Self::signing_message(federation, lab, &self.new_key);
        self.new_key
            .verify_strict(&m, &self.new_key_signature)
            .map_err(|_| CertError::BadNewKeySignature)?;
        verify_cosignatures(genesis, &m, &self.cosignatures)
    }
}

impl Canonical for KeyRotate {
    fn encode(&self, w: &mut Writer) {
        put_key(w, &self.new_key);
        put_sig(w, &self.new_key_signature);
        put_cosigs(w, &self.cosignatures);
    }
    fn decode(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        Ok(KeyRotate {
            new_key: get_key(r, "the new public key")?,
            new_key_signature: get_sig(r, "the new key's signature")?,
            cosignatures: get_cosigs(r)?,
        })
    }
}

/// Root-approved revocation of one of a lab's keys, effective from a sequence number of
/// that lab's feed: records at or after `effective_seq` signed with `key` are rejected.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Revoke {
    pub lab: LabId,
    pub key: PublicKey,
    pub effective_seq: u64,
    pub reason: String,
    pub cosignatures: Vec<Cosignature>,
}

impl Revoke {
    fn content(&self) -> Vec<u8> {
        let mut w = Writer::new();
        w.raw(self.lab.as_bytes());
        put_key(&mut w, &self.key);
        w.u64(self.effective_seq);
        w.str(&self.reason);
        w.into_bytes()
    }

    pub fn signing_message(&self, federation: &FederationId) -> Vec<u8> {
        message(domain::REVOKE, federation, &self.content())
    }

    pub fn verify(&self, federation: &FederationId, genesis: &Genesis) -> Result<(), CertError> {
        verify_cosignatures(
            genesis,
            &self.signing_message(federation),
            &self.cosignatures,
        )
    }
}

impl Canonical for Revoke {
    fn encode(&self, w: &mut Writer) {
        w.raw(&self.content());
        put_cosigs(w, &self.cosignatures);
    }
    fn decode(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        Ok(Revoke {
            lab: LabId(r.array("the revoked lab id")?),
            key: get_key(r, "the revoked key")?,
            effective_seq: r.u64("the effective sequence number")?,
            reason: r.string(MAX_TEXT, "the reason")?,
            cosignatures: get_cosigs(r)?,
        })
    }
}

const _: usize = MAX_ITEMS;
