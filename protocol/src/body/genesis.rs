//! `Genesis`: the record that founds a federation. Its id *is* the federation id.

use serde::Serialize;

use super::{Canonical, MAX_ITEMS, MAX_NAME, MethodDescriptor, get_key, get_name, put_key};
use crate::codec::{DecodeError, Problem, Reader, Writer, strictly_increasing};
use crate::keys::PublicKey;

/// Federation root (k-of-n keys) and the algorithm parameters every peer must share.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Genesis {
    pub name: String,
    /// Root keys, strictly increasing by bytes.
    pub root_keys: Vec<PublicKey>,
    /// k: how many distinct root signatures a certificate, rotation or revocation needs.
    pub threshold: u8,
    /// Family-wise alpha of the local and global rankings, in parts per million (0.05 = 50_000).
    pub alpha_ppm: u32,
    /// Version of the ranking algorithm (board derivation) peers must run.
    pub ranking_version: u16,
    /// Methods registered by the federation itself (the five RB2 baselines); verified by fiat.
    /// Strictly increasing by method id.
    pub baselines: Vec<MethodDescriptor>,
}

impl Genesis {
    /// Checks what the decoder checks, for builders of new federations.
    pub fn validate(&self) -> Result<(), String> {
        if self.root_keys.is_empty() || self.root_keys.len() > 255 {
            return Err(format!(
                "{} root keys (1 to 255 allowed)",
                self.root_keys.len()
            ));
        }
        if !strictly_increasing(&self.root_keys, |k| *k.as_bytes()) {
            return Err("root keys must be sorted and distinct".into());
        }
        if self.threshold == 0 || usize::from(self.threshold) > self.root_keys.len() {
            return Err(format!(
                "threshold {} of {} root keys",
                self.threshold,
                self.root_keys.len()
            ));
        }
        if self.alpha_ppm == 0 || self.alpha_ppm >= 1_000_000 {
            return Err(format!("alpha {} ppm (must be in (0, 1))", self.alpha_ppm));
        }
        if !strictly_increasing(&self.baselines, |m| m.id()) {
            return Err("baselines must be sorted by method id and distinct".into());
        }
        super::check_name(&self.name)
    }

    /// Alpha as a float, for the ranker.
    pub fn alpha(&self) -> f64 {
        f64::from(self.alpha_ppm) / 1e6
    }
}

impl Canonical for Genesis {
    fn encode(&self, w: &mut Writer) {
        w.str(&self.name);
        w.seq(&self.root_keys, put_key);
        w.u8(self.threshold);
        w.u32(self.alpha_ppm);
        w.u16(self.ranking_version);
        w.seq(&self.baselines, |w, m| m.encode(w));
    }

    fn decode(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        let name = get_name(r, "the federation name")?;
        let root_keys = r.sorted_seq(
            255,
            32,
            "the root keys",
            |r| get_key(r, "a root key"),
            |k| *k.as_bytes(),
        )?;
        let at = r.offset();
        let threshold = r.u8("the root threshold k")?;
        if root_keys.is_empty() || threshold == 0 || usize::from(threshold) > root_keys.len() {
            return Err(r.error_at(
                at,
                "the root threshold k",
                Problem::Invalid(format!(
                    "k = {threshold} with {} root keys (need 1 <= k <= n)",
                    root_keys.len()
                )),
            ));
        }
        let at = r.offset();
        let alpha_ppm = r.u32("alpha in ppm")?;
        if alpha_ppm == 0 || alpha_ppm >= 1_000_000 {
            return Err(r.error_at(
                at,
                "alpha in ppm",
                Problem::Invalid(format!("{alpha_ppm} (must be 1..999999)")),
            ));
        }
        let ranking_version = r.u16("the ranking algorithm version")?;
        let baselines = r.sorted_seq(
            MAX_ITEMS,
            4 + 96 + 2,
            "the baseline methods",
            MethodDescriptor::decode,
            |m| m.id(),
        )?;
        let _ = MAX_NAME;
        Ok(Genesis {
            name,
            root_keys,
            threshold,
            alpha_ppm,
            ranking_version,
            baselines,
        })
    }
}
