//! Content-derived identifiers (BLAKE3, 32 bytes) and the domain tags that derive them.
//!
//! Every id is a hash of canonical bytes, so peers agree on ids without talking:
//! `FederationId` = the genesis record's id; `LabId` = hash of the lab's first public key
//! (it survives key rotation); `RecordId` = hash of the whole signed envelope;
//! `MethodId` = hash of a method's descriptor.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Deserializer, Serialize, Serializer};

macro_rules! id32 {
    ($(#[$doc:meta])* $name:ident) => {
        $(#[$doc])*
        #[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
        pub struct $name(pub [u8; 32]);

        impl $name {
            pub const ZERO: $name = $name([0u8; 32]);
            pub fn as_bytes(&self) -> &[u8; 32] {
                &self.0
            }
            pub fn to_hex(&self) -> String {
                hex::encode(self.0)
            }
            /// First 8 bytes in hex: enough to tell ids apart in logs and key expressions.
            pub fn short(&self) -> String {
                hex::encode(&self.0[..8])
            }
        }

        impl fmt::Debug for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                write!(f, "{}({})", stringify!($name), self.short())
            }
        }

        impl fmt::Display for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(&self.to_hex())
            }
        }

        impl FromStr for $name {
            type Err = ParseIdError;
            fn from_str(s: &str) -> Result<Self, Self::Err> {
                parse_hex32(s).map($name)
            }
        }

        impl Serialize for $name {
            fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                s.serialize_str(&self.to_hex())
            }
        }

        impl<'de> Deserialize<'de> for $name {
            fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
                let s = String::deserialize(d)?;
                s.parse().map_err(serde::de::Error::custom)
            }
        }
    };
}

id32!(
    /// BLAKE3 of the federation's genesis record.
    FederationId
);
id32!(
    /// BLAKE3 of a lab's first public key.
    LabId
);
id32!(
    /// BLAKE3 of a whole signed envelope (header, body and signature).
    RecordId
);
id32!(
    /// BLAKE3 of a method descriptor (name, version, code/config/weights hashes).
    MethodId
);
id32!(
    /// A BLAKE3 digest of some artefact (code, config, weights, a lab profile...).
    Digest
);

/// A string that is not 64 hex digits.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("expected 64 hex digits (32 bytes), got {0:?}")]
pub struct ParseIdError(pub String);

pub(crate) fn parse_hex32(s: &str) -> Result<[u8; 32], ParseIdError> {
    let mut out = [0u8; 32];
    hex::decode_to_slice(s, &mut out).map_err(|_| ParseIdError(s.chars().take(80).collect()))?;
    Ok(out)
}

/// Domain-separation tags: every hash and every signed message starts with one, so bytes
/// made for one purpose can never be taken for another.
pub mod domain {
    pub const RECORD_MAGIC: &[u8; 7] = b"RB2REC\0";
    pub const LAB_ID: &[u8] = b"RB2LAB\0";
    pub const METHOD_ID: &[u8] = b"RB2METHOD\0";
    pub const CERT: &[u8] = b"RB2CERT\0";
    pub const ROTATE: &[u8] = b"RB2ROTATE\0";
    pub const REVOKE: &[u8] = b"RB2REVOKE\0";
}

/// `LabId` of a lab whose first key is `key`.
pub fn lab_id_of(key: &[u8; 32]) -> LabId {
    let mut h = blake3::Hasher::new();
    h.update(domain::LAB_ID);
    h.update(key);
    LabId(*h.finalize().as_bytes())
}
