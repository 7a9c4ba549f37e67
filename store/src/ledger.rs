//! The node's view of the federation: one feed validator per lab, and the ingest pipeline
//! (DESIGN §3): strict decode → signatures (batch fast path, strict fallback) → chain rules
//! → one write transaction per chunk → only then does the in-memory state count as moved.
//! `ingest_chunks` does the same for a run of chunks, overlapping each chunk's commit (mostly
//! waiting for the fsync) with the preparation of the next.
//!
//! Nothing a peer sends is trusted before it passes here. A record of a lab with no
//! certificate here is refused (record 0 of a feed comes first), and a failed record 0 leaves
//! no trace; a record ahead of its feed is buffered until its gap is filled only if its
//! signature verifies under the key its seq will need and it fits the byte budget shared
//! with the live queue ([`crate::budget`]), otherwise it is dropped and fetched again from a
//! peer. A second valid record at an occupied slot is kept as evidence, its proof stored and
//! published, and the lab frozen.

// Parses input a peer, a web page or a file controls: no index or slice may panic.
#![deny(clippy::indexing_slicing, clippy::string_slice)]

use std::collections::BTreeMap;

use rb2_protocol::body::{
    Body, CertError, EquivocationProof, Genesis, Kind, MethodDescriptor, ProofError,
};
use rb2_protocol::feed::{FeedError, FeedValidator, Signature, Verdict};
use rb2_protocol::ids::{FederationId, LabId, MethodId, RecordId};
use rb2_protocol::keys::PublicKey;
use rb2_protocol::record::SignedRecord;
use rb2_protocol::verify::verify_records;
use serde::Serialize;

use std::sync::Arc;

use crate::budget::{ByteBudget, Held};
use crate::db::{Chunk, Store, StoreError};

/// Most out-of-order records buffered per lab while their gap is fetched.
pub const MAX_PENDING_PER_LAB: usize = 20_000;

/// Why a ledger cannot be built.
#[derive(Debug, thiserror::Error)]
pub enum LedgerError {
    #[error("not a genesis record")]
    NotGenesis,
    #[error(transparent)]
    Store(#[from] StoreError),
    #[error("stored record {lab}/{seq} no longer validates: {why}")]
    StoredInvalid {
        lab: String,
        seq: u64,
        why: Rejected,
    },
}

/// A record ingest refused, and why.
#[derive(Debug, Clone, Serialize)]
pub struct Rejection {
    pub lab: Option<LabId>,
    pub seq: Option<u64>,
    /// Serialized as its sentence, so JSON reports read as before.
    #[serde(serialize_with = "as_sentence")]
    pub reason: Rejected,
}

/// Why ingest (or a strict replay) refused one record.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Rejected {
    #[error("undecodable: {0}")]
    Undecodable(#[from] rb2_protocol::codec::DecodeError),
    #[error("a genesis of another federation")]
    ForeignGenesis,
    #[error("from federation {0}")]
    OtherFederation(String),
    #[error("{0}")]
    Feed(#[from] FeedError),
    #[error("conflicting record, but the stored one is missing")]
    ConflictMissing,
    #[error("a revocation outside the root feed")]
    RevocationOutsideRoot,
    #[error("revocation not approved: {0}")]
    RevocationNotApproved(CertError),
    #[error("invalid proof: {0}")]
    InvalidProof(ProofError),
    #[error("not the next record of its feed ({0})")]
    OutOfOrder(String),
    #[error("a lab with no certificate here yet (record 0 of its feed comes first)")]
    UnknownLab,
    #[error(
        "ahead of its feed (seq {seq} while {next} comes next) and not signed by the key that seq needs"
    )]
    AheadUnverified { seq: u64, next: u64 },
    #[error(
        "ahead of its feed (seq {seq} while {next} comes next) and the buffer for records not yet accepted is full"
    )]
    BufferFull { seq: u64, next: u64 },
}

impl Rejected {
    /// A record refused only because the node cannot place it yet: what it lacks is to be
    /// fetched from a peer, in order. Not evidence of misbehaviour on its own.
    /// A short name of the reason, without its details: what counts of many rejections
    /// are grouped by (the node's rate-limited log).
    pub fn kind(&self) -> &'static str {
        match self {
            Rejected::Undecodable(_) => "undecodable",
            Rejected::ForeignGenesis => "foreign genesis",
            Rejected::OtherFederation(_) => "other federation",
            Rejected::Feed(_) => "invalid in its feed",
            Rejected::ConflictMissing => "conflict, stored record missing",
            Rejected::RevocationOutsideRoot => "revocation outside the root feed",
            Rejected::RevocationNotApproved(_) => "revocation not approved",
            Rejected::InvalidProof(_) => "invalid proof",
            Rejected::OutOfOrder(_) => "out of order",
            Rejected::UnknownLab => "unknown lab",
            Rejected::AheadUnverified { .. } => "ahead, unverified",
            Rejected::BufferFull { .. } => "gap buffer full",
        }
    }

    pub fn is_ahead(&self) -> bool {
        matches!(
            self,
            Rejected::UnknownLab | Rejected::AheadUnverified { .. } | Rejected::BufferFull { .. }
        )
    }
}

fn as_sentence<S: serde::Serializer>(r: &Rejected, s: S) -> Result<S::Ok, S::Error> {
    s.collect_str(r)
}

/// What one ingested chunk did. Everything in `appended` is durable.
#[derive(Debug, Default)]
pub struct IngestReport {
    pub appended: Vec<SignedRecord>,
    pub duplicates: usize,
    pub buffered: usize,
    pub rejected: Vec<Rejection>,
    /// New proofs found in this chunk (the node publishes them in its own feed).
    pub equivocations: Vec<EquivocationProof>,
}

impl IngestReport {
    /// The JSON answer of `POST /api/records` and of `rb2 publish`.
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "appended": self.appended.iter().map(|rec| serde_json::json!({
                "lab": rec.header().lab, "seq": rec.header().seq, "id": rec.id(), "kind": rec.kind(),
            })).collect::<Vec<_>>(),
            "duplicates": self.duplicates,
            "buffered": self.buffered,
            "rejected": self.rejected,
        })
    }

    pub fn changed(&self) -> bool {
        !self.appended.is_empty() || !self.equivocations.is_empty()
    }
}

pub struct Ledger {
    federation: FederationId,
    genesis_record: SignedRecord,
    genesis: Genesis,
    root_lab: LabId,
    feeds: BTreeMap<LabId, FeedValidator>,
    /// Verified revocations, applied to a lab's feed whenever it exists.
    revocations: Vec<(LabId, PublicKey, u64)>,
    /// Proofs against labs whose feed is not known yet.
    unbound_proofs: Vec<EquivocationProof>,
    /// Verified records ahead of their feed, each holding its bytes in `budget`.
    pending: BTreeMap<LabId, BTreeMap<u64, (SignedRecord, Held)>>,
    budget: Arc<ByteBudget>,
    /// Methods known to the federation: the genesis baselines and every MethodRegister.
    methods: BTreeMap<MethodId, MethodDescriptor>,
    /// New methods each lab registered, by period of the genesis's registration cap (empty
    /// without a cap): what lets a lab refuse to sign a registration the board would not
    /// count. The board decides from the records themselves (`rb2_ranker::board`).
    registered: BTreeMap<(LabId, u64), u32>,
}

/// The appends and evidence of one chunk, before commit.
#[derive(Default)]
struct Batch {
    appends: Vec<SignedRecord>,
    conflicts: Vec<(SignedRecord, EquivocationProof)>,
}

/// A validated chunk waiting for its commit, and what its report will say.
struct Prepared {
    batch: Batch,
    report: IngestReport,
}

impl Prepared {
    fn chunk(&self) -> Chunk<'_> {
        Chunk {
            appends: self.batch.appends.iter().collect(),
            equivocations: self.batch.conflicts.iter().map(|(r, p)| (r, p)).collect(),
        }
    }
}

/// Where `offer` finds a record already holding a slot: the store, or a chunk in flight.
struct Context<'a> {
    store: &'a Store,
    in_flight: &'a [SignedRecord],
}

impl Ledger {
    pub fn new(genesis_record: &SignedRecord) -> Result<Ledger, LedgerError> {
        let Body::Genesis(genesis) = genesis_record.body() else {
            return Err(LedgerError::NotGenesis);
        };
        let root = FeedValidator::root(genesis_record).ok_or(LedgerError::NotGenesis)?;
        let root_lab = root.lab();
        let mut feeds = BTreeMap::new();
        feeds.insert(root_lab, root);
        Ok(Ledger {
            federation: genesis_record.federation(),
            genesis_record: genesis_record.clone(),
            genesis: genesis.clone(),
            root_lab,
            feeds,
            revocations: Vec::new(),
            unbound_proofs: Vec::new(),
            pending: BTreeMap::new(),
            budget: Arc::new(ByteBudget::default()),
            methods: genesis
                .baselines
                .iter()
                .map(|m| (m.id(), m.clone()))
                .collect(),
            registered: BTreeMap::new(),
        })
    }

    /// Rebuilds the ledger from a store: every record re-decoded strictly and re-validated
    /// in order (signatures were checked before they were stored), proofs re-applied.
    pub fn load(store: &Store, genesis_record: &SignedRecord) -> Result<Ledger, LedgerError> {
        let mut ledger = Ledger::new(genesis_record)?;
        for rec in store.all_records()? {
            if rec.kind() == Kind::Genesis {
                continue;
            }
            let (lab, seq) = (rec.header().lab, rec.header().seq);
            let feed = ledger.feed_mut(lab);
            match feed.check(&rec, Signature::Verified) {
                Ok(Verdict::Append) => {
                    feed.apply(&rec);
                    ledger.after_append(&rec);
                }
                Ok(Verdict::Duplicate) => {}
                Ok(other) => {
                    return Err(LedgerError::StoredInvalid {
                        lab: lab.short(),
                        seq,
                        why: Rejected::OutOfOrder(verdict_sentence(&other)),
                    });
                }
                Err(e) => {
                    return Err(LedgerError::StoredInvalid {
                        lab: lab.short(),
                        seq,
                        why: Rejected::Feed(e),
                    });
                }
            }
        }
        ledger.bind_held_proofs();
        for proof in store.proofs()? {
            ledger.bind_proof(proof);
        }
        Ok(ledger)
    }

    pub fn federation(&self) -> FederationId {
        self.federation
    }
    pub fn genesis(&self) -> &Genesis {
        &self.genesis
    }
    pub fn genesis_record(&self) -> &SignedRecord {
        &self.genesis_record
    }
    pub fn feed(&self, lab: &LabId) -> Option<&FeedValidator> {
        self.feeds.get(lab)
    }
    pub fn feeds(&self) -> impl Iterator<Item = &FeedValidator> {
        self.feeds.values()
    }
    /// Whether a method is registered (by the genesis or a MethodRegister record).
    pub fn knows_method(&self, id: &MethodId) -> bool {
        self.methods.contains_key(id)
    }

    /// How many new methods `lab` registered in the registration cap's period holding
    /// `time_ms` (0 without a cap).
    pub fn registrations_in_period(&self, lab: &LabId, time_ms: u64) -> u32 {
        self.genesis.registration_cap.map_or(0, |cap| {
            self.registered
                .get(&(*lab, cap.period_of(time_ms)))
                .copied()
                .unwrap_or(0)
        })
    }

    /// Registered methods called `name` at `version` (one, unless two labs registered the
    /// same label for different code at the same time).
    pub fn methods_named<'a>(
        &'a self,
        name: &'a str,
        version: &'a str,
    ) -> impl Iterator<Item = &'a MethodDescriptor> + 'a {
        self.methods
            .values()
            .filter(move |m| m.name == name && m.version == version)
    }

    /// `{lab: (seq, id)}` of every known feed with at least one record.
    /// (Heads of what counts: a feed whose tail was signed with a key revoked from within
    /// it ends at its last counted record, `FeedValidator::counted_head`.)
    pub fn heads(&self) -> BTreeMap<LabId, (u64, RecordId)> {
        self.feeds
            .iter()
            .filter_map(|(l, f)| f.counted_head().map(|h| (*l, h)))
            .collect()
    }

    /// The lowest missing seq of each lab with buffered records waiting behind a gap.
    pub fn gaps(&self) -> BTreeMap<LabId, (u64, u64)> {
        self.pending
            .iter()
            .filter_map(|(lab, p)| {
                let next = self.feeds.get(lab).map_or(0, FeedValidator::next_seq);
                let max = *p.keys().next_back()?;
                Some((*lab, (next, max)))
            })
            .collect()
    }

    /// Labs frozen for equivocation, with the seq of the proven fork.
    pub fn equivocators(&self) -> Vec<(LabId, u64)> {
        self.feeds
            .values()
            .filter_map(|f| f.frozen().map(|e| (f.lab(), e.seq)))
            .collect()
    }

    /// The budget records buffered behind gaps hold their bytes in (the node gives the
    /// ledger its share of the budget for records not accepted yet). Set it before ingest.
    /// The limit of the gap buffer's budget.
    pub fn budget_limit(&self) -> usize {
        self.budget.limit()
    }

    pub fn set_budget(&mut self, budget: Arc<ByteBudget>) {
        self.budget = budget;
    }
    /// Bytes of the records buffered behind gaps.
    pub fn pending_bytes(&self) -> usize {
        self.budget.used()
    }

    /// A validator for a lab not seen yet, with the revocations already known against it.
    fn new_feed(&self, lab: LabId) -> FeedValidator {
        fresh_feed(self.federation, &self.genesis, &self.revocations, lab)
    }

    fn feed_mut(&mut self, lab: LabId) -> &mut FeedValidator {
        let (federation, genesis, revocations) =
            (self.federation, &self.genesis, &self.revocations);
        self.feeds
            .entry(lab)
            .or_insert_with(|| fresh_feed(federation, genesis, revocations, lab))
    }

    /// Ingests one chunk of envelopes from a peer (or from this node itself) and commits it.
    pub fn ingest(&mut self, store: &Store, raw: Vec<Vec<u8>>) -> Result<IngestReport, StoreError> {
        let prepared = self.prepare(store, raw, &[]);
        let committed = store.commit_chunk(&prepared.chunk());
        self.finish(store, prepared, committed)
    }

    /// Ingests consecutive chunks, writing each in its own durable transaction, in order, like
    /// `ingest` called once per chunk, but with the commit (page writes and fsync) of chunk n
    /// running on a helper thread while chunk n+1 is decoded, verified and validated. The
    /// fsync is mostly waiting on the disk, so this hides it without a second core.
    ///
    /// `on_commit` gets each chunk's report once that chunk's transaction committed, so
    /// everything it reports is durable. A failed commit rebuilds the ledger from the store
    /// (the chunk after it was validated against records that never became durable), stops,
    /// and returns the error; chunks after it are not ingested.
    pub fn ingest_chunks<I>(
        &mut self,
        store: &Store,
        chunks: I,
        mut on_commit: impl FnMut(IngestReport),
    ) -> Result<(), StoreError>
    where
        I: IntoIterator<Item = Vec<Vec<u8>>>,
    {
        let mut chunks = chunks.into_iter();
        let Some(first) = chunks.next() else {
            return Ok(());
        };
        let mut current = self.prepare(store, first, &[]);
        loop {
            let raw = chunks.next();
            let (committed, next) = std::thread::scope(|s| {
                let writer = s.spawn(|| store.commit_chunk(&current.chunk()));
                let next = raw.map(|raw| self.prepare(store, raw, &current.batch.appends));
                let committed = writer
                    .join()
                    .unwrap_or_else(|panic| std::panic::resume_unwind(panic));
                (committed, next)
            });
            on_commit(self.finish(store, current, committed)?);
            match next {
                Some(n) => current = n,
                None => return Ok(()),
            }
        }
    }

    /// Decodes, verifies and validates one chunk, moving the validators past its appends.
    /// `in_flight` holds the appends of a chunk still being committed (for equivocation
    /// evidence, which must quote the record already in the slot).
    fn prepare(
        &mut self,
        store: &Store,
        raw: Vec<Vec<u8>>,
        in_flight: &[SignedRecord],
    ) -> Prepared {
        let mut report = IngestReport::default();
        let mut decoded = Vec::with_capacity(raw.len());
        for bytes in raw {
            match SignedRecord::decode(&bytes) {
                Ok(rec) => decoded.push(rec),
                Err(e) => report.rejected.push(Rejection {
                    lab: None,
                    seq: None,
                    reason: Rejected::Undecodable(e),
                }),
            }
        }
        decoded.sort_by_key(|r| (r.header().lab, r.header().seq));
        let preverified = self.preverify(&decoded);

        let mut batch = Batch::default();
        let ctx = Context { store, in_flight };
        for (rec, pre) in decoded.into_iter().zip(preverified) {
            self.offer(&ctx, rec, pre, &mut batch, &mut report);
        }
        self.drain_pending(&ctx, &mut batch, &mut report);
        Prepared { batch, report }
    }

    /// Completes a prepared chunk once its commit returned: the report on success; on
    /// failure the validators moved past records that are not durable, so they are rebuilt
    /// from the store.
    fn finish(
        &mut self,
        store: &Store,
        prepared: Prepared,
        committed: Result<(), StoreError>,
    ) -> Result<IngestReport, StoreError> {
        if let Err(e) = committed {
            if let Ok(fresh) = Ledger::load(store, &self.genesis_record) {
                *self = fresh;
            }
            return Err(e);
        }
        let Prepared { batch, mut report } = prepared;
        report.equivocations = batch.conflicts.into_iter().map(|(_, p)| p).collect();
        report.appended = batch.appends;
        Ok(report)
    }

    /// Batch-verifies every record whose signing key can be predicted from the current
    /// state (following rotations inside the chunk). `Some(key)` marks a record whose
    /// signature verified under `key`.
    fn preverify(&self, recs: &[SignedRecord]) -> Vec<Option<PublicKey>> {
        let mut rotated: BTreeMap<LabId, (u64, PublicKey)> = BTreeMap::new();
        let predicted: Vec<Option<PublicKey>> = recs
            .iter()
            .map(|r| {
                let h = r.header();
                let from_feed = self.feeds.get(&h.lab).and_then(|f| f.key_for(h.seq));
                let key = match rotated.get(&h.lab) {
                    Some((from, k)) if h.seq >= *from => Some(*k),
                    _ => from_feed.or(match r.body() {
                        Body::LabCert(c) if h.seq == 0 => Some(c.lab_key),
                        _ => None,
                    }),
                };
                // Keys that take effect inside the chunk: a certificate's key for the rest of a
                // new feed (a fresh node's first chunk of every lab), a rotation's new key.
                match r.body() {
                    Body::KeyRotate(rot) => {
                        rotated.insert(h.lab, (h.seq + 1, rot.new_key));
                    }
                    Body::LabCert(c) if h.seq == 0 && from_feed.is_none() => {
                        rotated.insert(h.lab, (1, c.lab_key));
                    }
                    _ => {}
                }
                key
            })
            .collect();
        let pairs: Vec<(usize, (&SignedRecord, &PublicKey))> = predicted
            .iter()
            .zip(recs)
            .enumerate()
            .filter_map(|(i, (k, r))| k.as_ref().map(|k| (i, (r, k))))
            .collect();
        let items: Vec<(&SignedRecord, &PublicKey)> = pairs.iter().map(|(_, p)| *p).collect();
        let mut out = vec![None; recs.len()];
        for ((i, (_, key)), ok) in pairs.iter().zip(verify_records(&items)) {
            if ok.is_ok()
                && let Some(slot) = out.get_mut(*i)
            {
                *slot = Some(**key);
            }
        }
        out
    }

    fn offer(
        &mut self,
        ctx: &Context<'_>,
        rec: SignedRecord,
        pre: Option<PublicKey>,
        batch: &mut Batch,
        report: &mut IngestReport,
    ) {
        let h = *rec.header();
        if rec.kind() == Kind::Genesis {
            if rec.id() == self.genesis_record.id() {
                report.duplicates += 1;
            } else {
                report.rejected.push(Rejection {
                    lab: Some(h.lab),
                    seq: Some(0),
                    reason: Rejected::ForeignGenesis,
                });
            }
            return;
        }
        if h.federation != self.federation {
            report.rejected.push(Rejection {
                lab: Some(h.lab),
                seq: Some(h.seq),
                reason: Rejected::OtherFederation(h.federation.short()),
            });
            return;
        }
        // A lab's feed exists here only once its record 0 (its certificate) was accepted:
        // until then its other records cannot be checked, and a refused record 0 leaves
        // nothing behind.
        let fresh;
        let feed = match self.feeds.get(&h.lab) {
            Some(f) => f,
            None if h.seq > 0 => {
                report.rejected.push(Rejection {
                    lab: Some(h.lab),
                    seq: Some(h.seq),
                    reason: Rejected::UnknownLab,
                });
                return;
            }
            None => {
                fresh = self.new_feed(h.lab);
                &fresh
            }
        };
        let expected_key = feed.key_for(h.seq).or(match rec.body() {
            Body::LabCert(c) if h.seq == 0 => Some(c.lab_key),
            _ => None,
        });
        let verified = pre.is_some() && pre == expected_key;
        let sig = if verified {
            Signature::Verified
        } else {
            Signature::Unchecked
        };
        match feed.check(&rec, sig) {
            Ok(Verdict::Append) => {
                if let Err(reason) = self.check_federation_rules(&rec) {
                    report.rejected.push(Rejection {
                        lab: Some(h.lab),
                        seq: Some(h.seq),
                        reason,
                    });
                    return;
                }
                self.feed_mut(h.lab).apply(&rec);
                self.after_append(&rec);
                batch.appends.push(rec);
            }
            Ok(Verdict::Duplicate) => report.duplicates += 1,
            Ok(Verdict::Gap { next, seq }) if !verified => report.rejected.push(Rejection {
                lab: Some(h.lab),
                seq: Some(seq),
                reason: Rejected::AheadUnverified { seq, next },
            }),
            Ok(Verdict::Gap { next, .. }) => self.buffer(rec, next, report),
            Ok(Verdict::Equivocation { seq, existing, key }) => {
                let existing_bytes = batch
                    .appends
                    .iter()
                    .chain(ctx.in_flight)
                    .find(|r| r.id() == existing)
                    .map(|r| r.bytes().to_vec())
                    .or_else(|| ctx.store.get(&h.lab, seq).ok().flatten());
                let Some(existing_bytes) = existing_bytes else {
                    report.rejected.push(Rejection {
                        lab: Some(h.lab),
                        seq: Some(seq),
                        reason: Rejected::ConflictMissing,
                    });
                    return;
                };
                let proof = EquivocationProof::new(*key, existing_bytes, rec.bytes().to_vec());
                let feed = self.feed_mut(h.lab);
                let newly_frozen = feed.frozen().is_none();
                if feed.freeze(&proof).is_ok() && newly_frozen {
                    batch.conflicts.push((rec, proof));
                } else {
                    report.duplicates += 1;
                }
            }
            Err(e) => report.rejected.push(Rejection {
                lab: Some(h.lab),
                seq: Some(h.seq),
                reason: Rejected::Feed(e),
            }),
        }
    }

    /// Rules that span feeds: revocations only in the root feed and root-approved; proofs
    /// must prove what they claim.
    fn check_federation_rules(&self, rec: &SignedRecord) -> Result<(), Rejected> {
        match rec.body() {
            Body::Revoke(r) => {
                if rec.header().lab != self.root_lab {
                    return Err(Rejected::RevocationOutsideRoot);
                }
                r.verify(&self.federation, &self.genesis)
                    .map_err(Rejected::RevocationNotApproved)
            }
            Body::EquivocationProof(p) => p
                .verify(&self.federation)
                .map(|_| ())
                .map_err(Rejected::InvalidProof),
            _ => Ok(()),
        }
    }

    /// State that follows from an appended record: revocations and published proofs.
    fn after_append(&mut self, rec: &SignedRecord) {
        match rec.body() {
            Body::Revoke(r) => {
                self.revocations.push((r.lab, r.key, r.effective_seq));
                if let Some(f) = self.feeds.get_mut(&r.lab) {
                    f.revoke(r.key, r.effective_seq);
                }
            }
            Body::EquivocationProof(p) => self.bind_proof(p.clone()),
            Body::MethodRegister(m) => {
                let id = m.method.id();
                if let Some(cap) = self.genesis.registration_cap
                    && !self.methods.contains_key(&id)
                {
                    let period = cap.period_of(rec.header().time_ms);
                    *self
                        .registered
                        .entry((rec.header().lab, period))
                        .or_insert(0) += 1;
                }
                self.methods.insert(id, m.method.clone());
            }
            _ => {}
        }
    }

    /// Proofs a peer forwarded (outside any feed: a node whose own lab is frozen cannot sign
    /// them into its feed, and every node must still learn of them). Each is decoded
    /// strictly and verified; one that freezes a lab this node did not know to be frozen, or
    /// at a lower seq, is stored and applied. Returns those, for forwarding on.
    pub fn accept_proofs(
        &mut self,
        store: &Store,
        raw: Vec<Vec<u8>>,
    ) -> Result<Vec<EquivocationProof>, StoreError> {
        let mut new = Vec::new();
        for bytes in raw {
            let mut r = rb2_protocol::codec::Reader::new(&bytes);
            let Ok(proof) = <EquivocationProof as rb2_protocol::body::Canonical>::decode(&mut r)
            else {
                continue;
            };
            if r.finish("the end of the proof").is_err() {
                continue;
            }
            let Ok(eq) = proof.verify(&self.federation) else {
                continue;
            };
            // The key must be (or have been) the accused lab's; a lab not known yet is bound
            // when its feed appears.
            let binds = self.feeds.get(&eq.lab).is_none_or(|f| {
                f.key_for(eq.seq) == Some(proof.key) || proof.key.lab_id() == eq.lab
            });
            let known = self
                .feeds
                .get(&eq.lab)
                .and_then(|f| f.frozen().map(|e| e.seq))
                .or_else(|| {
                    self.unbound_proofs
                        .iter()
                        .filter_map(|p| p.slot())
                        .filter(|(lab, _)| *lab == eq.lab)
                        .map(|(_, seq)| seq)
                        .min()
                });
            if !binds || known.is_some_and(|s| s <= eq.seq) {
                continue;
            }
            if store.put_proof(&eq.lab, &proof)? {
                self.bind_proof(proof.clone());
                new.push(proof);
            }
        }
        Ok(new)
    }

    /// Binds the proofs held for labs whose feed was not known when they came, now that it
    /// may be: after replaying stored records (a proof in a feed replayed before the accused
    /// lab's would otherwise stay unbound, and the reopened or reproduced ledger would not
    /// hold the lab frozen as the live one did).
    pub(crate) fn bind_held_proofs(&mut self) {
        for p in std::mem::take(&mut self.unbound_proofs) {
            self.bind_proof(p);
        }
    }

    /// Freezes the accused lab if the proof's key is (or was) that lab's key; a proof against
    /// a lab not known yet is kept until its feed appears.
    pub fn bind_proof(&mut self, proof: EquivocationProof) {
        let Ok(eq) = proof.verify(&self.federation) else {
            return;
        };
        match self.feeds.get_mut(&eq.lab) {
            Some(f) if f.key_for(eq.seq) == Some(proof.key) || proof.key.lab_id() == eq.lab => {
                let _ = f.freeze(&proof);
            }
            Some(_) => {}
            None => self.unbound_proofs.push(proof),
        }
    }

    /// Keeps a verified record that is ahead of its feed until its gap is filled, within the
    /// per-lab count and the shared byte budget; what does not fit is dropped (peers serve it
    /// again once the gap is fetched).
    fn buffer(&mut self, rec: SignedRecord, next: u64, report: &mut IngestReport) {
        let (lab, seq) = (rec.header().lab, rec.header().seq);
        let full = Rejection {
            lab: Some(lab),
            seq: Some(seq),
            reason: Rejected::BufferFull { seq, next },
        };
        let p = self.pending.entry(lab).or_default();
        if p.contains_key(&seq) {
            report.duplicates += 1;
            return;
        }
        if p.len() >= MAX_PENDING_PER_LAB {
            // Keep the records nearest the gap: give up the furthest if this one is nearer.
            match p.last_key_value() {
                Some((max, _)) if seq < *max => {
                    p.pop_last();
                }
                _ => {
                    report.rejected.push(full);
                    return;
                }
            }
        }
        let Some(held) = self.budget.take(rec.bytes().len()) else {
            if p.is_empty() {
                self.pending.remove(&lab);
            }
            report.rejected.push(full);
            return;
        };
        p.insert(seq, (rec, held));
        report.buffered += 1;
    }

    fn drain_pending(&mut self, ctx: &Context<'_>, batch: &mut Batch, report: &mut IngestReport) {
        loop {
            let ready: Vec<SignedRecord> = self
                .pending
                .iter_mut()
                .filter_map(|(lab, p)| {
                    let next = self.feeds.get(lab).map_or(0, FeedValidator::next_seq);
                    // Drop what the feed has already passed, take the next one if buffered.
                    while p.first_key_value().is_some_and(|(s, _)| *s < next) {
                        p.pop_first();
                    }
                    p.remove(&next).map(|(rec, _held)| rec)
                })
                .collect();
            self.pending.retain(|_, p| !p.is_empty());
            if ready.is_empty() {
                break;
            }
            for rec in ready {
                report.buffered = report.buffered.saturating_sub(1);
                self.offer(ctx, rec, None, batch, report);
            }
        }
        let unbound = std::mem::take(&mut self.unbound_proofs);
        for p in unbound {
            self.bind_proof(p);
        }
    }

    /// Re-validates one stored envelope with strict signatures (for `rb2 store check`).
    pub fn replay_strict(&mut self, bytes: &[u8]) -> Result<SignedRecord, Rejected> {
        let rec = SignedRecord::decode(bytes)?;
        if rec.kind() == Kind::Genesis {
            return if rec.id() == self.genesis_record.id() {
                Ok(rec)
            } else {
                Err(Rejected::ForeignGenesis)
            };
        }
        let feed = self.feed_mut(rec.header().lab);
        match feed.check(&rec, Signature::Unchecked) {
            Ok(Verdict::Append) => {
                self.check_federation_rules(&rec)?;
                self.feed_mut(rec.header().lab).apply(&rec);
                self.after_append(&rec);
                Ok(rec)
            }
            Ok(other) => Err(Rejected::OutOfOrder(verdict_sentence(&other))),
            Err(e) => Err(Rejected::Feed(e)),
        }
    }

    /// Each feed's counted head now, to tell which records count for the board: each feed up
    /// to its counted head (the records from the first one signed with a revoked key on are
    /// evidence, not log). Kept to apply to records read later (a store snapshot of the same
    /// moment).
    pub fn counted_heads(&self) -> CountedHeads {
        CountedHeads(
            self.feeds
                .iter()
                .map(|(lab, f)| (*lab, f.counted_head().map(|(seq, _)| seq)))
                .collect(),
        )
    }
}

/// Each feed's counted head at one moment (`Ledger::counted_heads`).
#[derive(Debug, Clone)]
pub struct CountedHeads(BTreeMap<LabId, Option<u64>>);

impl CountedHeads {
    /// Whether `r` counts: not beyond its feed's counted head (a feed the ledger does not
    /// know has no such head).
    pub fn counts(&self, r: &SignedRecord) -> bool {
        self.0
            .get(&r.header().lab)
            .is_none_or(|head| head.is_some_and(|h| r.header().seq <= h))
    }
}

fn fresh_feed(
    federation: FederationId,
    genesis: &Genesis,
    revocations: &[(LabId, PublicKey, u64)],
    lab: LabId,
) -> FeedValidator {
    let mut f = FeedValidator::new(federation, genesis.clone(), lab);
    for (l, key, seq) in revocations {
        if *l == lab {
            f.revoke(*key, *seq);
        }
    }
    f
}

/// A verdict other than `Append`, as the sentence a replay error shows.
fn verdict_sentence(v: &Verdict) -> String {
    match v {
        Verdict::Append => "the next record".into(),
        Verdict::Duplicate => "a duplicate of a record already replayed".into(),
        Verdict::Gap { next, seq } => format!("seq {seq} while {next} comes next"),
        Verdict::Equivocation { seq, existing, .. } => {
            format!(
                "a second record at seq {seq} (the first is {})",
                existing.short()
            )
        }
    }
}

#[cfg(test)]
#[allow(clippy::indexing_slicing)]
mod tests {
    use rb2_protocol::author::{Author, key_from_seed};
    use rb2_protocol::body::Body;
    use rb2_protocol::sample::{SampleFederation, T0, method};

    use super::*;

    fn store(dir: &tempfile::TempDir, fed: &SampleFederation) -> Store {
        let store = Store::open(&dir.path().join("s.redb")).unwrap();
        store.init_genesis(&fed.genesis_record).unwrap();
        store
    }

    #[test]
    fn ingest_chunks_commits_what_ingest_per_chunk_commits() {
        let fed = SampleFederation::new();
        let (mut a, cert) = fed.lab(10, "org-a");
        let mut raw = vec![cert.bytes().to_vec()];
        for i in 0..300 {
            let r = a
                .append(
                    Body::MethodRegister(method(&format!("m{i}"))),
                    T0 + 2000 + i,
                )
                .unwrap();
            raw.push(r.bytes().to_vec());
        }
        let chunks: Vec<Vec<Vec<u8>>> = raw.chunks(64).map(<[Vec<u8>]>::to_vec).collect();

        let (d1, d2) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
        let (s1, s2) = (store(&d1, &fed), store(&d2, &fed));
        let mut one = Ledger::new(&fed.genesis_record).unwrap();
        for c in chunks.clone() {
            one.ingest(&s1, c).unwrap();
        }
        let mut many = Ledger::new(&fed.genesis_record).unwrap();
        let mut reports = Vec::new();
        many.ingest_chunks(&s2, chunks, |r| reports.push(r))
            .unwrap();

        assert_eq!(reports.len(), 5);
        assert_eq!(reports.iter().map(|r| r.appended.len()).sum::<usize>(), 301);
        // The first chunk's records after the certificate were batch-verified, not strictly.
        assert!(reports.iter().all(|r| r.rejected.is_empty()));
        assert_eq!(s2.len().unwrap(), 301);
        assert_eq!(s2.heads().unwrap(), s1.heads().unwrap());
        assert_eq!(many.heads(), one.heads());
    }

    #[test]
    fn nothing_unverifiable_is_kept_and_the_gap_buffer_stays_within_its_budget() {
        let fed = SampleFederation::new();
        let (mut a, cert) = fed.lab(10, "org-a");
        let dir = tempfile::tempdir().unwrap();
        let s = store(&dir, &fed);
        let mut ledger = Ledger::new(&fed.genesis_record).unwrap();
        ledger.set_budget(ByteBudget::new(4096));
        ledger.ingest(&s, vec![cert.bytes().to_vec()]).unwrap();
        let feeds = ledger.feeds().count();

        // A made-up lab: its seq 1 cannot be checked, its seq 0 is no certificate.
        let stranger = Author::new(fed.genesis_record.federation(), key_from_seed(99));
        let r1 = stranger
            .sign_at(1, RecordId([1; 32]), Body::MethodRegister(method("x")), T0)
            .unwrap();
        let r0 = stranger
            .sign_at(0, RecordId::ZERO, Body::MethodRegister(method("x")), T0)
            .unwrap();
        let rep = ledger
            .ingest(&s, vec![r1.bytes().to_vec(), r0.bytes().to_vec()])
            .unwrap();
        assert_eq!(rep.buffered, 0);
        assert_eq!(rep.rejected.len(), 2, "{:?}", rep.rejected);
        assert!(
            rep.rejected
                .iter()
                .any(|r| r.reason == Rejected::UnknownLab)
        );
        assert!(ledger.gaps().is_empty());
        assert_eq!(
            ledger.feeds().count(),
            feeds,
            "a refused record 0 left a feed"
        );

        // A known lab's future records: only those signed by the key their seq needs are
        // buffered, and only while they fit the budget.
        let regs: Vec<SignedRecord> = (0..40)
            .map(|i| {
                a.append(
                    Body::MethodRegister(method(&format!("m{i}"))),
                    T0 + 2000 + i,
                )
                .unwrap()
            })
            .collect();
        let forger = Author::resume(
            fed.genesis_record.federation(),
            a.lab(),
            key_from_seed(98),
            Some((1, regs[0].id())),
        );
        let forged = forger
            .sign_at(
                5,
                regs[3].id(),
                Body::MethodRegister(method("f")),
                T0 + 2004,
            )
            .unwrap();
        let rep = ledger.ingest(&s, vec![forged.bytes().to_vec()]).unwrap();
        assert!(matches!(
            rep.rejected[0].reason,
            Rejected::AheadUnverified { seq: 5, next: 1 }
        ));
        let ahead: Vec<Vec<u8>> = regs[1..].iter().map(|r| r.bytes().to_vec()).collect();
        let rep = ledger.ingest(&s, ahead).unwrap();
        let buffered = rep.buffered;
        assert!(buffered > 0 && buffered < 39, "{buffered}");
        assert!(
            rep.rejected
                .iter()
                .all(|r| matches!(r.reason, Rejected::BufferFull { .. }))
        );
        assert!(ledger.pending_bytes() <= 4096);
        // Filling the gap appends what was buffered and frees its bytes.
        let rep = ledger.ingest(&s, vec![regs[0].bytes().to_vec()]).unwrap();
        assert_eq!(rep.appended.len(), 1 + buffered);
        assert_eq!(ledger.pending_bytes(), 0);
    }

    #[test]
    fn a_fork_of_a_record_still_in_flight_is_proven() {
        let fed = SampleFederation::new();
        let (mut a, cert) = fed.lab(10, "org-a");
        let (mut twin, _) = fed.lab(10, "org-a");
        let r1 = a
            .append(Body::MethodRegister(method("m")), T0 + 2000)
            .unwrap();
        let fork = twin
            .append(Body::MethodRegister(method("n")), T0 + 2000)
            .unwrap();
        assert_eq!(fork.header().seq, r1.header().seq);

        let dir = tempfile::tempdir().unwrap();
        let s = store(&dir, &fed);
        let mut ledger = Ledger::new(&fed.genesis_record).unwrap();
        let mut reports = Vec::new();
        let chunks = vec![
            vec![cert.bytes().to_vec(), r1.bytes().to_vec()],
            vec![fork.bytes().to_vec()],
        ];
        ledger
            .ingest_chunks(&s, chunks, |r| reports.push(r))
            .unwrap();
        assert_eq!(reports[0].appended.len(), 2);
        assert_eq!(
            reports[1].equivocations.len(),
            1,
            "{:?}",
            reports[1].rejected
        );
        assert_eq!(ledger.equivocators(), vec![(a.lab(), r1.header().seq)]);
        assert_eq!(s.proofs().unwrap().len(), 1);
    }

    /// An equivocator sends one side of a fork to one node and the other side to another,
    /// and a third node learns of the fork from the proof alone before it holds the record
    /// before it: once each holds the proof, all three show one log and one board, whatever
    /// side (and whatever record built on it) each keeps as evidence.
    #[test]
    fn nodes_holding_different_sides_of_a_fork_show_one_log_and_one_board() {
        let fed = SampleFederation::new();
        let (mut a, cert) = fed.lab(10, "org-a");
        let r1 = a
            .append(Body::MethodRegister(method("m")), T0 + 2000)
            .unwrap();
        let side = |name: &str| {
            a.sign_at(2, r1.id(), Body::MethodRegister(method(name)), T0 + 3000)
                .unwrap()
        };
        let (fa, fb) = (side("fork-a"), side("fork-b"));
        let after_a = a
            .sign_at(3, fa.id(), Body::MethodRegister(method("on-a")), T0 + 4000)
            .unwrap();
        let raw = |rs: &[&SignedRecord]| rs.iter().map(|r| r.bytes().to_vec()).collect();
        let dirs: Vec<_> = (0..3).map(|_| tempfile::tempdir().unwrap()).collect();
        let stores: Vec<Store> = dirs.iter().map(|d| store(d, &fed)).collect();
        let mut ledgers: Vec<Ledger> = (0..3)
            .map(|_| Ledger::new(&fed.genesis_record).unwrap())
            .collect();
        // Node 0 holds side a and a record on it, then sees side b; node 1 the reverse.
        ledgers[0]
            .ingest(&stores[0], raw(&[&cert, &r1, &fa, &after_a]))
            .unwrap();
        ledgers[0].ingest(&stores[0], raw(&[&fb])).unwrap();
        ledgers[1]
            .ingest(&stores[1], raw(&[&cert, &r1, &fb]))
            .unwrap();
        ledgers[1].ingest(&stores[1], raw(&[&fa])).unwrap();
        // Node 2 holds the certificate only when node 0's proof reaches it.
        ledgers[2].ingest(&stores[2], raw(&[&cert])).unwrap();
        let proofs: Vec<Vec<u8>> = stores[0]
            .proofs()
            .unwrap()
            .iter()
            .map(rb2_protocol::body::Canonical::to_bytes)
            .collect();
        assert_eq!(
            ledgers[2].accept_proofs(&stores[2], proofs).unwrap().len(),
            1
        );
        // The record before the fork is still taken; nothing at or past it is.
        let rep = ledgers[2]
            .ingest(&stores[2], raw(&[&r1, &fa, &after_a]))
            .unwrap();
        assert_eq!(rep.appended.len(), 1, "{:?}", rep.rejected);
        for l in &ledgers {
            assert_eq!(l.equivocators(), vec![(a.lab(), 2)]);
            assert_eq!(l.heads().get(&a.lab()), Some(&(1, r1.id())));
        }
        let digests: Vec<String> = ledgers
            .iter()
            .zip(&stores)
            .map(|(l, s)| crate::export::snapshot(s, l).unwrap().digest)
            .collect();
        assert!(digests.windows(2).all(|w| w[0] == w[1]), "{digests:?}");
        // And strict offline reproduction of each store derives that board.
        for (l, s) in ledgers.iter().zip(&stores) {
            let export = crate::export::snapshot(s, l).unwrap();
            let (_, board) = crate::export::reproduce(&export).unwrap();
            assert_eq!(board.digest, digests[0]);
        }
    }

    /// A node stores one side of a fork (and a record on it), then a peer's record carrying
    /// the proof, in a feed replayed before the accused lab's: reopening the store and
    /// strict reproduction of its export both hold the lab frozen, as the live ledger does.
    #[test]
    fn a_store_holding_a_fork_and_a_proof_in_another_feed_reopens_and_reproduces() {
        let fed = SampleFederation::new();
        let (mut x, x_cert) = fed.lab(10, "org-x");
        let (mut y, y_cert) = fed.lab(11, "org-y");
        // The carrier's feed sorts first, so a replay meets the proof before the fork.
        if x.lab() < y.lab() {
            std::mem::swap(&mut x, &mut y);
        }
        let (a, carrier) = (&mut x, &mut y);
        let a_cert = [&x_cert, &y_cert]
            .into_iter()
            .find(|c| c.header().lab == a.lab())
            .unwrap()
            .clone();
        let c_cert = [&x_cert, &y_cert]
            .into_iter()
            .find(|c| c.header().lab == carrier.lab())
            .unwrap()
            .clone();
        let side = |a: &Author, name: &str| {
            a.sign_at(
                1,
                a_cert.id(),
                Body::MethodRegister(method(name)),
                T0 + 3000,
            )
            .unwrap()
        };
        let (fa, fb) = (side(a, "fork-a"), side(a, "fork-b"));
        let after = a
            .sign_at(2, fa.id(), Body::MethodRegister(method("on-a")), T0 + 4000)
            .unwrap();
        let key = PublicKey::from(&key_from_seed(if a.lab() == x_cert.header().lab {
            10
        } else {
            11
        }));
        let proof = EquivocationProof::new(key, fa.bytes().to_vec(), fb.bytes().to_vec());
        let carried = carrier
            .append(Body::EquivocationProof(proof), T0 + 5000)
            .unwrap();
        let dir = tempfile::tempdir().unwrap();
        let s = store(&dir, &fed);
        let mut live = Ledger::new(&fed.genesis_record).unwrap();
        let raw = |rs: &[&SignedRecord]| rs.iter().map(|r| r.bytes().to_vec()).collect();
        live.ingest(&s, raw(&[&a_cert, &fa, &after, &c_cert]))
            .unwrap();
        let rep = live.ingest(&s, raw(&[&carried])).unwrap();
        assert_eq!(rep.appended.len(), 1, "{:?}", rep.rejected);
        assert_eq!(live.equivocators(), vec![(a.lab(), 1)]);
        assert!(
            s.proofs().unwrap().is_empty(),
            "the proof is in a feed only"
        );

        let reopened = Ledger::load(&s, &fed.genesis_record).unwrap();
        assert_eq!(reopened.equivocators(), live.equivocators());
        assert_eq!(reopened.heads(), live.heads());
        let export = crate::export::snapshot(&s, &live).unwrap();
        let (replayed, board) = crate::export::reproduce(&export).unwrap();
        assert_eq!(replayed.equivocators(), live.equivocators());
        assert_eq!(board.digest, export.digest);
    }

    #[test]
    fn forwarded_proofs_are_taken_only_when_they_verify_and_are_new() {
        use rb2_protocol::body::Canonical;
        let fed = SampleFederation::new();
        let (a, cert) = fed.lab(10, "org-a");
        let dir = tempfile::tempdir().unwrap();
        let s = store(&dir, &fed);
        let mut ledger = Ledger::new(&fed.genesis_record).unwrap();
        ledger.ingest(&s, vec![cert.bytes().to_vec()]).unwrap();
        let key = PublicKey::from(&key_from_seed(10));
        let fork = |name: &str, seq: u64| {
            a.sign_at(seq, cert.id(), Body::MethodRegister(method(name)), T0 + 1)
                .unwrap()
                .bytes()
                .to_vec()
        };
        let proof =
            |seq: u64| EquivocationProof::new(key, fork("x", seq), fork("y", seq)).to_bytes();
        let mut trailing = proof(1);
        trailing.push(0);
        let mut flipped = proof(1);
        let n = flipped.len();
        flipped[n - 10] ^= 1;
        // Garbage, a truncation, trailing bytes, a broken signature, another key's "proof".
        let other = EquivocationProof::new(
            PublicKey::from(&key_from_seed(77)),
            fork("x", 1),
            fork("y", 1),
        )
        .to_bytes();
        let bad = vec![
            vec![0xff; 100],
            proof(1)[..40].to_vec(),
            trailing,
            flipped,
            other,
        ];
        assert!(ledger.accept_proofs(&s, bad).unwrap().is_empty());
        assert!(ledger.equivocators().is_empty());
        // A real one is taken once; a later one at a higher seq adds nothing, a lower one does.
        assert_eq!(ledger.accept_proofs(&s, vec![proof(2)]).unwrap().len(), 1);
        assert_eq!(ledger.accept_proofs(&s, vec![proof(2)]).unwrap().len(), 0);
        assert_eq!(ledger.accept_proofs(&s, vec![proof(3)]).unwrap().len(), 0);
        assert_eq!(ledger.accept_proofs(&s, vec![proof(1)]).unwrap().len(), 1);
        assert_eq!(ledger.equivocators(), vec![(a.lab(), 1)]);
        assert_eq!(
            s.proofs().unwrap().len(),
            1,
            "one proof per lab, the lowest"
        );
    }
}
