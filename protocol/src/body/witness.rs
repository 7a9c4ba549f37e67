//! `Witness`: the feed heads a lab has seen. Witnesses make withheld or forked histories
//! visible: a head someone witnessed but a peer cannot fetch is a gap to chase.

use serde::Serialize;

use super::{Canonical, MAX_ITEMS};
use crate::codec::{DecodeError, Reader, Writer};
use crate::ids::{LabId, RecordId};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Head {
    pub lab: LabId,
    pub seq: u64,
    pub id: RecordId,
}

#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Witness {
    /// Strictly increasing by lab.
    pub heads: Vec<Head>,
}

impl Canonical for Witness {
    fn encode(&self, w: &mut Writer) {
        w.seq(&self.heads, |w, h| {
            w.raw(h.lab.as_bytes());
            w.u64(h.seq);
            w.raw(h.id.as_bytes());
        });
    }
    fn decode(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        let heads = r.sorted_seq(
            MAX_ITEMS,
            72,
            "the witnessed heads (sorted by lab)",
            |r| {
                Ok(Head {
                    lab: LabId(r.array("a lab id")?),
                    seq: r.u64("a sequence number")?,
                    id: RecordId(r.array("a record id")?),
                })
            },
            |h| h.lab,
        )?;
        Ok(Witness { heads })
    }
}
