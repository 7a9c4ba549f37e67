//! `rb2 record inspect`: decode one record strictly, verify what can be verified, print JSON.

use std::path::PathBuf;

use anyhow::{Context, bail};
use clap::{Args, Subcommand};
use rb2_protocol::body::Body;
use rb2_protocol::keys::PublicKey;
use rb2_protocol::record::SignedRecord;
use serde_json::json;

use crate::keyfile;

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

pub fn run(cmd: RecordCommand) -> anyhow::Result<()> {
    match cmd {
        RecordCommand::Inspect(args) => inspect(args),
    }
}

/// Reads a record file: raw bytes, or hex text (whitespace ignored).
pub fn read_record_bytes(path: &std::path::Path) -> anyhow::Result<Vec<u8>> {
    let raw = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    let text: Vec<u8> = raw
        .iter()
        .copied()
        .filter(|b| !b.is_ascii_whitespace())
        .collect();
    if !text.is_empty() && text.iter().all(u8::is_ascii_hexdigit) && text.len().is_multiple_of(2) {
        return Ok(hex::decode(&text)?);
    }
    Ok(raw)
}

fn decode(path: &std::path::Path) -> anyhow::Result<SignedRecord> {
    let bytes = read_record_bytes(path)?;
    SignedRecord::decode(&bytes)
        .map_err(|e| anyhow::anyhow!("{}: not a valid RB2 record: {e}", path.display()))
}

fn inspect(args: InspectArgs) -> anyhow::Result<()> {
    let rec = decode(&args.file)?;
    let genesis = args.genesis.as_deref().map(decode).transpose()?;
    if let Some(g) = &genesis
        && !matches!(g.body(), Body::Genesis(_))
    {
        bail!(
            "--genesis {} is a {:?} record, not a genesis",
            args.genesis.unwrap().display(),
            g.kind()
        );
    }
    let mut checks = serde_json::Map::new();

    // Which key must have signed it?
    let (key, key_source): (Option<PublicKey>, &str) = match (rec.body(), &args.key) {
        (_, Some(k)) => (Some(keyfile::public_key_arg(k)?), "--key"),
        (Body::Genesis(g), None) => (
            g.root_keys
                .iter()
                .find(|k| k.lab_id() == rec.header().lab)
                .copied(),
            "the genesis's root keys",
        ),
        (Body::LabCert(c), None) if c.lab_id() == rec.header().lab => {
            (Some(c.lab_key), "the certificate's own key")
        }
        _ => (None, "none (pass --key)"),
    };
    let signature = match key {
        Some(k) => match rec.verify_strict(&k) {
            Ok(()) => {
                json!({"status": "valid", "key": hex::encode(k.as_bytes()), "key_from": key_source})
            }
            Err(e) => {
                json!({"status": "invalid", "key": hex::encode(k.as_bytes()), "key_from": key_source, "error": e.to_string()})
            }
        },
        None => json!({"status": "unchecked", "key_from": key_source}),
    };
    checks.insert("signature".into(), signature.clone());

    if let Some(g) = &genesis {
        let Body::Genesis(gb) = g.body() else {
            unreachable!("checked above")
        };
        let fed = g.federation();
        let same = rec.federation() == fed;
        checks.insert(
            "federation".into(),
            json!({"expected": fed, "matches": same}),
        );
        if let Body::LabCert(cert) = rec.body() {
            let v = cert.verify(&fed, gb);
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
                Err(e) => json!({"valid": false, "error": e.to_string()}),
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
    });
    println!("{}", serde_json::to_string_pretty(&out)?);
    if signature["status"] == "invalid" {
        bail!("signature does not verify");
    }
    Ok(())
}
