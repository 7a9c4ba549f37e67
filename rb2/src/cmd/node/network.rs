//! Network settings given on the command line: `rb2 node`'s overrides of `rb2.toml`, the
//! values `rb2 lab init` writes into it, and the link TLS files of the commands that run
//! without a lab directory (`rb2 router`, `rb2 sync`, `rb2 mirror`, `rb2 leaderboard
//! --genesis`), which a lab gives in `[zenoh.tls]`.

use std::path::PathBuf;

use rb2_store::lab::{Config, TlsSection};

/// Zenoh's session mode for a lab node.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Mode {
    /// Connects to peers and routers, and accepts connections.
    Peer,
    /// Connects to routers only.
    Client,
}

impl Mode {
    fn as_str(self) -> &'static str {
        match self {
            Mode::Peer => "peer",
            Mode::Client => "client",
        }
    }
}

/// Flags left out keep what the config has.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct NetworkArgs {
    /// Zenoh mode.
    #[arg(long, value_enum)]
    pub mode: Option<Mode>,
    /// Zenoh endpoint to listen on (repeatable; replaces the configured list).
    #[arg(long)]
    pub listen: Vec<String>,
    /// Zenoh endpoint of a peer or router (repeatable; replaces the configured list).
    #[arg(long)]
    pub connect: Vec<String>,
    /// HTTP address of the leaderboard and API, e.g. 127.0.0.1:8080.
    #[arg(long)]
    pub http: Option<String>,
    /// Period of the pull round that repairs anything the live push missed, in milliseconds.
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    pub sync_interval_ms: Option<u64>,
}

impl NetworkArgs {
    /// Writes the given settings into `cfg`.
    pub fn apply(self, cfg: &mut Config) {
        if let Some(m) = self.mode {
            cfg.zenoh.mode = m.as_str().to_owned();
        }
        if !self.listen.is_empty() {
            cfg.zenoh.listen = self.listen;
        }
        if !self.connect.is_empty() {
            cfg.zenoh.connect = self.connect;
        }
        if let Some(h) = self.http {
            cfg.http.listen = Some(h);
        }
        if let Some(i) = self.sync_interval_ms {
            cfg.sync.interval_ms = i;
        }
    }
}

/// Mutual TLS on every Zenoh link, as `[zenoh.tls]` gives a node: all three files or none.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct LinkTlsArgs {
    /// The federation's link CA certificate (PEM): with --tls-cert and --tls-key, mutual TLS
    /// on every link (every endpoint must then be tls/…).
    #[arg(long, requires_all = ["tls_cert", "tls_key"])]
    pub tls_ca: Option<PathBuf>,
    /// This program's link certificate (PEM), issued by that CA (`deploy/tls/link-cert.sh`).
    #[arg(long, requires = "tls_ca")]
    pub tls_cert: Option<PathBuf>,
    /// Its private key (PEM, PKCS#8).
    #[arg(long, requires = "tls_ca")]
    pub tls_key: Option<PathBuf>,
}

impl LinkTlsArgs {
    /// The `[zenoh.tls]` section these flags make (`None`: plain links).
    pub fn section(self) -> Option<TlsSection> {
        match (self.tls_ca, self.tls_cert, self.tls_key) {
            (Some(ca), Some(certificate), Some(key)) => Some(TlsSection {
                ca,
                certificate,
                key,
            }),
            _ => None,
        }
    }
}
