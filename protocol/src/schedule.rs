//! A lab's key schedule: which key signs which sequence numbers of its feed, and which of
//! those records a root revocation has taken out of the count.
//!
//! The one implementation of these rules: the feed validator (`feed`) follows it while it
//! appends records, and the board derivation (`rb2-ranker`) rebuilds it from the verified
//! certificates, rotations and revocations it reads. Were there two, a node could accept a
//! record that its own board does not count, or the reverse.

use crate::keys::PublicKey;

/// Keys in force over a feed's sequence numbers, and revocations.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct KeySchedule {
    /// `(from_seq, key)`, sorted by `from_seq`: the key signs records `from_seq..` until the
    /// next entry.
    keys: Vec<(u64, PublicKey)>,
    /// `(key, effective_seq)` root revocations, sorted.
    revoked: Vec<(PublicKey, u64)>,
}

impl KeySchedule {
    /// A schedule with no key yet (a lab feed before its certificate).
    pub fn new() -> KeySchedule {
        KeySchedule::default()
    }

    /// Whether any key is known.
    pub fn is_empty(&self) -> bool {
        self.keys.is_empty()
    }

    /// The lab's first key, signing from seq 0 (its certificate's key). Ignored if a first
    /// key is already set.
    pub fn set_first(&mut self, key: PublicKey) {
        if self.keys.first().is_none_or(|(from, _)| *from != 0) {
            self.keys.insert(0, (0, key));
        }
    }

    /// A `KeyRotate` at `rotate_seq` hands the feed to `new_key` from the next record on.
    pub fn rotate(&mut self, rotate_seq: u64, new_key: PublicKey) {
        let from = rotate_seq.saturating_add(1);
        let at = self.keys.partition_point(|(f, _)| *f <= from);
        self.keys.insert(at, (from, new_key));
    }

    /// The key that must have signed the record at `seq`; `None` before the first key.
    pub fn key_for(&self, seq: u64) -> Option<PublicKey> {
        self.keys
            .iter()
            .rev()
            .find(|(from, _)| *from <= seq)
            .map(|(_, k)| *k)
    }

    /// Whether `key` has signed any record of this feed (or will, from a rotation on).
    pub fn has_key(&self, key: &PublicKey) -> bool {
        self.keys.iter().any(|(_, k)| k == key)
    }

    /// Honors a root revocation (the caller verified it with `Revoke::verify`).
    pub fn revoke(&mut self, key: PublicKey, effective_seq: u64) {
        if !self.revoked.contains(&(key, effective_seq)) {
            self.revoked.push((key, effective_seq));
            self.revoked.sort_by_key(|(k, s)| (*k.as_bytes(), *s));
        }
    }

    /// The revocations honored, sorted.
    pub fn revocations(&self) -> &[(PublicKey, u64)] {
        &self.revoked
    }

    /// True when the record at `seq` was signed by a key revoked at or before it: such
    /// records stay stored but no longer count.
    pub fn revoked_at(&self, seq: u64) -> bool {
        self.key_for(seq).is_some_and(|key| {
            self.revoked
                .iter()
                .any(|(k, from)| *k == key && seq >= *from)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::author::key_from_seed;

    fn key(seed: u8) -> PublicKey {
        PublicKey::from(&key_from_seed(seed))
    }

    #[test]
    fn rotations_hand_over_from_the_next_record() {
        let mut s = KeySchedule::new();
        assert_eq!(s.key_for(0), None);
        s.set_first(key(1));
        // Rotations arrive in any order (the board reads them by record id).
        s.rotate(9, key(3));
        s.rotate(4, key(2));
        assert_eq!(s.key_for(0), Some(key(1)));
        assert_eq!(s.key_for(4), Some(key(1)));
        assert_eq!(s.key_for(5), Some(key(2)));
        assert_eq!(s.key_for(9), Some(key(2)));
        assert_eq!(s.key_for(10), Some(key(3)));
        assert_eq!(s.key_for(u64::MAX), Some(key(3)));
        s.set_first(key(7));
        assert_eq!(s.key_for(0), Some(key(1)), "the first key is set once");
    }

    #[test]
    fn a_revocation_takes_out_that_key_from_its_effective_seq() {
        let mut s = KeySchedule::new();
        s.set_first(key(1));
        s.rotate(10, key(2));
        s.revoke(key(1), 6);
        s.revoke(key(1), 6);
        assert_eq!(s.revocations().len(), 1);
        assert!(!s.revoked_at(5));
        assert!(s.revoked_at(6));
        assert!(s.revoked_at(10));
        assert!(!s.revoked_at(11), "records of the new key still count");
    }
}
