//! `MethodRegister`: a method enters the federation. Its proposer is the registering lab.

use serde::Serialize;

use super::{Canonical, get_digest, get_name};
use crate::codec::{DecodeError, Reader, Writer};
use crate::ids::{Digest, MethodId, domain};

/// What identifies a method: its name and version, and the hashes of its code, its
/// configuration and its weights (DESIGN §9).
#[derive(Debug, Clone, PartialEq, Eq, Hash, Serialize)]
pub struct MethodDescriptor {
    pub name: String,
    pub version: String,
    pub code_hash: Digest,
    pub config_hash: Digest,
    pub weights_hash: Digest,
}

impl MethodDescriptor {
    /// BLAKE3 over the domain tag and the canonical descriptor bytes.
    pub fn id(&self) -> MethodId {
        let mut h = blake3::Hasher::new();
        h.update(domain::METHOD_ID);
        h.update(&self.to_bytes());
        MethodId(*h.finalize().as_bytes())
    }

    /// The three hashes, as a results file carries them.
    pub fn identity(&self) -> crate::results::MethodIdentity {
        crate::results::MethodIdentity {
            code_hash: self.code_hash,
            config_hash: self.config_hash,
            weights_hash: self.weights_hash,
        }
    }
}

impl Canonical for MethodDescriptor {
    fn encode(&self, w: &mut Writer) {
        w.str(&self.name);
        w.str(&self.version);
        w.raw(self.code_hash.as_bytes());
        w.raw(self.config_hash.as_bytes());
        w.raw(self.weights_hash.as_bytes());
    }

    fn decode(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        Ok(MethodDescriptor {
            name: get_name(r, "the method name")?,
            version: get_name(r, "the method version")?,
            code_hash: get_digest(r, "the code hash")?,
            config_hash: get_digest(r, "the config hash")?,
            weights_hash: get_digest(r, "the weights hash")?,
        })
    }
}

/// Registers a method; the authoring lab is its proposer.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct MethodRegister {
    pub method: MethodDescriptor,
}

impl Canonical for MethodRegister {
    fn encode(&self, w: &mut Writer) {
        self.method.encode(w);
    }
    fn decode(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        Ok(MethodRegister {
            method: MethodDescriptor::decode(r)?,
        })
    }
}
