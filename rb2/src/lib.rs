//! The `rb2` command line as a library, so the integration tests can build the same CLI
//! into their own binary. `cmd` parses arguments and calls the libraries; nothing below it
//! calls back up.

pub mod client;
pub mod cmd;
pub mod logging;
