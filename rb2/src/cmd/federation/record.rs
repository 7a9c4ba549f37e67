//! `rb2 record inspect`: decode one record strictly, verify what can be verified, print JSON.

use std::path::PathBuf;

use anyhow::bail;
use clap::{Args, Subcommand};
use rb2_protocol::body::Body;
use rb2_protocol::keys::PublicKey;
use rb2_protocol::record::SignedRecord;
use serde_json::json;

use rb2_store::keyfile;

#[derive(Debug, Subcommand)]
pub enum RecordCommand {
    /// Decode a record file strictly, verify its signature, print it as JSON.
    Inspect(InspectArgs),
}

#[derive(Debug, Args)]
pub struct InspectArgs {
    /// The record: raw bytes, or the same bytes as hex text.
    pub file: PathBuf,
    /// Public key (hex or key file) to verify the signature with, when the record does not
    /// carry its own (anything but a genesis or a lab's first certificate).
    #[arg(long)]
    pub key: Option<String>,
    /// The federation's genesis record: checks the federation id and certificate cosignatures.
    #[arg(long)]
    pub genesis: Option<PathBuf>,
}

pub fn run(cmd: RecordCommand, _json: bool) -> anyhow::Result<()> {
    match cmd {
        RecordCommand::Inspect(args) => inspect(args),
    }
}

fn decode(path: &std::path::Path) -> anyhow::Result<SignedRecord> {
    let bytes = rb2_store::lab::read_record_bytes(path)?;
    SignedRecord::decode(&bytes)
        .map_err(|e| anyhow::anyhow!("{}: not a valid RB2 record: {e}", path.display()))
}

fn inspect(args: InspectArgs) -> anyhow::Result<()> {
    let rec = decode(&args.file)?;
    let genesis = args.genesis.as_deref().map(decode).transpose()?;
    if let (Some(g), Some(path)) = (&genesis, &args.genesis)
        && !matches!(g.body(), Body::Genesis(_))
    {
        bail!(
            "--genesis {} is a {:?} record, not a genesis",
            path.display(),
            g.kind()
        );
    }
    let mut checks = serde_json::Map::new();
    // Every check that fails, as a sentence; any failure (or a signature that could not be
    // checked) makes the command exit non-zero after printing what it decoded.
    let mut failures: Vec<String> = Vec::new();

    // Which key must have signed it? A genesis and a lab's first certificate name their
    // own key; `--key` can only confirm it, never replace it.
    let own_key: Option<(PublicKey, &str)> = match rec.body() {
        Body::Genesis(g) => g
            .root_keys
            .iter()
            .find(|k| k.lab_id() == rec.header().lab)
            .map(|k| (*k, "the genesis's root keys")),
        Body::LabCert(c) if c.lab_id() == rec.header().lab => {
            Some((c.lab_key, "the certificate's own key"))
        }
        _ => None,
    };
    let given = args
        .key
        .as_deref()
        .map(keyfile::public_key_arg)
        .transpose()?;
    let key: Option<(PublicKey, &str)> = match (own_key, given) {
        (Some((own, from)), Some(k)) if own != k => {
            failures.push(format!(
                "--key {} is not the key the record names ({from}: {})",
                hex::encode(k.as_bytes()),
                hex::encode(own.as_bytes())
            ));
            Some((own, from))
        }
        (Some(own), _) => Some(own),
        (None, Some(k)) => Some((k, "--key")),
        (None, None) => None,
    };
    if key.is_none() && matches!(rec.body(), Body::Genesis(_)) {
        failures.push("the genesis is not signed by one of its own root keys".into());
    }
    let signature = match key {
        Some((k, key_source)) => match rec.verify_strict(&k) {
            Ok(()) => {
                json!({"status": "valid", "key": hex::encode(k.as_bytes()), "key_from": key_source})
            }
            Err(e) => {
                failures.push(format!("the signature does not verify: {e}"));
                json!({"status": "invalid", "key": hex::encode(k.as_bytes()), "key_from": key_source, "error": e.to_string()})
            }
        },
        None => {
            failures.push(
                "the signature was not checked: pass --key with the signer's public key".into(),
            );
            json!({"status": "unchecked", "key_from": "none (pass --key)"})
        }
    };
    checks.insert("signature".into(), signature);

    if let Some(g) = &genesis {
        let Body::Genesis(gb) = g.body() else {
            bail!("--genesis is not a genesis record");
        };
        let fed = g.federation();
        // (A genesis's federation is its own id.)
        let same = rec.federation() == fed;
        if !same {
            failures.push(format!("the record is not of federation {}", fed.short()));
        }
        checks.insert(
            "federation".into(),
            json!({"expected": fed, "matches": same}),
        );
        if let Body::LabCert(cert) = rec.body() {
            let v = cert.verify(&fed, gb);
            if let Err(e) = &v {
                failures.push(format!("the certificate is not root-approved: {e}"));
            }
            checks.insert(
                "certificate".into(),
                json!({"root_approved": v.is_ok(), "error": v.err().map(|e| e.to_string())}),
            );
        }
    }
    if let Body::EquivocationProof(p) = rec.body() {
        let v = p.verify(&rec.federation());
        checks.insert(
            "equivocation_proof".into(),
            match v {
                Ok(eq) => json!({"valid": true, "lab": eq.lab, "seq": eq.seq, "ids": eq.ids}),
                Err(e) => {
                    failures.push(format!("the equivocation proof proves nothing: {e}"));
                    json!({"valid": false, "error": e.to_string()})
                }
            },
        );
    }
    let out = json!({
        "id": rec.id(),
        "size": rec.bytes().len(),
        "federation_id": rec.federation(),
        "kind": rec.kind(),
        "record": rec.record(),
        "checks": checks,
        "failures": failures,
    });
    crate::cmd::print_json(&out)?;
    if !failures.is_empty() {
        bail!("{}", failures.join("; "));
    }
    Ok(())
}
