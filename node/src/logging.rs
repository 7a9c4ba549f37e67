//! Structured logs (tracing) for long-running commands; `RB2_LOG` or `RUST_LOG` filters.

pub fn init() {
    let filter = std::env::var("RB2_LOG")
        .or_else(|_| std::env::var("RUST_LOG"))
        .unwrap_or_else(|_| "info,zenoh=warn".into());
    let _ = tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::new(filter))
        .with_writer(std::io::stderr)
        .try_init();
}
