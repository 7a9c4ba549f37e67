//! A lab directory and its `rb2.toml`.
//!
//! ```text
//! LABDIR/rb2.toml     node configuration (below)
//! LABDIR/lab.key      the lab's secret key in force (rb2 keygen format)
//! LABDIR/lab.key.next a rotation's new key until it is installed; lab.key.retired-N after
//! LABDIR/genesis.rec  the federation's genesis record
//! LABDIR/cert.rec     the lab's root-approved certificate, as record 0 of its feed
//! LABDIR/store.redb   the store (created by the node)
//! ```

use std::path::{Path, PathBuf};

use anyhow::Context;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    pub lab_name: String,
    #[serde(default)]
    pub zenoh: ZenohSection,
    #[serde(default)]
    pub http: HttpSection,
    #[serde(default)]
    pub sync: SyncSection,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ZenohSection {
    /// `peer` (labs meshing directly) or `client` (labs behind zenohd routers).
    #[serde(default = "default_mode")]
    pub mode: String,
    /// Endpoints to listen on, e.g. `tcp/127.0.0.1:7447`.
    #[serde(default)]
    pub listen: Vec<String>,
    /// Endpoints of peers or routers to connect to.
    #[serde(default)]
    pub connect: Vec<String>,
    /// UDP multicast scouting. Off by default: peers are named explicitly.
    #[serde(default)]
    pub multicast_scouting: bool,
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HttpSection {
    /// Address of the HTTP leaderboard and API, e.g. `127.0.0.1:8080`; none = no HTTP.
    #[serde(default)]
    pub listen: Option<String>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SyncSection {
    /// Period of the heads round that repairs anything the live push missed.
    #[serde(default = "default_interval")]
    pub interval_ms: u64,
}

fn default_mode() -> String {
    "peer".into()
}
fn default_interval() -> u64 {
    2000
}

impl Default for ZenohSection {
    fn default() -> Self {
        ZenohSection {
            mode: default_mode(),
            listen: Vec::new(),
            connect: Vec::new(),
            multicast_scouting: false,
        }
    }
}
impl Default for SyncSection {
    fn default() -> Self {
        SyncSection {
            interval_ms: default_interval(),
        }
    }
}

/// Network settings given on the command line: `rb2 node`'s overrides of `rb2.toml`, and
/// the values `rb2 lab init` writes into it. Flags left out keep what the config has.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct NetworkArgs {
    /// Zenoh mode: `peer` or `client`.
    #[arg(long)]
    pub mode: Option<String>,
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
    #[arg(long)]
    pub sync_interval_ms: Option<u64>,
}

impl NetworkArgs {
    /// Writes the given settings into `cfg`, refusing a mode or interval the node cannot use.
    pub fn apply(self, cfg: &mut Config) -> anyhow::Result<()> {
        if let Some(m) = self.mode {
            if !matches!(m.as_str(), "peer" | "client") {
                anyhow::bail!("--mode must be peer or client, got {m:?}");
            }
            cfg.zenoh.mode = m;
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
            if i == 0 {
                anyhow::bail!("--sync-interval-ms must be at least 1");
            }
            cfg.sync.interval_ms = i;
        }
        Ok(())
    }
}

/// Paths inside a lab directory.
#[derive(Debug, Clone)]
pub struct LabDir(pub PathBuf);

impl LabDir {
    pub fn config(&self) -> PathBuf {
        self.0.join("rb2.toml")
    }
    pub fn key(&self) -> PathBuf {
        self.0.join("lab.key")
    }
    /// A new key waiting for its rotation to be approved and installed (`rb2 lab rotate-key`).
    pub fn next_key(&self) -> PathBuf {
        self.0.join("lab.key.next")
    }
    /// Where the key replaced by the rotation at feed position `seq` is kept.
    pub fn retired_key(&self, seq: u64) -> PathBuf {
        self.0.join(format!("lab.key.retired-{seq}"))
    }
    /// Makes `lab.key.next` the lab key, keeping the old one as `lab.key.retired-<seq>`.
    pub fn promote_next_key(&self, seq: u64) -> anyhow::Result<()> {
        std::fs::rename(self.key(), self.retired_key(seq))
            .with_context(|| format!("retiring {}", self.key().display()))?;
        std::fs::rename(self.next_key(), self.key())
            .with_context(|| format!("installing {}", self.next_key().display()))?;
        crate::fsutil::sync_dir(&self.0)
    }
    pub fn genesis(&self) -> PathBuf {
        self.0.join("genesis.rec")
    }
    pub fn cert(&self) -> PathBuf {
        self.0.join("cert.rec")
    }
    pub fn store(&self) -> PathBuf {
        self.0.join("store.redb")
    }

    pub fn load_config(&self) -> anyhow::Result<Config> {
        let path = self.config();
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("reading {}", path.display()))?;
        toml::from_str(&text)
            .with_context(|| format!("{} is not a valid rb2 config", path.display()))
    }

    pub fn write_config(&self, cfg: &Config) -> anyhow::Result<()> {
        crate::fsutil::write_atomic(&self.config(), toml::to_string_pretty(cfg)?.as_bytes())
    }
}

impl AsRef<Path> for LabDir {
    fn as_ref(&self) -> &Path {
        &self.0
    }
}
