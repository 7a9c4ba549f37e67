//! `rb2 keygen`: a new ed25519 key in a key file.

use std::path::PathBuf;

use clap::Args;
use rb2_protocol::keys::PublicKey;
use rb2_store::keyfile::generate as generate_signing_key;

use rb2_store::keyfile;

#[derive(Debug, Args)]
pub struct KeygenArgs {
    /// Where to write the secret key (must not exist).
    #[arg(long)]
    pub out: PathBuf,
    /// Set from the global `--json`.
    #[arg(skip)]
    pub json: bool,
}

pub fn run(mut args: KeygenArgs, json: bool) -> anyhow::Result<()> {
    args.json |= json;
    let key = generate_signing_key();
    keyfile::write_new(&args.out, &key)?;
    let public = PublicKey::from(&key);
    if args.json {
        let v = serde_json::json!({
            "key_file": args.out,
            "public_key": hex::encode(public.as_bytes()),
            "lab_id": public.lab_id(),
        });
        crate::cmd::print_json(&v)?;
    } else {
        outln!("wrote {}", args.out.display());
        outln!("public key  {}", hex::encode(public.as_bytes()));
        outln!("lab id      {}", public.lab_id());
    }
    Ok(())
}
