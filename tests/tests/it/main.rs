//! The federation's multi-node integration tests, one module per story, linked into one test
//! binary: each module needs the whole node (Zenoh, redb, the robot layer), and one link of
//! that instead of nine keeps a cold CI build short. nextest still runs every test in its own
//! process, so the stories stay isolated from each other.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests and benches may panic on a broken fixture

mod admission_story;
mod adversary;
mod catchup;
mod crash;
mod eclipse;
mod export_ingest;
mod federation;
mod flood;
mod forged_board;
mod http_limits;
mod import;
mod log_flood;
mod names;
mod revocation;
mod rotation;
mod signing_surface;
mod startup;
mod store_lock;
mod strangers;
