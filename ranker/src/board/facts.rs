//! From signed records to the facts the board is built on: who the labs are (certificates,
//! key rotations, revocations, equivocations), which methods exist and who proposed them, and
//! which EvalRuns count.
//!
//! The node verified every record before passing it in; this module still re-checks the
//! root-signed parts (certificates, rotations, revocations, equivocation proofs: a handful of
//! signatures) because they decide trust, and a board rebuilt offline from an export must
//! reach the same verdicts without trusting whoever produced the export. Everything is
//! iterated in record-id order, so the input order never matters.

use std::collections::{BTreeMap, BTreeSet};

use rb2_protocol::body::{Body, Genesis, LabCert, MethodDescriptor};
use rb2_protocol::ids::{FederationId, LabId, MethodId, RecordId};
use rb2_protocol::keys::PublicKey;
use rb2_protocol::record::SignedRecord;
use rb2_protocol::schedule::KeySchedule;
use rb2_protocol::task::{Task, TaskProtocol};

use super::types::{Counts, Cut, CutEquivocation, CutHead};
use super::{BoardError, BoardRefs};
use crate::version::RankingVersion;

/// A certificate that verified, and where it sits in the lab's feed.
#[derive(Debug, Clone)]
pub(crate) struct CertFact {
    pub seq: u64,
    /// Author time of the LabCert record.
    pub record_ms: u64,
    pub cert: LabCert,
}

#[derive(Debug, Clone, Default)]
pub(crate) struct LabFacts {
    /// Valid certificates by sequence number.
    pub certs: Vec<CertFact>,
    /// Every org named by a valid certificate (a lab never counts as independent of any).
    pub orgs: BTreeSet<String>,
    pub equivocated_at: Option<u64>,
    /// Verified rotations: (seq of the KeyRotate, new key).
    pub rotations: Vec<(u64, PublicKey)>,
    /// Verified revocations: (key, effective seq).
    pub revocations: Vec<(PublicKey, u64)>,
    /// The key schedule built from the valid first certificate, the rotations and the
    /// revocations: the same rules the feed validator applies (`rb2_protocol::schedule`).
    pub keys: KeySchedule,
    pub eval_runs: u64,
    /// Listed on the board (has a certificate, a registration or a run).
    pub listed: bool,
}

impl LabFacts {
    pub fn certified(&self) -> bool {
        !self.certs.is_empty()
    }

    pub fn first_cert(&self) -> Option<&LabCert> {
        self.certs.first().map(|c| &c.cert)
    }

    pub fn cert_valid_at(&self, time_ms: u64) -> bool {
        self.certs.iter().any(|c| c.cert.valid_at(time_ms))
    }

    /// Whether record `seq` is signed with a key revoked from before it.
    pub fn revoked_at(&self, seq: u64) -> bool {
        self.keys.revoked_at(seq)
    }

    pub fn equivocated_by(&self, seq: u64) -> bool {
        self.equivocated_at.is_some_and(|e| e <= seq)
    }
}

#[derive(Debug, Clone)]
pub(crate) struct MethodFacts {
    pub descriptor: MethodDescriptor,
    /// `None` for the genesis baselines.
    pub proposer: Option<LabId>,
    pub registered_ms: u64,
    pub registration: Option<RecordId>,
}

/// An EvalRun that counts: its test-split metrics as floats in [0, 1].
#[derive(Debug, Clone)]
pub(crate) struct CountedRun {
    pub lab: LabId,
    pub task: Task,
    pub campaign: String,
    pub method: MethodId,
    pub test_values: Vec<f64>,
}

#[derive(Debug, Clone)]
pub(crate) struct TrustFacts {
    pub federation: FederationId,
    pub labs: BTreeMap<LabId, LabFacts>,
    pub methods: BTreeMap<MethodId, MethodFacts>,
    /// In record-id order.
    pub runs: Vec<CountedRun>,
    pub counts: Counts,
    pub cut: Cut,
    /// Each task's protocol in this federation (RB2's, or a reduced test set), by task code.
    pub protocols: [TaskProtocol; 4],
}

impl TrustFacts {
    pub fn protocol(&self, task: Task) -> &TaskProtocol {
        protocol_of(&self.protocols, task)
    }
}

/// `task`'s entry of a by-task-code array (task codes are 0..4 by construction).
fn protocol_of(protocols: &[TaskProtocol; 4], task: Task) -> &TaskProtocol {
    &protocols[usize::from(task.code()) % 4]
}

fn exclude(counts: &mut Counts, reason: &str) {
    *counts.excluded.entry(reason.to_string()).or_insert(0) += 1;
}

/// The cut: the given heads, or (none given) the highest record of each feed.
fn make_cut(records: &[&SignedRecord], given: &[rb2_protocol::body::Head]) -> Cut {
    let mut heads: BTreeMap<LabId, CutHead> = BTreeMap::new();
    let candidates: Vec<CutHead> = if given.is_empty() {
        records
            .iter()
            .map(|r| CutHead {
                lab: r.header().lab,
                seq: r.header().seq,
                id: r.id(),
            })
            .collect()
    } else {
        given
            .iter()
            .map(|h| CutHead {
                lab: h.lab,
                seq: h.seq,
                id: h.id,
            })
            .collect()
    };
    for h in candidates {
        let e = heads.entry(h.lab).or_insert(h);
        // Highest seq wins; at equal seq (a fork) the smaller id, so the choice is canonical.
        if (h.seq, std::cmp::Reverse(h.id)) > (e.seq, std::cmp::Reverse(e.id)) {
            *e = h;
        }
    }
    let heads: Vec<CutHead> = heads.into_values().collect();
    let digest = cut_digest(&heads, &[]);
    Cut {
        heads,
        equivocations: Vec::new(),
        digest,
    }
}

/// BLAKE3 of the domain-tagged heads, then (only when there are any, so that every cut
/// without them keeps its digest) of the equivocations.
fn cut_digest(heads: &[CutHead], equivocations: &[CutEquivocation]) -> String {
    let mut hasher = blake3::Hasher::new();
    hasher.update(b"RB2BOARD-CUT\0");
    for h in heads {
        hasher.update(h.lab.as_bytes());
        hasher.update(&h.seq.to_le_bytes());
        hasher.update(h.id.as_bytes());
    }
    if !equivocations.is_empty() {
        hasher.update(b"RB2BOARD-CUT-EQUIVOCATIONS\0");
        for e in equivocations {
            hasher.update(e.lab.as_bytes());
            hasher.update(&e.seq.to_le_bytes());
        }
    }
    hasher.finalize().to_hex().to_string()
}

/// Reads every record into a ledger.
pub(crate) fn ledger(input: &BoardRefs) -> Result<TrustFacts, BoardError> {
    let fed = input.federation;
    let genesis = &input.genesis;
    let mut counts = Counts::default();

    // Fixed iteration order: by record id, duplicates of one id once.
    let mut records: Vec<&SignedRecord> = input.records.clone();
    records.sort_by_key(|r| r.id());
    records.dedup_by_key(|r| r.id());
    counts.records = records.len() as u64;
    for r in &records {
        if r.federation() != fed {
            return Err(BoardError::ForeignRecord {
                id: r.id(),
                got: r.federation(),
                expected: fed,
            });
        }
    }
    records.retain(|r| !matches!(r.body(), Body::Genesis(_)));

    let cut = make_cut(&records, &input.cut);
    if !input.cut.is_empty() {
        let limit: BTreeMap<LabId, u64> = cut.heads.iter().map(|h| (h.lab, h.seq)).collect();
        records.retain(|r| {
            let inside = limit
                .get(&r.header().lab)
                .is_some_and(|s| r.header().seq <= *s);
            if !inside {
                exclude(&mut counts, "beyond the cut");
            }
            inside
        });
    }

    let mut labs: BTreeMap<LabId, LabFacts> = BTreeMap::new();
    find_equivocations(input, &records, &mut labs, &fed);
    let mut cut = cut;
    if RankingVersion::from_number(genesis.ranking_version)
        .is_some_and(RankingVersion::cut_names_equivocations)
    {
        cut.equivocations = labs
            .iter()
            .filter_map(|(lab, f)| {
                f.equivocated_at
                    .map(|seq| CutEquivocation { lab: *lab, seq })
            })
            .collect();
        cut.digest = cut_digest(&cut.heads, &cut.equivocations);
    }
    read_keys(&records, &mut labs, &fed, genesis, &mut counts);

    let methods = read_methods(&records, &mut labs, genesis, &mut counts);
    let protocols = Task::ALL.map(|t| genesis.protocol(t));
    let runs = read_runs(&records, &mut labs, &methods, &protocols, &mut counts);
    counts.eval_runs = runs.len() as u64;
    counts.test_trials = runs.iter().map(|r| r.test_values.len() as u64).sum();
    Ok(TrustFacts {
        federation: fed,
        labs,
        methods,
        runs,
        counts,
        protocols,
        cut,
    })
}

fn mark_equivocation(labs: &mut BTreeMap<LabId, LabFacts>, lab: LabId, seq: u64) {
    let l = labs.entry(lab).or_default();
    l.equivocated_at = Some(l.equivocated_at.map_or(seq, |e| e.min(seq)));
}

/// Equivocations named by the caller, two records in one slot, and valid proofs.
fn find_equivocations(
    input: &BoardRefs,
    records: &[&SignedRecord],
    labs: &mut BTreeMap<LabId, LabFacts>,
    fed: &FederationId,
) {
    for (lab, seq) in &input.equivocators {
        mark_equivocation(labs, *lab, *seq);
    }
    let mut slots: BTreeMap<(LabId, u64), RecordId> = BTreeMap::new();
    for r in records {
        let slot = (r.header().lab, r.header().seq);
        if let Some(other) = slots.insert(slot, r.id())
            && other != r.id()
        {
            mark_equivocation(labs, slot.0, slot.1);
        }
    }
    // A proof binds its key to the lab directly (the lab's first key) or through a
    // rotation record of that lab among the records.
    let rotated: BTreeSet<(LabId, PublicKey)> = records
        .iter()
        .filter_map(|r| match r.body() {
            Body::KeyRotate(k) => Some((r.header().lab, k.new_key)),
            _ => None,
        })
        .collect();
    for r in records {
        if let Body::EquivocationProof(p) = r.body()
            && let Ok(e) = p.verify(fed)
            && (p.key.lab_id() == e.lab || rotated.contains(&(e.lab, p.key)))
        {
            mark_equivocation(labs, e.lab, e.seq);
        }
    }
}

/// Certificates, rotations and revocations whose root signatures verify.
fn read_keys(
    records: &[&SignedRecord],
    labs: &mut BTreeMap<LabId, LabFacts>,
    fed: &FederationId,
    genesis: &Genesis,
    counts: &mut Counts,
) {
    for r in records {
        let lab = r.header().lab;
        match r.body() {
            Body::KeyRotate(k) => {
                if k.verify(fed, genesis, &lab).is_ok() {
                    labs.entry(lab)
                        .or_default()
                        .rotations
                        .push((r.header().seq, k.new_key));
                } else {
                    exclude(counts, "key rotation without valid root signatures");
                }
            }
            Body::Revoke(v) => {
                if v.verify(fed, genesis).is_ok() {
                    labs.entry(v.lab)
                        .or_default()
                        .revocations
                        .push((v.key, v.effective_seq));
                } else {
                    exclude(counts, "revocation without valid root signatures");
                }
            }
            _ => {}
        }
    }
    for r in records {
        let Body::LabCert(cert) = r.body() else {
            continue;
        };
        let lab = r.header().lab;
        let facts = labs.entry(lab).or_default();
        facts.listed = true;
        let own_key =
            cert.lab_id() == lab || facts.rotations.iter().any(|(_, k)| *k == cert.lab_key);
        if own_key && cert.verify(fed, genesis).is_ok() {
            facts.orgs.insert(cert.org.clone());
            facts.certs.push(CertFact {
                seq: r.header().seq,
                record_ms: r.header().time_ms,
                cert: cert.clone(),
            });
        } else {
            exclude(counts, "certificate without k valid root signatures");
        }
    }
    for (lab, l) in labs.iter_mut() {
        l.certs.sort_by_key(|c| (c.seq, c.record_ms));
        l.rotations.sort();
        l.revocations.sort_by_key(|(k, s)| (*k.as_bytes(), *s));
        let mut keys = KeySchedule::new();
        if let Some(first) = l.certs.iter().find(|c| c.cert.lab_id() == *lab) {
            keys.set_first(first.cert.lab_key);
        }
        for (seq, key) in &l.rotations {
            keys.rotate(*seq, *key);
        }
        for (key, seq) in &l.revocations {
            keys.revoke(*key, *seq);
        }
        l.keys = keys;
    }
}

/// Why a lab's record at `seq`, `time_ms` does not count, if it does not.
fn lab_problem(facts: Option<&LabFacts>, seq: u64, time_ms: u64) -> Option<&'static str> {
    let Some(f) = facts.filter(|f| f.certified()) else {
        return Some("record of a lab without a valid certificate");
    };
    if !f.cert_valid_at(time_ms) {
        return Some("record outside the lab's certificate validity");
    }
    if f.revoked_at(seq) {
        return Some("record signed with a revoked key");
    }
    if f.equivocated_by(seq) {
        return Some("record of an equivocating lab at or after its fork");
    }
    None
}

/// Genesis baselines, then the earliest registration (by time, then id) of each descriptor.
fn read_methods(
    records: &[&SignedRecord],
    labs: &mut BTreeMap<LabId, LabFacts>,
    genesis: &Genesis,
    counts: &mut Counts,
) -> BTreeMap<MethodId, MethodFacts> {
    let mut methods: BTreeMap<MethodId, MethodFacts> = genesis
        .baselines
        .iter()
        .map(|d| {
            (
                d.id(),
                MethodFacts {
                    descriptor: d.clone(),
                    proposer: None,
                    registered_ms: 0,
                    registration: None,
                },
            )
        })
        .collect();
    let mut regs: Vec<&&SignedRecord> = records
        .iter()
        .filter(|r| matches!(r.body(), Body::MethodRegister(_)))
        .collect();
    regs.sort_by_key(|r| (r.header().time_ms, r.id()));
    // New methods counted per (lab, period) under the genesis's registration cap.
    let mut registered: BTreeMap<(LabId, u64), u32> = BTreeMap::new();
    for r in regs {
        let Body::MethodRegister(m) = r.body() else {
            continue;
        };
        let (lab, seq, time_ms) = (r.header().lab, r.header().seq, r.header().time_ms);
        if let Some(problem) = lab_problem(labs.get(&lab), seq, time_ms) {
            exclude(counts, problem);
            continue;
        }
        labs.entry(lab).or_default().listed = true;
        let id = m.method.id();
        if methods.contains_key(&id) {
            exclude(counts, "registration of an already registered method");
            continue;
        }
        if let Some(cap) = genesis.registration_cap {
            let n = registered.entry((lab, cap.period_of(time_ms))).or_insert(0);
            if *n >= cap.methods {
                exclude(
                    counts,
                    "registration beyond the genesis's cap for its period",
                );
                continue;
            }
            *n += 1;
        }
        methods.insert(
            id,
            MethodFacts {
                descriptor: m.method.clone(),
                proposer: Some(lab),
                registered_ms: time_ms,
                registration: Some(r.id()),
            },
        );
    }
    methods
}

fn read_runs(
    records: &[&SignedRecord],
    labs: &mut BTreeMap<LabId, LabFacts>,
    methods: &BTreeMap<MethodId, MethodFacts>,
    protocols: &[TaskProtocol; 4],
    counts: &mut Counts,
) -> Vec<CountedRun> {
    let mut runs = Vec::new();
    // (lab, BLAKE3 of the EvalRun body) of every counted run: a lab submitting the same run
    // twice (a retry, the same file again) counts it once, whatever its submitter does.
    let mut counted: BTreeSet<(LabId, [u8; 32])> = BTreeSet::new();
    for r in records {
        let Body::EvalRun(run) = r.body() else {
            continue;
        };
        let (lab, seq, time_ms) = (r.header().lab, r.header().seq, r.header().time_ms);
        if let Some(problem) = lab_problem(labs.get(&lab), seq, time_ms) {
            exclude(counts, problem);
            continue;
        }
        labs.entry(lab).or_default().listed = true;
        if !methods.contains_key(&run.method) {
            exclude(counts, "EvalRun of an unregistered method");
            continue;
        }
        if run.protocol_version != run.task.protocol().version {
            exclude(counts, "EvalRun under another protocol version");
            continue;
        }
        let test_values: Vec<f64> = run.test_trials().map(|t| t.metric()).collect();
        if test_values.is_empty() {
            exclude(counts, "EvalRun without test trials");
            continue;
        }
        if run.repeated_instance().is_some() {
            exclude(counts, "EvalRun repeating a test instance within the run");
            continue;
        }
        let protocol = protocol_of(protocols, run.task);
        if protocol.reduced_test_set.is_some()
            && run
                .test_trials()
                .any(|t| !protocol.in_test_set(t.object, t.position))
        {
            exclude(
                counts,
                "EvalRun with a test trial outside the reduced test set",
            );
            continue;
        }
        if !counted.insert((lab, *blake3::hash(r.body_bytes()).as_bytes())) {
            exclude(counts, "EvalRun identical to one its lab already signed");
            continue;
        }
        if let Some(l) = labs.get_mut(&lab) {
            l.eval_runs += 1;
        }
        runs.push(CountedRun {
            lab,
            task: run.task,
            campaign: run.campaign.clone(),
            method: run.method,
            test_values,
        });
    }
    runs
}
