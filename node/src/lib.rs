//! `rb2-node`: the lab node daemon (DESIGN §5, §10).
//!
//! The only crate that opens sockets. `daemon` wires the store and ledger (`rb2-store`) to a
//! Zenoh session (live push, `heads`/`feed`/`board` queryables, liveliness, pull rounds);
//! `refresh` keeps the derived board current; `web`/`http` serve the public, read-only
//! leaderboard page and API; `admin` the lab's signing API (loopback, behind a token). It
//! never ranks anything itself and never trusts a peer's board.

pub mod admin;
pub mod campaigns;
pub mod daemon;
pub mod error;
pub mod http;
pub mod ops;
pub mod query;
pub mod refresh;
pub mod router;
pub mod sync_client;
pub mod web;

pub use error::{NodeError, NodeResult};
