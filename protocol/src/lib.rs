//! `rb2-protocol`: everything two RB2 peers must agree on byte for byte.
//!
//! Wire types live only here (ARCHITECTURE.md): the signed record envelope and its bodies,
//! their canonical encoding, record ids, signing and verification, the feed validator, and
//! the task protocols that make results from different labs comparable.

pub mod task;
