//! `rb2-node`: the lab node daemon and the `rb2` command-line tool (DESIGN §4, §5, §10).
//!
//! The only crate that opens sockets or store files. `store` is the redb file, `ledger` the
//! ingest pipeline and per-lab feed state, `daemon` the Zenoh-connected node, `boards` the
//! board derived with `rb2-ranker`, `web`/`http` the leaderboard page and API, `export` the
//! offline log, `cmd` one module per subcommand.

pub mod admission;
pub mod boards;
pub mod clock;
pub mod cmd;
pub mod config;
pub mod daemon;
pub mod demo;
pub mod export;
pub mod fsutil;
pub mod http;
pub mod keyfile;
pub mod ledger;
pub mod logging;
pub mod store;
pub mod submit;
pub mod web;
