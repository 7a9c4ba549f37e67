//! `rb2-protocol`: everything two RB2 peers must agree on byte for byte.
//!
//! Wire types live only here (ARCHITECTURE.md): the signed record envelope and its bodies
//! (`record`, `body`), their canonical encoding (`codec`), ids (`ids`), keys and signature
//! rules (`keys`, `verify`), the one key schedule (`schedule`), the feed validator (`feed`), the task protocols that make
//! results from different labs comparable (`task`), and every other format two programs
//! exchange: sync chunks and heads (`sync`), the board document (`board`), the export file (`export`), the admission and
//! rotation request file (`admission`) and the results file (`results`). The byte layout of
//! each is specified in `protocol/SPEC.md`.

pub mod admission;
pub mod author;
pub mod board;
pub mod body;
pub mod codec;
pub mod export;
pub mod feed;
pub mod ids;
pub mod keys;
pub mod record;
pub mod results;
/// A deterministic sample federation (fixed seeds) for tests, benchmarks and golden vectors.
#[cfg(any(test, feature = "test-support"))]
#[allow(clippy::expect_used)]
pub mod sample;
pub mod schedule;
pub mod sync;
pub mod task;
pub mod verify;

pub use body::{Body, Canonical, Kind};
pub use codec::DecodeError;
pub use ids::{Digest, FederationId, LabId, MethodId, RecordId};
pub use keys::PublicKey;
pub use record::{Header, Record, SignedRecord};
