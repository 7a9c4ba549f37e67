//! Zenoh key expressions, all under `rb2/<federation-id-short>/` (DESIGN §5).
//!
//! Queryables are per node (`node/<lab>/...`) so a query can target the one peer that has
//! the range it needs, and a heads query learns which peer holds what.

use rb2_protocol::ids::{FederationId, LabId};

#[derive(Debug, Clone)]
pub struct KeyExprs {
    prefix: String,
}

impl KeyExprs {
    pub fn new(federation: &FederationId) -> Self {
        KeyExprs {
            prefix: format!("rb2/{}", federation.short()),
        }
    }
    /// Live push of one record.
    pub fn record(&self, lab: &LabId, seq: u64) -> String {
        format!("{}/rec/{}/{seq}", self.prefix, lab.to_hex())
    }
    pub fn all_records(&self) -> String {
        format!("{}/rec/**", self.prefix)
    }
    pub fn heads_of(&self, node: &LabId) -> String {
        format!("{}/node/{}/heads", self.prefix, node.to_hex())
    }
    pub fn all_heads(&self) -> String {
        format!("{}/node/*/heads", self.prefix)
    }
    /// Queryable serving any lab's records from `node`'s store.
    pub fn feed_queryable(&self, node: &LabId) -> String {
        format!("{}/node/{}/feed/*", self.prefix, node.to_hex())
    }
    pub fn feed(&self, node: &LabId, lab: &LabId, from: u64, to: u64) -> String {
        format!(
            "{}/node/{}/feed/{}?from={from};to={to}",
            self.prefix,
            node.to_hex(),
            lab.to_hex()
        )
    }
    /// The concrete key a node's feed replies for `lab` travel on.
    pub fn feed_of(&self, node: &LabId, lab: &LabId) -> String {
        format!(
            "{}/node/{}/feed/{}",
            self.prefix,
            node.to_hex(),
            lab.to_hex()
        )
    }
    /// The concrete key a node's board replies travel on.
    pub fn board_of(&self, node: &LabId, task: &str) -> String {
        format!("{}/node/{}/board/{task}", self.prefix, node.to_hex())
    }
    pub fn board_queryable(&self, node: &LabId) -> String {
        format!("{}/node/{}/board/*", self.prefix, node.to_hex())
    }
    pub fn all_boards(&self, task: &str) -> String {
        format!("{}/node/*/board/{task}", self.prefix)
    }
    /// Live push of equivocation proofs (outside any feed: any node forwards any proof).
    pub fn proof(&self) -> String {
        format!("{}/proof", self.prefix)
    }
    /// Queryable serving every proof `node` holds.
    pub fn proofs_of(&self, node: &LabId) -> String {
        format!("{}/node/{}/proofs", self.prefix, node.to_hex())
    }
    pub fn all_proofs(&self) -> String {
        format!("{}/node/*/proofs", self.prefix)
    }
    pub fn alive(&self, node: &LabId) -> String {
        format!("{}/alive/{}", self.prefix, node.to_hex())
    }
    pub fn all_alive(&self) -> String {
        format!("{}/alive/*", self.prefix)
    }

    /// The node id in a `.../node/<lab>/...` key.
    pub fn node_of(&self, key: &str) -> Option<LabId> {
        let rest = key.strip_prefix(&self.prefix)?.strip_prefix("/node/")?;
        rest.split('/').next()?.parse().ok()
    }
    /// The last path segment of a key, parsed as a lab id.
    pub fn last_lab(key: &str) -> Option<LabId> {
        key.rsplit('/').next()?.parse().ok()
    }
}
