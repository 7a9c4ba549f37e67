//! `rb2-ranker`: the statistical core of RB2 (DESIGN §7).
//!
//! Pure and deterministic: no I/O, no clock, no randomness except a seeded RNG passed in by
//! the caller. Every float reduction runs in a fixed order so two peers that feed the same
//! records in get bit-identical rankings, and so the same board digest. Which reduction order
//! is a federation's `ranking_version` (`version`): the current code is versions 2 and 3 (3
//! differs in one board rule), and `v1` keeps version 1's arithmetic for the federations that
//! name it.

pub mod board;
pub mod global;
pub mod hsd;
pub mod kendall;
pub mod local;
pub mod plackett_luce;
pub mod power;
pub mod studentized_range;
pub mod v1;
pub mod version;
