//! `rb2 keygen`: a new ed25519 key in a key file.

use std::path::PathBuf;

use clap::Args;
use rb2_protocol::keys::{PublicKey, generate_signing_key};

use crate::keyfile;

#[derive(Debug, Args)]
pub struct KeygenArgs {
    /// Where to write the secret key (must not exist).
    #[arg(long)]
    pub out: PathBuf,
    /// Print the result as JSON.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: KeygenArgs) -> anyhow::Result<()> {
    let key = generate_signing_key();
    keyfile::write_new(&args.out, &key)?;
    let public = PublicKey::from(&key);
    if args.json {
        let v = serde_json::json!({
            "key_file": args.out,
            "public_key": hex::encode(public.as_bytes()),
            "lab_id": public.lab_id(),
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!("wrote {}", args.out.display());
        println!("public key  {}", hex::encode(public.as_bytes()));
        println!("lab id      {}", public.lab_id());
    }
    Ok(())
}
