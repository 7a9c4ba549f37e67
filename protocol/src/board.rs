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
