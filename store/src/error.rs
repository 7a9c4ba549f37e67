//! Why a lab-directory operation failed: typed, and each variant a sentence that names the
//! file or the value at fault (the `rb2` binary prints it as it is).

use std::path::{Path, PathBuf};

use crate::db::StoreError;
use crate::ledger::{LedgerError, Rejection};

#[derive(Debug, thiserror::Error)]
pub enum LabError {
    #[error("{what} {}: {source}", path.display())]
    Io {
        what: &'static str,
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{} is not a valid rb2 config: {source}", path.display())]
    Config {
        path: PathBuf,
        #[source]
        source: toml::de::Error,
    },
    #[error("cannot write the rb2 config: {0}")]
    ConfigWrite(#[from] toml::ser::Error),
    #[error("{}: {why}", path.display())]
    KeyFile { path: PathBuf, why: String },
    #[error("{} is not a node admin file: {why}", path.display())]
    AdminFile { path: PathBuf, why: String },
    #[error("public key {arg}: {why}")]
    PublicKey { arg: String, why: String },
    #[error("{}: not a valid RB2 record: {source}", path.display())]
    Record {
        path: PathBuf,
        #[source]
        source: rb2_protocol::codec::DecodeError,
    },
    #[error("{}: the certificate was not accepted: {}", path.display(), sentences(.rejected))]
    CertRefused {
        path: PathBuf,
        rejected: Vec<Rejection>,
    },
    #[error("{} is not the key in force for lab {lab} (expected public key {expected})", path.display())]
    NotKeyInForce {
        path: PathBuf,
        lab: String,
        expected: String,
    },
    #[error("cannot sign the record: {0}")]
    Sign(#[from] rb2_protocol::record::BuildError),
    #[error("own records refused: {}", sentences(.0))]
    OwnRecordsRefused(Vec<Rejection>),
    #[error(
        "this lab has registered {registered} of the {cap} new methods its federation's genesis \
         allows per {period_s} s; {asked} more would not be counted (the next period starts at \
         {next_period_ms} ms Unix time)"
    )]
    RegistrationCap {
        registered: u32,
        asked: usize,
        cap: u32,
        period_s: u64,
        next_period_ms: u64,
    },
    #[error(
        "this lab's store was salvaged from a damaged file, and its peers may hold more of its \
         own feed than it does: it signs nothing until a pull round of its node has found no \
         peer ahead of it (or, if no peer ever held more, `rb2 store check --dir LAB \
         --confirm-own-feed`); nothing was signed"
    )]
    OwnFeedUnconfirmed,
    #[error("{field}: {why}")]
    Results { field: &'static str, why: String },
    #[error(transparent)]
    ResultsFile(#[from] rb2_protocol::results::ResultsError),
    #[error(transparent)]
    Identity(#[from] crate::submit::IdentityError),
    /// Every store error names the store file or what in it is wrong (and is not repeated
    /// as a source: `{:#}` chains printed it twice).
    #[error(transparent)]
    Store(#[from] StoreError),
    #[error(transparent)]
    Ledger(#[from] LedgerError),
}

impl LabError {
    /// An I/O error on `path` while doing `what` ("reading", "writing", …).
    pub fn io(what: &'static str, path: &Path) -> impl FnOnce(std::io::Error) -> LabError {
        let path = path.to_path_buf();
        move |source| LabError::Io { what, path, source }
    }
}

/// Rejections as one line: "lab/seq: reason; …".
fn sentences(rejected: &[Rejection]) -> String {
    rejected.iter().map(sentence).collect::<Vec<_>>().join("; ")
}

/// One rejection as "record lab/seq: reason".
pub(crate) fn sentence(r: &Rejection) -> String {
    match (r.lab, r.seq) {
        (Some(l), Some(s)) => format!("record {}/{s}: {}", l.short(), r.reason),
        _ => r.reason.to_string(),
    }
}
