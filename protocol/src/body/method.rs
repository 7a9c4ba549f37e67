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

    /// A descriptor whose hashes are derived from its name and version: what the genesis
    /// uses for the built-in baselines, whose code ships with rb2 itself.
    pub fn builtin(name: &str, version: &str) -> MethodDescriptor {
        let digest = |what: &str| {
            Digest(
                *blake3::hash(format!("rb2-builtin/{what}/{name}/{version}").as_bytes()).as_bytes(),
            )
        };
        MethodDescriptor {
            name: name.to_owned(),
            version: version.to_owned(),
            code_hash: digest("code"),
            config_hash: digest("config"),
            weights_hash: digest("weights"),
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
