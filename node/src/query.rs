//! Asking a federation's nodes for their boards over Zenoh (`rb2 leaderboard`), from outside
//! any daemon: a short-lived client session through the given endpoints.
//!
//! Every reply is untrusted: at most `MAX_ANSWERS` are kept, a document larger than
//! `MAX_DOCUMENT` is refused unread, and a document is kept only if its digest is the BLAKE3
//! of the board bytes it carries and those bytes are JSON. What was refused is returned with
//! the reason, so the caller can say which peer misbehaved. A node counts once however often
//! it answers, and not at all if two of the answers in its name differ. And it counts only
//! when its reply is signed, for this query's nonce, by the key in force of the lab it
//! claims to be (as the asker's own node knows the federation's keys): a keyless peer
//! answering in other labs' names with copies of a real board adds nobody to the count.

use std::time::Duration;

use std::collections::BTreeMap;

use rb2_protocol::ids::{FederationId, LabId};
use rb2_protocol::keys::PublicKey;
use rb2_store::lab::Config;
use zenoh::query::ConsolidationMode;

use crate::daemon::{KeyExprs, zenoh_config};
use crate::error::{NodeError, NodeResult};

/// Largest board document accepted from a peer.
pub const MAX_DOCUMENT: usize = 64 << 20;
/// Most answers kept from one query (a peer can answer many times).
pub const MAX_ANSWERS: usize = 1024;

/// A board a node sent whose digest checks out.
#[derive(Debug, Clone)]
pub struct PeerBoard {
    pub node: LabId,
    pub digest: String,
    /// The board, parsed from the exact bytes the digest covers.
    pub board: serde_json::Value,
}

/// What the nodes answered: verified boards, and refusals with their reason.
#[derive(Debug, Default)]
pub struct Answers {
    pub boards: Vec<PeerBoard>,
    pub refused: Vec<(LabId, String)>,
    /// Nodes that answered twice with different boards: anyone can answer in a node's name,
    /// so none of their answers counts.
    pub spoofed: std::collections::BTreeSet<LabId>,
}

impl Answers {
    /// Adds one checked answer. A node counts once: the same board again is ignored, and a
    /// different board under the same node id refuses every answer of that id.
    pub fn add(&mut self, node: LabId, checked: Result<PeerBoard, String>) {
        if self.spoofed.contains(&node) {
            return;
        }
        match checked {
            Err(why) => self.refused.push((node, why)),
            Ok(b) => match self.boards.iter().position(|p| p.node == node) {
                None => self.boards.push(b),
                Some(i) if self.boards.get(i).is_some_and(|p| p.digest == b.digest) => {}
                Some(i) => {
                    self.boards.remove(i);
                    self.spoofed.insert(node);
                    self.refused.push((
                        node,
                        "answered twice with different boards (someone answers in its name); \
                         neither counts"
                            .into(),
                    ));
                }
            },
        }
    }
}

fn size_ok(len: usize) -> Result<(), String> {
    if len > MAX_DOCUMENT {
        return Err(format!(
            "a board document of {len} bytes (the limit is {MAX_DOCUMENT})"
        ));
    }
    Ok(())
}

/// Checks one reply.
pub fn check_document(node: LabId, doc: &[u8]) -> Result<PeerBoard, String> {
    size_ok(doc.len())?;
    let (digest, board) = rb2_protocol::board::split(doc).map_err(|e| e.to_string())?;
    let board = serde_json::from_slice(board).map_err(|e| format!("its board is not JSON: {e}"))?;
    Ok(PeerBoard {
        node,
        digest,
        board,
    })
}

/// The key in force of every feed a ledger holds (what signed board replies are checked
/// against).
pub fn lab_keys(ledger: &rb2_store::ledger::Ledger) -> BTreeMap<LabId, PublicKey> {
    ledger
        .feeds()
        .filter_map(|f| Some((f.lab(), f.key_for(f.next_seq())?)))
        .collect()
}

/// Every board document that answered within `timeout`, checked, and kept only if signed
/// by the key `keys` holds for the lab it names.
pub async fn boards(
    cfg: &Config,
    federation: &FederationId,
    timeout: Duration,
    keys: &BTreeMap<LabId, PublicKey>,
) -> NodeResult<Answers> {
    let nonce = hex::encode(rand::random::<[u8; 16]>());
    let exprs = KeyExprs::new(federation);
    let mut zc = zenoh_config(cfg)?;
    zc.insert_json5("connect/timeout_ms", "5000")
        .map_err(|e| NodeError::ZenohConfig {
            key: "connect/timeout_ms".into(),
            value: "5000".into(),
            why: e.to_string(),
        })?;
    let session = zenoh::open(zc)
        .await
        .map_err(|e| NodeError::Unreachable(e.to_string()))?;
    // Declarations reach a new session shortly after it connects: ask a few times.
    let mut out = Answers::default();
    for attempt in 0..4 {
        tokio::time::sleep(Duration::from_millis(if attempt == 0 { 1000 } else { 700 })).await;
        let replies = session
            .get(format!("{}?nonce={nonce}", exprs.all_boards("all")))
            .consolidation(ConsolidationMode::None)
            .timeout(timeout)
            .await
            .map_err(NodeError::from)?;
        while let Ok(reply) = replies.recv_async().await {
            if out.boards.len() + out.refused.len() >= MAX_ANSWERS {
                break;
            }
            let Ok(sample) = reply.result() else { continue };
            let Some(node) = exprs.node_of(sample.key_expr().as_str()) else {
                continue;
            };
            // The size is checked before the payload is copied out of zenoh's buffers.
            let payload = sample.payload();
            let block = sample.attachment().map(|a| a.to_bytes().into_owned());
            let checked = size_ok(payload.len()).and_then(|()| {
                let doc = payload.to_bytes();
                rb2_protocol::board::check_reply(
                    federation,
                    &node,
                    keys.get(&node),
                    nonce.as_bytes(),
                    &doc,
                    block.as_deref(),
                )
                .map_err(|e| format!("not authenticated: {e}"))?;
                check_document(node, &doc)
            });
            out.add(node, checked);
        }
        if !out.boards.is_empty() {
            break;
        }
    }
    let _ = session.close().await;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_a_document_whose_digest_matches_its_board_is_kept() {
        let node = LabId([7; 32]);
        let good = rb2_protocol::board::document(br#"{"tasks":[]}"#);
        assert!(check_document(node, &good).is_ok());
        let mut forged = good.clone();
        let n = forged.len();
        forged[n - 3] = b'X';
        assert!(
            check_document(node, &forged)
                .unwrap_err()
                .contains("not the BLAKE3")
        );
        let not_json = rb2_protocol::board::document(b"{not json");
        assert!(
            check_document(node, &not_json)
                .unwrap_err()
                .contains("not JSON")
        );
        let huge = vec![b' '; MAX_DOCUMENT + 1];
        assert!(check_document(node, &huge).unwrap_err().contains("limit"));

        // One node answering twice counts once; two different boards in its name, never.
        let mut answers = Answers::default();
        let other = rb2_protocol::board::document(br#"{"tasks":[1]}"#);
        answers.add(node, check_document(node, &good));
        answers.add(node, check_document(node, &good));
        assert_eq!(answers.boards.len(), 1);
        answers.add(node, check_document(node, &other));
        answers.add(node, check_document(node, &good));
        assert!(answers.boards.is_empty());
        assert_eq!(answers.refused.len(), 1, "{:?}", answers.refused);
        assert!(check_document(node, &huge).unwrap_err().contains("limit"));
    }
}
