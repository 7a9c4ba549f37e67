//! The board document: how a node hands its derived board to anyone who asks, the same bytes
//! over HTTP (`GET /api/board`) and Zenoh (`board/all`). Specified in SPEC.md §Board document.
//!
//! `{"digest":"<64 hex>","board":<the board's canonical bytes verbatim>}` — the digest is
//! BLAKE3 of exactly the bytes after `"board":` (up to the final `}`), so a reader can check
//! it without re-serialising anything. The board's own shape is `rb2-ranker`'s; this module
//! fixes only the framing, which must not depend on a JSON library's key order.

// Parses input a peer, a web page or a file controls: no index or slice may panic.
#![deny(clippy::indexing_slicing, clippy::string_slice)]

/// The document around `board` (a board's canonical bytes).
pub fn document(board: &[u8]) -> Vec<u8> {
    let digest = blake3::hash(board).to_hex();
    let mut out = Vec::with_capacity(board.len() + 96);
    out.extend_from_slice(b"{\"digest\":\"");
    out.extend_from_slice(digest.as_bytes());
    out.extend_from_slice(b"\",\"board\":");
    out.extend_from_slice(board);
    out.push(b'}');
    out
}

/// Why bytes are not a board document.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DocumentError {
    #[error("not a board document: it does not start with {{\"digest\":\"<64 hex>\",\"board\":")]
    Framing,
    #[error("the board document's digest {claimed} is not the BLAKE3 of its board ({actual})")]
    Digest { claimed: String, actual: String },
}

/// Splits a document into (digest, board bytes), checking the digest. The board bytes are
/// returned verbatim for the caller to parse.
pub fn split(doc: &[u8]) -> Result<(String, &[u8]), DocumentError> {
    const HEAD: &[u8] = b"{\"digest\":\"";
    const MID: &[u8] = b"\",\"board\":";
    let rest = doc.strip_prefix(HEAD).ok_or(DocumentError::Framing)?;
    let (hex, rest) = (rest.get(..64), rest.get(64..));
    let (Some(hex), Some(rest)) = (hex, rest) else {
        return Err(DocumentError::Framing);
    };
    if !hex
        .iter()
        .all(|b| b.is_ascii_digit() || (b'a'..=b'f').contains(b))
    {
        return Err(DocumentError::Framing);
    }
    let board = rest
        .strip_prefix(MID)
        .and_then(|r| r.strip_suffix(b"}"))
        .ok_or(DocumentError::Framing)?;
    let claimed = String::from_utf8_lossy(hex).into_owned();
    let actual = blake3::hash(board).to_hex().to_string();
    if claimed != actual {
        return Err(DocumentError::Digest { claimed, actual });
    }
    Ok((claimed, board))
}

/// Length of a board reply's signature block (a Zenoh attachment): key ‖ signature.
pub const REPLY_SIGNATURE_LEN: usize = 32 + 64;
/// Longest nonce a board query may carry.
pub const MAX_NONCE: usize = 64;

/// What a node signs when it answers a board query that carries a nonce: its board
/// document bound to the federation, the node, and the asker's nonce (so a reply cannot be
/// replayed into another query, or claimed by another node). SPEC.md §Board document.
pub fn reply_message(
    federation: &crate::ids::FederationId,
    node: &crate::ids::LabId,
    nonce: &[u8],
    document: &[u8],
) -> Vec<u8> {
    let mut m = Vec::with_capacity(14 + 32 + 32 + 4 + nonce.len() + 32);
    m.extend_from_slice(b"RB2BOARDREPLY\0");
    m.extend_from_slice(federation.as_bytes());
    m.extend_from_slice(node.as_bytes());
    m.extend_from_slice(&(nonce.len() as u32).to_le_bytes());
    m.extend_from_slice(nonce);
    m.extend_from_slice(blake3::hash(document).as_bytes());
    m
}

/// Why a board reply is not signed by the lab it claims to be from.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ReplyAuthError {
    #[error("the reply is not signed (no signature block)")]
    Unsigned,
    #[error("the signature block is {0} bytes, not {REPLY_SIGNATURE_LEN}")]
    BadLength(usize),
    #[error("it is signed by a key that is not the key in force of lab {0}")]
    WrongKey(String),
    #[error("no lab {0} is known to the asking node")]
    UnknownLab(String),
    #[error("the signature does not verify")]
    BadSignature,
}

/// Checks a board reply's signature block against `key`, the key in force of the lab the
/// reply claims to come from (as the asker's own node knows it).
pub fn check_reply(
    federation: &crate::ids::FederationId,
    node: &crate::ids::LabId,
    key: Option<&crate::keys::PublicKey>,
    nonce: &[u8],
    document: &[u8],
    block: Option<&[u8]>,
) -> Result<(), ReplyAuthError> {
    let block = block.ok_or(ReplyAuthError::Unsigned)?;
    let (Some(k), Some(sig)) = (block.get(..32), block.get(32..)) else {
        return Err(ReplyAuthError::BadLength(block.len()));
    };
    if block.len() != REPLY_SIGNATURE_LEN {
        return Err(ReplyAuthError::BadLength(block.len()));
    }
    let key = key.ok_or_else(|| ReplyAuthError::UnknownLab(node.short()))?;
    if key.as_bytes().as_slice() != k {
        return Err(ReplyAuthError::WrongKey(node.short()));
    }
    let sig: [u8; 64] = sig
        .try_into()
        .map_err(|_| ReplyAuthError::BadLength(block.len()))?;
    key.verify_strict(
        &reply_message(federation, node, nonce, document),
        &ed25519_dalek::Signature::from_bytes(&sig),
    )
    .map_err(|_| ReplyAuthError::BadSignature)
}

#[cfg(test)]
#[allow(clippy::indexing_slicing)]
mod tests {
    use super::*;

    #[test]
    fn a_document_splits_back_into_its_board() {
        let doc = document(br#"{"tasks":[]}"#);
        let (digest, board) = split(&doc).unwrap();
        assert_eq!(board, br#"{"tasks":[]}"#);
        assert_eq!(digest, blake3::hash(board).to_hex().to_string());
    }

    #[test]
    fn a_tampered_board_or_framing_is_refused() {
        let mut doc = document(br#"{"tasks":[1]}"#);
        let n = doc.len();
        doc[n - 3] = b'2';
        assert!(matches!(split(&doc), Err(DocumentError::Digest { .. })));
        assert_eq!(split(b"{}"), Err(DocumentError::Framing));
        assert_eq!(split(b""), Err(DocumentError::Framing));
    }
}
