//! A lab directory and its `rb2.toml`.
//!
//! ```text
//! LABDIR/rb2.toml     node configuration (below)
//! LABDIR/lab.key      the lab's secret key in force (rb2 keygen format)
//! LABDIR/lab.key.next a rotation's new key until it is installed; lab.key.retired-N after
//! LABDIR/genesis.rec  the federation's genesis record
//! LABDIR/cert.rec     the lab's root-approved certificate, as record 0 of its feed
//! LABDIR/store.redb   the store (created by the node)
//! LABDIR/node.admin   the running node's admin address and token (mode 0600; see `admin`)
//! ```

use std::path::{Path, PathBuf};

use ed25519_dalek::SigningKey;
use rb2_protocol::author::Author;
use rb2_protocol::body::Body;
use rb2_protocol::ids::LabId;
use rb2_protocol::keys::PublicKey;
use rb2_protocol::record::SignedRecord;
use serde::{Deserialize, Serialize};

use crate::db::Store;
use crate::error::LabError;
use crate::ledger::Ledger;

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
    #[serde(default)]
    pub admin: AdminSection,
    #[serde(default, skip_serializing_if = "CampaignsSection::is_empty")]
    pub campaigns: CampaignsSection,
}

/// Campaigns the node runs when it starts (`rb2 node`, with the simulator).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CampaignsSection {
    /// Campaign files (`rb2 campaign plan`), relative to the lab directory; each resumes
    /// from its journal, and each method's EvalRun is signed as it finishes.
    #[serde(default)]
    pub run: Vec<PathBuf>,
}

impl CampaignsSection {
    pub fn is_empty(&self) -> bool {
        self.run.is_empty()
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AdminSection {
    /// Address of the node's signing surface (`POST /api/submit`, `/api/records`); it must be
    /// a loopback address. Port 0 picks a free one; `node.admin` says which.
    #[serde(default = "default_admin_listen")]
    pub listen: String,
}

impl Default for AdminSection {
    fn default() -> Self {
        AdminSection {
            listen: default_admin_listen(),
        }
    }
}

fn default_admin_listen() -> String {
    "127.0.0.1:0".into()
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
    /// Mutual TLS on every Zenoh link (`deploy/README.md` § TLS). With it, every endpoint
    /// must be `tls/…`, and a link opens only between two holders of certificates from the
    /// federation's link CA.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tls: Option<TlsSection>,
}

/// `[zenoh.tls]`: PEM files; a relative path is relative to the lab directory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TlsSection {
    /// The federation's link CA certificate: the one issuer this node accepts, both ways.
    pub ca: PathBuf,
    /// This node's link certificate, issued by that CA, for client and server use; its
    /// subject alternative names must cover the addresses other nodes dial.
    pub certificate: PathBuf,
    /// The certificate's private key (PKCS#8).
    pub key: PathBuf,
}

impl TlsSection {
    /// The same files, relative paths taken from `base`.
    pub fn resolved(&self, base: &Path) -> TlsSection {
        let at = |p: &PathBuf| {
            if p.is_absolute() {
                p.clone()
            } else {
                base.join(p)
            }
        };
        TlsSection {
            ca: at(&self.ca),
            certificate: at(&self.certificate),
            key: at(&self.key),
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HttpSection {
    /// Address of the HTTP leaderboard and API, e.g. `127.0.0.1:8080`; none = no HTTP.
    #[serde(default)]
    pub listen: Option<String>,
    /// A connection is closed when a request's headers (or, once idle, the next request's)
    /// have not arrived within this time.
    #[serde(default = "default_header_timeout")]
    pub header_timeout_ms: u64,
    /// A request (reading its body and answering it) taking longer is answered 408.
    #[serde(default = "default_request_timeout")]
    pub request_timeout_ms: u64,
    /// Open connections per listener; beyond it new ones are closed at once. The node lowers
    /// it to half its file-descriptor limit (which it raises at start where allowed).
    #[serde(default = "default_max_connections")]
    pub max_connections: usize,
    /// Most leave-one-out refits behind the page's "what the ranking hangs on" section
    /// (each lab, then each campaign; `rb2 influence` does them all offline). The node runs
    /// them in the background, one at a time, once its board has been still for a while;
    /// 0 turns the section off.
    #[serde(default = "default_influence_refits")]
    pub influence_refits: usize,
}

impl Default for HttpSection {
    fn default() -> Self {
        HttpSection {
            listen: None,
            header_timeout_ms: default_header_timeout(),
            request_timeout_ms: default_request_timeout(),
            max_connections: default_max_connections(),
            influence_refits: default_influence_refits(),
        }
    }
}

fn default_header_timeout() -> u64 {
    10_000
}
fn default_request_timeout() -> u64 {
    60_000
}
fn default_max_connections() -> usize {
    1024
}
fn default_influence_refits() -> usize {
    64
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SyncSection {
    /// Period of the heads round that repairs anything the live push missed.
    #[serde(default = "default_interval")]
    pub interval_ms: u64,
    /// Bytes a node may hold of records it has not accepted yet (the live queue and records
    /// buffered behind gaps, together); beyond it records are dropped and pulled again.
    #[serde(default = "default_unverified_budget")]
    pub unverified_budget_bytes: usize,
}

fn default_mode() -> String {
    "peer".into()
}
fn default_interval() -> u64 {
    2000
}
fn default_unverified_budget() -> usize {
    crate::budget::DEFAULT_UNVERIFIED_BYTES
}

impl Default for ZenohSection {
    fn default() -> Self {
        ZenohSection {
            mode: default_mode(),
            listen: Vec::new(),
            connect: Vec::new(),
            multicast_scouting: false,
            tls: None,
        }
    }
}
impl Default for SyncSection {
    fn default() -> Self {
        SyncSection {
            interval_ms: default_interval(),
            unverified_budget_bytes: default_unverified_budget(),
        }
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
    pub fn promote_next_key(&self, seq: u64) -> Result<(), LabError> {
        std::fs::rename(self.key(), self.retired_key(seq))
            .map_err(LabError::io("retiring", &self.key()))?;
        std::fs::rename(self.next_key(), self.key())
            .map_err(LabError::io("installing", &self.next_key()))?;
        crate::fsutil::sync_dir(&self.0)
    }
    pub fn genesis(&self) -> PathBuf {
        self.0.join("genesis.rec")
    }
    pub fn cert(&self) -> PathBuf {
        self.0.join("cert.rec")
    }
    /// The running node's admin address and token ([`crate::admin::AdminFile`]).
    pub fn admin(&self) -> PathBuf {
        self.0.join("node.admin")
    }
    pub fn store(&self) -> PathBuf {
        self.0.join("store.redb")
    }

    pub fn load_config(&self) -> Result<Config, LabError> {
        let path = self.config();
        let text = std::fs::read_to_string(&path).map_err(LabError::io("reading", &path))?;
        let mut cfg: Config =
            toml::from_str(&text).map_err(|source| LabError::Config { path, source })?;
        if let Some(tls) = &cfg.zenoh.tls {
            cfg.zenoh.tls = Some(tls.resolved(&self.0));
        }
        Ok(cfg)
    }

    pub fn write_config(&self, cfg: &Config) -> Result<(), LabError> {
        crate::fsutil::write_atomic(&self.config(), toml::to_string_pretty(cfg)?.as_bytes())
    }
}

impl AsRef<Path> for LabDir {
    fn as_ref(&self) -> &Path {
        &self.0
    }
}

/// The ledger and this lab's own feed writer.
pub struct State {
    pub ledger: Ledger,
    pub author: Author,
    key: SigningKey,
    last_time_ms: u64,
}

/// A lab directory opened for signing: its store and ledger, the key in force, its lab id.
pub struct OpenedLab {
    pub store: Store,
    pub ledger: Ledger,
    pub key: SigningKey,
    /// From the certificate (record 0): a lab keeps its id across key rotations.
    pub lab: LabId,
}

impl OpenedLab {
    /// The store and a signing state for the lab's own feed (for work without the daemon).
    pub fn into_state(self) -> (Store, State) {
        (self.store, State::new(self.ledger, self.key, self.lab))
    }
}

/// Opens the lab's store, seeds it from the lab directory on first start, and rebuilds
/// the ledger. Used by the daemon and by offline commands (submit without a daemon).
/// Waits up to `crate::db::LOCK_WAIT` for another process holding the store.
pub fn open_lab(dir: &LabDir) -> Result<OpenedLab, LabError> {
    open_lab_waiting(dir, crate::db::LOCK_WAIT)
}

/// Like [`open_lab`], waiting at most `wait` for the store's lock.
pub fn open_lab_waiting(dir: &LabDir, wait: std::time::Duration) -> Result<OpenedLab, LabError> {
    let genesis = read_record(&dir.genesis())?;
    let cert = read_record(&dir.cert())?;
    let lab = cert.header().lab;
    let store = Store::open_waiting(&dir.store(), wait)?;
    store.init_genesis(&genesis)?;
    let mut ledger = Ledger::load(&store, &genesis)?;
    if ledger.feed(&lab).and_then(|f| f.head()).is_none() {
        let report = ledger.ingest(&store, vec![cert.bytes().to_vec()])?;
        if report.appended.is_empty() {
            return Err(LabError::CertRefused {
                path: dir.cert(),
                rejected: report.rejected,
            });
        }
    }
    let key = key_in_force(dir, &ledger, &lab)?;
    Ok(OpenedLab {
        store,
        ledger,
        key,
        lab,
    })
}

/// `lab.key`, once it is the key the feed expects next. A rotation commits its `KeyRotate`
/// before it switches the key files; if it stopped in between, the switch is finished here.
fn key_in_force(dir: &LabDir, ledger: &Ledger, lab: &LabId) -> Result<SigningKey, LabError> {
    let key = crate::keyfile::read(&dir.key())?;
    let Some(feed) = ledger.feed(lab) else {
        return Ok(key);
    };
    let want = feed.key_for(feed.next_seq());
    if want.is_none_or(|w| w == PublicKey::from(&key)) {
        return Ok(key);
    }
    if dir.next_key().exists() {
        let next = crate::keyfile::read(&dir.next_key())?;
        if want == Some(PublicKey::from(&next)) {
            dir.promote_next_key(feed.next_seq().saturating_sub(1))?;
            tracing::info!(lab = %lab.short(), "finished a key rotation: lab.key is the new key");
            return Ok(next);
        }
    }
    Err(LabError::NotKeyInForce {
        path: dir.key(),
        lab: lab.to_hex(),
        expected: want.map(|k| hex::encode(k.as_bytes())).unwrap_or_default(),
    })
}

/// Reads a record file: raw bytes, or hex text (whitespace ignored).
pub fn read_record_bytes(path: &Path) -> Result<Vec<u8>, LabError> {
    let raw = std::fs::read(path).map_err(LabError::io("reading", path))?;
    let text: Vec<u8> = raw
        .iter()
        .copied()
        .filter(|b| !b.is_ascii_whitespace())
        .collect();
    if !text.is_empty() && text.iter().all(u8::is_ascii_hexdigit) && text.len().is_multiple_of(2) {
        // Even-length ASCII hex digits: decoding cannot fail.
        return Ok(hex::decode(&text).unwrap_or_default());
    }
    Ok(raw)
}

/// Reads and strictly decodes a record file (signatures are checked by whoever ingests it).
pub fn read_record(path: &Path) -> Result<SignedRecord, LabError> {
    let bytes = read_record_bytes(path)?;
    SignedRecord::decode(&bytes).map_err(|source| LabError::Record {
        path: path.to_path_buf(),
        source,
    })
}

impl State {
    pub fn new(ledger: Ledger, key: SigningKey, lab: LabId) -> State {
        let head = ledger.feed(&lab).and_then(|f| f.head());
        let author = Author::resume(ledger.federation(), lab, key.clone(), head);
        State {
            ledger,
            author,
            key,
            last_time_ms: 0,
        }
    }

    /// Signs `bodies` as the next records of this lab's feed and commits them.
    pub fn author(
        &mut self,
        store: &Store,
        bodies: Vec<Body>,
    ) -> Result<Vec<SignedRecord>, LabError> {
        self.author_at(store, bodies, crate::clock::now_ms())
    }

    /// [`State::author`] with the wall clock read as `now_ms` (the fault simulator's virtual
    /// clock; never earlier than the last record this state signed).
    pub fn author_at(
        &mut self,
        store: &Store,
        bodies: Vec<Body>,
        now_ms: u64,
    ) -> Result<Vec<SignedRecord>, LabError> {
        if store.own_feed_unconfirmed()? {
            return Err(LabError::OwnFeedUnconfirmed);
        }
        // The feed may have grown by records of this lab pulled back from peers (after a
        // salvage): sign after the ledger's head, never after a stale one, which would fork.
        self.resync_author();
        self.check_registration_cap(&bodies, now_ms)?;
        let mut recs = Vec::with_capacity(bodies.len());
        for body in bodies {
            let now = now_ms.max(self.last_time_ms);
            match self.author.append(body, now) {
                Ok(r) => {
                    self.last_time_ms = now;
                    recs.push(r);
                }
                Err(e) => {
                    self.resync_author();
                    return Err(LabError::Sign(e));
                }
            }
        }
        let report = self
            .ledger
            .ingest(store, recs.iter().map(|r| r.bytes().to_vec()).collect());
        match report {
            Ok(r) if r.appended.len() == recs.len() => Ok(r.appended),
            Ok(r) => {
                self.resync_author();
                Err(LabError::OwnRecordsRefused(r.rejected))
            }
            Err(e) => {
                self.resync_author();
                Err(e.into())
            }
        }
    }

    /// Signs a board reply for `nonce` (`rb2_protocol::board::reply_message`) with the key
    /// in force: the signature block `key ‖ signature` a node attaches to its answer.
    pub fn sign_board_reply(&self, nonce: &[u8], document: &[u8]) -> Vec<u8> {
        use ed25519_dalek::Signer;
        let msg = rb2_protocol::board::reply_message(
            &self.ledger.federation(),
            &self.author.lab(),
            nonce,
            document,
        );
        let mut block = PublicKey::from(&self.key).as_bytes().to_vec();
        block.extend_from_slice(&self.key.sign(&msg).to_bytes());
        block
    }

    /// Refuses `bodies` if their new method registrations would take this lab past the
    /// genesis's registration cap in the current period (the board would not count them).
    fn check_registration_cap(&self, bodies: &[Body], now_ms: u64) -> Result<(), LabError> {
        let Some(cap) = self.ledger.genesis().registration_cap else {
            return Ok(());
        };
        let mut new: Vec<rb2_protocol::ids::MethodId> = bodies
            .iter()
            .filter_map(|b| match b {
                Body::MethodRegister(m) => Some(m.method.id()),
                _ => None,
            })
            .filter(|id| !self.ledger.knows_method(id))
            .collect();
        new.sort();
        new.dedup();
        if new.is_empty() {
            return Ok(());
        }
        let now = now_ms.max(self.last_time_ms);
        let registered = self.ledger.registrations_in_period(&self.author.lab(), now);
        if u64::from(registered) + new.len() as u64 > u64::from(cap.methods) {
            return Err(LabError::RegistrationCap {
                registered,
                asked: new.len(),
                cap: cap.methods,
                period_s: cap.period_ms / 1000,
                next_period_ms: (cap.period_of(now) + 1).saturating_mul(cap.period_ms),
            });
        }
        Ok(())
    }

    fn resync_author(&mut self) {
        let me = self.author.lab();
        let head = self.ledger.feed(&me).and_then(|f| f.head());
        self.author = Author::resume(self.ledger.federation(), me, self.key.clone(), head);
    }
}
