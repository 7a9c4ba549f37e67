//! Structured logs (tracing) on stderr for long-running commands; `RB2_LOG` or `RUST_LOG`
//! filters. Colour only on a terminal, and never with `NO_COLOR` set (no-color.org).

use std::io::IsTerminal;

/// The filter when neither variable is set. Zenoh's orchestrator warns "Scouting delay
/// elapsed" on every start whose configured peers are not up yet — the normal case for the
/// first lab to start — so that target only reports errors.
const DEFAULT_FILTER: &str = "info,zenoh=warn,zenoh::net::runtime::orchestrator=error";

pub fn init() {
    let filter = std::env::var("RB2_LOG")
        .or_else(|_| std::env::var("RUST_LOG"))
        .unwrap_or_else(|_| DEFAULT_FILTER.into());
    let _ = tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::new(filter))
        .with_ansi(colour(
            std::io::stderr().is_terminal(),
            std::env::var_os("NO_COLOR"),
        ))
        .with_writer(std::io::stderr)
        .try_init();
}

/// Whether to colour: a terminal, and `NO_COLOR` unset or empty.
fn colour(terminal: bool, no_color: Option<std::ffi::OsString>) -> bool {
    terminal && no_color.is_none_or(|v| v.is_empty())
}

#[cfg(test)]
mod tests {
    use super::colour;

    #[test]
    fn colour_only_on_a_terminal_without_no_color() {
        assert!(colour(true, None));
        assert!(colour(true, Some("".into())));
        assert!(!colour(true, Some("1".into())));
        assert!(!colour(false, None));
    }
}
