//! `rb2-protocol`: everything two RB2 peers must agree on byte for byte.
//!
//! Wire types live only here (ARCHITECTURE.md): the signed record envelope and its bodies
//! (`record`, `body`), their canonical encoding (`codec`), ids (`ids`), keys and signature
//! rules (`keys`, `verify`), the feed validator (`feed`), and the task protocols that make
//! results from different labs comparable (`task`). The byte layout is specified in
//! `protocol/SPEC.md`.

pub mod author;
pub mod body;
pub mod codec;
pub mod feed;
pub mod ids;
pub mod keys;
pub mod record;
pub mod sample;
pub mod task;
pub mod verify;

pub use body::{Body, Canonical, Kind};
pub use codec::DecodeError;
pub use ids::{Digest, FederationId, LabId, MethodId, RecordId};
pub use keys::PublicKey;
pub use record::{Header, Record, SignedRecord};
