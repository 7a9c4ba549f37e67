//! Ed25519 keys as the federation accepts them.
//!
//! `verify_strict` is the acceptance rule for every signature. A key is admitted only if it
//! is a valid curve point that is neither of small order (a "weak" key, for which signatures
//! prove nothing) nor carrying a torsion component: with torsion-free keys the only way a
//! batch verification can disagree with strict verification is a torsioned `R` in a
//! signature, which only the key's holder can produce (see SPEC.md, "Batch verification").

use ed25519_dalek::{Signature, SigningKey, Verifier, VerifyingKey};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::ids::{LabId, lab_id_of};

/// Why a public key is refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum KeyError {
    #[error("not a valid ed25519 public key (not a curve point)")]
    NotAPoint,
    #[error("weak ed25519 public key (small-order point)")]
    Weak,
    #[error("ed25519 public key has a torsion component")]
    Torsion,
}

/// A validated ed25519 public key.
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub struct PublicKey(VerifyingKey);

impl PublicKey {
    /// Parses and validates 32 bytes (refuses invalid, weak and torsioned keys).
    pub fn from_bytes(bytes: &[u8; 32]) -> Result<Self, KeyError> {
        let vk = VerifyingKey::from_bytes(bytes).map_err(|_| KeyError::NotAPoint)?;
        if vk.is_weak() {
            return Err(KeyError::Weak);
        }
        if !vk.to_edwards().is_torsion_free() {
            return Err(KeyError::Torsion);
        }
        Ok(Self(vk))
    }

    pub fn to_bytes(&self) -> [u8; 32] {
        self.0.to_bytes()
    }

    pub fn as_bytes(&self) -> &[u8; 32] {
        self.0.as_bytes()
    }

    pub fn verifying_key(&self) -> &VerifyingKey {
        &self.0
    }

    /// The `LabId` of a lab whose first key this is.
    pub fn lab_id(&self) -> LabId {
        lab_id_of(self.as_bytes())
    }

    /// Strict verification (the acceptance rule).
    pub fn verify_strict(
        &self,
        message: &[u8],
        signature: &Signature,
    ) -> Result<(), SignatureInvalid> {
        self.0
            .verify_strict(message, signature)
            .map_err(|_| SignatureInvalid)
    }

    /// Plain RFC 8032 verification (for comparison in tests only).
    #[doc(hidden)]
    pub fn verify_lax(&self, message: &[u8], signature: &Signature) -> bool {
        self.0.verify(message, signature).is_ok()
    }
}

impl From<&SigningKey> for PublicKey {
    fn from(sk: &SigningKey) -> Self {
        // A key derived from a secret scalar is a multiple of the base point: torsion-free
        // and never weak.
        Self(sk.verifying_key())
    }
}

impl std::fmt::Debug for PublicKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "PublicKey({})", hex::encode(&self.as_bytes()[..8]))
    }
}

impl PartialOrd for PublicKey {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for PublicKey {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.as_bytes().cmp(other.as_bytes())
    }
}

/// Why a string is not a public key.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ParseKeyError {
    #[error(transparent)]
    Hex(#[from] crate::ids::ParseIdError),
    #[error(transparent)]
    Key(#[from] KeyError),
}

/// 64 hex digits, validated like [`PublicKey::from_bytes`].
impl std::str::FromStr for PublicKey {
    type Err = ParseKeyError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Ok(PublicKey::from_bytes(&crate::ids::parse_hex32(s)?)?)
    }
}

impl Serialize for PublicKey {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&hex::encode(self.as_bytes()))
    }
}

impl<'de> Deserialize<'de> for PublicKey {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        String::deserialize(d)?
            .parse()
            .map_err(serde::de::Error::custom)
    }
}

/// A signature that does not verify under `verify_strict`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("signature does not verify (ed25519 verify_strict)")]
pub struct SignatureInvalid;

/// Hex (de)serialisation of 64-byte signatures for the JSON views.
pub(crate) mod sig_hex {
    use ed25519_dalek::Signature;
    use serde::Serializer;

    pub fn serialize<S: Serializer>(sig: &Signature, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&hex::encode(sig.to_bytes()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weak_keys_are_refused() {
        // The identity point (y = 1) is of small order.
        let mut identity = [0u8; 32];
        identity[0] = 1;
        assert_eq!(PublicKey::from_bytes(&identity), Err(KeyError::Weak));
    }

    #[test]
    fn torsioned_keys_are_refused() {
        use curve25519_dalek::constants::{ED25519_BASEPOINT_POINT, EIGHT_TORSION};
        let p =
            ED25519_BASEPOINT_POINT * curve25519_dalek::Scalar::from(12345u64) + EIGHT_TORSION[1];
        assert_eq!(
            PublicKey::from_bytes(&p.compress().to_bytes()),
            Err(KeyError::Torsion)
        );
    }

    #[test]
    fn generated_keys_are_accepted() {
        let sk = SigningKey::from_bytes(&[7u8; 32]);
        let pk = PublicKey::from(&sk);
        assert_eq!(PublicKey::from_bytes(&pk.to_bytes()), Ok(pk));
    }
}
