//! `rb2-store`: a lab's federation state on disk, with no network (DESIGN §3, §4).
//!
//! `db` is the redb file (records, heads, evidence) and its consistency check; `ledger` the
//! ingest pipeline and per-lab feed state, the one place records are accepted; `board`
//! derives the board from what the ledger counts; `export` makes an export of a store and
//! replays one strictly; `submit` turns a results file into the bodies a lab signs; `lab`
//! is the lab directory (`rb2.toml`, keys, genesis, certificate) and opening it for signing;
//! `keyfile` the secret key files; `budget` the byte budget for records not yet accepted;
//! `influence` and `plan` re-rank a verified log's board (leave-one-out refits, power);
//! `seeded` signs results files into an offline federation with seeded keys, which
//! `validity` ranks for `rb2 study validity`. The daemon (`rb2-node`) and the `rb2` binary build on
//! this; neither opens a store file any other way.

pub mod admin;
pub mod board;
pub mod budget;
pub mod clock;
pub mod db;
pub mod error;
pub mod export;
pub mod fsutil;
pub mod influence;
pub mod keyfile;
pub mod lab;
pub mod ledger;
pub mod plan;
pub mod seeded;
pub mod submit;
pub mod trials;
pub mod trials_csv;
pub mod trials_parquet;
pub mod validity;

pub use db::{Store, StoreError};
pub use error::LabError;
pub use ledger::{IngestReport, Ledger, Rejected, Rejection};
