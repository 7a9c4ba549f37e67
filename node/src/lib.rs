//! `rb2-node`: the lab node daemon (DESIGN §5, §10).
//!
//! The only crate that opens sockets. `daemon` wires the store and ledger (`rb2-store`) to a
//! Zenoh session (live push, `heads`/`feed`/`board` queryables, liveliness, pull rounds);
//! `refresh` keeps the derived board current; `web`/`http` serve the public, read-only
//! leaderboard page and API; `admin` the lab's signing API (loopback, behind a token). It
//! never ranks anything itself and never trusts a peer's board. `sim` (feature `fault-sim`)
//! runs the same sync logic over a seeded simulated network (`rb2 fault-sweep`).

pub mod admin;
pub mod campaigns;
pub mod daemon;
pub mod error;
pub mod http;
pub mod influence;
pub mod ops;
pub mod query;
pub mod refresh;
pub mod router;
#[cfg(any(test, feature = "fault-sim"))]
pub mod sim;
pub mod sync_client;
pub mod web;

pub use error::{NodeError, NodeResult};
