//! `Attestation`: a lab's claim to have re-run a method, citing its own EvalRuns.
//!
//! Peers never take the claim's word: verification status is re-derived from the cited
//! runs and the trust rules. The attestation only says which runs the lab offers as its
//! independent re-run.

use serde::Serialize;

use super::{Canonical, MAX_ITEMS, MAX_TEXT};
use crate::codec::{DecodeError, Reader, Writer};
use crate::ids::{MethodId, RecordId};

#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Attestation {
    pub method: MethodId,
    /// Ids of the attesting lab's own EvalRun records; strictly increasing.
    pub runs: Vec<RecordId>,
    pub statement: String,
}

impl Canonical for Attestation {
    fn encode(&self, w: &mut Writer) {
        w.raw(self.method.as_bytes());
        w.seq(&self.runs, |w, id| w.raw(id.as_bytes()));
        w.str(&self.statement);
    }
    fn decode(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        Ok(Attestation {
            method: MethodId(r.array("the attested method id")?),
            runs: r.sorted_seq(
                MAX_ITEMS,
                32,
                "the cited EvalRun ids (sorted)",
                |r| Ok(RecordId(r.array("a record id")?)),
                |id| *id,
            )?,
            statement: r.string(MAX_TEXT, "the statement")?,
        })
    }
}
