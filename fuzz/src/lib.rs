//! The fuzz targets' bodies: one function per decoder that reads bytes a peer, a web page or
//! a file controls, each called by its `fuzz_targets/NAME.rs` (libFuzzer) and by nothing
//! else. A target passes an input when the decoder returns a typed error or a value that
//! keeps the decoder's own promises (canonical bytes round-trip, finite statistics); a panic,
//! an abort, a timeout or unbounded memory is a finding. `./scripts/fuzz` runs them
//! (README § Fuzzing); each finding is fixed and kept as a named regression test in the crate
//! whose decoder it broke, and its input under `fuzz/regressions/NAME/`.

use std::sync::OnceLock;

use rb2_protocol::body::{Canonical, EquivocationProof};
use rb2_protocol::codec::Reader;
use rb2_protocol::export::Export;
use rb2_protocol::keys::PublicKey;
use rb2_protocol::record::SignedRecord;
use rb2_protocol::sample::{SampleFederation, golden_lab_records};

/// The sample federation (fixed seeds) and its golden lab's three records: the genesis the
/// record-level targets judge against, so a mutated golden record reaches the chain rules.
type Golden = (SampleFederation, [SignedRecord; 3], PublicKey);

fn federation() -> &'static Golden {
    static FED: OnceLock<Golden> = OnceLock::new();
    FED.get_or_init(|| {
        let fed = SampleFederation::new();
        let (lab, records) = golden_lab_records(&fed);
        let key = lab.public_key();
        (fed, records, key)
    })
}

/// One signed record (a Zenoh push, `POST /api/records`, a `.rec` file): strict decode; a
/// decoded record's bytes are exactly the input (there is one encoding of each record).
pub fn record_decode(data: &[u8]) {
    if let Ok(rec) = SignedRecord::decode(data) {
        assert_eq!(rec.bytes(), data, "a decoded record is not its own bytes");
        let again = SignedRecord::decode(rec.bytes()).expect("a record's bytes decode");
        assert_eq!(again.id(), rec.id());
    }
}

/// An export file (`rb2 reproduce`, `rb2 import`, `rb2 influence`): strict decode; a
/// decoded export encodes to bytes that decode to the same export.
pub fn export_decode(data: &[u8]) {
    if let Ok(export) = Export::from_bytes(data) {
        let bytes = export.to_bytes();
        let again = Export::from_bytes(&bytes).expect("an export's bytes decode");
        assert_eq!(again.to_bytes(), bytes, "export encoding is not stable");
    }
}

/// An export file through the whole offline reproduction: strict decode, strict replay of
/// every record, board derivation (slower per input than the decoders: a deep target).
pub fn export_reproduce(data: &[u8]) {
    if let Ok(export) = Export::from_bytes(data) {
        let _ = rb2_store::export::reproduce(&export);
    }
}

/// A sync chunk (a `node/*/feed` reply): split into records, each decoded strictly.
pub fn sync_chunk(data: &[u8]) {
    for piece in rb2_protocol::sync::decode_chunk(data) {
        if let Ok(rec) = SignedRecord::decode(&piece) {
            assert_eq!(rec.bytes(), piece.as_slice());
        }
    }
}

/// A sync chunk's records through the ledger's one strict replay path (decode, signature,
/// chain rules, equivocation), on top of the sample federation's golden lab feed: what a
/// peer's reply reaches (a deep target).
pub fn ledger_ingest(data: &[u8]) {
    let pieces = rb2_protocol::sync::decode_chunk(data);
    let (fed, golden, _) = federation();
    let mut ledger = rb2_store::Ledger::new(&fed.genesis_record).expect("the sample genesis");
    for rec in golden {
        ledger.replay_strict(rec.bytes()).expect("the golden feed");
    }
    for piece in &pieces {
        let _ = ledger.replay_strict(piece);
    }
}

/// A heads reply (`node/*/heads`, `GET /api/heads`): a decoded claim re-encodes to one that
/// decodes to the same claim.
pub fn heads_decode(data: &[u8]) {
    use rb2_protocol::sync::{decode_heads, encode_heads};
    if let Some(heads) = decode_heads(data) {
        assert_eq!(decode_heads(&encode_heads(&heads)), Some(heads));
    }
}

/// An equivocation proof (a `proof` push, a `node/*/proofs` reply): strict decode to the
/// end, then verification against the sample federation.
pub fn proof_decode(data: &[u8]) {
    let mut r = Reader::new(data);
    let Ok(proof) = <EquivocationProof as Canonical>::decode(&mut r) else {
        return;
    };
    if r.finish("the end of the proof").is_err() {
        return;
    }
    let (fed, _, _) = federation();
    let _ = proof.verify(&fed.genesis_record.federation());
}

/// A results file (`rb2 submit`, the body of `POST /api/submit`): parse and validate as the
/// admin surface does; what parses re-serialises to a file that parses to the same JSON.
pub fn results_file(data: &[u8]) {
    if let Ok(results) = rb2_store::submit::parse(data) {
        let text = results.to_json();
        let again = rb2_store::submit::parse(text.as_bytes()).expect("its own JSON parses");
        assert_eq!(again.to_json(), text);
    }
}

/// An admission or rotation request (`rb2 federation admit`, a file a lab mails to the
/// roots): parse; what parses re-serialises to a request that parses to the same JSON.
pub fn admission_request(data: &[u8]) {
    use rb2_protocol::admission::Request;
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(req) = Request::from_json(text) {
        let json = req.to_json();
        let again = Request::from_json(&json).expect("its own JSON parses");
        assert_eq!(again.to_json(), json);
    }
}

/// A researcher's trials CSV (`rb2 rank local`), the decoder alone: a table that parses
/// holds only finite test-split metrics under non-empty lab, task, campaign and method
/// names, and no empty group.
pub fn trials_csv(data: &[u8]) {
    let Some(trials) = parsed_trials(data) else {
        return;
    };
    for ((lab, task, campaign), methods) in &trials {
        assert!(!lab.is_empty() && !task.is_empty() && !campaign.is_empty());
        assert!(!methods.is_empty(), "a campaign without methods");
        for (method, metrics) in methods {
            assert!(!method.is_empty(), "a method without a name");
            assert!(!metrics.is_empty(), "a method without trials");
            assert!(
                metrics.iter().all(|m| m.is_finite()),
                "a metric that is not finite"
            );
        }
    }
}

/// `data` as a trials CSV, if it is UTF-8 and parses.
fn parsed_trials(data: &[u8]) -> Option<rb2_store::trials_csv::Trials> {
    rb2_store::trials_csv::parse(std::str::from_utf8(data).ok()?).ok()
}

/// The trials CSV through every local ranking, as `rb2 rank local` does (a deep target:
/// each input that parses is ranked with Tukey HSD, whose studentized-range integrals make
/// it hundreds of times slower per input than the decoder).
pub fn trials_rank(data: &[u8]) {
    let Some(trials) = parsed_trials(data) else {
        return;
    };
    for ((lab, task, campaign), methods) in &trials {
        let methods: Vec<rb2_ranker::local::MethodTrials> = methods
            .iter()
            .map(|(m, v)| rb2_ranker::local::MethodTrials::new(m.clone(), v.clone()))
            .collect();
        let _ = rb2_ranker::local::local_ranking(
            lab,
            task,
            campaign,
            &methods,
            rb2_ranker::local::DEFAULT_ALPHA,
        );
    }
}

/// The `{items, rankings, weights}` input of `rb2 stats plackett-luce`: the streaming
/// parser, then the fit; a fit that succeeds has finite estimates and log-likelihood.
pub fn pl_json(data: &[u8]) {
    use rb2_ranker::plackett_luce::{PlOptions, Rankings, fit};
    let Ok(set) = serde_json::from_slice::<Rankings>(data) else {
        return;
    };
    for npseudo in [0.0, 0.5] {
        let opts = PlOptions {
            npseudo,
            ..PlOptions::default()
        };
        if let Ok(f) = fit(&set, &opts) {
            assert!(f.loglik.is_finite(), "loglik {}", f.loglik);
            for (item, v) in &f.log_worth_centred.0 {
                assert!(v.is_finite(), "log-worth of {item:?} is {v}");
            }
        }
    }
}

/// The `{groups, data, alpha}` input of `rb2 stats tukey-hsd`: parse, HSD, ranks and
/// letters; what succeeds has p-values in [0, 1] and no NaN statistic.
pub fn hsd_json(data: &[u8]) {
    use rb2_ranker::hsd::{HsdInput, tukey_hsd};
    let Ok(input) = serde_json::from_slice::<HsdInput>(data) else {
        return;
    };
    let Ok(groups) = input.groups() else {
        return;
    };
    let Ok(hsd) = tukey_hsd(&groups, input.alpha()) else {
        return;
    };
    for p in &hsd.pairs {
        assert!((0.0..=1.0).contains(&p.p_adj), "p_adj {}", p.p_adj);
        assert!(
            !p.q.is_nan() && !p.diff.is_nan(),
            "q {} diff {}",
            p.q,
            p.diff
        );
    }
    let _ = rb2_ranker::local::hsd_ranks_and_letters(&hsd);
}

/// A board reply (what `rb2 leaderboard` gets from each peer): the document framing with its
/// digest check, the board as JSON, and the reply signature block against the golden lab's
/// key. The first byte splits the input into the signature block and the document.
pub fn board_reply(data: &[u8]) {
    let Some((&cut, rest)) = data.split_first() else {
        return;
    };
    let (block, doc) = rest.split_at(usize::from(cut).min(rest.len()));
    if let Ok((_digest, board)) = rb2_protocol::board::split(doc) {
        let _ = serde_json::from_slice::<serde_json::Value>(board);
    }
    let (fed, golden, key) = federation();
    let lab = golden[0].header().lab;
    let _ = rb2_protocol::board::check_reply(
        &fed.genesis_record.federation(),
        &lab,
        Some(key),
        b"nonce",
        doc,
        Some(block),
    );
}
